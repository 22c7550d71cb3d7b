"""``omegaturn plan --start X,Y,H --goal X,Y[,H] -o plan.json``: forward cycles and turns to a goal."""

from __future__ import annotations

ORDER = 42

from ._common import add_output_arg, add_robot_file_arg, add_solver_args, output_path, real_arg, warn_line


def _pose(flag, need_heading):
    def parse(text):
        from .._validate import InputError
        parts = text.split(",")
        if len(parts) not in ((3,) if need_heading else (2, 3)):
            raise InputError(f"{flag}: expected X,Y{',HEADING_DEG' if need_heading else '[,HEADING_DEG]'} "
                             f"(body lengths, degrees), got {text[:40]!r}")
        vals = []
        for name, p in zip(("X", "Y", "HEADING_DEG"), parts):
            vals.append(real_arg(f"{flag} {name}", -1000.0, 1000.0)(p.strip()))
        return tuple(vals) + ((None,) if len(vals) == 2 else ())
    return parse


def _env(text):
    from .._validate import InputError
    if text in ("flat", "rockpile"):
        return (text, None)
    if text.startswith("pegboard:"):
        return ("pegboard", real_arg("--env pegboard spacing_bl", 0.05, 10.0)(text.split(":", 1)[1]))
    raise InputError(f"--env: {text[:40]!r} is not flat, rockpile or pegboard:SPACING_BL (e.g. pegboard:0.8)")


def _turn_angles(text: str) -> tuple:
    """argparse type of ``--turn-angles-deg``: comma-separated angles in [1, 180] degrees."""
    parse = real_arg("--turn-angles-deg", 1.0, 180.0)
    return tuple(parse(a.strip()) for a in text.split(","))


def register(sub):
    p = sub.add_parser("plan", help="plan forward cycles and turns by angle to a goal among pegs",
                       description="A* on a state lattice of motion primitives (forward x1, x2, x4, x8 cycles; "
                                   "turns by angle from turn-by-angle, or --steered) whose swept links clear the "
                                   "pegs in the quasi-static prediction. Coordinates in body lengths, headings in degrees, "
                                   "of the mean frame. Writes a schedule file (omegaturn simulate/export read "
                                   "it) with the plan. Exit 0: planned; 2: bad input; 3: no plan (the reason "
                                   "is printed).")
    p.add_argument("--start", type=_pose("--start", True), required=True, metavar="X,Y,HEADING_DEG",
                   help="start pose of the mean frame: x, y in body lengths, heading in degrees")
    p.add_argument("--goal", type=_pose("--goal", False), required=True, metavar="X,Y[,HEADING_DEG]",
                   help="goal position (and heading, if given)")
    p.add_argument("--env", type=_env, default=("flat", None), metavar="ENV",
                   help="flat (default), pegboard:SPACING_BL (the hexagonal peg board of omegaturn mujoco) or "
                        "rockpile (planned as flat ground: the quasi-static model has no terrain; the rocks are in "
                        "the --mujoco run, a pile poured over start and goal)")
    p.add_argument("--peg-diameter-m", type=real_arg("--peg-diameter-m", 0.0, 1.0, lo_open=True), default=0.025,
                   metavar="M", help="peg diameter (default 0.025)")
    p.add_argument("--goal-tol-bl", type=real_arg("--goal-tol-bl", 0.0, 100.0, lo_open=True), default=0.25,
                   metavar="BL", help="position tolerance in body lengths (default 0.25)")
    p.add_argument("--heading-tol-deg", type=real_arg("--heading-tol-deg", 0.0, 180.0, lo_open=True),
                   default=22.5, metavar="DEG", help="heading tolerance when the goal has one (default 22.5)")
    p.add_argument("--weight", type=real_arg("--weight", 1.0, 100.0), default=1.0, metavar="W",
                   help="heuristic weight (1: cheapest path in the lattice; >1 faster, at most W times longer)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--gait", metavar="JSON", help="turning gait file (default the example omega turn)")
    src.add_argument("--atlas", metavar="JSON", help="atlas file (omegaturn atlas): turn with its omega turn")
    p.add_argument("--forward", metavar="JSON",
                   help="forward gait file (default serpenoid k 1.25, A 80 deg; with --mujoco k 0.75, A 50 deg, "
                        "whose MuJoCo motion agrees with the quasi-static model; in peg boards narrower than "
                        "0.6 BL the fastest serpenoid whose swept band fits between two rows of pegs)")
    p.add_argument("--turn-angles-deg", type=_turn_angles, default=None, metavar="LIST",
                   help="turn primitives, each both ways (default 45,90,135,180; 10,20,45,90 in peg boards "
                        "narrower than 0.6 BL)")
    p.add_argument("--steered", action="store_true",
                   help="turn with the curvature-steered forward serpenoid instead of --gait (a baseline)")
    p.add_argument("--resolution-bl", type=real_arg("--resolution-bl", 0.001, 1.0), default=None,
                   metavar="BL", help="lattice cell (default 0.1; 0.05 in peg boards narrower than 0.6 BL)")
    p.add_argument("--cache", default=".cache/omegaturn", metavar="DIR",
                   help="cache folder for the primitives (default .cache/omegaturn; 'none' to disable)")
    add_output_arg(p, metavar="JSON", help="plan file to write (a schedule file, .json)")
    p.add_argument("--mujoco", choices=("open", "closed"), default=None,
                   help="also run the plan in MuJoCo: open loop, or closed loop re-planning after every step "
                        "from the measured pose; prints success, errors, time to goal and peg contacts")
    p.add_argument("--figure", metavar="PNG", help="also write the path among the pegs")
    p.add_argument("--animate", metavar="GIF", help="also write a top-view animation of the plan (.gif)")
    add_robot_file_arg(p, default="the --gait file's robot, else uniform-9x14",
                       note="; a robot of other than 8 joints needs --gait and --forward of its joint count")
    add_solver_args(p)
    p.set_defaults(func=run)


