"""``omegaturn optimize``: two-wave gait of maximal turning under the joint limit and self-collision.

The output path is checked before the search starts; the best verified-feasible gait found so far
is written to it (atomically) after the start population and after each improving local run (or
accepted height-method step), so
an interrupted search (Ctrl-C) keeps its best gait; the finished search overwrites it with the
result. No feasible gait: exit 3 and no file. Bad input: one line, exit 2.
"""

from __future__ import annotations

ORDER = 45

import json
import sys

from .._validate import InputError, check_int
from ._common import add_scheduler_arg, add_seed_arg, add_solver_args, int_arg, real_arg, scheduler_from_args, solver_settings
from .heightmap import add_output_arg, add_robot_args, joints_from_args, output_path, robot_from_args


def register(sub):
    p = sub.add_parser("optimize", help="optimize a two-wave gait for turning (joint limit, no self-collision)",
                       description="Maximize the turning angle per cycle of the two-wave template "
                                   "(eq. 1 with eq. 4) under the joint limit and without self-collision "
                                   "at every instant. Writes a gait file that `omegaturn simulate` reads, "
                                   "with an 'optimization' section (objective, history, margins, time); "
                                   "the best gait so far is written as the search goes.")
    add_robot_args(p, defaults_from_gait=False)
    p.add_argument("--family", default="two-wave", help="gait family to search (default two-wave, the only one)")
    p.add_argument("--method", default="direct", choices=("direct", "height"),
                   help="direct (default: multi-start SLSQP on the integrated rotation) or height "
                        "(the paper's iterative height-function method)")
    add_seed_arg(p, help="seed of the random starts")
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=None, help="processes for the local runs (default 1)")
    p.add_argument("--starts", type=int_arg("--starts", 1, 100000), default=None, help="starts, a scrambled Sobol set, every one screened (default 48; 96 in a granular medium)")
    p.add_argument("--local", type=int_arg("--local", 1, 10000), default=None, help="screened starts refined at full resolution, at most --starts (default 4; 6 in a granular medium)")
    p.add_argument("--min-joint-margin-deg", type=real_arg("--min-joint-margin-deg", 0.0, 180.0), default=None, metavar="DEG",
                   help="required margin to the joint limit at every instant (default 0)")
    p.add_argument("--min-clearance-m", type=real_arg("--min-clearance-m", 0.0, 1.0), default=None, metavar="M",
                   help="required self-collision clearance at every instant (default 0)")
    p.add_argument("--predictions", action="store_true",
                   help="also compute the height-function predictions on the three sub-shape spaces "
                        "(64 x 64 each, about a second)")
    add_output_arg(p, "JSON", "gait file to write (the best gait so far while searching)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the optimization record as JSON")
    add_solver_args(p)
    add_scheduler_arg(p)
    p.set_defaults(func=run)


def _settings(args):
    import math

    from ..design import OptimizeSettings
    kw = {"workers": 1 if args.workers is None else check_int("workers", args.workers, 1, 1024)}
    if args.starts is not None:
        kw["n_starts"] = check_int("starts", args.starts, 1, 100000)
    if args.local is not None:
        kw["n_local"] = check_int("local", args.local, 1, 10000)
    if args.min_joint_margin_deg is not None:
        kw["min_joint_margin"] = math.radians(args.min_joint_margin_deg)
    if args.min_clearance_m is not None:
        kw["min_clearance_m"] = args.min_clearance_m
    if args.predictions:
        kw["prediction_grid"] = 64
    return OptimizeSettings(**kw)


def _progress_bar(args):
    """(progress callback, close) of a bar drawn on stderr from the search's first report on (so
    that bad input found before the search starts gets its one line and no bar), or (None, None)."""
    if args.no_progress:
        return None, None
    bars: list = []

    def progress(done, total, note):
        if not bars:
            from tqdm import tqdm
            bars.append(tqdm(total=total, desc=f"optimize ({args.method})", unit="step", file=sys.stderr,
                             leave=False))
        bar = bars[0]
        bar.total = total
        bar.n = done
        bar.set_postfix_str(note, refresh=False)
        bar.refresh()

    def close():
        for bar in bars:
            bar.close()

    return progress, close


