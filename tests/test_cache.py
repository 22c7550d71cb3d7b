"""Caches that cannot lie, and output folders that are never overwritten (issue 10).

The optimizations are replaced by a fixed gait per task (the example omega turn, genuinely
simulated), so that a cached number can be edited and the report checked for it in seconds.
"""

import hashlib
import json
import math
import shutil
import sys
import warnings
from dataclasses import asdict

import pytest

from omegaturn import Offset, TwoWave
from omegaturn.cli import main
from omegaturn.io import gait_from_dict
from omegaturn.quasistatic import simulate
from omegaturn.report import write_report
from omegaturn.studies import tasks as tasks_mod
from omegaturn.studies.reproduce import reproduce

GAIT = TwoWave.example().to_file_dict()


def task_gait(task) -> dict:
    """A fixed gait of the task's family, joints and spatial frequencies, well inside its joint
    limit (a reused row must hold a gait that fits its task and is feasible: tasks.verify_row)."""
    if task.family == "offset":
        return Offset(task.n_joints, k=task.k_f, A=0.3 * math.radians(task.theta_max_deg),
                      kappa=0.2 * math.radians(task.theta_max_deg)).to_file_dict()
    d = dict(GAIT, joints=task.n_joints, k_f=task.k_f, k_o=task.k_o)
    scale = 0.4 * task.theta_max_deg / 90.0  # the example (88.6 deg at k_o = 1) shrunk: every k_o fits
    return dict(d, a_f_deg=d["a_f_deg"] * scale, A_o_deg=d["A_o_deg"] * scale)


def real_row(task):
    """What run_task returns, for a fixed gait instead of an optimized one (real simulation and
    margins: tasks.row_numbers, as run_task)."""
    gait, robot = gait_from_dict(task_gait(task), robot=task.robot)
    return {"task": asdict(task), "key": task.key(), "feasible": True, "optimizer_converged": True,
            "message": "fixed gait", **tasks_mod.row_numbers(task, gait, robot), "gait": gait.to_file_dict(),
            "seconds": 0.0}


@pytest.fixture
def fixed_gaits(monkeypatch):
    monkeypatch.setattr(tasks_mod, "run_task", real_row)


def _run(cache, warned=None):
    return reproduce(quick=True, workers=1, cache=cache, mujoco=False, granular=False,
                     warn=None if warned is None else warned.append)


@pytest.fixture(scope="module")
def _first_run_once(tmp_path_factory):
    # The compiled link kernel from the start: a process that has not loaded numba solves its first
    # 4096 time steps on the kernel's numpy twin (quasistatic.balance.NUMPY_LINKS_BUDGET), whose
    # answers differ from the compiled kernel's in the last bits (6e-13 deg here), and the tests
    # below compare a recomputed row with this run's exactly. Loading numba here makes both runs
    # use the same kernel whatever ran before in this process (the test alone failed without it).
    import omegaturn.quasistatic._coulomb_links  # noqa: F401  (imports numba)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tasks_mod, "run_task", real_row)
        cache = tmp_path_factory.mktemp("first_run") / "cache"
        return cache, _run(cache)


@pytest.fixture
def first_run(_first_run_once, tmp_path, fixed_gaits):
    """(cache, result) of a fresh ``_run`` into an empty cache, computed once per module: each test
    gets its own copy of the cache folder (content-addressed files, nothing depends on the folder's
    path) to damage, and the result that run returned."""
    src, res = _first_run_once
    cache = tmp_path / "cache"
    shutil.copytree(src, cache)
    return cache, res


def _entries(cache):
    return sorted(p for p in cache.iterdir() if p.name.startswith("turn-task"))


def _is_omega90(t):
    return (t["family"], t["k_o"], t["theta_max_deg"], t["n_joints"], t["k_f"]) == ("two-wave", 1.0, 90.0, 8, 1.5)


def _omega90(res):
    return next(r for r in res.rows if r.id == "amplitude/theta_max=90/omega").simulated_deg


