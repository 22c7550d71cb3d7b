"""The package's one way to run many independent jobs: in order, over processes, cached, with progress.

Contract (every pool and every cache in the package goes through :func:`run_jobs`):

* ``fn`` is a module-level function (picklable by name) taking one job and returning its result;
  a job is a frozen dataclass, a tuple or a dict of such values (picklable, and turned into a
  canonical JSON text for its cache key by :func:`canonical`).
* Results come back in the order of ``jobs``, whatever the number of workers: the results are the
  same, bit for bit, for any ``workers`` (seeds come from the job, never from the worker).
* ``progress(done, total, note)`` is called in the calling process after each finished job (the
  one progress contract of the package; display is the CLI's job).
* ``workers``: ``None`` means all cores this process may use; ``1`` runs in this process.
* ``scheduler``: a Dask cluster (:mod:`omegaturn.cluster`) to run the jobs on instead of the local
  pool, under the same contract; ``None`` means the one set by :func:`omegaturn.cluster.using`, if
  any, else the local pool. With a scheduler, ``workers`` other than 1 is not used (the cluster's
  workers run the jobs); ``workers=1`` still runs here.

Caching (``cache=Cache(folder)``): one content-addressed store. The key of a job is the sha256 of
the canonical JSON of (job kind, job fields, code identity), where the code identity is the package
version, a hash of the package's computing source files and the versions of the libraries that
compute with it (Python, numpy, scipy, numba, MuJoCo; :func:`code_identity`), so a change of the
code that produced a result never reuses it. Each entry holds the job, the result and the
sha256 digest of the result; on reuse the digest is checked and the caller's ``verify(job,
result)`` (for cheap results: re-simulate and compare) may reject it. A malformed, tampered or
rejected entry is recomputed and ``warn`` is told so in one line. Entries are written by the
calling process only (workers return results), atomically (:func:`omegaturn._fsio.write_text`), as
each job finishes: an interrupted run leaves only whole entries. With a cache the results are
plain JSON data (a fresh result is passed through JSON too, so cached and fresh runs agree).

Interruption: workers ignore SIGINT (only the calling process handles Ctrl-C); on
``KeyboardInterrupt`` (or any error) the pool is terminated at once, not joined, and the exception
is re-raised. Workers exit on their own if the calling process dies (``PR_SET_PDEATHSIG`` on Linux,
plus a thread that polls the parent's pid).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import signal
import sys
import threading
import time
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Sequence

from ._validate import InputError, check_int, show

__all__ = ["run_jobs", "default_workers", "Cache", "CacheWarning", "canonical", "code_identity", "digest"]

#: Source files whose change cannot alter a computed result (display, command line, packaging):
#: they are left out of :func:`code_identity` so that editing them keeps the caches.
_DISPLAY_ONLY = ("cli.py", "commands/", "report.py", "plots.py", "sim/plots.py", "sim/render.py",
                 "geometry/plots.py", "export.py", "_jobs.py", "_fsio.py", "cluster.py")


#: Distributions whose release can change a computed number: their versions are part of
#: :func:`code_identity` (so of every cache key, and of the cluster's worker check). Measured: the
#: compliance study's rock-pile trials under MuJoCo 4.1.0 and 4.2.0, same code and seeds, give
#: +15.6 and +10.3 deg/cycle (20-trial means; flat ground the same); SLSQP's path depends on scipy's
#: implementation and the compiled kernels' rounding on numba and llvmlite.
COMPUTING_DISTRIBUTIONS = ("numpy", "scipy", "numba", "llvmlite", "mujoco")


class CacheWarning(UserWarning):
    """A cache entry was malformed, tampered with or disagreed with a re-computation: recomputed."""


def default_workers() -> int:
    """Cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)


# --------------------------------------------------------------------------------------------
# Canonical JSON, digests and the code identity
# --------------------------------------------------------------------------------------------

