"""Open-loop MuJoCo run of a schedule (the robot model and scenes of :mod:`omegaturn.sim`).

The yaw servos are commanded the schedule's blended joint angles at ``sim.control_rate_hz``, one
gait cycle lasting ``sim.period_s``; the pitch joints stay at zero (planar schedules). The heading
is the same mass-weighted mean link orientation as the quasi-static model's, measured from the
backbone sites. Needs the ``sim`` extra (MuJoCo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..gaits.base import Gait
from ..robot import Robot
from .segments import Schedule

__all__ = ["ScheduleStart", "MujocoScheduleRun", "MujocoScheduleSession", "run_schedule_mujoco",
           "turn_closed_loop_mujoco"]


@dataclass(frozen=True)
class ScheduleStart(Gait):
    """The schedule as a gait of its phase (only its shape at phase 0 is read, by ``build_scene``).

    Parameters
    ----------
    n_joints : int
        Joints of the schedule (``schedule.n_joints``).
    schedule : Schedule
        The schedule; its phase is the gait phase (rad), clipped to [0, total_phase].
    """

    n_joints: int
    schedule: Schedule

    def angles(self, tau):
        tau = np.asarray(tau, dtype=float)
        th = self.schedule.angles(np.clip(tau.reshape(-1), 0.0, self.schedule.total_phase))
        return th.reshape(tau.shape + (self.n_joints,))


@dataclass(frozen=True)
class MujocoScheduleRun:
    """t (K,) s, heading (K,) rad (unwrapped), com (K, 2) m, stable.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Time of each control tick (s).
    heading : ndarray, shape (K,)
        Mass-weighted mean link orientation, unwrapped (rad).
    com : ndarray, shape (K, 2)
        Centre of mass (m).
    stable : bool
        The stability monitor never stopped the run.
    message : str
        "ok", or the stability monitor's message.
    wall_s : float
        Wall-clock time of the run (s).
    """

    t: np.ndarray
    heading: np.ndarray
    com: np.ndarray
    stable: bool
    message: str
    wall_s: float

    @property
    def heading_change_deg(self) -> float:
        return math.degrees(float(self.heading[-1] - self.heading[0]))


class MujocoScheduleSession:
    """One MuJoCo scene driven piece by piece: :meth:`advance` commands a schedule's angles over a
    phase interval and records the backbone; the schedule may grow between calls (closed-loop
    turns and plan execution append segments as they go).

    Parameters
    ----------
    schedule : Schedule
        The schedule so far; its shape at phase 0 places the robot in the scene.
    robot : Robot
        The robot (each joint's limit clips its commands).
    environment : Environment or None
        Scene of :mod:`omegaturn.sim` (None: flat ground).
    model : ModelParams or None
        MuJoCo model parameters (None: the defaults).
    sim : SimSettings or None
        Simulation settings (None: the defaults).
    seed : int
        Random seed of the scene.

    Attributes
    ----------
    m, d : mujoco.MjModel, mujoco.MjData
        The scene's model and state (read them, e.g. contacts; step only through :meth:`advance`,
        or advance ``k`` and ``backbone`` as it does).
    mujoco : module
        The ``mujoco`` module.
    sim : SimSettings
        The settings in use.
    yaw : ndarray of int
        Actuator ids of the yaw servos, joint 1 first.
    k : int
        Control ticks done.
    backbone : list of ndarray
        Backbone site positions (S, 3) after settling and after every tick (m).
    stable : bool
        The stability monitor has not stopped the run.
    monitor : StabilityMonitor
        The monitor (its ``texts`` collect MuJoCo's warnings; its ``message`` says why it stopped).
    """

    def __init__(self, schedule, robot, environment=None, model=None, sim=None, seed: int = 0):
        from ..sim import FlatGround, ModelParams, SimSettings, build_scene
        from ..sim.model import mujoco_module
        from ..sim.stability import StabilityMonitor
        self.mujoco = mujoco_module()
        self.robot = robot
        self.sim = SimSettings() if sim is None else sim
        environment = FlatGround() if environment is None else environment
        scene = build_scene(ScheduleStart(schedule.n_joints, schedule), robot, environment,
                            model=ModelParams() if model is None else model, sim=self.sim, seed=seed)
        self.m, self.d, names = scene.model, scene.data, scene.names
        self.yaw = np.array([self.m.actuator(f"servo_{j}").id for j in names.yaw_joints])
        self.bb = np.array([self.m.site(s).id for s in names.backbone_sites])
        bodies = np.array([self.m.body(b).id for b in names.modules])
        settle = scene.layout.settle_s if self.sim.settle_s is None else self.sim.settle_s
        n_settle = int(round(settle / self.sim.timestep_s))
        if n_settle and not scene.layout.failure:
            self.mujoco.mj_step(self.m, self.d, n_settle)
        self.monitor = StabilityMonitor(self.m, self.d, bodies, body_length_m=robot.body_length_m,
                                        escape_bl=self.sim.escape_bl, cycles=1000, failure=scene.layout.failure)
        self.k = 0  # control ticks done
        self.backbone = [self.d.site_xpos[self.bb].copy()]
        self.stable = self.monitor.check(0.0)

    def advance(self, schedule, s_end):
        """Command ``schedule`` from the current time up to schedule phase ``s_end``.

        Parameters
        ----------
        schedule : Schedule
            The schedule (the one given at construction, possibly grown since).
        s_end : float
            Schedule phase (rad) to run to.
        """
        from ..sim.stability import captured_mujoco_warnings
        rate, sub, T = self.sim.control_rate_hz, self.sim.substeps, self.sim.period_s
        n_end = int(round(s_end / (2 * np.pi) * T * rate))
        with captured_mujoco_warnings() as self.monitor.texts:
            while self.k < n_end and self.stable:
                s = min(2 * np.pi * self.k / (rate * T), schedule.total_phase)
                self.d.ctrl[self.yaw] = np.clip(schedule.angles(np.array([s]))[0], -self.robot.limits,
                                                self.robot.limits)
                self.mujoco.mj_step(self.m, self.d, sub)
                self.k += 1
                self.backbone.append(self.d.site_xpos[self.bb].copy())
                self.stable = self.monitor.check(self.k / rate)

    def heading(self):
        """Heading (mass-weighted mean link orientation, unwrapped, rad) at every recorded tick."""
        from ..sim.measure import chain_heading
        return chain_heading(np.array(self.backbone), self.robot.masses)

    def result(self, wall_s):
        """The run so far as a :class:`MujocoScheduleRun`.

        Parameters
        ----------
        wall_s : float
            Wall-clock time to record (s).
        """
        from ..sim.measure import link_poses
        b = np.array(self.backbone)
        _, centre = link_poses(b)
        com = np.einsum("kld,l->kd", centre, self.robot.masses / self.robot.masses.sum())
        t = np.arange(len(b)) / self.sim.control_rate_hz
        return MujocoScheduleRun(t=t, heading=self.heading(), com=com, stable=self.stable,
                                 message=self.monitor.message if not self.stable else "ok", wall_s=wall_s)


def run_schedule_mujoco(schedule: Schedule, robot: Robot, environment=None, *, model=None, sim=None,
                        seed: int = 0) -> MujocoScheduleRun:
    """Run ``schedule`` open loop in MuJoCo (default flat ground) and measure the heading.

    Parameters
    ----------
    schedule : Schedule
        The schedule to command.
    robot : Robot
        The robot (each joint's limit, ``robot.limits``, clips its commands).
    environment : optional
        Scene of :mod:`omegaturn.sim`; default ``FlatGround()``.
    model : ModelParams or None
        MuJoCo model parameters; default ``ModelParams()``.
    sim : SimSettings or None
        Simulation settings (``period_s`` in s, ``control_rate_hz`` in Hz, ...); default ``SimSettings()``.
    seed : int
        Random seed of the scene.

    Returns
    -------
    MujocoScheduleRun
    """
    import time
    wall0 = time.perf_counter()
    sess = MujocoScheduleSession(schedule, robot, environment, model, sim, seed)
    sess.advance(schedule, schedule.total_phase)
    return sess.result(time.perf_counter() - wall0)


def turn_closed_loop_mujoco(angle: float, gait: Gait, robot: Robot, environment=None, *, model=None, sim=None,
                            seed: int = 0, blend: float = 0.25, tol: float = math.radians(1.0),
                            max_cycles: int = 50, medium=None, solver=None, calibration=None):
    """Turn by ``angle`` (rad) in MuJoCo, closing the loop on the measured heading cycle by cycle.

    After each cycle MuJoCo's heading change so far goes to a
    :class:`~omegaturn.schedule.closed_loop.ClosedLoopTurn`, which re-plans the rest of the turn and
    gives the next cycle (or stops). Returns ``(MujocoScheduleRun, schedule run, dict)``; the dict has
    ``cycles`` (one record per cycle: scale, predicted, measured and remaining deg) and ``error_deg``.

    Parameters
    ----------
    angle : float
        Target heading change (rad, counter-clockwise positive).
    gait, robot : Gait, Robot
        The turning gait at full amplitude and the robot.
    environment, model, sim, seed
        As in :func:`run_schedule_mujoco`.
    blend, tol, max_cycles : float, float, int
        Transition length (cycles); stop tolerance (rad, default 1 deg); most cycles run.
    medium, solver : ForceLaw or None, SolverSettings or None
        Friction law and settings of the quasi-static predictions (default Coulomb, SolverSettings()).
    calibration : TurnCalibration or None
        Prior MuJoCo/quasi-static ratio of the predictions (default none).
    """
    import time

    from .closed_loop import ClosedLoopTurn
    wall0 = time.perf_counter()
    ctl = ClosedLoopTurn(angle, gait, robot, medium, solver, blend=blend, tol=tol, max_cycles=max_cycles,
                         calibration=calibration)
    seg = ctl.next_segment()
    sess = MujocoScheduleSession(ctl.schedule(), robot, environment, model, sim, seed)
    h0 = sess.heading()[0]
    while seg is not None:
        sched = ctl.schedule()
        sess.advance(sched, sched.total_phase)
        if not sess.stable:
            break
        seg = ctl.next_segment(float(sess.heading()[-1] - h0))
    run = sess.result(time.perf_counter() - wall0)
    return run, ctl.schedule(), {"cycles": ctl.log, "error_deg": math.degrees((sess.heading()[-1] - h0) - angle)}
