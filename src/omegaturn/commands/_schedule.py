"""The schedule branch of ``omegaturn simulate`` (display code, so it lives with the commands;
``omegaturn.commands.simulate`` calls it when its input is a schedule file)."""

from __future__ import annotations

import json
import sys

__all__ = ["simulate_schedule_command", "mujoco_schedule_command"]


def mujoco_schedule_command(args, env, sim, model) -> int:
    """``omegaturn mujoco SCHEDULE.json``: open-loop seeded trials of the whole schedule; prints
    the heading change against the quasi-static prediction (--cycles is refused: the segments set it)."""

    from .._validate import InputError
    from ..quasistatic import NotConvergedError
    from ..schedule import load_schedule, simulate_schedule
    from ..schedule.mujoco_run import run_schedule_mujoco
    from .mujoco import OUTPUTS
    given = [name for dest, name in OUTPUTS if getattr(args, dest, None)]
    if given or args.compliant:
        raise InputError(f"{('--' + given[0]) if given else '--compliant'}: not available for schedule files yet "
                         "(open-loop trials with --json or the summary line)")
    sched, robot = load_schedule(args.gait)
    from ._common import robot_spec_from_args
    robot = robot_spec_from_args(args, robot)  # --robot, checked against the schedule's joints (was ignored)
    qs = simulate_schedule(sched, robot)
    if not qs.converged:
        raise NotConvergedError(qs.message)
    if not qs.resolved:  # the quasi-static prediction the trials are compared with depends on the step
        sys.stderr.write(f"omegaturn: warning: the quasi-static prediction is {qs.message}\n")
    rows = []
    for k in range(args.trials):
        r = run_schedule_mujoco(sched, robot, env, model=model, sim=sim, seed=args.seed + k)
        rows.append({"seed": args.seed + k, "stable": r.stable, "message": r.message,
                     "heading_change_deg": r.heading_change_deg if r.stable else None, "wall_s": r.wall_s})
    ok = [r["heading_change_deg"] for r in rows if r["stable"]]
    out = {"quasistatic_heading_change_deg": qs.heading_change_deg, "trials": rows,
           "mean_heading_change_deg": sum(ok) / len(ok) if ok else None,
           "mean_error_deg": (sum(ok) / len(ok) - qs.heading_change_deg) if ok else None,
           "environment": env.describe(), "period_s": sim.period_s}
    if args.json:
        print(json.dumps(out, indent=1))
    elif ok:
        print(f"MuJoCo ({env.NAME}, {len(ok)}/{len(rows)} stable trials, open loop): heading change "
              f"{out['mean_heading_change_deg']:+.2f} deg; quasi-static {qs.heading_change_deg:+.2f} deg "
              f"(difference {out['mean_error_deg']:+.2f} deg)")
    if not ok:
        from ..sim.stability import UnstableSimulationError
        raise UnstableSimulationError(f"all {len(rows)} MuJoCo trial(s) unstable: {rows[0]['message']}")
    return 0


def simulate_schedule_command(args) -> int:
    from ._common import robot_from_args, solver_settings
    from ..media import parse_medium
    from ..quasistatic import NotConvergedError
    from ..schedule import check_schedule, load_schedule, simulate_schedule

    if args.animate is not None:  # before any work
        from .._validate import InputError
        raise InputError("--animate: not available for schedule files yet; use --frames")
    sched, robot = load_schedule(args.gait)
    robot = robot_from_args(args, robot)
    res = simulate_schedule(sched, robot, parse_medium(args.medium), solver_settings(args))
    chk = check_schedule(sched, robot)
    m = res.metrics()
    m["constraints"] = chk.to_dict()
    if args.save is not None:
        from .._fsio import write_text
        write_text(args.save, json.dumps(res.to_dict(arrays=True), indent=1), name="--save")
    if args.frames is not None:
        from ..plots import save_figure
        from ..schedule.plots import plot_schedule
        save_figure(plot_schedule(res), args.frames)
    if args.json:
        print(json.dumps(m, indent=1))
    elif res.converged:
        p = m["final_pose"]
        print(f"schedule: {len(sched.segments)} segments, {sched.total_cycles:g} cycles")
        print(f"heading change: {m['heading_change_deg']:+.3f} deg (counter-clockwise positive)")
        print(f"final pose: x {p['x_bl']:+.3f} BL, y {p['y_bl']:+.3f} BL, heading {p['heading_deg']:+.2f} deg")
        print(f"joint-limit margin {chk.joint_limit_margin_deg:.2f} deg, min clearance "
              f"{chk.min_clearance_m * 100:.2f} cm (fine grid of {chk.n_grid} phases)")
    if not res.converged:
        raise NotConvergedError(res.message)
    if not res.resolved:  # its numbers depend on the time step: say so (they were printed silently)
        sys.stderr.write(f"omegaturn: warning: {res.message}\n")
    if not chk.ok:
        sys.stderr.write("omegaturn: warning: the schedule breaks the joint limit or collides with itself\n")
    return 0
