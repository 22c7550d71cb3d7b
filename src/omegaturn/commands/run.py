"""``omegaturn run GAIT|SCHEDULE --port /dev/ttyUSB0 --servo xl430``: stream a gait or a schedule
to Dynamixel servos."""

from __future__ import annotations

ORDER = 16

import argparse

from .._signals import EXIT_INTERRUPTED, EXIT_TERMINATED
from ._common import add_robot_file_arg, int_arg, only_with, output_path, real_arg, robot_spec_from_args

EXIT_STOPPED = 4  # stopped for safety: a bus error or a watchdog trip (torque disabled)


def _ids_arg(text: str):
    """``1,2,3`` or ``1-16`` or a mix; each ID in 0..252, none twice (argparse adds "argument --ids: ")."""
    out = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if not (0 <= a <= 252 and 0 <= b <= 252):  # checked before the range is made
                    raise argparse.ArgumentTypeError(f"{part[:40]!r}: each ID is in 0..252")
                if b < a:
                    raise argparse.ArgumentTypeError(f"{part[:40]!r}: an empty range (write it low-high)")
                out += list(range(a, b + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:60]!r} is not a list like 1,2,3 or 1-16") from None
    if not out or any(not 0 <= i <= 252 for i in out):
        raise argparse.ArgumentTypeError("each ID is in 0..252")
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"ID {next(i for i in out if out.count(i) > 1)} is given twice; IDs must be different")
    return tuple(out)


def register(sub):
    p = sub.add_parser(
        "run", help="stream a gait or schedule to Dynamixel servos (Protocol 2.0), safely",
        description="Stream a gait file's joint commands (or a schedule file's, open loop, its whole length) to "
                    "Dynamixel X-series servos through the official "
                    "dynamixel-sdk (Protocol 2.0: GroupSyncWrite of Goal Position, GroupSyncRead of Present "
                    "Current and Position), joint 1 (head) on the first ID. Refuses trajectories beyond a "
                    "joint's own limit or the velocity limit before opening the port; homes slowly to the first "
                    "sample; clips every command to both limits; disables torque on the normal end, Ctrl-C, "
                    "any bus error and a watchdog trip. With --compliant the simulator's admittance "
                    "controller (eq. 6) runs on the measured torques after one open-loop calibration cycle. "
                    "Exit codes: 0 done, 2 bad input or port, 4 stopped for safety (bus error or watchdog; "
                    "torque disabled), 130 interrupted (torque disabled). Tested against the built-in "
                    "emulator (--emulate), not a physical robot.")
    p.add_argument("gait", help="gait file (JSON, angles in degrees) or schedule file (its whole length, "
                                "open loop; the commands `omegaturn export` writes for it)")
    p.add_argument("--port", metavar="DEV", help="serial port of the servo bus, e.g. /dev/ttyUSB0 "
                                                 "(not needed with --dry-run or --emulate)")
    p.add_argument("--servo", default="xl430", metavar="MODEL",
                   help="servo model: xl430 (XL430-W250, default), xm430 (XM430-W350), xm540 (XM540-W270); "
                        "ax12 is Protocol 1.0 only and refused; x8-9 (HEBI X8-9) is not a Dynamixel and refused")
    p.add_argument("--ids", type=_ids_arg, default=None, metavar="LIST",
                   help="servo IDs in joint order, head first, e.g. 1-16 or 3,4,5 (default 1..J)")
    p.add_argument("--rate-hz", type=real_arg("--rate-hz", 1.0, 1000.0), default=50.0,
                   metavar="HZ", help="command rate in Hz, 1 to 1000 (default 50)")
    p.add_argument("--rate", dest="rate_hz", type=real_arg("--rate", 1.0, 1000.0),
                   help=argparse.SUPPRESS)
    p.add_argument("--period-s", type=real_arg("--period-s", 0.0, 1e5, lo_open=True), default=10.0,
                   metavar="S", help="gait period in seconds (default 10); one cycle of a schedule")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 10000), default=1, metavar="INT",
                   help="gait cycles to run (default 1; a schedule sets its own length)")
    p.add_argument("--layout", choices=("pitch-yaw", "yaw"), default="pitch-yaw",
                   help="pitch-yaw: 2N servos, odd joints yaw (default); yaw: N yaw servos only")
    p.add_argument("--compliant", action="store_true",
                   help="run the admittance controller (eq. 6) on the measured joint torques (gait files only)")
    p.add_argument("--torque-reference", choices=("baseline", "raw"), default=None,
                   help="with --compliant: baseline (default; recorded in the calibration cycles) or raw")
    p.add_argument("--calibrate-cycles", type=int_arg("--calibrate-cycles", 1, 100), default=None, metavar="INT",
                   help="open-loop cycles recorded as the torque baseline with --compliant (default 1)")
    p.add_argument("--velocity-limit-dps", type=real_arg("--velocity-limit-dps", 0.0, 5000.0, lo_open=True),
                   default=None, metavar="DEG_S",
                   help="largest joint speed in deg/s (default: the servo's no-load speed at 12 V)")
    p.add_argument("--watchdog-ms", type=real_arg("--watchdog-ms", 0.0, 10000.0, lo_open=True), default=100.0,
                   metavar="MS", help="stop if a tick ends more than this after its deadline (default 100)")
    p.add_argument("--bus-watchdog-ms", type=real_arg("--bus-watchdog-ms", 0.0, 2540.0), default=500.0,
                   metavar="MS", help="the servos' own Bus Watchdog(98): stop by themselves after this long "
                                      "without a packet, e.g. if this program is killed (default 500; 0 = off; "
                                      "needs firmware v38+)")
    p.add_argument("--baud", type=int_arg("--baud", 9600, 10_500_000), default=1_000_000, metavar="INT",
                   help="baud rate (default 1000000)")
    p.add_argument("--latency-ms", type=real_arg("--latency-ms", 0.0, 1000.0), default=None, metavar="MS",
                   help="latency allowed for in the SDK's reply timeout (default 16, the SDK's; 100 with "
                        "--emulate); 1 suits a U2D2 whose latency_timer is set to 1")
    p.add_argument("--dry-run", action="store_true",
                   help="print the goal positions (ticks) that would be sent, without opening a port")
    p.add_argument("--emulate", action="store_true",
                   help="run against the built-in Protocol 2.0 emulator on a pseudo-terminal instead of --port")
    p.add_argument("--log", metavar="FILE", default=None,
                   help="write what was sent and measured (JSON: ticks, torques, timing, status)")
    add_robot_file_arg(p)
    p.set_defaults(func=run)


