"""Hostile input gets one line, exit code 2, no traceback: every class of issue 10, through the CLI.

Each case is run through the real CLI entry ``omegaturn.cli.main`` in-process (fast); a few
encoding cases and the interruption run in a subprocess, as a user would meet them. The message
must name the key (or the file / flag) and stay short, so a 1 MB value or a key holding a newline
cannot flood the terminal.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from omegaturn.cli import main

GOOD = {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 30.0, "gamma": 0.5,
        "phi_f_deg": 0.0, "A_o_deg": 40.0, "phi_o_deg": 0.0, "psi_deg": 90.0}
BASE = json.dumps(GOOD)[:-1]  # the object without its closing brace: cases append keys
MAX_LINE = 240  # characters of the one error line: about 200 as the issue asks, plus room for the
#               longest template key list an unknown-key error prints


def _with(**kv):
    """GOOD with raw JSON text substituted for some values (so the text can be invalid Python)."""
    text = json.dumps(GOOD)
    for k, raw in kv.items():
        text = text.replace(f'"{k}": {json.dumps(GOOD[k])}', f'"{k}": {raw}')
    return text


# (case id, file content as bytes, what the one line must contain)
GAIT_CASES = [
    ("duplicate-key", (BASE + ', "joints": 3}').encode(), "joints"),
    ("duplicate-key-in-ignored-section", (BASE + ', "notes": {"a": 1, "a": 2}}').encode(), "a: key given twice"),
    ("float-field-400-digit-int", _with(k_f="9" * 400).encode(), "k_f"),
    ("float-field-5000-digit-int", _with(a_f_deg="9" * 5000).encode(), "a_f_deg"),
    ("joints-5000-digit-int", _with(joints="9" * 5000).encode(), "joints"),
    ("negative-5000-digit-int", _with(gamma="-" + "9" * 5000).encode(), "gamma"),
    ("float-literal-overflow", _with(k_o="1e999").encode(), "k_o"),
    ("nan", _with(k_f="NaN").encode(), "k_f"),
    ("infinity", _with(psi_deg="Infinity").encode(), "psi_deg"),
    ("minus-infinity", _with(psi_deg="-Infinity").encode(), "psi_deg"),
    ("template-list", _with(template="[1, 2]").encode(), "template"),
    ("template-object", _with(template='{"a": 1}').encode(), "template"),
    ("template-number", _with(template="3").encode(), "template"),
    ("template-null", _with(template="null").encode(), "template"),
    ("template-unknown", _with(template='"spiral"').encode(), "template"),
    ("nesting-1000-in-ignored-section", (BASE + ', "notes": ' + "[" * 1000 + "]" * 1000 + "}").encode(),
     "nested deeper"),
    ("nesting-100000-in-value", _with(k_f="[" * 100000 + "]" * 100000).encode(), "nested deeper"),
    ("nesting-unclosed", ("[" * 50000).encode(), "nested deeper"),
    # an unterminated string of 1.5 million escaped quotes: quadratic for a naive string scanner
    ("unterminated-string-of-escaped-quotes", (BASE + ', "notes": "' + '\\"' * 1_500_000).encode(),
     "not valid JSON"),
    ("key-with-newline", (BASE + ', "bad\\nkey": 1}').encode(), "'bad\\nkey'"),
    ("key-1MB", (BASE + ', "' + "k" * 1_000_000 + '": 1}').encode(), "chars"),
    ("value-1MB-string", _with(k_f='"' + "x" * 1_000_000 + '"').encode(), "k_f"),
    ("value-string-number", _with(k_f='"1.5"').encode(), "k_f"),
    ("value-bool", _with(k_f="true").encode(), "k_f"),
    ("value-null", _with(k_f="null").encode(), "k_f"),
    ("value-list", _with(k_f="[1.5]").encode(), "k_f"),
    ("value-object", _with(k_f='{"v": 1.5}').encode(), "k_f"),
    ("joints-fraction", _with(joints="2.5").encode(), "joints"),
    ("joints-1e300", _with(joints="1e300").encode(), "joints"),
    ("out-of-range", _with(a_f_deg="200").encode(), "a_f_deg"),
    ("robot-key-string", (BASE + ', "link_length_m": "long"}').encode(), "link_length_m"),
    ("robot-key-400-digit-int", (BASE + ', "link_mass_kg": ' + "9" * 400 + "}").encode(), "link_mass_kg"),
    ("theta-max-180", (BASE + ', "theta_max_deg": 180}').encode(), "theta_max_deg"),
    ("link-masses-not-a-list", (BASE + ', "link_masses_kg": 0.2}').encode(), "link_masses_kg"),
    ("link-masses-wrong-length", (BASE + ', "link_masses_kg": [0.2, 0.2]}').encode(), "link_masses_kg"),
    ("link-masses-bad-entry", (BASE + ', "link_masses_kg": [0.2, "x"]}').encode(), "link_masses_kg[1]"),
    ("unknown-key", (BASE + ', "bogus": 1}').encode(), "bogus"),
    ("top-level-array", b"[1, 2, 3]", "top level"),
    ("top-level-string", b'"two-wave"', "top level"),
    ("empty-file", b"", "not valid JSON"),
    ("truncated", BASE.encode(), "not valid JSON"),
    ("latin-1", json.dumps(dict(GOOD, description="caf\u00e9 cr\u00e8me"), ensure_ascii=False).encode("latin-1"),
     "not UTF-8"),
    ("utf-16-with-bom", json.dumps(GOOD).encode("utf-16"), "UTF-16"),
    ("utf-16-le-no-bom", json.dumps(GOOD).encode("utf-16-le"), "gait file"),
    ("invalid-utf8-bytes", json.dumps(GOOD).encode()[:-1] + b"\xff\xfe\xfd}", "not UTF-8"),
    ("random-binary", random.Random(10).randbytes(4096), "gait file"),
    ("nul-bytes", json.dumps(GOOD).encode().replace(b" ", b"\x00", 1), "NUL"),
    ("too-large", (BASE + ', "notes": "' + " " * (5 * 1024 * 1024) + '"}').encode(), "larger than"),
]


def _one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err[:500]
    line = lines[0]
    assert line.startswith("omegaturn: error: ")
    assert len(line) <= MAX_LINE, line
    return line


@pytest.mark.parametrize("content,needle", [c[1:] for c in GAIT_CASES], ids=[c[0] for c in GAIT_CASES])
def test_hostile_gait_file_gives_one_line_exit_2(tmp_path, capsys, content, needle):
    path = tmp_path / "gait.json"
    path.write_bytes(content)
    assert main(["simulate", str(path), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert needle in _one_line(captured.err)


@pytest.mark.parametrize("argv_tail,needle", [
    (["missing.json"], "cannot read"),
    (["."], "cannot read"),
], ids=["missing-file", "a-folder"])
def test_unreadable_gait_path(tmp_path, capsys, argv_tail, needle, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", *argv_tail]) == 2
    assert needle in _one_line(capsys.readouterr().err)


def test_utf8_bom_gait_file_is_accepted(tmp_path, capsys):
    plain, bom = tmp_path / "plain.json", tmp_path / "bom.json"
    plain.write_bytes(json.dumps(GOOD).encode())
    bom.write_bytes(b"\xef\xbb\xbf" + json.dumps(GOOD).encode())
    assert main(["simulate", str(plain), "--json", "--steps", "16"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["simulate", str(bom), "--json", "--steps", "16"]) == 0
    assert json.loads(capsys.readouterr().out) == a


def test_huge_integer_in_ignored_section_is_ignored(tmp_path, capsys):
    """Ignored sections are not read for numbers; only their depth and duplicate keys are checked."""
    path = tmp_path / "g.json"
    path.write_text(BASE + ', "notes": {"big": ' + "9" * 5000 + "}}")
    assert main(["simulate", str(path), "--json", "--steps", "16"]) == 0
    assert json.loads(capsys.readouterr().out)["converged"] is True


# ---------------------------------------------------------------------------------------------
# Granular CSV tables (--medium granular:FILE.csv)
# ---------------------------------------------------------------------------------------------

def _table_lines():
    from omegaturn.media.rft import preset_table
    text = preset_table("plastic-6mm").read_text(encoding="utf-8")
    return [ln for ln in text.splitlines() if ln and not ln.startswith("#")]


def _csv_cases():
    lines = _table_lines()
    head, row1, rest = lines[0], lines[1], lines[2:]
    a, p, n = row1.split(",")
    body = "\n".join(rest) + "\n"
    return [
        ("value-1e308", f"{head}\n{a},1e308,{n}\n{body}".encode(), "f_parallel"),
        ("value-inf", f"{head}\n{a},{p},inf\n{body}".encode(), "f_perpendicular"),
        ("value-nan", f"{head}\n{a},nan,{n}\n{body}".encode(), "f_parallel"),
        ("value-text", f"{head}\n{a},{p},lots\n{body}".encode(), "f_perpendicular"),
        ("cell-140000-chars", f"{head}\n{a},{p},{n},{'x' * 140000}\n{body}".encode(), "line 2"),
        ("quoted-cell-over-two-lines", f'{head}\n{a},"{p}\n5",{n}\n{body}'.encode(), "quoted cell"),
        ("invalid-utf8", f"{head}\n{row1}\n{body}".encode() + b"\xff\xfe\n", "not UTF-8"),
        ("latin-1-comment", ("# d\u00e9j\u00e0 vu\n" + f"{head}\n{row1}\n{body}").encode("latin-1"), "not UTF-8"),
        ("random-binary", random.Random(11).randbytes(2048), "granular table"),
        ("missing-column", f"attack_angle_deg,f_parallel\n{a},{p}\n".encode(), "f_perpendicular: column missing"),
        ("empty", b"# only a comment\n", "empty"),
        ("short-row", f"{head}\n{a},{p}\n{body}".encode(), "f_perpendicular"),
    ]


@pytest.mark.parametrize("case", _csv_cases(), ids=lambda c: c[0])
def test_hostile_granular_table_gives_one_line_exit_2(tmp_path, capsys, examples_dir, case):
    _, content, needle = case
    path = tmp_path / "table.csv"
    path.write_bytes(content)
    assert main(["simulate", str(examples_dir / "omega_turn.json"), "--medium", f"granular:{path}"]) == 2
    assert needle in _one_line(capsys.readouterr().err)


def test_granular_table_with_byte_order_mark_reads_as_without(tmp_path, capsys, examples_dir):
    """Spreadsheet programs write a UTF-8 BOM: it must not hide the first column's name."""
    text = "\n".join(_table_lines()) + "\n"
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_bytes(text.encode())
    bom.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    gait = str(examples_dir / "omega_turn.json")
    assert main(["simulate", gait, "--json", "--steps", "16", "--medium", f"granular:{plain}"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(["simulate", gait, "--json", "--steps", "16", "--medium", f"granular:{bom}"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["converged"] and b["rotation_deg_per_cycle"] == a["rotation_deg_per_cycle"]


# ---------------------------------------------------------------------------------------------
# Flags
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv,needle", [
    (["simulate", "G", "--cycles", "0"], "--cycles"),
    (["simulate", "G", "--cycles", "1.5"], "--cycles"),
    (["simulate", "G", "--cycles", "9" * 5000], "--cycles"),
    (["simulate", "G", "--theta-max-deg", "nan"], "--theta-max-deg"),
    (["simulate", "G", "--link-length-m", "1e999"], "--link-length-m"),
    (["simulate", "G", "--steps", "2"], "--steps: 2 is out of range; allowed range [4, 100000]"),
    (["export", "G", "-o", "x.csv", "--rate-hz", "-1"], "--rate-hz"),
    (["export", "G", "-o", "x.csv", "--period-s", "1e5", "--rate-hz", "1e4", "--cycles", "10000"], "samples"),
], ids=["cycles-0", "cycles-fraction", "cycles-5000-digits", "theta-nan", "length-inf", "steps-2",
        "rate-negative", "too-many-samples"])
def test_bad_flags_give_one_line_exit_2(tmp_path, capsys, examples_dir, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    argv = [str(examples_dir / "omega_turn.json") if a == "G" else a for a in argv]
    assert _exit_code(argv) == 2
    assert needle in _one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


def _exit_code(argv) -> int:
    """main's return value, or the code argparse exits with for a flag it refuses."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


# ---------------------------------------------------------------------------------------------
# Output paths: checked before any work, one line, nothing half-written
# ---------------------------------------------------------------------------------------------

def _output_cases(tmp_path):
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "adir").mkdir()
    return {
        "save-dot": (["simulate", "G", "--save", "."], "--save"),
        "save-existing-folder": (["simulate", "G", "--save", "adir"], "--save"),
        "save-trailing-slash": (["simulate", "G", "--save", "new/"], "--save"),
        "save-through-a-file": (["simulate", "G", "--save", "afile/r.json"], "--save"),
        "frames-through-a-file": (["simulate", "G", "--frames", "afile/deeper/f.png"], "--frames"),
        "frames-unknown-format": (["simulate", "G", "--frames", "f.txt"], "--frames"),
        "animate-existing-folder": (["simulate", "G", "--animate", "adir"], "--animate"),
        "animate-unknown-format": (["simulate", "G", "--animate", "a.png"], "--animate"),
        "export-existing-folder": (["export", "G", "-o", "adir"], "--output"),
        "export-dot": (["export", "G", "-o", "."], "--output"),
        "export-through-a-file": (["export", "G", "-o", "afile/c.csv"], "--output"),
        "export-unknown-format": (["export", "G", "--out", "c.txt"], "--output"),
    }


@pytest.mark.parametrize("case", ["save-dot", "save-existing-folder", "save-trailing-slash",
                                  "save-through-a-file", "frames-through-a-file", "frames-unknown-format",
                                  "animate-existing-folder", "animate-unknown-format", "export-existing-folder",
                                  "export-dot", "export-through-a-file", "export-unknown-format"])
def test_bad_output_path_gives_one_line_and_writes_nothing(tmp_path, capsys, examples_dir, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    argv, needle = _output_cases(tmp_path)[case]
    argv = [str(examples_dir / "omega_turn.json") if a == "G" else a for a in argv]
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # checked before computing: no result printed
    assert needle in _one_line(captured.err)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert (tmp_path / "afile").read_text() == "mine"


@pytest.mark.parametrize("cmd", ["simulate", "export"])
def test_read_only_folder_is_refused(tmp_path, capsys, examples_dir, cmd):
    """A folder nobody may write to. Root ignores permission bits, so as root (CI runs as root)
    the folder is made immutable instead (``chattr +i``: not even root can create a file in it)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    root = os.geteuid() == 0
    if root:
        subprocess.run(["chattr", "+i", str(ro)], check=True, capture_output=True)
    try:
        flag = ["--save", str(ro / "r.json")] if cmd == "simulate" else ["-o", str(ro / "c.csv")]
        assert main([cmd, str(examples_dir / "omega_turn.json"), *flag]) == 2
        assert "not writable" in _one_line(capsys.readouterr().err)
        assert list(ro.iterdir()) == []
    finally:
        if root:
            subprocess.run(["chattr", "-i", str(ro)], check=True, capture_output=True)
        ro.chmod(0o700)


def test_outputs_replace_atomically_and_leave_no_temporary_files(tmp_path, capsys, examples_dir):
    """A second run replaces the first run's files whole; no temporary file stays behind."""
    g = str(examples_dir / "offset_turn.json")
    outs = [tmp_path / "r.json", tmp_path / "r.npz", tmp_path / "f.png", tmp_path / "c.csv"]
    for _ in range(2):
        assert main(["simulate", g, "--steps", "16", "--save", str(outs[0])]) == 0
        assert main(["simulate", g, "--steps", "16", "--save", str(outs[1]), "--frames", str(outs[2])]) == 0
        assert main(["export", g, "-o", str(outs[3]), "--period-s", "1", "--rate-hz", "8"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in outs)
    assert json.loads(outs[0].read_text())["metrics"]["converged"] is True
    assert outs[1].read_bytes()[:2] == b"PK" and outs[2].read_bytes()[:4] == b"\x89PNG"
    assert outs[3].read_text().splitlines()[0].startswith("time_s,")
    # files get the usual permissions (as open() would give), not a temporary file's 0600
    umask = os.umask(0)
    os.umask(umask)
    assert all(p.stat().st_mode & 0o777 == 0o666 & ~umask for p in outs)


# ---------------------------------------------------------------------------------------------
# As a user meets them: a subprocess, binary input, and Ctrl-C
# ---------------------------------------------------------------------------------------------

def _env():
    src = str(Path(__file__).resolve().parent.parent / "src")
    return dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.mark.parametrize("content", [
    random.Random(12).randbytes(10000),
    json.dumps(GOOD).encode("utf-16"),
    json.dumps(dict(GOOD, notes="\u00fcber"), ensure_ascii=False).encode("latin-1"),
], ids=["binary", "utf-16", "latin-1"])
def test_subprocess_encoding_cases(tmp_path, content):
    path = tmp_path / "g.json"
    path.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "omegaturn.cli", "simulate", str(path)],
                          capture_output=True, env=_env(), timeout=120)
    assert proc.returncode == 2
    err = proc.stderr.decode("utf-8")
    assert "gait file" in _one_line(err)


def test_ctrl_c_stops_within_two_seconds_in_one_line(examples_dir, sigint_default):
    """SIGINT in the middle of a long run: exit 130 within 2 s, one line, no traceback.

    The child imports the CLI, says "ready" and then runs ``main`` as the ``omegaturn`` script
    does, so the signal is sent once start-up is over however loaded the machine is (3000 cycles
    take about 8 s at load 2.7, 300 about 1 s; the signal comes 1 s into the run).
    """
    code = ("import sys; from omegaturn.cli import main; print('ready', flush=True); "
            "sys.exit(main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, "-c", code, "simulate", str(examples_dir / "omega_turn.json"),
                             "--cycles", "3000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(),
                            preexec_fn=sigint_default)
    try:
        assert proc.stdout.readline() == b"ready\n"
        time.sleep(1.0)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert err.decode() == "omegaturn: interrupted\n"
    assert proc.returncode == 130
    assert elapsed < 2.0
    assert out == b""


def test_symlinks_are_followed_and_special_files_written_in_place(tmp_path, capsys, examples_dir):
    """``--save link.json`` replaces the link's target (the link stays); a named pipe (like
    ``/dev/null``) is written into, never replaced by a regular file."""
    import threading

    g = str(examples_dir / "offset_turn.json")
    target, link = tmp_path / "target.json", tmp_path / "link.json"
    target.write_text("old")
    link.symlink_to(target.name)
    assert main(["simulate", g, "--steps", "16", "--save", str(link)]) == 0
    assert link.is_symlink() and json.loads(target.read_text())["metrics"]["converged"] is True

    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    assert main(["simulate", g, "--steps", "16", "--save", str(fifo)]) == 0
    reader.join(timeout=30)
    assert fifo.is_fifo() and json.loads(got[0])["metrics"]["converged"] is True
    capsys.readouterr()


def _numeric_flags():
    """(command, flag, kind) for every flag of every command that reads a number."""
    from omegaturn.cli import build_parser
    sub = next(a for a in build_parser()._actions if a.choices and isinstance(a.choices, dict))
    out = []
    for name, p in sorted(sub.choices.items()):
        for a in p._actions:
            kind = getattr(a.type, "__name__", None)
            if a.option_strings and kind in ("integer", "number"):
                out.append((name, next(o for o in a.option_strings if o.startswith("--")), kind))
    return out


NUMERIC_FLAGS = _numeric_flags()


_MORE_FLAG_VALUES = pytest.mark.slow(reason="every numeric flag of every command again")


@pytest.mark.parametrize("value", ["abc", "-inf", *(pytest.param(v, marks=_MORE_FLAG_VALUES)
                                                    for v in ("nan", "1e400", "9" * 400, "-1e400"))])
def test_a_bad_number_for_any_flag_is_one_line_naming_the_flag(capsys, value):
    """Through the command line, every number-reading flag of every command (no bare int or float
    type is left: tests/test_cli_simulate.py). argparse took "-inf" after a flag for another flag
    ("expected one argument", no range): now the flag's own check answers, with its range."""
    assert len(NUMERIC_FLAGS) > 80
    for command, flag, kind in NUMERIC_FLAGS:
        try:
            code = main([command, flag, value])
        except SystemExit as e:
            code = e.code
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and flag in err, (command, flag, err)
        assert err.startswith("omegaturn: error: argument "), (command, flag, err)
        if value.startswith("-"):
            assert "range" in err, (command, flag, err)


@pytest.mark.parametrize("argv", [["optimize", "--k-o", "-1e-3"], ["plan", "--start", "-1,-2e-1,nan", "--goal", "1,0"],
                                  ["turn", "--angle", "-1e-12", "--gait", "g.json"]])
def test_negative_numbers_and_lists_are_values_not_flags(capsys, argv):
    """Each is read by its flag's check (its message), not refused as a missing argument."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and "expected one argument" not in err, err
    assert err.startswith(f"omegaturn: error: argument {argv[1]}: "), err


@pytest.mark.parametrize("value", ["0", "400", "nan", "a", "45,,90", "", "1e400"])
def test_plan_turn_angles_are_checked_by_the_parser(capsys, value):
    """A list flag read after parsing raised its parser's error as a traceback (exit 1)."""
    try:
        code = main(["plan", "--start", "0,0,0", "--goal", "1,0", "--turn-angles-deg", value])
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--turn-angles-deg" in err, err


def test_a_peg_board_too_large_to_hold_is_one_line(tmp_path, capsys):
    """Every value in its range, but the board around a goal 1000 body lengths away at 0.05 holds
    about 1.5e9 pegs: it allocated 24 GiB (MemoryError, or the machine's memory)."""
    rc = main(["plan", "--env", "pegboard:0.05", "--start", "0,0,0", "--goal", "1000,0", "-o", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "peg board" in err and "more than 1e+06" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("length, start", [(240, "omegaturn: error: --save: the file name "),
                                           (300, "omegaturn: error: --save: '")])
def test_a_file_name_too_long_is_one_line_before_any_work(tmp_path, capsys, examples_dir, length, start):
    """A name over the file system's limit (with room for the temporary file written first) failed
    after the work with "File name too long", naming no flag; one over the limit itself (300
    bytes: the check of whether it is a folder already fails) still named no flag."""
    name = "x" * length + ".json"
    rc = main(["simulate", str(examples_dir / "omega_turn.json"), "--save", str(tmp_path / name)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith(start), err
    assert "too long" in err.lower() and list(tmp_path.iterdir()) == []


def test_a_folder_name_too_long_is_one_line(tmp_path, capsys):
    rc = main(["peg-map", "-o", str(tmp_path / ("x" * 300)), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("omegaturn: error: output: cannot use folder '"), err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_disk_is_one_line_naming_the_file(tmp_path, capsys, examples_dir):
    """A write that fails (the disk full: /dev/full) names the file asked for: it said only "No
    space left on device", and a failed temporary file was named instead of the file."""
    full = tmp_path / "full.png"
    full.symlink_to("/dev/full")
    rc = main(["simulate", str(examples_dir / "omega_turn.json"), "--frames", str(full)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "No space left on device" in err
    assert f"cannot write {str(full)[:40]!r}"[:-1] in err  # the path (cut to 60 characters, as every value)
    from omegaturn._fsio import atomic_path
    from omegaturn._validate import InputError
    with pytest.raises(InputError, match=r"out: cannot write '[^']*(\(\d+ chars\)|a\.bin'): No space left on device"):
        with atomic_path(tmp_path / "a.bin", name="out") as tmp:
            raise OSError(28, "No space left on device", str(tmp))  # what a writer raises
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.png"]  # no temporary file left


@pytest.mark.parametrize("command", ["compliance-map", "compliance-study"])
def test_a_file_where_the_trial_cache_goes_is_refused_before_any_trial(tmp_path, capsys, command):
    """Review 2026-12-25: compliance-map ran its trials, warned 12 times that each cache entry was
    unreadable, then refused: 13 lines after the work. Now one line before it."""
    pytest.importorskip("mujoco")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "cache").write_text("the user's\n")
    code = main([command, "-o", str(tmp_path / "out"), "--quick", "--no-figures", "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err  # one line: no trial ran (each would have warned about the cache)
    assert code == 2 and err.count("\n") == 1 and err.startswith("omegaturn: error: cache: ")
    assert err.endswith(" exists and is not a folder\n")
    assert (tmp_path / "out" / "cache").read_text() == "the user's\n" and sorted(os.listdir(tmp_path / "out")) == ["cache"]


@pytest.mark.parametrize("argv, needle", [
    (["peg-map", "-o", "OUT", "--gaits", "omega,omega"], "--gaits: 'omega' given twice"),  # ran every trial twice
    (["peg-map", "-o", "OUT", "--gaits", ""], "--gaits: expected comma-separated names"),  # ran every gait
    (["compliance-map", "-o", "OUT", "--maps", "servo,"], "--maps: expected comma-separated names"),
    (["atlas", "-o", "OUT/a.json", "--kinds", "omega,,offset"], "--kinds: expected comma-separated names"),
    (["turn", "--angle", "10", "--kinds", "omega,omega", "-o", "OUT/t.json"], "--kinds: 'omega' given twice"),
    (["peg-map", "-o", ""], "output: an empty name"),  # wrote into the current folder
    (["plan", "--start", "0,0,0", "--goal", "1,0", "-o", "OUT/p.json", "--cache", ""], "--cache: an empty name"),
    # the permission bits allow it, a file cannot be made there: it failed after the work, naming a temporary file
    (["plan", "--start", "0,0,0", "--goal", "1,0", "-o", "OUT/p.json", "--cache", "/proc/self/fd"],
     "--cache: folder '/proc/self/fd' is not writable"),
])
def test_list_and_folder_flags_are_checked_before_any_work(tmp_path, capsys, monkeypatch, argv, needle):
    if "/proc/self/fd" in argv and not os.path.isdir("/proc/self/fd"):
        pytest.skip("needs /proc (Linux)")
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("OUT", str(tmp_path / "out")) for a in argv]
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == [] or [p.name for p in tmp_path.iterdir()] == ["out"]


@pytest.mark.parametrize("argv, flag", [
    (["peg-map", "--spacings", "nan"], "--spacings"), (["peg-map", "--trials", "3"], "--trials"),
    (["peg-map", "--cycles", "1"], "--cycles"), (["compliance-study", "--spacings-bl", "0.01"], "--spacings-bl"),
    (["compliance-study", "--trials", "2"], "--trials"), (["compliance-study", "--cycles", "1"], "--cycles")])
def test_a_flag_quick_mode_would_replace_is_refused_with_quick(tmp_path, capsys, argv, flag):
    """--quick sets the spacings, trials and cycles: a value given with it was silently replaced
    (peg-map --quick --spacings nan ran 0.2, 0.4, 0.6 unchecked, exit 0)."""
    rc = main([*argv, "--quick", "-o", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err == f"omegaturn: error: {flag}: not with --quick (quick mode sets it; leave out --quick to choose it)\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, msg", [
    (["turn", "--angle", "90", "--gait", "{ex}/omega_turn.json", "--kinds", "offset"], "--kinds: only with --atlas"),
    (["turn", "--angle", "90", "--gait", "{ex}/omega_turn.json", "--trials", "5"], "--trials: only with --mujoco"),
    (["run", "{ex}/omega_turn.json", "--dry-run", "--torque-reference", "raw"], "--torque-reference: only with --compliant"),
    (["run", "{ex}/omega_turn.json", "--dry-run", "--calibrate-cycles", "5"], "--calibrate-cycles: only with --compliant"),
    (["plan", "--start", "0,0,0", "--goal", "1,0", "--gait", "{ex}/omega_turn.json", "--steered"],
     "--gait: not with --steered")])
def test_a_flag_that_would_be_ignored_is_refused(tmp_path, capsys, examples_dir, argv, msg):
    """Each of these ran with exit 0 and the flag silently ignored."""
    argv = [a.replace("{ex}", str(examples_dir)) for a in argv]
    rc = main([*argv, *(["-o", str(tmp_path / "o.json")] if argv[0] != "run" else [])])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith(f"omegaturn: error: {msg}"), err
    assert list(tmp_path.iterdir()) == []


_LONG = "a" * 5000
_G = str(Path(__file__).resolve().parent.parent / "examples" / "omega_turn.json")


@pytest.mark.parametrize("argv, needle", [
    # a tiny command rate: garbage goal ticks sent with exit 0 (1e-320), a traceback (1e-300), a
    # hang (1e-9); coarse sampling passed the velocity check and commanded a standing robot
    (["run", _G, "--emulate", "--rate-hz", "1e-320", "--period-s", "60"], "--rate-hz"),
    (["run", _G, "--emulate", "--rate-hz", "1e-9", "--period-s", "60"], "--rate-hz"),
    (["run", _G, "--dry-run", "--period-s", "0.5", "--rate-hz", "2"], "samples per gait cycle"),
    (["run", _G, "--dry-run", "--period-s", "2", "--rate-hz", "1"], "samples per gait cycle"),
    (["export", _G, "-o", "OUT/x.csv", "--period-s", "1e-320"], "samples per gait cycle"),
    # tracebacks and an unbounded grid before
    (["heightmap", "-o", "OUT/h.png", "--grid", "8", "--amplitude-range", "1e-320"], "--amplitude-range"),
    (["plan", "--start", "0,0,0", "--goal", "2,0", "-o", "OUT/p.json", "--cache", "none",
      "--resolution-bl", "1e-320"], "--resolution-bl"),
    (["sweep", "--quick", "-o", "OUT/sw", "--k-o-max", "1e308"], "--k-o-max"),
    (["sweep", "--quick", "-o", "OUT/sw", "--k-o-max", "1e8"], "--k-o-max"),
    # ranges that were not the real ones (a 64-bit integer range, [3, inf])
    (["heightmap", "-o", "OUT/h.png", "--joints", "99999999999999999999"], "[3, 200]"),
    (["sweep", "-o", "OUT/sw", "--joints", "0"], "[3, 200]"),
    (["optimize", "-o", "OUT/o.json", "--workers", "99999999999999999999"], "[1, 1024]"),
    # a 5000-character value given to a choice: the whole value was echoed
    (["export", _G, "-o", "OUT/x.csv", "--format", _LONG], "--format"),
    (["turn", "--angle", "90", "--gait", _G, "-o", "OUT/t.json", "--mujoco", _LONG], "--mujoco"),
    (["atlas", "-o", "OUT/a.json", "--kinds", _LONG], "kinds"),
    (["heightmap", "-o", "OUT/h.png", "--space", _LONG], "space"),
])
def test_flags_a_review_found_unchecked_are_one_line(tmp_path, capsys, argv, needle):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    assert _exit_code(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert needle in line, line
    assert not any(tmp_path.iterdir())  # refused before any work or output


def _review_cases(tmp):
    """(argv, needle) of what a review found going past the checks (2026-12-25): tracebacks,
    lines over a screen, several lines. Each is now one line naming the field, exit 2."""
    ex = Path(__file__).resolve().parent.parent / "examples"
    gait = json.loads((ex / "omega_turn.json").read_text())
    (tmp / "mass.json").write_text(json.dumps(dict(gait, link_mass_kg=1e-320)))  # OverflowError in the scaling
    (tmp / "len.json").write_text(json.dumps(dict(gait, link_length_m=1e-320, link_width_m=1e-321)))
    head = "attack_angle_deg,f_parallel,f_perpendicular\n"
    (tmp / "denormal.csv").write_text(head + "0,1e-320,0\n30,1e-320,1e-320\n60,1e-320,1e-320\n90,0,1e-320\n")
    (tmp / "close.csv").write_text(head + "0,1,0\n30,.8,.5\n89.99999999999999,.01,1\n90,0,1\n")  # scipy ValueError
    os.symlink("loop.json", tmp / "loop.json")  # RuntimeError: symlink loop
    os.symlink(tmp / "no" / "such" / "x.json", tmp / "dangling.json")
    seg = {"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35}, "cycles": 10000}
    (tmp / "long.json").write_text(json.dumps({"format": "omegaturn-schedule/1", "joints": 8, "segments": [seg] * 1000}))
    g, long_ = str(ex / "omega_turn.json"), "x" * 100000
    return [
        (["simulate", str(tmp / "mass.json")], "link_mass_kg: "),
        (["simulate", str(tmp / "len.json")], "link_length_m: "),
        (["simulate", g, "--medium", f"granular:{tmp / 'denormal.csv'}"], "f_parallel: its largest value 1e-320 is below 1e-306"),
        (["simulate", g, "--medium", f"granular:{tmp / 'close.csv'}"], "attack_angle_deg: must increase by at least"),
        (["simulate", g, "--save", str(tmp / "loop.json")], "--save: "),
        (["simulate", g, "--save", str(tmp / "dangling.json")], "whose folder does not exist"),
        (["simulate", str(tmp / "long.json")], "segments: 10000000 cycles in all; at most 10000"),  # 38 GiB, MemoryError
        (["simulate", g, "--medium", f"coulomb:{long_}"], "medium: 'coulomb' takes no ':' argument"),  # a 100 kB line
        (["simulate", g, "--medium", f"granular:{long_}"], "medium: granular preset 'xxx"),
    ]


def test_what_a_review_found_past_the_checks_is_one_line(tmp_path, capsys):
    for argv, needle in _review_cases(tmp_path):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and len(err) < 400 and needle in err, (argv[:3], err[:300])
        assert err.startswith("omegaturn: error: ")
    assert not (tmp_path / "no").exists()  # a link's missing folder is not made


@pytest.mark.parametrize("flags, needle", [(["--control-hz", "1e-320"], "inf time steps per control tick"),
                                           (["--timestep-s", "1e-300"], "time steps per control tick; at most")])
def test_mujoco_time_scales_that_overflowed_are_one_line(capsys, examples_dir, flags, needle):
    """round(inf) raised OverflowError; 1e-300 s handed mj_step a 300-digit count (TypeError)."""
    pytest.importorskip("mujoco")
    assert main(["mujoco", str(examples_dir / "omega_turn.json"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


def test_an_mjcf_body_far_away_is_one_line_without_numpy_warnings(tmp_path, capsys):
    """pos="-1e300 0 0" printed numpy's overflow RuntimeWarnings (5 lines) before the error line."""
    pytest.importorskip("mujoco")
    import re
    assert main(["robot", "show", "uniform-9x14", "--save", str(tmp_path / "u.xml")]) == 0
    text = (tmp_path / "u.xml").read_text()
    far = re.sub(r'(<body[^>]*pos=")[^"]*(")', r"\g<1>-1e300 0 0\g<2>", text, count=2)
    (tmp_path / "far.xml").write_text(far)
    capsys.readouterr()
    assert main(["robot", "show", str(tmp_path / "far.xml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lies 2e+300 m from the origin" in err, err


def _second_review_cases(tmp):
    ex = Path(__file__).resolve().parent.parent / "examples"
    g = str(ex / "omega_turn.json")
    sched = tmp / "turn.json"
    assert main(["turn", "--angle", "90", "--gait", g, "-o", str(sched)]) == 0
    return [  # (argv, needle, needs MuJoCo)
        (["heightmap", "--grid", "16", "-o", str(tmp / "hm.png"), "--save", str(tmp / "hm.png")],
         "--save: ", False),  # an npz archive replaced the figure
        (["simulate", g, "--save", str(tmp / "y.png")], "must end with .json or .npz", False),  # JSON under .png
        (["sweep", "--quick", "-o", str(tmp / "sw"), "--scheduler=tls://1.2.3.4:1"], "tls:// needs", False),
        (["peg-map", "--quick", "-o", str(tmp / "pm"), "--scheduler=ucx://127.0.0.1:1"], "ucx:// needs", False),
        (["export", str(sched), "--cycles", "5", "-o", str(tmp / "e.csv")], "--cycles: not with a schedule file", False),
        (["mujoco", str(sched), "--cycles", "7"], "--cycles: not with a schedule file", True),
        (["mujoco", g, "--gains", "1,2,3"], "--gains: only with --compliant", True),
        (["mujoco", g, "--torque-reference", "raw"], "--torque-reference: only with --compliant", True),
        (["mujoco", g, "-o", ""], "--output: ", True),
        (["mujoco", g, "--frames", ""], "--frames: ", True),
        (["mujoco", g, "-o", str(tmp / "m.json"), "--frames", str(tmp / "f.png"), "--animate", str(tmp / "a.mp4")],
         "--animate: writing .mp4 needs ffmpeg", True),  # after the trial, its other outputs written
    ]


def test_what_a_second_review_found_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    """Review of the other commands (2026-12-25): flags ignored, outputs checked after the physics
    or not at all, a 60-line traceback. Each now refused in one line, before any work."""
    import shutil as shutil_mod
    has_mujoco = True
    try:
        import mujoco  # noqa: F401
    except ImportError:
        has_mujoco = False
    cases = _second_review_cases(tmp_path)
    capsys.readouterr()
    real_which = shutil_mod.which
    monkeypatch.setattr(shutil_mod, "which", lambda name, *a, **k: None if name == "ffmpeg" else real_which(name, *a, **k))
    before = sorted(p.name for p in tmp_path.iterdir())
    for argv, needle, sim in cases:
        if sim and not has_mujoco:
            continue
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and needle in err, (argv[:2], err[:300])
        assert sorted(p.name for p in tmp_path.iterdir()) == before, argv  # nothing written, no folder left


def test_the_explorers_joint_commands_keep_the_joint_limit():
    """The explorer's CSV download exported a serpenoid of 120 deg against theta_max 90 (the CLI
    export refuses it): both go through omegaturn.export.check_joint_limits."""
    from omegaturn._validate import InputError
    from omegaturn.explore.state import ExplorerState
    state = ExplorerState()
    state.load_text(json.dumps({"template": "serpenoid", "joints": 8, "k": 1.5, "A_deg": 120.0, "kappa_deg": 0.0,
                                "theta_max_deg": 90.0}), name="g.json")
    with pytest.raises(InputError, match="refusing to export commands beyond the joint limit"):
        state.joint_commands_csv()
    state.load_text(json.dumps({"template": "serpenoid", "joints": 8, "k": 1.5, "A_deg": 60.0, "kappa_deg": 0.0,
                                "theta_max_deg": 90.0}), name="g.json")
    assert state.joint_commands_csv().count("\n") > 100


def test_what_the_last_review_found(tmp_path, capsys, examples_dir):
    """A sixth review (2026-12-25): a ZeroDivisionError for a 1e-170 m body (its length squared
    underflowed; links now >= 1e-150 m), under-resolved schedules printed or planned silently,
    messages that named the wrong field or contradicted themselves."""
    g, fwd = str(examples_dir / "omega_turn.json"), str(examples_dir / "serpenoid.json")

    def run(argv):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
        return code, capsys.readouterr()

    code, cap = run(["turn", "--angle", "90", "--gait", g, "--link-length-m", "1e-170", "--link-width-m", "1e-171",
                     "-o", str(tmp_path / "tn" / "x.json")])
    assert code == 2 and cap.err.count("\n") == 1 and "link_length_m: " in cap.err and "[1e-150, 10]" in cap.err
    code, cap = run(["turn", "--angle", "1e-9", "--gait", g, "-o", str(tmp_path / "t.json")])
    assert code == 2 and cap.err.startswith("omegaturn: error: argument --angle: 1e-09 needs no turn")
    code, cap = run(["turn", "--angle", "135", "--gait", g, "--forward", fwd, "--blend-cycles", "1e-9",
                     "-o", str(tmp_path / "tb.json")])
    assert code == 3 and cap.err.count("\n") == 1 and "under-resolved" in cap.err  # planned +135.000 silently
    code, cap = run(["turn", "--angle", "135", "--gait", g, "--forward", fwd, "-o", str(tmp_path / "s.json")])
    d = json.loads((tmp_path / "s.json").read_text())
    for seg in d["segments"]:
        if "blend_cycles" in seg:
            seg["blend_cycles"] = 1e-9
    (tmp_path / "b.json").write_text(json.dumps(d))
    code, cap = run(["simulate", str(tmp_path / "b.json")])
    assert code == 0 and cap.err.startswith("omegaturn: warning: converged but under-resolved: a joint moves")
    code, cap = run(["optimize", "--link-length-m", "1e-5", "--link-width-m", "1e-6", "-o", str(tmp_path / "o.json")])
    assert code == 2 and cap.err.startswith("omegaturn: error: link_length_m: 1e-05 m links leave")
    code, cap = run(["export", g, "--period-s", "1", "--rate-hz", "7.9999999", "-o", str(tmp_path / "x.csv")])
    assert code == 2 and "7.9999999 samples per gait cycle" in cap.err  # it read "8 ...; at least 8"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json", "s.json"]
