"""Wall time of ``omegaturn reproduce`` per study and in total, from an empty cache.

    python benchmarks/bench_reproduce.py [--quick] [--workers 2] [--no-mujoco] [--no-granular] [--report DIR]

``--report DIR`` keeps the first run's report (``DIR/results.json`` feeds
``tools/reproduction_table.py``, so the docs' table comes from the timed run).

Targets (issue 12, tightened from issue 4's 10 and 2 minutes): under 2 minutes in full and under
30 s with --quick, on 2 cores, from an empty cache (the load average is printed: a loaded machine
misses them; so is the CPU time of one N = 8 optimization, the yardstick of the machine's speed,
which on the shared development machine varied by up to half between runs hours apart: the same
tree took 207 s and 307 s). Also
prints, for the first run, where the CPU went: each kind of job's count and CPU seconds, and how
long 0, 1 or 2+ jobs were running (if the cores are busy nearly all the time, the run is bound by
its jobs' CPU, not by scheduling, and only cheaper jobs make it faster). Also
prints the time of a cached rerun (should be seconds: every reused quasi-static row is simulated
again to check it, about a millisecond each), as a ratio against the first run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import omegaturn._jobs as _jobs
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


_TRACE = {"path": None, "orig": _jobs._indexed}


def _traced(item):
    """The pool's per-job wrapper, timed: one JSON line per job (module level: the pool pickles it
    by name, and the forked workers have this module)."""
    import json
    t0, c0 = time.time(), time.process_time()
    out = _TRACE["orig"](item)
    with open(_TRACE["path"], "a") as f:
        f.write(json.dumps({"fn": f"{item[0].__module__}.{item[0].__qualname__}", "t0": t0, "t1": time.time(),
                            "cpu": time.process_time() - c0}) + "\n")
    return out


class _JobTrace:
    """Records every pool job's function, start, end and CPU seconds (the workers append one JSON
    line each to a file; they are forked after the patch, so they run :func:`_traced`)."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        self.path.write_text("")
        _TRACE["path"] = str(self.path)
        _jobs._indexed = _traced
        self.start = time.time()
        return self

    def __exit__(self, *exc):
        _jobs._indexed = _TRACE["orig"]
        self.end = time.time()

    def report(self, workers: int) -> None:
        import json
        rows = [json.loads(line) for line in self.path.read_text().splitlines() if line]
        by: dict = {}
        for r in rows:
            n, c = by.get(r["fn"], (0, 0.0))
            by[r["fn"]] = (n + 1, c + r["cpu"])
        print("  CPU of the pool's jobs, by kind (main-process work, such as summaries and figures, not included):")
        for fn, (n, c) in sorted(by.items(), key=lambda kv: -kv[1][1]):
            print(f"    {fn:<52} {n:5d} jobs {c:8.1f} s CPU")
        busy = {}
        events = sorted([(r["t0"], 1) for r in rows] + [(r["t1"], -1) for r in rows])
        running, last = 0, self.start
        for t, d in events:
            busy[min(running, workers)] = busy.get(min(running, workers), 0.0) + t - last
            running, last = running + d, t
        busy[0] = busy.get(0, 0.0) + self.end - last
        total = sum(r["cpu"] for r in rows)
        print(f"  jobs' CPU {total:.1f} s; over the run's {self.end - self.start:.1f} s, "
              + ", ".join(f"{k} of {workers} workers busy {v:.1f} s" for k, v in sorted(busy.items()))
              + f" (so the wall time is at least CPU / {workers} = {total / workers:.1f} s)")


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
          f"optimizer row: 0.89-1.00 s); this shared machine's speed varied by up to half between runs hours "
          f"apart, so compare two trees run one after the other, not numbers from different hours")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        runs = []
        for label in ("first run (empty cache)", "cached rerun"):
            t0, c0 = time.perf_counter(), os.times()
            with _JobTrace(Path(tmp) / "jobs.jsonl") as trace:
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
            if len(runs) == 1:
                trace.report(args.workers)
            for k, v in res.timings_s.items():
                print(f"  {k:<28} {v:8.1f} s")
        print(f"cached rerun / first run = {runs[1] / runs[0]:.3f}")
        target = 30 if args.quick else 120
        print(f"target {'--quick ' if args.quick else ''}{target} s: {'met' if runs[0] <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
