"""One trial in MuJoCo: drive the servos from the controller, measure as the paper does, judge it.

A trial (:func:`run_trial`):

1. builds the robot (:mod:`.model`) and the environment (:mod:`.environments`; the start pose is
   drawn from the trial's seed) into one MjSpec, adds a keyframe ``start`` and compiles it
   (:func:`omegaturn.sim.scene.build_scene`);
2. holds the gait's phase-0 shape while the body settles (``Layout.settle_s``);
3. runs ``cycles`` gait cycles: at every control tick (``control_rate_hz``) it reads the yaw joints'
   torque sensors, asks the :class:`omegaturn.control.AdmittanceController` for joint commands
   (open loop is the same controller with ``compliant=False``), sets the servo targets and steps
   the physics (``timestep_s``) until the next tick;
4. records the backbone points, the 8 markers, joint angles, commands and torques, the controller's
   amplitudes and external torques, and the self- and obstacle-contact counts at every tick, and
   measures the heading of the averaged main body axis (:mod:`.measure`);
5. checks the physics after every tick (:class:`omegaturn.sim.stability.StabilityMonitor`: MuJoCo's
   warnings, NaN, modules leaving the scene); an unstable trial stops there, and its status says so
   (:mod:`.stability`).

Pitch joints are held at zero, unless the gait has a method ``pitch_angles(tau)`` returning
``tau.shape + (N + 1,)`` angles (rad) for the pitch joints ``pitch_0..pitch_N`` (the hook for a
frequency turn's vertical wave).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from .._fsio import atomic_path, write_text
from .._validate import InputError, show
from ..control import AdmittanceController, AdmittanceSettings, nominal_gait, open_loop_ticks
from ..gaits.base import Gait
from ..robot import Robot
from .environments import Environment, FlatGround, Layout
from .measure import chain_heading, link_poses, marker_heading, rotation_per_cycle, stuck_cycles, wedged_ticks
from .model import ModelParams, mujoco_module
from .scene import OPEN_LOOP, SimSettings, build_scene, resolve_sim
from ._ticks import Probes, record_contacts
from ._ticks import _kernels as _tick_kernels
from .stability import StabilityMonitor, UnstableSimulationError, captured_mujoco_warnings, classify_trial

__all__ = ["TrialResult", "run_trial", "flat_baseline", "expected_turn_sign"]


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class TrialResult:
    """One simulated trial. Arrays are sampled at the control ticks (K = cycles * period * rate + 1;
    fewer when the physics went unstable and the trial stopped).

    Parameters
    ----------
    gait, robot, environment, model, control : the trial's inputs (Gait, Robot, Environment, ...)
    settings : SimSettings, the run's time scales and thresholds (also :attr:`sim`)
    seed : int, the seed of the environment's randomness
    layout : Layout, the obstacles and start pose the environment built
    t : ndarray (K,), time since the gait started (s)
    backbone : ndarray (K, N+2, 3), head tip, yaw joints, tail tip (m)
    markers : ndarray (K, M, 3), marker positions (m)
    heading, heading_markers : ndarray (K,), main body axis and the markers' estimate (rad, CCW, unwrapped)
    link_angle : ndarray (K, N+1), link orientations (rad)
    link_centre : ndarray (K, N+1, 2), link centres (m)
    com : ndarray (K, 2), centre of mass (m)
    theta, theta_cmd : ndarray (K, N), measured and commanded yaw angles (rad)
    torque, tau_ext : ndarray (K, N), yaw servo torques and the controller's external torque (N m)
    amplitudes, nominal_amplitudes : ndarray (K, W), wave amplitudes A, and A without compliance (rad)
    self_contacts, obstacle_contacts : ndarray (K,), contact counts (robot-robot, robot-obstacle)
    obstacle_force : ndarray (K,), total normal force on obstacles (N)
    per_cycle_rad : ndarray (cycles,), heading change per cycle (rad; NaN when unstable)
    wall_s : float, wall-clock time of the control loop (s)
    amplitude_names : tuple of str, names of the W amplitudes
    qpos : ndarray (K, nq) or None, MuJoCo's generalized positions (for replay and rendering)
    status, message : str, one of :data:`omegaturn.sim.stability.STATUSES` and why it is not "ok"
    expected_sign : int, the direction the gait should turn (+1 CCW, -1 CW, 0 not judged)
    warnings : dict, MuJoCo's non-zero warning counters by name
    """

    gait: Gait
    robot: Robot
    environment: Environment
    model: ModelParams
    settings: SimSettings
    control: AdmittanceSettings
    seed: int
    layout: Layout
    t: np.ndarray
    backbone: np.ndarray
    markers: np.ndarray
    heading: np.ndarray
    heading_markers: np.ndarray
    link_angle: np.ndarray
    link_centre: np.ndarray
    com: np.ndarray
    theta: np.ndarray
    theta_cmd: np.ndarray
    torque: np.ndarray
    tau_ext: np.ndarray
    amplitudes: np.ndarray
    self_contacts: np.ndarray
    obstacle_contacts: np.ndarray
    obstacle_force: np.ndarray
    per_cycle_rad: np.ndarray
    wall_s: float = 0.0
    amplitude_names: tuple[str, ...] = ()
    nominal_amplitudes: np.ndarray | None = field(default=None, repr=False)
    qpos: np.ndarray | None = field(default=None, repr=False)
    status: str = "ok"
    message: str = ""
    expected_sign: int = 0
    warnings: dict = field(default_factory=dict)

    @property
    def sim(self) -> SimSettings:
        """The trial's :class:`SimSettings` (also ``settings``, the older name)."""
        return self.settings

    @property
    def mode(self) -> str:
        return "compliant" if self.control.compliant else "open-loop"

    @property
    def unstable(self) -> bool:
        return self.status == "unstable"

    @property
    def wrong_way(self) -> bool:
        return self.status == "wrong_way"

    def _checked(self, value):
        if self.unstable:
            raise UnstableSimulationError(f"MuJoCo trial (seed {self.seed}) unstable: {self.message}")
        return value

    @property
    def rotation_deg_per_cycle(self) -> float:
        """Mean heading change per cycle over the trial's cycles (deg, CCW positive). Raises
        :class:`~omegaturn.sim.stability.UnstableSimulationError` for an unstable trial."""
        return self._checked(float(np.degrees(self.per_cycle_rad.mean())))

    @property
    def stuck(self) -> bool:
        """Some cycle turned less than ``stuck_deg`` (False for an unstable trial)."""
        return bool(stuck_cycles(self.per_cycle_rad, math.radians(self.settings.stuck_deg)).any())

    @property
    def wedging_fraction(self) -> float | None:
        """Share of control ticks at the torque limit with no progress in heading
        (:func:`omegaturn.sim.measure.wedged_ticks`); None for an unstable trial."""
        if self.unstable:
            return None
        s = self.settings
        w = wedged_ticks(self.t, self.heading, self.torque, self.model.servo.torque_limit_nm, s.period_s,
                         s.stuck_deg, self.expected_sign)
        return float(w.mean())

    def _motion_metrics(self) -> dict:
        s = self.settings
        if self.unstable:
            return {"rotation_deg_per_cycle": None, "per_cycle_deg": None, "rotation_markers_deg_per_cycle": None,
                    "displacement_bl_per_cycle": None}
        per_m = rotation_per_cycle(self.t, self.heading_markers, s.period_s, s.cycles)
        disp = np.linalg.norm(self.com[-1] - self.com[0]) / s.cycles / self.robot.body_length_m
        return {"rotation_deg_per_cycle": self.rotation_deg_per_cycle,
                "per_cycle_deg": np.degrees(self.per_cycle_rad).tolist(),
                "rotation_markers_deg_per_cycle": float(np.degrees(per_m.mean())),
                "displacement_bl_per_cycle": float(disp)}

    def metrics(self) -> dict:
        """Summary as plain JSON types; the motion numbers are None for an unstable trial."""
        s = self.settings
        motion = self._motion_metrics()
        lim = self.model.servo.torque_limit_nm
        sim_s = s.cycles * s.period_s
        torque = np.abs(self.torque)
        return {
            "rotation_deg_per_cycle": motion["rotation_deg_per_cycle"],
            "per_cycle_deg": motion["per_cycle_deg"],
            "rotation_markers_deg_per_cycle": motion["rotation_markers_deg_per_cycle"],
            "status": self.status,
            "message": self.message,
            "unstable": self.unstable,
            "wrong_way": self.wrong_way,
            "expected_sign": int(self.expected_sign),
            "mujoco_warnings": dict(self.warnings),
            "stuck": self.stuck,
            "stuck_cycles": int(stuck_cycles(self.per_cycle_rad, math.radians(s.stuck_deg)).sum()),
            "displacement_bl_per_cycle": motion["displacement_bl_per_cycle"],
            "self_contact_fraction": float(np.mean(self.self_contacts > 0)),
            "obstacle_contact_fraction": float(np.mean(self.obstacle_contacts > 0)),
            "max_obstacle_force_n": _finite_or_none(self.obstacle_force.max(initial=0.0)),
            "max_abs_torque_nm": _finite_or_none(torque.max()),
            "torque_saturation_fraction": float(np.mean(torque >= 0.99 * lim)),
            "wedging_fraction": self.wedging_fraction,
            "tracking_rms_deg": _finite_or_none(np.degrees(np.sqrt(np.mean((self.theta - self.theta_cmd) ** 2)))),
            "mean_amplitudes_deg": [_finite_or_none(a) for a in np.degrees(self.amplitudes.mean(0))],
            "mode": self.mode,
            "seed": int(self.seed),
            "start": self.layout.to_dict(),
            "wall_s": float(self.wall_s),
            "realtime_factor": float(sim_s / self.wall_s) if self.wall_s > 0 and not self.unstable else None,
        }

    def to_dict(self, *, arrays: bool = False) -> dict:
        from ..io import robot_to_dict
        d = {"metrics": self.metrics(), "gait": self.gait.to_file_dict(), "robot": robot_to_dict(self.robot),
             "environment": self.environment.describe(), "model": self.model.to_dict(),
             "sim": asdict(self.settings), "controller": self.control.to_dict()}
        if arrays:
            d["arrays"] = {k: getattr(self, k).tolist() for k in ARRAYS}
        return d

    def save_json(self, path, *, arrays: bool = False) -> Path:
        """Write :meth:`to_dict` as JSON, atomically.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        arrays : bool
            Include the recorded arrays (:data:`ARRAYS`) as lists.
        """
        return write_text(path, json.dumps(self.to_dict(arrays=arrays), indent=1))

    def save_npz(self, path) -> Path:
        """Write the arrays (and the metrics as JSON text) as a compressed ``.npz``, atomically.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file (``.npz``).
        """
        obst = np.array([[o.x, o.y, o.radius_m, o.z_top_m] for o in self.layout.obstacles]).reshape(-1, 4)
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, obstacles=obst, metrics=json.dumps(self.to_dict()),
                                **{k: getattr(self, k) for k in ARRAYS})
        return Path(path)


