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

__all__ = ["Terminated", "sigterm_as_interrupt", "how_stopped", "command_signals", "swallowed", "exit_quietly_on_signal",
           "SignalRecord"]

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


class SignalRecord:
    """What one :func:`command_signals` block saw: the signals its handlers raised as exceptions,
    and the timer of a signal sent again (cancelled when the block ends)."""

    def __init__(self):
        self.raised: list[int] = []
        self.timer = None


@contextlib.contextmanager
def command_signals():
    """The command line's handlers for the block (main thread only; elsewhere a no-op): Ctrl-C
    raises ``KeyboardInterrupt`` and SIGTERM :class:`Terminated`, as :func:`sigterm_as_interrupt`,
    and each is recorded in the :class:`SignalRecord` the block yields. Python drops an exception
    raised where it cannot propagate (a garbage collector callback, a ``__del__``: Dask's GC
    diagnosis once swallowed a Ctrl-C, printed five lines and let the run finish with exit 0);
    such a drop is caught by the unraisable hook, which sends the signal again from a timer so
    that it lands in ordinary code, and :func:`swallowed` tells a caller that an interrupt never
    reached it."""
    import sys
    record = SignalRecord()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return

    def handler(signum, frame):
        record.raised.append(signum)
        raise Terminated("SIGTERM") if signum == signal.SIGTERM else KeyboardInterrupt

    def unraisable(u, previous=sys.unraisablehook):
        if isinstance(u.exc_value, KeyboardInterrupt) and record.raised:
            # again, from a timer: its handler then runs in the main thread's ordinary code, after
            # the callback that dropped it (raise_signal here would raise inside this hook)
            import os
            if record.timer is None or not record.timer.is_alive():  # dropped again: again
                record.timer = threading.Timer(0.01, os.kill, args=(os.getpid(), record.raised[-1]))
                record.timer.daemon = True
                record.timer.start()
            return
        previous(u)

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    old_hook, sys.unraisablehook = sys.unraisablehook, unraisable
    _OPEN.append(record)
    try:
        yield record
    finally:
        _OPEN.remove(record)
        if record.timer is not None:
            record.timer.cancel()  # the block is over: the caller gets no late interrupt
            record.timer.join()
        sys.unraisablehook = old_hook
        for sig, h in old.items():
            signal.signal(sig, h)


#: The records of the :func:`command_signals` blocks now open (innermost last).
_OPEN: list = []


def handled() -> None:
    """Say that the interrupt the innermost :func:`command_signals` block saw was handled where it
    landed (the explorer stops on Ctrl-C with exit 0): :func:`swallowed` then reports none."""
    if _OPEN:
        _OPEN[-1].raised.clear()


def swallowed(record: SignalRecord) -> tuple[str, int] | None:
    """After a :func:`command_signals` block that ended without an interrupt: ``(word, code)`` of
    a signal that arrived in it and whose exception was dropped on the way (None if none was)."""
    return _stopped_by(record.raised[-1]) if record.raised else None


def _stopped_by(signum: int) -> tuple[str, int]:
    """The one line's word and the exit code of a stop by ``signum`` (SIGTERM or Ctrl-C)."""
    return ("terminated (SIGTERM)", EXIT_TERMINATED) if signum == signal.SIGTERM else ("interrupted", EXIT_INTERRUPTED)


def exit_quietly_on_signal() -> None:
    """For the rest of the process (the command's work is done, it is exiting): Ctrl-C or SIGTERM
    ends it at once with its one line and exit code, instead of a KeyboardInterrupt escaping into
    the interpreter's shutdown (which killed the process by SIGINT with no line)."""
    import os
    import sys

    def handler(signum, frame):
        word, code = _stopped_by(signum)
        try:
            sys.stdout.flush()
        except Exception:  # noqa: BLE001 - a closed pipe: nothing more to say there
            pass
        os.write(2, f"omegaturn: {word}\n".encode())
        os._exit(code)

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, handler)


def exit_now(code: int):
    """End the process here with ``code``, the command's work done: its other threads are waited
    for and its ``atexit`` functions run (a Dask client's close, multiprocessing's clean-up) as in
    a normal exit, with :func:`exit_quietly_on_signal`'s handlers in place, then the standard
    streams are flushed and the process ends. The interpreter's own shutdown after that (module
    teardown, about 30 ms after a simulation) is skipped: Python restores the default handlers
    during it, and a Ctrl-C or SIGTERM then killed the process with no line (a reviewer: 4 of 4
    signals 5-20 ms after the last line of ``omegaturn simulate``).

    Parameters
    ----------
    code : int
        The exit code.
    """
    import atexit
    import os
    import sys
    getattr(threading, "_shutdown", lambda: None)()  # what a normal exit does first: join the threads
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe: nothing more to say there
            pass
    os._exit(code)


def how_stopped() -> tuple[str, int]:
    """``("interrupted", 130)`` for Ctrl-C, ``("terminated (SIGTERM)", 143)`` for SIGTERM: what the
    ``KeyboardInterrupt`` being handled (in an ``except`` block) was."""
    import sys
    return _stopped_by(signal.SIGTERM if isinstance(sys.exc_info()[1], Terminated) else signal.SIGINT)
