"""The job runner on a Dask cluster: the same jobs, the same results, on many machines.

:func:`omegaturn._jobs.run_jobs` runs its jobs in a local process pool by default. Given a
``scheduler`` (a :class:`Cluster` from :func:`connect`, or a ``distributed.Client``), it submits them
to a Dask ``distributed`` cluster instead (``pip install omegaturn[dask]``), under the same
contract:

* the results come back in the order of the jobs and are the same, bit for bit, as a local run
  with any number of workers: every seed comes from the job, never from the worker (the workers
  must run the same omegaturn code; :func:`connect` checks the code identity of the workers it finds);
* the cache (:class:`omegaturn._jobs.Cache`) is read and written by the calling process only:
  workers receive jobs and return results, so they need no shared disk;
* ``progress(done, total, note)`` is called in the calling process as each job finishes;
* a worker that dies while running a job (killed, out of memory, its machine lost) costs nothing
  but time: the scheduler runs the job again on another worker, up to its
  ``distributed.scheduler.allowed-failures`` times (default 3), and then it is reported as a
  :class:`JobError`; a job that raises is reported as a :class:`JobError` naming the job (its
  condition) and the worker, with the worker's exception as its cause. Exceptions are not retried
  (a job is deterministic: it would raise again);
* on Ctrl-C (or any error) the pending futures are cancelled before the exception goes on, and a
  ``local`` cluster is closed when its :func:`connect` block ends.

Where a call chain passes through code that takes no ``scheduler`` argument (the optimizer's
local runs, :func:`omegaturn.sim.run_trials`), ``with using(cluster):`` makes the cluster the
default of every :func:`~omegaturn._jobs.run_jobs` call inside the block that names none.

Addresses (:func:`parse_address`): ``tcp://HOST:PORT`` (or ``ws://``, ``inproc://``; not
``tls://``, ``wss://`` or ``ucx://``, which need certificates or UCX) is an existing scheduler,
e.g. one started by ``dask scheduler`` or by dask-jobqueue;
``local[:N]`` starts a ``LocalCluster`` of N single-threaded worker processes on this machine
(default: the cores this process may use), stopped when the block ends.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import logging
import re
import uuid
from typing import Any, Callable

from ._jobs import ctrl_c_blocked, run_jobs
from ._validate import InputError, NotConvergedError, show

__all__ = ["Cluster", "JobError", "SchedulerError", "connect", "using", "current", "parse_address",
           "describe_job", "run_jobs", "EXTRA_HINT"]

#: How to get the optional packages, in every message that needs them.
EXTRA_HINT = "pip install 'omegaturn[dask]'"

_PROTOCOLS = ("tcp", "ws", "inproc")
#: Protocols Dask knows that need what omegaturn does not pass: a TLS context (certificates) or the
#: UCX package. They ended in a 60-line traceback (a TypeError in distributed.Client); now one line.
_UNSUPPORTED = {"tls": "a TLS security context (certificates)", "wss": "a TLS security context (certificates)",
                "ucx": "the UCX communication package"}

_CURRENT: contextvars.ContextVar = contextvars.ContextVar("omegaturn_scheduler", default=None)


class SchedulerError(InputError):
    """The scheduler cannot be used: malformed address, no ``distributed`` package, unreachable,
    or workers that run other code (one line; the CLI exits 2)."""


class JobError(RuntimeError):
    """A job failed on the cluster (it raised, or it killed every worker it ran on).

    Parameters
    ----------
    message : str
        The one-line message: the job's position, its condition and what went wrong.
    index : int
        Position of the job in the list given to ``run_jobs``.
    job : object
        The job itself.
    condition : str
        Its short description (:func:`describe_job`).
    """

    def __init__(self, message: str, *, index: int, job, condition: str):
        super().__init__(message)
        self.index, self.job, self.condition = index, job, condition


# --------------------------------------------------------------------------------------------
# Addresses and connections
# --------------------------------------------------------------------------------------------

def parse_address(text: str) -> tuple[str, Any]:
    """``("local", n_workers or None)`` or ``("remote", address)``; :class:`SchedulerError`
    (one line naming ``scheduler``) for anything else.

    Parameters
    ----------
    text : str
        The address: ``tcp://HOST:PORT`` (or ``ws://``, ``inproc://``; ``tls://``, ``wss://`` and
        ``ucx://`` are refused: they need certificates or UCX), or ``local`` / ``local:N`` with N in
        [1, 1024]; surrounding whitespace is ignored.

    Returns
    -------
    tuple of (str, object)
        ``("local", N)`` (N None for the default number of workers) or ``("remote", address)``.

    >>> parse_address("local:4"), parse_address("tcp://10.0.0.5:8786")
    (('local', 4), ('remote', 'tcp://10.0.0.5:8786'))
    """
    if not isinstance(text, str):
        raise SchedulerError(f"scheduler: expected an address string, got {show(text)}")
    t = text.strip()
    m = re.fullmatch(r"local(?::(\d{1,4}))?", t)
    if m:
        n = None if m.group(1) is None else int(m.group(1))
        if n is not None and not 1 <= n <= 1024:
            raise SchedulerError(f"scheduler: local:N needs N in [1, 1024], got {show(text)}")
        return "local", n
    m = re.fullmatch(r"([a-z]+)://(\S+)", t)
    if m and m.group(1) in _PROTOCOLS:
        return "remote", t
    if m and m.group(1) in _UNSUPPORTED:
        raise SchedulerError(f"scheduler: {m.group(1)}:// needs {_UNSUPPORTED[m.group(1)]}, which omegaturn does not "
                             f"pass to Dask; give tcp://HOST:PORT (through an SSH tunnel for a remote cluster)")
    raise SchedulerError(f"scheduler: expected tcp://HOST:PORT (a running Dask scheduler) or local[:N], "
                         f"got {show(text)}")


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise SchedulerError(f"scheduler: needs the optional 'distributed' package ({EXTRA_HINT})") from None
    return distributed


@dataclasses.dataclass
class Cluster:
    """A connection to a Dask cluster for :func:`omegaturn._jobs.run_jobs` (see :func:`connect`).

    Parameters
    ----------
    client : distributed.Client
        The client the jobs are submitted through.
    address : str
        The scheduler's address.
    local : distributed.LocalCluster or None
        The cluster this connection started (closed by :meth:`close`), None for an existing one.
    local_pids : tuple of int
        Process ids of the local cluster's workers as it started (ended at once by
        ``close(fast=True)``).
    """

    client: Any
    address: str
    local: Any = None
    local_pids: tuple = ()

    @property
    def n_workers(self) -> int:
        """Workers connected now."""
        return len(self.client.scheduler_info().get("workers", {}))

    @property
    def dashboard_link(self) -> str | None:
        """The Dask dashboard's address (None without bokeh)."""
        try:
            return self.client.dashboard_link
        except Exception:  # pragma: no cover - no dashboard
            return None

    def close(self, *, fast: bool = False) -> None:
        """Close the client, and the local cluster if this connection started it.

        Parameters
        ----------
        fast : bool
            End the local cluster's workers first (SIGTERM), without waiting for their running
            jobs: what Ctrl-C does (leaving a ``with`` block by KeyboardInterrupt). A graceful close
            waits about 4 s for a busy worker.
        """
        try:
            self.client.close()
        finally:
            if self.local is not None:
                if fast:
                    _terminate_children(self.local_pids)
                self.local.close()
                self.local = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(fast=exc_type is not None and issubclass(exc_type, KeyboardInterrupt))


