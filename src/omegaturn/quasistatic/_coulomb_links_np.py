"""The closed-form link kernel of :mod:`._coulomb_links` in numpy, vectorized over the time steps.

Same problem, same closed forms (see the derivation in :mod:`._coulomb_links`: the friction of each
rigid link integrated exactly, a 6-point Gauss rule on nearly translating links, the same switch
``KAPPA``), same Newton + Armijo iteration on the smoothed dissipation and the same smoothing stages.
What differs is the order of work: every time step of a cycle starts from the viscous solution and
all of them iterate together (the compiled kernel warm-starts each step from the previous one, which
is sequential). After the last stage the Newton iteration goes on at the final smoothing speed until
its residual is below ``POLISH_FLOOR`` (1e-13) or stops falling, as the compiled kernel does with
``polish``, so both answers are the minimizer of the smoothed dissipation to about 1e-13 relative,
whatever the path to it.

Why it exists: a single gait (``omegaturn simulate``) needs about a hundred milliseconds of this,
while loading numba and its cached kernels takes about a second in a new process. It imports numpy
only. ``tests/test_coulomb_numpy.py`` checks it against the compiled kernel.
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot, chain_kinematics, mean_frame
from .settings import schedule_of

__all__ = ["cycle_links_numpy", "link_terms", "POLISH"]

#: Same switch and rule as the compiled kernel (kept equal by a test).
KAPPA = 0.2
N_GAUSS = 6
_XG, _WG = np.polynomial.legendre.leggauss(N_GAUSS)
#: Most extra Newton steps at the final smoothing speed once the last stage has converged, and the
#: residual at which they stop (the rounding floor of the residual is about 1e-16).
POLISH = 3
POLISH_FLOOR = 1e-13
_FAB_CUT = 1e-8


def _dasinh(y0, r0, y1, r1, X2):
    """[asinh(y/X)] between y0 and y1 with one logarithm and no cancellation (see the kernel)."""
    q0 = np.abs(y0) + r0
    q1 = np.abs(y1) + r1
    n1 = np.where(y1 >= 0.0, q1, X2)
    d1 = np.where(y1 >= 0.0, 1.0, q1)
    n0 = np.where(y0 >= 0.0, q0, X2)
    d0 = np.where(y0 >= 0.0, 1.0, q0)
    return np.log((n1 * d0) / (d1 * n0))


def _frame(el, xi, eps):
    """Per-link velocity data at xi: (ax, ay, b, x, beta, X2, closed) with shapes (P, NL)."""
    c, t, uc, da, _, L = el
    xi0, xi1, xi2 = xi[:, 0:1], xi[:, 1:2], xi[:, 2:3]
    cx, cy, tx, ty = c[..., 0], c[..., 1], t[..., 0], t[..., 1]
    ax = xi0 - xi2 * cy + uc[..., 0]
    ay = xi1 + xi2 * cx + uc[..., 1]
    b = xi2 + da
    x = ax * tx + ay * ty
    beta = ay * tx - ax * ty
    X2 = x * x + (eps * eps)[:, None]
    bL = b * L
    closed = bL * bL >= KAPPA * KAPPA * (X2 + beta * beta)
    return ax, ay, b, x, beta, X2, closed


def _link_ends(b, beta, X2, closed, L):
    """The closed form's end values: ``b`` (1 on the Gauss branch, where it is not used), ``b L``,
    ``y`` and ``r = sqrt(X^2 + y^2)`` at both ends of each link."""
    bs = np.where(closed, b, 1.0)
    bL = bs * L
    y0 = beta - 0.5 * bL
    y1 = beta + 0.5 * bL
    return bs, bL, y0, y1, np.sqrt(X2 + y0 * y0), np.sqrt(X2 + y1 * y1)


def dissipation(el, xi, eps):
    """Smoothed total dissipation at xi (P, 3) for smoothing speeds eps (P,): (P,)."""
    c, t, uc, da, W, L = el
    ax, ay, b, x, beta, X2, closed = _frame(el, xi, eps)
    bs, bL, y0, y1, r0, r1 = _link_ends(b, beta, X2, closed, L)
    Dc = (0.5 * W) * (y1 * r1 - y0 * r0 + X2 * _dasinh(y0, r0, y1, r1, X2)) / bL
    s = 0.5 * L[..., None] * _XG  # (NL, Q)
    tx, ty = t[..., 0, None], t[..., 1, None]
    vx = ax[..., None] - s * b[..., None] * ty
    vy = ay[..., None] + s * b[..., None] * tx
    e2 = (eps * eps)[:, None, None]
    Dg = 0.5 * W * (np.sqrt(vx * vx + vy * vy + e2) @ _WG)
    return np.where(closed, Dc, Dg).sum(-1)


def _gauss_terms(el, ax, ay, b, e2):
    """The same eleven sums on the 6-point Gauss rule of each link (the nearly translating branch),
    as ``_coulomb_links._link_terms``'s loop: (P, NL) each."""
    c, t, _, _, W, L = el
    cx, cy, tx, ty = c[..., 0], c[..., 1], t[..., 0], t[..., 1]
    nx, ny = -ty, tx
    s = 0.5 * L[..., None] * _XG
    wq = 0.5 * W[..., None] * _WG
    px = cx[..., None] + s * tx[..., None]
    py = cy[..., None] + s * ty[..., None]
    vx = ax[..., None] + s * b[..., None] * nx[..., None]
    vy = ay[..., None] + s * b[..., None] * ny[..., None]
    v2 = vx * vx + vy * vy
    r2 = v2 + e2[..., None]
    rr = np.sqrt(r2)
    inv = 1.0 / rr
    fx = wq * vx * inv
    fy = wq * vy * inv
    cc = wq * inv * inv * inv
    hxx = cc * (r2 - vx * vx)
    hxy = -cc * vx * vy
    hyy = cc * (r2 - vy * vy)
    return ((wq * rr).sum(-1), fx.sum(-1), fy.sum(-1), (px * fy - py * fx).sum(-1),
            hxx.sum(-1), hxy.sum(-1), (-hxx * py + hxy * px).sum(-1), hyy.sum(-1),
            (-hxy * py + hyy * px).sum(-1),
            (py * py * hxx - 2.0 * px * py * hxy + px * px * hyy).sum(-1),
            (wq * v2 / r2).sum(-1))


