"""Quasi-static motion of a gait over whole cycles: the body velocities of one cycle
(:func:`cycle_twists`), the rotation per cycle of many gaits at once (:func:`rotation_per_cycle`)
and the full motion with its metrics (:func:`simulate`, :class:`SimulationResult`).

The shape repeats every cycle, so the body's motion over a cycle is one SE(2) displacement; the
velocities are solved at the midpoints of ``n_steps`` equal phase steps and integrated by the
exponential map (:mod:`.se2`). Every force law here is rate independent or linear, so the body
velocity per unit *phase* is found from the shape's phase derivative (paper, section Experiment).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validate import InputError, check_int
from ..gaits.base import Gait, phase_grid
from ..media import Coulomb, ForceLaw
from ..robot import Robot, chain_kinematics, joint_limit_margin, mean_frame, self_collision_clearance
from .balance import (CYCLE_BACKENDS, BodyVelocity, cycle_links, have_numba, rescale_twist,
                      solve_body_velocity, solver_argument)
from .elements import body_elements
from .resolution import solve_resolved
from .scaling import length_factor, power_of_two_inverse
from .se2 import compose_steps, se2_compose, se2_exp_steps, se2_inverse
from .settings import GRAVITY, NotConvergedError, SolverSettings

__all__ = ["SimulationResult", "simulate", "rotation_per_cycle", "cycle_twists"]

#: Whether the optimizer's fast path (:func:`rotation_per_cycle`, the exact gradient) polishes.
POLISH_FAST_PATH = False


def _gait_arrays(gaits, tau):
    """Stack angles, rates and supports of one or many gaits: (B?, T, N)."""
    if isinstance(gaits, Gait):
        sup = gaits.support(tau)
        return (*gaits.angles_and_rates(tau), sup)
    pairs = [g.angles_and_rates(tau) for g in gaits]
    th = np.stack([p[0] for p in pairs])
    dth = np.stack([p[1] for p in pairs])
    sups = [g.support(tau) for g in gaits]
    if all(s is None for s in sups):
        sup = None
    else:
        sup = np.stack([np.ones(th.shape[1:-1] + (th.shape[-1] + 1,)) if s is None else s for s in sups])
    return th, dth, sup


def _joint_angle_kernel(law, solver: SolverSettings):
    """The kernel that solves ``law`` straight from the joint angles (:data:`.balance.CYCLE_BACKENDS`,
    mean frame), or None when :func:`cycle_twists` builds the body's elements and solves on them."""
    path = CYCLE_BACKENDS.get((getattr(law, "closed_form", ""), solver.backend))
    return path if path is not None and solver.frame == "mean" and (path is cycle_links or have_numba()) else None


def builds_elements(law, solver: SolverSettings) -> bool:
    """Whether :func:`cycle_twists` solves ``law`` on the body's elements (and returns them), rather
    than in a kernel straight from the joint angles (isotropic Coulomb on the links).

    Parameters
    ----------
    law : ForceLaw
        The medium.
    solver : SolverSettings
        Its backend and frame choose the path.
    """
    return _joint_angle_kernel(law, solver) is None


def cycle_twists(theta_mid, dtheta_mid, robot: Robot, law: ForceLaw, solver: SolverSettings | None = None,
                 support_mid=None, *, settings: SolverSettings | None = None, polish: bool = True):
    """Body velocities at the step midpoints of one cycle, and the elements used.

    Parameters
    ----------
    theta_mid, dtheta_mid : ndarray, shape (..., T, N)
        Joint angles (rad) and their phase rates (rad/rad) at the step midpoints.
    robot : Robot
        The robot.
    law : ForceLaw
        The medium.
    solver : SolverSettings, optional
        Solver settings (default ``SolverSettings()``).
    support_mid : ndarray, shape (..., T, N+1), optional
        Load fraction of each link (None: every link carries its full weight).
    settings : SolverSettings, optional
        Deprecated alias of ``solver``.
    polish : bool
        With the closed-form link kernel (isotropic Coulomb, mean frame): after the residual meets
        ``solver.tol``, go on with full Newton steps to a residual of 1e-13, so that the answer
        does not depend on the path to it (warm or cold starts, compiled or numpy kernel). False
        stops at the tolerance (the solution is then within about ``tol`` relative).

    Returns
    -------
    body_velocity : BodyVelocity
        Body velocities ``xi`` of shape (..., T, 3) per unit phase, residuals, convergence.
    elements : BodyElements or None
        The elements used; None when a compiled path built them internally.
    """
    solver = solver_argument(solver, settings, "cycle_twists")
    path = _joint_angle_kernel(law, solver)
    if path is not None:
        # Dimensionless problem: body length and total weight of order one (see .scaling).
        fl = length_factor(robot.body_length_m)
        fw = power_of_two_inverse(robot.masses.sum() * GRAVITY)
        xi, res = path(theta_mid, dtheta_mid, robot, solver, support_mid, fl, fw, polish)
        return BodyVelocity.checked(rescale_twist(xi, 1.0 / fl), res, solver.tol), None
    el = body_elements(theta_mid, dtheta_mid, robot, n_quad=solver.n_quad, support=support_mid,
                       frame=solver.frame)
    return solve_body_velocity(el, law, solver), el


