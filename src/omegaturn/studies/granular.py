"""The granular-media study (Results, "Omega Turn in Granular Media").

The paper runs the omega turn (k_o = 1), the offset turn and the geometric turn (k_o = k_f) with
k_f = 1.5, theta_max = 90 deg and N = 8 on the surface of a pool of 6 mm plastic spheres and finds
78.5 +/- 6.5 deg per cycle for the omega turn against 2.9 and 4.8 deg for the other two. Here the
same three gaits are

* optimized *in the granular medium* (granular RFT, :mod:`omegaturn.media.rft`; default preset
  ``plastic-6mm``, an estimate for the paper's pool) under the joint limit and self-collision
  constraints, exactly as the hard-ground studies optimize them on Coulomb friction
  (:mod:`.tasks`), then refined by local runs started from both that optimum and the hard-ground
  optimum (:func:`omegaturn.geometry.optimize.maximize_turning` with those starts, so the result is
  never worse than either), and simulated there: these values fill the ``granular/*`` rows;
* optimized on hard ground (Coulomb) and simulated on hard ground, for the ratio of the omega
  turn's granular to hard-ground turning;
* the hard-ground optimum simulated in the granular medium ("transfer"): the paper does not say
  that its gaits were re-optimized for the pool, so this is the other reading of the experiment;
  it is reported beside each row;
* a sensitivity scan: the same gaits in media whose cross-body response is scaled by 0.35 ... 3
  (broadside-to-axial anisotropy from about 1 to 9 for the default preset), to show which way the
  comparison moves with the least certain number of the medium.

The offset turn is eq. (5) (serpenoid with constant curvature offset kappa, amplitude and kappa
optimized, k = k_f); the paper's two-wave form of it (k_o = 0) is reported beside it. Turning
angles are magnitudes of the rotation per cycle (the optimizer maximizes the magnitude).

Returns plain data (no files, no plots). The model's medium is an estimate and the quasi-static
model ignores grain memory (the furrows a body leaves, Schiebel et al. 2020): the report says
where it disagrees with the paper, nothing is tuned to the paper's numbers.
"""

from __future__ import annotations

import math

import numpy as np

from .._jobs import as_cache, run_jobs
from .._validate import InputError
from ..media import parse_medium
from ..robot import Robot
from .paper import paper_row
from .results import Claim, PaperRow, StudyResult, claim, paper_result
from .tasks import TurnTask, run_tasks, task_robot_fields

__all__ = ["granular_study", "anisotropy_scan", "verify_refined", "GAITS", "DEFAULT_MEDIUM", "PERP_SCALES"]

DEFAULT_MEDIUM = "granular"
K_F = 1.5
THETA_MAX_DEG = 90.0
N_JOINTS = 8
#: Factors on the cross-body response of the sensitivity scan.
PERP_SCALES = (0.35, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0)

#: The compared gaits: paper row suffix -> (task family, k_o). "offset_two_wave" is reported
#: beside the offset turn (the paper equates the two; eq. 5 fills the row as in the hard-ground
#: studies).
GAITS = {
    "omega": ("two-wave", 1.0),
    "offset": ("offset", 0.0),
    "offset_two_wave": ("two-wave", 0.0),
    "geometric": ("two-wave", K_F),
}


def _abs(x):
    return None if x is None else abs(float(x))


def _transfer(row_hard, robot: Robot, medium) -> dict:
    """The hard-ground optimum of a row simulated in the granular medium."""
    from ..io import gait_from_dict
    from ..quasistatic import simulate
    if not row_hard or row_hard.get("gait") is None or not row_hard.get("feasible"):
        return {"rotation_deg": None, "converged": False,
                "message": "no feasible hard-ground gait to transfer"}
    gait, _ = gait_from_dict(row_hard["gait"], robot=robot)
    m = simulate(gait, robot, medium).metrics()
    return {"rotation_deg": m["rotation_deg_per_cycle"], "abs_rotation_deg": _abs(m["rotation_deg_per_cycle"]),
            "converged": m["converged"], "message": m["message"]}


class _Maker:
    """Picklable parameter vector -> gait of one family (SI units)."""

    def __init__(self, family, n_joints, k_o):
        self.family, self.n_joints, self.k_o = family, n_joints, k_o

    def __call__(self, x):
        from ..gaits import Offset, TwoWave
        if self.family == "offset":
            return Offset(self.n_joints, k=K_F, A=float(x[0]), kappa=float(x[1]))
        return TwoWave(self.n_joints, K_F, self.k_o, *map(float, x))

    def params(self, gait_file: dict | None):
        """The parameter vector of a gait-file dict of this family (None if absent)."""
        if not gait_file:
            return None
        if self.family == "offset":
            return [math.radians(gait_file["A_deg"]), math.radians(gait_file["kappa_deg"])]
        d = gait_file
        return [math.radians(d["a_f_deg"]), d["gamma"], math.radians(d["phi_f_deg"]),
                math.radians(d["A_o_deg"]), math.radians(d["phi_o_deg"]), math.radians(d["psi_deg"])]


