"""The forward-gait agreement study (MuJoCo vs quasi-static on flat ground) and its selection rule."""

import math

import numpy as np
import pytest

from omegaturn.gaits import Serpenoid
from omegaturn.robot import Robot

pytest.importorskip("mujoco")

from omegaturn.studies.forward_agreement import (RecordedSupportGait, forward_agreement,  # noqa: E402
                                                 pick_forward_gait, planar_motion, support_check)
from omegaturn.studies.mujoco_agreement import RecordedGait  # noqa: E402

ROBOT = Robot()
L = ROBOT.body_length_m


def test_planar_motion_in_the_heading_frame():
    """Heading +90 deg, moving along -x: the motion is 90 deg left of the heading, per cycle."""
    com = np.array([[0.0, 0.0], [-0.3 * L, 0.0]])
    out = planar_motion(com, np.array([math.pi / 2, math.pi / 2]), 3.0, L)
    assert out["displacement_bl"] == pytest.approx(0.1)
    assert out["direction_deg"] == pytest.approx(90.0)
    assert out["rotation_deg"] == pytest.approx(0.0)
    # a rotation of 30 deg over the run: the direction is measured against the heading half-way
    out = planar_motion(com, np.array([math.pi / 2 - math.radians(15), math.pi / 2 + math.radians(15)]), 1.0, L)
    assert out["direction_deg"] == pytest.approx(90.0) and out["rotation_deg"] == pytest.approx(30.0)


def _row(k, qs, err, self_collision=False, stable=True):
    return {"k": k, "A_deg": 50.0, "qs": {"displacement_bl": qs}, "mujoco": {"displacement_bl": qs * (1 - err)},
            "error": err, "ratio": 1 - err, "self_collision": self_collision, "trials": [{}],
            "stable_trials": 1 if stable else 0}


def test_pick_forward_gait_rule():
    rows = [_row(1.0, 0.06, 0.9), _row(2.0, 0.029, 0.2), _row(3.0, 0.02, 0.1), _row(4.0, 0.05, 0.1, True),
            _row(5.0, 0.04, 0.1, stable=False)]
    pick = pick_forward_gait(rows)
    # the fastest of those within 0.25 that neither self-collides nor went unstable
    assert pick["agrees"] and pick["k"] == 2.0
    assert pick["best_fast"]["k"] == 1.0  # only k 1 reaches half the fastest (0.06) among the valid rows
    assert not pick_forward_gait(rows, max_error=0.05)["agrees"]


def test_recorded_support_of_ones_is_the_recorded_gait():
    """A load fraction of 1 on every link is the default support: same motion to solver precision."""
    from omegaturn.quasistatic import SolverSettings, simulate
    g = Serpenoid(8, k=1.25, A=math.radians(60))
    tau = 2 * np.pi * np.arange(64) / 64
    th = tuple(map(tuple, g.angles(tau)))
    a = simulate(RecordedGait(n_joints=8, samples=th), ROBOT, solver=SolverSettings(n_steps=64))
    b = simulate(RecordedSupportGait(n_joints=8, samples=th, support_samples=tuple(map(tuple, np.ones((64, 9))))),
                 ROBOT, solver=SolverSettings(n_steps=64))
    assert np.allclose(a.com, b.com, atol=1e-9) and np.allclose(a.heading, b.heading, atol=1e-9)


def test_ground_load_probe_carries_the_weight_at_rest():
    """At rest after settling the ground's normal forces on the links add up to the robot's weight
    (static balance; 1 % for MuJoCo's soft contacts still settling)."""
    from omegaturn.schedule import Schedule, Segment
    from omegaturn.schedule.mujoco_run import MujocoScheduleSession
    from omegaturn.sim.support import GroundLoadProbe
    g = Serpenoid(8, k=1.25, A=math.radians(50))
    S = MujocoScheduleSession(Schedule((Segment(g, 1),)), ROBOT)
    S.mujoco.mj_step(S.m, S.d, 100)  # hold the start shape 1 s more
    probe = GroundLoadProbe(S.m, ROBOT)
    f, n, _ = probe(S.d)
    assert probe.weights_n.sum() == pytest.approx(ROBOT.masses.sum() * 9.81, rel=1e-9)
    assert f.sum() == pytest.approx(probe.weights_n.sum(), rel=0.01)
    assert n.sum() > 0 and f.shape == (9,)


def test_mujoco_forward_gait_agrees_with_the_quasistatic_model():
    """The forward gait picked for MuJoCo execution moves in MuJoCo as predicted. Measured: error
    0.15 (0.033 vs 0.032 BL/cycle, about 150 deg from the heading in both); the bound 0.3 leaves room
    for MuJoCo versions and fails for the planner's default 80 deg gait (error 1.02)."""
    from omegaturn.planning.primitives import mujoco_forward_gait
    g = mujoco_forward_gait(ROBOT)
    res = forward_agreement(ks=(g.k,), amplitudes_deg=(math.degrees(g.A),), seeds=(0,), cycles=3, workers=1)
    row = res.rows[0]
    assert row["stable_trials"] == 1 and not row["self_collision"]
    assert row["error"] <= 0.3, row
    assert abs(math.remainder(math.radians(row["mujoco"]["direction_deg"] - row["qs"]["direction_deg"]),
                              2 * math.pi)) <= math.radians(15)


def test_support_check_separates_tracking_from_load_sharing():
    """MuJoCo's servos track the 80 deg serpenoid to about 1 deg, so the quasi-static model on the
    measured angles moves as on the commanded ones (within 5 %; measured 2 %), while MuJoCo itself
    barely moves (measured 0.0016 BL/cycle: under a quarter of the prediction, the bound)."""
    out = support_check(Serpenoid(8, k=1.25, A=math.radians(80)), ROBOT)
    qs, qm = out["qs_nominal"]["displacement_bl"], out["qs_measured_angles"]["displacement_bl"]
    assert qm == pytest.approx(qs, rel=0.05)
    assert out["mujoco"]["displacement_bl"] < 0.25 * qs
    assert 0.0 < out["unloaded_link_fraction"] < 1.0 and out["load_cv"] > 0.0
    # MuJoCo's friction slides on the cone (measured: 0.9996 of the contacts), as Coulomb's does
    assert out["friction_at_cone_fraction"] >= 0.95
