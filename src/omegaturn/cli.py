"""Command-line interface: thin subcommands over the library.

Each subcommand lives in ``omegaturn/commands/<name>.py`` (discovered automatically; an optional
module constant ``ORDER`` sets its place in ``--help``) and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` (a callable taking the parsed arguments and returning an
exit code). Command modules import nothing heavy at module level (numpy, the solver, matplotlib,
MuJoCo only inside their ``run`` functions), so building the parser stays cheap.

Exit codes, and the CLI as the last line of defence:

* 0: done; 2: bad input (:class:`~omegaturn._validate.InputError`, a bad flag, or an ``OSError``
  such as a path that cannot be read or written) with one line ``omegaturn: error: ...``;
* 3: the solver did not converge (``omegaturn: not converged: ...``);
* 130: interrupted (Ctrl-C / SIGINT), one line ``omegaturn: interrupted``, no traceback;
* 141: stdout was closed by its reader (``omegaturn gaits | head -1``), silently.

Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from ._validate import InputError, show

__all__ = ["main", "build_parser"]


def _command_modules():
    """Every public module of ``omegaturn.commands``, ordered by its ``ORDER`` (then name)."""
    import pkgutil

    from . import commands
    mods = [importlib.import_module(f"omegaturn.commands.{m.name}")
            for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_")]
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))


EXIT_INPUT = 2
EXIT_NOT_CONVERGED = 3
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a pipe closed by its reader


_NUMBER = r"(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity|nan)"
#: A value, not a flag: a negative number or a comma-separated list that starts with one ("-1,0.5,0").
_NEGATIVE_NUMBER = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse reads "-inf", "-1e-3" or "-.5e2" after a flag as another flag ("expected one
        # argument"; its own matcher knows only -12 and -1.5): every negative number is a value
        # here, so that the flag's type names the allowed range (no flag of ours looks like one)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # one line, exit 2, no usage dump
        # argparse's own messages quote the value in full ("invalid choice: '...'"): cut as show() does
        message = re.sub(r"'([^'\n]{60})[^'\n]+'", r"'\1...'", message).replace("\n", "\\n")
        sys.stderr.write(f"omegaturn: error: {message}\n")
        raise SystemExit(EXIT_INPUT)

    def _get_value(self, action, arg_string):
        # argparse turns a ValueError from a ``type`` into "invalid <function name> value", which
        # drops the message; an InputError already names the flag and what is allowed: keep it
        try:
            return super()._get_value(action, arg_string)
        except argparse.ArgumentError as e:
            cause = e.__context__
            if isinstance(cause, InputError):
                self.error(str(cause))
            raise


def build_parser() -> argparse.ArgumentParser:
    """The ``omegaturn`` argument parser, one subcommand per module of ``omegaturn.commands``.

    Returns
    -------
    argparse.ArgumentParser
        The parser (the CLI reference of the docs is generated from it).
    """
    parser = _Parser(prog="omegaturn", description="Turning gaits for limbless robots.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules():
        mod.register(sub)
    for command in sub.choices.values():
        _flag_named_numbers(command)
    return parser


def _flag_named_numbers(parser) -> None:
    """Give every flag left with a bare ``type=int`` / ``type=float`` the package's parser, whose
    one-line error names the flag (argparse's own says only "invalid int value"): any integer of
    int64, any finite number. Ranges are checked where the value is used, or by flags declared with
    :func:`~omegaturn.commands._common.int_arg` / ``real_arg`` and their own range."""
    from .commands._common import finite_arg, int_arg
    for action in parser._actions:
        if action.option_strings and action.type in (int, float):
            flag = next((o for o in action.option_strings if o.startswith("--")), action.option_strings[0])
            action.type = int_arg(flag, -2 ** 63, 2 ** 63 - 1) if action.type is int else finite_arg()


def _os_error_line(e: OSError) -> str:
    what = e.strerror or type(e).__name__
    names = [show(str(f)) for f in (e.filename, e.filename2) if f is not None]
    return f"{what}: {' -> '.join(names)}" if names else what


def main(argv=None) -> int:
    """Run the ``omegaturn`` command.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 done, 2 bad input, 3 not converged, 130 interrupted (143: SIGTERM).
    """
    try:
        from . import _signals
    except KeyboardInterrupt:  # a Ctrl-C before the handlers below exist (the first ~40 ms)
        sys.stderr.write("omegaturn: interrupted\n")
        return 130
    _forget_created_folders(remove=False)  # a caller's earlier main([...]) kept its folders
    try:
        with _signals.command_signals() as record:  # SIGTERM (kill, a batch scheduler's time limit) as Ctrl-C
            rc = _main(argv)
    except KeyboardInterrupt:
        word, code = _signals.how_stopped()
        sys.stderr.write(f"omegaturn: {word}\n")
        _forget_created_folders(remove=True)
        return code
    _forget_created_folders(remove=rc != 0)
    # an interrupt that arrived and was dropped on the way (not one a command handled and said)
    late = _signals.swallowed(record)
    if late is not None and rc not in (_signals.EXIT_INTERRUPTED, _signals.EXIT_TERMINATED):
        sys.stderr.write(f"omegaturn: {late[0]}\n")
        rc = late[1]
    if argv is None:  # the process's own command line: it exits next (not a caller's main([...]))
        _signals.exit_quietly_on_signal()
        _signals.exit_now(rc)
    return rc


def _forget_created_folders(*, remove: bool) -> None:
    """After a command that failed (``remove``), the output folders it created and left empty go
    (:func:`omegaturn._fsio.remove_created_empty_folders`); either way they are forgotten."""
    fsio = sys.modules.get("omegaturn._fsio")  # not imported: no folder was created
    if fsio is None:
        return
    if remove:
        fsio.remove_created_empty_folders()
    fsio._CREATED.clear()


def _main(argv) -> int:
    import os
    if "matplotlib.pyplot" not in sys.modules:  # the CLI writes figures to files, never opens windows
        os.environ.setdefault("MPLBACKEND", "agg")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__
        print(__version__)
        return 0
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INPUT
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # the reader of stdout went away (`... --json | head -1`): not an error
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return EXIT_BROKEN_PIPE
    except InputError as e:
        sys.stderr.write(f"omegaturn: error: {e}\n")
        return EXIT_INPUT
    except OSError as e:  # e.g. a disk that filled up or a folder made read-only while running
        sys.stderr.write(f"omegaturn: error: {_os_error_line(e)}\n")
        return EXIT_INPUT
    except Exception as e:
        from ._validate import NotConvergedError  # (light: the solver re-exports it)
        if isinstance(e, NotConvergedError):
            sys.stderr.write(f"omegaturn: not converged: {e}\n")
            return EXIT_NOT_CONVERGED
        raise


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
