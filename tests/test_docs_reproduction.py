"""The results on docs/reproduction.md are generated from a committed results.json, not typed.

``tools/reproduction_table.py`` renders the section between the page's marker comments from
``docs/_data/reproduce_results.json`` (the trimmed ``results.json`` of an ``omegaturn reproduce``
run). Here: the page holds exactly what the script renders from the committed file, and the
rendering itself says what the rows say (values, missing values, claims, disagreements).
"""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "_data" / "reproduce_results.json"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("reproduction_table", ROOT / "tools" / "reproduction_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _results(**over):
    rows = [
        {"id": "a/omega", "paper_mean_deg": 108.0, "paper_std_deg": 2.1, "simulated_deg": 91.84,
         "model": "quasi-static", "disagreement": "simulated 91.8 deg is 16.2 deg lower"},
        {"id": "b/gain", "paper_mean_deg": None, "paper_std_deg": None, "simulated_deg": 52.14,
         "simulated_ratio": 0.954, "paper_ratio": 1.3, "model": "MuJoCo"},
        {"id": "c/rock", "paper_mean_deg": 100.1, "paper_std_deg": 6.4, "simulated_deg": 77.5,
         "simulated_std_deg": 3.26, "model": "MuJoCo"},
        {"id": "d/missing", "paper_mean_deg": 4.8, "paper_std_deg": 2.1, "simulated_deg": None,
         "model": None, "reason": "physics-engine studies skipped (--no-mujoco)"},
    ]
    r = {"mode": "full mode", "config": {"quick": False, "method": "direct", "seed": 0, "mode": "full mode"},
         "rows": rows, "claims": [{"claim": "omega wins", "holds": True, "numbers": {"x": 1}},
                                  {"claim": "granular gap", "holds": False, "numbers": {}},
                                  {"claim": "unknown", "holds": None, "numbers": {}}],
         "notes": {}, "timings_s": {"total": 449.4}, "studies": {"big": list(range(100))}}
    r.update(over)
    return r


def test_the_pages_are_what_the_script_renders_from_the_committed_results(tool):
    data = json.loads(DATA.read_text(encoding="utf-8"))
    assert tool.trim(data) == data, "the committed file is not in the script's trimmed form"
    todo = tool.pages(data)
    assert sorted(p.name for p in todo) == ["README.md", "reproduction.md"]
    for path, (now, rendered) in todo.items():
        assert now == rendered, f"{path.name} is out of date: run python tools/reproduction_table.py"
        assert tool.command(data["config"], data.get("notes")) in now
    page = tool.DOC.read_text(encoding="utf-8")
    for r in data["rows"]:  # every row of the file is on the page, with its value
        assert f"| `{r['id']}` | " in page
        if r.get("simulated_deg") is not None:
            assert f"| {r['simulated_deg']:.1f}" in page


def test_the_readme_headline_rows_come_from_the_run(tool):
    text = tool.render_headline(tool.trim(_results(rows=[
        {"id": "amplitude/theta_max=60/omega", "paper_mean_deg": 20.0, "simulated_deg": 31.51},
        {"id": "amplitude/theta_max=75/omega", "paper_mean_deg": 64.2, "simulated_deg": 50.87},
        {"id": "amplitude/theta_max=90/omega", "paper_mean_deg": 108.0, "simulated_deg": None},
        {"id": "compliant/pegboard/gain", "paper_mean_deg": None, "simulated_deg": 52.1,
         "simulated_ratio": 0.954, "paper_ratio": 1.3}])))
    assert "| optimized omega turn, N = 8, theta_max 60 / 75 / 90 deg | 31.5 / 50.9 / — | 20.0 / 64.2 / 108.0 |" in text
    assert "turning over open loop | ratio 0.95 | ratio about 1.3 |" in text
    assert "| omega turn in MuJoCo, flat ground | — | — |" in text  # a row the run lacks
    assert text.startswith("From `omegaturn reproduce -o report` (full mode;")


def test_rows_render_with_their_values_and_reasons(tool):
    text = tool.render(tool.trim(_results()))
    table = [line for line in text.splitlines() if line.startswith("| `")]
    assert [line.split(" | ")[0] for line in table] == ["| `a/omega`", "| `b/gain`", "| `c/rock`", "| `d/missing`"]
    assert "| 108.0 ± 2.1 | 91.8 | quasi-static |" in table[0]
    assert "ratio 1.3 | 52.1 (ratio compliant / open loop 0.95) | MuJoCo |" in table[1]
    assert "| 100.1 ± 6.4 | 77.5 ± 3.3 | MuJoCo |" in table[2]
    assert "| 4.8 ± 2.1 | — |  | physics-engine studies skipped (--no-mujoco) |" in table[3]
    assert "3 of 4 paper rows simulated" in text
    assert "- holds: omega wins" in text and "- does not hold: granular gap" in text
    assert "- not checked: unknown" in text
    assert "- `a/omega`: simulated 91.8 deg is 16.2 deg lower" in text
    assert "449 s of wall time" in text and "`omegaturn reproduce -o report` (full mode)" in text
    assert "quick-mode numbers" not in text


def test_the_library_versions_of_the_run_are_named(tool):
    libs = {"python": "3.11.2", "numpy": "2.4.6", "mujoco": "4.2.0", "numba": None}
    text = tool.render(tool.trim(_results(config={"quick": False, "mode": "full mode", "libraries": libs})))
    assert "Computed with python 3.11.2, numpy 2.4.6, mujoco 4.2.0." in text.splitlines()[0]
    assert "Computed with" not in tool.render(tool.trim(_results()))  # an old results file: nothing claimed


def test_quick_and_non_default_runs_say_so(tool):
    r = _results(mode="quick mode", config={"quick": True, "method": "height", "seed": 3, "mode": "quick mode"},
                 notes={"mujoco": "physics-engine studies skipped (--no-mujoco)"})
    text = tool.render(tool.trim(r))
    assert "`omegaturn reproduce --quick --method height --seed 3 --no-mujoco -o report` (quick mode)" in text
    assert "quick-mode numbers" in text


def test_trim_keeps_only_what_the_page_shows(tool):
    t = tool.trim(_results())
    assert "studies" not in t and "numbers" not in t["claims"][0]
    assert t["rows"][1]["simulated_ratio"] == 0.954
    with pytest.raises(ValueError, match="rows"):
        tool.trim({"mode": "full mode", "config": {}, "claims": []})


def test_update_replaces_only_the_marked_section(tool):
    page = f"before\n{tool.START}\nold table\n{tool.END}\nafter\n"
    assert tool.update(page, "new") == f"before\n{tool.START}\nnew\n{tool.END}\nafter\n"
    for broken in ("no markers", f"{tool.END}\n{tool.START}", f"{tool.START}{tool.START}{tool.END}"):
        with pytest.raises(ValueError, match="exactly one"):
            tool.update(broken, "new")


def test_check_mode_reports_a_stale_page(tool, tmp_path, monkeypatch):
    doc = tmp_path / "reproduction.md"
    data = tmp_path / "reproduce_results.json"
    data.write_text(json.dumps(tool.trim(_results())), encoding="utf-8")
    doc.write_text(f"# page\n{tool.START}\nstale\n{tool.END}\n", encoding="utf-8")
    readme = tmp_path / "README.md"
    readme.write_text(f"# readme\n{tool.HEADLINE_START}\n{tool.HEADLINE_END}\n", encoding="utf-8")
    monkeypatch.setattr(tool, "README", readme)
    monkeypatch.setattr(tool, "DOC", doc)
    monkeypatch.setattr(tool, "DATA", data)
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    assert tool.main(["--check"]) == 1
    assert "stale" in doc.read_text(encoding="utf-8")  # --check writes nothing
    assert tool.main([]) == 0
    assert tool.main(["--check"]) == 0
    assert "| `a/omega` | 108.0 ± 2.1 | 91.8 |" in doc.read_text(encoding="utf-8")
    assert "| omega turn in MuJoCo, flat ground | — | — |" in readme.read_text(encoding="utf-8")
    report = tmp_path / "results.json"
    report.write_text(json.dumps(_results(mode="quick mode", config={"quick": True, "mode": "quick mode"})),
                      encoding="utf-8")
    assert tool.main([str(report)]) == 0  # import a report: copies (trimmed) and re-renders
    assert json.loads(data.read_text(encoding="utf-8"))["mode"] == "quick mode"
    assert "quick-mode numbers" in doc.read_text(encoding="utf-8")
    report.write_text("{not json", encoding="utf-8")
    assert tool.main([str(report)]) == 2
