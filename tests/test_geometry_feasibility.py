"""Feasibility maps and gait margins against brute-force checks."""

import numpy as np
import pytest

from omegaturn import Robot, TwoWave
from omegaturn.geometry.feasibility import (clearance, feasibility_map, gait_margins, refined_min,
                                            window_clearance)
from omegaturn.geometry.shape_space import SPACES, sub_space_angles
from omegaturn.robot import self_collision_clearance

GAIT = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=np.radians(38), gamma=0.14, phi_f=np.radians(154),
               A_o=np.radians(45), phi_o=np.radians(-149), psi=np.radians(135))


@pytest.mark.parametrize("n", [3, 5, 8])
def test_compiled_clearance_equals_robot_function(n):
    # Random shapes, many of them self-penetrating: the kernel must give the robot's numbers
    # (same formulas, pruning only skips pairs that cannot be the minimum): 1e-12 m.
    rng = np.random.default_rng(n)
    robot = Robot(n_joints=n, link_width_m=0.07)
    theta = rng.uniform(-2.6, 2.6, size=(4, 50, n))
    ref = self_collision_clearance(theta, robot)
    assert (ref < 0).any() and (ref > 0).any()
    assert np.allclose(clearance(theta, robot), ref, atol=1e-12, rtol=0)



def test_compiled_clearance_does_not_depend_on_the_shape_order():
    # The kernel starts each shape with the previous shape's closest pair and skips pairs by lower
    # bounds: that may change which pairs it measures, never the minimum. Each shape alone (no
    # previous pair) and in a gait's phase order, reversed and shuffled: the same numbers, bit
    # for bit, penetrating shapes included.
    rng = np.random.default_rng(3)
    robot = Robot(n_joints=8, link_width_m=0.06)
    theta = np.concatenate([GAIT.angles(np.linspace(0, 2 * np.pi, 200, endpoint=False)),
                            (3 * GAIT.angles(np.linspace(0, 2 * np.pi, 50, endpoint=False))).clip(-2.9, 2.9),
                            rng.uniform(-2.6, 2.6, size=(200, 8))])
    alone = np.array([clearance(t[None], robot)[0] for t in theta])
    assert (alone < 0).any() and (alone > 0).any()
    assert np.array_equal(clearance(theta, robot), alone)
    assert np.array_equal(clearance(theta[::-1], robot)[::-1], alone)
    p = rng.permutation(len(theta))
    assert np.array_equal(clearance(theta[p], robot), alone[p])


@pytest.mark.parametrize("window", [1, 4, 8])
def test_window_clearance_is_the_window_minimum_and_first_argmin(window):
    # The windowed kernel starts each shape from its window's minimum so far and skips pairs that
    # cannot go below it: the same minimum, bit for bit, and numpy's argmin (the first of equal
    # values: a window of identical shapes points at its first).
    rng = np.random.default_rng(window)
    robot = Robot(n_joints=8, link_width_m=0.06)
    theta = np.concatenate([GAIT.angles(np.linspace(0, 2 * np.pi, 256, endpoint=False)),
                            np.repeat(GAIT.angles(np.array([0.7, 2.0])), 8, axis=0),
                            rng.uniform(-2.6, 2.6, size=(64, 8))])
    c = clearance(theta, robot).reshape(-1, window)
    m, k = window_clearance(theta, robot, window)
    assert np.array_equal(m, c.min(-1))
    assert np.array_equal(k, c.argmin(-1) + window * np.arange(len(c)))
    with pytest.raises(ValueError):
        window_clearance(theta[:-1], robot, 8 if window == 1 else window)
    # From a level ``above`` (the optimizer's far windows): min(minimum, above), the minimum and
    # its argmin exact wherever it is below the level, the run's first shape where it is not.
    for q in (0.0, 0.3, 0.7, 1.0):
        above = float(np.quantile(c.min(-1), q)) + (1e-9 if q == 1.0 else 0.0)
        ma, ka = window_clearance(theta, robot, window, above)
        below = c.min(-1) < above
        assert np.array_equal(ma, np.minimum(c.min(-1), above)) and 0 < below.sum() + (q == 0.0) <= len(c)
        assert np.array_equal(ka[below], k[below]) and np.array_equal(ka[~below], (window * np.arange(len(c)))[~below])

@pytest.mark.parametrize("space", SPACES)
def test_map_against_brute_force(space):
    robot = Robot(theta_max=np.radians(75))
    fm = feasibility_map(space, GAIT, robot, grid=12)
    assert fm.joint_margin.shape == (12, 12) and fm.feasible.dtype == bool
    rng = np.random.default_rng(0)
    N = robot.n_joints
    for _ in range(20):
        i, j = rng.integers(0, 12, 2)
        x1, x2 = fm.x1[i], fm.x2[j]
        th = sub_space_angles(space, GAIT, x1, x2)[0]
        jm = robot.theta_max - max(abs(t) for t in th)  # joint limit, joint by joint
        cl = float(self_collision_clearance(th[None, :], robot)[0])
        assert np.isclose(fm.joint_margin[i, j], jm, atol=1e-12)
        assert np.isclose(fm.clearance[i, j], cl, atol=1e-12)
        assert fm.feasible[i, j] == (jm >= 0 and cl >= 0)
        assert fm.joint_ok[i, j] == all(abs(t) <= robot.theta_max for t in th)
        assert len(th) == N
    # A 60 deg limit is stricter than 75 deg: its feasible set is a subset.
    fm60 = feasibility_map(space, GAIT, robot.with_(theta_max=np.radians(60)), grid=12)
    assert not (fm60.feasible & ~fm.feasible).any()


def test_gait_margins_against_dense_sampling():
    robot = Robot()
    tau = np.linspace(0, 2 * np.pi, 40001)
    th = GAIT.angles(tau)
    jm_true = robot.theta_max - np.abs(th).max()
    cl_true = self_collision_clearance(th[::8], robot).min()  # 5000 phases, numpy reference
    m = gait_margins(GAIT, robot, n_phase=1024)
    # 1024 samples zoomed twice (x 1/64 in step): the smooth joint-margin minimum to ~1e-12 rad;
    # the kinked clearance minimum (where the closest link pair changes) to slope * h / 128 ~ 1e-5
    # m, compared with the 5000-phase reference (itself off by up to ~2e-5 m at the kink).
    assert abs(m.joint_limit_margin - jm_true) < 1e-9
    assert cl_true - 3e-5 <= m.clearance <= cl_true + 1e-6
    assert np.isclose(m.max_abs_joint, robot.theta_max - m.joint_limit_margin)
    batch = gait_margins([GAIT, GAIT.replace(A_o=0.0)], robot, n_phase=256)
    assert batch.joint_limit_margin.shape == (2,) and bool(batch.feasible[0])
    d = m.to_dict()
    assert set(d) == {"joint_limit_margin_deg", "self_collision_clearance_m", "max_abs_joint_deg", "n_phase"}


def test_refined_min_is_accurate_and_never_above_samples():
    x = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    for shift in (0.0, 0.03, 0.07):
        v = 1.0 - np.cos(x - shift)  # smooth, true minimum 0
        r = refined_min(v)
        assert r <= v.min() + 1e-15
        assert abs(r) < 1e-5  # parabola vs cosine: O(h^4) ~ 1e-5 for h = 0.1
