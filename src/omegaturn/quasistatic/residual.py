"""The force and torque balance of one time step: element velocities, the wrench, its Jacobian,
the problem's scales and THE relative residual used by every solver path.

For body velocity ``xi = (v_x, v_y, omega)`` an element at ``p`` with shape velocity ``u`` moves at
``v = G(p) xi + u``, ``G(p) xi = (v_x - omega p_y, v_y + omega p_x)``; the wrench about the body
origin is ``R = sum_j (F_j, p_j x F_j)``. A time step counts as converged when

    rel = |(R_x, R_y, R_z / length)| / sum_j |F_j|  <=  tol,

with ``length`` the load-weighted RMS distance of the elements from the origin (so the torque is
compared in force units). The ratio is dimensionless; :mod:`.scaling` keeps both of its terms away
from under- and overflow. The compiled kernels evaluate the same formula (``_kernel_common.rel``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["element_velocities", "wrench", "wrench_jacobian", "relative_residual", "force_sum",
           "problem_scales",
           "solve3", "viscous_start"]


def element_velocities(xi, p, u):
    """Element velocities ``v_j = G(p_j) xi + u_j`` in the body frame.

    Parameters
    ----------
    xi : ndarray, shape (..., 3)
        Body velocities ``(v_x, v_y, omega)`` per unit phase.
    p : ndarray, shape (..., P, 2)
        Element positions in the body frame (m).
    u : ndarray, shape (..., P, 2)
        Element velocities from the shape change (m per unit phase).

    Returns
    -------
    ndarray, shape (..., P, 2)
        Element velocities (m per unit phase).
    """
    vx = xi[..., None, 0] - xi[..., None, 2] * p[..., 1] + u[..., 0]
    vy = xi[..., None, 1] + xi[..., None, 2] * p[..., 0] + u[..., 1]
    return np.stack([vx, vy], -1)


def wrench(F, p):
    """Sum of forces and torques about the body origin.

    Parameters
    ----------
    F : ndarray, shape (..., P, 2)
        Element forces (N).
    p : ndarray, shape (..., P, 2)
        Element positions (m).

    Returns
    -------
    ndarray, shape (..., 3)
        ``(sum F_x, sum F_y, sum p x F)`` (N, N, N m).
    """
    fx = F[..., 0].sum(-1)
    fy = F[..., 1].sum(-1)
    tz = (p[..., 0] * F[..., 1] - p[..., 1] * F[..., 0]).sum(-1)
    return np.stack([fx, fy, tz], -1)


def wrench_jacobian(dF, p):
    """d(wrench)/d(xi) = sum_j G_j^T dF_j G_j, with G = [[1,0,-py],[0,1,px]].

    Parameters
    ----------
    dF : ndarray, shape (..., P, 2, 2)
        The force law's Jacobian dF/dv at each element.
    p : ndarray, shape (..., P, 2)
        Element positions (m).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The wrench's Jacobian.
    """
    px, py = p[..., 0], p[..., 1]
    a, b, c, d = dF[..., 0, 0], dF[..., 0, 1], dF[..., 1, 0], dF[..., 1, 1]
    g00, g01, g02 = a, b, -a * py + b * px
    g10, g11, g12 = c, d, -c * py + d * px
    J = np.empty(p.shape[:-2] + (3, 3))
    J[..., 0, 0] = g00.sum(-1)
    J[..., 0, 1] = g01.sum(-1)
    J[..., 0, 2] = g02.sum(-1)
    J[..., 1, 0] = g10.sum(-1)
    J[..., 1, 1] = g11.sum(-1)
    J[..., 1, 2] = g12.sum(-1)
    J[..., 2, 0] = (px * g10 - py * g00).sum(-1)
    J[..., 2, 1] = (px * g11 - py * g01).sum(-1)
    J[..., 2, 2] = (px * g12 - py * g02).sum(-1)
    return J


def relative_residual(R, F_abs, length):
    """THE relative residual ``|(R_x, R_y, R_z / length)| / sum |F|``, (...,).

    Parameters
    ----------
    R : ndarray, shape (..., 3)
        Wrench (N, N, N m).
    F_abs : ndarray, shape (...,)
        Sum of the element force magnitudes (:func:`force_sum`).
    length : ndarray, shape (...,)
        Length scale of each problem (same unit as the positions).

    Returns
    -------
    ndarray, shape (...,)
        The relative residual (dimensionless).
    """
    return np.sqrt(R[..., 0] ** 2 + R[..., 1] ** 2 + (R[..., 2] / length) ** 2) / (F_abs + 1e-300)


def force_sum(F):
    """Sum of the element force magnitudes ``sum_j |F_j|``.

    Parameters
    ----------
    F : ndarray, shape (..., P, 2)
        Element forces (N).

    Returns
    -------
    ndarray, shape (...,)
        The sum (N).
    """
    return np.sqrt(F[..., 0] * F[..., 0] + F[..., 1] * F[..., 1]).sum(-1)  # np.sum over the pair was 4x slower


def problem_scales(p, u, w):
    """Characteristic speed (per unit phase) and length of each problem, each (...,).

    Load-weighted RMS of the element speeds ``|u|`` and distances ``|p|``. The compiled kernels
    compute the same numbers per link.

    Parameters
    ----------
    p : ndarray, shape (..., P, 2)
        Element positions (m).
    u : ndarray, shape (..., P, 2)
        Element velocities from the shape change (m per unit phase).
    w : ndarray, shape (..., P)
        Element loads (N).

    Returns
    -------
    speed, length : ndarray, shape (...,)
        Speed (m per unit phase) and length (m) scales.
    """
    wsum = w.sum(-1)
    wsum = np.where(wsum > 0, wsum, 1.0)  # no absolute guard: loads may be tiny (law-scaled)
    speed = np.sqrt((w * (u[..., 0] * u[..., 0] + u[..., 1] * u[..., 1])).sum(-1) / wsum)
    length = np.sqrt((w * (p[..., 0] * p[..., 0] + p[..., 1] * p[..., 1])).sum(-1) / wsum)
    return speed, np.maximum(length, 1e-12)


def solve3(A, b):
    """Batched 3x3 solve ``A x = b`` with a tiny Tikhonov guard.

    Parameters
    ----------
    A : ndarray, shape (..., 3, 3)
        Matrices.
    b : ndarray, shape (..., 3)
        Right-hand sides.

    Returns
    -------
    ndarray, shape (..., 3)
        Solutions.
    """
    scale = np.abs(A).max(axis=(-1, -2), keepdims=True) + 1e-300
    A = A + 1e-13 * scale * np.eye(3)
    return np.linalg.solve(A, b[..., None])[..., 0]


def viscous_start(p, u, w):
    """Isotropic viscous solution (exact linear solve), (..., 3): the start of every iteration.

    Minimizes ``sum_j w_j |G(p_j) xi + u_j|^2``. The compiled kernels' ``viscous_start`` solves
    the same system.

    Parameters
    ----------
    p : ndarray, shape (..., P, 2)
        Element positions (m).
    u : ndarray, shape (..., P, 2)
        Element velocities from the shape change (m per unit phase).
    w : ndarray, shape (..., P)
        Element loads (N).

    Returns
    -------
    ndarray, shape (..., 3)
        Body velocity ``xi`` per unit phase.
    """
    px, py = p[..., 0], p[..., 1]
    A = np.empty(w.shape[:-1] + (3, 3))
    A[..., 0, 0] = w.sum(-1)
    A[..., 0, 1] = 0.0
    A[..., 0, 2] = -(w * py).sum(-1)
    A[..., 1, 1] = w.sum(-1)
    A[..., 1, 2] = (w * px).sum(-1)
    A[..., 2, 2] = (w * (px * px + py * py)).sum(-1)
    A[..., 1, 0] = 0.0
    A[..., 2, 0] = A[..., 0, 2]
    A[..., 2, 1] = A[..., 1, 2]
    ux, uy = u[..., 0], u[..., 1]
    b = -np.stack([(w * ux).sum(-1), (w * uy).sum(-1), (w * (px * uy - py * ux)).sum(-1)], -1)
    return solve3(A, b)
