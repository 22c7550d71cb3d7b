"""Compiled (numba) self-collision clearance: the same numbers as
:func:`omegaturn.robot.self_collision_clearance`, much faster.

Constraint checks at every phase of every candidate gait make the clearance the optimizer's hot
path (the numpy version tests all 36 link pairs of an 8-joint robot with 32 vertex-edge distances
each). This kernel computes the identical quantity (separating-axis penetration depth for
intersecting rectangles, smallest vertex-to-edge distance otherwise) pair by pair, and skips a pair
whose circumscribed circles are apart by more than the best clearance found so far: two rectangles
whose circumscribed circles (radius R) do not meet are separated by at least ``d - 2R``, so such a
pair cannot hold the minimum. Three things make the skip and the pair cheap without changing
the number: each shape starts with the previous shape's closest pair (phases come in order, so
the best clearance is known early and more pairs are skipped); a pair whose largest
separating-axis gap (a lower bound on the distance of two convex sets) is above the best by more
than rounding skips its 32 vertex-edge distances; and those distances are compared squared, with
one square root per pair (``sqrt`` is monotone, so the minimum is the same number). Each link has its own half length ``hl[i]`` and half width ``hw[i]``
(arrays (N+1,)); the uniform robot passes equal values. ``tests/test_geometry_feasibility.py`` checks equality with the
robot's function on random shapes, penetrating ones included.
"""

from __future__ import annotations

import math

import numpy as np

# the package's one numba decorator; link_lengths: a scalar or per-link values -> (N+1,)
from .._compiled import HAVE_NUMBA
from .._compiled import njit as _njit
from ..quasistatic._kernel_common import link_lengths

__all__ = ["HAVE_NUMBA", "min_clearance", "min_clearance_theta", "window_min_clearance_theta"]


@_njit
def closest_on_segment(px, py, ax, ay, bx, by):
    """Distance from (px, py) to the segment a-b, and the closest point (qx, qy) on it."""
    abx = bx - ax
    aby = by - ay
    den = abx * abx + aby * aby
    if den < 1e-300:
        den = 1e-300
    s = ((px - ax) * abx + (py - ay) * aby) / den
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    qx = ax + s * abx
    qy = ay + s * aby
    dx = px - qx
    dy = py - qy
    return math.sqrt(dx * dx + dy * dy), qx, qy


@_njit
def box_overlap(ta_x, ta_y, tb_x, tb_y, hla, hwa, hlb, hwb, dx, dy, ux, uy):
    """Smallest overlap of two rectangles (half lengths hl, half widths hw, unit tangents t, centre
    offset (dx, dy) from a to b) over the four separating axes t_a, n_a, t_b, n_b (n = left normal
    of t; written into the scratch arrays ux, uy). Positive: they penetrate by that much."""
    ux[0] = ta_x
    uy[0] = ta_y
    ux[1] = -ta_y
    uy[1] = ta_x
    ux[2] = tb_x
    uy[2] = tb_y
    ux[3] = -tb_y
    uy[3] = tb_x
    pen = np.inf
    for k in range(4):
        ra = hla * abs(ta_x * ux[k] + ta_y * uy[k]) + hwa * abs(-ta_y * ux[k] + ta_x * uy[k])
        rb = hlb * abs(tb_x * ux[k] + tb_y * uy[k]) + hwb * abs(-tb_y * ux[k] + tb_x * uy[k])
        ov = ra + rb - abs(dx * ux[k] + dy * uy[k])
        if ov < pen:
            pen = ov
    return pen


