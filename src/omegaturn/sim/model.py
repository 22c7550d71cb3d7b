"""The robot as a MuJoCo model, built with MuJoCo's own model-editing API (``mujoco.MjSpec``).

Layout (fixed here, tested in ``tests/test_sim_model.py``):

* The planar chain of :class:`omegaturn.robot.Robot` (``N`` yaw joints, ``N + 1`` links of
  ``robot.lengths``) is kept exactly, so that MuJoCo and the quasi-static model describe the same body.
  Link ``i`` is made of ``robot.modules[i]`` *modules* (1 or 2; 2 by default: boxes
  ``lengths[i] / 2`` long, ``widths[i]`` wide, ``module_height_m`` high) and a two-module link has a
  pitch joint between them, so joints alternate pitch and yaw along the body like the paper's robot
  (section Experiment: 7 cm x 5 cm modules, alternating pitch-yaw rotary joints). Modules are
  numbered from the head; by default module ``2 i`` is the front half of link ``i``, ``2 i + 1``
  its rear half.
* The head module ``module_00`` is the root body (free joint ``root``); every other module is the
  child of the one in front of it. Body frames sit at the front end of each module, at mid height,
  with +x pointing to the head and +z up.
* Joint ``yaw_i`` (``i = 1..N``, hinge about +z) joins link ``i - 1`` and link ``i``: a positive
  angle turns link ``i`` counter-clockwise relative to link ``i - 1`` seen from above, the
  convention of :mod:`omegaturn.robot`. Joint ``pitch_i`` (hinge about the module's +y, for each
  two-module link ``i``; ``i = 0..N`` by default) sits in the middle of link ``i``; planar gaits hold
  it at zero.
* Names: bodies ``module_KK``, geoms ``module_KK_geom``, joints ``root``/``yaw_i``/``pitch_i``,
  actuators ``servo_yaw_i``/``servo_pitch_i``, sensors ``torque_yaw_i``/``torque_pitch_i`` (joint
  actuator torque, N m) and ``angle_yaw_i``/``angle_pitch_i`` (encoder, rad), sites
  ``backbone_j`` (``j = 0..N+1``: head tip, the yaw joints, tail tip, on the body axis) and
  ``marker_k`` (``k = 0..n_markers-1``, on top of the body, like the paper's motion-capture
  markers). Everything is looked up by these names, never by index offsets.

Only :mod:`omegaturn.sim` imports ``mujoco``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import InputError, check_choice, check_int, check_real
from ..robot import Robot, chain_kinematics, mean_frame

__all__ = ["ServoParams", "ContactParams", "ModelParams", "RobotNames", "new_spec", "add_robot",
           "start_qpos", "mujoco_module"]

_DEG = math.pi / 180.0



def mujoco_module():
    """Import ``mujoco`` or fail with one line saying how to install it (the package's first import
    of it, with Ctrl-C held back, is in ``omegaturn/sim/__init__.py``, which runs before this)."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise InputError("mujoco: not installed; install the optional extra with "
                         "`pip install omegaturn[sim]` (or `pip install mujoco`)") from None
    return mujoco


