"""Wall time of ``omegaturn reproduce`` per study and in total, from an empty cache.

    python benchmarks/bench_reproduce.py [--quick] [--workers 2] [--no-mujoco] [--no-granular] [--report DIR]

``--report DIR`` keeps the first run's report (``DIR/results.json`` feeds
``tools/reproduction_table.py``, so the docs' table comes from the timed run).

Targets (issue 12, tightened from issue 4's 10 and 2 minutes): under 2 minutes in full and under
30 s with --quick, on 2 cores, from an empty cache (the load average is printed: a loaded machine
misses them; so is the CPU time of one N = 8 optimization, the yardstick of the machine's speed,
which on the shared development machine varied by up to half between runs hours apart: the same
tree took 207 s and 307 s). Also
prints the time of a cached rerun (should be seconds: every reused quasi-static row is simulated
again to check it, about a millisecond each), as a ratio against the first run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from omegaturn.report import write_report
from omegaturn.studies.reproduce import reproduce


def _reference_cpu_s() -> float:
    """CPU seconds of the optimizer's timing case (warm), the yardstick of this machine's speed."""
    import numpy as np

    from omegaturn import Robot
    from omegaturn.design import optimize_two_wave
    robot = Robot(n_joints=8, theta_max=np.pi / 2)
    # warm: the first full search also loads the kernels a small one never calls (about 0.9 s)
    optimize_two_wave(robot, k_f=1.5, k_o=1.0, seed=0)
    t = time.process_time()
    optimize_two_wave(robot, k_f=1.5, k_o=1.0, seed=0)
    return time.process_time() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-mujoco", action="store_true")
    ap.add_argument("--no-granular", action="store_true")
    ap.add_argument("--report", metavar="DIR", help="also write the first run's report to DIR (a new folder)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; targets (issue 12): "
          f"full <= 120 s, --quick <= 30 s on 2 cores from an empty cache")
    print(f"machine speed now: one N = 8 hard-ground optimization takes {_reference_cpu_s():.2f} s CPU (the README's "
          f"optimizer row: 1.17 s); this shared machine's speed varied by up to half between runs hours "
          f"apart, so compare two trees run one after the other, not numbers from different hours")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        runs = []
        for label in ("first run (empty cache)", "cached rerun"):
            t0, c0 = time.perf_counter(), os.times()
            res = reproduce(quick=args.quick, workers=args.workers, cache=cache,
                            mujoco=not args.no_mujoco, granular=not args.no_granular)
            write_report(res, Path(tmp) / "report")
            total = time.perf_counter() - t0
            c1 = os.times()
            cpu = (c1.user - c0.user) + (c1.system - c0.system) + (c1.children_user - c0.children_user) \
                + (c1.children_system - c0.children_system)
            runs.append(total)
            print(f"{label}: {total:.1f} s in total ({res.config['mode']}); CPU time {cpu:.1f} s, this "
                  f"process and its finished workers (on an idle 2-core machine the wall time is about "
                  f"CPU / 2 where the work splits evenly; load average {os.getloadavg()[0]:.2f} now)")
            if args.report and len(runs) == 1:
                write_report(res, Path(args.report))
                print(f"  report written to {args.report}")
            for k, v in res.timings_s.items():
                print(f"  {k:<28} {v:8.1f} s")
        print(f"cached rerun / first run = {runs[1] / runs[0]:.3f}")
        target = 30 if args.quick else 120
        print(f"target {'--quick ' if args.quick else ''}{target} s: {'met' if runs[0] <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