def _turn_gait(args):
    """The turning gait and robot: --gait, --atlas's omega turn, or the default (None)."""
    from ..io import load_gait, robot_from_dict
    from ..robot import Robot
    if args.gait:
        return load_gait(args.gait)
    if not args.atlas:
        return None, Robot()
    from ..planning import load_atlas
    atlas = load_atlas(args.atlas)
    if "omega" not in atlas.curves:
        from .._validate import InputError
        raise InputError("--atlas: the atlas has no omega curve (build it with --kinds omega)")
    gait = atlas.omega.gait()
    return gait, robot_from_dict(atlas.robot, gait.n_joints)


def _primitives(args, robot, turn_gait, narrow, medium, solver):
    """The primitive set; in a narrow peg board the forward gait that fits its channels."""
    import math

    from ..io import load_gait
    from ..planning import build_primitives
    fwd = load_gait(args.forward)[0] if args.forward else None
    if fwd is None and not narrow and args.mujoco is not None:
        from ..planning.primitives import mujoco_forward_gait
        fwd = mujoco_forward_gait(robot)
        print(f"forward gait for MuJoCo execution: serpenoid k {fwd.k:g}, A {math.degrees(fwd.A):g} deg "
              "(the fastest whose MuJoCo motion agrees with the quasi-static model; docs/howto/plan_path.md)")
    if fwd is None and narrow:
        from ..planning.primitives import channel_forward_gait
        width = args.env[1] * robot.body_length_m * math.sqrt(3) / 2 - args.peg_diameter_m
        fwd, _ = channel_forward_gait(robot, width, medium, solver)
    angles = args.turn_angles_deg or _turn_angles("10,20,45,90" if narrow else "45,90,135,180")
    return build_primitives(robot, medium, solver, turn_gait=turn_gait, forward_gait=fwd, angles_deg=angles,
                            forward_cycles=(1, 2, 4, 8), steered=args.steered,
                            cache=args.cache, warn=warn_line)


def _check_pile(args, robot) -> None:
    """The MuJoCo run's rock pile covers start and goal: refuse, before any planning, one too large
    to pour (a goal 4 BL away asked for about 2900 rocks, named in the pile's own terms)."""
    import math

    from .._validate import InputError
    from ..planning.execute import PILE_MARGIN_BL, mujoco_environment
    L = robot.body_length_m
    start = (args.start[0] * L, args.start[1] * L, math.radians(args.start[2]))
    try:
        mujoco_environment({"kind": "rockpile"}, start, robot, (args.goal[0] * L, args.goal[1] * L))
    except InputError:
        from ..sim.rockpile import MAX_ROCKS, RockPile, rock_counts
        pile = RockPile()  # the run's rocks: the default ones
        fits = max(e / 100 for e in range(110, 2001)
                   if sum(rock_counts(pile.rock_diameter_bl, e / 100, pile.layers)) <= MAX_ROCKS)
        raise InputError(f"--goal: the MuJoCo run's rock pile reaches {PILE_MARGIN_BL:g} BL past start and goal, and "
                         f"more than {MAX_ROCKS} rocks cannot be poured: keep both within "
                         f"{fits - PILE_MARGIN_BL:.1f} BL of the origin") from None