def rotation_per_cycle(gaits, robot: Robot, law: ForceLaw | None = None,
                       solver: SolverSettings | None = None, *, settings: SolverSettings | None = None,
                       polish: bool = POLISH_FAST_PATH):
    """Rotation per cycle (rad) of one gait or a sequence of gaits (batched), and convergence.

    The rotation of the body frame over a cycle does not depend on the frame, because the shape
    at the end equals the start. The resolution is ``solver.n_steps`` as given (no refinement;
    :func:`simulate` refines). This is the optimizer's fast path.

    Parameters
    ----------
    gaits : Gait or sequence of Gait
        One gait, or B gaits of the same joint count (solved in one batched call).
    robot : Robot
        The robot.
    law : ForceLaw, optional
        The medium (default :class:`~omegaturn.media.Coulomb`).
    solver : SolverSettings, optional
        Solver settings (default ``SolverSettings()``).
    settings : SolverSettings, optional
        Deprecated alias of ``solver``.
    polish : bool
        Solve past the tolerance to a residual of 1e-13 (as :func:`simulate` does; see
        :func:`cycle_twists`). The default, False, stops at ``solver.tol``: the rotation is then
        within about ``tol`` relative of :func:`simulate`'s (measured: 1e-7 deg for the example
        omega turn), and the solve is about 20 % faster.

    Returns
    -------
    rotation : float or ndarray, shape (B,)
        Rotation per cycle (rad, counter-clockwise positive).
    converged : bool or ndarray of bool, shape (B,)
        Whether every time step's balance converged; a False entry's rotation is not a result.

    Examples
    --------
    >>> import numpy as np
    >>> from omegaturn import Offset, Robot, rotation_per_cycle
    >>> gaits = [Offset(n_joints=8, k=1.5, A=0.6, kappa=kappa) for kappa in (-0.2, 0.0, 0.2)]
    >>> rot, ok = rotation_per_cycle(gaits, Robot(n_joints=8))
    >>> rot.shape, bool(ok.all()), bool(rot[0] < 0 < rot[2])   # mirror images turn opposite ways
    ((3,), True, True)
    """
    solver = solver_argument(solver, settings, "rotation_per_cycle")
    law = Coulomb() if law is None else law
    tau = phase_grid(solver.n_steps, midpoints=True)
    th, dth, sup = _gait_arrays(gaits, tau)
    bv, _ = cycle_twists(th, dth, robot, law, solver, sup, polish=polish)
    rot = bv.xi[..., 2].sum(-1) * (2 * np.pi / solver.n_steps)
    return rot, bv.converged.all(-1)


