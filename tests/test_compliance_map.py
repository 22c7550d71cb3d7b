"""The compliance maps (MuJoCo): the wedging metric, one map cell in both modes, the map's cache,
bad map ranges."""

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn.cli import main  # noqa: E402
from omegaturn.sim import OPEN_LOOP, FlatGround, ModelParams, SimSettings, run_trial, trial_seeds  # noqa: E402
from omegaturn.sim.environments import Environment, Layout, Obstacle, _add_ground, _shape_footprint  # noqa: E402
from omegaturn.sim.measure import wedged_ticks  # noqa: E402
from omegaturn.studies import compliance_map as cm  # noqa: E402
from omegaturn.studies.compliance import study_gaits  # noqa: E402

OMEGA, ROBOT = study_gaits()["omega"]


@dataclass(frozen=True)
class Straitjacket(Environment):
    """Fixed pegs 2 mm from both sides of every link of the start shape: no yaw joint can move."""

    NAME = "straitjacket"

    def build(self, spec, robot, theta0, rng, model):
        _add_ground(spec, model)
        ang, centre = _shape_footprint(robot, theta0)
        obst, r = [], 0.012
        for i, (a, c) in enumerate(zip(ang, centre)):
            u, n = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
            for side in (-1, 1):
                for along in (-0.3, 0.3):
                    p = c + u * along * robot.lengths[i] + side * n * (robot.widths[i] / 2 + r + 0.002)
                    name = f"peg_{len(obst):03d}"
                    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, 0.075, 0.0],
                                            pos=[float(p[0]), float(p[1]), 0.075], condim=3,
                                            friction=[model.contact.obstacle_friction, 0, 0])
                    obst.append(Obstacle("peg", name, float(p[0]), float(p[1]), r, 0.15))
        return Layout(obstacles=tuple(obst), start_xy=(0.0, 0.0), start_heading=0.0,
                      start_z=model.module_height_m / 2)


def test_wedged_ticks_definition():
    t = np.linspace(0.0, 10.0, 501)
    turning, still = np.radians(90.0) * t / 10.0, np.zeros_like(t)
    sat = np.full((501, 3), 1.5)
    sat[:, 1:] = 0.2
    free = np.full((501, 3), 0.5)
    assert not wedged_ticks(t, turning, sat, 1.5, 10.0, 5.0, +1).any()  # at the limit but turning
    assert wedged_ticks(t, still, sat, 1.5, 10.0, 5.0, +1).all()  # at the limit, no progress
    assert not wedged_ticks(t, still, free, 1.5, 10.0, 5.0, +1).any()  # no progress, not pushing
    assert wedged_ticks(t, -turning, sat, 1.5, 10.0, 5.0, +1).all()  # turning the wrong way is no progress
    assert not wedged_ticks(t, -turning, sat, 1.5, 10.0, 5.0, 0).any()  # unknown direction: |change|


def test_wedging_is_zero_on_flat_ground_and_high_when_jammed():
    s = SimSettings(cycles=1, period_s=5.0)
    flat = run_trial(OMEGA, ROBOT, FlatGround(), sim=s, control=OPEN_LOOP).metrics()
    # Flat ground: the omega turn never reaches the 1.5 N m limit (measured 0 saturated ticks).
    assert flat["wedging_fraction"] == 0.0 and flat["rotation_deg_per_cycle"] > 60
    jam = run_trial(OMEGA, ROBOT, Straitjacket(), sim=s, control=OPEN_LOOP).metrics()
    # Jammed: the servos push at the limit and the body cannot turn (measured 0.97 over 2 cycles;
    # the first ticks, before the error builds up, are not at the limit).
    assert jam["status"] == "stuck" and jam["wedging_fraction"] > 0.8
    assert jam["wedging_fraction"] <= 1.0


