"""``omegaturn reproduce -o report/``: every study, side by side with the paper's numbers."""

from __future__ import annotations

import argparse
import time

from ._common import add_robot_file_arg, add_scheduler_arg, add_seed_arg, int_arg, robot_spec_from_args, scheduler_from_args

ORDER = 50


def register(sub):
    p = sub.add_parser("reproduce", help="run every study and write the reproduction report",
                       description="Run the paper's studies (cached, parallel) and write report/index.html, "
                                   "report/README.md and report/results.json. Files in the output folder that "
                                   "this command did not write are never replaced (the command refuses). "
                                   "Ctrl-C stops at once; finished jobs stay cached.")
    p.add_argument("-o", "--output", default="report", metavar="DIR", help="output folder (default report/)")
    p.add_argument("--out", dest="output", help=argparse.SUPPRESS)
    p.add_argument("--quick", action="store_true",
                   help="coarser grids and budgets (a couple of minutes); the report says it is quick")
    p.add_argument("--method", choices=("direct", "height"), default="direct", help="gait optimizer (default direct)")
    add_seed_arg(p, help="seed of every study")
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="INT", help="processes (default: all cores)")
    p.add_argument("--cache", default=None, metavar="DIR",
                   help="cache folder (default OUTPUT/.cache; keyed by each job and the code that computes it)")
    p.add_argument("--no-mujoco", action="store_true", help="skip the physics-engine studies")
    p.add_argument("--no-granular", action="store_true", help="skip the granular study")
    p.add_argument("--no-progress", action="store_true", help="draw no progress bars")
    add_robot_file_arg(p, defaults_from_gait=False,
                       note=". With --robot every study runs on that robot and the paper's rows then describe "
                            "it, not the paper's robot (the report's first line names it): the quasi-static "
                            "studies keep its links at each condition's joint count and limit (theta_max "
                            "60/75/90 deg, N = 6/7/8), the MuJoCo studies run it as it is")
    add_scheduler_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from .._fsio import check_output_dir
    from .._jobs import Cache
    from .._validate import check_int
    from ..report import OutputFolder, report_files, write_report
    from ..studies.reproduce import reproduce
    from ._jobs_display import Display, interrupted
    # Every check before any work: the folder, every file the report may write, the cache folder.
    workers = None if args.workers is None else check_int("workers", args.workers, 1, 1024)
    robot = robot_spec_from_args(args)
    folder = OutputFolder(args.output, name="output")
    folder.check(report_files(mujoco=not args.no_mujoco, granular=not args.no_granular))
    cache_dir = Path(args.cache) if args.cache else folder.path / ".cache"
    cache = Cache(check_output_dir(cache_dir, name="cache"))
    display = Display(quiet=args.no_progress)
    t0 = time.perf_counter()
    try:
        with scheduler_from_args(args) as scheduler:
            result = reproduce(quick=args.quick, method=args.method, seed=args.seed, workers=workers, cache=cache,
                               progress=display.progress, warn=display.warn, mujoco=not args.no_mujoco,
                               granular=not args.no_granular, scheduler=scheduler, robot=robot,
                               robot_name=args.robot_spec)
        display.close()
        result.timings_s["total"] = time.perf_counter() - t0
        index = write_report(result, folder)
    except KeyboardInterrupt:
        return interrupted(display, f"finished jobs are cached in {cache_dir}; run the command again to go on")
    finally:
        display.close()
    filled = sum(r.simulated_deg is not None for r in result.rows)
    print(f"wrote {index} ({result.config['mode']}; robot {result.config['robot_name']}; {filled} of "
          f"{len(result.rows)} paper rows "
          f"simulated, {result.timings_s['total']:.0f} s)")
    for c in result.claims:
        mark = {True: "holds", False: "does NOT hold", None: "not checked"}[c.holds]
        print(f"  claim {mark}: {c.claim}")
    return 0