def canonical(obj) -> Any:
    """``obj`` as plain JSON data with one spelling per value (the basis of every cache key).

    Dataclasses become ``{"__type__": "module.Class", field: ...}``, objects with ``to_dict()`` the
    same with their dict, numpy arrays ``{"__array__": dtype, "shape": ..., "sha256": ...}``,
    tuples lists, dict keys strings, non-finite floats strings. Anything else is refused
    (``TypeError``): a job that cannot be written down cannot be keyed.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else repr(obj)
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if np is not None:
        if isinstance(obj, np.generic):
            return canonical(obj.item())
        if isinstance(obj, np.ndarray):
            a = np.ascontiguousarray(obj)
            return {"__array__": str(a.dtype), "shape": list(a.shape),
                    "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    kind = f"{type(obj).__module__}.{type(obj).__qualname__}"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": kind, **{f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if callable(getattr(obj, "to_dict", None)):
        return {"__type__": kind, **canonical(obj.to_dict())}
    raise TypeError(f"cannot build a cache key from a {kind}")


def _dumps(data) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def digest(data) -> str:
    """sha256 of the canonical JSON of plain data (a result as stored in the cache)."""
    return hashlib.sha256(_dumps(data).encode()).hexdigest()


@lru_cache(maxsize=1)
def code_identity() -> dict:
    """The package version, the sha256 of every source file that computes results, and the versions
    of the interpreter (and machine architecture) and of :data:`COMPUTING_DISTRIBUTIONS` (None
    where one is not installed).

    Display-only files (:data:`_DISPLAY_ONLY`) are left out. Any other edit of the package's
    source, a new version, or another release of a library it computes with gives a new identity
    and so new cache keys.
    """
    from . import __version__
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.suffix not in (".py", ".csv", ".json") or "__pycache__" in rel:
            continue
        if any(rel == d or (d.endswith("/") and rel.startswith(d)) for d in _DISPLAY_ONLY):
            continue
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return {"version": __version__, "source_sha256": h.hexdigest(), "libraries": library_versions()}


def library_versions() -> dict:
    """``{name: version or None}`` of Python, the machine architecture and
    :data:`COMPUTING_DISTRIBUTIONS`, read from the installed metadata (nothing is imported)."""
    import platform
    from importlib import metadata
    out = {"python": platform.python_version(), "machine": platform.machine()}
    for name in COMPUTING_DISTRIBUTIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


# --------------------------------------------------------------------------------------------
# The cache
# --------------------------------------------------------------------------------------------

class Cache:
    """A folder of content-addressed JSON entries (one file per job); see the module docstring.

    Parameters
    ----------
    directory : path
        Created on the first write.
    code : dict, optional
        The code identity keyed into every entry (default :func:`code_identity`); tests pass their
        own to simulate a code change.
    """

    FORMAT = 1

    def __init__(self, directory, *, code: dict | None = None):
        self.directory = Path(directory)
        self.code = code_identity() if code is None else dict(code)

    def __repr__(self):
        return f"Cache({str(self.directory)!r})"

    def key(self, kind: str, job) -> str:
        """sha256 of the canonical JSON of (kind, job, code identity)."""
        blob = _dumps({"kind": kind, "job": canonical(job), "code": self.code})
        return hashlib.sha256(blob.encode()).hexdigest()

    def path(self, kind: str, key: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in kind.rsplit(".", 1)[-1])[:40]
        return self.directory / f"{safe}-{key[:32]}.json"

    def load(self, kind: str, key: str):
        """``(found, result, problem)``: found False with problem None when there is no entry;
        found False with a one-phrase problem when the entry is unusable."""
        p = self.path(kind, key)
        held = self._held(p)
        if held is not None:
            return False, None, f"is {held}, not written by this cache (left alone, the result not stored)"
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            return False, None, None
        except (OSError, UnicodeDecodeError) as e:
            return False, None, f"unreadable ({type(e).__name__})"
        try:
            entry = json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            return False, None, "not valid JSON"
        if not isinstance(entry, dict) or not {"key", "digest", "result"} <= set(entry):
            return False, None, "malformed (missing key, digest or result)"
        if entry.get("format") != self.FORMAT or entry["key"] != key:
            return False, None, "written for another job or format"
        if digest(entry["result"]) != entry["digest"]:
            return False, None, "content does not match its digest (edited?)"
        return True, entry["result"], None

    def reuse(self, kind: str, key: str, *, warn: Callable[[str], None] | None = None,
              verify: Callable | None = None):
        """``(True, result)`` for a sound entry, else ``(False, None)``: what :func:`run_jobs`
        does with each job, for callers that cache one result of their own (one ``warn`` line,
        default :class:`CacheWarning`, about an entry that was there but unusable).

        Parameters
        ----------
        kind, key : str
            As for :meth:`load`.
        warn : callable, optional
            ``warn(line)``.
        verify : callable, optional
            ``verify(None, result)``: None for a result to use, else why not (as ``run_jobs``'s).
        """
        return _reuse(self, kind, key, None, verify, warn)

    @staticmethod
    def _held(p: Path) -> str | None:
        """What holds an entry's name that this cache never writes (a symbolic link, a folder,
        another special file), or None (a regular file, or nothing)."""
        if p.is_symlink():
            return "a symbolic link"
        if p.is_dir():
            return "a folder"
        return "not a regular file" if p.exists() and not p.is_file() else None

    def store(self, kind: str, key: str, job, result, *, warn: Callable[[str], None] | None = None) -> bool:
        """Write one entry atomically (temporary file + rename; the folder is checked and created
        by the write); True when written. An entry's name held by something this cache did not
        write, a symbolic link (whose target a write would replace: a user's file) or a folder, is
        left alone and the result not stored (:meth:`load` said so, in the one line about that
        entry); an entry that cannot be written gets one ``warn`` line (default
        :class:`CacheWarning`), the result not stored. The run goes on.

        Parameters
        ----------
        kind, key : str
            As for :meth:`load`.
        job
            The job (stored with the entry, canonical JSON).
        result
            JSON-ready result.
        warn : callable, optional
            ``warn(line)``.
        """
        from ._fsio import write_text
        p = self.path(kind, key)
        if self._held(p) is not None:
            return False
        entry = {"format": self.FORMAT, "kind": kind, "key": key, "code": self.code, "job": canonical(job),
                 "digest": digest(result), "result": result}
        try:
            write_text(p, json.dumps(entry, indent=1, allow_nan=True), name="cache")
        except InputError as e:
            if not self.directory.is_dir():  # the folder itself: the caller's output error
                raise
            (warn or _default_warn)(f"cache entry {show(p.name)} not stored ({e})")
            return False
        return True


def as_cache(cache) -> Cache | None:
    """``None``, a :class:`Cache`, or a folder path (made into a :class:`Cache`)."""
    if cache is None or isinstance(cache, Cache):
        return cache
    return Cache(cache)


# --------------------------------------------------------------------------------------------
# Workers
# --------------------------------------------------------------------------------------------

@contextlib.contextmanager
def ctrl_c_blocked(*, resource_tracker: bool = False, sigterm: bool = False):
    """Ctrl-C (SIGINT) blocked in the calling thread for the block, for starting processes and
    threads that must not get it: they inherit the mask (a fork or spawn keeps it across exec), so
    a terminal's Ctrl-C, which goes to the whole process group, cannot interrupt them before they
    ignore it, or ever. A Ctrl-C sent meanwhile reaches this process once the block ends.

    ``resource_tracker``: start multiprocessing's resource tracker first (spawn and forkserver
    start it with their first process, and starting it unblocks the signals it blocks meanwhile,
    Ctrl-C included, in the thread that starts it). ``sigterm``: block SIGTERM too (forked workers
    inherit the command line's SIGTERM handler until their initializer resets it; they must
    unblock both themselves).
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    if resource_tracker:
        from multiprocessing import resource_tracker as tracker
        tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM} if sigterm else {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _set_parent_death_signal() -> None:
    """Linux: ask the kernel to send SIGTERM to this process when its parent dies."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(1)


def _worker_init(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the calling process's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the pool's terminate() (the command line's handler is not ours)
    if hasattr(signal, "pthread_sigmask"):  # forked with both blocked (_pool_map): now set as above
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    _set_parent_death_signal()
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _indexed(item):
    fn, i, job = item
    return i, fn(job)


def _pool_map(fn, items: list, workers: int):
    """Yield ``(i, fn(job))`` for ``(i, job)`` in ``items`` as they finish, over a process pool
    that is terminated (not joined) on any exception, Ctrl-C included."""
    import multiprocessing as mp
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    # The workers are forked with Ctrl-C blocked, until _worker_init ignores it: one in that instant
    # would otherwise raise KeyboardInterrupt in them (a traceback each). The pool's threads keep it
    # blocked (so do the workers they start to replace one that died).
    pool = None
    try:  # created inside the try: a Ctrl-C held back meanwhile is delivered as the mask is lifted
        with ctrl_c_blocked(resource_tracker=ctx.get_start_method() != "fork", sigterm=True):
            pool = ctx.Pool(min(workers, len(items)), initializer=_worker_init, initargs=(os.getpid(),))
        it = pool.imap_unordered(_indexed, [(fn, i, j) for i, j in items])
        for _ in range(len(items)):
            while True:  # short waits keep the calling process responsive to signals
                try:
                    yield it.next(timeout=0.2)
                    break
                except mp.TimeoutError:
                    continue
        pool.close()
        pool.join()
    except BaseException:
        if pool is not None:
            pool.terminate()
            pool.join()
        raise


# --------------------------------------------------------------------------------------------
# The runner
# --------------------------------------------------------------------------------------------

def _group(jobs, cache, kind):
    """Keys of the jobs, the first index of each key, and the later indices of the same key
    (identical jobs run once; without a cache, jobs that cannot be written down are each their own)."""
    if cache is not None:
        keys = [cache.key(kind, j) for j in jobs]
    elif len(jobs) < 2:  # nothing to merge (a search's one lockstep part): no key to write down
        keys = [str(i) for i in range(len(jobs))]
    else:
        try:
            keys = [_dumps(canonical(j)) for j in jobs]
        except TypeError:
            keys = [str(i) for i in range(len(jobs))]
    first: dict[str, int] = {}
    followers: dict[str, list[int]] = {}
    for i, k in enumerate(keys):
        if k in first:
            followers[k].append(i)
        else:
            first[k], followers[k] = i, []
    return keys, first, followers


def _reuse(cache, kind, key, job, verify, warn):
    """``(True, result)`` for a sound entry; else ``(False, None)``, after one ``warn`` line
    when an entry was there but unusable (``warn`` None: :class:`CacheWarning`)."""
    found, result, problem = cache.load(kind, key)
    if found and verify is not None:
        problem = verify(job, result)
        found = problem is None
    if not found and problem:
        (warn or _default_warn)(f"cache entry {show(cache.path(kind, key).name)} {problem}: recomputed")
    return found, result if found else None


def _default_warn(message: str) -> None:
    warnings.warn(message, CacheWarning, stacklevel=3)


def run_jobs(fn: Callable, jobs: Sequence, *, workers: int | None = None,
             progress: Callable[[int, int, str], None] | None = None, cache=None, kind: str | None = None,
             verify: Callable[[Any, Any], str | None] | None = None,
             warn: Callable[[str], None] | None = None, scheduler=None,
             prepare: Callable[[list, int], None] | None = None) -> list:
    """``[fn(job) for job in jobs]``, over ``workers`` processes, through ``cache``.

    Parameters
    ----------
    fn : module-level callable, job -> result (JSON-ready data when a cache is used).
    jobs : sequence of jobs (see the module docstring).
    workers : processes (default all cores; 1 runs here).
    progress : ``progress(done, total, note)``, called here after each job (cached ones first).
    cache : :class:`Cache`, a folder path, or None.
    kind : the job kind keyed into the cache (default ``fn``'s module and name); change it when
        ``fn``'s meaning changes without a source change (it never does in a released version).
    verify : ``verify(job, result) -> None | str``: called on each reused entry; a string (the
        reason) rejects the entry, which is then recomputed; the empty string rejects it without a
        warning (a result the caller cannot vouch for by design, not a damaged one: a search that
        found no gait, whose cached "nothing" could as well be an erased number).
    warn : ``warn(line)``, told in one line about each rejected entry (default:
        :class:`CacheWarning` through :mod:`warnings`).
    scheduler : :class:`omegaturn.cluster.Cluster` or ``distributed.Client``, optional
        Run the jobs on this Dask cluster (default: the one of an enclosing
        :func:`omegaturn.cluster.using` block, else the local pool); a job that fails there raises
        :class:`omegaturn.cluster.JobError` naming the job (bad input and not converged pass
        through as themselves, as from the local pool).
    prepare : ``prepare(jobs, workers)``, optional
        Called here with the jobs that are not in the cache, just before the local pool starts
        (never for a Dask cluster or a single worker): work that every job needs, done once in
        this process, is inherited by the forked workers (the rock piles of
        :func:`omegaturn.sim.rockpile.prepare_piles`) instead of being redone in each of them.

    Returns
    -------
    list : the results in the order of ``jobs``. Identical jobs (same key) run once.
    """
    jobs = list(jobs)
    if scheduler is None and "omegaturn.cluster" in sys.modules:  # a using() block needs the module
        scheduler = sys.modules["omegaturn.cluster"].current()
    if workers is not None:
        workers = check_int("workers", workers, 1, 1024)
    elif scheduler is None:
        workers = default_workers()
    run = _Run(jobs, progress=progress or None,  # False (old "no bar" spelling) means none
               cache=as_cache(cache), kind=kind or f"{fn.__module__}.{fn.__qualname__}", warn=warn or _default_warn)
    todo = run.reuse(verify, run.warn)
    if workers == 1 or (len(todo) <= 1 and scheduler is None) or not todo:
        for i, job in todo:
            run.finished(i, fn(job))
    else:
        if scheduler is not None:
            from .cluster import map_jobs
            results = map_jobs(fn, todo, scheduler, total=len(jobs))
        else:
            if prepare is not None:
                prepare([j for _, j in todo], workers)
            results = _pool_map(fn, todo, workers)
        try:
            for i, result in results:
                run.finished(i, result)
        finally:
            results.close()  # an error here (or Ctrl-C) terminates the pool now, not at garbage collection
    return run.results()


class _Run:
    """The bookkeeping of one :func:`run_jobs` call: keys, cache reuse, results in job order,
    progress. Lives in the calling process only (workers see just ``fn`` and their job)."""

    def __init__(self, jobs, *, progress, cache, kind, warn):
        self.jobs, self.progress, self.cache, self.kind, self.warn = jobs, progress, cache, kind, warn
        self.out: list = [None] * len(jobs)
        self.done = 0
        self.keys, self.first, self.followers = _group(jobs, cache, kind)

    def tick(self, note: str) -> None:
        self.done += 1
        if self.progress:
            self.progress(self.done, len(self.jobs), note)

    def reuse(self, verify, warn) -> list:
        """Fill the results found in the cache; returns the ``(index, job)`` pairs still to run."""
        hits: set[int] = set()
        for i in self.first.values() if self.cache is not None else ():
            found, result = _reuse(self.cache, self.kind, self.keys[i], self.jobs[i], verify, warn)
            if found:
                self.out[i] = result
                hits.add(i)
                self.tick("cached")
        return [(i, self.jobs[i]) for i in self.first.values() if i not in hits]

    def finished(self, i: int, result) -> None:
        if self.cache is not None:
            result = json.loads(json.dumps(result, allow_nan=True))  # the form a cached run returns
            self.cache.store(self.kind, self.keys[i], self.jobs[i], result, warn=self.warn)
        self.out[i] = result
        self.tick("")

    def results(self) -> list:
        for k, i in self.first.items():
            for j in self.followers[k]:
                self.out[j] = self.out[i]
                self.tick("same job")
        return self.out
