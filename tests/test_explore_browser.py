"""The explorer driven in a real browser (headless Chromium via Selenium).

Skipped, with one reason, where no Chromium/chromedriver/selenium/panel is present; when the
environment variable CI is set (to anything but "", "0" or "false") a missing browser fails.
The server runs as ``omegaturn explore --no-browser`` in a subprocess on a free port and is
stopped after the module.
"""

import importlib.util
import json
import os
import time

import pytest

from omegaturn.explore.browser import (ExplorerServer, button, click, file_input, find_browser, link, new_driver,
                                       quit_driver, slider_handle, text, wait_ready, wait_text, widget_value)
from omegaturn.explore.state import format_turning


def _why_not():
    _, _, why = find_browser()
    # found, not imported: every test worker collects this module, and importing panel costs each
    # 1.5 s of CPU (the page's server, a subprocess, imports it)
    if not why and importlib.util.find_spec("panel") is None:
        why = "panel is not installed (pip install omegaturn[explore])"
    return why


WHY = _why_not()
IN_CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
pytestmark = [pytest.mark.skipif(bool(WHY) and not IN_CI, reason=f"browser tests need a browser: {WHY}"),
              pytest.mark.slow(reason="drives a real browser")]

A_O = "A_o_deg (deg)"


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    if WHY:  # only reached under CI: a missing browser is a failure there
        pytest.fail(f"CI is set but the browser tests cannot run: {WHY}")
    downloads = tmp_path_factory.mktemp("downloads")
    with ExplorerServer() as server:
        d = new_driver(str(downloads))
        try:
            d.set_script_timeout(30)
            d.get(server.url)
            wait_ready(d)
            yield d, downloads, server
        finally:
            quit_driver(d)
    assert server.proc.poll() is not None  # no leftover server process


def _set(d, title, value):
    """Set a widget as a slider release does, and wait for the page to show the new numbers.

    A widget that already has ``value`` is left alone: setting it sends no change, so the page
    would show nothing new and the wait below would only run out its 20 s (the page already shows
    that value's numbers, which is all a caller reads).
    """
    if widget_value(d, title) == value:
        return
    before = text(d, "ot-message"), text(d, "ot-turning")
    assert d.execute_script("return window.otSet(arguments[0], arguments[1])", title, value)
    t0 = time.time()
    while (text(d, "ot-message"), text(d, "ot-turning")) == before and time.time() - t0 < 20:
        time.sleep(0.05)


def _cli_turning(tmp_path, gait: dict, capsys, *flags) -> str:
    """``omegaturn simulate GAIT --json [flags]``'s turning angle, formatted as the page shows it."""
    from omegaturn.cli import main
    p = tmp_path / "g.json"
    p.write_text(json.dumps(gait))
    capsys.readouterr()
    assert main(["simulate", str(p), "--json", *flags]) == 0
    return format_turning(json.loads(capsys.readouterr().out)["rotation_deg_per_cycle"])


EXAMPLE = {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 38.0, "gamma": 0.14,
           "phi_f_deg": 154.0, "A_o_deg": 45.0, "phi_o_deg": -149.0, "psi_deg": 135.0}


def test_slider_moves_and_turning_equals_simulate(page, tmp_path, capsys):
    d, _, _ = page
    assert text(d, "ot-turning") == _cli_turning(tmp_path, EXAMPLE, capsys)
    before = text(d, "ot-turning")
    handle = slider_handle(d, A_O)
    handle.send_keys("\ue014")  # ArrowRight: the slider's own keyboard step (0.5 deg), then release
    handle.send_keys("\ue014")
    shown = wait_text(d, "ot-turning", lambda t: t != before)
    value = widget_value(d, A_O)
    assert value == pytest.approx(46.0)
    shown = wait_text(d, "ot-turning", lambda t: t == _cli_turning(tmp_path, dict(EXAMPLE, A_o_deg=value), capsys),
                      timeout_s=10)
    assert shown == _cli_turning(tmp_path, dict(EXAMPLE, A_o_deg=value), capsys)


def test_infeasible_gait_shows_the_message_in_red(page):
    d, _, _ = page
    _set(d, A_O, 60.0)
    msg = wait_text(d, "ot-message", lambda t: "infeasible" in t)
    assert "exceeds the joint limit" in msg and "collides" in msg
    colour = d.execute_script("return window.otDeep('#ot-maxjoint').style.color")
    assert colour == "rgb(207, 34, 46)"  # views.BAD
    _set(d, A_O, 45.0)
    assert "feasible: within" in wait_text(d, "ot-message", lambda t: "feasible: within" in t)


