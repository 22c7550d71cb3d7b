"""Arguments shared by several subcommands: one spelling per flag, every flag with help text.

The vocabulary (docs/development.md) fixes one CLI spelling per concept: ``-o/--output``,
``--workers INT``, ``--seed INT``, ``--joints``, ``--link-length-m``, ``--link-width-m``,
``--theta-max-deg``, ``--steps``, ``--quad``, ``--medium``. Old spellings stay as hidden aliases
(``help=argparse.SUPPRESS``, same ``dest``) for one release.

Nothing heavy is imported here (no numpy, no solver): building the parsers of every command must
stay cheap, so the CLI starts fast. Values are checked when parsed, with one line naming the flag.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys

from .._validate import InputError, check_int, check_real

__all__ = ["SOLVER_DEFAULTS", "add_solver_args", "solver_settings", "add_output_arg", "add_workers_arg",
           "add_seed_arg", "add_robot_args", "robot_from_args", "add_robot_file_arg",
           "robot_spec_from_args", "int_arg", "real_arg", "output_path",
           "save_result", "add_scheduler_arg", "scheduler_from_args"]

#: Defaults of :class:`omegaturn.quasistatic.SolverSettings` shown in ``--help`` (written here so
#: that building the parser does not import the solver; a test compares them with the class).
SOLVER_DEFAULTS = {"n_steps": 64, "n_quad": 12}

#: Suffixes of the figure files the commands write (matplotlib picks the format from them).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


class _ArgError(argparse.ArgumentTypeError):
    pass


def int_arg(flag: str, lo: int, hi: int | None = None):
    """An argparse ``type`` reading an integer in ``[lo, hi]``; errors name ``flag`` in one line."""
    def parse(text: str) -> int:
        try:
            v = int(text.strip(), 10)
        except ValueError:
            try:
                f = float(text)
            except ValueError:
                f = math.nan
            if not f.is_integer():
                rng = f"[{lo}, {hi if hi is not None else 'inf'}]"
                raise _ArgError(f"expected an integer, got {text[:40]!r}; allowed range {rng}") from None
            v = int(f)
        try:
            return check_int(flag, v, lo, hi)
        except InputError as e:
            raise _ArgError(str(e).split(": ", 1)[1]) from None
    parse.__name__ = "integer"
    return parse


def real_arg(flag: str, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
             hi_open: bool = False, unit: str = ""):
    """An argparse ``type`` reading a finite number in a range; errors name ``flag`` in one line."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise _ArgError(f"expected a number, got {text[:40]!r}") from None
        try:
            return check_real(flag, v, lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
        except InputError as e:
            raise _ArgError(str(e).split(": ", 1)[1]) from None
    parse.__name__ = "number"
    return parse


def cache_at(path, name: str = "cache"):
    """The :class:`~omegaturn._jobs.Cache` in folder ``path``, the folder checked (created) before
    any work: one line naming ``name`` when it cannot be used (a file there, not writable)."""
    from .._fsio import check_output_dir
    from .._jobs import Cache
    return Cache(check_output_dir(path, name=name))


def cache_from_args(args, flag: str = "--cache"):
    """The :class:`~omegaturn._jobs.Cache` of ``--cache DIR`` (None for ``none``), its folder checked
    (created) before any work: one line naming the flag when it cannot be used."""
    return None if args.cache == "none" else cache_at(args.cache, flag)


def check_mp4_writer(path, flag: str) -> None:
    """An ``.mp4`` output needs ffmpeg on the PATH: checked before any work (one line naming ``flag``)."""
    import shutil
    if path and str(path).lower().endswith(".mp4") and shutil.which("ffmpeg") is None:
        raise InputError(f"{flag}: writing .mp4 needs ffmpeg on the PATH; give a .gif file")


def warn_line(line: str) -> None:
    """One ``omegaturn: warning: ...`` line on stderr (what a command says about a cache entry it
    recomputed, where no progress display is up)."""
    sys.stderr.write(f"omegaturn: warning: {line}\n")


def only_with(args, dest: str, flag: str, default, ok: bool, what: str) -> None:
    """Fill ``dest`` with ``default`` when its flag was not given (its argparse default is None), and
    refuse it in one line when it was given where it does nothing (``ok`` False): it was ignored."""
    if getattr(args, dest) is None:
        setattr(args, dest, default)
    elif not ok:
        raise InputError(f"{flag}: only with {what} (it would be ignored)")


def quick_overrides(args, defaults: dict) -> None:
    """Fill the flags that ``--quick`` sets (``defaults``: dest -> (flag, full-mode default)): a
    flag given with ``--quick`` is refused in one line, since quick mode would silently replace it
    (``peg-map --quick --spacings nan`` ran quick mode's spacings, unchecked)."""
    for dest, (flag, default) in defaults.items():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
        elif getattr(args, "quick", False):
            raise InputError(f"{flag}: not with --quick (quick mode sets it; leave out --quick to choose it)")


def names_arg(flag: str):
    """An argparse ``type`` reading comma-separated names, each given once, none empty (``a,,b``
    and ``a,a`` are refused: they meant a typo or the same work twice)."""
    def parse(text: str) -> tuple:
        vals = tuple(x.strip() for x in text.split(","))
        if not text.strip() or any(not v for v in vals):
            raise _ArgError(f"expected comma-separated names, got {text[:60]!r}")
        twice = sorted({v for v in vals if vals.count(v) > 1})
        if twice:
            raise _ArgError(f"{twice[0]!r} given twice")
        return vals
    parse.__name__ = "names"
    return parse


def finite_arg():
    """An argparse ``type`` reading any finite number (argparse names the flag in its one line)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise _ArgError(f"expected a number, got {text[:40]!r}") from None
        if not math.isfinite(v):
            raise _ArgError(f"expected a finite number, got {text[:40]!r}; allowed range (-inf, inf)")
        return v
    parse.__name__ = "number"
    return parse


def add_solver_args(p):
    """``--steps``, ``--quad`` (the solver settings) and ``--medium`` (the force law)."""
    d = SOLVER_DEFAULTS
    p.add_argument("--steps", type=int_arg("--steps", 4, 100000), default=d["n_steps"], metavar="INT",
                   help=f"time steps per gait cycle (default {d['n_steps']})")
    p.add_argument("--quad", type=int_arg("--quad", 1, 64), default=d["n_quad"], metavar="INT",
                   help=f"quadrature points per link (default {d['n_quad']})")
    p.add_argument("--medium", default=None, metavar="SPEC",
                   help="force law: coulomb (default, hard ground), anisotropic, viscous, "
                        "granular[:PRESET|FILE.csv]")


def solver_settings(args):
    """The :class:`~omegaturn.quasistatic.SolverSettings` of ``--steps`` / ``--quad``."""
    from ..quasistatic import SolverSettings
    return SolverSettings(n_steps=args.steps, n_quad=args.quad)


def add_output_arg(p, *, required: bool = True, metavar: str = "FILE", help: str = "output file",
                   default=None):
    """``-o/--output`` (old spelling ``--out`` kept as a hidden alias); ``dest="output"``.

    A required output is checked by :func:`output_path` (argparse's own ``required`` would not
    count the hidden alias), so the command must call it before any work.
    """
    p.add_argument("-o", "--output", dest="output", metavar=metavar, default=default,
                   help=help + (" (required)" if required else ""))
    p.add_argument("--out", dest="output", metavar=metavar, help=argparse.SUPPRESS)


def add_workers_arg(p, *, default: int | None = None):
    """``--workers INT`` (>= 1); ``None`` means all cores."""
    what = "all cores" if default is None else str(default)
    p.add_argument("--workers", type=int_arg("--workers", 1, 1024), default=default, metavar="INT",
                   help=f"worker processes (default {what}); results do not depend on it")


def _scheduler_arg(text: str) -> str:
    """Syntax only (no import of ``distributed`` while parsing): ``local[:N]`` or ``PROTO://...``."""
    import re
    t = text.strip()
    m = re.fullmatch(r"local(?::(\d{1,4}))?", t)
    if m and (m.group(1) is None or 1 <= int(m.group(1)) <= 1024):
        return t
    if re.fullmatch(r"(tcp|tls|ws|wss|inproc|ucx)://\S+", t):
        return t
    raise _ArgError(f"expected tcp://HOST:PORT (a running Dask scheduler) or local[:N] with N in [1, 1024], "
                    f"got {text[:40]!r}")


def add_scheduler_arg(p):
    """``--scheduler ADDRESS``: run the command's jobs on a Dask cluster (:mod:`omegaturn.cluster`)."""
    p.add_argument("--scheduler", type=_scheduler_arg, default=None, metavar="ADDRESS",
                   help="run the jobs on a Dask cluster instead of local processes: tcp://HOST:PORT (a running "
                        "scheduler) or local[:N] (N worker processes here, started and stopped by this command; "
                        "default N: all cores); results do not depend on it; needs omegaturn[dask]")


@contextlib.contextmanager
def scheduler_from_args(args, *, workers_flag: bool = True):
    """The :class:`omegaturn.cluster.Cluster` of ``--scheduler`` (None without it), made current
    (:func:`omegaturn.cluster.using`) for the block and closed after it; the dashboard of a local
    cluster is printed on stderr. ``--workers`` together with ``--scheduler`` is refused (the
    cluster's workers run the jobs) when ``workers_flag``. Call it after checking the outputs."""
    spec = getattr(args, "scheduler", None)
    if spec is None:
        yield None
        return
    if workers_flag and getattr(args, "workers", None) is not None:
        raise InputError("--workers: not with --scheduler (the cluster's workers run the jobs)")
    import logging

    from ..cluster import SchedulerError, connect, using
    try:
        cluster = connect(spec)
    except SchedulerError as e:
        raise InputError(f"--{e}") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)  # the command's own lines, not Dask's INFO ones
    with cluster:
        n = cluster.n_workers
        if cluster.local is not None:
            sys.stderr.write(f"omegaturn: local Dask cluster of {n} worker(s); dashboard {cluster.dashboard_link}\n")
        else:
            sys.stderr.write(f"omegaturn: Dask scheduler {cluster.address}, {n} worker(s) now"
                             f"{'; the jobs wait for workers to join' if n == 0 else ''}\n")
        with using(cluster):
            yield cluster


