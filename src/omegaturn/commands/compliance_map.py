"""``omegaturn compliance-map -o DIR``: where compliance pays, as maps of the compliant / open-loop
omega turn in peg boards over servo stiffness x torque limit, peg spacing x servo class, the gains
of eq. 6 and peg friction (MuJoCo; cached, parallel)."""

from __future__ import annotations

ORDER = 42

import json

from ._common import (add_robot_file_arg, add_scheduler_arg, add_seed_arg, int_arg, names_arg, real_arg, robot_spec_from_args,
                      scheduler_from_args, warn_line)
from .mujoco import _floats, _require_sim, check_workers, progress_bar

RESULT = "compliance_map.json"
MAP_NAMES = ("servo", "spacing", "gains", "friction")


def register(sub):
    p = sub.add_parser("compliance-map", help="maps of compliant / open-loop turning in peg boards (MuJoCo)",
                       description="Compliant vs open-loop omega turn in peg boards, mapped over servo stiffness x "
                                   "torque limit (0.3 BL), peg spacing x servo class, the eq. 6 gains and peg "
                                   "friction: turning ratio, spread of both modes, wedging. JSON, one figure per map "
                                   "and a trial cache go to DIR. Default resolution ~610 trials of 3 cycles; "
                                   "--quick ~160 of 2.")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder (results, figures, cache); required")
    p.add_argument("--maps", type=names_arg("--maps"), default=MAP_NAMES,
                   help="maps to run (default servo,spacing,gains,friction)")
    p.add_argument("--quick", action="store_true", help="coarse grids, 3 trials of 2 cycles per cell")
    p.add_argument("--trials", type=int_arg("--trials", 1, 1000), default=None, help="trials per cell and mode (default 6; quick 3)")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 100), default=None, help="cycles per trial (default 3; quick 2)")
    add_seed_arg(p, help="seed of the start poses")
    g = p.add_argument_group("map axes (comma-separated)")
    g.add_argument("--kp-nm-per-rad", type=_floats("--kp-nm-per-rad"), default=None, help="servo map: stiffness")
    g.add_argument("--torque-limits-nm", type=_floats("--torque-limits-nm"), default=None,
                   help="servo map: torque limits")
    g.add_argument("--spacings-bl", type=_floats("--spacings-bl"), default=None, help="spacing map: peg spacings")
    g.add_argument("--servo-classes", type=names_arg("--servo-classes"), default=None,
                   help="spacing map: servo classes from default, ax12, xl430, xm430, xm540, "
                        "x8-9 (HEBI series-elastic) (default: all but x8-9)")
    g.add_argument("--torque-units-nm", type=_floats("--torque-units-nm"), default=None,
                   help="gains map: torque unit of eq. 6")
    g.add_argument("--damping-stiffness", type=_floats("--damping-stiffness"), default=None,
                   help="gains map: B = K (M = 1)")
    g.add_argument("--peg-friction", type=_floats("--peg-friction"), default=None, help="friction map: coefficients")
    g.add_argument("--map-spacing-bl", type=real_arg("--map-spacing-bl", 0.1, 2.0), default=None,
                   help="peg spacing of the servo, gains and friction maps (default 0.3)")
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, metavar="INT", help="parallel processes (default: all cores)")
    p.add_argument("--no-figures", action="store_true", help="JSON only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_robot_file_arg(p, defaults_from_gait=False, note="; the omega turn runs with its joint count")
    add_scheduler_arg(p)
    p.set_defaults(func=run)


_AXES = (("kp_nm_per_rad", "kp_nm_per_rad"), ("torque_limits_nm", "torque_limits_nm"),
         ("spacings_bl", "spacings_bl"), ("servo_classes", "servo_classes"), ("torque_units_nm", "torque_units_nm"),
         ("damping_stiffness", "damping_stiffness"), ("peg_friction", "peg_friction"),
         ("map_spacing_bl", "spacing_bl"), ("trials", "trials"), ("cycles", "cycles"))


def grid_from_args(args):
    """The :class:`~omegaturn.studies.compliance_map.MapGrid` of the flags (values checked there)."""
    from ..studies.compliance_map import QUICK_GRID, MapGrid
    base = QUICK_GRID if args.quick else MapGrid()
    changes = {field: getattr(args, flag) for flag, field in _AXES if getattr(args, flag) is not None}
    return base.with_(**changes)


def _check(args):
    """The output folder (an :class:`~omegaturn.report.OutputFolder`: it replaces only files it
    wrote itself) and the grid, checked before any physics runs."""
    from .._fsio import check_output_file
    from .._validate import InputError, show
    from ..report import OutputFolder
    if not args.output:
        raise InputError("output: give the output folder with -o/--output DIR")
    for m in args.maps:
        if m not in MAP_NAMES:
            raise InputError(f"--maps: {show(m)} is not one of {', '.join(MAP_NAMES)}")
    grid = grid_from_args(args)
    folder = OutputFolder(args.output, name="output")
    names = (RESULT,) + (() if args.no_figures else tuple(f"compliance_map_{m}.png" for m in args.maps))
    for name in names:
        check_output_file(folder.path / name, name="output")
    folder.check(names)
    return folder, grid


def run(args) -> int:
    _require_sim()
    from ..studies.compliance_map import compliance_map
    folder, grid = _check(args)
    out = folder.path
    workers = check_workers(args)
    robot = robot_spec_from_args(args)
    from ._common import cache_at
    cache = cache_at(out / "cache")  # before any trial, as the outputs
    with progress_bar("compliance map", enabled=not args.no_progress) as bar, scheduler_from_args(args) as scheduler:
        res = compliance_map(maps=args.maps, grid=grid, quick=args.quick, seed=args.seed, workers=workers,
                             progress=bar or False, cache=cache, scheduler=scheduler, robot=robot,
                             warn=warn_line)
    folder.write_text(RESULT, json.dumps(res.to_dict(), indent=1))
    if not args.no_figures:
        from ..sim.plots import save_figure
        for name, m in res["maps"].items():
            with folder.writing(f"compliance_map_{name}.png") as tmp:
                save_figure(plot_map(name, m), tmp)
    for name, m in res["maps"].items():
        print(f"map {name}:")
        for c in m["cells"]:
            print("  " + cell_line(c, list(m["axes"])))
    t = res["timings_s"]
    print(f"{t['trials']} trials ({t['distinct_trials']} distinct) in {t['simulation']:.0f} s; wrote {out / RESULT}")
    return 0


def _f(x, fmt):
    return "-" if x is None else format(x, fmt)


def cell_line(c, axes) -> str:
    """One text line for a map cell."""
    o, p = c["open_loop"], c["compliant"]
    where = ", ".join(f"{a}={c[a]}" for a in axes)
    return (f"{where}: open {_f(o['rotation_deg_per_cycle'], '.1f')} +- {_f(o['rotation_deg_per_cycle_std'], '.1f')}, "
            f"compliant {_f(p['rotation_deg_per_cycle'], '.1f')} +- {_f(p['rotation_deg_per_cycle_std'], '.1f')}, "
            f"ratio {_f(c['ratio'], '.2f')}, wedging {_f(o['wedging_fraction'], '.2f')}/{_f(p['wedging_fraction'], '.2f')}"
            f", stuck {o['n_stuck']}/{p['n_stuck']}, unstable {o['n_unstable']}/{p['n_unstable']}")


_PANELS = (("ratio", "compliant / open-loop turning"), ("std_ratio", "spread ratio (std compliant / open)"),
           ("open_loop.wedging_fraction", "wedging, open loop"), ("compliant.wedging_fraction", "wedging, compliant"))


def _value(c, key):
    v = c
    for k in key.split("."):
        v = v[k]
    return float("nan") if v is None else float(v)


def plot_map(name, m):
    """A 2 x 2 figure of one map: turning ratio, spread ratio and the wedging fraction of each mode."""
    import matplotlib.pyplot as plt
    import numpy as np
    axes = list(m["axes"])
    fig, axs = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    for ax, (key, title) in zip(axs.flat, _PANELS):
        if len(axes) == 1:
            x = m["axes"][axes[0]]
            ax.plot(x, [_value(c, key) for c in m["cells"]], "o-")
            ax.set_xlabel(axes[0])
            if key in ("ratio", "std_ratio"):
                ax.axhline(1.0, color="0.5", lw=0.8)
        else:
            ya, xa = m["axes"][axes[0]], m["axes"][axes[1]]
            z = np.array([_value(c, key) for c in m["cells"]]).reshape(len(ya), len(xa))
            lim = (0.5, 1.5) if key in ("ratio", "std_ratio") else (0.0, 1.0)
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="RdBu" if lim[0] else "viridis",
                           vmin=lim[0], vmax=lim[1])
            ax.set_xticks(range(len(xa)), [str(v) for v in xa])
            ax.set_yticks(range(len(ya)), [str(v) for v in ya])
            ax.set_xlabel(axes[1])
            ax.set_ylabel(axes[0])
            for (i, j), v in np.ndenumerate(z):
                dark = abs(v - 1.0) > 0.3 if lim[0] else v < 0.6  # white text on the dark end of the colour map
                ax.text(j, i, "-" if np.isnan(v) else f"{v:.2f}", ha="center", va="center", fontsize=8,
                        color="w" if dark and not np.isnan(v) else "k")
            fig.colorbar(im, ax=ax, shrink=0.8)
        ax.set_title(title)
    fig.suptitle(f"compliance map: {name} (peg board, MuJoCo)")
    return fig
