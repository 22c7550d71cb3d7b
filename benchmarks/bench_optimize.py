"""Benchmark of the turning-angle optimizer (issue 12), run by hand:

    .venv/bin/python benchmarks/bench_optimize.py timing [--repeat 3]   # one N = 8 run, both methods
    .venv/bin/python benchmarks/bench_optimize.py gradient              # exact gradient vs differences
    .venv/bin/python benchmarks/bench_optimize.py gradient --medium granular   # the implicit gradient
    .venv/bin/python benchmarks/bench_optimize.py timing --medium granular     # implicit vs fd search
    .venv/bin/python benchmarks/bench_optimize.py spread --medium granular --seeds 5
    .venv/bin/python benchmarks/bench_optimize.py spread [--seeds 10]   # seed spread, study conditions
    .venv/bin/python benchmarks/bench_optimize.py spread --budgets default,custom --settings screen_iter=12

``timing``: wall time of one ``optimize_two_wave`` of the N = 8 omega turn (k_f = 1.5, k_o = 1,
theta_max = 90 deg, seed 0, default budget, direct method, one core) with the exact gradients,
and in the same run with the previous method's settings (``PREVIOUS``: 12 stencil gaits per
gradient, 128 constraint windows, 48 starts and 6 local runs, no screening), the ratio between them, optimum, evaluations and winning
start; with ``--medium granular`` the granular study's full budget with the implicit-function
gradient (the default there) and with differences of the simulator (``gradient="fd"``, screened
with differences as before). ``gradient``: time per gradient and agreement with central
differences on random gaits (``--medium``: the law; granular RFT and the other laws without the
closed form take the implicit gradient).
``spread``: for each hard-ground condition of the studies, the optimum over ``--seeds`` seeds at
the study budgets (default and ``--quick``): min, max, spread, and the worst seed's gap to the best
value any budget found; ``--settings KEY=VALUE,...`` defines the budget ``custom``, the default one
with those fields of ``OptimizeSettings`` replaced (a candidate budget, measured against the default
in the same run). Every section prints the load average: timings on a loaded machine are
not comparable to an idle one (compare the ratios measured in the same run).
"""

from __future__ import annotations

import argparse
import dataclasses
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import time

import numpy as np

from omegaturn import Robot
from omegaturn.design import OptimizeSettings, TwoWaveFamily, optimize_two_wave
from omegaturn.design.problem import Problem, Tally
from omegaturn.media import parse_medium
from omegaturn.quasistatic import SolverSettings
from omegaturn.studies.tasks import optimizer_budget

#: The previous method's settings (finite-difference gradients, 128 constraint windows of 512
#: phases, 48 starts, the best 6 refined, no screening), for the ratios; its starts are now Sobol.
PREVIOUS = {"gradient": "fd", "constraint_windows": 128, "phase_samples": 128, "n_starts": 48, "n_local": 6,
            "n_screen": 0}

#: Hard-ground conditions of the studies: (N, k_f, k_o, theta_max_deg); those issue 12 found
#: budget-dependent first.
CONDITIONS = ([(8, 1.5, 1.0, 75.0), (7, 1.5, 0.75, 90.0), (8, 1.5, 1.0, 60.0), (8, 1.5, 0.0, 90.0),
               (8, 1.5, 1.0, 90.0)]
              + [(8, 1.5, ko, th) for th in (90.0, 75.0, 60.0) for ko in (0.0, 0.5, 0.75, 1.0, 1.5)
                 if not (ko in (0.0, 1.0) and th == 90.0) and not (ko == 1.0 and th in (60.0, 75.0))]
              + [(8, 1.0, 0.5, 90.0), (8, 1.0, 1.0, 90.0), (8, 2.0, 1.0, 90.0), (8, 2.0, 2.0, 90.0)]
              + [(7, 1.5, 1.0, 90.0), (6, 1.5, 0.75, 90.0), (6, 1.5, 1.0, 90.0)])


def load() -> str:
    return f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"


def warm_up():
    optimize_two_wave(Robot(n_joints=8, theta_max=np.pi / 2), k_f=1.5, k_o=1.0,
                      optimizer=OptimizeSettings(n_starts=2, n_local=1, max_iter=2))


