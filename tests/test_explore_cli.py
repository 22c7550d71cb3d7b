"""``omegaturn explore``: flags, defaults and one-line errors (no server is started here)."""

import contextlib
import time

import pytest
from procs import alive, children_soon

from omegaturn.cli import build_parser, main


def test_defaults_bind_this_machine_only():
    a = build_parser().parse_args(["explore"])
    assert a.host == "127.0.0.1" and a.port == 5006 and a.no_browser is False and a.gait is None


@pytest.mark.parametrize("argv, needle", [
    (["explore", "no/such/gait.json", "--no-browser"], "no/such/gait.json"),
    (["explore", "--port", "0", "--no-browser"], "--port"),
    (["explore", "--port", "70000", "--no-browser"], "--port"),
    (["explore", "--medium", "mud", "--no-browser"], "medium"),
    (["explore", "--host", "a b", "--no-browser"], "host"),
    (["explore", "--host", "x" * 5000, "--no-browser"], "host"),  # was the idna codec's UnicodeError
    (["explore", "--host", "a." + "b" * 64, "--no-browser"], "host"),
    (["explore", "--robot", "no-such-robot", "--no-browser"], "--robot"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's flag errors leave through the parser's one-line error
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("omegaturn: error: ") and needle in err and err.count("\n") == 1


def test_bad_gait_file_is_one_line(tmp_path, capsys):
    p = tmp_path / "g.json"
    p.write_text('{"template": "two-wave", "joints": 8, "bogus": 1}')
    assert main(["explore", str(p), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert "bogus" in err and err.count("\n") == 1


def test_help_names_every_flag(capsys):
    with pytest.raises(SystemExit) as e:
        main(["explore", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--port", "--host", "--no-browser", "--medium", "--robot"):
        assert flag in out
    assert "127.0.0.1" in out


@pytest.mark.slow(reason="starts the explorer's server in a subprocess and interrupts it")
def test_ctrl_c_stops_the_server_quietly(sigint_default):
    pytest.importorskip("panel")
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from omegaturn.explore.browser import free_port
    src = str(Path(__file__).resolve().parent.parent / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # its own process group, which gets the Ctrl-C as a terminal's foreground group would: the
    # explorer and its jobs' fork server, which started before the line and is still warming up
    p = subprocess.Popen([sys.executable, "-m", "omegaturn.cli", "explore", "--no-browser", "--port", str(free_port())],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                         preexec_fn=sigint_default, start_new_session=True)
    try:
        assert "explorer at http://127.0.0.1:" in p.stdout.readline()
        linux = sys.platform.startswith("linux")
        servers = children_soon(p.pid, b"multiprocessing.forkserver", 10 if linux else 0)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0 and "Traceback" not in err, err
    assert len(servers) == (1 if linux else 0)  # the jobs' fork server (Linux)
    deadline = time.monotonic() + 15  # it ends as soon as it sees the explorer gone
    while any(map(alive, servers)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(alive, servers)), "the explorer's fork server outlived it"



def test_robot_flag_starts_the_page_on_that_robot(tmp_path, monkeypatch):
    pytest.importorskip("panel")
    import json

    import omegaturn.explore.server as server
    from omegaturn.explore.state import ExplorerState
    from omegaturn.robots import get_robot, preset
    seen = {}
    monkeypatch.setattr(server, "serve", lambda inputs, **kw: seen.update(inputs=inputs, **kw))
    assert main(["explore", "--robot", "paper-16", "--no-browser"]) == 0
    st = ExplorerState(seen["inputs"], robot_source=seen["robot_source"])
    assert st.robot == preset("paper-16") and st.robot_label == "paper-16"
    r = tmp_path / "six.json"
    r.write_text(json.dumps({"joints": 6, "link_lengths_m": [0.1, 0.2, 0.1, 0.2, 0.1, 0.2, 0.1]}))
    assert main(["explore", "--robot", str(r), "--no-browser"]) == 0  # the example takes the robot's N
    st = ExplorerState(seen["inputs"], robot_source=seen["robot_source"])
    assert st.robot == get_robot(str(r)) and st.robot_label == "file 'six.json'" and st.snapshot.ok


def test_robot_flag_must_fit_a_gait_files_joints(tmp_path, capsys):
    import json
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"template": "serpenoid", "joints": 10, "k": 1.5, "A_deg": 30}))
    assert main(["explore", str(g), "--robot", "paper-16", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert "--robot: paper-16 has 8 yaw joints, the gait has 10" in err and err.count("\n") == 1


@pytest.mark.slow(reason="starts the explorer's server in a subprocess and interrupts it")
def test_ctrl_c_while_a_page_is_being_built_stops_at_once(sigint_default):
    # Panel's own SIGINT handler only schedules the loop's stop, which waited for the page being
    # built: 1.6-3.5 s measured (over the 2 s promise); the command line's handler now raises
    # KeyboardInterrupt in that work: 0.05-0.14 s measured. Bound 1.5 s: a loaded machine.
    pytest.importorskip("panel")
    import os
    import signal
    import subprocess
    import sys
    import threading
    import urllib.request
    from pathlib import Path

    from omegaturn.explore.browser import free_port
    src = str(Path(__file__).resolve().parent.parent / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    port = free_port()
    p = subprocess.Popen([sys.executable, "-m", "omegaturn.cli", "explore", "--no-browser", "--port", str(port)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                         preexec_fn=sigint_default, start_new_session=True)
    try:
        assert "explorer at http://127.0.0.1:" in p.stdout.readline()

        def load():
            with contextlib.suppress(Exception):
                urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=20).read()
        threading.Thread(target=load, daemon=True).start()
        time.sleep(0.3)  # the page is being built (it takes about 1.5 s)
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=20)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0 and err == "", err
    assert took < 1.5, took
