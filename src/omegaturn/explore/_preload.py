"""Imported by the explorer's fork server only, before it forks any job (:mod:`.jobs`): runs
:func:`.jobs.warm_up` with Ctrl-C ignored, then gives Ctrl-C its default action again, which the
jobs forked from the server inherit (the server itself ignores Ctrl-C after this, as
multiprocessing's fork server always does)."""

import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
try:
    from .jobs import warm_up

    warm_up()
finally:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
