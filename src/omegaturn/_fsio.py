"""Writing files safely: atomic replacement and output paths checked before any work starts.

Every file the package writes goes through :func:`write_text` / :func:`write_bytes` /
:func:`atomic_path`: the content goes to a temporary file in the same folder, which is then
renamed over the target (``os.replace``), so an interrupted run leaves either the old file or the
new one, never half of one. :func:`check_output_file` and :func:`check_output_dir` turn every way a
path can be unusable (a folder where a file is expected, a path through a file, a read-only folder)
into one :class:`~omegaturn._validate.InputError` line naming the option, so commands can check
their outputs *before* computing anything.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from ._validate import InputError, show

__all__ = ["write_text", "write_bytes", "atomic_path", "check_output_file", "check_output_dir",
           "remove_created_empty_folders"]

#: The folders :func:`check_output_dir` created in this process, outermost first, so that a command
#: that ends without writing into them (bad input found later, no feasible gait, Ctrl-C) does not
#: leave them behind empty (:func:`remove_created_empty_folders`, called by the command line).
_CREATED: list[Path] = []


def remove_created_empty_folders() -> None:
    """Remove, innermost first, each folder :func:`check_output_dir` created that is still empty
    (``rmdir`` removes nothing else: a folder holding anything stays), and forget them all."""
    while _CREATED:
        try:
            _CREATED.pop().rmdir()
        except OSError:
            pass


def _reason(e: OSError) -> str:
    return e.strerror or type(e).__name__


def check_output_dir(path, *, name: str = "output") -> Path:
    """Create ``path`` (and parents) as a folder, or explain in one line why it cannot be used."""
    if not str(path).strip():  # Path("") is the current folder: never what an empty value meant
        raise InputError(f"{name}: an empty name; give a folder")
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise InputError(f"{name}: {show(str(p))} exists and is not a folder")
        for parent in p.parents:
            if parent.exists() and not parent.is_dir():
                raise InputError(f"{name}: {show(str(p))} lies below {show(str(parent))}, which is a file")
    except OSError as e:  # a name longer than the system takes (exists() passes ENAMETOOLONG on)
        raise InputError(f"{name}: cannot use folder {show(str(p))}: {_reason(e)}") from None
    missing = [f for f in (p, *p.parents) if not f.exists()]
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{name}: cannot create folder {show(str(p))}: {_reason(e)}") from None
    _CREATED.extend(reversed(missing))
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{name}: folder {show(str(p))} is not writable")
    try:  # the permission bits are not the whole story (/proc, /sys, a read-only mount, root)
        tempfile.TemporaryFile(dir=p).close()
    except OSError as e:
        raise InputError(f"{name}: folder {show(str(p))} is not writable: {_reason(e)}") from None
    return p


def check_output_file(path, *, name: str = "output") -> Path:
    """Check that a file can be written at ``path`` (its folder is created); nothing is written."""
    p = Path(path)
    if str(path) == "":
        raise InputError(f"{name}: an empty name; give a file name")
    try:
        is_dir = p.is_dir()
    except OSError as e:  # a name or path longer than the system takes (is_dir passes ENAMETOOLONG on)
        raise InputError(f"{name}: {show(str(path))}: {e.strerror or 'cannot be used'} "
                         f"({len(os.fsencode(p.name))}-byte file name)") from None
    if str(path) in (".", "..") or is_dir or str(path).endswith(os.sep):
        raise InputError(f"{name}: {show(str(path))} is a folder; give a file name")
    if p.is_symlink():  # written through (atomic_path): the target is what must be writable
        try:
            target = p.resolve()
        except (RuntimeError, OSError):  # a loop (RuntimeError before Python 3.13)
            raise InputError(f"{name}: {show(str(path))} is a symbolic link that loops; give a file name") from None
        if not target.parent.is_dir():  # a folder is made for a name given, not for a link's target
            raise InputError(f"{name}: {show(str(path))} is a symbolic link to {show(str(target))}, whose "
                             f"folder does not exist")
        check_output_file(target, name=name)
        return p
    folder = p.parent if str(p.parent) else Path(".")
    check_output_dir(folder, name=name)
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        limit = 255
    longest = limit - len(".." + "12345678" + ".tmp") - len(os.fsencode(p.suffix))  # atomic_path's temporary
    if len(os.fsencode(p.name)) > longest:
        raise InputError(f"{name}: the file name {show(p.name)} is too long ({len(os.fsencode(p.name))} bytes; "
                         f"at most {longest} here)")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{name}: {show(str(p))} is not writable")
    return p


_UMASK = None


def _new_file_mode(p: Path) -> int:
    """Mode for the replacing file: the old file's, else what ``open()`` would give (0666 & ~umask);
    ``mkstemp`` alone would leave 0600."""
    global _UMASK
    try:
        return p.stat().st_mode & 0o7777
    except OSError:
        pass
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    return 0o666 & ~_UMASK


@contextlib.contextmanager
def atomic_path(path, *, name: str = "output"):
    """Yield a temporary path next to ``path``; on success it replaces ``path`` atomically.

    For writers that need a file name (matplotlib, PIL, numpy): ``with atomic_path(p) as tmp:
    fig.savefig(tmp)``. The temporary name ends with ``path``'s own suffix (``.x.png.k3j.tmp.png``),
    so writers that pick the format from the name (PIL, matplotlib, ``numpy.savez``, which would
    otherwise append ``.npz``) write the right format. On any exception the temporary file is
    removed and ``path`` is left as it was.

    A symbolic link is followed (its target is replaced, the link stays); an existing target that
    is not a regular file (``/dev/null``, a named pipe) is written in place, never replaced.
    """
    p = check_output_file(path, name=name)
    if p.is_symlink():
        p = p.resolve()

    def failed(e: OSError, tmp=None) -> InputError | OSError:
        """A write's OSError (disk full, permission) as one line naming the file asked for, not
        the temporary one; another path's error is left as it is."""
        if e.filename not in (None, tmp, str(p), str(path)):
            return e
        return InputError(f"{name}: cannot write {show(str(path))}: {_reason(e)}")

    if p.exists() and not p.is_file():
        try:
            yield p
        except OSError as e:
            raise failed(e) from None
        return
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp" + p.suffix, dir=p.parent)
    except OSError as e:
        raise failed(e) from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _new_file_mode(p))
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise failed(e, tmp) from None
        raise


def write_bytes(path, data: bytes, *, name: str = "output") -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + rename); returns the path."""
    with atomic_path(path, name=name) as tmp:
        try:
            tmp.write_bytes(data)
        except OSError as e:
            raise InputError(f"{name}: cannot write {show(str(path))}: {_reason(e)}") from None
    return Path(path)


def write_text(path, text: str, *, name: str = "output") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"), name=name)
