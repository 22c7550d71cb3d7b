"""Compiled isotropic-Coulomb kernel with the friction integrated along each rigid link in closed form.

Same problem and solver structure as :mod:`omegaturn.quasistatic._coulomb_points` (minimize the smoothed total
frictional power by Newton + Armijo, smoothing speeds shrinking stage by stage, warm start from the
previous time step), but the body is made of ``N + 1`` rigid links with a uniform load along each,
and the integrals along a link are evaluated exactly instead of with Gauss-Legendre points. There is
no ``n_quad`` and no quadrature error: the kink of ``|v|`` where a link's velocity passes through
zero, which limits the accuracy of the point quadrature (see ``SolverSettings.n_quad``), is
integrated exactly.

Closed forms (derivation). Link ``i`` has centre ``c``, unit forward tangent ``t``, left normal
``n = J t``, length ``L`` and load ``W``; in the body frame the velocity of the point at offset
``s`` in ``[-L/2, L/2]`` along the link is affine in ``s``::

    v(s) = a + s b n,   a = G(c) xi + u_c,   b = omega + dalpha,

``u_c`` the centre's and ``dalpha`` the link's angular velocity due to the shape change (in the body
frame). With ``x = a.t`` (constant along the link), ``y(s) = beta + s b`` (``beta = a.n``),
``X^2 = x^2 + eps^2`` and ``r = sqrt(X^2 + y^2) = sqrt(|v|^2 + eps^2)``, substituting ``ds = dy/b``
and writing ``[f] = f(y1) - f(y0)`` between the ends ``y0,1 = beta -+ b L/2``, ``A = asinh(y/X)``:

* dissipation ``D = (W/L) int r ds = (W/L) [y r + X^2 A] / (2 b)``;
* force ``F = (W/L) int v/r ds = (W/L) (t x [A] + n [r]) / b``;
* torque about the body origin ``c x F + (W/L) int s (t x v)/r ds`` with ``t x v = y`` and
  ``s = (y - beta)/b``: ``int s y/r ds = ([y r - X^2 A]/2 - beta [r]) / b^2``;
* Hessian ``d^2 D / d xi^2 = (W/L) int G(p)^T M G(p) ds``, ``M = (I r^2 - v v^T) / r^3``, which in
  the link's ``(t, n)`` basis is ``[[eps^2 + y^2, -x y], [-x y, X^2]] / r^3``. With
  ``p = c + s t`` and ``J p = J c + s n`` it needs the moments ``int M ds``, ``int s M n ds`` and
  ``n^T int s^2 M ds n``, from ``int dy/r^3 = y/(X^2 r)``, ``int y dy/r^3 = -1/r`` and
  ``int y^2 dy/r^3 = A - y/r``:

    int M_tt ds = ([A] - (x^2/X^2) [y/r]) / b,   int M_tn ds = x [1/r] / b,
    int M_nn ds = [y/r] / b,
    int s M_tn ds = -x ([A] - [y/r] + beta [1/r]) / b^2,
    int s M_nn ds = -(X^2 [1/r] + beta [y/r]) / b^2,
    int s^2 M_nn ds = (X^2 ([A] - [y/r]) + 2 beta X^2 [1/r] + beta^2 [y/r]) / b^3.

* the residual's scale ``sum |F|`` is taken as ``(W/L) int |v|^2/r^2 ds
  = (W/L) (L - eps^2 [atan(y/X)] / (X b))``, which has a closed form and differs from
  ``int |v|/r ds`` (the point kernel's definition) by a relative ``O(eps / |b| L)``, about 1e-6 at
  the final smoothing stage; it is the smaller of the two, so the residual test is not looser.

Nearly translating links (``|b| L < KAPPA sqrt(X^2 + beta^2)``) lose digits in the differences
divided by ``b^k`` (measured: 1e-14 of the Hessian at ``|b| L / R = 0.1``, 1e-11 at 0.01, growing
like ``(|b| L / R)^-3``); there the integrand is analytic in a wide Bernstein ellipse around the
link (its singularities ``y = +-i X`` lie at distance ``R = sqrt(X^2 + beta^2)`` from the centre),
so an ``N_GAUSS``-point Gauss rule is accurate to about ``(4 R / |b| L)^(-2 N_GAUSS)``. With
``KAPPA = 0.2`` and 6 points both branches agree to a few 1e-15 relative in dissipation and force,
and 4e-15 in the Hessian (``tests/test_coulomb_exact.py``); about 9 % of the links of the example
omega turn take the Gauss branch.

The residual scale drops the ``eps^2 [atan]`` term when ``eps^2 < 1e-8 X^2`` (it is then below
6.3e-8 of the link's load), which saves the arctangent for almost every link at the final stage.

Why one module over 500 lines: the closed forms above, their nearly-translating Gauss branch and
the Newton loop that calls them are one compiled unit (numba inlines the helpers into the loop);
splitting them would only scatter the derivation from the code that implements it.

Two implementation differences from the point kernel's Newton loop: the full Newton step is
evaluated with all terms (when Armijo accepts it, as it almost always does, those are the next
iteration's terms, so an iteration costs one evaluation; the iterates are unchanged), and the
iterate after a stage's last step is checked against the stage tolerance (so a warm start that
converges on its sixth step is kept instead of being restarted through the stages).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import InputError
from ._kernel_common import (armijo_ok, chain_mean_frame, chain_workspace, link_lengths, njit, rel, solve_sym3,
                             speed_length, store_terms, viscous_start)
from .settings import schedule_arrays

__all__ = ["KAPPA", "N_GAUSS", "link_elements", "link_integrals", "solve_links", "cycle_coulomb_exact"]

#: Switch to the Gauss rule when ``|b| L < KAPPA * sqrt(X^2 + beta^2)`` (nearly translating link).
KAPPA = 0.2
#: Gauss-Legendre points of the nearly-translating branch.
N_GAUSS = 6
#: ``polish``: most full Newton steps past the tolerance, and the residual at which they stop.
POLISH = 3
POLISH_FLOOR = 1e-13
_XG, _WG = np.polynomial.legendre.leggauss(N_GAUSS)
#: The 3 x 3 entries as indices into a symmetric matrix's upper triangle (00 01 02 11 12 22).
_SYM3 = np.array([0, 1, 2, 1, 3, 4, 2, 4, 5])


_njit = njit


#: Below this ratio eps^2 / X^2 the eps^2 [atan] term of the |F| scale is dropped: it is then
#: below (pi / KAPPA) * 1e-8 = 6.3e-8 of the link's scale (|b| L >= KAPPA X on the closed branch).
_FAB_CUT = 1e-8


@_njit
def _dasinh(y0, r0, y1, r1, X2):
    """asinh(y1/X) - asinh(y0/X) with one logarithm, given r = sqrt(X^2 + y^2) at both ends.

    asinh(y/X) = log(P/X) with P = y + r, computed without cancellation as |y| + r for y >= 0 and
    X^2 / (|y| + r) for y < 0; written as num/den pairs with selects instead of branches.
    """
    q0 = abs(y0) + r0
    q1 = abs(y1) + r1
    n1 = q1 if y1 >= 0.0 else X2
    d1 = 1.0 if y1 >= 0.0 else q1
    n0 = q0 if y0 >= 0.0 else X2
    d0 = 1.0 if y0 >= 0.0 else q0
    return math.log((n1 * d0) / (d1 * n0))


@_njit
def _link_terms(cx, cy, tx, ty, ucx, ucy, da, W, L, xi0, xi1, xi2, eps):
    """One link's dissipation, gradient (3), Hessian (upper triangle, 6) and |F| scale at xi.

    Returns a tuple (D, g0, g1, g2, h00, h01, h02, h11, h12, h22, fab), all in the body frame;
    g = dD/dxi = (F_x, F_y, torque about the origin).
    """
    ax = xi0 - xi2 * cy + ucx
    ay = xi1 + xi2 * cx + ucy
    b = xi2 + da
    nx = -ty
    ny = tx
    x = ax * tx + ay * ty
    beta = ax * nx + ay * ny
    e2 = eps * eps
    X2 = x * x + e2
    wl = W / L
    bL = b * L
    if bL * bL >= KAPPA * KAPPA * (X2 + beta * beta):
        hb = 0.5 * bL
        y0 = beta - hb
        y1 = beta + hb
        r0 = math.sqrt(X2 + y0 * y0)
        r1 = math.sqrt(X2 + y1 * y1)
        dA = _dasinh(y0, r0, y1, r1, X2)   # [A]
        dr = r1 - r0                       # [r]
        irr = 1.0 / (r0 * r1)
        iq0 = r1 * irr
        iq1 = r0 * irr
        dyr = y1 * iq1 - y0 * iq0          # [y/r]
        dir_ = iq1 - iq0                   # [1/r]
        dyxr = y1 * r1 - y0 * r0           # [y r]
        ib = 1.0 / b
        ib2 = ib * ib
        D = wl * ib * 0.5 * (dyxr + X2 * dA)
        It = x * ib * dA                                  # int x/r ds
        In = ib * dr                                      # int y/r ds
        Is = ib2 * (0.5 * (dyxr - X2 * dA) - beta * dr)   # int s y/r ds
        Fx = wl * (It * tx + In * nx)
        Fy = wl * (It * ty + In * ny)
        tau = cx * Fy - cy * Fx + wl * Is
        mtt = ib * (dA - (x * x / X2) * dyr)
        mtn = ib * x * dir_
        mnn = ib * dyr
        m1t = -x * ib2 * (dA - dyr + beta * dir_)
        m1n = -ib2 * (X2 * dir_ + beta * dyr)
        m2n = ib2 * ib * (X2 * (dA - dyr) + 2.0 * beta * X2 * dir_ + beta * beta * dyr)
        if e2 > _FAB_CUT * X2:
            X = math.sqrt(X2)
            # atan(y1/X) - atan(y0/X) in one call (the difference lies in (-pi, pi)).
            fab = wl * (L - e2 / X * ib * math.atan2(bL * X, X2 + y0 * y1))
        else:
            fab = W
        # Rotate the (t, n) moments to the body frame: R = [t n].
        bxx = wl * (tx * tx * mtt + 2.0 * tx * nx * mtn + nx * nx * mnn)
        bxy = wl * (tx * ty * mtt + (tx * ny + ty * nx) * mtn + nx * ny * mnn)
        byy = wl * (ty * ty * mtt + 2.0 * ty * ny * mtn + ny * ny * mnn)
        v1x = wl * (tx * m1t + nx * m1n)
        v1y = wl * (ty * m1t + ny * m1n)
        h02 = -bxx * cy + bxy * cx + v1x
        h12 = -bxy * cy + byy * cx + v1y
        h22 = (cy * cy * bxx - 2.0 * cx * cy * bxy + cx * cx * byy
               + 2.0 * (cx * v1y - cy * v1x) + wl * m2n)
        return D, Fx, Fy, tau, bxx, bxy, h02, byy, h12, h22, fab
    # Nearly translating link: Gauss rule (the integrand is analytic far around the link).
    D = 0.0
    g0 = g1 = g2 = 0.0
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    fab = 0.0
    for q in range(_XG.shape[0]):
        s = 0.5 * L * _XG[q]
        wq = 0.5 * W * _WG[q]
        px = cx + s * tx
        py = cy + s * ty
        vx = ax + s * b * nx
        vy = ay + s * b * ny
        v2 = vx * vx + vy * vy
        r2 = v2 + e2
        rr = math.sqrt(r2)
        D += wq * rr
        inv = 1.0 / rr
        fx = wq * vx * inv
        fy = wq * vy * inv
        fab += wq * v2 / r2
        g0 += fx
        g1 += fy
        g2 += px * fy - py * fx
        c = wq * inv * inv * inv
        hxx = c * (r2 - vx * vx)
        hxy = -c * vx * vy
        hyy = c * (r2 - vy * vy)
        h00 += hxx
        h01 += hxy
        h11 += hyy
        h02 += -hxx * py + hxy * px
        h12 += -hxy * py + hyy * px
        h22 += py * py * hxx - 2.0 * px * py * hxy + px * px * hyy
    return D, g0, g1, g2, h00, h01, h02, h11, h12, h22, fab


@_njit
def _link_dissipation(cx, cy, tx, ty, ucx, ucy, da, W, L, xi0, xi1, xi2, eps):
    """One link's smoothed dissipation (W/L) int sqrt(|v|^2 + eps^2) ds; same branches as above."""
    ax = xi0 - xi2 * cy + ucx
    ay = xi1 + xi2 * cx + ucy
    b = xi2 + da
    x = ax * tx + ay * ty
    beta = ay * tx - ax * ty
    e2 = eps * eps
    X2 = x * x + e2
    bL = b * L
    if bL * bL >= KAPPA * KAPPA * (X2 + beta * beta):
        hb = 0.5 * bL
        y0 = beta - hb
        y1 = beta + hb
        r0 = math.sqrt(X2 + y0 * y0)
        r1 = math.sqrt(X2 + y1 * y1)
        return (0.5 * W) * (y1 * r1 - y0 * r0 + X2 * _dasinh(y0, r0, y1, r1, X2)) / bL
    D = 0.0
    for q in range(_XG.shape[0]):
        s = 0.5 * L * _XG[q]
        vx = ax - s * b * ty
        vy = ay + s * b * tx
        D += _WG[q] * math.sqrt(vx * vx + vy * vy + e2)
    return 0.5 * W * D


