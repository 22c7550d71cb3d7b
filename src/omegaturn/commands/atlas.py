"""``omegaturn atlas -o atlas.json``: the turning atlas of a robot and medium."""

from __future__ import annotations

ORDER = 40

from ._common import (add_output_arg, add_robot_args, add_scheduler_arg, add_seed_arg, add_solver_args, int_arg,
                      cache_from_args, names_arg, output_path, real_arg, robot_from_args, scheduler_from_args, solver_settings,
                      warn_line)


def register(sub):
    p = sub.add_parser("atlas", help="turning per cycle, displacement and swept area against the amplitude scale",
                       description="Optimize the omega turn (and the geometric and offset turns) for a robot "
                                   "and medium, then scale each gait's amplitude from 0 to 1 and record the "
                                   "turning per cycle, displacement per cycle and swept area. Cached on disk. "
                                   "Exit 0: done; 2: bad input; 3: not converged.")
    add_output_arg(p, metavar="JSON", help="atlas file to write (.json)")
    p.add_argument("--figure", metavar="PNG", help="also write the atlas figure (.png, .pdf, .svg)")
    p.add_argument("--k-f", type=real_arg("--k-f", 0.0, 10.0), default=1.5, metavar="K",
                   help="forward-wave spatial frequency (default 1.5)")
    p.add_argument("--scales", type=int_arg("--scales", 2, 201), default=21, metavar="INT",
                   help="amplitude scales from 0 to 1 (default 21)")
    p.add_argument("--starts", type=int_arg("--starts", 1, 100000), default=None, metavar="INT",
                   help="optimizer random starts (default the optimizer's)")
    p.add_argument("--local", type=int_arg("--local", 1, 10000), default=None, metavar="INT",
                   help="starts refined locally (default the optimizer's)")
    p.add_argument("--kinds", type=names_arg("--kinds"), default=("omega", "geometric", "offset"),
                   metavar="LIST",
                   help="comma-separated curves: omega, geometric, offset (default all three)")
    p.add_argument("--mujoco-seeds", type=int_arg("--mujoco-seeds", 0, 100), default=0, metavar="INT",
                   help="also measure each curve's turning per cycle in MuJoCo (flat ground, this many seeded "
                        "trials of --mujoco-cycles cycles per scale; needs the sim extra); 'turn --for mujoco' "
                        "plans with it (default 0: not measured)")
    p.add_argument("--mujoco-cycles", type=int_arg("--mujoco-cycles", 1, 100), default=3, metavar="INT",
                   help="cycles per MuJoCo trial (default 3)")
    p.add_argument("--cache", default=".cache/omegaturn", metavar="DIR",
                   help="cache folder (default .cache/omegaturn; 'none' to disable)")
    add_seed_arg(p, help="seed of the optimizer's random starts")
    add_scheduler_arg(p)
    add_solver_args(p)
    g = p.add_argument_group("robot")
    add_robot_args(g, defaults_from_gait=False)
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from ..design import OptimizeSettings
    from ..media import parse_medium
    from ..planning import build_atlas

    output_path(args.output, suffixes=(".json",))
    cache = cache_from_args(args)
    if args.mujoco_seeds:
        from .mujoco import _require_sim
        _require_sim()
    if args.figure is not None:
        output_path(args.figure, flag="--figure", suffixes=(".png", ".pdf", ".svg"))
    kinds = args.kinds
    kw = {k: v for k, v in (("n_starts", args.starts), ("n_local", args.local)) if v is not None}
    robot = robot_from_args(args)
    with scheduler_from_args(args, workers_flag=False) as cluster:  # the optimizations' local runs go there
        if cluster is not None:
            kw["workers"] = max(1, min(1024, cluster.n_workers))
        atlas = build_atlas(robot, parse_medium(args.medium), k_f=args.k_f, scales=np.linspace(0, 1, args.scales),
                            kinds=kinds, optimizer=OptimizeSettings(**kw), solver=solver_settings(args),
                            seed=args.seed, cache=cache, warn=warn_line)
        if args.mujoco_seeds:
            from ..planning import calibrate_atlas
            atlas = calibrate_atlas(atlas, seeds=args.mujoco_seeds, cycles=args.mujoco_cycles,
                                    cache=cache, warn=warn_line)
    atlas.save(args.output)
    if args.figure is not None:
        from ..planning.plots import plot_atlas
        from ..plots import save_figure
        save_figure(plot_atlas(atlas), args.figure)
    for kind, c in atlas.curves.items():
        print(f"{kind:9s} turning per cycle at scale 1: {c.rotation_deg_per_cycle[-1]:+.2f} deg, "
              f"displacement {c.displacement_bl_per_cycle[-1]:.3f} BL, swept area {c.swept_area_bl2[-1]:.3f} BL^2, "
              f"monotone in the scale: {'yes' if c.monotone else 'NO'}")
        if c.mujoco is not None:
            print(f"{'':9s} MuJoCo at scale 1: {c.mujoco['mujoco_deg_per_cycle'][-1]:+.2f} deg per cycle "
                  f"(MuJoCo / quasi-static: {c.mujoco['ratio'][-1]:.3f} at scale 1, "
                  f"{min(c.mujoco['ratio']):.3f} to {max(c.mujoco['ratio']):.3f} over the scales)")
    print(f"wrote {args.output}")
    return 0
