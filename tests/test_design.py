"""The design package's contracts: one eq. (1)+(4), one registry, picklable families, counts in
results, the deprecated aliases, best-so-far checkpoints and the optimize command's edges."""

import json
import pickle
import warnings

import numpy as np
import pytest

import omegaturn.design as design
from omegaturn import Robot, SolverSettings, TwoWave
from omegaturn.cli import main
from omegaturn.control import wave_basis
from omegaturn.design import (FAMILIES, OffsetFamily, OptimizeSettings, TwoWaveFamily, maximize_turning)
from omegaturn.gaits import TEMPLATES, Geometric
from omegaturn.gaits.two_wave import two_wave_angles
from omegaturn.geometry.feasibility import gait_margins
from omegaturn.geometry.shape_space import shape_angles, simple_functions
from omegaturn.io import load_gait

DEG = np.pi / 180
SOLVER = SolverSettings(n_steps=32, n_quad=2)
FAST = OptimizeSettings(n_starts=6, n_local=2, max_iter=10, phase_samples=32, verify_samples=512)
TAU = np.linspace(0, 2 * np.pi, 37)
Registry = type(TEMPLATES)  # the package's one registry class


def eq1_eq4(tau, N, k_f, k_o, a_f, gamma, phi_f, A_o, phi_o, psi):
    """Eq. (1) with eq. (4), written out joint by joint from the paper (independent of the code)."""
    out = np.zeros((len(tau), N))
    for t, ta in enumerate(tau):
        tf = ta + psi
        Af = a_f * (gamma + np.sin(tf + phi_f))
        Ao = A_o * (1 + np.sin(ta + phi_o))
        for i in range(1, N + 1):
            out[t, i - 1] = Af * np.sin(tf + 2 * np.pi * k_f * i / N) + Ao * np.sin(ta + 2 * np.pi * k_o * i / N)
    return out


def random_gaits(n=6, seed=0):
    rng = np.random.default_rng(seed)
    return [TwoWave(int(rng.integers(3, 12)), *rng.uniform(0, 2, 2), *rng.uniform(0, 1.2, 6)) for _ in range(n)]


# --- eq. (1) + (4): one implementation, every former copy gives the same angles --------------------