@_njit
def _eval(c, t, uc, da, W, L, xi0, xi1, xi2, eps, out):
    """Sum of the link terms at xi. c, t, uc: (NL, 2); da, W, L (link lengths): (NL,). out: (11,)."""
    D = g0 = g1 = g2 = h00 = h01 = h02 = h11 = h12 = h22 = fab = 0.0
    for i in range(c.shape[0]):
        r = _link_terms(c[i, 0], c[i, 1], t[i, 0], t[i, 1], uc[i, 0], uc[i, 1], da[i], W[i], L[i],
                        xi0, xi1, xi2, eps)
        D += r[0]
        g0 += r[1]
        g1 += r[2]
        g2 += r[3]
        h00 += r[4]
        h01 += r[5]
        h02 += r[6]
        h11 += r[7]
        h12 += r[8]
        h22 += r[9]
        fab += r[10]
    store_terms(out, D, g0, g1, g2, h00, h01, h02, h11, h12, h22, fab)


@_njit
def _dissipation(c, t, uc, da, W, L, xi0, xi1, xi2, eps):
    D = 0.0
    for i in range(c.shape[0]):
        D += _link_dissipation(c[i, 0], c[i, 1], t[i, 0], t[i, 1], uc[i, 0], uc[i, 1], da[i], W[i],
                               L[i], xi0, xi1, xi2, eps)
    return D