@pytest.mark.slow(reason="runs reproduce end to end twice")
def test_an_edited_cached_number_is_not_published(tmp_path, first_run):
    cache, first = first_run
    truth = _omega90(first)
    edited = 0
    for f in _entries(cache):
        e = json.loads(f.read_text())
        r = e["result"]
        if _is_omega90(r["task"]):
            r["rotation_deg"] = r["abs_rotation_deg"] = 150.0  # digest left as it was
            f.write_text(json.dumps(e))
            edited += 1
    assert edited == 1  # one condition, one entry (shared by two studies)
    warned = []
    res = _run(cache, warned)
    assert _omega90(res) == pytest.approx(truth, abs=1e-9) and truth != 150.0
    assert len(warned) == 1 and "digest" in warned[0] and "\n" not in warned[0]
    write_report(res, tmp_path / "report")
    assert "150.0" not in (tmp_path / "report" / "results.json").read_text()
    assert res.warnings == tuple(warned)


@pytest.mark.parametrize("field, value, needle", [
    (("displacement_bl",), 9.99, "says displacement_bl 9.99"),
    (("margins", "self_collision_clearance_m"), 5.0, "says margins.self_collision_clearance_m 5.0"),
    (("margins", "joint_limit_margin_deg"), 77.0, "says margins.joint_limit_margin_deg 77.0"),
    (("max_abs_joint_deg",), 12.0, "says max_abs_joint_deg 12.0"),
])
def test_a_consistent_lie_in_any_number_of_a_row_is_caught(first_run, field, value, needle):
    # Every number of a reused row is its gait's (simulated again, its margins checked again), not
    # only the rotation: each edited with its digest written again was published before.
    cache, first = first_run
    for f in _entries(cache):
        e = json.loads(f.read_text())
        r = e["result"]
        if _is_omega90(r["task"]):
            truth = (r[field[0]] if len(field) == 1 else r[field[0]][field[1]])
            (r if len(field) == 1 else r[field[0]])[field[-1]] = value
            e["digest"] = hashlib.sha256(json.dumps(r, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
            f.write_text(json.dumps(e))
    warned = []
    _run(cache, warned)
    assert len(warned) == 1 and needle in warned[0], warned
    # the recomputed row replaced the entry (the report is built from the rows)
    fixed = next(json.loads(f.read_text())["result"] for f in _entries(cache)
                 if _is_omega90(json.loads(f.read_text())["result"]["task"]))
    assert (fixed[field[0]] if len(field) == 1 else fixed[field[0]][field[1]]) == pytest.approx(truth, abs=1e-9)


def test_a_consistent_lie_is_caught_by_simulating_the_gait_again(first_run):
    cache, first = first_run
    truth = _omega90(first)
    for f in _entries(cache):
        e = json.loads(f.read_text())
        r = e["result"]
        if _is_omega90(r["task"]):
            r["rotation_deg"] = r["abs_rotation_deg"] = 150.0
            e["digest"] = hashlib.sha256(json.dumps(r, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
            f.write_text(json.dumps(e))
    warned = []
    res = _run(cache, warned)
    assert _omega90(res) == pytest.approx(truth, abs=1e-9)
    assert len(warned) == 1 and "says +150 deg but its gait simulates to" in warned[0]


def _rewrite(cache, match, edit):
    """Edit the row of every entry whose task ``match``es, its digest written again (a consistent lie)."""
    n = 0
    for f in _entries(cache):
        e = json.loads(f.read_text())
        if match(e["result"]["task"]):
            edit(e["result"])
            e["digest"] = hashlib.sha256(json.dumps(e["result"], sort_keys=True,
                                                    separators=(",", ":")).encode()).hexdigest()
            f.write_text(json.dumps(e))
            n += 1
    return n


def _is_omega(th):
    return lambda t: (t["family"], t["k_o"], t["theta_max_deg"], t["n_joints"], t["k_f"]) == ("two-wave", 1.0, th, 8, 1.5)


def test_another_conditions_gait_with_its_own_numbers_is_caught(first_run):
    """Review 2026-12-25: the theta_max = 90 deg gait put into the 60 deg row, with the numbers it
    simulates to, agreed with itself and was published (91.9 deg for 60 deg). Now a reused row's
    gait must be feasible for its task (the fine check's margins) and of its family and condition."""
    cache, first = first_run
    g90 = next(json.loads(f.read_text())["result"] for f in _entries(cache)
               if _is_omega(90.0)(json.loads(f.read_text())["result"]["task"]))
    truth = next(r for r in first.rows if r.id == "amplitude/theta_max=60/omega").simulated_deg

    def swap(r):  # the example omega turn: feasible at 90 deg (88.6 deg at most), not at 60
        task = tasks_mod.TurnTask(**r["task"])
        gait, robot = gait_from_dict(GAIT, robot=task.robot)
        r.update(tasks_mod.row_numbers(task, gait, robot), gait=GAIT)

    assert _rewrite(cache, _is_omega(60.0), swap) == 1
    warned = []
    res = _run(cache, warned)
    assert next(r for r in res.rows if r.id == "amplitude/theta_max=60/omega").simulated_deg == pytest.approx(truth)
    assert len(warned) == 1 and "beyond the joint limit" in warned[0], warned
    # a gait of another k_o (feasible there) in the k_o = 1 row
    cache2 = cache.parent / "cache2"
    shutil.copytree(first_run[0], cache2, dirs_exist_ok=True)
    other = tasks_mod.TurnTask(**dict(g90["task"], k_o=0.5))
    odd = json.loads(json.dumps(real_row(other)))

    def swap_k(r):
        task = tasks_mod.TurnTask(**r["task"])
        gait, robot = gait_from_dict(odd["gait"], robot=task.robot)
        r.update(tasks_mod.row_numbers(task, gait, robot), gait=odd["gait"])

    _rewrite(cache2, _is_omega(90.0), swap_k)
    warned.clear()
    _run(cache2, warned)
    assert len(warned) == 1 and "another condition" in warned[0], warned


@pytest.mark.parametrize("edit", ["erase", "infeasible"])
def test_an_erased_number_is_computed_again(first_run, edit):
    """Review 2026-12-25: a row's rotation set to null (its digest written again) was reused as "no
    feasible gait" and the range claim read "not checked". A row without a number cannot be vouched
    for: it is computed again, without a warning; a number beside "infeasible" is refused."""
    cache, first = first_run

    def erase(r):
        if edit == "erase":
            r.update(rotation_deg=None, abs_rotation_deg=None, gait=None, feasible=False)
        else:
            r["feasible"] = False

    assert _rewrite(cache, _is_omega(60.0), erase) == 1
    warned = []
    res = _run(cache, warned)
    assert [r.to_dict() for r in res.rows] == [r.to_dict() for r in first.rows]
    assert warned == ([] if edit == "erase" else [w for w in warned if "says its gait is infeasible" in w]) and \
        len(warned) == (0 if edit == "erase" else 1)


@pytest.mark.parametrize("garbage", ["{not json", "", "[]", '{"key": 1}'])
def test_garbage_entries_are_recomputed(first_run, garbage):
    cache, first = first_run
    files = _entries(cache)
    for f in files:
        f.write_text(garbage)
    warned = []
    again = _run(cache, warned)
    assert [r.to_dict() for r in again.rows] == [r.to_dict() for r in first.rows]
    assert len(warned) == len(files) and all("recomputed" in w for w in warned)


def test_a_malformed_row_with_a_valid_digest_is_recomputed(first_run):
    """The KeyError of issue 10: an entry whose row lacks its fields."""
    cache, first = first_run
    f = _entries(cache)[0]
    e = json.loads(f.read_text())
    e["result"] = {"abs_rotation_deg": 1.0}
    e["digest"] = hashlib.sha256(json.dumps(e["result"], sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    f.write_text(json.dumps(e))
    warned = []
    again = _run(cache, warned)
    assert [r.to_dict() for r in again.rows] == [r.to_dict() for r in first.rows]
    assert len(warned) == 1 and "malformed" in warned[0]


def test_without_mujoco_the_engine_rows_are_empty_with_a_reason(tmp_path, fixed_gaits, monkeypatch):
    """No silent quasi-static value in hard_ground/omega when MuJoCo cannot be imported."""
    for name in ("mujoco", "omegaturn.sim", "omegaturn.studies.compliance", "omegaturn.studies.compliance_map",
                 "omegaturn.studies.mujoco_agreement"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails with ImportError
    res = reproduce(quick=True, workers=1, cache=tmp_path / "cache", mujoco=True, granular=False)
    by = {r.id: r for r in res.rows}
    assert by["amplitude/theta_max=90/omega"].simulated_deg is not None
    for rid in ("hard_ground/omega", "rock_pile/omega", "compliant/pegboard/gain"):
        assert by[rid].simulated_deg is None, rid
        assert "MuJoCo" in by[rid].reason and "unavailable" in by[rid].reason, by[rid].reason


def _reproduce_cli(out, capsys):
    rc = main(["reproduce", "-o", str(out), "--quick", "--workers", "1", "--no-mujoco", "--no-granular",
               "--no-progress"])
    return rc, capsys.readouterr()


@pytest.mark.slow(reason="runs reproduce end to end")
def test_reproduce_never_overwrites_a_file_it_did_not_write(tmp_path, fixed_gaits, capsys):
    out = tmp_path / "report"
    out.mkdir()
    (out / "README.md").write_text("my notes\n")
    rc, cap = _reproduce_cli(out, capsys)
    assert rc == 2 and cap.err.count("\n") == 1 and "README.md" in cap.err and "not written by omegaturn" in cap.err
    assert (out / "README.md").read_text() == "my notes\n"
    assert sorted(p.name for p in out.iterdir()) == ["README.md"]  # refused before any work

    (out / "README.md").unlink()
    rc, cap = _reproduce_cli(out, capsys)
    assert rc == 0 and "quick mode" in cap.out
    manifest = json.loads((out / ".omegaturn-manifest.json").read_text())
    assert {"README.md", "index.html", "results.json"} <= set(manifest["files"])
    rc, _ = _reproduce_cli(out, capsys)  # its own files: replaced
    assert rc == 0
    (out / "index.html").write_text("edited by hand")
    rc, cap = _reproduce_cli(out, capsys)  # changed since: no longer its file
    assert rc == 2 and "index.html" in cap.err
    assert (out / "index.html").read_text() == "edited by hand"


#: The smallest runs of the physics-engine commands that write fixed names into -o DIR.
_ENGINE_DIR_COMMANDS = {
    "compliance-study": (["--spacings-bl", "0.3", "--trials", "1", "--rock-trials", "1", "--cycles", "1"],
                         "compliance_study.json"),
    "compliance-map": (["--maps", "friction", "--peg-friction", "0.5", "--trials", "1", "--cycles", "1"],
                       "compliance_map.json"),
}


@pytest.mark.slow(reason="runs the MuJoCo studies end to end")
@pytest.mark.parametrize("command", sorted(_ENGINE_DIR_COMMANDS))
def test_engine_commands_never_overwrite_a_file_they_did_not_write(tmp_path, capsys, command):
    pytest.importorskip("mujoco")
    flags, result = _ENGINE_DIR_COMMANDS[command]
    out = tmp_path / "out"
    out.mkdir()
    (out / result).write_text("my own notes\n")

    def cli():
        rc = main([command, "-o", str(out), "--no-figures", "--no-progress", "--workers", "1"] + flags)
        return rc, capsys.readouterr()

    rc, cap = cli()
    assert rc == 2 and cap.err.count("\n") == 1 and result in cap.err and "not written by omegaturn" in cap.err
    assert (out / result).read_text() == "my own notes\n"
    assert sorted(p.name for p in out.iterdir()) == [result]  # refused before any trial ran
    (out / result).unlink()
    assert cli()[0] == 0
    assert set(json.loads((out / ".omegaturn-manifest.json").read_text())["files"]) == {result}
    assert cli()[0] == 0  # its own file, unchanged since: replaced
    manifest = out / ".omegaturn-manifest.json"
    manifest.write_text("my own notes\n")  # a file of the manifest's name that is not one
    rc, cap = cli()
    assert rc == 2 and ".omegaturn-manifest.json" in cap.err and manifest.read_text() == "my own notes\n"


def test_output_that_is_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    for cmd in (["reproduce", "-o", str(f)], ["sweep", "--output", str(f)], ["sweep", "--out", str(f / "sub")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.startswith("omegaturn: error: output:") and err.count("\n") == 1


def test_old_flag_spellings_are_hidden_aliases(capsys):
    from omegaturn.cli import build_parser
    p = build_parser()
    a = p.parse_args(["sweep", "--theta-max", "80", "--link-length", "0.1", "--out", "x", "--seed", "3"])
    b = p.parse_args(["sweep", "--theta-max-deg", "80", "--link-length-m", "0.1", "-o", "x", "--seed", "3"])
    assert vars(a) == vars(b) and a.theta_max_deg == 80.0 and a.seed == 3
    assert p.parse_args(["reproduce", "--out", "y"]).output == "y"
    with pytest.raises(SystemExit) as e:
        p.parse_args(["reproduce", "--seed", "1.5"])
    assert e.value.code == 2
    capsys.readouterr()


@pytest.mark.parametrize("command", ["sweep", "reproduce"])
def test_every_flag_has_help_text(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    lines = capsys.readouterr().out.splitlines()
    opts = lines[next(i for i, x in enumerate(lines) if x.startswith("options:")) + 1:]
    flags = [(i, x) for i, x in enumerate(opts) if x.startswith("  -")]
    assert len(flags) >= 10
    for i, x in flags:
        spec_and_help = x.strip().split("  ", 1)
        has_help = len(spec_and_help) == 2 and spec_and_help[1].strip() or (
            i + 1 < len(opts) and opts[i + 1].startswith(" " * 20))
        assert has_help, x
    text = "\n".join(lines)
    for old in ("--out ", "--theta-max ", "--link-length ", "--link-width "):
        assert old not in text  # hidden aliases


def test_bad_worker_count_is_refused_before_anything_is_written(tmp_path, capsys):
    for cmd in ("reproduce", "sweep"):
        out = tmp_path / cmd
        with pytest.raises(SystemExit) as stop:  # refused by the parser
            main([cmd, "-o", str(out), "--workers", "0"])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert err == "omegaturn: error: argument --workers: 0 is out of range; allowed range [1, 1024]\n"
        assert not out.exists()


def _garble(cache, prefix):
    files = sorted(p for p in cache.iterdir() if p.name.startswith(prefix))
    for f in files:
        f.write_text("{garbage")
    return files


def test_engine_study_entries_that_are_garbage_are_recomputed(tmp_path, monkeypatch):
    """The JSONDecodeError of issue 10 (compliance cache): recomputed, one line each. The MuJoCo
    trial is replaced by fixed metrics (the cache plumbing is under test, not the engine)."""
    pytest.importorskip("mujoco")
    from omegaturn.control import AdmittanceSettings
    from omegaturn.studies import compliance

    def fake_trial(job):
        return {"rotation_deg_per_cycle": 10.0 + job[7] % 7, "stuck": False, "obstacle_contact_fraction": 0.0,
                "torque_saturation_fraction": 0.0, "max_amplitude_deviation_deg": [0.0]}

    monkeypatch.setattr(compliance, "_study_job", fake_trial)
    kw = dict(spacings_bl=(0.4,), trials=2, cycles=1, rock_trials=1, workers=1, cache=tmp_path,
              control=AdmittanceSettings(torque_reference="raw"))
    first = compliance.compliance_study(**kw)
    files = _garble(tmp_path, "compliance-trial")
    assert len(files) == 2 * 2 + 2 * 5  # peg board: 2 modes x 2 trials; terrain: 2 grounds x 5 runs
    warned = []
    again = compliance.compliance_study(warn=warned.append, **kw)
    assert again.data["pegboard"] == first.data["pegboard"] and again.data["terrain"] == first.data["terrain"]
    assert len(warned) == len(files) and all("not valid JSON" in w for w in warned)


def test_mujoco_agreement_entries_are_checked_against_the_quasistatic_model(tmp_path, monkeypatch):
    pytest.importorskip("mujoco")
    from omegaturn.studies import mujoco_agreement as ma

    def fake_one(name, gait, robot, period_s, cycles, model, settings_kw):
        qs = simulate(gait, robot).rotation_deg_per_cycle
        mj = 0.9 * qs
        return {"gait": name, "quasistatic_deg": qs, "mujoco_deg": mj, "relative_difference": (mj - qs) / abs(qs),
                "within_tolerance": True, "period_s": period_s, "cycles": cycles}

    monkeypatch.setattr(ma, "_one", fake_one)
    first = ma.mujoco_agreement(quick=True, workers=1, cache=tmp_path)
    (f,) = [p for p in tmp_path.iterdir() if json.loads(p.read_text())["result"]["gait"] == "omega"]
    e = json.loads(f.read_text())
    e["result"]["quasistatic_deg"] = 150.0
    e["digest"] = hashlib.sha256(json.dumps(e["result"], sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    f.write_text(json.dumps(e))
    warned = []
    again = ma.mujoco_agreement(quick=True, workers=1, cache=tmp_path, warn=warned.append)
    assert [r["quasistatic_deg"] for r in again.rows] == [r["quasistatic_deg"] for r in first.rows]
    assert len(warned) == 1 and "150" in warned[0]
    _garble(tmp_path, "mujoco-agreement")
    warned.clear()
    assert ma.mujoco_agreement(quick=True, workers=1, cache=tmp_path, warn=warned.append).rows == first.rows
    assert len(warned) == 3


def test_engine_commands_say_a_damaged_trial_entry_in_one_warning_line(tmp_path, capsys):
    """compliance-map (and compliance-study, atlas --mujoco-seeds) passed no warn= to the job runner:
    a damaged trial entry was recomputed with a two-line Python CacheWarning, not the one
    ``omegaturn: warning:`` line of the other commands."""
    pytest.importorskip("mujoco")
    from omegaturn.cli import main
    argv = ["compliance-map", "-o", str(tmp_path / "m"), "--quick", "--maps", "friction", "--trials", "1",
            "--peg-friction", "0.2", "--no-progress", "--no-figures", "--workers", "1"]
    assert main(argv) == 0
    first = json.loads((tmp_path / "m" / "compliance_map.json").read_text())["maps"]
    entry = sorted((tmp_path / "m" / "cache").glob("*.json"))[0]
    entry.write_text("garbage")
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a Python warning would fail here
        assert main(argv) == 0
    err = capsys.readouterr().err
    assert err == f"omegaturn: warning: cache entry '{entry.name}' not valid JSON: recomputed\n", err
    assert json.loads((tmp_path / "m" / "compliance_map.json").read_text())["maps"] == first


def _doubled(x):
    return 2 * x


@pytest.mark.parametrize("holder", ["link", "folder"])
def test_an_entry_name_held_by_a_link_or_a_folder_is_left_alone(tmp_path, holder):
    # A symbolic link at an entry's name was written through (the user's file it points to
    # replaced by the entry); a folder there made every run fail after its work, with exit 2.
    from omegaturn._jobs import Cache, run_jobs
    cache = Cache(tmp_path / "c")
    assert run_jobs(_doubled, [21], workers=1, cache=cache, kind="t") == [42]
    (entry,) = (tmp_path / "c").iterdir()
    entry.unlink()
    user = tmp_path / "notes.txt"
    user.write_text("my notes")
    entry.symlink_to(user) if holder == "link" else entry.mkdir()
    warned = []
    assert run_jobs(_doubled, [21], workers=1, cache=cache, kind="t", warn=warned.append) == [42]
    assert user.read_text() == "my notes"
    assert entry.is_symlink() if holder == "link" else (entry.is_dir() and not any(entry.iterdir()))
    what = "a symbolic link" if holder == "link" else "a folder"
    assert warned == [f"cache entry {entry.name!r} is {what}, not written by this cache (left alone, the result "
                      f"not stored): recomputed"], warned