def _dry_run(plan, args):
    import math
    s, servo = plan.settings, plan.servo
    print(f"dry run: nothing is sent. {servo.name} ({servo.source}); IDs {','.join(map(str, plan.ids))}; "
          f"{s.rate_hz:g} Hz, {len(plan.commands.time_s)} ticks; goal = {servo.center_ticks} + "
          f"round(theta / {math.degrees(servo.rad_per_tick):.4f} deg); velocity limit "
          f"{math.degrees(plan.velocity_limit):.0f} deg/s")
    if args.compliant:
        print("dry run: --compliant needs measured torques; these are its commands with no external torque "
              "(the open-loop gait), after homing and the calibration cycle(s)")
    print("before the first row the runner ramps from the measured positions at "
          f"{math.degrees(s.homing_fraction * plan.velocity_limit):.0f} deg/s")
    print("time_s," + ",".join(f"id{i}" for i in plan.ids))
    for t, row in zip(plan.commands.time_s, plan.ticks):
        print(f"{t:.3f}," + ",".join(str(int(x)) for x in row))


def _check_flags(args) -> None:
    """The flags that need no file read: each refused in one line before anything runs."""
    from .._validate import InputError
    only_with(args, "torque_reference", "--torque-reference", "baseline", args.compliant, "--compliant")
    only_with(args, "calibrate_cycles", "--calibrate-cycles", 1, args.compliant, "--compliant")
    if args.log is not None:
        output_path(args.log, flag="--log", suffixes=(".json",))
    if not (args.dry_run or args.emulate) and not args.port:
        raise InputError("--port: required (the servo bus, e.g. /dev/ttyUSB0), or use --dry-run or --emulate")


