"""Figures and animations of simulated trials (matplotlib; compute code never imports this module).

Everything is drawn from the recorded states (backbone points, obstacles), so no OpenGL is needed.
Files are written atomically (:mod:`omegaturn._fsio`): an interrupted or failed write leaves the
old file, or none, never half of one.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from .._fsio import atomic_path
from .._validate import InputError
from ..plots import _mpl, draw_body, savefig_tight

__all__ = ["draw_obstacles", "plot_trial", "animate_trial", "plot_amplitudes", "plot_compliance_study",
           "plot_terrain_comparison", "save_figure", "write_frames"]


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Save ``fig`` to ``path`` atomically (format from the suffix, PNG when there is none) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save (closed afterwards).
    path : str or pathlib.Path
        Output file; its suffix picks the format.
    dpi : int
        Resolution of raster formats (dots per inch).
    """
    plt = _mpl()
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        with atomic_path(path) as tmp:
            savefig_tight(fig, tmp, fmt=fmt, dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)


def write_frames(frames, path, *, fps: int = 20) -> Path:
    """Write RGB frames (an iterable of (H, W, 3) uint8 arrays) as a GIF, or as an MP4 when ``path``
    ends in ``.mp4`` (needs ``ffmpeg``), atomically. Frames are streamed, not held in memory.

    Parameters
    ----------
    frames : iterable of numpy.ndarray
        RGB frames, each of shape (H, W, 3), dtype uint8, all of one size.
    path : str or pathlib.Path
        Output file, ``.gif`` or ``.mp4``.
    fps : int
        Frames per second.
    """
    path = Path(path)
    it = iter(frames)
    if path.suffix.lower() == ".mp4":
        exe = shutil.which("ffmpeg")
        if exe is None:
            raise InputError(f"animate: writing {path.name} needs ffmpeg, which is not installed; "
                             "write a .gif instead")
        first = np.asarray(next(it), dtype=np.uint8)
        h, w = first.shape[:2]
        with atomic_path(path) as tmp:
            cmd = [exe, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
                   "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
                   "-f", "mp4", str(tmp)]
            with subprocess.Popen(cmd, stdin=subprocess.PIPE) as proc:
                for f in (first, *it):
                    proc.stdin.write(np.ascontiguousarray(f, dtype=np.uint8).tobytes())
                proc.stdin.close()
                if proc.wait() != 0:
                    raise InputError(f"animate: ffmpeg failed to write {path.name}")
        return path
    from PIL import Image
    first = Image.fromarray(np.asarray(next(it), dtype=np.uint8))
    with atomic_path(path) as tmp:
        first.save(tmp, format="GIF", save_all=True, append_images=(Image.fromarray(f) for f in it),
                   duration=int(1000 / fps), loop=0)
    return path


def draw_obstacles(ax, layout, *, color=None):
    """Pegs and rocks as discs (rocks shaded by the height of their top).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes in world metres (top view) to draw on.
    layout : Layout
        The environment's layout; its ``obstacles`` are drawn.
    color : color or None
        One colour for every obstacle; None: pegs dark grey, rocks grey by height.
    """
    from matplotlib.patches import Circle
    tops = [o.z_top_m for o in layout.obstacles] or [0.0]
    lo, hi = min(tops), max(tops)
    for o in layout.obstacles:
        if o.kind == "peg":
            c = color or "0.35"
        else:
            g = 0.75 - 0.4 * ((o.z_top_m - lo) / (hi - lo) if hi > lo else 0.5)
            c = color or (g, g, g * 0.95)
        ax.add_patch(Circle((o.x, o.y), o.radius_m, facecolor=c, edgecolor="k", lw=0.3, alpha=0.8))


def _view(ax, result, pad=None):
    """Square top view around the whole trial, with the axes labelled in metres."""
    pts = result.link_centre.reshape(-1, 2)
    pad = result.robot.link_length_m if pad is None else pad
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    span = max(hi - lo)
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _heading_arrows(ax, result, ticks, colors=("C1", "C3"), labels=("heading, start", "heading, end")):
    """The averaged main body axis as arrows at the given ticks, with legend entries."""
    bl = result.robot.body_length_m
    for k, col, lab in zip(ticks, colors, labels):
        h = result.heading[k]
        ax.annotate("", xy=result.com[k] + 0.35 * bl * np.array([np.cos(h), np.sin(h)]), xytext=result.com[k],
                    arrowprops=dict(arrowstyle="->", color=col, lw=1.8))
        ax.plot([], [], color=col, lw=1.8, label=lab)  # legend proxy for the arrow


