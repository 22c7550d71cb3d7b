"""Constrained optimization of the turning angle: feasibility, determinism, monotonicity, files."""

import json

import numpy as np
import pytest

from omegaturn import Offset, Robot, SolverSettings
from omegaturn.cli import main
from omegaturn.design import OffsetFamily, OptimizeSettings, maximize_turning, optimize_two_wave
from omegaturn.io import load_gait
from omegaturn.quasistatic import rotation_per_cycle
from omegaturn.robot import self_collision_clearance

DEG = np.pi / 180
# Small budgets and a coarse solver keep these checks to seconds; the physics is the same.
ROBOT = Robot(n_joints=6, theta_max=75 * DEG)
SOLVER = SolverSettings(n_steps=32, n_quad=2)
FAST = OptimizeSettings(n_starts=10, n_local=2, max_iter=15, phase_samples=32, verify_samples=512,
                        prediction_grid=0, height_grid=16, height_rounds=2, height_starts=1)


def independent_margins(gait, robot, n=20000):
    """Joint-limit margin (rad) and clearance (m) by brute force with the robot's own functions."""
    tau = np.linspace(0, 2 * np.pi, n, endpoint=False)
    th = gait.angles(tau)
    return robot.theta_max - np.abs(th).max(), self_collision_clearance(th[::4], robot).min()


@pytest.fixture(scope="module")
def direct():
    return optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=3, optimizer=FAST, solver=SOLVER)


def test_direct_result_is_feasible_and_its_objective_is_the_simulators(direct):
    res = direct
    assert res.feasible and res.gait is not None and res.method == "direct"
    m = res.margins
    assert m["joint_limit_margin_deg"] >= 0 and m["self_collision_clearance_m"] >= 0
    jm, cl = independent_margins(res.gait, ROBOT)
    # brute force on 20000 / 5000 phases: the verified margins hold (resolution 1e-6 rad / 1e-5 m)
    assert jm >= -1e-6 and cl >= -1e-5
    rot, ok = rotation_per_cycle([res.gait], ROBOT, None, SOLVER)
    assert ok[0] and np.isclose(np.degrees(rot[0]), res.objective_deg, rtol=0, atol=1e-9)
    assert abs(res.objective_deg) > 10


def test_direct_is_no_worse_than_every_start_and_improves_them(direct):
    starts = [s["objective_deg"] for s in direct.history["starts"] if s["objective_deg"] is not None]
    assert len(starts) >= 2
    # same solver settings for starts and result, so the comparison is exact (rounding: 1e-9)
    assert abs(direct.objective_deg) >= max(abs(v) for v in starts) - 1e-9
    run = direct.history["runs"][0]
    assert abs(run["objective_deg"]) >= abs(run["start_deg"]) - 1e-9


def test_direct_is_deterministic_and_worker_independent(direct):
    again = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=3, optimizer=FAST.__class__(
        **{**FAST.__dict__, "workers": 2}), solver=SOLVER)
    assert again.gait == direct.gait
    assert again.objective_deg == direct.objective_deg
    other = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=4,
                              optimizer=FAST.__class__(**{**FAST.__dict__, "n_local": 1}), solver=SOLVER)
    assert other.history["starts"][0]["x"] != direct.history["starts"][0]["x"]


def test_height_method_only_takes_improving_steps():
    seen = []
    res = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, method="height", seed=1, optimizer=FAST,
                            solver=SOLVER, progress=lambda d, n, note: seen.append((d, n)))
    assert res.feasible and res.method == "height"
    assert seen and seen[-1][0] <= seen[-1][1]
    run = res.history["runs"][0]
    for st in run["steps"]:
        # a step is taken only when the integrated rotation improves (never otherwise)
        assert abs(st["integrated_after_deg"]) >= abs(st["integrated_before_deg"]) - 1e-9
        assert st["accepted"] == (st["step_fraction"] > 0)
    assert abs(res.objective_deg) >= abs(run["start_deg"]) - 1e-9
    assert res.history["starts"][run["start"]]["objective_deg"] is not None
    assert {st["block"] for st in run["steps"]} == {"f1", "f2", "f3"}