@_njit
def _rel(buf, length):
    return rel(buf[1], buf[2], buf[3], buf[10], length)


@_njit
def _direction(buf, step):
    """The Newton step ``-H^-1 g`` of the terms in ``buf`` into ``step``; returns the slope ``g . step``."""
    g0 = buf[1]
    g1 = buf[2]
    g2 = buf[3]
    solve_sym3(buf[4], buf[5], buf[6], buf[7], buf[8], buf[9], -g0, -g1, -g2, step)
    return g0 * step[0] + g1 * step[1] + g2 * step[2]


@_njit
def _newton(c, t, uc, da, W, L, xi, eps, rtol, iters, length, buf, trial, step):
    """Newton + Armijo on the smoothed dissipation at one smoothing speed; xi updated in place.

    The full Newton step is tried with all terms evaluated (``trial``): when Armijo accepts it, as
    it does almost always, those terms are the next iteration's, so an iteration costs one
    evaluation; shorter steps are tried with the dissipation alone. The iterates are those of
    ``_coulomb_points._newton``; in addition the iterate after the last step is checked.

    Returns 1 when the relative residual reached ``rtol``, 0 when a step failed (no descent
    direction or no Armijo step), -1 when the iterations ran out. On return ``buf`` holds the terms
    at the final ``xi``.
    """
    _eval(c, t, uc, da, W, L, xi[0], xi[1], xi[2], eps, buf)
    for _ in range(iters):
        if _rel(buf, length) <= rtol:
            return 1
        D0 = buf[0]
        slope = _direction(buf, step)
        if not slope < 0.0:
            return 0
        _eval(c, t, uc, da, W, L, xi[0] + step[0], xi[1] + step[1], xi[2] + step[2], eps, trial)
        if armijo_ok(trial[0], D0, 1.0, slope):
            xi[0] += step[0]
            xi[1] += step[1]
            xi[2] += step[2]
            for k in range(11):
                buf[k] = trial[k]
            continue
        alpha = 0.5
        accepted = False
        for _ls in range(59):
            D1 = _dissipation(c, t, uc, da, W, L, xi[0] + alpha * step[0], xi[1] + alpha * step[1],
                              xi[2] + alpha * step[2], eps)
            if armijo_ok(D1, D0, alpha, slope):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return 0
        xi[0] += alpha * step[0]
        xi[1] += alpha * step[1]
        xi[2] += alpha * step[2]
        _eval(c, t, uc, da, W, L, xi[0], xi[1], xi[2], eps, buf)
    return 1 if _rel(buf, length) <= rtol else -1


