"""Long actions of the explorer in a background process: optimize, MuJoCo trial.

A :class:`BackgroundJob` runs a module-level worker ``fn(payload, progress) -> dict`` in its own
process, so the page stays responsive while it computes and a cancel stops it at once (the process
is terminated; nothing it computed is kept). Progress follows the package's one contract,
``progress(done, total, note)``; the worker's calls travel back through a queue and
:meth:`BackgroundJob.poll` collects them. Payloads and results are plain JSON-like data (gait-file
mappings, lists of numbers), never pickled library objects.

Job processes are forked from one fork server (multiprocessing's ``forkserver`` start method, on
Linux; ``spawn`` elsewhere): a fresh, single-threaded process, started with the explorer
(:func:`start_job_server`), that has imported the workers' modules and loaded their compiled
kernels once (:func:`warm_up`), so a job starts in about 0.1 s instead of paying 1-1.5 s of imports
and kernel loads (forking the threaded server itself would not be safe; the fork server holds
about 220 MB). Jobs are spawned, as before, in a process that has not started the fork server,
until its warm-up has ended (:func:`job_server_ready`; about 1.7 s, far longer while numba's cache
is cold: starting a job never waits for it), and where the server cannot import its preload module
at all (multiprocessing ignores that ImportError). The fork server ignores Ctrl-C and ends when
the explorer does; a job gets Ctrl-C's default action, and ends by itself when the explorer is
gone, even killed.

Errors stay one line: an ``InputError`` is shown as its message; any other exception as
``"<kind> failed: <Type>: <message>"`` (its traceback goes to the server's stderr, not the page).
"""

from __future__ import annotations

import atexit
import importlib.util
import multiprocessing as mp
import os
import queue as _queue
import secrets
import signal
import sys
import tempfile
import threading
import time
import traceback

__all__ = ["BackgroundJob", "optimize_worker", "mujoco_worker", "start_job_server", "job_server_ready", "warm_up"]

#: What the fork server imports before it forks any job (:mod:`omegaturn.explore._preload`).
PRELOAD = ("omegaturn.explore._preload",)
#: The environment variable that names the file the fork server creates once it is warm (and
#: removes when it exits); until then jobs are spawned, so that starting one never waits.
READY_ENV = "OMEGATURN_JOB_SERVER_READY"
_ready_file: list = [None]


def _exit_with_the_explorer() -> None:
    """End this job process as soon as the process that started it is gone, even killed (the
    parent's sentinel: for a fork server's job it is the pipe the explorer holds open)."""
    parent = mp.parent_process()
    if parent is None:
        return

    def watch():
        from multiprocessing.connection import wait
        wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _child(fn, payload, q):
    """Body of the job process: run ``fn`` and post progress, then the result or one error line."""
    from .._validate import InputError
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends a job quietly (the fork server ignores it)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _exit_with_the_explorer()

    def progress(done, total, note=""):
        q.put(("progress", (int(done), int(total), str(note))))

    try:
        q.put(("done", fn(payload, progress)))
    except InputError as e:
        q.put(("error", str(e)))
    except Exception as e:  # the user sees one line; the traceback goes to the server log
        traceback.print_exc(file=sys.stderr)
        msg = str(e).splitlines()[0] if str(e) else ""
        q.put(("error", f"{payload.get('kind', 'job')} failed: {type(e).__name__}: {msg}"[:300]))


def _linux_fork_server() -> bool:
    """Whether jobs may fork from a fork server here: Linux only (macOS's system libraries are not
    safe to fork once loaded, which is why Python spawns there by default)."""
    return sys.platform.startswith("linux") and "forkserver" in mp.get_all_start_methods()


#: The server's environment, besides :data:`READY_ENV`: one BLAS/OpenMP thread, so that it is
#: single-threaded when it forks (a thread pool would be copied half-way; the jobs' matrices are
#: small, and results do not depend on the thread count: ``omegaturn._threads``).
_SERVER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def start_job_server() -> None:
    """Start the fork server of the job processes now, or again if it died (``omegaturn explore``
    does at start-up, so that it warms up while the first page loads; each later job started in
    this process checks it). Nothing to do outside Linux.

    Ctrl-C is blocked in the calling thread while the server starts, so the server starts with
    it blocked, then ignores it (:mod:`omegaturn.explore._preload`): a Ctrl-C for the explorer
    never interrupts the warm-up with a traceback, and a Ctrl-C sent meanwhile reaches the
    explorer once it is unblocked.
    """
    if not _linux_fork_server():
        return
    from multiprocessing import forkserver

    from .._jobs import ctrl_c_blocked
    mp.get_context("forkserver").set_forkserver_preload(list(PRELOAD))
    if _ready_file[0] is None:
        name = f"omegaturn-jobs-{os.getpid()}-{secrets.token_hex(6)}.ready"
        _ready_file[0] = os.path.join(tempfile.gettempdir(), name)
        atexit.register(_remove_ready_file)
    env = dict(_SERVER_ENV, **{READY_ENV: _ready_file[0]})
    before = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # the server inherits them
    try:
        with ctrl_c_blocked(resource_tracker=True):
            forkserver.ensure_running()
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def job_server_ready() -> bool:
    """Whether this process's fork server is running and has finished its warm-up (jobs are then
    forked from it): its ready file names a live server process."""
    try:
        with open(_ready_file[0]) as f:
            pid = int(f.read())
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, TypeError, ValueError, IndexError):
        return False