def test_generic_engine_on_the_offset_turn():
    # The offset turn (eq. 5): amplitude A and offset kappa under the same constraints.
    robot = Robot(n_joints=6, theta_max=60 * DEG)

    def make(x):
        return Offset(n_joints=6, k=1.5, A=x[0], kappa=x[1])

    res = maximize_turning(make, robot, bounds=[(0, 60 * DEG), (-60 * DEG, 60 * DEG)],
                           x0s=[[20 * DEG, 10 * DEG]], seed=0, optimizer=FAST, solver=SOLVER,
                           neutral=lambda x: np.zeros(2))
    assert res.feasible and res.gait.NAME == "offset"
    assert res.margins["joint_limit_margin_deg"] >= 0
    # |A| + |kappa| <= theta_max is the joint limit of eq. (5); the optimum presses against it
    assert np.degrees(abs(res.gait.A) + abs(res.gait.kappa)) <= 60 + 1e-9
    assert abs(res.objective_deg) >= max(abs(s["objective_deg"]) for s in res.history["starts"]) - 1e-9


def test_infeasible_requirements_are_never_reported_as_optimal():
    # Every start of this box breaks the joint limit (A >= 1.2 theta_max) and, without a neutral
    # point to shrink towards, none can be repaired: no feasible gait, and no number.
    robot = Robot(n_joints=6, theta_max=60 * DEG)
    res = maximize_turning(lambda x: Offset(n_joints=6, k=1.5, A=x[0], kappa=x[1]), robot,
                           bounds=[(72 * DEG, 90 * DEG), (0, 0)], optimizer=FAST, solver=SOLVER)
    assert not res.feasible and not res.converged and res.gait is None
    assert np.isnan(res.objective) and "feasible" in res.message


def test_requirements_no_gait_can_meet_are_bad_input():
    # A straight body's non-adjacent links are one link length (0.14 m) apart: 0.5 m of clearance
    # (or a joint margin as large as the joint limit) admits no gait at all, found before searching.
    with pytest.raises(ValueError, match="min_clearance_m"):
        optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, optimizer=OptimizeSettings(
            n_starts=4, n_local=1, min_clearance_m=0.5), solver=SOLVER)
    with pytest.raises(ValueError, match="min_joint_margin_deg"):
        optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, optimizer=OptimizeSettings(
            n_starts=4, n_local=1, min_joint_margin=80 * DEG), solver=SOLVER)


def test_bad_input():
    with pytest.raises(ValueError, match="k_f"):
        optimize_two_wave(ROBOT, k_f=-1, k_o=1)
    with pytest.raises(ValueError, match="method"):
        optimize_two_wave(ROBOT, k_f=1, k_o=1, method="newton")
    with pytest.raises(ValueError, match="joints"):
        optimize_two_wave(Robot(n_joints=2), k_f=1, k_o=1)
    with pytest.raises(ValueError, match="medium"):
        optimize_two_wave(ROBOT, k_f=1, k_o=1, medium="coulomb")
    with pytest.raises(ValueError, match="n_starts"):
        OptimizeSettings(n_starts=0)
    with pytest.raises(ValueError, match="bounds"):
        maximize_turning(lambda x: None, ROBOT, bounds=[(1, 0)])
    with pytest.raises(ValueError, match="bounds"):
        OffsetFamily(6, 1.5, bounds=[(0, 1)])  # two parameters need two pairs


