"""MuJoCo simulation speed (issues 6 and 7). Run by hand: ``.venv/bin/python benchmarks/bench_sim.py``.

Prints
* simulated seconds per wall second on one core for the 16-module robot (8 yaw joints) on flat
  ground and in a 0.3 BL peg board, open loop and compliant (target: >= 20x real time);
* the wall time of one 3-cycle trial (10 s period), and trials per minute with 1 process and with
  all cores (their ratio is the parallel speed-up);
* the projected time of the whole peg-board study (5 spacings x 2 modes x 10 trials; target
  < 15 min on 2 cores);
* the time to build one trial's scene per environment (``build_scene``: one ``MjSpec.compile``
  since the keyframe is written after it), against the compile a second build used to need,
  measured in the same run.

``--quick`` uses 1-cycle trials and fewer of them.
"""

from __future__ import annotations

import argparse
import math
import time

from omegaturn.control import AdmittanceSettings
from omegaturn.gaits import TwoWave
from omegaturn.robot import Robot
from omegaturn.sim import FlatGround, PegBoard, RockPile, SimSettings, build_scene, flat_baseline, run_trial, run_trials
from omegaturn.sim.runner import OPEN_LOOP, default_workers

D = math.pi / 180
OMEGA = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=38 * D, gamma=0.14, phi_f=154 * D, A_o=45 * D,
                phi_o=-149 * D, psi=135 * D)
COMPLIANT = AdmittanceSettings()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    cycles = 1 if args.quick else 3
    s = SimSettings(cycles=cycles)
    robot = Robot()
    base = flat_baseline(OMEGA, robot, sim=s, control=COMPLIANT)
    print(f"robot: {2 * robot.n_links} modules, {robot.n_joints} yaw joints; period {s.period_s:g} s, "
          f"time step {s.timestep_s * 1e3:g} ms, control {s.control_rate_hz:g} Hz")
    print(f"{'case':<34}{'sim s':>8}{'wall s':>9}{'x real time':>13}{'target':>8}")
    for name, env, ctl in (("flat, open loop", FlatGround(), OPEN_LOOP),
                           ("peg board 0.3 BL, open loop", PegBoard(spacing_bl=0.3), OPEN_LOOP),
                           ("peg board 0.3 BL, compliant", PegBoard(spacing_bl=0.3), COMPLIANT)):
        r = run_trial(OMEGA, robot, env, sim=s, control=ctl, seed=1, baseline=base)
        sim = s.cycles * s.period_s
        print(f"{name:<34}{sim:>8.0f}{r.wall_s:>9.2f}{sim / r.wall_s:>13.1f}{'>= 20':>8}")
    n = 2 if args.quick else 4
    w = default_workers()
    rates = {}
    for workers in sorted({1, w}):
        t0 = time.perf_counter()
        run_trials(OMEGA, robot, PegBoard(spacing_bl=0.3), trials=n * workers, seed=0, sim=s,
                   control=COMPLIANT, workers=workers, progress=False, baseline=base)
        dt = time.perf_counter() - t0
        rates[workers] = n * workers / dt * 60
        print(f"peg board trials ({cycles} cycles, compliant), {workers} process(es): "
              f"{rates[workers]:.1f} trials/min ({dt / (n * workers):.2f} s wall per trial)")
    if w > 1:
        print(f"parallel speed-up with {w} processes: {rates[w] / rates[1]:.2f}x")
    study = 5 * 2 * 10 * (3 / cycles)
    print(f"projected peg-board study (100 trials of 3 cycles) on {w} core(s): {study / rates[w]:.1f} min "
          f"(target < 15 min on 2 cores)")
    _scene_builds(robot)


def _scene_builds(robot, repeat: int = 5):
    """Best-of-``repeat`` wall time of build_scene and of one more compile of its spec, per environment."""
    print(f"{'scene':<28}{'build_scene ms':>16}{'one compile ms':>16}{'compile / build':>17}")
    for name, env in (("flat", FlatGround()), ("peg board 0.2 BL", PegBoard(spacing_bl=0.2)),
                      ("rock pile", RockPile())):
        build_scene(OMEGA, robot, env, seed=1)  # the pile is poured once per process (not timed)
        tb, tc = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            sc = build_scene(OMEGA, robot, env, seed=1)
            t1 = time.perf_counter()
            sc.spec.compile()
            tb.append(t1 - t0)
            tc.append(time.perf_counter() - t1)
        print(f"{name:<28}{min(tb) * 1e3:>16.1f}{min(tc) * 1e3:>16.1f}{min(tc) / min(tb):>17.2f}")


if __name__ == "__main__":
    main()
