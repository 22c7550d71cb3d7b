"""The two-wave template of eq. (1) with the prescribed amplitude and phase functions of eq. (4).

    theta_i(tau) = A_f(tau) sin(tau_f + 2 pi k_f i / N) + A_o(tau) sin(tau_o + 2 pi k_o i / N)

with tau_o = tau, tau_f = tau + psi (eq. 4, f3), A_f(tau) = a_f (gamma + sin(tau_f + phi_f)) (f1)
and A_o(tau) = A_o (1 + sin(tau_o + phi_o)) (f2); omega_o = omega_f, so one phase drives both waves.
k_o = 1 is the omega turn, k_o = 0 the two-wave form of the offset turn, k_o = k_f the geometric turn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Gait, Param, register

__all__ = ["TwoWave", "Geometric", "two_wave_angles", "two_wave_shape_angles", "forward_amplitude",
           "omega_amplitude", "wave_phases", "joint_phases", "fixed_wave_terms"]

_TWO_WAVE_PARAMS = (
    Param("k_f", "k_f", 0.0, 10.0, None, "forward-wave spatial frequency (waves on the body)"),
    Param("k_o", "k_o", 0.0, 10.0, None, "omega-wave spatial frequency"),
    Param("a_f", "a_f_deg", 0.0, 180.0, None, "forward-wave amplitude scale a_f of f1", angle=True),
    Param("gamma", "gamma", -10.0, 10.0, None, "forward-amplitude offset gamma of f1"),
    Param("phi_f", "phi_f_deg", -720.0, 720.0, 0.0, "phase phi_f of the forward amplitude f1", angle=True),
    Param("A_o", "A_o_deg", 0.0, 180.0, None, "omega-wave amplitude scale A_o of f2", angle=True),
    Param("phi_o", "phi_o_deg", -720.0, 720.0, 0.0, "phase phi_o of the omega amplitude f2", angle=True),
    Param("psi", "psi_deg", -720.0, 720.0, None, "phase lag psi between the waves (f3)", angle=True),
)


def joint_phases(n_joints: int, k) -> np.ndarray:
    """Spatial phases ``2 pi k i / N`` of eq. (1) at the joints i = 1..N.

    Parameters
    ----------
    n_joints : int
        Number of joints N.
    k : float or array_like
        Spatial frequency (waves per body).

    Returns
    -------
    ndarray, shape ``shape(k) + (N,)``
        Phases (rad).
    """
    idx = np.arange(1, n_joints + 1, dtype=float)
    return 2 * np.pi * np.asarray(k, dtype=float)[..., None] * idx / n_joints


#: The parameter-independent terms of the two-wave angles by (N, k_f, k_o, phases) (the
#: optimizer's :meth:`~omegaturn.design.TwoWaveFamily.angle_jacobian` asks for the same phase grids at every point). A few grids per problem; cleared when full.
_WAVE_TERMS: dict = {}


def fixed_wave_terms(n_joints: int, k_f: float, k_o: float, tau) -> tuple:
    """``joint_phases(N, k_f)`` and ``sin``, ``cos`` of the omega wave's phases ``tau + joint_phases(N,
    k_o)`` at the phases ``tau`` (T, 1): read-only arrays, computed once per grid (the same numbers
    as computing them at every call).

    Parameters
    ----------
    n_joints : int
        Number of joints N.
    k_f, k_o : float
        Spatial frequencies of the forward and the omega wave.
    tau : ndarray, shape (T, 1)
        Phases (rad).

    Returns
    -------
    tuple of three read-only ndarrays
        Shapes (N,), (T, N), (T, N).
    """
    key = (n_joints, k_f, k_o, tau.tobytes())
    hit = _WAVE_TERMS.get(key)
    if hit is None:
        if len(_WAVE_TERMS) >= 64:
            _WAVE_TERMS.clear()
        po = tau + joint_phases(n_joints, k_o)
        hit = (joint_phases(n_joints, k_f), np.sin(po), np.cos(po))
        for v in hit:
            v.setflags(write=False)
        _WAVE_TERMS[key] = hit
    return hit


def wave_phases(tau_f, tau_o, *, n_joints: int, k_f, k_o):
    """Arguments of the two sines of eq. (1), ``tau_f + 2 pi k_f i / N`` and ``tau_o + 2 pi k_o i / N``.

    Parameters
    ----------
    tau_f, tau_o : float or array_like
        Temporal phases of the forward and the omega wave (rad).
    n_joints : int
        Number of joints N.
    k_f, k_o : float or array_like
        Spatial frequencies of the two waves.

    Returns
    -------
    tuple of two ndarrays, shape ``broadcast(tau_f, tau_o, k) + (N,)``
        The forward and the omega wave's phases at every joint (rad).
    """
    tau_f, tau_o = np.asarray(tau_f, dtype=float), np.asarray(tau_o, dtype=float)
    return tau_f[..., None] + joint_phases(n_joints, k_f), tau_o[..., None] + joint_phases(n_joints, k_o)


def forward_amplitude(tau_f, *, a_f, gamma, phi_f, derivative: bool = False):
    """f1 of eq. (4): ``A_f = a_f (gamma + sin(tau_f + phi_f))``.

    Parameters
    ----------
    tau_f : float or array_like
        Phase of the forward wave (rad).
    a_f : float or array_like
        Amplitude scale (rad).
    gamma : float or array_like
        Offset of the modulation (dimensionless).
    phi_f : float or array_like
        Phase of the modulation (rad).
    derivative : bool
        Also return ``dA_f / dtau_f``.

    Returns
    -------
    ndarray or tuple of ndarrays
        ``A_f`` (rad), broadcast over the arguments; with ``derivative`` ``(A_f, dA_f/dtau_f)``.
    """
    tau_f = np.asarray(tau_f, dtype=float)
    A = a_f * (gamma + np.sin(tau_f + phi_f))
    return (A, a_f * np.cos(tau_f + phi_f)) if derivative else A


def omega_amplitude(tau_o, *, A_o, phi_o, derivative: bool = False):
    """f2 of eq. (4): ``A_o(tau_o) = A_o (1 + sin(tau_o + phi_o))``.

    Parameters
    ----------
    tau_o : float or array_like
        Phase of the omega wave (rad).
    A_o : float or array_like
        Amplitude scale (rad).
    phi_o : float or array_like
        Phase of the modulation (rad).
    derivative : bool
        Also return ``dA_o / dtau_o``.

    Returns
    -------
    ndarray or tuple of ndarrays
        ``A_o(tau_o)`` (rad), broadcast over the arguments; with ``derivative`` also its derivative.
    """
    tau_o = np.asarray(tau_o, dtype=float)
    A = A_o * (1 + np.sin(tau_o + phi_o))
    return (A, A_o * np.cos(tau_o + phi_o)) if derivative else A


def two_wave_shape_angles(A_f, tau_f, A_o, tau_o, *, n_joints: int, k_f, k_o) -> np.ndarray:
    """Eq. (1): ``theta_i = A_f sin(tau_f + 2 pi k_f i / N) + A_o sin(tau_o + 2 pi k_o i / N)``.

    Parameters
    ----------
    A_f, tau_f, A_o, tau_o : float or array_like
        Shape variables ``m`` (rad); they broadcast against each other (and ``k_f``, ``k_o``).
    n_joints : int
        Number of joints N.
    k_f, k_o : float or array_like
        Spatial frequencies of the forward and the omega wave.

    Returns
    -------
    ndarray, shape ``broadcast shape + (N,)``
        Joint angles (rad).
    """
    pf, po = wave_phases(tau_f, tau_o, n_joints=n_joints, k_f=k_f, k_o=k_o)
    return (np.asarray(A_f, dtype=float)[..., None] * np.sin(pf)
            + np.asarray(A_o, dtype=float)[..., None] * np.sin(po))


def two_wave_angles(tau, *, n_joints: int, k_f, k_o, a_f, gamma, phi_f, A_o, phi_o, psi,
                    rates: bool = False):
    """Joint angles of the two-wave template, eq. (1) with eq. (4): the one implementation.

    Parameters
    ----------
    tau : array_like, shape (T,) or any
        Gait phase (rad); tau_o = tau and tau_f = tau + psi (f3).
    n_joints : int
        Number of joints N.
    k_f, k_o, a_f, gamma, phi_f, A_o, phi_o, psi : float or ndarray
        Template parameters (rad for angles); arrays of shape ``(K, 1)`` with ``tau`` of shape
        ``(T,)`` evaluate K gaits at once.
    rates : bool
        Also return d theta / d tau.

    Returns
    -------
    theta : ndarray, shape ``broadcast(tau, params) + (N,)``
        Joint angles (rad); with ``rates`` the tuple ``(theta, dtheta_dtau)``.
    """
    tau = np.asarray(tau, dtype=float)
    tf, to = tau + psi, tau
    if not rates:
        return two_wave_shape_angles(forward_amplitude(tf, a_f=a_f, gamma=gamma, phi_f=phi_f), tf,
                                     omega_amplitude(to, A_o=A_o, phi_o=phi_o), to,
                                     n_joints=n_joints, k_f=k_f, k_o=k_o)
    Af, dAf = (v[..., None] for v in forward_amplitude(tf, a_f=a_f, gamma=gamma, phi_f=phi_f, derivative=True))
    Ao, dAo = (v[..., None] for v in omega_amplitude(to, A_o=A_o, phi_o=phi_o, derivative=True))
    pf, po = wave_phases(tf, to, n_joints=n_joints, k_f=k_f, k_o=k_o)
    sf, so = np.sin(pf), np.sin(po)
    theta = Af * sf + Ao * so
    return theta, dAf * sf + Af * np.cos(pf) + dAo * so + Ao * np.cos(po)


@register("two-wave")
@dataclass(frozen=True)
class TwoWave(Gait):
    """Two-wave template, eq. (1) with eq. (4). Angles in radians.

    Parameters
    ----------
    n_joints : int
        Number of yaw joints N.
    k_f : float
        Spatial frequency of the forward wave (waves per body).
    k_o : float
        Spatial frequency of the omega wave.
    a_f : float
        Amplitude scale of the forward wave (rad), f1 of eq. (4).
    gamma : float
        Offset of the forward amplitude's modulation (dimensionless), f1.
    phi_f : float
        Phase of the forward amplitude's modulation (rad), f1.
    A_o : float
        Amplitude scale of the omega wave (rad), f2.
    phi_o : float
        Phase of the omega amplitude's modulation (rad), f2.
    psi : float
        Phase lag of the forward wave, ``tau_f = tau_o + psi`` (rad), f3.

    Examples
    --------
    >>> import numpy as np
    >>> from omegaturn import TwoWave
    >>> g = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=0.66, gamma=0.14, phi_f=2.69,
    ...             A_o=np.pi / 4, phi_o=-2.6, psi=2.36)
    >>> g.angles(np.linspace(0, 2 * np.pi, 64)).shape   # (time, joint), rad
    (64, 8)
    """

    n_joints: int
    k_f: float
    k_o: float
    a_f: float
    gamma: float
    phi_f: float
    A_o: float
    phi_o: float
    psi: float

    PARAMS = _TWO_WAVE_PARAMS
    DOC = "forward wave + omega wave, eq. (1) with the amplitude/phase functions of eq. (4)"
    EXAMPLE = {"joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 38.0, "gamma": 0.14, "phi_f_deg": 154.0,
               "A_o_deg": 45.0, "phi_o_deg": -149.0, "psi_deg": 135.0}

    def angles(self, tau):
        return two_wave_angles(tau, **self.params())

    def rates(self, tau):
        return two_wave_angles(tau, rates=True, **self.params())[1]

    def angles_and_rates(self, tau):
        return two_wave_angles(tau, rates=True, **self.params())

    def wave_amplitudes(self, tau):
        """(A_f(tau), A_o(tau)) of eq. (4), each of ``tau``'s shape (rad).

        Parameters
        ----------
        tau : array_like
            Gait phases (rad), any shape.
        """
        tau = np.asarray(tau, dtype=float)
        return (forward_amplitude(tau + self.psi, a_f=self.a_f, gamma=self.gamma, phi_f=self.phi_f),
                omega_amplitude(tau, A_o=self.A_o, phi_o=self.phi_o))


@register("geometric")
@dataclass(frozen=True)
class Geometric(Gait):
    """Geometric turn: the two-wave template with k_o = k_f (Background, Reference Turning Gaits).

    Parameters
    ----------
    n_joints : int
        Number of yaw joints N.
    k_f : float
        Spatial frequency of the forward wave (waves per body).
    a_f : float
        Amplitude scale of the forward wave (rad), f1 of eq. (4).
    gamma : float
        Offset of the forward amplitude's modulation (dimensionless), f1.
    phi_f : float
        Phase of the forward amplitude's modulation (rad), f1.
    A_o : float
        Amplitude scale of the omega wave (rad), f2.
    phi_o : float
        Phase of the omega amplitude's modulation (rad), f2.
    psi : float
        Phase lag of the forward wave, ``tau_f = tau_o + psi`` (rad), f3.
    """

    n_joints: int
    k_f: float
    a_f: float
    gamma: float
    phi_f: float
    A_o: float
    phi_o: float
    psi: float

    PARAMS = tuple(p for p in _TWO_WAVE_PARAMS if p.name != "k_o")
    DOC = "geometric turn: two-wave template with k_o = k_f"
    EXAMPLE = {"joints": 8, "k_f": 1.5, "a_f_deg": 30.0, "gamma": 0.5, "phi_f_deg": 0.0,
               "A_o_deg": 20.0, "phi_o_deg": 0.0, "psi_deg": 90.0}

    @property
    def k_o(self) -> float:
        return self.k_f

    def as_two_wave(self) -> TwoWave:
        return TwoWave(k_o=self.k_f, **self.params())

    def angles(self, tau):
        return self.as_two_wave().angles(tau)

    def rates(self, tau):
        return self.as_two_wave().rates(tau)

    def wave_amplitudes(self, tau):
        return self.as_two_wave().wave_amplitudes(tau)
