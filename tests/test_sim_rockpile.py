"""The poured rock pile (issue 15): parameters, determinism, a physical invariant, a stable trial;
and the heading measurement on a body with a link hanging into a crevice."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn._validate import InputError  # noqa: E402
from omegaturn.robot import Robot  # noqa: E402
from omegaturn.sim import RockPile, SimSettings, build_scene, get_environment, run_trial  # noqa: E402
from omegaturn.sim.measure import chain_heading  # noqa: E402
from omegaturn.sim.rockpile import POUR_MAX_S, REST_SPEED, _pour_cached, pour_model, pour_pile  # noqa: E402
from omegaturn.studies.compliance import study_gaits  # noqa: E402

#: A small pile (fewer rocks, faster pours) for the tests that pour more than once.
SMALL = RockPile(extent_bl=0.7, layers=1.0)


@pytest.mark.parametrize("field, value", [
    ("rock_diameter_bl", 0.0), ("size_spread", 0.95), ("elongation", 0.0), ("flatness", 1.2),
    ("layers", -0.5), ("extent_bl", 0.4), ("rock_friction", 3.0), ("rock_density_kg_m3", 0.0),
    ("settle_s", -1.0), ("pile_seed", -1), ("pile_seed", 1.5), ("free_rocks", "yes"), ("start", (0.0, 0.0)),
    ("start", (0.0, float("nan"), 0.0)), ("start", "0,0,0")])
def test_parameters_are_validated(field, value):
    with pytest.raises(InputError, match=field):
        RockPile(**{field: value})


def test_old_parameters_are_refused_by_name():
    with pytest.raises(InputError, match="burial: not a parameter of environment 'rockpile'"):
        get_environment("rockpile", burial=0.5)


def test_pile_is_deterministic_per_seed():
    bl = Robot().body_length_m
    a = _pour_cached.__wrapped__(SMALL, bl, 3)  # two real pours (bypassing the per-process cache)
    b = _pour_cached.__wrapped__(SMALL, bl, 3)
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.quat, b.quat)
    c = pour_pile(SMALL, bl, 4)
    assert not np.allclose(a.pos[~a.bed][:5], c.pos[~c.bed][:5])  # another seed, another pile
    # pile_seed: every trial seed gives the same rocks, but its own start pose.
    env = RockPile(extent_bl=0.7, layers=1.0, pile_seed=11)
    g, robot = study_gaits()["omega"]
    s1, s2 = build_scene(g, robot, env, seed=1), build_scene(g, robot, env, seed=2)
    assert [(o.x, o.y) for o in s1.layout.obstacles] == [(o.x, o.y) for o in s2.layout.obstacles]
    assert s1.layout.start_heading != s2.layout.start_heading


def test_poured_pile_is_at_rest():
    """Physical invariants of the default pile: the pour ends because every rock is at rest (below
    1 cm/s, before the time limit); released again as free bodies, no rock moves more than 5 mm
    in 0.5 s (a rock still sliding at the rest threshold would move 5 mm; MuJoCo's soft contacts
    let a resting rock creep ~2 mm/s on a slope); and no poured rock sank into the ground by more
    than the contacts' softness (5 mm)."""
    robot = Robot()
    env = RockPile()
    pile = pour_pile(env, robot.body_length_m, 0)
    assert pile.max_speed < REST_SPEED and pile.pour_s < POUR_MAX_S
    poured = np.flatnonzero(~pile.bed)
    assert len(poured) > 20
    assert min(pile.world_vertices(k)[:, 2].min() for k in poured) > -0.005
    m, d, ids = pour_model(env, pile.verts, pile.pos, pile.quat, pile.bed)
    mujoco.mj_step(m, d, int(round(0.5 / m.opt.timestep)))
    moved = np.linalg.norm(d.xpos[ids] - pile.pos[poured], axis=1)
    assert moved.max() < 0.005, moved.max()


def test_short_trial_on_the_pile_is_stable():
    g, robot = study_gaits()["omega"]
    res = run_trial(g, robot, RockPile(), sim=SimSettings(cycles=1), seed=0)
    assert res.status != "unstable", res.message
    assert res.warnings == {}
    assert np.isfinite(res.per_cycle_rad).all()
    # The robot rests on the rocks, above the ground plane (its modules are 5 cm high).
    assert res.backbone[:, :, 2].min() > 0.02


def test_heading_ignores_a_link_hanging_straight_down():
    """A straight body along +x whose head link points straight down and spins about the vertical
    (its projected direction is meaningless): the averaged main body axis stays at 0, with no
    spurious full turn (the fault seen on the rock pile before issue 15)."""
    robot = Robot()
    L = robot.body_length_m / (robot.n_joints + 1)
    K, n = 400, robot.n_joints + 2
    pts = np.zeros((K, n, 3))
    pts[:, 1:, 0] = -L * np.arange(n - 1)  # yaw joints and tail on the ground, along -x
    spin = np.linspace(0, 6 * np.pi, K)
    pts[:, 0, 0] = 1e-4 * np.cos(spin)  # the head tip: 1e-4 m of horizontal offset, 1 link below
    pts[:, 0, 1] = 1e-4 * np.sin(spin)
    pts[:, 0, 2] = -L
    h = chain_heading(pts, robot.masses)
    assert np.abs(h).max() < 1e-9  # the hanging link takes its neighbour's direction