@_njit
def _polish(c, t, uc, da, W, L, xi, eps, length, buf, trial, step):
    """Full Newton steps past the tolerance: while the residual is above ``POLISH_FLOOR``, a full
    step is kept when it passes Armijo and lowers the residual (at most ``POLISH`` steps), so the
    answer is the minimizer of the smoothed dissipation to about 1e-13 whatever the path to it
    (warm or cold start, this kernel or :mod:`._coulomb_links_np`). Returns the final residual."""
    r = _rel(buf, length)
    for _ in range(POLISH):
        if r <= POLISH_FLOOR:
            break
        slope = _direction(buf, step)
        if not slope < 0.0:
            break
        _eval(c, t, uc, da, W, L, xi[0] + step[0], xi[1] + step[1], xi[2] + step[2], eps, trial)
        rn = _rel(trial, length)
        if not (armijo_ok(trial[0], buf[0], 1.0, slope) and rn < r):
            break
        xi[0] += step[0]
        xi[1] += step[1]
        xi[2] += step[2]
        for k in range(11):
            buf[k] = trial[k]
        r = rn
    return r


@_njit
def _solve_one(c, t, uc, da, W, L, xi, st_eps, st_rtol, st_iters, length, speed, buf, trial, step,
               warm, polish):
    """One time step, xi updated in place. Returns the final relative residual.

    As in ``_coulomb_points._solve_one``: a warm start first tries Newton directly at the final
    smoothing speed; otherwise (from the viscous start) or if that fails (from the warm start) the
    smoothing stages run. The residual is that at the final smoothing speed.
    """
    n_st = st_eps.shape[0]
    eps_final = st_eps[n_st - 1] * speed
    if warm:
        x0 = xi[0]
        x1 = xi[1]
        x2 = xi[2]
        if _newton(c, t, uc, da, W, L, xi, eps_final, st_rtol[n_st - 1], 6, length, buf, trial, step) == 1:
            return _polish(c, t, uc, da, W, L, xi, eps_final, length, buf, trial, step) if polish else _rel(buf, length)
        xi[0] = x0
        xi[1] = x1
        xi[2] = x2
    for k in range(n_st):  # the stage schedule of settings.stage_schedule
        eps = st_eps[k] * speed
        rtol = st_rtol[k]
        iters = st_iters[k]
        _newton(c, t, uc, da, W, L, xi, eps, rtol, iters, length, buf, trial, step)
    if polish:  # buf holds the terms at the final xi and smoothing speed
        return _polish(c, t, uc, da, W, L, xi, eps_final, length, buf, trial, step)
    return _rel(buf, length)