def _at_goal_already(args, *, force: bool = False) -> None:
    """Refuse a start already at the goal (position, and heading if one is given), in one line."""
    import math

    from .._validate import InputError
    (sx, sy, sh), (gx, gy, gh) = args.start, args.goal
    dh = 0.0 if gh is None else abs((sh - gh + 180) % 360 - 180)
    if force or (math.hypot(sx - gx, sy - gy) <= args.goal_tol_bl and dh <= args.heading_tol_deg):
        raise InputError(f"--goal: the start is already at the goal (within --goal-tol-bl {args.goal_tol_bl:g}"
                         f"{'' if gh is None else f' and --heading-tol-deg {args.heading_tol_deg:g}'}); nothing to plan")


def _verified(plan, sched, robot, medium, solver, res, end) -> dict:
    """``plan.json``'s ``verified``: the whole schedule simulated from the start, and again at twice
    the steps per cycle (the time discretization's own error; no refinement, so exactly twice)."""
    import math
    from dataclasses import replace

    import numpy as np

    from ..quasistatic import NotConvergedError, SolverSettings, se2_compose
    from ..schedule import simulate_schedule
    L = robot.body_length_m
    k = 2 * res.steps_per_cycle
    fine = simulate_schedule(sched, robot, medium, replace(solver or SolverSettings(), n_steps=k, refine=False))
    if not fine.converged:
        raise NotConvergedError(f"plan: the check at {k} steps per cycle: {fine.message}")
    f = se2_compose(np.asarray(plan.poses[0]), fine.final_pose())
    return {"simulated_end_pose": {"x_bl": end[0] / L, "y_bl": end[1] / L, "heading_deg": math.degrees(end[2])},
            "max_difference_from_plan": float(np.max(np.abs(end - plan.poses[-1]))),
            "note": "the whole concatenated schedule simulated from the start pose",
            "fine": {"steps_per_cycle": k,
                     "end_pose": {"x_bl": f[0] / L, "y_bl": f[1] / L, "heading_deg": math.degrees(f[2])},
                     "position_difference_bl": float(np.hypot(*(f[:2] - end[:2])) / L),
                     "heading_difference_deg": float(math.degrees(f[2] - end[2]))}}


def _say_resolution(fine: dict, plan, L: float) -> None:
    """One line on the end pose at twice the steps; a warning where that moves it more than the gap."""
    import math
    print(f"at {fine['steps_per_cycle']} steps per cycle (twice): the end pose moves "
          f"{fine['position_difference_bl']:.4f} BL and {fine['heading_difference_deg']:+.3f} deg")
    drift_m = fine["position_difference_bl"] * L
    if math.isfinite(plan.min_clearance_m) and drift_m > plan.min_clearance_m:
        warn_line(f"the plan's end moves {drift_m * 100:.2f} cm at twice the time resolution, more than its "
                  f"{plan.min_clearance_m * 100:.2f} cm peg gap: its clearance rests on the resolution (try --steps)")


