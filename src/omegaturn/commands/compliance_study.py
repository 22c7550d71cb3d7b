"""``omegaturn compliance-study -o DIR``: open-loop vs compliant omega turn in peg boards, and the
turning gaits on a rock pile (MuJoCo; cached, parallel)."""

from __future__ import annotations

ORDER = 41

import argparse
import json

from ._common import (add_robot_file_arg, add_scheduler_arg, add_seed_arg, int_arg, quick_overrides, robot_spec_from_args,
                      scheduler_from_args, warn_line)

from .mujoco import (_floats, _require_sim, add_control_args, add_sim_args, check_workers, control_from_args,
                     model_from_args, progress_bar, sim_from_args)

#: Files written into the output folder (besides the trial cache).
RESULT = "compliance_study.json"
FIGURES = ("compliance_pegboard.png", "terrain.png", "compliant_amplitudes.png", "compliant_pegboard.png",
           "compliant_pegboard.gif")


def register(sub):
    p = sub.add_parser("compliance-study", help="compliant vs open-loop omega turn in peg boards; rock pile (MuJoCo)",
                       description="The paper's compliant omega turn experiments in MuJoCo: peg boards of several "
                                   "spacings (open loop and compliant), and a rock pile vs hard ground for the omega, "
                                   "offset and geometric turns. Results, figures and a trial cache go to DIR.")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder (results, figures, cache); required")
    p.add_argument("--out", dest="output", help=argparse.SUPPRESS)  # old spelling
    p.add_argument("--spacings-bl", dest="spacings", type=_floats("--spacings-bl"), default=None,
                   help="peg spacings in body lengths, comma-separated (default 0.2,0.3,0.4,0.5,0.6)")
    p.add_argument("--spacings", dest="spacings", type=_floats("--spacings-bl"), help=argparse.SUPPRESS)
    p.add_argument("--trials", type=int_arg("--trials", 1, 100000), default=None, help="trials per spacing and mode (default 10)")
    p.add_argument("--rock-trials", type=int_arg("--rock-trials", 1, 100000), default=None, help="trials per gait on rock pile / hard ground (default 20; 4 with --quick)")
    p.add_argument("--cycles", type=int_arg("--cycles", 1, 10000), default=None, help="cycles per trial (default 3)")
    add_seed_arg(p, help="seed of the trials' start poses and rocks")
    p.add_argument("--quick", action="store_true", help="3 spacings, 4 trials of 2 cycles")
    p.add_argument("--no-figures", action="store_true", help="skip the figures and the animation")
    add_sim_args(p)
    add_robot_file_arg(p, defaults_from_gait=False, note="; every gait runs with its joint count")
    add_scheduler_arg(p)
    add_control_args(p)
    p.set_defaults(func=run)


def _check_outputs(args):
    """The output folder (an :class:`~omegaturn.report.OutputFolder`: it replaces only files it
    wrote itself), with every file the command will write in it checked before any physics runs."""
    from .._fsio import check_output_file
    from .._validate import InputError
    from ..report import OutputFolder
    if not args.output:
        raise InputError("output: give the output folder with -o/--output DIR")
    folder = OutputFolder(args.output, name="output")
    names = (RESULT,) + (() if args.no_figures else FIGURES)
    for name in names:
        check_output_file(folder.path / name, name="output")
    folder.check(names)
    return folder


def _figures(args, res, folder, sim, model, control, robot=None):
    from ..sim.environments import PegBoard
    from ..sim.plots import animate_trial, plot_amplitudes, plot_compliance_study, plot_terrain_comparison
    from ..sim.plots import plot_trial, save_figure
    from ..sim.trial import run_trial
    from ..sim.trials import trial_seeds
    from ..studies.compliance import study_gaits
    def figure(name, fig):
        with folder.writing(name) as tmp:
            save_figure(fig, tmp)

    figure("compliance_pegboard.png", plot_compliance_study(res))
    figure("terrain.png", plot_terrain_comparison(res))
    omega, robot = study_gaits(robot)["omega"]
    sp = 0.3 if 0.3 in res["config"]["spacings_bl"] else res["config"]["spacings_bl"][0]
    example = run_trial(omega, robot, PegBoard(spacing_bl=sp), model=model,
                        sim=sim.with_(cycles=res["config"]["cycles"]), control=control,
                        seed=trial_seeds(args.seed, 1)[0])
    figure("compliant_amplitudes.png", plot_amplitudes(example))
    figure("compliant_pegboard.png", plot_trial(example))
    with folder.writing("compliant_pegboard.gif") as tmp:
        animate_trial(example, tmp, max_frames=90)


def run(args) -> int:
    _require_sim()
    from ..studies.compliance import compliance_study
    quick_overrides(args, {"spacings": ("--spacings-bl", (0.2, 0.3, 0.4, 0.5, 0.6)), "trials": ("--trials", 10),
                           "cycles": ("--cycles", 3)})
    robot = robot_spec_from_args(args)
    folder = _check_outputs(args)
    out = folder.path
    workers = check_workers(args)
    sim = sim_from_args(args, args.cycles)
    model = model_from_args(args)
    control = control_from_args(args, True)
    from ._common import cache_at
    cache = cache_at(out / "cache")  # before any trial, as the outputs
    with progress_bar("compliance study", enabled=not args.no_progress) as bar, \
            scheduler_from_args(args) as scheduler:
        res = compliance_study(spacings_bl=args.spacings, trials=args.trials, cycles=args.cycles, seed=args.seed,
                               workers=workers, quick=args.quick, progress=bar or False,
                               cache=cache, rock_trials=args.rock_trials, control=control,
                               settings=sim, model=model, scheduler=scheduler, robot=robot, warn=warn_line)
    folder.write_text(RESULT, json.dumps(res.to_dict(), indent=1))
    if not args.no_figures:
        _figures(args, res, folder, sim, model, control, robot)
    print(f"{'spacing (BL)':>12} {'open loop (deg/cycle)':>24} {'compliant':>18} {'ratio':>7} {'stuck o/c':>10}")
    for r in res["ratios"]:
        ratio = "-" if r["ratio_compliant_to_open_loop"] is None else f"{r['ratio_compliant_to_open_loop']:.2f}"
        print(f"{r['spacing_bl']:>12.2f} {r['open_loop_deg']:>15.1f} +- {r['open_loop_std_deg']:<5.1f}"
              f" {r['compliant_deg']:>9.1f} +- {r['compliant_std_deg']:<5.1f} {ratio:>7}"
              f" {r['open_loop_stuck']:>4}/{r['compliant_stuck']}")
    print("terrain:")
    for r in res["terrain"]:
        if r.get("rotation_deg_per_cycle") is None:
            print(f"  {r['gait']:<10} {r['environment']:<12} {r['mode']:<10} not simulated: {r['reason']}")
        else:
            print(f"  {r['gait']:<10} {r['environment']:<12} {r['mode']:<10} {r['rotation_deg_per_cycle']:+7.1f} +- "
                  f"{r['rotation_deg_per_cycle_std']:.1f} deg/cycle, stuck {r['stuck_trials']}/{r['trials']}"
                  + (f", unstable {r['n_unstable']} (left out)" if r.get("n_unstable") else ""))
    for c in res["claims"]:
        h = {True: "holds", False: "does not hold", None: "not tested"}[c["holds"]]
        print(f"  claim: {c['claim']}: {h}")
    print(f"wrote {out / RESULT}")
    return 0
