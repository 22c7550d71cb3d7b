"""An open-loop controller's commands for a whole run at once.

Open loop, :meth:`AdmittanceController.step <omegaturn.control.AdmittanceController.step>` ignores
the torques it is given: its commands are a function of time alone. A simulated trial asks for
them at every control tick, one Python call each (about 20 us); :func:`open_loop_ticks` computes
all of them in a few array operations. The controller's ``phase`` and its
:class:`~omegaturn.control.WaveBasis`'s ``profiles`` and ``angles`` take the arrays as they are
(elementwise, or one product per row); the sine terms, the amplitudes with the zero deviation added
as ``step`` adds it, and the joint limits are ``step``'s formulas written per row in the same
order. So the numbers are the same, bit for bit (``tests/test_control.py`` compares them with
``==`` for every gait family and both ``jacobian`` settings).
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
    basis, gait = controller.basis, controller.gait
    tau = controller.phase(t)  # elementwise, as for one time
    sp = basis._spatial
    if basis._two_wave:  # WaveBasis.sines, per row
        S = np.empty(tau.shape + (2, sp[0].shape[0]))
        np.add((tau + gait.psi)[:, None], sp[0], out=S[:, 0])
        np.add(tau[:, None], sp[1], out=S[:, 1])
        np.sin(S, out=S)
    else:
        S = np.sin(tau[:, None] + sp[0])[:, None, :]
    g = np.broadcast_to(np.atleast_2d(basis.profiles(tau)).T, tau.shape + (len(basis.names),))  # (K, n_waves)
    zero = controller.deviation  # zeros while open loop; added where step adds it
    if controller.settings.jacobian == "sines":
        amplitudes = basis.parameters * g + zero
    else:
        amplitudes = (basis.parameters + zero) * g
    theta = basis.angles(tau, amplitudes[:, None, :], S)[:, 0]  # one (1, n_waves) @ (n_waves, N) per row
    return np.minimum(np.maximum(theta, controller._neg_theta_max), controller.theta_max), amplitudes
