"""Turn by angle (issue 13): fewest cycles, final partial-amplitude cycle, |error| <= 1 deg in the
quasi-static model (verified by simulating the whole schedule, also at twice the time steps), and
the atlas's knob."""

import functools
import json
import math

import numpy as np
import pytest

from omegaturn.cli import main
from omegaturn.design import OptimizeSettings
from omegaturn.gaits import Offset, Serpenoid, TwoWave
from omegaturn.io import gait_from_dict
from omegaturn.media import Coulomb
from omegaturn.planning import build_atlas, load_atlas, turn_by_angle
from omegaturn.robot import Robot
from omegaturn.schedule import (
    Schedule,
    Segment,
    check_schedule,
    load_schedule,
    simulate_schedule,
)
from omegaturn.schedule.calibration import TurnCalibration
from omegaturn.schedule.closed_loop import ClosedLoopTurn

ROBOT = Robot()
OMEGA = TwoWave.example()  # +85.2 deg per cycle on hard ground


@functools.lru_cache(maxsize=None)
def _omega_turn(angle_deg):
    """``turn_by_angle(angle, OMEGA, ROBOT)``: deterministic, and its plan is frozen, so the tests
    that read the plan of the same angle share one computation (135 deg: four tests)."""
    return turn_by_angle(math.radians(angle_deg), OMEGA, ROBOT)


@pytest.mark.parametrize("angle_deg", [10, 135, 270, -45, -180])
def test_turn_by_angle_within_one_degree(angle_deg):
    plan = _omega_turn(angle_deg)
    # The target is 1 deg. The root finder's own tolerance is 0.01 deg; the re-simulation
    # at twice the time steps measures the time-discretization error (0.05 deg here).
    assert abs(plan.error_deg) <= 0.02
    assert abs(plan.fine_error_deg) <= 1.0
    # the schedule as written is what was verified
    assert simulate_schedule(plan.schedule, ROBOT).heading_change_deg == pytest.approx(
        math.degrees(plan.achieved_rad), abs=1e-9)
    assert check_schedule(plan.schedule, ROBOT).ok
    # fewest cycles: one cycle fewer at full amplitude cannot reach the angle
    n = int(round(plan.schedule.total_cycles))
    assert n == math.ceil(abs(angle_deg) / 85.16 - 1e-9) or n == math.ceil(abs(angle_deg) / 85.16) + 1
    if n > 1:
        short = simulate_schedule(type(plan.schedule)((Segment(OMEGA, n - 1),)), ROBOT)
        assert abs(short.heading_change_deg) < abs(angle_deg)


def test_turn_negative_is_the_mirror():
    a, b = _omega_turn(135), _omega_turn(-135)
    # the same layout and amplitude: rasterized swept areas of mirror images differ slightly, and
    # areas within 1 % are a tie broken by the fixed layout order
    assert b.partial_scale == pytest.approx(a.partial_scale, abs=1e-8)
    assert b.full_cycles == a.full_cycles and b.layout == a.layout


def test_turn_between_forward_segments_counts_their_motion():
    fwd = Serpenoid.example()
    plan = turn_by_angle(math.radians(90), OMEGA, ROBOT, before=(Segment(fwd, 1),), after=(Segment(fwd, 1),))
    assert abs(plan.error_deg) <= 0.02
    assert plan.schedule.segments[0].gait == fwd and plan.schedule.segments[-1].gait == fwd


def test_not_a_turning_gait_is_refused():
    with pytest.raises(ValueError, match="not a turning gait"):
        turn_by_angle(1.0, Serpenoid.example(), ROBOT)