def _trial_title(result) -> str:
    if result.unstable:
        return f"{result.gait.NAME} on {result.environment.NAME} ({result.mode}): unstable: {result.message}"
    return (f"{result.gait.NAME} on {result.environment.NAME} ({result.mode}): "
            f"{result.rotation_deg_per_cycle:+.1f} deg/cycle")


def plot_trial(result, *, n_frames: int = 6, ax=None, title: str | None = None):
    """Top view of one trial: obstacles, body frames coloured by time (viridis, start dark purple,
    end yellow), COM path,
    heading arrows at start and end, head marked with a dot.

    Parameters
    ----------
    result : TrialResult
        The trial to draw.
    n_frames : int
        Number of body frames drawn, evenly spaced in time from start to end.
    ax : matplotlib.axes.Axes or None
        Axes to draw on; None makes a new figure.
    title : str or None
        Title of the axes; None: the gait, environment and measured turn.
    """
    plt = _mpl()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6))
    draw_obstacles(ax, result.layout)
    K = len(result.t)
    cmap = plt.get_cmap("viridis")
    for j, k in enumerate(np.linspace(0, K - 1, n_frames).round().astype(int)):
        draw_body(ax, result.link_angle[k], result.link_centre[k], result.robot,
                  color=cmap(0.15 + 0.8 * j / max(n_frames - 1, 1)), alpha=0.9 if j in (0, n_frames - 1) else 0.5)
    ax.plot([], [], "s", color=cmap(0.15), label="body at start (colour: time)")
    ax.plot([], [], "s", color=cmap(0.95), label="body at end")
    ax.plot([], [], "o", color="k", ms=3, label="head")
    ax.plot(result.com[:, 0], result.com[:, 1], "--", color="0.3", lw=1, label="centre of mass")
    _heading_arrows(ax, result, (0, K - 1))
    _view(ax, result, pad=0.3 * result.robot.body_length_m)
    ax.set_title(_trial_title(result) if title is None else title, fontsize=9)
    ax.legend(loc="best", fontsize=7)
    return fig if fig is not None else ax.figure


def _animation_frames(result, idx, fig, ax):
    """Yield one RGB frame per tick in ``idx`` (drawn on ``fig``)."""
    (path_line,) = ax.plot([], [], "--", color="0.4", lw=1)
    moving = []
    for k in idx:
        for a in moving:
            a.remove()
        moving.clear()
        n0, l0 = len(ax.patches), len(ax.lines)
        draw_body(ax, result.link_angle[k], result.link_centre[k], result.robot)
        moving.extend(ax.patches[n0:])
        moving.extend(ax.lines[l0:])
        path_line.set_data(result.com[: k + 1, 0], result.com[: k + 1, 1])
        ax.set_title(f"{result.environment.NAME} {result.mode}: t = {result.t[k]:.1f} s, heading "
                     f"{np.degrees(result.heading[k] - result.heading[0]):+.0f} deg", fontsize=9)
        fig.canvas.draw()
        yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def animate_trial(result, path, *, fps: int = 20, max_frames: int = 150):
    """Top-view animation (GIF, or MP4 where ffmpeg exists) of the body and obstacles, axes in metres.

    Parameters
    ----------
    result : TrialResult
        The trial to animate.
    path : str or pathlib.Path
        Output file: ``.gif``, or ``.mp4`` (needs ``ffmpeg``).
    fps : int
        Frames per second of the animation.
    max_frames : int
        At most this many frames (evenly spaced control ticks).
    """
    plt = _mpl()
    K = len(result.t)
    idx = np.linspace(0, K - 1, min(K, max_frames)).round().astype(int)
    fig, ax = plt.subplots(figsize=(5, 5))
    try:
        draw_obstacles(ax, result.layout)  # static: drawn once
        _view(ax, result, pad=0.3 * result.robot.body_length_m)
        fig.tight_layout()  # room for the axis labels
        return write_frames(_animation_frames(result, idx, fig, ax), path, fps=fps)
    finally:
        plt.close(fig)


