"""Joint commands for a real robot: the gait sampled in time, for every joint of the pitch-yaw chain.

The paper's robot has 2N joints alternating yaw and pitch, the odd joints (1, 3, ...) yaw and the
even ones pitch (section Experiment); joint 1 is nearest the head. Planar gaits command the yaw
joints and hold the pitch joints at zero; a gait with ``pitch_angles(tau)`` (the frequency turn)
drives both kinds. Time runs ``t = k / rate_hz``; the gait phase is ``tau = 2 pi t / period_s``.

Three file formats (:meth:`JointCommands.save`): CSV (degrees, one column per joint), JSON (degrees)
and a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` document (radians and rad/s, the message's own
units; see :meth:`JointCommands.to_ros2`). Joint names: ``joint_01_yaw_1``, ``joint_02_pitch_1``, ...
(the two-digit number counts every joint from the head, the last number is the module pair), or
``yaw_1`` ... ``yaw_N`` for the yaw-only layout; a robot description with other names passes its
own (``joint_names=``, CLI ``--joint-names``). Tested in ``tests/test_export.py``.
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._fsio import write_text
from ._validate import InputError, check_choice, check_int, check_real, show
from .gaits.base import Gait

__all__ = ["CommandSettings", "JointCommands", "joint_commands", "check_joint_limits", "FORMATS", "ROS_NAME"]

#: File formats of :meth:`JointCommands.save`, by name.
FORMATS = ("csv", "json", "ros2")

#: A ROS 2 name token (letters, digits, underscores, not starting with a digit), as ROS 2's
#: ``rcl`` name validation requires of each part of a name (design.ros2.org/articles/topic_and_service_names.html).
ROS_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: The ROS 2 message type the ``ros2`` format is shaped as.
ROS2_TYPE = "trajectory_msgs/msg/JointTrajectory"


#: Fewest command samples per gait cycle: coarser, the commands are not the gait (at 2 Hz and a
#: 0.5 s period both samples were the same pose, and the velocity check, which sees the steps sent,
#: passed a gait whose peak speed it refused at 10 Hz); as the MuJoCo runner's control ticks.
MIN_SAMPLES_PER_CYCLE = 8


@dataclass(frozen=True)
class CommandSettings:
    """How joint commands are sampled.

    Parameters
    ----------
    period_s : float
        Gait period (s).
    rate_hz : float
        Command rate (Hz).
    cycles : int
        How many gait cycles.
    layout : {"pitch-yaw", "yaw"}
        ``"pitch-yaw"``: the 2N joints, yaw odd, pitch even; ``"yaw"``: the N yaw joints only.
    """

    period_s: float = 10.0
    rate_hz: float = 50.0
    cycles: int = 1
    layout: str = "pitch-yaw"

    def __post_init__(self):
        check_real("period_s", self.period_s, 0.0, 1e5, lo_open=True)
        check_real("rate_hz", self.rate_hz, 0.0, 1e4, lo_open=True)
        check_int("cycles", self.cycles, 1, 10000)
        check_choice("layout", self.layout, ("pitch-yaw", "yaw"))
        period, rate = float(self.period_s), float(self.rate_hz)
        n = period * rate
        if not n >= MIN_SAMPLES_PER_CYCLE:
            raise InputError(f"rate_hz: {n:.10g} samples per gait cycle ({rate:.10g} Hz x period_s {period:.10g} s); "
                             f"at least {MIN_SAMPLES_PER_CYCLE} (raise rate_hz or period_s)")  # 7.9999999 read "8"


@dataclass(frozen=True)
class JointCommands:
    """Time-stamped joint commands (made by :func:`joint_commands`).

    Parameters
    ----------
    time_s : ndarray, shape (K,)
        Time of each command (s).
    angles : ndarray, shape (K, J)
        Joint angles (rad).
    names : tuple of str, length J
        Joint names like ``"joint_03_yaw_2"`` (see the module docstring).
    velocities : ndarray, shape (K, J), or None
        Joint velocities (rad/s): the gait's exact phase derivative times ``2 pi / period_s``.
    rate_hz : float or None
        The sample rate (Hz), for exact ``time_from_start`` stamps.
    """

    time_s: np.ndarray
    angles: np.ndarray
    names: tuple[str, ...]
    velocities: np.ndarray | None = None
    rate_hz: float | None = None

    def renamed(self, joint_names) -> "JointCommands":
        """The same commands under other joint names (J ROS-style names, all different).

        Parameters
        ----------
        joint_names : sequence of str
            J new names, all different.
        """
        names = tuple(joint_names)
        if len(names) != len(self.names):
            raise InputError(f"joint_names: expected {len(self.names)} names (one per joint), got {len(names)}")
        for n in names:
            if not isinstance(n, str) or not ROS_NAME.match(n):
                raise InputError(f"joint_names: {show(n)} is not a ROS name (letters, digits, _; "
                                 "not starting with a digit)")
        if len(set(names)) != len(names):
            raise InputError("joint_names: names must all be different")
        from dataclasses import replace
        return replace(self, names=names)

    def to_ros2(self) -> dict:
        """A ``trajectory_msgs/msg/JointTrajectory`` as a plain dict, publishable unchanged.

        Fields as in the message definition (ROS 2 ``trajectory_msgs/msg/JointTrajectory`` and
        ``JointTrajectoryPoint``): ``header`` (stamp zero = "start now", empty ``frame_id``),
        ``joint_names`` (J,), and ``points`` (K,), each with ``positions`` (J,) rad, ``velocities``
        (J,) rad/s, empty ``accelerations`` and ``effort``, and ``time_from_start``
        ``{"sec", "nanosec"}`` (``builtin_interfaces/msg/Duration``; nanosec in [0, 1e9)).
        """
        K = len(self.time_s)
        if self.rate_hz is not None:  # exact integer nanoseconds k * 1e9 / rate
            ns = [int(round(k * 1e9 / self.rate_hz)) for k in range(K)]
        else:
            ns = [int(round(float(t) * 1e9)) for t in self.time_s]
        vel = self.velocities
        points = []
        for k in range(K):
            sec, nsec = divmod(ns[k], 1_000_000_000)
            points.append({"positions": [float(a) for a in self.angles[k]],
                           "velocities": [] if vel is None else [float(v) for v in vel[k]],
                           "accelerations": [], "effort": [],
                           "time_from_start": {"sec": int(sec), "nanosec": int(nsec)}})
        return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                "joint_names": list(self.names), "points": points}

    def save_ros2(self, path) -> Path:
        """Write :meth:`to_ros2` as JSON (``.json``) or YAML (``.yaml``/``.yml``), atomically.

        The YAML file is the same JSON text under a comment line: JSON is YAML's flow style, so
        ``ros2 topic pub TOPIC trajectory_msgs/msg/JointTrajectory "$(cat FILE)"`` and any YAML
        loader read it (no YAML library needed to write it).

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        """
        text = json.dumps(self.to_ros2(), indent=1)
        if str(path).lower().endswith((".yaml", ".yml")):
            text = f"# {ROS2_TYPE} (JSON is valid YAML flow style); positions rad, velocities rad/s\n{text}"
        return write_text(path, text + "\n", name="--output")

    def save(self, path, format: str = "csv") -> Path:
        """Write in one of :data:`FORMATS` (``"ros2"``: see :meth:`save_ros2`).

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        format : str
            One of :data:`FORMATS`.
        """
        check_choice("format", format, FORMATS)
        return {"csv": self.save_csv, "json": self.save_json, "ros2": self.save_ros2}[format](path)

    def save_csv(self, path) -> Path:
        """CSV with a time column and one column per joint, in degrees (unit in the header).

        Written atomically (temporary file + rename): an interrupted write leaves no partial file.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        """
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["time_s"] + [f"{n}_deg" for n in self.names])
        for t, row in zip(self.time_s, np.degrees(self.angles)):
            w.writerow([f"{t:.6f}"] + [f"{a:.4f}" for a in row])
        return write_text(path, buf.getvalue(), name="--output")

    def save_json(self, path) -> Path:
        """JSON ``{"time_s": [...], "joints": [...], "angles_deg": [[...], ...]}``, written atomically.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        """
        return write_text(path, json.dumps({"time_s": self.time_s.tolist(), "joints": list(self.names),
                                            "angles_deg": np.degrees(self.angles).round(6).tolist()}),
                          name="--output")


def joint_commands(gait: Gait, settings: CommandSettings = CommandSettings()) -> JointCommands:
    """Sample the gait's joint angles (and velocities) for a position-controlled robot.

    J = 2N joints (``"pitch-yaw"``) or N (``"yaw"``). Velocities are the gait's phase rates
    (``Gait.rates``) times ``2 pi / period_s``; the pitch wave's by a central difference of step
    1e-6 rad in phase (truncation error ~1e-13 rad/s for unit amplitudes).

    Parameters
    ----------
    gait : Gait
        The gait.
    settings : CommandSettings
        Period, rate, cycles and joint layout.

    Returns
    -------
    JointCommands
        ``cycles * period_s * rate_hz + 1`` commands, from ``t = 0``.

    Examples
    --------
    >>> from omegaturn import Serpenoid
    >>> from omegaturn.export import CommandSettings, joint_commands
    >>> cmd = joint_commands(Serpenoid(n_joints=4, k=1.0, A=0.5),
    ...                      CommandSettings(period_s=2.0, rate_hz=10.0, layout="yaw"))
    >>> cmd.angles.shape, float(cmd.time_s[-1])
    ((21, 4), 2.0)
    """
    n = int(round(settings.period_s * settings.rate_hz * settings.cycles))
    t = np.arange(n + 1) / settings.rate_hz
    tau = np.mod(2 * np.pi * t / settings.period_s, 2 * np.pi)
    w = 2 * np.pi / settings.period_s
    yaw = gait.angles(tau)
    yaw_v = gait.rates(tau) * w
    N = gait.n_joints
    if settings.layout == "yaw":
        return JointCommands(t, yaw, tuple(f"yaw_{i}" for i in range(1, N + 1)), yaw_v, settings.rate_hz)
    pitch_fn = getattr(gait, "pitch_angles", None)
    if pitch_fn is not None:
        h = 1e-6
        pitch = pitch_fn(tau)
        pitch_v = (pitch_fn(tau + h) - pitch_fn(tau - h)) / (2 * h) * w
    else:
        pitch = pitch_v = np.zeros_like(yaw)
    out = np.empty((len(t), 2 * N))
    out[:, 0::2] = yaw
    out[:, 1::2] = pitch
    vel = np.empty_like(out)
    vel[:, 0::2] = yaw_v
    vel[:, 1::2] = pitch_v
    names = []
    for i in range(1, N + 1):
        names += [f"joint_{2 * i - 1:02d}_yaw_{i}", f"joint_{2 * i:02d}_pitch_{i}"]
    return JointCommands(t, out, tuple(names), vel, settings.rate_hz)


def check_joint_limits(cmds: JointCommands, robot, layout: str = "pitch-yaw") -> None:
    """Refuse (InputError, one line) joint commands beyond the robot's limits: each yaw joint against
    its own limit, every other joint (pitch) against the smallest (``theta_max``). What ``omegaturn
    export`` and the explorer's download send to servos passes through here.

    Parameters
    ----------
    cmds : JointCommands
        The commands (rad).
    robot : Robot
        Its joint limits.
    layout : {"pitch-yaw", "yaw"}
        ``CommandSettings.layout`` of the commands (``pitch-yaw``: the yaw joints in the columns
        0, 2, 4, ...).
    """
    import math
    angles = np.abs(np.asarray(cmds.angles, dtype=float))
    yaw = angles if layout == "yaw" else angles[:, 0::2]
    over = [i for i, (a, lim) in enumerate(zip(yaw.max(axis=0), robot.limits), 1) if a > lim + 1e-9]
    if over:
        j = over[0]
        raise InputError(f"gait: yaw joint {j} reaches {math.degrees(float(yaw[:, j - 1].max())):.1f} deg, beyond "
                         f"its limit {math.degrees(robot.limits[j - 1]):g} deg (theta_max_deg / joint_limits_deg); "
                         "refusing to export commands beyond the joint limit")
    peak = math.degrees(float(angles.max())) if angles.size else 0.0
    if peak > robot.theta_max_deg + 1e-9:  # a pitch joint: held to the robot's (smallest) limit
        raise InputError(f"gait: peak joint angle {peak:.1f} deg exceeds theta_max_deg {robot.theta_max_deg:g}; "
                         "refusing to export commands beyond the joint limit")