def test_saved_gait_file_runs_in_simulate(direct, tmp_path, capsys):
    path = direct.save(tmp_path / "best.json")
    d = json.loads(path.read_text())
    assert d["optimization"]["method"] == "direct" and d["optimization"]["feasible"] is True
    assert d == json.loads(json.dumps(direct.to_dict()))
    gait, robot = load_gait(path)
    assert gait == direct.gait and np.isclose(robot.theta_max, ROBOT.theta_max)
    assert main(["simulate", str(path), "--steps", "32", "--quad", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # simulate refines the search's 32 steps as the optimizer's own check of its result did
    assert np.isclose(out["rotation_deg_per_cycle"], direct.history["refined"]["objective_deg"], atol=1e-9)
    assert out["n_steps"] == direct.history["refined"]["n_steps"]
    assert out["joint_limit_ok"] and not out["self_collision"]


def test_cli(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["optimize", "--joints", "5", "--k-f", "1.5", "--k-o", "1", "--theta-max-deg", "80",
                 "--starts", "4", "--local", "1", "--steps", "24", "--quad", "2", "--no-progress",
                 "-o", str(out)]) == 0
    gait, robot = load_gait(out)
    assert gait.n_joints == 5 and np.isclose(robot.theta_max_deg, 80)
    assert "rotation per cycle" in capsys.readouterr().out
    png = tmp_path / "h.png"
    assert main(["heightmap", "--space", "tau_f,tau_o", "--gait", str(out), "--grid", "12",
                 "--steps", "24", "--quad", "2", "--linearization", "axes", "-o", str(png)]) == 0
    assert png.stat().st_size > 10000
    capsys.readouterr()
    for argv, word in ((["optimize", "--theta-max", "180", "-o", "x.json"], "--theta-max"),
                       (["optimize", "--joints", "2", "-o", "x.json"], "joints"),
                       (["heightmap", "--space", "A_f,A_o", "-o", "x.png"], "space"),
                       (["heightmap", "--gait", str(out), "--k-f", "2", "-o", "x.png"], "k_f")):
        try:
            code = main(argv)
        except SystemExit as stop:  # a flag the parser refuses
            code = stop.code
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0]


def test_batched_two_wave_angles_match_the_template():
    # The family's vectorized constraint evaluation is the template's own eq. (1) + (4), batched.
    from omegaturn import TwoWave
    from omegaturn.design import TwoWaveFamily
    rng = np.random.default_rng(0)
    gs = [TwoWave(7, 1.5, k_o, *rng.uniform(0, 1, 6)) for k_o in (0.0, 0.75, 1.5)]
    tau = np.linspace(0, 2 * np.pi, 50)
    fam = TwoWaveFamily.for_robot(Robot(n_joints=7), k_f=1.5, k_o=1.0)
    assert np.array_equal(fam.angles(gs, tau), np.stack([g.angles(tau) for g in gs]))


def test_heightmap_unconverged_writes_nothing_and_exits_3(tmp_path, capsys, monkeypatch, examples_dir):
    """Balances that did not converge (a solver that cannot: one iteration to a 1e-300 residual)
    give exit 3 and no figure, arrays or numbers; it wrote the figure and the arrays, then ended
    in a TypeError formatting a missing surface integral (--json: exit 0)."""
    from omegaturn.commands import heightmap
    from omegaturn.quasistatic import SolverSettings
    monkeypatch.setattr(heightmap, "solver_settings", lambda args: SolverSettings(
        n_steps=args.steps, tol=1e-300, max_iter=1, eps_stages=(1e-1,), refine=False))
    for extra in ([], ["--json"]):
        rc = main(["heightmap", "--gait", str(examples_dir / "omega_turn.json"), "--grid", "8", "--steps", "16",
                   "-o", str(tmp_path / "h.png"), "--save", str(tmp_path / "h.npz")] + extra)
        cap = capsys.readouterr()
        assert rc == 3 and cap.out == "" and cap.err.startswith("omegaturn: not converged: heightmap: ")
        assert cap.err.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_heightmap_figure_suffix_is_checked_before_any_work(tmp_path, capsys):
    rc = main(["heightmap", "--grid", "8", "--steps", "8", "-o", str(tmp_path / "x.txt")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "must end with .png" in err and list(tmp_path.iterdir()) == []
