"""One optimized turning gait per condition: the unit of work of every quasi-static study.

A :class:`TurnTask` names a robot, a gait family and the design constraints; :func:`run_task`
optimizes the gait under the joint limit and self-collision constraints and simulates it;
:func:`run_tasks` runs many, in parallel over processes, through the package's one job cache
(:class:`omegaturn._jobs.Cache`: keyed by the task and the code that computes it), so a rerun takes
seconds. Every cached row carries the gait that produced it; on reuse the gait is simulated again
(about a millisecond) and a row whose number disagrees is recomputed, with a one-line warning.

Gait families:

* ``two-wave``: the template of eq. (1) with eq. (4) at the task's ``k_f`` and ``k_o``, optimized by
  :func:`omegaturn.geometry.optimize.optimize_two_wave` (``method`` "direct" or "height");
  ``k_o = 0`` is the paper's two-wave form of the offset turn, ``k_o = k_f`` the geometric turn.
* ``offset``: eq. (5), the serpenoid plus a constant offset ``kappa``, with the amplitude ``A`` and
  ``kappa`` optimized under the same constraints (``k`` = the task's ``k_f``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass

from .._jobs import as_cache, canonical, code_identity, run_jobs
from .._validate import check_choice, check_int, check_real, show
from ..media import parse_medium
from ..robot import Robot

__all__ = ["TurnTask", "run_task", "run_tasks", "verify_row", "optimizer_budget", "RESIMULATION_TOLERANCE_DEG",
           "task_robot_fields", "condition_robot"]

#: A reused row's rotation must match a fresh simulation of its gait to this (deg): the gait is
#: stored in degrees (``to_file_dict``), whose round trip moves the parameters by ~1e-15
#: relative and the rotation by ~1e-12 deg; an edited number moves it by far more.
RESIMULATION_TOLERANCE_DEG = 1e-6
#: The job kind of a task in the cache.
TASK_KIND = "turn-task"


@dataclass(frozen=True)
class TurnTask:
    """One condition of a study (angles in degrees: this is a file-facing record).

    Parameters
    ----------
    family : {"two-wave", "offset"}
        The gait family optimized.
    n_joints : int
        Number of yaw joints (>= 3).
    k_f : float
        Forward-wave spatial frequency (waves on the body), in [0, 10].
    k_o : float
        Spatial frequency of the omega wave (two-wave family; waves on the body), in [0, 10].
    theta_max_deg : float
        Joint limit (deg), in (0, 180).
    medium : str or None
        Medium spec as on the CLI (None: isotropic Coulomb friction).
    method : {"direct", "height"}
        The optimizer.
    seed : int
        Seed of the optimizer's random starts.
    quick : bool
        The quick optimization budget (:func:`optimizer_budget`).
    link_length_m, link_width_m : float
        Size of each link of the uniform robot (m).
    robot_json : str or None
        A per-link robot as JSON (see the attribute's comment); None: uniform.
    """

    family: str = "two-wave"
    n_joints: int = 8
    k_f: float = 1.5
    k_o: float = 1.0
    theta_max_deg: float = 90.0
    medium: str | None = None
    method: str = "direct"
    seed: int = 0
    quick: bool = False
    link_length_m: float = 0.14
    link_width_m: float = 0.05
    #: A per-link robot as the JSON of its robot keys (``Robot.to_dict``; ``--robot``), or None for
    #: the uniform robot of the fields above. Its joints and limit must equal ``n_joints`` and
    #: ``theta_max_deg``.
    robot_json: str | None = None

    def __post_init__(self):
        check_choice("family", self.family, ("two-wave", "offset"))
        check_int("joints", self.n_joints, 3, 200)
        check_real("k_f", self.k_f, 0.0, 10.0)
        check_real("k_o", self.k_o, 0.0, 10.0)
        check_real("theta_max_deg", self.theta_max_deg, 0.0, 180.0, lo_open=True, hi_open=True)
        check_choice("method", self.method, ("direct", "height"))

    @property
    def robot(self) -> Robot:
        if self.robot_json is not None:
            from ..io import robot_from_dict
            d = json.loads(self.robot_json)
            return robot_from_dict(d, int(d["joints"]))
        return Robot(n_joints=self.n_joints, link_length_m=self.link_length_m,
                     link_width_m=self.link_width_m, theta_max=math.radians(self.theta_max_deg))

    def key(self) -> str:
        """The task's identity: sha256 of its fields and the code identity (first 20 hex digits)."""
        blob = json.dumps({"task": canonical(self), "code": code_identity()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def task_robot_fields(robot: Robot) -> dict:
    """The robot fields of a :class:`TurnTask` on ``robot``: the uniform fields, plus the whole robot
    as ``robot_json`` when it is not the uniform robot of those fields (per-link lengths, widths,
    masses, modules or per-joint limits). A uniform robot gets the task (and cache key) it had
    before per-link robots existed.

    Parameters
    ----------
    robot : Robot
        The robot of the condition.

    Returns
    -------
    dict
        Keyword arguments of :class:`TurnTask` (``n_joints``, ``theta_max_deg``, ``link_length_m``,
        ``link_width_m`` and maybe ``robot_json``).
    """
    kw = dict(n_joints=robot.n_joints, theta_max_deg=robot.theta_max_deg, link_length_m=robot.link_length_m,
              link_width_m=robot.link_width_m)
    if robot != Robot(n_joints=robot.n_joints, link_length_m=robot.link_length_m, link_width_m=robot.link_width_m,
                      theta_max=robot.theta_max):
        kw["robot_json"] = json.dumps(robot.to_dict(), sort_keys=True)
    return kw


def condition_robot(robot: Robot, n_joints: int, theta_max_deg: float) -> Robot:
    """``robot`` at a study's condition: ``n_joints`` yaw joints, every joint limited to
    ``theta_max_deg`` (the condition sets the limit; the robot's own limits are not used).

    The links keep the robot's geometry: with fewer joints the head link, the first
    ``n_joints - 1`` middle links and the tail link are kept; with more, the last middle link is
    repeated (lengths, widths, masses and modules alike). So ``paper-16`` at N = 6 is a 7 cm head
    link, five 14 cm links and a 7 cm tail link; a uniform robot stays uniform.

    Parameters
    ----------
    robot : Robot
        The robot whose links are kept.
    n_joints : int
        Yaw joints of the condition.
    theta_max_deg : float
        Joint limit of the condition (deg).

    Returns
    -------
    Robot
    """
    n = check_int("joints", n_joints, 2, 200)
    th = math.radians(check_real("theta_max_deg", theta_max_deg, 0.0, 180.0, lo_open=True, hi_open=True))
    if n == robot.n_joints:
        return robot.with_(theta_max=th)

    def resize(values):
        if values is None:
            return None
        mid = list(values[1:-1])[: n - 1]
        return (values[0], *mid, *[mid[-1]] * (n - 1 - len(mid)), values[-1])

    return robot.with_(n_joints=n, theta_max=th, link_lengths_m=resize(robot.link_lengths_m),
                       link_widths_m=resize(robot.link_widths_m), link_masses_kg=resize(robot.link_masses_kg),
                       link_modules=resize(robot.link_modules))


#: The full budget of a search in a medium without the closed-form gradient (granular RFT), see
#: :func:`optimizer_budget`; ``omegaturn optimize`` takes it for such a medium too.
IMPLICIT_MEDIUM_BUDGET = {"n_starts": 96, "n_local": 6, "n_screen": 96, "screen_fd": True}
#: The same for the offset turn's two parameters (A, kappa): the optimizer's default counts (48
#: starts, every one screened, 4 full runs). Seeds 0-4 all end at 113.2644 deg in granular RFT with
#: 96, 48 and 24 starts (5.0 s CPU per search at 48 against 11 s at 96).
OFFSET_IMPLICIT_BUDGET = dict(IMPLICIT_MEDIUM_BUDGET, n_starts=48, n_screen=48, n_local=4)


def optimizer_budget(quick: bool, medium: str | None = None, family: str = "two-wave"):
    """Optimizer budget of a study task: the optimizer's defaults, for ``quick`` too, so that quick
    mode changes the time (coarser k_o grid, fewer trials), never a row's answer: a budget of 24
    screened starts and 3 full runs missed the default's optimum by 2 to 10 deg on 3 of the 23
    hard-ground conditions (``benchmarks/bench_optimize.py spread``). A medium other than Coulomb
    (granular RFT: its balance costs about 30 times more, and its gradient is the implicit one)
    gets 96 starts, every one screened by 20 SLSQP iterations, and 6 local runs: unscreened the
    omega turn ended 68.8 to 75.3 deg over seeds 0-4; 48 screened starts left the two-wave k_o = 0
    turn at 66.6 deg for seed 0 against 70.7 for seeds 1-4, and 96 give 70.68 to 70.74 for all five
    (docs/concepts/optimizer.md). ``quick``: 12 unscreened starts and 1 local run, and the rows
    say they are unsure.

    Parameters
    ----------
    quick : bool
        Quick mode.
    medium : str or None
        Medium spec (None: isotropic Coulomb friction).
    family : {"two-wave", "offset"}
        The gait family: the offset turn's two parameters take :data:`OFFSET_IMPLICIT_BUDGET` in
        such a medium.
    """
    from ..design import OptimizeSettings
    if getattr(parse_medium(medium), "closed_form", "") != "isotropic-coulomb":
        # implicit gradients: every start screened in full mode (differences too, if asked for)
        if quick:
            return OptimizeSettings(n_starts=12, n_local=1, max_iter=40, n_screen=0)
        return OptimizeSettings(**(OFFSET_IMPLICIT_BUDGET if family == "offset" else IMPLICIT_MEDIUM_BUDGET))
    return OptimizeSettings()  # quick too: a smaller budget moved 3 of 23 conditions by 2-10 deg


_optimize_settings = optimizer_budget  # the old private name


def _offset_turn(task: TurnTask):
    """Optimize eq. (5): amplitude A and offset kappa, |A| + |kappa| <= theta_max, no self-collision."""
    from ..design import OffsetFamily, maximize_turning
    robot = task.robot
    # A in [0, theta_max], kappa in [-theta_max, theta_max]; infeasible starts are shrunk towards
    # the straight, still body (feasible for any robot).
    return maximize_turning(OffsetFamily.for_robot(robot, k=task.k_f), robot, medium=parse_medium(task.medium),
                            seed=task.seed, optimizer=optimizer_budget(task.quick, task.medium, "offset"))


def run_task(task: TurnTask) -> dict:
    """Optimize and simulate one condition; returns a JSON-ready row.

    Parameters
    ----------
    task : TurnTask
        The condition.
    """
    from ..design import optimize_two_wave
    t0 = time.perf_counter()
    robot = task.robot
    medium = parse_medium(task.medium)
    if task.family == "two-wave":
        res = optimize_two_wave(robot, k_f=task.k_f, k_o=task.k_o, medium=medium, method=task.method,
                                seed=task.seed, optimizer=optimizer_budget(task.quick, task.medium))
    else:
        res = _offset_turn(task)
    row = {"task": asdict(task), "key": task.key(), "feasible": bool(res.feasible),
           "optimizer_converged": bool(res.converged), "message": res.message,
           "margins": {k: float(v) for k, v in res.margins.items() if isinstance(v, (int, float))},  # infeasible too
           # the search's own evidence: which start won, how many distinct local optima its full
           # runs ended in, and how many of them reached the optimum (1: only one did, less sure)
           "selected_start": res.selected_start,
           "distinct_optima": res.history.get("distinct_optima"),
           "optimum_confirmations": res.history.get("confirmations")}
    # A feasible gait is reported even when the optimizer's local convergence test failed: its
    # turning angle is then a lower bound of the optimum, and the row says so
    # (``optimizer_converged`` False, with the optimizer's message). Infeasible: no number.
    if res.feasible and res.gait is not None:
        row.update(row_numbers(task, res.gait, robot), gait=res.gait.to_file_dict())
    else:
        row.update(rotation_deg=None, abs_rotation_deg=None, converged=False,
                   gait=res.gait.to_file_dict() if getattr(res, "gait", None) is not None else None)
    row["seconds"] = time.perf_counter() - t0
    return row


def gait_numbers(gait, robot: Robot, law, verify_samples: int) -> dict:
    """The numbers a row holds for a feasible gait: its simulation's (rotation, displacement,
    largest joint angle) and its fine check's margins (joint-limit margin, self-collision
    clearance, :func:`omegaturn.geometry.feasibility.gait_margins` on the optimizer's phase grid:
    what the optimizer's own check of its answer gives). The rows' writers put them there and
    :func:`numbers_differ` checks a reused row against them (a few milliseconds per gait).

    Parameters
    ----------
    gait : Gait
        The gait.
    robot : Robot
        The robot.
    law : ForceLaw
        The medium.
    verify_samples : int
        Phases of the fine check (``OptimizeSettings.verify_samples``).
    """
    from ..geometry.feasibility import gait_margins
    from ..quasistatic import simulate
    m = simulate(gait, robot, law).metrics()
    rot = m["rotation_deg_per_cycle"]
    margins = gait_margins(gait, robot, n_phase=verify_samples).to_dict()
    return {"rotation_deg": rot, "abs_rotation_deg": None if rot is None else abs(rot),
            "displacement_bl": m["displacement_bl_per_cycle"], "converged": m["converged"],
            "max_abs_joint_deg": m["max_abs_joint_deg"],
            "margins": {k: float(v) for k, v in margins.items() if isinstance(v, (int, float))}}


def row_numbers(task: TurnTask, gait, robot: Robot) -> dict:
    """:func:`gait_numbers` of ``gait`` in the task's medium, on its optimizer budget's phase grid.

    Parameters
    ----------
    task : TurnTask
        The condition.
    gait : Gait
        The gait.
    robot : Robot
        The robot.
    """
    budget = optimizer_budget(task.quick, task.medium, task.family)
    return gait_numbers(gait, robot, parse_medium(task.medium), budget.verify_samples)


#: How far a reused row's numbers may lie from :func:`gait_numbers` of its stored gait: the gait
#: is stored in degrees (``to_file_dict``), whose round trip moves the parameters by ~1e-15
#: relative, the rotation by ~1e-12 deg and the others by ~1e-13; an edited number moves by far more.
_ROW_TOLERANCE = {"abs_rotation_deg": RESIMULATION_TOLERANCE_DEG,  # rotation_deg: checked first, its own line
                  "displacement_bl": 1e-9, "max_abs_joint_deg": 1e-6, "margins.joint_limit_margin_deg": 1e-6,
                  "margins.self_collision_clearance_m": 1e-9, "margins.max_abs_joint_deg": 1e-6,
                  "margins.n_phase": 0.0}


def numbers_differ(row: dict, fresh: dict) -> str | None:
    """Why a reused row's numbers are not its gait's (``fresh``, :func:`gait_numbers`), or None.

    Parameters
    ----------
    row : dict
        The cached row (a rotation, with every number of :func:`gait_numbers`).
    fresh : dict
        :func:`gait_numbers` of its stored gait.
    """
    if fresh["rotation_deg"] is None:
        return "holds a rotation its gait does not converge to"
    if not abs(fresh["rotation_deg"] - float(row["rotation_deg"])) <= RESIMULATION_TOLERANCE_DEG:
        return f"says {float(row['rotation_deg']):+.6g} deg but its gait simulates to {fresh['rotation_deg']:+.6g} deg"
    if row["converged"] is not True:
        return "holds a rotation but says it did not converge"
    for name, tol in _ROW_TOLERANCE.items():
        where, _, key = name.rpartition(".")
        stored, again = (row["margins"], fresh["margins"]) if where else (row, fresh)
        if not abs(float(stored[key]) - float(again[key])) <= tol:
            return f"says {name} {show(stored[key])} but its gait gives {float(again[key]):.6g}"
    if set(row["margins"]) != set(fresh["margins"]):
        return "holds other margins than its gait's"
    return None


def verify_row(task: TurnTask, row) -> str | None:
    """Check a reused row: its task, and every number it holds against :func:`row_numbers` of its
    stored gait (simulated again, its margins checked again: a few milliseconds).

    Returns None when the row holds, else the reason (one phrase). Rows without a feasible gait
    carry no number to check beyond their shape.

    Parameters
    ----------
    task : TurnTask
        The condition the row claims to be.
    row : dict
        The cached row.
    """
    from ..io import gait_from_dict
    try:
        if row["task"] != asdict(task):
            return "belongs to another task"
        if row.get("rotation_deg") is None:
            # nothing to simulate again: that the search found no gait cannot be vouched for, and an
            # erased number read as one (a claim "not checked"); run again, without a warning
            return ""
        if row["feasible"] is not True:
            return "holds a rotation but says its gait is infeasible"
        gait, robot = gait_from_dict(row["gait"], robot=task.robot)
        budget = optimizer_budget(task.quick, task.medium, task.family)
        return (gait_misfits(gait, robot, family=task.family, robot_wanted=task.robot, k_f=task.k_f, k_o=task.k_o)
                or numbers_differ(row, fresh := row_numbers(task, gait, robot)) or margins_fail(fresh["margins"], budget))
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        return f"malformed ({type(e).__name__}: {e})"


def gait_misfits(gait, robot: Robot, *, family: str, robot_wanted: Robot, k_f: float, k_o: float) -> str | None:
    """Why a stored gait is not one of the job's family, robot and spatial frequencies (a gait swapped
    in from another condition simulates to its own numbers, which then agree), or None.

    Parameters
    ----------
    gait : Gait
        The stored gait.
    robot : Robot
        The robot it was read with.
    family : {"two-wave", "offset"}
        The job's family.
    robot_wanted : Robot
        The job's robot.
    k_f, k_o : float
        The job's spatial frequencies (the offset turn's k is ``k_f``; its ``k_o`` is not checked).
    """
    from ..gaits import Offset, TwoWave
    want = TwoWave if family == "two-wave" else Offset
    if type(gait) is not want or robot != robot_wanted:
        return f"holds a {gait.NAME} gait for another robot or family than its job's"
    k = (gait.k_f, gait.k_o) if want is TwoWave else (gait.k, k_o)
    if gait.n_joints != robot_wanted.n_joints or not all(abs(a - b) <= 1e-12 for a, b in zip(k, (k_f, k_o))):
        return "holds a gait of another condition (joints or spatial frequencies) than its job's"
    return None


def margins_fail(margins: dict, optimizer) -> str | None:
    """Why a stored gait's fine-check margins (:func:`gait_numbers`) break the requirements of the
    search that claims it (``optimizer``, its :class:`~omegaturn.design.OptimizeSettings`), or None.

    Parameters
    ----------
    margins : dict
        ``joint_limit_margin_deg`` and ``self_collision_clearance_m``, computed again.
    optimizer : OptimizeSettings
        The search's budget (``min_joint_margin``, ``min_clearance_m``).
    """
    if margins["joint_limit_margin_deg"] < math.degrees(optimizer.min_joint_margin) - 1e-9:
        return f"holds a gait beyond the joint limit (margin {margins['joint_limit_margin_deg']:.4g} deg)"
    if margins["self_collision_clearance_m"] < optimizer.min_clearance_m - 1e-12:
        return f"holds a self-colliding gait (clearance {margins['self_collision_clearance_m']:.4g} m)"
    return None


def run_tasks(tasks, *, workers: int | None = None, cache=None, progress=None, warn=None,
              cache_dir=None, scheduler=None) -> list[dict]:
    """Run tasks (cached), in parallel over ``workers`` processes (default: all cores).

    Parameters
    ----------
    tasks : iterable of :class:`TurnTask`.
    workers : processes (default all cores; 1 runs here).
    cache : :class:`omegaturn._jobs.Cache` or a folder (``cache_dir=`` is the old spelling).
    progress : ``progress(done, total, note)`` after each finished (or reused) task.
    warn : ``warn(line)``: told about each cache entry that was rejected and recomputed.
    scheduler : a Dask cluster (:mod:`omegaturn.cluster`) to run the jobs on (default: the local pool).
    cache_dir : str or pathlib.Path or None
        Deprecated spelling of ``cache`` (a folder).

    Returns
    -------
    list of dict : one row per task, in the order of ``tasks`` (the same condition runs once).
    """
    cache = as_cache(cache if cache is not None else cache_dir)
    return run_jobs(run_task, list(tasks), workers=workers, progress=progress, cache=cache,
                    kind=TASK_KIND, verify=verify_row, warn=warn, scheduler=scheduler)
