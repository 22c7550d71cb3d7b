"""Start-up time of the package and of a one-gait CLI command, as ratios to the bare dependencies.

    python benchmarks/bench_startup.py [--runs 7]

Measures, in one run and each as the median wall time of ``--runs`` fresh processes (after one
warm-up run each, so numba's on-disk cache and the OS file cache are warm):

* ``base``:     ``python -c "import numpy, scipy, numba"`` (what any such package pays);
* ``import``:   ``python -c "import omegaturn"`` (target: under 0.3 s; nothing computed at import,
  numba imported only when a kernel first runs);
* ``simulate``: ``python -m omegaturn.cli simulate examples/omega_turn.json --json`` (target: under
  0.5 s warm; 0.3 ms of it is physics);
* ``import+kernel``: import and one default simulate in-process, without the CLI;
* ``optimize``: ``python -m omegaturn.cli optimize --joints 6 --starts 4 --local 1`` (a small
  search: what a process that optimizes pays to start, as an explorer job, a pool or Dask worker
  and the CLI do; no target, tracked since the starts stopped importing ``scipy.stats``).

Prints the times and their ratios to ``base``, then the ten slowest imports of the CLI command
(``python -X importtime``), which show what dominates. The package under test is the one on
``PYTHONPATH`` (``src/`` of this checkout is put first).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = str(ROOT / "examples" / "omega_turn.json")
OPTIMIZE_OUT = "{out}"  # the optimize command's gait file: in a temporary folder that main() removes

COMMANDS = {
    "base": ["-c", "import numpy, scipy, numba"],
    "import": ["-c", "import omegaturn"],
    "import+kernel": ["-c", "import omegaturn; from omegaturn.io import load_gait; "
                            f"omegaturn.simulate(*load_gait({EXAMPLE!r}))"],
    "simulate": ["-m", "omegaturn.cli", "simulate", EXAMPLE, "--json"],
    "optimize": ["-m", "omegaturn.cli", "optimize", "--joints", "6", "--starts", "4", "--local", "1",
                 "--no-progress", "--json", "-o", OPTIMIZE_OUT],
}


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def wall(args, env) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def slowest_imports(args, env, n=10):
    """The ``n`` imports with the largest cumulative time (s) of one run of ``args``."""
    out = subprocess.run([sys.executable, "-X", "importtime", *args], env=env, capture_output=True,
                         text=True).stderr
    rows = []
    for line in out.splitlines():
        if line.startswith("import time:") and "|" in line:
            _, cum, name = line[len("import time:"):].split("|")
            if cum.strip().isdigit():
                rows.append((int(cum) / 1e6, name.rstrip()))
    return sorted(rows, reverse=True)[:n]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="fresh processes per command (median)")
    args = ap.parse_args(argv)
    env = _env()
    times = {}
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        out = os.path.join(tmp, "optimized.json")
        for name, cmd in COMMANDS.items():
            cmd = [out if a == OPTIMIZE_OUT else a for a in cmd]
            wall(cmd, env)  # warm-up: numba cache, file cache
            times[name] = statistics.median(wall(cmd, env) for _ in range(args.runs))
    base = times["base"]
    print(f"python {sys.version.split()[0]}, median of {args.runs} runs each")
    print(f"{'command':<15}{'wall s':>9}{'/ base':>9}")
    for name, t in times.items():
        print(f"{name:<15}{t:>9.3f}{t / base:>9.2f}")
    print("\nslowest imports of the simulate command (cumulative s):")
    for sec, mod in slowest_imports(COMMANDS["simulate"], env):
        print(f"  {sec:7.3f}  {mod.strip()}")


if __name__ == "__main__":
    main()
