"""Curves of the granular law from tables, and their projection onto odd harmonics.

:class:`TabulatedCurves` holds measured force-versus-attack-angle curves (interpolated by a
periodic spline); :func:`read_curves_csv` / :func:`write_curves_csv` read and write them as CSV
tables, :func:`preset_table` finds the table shipped for a preset, and
:func:`odd_harmonic_coefficients` projects any pair of curves onto the odd harmonics that the law
:class:`omegaturn.media.rft.GranularRFT` evaluates (see that module's docstring for the mathematics).
Every name here is also importable from :mod:`omegaturn.media.rft`.
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._validate import InputError, show
from .rft_presets import HALF_PI, PRESETS

if TYPE_CHECKING:  # the law imports this module; the annotation only names it
    from .rft import GranularRFT

__all__ = [
    "TabulatedCurves",
    "odd_harmonic_coefficients",
    "read_curves_csv",
    "write_curves_csv",
    "CSV_COLUMNS",
    "preset_table",
]

CSV_COLUMNS = ("attack_angle_deg", "f_parallel", "f_perpendicular")

# Quadrature of the L2 projections on [0, pi/2] (Gauss-Legendre; exact far beyond the harmonics
# used, so the projection error is the truncation of the series, not the quadrature).
# The rule is computed on first use and kept (nothing is computed at import: issue 10, start-up).
_NQ = 1024


@functools.lru_cache(maxsize=1)
def _projection_rule():
    """Nodes ``psi`` (rad) and weights of the 1024-point Gauss-Legendre rule on [0, pi/2]."""
    x, w = np.polynomial.legendre.leggauss(_NQ)
    return HALF_PI * 0.5 * (x + 1.0), HALF_PI * 0.5 * w


def odd_harmonic_coefficients(f_par, f_perp, n_harmonics: int):
    """L2 projections of the curves onto the odd harmonics of the symmetry-reduced domain.

    Parameters
    ----------
    f_par, f_perp : callable
        Vectorized functions of the reduced attack angle ``psi`` in [0, pi/2] (rad), per unit load.
    n_harmonics : int
        Number ``K`` of harmonics (orders 1, 3, ..., 2K - 1).

    Returns
    -------
    a, b : (K,) arrays
        ``f_par ~ sum a_k cos((2k+1) psi)``, ``f_perp ~ sum b_k sin((2k+1) psi)``; on [0, pi/2] these
        bases are orthogonal with norm pi/4, so the coefficients are plain projections.
    """
    psi_q, w_q = _projection_rule()
    m = 2 * np.arange(n_harmonics) + 1
    ang = np.outer(m, psi_q)
    fp = np.asarray(f_par(psi_q), dtype=float)
    fn = np.asarray(f_perp(psi_q), dtype=float)
    a = (4 / math.pi) * (np.cos(ang) * (fp * w_q)).sum(-1)
    b = (4 / math.pi) * (np.sin(ang) * (fn * w_q)).sum(-1)
    return a, b


def _series(a, b, psi):
    m = 2 * np.arange(len(a)) + 1
    ang = np.multiply.outer(np.asarray(psi, dtype=float), m)
    return np.cos(ang) @ a, np.sin(ang) @ b



# --------------------------------------------------------------------------------------------
# Curves
# --------------------------------------------------------------------------------------------

#: Closest attack angles of a table (deg): closer rows coincide once mirrored to a period in radians
#: (89.99999999999999 and 90, or 0 and 1e-300, ended in scipy's "x must be strictly increasing").
MIN_ANGLE_STEP_DEG = 1e-6
#: Smallest largest force of a table's column: near the subnormal floats (below 2.2e-308) the
#: solvers' power-of-two rescaling of the loads to order one is not representable (1e-320 ended in
#: an OverflowError); smaller single values are fine (the scale is the column's largest).
MIN_FORCE = 1e-306


@dataclass(frozen=True)
class TabulatedCurves:
    """Measured force-versus-attack-angle curves, interpolated smoothly and periodically.

    The samples on [0, 90] deg are extended to the whole circle by the law's symmetries
    (``g_t(-psi) = g_t(psi)``, ``g_t(pi - psi) = -g_t(psi)``; ``g_n(-psi) = -g_n(psi)``,
    ``g_n(pi - psi) = g_n(psi)``) and interpolated by a periodic cubic spline; the law then projects
    the spline onto its odd harmonics. The spline passes through every sample.

    Parameters
    ----------
    attack_angle_deg : tuple of float
        Strictly increasing reduced attack angles from 0 to 90 deg (both included, at least 4).
    f_parallel, f_perpendicular : tuple of float
        Resistance along / across the element's axis per unit normal load (>= 0). ``f_perpendicular``
        at 0 deg and ``f_parallel`` at 90 deg must vanish by symmetry; values within 5 % of the
        column's peak are taken as measurement noise and set to 0, larger ones are an error.
    source : str
        Where the numbers come from (file name or citation), kept in the medium's description.
    """

    attack_angle_deg: tuple
    f_parallel: tuple
    f_perpendicular: tuple
    source: str = ""
    _splines: tuple = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self):
        ang = tuple(float(x) for x in self.attack_angle_deg)
        fp = tuple(float(x) for x in self.f_parallel)
        fn = tuple(float(x) for x in self.f_perpendicular)
        where = f" in {show(self.source)}" if self.source else ""
        if not (len(ang) == len(fp) == len(fn)):
            raise InputError(f"attack_angle_deg: the three columns differ in length{where}")
        if len(ang) < 4:
            raise InputError(f"attack_angle_deg: need at least 4 rows from 0 to 90 deg, got {len(ang)}{where}")
        for name, col in zip(CSV_COLUMNS, (ang, fp, fn)):
            if not all(math.isfinite(x) for x in col):
                raise InputError(f"{name}: every value must be a finite number{where}")
        if abs(ang[0]) > 1e-9 or abs(ang[-1] - 90.0) > 1e-9:
            raise InputError(f"attack_angle_deg: must start at 0 and end at 90 deg "
                             f"(got {ang[0]:g} to {ang[-1]:g}){where}")
        if any(b <= a for a, b in zip(ang, ang[1:])):
            raise InputError(f"attack_angle_deg: must increase strictly{where}")
        if any(b - a < MIN_ANGLE_STEP_DEG for a, b in zip(ang, ang[1:])):
            raise InputError(f"attack_angle_deg: must increase by at least {MIN_ANGLE_STEP_DEG:g} deg from row to "
                             f"row (closer angles coincide in the interpolation's radians){where}")
        for name, col in (("f_parallel", fp), ("f_perpendicular", fn)):
            if min(col) < 0:
                raise InputError(f"{name}: {min(col):g} is negative; resistive forces are >= 0{where}")
            if 0 < max(col) < MIN_FORCE:
                raise InputError(f"{name}: its largest value {max(col):.3g} is below {MIN_FORCE:g}; scale the table "
                                 f"up (the solvers' rescaling to order one is not representable){where}")
            if max(col) <= 0:
                raise InputError(f"{name}: all zero; the medium must resist motion{where}")
        if fn[0] > 0.05 * max(fn):
            raise InputError(f"f_perpendicular: {fn[0]:g} at 0 deg must be 0 by symmetry "
                             f"(allowed up to 5% of its peak, {0.05 * max(fn):g}){where}")
        if fp[-1] > 0.05 * max(fp):
            raise InputError(f"f_parallel: {fp[-1]:g} at 90 deg must be 0 by symmetry "
                             f"(allowed up to 5% of its peak, {0.05 * max(fp):g}){where}")
        fn = (0.0,) + fn[1:]
        fp = fp[:-1] + (0.0,)
        object.__setattr__(self, "attack_angle_deg", ang)
        object.__setattr__(self, "f_parallel", fp)
        object.__setattr__(self, "f_perpendicular", fn)
        object.__setattr__(self, "_splines", self._build(ang, fp, fn))

    @staticmethod
    def _build(ang, fp, fn):
        from scipy.interpolate import CubicSpline

        x = np.radians(np.asarray(ang))
        fp, fn = np.asarray(fp), np.asarray(fn)
        # One period [0, 2 pi] from the quarter [0, pi/2]: psi, pi - psi, pi + psi, 2 pi - psi.
        xs = np.concatenate([x, np.pi - x[::-1][1:], np.pi + x[1:], 2 * np.pi - x[::-1][1:]])
        gt = np.concatenate([fp, -fp[::-1][1:], -fp[1:], fp[::-1][1:]])
        gn = np.concatenate([fn, fn[::-1][1:], -fn[1:], -fn[::-1][1:]])
        return (CubicSpline(xs, gt, bc_type="periodic"), CubicSpline(xs, gn, bc_type="periodic"))

    def f_par(self, psi):
        return self._splines[0](np.asarray(psi, dtype=float))

    def f_perp(self, psi):
        return self._splines[1](np.asarray(psi, dtype=float))

    def describe(self) -> dict:
        return {"kind": "table", "source": self.source, "rows": len(self.attack_angle_deg)}


# --------------------------------------------------------------------------------------------
# CSV tables
# --------------------------------------------------------------------------------------------

#: Largest granular table read (bytes), longest cell (characters) and largest force magnitude: a
#: common scale factor does not change the quasi-static motion, and values enter sums of squares,
#: so magnitudes above 1e100 are refused rather than left to overflow.
CSV_MAX_BYTES = 4 * 1024 * 1024
CSV_MAX_CELL = 1024
CSV_MAX_VALUE = 1e100


def read_curves_csv(path) -> TabulatedCurves:
    """Force-versus-attack-angle curves from a CSV file.

    Format: a header row with the columns ``attack_angle_deg, f_parallel, f_perpendicular`` (other
    columns are ignored), then one row per attack angle from 0 to 90 deg, strictly increasing.
    ``f_parallel`` / ``f_perpendicular`` are the resistances along / across the element's axis per
    unit normal load (dimensionless; a common scale factor does not change the quasi-static motion,
    so drag forces in N or N/m from one experiment can be used as they are). Lines starting with
    ``#`` are comments. Errors name the file, the column and the row.

    The file is read strictly: UTF-8 (a byte-order mark, as spreadsheet programs write, is
    accepted), at most :data:`CSV_MAX_BYTES`, cells of at most :data:`CSV_MAX_CELL` characters, one
    row per line (a quoted cell running over a line end is refused, not joined), values finite and
    of magnitude at most :data:`CSV_MAX_VALUE`.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.
    """
    import io as _io

    from .._validate import show

    path = Path(path)
    where = f"granular table {show(str(path))}"
    try:
        with path.open("rb") as f:
            data = f.read(CSV_MAX_BYTES + 1)
    except OSError as e:
        raise InputError(f"medium: cannot read {where}: {e.strerror or type(e).__name__}") from None
    if len(data) > CSV_MAX_BYTES:
        raise InputError(f"medium: {where} is larger than {CSV_MAX_BYTES // 1024} kB")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"medium: {where} is not UTF-8 text (byte {e.start} is {data[e.start]:#04x}); "
                         "save it as UTF-8 CSV") from None
    if "\x00" in text:
        raise InputError(f"medium: {where} contains NUL characters; not a text file")
    rows = []  # (line number, cells)
    for lineno, ln in enumerate(_io.StringIO(text, newline=None), start=1):
        ln = ln.rstrip("\r\n")
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        if len(ln) > CSV_MAX_CELL * 8:
            raise InputError(f"medium: line {lineno} of {where} is longer than {CSV_MAX_CELL * 8} characters")
        try:
            cells = next(csv.reader([ln], strict=True))
        except csv.Error as e:
            raise InputError(f"medium: line {lineno} of {where} is not one CSV row ({e}; "
                             "a quoted cell must end on its line)") from None
        rows.append((lineno, cells))
    if not rows:
        raise InputError(f"medium: {where} is empty")
    header = [h.strip() for h in rows[0][1]]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{missing[0]}: column missing in {where} (header: {show(','.join(header), 50)})")
    idx = [header.index(c) for c in CSV_COLUMNS]
    cols = ([], [], [])
    for lineno, row in rows[1:]:
        for k, (j, name) in enumerate(zip(idx, CSV_COLUMNS)):
            cell = row[j] if j < len(row) else ""
            try:
                v = float(cell) if len(cell) <= CSV_MAX_CELL else math.nan
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise InputError(f"{name}: {show(cell)} in line {lineno} of {where} is not a finite number")
            if abs(v) > CSV_MAX_VALUE:
                raise InputError(f"{name}: {v:g} in line {lineno} of {where} is out of range; allowed "
                                 f"magnitude {CSV_MAX_VALUE:g} (scale the table down)")
            cols[k].append(v)
    return TabulatedCurves(tuple(cols[0]), tuple(cols[1]), tuple(cols[2]), source=str(path))


def preset_table(name: str) -> Path:
    """Path of the CSV table shipped with the package for a preset (``data/granular_NAME.csv``).

    Parameters
    ----------
    name : str
        A preset name (a key of :data:`PRESETS`).
    """
    from importlib.resources import files
    if name not in PRESETS:
        raise InputError(f"preset: {show(name)} is not one of {', '.join(PRESETS)}")
    return Path(str(files("omegaturn") / "data" / f"granular_{name}.csv"))


def write_curves_csv(path, law: GranularRFT, angles_deg=None, *, comment: str = "") -> Path:
    """Write a law's curves as a CSV table that :func:`read_curves_csv` reads back.

    ``angles_deg`` defaults to 0, 1, ..., 90 deg. The written values are the law's own harmonic
    series, so the table fed back through :meth:`GranularRFT.from_csv` reproduces the law.

    Parameters
    ----------
    path : str or os.PathLike
        The file written (atomically).
    law : GranularRFT
        The law whose curves are written.
    angles_deg : array_like, optional
        Attack angles of the rows (deg, increasing from 0 to 90); default 0, 1, ..., 90.
    comment : str
        Lines written first as ``#`` comments.
    """
    path = Path(path)
    ang = np.arange(91.0) if angles_deg is None else np.asarray(angles_deg, dtype=float)
    fp, fn = law.curve(np.radians(ang))
    fp[-1] = 0.0 if ang[-1] == 90 else fp[-1]
    fn[0] = 0.0 if ang[0] == 0 else fn[0]
    out = []
    for line in (comment.splitlines() if comment else []):
        out.append(f"# {line}")
    out.append(",".join(CSV_COLUMNS))
    out += [f"{a:g},{p:.10g},{q:.10g}" for a, p, q in zip(ang, np.maximum(fp, 0), np.maximum(fn, 0))]
    from .._fsio import write_text
    return write_text(path, "\n".join(out) + "\n", name="curves")  # atomically, as the docstring says
