"""The job runner on a Dask cluster: the same results as the local pool, retries after a killed
worker, failures named, Ctrl-C cancels, one-line errors for an unreachable scheduler or a missing
extra. One LocalCluster of 2 single-threaded worker processes serves the module."""

import importlib.util
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from procs import children

# checked without importing it (every test worker collects this module; omegaturn.cluster imports
# distributed on first use)
if importlib.util.find_spec("distributed") is None:
    pytest.skip("needs the optional dask extra (distributed)", allow_module_level=True)

from omegaturn.cli import main
from omegaturn.cluster import JobError, SchedulerError, connect, run_jobs, using


def _live_children() -> set[int]:
    """This process's live children, without multiprocessing's resource tracker (it lives as
    long as this process)."""
    return set(children(os.getpid(), without=b"resource_tracker"))


@pytest.fixture(scope="module")
def cluster():
    """The module's LocalCluster; closing it must end every worker process it started."""
    before = _live_children()
    c = connect("local:2", memory_limit="1GiB")
    yield c
    c.close()
    deadline = time.monotonic() + 20
    while _live_children() - before and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _live_children() - before, "the local cluster left worker processes behind"


@dataclass(frozen=True)
class Job:
    x: float
    label: str
    marker: str = ""


def noisy(job: Job):
    """A result whose bits depend on the job only (a seeded draw and transcendental functions)."""
    rng = np.random.default_rng(int(job.x * 1000))
    return {"label": job.label, "v": float(np.sum(np.sin(rng.standard_normal(100) * job.x)))}


def kill_first_time(job: Job):
    """Kills the worker process that runs it the first time (the marker file says so), then works."""
    m = Path(job.marker)
    if not m.exists():
        m.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return {"label": job.label, "pid": os.getpid(), "v": noisy(job)["v"]}


def fails_on_three(job: Job):
    if job.x == 3.0:
        raise ValueError("x = 3 is not allowed")
    return job.x


def slow(job: Job):
    time.sleep(0.4)
    return job.x


@pytest.mark.slow(reason="starts a Dask cluster")
def test_results_and_progress_identical_to_the_pool(cluster):
    jobs = [Job(float(i) / 3, f"j{i}") for i in range(12)]
    seen = []
    pool = run_jobs(noisy, jobs, workers=2)
    dask = run_jobs(noisy, jobs, scheduler=cluster, progress=lambda d, t, n: seen.append((d, t)))
    assert dask == pool  # bit for bit: the floats compare exactly
    assert seen == [(k, 12) for k in range(1, 13)]  # every finished job, counted in the caller


@pytest.mark.slow(reason="starts a Dask cluster")
def test_quasistatic_tasks_identical_to_the_pool(cluster, tmp_path):
    from omegaturn.studies.tasks import TurnTask, run_tasks
    # a 4-joint robot: the same code path as the studies' 8 joints, a sixth of the optimizer's time
    tasks = [TurnTask(family="offset", quick=True, k_f=1.0, n_joints=4)] * 2

    def strip(rows):  # the seconds each task took differ between runs; nothing else may
        return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]

    pool = run_tasks(tasks, workers=2)
    dask = run_tasks(tasks, scheduler=cluster, cache=tmp_path / "cache")
    assert strip(dask) == strip(pool)
    assert len(dask) == 2 and dask[0] == dask[1]  # the same condition runs once
    assert len(list((tmp_path / "cache").iterdir())) == 1  # written here, by the client


@pytest.mark.slow(reason="starts a Dask cluster")
def test_mujoco_trials_identical_to_the_pool(cluster):
    sim = pytest.importorskip("omegaturn.sim")
    from omegaturn.io import load_gait
    gait, robot = load_gait(Path(__file__).resolve().parents[1] / "examples" / "omega_turn.json")
    kw = dict(trials=4, seed=3, sim=sim.SimSettings(cycles=1, period_s=5.0))
    pool = sim.run_trials(gait, robot, sim.PegBoard(spacing_bl=0.3), workers=2, **kw)
    with using(cluster):  # run_trials takes no scheduler: the enclosing block gives it one
        dask = sim.run_trials(gait, robot, sim.PegBoard(spacing_bl=0.3), **kw)
    def physics(ts):  # the wall-clock time a trial took (and its realtime factor) differ; nothing else may
        return [{k: v for k, v in r.metrics().items() if k not in ("wall_s", "realtime_factor")} for r in ts.trials]

    assert physics(dask) == physics(pool)
    for a, b in zip(dask.trials, pool.trials):
        assert np.array_equal(a.backbone, b.backbone) and np.array_equal(a.heading, b.heading)  # bit for bit


