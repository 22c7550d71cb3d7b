"""Running a plan: open loop (the plan's schedule as it is) and closed loop (re-plan from the
measured pose after every step), in MuJoCo or against any pose source.

Closed loop (:func:`run_closed_loop`): before each step the planner (:func:`~.planner.plan_path`)
plans from the measured mean-frame pose to the goal, and only the plan's first step runs: one
forward cycle when it begins with ``forward x c`` (the first cycle of ``forward x c`` *is*
``forward x 1``), else its first primitive (a turn, two to four cycles). So the loop re-plans after
every forward cycle and after every turn. Every step ends in the forward shape, so the next plan
starts from a running forward gait (``from_rest=False``; transitions included). A measured body
that touches a peg is not refused at the start of a re-plan (``check_start=False``); the plan's
primitives must still clear the pegs. It stops at the goal, when no plan is found, at
``max_cycles``, or when it makes no progress (:func:`no_progress`): every re-plan gives the cost to
go (cycles of the plan from the measured pose); a loop whose steps move the body as predicted
lowers it by about one cycle per cycle run, one whose robot does not move keeps it. The loop stops
with ``stopped: no progress ...`` when the cost to go has not fallen below its lowest value so far
(by at least half a cycle) for K cycles run: ``stall_cycles`` (default 10), or twice the longest
step the loop runs (a turn primitive in its from-rest form) when that is more, so that a window
always holds at least two steps and one long turn that goes wrong (offset turns take up to 17
cycles) is not judged alone. Measured against the lowest value so far, not over a sliding window,
the rule lets a loop that loses ground for a while and recovers go on (two closed-loop offset
trials in MuJoCo on flat ground rose by 2 and 8 cycles after a turn and then arrived).
The executor is any callable, so the logic is tested on fake measured poses; the MuJoCo executor
(:class:`MujocoExecutor`) drives one scene, the schedule growing step by step, and counts the
robot's contacts with the pegs at every control tick (MuJoCo's ``data.contact``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..robot import Robot
from ..schedule import Schedule
from ..sim.environments import Environment
from .planner import PlanNotFoundError, Scene, plan_path
from .primitives import Primitive

__all__ = ["StartAt", "ClosedLoopResult", "run_closed_loop", "MujocoExecutor", "first_step", "goal_reached",
           "no_progress"]


@dataclass(frozen=True)
class StartAt(Environment):
    """An environment of :mod:`omegaturn.sim` with the robot's start pose given (the planner's).

    Parameters
    ----------
    inner : Environment
        The scene (its own random start is replaced).
    start : tuple of float
        (x, y, heading) of the mean frame (m, m, rad).
    """

    inner: Environment
    start: tuple

    def build(self, spec, robot, theta0, rng, model):
        lay = self.inner.build(spec, robot, theta0, rng, model)
        return replace(lay, start_xy=(float(self.start[0]), float(self.start[1])),
                       start_heading=float(self.start[2]))


def goal_reached(pose, goal, goal_tol_m: float, heading_tol: float) -> bool:
    """Position within ``goal_tol_m`` and, when ``goal[2]`` is not None, heading within ``heading_tol``.

    Parameters
    ----------
    pose : (x, y, heading) (m, m, rad)
    goal : (x, y, heading or None)
    goal_tol_m : float
    heading_tol : float
        rad.
    """
    if math.hypot(pose[0] - goal[0], pose[1] - goal[1]) > goal_tol_m:
        return False
    return goal[2] is None or abs(math.remainder(pose[2] - goal[2], 2 * math.pi)) <= heading_tol


def first_step(plan, primitives) -> Primitive:
    """The step a closed loop runs of ``plan``: ``forward x 1`` when the plan starts with any
    forward primitive (present in ``primitives``), else the plan's first primitive.

    Parameters
    ----------
    plan : PlanResult
    primitives : sequence of Primitive
    """
    p = plan.primitives[0]
    if p.turn_deg == 0 and p.first is None:
        ones = [q for q in primitives if q.turn_deg == 0 and q.first is None and q.cycles == 1]
        if ones:
            return ones[0]
    return p


def no_progress(history, stall_cycles: float = 10.0, min_drop: float = 0.5) -> str | None:
    """Why a closed loop makes no progress, or None: the re-planned cost to go has not fallen below
    its lowest value so far by ``min_drop`` for ``stall_cycles`` cycles run.

    Parameters
    ----------
    history : sequence of (cycles_run, cost_to_go)
        Before each re-plan: the cycles run so far and the new plan's cost (cycles), in order.
    stall_cycles : float
        K: the cycles run without a new lowest cost to go that stop the loop.
    min_drop : float
        How far (cycles) below the lowest so far a cost to go must be to count as a new lowest.
    """
    if not history:
        return None
    c_best, j_best = history[0]
    for c, j in history[1:]:
        if j <= j_best - min_drop:
            c_best, j_best = c, j
    c_now, j_now = history[-1]
    if c_now - c_best < stall_cycles:
        return None
    return (f"stopped: no progress: the re-planned cost to go ({j_now:g} cycles) has not fallen below its lowest, "
            f"{j_best:g} at {c_best:g} cycles run, for {c_now - c_best:g} cycles (K = {stall_cycles:g})")


@dataclass(frozen=True)
class ClosedLoopResult:
    """What a closed loop did.

    Parameters
    ----------
    reached : bool
        The measured pose reached the goal.
    steps : tuple of Primitive
        The steps run, in order.
    poses : ndarray, shape (M+1, 3)
        Measured pose before the first and after each step (m, m, rad).
    plan_times_s : tuple of float
        Planning time before each step (s).
    cycles : float
        Cycles run.
    message : str
        Why it stopped.
    history : tuple of (float, float)
        Before each re-plan: cycles run so far and the new plan's cost to go (cycles).
    """

    reached: bool
    steps: tuple
    poses: np.ndarray
    plan_times_s: tuple
    cycles: float
    message: str
    history: tuple = ()

    def schedule(self) -> Schedule:
        segs = []
        for p in self.steps:
            segs.extend(p.segments)
        return Schedule(tuple(segs))


def run_closed_loop(start, goal, primitives, scene: Scene, robot: Robot, execute: Callable, *,
                    goal_tol_m: float | None = None, heading_tol: float = math.radians(22.5),
                    max_cycles: float = 200.0, plan_kw: dict | None = None,
                    stall_cycles: float = 10.0) -> ClosedLoopResult:
    """Re-plan from the measured pose before every step (see the module docstring).

    Parameters
    ----------
    start, goal : (x, y, heading) (m, m, rad); ``goal[2]`` None: any heading.
    primitives, scene, robot : as for :func:`~omegaturn.planning.plan_path`.
    execute : callable ``(step: Primitive, first: bool) -> (x, y, heading)``
        Runs one step (its ``start`` form when ``first``) and returns the measured pose after it.
    goal_tol_m, heading_tol : goal tolerances (m; default a quarter body length; rad).
    max_cycles : most cycles run.
    plan_kw : dict or None
        More keywords of ``plan_path`` (e.g. ``weight``, ``resolution_m``).
    stall_cycles : float
        K of the no-progress stop (:func:`no_progress`; raised to twice the longest step the loop
        runs, a turn primitive in its from-rest form); ``math.inf`` turns it off.
    """
    goal_tol_m = 0.25 * robot.body_length_m if goal_tol_m is None else goal_tol_m
    history = []  # (cycles run, cost to go) at each re-plan
    longest = max([p.start.cycles for p in primitives if p.turn_deg != 0] + [1.0])  # the longest step it runs
    stall_cycles = max(stall_cycles, 2 * longest)
    kw = dict(plan_kw or {})
    pose, steps, poses, times, cycles = tuple(float(v) for v in start), [], [tuple(start)], [], 0.0
    message = ""
    while True:
        if goal_reached(pose, goal, goal_tol_m, heading_tol):
            message = "goal reached"
            break
        if cycles >= max_cycles:
            message = f"stopped after {cycles:g} cycles"
            break
        try:
            plan = plan_path(pose, goal, primitives, scene, robot, goal_tol_m=goal_tol_m, heading_tol=heading_tol,
                             from_rest=not steps, check_start=not steps, **kw)
        except PlanNotFoundError as e:
            message = f"no plan from the measured pose: {e}"
            break
        times.append(plan.time_s)
        history.append((cycles, plan.cycles))
        stall = no_progress(history, stall_cycles)
        if stall is not None:
            away = math.hypot(pose[0] - goal[0], pose[1] - goal[1]) / robot.body_length_m
            message = f"{stall}; {away:.2f} BL from the goal"
            break
        step = first_step(plan, primitives)
        ran = step.start if not steps else step
        pose = tuple(float(v) for v in execute(step, not steps))
        steps.append(ran)
        poses.append(pose)
        cycles += ran.cycles
    return ClosedLoopResult(reached=message == "goal reached", steps=tuple(steps), poses=np.array(poses),
                            plan_times_s=tuple(times), cycles=cycles, message=message, history=tuple(history))


@dataclass
class MujocoExecutor:
    """One MuJoCo scene run step by step (needs the ``sim`` extra).

    Parameters
    ----------
    robot : Robot
    environment : Environment
        Scene with the start pose (e.g. :class:`StartAt`).
    first_segments : tuple of Segment
        The schedule's first segments (the start shape is their phase 0).
    start_heading : float
        Heading of the start pose (rad): the measured heading is unwrapped to it.
    sim, model : SimSettings or None, ModelParams or None
    seed : int
    """

    robot: Robot
    environment: Environment
    first_segments: tuple
    start_heading: float
    sim: object = None
    model: object = None
    seed: int = 0
    segments: list = field(default_factory=list, init=False)  # the schedule so far
    contact_ticks: int = field(default=0, init=False)  # control ticks with a body-peg contact
    contacts: int = field(default=0, init=False)  # body-peg contacts summed over the ticks
    ticks: int = field(default=0, init=False)
    t_goal_s: float = field(default=math.nan, init=False)  # first time the COM was within the goal tolerance

    def __post_init__(self):
        from ..schedule.mujoco_run import MujocoScheduleSession
        self.wall0 = time.perf_counter()
        self.segments = list(self.first_segments)
        self.sess = MujocoScheduleSession(Schedule(tuple(self.segments)), self.robot, self.environment, self.model, self.sim,
                             self.seed)
        m = self.sess.m
        names = [m.geom(i).name for i in range(m.ngeom)]
        self.is_robot = np.array([n.startswith("module_") for n in names])
        self.is_obst = np.array([n.startswith(("peg_", "rock_")) for n in names])
        h0 = float(self.sess.heading()[0])
        self.h_offset = 2 * math.pi * round((self.start_heading - h0) / (2 * math.pi))

    def pose(self) -> tuple:
        """The measured mean-frame pose now (COM, mass-weighted mean link orientation)."""
        from ..sim.measure import link_poses
        b = np.asarray(self.sess.backbone[-1])[None]
        _, centre = link_poses(b)
        w = self.robot.masses / self.robot.masses.sum()
        com = np.einsum("ld,l->d", centre[0], w)
        return (float(com[0]), float(com[1]), float(self.sess.heading()[-1]) + self.h_offset)

    def run(self, segments, goal=None, goal_tol_m: float = math.inf):
        """Append ``segments`` and run to the schedule's end (the joint commands of the new ticks
        computed at once); counts the peg contacts at every tick and records the first time the
        COM is within ``goal_tol_m`` of ``goal`` (checked every tenth of a cycle).

        Parameters
        ----------
        segments : sequence of Segment
            The schedule segments to append and run.
        goal : (x, y, heading) or None
            The goal pose (m, m, rad), for the time to goal; None: not recorded.
        goal_tol_m : float
            Distance (m) from the goal that counts as reached.
        """
        from ..sim.stability import captured_mujoco_warnings
        self.segments.extend(segments)
        sched = Schedule(tuple(self.segments))
        S, mj = self.sess, self.sess.mujoco
        rate, T, sub = S.sim.control_rate_hz, S.sim.period_s, S.sim.substeps
        n_end = int(round(sched.total_phase / (2 * np.pi) * T * rate))
        ks = np.arange(S.k, n_end)
        theta = np.clip(sched.angles(np.minimum(2 * np.pi * ks / (rate * T), sched.total_phase)),
                        -self.robot.theta_max, self.robot.theta_max) if len(ks) else np.zeros((0, 1))
        every = max(1, int(round(rate * T / 10)))
        with captured_mujoco_warnings() as S.monitor.texts:
            for j in range(len(ks)):
                if not S.stable:
                    break
                S.d.ctrl[S.yaw] = theta[j]
                mj.mj_step(S.m, S.d, sub)
                S.k += 1
                S.backbone.append(S.d.site_xpos[S.bb].copy())
                S.stable = S.monitor.check(S.k / rate)
                self._count_contacts()
                if goal is not None and math.isnan(self.t_goal_s) and S.k % every == 0:
                    p = self.pose()
                    if math.hypot(p[0] - goal[0], p[1] - goal[1]) <= goal_tol_m:
                        self.t_goal_s = S.k / rate
        return self.pose()

    def _count_contacts(self):
        d = self.sess.d
        nc = d.ncon
        self.ticks += 1
        if nc:
            g1, g2 = d.contact.geom1[:nc], d.contact.geom2[:nc]
            c = int(((self.is_robot[g1] & self.is_obst[g2]) | (self.is_obst[g1] & self.is_robot[g2])).sum())
            self.contacts += c
            self.contact_ticks += c > 0

    @property
    def stable(self) -> bool:
        return self.sess.stable

    def metrics(self, goal, goal_tol_m: float, heading_tol: float) -> dict:
        """Final errors against ``goal`` (BL, deg), success, time to goal (s), peg contacts.

        Parameters
        ----------
        goal : (x, y, heading)
            The goal pose (m, m, rad); heading None: any heading.
        goal_tol_m : float
            Distance (m) from the goal that counts as reached.
        heading_tol : float
            Heading tolerance (rad).
        """
        p = self.pose()
        L = self.robot.body_length_m
        pos = math.hypot(p[0] - goal[0], p[1] - goal[1])
        head = math.degrees(math.remainder(p[2] - goal[2], 2 * math.pi)) if goal[2] is not None else math.nan
        return {"success": bool(self.stable and goal_reached(p, goal, goal_tol_m, heading_tol)),
                "position_error_bl": pos / L, "heading_error_deg": head, "time_to_goal_s": self.t_goal_s,
                "duration_s": self.sess.k / self.sess.sim.control_rate_hz,
                "contact_tick_fraction": self.contact_ticks / max(1, self.ticks), "contacts": self.contacts,
                "stable": bool(self.stable), "message": self.sess.monitor.message if not self.stable else "ok",
                "wall_s": time.perf_counter() - self.wall0}


#: How far past start and goal a plan's rock pile reaches (body lengths).
PILE_MARGIN_BL = 0.6


def mujoco_environment(env: dict, start, robot: Robot, goal=None) -> Environment:
    """The MuJoCo scene of a planner environment (``{"kind": "flat"}``, ``{"kind": "pegboard",
    "spacing_bl": S, "peg_diameter_m": D}`` or ``{"kind": "rockpile"}``), pegs out to 1.5 body
    lengths past start and goal, or a rock pile (:class:`~omegaturn.sim.RockPile`, default rocks)
    poured out to 0.6 body lengths past them (a pile at least as wide as the default one, 1.1 BL;
    each trial pours its own from its seed), the robot at ``start``.

    Parameters
    ----------
    env : dict
    start : (x, y, heading) (m, m, rad)
    robot : Robot
    goal : (x, y, ...) or None
    """
    from ..sim import FlatGround, PegBoard, RockPile
    if env["kind"] == "flat":
        return StartAt(FlatGround(), tuple(start))
    far = max(math.hypot(*start[:2]), 0.0 if goal is None else math.hypot(goal[0], goal[1]))
    if env["kind"] == "rockpile":
        return RockPile(extent_bl=min(20.0, max(1.1, far / robot.body_length_m + PILE_MARGIN_BL)),
                        start=tuple(map(float, start)))
    return StartAt(PegBoard(spacing_bl=env["spacing_bl"], peg_diameter_m=env.get("peg_diameter_m", 0.025),
                            extent_bl=min(20.0, far / robot.body_length_m + 1.5)), tuple(start))


def run_planned_trial(plan, primitives, scene: Scene, robot: Robot, env: dict, *, closed: bool = False,
                      goal_tol_m: float | None = None, heading_tol: float = math.radians(22.5),
                      plan_kw: dict | None = None, sim=None, model=None, seed: int = 0,
                      max_cycles_factor: float = 2.5, stall_cycles: float = 10.0) -> dict:
    """Run ``plan`` in MuJoCo, open loop (its schedule) or closed loop (:func:`run_closed_loop`,
    at most ``max_cycles_factor`` times the plan's cycles), and measure it (:meth:`MujocoExecutor.metrics`;
    closed loop adds the steps, the re-plans' median and max time and why it stopped).

    Parameters
    ----------
    plan : PlanResult
        The plan from the start pose (its goal is the trial's goal).
    primitives, scene, robot : as for :func:`~omegaturn.planning.plan_path`.
    env : dict
        The environment (:func:`mujoco_environment`).
    closed : bool
    goal_tol_m, heading_tol : goal tolerances (m, default a quarter body length; rad).
    plan_kw : dict or None
        Keywords of the re-plans.
    sim, model, seed : MuJoCo settings, model and seed (:class:`MujocoExecutor`).
    max_cycles_factor : float
    stall_cycles : float
        K of the closed loop's no-progress stop (:func:`run_closed_loop`; ``math.inf`` turns it off).
    """
    goal_tol_m = 0.25 * robot.body_length_m if goal_tol_m is None else goal_tol_m
    start, goal = tuple(plan.poses[0]), plan.goal
    environment = mujoco_environment(env, start, robot, goal)
    if not closed:
        sched = plan.schedule()
        ex = MujocoExecutor(robot, environment, sched.segments[:1], start[2], sim=sim, model=model, seed=seed)
        ex.run(sched.segments[1:], goal, goal_tol_m)
        return {"mode": "open", **ex.metrics(goal, goal_tol_m, heading_tol), "cycles": plan.cycles}
    box = {}

    def execute(step, first):
        if first:
            box["ex"] = MujocoExecutor(robot, environment, step.start.segments, start[2], sim=sim, model=model,
                                       seed=seed)
            return box["ex"].run((), goal, goal_tol_m)
        if not box["ex"].stable:
            raise PlanNotFoundError("the MuJoCo run became unstable")
        return box["ex"].run(step.segments, goal, goal_tol_m)

    res = run_closed_loop(start, goal, primitives, scene, robot, execute, goal_tol_m=goal_tol_m,
                          heading_tol=heading_tol, max_cycles=max_cycles_factor * plan.cycles, plan_kw=plan_kw,
                          stall_cycles=stall_cycles)
    if "ex" not in box:
        return {"mode": "closed", "success": False, "message": res.message}
    out = {"mode": "closed", **box["ex"].metrics(goal, goal_tol_m, heading_tol), "cycles": res.cycles,
           "steps": len(res.steps), "stop": res.message, "cost_to_go": [list(h) for h in res.history]}
    if res.plan_times_s:
        out["replan_median_s"] = float(np.median(res.plan_times_s))
        out["replan_max_s"] = float(np.max(res.plan_times_s))
    return out
