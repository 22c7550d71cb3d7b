"""Compiled (numba) element kernel of the granular RFT law: forces and dF/dv, a block of elements at a time.

Same mathematics as the numpy path of :meth:`omegaturn.media.rft.GranularRFT.forces` (tested to
agree to rounding): rounded direction ``u = v / sqrt(|v|^2 + smooth^2)``, ``z = u_t + i u_n``,
Horner evaluation of ``A(z)/z``, ``B(z)/z``, ``A'(z)``, ``B'(z)`` in ``z^2``, then
``F = -w (Re A t + Im B n)`` and ``dF/dv = dF/du (I - u u^T) / s``. The numpy path builds about
a hundred full-size temporaries per call; this loop builds none
(``benchmarks/bench_granular.py`` compares the two).

The elements are evaluated a block at a time (:func:`_block_forces`): each element's rounded direction
first, then the Horner recurrences with the loop over the series outside and the loop over the
block's elements inside, then each element's force and ``dF/dv``. Every element gets the same
operations in the same order as one element alone (no reassociation, no fused multiply-add:
``fastmath`` is off), so the numbers are those of the element-by-element loop; the inner loop runs
over independent elements, which LLVM compiles to packed (SIMD) arithmetic once nothing in it can
raise (an element at rest divides by 1 instead of its zero speed, so numba's division-by-zero check
goes; the callers skip such an element). Sums over elements (the wrench, ``sum |F|``,
``d(wrench)/d(xi)``) are then taken element by element in order, as before. The sequential solve
of a granular search (29 captured calls, up to 768 problems of 108 elements) took 0.147-0.154 s
element by element and 0.052-0.057 s by blocks, and the forces and Jacobians of 1e5 elements
10.2-11.1 ms against 6.4-6.7 ms, with bit-for-bit the same numbers (2026-12-24, alternating, best
of 3). ``tests/test_rft.py::test_block_kernel_is_each_element_alone`` checks blocks against single
elements, exactly. The forces and ``dF/dv`` are two passes (:func:`_block_forces`,
:func:`_block_jacobian`), so the Newton solver computes a point's Jacobian only when it takes a
step from it, not at the point that meets the tolerance: the same sequential solves took
0.058-0.061 s against 0.066-0.081 s by blocks with the Jacobian at every point (alternating, best
of 3, a slower hour), again bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from .._compiled import HAVE_NUMBA
from .._compiled import njit as _njit
from .._compiled import rel

__all__ = ["HAVE_NUMBA", "rft_forces", "rft_balance", "rft_sequential"]

#: Rows of a block workspace (:func:`_block_forces`, :func:`_block_jacobian`): inputs vx, vy, s, tx, ty, w (0-5), the rounded
#: direction's z and z^2 (6-9), the Horner accumulators of A/z, B/z, A', B' (10-17), and the
#: outputs Fx, Fy, d00, d01, d10, d11 (18-23).
_ROWS = 24
#: Elements per block of :func:`_kernel` (a workspace of 24 x 256 doubles, 48 KiB).
_BLOCK = 256


@_njit
def _horner_pair(n, z2r, z2i, ar, ai, c0, br, bi, c1):  # pragma: no cover - compiled
    """One Horner step of two complex series in ``z^2`` for the first ``n`` elements of a block, in
    place: ``a <- a z^2 + c0``, ``b <- b z^2 + c1`` (real and imaginary parts in separate rows)."""
    for q in range(n):
        zr2 = z2r[q]
        zi2 = z2i[q]
        x = ar[q]
        y = ai[q]
        ar[q] = x * zr2 - y * zi2 + c0
        ai[q] = x * zi2 + y * zr2
        x = br[q]
        y = bi[q]
        br[q] = x * zr2 - y * zi2 + c1
        bi[q] = x * zi2 + y * zr2


@_njit
def _block_forces(n, coefs, ws):  # pragma: no cover - compiled
    """Force ``(Fx, Fy)`` (rows 18-19 of ``ws``) of the first ``n`` elements of the block ``ws``
    (rows 0-5: velocity ``(vx, vy)``, rounded speed ``s``, unit tangent ``(tx, ty)``, load ``w``),
    keeping the rounded direction and ``z^2`` (rows 6-9) for :func:`_block_jacobian`. An element
    with ``s = 0`` gets undefined numbers: the callers skip it (no force at rest). The operations of
    each element are those of one element alone, in the same order (module docstring)."""
    K = coefs.shape[1]
    vx = ws[0]
    vy = ws[1]
    sa = ws[2]
    txa = ws[3]
    tya = ws[4]
    wa = ws[5]
    zra = ws[6]
    zia = ws[7]
    z2ra = ws[8]
    z2ia = ws[9]
    ar = ws[10]
    ai = ws[11]
    br = ws[12]
    bi = ws[13]
    for q in range(n):  # rounded direction u = v / s, z = u_t + i u_n (n = J t)
        s = sa[q] if sa[q] != 0.0 else 1.0  # (at rest: any number, skipped by the callers)
        ux = vx[q] / s
        uy = vy[q] / s
        tx = txa[q]
        ty = tya[q]
        zr = ux * tx + uy * ty
        zi = ux * (-ty) + uy * tx
        zra[q] = zr
        zia[q] = zi
        z2ra[q] = zr * zr - zi * zi
        z2ia[q] = 2.0 * zr * zi
        ar[q] = coefs[0, K - 1]
        ai[q] = 0.0
        br[q] = coefs[1, K - 1]
        bi[q] = 0.0
    for k in range(K - 2, -1, -1):  # Horner in z^2: A/z, B/z, the elements inside
        _horner_pair(n, z2ra, z2ia, ar, ai, coefs[0, k], br, bi, coefs[1, k])
    for q in range(n):
        tx = txa[q]
        ty = tya[q]
        nx = -ty
        ny = tx
        wi = wa[q]
        zr = zra[q]
        zi = zia[q]
        gt = zr * ar[q] - zi * ai[q]  # Re(z * A/z)
        gn = zr * bi[q] + zi * br[q]  # Im(z * B/z)
        ws[18, q] = -wi * (gt * tx + gn * nx)
        ws[19, q] = -wi * (gt * ty + gn * ny)


@_njit
def _block_jacobian(n, coefs, ws):  # pragma: no cover - compiled
    """``dF/dv`` ``(d00, d01, d10, d11)`` (rows 20-23) of the first ``n`` elements of a block on
    which :func:`_block_forces` ran last (its rows 0-9); the series A', B' in rows 14-17."""
    K = coefs.shape[1]
    vx = ws[0]
    vy = ws[1]
    sa = ws[2]
    txa = ws[3]
    tya = ws[4]
    wa = ws[5]
    z2ra = ws[8]
    z2ia = ws[9]
    dar = ws[14]
    dai = ws[15]
    dbr = ws[16]
    dbi = ws[17]
    for q in range(n):
        dar[q] = coefs[2, K - 1]
        dai[q] = 0.0
        dbr[q] = coefs[3, K - 1]
        dbi[q] = 0.0
    for k in range(K - 2, -1, -1):  # Horner in z^2: A', B'
        _horner_pair(n, z2ra, z2ia, dar, dai, coefs[2, k], dbr, dbi, coefs[3, k])
    for q in range(n):
        # Cauchy-Riemann: d(gt, gn)/d(u_t, u_n) = [[Re A', -Im A'], [Im B', Re B']]; M = -w [t n] G [t n]^T
        s = sa[q] if sa[q] != 0.0 else 1.0
        ux = vx[q] / s
        uy = vy[q] / s
        tx = txa[q]
        ty = tya[q]
        nx = -ty
        ny = tx
        wi = wa[q]
        g00 = dar[q]
        g01 = -dai[q]
        g10 = dbi[q]
        g11 = dbr[q]
        m00 = -wi * (g00 * tx * tx + g01 * tx * nx + g10 * nx * tx + g11 * nx * nx)
        m01 = -wi * (g00 * tx * ty + g01 * tx * ny + g10 * nx * ty + g11 * nx * ny)
        m10 = -wi * (g00 * ty * tx + g01 * ty * nx + g10 * ny * tx + g11 * ny * nx)
        m11 = -wi * (g00 * ty * ty + g01 * ty * ny + g10 * ny * ty + g11 * ny * ny)
        p00 = (1.0 - ux * ux) / s
        p01 = -ux * uy / s
        p11 = (1.0 - uy * uy) / s
        ws[20, q] = m00 * p00 + m01 * p01
        ws[21, q] = m00 * p01 + m01 * p11
        ws[22, q] = m10 * p00 + m11 * p01
        ws[23, q] = m10 * p01 + m11 * p11


@_njit
def _kernel(v, t, w, sm, coefs, jac, F, dF):  # pragma: no cover - compiled
    ws = np.empty((_ROWS, _BLOCK))
    N = v.shape[0]
    for i0 in range(0, N, _BLOCK):
        n = min(_BLOCK, N - i0)
        for q in range(n):
            i = i0 + q
            vx = v[i, 0]
            vy = v[i, 1]
            ws[0, q] = vx
            ws[1, q] = vy
            ws[2, q] = math.sqrt(vx * vx + vy * vy + sm[i] * sm[i])
            ws[3, q] = t[i, 0]
            ws[4, q] = t[i, 1]
            ws[5, q] = w[i]
        _block_forces(n, coefs, ws)
        if jac:
            _block_jacobian(n, coefs, ws)
        for q in range(n):
            i = i0 + q
            rest = ws[2, q] == 0.0  # at rest with no rounding (a still body): no force
            F[i, 0] = 0.0 if rest else ws[18, q]
            F[i, 1] = 0.0 if rest else ws[19, q]
            if jac:
                dF[i, 0, 0] = 0.0 if rest else ws[20, q]
                dF[i, 0, 1] = 0.0 if rest else ws[21, q]
                dF[i, 1, 0] = 0.0 if rest else ws[22, q]
                dF[i, 1, 1] = 0.0 if rest else ws[23, q]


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
    ws = np.empty((_ROWS, p.shape[1]))
    for j in range(idx.shape[0]):
        m = idx[j]
        _eval_one(p, u, t, w, m, sm[m], coefs, xi[j, 0], xi[j, 1], xi[j, 2], jac, out, ws)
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
def _eval_res(p, u, t, w, m, e, coefs, x0, x1, x2, out, ws):  # pragma: no cover - compiled
    """out[0:3] = wrench, out[3] = sum |F| of problem m at ``xi = (x0, x1, x2)``; ``ws`` a block
    workspace (:data:`_ROWS`, P) for its P elements, left holding them for :func:`_eval_jac`."""
    P = p.shape[1]
    ee = e * e
    for q in range(P):
        px = p[m, q, 0]
        py = p[m, q, 1]
        vx = x0 - x2 * py + u[m, q, 0]
        vy = x1 + x2 * px + u[m, q, 1]
        ws[0, q] = vx
        ws[1, q] = vy
        ws[2, q] = math.sqrt(vx * vx + vy * vy + ee)
        ws[3, q] = t[m, q, 0]
        ws[4, q] = t[m, q, 1]
        ws[5, q] = w[m, q]
    _block_forces(P, coefs, ws)
    fx = 0.0
    fy = 0.0
    tz = 0.0
    fabs = 0.0
    for q in range(P):  # summed in element order, an element at rest (s = 0) skipped
        if ws[2, q] == 0.0:
            continue
        px = p[m, q, 0]
        py = p[m, q, 1]
        Fx = ws[18, q]
        Fy = ws[19, q]
        fx += Fx
        fy += Fy
        tz += px * Fy - py * Fx
        fabs += math.sqrt(Fx * Fx + Fy * Fy)
    out[0] = fx
    out[1] = fy
    out[2] = tz
    out[3] = fabs


@_njit
def _eval_jac(p, m, coefs, out, ws):  # pragma: no cover - compiled
    """out[4:13] = d(wrench)/d(xi) (row major) of problem m at the point :func:`_eval_res` last
    evaluated into ``ws``: d(wrench)/d(xi) = sum G^T dF G with G = [[1, 0, -py], [0, 1, px]]
    (quasistatic.wrench_jacobian), summed in element order (the sums of one fused pass: each sum
    is its own accumulator)."""
    P = p.shape[1]
    _block_jacobian(P, coefs, ws)
    for r in range(9):
        out[4 + r] = 0.0
    for q in range(P):
        if ws[2, q] == 0.0:
            continue
        px = p[m, q, 0]
        py = p[m, q, 1]
        d00 = ws[20, q]
        d01 = ws[21, q]
        d10 = ws[22, q]
        d11 = ws[23, q]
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


@_njit
def _eval_one(p, u, t, w, m, e, coefs, x0, x1, x2, jac, out, ws):  # pragma: no cover - compiled
    """out[0:3] = wrench, out[3] = sum |F|, out[4:13] = d(wrench)/d(xi) (row major; zeros unless
    ``jac``) of problem m: :func:`_eval_res`, then :func:`_eval_jac`."""
    _eval_res(p, u, t, w, m, e, coefs, x0, x1, x2, out, ws)
    if jac:
        _eval_jac(p, m, coefs, out, ws)
    else:
        for r in range(9):
            out[4 + r] = 0.0


@_njit
def _newton_one(p, u, t, w, m, e, coefs, x, length, speed, rtol, iters, buf, ws):  # pragma: no cover
    """Damped Newton (Armijo on the scaled residual, trust radius 4 speed) from x, in place.

    Each point is evaluated without its Jacobian (:func:`_eval_res`); the Jacobian is computed
    from the elements that evaluation left in ``ws`` (:func:`_eval_jac`) only when a step is taken
    from that point, so the point that meets the tolerance, usually the accepted full step, never
    pays for one (the numbers are those of evaluating both at once). Returns the final relative
    residual (inf if a step could not be found).
    """
    inv_l = 1.0 / length
    trial = np.empty(13)
    have = False
    for _it in range(iters + 1):
        if not have:
            _eval_res(p, u, t, w, m, e, coefs, x[0], x[1], x[2], buf, ws)
        have = False
        r0 = buf[0]
        r1 = buf[1]
        r2 = buf[2]
        res = rel(r0, r1, r2, buf[3], length)
        if res <= rtol or _it == iters:
            return res
        _eval_jac(p, m, coefs, buf, ws)  # at x: the last point evaluated into ws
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
        # Full step: its residual (and, left in ws, its elements for the next Jacobian).
        _eval_res(p, u, t, w, m, e, coefs, x[0] + s0, x[1] + s1, x[2] + s2, trial, ws)
        m1 = trial[0] ** 2 + trial[1] ** 2 + (trial[2] * inv_l) ** 2
        if m1 <= (1.0 - 1e-4) * m0:
            x[0] += s0
            x[1] += s1
            x[2] += s2
            for r in range(4):
                buf[r] = trial[r]
            have = True
            continue
        alpha = 0.5
        ok = False
        for _ls in range(29):
            _eval_res(p, u, t, w, m, e, coefs, x[0] + alpha * s0, x[1] + alpha * s1, x[2] + alpha * s2,
                      trial, ws)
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
    ws = np.empty((_ROWS, p.shape[1]))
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
            rel = _newton_one(p, u, t, w, m, e_final, coefs, x, length[m], speed[m], rtol, iters, buf, ws)
        if not (rel <= rtol) and k > 0 and res_out[m - 1] <= rtol:
            # Warm start from the previous time step's solution, at the final smoothing.
            for r in range(3):
                x[r] = xi_out[m - 1, r]
            rel = _newton_one(p, u, t, w, m, e_final, coefs, x, length[m], speed[m], rtol, iters, buf, ws)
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
                                  tol_s, iters, buf, ws)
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
