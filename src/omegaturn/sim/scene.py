"""The settings of a trial and its compiled scene (robot + environment in one MjSpec)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._fsio import write_text
from .._validate import InputError, check_int, check_real, deprecated_alias
from ..control import AdmittanceSettings, nominal_gait
from ..gaits.base import Gait
from ..robot import Robot
from .environments import Environment, FlatGround, Layout
from .model import ModelParams, RobotNames, add_robot, mujoco_module, new_spec, start_qpos

__all__ = ["SimSettings", "Scene", "build_scene", "OPEN_LOOP", "resolve_sim"]

#: Open-loop control: the admittance controller with compliance switched off.
OPEN_LOOP = AdmittanceSettings(compliant=False)


#: Fewest control ticks per gait cycle (a slower rate samples the gait too coarsely to command it).
MIN_TICKS_PER_CYCLE = 8
#: Most physics steps per control tick (100 Hz control at a 1e-6 s time step; a finer step or a slower
#: control rate is a mistake, and 1e-300 s asked MuJoCo for 1e298 steps per tick).
MAX_SUBSTEPS = 10000


@dataclass(frozen=True)
class SimSettings:
    """Time scales of a trial and the thresholds that judge it.

    Parameters
    ----------
    period_s : float
        Gait period (s). The default 10 s keeps the body near the quasi-static regime: peak link
        speeds ~0.1 m/s, accelerations ~0.05 m/s^2, far below the friction deceleration
        mu g ~ 3 m/s^2. In (0, 1e4].
    cycles : int
        Gait cycles per trial (the paper: 3), in [1, 1000].
    timestep_s : float
        Physics time step (s), in (0, 0.05]. 10 ms is stable with the default servos (semi-implicit
        Euler needs omega dt < 2; the servo's omega ~ sqrt(kp / armature) ~ 90 rad/s) and contacts
        (time constant 0.02 s = 2 steps, MuJoCo's guideline), and turns within 1 deg/cycle of 5 ms
        runs (docs/concepts/mujoco.md); it is twice as fast.
    control_rate_hz : float
        Rate at which the controller runs and the servo targets change (Hz); the control period must
        be a whole number of time steps. In (0, 1e4].
    solver_tolerance : float
        MuJoCo's constraint-solver tolerance, in (0, 1e-2].
    stuck_deg : float
        A cycle whose heading changes by less than this (deg) counts as stuck; a trial whose mean
        turn per cycle goes against the expected direction by more than this counts as turning the
        wrong way. In [0, 360].
    settle_s : float or None
        Rest before the gait starts (s); None = the environment's choice.
    escape_bl : float
        A module farther than ``escape_bl`` body lengths from the ground plane, or farther than
        ``escape_bl * (cycles + 1)`` body lengths along x or y from the start, has left the scene:
        the trial is unstable (the gaits move well under one body length per cycle). In (0, 1e6].
    """

    period_s: float = 10.0
    cycles: int = 3
    timestep_s: float = 0.01
    control_rate_hz: float = 50.0
    solver_tolerance: float = 1e-6
    stuck_deg: float = 5.0
    settle_s: float | None = None
    escape_bl: float = 2.0

    def __post_init__(self):
        def real(name, lo, hi, **kw):
            object.__setattr__(self, name, check_real(name, getattr(self, name), lo, hi, **kw))
        real("period_s", 0.0, 1e4, lo_open=True)
        object.__setattr__(self, "cycles", check_int("cycles", self.cycles, 1, 1000))
        real("timestep_s", 0.0, 0.05, lo_open=True)
        real("control_rate_hz", 0.0, 1e4, lo_open=True)
        real("solver_tolerance", 0.0, 1e-2, lo_open=True)
        real("stuck_deg", 0.0, 360.0)
        if self.settle_s is not None:
            real("settle_s", 0.0, 600.0)
        real("escape_bl", 0.0, 1e6, lo_open=True)
        ratio = 1.0 / (self.control_rate_hz * self.timestep_s)
        if not ratio <= MAX_SUBSTEPS:  # inf at 1e-320 Hz (round() overflowed); 1e298 at 1e-300 s
            raise InputError(f"control_rate_hz, timestep_s: {self.control_rate_hz:g} Hz and {self.timestep_s:g} s "
                             f"give {ratio:.3g} time steps per control tick; at most {MAX_SUBSTEPS}")
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise InputError(f"control_rate_hz: the control period 1/{self.control_rate_hz:g} s must be a "
                             f"whole number (>= 1) of time steps of {self.timestep_s:g} s")
        if self.control_rate_hz * self.period_s < MIN_TICKS_PER_CYCLE - 1e-9:  # 0.1 Hz at 2 s: never commanded
            raise InputError(f"control_rate_hz, period_s: {self.control_rate_hz:g} Hz gives "
                             f"{self.control_rate_hz * self.period_s:g} commands per gait cycle of {self.period_s:g} s; "
                             f"at least {MIN_TICKS_PER_CYCLE} (a faster control rate or a longer period)")

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return int(round(1.0 / (self.control_rate_hz * self.timestep_s)))

    def with_(self, **changes) -> "SimSettings":
        return replace(self, **changes)


def resolve_sim(sim, settings, *, stacklevel: int = 3, where: str = "sim") -> SimSettings:
    """The ``sim=`` keyword, accepting the old ``settings=`` as a deprecated alias
    (:func:`omegaturn._validate.deprecated_alias`).

    Parameters
    ----------
    sim : SimSettings or None
        The new keyword's value.
    settings : SimSettings or None
        The deprecated alias's value (warns when given).
    stacklevel : int
        Stack level of the deprecation warning, counted from the caller of this function.
    where : str
        Name of the new keyword in messages.
    """
    return deprecated_alias(sim, settings, name="sim", cls=SimSettings, where=where, stacklevel=stacklevel + 1)


@dataclass
class Scene:
    """A compiled scene: the MjSpec (savable as MJCF), model, data, names and layout.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The spec the model was compiled from.
    model : mujoco.MjModel
        The compiled model.
    data : mujoco.MjData
        Its data, at the start pose.
    names : RobotNames
        Names of the robot's elements.
    layout : Layout
        Obstacles and start pose.
    theta0 : numpy.ndarray
        Start shape, shape (N,) (rad).
    """

    spec: object
    model: object
    data: object
    names: RobotNames
    layout: Layout
    theta0: np.ndarray

    def to_xml(self) -> str:
        """The scene as MJCF text (opens in MuJoCo's viewer; keyframe ``start`` is the start pose)."""
        return self.spec.to_xml()

    def save_mjcf(self, path) -> Path:
        """Write :meth:`to_xml` to ``path`` atomically.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file (``.xml``).
        """
        return write_text(path, self.to_xml(), name="mjcf")


def build_scene(gait: Gait, robot: Robot, environment: Environment = FlatGround(), *,
                model: ModelParams = ModelParams(), sim: SimSettings | None = None,
                control: AdmittanceSettings = OPEN_LOOP, seed: int = 0, settings=None) -> Scene:
    """Build and compile the scene of one trial; the data is at the start pose (keyframe).

    ``settings=`` is the deprecated alias of ``sim=``.

    Parameters
    ----------
    gait : Gait
        The gait (its nominal start shape is the start pose).
    robot : Robot
        The robot; must have the gait's number of joints.
    environment : Environment
        The environment's parameters.
    model : ModelParams
        The MuJoCo model's physical parameters.
    sim : SimSettings or None
        Time step and solver tolerance; None: the defaults.
    control : AdmittanceSettings
        Controller settings (their nominal amplitudes set the start shape).
    seed : int
        Seeds the environment's randomness (start pose, rocks).
    settings : SimSettings or None
        Deprecated alias of ``sim``.
    """
    sim = resolve_sim(sim, settings)
    mujoco = mujoco_module()
    if robot.n_joints != gait.n_joints:
        raise InputError(f"joints: gait has {gait.n_joints} joints but the robot has {robot.n_joints}")
    rng = np.random.default_rng(seed)
    spec = new_spec(timestep_s=sim.timestep_s, contact=model.contact, solver_tolerance=sim.solver_tolerance)
    names = add_robot(spec, robot, model)
    nominal = nominal_gait(gait, control)
    theta0 = np.clip(nominal.angles(np.asarray(0.0)), -robot.limits, robot.limits)
    layout = environment.build(spec, robot, theta0, rng, model)
    # One compile: the keyframe is declared first (MuJoCo fills it with qpos0) and its values,
    # which need the compiled joint addresses, are written into the compiled model and the spec
    # afterwards (the spec's, for to_xml and any later compile). A second compile with the values
    # gave the same model; it took a quarter of a rock-pile scene's build.
    key = spec.add_key(name="start")
    m = spec.compile()
    qpos = start_qpos(m, names, robot, theta0, x=layout.start_xy[0], y=layout.start_xy[1],
                      heading=layout.start_heading, z=layout.start_z)
    ctrl = np.zeros(m.nu)
    for jn, th in zip(names.yaw_joints, theta0):
        ctrl[m.actuator(f"servo_{jn}").id] = th
    key.qpos, key.ctrl = qpos.tolist(), ctrl.tolist()
    kid = m.key("start").id
    m.key_qpos[kid], m.key_ctrl[kid] = qpos, ctrl
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    mujoco.mj_forward(m, d)
    return Scene(spec=spec, model=m, data=d, names=names, layout=layout, theta0=theta0)