@dataclass(frozen=True)
class SimulationResult:
    """Quasi-static motion of one gait over one or more cycles (made by :func:`simulate`).

    Arrays have K = cycles * n_steps + 1 samples at the step ends; ``n_steps`` is
    ``solver.n_steps``, the resolution actually used.

    Parameters
    ----------
    gait : Gait
        The gait simulated.
    robot : Robot
        The robot.
    medium : ForceLaw
        The force law of the ground.
    solver : SolverSettings
        The solver settings actually used (``n_steps`` after any refinement).
    cycles : int
        Number of gait cycles simulated.
    tau : ndarray, shape (K,)
        Gait phase at the samples (rad, unwrapped).
    theta : ndarray, shape (K, N)
        Joint angles (rad).
    link_angle : ndarray, shape (K, N+1)
        World orientation of each link (rad).
    link_centre : ndarray, shape (K, N+1, 2)
        World position of each link centre (m).
    com : ndarray, shape (K, 2)
        Centre of mass (m).
    heading : ndarray, shape (K,)
        World heading of the averaged main body axis (mass-weighted mean link orientation),
        unwrapped (rad). Its change over a cycle is the turning angle.
    xi : ndarray, shape (cycles * n_steps, 3)
        Body velocity ``(v_x, v_y, omega)`` of the mean frame at the step midpoints, per unit
        phase (m/rad, m/rad, rad/rad).
    residual : ndarray, shape (cycles * n_steps,)
        Relative force/torque residual of each solve.
    clearance : ndarray, shape (K,)
        Self-collision clearance (m), negative for penetration.
    converged : bool
        Whether every time step's balance met the solver's tolerance.
    message : str
        One line on convergence and resolution.
    rotation_rad_per_cycle : float
        Mean rotation of the averaged main body axis per cycle (rad, counter-clockwise
        positive); NaN when not converged.
    displacement_m_per_cycle : float
        Mean centre-of-mass displacement per cycle (m).
    resolved : bool
        False when the body turns more than ``solver.max_step_turn``, or a joint moves more than
        ``solver.max_step_joint``, in one time step, or the rotation per cycle changed by more than
        ``solver.resolution_limit`` from half the time steps (at ``solver.max_steps``).
    max_step_turn_rad : float
        Largest body rotation in one time step (rad).
    max_step_joint_rad : float
        Largest change of a joint angle in one time step (rad).
    """

    gait: Gait
    robot: Robot
    medium: ForceLaw
    solver: SolverSettings
    cycles: int
    tau: np.ndarray
    theta: np.ndarray
    link_angle: np.ndarray
    link_centre: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    xi: np.ndarray
    residual: np.ndarray
    clearance: np.ndarray
    converged: bool
    message: str
    rotation_rad_per_cycle: float = field(repr=False, default=float("nan"))
    displacement_m_per_cycle: float = field(repr=False, default=float("nan"))
    resolved: bool = True
    max_step_turn_rad: float = float("nan")
    max_step_joint_rad: float = float("nan")

    @property
    def settings(self) -> SolverSettings:
        """Deprecated alias of :attr:`solver`."""
        return self.solver

    # -- metrics ------------------------------------------------------------------------------
    @property
    def self_collision(self) -> bool:
        return bool(np.min(self.clearance) < 0)

    @property
    def max_abs_joint_deg(self) -> float:
        return float(np.degrees(np.max(np.abs(self.theta))))

    @property
    def joint_limit_ok(self) -> bool:
        """Every joint within its own limit (``robot.limits``) at every step."""
        return bool(np.min(joint_limit_margin(self.theta, self.robot)) >= -1e-12)

    def _checked(self, value):
        if not self.converged:
            raise NotConvergedError(self.message)
        return value

    @property
    def rotation_deg_per_cycle(self) -> float:
        """Turning angle per cycle (deg, counter-clockwise positive). Raises if not converged."""
        return self._checked(float(np.degrees(self.rotation_rad_per_cycle)))

    @property
    def displacement_bl_per_cycle(self) -> float:
        """Centre-of-mass displacement per cycle in body lengths. Raises if not converged."""
        return self._checked(self.displacement_m_per_cycle / self.robot.body_length_m)

    def metrics(self) -> dict:
        """Summary as plain JSON types; numbers are None when the solve did not converge."""
        ok = self.converged
        return {
            "rotation_deg_per_cycle": float(np.degrees(self.rotation_rad_per_cycle)) if ok else None,
            "displacement_bl_per_cycle": (self.displacement_m_per_cycle / self.robot.body_length_m)
            if ok else None,
            "converged": bool(ok),
            "message": self.message,
            "resolved": bool(self.resolved),
            "max_step_turn_deg": float(np.degrees(self.max_step_turn_rad)),
            "max_step_joint_deg": float(np.degrees(self.max_step_joint_rad)),
            "self_collision": self.self_collision,
            "min_clearance_m": float(np.min(self.clearance)),
            "max_abs_joint_deg": self.max_abs_joint_deg,
            "joint_limit_ok": self.joint_limit_ok,
            "theta_max_deg": self.robot.theta_max_deg,
            "cycles": self.cycles,
            "n_steps": self.solver.n_steps,
            "n_quad": self.solver.n_quad,
            "max_residual": float(np.max(self.residual)),
        }

    def to_dict(self, *, arrays: bool = False) -> dict:
        """Metrics, gait, robot and medium as plain JSON types (and the arrays when asked).

        Parameters
        ----------
        arrays : bool
            Include the arrays (as lists).
        """
        d = {"metrics": self.metrics(), "gait": self.gait.to_file_dict(),
             "robot": self.robot.to_dict(), "medium": self.medium.describe()}
        if arrays:
            d["arrays"] = {
                "tau_rad": self.tau.tolist(), "heading_rad": self.heading.tolist(),
                "com_m": self.com.tolist(), "link_angle_rad": self.link_angle.tolist(),
                "link_centre_m": self.link_centre.tolist(), "theta_rad": self.theta.tolist(),
            }
        return d

    def save_json(self, path, *, arrays: bool = True) -> Path:
        """Write :meth:`to_dict` as JSON (atomically); returns the path.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        arrays : bool
            Include the arrays (as lists).
        """
        from .._fsio import write_text
        return write_text(path, json.dumps(self.to_dict(arrays=arrays), indent=1))

    def save_npz(self, path) -> Path:
        """Write the arrays and the metrics as a compressed ``.npz`` (atomically, no pickle).

        Parameters
        ----------
        path : str or pathlib.Path
            Output file (``.npz``).
        """
        from .._fsio import atomic_path
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, tau=self.tau, theta=self.theta, link_angle=self.link_angle,
                                link_centre=self.link_centre, com=self.com, heading=self.heading,
                                xi=self.xi, residual=self.residual, clearance=self.clearance,
                                metrics=json.dumps(self.metrics()))
        return Path(path)

    def plot(self, **kw):
        """Frames of the motion (delegates to :func:`omegaturn.plots.plot_frames`).

        Parameters
        ----------
        **kw
            Keyword arguments of :func:`omegaturn.plots.plot_frames`.
        """
        from ..plots import plot_frames
        return plot_frames(self, **kw)