@_njit
def _pair_clearance(cix, ciy, cjx, cjy, hla, hwa, hlb, hwb, ta_x, ta_y, tb_x, tb_y, dx, dy, best,
                    sx, sy, cxA, cyA, cxB, cyB, ux, uy):
    """Clearance of links a and b (centres ``ci``, ``cj``, offset ``(dx, dy)`` from a to b, unit
    tangents ``ta``, ``tb``): minus the penetration depth when they intersect, else their distance;
    +inf when the pair cannot go below ``best`` (its largest separating-axis gap, a lower bound on
    the distance, is above ``best`` by more than rounding)."""
    pen = box_overlap(ta_x, ta_y, tb_x, tb_y, hla, hwa, hlb, hwb, dx, dy, ux, uy)
    if pen > 0.0:
        return -pen
    if -pen - 1e-9 * (hla + hwa + hlb + hwb) >= best:
        return np.inf
    for k in range(4):
        cxA[k] = cix + sx[k] * hla * ta_x + sy[k] * hwa * (-ta_y)
        cyA[k] = ciy + sx[k] * hla * ta_y + sy[k] * hwa * ta_x
        cxB[k] = cjx + sx[k] * hlb * tb_x + sy[k] * hwb * (-tb_y)
        cyB[k] = cjy + sx[k] * hlb * tb_y + sy[k] * hwb * tb_x
    # The smallest vertex-to-edge distance, as closest_on_segment computes each one, taken over the squared
    # distances with one square root at the end (sqrt is monotone: the same number); the projection
    # divided only where it is not clamped (num <= 0 gives s = 0 and num >= den s = 1 there too, up
    # to a signed zero that moves no point).
    c2 = np.inf
    for e in range(4):
        e1 = (e + 1) % 4
        bx = cxB[e1] - cxB[e]
        by = cyB[e1] - cyB[e]
        db = bx * bx + by * by
        if db < 1e-300:
            db = 1e-300
        ax = cxA[e1] - cxA[e]
        ay = cyA[e1] - cyA[e]
        da = ax * ax + ay * ay
        if da < 1e-300:
            da = 1e-300
        for k in range(4):
            s = (cxA[k] - cxB[e]) * bx + (cyA[k] - cyB[e]) * by  # vertex of a, edge of b
            s = 0.0 if s <= 0.0 else (1.0 if s >= db else s / db)  # clamped as closest_on_segment
            ex = cxA[k] - (cxB[e] + s * bx)
            ey = cyA[k] - (cyB[e] + s * by)
            v = ex * ex + ey * ey
            if v < c2:
                c2 = v
            s = (cxB[k] - cxA[e]) * ax + (cyB[k] - cyA[e]) * ay  # vertex of b, edge of a
            s = 0.0 if s <= 0.0 else (1.0 if s >= da else s / da)
            ex = cxB[k] - (cxA[e] + s * ax)
            ey = cyB[k] - (cyA[e] + s * ay)
            v = ex * ex + ey * ey
            if v < c2:
                c2 = v
    return math.sqrt(c2)


@_njit
def _shape_clearance(cen, ca, sa, hl, hw, R, prev, best, sx, sy, cxA, cyA, cxB, cyB, ux, uy):
    """``min(best, c)``, ``c`` the minimum clearance of one shape (link centres ``cen`` (NL, 2),
    tangents ``(ca, sa)``) over its non-adjacent pairs (``best = inf``: ``c`` itself; a finite
    ``best`` skips more pairs, and the result is ``c`` exactly where ``c < best``). The pair ``prev``
    (the previous shape's closest, (-1, -1): none) comes first, so that the circumscribed-circle
    test skips more pairs; ``prev`` is updated to the pair that set the result. The minimum of the
    same pair values, in another order: the same number."""
    NL = cen.shape[0]
    pi = prev[0]
    pj = prev[1]
    if pi >= 0:
        c = _pair_clearance(cen[pi, 0], cen[pi, 1], cen[pj, 0], cen[pj, 1], hl[pi], hw[pi], hl[pj], hw[pj],
                            ca[pi], sa[pi], ca[pj], sa[pj], cen[pj, 0] - cen[pi, 0], cen[pj, 1] - cen[pi, 1],
                            best, sx, sy, cxA, cyA, cxB, cyB, ux, uy)
        if c < best:
            best = c
    for i in range(NL):
        for j in range(i + 2, NL):
            if i == pi and j == pj:
                continue
            dx = cen[j, 0] - cen[i, 0]
            dy = cen[j, 1] - cen[i, 1]
            d2 = dx * dx + dy * dy
            # The circumscribed circles apart (d > R_i + R_j) by more than ``best``: skipped. Compared
            # squared, no square root, with a margin far above rounding so that no pair that could
            # go below ``best`` is skipped (a pair the original d - R2 >= best test skipped may be
            # measured: the minimum is the same).
            R2 = R[i] + R[j]
            m = R2 * (1.0 + 1e-9)
            if d2 >= m * m:
                lim = m + best
                if lim <= 0.0 or d2 >= lim * lim:
                    continue
            c = _pair_clearance(cen[i, 0], cen[i, 1], cen[j, 0], cen[j, 1], hl[i], hw[i], hl[j], hw[j],
                                ca[i], sa[i], ca[j], sa[j], dx, dy, best, sx, sy, cxA, cyA, cxB, cyB, ux, uy)
            if c < best:
                best = c
                prev[0] = i
                prev[1] = j
    return best