def add_seed_arg(p, *, default: int = 0, help: str = "random seed"):
    """``--seed INT`` (>= 0)."""
    p.add_argument("--seed", type=int_arg("--seed", 0, 2**63 - 1), default=default, metavar="INT",
                   help=f"{help} (default {default})")


def add_robot_file_arg(p, *, defaults_from_gait: bool = True, default: str | None = None, note: str = ""):
    """``--robot FILE|PRESET`` alone (for commands without the other robot flags); ``default`` words
    the default in the help (else the gait file's robot or uniform-9x14), ``note`` is appended."""
    where = default or ("the gait file's robot" if defaults_from_gait else "uniform-9x14")
    p.add_argument("--robot", dest="robot_spec", default=None, metavar="FILE|PRESET",
                   help="the robot: a preset (uniform-9x14, paper-16; `omegaturn robot list`), a robot "
                        f"file (.json) or an MJCF/URDF file (.xml, .urdf) (default: {where})" + note)


def robot_spec_from_args(args, base=None, *, n_joints: int | None = None):
    """The robot of ``--robot`` if given (checked against ``n_joints`` or ``base``'s joints),
    else ``base``."""
    spec = getattr(args, "robot_spec", None)
    if spec is None:
        return base
    from ..robots import get_robot
    robot = get_robot(spec)
    want = n_joints if n_joints is not None else (None if base is None else base.n_joints)
    if want is not None and want != robot.n_joints:
        raise InputError(f"--robot: {spec} has {robot.n_joints} yaw joints, the gait has {want}")
    return robot


