"""Files of the reproduction report: figures, ``results.json``, ``index.html`` and ``README.md``.

Reads a :class:`~omegaturn.studies.reproduce.ReproduceResult` and computes nothing: every number,
condition and simulation it draws comes from the studies. Files are written atomically into an
:class:`OutputFolder`, which never replaces a file it did not write itself: it keeps a manifest
(``.omegaturn-manifest.json``) of what it wrote, with each file's sha256, and refuses, in one line,
a file that is not in the manifest or was changed since. The report's first line and every table
say which mode (quick or full) produced them.
"""

from __future__ import annotations

import hashlib
import html
import json
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ._fsio import atomic_path, check_output_dir, write_bytes
from ._validate import InputError, show
from .plots import savefig_tight

__all__ = ["write_report", "disagreement", "OutputFolder", "report_files", "MANIFEST"]

MANIFEST = ".omegaturn-manifest.json"


class OutputFolder:
    """A folder this package writes into, that never replaces a file it did not write.

    ``check(names)`` (before any work) and every write refuse a file that exists and is not in
    the folder's manifest with its current content; the refusal is one
    :class:`~omegaturn._validate.InputError` line naming the file.

    Parameters
    ----------
    path : str or os.PathLike
        The folder (created if missing; checked before any work).
    name : str
        What the folder is, for error lines (e.g. ``"output"``).
    """

    def __init__(self, path, *, name: str = "output"):
        self.name = name
        self.path = check_output_dir(path, name=name)
        self._files = self._read_manifest()

    def _read_manifest(self) -> dict:
        p = self.path / MANIFEST
        self._foreign_manifest = p.exists() or p.is_symlink()  # until it reads as ours
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
            files = d["files"]
            if d.get("written_by") != "omegaturn" or not isinstance(files, dict) or p.is_symlink():
                return {}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return {}  # no (usable) manifest: nothing here is ours
        self._foreign_manifest = False
        return {str(k): str(v) for k, v in files.items()}

    def owns(self, rel: str) -> bool:
        """True when writing ``rel`` replaces nothing but a file this folder wrote, unchanged.

        Parameters
        ----------
        rel : str
            Path relative to the folder.
        """
        p = self.path / rel
        if not p.exists() and not p.is_symlink():
            return True
        if not p.is_file() or p.is_symlink() or rel not in self._files:
            return False
        return hashlib.sha256(p.read_bytes()).hexdigest() == self._files[rel]

    def check(self, names) -> None:
        if self._foreign_manifest:  # a file of that name that is not this package's manifest
            raise InputError(f"{self.name}: {show(MANIFEST)} in {show(str(self.path))} exists and was not written "
                             "by omegaturn; move it away or choose another folder")
        for rel in names:
            if not self.owns(rel):
                raise InputError(f"{self.name}: {show(rel)} in {show(str(self.path))} exists and was not written "
                                 "by omegaturn (or was changed since); move it away or choose another folder")

    def write_bytes(self, rel: str, data: bytes) -> Path:
        self.check([rel])
        p = write_bytes(self.path / rel, data, name=self.name)
        self._record(rel, data)
        return p

    def write_text(self, rel: str, text: str) -> Path:
        return self.write_bytes(rel, text.encode("utf-8"))

    def figure(self, rel: str, fig, *, dpi: int = 130) -> Path:
        """Save a matplotlib figure as PNG (atomically) and close it.

        Parameters
        ----------
        rel : str
            Path of the PNG relative to the folder.
        fig : matplotlib.figure.Figure
            The figure (closed afterwards).
        dpi : int
            Resolution (dots per inch).
        """
        with self.writing(rel) as tmp:
            savefig_tight(fig, tmp, fmt="png", dpi=dpi)
        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close(fig)
        return self.path / rel

    @contextmanager
    def writing(self, rel: str):
        """A temporary path (same folder and suffix) for any writer to write ``rel`` to: renamed over
        it and recorded in the manifest when the block ends without an exception, removed otherwise.

        Parameters
        ----------
        rel : str
            Path of the file relative to the folder (checked first, as :meth:`check`).
        """
        self.check([rel])
        with atomic_path(self.path / rel, name=self.name) as tmp:
            yield tmp
        self._record(rel, (self.path / rel).read_bytes())

    def _record(self, rel: str, data: bytes) -> None:
        self._files[rel] = hashlib.sha256(data).hexdigest()
        text = json.dumps({"written_by": "omegaturn", "files": dict(sorted(self._files.items()))}, indent=1)
        write_bytes(self.path / MANIFEST, text.encode("utf-8"), name=self.name)