@dataclass(frozen=True)
class ServoParams:
    """Position servo at every joint: ``tau = clip(kp (q_cmd - q) - kv dq, -limit, limit)``.

    The defaults describe a Dynamixel AX-12A-class hobby servo (the module size of the paper's robot,
    5 cm wide, fits this servo family): stall torque 1.5 N m at 12 V and no-load speed 59 rpm
    (6.2 rad/s) from the maker's data sheet. ``kv`` is stall torque / no-load speed, the torque a DC
    motor loses to back-EMF per unit speed; ``kp`` gives the full torque at a 0.1 rad (5.7 deg)
    position error, a stiff but not rigid servo; ``armature`` is the reflected rotor inertia of a
    ~250:1 gearbox (order of magnitude). The torque the servo applies is what its current sensor
    reports, so it is also the joint torque sensor's reading.

    Parameters
    ----------
    kp_nm_per_rad : float
        Proportional gain (N m / rad), in (0, 1e4].
    kv_nm_s_per_rad : float
        Velocity gain (N m s / rad), in [0, 1e3].
    torque_limit_nm : float
        Stall torque (N m), in (0, 1e3].
    armature_kg_m2 : float
        Reflected rotor inertia added to each joint (kg m^2), in [0, 10].
    joint_range_deg : float
        Mechanical range of every joint, +-this value (deg), in (0, 180).
    servo_class : str
        The servo class these numbers describe (a key of :data:`omegaturn.actuators.SERVO_CLASSES`
        for :meth:`from_class`), or ``"custom"``; the defaults are ``"ax12-like"`` (see above).
    """

    kp_nm_per_rad: float = 15.0
    kv_nm_s_per_rad: float = 0.25
    torque_limit_nm: float = 1.5
    armature_kg_m2: float = 0.002
    joint_range_deg: float = 120.0
    servo_class: str = "ax12-like"

    @classmethod
    def from_class(cls, name: str, **overrides) -> "ServoParams":
        """The servo of a registered class (:mod:`omegaturn.actuators`: stall torque, kv = stall
        torque / no-load speed, kp of the maker's default position loop), e.g. ``"xl430"``.

        Parameters
        ----------
        name : str
            A key of :data:`omegaturn.actuators.SERVO_CLASSES`.
        **overrides
            Fields to set instead (``armature_kg_m2``, ``joint_range_deg``, ...).

        Returns
        -------
        ServoParams
        """
        from ..actuators import servo_class
        c = servo_class(name)
        kw = dict(kp_nm_per_rad=c.kp_nm_per_rad, kv_nm_s_per_rad=c.kv_nm_s_per_rad,
                  torque_limit_nm=c.stall_torque_nm, servo_class=c.key)
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self):
        if not isinstance(self.servo_class, str) or not self.servo_class:
            raise InputError("servo_class: expected a non-empty string")
        object.__setattr__(self, "kp_nm_per_rad",
                           check_real("kp_nm_per_rad", self.kp_nm_per_rad, 0.0, 1e4, lo_open=True))
        object.__setattr__(self, "kv_nm_s_per_rad",
                           check_real("kv_nm_s_per_rad", self.kv_nm_s_per_rad, 0.0, 1e3))
        object.__setattr__(self, "torque_limit_nm",
                           check_real("torque_limit_nm", self.torque_limit_nm, 0.0, 1e3, lo_open=True))
        object.__setattr__(self, "armature_kg_m2",
                           check_real("armature_kg_m2", self.armature_kg_m2, 0.0, 10.0))
        object.__setattr__(self, "joint_range_deg",
                           check_real("joint_range_deg", self.joint_range_deg, 0.0, 180.0,
                                      lo_open=True, hi_open=True))


@dataclass(frozen=True)
class ContactParams:
    """Friction and contact solver choices.

    Friction is isotropic Coulomb by default, to compare with the quasi-static model: ``condim=3``
    (normal force plus two tangential components, no torsional or rolling friction) with MuJoCo's
    *elliptic* cone, whose tangential force lies in a circle of radius ``mu`` times the normal force
    (the *pyramidal* cone, a polyhedral approximation, is faster but direction dependent by up to
    ~30 %). MuJoCo's contacts are soft (a spring-damper of time constant ``solref_timeconst_s``
    enforces them), so bodies "creep" a little under a tangential load below the friction limit;
    at the slow default gait speeds every sliding point is far above that creep speed.

    Parameters
    ----------
    ground_friction : float
        Coulomb coefficient between the robot and the ground, in [0, 10].
    obstacle_friction : float
        Coulomb coefficient between the robot and pegs/rocks, in [0, 10].
    self_friction : float
        Coulomb coefficient between two modules of the robot, in [0, 10].
    cone : {"elliptic", "pyramidal"}
    solref_timeconst_s : float
        Contact stiffness as a time constant (s); MuJoCo's default 0.02, in [0.001, 1].
    """

    ground_friction: float = 0.3
    obstacle_friction: float = 0.3
    self_friction: float = 0.3
    cone: str = "elliptic"
    solref_timeconst_s: float = 0.02

    def __post_init__(self):
        for name in ("ground_friction", "obstacle_friction", "self_friction"):
            object.__setattr__(self, name, check_real(name, getattr(self, name), 0.0, 10.0))
        check_choice("cone", self.cone, ("elliptic", "pyramidal"))
        object.__setattr__(self, "solref_timeconst_s",
                           check_real("solref_timeconst_s", self.solref_timeconst_s, 0.001, 1.0))


