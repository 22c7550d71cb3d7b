"""MuJoCo's own renderer, where headless OpenGL works (EGL or OSMesa); optional.

Set ``MUJOCO_GL=egl`` (GPU) or ``MUJOCO_GL=osmesa`` (software) before the first ``import mujoco``
on a machine without a display. Where no OpenGL context can be made, :func:`render_video` raises
:class:`~omegaturn._validate.InputError` with one line; the matplotlib animation
(:func:`omegaturn.sim.plots.animate_trial`) needs no OpenGL and always works.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validate import InputError
from .model import mujoco_module
from .scene import build_scene

__all__ = ["render_video"]


def _renderer(mujoco, model, height: int, width: int):
    """``mujoco.Renderer`` of ``model``, or InputError (one line) where MuJoCo cannot render here."""
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # GLFW warns before failing without a display
            return mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # no display / no EGL / no OSMesa
        raise InputError(f"video: MuJoCo cannot render here ({type(e).__name__}: {e}); set MUJOCO_GL=egl or "
                         "osmesa where available, or use the matplotlib animation") from None


def check_renderer() -> None:
    """InputError (one line) when MuJoCo cannot render here (no display, EGL or OSMesa): checked
    before a trial runs, not after its physics (``mujoco --video``)."""
    mujoco = mujoco_module()
    _renderer(mujoco, mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()


def render_video(result, path, *, fps: int = 20, max_frames: int = 200, width: int = 640,
                 height: int = 480) -> Path:
    """Replay a trial's recorded ``qpos`` in its rebuilt scene and write a GIF (or MP4 with ffmpeg),
    atomically (:func:`omegaturn.sim.plots.write_frames`).

    Parameters
    ----------
    result : TrialResult
        A trial with recorded ``qpos`` (its scene is rebuilt from the trial's inputs).
    path : str or pathlib.Path
        Output file, ``.gif`` or ``.mp4``.
    fps : int
        Frames per second.
    max_frames : int
        At most this many frames (evenly spaced control ticks).
    width, height : int
        Size of each frame (pixels).
    """
    mujoco = mujoco_module()
    scene = build_scene(result.gait, result.robot, result.environment, model=result.model,
                        sim=result.settings, control=result.control, seed=result.seed)
    m, d = scene.model, scene.data
    renderer = _renderer(mujoco, m, height, width)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.elevation, cam.azimuth = -60.0, 90.0
    cam.distance = 2.2 * result.robot.body_length_m
    K = len(result.t)
    idx = np.linspace(0, K - 1, min(K, max_frames)).round().astype(int)

    def frames():
        try:
            for k in idx:
                d.qpos[:] = result.qpos[k]
                mujoco.mj_forward(m, d)
                cam.lookat[:] = [*result.com[k], 0.0]
                renderer.update_scene(d, camera=cam)
                yield renderer.render().copy()
        finally:
            renderer.close()

    from .plots import write_frames
    return write_frames(frames(), path, fps=fps)