def test_atlas_knob_is_monotone_and_cached(tmp_path):
    opt = OptimizeSettings(n_starts=6, n_local=1, max_iter=10)
    scales = np.linspace(0, 1, 6)
    a1 = build_atlas(ROBOT, optimizer=opt, scales=scales, kinds=("omega",), cache=tmp_path)
    c = a1.omega
    r = np.array(c.rotation_deg_per_cycle)
    assert r[0] == pytest.approx(0, abs=1e-9)  # zero amplitude, straight body: no motion
    assert c.monotone and np.all(np.diff(np.sign(r[-1]) * r) > 0)
    assert r[-1] == pytest.approx(c.optimizer["objective_deg"], abs=1e-6)  # scale 1 is the optimum
    assert np.all(np.diff(c.swept_area_bl2) > 0)  # a larger amplitude sweeps more ground
    assert "optimize_two_wave" in c.optimizer["function"]
    a2 = build_atlas(ROBOT, optimizer=opt, scales=scales, kinds=("omega",), cache=tmp_path)
    assert a2 == a1 and len(list(tmp_path.glob("*.json"))) == 1
    # A consistent lie (a number edited and the digest written again) is caught: the curves are
    # simulated again from their stored gaits on reuse, and the entry recomputed (one line).
    import hashlib
    entry_file = next(tmp_path.glob("*.json"))
    e = json.loads(entry_file.read_text())
    e["result"]["curves"]["omega"]["min_clearance_m"][-1] = 0.5
    e["digest"] = hashlib.sha256(json.dumps(e["result"], sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    entry_file.write_text(json.dumps(e))
    warned = []
    a3 = build_atlas(ROBOT, optimizer=opt, scales=scales, kinds=("omega",), cache=tmp_path, warn=warned.append)
    assert len(warned) == 1 and "omega curve's min_clearance_m differs" in warned[0], warned
    assert a3.omega.min_clearance_m == c.min_clearance_m and a3.omega.gait_file == c.gait_file  # recomputed
    # Review 2026-12-25: a self-colliding gait put in, its curve simulated again by the package's
    # own atlas_curve and the digest written again, agreed with itself and was published. The
    # gait must be feasible (the optimizer's fine check) and the entry the atlas asked for.
    from omegaturn.planning.atlas import TurningAtlas, atlas_curve
    from omegaturn.quasistatic import SolverSettings
    e = json.loads(entry_file.read_text())
    bent = dict(e["result"]["curves"]["omega"]["gait_file"], a_f_deg=80.0, A_o_deg=120.0)
    old_curve = TurningAtlas.from_dict(e["result"]).omega
    g, _ = gait_from_dict(bent, robot=ROBOT)
    e["result"]["curves"]["omega"] = atlas_curve("omega", g, ROBOT, Coulomb(), SolverSettings(), old_curve.scales,
                                                 old_curve.optimizer).to_dict()
    assert min(e["result"]["curves"]["omega"]["min_clearance_m"]) < 0  # it collides with itself
    e["digest"] = hashlib.sha256(json.dumps(e["result"], sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    entry_file.write_text(json.dumps(e))
    a4 = build_atlas(ROBOT, optimizer=opt, scales=scales, kinds=("omega",), cache=tmp_path, warn=warned.append)
    assert len(warned) == 2 and "holds an infeasible omega gait" in warned[1], warned
    assert a4.omega.gait_file == c.gait_file and a4.omega.min_clearance_m == c.min_clearance_m  # recomputed
    p = tmp_path / "atlas.json"
    a1.save(p)
    assert load_atlas(p) == a1


def test_cli_turn_writes_a_verified_schedule(tmp_path, capsys):
    g = tmp_path / "omega.json"
    g.write_text(json.dumps(OMEGA.to_file_dict()))
    out = tmp_path / "turn.json"
    assert main(["turn", "--angle", "-100", "--gait", str(g), "-o", str(out)]) == 0
    sched, robot = load_schedule(out)
    d = json.loads(out.read_text())
    assert abs(d["turn"]["error_deg"]) <= 0.02
    assert simulate_schedule(sched, robot).heading_change_deg == pytest.approx(-100, abs=0.02)
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:  # refused when parsed, naming the flag
        main(["turn", "--angle", "0", "--gait", str(g), "-o", str(tmp_path / "z.json")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and err.startswith("omegaturn: error: argument --angle: 0 ")
    assert "non-zero" in err
    assert not (tmp_path / "z.json").exists()


@pytest.mark.slow(reason="runs a closed-loop turn in MuJoCo")
def test_cli_turn_closed_loop_in_mujoco(tmp_path, capsys):
    """Closing the loop on MuJoCo's measured heading, cycle by cycle: within the issue's 5 deg (the
    open-loop error of this 10 deg turn planned on the quasi-static model is -2.2 deg)."""
    pytest.importorskip("mujoco")
    g = tmp_path / "omega.json"
    g.write_text(json.dumps(OMEGA.to_file_dict()))
    out = tmp_path / "turn.json"
    assert main(["turn", "--angle", "10", "--gait", str(g), "--mujoco", "closed", "-o", str(out)]) == 0
    turn = json.loads(out.read_text())["turn"]
    mj = turn["mujoco"]
    assert mj["stable"] is True and abs(mj["worst_error_deg"]) <= 5.0
    trial = mj["trials"][0]
    # the first cycle is the open-loop plan's (no measurement yet, no prior)
    assert trial["per_cycle"][0]["scale"] == pytest.approx(turn["partial_scale"], abs=1e-3)
    assert trial["per_cycle"][-1]["remaining_deg"] == pytest.approx(-trial["error_deg"], abs=1e-9)
    capsys.readouterr()
    assert main(["turn", "--angle", "10", "--gait", str(g), "--for", "mujoco", "-o", str(out)]) == 2
    assert "--atlas" in capsys.readouterr().err


def test_cli_atlas_then_turn_from_it(tmp_path, capsys):
    out, fig = tmp_path / "atlas.json", tmp_path / "atlas.png"
    assert main(["atlas", "--starts", "4", "--local", "1", "--kinds", "omega", "--scales", "4", "-o", str(out),
                 "--figure", str(fig), "--cache", str(tmp_path / "c")]) == 0
    assert fig.read_bytes()[:4] == b"\x89PNG"
    atlas = load_atlas(out)
    assert atlas.omega.scales == (0.0, 1 / 3, 2 / 3, 1.0) and atlas.omega.monotone
    t = tmp_path / "t.json"
    assert main(["turn", "--angle", "30", "--atlas", str(out), "-o", str(t)]) == 0
    assert abs(json.loads(t.read_text())["turn"]["error_deg"]) <= 0.02
    capsys.readouterr()
    assert main(["atlas", "--kinds", "spiral", "-o", str(tmp_path / "b.json")]) == 2
    assert "kinds" in capsys.readouterr().err
    # a damaged atlas is one line, exit 2, naming what is wrong (curves as a list was an
    # AttributeError traceback; NaN or string values, decreasing scales, short lists ran)
    good = json.loads(out.read_text())
    damage = {"curves": ("curves", [1, 2]), "curve": ("curves", {"omega": 5}), "robot": ("robot", "x"),
              "medium": ("medium", "coulomb")}
    for k in ("rotation_deg_per_cycle", "scales"):
        damage[k + "-nan"] = (k, [float("nan")] * 4)
    damage["scales-down"] = ("scales", [1.0, 2 / 3, 1 / 3, 0.0])
    damage["short"] = ("swept_area_bl2", [0.1])
    damage["kind"] = ("kind", "geometric")
    damage["monotone"] = ("monotone", "yes")
    for name, (key, value) in damage.items():
        d = json.loads(json.dumps(good))
        (d if key in d else d["curves"]["omega"])[key] = value
        bad = tmp_path / f"bad-{name}.json"
        bad.write_text(json.dumps(d))
        assert main(["turn", "--angle", "30", "--atlas", str(bad), "-o", str(tmp_path / "t2.json")]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith("omegaturn: error: atlas file: ") and err.count("\n") == 1, (name, err)


BIG_OFFSET = Offset(n_joints=8, k=1.5, A=math.radians(60), kappa=math.radians(30))  # +53.9 deg, 0.187 BL^2


def test_fewest_cycles_then_smallest_swept_area():
    """Constructed case: the omega turn (85.2 deg and 0.305 BL^2 per cycle) against an offset turn
    (53.9 deg, 0.187 BL^2). 45 deg takes one cycle of either: the offset turn sweeps less and wins,
    whatever the order. 70 deg takes one omega cycle but two offset cycles: the omega turn wins."""
    L2 = ROBOT.body_length_m ** 2
    for order in ((OMEGA, BIG_OFFSET), (BIG_OFFSET, OMEGA)):
        p = turn_by_angle(math.radians(45), order, ROBOT)
        assert order[p.gait_index] is BIG_OFFSET and p.schedule.segments[0].gait == BIG_OFFSET
        assert len(p.candidates) == 2 and {c["cycles"] for c in p.candidates} == {1}
        areas = sorted(c["swept_area_bl2"] for c in p.candidates)
        assert p.swept_area_m2 / L2 == pytest.approx(areas[0]) and areas[1] > 1.2 * areas[0]
        assert abs(p.error_deg) <= 0.02
    p = turn_by_angle(math.radians(70), (BIG_OFFSET, OMEGA), ROBOT)
    assert p.gait_index == 1 and p.schedule.total_cycles == 1
    assert [c["gait_index"] for c in p.candidates] == [1]  # the two-cycle offset turn is not a candidate


def test_layouts_compete_on_swept_area():
    """135 deg with the omega turn: two cycles, the reduced one last, first or both; the smallest
    swept area wins, and the layout that sweeps most, given alone, is what is returned."""
    p = _omega_turn(135)
    assert sorted(c["layout"] for c in p.candidates) == ["partial first", "partial last", "uniform"]
    assert all(c["cycles"] == 2 for c in p.candidates)
    areas = {c["layout"]: c["swept_area_bl2"] * ROBOT.body_length_m ** 2 for c in p.candidates}
    smallest = min(areas.values())
    assert p.swept_area_m2 == areas[p.layout] and p.swept_area_m2 <= smallest * 1.01  # 1 %: a raster tie
    assert max(areas.values()) > 1.01 * smallest  # the layouts do differ
    lay = max(areas, key=areas.get)  # the layout that sweeps most, alone
    q = turn_by_angle(math.radians(135), OMEGA, ROBOT, layouts=(lay,))
    assert q.layout == lay and abs(q.error_deg) <= 0.02 and [c["layout"] for c in q.candidates] == [lay]
    assert q.swept_area_m2 == pytest.approx(areas[lay], rel=1e-9) and q.swept_area_m2 > p.swept_area_m2


def _cal(ratio_at_0, ratio_at_1):
    return TurnCalibration(scales=(0.0, 1.0), ratio=(ratio_at_0, ratio_at_1), mujoco_deg_per_cycle=(0.0, 0.0),
                           spread_deg_per_cycle=(0.0, 0.0), qs_deg_per_cycle=(0.0, 0.0), trials={})


def test_calibrated_prediction_and_turn():
    """The calibrated prediction scales each cycle's quasi-static turning by the ratio at its
    amplitude (other gaits' cycles as they are); a turn planned on it reaches the target there."""
    fwd = Serpenoid.example()
    sched = Schedule((Segment(fwd, 1), Segment(OMEGA, 2), Segment(OMEGA, 1, scale=0.5)))
    res = simulate_schedule(sched, ROBOT)
    n = res.steps_per_cycle
    cycle = np.diff(res.heading[::n])  # the four cycles' quasi-static turning
    pred = _cal(0.6, 1.0).predict(res, OMEGA)
    assert np.diff(pred[::n]) == pytest.approx(cycle * np.array([1.0, 1.0, 1.0, 0.8]), abs=1e-12)
    cal = _cal(0.8, 0.8)  # a constant ratio: the quasi-static turn must be target / 0.8
    p = turn_by_angle(math.radians(135), OMEGA, ROBOT, calibration=cal)
    assert p.predicted_for.startswith("MuJoCo") and abs(p.error_deg) <= 0.02
    assert p.result.heading_change_deg == pytest.approx(135 / 0.8, abs=0.03)
    with pytest.raises(ValueError, match="ratio"):
        _cal(0.0, 1.0)


def _closed_loop(ctl, plant):
    """Drive ``ctl`` with a fake measurement: ``plant``'s prediction of the schedule run so far."""
    seg, measured = ctl.next_segment(), None
    while seg is not None:
        measured = float(plant.predict(simulate_schedule(ctl.schedule(), ROBOT), OMEGA)[-1])
        seg = ctl.next_segment(measured)
    return measured


@pytest.mark.parametrize("angle_deg", [135, -200])
def test_closed_loop_replans_on_the_measured_heading(angle_deg):
    """A fake robot that turns like MuJoCo does (70 % of the quasi-static turning at amplitude 0,
    100 % at full amplitude): open loop falls short; re-planning after every cycle on the measured
    heading ends within the 1 deg tolerance, and with the true ratio as its prior in the fewest cycles."""
    plant = _cal(0.7, 1.0)
    target = math.radians(angle_deg)
    plan = _omega_turn(angle_deg)
    open_loop = float(plant.predict(plan.result, OMEGA)[-1])
    assert abs(math.degrees(open_loop - target)) > 2.0  # the case the loop is for
    ctl = ClosedLoopTurn(target, OMEGA, ROBOT)
    end = _closed_loop(ctl, plant)
    assert abs(math.degrees(end - target)) <= 1.0 and len(ctl.segments) <= plan.schedule.total_cycles + 2
    assert ctl.log[-1]["remaining_deg"] == pytest.approx(math.degrees(target - end))
    ctl = ClosedLoopTurn(target, OMEGA, ROBOT, calibration=plant)
    end = _closed_loop(ctl, plant)
    assert abs(math.degrees(end - target)) <= 0.1 and len(ctl.segments) == plan.schedule.total_cycles


def test_mujoco_calibration_short():
    """MuJoCo turns about as much as the quasi-static model at full amplitude (measured 0.99-1.0)
    and less at a reduced one (0.85 at scale 0.6, seeds 0-2); 1 seed of 2 cycles here."""
    pytest.importorskip("mujoco")
    from omegaturn.schedule.calibration import calibrate_turning_mujoco
    cal = calibrate_turning_mujoco(OMEGA, ROBOT, [0.0, 0.6, 1.0], seeds=1, cycles=2, workers=1)
    assert cal.qs_deg_per_cycle[2] == pytest.approx(85.16, abs=0.05)
    assert abs(cal.ratio[2] - 1.0) < 0.04  # per-cycle spread about 1.5 deg of 85
    assert 0.6 < cal.ratio[1] < 0.95 and cal.ratio[0] == cal.ratio[1]  # scale 0 takes its neighbour's
    assert TurnCalibration.from_dict(cal.to_dict()) == cal


def test_cli_turn_with_an_unstable_mujoco_check_exits_3(tmp_path, capsys, monkeypatch):
    """The MuJoCo check went unstable: no number from it, one line, exit 3 (it printed "unstable"
    and exited 0); the turn itself, from the quasi-static model, is written."""
    from omegaturn.commands import turn as turn_cmd
    monkeypatch.setattr(turn_cmd, "_mujoco", lambda *a: {"mode": "open loop", "stable": False,
                                                          "trials": [{"stable": False, "message": "qacc NaN"}]})
    monkeypatch.setattr("omegaturn.commands.mujoco._require_sim", lambda: None)
    g = tmp_path / "omega.json"
    g.write_text(json.dumps(OMEGA.to_file_dict()))
    out = tmp_path / "turn.json"
    assert main(["turn", "--angle", "10", "--gait", str(g), "--mujoco", "open", "-o", str(out)]) == 3
    cap = capsys.readouterr()
    assert cap.err == "omegaturn: not converged: MuJoCo open loop: unstable (qacc NaN)\n" and out.exists()
    assert "heading error" not in cap.out


def test_an_unstable_calibration_trial_is_not_converged_not_bad_input(monkeypatch):
    """Physics that went unstable is exit 3 (UnstableSimulationError), as every answer that could
    not be computed; it was an InputError (exit 2, "bad input")."""
    from omegaturn.schedule import calibration
    from omegaturn.sim.stability import UnstableSimulationError
    monkeypatch.setattr(calibration, "_trial", lambda job: {"stable": False, "message": "qacc NaN",
                                                            "per_cycle_rad": [0.0] * job["cycles"]})
    with pytest.raises(UnstableSimulationError, match="MuJoCo unstable at scale 0, seed 0"):
        calibration.calibrate_turning_mujoco(OMEGA, ROBOT, [0.0, 1.0], seeds=1, cycles=1, workers=1)