def plot_amplitudes(result, *, axes=None):
    """Wave amplitudes A(t) (and their nominal values) and the external torques over a run.

    Parameters
    ----------
    result : TrialResult
        A trial (with the admittance controller, amplitudes change over time).
    axes : sequence of two matplotlib.axes.Axes or None
        Axes for the amplitudes and the external torques; None makes a new figure.
    """
    plt = _mpl()
    fig = None
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a0, a1 = axes
    for w, name in enumerate(result.amplitude_names):
        a0.plot(result.t, np.degrees(result.amplitudes[:, w]), color=f"C{w}", label=name)
        if result.nominal_amplitudes is not None:
            a0.plot(result.t, np.degrees(result.nominal_amplitudes[:, w]), "--", color=f"C{w}", lw=0.8,
                    label=f"{name} nominal")
    a0.set_ylabel("amplitude (deg)")
    a0.legend(fontsize=7, ncol=2)
    a0.set_title(f"{result.mode} on {result.environment.NAME}", fontsize=9)
    for i in range(result.tau_ext.shape[1]):
        a1.plot(result.t, result.tau_ext[:, i], lw=0.8, label=f"joint {i + 1}")
    a1.set_ylabel("external torque (N m)")
    a1.set_xlabel("time (s)")
    a1.legend(fontsize=6, ncol=4)
    return fig if fig is not None else a0.figure
def plot_compliance_study(study: dict, *, ax=None):
    """Turning angle per cycle vs peg spacing, open loop and compliant, with standard deviations.

    Parameters
    ----------
    study : dict
        The compliance study as a dict (``StudyResult.to_dict()`` of
        :func:`omegaturn.studies.compliance.compliance_study`); its ``"pegboard"`` rows are drawn.
    ax : matplotlib.axes.Axes or None
        Axes to draw on; None makes a new figure.
    """
    plt = _mpl()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    rows = study["pegboard"]
    for mode, col, dx in (("open-loop", "C0", -0.006), ("compliant", "C3", 0.006)):
        r = [x for x in rows if x["mode"] == mode]
        s = np.array([x["spacing_bl"] for x in r])
        ax.errorbar(s + dx, [x["rotation_deg_per_cycle"] for x in r],
                    yerr=[x["rotation_deg_per_cycle_std"] for x in r], fmt="o-", color=col, capsize=3, label=mode)
    ax.set_xlabel("peg spacing (body lengths)")
    ax.set_ylabel("turning angle per cycle (deg)")
    ax.legend()
    ax.set_title("compliant vs open-loop omega turn in peg boards (MuJoCo)", fontsize=9)
    return fig if fig is not None else ax.figure


def plot_terrain_comparison(study: dict, *, ax=None):
    """Turning angle per cycle of each gait on hard ground and on the rock pile (bars, std).

    Parameters
    ----------
    study : dict
        The compliance study as a dict (``StudyResult.to_dict()`` of
        :func:`omegaturn.studies.compliance.compliance_study`); its ``"terrain"`` rows are drawn.
    ax : matplotlib.axes.Axes or None
        Axes to draw on; None makes a new figure.
    """
    plt = _mpl()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    rows = [r for r in study["terrain"] if r.get("rotation_deg_per_cycle") is not None]
    cats = list(dict.fromkeys((r["gait"], r["mode"]) for r in rows))
    envs = ("hard_ground", "rock_pile")
    x = np.arange(len(cats))
    for j, env in enumerate(envs):
        vals = [next((r for r in rows if (r["gait"], r["mode"]) == c and r["environment"] == env), None)
                for c in cats]
        ax.bar(x + (j - 0.5) * 0.38, [abs(v["rotation_deg_per_cycle"]) if v else 0 for v in vals], 0.38,
               yerr=[v["rotation_deg_per_cycle_std"] if v else 0 for v in vals], capsize=3,
               label=env.replace("_", " "))
    gaits = [f"{g}\n({m})" for g, m in cats]
    ax.set_xticks(x, gaits)
    ax.set_ylabel("|turning angle| per cycle (deg)")
    ax.legend()
    ax.set_title("turning gaits on hard ground and on a rock pile (MuJoCo)", fontsize=9)
    return fig if fig is not None else ax.figure