def link_terms(el, xi, eps):
    """Dissipation (P,), gradient (P, 3), Hessian (P, 3, 3) and ``sum |F|`` scale (P,) at xi.

    ``el = (c, t, uc, da, W, L)``: link centres, unit tangents, centre shape velocities (P, NL, 2),
    link shape rates and loads (P, NL), lengths (NL,), all in the mean frame. The per-link formulas
    are those of ``_coulomb_links._link_terms``, term by term.
    """
    c, t, uc, da, W, L = el
    ax, ay, b, x, beta, X2, closed = _frame(el, xi, eps)
    cx, cy, tx, ty = c[..., 0], c[..., 1], t[..., 0], t[..., 1]
    nx, ny = -ty, tx
    e2 = (eps * eps)[:, None]
    wl = W / L
    with np.errstate(divide="ignore", invalid="ignore"):
        bs, bL, y0, y1, r0, r1 = _link_ends(b, beta, X2, closed, L)
        dA = _dasinh(y0, r0, y1, r1, X2)
        dr = r1 - r0
        irr = 1.0 / (r0 * r1)
        iq0 = r1 * irr
        iq1 = r0 * irr
        dyr = y1 * iq1 - y0 * iq0
        dir_ = iq1 - iq0
        dyxr = y1 * r1 - y0 * r0
        ib = 1.0 / bs
        ib2 = ib * ib
        D = wl * ib * 0.5 * (dyxr + X2 * dA)
        It = x * ib * dA
        In = ib * dr
        Is = ib2 * (0.5 * (dyxr - X2 * dA) - beta * dr)
        Fx = wl * (It * tx + In * nx)
        Fy = wl * (It * ty + In * ny)
        tau = cx * Fy - cy * Fx + wl * Is
        mtt = ib * (dA - (x * x / X2) * dyr)
        mtn = ib * x * dir_
        mnn = ib * dyr
        m1t = -x * ib2 * (dA - dyr + beta * dir_)
        m1n = -ib2 * (X2 * dir_ + beta * dyr)
        m2n = ib2 * ib * (X2 * (dA - dyr) + 2.0 * beta * X2 * dir_ + beta * beta * dyr)
        X = np.sqrt(X2)
        fab = np.where(e2 > _FAB_CUT * X2,
                       wl * (L - e2 / X * ib * np.arctan2(bL * X, X2 + y0 * y1)), W)
        bxx = wl * (tx * tx * mtt + 2.0 * tx * nx * mtn + nx * nx * mnn)
        bxy = wl * (tx * ty * mtt + (tx * ny + ty * nx) * mtn + nx * ny * mnn)
        byy = wl * (ty * ty * mtt + 2.0 * ty * ny * mtn + ny * ny * mnn)
        v1x = wl * (tx * m1t + nx * m1n)
        v1y = wl * (ty * m1t + ny * m1n)
        h02 = -bxx * cy + bxy * cx + v1x
        h12 = -bxy * cy + byy * cx + v1y
        h22 = (cy * cy * bxx - 2.0 * cx * cy * bxy + cx * cx * byy
               + 2.0 * (cx * v1y - cy * v1x) + wl * m2n)
    closed_terms = (D, Fx, Fy, tau, bxx, bxy, h02, byy, h12, h22, fab)
    gauss_terms = _gauss_terms(el, ax, ay, b, e2)
    tot = [np.where(closed, a, g).sum(-1) for a, g in zip(closed_terms, gauss_terms)]
    grad = np.stack(tot[1:4], -1)
    h00, h01, h02, h11, h12, h22 = tot[4:10]
    H = np.stack([np.stack([h00, h01, h02], -1), np.stack([h01, h11, h12], -1),
                  np.stack([h02, h12, h22], -1)], -2)
    return tot[0], grad, H, tot[10]


