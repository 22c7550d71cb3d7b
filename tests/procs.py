"""Processes as /proc shows them (Linux), for the tests that check none is left behind."""

import os


def stat(pid):
    """(state, parent pid) of process ``pid``, or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1])


def alive(pid) -> bool:
    """Running, not gone and not a zombie (an exited process its parent has not reaped)."""
    st = stat(pid)
    return st is not None and st[0] != "Z"


def children(parent, needle: bytes = b""):
    """Pids of ``parent``'s children whose command line contains ``needle``."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit() and (stat(d) or ("", 0))[1] == parent:
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read()
            except OSError:
                continue
            if needle in cmd:
                out.append(int(d))
    return out
