"""Robots from MJCF and URDF files (issue 14): MuJoCo's own loader reads both; the chain must be a
serial snake chain, and a file that is not gets one line saying what is wrong (exit 2 on the CLI)."""

import math
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")

from omegaturn import Robot
from omegaturn._validate import InputError
from omegaturn.robots import get_robot, import_robot, preset, robot_to_mjcf

INERTIA = '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>'


def _link(name, length, width, mass, *, visual=False):
    vis = (f'<visual><origin xyz="{-length / 2} 0 0"/><geometry><box size="0.3 0.3 0.3"/></geometry></visual>'
           if visual else "")
    return (f'<link name="{name}"><inertial><origin xyz="{-length / 2} 0 0"/><mass value="{mass}"/>{INERTIA}'
            f'</inertial>{vis}<collision><origin xyz="{-length / 2} 0 0"/><geometry><box size="{length} {width} 0.04"/>'
            f'</geometry></collision></link>')


def _joint(name, parent, child, x, axis="0 0 1", lo=-1.5707963267948966, hi=1.5707963267948966,
           kind="revolute"):
    lim = "" if kind == "continuous" else f'<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{-x} 0 0"/><axis xyz="{axis}"/>{lim}</joint>')


def _urdf(links, joints):
    return '<?xml version="1.0"?><robot name="snake">' + "".join(links) + "".join(joints) + "</robot>"


#: A hand-written URDF: head 6 cm, a 10 cm link of two 5 cm modules with a pitch joint, a 10 cm
#: link, an 8 cm x 3 cm tail; joint limits 90, 60 and (asymmetric -68.75/+50) 50 deg.
GOOD = _urdf(
    [_link("head", 0.06, 0.04, 0.1, visual=True), _link("m1", 0.05, 0.04, 0.05), _link("m2", 0.05, 0.04, 0.05),
     _link("m3", 0.10, 0.05, 0.2), _link("tail", 0.08, 0.03, 0.15)],
    [_joint("yaw_1", "head", "m1", 0.06), _joint("pitch_1", "m1", "m2", 0.05, axis="0 1 0", lo=-1, hi=1),
     _joint("yaw_2", "m2", "m3", 0.05, lo=-1.0471975511965976, hi=1.0471975511965976),
     _joint("yaw_3", "m3", "tail", 0.10, lo=-1.2, hi=math.radians(50))])

EXPECTED = Robot(n_joints=3, link_lengths_m=(0.06, 0.10, 0.10, 0.08), link_widths_m=(0.04, 0.04, 0.05, 0.03),
                 joint_limits=(math.radians(90), math.radians(60), math.radians(50)),
                 link_masses_kg=(0.1, 0.1, 0.2, 0.15), link_modules=(1, 2, 1, 1))


def test_hand_written_urdf_reads_as_the_robot_it_describes(tmp_path):
    """Lengths from the joint origins (head and tail from the collision boxes), widths from the
    collision boxes (the 30 cm visual box is ignored), masses from the inertials, limits from the
    ranges (the asymmetric one gives its smaller side, with a note), the pitch joint as 2 modules."""
    f = tmp_path / "snake.urdf"
    f.write_text(GOOD)
    imp = import_robot(f)
    assert imp.robot == EXPECTED
    assert [j.kind for j in imp.joints] == ["yaw", "pitch", "yaw", "yaw"]
    assert any("yaw_3" in n and "not symmetric" in n for n in imp.notes)


def test_urdf_round_trip_through_mjcf(tmp_path):
    """import -> Robot -> MJCF (written by MuJoCo's MjSpec) -> import gives the same Robot."""
    f = tmp_path / "snake.urdf"
    f.write_text(GOOD)
    r1 = import_robot(f).robot
    x = tmp_path / "snake.xml"
    x.write_text(robot_to_mjcf(r1))
    assert import_robot(x).robot == r1
    assert get_robot(str(x)) == r1


