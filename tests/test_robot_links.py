"""Per-link robots: lengths, widths, masses and joint limits link by link (issue 14).

The physics invariants: a per-link robot whose links are all equal gives today's numbers; a link
split in two by a joint held straight moves exactly like the whole link; the self-collision
clearance uses each link's own rectangle; each joint has its own limit.
"""

import json
import math

import numpy as np
import pytest

from omegaturn import Robot, SolverSettings, simulate
from omegaturn._validate import InputError
from omegaturn.geometry.feasibility import clearance, gait_margins
from omegaturn.io import load_gait, load_robot_file, save_gait, save_robot_file
from omegaturn.media import Coulomb
from omegaturn.quasistatic import body_elements, cycle_twists
from omegaturn.robot import chain_kinematics, joint_limit_margin, self_collision_clearance
from omegaturn.robots import DEFAULT_PRESET, PRESETS, get_robot, preset

# The golden numbers of tests/test_golden.py (rotation deg, displacement BL per cycle).
GOLDEN_QS = {"omega_turn": (85.16482662866872, 0.13252727103719159),
             "offset_turn": (12.059048123452557, 0.01348963873324204)}

EQUAL = dict(n_joints=8, link_lengths_m=(0.14,) * 9, link_widths_m=(0.05,) * 9,
             joint_limits=(math.pi / 2,) * 8, link_masses_kg=(0.2,) * 9)


@pytest.mark.parametrize("name", sorted(GOLDEN_QS))
def test_per_link_robot_with_equal_links_gives_todays_numbers(name):
    """1e-9 deg / 1e-9 BL, the golden tolerance: the per-link code path (array lengths in the
    kinematics and in every kernel) must reproduce the uniform robot's numbers to round-off."""
    gait, _ = load_gait(f"examples/{name}.json")
    r = Robot(**EQUAL)
    assert not r.uniform
    res = simulate(gait, r)
    rot, disp = GOLDEN_QS[name]
    assert res.rotation_deg_per_cycle == pytest.approx(rot, abs=1e-9)
    assert res.displacement_bl_per_cycle == pytest.approx(disp, abs=1e-9)
    # The point-quadrature kernel and the numpy path, compared with the uniform robot's (round-off).
    for backend in ("compiled", "numpy"):
        s = SolverSettings(backend=backend)
        a = simulate(gait, r, solver=s).rotation_deg_per_cycle
        b = simulate(gait, Robot(), solver=s).rotation_deg_per_cycle
        assert a == pytest.approx(b, abs=1e-9)


def test_per_link_geometry_with_equal_links_matches_uniform_geometry():
    """Kinematics, elements, clearance (numpy and compiled) and margins agree to 1e-12 m (round-off
    of a different summation order)."""
    rng = np.random.default_rng(3)
    th = rng.uniform(-1.6, 1.6, (50, 8))
    dth = rng.uniform(-1, 1, (50, 8))
    u, p = Robot(), Robot(**EQUAL)
    ku, kp = chain_kinematics(th, u, dth), chain_kinematics(th, p, dth)
    np.testing.assert_allclose(kp.centre, ku.centre, atol=1e-12)
    np.testing.assert_allclose(kp.centre_rate, ku.centre_rate, atol=1e-12)
    eu, ep = body_elements(th, dth, u, n_quad=3), body_elements(th, dth, p, n_quad=3)
    np.testing.assert_allclose(ep.p, eu.p, atol=1e-12)
    np.testing.assert_allclose(ep.u, eu.u, atol=1e-12)
    np.testing.assert_allclose(self_collision_clearance(th, p), self_collision_clearance(th, u), atol=1e-12)
    np.testing.assert_allclose(clearance(th, p), clearance(th, u), atol=1e-12)
    assert np.array_equal(joint_limit_margin(th, p), joint_limit_margin(th, u))


