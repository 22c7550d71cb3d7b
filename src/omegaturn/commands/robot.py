"""``omegaturn robot show FILE|PRESET``: the chain a robot description gives, printed and drawn;
``omegaturn robot list``: the presets."""

from __future__ import annotations

ORDER = 85

import json


def register(sub):
    p = sub.add_parser("robot", help="show a robot (preset, robot file, MJCF or URDF) or list the presets",
                       description="Read a robot the way --robot does and print the chain understood: "
                                   "links (length, width, mass, modules) and yaw joints (limits), head "
                                   "first. Exit code 2 for a file that is not a serial snake chain.")
    s = p.add_subparsers(dest="robot_command", metavar="ACTION")
    show = s.add_parser("show", help="print (and draw with -o) the chain of FILE|PRESET",
                        description="Print the chain of a preset, a robot file (.json) or an MJCF/URDF "
                                    "file; -o draws it (.png, .pdf, .svg); --save writes it as a robot "
                                    "file (.json) or as MJCF (.xml).")
    show.add_argument("robot", metavar="FILE|PRESET", help="preset name, .json robot file, .xml (MJCF) or .urdf")
    show.add_argument("-o", "--output", metavar="PNG", help="draw the chain from above into this figure")
    show.add_argument("--save", metavar="FILE", help="write the robot as a robot file (.json) or MJCF (.xml)")
    show.add_argument("--json", action="store_true", help="print the robot keys as JSON")
    show.set_defaults(func=run_show)
    lst = s.add_parser("list", help="list the presets")
    lst.set_defaults(func=run_list)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_list(args) -> int:
    from ..robots import DEFAULT_PRESET, PRESETS, describe_robot, preset
    for name in PRESETS.names():
        r = preset(name)
        print(f"{name}{' (default)' if name == DEFAULT_PRESET else ''}: {describe_robot(r)[0]}")
    return 0


def run_show(args) -> int:
    from .._fsio import atomic_path, check_output_file, write_text
    from .._validate import InputError, show
    from ..plots import savefig_tight
    from ..robots import PRESETS, describe_robot, get_robot, import_robot, plot_robot

    if args.output is not None:
        check_output_file(args.output, name="--output")
        if not args.output.lower().endswith((".png", ".pdf", ".svg")):
            raise InputError(f"--output: {show(args.output)} must end with .png, .pdf or .svg")
    if args.save is not None:
        check_output_file(args.save, name="--save")
        if not args.save.lower().endswith((".json", ".xml")):
            raise InputError(f"--save: {show(args.save)} must end with .json or .xml")
    spec = args.robot
    notes, joints = (), ()
    if spec not in PRESETS and spec.lower().endswith((".xml", ".mjcf", ".urdf")):
        imp = import_robot(spec)
        robot, notes, joints = imp.robot, imp.notes, imp.joints
    else:
        robot = get_robot(spec)
    if args.json:
        print(json.dumps(robot.to_dict(), indent=1))
    else:
        print(f"{spec}:")
        for line in describe_robot(robot):
            print(line)
        if joints:
            print("  joints read: " + ", ".join(f"{j.name} ({j.kind}, link {j.link})" for j in joints))
        for n in notes:
            print(f"  note: {n}")
    if args.output is not None:
        import matplotlib
        matplotlib.use("Agg")
        fig = plot_robot(robot, title=str(spec))
        with atomic_path(args.output, name="--output") as tmp:
            savefig_tight(fig, tmp, fmt=args.output.rsplit(".", 1)[-1].lower(), dpi=120)
        print(f"wrote {args.output}")
    if args.save is not None:
        if args.save.lower().endswith(".json"):
            text = json.dumps(robot.to_dict(), indent=2) + "\n"
        else:
            from ..robots import robot_to_mjcf
            text = robot_to_mjcf(robot)
        write_text(args.save, text, name="--save")
        print(f"wrote {args.save}")
    return 0
