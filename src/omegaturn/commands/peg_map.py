"""``omegaturn peg-map -o DIR``: turning and stuck rate over peg spacing x gait x seeded start poses
(MuJoCo; thousands of trials at full size, local processes or a Dask cluster)."""

from __future__ import annotations

import json

from ._common import (
    add_robot_file_arg,
    add_scheduler_arg,
    add_seed_arg,
    int_arg,
    names_arg,
    real_arg,
    quick_overrides,
    robot_spec_from_args,
    scheduler_from_args,
)

ORDER = 42

FILES = ("peg_map.json", "peg_map.png")


def register(sub):
    from .mujoco import _floats
    p = sub.add_parser("peg-map", help="turning and stuck rate over peg spacing x gait x start poses (MuJoCo)",
                       description="Open-loop MuJoCo trials of turning gaits in hexagonal peg boards: every gait x "
                                   "peg spacing x seeded start pose (the same poses for every gait and spacing). "
                                   "Writes DIR/peg_map.json and DIR/peg_map.png (never over a file it did not "
                                   "write); finished trials are cached in DIR/.cache. The full map (3 gaits x 9 "
                                   "spacings x 200 poses = 5400 trials) is meant for a cluster: --scheduler.")
    p.add_argument("-o", "--output", default="peg_map", metavar="DIR", help="output folder (default peg_map/)")
    p.add_argument("--gaits", type=names_arg("--gaits"), default=None, metavar="A,B",
                   help="gaits: omega, offset, geometric, frequency (default omega,offset,geometric)")
    p.add_argument("--spacings", type=_floats("spacings"), default=None, metavar="BL,BL",
                   help="peg spacings in body lengths (default 0.2 to 0.6 in steps of 0.05)")
    p.add_argument("--trials", type=int_arg("--trials", 1, 1_000_000), default=None, metavar="INT",
                   help="seeded start poses per gait and spacing (default 200)")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 1000), default=None, metavar="INT",
                   help="gait cycles per trial (default 2)")
    p.add_argument("--period-s", type=real_arg("--period-s", 0.0, 1000.0, lo_open=True), default=10.0,
                   metavar="S", help="gait period in seconds (default 10)")
    add_seed_arg(p, help="seed of the start poses")
    p.add_argument("--quick", action="store_true",
                   help="3 spacings (0.2, 0.4, 0.6), 8 poses, 1 cycle: 72 trials, about a minute on 2 cores")
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="INT",
                   help="local processes (default: all cores)")
    add_robot_file_arg(p, defaults_from_gait=False, note="; every gait runs with its joint count")
    add_scheduler_arg(p)
    p.add_argument("--no-progress", action="store_true", help="draw no progress bar")
    p.set_defaults(func=run)


def plot_peg_map(res):
    """Turning per cycle (mean +- standard error) and stuck rate vs peg spacing, one line per gait."""
    import matplotlib
    matplotlib.use("agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for g in res.config["gaits"]:
        rows = [r for r in res.rows if r["gait"] == g]
        sp = np.array([r["spacing_bl"] for r in rows])
        mean = np.array([np.nan if r["rotation_deg_per_cycle"] is None else abs(r["rotation_deg_per_cycle"])
                         for r in rows])
        se = np.array([np.nan if r["rotation_deg_per_cycle_std"] is None else
                       r["rotation_deg_per_cycle_std"] / max(1, r["n_used"]) ** 0.5 for r in rows])
        stuck = np.array([np.nan if r["stuck_rate"] is None else 100 * r["stuck_rate"] for r in rows])
        a.errorbar(sp, mean, yerr=se, marker="o", capsize=3, label=g)
        b.plot(sp, stuck, marker="o", label=g)
    c = res.config
    a.set(xlabel="peg spacing (body lengths)", ylabel="|turning| per cycle (deg), mean +- s.e.",
          title=f"{c['trials']} start poses x {c['cycles']} cycle(s) per point")
    b.set(xlabel="peg spacing (body lengths)", ylabel="stuck trials (%)", title="stuck rate", ylim=(-3, 103))
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    return fig


def run(args) -> int:
    from .._fsio import check_output_dir
    from .._jobs import Cache
    from ..report import OutputFolder
    from ._jobs_display import Display, interrupted
    from .mujoco import _require_sim
    _require_sim()
    from ..studies.peg_map import DEFAULT_GAITS, DEFAULT_SPACINGS_BL, peg_map
    quick_overrides(args, {"spacings": ("--spacings", DEFAULT_SPACINGS_BL), "trials": ("--trials", 200),
                           "cycles": ("--cycles", 2)})
    robot = robot_spec_from_args(args)
    folder = OutputFolder(args.output, name="output")
    folder.check(FILES)
    cache_dir = folder.path / ".cache"
    cache = Cache(check_output_dir(cache_dir, name="cache"))
    display = Display(quiet=args.no_progress)
    try:
        with scheduler_from_args(args) as scheduler:
            res = peg_map(gaits=args.gaits or DEFAULT_GAITS, spacings_bl=args.spacings,
                          trials=args.trials, cycles=args.cycles, period_s=args.period_s, seed=args.seed,
                          quick=args.quick, workers=args.workers, cache=cache, scheduler=scheduler, robot=robot,
                          progress=lambda d, t, n: display.progress(d, t, "peg map"), warn=display.warn)
    except KeyboardInterrupt:
        return interrupted(display, f"finished trials are cached in {cache_dir}; run the command again to go on")
    finally:
        display.close()
    folder.write_text("peg_map.json", json.dumps(res.to_dict(), indent=1))
    folder.figure("peg_map.png", plot_peg_map(res))
    print(f"{'gait':<10} {'spacing (BL)':>12} {'turning (deg/cycle)':>22} {'stuck':>7} {'trials':>7}")
    for r in res.rows:
        rot = "unstable" if r["rotation_deg_per_cycle"] is None else \
            f"{r['rotation_deg_per_cycle']:+8.1f} +- {r['rotation_deg_per_cycle_std']:.1f}"
        stuck = "-" if r["stuck_rate"] is None else f"{100 * r['stuck_rate']:.0f} %"
        print(f"{r['gait']:<10} {r['spacing_bl']:>12.2f} {rot:>22} {stuck:>7} {r['trials']:>7}")
    print(f"{res.config['n_trials']} trials in {res.timings_s['trials (wall)']:.0f} s; wrote "
          f"{folder.path / 'peg_map.json'} and {folder.path / 'peg_map.png'}")
    return 0
