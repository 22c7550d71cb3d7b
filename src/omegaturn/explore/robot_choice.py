"""The explorer's robot choice: presets, an uploaded robot file, and the active robot's summary.

Plain Python (no web library). A robot comes from :func:`omegaturn.robots.get_robot`, the loader
behind the CLI's ``--robot FILE|PRESET``: a preset name (:data:`omegaturn.robots.PRESETS`), a robot
file (``.json``), or an MJCF (``.xml``, ``.mjcf``) or URDF (``.urdf``) file. An upload arrives as
bytes; :func:`robot_from_upload` writes them under their own file name into a private temporary
folder for that loader, so the page reads exactly what ``--robot`` reads, and names the upload
(not the temporary path) in its one-line errors.

The page's rule for a *per-link* robot (lengths, widths or joint limits given link by link, as
``paper-16``): the link-length, link-width and joint-limit sliders are disabled and show the
robot's mean length, mean width and smallest limit (the scalars :class:`~omegaturn.robot.Robot`
derives), and the joint count is the robot's; choosing ``CUSTOM`` turns it into a uniform robot
with those values, which the sliders then edit. A uniform robot (``uniform-9x14``) leaves the
sliders on: moving one makes the robot ``custom``.
"""

from __future__ import annotations

import os
import re
import tempfile

import numpy as np

__all__ = ["CUSTOM", "FILE_SUFFIXES", "preset_names", "robot_label", "robot_summary", "robot_from_upload",
           "same_robot", "uniform_of"]

#: The selector's entry for a uniform robot that the sliders set.
CUSTOM = "custom (sliders)"

#: The file types the robot-file input accepts (those :func:`omegaturn.robots.get_robot` reads).
FILE_SUFFIXES = (".json", ".xml", ".mjcf", ".urdf")


def preset_names() -> list[str]:
    """The registered robot presets (``omegaturn robot list``)."""
    from ..robots import PRESETS
    return list(PRESETS.names())


def same_robot(a, b) -> bool:
    """True when robots ``a`` and ``b`` have the same gait-file keys (to 9 significant digits, so a
    file's degree round trip does not count as a change).

    Parameters
    ----------
    a, b : omegaturn.robot.Robot or None
        The robots; None equals only None.

    Returns
    -------
    bool
    """
    if a is None or b is None:
        return a is b

    def key(r):
        return {k: tuple(float(f"{x:.9g}") for x in v) if isinstance(v, list) else float(f"{v:.9g}")
                for k, v in r.to_dict().items()}
    return key(a) == key(b)


def robot_label(robot, source=None) -> str:
    """The name the page shows for ``robot``: the preset it equals, else ``source``'s label while
    the robot is ``source``'s (a loaded file), else :data:`CUSTOM`.

    Parameters
    ----------
    robot : omegaturn.robot.Robot or None
        The active robot (None when the inputs are bad).
    source : tuple of (Robot, str), optional
        The last loaded robot and its label (e.g. ``"file 'snake.urdf'"``).

    Returns
    -------
    str
    """
    if robot is None:
        return CUSTOM
    from ..robots import preset
    for name in preset_names():
        if same_robot(robot, preset(name)):
            return name
    if source is not None and same_robot(robot, source[0]):
        return source[1]
    return CUSTOM


def _runs(values, fmt) -> str:
    """``0.07, 0.14 x7, 0.07``: equal neighbours folded into one entry with a count."""
    out, prev, n = [], None, 0
    for v in [fmt(x) for x in values] + [None]:
        if v == prev:
            n += 1
            continue
        if prev is not None:
            out.append(prev if n == 1 else f"{prev} x{n}")
        prev, n = v, 1
    return ", ".join(out)


def robot_summary(robot, label: str) -> str:
    """One line on the active robot: its label, N, the link lengths (head first), widths and limits.

    Parameters
    ----------
    robot : omegaturn.robot.Robot
        The active robot.
    label : str
        Its name (:func:`robot_label`).

    Returns
    -------
    str
        E.g. ``"paper-16: N = 8 joints, 9 links; lengths 0.07, 0.14 x7, 0.07 m (body 1.12 m);
        width 0.05 m; joint limit 90 deg; per-link robot"``.
    """
    lengths = _runs(robot.lengths, lambda x: f"{x:.3g}")
    widths = _runs(robot.widths, lambda x: f"{x:.3g}")
    limits = _runs(np.degrees(robot.limits), lambda x: f"{x:.3g}")
    kind = "per-link robot" if not robot.uniform else "uniform robot"
    return (f"{label}: N = {robot.n_joints} joints, {robot.n_links} links; lengths {lengths} m "
            f"(body {robot.body_length_m:.3g} m); width {widths} m; joint limit {limits} deg; {kind}")


def uniform_of(robot):
    """The uniform robot the sliders start from: ``robot``'s N, mean link length, mean width,
    smallest joint limit and mean link mass.

    Parameters
    ----------
    robot : omegaturn.robot.Robot
        A robot, per-link or not.

    Returns
    -------
    omegaturn.robot.Robot
    """
    from ..robot import Robot
    return Robot(n_joints=robot.n_joints, link_length_m=robot.link_length_m, link_width_m=robot.link_width_m,
                 theta_max=robot.theta_max, link_mass_kg=float(np.mean(robot.masses)))


def robot_from_upload(data: bytes, name: str):
    """The :class:`~omegaturn.robot.Robot` of an uploaded robot file, read by
    :func:`omegaturn.robots.get_robot` (as ``--robot FILE``).

    Parameters
    ----------
    data : bytes
        The file's content (at most :data:`omegaturn.io.MAX_FILE_BYTES`).
    name : str
        The file's name as the browser gave it; its suffix picks the reader (``.json``: robot
        file; ``.xml``, ``.mjcf``: MJCF; ``.urdf``: URDF).

    Returns
    -------
    omegaturn.robot.Robot
        The robot; a bad file raises a one-line :class:`~omegaturn._validate.InputError` that
        names ``name``.
    """
    from .._validate import InputError, show
    from ..io import MAX_FILE_BYTES
    from ..robots import get_robot
    base = os.path.basename(str(name).replace("\\", "/")) or "robot"
    if not base.lower().endswith(FILE_SUFFIXES):
        raise InputError(f"robot file {show(base)}: unknown file type (expected {', '.join(FILE_SUFFIXES)})")
    if len(data) > MAX_FILE_BYTES:
        raise InputError(f"robot file {show(base)}: larger than {MAX_FILE_BYTES} bytes")
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", base)
    if safe.lower().endswith(".mjcf"):  # saved as .xml: MuJoCo reads MJCF only from .xml files
        safe = safe[:-5] + ".xml"
    with tempfile.TemporaryDirectory(prefix="ot-robot-") as d:
        path = os.path.join(d, safe)
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            return get_robot(path)
        except InputError as e:
            msg = str(e).replace(path, base).replace(d + os.sep, "").replace("--robot: ", "")
            raise InputError(msg.splitlines()[0] if msg else f"robot file {show(base)}: unreadable") from None
        except Exception as e:  # noqa: BLE001 - an importer's own error on a hostile file: one line
            first = (str(e).strip().splitlines() or [type(e).__name__])[0][:200]
            raise InputError(f"robot file {show(base)}: could not be read ({first})") from None