@pytest.mark.slow(reason="starts a Dask cluster and kills a worker")
def test_a_killed_worker_costs_a_retry_not_the_run(cluster, tmp_path):
    jobs = [Job(float(i), f"k{i}", marker=str(tmp_path / f"m{i}") if i == 2 else str(tmp_path / "never"))
            for i in range(4)]
    (tmp_path / "never").write_text("")  # only job 2 kills its worker
    res = run_jobs(kill_first_time, jobs, scheduler=cluster)
    killed = int((tmp_path / "m2").read_text())
    assert res[2]["pid"] != killed  # it ran again in another process
    assert [r["v"] for r in res] == [noisy(j)["v"] for j in jobs]
    assert [r["label"] for r in res] == ["k0", "k1", "k2", "k3"]


@pytest.mark.slow(reason="starts a Dask cluster")
def test_a_job_that_raises_is_named_with_its_condition(cluster):
    jobs = [Job(float(i), f"cond{i}") for i in range(6)]
    with pytest.raises(JobError) as e:
        run_jobs(fails_on_three, jobs, scheduler=cluster)
    assert e.value.index == 3 and e.value.job == jobs[3]
    assert "job 4 of 6 (Job(x=3.0, label='cond3'" in str(e.value)
    assert "ValueError: x = 3 is not allowed" in str(e.value)
    assert isinstance(e.value.__cause__, ValueError)


def not_converged_on_three(job: Job):
    from omegaturn.quasistatic import NotConvergedError
    if job.x == 3.0:
        raise NotConvergedError("force balance did not converge (test)")
    return job.x


def bad_input_on_three(job: Job):
    from omegaturn._validate import InputError
    if job.x == 3.0:
        raise InputError("x: 3 is not allowed (test)")
    return job.x


@pytest.mark.parametrize("fn, kind", [(not_converged_on_three, "NotConvergedError"),
                                      (bad_input_on_three, "InputError")])
@pytest.mark.slow(reason="starts a Dask cluster")
def test_the_package_own_errors_pass_through_as_from_the_pool(cluster, fn, kind):
    """Not converged and bad input arrive as themselves (the command line's exit 3 and 2), as from
    the local pool, with a note naming the job; not as a JobError (a traceback, exit 1)."""
    jobs = [Job(float(i), f"cond{i}") for i in range(5)]
    with pytest.raises(Exception) as local:
        run_jobs(fn, jobs, workers=1)
    with pytest.raises(Exception) as remote:
        run_jobs(fn, jobs, scheduler=cluster)
    assert type(remote.value).__name__ == type(local.value).__name__ == kind
    assert str(remote.value) == str(local.value)
    assert any("job 4 of 5 (Job(x=3.0, label='cond3'" in n for n in remote.value.__notes__)


def _pending(dask_scheduler):
    """Tasks of this module's slow jobs still to run or running, on the scheduler."""
    return sum(k.startswith("omegaturn-slow-") and ts.state in ("processing", "waiting", "queued", "no-worker")
               for k, ts in dask_scheduler.tasks.items())


@pytest.mark.slow(reason="starts a Dask cluster")
def test_ctrl_c_cancels_the_pending_jobs(cluster):
    def interrupt(done, total, note):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_jobs(slow, [Job(float(i), "s") for i in range(20)], scheduler=cluster, progress=interrupt)
    deadline = time.monotonic() + 10
    left = None
    while time.monotonic() < deadline:
        left = cluster.client.run_on_scheduler(_pending)
        if left == 0:
            break
        time.sleep(0.1)
    assert left == 0  # 20 x 0.4 s of work on 2 workers would keep it busy for 4 s


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow(reason="waits for a connection timeout")
def test_unreachable_scheduler_one_line_exit_2(tmp_path, capsys):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    rc = main(["sweep", "--quick", "-o", str(tmp_path / "out"), "--no-progress", "--scheduler", addr])
    took = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert rc == 2 and took < 25  # 5 s connection timeout, then one line (distributed's own: 30 s)
    assert err.startswith(f"omegaturn: error: --scheduler: cannot reach '{addr}' within 5 s")
    assert err.count("\n") == 1
    with pytest.raises(SchedulerError, match="cannot reach"):
        connect(addr, timeout_s=0.5)