def add_robot_args(p, *, defaults_from_gait: bool = True, joints: bool = True):
    """``--robot FILE|PRESET``, ``--joints``, ``--link-length-m``, ``--link-width-m``,
    ``--theta-max-deg`` (old spellings ``--link-length``, ``--link-width``, ``--theta-max`` hidden).
    Every default is ``None``: "the gait file's" (or the :class:`~omegaturn.robot.Robot` default);
    see :func:`robot_from_args`. The single-value flags apply on top of ``--robot`` (making that
    value uniform)."""
    note = "default: the gait file's, else " if defaults_from_gait else "default "
    add_robot_file_arg(p, defaults_from_gait=defaults_from_gait)
    if joints:
        p.add_argument("--joints", type=int_arg("--joints", 2, 200), default=None, metavar="INT",
                       help=f"number of yaw joints N, 2 to 200 ({note}8)")
    p.add_argument("--link-length-m", type=real_arg("--link-length-m", 0.0, 10.0, lo_open=True),
                   default=None, metavar="M", help=f"link length in metres, in (0, 10] ({note}0.14)")
    p.add_argument("--link-length", dest="link_length_m", type=real_arg("--link-length", 0.0, 10.0,
                   lo_open=True), help=argparse.SUPPRESS)
    p.add_argument("--link-width-m", type=real_arg("--link-width-m", 0.0, 10.0, lo_open=True),
                   default=None, metavar="M", help=f"link width in metres, up to the link length ({note}0.05)")
    p.add_argument("--link-width", dest="link_width_m", type=real_arg("--link-width", 0.0, 10.0,
                   lo_open=True), help=argparse.SUPPRESS)
    p.add_argument("--theta-max-deg", type=real_arg("--theta-max-deg", 0.0, 180.0, lo_open=True,
                   hi_open=True, unit="deg"), default=None, metavar="DEG",
                   help=f"joint limit theta_max in degrees, in (0, 180) ({note}90)")
    p.add_argument("--theta-max", dest="theta_max_deg", type=real_arg("--theta-max", 0.0, 180.0,
                   lo_open=True, hi_open=True, unit="deg"), help=argparse.SUPPRESS)


