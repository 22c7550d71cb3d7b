"""Compiled (numba) element kernel of the granular RFT law: forces and dF/dv in one pass.

Same mathematics as the numpy path of :meth:`omegaturn.media.rft.GranularRFT.forces` (tested to
agree to rounding): rounded direction ``u = v / sqrt(|v|^2 + smooth^2)``, ``z = u_t + i u_n``,
Horner evaluation of ``A(z)/z``, ``B(z)/z``, ``A'(z)``, ``B'(z)`` in ``z^2``, then
``F = -w (Re A t + Im B n)`` and ``dF/dv = dF/du (I - u u^T) / s``. The numpy path builds about
a hundred full-size temporaries per call; this loop builds none
(``benchmarks/bench_granular.py`` compares the two).
"""

from __future__ import annotations

import math

import numpy as np

from .._compiled import HAVE_NUMBA
from .._compiled import njit as _njit
from .._compiled import rel

__all__ = ["HAVE_NUMBA", "rft_forces", "rft_balance", "rft_sequential"]

@_njit
def _element(vx, vy, s, tx, ty, wi, coefs, jac):  # pragma: no cover - compiled
    """Force ``(Fx, Fy)`` and ``dF/dv`` ``(d00, d01, d10, d11)`` of one element of load ``wi``
    moving at ``(vx, vy)`` with rounded speed ``s > 0`` along the unit tangent ``(tx, ty)``
    (the Jacobian entries are 0 unless ``jac``). Shared by every kernel below (numba inlines it).
    """
    K = coefs.shape[1]
    ux = vx / s
    uy = vy / s
    nx = -ty
    ny = tx
    zr = ux * tx + uy * ty
    zi = ux * nx + uy * ny
    z2r = zr * zr - zi * zi
    z2i = 2.0 * zr * zi
    ar = coefs[0, K - 1]
    ai = 0.0
    br = coefs[1, K - 1]
    bi = 0.0
    dar = coefs[2, K - 1]
    dai = 0.0
    dbr = coefs[3, K - 1]
    dbi = 0.0
    for k in range(K - 2, -1, -1):  # Horner in z^2: A/z, B/z (and A', B')
        tr = ar * z2r - ai * z2i + coefs[0, k]
        ai = ar * z2i + ai * z2r
        ar = tr
        tr = br * z2r - bi * z2i + coefs[1, k]
        bi = br * z2i + bi * z2r
        br = tr
        if jac:
            tr = dar * z2r - dai * z2i + coefs[2, k]
            dai = dar * z2i + dai * z2r
            dar = tr
            tr = dbr * z2r - dbi * z2i + coefs[3, k]
            dbi = dbr * z2i + dbi * z2r
            dbr = tr
    gt = zr * ar - zi * ai  # Re(z * A/z)
    gn = zr * bi + zi * br  # Im(z * B/z)
    Fx = -wi * (gt * tx + gn * nx)
    Fy = -wi * (gt * ty + gn * ny)
    if not jac:
        return Fx, Fy, 0.0, 0.0, 0.0, 0.0
    # Cauchy-Riemann: d(gt, gn)/d(u_t, u_n) = [[Re A', -Im A'], [Im B', Re B']]; M = -w [t n] G [t n]^T
    g00 = dar
    g01 = -dai
    g10 = dbi
    g11 = dbr
    m00 = -wi * (g00 * tx * tx + g01 * tx * nx + g10 * nx * tx + g11 * nx * nx)
    m01 = -wi * (g00 * tx * ty + g01 * tx * ny + g10 * nx * ty + g11 * nx * ny)
    m10 = -wi * (g00 * ty * tx + g01 * ty * nx + g10 * ny * tx + g11 * ny * nx)
    m11 = -wi * (g00 * ty * ty + g01 * ty * ny + g10 * ny * ty + g11 * ny * ny)
    p00 = (1.0 - ux * ux) / s
    p01 = -ux * uy / s
    p11 = (1.0 - uy * uy) / s
    return (Fx, Fy, m00 * p00 + m01 * p01, m00 * p01 + m01 * p11, m10 * p00 + m11 * p01,
            m10 * p01 + m11 * p11)


