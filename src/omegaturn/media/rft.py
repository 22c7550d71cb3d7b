"""Granular media: resistive force theory (RFT) for a body lying on (slightly sunk into) a granular bed.

Granular RFT (Maladen et al. 2009, Science 325:314; Zhang & Goldman 2014, Phys. Fluids 26:101308;
surface form for snakes: Schiebel et al. 2020, eLife 9:e51412) gives the resistive force on each body
element as a function of the *attack angle* ``psi`` -- the direction of the element's velocity
relative to its axis -- and not of its speed (the grains are a "frictional fluid": quasi-static, rate
independent). The force has separate responses along the element's axis and across it:

    F = -w [ sgn(v.t) f_par(psi_r) t + sgn(v.n) f_perp(psi_r) n ],
    psi_r = atan(|v.n| / |v.t|) in [0, pi/2],

with ``t`` the unit forward tangent, ``n`` the left normal and ``w`` the element's normal load. The
curves ``f_par`` and ``f_perp`` (per unit load, dimensionless like friction coefficients) live on the
symmetry-reduced domain ``psi_r in [0, 90 deg]``; the signs extend them to the whole circle so that
the force is odd in the velocity and mirror symmetric about the element's axis (front/back symmetric
elements). Continuity needs ``f_perp(0) = 0`` and ``f_par(90 deg) = 0``.

Curves (:class:`~omegaturn.media.rft_presets.SurfaceRFT` for the presets,
:class:`~omegaturn.media.rft_curves.TabulatedCurves` for measured data) are turned
into one smooth representation: on the unit circle ``g_t(psi) = sgn(cos psi) f_par`` has only odd
cosine harmonics and ``g_n(psi) = sgn(sin psi) f_perp`` only odd sine harmonics, so

    g_t = Re sum_k a_k e^{i(2k+1)psi},   g_n = Im sum_k b_k e^{i(2k+1)psi},   k = 0..K-1,

with ``a_k, b_k`` the L2 projections of the curves
(:func:`~omegaturn.media.rft_curves.odd_harmonic_coefficients`). Off the unit
circle the law uses the rounded direction ``u = v / sqrt(|v|^2 + smooth^2)`` of
:mod:`omegaturn.media.base` and the polynomial lift ``e^{i psi} -> z = u_t + i u_n``:

    F = -w [ Re A(z) t + Im B(z) n ],   A(z) = sum_k a_k z^(2k+1),   B(z) = sum_k b_k z^(2k+1),

which equals the curves for ``|v| >> smooth``, is smooth (a polynomial) at ``v = 0`` and has the
analytic Jacobian ``dF/dv`` (``A`` and ``B`` are holomorphic). For isotropic Coulomb curves
(``f_par = mu cos psi``, ``f_perp = mu sin psi``) only ``a_0 = b_0 = mu`` survive and the law is
*exactly* :class:`~omegaturn.media.coulomb.Coulomb`, rounding included (tested).

Like every rate-independent law, the quasi-static motion does not change when both curves are
multiplied by a common factor; only their shapes and ratio matter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import InputError, check_int, show
from .base import ForceLaw, left_normal, register_medium
# The curves from tables and their harmonic projection live in rft_curves; re-exported here, where
# they were first defined, so that every import path of earlier releases keeps working.
from .rft_curves import (CSV_COLUMNS, CSV_MAX_BYTES, CSV_MAX_CELL, CSV_MAX_VALUE,  # noqa: F401
                         TabulatedCurves, _projection_rule, _series, odd_harmonic_coefficients,
                         preset_table, read_curves_csv, write_curves_csv)
from .rft_presets import _BB6MM, _GLASS_LP, DEFAULT_PRESET, HALF_PI, PRESETS, SurfaceRFT

__all__ = [
    "GranularRFT",
    "SurfaceRFT",
    "TabulatedCurves",
    "PRESETS",
    "DEFAULT_PRESET",
    "odd_harmonic_coefficients",
    "read_curves_csv",
    "write_curves_csv",
    "CSV_COLUMNS",
    "preset_table",
]


# --------------------------------------------------------------------------------------------
# The force law
# --------------------------------------------------------------------------------------------

def _poly_stack(coefs, z2):
    """Horner evaluation of several polynomials in ``z2``: coefs (M, K) -> (M,) + z2.shape."""
    c = np.broadcast_to(coefs[:, -1].reshape((-1,) + (1,) * z2.ndim), (coefs.shape[0],) + z2.shape)
    c = c.astype(complex)
    for k in range(coefs.shape[1] - 2, -1, -1):
        c = c * z2 + coefs[:, k].reshape((-1,) + (1,) * z2.ndim)
    return c


@register_medium("granular")
@dataclass(frozen=True)
class GranularRFT(ForceLaw):
    """Granular resistive force theory on the surface of a bed (see the module docstring).

    Use :meth:`from_spec` for ``granular:PRESET`` and ``granular:FILE.csv``.

    Parameters
    ----------
    curves : SurfaceRFT or TabulatedCurves
        Resistance along and across the element's axis versus the attack angle, per unit load.
        Default: the ``plastic-6mm`` preset (the paper's pool; an estimate).
    n_harmonics : int
        Odd harmonics kept in the smooth representation, in [1, 64]. 16 reproduces smooth curves
        to ~1e-6 of their peak; the cusp of Maladen's axial fit at psi = 0 (its axial drag grows
        linearly with |psi|) is rounded over ~pi/(2 K) (6 deg), a deviation of at most 2.2 % of the
        peak axial drag, which changes the rotation per cycle of the example by at most 0.005 deg
        and of 30 random gaits by at most 0.016 deg against 48 harmonics
        (``benchmarks/bench_rft_accuracy.py``; docs: concepts/media.md).
    preset : str
        Name of the preset the curves come from ("" for user curves), for the description.
    """

    curves: SurfaceRFT | TabulatedCurves = field(default_factory=lambda: SurfaceRFT(**_BB6MM))
    n_harmonics: int = 16
    preset: str = DEFAULT_PRESET

    convex = False
    direction_only = True
    _a: np.ndarray = field(init=False, repr=False, compare=False, default=None)
    _b: np.ndarray = field(init=False, repr=False, compare=False, default=None)
    _coefs: np.ndarray = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        if not isinstance(self.curves, (SurfaceRFT, TabulatedCurves)):
            raise InputError("curves: expected SurfaceRFT or TabulatedCurves")
        object.__setattr__(self, "n_harmonics", check_int("n_harmonics", self.n_harmonics, 1, 64))
        a, b = odd_harmonic_coefficients(self.curves.f_par, self.curves.f_perp, self.n_harmonics)
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "_b", b)
        m = 2 * np.arange(self.n_harmonics) + 1
        # Rows: A/z, B/z, A', B' as polynomials in z^2.
        object.__setattr__(self, "_coefs", np.stack([a, b, m * a, m * b]))

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_preset(cls, name: str, *, n_harmonics: int = 16) -> "GranularRFT":
        """A named preset (see :data:`~omegaturn.media.rft_presets.PRESETS`).

        Parameters
        ----------
        name : str
            The preset's name, a key of ``PRESETS`` (e.g. ``"plastic-6mm"``); another name raises
            ``InputError`` listing the presets.
        n_harmonics : int
            Odd harmonics kept, in [1, 64] (see the class docstring).

        Returns
        -------
        GranularRFT
        """
        if name not in PRESETS:
            raise InputError(f"medium: granular preset {show(name)} is not one of {', '.join(PRESETS)} "
                             f"(or give a CSV file: granular:FILE.csv)")
        return cls(curves=SurfaceRFT(**PRESETS[name]["curves"]), n_harmonics=n_harmonics, preset=name)

    @classmethod
    def from_csv(cls, path, *, n_harmonics: int = 16) -> "GranularRFT":
        """User curves from a CSV table.

        Parameters
        ----------
        path : str or os.PathLike
            The table, with the columns :data:`~omegaturn.media.rft_curves.CSV_COLUMNS` (format and
            checks: :func:`~omegaturn.media.rft_curves.read_curves_csv`).
        n_harmonics : int
            Odd harmonics kept, in [1, 64] (see the class docstring).

        Returns
        -------
        GranularRFT
        """
        return cls(curves=read_curves_csv(path), n_harmonics=n_harmonics, preset="")

    @classmethod
    def from_spec(cls, arg: str) -> "GranularRFT":
        """The law of a CLI spec ``granular:PRESET`` or ``granular:PATH.csv``.

        Parameters
        ----------
        arg : str
            The part after the colon: a path when it ends in ``.csv`` or contains a path separator
            (:meth:`from_csv`), else a preset name (:meth:`from_preset`).

        Returns
        -------
        GranularRFT
        """
        arg = arg.strip()
        if arg.lower().endswith(".csv") or "/" in arg or "\\" in arg:
            return cls.from_csv(arg)
        return cls.from_preset(arg)

    @classmethod
    def isotropic(cls, mu: float = 0.3) -> "GranularRFT":
        """Equal, constant normal and tangential responses: isotropic Coulomb friction ``mu``.

        Parameters
        ----------
        mu : float
            The friction coefficient (sliding friction of the curves, no plowing); one harmonic
            represents it exactly.

        Returns
        -------
        GranularRFT
        """
        return cls(curves=SurfaceRFT(mu_sliding=mu, k_plow=0.0, **_GLASS_LP), n_harmonics=1, preset="")

    # -- curves -------------------------------------------------------------------------------
    def curve(self, psi):
        """The law's curves (its harmonic series) at reduced attack angles.

        Parameters
        ----------
        psi : array_like
            Reduced attack angles (rad) in [0, pi/2], any shape.

        Returns
        -------
        f_par, f_perp : ndarray
            Resistance along / across the element's axis per unit load, each of ``psi``'s shape.
        """
        return _series(self._a, self._b, psi)

    def fit_error(self) -> float:
        """Max deviation of the harmonic series from the given curves, relative to their peak."""
        psi_q, _ = _projection_rule()
        fp, fn = self.curve(psi_q)
        tp, tn = self.curves.f_par(psi_q), self.curves.f_perp(psi_q)
        return float(max(np.max(np.abs(fp - tp)) / np.max(np.abs(tp)),
                         np.max(np.abs(fn - tn)) / np.max(np.abs(tn))))

    @property
    def anisotropy(self) -> float:
        """Broadside over axial resistance, f_perp(90 deg) / f_par(0 deg)."""
        fp, fn = self.curve(np.array([0.0, HALF_PI]))
        return float(fn[1] / fp[0])

    # -- the contract -------------------------------------------------------------------------
    def forces(self, v, t, w, *, smooth, jacobian=False, backend: str = "auto"):
        """Forces on the elements [and their Jacobian], the force contract of :class:`~omegaturn.media.base.ForceLaw`.

        Parameters
        ----------
        v : ndarray, shape (..., P, 2)
            Element velocities.
        t : ndarray, shape (..., P, 2)
            Unit forward tangents of the elements' links.
        w : ndarray, shape (..., P)
            Normal loads (N).
        smooth : float or ndarray
            Rounding speed (same unit as ``v``), see :mod:`omegaturn.media.base`.
        jacobian : bool
            Also return ``dF/dv``.
        backend : str
            ``"numpy"`` forces the reference path; ``"auto"`` uses the compiled kernel when numba
            is available (same numbers, tested).

        Returns
        -------
        F : ndarray, shape (..., P, 2)
            Forces (N).
        dFdv : ndarray, shape (..., P, 2, 2)
            Only with ``jacobian``.
        """
        if backend != "numpy":
            from ._rft_kernel import HAVE_NUMBA, rft_forces
            if HAVE_NUMBA:
                return rft_forces(v, t, w, smooth, self._coefs, jacobian)
        v = np.asarray(v, dtype=float)
        t = np.asarray(t, dtype=float)
        n = left_normal(t)
        s = np.sqrt(np.sum(v * v, axis=-1) + np.asarray(smooth) ** 2)
        s = np.where(s > 0, s, np.inf)  # at rest with no rounding (a still body): no force
        u = v / s[..., None]
        z = np.sum(u * t, -1) + 1j * np.sum(u * n, -1)
        c = _poly_stack(self._coefs if jacobian else self._coefs[:2], z * z)
        A, B = z * c[0], z * c[1]
        gt, gn = A.real, B.imag
        wl = np.asarray(w, dtype=float)
        F = -wl[..., None] * (gt[..., None] * t + gn[..., None] * n)
        if not jacobian:
            return F
        dA, dB = c[2], c[3]
        # d(gt, gn)/d(u_t, u_n) for holomorphic A, B: Cauchy-Riemann.
        g00, g01 = dA.real, -dA.imag
        g10, g11 = dB.imag, dB.real
        E = np.stack([t, n], -1)  # columns t, n: (..., 2, 2)
        G = np.stack([np.stack([g00, g01], -1), np.stack([g10, g11], -1)], -2)
        dFdu = -wl[..., None, None] * (E @ G @ np.swapaxes(E, -1, -2))
        eye = np.eye(2)
        dudv = (eye - u[..., :, None] * u[..., None, :]) / s[..., None, None]
        return F, dFdu @ dudv

    def balance(self, xi, idx, p, u, t, w, smooth, *, jacobian):
        """Fused wrench evaluation for the non-convex solver, or None without numba.

        The arrays hold ``M`` flattened problems (C-contiguous float), as the solver of
        :mod:`omegaturn.quasistatic` lays them out.

        Parameters
        ----------
        xi : ndarray, shape (k, 3)
            Body velocities of the problems ``idx``.
        idx : ndarray of int, shape (k,)
            Which of the ``M`` problems to evaluate.
        p, u, t : ndarray, shape (M, P, 2)
            Element positions (m), shape-change velocities (m per unit phase) and unit tangents.
        w : ndarray, shape (M, P)
            Normal loads (N).
        smooth : ndarray, shape (M,)
            Rounding speed of each problem.
        jacobian : bool
            Also return ``J = d(wrench)/d(xi)``.

        Returns
        -------
        tuple or None
            ``(R (k, 3), sum |F| (k,)[, J (k, 3, 3)])``, exactly as the force contract assembled by
            :mod:`omegaturn.quasistatic` would give; None without numba.
        """
        from ._rft_kernel import HAVE_NUMBA, rft_balance
        if not HAVE_NUMBA:
            return None
        return rft_balance(xi, idx, p, u, t, w, smooth, self._coefs, jacobian)

    def solve_sequential(self, p, u, t, w, xi_start, speed, length, stages, stage_rtol, rtol, iters,
                         n_time, have_start=None):
        """Compiled warm-started solve of flattened problems, or None without numba.

        Called by ``omegaturn.quasistatic._nonconvex.warm_start``: each problem ``m`` starts from
        its neighbours in time (``m % n_time`` is its time step) or, failing that, from
        ``xi_start`` along the smoothing stages.

        Parameters
        ----------
        p, u, t : ndarray, shape (M, P, 2)
            Element positions (m), shape-change velocities (m per unit phase) and unit tangents.
        w : ndarray, shape (M, P)
            Normal loads (N).
        xi_start : ndarray, shape (M, 3)
            Start of each problem (the isotropic Coulomb solution).
        speed, length : ndarray, shape (M,)
            Each problem's speed and length scales (:func:`omegaturn.quasistatic.problem_scales`).
        stages, stage_rtol : sequence of float, length S
            The smoothing schedule: rounding speeds relative to ``speed``, and each stage's
            relative tolerance.
        rtol : float
            Relative residual that counts as solved (at the last stage).
        iters : int
            Newton iterations allowed per attempt.
        n_time : int
            Time steps per gait (the problems are ``(..., n_time)`` flattened).
        have_start : ndarray of bool, shape (M,), optional
            Which rows of ``xi_start`` hold a start (default all); a problem that needs its
            missing start is returned unsolved (residual inf).

        Returns
        -------
        tuple or None
            ``(xi (M, 3), relative residual (M,))``, inf marking a failure; None without numba.
        """
        from ._rft_kernel import HAVE_NUMBA, rft_sequential
        if not HAVE_NUMBA:
            return None
        return rft_sequential(p, u, t, w, self._coefs, xi_start, speed, length, stages, stage_rtol, rtol,
                              iters, n_time, have_start)

    def describe(self) -> dict:
        return {"medium": self.NAME, "preset": self.preset or None,
                "label": PRESETS[self.preset]["label"] if self.preset in PRESETS else "user curves",
                "source": (PRESETS[self.preset]["source"] if self.preset in PRESETS
                           else getattr(self.curves, "source", "")),
                "curves": self.curves.describe(), "n_harmonics": self.n_harmonics,
                "anisotropy_perp90_over_par0": self.anisotropy, "fit_error": self.fit_error()}