def robot_from_args(args, base=None, *, n_joints: int | None = None):
    """The :class:`~omegaturn.robot.Robot` of :func:`add_robot_args`' flags on top of ``base``
    (``--robot`` replaces ``base``; its joint count must then match the gait's)."""
    from ..robot import Robot
    kw = {}
    n = n_joints if n_joints is not None else getattr(args, "joints", None)
    if getattr(args, "robot_spec", None) is not None:
        base = robot_spec_from_args(args, base, n_joints=n)
        n = None
    if n is not None:
        kw["n_joints"] = n
    if getattr(args, "theta_max_deg", None) is not None:
        kw["theta_max"] = math.radians(args.theta_max_deg)
    for k in ("link_length_m", "link_width_m"):
        if getattr(args, k, None) is not None:
            kw[k] = getattr(args, k)
    return Robot(**kw) if base is None else base.with_(**kw)


def output_path(path, *, flag: str = "--output", suffixes: tuple[str, ...] | None = None):
    """Check an output file before any work (one line naming ``flag`` if it cannot be written)."""
    from .._fsio import check_output_file
    from .._validate import show
    if path is None:
        raise InputError(f"{flag}: required (the file to write)")
    if suffixes is not None and not str(path).lower().endswith(suffixes):
        raise InputError(f"{flag}: {show(str(path))} must end with {' or '.join(suffixes)}")
    return check_output_file(path, name=flag)


def save_result(result, path, *, flag: str = "--save"):
    """Write a :class:`~omegaturn.quasistatic.SimulationResult` atomically: ``.npz`` (arrays) or
    JSON (metrics, gait, robot, medium and arrays). A failed write leaves no partial file."""
    import json

    from .._fsio import atomic_path, write_text
    if str(path).endswith(".npz"):
        with atomic_path(path, name=flag) as tmp:
            result.save_npz(tmp)
        return path
    return write_text(path, json.dumps(result.to_dict(arrays=True), indent=1), name=flag)
