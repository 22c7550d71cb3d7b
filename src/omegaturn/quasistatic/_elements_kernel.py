"""Compiled (numba) twin of :func:`omegaturn.quasistatic.elements.body_elements`.

The numpy version builds about twenty temporaries of shape (..., T, E, 2) per call; the implicit
gradient asks it for 2P shifted copies of every gait (12 for the two-wave family), and in a
granular search that was 12 of 34 CPU seconds (``benchmarks/bench_optimize.py timing --medium
granular``, profiled). This kernel walks each shape once: the chain kinematics and mean frame of
:func:`._kernel_common.chain_mean_frame`, then every quadrature point rotated into the body frame.
Same formulas in the same order, so the numbers agree with the numpy version to rounding
(``tests/test_quasistatic.py`` checks 1e-13 m on random shapes, both frames, unequal links,
partial support). The compiled isotropic-Coulomb point solver (:mod:`._coulomb_points`) takes its
elements from here too.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernel_common import chain_mean_frame, chain_workspace, njit

__all__ = ["elements_kernel"]


@njit
def elements_kernel(th, dth, L, masses, xq, wq, gravity, head, p, u, t, w, frame_angle, frame_origin, mean_angle):
    """Fill the element arrays of ``S`` shapes in place.

    Parameters (all float64, C-contiguous)
    ----------
    th, dth : (S, N) joint angles and phase rates; L, masses : (N+1,) link lengths and masses;
    xq, wq : (Q,) Gauss-Legendre nodes and weights on [-1, 1]; gravity : float; head : bool (head
    frame instead of the mean frame). Outputs: p, u, t (S, (N+1) Q, 2); w (S, (N+1) Q);
    frame_angle, mean_angle (S,); frame_origin (S, 2).
    """
    S, N = th.shape
    Q = xq.shape[0]
    mtot, a, da, cx, cy, dcx, dcy, cos_a, sin_a = chain_workspace(masses)
    for k in range(S):
        comx, comy, dcomx, dcomy, ang, dang = chain_mean_frame(th[k], dth[k], L, masses, mtot, a, da, cx, cy,
                                                               dcx, dcy, cos_a, sin_a)
        if head:
            c, sn = 1.0, 0.0
            ox = oy = dox = doy = dw = 0.0
            frame_angle[k] = 0.0
            frame_origin[k, 0] = 0.0
            frame_origin[k, 1] = 0.0
            mean_angle[k] = ang
        else:
            c, sn = math.cos(ang), math.sin(ang)
            ox, oy, dox, doy, dw = comx, comy, dcomx, dcomy, dang
            frame_angle[k] = ang
            frame_origin[k, 0] = comx
            frame_origin[k, 1] = comy
            mean_angle[k] = 0.0
        for i in range(N + 1):
            ct, st = cos_a[i], sin_a[i]
            # the link's tangent in the body frame: R(-ang) t
            tx = c * ct + sn * st
            ty = -sn * ct + c * st
            load = masses[i] * gravity
            for q in range(Q):
                e = i * Q + q
                s = 0.5 * L[i] * xq[q]
                # position and shape velocity in the shape frame (n = (-st, ct))
                px = cx[i] + s * ct
                py = cy[i] + s * st
                sr = s * da[i]
                ux = dcx[i] + sr * (-st)
                uy = dcy[i] + sr * ct
                qx = c * (px - ox) + sn * (py - oy)
                qy = -sn * (px - ox) + c * (py - oy)
                # d/dtau [R(-a)(p - c)] = R(-a)(u - dc) - da J q
                vx = ux - dox
                vy = uy - doy
                p[k, e, 0] = qx
                p[k, e, 1] = qy
                u[k, e, 0] = (c * vx + sn * vy) - dw * (-qy)
                u[k, e, 1] = (-sn * vx + c * vy) - dw * qx
                t[k, e, 0] = tx
                t[k, e, 1] = ty
                w[k, e] = load * (0.5 * wq[q])


def run(theta, dtheta, lengths, masses, xq, wq, gravity, head, support=None):
    """Allocate and fill the arrays for ``theta``, ``dtheta`` of shape (..., T, N); returns
    ``(p, u, t, w, frame_angle, frame_origin, mean_angle)`` in the batch shape (..., T). ``support``
    (..., T, N+1) or None: the fraction of each link's load on the ground."""
    batch = theta.shape[:-1]
    N = theta.shape[-1]
    th = np.ascontiguousarray(theta, dtype=float).reshape(-1, N)
    dth = np.ascontiguousarray(np.broadcast_to(dtheta, theta.shape), dtype=float).reshape(-1, N)
    S, E = th.shape[0], (N + 1) * xq.shape[0]
    p, u, t = np.empty((S, E, 2)), np.empty((S, E, 2)), np.empty((S, E, 2))
    w = np.empty((S, E))
    fa, fo, ma = np.empty(S), np.empty((S, 2)), np.empty(S)
    elements_kernel(th, dth, np.ascontiguousarray(lengths, dtype=float), np.ascontiguousarray(masses, dtype=float),
                    xq, wq, float(gravity), bool(head), p, u, t, w, fa, fo, ma)
    w = w.reshape(batch + (E,))
    if support is not None:
        NL, Q = N + 1, xq.shape[0]
        w = (w.reshape(batch + (NL, Q)) * np.asarray(support, dtype=float)[..., :, None]).reshape(w.shape)
    return (p.reshape(batch + (E, 2)), u.reshape(batch + (E, 2)), t.reshape(batch + (E, 2)), w,
            fa.reshape(batch), fo.reshape(batch + (2,)), ma.reshape(batch))