def _neutral_two_wave(x):
    z = np.array(x, dtype=float)
    z[0] = 0.0
    z[3] = 0.0
    return z


def _neutral_offset(x):
    return np.zeros_like(np.asarray(x, dtype=float))


def _refine(job):
    """Local runs in the granular medium from the given starts; returns a JSON-ready record."""
    from ..design import OptimizeSettings, maximize_turning, two_wave_bounds
    family, k_o, robot_kw, spec, x0s, seed, quick = job
    robot = Robot(**robot_kw)
    law = parse_medium(spec)
    make = _Maker(family, robot.n_joints, k_o)
    settings = OptimizeSettings(n_starts=1, n_local=len(x0s), max_iter=40 if quick else 80)
    if family == "offset":
        tm = robot.theta_max
        bounds = sample = [(0.0, tm), (-tm, tm)]
        neutral = _neutral_offset
    else:
        bounds, sample = two_wave_bounds(robot, settings)
        neutral = _neutral_two_wave
    opt = maximize_turning(make, robot, bounds=bounds, sample_bounds=sample, x0s=x0s, medium=law,
                           seed=seed, optimizer=settings, neutral=neutral)
    out = {"feasible": bool(opt.feasible), "optimizer_converged": bool(opt.converged),
           "message": opt.message, "rotation_deg": None, "abs_rotation_deg": None, "converged": False,
           "gait": None}
    if opt.feasible and opt.gait is not None:
        from ..io import gait_from_dict
        from .tasks import gait_numbers
        gait = gait_from_dict(opt.gait.to_file_dict())[0]  # exactly as its file will hold it
        out.update(gait_numbers(gait, robot, law, settings.verify_samples), gait=gait.to_file_dict())
    return out


def verify_refined(job, rec) -> str | None:
    """Check a reused refinement record: its gait simulated again in the job's medium.

    Parameters
    ----------
    job : tuple
        The refinement job ``(family, k_o, robot_kw, medium_spec, x0s, seed, quick)``.
    rec : dict
        The cached record (``gait`` file dict and ``rotation_deg``).

    Returns
    -------
    str or None
        None when the record holds, else the reason (one phrase).
    """
    from ..design import OptimizeSettings
    from ..io import gait_from_dict
    from .tasks import gait_misfits, gait_numbers, margins_fail, numbers_differ
    try:
        if rec["rotation_deg"] is None:  # nothing to simulate again: run again, without a warning
            return ""
        if rec["feasible"] is not True:
            return "holds a rotation but says its gait is infeasible"
        robot, budget = Robot(**job[2]), OptimizeSettings()
        gait, read = gait_from_dict(rec["gait"], robot=robot)
        fresh = gait_numbers(gait, robot, parse_medium(job[3]), budget.verify_samples)
        return (gait_misfits(gait, read, family=job[0], robot_wanted=robot, k_f=K_F, k_o=job[1])
                or numbers_differ(rec, fresh) or margins_fail(fresh["margins"], budget))
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
        return f"malformed ({type(e).__name__}: {e})"


def _refine_all(jobs, *, workers=None, cache=None, warn=None, scheduler=None):
    """Refinement records of ``jobs`` (see :func:`_refine`), through the job cache."""
    return run_jobs(_refine, jobs, workers=workers, cache=cache, kind="granular-refine", scheduler=scheduler,
                    verify=verify_refined, warn=warn)