def _writer(path, robot, args, written: list):
    """Checkpoint callback: the best gait so far, written atomically with a provisional record."""
    from ..design.two_wave import gait_file_dict
    from .._fsio import write_text

    def checkpoint(gait, objective, note):
        import math
        rec = {"provisional": True, "note": f"best so far ({note}); the search had not finished",
               "objective_deg": math.degrees(objective), "method": args.method, "seed": args.seed}
        write_text(path, json.dumps(gait_file_dict(gait, robot, rec), indent=2) + "\n")
        written.append(note)

    return checkpoint


def _print_summary(res, args):
    m = res.margins
    print(f"rotation per cycle: {res.objective_deg:+.2f} deg (its magnitude maximized; "
          f"counter-clockwise positive)")
    print(f"feasible: yes (joint-limit margin {m['joint_limit_margin_deg']:.3f} deg, "
          f"self-collision clearance {1000 * m['self_collision_clearance_m']:.2f} mm)")
    print(f"converged: {'yes' if res.converged else 'no'} ({res.message})")
    for s, d in res.predictions.items():
        if d["predicted_deg"] is not None:
            print(f"  surface integral on {{{s}}}: predicted {d['predicted_deg']:+.2f} deg")
    print(f"method {res.method}, seed {res.seed}, {res.n_evaluations} gaits simulated in {res.time_s:.1f} s "
          f"(best from start {res.selected_start} of {res.n_starts})")
    print(f"wrote {args.output}")


def budget_for(optimizer, law, *, starts_given: bool = False, local_given: bool = False):
    """The settings for ``law``: a medium without the closed-form gradient (granular RFT) takes the
    granular study's full budget (96 starts, every one screened, 6 full runs:
    :data:`omegaturn.studies.tasks.IMPLICIT_MEDIUM_BUDGET`; with 48 starts one seed of five left
    the k_o = 0 turn 4 deg low, docs/concepts/optimizer.md), except the counts the user gave."""
    import dataclasses

    from ..studies.tasks import IMPLICIT_MEDIUM_BUDGET
    if getattr(law, "closed_form", "") == "isotropic-coulomb":
        return optimizer
    kw = dict(IMPLICIT_MEDIUM_BUDGET)
    if starts_given:
        kw.pop("n_starts")
        kw["n_screen"] = optimizer.n_starts
    if local_given:
        kw.pop("n_local")
    return dataclasses.replace(optimizer, **kw)


def run(args) -> int:
    from ..design import FAMILIES, optimize_two_wave
    from ..media import parse_medium

    FAMILIES.get(args.family)  # one line listing the families when unknown
    robot = robot_from_args(args, n_joints=joints_from_args(args))
    optimizer = _settings(args)
    seed = check_int("seed", args.seed, 0, 2 ** 63 - 1)
    k_f = 1.5 if args.k_f is None else args.k_f
    k_o = 1.0 if args.k_o is None else args.k_o
    law = parse_medium(args.medium)
    optimizer = budget_for(optimizer, law, starts_given=args.starts is not None, local_given=args.local is not None)
    if optimizer.n_local > optimizer.n_starts:  # each local run refines a start: 100 of 48 ran 48, silently
        raise InputError(f"--local: {optimizer.n_local} local runs need as many starts; at most {optimizer.n_starts} "
                         f"(--starts {optimizer.n_starts})")
    solver = solver_settings(args)
    output_path(args)
    written: list = []
    progress, close_bar = _progress_bar(args)
    try:
        with scheduler_from_args(args) as cluster:  # the direct method's local runs go to the cluster
            if cluster is not None:
                import dataclasses
                optimizer = dataclasses.replace(optimizer, workers=max(1, min(1024, cluster.n_workers)))
            res = optimize_two_wave(robot, k_f=k_f, k_o=k_o, medium=law, method=args.method, seed=seed,
                                    optimizer=optimizer, solver=solver, progress=progress,
                                    checkpoint=_writer(args.output, robot, args, written))
    except KeyboardInterrupt:
        if close_bar is not None:
            close_bar()
        where = (f"the best gait so far is in {args.output}" if written
                 else "no feasible gait had been found; nothing written")
        from .._signals import how_stopped
        word, code = how_stopped()
        sys.stderr.write(f"omegaturn: {word}: {where}\n")
        return code
    finally:
        if close_bar is not None:
            close_bar()
    if not res.feasible:
        sys.stderr.write(f"omegaturn: no feasible gait: {res.message}\n")
        return 3
    res.save(args.output)
    if args.json:
        print(json.dumps(res.record(), indent=1))
    else:
        _print_summary(res, args)
    if not res.converged:
        sys.stderr.write(f"omegaturn: warning: the optimizer did not converge: {res.message}\n")
    return 0