def _world_motion(gait, robot, solver, xi, cycles):
    """World poses of the chain at the step ends of ``cycles`` cycles from the body velocities.

    The body starts with its mean frame at the world origin, heading +x, at phase 0. Returns
    ``(tau, theta, link_angle, link_centre, com, heading, clearance)`` (see SimulationResult)."""
    T = solver.n_steps
    h = 2 * np.pi / T
    poses_body = compose_steps(se2_exp_steps(xi, h))  # (T+1, 3) solver's body frame, first cycle
    cycle = poses_body[-1]
    starts = [np.zeros(3)]  # poses over all cycles: cycle^c * poses_body
    for _ in range(cycles - 1):
        starts.append(se2_compose(starts[-1], cycle))
    all_poses = np.concatenate([se2_compose(s[None, :], poses_body[:-1]) for s in starts]
                               + [se2_compose(starts[-1], cycle)[None, :]], 0)
    tau = np.arange(cycles * T + 1) * h
    theta = gait.angles(np.mod(tau, 2 * np.pi))
    kin = chain_kinematics(theta, robot)  # once, for the poses and the clearance
    com_s, mean_s, _, _ = mean_frame(kin, robot)
    if solver.frame == "head":  # body frame in the shape frame at the sample points
        f_org, f_ang = np.zeros_like(com_s), np.zeros_like(mean_s)
    else:
        f_org, f_ang = com_s, mean_s
    # Make the mean frame start at the world origin: world = offset * body-frame pose * frame^-1 * x
    frame_pose = np.concatenate([f_org, f_ang[:, None]], -1)
    mean_pose0 = np.concatenate([com_s[0], [mean_s[0]]])
    offset = se2_compose(np.zeros(3), se2_inverse(se2_compose(se2_inverse(frame_pose[0]), mean_pose0)))
    world_shape = se2_compose(se2_compose(offset[None, :], all_poses), se2_inverse(frame_pose))
    c, s = np.cos(world_shape[:, 2]), np.sin(world_shape[:, 2])
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    link_centre = world_shape[:, None, :2] + np.einsum("kij,klj->kli", R, kin.centre)
    link_angle = world_shape[:, 2:3] + kin.angle
    com = world_shape[:, :2] + np.einsum("kij,kj->ki", R, com_s)
    heading = world_shape[:, 2] + mean_s
    clearance = self_collision_clearance(theta, robot, kin=kin)
    return tau, theta, link_angle, link_centre, com, heading, clearance