def anisotropy_scan(law, gaits: dict, robot: Robot, scales=PERP_SCALES) -> list[dict]:
    """Rotation per cycle of ``gaits`` (name -> gait-file dict) in copies of a granular ``law``
    whose cross-body curve ``f_perp`` is multiplied by each factor in ``scales``.

    Returns one row per factor: ``perp_scale``, ``anisotropy`` (f_perp(90) / f_par(0)) and
    ``rotation_deg`` (name -> signed rotation, None where the balance did not converge).

    Parameters
    ----------
    law : GranularRFT
        The granular force law to scale (:class:`omegaturn.media.GranularRFT`).
    gaits : dict
        Gait name -> gait-file dict (``Gait.to_file_dict()``).
    robot : Robot
        The robot the gaits are simulated on.
    scales : sequence of float
        Factors applied to ``f_perp`` (dimensionless; default ``PERP_SCALES``).
    """
    from ..io import gait_from_dict
    from ..media.rft import GranularRFT, TabulatedCurves
    from ..quasistatic import rotation_per_cycle
    if not isinstance(law, GranularRFT):
        return []
    names = [k for k, g in gaits.items() if g is not None]
    if not names:
        return []
    gs = [gait_from_dict(gaits[k], robot=robot)[0] for k in names]
    ang = np.arange(91.0)
    fp, fn = law.curve(np.radians(ang))
    out = []
    for c in scales:
        scaled = GranularRFT(curves=TabulatedCurves(tuple(ang), tuple(np.maximum(fp, 0.0)),
                                                    tuple(np.maximum(c * fn, 0.0)),
                                                    source=f"scan: f_perp x {c:g}"),
                             n_harmonics=law.n_harmonics, preset="")
        rot, ok = rotation_per_cycle(gs, robot, scaled)
        out.append({"perp_scale": float(c), "anisotropy": scaled.anisotropy,
                    "rotation_deg": {k: (float(np.degrees(r)) if o else None) for k, r, o in zip(names, rot, ok)}})
    return out


def granular_study(*, robot: Robot | None = None, medium: str | None = None, quick: bool = False,
                   seed: int = 0, progress=None, cache=None, workers: int | None = None,
                   method: str = "direct", warn=None, cache_dir=None, scheduler=None) -> StudyResult:
    """Omega, offset and geometric turns optimized and simulated in a granular medium.

    Parameters
    ----------
    robot : Robot, optional
        The robot of the condition, used whole: per-link lengths, widths, masses and per-joint
        limits (default: the paper's N = 8 robot at theta_max = 90 deg).
    medium : str, optional
        Medium spec as on the CLI (``granular``, ``granular:PRESET``, ``granular:FILE.csv``, or any
        other law); default ``granular`` (the ``plastic-6mm`` estimate).
    quick : bool
        Smaller optimization budget (see :mod:`.tasks`).
    seed : int
        Seed of the optimizers' random starts (same seed, same result).
    progress : callable ``(done, total, note)``, optional
        Called after each optimized gait.
    cache : :class:`omegaturn._jobs.Cache` or folder, optional
        The job cache (``cache_dir=`` is the old spelling; keyed by condition and code; a CSV
        medium is keyed by its path, not its content).
    workers : int, optional
        Processes for the optimizations (default: all cores).
    method : {"direct", "height"}
        Optimizer (:func:`omegaturn.geometry.optimize.optimize_two_wave`; the offset turn always
        uses the direct method).
    warn : callable ``(line)``, optional
        Told about each cache entry that was rejected and recomputed.
    scheduler : optional
        A Dask cluster (:mod:`omegaturn.cluster`) to run the jobs on (default: the local pool).
    cache_dir : str or pathlib.Path or None
        Deprecated spelling of ``cache`` (a folder).

    Returns
    -------
    StudyResult
        ``rows`` (one per gait and medium: ``id``, ``medium``, ``rotation_deg_per_cycle``,
        ``abs_rotation_deg``, ``gait`` (file form), ``converged``, ``feasible``, ...),
        ``paper_rows`` (``granular/omega``, ``granular/offset``, ``granular/geometric``),
        ``claims``, ``config``; ``data``: ``ratio`` (omega granular / hard ground), ``transfer``
        (hard-ground optima in the granular medium), ``sensitivity``, ``medium`` (the law's
        description), ``task_rows``.
    """
    spec = DEFAULT_MEDIUM if medium is None else medium
    if not isinstance(spec, str):
        raise InputError("medium: give a medium spec string such as 'granular:plastic-6mm' "
                         "(the study's tasks run in separate processes and are cached by name)")
    law = parse_medium(spec)  # fail fast on a bad spec, with the parser's one-line message
    robot = Robot(n_joints=N_JOINTS, theta_max=math.radians(THETA_MAX_DEG)) if robot is None else robot
    cache = as_cache(cache if cache is not None else cache_dir)
    by, results = _optimize(spec, robot, method=method, seed=seed, quick=quick, workers=workers, cache=cache, scheduler=scheduler,
                            progress=progress, warn=warn)
    _refine_optima(by, robot, spec, seed=seed, quick=quick, workers=workers, cache=cache, warn=warn, scheduler=scheduler,
                   progress=progress, total=len(results))
    transfer = {name: _transfer(by[(name, "hard_ground")], robot, law) for name in GAITS}
    ratio = _ratio(by, transfer)
    return StudyResult(
        name="granular", rows=tuple(_rows(by, spec)),
        paper_rows=tuple(_unsure_if_quick(_paper_rows(by, transfer, law, spec), quick)),
        claims=tuple(_claims(by, ratio)),
        config={"quick": quick, "seed": seed, "method": method, "medium_spec": spec},
        data={"medium": law.describe(), "medium_spec": spec, "sensitivity": _sensitivity(law, by, robot),
              "condition": {"joints": robot.n_joints, "k_f": K_F, "theta_max_deg": robot.theta_max_deg,
                            "link_length_m": robot.link_length_m, "link_width_m": robot.link_width_m,
                            "robot": robot.to_dict()},
              "ratio": ratio, "transfer": transfer, "task_rows": results})