def timing(repeat: int, seed: int, medium: str = "coulomb"):
    robot = Robot(n_joints=8, theta_max=np.pi / 2)
    print(f"== timing: optimize_two_wave N = 8, k_f = 1.5, k_o = 1, theta_max = 90 deg, seed {seed}, "
          f"medium {medium}, {'default' if medium == 'coulomb' else 'the study full'} budget, one core ({load()})")
    warm_up()
    law = parse_medium(medium)
    if medium == "coulomb":
        variants = (("exact gradients (default)", OptimizeSettings()),
                    ("previous method (fd, 128 windows)", OptimizeSettings(**PREVIOUS)))
    else:
        budget = optimizer_budget(False, medium)
        variants = (("implicit gradients (default)", budget),
                    ("differences of the simulator (fd)", dataclasses.replace(budget, gradient="fd")))
    rows = {}
    for name, opt in variants:
        times, cpu = [], []
        for _ in range(max(1, repeat)):
            t, c = time.perf_counter(), time.process_time()
            res = optimize_two_wave(robot, k_f=1.5, k_o=1.0, seed=seed, medium=law, optimizer=opt)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        rows[name] = min(cpu)
        print(f"  {name:36s} wall {min(times):6.2f} s  CPU {min(cpu):6.2f} s  optimum {res.objective_deg:+8.3f} deg  "
              f"{res.n_evaluations:5d} gaits  start {res.selected_start}  "
              f"{res.history.get('distinct_optima')} distinct optima")
    a, b = rows.values()
    print(f"  CPU-time ratio {list(rows)[1].split(' (')[0]} / {list(rows)[0].split(' (')[0]}: {b / a:.1f}x ({load()} after; "
          f"the CPU time of this one process is what an idle core would take, up to cache effects)")


def gradient(n: int, medium: str = "coulomb"):
    robot = Robot(n_joints=8, theta_max=np.pi / 2)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    tol = 1e-12 if medium == "coulomb" else 1e-10  # granular RFT takes a minute per gait to reach 1e-12
    pr = Problem(fam, robot, parse_medium(medium), SolverSettings(tol=tol), OptimizeSettings())
    rng = np.random.default_rng(0)
    sb = fam.sample_box
    pr.rotation_and_gradient(sb.mean(1), Tally())
    print(f"== gradient of the rotation per cycle, N = 8 two-wave, medium {medium} ({pr.gradient_path} "
          f"gradient), random gaits, tol {tol:g} ({load()})")
    te = tf = 0.0
    errs = []
    for _ in range(n):
        x = rng.uniform(sb[:, 0], sb[:, 1])
        t = time.process_time()
        _, g, _ = pr.rotation_and_gradient(x, Tally())
        te += time.process_time() - t
        t = time.process_time()
        fd = []
        for h in (1e-4, 5e-5):
            X = [x + h * e for e in np.eye(6)] + [x - h * e for e in np.eye(6)]
            r, _ = pr.rotation(pr.gaits(X), Tally())
            fd.append((r[:6] - r[6:]) / (2 * h))
        tf += (time.process_time() - t) / 2
        rich = (4 * fd[1] - fd[0]) / 3  # Richardson: the h^2 term of the differences removed
        errs.append(np.abs(g - rich).max() / np.abs(g).max())
    print(f"  {pr.gradient_path} (value + gradient, one solve): {1e3 * te / n:6.2f} ms CPU per gait")
    print(f"  central differences (12 solves):     {1e3 * tf / n:6.2f} ms CPU per gait")
    print(f"  max relative difference to Richardson-extrapolated differences over {n} gaits: "
          f"{max(errs):.1e} (median {np.median(errs):.1e}; above 1e-6: {sum(e > 1e-6 for e in errs)}, "
          f"above 1e-3: {sum(e > 1e-3 for e in errs)})")
    if medium == "coulomb":
        clearance_check(pr, rng, n)


