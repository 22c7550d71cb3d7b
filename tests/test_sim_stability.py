"""Issue 10, physics-engine runs: unstable trials are flagged and left out of the means, trials that
turn the wrong way are counted separately, outputs are checked first and written atomically."""

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn.cli import main  # noqa: E402
from omegaturn.gaits import Offset  # noqa: E402
from omegaturn.io import load_gait  # noqa: E402
from omegaturn.robot import Robot  # noqa: E402
from omegaturn.sim import (FlatGround, SimSettings, TrialSet, UnstableSimulationError, run_trial,  # noqa: E402
                           run_trials, trial_statistics)
from omegaturn.sim.environments import Layout  # noqa: E402
from omegaturn.sim.plots import write_frames  # noqa: E402

D = math.pi / 180
GAIT, ROBOT = load_gait("examples/omega_turn.json")
SHORT = SimSettings(period_s=4.0, cycles=1)
#: 50 ms steps: the servos (omega ~ 90 rad/s, omega dt ~ 4.5 > 2) and the contacts (time constant
#: 0.02 s < one step) are both unstable; MuJoCo raises no warning, the body flies off (measured:
#: 14 m above the ground after 0.65 s).
COARSE = SimSettings(period_s=4.0, cycles=1, timestep_s=0.05, control_rate_hz=20.0)


@dataclass(frozen=True)
class NaNServo(FlatGround):
    """Flat ground whose builder corrupts one robot servo's gain with NaN (a bad model parameter)."""

    def build(self, spec, robot, theta0, rng, model):
        layout = super().build(spec, robot, theta0, rng, model)
        act = spec.actuator("servo_yaw_3")
        gain = list(act.gainprm)
        gain[0] = float("nan")
        act.gainprm = gain
        return layout


@dataclass(frozen=True)
class Sky(FlatGround):
    """Flat ground, but the robot starts 5 body lengths up: outside the scene from the first tick."""

    def build(self, spec, robot, theta0, rng, model):
        lay = super().build(spec, robot, theta0, rng, model)
        return Layout(obstacles=(), start_xy=lay.start_xy, start_heading=lay.start_heading,
                      start_z=5 * robot.body_length_m)


def _assert_unstable(r, reason):
    assert r.status == "unstable" and r.unstable and reason in r.message
    with pytest.raises(UnstableSimulationError):
        r.rotation_deg_per_cycle
    m = r.metrics()
    assert m["status"] == "unstable" and m["unstable"] is True
    assert m["rotation_deg_per_cycle"] is None and m["displacement_bl_per_cycle"] is None
    json.dumps(r.to_dict(), allow_nan=False)  # plain JSON: no NaN leaks into the metrics


def test_nan_model_parameter_is_flagged_by_mujocos_warning(capfd):
    r = run_trial(GAIT, ROBOT, NaNServo(), sim=SHORT)
    _assert_unstable(r, "mjWARN_")
    assert "The simulation is unstable" in r.message  # MuJoCo's own text, in the message
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err  # ... and not printed by the library
    assert mujoco.get_mju_user_warning() is None  # the handler was restored
    assert r.warnings  # MuJoCo's counters are reported by name
    assert set(r.warnings) <= {mujoco.mjtWarning(i).name for i in range(mujoco.mjtWarning.mjNWARNING)}
    assert len(r.t) < 10  # the trial stopped at the failure instead of simulating a reset body


def test_huge_timestep_is_flagged_without_any_warning():
    r = run_trial(GAIT, ROBOT, sim=COARSE)
    _assert_unstable(r, "left the scene")
    assert not r.warnings  # the escape check is what caught it


def test_body_far_outside_the_scene_is_flagged():
    _assert_unstable(run_trial(GAIT, ROBOT, Sky(), sim=SHORT), "left the scene")


def test_default_run_is_ok_and_has_no_warnings():
    r = run_trial(GAIT, ROBOT, sim=SHORT)
    assert r.status == "ok" and r.expected_sign == 1 and not r.warnings and r.message == ""


def test_unstable_trials_are_left_out_of_the_means_and_counted():
    good = run_trial(GAIT, ROBOT, sim=SHORT, seed=1)
    bad = run_trial(GAIT, ROBOT, NaNServo(), sim=SHORT, seed=2)
    ts = TrialSet(trials=[good, bad, good], seed=0)
    assert ts.mean_deg == good.rotation_deg_per_cycle  # exactly: the unstable trial is not averaged in
    assert ts.std_deg == 0.0 and len(ts.usable) == 2 and ts.n_unstable == 1
    d = ts.to_dict()
    assert (d["trials"], d["n_used"], d["n_ok"], d["n_unstable"], d["n_stuck"], d["n_wrong_way"]) == (3, 2, 2, 1, 0, 0)
    assert d["rotation_deg_per_cycle"] == good.rotation_deg_per_cycle
    # All unstable: no number at all.
    all_bad = run_trials(GAIT, ROBOT, NaNServo(), trials=2, sim=SHORT, workers=1)
    assert all_bad.n_unstable == 2 and all_bad.to_dict()["rotation_deg_per_cycle"] is None
    with pytest.raises(UnstableSimulationError):
        all_bad.mean_deg


