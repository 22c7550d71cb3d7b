"""Compiled (numba) assembly of the implicit gradient's ``dR/dp`` (:mod:`.gradient`).

:func:`omegaturn.quasistatic.gradient._implicit_gradient` has the law's forces, velocity Jacobian
and smoothing derivative at the solution, and the elements' derivatives along each parameter
direction; the chain rule through each element's force is then a sum over (P, T, E) that numpy
built from about thirty temporaries of that size. This kernel sums it in one pass (one granular
gradient at 32 steps, six parameters: 1.9 ms against 2.55 ms with the numpy assembly, measured on
2026-12-24; the law's forces and the shifted geometry take the rest). The formulas are the docstring's of
:func:`~omegaturn.quasistatic.gradient.implicit_rotation_and_gradient_later`, in the same order,
and ``tests/test_gradient.py`` checks the gradient against differences of the simulator.
"""

from __future__ import annotations

from ._kernel_common import njit

__all__ = ["wrench_derivatives"]


@njit
def wrench_derivatives(xs, p, u, t, F, dFdv, dF_dlog, dp, du, dt, speed, still, w, dR):  # pragma: no cover - compiled
    """Fill ``dR`` (P, T, 3) with ``dR_k/dp`` at fixed ``xi``.

    xs (T, 3) body velocity (scaled); p, u, t, F (T, E, 2) elements and forces; dFdv (T, E, 2, 2);
    dF_dlog (T, E, 2) the forces' derivative in the log of the smoothing speed; dp, du, dt
    (P, T, E, 2) the elements' derivatives; speed (T,) the speed scale; still (T,) steps without
    shape change (no derivative); w (T, E) the loads.
    """
    P, T, E = dp.shape[0], dp.shape[1], dp.shape[2]
    for k in range(P):
        for s in range(T):
            if still[s]:
                dR[k, s, 0] = dR[k, s, 1] = dR[k, s, 2] = 0.0
                continue
            wsum = 0.0
            acc = 0.0
            for e in range(E):
                wsum += w[s, e]
                acc += w[s, e] * (u[s, e, 0] * du[k, s, e, 0] + u[s, e, 1] * du[k, s, e, 1])
            if not wsum > 0.0:
                wsum = 1.0
            # d log(speed): speed = sqrt(sum w |u|^2 / sum w)
            dlog = acc / (wsum * speed[s]) / speed[s]
            om = xs[s, 2]
            r0 = r1 = r2 = 0.0
            for e in range(E):
                # the tangent's angle: dphi = (J t) . dt
                dphi = -t[s, e, 1] * dt[k, s, e, 0] + t[s, e, 0] * dt[k, s, e, 1]
                vx = xs[s, 0] - om * p[s, e, 1] + u[s, e, 0]
                vy = xs[s, 1] + om * p[s, e, 0] + u[s, e, 1]
                dvx = om * (-dp[k, s, e, 1]) + du[k, s, e, 0] - dphi * (-vy)
                dvy = om * dp[k, s, e, 0] + du[k, s, e, 1] - dphi * vx
                fx, fy = F[s, e, 0], F[s, e, 1]
                dfx = dFdv[s, e, 0, 0] * dvx + dFdv[s, e, 0, 1] * dvy + dphi * (-fy) + dF_dlog[s, e, 0] * dlog
                dfy = dFdv[s, e, 1, 0] * dvx + dFdv[s, e, 1, 1] * dvy + dphi * fx + dF_dlog[s, e, 1] * dlog
                r0 += dfx
                r1 += dfy
                r2 += (dp[k, s, e, 0] * fy - dp[k, s, e, 1] * fx) + (p[s, e, 0] * dfy - p[s, e, 1] * dfx)
            dR[k, s, 0] = r0
            dR[k, s, 1] = r1
            dR[k, s, 2] = r2
