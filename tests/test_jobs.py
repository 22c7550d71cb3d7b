"""The one job runner and its cache: order, determinism, reuse, and entries that cannot lie."""

import hashlib
import json
import os
from dataclasses import dataclass

import pytest
from procs import children

from omegaturn._jobs import Cache, canonical, run_jobs


@dataclass(frozen=True)
class Job:
    x: float
    label: str = "a"


def square(job):
    return {"x": job.x, "y": job.x * job.x, "pid": 0}


def pid_of(job):
    return os.getpid()


def test_results_in_job_order_and_the_same_for_any_worker_count():
    jobs = [Job(float(i)) for i in range(7)]
    serial = run_jobs(square, jobs, workers=1)
    parallel = run_jobs(square, jobs, workers=2)
    assert serial == parallel == [square(j) for j in jobs]
    assert len(set(run_jobs(pid_of, jobs, workers=2))) >= 1  # ran in worker processes
    assert os.getpid() not in run_jobs(pid_of, jobs, workers=2)


def test_progress_is_called_once_per_job_with_done_and_total():
    seen = []
    run_jobs(square, [Job(1.0), Job(2.0), Job(3.0)], workers=1, progress=lambda d, t, n: seen.append((d, t)))
    assert seen == [(1, 3), (2, 3), (3, 3)]


def _counting(calls):
    def fn(job):
        calls.append(job)
        return square(job)
    return fn


def test_cache_reuses_entries_and_runs_identical_jobs_once(tmp_path):
    calls = []
    fn = _counting(calls)
    jobs = [Job(1.0), Job(2.0), Job(1.0)]
    first = run_jobs(fn, jobs, workers=1, cache=Cache(tmp_path), kind="square")
    assert len(calls) == 2 and first[0] == first[2]
    again = run_jobs(fn, jobs, workers=1, cache=Cache(tmp_path), kind="square")
    assert len(calls) == 2 and again == first
    # Only whole entries are left: one JSON file per distinct job, no temporary files.
    files = sorted(p.name for p in tmp_path.iterdir())
    assert len(files) == 2 and all(f.endswith(".json") and not f.startswith(".") for f in files)


def test_parallel_results_are_cached_by_the_calling_process(tmp_path):
    jobs = [Job(float(i)) for i in range(4)]
    out = run_jobs(square, jobs, workers=2, cache=tmp_path, kind="square")
    entries = [json.loads(p.read_text()) for p in tmp_path.iterdir()]
    assert sorted(e["result"]["x"] for e in entries) == [0.0, 1.0, 2.0, 3.0]
    assert out == [square(j) for j in jobs]


def test_the_key_covers_the_job_the_kind_and_the_code(tmp_path):
    c = Cache(tmp_path)
    k = c.key("square", Job(1.0))
    assert k != c.key("square", Job(1.0, label="b"))
    assert k != c.key("other", Job(1.0))
    assert k != Cache(tmp_path, code={"version": "0", "source_sha256": "x"}).key("square", Job(1.0))
    assert k == Cache(tmp_path).key("square", Job(1.0))  # stable
    assert c.code["version"] and len(c.code["source_sha256"]) == 64
    # A code change (another identity) does not reuse the entry.
    calls = []
    run_jobs(_counting(calls), [Job(1.0)], workers=1, cache=c, kind="square")
    run_jobs(_counting(calls), [Job(1.0)], workers=1, cache=Cache(tmp_path, code={"v": 2}), kind="square")
    assert len(calls) == 2


def test_the_code_identity_names_the_libraries_that_compute(tmp_path, monkeypatch):
    # Another MuJoCo release moved the rock pile's 20-trial mean from +15.6 to +10.3 deg/cycle with
    # the same code and seeds, so a cached trial from one release must not be served under another.
    import platform

    import numpy
    import scipy

    from omegaturn import _jobs
    libs = _jobs.code_identity()["libraries"]
    assert libs["numpy"] == numpy.__version__ and libs["scipy"] == scipy.__version__
    assert libs["python"] == platform.python_version()
    try:
        import mujoco
        assert libs["mujoco"] == mujoco.__version__
    except ImportError:
        assert libs["mujoco"] is None
    assert set(_jobs.COMPUTING_DISTRIBUTIONS) <= set(libs)
    here = Cache(tmp_path).key("square", Job(1.0))
    for name in ("mujoco", "scipy", "python"):
        other = dict(_jobs.code_identity(), libraries=dict(libs, **{name: "0.0.0"}))
        assert Cache(tmp_path, code=other).key("square", Job(1.0)) != here, name
    # Versions are read from the metadata; a missing distribution is None, not an error.
    monkeypatch.setattr(_jobs, "COMPUTING_DISTRIBUTIONS", ("numpy", "no-such-distribution-xyz"))
    assert _jobs.library_versions()["no-such-distribution-xyz"] is None


