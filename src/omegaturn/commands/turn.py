"""``omegaturn turn --angle 135 -o turn.json``: a schedule that turns by a requested angle."""

from __future__ import annotations

import math

ORDER = 41

from ._common import (_ArgError, add_output_arg, add_robot_args, add_solver_args, int_arg, names_arg, only_with,
                      output_path, real_arg, robot_from_args, solver_settings)


def _angle_arg(text: str) -> float:
    """``--angle``: a number in [-36000, 36000] deg, not 0 (no turn to plan)."""
    from ..planning.turn import MIN_TURN_RAD  # the planner's own threshold, in radians
    v = real_arg("--angle", -36000.0, 36000.0, unit="deg")(text)
    if abs(math.radians(v)) < MIN_TURN_RAD:
        raise _ArgError(f"{v:g} needs no turn; give a non-zero angle in [-36000, 36000] deg, at least "
                        f"{math.degrees(MIN_TURN_RAD):.2g} deg in magnitude")
    return v


_angle_arg.__name__ = "number"


def register(sub):
    p = sub.add_parser("turn", help="a schedule that turns the robot by a requested angle",
                       description="Fewest whole cycles of a turning gait, then the smallest swept area (one "
                                   "cycle, or all, at a smaller amplitude), so that the simulated heading change "
                                   "(transitions included) equals --angle. The turning gait is --gait FILE, or "
                                   "the curves --kinds of --atlas FILE. Writes a schedule file (omegaturn "
                                   "simulate/mujoco/export read it). Exit 0: done; 2: bad input; 3: not converged.")
    p.add_argument("--angle", type=_angle_arg, required=True,
                   metavar="DEG", help="heading change in degrees, counter-clockwise positive (e.g. 135, -270)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--gait", metavar="JSON", help="turning gait file (full amplitude)")
    src.add_argument("--atlas", metavar="JSON", help="atlas file (omegaturn atlas); its --kinds curves are used")
    p.add_argument("--kinds", type=names_arg("--kinds"), default=None, metavar="LIST",
                   help="with --atlas: comma-separated curves that compete (fewest cycles, then smallest "
                        "swept area): omega, geometric, offset (default omega)")
    p.add_argument("--for", dest="plan_for", choices=("quasistatic", "mujoco"), default="quasistatic",
                   help="the simulator the schedule is made for: quasistatic (default), or mujoco (with "
                        "--atlas built with --mujoco-seeds: its measured MuJoCo turning per cycle)")
    p.add_argument("--forward", metavar="JSON",
                   help="forward gait file run for --forward-cycles before and after the turn (optional)")
    p.add_argument("--forward-cycles", type=int_arg("--forward-cycles", 1, 1000), default=1, metavar="INT",
                   help="cycles of the forward gait before and after (default 1)")
    p.add_argument("--blend-cycles", type=real_arg("--blend-cycles", 0.0, 1.0, lo_open=True), default=0.25,
                   metavar="C", help="length of each transition in cycles, in (0, 1] (default 0.25)")
    p.add_argument("--mujoco", choices=("open", "closed"), default=None,
                   help="also run the turn in MuJoCo on flat ground (10 s period): open = the schedule as "
                        "planned; closed = cycle by cycle on the measured heading; reports the error")
    p.add_argument("--trials", type=int_arg("--trials", 1, 100), default=None, metavar="INT",
                   help="MuJoCo trials (seeds 0..INT-1, each a random start heading; default 1)")
    add_output_arg(p, metavar="JSON", help="schedule file to write (.json)")
    p.add_argument("--figure", metavar="PNG", help="also write the path and heading figure")
    add_solver_args(p)
    g = p.add_argument_group("robot (overrides the gait file's robot keys)")
    add_robot_args(g, joints=False)
    p.set_defaults(func=run)


def _gaits(args):
    """(gaits, calibrations, robot) of --gait or --atlas/--kinds/--for."""
    from .._validate import InputError
    from ..io import load_gait, robot_from_dict
    from ..planning import load_atlas
    if args.gait is not None:
        if args.plan_for == "mujoco":
            raise InputError("--for: mujoco needs --atlas (built with --mujoco-seeds), not --gait")
        gait, robot = load_gait(args.gait)
        return [gait], [None], robot
    atlas = load_atlas(args.atlas)
    kinds = list(args.kinds)
    for k in kinds:
        if k not in atlas.curves:
            raise InputError(f"--kinds: the atlas has no {k!r} curve (it has {', '.join(atlas.curves)})")
    curves = [atlas.curves[k] for k in kinds]
    cals = [c.calibration for c in curves] if args.plan_for == "mujoco" else [None] * len(curves)
    if args.plan_for == "mujoco" and any(c is None for c in cals):
        raise InputError("--for: mujoco needs an atlas built with --mujoco-seeds (no MuJoCo calibration in it)")
    gaits = [c.gait() for c in curves]
    return gaits, cals, robot_from_dict(atlas.robot, gaits[0].n_joints)