#: The recorded arrays of a :class:`TrialResult` (saved by ``save_npz`` and ``to_dict(arrays=True)``).
ARRAYS = ("t", "backbone", "markers", "heading", "heading_markers", "link_angle", "link_centre", "com",
          "theta", "theta_cmd", "torque", "tau_ext", "amplitudes", "self_contacts", "obstacle_contacts",
          "obstacle_force", "per_cycle_rad")
_ARRAYS = ARRAYS  # older private name


def _pitch_commands(gait, tau, n, links=None):
    """Pitch commands for the model's pitch joints, ``tau.shape + (n,)``. ``links``: the link of each
    pitch joint (``RobotNames.pitch_links``) when some links have no pitch joint; the gait's angles
    are then those of links 0..N (or 1..N) and the model's are picked from them. For an array of
    phases the gait is asked once for all of them; a ``pitch_angles`` that does not answer
    ``tau.shape + (angles,)`` with first and last rows equal to its one-phase answers (one that takes
    one phase at a time: refuses an array, answers one phase's angles, or mixes the phases) is
    asked phase by phase, as before."""
    tau = np.asarray(tau, dtype=float)
    f = getattr(gait, "pitch_angles", None)
    if f is None:
        return np.zeros(tau.shape + (n,))
    if tau.ndim:
        try:
            p = np.asarray(f(tau), dtype=float)
            one = [np.asarray(f(np.asarray(x)), dtype=float) for x in (tau.flat[0], tau.flat[-1])]
            whole = (p.ndim == tau.ndim + 1 and p.shape[:tau.ndim] == tau.shape
                     and all(np.array_equal(r, o) for r, o in zip(p.reshape(-1, p.shape[-1])[[0, -1]], one)))
        except Exception:  # the phase-by-phase path below raises what a real error raises
            whole = False
        if not whole:
            return np.array([_pitch_commands(gait, x, n, links) for x in tau.ravel().tolist()]).reshape(tau.shape + (n,))
    else:
        p = np.asarray(f(tau), dtype=float)
    lead, head = tau.shape, np.zeros(tau.shape + (1,))
    if links is not None and len(links) != gait.n_joints + 1:
        full = np.concatenate([head, p], axis=-1) if p.shape == lead + (gait.n_joints,) else p
        if full.shape != lead + (gait.n_joints + 1,):
            raise InputError(f"pitch_angles: expected {gait.n_joints} or {gait.n_joints + 1} angles, "
                             f"got shape {p.shape[tau.ndim:]}")
        return full[..., list(links)]
    if p.shape == lead + (n - 1,):
        # The paper's layout (omegaturn.gaits.frequency, omegaturn.export): N pitch joints, pitch
        # joint i inside link i; the head link's pitch joint of this model is held at zero.
        return np.concatenate([head, p], axis=-1)
    if p.shape != lead + (n,):
        raise InputError(f"pitch_angles: expected {n} angles (pitch joints 0..N) or {n - 1} "
                         f"(pitch joints 1..N), got shape {p.shape[tau.ndim:]}")
    return p


