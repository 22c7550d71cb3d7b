"""Is a trial's physics trustworthy, and did it turn as expected? (issue 10)

A trial gets one ``status``:

* ``"unstable"``: the physics failed. MuJoCo raised one of its warnings (``mjtWarning``: a
  singular inertia, a full contact or constraint buffer, NaN/inf/huge values in qpos, qvel, qacc
  or ctrl; after a bad state MuJoCo silently resets the model to its rest pose, so every later
  number would be wrong), a NaN or inf appeared in qpos or qvel, or a module left the scene (see
  ``SimSettings.escape_bl``), or the scene was not the one described (a rock pile whose pour
  failed or did not come to rest: ``Layout.failure``). The run stops there and publishes no
  turning number.
* ``"wrong_way"``: the mean turn per cycle goes against the expected direction by more than
  ``SimSettings.stuck_deg``.
* ``"stuck"``: some cycle turned by less than ``stuck_deg`` (the definition of
  :func:`omegaturn.sim.measure.stuck_cycles`).
* ``"ok"``: none of these.

The first matching status in this order wins. Statistics over trials
(:func:`omegaturn.sim.trials.trial_statistics`) leave unstable trials out of the means and count
every status.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from ..quasistatic import NotConvergedError
from .measure import stuck_cycles

__all__ = ["STATUSES", "UnstableSimulationError", "StabilityMonitor", "classify_trial", "captured_mujoco_warnings"]

#: Every trial status, in the order they are judged after "unstable".
STATUSES = ("ok", "unstable", "stuck", "wrong_way")


class UnstableSimulationError(NotConvergedError):
    """Raised when a caller asks for a number from a trial whose physics went unstable (the CLI
    treats it like a solver that did not converge: one line, exit code 3)."""


@contextlib.contextmanager
def captured_mujoco_warnings():
    """Collect MuJoCo's warning texts in a list instead of letting MuJoCo print them (library code
    prints nothing); the previous handler is restored on exit."""
    import mujoco
    texts: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: texts.append(" ".join(str(msg).split())))
    try:
        yield texts
    finally:
        mujoco.set_mju_user_warning(previous)


def mujoco_warnings(data) -> dict[str, int]:
    """Non-zero MuJoCo warning counters of an MjData, by name (e.g. ``{"mjWARN_BADQACC": 1}``)."""
    import mujoco
    n = data.warning.number
    return {mujoco.mjtWarning(i).name: int(n[i]) for i in np.flatnonzero(n)}


class StabilityMonitor:
    """Watches one MjData for MuJoCo warnings, non-finite state and modules leaving the scene.

    Parameters
    ----------
    model, data : the compiled MjModel and its MjData (at the start pose).
    body_ids : (B,) int ids of the robot's bodies.
    body_length_m : float
    escape_bl, cycles : see :class:`omegaturn.sim.SimSettings`.
    failure : str
        Why the scene cannot be trusted (``Layout.failure``), or "".
    """

    def __init__(self, model, data, body_ids, *, body_length_m: float, escape_bl: float, cycles: int,
                 failure: str = ""):
        self.data = data
        self.body_ids = np.asarray(body_ids, dtype=int)
        horizontal_m = escape_bl * (cycles + 1) * body_length_m
        #: Limits on |x - x0|, |y - y0| (around the start centre) and |z| (m).
        self.limits = np.array([horizontal_m, horizontal_m, escape_bl * body_length_m])
        self.reference = np.array([*data.xpos[self.body_ids, :2].mean(axis=0), 0.0])
        #: Why the scene itself cannot be trusted ("" if it can): every check fails with it.
        self.failure = failure
        self.message = ""
        #: MuJoCo's own warning texts, when collected (:func:`captured_mujoco_warnings`).
        self.texts: list[str] = []

    def warnings(self) -> dict[str, int]:
        """Non-zero MuJoCo warning counters so far, by name (e.g. ``{"mjWARN_BADQACC": 1}``)."""
        return mujoco_warnings(self.data)

    def check(self, t: float) -> bool:
        """True while the state is trustworthy; otherwise sets :attr:`message` (one line).

        Parameters
        ----------
        t : float
            Time of the current control tick (s), for the message.
        """
        d = self.data
        if self.failure:
            self.message = self.failure
            return False
        if d.warning.number.any():
            self.message = f"MuJoCo warning {', '.join(self.warnings())} by t = {t:.2f} s"
            if self.texts:
                self.message += f" ({self.texts[0]})"
            return False
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            self.message = f"non-finite state (NaN or inf in qpos/qvel) at t = {t:.2f} s"
            return False
        dev = np.abs(d.xpos[self.body_ids] - self.reference)  # |dx|, |dy|, |z| (m) of each module
        if (dev > self.limits).any():
            far = dev.max(axis=0)
            self.message = (f"a module left the scene at t = {t:.2f} s ({far[2]:.3g} m from the ground "
                            f"plane, {max(far[0], far[1]):.3g} m from the start along x or y)")
            return False
        return True


def classify_trial(per_cycle_rad, *, unstable: bool, expected_sign: int, stuck_deg: float,
                   message: str = "") -> tuple[str, str]:
    """The status of a trial and a one-line message (see the module docstring).

    Parameters
    ----------
    per_cycle_rad : array_like
        Shape (cycles,): heading change per cycle (rad, CCW positive).
    unstable : bool
        The physics failed (:class:`StabilityMonitor`); ``message`` says how.
    expected_sign : {-1, 0, +1}
        The direction the gait should turn; 0 = no expectation (wrong way is not judged).
    stuck_deg : float
        The threshold (deg).
    message : str
        The monitor's message, returned for an unstable trial.
    """
    if unstable:
        return "unstable", message or "unstable physics"
    per = np.asarray(per_cycle_rad, dtype=float)
    thr = math.radians(stuck_deg)
    mean = float(per.mean())
    if expected_sign and expected_sign * mean < -thr:
        return "wrong_way", (f"turned {math.degrees(mean):+.1f} deg per cycle, against the expected "
                             f"{'counter-clockwise' if expected_sign > 0 else 'clockwise'} turn")
    n = int(stuck_cycles(per, thr).sum())
    if n:
        return "stuck", f"{n} of {len(per)} cycle(s) turned less than {stuck_deg:g} deg"
    return "ok", ""
