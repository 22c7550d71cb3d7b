"""Interruption (issue 10): Ctrl-C stops within 2 s with one line and no worker left behind; a
killed parent's workers exit on their own. Real commands in a subprocess, real signals.

Processes are found through /proc (Linux; psutil is not a dependency).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import alive, children

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _start(args, tmp_path, preexec_fn=None):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "omegaturn.cli", *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=preexec_fn)


def _wait_for_workers(proc, n=2, timeout=120.0):
    """Wait until ``proc`` has ``n`` worker processes (the pool is running jobs)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = children(proc.pid)
        if len(kids) >= n:
            time.sleep(0.5)  # the workers are inside their first job
            return children(proc.pid)
        if proc.poll() is not None:
            pytest.fail(f"command ended before its pool started: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("no worker processes appeared")


COMMANDS = {
    "reproduce": ["reproduce", "-o", "out", "--quick", "--no-mujoco", "--no-granular", "--workers", "2",
                  "--no-progress"],
    "sweep": ["sweep", "-o", "out", "--workers", "2", "--no-progress"],
}


#: Ctrl-C, and SIGTERM (a batch scheduler's time limit, ``kill``): to the whole process group, as a
#: terminal and Slurm send them
STOPS = {"ctrl-c": (signal.SIGINT, 130, "omegaturn: interrupted"),
         "sigterm": (signal.SIGTERM, 143, "omegaturn: terminated (SIGTERM)")}


@pytest.mark.parametrize("stop", sorted(STOPS))
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_ctrl_c_stops_within_2_s_with_one_line_and_no_worker_left(tmp_path, name, stop, sigint_default):
    sig, code, line = STOPS[stop]
    proc = _start(COMMANDS[name], tmp_path, preexec_fn=sigint_default)
    workers = _wait_for_workers(proc)
    t0 = time.monotonic()
    os.killpg(proc.pid, sig)
    try:
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    elapsed = time.monotonic() - t0
    assert elapsed < 2.0, f"{elapsed:.2f} s"
    assert proc.returncode == code
    assert "Traceback" not in err and err.count("\n") == 1 and err.startswith(line), err
    assert not any(alive(w) for w in workers)
    # The cache holds only whole entries (written atomically by the calling process).
    cache = tmp_path / "out" / ".cache"
    for f in cache.iterdir() if cache.exists() else ():
        assert f.suffix == ".json" and not f.name.startswith("."), f.name
        json.loads(f.read_text())


def test_workers_exit_when_the_parent_is_killed(tmp_path):
    proc = _start(COMMANDS["reproduce"], tmp_path)
    workers = _wait_for_workers(proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=10)
    t0 = time.monotonic()
    while any(alive(w) for w in workers) and time.monotonic() - t0 < 5.0:
        time.sleep(0.05)
    left = [w for w in workers if alive(w)]
    for w in left:  # do not leave them running if the test fails
        os.kill(w, signal.SIGKILL)
    assert not left, f"workers still running {time.monotonic() - t0:.1f} s after the parent died"


@pytest.mark.parametrize("stop", sorted(STOPS))
def test_a_stop_during_a_write_leaves_no_temporary_file(tmp_path, examples_dir, stop, sigint_default):
    """Python's default SIGTERM ends the process without clean-up: the animation's temporary file
    (written for seconds, then renamed) stayed behind. Handled as Ctrl-C, nothing is left."""
    sig, code, line = STOPS[stop]
    out = tmp_path / "anim"
    out.mkdir()
    proc = _start(["simulate", str(examples_dir / "omega_turn.json"), "--animate", str(out / "a.gif")], tmp_path,
                  preexec_fn=sigint_default)
    deadline = time.monotonic() + 120
    while not any(".tmp" in p.name for p in out.iterdir()):
        assert time.monotonic() < deadline and proc.poll() is None, "no temporary file appeared"
        time.sleep(0.02)
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code and err == line + "\n", err
    assert list(out.iterdir()) == []


def test_the_command_line_handles_ctrl_c_before_it_imports_anything_heavy(tmp_path, examples_dir, sigint_default):
    """What runs before ``main`` can turn Ctrl-C into one line is ``import omegaturn.cli``: it
    loads no numpy (``import omegaturn`` imported numpy and the solver, 0.15 s in which a Ctrl-C
    gave a KeyboardInterrupt traceback and death by SIGINT). A Ctrl-C at once after it, while
    ``main`` imports the command and numpy, gives exit 130 and one line."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    probe = subprocess.run([sys.executable, "-c", "import sys, omegaturn.cli; print(sorted(m for m in sys.modules "
                            "if m.split('.')[0] in ('numpy', 'scipy', 'numba', 'matplotlib')))"],
                           capture_output=True, text=True, env=env, timeout=120)
    assert probe.returncode == 0 and probe.stdout.strip() == "[]", probe.stdout + probe.stderr
    # "in" is printed from inside main (its _main wrapped), so the signal cannot come before main
    code = ("import sys, omegaturn.cli as c\nf = c._main\n"
            "def g(argv):\n    print('in', flush=True)\n    return f(argv)\n"
            "c._main = g\nsys.exit(c.main(sys.argv[1:]))\n")
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", code, "turn", "--gait", str(examples_dir / "omega_turn.json"),
                                 "--angle", "3000", "-o", str(tmp_path / "t.json")], cwd=tmp_path, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
        assert proc.stdout.readline() == "in\n"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130 and err == "omegaturn: interrupted\n", (proc.returncode, err)
