"""Display of long runs for the commands: progress bars, cache warnings and Ctrl-C, in one place.

The library reports through ``progress(done, total, note)`` and ``warn(line)``; this module draws
one tqdm bar per stage (the part of ``note`` before a colon) on stderr and prints each warning as
one ``omegaturn: warning: ...`` line above the bars.
"""

from __future__ import annotations

import sys


class Display:
    """``progress`` and ``warn`` callbacks for the library, drawing on stderr (nothing if quiet)."""

    def __init__(self, *, quiet: bool = False):
        self.quiet = quiet
        self.bars: dict = {}

    def progress(self, done: int, total: int, note: str = "") -> None:
        if self.quiet:
            return
        from tqdm import tqdm
        stage = (note or "jobs").split(":", 1)[0]
        b = self.bars.get(stage)
        if b is None or b.total != total:
            if b is not None:
                b.close()
            b = self.bars[stage] = tqdm(total=total, desc=stage, file=sys.stderr, leave=True)
        b.n = done
        b.refresh()

    def warn(self, line: str) -> None:
        msg = f"omegaturn: warning: {line}"
        if self.bars:
            from tqdm import tqdm
            tqdm.write(msg, file=sys.stderr)
        else:
            sys.stderr.write(msg + "\n")

    def close(self) -> None:
        for b in self.bars.values():
            b.close()
        self.bars.clear()


def interrupted(display: Display, what: str) -> int:
    """One line for Ctrl-C (or SIGTERM); returns the exit code (130 or 143, as a shell reports them)."""
    from .._signals import how_stopped
    display.close()
    word, code = how_stopped()
    sys.stderr.write(f"omegaturn: {word}; {what}\n")
    return code