def clearance_check(pr, rng, n):
    """The clearance's joint-space gradient: exact (closest pair) vs central differences (the
    former method: 2N clearance evaluations per constraint row), on non-penetrating shapes of
    random gaits."""
    from omegaturn.design.derivatives import CLEARANCE_FD_STEP, clearance_gradient
    from omegaturn.geometry.feasibility import clearance
    sb = pr.family.sample_box
    th = np.concatenate([pr.family.angles([pr.family.gait(rng.uniform(sb[:, 0], sb[:, 1]))], pr.tau_c)[0][::8]
                         for _ in range(n)])
    robot, N, h = pr.robot, th.shape[-1], CLEARANCE_FD_STEP
    th = th[clearance(th, robot) > 0]  # the search's shapes are near feasible (penetration: differences)
    clearance_gradient(th[:2], robot)
    t = time.process_time()
    g = clearance_gradient(th, robot)
    te = time.process_time() - t
    t = time.process_time()
    E = np.eye(N) * h
    cs = clearance(np.concatenate([th[:, None, :] + E, th[:, None, :] - E], 1), robot)
    fd = (cs[:, :N] - cs[:, N:]) / (2 * h)
    tf = time.process_time() - t
    err = np.abs(g - fd).max(-1) / np.maximum(np.abs(fd).max(-1), 1e-3)
    print(f"  clearance gradient, {len(th)} shapes: exact {1e6 * te / len(th):.1f} us, central differences "
          f"{1e6 * tf / len(th):.1f} us per shape; relative difference median {np.median(err):.1e}, "
          f"95th percentile {np.quantile(err, 0.95):.1e} (a tie between two closest pairs is a kink)")


#: Warm starts (continuation): a condition is warm-started from the optima that the conditions
#: differing from it in one coordinate (N, k_f, k_o or theta_max) already reached for the same
#: seed (the two-wave parameters define a gait for any N); :func:`continuation_order` runs
#: theta_max 90 -> 75 -> 60, k_o outwards from 1, N 8 -> 7 -> 6.


def neighbours(cond, done):
    return [c for c in done if c != cond and sum(a != b for a, b in zip(c, cond)) == 1]


def continuation_order(conds):
    """Conditions sorted so that neighbours come first: N down, theta_max down, k_o outwards from 1."""
    return sorted(conds, key=lambda c: (-c[0], c[1] != 1.5, c[1], -c[3], abs(c[2] - 1.0)))


#: The granular study's two-wave conditions (omega, k_o = 0 and geometric), for ``--medium granular``.
GRANULAR_CONDITIONS = [(8, 1.5, 1.0, 90.0), (8, 1.5, 0.0, 90.0), (8, 1.5, 1.5, 90.0)]


def _run(cond, seed, budget, x0s, medium=None, custom=None):
    N, kf, ko, th = cond
    robot = Robot(n_joints=N, theta_max=np.radians(th))
    opt = optimizer_budget(budget == "quick", medium)
    if budget == "custom":
        opt = dataclasses.replace(opt, **(custom or {}))
    t = time.process_time()
    r = optimize_two_wave(robot, k_f=kf, k_o=ko, seed=seed, optimizer=opt, x0s=x0s, medium=parse_medium(medium))
    cpu = time.process_time() - t
    warm = r.selected_start is not None and x0s is not None and r.selected_start < len(x0s)
    x = TwoWaveFamily.for_robot(robot, k_f=kf, k_o=ko).vector(r.gait) if r.gait is not None else None
    return abs(r.objective_deg), cpu, r.history.get("distinct_optima", 0), warm, \
        r.history.get("confirmations", 0) < 2, x


