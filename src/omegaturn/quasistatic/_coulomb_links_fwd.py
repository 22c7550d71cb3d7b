"""Compiled forward-mode derivatives of the closed-form link friction (for :mod:`._coulomb_links_grad`).

What its numbers mean: :func:`derivatives_forward` fills ``out`` (P, T, 3) with the derivatives of
the links' force and torque ``g = dD/dxi`` (:func:`._coulomb_links._link_terms`' closed forms and
``N_GAUSS``-point rule, switched at ``KAPPA`` as there) along P shape directions at each of T
steps, at fixed body velocities ``xi`` and the final smoothing speed ``eps_rel * speed(q)``
(differentiated with the shape): the values once per step and link, then each direction's
tangents (linear in the direction's input tangents), every branch chosen on the values as the
kernel chooses it. The complex step of :mod:`._coulomb_links_grad` gives the same numbers to
rounding (``tests/test_gradient.py``: 5e-15 of the largest derivative) in about 2.5 times the time.
"""

from __future__ import annotations

import numpy as np

from ._coulomb_links import KAPPA, N_GAUSS
from ._kernel_common import njit

__all__ = ["derivatives_forward"]

_XG, _WG = np.polynomial.legendre.leggauss(N_GAUSS)


@njit
def _force_tangents(cx, cy, tx, ty, ucx, ucy, da, W, L, xi0, xi1, xi2, eps,
                    cx_t, cy_t, tx_t, ty_t, ucx_t, ucy_t, da_t, eps_t, g_t):
    """One link's (F_x, F_y, torque) = dD/dxi differentiated along P directions at once (forward
    mode: the values once, then each direction's tangents, ``*_t`` (P,)); adds them to ``g_t`` (P, 3).
    The same closed forms and branches as ``_coulomb_links_grad._link_force_c`` (real arithmetic)."""
    P = g_t.shape[0]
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
        r0 = np.sqrt(X2 + y0 * y0)
        r1 = np.sqrt(X2 + y1 * y1)
        p0 = y0 >= 0.0
        p1 = y1 >= 0.0
        q0 = (y0 if p0 else -y0) + r0
        q1 = (y1 if p1 else -y1) + r1
        n1 = q1 if p1 else X2
        d1 = 1.0 if p1 else q1
        n0 = q0 if p0 else X2
        d0 = 1.0 if p0 else q0
        dA = np.log((n1 * d0) / (d1 * n0))
        dr = r1 - r0
        dyxr = y1 * r1 - y0 * r0
        ib = 1.0 / b
        It = x * ib * dA
        In = ib * dr
        S = 0.5 * (dyxr - X2 * dA) - beta * dr
        Fx = wl * (It * tx + In * nx)
        Fy = wl * (It * ty + In * ny)
        for d in range(P):
            ax_t = -xi2 * cy_t[d] + ucx_t[d]
            ay_t = xi2 * cx_t[d] + ucy_t[d]
            b_t = da_t[d]
            nx_t = -ty_t[d]
            ny_t = tx_t[d]
            x_t = ax_t * tx + ax * tx_t[d] + ay_t * ty + ay * ty_t[d]
            beta_t = ax_t * nx + ax * nx_t + ay_t * ny + ay * ny_t
            X2_t = 2.0 * x * x_t + 2.0 * eps * eps_t[d]
            hb_t = 0.5 * b_t * L
            y0_t = beta_t - hb_t
            y1_t = beta_t + hb_t
            r0_t = (0.5 * X2_t + y0 * y0_t) / r0
            r1_t = (0.5 * X2_t + y1 * y1_t) / r1
            q0_t = (y0_t if p0 else -y0_t) + r0_t
            q1_t = (y1_t if p1 else -y1_t) + r1_t
            dA_t = ((q1_t / n1 if p1 else X2_t / n1) + (0.0 if p0 else q0_t / d0)
                    - (0.0 if p1 else q1_t / d1) - (q0_t / n0 if p0 else X2_t / n0))
            dr_t = r1_t - r0_t
            dyxr_t = y1_t * r1 + y1 * r1_t - y0_t * r0 - y0 * r0_t
            ib_t = -ib * ib * b_t
            It_t = (x_t * ib + x * ib_t) * dA + x * ib * dA_t
            In_t = ib_t * dr + ib * dr_t
            S_t = 0.5 * (dyxr_t - X2_t * dA - X2 * dA_t) - beta_t * dr - beta * dr_t
            Is_t = 2.0 * ib * ib_t * S + ib * ib * S_t
            Fx_t = wl * (It_t * tx + It * tx_t[d] + In_t * nx + In * nx_t)
            Fy_t = wl * (It_t * ty + It * ty_t[d] + In_t * ny + In * ny_t)
            g_t[d, 0] += Fx_t
            g_t[d, 1] += Fy_t
            g_t[d, 2] += cx_t[d] * Fy + cx * Fy_t - cy_t[d] * Fx - cy * Fx_t + wl * Is_t
        return
    for q in range(_XG.shape[0]):
        s = 0.5 * L * _XG[q]
        wq = 0.5 * W * _WG[q]
        px = cx + s * tx
        py = cy + s * ty
        vx = ax + s * b * nx
        vy = ay + s * b * ny
        m2 = vx * vx + vy * vy + e2
        inv = wq / np.sqrt(m2)
        tq = px * vy - py * vx
        for d in range(P):
            ax_t = -xi2 * cy_t[d] + ucx_t[d]
            ay_t = xi2 * cx_t[d] + ucy_t[d]
            px_t = cx_t[d] + s * tx_t[d]
            py_t = cy_t[d] + s * ty_t[d]
            vx_t = ax_t + s * (da_t[d] * nx - b * ty_t[d])
            vy_t = ay_t + s * (da_t[d] * ny + b * tx_t[d])
            inv_t = -inv * (vx * vx_t + vy * vy_t + eps * eps_t[d]) / m2
            g_t[d, 0] += vx_t * inv + vx * inv_t
            g_t[d, 1] += vy_t * inv + vy * inv_t
            g_t[d, 2] += (px_t * vy + px * vy_t - py_t * vx - py * vx_t) * inv + tq * inv_t


