"""Forward serpenoids in MuJoCo against the quasi-static model on flat ground (issue 13), run by hand:

    .venv/bin/python benchmarks/bench_forward_gait.py              # grid + diagnostics (a few minutes)
    .venv/bin/python benchmarks/bench_forward_gait.py --no-grid    # diagnostics only

Prints:

1. the grid (:func:`omegaturn.studies.forward_agreement.forward_agreement`; k 0.75..2, A 30..90
   deg, 3 seeded trials x 3 cycles each, default robot, model and SimSettings): per cycle, the
   displacement (BL), its direction relative to the heading (deg) and the rotation (deg) in both
   models, the agreement error, MuJoCo's progress along the predicted motion (ratio), the
   quasi-static prediction from MuJoCo's measured joint angles, and the pick for MuJoCo execution
   (:func:`~omegaturn.studies.forward_agreement.pick_forward_gait`);
2. targeted runs on the default forward gait (k 1.25, A 80 deg) that test each candidate cause of
   the disagreement: the ground's load on each link, the share of ground contacts sliding on the
   friction cone (MuJoCo's soft friction could hold slow points), and the quasi-static model given MuJoCo's
   measured angles and load sharing (:func:`~omegaturn.studies.forward_agreement.support_check`),
   the gait period (inertia), the contact stiffness (``solref`` time constant), the time step, and
   a body without pitch joints (one module per link).
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from omegaturn.gaits import Serpenoid  # noqa: E402
from omegaturn.robot import Robot  # noqa: E402
from omegaturn.sim import ContactParams, ModelParams, SimSettings  # noqa: E402
from omegaturn.studies.forward_agreement import forward_agreement, support_check  # noqa: E402


def _m(rec):
    return f"{rec['displacement_bl']:.4f} {rec['direction_deg']:+7.1f} {rec['rotation_deg']:+6.2f}"


def grid(workers):
    t0 = time.perf_counter()
    res = forward_agreement(workers=workers)
    print(f"grid: {len(res.rows)} gaits x 3 seeds x 3 cycles in {time.perf_counter() - t0:.0f} s "
          f"(load {os.getloadavg()[0]:.1f})")
    print(f"{'k':>5} {'A':>4} | {'QS BL/cyc  dir deg  rot':>24} | {'MuJoCo BL/cyc dir deg rot':>25} {'spread':>6} | "
          f"{'error':>5} {'ratio':>6} | {'QS@meas':>7} {'track deg':>9} {'self-coll':>9}")
    for r in res.rows:
        mj = r.get("mujoco")
        mjs = f"{_m(mj):>25} {mj['displacement_spread_bl']:.4f}" if mj else f"{'unstable':>32}"
        print(f"{r['k']:5.2f} {r['A_deg']:4.0f} | {_m(r['qs']):>24} | {mjs} | {r.get('error', math.nan):5.2f} "
              f"{r.get('ratio', math.nan):+6.2f} | {r.get('qs_measured_angles', {}).get('displacement_bl', math.nan):7.4f} "
              f"{(mj or {}).get('tracking_rms_deg', math.nan):9.2f} {str(r['self_collision']):>9}", flush=True)
    print("pick:", res.data["pick"])


def diagnostics():
    robot = Robot()
    g = Serpenoid(robot.n_joints, k=1.25, A=math.radians(80))
    print("\ntargeted runs, serpenoid k 1.25, A 80 deg, 3 cycles, flat ground (BL/cycle, direction deg, rotation deg)")
    cases = [("default (10 s, solref 0.02 s, dt 10 ms)", {}),
             ("period 5 s", {"sim": SimSettings(period_s=5.0)}),
             ("period 20 s", {"sim": SimSettings(period_s=20.0)}),
             ("period 40 s", {"sim": SimSettings(period_s=40.0)}),
             ("time step 2 ms", {"sim": SimSettings(timestep_s=0.002)}),
             ("solref 0.05 s", {"model": ModelParams(contact=ContactParams(solref_timeconst_s=0.05))}),
             ("solref 0.1 s", {"model": ModelParams(contact=ContactParams(solref_timeconst_s=0.1))}),
             ("no pitch joints (1 module/link)", {"robot": Robot(link_modules=(1,) * 9)})]
    print(f"{'case':>38} | {'MuJoCo':>22} | {'QS nominal':>22} | {'QS meas. angles':>22} | "
          f"{'QS meas. angles+load':>22} | unloaded  load CV  at cone")
    for name, kw in cases:
        rb = kw.pop("robot", robot)
        out = support_check(g, rb, **kw)
        print(f"{name:>38} | {_m(out['mujoco']):>22} | {_m(out['qs_nominal']):>22} | "
              f"{_m(out['qs_measured_angles']):>22} | {_m(out['qs_measured_angles_and_support']):>22} | "
              f"{out['unloaded_link_fraction']:8.2f} {out['load_cv']:8.2f} {out['friction_at_cone_fraction']:8.3f}",
              flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-grid", action="store_true", help="skip the grid")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if not args.no_grid:
        grid(args.workers)
    diagnostics()
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
