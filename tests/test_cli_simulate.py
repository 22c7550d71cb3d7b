"""The simulate and gaits subcommands end to end."""

import json

import pytest

from omegaturn.cli import main
from omegaturn.gaits import TEMPLATES


def test_simulate_json_keys(capsys, examples_dir):
    assert main(["simulate", str(examples_dir / "omega_turn.json"), "--cycles", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("rotation_deg_per_cycle", "displacement_bl_per_cycle", "converged", "self_collision",
              "max_abs_joint_deg"):
        assert k in out
    assert out["converged"] is True and out["self_collision"] is False
    assert out["max_abs_joint_deg"] <= 90.0
    # the example is a real omega turn: it turns by tens of degrees per cycle
    assert abs(out["rotation_deg_per_cycle"]) > 45


@pytest.mark.slow(reason="renders every picture and animation")
def test_simulate_writes_pictures_and_results(tmp_path, examples_dir):
    frames, gif, res = tmp_path / "f.png", tmp_path / "a.gif", tmp_path / "r.npz"
    # 8 steps are refined to 16 (at 8 a joint moves 34.4 deg per step, over max_step_joint's 30):
    # the animation draws one frame per step, ~0.17 s each
    assert main(["simulate", str(examples_dir / "offset_turn.json"), "--steps", "8", "--frames", str(frames),
                 "--animate", str(gif), "--save", str(res)]) == 0
    assert frames.read_bytes()[:4] == b"\x89PNG"
    assert gif.read_bytes()[:3] == b"GIF"
    import numpy as np
    z = np.load(res)
    assert z["link_centre"].shape == (17, 9, 2)  # steps + 1 samples, 9 links


def test_gaits_lists_every_template(capsys):
    assert main(["gaits", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert set(rows) == set(TEMPLATES)
    assert any(p["key"] == "psi_deg" and p["unit"] == "deg" for p in rows["two-wave"]["params"])


def test_unknown_medium(capsys, examples_dir):
    assert main(["simulate", str(examples_dir / "omega_turn.json"), "--medium", "lava"]) == 2
    assert "medium" in capsys.readouterr().err


# --- one vocabulary, complete --help, the CLI as the last line of defence -------------------------

import argparse  # noqa: E402

from omegaturn import SolverSettings  # noqa: E402
from omegaturn.cli import build_parser  # noqa: E402


def _subparser(name):
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


@pytest.mark.parametrize("name", ["simulate", "export", "gaits"])
def test_every_flag_has_help_and_aliases_share_a_visible_dest(name):
    p = _subparser(name)
    visible = {a.dest for a in p._actions if a.help != argparse.SUPPRESS}
    for a in p._actions:
        assert a.help, f"{name}: {a.option_strings or a.dest} has no help text"
        if a.help == argparse.SUPPRESS:  # an old spelling: it must set a flag that --help shows
            assert a.dest in visible, a.option_strings


def test_help_shows_the_solver_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    d = SolverSettings()
    assert f"time steps per gait cycle (default {d.n_steps})" in out
    assert f"quadrature points per link (default {d.n_quad})" in out


def test_export_old_and_new_spellings_agree(tmp_path, capsys, examples_dir):
    g = str(examples_dir / "omega_turn.json")
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    assert main(["export", g, "--output", str(new), "--period-s", "2", "--rate-hz", "5", "--cycles", "2"]) == 0
    assert main(["export", g, "--out", str(old), "--period", "2", "--rate", "5", "--cycles", "2"]) == 0
    assert new.read_bytes() == old.read_bytes() and len(new.read_text().splitlines()) == 22


def test_simulate_robot_flags_override_the_gait_file(capsys, examples_dir):
    g = str(examples_dir / "omega_turn.json")
    assert main(["simulate", g, "--json", "--steps", "16", "--theta-max-deg", "60"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["theta_max_deg"] == pytest.approx(60.0) and m["joint_limit_ok"] is False  # peaks at 88.6 deg
    assert main(["simulate", g, "--json", "--steps", "16", "--theta-max", "60"]) == 0  # old spelling
    assert json.loads(capsys.readouterr().out) == m


def test_interrupt_and_errors_at_the_cli(monkeypatch, capsys, examples_dir):
    import omegaturn.io
    from omegaturn.quasistatic import NotConvergedError

    g = str(examples_dir / "omega_turn.json")

    def raising(exc):
        def load_gait(*a, **k):
            raise exc
        return load_gait

    monkeypatch.setattr(omegaturn.io, "load_gait", raising(KeyboardInterrupt()))
    assert main(["simulate", g]) == 130
    assert capsys.readouterr().err == "omegaturn: interrupted\n"
    monkeypatch.setattr(omegaturn.io, "load_gait", raising(NotConvergedError("residual 1e-3 after 50 iterations")))
    assert main(["simulate", g]) == 3
    assert capsys.readouterr().err == "omegaturn: not converged: residual 1e-3 after 50 iterations\n"
    monkeypatch.setattr(omegaturn.io, "load_gait", raising(PermissionError(13, "Permission denied", "/x/g.json")))
    assert main(["simulate", g]) == 2
    assert capsys.readouterr().err == "omegaturn: error: Permission denied: '/x/g.json'\n"
    # a real bug keeps its traceback: the CLI does not swallow every exception
    monkeypatch.setattr(omegaturn.io, "load_gait", raising(ZeroDivisionError("bug")))
    with pytest.raises(ZeroDivisionError):
        main(["simulate", g])


def test_disk_full_while_writing_is_one_line(monkeypatch, tmp_path, capsys, examples_dir):
    from omegaturn.export import JointCommands

    def full(self, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(JointCommands, "save_csv", full)
    out = tmp_path / "c.csv"
    assert main(["export", str(examples_dir / "omega_turn.json"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("omegaturn: error: No space left on device: '/") and err.count("\n") == 1
    assert not out.exists()


def test_gaits_lists_the_robot_keys_with_ranges_that_hold(capsys):
    """The listed robot ranges are the ones gait files are held to (upper bound in, just above out)."""
    from omegaturn.io import gait_from_dict

    assert main(["gaits", "--json"]) == 0
    robot = {r["key"]: r for r in json.loads(capsys.readouterr().out)["two-wave"]["robot"]}
    assert set(robot) == {"link_length_m", "link_width_m", "theta_max_deg", "link_mass_kg", "link_masses_kg",
                          "link_lengths_m", "link_widths_m", "joint_limits_deg", "link_modules"}
    base = {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 10.0, "gamma": 0.5,
            "phi_f_deg": 0.0, "A_o_deg": 10.0, "phi_o_deg": 0.0, "psi_deg": 90.0}
    for key in ("link_length_m", "theta_max_deg", "link_mass_kg"):
        r = robot[key]
        lo, hi = (float(x) for x in r["range"].strip("()[]").split(","))
        if r["range"][0] == "(":  # an open lower bound: the bound itself is refused
            with pytest.raises(ValueError, match=f"^{key}"):
                gait_from_dict(dict(base, **{key: lo}))
        else:  # closed: 1e-306 kg (the loads' rescaling), 1e-150 m (squared lengths stay normal floats)
            assert lo == (1e-306 if key == "link_mass_kg" else 1e-150)
            gait_from_dict(dict(base, **{key: lo}, **({"link_width_m": lo} if key == "link_length_m" else {})))
            for below in (lo * (1 - 1e-9), 1e-320, 0.0):  # the length is checked before the width
                with pytest.raises(ValueError, match=f"^{key}"):
                    gait_from_dict(dict(base, **{key: below}))
        inside = hi if r["range"][-1] == "]" else hi * (1 - 1e-9)
        gait_from_dict(dict(base, **{key: inside}, link_width_m=0.01))
        with pytest.raises(ValueError, match=f"^{key}"):
            gait_from_dict(dict(base, **{key: hi * (1 + 1e-9) if r["range"][-1] == "]" else hi}))
    assert main(["gaits"]) == 0
    text = capsys.readouterr().out
    assert all(k in text for k in robot)


def test_plot_keeps_the_users_backend_and_names_every_mark(examples_dir):
    import matplotlib

    from omegaturn import simulate
    from omegaturn.io import load_gait

    gait, robot = load_gait(examples_dir / "omega_turn.json")
    res = simulate(gait, robot)
    before = matplotlib.get_backend()
    try:
        matplotlib.use("svg")  # what a user (or a notebook's inline backend) chose
        fig = res.plot()
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use(before)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["centre of mass", "heading at start", "heading at end", "head"]
    bar = fig.axes[1]  # the colour key of the frames
    assert "phase" in bar.get_ylabel()
    assert [t.get_text() for t in bar.get_yticklabels()] == ["start", "half", "end"]


def test_building_the_parser_imports_nothing_heavy():
    """cli.py imports every command module to build its parser: none may pull in a heavy module at
    module level (the CLI must start fast). Measured beyond what ``import omegaturn`` loads."""
    import subprocess
    import sys

    code = ("import sys, json; import omegaturn; before = set(sys.modules); "
            "from omegaturn.cli import build_parser; build_parser(); "
            "print(json.dumps(sorted(set(sys.modules) - before)))")
    new = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout)
    heavy = ("numpy", "scipy", "matplotlib", "numba", "mujoco", "PIL", "tqdm", "omegaturn.quasistatic",
             "omegaturn.studies", "omegaturn.sim", "omegaturn.geometry", "omegaturn.design", "omegaturn.report")
    assert [m for m in new if m.split(".")[0] in heavy or m.startswith(heavy)] == []
    assert "omegaturn.commands.simulate" in new  # the check saw the command modules load


BUILTIN_TYPES = (None, str)


def test_every_typed_flag_names_what_it_expects_on_bad_input(capsys):
    """Every flag with a parsing ``type`` of its own, on values it cannot read, fails with a message
    of its own: never argparse's ``invalid <function> value``, which drops the reason (a ``type``
    raising InputError, as ``plan --start 1,2`` and ``--env rockpile`` did)."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    checked = 0
    for name, p in sub.choices.items():
        for a in p._actions:
            # a bare int or float would give argparse's "invalid int value", without the flag's range
            assert a.type not in (int, float), (name, a.option_strings)
            if a.type in BUILTIN_TYPES or not callable(a.type):
                continue
            for bad in ("", "x", "1,2,3,4,5,6,7,8,9,10", "nan", "-1e400", ":"):
                try:
                    p._get_value(a, bad)
                except argparse.ArgumentError as e:
                    msg = str(e)
                except SystemExit as e:
                    assert e.code == 2
                    msg = capsys.readouterr().err
                    assert msg.startswith("omegaturn: error: ") and msg.count("\n") == 1, msg
                else:
                    continue
                checked += 1
                assert "invalid" not in msg or " value: " not in msg, (name, a.option_strings, bad, msg)
    assert checked > 100  # the sweep reached the typed flags of every command


def test_simulate_says_when_the_file_was_optimized_in_another_medium(tmp_path, capsys, examples_dir):
    """`optimize --medium granular -o g.json` then `simulate g.json` printed the Coulomb rotation
    (+49.96 deg against the optimizer's +75.32) without a word (review 2026-12-25)."""
    from omegaturn.media import parse_medium
    d = json.loads((examples_dir / "omega_turn.json").read_text())
    d["optimization"] = {"objective_deg": 57.0, "medium": parse_medium("granular").describe()}
    g = tmp_path / "g.json"
    g.write_text(json.dumps(d))
    assert main(["simulate", str(g)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("omegaturn: warning: the gait was optimized in granular "
                                                   "(plastic-6mm)") and "simulated in coulomb" in err
    assert main(["simulate", str(g), "--medium", "granular", "--json"]) == 0
    out = capsys.readouterr()
    assert out.err == "" and json.loads(out.out)["rotation_deg_per_cycle"] == pytest.approx(57.24, abs=0.01)
    assert main(["simulate", str(examples_dir / "omega_turn.json")]) == 0  # no optimization section
    assert capsys.readouterr().err == ""