def _remove_ready_file():
    try:
        os.remove(_ready_file[0])
    except (OSError, TypeError):
        pass


def _context():
    """The fork server once it is warm (:func:`job_server_ready`), else ``spawn``."""
    if _ready_file[0] is not None and _linux_fork_server():
        start_job_server()  # relaunched if it died (it then warms up again; jobs spawn meanwhile)
        if job_server_ready():
            return mp.get_context("forkserver")
    return mp.get_context("spawn")


def _quiet(done, total, note=""):
    pass


def warm_up() -> None:
    """Import the workers' modules and load their compiled kernels: a small optimization of the
    template's example and, where MuJoCo is installed, a short trial (the fork server runs this
    once, :mod:`omegaturn.explore._preload`). Best effort: a failure is one line on stderr and
    means only that jobs start cold (a job then reports its own error)."""
    try:
        from .inputs import ExplorerInputs
        gait = ExplorerInputs.example().file_dict()
        optimize_worker({"gait": gait, "n_starts": 2, "n_local": 1, "n_steps": 16}, _quiet)
        if importlib.util.find_spec("mujoco") is not None:
            mujoco_worker({"gait": gait, "cycles": 1, "period_s": 0.5, "max_frames": 2}, _quiet)
    except Exception as e:  # noqa: BLE001 - a warm-up must not stop the server from forking jobs
        print(f"omegaturn explore: the job processes' warm-up failed ({type(e).__name__}: "
              f"{str(e)[:200]}); jobs start cold", file=sys.stderr)


class BackgroundJob:
    """One worker run in its own process (see the module docstring): forked from the fork server
    once this process has started one (:func:`start_job_server`) and it is warm, else spawned.

    Attributes after :meth:`poll`: ``progress`` ``(done, total, note)`` or None, ``result`` (the
    worker's dict) or None, ``error`` (one line) or None, ``done`` (finished, failed or cancelled).

    Parameters
    ----------
    fn : callable
        A module-level worker ``fn(payload, progress) -> dict`` (e.g. :func:`optimize_worker`);
        it must be importable by the job process.
    payload : dict
        The worker's input, plain JSON-like data; it is passed with ``kind`` added.
    kind : str
        The job's name (e.g. ``"optimize"``), used in its error lines.
    """

    def __init__(self, fn, payload: dict, *, kind: str):
        self.kind = kind
        self.progress = None
        self.result = None
        self.error = None
        self.cancelled = False
        self.t0 = time.perf_counter()
        ctx = _context()
        self._q = ctx.Queue()
        self._p = ctx.Process(target=_child, args=(fn, dict(payload, kind=kind), self._q), daemon=True)
        self._p.start()

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t0

    @property
    def alive(self) -> bool:
        """The job's process is still running."""
        return self._p.is_alive()

    @property
    def done(self) -> bool:
        return self.result is not None or self.error is not None or self.cancelled

    def poll(self) -> bool:
        """Collect what the worker posted; True when the job is over."""
        self._drain(None)
        if not self.done and not self._p.is_alive():
            # Ended since the look above: what it posted last may still be in flight (several
            # messages: its last progress, then its result), or it was killed without posting.
            self._drain(0.5)
            if not self.done:
                self.error = f"{self.kind} stopped unexpectedly (exit code {self._p.exitcode})"
        if self.done:
            self._close()
        return self.done

    def _drain(self, timeout: float | None) -> None:
        """Take the worker's messages until none is left (waiting up to ``timeout`` s for each;
        None: not waiting) or the job is done."""
        while not self.done:
            try:
                kind, value = self._q.get_nowait() if timeout is None else self._q.get(timeout=timeout)
            except (_queue.Empty, OSError, EOFError, ValueError):
                return
            if kind == "progress":
                self.progress = value
            elif kind == "done":
                self.result = value
            else:
                self.error = value

    def cancel(self) -> None:
        """Stop the worker now (terminate its process)."""
        if not self.done:
            self.cancelled = True
        self._close()

    def _close(self):
        if self._p.is_alive():
            self._p.terminate()
        self._p.join(timeout=5)
        if self._p.is_alive():  # pragma: no cover - terminate is enough on every tested system
            self._p.kill()
            self._p.join(timeout=5)


# --------------------------------------------------------------------------------------------
# Workers (module level: they run in the job process)
# --------------------------------------------------------------------------------------------