@_njit
def _solve_all(c, t, uc, da, W, L, st_eps, st_rtol, st_iters, polish, xi_out, res_out, h_out):
    """Solve every (gait, step). c, t, uc: (M, T, NL, 2); da, W: (M, T, NL); L: (NL,) lengths.
    ``h_out`` (M, T, 6), unless empty: the Hessian's upper triangle at each solution, the terms the
    solver last evaluated there (at the final smoothing speed: :func:`_hessians_all`'s numbers,
    the same ``_eval`` at the same point), the identity at a still step."""
    M, T = c.shape[0], c.shape[1]
    want_h = h_out.shape[0] > 0
    buf = np.empty(11)
    trial = np.empty(11)
    step = np.empty(3)
    xi = np.empty(3)
    j2 = L * L / 12.0  # (NL,) each link's mean of s^2
    for m in range(M):
        warm = False
        for k in range(T):
            ck = c[m, k]
            tk = t[m, k]
            uk = uc[m, k]
            dk = da[m, k]
            wk = W[m, k]
            # Speed and length scales: load-weighted RMS over the body, exact link moments
            # (the same numbers as the point kernel's for any Gauss rule with >= 2 points).
            speed, length = speed_length(ck, uk, dk, wk, j2)
            if speed <= 1e-14 * length:
                xi_out[m, k, 0] = 0.0
                xi_out[m, k, 1] = 0.0
                xi_out[m, k, 2] = 0.0
                res_out[m, k] = 0.0
                if want_h:
                    for j in range(6):
                        h_out[m, k, j] = 1.0 if j == 0 or j == 3 or j == 5 else 0.0
                warm = False
                continue
            if not warm:
                viscous_start(ck, uk, dk, wk, j2, xi)
            res_out[m, k] = _solve_one(ck, tk, uk, dk, wk, L, xi, st_eps, st_rtol, st_iters, length,
                                       speed, buf, trial, step, warm, polish)
            xi_out[m, k, 0] = xi[0]
            xi_out[m, k, 1] = xi[1]
            xi_out[m, k, 2] = xi[2]
            if want_h:  # buf: the terms at the final xi and smoothing speed (see _solve_one)
                for j in range(6):
                    h_out[m, k, j] = buf[4 + j]
            warm = True