def report_files(*, mujoco: bool = True, granular: bool = True) -> list[str]:
    """Every file name :func:`write_report` may write (to check the folder before any work).

    Parameters
    ----------
    mujoco : bool
        Include the physics-engine studies' figures.
    granular : bool
        Include the granular study's figure.

    Returns
    -------
    list of str
        File names relative to the report folder.
    """
    names = ["results.json", "README.md", "index.html", "amplitude_modulation.png", "spatial_frequency.png",
             "joint_number.png", "frequency_turn.png"]
    names += [f"frames_omega_theta_max_{t}.png" for t in (60, 75, 90)]
    if granular:
        names.append("granular.png")
    if mujoco:
        names += ["compliance_pegboard.png", "terrain_comparison.png", "compliance.png", "mujoco_agreement.png"]
    return names


def disagreement(row) -> str | None:
    """Plain words when simulation and paper disagree: |sim - paper| > max(2 std, 15 % of paper, 5 deg).

    Parameters
    ----------
    row : dict
        A row of ``results.json`` (``simulated_deg``, ``paper_mean_deg``, ``paper_std_deg``).

    Returns
    -------
    str or None
        One sentence with the difference and the tolerance; None when they agree or a value is
        missing.

    Examples
    --------
    >>> from omegaturn.report import disagreement
    >>> disagreement({"simulated_deg": 68.8, "paper_mean_deg": 78.5, "paper_std_deg": 6.5}) is None
    True
    >>> disagreement({"simulated_deg": 50.9, "paper_mean_deg": 64.2, "paper_std_deg": 2.7})
    "simulated 50.9 deg is 13.3 deg lower than the paper's 64.2 deg (21 %; tolerance 9.6 deg)"
    """
    sim, mean, std = row.get("simulated_deg"), row.get("paper_mean_deg"), row.get("paper_std_deg")
    if sim is None or mean is None:
        return None
    tol = max(2 * (std or 0.0), 0.15 * abs(mean), 5.0)
    diff = sim - mean
    if abs(diff) <= tol:
        return None
    word = "higher" if diff > 0 else "lower"
    return (f"simulated {sim:.1f} deg is {abs(diff):.1f} deg {word} than the paper's {mean:.1f} deg "
            f"({abs(diff) / abs(mean) * 100:.0f} %; tolerance {tol:.1f} deg)")


def _new_figure(figsize):
    from matplotlib.figure import Figure  # no pyplot: the user's backend is left alone
    fig = Figure(figsize=figsize)
    return fig, fig.subplots()


