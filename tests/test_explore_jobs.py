"""Background jobs of the explorer: optimize from the current gait (cancellable), MuJoCo trial."""

import time

import pytest
from procs import alive, children

from omegaturn.explore.jobs import BackgroundJob, mujoco_worker, optimize_worker
from omegaturn.explore.state import ExplorerState


@pytest.fixture(scope="module", autouse=True)
def warm_server():
    """The jobs here fork from a warm fork server, as the explorer's do (on Linux; it starts one
    with itself); a job started before it is warm is spawned (test_a_job_ends_when_...)."""
    import sys

    from omegaturn.explore import jobs
    if sys.platform.startswith("linux"):
        jobs.start_job_server()
        _until_ready()
    yield
    jobs._ready_file[0] = None  # later tests in this process spawn their jobs again, as before


def _until_ready():
    from omegaturn.explore.jobs import job_server_ready
    t0 = time.time()
    while not job_server_ready():
        assert time.time() - t0 < 120, "the fork server never finished its warm-up"
        time.sleep(0.05)


def _wait(job, timeout_s=120):
    t0 = time.time()
    seen = []
    while not job.poll():
        if job.progress and job.progress not in seen:
            seen.append(job.progress)
        assert time.time() - t0 < timeout_s, "job did not finish"
        time.sleep(0.05)
    return seen


@pytest.mark.slow(reason="runs an optimization through the job server")
def test_optimize_from_current_gait_is_never_worse_and_reports_progress():
    s = ExplorerState()
    start = abs(s.snapshot.metrics["rotation_deg_per_cycle"])
    job = BackgroundJob(optimize_worker, {"gait": s.inputs.file_dict(), "medium": "coulomb", "n_steps": 64,
                                          "n_starts": 8, "n_local": 2}, kind="optimize")
    _wait(job)
    assert job.error is None, job.error
    r = job.result
    assert r["ok"] and r["feasible"]
    # The current (feasible) gait is the first start: the optimum is at least as good.
    assert abs(r["objective_deg"]) >= start - 1e-9
    assert job.progress[0] == job.progress[1] == 3  # n_local + 1 steps of the one progress contract
    t = ExplorerState()
    t.load_text(__import__("json").dumps(r["gait"]), name="opt")
    assert t.snapshot.feasible


def test_cancel_stops_the_process_at_once():
    s = ExplorerState()
    job = BackgroundJob(optimize_worker, {"gait": s.inputs.file_dict(), "n_starts": 64, "n_local": 50},
                        kind="optimize")
    time.sleep(0.3)
    t0 = time.time()
    job.cancel()
    assert time.time() - t0 < 6
    assert job.done and job.cancelled and job.result is None
    assert not job.alive  # the process really is gone


def test_job_error_is_one_line():
    s = ExplorerState()
    s.set_template("serpenoid")
    job = BackgroundJob(optimize_worker, {"gait": s.inputs.file_dict()}, kind="optimize")
    _wait(job)
    assert job.result is None and "two-wave" in job.error and "\n" not in job.error


def test_mujoco_trial_in_background_turns_like_the_model():
    pytest.importorskip("mujoco")
    s = ExplorerState()
    job = BackgroundJob(mujoco_worker, {"gait": s.inputs.file_dict(), "cycles": 1}, kind="mujoco")
    _wait(job)
    assert job.error is None, job.error
    r = job.result
    assert r["status"] == "ok"
    # Same direction as the quasi-static model (+85 deg); the agreement itself is the
    # mujoco-agreement study's subject, not this test's.
    assert r["mean_deg"] > 0 and len(r["link_angle"]) == len(r["link_centre"]) == len(r["t"]) > 10


def test_optimize_keeps_a_per_link_robot():
    from omegaturn.robots import preset
    s = ExplorerState()
    s.set_robot("paper-16")
    job = BackgroundJob(optimize_worker, {"gait": s.inputs.file_dict(), "n_starts": 2, "n_local": 1},
                        kind="optimize")
    _wait(job)
    assert job.error is None, job.error
    t = ExplorerState()
    t.load_text(__import__("json").dumps(job.result["gait"]), name="opt")
    assert t.robot == preset("paper-16") and t.robot_label == "paper-16"  # not flattened to its mean link


def _probe(payload, progress):
    """A job that reports what its process found: numba and a compiled kernel already loaded (a
    warm fork server), and Ctrl-C's disposition."""
    import signal
    import sys

    from omegaturn.quasistatic import _coulomb_links
    return {"numba": "numba" in sys.modules, "kernel_signatures": len(_coulomb_links._solve_all.signatures),
            "sigint_default": signal.getsignal(signal.SIGINT) is signal.SIG_DFL}


def _reports_then_returns(payload, progress):
    progress(1, 2, "half way")
    return {"answer": 42}


def test_a_job_that_ends_between_two_looks_keeps_its_result():
    """poll() empties the queue, then sees the process gone: whatever the worker posted in
    between (its last progress, then its result) is still read, not reported as an unexpected
    end. The first look is made to come before the messages (a preempted explorer)."""
    import queue

    job = BackgroundJob(_reports_then_returns, {}, kind="probe")
    job._p.join(timeout=120)
    assert not job._p.is_alive()
    get_nowait, looks = job._q.get_nowait, []

    def first_look_empty():
        looks.append(1)
        if len(looks) == 1:
            raise queue.Empty
        return get_nowait()

    job._q.get_nowait = first_look_empty
    assert job.poll()
    assert (job.error, job.result, job.progress) == (None, {"answer": 42}, (1, 2, "half way"))


