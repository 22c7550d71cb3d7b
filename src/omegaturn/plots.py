"""Figures and animations. Compute code never imports this module; results call into it.

The backend is the user's: nothing here calls ``matplotlib.use`` (a notebook's inline backend
keeps working after ``result.plot()``); matplotlib itself falls back to Agg where no display
exists, and the CLI selects Agg for its own process. Files are written atomically through
:mod:`omegaturn._fsio`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_frames", "animate", "save_figure", "savefig_tight", "draw_body"]


def _mpl():
    """``matplotlib.pyplot``, leaving the backend as the user (or matplotlib's default) chose it."""
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Save ``fig`` atomically (format from the suffix) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        The file (``.png``, ``.pdf``, ``.svg``, ...).
    dpi : int
        Resolution of raster formats (dots per inch).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    from ._fsio import atomic_path

    with atomic_path(path, name="figure") as tmp:
        savefig_tight(fig, tmp, fmt=Path(path).suffix.lstrip(".").lower() or "png", dpi=dpi)
    _mpl().close(fig)
    return Path(path)


def savefig_tight(fig, target, *, fmt: str, dpi: int) -> None:
    """``fig.savefig(target, format=fmt, dpi=dpi, bbox_inches="tight")``, drawn once for PNG.

    For ``bbox_inches="tight"`` matplotlib draws the figure twice, once (not rasterized) to find
    the tight box and once to render it (writing the 7 figures of a quick report took 1.86-2.25 s
    that way, 1.47-1.51 s this way, alternating, best of 3 each). A PNG is rendered by the
    Agg canvas, so here the box is computed first with its renderer at the saving dpi and passed
    to savefig, which then draws once. Figures with a layout engine (laid out at draw time), other
    formats and non-Agg canvases are saved as matplotlib does it. The same PNG bytes as
    matplotlib's (``tests/test_savefig_tight.py``; and 11 of the package's 12 figures compared on
    2026-12-24; the planner's differed by 1/255 in 7 of its 728k pixels: its semi-transparent
    lines drawn for the first time instead of the second).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    target : str, os.PathLike or binary file
        Where to write.
    fmt : str
        The format (``"png"``, ``"pdf"``, ...).
    dpi : int
        Resolution (dots per inch).
    """
    from matplotlib import rcParams
    from matplotlib.backend_bases import FigureCanvasBase
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.layout_engine import PlaceHolderLayoutEngine
    pad = rcParams["savefig.pad_inches"]
    engine = fig.get_layout_engine()  # tight_layout() leaves a place holder, which lays out nothing
    canvas = fig.canvas
    if type(canvas) is FigureCanvasBase and canvas.manager is None:
        canvas = FigureCanvasAgg(fig)  # a figure made without pyplot: the canvas savefig would use
    if (fmt != "png" or not isinstance(canvas, FigureCanvasAgg) or not isinstance(pad, (int, float))
            or not (engine is None or isinstance(engine, PlaceHolderLayoutEngine))
            or rcParams["figure.autolayout"] or rcParams["figure.constrained_layout.use"]):
        fig.savefig(target, format=fmt, dpi=dpi, bbox_inches="tight")
        return
    dpi0 = fig.dpi
    fig.set_dpi(dpi)  # the box at the dpi savefig draws with, as its own first pass does
    try:
        box = fig.get_tightbbox(canvas.get_renderer()).padded(pad)
    finally:
        fig.set_dpi(dpi0)
    fig.set_layout_engine(None)  # savefig's first pass runs for any engine, the place holder too
    try:
        fig.savefig(target, format=fmt, dpi=dpi, bbox_inches=box)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)


def draw_body(ax, link_angle, link_centre, robot, *, color="C0", alpha=1.0, head_marker=True, lw=None):
    """Draw one body shape: links as rectangles of the link size, head marked with a dot.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    link_angle : ndarray, shape (N+1,)
        World orientations of the links (rad).
    link_centre : ndarray, shape (N+1, 2)
        World positions of the link centres (m).
    robot : Robot
        The robot (link length and width).
    color : color
        Fill colour of the links.
    alpha : float
        Opacity.
    head_marker : bool
        Mark the head with a black dot.
    lw : float, optional
        Outline width (points).
    """
    from matplotlib.patches import Polygon

    from .robot import link_corners
    corners = link_corners(np.asarray(link_angle), np.asarray(link_centre), robot)
    for c in corners:
        ax.add_patch(Polygon(c, closed=True, facecolor=color, edgecolor="k", lw=0.3 if lw is None else lw,
                             alpha=alpha))
    if head_marker:
        t = np.array([np.cos(link_angle[0]), np.sin(link_angle[0])])
        tip = link_centre[0] + 0.5 * robot.lengths[0] * t
        ax.plot(*tip, "o", color="k", ms=3, alpha=alpha)


