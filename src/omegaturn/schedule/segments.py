"""Schedules: a sequence of gait segments joined by C1 (in fact C2) transitions.

A :class:`Segment` runs ``cycles`` whole cycles of a gait with its joint angles multiplied by
``scale`` (the amplitude knob of the turning atlas: ``scale * theta(tau)``; for the two-wave
template of eq. (1) this is exactly scaling ``a_f`` and ``A_o`` together). Between two segments a
*transition* occupies the first ``blend`` cycles of the later segment (phase length
``w = 2 pi blend``) and blends the joint commands:

    theta(s) = (1 - sigma(u)) theta_a(s - s0) + sigma(u) theta_b(s - s0),     u = (s - s0) / w,

where ``s0`` is the schedule phase at which segment b starts, ``theta_a`` keeps running past the end
of its segment (its phase 0, 2 pi, ... is ``s0``) and ``theta_b`` starts at its phase 0; so two
segments of the same gait blend only their amplitudes, never their phases. ``sigma(u) = 10 u^3 -
15 u^4 + 6 u^5`` is the quintic
smoothstep (sigma = sigma' = sigma'' = 0 at u = 0 and sigma = 1, sigma' = sigma'' = 0 at u = 1).
So the joint angles, their phase rates and second derivatives are continuous at both ends. A convex
combination of two angles inside ``[-theta_max, theta_max]`` stays inside, so the joint limit holds
in every transition whose two gaits respect it; self-collision is not convex and is checked on a
fine grid (:func:`check_schedule`; :func:`resolve_transitions` lengthens a colliding transition or
refuses it). Transitions take no extra time: a schedule lasts the sum of its segments' cycles.

The schedule phase ``s`` runs from 0 to :attr:`Schedule.total_phase`; one cycle of phase is one
gait period in time (``s = 2 pi t / period_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._validate import InputError, check_int, check_real
from ..gaits.base import Gait

__all__ = ["Segment", "Schedule", "Span", "smoothstep", "check_schedule", "ScheduleCheck",
           "resolve_transitions", "MAX_BLEND_CYCLES"]

TWO_PI = 2 * math.pi
#: Longest transition :func:`resolve_transitions` tries (cycles) before it refuses.
MAX_BLEND_CYCLES = 2.0


def smoothstep(u, *, derivative: bool = False):
    """Quintic smoothstep ``sigma(u) = 10 u^3 - 15 u^4 + 6 u^5`` on [0, 1] (clipped outside), and
    with ``derivative`` also ``d sigma / du = 30 u^2 (1 - u)^2``.

    Parameters
    ----------
    u : array_like
        Normalised transition coordinate (any shape; clipped to [0, 1]).
    derivative : bool
        Also return ``d sigma / du`` (as a tuple ``(sigma, dsigma)``).
    """
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    return (s, 30 * u ** 2 * (1 - u) ** 2) if derivative else s


@dataclass(frozen=True)
class Segment:
    """``cycles`` whole cycles of ``gait`` with the joint angles scaled by ``scale``.

    Parameters
    ----------
    gait : Gait
        Any planar gait (a registered template, or a mirrored / reversed one).
    cycles : int
        Whole cycles, 1..10000.
    scale : float
        Amplitude scale in [-2, 2] multiplying every joint angle (1: the gait as it is; a negative
        scale is the mirror image, ``omegaturn.gaits.mirror``, which turns the other way).
    blend : float
        Length (cycles) of the transition *into* this segment from the previous one (the first
        ``blend`` cycles of this segment), in (0, MAX_BLEND_CYCLES] and at most ``cycles``;
        ignored for the first segment.
    label : str
        Free text naming the segment's role (e.g. "turn", "forward"); shown in figures.
    """

    gait: Gait
    cycles: int = 1
    scale: float = 1.0
    blend: float = 0.25
    label: str = ""

    def __post_init__(self):
        if not isinstance(self.gait, Gait):
            raise InputError(f"gait: expected a Gait, got {type(self.gait).__name__}")
        object.__setattr__(self, "cycles", check_int("cycles", self.cycles, 1, 10000))
        object.__setattr__(self, "scale", check_real("scale", self.scale, -2.0, 2.0))
        object.__setattr__(self, "blend", check_real("blend_cycles", self.blend, 0.0, MAX_BLEND_CYCLES,
                                                     lo_open=True))
        if not isinstance(self.label, str) or len(self.label) > 80:
            raise InputError("label: expected a string of at most 80 characters")

    def angles_and_rates(self, tau):
        """Scaled joint angles and phase rates at gait phases ``tau`` (any real values).

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        th, dth = self.gait.angles_and_rates(np.mod(np.asarray(tau, dtype=float), TWO_PI))
        return self.scale * th, self.scale * dth