def test_canonical_form_is_order_free_and_refuses_what_it_cannot_write():
    assert canonical({"b": 1, "a": (1, 2.5)}) == canonical({"a": [1, 2.5], "b": 1})
    assert canonical(Job(1.0)) == {"__type__": f"{__name__}.Job", "x": 1.0, "label": "a"}
    with pytest.raises(TypeError, match="cannot build a cache key"):
        canonical(object())


def _entry(tmp_path):
    (f,) = list(tmp_path.iterdir())
    return f, json.loads(f.read_text())


def _redigest(entry):
    blob = json.dumps(entry["result"], sort_keys=True, separators=(",", ":"))
    entry["digest"] = hashlib.sha256(blob.encode()).hexdigest()


@pytest.mark.parametrize("damage", ["edit", "garbage", "truncate", "list", "no_result", "empty"])
def test_a_damaged_entry_is_recomputed_and_reported_in_one_line(tmp_path, damage):
    calls, warned = [], []
    run_jobs(_counting(calls), [Job(3.0)], workers=1, cache=tmp_path, kind="square")
    f, entry = _entry(tmp_path)
    text = f.read_text()
    if damage == "edit":
        entry["result"]["y"] = 150.0  # a hand-edited number, digest left alone
        f.write_text(json.dumps(entry))
    else:
        f.write_text({"garbage": "\x00not json{", "truncate": text[: len(text) // 2], "list": "[1, 2]",
                      "no_result": json.dumps({"key": entry["key"], "digest": entry["digest"]}),
                      "empty": ""}[damage])
    out = run_jobs(_counting(calls), [Job(3.0)], workers=1, cache=tmp_path, kind="square", warn=warned.append)
    assert out == [square(Job(3.0))] and len(calls) == 2
    assert len(warned) == 1 and "\n" not in warned[0] and "recomputed" in warned[0]
    # The entry was rewritten whole: the next run reuses it silently.
    run_jobs(_counting(calls), [Job(3.0)], workers=1, cache=tmp_path, kind="square", warn=warned.append)
    assert len(calls) == 2 and len(warned) == 1


def test_verify_rejects_a_consistent_but_wrong_entry(tmp_path):
    """An edit that also fixes the digest is caught by the caller's re-computation check."""
    calls, warned = [], []

    def verify(job, result):
        return None if result["y"] == job.x * job.x else f"says {result['y']}"

    run_jobs(_counting(calls), [Job(3.0)], workers=1, cache=tmp_path, kind="square", verify=verify)
    f, entry = _entry(tmp_path)
    entry["result"]["y"] = 150.0
    _redigest(entry)
    f.write_text(json.dumps(entry))
    out = run_jobs(_counting(calls), [Job(3.0)], workers=1, cache=tmp_path, kind="square", verify=verify,
                   warn=warned.append)
    assert out[0]["y"] == 9.0 and len(calls) == 2
    assert len(warned) == 1 and "says 150.0" in warned[0]


def test_without_warn_a_damaged_entry_gives_a_cache_warning(tmp_path):
    from omegaturn._jobs import CacheWarning
    run_jobs(square, [Job(2.0)], workers=1, cache=tmp_path, kind="square")
    f, _ = _entry(tmp_path)
    f.write_text("{")
    with pytest.warns(CacheWarning, match="not valid JSON"):
        assert run_jobs(square, [Job(2.0)], workers=1, cache=tmp_path, kind="square") == [square(Job(2.0))]


def test_bad_worker_count_is_one_line():
    from omegaturn._validate import InputError
    with pytest.raises(InputError, match="workers: 0 is out of range"):
        run_jobs(square, [Job(1.0)], workers=0)


def test_identical_jobs_run_once_without_a_cache_too():
    calls = []
    out = run_jobs(_counting(calls), [Job(1.0), Job(2.0), Job(1.0)], workers=1)
    assert len(calls) == 2 and out == [square(Job(1.0)), square(Job(2.0)), square(Job(1.0))]
    # Jobs that cannot be keyed still run, each once, in order.
    objs = [object(), object()]
    assert run_jobs(id, objs, workers=1) == [id(o) for o in objs]


def fail_on_three(job):
    if job.x == 3.0:
        raise ValueError("job 3 failed")
    return job.x


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc (Linux)")
def test_a_failing_job_raises_here_and_leaves_no_worker():
    before = set(children(os.getpid()))
    with pytest.raises(ValueError, match="job 3 failed"):
        run_jobs(fail_on_three, [Job(float(i)) for i in range(6)], workers=2)
    assert set(children(os.getpid())) <= before


def _sigint_shielded(pid, sig: int = 2) -> bool | None:
    """Whether signal ``sig`` (SIGINT) is blocked or ignored in process ``pid`` (None: gone)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            st = dict(line.split(":", 1) for line in f.read().splitlines())
    except OSError:
        return None
    return bool((int(st["SigBlk"], 16) | int(st["SigIgn"], 16)) & (1 << (sig - 1)))


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc (Linux)")
def test_pool_workers_are_shielded_from_ctrl_c_from_their_first_instant(monkeypatch):
    """A Ctrl-C cannot reach a worker before its initializer ignores it (a KeyboardInterrupt
    traceback from each), nor a SIGTERM before it resets the command line's handler (a Terminated
    traceback): the workers are forked with both blocked. The initializer is made slow
    here, so that the instant lasts 1 s and is looked at many times."""
    import threading
    import time

    from omegaturn import _jobs
    real = _jobs._worker_init

    def slow_init(parent_pid):
        time.sleep(1.0)
        real(parent_pid)

    monkeypatch.setattr(_jobs, "_worker_init", slow_init)
    before, seen, stop = set(children(os.getpid())), [], threading.Event()

    def masks(pid):
        try:
            with open(f"/proc/{pid}/status") as f:
                st = dict(line.split(":", 1) for line in f.read().splitlines())
        except OSError:
            return None
        blk, ign = int(st["SigBlk"], 16), int(st["SigIgn"], 16)
        return bool(blk & 2), bool(ign & 2), bool(blk & (1 << 14))  # SIGINT blocked, ignored; SIGTERM blocked

    def look():
        while not stop.is_set():
            seen.extend(masks(w) for w in set(children(os.getpid())) - before)
            time.sleep(0.01)

    t = threading.Thread(target=look)
    t.start()
    try:
        out = run_jobs(square, [Job(float(i)) for i in range(4)], workers=2)
    finally:
        stop.set()
        t.join()
    assert out == [square(Job(float(i))) for i in range(4)]
    seen = [s for s in seen if s is not None]
    # before the initializer: both blocked; after: Ctrl-C ignored (SIGTERM back to its default)
    assert all((blk_int and blk_term) or (ign_int and not blk_int) for blk_int, ign_int, blk_term in seen), seen
    assert sum(blk_int for blk_int, _, _ in seen) > 20  # the 1 s before the initializer was looked at
    assert not _sigint_shielded(os.getpid())  # the calling process's mask is restored


def test_no_mutation_of_an_entry_gives_a_wrong_result(tmp_path_factory):
    """Fuzz: any byte-level damage to a cache entry (flip, cut, insert) yields the true result,
    either from a still-sound entry or recomputed; never the damaged number."""
    hypothesis = pytest.importorskip("hypothesis")
    st = hypothesis.strategies
    root = tmp_path_factory.mktemp("fuzz")
    run_jobs(square, [Job(7.25)], workers=1, cache=root, kind="square")
    (f,) = list(root.iterdir())
    pristine = f.read_bytes()
    truth = square(Job(7.25))

    @hypothesis.settings(max_examples=150, deadline=None, database=None)
    @hypothesis.given(pos=st.integers(0, len(pristine) - 1), op=st.sampled_from(["flip", "cut", "insert"]),
                      byte=st.integers(0, 255))
    def check(pos, op, byte):
        data = bytearray(pristine)
        if op == "flip":
            data[pos] = byte
        elif op == "cut":
            data = data[:pos]
        else:
            data[pos:pos] = bytes([byte])
        f.write_bytes(bytes(data))
        warned = []
        out = run_jobs(square, [Job(7.25)], workers=1, cache=root, kind="square", warn=warned.append)
        assert out == [truth]
        assert len(warned) <= 1

    check()


def test_prepare_sees_only_the_jobs_to_run_and_only_before_a_local_pool(tmp_path):
    """``prepare(jobs, workers)`` runs here once, with the jobs the cache does not hold, before the
    pool forks; never for a single worker (the jobs then run here and share this process)."""
    seen = []
    cache = Cache(tmp_path)
    run_jobs(square, [Job(1.0)], workers=1, cache=cache)  # cached now
    jobs = [Job(1.0), Job(2.0), Job(3.0)]
    out = run_jobs(square, jobs, workers=2, cache=cache, prepare=lambda todo, w: seen.append((todo, w)))
    assert seen == [([Job(2.0), Job(3.0)], 2)]
    assert [r["y"] for r in out] == [1.0, 4.0, 9.0]
    run_jobs(square, [Job(4.0), Job(5.0)], workers=1, prepare=lambda todo, w: seen.append(todo))
    assert len(seen) == 1