@pytest.mark.parametrize("gait", random_gaits())
def test_template_matches_the_paper_written_out(gait):
    # summation order differs from the vectorized code: agreement to rounding (1e-12 rad)
    ref = eq1_eq4(TAU, gait.n_joints, gait.k_f, gait.k_o, gait.a_f, gait.gamma, gait.phi_f, gait.A_o,
                  gait.phi_o, gait.psi)
    assert np.allclose(gait.angles(TAU), ref, rtol=0, atol=1e-12)
    # rates: the phase derivative, against central differences (error O(h^2) ~ 1e-10)
    h = 1e-5
    fd = (gait.angles(TAU + h) - gait.angles(TAU - h)) / (2 * h)
    assert np.allclose(gait.rates(TAU), fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("gait", random_gaits(seed=1))
def test_former_copies_give_the_same_angles(gait):
    theta = gait.angles(TAU)
    # control/admittance.py: the controller's wave basis (nominal amplitudes times sine terms)
    b = wave_basis(gait)
    ctrl = np.stack([b.angles(t, b.amplitudes(t)) for t in TAU])
    assert np.allclose(ctrl, theta, rtol=0, atol=1e-12)  # a 2-term dot product: rounding only
    # geometry/shape_space.py: eq. (1) at the shape variables of the gait's path (same function)
    f1, _, f2, _, psi = simple_functions(gait)
    m = np.stack([f1(TAU + psi), TAU + psi, f2(TAU), TAU], -1)
    assert np.array_equal(shape_angles(m, gait), theta)
    # design/: the family's batched evaluation (the same operations, broadcast)
    fam = TwoWaveFamily(gait.n_joints, gait.k_f, gait.k_o, bounds=[(-10, 10)] * 6)
    assert np.array_equal(fam.angles([gait, gait], TAU)[1], theta)
    # the geometric turn is the two-wave template with k_o = k_f
    geo = Geometric(**{k: v for k, v in gait.params().items() if k != "k_o"})
    assert np.array_equal(geo.angles(TAU), gait.replace(k_o=gait.k_f).angles(TAU))


def test_batched_evaluation_broadcasts_parameters():
    gs = random_gaits(4, seed=2)
    gs = [g.replace(n_joints=5) for g in gs]
    P = {n: np.array([[getattr(g, n)] for g in gs]) for n in ("k_f", "k_o", "a_f", "gamma", "phi_f", "A_o",
                                                            "phi_o", "psi")}
    th, dth = two_wave_angles(TAU, n_joints=5, rates=True, **P)
    assert th.shape == dth.shape == (4, len(TAU), 5)
    assert np.array_equal(th, np.stack([g.angles(TAU) for g in gs]))
    assert np.array_equal(dth, np.stack([g.rates(TAU) for g in gs]))


# --- the registry --------------------------------------------------------------------------------

def test_registry_contract():
    reg = Registry("widget")

    @reg.register("b")
    class B:
        pass

    reg.add("a", 1)
    assert reg.get("b") is B and reg["a"] == 1
    assert reg.names() == ("a", "b") and list(reg) == ["a", "b"] and len(reg) == 2
    assert "a" in reg and "c" not in reg and ["a"] not in reg
    with pytest.raises(ValueError) as e:
        reg.get("c")
    assert str(e.value) == "widget: 'c' is not one of a, b"
    with pytest.raises(RuntimeError, match="twice"):
        reg.add("a", 2)
    assert reg["a"] == 1


def test_templates_and_families_are_registries():
    assert isinstance(TEMPLATES, Registry) and isinstance(FAMILIES, Registry)
    assert TEMPLATES.get("two-wave") is TwoWave and FAMILIES.get("two-wave") is TwoWaveFamily
    with pytest.raises(ValueError, match="template: 'nope' is not one of frequency, geometric"):
        TEMPLATES.get("nope")
    with pytest.raises(ValueError, match="template: \\['two-wave'\\] is not one of"):
        TEMPLATES.get(["two-wave"])  # unhashable input: the same one-line error, no TypeError


# --- families --------------------------------------------------------------------------------------

def test_families_are_picklable_and_name_their_slots():
    robot = Robot(n_joints=6, theta_max=75 * DEG)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    assert pickle.loads(pickle.dumps(fam)) == fam
    x = np.array([0.5, 0.2, 7.0, 0.4, -4.0, 1.0])
    z = fam.neutral(x)
    assert z[fam.names.index("a_f")] == 0 and z[fam.names.index("A_o")] == 0
    assert np.max(np.abs(fam.gait(z).angles(TAU))) == 0  # the neutral point is the straight body
    w = fam.wrap(x)
    assert np.all(np.abs(w[[2, 4, 5]]) <= np.pi) and np.allclose(fam.gait(w).angles(TAU), fam.gait(x).angles(TAU))
    assert np.array_equal(fam.vector(fam.gait(x)), x)
    off = OffsetFamily.for_robot(robot, k=1.5)
    assert pickle.loads(pickle.dumps(off)) == off and np.array_equal(off.neutral([0.3, 0.2]), [0, 0])
    assert np.allclose(off.box, [[0, 75 * DEG], [-75 * DEG, 75 * DEG]])


# --- the engine: counts, workers, aliases, checkpoints -------------------------------------------

@pytest.fixture(scope="module")
def offset_run():
    robot = Robot(n_joints=6, theta_max=60 * DEG)
    seen = []
    res = maximize_turning(OffsetFamily.for_robot(robot, k=1.5), robot, seed=2, optimizer=FAST, solver=SOLVER,
                           checkpoint=lambda g, r, note: seen.append((g, r, note)))
    return robot, res, seen


def test_result_carries_counts_and_the_winning_start(offset_run):
    robot, res, _ = offset_run
    runs, starts = res.history["runs"], res.history["starts"]
    assert res.feasible and res.n_starts == len(starts) == FAST.n_starts
    assert len(runs) == FAST.n_local
    # every run counts its own simulations; the engine adds the starts and the final comparison
    assert res.n_evaluations >= sum(r["n_evaluations"] for r in runs) + res.n_starts + len(runs)
    sel = res.history["selected"]
    assert res.selected_start == sel["start"]
    won = runs[sel["index"]] if sel["kind"] == "run" else None
    assert won is None or won["start"] == res.selected_start
    if won is not None:
        assert np.isclose(won["objective_deg"], res.objective_deg, atol=1e-12)


def test_checkpoints_are_feasible_and_improving(offset_run):
    robot, res, seen = offset_run
    assert seen, "the best start is always reported"
    vals = [abs(r) for _, r, _ in seen]
    assert all(b > a for a, b in zip(vals, vals[1:]))
    assert vals[-1] <= abs(res.objective) + 1e-12  # the result is never worse than a checkpoint
    for g, _, _ in seen:
        m = gait_margins(g, robot, n_phase=512)
        assert m.joint_limit_margin >= 0 and m.clearance >= 0


def test_height_method_checkpoints_improve_to_its_result():
    robot = Robot(n_joints=6, theta_max=75 * DEG)
    seen = []
    res = design.optimize_two_wave(robot, k_f=1.5, k_o=1.0, method="height", seed=1, solver=SOLVER,
                                   optimizer=OptimizeSettings(n_starts=6, phase_samples=32, verify_samples=512,
                                                              height_grid=16, height_rounds=1, height_starts=1),
                                   checkpoint=lambda g, r, note: seen.append((g, r)))
    vals = [abs(r) for _, r in seen]
    assert len(vals) >= 2 and all(b > a for a, b in zip(vals, vals[1:]))  # the start, then accepted steps
    # the last checkpoint is the result, up to the file form's rounding of the phases (1e-9 deg)
    assert seen[-1][0] == res.gait and np.isclose(np.degrees(vals[-1]), abs(res.objective_deg), rtol=0, atol=1e-9)


def test_workers_give_the_same_result_and_counts():
    robot = Robot(n_joints=6, theta_max=60 * DEG)
    fam = OffsetFamily.for_robot(robot, k=1.5)
    one = maximize_turning(fam, robot, seed=5, optimizer=FAST, solver=SOLVER)
    two = maximize_turning(fam, robot, seed=5, optimizer=OptimizeSettings(**{**FAST.__dict__, "workers": 2}),
                           solver=SOLVER)
    assert one.gait == two.gait and one.objective == two.objective
    assert one.n_evaluations == two.n_evaluations  # counted in the runs, not summed from workers


def test_worker_count_does_not_change_the_count_with_checkpoints():
    """The checkpoints simulated every run so far after each batch of ``workers`` runs, so the
    evaluation count of one search depended on the worker count (1326 vs 1322, review 2026-12-25)."""
    robot = Robot(n_joints=6, theta_max=60 * DEG)
    fam = OffsetFamily.for_robot(robot, k=1.5)
    small = OptimizeSettings(**{**FAST.__dict__, "n_local": 3})
    res = [maximize_turning(fam, robot, seed=5, optimizer=OptimizeSettings(**{**small.__dict__, "workers": w}),
                            solver=SOLVER, checkpoint=lambda g, r, note: None) for w in (1, 2)]
    assert len(res[0].history["runs"]) == 3  # batches of 1, 1, 1 and of 2, 1
    assert res[0].gait == res[1].gait and res[0].n_evaluations == res[1].n_evaluations


def test_the_best_start_is_written_before_the_screens():
    """Ctrl-C during the screens (most of a search) kept nothing: the first checkpoint came after
    them (review 2026-12-25: 16.5 s into a 19.2 s granular search)."""
    robot = Robot(n_joints=6, theta_max=90 * DEG)
    events = []
    design.optimize_two_wave(robot, k_f=1.5, k_o=1.0, seed=0, solver=SOLVER,
                             optimizer=OptimizeSettings(n_starts=6, n_screen=6, n_local=2, max_iter=10,
                                                        phase_samples=32, verify_samples=512),
                             progress=lambda d, n, note: events.append(("progress", note)),
                             checkpoint=lambda g, r, note: events.append(("checkpoint", note)))
    screened = next(i for i, (kind, note) in enumerate(events) if kind == "progress" and "screening" in note)
    assert ("checkpoint", "best start") in events[:screened], events


def test_deprecated_settings_alias_warns_and_means_optimizer():
    robot = Robot(n_joints=6, theta_max=60 * DEG)
    fam = OffsetFamily.for_robot(robot, k=1.5)
    small = OptimizeSettings(n_starts=3, n_local=1, max_iter=3, phase_samples=16, verify_samples=256)
    new = maximize_turning(fam, robot, seed=1, optimizer=small, solver=SOLVER)
    with pytest.warns(DeprecationWarning, match="optimizer=") as caught:
        old = maximize_turning(fam, robot, seed=1, settings=small, solver=SOLVER)
    assert caught[0].filename == __file__  # the warning points at the caller's line, not the library
    assert old.gait == new.gait and old.objective == new.objective
    with pytest.raises(ValueError, match="optimizer"), pytest.warns(DeprecationWarning):
        maximize_turning(fam, robot, optimizer=small, settings=small)


def test_old_import_paths_still_work():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from omegaturn.geometry import optimize_two_wave as a
        from omegaturn.geometry.optimize import OptimizeSettings as b, two_wave_bounds
    assert a is design.optimize_two_wave and b is OptimizeSettings
    search, sample = two_wave_bounds(Robot(n_joints=6))
    assert search.shape == sample.shape == (6, 2)


def test_predictions_are_opt_in():
    robot = Robot(n_joints=5, theta_max=75 * DEG)
    tiny = dict(n_starts=3, n_local=1, max_iter=2, phase_samples=16, verify_samples=256)
    off = design.optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=OptimizeSettings(**tiny), solver=SOLVER)
    on = design.optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=OptimizeSettings(**tiny, prediction_grid=8),
                                  solver=SOLVER)
    assert OptimizeSettings().prediction_grid == 0 and off.predictions == {}
    assert set(on.predictions) == {"tau_f,A_f", "tau_o,A_o", "tau_f,tau_o"}
    assert on.gait == off.gait  # predictions never change the search