def _curve_figure(curves, title, paper_points, xlabel="k_o", label_fmt="{}"):
    fig, ax = _new_figure((6, 4))
    for j, (key, pts) in enumerate(curves.items()):
        x = [p["k_o"] for p in pts if p["abs_rotation_deg"] is not None]
        y = [p["abs_rotation_deg"] for p in pts if p["abs_rotation_deg"] is not None]
        ax.plot(x, y, "o-", color=f"C{j}", label=f"simulated, {label_fmt.format(key)}")
        for (pk, px, pm, ps) in paper_points:
            if str(pk) == str(key):
                ax.errorbar([px], [pm], yerr=[ps or 0], fmt="s", color=f"C{j}", mfc="white", ms=8,
                            capsize=4, label=f"paper (robot), {label_fmt.format(key)}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("turning angle per cycle (deg)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _bars_figure(rows, title):
    rows = [r for r in rows if r.paper_mean_deg is not None or r.simulated_deg is not None]
    fig, ax = _new_figure((max(4, 1.2 * len(rows) + 2), 3.6))
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r.paper_mean_deg or 0 for r in rows], 0.4, yerr=[r.paper_std_deg or 0 for r in rows],
           capsize=4, label="paper (robot)", color="0.7")
    ax.bar(x + 0.2, [np.nan if r.simulated_deg is None else r.simulated_deg for r in rows], 0.4,
           label="simulated", color="C0")
    ax.set_xticks(x, [r.id for r in rows], rotation=20, ha="right", fontsize=7)
    ax.set_ylabel("turning angle per cycle (deg)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return fig


def _paper_points(rows, curve_key):
    """(curve key, k_o, paper mean, paper std) of rows whose condition names ``curve_key``."""
    return [(r.condition[curve_key], r.condition["k_o"], r.paper_mean_deg, r.paper_std_deg) for r in rows
            if curve_key in r.condition and "k_o" in r.condition and r.paper_mean_deg is not None]


#: The hard-ground curve figures: study, curve key of the rows' condition, title, label, caption.
_CURVES = (
    ("amplitude_modulation", "theta_max_deg", "Amplitude modulation (k_f = 1.5, N = 8)", "theta_max = {} deg",
     "Turning angle per cycle of the optimized two-wave gait vs k_o for three joint limits; the paper's robot "
     "measurements of the omega turn (k_o = 1) as open squares."),
    ("spatial_frequency", "k_f", "Spatial frequency (theta_max = 90 deg, N = 8)", "k_f = {}",
     "Turning angle vs k_o (0 to k_f) for three forward-wave spatial frequencies; the paper's omega-turn "
     "measurements as open squares."),
    ("joint_number", "joints", "Joint number (k_f = 1.5, theta_max = 90 deg)", "N = {}",
     "Turning angle vs k_o for robots with 6, 7 and 8 yaw joints; the paper's N = 6 and 7 maxima (at "
     "k_o = 0.75) as open squares."),
)


def write_report(result, out_dir) -> Path:
    """Write the report files into ``out_dir``.

    Parameters
    ----------
    result : ReproduceResult
        The studies' results (:func:`omegaturn.studies.reproduce.reproduce`).
    out_dir : str, os.PathLike or OutputFolder
        The report folder.

    Returns
    -------
    pathlib.Path
        The path of ``index.html``.
    """
    folder = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir)
    studies = result.studies
    mode = result.config.get("mode", "")
    figures: list[tuple[str, str]] = []

    def fig(name, f, caption):
        folder.figure(name, f)
        figures.append((name, f"{caption} ({mode})"))

    for study, key, title, label, caption in _CURVES:
        if study in studies:
            s = studies[study]
            fig(f"{study}.png", _curve_figure(s.data["curves"], title, _paper_points(s.paper_rows, key),
                                              label_fmt=label), caption)
    if "amplitude_modulation" in studies:
        _frames(studies["amplitude_modulation"], fig)
    _frequency_figure(studies.get("frequency_turn"), fig)
    _engine_figures(studies, fig)
    for name in ("granular", "compliance", "mujoco_agreement"):
        s = studies.get(name)
        if s is not None and s.paper_rows:
            fig(f"{name}.png", _bars_figure(s.paper_rows, f"{name.replace('_', ' ')} ({'quick' if result.quick else 'full'})"),
                f"{name.replace('_', ' ')}: the paper's robot means (std as error bars) beside the simulation.")
    rows = [dict(r.to_dict(), disagreement=disagreement(r.to_dict())) for r in result.rows]
    claims = [c.to_dict() for c in result.claims]
    data = result.to_dict()
    folder.write_text("results.json", json.dumps({"mode": mode, "rows": rows, "claims": claims,
                                                  "timings_s": data["timings_s"], "notes": data["notes"],
                                                  "config": data["config"], "warnings": data["warnings"],
                                                  "studies": data["studies"]}, indent=1, default=_json))
    folder.write_text("README.md", _markdown(rows, claims, figures, data))
    return folder.write_text("index.html", _html(rows, claims, figures, data))


