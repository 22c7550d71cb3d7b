"""Study bookkeeping: grids, summaries and claims from known rows, row merging, caching."""

import warnings

import pytest

from omegaturn.report import disagreement
from omegaturn.studies import tasks as tasks_mod
from omegaturn.studies.hard_ground import (AmplitudeStudy, JointNumberStudy, SpatialFrequencyStudy,
                                           StudyConfig, ko_grid)
from omegaturn.studies.paper import paper_rows
from omegaturn.studies.reproduce import merge_rows
from omegaturn.studies.results import StudyResult, paper_result


def test_ko_grid():
    assert ko_grid(1.5, 0.25) == [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5]
    assert ko_grid(1.0, 0.5, must=(0.75,)) == [0.0, 0.5, 0.75, 1.0]
    assert ko_grid(2.0, 0.5)[-1] == 2.0


def _rows(study, value):
    """Fake finished rows for a study's tasks: |rotation| = value(task)."""
    out = []
    for t in study.tasks():
        from dataclasses import asdict
        out.append({"task": asdict(t), "abs_rotation_deg": value(t), "gait": None})
    return out


def test_amplitude_claim_from_known_rows():
    s = AmplitudeStudy(StudyConfig(quick=True))
    # omega (k_o = 1) gains 90 deg from theta 60 -> 90, offset 30, geometric 10: ratio 3 -> holds
    def val(t):
        scale = (t.theta_max_deg - 60) / 30
        if t.family == "offset":
            return 10 + 30 * scale
        return {1.0: 20 + 90 * scale, 1.5: 5 + 10 * scale}.get(t.k_o, 15.0)
    summ = s.summarize(_rows(s, val))
    claim = summ.claims[0]
    assert claim.holds is True
    assert claim.numbers["omega_range_deg"] == pytest.approx(90)
    assert claim.numbers["offset_eq5_range_deg"] == pytest.approx(30)
    assert summ.claims[1].holds is True
    rows = {r.id: r for r in summ.paper_rows}
    assert rows["amplitude/theta_max=75/omega"].simulated_deg == pytest.approx(65)
    assert rows["amplitude/theta_max=75/omega"].difference_deg == pytest.approx(65 - 64.2)
    # The row's condition is a field (the report reads it; nobody parses the id).
    assert rows["amplitude/theta_max=75/omega"].condition == {"theta_max_deg": 75.0, "k_o": 1.0}

    def val2(t):  # omega range only 1.2x the ranges of both offset turns: both claims fail
        scale = (t.theta_max_deg - 60) / 30
        return 10 + (36 if t.family == "offset" or t.k_o == 0 else 43) * scale
    claims = s.summarize(_rows(s, val2)).claims
    assert claims[0].holds is False and claims[1].holds is False


def test_spatial_frequency_claim():
    s = SpatialFrequencyStudy(StudyConfig(quick=True))
    def val(t):
        if t.family == "offset":
            return {1.0: 10, 1.5: 40, 2.0: 70}[t.k_f]
        if t.k_o == 1.0:
            return 100.0 if t.k_f != 1.0 else 95.0
        if t.k_o == t.k_f:
            return {1.0: 95, 1.5: 10, 2.0: 5}[t.k_f]
        return 30.0
    c = s.summarize(_rows(s, val)).claims[0]
    assert c.holds is True and c.numbers["omega_spread"] == pytest.approx(5 / (295 / 3))


def test_joint_number_peak():
    s = JointNumberStudy(StudyConfig(quick=True))
    def val(t):
        peak = 0.75 if t.n_joints < 8 else 1.0
        return 100 - 50 * abs(t.k_o - peak)
    summ = s.summarize(_rows(s, val))
    assert summ.data["local_maximum_k_o"] == {6: 0.75, 7: 0.75, 8: 1.0}
    assert summ.claims[0].holds is True


def test_merge_rows_covers_every_paper_row_once():
    row = paper_result("amplitude/theta_max=90/omega", 100.0, model="quasi-static, Coulomb friction")
    rows = merge_rows({"x": StudyResult(name="x", paper_rows=(row,))},
                      {"granular": "not run here", "compliance": "compliance unavailable: no mujoco"})
    ids = [r.id for r in rows]
    assert ids == [p["id"] for p in paper_rows()]
    by = {r.id: r for r in rows}
    assert by["amplitude/theta_max=90/omega"].simulated_deg == 100.0
    # The hard-ground row of the physics-engine study never takes the quasi-static value.
    assert by["hard_ground/omega"].simulated_deg is None
    assert "MuJoCo" in by["hard_ground/omega"].reason and "no mujoco" in by["hard_ground/omega"].reason
    assert by["granular/omega"].simulated_deg is None and by["granular/omega"].reason == "not run here"


def test_packaged_paper_results_match_shared(tmp_path):
    import json
    from pathlib import Path
    shared = Path(__file__).resolve().parents[1].parent / "shared" / "paper_results.json"
    if not shared.exists():
        pytest.skip("../shared/paper_results.json not beside this checkout")
    assert json.loads(shared.read_text())["rows"] == paper_rows()


