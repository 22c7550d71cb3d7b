"""A serial snake chain from an MJCF or URDF file, read by MuJoCo's own loader.

Both formats go through ``mujoco.MjSpec.from_file`` (MuJoCo parses URDF natively; static bodies are
kept, ``fusestatic`` off), and the chain is read from the compiled model at its reference pose
``qpos0`` (all joint angles zero), so no XML is parsed here. What the file must be, each rule failing with one line that says what is wrong:

* one body hangs from the world (the head; it may have a free joint) and every body has at most one
  child: a *serial* chain, head first;
* every other joint is revolute (``hinge``) with limits, and its axis is either vertical (a *yaw*
  joint of the planar chain) or horizontal across the body (a *pitch* joint); prismatic, ball, roll
  and tilted joints are refused;
* at least two yaw joints, in a straight horizontal line at zero angles, head to tail;
* every link (the bodies from one yaw joint to the next) has collision geometry, and at most one
  pitch joint (a link of one or two modules, see :class:`omegaturn.robot.Robot`).

What is read: link lengths from the yaw joints' origins (the head and tail links reach the
frontmost and rearmost point of their collision geometry), link widths from the collision geometry
across the body, masses from the bodies' inertials, joint limits from the joint ranges, read to
0.001 deg (a range that is not symmetric gives the smaller side, with a note), pitch joints as ``link_modules`` (held at
zero by planar gaits, driven by the frequency turn). Geoms that collide with nothing
(``contype = conaffinity = 0``, visual only) are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._validate import InputError, show
from ..robot import Robot

__all__ = ["ImportedRobot", "JointInfo", "import_robot", "robot_to_mjcf"]

#: Cosine tolerance of "vertical" and "horizontal across the body" (1e-6 rad of tilt).
AXIS_TOL = 1e-6
#: Straightness tolerance: joint origins off the body line by more than this fraction of the body.
LINE_TOL = 1e-6


@dataclass(frozen=True)
class JointInfo:
    """One revolute joint of the imported chain: its name in the file, ``kind`` ("yaw" or
    "pitch"), the planar link it belongs to (yaw joint ``i`` starts link ``i``), its range (rad)
    and the sign of its axis (+1: +z for yaw, so a positive angle turns the rear CCW from above).

    Parameters
    ----------
    name : str
        The joint's name in the file.
    kind : {"yaw", "pitch"}
        Its role in the chain.
    link : int
        The planar link it belongs to, 0 = head (yaw joint ``i`` starts link ``i``; a pitch joint
        lies in its link).
    lower : float
        Lower end of its range (rad), as in the file.
    upper : float
        Upper end of its range (rad), as in the file.
    sign : int
        +1 or -1: the sign of its axis (for a yaw joint, +1 is +z).
    """

    name: str
    kind: str
    link: int
    lower: float
    upper: float
    sign: int


@dataclass(frozen=True)
class ImportedRobot:
    """The :class:`Robot` read from a file, the joints it was read from and notes.

    Parameters
    ----------
    robot : Robot
        The planar robot (m, kg, rad).
    source : str
        The file's path as given.
    joints : tuple of JointInfo
        The chain's revolute joints, head first (yaw and pitch).
    notes : tuple of str
        Remarks on how the file was read, one line each (e.g. an asymmetric yaw range, of which
        the smaller side is the limit, or a yaw axis along -z).
    """

    robot: Robot
    source: str
    joints: tuple[JointInfo, ...]
    notes: tuple[str, ...] = field(default=())

    @property
    def yaw_joints(self) -> tuple[JointInfo, ...]:
        return tuple(j for j in self.joints if j.kind == "yaw")

    @property
    def pitch_joints(self) -> tuple[JointInfo, ...]:
        return tuple(j for j in self.joints if j.kind == "pitch")


def _name(model, objtype, i, fallback):
    import mujoco
    n = mujoco.mj_id2name(model, objtype, i)
    return n if n else fallback


def _load(path):
    from ..sim.model import mujoco_module
    mujoco = mujoco_module()
    p = Path(path)
    if not p.is_file():
        raise InputError(f"--robot: {show(str(path))}: no such file")
    if p.suffix.lower() == ".mjcf":  # MuJoCo picks its decoder by the suffix (it has none for .mjcf)
        raise InputError(f"--robot: {show(str(path))}: MuJoCo reads MJCF from .xml files only; "
                         "rename the file (or link it) with the .xml suffix")
    from ..sim.stability import captured_mujoco_warnings
    # its warnings collected, not printed nor appended to MUJOCO_LOG.TXT in the current folder
    with captured_mujoco_warnings() as warned:
        try:
            spec = mujoco.MjSpec.from_file(str(p))
            # Keep every body: MuJoCo's URDF reader fuses a root link without a joint into the world
            # (fusestatic), which would take the head link's geometry with it.
            spec.compiler.fusestatic = False
            model = spec.compile()
        except ValueError as e:  # MuJoCo's parse/compile errors
            first = str(e).strip().splitlines()[0] if str(e).strip() else "cannot be read"
            raise InputError(f"--robot: {show(str(path))}: MuJoCo cannot read it: {show(first)}") from None
    if warned:  # e.g. "XML contains a 'NaN'": MuJoCo goes on with a default in its place
        raise InputError(f"--robot: {show(str(path))}: MuJoCo warns: {show(warned[0])}")
    return mujoco, model


#: Farthest a body or geom of an imported robot may lie from the origin (m) in its straight pose.
MAX_EXTENT_M = 1000.0


def import_robot(path) -> ImportedRobot:
    """Read the serial snake chain of an MJCF (``.xml``) or URDF (``.urdf``) file (see the module
    docstring for the rules); a file that breaks one raises an InputError saying what is wrong.

    Parameters
    ----------
    path : str or os.PathLike
        The MJCF (``.xml``) or URDF (``.urdf``) file, read by MuJoCo's own loader.

    Returns
    -------
    ImportedRobot
    """
    mujoco, m = _load(path)
    src = show(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    far = max(float(np.max(np.abs(d.xpos), initial=0.0)), float(np.max(np.abs(d.geom_xpos), initial=0.0)))
    if not far <= MAX_EXTENT_M:  # -1e300 overflowed in the geometry below (numpy's RuntimeWarnings)
        raise InputError(f"{src}: a body or geom lies {far:.3g} m from the origin in the straight pose; "
                         f"at most {MAX_EXTENT_M:g} m")
    chain = _serial_chain(mujoco, m, src)
    joints = _chain_joints(mujoco, m, chain, src)
    anchors, h, n_left = _body_axis(d, joints, src)
    infos, yaw = _classify_joints(mujoco, m, d, joints, h, n_left, src)
    x_yaw = ((anchors - anchors[0]) @ h)[yaw]
    if np.any(np.diff(x_yaw) >= 0):
        raise InputError(f"{src}: the yaw joints are not in order from head to tail")
    link_of_body = np.zeros(len(chain), dtype=int)
    for link, idx in enumerate(yaw, start=1):
        link_of_body[infos[idx][6]:] = link
    link = 0
    for info in infos:  # a joint belongs to the link its body starts (yaw) or lies in (pitch)
        if info[1] == "yaw":
            link += 1
        info[2] = link
    n = len(yaw)
    lengths, widths, mass = _link_extents(m, d, chain, link_of_body, anchors[0], h, n_left, x_yaw, n, src)
    pitch_per_link = np.zeros(n + 1, dtype=int)
    for info in infos:
        if info[1] == "pitch":
            pitch_per_link[info[2]] += 1
    if pitch_per_link.max() > 1:
        i = int(np.argmax(pitch_per_link))
        raise InputError(f"{src}: link {i} holds {pitch_per_link[i]} pitch joints; at most one per "
                         "link is supported")
    limits, notes = _yaw_limits(infos, yaw)
    try:
        robot = _canonical(n, lengths=[_clean(v) for v in lengths], widths=[_clean(v) for v in widths],
                           limits=[_clean_angle(v) for v in limits], masses=[_clean(v) for v in mass],
                           modules=[int(v) + 1 for v in pitch_per_link])
    except InputError as e:
        raise InputError(f"{src}: {e}") from None
    joints_out = tuple(JointInfo(i[0], i[1], i[2], i[3], i[4], i[5]) for i in infos)
    return ImportedRobot(robot=robot, source=str(path), joints=joints_out, notes=tuple(notes))


def _body_name(mujoco, m, b):
    return _name(m, mujoco.mjtObj.mjOBJ_BODY, b, f"body {b}")


def _joint_name(mujoco, m, j):
    return _name(m, mujoco.mjtObj.mjOBJ_JOINT, j, f"joint {j}")


def _serial_chain(mujoco, m, src) -> list[int]:
    """Body ids from the head to the tail; refuses branches and several roots."""
    children = {b: [] for b in range(m.nbody)}
    for b in range(1, m.nbody):
        children[int(m.body_parentid[b])].append(b)
    if len(children[0]) != 1:
        raise InputError(f"{src}: {len(children[0])} bodies hang from the world; a snake is one chain "
                         "(one head body)")
    chain = [children[0][0]]
    while children[chain[-1]]:
        kids = children[chain[-1]]
        if len(kids) > 1:
            raise InputError(f"{src}: body {show(_body_name(mujoco, m, chain[-1]))} has {len(kids)} children "
                             f"({', '.join(_body_name(mujoco, m, k) for k in kids[:3])}): not a serial chain")
        chain.append(kids[0])
    return chain


def _chain_joints(mujoco, m, chain, src) -> list[tuple[int, int]]:
    """(joint id, body index in the chain) of every limited revolute joint, in chain order."""
    joints = []
    for k, b in enumerate(chain):
        for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])):
            t = int(m.jnt_type[j])
            nm = _joint_name(mujoco, m, j)
            if t == mujoco.mjtJoint.mjJNT_FREE:
                if k != 0:
                    raise InputError(f"{src}: joint {show(nm)} is a free joint inside the chain")
                continue
            if t == mujoco.mjtJoint.mjJNT_SLIDE:
                raise InputError(f"{src}: joint {show(nm)} is prismatic; a snake chain has revolute "
                                 "joints only")
            if t == mujoco.mjtJoint.mjJNT_BALL:
                raise InputError(f"{src}: joint {show(nm)} is a ball joint; a snake chain has revolute "
                                 "joints only")
            if not m.jnt_limited[j]:
                raise InputError(f"{src}: joint {show(nm)} has no limits (a revolute joint needs a "
                                 "lower and an upper limit)")
            joints.append((j, k))
    if len(joints) < 2:
        raise InputError(f"{src}: {len(joints)} revolute joints; a snake needs at least 2 yaw joints")
    return joints


def _body_axis(d, joints, src):
    """Joint anchors (J, 3), the unit vector towards the head and the body's left normal; refuses a
    chain that is not straight and horizontal at zero joint angles."""
    anchors = np.array([d.xanchor[j] for j, _ in joints])
    span = anchors[-1] - anchors[0]
    length = float(np.linalg.norm(span))
    if length <= 0:
        raise InputError(f"{src}: the joints all sit at one point; a snake chain runs head to tail")
    h = -span / length  # unit vector towards the head
    if abs(h[2]) > AXIS_TOL:
        raise InputError(f"{src}: the chain is not horizontal at zero joint angles (it rises by "
                         f"{math.degrees(math.asin(min(1.0, abs(h[2])))):.3g} deg)")
    off = anchors - anchors[0] - np.outer((anchors - anchors[0]) @ h, h)
    if np.max(np.linalg.norm(off, axis=1)) > LINE_TOL * length:
        raise InputError(f"{src}: the joint origins are not on one straight line at zero joint angles")
    return anchors, h, np.cross(np.array([0.0, 0.0, 1.0]), h)


def _classify_joints(mujoco, m, d, joints, h, n_left, src):
    """``[name, kind, link, lo, hi, sign, body index]`` per joint and the indices of the yaw joints."""
    z = np.array([0.0, 0.0, 1.0])
    infos, yaw = [], []
    for j, k in joints:
        ax = d.xaxis[j]
        nm = _joint_name(mujoco, m, j)
        if abs(abs(ax @ z) - 1.0) <= AXIS_TOL:
            kind, sign = "yaw", int(np.sign(ax @ z))
        elif abs(ax @ z) <= AXIS_TOL and abs(ax @ h) <= AXIS_TOL:
            kind, sign = "pitch", int(np.sign(ax @ n_left))
        else:
            raise InputError(f"{src}: joint {show(nm)} turns about ({ax[0]:.3g}, {ax[1]:.3g}, {ax[2]:.3g}), "
                             "neither vertical (yaw) nor horizontal across the body (pitch)")
        lo, hi = (float(v) for v in m.jnt_range[j])
        if not lo < 0.0 < hi:
            raise InputError(f"{src}: joint {show(nm)}: range [{math.degrees(lo):.4g}, "
                             f"{math.degrees(hi):.4g}] deg does not contain 0 (the straight pose)")
        infos.append([nm, kind, 0, lo, hi, sign, k])
        if kind == "yaw":
            yaw.append(len(infos) - 1)
    if len(yaw) < 2:
        raise InputError(f"{src}: {len(yaw)} yaw (vertical-axis) joints; a snake needs at least 2")
    return infos, yaw


def _link_extents(m, d, chain, link_of_body, origin, h, n_left, x_yaw, n, src):
    """Lengths (N+1,), widths (N+1,) from the collision geometry, and masses (N+1,) of the links."""
    lo_x, hi_x = np.full(n + 1, np.inf), np.full(n + 1, -np.inf)
    lo_y, hi_y = np.full(n + 1, np.inf), np.full(n + 1, -np.inf)
    mass = np.zeros(n + 1)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    for k, b in enumerate(chain):
        li = link_of_body[k]
        mass[li] += float(m.body_mass[b])
        for g in range(int(m.body_geomadr[b]), int(m.body_geomadr[b] + m.body_geomnum[b])):
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                continue  # visual only
            c, hs = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
            pts = d.geom_xpos[g] + (c + signs * hs) @ d.geom_xmat[g].reshape(3, 3).T
            px, py = (pts - origin) @ h, (pts - origin) @ n_left
            lo_x[li], hi_x[li] = min(lo_x[li], px.min()), max(hi_x[li], px.max())
            lo_y[li], hi_y[li] = min(lo_y[li], py.min()), max(hi_y[li], py.max())
    missing = [i for i in range(n + 1) if not np.isfinite(lo_x[i])]
    if missing:
        raise InputError(f"{src}: link {missing[0]} has no collision geometry (its width is unknown)")
    lengths = np.empty(n + 1)
    lengths[0] = hi_x[0] - x_yaw[0]
    lengths[1:n] = x_yaw[:-1] - x_yaw[1:]
    lengths[n] = x_yaw[-1] - lo_x[n]
    if lengths[0] <= 0 or lengths[n] <= 0:
        end = "head" if lengths[0] <= 0 else "tail"
        raise InputError(f"{src}: the {end} link's collision geometry does not reach beyond its yaw joint")
    return lengths, hi_y - lo_y, mass


def _yaw_limits(infos, yaw):
    """The planar joint limits (rad) of the yaw joints and notes on asymmetric or flipped joints."""
    notes, limits = [], []
    for idx in yaw:
        nm, _, _, lo, hi, sign, _ = infos[idx]
        if not math.isclose(-lo, hi, rel_tol=1e-9):
            notes.append(f"joint {nm}: range [{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg is "
                         f"not symmetric; limit {math.degrees(min(-lo, hi)):.4g} deg used")
        if sign < 0:
            notes.append(f"joint {nm}: axis -z, so its angle is the negative of the planar angle")
        limits.append(min(-lo, hi))
    return limits, notes


def _canonical(n, *, lengths, widths, limits, masses, modules) -> Robot:
    """The Robot with every per-link tuple whose values are all equal given as the uniform value
    (so a uniform file reads back as ``Robot(n_joints=n, ...)`` with no tuples)."""
    kw = {}
    for vals, scalar, tup in ((lengths, "link_length_m", "link_lengths_m"),
                              (widths, "link_width_m", "link_widths_m"),
                              (limits, "theta_max", "joint_limits"),
                              (masses, "link_mass_kg", "link_masses_kg")):
        if all(v == vals[0] for v in vals):
            kw[scalar] = vals[0]
        else:
            kw[tup] = tuple(vals)
    if any(mc != 2 for mc in modules):
        kw["link_modules"] = tuple(modules)
    return Robot(n_joints=n, **kw)


def _clean_angle(v: float) -> float:
    """A joint limit (rad) read to 0.001 deg: MuJoCo's MJCF writer keeps 6 significant digits of
    radians (up to 3e-4 deg off), so limits written from a Robot in whole (or 0.001) degrees read
    back exactly."""
    return math.radians(round(math.degrees(float(v)), 3))


def _clean(v: float) -> float:
    """Round away the last bits of float32-like noise (12 significant digits), so that a file
    written from a Robot reads back as the same Robot."""
    return float(f"{float(v):.12g}")


def robot_to_mjcf(robot: Robot, *, model_name: str = "omegaturn_robot") -> str:
    """MJCF text of ``robot`` as the MuJoCo builder makes it (:func:`omegaturn.sim.model.add_robot`,
    one box per module), with each yaw joint's range set to its limit so that
    :func:`import_robot` reads the same Robot back. MuJoCo's writer keeps 6 significant digits of
    every number, so a Robot whose values need more comes back rounded to that (limits to 0.001
    deg).

    Parameters
    ----------
    robot : Robot
        The robot to write.
    model_name : str
        The MJCF ``<mujoco model=...>`` name.

    Returns
    -------
    str
        The MJCF (XML) text.
    """
    from ..sim.model import ContactParams, add_robot, new_spec
    spec = new_spec(timestep_s=0.01, contact=ContactParams(), model_name=model_name)
    add_robot(spec, robot, joint_range="robot")
    spec.compile()
    return spec.to_xml()
