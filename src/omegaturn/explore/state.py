"""The explorer's state: frozen inputs in, computed results out (plain Python, no web library).

:class:`ExplorerInputs` (:mod:`.inputs`) holds everything the page's controls set, in gait-file
units (degrees, keys as in a gait file, see ``omegaturn gaits``); :func:`evaluate`
(:mod:`.snapshot`) turns inputs into a :class:`Snapshot` by calling the same public functions as
the CLI (:func:`omegaturn.io.gait_from_dict`, :func:`omegaturn.media.parse_medium`,
:func:`omegaturn.quasistatic.simulate`, ...); :class:`ExplorerState` (here) holds the current
inputs and snapshot and the page's file actions. The web layer (:mod:`.app`) only copies a
snapshot's arrays and texts into widgets and plots, so everything the page shows is tested here
without a browser (``tests/test_explore_state.py``). This module re-exports the names of
:mod:`.inputs` and :mod:`.snapshot`.

Errors never escape as exceptions: a bad input (``InputError``), an unconverged solve or a bad file
give a snapshot whose ``error`` is one line, and a gait that exceeds the joint limit or collides
with itself gives ``warnings``; the page shows both as messages.
"""
from __future__ import annotations

import json
from dataclasses import replace

from .inputs import (MEDIUM_CHOICES, ROBOT_SLIDERS, ExplorerInputs, format_clearance, format_displacement,
                     format_joint, format_turning, robot_controls, template_controls)
from .snapshot import N_FRAMES, Snapshot, evaluate

__all__ = ["ExplorerInputs", "Snapshot", "ExplorerState", "template_controls", "robot_controls",
           "MEDIUM_CHOICES", "ROBOT_SLIDERS", "format_turning", "format_displacement", "format_joint",
           "format_clearance", "N_FRAMES", "evaluate"]