@pytest.mark.parametrize("name", ["uniform-9x14", "paper-16"])
def test_presets_round_trip_through_mjspec(tmp_path, name):
    """The MuJoCo builder's own model of a preset (one box per module, pitch joints inside
    two-module links) reads back as exactly that preset; the uniform one as ``Robot()``."""
    x = tmp_path / f"{name}.xml"
    x.write_text(robot_to_mjcf(preset(name)))
    assert import_robot(x).robot == preset(name)


def test_mujoco_model_of_a_per_link_robot(tmp_path):
    """The builder puts each yaw joint where the Robot's link lengths say: backbone sites (head
    tip, yaw joints, tail tip) of the straight chain are the cumulative link lengths apart (1e-12 m)."""
    import mujoco

    from omegaturn.sim.model import ContactParams, add_robot, new_spec
    r = preset("paper-16")
    spec = new_spec(timestep_s=0.01, contact=ContactParams())
    names = add_robot(spec, r)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    x = np.array([d.site(s).xpos[0] for s in names.backbone_sites])
    np.testing.assert_allclose(-np.diff(x), r.lengths, atol=1e-12)
    assert len(names.modules) == 16 and names.pitch_links == (1, 2, 3, 4, 5, 6, 7)
    assert sum(m.body_mass) == pytest.approx(r.masses.sum())