def _rel(grad, fab, length):
    """The relative residual of :func:`omegaturn.quasistatic.relative_residual`."""
    return np.sqrt(grad[:, 0] ** 2 + grad[:, 1] ** 2 + (grad[:, 2] / length) ** 2) / (fab + 1e-300)


def _solve_sym3(H, rhs):
    """Solve H x = rhs for (P, 3, 3) symmetric positive-definite H with the kernel's diagonal guard."""
    guard = 1e-13 * np.max(np.abs(np.diagonal(H, axis1=-2, axis2=-1)), -1) + 1e-300
    return np.linalg.solve(H + guard[:, None, None] * np.eye(3), rhs[..., None])[..., 0]


def _newton_direction(el, live, g, H):
    """The live problems' indices, their elements, Newton steps ``-H^-1 g`` and slopes ``g . step``."""
    idx = np.flatnonzero(live)
    sub = tuple(a[idx] for a in el[:5]) + (el[5],)
    step = _solve_sym3(H[idx], -g[idx])
    return idx, sub, step, np.einsum("pi,pi->p", g[idx], step)


def _newton(el, xi, eps, rtol, iters, length):
    """Newton + Armijo (as ``_coulomb_links._newton``) on every problem at once; xi updated in place.

    A problem stops when its residual reaches ``rtol`` or a step fails (no descent direction, or no
    Armijo step in 60 halvings). Returns the terms at the final xi: (D, grad, H, fab, residual)."""
    D0, g, H, fab = link_terms(el, xi, eps)
    res = _rel(g, fab, length)
    live = res > rtol
    for _ in range(iters):
        if not live.any():
            break
        idx, sub, step, slope = _newton_direction(el, live, g, H)
        descent = slope < 0.0
        alpha = np.ones(idx.size)
        ok = np.zeros(idx.size, bool)
        x0 = xi[idx]
        D1 = dissipation(sub, x0 + step, eps[idx])
        for _ls in range(60):
            ok |= descent & (D1 <= D0[idx] + 1e-4 * alpha * slope + 1e-15 * np.abs(D0[idx]))
            todo = descent & ~ok
            if not todo.any():
                break
            alpha = np.where(todo, 0.5 * alpha, alpha)
            D1 = np.where(todo, dissipation(sub, x0 + alpha[:, None] * step, eps[idx]), D1)
        new = x0 + alpha[:, None] * step
        Dn, gn, Hn, fn = link_terms(sub, new, eps[idx])
        rn = _rel(gn, fn, length[idx])
        j = idx[ok]
        xi[j], D0[j], g[j], H[j], fab[j], res[j] = new[ok], Dn[ok], gn[ok], Hn[ok], fn[ok], rn[ok]
        live[idx[~ok]] = False
        live[j] = rn[ok] > rtol
    return D0, g, H, fab, res


def _polish(el, xi, eps, length, terms):
    """Full Newton steps past the tolerance, as the compiled kernel's polish: while the residual is
    above ``POLISH_FLOOR``, a full step is kept when it passes Armijo and lowers the residual (at
    most ``POLISH`` steps). Returns the final residuals."""
    D0, g, H, fab, res = terms
    live = res > POLISH_FLOOR
    for _ in range(POLISH):
        if not live.any():
            break
        idx, sub, step, slope = _newton_direction(el, live, g, H)
        new = xi[idx] + step
        Dn, gn, Hn, fn = link_terms(sub, new, eps[idx])
        rn = _rel(gn, fn, length[idx])
        ok = ((slope < 0.0) & (Dn <= D0[idx] + 1e-4 * slope + 1e-15 * np.abs(D0[idx]))
              & (rn < res[idx]))
        j = idx[ok]
        xi[j], D0[j], g[j], H[j], res[j] = new[ok], Dn[ok], gn[ok], Hn[ok], rn[ok]
        live[idx[~ok]] = False
        live[j] = rn[ok] > POLISH_FLOOR
    return res