def test_jobs_are_forked_from_a_warm_server():
    import sys
    if not sys.platform.startswith("linux"):
        pytest.skip("jobs are spawned (and start cold) outside Linux")
    job = BackgroundJob(_probe, {}, kind="probe")  # the module's fork server is warm (warm_server)
    _wait(job)
    assert job.error is None, job.error
    # a spawned process would have imported neither numba nor the kernel (warm_up failed: 0 signatures)
    assert job.result == {"numba": True, "kernel_signatures": 1, "sigint_default": True}
    assert type(job._p).__name__ == "ForkServerProcess"


@pytest.mark.slow(reason="kills and restarts the explorer's job server")
def test_a_dead_server_is_replaced_and_jobs_spawn_meanwhile():
    """A fork server that died (killed, out of memory) leaves its ready file behind: the next job
    does not wait for a new server's warm-up (it is spawned), and later ones fork from the new one."""
    import os
    import signal
    import sys

    from omegaturn.explore import jobs
    if not sys.platform.startswith("linux"):
        pytest.skip("jobs are spawned outside Linux")
    old = int(open(jobs._ready_file[0]).read())
    os.kill(old, signal.SIGKILL)
    t0 = time.time()
    while alive(old):
        assert time.time() - t0 < 10
        time.sleep(0.02)
    assert os.path.exists(jobs._ready_file[0]) and not jobs.job_server_ready()  # stale: no cleanup ran
    job = BackgroundJob(_probe, {}, kind="probe")
    assert type(job._p).__name__ == "SpawnProcess"
    _wait(job)
    _until_ready()
    assert int(open(jobs._ready_file[0]).read()) != old  # a new server, relaunched by that job
    job = BackgroundJob(_probe, {}, kind="probe")
    assert type(job._p).__name__ == "ForkServerProcess"
    _wait(job)
    assert job.result["kernel_signatures"] == 1


@pytest.mark.slow(reason="kills the explorer and waits for its job to end")
def test_a_job_ends_when_the_explorer_is_killed(tmp_path):
    """A job started while the fork server warms up is spawned (starting it never waits), one
    started after is forked from it; neither outlives the process that started them, even one
    killed with SIGKILL (no cleanup runs there): a job watches its parent's sentinel."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path
    code = ("import json, sys, time\n"
            "from omegaturn.explore import jobs\n"
            "def sleeper(payload, progress):\n"
            "    progress(0, 1, 'asleep')\n"
            "    time.sleep(120)\n"
            "    return {}\n"
            "def started(job):\n"
            "    while job.progress is None:\n"
            "        job.poll()\n"
            "        time.sleep(0.05)\n"
            "    return job\n"
            "def shielded(pid):  # Ctrl-C blocked or ignored in process pid\n"
            "    st = dict(l.split(':', 1) for l in open(f'/proc/{pid}/status').read().splitlines())\n"
            "    return bool((int(st['SigBlk'], 16) | int(st['SigIgn'], 16)) & 2)\n"
            "if __name__ == '__main__':\n"
            "    from multiprocessing import forkserver\n"
            "    jobs.start_job_server()\n"
            "    first = shielded(forkserver._forkserver._forkserver_pid)  # from its first instant\n"
            "    cold = jobs.BackgroundJob(sleeper, {}, kind='sleep')  # the server is warming up: spawned\n"
            "    t0 = time.time()\n"
            "    while not jobs.job_server_ready() and time.time() - t0 < 120:\n"
            "        time.sleep(0.05)\n"
            "    warm = jobs.BackgroundJob(sleeper, {}, kind='sleep')\n"
            "    print(json.dumps({'kinds': [type(j._p).__name__ for j in (cold, warm)], 'shielded': first,\n"
            "                      'pids': [started(j)._p.pid for j in (cold, warm)], 'ready': jobs._ready_file[0]}),\n"
            "          flush=True)\n"
            "    time.sleep(120)\n")
    script = tmp_path / "explorer.py"
    script.write_text(code)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent / "src"))
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        import json
        import select
        assert select.select([p.stdout], [], [], 120)[0], "the script printed nothing in 120 s"
        info = json.loads(p.stdout.readline())
        linux = sys.platform.startswith("linux")
        assert info["kinds"] == (["SpawnProcess", "ForkServerProcess"] if linux else ["SpawnProcess"] * 2)
        assert info["shielded"]  # a terminal's Ctrl-C cannot interrupt the server's warm-up
        server = children(p.pid, b"multiprocessing.forkserver")
        assert all(map(alive, info["pids"])) and len(server) == (1 if linux else 0)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        deadline = time.monotonic() + 10
        while any(map(alive, info["pids"] + server)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(map(alive, info["pids"])), "a job outlived the killed explorer"
        assert not any(map(alive, server)), "the fork server outlived the killed explorer"
        assert not (linux and os.path.exists(info["ready"]))  # the server removed its file as it ended
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()

