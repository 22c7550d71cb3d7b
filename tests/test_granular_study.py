"""The granular study's bookkeeping: rows keyed by the paper's ids, refinement never worse, ratio.

The optimizations themselves are the optimizer's (tested in test_geometry_optimize.py) and take
minutes in the granular medium; here they are replaced by fixed rows so that what the study does
with them can be checked exactly. The transfer and the sensitivity scan are real simulations.
"""

import json
import math

import numpy as np
import pytest

import omegaturn.studies.granular as gs
from omegaturn._validate import InputError
from omegaturn.gaits import Offset, TwoWave
from omegaturn.media import parse_medium
from omegaturn.quasistatic import simulate
from omegaturn.robot import Robot
from omegaturn.studies.paper import paper_row

OMEGA = TwoWave(8, 1.5, 1.0, math.radians(38), 0.14, math.radians(154), math.radians(45),
                math.radians(-149), math.radians(135)).to_file_dict()
GEOM = TwoWave(8, 1.5, 1.5, math.radians(30), 0.5, 0.0, math.radians(30), 0.0, math.radians(90)).to_file_dict()
OFF2 = TwoWave(8, 1.5, 0.0, math.radians(30), 0.5, 0.0, math.radians(20), 0.0, math.radians(90)).to_file_dict()
OFFSET = Offset(8, 1.5, math.radians(45), math.radians(20)).to_file_dict()
GAIT = {"omega": OMEGA, "offset": OFFSET, "offset_two_wave": OFF2, "geometric": GEOM}
# Made-up optimizer outcomes (deg): (granular, hard ground).
VALUES = {"omega": (60.0, 100.0), "offset": (50.0, 40.0), "offset_two_wave": (20.0, 30.0),
          "geometric": (10.0, 12.0)}


def fake_run_tasks(tasks, *, workers=None, cache=None, progress=None, warn=None, scheduler=None):
    rows = []
    for t in tasks:
        name = next(k for k, (fam, ko) in gs.GAITS.items() if fam == t.family and np.isclose(ko, t.k_o))
        v = VALUES[name][0 if t.medium is not None else 1]
        feasible = not (name == "geometric" and t.medium is not None)  # one infeasible condition
        rows.append({"task": {"family": t.family, "k_o": t.k_o, "medium": t.medium}, "feasible": feasible,
                     "optimizer_converged": True, "message": "converged: fake",
                     "rotation_deg": v if feasible else None, "abs_rotation_deg": v if feasible else None,
                     "converged": feasible, "gait": GAIT[name] if feasible else None})
        if progress:
            progress(len(rows), len(tasks), "")
    return rows


def fake_refine_all(jobs, *, workers=None, cache=None, warn=None, scheduler=None):
    # Refinement improves the omega turn to 70 deg and fails to beat the offset turn's 50 deg.
    out = []
    for family, k_o, *_ in jobs:
        name = next(k for k, (fam, ko) in gs.GAITS.items() if fam == family and np.isclose(ko, k_o))
        val = {"omega": 70.0, "offset": 45.0}.get(name)
        out.append({"feasible": val is not None, "optimizer_converged": True, "message": "fake refine",
                    "rotation_deg": val, "abs_rotation_deg": val, "converged": val is not None,
                    "gait": GAIT[name] if val is not None else None})
    return out


@pytest.fixture(scope="module")
def study():
    mp = pytest.MonkeyPatch()
    mp.setattr(gs, "run_tasks", fake_run_tasks)
    mp.setattr(gs, "_refine_all", fake_refine_all)
    calls = []
    try:
        yield gs.granular_study(medium="granular", progress=lambda d, t, n: calls.append((d, t))), calls
    finally:
        mp.undo()