@dataclass(frozen=True)
class ModelParams:
    """Physical parameters of the MuJoCo robot beyond the planar :class:`~omegaturn.robot.Robot`.

    Masses come from the Robot (``robot.masses``: each link's mass is split equally between its two
    modules, uniform density in each box).

    Parameters
    ----------
    module_height_m : float
        Height of each module box (m), in (0, 1].
    servo : ServoParams or str
        The servo of every yaw joint, and of the pitch joints unless ``pitch_servo`` is given; a
        name (``"xl430"``, a key of :data:`omegaturn.actuators.SERVO_CLASSES`) means
        ``ServoParams.from_class(name)``.
    contact : ContactParams
    n_markers : int
        Motion-capture markers along the backbone (the paper's 8), in [2, 64].
    pitch_servo : ServoParams or str or None
        The servo of the pitch joints (a name as for ``servo``); None (default): the same as
        ``servo``, as in the paper's robot of identical joints. The pitch servos carry the body's
        weight where it bridges or overhangs the rocks, so their stiffness sets how far the body
        sags; see the rock-pile investigation in ``docs/concepts/mujoco.md``.
    """

    module_height_m: float = 0.05
    servo: ServoParams = field(default_factory=ServoParams)
    contact: ContactParams = field(default_factory=ContactParams)
    n_markers: int = 8
    pitch_servo: ServoParams | None = None

    def __post_init__(self):
        object.__setattr__(self, "module_height_m",
                           check_real("module_height_m", self.module_height_m, 0.0, 1.0, lo_open=True))
        if isinstance(self.servo, str):
            object.__setattr__(self, "servo", ServoParams.from_class(self.servo))
        if not isinstance(self.servo, ServoParams):
            raise InputError("servo: expected a ServoParams or a servo class name")
        if isinstance(self.pitch_servo, str):
            object.__setattr__(self, "pitch_servo", ServoParams.from_class(self.pitch_servo))
        if self.pitch_servo is not None and not isinstance(self.pitch_servo, ServoParams):
            raise InputError("pitch_servo: expected None, a ServoParams or a servo class name")
        if not isinstance(self.contact, ContactParams):
            raise InputError("contact: expected a ContactParams")
        object.__setattr__(self, "n_markers", check_int("n_markers", self.n_markers, 2, 64))

    @property
    def pitch_servo_params(self) -> ServoParams:
        """The servo the pitch joints get (``pitch_servo``, or ``servo`` when that is None)."""
        return self.servo if self.pitch_servo is None else self.pitch_servo

    def to_dict(self) -> dict:
        from dataclasses import asdict
        return asdict(self)


@dataclass(frozen=True)
class RobotNames:
    """Names of the robot's elements in the model (see the module docstring).

    Parameters
    ----------
    n_joints : int
        Number of yaw joints ``N``.
    n_markers : int
        Number of heading marker sites along the body.
    link_modules : tuple of int or None
        Modules per link, shape (N + 1,), each 1 or 2; None means 2 for every link.
    """

    n_joints: int
    n_markers: int
    link_modules: tuple[int, ...] | None = None  # modules per link (None: 2 each)

    @property
    def modules_per_link(self) -> tuple[int, ...]:
        return (2,) * (self.n_joints + 1) if self.link_modules is None else tuple(self.link_modules)

    @property
    def first_module(self) -> tuple[int, ...]:
        """Index of the first (front) module of each link (N + 1,)."""
        out, k = [], 0
        for mcount in self.modules_per_link:
            out.append(k)
            k += mcount
        return tuple(out)

    @property
    def pitch_links(self) -> tuple[int, ...]:
        """The link of each pitch joint, in the order of :attr:`pitch_joints`."""
        return tuple(i for i, mcount in enumerate(self.modules_per_link) if mcount == 2)

    @property
    def modules(self) -> tuple[str, ...]:
        return tuple(f"module_{k:02d}" for k in range(sum(self.modules_per_link)))

    @property
    def geoms(self) -> tuple[str, ...]:
        return tuple(f"{b}_geom" for b in self.modules)

    @property
    def yaw_joints(self) -> tuple[str, ...]:
        return tuple(f"yaw_{i}" for i in range(1, self.n_joints + 1))

    @property
    def pitch_joints(self) -> tuple[str, ...]:
        return tuple(f"pitch_{i}" for i in self.pitch_links)

    @property
    def yaw_servos(self) -> tuple[str, ...]:
        return tuple(f"servo_{j}" for j in self.yaw_joints)

    @property
    def pitch_servos(self) -> tuple[str, ...]:
        return tuple(f"servo_{j}" for j in self.pitch_joints)

    @property
    def yaw_torque_sensors(self) -> tuple[str, ...]:
        return tuple(f"torque_{j}" for j in self.yaw_joints)

    @property
    def pitch_torque_sensors(self) -> tuple[str, ...]:
        return tuple(f"torque_{j}" for j in self.pitch_joints)

    @property
    def yaw_angle_sensors(self) -> tuple[str, ...]:
        return tuple(f"angle_{j}" for j in self.yaw_joints)

    @property
    def backbone_sites(self) -> tuple[str, ...]:
        return tuple(f"backbone_{j}" for j in range(self.n_joints + 2))

    @property
    def marker_sites(self) -> tuple[str, ...]:
        return tuple(f"marker_{k}" for k in range(self.n_markers))