def test_missing_extra_one_line_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    rc = main(["sweep", "--quick", "-o", str(tmp_path / "out"), "--no-progress", "--scheduler", "local:2"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == ("omegaturn: error: --scheduler: needs the optional 'distributed' package "
                   "(pip install 'omegaturn[dask]')\n")


@pytest.mark.parametrize("argv, msg", [
    (["--scheduler", "local:0"], "argument --scheduler: expected tcp://HOST:PORT"),
    (["--scheduler", "http://x:1"], "argument --scheduler: expected tcp://HOST:PORT"),
    (["--scheduler", "local:2", "--workers", "2"], "--workers: not with --scheduler"),
])
def test_bad_scheduler_flags(tmp_path, capsys, argv, msg):
    try:
        rc = main(["sweep", "--quick", "-o", str(tmp_path / "out"), "--no-progress", *argv])
    except SystemExit as e:  # argparse's own errors exit from the parser
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("omegaturn: error: ") and msg in err and err.count("\n") == 1


@pytest.mark.slow(reason="starts a Dask cluster")
def test_peg_map_on_the_cluster_matches_the_pool(cluster):
    pytest.importorskip("omegaturn.sim")
    from omegaturn.studies.peg_map import peg_map
    kw = dict(gaits=("offset",), spacings_bl=(0.2,), trials=3, cycles=1, period_s=5.0, seed=1)
    pool = peg_map(workers=2, **kw)
    dask = peg_map(scheduler=cluster, **kw)
    assert dask.rows == pool.rows
    for r in dask.rows:
        assert r["trials"] == 3 and r["n_used"] == 3 - r["n_unstable"]
        assert r["stuck_rate"] == r["n_stuck"] / r["n_used"]


def test_peg_map_command_writes_its_map(tmp_path, capsys):
    pytest.importorskip("omegaturn.sim")
    out = tmp_path / "map"
    rc = main(["peg-map", "-o", str(out), "--gaits", "omega", "--spacings", "0.3", "--trials", "2", "--cycles", "1",
               "--period-s", "5", "--workers", "1", "--no-progress"])
    assert rc == 0
    import json
    d = json.loads((out / "peg_map.json").read_text())
    assert [(r["gait"], r["spacing_bl"], r["trials"]) for r in d["rows"]] == [("omega", 0.3, 2)]
    assert (out / "peg_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((out / ".cache").glob("*.json"))) == 2  # one entry per trial
    assert main(["peg-map", "-o", str(out), "--gaits", "nope", "--workers", "1"]) == 2
    assert "gaits: unknown gait 'nope'" in capsys.readouterr().err


class _FakeClient:
    """``client.run(fn)`` as Dask answers it: {worker address: fn's result on that worker}."""

    def __init__(self, identity):
        self.identity = identity

    def run(self, fn):
        return {"tcp://10.0.0.7:4242": self.identity}


def test_workers_with_other_library_versions_are_refused_by_name():
    from omegaturn._jobs import code_identity
    from omegaturn.cluster import _check_worker_code
    mine = code_identity()
    _check_worker_code(_FakeClient(dict(mine)))  # the same identity passes
    other = dict(mine, libraries=dict(mine["libraries"], mujoco="9.9.9"))
    with pytest.raises(SchedulerError, match=r"other libraries: 'mujoco 9\.9\.9 \(here "):
        _check_worker_code(_FakeClient(other))
    with pytest.raises(SchedulerError, match="other omegaturn code"):
        _check_worker_code(_FakeClient(dict(mine, source_sha256="0" * 64)))


@pytest.mark.slow(reason="starts a Dask cluster in a subprocess and interrupts it")
def test_ctrl_c_with_a_local_cluster_is_one_line_within_2_s_and_no_worker_left(tmp_path, examples_dir,
                                                                              sigint_default):
    """A terminal's Ctrl-C goes to the whole process group, the local cluster's workers included:
    they start with it blocked (each printed a KeyboardInterrupt traceback, 68 lines in all), and
    the command ends them at once instead of waiting for their running trials (1.6-4.5 s)."""
    pytest.importorskip("mujoco")
    import subprocess
    from procs import alive, children_soon
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "omegaturn.cli", "mujoco", str(examples_dir / "omega_turn.json"),
                          "--trials", "4", "--cycles", "20", "--scheduler", "local:2"], cwd=tmp_path, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=sigint_default)
    try:
        first = p.stderr.readline()  # the cluster is up
        assert first.startswith("omegaturn: local Dask cluster of 2 worker(s)"), first
        workers = children_soon(p.pid, b"spawn_main", 10)
        assert len(workers) == 2
        time.sleep(1.0)  # the trials are running
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)
        rest = p.communicate(timeout=30)[1]
        elapsed = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    assert p.returncode == 130 and rest == "omegaturn: interrupted\n", rest
    assert elapsed < 2.0, f"{elapsed:.2f} s"
    assert not any(map(alive, workers))