def test_one_cell_in_both_modes_matches_single_trials():
    cell = cm.map_cell(0.4, trials=1, cycles=1, period_s=5.0, seed=5)
    o, c = cell["open_loop"], cell["compliant"]
    assert o["trials"] == c["trials"] == 1
    seed = trial_seeds(5, 1)[0]
    from omegaturn.sim import PegBoard
    direct = run_trial(OMEGA, ROBOT, PegBoard(spacing_bl=0.4), sim=SimSettings(cycles=1, period_s=5.0), seed=seed)
    assert o["rotation_deg_per_cycle"] == pytest.approx(direct.rotation_deg_per_cycle, abs=1e-9)  # same trial
    assert cell["ratio"] == pytest.approx(c["rotation_deg_per_cycle"] / o["rotation_deg_per_cycle"])
    assert c["rotation_deg_per_cycle"] != o["rotation_deg_per_cycle"]  # the compliant run is another trial
    assert 0.0 <= o["wedging_fraction"] <= 1.0 and 0.0 <= c["wedging_fraction"] <= 1.0


def test_map_cache_hit_and_edited_entry_recomputed(tmp_path):
    grid = cm.MapGrid(servo_classes=("xl430",), spacings_bl=(0.4,), trials=1, cycles=1, period_s=5.0)
    kw = dict(maps=("spacing",), grid=grid, workers=1, cache=tmp_path)
    first = cm.compliance_map(**kw)
    (row,) = first.paper_rows  # the report's row names the servo class and carries the cell's ratio
    (cell,) = first.data["maps"]["spacing"]["cells"]
    assert row.id == "compliant/pegboard/gain" and "XL430-W250" in row["model"]
    assert row["simulated_ratio"] == cell["ratio"] and cell["servo_class"] == "xl430"
    notes = []
    again = cm.compliance_map(progress=lambda d, t, n: notes.append(n), **kw)
    assert notes == ["cached", "cached"]  # both trials of the cell come from the cache
    assert again.data["maps"] == first.data["maps"]
    (f,) = [p for p in tmp_path.iterdir() if json.loads(p.read_text())["job"][4]["compliant"]]
    e = json.loads(f.read_text())
    e["result"]["rotation_deg_per_cycle"] = 999.0  # an edit without a matching digest
    f.write_text(json.dumps(e))
    warned = []
    third = cm.compliance_map(warn=warned.append, **kw)
    assert len(warned) == 1 and "edited" in warned[0]
    assert third.data["maps"] == first.data["maps"]  # recomputed, not the edited number


@pytest.mark.parametrize("flags, field", [(["--spacings-bl", "0.05"], "spacings_bl"),
                                          (["--torque-limits-nm", "0"], "torque_limits_nm"),
                                          (["--peg-friction", "-1"], "peg_friction"),
                                          (["--maps", "servo,bogus"], "--maps"),
                                          (["--trials", "0"], "--trials")])
def test_bad_map_range_is_one_line_exit_2(tmp_path, capsys, flags, field):
    try:
        rc = main(["compliance-map", "-o", str(tmp_path / "out"), "--no-progress"] + flags)
    except SystemExit as stop:  # a flag the parser refuses
        rc = stop.code
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and field in err
    assert not (tmp_path / "out" / "cache").exists()  # nothing ran


def test_spacing_map_takes_the_hebi_class_by_name():
    # --servo-classes x8-9: the cell's robot gets the HEBI X8-9 servo (spring stiffness as kp, 9 N m);
    # only the cells are built, nothing is simulated.
    grid = cm.MapGrid(servo_classes=("x8-9", "xl430"), spacings_bl=(0.3,))
    axes, cells = cm._cells("spacing", grid, ModelParams(), None)
    assert list(axes["servo_class"]) == ["x8-9", "xl430"]
    servo = cells[0][2].servo
    assert (servo.servo_class, servo.kp_nm_per_rad, servo.torque_limit_nm) == ("x8-9", 50.0, 9.0)
    with pytest.raises(cm.InputError, match="servo_classes: 'x8_9' is not one of default, .*x8-9"):
        cm.MapGrid(servo_classes=("x8_9",))