def spread(seeds: int, budgets, conds=None, medium=None, custom=None):
    """The seed-spread table: ``budgets`` among default, quick and cont (the default budget warm-
    started from the neighbours' optima, :func:`neighbours`); ``medium`` a spec (None: Coulomb, the
    hard-ground conditions; granular: :data:`GRANULAR_CONDITIONS` at the granular study's budget)."""
    conds = (CONDITIONS if medium is None else GRANULAR_CONDITIONS) if conds is None else conds
    where = "hard-ground" if medium is None else f"{medium}"
    print(f"== seed spread over {seeds} seeds, {where} conditions of the studies ({load()})")
    warm_up()
    print(f"  {'N':>2} {'k_f':>4} {'k_o':>5} {'th_max':>6} | " + " | ".join(
        f"{b:>7}: min    max    spread  gap  CPU s  optima warm" for b in budgets))
    worst = {b: 0.0 for b in budgets}
    unsure = {b: 0 for b in budgets}
    cpu_sum = {b: 0.0 for b in budgets}
    optima: dict = {}  # (cond, seed) -> x of the "cont" runs
    rows = {}
    order = continuation_order(conds) if "cont" in budgets else conds
    for cond in order:
        vals, secs, nopt, nwarm = {}, {}, {}, {}
        for b in budgets:
            v, c, o, w = [], 0.0, [], 0
            for s in range(seeds):
                x0s = None
                if b == "cont":
                    x0s = [optima[(n, s)] for n in neighbours(cond, {k[0] for k in optima}) if optima.get((n, s)) is not None] or None
                val, cpu, n_opt, warm, uns, x = _run(cond, s, b if b in ("quick", "custom") else "default", x0s,
                                                     medium, custom)
                if b == "cont":
                    optima[(cond, s)] = x
                v.append(val)
                c += cpu
                o.append(n_opt)
                w += warm
                unsure[b] += uns
            vals[b], secs[b], nopt[b], nwarm[b] = np.array(v), c / seeds, np.median(o), w
            cpu_sum[b] += c
        rows[cond] = (vals, secs, nopt, nwarm)
        best = max(v.max() for v in vals.values())
        cells = []
        for b in budgets:
            v = vals[b]
            gap = best - v.min()
            worst[b] = max(worst[b], gap)
            cells.append(f"{'':>7}  {v.min():6.2f} {v.max():6.2f} {v.max() - v.min():6.2f} {gap:5.2f} "
                         f"{secs[b]:5.2f}  {nopt[b]:4.1f}  {nwarm[b]:3d}")
        N, kf, ko, th = cond
        print(f"  {N:>2} {kf:>4} {ko:>5} {th:>6} | " + " | ".join(cells), flush=True)
    print("  (gap: best value any budget found minus the worst seed; CPU s: CPU time per run; optima: median "
          "distinct local optima of the full runs; warm: seeds whose winner was a neighbour's optimum)")
    print("  worst gap to the best value found: " + ", ".join(f"{b} {w:.2f} deg" for b, w in worst.items())
          + f" ({load()} after)")
    print("  CPU time, all conditions and seeds: " + ", ".join(f"{b} {c:.1f} s" for b, c in cpu_sum.items()))
    print("  runs whose optimum only one local run reached (flagged unsure): "
          + ", ".join(f"{b} {n}" for b, n in unsure.items()))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("timing", "gradient", "spread"))
    ap.add_argument("--repeat", type=int, default=1, help="timing: runs; the best time is reported")
    ap.add_argument("--seed", type=int, default=0, help="timing: seed of the starts (default 0)")
    ap.add_argument("--seeds", type=int, default=10, help="spread: seeds per condition (default 10)")
    ap.add_argument("--budgets", default="default", help="spread: comma-separated default,quick,cont "
                    "(cont: the default budget warm-started from the neighbouring conditions' optima)")
    ap.add_argument("--conditions", default="", help="spread: only these rows, as N:k_f:k_o:theta_max_deg "
                    "separated by commas (default: all 23)")
    ap.add_argument("--settings", default="", help="spread: the budget 'custom', the default one with these "
                    "OptimizeSettings fields replaced, as KEY=VALUE separated by commas (e.g. screen_iter=12)")
    ap.add_argument("--gaits", type=int, default=20, help="gradient: random gaits (default 20)")
    ap.add_argument("--medium", default="coulomb", help="timing, gradient, spread: the medium (default "
                    "coulomb; granular: the implicit gradient, and spread over the granular study's conditions)")
    args = ap.parse_args()
    if args.what == "timing":
        timing(args.repeat, args.seed, args.medium)
    elif args.what == "gradient":
        gradient(args.gaits, args.medium)
    else:
        conds = [tuple(float(v) if i else int(v) for i, v in enumerate(c.split(":")))
                 for c in args.conditions.split(",") if c] or None
        custom = {}
        for kv in filter(None, args.settings.split(",")):
            k, v = kv.split("=", 1)
            kind = type(getattr(OptimizeSettings(), k))  # the field's own type (int, float, str, bool)
            custom[k] = v.lower() in ("1", "true", "yes") if kind is bool else kind(v)
        spread(args.seeds, args.budgets.split(","), conds, None if args.medium == "coulomb" else args.medium,
               custom)


if __name__ == "__main__":
    main()