def _new_record(K, N, W, n_markers, nq) -> dict:
    return {k: np.empty(s) for k, s in (
        ("backbone", (K, N + 2, 3)), ("markers", (K, n_markers, 3)), ("theta", (K, N)),
        ("theta_cmd", (K, N)), ("torque", (K, N)), ("tau_ext", (K, N)), ("amplitudes", (K, W)),
        ("nominal", (K, W)), ("self_contacts", (K,)), ("obstacle_contacts", (K,)),
        ("obstacle_force", (K,)), ("qpos", (K, nq)))}


def _simulate_ticks(scene, ctrl, pr: Probes, monitor: StabilityMonitor, sim: SimSettings, robot: Robot):
    """Settle, then run the control loop; returns (records truncated to the ticks done, wall s, stable)."""
    mujoco = mujoco_module()
    m, d, names = scene.model, scene.data, scene.names
    n_pitch = len(names.pitch_joints)
    nominal = ctrl.gait
    pitch_links = names.pitch_links  # a property: computed once, not every tick
    # a gait without pitch angles holds the pitch joints at the zeros set below
    n_pitch_cmd = n_pitch if getattr(nominal, "pitch_angles", None) is not None else 0
    settle = scene.layout.settle_s if sim.settle_s is None else sim.settle_s
    d.ctrl[pr.yaw_act] = scene.theta0
    d.ctrl[pr.pitch_act] = _pitch_commands(nominal, 0.0, n_pitch, names.pitch_links)
    n_settle = int(round(settle / sim.timestep_s))
    if n_settle and not monitor.failure:
        mujoco.mj_step(m, d, n_settle)
    stable = monitor.check(0.0)  # after settling
    rate, sub = sim.control_rate_hz, sim.substeps
    n_ticks = int(round(sim.cycles * sim.period_s * rate))
    rec = _new_record(n_ticks + 1, robot.n_joints, len(ctrl.basis.names), names.n_markers, m.nq)
    force6 = np.zeros(6)
    # MjData's arrays are views of its buffers, fixed for its life: bound once, not per tick.
    sensordata, ctrl_in, site_xpos, qpos = d.sensordata, d.ctrl, d.site_xpos, d.qpos
    torque_adr, yaw_act, pitch_act, bb_ids, mk_ids, yaw_q = (pr.torque_adr, pr.yaw_act, pr.pitch_act, pr.bb_ids,
                                                             pr.mk_ids, pr.yaw_q)
    r_bb, r_mk, r_theta, r_qpos, r_cmd, r_torque, r_ext, r_amp, r_nom = (
        rec[key] for key in ("backbone", "markers", "theta", "qpos", "theta_cmd", "torque", "tau_ext", "amplitudes",
                             "nominal"))
    # The nominal pitch wave, and open loop the whole command, are functions of time alone: computed
    # for every tick at once (the same numbers as tick by tick: tests/test_control.py, test_sim_runner.py).
    times = np.arange(n_ticks + 1) / rate
    pitch = _pitch_commands(nominal, ctrl.phase(times), n_pitch, pitch_links) if n_pitch_cmd else None
    open_loop = not ctrl.settings.compliant
    if open_loop:
        cmds, amps = open_loop_ticks(ctrl, times)
    step = ctrl.step
    kern = _tick_kernels()
    ok, record = kern.state_ok, kern.record_tick
    views = (d.warning.number, qpos, d.qvel, d.xpos, monitor.body_ids, monitor.reference, monitor.limits)
    wall0 = time.perf_counter()
    for k in range(n_ticks + 1):
        t = k / rate
        if k and not ok(*views):  # the state after the last step; the full check words the message
            stable = monitor.check(t)
        tau_meas = sensordata[torque_adr]  # fancy indexing: a copy
        if open_loop:  # step(t, tau_meas) ignores the torques; its deviation and tau_ext stay zero
            cmd, amp = cmds[k], amps[k]
        else:
            cmd = step(t, tau_meas)
            amp = ctrl.amplitudes
        ctrl_in[yaw_act] = cmd
        if n_pitch_cmd:
            ctrl_in[pitch_act] = pitch[k]
        record(k, site_xpos, bb_ids, mk_ids, qpos, yaw_q, cmd, tau_meas, ctrl.tau_ext, amp,
               ctrl.deviation, r_bb, r_mk, r_theta, r_qpos, r_cmd, r_torque, r_ext, r_amp, r_nom)
        record_contacts(rec, k, m, d, pr, force6)
        if not stable or k == n_ticks:
            break
        mujoco.mj_step(m, d, sub)
    wall = time.perf_counter() - wall0
    return {key: v[:k + 1] for key, v in rec.items()}, wall, stable