@_njit
def _kernel(v, t, w, sm, coefs, jac, F, dF):  # pragma: no cover - compiled
    for i in range(v.shape[0]):
        vx = v[i, 0]
        vy = v[i, 1]
        s = math.sqrt(vx * vx + vy * vy + sm[i] * sm[i])
        if s == 0.0:  # at rest with no rounding (a still body): no force
            r = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            r = _element(vx, vy, s, t[i, 0], t[i, 1], w[i], coefs, jac)
        F[i, 0] = r[0]
        F[i, 1] = r[1]
        if jac:
            dF[i, 0, 0] = r[2]
            dF[i, 0, 1] = r[3]
            dF[i, 1, 0] = r[4]
            dF[i, 1, 1] = r[5]


def rft_forces(v, t, w, smooth, coefs, jacobian):
    """Forces (..., 2) [and dF/dv (..., 2, 2)] of the RFT law; see the module docstring.

    ``coefs`` (4, K): rows a, b, (2k+1) a, (2k+1) b of the law's odd-harmonic series.
    """
    v = np.asarray(v, dtype=float)
    shp = v.shape[:-1]
    vf = np.ascontiguousarray(v.reshape(-1, 2))
    tf = np.ascontiguousarray(np.broadcast_to(t, v.shape).reshape(-1, 2), dtype=float)
    wf = np.ascontiguousarray(np.broadcast_to(w, shp).reshape(-1), dtype=float)
    sf = np.ascontiguousarray(np.broadcast_to(smooth, shp).reshape(-1), dtype=float)
    F = np.empty_like(vf)
    dF = np.empty((vf.shape[0], 2, 2)) if jacobian else np.empty((1, 2, 2))
    _kernel(vf, tf, wf, sf, np.ascontiguousarray(coefs, dtype=float), bool(jacobian), F, dF)
    if jacobian:
        return F.reshape(shp + (2,)), dF.reshape(shp + (2, 2))
    return F.reshape(shp + (2,))


