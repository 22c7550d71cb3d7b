"""``omegaturn simulate GAIT.json``: quasi-static motion of a gait file."""

from __future__ import annotations

ORDER = 10

import json
import sys

from ._common import (FIGURE_SUFFIXES, add_robot_args, add_solver_args, check_mp4_writer, int_arg, output_path,
                      robot_from_args, save_result)

ANIMATION_SUFFIXES = (".gif", ".mp4")


def register(sub):
    p = sub.add_parser("simulate", help="predict the motion of a gait with the quasi-static model",
                       description="Quasi-static motion of a gait file (section Experiment of the paper). "
                                   "Exit code 0: converged; 2: bad input; 3: the solver did not converge; "
                                   "130: interrupted.")
    p.add_argument("gait", help="gait file (JSON, angles in degrees; `omegaturn gaits` lists the keys) "
                                "or schedule file (format omegaturn-schedule/1; --cycles is then ignored)")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 10000), default=1, metavar="INT",
                   help="gait cycles to simulate (default 1)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--frames", metavar="PNG", help="write time-lapse frames of the body (.png, .pdf, .svg, .jpg)")
    p.add_argument("--animate", metavar="GIF", help="write a top-view animation (.gif, or .mp4 where ffmpeg exists)")
    p.add_argument("--save", metavar="FILE", help="write the full result: .npz (arrays) or .json")
    add_solver_args(p)
    g = p.add_argument_group("robot (overrides the gait file's robot keys)")
    add_robot_args(g, joints=False)
    p.set_defaults(func=run)


def _check_outputs(args):
    """Every output path is checked before any work, so a bad one costs nothing."""
    if args.save is not None:
        output_path(args.save, flag="--save", suffixes=(".json", ".npz"))
    if args.frames is not None:
        output_path(args.frames, flag="--frames", suffixes=FIGURE_SUFFIXES)
    if args.animate is not None:
        output_path(args.animate, flag="--animate", suffixes=ANIMATION_SUFFIXES)
        check_mp4_writer(args.animate, "--animate")


def _optimized_elsewhere(path, law) -> str | None:
    """What to say when the gait file records (``optimization.medium``, written by ``omegaturn
    optimize``) another medium than the one simulated: its rotation is then not the optimizer's."""
    from ..io import read_json_file
    rec = read_json_file(path, what="gait file").get("optimization")
    med = rec.get("medium") if isinstance(rec, dict) else None
    if not isinstance(med, dict) or not med:
        return None
    here = json.loads(json.dumps(law.describe()))
    if here == med:
        return None

    def name(d):
        preset = d.get("preset")
        return f"{d.get('medium')!s:.40}" + (f" ({preset!s:.40})" if preset else "")

    return (f"the gait was optimized in {name(med)} (its file's optimization.medium) and is simulated in "
            f"{name(here)}; give --medium to simulate it in the medium it was optimized for")


def run(args) -> int:
    from ..io import load_gait
    from ..media import parse_medium
    from ..quasistatic import NotConvergedError, simulate
    from ._common import solver_settings

    _check_outputs(args)
    from ..schedule import is_schedule_file
    if is_schedule_file(args.gait):  # a schedule file (issue 13): commands._schedule runs it
        from ._schedule import simulate_schedule_command
        return simulate_schedule_command(args)
    gait, robot = load_gait(args.gait)
    robot = robot_from_args(args, robot)
    law = parse_medium(args.medium)
    note = _optimized_elsewhere(args.gait, law)
    if note:
        sys.stderr.write(f"omegaturn: warning: {note}\n")
    res = simulate(gait, robot, law, solver=solver_settings(args), cycles=args.cycles)
    m = res.metrics()
    if args.save is not None:
        save_result(res, args.save, flag="--save")
    if args.frames is not None:
        from ..plots import plot_frames, save_figure
        save_figure(plot_frames(res), args.frames)
    if args.animate is not None:
        from ..plots import animate
        animate(res, args.animate)
    if args.json:
        print(json.dumps(m, indent=1))
    elif res.converged:
        print(f"rotation per cycle: {m['rotation_deg_per_cycle']:+.2f} deg (counter-clockwise positive)")
        print(f"displacement per cycle: {m['displacement_bl_per_cycle']:.3f} body lengths")
        print(f"max |joint angle|: {m['max_abs_joint_deg']:.1f} deg (limit {m['theta_max_deg']:.1f}), "
              f"self-collision: {'yes' if m['self_collision'] else 'no'} "
              f"(min clearance {m['min_clearance_m'] * 100:.1f} cm)")
    if not res.converged:
        raise NotConvergedError(res.message)
    if not res.resolved:  # its numbers depend on the time step (refine=False or max_steps): say so
        sys.stderr.write(f"omegaturn: warning: {res.message}\n")
    if not m["joint_limit_ok"]:
        sys.stderr.write("omegaturn: warning: the gait exceeds the joint limit theta_max\n")
    if m["self_collision"]:
        sys.stderr.write("omegaturn: warning: the body collides with itself during the cycle\n")
    return 0