def test_a_link_split_by_a_straight_joint_moves_like_the_whole_link():
    """Coulomb friction integrated exactly per link: a 7-joint robot and the 8-joint robot whose
    link 3 is cut in two (0.05 + 0.09 m, masses in proportion, the new joint held at 0) are the same
    body, so their body velocities agree to the solver's tolerance (relative residual 1e-10 here;
    1e-8 of the largest velocity leaves a margin)."""
    from omegaturn.io import gait_from_dict
    d = json.load(open("examples/omega_turn.json"))
    d["joints"] = 7
    g7, _ = gait_from_dict(d)
    tau = (np.arange(32) + 0.5) * 2 * np.pi / 32
    th7, dth7 = g7.angles(tau), g7.rates(tau)
    lengths7 = (0.07, 0.14, 0.14, 0.14, 0.14, 0.14, 0.14, 0.07)
    r7 = Robot(n_joints=7, link_lengths_m=lengths7, link_masses_kg=tuple(2 * v for v in lengths7))
    lengths8 = lengths7[:3] + (0.05, 0.09) + lengths7[4:]
    r8 = Robot(n_joints=8, link_lengths_m=lengths8, link_masses_kg=tuple(2 * v for v in lengths8))
    th8 = np.insert(th7, 3, 0.0, axis=-1)  # joint 4 of r8 joins the two halves of link 3
    dth8 = np.insert(dth7, 3, 0.0, axis=-1)
    s = SolverSettings(tol=1e-10, backend="exact")
    b7, _ = cycle_twists(th7, dth7, r7, Coulomb(), s)
    b8, _ = cycle_twists(th8, dth8, r8, Coulomb(), s)
    scale = np.abs(b7.xi).max()
    np.testing.assert_allclose(b8.xi, b7.xi, atol=1e-8 * scale)


def test_point_kernel_and_numpy_path_agree_on_a_per_link_robot():
    """The compiled Gauss-point kernel places each link's points by its own length, as
    ``body_elements`` does: same discretization, so the same body velocities to the solver
    tolerance (1e-10 relative residual; 1e-8 of the largest velocity)."""
    gait, _ = load_gait("examples/omega_turn.json")
    tau = (np.arange(16) + 0.5) * 2 * np.pi / 16
    th, dth = gait.angles(tau), gait.rates(tau)
    r = preset("paper-16")
    out = [cycle_twists(th, dth, r, Coulomb(), SolverSettings(tol=1e-10, backend=b, n_quad=4))[0].xi
           for b in ("compiled", "numpy")]
    np.testing.assert_allclose(out[0], out[1], atol=1e-8 * np.abs(out[1]).max())


@pytest.mark.parametrize("compiled", [False, True])
def test_clearance_uses_each_links_own_rectangle(compiled):
    """U shape (theta = +90, +90 deg): links 0 and 2 face each other across link 1, so the gap is
    L1 - (w0 + w2) / 2 exactly (here 0.10 - 0.035 = 0.065 m)."""
    r = Robot(n_joints=2, link_lengths_m=(0.08, 0.10, 0.12), link_widths_m=(0.03, 0.05, 0.04))
    th = np.array([[math.pi / 2, math.pi / 2]])
    c = clearance(th, r) if compiled else self_collision_clearance(th, r)
    assert c[0] == pytest.approx(0.10 - (0.03 + 0.04) / 2, abs=1e-12)


def test_per_link_clearance_numpy_equals_compiled_on_random_shapes():
    """The compiled kernel skips far pairs by each pair's own circumscribed circles: it must agree
    with the numpy function everywhere, penetrating shapes included (round-off, 1e-12 m)."""
    rng = np.random.default_rng(7)
    r = Robot(n_joints=6, link_lengths_m=tuple(rng.uniform(0.05, 0.2, 7)),
              link_widths_m=tuple(rng.uniform(0.02, 0.05, 7)))
    th = rng.uniform(-2.5, 2.5, (400, 6))
    a, b = self_collision_clearance(th, r), clearance(th, r)
    assert (a < 0).any() and (a > 0).any()
    np.testing.assert_allclose(b, a, atol=1e-12)


