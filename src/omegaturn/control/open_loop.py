"""An open-loop controller's commands for a whole run at once.

Open loop, :meth:`AdmittanceController.step <omegaturn.control.AdmittanceController.step>` ignores
the torques it is given: its commands are a function of time alone. A simulated trial asks for
them at every control tick, one Python call each (about 20 us); :func:`open_loop_ticks` computes
all of them in a few array operations: the controller's ``phase``, its
:class:`~omegaturn.control.WaveBasis`'s ``sines`` and ``profiles``, and the amplitudes, products and
joint limits ``step`` computes (``AdmittanceController._command``) take the arrays as they are
(elementwise, or one product per row). So the numbers are the same, bit for bit
(``tests/test_control.py`` compares them with ``==`` for every gait family and both ``jacobian``
settings).
"""

from __future__ import annotations

import numpy as np

from .._validate import InputError

__all__ = ["open_loop_ticks"]


def open_loop_ticks(controller, t) -> tuple[np.ndarray, np.ndarray]:
    """The commands and wave amplitudes an open-loop controller gives at times ``t``.

    The controller is not changed (``step`` would advance its clock and amplitudes).

    Parameters
    ----------
    controller : AdmittanceController
        With ``settings.compliant`` False (a compliant controller's commands depend on the torques).
    t : array_like, shape (K,)
        Times since the gait started (s), not decreasing (as ``step`` requires of its calls).

    Returns
    -------
    commands : ndarray, shape (K, N)
        What ``controller.step(t[k], ...)`` returns (rad).
    amplitudes : ndarray, shape (K, n_waves)
        ``controller.amplitudes`` after that step (rad).
    """
    if controller.settings.compliant:
        raise InputError("controller: open_loop_ticks needs an open-loop controller (compliant is false)")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) >= 0):
        why = (f"got shape {t.shape}" if t.ndim != 1 else "got a value that is not finite"
               if not np.all(np.isfinite(t)) else "they go backwards")
        raise InputError(f"t: expected finite, non-decreasing times (s) in one row; {why}")
    basis = controller.basis
    tau = controller.phase(t)  # elementwise, as for one time
    g = np.broadcast_to(np.atleast_2d(basis.profiles(tau)).T, tau.shape + (len(basis.names),))  # (K, n_waves)
    return controller._command(tau, basis.sines(tau), g, controller.deviation)  # zeros while open loop
