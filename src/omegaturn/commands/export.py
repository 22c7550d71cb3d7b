"""``omegaturn export GAIT.json -o commands.csv``: joint commands for a real robot."""

from __future__ import annotations

ORDER = 15

import argparse

from ._common import add_output_arg, add_robot_file_arg, int_arg, output_path, real_arg, robot_spec_from_args

#: Output suffixes allowed for each --format.
FORMAT_SUFFIXES = {"csv": (".csv",), "json": (".json",), "ros2": (".json", ".yaml", ".yml")}
OUTPUT_SUFFIXES = (".csv", ".json", ".yaml", ".yml")


def register(sub):
    p = sub.add_parser("export", help="write time-stamped joint commands (CSV, JSON or a ROS 2 trajectory)",
                       description="Sample a gait file for a position-controlled pitch-yaw robot "
                                   "(odd joints yaw, even joints pitch, joint 1 at the head). Refuses "
                                   "gaits whose peak angle exceeds the robot's theta_max_deg. Formats: "
                                   "csv and json (degrees), ros2 (a trajectory_msgs/msg/JointTrajectory "
                                   "document in radians and rad/s, JSON or YAML, publishable unchanged; "
                                   "joint names joint_01_yaw_1, joint_02_pitch_1, ... or --joint-names).")
    p.add_argument("gait", help="gait file (JSON, angles in degrees) or schedule file (its whole length)")
    add_output_arg(p, metavar="FILE", help="output file: .csv, .json, or .yaml/.yml (ros2 only)")
    p.add_argument("--format", choices=("csv", "json", "ros2"), default=None,
                   help="csv (one column per joint), json, or ros2 (JointTrajectory); "
                        "default: from the file suffix (.yaml/.yml mean ros2)")
    p.add_argument("--period-s", type=real_arg("--period-s", 0.0, 1e5, lo_open=True), default=10.0,
                   metavar="S", help="gait period in seconds (default 10)")
    p.add_argument("--period", dest="period_s", type=real_arg("--period", 0.0, 1e5, lo_open=True),
                   help=argparse.SUPPRESS)
    p.add_argument("--rate-hz", type=real_arg("--rate-hz", 0.0, 1e4, lo_open=True), default=50.0,
                   metavar="HZ", help="command rate in Hz (default 50)")
    p.add_argument("--rate", dest="rate_hz", type=real_arg("--rate", 0.0, 1e4, lo_open=True),
                   help=argparse.SUPPRESS)
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 10000), default=None, metavar="INT",
                   help="gait cycles to write (default 1; not with a schedule file, whose segments set them)")
    p.add_argument("--layout", choices=("pitch-yaw", "yaw"), default="pitch-yaw",
                   help="pitch-yaw: all 2N joints (default); yaw: the N yaw joints only")
    p.add_argument("--joint-names", default=None, metavar="A,B,...",
                   help="comma-separated joint names (one per joint, head first), e.g. your URDF's")
    add_robot_file_arg(p)
    p.set_defaults(func=run)


def _format(args) -> str:
    from .._validate import InputError, show
    path = str(args.output).lower()
    fmt = args.format
    if fmt is None:
        fmt = "csv" if path.endswith(".csv") else ("json" if path.endswith(".json") else "ros2")
    if not path.endswith(FORMAT_SUFFIXES[fmt]):
        raise InputError(f"--output: {show(str(args.output))} must end with "
                         f"{' or '.join(FORMAT_SUFFIXES[fmt])} for --format {fmt}")
    return fmt


def run(args) -> int:
    import math

    from .._validate import InputError
    from ..export import CommandSettings, check_joint_limits, joint_commands
    from ..io import load_gait

    output_path(args.output, flag="--output", suffixes=OUTPUT_SUFFIXES)
    fmt = _format(args)
    from ..schedule import is_schedule_file
    if args.cycles is not None and is_schedule_file(args.gait):  # it was ignored: the whole schedule is written
        raise InputError("--cycles: not with a schedule file (its segments set the cycles)")
    settings = CommandSettings(period_s=args.period_s, rate_hz=args.rate_hz, cycles=args.cycles or 1,
                               layout=args.layout)
    n = settings.period_s * settings.rate_hz * settings.cycles
    if n > 10_000_000:
        raise InputError(f"--period-s x --rate-hz x --cycles: {n:.3g} samples; at most 1e7")
    if is_schedule_file(args.gait):  # a schedule file (issue 13): its whole length
        from ..schedule import load_schedule, schedule_commands
        sched, robot = load_schedule(args.gait)
        cmds = schedule_commands(sched, settings)
    else:
        gait, robot = load_gait(args.gait)
        cmds = joint_commands(gait, settings)
    if args.joint_names is not None:
        cmds = cmds.renamed([s.strip() for s in args.joint_names.split(",")])
    robot = robot_spec_from_args(args, robot)
    peak = math.degrees(float(abs(cmds.angles).max()))
    check_joint_limits(cmds, robot, settings.layout)
    cmds.save(args.output, fmt)
    print(f"wrote {args.output} ({fmt}): {len(cmds.time_s)} samples x {len(cmds.names)} joints, "
          f"peak {peak:.1f} deg")
    return 0
