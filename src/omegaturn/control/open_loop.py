"""An open-loop controller's commands for a whole run at once.

Open loop, :meth:`AdmittanceController.step <omegaturn.control.AdmittanceController.step>` ignores
the torques it is given: its commands are a function of time alone. A simulated trial asks for
them at every control tick, one Python call each (about 20 us); :func:`open_loop_ticks` computes
all of them in a few array operations. It writes out the formulas of ``step`` (the phase, the sine
terms and amplitude profiles of :class:`~omegaturn.control.WaveBasis`, the amplitudes with the
zero deviation added as ``step`` adds it, the joint limits) elementwise in the same order, so the
numbers are the same, bit for bit (``tests/test_control.py`` compares them with ``==`` for every
gait family and both ``jacobian`` settings).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import InputError
from ..gaits.two_wave import forward_amplitude, omega_amplitude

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
    tau = 2 * math.pi * t / controller.period_s  # as AdmittanceController.phase
    sp = basis._spatial
    if basis._two_wave:  # WaveBasis.sines and .profiles, per row
        S = np.empty(tau.shape + (2, sp[0].shape[0]))
        np.add((tau + gait.psi)[:, None], sp[0], out=S[:, 0])
        np.add(tau[:, None], sp[1], out=S[:, 1])
        np.sin(S, out=S)
        g = np.stack([forward_amplitude(tau + gait.psi, a_f=1.0, gamma=gait.gamma, phi_f=gait.phi_f),
                      omega_amplitude(tau, A_o=1.0, phi_o=gait.phi_o)], axis=-1)
    else:
        S = np.sin(tau[:, None] + sp[0])[:, None, :]
        g = np.ones(tau.shape + (1,))
    zero = controller.deviation  # zeros while open loop; added where step adds it
    if controller.settings.jacobian == "sines":
        amplitudes = basis.parameters * g + zero
    else:
        amplitudes = (basis.parameters + zero) * g
    theta = (amplitudes[:, None, :] @ S)[:, 0] + basis.offset  # WaveBasis.angles, per row
    return np.minimum(np.maximum(theta, controller._neg_theta_max), controller.theta_max), amplitudes
