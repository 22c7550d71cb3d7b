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


def pytest_collection_modifyitems(config, items):
    """Every test marked ``slow`` says why (``@pytest.mark.slow(reason="...")``): the mark moves it
    from ``make test`` to ``make test-slow`` (CI runs both), so the reason is the review's evidence
    that it belongs there (it starts other programs, fuzzes, or runs whole studies; see
    docs/development.md)."""
    bad = [item.nodeid for item in items
           if (m := item.get_closest_marker("slow")) is not None and not str(m.kwargs.get("reason", "")).strip()]
    if bad:
        raise pytest.UsageError(f"marked slow without a reason: {', '.join(bad[:5])}")