@_njit
def _hessians_all(c, t, uc, da, W, L, xi, eps_rel, H):
    """Hessians d^2 D / d xi^2 = d g / d xi (T, 3, 3) of one cycle's smoothed dissipation at the
    solutions ``xi`` (T, 3), at the final smoothing speed ``eps_rel * speed`` of each step (the
    closed forms of :func:`_link_terms`). c, t, uc: (T, NL, 2); da, W: (T, NL); L: (NL,)."""
    buf = np.empty(11)
    j2 = L * L / 12.0
    for k in range(c.shape[0]):
        speed, length = speed_length(c[k], uc[k], da[k], W[k], j2)
        if speed <= 1e-14 * length:  # the kernel's still step (xi = 0): no smoothing speed, H = I
            for i in range(3):
                for j in range(3):
                    H[k, i, j] = 1.0 if i == j else 0.0
            continue
        _eval(c[k], t[k], uc[k], da[k], W[k], L, xi[k, 0], xi[k, 1], xi[k, 2], eps_rel * speed, buf)
        H[k, 0, 0] = buf[4]
        H[k, 0, 1] = H[k, 1, 0] = buf[5]
        H[k, 0, 2] = H[k, 2, 0] = buf[6]
        H[k, 1, 1] = buf[7]
        H[k, 1, 2] = H[k, 2, 1] = buf[8]
        H[k, 2, 2] = buf[9]


def hessians(c, t, uc, dalpha, load, xi, *, link_length, eps_rel):
    """The Hessian of the smoothed dissipation with respect to the body velocity at each step of one
    cycle, at the solution ``xi`` (the implicit-function gradient's ``H``).

    Parameters
    ----------
    c, t, uc : (T, N+1, 2) and dalpha, load : (T, N+1), the link elements of :func:`link_elements`;
    xi : (T, 3) body velocities (the solution); link_length : float or (N+1,); eps_rel : the final
    relative smoothing speed.

    Returns
    -------
    H : (T, 3, 3).
    """
    H = np.empty((c.shape[0], 3, 3))
    _hessians_all(c, t, uc, dalpha, load, link_lengths(link_length, c.shape[1]),
                  np.ascontiguousarray(xi, dtype=np.float64), float(eps_rel), H)
    return H