def new_spec(*, timestep_s: float, contact: ContactParams, solver_tolerance: float = 1e-6,
             model_name: str = "omegaturn"):
    """An empty MjSpec with our solver options: radians, implicit-fast integrator, Newton solver.

    Parameters
    ----------
    timestep_s : float
        Physics time step (s).
    contact : ContactParams
        Contact choices; its ``cone`` picks the elliptic or pyramidal friction cone.
    solver_tolerance : float
        Tolerance of MuJoCo's Newton solver (dimensionless).
    model_name : str
        The model's name in the MJCF.
    """
    mujoco = mujoco_module()
    spec = mujoco.MjSpec()
    spec.modelname = model_name
    spec.compiler.degree = False  # every angle in this package is in radians
    spec.option.timestep = float(timestep_s)
    # implicitfast treats the servos' velocity gains implicitly: stable at 10 ms steps.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if contact.cone == "elliptic"
                        else mujoco.mjtCone.mjCONE_PYRAMIDAL)
    spec.option.tolerance = float(solver_tolerance)
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.8, 0.8, 0.8],
                             castshadow=False)
    return spec


def _quat_z(angle):
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


def add_robot(spec, robot: Robot, params: ModelParams = ModelParams(), *,
              joint_range: str = "servo") -> RobotNames:
    """Add the robot (straight, head link at the origin along +x) to ``spec``; return the names.
    The start pose is not in the bodies: :func:`start_qpos` (the runner adds keyframe ``start``).

    Parameters
    ----------
    spec : mujoco.MjSpec, the spec to add bodies, joints, actuators and sensors to (:func:`new_spec`)
    robot, params : Robot and ModelParams, the robot and its MuJoCo-specific physical parameters
    joint_range : {"servo", "robot"}
        "servo": ``params.servo.joint_range_deg`` for every joint (the controller clips at the
        robot's limits); "robot": ``robot.limits`` per yaw joint (:func:`~omegaturn.robots.robot_to_mjcf`).
    """
    mujoco = mujoco_module()
    check_choice("joint_range", joint_range, ("servo", "robot"))
    names = RobotNames(robot.n_joints, params.n_markers,
                       None if robot.link_modules is None else robot.modules)
    H = params.module_height_m
    lengths, widths, per_link = robot.lengths, robot.widths, names.modules_per_link
    servo, pitch, contact = params.servo, params.pitch_servo_params, params.contact
    rng = servo.joint_range_deg * _DEG
    yaw_rng = robot.limits if joint_range == "robot" else np.full(robot.n_joints, rng)
    masses = robot.masses
    module_link = [i for i, mc in enumerate(per_link) for _ in range(mc)]
    module_len = [lengths[i] / per_link[i] for i in module_link]
    parent = spec.worldbody.add_body(name=names.modules[0], pos=[0.0, 0.0, H / 2])
    parent.add_freejoint(name="root")
    bodies = [parent]
    colors = ([0.15, 0.35, 0.75, 1.0], [0.25, 0.55, 0.9, 1.0])
    first = names.first_module
    for k in range(len(module_link)):
        link = module_link[k]
        lm, W = float(module_len[k]), float(widths[link])
        if k == 0:
            body = parent
        else:
            body = bodies[-1].add_body(name=names.modules[k], pos=[-float(module_len[k - 1]), 0.0, 0.0])
            if first[link] == k:
                jname, axis, r, js = f"yaw_{link}", [0.0, 0.0, 1.0], float(yaw_rng[link - 1]), servo
            else:
                jname, axis, r, js = f"pitch_{link}", [0.0, 1.0, 0.0], pitch.joint_range_deg * _DEG, pitch
            body.add_joint(name=jname, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, pos=[0.0, 0.0, 0.0],
                           range=[-r, r], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                           armature=js.armature_kg_m2)
            bodies.append(body)
        body.add_geom(name=names.geoms[k], type=mujoco.mjtGeom.mjGEOM_BOX, size=[lm / 2, W / 2, H / 2],
                      pos=[-lm / 2, 0.0, 0.0], mass=float(masses[link] / per_link[link]),
                      friction=[contact.self_friction, 0.0, 0.0], condim=3,
                      solref=[contact.solref_timeconst_s, 1.0], rgba=colors[link % 2])
    # Backbone sites: head tip, yaw joints, tail tip (on the body axis, mid height).
    n_mod = len(module_link)
    spec_sites = [(0, [0.0, 0.0, 0.0])]
    spec_sites += [(first[i], [0.0, 0.0, 0.0]) for i in range(1, robot.n_joints + 1)]
    spec_sites += [(n_mod - 1, [-float(module_len[-1]), 0.0, 0.0])]
    for j, (k, pos) in enumerate(spec_sites):
        bodies[k].add_site(name=names.backbone_sites[j], pos=pos, size=[0.004, 0, 0],
                           rgba=[1, 0.6, 0, 1])
    # Markers evenly spread along the body axis, on top of the modules (the paper's 8 markers).
    if len(set(module_len)) == 1:  # arc length of each module's front
        starts = np.arange(n_mod + 1) * module_len[0]
    else:
        starts = np.concatenate([[0.0], np.cumsum(module_len)])
    for j in range(params.n_markers):
        s = (j + 0.5) / params.n_markers * robot.body_length_m  # arc length from the head tip
        k = min(int(np.searchsorted(starts, s, side="right")) - 1, n_mod - 1)
        bodies[k].add_site(name=names.marker_sites[j], pos=[-(s - starts[k]), 0.0, H / 2],
                           size=[0.006, 0, 0], rgba=[0.9, 0.1, 0.1, 1])
    for jnames, snames, js in ((names.yaw_joints, names.yaw_torque_sensors, servo),
                               (names.pitch_joints, names.pitch_torque_sensors, pitch)):
        for jn, sn in zip(jnames, snames):
            act = spec.add_actuator(name=f"servo_{jn}", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=js.kp_nm_per_rad, kv=js.kv_nm_s_per_rad)
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-js.torque_limit_nm, js.torque_limit_nm]
            spec.add_sensor(name=sn, type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
                            objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=jn)
    for jn in names.yaw_joints + names.pitch_joints:
        spec.add_sensor(name=f"angle_{jn}", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=jn)
    return names


