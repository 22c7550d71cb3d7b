"""The body as elements: quadrature points of the links in the body frame, their shape
velocities, tangents and normal loads (the input of every force law, see ``media/base.py``)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._validate import InputError
from ..robot import Robot, chain_kinematics, mean_frame
from .settings import GRAVITY

__all__ = ["BodyElements", "body_elements"]


@dataclass(frozen=True)
class BodyElements:
    """Quadrature points of the body in the body frame.

    Parameters
    ----------
    p : ndarray, shape (..., T, P, 2)
        Positions (m).
    u : ndarray, shape (..., T, P, 2)
        Velocities due to shape change (m per unit phase).
    t : ndarray, shape (..., T, P, 2)
        Unit forward tangent of each element's link.
    w : ndarray, shape (..., T, P)
        Normal load of each element (N).
    frame_angle : ndarray, shape (..., T)
        Orientation of the body frame in the shape frame (rad).
    frame_origin : ndarray, shape (..., T, 2)
        Origin of the body frame in the shape frame (m).
    mean_angle : ndarray, shape (..., T)
        Mass-weighted mean link orientation in the body frame (rad).
    """

    p: np.ndarray
    u: np.ndarray
    t: np.ndarray
    w: np.ndarray
    frame_angle: np.ndarray
    frame_origin: np.ndarray
    mean_angle: np.ndarray


def body_elements(theta, dtheta, robot: Robot, *, n_quad: int, support=None, frame: str = "mean",
                  gravity: float = GRAVITY, kin=None) -> BodyElements:
    """Quadrature points, their shape velocities, tangents and loads in the chosen body frame.

    Parameters
    ----------
    theta, dtheta : (..., T, N) joint angles (rad) and their phase derivatives (rad/rad).
    robot : Robot
    n_quad : int
        Gauss-Legendre points per link.
    support : (..., T, N+1) or None
        Fraction of each link's weight on the ground (1 everywhere when None).
    frame : {"mean", "head"}
    gravity : float
        Gravitational acceleration (m/s^2).
    kin : ChainKinematics, optional
        The chain kinematics of ``theta`` with rates ``dtheta`` when the caller already has them.
    """
    if kin is None and frame in ("mean", "head") and _use_kernel(np.shape(theta)):
        return _compiled(theta, dtheta, robot, n_quad, support, frame, gravity)
    return _numpy(theta, dtheta, robot, n_quad, support, frame, gravity, kin)


#: Shapes from which :func:`body_elements` loads numba for its kernel when no kernel has loaded it
#: yet (importing numba costs about 0.3 s; a short simulation's 64 shapes take about 2 ms in numpy,
#: 4096 about 0.13 s, so the command line's quick jobs stay without numba).
KERNEL_MIN_SHAPES = 4096


def _use_kernel(shape) -> bool:
    """The compiled kernel once numba is loaded anyway, or for a batch worth loading it."""
    import sys
    if "numba" not in sys.modules and int(np.prod(shape[:-1])) < KERNEL_MIN_SHAPES:
        return False
    from .._compiled import HAVE_NUMBA
    return HAVE_NUMBA


@functools.lru_cache(maxsize=16)
def gauss_legendre(n: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (read-only; computed once per ``n``)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = w.flags.writeable = False
    return x, w


def _compiled(theta, dtheta, robot, n_quad, support, frame, gravity):
    """:func:`body_elements` by the compiled kernel (:mod:`._elements_kernel`)."""
    from . import _elements_kernel
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != robot.n_joints:
        raise InputError(f"theta: last axis has {theta.shape[-1]} joints, robot has {robot.n_joints}")
    dtheta = np.asarray(dtheta, dtype=float)
    if dtheta.shape != theta.shape:
        raise InputError(f"dtheta: shape {dtheta.shape} differs from theta's {theta.shape}")
    x, wq = gauss_legendre(n_quad)
    p, u, t, w, fa, fo, ma = _elements_kernel.run(theta, dtheta, robot.lengths, robot.masses, x, wq, gravity,
                                                  frame == "head", support)
    return BodyElements(p, u, t, w, fa, fo, ma)


def _numpy(theta, dtheta, robot, n_quad, support, frame, gravity, kin):
    """:func:`body_elements` in numpy (no numba, or the caller's own kinematics)."""
    kin = chain_kinematics(theta, robot, dtheta) if kin is None else kin
    x, wq = gauss_legendre(n_quad)
    # (Lk, Q) offsets along each link (its own length), positive towards the head
    s = 0.5 * robot.lengths[:, None] * x[None, :]
    t = np.stack([np.cos(kin.angle), np.sin(kin.angle)], -1)  # (..., T, Lk, 2)
    n = np.stack([-t[..., 1], t[..., 0]], -1)
    p = kin.centre[..., :, None, :] + s[..., None] * t[..., :, None, :]  # (..., T, Lk, Q, 2)
    u = kin.centre_rate[..., :, None, :] + (s[..., None] * kin.angle_rate[..., :, None, None]) * n[..., :, None, :]
    load = robot.masses * gravity  # (Lk,)
    w = np.broadcast_to(load[:, None] * (0.5 * wq)[None, :], p.shape[:-1]).copy()
    if support is not None:
        support = np.asarray(support, dtype=float)
        w = w * support[..., :, None]
    tt = np.broadcast_to(t[..., :, None, :], p.shape)
    shp = p.shape[:-3] + (-1, 2)
    p, u, tt = p.reshape(shp), u.reshape(shp), tt.reshape(shp)
    w = w.reshape(shp[:-1])
    if frame == "head":
        zeros = np.zeros(theta.shape[:-1])
        com, mang, _, _ = mean_frame(kin, robot)
        return BodyElements(p, u, tt, w, zeros, np.zeros(zeros.shape + (2,)), mang)
    com, ang, dcom, dang = mean_frame(kin, robot)
    c, sn = np.cos(ang)[..., None], np.sin(ang)[..., None]

    def rot_back(v):  # R(-ang) v, written out: numpy's broadcast einsum was 26 s of a 147 s study
        return np.stack([c * v[..., 0] + sn * v[..., 1], -sn * v[..., 0] + c * v[..., 1]], -1)

    q = rot_back(p - com[..., None, :])
    # d/dtau [R(-a)(p - c)] = R(-a)(u - dc) - da J q,  J = [[0,-1],[1,0]]
    uq = rot_back(u - dcom[..., None, :])
    uq = uq - dang[..., None, None] * np.stack([-q[..., 1], q[..., 0]], -1)
    tq = rot_back(tt)
    return BodyElements(q, uq, tq, w, ang, com, np.zeros_like(ang))
