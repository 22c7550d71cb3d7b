"""Chain geometry, self-collision and joint limits."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from omegaturn import Robot
from omegaturn._validate import InputError
from omegaturn.robot import (chain_kinematics, joint_limit_margin, link_corners,
                             self_collision_clearance)


def test_straight_chain_closed_form():
    r = Robot(n_joints=8)
    kin = chain_kinematics(np.zeros((1, 8)), r)
    # Link centres of a straight chain sit at x = -i L along the axis.
    assert kin.centre[0, :, 0] == pytest.approx(-0.14 * np.arange(9))
    assert np.all(kin.centre[0, :, 1] == 0)
    # Non-adjacent links of a straight chain are one link length apart at least.
    assert self_collision_clearance(np.zeros((1, 8)), r)[0] == pytest.approx(0.14)


def test_rates_match_finite_differences():
    rng = np.random.default_rng(0)
    r = Robot(n_joints=6)
    th = rng.uniform(-1, 1, 6)
    dth = rng.uniform(-1, 1, 6)
    h = 1e-6
    k = chain_kinematics(th[None], r, dth[None])
    kp = chain_kinematics((th + h * dth)[None], r)
    km = chain_kinematics((th - h * dth)[None], r)
    # Central differences are accurate to O(h^2) ~ 1e-12; 1e-8 leaves room for rounding.
    assert np.allclose(k.centre_rate, (kp.centre - km.centre) / (2 * h), atol=1e-8)
    assert np.allclose(k.angle_rate, (kp.angle - km.angle) / (2 * h), atol=1e-8)


def _inside(pts, corners):
    """Points (M, 2) inside a convex CCW polygon (4, 2)."""
    e = np.roll(corners, -1, 0) - corners
    rel = pts[:, None, :] - corners[None]
    return np.all(e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= 0, axis=1)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-2.6, 2.6), min_size=6, max_size=6))
def test_self_collision_agrees_with_brute_force(angles):
    r = Robot(n_joints=6, link_width_m=0.05)
    th = np.array(angles)[None]
    clear = self_collision_clearance(th, r, per_pair=True)[0]
    kin = chain_kinematics(th, r)
    corners = link_corners(kin.angle, kin.centre, r)[0]
    # Brute force: sample each link's rectangle densely and test the samples against the other.
    u = np.linspace(-0.5, 0.5, 41)
    for (i, j), c in zip(r.nonadjacent_pairs, clear):
        ci = corners[i]
        # bilinear grid over rectangle i
        a, b, d = ci[0], ci[1], ci[3]
        grid = (a[None, None] + (u[:, None, None] + 0.5) * (b - a)[None, None]
                + (u[None, :, None] + 0.5) * (d - a)[None, None]).reshape(-1, 2)
        hit = _inside(grid, corners[j]).any()
        # A brute-force hit must be reported as penetration; a clear gap of more than the sampling
        # resolution (2.5 % of the link length) must not.
        if hit:
            assert c < 0
        if c > 0.0035:
            assert not hit


@pytest.mark.parametrize("robot", [Robot(n_joints=3), Robot(n_joints=8), Robot(n_joints=14, link_width_m=0.09),
                                   Robot(n_joints=5, link_lengths_m=(0.07, 0.2, 0.05, 0.14, 0.3, 0.1),
                                         link_widths_m=(0.03, 0.02, 0.025, 0.05, 0.03, 0.04))])
def test_minimum_skips_only_pairs_that_cannot_hold_it(robot):
    # The minimum over pairs skips pairs by a lower bound of their clearance (omegaturn._clearance);
    # it must be exactly the minimum of every pair's clearance, on shapes from nearly straight to
    # tightly folded (most time steps penetrating), in any batch shape.
    rng = np.random.default_rng(robot.n_joints)
    for spread in (0.3, 1.0, 2.0, 3.0):
        th = rng.uniform(-spread, spread, (3, 50, robot.n_joints))
        every = self_collision_clearance(th, robot, per_pair=True)
        assert np.array_equal(self_collision_clearance(th, robot), every.min(axis=-1))
    th[1, 7, 2] = np.nan  # a NaN angle gives NaN, as the minimum of every pair does
    assert np.isnan(self_collision_clearance(th, robot)[1, 7]) and self_collision_clearance(np.zeros((0, robot.n_joints)), robot).shape == (0,)


def test_folded_chain_collides():
    r = Robot(n_joints=4)
    th = np.array([[2.8, 2.8, 0.0, 0.0]])  # folds link 2 back over link 0
    assert self_collision_clearance(th, r)[0] < 0


def test_joint_limit_margin():
    r = Robot(theta_max=np.radians(60))
    th = np.radians([[10, -70, 0, 0, 0, 0, 0, 0], [10, 20, 0, 0, 0, 0, 0, 59]])
    m = joint_limit_margin(th, r)
    assert m[0] == pytest.approx(np.radians(-10))
    assert m[1] == pytest.approx(np.radians(1))


@pytest.mark.parametrize("kw,field", [
    (dict(n_joints=1), "joints"), (dict(link_length_m=-1), "link_length_m"),
    (dict(link_width_m=0.5), "link_width_m"), (dict(theta_max=np.pi), "theta_max_deg"),
    (dict(theta_max=float("nan")), "theta_max_deg"), (dict(link_masses_kg=(1.0, 2.0)), "link_masses_kg"),
])
def test_robot_validation_names_the_field(kw, field):
    with pytest.raises(InputError, match=field):
        Robot(**kw)


def test_per_link_arrays_are_built_once_and_read_only():
    """``lengths``, ``widths``, ``masses`` and ``limits`` are built once per (frozen) robot and handed
    out read-only: the optimizer asks for them thousands of times per search, and a caller that
    wrote into one would change the robot for everyone; ``with_`` builds a new robot with its own."""
    import dataclasses
    import pickle
    r = Robot(n_joints=4, link_lengths_m=[0.1, 0.2, 0.15, 0.12, 0.1])
    for name in ("lengths", "widths", "masses", "limits"):
        a = getattr(r, name)
        assert a is getattr(r, name) and not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0
    assert r.lengths.tolist() == [0.1, 0.2, 0.15, 0.12, 0.1] and r.widths.tolist() == [0.05] * 5
    assert r == Robot(n_joints=4, link_lengths_m=[0.1, 0.2, 0.15, 0.12, 0.1]) and hash(r) == hash(pickle.loads(pickle.dumps(r)))
    s = dataclasses.replace(r, link_lengths_m=None, link_length_m=0.3)
    assert s.lengths.tolist() == [0.3] * 5 and r.lengths[0] == 0.1
    assert r.with_(theta_max=1.0).limits.tolist() == [1.0] * 4
