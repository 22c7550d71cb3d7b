"""Gait files (JSON, degrees at the edge) and result files.

A gait file holds a template name, that template's parameters in file units (angles in degrees, the
unit in the key) and optionally the robot's fields::

    {"template": "two-wave", "joints": 8, "k_f": 1.5, "k_o": 1.0, "a_f_deg": 30.0, "gamma": 0.5,
     "phi_f_deg": 0.0, "A_o_deg": 40.0, "phi_o_deg": 0.0, "psi_deg": 90.0,
     "link_length_m": 0.14, "link_width_m": 0.05, "theta_max_deg": 90}

Unknown keys, missing keys and bad values raise :class:`~omegaturn._validate.InputError` with one
line naming the key. Extra top-level sections that other tools write (``"optimization"``,
``"metrics"``, ``"notes"``) are allowed and ignored. ``link_masses_kg`` (a list of N + 1 masses)
overrides ``link_mass_kg`` link by link; likewise ``link_lengths_m``, ``link_widths_m`` (N + 1
values), ``joint_limits_deg`` (N values) and ``link_modules`` (N + 1 values, 1 or 2) give a per-link
robot (see :class:`omegaturn.robot.Robot`). A *robot file* (``--robot FILE.json``) holds the same
robot keys plus ``joints`` and nothing else (:func:`load_robot_file`).

Files are read strictly (:func:`read_json_file`): at most :data:`MAX_FILE_BYTES`, UTF-8 only (a
byte-order mark is accepted), no duplicate keys, no nesting deeper than :data:`MAX_DEPTH` (also
inside ignored sections), and every number passes one checked conversion, so no input, however
hostile, gives more than one line of error.
"""

from __future__ import annotations

import json
import math
import re
from numbers import Real
from pathlib import Path

from ._validate import InputError, show, show_key
from .gaits import get_template
from .gaits.base import Gait
from .robot import Robot

__all__ = ["ROBOT_KEYS", "ROBOT_FIELDS", "IGNORED_KEYS", "MAX_FILE_BYTES", "MAX_DEPTH", "gait_from_dict", "load_gait",
           "save_gait", "robot_to_dict", "robot_from_dict", "read_json_file", "parse_json_text",
           "load_robot_file", "save_robot_file"]

ROBOT_KEYS = ("link_length_m", "link_width_m", "theta_max_deg", "link_mass_kg", "link_masses_kg",
              "link_lengths_m", "link_widths_m", "joint_limits_deg", "link_modules")
#: The per-link (list) robot keys: file key -> (Robot field, count is joints + 1 or joints, unit).
_LIST_KEYS = {"link_masses_kg": ("link_masses_kg", 1, "masses (kg)"),
              "link_lengths_m": ("link_lengths_m", 1, "lengths (m)"),
              "link_widths_m": ("link_widths_m", 1, "widths (m)"),
              "joint_limits_deg": ("joint_limits", 0, "joint limits (deg)"),
              "link_modules": ("link_modules", 1, "module counts (1 or 2)")}
IGNORED_KEYS = ("optimization", "metrics", "notes", "description")

#: The robot keys of a gait file as ``omegaturn gaits`` lists them: (key, unit, range, default, doc).
#: The ranges are :class:`~omegaturn.robot.Robot`'s checks (``tests/test_gait_files.py`` holds them
#: to it); defaults are the paper's robot.
ROBOT_FIELDS = (
    ("link_length_m", "m", "[1e-150, 10]", 0.14, "length of each rigid link between yaw joints"),
    ("link_width_m", "m", "[1e-150, link_length_m]", 0.05, "width of each link (self-collision)"),
    ("theta_max_deg", "deg", "(0, 180)", 90.0, "joint limit theta_max"),
    ("link_mass_kg", "kg", "[1e-306, 1000]", 0.2, "mass of each link (Coulomb motion does not depend on it)"),
    ("link_masses_kg", "kg", "N + 1 values in [1e-306, 1000]", None, "mass link by link, head first "
     "(overrides link_mass_kg)"),
    ("link_lengths_m", "m", "N + 1 values in [1e-150, 10]", None, "length link by link, head first "
     "(overrides link_length_m)"),
    ("link_widths_m", "m", "N + 1 values in [1e-150, that link's length]", None, "width link by link "
     "(overrides link_width_m)"),
    ("joint_limits_deg", "deg", "N values in (0, 180)", None, "limit joint by joint, joint 1 first "
     "(overrides theta_max_deg)"),
    ("link_modules", "-", "N + 1 values, 1 or 2", None, "modules per link (a pitch joint between two; "
     "default 2)"),
)