def link_elements_numpy(theta, dtheta, robot: Robot, link_length, masses, gravity, support):
    """Per-link elements in the mean frame (as ``_coulomb_links.link_elements``): c, t, uc (P, NL, 2),
    da, W (P, NL) for P = prod(leading) * T problems."""
    kin = chain_kinematics(theta, robot, dtheta)
    com, ang, dcom, dang = mean_frame(kin, robot)
    NL = robot.n_joints + 1
    fl = link_length / robot.lengths  # the caller's length scaling (a power of two, exact)
    ca, sa = np.cos(ang)[..., None], np.sin(ang)[..., None]
    rx, ry = kin.centre[..., 0] - com[..., None, 0], kin.centre[..., 1] - com[..., None, 1]
    ux, uy = kin.centre_rate[..., 0] - dcom[..., None, 0], kin.centre_rate[..., 1] - dcom[..., None, 1]
    qx, qy = ca * rx + sa * ry, -sa * rx + ca * ry
    dg = dang[..., None]
    c = np.stack([qx, qy], -1) * fl[:, None]
    t = np.stack([np.cos(kin.angle - ang[..., None]), np.sin(kin.angle - ang[..., None])], -1)
    uc = np.stack([ca * ux + sa * uy + dg * qy, -sa * ux + ca * uy - dg * qx], -1) * fl[:, None]
    da = kin.angle_rate - dg
    W = np.broadcast_to(masses * gravity, da.shape) * (1.0 if support is None else support)
    return (c.reshape(-1, NL, 2), t.reshape(-1, NL, 2), uc.reshape(-1, NL, 2), da.reshape(-1, NL),
            np.ascontiguousarray(W, dtype=float).reshape(-1, NL), np.asarray(link_length, float))


def _scales(el):
    """Speed and length scale of each problem (as ``_kernel_common.speed_length``), and j2."""
    c, _, uc, da, W, L = el
    j2 = L * L / 12.0
    wsum = W.sum(-1) + 1e-300
    speed = np.sqrt((W * (uc[..., 0] ** 2 + uc[..., 1] ** 2 + da ** 2 * j2)).sum(-1) / wsum)
    length = np.maximum(np.sqrt((W * (c[..., 0] ** 2 + c[..., 1] ** 2 + j2)).sum(-1) / wsum), 1e-12)
    return speed, length, j2


def _viscous(el, j2):
    """The isotropic viscous solution of every problem (as ``_kernel_common.viscous_start``)."""
    c, _, uc, da, W, _ = el
    cx, cy = c[..., 0], c[..., 1]
    a00 = W.sum(-1)
    a02 = -(W * cy).sum(-1)
    a12 = (W * cx).sum(-1)
    a22 = (W * (cx * cx + cy * cy + j2)).sum(-1)
    z = np.zeros_like(a00)
    A = np.stack([np.stack([a00, z, a02], -1), np.stack([z, a00, a12], -1),
                  np.stack([a02, a12, a22], -1)], -2)
    rhs = -np.stack([(W * uc[..., 0]).sum(-1), (W * uc[..., 1]).sum(-1),
                     (W * (cx * uc[..., 1] - cy * uc[..., 0] + da * j2)).sum(-1)], -1)
    return _solve_sym3(A, rhs)


def cycle_links_numpy(theta, dtheta, robot: Robot, *, link_length, masses, gravity, support,
                      stages, tol, max_iter, polish=True):
    """Mean-frame body velocities from joint angles: the contract of
    ``_coulomb_links.cycle_coulomb_exact`` (lengths and masses already scaled by the caller).

    Returns xi (..., T, 3) per unit phase and the relative residual (..., T)."""
    lead = np.shape(theta)[:-1]
    el = link_elements_numpy(theta, dtheta, robot, np.asarray(link_length, float),
                             np.asarray(masses, float), float(gravity), support)
    speed, length, j2 = _scales(el)
    P = speed.shape[0]
    xi = np.zeros((P, 3))
    res = np.zeros(P)
    moving = speed > 1e-14 * length
    if moving.any():
        sub = tuple(a[moving] for a in el[:5]) + (el[5],)
        sp, ln = speed[moving], length[moving]
        x = _viscous(sub, j2)
        eps_st, rtol_st, iters_st = schedule_of(stages, tol, max_iter)
        for e, rt, it in zip(eps_st, rtol_st, iters_st):
            terms = _newton(sub, x, e * sp, rt, it, ln)
        r = _polish(sub, x, eps_st[-1] * sp, ln, terms) if polish else terms[-1]
        xi[moving], res[moving] = x, r
    return xi.reshape(lead + (3,)), res.reshape(lead)
