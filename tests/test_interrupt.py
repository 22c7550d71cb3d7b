"""Interruption (issue 10): Ctrl-C stops within 2 s with one line and no worker left behind; a
killed parent's workers exit on their own. Real commands in a subprocess, real signals.

Processes are found through /proc (Linux; psutil is not a dependency).
"""

import json
import contextlib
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


@pytest.mark.slow(reason="interrupts commands in subprocesses")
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


@pytest.mark.slow(reason="kills a command in a subprocess")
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


@pytest.mark.slow(reason="interrupts commands in subprocesses")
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


@pytest.mark.slow(reason="interrupts commands in subprocesses")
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


class _RaisesInDel:
    """An object whose finalizer receives the Ctrl-C: Python drops an exception raised there, as in
    a garbage-collector callback (Dask's GC diagnosis once swallowed a Ctrl-C: five lines of
    "Exception ignored", then the run finished with exit 0)."""

    def __del__(self):
        signal.raise_signal(signal.SIGINT)  # delivered inside this finalizer


def test_a_ctrl_c_dropped_in_a_finalizer_is_sent_again_and_reaches_the_command(capsys):
    from omegaturn import _signals
    with pytest.raises(KeyboardInterrupt):
        with _signals.command_signals():
            _RaisesInDel()  # dropped at once: its finalizer runs here
            for _ in range(1000):  # ordinary code: the signal sent again raises here
                time.sleep(0.001)
            pytest.fail("the dropped Ctrl-C never reached ordinary code")
    assert "Exception ignored" not in capsys.readouterr().err


def test_main_says_an_interrupt_that_never_reached_it(monkeypatch, capsys):
    """A Ctrl-C dropped in a finalizer by a command that then returns at once (before the signal
    sent again lands) is not a success: one line and 130, not exit 0; and the signal sent again
    never reaches the caller after main() returned (the review's late KeyboardInterrupt)."""
    import omegaturn.commands.gaits as gaits
    from omegaturn.cli import main

    def finished_anyway(args):
        _RaisesInDel()
        return 0
    monkeypatch.setattr(gaits, "run", finished_anyway)
    assert main(["gaits"]) == 130
    time.sleep(0.1)  # a late KeyboardInterrupt would be raised here
    assert capsys.readouterr().err == "omegaturn: interrupted\n"


def test_main_in_another_thread_after_an_interrupt_is_not_interrupted(monkeypatch, capsys):
    """The record of a Ctrl-C handled by one main() (130) does not follow a later main() run in a
    worker thread (it returned 130 for a finished `gaits`)."""
    import threading

    import omegaturn.commands.gaits as gaits
    from omegaturn.cli import main
    real = gaits.run

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(gaits, "run", interrupted)
    assert main(["gaits"]) == 130
    monkeypatch.setattr(gaits, "run", real)
    out = []
    t = threading.Thread(target=lambda: out.append(main(["gaits"])))
    t.start()
    t.join()
    assert out == [0]
    capsys.readouterr()


@pytest.mark.slow(reason="interrupts a subprocess")
def test_ctrl_c_while_the_process_exits_is_its_one_line(tmp_path):
    """After the command's work, a Ctrl-C (here from an exit handler) ends the process at once with
    its one line and 130; it escaped into the interpreter's shutdown and killed the process by
    SIGINT with no line (the review's window of 0.1-0.3 s after `wrote ...`)."""
    code = ("import atexit, os, signal, sys, time; from omegaturn.cli import main; "
            "atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(5))); "
            "sys.argv = ['omegaturn', 'gaits']; raise SystemExit(main())")
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 130 and p.stderr == "omegaturn: interrupted\n", (p.returncode, p.stderr)
    assert time.monotonic() - t0 < 20 and "template" in p.stdout  # the command's own output came first


@pytest.mark.slow(reason="interrupts commands in subprocesses")
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_just_after_the_last_line_is_never_a_silent_kill(tmp_path, examples_dir, stop, sigint_default):
    """The interpreter's shutdown (about 30 ms after a simulation) restores the default handlers:
    a signal 5-20 ms after `omegaturn simulate`'s last line killed it with no line (exit -2, 4 of
    4 in a review). The command now ends itself right after its work (_signals.exit_now): either
    it is gone (exit 0) or the signal gets its one line and code."""
    word, code = ("interrupted", 130) if stop == signal.SIGINT else ("terminated (SIGTERM)", 143)
    for delay in (0.0, 0.005, 0.01, 0.02):
        p = _start(["simulate", str(examples_dir / "omega_turn.json")], tmp_path, preexec_fn=sigint_default)
        for _ in range(3):
            p.stdout.readline()
        time.sleep(delay)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, stop)
        out, err = p.communicate(timeout=30)
        assert (p.returncode, err) in ((0, ""), (code, f"omegaturn: {word}\n")), (delay, p.returncode, err)


@pytest.mark.slow(reason="interrupts a subprocess")
@pytest.mark.parametrize("stop, line, code", [(signal.SIGINT, "omegaturn: interrupted\n", 130),
                                              (signal.SIGTERM, "omegaturn: terminated (SIGTERM)\n", 143)])
def test_a_signal_while_the_console_script_imports_the_command_line_is_its_one_line(tmp_path, stop, line, code,
                                                                                   sigint_default):
    """The console script (``omegaturn._entry:run``) holds handlers from its first line: a signal
    while it imports the command line (argparse, the CLI: about 25 ms before ``main`` sets its
    own) was a traceback, or a Ctrl-C printed as ignored in an import lock's callback and a
    command that ran on to exit 0. Here the signal is sent from inside that import (with
    ``omegaturn.cli:main`` as the entry instead, the same script ends in a traceback)."""
    code_text = ("import builtins, os, sys\n"
                 "real = builtins.__import__\n"
                 "def imp(name, *a, **k):\n"
                 f"    if name == 'argparse': os.kill(os.getpid(), {int(stop)})\n"
                 "    return real(name, *a, **k)\n"
                 "builtins.__import__ = imp\n"
                 "sys.argv = ['omegaturn', 'gaits']\n"
                 "from omegaturn._entry import run\n"
                 "run()\n")
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-c", code_text], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=60, preexec_fn=sigint_default)
    assert (p.returncode, p.stderr, p.stdout) == (code, line, ""), (p.returncode, p.stderr[-500:])


def test_the_console_script_is_the_entry_that_holds_the_early_handlers():
    from importlib.metadata import entry_points
    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == "omegaturn"]
    assert ep.value == "omegaturn._entry:run"