def _robot_kw(robot: Robot) -> dict:
    """Every constructor field of ``robot`` (radians, per-link tuples): ``Robot(**kw) == robot``
    bit for bit, and the refinement job (its cache key) holds the whole robot."""
    import dataclasses
    return {f.name: getattr(robot, f.name) for f in dataclasses.fields(robot) if f.init}


def _optimize(spec, robot, *, method, seed, quick, workers, cache, progress, warn, scheduler=None):
    """The four gaits optimized in the medium and on hard ground: ({(name, env): row}, rows)."""
    base = dict(k_f=K_F, method=method, seed=seed, quick=quick, **task_robot_fields(robot))
    tasks, labels = [], []
    for med in (spec, None):
        for name, (family, k_o) in GAITS.items():
            tasks.append(TurnTask(family=family, k_o=k_o, medium=med, **base))
            labels.append((name, "hard_ground" if med is None else "granular"))

    def tick(done, total, note):
        if progress:
            progress(done, total, "granular study")

    results = run_tasks(tasks, workers=workers, cache=cache, progress=tick, warn=warn, scheduler=scheduler)
    return {lab: dict(r) for lab, r in zip(labels, results)}, results


def _refine_optima(by, robot, spec, *, seed, quick, workers, cache, warn, progress, total, scheduler=None):
    """Refine the granular optima from both the granular and the hard-ground optimum (in place;
    kept only where not worse)."""
    robot_kw = _robot_kw(robot)
    jobs, names = [], []
    for name, (family, k_o) in GAITS.items():
        mk = _Maker(family, robot.n_joints, k_o)
        starts = (by[(name, env)] for env in ("granular", "hard_ground"))
        x0s = [x for x in (mk.params(r.get("gait") if r.get("feasible") else None) for r in starts)
               if x is not None]
        if x0s:
            jobs.append((family, k_o, robot_kw, spec, x0s, seed, quick))
            names.append(name)
    refined = _refine_all(jobs, workers=workers, cache=cache, warn=warn, scheduler=scheduler)
    for name, ref in zip(names, refined):
        if progress:
            progress(total, total, f"refined {name}")
        r = by[(name, "granular")]
        r["optimizer_only_abs_rotation_deg"] = r.get("abs_rotation_deg")
        best_before = r.get("abs_rotation_deg") if r.get("feasible") else None
        if ref.get("abs_rotation_deg") is not None and (best_before is None or ref["abs_rotation_deg"] >= best_before):
            r.update(rotation_deg=ref["rotation_deg"], abs_rotation_deg=ref["abs_rotation_deg"],
                     converged=ref["converged"], feasible=True, gait=ref["gait"],
                     displacement_bl=ref.get("displacement_bl"),
                     optimizer_converged=ref["optimizer_converged"] or r.get("optimizer_converged", False),
                     message=f"refined from the granular and hard-ground optima: {ref['message']}")


def _rows(by, spec) -> list[dict]:
    rows = []
    for (name, env), r in by.items():
        rows.append({"id": f"{env}/{name}", "gait_name": name, "environment": env,
                     "medium": spec if env == "granular" else "coulomb",
                     "rotation_deg_per_cycle": r.get("rotation_deg"),
                     "abs_rotation_deg": r.get("abs_rotation_deg"),
                     "displacement_bl_per_cycle": r.get("displacement_bl"),
                     "converged": bool(r.get("converged")), "feasible": bool(r.get("feasible")),
                     "optimizer_converged": bool(r.get("optimizer_converged")),
                     "message": r.get("message"), "gait": r.get("gait"), "task": r.get("task"),
                     "optimizer_only_abs_rotation_deg": r.get("optimizer_only_abs_rotation_deg")})
    return rows


def _val(by, name, env):
    return by[(name, env)].get("abs_rotation_deg")