@dataclass(frozen=True)
class Span:
    """One piece of a schedule's phase axis: a segment or a transition into segment ``index``.

    Parameters
    ----------
    kind : {"segment", "transition"}
        What the span is.
    index : int
        The segment (for a transition: the segment it leads into).
    start : float
        Schedule phase at which the span starts (rad).
    length : float
        Phase length of the span (rad).
    origin : float
        Schedule phase at which segment ``index`` is at its phase 0 (rad).
    """

    kind: str  # "segment" or "transition"
    index: int  # the segment (for a transition: the segment it leads into)
    start: float  # schedule phase (rad)
    length: float  # rad
    origin: float  # schedule phase at which segment ``index`` is at its phase 0 (rad)

    @property
    def end(self) -> float:
        return self.start + self.length


#: Most cycles of one schedule, all segments together: every step of a simulated schedule is held in
#: memory (at 64 steps a cycle, 10000 cycles are about 40 MB).
MAX_TOTAL_CYCLES = 10000


@dataclass(frozen=True)
class Schedule:
    """A sequence of segments with a transition before every segment but the first.

    All segments must drive the same number of joints and be planar (no ``support``).

    Parameters
    ----------
    segments : tuple of Segment
        1..1000 segments, in order (any sequence; stored as a tuple), of at most
        :data:`MAX_TOTAL_CYCLES` cycles in all.
    """

    segments: tuple[Segment, ...]

    def __post_init__(self):
        segs = tuple(self.segments)
        if not segs:
            raise InputError("segments: a schedule needs at least one segment")
        if len(segs) > 1000:
            raise InputError(f"segments: {len(segs)} segments; at most 1000")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise InputError(f"segments[{i}]: expected a Segment, got {type(s).__name__}")
        total = sum(s.cycles for s in segs)
        if total > MAX_TOTAL_CYCLES:  # 1000 segments of 10000 cycles asked for 38 GiB, then a MemoryError
            raise InputError(f"segments: {total} cycles in all; at most {MAX_TOTAL_CYCLES}")
        n = segs[0].gait.n_joints
        for i, s in enumerate(segs):
            if s.gait.n_joints != n:
                raise InputError(f"segments[{i}].gait: {s.gait.n_joints} joints, but segment 0 has {n}")
            if i > 0 and s.blend > s.cycles:
                raise InputError(f"segments[{i}].blend_cycles: {s.blend:g} is longer than the segment "
                                 f"({s.cycles} cycles)")
            if s.gait.support(np.zeros(1)) is not None:
                raise InputError(f"segments[{i}].gait: {s.gait.NAME} lifts links off the ground; "
                                 "schedules take planar gaits only")
        object.__setattr__(self, "segments", segs)

    @property
    def n_joints(self) -> int:
        return self.segments[0].gait.n_joints

    @property
    def spans(self) -> tuple[Span, ...]:
        out, s0 = [], 0.0
        for i, seg in enumerate(self.segments):
            L = TWO_PI * seg.cycles
            w = TWO_PI * seg.blend if i > 0 else 0.0
            if w > 0:
                out.append(Span("transition", i, s0, w, s0))
            if L - w > 0:
                out.append(Span("segment", i, s0 + w, L - w, s0))
            s0 += L
        return tuple(out)

    @property
    def total_phase(self) -> float:
        """Length of the schedule's phase axis (rad); ``/ (2 pi)`` gives its duration in cycles."""
        return self.spans[-1].end

    @property
    def total_cycles(self) -> float:
        return self.total_phase / TWO_PI

    def with_segment(self, i: int, **changes) -> "Schedule":
        segs = list(self.segments)
        segs[i] = replace(segs[i], **changes)
        return Schedule(tuple(segs))

    def span_index(self, s) -> np.ndarray:
        """Index into :attr:`spans` of each schedule phase ``s`` (the last span owns its end).

        Parameters
        ----------
        s : array_like
            Schedule phases (rad), any shape.
        """
        ends = np.array([sp.end for sp in self.spans])
        return np.minimum(np.searchsorted(ends, np.asarray(s, dtype=float), side="right"), len(ends) - 1)

    def segment_index(self, s) -> np.ndarray:
        """Segment each phase belongs to (a transition counts as the segment it leads into).

        Parameters
        ----------
        s : array_like
            Schedule phases (rad), any shape.
        """
        idx = np.array([sp.index for sp in self.spans])
        return idx[self.span_index(s)]

    def angles_and_rates(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (rad) and their derivatives with respect to the schedule phase.

        Parameters
        ----------
        s : array_like, shape (K,)
            Schedule phases in [0, total_phase] (rad).

        Returns
        -------
        theta, dtheta_ds : ndarray, shape (K, N)
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if s.ndim != 1:
            raise InputError("s: expected a one-dimensional array of phases")
        theta = np.zeros((len(s), self.n_joints))
        dtheta = np.zeros_like(theta)
        which = self.span_index(s)
        for k, sp in enumerate(self.spans):
            m = which == k
            if not m.any():
                continue
            local = s[m] - sp.origin
            if sp.kind == "segment":
                theta[m], dtheta[m] = self.segments[sp.index].angles_and_rates(local)
                continue
            a, b = self.segments[sp.index - 1], self.segments[sp.index]
            w = sp.length
            ta, dta = a.angles_and_rates(local)  # a runs on past its end (its phase 0 is the origin)
            tb, dtb = b.angles_and_rates(local)  # b starts at its phase 0
            sig, dsig = smoothstep((s[m] - sp.start) / w, derivative=True)
            sig, dsig = sig[:, None], dsig[:, None]
            theta[m] = (1 - sig) * ta + sig * tb
            dtheta[m] = (1 - sig) * dta + sig * dtb + (dsig / w) * (tb - ta)
        return theta, dtheta

    def angles(self, s) -> np.ndarray:
        return self.angles_and_rates(s)[0]


@dataclass(frozen=True)
class ScheduleCheck:
    """Fine-grid check of a schedule's constraints.

    Parameters
    ----------
    joint_limit_margin_deg : float
        Min over the grid of theta_max - |theta| (deg); >= 0 is feasible.
    min_clearance_m : float
        Min self-collision clearance (m); >= 0 is feasible.
    worst_span : int
        Index into ``schedule.spans`` of the span with the smallest clearance.
    n_grid : int
        Phases checked.
    span_clearance_m : tuple of float
        Min self-collision clearance (m) in each span of ``schedule.spans`` (inf for a span with no
        grid phase).
    """

    joint_limit_margin_deg: float
    min_clearance_m: float
    worst_span: int
    n_grid: int
    span_clearance_m: tuple

    @property
    def ok(self) -> bool:
        return self.joint_limit_margin_deg >= -1e-9 and self.min_clearance_m >= 0

    def to_dict(self) -> dict:
        return {"joint_limit_margin_deg": self.joint_limit_margin_deg, "min_clearance_m": self.min_clearance_m,
                "ok": self.ok, "n_grid": self.n_grid, "worst_span": self.worst_span}


def check_schedule(schedule: Schedule, robot, *, per_cycle: int = 512) -> ScheduleCheck:
    """Joint limit and self-collision at ``per_cycle`` phases per cycle over the whole schedule
    (transitions included); ``robot`` gives theta_max and the link rectangles.

    Parameters
    ----------
    schedule : Schedule
        The schedule to check.
    robot : Robot
        Gives theta_max and the link rectangles; must have the schedule's number of joints.
    per_cycle : int
        Grid phases per cycle, 16..100000.

    Returns
    -------
    ScheduleCheck
    """
    from ..robot import joint_limit_margin, self_collision_clearance
    per_cycle = check_int("per_cycle", per_cycle, 16, 100000)
    if robot.n_joints != schedule.n_joints:
        raise InputError(f"joints: the schedule has {schedule.n_joints} joints but the robot has {robot.n_joints}")
    K = max(2, int(math.ceil(schedule.total_cycles * per_cycle)))
    s = np.linspace(0.0, schedule.total_phase, K + 1)
    theta = schedule.angles(s)
    margin = float(np.min(joint_limit_margin(theta, robot)))
    clear = np.empty(len(s))
    for a in range(0, len(s), 4096):
        clear[a:a + 4096] = self_collision_clearance(theta[a:a + 4096], robot)
    spans = schedule.span_index(s)
    per_span = tuple(float(clear[spans == k].min()) if (spans == k).any() else math.inf
                     for k in range(len(schedule.spans)))
    return ScheduleCheck(joint_limit_margin_deg=math.degrees(margin), min_clearance_m=float(clear.min()),
                         worst_span=int(np.argmin(per_span)), n_grid=len(s), span_clearance_m=per_span)


def resolve_transitions(schedule: Schedule, robot, *, per_cycle: int = 512,
                        max_blend: float = MAX_BLEND_CYCLES) -> tuple[Schedule, ScheduleCheck]:
    """The schedule with every colliding transition lengthened (its blend doubled, up to
    ``max_blend`` cycles) until the fine-grid check passes.

    Raises InputError (one line) when a segment itself breaks a constraint, or when a transition
    still collides at ``max_blend`` cycles.

    Parameters
    ----------
    schedule : Schedule
        The schedule to resolve.
    robot : Robot
        Gives theta_max and the link rectangles (see :func:`check_schedule`).
    per_cycle : int
        Grid phases per cycle of the check, 16..100000.
    max_blend : float
        Longest transition tried (cycles); default :data:`MAX_BLEND_CYCLES`.

    Returns
    -------
    schedule : Schedule
    check : ScheduleCheck
        The passing check of the returned schedule.
    """
    while True:
        chk = check_schedule(schedule, robot, per_cycle=per_cycle)
        if chk.joint_limit_margin_deg < -1e-9:
            raise InputError(f"schedule: a joint angle exceeds theta_max_deg {robot.theta_max_deg:g} by "
                             f"{-chk.joint_limit_margin_deg:.2f} deg (scale the segment down)")
        if chk.ok:
            return schedule, chk
        sp = schedule.spans[chk.worst_span]
        if sp.kind == "segment":
            raise InputError(f"segments[{sp.index}]: the body collides with itself (clearance "
                             f"{chk.min_clearance_m * 100:.2f} cm); not a feasible gait for this robot")
        seg = schedule.segments[sp.index]
        if seg.blend >= max_blend - 1e-12:
            raise InputError(f"segments[{sp.index}]: the transition into it collides with itself even "
                             f"blended over {max_blend:g} cycles; refused")
        longer = min(max_blend, 2 * seg.blend, float(seg.cycles))
        if longer <= seg.blend + 1e-12:
            raise InputError(f"segments[{sp.index}]: the transition into it collides with itself even "
                             f"blended over the whole segment ({seg.cycles} cycles); refused")
        schedule = schedule.with_segment(sp.index, blend=longer)
