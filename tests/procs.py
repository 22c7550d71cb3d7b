"""Processes as /proc shows them (Linux; psutil is not a dependency), for the tests that check
that none is left behind."""

import os
import time


def stat(pid):
    """(state, parent pid) of process ``pid``, or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1])


def alive(pid) -> bool:
    """Running: not gone, not a zombie (exited, not yet reaped by its parent), not dead."""
    st = stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def children(parent, needle: bytes = b"", *, without: bytes | None = None):
    """Pids of ``parent``'s live children whose command line contains ``needle`` (and not
    ``without``)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or (stat(d) or ("", 0))[1] != parent or not alive(d):
            continue
        if needle or without:
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read()
            except OSError:
                continue
            if needle not in cmd or (without and without in cmd):
                continue
        out.append(int(d))
    return out


def children_soon(parent, needle: bytes, timeout: float = 10.0):
    """:func:`children` once one matches, within ``timeout`` s: a child that has just been
    started shows an empty command line until its new program is loaded (``spawnv_passfds``
    returns before that), so one look right after the start can miss it."""
    deadline = time.monotonic() + timeout
    while not (found := children(parent, needle)) and time.monotonic() < deadline:
        time.sleep(0.01)
    return found