def test_each_joint_has_its_own_limit():
    lim = tuple(math.radians(v) for v in (90, 90, 60, 90, 90, 90, 90, 90))
    r = Robot(joint_limits=lim)
    assert r.theta_max == pytest.approx(math.radians(60))  # the conservative scalar
    th = np.zeros((2, 8))
    th[0, 0] = math.radians(80)  # inside joint 1's 90 deg
    th[1, 2] = math.radians(70)  # outside joint 3's 60 deg
    m = joint_limit_margin(th, r)
    assert m == pytest.approx([math.radians(10), math.radians(-10)], abs=1e-12)
    gait, _ = load_gait("examples/omega_turn.json")  # up to 88.6 deg everywhere
    gm = gait_margins(gait, r)
    assert gm.joint_limit_margin < 0 and math.degrees(gm.max_abs_joint) == pytest.approx(88.6, abs=0.05)


def test_paper_16_layout():
    """16 modules of 7 cm: head and tail links one module, the seven middle links two."""
    r = preset("paper-16")
    assert r.n_joints == 8 and sum(r.modules) == 16
    assert r.body_length_m == pytest.approx(16 * 0.07, abs=1e-12)
    assert r.lengths == pytest.approx([0.07] + [0.14] * 7 + [0.07])
    assert r.masses.sum() == pytest.approx(1.6)
    assert preset(DEFAULT_PRESET) == Robot()
    assert set(PRESETS.names()) >= {"uniform-9x14", "paper-16"}


def test_paper_16_changes_the_reference_gaits():
    """The README's preset table: with 7 cm end links the omega turn loses about 1 % and the offset
    turn gains about 40 % (quasi-static, 64 steps; values to 0.01 deg, the table's digits)."""
    om, _ = load_gait("examples/omega_turn.json")
    off, _ = load_gait("examples/offset_turn.json")
    r = preset("paper-16")
    assert simulate(om, r).rotation_deg_per_cycle == pytest.approx(84.10, abs=0.01)
    assert simulate(off, r).rotation_deg_per_cycle == pytest.approx(16.89, abs=0.01)


def test_per_link_robot_survives_gait_and_robot_files(tmp_path):
    r = Robot(n_joints=3, link_lengths_m=(0.07, 0.14, 0.14, 0.07), link_widths_m=(0.04, 0.05, 0.05, 0.04),
              joint_limits=tuple(math.radians(v) for v in (80, 90, 70)), link_masses_kg=(0.1, 0.2, 0.2, 0.1),
              link_modules=(1, 2, 2, 1))
    gait, _ = load_gait("examples/serpenoid.json")
    d = json.load(open("examples/serpenoid.json"))
    d["joints"] = 3
    from omegaturn.io import gait_from_dict
    g3, _ = gait_from_dict(d)
    save_gait(tmp_path / "g.json", g3, r)
    _, back = load_gait(tmp_path / "g.json")
    assert back == r
    save_robot_file(tmp_path / "r.json", r)
    assert load_robot_file(tmp_path / "r.json") == r
    assert get_robot(str(tmp_path / "r.json")) == r


@pytest.mark.parametrize("kw, field", [
    (dict(link_lengths_m=(0.1,) * 8), "link_lengths_m"),
    (dict(link_lengths_m=(0.1,) * 8 + (-0.1,)), "link_lengths_m[8]"),
    (dict(link_widths_m=(0.05,) * 8 + (0.2,)), "link_widths_m[8]"),
    (dict(joint_limits=(1.0,) * 7), "joint_limits_deg: expected 8 values"),
    (dict(joint_limits=(1.0,) * 7 + (4.0,)), "joint_limits_deg[7]"),
    (dict(link_modules=(2,) * 8 + (3,)), "link_modules[8]"),
])
def test_bad_per_link_values_name_the_field(kw, field):
    with pytest.raises(InputError, match=r"^" + field.replace("[", r"\[").replace("]", r"\]")):
        Robot(**kw)


