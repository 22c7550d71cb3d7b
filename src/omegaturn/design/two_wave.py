"""Two-wave gaits of maximal turning (eq. 1 with eq. 4): the front end :func:`optimize_two_wave`.

Two methods, one contract:

``method="direct"`` (default)
    :func:`.search.maximize_turning` over the six parameters (a_f, gamma, phi_f, A_o, phi_o, psi)
    of :class:`.two_wave_family.TwoWaveFamily`: multi-start SLSQP on the integrated rotation, with the
    constraints at every phase (:mod:`.problem`, :mod:`.local`).
``method="height"``
    The paper's iterative height-function method (:mod:`.height_method`).

Both verify their gaits on a fine phase grid. The reported gait is exactly the one its file holds
(phases wrapped, degrees round-tripped), re-simulated and re-checked, so ``omegaturn simulate`` on
the file reproduces the reported numbers bit for bit. Requirements that not even the straight body
meets are bad input (:class:`~omegaturn._validate.InputError`), found before any search.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .._fsio import write_text
from .._threads import one_blas_thread
from .._validate import InputError, check_choice, check_int, show
from ..gaits import TwoWave
from ..geometry.feasibility import gait_margins
from ..geometry.height import predict_rotation
from ..media import Coulomb, ForceLaw
from ..quasistatic import SolverSettings, rotation_per_cycle
from ..robot import Robot
from .height_method import height_method
from .two_wave_family import TwoWaveFamily
from .problem import Problem
from .search import TurningOptimum, maximize_turning, resolve_optimizer
from .settings import OptimizeSettings

__all__ = ["OptimizationResult", "optimize_two_wave", "gait_file_dict"]


@dataclass(frozen=True)
class OptimizationResult:
    """Optimized two-wave gait (see :func:`optimize_two_wave`).

    Parameters
    ----------
    gait : TwoWave or None
        The optimized gait (phases wrapped to (-180, 180] deg); None when no feasible gait was found.
    robot : Robot
        The robot it was optimized for.
    objective_deg : float
        Signed rotation per cycle of ``gait`` (deg, counter-clockwise positive); the optimizers
        maximize its magnitude.
    converged : bool
        The method reached its local-maximum criterion (False whenever ``feasible`` is False).
    feasible : bool
        Verified joint-limit margin and self-collision clearance both meet the requirements.
    margins : dict
        ``joint_limit_margin_deg``, ``self_collision_clearance_m``, ``max_abs_joint_deg``,
        ``n_phase`` (all margins >= 0 when feasible).
    history : dict
        The method's record (starts, local runs or height-method steps).
    method : str
        ``"direct"`` or ``"height"``.
    seed : int
        Seed of the random starts.
    message : str
        One line on the outcome.
    time_s : float
        Wall time (s).
    n_evaluations : int
        Gaits simulated, all processes together.
    n_starts : int
        Feasible random starts simulated.
    selected_start : int or None
        Index (into ``history["starts"]``) of the start whose local run, or which itself, won.
    predictions : dict
        Predicted (surface integral) and integrated rotation on each sub-shape space
        (:meth:`omegaturn.geometry.height.PathPrediction.to_dict`); empty unless
        ``optimizer.prediction_grid`` asks for them.
    k_f, k_o : float
        The spatial frequencies of the problem.
    medium : dict
        The medium's description.
    settings : dict
        The optimizer's and the solver's settings (JSON form).
    """

    gait: TwoWave | None
    robot: Robot
    objective_deg: float
    converged: bool
    feasible: bool
    margins: dict
    history: dict
    method: str
    seed: int
    message: str
    time_s: float
    n_evaluations: int
    n_starts: int = 0
    selected_start: int | None = None
    predictions: dict = field(default_factory=dict)
    k_f: float = float("nan")
    k_o: float = float("nan")
    medium: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    def record(self) -> dict:
        """The ``optimization`` section of the gait file (JSON types, degrees)."""
        return {
            "method": self.method, "seed": int(self.seed),
            "objective_deg": None if not np.isfinite(self.objective_deg) else float(self.objective_deg),
            "objective": "rotation per cycle (deg, counter-clockwise positive); its magnitude is maximized",
            "converged": bool(self.converged), "feasible": bool(self.feasible), "message": self.message,
            "margins": self.margins, "time_s": float(self.time_s),
            "n_evaluations": int(self.n_evaluations), "n_starts": int(self.n_starts),
            "selected_start": self.selected_start, "k_f": float(self.k_f), "k_o": float(self.k_o),
            "theta_max_deg": float(self.robot.theta_max_deg), "medium": self.medium,
            "predictions": self.predictions, "settings": self.settings, "history": self.history,
        }

    def to_dict(self) -> dict:
        """Gait-file form (template parameters in degrees, robot fields) plus ``optimization``."""
        return gait_file_dict(self.gait, self.robot, self.record())

    def save(self, path) -> Path:
        """Write the gait file (:meth:`to_dict`) atomically; refused when there is no gait.

        Parameters
        ----------
        path : str or pathlib.Path
            Output gait file (``.json``).
        """
        if self.gait is None:
            raise InputError(f"output: no feasible gait to save ({self.message})")
        return write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")


def gait_file_dict(gait, robot: Robot, record: dict) -> dict:
    """A gait file's content: the gait in file form, the robot's fields and an ``optimization`` section.

    Parameters
    ----------
    gait : Gait or None
        The gait (None: no gait keys).
    robot : Robot
        The robot.
    record : dict
        The ``optimization`` section (JSON types).

    Returns
    -------
    dict
        The file's mapping.
    """
    from ..io import robot_to_dict
    d = {} if gait is None else gait.to_file_dict()
    r = robot_to_dict(robot)
    r.pop("joints")
    r.pop("link_masses_kg", None)
    d.update(r)
    d["optimization"] = record
    return json.loads(json.dumps(d))


def _check_requirements(problem: Problem):
    """InputError when not even the straight body (the neutral point) meets the requirements (with
    the search's safety margins), so that no search could find a gait."""
    fam, s = problem.family, problem.optimizer
    straight = fam.gait(fam.neutral(fam.sample_box.mean(axis=1)))
    C = problem.constraints([straight])[0]
    W = problem.windows
    if C[:W].min() < 0:
        from .problem import SAFETY_RAD
        margin, th, safety = np.degrees(s.min_joint_margin), problem.robot.theta_max_deg, np.degrees(SAFETY_RAD)
        if s.min_joint_margin > 0:  # the margin asked for is what leaves no room
            raise InputError(f"min_joint_margin_deg: {margin:g} deg admits no gait under theta_max_deg {th:g}: "
                             f"it must stay below {th - safety:.6g} deg (the search keeps {safety:.2g} deg more)")
        raise InputError(f"theta_max_deg: {th:g} deg admits no gait: it must exceed {margin + safety:.3g} deg "
                         f"(min_joint_margin_deg {margin:g} plus the search's safety margin {safety:.2g} deg)")
    if C[W:].min() < 0:
        from .problem import SAFETY_M
        m = gait_margins(straight, problem.robot, n_phase=64)
        if m.clearance < SAFETY_M:  # the robot itself is below the margin: the flag is not the cause
            raise InputError(f"link_length_m: {problem.robot.link_length_m:g} m links leave the straight body a "
                             f"self-collision clearance of {m.clearance:.3g} m, below the search's safety margin "
                             f"{SAFETY_M:g} m; the optimizer takes robots whose clearance exceeds it")
        raise InputError(f"min_clearance_m: {s.min_clearance_m:g} m admits no gait: it must stay below "
                         f"{m.clearance - SAFETY_M:.4g} m (the straight body's clearance {m.clearance:.4g} m, less the "
                         f"search's safety margin {SAFETY_M:g} m)")


def _file_form(family: TwoWaveFamily, x) -> TwoWave:
    """The gait exactly as its file will hold it (phases wrapped, degrees round-tripped)."""
    from ..io import gait_from_dict
    return gait_from_dict(family.gait(family.wrap(x)).to_file_dict())[0]


def _final_check(problem: Problem, opt: TurningOptimum):
    """(gait, objective_deg, margins, feasible, message) of the file form of ``opt``."""
    robot, s = problem.robot, problem.optimizer
    if opt.gait is None:
        return None, float("nan"), opt.margins, False, opt.message
    gait = _file_form(problem.family, opt.x)
    rot, ok = rotation_per_cycle([gait], robot, problem.medium, problem.solver)
    m = gait_margins(gait, robot, n_phase=s.verify_samples)
    feasible = bool(opt.feasible and m.joint_limit_margin >= s.min_joint_margin
                    and m.clearance >= s.min_clearance_m and ok[0])
    objective_deg = float(np.degrees(rot[0])) if ok[0] else float("nan")
    if not feasible:  # pragma: no cover - rounding in the last digit only
        return None, objective_deg, m.to_dict(), False, (
            f"the result fails its final check after rounding to the file form ({opt.message})")
    return gait, objective_deg, m.to_dict(), True, _refined_note(problem, gait, objective_deg, opt)


#: The refined simulation of the result may differ from the search's fixed-step objective by this
#: much (deg) before the message says so (64 and 512 steps differ by ~1e-3 deg for the omega turn).
REFINED_TOLERANCE_DEG = 0.1


def _refined_note(problem: Problem, gait, objective_deg: float, opt: TurningOptimum) -> str:
    """Simulate the result as :func:`~omegaturn.quasistatic.simulate` does (time step refined until
    the body turns at most ``max_step_turn`` per step; the search used ``solver.n_steps`` fixed),
    record it in ``opt.history["refined"]`` and return the message, with a note when the two
    differ by more than :data:`REFINED_TOLERANCE_DEG`."""
    from ..quasistatic import simulate
    sim = simulate(gait, problem.robot, problem.medium, problem.solver)
    refined = float(np.degrees(sim.rotation_rad_per_cycle)) if sim.converged else float("nan")
    opt.history["refined"] = {"objective_deg": refined if np.isfinite(refined) else None,
                              "n_steps": int(sim.solver.n_steps), "resolved": bool(sim.resolved),
                              "search_n_steps": int(problem.solver.n_steps)}
    if not (abs(refined - objective_deg) <= REFINED_TOLERANCE_DEG):
        return (f"{opt.message}; the refined simulation ({sim.solver.n_steps} steps) gives {refined:+.3f} "
                f"deg, not {objective_deg:+.3f}")
    return opt.message


def _predictions(problem: Problem, gait, objective_deg) -> dict:
    """Height-function predictions on the three sub-shape spaces (opt-in: ``prediction_grid``)."""
    s = problem.optimizer
    if gait is None or not s.prediction_grid:
        return {}
    preds = {}
    for name, p in predict_rotation(gait, problem.robot, grid=s.prediction_grid, medium=problem.medium,
                                    solver=problem.solver, linearization=s.linearization,
                                    integrated=False).items():
        d = p.to_dict()
        d["integrated_deg"] = objective_deg
        preds[name] = d
    return preds


def _file_checkpoint(family: TwoWaveFamily, checkpoint):
    if checkpoint is None:
        return None

    def report(gait, objective, note):
        checkpoint(_file_form(family, family.vector(gait)), objective, note)

    return report


def optimize_two_wave(robot: Robot, *, k_f: float, k_o: float, medium: ForceLaw | None = None,
                      method: str = "direct", seed: int = 0, optimizer: OptimizeSettings | None = None,
                      solver: SolverSettings = SolverSettings(), progress: Callable | None = None,
                      checkpoint: Callable | None = None,
                      settings: OptimizeSettings | None = None, x0s=None) -> OptimizationResult:
    """Two-wave gait (eq. 1 with eq. 4) of maximal |rotation per cycle| for ``robot``, ``k_f``, ``k_o``.

    Parameters
    ----------
    robot : Robot
        N >= 3 joints; ``theta_max`` in (0, 180) deg is the joint limit imposed at every phase, and
        the link size defines self-collision.
    k_f, k_o : float
        Spatial frequencies of the forward and omega waves, in [0, 10].
    medium : ForceLaw, optional
        Default isotropic Coulomb friction (the paper's hard ground).
    method : {"direct", "height"}
        See the module docstring.
    seed : int
        Seed of the random starts; a fixed seed gives the same result.
    optimizer : OptimizeSettings
        Budgets and requirements.
    solver : SolverSettings
        Resolution of the quasi-static objective (the reported objective uses it).
    progress : callable ``(done, total, note)``, optional
    checkpoint : callable ``(gait, objective_rad, note)``, optional
        Called with each new best verified-feasible gait in its file form (for writing the best
        gait so far as the search goes): the best start and improving local runs (direct), every
        improving accepted step (height).
    settings : OptimizeSettings, optional
        Deprecated alias of ``optimizer``.
    x0s : (S, 6) array_like, optional
        Warm starts (direct method), in :data:`~.parameters.TWO_WAVE_PARAMS` order (rad), tried
        with the random ones (shrunk towards the straight body when infeasible): for example the
        optima of neighbouring conditions (continuation; ``TwoWaveFamily.vector(result.gait)``).

    Returns
    -------
    OptimizationResult
    """
    optimizer = resolve_optimizer(optimizer, settings, "optimize_two_wave")
    if not isinstance(robot, Robot):
        raise InputError(f"robot: expected a Robot, got {type(robot).__name__}")
    check_int("joints", robot.n_joints, 3)
    check_choice("method", method, ("direct", "height"))
    seed = check_int("seed", seed, 0, 2 ** 63 - 1)
    medium = Coulomb() if medium is None else medium
    if not isinstance(medium, ForceLaw):
        raise InputError(f"medium: expected a ForceLaw (see omegaturn.media), got {show(medium)}")
    family = TwoWaveFamily.for_robot(robot, k_f=k_f, k_o=k_o, optimizer=optimizer)
    problem = Problem(family, robot, medium, solver, optimizer)
    _check_requirements(problem)
    t0 = time.perf_counter()
    if method == "direct":
        opt = maximize_turning(family, robot, medium=medium, seed=seed, optimizer=optimizer, solver=solver,
                               x0s=x0s, progress=progress, checkpoint=_file_checkpoint(family, checkpoint))
    else:
        with one_blas_thread():  # answers independent of the core count (omegaturn._threads)
            opt = height_method(problem, seed=seed, progress=progress,
                                checkpoint=_file_checkpoint(family, checkpoint))
    gait, objective_deg, margins, feasible, message = _final_check(problem, opt)
    return OptimizationResult(
        gait=gait, robot=robot, objective_deg=objective_deg,
        converged=bool(opt.converged and feasible), feasible=feasible,
        margins=margins, history=opt.history, method=method, seed=seed, message=message,
        time_s=time.perf_counter() - t0, n_evaluations=opt.n_evaluations, n_starts=opt.n_starts,
        selected_start=opt.selected_start, predictions=_predictions(problem, gait, objective_deg),
        k_f=family.k_f, k_o=family.k_o, medium=medium.describe(),
        settings={"optimize": optimizer.to_dict(),
                  "solver": {"n_steps": solver.n_steps, "n_quad": solver.n_quad, "tol": solver.tol}})