@_njit
def _balance_kernel(xi, idx, p, u, t, w, sm, coefs, jac, R, sumF, J):  # pragma: no cover - compiled
    out = np.empty(13)
    for j in range(idx.shape[0]):
        m = idx[j]
        _eval_one(p, u, t, w, m, sm[m], coefs, xi[j, 0], xi[j, 1], xi[j, 2], jac, out)
        R[j, 0] = out[0]
        R[j, 1] = out[1]
        R[j, 2] = out[2]
        sumF[j] = out[3]
        if jac:
            for r in range(9):
                J[j, r // 3, r % 3] = out[4 + r]


def rft_balance(xi, idx, p, u, t, w, smooth, coefs, jacobian):
    """Wrench residual (k, 3), sum |F_j| (k,) [and d(wrench)/d(xi) (k, 3, 3)] of the problems ``idx``.

    ``xi`` (k, 3) body velocities of the problems ``idx`` (k,) of the flattened element arrays
    ``p, u, t`` (M, P, 2), ``w`` (M, P), ``smooth`` (M,). Same numbers as assembling
    :func:`rft_forces` with :func:`omegaturn.quasistatic.wrench` / ``wrench_jacobian``.
    """
    k = idx.shape[0]
    R = np.empty((k, 3))
    sumF = np.empty(k)
    J = np.empty((k, 3, 3)) if jacobian else np.empty((1, 3, 3))
    _balance_kernel(np.ascontiguousarray(xi, dtype=float), np.ascontiguousarray(idx, dtype=np.int64),
                    p, u, t, w, smooth, coefs, bool(jacobian), R, sumF, J)
    return (R, sumF, J) if jacobian else (R, sumF)


# --------------------------------------------------------------------------------------------
# Warm-started sequential solve (one gait's time steps in order)
# --------------------------------------------------------------------------------------------

@_njit
def _eval_one(p, u, t, w, m, e, coefs, x0, x1, x2, jac, out):  # pragma: no cover - compiled
    """out[0:3] = wrench, out[3] = sum |F|, out[4:13] = d(wrench)/d(xi) (row major) of problem m.

    d(wrench)/d(xi) = sum G^T dF G with G = [[1, 0, -py], [0, 1, px]] (quasistatic.wrench_jacobian).
    """
    fx = 0.0
    fy = 0.0
    tz = 0.0
    fabs = 0.0
    for r in range(9):
        out[4 + r] = 0.0
    for q in range(p.shape[1]):
        px = p[m, q, 0]
        py = p[m, q, 1]
        vx = x0 - x2 * py + u[m, q, 0]
        vy = x1 + x2 * px + u[m, q, 1]
        s = math.sqrt(vx * vx + vy * vy + e * e)
        if s == 0.0:
            continue
        Fx, Fy, d00, d01, d10, d11 = _element(vx, vy, s, t[m, q, 0], t[m, q, 1], w[m, q], coefs, jac)
        fx += Fx
        fy += Fy
        tz += px * Fy - py * Fx
        fabs += math.sqrt(Fx * Fx + Fy * Fy)
        if jac:
            g02 = -d00 * py + d01 * px
            g12 = -d10 * py + d11 * px
            out[4] += d00
            out[5] += d01
            out[6] += g02
            out[7] += d10
            out[8] += d11
            out[9] += g12
            out[10] += px * d10 - py * d00
            out[11] += px * d11 - py * d01
            out[12] += px * g12 - py * g02
    out[0] = fx
    out[1] = fy
    out[2] = tz
    out[3] = fabs


@_njit
def _newton_one(p, u, t, w, m, e, coefs, x, length, speed, rtol, iters, buf):  # pragma: no cover
    """Damped Newton (Armijo on the scaled residual, trust radius 4 speed) from x, in place.

    The full step is evaluated with its Jacobian, which the next iteration reuses when the step is
    accepted (the common case near the solution). Returns the final relative residual (inf if a
    step could not be found).
    """
    inv_l = 1.0 / length
    trial = np.empty(13)
    have = False
    for _it in range(iters + 1):
        if not have:
            _eval_one(p, u, t, w, m, e, coefs, x[0], x[1], x[2], True, buf)
        have = False
        r0 = buf[0]
        r1 = buf[1]
        r2 = buf[2]
        res = rel(r0, r1, r2, buf[3], length)
        if res <= rtol or _it == iters:
            return res
        m0 = r0 * r0 + r1 * r1 + (r2 * inv_l) ** 2
        # 3x3 solve J d = -R by Cramer's rule.
        a, b, c = buf[4], buf[5], buf[6]
        d, f, g = buf[7], buf[8], buf[9]
        h, i, j = buf[10], buf[11], buf[12]
        det = a * (f * j - g * i) - b * (d * j - g * h) + c * (d * i - f * h)
        scale = abs(a) + abs(f) + abs(j) + 1e-300
        if not (abs(det) > 1e-13 * scale * scale * scale):
            return math.inf
        y0, y1, y2 = -r0, -r1, -r2
        s0 = (y0 * (f * j - g * i) - b * (y1 * j - g * y2) + c * (y1 * i - f * y2)) / det
        s1 = (a * (y1 * j - g * y2) - y0 * (d * j - g * h) + c * (d * y2 - y1 * h)) / det
        s2 = (a * (f * y2 - y1 * i) - b * (d * y2 - y1 * h) + y0 * (d * i - f * h)) / det
        size = math.sqrt(s0 * s0 + s1 * s1 + (s2 * length) ** 2)
        cap = 4.0 * speed
        if size > cap:
            s0 *= cap / size
            s1 *= cap / size
            s2 *= cap / size
        # Full step, with the Jacobian for the next iteration.
        _eval_one(p, u, t, w, m, e, coefs, x[0] + s0, x[1] + s1, x[2] + s2, True, trial)
        m1 = trial[0] ** 2 + trial[1] ** 2 + (trial[2] * inv_l) ** 2
        if m1 <= (1.0 - 1e-4) * m0:
            x[0] += s0
            x[1] += s1
            x[2] += s2
            for r in range(13):
                buf[r] = trial[r]
            have = True
            continue
        alpha = 0.5
        ok = False
        for _ls in range(29):
            _eval_one(p, u, t, w, m, e, coefs, x[0] + alpha * s0, x[1] + alpha * s1, x[2] + alpha * s2,
                      False, trial)
            m1 = trial[0] ** 2 + trial[1] ** 2 + (trial[2] * inv_l) ** 2
            if m1 <= (1.0 - 1e-4 * alpha) * m0:
                ok = True
                break
            alpha *= 0.5
        if not ok:
            return math.inf
        x[0] += alpha * s0
        x[1] += alpha * s1
        x[2] += alpha * s2
    return math.inf


@_njit
def _sequential(p, u, t, w, coefs, xi_start, speed, length, stages, stage_rtol, rtol, iters, n_time, xi_out,
                res_out, have_start):  # pragma: no cover - compiled
    M = p.shape[0]
    buf = np.empty(13)
    x = np.empty(3)
    for m in range(M):
        k = m % n_time
        for r in range(3):
            xi_out[m, r] = xi_start[m, r]
        if speed[m] <= 1e-14 * length[m]:
            res_out[m] = 0.0
            continue
        e_final = stages[stages.shape[0] - 1] * speed[m]
        rel = math.inf
        if k > 1 and res_out[m - 1] <= rtol and res_out[m - 2] <= rtol:
            # Warm start extrapolated from the two previous time steps, at the final smoothing.
            for r in range(3):
                x[r] = 2.0 * xi_out[m - 1, r] - xi_out[m - 2, r]
            rel = _newton_one(p, u, t, w, m, e_final, coefs, x, length[m], speed[m], rtol, iters, buf)
        if not (rel <= rtol) and k > 0 and res_out[m - 1] <= rtol:
            # Warm start from the previous time step's solution, at the final smoothing.
            for r in range(3):
                x[r] = xi_out[m - 1, r]
            rel = _newton_one(p, u, t, w, m, e_final, coefs, x, length[m], speed[m], rtol, iters, buf)
        if not (rel <= rtol) and not have_start[m]:
            res_out[m] = math.inf  # needs the start the caller did not give: the caller reruns it
            continue
        if not (rel <= rtol):
            # From the given start along the smoothing stages.
            for r in range(3):
                x[r] = xi_start[m, r]
            for s in range(stages.shape[0]):
                tol_s = stage_rtol[s]
                rel = _newton_one(p, u, t, w, m, stages[s] * speed[m], coefs, x, length[m], speed[m],
                                  tol_s, iters, buf)
                if not (rel <= tol_s):
                    rel = math.inf
                    break
        res_out[m] = rel
        if rel <= rtol:
            for r in range(3):
                xi_out[m, r] = x[r]


def rft_sequential(p, u, t, w, coefs, xi_start, speed, length, stages, stage_rtol, rtol, iters, n_time,
                   have_start=None):
    """Solve every problem at the final smoothing, warm-started along time (see
    omegaturn.quasistatic._nonconvex). ``stages`` and ``stage_rtol`` (S,): the caller's smoothing
    schedule (speeds relative to each problem's speed scale, and the stages' tolerances).
    ``have_start`` (M,) bool, optional: the rows of ``xi_start`` that hold a start; a problem whose
    warm starts fail and whose start is missing is left unsolved (residual inf) for the caller."""
    M = p.shape[0]
    xi_out = np.empty((M, 3))
    res_out = np.empty(M)
    have = np.ones(M, dtype=np.bool_) if have_start is None else np.ascontiguousarray(have_start, dtype=np.bool_)
    _sequential(p, u, t, w, np.ascontiguousarray(coefs, dtype=float),
                np.ascontiguousarray(xi_start, dtype=float), np.ascontiguousarray(speed, dtype=float),
                np.ascontiguousarray(length, dtype=float), np.asarray(stages, dtype=float),
                np.asarray(stage_rtol, dtype=float),
                float(rtol), int(iters), int(n_time), xi_out, res_out, have)
    return xi_out, res_out
