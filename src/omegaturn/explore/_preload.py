"""Imported by the explorer's fork server only, before it forks any job (:mod:`.jobs`).

The server was started with Ctrl-C blocked (:func:`.jobs.start_job_server`): it ignores Ctrl-C
from here on (as multiprocessing's fork server does for itself afterwards; each job restores the
default). It runs :func:`.jobs.warm_up`, ending at once if the explorer goes away meanwhile (it
would otherwise finish a warm-up nobody will use, holding the explorer's output open), then
writes its pid to the file named by :data:`.jobs.READY_ENV`, from which on jobs are forked from
it, and removes that file when it exits.
"""

import atexit
import os
import signal
import sys
import threading

signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

_explorer = os.getppid()
_warm = threading.Event()


def _watch():
    while not _warm.wait(0.1):
        if os.getppid() != _explorer:
            os._exit(0)


_watcher = threading.Thread(target=_watch, daemon=True)
_watcher.start()
try:
    from .jobs import READY_ENV, warm_up

    warm_up()
finally:
    _warm.set()
    _watcher.join()  # single-threaded again before the server forks any job


def _ready(path: str) -> None:
    """Write this server's pid to ``path`` (atomically) and remove the file when the server ends."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w") as f:
            f.write(str(os.getpid()))
        os.replace(tmp, path)
    except OSError as e:
        print(f"omegaturn explore: the job server cannot write {path} ({e.strerror}); jobs are spawned",
              file=sys.stderr)
        return
    atexit.register(lambda: os.path.exists(path) and os.remove(path))


if os.environ.get(READY_ENV):
    _ready(os.environ[READY_ENV])
