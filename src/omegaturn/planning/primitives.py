"""Motion primitives of the lattice planner: forward cycles and turns by angle, simulated whole.

Every primitive starts and ends in the same shape, the forward gait at phase 0 and scale 1. A
forward primitive is ``forward x c``. A turn primitive is the *window* after the first cycle of
``[forward x 1, turn ..., forward x 1]``: its segments are ``[turn ..., forward x 1]``, and the
transition into its first turn segment blends from the forward gait running on, exactly as it does
after any other primitive (every primitive ends in ``forward``). The quasi-static model is
memoryless (the motion over a phase interval depends only on the joint trajectory over it), so a
primitive moves the body by the same SE(2) step wherever it runs, transitions included. At the
start of a plan the robot is at rest in the forward shape, so there a turn primitive runs in its
full form (``Primitive.first``: the leading forward cycle included).

Turning primitives come in three kinds, all chosen to turn by the requested angle over the whole
simulated schedule (transitions included):

* ``omega`` (and any turning gait): :func:`~omegaturn.planning.turn_by_angle` (whole cycles of the
  turning gait, then one cycle at a smaller amplitude);
* ``steered``: the curvature-steered serpenoid, the forward serpenoid with a constant curvature
  offset ``kappa`` on every joint (Hirose's steering; eq. (5)), for the fewest cycles at
  ``|kappa| <= kappa_max``, ``kappa`` found by Brent's method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._validate import InputError, check_real
from ..gaits import Serpenoid, TwoWave
from ..gaits.base import Gait
from ..media import ForceLaw
from ..quasistatic import SolverSettings, se2_compose, se2_inverse
from ..robot import Robot
from ..schedule import Schedule, Segment, simulate_schedule
from .turn import turn_by_angle

__all__ = ["Primitive", "build_primitives", "default_forward_gait", "mujoco_forward_gait", "channel_forward_gait",
           "steered_turn"]


def default_forward_gait(robot: Robot) -> Serpenoid:
    """Serpenoid k = 1.25, A = min(80 deg, 0.9 theta_max): on isotropic Coulomb friction the
    fastest of a 5 x 5 grid of serpenoids (k 0.75..2, A 20..80 deg) without self-collision,
    0.067 body lengths per cycle on the default robot.

    Parameters
    ----------
    robot : Robot
        Gives the number of joints and ``theta_max`` (rad).
    """
    return Serpenoid(robot.n_joints, k=1.25, A=min(math.radians(80), 0.9 * robot.theta_max))


def mujoco_forward_gait(robot: Robot) -> Serpenoid:
    """Serpenoid k = 0.75, A = min(50 deg, 0.9 theta_max): the forward gait for plans run in MuJoCo.

    On flat ground MuJoCo's motion of the planner's default forward gait (k 1.25, A 80 deg) is not
    the quasi-static model's (0.0016 against 0.067 BL per cycle: the ground carries MuJoCo's box
    chain on a few corners, not evenly as the model assumes). Of the 42 serpenoids of
    ``benchmarks/bench_forward_gait.py`` (k 0.75..2, A 30..90 deg, default robot, model and
    ``SimSettings``) this is the one
    :func:`~omegaturn.studies.forward_agreement.pick_forward_gait` picks: the fastest whose MuJoCo
    displacement per cycle is within a quarter of the predicted vector (measured: 0.033 against
    0.032 BL per cycle, both about 150 deg from the heading, i.e. mostly backwards; error 0.15).
    Measured on the default robot only; for another robot run the study.

    Parameters
    ----------
    robot : Robot
        Gives the number of joints and ``theta_max`` (rad).
    """
    return Serpenoid(robot.n_joints, k=0.75, A=min(math.radians(50), 0.9 * robot.theta_max))


def channel_forward_gait(robot: Robot, width_m: float, medium: ForceLaw | None = None,
                         solver: SolverSettings | None = None) -> tuple[Serpenoid, dict]:
    """The fastest serpenoid (k in 1.25, 1.5; A in 40..80 deg by 10) whose swept band, link width
    included, is at most ``width_m`` wide across its direction of motion: the one that fits a
    straight channel of the peg board. Returns ``(gait, record)``: the record gives the band width
    (m), speed (BL/cycle), the drift (deg: the motion's direction left of the heading) and
    ``offset_m``, the band's centre left of the start centre of mass across the motion (m): a body
    that starts ``offset_m`` right of a channel's centre line, heading ``drift`` right of it, keeps
    its swept band centred in the channel. Raises InputError when none fits.

    Parameters
    ----------
    robot : Robot
    width_m : float
        Free width of the channel (m): row gap of the pegs less one peg diameter.
    medium : ForceLaw or None
        Friction law (default Coulomb).
    solver : SolverSettings or None
    """
    best = None
    for k in (1.25, 1.5):
        for a_deg in (40, 50, 60, 70, 80):
            g = Serpenoid(robot.n_joints, k=k, A=min(math.radians(a_deg), 0.9 * robot.theta_max))
            res = simulate_schedule(Schedule((Segment(g, 2),)), robot, medium, solver)
            d = res.final_pose() / 2
            ang = math.atan2(d[1], d[0])
            u = (robot.lengths / 2)[:, None] * np.stack([np.cos(res.link_angle), np.sin(res.link_angle)], -1)
            pts = np.concatenate([res.link_centre - u, res.link_centre + u]).reshape(-1, 2)
            perp = -math.sin(ang) * pts[:, 0] + math.cos(ang) * pts[:, 1]
            band = float(perp.max() - perp.min()) + float(robot.widths.max())  # the widest link
            speed = math.hypot(d[0], d[1])
            if band <= width_m and (best is None or speed > best[1]):
                best = (g, speed, {"k": k, "A_deg": a_deg, "band_m": band, "speed_bl_per_cycle":
                                   speed / robot.body_length_m, "drift_deg": math.degrees(ang),
                                   "offset_m": float(perp.max() + perp.min()) / 2})
    if best is None:
        raise InputError(f"env: no forward serpenoid fits the {width_m * 100:.1f} cm channels of this board "
                         "(give --forward)")
    return best[0], best[2]


@dataclass(frozen=True)
class Primitive:
    """One motion primitive: its segments, the SE(2) step of the mean frame (m, m, rad) in the
    frame where it starts, its cost (cycles) and its links over time in that frame.

    Parameters
    ----------
    name : str
        E.g. "forward x4", "turn +90".
    segments : tuple of Segment
        The primitive's schedule piece.
    delta : tuple of float
        SE(2) step (dx, dy, dheading) of the mean frame in its start frame (m, m, rad).
    cycles : float
        Cost: the piece's length (cycles).
    links : ndarray, shape (S, 2, 2)
        Both end points of the link segments that cover the body's motion, in the start frame (m):
        first every link at the start (the start shape), then each link at sub-steps of the
        simulated motion close enough that no point of it moves more than ``sweep_step_m``
        between two (:func:`swept_links`).
    turn_deg : float
        Requested turn (deg; 0 for a forward primitive).
    first : Primitive or None
        The form run from rest at the start of a plan (leading forward cycle included); None when
        it is the same.
    pads : ndarray, shape (S,)
        The clearance each segment needs beyond the planner's margin (m): half its link's width
        plus half ``sweep_step_m`` (every point of the swept body is within that of a segment).
    """

    name: str
    segments: tuple
    delta: tuple
    cycles: float
    links: np.ndarray = field(repr=False, compare=False)
    turn_deg: float = 0.0
    first: "Primitive | None" = field(default=None, repr=False, compare=False)
    pads: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def ends(self):
        """The links' two end points as contiguous (S, 2) arrays (for the compiled test)."""
        e = self.__dict__.get("_ends")
        if e is None:
            e = (np.ascontiguousarray(self.links[:, 0]), np.ascontiguousarray(self.links[:, 1]))
            object.__setattr__(self, "_ends", e)
        return e

    @property
    def reach_m(self) -> float:
        """Farthest link end point from the primitive's start (m)."""
        r = self.__dict__.get("_reach")
        if r is None:
            r = float(np.max(np.linalg.norm(self.links.reshape(-1, 2), axis=-1)))
            object.__setattr__(self, "_reach", r)
        return r

    @property
    def pad_max(self) -> float:
        """The largest of :attr:`pads` (m)."""
        return float(self.pads.max())

    @property
    def start(self) -> "Primitive":
        """The form to run from rest (``first`` or itself)."""
        return self if self.first is None else self.first

    def mirrored(self) -> "Primitive":
        """The mirror image (y -> -y): every segment's scale negated, the step and links reflected."""
        segs = tuple(Segment(s.gait, s.cycles, scale=-s.scale, blend=s.blend, label=s.label) for s in self.segments)
        links = self.links.copy()
        links[..., 1] *= -1
        dx, dy, dth = self.delta
        return Primitive(self.name.replace("+", "#").replace("-", "+").replace("#", "-"), segs, (dx, -dy, -dth),
                         self.cycles, links, -self.turn_deg,
                         None if self.first is None else self.first.mirrored(), self.pads)


def swept_links(link_centre, link_angle, robot: Robot, frame, step_m: float):
    """Link segments covering the motion of every link (simulated steps ``link_centre`` (K+1, L, 2)
    and ``link_angle`` (K+1, L), m and rad) in ``frame`` (x, y, heading of the frame, m, m, rad):
    the start shape, then each link's pose interpolated (centre and angle linearly) within each
    step at so many sub-steps that none of its points moves more than ``step_m`` between two (a
    point of a link at distance r <= h from its centre moves at most |dc| + h |da| over a step).
    Any point the links pass over is then within ``step_m / 2`` of a segment. Returns
    ``(segments (S, 2, 2), link index (S,))``."""
    inv = se2_inverse(np.asarray(frame, dtype=float))
    c, s = math.cos(inv[2]), math.sin(inv[2])
    cen = link_centre @ np.array([[c, -s], [s, c]]).T + inv[:2]
    ang = np.unwrap(link_angle, axis=0) + inv[2]
    h = robot.lengths / 2
    dc, da = np.diff(cen, axis=0), np.diff(ang, axis=0)
    n = np.maximum(1, np.ceil((np.linalg.norm(dc, axis=-1) + h * np.abs(da)) / step_m)).astype(int).ravel()
    first = np.repeat(np.arange(n.size), n)  # (step, link) of each sub-sample, then its fraction
    f = (np.arange(first.size) - np.repeat(np.cumsum(n) - n, n)) / n[first]
    L = robot.n_links
    k, li = first // L, first % L
    cc = cen[k, li] + f[:, None] * dc[k, li]
    aa = ang[k, li] + f * da[k, li]
    lk = np.concatenate([np.arange(L), li, np.arange(L)])  # the start shape first, the end shape last
    cc = np.concatenate([cen[0], cc, cen[-1]])
    aa = np.concatenate([ang[0], aa, ang[-1]])
    u = h[lk, None] * np.stack([np.cos(aa), np.sin(aa)], -1)
    return np.stack([cc - u, cc + u], -2), lk


def _primitive(name, segments, robot, medium, solver, sweep_step_m, turn_deg=0.0, window=False):
    """Simulate ``segments``; with ``window`` the primitive is what follows the first segment (one
    forward cycle), and its full form is kept as ``first``."""
    sched = Schedule(tuple(segments))
    res = simulate_schedule(sched, robot, medium, solver)
    if not res.converged:
        from ..quasistatic import NotConvergedError
        raise NotConvergedError(f"primitive {name}: {res.message}")

    def links(i0, frame):
        seg, lk = swept_links(res.link_centre[i0:], res.link_angle[i0:], robot, frame, sweep_step_m)
        return seg, robot.widths[lk] / 2 + sweep_step_m / 2

    seg, pads = links(0, np.zeros(3))
    full = Primitive(name, tuple(segments), tuple(float(v) for v in res.final_pose()), sched.total_cycles,
                     seg, turn_deg, pads=pads)
    if not window:
        return full
    i0 = segments[0].cycles * res.steps_per_cycle  # the step grid meets every cycle boundary
    frame = np.array([res.com[i0, 0], res.com[i0, 1], res.heading[i0]])
    delta = se2_compose(se2_inverse(frame), res.final_pose())
    segs = tuple(segments[1:])
    seg, pads = links(i0, frame)
    return Primitive(name, segs, tuple(float(v) for v in delta), Schedule(segs).total_cycles,
                     seg, turn_deg, first=full, pads=pads)


def steered_turn(angle: float, forward: Serpenoid, robot: Robot, medium: ForceLaw | None = None,
                 solver: SolverSettings | None = None, *, blend: float = 0.25,
                 kappa_max: float = math.radians(20), max_cycles: int = 40) -> tuple:
    """Segments ``[forward, forward + kappa x n, forward]`` that turn by ``angle`` (rad): the
    curvature-steered serpenoid, the fewest cycles ``n`` at ``|kappa| <= kappa_max`` (and inside
    the joint limit), ``kappa`` by Brent's method on the whole schedule's simulated heading change.

    Parameters
    ----------
    angle : float
        Heading change (rad), non-zero.
    forward : Serpenoid
        The forward gait (its ``kappa`` is the knob).
    robot : Robot
    medium : ForceLaw or None
    solver : SolverSettings or None
    blend : float
        Transition length (cycles).
    kappa_max : float
        Largest curvature offset (rad).
    max_cycles : int
        Most steered cycles tried.
    """
    from scipy.optimize import brentq
    if not isinstance(forward, Serpenoid):
        raise InputError("forward: the curvature-steered turn needs a serpenoid forward gait")
    kmax = min(kappa_max, robot.theta_max - abs(forward.A))
    fwd = Segment(forward, 1, blend=blend, label="forward")

    def segs(n, kappa):
        return (fwd, Segment(replace(forward, kappa=kappa), n, blend=blend, label="steer"), fwd)

    def turn(n, kappa):
        return simulate_schedule(Schedule(segs(n, kappa)), robot, medium, solver).heading_change_rad

    sign = 1.0 if turn(1, kmax) * angle > 0 else -1.0
    n = 1
    while abs(turn(n, sign * kmax)) < abs(angle):
        n += 1
        if n > max_cycles:
            raise InputError(f"angle_deg: {math.degrees(angle):g} deg needs more than {max_cycles} steered cycles")
    kappa = brentq(lambda k: turn(n, sign * k) - angle, 0.0, kmax, xtol=1e-9)
    return segs(n, sign * kappa)


def build_primitives(robot: Robot, medium: ForceLaw | None = None, solver: SolverSettings | None = None, *,
                     turn_gait: Gait | None = None, forward_gait: Gait | None = None,
                     angles_deg=(45.0, 90.0, 135.0, 180.0), forward_cycles=(1, 4),
                     sweep_step_m: float | None = None, blend: float = 0.25, steered: bool = False,
                     cache=None, warn=None) -> list[Primitive]:
    """Forward primitives (``forward_cycles`` cycles of ``forward_gait``) and turn primitives for
    +-each angle (180 once), exact to 0.01 deg over the simulated schedule.

    Defaults: the example omega turn (``TwoWave.example()``, 8 joints) and
    :func:`default_forward_gait`. ``cache`` (a :class:`omegaturn._jobs.Cache` or folder) keeps
    the built set's schedules, keyed by every input and by the package source; on reuse each is
    simulated again for its links, and one whose step differs from the entry's is rebuilt.

    Parameters
    ----------
    robot : Robot
    medium : ForceLaw or None
        Friction law (default Coulomb).
    solver : SolverSettings or None
    turn_gait, forward_gait : Gait or None
        Turning and forward gaits with the robot's joints.
    angles_deg : sequence of float
        Turn angles (deg); each is built in both directions, 180 once.
    forward_cycles : sequence of int
        Cycle counts of the forward primitives.
    sweep_step_m : float or None
        Largest motion of any point of a link between two of the segments that stand for the swept
        body (m; :func:`swept_links`); the planner adds half of it to the clearance it requires.
        Default: a twentieth of the narrowest link's width (2.5 mm on the default robot).
    blend : float
        Transition length (cycles).
    steered : bool
        Turn with the curvature-steered forward serpenoid (:func:`steered_turn`) instead of
        ``turn_gait``.
    cache : Cache, folder or None
    warn : callable, optional
        ``warn(line)`` about a cache entry that was there but unusable (recomputed; default
        :class:`omegaturn._jobs.CacheWarning`).
    """
    from .._jobs import as_cache
    from ..media import Coulomb
    solver = SolverSettings() if solver is None else solver
    medium = Coulomb() if medium is None else medium
    turn_gait = TwoWave.example() if turn_gait is None else turn_gait
    forward_gait = default_forward_gait(robot) if forward_gait is None else forward_gait
    step = 0.05 * float(robot.widths.min()) if sweep_step_m is None else \
        check_real("sweep_step_m", sweep_step_m, 0.0, 1.0, lo_open=True)
    if turn_gait.n_joints != robot.n_joints or forward_gait.n_joints != robot.n_joints:
        raise InputError(f"joints: the gaits must have the robot's {robot.n_joints} joints (give --gait and --forward)")
    args = dict(turn_gait=turn_gait, forward_gait=forward_gait, angles_deg=tuple(angles_deg),
                forward_cycles=tuple(forward_cycles), sweep_step_m=step, blend=blend,
                steered=steered)
    cache = as_cache(cache)
    if cache is None:
        return _build(robot, medium, solver, **args)
    job = {"robot": robot.to_dict(), "medium": medium.describe(), "turn": turn_gait.to_file_dict(),
           "forward": forward_gait.to_file_dict(), "angles_deg": [float(a) for a in angles_deg],
           "forward_cycles": [int(c) for c in forward_cycles], "sweep_step_m": step,
           "blend": float(blend), "steered": bool(steered), "layout": "window/4",
           "solver": solver}  # every field (refine, max_steps, ...): each can change a primitive
    kind = "omegaturn.planning.primitives"
    key = cache.key(kind, job)
    rebuilt = []
    verify = _simulated_again(robot, medium, solver, step, rebuilt, args)
    if cache.reuse(kind, key, warn=warn, verify=verify)[0]:
        return rebuilt
    prims = _build(robot, medium, solver, **args)
    cache.store(kind, key, job, [_to_dict(p) for p in prims], warn=warn)
    return prims


def _simulated_again(robot, medium, solver, step, rebuilt: list, args: dict):
    """The cache's ``verify`` of a primitives entry, which keeps each primitive's schedule (what
    the search for its turn found, seconds of work) and its step: the links are simulated again
    (milliseconds, into ``rebuilt``), the step compared, and each label (name and nominal turn,
    which plan.json reports) checked against the turn it makes. The set must be the one asked for:
    every forward primitive, the turns in their order, and a turn left out only where it cannot be
    made (tried again: a set with turns deleted planned other, longer paths)."""
    def verify(_, result):
        try:
            return check(result)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:  # InputError too
            return f"malformed ({type(e).__name__})"

    def check(result):
        names = [d["name"] for d in result]
        turns = {_label(a, ""): a for a in _turns(args["angles_deg"])}
        forward = [f"forward x{c}" for c in args["forward_cycles"]]
        if names != [n for n in forward + list(turns) if n in names] or not set(forward) <= set(names):
            return "is not the primitive set asked for"
        kw = {k: args[k] for k in ("turn_gait", "forward_gait", "blend", "steered")}
        left_out = next((n for n in turns if n not in names
                         and _turn_segments(turns[n], robot, medium, solver, **kw) is not None), None)
        if left_out is not None:
            return f"lacks {left_out}, which can be made"
        rebuilt[:] = [_from_dict(d, robot, medium, solver, step) for d in result]
        bad = next((p.name for p, d in zip(rebuilt, result) if not np.allclose(p.delta, d["delta"], rtol=0, atol=1e-9)),
                   None)
        if bad is not None:
            return f"of which {bad} moves otherwise when simulated again"
        bad = next((p.name for p in rebuilt if p.name != _label(p.turn_deg, p.name)
                    or abs(math.remainder(math.degrees(p.delta[2]) - p.turn_deg, 360.0)) > TURN_LABEL_TOL_DEG), None)
        return None if bad is None else f"of which {bad} turns otherwise than its label says"
    return verify


#: A turn primitive's simulated heading change against its nominal angle (deg): turn_by_angle and
#: steered_turn land within 1e-4 deg of it (every default primitive, both kinds, measured), and a
#: forward primitive of the symmetric serpenoid turns by round-off.
TURN_LABEL_TOL_DEG = 0.1


def _label(turn_deg: float, name: str) -> str:
    """The name a primitive of nominal turn ``turn_deg`` has (forward ones keep their own)."""
    return name if turn_deg == 0 and name.startswith("forward x") else f"turn {turn_deg:+g}"


def _build(robot, medium, solver, *, turn_gait, forward_gait, angles_deg, forward_cycles, sweep_step_m,
           blend, steered):
    prims = [_primitive(f"forward x{c}", [Segment(forward_gait, int(c), label="forward")], robot, medium, solver,
                        sweep_step_m) for c in forward_cycles]
    for a in _turns(angles_deg):
        segs = _turn_segments(a, robot, medium, solver, turn_gait=turn_gait, forward_gait=forward_gait,
                              blend=blend, steered=steered)
        if segs is not None:
            prims.append(_primitive(_label(a, ""), segs, robot, medium, solver, sweep_step_m, turn_deg=a, window=True))
    return prims


def _turns(angles_deg) -> list:
    """The signed turns of the primitive set, in its order: each angle both ways (180 deg once)."""
    return [sgn * a for a in angles_deg for sgn in ((1, -1) if abs(a) < 180 else (1,))]


def _turn_segments(a_deg, robot, medium, solver, *, turn_gait, forward_gait, blend, steered):
    """The schedule piece of the turn by ``a_deg``, or None where the gait cannot make it (e.g. its
    transitions alone turn more)."""
    ang = math.radians(a_deg)
    try:
        if steered:
            return steered_turn(ang, forward_gait, robot, medium, solver, blend=blend)
        fwd = Segment(forward_gait, 1, blend=blend, label="forward")
        return turn_by_angle(ang, turn_gait, robot, medium, solver, blend=blend, before=(fwd,),
                             after=(fwd,)).schedule.segments
    except ValueError:
        return None


def _to_dict(p: Primitive) -> dict:
    """A primitive as a cache entry keeps: its schedule piece and step (not its links, which at a
    2.5 mm sweep step made a 46 MB entry; :func:`_from_dict` simulates them again)."""
    from ..schedule import schedule_to_dict
    return {"name": p.name, "schedule": schedule_to_dict(Schedule(p.segments)), "delta": list(p.delta),
            "cycles": p.cycles, "turn_deg": p.turn_deg, "first": None if p.first is None else _to_dict(p.first)}


def _from_dict(d, robot, medium, solver, sweep_step_m) -> Primitive:
    from ..schedule import schedule_from_dict
    full = d if d.get("first") is None else d["first"]
    sched, _ = schedule_from_dict(full["schedule"])
    return _primitive(d["name"], list(sched.segments), robot, medium, solver, sweep_step_m,
                      turn_deg=float(d["turn_deg"]), window=d.get("first") is not None)
