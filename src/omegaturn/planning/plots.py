"""The atlas figure: turning per cycle against the amplitude scale, both directions."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_atlas"]


def plot_atlas(atlas):
    """Turning per cycle (deg) against the knob for each curve, its mirror image (the other
    direction, dashed), and the swept area per cycle (BL^2). Returns the figure.

    Parameters
    ----------
    atlas : TurningAtlas
    """
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for kind, c in atlas.curves.items():
        a, r = np.array(c.scales), np.array(c.rotation_deg_per_cycle)
        (line,) = ax.plot(a, r, "o-", ms=3, label=f"{kind} turn")
        ax.plot(a, -r, "--", color=line.get_color(), alpha=0.6)
        bx.plot(a, c.swept_area_bl2, "o-", ms=3, color=line.get_color(), label=kind)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("amplitude scale a")
    ax.set_ylabel("turning per cycle (deg; mirrored gait dashed)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    bx.set_xlabel("amplitude scale a")
    bx.set_ylabel("area swept in one cycle (body lengths^2)")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_plan(plan, result, scene, robot, *, start=None, every: int = 1):
    """The planned path among the pegs: pegs, the simulated centre-of-mass path of the whole
    schedule (``result``, a ScheduleResult started at the origin; moved to ``start``), the body at
    each primitive's start, and the goal. Returns the figure."""
    import math

    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle
    L = robot.body_length_m
    x0, y0, h0 = plan.poses[0] if start is None else start
    c, s = math.cos(h0), math.sin(h0)

    def world(p):
        return np.stack([x0 + c * p[..., 0] - s * p[..., 1], y0 + s * p[..., 0] + c * p[..., 1]], -1)

    fig, ax = plt.subplots(figsize=(7, 7))
    com = world(result.com) / L
    lc = world(result.link_centre) / L
    for k, (px, py) in enumerate(scene.centres / L):
        ax.add_patch(Circle((px, py), scene.radii[k] / L, color="0.45"))
    ax.plot(com[:, 0], com[:, 1], "-", color="C0", lw=1.5, label="centre of mass (simulated schedule)")
    for k in range(0, len(result.s), max(1, len(result.s) // 60)):
        ax.plot(lc[k, :, 0], lc[k, :, 1], "-", color="C1", alpha=0.25, lw=1)
    P = plan.poses
    ax.plot(P[:, 0] / L, P[:, 1] / L, "o", color="C3", ms=4, label="primitive end poses (planned)")
    gx, gy, _ = plan.goal
    ax.plot([gx / L], [gy / L], "*", color="C2", ms=14, label="goal")
    pad = 0.8
    ax.set_xlim(min(com[:, 0].min(), gx / L) - pad, max(com[:, 0].max(), gx / L) + pad)
    ax.set_ylim(min(com[:, 1].min(), gy / L) - pad, max(com[:, 1].max(), gy / L) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (body lengths)")
    ax.set_ylabel("y (body lengths)")
    ax.set_title(f"{len(plan.primitives)} primitives, {plan.cycles:g} cycles")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def animate_plan(plan, result, scene, robot, path, *, fps: int = 15, max_frames: int = 100):
    """Top-view GIF (Pillow) of the simulated schedule of a plan among the pegs, written atomically."""
    import math
    from pathlib import Path

    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.patches import Circle

    from .._fsio import atomic_path
    from ..plots import draw_body, save_animation
    x0, y0, h0 = plan.poses[0]
    c, s = math.cos(h0), math.sin(h0)

    def world(p):
        return np.stack([x0 + c * p[..., 0] - s * p[..., 1], y0 + s * p[..., 0] + c * p[..., 1]], -1)

    com, lc, la = world(result.com), world(result.link_centre), result.link_angle + h0
    K = len(result.s)
    idx = np.linspace(0, K - 1, min(K, max_frames)).round().astype(int)
    pad = robot.body_length_m * 0.6
    gx, gy, _ = plan.goal
    lo = np.minimum(lc.reshape(-1, 2).min(0), [gx, gy]) - pad
    hi = np.maximum(lc.reshape(-1, 2).max(0), [gx, gy]) + pad
    near = np.all((scene.centres > lo) & (scene.centres < hi), axis=1)
    fig, ax = plt.subplots(figsize=(7, 7 * (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9) + 0.5))

    def frame(j):
        ax.clear()
        k = idx[j]
        for (px, py), r in zip(scene.centres[near], scene.radii[near]):
            ax.add_patch(Circle((px, py), r, color="0.45"))
        ax.plot(com[: k + 1, 0], com[: k + 1, 1], "-", color="C0", lw=1)
        ax.plot([gx], [gy], "*", color="C2", ms=12)
        draw_body(ax, la[k], lc[k], robot)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"cycle {result.s[k] / (2 * np.pi):.1f} of {result.s[-1] / (2 * np.pi):g}")
        return []

    anim = animation.FuncAnimation(fig, frame, frames=len(idx), blit=False)
    try:
        with atomic_path(Path(path), name="animation") as tmp:
            save_animation(anim, tmp, animation.PillowWriter(fps=fps))
    finally:
        plt.close(fig)
    return Path(path)
