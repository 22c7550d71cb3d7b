"""CPU time of the optimizer's per-evaluation kernels (issue 12), run by hand:

    .venv/bin/python benchmarks/bench_kernels.py [--gaits 200]

On random two-wave gaits of the N = 8 omega-turn problem (k_f = 1.5, k_o = 1, theta_max = 90
deg, sample box): the clearance per shape (each phase alone, and the window minima of the
constraint grid), the angles and angle Jacobians of one evaluation, and the force derivatives
``dg/dp`` of one gait by forward mode and by the complex step. Prints the load average: timings
on a loaded machine are not comparable to an idle one. Runs on older trees too (``PYTHONPATH=<tree>/src``):
what a tree lacks prints "n/a".
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import time

import numpy as np

from omegaturn import Robot
from omegaturn.design import TwoWaveFamily
from omegaturn.gaits.base import phase_grid
from omegaturn.geometry import feasibility
from omegaturn.geometry.feasibility import clearance
from omegaturn.quasistatic import SolverSettings, _coulomb_links
from omegaturn.quasistatic._coulomb_links_grad import direction_derivatives
from omegaturn.quasistatic.settings import GRAVITY


def cpu(f, X, repeat=3):
    """Best-of-``repeat`` CPU time (s) of ``f(x)`` over all ``x`` in ``X``, per item."""
    f(X[0])
    best = np.inf
    for _ in range(repeat):
        t = time.process_time()
        for x in X:
            f(x)
        best = min(best, time.process_time() - t)
    return best / len(X)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gaits", type=int, default=200, help="random gaits (default 200)")
    n = ap.parse_args().gaits
    robot = Robot(n_joints=8, theta_max=np.pi / 2)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    rng = np.random.default_rng(0)
    X = rng.uniform(fam.sample_box[:, 0], fam.sample_box[:, 1], (n, 6))
    tau_c, tau_s = phase_grid(128), phase_grid(32, midpoints=True)  # a screen's grids
    print(f"== per-evaluation kernels, N = 8, {n} random gaits, a screen's grids (128 constraint "
          f"phases in 32 windows, 32 steps) (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)")
    TH = [fam.angle_jacobian(x, tau_c, rates=False)[0] for x in X]
    win = getattr(feasibility, "window_clearance", None)
    print(f"  clearance, every phase:          {cpu(lambda t: clearance(t, robot), TH) / 128 * 1e9:7.0f} ns per shape")
    print("  clearance, window minima:        " + (f"{cpu(lambda t: win(t, robot, 4), TH) / 128 * 1e9:7.0f} ns per shape"
                                                   if win else "    n/a"))
    print(f"  angles + rates + both Jacobians: {cpu(lambda x: fam.angle_jacobian(x, tau_s), X) * 1e6:7.1f} us (32 steps)")
    print(f"  angle Jacobian, constraints:     {cpu(lambda x: fam.angle_jacobian(x, tau_c, rates=False), X) * 1e6:7.1f} us (128 phases)")
    s = SolverSettings()
    L, m = robot.link_length_m, robot.masses
    G = []
    for x in X[: min(n, 40)]:
        th, dth, J, dJ = fam.angle_jacobian(x, phase_grid(64, midpoints=True))
        el = _coulomb_links.link_elements(th, dth, link_length=L, masses=m, gravity=GRAVITY)
        xi, _ = _coulomb_links.solve_links(*el, link_length=L, stages=s.eps_stages, tol=s.tol, max_iter=s.max_iter)
        G.append((th, dth, J, dJ, xi))
    for method in ("forward", "complex"):
        kw = {} if method == "complex" and "method" not in direction_derivatives.__code__.co_varnames else {"method": method}
        try:
            t = cpu(lambda g: direction_derivatives(*g[:4], link_length=L, masses=m, gravity=GRAVITY, xi=g[4],
                                                    eps_rel=s.eps_stages[-1], step=1e-30, **kw), G)
            print(f"  force derivatives, {method:8s}:     {t * 1e3:7.3f} ms per gait (64 steps, 6 directions)")
        except TypeError:
            print(f"  force derivatives, {method:8s}:         n/a")


if __name__ == "__main__":
    main()
