"""Field validation shared by every frozen parameter dataclass.

Every error is a :class:`InputError` (a ``ValueError``) whose message names the field and the
allowed range in one line, so the CLI can print it as is and exit with code 2.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

__all__ = ["InputError", "NotConvergedError", "check_real", "check_int", "check_choice", "show", "show_key"]


class InputError(ValueError):
    """Bad user input: a one-line message naming the field and what is allowed."""


class NotConvergedError(RuntimeError):
    """Raised when a caller asks for a number from a solve that did not converge (here, beside
    :class:`InputError`, so that every layer can tell the package's two answers apart; the solver
    exports it as :class:`omegaturn.quasistatic.NotConvergedError`)."""


def show(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, on one line (newlines and controls escaped).

    Error messages echo bad values through this, so a 1 MB value or a key holding a newline still
    gives one readable line.
    """
    try:
        r = repr(value)
    except Exception:  # e.g. an int of over 4300 digits
        r = f"<{type(value).__name__} too large to print>"
    n = len(r)
    r = r[: 2 * limit]  # escaping only what can be shown keeps a 1 MB value cheap
    r = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in r)
    if n > 2 * limit or len(r) > limit:
        r = r[: limit - 14] + f"... ({n} chars)"
    return r


def show_key(key, limit: int = 40) -> str:
    """A field or key name for an error line: as it is when it is a short printable string,
    otherwise through :func:`show` (quoted, escaped, cut), so a key holding a newline or a 1 MB key
    still gives one readable line."""
    if isinstance(key, str) and 0 < len(key) <= limit and key.isprintable():
        return key
    return show(key, limit)


def _fmt(x: float) -> str:
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    return f"{x:g}"


def check_real(name: str, value, lo: float = -math.inf, hi: float = math.inf, *,
               lo_open: bool = False, hi_open: bool = False, scale: float = 1.0,
               unit: str = "") -> float:
    """Return ``float(value)`` after checking it is finite and inside the interval.

    ``scale`` converts the stored value to the unit shown in the message (e.g. ``180/pi`` for a
    field stored in radians but reported in degrees).
    """
    name = show_key(name)
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f"{name}: expected a number, got {show(value)}")
    lo_b = "(" if lo_open else "["
    hi_b = ")" if hi_open else "]"
    rng = f"{lo_b}{_fmt(lo * scale)}, {_fmt(hi * scale)}{hi_b}{(' ' + unit) if unit else ''}"
    try:
        v = float(value)
    except (OverflowError, ValueError, TypeError):  # e.g. an int of 400 digits
        raise InputError(f"{name}: {show(value)} is not representable as a float; "
                         f"allowed range {rng}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {show(value)}; allowed range {rng}")
    bad = (v < lo) or (v > hi) or (lo_open and v == lo) or (hi_open and v == hi)
    if bad:
        raise InputError(f"{name}: {_fmt(v * scale)} is out of range; allowed range {rng}")
    return v


def check_int(name: str, value, lo: int, hi: int | None = None) -> int:
    """Return ``int(value)`` after checking it is an integer in ``[lo, hi]``."""
    name = show_key(name)
    rng = f"[{lo}, {hi if hi is not None else 'inf'}]"
    if isinstance(value, bool) or not isinstance(value, Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise InputError(f"{name}: expected an integer, got {show(value)}; allowed range {rng}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        raise InputError(f"{name}: {show(v)} is out of range; allowed range {rng}")
    return v


def check_choice(name: str, value, choices) -> str:
    """Return ``value`` after checking it is one of ``choices``."""
    name = show_key(name)
    try:
        ok = bool(value in tuple(choices))
    except (TypeError, ValueError):  # e.g. an array, whose comparison has no single truth value
        ok = False
    if not ok:
        raise InputError(f"{name}: {show(value)} is not one of {', '.join(map(str, choices))}")
    return value


class AliasConflict(InputError, TypeError):
    """Both a keyword and its deprecated alias were given: a bad argument (``TypeError``, as Python's
    own "multiple values for argument") and bad input (one line on the command line)."""


def deprecated_alias(value, old, *, name: str, cls: type, where: str, stacklevel: int = 4):
    """The settings object of keyword ``name=`` (``value``), accepting the old ``settings=``
    (``old``) for one release with a :class:`DeprecationWarning`.

    Parameters
    ----------
    value, old : cls or None
        The new keyword's and the deprecated keyword's values.
    name : str
        The new keyword (``"solver"``, ``"optimizer"``, ``"sim"``).
    cls : type
        The settings class; ``cls()`` is the default.
    where : str
        The public function, for the messages.
    stacklevel : int
        Passed to :func:`warnings.warn` (4: the caller of the public function that called the
        resolver that called this).

    Returns
    -------
    cls instance
        The settings. Both keywords given: :class:`AliasConflict`; a wrong type:
        :class:`InputError` naming the keyword.
    """
    import warnings
    if old is not None:
        warnings.warn(f"{where}: 'settings=' is deprecated, use '{name}='", DeprecationWarning,
                      stacklevel=stacklevel)
        if value is not None:
            raise AliasConflict(f"{where}: give '{name}=' or its deprecated alias 'settings=', not both")
        value = old
    value = cls() if value is None else value
    if not isinstance(value, cls):
        raise InputError(f"{name}: expected a {cls.__name__}, got {type(value).__name__}")
    return value