@lru_cache(maxsize=64)
def _quasistatic_rotation_deg(gait, robot):
    from ..quasistatic import NotConvergedError, simulate
    try:
        return simulate(gait, robot).metrics()["rotation_deg_per_cycle"]
    except (InputError, NotConvergedError):
        return None


def expected_turn_sign(gait: Gait, robot: Robot, *, control: AdmittanceSettings = OPEN_LOOP,
                       stuck_deg: float = 5.0) -> int:
    """The direction a gait should turn: the sign of the quasi-static model's rotation per cycle
    of its nominal gait on flat ground (isotropic Coulomb friction; the sign does not depend on the
    coefficient), or 0 when that rotation is under ``stuck_deg`` (deg) or not available.
    Cached per process.

    Parameters
    ----------
    gait, robot : Gait, Robot (the gait's nominal version under ``control`` is judged)
    control : AdmittanceSettings, only its nominal amplitudes change the gait judged
    stuck_deg : float, rotations per cycle under this (deg) give 0
    """
    rot = _quasistatic_rotation_deg(nominal_gait(gait, control), robot)
    if rot is None or abs(rot) < stuck_deg:
        return 0
    return 1 if rot > 0 else -1


def run_trial(gait: Gait, robot: Robot | None = None, environment: Environment = FlatGround(), *,
              model: ModelParams = ModelParams(), sim: SimSettings | None = None,
              control: AdmittanceSettings = OPEN_LOOP, seed: int = 0, baseline=None,
              expected_sign: int | None = None, settings=None) -> TrialResult:
    """Simulate one trial (see the module docstring).

    Parameters
    ----------
    gait, robot : the gait (and its robot; default ``Robot(n_joints=gait.n_joints)``).
    environment : Environment
    model : ModelParams
    sim : SimSettings
        Time scales and thresholds (``settings=`` is its deprecated alias).
    control : AdmittanceSettings
        ``OPEN_LOOP`` (default) or compliant settings.
    seed : int
        Seeds the environment's randomness (start pose, rocks).
    baseline : (P, N) array or None
        Expected torques for ``torque_reference='baseline'``; computed by :func:`flat_baseline`
        when needed and not given.
    expected_sign : {-1, 0, +1} or None
        The direction the gait should turn, to judge ``"wrong_way"``; None = :func:`expected_turn_sign`.
    settings : SimSettings or None
        Deprecated alias of ``sim``.

    Returns
    -------
    TrialResult
        With ``status`` "ok", "stuck", "wrong_way" or "unstable" (:mod:`omegaturn.sim.stability`).
    """
    sim = resolve_sim(sim, settings)
    robot = Robot(n_joints=gait.n_joints) if robot is None else robot
    if control.compliant and control.torque_reference == "baseline" and baseline is None:
        baseline = flat_baseline(gait, robot, model=model, sim=sim, control=control)
    if expected_sign is None:
        expected_sign = expected_turn_sign(gait, robot, control=control, stuck_deg=sim.stuck_deg)
    elif expected_sign not in (-1, 0, 1):
        raise InputError(f"expected_sign: {show(expected_sign)} is not one of -1, 0, 1")
    scene = build_scene(gait, robot, environment, model=model, sim=sim, control=control, seed=seed)
    ctrl = AdmittanceController(gait, period_s=sim.period_s, theta_max=robot.limits,
                                settings=control, baseline=baseline)
    pr = Probes.of(scene)
    monitor = StabilityMonitor(scene.model, scene.data, pr.body_ids, body_length_m=robot.body_length_m,
                               escape_bl=sim.escape_bl, cycles=sim.cycles, failure=scene.layout.failure)
    with captured_mujoco_warnings() as monitor.texts:
        rec, wall, stable = _simulate_ticks(scene, ctrl, pr, monitor, sim, robot)
    t = np.arange(len(rec["qpos"])) / sim.control_rate_hz
    heading = chain_heading(rec["backbone"], robot.masses)
    ang, centre = link_poses(rec["backbone"])
    com = np.einsum("kld,l->kd", centre, robot.masses / robot.masses.sum())
    per = (rotation_per_cycle(t, heading, sim.period_s, sim.cycles) if stable
           else np.full(sim.cycles, np.nan))
    status, message = classify_trial(per, unstable=not stable, expected_sign=int(expected_sign),
                                     stuck_deg=sim.stuck_deg, message=monitor.message)
    return TrialResult(gait=gait, robot=robot, environment=environment, model=model, settings=sim,
                       control=control, seed=int(seed), layout=scene.layout, t=t, backbone=rec["backbone"],
                       markers=rec["markers"], heading=heading, heading_markers=marker_heading(rec["markers"]),
                       link_angle=ang, link_centre=centre, com=com, theta=rec["theta"],
                       theta_cmd=rec["theta_cmd"], torque=rec["torque"], tau_ext=rec["tau_ext"],
                       amplitudes=rec["amplitudes"], self_contacts=rec["self_contacts"],
                       obstacle_contacts=rec["obstacle_contacts"], obstacle_force=rec["obstacle_force"],
                       per_cycle_rad=per, wall_s=wall, amplitude_names=ctrl.basis.names,
                       nominal_amplitudes=rec["nominal"], qpos=rec["qpos"], status=status, message=message,
                       expected_sign=int(expected_sign), warnings=monitor.warnings())