@_njit
def _link_elements_mean_frame(theta, dtheta, L, masses, gravity, support, use_support,
                              c, t, uc, da, W):
    """Per-link elements in the mean frame (centre of mass, mass-weighted mean link orientation).

    theta, dtheta: (M, T, N); support: (M, T, N+1) (read only if use_support). Outputs c, t, uc:
    (M, T, N+1, 2); da, W: (M, T, N+1). Mirrors ``_elements_kernel.elements_kernel`` (and
    ``quasistatic.body_elements``): a point at offset s along link i has body-frame position
    ``c + s t`` and shape velocity ``uc + s da J t``.
    """
    M, T, N = theta.shape
    NL = N + 1
    mtot, a, dal, cx, cy, dcx, dcy, cos_a, sin_a = chain_workspace(masses)
    for m in range(M):
        for k in range(T):
            comx, comy, dcomx, dcomy, ang, dang = chain_mean_frame(
                theta[m, k], dtheta[m, k], L, masses, mtot, a, dal, cx, cy, dcx, dcy, cos_a, sin_a)
            c0 = math.cos(ang)
            s0 = math.sin(ang)
            for i in range(NL):
                rx = cx[i] - comx
                ry = cy[i] - comy
                ux = dcx[i] - dcomx
                uy = dcy[i] - dcomy
                qx = c0 * rx + s0 * ry
                qy = -s0 * rx + c0 * ry
                c[m, k, i, 0] = qx
                c[m, k, i, 1] = qy
                # R(-ang) t_i = (cos(a_i - ang), sin(a_i - ang))
                t[m, k, i, 0] = c0 * cos_a[i] + s0 * sin_a[i]
                t[m, k, i, 1] = -s0 * cos_a[i] + c0 * sin_a[i]
                # R(-ang)(u - dcom) - dang J q, and the link's rate relative to the frame.
                uc[m, k, i, 0] = c0 * ux + s0 * uy + dang * qy
                uc[m, k, i, 1] = -s0 * ux + c0 * uy - dang * qx
                da[m, k, i] = dal[i] - dang
                sup = support[m, k, i] if use_support else 1.0
                W[m, k, i] = masses[i] * gravity * sup