def _message(bv, solver, coarse):
    n_bad = int((~bv.converged).sum())
    if n_bad:
        return (f"force balance did not converge at {n_bad} of {solver.n_steps} time steps "
                f"(max relative residual {float(np.max(bv.residual)):.2e} > tol {solver.tol:g})")
    if coarse is not None:
        return f"converged but under-resolved: {coarse}; raise n_steps"
    return "converged"


def simulate(gait: Gait, robot: Robot | None = None, medium: ForceLaw | None = None,
             solver: SolverSettings | None = None, *, cycles: int = 1,
             settings: SolverSettings | None = None) -> SimulationResult:
    """Quasi-static motion of ``gait`` on ``robot`` in ``medium`` (default: Coulomb hard ground).

    The body starts with its mean frame at the world origin, heading +x, at phase 0. The time step
    is refined (``solver.n_steps`` doubled) until the body turns at most ``solver.max_step_turn``
    in one step; a result that stays coarser says so (``resolved`` False, and its message).

    Parameters
    ----------
    gait : Gait
        The gait (radians).
    robot : Robot, optional
        The robot (default: the paper's robot with the gait's joint count).
    medium : ForceLaw, optional
        The ground (default :class:`~omegaturn.media.Coulomb`, the paper's hard ground).
    solver : SolverSettings, optional
        Solver settings (default ``SolverSettings()``: 64 steps per cycle, refined as needed).
    cycles : int
        Number of gait cycles simulated (1 to 10000).
    settings : SolverSettings, optional
        Deprecated alias of ``solver``.

    Returns
    -------
    SimulationResult
        The motion; check ``converged`` (its metrics are NaN otherwise) and ``resolved``.

    Examples
    --------
    >>> from omegaturn import Robot, Serpenoid, simulate
    >>> res = simulate(Serpenoid(n_joints=8, k=1.5, A=0.6), Robot(n_joints=8))
    >>> res.converged, round(abs(res.rotation_deg_per_cycle), 6)   # a plain serpenoid does not turn
    (True, 0.0)
    >>> res.link_centre.shape   # (time, link, xy), m
    (65, 9, 2)
    """
    solver = solver_argument(solver, settings, "simulate")
    robot = Robot(n_joints=gait.n_joints) if robot is None else robot
    if robot.n_joints != gait.n_joints:
        raise InputError(f"joints: gait has {gait.n_joints} joints but the robot has {robot.n_joints}")
    law = Coulomb() if medium is None else medium
    cycles = check_int("cycles", cycles, 1, 10000)
    bv, solver, turn, joint, rot, change = solve_resolved(gait, robot, law, solver, cycle_twists)
    coarse = solver.under_resolved(turn, joint, solver.n_steps, change, rot if np.isfinite(rot) else 0.0)
    tau, theta, link_angle, link_centre, com, heading, clearance = _world_motion(
        gait, robot, solver, bv.xi, cycles)
    T = solver.n_steps
    return SimulationResult(gait=gait, robot=robot, medium=law, solver=solver, cycles=cycles,
                            tau=tau, theta=theta, link_angle=link_angle, link_centre=link_centre,
                            com=com, heading=heading, xi=bv.xi, residual=bv.residual,
                            clearance=clearance, converged=bool(bv.converged.all()),
                            message=_message(bv, solver, coarse),
                            rotation_rad_per_cycle=float(heading[T] - heading[0]),
                            displacement_m_per_cycle=float(np.hypot(*(com[T] - com[0]))),  # no underflow of tiny squares
                            resolved=coarse is None, max_step_turn_rad=turn, max_step_joint_rad=joint)
