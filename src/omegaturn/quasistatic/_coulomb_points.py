"""Compiled (numba) kernel for the isotropic Coulomb force balance: the hot path of the library.

Same mathematics as the numpy path in :mod:`omegaturn.quasistatic` (minimize the smoothed total
frictional power by Newton's method with Armijo backtracking, smoothing speeds shrinking stage by
stage), with two differences that make it fast: each time step is warm-started from the previous
one of the same gait (the stages whose tolerance the warm start already meets are skipped), and
all loops run compiled without temporaries. ``benchmarks/bench_quasistatic.py`` compares both.
The Coulomb coefficient mu cancels from the balance (every force scales with it), so it is omitted.
"""

from __future__ import annotations

import math

import numpy as np

from . import _elements_kernel
from ._kernel_common import HAVE_NUMBA, armijo_ok, link_lengths, rel, solve_sym3, speed_length, store_terms, viscous_start
from ._kernel_common import njit as _njit
from .elements import gauss_legendre
from .settings import schedule_arrays

__all__ = ["HAVE_NUMBA", "solve_coulomb", "cycle_coulomb"]


@_njit
def _eval(p, u, w, xi0, xi1, xi2, eps, out):
    """Dissipation, gradient (3), Hessian (6, upper triangle) and sum |F| at xi. out: (11,)."""
    D = 0.0
    g0 = g1 = g2 = 0.0
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    fab = 0.0
    e2 = eps * eps
    for j in range(p.shape[0]):
        px = p[j, 0]
        py = p[j, 1]
        vx = xi0 - xi2 * py + u[j, 0]
        vy = xi1 + xi2 * px + u[j, 1]
        v2 = vx * vx + vy * vy
        s = math.sqrt(v2 + e2)
        wj = w[j]
        D += wj * s
        inv = 1.0 / s
        fx = wj * vx * inv
        fy = wj * vy * inv
        fab += wj * math.sqrt(v2) * inv
        g0 += fx
        g1 += fy
        g2 += px * fy - py * fx
        c = wj * inv * inv * inv
        hxx = c * (s * s - vx * vx)
        hxy = -c * vx * vy
        hyy = c * (s * s - vy * vy)
        h00 += hxx
        h01 += hxy
        h11 += hyy
        h02 += -hxx * py + hxy * px
        h12 += -hxy * py + hyy * px
        h22 += py * py * hxx - 2.0 * px * py * hxy + px * px * hyy
    store_terms(out, D, g0, g1, g2, h00, h01, h02, h11, h12, h22, fab)


@_njit
def _dissipation(p, u, w, xi0, xi1, xi2, eps):
    D = 0.0
    e2 = eps * eps
    for j in range(p.shape[0]):
        vx = xi0 - xi2 * p[j, 1] + u[j, 0]
        vy = xi1 + xi2 * p[j, 0] + u[j, 1]
        D += w[j] * math.sqrt(vx * vx + vy * vy + e2)
    return D


@_njit
def _newton(p, u, w, xi, eps, rtol, iters, length, buf, step):
    """Newton + Armijo on the smoothed dissipation at one smoothing speed; xi updated in place.

    Returns True when the relative residual reached ``rtol``.
    """
    for _ in range(iters):
        _eval(p, u, w, xi[0], xi[1], xi[2], eps, buf)
        D0 = buf[0]
        g0 = buf[1]
        g1 = buf[2]
        g2 = buf[3]
        if rel(g0, g1, g2, buf[10], length) <= rtol:
            return True
        solve_sym3(buf[4], buf[5], buf[6], buf[7], buf[8], buf[9], -g0, -g1, -g2, step)
        slope = g0 * step[0] + g1 * step[1] + g2 * step[2]
        if not slope < 0.0:
            return False
        alpha = 1.0
        accepted = False
        for _ls in range(60):
            D1 = _dissipation(p, u, w, xi[0] + alpha * step[0], xi[1] + alpha * step[1],
                              xi[2] + alpha * step[2], eps)
            if armijo_ok(D1, D0, alpha, slope):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return False
        xi[0] += alpha * step[0]
        xi[1] += alpha * step[1]
        xi[2] += alpha * step[2]
    return False