@pytest.mark.parametrize("key, count", [("link_lengths_m", 9), ("link_widths_m", 9), ("link_masses_kg", 9),
                                        ("joint_limits_deg", 8), ("link_modules", 9)])
def test_robot_file_with_the_wrong_count_names_the_file_key(tmp_path, capsys, key, count):
    """A robot file whose per-link list has one value too few: one line naming the file's key (not
    the Robot field, e.g. joint_limits_deg, not joint_limits) and the count it needs; exit 2."""
    from omegaturn.cli import main
    value = {"link_lengths_m": 0.1, "link_widths_m": 0.04, "link_masses_kg": 0.2, "joint_limits_deg": 80,
             "link_modules": 2}[key]
    f = tmp_path / "r.json"
    f.write_text(json.dumps({"joints": 8, key: [value] * (count - 1)}))
    with pytest.raises(InputError, match=rf"^{key}: expected {count} values"):
        load_robot_file(f)
    assert main(["robot", "show", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"omegaturn: error: {key}: expected {count} values"), err


def test_with_changes_drop_the_matching_tuple():
    r = preset("paper-16")
    assert r.with_(link_length_m=0.1).lengths == pytest.approx([0.1] * 9)
    assert r.with_(theta_max=1.0).limits == pytest.approx([1.0] * 8)
    assert r.with_(n_joints=6).n_joints == 6


def test_a_study_task_carries_a_per_link_robot():
    """``sweep --robot`` hands the robot to the study's tasks as JSON: the task rebuilds the same
    Robot, and the robot is part of the task's cache key."""
    from omegaturn.studies.tasks import TurnTask
    r = preset("paper-16")
    t = TurnTask(robot_json=json.dumps(r.to_dict(), sort_keys=True))
    assert t.robot == r
    assert t.key() != TurnTask().key()


def test_a_file_whose_scalar_and_per_link_values_disagree_is_refused(tmp_path):
    f = tmp_path / "r.json"
    f.write_text(json.dumps({"joints": 2, "link_length_m": 0.2, "link_lengths_m": [0.1, 0.1, 0.1]}))
    with pytest.raises(InputError, match=r"^link_length_m: 0.2 differs from the mean of link_lengths_m"):
        load_robot_file(f)


def test_simulation_checks_each_joint_against_its_own_limit():
    """A limit below the gait's largest angle, on a joint that stays inside it, is no violation."""
    gait, _ = load_gait("examples/omega_turn.json")
    per_joint = np.abs(gait.angles(np.linspace(0, 2 * np.pi, 2049))).max(axis=0)
    k = int(np.argmin(per_joint))
    lim = np.full(8, math.radians(90))
    lim[k] = per_joint[k] + math.radians(1)
    assert lim[k] < per_joint.max()  # so theta_max (the smallest limit) alone would flag it
    res = simulate(gait, Robot(joint_limits=tuple(lim)))
    assert res.joint_limit_ok
    lim[k] = per_joint[k] - math.radians(1)
    assert not simulate(gait, Robot(joint_limits=tuple(lim))).joint_limit_ok


def test_optimizer_holds_each_joint_to_its_own_limit():
    """A 6-joint robot with one tight joint (40 deg, joint 3) among 75 deg joints: the optimum
    keeps every joint inside its own limit (fine check, 4096 phases) and uses the wider joints'
    room; holding every joint to the smallest limit (robot.theta_max) would make it infeasible.
    Measured: -20.13 deg per cycle, peaks 75.0, 75.0, 40.0, 56.5, 46.1, 75.0 deg; the optimum for
    a uniform 40 deg robot turns -15.31 deg and for uniform 75 deg +23.54 deg (same budget)."""
    from omegaturn.design import OptimizeSettings, optimize_two_wave
    robot = Robot(n_joints=6, joint_limits=tuple(np.radians([75, 75, 40, 75, 75, 75])))
    small = OptimizeSettings(n_starts=16, n_screen=8, screen_iter=10, n_local=2, phase_samples=32,
                             verify_samples=512)
    res = optimize_two_wave(robot, k_f=1.5, k_o=1.0, seed=0, optimizer=small, solver=SolverSettings(n_steps=32))
    assert res.feasible
    theta = res.gait.angles(np.linspace(0, 2 * np.pi, 4096, endpoint=False))
    peak = np.abs(theta).max(axis=0)
    assert np.all(peak <= robot.limits)                          # each joint within its own limit
    assert peak.max() > robot.theta_max + math.radians(20)       # the 75 deg joints are used
    # more turning than the smallest-limit optimum (-15.31 deg measured), less than all-75 (+23.54)
    assert 16.5 < abs(res.objective_deg) < 23.4


def _per_joint_robot():
    """paper-16's links with one stiff joint (50 deg) among 90 deg ones."""
    lim = tuple(math.radians(v) for v in (90, 90, 90, 50, 90, 90, 90, 90))
    return preset("paper-16").with_(joint_limits=lim)


def test_two_wave_bounds_search_up_to_the_largest_limit_and_start_below_the_smallest():
    """The search box must contain every gait each joint's own limit allows (the largest limit
    bounds it); the starts stay within the smallest. A uniform robot's box is its theta_max's."""
    from omegaturn.design import two_wave_bounds
    search, sample = two_wave_bounds(_per_joint_robot())
    assert search[0, 1] == pytest.approx(math.pi) and search[3, 1] == pytest.approx(math.pi / 2)
    assert sample[0, 1] == pytest.approx(math.radians(50)) and sample[3, 1] == pytest.approx(math.radians(50))
    s_u, p_u = two_wave_bounds(Robot(theta_max=math.radians(50)))
    assert s_u[0, 1] == 2 * math.radians(50) and s_u[3, 1] == math.radians(50) and p_u[0, 1] == math.radians(50)


def test_granular_refinement_and_tasks_keep_the_per_link_robot(monkeypatch):
    """The granular study's refinement jobs and optimization tasks hold the whole robot (per-link
    lengths, masses, per-joint limits): rebuilt from a job it is the same robot, and its cache key
    differs from the uniform robot of the same mean link length and smallest limit."""
    from omegaturn._jobs import canonical
    from omegaturn.gaits import Offset, TwoWave
    from omegaturn.studies import granular
    from omegaturn.studies.tasks import TurnTask, task_robot_fields
    robot = _per_joint_robot()
    two = TwoWave(8, 1.5, 1.0, 0.6, 0.1, 2.7, 0.7, -2.6, 2.4).to_file_dict()
    off = Offset(8, k=1.5, A=0.6, kappa=0.3).to_file_dict()

    def by():
        return {(name, env): {"feasible": True, "gait": off if fam == "offset" else dict(two, k_o=k_o)}
                for name, (fam, k_o) in granular.GAITS.items() for env in ("granular", "hard_ground")}

    def jobs_of(r):
        got = []
        monkeypatch.setattr(granular, "_refine_all", lambda jobs, **kw: got.extend(jobs) or [{}] * len(jobs))
        granular._refine_optima(by(), r, "granular", seed=0, quick=True, workers=1, cache=None, warn=None,
                                progress=None, total=1)
        return got

    jobs = jobs_of(robot)
    assert len(jobs) == len(granular.GAITS)
    for job in jobs:
        assert Robot(**job[2]) == robot
        assert np.array_equal(Robot(**job[2]).limits, robot.limits)
    flat = Robot(link_length_m=robot.link_length_m, link_width_m=robot.link_width_m, theta_max=robot.theta_max)
    assert canonical(jobs_of(flat)[0]) != canonical(jobs[0])
    task = TurnTask(**task_robot_fields(robot))
    assert task.robot.lengths == pytest.approx(robot.lengths, abs=1e-15)
    assert task.robot.limits == pytest.approx(robot.limits, abs=1e-15)
    assert "robot_json" not in task_robot_fields(Robot())  # uniform: the old tasks, the old cache keys