@lru_cache(maxsize=32)
def _flat_baseline_cached(gait, robot, model, sim, nominal_key):
    control = OPEN_LOOP.with_(nominal_amplitudes_deg=nominal_key)
    s = sim.with_(cycles=2, settle_s=None)
    res = run_trial(gait, robot, FlatGround(), model=model, sim=s, control=control, seed=0, expected_sign=0)
    if res.unstable:
        raise UnstableSimulationError(f"flat-ground baseline unstable: {res.message}")
    P = int(round(s.period_s * s.control_rate_hz))
    return res.torque[P:2 * P].copy()  # the second cycle, past the start-up transient


def flat_baseline(gait: Gait, robot: Robot, *, model: ModelParams = ModelParams(),
                  sim: SimSettings | None = None, control: AdmittanceSettings = OPEN_LOOP,
                  settings=None) -> np.ndarray:
    """Expected yaw servo torques (P, N) N m over one cycle of the (nominal) gait run open loop on
    flat ground, at the P = period * control rate ticks of a cycle (the second of two cycles).
    Cached per process. ``settings=`` is the deprecated alias of ``sim=``.

    Parameters
    ----------
    gait, robot, model : Gait, Robot, ModelParams (the gait's nominal amplitudes under ``control``)
    sim : SimSettings or None, time scales of the run (replaced: two cycles, no settling)
    control : AdmittanceSettings, only its ``nominal_amplitudes_deg`` matter here
    settings : SimSettings or None
    """
    sim = resolve_sim(sim, settings)
    return _flat_baseline_cached(gait, robot, model, sim, control.nominal_amplitudes_deg).copy()