def test_paper_rows_are_keyed_by_the_papers_ids(study):
    res, _ = study
    rows = {r.id: r for r in res.paper_rows}
    assert set(rows) == {"granular/omega", "granular/offset", "granular/geometric"}
    for pid, r in rows.items():
        assert r.paper_mean_deg == paper_row(pid)["mean_deg"]
        assert r.paper_std_deg == paper_row(pid)["std_deg"]
    # Refinement kept where better (omega 60 -> 70), refused where worse (offset stays 50).
    assert rows["granular/omega"].simulated_deg == 70.0
    assert rows["granular/offset"].simulated_deg == 50.0
    assert rows["granular/omega"].difference_deg == pytest.approx(70.0 - 78.5)
    # An infeasible condition gives no number but a reason.
    assert rows["granular/geometric"].simulated_deg is None and rows["granular/geometric"].reason
    assert rows["granular/offset"].details["two_wave_k_o_0_in_granular_deg"] == 20.0
    d = json.loads(json.dumps(res.to_dict()))  # plain data
    assert [r["id"] for r in d["paper_rows"]] == ["granular/omega", "granular/offset", "granular/geometric"]
    assert d["paper_rows"][0]["simulated_deg"] == 70.0


def test_full_rows_are_sure_and_quick_rows_say_they_are_not(study):
    # Quick mode's granular search is unscreened (12 starts, 1 local run): measured 6.8 deg below
    # the full run's screened optimum for the omega turn, so its rows name themselves unsure.
    res, _ = study
    assert all(r.optimizer_note is None for r in res.paper_rows)
    mp = pytest.MonkeyPatch()
    mp.setattr(gs, "run_tasks", fake_run_tasks)
    mp.setattr(gs, "_refine_all", fake_refine_all)
    try:
        quick = gs.granular_study(medium="granular", quick=True)
    finally:
        mp.undo()
    rows = {r.id: r for r in quick.paper_rows}
    assert rows["granular/omega"].simulated_deg == 70.0
    for rid in ("granular/omega", "granular/offset"):
        assert rows[rid].optimizer_note == gs.QUICK_GRANULAR_NOTE and "unsure" in rows[rid].optimizer_note
    assert rows["granular/geometric"].optimizer_note is None  # no value, a reason instead


def test_ratio_and_claims(study):
    res, calls = study
    assert res.data["ratio"]["omega_granular_over_hard_ground"] == pytest.approx(70.0 / 100.0)
    assert res.data["ratio"]["paper"] == pytest.approx(78.5 / 108.0)
    claims = {c.claim[:40]: c for c in res.claims}
    assert any(c.holds is None for c in claims.values())  # geometric missing: undecided
    assert any(c.holds is True for c in claims.values())  # 0.7 >= 0.5
    assert calls and calls[-1][0] == calls[-1][1] == 8  # 4 gaits x 2 media reported


def test_transfer_is_the_hard_ground_gait_in_the_granular_medium(study):
    res, _ = study
    law = parse_medium("granular")
    from omegaturn.io import gait_from_dict
    expect = simulate(gait_from_dict(OMEGA)[0], Robot(), law).rotation_deg_per_cycle
    assert res.data["transfer"]["omega"]["rotation_deg"] == pytest.approx(expect, abs=1e-9)
    rows = {r.id: r for r in res.paper_rows}
    assert rows["granular/omega"].details["hard_ground_optimum_in_granular_deg"] == pytest.approx(abs(expect))


def test_sensitivity_scan_moves_the_anisotropy(study):
    res, _ = study
    scan = res.data["sensitivity"]["hard_ground_optima"]
    an = [s["anisotropy"] for s in scan]
    assert np.all(np.diff(an) > 0)  # the scan scales f_perp up: anisotropy increases
    unit = next(s for s in scan if s["perp_scale"] == 1.0)
    # Factor 1 is the study's medium itself (tabulated through its own curves): 1e-3 deg.
    assert unit["rotation_deg"]["omega"] == pytest.approx(res.data["transfer"]["omega"]["rotation_deg"], abs=1e-3)


def test_bad_medium_is_refused_before_any_work():
    with pytest.raises(InputError, match="granular preset 'clay'"):
        gs.granular_study(medium="granular:clay")
    with pytest.raises(InputError, match="medium spec string"):
        gs.granular_study(medium=parse_medium("granular"))