def test_trial_statistics_counts_every_status():
    ms = [{"rotation_deg_per_cycle": 10.0, "status": "ok"}, {"rotation_deg_per_cycle": 2.0, "status": "stuck"},
          {"rotation_deg_per_cycle": -30.0, "status": "wrong_way"}, {"rotation_deg_per_cycle": None, "status": "unstable"}]
    s = trial_statistics(ms)
    assert (s["n_ok"], s["n_stuck"], s["n_wrong_way"], s["n_unstable"], s["n_used"]) == (1, 1, 1, 1, 3)
    assert s["rotation_deg_per_cycle"] == pytest.approx((10 + 2 - 30) / 3, abs=1e-12)
    assert s["rotation_deg_per_cycle_std"] == pytest.approx(np.std([10, 2, -30], ddof=1), abs=1e-12)
    assert s["stuck_trials"] == 1


def test_mirrored_gait_is_counted_as_wrong_way():
    """The offset turn with kappa -> -kappa turns clockwise (quasi-static and MuJoCo agree on the
    sign); judged against a counter-clockwise expectation it turns the wrong way, by more than the
    5 deg threshold (measured: -13.3 deg in one 4 s cycle)."""
    mirrored = Offset(n_joints=8, k=1.5, A=45 * D, kappa=-20 * D)
    own = run_trial(mirrored, Robot(), sim=SHORT)
    assert own.expected_sign == -1 and own.status == "ok"  # default: the quasi-static model's sign
    wrong = run_trial(mirrored, Robot(), sim=SHORT, expected_sign=1)
    assert wrong.status == "wrong_way" and wrong.metrics()["wrong_way"] is True
    assert wrong.rotation_deg_per_cycle == own.rotation_deg_per_cycle < -SHORT.stuck_deg  # still published
    ts = TrialSet(trials=[own, wrong], seed=0)
    d = ts.to_dict()
    assert (d["n_ok"], d["n_wrong_way"], d["n_unstable"], d["n_used"]) == (1, 1, 0, 2)


def test_cli_all_trials_unstable_exits_3_with_one_line(examples_dir, capsys):
    rc = main(["mujoco", str(examples_dir / "omega_turn.json"), "--cycles", "1", "--period-s", "4",
               "--timestep-s", "0.05", "--control-hz", "20", "--workers", "1", "--no-progress"])
    assert rc == 3
    out, err = capsys.readouterr()
    assert "0 ok, 0 stuck, 0 wrong way, 1 unstable" in out
    last = err.strip().splitlines()[-1]
    assert last.startswith("omegaturn: not converged:") and "unstable" in last


@pytest.mark.parametrize("flag,name,file", [("-o", "--output", "out.json"), ("--save", "--output", "out.json"),
                                            ("--animate", "--animate", "out.gif"), ("--frames", "--frames", "out.png"),
                                            ("--mjcf", "--mjcf", "out.xml"), ("--video", "--video", "out.gif")])
def test_cli_unusable_output_path_is_one_line_before_any_physics(tmp_path, examples_dir, capsys, flag, name, file):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    target = blocker / file  # a path through a file
    rc = main(["mujoco", str(examples_dir / "omega_turn.json"), "--cycles", "1", flag, str(target),
               "--timestep-s", "0.05", "--control-hz", "20"])  # would be exit 3 if it simulated
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"omegaturn: error: {name}: ") and "not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"] and blocker.read_text() == "x"


def test_compliance_study_output_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "results"
    f.write_text("mine")
    rc = main(["compliance-study", "--out", str(f), "--quick"])  # old spelling still works
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a folder" in err and f.read_text() == "mine"


def test_failed_animation_leaves_the_old_file_and_no_temporary(tmp_path):
    gif = tmp_path / "a.gif"
    gif.write_bytes(b"old")

    def frames():
        yield np.zeros((8, 8, 3), np.uint8)
        yield np.zeros((8, 8, 3), np.uint8)
        raise RuntimeError("interrupted")
    with pytest.raises(RuntimeError):
        write_frames(frames(), gif)
    assert gif.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["a.gif"]
    write_frames((np.full((8, 8, 3), v, np.uint8) for v in (0, 128, 255)), gif)  # distinct frames
    from PIL import Image
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 3


def test_the_compiled_verdict_and_the_monitor_agree_on_every_kind_of_state():
    """The tick loop asks the compiled verdict (``sim/_tick_kernel.state_ok``) and the monitor only
    when it says no: finite numbers whose sum would overflow are still a good state for both, and a
    NaN, a warning counter or a module out of bounds fail both, with the monitor's message."""
    from omegaturn.sim import build_scene
    from omegaturn.sim._tick_kernel import state_ok
    from omegaturn.sim.stability import StabilityMonitor
    scene = build_scene(GAIT, ROBOT)
    m, d = scene.model, scene.data
    ids = [m.body(b).id for b in scene.names.modules]
    mon = StabilityMonitor(m, d, ids, body_length_m=ROBOT.body_length_m, escape_bl=2.0, cycles=1)
    views = (d.warning.number, d.qpos, d.qvel, d.xpos, mon.body_ids, mon.reference, mon.limits)
    assert mon.check(0.0) and state_ok(*views)
    d.qvel[:2] = 1e308  # finite, but 2e308 overflows
    assert state_ok(*views) and mon.check(0.1) and mon.message == ""
    d.qvel[0] = np.nan
    assert not state_ok(*views) and not mon.check(0.2) and "non-finite state" in mon.message
    d.qvel[:] = 0.0
    d.warning[1].number = 1
    assert not state_ok(*views) and not mon.check(0.3) and "MuJoCo warning" in mon.message
    d.warning[1].number = 0
    d.xpos[ids[0], 2] = 10.0
    assert not state_ok(*views) and not mon.check(0.4) and "left the scene" in mon.message