BAD = {
    "branch": (_urdf([_link("head", 0.06, 0.04, 0.1), _link("a", 0.1, 0.04, 0.1), _link("b", 0.1, 0.04, 0.1),
                      _link("c", 0.1, 0.04, 0.1)],
                     [_joint("j1", "head", "a", 0.06), _joint("j2", "head", "b", 0.06),
                      _joint("j3", "a", "c", 0.1)]), "not a serial chain"),
    "prismatic": (_urdf([_link("head", 0.06, 0.04, 0.1), _link("a", 0.1, 0.04, 0.1), _link("b", 0.1, 0.04, 0.1)],
                        [_joint("j1", "head", "a", 0.06), _joint("slide", "a", "b", 0.1, kind="prismatic",
                                                                lo=-0.01, hi=0.01)]), "prismatic"),
    "no-limits": (_urdf([_link("head", 0.06, 0.04, 0.1), _link("a", 0.1, 0.04, 0.1), _link("b", 0.1, 0.04, 0.1)],
                        [_joint("j1", "head", "a", 0.06), _joint("spin", "a", "b", 0.1, kind="continuous")]),
                  "has no limits"),
    "roll": (_urdf([_link("head", 0.06, 0.04, 0.1), _link("a", 0.1, 0.04, 0.1), _link("b", 0.1, 0.04, 0.1)],
                   [_joint("j1", "head", "a", 0.06), _joint("roll", "a", "b", 0.1, axis="1 0 0")]),
             "neither vertical"),
    "one-yaw": (_urdf([_link("head", 0.06, 0.04, 0.1), _link("a", 0.1, 0.04, 0.1), _link("b", 0.1, 0.04, 0.1)],
                      [_joint("j1", "head", "a", 0.06), _joint("p", "a", "b", 0.1, axis="0 1 0")]),
                "1 yaw"),
    "not-xml": ("this is not a robot", "MuJoCo cannot read it"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_file_that_is_not_a_snake_chain_gets_one_line(tmp_path, case):
    text, words = BAD[case]
    f = tmp_path / f"{case}.urdf"
    f.write_text(text)
    with pytest.raises(InputError, match=words) as e:
        import_robot(f)
    assert "\n" not in str(e.value)


def test_cli_robot_show_bad_file_exits_2_with_one_line(tmp_path):
    f = tmp_path / "branch.urdf"
    f.write_text(BAD["branch"][0])
    p = subprocess.run([sys.executable, "-m", "omegaturn.cli", "robot", "show", str(f)],
                       capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("omegaturn: error:") and "serial chain" in lines[0]


def _main_exit(argv):
    from omegaturn.cli import main
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_robot_flag_on_simulate_uses_the_preset_or_the_file(tmp_path, capsys, examples_dir):
    """``--robot`` replaces the gait file's robot: the CLI's number is the library's for that robot."""
    import json

    from omegaturn.io import load_gait
    from omegaturn.quasistatic import simulate
    gait, _ = load_gait(examples_dir / "omega_turn.json")
    want = simulate(gait, preset("paper-16")).rotation_deg_per_cycle
    assert _main_exit(["simulate", str(examples_dir / "omega_turn.json"), "--robot", "paper-16", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rotation_deg_per_cycle"] == pytest.approx(want, abs=1e-12)
    x = tmp_path / "p16.xml"
    x.write_text(robot_to_mjcf(preset("paper-16")))
    assert _main_exit(["simulate", str(examples_dir / "omega_turn.json"), "--robot", str(x), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rotation_deg_per_cycle"] == pytest.approx(want, abs=1e-12)


def test_robot_flag_joint_count_must_match_the_gait(tmp_path, capsys, examples_dir):
    f = tmp_path / "snake.urdf"
    f.write_text(GOOD)  # 3 yaw joints; the example gait has 8
    assert _main_exit(["simulate", str(examples_dir / "omega_turn.json"), "--robot", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "3 yaw joints, the gait has 8" in err[0]
    assert _main_exit(["simulate", str(examples_dir / "omega_turn.json"), "--robot", "paper-17"]) == 2
    assert "neither a preset" in capsys.readouterr().err


def test_robot_show_prints_draws_and_saves(tmp_path, capsys):
    png, js = tmp_path / "r.png", tmp_path / "r.json"
    f = tmp_path / "snake.urdf"
    f.write_text(GOOD)
    assert _main_exit(["robot", "show", str(f), "-o", str(png), "--save", str(js)]) == 0
    out = capsys.readouterr().out
    assert "link 1: 10 cm x 4 cm, 0.1 kg, 2 modules, pitch joint in the middle" in out
    assert "yaw joint 2: limit +-60 deg" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert get_robot(str(js)) == EXPECTED


_NAN_MJCF = ('<mujoco model="t"><worldbody><body name="b0" pos="0 0 0.03"><joint name="root" type="free"/>'
             '<geom type="box" size="0.07 0.025 0.025" pos="-0.07 0 0" mass="{m0}"/><body name="b1" pos="-0.14 0 0">'
             '<joint name="j1" type="hinge" axis="0 0 1" range="-1.5 1.5" limited="true"/>'
             '<geom type="box" size="0.07 0.025 0.025" pos="-0.07 0 0" mass="0.2"/><body name="b2" pos="-0.14 0 0">'
             '<joint name="j2" type="hinge" axis="0 0 1" range="-1.5 1.5" limited="true"/>'
             '<geom type="box" size="0.07 0.025 0.025" pos="-0.07 0 0" mass="0.2"/></body></body></body>'
             '</worldbody></mujoco>')


def test_a_file_mujoco_warns_about_is_refused_and_no_log_file_is_written(tmp_path, monkeypatch):
    """MuJoCo reads a NaN, warns (its handler printed the warning and appended it to
    MUJOCO_LOG.TXT in the current folder) and goes on with a default in its place (0.35 kg)."""
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "nan.xml"
    bad.write_text(_NAN_MJCF.format(m0="nan"))
    with pytest.raises(InputError, match=r"MuJoCo warns: .*NaN"):
        import_robot(bad)
    good = tmp_path / "good.xml"
    good.write_text(_NAN_MJCF.format(m0="0.2"))
    assert import_robot(good).robot.n_joints == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.xml", "nan.xml"]  # no MUJOCO_LOG.TXT


def test_an_mjcf_suffix_is_one_line_and_an_upload_of_one_is_read(tmp_path):
    """MuJoCo picks its decoder by the suffix and has none for .mjcf ("could not find decoder")."""
    from omegaturn.explore.robot_choice import robot_from_upload
    f = tmp_path / "snake.mjcf"
    f.write_text(_NAN_MJCF.format(m0="0.2"))
    with pytest.raises(InputError, match=r"reads MJCF from \.xml files only"):
        get_robot(f)
    assert robot_from_upload(f.read_bytes(), "snake.mjcf").n_joints == 2  # saved as .xml for MuJoCo
