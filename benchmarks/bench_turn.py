"""Turn-by-angle error table (issue 13), run by hand:

    omegaturn atlas --starts 16 --local 2 --mujoco-seeds 3 -o atlas.json    # once (about 2 min of MuJoCo)
    .venv/bin/python benchmarks/bench_turn.py atlas.json                     # the table (a few minutes)
    .venv/bin/python benchmarks/bench_turn.py atlas.json --swept             # swept area of whole turns

Prints, for angles +-10 ... +-270 deg, the heading error (deg) of the atlas's omega turn:

* QS: the schedule's quasi-static heading change minus the target (``turn_by_angle``);
* MuJoCo open loop, the schedule planned on the quasi-static model (``qs``) and the one planned
  on the atlas's MuJoCo calibration (``cal``, ``turn --for mujoco``);
* MuJoCo closed loop, re-planned after every cycle on the measured heading, with no prior
  (``closed``) and with the calibration as the prior (``cal-closed``);

each MuJoCo entry as the mean and the worst over ``--seeds`` flat-ground trials (seeds 100, 101,
...: each a random start heading; the calibration used seeds 0..2), and the closed loop's mean
cycle count. ``--swept``: cycles and swept area (BL^2) of whole turns by 45, 90, 135 and 180 deg
with each of the atlas's turns (quasi-static), the paper's earlier-work claim checked.
"""

from __future__ import annotations

import argparse
import math
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from omegaturn._jobs import run_jobs  # noqa: E402
from omegaturn.io import robot_from_dict  # noqa: E402
from omegaturn.planning import load_atlas, turn_by_angle  # noqa: E402

ANGLES = (10, 45, 90, 135, 180, 225, 270, -10, -45, -90, -135, -180, -225, -270)
MODES = ("qs", "cal", "closed", "cal-closed")


def one(job):
    from omegaturn.schedule.mujoco_run import run_schedule_mujoco, turn_closed_loop_mujoco
    from omegaturn.sim import FlatGround
    atlas = load_atlas(job["atlas"])
    c = atlas.omega
    gait, cal = c.gait(), c.calibration
    robot = robot_from_dict(atlas.robot, gait.n_joints)
    angle = math.radians(job["angle"])
    env = FlatGround(random_heading=True)
    out = {"errors": [], "cycles": []}
    if job["mode"] in ("qs", "cal"):
        plan = turn_by_angle(angle, gait, robot, calibration=cal if job["mode"] == "cal" else None)
        out["qs_error"] = math.degrees(plan.result.heading_change_rad - angle)
        out["plan"] = f"{plan.schedule.total_cycles:g} cycles, {plan.layout}, a {plan.partial_scale or 1:.3f}"
        for seed in job["seeds"]:
            run = run_schedule_mujoco(plan.schedule, robot, env, seed=seed)
            out["errors"].append(run.heading_change_deg - job["angle"] if run.stable else float("nan"))
            out["cycles"].append(plan.schedule.total_cycles)
    else:
        for seed in job["seeds"]:
            run, sched, info = turn_closed_loop_mujoco(angle, gait, robot, env, seed=seed,
                                                       calibration=cal if job["mode"] == "cal-closed" else None)
            out["errors"].append(info["error_deg"] if run.stable else float("nan"))
            out["cycles"].append(len(info["cycles"]))
    return out


def swept(atlas_path):
    atlas = load_atlas(atlas_path)
    L2 = None
    print("| turn | " + " | ".join(f"{a} deg: cycles, swept area (BL^2)" for a in (45, 90, 135, 180)) + " |")
    print("|---|" + "---|" * 4)
    for kind, c in atlas.curves.items():
        gait = c.gait()
        robot = robot_from_dict(atlas.robot, gait.n_joints)
        L2 = robot.body_length_m ** 2
        cells = []
        for a in (45, 90, 135, 180):
            p = turn_by_angle(math.radians(a), gait, robot)
            cells.append(f"{p.schedule.total_cycles:g}, {p.swept_area_m2 / L2:.3f}")
        print(f"| {kind} (1 cycle: {c.rotation_deg_per_cycle[-1]:+.1f} deg, {c.swept_area_bl2[-1]:.3f} BL^2) | "
              + " | ".join(cells) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("atlas", help="atlas file built with --mujoco-seeds")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--angles", default=",".join(map(str, ANGLES)))
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--swept", action="store_true", help="the swept-area table instead")
    args = ap.parse_args()
    if args.swept:
        return swept(args.atlas)
    angles = [float(a) for a in args.angles.split(",")]
    modes = args.modes.split(",")
    seeds = list(range(100, 100 + args.seeds))
    jobs = [{"atlas": os.path.abspath(args.atlas), "angle": a, "mode": m, "seeds": seeds} for a in angles for m in modes]
    res = dict(zip([(j["angle"], j["mode"]) for j in jobs], run_jobs(one, jobs)))
    print("| angle (deg) | QS error (deg) | " + " | ".join(f"MuJoCo {m}: mean / worst (deg)" for m in modes)
          + " | closed-loop cycles |")
    print("|---|---|" + "---|" * len(modes) + "---|")
    for a in angles:
        cells = []
        for m in modes:
            e = np.array(res[(a, m)]["errors"])
            cells.append(f"{np.mean(e):+.2f} / {e[np.argmax(np.abs(e))]:+.2f}")
        qs = res.get((a, "qs"), res.get((a, "cal"), {})).get("qs_error", float("nan"))
        cyc = "/".join(f"{np.mean(res[(a, m)]['cycles']):.1f}" for m in modes if "closed" in m)
        print(f"| {a:+g} | {qs:+.3f} | " + " | ".join(cells) + f" | {cyc} |")
    for m in modes:
        e = np.concatenate([res[(a, m)]["errors"] for a in angles])
        print(f"{m}: mean |error| {np.mean(np.abs(e)):.2f} deg, worst |error| {np.max(np.abs(e)):.2f} deg, "
              f"{np.mean(np.abs(e) <= 5) * 100:.0f} % of trials within 5 deg")
    for a in angles:
        for m in ("qs", "cal"):
            if (a, m) in res:
                print(f"  {a:+g} {m}: {res[(a, m)]['plan']}")


if __name__ == "__main__":
    main()