def _mujoco(args, plan, gait, cal, robot) -> dict:
    """Run the turn in MuJoCo over --trials seeds: errors and the per-trial records."""
    import math

    import numpy as np

    from ..schedule import schedule_to_dict
    from ..schedule.mujoco_run import run_schedule_mujoco, turn_closed_loop_mujoco
    from ..sim import FlatGround
    env, trials = FlatGround(random_heading=True), []
    for seed in range(args.trials):
        if args.mujoco == "open":
            run = run_schedule_mujoco(plan.schedule, robot, env, seed=seed)
            rec = {"seed": seed, "cycles": plan.schedule.total_cycles,
                   "error_deg": run.heading_change_deg - args.angle if run.stable else None}
        else:
            run, sched, info = turn_closed_loop_mujoco(math.radians(args.angle), gait, robot, env, seed=seed,
                                                       blend=args.blend_cycles, calibration=cal)
            rec = {"seed": seed, "cycles": len(info["cycles"]), "error_deg": info["error_deg"] if run.stable else None,
                   "per_cycle": info["cycles"], "schedule_run": schedule_to_dict(sched)}
        rec.update(stable=run.stable, message=run.message)
        trials.append(rec)
    err = np.array([t["error_deg"] for t in trials if t["error_deg"] is not None])
    return {"mode": "open loop" if args.mujoco == "open" else "closed loop (cycle by cycle)",
            "environment": "flat, random start heading", "period_s": 10.0, "trials": trials,
            "stable": len(err) == len(trials),
            "mean_error_deg": float(err.mean()) if len(err) else None,
            "worst_error_deg": float(err[np.argmax(np.abs(err))]) if len(err) else None}


def run(args) -> int:
    import math
    import sys

    from ..io import load_gait
    from ..media import parse_medium
    from ..planning import turn_by_angle
    from ..schedule import Segment, save_schedule

    only_with(args, "kinds", "--kinds", ("omega",), args.atlas is not None, "--atlas")
    only_with(args, "trials", "--trials", 1, args.mujoco is not None, "--mujoco")
    output_path(args.output, suffixes=(".json",))
    if args.mujoco is not None:
        from .mujoco import _require_sim
        _require_sim()
    if args.figure is not None:
        output_path(args.figure, flag="--figure", suffixes=(".png", ".pdf", ".svg"))
    gaits, cals, robot = _gaits(args)
    robot = robot_from_args(args, robot)
    before = after = ()
    if args.forward is not None:
        fwd, _ = load_gait(args.forward)
        before = (Segment(fwd, args.forward_cycles, blend=args.blend_cycles, label="forward"),)
        after = (Segment(fwd, args.forward_cycles, blend=args.blend_cycles, label="forward"),)
    plan = turn_by_angle(math.radians(args.angle), gaits, robot, parse_medium(args.medium), solver_settings(args),
                         blend=args.blend_cycles, before=before, after=after, calibration=cals)
    record = plan.to_dict()
    if args.mujoco is not None:
        record["mujoco"] = _mujoco(args, plan, gaits[plan.gait_index], cals[plan.gait_index], robot)
    save_schedule(args.output, plan.schedule, robot, turn=record)
    if args.figure is not None:
        from ..plots import save_figure
        from ..schedule.plots import plot_schedule
        save_figure(plot_schedule(plan.result), args.figure)
    part = "" if plan.partial_scale is None else f", scale {plan.partial_scale:.3f}"
    print(f"turn {args.angle:+g} deg: {plan.schedule.total_cycles:g} cycles ({plan.layout}{part}), swept area "
          f"{record['swept_area_bl2']:.3f} BL^2; predicted ({plan.predicted_for}) heading change "
          f"{math.degrees(plan.achieved_rad):+.3f} deg (error {plan.error_deg:+.4f} deg; "
          f"{plan.fine_error_deg:+.4f} deg at twice the time steps)")
    if args.mujoco is not None:
        mj = record["mujoco"]
        if mj["stable"]:
            print(f"MuJoCo {mj['mode']}, {args.trials} trial(s): heading error mean {mj['mean_error_deg']:+.2f} deg, "
                  f"worst {mj['worst_error_deg']:+.2f} deg")
        else:  # no number from physics that went unstable: exit 3 (the turn itself is written)
            print(f"wrote {args.output}")
            why = [t['message'] for t in mj['trials'] if not t['stable']][0]
            sys.stderr.write(f"omegaturn: not converged: MuJoCo {mj['mode']}: unstable ({why})\n")
            return 3
    print(f"wrote {args.output}")
    return 0
