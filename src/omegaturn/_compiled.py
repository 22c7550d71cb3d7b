"""The one way the package compiles kernels: ``numba.njit(cache=True)``.

Every numba kernel (``quasistatic/_coulomb_*.py``, ``media/_rft_kernel.py``) is decorated with
:func:`njit`, so a new process loads the machine code from numba's on-disk cache instead of
compiling it again. :func:`rel` is the one compiled relative residual (solver kernels and the
granular law's sequential solver). Importing this module imports numba (and numba imports scipy),
about 0.15 s: kernels import it when they are first used, never at ``import omegaturn``.

The cache cannot lie about the code: numba checks only the file of the function it compiled,
while a kernel has the kernels it calls from other files (``rel``) and their module constants
compiled into it. So the cache lives in a folder named by the sha256 of every source file the
kernels are built from (:func:`kernel_sources`: the kernel modules and the package modules they
import, followed to the end); an edit of any of them gives a new folder and a fresh compile.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import re
import threading
import time
from pathlib import Path

try:
    import numba
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a declared dependency
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "njit", "rel", "kernel_sources", "kernel_cache_dir"]

#: The modules that define kernels (paths under the package; a test checks the list is complete).
KERNEL_MODULES = ("_compiled", "design/_clearance_grad", "design/_two_wave_kernel", "geometry/_clearance_kernel",
                  "media/_rft_kernel", "planning/_clearance_kernel", "quasistatic/_coulomb_links",
                  "quasistatic/_coulomb_links_fwd", "quasistatic/_coulomb_links_grad", "quasistatic/_coulomb_points",
                  "quasistatic/_elements_kernel", "quasistatic/_gradient_kernel", "quasistatic/_kernel_common",
                  "sim/_tick_kernel")

_ROOT = Path(__file__).resolve().parent
#: ``from .x import a, b as c`` / ``from omegaturn.x import (a,\n b)`` (relative or absolute), and
#: ``import omegaturn.x.y``, at any indentation (an import inside a function counts too: more
#: modules in the digest only means a recompile more often).
_FROM = re.compile(rb"^[ \t]*from[ \t]+(\.+|omegaturn\b\.?)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)", re.M)
_IMPORT = re.compile(rb"^[ \t]*import[ \t]+omegaturn\.([\w.]+)", re.M)
_CONFIG_LOCK = threading.Lock()
#: Folders of older sources' caches kept besides the newest (the others go once unused for an hour).
_KEEP = 4


def kernel_sources(root: Path = _ROOT) -> dict:
    """``{path under root: bytes}`` of the kernel modules and of every package module they import
    (relative imports, at any depth and indentation, followed until none is new)."""
    def module_file(parts):
        p = root.joinpath(*parts)
        for f in (p / "__init__.py", p.with_suffix(".py")):
            if f.is_file():
                return f
        return None

    todo = [root / f"{m}.py" for m in KERNEL_MODULES]
    seen: dict = {}
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen[f] = f.read_bytes()
        pkg = list(f.parent.relative_to(root).parts)
        for lead, mod, names in _FROM.findall(seen[f]):
            up = len(lead) - 1 if lead.startswith(b".") else len(pkg)  # absolute: from the package root
            if up > len(pkg):
                continue
            base = pkg[:len(pkg) - up] + [x for x in mod.decode().split(".") if x]
            listed = [n.split()[0] for n in names.decode().strip("() \t\r\n").replace("\n", ",").split(",")
                      if n.split()]
            for parts in [base] + [base + [n] for n in listed]:
                g = module_file(parts)
                if g is not None:
                    todo.append(g)
        for mod in _IMPORT.findall(seen[f]):
            parts = mod.decode().split(".")
            todo += [g for g in (module_file(parts[:k]) for k in range(1, len(parts) + 1)) if g is not None]
    return {f.relative_to(root).as_posix(): b for f, b in sorted(seen.items())}


def _digest(root: Path = _ROOT) -> str:
    h = hashlib.sha256()
    for rel_path, b in kernel_sources(root).items():
        h.update(rel_path.encode() + b"\0" + b + b"\0")
    return h.hexdigest()[:16]


def _writable(d: Path) -> bool:
    """``d`` made and writable (the output folders' own check)."""
    from ._fsio import check_output_dir
    from ._validate import InputError
    try:
        check_output_dir(d, name="kernel cache")
        return True
    except InputError:
        return False


@functools.lru_cache(maxsize=1)
def kernel_cache_dir() -> Path | None:
    """The folder of the compiled kernels of these sources: ``kernels-<digest>`` in the package's
    ``__pycache__`` (or, not writable there, ``$XDG_CACHE_HOME/omegaturn``; under
    ``$NUMBA_CACHE_DIR/omegaturn`` when that is set); None where none can be written (kernels
    are then compiled in each process). Folders of other sources are removed once they are not
    among the newest few and unused for an hour."""
    def user_cache():
        try:
            return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "omegaturn"
        except (RuntimeError, KeyError):  # no home folder (a uid without a passwd entry)
            return None

    user = os.environ.get("NUMBA_CACHE_DIR")
    # numba's own order: the folder asked for, else beside the sources, else the user's cache
    bases = ([lambda: Path(user) / "omegaturn"] if user else []) + [lambda: _ROOT / "__pycache__", user_cache]
    name = f"kernels-{_digest()}"
    for where in bases:
        base = where()
        if base is None:
            continue
        d = base / name
        if _writable(d):
            os.utime(d)  # its last use, for the pruning of the others
            _prune(base, d)
            return d
    return None


def _prune(base: Path, current: Path) -> None:
    import shutil
    try:
        others = sorted((p for p in base.glob("kernels-*") if p != current and p.is_dir()),
                        key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for p in others[_KEEP:]:
        try:
            if time.time() - p.stat().st_mtime > 3600:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            pass


def njit(f):
    """``numba.njit(cache=True, fastmath=False)`` with the cache in :func:`kernel_cache_dir` (the
    plain Python function without numba)."""
    if not HAVE_NUMBA:
        return f  # pragma: no cover
    d = kernel_cache_dir()
    if d is None:  # pragma: no cover - nowhere to write
        return numba.njit(cache=False, fastmath=False)(f)
    # numba's locator of a user-given folder reads numba.config.CACHE_DIR when the function is
    # decorated, and keeps the path: set only for this decoration (one at a time), so other numba
    # users are untouched (but for one decorating in another thread in that instant)
    with _CONFIG_LOCK:
        old = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(d)
        try:
            return numba.njit(cache=True, fastmath=False)(f)
        finally:
            numba.config.CACHE_DIR = old


@njit
def rel(g0, g1, g2, fab, length):
    """|(g0, g1, g2 / length)| / sum |F|: THE relative residual of the force balance
    (:func:`omegaturn.quasistatic.relative_residual`) from the wrench components and ``sum |F|``."""
    return math.sqrt(g0 * g0 + g1 * g1 + (g2 / length) ** 2) / (fab + 1e-300)
