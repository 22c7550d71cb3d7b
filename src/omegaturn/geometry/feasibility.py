"""Feasibility of shapes and gaits: the joint limit and self-collision (Experiment and Results,
"Amplitude Modulation"; Fig. 2, bottom row).

A shape is *feasible* when every joint is within the limit, ``|theta_i| <= theta_max`` (the paper's
amplitude modulation: "a configuration is infeasible if there is an i with |theta_i| > theta_max"),
and no two non-adjacent links overlap (links are rectangles of the link length and width, as in
:func:`omegaturn.robot.self_collision_clearance`). Margins are signed: the joint-limit margin
``theta_max - max_i |theta_i|`` (rad) and the clearance (m) are both >= 0 exactly when feasible.

A gait is feasible when every shape it passes through is: its margins are the minima over the
cycle. They are found on a uniform phase grid of ``n_phase`` samples and then refined around the
lowest local minima by two levels of zoom (17 samples over the two neighbouring intervals, then
over the two around the best of those) and a parabola through the last three: a smooth minimum is
then found to O((h / 64)**4) and a kinked one (where the closest link pair changes) to about its
slope times h / 128, ``h = 2 pi / n_phase``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_int
from ..gaits.base import phase_grid
from .._validate import InputError
from ..robot import Robot, joint_limit_margin, self_collision_clearance
from ._clearance_kernel import HAVE_NUMBA, min_clearance_theta, window_min_clearance_theta
from .shape_space import get_space, space_grid, sub_space_angles

__all__ = ["clearance", "window_clearance", "phase_margins", "refined_min", "zoom_minima", "GaitMargins", "gait_margins",
           "FeasibilityMap", "feasibility_map"]


def clearance(theta, robot: Robot) -> np.ndarray:
    """Self-collision clearance (m), (..., T), identical to
    :func:`omegaturn.robot.self_collision_clearance` (compiled when numba is present).

    Parameters
    ----------
    theta : ndarray, shape (..., T, N)
        Joint angles (rad).
    robot : Robot
        The robot (link length and width).
    """
    if not HAVE_NUMBA:  # pragma: no cover
        return self_collision_clearance(theta, robot)
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != robot.n_joints:
        raise InputError(f"theta: last axis has {theta.shape[-1]} joints, robot has {robot.n_joints}")
    return min_clearance_theta(theta, robot.lengths, robot.widths)


def window_clearance(theta, robot: Robot, window: int, above: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """The minimum of :func:`clearance` over each run of ``window`` consecutive shapes of ``theta``
    (T, N) (T a multiple of ``window``) and the index of the run's first minimizing shape, the same
    numbers as ``c.reshape(-1, window).min(-1)`` and ``argmin`` (compiled: each shape is started
    from its run's minimum so far, so most link pairs are skipped).

    Parameters
    ----------
    theta : ndarray, shape (T, N)
        Joint angles (rad).
    robot : Robot
        The robot (link lengths and widths).
    window : int
        Shapes per run, a divisor of T.
    above : float
        Where finite, ``min(minimum, above)`` (m) instead, and the run's first shape where the
        minimum is not below it; the link pairs that cannot go below it are not measured.

    Returns
    -------
    minimum : ndarray, shape (T // window,)
        Clearance (m).
    index : ndarray of int, shape (T // window,)
        Index into ``theta`` of the first shape of each run that has the minimum.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.ndim != 2 or theta.shape[-1] != robot.n_joints:
        raise InputError(f"theta: expected shape (T, {robot.n_joints}), got {theta.shape}")
    if not HAVE_NUMBA:  # pragma: no cover
        c = self_collision_clearance(theta, robot).reshape(-1, window)
        k = np.where(c.min(-1) < above, c.argmin(-1), 0)
        return np.minimum(c.min(-1), above), k + window * np.arange(len(k))
    return window_min_clearance_theta(theta, window, robot.lengths, robot.widths, above)


def phase_margins(theta, robot: Robot):
    """Joint-limit margin (rad) and clearance (m) at each instant: two arrays (..., T).

    Parameters
    ----------
    theta : ndarray, shape (..., T, N)
        Joint angles (rad).
    robot : Robot
        The robot.
    """
    theta = np.asarray(theta, dtype=float)
    return joint_limit_margin(theta, robot), clearance(theta, robot)


def refined_min(v, axis: int = -1) -> np.ndarray:
    """Minimum of periodic samples ``v`` along ``axis``, refined by a parabola at the lowest sample.

    The vertex of the parabola through the lowest sample and its two (periodic) neighbours gives
    the minimum of a smooth function to O(h**4); the result is never above the sampled minimum.

    Parameters
    ----------
    v : array_like
        Samples, uniformly spaced and periodic along ``axis``.
    axis : int
        The sample axis.

    Returns
    -------
    ndarray
        ``v``'s shape without ``axis``.

    Examples
    --------
    >>> import numpy as np
    >>> from omegaturn.geometry.feasibility import refined_min
    >>> tau = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    >>> bool(refined_min(np.cos(tau - 0.1)) < np.cos(tau - 0.1).min())   # below the samples
    True
    """
    v = np.moveaxis(np.asarray(v, dtype=float), axis, -1)
    k = np.argmin(v, axis=-1)[..., None]
    T = v.shape[-1]
    y0 = np.take_along_axis(v, k, -1)[..., 0]
    ym = np.take_along_axis(v, (k - 1) % T, -1)[..., 0]
    yp = np.take_along_axis(v, (k + 1) % T, -1)[..., 0]
    curv = ym - 2 * y0 + yp
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = y0 - (ym - yp) ** 2 / (8 * curv)
    vertex = np.where((curv > 0) & np.isfinite(vertex), vertex, y0)
    return np.minimum(y0, vertex)


def zoom_minima(f, v, tau, *, n_minima: int = 3, levels: int = 2, n: int = 17):
    """Refined local minima of the periodic function ``f`` (phases (K,) -> values (K,)) sampled as
    ``v`` at the uniform phases ``tau``: zoom ``levels`` times into each of the ``n_minima`` lowest
    local minima (``n`` samples over the two neighbouring intervals), then a parabola.

    Parameters
    ----------
    f : callable
        ``f(phases (K,)) -> values (K,)``.
    v : ndarray, shape (T,)
        Samples of ``f`` at ``tau``.
    tau : ndarray, shape (T,)
        Uniform phases (rad).
    n_minima : int
        How many of the lowest local minima are refined.
    levels : int
        Zoom levels.
    n : int
        Samples per zoom.

    Returns
    -------
    values, phases : ndarray, shape (M,)
        The refined minima, lowest first, and their phases (rad).
    """
    h = tau[1] - tau[0]
    loc = np.flatnonzero((v <= np.roll(v, 1)) & (v <= np.roll(v, -1)))
    loc = loc[np.argsort(v[loc], kind="stable")][:n_minima]
    vals, phases = [], []
    for k in loc:
        c, w = tau[k], h
        best, at = float(v[k]), float(tau[k])
        for _ in range(levels):
            t = c + w * np.linspace(-1, 1, n)
            y = f(t)
            j = int(np.argmin(y))
            if y[j] < best:
                best, at = float(y[j]), float(t[j])
            if 0 < j < n - 1:
                ym, y0, yp = y[j - 1], y[j], y[j + 1]
                curv = ym - 2 * y0 + yp
                if curv > 0 and y0 - (ym - yp) ** 2 / (8 * curv) < best:
                    best = float(y0 - (ym - yp) ** 2 / (8 * curv))
                    at = float(t[j] + 0.5 * (ym - yp) / curv * (t[1] - t[0]))
            c, w = t[j], 2 * w / (n - 1)
        vals.append(best)
        phases.append(np.mod(at, 2 * np.pi))
    order = np.argsort(vals, kind="stable")
    return np.asarray(vals)[order], np.asarray(phases)[order]


def _zoom_min(f, v, tau, **kw) -> float:
    vals, _ = zoom_minima(f, v, tau, **kw)
    return float(min(np.min(v), vals.min() if len(vals) else np.inf))


@dataclass(frozen=True)
class GaitMargins:
    """Constraint margins of gaits over the cycle (each array (B,) or a scalar for one gait).

    Parameters
    ----------
    joint_limit_margin : ndarray or float
        Min over the cycle of ``min_i (theta_max_i - |theta_i|)`` (rad).
    clearance : ndarray or float
        Minimum over the cycle of the self-collision clearance (m).
    max_abs_joint : ndarray or float
        Max over the cycle and the joints of ``|theta_i|`` (rad).
    n_phase : int
        Phase samples used.
    """

    joint_limit_margin: np.ndarray
    clearance: np.ndarray
    max_abs_joint: np.ndarray
    n_phase: int

    @property
    def feasible(self) -> np.ndarray:
        return (np.asarray(self.joint_limit_margin) >= 0) & (np.asarray(self.clearance) >= 0)

    def to_dict(self, index: int | None = None) -> dict:
        """Margins of one gait as JSON types, angles in degrees (``index`` for batched margins).

        Parameters
        ----------
        index : int or None
            Which gait of batched margins; None for unbatched margins.
        """
        def pick(a):
            a = np.asarray(a)
            return float(a if index is None else a[index])
        return {"joint_limit_margin_deg": float(np.degrees(pick(self.joint_limit_margin))),
                "self_collision_clearance_m": pick(self.clearance),
                "max_abs_joint_deg": float(np.degrees(pick(self.max_abs_joint))),
                "n_phase": int(self.n_phase)}


def gait_margins(gaits, robot: Robot, *, n_phase: int = 2048) -> GaitMargins:
    """Joint-limit margin and self-collision clearance of one gait or a list of gaits.

    Parameters
    ----------
    gaits : Gait or sequence of Gait
    robot : Robot
    n_phase : int
        Phase samples over the cycle before the refinement (>= 8; see the module docstring).
    """
    n_phase = check_int("n_phase", n_phase, 8, 10**6)
    tau = phase_grid(n_phase)
    single = not isinstance(gaits, (list, tuple))
    gl = [gaits] if single else list(gaits)
    theta = np.stack([g.angles(tau) for g in gl])  # (B, T, N)
    jm_s, cl_s = phase_margins(theta, robot)
    jm = np.empty(len(gl))
    cl = np.empty(len(gl))
    for b, g in enumerate(gl):
        jm[b] = _zoom_min(lambda t: joint_limit_margin(g.angles(t), robot), jm_s[b], tau)
        cl[b] = _zoom_min(lambda t: clearance(g.angles(t), robot), cl_s[b], tau)
    if robot.joint_limits is None:
        mx = robot.theta_max - jm
    else:  # per-joint limits: the margin no longer tells the largest angle
        mx = np.array([-_zoom_min(lambda t: -np.max(np.abs(g.angles(t)), axis=-1),
                                  -np.max(np.abs(theta[b]), axis=-1), tau) for b, g in enumerate(gl)])
    if single:
        return GaitMargins(float(jm[0]), float(cl[0]), float(mx[0]), n_phase)
    return GaitMargins(joint_limit_margin=jm, clearance=cl, max_abs_joint=mx, n_phase=n_phase)


@dataclass(frozen=True)
class FeasibilityMap:
    """Joint-limit and self-collision maps on a sub-shape space grid (Fig. 2, bottom row).

    Parameters
    ----------
    space : SubShapeSpace
        The sub-shape space.
    x1 : ndarray, shape (G1,)
        Grid coordinates along the first axis (rad).
    x2 : ndarray, shape (G2,)
        Grid coordinates along the second axis (rad).
    joint_margin : ndarray, shape (G1, G2)
        ``min_i (theta_max_i - |theta_i|)`` (rad).
    clearance : ndarray, shape (G1, G2)
        Self-collision clearance (m).
    """

    space: object
    x1: np.ndarray
    x2: np.ndarray
    joint_margin: np.ndarray
    clearance: np.ndarray

    @property
    def joint_ok(self) -> np.ndarray:
        """(G1, G2) True where every joint is within the limit."""
        return self.joint_margin >= 0

    @property
    def collision_free(self) -> np.ndarray:
        """(G1, G2) True where no two non-adjacent links overlap."""
        return self.clearance >= 0

    @property
    def feasible(self) -> np.ndarray:
        """(G1, G2) True where both hold."""
        return self.joint_ok & self.collision_free

    def to_npz_dict(self) -> dict:
        return {"x1": self.x1, "x2": self.x2, "joint_margin_rad": self.joint_margin,
                "clearance_m": self.clearance, "feasible": self.feasible}


def feasibility_map(space, gait, robot: Robot, *, grid: int = 64, x1=None, x2=None,
                    amplitude_range: float | None = None) -> FeasibilityMap:
    """Feasibility of every grid shape of a sub-shape space, given ``gait``'s other simple functions.

    Parameters
    ----------
    space : SubShapeSpace or str
    gait : TwoWave
    robot : Robot
    grid : int
        Grid points per axis when ``x1``/``x2`` are not given (see :func:`space_grid`).
    x1, x2 : (G1,), (G2,) arrays, optional
        Explicit grid coordinates (rad).
    amplitude_range : float, optional
        Half-width of an amplitude axis (rad); see :func:`space_grid`.
    """
    space = get_space(space)
    if x1 is None or x2 is None:
        g1, g2 = space_grid(space, robot, gait, grid, amplitude_range=amplitude_range)
        x1 = g1 if x1 is None else x1
        x2 = g2 if x2 is None else x2
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    theta, _ = sub_space_angles(space, gait, x1[:, None], x2[None, :])  # (G1, G2, N)
    jm, cl = phase_margins(theta, robot)
    return FeasibilityMap(space=space, x1=x1, x2=x2, joint_margin=jm, clearance=cl)
