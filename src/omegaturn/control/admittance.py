"""The admittance controller of eq. 6 and its parts (see :mod:`omegaturn.control` for the theory).

The settings (:class:`AdmittanceSettings`), the amplitude dynamics, the wave basis of a gait and
:class:`AdmittanceController`, which runs unchanged in MuJoCo and on servos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validate import InputError, check_choice, check_real, show
from ..gaits.base import Gait
from ..gaits.frequency import FrequencyTurn
from ..gaits.serpenoid import Serpenoid
from ..gaits.two_wave import Geometric, TwoWave, forward_amplitude, joint_phases, omega_amplitude

__all__ = ["AdmittanceSettings", "AmplitudeDynamics", "WaveBasis", "wave_basis",
           "nominal_gait", "AdmittanceController", "PAPER_GAINS"]

_DEG = math.pi / 180.0

#: The paper's gains: M = I, B = 8 I, K = 8 I (eq. 6).
PAPER_GAINS = (1.0, 8.0, 8.0)


@dataclass(frozen=True)
class AdmittanceSettings:
    """Settings of the amplitude admittance controller (see the module docstring for the choices).

    Parameters
    ----------
    compliant : bool
        False: open loop (the same object and code path, the amplitudes stay nominal).
    mass, damping, stiffness : float
        M, B, K of eq. (6) as multiples of the identity; the paper's 1, 8, 8. Each in (0, 1e6].
    torque_unit_nm : float
        The torque that counts as 1 in eq. (6) (N m), in (0, 1e3].
    torque_reference : {"baseline", "raw"}
        What the measured servo torque is compared with to get the external torque.
    deadband_nm : float
        Soft deadband on each joint's external torque (N m), in [0, 1e3].
    filter_s : float
        Time constant of the low-pass filter on the external torque (s); 0 = no filter. In [0, 10].
    nominal_amplitudes_deg : tuple of float or None
        Nominal amplitude parameters A_0 (deg), one per wave (two-wave: ``(a_f, A_o)`` of eq. 4;
        single wave: ``(A,)``), replacing the gait's; None = the gait's own.
    jacobian : {"sines", "parameters"}
        Which amplitudes comply (see the module docstring).
    max_deviation_deg : float
        Largest |A - A_0| (deg), in (0, 180].
    """

    compliant: bool = True
    mass: float = PAPER_GAINS[0]
    damping: float = PAPER_GAINS[1]
    stiffness: float = PAPER_GAINS[2]
    torque_unit_nm: float = 4.0
    torque_reference: str = "baseline"
    deadband_nm: float = 0.05
    filter_s: float = 0.1
    nominal_amplitudes_deg: tuple[float, ...] | None = None
    max_deviation_deg: float = 45.0
    jacobian: str = "sines"

    def __post_init__(self):
        if not isinstance(self.compliant, bool):
            raise InputError(f"compliant: expected true or false, got {self.compliant!r}")
        for name, hi in (("mass", 1e6), ("damping", 1e6), ("stiffness", 1e6), ("torque_unit_nm", 1e3)):
            object.__setattr__(self, name, check_real(name, getattr(self, name), 0.0, hi, lo_open=True))
        check_choice("torque_reference", self.torque_reference, ("baseline", "raw"))
        check_choice("jacobian", self.jacobian, ("sines", "parameters"))
        object.__setattr__(self, "deadband_nm", check_real("deadband_nm", self.deadband_nm, 0.0, 1e3))
        object.__setattr__(self, "filter_s", check_real("filter_s", self.filter_s, 0.0, 10.0))
        if self.nominal_amplitudes_deg is not None:
            amps = tuple(check_real(f"nominal_amplitudes_deg[{k}]", a, 0.0, 180.0)
                         for k, a in enumerate(self.nominal_amplitudes_deg))
            if not amps:
                raise InputError("nominal_amplitudes_deg: expected one value per wave, got none")
            object.__setattr__(self, "nominal_amplitudes_deg", amps)
        object.__setattr__(self, "max_deviation_deg",
                           check_real("max_deviation_deg", self.max_deviation_deg, 0.0, 180.0, lo_open=True))

    def with_(self, **changes) -> "AdmittanceSettings":
        from dataclasses import replace
        return replace(self, **changes)

    def to_dict(self) -> dict:
        from dataclasses import asdict
        d = asdict(self)
        if d["nominal_amplitudes_deg"] is not None:
            d["nominal_amplitudes_deg"] = list(d["nominal_amplitudes_deg"])
        return d


class AmplitudeDynamics:
    """``m x'' + b x' + k x = f`` for a vector ``x`` (n,), advanced exactly under a constant ``f``.

    The zero-order-hold discretization ``[x, x']_{next} = Phi [x, x'] + Gamma f`` with
    ``Phi = expm(A dt)`` is exact for piecewise-constant forcing, hence stable for any dt > 0.

    Parameters
    ----------
    n : int
        Dimension of ``x`` (the number of wave amplitudes).
    mass, damping, stiffness : float
        The scalar coefficients ``m``, ``b``, ``k`` (the paper's M, B, K are multiples of I).
    """

    def __init__(self, n: int, mass: float, damping: float, stiffness: float):
        self.n = int(n)
        self.mass, self.damping, self.stiffness = float(mass), float(damping), float(stiffness)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._floats: dict[float, tuple] = {}  # the same entries as plain floats (the per-tick step)
        self.reset()

    def reset(self):
        self.x = np.zeros(self.n)
        self.v = np.zeros(self.n)

    def _discrete(self, dt: float):
        key = round(dt, 12)
        if key not in self._cache:
            from scipy.linalg import expm
            a = np.zeros((3, 3))
            a[0, 1] = 1.0
            a[1, 0] = -self.stiffness / self.mass
            a[1, 1] = -self.damping / self.mass
            a[1, 2] = 1.0 / self.mass
            e = expm(a * dt)
            self._cache[key] = (e[:2, :2], e[:2, 2])
            self._floats[key] = tuple(float(v) for v in (e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]))
        return self._cache[key]

    def step(self, dt: float, force) -> np.ndarray:
        """Advance by ``dt`` (s) under the constant generalized force ``force`` (n,); returns x.

        Parameters
        ----------
        dt : float
            Time step (s); no change for dt <= 0.
        force : array_like
            Generalized force held over the step, shape (n,).
        """
        if dt <= 0:
            return self.x
        key = round(dt, 12)
        if key not in self._floats:
            self._discrete(dt)
        p00, p01, p10, p11, g0, g1 = self._floats[key]  # the same numbers as phi, gam, as floats
        f = np.asarray(force, dtype=float)
        if f.shape == self.x.shape and self.n <= 4:
            xs, vs, fs = self.x.tolist(), self.v.tolist(), f.tolist()  # the same IEEE operations, on floats
            self.x = np.array([p00 * a + p01 * b + g0 * c for a, b, c in zip(xs, vs, fs)])
            self.v = np.array([p10 * a + p11 * b + g1 * c for a, b, c in zip(xs, vs, fs)])
            return self.x
        x = p00 * self.x + p01 * self.v + g0 * f
        v = p10 * self.x + p11 * self.v + g1 * f
        self.x, self.v = x, v
        return self.x

    def equilibrium(self, force) -> np.ndarray:
        """Static deviation ``K^-1 f`` under a constant force.

        Parameters
        ----------
        force : array_like
            Constant generalized force, shape (n,).
        """
        return np.asarray(force, dtype=float) / self.stiffness

    @property
    def poles(self) -> np.ndarray:
        """Roots of ``m s^2 + b s + k`` (1/s); negative real parts mean stable."""
        return np.roots([self.mass, self.damping, self.stiffness])


@dataclass(frozen=True)
class WaveBasis:
    """A gait written as waves: ``theta(tau) = sum_k a_k g_k(tau) S_k(tau) + offset``.

    ``parameters`` (n_waves,) rad: the amplitude parameters (two-wave: ``a_f, A_o`` of eq. 4;
    single wave: ``A``); ``profiles(tau)`` (n_waves,): the amplitude profiles ``g`` (two-wave:
    ``gamma + sin(tau + psi + phi_f)`` and ``1 + sin(tau + phi_o)``; single wave: 1), so the wave
    amplitudes of eq. (1) are ``parameters * profiles``; ``sines(tau)`` (n_waves, N): the sine terms
    (the paper's J); ``offset`` (N,) rad: the offset turn's kappa.

    Parameters
    ----------
    gait : Gait
        The gait (two-wave, geometric, serpenoid/offset, frequency turn).
    names : tuple of str
        Names of the wave amplitudes (``("A_f", "A_o")`` or ``("A",)``, ...).
    """

    gait: Gait
    names: tuple[str, ...]

    @cached_property
    def parameters(self) -> np.ndarray:
        g = self.gait
        if isinstance(g, (TwoWave, Geometric)):
            return np.array([g.a_f, g.A_o])
        if isinstance(g, FrequencyTurn):
            return np.array([g.A_h])
        return np.array([g.A])

    @cached_property
    def _spatial(self) -> tuple:
        """The spatial phases of the sine terms, computed once (the controller asks every tick)."""
        g = self.gait
        if isinstance(g, (TwoWave, Geometric)):
            return joint_phases(g.n_joints, g.k_f), joint_phases(g.n_joints, g.k_o)
        k = g.k_h if isinstance(g, FrequencyTurn) else g.k  # the frequency turn's horizontal wave
        return (2 * np.pi * k * g.joint_index / g.n_joints,)

    def profiles(self, tau: float) -> np.ndarray:
        g = self.gait
        if self._two_wave:
            # eq. (4) with unit scales a_f = A_o = 1: the profiles g_f, g_o
            return np.array([forward_amplitude(tau + g.psi, a_f=1.0, gamma=g.gamma, phi_f=g.phi_f),
                             omega_amplitude(tau, A_o=1.0, phi_o=g.phi_o)], dtype=float)
        return np.ones(1)

    @cached_property
    def _two_wave(self) -> bool:
        return isinstance(self.gait, (TwoWave, Geometric))

    def sines(self, tau) -> np.ndarray:
        sp, tau = self._spatial, np.asarray(tau, dtype=float)  # one phase, or rows of them (..., n_waves, N)
        if self._two_wave:  # eq. (1)'s arguments, as wave_phases writes them
            out = np.empty(tau.shape + (2, sp[0].shape[0]))
            np.add((tau + self.gait.psi)[..., None], sp[0], out=out[..., 0, :])
            np.add(tau[..., None], sp[1], out=out[..., 1, :])
            return np.sin(out, out=out)
        return np.sin(tau[..., None] + sp[0])[..., None, :]

    def amplitudes(self, tau: float) -> np.ndarray:
        """Nominal wave amplitudes (n_waves,) rad of eq. (1) at phase ``tau``.

        Parameters
        ----------
        tau : float
            Gait phase (rad).
        """
        return self.parameters * self.profiles(tau)

    @cached_property
    def offset(self) -> np.ndarray:
        g = self.gait
        kappa = getattr(g, "kappa", 0.0) if isinstance(g, Serpenoid) else 0.0
        return np.full(g.n_joints, float(kappa))

    def angles(self, tau: float, amplitudes, sines=None) -> np.ndarray:
        """Joint angles (N,) rad for the given wave amplitudes (n_waves,) at phase ``tau``.

        Parameters
        ----------
        tau : float
            Gait phase (rad).
        amplitudes : array_like
            Wave amplitudes, shape (n_waves,) (rad).
        sines : ndarray or None
            :meth:`sines` at ``tau`` when the caller has them (None: computed here).
        """
        S = self.sines(tau) if sines is None else sines
        return np.asarray(amplitudes, dtype=float) @ S + self.offset


def _check_gait(gait):
    if not isinstance(gait, (TwoWave, Geometric, Serpenoid, FrequencyTurn)):
        raise InputError(f"gait: compliance needs a two-wave, geometric, serpenoid, offset or frequency "
                         f"gait, not {gait.NAME!r}")


def nominal_gait(gait: Gait, settings: AdmittanceSettings = AdmittanceSettings()) -> Gait:
    """The open-loop gait the controller runs when nothing pushes.

    Parameters
    ----------
    gait : Gait
        The gait.
    settings : AdmittanceSettings
        The controller settings; their ``nominal_amplitudes_deg`` (if given) replace the gait's
        amplitude parameters.

    Returns
    -------
    Gait
        ``gait`` itself, or the gait with the nominal amplitude parameters.
    """
    if settings.nominal_amplitudes_deg is None:
        return gait
    _check_gait(gait)
    amps = tuple(a * _DEG for a in settings.nominal_amplitudes_deg)
    if isinstance(gait, (TwoWave, Geometric)):
        if len(amps) != 2:
            raise InputError(f"nominal_amplitudes_deg: a two-wave gait needs 2 values (a_f, A_o), got {len(amps)}")
        return gait.replace(a_f=amps[0], A_o=amps[1])
    if len(amps) != 1:
        raise InputError(f"nominal_amplitudes_deg: a single-wave gait needs 1 value (A), got {len(amps)}")
    if isinstance(gait, FrequencyTurn):
        return gait.replace(A_h=amps[0])
    return gait.replace(A=amps[0])


def wave_basis(gait: Gait) -> WaveBasis:
    """The wave decomposition of a gait (two-wave, geometric, serpenoid/offset).

    Parameters
    ----------
    gait : Gait
        The gait.

    Returns
    -------
    WaveBasis
        Its waves.
    """
    _check_gait(gait)
    names = ("A_f", "A_o") if isinstance(gait, (TwoWave, Geometric)) else (
        ("A_h",) if isinstance(gait, FrequencyTurn) else ("A",))
    return WaveBasis(gait, names)


def _joint_limits(theta_max, n_joints: int):
    """A scalar limit as a float, per-joint limits as an (N,) array; each in (0, pi]."""
    if isinstance(theta_max, np.ndarray) and theta_max.ndim == 0:
        theta_max = theta_max.item()
    if np.ndim(theta_max) == 0:
        return check_real("theta_max", theta_max, 0.0, math.pi, lo_open=True)
    try:
        lim = np.asarray(theta_max, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"theta_max: expected a number or {n_joints} numbers (rad), got {show(theta_max)}") from None
    if lim.shape != (n_joints,):
        raise InputError(f"theta_max: expected one limit or {n_joints} (one per joint), got shape {lim.shape}")
    for k, v in enumerate(lim):
        check_real(f"theta_max[{k}]", float(v), 0.0, math.pi, lo_open=True)
    return lim.copy()


class AdmittanceController:
    """Joint commands from time and measured joint torques, with compliant wave amplitudes.

    Each tick: ``theta_cmd = controller.step(t, tau_measured)``. It knows nothing of the simulator;
    a real robot calls it at its control rate with its servos' torque readings.

    Parameters
    ----------
    gait : Gait
        Two-wave, geometric, serpenoid or offset gait.
    period_s : float
        Gait period (s); the phase is ``2 pi t / period_s``.
    theta_max : float or array_like, shape (N,)
        Joint limit (rad), one for every joint or one per joint (joint 1, nearest the head,
        first; e.g. :attr:`omegaturn.robot.Robot.limits`); each in (0, pi]. Command ``i`` is
        clipped to ``[-theta_max_i, theta_max_i]``.
    settings : AdmittanceSettings
    baseline : (P, N) array or None
        Expected servo torques (N m) at P equally spaced phases of one cycle (phase ``2 pi p / P``),
        for ``torque_reference="baseline"``; interpolated periodically.

    Attributes
    ----------
    amplitudes : ndarray, shape (n_waves,)
        Current wave amplitudes of eq. (1) (rad), after each :meth:`step`.
    deviation : ndarray, shape (n_waves,)
        The state of eq. (6), deviation from the nominal amplitudes (rad).
    tau_ext : ndarray, shape (N,)
        Processed external torque (N m).
    force : ndarray, shape (n_waves,)
        ``J tau_ext``.
    """

    def __init__(self, gait: Gait, *, period_s: float, theta_max: float,
                 settings: AdmittanceSettings = AdmittanceSettings(), baseline=None):
        self.settings = settings
        self.gait = nominal_gait(gait, settings)
        self.basis = wave_basis(self.gait)
        self.period_s = check_real("period_s", period_s, 0.0, 1e12, lo_open=True)
        N = self.gait.n_joints
        self.theta_max = _joint_limits(theta_max, N)
        self._neg_theta_max = -self.theta_max
        if baseline is not None:
            baseline = np.asarray(baseline, dtype=float)
            if baseline.ndim != 2 or baseline.shape[1] != N or baseline.shape[0] < 2:
                raise InputError(f"baseline: expected shape (phases >= 2, {N}), got {baseline.shape}")
        elif settings.compliant and settings.torque_reference == "baseline":
            raise InputError("baseline: torque_reference='baseline' needs a table of expected torques "
                             "(record one open-loop cycle on flat ground), or use torque_reference='raw'")
        self.baseline = baseline
        n = len(self.basis.names)
        self.dynamics = AmplitudeDynamics(n, settings.mass, settings.damping, settings.stiffness)
        self.reset()

    def reset(self):
        """Back to the nominal amplitudes, no filtered torque, no previous tick."""
        self.dynamics.reset()
        N = self.gait.n_joints
        self._t_prev = None
        self._tau_filt = np.zeros(N)
        self.tau_ext = np.zeros(N)
        self.force = np.zeros(len(self.basis.names))
        self.deviation = np.zeros(len(self.basis.names))
        self.amplitudes = self.basis.amplitudes(0.0)

    def jacobian(self, tau: float, sines=None, profiles=None) -> np.ndarray:
        """J (n_waves, N) at phase ``tau``: the sine terms, times the profiles for ``"parameters"``.

        Parameters
        ----------
        tau : float
            Gait phase (rad).
        sines, profiles : ndarray or None
            The basis's sines and profiles at ``tau`` when the caller has them (None: computed).
        """
        sines = self.basis.sines(tau) if sines is None else sines
        if self.settings.jacobian == "sines":
            return sines
        return (self.basis.profiles(tau) if profiles is None else profiles)[:, None] * sines

    def phase(self, t: float) -> float:
        return 2 * math.pi * t / self.period_s

    def expected_torque(self, tau: float) -> np.ndarray:
        """Baseline servo torque (N,) N m at phase ``tau`` (zeros for ``torque_reference='raw'``).

        Parameters
        ----------
        tau : float
            Gait phase (rad).
        """
        if self.baseline is None or self.settings.torque_reference == "raw":
            return np.zeros(self.gait.n_joints)
        P = self.baseline.shape[0]
        x = (tau / (2 * math.pi)) % 1.0 * P
        k0 = int(math.floor(x)) % P
        w = x - math.floor(x)
        return (1 - w) * self.baseline[k0] + w * self.baseline[(k0 + 1) % P]

    def external_torque(self, tau: float, tau_measured) -> np.ndarray:
        """Raw external torque estimate (N,) N m: ``-(tau_servo - tau_expected)``.

        Parameters
        ----------
        tau : float
            Gait phase (rad).
        tau_measured : array_like
            Measured servo torques, shape (N,) (N m).
        """
        return -(np.asarray(tau_measured, dtype=float) - self.expected_torque(tau))

    def step(self, t: float, tau_measured) -> np.ndarray:
        """One control tick at time ``t`` (s) with servo torques ``tau_measured`` (N,) N m
        (positive = turning the joint's rear link CCW). Returns joint commands (N,) rad.

        Parameters
        ----------
        t : float
            Time since the gait started (s); must not decrease between calls.
        tau_measured : array_like
            Measured servo torques, shape (N,) (N m).
        """
        s = self.settings
        tau = self.phase(t)
        S, g = self.basis.sines(tau), self.basis.profiles(tau)  # once per tick
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        if dt < 0:
            raise InputError(f"t: time went backwards ({t:g} s after {self._t_prev:g} s)")
        self._t_prev = t
        if s.compliant:
            raw = self.external_torque(tau, tau_measured)
            if s.filter_s > 0 and dt > 0:
                a = 1.0 - math.exp(-dt / s.filter_s)
                self._tau_filt = self._tau_filt + a * (raw - self._tau_filt)
            elif s.filter_s == 0:
                self._tau_filt = raw
            f = self._tau_filt
            self.tau_ext = np.sign(f) * np.maximum(np.abs(f) - s.deadband_nm, 0.0)
            self.force = self.jacobian(tau, S, g) @ (self.tau_ext / s.torque_unit_nm)  # J tau_ext, eq. (6)
            dev = self.dynamics.step(dt, self.force)
            lim = s.max_deviation_deg * _DEG
            if max(map(abs, dev.tolist())) > lim:
                self.dynamics.x = np.clip(dev, -lim, lim)
                self.dynamics.v = np.where(np.abs(dev) > lim, 0.0, self.dynamics.v)
            self.deviation = self.dynamics.x.copy()
        cmd, self.amplitudes = self._command(tau, S, g, self.deviation)
        return cmd

    def _command(self, tau, S, g, deviation):
        """(clipped commands, amplitudes) of one tick or rows of ticks; open loop: zero deviation."""
        p = self.basis.parameters
        amp = p * g + deviation if self.settings.jacobian == "sines" else (p + deviation) * g
        theta = self.basis.angles(tau, amp, S) if amp.ndim == 1 else self.basis.angles(tau, amp[:, None, :], S)[:, 0]
        return np.minimum(np.maximum(theta, self._neg_theta_max), self.theta_max), amp