def _frames(study, fig):
    """Time-lapse frames of the optimized omega turn (k_o = 1) at each theta_max (the study
    simulated them; see :class:`~omegaturn.studies.hard_ground.AmplitudeStudy`)."""
    from .plots import plot_frames
    for name, (res, th) in study.simulations.items():
        f, ax = _new_figure((6, 6))
        plot_frames(res, n_frames=7, ax=ax, title=f"omega turn, theta_max = {th:.0f} deg: "
                    f"{res.rotation_deg_per_cycle:+.1f} deg per cycle")
        fig(f"{name}.png", f, f"Body over one cycle of the optimized omega turn at theta_max = {th:.0f} deg.")


def _frequency_figure(s, fig):
    if s is None or not s.data.get("curve"):
        return
    d = s.data
    fig("frequency_turn.png", _curve_figure({f"k_h = {d['k_h']}": [
        {"k_o": p["k_v"], "abs_rotation_deg": p["abs_rotation_deg"]} for p in d["curve"]]},
        f"Frequency turn on hard ground (quasi-static; A_h = {d['A_h_deg']:g}, A_v = {d['A_v_deg']:g} deg)",
        [], xlabel="k_v (vertical-wave spatial frequency)"),
        "The frequency turn's turning angle per cycle against the vertical wave's spatial frequency "
        "(k_v = k_h is plain sidewinding), in the quasi-static model with the contact pattern of the "
        "vertical wave.")


def _engine_figures(studies, fig):
    s = studies.get("compliance")
    if s is None or not s.data.get("pegboard"):
        return
    from .sim.plots import plot_compliance_study, plot_terrain_comparison
    f, ax = _new_figure((6, 4))
    plot_compliance_study(s.to_dict(), ax=ax)
    fig("compliance_pegboard.png", f, "Peg boards (MuJoCo): turning angle per cycle vs peg spacing, open loop "
        "and compliant omega turn, mean and standard deviation over the trials.")
    if s.data.get("terrain"):
        f, ax = _new_figure((6, 4))
        plot_terrain_comparison(s.to_dict(), ax=ax)
        fig("terrain_comparison.png", f,
            "Rock pile and hard ground (MuJoCo): the compliant omega turn against the reference gaits.")