def run(args) -> int:
    import math
    import sys

    from .._validate import InputError
    from ..control import AdmittanceSettings
    from ..hardware import BusEmulator, RunSettings, plan_run, run_gait, servo_model
    from ..io import load_gait
    from ..schedule import is_schedule_file

    _check_flags(args)
    servo = servo_model(args.servo, runnable=True)
    schedule = is_schedule_file(args.gait)
    if schedule and args.compliant:
        raise InputError("--compliant: not available for schedule files yet (they run open loop)")
    if schedule:
        from ..schedule import load_schedule
        sched, robot = load_schedule(args.gait)
    else:
        trajectory, robot = load_gait(args.gait)
    robot = robot_spec_from_args(args, robot)
    settings = RunSettings(rate_hz=args.rate_hz, period_s=args.period_s, cycles=args.cycles, layout=args.layout,
                           ids=args.ids, watchdog_margin_s=args.watchdog_ms / 1e3, baud=args.baud,
                           latency_ms=args.latency_ms if args.latency_ms is not None else (100.0 if args.emulate else 16.0),
                           calibrate_cycles=args.calibrate_cycles, bus_watchdog_s=args.bus_watchdog_ms / 1e3,
                           velocity_limit=None if args.velocity_limit_dps is None
                           else math.radians(args.velocity_limit_dps))
    control = AdmittanceSettings(compliant=bool(args.compliant), torque_reference=args.torque_reference)
    if schedule:  # the samples `omegaturn export SCHEDULE` writes (its whole length)
        from ..export import CommandSettings
        from ..schedule import schedule_commands
        trajectory = schedule_commands(sched, CommandSettings(period_s=settings.period_s, rate_hz=settings.rate_hz,
                                                        layout=settings.layout))
    plan = plan_run(trajectory, robot, servo, settings)
    if args.dry_run:
        _dry_run(plan, args)
        return 0

    def progress(done, total, note):
        sys.stderr.write(f"\r{note}: tick {done}/{total}")
        sys.stderr.flush()

    emu = None
    port = args.port
    if args.emulate:
        emu = BusEmulator(plan.ids, model_number=servo.model_number).start()
        port = emu.port_name
        print(f"emulated bus on {port} ({len(plan.ids)} servos, {servo.name})")
    try:
        result = run_gait(trajectory, robot, port=port, servo=servo, settings=settings, control=control,
                          progress=progress if sys.stderr.isatty() else None)
    finally:
        if emu is not None:
            emu.stop()
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    if args.log is not None:
        import json

        from .._fsio import write_text
        write_text(args.log, json.dumps(result.to_dict()) + "\n", name="--log")
    tm = result.timing()
    off = ("torque disabled on every servo" if not result.torque_off_unconfirmed else
           "torque-off sent, not confirmed by IDs " + ",".join(map(str, result.torque_off_unconfirmed)))
    if "rate_hz" in tm:
        print(f"{tm['ticks']} ticks at {tm['rate_hz']:.2f} Hz; period jitter {tm['period_jitter_std_ms']:.2f} ms "
              f"std, {tm['period_error_max_ms']:.2f} ms max; tick {tm['tick_mean_ms']:.2f} ms mean; "
              f"clipped joint-ticks: {result.position_clips} position, {result.velocity_clips} velocity")
    if result.status == "interrupted":  # Ctrl-C 130, SIGTERM 143, as every command
        sigterm = "SIGTERM" in result.message  # the runner's own words for the two
        sys.stderr.write(f"omegaturn: {'terminated (SIGTERM)' if sigterm else 'interrupted'} ({off})\n")
        return EXIT_TERMINATED if sigterm else EXIT_INTERRUPTED
    if result.status != "ok":
        sys.stderr.write(f"omegaturn: stopped: {result.message} ({off})\n")
        return EXIT_STOPPED
    print(f"done: {off}")
    return 0
