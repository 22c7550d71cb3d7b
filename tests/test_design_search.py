"""The global strategy of the direct method (issue 12), on small budgets: seeds agree, a result is
never worse than its best start or any local run, the record says which start won and how many
distinct local optima were found, and the optimize command's exits (2 bad input, 3 no gait)."""

from pathlib import Path

import numpy as np
import pytest

from omegaturn import Robot, SolverSettings, design
from omegaturn.cli import main
from omegaturn.design import OptimizeSettings, optimize_two_wave
from omegaturn.design.search import (
    DISTINCT_TOL_DEG,
    TurningOptimum,
    confirmations,
    distinct_optima,
    sobol_points,
)

DEG = np.pi / 180
# A coarse solver and a small budget keep this to seconds; the search logic is the same.
SOLVER = SolverSettings(n_steps=32)
ROBOT = Robot(n_joints=6, theta_max=75 * DEG)
SMALL = OptimizeSettings(n_starts=16, n_screen=8, screen_iter=10, n_local=2, phase_samples=32,
                         verify_samples=512)


@pytest.fixture(scope="module")
def two_seeds():
    return [optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=s, optimizer=SMALL, solver=SOLVER) for s in (0, 1)]


def test_two_seeds_agree(two_seeds):
    a, b = two_seeds
    assert a.feasible and b.feasible
    # Issue 12's requirement for the studies: the optimum within 1 deg over seeds (the two runs
    # start from different Sobol points; measured here: the same optimum to 1e-3 deg).
    assert abs(abs(a.objective_deg) - abs(b.objective_deg)) <= 1.0
    assert a.gait != b.gait or a.seed == b.seed  # different searches, not a copy


def test_result_is_never_worse_than_its_best_start_or_any_run(two_seeds):
    for res in two_seeds:
        best = abs(res.objective_deg)
        # same solver for the starts, the runs and the result: the comparison is exact (rounding)
        starts = [abs(s["objective_deg"]) for s in res.history["starts"] if s["objective_deg"] is not None]
        assert best >= max(starts) - 1e-9
        for r in res.history["runs"]:
            if r["objective_deg"] is not None:
                assert best >= abs(r["objective_deg"]) - 1e-9


def test_record_says_which_start_won_and_how_many_optima(two_seeds):
    res = two_seeds[0]
    h = res.history
    n = len(h["starts"])
    assert 0 <= res.selected_start < n and h["selected"]["start"] == res.selected_start
    assert len(h["screens"]) == min(SMALL.n_screen, n) and all(0 <= s["start"] < n for s in h["screens"])
    assert len(h["runs"]) == SMALL.n_local
    # the refined runs start where the best screens ended, one per optimum: a screen that ended
    # within DISTINCT_TOL_DEG of one already taken is skipped
    ranked = sorted((s for s in h["screens"] if s["screen_deg"] is not None), key=lambda s: -s["screen_deg"])
    distinct = []
    for s in ranked:
        if all(abs(s["screen_deg"] - t["screen_deg"]) > DISTINCT_TOL_DEG for t in distinct):
            distinct.append(s)
    assert [r["start"] for r in h["runs"]] == [s["start"] for s in distinct[:SMALL.n_local]]
    taken = [abs(h["screens"][[s["start"] for s in h["screens"]].index(r["start"])]["screen_deg"]) for r in h["runs"]]
    assert all(abs(a - b) > DISTINCT_TOL_DEG for i, a in enumerate(taken) for b in taken[:i])
    assert h["distinct_optima"] == distinct_optima(h["runs"]) >= 1
    assert h["confirmations"] == confirmations(h["runs"], res.objective_deg) >= 1
    rec = res.record()
    assert rec["selected_start"] == res.selected_start and rec["history"]["distinct_optima"] >= 1


def test_distinct_optima_and_confirmations_count_what_they_say():
    runs = [{"objective_deg": v} for v in (91.9, -91.905, 91.5, 60.0, None)]
    assert distinct_optima(runs) == 3  # 91.9 and its mirror 91.905 are one optimum within 0.01 deg
    assert confirmations(runs, 91.905) == 3  # within max(1 deg, 2 %) = 1.84 deg
    assert confirmations(runs, 60.0) == 4