def plot_frames(result, *, n_frames: int = 6, cycle: int = 0, ax=None, title: str | None = None):
    """Time-lapse frames of the body over one cycle (like the robot pictures of the paper's figures).

    Frames are coloured by phase from dark (start, viridis purple) to light (end, yellow), with a
    colour bar as the key; the head is marked with a black dot, the centre-of-mass path is dashed,
    and the averaged main body axis is shown as an arrow at the start (orange) and at the end (red)
    of the cycle. The legend names every mark.

    Parameters
    ----------
    result : SimulationResult
        A simulated gait (:func:`omegaturn.simulate`).
    n_frames : int
        Number of body shapes drawn.
    cycle : int
        Which cycle (0 is the first).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure).
    title : str, optional
        Axes title (default: the template and its rotation per cycle).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.lines import Line2D

    plt = _mpl()
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6))
    T = result.settings.n_steps
    k0 = cycle * T
    idx = np.linspace(k0, k0 + T, n_frames).round().astype(int)
    cmap = plt.get_cmap("viridis")
    for j, k in enumerate(idx):
        draw_body(ax, result.link_angle[k], result.link_centre[k], result.robot,
                  color=cmap(0.15 + 0.8 * j / max(n_frames - 1, 1)), alpha=0.55 if 0 < j < n_frames - 1 else 0.9)
    ax.plot(result.com[:, 0], result.com[:, 1], "--", color="0.4", lw=1, label="centre of mass")
    bl = result.robot.body_length_m
    arrow_colour = {"start": "C1", "end": "C3"}
    for k, lab in ((k0, "start"), (k0 + T, "end")):
        h = result.heading[k]
        ax.annotate("", xy=result.com[k] + 0.35 * bl * np.array([np.cos(h), np.sin(h)]), xytext=result.com[k],
                    arrowprops=dict(arrowstyle="->", color=arrow_colour[lab], lw=1.8))
    # legend entries for the marks that are not lines of their own: arrows and the head dot
    handles = ax.get_legend_handles_labels()[0] + [
        Line2D([], [], color=arrow_colour["start"], marker=r"$\rightarrow$", ms=12, ls="none",
               label="heading at start"),
        Line2D([], [], color=arrow_colour["end"], marker=r"$\rightarrow$", ms=12, ls="none",
               label="heading at end"),
        Line2D([], [], color="k", marker="o", ms=3, ls="none", label="head"),
    ]
    # colour key: the frames' colours run over the cmap's [0.15, 0.95] from start to end
    key = ListedColormap(cmap(np.linspace(0.15, 0.95, 256)))
    cbar = ax.figure.colorbar(ScalarMappable(norm=Normalize(0.0, 1.0), cmap=key), ax=ax,
                              fraction=0.046, pad=0.04, ticks=[0.0, 0.5, 1.0])
    cbar.set_label("phase in the cycle (frames, start to end)")
    cbar.ax.set_yticklabels(["start", "half", "end"])
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        m = result.metrics()
        rot = m["rotation_deg_per_cycle"]
        title = (f"{result.gait.NAME}: {rot:+.1f} deg per cycle" if rot is not None
                 else f"{result.gait.NAME}: not converged")
    ax.set_title(title)
    ax.legend(handles=handles, loc="best", fontsize=8)
    return fig if fig is not None else ax.figure


def animate(result, path, *, fps: int = 20, max_frames: int = 120):
    """Top-view animation of the body (GIF via Pillow, or MP4 where ffmpeg exists).

    Parameters
    ----------
    result : SimulationResult
        A simulated gait.
    path : str or os.PathLike
        The file written (atomically): ``.gif`` or ``.mp4``.
    fps : int
        Frames per second.
    max_frames : int
        Most frames (samples of the result, evenly spaced).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    plt = _mpl()
    from matplotlib import animation

    from ._fsio import atomic_path

    path = Path(path)
    K = len(result.tau)
    idx = np.linspace(0, K - 1, min(K, max_frames)).round().astype(int)
    fig, ax = plt.subplots(figsize=(5, 5))
    pts = result.link_centre.reshape(-1, 2)
    pad = result.robot.link_length_m
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    span = max(hi - lo)
    mid = (lo + hi) / 2

    def frame(j):
        ax.clear()
        k = idx[j]
        ax.plot(result.com[: k + 1, 0], result.com[: k + 1, 1], "--", color="0.5", lw=1)
        draw_body(ax, result.link_angle[k], result.link_centre[k], result.robot)
        ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
        ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"cycle {result.tau[k] / (2 * np.pi):.2f}, heading "
                     f"{np.degrees(result.heading[k] - result.heading[0]):+.0f} deg")
        return []

    anim = animation.FuncAnimation(fig, frame, frames=len(idx), blit=False)
    writer = animation.FFMpegWriter(fps=fps) if path.suffix == ".mp4" else animation.PillowWriter(fps=fps)
    try:
        with atomic_path(path, name="animation") as tmp:
            save_animation(anim, tmp, writer)
    finally:
        plt.close(fig)
    return path


def save_animation(anim, path, writer) -> None:
    """``anim.save(path, writer=writer)``, with Ctrl-C (or SIGTERM) passed on as itself: stopped
    before its first frame, matplotlib's writer fails again while it cleans up (PillowWriter's
    finish(): IndexError on no frames), and that error would replace the interruption."""
    try:
        anim.save(str(path), writer=writer)
    except Exception as e:
        cause = e.__context__
        while cause is not None and not isinstance(cause, KeyboardInterrupt):
            cause = cause.__context__
        if cause is not None:
            raise cause from None
        raise