@_njit
def _kernel(angle, centre, hl, hw, out):
    M, NL = angle.shape
    R = np.empty(NL)
    for i in range(NL):
        R[i] = math.sqrt(hl[i] * hl[i] + hw[i] * hw[i])
    sx = np.array([1.0, -1.0, -1.0, 1.0])
    sy = np.array([1.0, 1.0, -1.0, -1.0])
    cxA = np.empty(4)
    cyA = np.empty(4)
    cxB = np.empty(4)
    cyB = np.empty(4)
    ux = np.empty(4)
    uy = np.empty(4)
    ca = np.empty(NL)
    sa = np.empty(NL)
    prev = np.full(2, -1, dtype=np.int64)
    for m in range(M):
        for i in range(NL):
            ca[i] = math.cos(angle[m, i])
            sa[i] = math.sin(angle[m, i])
        out[m] = _shape_clearance(centre[m], ca, sa, hl, hw, R, prev, np.inf, sx, sy, cxA, cyA, cxB, cyB, ux, uy)


@_njit
def _kernel_theta(theta, L, hl, hw, window, out, arg, above):
    """The chain kinematics (link angles and centres in the shape frame, as
    :func:`omegaturn.robot.chain_kinematics`), then :func:`_kernel`'s minimum, for each shape, the
    chain's cosines and sines reused (the same numbers: ``cos`` of the same link angle); L (N+1,).
    ``window`` > 1: the minimum ``out[w]`` of each run of ``window`` shapes and the first shape
    ``arg[w]`` that has it (numpy's ``argmin``), each shape started from the run's minimum so far
    (pairs that cannot go below it are skipped), and each run from ``above`` (inf: the exact
    minimum; finite: ``min(minimum, above)``, exact where the minimum is below ``above``, and a
    run whose minimum is not keeps ``above`` and its first shape)."""
    M, N = theta.shape
    NL = N + 1
    R = np.empty(NL)
    for i in range(NL):
        R[i] = math.sqrt(hl[i] * hl[i] + hw[i] * hw[i])
    sx = np.array([1.0, -1.0, -1.0, 1.0])
    sy = np.array([1.0, 1.0, -1.0, -1.0])
    cxA = np.empty(4)
    cyA = np.empty(4)
    cxB = np.empty(4)
    cyB = np.empty(4)
    ux = np.empty(4)
    uy = np.empty(4)
    ca = np.empty(NL)
    sa = np.empty(NL)
    cen = np.empty((NL, 2))
    prev = np.full(2, -1, dtype=np.int64)
    for m in range(M):
        a = 0.0
        fx = 0.5 * L[0]
        fy = 0.0
        for i in range(NL):
            if i > 0:
                a += theta[m, i - 1]
            ct = math.cos(a)
            st = math.sin(a)
            ca[i] = ct
            sa[i] = st
            cen[i, 0] = fx - 0.5 * L[i] * ct
            cen[i, 1] = fy - 0.5 * L[i] * st
            fx -= L[i] * ct
            fy -= L[i] * st
        if window == 1:
            out[m] = _shape_clearance(cen, ca, sa, hl, hw, R, prev, above, sx, sy, cxA, cyA, cxB, cyB, ux, uy)
            continue
        w = m // window
        if m % window == 0:
            out[w] = above
            arg[w] = m
        c = _shape_clearance(cen, ca, sa, hl, hw, R, prev, out[w], sx, sy, cxA, cyA, cxB, cyB, ux, uy)
        if c < out[w]:
            out[w] = c
            arg[w] = m


