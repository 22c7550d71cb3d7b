"""Closing a turn's loop on the measured heading, cycle by cycle (no simulator needed here).

:class:`ClosedLoopTurn` re-plans the rest of a turn by ``angle`` after every cycle from the heading
change measured so far (by MuJoCo in :func:`~omegaturn.schedule.mujoco_run.turn_closed_loop_mujoco`,
or by a robot). With ``r`` the remaining angle, the next cycle's turning is predicted from the
quasi-static model (the transition from the previous cycle included), times the calibration's
MuJoCo/quasi-static ratio at its amplitude (when one is given), times the running ratio ``rho`` of
the measured to the predicted turning of the cycles run so far (once they predict over 5 deg).
The next cycle is a full one (towards ``r``) while its predicted turning does not exceed ``|r|``
(the fewest cycles); otherwise one cycle at the signed amplitude in [-1, 1], found by Brent's
method, whose predicted turning is ``r``: towards ``r``, or, where even the ramp down from the last
cycle to a straight body turns further than ``r``, in the mirror image (the amplitude is continuous
through 0). It stops when ``|r| <= tol``, when no cycle is predicted to bring the heading closer, or
after ``max_cycles``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .._validate import check_int, check_real
from ..gaits.base import Gait
from ..robot import Robot
from .segments import Schedule, Segment
from .simulation import simulate_schedule

__all__ = ["ClosedLoopTurn"]


class ClosedLoopTurn:
    """Choose each next cycle of a turn by ``angle`` from the heading measured after the last one.

    Use: ``seg = ctl.next_segment()``; run it; ``seg = ctl.next_segment(measured)`` with the
    heading change measured since the start (rad); ... until it returns None. ``ctl.segments`` is
    the schedule run, ``ctl.log`` one record per cycle.

    Parameters
    ----------
    angle : float
        Target heading change (rad, counter-clockwise positive).
    gait : Gait
        The turning gait at full amplitude.
    robot : Robot
        The robot.
    medium, solver : ForceLaw or None, SolverSettings or None
        Of the quasi-static predictions (default Coulomb, ``SolverSettings()``).
    blend : float
        Transition length between cycles (cycles).
    tol : float
        Stop when the remaining angle is within this (rad).
    max_cycles : int
        Most cycles, 1..1000.
    calibration : TurnCalibration or None
        Prior MuJoCo/quasi-static ratio against the amplitude (default 1).
    """

    def __init__(self, angle: float, gait: Gait, robot: Robot, medium=None, solver=None, *, blend: float = 0.25,
                 tol: float = math.radians(1.0), max_cycles: int = 50, calibration=None):
        self.angle = check_real("angle", angle, -1e3, 1e3)
        self.tol = check_real("tol", tol, 0.0, math.pi, lo_open=True)
        self.max_cycles = check_int("max_cycles", max_cycles, 1, 1000)
        self.gait, self.robot, self.medium, self.solver, self.blend = gait, robot, medium, solver, blend
        self.cal = calibration
        self.one = simulate_schedule(Schedule((Segment(gait, 1),)), robot, medium, solver).heading_change_rad
        self.segments: list[Segment] = []
        self.log: list[dict] = []
        self._pred_sum = self._meas_sum = self._last_measured = 0.0
        self._pending = None  # prediction of the segment being run

    def predicted(self, prev, scale) -> float:
        """Predicted heading change (rad) of one cycle at ``scale`` after segment ``prev`` (or from rest).

        Parameters
        ----------
        prev : Segment or None
            The segment before the cycle (None: from rest).
        scale : float
            Amplitude scale of the cycle (signed: negative is the mirror image).
        """
        seg = Segment(self.gait, 1, scale=scale, blend=self.blend)
        res = simulate_schedule(Schedule((prev, seg) if prev is not None else (seg,)), self.robot, self.medium,
                                self.solver)
        if not res.converged:
            from ..quasistatic import NotConvergedError
            raise NotConvergedError(f"closed-loop turn, the predicted cycle: {res.message}")
        i0 = int(np.searchsorted(res.s, res.s[-1] - 2 * np.pi - 1e-9))
        prior = 1.0 if self.cal is None else float(self.cal.ratio_at(scale))
        return float(res.heading[-1] - res.heading[i0]) * prior

    @property
    def rho(self) -> float:
        """Measured over predicted turning of the cycles run so far (1 until they predict 5 deg;
        clipped to [0.25, 4] so that one wild measurement cannot reverse the turn)."""
        if abs(self._pred_sum) <= math.radians(5):
            return 1.0
        return float(np.clip(self._meas_sum / self._pred_sum, 0.25, 4.0))

    def choose(self, r: float):
        """(scale, prediction without ``rho``, predicted remaining) of the next cycle for a remaining angle ``r``.

        Parameters
        ----------
        r : float
            The heading change still to make (rad).
        """
        prev = self.segments[-1] if self.segments else None
        rho = self.rho
        sgn = 1.0 if r * self.one > 0 else -1.0
        raw = self.predicted(prev, sgn)
        full = raw * rho
        if abs(full) <= abs(r):
            return sgn, raw, r - full
        f = lambda a: self.predicted(prev, a) * rho - r  # noqa: E731  (a: signed scale)
        f0 = f(0.0)
        if f0 * (full - r) <= 0:  # a reduced cycle towards r reaches it
            lo, hi = sorted((0.0, sgn))
        else:  # even the ramp down to a straight body turns too far: turn back with the mirror image
            fm = f(-sgn)
            if fm * f0 > 0:
                return 0.0, (f0 + r) / rho, -f0
            lo, hi = sorted((0.0, -sgn))
        return float(brentq(f, lo, hi, xtol=1e-6)), r / rho, 0.0

    def next_segment(self, measured: float | None = None):
        """The next cycle to run, or None when done.

        Parameters
        ----------
        measured : float or None
            Heading change since the start of the turn (rad), measured after the last segment
            returned; None before the first.
        """
        if self.segments:
            if measured is None:
                raise ValueError("measured: give the heading change measured after the last cycle")
            step = measured - self._last_measured
            self._pred_sum += self._pending
            self._meas_sum += step
            self._last_measured = measured
            self.log[-1].update(measured_deg=math.degrees(step), remaining_deg=math.degrees(self.angle - measured))
            r = self.angle - measured
            if abs(r) <= self.tol or len(self.segments) >= self.max_cycles:
                return None
        else:
            r = self.angle
        scale, pred, after = self.choose(r)
        if self.segments and abs(after) >= abs(r):  # no cycle is predicted to bring the heading closer
            return None
        seg = Segment(self.gait, 1, scale=scale, blend=self.blend, label="turn")
        self.segments.append(seg)
        self._pending = pred
        self.log.append({"scale": scale, "predicted_deg": math.degrees(pred), "rho": self.rho})
        return seg

    def schedule(self) -> Schedule:
        """The cycles chosen so far, as one schedule."""
        return Schedule(tuple(self.segments))