class ExplorerState:
    """The current inputs and their snapshot, and the explorer's file actions.

    Every method that changes the inputs returns the new :class:`Snapshot`; bad input never raises
    (the snapshot carries the message). Methods that produce a file return its text or bytes; the
    web layer hands them to the browser (nothing is written on the server).

    Parameters
    ----------
    inputs : ExplorerInputs, optional
        The starting inputs; default: the two-wave template's example
        (:meth:`ExplorerInputs.example`).
    robot_source : tuple of (Robot, str), optional
        A robot loaded from a file and its label (e.g. ``(robot, "file 'snake.urdf'")``): the name
        the page shows while that robot is active, and a choice of the robot selector.
    """

    def __init__(self, inputs: ExplorerInputs | None = None, *, robot_source=None):
        self._inputs = ExplorerInputs.example() if inputs is None else inputs
        self._snapshot = evaluate(self._inputs)
        self.notice: str | None = None  # last file action's message (loads, saves)
        self._robot_source = robot_source  # (Robot, label) of the last robot loaded from a file

    @property
    def inputs(self) -> ExplorerInputs:
        return self._inputs

    @property
    def snapshot(self) -> Snapshot:
        return self._snapshot

    def _set(self, inputs: ExplorerInputs) -> Snapshot:
        self._inputs = inputs
        self._snapshot = evaluate(inputs)
        return self._snapshot

    def update(self, **changes) -> Snapshot:
        """Change template keys (file units), robot keys, ``medium``, ``mirrored`` or ``n_steps``.

        Parameters
        ----------
        **changes
            ``key=value`` as :meth:`ExplorerInputs.with_values` takes them; a bad one leaves the
            inputs and gives the current snapshot with its one-line ``error``.

        Returns
        -------
        Snapshot
        """
        from .._validate import InputError
        try:
            return self._set(self._inputs.with_values(**changes))
        except InputError as e:
            self._snapshot = replace(self._snapshot, error=str(e))
            return self._snapshot

    def set_template(self, name: str) -> Snapshot:
        from .._validate import InputError
        try:
            return self._set(self._inputs.with_template(name))
        except InputError as e:
            self._snapshot = Snapshot(inputs=self._inputs, error=str(e))
            return self._snapshot

    def mirror(self) -> Snapshot:
        """Toggle the mirror image (:func:`omegaturn.gaits.mirror`: the robot turns the other way)."""
        return self.update(mirrored=not self._inputs.mirrored)

    # -- files -------------------------------------------------------------------------------------
    def load_text(self, text: str | bytes, *, name: str = "gait file") -> Snapshot:
        """Load a gait file's text (read as strictly as :func:`omegaturn.io.load_gait` reads files).

        A bad file leaves the inputs unchanged and sets :attr:`notice` to its one-line error.

        Parameters
        ----------
        text : str or bytes
            The file's JSON text (bytes: UTF-8, a byte-order mark allowed, at most
            :data:`omegaturn.io.MAX_FILE_BYTES`).
        name : str
            The file's name, shown in the messages.

        Returns
        -------
        Snapshot
            The new one, or the unchanged one for a bad file.
        """
        from .._validate import InputError, show
        from ..io import MAX_FILE_BYTES, parse_json_text
        where = f"gait file {show(name)}"
        try:
            if isinstance(text, bytes):
                if len(text) > MAX_FILE_BYTES:
                    raise InputError(f"{where}: larger than {MAX_FILE_BYTES} bytes")
                try:
                    text = text.decode("utf-8-sig")
                except UnicodeDecodeError:
                    raise InputError(f"{where}: not UTF-8 text") from None
            d = parse_json_text(text, where=where)
            if not isinstance(d, dict):
                raise InputError(f"{where}: expected a JSON object at the top level")
            inputs = ExplorerInputs.from_file_dict(d, medium=self._inputs.medium, n_steps=self._inputs.n_steps)
        except InputError as e:
            self.notice = f"could not load {show(name)}: {e}"
            return self._snapshot
        self.notice = f"loaded {show(name)}"
        snap = self._set(inputs)
        if inputs.per_link and self.robot is not None:
            self._robot_source = (self.robot, f"gait file {show(name)}")
        return snap

    # -- the robot (see robot_choice: presets, robot files, the per-link rule) -----------------------
    @property
    def robot(self):
        """The active :class:`~omegaturn.robot.Robot`, or None while the inputs are bad."""
        from .._validate import InputError
        try:
            return self._inputs.build()[1]
        except InputError:
            return None

    @property
    def robot_label(self) -> str:
        """The active robot's name: a preset's, the loaded file's, or ``robot_choice.CUSTOM``."""
        from .robot_choice import robot_label
        return robot_label(self.robot, self._robot_source)

    def robot_summary(self) -> str:
        """One line on the active robot (:func:`.robot_choice.robot_summary`); "" while bad."""
        from .robot_choice import robot_summary
        r = self.robot
        return "" if r is None else robot_summary(r, self.robot_label)

    def set_robot(self, name: str) -> Snapshot:
        """Switch to preset ``name``, to the last loaded file's robot (its label), or with
        ``robot_choice.CUSTOM`` to the uniform robot of the current one (the sliders' values).

        The gait's joint count becomes the robot's. An unknown name leaves the inputs and says why.

        Parameters
        ----------
        name : str
            A preset name (``omegaturn robot list``), the loaded file's label, or
            ``robot_choice.CUSTOM``.

        Returns
        -------
        Snapshot
        """
        from .._validate import InputError
        from .robot_choice import CUSTOM, uniform_of
        try:
            if self._robot_source is not None and name == self._robot_source[1]:
                robot = self._robot_source[0]
            elif name == CUSTOM:
                r = self.robot
                if r is None:
                    return self._snapshot
                robot = uniform_of(r)
            else:
                from ..robots import preset
                robot = preset(name)
            return self._set(self._inputs.with_robot(robot))
        except InputError as e:
            self._snapshot = replace(self._snapshot, error=str(e))
            return self._snapshot

    def load_robot(self, data: bytes, *, name: str = "robot file") -> Snapshot:
        """Load an uploaded robot file (JSON robot file, MJCF or URDF, read as ``--robot`` reads it).

        The gait keeps its parameters and takes the robot's joint count. A bad file leaves the
        inputs unchanged and sets :attr:`notice` to its one-line error.

        Parameters
        ----------
        data : bytes
            The file's content.
        name : str
            The file's name as the browser gave it (its suffix picks the reader).

        Returns
        -------
        Snapshot
        """
        from .._validate import InputError, show
        from .robot_choice import robot_from_upload
        try:
            robot = robot_from_upload(bytes(data), name)
            inputs = self._inputs.with_robot(robot)
            inputs.build()  # e.g. a joint count the template cannot take: one line, nothing changed
        except InputError as e:
            self.notice = f"could not load robot {show(name)}: {e}"
            return self._snapshot
        self._robot_source = (robot, f"file {show(name)}")
        self.notice = f"loaded robot {show(name)}"
        return self._set(inputs)

    def gait_file_text(self) -> str:
        """The current gait as a gait file (JSON, degrees), with the metrics as a ``metrics`` section.

        Raises InputError for a mirrored gait (a mirror image has no gait-file form).
        """
        from .._validate import InputError
        if self._inputs.mirrored:
            raise InputError("save: a mirrored gait has no gait-file form (omegaturn.gaits.mirror); "
                             "un-mirror it to save the gait it mirrors")
        self._inputs.build()  # validates (one-line InputError)
        d = self._inputs.file_dict()  # the values as set, in file units (no radian round trip)
        m = self._snapshot.metrics
        if m and m.get("converged"):
            d["metrics"] = {"rotation_deg_per_cycle": m["rotation_deg_per_cycle"],
                            "displacement_bl_per_cycle": m["displacement_bl_per_cycle"],
                            "medium": self._inputs.medium}
        return json.dumps(d, indent=2) + "\n"

    def joint_commands_csv(self, *, period_s: float = 10.0, rate_hz: float = 50.0) -> str:
        """Joint commands of the current gait (:func:`omegaturn.export.joint_commands`) as CSV text.

        Parameters
        ----------
        period_s : float
            Duration of one gait cycle (s).
        rate_hz : float
            Command rate (Hz).

        Returns
        -------
        str
            The CSV text (as ``omegaturn export`` writes it); InputError while the inputs are bad
            or the commands go beyond the robot's joint limits.
        """
        import os
        import tempfile

        from ..export import CommandSettings, check_joint_limits, joint_commands
        gait, robot, _ = self._inputs.build()
        settings = CommandSettings(period_s=period_s, rate_hz=rate_hz)
        cmds = joint_commands(gait, settings)
        check_joint_limits(cmds, robot, settings.layout)  # as `omegaturn export`: these go to servos
        with tempfile.TemporaryDirectory() as d:  # JointCommands writes files only; read it back
            p = os.path.join(d, "commands.csv")
            cmds.save_csv(p)
            with open(p, encoding="utf-8") as fh:
                return fh.read()

    def mjcf_text(self) -> str:
        """MJCF of the current gait's MuJoCo scene on flat ground (:func:`omegaturn.sim.build_scene`).

        InputError when MuJoCo (the ``sim`` extra) is missing.
        """
        from .._validate import InputError
        try:
            from ..sim import build_scene
        except ImportError:
            raise InputError("mjcf: MuJoCo is not installed (pip install omegaturn[sim])") from None
        gait, robot, _ = self._inputs.build()
        return build_scene(gait, robot).to_xml()

    def height_figure(self, space: str, *, grid: int = 32):
        """Height function and feasibility map of sub-shape space ``space`` with the gait's path
        (as ``omegaturn heightmap``; Fig. 2). InputError for a gait that is not two-wave or
        geometric, or a mirrored one.

        Parameters
        ----------
        space : str
            A sub-shape space name of :func:`omegaturn.geometry.shape_space.get_space`.
        grid : int
            Grid points per axis of the height function.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..geometry.feasibility import feasibility_map
        from ..geometry.height import height_function
        from ..geometry.plots import plot_sub_space
        from ..geometry.shape_space import as_two_wave, get_space
        from ..quasistatic import SolverSettings
        from .._validate import InputError
        if self._inputs.mirrored:
            raise InputError("height function: shown for the gait itself; un-mirror it first")
        gait, robot, medium = self._inputs.build()
        gait = as_two_wave(gait)
        s = get_space(space).name
        solver = SolverSettings(n_steps=self._inputs.n_steps)
        hf = height_function(s, gait, robot, grid=grid, medium=medium, solver=solver)
        fm = feasibility_map(s, gait, robot, x1=hf.x1, x2=hf.x2)
        m = self._snapshot.metrics
        integ = m["rotation_deg_per_cycle"] if m and m.get("converged") else None
        return plot_sub_space(hf, fm, integrated_deg=integ)

    def height_png(self, space: str, *, grid: int = 32, dpi: int = 80) -> bytes:
        """:meth:`height_figure` as PNG bytes (the figure is closed).

        Parameters
        ----------
        space : str
            A sub-shape space name, as for :meth:`height_figure`.
        grid : int
            Grid points per axis of the height function.
        dpi : int
            Resolution of the image.

        Returns
        -------
        bytes
        """
        import io

        import matplotlib.pyplot as plt
        fig = self.height_figure(space, grid=grid)
        buf = io.BytesIO()
        try:
            fig.savefig(buf, format="png", dpi=dpi)
        finally:
            plt.close(fig)
        return buf.getvalue()