def _terminate_children(pids) -> None:
    """SIGTERM to each of ``pids`` that is still a child of this process."""
    import os
    import signal
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) != os.getpid():
                    continue  # gone, and its number taken by another process
        except (OSError, ValueError, IndexError):
            if os.path.exists("/proc/self/stat"):
                continue  # gone
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass


def _started_since(before) -> tuple:
    """Pids of this process's live multiprocessing children (a local cluster's workers) not in ``before``."""
    import multiprocessing
    return tuple(p.pid for p in multiprocessing.active_children() if p.pid not in before)


def _worker_code_identity():
    from ._jobs import code_identity
    return code_identity()


def connect(address: str, *, timeout_s: float = 5.0, check_code: bool = True,
            memory_limit: str | None = None) -> Cluster:
    """Connect to a scheduler, or start a local cluster; use as ``with connect(...) as cluster:``.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` (an existing scheduler) or ``local[:N]`` (see the module docstring).
    timeout_s : float
        How long to try to reach an existing scheduler, in (0, 600] seconds; then
        :class:`SchedulerError`.
    check_code : bool
        Refuse workers whose omegaturn code identity (version, source hash and library versions,
        :func:`omegaturn._jobs.code_identity`) differs from this process's: their results would
        neither match a local run nor be fit for the cache. Workers that join later are not checked.
    memory_limit : str, optional
        Memory per worker of a local cluster (Dask's ``"2GiB"`` form; default: Dask's share).

    Returns
    -------
    Cluster
    """
    from ._validate import check_real
    kind, arg = parse_address(address)
    timeout_s = check_real("timeout_s", timeout_s, 0.0, 600.0, lo_open=True)
    distributed = _import_distributed()
    local, before = None, set()
    if kind == "local":
        from ._jobs import default_workers
        n = default_workers() if arg is None else arg
        kw = {} if memory_limit is None else {"memory_limit": memory_limit}
        # Ctrl-C blocked while it starts: its event-loop thread, and so every worker process its
        # nannies start (then, or later to replace a lost one), inherit the mask. A terminal's
        # Ctrl-C goes to the whole process group; this process handles it (closing the cluster)
        before = set(_started_since(()))
        try:  # a Ctrl-C held back while it starts is delivered as the mask is lifted: inside the try
            with _same_numeric_environment(), ctrl_c_blocked(resource_tracker=True):
                local = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                 dashboard_address=":0", silence_logs=logging.CRITICAL, **kw)
            client = distributed.Client(local, set_as_default=False)
        except BaseException as e:
            if isinstance(e, KeyboardInterrupt):  # end the workers first: a graceful close took 2.4-3.3 s
                _terminate_children(_started_since(before))
            if local is not None:
                local.close()
            raise
        addr = local.scheduler_address
    else:
        addr = arg
        try:
            client = distributed.Client(addr, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as e:
            why = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise SchedulerError(f"scheduler: cannot reach {show(addr)} within {timeout_s:g} s "
                                 f"({show(why)})") from None
    cluster = Cluster(client=client, address=addr, local=local)
    try:
        if local is not None:
            import os
            cluster.local_pids = tuple(sorted(client.run(os.getpid).values()))
        if check_code:
            _check_worker_code(client)
    except BaseException as e:
        fast = isinstance(e, KeyboardInterrupt)
        if fast and local is not None and not cluster.local_pids:
            cluster.local_pids = _started_since(before)
        cluster.close(fast=fast)
        raise
    return cluster


#: Environment variables that set the thread count of numpy's BLAS. Dask's nanny sets them to 1 in
#: its workers by default; the local pool's workers inherit this process's. The BLAS thread count
#: changes the rounding of some products, and the optimizers amplify that into other optima, so a
#: local cluster's workers get this process's values (or none) to give the same results.
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@contextlib.contextmanager
def _same_numeric_environment():
    import os

    import dask
    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    for k in _THREAD_VARS:
        env.pop(k, None)
        if k in os.environ:
            env[k] = os.environ[k]
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
        yield


def _check_worker_code(client) -> None:
    from ._jobs import code_identity
    mine = code_identity()
    try:
        theirs = client.run(_worker_code_identity)
    except Exception as e:
        raise SchedulerError(f"scheduler: the workers cannot run omegaturn ({show(type(e).__name__ + ': ' + str(e))}); "
                             f"install the same omegaturn on them") from None
    for worker, ident in sorted(theirs.items()):
        if ident.get("version") == mine["version"] and ident.get("source_sha256") == mine["source_sha256"] \
                and ident.get("libraries") != mine.get("libraries"):
            theirs_l, mine_l = ident.get("libraries") or {}, mine.get("libraries") or {}
            diff = ", ".join(f"{k} {theirs_l.get(k)} (here {mine_l.get(k)})" for k in sorted(set(theirs_l) | set(mine_l))
                             if theirs_l.get(k) != mine_l.get(k))
            raise SchedulerError(f"scheduler: worker {show(worker)} computes with other libraries: {show(diff)}; "
                                 f"install the same versions on every worker (a result depends on them)")
        if ident != mine:
            raise SchedulerError(f"scheduler: worker {show(worker)} runs other omegaturn code (version "
                                 f"{ident.get('version')}, source {ident.get('source_sha256', '')[:12]}) than this "
                                 f"process ({mine['version']}, {mine['source_sha256'][:12]}); install the same "
                                 f"omegaturn on every worker")


@contextlib.contextmanager
def using(scheduler):
    """Within the block, :func:`~omegaturn._jobs.run_jobs` calls that name no ``scheduler`` use
    this one (a :class:`Cluster`, a ``distributed.Client``, or None for the local pool).

    Parameters
    ----------
    scheduler : Cluster, distributed.Client or None
        The default scheduler inside the block (None: the local process pool); it is also the
        value bound by ``with using(...) as name:``.
    """
    token = _CURRENT.set(scheduler)
    try:
        yield scheduler
    finally:
        _CURRENT.reset(token)


def current():
    """The scheduler set by the innermost :func:`using` block (None outside any)."""
    return _CURRENT.get()


def _client_of(scheduler):
    if isinstance(scheduler, Cluster):
        return scheduler.client
    if isinstance(scheduler, str):
        raise SchedulerError("scheduler: pass a connection (omegaturn.cluster.connect(address)), not an address")
    if not callable(getattr(scheduler, "submit", None)) or not callable(getattr(scheduler, "map", None)):
        raise SchedulerError(f"scheduler: expected an omegaturn.cluster.Cluster or a distributed.Client, got "
                             f"{show(type(scheduler).__name__)}")
    return scheduler


# --------------------------------------------------------------------------------------------
# Running jobs
# --------------------------------------------------------------------------------------------

def _short(v, depth: int = 0) -> str | None:
    """A compact spelling of the scalar content of ``v`` (None when it has none worth showing)."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return repr(v)
    if depth >= 2:
        return None
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        parts = []
        for f in dataclasses.fields(v):
            s = _short(getattr(v, f.name), depth + 1)
            if s is not None:
                parts.append(f"{f.name}={s}")
        return f"{type(v).__name__}({', '.join(parts[:6])})"
    if isinstance(v, dict):
        parts = [f"{k}={s}" for k, s in ((k, _short(x, depth + 1)) for k, x in list(v.items())[:8]) if s is not None]
        return "{" + ", ".join(parts) + "}"
    if isinstance(v, (list, tuple)) and len(v) <= 12:
        parts = [s for s in (_short(x, depth + 1) for x in v) if s is not None]
        return "(" + ", ".join(parts) + ")"
    return None


def describe_job(job, *, limit: int = 160) -> str:
    """The condition of a job in one short line: its scalar fields (and those of the dataclasses it
    holds), newlines escaped, at most ``limit`` characters.

    Parameters
    ----------
    job : object
        The job (usually a dataclass); its scalar fields, and those of the dataclasses, dicts and
        short sequences it holds (two levels deep), are shown, or else its type's name.
    limit : int
        Longest result in characters; a longer one is cut and ends with ``...``.

    Returns
    -------
    str
    """
    s = _short(job) or type(job).__name__
    s = s.replace("\n", "\\n").replace("\r", "\\r")
    return s if len(s) <= limit else s[:limit - 3] + "..."


def map_jobs(fn: Callable, items: list, scheduler, *, total: int):
    """Yield ``(i, fn(job))`` for ``(i, job)`` in ``items`` as they finish on the cluster.

    A failed job raises :class:`JobError`; on that, on Ctrl-C or on any other exception the
    futures still pending are cancelled first. ``total`` (all the jobs of the run) is only for
    the messages.
    """
    distributed = _import_distributed()
    client = _client_of(scheduler)
    name = getattr(fn, "__name__", "job")
    token = uuid.uuid4().hex[:12]
    keys = [f"omegaturn-{name}-{i}-{token}" for i, _ in items]
    futures = client.map(fn, [j for _, j in items], key=keys, pure=False, retries=0)
    where = {f.key: (i, j) for f, (i, j) in zip(futures, items)}
    try:
        for fut, result in distributed.as_completed(futures, with_results=True, raise_errors=False,
                                                       loop=client.loop):
            i, job = where[fut.key]
            if fut.status != "finished":
                raise _job_error(fut, i, job, total)
            fut.release()
            yield i, result
    except BaseException:
        client.cancel([f for f in futures if not f.done()], force=True)
        raise


def _job_error(fut, i: int, job, total: int) -> BaseException:
    """What a failed job raises here: the package's own answers (bad input, not converged)
    unchanged, as from the local pool (the command line's exit 2 and 3), with a note naming the
    job; anything else as a :class:`JobError` naming the job, the worker's exception its cause."""
    cond = describe_job(job)
    try:
        exc = fut.exception(timeout=10)
    except Exception as e:  # pragma: no cover - the future was lost as well
        exc = e
    if isinstance(exc, (InputError, NotConvergedError)):
        exc.add_note(f"job {i + 1} of {total} ({cond}), on the Dask cluster")
        return exc
    if type(exc).__name__ == "KilledWorker":
        msg = (f"job {i + 1} of {total} ({cond}) killed every worker it ran on (it crashed them or exhausted "
               f"their memory; distributed.scheduler.allowed-failures)")
    else:
        msg = f"job {i + 1} of {total} ({cond}) failed: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    err = JobError(msg, index=i, job=job, condition=cond)
    err.__cause__ = exc if isinstance(exc, BaseException) else None
    return err