def test_heading_follows_a_link_whose_relative_angle_passes_pi():
    """The tail link of a straight body turns once around (its angle relative to its neighbour
    passes pi, as a body twisted on rocks can show from above): the averaged main body axis turns
    smoothly by the tail's mass share of a full turn, never jumping by it."""
    robot = Robot()
    L = robot.body_length_m / (robot.n_joints + 1)
    K, n = 400, robot.n_joints + 2
    pts = np.zeros((K, n, 3))
    pts[:, :-1, 0] = -L * np.arange(n - 1)
    turn = np.linspace(0, 2 * np.pi, K)
    pts[:, -1, 0] = pts[:, -2, 0] - L * np.cos(turn)  # the tail tip circles the last joint
    pts[:, -1, 1] = -L * np.sin(turn)
    h = chain_heading(pts, robot.masses)
    share = robot.masses[-1] / robot.masses.sum()
    assert h[-1] - h[0] == pytest.approx(2 * np.pi * share, abs=1e-9)
    assert np.abs(np.diff(h)).max() < 2 * (2 * np.pi / (K - 1)) * share  # one step of the turn


def test_planner_start_on_a_pile_poured_over_start_and_goal():
    """``plan --env rockpile``: the pile covers start and goal (0.6 BL past the farther, never less
    than the default 1.1 BL), and the robot starts at the planner's pose, dropped from 1 cm above
    the highest rock within 0.6 BL of it (module centres half a module above it), whatever the
    trial's seed draws."""
    from dataclasses import replace

    from omegaturn.planning.execute import mujoco_environment
    from omegaturn.sim import ModelParams
    from omegaturn.sim.rockpile import _highest_under
    g, robot = study_gaits()["omega"]
    bl = robot.body_length_m
    start, goal = (0.3 * bl, -0.2 * bl, 2.0), (0.9 * bl, 0.1 * bl, None)
    env = mujoco_environment({"kind": "rockpile"}, start, robot, goal)
    assert env.extent_bl == pytest.approx(np.hypot(0.9, 0.1) + 0.6) and env.start == start
    env = mujoco_environment({"kind": "rockpile"}, start, robot, (0.4 * bl, 0.0, None))
    assert env.extent_bl == 1.1  # never below the default pile (and a default-sized pour here)
    env = replace(env, pile_seed=7)  # the pile is then pour_pile(env, bl, 7) for every trial seed
    pile = pour_pile(env, bl, 7)
    z = _highest_under(pile, start[:2], 0.6 * bl) + ModelParams().module_height_m / 2 + 0.01
    assert z > ModelParams().module_height_m  # on rock, not on the ground
    for seed in (1, 2):
        lay = build_scene(g, robot, env, seed=seed).layout
        assert (lay.start_xy, lay.start_heading, lay.start_z) == ((start[0], start[1]), start[2], z)


def test_piles_poured_ahead_are_the_ones_the_trials_use(monkeypatch):
    """``prepare_piles`` (run before a trial pool forks) pours what each trial's scene asks for:
    ``pile_request`` names the seed that ``build`` draws first from the trial's generator, so the
    scene takes the prepared pile and pours nothing; and the prepared pile is the one a pour in
    this process gives, bit for bit (the pour is deterministic)."""
    from omegaturn.sim import rockpile
    g, robot = study_gaits()["omega"]
    monkeypatch.setattr(rockpile, "_PREPARED", {})
    req = SMALL.pile_request(robot.body_length_m, 5)
    assert rockpile.prepare_piles([req, req], workers=1) == 1  # one pour for one pile asked twice
    assert rockpile.prepare_piles([req], workers=1) == 0
    (key, pile), = rockpile._PREPARED.items()
    fresh = _pour_cached.__wrapped__(*key)
    np.testing.assert_array_equal(pile.pos, fresh.pos)
    np.testing.assert_array_equal(pile.quat, fresh.quat)

    def no_pour(*a):
        raise AssertionError("poured again")
    monkeypatch.setattr(rockpile, "_pour_cached", no_pour)
    scene = build_scene(g, robot, SMALL, seed=5)
    assert len(scene.layout.obstacles) == len(pile.pos)
    with pytest.raises(AssertionError, match="poured again"):  # another trial seed: another pile
        build_scene(g, robot, SMALL, seed=6)


