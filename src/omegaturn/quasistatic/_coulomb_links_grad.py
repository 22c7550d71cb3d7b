"""Compiled derivatives of the closed-form link friction along shape directions (for :mod:`.gradient`).

The force and torque of the links, ``g = dD/dxi``, as in :func:`._coulomb_links._link_terms`
(closed forms, and the same ``KAPPA`` switch-over to the ``N_GAUSS``-point rule), differentiated
two ways, both exact to rounding:

* forward mode (:mod:`._coulomb_links_fwd`, the default): each step's values once and the tangents
  of the P directions alongside, in real arithmetic, every branch chosen on the values as the
  kernel chooses it;
* the complex step (:func:`_derivatives`): the integrals written once more for complex arguments;
  every function is analytic (``cmath`` sqrt, log, cos, sin) and every branch is chosen on real
  parts, so ``Im g(q + i h dq) / h`` is the exact directional derivative (no truncation error).
  P complex evaluations, about 2.5 times forward mode's time; kept as the cross-check
  (``tests/test_gradient.py``: they agree to 5e-15 of the largest derivative).

The mean-frame link elements are those of ``_coulomb_links._link_elements_mean_frame`` (same chain
recursion), and the smoothing speed is the kernel's ``eps_stages[-1] * speed(q)``, differentiated
with them."""

from __future__ import annotations

import cmath

import numpy as np

from ._coulomb_links import KAPPA, N_GAUSS
from ._coulomb_links_fwd import derivatives_forward
from ._kernel_common import njit

__all__ = ["direction_derivatives"]

_XG, _WG = np.polynomial.legendre.leggauss(N_GAUSS)


@njit
def _dasinh_c(y0, r0, y1, r1, X2):
    """asinh(y1/X) - asinh(y0/X) as ``_coulomb_links._dasinh``, branches on the real parts."""
    p0 = y0.real >= 0.0
    p1 = y1.real >= 0.0
    q0 = (y0 if p0 else -y0) + r0
    q1 = (y1 if p1 else -y1) + r1
    n1 = q1 if p1 else X2
    d1 = 1.0 + 0j if p1 else q1
    n0 = q0 if p0 else X2
    d0 = 1.0 + 0j if p0 else q0
    return cmath.log((n1 * d0) / (d1 * n0))


@njit
def _link_force_c(cx, cy, tx, ty, ucx, ucy, da, W, L, xi0, xi1, xi2, eps):
    """One link's (F_x, F_y, torque) = dD/dxi, complex arguments (see the module docstring)."""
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
    if bL.real * bL.real >= KAPPA * KAPPA * (X2.real + beta.real * beta.real):
        hb = 0.5 * bL
        y0 = beta - hb
        y1 = beta + hb
        r0 = cmath.sqrt(X2 + y0 * y0)
        r1 = cmath.sqrt(X2 + y1 * y1)
        dA = _dasinh_c(y0, r0, y1, r1, X2)
        dr = r1 - r0
        dyxr = y1 * r1 - y0 * r0
        ib = 1.0 / b
        It = x * ib * dA
        In = ib * dr
        Is = ib * ib * (0.5 * (dyxr - X2 * dA) - beta * dr)
        Fx = wl * (It * tx + In * nx)
        Fy = wl * (It * ty + In * ny)
        return Fx, Fy, cx * Fy - cy * Fx + wl * Is
    g0 = 0j
    g1 = 0j
    g2 = 0j
    for q in range(_XG.shape[0]):
        s = 0.5 * L * _XG[q]
        wq = 0.5 * W * _WG[q]
        px = cx + s * tx
        py = cy + s * ty
        vx = ax + s * b * nx
        vy = ay + s * b * ny
        inv = wq / cmath.sqrt(vx * vx + vy * vy + e2)
        g0 += vx * inv
        g1 += vy * inv
        g2 += (px * vy - py * vx) * inv
    return g0, g1, g2


