import os

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import pytest


def _sigint_default() -> None:
    """``preexec_fn`` of a subprocess that a test interrupts: Ctrl-C's default disposition.

    A shell without job control starts background commands with SIGINT ignored (``make test &``,
    ``nohup ... &``), a child inherits that, and Python then never raises KeyboardInterrupt: the
    interruption tests would time out for a reason that is not the code's."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def sigint_default():
    """The ``preexec_fn`` that gives a test's subprocess Ctrl-C's default disposition."""
    return _sigint_default


@pytest.fixture
def sigint_raises():
    """Within the test, SIGINT raises KeyboardInterrupt in this process, as in a terminal (see
    :func:`_sigint_default`: an inherited SIG_IGN would swallow the test's own Ctrl-C)."""
    import signal
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.fixture
def examples_dir():
    return Path(__file__).resolve().parent.parent / "examples"
