"""Benchmark of the lattice planner (issue 13), run by hand:

    .venv/bin/python benchmarks/bench_planner.py                       # planning only
    .venv/bin/python benchmarks/bench_planner.py --mujoco 3            # + 3 seeded MuJoCo trials per cell

Prints, in one run (quasi-static predictions on hard ground, default 8-joint robot, 2.5 cm pegs):

1. planning time for a goal 3 body lengths away in a 0.4 BL peg board (target under 1 s): start on
   the centre line of a channel between two rows of pegs, heading along it (less the forward
   gait's drift angle), at a seeded offset along the row; goal 3 BL ahead along the channel;
2. the planning table: plans found, median cycles and median / max planning time over seeded
   start/goal pairs, for three turning primitives with the same forward gait: the omega turn
   (``TwoWave.example()``), the offset turn (``Offset.example()``, baseline) and the
   curvature-steered forward serpenoid (baseline). Cases: 0.4 BL board, goal along the channel
   and goal in a random direction; 1.0 BL board and flat ground, random start heading and goal
   direction (start at a peg-cell centre, skipped when the body overlaps a peg);
3. with ``--mujoco N``: each method's plans run in MuJoCo (10 s period), open loop and closed loop
   (re-planning after every step from the measured pose), N seeded trials per cell: success rate,
   final position error (BL), final heading error (deg, against the goal heading), time to goal
   (s), fraction of control ticks with a body-peg contact. Goals ``--mujoco-goal-bl`` away (default
   1 BL: a 3 BL run takes about a minute of CPU per trial on the shared machine). On flat ground the
   plans run in MuJoCo use the forward gait for MuJoCo execution (``mujoco_forward_gait``: k 0.75,
   A 50 deg, as ``omegaturn plan --mujoco`` does); the 0.4 BL channel keeps the channel gait (no
   serpenoid that fits the channel agrees with MuJoCo). Closed loop stops at the goal, at 2.5 times
   the plan's cycles, or when it makes no progress (``run_closed_loop``'s rule);
   ``--mujoco-forward default`` runs flat ground with the quasi-static default forward gait instead.
   The rock pile case plans on flat ground (the quasi-static model has no terrain) with the forward
   gait for MuJoCo execution and runs the plans on a rock pile poured over start and goal (each
   trial its own pile, ``omegaturn plan --env rockpile``); its goals have no heading.

Primitives are built once per set and cached in ``.cache/omegaturn`` (first run: minutes).
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from omegaturn.gaits import Offset, TwoWave  # noqa: E402
from omegaturn.planning import PlanNotFoundError, Scene, build_primitives, plan_path  # noqa: E402
from omegaturn.planning.primitives import (channel_forward_gait, default_forward_gait,  # noqa: E402
                                          mujoco_forward_gait)
from omegaturn.robot import Robot  # noqa: E402

ROBOT = Robot()
L = ROBOT.body_length_m
PEG_D = 0.025
METHODS = ("omega", "offset", "steered")


def primitive_sets(narrow: bool, mujoco: bool = False):
    """The three primitive sets; ``mujoco``: with the forward gait for MuJoCo execution (wide scenes)."""
    if narrow:
        fwd, rec = channel_forward_gait(ROBOT, 0.4 * L * math.sqrt(3) / 2 - PEG_D)
        angles = (10.0, 20.0, 45.0, 90.0)
    else:
        fwd, rec = (mujoco_forward_gait(ROBOT) if mujoco else default_forward_gait(ROBOT)), None
        angles = (45.0, 90.0, 135.0, 180.0)
    kw = dict(forward_gait=fwd, angles_deg=angles, forward_cycles=(1, 2, 4, 8), cache=".cache/omegaturn")
    return {"omega": build_primitives(ROBOT, turn_gait=TwoWave.example(), **kw),
            "offset": build_primitives(ROBOT, turn_gait=Offset.example(), **kw),
            "steered": build_primitives(ROBOT, steered=True, **kw)}, rec


def channel_pairs(n, seed, rec, goal_bl, along=True):
    """Starts on a channel centre line (y = s sqrt(3) / 4, less the band's offset), heading along
    +x less the drift."""
    s = 0.4 * L
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        start = (float(rng.uniform(0, s)), s * math.sqrt(3) / 4 - rec["offset_m"], -math.radians(rec["drift_deg"]))
        a = 0.0 if along else float(rng.uniform(0, 2 * math.pi))
        out.append((start, (start[0] + goal_bl * L * math.cos(a), start[1] + goal_bl * L * math.sin(a),
                            0.0 if along else None)))
    return out


def cell_pairs(spacing_bl, n, seed, goal_bl, heading=False):
    s = spacing_bl * L
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        start = (s / 2, s * math.sqrt(3) / 6, float(rng.uniform(0, 2 * math.pi)))
        a, gh = float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(-math.pi, math.pi))
        out.append((start, (start[0] + goal_bl * L * math.cos(a), start[1] + goal_bl * L * math.sin(a),
                            gh if heading else None)))
    return out


def plan_all(prims, scene, jobs, res_bl):
    found, cycles, times, plans = 0, [], [], []
    for start, goal in jobs:
        t0 = time.perf_counter()
        try:
            plan = plan_path(start, goal, prims, scene, ROBOT, resolution_m=res_bl * L, weight=2.0)
            found += 1
            cycles.append(plan.cycles)
            plans.append(plan)
        except PlanNotFoundError:
            plans.append(None)
        except ValueError:  # the start overlaps a peg: not a planning failure, not counted
            continue
        times.append(time.perf_counter() - t0)
    return found, len(times), cycles, times, plans


def fmt(found, n, cyc, times):
    med = f"{np.median(cyc):.0f}" if cyc else "-"
    t = f"{np.median(times):.3f}/{max(times):.3f}" if times else "-"
    return f"{found:>2}/{n:<2} {med:>5} {t:>13}"


def stops(rows):
    """Why the closed loops stopped: counts of goal / no progress / cycle budget / no plan."""
    kinds = {"goal": "goal reached", "no progress": "stopped: no progress", "budget": "stopped after",
             "no plan": "no plan"}
    n = {k: sum(str(r.get("stop", r.get("message", ""))).startswith(v) for r in rows) for k, v in kinds.items()}
    return ", ".join(f"{k} {v}" for k, v in n.items() if v)


def mujoco_table(cases, trials, goal_bl):
    from omegaturn.planning.execute import run_planned_trial
    print(f"\nMuJoCo execution, {trials} seeded trials per cell (a small sample), goals {goal_bl:g} BL away; "
          "success = COM within 0.25 BL (and heading within 22.5 deg) at the end")
    print(f"{'case':>22} {'method':>8} {'loop':>6} {'success':>8} {'pos err BL':>11} {'head err deg':>13} "
          f"{'t goal s':>9} {'contact':>8} {'cycles':>7}  stops (closed loop)")
    for name, (sets, scene, env, jobs, res_bl) in cases.items():
        for m in METHODS:
            _, _, _, _, plans = plan_all(sets[m], scene, jobs, res_bl)
            for closed in (False, True):
                rows = []
                for plan in plans:
                    if plan is None:
                        rows.append({"success": False})
                        continue
                    rows.append(run_planned_trial(plan, sets[m], scene, ROBOT, env, closed=closed,
                                                  plan_kw={"weight": 2.0, "resolution_m": res_bl * L}))
                ok = [r for r in rows if "position_error_bl" in r]

                def med(k, ok=ok):
                    v = [abs(r[k]) for r in ok if np.isfinite(r.get(k, np.nan))]
                    return f"{np.median(v):.2f}" if v else "-"
                print(f"{name:>22} {m:>8} {'closed' if closed else 'open':>6} "
                      f"{sum(r['success'] for r in rows):>3}/{len(rows):<4} {med('position_error_bl'):>11} "
                      f"{med('heading_error_deg'):>13} {med('time_to_goal_s'):>9} {med('contact_tick_fraction'):>8} "
                      f"{med('cycles'):>7}  {stops(rows) if closed else ''}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=10, help="seeded start/goal pairs per planning case")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mujoco", type=int, default=0, metavar="N", help="MuJoCo trials per cell (0: none)")
    ap.add_argument("--mujoco-goal-bl", type=float, default=1.0)
    ap.add_argument("--mujoco-cases", default="channel,flat,rockpile",
                    help="MuJoCo cases to run (comma-separated: channel, flat, rockpile)")
    ap.add_argument("--mujoco-forward", choices=("mujoco", "default"), default="mujoco",
                    help="forward gait of the flat MuJoCo runs: the one for MuJoCo execution (k 0.75, A 50 deg) "
                         "or the quasi-static default (k 1.25, A 80 deg), to see the no-progress stop at work")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    narrow, rec = primitive_sets(True)
    wide, _ = primitive_sets(False)
    print(f"0.4 BL forward gait: serpenoid k {rec['k']}, A {rec['A_deg']} deg (band {rec['band_m'] * 100:.1f} cm, "
          f"{rec['speed_bl_per_cycle']:.3f} BL/cycle, drift {rec['drift_deg']:+.2f} deg, band offset "
          f"{rec['offset_m'] * 100:.2f} cm)")
    board4 = Scene.pegboard(ROBOT, 0.4, extent_bl=6.0, peg_diameter_m=PEG_D)
    plan_path((0.1, 0.1, 0.0), (0.5, 0.1, None), narrow["omega"], Scene.flat(), ROBOT)  # compile the kernel
    found, n, cyc, times, _ = plan_all(narrow["omega"], board4, channel_pairs(5, args.seed, rec, 3.0), 0.05)
    print(f"0.4 BL board, goal 3 BL ahead along a channel: {found}/{n} planned, median {np.median(cyc):.0f} cycles, "
          f"planning time median {np.median(times):.3f} s, max {max(times):.3f} s "
          f"(load {os.getloadavg()[0]:.1f})")
    cases = {"0.4BL goal along": (narrow, board4, channel_pairs(args.goals, args.seed, rec, 3.0), 0.05),
             "0.4BL goal any dir": (narrow, board4, channel_pairs(args.goals, args.seed, rec, 3.0, False), 0.05),
             "1.0BL goal any dir": (wide, Scene.pegboard(ROBOT, 1.0, extent_bl=6.0), cell_pairs(1.0, args.goals,
                                                                                                args.seed, 3.0), 0.1),
             "flat goal any dir": (wide, Scene.flat(), cell_pairs(1.0, args.goals, args.seed, 3.0), 0.1)}
    print(f"\n{'case':>20} " + " ".join(f"{m + ': found cyc med/max s':>34}" for m in METHODS))
    for name, (sets, scene, jobs, res_bl) in cases.items():
        print(f"{name:>20} " + " ".join(f"{fmt(*plan_all(sets[m], scene, jobs, res_bl)[:4]):>34}"
                                        for m in METHODS), flush=True)
    if args.mujoco:
        g = args.mujoco_goal_bl
        mj = {"0.4BL channel": (narrow, board4, {"kind": "pegboard", "spacing_bl": 0.4, "peg_diameter_m": PEG_D},
                                channel_pairs(args.mujoco, args.seed, rec, g), 0.05),
              "flat, goal heading": (primitive_sets(False, mujoco=args.mujoco_forward == "mujoco")[0], Scene.flat(),
                                     {"kind": "flat"},
                                     cell_pairs(1.0, args.mujoco, args.seed, g, heading=True), 0.1),
              "rock pile, goal position": (primitive_sets(False, mujoco=True)[0], Scene.flat(), {"kind": "rockpile"},
                                           cell_pairs(1.0, args.mujoco, args.seed, g), 0.1)}
        keys = dict(zip(("channel", "flat", "rockpile"), mj))
        mujoco_table({keys[k.strip()]: mj[keys[k.strip()]] for k in args.mujoco_cases.split(",")}, args.mujoco, g)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