def link_elements(theta, dtheta, *, link_length, masses, gravity, support=None):
    """Rigid-link elements in the mean frame.

    Parameters
    ----------
    theta, dtheta : (..., T, N) joint angles (rad) and phase rates (rad per unit phase).
    link_length : float or (N+1,)
        Link length L (m), or each link's length.
    masses : (N+1,) link masses (kg).
    gravity : float
        Gravitational acceleration (m/s^2).
    support : (..., T, N+1) or None
        Fraction of each link's weight on the ground (1 when None).

    Returns
    -------
    c : (..., T, N+1, 2) link centres (m); t : (..., T, N+1, 2) unit forward tangents;
    uc : (..., T, N+1, 2) centre velocities due to shape change (m per unit phase);
    dalpha : (..., T, N+1) link angular rates due to shape change (rad per unit phase);
    load : (..., T, N+1) normal load of each link (N), all in the mean frame.
    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    lead = theta.shape[:-2]
    T, N = theta.shape[-2:]
    th = theta.reshape((-1, T, N))
    dth = np.ascontiguousarray(np.broadcast_to(dtheta, theta.shape), dtype=np.float64).reshape((-1, T, N))
    M = th.shape[0]
    NL = N + 1
    c = np.empty((M, T, NL, 2))
    t = np.empty((M, T, NL, 2))
    uc = np.empty((M, T, NL, 2))
    da = np.empty((M, T, NL))
    W = np.empty((M, T, NL))
    if support is None:
        sup = np.ones((1, 1, 1))
        use = False
    else:
        sup = np.ascontiguousarray(np.broadcast_to(support, lead + (T, NL)),
                                   dtype=np.float64).reshape((-1, T, NL))
        use = True
    _link_elements_mean_frame(th, dth, link_lengths(link_length, NL), np.asarray(masses, dtype=np.float64),
                              float(gravity), sup, use, c, t, uc, da, W)
    shp = lead + (T, NL)
    return (c.reshape(shp + (2,)), t.reshape(shp + (2,)), uc.reshape(shp + (2,)), da.reshape(shp),
            W.reshape(shp))


@_njit
def _link_integrals_all(c, t, uc, da, W, L, xi, eps, out, dout):
    for j in range(c.shape[0]):
        res = _link_terms(c[j, 0], c[j, 1], t[j, 0], t[j, 1], uc[j, 0], uc[j, 1], da[j], W[j], L[j],
                          xi[j, 0], xi[j, 1], xi[j, 2], eps[j])
        for k in range(11):
            out[j, k] = res[k]  # (test helper, not on the hot path)
        dout[j] = _link_dissipation(c[j, 0], c[j, 1], t[j, 0], t[j, 1], uc[j, 0], uc[j, 1], da[j],
                                    W[j], L[j], xi[j, 0], xi[j, 1], xi[j, 2], eps[j])


def link_integrals(c, t, uc, dalpha, load, length, xi, eps):
    """Exact integrals of one link each, for checks: batched over the leading axis.

    Parameters
    ----------
    c, t, uc : (P, 2) link centre, unit tangent and centre shape velocity (body frame).
    dalpha, load : (P,) link shape angular rate and normal load.
    length : float or (P,), link length L of each.
    xi : (P, 3) body velocity; eps : (P,) smoothing speed (> 0).

    Returns
    -------
    D : (P,) dissipation (from the gradient routine); D_line : (P,) the same from the line-search
    routine; grad : (P, 3) = (F_x, F_y, torque); hess : (P, 3, 3); fab : (P,) the |F| scale.
    """
    c = np.ascontiguousarray(c, dtype=np.float64)
    P = c.shape[0]
    eps = np.asarray(eps, dtype=np.float64)
    if not np.all(eps > 0):
        raise InputError("eps: smoothing speed must be > 0 (allowed range (0, inf))")

    def b(a, shp):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), shp))

    out = np.empty((P, 11))
    dout = np.empty(P)
    _link_integrals_all(c, b(t, (P, 2)), b(uc, (P, 2)), b(dalpha, (P,)), b(load, (P,)),
                        b(length, (P,)), b(xi, (P, 3)), b(eps, (P,)), out, dout)
    H = out[:, 4 + _SYM3].reshape(P, 3, 3)
    return out[:, 0], dout, out[:, 1:4], H, out[:, 10]


def solve_links(c, t, uc, dalpha, load, *, link_length, stages, tol, max_iter, polish=True,
                hessians=False):
    """Body velocities from per-link elements (see :func:`link_elements`).

    Returns xi (..., T, 3) and the relative residual (..., T); with ``hessians`` also the Hessians
    (..., T, 3, 3) at the solutions (:func:`hessians`' numbers, from the solver's last terms).
    """
    c = np.ascontiguousarray(c, dtype=np.float64)
    lead = c.shape[:-3]
    T, NL = c.shape[-3], c.shape[-2]

    def f2(a):
        return np.ascontiguousarray(a, dtype=np.float64).reshape((-1, T, NL, 2))

    def f1(a):
        a = a if np.shape(a) == c.shape[:-1] else np.broadcast_to(a, c.shape[:-1])  # the same values
        return np.ascontiguousarray(a, dtype=np.float64).reshape((-1, T, NL))

    cm = f2(c)
    xi = np.empty(cm.shape[:2] + (3,))
    res = np.empty(cm.shape[:2])
    h6 = np.empty(cm.shape[:2] + (6,) if hessians else (0, 0, 6))
    _solve_all(cm, f2(t), f2(uc), f1(dalpha), f1(load), link_lengths(link_length, NL),
               *schedule_arrays(stages, tol, max_iter), bool(polish), xi, res, h6)
    if not hessians:
        return xi.reshape(lead + (T, 3)), res.reshape(lead + (T,))
    H = h6[..., _SYM3].reshape(lead + (T, 3, 3))  # upper triangle (00 01 02 11 12 22) -> 3 x 3
    return xi.reshape(lead + (T, 3)), res.reshape(lead + (T,)), H


def cycle_coulomb_exact(theta, dtheta, *, link_length, masses, gravity, support, stages, tol,
                        max_iter, polish=True):
    """Mean-frame body velocities straight from joint angles, friction integrated exactly per link.

    Same contract as :func:`omegaturn.quasistatic._coulomb_points.cycle_coulomb` without ``n_quad``.

    Parameters
    ----------
    theta, dtheta : (..., T, N) joint angles (rad) and phase rates (rad per unit phase).
    link_length : float or (N+1,) link lengths (m); masses : (N+1,) kg; gravity : float (m/s^2).
    support : (..., T, N+1) or None, load fraction per link.
    stages : sequence of relative smoothing speeds (last = final accuracy).
    tol : float, relative residual target; max_iter : int, Newton iterations per stage.
    polish : bool, continue with full Newton steps past ``tol`` to a residual of 1e-13 (see ``_polish``).

    Returns
    -------
    xi : (..., T, 3) body velocity (v_x, v_y, omega) per unit phase; residual : (..., T).
    """
    c, t, uc, da, W = link_elements(theta, dtheta, link_length=link_length, masses=masses,
                                    gravity=gravity, support=support)
    return solve_links(c, t, uc, da, W, link_length=link_length, stages=stages, tol=tol,
                       max_iter=max_iter, polish=polish)
