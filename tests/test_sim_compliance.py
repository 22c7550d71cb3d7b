"""The compliant omega turn in MuJoCo: flat ground = open loop, determinism, reaction to pegs, study."""

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn.cli import main  # noqa: E402
from omegaturn.control import AdmittanceSettings  # noqa: E402
from omegaturn.actuators import servo_class  # noqa: E402
from omegaturn.sim import PegBoard, ServoParams, SimSettings, flat_baseline, run_trial  # noqa: E402
from omegaturn.studies import compliance as study  # noqa: E402

OMEGA, ROBOT = study.study_gaits()["omega"]
SHORT = SimSettings(period_s=4.0, cycles=1)


def test_flat_ground_compliant_equals_open_loop_within_a_few_percent():
    """Nothing to comply with on open ground: the baseline removes the gait's own torques and the
    deadband the cycle-to-cycle residue (measured: 84.2 vs 84.5 deg/cycle over 3 cycles; 3 % bound)."""
    s = SimSettings(cycles=2)
    base = flat_baseline(OMEGA, ROBOT, sim=s)
    ol = run_trial(OMEGA, ROBOT, sim=s)
    c = run_trial(OMEGA, ROBOT, sim=s, control=AdmittanceSettings(), baseline=base)
    assert c.rotation_deg_per_cycle == pytest.approx(ol.rotation_deg_per_cycle, rel=0.03)
    dev = np.degrees(np.abs(c.amplitudes - c.nominal_amplitudes)).max()
    assert dev < 1.0  # deg: the amplitudes hardly move


def test_compliance_reacts_to_pegs_and_is_deterministic():
    env = PegBoard(spacing_bl=0.2)
    ctl = AdmittanceSettings(torque_reference="raw")
    a = run_trial(OMEGA, ROBOT, env, sim=SHORT, control=ctl, seed=3)
    b = run_trial(OMEGA, ROBOT, env, sim=SHORT, control=ctl, seed=3)
    np.testing.assert_array_equal(a.backbone, b.backbone)  # same seed: bit-identical
    np.testing.assert_array_equal(a.amplitudes, b.amplitudes)
    assert a.obstacle_contacts.max() > 0
    dev = np.abs(a.amplitudes - a.nominal_amplitudes).max()
    assert dev > math.radians(0.5)  # the amplitudes yield to the pegs
    # The controller's external torque is minus the servo torque (raw reference) past the deadband.
    k = int(np.argmax(np.abs(a.tau_ext).sum(1)))
    assert np.all(np.sign(a.tau_ext[k][a.tau_ext[k] != 0]) == -np.sign(a.torque[k][a.tau_ext[k] != 0]))


@pytest.mark.slow(reason="runs the compliance study twice")
def test_study_rows_ratios_and_cache(tmp_path, monkeypatch):
    kw = dict(spacings_bl=(0.4,), trials=1, cycles=1, rock_trials=1, workers=1, progress=False,
              cache_dir=tmp_path, settings=SimSettings(period_s=2.0))
    r1 = study.compliance_study(**kw)
    ids = [r["id"] for r in r1["paper_rows"]]
    assert ids == ["compliant/pegboard/gain", "rock_pile/omega", "hard_ground/omega"]
    # every row names the servo class of its trials (issue 15), here the package default
    assert all(r["model"].endswith("servo class: package default (AX-12A-like: kp 15 N m/rad, 1.5 N m)")
               for r in r1["paper_rows"])
    assert study.servo_label(ServoParams.from_class("xm430")) == servo_class("xm430").name
    o, c = r1["pegboard"]
    assert (o["mode"], c["mode"]) == ("open-loop", "compliant")
    assert r1["ratios"][0]["ratio_compliant_to_open_loop"] == pytest.approx(
        c["rotation_deg_per_cycle"] / o["rotation_deg_per_cycle"])
    assert r1["paper_rows"][0]["simulated_ratio"] == pytest.approx(r1["mean_ratio"])
    assert {(t["gait"], t["environment"]) for t in r1["terrain"]} >= {("omega", "rock_pile"), ("offset", "rock_pile"),
                                                                      ("geometric", "hard_ground")}
    json.dumps(r1.to_dict())  # plain data

    def boom(job):
        raise AssertionError("a cached trial was simulated again")
    monkeypatch.setattr(study, "_study_job", boom)
    r2 = study.compliance_study(**kw)
    assert r2["pegboard"] == r1["pegboard"] and r2["terrain"] == r1["terrain"]


def test_cli_compliant_flags(examples_dir, capsys):
    rc = main(["mujoco", str(examples_dir / "omega_turn.json"), "--compliant", "--gains", "1,8,8",
               "--torque-reference", "raw", "--cycles", "1", "--period-s", "2", "--json", "--no-progress"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mode"] == "compliant"
    assert (d["controller"]["mass"], d["controller"]["damping"], d["controller"]["stiffness"]) == (1.0, 8.0, 8.0)
    with pytest.raises(SystemExit) as e:
        main(["mujoco", str(examples_dir / "omega_turn.json"), "--compliant", "--gains", "1,8"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "gains: expected 3" in err and err.count("\n") == 0