def _json(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _fmt(x, nd=1):
    return "—" if x is None else f"{x:.{nd}f}"


def _row_cells(r):
    paper = _fmt(r.get("paper_mean_deg"))
    if r.get("paper_std_deg") is not None:
        paper += f" ± {r['paper_std_deg']:.1f}"
    diff = _fmt(r.get("difference_deg"))
    note = "; ".join(x for x in (r.get("disagreement"), r.get("reason"), r.get("optimizer_note")) if x)
    return [r["id"], paper, _fmt(r.get("simulated_deg")), diff, r.get("model") or "", note]


_INTRO = ("Each row of the paper's robot results beside this project's simulation. Paper values are robot "
          "experiments (mean ± std over 3 trials of 3 cycles); simulated values are the turning angle per "
          "cycle of the gait optimized for that condition.")
_HEAD = ["id", "paper (deg)", "simulated (deg)", "difference (deg)", "model", "note"]


def libraries_line(config: dict) -> str:
    """"Python 3.11.2, numpy 2.4.6, ..." from a results config (the MuJoCo rows move with the
    engine's release: docs/reproduction.md)."""
    libs = config.get("libraries") or {}
    if not libs:
        return "library versions not recorded"
    return ", ".join(f"{k} {v if v is not None else 'not installed'}" for k, v in libs.items())


def _markdown(rows, claims, figures, data):
    mode = data["config"].get("mode", "")
    lines = [f"# omegaturn reproduction report ({mode}; robot {data['config'].get('robot_name', 'uniform-9x14')})", "", data["config"].get("mode_description", ""), "",
             _INTRO, "",
             f"Paper rows beside the simulation ({mode}):", "",
             "| " + " | ".join(_HEAD) + " |", "|" + "---|" * len(_HEAD)]
    lines += ["| " + " | ".join(_row_cells(r)) + " |" for r in rows]
    lines += ["", f"## The paper's claims, checked ({mode})", ""]
    for c in claims:
        mark = {True: "HOLDS", False: "DOES NOT HOLD", None: "NOT CHECKED"}[c["holds"]]
        lines.append(f"- **{mark}**: {c['claim']}  \n  numbers: `{json.dumps(c['numbers'], default=_json)}`")
    dis = [r for r in rows if r.get("disagreement")]
    lines += ["", f"## Where simulation and paper disagree ({mode})", ""]
    lines += [f"- `{r['id']}`: {r['disagreement']}" for r in dis] or ["- nowhere beyond the tolerance"]
    missing = [r for r in rows if r.get("simulated_deg") is None]
    if missing:
        lines += ["", f"## Rows without a simulated value ({mode})", ""]
        lines += [f"- `{r['id']}`: {r.get('reason', '')}" for r in missing]
    if data.get("warnings"):
        lines += ["", "## Cache entries recomputed", ""] + [f"- {w}" for w in data["warnings"]]
    lines += ["", f"## Timings (s, {mode})", ""]
    lines += [f"- {k}: {v:.1f}" for k, v in data["timings_s"].items()]
    lines += ["", "## Computed with", "", libraries_line(data["config"])]
    lines += ["", "## Figures", ""]
    lines += [f"![{c}]({n})  \n{c}" for n, c in figures]
    return "\n".join(lines) + "\n"


def _html(rows, claims, figures, data):
    esc = html.escape
    mode = esc(data["config"].get("mode", ""))
    h = [f"<!doctype html><html><head><meta charset='utf-8'><title>omegaturn reproduction report ({mode})</title>",
         "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}td,th{border:1px solid #ccc;"
         "padding:3px 6px;font-size:13px}table{border-collapse:collapse}.bad{color:#b00}.ok{color:#070}"
         "img{max-width:100%}</style></head><body>",
         f"<h1>omegaturn reproduction report ({mode}; robot {esc(data['config'].get('robot_name', 'uniform-9x14'))})</h1>",
         f"<p><b>{esc(data['config'].get('mode_description', ''))}</b></p>", f"<p>{esc(_INTRO)}</p>",
         f"<table><caption>Paper rows beside the simulation ({mode})</caption><tr>"
         + "".join(f"<th>{esc(c)}</th>" for c in _HEAD) + "</tr>"]
    for r in rows:
        cls = " class='bad'" if r.get("disagreement") else ""
        h.append("<tr>" + "".join(f"<td{cls if i == 5 else ''}>{esc(str(c))}</td>"
                                  for i, c in enumerate(_row_cells(r))) + "</tr>")
    h.append(f"</table><h2>The paper's claims, checked ({mode})</h2><ul>")
    for c in claims:
        mark = {True: ("ok", "HOLDS"), False: ("bad", "DOES NOT HOLD"), None: ("", "NOT CHECKED")}[c["holds"]]
        h.append(f"<li><b class='{mark[0]}'>{mark[1]}</b>: {esc(c['claim'])}<br><code>"
                 f"{esc(json.dumps(c['numbers'], default=_json))}</code></li>")
    h.append(f"</ul><h2>Where simulation and paper disagree ({mode})</h2><ul>")
    dis = [r for r in rows if r.get("disagreement")]
    h += [f"<li><code>{esc(r['id'])}</code>: {esc(r['disagreement'])}</li>" for r in dis] or \
        ["<li>nowhere beyond the tolerance</li>"]
    if data.get("warnings"):
        h.append("</ul><h2>Cache entries recomputed</h2><ul>")
        h += [f"<li>{esc(w)}</li>" for w in data["warnings"]]
    h.append(f"</ul><h2>Timings (s, {mode})</h2><ul>")
    h += [f"<li>{esc(k)}: {v:.1f}</li>" for k, v in data["timings_s"].items()]
    h.append(f"</ul><h2>Computed with</h2><p>{esc(libraries_line(data['config']))}</p><h2>Figures</h2>")
    for n, c in figures:
        h.append(f"<figure><img src='{esc(n)}'><figcaption>{esc(c)}</figcaption></figure>")
    h.append("</body></html>")
    return "\n".join(h)