def min_clearance_theta(theta: np.ndarray, link_length, link_width) -> np.ndarray:
    """Minimum clearance (m) of the shapes ``theta`` (..., N) (rad): chain and pairs compiled.

    link_length, link_width : float or (N+1,) per-link values (m).
    """
    lead = theta.shape[:-1]
    N = theta.shape[-1]
    th = np.ascontiguousarray(theta, dtype=np.float64).reshape((-1, N))
    L = link_lengths(link_length, N + 1)
    W = link_lengths(link_width, N + 1)
    out = np.empty(th.shape[0])
    _kernel_theta(th, L, 0.5 * L, 0.5 * W, 1, out, np.empty(0, dtype=np.int64), np.inf)
    return out.reshape(lead)


def window_min_clearance_theta(theta: np.ndarray, window: int, link_length, link_width,
                               above: float = np.inf):
    """The minimum clearance (m) of each run of ``window`` consecutive shapes of ``theta`` (M, N)
    (M a multiple of ``window``) and the index of its first minimizing shape: the same numbers as
    ``c.reshape(-1, window).min(-1)`` and ``argmin`` of the shapes' clearances ``c``
    (:func:`min_clearance_theta`), faster (each shape is started from its run's minimum so far).

    link_length, link_width : float or (N+1,) per-link values (m).
    above : a finite value gives ``min(minimum, above)`` instead, and the run's first shape where
        the minimum is not below it: link pairs that cannot go below ``above`` are skipped from
        the first shape on (for constraints that only matter below a level).
    """
    th = np.ascontiguousarray(theta, dtype=np.float64)
    M, N = th.shape
    if window < 1 or M % window:
        raise ValueError(f"window: expected a divisor of the {M} shapes, got {window}")
    L = link_lengths(link_length, N + 1)
    out = np.empty(M // window)
    arg = np.empty(M // window, dtype=np.int64)
    if M:
        _kernel_theta(th, L, 0.5 * L, 0.5 * link_lengths(link_width, N + 1), window, out, arg, float(above))
    if window == 1:
        arg[:] = np.arange(M)
    return out, arg


def min_clearance(angle: np.ndarray, centre: np.ndarray, link_length, link_width) -> np.ndarray:
    """Minimum clearance (m) over non-adjacent link pairs.

    Parameters
    ----------
    angle : (..., N+1) link orientations (rad); centre : (..., N+1, 2) link centres (m).
    link_length, link_width : float or (N+1,) per-link values (m).

    Returns
    -------
    (...,) clearance, negative for penetration; +inf when the chain has no non-adjacent pair.
    """
    lead = angle.shape[:-1]
    NL = angle.shape[-1]
    a = np.ascontiguousarray(angle, dtype=np.float64).reshape((-1, NL))
    c = np.ascontiguousarray(centre, dtype=np.float64).reshape((-1, NL, 2))
    out = np.empty(a.shape[0])
    _kernel(a, c, 0.5 * link_lengths(link_length, NL), 0.5 * link_lengths(link_width, NL), out)
    return out.reshape(lead)