#: Largest gait file read (bytes). A gait file is well under 10 kB; optimizer records stay far below.
MAX_FILE_BYTES = 4 * 1024 * 1024
#: Deepest nesting of arrays/objects accepted anywhere in a file (a gait file needs 3).
MAX_DEPTH = 64
#: Integer literals longer than this (digits) are not converted (Python refuses over 4300 digits
#: and a float overflows past 308): they are kept as a marker that every field refuses in one line.
_MAX_INT_DIGITS = 30

# A JSON string, or an unterminated one running to the end of the text: every quote starts a match,
# so the scan stays linear (a pattern needing a closing quote retries at each quote: quadratic).
_STRING = re.compile(r'"(?:[^"\\]|\\.)*(?:"|\\?\Z)', re.S)
_BRACKET = re.compile(r"[\[\]{}]")


class _DuplicateKey(Exception):
    pass


def _pairs(pairs):
    d = {}
    for k, v in pairs:
        if k in d:
            raise _DuplicateKey(k)
        d[k] = v
    return d


class _HugeInt:
    """An integer literal too long to convert; no field accepts it."""

    def __init__(self, digits: int):
        self.digits = digits

    def __repr__(self):
        return f"<integer of {self.digits} digits>"


def _parse_int(s: str):
    digits = len(s.lstrip("-"))
    return int(s) if digits <= _MAX_INT_DIGITS else _HugeInt(digits)


def _check_depth(text: str, where: str) -> None:
    depth = 0
    for m in _BRACKET.finditer(_STRING.sub('""', text)):
        depth += 1 if m.group() in "[{" else -1
        if depth > MAX_DEPTH:
            raise InputError(f"{where}: nested deeper than {MAX_DEPTH} levels of arrays/objects")


def parse_json_text(text: str, *, where: str):
    """Parse JSON text the strict way every input file of the package is read.

    Duplicate keys, nesting deeper than :data:`MAX_DEPTH` and malformed JSON each give one
    :class:`InputError` line starting with ``where``; integer literals of more than 30 digits are
    kept as a marker that every field refuses, and ``NaN`` / ``Infinity`` are read as floats and
    refused by the field checks.

    Parameters
    ----------
    text : str
        The JSON text.
    where : str
        What the text is, for the error line (e.g. ``"gait file 'g.json'"``).

    Returns
    -------
    object
        The parsed value (dicts for objects).

    Examples
    --------
    >>> from omegaturn.io import parse_json_text
    >>> parse_json_text('{"k": 1.5}', where="example")
    {'k': 1.5}
    >>> parse_json_text('{"k": 1, "k": 2}', where="example")
    Traceback (most recent call last):
    ...
    omegaturn._validate.InputError: k: key given twice in example (each key may appear once)
    """
    _check_depth(text, where)
    try:
        return json.loads(text, object_pairs_hook=_pairs, parse_int=_parse_int)
    except _DuplicateKey as e:
        raise InputError(f"{show_key(e.args[0])}: key given twice in {where} "
                         "(each key may appear once)") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{where} is not valid JSON ({e.msg} at line {e.lineno})") from None
    except RecursionError:  # pragma: no cover - the depth check comes first
        raise InputError(f"{where}: nested too deeply") from None