def test_save_gait_file_and_load_it_back(page, tmp_path):
    d, downloads, _ = page
    _set(d, A_O, 47.0)
    saved_turning = text(d, "ot-turning")
    click(d, link(d, "Save gait file"))
    path = downloads / "gait.json"
    t0 = time.time()
    while not path.exists() and time.time() - t0 < 20:
        time.sleep(0.1)
    saved = json.loads(path.read_text())
    assert saved["A_o_deg"] == 47.0 and saved["template"] == "two-wave"
    _set(d, A_O, 30.0)
    assert text(d, "ot-turning") != saved_turning
    copy = tmp_path / "saved_gait.json"
    copy.write_text(path.read_text())
    file_input(d).send_keys(str(copy))
    wait_text(d, "ot-notice", lambda t: t.startswith("loaded"))
    assert text(d, "ot-notice") == "loaded 'saved_gait.json'"
    assert text(d, "ot-turning") == saved_turning
    assert widget_value(d, A_O) == 47.0


def test_bad_file_is_a_message_and_the_server_lives_on(page, tmp_path):
    d, _, server = page
    bad = tmp_path / "bad.json"
    bad.write_text('{"template": "two-wave", "joints": 8, "bogus": 1}')
    before = text(d, "ot-turning")
    file_input(d).send_keys(str(bad))
    msg = wait_text(d, "ot-notice", lambda t: t.startswith("could not load"))
    assert "bogus" in msg and "Traceback" not in msg
    assert text(d, "ot-turning") == before
    _set(d, A_O, 44.0)
    assert text(d, "ot-turning") != before and server.proc.poll() is None
    assert "Traceback" not in server.stderr()


def test_mirror_button_path(page):
    d, _, _ = page
    _set(d, A_O, 45.0)
    rot = text(d, "ot-turning")
    box = d.execute_script("return window.otDeep('input[type=checkbox]')")
    click(d, box)
    flipped = wait_text(d, "ot-turning", lambda t: t != rot)
    assert flipped == format_turning(-float(rot.split()[0]))
    click(d, box)
    assert wait_text(d, "ot-turning", lambda t: t == rot) == rot
    assert button(d, "Optimize from this gait") is not None


ROBOT = "robot (preset or file)"


def test_robot_preset_gives_the_simulators_turning(page, tmp_path, capsys):
    d, _, _ = page
    _set(d, A_O, 45.0)
    uniform = text(d, "ot-turning")
    assert uniform == _cli_turning(tmp_path, EXAMPLE, capsys)
    assert text(d, "ot-robot").startswith("uniform-9x14: N = 8 joints")
    _set(d, ROBOT, "paper-16")
    line = wait_text(d, "ot-robot", lambda t: t.startswith("paper-16"))
    assert "N = 8 joints, 9 links; lengths 0.07, 0.14 x7, 0.07 m" in line
    want = _cli_turning(tmp_path, EXAMPLE, capsys, "--robot", "paper-16")
    assert want != uniform  # the preset changes the answer, so this checks the robot reached the solver
    assert wait_text(d, "ot-turning", lambda t: t == want) == want
    # per-link robot: its link sliders are off in the browser too
    assert d.execute_script("return window.otWidget('link length (m)').disabled") is True
    _set(d, ROBOT, "uniform-9x14")
    assert wait_text(d, "ot-turning", lambda t: t == uniform) == uniform
    assert d.execute_script("return window.otWidget('link length (m)').disabled") is False


def test_bad_robot_file_is_a_message(page, tmp_path):
    d, _, server = page
    from omegaturn.explore.robot_choice import FILE_SUFFIXES
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot")
    before = text(d, "ot-turning")
    file_input(d, ",".join(FILE_SUFFIXES)).send_keys(str(bad))
    msg = wait_text(d, "ot-notice", lambda t: t.startswith("could not load robot"))
    assert msg.startswith("could not load robot 'broken.urdf'") and "Traceback" not in msg
    assert text(d, "ot-turning") == before and text(d, "ot-robot").startswith("uniform-9x14")
    assert server.proc.poll() is None and "Traceback" not in server.stderr()


def test_optimize_from_the_page_updates_the_gait(page):
    d, _, _ = page
    _set(d, A_O, 45.0)
    before = text(d, "ot-turning")
    click(d, button(d, "Optimize from this gait"))
    seen = set()
    t0 = time.time()
    while time.time() - t0 < 60:
        t = text(d, "ot-job") or ""
        seen.add(t)
        if "->" in t:
            break
        time.sleep(0.05)
    assert "->" in t, seen
    assert any("starting" in s or "/4" in s for s in seen)  # the status line followed the job
    new = t.split("->")[1].split("deg")[0].strip()
    assert abs(float(new)) >= abs(float(before.split()[0])) - 1e-9  # started from this gait: never worse (|turning|)
    assert wait_text(d, "ot-turning", lambda x: x == f"{new} deg") == f"{new} deg"
    assert "NOT feasible" not in t