def test_a_pile_of_too_many_rocks_is_refused_in_one_line(capsys):
    """The pile's rock count is known before any pour (dimensionless: diameter, disc and layers in
    body lengths); 0.01 BL rocks over the default disc would be about 100,000, which MuJoCo could
    not allocate (and a pour of 390 rocks already takes over a minute)."""
    from omegaturn.cli import main
    from omegaturn.sim.rockpile import MAX_ROCKS, _pile_design, rock_counts
    # the estimate is the design's count: the default pile has 121 bed and 81 poured rocks
    v, p, q, bed = _pile_design(RockPile(), np.random.default_rng(0), 0.3, 1.1)
    n_bed, n_pour = rock_counts(0.3, 1.1, 1.5)
    assert abs(n_bed - int(bed.sum())) <= 3 and n_pour == len(v) - int(bed.sum())  # the lattice may differ by a few
    with pytest.raises(InputError, match=rf"rock_diameter_bl 0.01 .* more than {MAX_ROCKS}"):
        RockPile(rock_diameter_bl=0.01)
    RockPile(rock_diameter_bl=0.2, extent_bl=1.0, layers=1.0)  # about 204 + 100: allowed
    assert sum(rock_counts(0.3, 2.2, 1.5)) <= MAX_ROCKS < sum(rock_counts(0.3, 2.8, 1.5))  # rests / did not
    rc = main(["mujoco", "examples/omega_turn.json", "--env", "rockpile", "--rock-diameter-bl", "0.01"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "rock pile: rock_diameter_bl 0.01" in err


@pytest.mark.parametrize("kw", [dict(layers=0.0), dict(rock_diameter_bl=5.0)])
def test_a_pile_with_nothing_poured_is_its_bed(kw):
    """No rock to pour (no layers, or rocks wider than the disc: round(1.5 (1.1 / 2.5)^2) = 0):
    the bed alone is the pile, at rest from the start (both were a ValueError traceback)."""
    env = RockPile(**kw)
    pile = _pour_cached.__wrapped__(env, Robot().body_length_m, 0)
    assert pile.bed.all() and len(pile.pos) >= 1 and pile.pour_s == 0.0 and pile.failure == ""


def test_a_pile_that_did_not_come_to_rest_gives_an_unstable_trial(monkeypatch):
    """A pour stopped by its time limit with rocks still moving is not the settled pile the model
    describes: the trial is "unstable", says why, and has no turning number (it used to fix the
    moving rocks where they were and report the trial). rock_friction 0 never settles (1.7 m/s
    after 8 s); here the limit is cut to 0.3 s so the default pile is still falling."""
    import omegaturn.sim.rockpile as rp
    monkeypatch.setattr(rp, "POUR_MAX_S", 0.3)
    env = RockPile(pile_seed=987654321)  # a pile no other test pours (the per-process cache)
    g, robot = study_gaits()["omega"]
    try:
        pile = pour_pile(env, robot.body_length_m, 987654321)
        assert "still moved after 0.3 s of pouring" in pile.failure and "seed 987654321" in pile.failure
        res = run_trial(g, robot, env, sim=SimSettings(cycles=1), seed=0)
        assert res.status == "unstable" and "rock pile of seed 987654321 cannot be trusted" in res.message
        assert np.isnan(res.per_cycle_rad).all() and len(res.t) == 1  # nothing simulated on it
        # a schedule run in MuJoCo (turn --mujoco, plan --mujoco) on that pile: unstable, no heading
        from omegaturn.schedule import Schedule, Segment
        from omegaturn.schedule.mujoco_run import run_schedule_mujoco
        run = run_schedule_mujoco(Schedule((Segment(g, 1),)), robot, env, seed=0)
        assert not run.stable and "cannot be trusted" in run.message and len(run.t) == 1
    finally:
        _pour_cached.cache_clear()


def test_a_pour_whose_physics_failed_is_caught(monkeypatch):
    """A MuJoCo warning during the pour (here: a NaN velocity given to one rock, which MuJoCo
    answers with mjWARN_BADQVEL and a reset of the state) makes the pile untrusted."""
    import omegaturn.sim.rockpile as rp
    real = rp.pour_model

    def poisoned(*a):
        m, d, ids = real(*a)
        d.qvel[0] = np.nan
        return m, d, ids
    monkeypatch.setattr(rp, "pour_model", poisoned)
    pile = _pour_cached.__wrapped__(SMALL, Robot().body_length_m, 5)
    assert "MuJoCo warning mjWARN_BADQVEL by t = 0.1 s of pouring" in pile.failure


def test_a_plan_whose_rock_pile_would_be_too_large_is_refused_before_planning(tmp_path, capsys):
    """`plan --env rockpile --mujoco` pours a pile reaching 0.6 BL past start and goal: a goal 4 BL
    away asked for about 2900 rocks and failed after the plan; 3 BL poured for 50 s and never came
    to rest. Refused at once, in terms of the start and goal."""
    from omegaturn.cli import main
    rc = main(["plan", "--env", "rockpile", "--mujoco", "closed", "--start", "0,0,0", "--goal", "4,0",
               "-o", str(tmp_path / "p.json"), "--cache", "none"])
    err = capsys.readouterr().err
    assert rc == 2 and err == ("omegaturn: error: --goal: the MuJoCo run's rock pile reaches 0.6 BL past start and "
                               "goal, and more than 800 rocks cannot be poured: keep both within 1.7 BL of the origin\n")
    assert list(tmp_path.iterdir()) == []