def _read_text(path: Path, *, what: str, max_bytes: int) -> str:
    """File content as text: at most ``max_bytes``, strictly UTF-8 (a UTF-8 byte-order mark is
    accepted); every failure is one :class:`InputError` line naming the file."""
    where = f"{what} {show(str(path))}"
    try:
        with path.open("rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise InputError(f"{what}: cannot read {show(str(path))}: {e.strerror or type(e).__name__}") from None
    if len(data) > max_bytes:
        raise InputError(f"{where}: larger than {max_bytes // 1024} kB; not a {what}")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise InputError(f"{where}: UTF-16 text; save it as UTF-8")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{where}: not UTF-8 text (byte {e.start} is {data[e.start]:#04x}); "
                         "save it as UTF-8") from None
    if "\x00" in text:
        raise InputError(f"{where}: contains NUL characters; not a text file")
    return text


def read_json_file(path, *, what: str = "gait file", max_bytes: int = MAX_FILE_BYTES):
    """Read a JSON input file strictly (see :func:`parse_json_text`); errors name the file.

    Parameters
    ----------
    path : str or os.PathLike
        The file (UTF-8, with or without a byte-order mark).
    what : str
        What the file is, for the error line.
    max_bytes : int
        Largest file accepted (bytes).

    Returns
    -------
    object
        The parsed JSON value.
    """
    path = Path(path)
    return parse_json_text(_read_text(path, what=what, max_bytes=max_bytes),
                           where=f"{what} {show(str(path))}")


def _number(key: str, value):
    """The one checked path every number of a gait file goes through: a real number (not a bool,
    not a string), representable as a finite float; integers stay integers."""
    if isinstance(value, _HugeInt):
        raise InputError(f"{show_key(key)}: an integer of {value.digits} digits is too large for any field")
    if isinstance(value, bool) or not isinstance(value, Real):
        raise InputError(f"{show_key(key)}: expected a number, got {show(value)}")
    try:
        v = float(value)
    except (OverflowError, ValueError):  # a Python int too large for a float (a dict, not a file)
        raise InputError(f"{show_key(key)}: {show(value)} is too large for any field") from None
    if isinstance(value, int):
        return value
    if not math.isfinite(v):
        raise InputError(f"{show_key(key)}: must be a finite number, got {show(value)}")
    return v


def robot_to_dict(robot: Robot) -> dict:
    """The robot keys of a gait or robot file (:meth:`Robot.to_dict`).

    Parameters
    ----------
    robot : Robot
        The robot to write.

    Returns
    -------
    dict
        File units (m, kg, degrees in ``_deg`` keys), ``joints`` included.
    """
    return robot.to_dict()


def robot_from_dict(d: dict, n_joints: int, base: Robot | None = None) -> Robot:
    """Robot fields of a gait-file mapping (file units: ``theta_max_deg`` in degrees).

    Parameters
    ----------
    d : dict
        The gait-file mapping; only its robot keys (:data:`ROBOT_KEYS`) are read.
    n_joints : int
        Number of yaw joints of the gait.
    base : Robot, optional
        Robot whose fields the file's robot keys override (default: the paper's robot).

    Returns
    -------
    Robot
        The robot.
    """
    kw = {}
    for k in ROBOT_KEYS:
        if k not in d:
            continue
        v = d[k]
        if k in _LIST_KEYS:
            field, extra, what = _LIST_KEYS[k]
            if not isinstance(v, list):
                raise InputError(f"{k}: expected a list of {n_joints + extra} {what}, got {show(v)}")
            vals = tuple(_number(f"{k}[{i}]", m) for i, m in enumerate(v))
            kw[field] = tuple(math.radians(x) for x in vals) if k == "joint_limits_deg" else vals
        elif k == "theta_max_deg":
            kw["theta_max"] = math.radians(_number(k, v))
        else:
            kw[k] = _number(k, v)
    robot = Robot(n_joints=n_joints, **kw) if base is None else base.with_(n_joints=n_joints, **kw)
    # A file with both spellings (as Robot.to_dict writes them) must agree: the scalar is the
    # per-link values' mean (lengths, widths) or smallest value (limits).
    for scalar, tup, got in (("link_length_m", "link_lengths_m", robot.link_length_m),
                             ("link_width_m", "link_widths_m", robot.link_width_m),
                             ("theta_max_deg", "joint_limits_deg", robot.theta_max_deg)):
        if scalar in d and tup in d and not math.isclose(_number(scalar, d[scalar]), got, rel_tol=1e-9):
            what = "smallest" if scalar == "theta_max_deg" else "mean"
            raise InputError(f"{scalar}: {show(d[scalar])} differs from the {what} of {tup} ({got:.6g}); "
                             "give one of the two")
    return robot


def load_robot_file(path) -> Robot:
    """Read a robot file: a JSON object with ``joints`` and the robot keys of a gait file.

    Parameters
    ----------
    path : str or os.PathLike
        The robot file (JSON); a bad file or value raises a one-line InputError.

    Returns
    -------
    Robot
    """
    d = read_json_file(path, what="robot file")
    if not isinstance(d, dict):
        raise InputError(f"robot file {show(str(path))}: expected a JSON object at the top level")
    for k in d:
        if k not in ROBOT_KEYS and k not in ("joints", "name") and k not in IGNORED_KEYS:
            raise InputError(f"{show_key(k)}: unknown key for a robot file (allowed: joints, "
                             f"{', '.join(ROBOT_KEYS)})")
    if "joints" not in d:
        raise InputError("joints: missing in the robot file (number of yaw joints, 2 to 200)")
    n = _number("joints", d["joints"])
    if not isinstance(n, int):
        raise InputError(f"joints: expected an integer, got {show(n)}")
    return robot_from_dict(d, n)


def save_robot_file(path, robot: Robot) -> Path:
    """Write ``robot`` as a robot file (what :func:`load_robot_file` reads).

    Parameters
    ----------
    path : str or os.PathLike
        Where to write the file (JSON).
    robot : Robot
        The robot to write.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    from ._fsio import write_text
    return write_text(path, json.dumps(robot.to_dict(), indent=2) + "\n")


def gait_from_dict(d: dict, *, robot: Robot | None = None) -> tuple[Gait, Robot]:
    """Gait and robot from a gait-file mapping (see the module docstring).

    Parameters
    ----------
    d : dict
        The mapping, in file units (degrees in ``_deg`` keys).
    robot : Robot, optional
        Robot whose fields the mapping's robot keys override.

    Returns
    -------
    gait : Gait
        The gait (radians inside).
    robot : Robot
        The robot.

    Examples
    --------
    >>> from omegaturn.io import gait_from_dict
    >>> gait, robot = gait_from_dict({"template": "serpenoid", "joints": 8, "k": 1.5, "A_deg": 30})
    >>> type(gait).__name__, round(gait.A, 4), robot.n_joints
    ('Serpenoid', 0.5236, 8)
    """
    if not isinstance(d, dict):
        raise InputError("gait file: expected a JSON object at the top level")
    if "template" not in d:
        raise InputError("template: missing (one of the names `omegaturn gaits` lists)")
    name = d["template"]
    if not isinstance(name, str):
        raise InputError(f"template: expected a template name (a string), got {show(name)}")
    cls = get_template(name)
    allowed = set(cls.file_keys()) | set(ROBOT_KEYS) | {"template"} | set(IGNORED_KEYS)
    for k in d:
        if k not in allowed:
            raise InputError(f"{show_key(k)}: unknown key for template {cls.NAME!r} (allowed: "
                             f"{', '.join(cls.file_keys())}, robot keys; see `omegaturn gaits`)")
    gait = cls.from_file_params({k: _number(k, d[k]) for k in cls.file_keys() if k in d})
    return gait, robot_from_dict(d, gait.n_joints, robot)


def load_gait(path, *, robot: Robot | None = None) -> tuple[Gait, Robot]:
    """Read a gait file; errors name the file and the key.

    Parameters
    ----------
    path : str or os.PathLike
        The gait file (JSON).
    robot : Robot, optional
        Robot whose fields the file's robot keys override.

    Returns
    -------
    gait : Gait
        The gait (radians inside).
    robot : Robot
        The robot.
    """
    d = read_json_file(path, what="gait file")
    if not isinstance(d, dict):
        raise InputError(f"gait file {show(str(path))}: expected a JSON object at the top level")
    return gait_from_dict(d, robot=robot)


def save_gait(path, gait: Gait, robot: Robot | None = None, **sections) -> Path:
    """Write a gait file (plus robot fields and optional extra sections such as ``optimization``).

    Parameters
    ----------
    path : str or os.PathLike
        The file written (atomically).
    gait : Gait
        The gait.
    robot : Robot, optional
        Its robot; its fields are written beside the gait's.
    **sections
        Extra top-level sections (e.g. ``optimization=...``), written as given.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    d = gait.to_file_dict()
    if robot is not None:
        r = robot_to_dict(robot)
        r.pop("joints")
        d.update(r)
    for k, v in sections.items():
        if k not in IGNORED_KEYS:
            raise InputError(f"{k}: not a gait-file section (allowed: {', '.join(IGNORED_KEYS)})")
        d[k] = v
    from ._fsio import write_text
    return write_text(path, json.dumps(d, indent=2) + "\n")
