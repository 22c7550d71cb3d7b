"""The ``omegaturn`` console script (``[project.scripts]``): Ctrl-C or SIGTERM from its first
moment is the command line's one line and exit code.

Importing the command line (``argparse`` and the CLI module, about 25 ms) comes before
:func:`omegaturn.cli.main` installs its handlers; a Ctrl-C meanwhile was a traceback, or, raised
inside an import lock's callback, was printed as ignored and the command ran to the end with exit 0.
Here the process holds handlers that end it at once with the line (nothing has been done yet that
needs cleaning up) until ``main`` takes over. Only this process's own start does this: importing
:mod:`omegaturn.cli` sets no handler.
"""

import os
import sys

import _signal  # the C module: ``signal`` imports enum first, 11 ms of the window this closes


def _early(signum, frame):  # pragma: no cover - exercised in a subprocess (tests/test_interrupt.py)
    os.write(2, b"omegaturn: interrupted\n" if signum == _signal.SIGINT else b"omegaturn: terminated (SIGTERM)\n")
    os._exit(130 if signum == _signal.SIGINT else 143)


def run():
    """Run the ``omegaturn`` command (:func:`omegaturn.cli.main` on ``sys.argv``) and exit."""
    previous = {}
    for sig in (_signal.SIGINT, _signal.SIGTERM):
        if _signal.getsignal(sig) != _signal.SIG_IGN:  # an inherited "ignore" stays as it was
            previous[sig] = _signal.signal(sig, _early)
    from .cli import main
    for sig, handler in previous.items():
        _signal.signal(sig, handler)
    sys.exit(main())
