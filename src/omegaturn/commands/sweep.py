"""``omegaturn sweep``: turning angle vs k_o for any robot, k_f, joint limit and medium."""

from __future__ import annotations

import argparse
import json

from ._common import add_scheduler_arg, add_seed_arg, int_arg, real_arg, scheduler_from_args

ORDER = 55


def register(sub):
    p = sub.add_parser("sweep", help="optimize and simulate the two-wave family over k_o for one condition",
                       description="Turning angle per cycle vs k_o (optimized gaits, quasi-static model) for "
                                   "a condition you name, plus the offset turn of eq. (5). Writes "
                                   "OUTPUT/sweep.json and OUTPUT/sweep.png (never over a file it did not "
                                   "write); finished conditions are cached in OUTPUT/.cache.")
    p.add_argument("--joints", type=int_arg("--joints", 3, 200), default=8, metavar="INT", help="number of yaw joints N (default 8)")
    p.add_argument("--k-f", type=real_arg("--k-f", 0.0, 10.0), default=1.5, help="forward-wave spatial frequency k_f (default 1.5)")
    p.add_argument("--theta-max-deg", type=real_arg("--theta-max-deg", 0.0, 180.0, lo_open=True, hi_open=True), default=90.0, metavar="DEG",
                   help="joint limit theta_max (deg, default 90)")
    p.add_argument("--theta-max", dest="theta_max_deg", type=float, help=argparse.SUPPRESS)
    p.add_argument("--k-o-max", type=real_arg("--k-o-max", 0.0, 10.0), default=1.5, help="largest k_o of the sweep (default 1.5)")
    p.add_argument("--link-length-m", type=real_arg("--link-length-m", 0.0, 10.0, lo_open=True), default=0.14, metavar="M", help="link length (m, default 0.14)")
    p.add_argument("--link-length", dest="link_length_m", type=float, help=argparse.SUPPRESS)
    p.add_argument("--link-width-m", type=real_arg("--link-width-m", 0.0, 10.0, lo_open=True), default=0.05, metavar="M", help="link width (m, default 0.05)")
    p.add_argument("--link-width", dest="link_width_m", type=float, help=argparse.SUPPRESS)
    from ._common import add_robot_file_arg
    add_robot_file_arg(p, defaults_from_gait=False)
    p.add_argument("--medium", default=None, metavar="SPEC",
                   help="force law: coulomb (default, hard ground), anisotropic, viscous, granular[:PRESET|FILE.csv]")
    p.add_argument("--quick", action="store_true", help="coarser k_o grid (step 0.5) and optimizer budget")
    p.add_argument("--method", choices=("direct", "height"), default="direct", help="gait optimizer (default direct)")
    add_seed_arg(p, help="seed of the optimizers' starts")
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="INT", help="processes (default: all cores)")
    p.add_argument("-o", "--output", default="sweep", metavar="DIR", help="output folder (default sweep/)")
    p.add_argument("--out", dest="output", help=argparse.SUPPRESS)
    p.add_argument("--no-progress", action="store_true", help="draw no progress bar")
    add_scheduler_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from .._fsio import check_output_dir
    from .._jobs import Cache
    from .._validate import check_int
    from ..media import parse_medium
    from ..report import OutputFolder, _curve_figure
    from ..studies.hard_ground import KoSweep, StudyConfig
    from ..studies.tasks import run_tasks
    from ._jobs_display import Display, interrupted
    parse_medium(args.medium)  # validate early: one-line error, exit 2
    rkw = {}
    if args.robot_spec is not None:  # --robot: its joints, limit and link sizes define the condition
        from ..robots import get_robot
        robot = get_robot(args.robot_spec)
        args.joints, args.theta_max_deg = robot.n_joints, robot.theta_max_deg
        args.link_length_m, args.link_width_m = robot.link_length_m, robot.link_width_m
        rkw["robot_json"] = json.dumps(robot.to_dict(), sort_keys=True)
    study = KoSweep(StudyConfig(quick=args.quick, method=args.method, seed=args.seed, medium=args.medium),
                    n_joints=args.joints, k_f=args.k_f, theta_max_deg=args.theta_max_deg, k_o_max=args.k_o_max,
                    link_length_m=args.link_length_m, link_width_m=args.link_width_m, **rkw)
    workers = None if args.workers is None else check_int("workers", args.workers, 1, 1024)
    folder = OutputFolder(args.output, name="output")
    folder.check(["sweep.json", "sweep.png"])
    cache = Cache(check_output_dir(folder.path / ".cache", name="cache"))
    tasks = study.tasks()
    display = Display(quiet=args.no_progress)
    try:
        with scheduler_from_args(args) as scheduler:
            rows = run_tasks(tasks, workers=workers, cache=cache, warn=display.warn, scheduler=scheduler,
                             progress=lambda d, t, n: display.progress(d, t, "sweep"))
    except KeyboardInterrupt:
        return interrupted(display, f"finished conditions are cached in {folder.path / '.cache'}")
    finally:
        display.close()
    summary = study.summarize(rows)
    folder.write_text("sweep.json", json.dumps(summary.to_dict(), indent=1))
    curves = summary.data["curves"]
    folder.figure("sweep.png", _curve_figure(curves, f"k_o sweep: N = {args.joints}, k_f = {args.k_f}, "
                                             f"theta_max = {args.theta_max_deg} deg", [], label_fmt="k_f = {}"))
    for p in curves.get(str(float(args.k_f)), []):
        v = p["abs_rotation_deg"]
        print(f"k_o = {p['k_o']:.2f}: {'infeasible/not converged' if v is None else f'{v:.1f} deg per cycle'}")
    off = summary.data["offset_eq5"]
    print(f"offset turn (eq. 5): {'—' if off is None else f'{off:.1f} deg per cycle'}")
    print(f"wrote {folder.path / 'sweep.json'} and {folder.path / 'sweep.png'}")
    return 0
