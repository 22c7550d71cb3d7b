"""Compiled peg-clearance test of a primitive's swept links (numba; exact same math as the numpy
fallback in :mod:`.planner`)."""

from __future__ import annotations

from .._compiled import njit  # the package's one numba decorator


@njit
def links_clear(px, py, radii, a, b, pads, need):
    """True when every segment a[s]-b[s] keeps at least ``pads[s] + need`` from every circle (px, py, radii)."""
    for s in range(a.shape[0]):
        ax, ay = a[s, 0], a[s, 1]
        ex, ey = b[s, 0] - ax, b[s, 1] - ay
        ee = ex * ex + ey * ey
        for p in range(px.shape[0]):
            qx, qy = px[p] - ax, py[p] - ay
            t = (qx * ex + qy * ey) / ee if ee > 0 else 0.0
            t = min(1.0, max(0.0, t))
            dx, dy = qx - t * ex, qy - t * ey
            lim = radii[p] + need + pads[s]
            if dx * dx + dy * dy < lim * lim:
                return False
    return True
