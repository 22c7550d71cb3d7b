"""Safety of the command stream: joint and velocity limits before sending, a loop watchdog.

* :class:`CommandLimiter` clips each tick's commands to the joint limit and moves each joint by at
  most ``velocity_limit / rate_hz`` from the previous command (starting from the measured
  position), so no command the servo receives asks for more than the limits, whatever the
  controller computes. Clipping is counted, never silent.
* :class:`Watchdog`: tick ``k`` of a loop started at ``t0`` must end by ``t0 + (k + 1) / rate_hz
  + margin_s``; later raises :class:`WatchdogTrip` (the runner then disables torque).
* :func:`deferred_signals`: a block (the torque-off sequence) that a second Ctrl-C or SIGTERM cannot cut short;
  :func:`sigterm_as_interrupt`: ``kill PID`` stops a run like Ctrl-C does.

Tested in ``tests/test_hardware_runner.py``.
"""

from __future__ import annotations

import contextlib
import signal
import threading

import numpy as np

from .._signals import Terminated, sigterm_as_interrupt  # re-exported: the runner's

__all__ = ["CommandLimiter", "Watchdog", "WatchdogTrip", "Terminated", "deferred_signals", "sigterm_as_interrupt"]


class WatchdogTrip(RuntimeError):
    """The control loop missed its deadline by more than the margin."""


class CommandLimiter:
    """Joint-limit and velocity clipping of commands (rad).

    Parameters
    ----------
    lower, upper : (J,) arrays
        Joint limits (rad).
    velocity_limit : float or (J,) array
        Largest joint speed (rad/s).
    rate_hz : float
        Command rate (the step is ``velocity_limit / rate_hz``).
    start : (J,) array
        The measured positions (rad) the first command moves from.
    """

    def __init__(self, lower, upper, velocity_limit, rate_hz: float, start):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.step = np.broadcast_to(np.asarray(velocity_limit, dtype=float) / float(rate_hz),
                                    self.lower.shape).copy()
        self.previous = np.asarray(start, dtype=float).copy()
        self.position_clips = 0  # joint-ticks clipped to the joint limit
        self.velocity_clips = 0  # joint-ticks clipped to the velocity limit

    def __call__(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        c = np.clip(theta, self.lower, self.upper)
        self.position_clips += int(np.count_nonzero(c != theta))
        lo, hi = self.previous - self.step, self.previous + self.step
        v = np.clip(c, lo, hi)
        self.velocity_clips += int(np.count_nonzero(v != c))
        self.previous = v
        return v


class Watchdog:
    """Deadline check of a fixed-rate loop (times in s from the loop's start).

    Parameters
    ----------
    rate_hz : float
        The loop's rate (Hz); tick ``k`` is due to end by ``(k + 1) / rate_hz``.
    margin_s : float
        How late a tick may end past its deadline (s) before :meth:`check` raises
        :class:`WatchdogTrip`.
    """

    def __init__(self, rate_hz: float, margin_s: float):
        self.period_s = 1.0 / float(rate_hz)
        self.margin_s = float(margin_s)
        self.worst_s = 0.0  # largest lateness seen (s)

    def check(self, k: int, end_s: float):
        """Tick ``k`` (0-based) ended at ``end_s``; raise :class:`WatchdogTrip` if too late.

        Parameters
        ----------
        k : int
            Index of the tick (0-based).
        end_s : float
            When the tick ended (s since the loop started).
        """
        late = end_s - (k + 1) * self.period_s
        self.worst_s = max(self.worst_s, late)
        if late > self.margin_s:
            raise WatchdogTrip(f"watchdog: tick {k} ended {late * 1e3:.1f} ms after its deadline "
                               f"(margin {self.margin_s * 1e3:.0f} ms)")


@contextlib.contextmanager
def deferred_signals():
    """Ignore Ctrl-C (SIGINT) and SIGTERM for the block, in the main thread; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {sig: signal.signal(sig, lambda *a: None) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