def optimize_worker(payload: dict, progress) -> dict:
    """Maximize |turning per cycle| starting from the current gait.

    The current two-wave (or geometric) gait is the first start of
    :func:`omegaturn.design.maximize_turning` on its robot, k_f, k_o and medium, before the seeded
    random starts; the result is never worse than that start when it is feasible. Payload: ``gait``
    (a gait-file mapping), ``medium``, ``n_steps``, ``n_starts``, ``n_local``, ``seed``.

    Parameters
    ----------
    payload : dict
        ``gait`` (a gait-file mapping, robot keys included), and optionally ``medium`` (a
        :func:`~omegaturn.media.parse_medium` spec, default Coulomb), ``n_steps`` (solver steps
        per cycle, default 64), ``n_starts`` (default 16), ``n_local`` (default 3) and ``seed``
        (default 0).
    progress : callable
        ``progress(done, total, note)``, passed on to the optimizer.

    Returns
    -------
    dict
        ``ok``, ``message``, ``feasible``, ``converged``, ``time_s``, ``n_evaluations``, and when
        a gait was found ``gait`` (its gait-file mapping with the robot) and ``objective_deg``.
    """
    from ..design import OptimizeSettings, TwoWaveFamily, maximize_turning
    from ..geometry.shape_space import as_two_wave
    from ..io import gait_from_dict, robot_to_dict
    from ..media import parse_medium
    from ..quasistatic import SolverSettings

    gait, robot = gait_from_dict(payload["gait"])
    tw = as_two_wave(gait)
    family = TwoWaveFamily.for_robot(robot, k_f=tw.k_f, k_o=tw.k_o)
    x0 = [getattr(tw, n) for n in family.NAMES]
    optimizer = OptimizeSettings(n_starts=int(payload.get("n_starts", 16)), n_local=int(payload.get("n_local", 3)))
    opt = maximize_turning(family, robot, x0s=[x0], medium=parse_medium(payload.get("medium")),
                           seed=int(payload.get("seed", 0)), optimizer=optimizer,
                           solver=SolverSettings(n_steps=int(payload.get("n_steps", 64))), progress=progress)
    out = {"ok": opt.gait is not None, "message": opt.message, "feasible": bool(opt.feasible),
           "converged": bool(opt.converged), "time_s": float(opt.time_s),
           "n_evaluations": int(opt.n_evaluations)}
    if opt.gait is not None:
        d = opt.gait.to_file_dict()
        r = robot_to_dict(robot)  # every robot key: a per-link robot stays per-link
        r.pop("joints")
        d.update(r)
        out["gait"] = d
        out["objective_deg"] = float(opt.objective_deg)
    return out


def mujoco_worker(payload: dict, progress) -> dict:
    """One open-loop MuJoCo trial of the current gait on flat ground (:func:`omegaturn.sim.run_trial`).

    Payload: ``gait`` (a gait-file mapping), ``mirrored``, ``cycles``, ``period_s``. Returns the
    status, the turn per cycle (deg) and, for the animation, the links' poses at up to
    ``max_frames`` instants: ``link_angle`` (F, N+1) rad, ``link_centre`` (F, N+1, 2) m.

    Parameters
    ----------
    payload : dict
        ``gait`` (a gait-file mapping, robot keys included), and optionally ``mirrored`` (bool),
        ``cycles`` (default 2), ``period_s`` (s per cycle, default 10.0) and ``max_frames``
        (default 120).
    progress : callable
        ``progress(done, total, note)``: called at the start and the end of the trial.

    Returns
    -------
    dict
        ``status``, ``message``, ``per_cycle_deg``, ``mean_deg``, ``wall_s``, ``t`` (s),
        ``link_angle``, ``link_centre``, ``cycles``, ``period_s``.
    """
    from .._validate import InputError
    from ..gaits import mirror
    from ..io import gait_from_dict
    try:
        from ..sim import SimSettings, run_trial
    except ImportError:
        raise InputError("mujoco: not installed; install the optional extra (pip install omegaturn[sim])") from None
    import numpy as np

    gait, robot = gait_from_dict(payload["gait"])
    if payload.get("mirrored"):
        gait = mirror(gait)
    sim = SimSettings(cycles=int(payload.get("cycles", 2)), period_s=float(payload.get("period_s", 10.0)))
    progress(0, 1, "simulating")
    tr = run_trial(gait, robot, sim=sim)
    progress(1, 1, "done")
    K = len(tr.t)
    idx = np.unique(np.linspace(0, K - 1, min(K, int(payload.get("max_frames", 120)))).round().astype(int))
    per = [None if not np.isfinite(v) else float(np.degrees(v)) for v in tr.per_cycle_rad]
    good = [v for v in per if v is not None]
    return {"status": tr.status, "message": tr.message, "per_cycle_deg": per,
            "mean_deg": float(np.mean(good)) if good else None, "wall_s": float(tr.wall_s),
            "t": tr.t[idx].tolist(), "link_angle": tr.link_angle[idx].tolist(),
            "link_centre": tr.link_centre[idx].tolist(), "cycles": sim.cycles, "period_s": sim.period_s}
