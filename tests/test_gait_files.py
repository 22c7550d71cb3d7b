"""The gait file is the user-facing contract: errors name the key, the CLI exits 2 in one line."""

import json
import math
import subprocess
import sys

import pytest

from omegaturn._validate import InputError
from omegaturn.cli import main
from omegaturn.io import gait_from_dict, load_gait, save_gait

GOOD = {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 30.0, "gamma": 0.5,
        "phi_f_deg": 0.0, "A_o_deg": 40.0, "phi_o_deg": 0.0, "psi_deg": 90.0}


def test_round_trip(tmp_path):
    gait, robot = gait_from_dict(dict(GOOD, theta_max_deg=75.0, link_length_m=0.1))
    assert robot.theta_max_deg == pytest.approx(75.0) and robot.link_length_m == 0.1
    path = save_gait(tmp_path / "g.json", gait, robot)
    g2, r2 = load_gait(path)
    assert g2 == gait and r2 == robot


@pytest.mark.parametrize("change,key", [
    ({"bogus": 1}, "bogus"),
    ({"k_f": None}, "k_f"),
    ({"a_f_deg": 200.0}, "a_f_deg"),
    ({"a_f_deg": math.inf}, "a_f_deg"),
    ({"psi_deg": "ninety"}, "psi_deg"),
    ({"joints": 1}, "joints"),
    ({"joints": 2.5}, "joints"),
    ({"template": "spiral"}, "template"),
    ({"theta_max_deg": 180.0}, "theta_max_deg"),
    ({"link_width_m": 1.0}, "link_width_m"),
])
def test_bad_values_name_the_key(change, key):
    d = dict(GOOD)
    for k, v in change.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    with pytest.raises(InputError) as e:
        gait_from_dict(d)
    msg = str(e.value)
    assert msg.startswith(key) and "\n" not in msg


def test_out_of_range_message_gives_the_range():
    with pytest.raises(InputError, match=r"a_f_deg: 200 is out of range; allowed range \[0, 180\] deg"):
        gait_from_dict(dict(GOOD, a_f_deg=200.0))


def test_cli_bad_input_exit_code_two_no_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(dict(GOOD, A_o_deg=-5)))
    proc = subprocess.run([sys.executable, "-m", "omegaturn.cli", "simulate", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "A_o_deg" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_not_json(tmp_path, capsys):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    assert main(["simulate", str(p)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_cli_bad_flag_value(capsys, examples_dir):
    with pytest.raises(SystemExit) as e:  # the flag's own parser: argparse's one-line error
        main(["simulate", str(examples_dir / "omega_turn.json"), "--steps", "2"])
    assert e.value.code == 2
    assert "--steps: 2 is out of range; allowed range [4, 100000]" in capsys.readouterr().err


@pytest.mark.parametrize("key,value", [("k_f", 10**400), ("joints", 10**5000), ("k_f", [1.5]),
                                       ("template", ["two-wave"]), ("link_mass_kg", 10**400),
                                       ("link_masses_kg", "heavy"), ("a_f_deg", float("nan"))],
                         ids=["float-400-digits", "joints-5000-digits", "list", "template-list",
                              "robot-400-digits", "masses-string", "nan"])
def test_hostile_python_values_in_a_mapping_name_the_key(key, value):
    """The same checks hold for a mapping built in Python (no JSON parser in between)."""
    with pytest.raises(InputError) as e:
        gait_from_dict(dict(GOOD, **{key: value}))
    msg = str(e.value)
    assert msg.startswith(key) and "\n" not in msg and len(msg) < 200


def test_duplicate_key_is_refused_with_its_name(tmp_path):
    p = tmp_path / "g.json"
    p.write_text(json.dumps(GOOD)[:-1] + ', "joints": 3}')
    with pytest.raises(InputError, match=r"^joints: key given twice"):
        load_gait(p)


def test_link_masses_round_trip(tmp_path):
    masses = [0.1 * (i + 1) for i in range(9)]
    gait, robot = gait_from_dict(dict(GOOD, link_masses_kg=masses))
    assert robot.link_masses_kg == tuple(masses)
    g2, r2 = load_gait(save_gait(tmp_path / "g.json", gait, robot))
    assert r2 == robot