def start_qpos(model, names: RobotNames, robot: Robot, theta0, *, x: float, y: float,
               heading: float, z: float, pitch0=None) -> np.ndarray:
    """Full ``qpos`` that puts the robot in shape ``theta0`` (N,) rad with its centre of mass at
    ``(x, y)`` (m), its averaged main body axis (mass-weighted mean link orientation) at
    ``heading`` (rad, CCW from +x) and its module centres at height ``z`` (m).

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled model the robot was added to.
    names : RobotNames
        The element names :func:`add_robot` returned.
    robot : Robot
        The robot (link geometry and masses, for the centre of mass and the body axis).
    theta0 : array_like
        Yaw joint angles of the start shape, shape (N,) (rad).
    x, y : float
        Position of the centre of mass (m).
    heading : float
        Averaged main body axis (rad, CCW from +x).
    z : float
        Height of the module centres (m).
    pitch0 : array_like or None
        Pitch joint angles, shape (number of pitch joints,) (rad), in the order of
        :attr:`RobotNames.pitch_joints`; None leaves them at zero.
    """
    theta0 = np.asarray(theta0, dtype=float)
    kin = chain_kinematics(theta0[None, :], robot)
    com, mean_ang, _, _ = mean_frame(kin, robot)
    rot = heading - float(mean_ang[0])  # world orientation of the head link
    c, s = math.cos(rot), math.sin(rot)
    tip = np.array([robot.lengths[0] / 2, 0.0]) - com[0]  # head tip relative to the COM, shape frame
    root_xy = np.array([x, y]) + np.array([c * tip[0] - s * tip[1], s * tip[0] + c * tip[1]])
    qpos = np.array(model.qpos0, dtype=float)
    adr = model.joint("root").qposadr[0]
    qpos[adr:adr + 3] = [root_xy[0], root_xy[1], z]
    qpos[adr + 3:adr + 7] = _quat_z(rot)
    for i, jn in enumerate(names.yaw_joints):
        qpos[model.joint(jn).qposadr[0]] = theta0[i]
    if pitch0 is not None:
        for i, jn in enumerate(names.pitch_joints):
            qpos[model.joint(jn).qposadr[0]] = pitch0[i]
    return qpos