@njit
def _derivatives(theta, dtheta, thJ, dthJ, L, masses, gravity, xi, eps_rel, step, out, speed_out):
    T, N = theta.shape
    P = thJ.shape[0]
    NL = N + 1
    mtot = 0.0
    for i in range(NL):
        mtot += masses[i]
    a = np.empty(NL, dtype=np.complex128)
    dal = np.empty(NL, dtype=np.complex128)
    cx = np.empty(NL, dtype=np.complex128)
    cy = np.empty(NL, dtype=np.complex128)
    dcx = np.empty(NL, dtype=np.complex128)
    dcy = np.empty(NL, dtype=np.complex128)
    ca = np.empty(NL, dtype=np.complex128)
    sa = np.empty(NL, dtype=np.complex128)
    j2 = L * L / 12.0
    for d in range(P):
        for k in range(T):
            # the shape along direction d
            a[0] = 0j
            dal[0] = 0j
            for i in range(N):
                a[i + 1] = a[i] + (theta[k, i] + 1j * step * thJ[d, k, i])
                dal[i + 1] = dal[i] + (dtheta[k, i] + 1j * step * dthJ[d, k, i])
            fx = 0.5 * L + 0j
            fy = 0j
            dfx = 0j
            dfy = 0j
            for i in range(NL):
                ct = cmath.cos(a[i])
                st = cmath.sin(a[i])
                ca[i] = ct
                sa[i] = st
                cx[i] = fx - 0.5 * L * ct
                cy[i] = fy - 0.5 * L * st
                dcx[i] = dfx + 0.5 * L * st * dal[i]
                dcy[i] = dfy - 0.5 * L * ct * dal[i]
                fx -= L * ct
                fy -= L * st
                dfx += L * st * dal[i]
                dfy -= L * ct * dal[i]
            comx = comy = dcomx = dcomy = ang = dang = 0j
            for i in range(NL):
                wi = masses[i] / mtot
                comx += wi * cx[i]
                comy += wi * cy[i]
                dcomx += wi * dcx[i]
                dcomy += wi * dcy[i]
                ang += wi * a[i]
                dang += wi * dal[i]
            c0 = cmath.cos(ang)
            s0 = cmath.sin(ang)
            # speed scale (first pass) and the elements
            wsum = 0.0
            s2 = 0j
            for i in range(NL):
                rx = cx[i] - comx
                ry = cy[i] - comy
                ux = dcx[i] - dcomx
                uy = dcy[i] - dcomy
                qx = c0 * rx + s0 * ry
                qy = -s0 * rx + c0 * ry
                ucx = c0 * ux + s0 * uy + dang * qy
                ucy = -s0 * ux + c0 * uy - dang * qx
                dai = dal[i] - dang
                w = masses[i] * gravity
                wsum += w
                s2 += w * (ucx * ucx + ucy * ucy + dai * dai * j2)
            speed = cmath.sqrt(s2 / (wsum + 1e-300))
            eps = eps_rel * speed
            if d == 0:
                speed_out[k] = speed.real
            l2 = 0.0
            for i in range(NL):
                rx = (cx[i] - comx).real
                ry = (cy[i] - comy).real
                l2 += masses[i] * gravity * (rx * rx + ry * ry + j2)
            if speed.real <= 1e-14 * max(np.sqrt(l2 / (wsum + 1e-300)), 1e-12):
                out[d, k, 0] = 0.0  # the kernel's still step (xi = 0): no derivative
                out[d, k, 1] = 0.0
                out[d, k, 2] = 0.0
                continue
            x0 = xi[k, 0] + 0j
            x1 = xi[k, 1] + 0j
            x2 = xi[k, 2] + 0j
            g0 = g1 = g2 = 0j
            for i in range(NL):
                rx = cx[i] - comx
                ry = cy[i] - comy
                ux = dcx[i] - dcomx
                uy = dcy[i] - dcomy
                qx = c0 * rx + s0 * ry
                qy = -s0 * rx + c0 * ry
                tx = c0 * ca[i] + s0 * sa[i]
                ty = -s0 * ca[i] + c0 * sa[i]
                ucx = c0 * ux + s0 * uy + dang * qy
                ucy = -s0 * ux + c0 * uy - dang * qx
                r = _link_force_c(qx, qy, tx, ty, ucx, ucy, dal[i] - dang, masses[i] * gravity, L,
                                  x0, x1, x2, eps)
                g0 += r[0]
                g1 += r[1]
                g2 += r[2]
            out[d, k, 0] = g0.imag / step
            out[d, k, 1] = g1.imag / step
            out[d, k, 2] = g2.imag / step


def direction_derivatives(theta, dtheta, theta_jac, dtheta_jac, *, link_length, masses, gravity, xi,
                          eps_rel, step, method: str = "forward"):
    """Derivatives of the links' force and torque ``g`` (T, 3) of one cycle along P shape
    directions (the Hessian ``dg/dxi`` comes in closed form from the solve, ``_coulomb_links.solve_links(hessians=True)``).

    Parameters
    ----------
    theta, dtheta : (T, N) joint angles and phase rates; theta_jac, dtheta_jac : (P, T, N) the
        shape directions; link_length : float; masses : (N+1,); gravity : float;
    xi : (T, 3) body velocities (solution); eps_rel : final relative smoothing speed; step : the
        complex step (``method="complex"`` only).
    method : {"forward", "complex"}
        Forward-mode differentiation (each step's values once, the P directions' tangents
        alongside) or the complex step (P complex evaluations); both exact to rounding.

    Returns
    -------
    dg : (P, T, 3): ``dg/dp_j``; speed : (T,) the kernel's speed scale of each step.
    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    P = theta_jac.shape[0]
    out = np.empty((P,) + theta.shape[:1] + (3,))
    speed = np.empty(theta.shape[0])
    args = (theta, np.ascontiguousarray(dtheta, dtype=np.float64),
            np.ascontiguousarray(theta_jac, dtype=np.float64),
            np.ascontiguousarray(dtheta_jac, dtype=np.float64), float(link_length),
            np.ascontiguousarray(masses, dtype=np.float64), float(gravity),
            np.ascontiguousarray(xi, dtype=np.float64), float(eps_rel))
    if method == "forward":
        derivatives_forward(*args, out, speed)
    elif method == "complex":
        _derivatives(*args, float(step), out, speed)
    else:
        raise ValueError(f"method: expected 'forward' or 'complex', got {method!r}")
    return out, speed