@njit
def derivatives_forward(theta, dtheta, thJ, dthJ, L, masses, gravity, xi, eps_rel, out, speed_out):
    """The numbers of ``_coulomb_links_grad._derivatives`` by forward-mode differentiation: each step's values once
    and the P directions' tangents alongside (``*_t`` (NL, P) or (P,)), in real arithmetic."""
    T, N = theta.shape
    P = thJ.shape[0]
    NL = N + 1
    mtot = 0.0
    for i in range(NL):
        mtot += masses[i]
    a = np.empty(NL)
    dal = np.empty(NL)
    cx = np.empty(NL)
    cy = np.empty(NL)
    dcx = np.empty(NL)
    dcy = np.empty(NL)
    ca = np.empty(NL)
    sa = np.empty(NL)
    a_t = np.empty((NL, P))
    dal_t = np.empty((NL, P))
    cx_t = np.empty((NL, P))
    cy_t = np.empty((NL, P))
    dcx_t = np.empty((NL, P))
    dcy_t = np.empty((NL, P))
    ca_t = np.empty((NL, P))
    sa_t = np.empty((NL, P))
    v = np.empty((8, P))  # running sums' and the frame's tangents
    ft = np.empty((NL, 7, P))  # each link's tangents in the frame: qx, qy, ucx, ucy, dai, tx, ty
    g_t = np.empty((P, 3))
    j2 = L * L / 12.0
    for k in range(T):
        a[0] = 0.0
        dal[0] = 0.0
        for d in range(P):
            a_t[0, d] = 0.0
            dal_t[0, d] = 0.0
        for i in range(N):
            a[i + 1] = a[i] + theta[k, i]
            dal[i + 1] = dal[i] + dtheta[k, i]
            for d in range(P):
                a_t[i + 1, d] = a_t[i, d] + thJ[d, k, i]
                dal_t[i + 1, d] = dal_t[i, d] + dthJ[d, k, i]
        fx = 0.5 * L
        fy = 0.0
        dfx = 0.0
        dfy = 0.0
        for d in range(P):  # v[0:4]: fx, fy, dfx, dfy
            v[0, d] = 0.0
            v[1, d] = 0.0
            v[2, d] = 0.0
            v[3, d] = 0.0
        for i in range(NL):
            ct = np.cos(a[i])
            st = np.sin(a[i])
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
            for d in range(P):
                ct_t = -st * a_t[i, d]
                st_t = ct * a_t[i, d]
                ca_t[i, d] = ct_t
                sa_t[i, d] = st_t
                cx_t[i, d] = v[0, d] - 0.5 * L * ct_t
                cy_t[i, d] = v[1, d] - 0.5 * L * st_t
                dst = st_t * dal[i] + st * dal_t[i, d]
                dct = ct_t * dal[i] + ct * dal_t[i, d]
                dcx_t[i, d] = v[2, d] + 0.5 * L * dst
                dcy_t[i, d] = v[3, d] - 0.5 * L * dct
                v[0, d] -= L * ct_t
                v[1, d] -= L * st_t
                v[2, d] += L * dst
                v[3, d] -= L * dct
        comx = comy = dcomx = dcomy = ang = dang = 0.0
        for d in range(P):  # v[0:6]: comx, comy, dcomx, dcomy, ang, dang
            for r in range(6):
                v[r, d] = 0.0
        for i in range(NL):
            wi = masses[i] / mtot
            comx += wi * cx[i]
            comy += wi * cy[i]
            dcomx += wi * dcx[i]
            dcomy += wi * dcy[i]
            ang += wi * a[i]
            dang += wi * dal[i]
            for d in range(P):
                v[0, d] += wi * cx_t[i, d]
                v[1, d] += wi * cy_t[i, d]
                v[2, d] += wi * dcx_t[i, d]
                v[3, d] += wi * dcy_t[i, d]
                v[4, d] += wi * a_t[i, d]
                v[5, d] += wi * dal_t[i, d]
        c0 = np.cos(ang)
        s0 = np.sin(ang)
        wsum = 0.0
        s2 = 0.0
        l2 = 0.0
        for d in range(P):  # v[6]: s2's tangent
            v[6, d] = 0.0
        for i in range(NL):
            rx = cx[i] - comx
            ry = cy[i] - comy
            qx, qy, ucx, ucy, dai = _frame_link(rx, ry, dcx[i] - dcomx, dcy[i] - dcomy, c0, s0, dang, dal[i])
            w = masses[i] * gravity
            wsum += w
            s2 += w * (ucx * ucx + ucy * ucy + dai * dai * j2)
            l2 += w * (rx * rx + ry * ry + j2)
            ux = dcx[i] - dcomx
            uy = dcy[i] - dcomy
            for d in range(P):
                c0_t = -s0 * v[4, d]
                s0_t = c0 * v[4, d]
                rx_t = cx_t[i, d] - v[0, d]
                ry_t = cy_t[i, d] - v[1, d]
                ux_t = dcx_t[i, d] - v[2, d]
                uy_t = dcy_t[i, d] - v[3, d]
                qx_t = c0_t * rx + c0 * rx_t + s0_t * ry + s0 * ry_t
                qy_t = -s0_t * rx - s0 * rx_t + c0_t * ry + c0 * ry_t
                ucx_t = c0_t * ux + c0 * ux_t + s0_t * uy + s0 * uy_t + v[5, d] * qy + dang * qy_t
                ucy_t = -s0_t * ux - s0 * ux_t + c0_t * uy + c0 * uy_t - v[5, d] * qx - dang * qx_t
                dai_t = dal_t[i, d] - v[5, d]
                ft[i, 0, d] = qx_t
                ft[i, 1, d] = qy_t
                ft[i, 2, d] = ucx_t
                ft[i, 3, d] = ucy_t
                ft[i, 4, d] = dai_t
                ft[i, 5, d] = c0_t * ca[i] + c0 * ca_t[i, d] + s0_t * sa[i] + s0 * sa_t[i, d]
                ft[i, 6, d] = -s0_t * ca[i] - s0 * ca_t[i, d] + c0_t * sa[i] + c0 * sa_t[i, d]
                v[6, d] += 2.0 * w * (ucx * ucx_t + ucy * ucy_t + dai * dai_t * j2)
        speed = np.sqrt(s2 / (wsum + 1e-300))
        eps = eps_rel * speed
        speed_out[k] = speed
        if speed <= 1e-14 * max(np.sqrt(l2 / (wsum + 1e-300)), 1e-12):
            for d in range(P):
                out[d, k, 0] = 0.0  # the kernel's still step (xi = 0): no derivative
                out[d, k, 1] = 0.0
                out[d, k, 2] = 0.0
            continue
        for d in range(P):  # v[7]: eps's tangent
            v[7, d] = eps_rel * v[6, d] / (wsum + 1e-300) / (2.0 * speed)
            g_t[d, 0] = 0.0
            g_t[d, 1] = 0.0
            g_t[d, 2] = 0.0
        for i in range(NL):
            rx = cx[i] - comx
            ry = cy[i] - comy
            qx, qy, ucx, ucy, dai = _frame_link(rx, ry, dcx[i] - dcomx, dcy[i] - dcomy, c0, s0, dang, dal[i])
            tx = c0 * ca[i] + s0 * sa[i]
            ty = -s0 * ca[i] + c0 * sa[i]
            _force_tangents(qx, qy, tx, ty, ucx, ucy, dai, masses[i] * gravity, L, xi[k, 0], xi[k, 1],
                            xi[k, 2], eps, ft[i, 0], ft[i, 1], ft[i, 5], ft[i, 6], ft[i, 2], ft[i, 3],
                            ft[i, 4], v[7], g_t)
        for d in range(P):
            out[d, k, 0] = g_t[d, 0]
            out[d, k, 1] = g_t[d, 1]
            out[d, k, 2] = g_t[d, 2]


@njit
def _frame_link(rx, ry, ux, uy, c0, s0, dang, dal_i):
    """A link's centre, shape velocity and rate in the mean frame (as the kernel's elements); the
    tangents of these and of the link's tangent ``(tx, ty)`` are written out in ``_derivatives_fwd``."""
    qx = c0 * rx + s0 * ry
    qy = -s0 * rx + c0 * ry
    ucx = c0 * ux + s0 * uy + dang * qy
    ucy = -s0 * ux + c0 * uy - dang * qx
    return qx, qy, ucx, ucy, dal_i - dang