def _paper_rows(by, transfer, law, spec) -> list[PaperRow]:
    model = f"quasi-static, {law.describe().get('label') or law.NAME} ({spec})"
    out = []
    for name in ("omega", "offset", "geometric"):
        r = by[(name, "granular")]
        details = {"hard_ground_optimized_on_hard_ground_deg": _val(by, name, "hard_ground"),
                   "hard_ground_optimum_in_granular_deg": transfer[name].get("abs_rotation_deg"),
                   "signed_rotation_deg": r.get("rotation_deg")}
        if name == "offset":
            details["two_wave_k_o_0_in_granular_deg"] = _val(by, "offset_two_wave", "granular")
            details["note"] = ("simulated_deg is the offset turn of eq. (5) (serpenoid + constant kappa, A "
                               "and kappa optimized); the two-wave family member k_o = 0 is given beside it")
        out.append(paper_result(
            f"granular/{name}", _val(by, name, "granular"), model=model, gait=r.get("gait"), details=details,
            source=r, condition={"medium": spec, "k_f": K_F},
            reason=("the optimization did not produce a feasible gait whose force balance "
                    f"converged in the granular medium ({r.get('message')})")))
    return out


#: What a quick-mode granular row says of itself (issue 12: a smaller budget names the rows it is
#: unsure of). Measured 2026-12-24: quick gave the omega turn 68.5 and the geometric turn 32.9 deg
#: where the full run's screened search gives 75.3 and 34.2, and 60.5 and 33.0 once its local run
#: took the implicit gradient (docs/reproduction.md).
QUICK_GRANULAR_NOTE = ("quick mode: an unscreened granular search (12 starts, 1 local run), which can end "
                       "well below the full run's screened optimum (15 deg for the omega turn); unsure, "
                       "run without --quick")


def _unsure_if_quick(rows, quick: bool) -> list[PaperRow]:
    """In quick mode every row with a value says it is unsure (:data:`QUICK_GRANULAR_NOTE`)."""
    import dataclasses
    if not quick:
        return list(rows)
    return [dataclasses.replace(r, optimizer_note="; ".join(x for x in (r.optimizer_note, QUICK_GRANULAR_NOTE) if x))
            if r.simulated_deg is not None else r for r in rows]


def _ratio(by, transfer) -> dict:
    og, oh = _val(by, "omega", "granular"), _val(by, "omega", "hard_ground")
    ot = transfer["omega"].get("abs_rotation_deg")
    paper_ratio = paper_row("granular/omega")["mean_deg"] / paper_row("hard_ground/omega")["mean_deg"]
    return {"omega_granular_over_hard_ground": None if og is None or not oh else og / oh,
            "hard_ground_omega_gait_in_granular_over_hard_ground": None if ot is None or not oh else ot / oh,
            "paper": paper_ratio, "omega_granular_deg": og, "omega_hard_ground_deg": oh,
            "hard_ground_omega_gait_in_granular_deg": ot,
            "note": "paper: 78.5 deg in the granular pool over 108.0 deg on hard ground (both the "
                    "robot); model: optimized-in-medium omega turns, and the hard-ground optimum run "
                    "in the granular medium"}


def _claims(by, ratio) -> list[Claim]:
    og = _val(by, "omega", "granular")
    off, geo = _val(by, "offset", "granular"), _val(by, "geometric", "granular")
    ok1 = None if None in (og, off, geo) else (og >= 3 * off and og >= 3 * geo)
    rel = ratio["omega_granular_over_hard_ground"]
    return [
        claim("In granular media the omega turn turns far more than the offset and geometric turns "
              "(here: at least 3 times each; paper 78.5 vs 2.9 and 4.8 deg)", ok1,
              omega_deg=og, offset_deg=off, geometric_deg=geo, paper_omega=78.5, paper_offset=2.9,
              paper_geometric=4.8),
        claim("The omega turn's granular turning approaches its hard-ground turning "
              "(here: ratio >= 0.5; paper 78.5 / 108.0 = 0.73)", None if rel is None else rel >= 0.5,
              ratio=rel, paper_ratio=ratio["paper"]),
    ]


def _sensitivity(law, by, robot) -> dict:
    def feasible(env):
        return {k: by[(k, env)].get("gait") for k in GAITS if by[(k, env)].get("feasible")}
    return {"hard_ground_optima": anisotropy_scan(law, feasible("hard_ground"), robot),
            "granular_optima": anisotropy_scan(law, feasible("granular"), robot),
            "note": "the gaits are fixed (not re-optimized per factor); factor 1 is the study's medium"}