def run(args) -> int:
    import json
    import math
    import sys

    import numpy as np

    from ..media import parse_medium
    from ..planning import PlanNotFoundError, Scene, plan_path
    from ..quasistatic import se2_compose
    from ..schedule import save_schedule, simulate_schedule
    from ._common import cache_from_args, robot_spec_from_args, solver_settings

    if args.steered and args.gait is not None:
        from .._validate import InputError
        raise InputError("--gait: not with --steered (the steered turn bends the forward gait; --gait would be ignored)")
    output_path(args.output, suffixes=(".json",))
    if args.figure is not None:
        output_path(args.figure, flag="--figure", suffixes=(".png", ".pdf", ".svg"))
    if args.animate is not None:
        output_path(args.animate, flag="--animate", suffixes=(".gif",))
    args.cache = cache_from_args(args)  # its folder checked before any work
    turn_gait, robot = _turn_gait(args)
    robot = robot_spec_from_args(args, robot) if turn_gait is not None else (robot_spec_from_args(args) or robot)
    L = robot.body_length_m
    kind, spacing = args.env
    if kind == "rockpile":
        print("rock pile: planned as on flat ground (the quasi-static model has no terrain); the rocks are only "
              "in the MuJoCo run" + ("" if args.mujoco else " (--mujoco)"))
    scene = (Scene.flat() if kind in ("flat", "rockpile") else
             Scene.pegboard(robot, spacing, peg_diameter_m=args.peg_diameter_m,
                            extent_bl=max(6.0, 1.5 + max(abs(v) for v in args.start[:2] + args.goal[:2]))))
    medium, solver = parse_medium(args.medium), solver_settings(args)
    narrow = kind == "pegboard" and spacing < 0.6
    _at_goal_already(args)  # before the primitives are built (seconds)
    if kind == "rockpile" and args.mujoco is not None:
        _check_pile(args, robot)
    prims = _primitives(args, robot, turn_gait, narrow, medium, solver)
    res_bl = args.resolution_bl or (0.05 if narrow else 0.1)
    sx, sy, sh = args.start
    gx, gy, gh = args.goal
    try:
        plan = plan_path((sx * L, sy * L, math.radians(sh)), (gx * L, gy * L, None if gh is None else math.radians(gh)),
                         prims, scene, robot, goal_tol_m=args.goal_tol_bl * L,
                         heading_tol=math.radians(args.heading_tol_deg), weight=args.weight,
                         resolution_m=res_bl * L)
    except PlanNotFoundError as e:
        sys.stderr.write(f"omegaturn: no plan: {e}\n")
        return 3
    if not plan.primitives:  # (a schedule of no segment was refused with an internal message)
        _at_goal_already(args, force=True)
    sched = plan.schedule()
    res = simulate_schedule(sched, robot, medium, solver)
    if not res.converged:  # no end pose is printed or saved (exit 3)
        from ..quasistatic import NotConvergedError
        raise NotConvergedError(f"plan: the simulation of the whole planned schedule: {res.message}")
    end = se2_compose(np.asarray(plan.poses[0]), res.final_pose())
    d = plan.to_dict(robot)
    d["env"] = {"kind": kind, "spacing_bl": spacing, "peg_diameter_m": args.peg_diameter_m}
    d["verified"] = _verified(plan, sched, robot, medium, solver, res, end)
    save_schedule(args.output, sched, robot, plan=json.loads(json.dumps(d)))
    if args.figure is not None:
        from ..planning.plots import plot_plan
        from ..plots import save_figure
        save_figure(plot_plan(plan, res, scene, robot), args.figure)
    if args.animate is not None:
        from ..planning.plots import animate_plan
        animate_plan(plan, res, scene, robot, args.animate)
    clear = (f"min peg gap {plan.min_clearance_m * 100:.2f} cm" if math.isfinite(plan.min_clearance_m)
             else "no pegs")
    print(f"plan: {len(plan.primitives)} primitives, {plan.cycles:g} cycles, {plan.expansions} poses expanded "
          f"in {plan.time_s:.3f} s; {clear}")
    print(f"end pose (simulated): x {end[0] / L:+.3f} BL, y {end[1] / L:+.3f} BL, heading {math.degrees(end[2]):+.1f} deg")
    _say_resolution(d["verified"]["fine"], plan, L)
    print(f"wrote {args.output}")
    if args.mujoco is not None:
        env = {"kind": kind, "spacing_bl": spacing, "peg_diameter_m": args.peg_diameter_m}
        return _run_in_mujoco(args, plan, prims, scene, robot, env, res_bl * L)
    return 0


def _run_in_mujoco(args, plan, prims, scene, robot, env, resolution_m) -> int:
    """``--mujoco``: the plan run in MuJoCo; exit 3 (no numbers) when its physics went unstable."""
    import math
    import sys

    from ..planning.execute import run_planned_trial
    L = robot.body_length_m
    m = run_planned_trial(plan, prims, scene, robot, env, closed=args.mujoco == "closed",
                          goal_tol_m=args.goal_tol_bl * L, heading_tol=math.radians(args.heading_tol_deg),
                          plan_kw={"weight": args.weight, "resolution_m": resolution_m})
    if not m["stable"]:  # no errors or times of physics that went unstable (the plan is written)
        sys.stderr.write(f"omegaturn: not converged: the MuJoCo {args.mujoco}-loop run became unstable "
                         f"({m['message']}); the plan is in {args.output}\n")
        return 3
    print("mujoco " + args.mujoco + " loop: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                                         for k, v in m.items()))
    return 0
