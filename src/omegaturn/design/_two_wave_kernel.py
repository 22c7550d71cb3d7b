"""Compiled joint angles of the two-wave family and their derivatives (for :class:`.two_wave_family.TwoWaveFamily`).

What its numbers mean: the joint angles ``theta`` (T, N) of eq. (1) with eq. (4) at phases ``tau``,
their phase rates, and the derivatives of both with respect to the six parameters
:data:`.parameters.TWO_WAVE_PARAMS` (6, T, N), as written out in
:meth:`.two_wave_family.TwoWaveFamily.angle_jacobian`. The optimizer asks for them at every point it
evaluates (the constraint phases and the solver's time steps), where numpy's per-call overhead
over some fifty small arrays cost more than the arithmetic; this kernel does the same
operations, in the same order, element by element (``fastmath`` off, so no operation is fused or
reordered), and takes the parameter-independent omega-wave terms ``sin``/``cos`` of ``tau +
2 pi k_o i / N`` from the caller (:func:`omegaturn.gaits.two_wave.fixed_wave_terms`).
``tests/test_design.py`` checks it against numpy and finite differences.
"""

from __future__ import annotations

import math

import numpy as np

from .._compiled import njit

__all__ = ["two_wave_jacobian", "two_wave_jacobians"]


@njit
def _kernel(x, tau, rows, jf, So, Co, theta, dtheta, J, dJ, want_theta, want_J, want_rates):  # noqa: C901 - a compiled kernel
    a = x[0]
    g = x[1]
    phf = x[2]
    Ao = x[3]
    pho = x[4]
    psi = x[5]
    N = jf.shape[0]
    for r in range(rows.shape[0]):
        k = rows[r]
        t = tau[k]
        tp = t + psi
        uf = tp + phf
        uo = t + pho
        su = math.sin(uf)
        so = math.sin(uo)
        gs = g + su
        os_ = 1.0 + so
        Af = a * gs
        Am = Ao * os_
        derivs = want_J or want_rates
        cu = math.cos(uf) if derivs else 0.0  # the rest for the derivatives only
        co = math.cos(uo) if derivs else 0.0
        dAf = a * cu
        dAm = Ao * co
        d2Af = -a * su
        for i in range(N):
            pf = tp + jf[i]
            Sf = math.sin(pf)
            s_o = So[k, i]
            if want_theta:
                theta[r, i] = Af * Sf + Am * s_o
            if not derivs:
                continue
            Cf = math.cos(pf)
            J5 = dAf * Sf + Af * Cf
            if want_J:
                J[0, r, i] = gs * Sf
                J[1, r, i] = a * Sf
                J[2, r, i] = dAf * Sf
                J[3, r, i] = os_ * s_o
                J[4, r, i] = dAm * s_o
                J[5, r, i] = J5
            if want_rates:
                c_o = Co[k, i]
                dtheta[r, i] = J5 + dAm * s_o + Am * c_o
                dJ[0, r, i] = cu * Sf + gs * Cf
                dJ[1, r, i] = a * Cf
                dJ[2, r, i] = d2Af * Sf + dAf * Cf
                dJ[3, r, i] = co * s_o + os_ * c_o
                dJ[4, r, i] = -Ao * so * s_o + dAm * c_o
                dJ[5, r, i] = d2Af * Sf + 2.0 * dAf * Cf - Af * Sf


@njit
def _kernel_many(X, tau, rows, jf, So, Co, theta, dtheta, J, dJ, want_theta, want_J, want_rates):
    """:func:`_kernel` for each point ``X[p]`` at its phases ``tau[rows[p]]`` into the ``p``-th
    slices (the same numbers)."""
    for p in range(X.shape[0]):
        _kernel(X[p], tau, rows[p], jf, So, Co, theta[p], dtheta[p], J[p], dJ[p], want_theta, want_J, want_rates)


def two_wave_jacobians(X, tau, jf, So, Co, *, rows=None, theta: bool = True, jacobian: bool = True,
                       rates: bool = False):
    """:func:`two_wave_jacobian` of K points ``X`` (K, 6) in one call, at every phase of ``tau`` or
    at each point's own phases ``tau[rows[p]]`` (``rows`` (K, R)): angles (K, R, N), derivatives
    (K, 6, R, N), rates and the rates' derivatives, each None unless asked for (each point's
    numbers those it has alone)."""
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 6)
    tau = np.ascontiguousarray(tau, dtype=np.float64).reshape(-1)
    K = len(X)
    rows = (np.tile(np.arange(len(tau)), (K, 1)) if rows is None
            else np.ascontiguousarray(rows, dtype=np.int64).reshape(K, -1))
    R, N = rows.shape[1], len(jf)
    th = np.empty((K, R, N)) if theta else np.empty((K, 0, 0))
    J = np.empty((K, 6, R, N)) if jacobian else np.empty((K, 0, 0, 0))
    dth = np.empty((K, R, N)) if rates else np.empty((K, 0, 0))
    dJ = np.empty((K, 6, R, N)) if rates else np.empty((K, 0, 0, 0))
    if K:
        _kernel_many(X, tau, rows, np.ascontiguousarray(jf, dtype=np.float64),
                     np.ascontiguousarray(So, dtype=np.float64), np.ascontiguousarray(Co, dtype=np.float64),
                     th, dth, J, dJ, theta, jacobian, rates)
    return (th if theta else None, J if jacobian else None, dth if rates else None, dJ if rates else None)


def two_wave_jacobian(x, tau, jf, So, Co, *, rows=None, theta: bool = True, jacobian: bool = True,
                      rates: bool = False):
    """Joint angles (R, N), their derivatives (6, R, N), rates (R, N) and the rates' derivatives
    (6, R, N) at the phases ``tau[rows]`` (all phases when ``rows`` is None); each None unless asked for.

    Parameters
    ----------
    x : array_like, shape (6,)
        The parameters (:data:`.parameters.TWO_WAVE_PARAMS`, rad).
    tau : ndarray, shape (T,)
        Phases (rad).
    jf : ndarray, shape (N,)
        The forward wave's joint phases ``2 pi k_f i / N``.
    So, Co : ndarray, shape (T, N)
        ``sin`` and ``cos`` of the omega wave's phases ``tau + 2 pi k_o i / N``.
    rows : array_like of int or None
        The phases wanted (indices into ``tau``).
    theta, jacobian, rates : bool
        Which results to compute: the angles, their derivatives, the rates and theirs.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    tau = np.ascontiguousarray(tau, dtype=np.float64).reshape(-1)
    rows = np.arange(len(tau)) if rows is None else np.ascontiguousarray(rows, dtype=np.int64)
    R, N = len(rows), len(jf)
    th = np.empty((R, N)) if theta else np.empty((0, 0))
    J = np.empty((6, R, N)) if jacobian else np.empty((0, 0, 0))
    dth = np.empty((R, N)) if rates else np.empty((0, 0))
    dJ = np.empty((6, R, N)) if rates else np.empty((0, 0, 0))
    _kernel(x, tau, rows, np.ascontiguousarray(jf, dtype=np.float64), np.ascontiguousarray(So, dtype=np.float64),
            np.ascontiguousarray(Co, dtype=np.float64), th, dth, J, dJ, theta, jacobian, rates)
    return (th if theta else None, J if jacobian else None, dth if rates else None, dJ if rates else None)