# --- the optimize command's edges --------------------------------------------------------------------

def exit_code(argv) -> int:
    """The command's exit code (argparse's own errors end in SystemExit)."""
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    return err[0]


def test_cli_bad_input_is_one_line_before_any_search(tmp_path, capsys):
    folder = tmp_path / "dir"
    folder.mkdir()
    for argv, word in ((["-o", str(folder)], "folder"),
                       (["--family", "snake", "-o", "x.json"], "family: 'snake' is not one of two-wave"),
                       (["--min-joint-margin-deg", "80", "--theta-max-deg", "80", "-o", str(tmp_path / "a.json")],
                        "min_joint_margin_deg"),
                       (["--seed", "1.5", "-o", "x.json"], "--seed"),
                       (["--workers", "0", "-o", "x.json"], "workers")):
        assert exit_code(["optimize", "--no-progress", "--starts", "2", "--local", "1", *argv]) == 2
        assert word in one_error_line(capsys)
    assert list(tmp_path.iterdir()) == [folder]  # nothing written


def test_cli_interrupt_keeps_the_best_gait_so_far(tmp_path, capsys, monkeypatch):
    gait = TwoWave.example()

    def interrupted(robot, **kw):
        kw["checkpoint"](gait, 0.5, "best start")
        raise KeyboardInterrupt

    monkeypatch.setattr(design, "optimize_two_wave", interrupted)
    out = tmp_path / "g.json"
    assert main(["optimize", "--no-progress", "--out", str(out)]) == 130  # --out: the hidden old alias
    assert "interrupted" in one_error_line(capsys)
    g, _ = load_gait(out)
    assert g == gait
    rec = json.loads(out.read_text())["optimization"]
    assert rec["provisional"] is True and np.isclose(rec["objective_deg"], np.degrees(0.5))
    assert [p.name for p in tmp_path.iterdir()] == ["g.json"]  # no temporary file left behind


def test_cli_interrupt_before_any_gait_writes_nothing(tmp_path, capsys, monkeypatch):
    def interrupted(robot, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(design, "optimize_two_wave", interrupted)
    assert main(["optimize", "--no-progress", "-o", str(tmp_path / "g.json")]) == 130
    assert "nothing written" in one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_cli_final_file_replaces_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["optimize", "--joints", "5", "--starts", "3", "--local", "1", "--steps", "24", "--quad", "2",
                 "--no-progress", "-o", str(out)]) == 0
    rec = json.loads(out.read_text())["optimization"]
    assert "provisional" not in rec and rec["feasible"] is True
    assert rec["n_starts"] == 3 and rec["selected_start"] is not None
    assert "best from start" in capsys.readouterr().out
