"""Self-collision clearance of link rectangles in numpy (the arithmetic of
:func:`omegaturn.robot.self_collision_clearance`), with pruning of the pairs that cannot hold the
minimum.

Every quasi-static simulation checks the clearance between all non-adjacent links at every time
step (28 pairs of an 8-joint robot, 32 vertex-edge distances each); computed for every pair, this
was most of the time of :func:`omegaturn.quasistatic.simulate` and of a schedule's simulation. The
minimum over pairs needs only the pairs that could hold it. A pair's clearance is at least
``d - R_a - R_b`` where the circumscribed circles (radius ``R``) of its links are apart (``d``: the
distance of the link centres), and ``d / sqrt(2) - R_a - R_b`` otherwise (proof at
:func:`_lower_bound`); a pair whose bound exceeds the exact clearance of the most promising pair at
that time step is skipped (86 % of the pairs of the example omega turn). The pairs that are kept go
through the same elementwise operations as the full computation, so the minimum is the same number
to the last bit (``tests/test_robot.py``). Numpy only, so that a one-gait command does not load
numba for it (the compiled version, for the optimizer's constraint checks, is
:mod:`omegaturn.geometry._clearance_kernel`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["unit_vectors", "left_normals", "rectangle_corners", "pair_clearance", "min_clearance"]

_SIGNS = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float)


def unit_vectors(a):
    """(cos a, sin a), (..., 2): the unit vectors of the angles ``a`` (rad)."""
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def left_normals(a):
    """(-sin a, cos a), (..., 2): the unit vectors turned a quarter turn counter-clockwise."""
    return np.stack([-np.sin(a), np.cos(a)], axis=-1)


def rectangle_corners(angle, centre, hl, hw):
    """Corners (..., 4, 2) of rectangles (..., ) with half sizes ``hl``, ``hw`` (...,)."""
    t, n = unit_vectors(angle), left_normals(angle)
    return (centre[..., None, :] + _SIGNS[:, 0, None] * hl[..., None, None] * t[..., None, :]
            + _SIGNS[:, 1, None] * hw[..., None, None] * n[..., None, :])


def _point_segment_distance(p, a, b):
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    s = np.clip(np.sum((p - a) * ab, axis=-1) / denom, 0.0, 1.0)
    d = p - (a + s[..., None] * ab)
    return np.sqrt(np.sum(d * d, axis=-1))


def pair_clearance(aa, ca, ab, cb, hla, hwa, hlb, hwb):
    """Signed clearance (m) of rectangle pairs, elementwise over the leading axes.

    Parameters
    ----------
    aa, ab : ndarray, shape (...)
        Orientation (rad) of the first and the second rectangle of each pair.
    ca, cb : ndarray, shape (..., 2)
        Their centres (m).
    hla, hwa, hlb, hwb : ndarray, shape (...)
        Their half lengths and half widths (m), broadcast against ``aa``.

    Returns
    -------
    ndarray, shape (...)
        Smallest vertex-to-edge distance of separated pairs, minus the separating-axis
        penetration depth of intersecting ones.
    """
    A, B = rectangle_corners(aa, ca, hla, hwa), rectangle_corners(ab, cb, hlb, hwb)
    axes = np.stack([unit_vectors(aa), left_normals(aa), unit_vectors(ab), left_normals(ab)], axis=-2)  # (..., 4, 2)
    d = cb - ca

    def radius(axis_t, axis_n, u, hl, hw):
        return hl * np.abs(np.sum(axis_t * u, -1)) + hw * np.abs(np.sum(axis_n * u, -1))

    ta, na, tb, nb = unit_vectors(aa)[..., None, :], left_normals(aa)[..., None, :], unit_vectors(ab)[..., None, :], left_normals(ab)[..., None, :]
    overlap = (radius(ta, na, axes, hla[..., None], hwa[..., None]) + radius(tb, nb, axes, hlb[..., None], hwb[..., None])
               - np.abs(np.sum(d[..., None, :] * axes, -1)))
    penetration = overlap.min(axis=-1)  # > 0 means every axis overlaps: intersecting
    # Separated rectangles: exact distance is the smallest vertex-to-edge distance either way.
    dAB = _point_segment_distance(A[..., :, None, :], B[..., None, :, :], np.roll(B, -1, axis=-2)[..., None, :, :])
    dBA = _point_segment_distance(B[..., :, None, :], A[..., None, :, :], np.roll(A, -1, axis=-2)[..., None, :, :])
    dist = np.minimum(dAB.min(axis=(-1, -2)), dBA.min(axis=(-1, -2)))
    return np.where(penetration > 0, -penetration, dist)


def _lower_bound(centre, pairs, radius):
    """A lower bound (M, P) of each pair's clearance from the centre distance ``d`` alone.

    Each rectangle lies in its circumscribed circle (radius ``R``). Where ``d > R_a + R_b`` the
    circles, hence the rectangles, are apart, by at least ``d - R_a - R_b``. Otherwise the bound is
    ``d / sqrt(2) - R_a - R_b``, which also holds for intersecting rectangles: their penetration
    depth (the smallest overlap over the four axes ``u``) is at most ``R_a + R_b - max_u |d . u|``,
    and ``max_u |d . u| >= d / sqrt(2)`` over the two orthogonal axes of one rectangle.
    """
    dc = centre[:, pairs[:, 1], :] - centre[:, pairs[:, 0], :]
    d = np.sqrt(np.sum(dc * dc, axis=-1))
    reach = radius[pairs[:, 0]] + radius[pairs[:, 1]]
    return np.where(d > reach, d, d / np.sqrt(2.0)) - reach


def min_clearance(angle, centre, lengths, widths, pairs, *, per_pair=False):
    """The smallest :func:`pair_clearance` over ``pairs`` (or every pair's).

    Parameters
    ----------
    angle : ndarray, shape (..., L)
        Link orientations (rad).
    centre : ndarray, shape (..., L, 2)
        Link centres (m).
    lengths, widths : ndarray, shape (L,)
        Link sizes (m).
    pairs : ndarray of int, shape (P, 2)
        The link pairs to test (P >= 1).
    per_pair : bool
        If True every pair's clearance (..., P), computed for all pairs.

    Returns
    -------
    ndarray, shape (...) or (..., P)
    """
    hl, hw = lengths / 2, widths / 2
    i, j = pairs[:, 0], pairs[:, 1]
    if per_pair:
        return pair_clearance(angle[..., i], centre[..., i, :], angle[..., j], centre[..., j, :], hl[i], hw[i], hl[j], hw[j])
    shape = angle.shape[:-1]
    ang, cen = angle.reshape(-1, angle.shape[-1]), centre.reshape(-1, angle.shape[-1], 2)
    if len(ang) == 0:
        return np.full(shape, np.inf)
    radius = np.sqrt(hl * hl + hw * hw)
    lb = _lower_bound(cen, pairs, radius)  # (M, P)
    rows = np.arange(len(ang))

    def exact(r, p):
        a, b = i[p], j[p]
        return pair_clearance(ang[r, a], cen[r, a], ang[r, b], cen[r, b], hl[a], hw[a], hl[b], hw[b])

    best = exact(rows, np.argmin(lb, axis=1))  # one real clearance per step: the minimum is below it
    slack = 1e-9 * float(radius.max())  # rounding of the bound (1e-16 relative) by a wide margin
    r, p = np.nonzero(~(lb > best[:, None] + slack))  # NaN angles: kept, so a NaN comes out as before
    out = np.full(lb.shape, np.inf)
    out[r, p] = exact(r, p)
    return out.min(axis=1).reshape(shape)