@_njit
def _solve_one(p, u, w, xi, st_eps, st_rtol, st_iters, length, speed, buf, step, warm):
    """One time step, xi updated in place. Returns the final relative residual.

    A warm start (the previous step's solution) first tries Newton directly at the final smoothing
    speed: away from stick events it converges in a few iterations. Otherwise, or if that fails,
    the smoothing stages run from the viscous start.
    """
    n_st = st_eps.shape[0]
    eps_final = st_eps[n_st - 1] * speed
    if warm:
        x0 = xi[0]
        x1 = xi[1]
        x2 = xi[2]
        if _newton(p, u, w, xi, eps_final, st_rtol[n_st - 1], 6, length, buf, step):
            _eval(p, u, w, xi[0], xi[1], xi[2], eps_final, buf)
            return rel(buf[1], buf[2], buf[3], buf[10], length)
        xi[0] = x0
        xi[1] = x1
        xi[2] = x2
    for k in range(n_st):  # the stage schedule of settings.stage_schedule
        eps = st_eps[k] * speed
        rtol = st_rtol[k]
        iters = st_iters[k]
        _newton(p, u, w, xi, eps, rtol, iters, length, buf, step)
    # Final residual at the last smoothing speed.
    _eval(p, u, w, xi[0], xi[1], xi[2], eps_final, buf)
    return rel(buf[1], buf[2], buf[3], buf[10], length)


@_njit
def _solve_all(p, u, w, st_eps, st_rtol, st_iters, xi_out, res_out):
    M, T = p.shape[0], p.shape[1]
    buf = np.empty(11)
    step = np.empty(3)
    xi = np.empty(3)
    no_rate = np.zeros(p.shape[2])  # points have no own rotation
    for m in range(M):
        warm = False
        for k in range(T):
            pk = p[m, k]
            uk = u[m, k]
            wk = w[m, k]
            speed, length = speed_length(pk, uk, no_rate, wk, no_rate)
            if speed <= 1e-14 * length:
                xi_out[m, k, 0] = 0.0
                xi_out[m, k, 1] = 0.0
                xi_out[m, k, 2] = 0.0
                res_out[m, k] = 0.0
                warm = False
                continue
            if not warm:
                viscous_start(pk, uk, no_rate, wk, no_rate, xi)
            res_out[m, k] = _solve_one(pk, uk, wk, xi, st_eps, st_rtol, st_iters, length, speed, buf, step,
                                       warm)
            xi_out[m, k, 0] = xi[0]
            xi_out[m, k, 1] = xi[1]
            xi_out[m, k, 2] = xi[2]
            warm = True


def solve_coulomb(p, u, w, *, stages, tol, max_iter):
    """Body velocities for isotropic Coulomb friction.

    Parameters
    ----------
    p, u : (..., T, P, 2) element positions and shape velocities in the body frame.
    w : (..., T, P) element loads.
    stages : sequence of relative smoothing speeds (last = final accuracy).

    Returns
    -------
    xi : (..., T, 3), residual : (..., T) relative force/torque residual.
    """
    p = np.ascontiguousarray(p, dtype=np.float64)
    lead = p.shape[:-3]
    T, P = p.shape[-3], p.shape[-2]
    pm = p.reshape((-1, T, P, 2))
    um = np.ascontiguousarray(u, dtype=np.float64).reshape((-1, T, P, 2))
    wm = np.ascontiguousarray(np.broadcast_to(w, p.shape[:-1]), dtype=np.float64).reshape((-1, T, P))
    xi = np.empty(pm.shape[:2] + (3,))
    res = np.empty(pm.shape[:2])
    _solve_all(pm, um, wm, *schedule_arrays(stages, tol, max_iter), xi, res)
    return xi.reshape(lead + (T, 3)), res.reshape(lead + (T,))


def cycle_coulomb(theta, dtheta, *, link_length, masses, n_quad, gravity, support, stages, tol,
                  max_iter):
    """Mean-frame body velocities straight from joint angles: elements and solve, compiled.

    theta, dtheta : (..., T, N); support : (..., T, N+1) or None; link_length : float or (N+1,)
    link lengths (m).
    Returns xi (..., T, 3) and residual (..., T).
    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    lead = theta.shape[:-2]
    T, N = theta.shape[-2:]
    th = theta.reshape((-1, T, N))
    dth = np.ascontiguousarray(np.broadcast_to(dtheta, theta.shape), dtype=np.float64).reshape((-1, T, N))
    M = th.shape[0]
    x, wq = gauss_legendre(int(n_quad))
    sup = None if support is None else np.broadcast_to(support, lead + (T, N + 1)).reshape((-1, T, N + 1))
    # the elements of quasistatic.body_elements (mean frame), by its compiled kernel
    p, u, _, w, _, _, _ = _elements_kernel.run(th, dth, link_lengths(link_length, N + 1),
                                               np.asarray(masses, dtype=np.float64), x, wq, float(gravity),
                                               False, sup)
    xi = np.empty((M, T, 3))
    res = np.empty((M, T))
    _solve_all(p, u, w, *schedule_arrays(stages, tol, max_iter), xi, res)
    return xi.reshape(lead + (T, 3)), res.reshape(lead + (T,))
