"""Quasi-static motion of a whole schedule (segments and transitions), from the public solver pieces.

The paper's model (section Experiment) is rate independent: the body velocity per unit phase follows
from the shape and its phase derivative alone. A schedule is not periodic, so instead of one cycle
repeated (:func:`omegaturn.quasistatic.simulate`) its whole joint trajectory is cut into equal
phase steps, the body velocity of the mean frame is solved at every step midpoint
(:func:`omegaturn.quasistatic.cycle_twists`) and the steps are integrated on SE(2) by the
exponential map (:mod:`omegaturn.quasistatic.se2`). For a one-segment schedule this is the same
computation as ``simulate`` step for step (tested to 1e-9).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._validate import InputError
from ..media import Coulomb, ForceLaw
from ..quasistatic import SolverSettings, compose_steps, cycle_twists, se2_compose, se2_exp_steps, se2_inverse
from ..quasistatic.resolution import max_joint_step
from ..robot import Robot, chain_kinematics, joint_limit_margin, mean_frame, self_collision_clearance
from .segments import Schedule

__all__ = ["ScheduleResult", "simulate_schedule", "swept_area"]


@dataclass(frozen=True)
class ScheduleResult:
    """Quasi-static motion of a schedule.

    Arrays at the K + 1 step ends (schedule phase ``s`` in rad, from 0 to ``total_phase``):

    ``steps_per_cycle`` is the resolution used (refined until the body turns at most
    ``solver.max_step_turn`` per step).

    Parameters
    ----------
    schedule : Schedule
    robot : Robot
    medium : ForceLaw
        The friction law used.
    solver : SolverSettings
        The settings used, ``n_steps`` set to the final ``steps_per_cycle``.
    s : ndarray, shape (K+1,)
        Schedule phase (rad).
    theta : ndarray, shape (K+1, N)
        Joint angles (rad).
    link_angle : ndarray, shape (K+1, N+1)
        World orientation of each link (rad).
    link_centre : ndarray, shape (K+1, N+1, 2)
        World position of each link's centre (m).
    com : ndarray, shape (K+1, 2)
        Centre of mass (m).
    heading : ndarray, shape (K+1,)
        Heading of the mean frame, unwrapped (rad).
    segment : ndarray of int, shape (K+1,)
        Segment index (a transition counts as the segment it leads into).
    transition : ndarray of bool, shape (K+1,)
        Inside a transition.
    clearance : ndarray, shape (K+1,)
        Self-collision clearance (m); negative where links overlap.
    residual : ndarray, shape (K,)
        Relative force/torque residual of each solve.
    converged : bool
        Every time step's force balance converged.
    resolved : bool
        The body turns at most ``solver.max_step_turn``, and no joint moves more than
        ``solver.max_step_joint``, in one step.
    message : str
        "converged", or why not (one line).
    steps_per_cycle : int
        Phase steps per cycle used.
    max_step_turn_rad : float
        Largest body rotation in one step (rad).
    max_step_joint_rad : float
        Largest change of a joint angle in one step (rad).
    """

    schedule: Schedule
    robot: Robot
    medium: ForceLaw
    solver: SolverSettings
    s: np.ndarray
    theta: np.ndarray
    link_angle: np.ndarray
    link_centre: np.ndarray
    com: np.ndarray
    heading: np.ndarray
    segment: np.ndarray
    transition: np.ndarray
    clearance: np.ndarray
    residual: np.ndarray
    converged: bool
    resolved: bool
    message: str
    steps_per_cycle: int
    max_step_turn_rad: float
    max_step_joint_rad: float = float("nan")

    @property
    def heading_change_rad(self) -> float:
        """Heading change from start to end (rad, counter-clockwise positive). Raises if not converged."""
        from ..quasistatic import NotConvergedError
        if not self.converged:
            raise NotConvergedError(self.message)
        return float(self.heading[-1] - self.heading[0])

    @property
    def heading_change_deg(self) -> float:
        return math.degrees(self.heading_change_rad)

    def final_pose(self) -> np.ndarray:
        """(x, y, heading) of the mean frame at the end (m, m, rad), start at the origin heading +x.
        Raises :class:`~omegaturn.quasistatic.NotConvergedError` if a balance did not converge."""
        from ..quasistatic import NotConvergedError
        if not self.converged:
            raise NotConvergedError(self.message)
        return np.array([self.com[-1, 0], self.com[-1, 1], self.heading[-1]])

    def segment_motion(self) -> list[dict]:
        """Heading change (deg) and centre-of-mass displacement (body lengths) of each span."""
        out = []
        for k, sp in enumerate(self.schedule.spans):
            i0 = int(np.searchsorted(self.s, sp.start - 1e-12))
            i1 = int(np.searchsorted(self.s, sp.end - 1e-12))
            i1 = min(i1, len(self.s) - 1)
            out.append({"span": sp.kind, "segment": sp.index, "cycles": sp.length / (2 * math.pi),
                        "heading_change_deg": math.degrees(self.heading[i1] - self.heading[i0]),
                        "displacement_bl": float(np.linalg.norm(self.com[i1] - self.com[i0])
                                                 / self.robot.body_length_m)})
        return out

    def metrics(self) -> dict:
        ok = self.converged
        x, y, h = self.final_pose() if ok else (None, None, None)
        L = self.robot.body_length_m
        return {
            "heading_change_deg": math.degrees(h - self.heading[0]) if ok else None,
            "final_pose": {"x_bl": x / L, "y_bl": y / L, "heading_deg": math.degrees(h)} if ok else None,
            "total_cycles": self.schedule.total_cycles,
            "converged": bool(ok), "resolved": bool(self.resolved), "message": self.message,
            "steps_per_cycle": int(self.steps_per_cycle),
            "max_step_turn_deg": math.degrees(self.max_step_turn_rad),
            "max_step_joint_deg": math.degrees(self.max_step_joint_rad),
            "min_clearance_m": float(np.min(self.clearance)),
            "self_collision": bool(np.min(self.clearance) < 0),
            "max_abs_joint_deg": float(np.degrees(np.max(np.abs(self.theta)))),
            "joint_limit_ok": bool(np.min(joint_limit_margin(self.theta, self.robot)) >= -1e-12),  # each its own
            "theta_max_deg": self.robot.theta_max_deg,
            "spans": self.segment_motion() if ok else None,
        }

    def to_dict(self, *, arrays: bool = False) -> dict:
        from .files import schedule_to_dict
        d = {"metrics": self.metrics(), "schedule": schedule_to_dict(self.schedule, self.robot),
             "medium": self.medium.describe()}
        if arrays:
            d["arrays"] = {"s_rad": self.s.tolist(), "heading_rad": self.heading.tolist(),
                           "com_m": self.com.tolist(), "segment": self.segment.tolist(),
                           "transition": self.transition.tolist(), "theta_rad": self.theta.tolist(),
                           "link_angle_rad": self.link_angle.tolist(),
                           "link_centre_m": self.link_centre.tolist()}
        return d

    def save_json(self, path, *, arrays: bool = True) -> Path:
        from .._fsio import write_text
        return write_text(path, json.dumps(self.to_dict(arrays=arrays), indent=1))


def _twists(schedule, robot, law, solver, steps_per_cycle):
    K = max(1, int(round(schedule.total_cycles * steps_per_cycle)))
    h = schedule.total_phase / K
    s_mid = h * (np.arange(K) + 0.5)
    th, dth = schedule.angles_and_rates(s_mid)
    bv, _ = cycle_twists(th, dth, robot, law, solver, None)
    return bv, K, h


def simulate_schedule(schedule: Schedule, robot: Robot | None = None, medium: ForceLaw | None = None,
                      solver: SolverSettings | None = None) -> ScheduleResult:
    """Quasi-static motion of ``schedule`` (segments and transitions) on ``robot`` in ``medium``.

    The mean frame (centre of mass, mass-weighted mean link orientation) starts at the world origin
    heading +x. The phase step starts at ``2 pi / solver.n_steps`` and is halved (with
    ``solver.refine``, up to ``solver.max_steps`` per cycle) until the body turns at most
    ``solver.max_step_turn`` in one step. Only the mean frame is supported (the solver's default).

    Parameters
    ----------
    schedule : Schedule
        The schedule to simulate.
    robot : Robot or None
        The robot; default ``Robot(n_joints=schedule.n_joints)``. Must have the schedule's joints.
    medium : ForceLaw or None
        Friction law; default isotropic :class:`~omegaturn.media.Coulomb`.
    solver : SolverSettings or None
        Resolution and tolerances (``frame`` must be "mean"); default ``SolverSettings()``.

    Returns
    -------
    ScheduleResult
    """
    solver = SolverSettings() if solver is None else solver
    if not isinstance(schedule, Schedule):
        raise InputError(f"schedule: expected a Schedule, got {type(schedule).__name__}")
    robot = Robot(n_joints=schedule.n_joints) if robot is None else robot
    if robot.n_joints != schedule.n_joints:
        raise InputError(f"joints: the schedule has {schedule.n_joints} joints but the robot has {robot.n_joints}")
    if solver.frame != "mean":
        raise InputError("frame: schedules are simulated in the mean frame only")
    law = Coulomb() if medium is None else medium
    n = solver.n_steps
    while True:
        bv, K, h = _twists(schedule, robot, law, solver, n)
        turn = float(np.max(np.abs(bv.xi[:, 2]))) * h
        s = h * np.arange(K + 1)
        s[-1] = schedule.total_phase
        theta = schedule.angles(s)
        joint = max_joint_step(theta)
        if (not bv.converged.all() or not np.isfinite(turn) or solver.under_resolved(turn, joint, n) is None
                or not solver.refine or 2 * n > solver.max_steps):
            break
        n *= 2
    poses = compose_steps(se2_exp_steps(bv.xi, h))  # (K+1, 3) mean frame in the world
    kin = chain_kinematics(theta, robot)
    com_s, mean_s, _, _ = mean_frame(kin, robot)
    frame = np.concatenate([com_s, mean_s[:, None]], -1)
    shape = se2_compose(poses, se2_inverse(frame))  # world pose of the shape frame
    c, si = np.cos(shape[:, 2]), np.sin(shape[:, 2])
    R = np.stack([np.stack([c, -si], -1), np.stack([si, c], -1)], -2)
    link_centre = shape[:, None, :2] + np.einsum("kij,klj->kli", R, kin.centre)
    link_angle = shape[:, 2:3] + kin.angle
    com = shape[:, :2] + np.einsum("kij,kj->ki", R, com_s)
    heading = shape[:, 2] + mean_s
    clearance = self_collision_clearance(theta, robot, kin=kin)
    spans = schedule.spans
    span_k = schedule.span_index(s)
    kinds = np.array([sp.kind == "transition" for sp in spans])
    n_bad = int((~bv.converged).sum())
    coarse = solver.under_resolved(turn, joint, n)
    resolved = coarse is None
    if n_bad:
        message = (f"force balance did not converge at {n_bad} of {K} time steps (max relative residual "
                   f"{float(np.max(bv.residual)):.2e} > tol {solver.tol:g})")
    elif not resolved:
        message = f"converged but under-resolved: {coarse}"
    else:
        message = "converged"
    return ScheduleResult(schedule=schedule, robot=robot, medium=law, solver=replace(solver, n_steps=n),
                          s=s, theta=theta, link_angle=link_angle, link_centre=link_centre, com=com,
                          heading=heading, segment=schedule.segment_index(s), transition=kinds[span_k],
                          clearance=clearance, residual=bv.residual, converged=n_bad == 0,
                          resolved=resolved, message=message, steps_per_cycle=n, max_step_turn_rad=turn,
                          max_step_joint_rad=joint)


def swept_area(link_centre, link_angle, robot: Robot, *, cell_m: float | None = None) -> float:
    """Area (m^2) of the ground the body covers at some instant: the union of the link rectangles
    over all samples, rasterized on a square grid of ``cell_m`` (default body length / 200).

    Parameters
    ----------
    link_centre : array_like, shape (K, N+1, 2)
        Link centres (m).
    link_angle : array_like, shape (K, N+1)
        Link orientations (rad).
    robot : Robot
        Gives each link's length and width (m).
    cell_m : float or None
        Grid cell side (m); default body length / 200.
    """
    c = np.asarray(link_centre, dtype=float).reshape(-1, 2)
    a = np.asarray(link_angle, dtype=float).reshape(-1)
    n_links = robot.n_links
    if c.shape[0] % n_links or a.shape != c.shape[:1]:
        raise InputError(f"link_centre: expected (K, {n_links}, 2) and link_angle (K, {n_links}), the robot's "
                         f"links, got {np.shape(link_centre)} and {np.shape(link_angle)}")
    # each link its own length and width (the mean link drew paper-16's 7 cm end links 12.4 cm long)
    hls = np.tile(robot.lengths / 2, c.shape[0] // n_links)
    hws = np.tile(robot.widths / 2, c.shape[0] // n_links)
    cell = robot.body_length_m / 200 if cell_m is None else float(cell_m)
    r = float(np.hypot(hls, hws).max())
    lo, hi = c.min(0) - r, c.max(0) + r
    nx, ny = (np.ceil((hi - lo) / cell).astype(int) + 1)
    if nx * ny > 4_000_000:
        raise InputError(f"cell_m: a {nx} x {ny} grid is too fine; give a larger cell")
    xs = lo[0] + cell * (np.arange(nx) + 0.5)
    ys = lo[1] + cell * (np.arange(ny) + 0.5)
    covered = np.zeros((ny, nx), dtype=bool)
    for (cx, cy), ang, hl, hw in zip(c, a, hls, hws):
        ix = slice(max(0, int((cx - r - lo[0]) / cell)), min(nx, int((cx + r - lo[0]) / cell) + 2))
        iy = slice(max(0, int((cy - r - lo[1]) / cell)), min(ny, int((cy + r - lo[1]) / cell) + 2))
        X, Y = np.meshgrid(xs[ix] - cx, ys[iy] - cy)
        ca, sa = math.cos(ang), math.sin(ang)
        u = ca * X + sa * Y
        v = -sa * X + ca * Y
        covered[iy, ix] |= (np.abs(u) <= hl) & (np.abs(v) <= hw)
    return float(covered.sum()) * cell * cell