def test_disagreement_words():
    assert disagreement({"simulated_deg": 100, "paper_mean_deg": 108, "paper_std_deg": 2.1}) is None
    msg = disagreement({"simulated_deg": 60, "paper_mean_deg": 108, "paper_std_deg": 2.1})
    assert "48.0 deg lower" in msg


def test_run_tasks_uses_the_cache(tmp_path, monkeypatch):
    calls = []

    def fake(task):
        from dataclasses import asdict
        calls.append(task)
        return {"task": asdict(task), "key": task.key(), "rotation_deg": None, "abs_rotation_deg": None,
                "gait": None}

    monkeypatch.setattr(tasks_mod, "run_task", fake)
    ts = [tasks_mod.TurnTask(k_o=0.5), tasks_mod.TurnTask(k_o=1.0), tasks_mod.TurnTask(k_o=0.5)]
    rows = tasks_mod.run_tasks(ts, workers=1, cache=tmp_path)
    assert len(calls) == 2 and len(rows) == 3 and rows[0] == rows[2]
    assert len(list(tmp_path.glob("turn-task-*.json"))) == 2  # stored
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # run again without a warning: not damaged, only unvouched
        tasks_mod.run_tasks(ts, workers=1, cache=tmp_path)
    # a row without a number (no feasible gait found) is run again: a cached "nothing" cannot be
    # told from an erased number (rows with numbers are reused: tests/test_cache.py)
    assert len(calls) == 4


@pytest.mark.slow(reason="runs reproduce end to end")
def test_reproduce_report_files(tmp_path, monkeypatch):
    """The whole reproduce -> report path with fake optimizations (fast): every file, every row."""
    import json
    from dataclasses import asdict

    from omegaturn import TwoWave
    from omegaturn.report import write_report
    from omegaturn.studies.reproduce import reproduce

    gait = TwoWave.example().to_file_dict()

    def fake(task):
        v = 10.0 + 50 * task.k_o + task.theta_max_deg / 10
        return {"task": asdict(task), "key": task.key(), "abs_rotation_deg": v, "rotation_deg": v,
                "feasible": True, "optimizer_converged": True, "message": "fake", "gait": gait,
                "seconds": 0.0}

    monkeypatch.setattr(tasks_mod, "run_task", fake)
    res = reproduce(quick=True, workers=1, cache=tmp_path / "cache", mujoco=False, granular=False)
    index = write_report(res, tmp_path / "report")
    out = json.loads((tmp_path / "report" / "results.json").read_text())
    assert out["mode"].startswith("quick mode") and out["config"]["quick"] is True
    assert [r["id"] for r in out["rows"]] == [p["id"] for p in paper_rows()]
    by = {r["id"]: r for r in out["rows"]}
    assert by["amplitude/theta_max=90/omega"]["simulated_deg"] == pytest.approx(10 + 50 + 9)
    assert by["granular/omega"]["simulated_deg"] is None and by["granular/omega"]["reason"]
    for f in ("README.md", "amplitude_modulation.png", "spatial_frequency.png", "joint_number.png",
              "frames_omega_theta_max_90.png", "frequency_turn.png"):
        assert (tmp_path / "report" / f).exists(), f
    html = index.read_text()
    assert "amplitude/theta_max=75/omega" in html and "claims" in html
    # Which library releases computed it (the MuJoCo rows move with MuJoCo's release).
    import numpy
    libs = out["config"]["libraries"]
    assert libs["numpy"] == numpy.__version__ and "python" in libs and "mujoco" in libs
    line = f"numpy {numpy.__version__}"
    assert line in html and line in (tmp_path / "report" / "README.md").read_text()
    # The mode is on the first line and on every table (issue 10: a quick report says it is quick).
    md = (tmp_path / "report" / "README.md").read_text().splitlines()
    assert md[0].startswith("# omegaturn reproduction report (quick mode")
    tables = [i for i, line in enumerate(md) if line.startswith("| id ")]
    assert tables and all("quick mode" in md[i - 2] for i in tables)
    assert all("quick mode" in h for h in html.split("<caption>")[1:])
    assert by["hard_ground/omega"]["simulated_deg"] is None and "MuJoCo" in by["hard_ground/omega"]["reason"]


def test_frequency_sweep_and_reference_claim():
    from omegaturn.studies.hard_ground import frequency_turn_sweep, reference_gait_claim
    f = frequency_turn_sweep(k_vs=(1.0, 1.5))
    by = {p["k_v"]: p for p in f.rows}
    # k_v = k_h is plain sidewinding: it barely turns; k_v = 1 turns (quasi-static model)
    assert by[1.5]["abs_rotation_deg"] < 5 < by[1.0]["abs_rotation_deg"]
    assert f.data["best"]["k_v"] == 1.0
    amp = {"curves": {"90.0": [{"k_o": 1.0, "abs_rotation_deg": 100.0}, {"k_o": 1.5, "abs_rotation_deg": 10.0}]},
           "offset_eq5": {"90.0": 50.0}}
    c = reference_gait_claim(amp, {}, f)
    assert c.holds is True and c.numbers["frequency_best_k_v"] == by[1.0]["abs_rotation_deg"]
    amp["curves"]["90.0"][0]["abs_rotation_deg"] = 40.0
    assert reference_gait_claim(amp, {}, f).holds is False
