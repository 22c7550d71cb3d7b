"""Environment registry contract, peg-board geometry and start poses, rock piles."""

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn._validate import InputError  # noqa: E402
from omegaturn.gaits import TwoWave  # noqa: E402
from omegaturn.robot import Robot  # noqa: E402
from omegaturn.sim import ENVIRONMENTS, PegBoard, RockPile, build_scene, get_environment  # noqa: E402
from omegaturn.sim.environments import footprint_clearance, hex_lattice  # noqa: E402

D = math.pi / 180
GAIT = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=38 * D, gamma=0.14, phi_f=154 * D, A_o=45 * D,
               phi_o=-149 * D, psi=135 * D)


@pytest.mark.parametrize("name", sorted(ENVIRONMENTS))
def test_every_environment_builds_deterministically(name):
    """Contract over the registry: builds, compiles, names its obstacles, same seed = same scene."""
    env = get_environment(name)
    a = build_scene(GAIT, Robot(), env, seed=5)
    b = build_scene(GAIT, Robot(), env, seed=5)
    assert a.layout == b.layout
    np.testing.assert_array_equal(a.model.key_qpos, b.model.key_qpos)
    for o in a.layout.obstacles:
        a.model.geom(o.name)  # every obstacle is a named geom
    assert np.all(np.isfinite(a.data.qpos))
    assert env.describe()["name"] == name



@pytest.mark.parametrize("name", ["flat", "pegboard", "rockpile"])
def test_start_keyframe_written_after_the_one_compile_is_the_specs(name):
    """build_scene compiles once and writes the start keyframe into the compiled model and the
    spec afterwards: compiling the spec again gives the same keyframe and the same model arrays
    (so the saved MJCF and a viewer's reset start where the trial starts), and the data is at it."""
    a = build_scene(GAIT, Robot(), get_environment(name), seed=2)
    m2 = a.spec.compile()
    k = a.model.key("start").id
    assert a.model.nkey == m2.nkey == 1
    np.testing.assert_array_equal(a.model.key_qpos, m2.key_qpos)
    np.testing.assert_array_equal(a.model.key_ctrl, m2.key_ctrl)
    for field in ("body_mass", "body_inertia", "geom_size", "geom_pos", "qpos0", "actuator_gainprm"):
        np.testing.assert_array_equal(getattr(a.model, field), getattr(m2, field), err_msg=field)
    np.testing.assert_array_equal(a.data.qpos, a.model.key_qpos[k])
    np.testing.assert_array_equal(a.data.ctrl, a.model.key_ctrl[k])
    assert not np.array_equal(a.model.key_qpos[k], a.model.qpos0)  # a real start pose, not the default

def test_unknown_environment_and_parameter():
    with pytest.raises(InputError, match="env"):
        get_environment("swamp")
    with pytest.raises(InputError, match="spacing_bl: not a parameter of environment 'flat'"):
        get_environment("flat", spacing_bl=0.3)
    with pytest.raises(InputError, match="spacing_bl"):
        PegBoard(spacing_bl=-1)


def test_hex_lattice_spacing():
    pts = hex_lattice(0.3, 1.0)
    d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    d[d == 0] = np.inf
    # Every nearest-neighbour distance is the spacing (exact up to float), 6 neighbours inside.
    np.testing.assert_allclose(d.min(1), 0.3, rtol=1e-12)
    inner = np.hypot(pts[:, 0], pts[:, 1]) < 0.5
    assert np.all((np.abs(d[inner] - 0.3) < 1e-9).sum(1) == 6)


@pytest.mark.parametrize("spacing", [0.2, 0.4, 0.6])
def test_pegboard_start_pose_clear_of_pegs(spacing):
    robot = Robot()
    env = PegBoard(spacing_bl=spacing)
    seen = set()
    for seed in range(4):
        sc = build_scene(GAIT, robot, env, seed=seed)
        lay = sc.layout
        c = np.array([(o.x, o.y) for o in lay.obstacles])
        r = np.array([o.radius_m for o in lay.obstacles])
        gap = footprint_clearance(robot, sc.theta0, *lay.start_xy, lay.start_heading, c, r)
        assert gap >= env.min_clearance_m  # the documented guarantee
        # MuJoCo agrees: no robot-peg contact in the start pose.
        d, m = sc.data, sc.model
        peg_ids = {m.geom(o.name).id for o in lay.obstacles}
        assert not any(d.contact.geom1[i] in peg_ids or d.contact.geom2[i] in peg_ids for i in range(d.ncon))
        seen.add(round(lay.start_heading, 6))
    assert len(seen) == 4  # seeds give different poses


def test_footprint_clearance_closed_form():
    """A straight robot along +x: a disc 10 cm beside its axis is 10 cm - width/2 - r away."""
    from omegaturn.gaits import Serpenoid
    robot = Robot()
    theta0 = Serpenoid(n_joints=8, k=1, A=0.0).angles(np.array(0.0))
    gap = footprint_clearance(robot, theta0, 0.0, 0.0, 0.0, [[0.0, 0.1]], [0.01])
    assert gap == pytest.approx(0.1 - robot.link_width_m / 2 - 0.01, abs=1e-12)
    assert footprint_clearance(robot, theta0, 0.0, 0.0, 0.0, [[0.0, 0.0]], [0.01]) < 0  # overlap


def test_pegboard_too_dense_is_an_error():
    with pytest.raises(InputError, match="peg_diameter_m"):
        build_scene(GAIT, Robot(), PegBoard(spacing_bl=0.02, peg_diameter_m=0.03))


def test_rockpile_rock_sizes_and_start_height():
    from omegaturn.sim.rockpile import pour_pile
    robot = Robot()
    env = RockPile(pile_seed=2)
    sc = build_scene(GAIT, robot, env, seed=2)
    lay = sc.layout
    D_mean = env.rock_diameter_bl * robot.body_length_m
    pile = pour_pile(env, robot.body_length_m, 2)
    # A rock's diameter is sqrt(a b) of its two longest axes (its own frame: x, y): never above
    # mean (1 + spread); the hull's 20 points reach 85-100 % of the axes, so the mean over the
    # pile's ~170 rocks lies in 0.7-1.0 of the nominal mean.
    d = np.array([2 * math.sqrt(np.abs(v[:, 0]).max() * np.abs(v[:, 1]).max()) for v in pile.verts])
    assert d.max() <= D_mean * (1 + env.size_spread) + 1e-12
    assert 0.7 * D_mean < d.mean() < 1.0 * D_mean
    assert len(lay.obstacles) == len(pile.verts)
    assert lay.start_z > max(0.0, min(o.z_top_m for o in lay.obstacles))  # robot starts above the rocks
    assert len({o.name for o in lay.obstacles}) == len(lay.obstacles)