def test_sobol_starts_are_seeded_and_fill_the_box():
    a, b = sobol_points(48, 6, 3), sobol_points(48, 6, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, sobol_points(48, 6, 4))
    assert a.shape == (48, 6) and a.min() >= 0 and a.max() < 1
    # a scrambled Sobol set of 64 has exactly 8 points in every eighth of each axis (stratified)
    c = sobol_points(64, 6, 0)
    assert all(np.array_equal(np.bincount((c[:, d] * 8).astype(int), minlength=8), np.full(8, 8)) for d in range(6))


def test_exact_and_difference_gradients_find_the_same_optimum():
    opt = {"n_starts": 8, "n_screen": 0, "n_local": 1, "phase_samples": 32, "verify_samples": 512}
    ex = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=2, optimizer=OptimizeSettings(**opt), solver=SOLVER)
    fd = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=2, optimizer=OptimizeSettings(gradient="fd", **opt),
                           solver=SOLVER)
    # Same start, same local optimum; the differences' O(h^2) gradient error (h = 1e-4) moves the
    # end point within SLSQP's tolerance (measured 0.01 deg), and costs 12 simulations per gradient.
    assert abs(abs(ex.objective_deg) - abs(fd.objective_deg)) <= 0.05
    assert ex.n_evaluations < fd.n_evaluations / 3


