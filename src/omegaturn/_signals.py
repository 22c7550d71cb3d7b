"""SIGTERM handled like Ctrl-C (the command line's, the servo runner's).

Python's default action for SIGTERM (``kill PID``, what a batch scheduler such as Slurm sends when
a job runs out of time) ends the process at once, without running ``finally`` blocks: a temporary
file being written (:func:`omegaturn._fsio.atomic_path`) stays behind, a servo keeps its torque.
:func:`sigterm_as_interrupt` turns it into :class:`Terminated`, a ``KeyboardInterrupt``, so every
clean-up that Ctrl-C runs runs for it too.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Terminated", "sigterm_as_interrupt", "how_stopped"]

#: Exit codes as a shell reports the signals: 128 + SIGINT, 128 + SIGTERM.
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill PID``) during a run, handled like Ctrl-C."""


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Turn SIGTERM into :class:`Terminated` for the block, in the main thread (elsewhere a no-op:
    only the main thread can set a handler)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated("SIGTERM")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def how_stopped() -> tuple[str, int]:
    """``("interrupted", 130)`` for Ctrl-C, ``("terminated (SIGTERM)", 143)`` for SIGTERM: what the
    ``KeyboardInterrupt`` being handled (in an ``except`` block) was."""
    import sys
    if isinstance(sys.exc_info()[1], Terminated):
        return "terminated (SIGTERM)", EXIT_TERMINATED
    return "interrupted", EXIT_INTERRUPTED
