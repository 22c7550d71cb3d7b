"""Turn by a requested angle: the fewest cycles of a turning gait, then the smallest swept area.

The modulation knob is the amplitude scale ``a`` of the joint angles (``a * theta(tau)``; for the
two-wave template of eq. (1) the same as scaling ``a_f`` and ``A_o`` together). It is continuous,
keeps every joint inside the limit of the full gait (``|a theta| <= |theta|``) and needs one
optimization rather than one per joint limit; :func:`omegaturn.planning.atlas.build_atlas`
measures that the turning per cycle is monotone in it.

For a target angle ``phi`` and each candidate gait, the cycle count ``m`` is the smallest whose
``m`` full cycles reach ``|phi|``. Every layout of ``m`` cycles that reaches ``phi`` exactly with
one amplitude ``a`` in [0, 1] is then a candidate: ``[gait x (m-1), gait at a]`` ("partial last"),
``[gait at a, gait x (m-1)]`` ("partial first") and ``[gait at a x m]`` ("uniform"), ``a`` found
by Brent's method on the heading change of the *whole* schedule, transitions (and any forward
segments) included, simulated by :func:`~omegaturn.schedule.simulate_schedule`. Among the
candidates with the fewest cycles (over all gaits given) the one whose body sweeps the smallest
area (:func:`~omegaturn.schedule.swept_area` of the whole schedule) wins, areas within 1 % being a
tie that the order of the gaits, then of :data:`LAYOUTS`, breaks; ``candidates`` lists them all. A turn the gait does not make by itself uses its mirror image (negative scale, an exact
symmetry of the model).

With a :class:`~omegaturn.schedule.calibration.TurnCalibration` the heading change that is solved
for is MuJoCo's, predicted from the quasi-static simulation cycle by cycle
(:meth:`~omegaturn.schedule.calibration.TurnCalibration.predict`): a schedule for the simulator it
runs on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from .._validate import InputError, check_int, check_real
from ..gaits.base import Gait
from ..media import ForceLaw
from ..quasistatic import SolverSettings
from ..robot import Robot
from ..schedule import Schedule, ScheduleResult, Segment, resolve_transitions, simulate_schedule, swept_area

__all__ = ["TurnPlan", "turn_by_angle", "LAYOUTS"]

#: Layouts of ``m`` cycles with one free amplitude (see the module docstring).
LAYOUTS = ("partial last", "partial first", "uniform")
#: Swept areas within this fraction of the smallest are a tie (rasterized at body length / 200,
#: a turn and its mirror image differ by up to 0.3 %).
AREA_RTOL = 0.01
#: Smallest heading change asked of :func:`turn_by_angle` (rad); the command line holds --angle to it.
MIN_TURN_RAD = 1e-9


@dataclass(frozen=True)
class TurnPlan:
    """A schedule that turns by ``target_rad`` and its verified motion.

    schedule : the schedule (constraints checked on a fine grid, transitions lengthened if needed);
    result : its quasi-static motion; target_rad / achieved_rad / error_rad : requested and
    predicted heading change (quasi-static, or MuJoCo's calibrated prediction; see
    ``predicted_for``) and their difference (rad); full_cycles : whole cycles at full amplitude;
    partial_scale : amplitude scale of the reduced cycle(s) (None when none is needed); layout :
    "full", "partial last", "partial first" or "uniform"; evaluations : schedules simulated;
    fine_achieved_rad : the same prediction from a simulation with twice the phase steps (an
    independent check of the time discretization; ``fine_error_deg`` is its error).

    Parameters
    ----------
    schedule : Schedule
        The schedule.
    result : ScheduleResult
        Its quasi-static simulation.
    target_rad, achieved_rad : float
        Requested and predicted heading change (rad).
    full_cycles : int
        Whole cycles at full amplitude.
    partial_scale : float or None
        Amplitude of the reduced cycle(s).
    evaluations : int
        Schedules simulated.
    fine_achieved_rad : float
        Predicted heading change at twice the phase steps (rad); NaN when not computed.
    layout : str
        Which layout won.
    swept_area_m2 : float
        Area swept by the body over the whole schedule (m^2).
    predicted_for : str
        "quasi-static", or "MuJoCo (calibrated)".
    candidates : tuple of dict
        Every candidate with the fewest cycles: gait index, layout, cycles, scale, swept area (BL^2).
    gait_index : int
        Which of the gaits given won.
    """

    schedule: Schedule
    result: ScheduleResult
    target_rad: float
    achieved_rad: float
    full_cycles: int
    partial_scale: float | None
    evaluations: int
    fine_achieved_rad: float = float("nan")
    layout: str = "partial last"
    swept_area_m2: float = float("nan")
    predicted_for: str = "quasi-static"
    candidates: tuple = field(default=(), compare=False)
    gait_index: int = 0

    @property
    def error_rad(self) -> float:
        return self.achieved_rad - self.target_rad

    @property
    def error_deg(self) -> float:
        return math.degrees(self.error_rad)

    @property
    def fine_error_deg(self) -> float:
        return math.degrees(self.fine_achieved_rad - self.target_rad)

    def to_dict(self) -> dict:
        L2 = self.result.robot.body_length_m ** 2
        return {"target_deg": math.degrees(self.target_rad), "achieved_deg": math.degrees(self.achieved_rad),
                "error_deg": self.error_deg, "fine_error_deg": self.fine_error_deg,
                "predicted_for": self.predicted_for,
                "qs_heading_change_deg": self.result.heading_change_deg,
                "full_cycles": self.full_cycles, "partial_scale": self.partial_scale, "layout": self.layout,
                "gait_index": self.gait_index, "total_cycles": self.schedule.total_cycles,
                "swept_area_bl2": self.swept_area_m2 / L2, "candidates": list(self.candidates),
                "evaluations": self.evaluations, "verified_by": "simulate_schedule (transitions included)",
                "min_clearance_m": float(np.min(self.result.clearance)),
                "max_abs_joint_deg": float(np.degrees(np.max(np.abs(self.result.theta))))}


class _Turner:
    """Schedules of one gait for one target, and their (predicted) heading changes."""

    def __init__(self, gait, calibration, robot, medium, solver, blend, before, after, count):
        self.gait, self.cal, self.robot, self.medium, self.solver = gait, calibration, robot, medium, solver
        self.blend, self.before, self.after, self.count = blend, tuple(before), tuple(after), count

    def schedule(self, g, m, layout, a):
        seg = lambda c, s, lab: Segment(self.gait, c, scale=s, blend=self.blend, label=lab)  # noqa: E731
        if layout == "full" or m == 1 and a is None:
            body = (seg(m, g, "turn"),)
        elif layout == "uniform" or m == 1:
            body = (seg(m, g * a, "turn" if m > 1 else "turn (partial)"),)
        elif layout == "partial last":
            body = (seg(m - 1, g, "turn"), seg(1, g * a, "turn (partial)"))
        else:
            body = (seg(1, g * a, "turn (partial)"), seg(m - 1, g, "turn"))
        return Schedule(self.before + body + self.after)

    def simulate(self, sched, solver=None):
        self.count[0] += 1
        res = simulate_schedule(sched, self.robot, self.medium, self.solver if solver is None else solver)
        if not res.converged or not res.resolved:  # a heading that depends on the time step is no answer
            from ..quasistatic import NotConvergedError
            raise NotConvergedError(res.message.replace("converged but under-resolved", "under-resolved"))
        return res

    def heading(self, res) -> float:
        if self.cal is None:
            return res.heading_change_rad
        return float(self.cal.predict(res, self.gait)[-1])

    def turn(self, g, m, layout, a=None) -> float:
        return self.heading(self.simulate(self.schedule(g, m, layout, a)))


def turn_by_angle(angle: float, gait, robot: Robot, medium: ForceLaw | None = None,
                  solver: SolverSettings | None = None, *, blend: float = 0.25,
                  before: tuple[Segment, ...] = (), after: tuple[Segment, ...] = (),
                  tol: float = math.radians(0.01), max_cycles: int = 200, calibration=None,
                  layouts=LAYOUTS) -> TurnPlan:
    """The schedule with the fewest turning cycles, then the smallest swept area, that turns by ``angle``.

    Parameters
    ----------
    angle : float
        Requested heading change (rad, counter-clockwise positive), 0 < |angle| <= 100 turns.
    gait : Gait or sequence of Gait
        Turning gait(s) at full amplitude (e.g. the atlas's optimized omega turn); either direction.
        With several, the fewest cycles over all of them, then the smallest swept area, wins.
    robot, medium, solver
        As for :func:`~omegaturn.schedule.simulate_schedule`.
    blend : float
        Transition length (cycles) between the segments.
    before, after : tuple of Segment
        Segments run before / after the turn (e.g. a forward serpenoid); their motion and their
        transitions count towards the heading change.
    tol : float
        Brent tolerance on the heading change (rad).
    max_cycles : int
        Most turning cycles tried, 1..10000 (more raise InputError).
    calibration : TurnCalibration or sequence of (TurnCalibration or None), optional
        Solve for MuJoCo's heading change predicted with it (one per gait); default quasi-static.
    layouts : tuple of str
        Layouts tried (a subset of :data:`LAYOUTS`).

    Returns
    -------
    TurnPlan
        With ``error_rad`` from the simulation of the final schedule.
    """
    angle = check_real("angle_deg", angle, -200 * math.pi, 200 * math.pi, scale=180 / math.pi, unit="deg")
    if abs(angle) < MIN_TURN_RAD:
        raise InputError(f"angle_deg: {math.degrees(angle):.3g} deg needs no turn; give a non-zero angle of at least "
                         f"{math.degrees(MIN_TURN_RAD):.2g} deg in magnitude")
    max_cycles = check_int("max_cycles", max_cycles, 1, 10000)
    for lay in layouts:
        if lay not in LAYOUTS:
            raise InputError(f"layouts: {lay!r} is not one of {', '.join(LAYOUTS)}")
    gaits = (gait,) if isinstance(gait, Gait) else tuple(gait)
    cals = calibration if isinstance(calibration, (list, tuple)) else (calibration,) * len(gaits)
    if not gaits or len(cals) != len(gaits):
        raise InputError("calibration: give one calibration (or None) per gait")
    solver = SolverSettings() if solver is None else solver
    count, found = [0], []
    for i, (gi, ci) in enumerate(zip(gaits, cals)):
        t = _Turner(gi, ci, robot, medium, solver, blend, before, after, count)
        found += [(i, t) + c for c in _candidates(t, angle, tol, max_cycles, layouts)]
    m_min = min(c[3] for c in found)
    best = [c for c in found if c[3] == m_min]
    L2 = robot.body_length_m ** 2
    table = [{"gait_index": i, "layout": lay, "cycles": m, "scale": a, "swept_area_bl2": area / L2}
             for i, t, _, m, lay, a, res, area in best]
    # Areas within AREA_RTOL of the smallest count as equal (the raster's resolution; it also keeps a
    # turn and its mirror image on the same layout); then the order of the gaits and of LAYOUTS.
    small = min(c[7] for c in best)
    order = {lay: k for k, lay in enumerate(("full",) + LAYOUTS)}
    i, t, g, m, lay, a, res, area = min((c for c in best if c[7] <= small * (1 + AREA_RTOL)),
                                        key=lambda c: (c[0], order[c[4]]))
    return _finish(t, t.schedule(g, m, lay, a), res, angle, m, lay, a, area, i, table, count)


def _candidates(t: _Turner, angle, tol, max_cycles, layouts):
    """(g, m, layout, scale, result, swept area) of each layout of the fewest cycles of one gait."""
    one = t.simulate(Schedule((Segment(t.gait),)))
    r1 = t.heading(one)
    if abs(r1) < math.radians(0.1):
        raise InputError(f"gait: turns only {math.degrees(r1):.3f} deg per cycle; not a turning gait")
    g = 1.0 if np.sign(r1) == np.sign(angle) else -1.0  # -1: the mirror image
    sign, target = float(np.sign(angle)), abs(angle)
    m = max(1, int(target // abs(r1)))
    while sign * t.turn(g, m, "full") - target < -tol:
        m += 1
        if m > max_cycles:
            raise InputError(f"angle_deg: {math.degrees(angle):g} deg needs more than {max_cycles} cycles")
    while m > 1 and sign * t.turn(g, m - 1, "full") - target >= -tol:
        m -= 1
    full = t.simulate(t.schedule(g, m, "full", None))
    if abs(sign * t.heading(full) - target) <= tol:
        return [(g, m, "full", None, full, _area(full))]
    out = []
    for lay in (layouts if m > 1 else ("uniform",)):
        f = lambda a: sign * t.turn(g, m, lay, a) - target  # noqa: E731
        if f(0.0) >= 0:  # even a straight body at this place turns too far (the ramps turn the body)
            continue
        a = float(brentq(f, 0.0, 1.0, xtol=1e-8, maxiter=100))  # 1e-8 in scale: ~1e-6 deg
        res = t.simulate(t.schedule(g, m, lay, a))
        out.append((g, m, lay, a, res, _area(res)))
    if not out:
        raise InputError(f"angle_deg: no layout of {m} cycles turns by {math.degrees(angle):g} deg "
                         f"(layouts tried: {', '.join(layouts)})")
    return out


def _area(res) -> float:
    return swept_area(res.link_centre, res.link_angle, res.robot)


def _finish(t, sched, res, angle, m, layout, a, area, gait_index, table, count):
    checked, _ = resolve_transitions(sched, t.robot)
    if checked != sched:  # a lengthened transition moves the body differently: simulate what is returned
        res = t.simulate(checked)
        area = _area(res)
    fine = t.simulate(checked, replace(t.solver, n_steps=2 * res.steps_per_cycle))
    full_cycles = {"full": m, "partial last": m - 1, "partial first": m - 1}.get(layout, 0)
    return TurnPlan(schedule=checked, result=res, target_rad=angle, achieved_rad=t.heading(res),
                    full_cycles=full_cycles, partial_scale=a, evaluations=count[0],
                    fine_achieved_rad=t.heading(fine), layout=layout, swept_area_m2=area,
                    predicted_for="quasi-static" if t.cal is None else "MuJoCo (calibrated)",
                    candidates=tuple(table), gait_index=gait_index)