def test_cli_no_feasible_gait_is_exit_3_and_no_file(tmp_path, capsys, monkeypatch):
    def nothing(robot, **kw):
        opt = TurningOptimum(x=np.full(6, np.nan), gait=None, objective=float("nan"), converged=False,
                             feasible=False, margins={}, history={}, message="no feasible start was found",
                             n_evaluations=0, time_s=0.0)
        return design.OptimizationResult(gait=None, robot=robot, objective_deg=float("nan"), converged=False,
                                         feasible=False, margins={}, history={}, method="direct", seed=0,
                                         message=opt.message, time_s=0.0, n_evaluations=0)

    monkeypatch.setattr(design, "optimize_two_wave", nothing)
    out = tmp_path / "g.json"
    assert main(["optimize", "--no-progress", "-o", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no feasible gait" in err[0]
    assert not out.exists()
    # the folders made for the output go again, the user's own stays (review 2026-12-25: an
    # exit 3 left sub/dir/ behind)
    (tmp_path / "mine").mkdir()
    assert main(["optimize", "--no-progress", "-o", str(tmp_path / "mine" / "sub" / "dir" / "g.json")]) == 3
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["mine"]
    assert main(["simulate", str(Path(__file__).parent.parent / "examples" / "omega_turn.json"),
                 "--frames", str(tmp_path / "mine" / "new" / "f.png")]) == 0  # written: kept
    assert (tmp_path / "mine" / "new" / "f.png").exists()


def test_cli_bad_optimizer_input_is_one_line(capsys):
    for argv, word in ((["--theta-max-deg", "0"], "--theta-max-deg"), (["--family", "snake"], "family"),
                       (["--min-joint-margin-deg", "90", "--theta-max-deg", "90"], "min_joint_margin_deg"),
                       # each local run refines a start: 3 of 2 ran 2, silently (review 2026-12-25)
                       (["--local", "3"], "--local: 3 local runs need as many starts; at most 2")):
        try:
            code = main(["optimize", "--no-progress", "--starts", "2", "--local", "1", *argv, "-o", "x.json"])
        except SystemExit as stop:  # a flag the parser refuses
            code = stop.code
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and word in err[0]
    # with the progress bar on (no --no-progress): a limit too tight for the search's safety margin
    # is found before the search starts, so stderr holds the one line and no bar
    for argv, word in ((["--theta-max-deg", "0.001"], "theta_max_deg: 0.001 deg admits no gait"),
                       (["--min-joint-margin-deg", "89.999", "--theta-max-deg", "90"], "min_joint_margin_deg: 89.999")):
        assert main(["optimize", "--starts", "2", "--local", "1", *argv, "-o", "x.json"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "\r" not in err and err.startswith("omegaturn: error: ") and word in err
    with pytest.raises(ValueError, match="gradient"):
        OptimizeSettings(gradient="adjoint")
    with pytest.raises(ValueError, match="n_screen"):
        OptimizeSettings(n_screen=-1)


@pytest.mark.slow(reason="optimizes in subprocesses with two thread counts")
def test_optimum_does_not_depend_on_the_blas_thread_count(tmp_path):
    """The same seed and budget give the same optimum, to the last bit, whether OpenBLAS may use one
    thread or all cores (SLSQP's rounding would otherwise depend on the machine: omegaturn._threads).
    A search in a fresh process imports neither scipy.stats nor scipy.interpolate (about 0.4 and
    0.2 s of CPU of every such process: the starts come from omegaturn.design.sobol)."""
    import json
    import os
    import subprocess
    import sys
    code = ("import json, math; from omegaturn import Robot; from omegaturn.design import OptimizeSettings, "
            "optimize_two_wave; r = optimize_two_wave(Robot(n_joints=6), k_f=1.5, k_o=1.0, seed=3, "
            "optimizer=OptimizeSettings(n_starts=4, n_screen=4, n_local=1, max_iter=10)); "
            "import sys; print(json.dumps([r.objective_deg, r.gait.to_file_dict(), "
            "[m for m in ('scipy.stats', 'scipy.interpolate') if m in sys.modules]]))")
    procs = []  # both at once: each is mostly its own start-up and optimization, on its own core
    for threads in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        procs.append(subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, env=env))
    out = []
    try:
        for p in procs:
            stdout, stderr = p.communicate(timeout=300)
            assert p.returncode == 0, stderr[-2000:]
            out.append(json.loads(stdout.strip().splitlines()[-1]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert out[0] == out[1]
    assert out[0][2] == []


def test_result_is_checked_at_the_refined_time_step(two_seeds):
    # The search simulates at a fixed n_steps (here 32); the result is simulated again as
    # `simulate` does, with the step refined until the body turns <= 10 deg per step and the
    # rotation agrees with the one at twice the steps. For these gaits 32 steps are too coarse by
    # that check (0.15 deg from 32 to 64 steps), so the refined count is above the search's and the
    # message says so wherever the two differ by more than 0.1 deg.
    for res in two_seeds:
        ref = res.history["refined"]
        assert ref["search_n_steps"] == SOLVER.n_steps and ref["n_steps"] >= SOLVER.n_steps and ref["resolved"]
        off = abs(ref["objective_deg"] - res.objective_deg)
        assert ("refined simulation" in res.message) == (off > 0.1), (off, res.message)
        assert ref["n_steps"] > SOLVER.n_steps and off < 0.5


def test_warm_start_from_a_neighbour_is_never_lost(two_seeds):
    # Continuation: the optimum of k_o = 1 given as a warm start to k_o = 0.9 on a budget too small
    # to find much by itself (2 random starts). The warm start is shrunk into the new constraints
    # if it violates them, screened and refined like any start, so the result is at least what the
    # warm start itself reaches there (its own rotation, simulated at the new k_o).
    from omegaturn.design import TwoWaveFamily
    from omegaturn.quasistatic import rotation_per_cycle
    x = TwoWaveFamily.for_robot(ROBOT, k_f=1.5, k_o=1.0).vector(two_seeds[0].gait)
    tiny = OptimizeSettings(n_starts=2, n_screen=3, screen_iter=10, n_local=1, phase_samples=32, verify_samples=512)
    cold = optimize_two_wave(ROBOT, k_f=1.5, k_o=0.9, seed=5, optimizer=tiny, solver=SOLVER)
    warm = optimize_two_wave(ROBOT, k_f=1.5, k_o=0.9, seed=5, optimizer=tiny, solver=SOLVER, x0s=[x])
    fam = TwoWaveFamily.for_robot(ROBOT, k_f=1.5, k_o=0.9)
    start = warm.history["starts"][0]
    assert np.allclose(start["x"], x) or np.all(np.abs(start["x"]) <= np.abs(x) + 1e-12)  # as is, or shrunk
    r0, _ = rotation_per_cycle([fam.gait(start["x"])], ROBOT, solver=SOLVER)
    assert abs(warm.objective_deg) >= abs(np.degrees(r0[0])) - 1e-9
    assert abs(warm.objective_deg) >= abs(cold.objective_deg) - 1.0


def test_screening_with_differences_only_where_asked():
    # A medium without exact gradients (here: differences forced) is screened only with
    # screen_fd; the screens are then recorded, and the result is never worse than its best screen
    # (the granular study's budget asks for it: a screened search found the omega turn's granular
    # optimum within 0.27 deg over seeds 0-4, the unscreened one 6.5 deg apart).
    opt = {"n_starts": 6, "n_screen": 6, "n_local": 1, "screen_iter": 3, "max_iter": 6, "phase_samples": 32,
           "verify_samples": 512, "gradient": "fd"}
    plain = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=2, optimizer=OptimizeSettings(**opt), solver=SOLVER)
    screened = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=2, optimizer=OptimizeSettings(screen_fd=True, **opt),
                                 solver=SOLVER)
    assert plain.history["screens"] == []
    screens = screened.history["screens"]
    assert len(screens) == 6 and all(r["iterations"] <= 3 for r in screens)
    assert screened.n_evaluations > plain.n_evaluations
    best_screen = max(abs(r["screen_deg"]) for r in screens if r["screen_deg"] is not None)
    assert abs(screened.objective_deg) >= best_screen - 1.0  # the coarse screen's value, refined
    with pytest.raises(Exception, match="screen_fd: expected true or false"):
        OptimizeSettings(screen_fd="yes")


def test_granular_budget_screens_every_start_in_full_mode_only():
    from omegaturn.studies.tasks import optimizer_budget
    full, quick = optimizer_budget(False, "granular"), optimizer_budget(True, "granular")
    # 96 starts: 48 left the k_o = 0 two-wave turn 4.1 deg low for one seed of five (optimizer.md)
    assert full.n_screen == full.n_starts == 96 and full.screen_iter == 20 and full.n_local == 6
    assert full.gradient == "auto"  # the implicit gradient (screen_fd only if "fd" is asked for)
    assert quick.n_screen == 0
    assert not optimizer_budget(False, None).screen_fd  # Coulomb: exact gradients, screened anyway
    # the offset turn's two parameters: the default counts (seeds 0-4 agree at 24, 48 and 96 starts)
    off = optimizer_budget(False, "granular", "offset")
    assert off.n_screen == off.n_starts == OptimizeSettings().n_starts and off.n_local == OptimizeSettings().n_local
    assert optimizer_budget(True, "granular", "offset") == quick
    assert optimizer_budget(False, None, "offset") == OptimizeSettings()
    # hard ground: quick mode searches with the full budget, so the conditions both modes hold get
    # the same optimum (docs/concepts/optimizer.md, Budgets; a smaller one missed by 2-10 deg)
    for family in ("two-wave", "offset"):
        assert optimizer_budget(True, None, family) == optimizer_budget(False, None, family) == OptimizeSettings()


def test_cli_optimize_takes_the_granular_budget_except_what_the_user_gave():
    from omegaturn.commands.optimize import budget_for
    from omegaturn.media import Coulomb, parse_medium
    from omegaturn.studies.tasks import optimizer_budget
    base, study = OptimizeSettings(), optimizer_budget(False, "granular")
    g = budget_for(base, parse_medium("granular"))
    assert (g.n_starts, g.n_screen, g.n_local, g.screen_fd) == (study.n_starts, study.n_screen, study.n_local, True)
    mine = budget_for(OptimizeSettings(n_starts=10, n_local=2), parse_medium("granular"), starts_given=True,
                        local_given=True)
    assert (mine.n_starts, mine.n_screen, mine.n_local) == (10, 10, 2)  # every given start screened
    assert budget_for(base, Coulomb()) is base  # exact gradients: screened as it is


def test_a_granular_search_is_screened_with_its_implicit_gradient():
    # Granular RFT has the implicit-function gradient, so its starts are screened without
    # screen_fd, and the result is never worse than its best screen.
    from omegaturn.media import parse_medium
    opt = OptimizeSettings(n_starts=3, n_screen=3, n_local=1, screen_iter=3, max_iter=6, phase_samples=32,
                           verify_samples=512)
    res = optimize_two_wave(ROBOT, k_f=1.5, k_o=1.0, seed=1, optimizer=opt, medium=parse_medium("granular"))
    screens = res.history["screens"]
    assert len(screens) == 3 and all(r["iterations"] <= 3 for r in screens)
    best_screen = max(abs(r["screen_deg"]) for r in screens if r["screen_deg"] is not None)
    assert res.feasible and abs(res.objective_deg) >= best_screen - 1.0
