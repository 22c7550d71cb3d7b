"""Every study the project can run, together, with rows keyed by the paper's result ids.

:func:`reproduce` returns a :class:`ReproduceResult` (no files, no plots): the studies' results,
timings, and one :class:`~omegaturn.studies.results.PaperRow` per row of ``paper_results.json``:
the paper's mean and std, ``simulated_deg`` (or None with a reason), the model behind it and the
optimized gait. Every study runs through one job cache (:class:`omegaturn._jobs.Cache`).
:mod:`omegaturn.report` turns the result into files and computes nothing.

A row is filled only by the study whose model it names: ``hard_ground/omega`` (and the other
physics-engine rows) come from MuJoCo; without the ``sim`` extra they stay empty with the reason,
never filled from the quasi-static model.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from dataclasses import dataclass, field

from .._jobs import as_cache, library_versions
from .hard_ground import HARD_GROUND_STUDIES, StudyConfig, frequency_turn_sweep, reference_gait_claim
from .paper import paper_rows
from .results import PaperRow, StudyResult, _DictView, missing_row
from .tasks import run_tasks

__all__ = ["reproduce", "ReproduceResult", "merge_rows", "mode_label", "mode_description"]

#: Physics-engine studies: name -> (module, function).
ENGINE_STUDIES = {"mujoco_agreement": ("mujoco_agreement", "mujoco_agreement"),
                  # first, so its compliant/pegboard/gain row (servo class named) is the report's; its
                  # trials are the compliance study's peg-board trials (shared through the cache)
                  "compliance_map": ("compliance_map", "pegboard_gain_study"),
                  "compliance": ("compliance", "compliance_study")}


def mode_label(quick: bool) -> str:
    """The words every report line and table uses for the mode that produced it.

    Parameters
    ----------
    quick : bool
        Quick mode (``--quick``) or full mode.
    """
    return "quick mode" if quick else "full mode"


def mode_description(quick: bool) -> str:
    """One sentence on what the mode means for the numbers.

    Parameters
    ----------
    quick : bool
        Quick mode (``--quick``) or full mode.
    """
    if quick:
        return ("Quick mode (--quick): coarser k_o grid and optimizer budget, fewer MuJoCo trials; the numbers "
                "differ from a full run and are not the project's results.")
    return "Full mode: the studies' full grids, optimizer budgets and trial counts."


@dataclass(frozen=True)
class ReproduceResult(_DictView):
    """What :func:`reproduce` returns.

    Parameters
    ----------
    studies : dict
        Name -> :class:`StudyResult`.
    rows : tuple of PaperRow
        One per row of ``paper_results.json``, in the paper's order.
    timings_s : dict
        Wall and CPU seconds per stage.
    notes : dict
        Why a study did not run, by study.
    config : dict
        ``quick``, ``method``, ``seed`` and ``mode`` (:func:`mode_label`).
    warnings : tuple of str
        The one-line messages about rejected cache entries (also passed to ``warn``).
    """

    studies: dict
    rows: tuple
    timings_s: dict = field(default_factory=dict)
    notes: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    warnings: tuple = ()

    @property
    def quick(self) -> bool:
        return bool(self.config.get("quick"))

    @property
    def claims(self) -> list:
        return [c for s in self.studies.values() for c in s.claims]

    def to_dict(self) -> dict:
        return {"studies": {k: s.to_dict() for k, s in self.studies.items()},
                "rows": [r.to_dict() for r in self.rows], "timings_s": dict(self.timings_s),
                "notes": dict(self.notes), "config": dict(self.config), "warnings": list(self.warnings)}


def _optional(module: str, func: str):
    """A study function from a module that may be absent or need an optional extra."""
    try:
        mod = importlib.import_module(f"omegaturn.studies.{module}")
    except ImportError as e:  # e.g. mujoco not installed
        return None, f"{module} unavailable: {e}"
    f = getattr(mod, func, None)
    return (f, None) if f is not None else (None, f"{module}.{func} missing")


def reproduce(*, quick: bool = False, method: str = "direct", seed: int = 0, workers: int | None = None,
              cache=None, progress=None, warn=None, mujoco: bool = True, granular: bool = True,
              cache_dir=None, scheduler=None, robot=None, robot_name: str | None = None) -> ReproduceResult:
    """Run the studies; see :class:`ReproduceResult`.

    Parameters
    ----------
    quick : coarser grids and budgets (a couple of minutes).
    method : "direct" or "height" optimization of each gait.
    seed : seed of every study (same seed, same result).
    workers : processes for the optimizations and trials (default: all cores).
    cache : :class:`omegaturn._jobs.Cache` or folder (``cache_dir=`` is the old spelling): every
        finished job of every study (a rerun then takes seconds).
    progress : ``progress(done, total, note)``; ``note`` starts with the stage ("hard ground",
        "granular", "mujoco_agreement", "compliance").
    warn : ``warn(line)``: told about each cache entry that was rejected and recomputed.
    mujoco, granular : include the physics-engine and granular studies when available.
    scheduler : a Dask cluster (:mod:`omegaturn.cluster`) to run every study's jobs on (default:
        the local pool); the results are the same.
    cache_dir : str or pathlib.Path or None
        Deprecated spelling of ``cache`` (a folder).
    robot : :class:`omegaturn.robot.Robot`, optional
        Run every study on this robot (``reproduce --robot``); the paper's rows then describe it,
        not the paper's robot. The quasi-static studies keep its links at each condition's joint
        count and joint limit (the variables those studies sweep or state: theta_max 60/75/90 deg,
        N = 6/7/8, :func:`.tasks.condition_robot`); the amplitude and spatial-frequency studies
        and the granular study use its joint count; the MuJoCo studies run the robot as it is (its
        joint limits too). Default: the uniform 8-joint robot.
    robot_name : str, optional
        How the report names the robot (default ``uniform-9x14`` without ``robot``, else
        ``"given robot"``).
    """
    import json

    from ..robot import Robot
    cfg = StudyConfig(quick=quick, method=method, seed=seed,
                      robot_json=None if robot is None else json.dumps(robot.to_dict(), sort_keys=True))
    cache = as_cache(cache if cache is not None else cache_dir)
    warnings: list[str] = []

    def _warn(line):
        warnings.append(line)
        if warn:
            warn(line)

    run = dict(workers=workers, cache=cache, warn=_warn, scheduler=scheduler)
    studies: dict[str, StudyResult] = {}
    timings: dict[str, float] = {}
    notes: dict[str, str] = {}
    _hard_ground(cfg, studies, timings, progress=progress, **run)
    _frequency_turn(studies, timings, robot)
    if granular:
        _granular(quick, seed, method, studies, timings, notes, progress=progress, robot=robot, **run)
    if mujoco:
        _engine(quick, seed, studies, timings, notes, progress=progress, robot=robot, **run)
    else:
        notes["mujoco"] = "physics-engine studies skipped (--no-mujoco)"
    return ReproduceResult(studies=studies, rows=tuple(merge_rows(studies, notes)), timings_s=timings, notes=notes,
                           config={"quick": quick, "method": method, "seed": seed, "mode": mode_label(quick),
                                   "mode_description": mode_description(quick),
                                   "robot": (Robot() if robot is None else robot).to_dict(),
                                   "robot_name": robot_name or ("uniform-9x14" if robot is None else "given robot"),
                                   "libraries": library_versions()},
                           warnings=tuple(warnings))


def _stage(progress, stage):
    """A progress callback whose note names the stage."""
    def tick(done, total, note=""):
        if progress:
            progress(done, total, stage if not note or note == stage else f"{stage}: {note}")
    return tick


def _hard_ground(cfg, studies, timings, *, progress, **run):
    """The hard-ground studies (quasi-static, Coulomb): one task list, one pool."""
    r = cfg.robot  # with a robot: its joint count where the study does not sweep N
    hg = [S(cfg) if r is None or "n_joints" not in {f.name for f in dataclasses.fields(S)} else
          S(cfg, n_joints=r.n_joints) for S in HARD_GROUND_STUDIES]
    per_study = [s.tasks() for s in hg]
    t0 = time.perf_counter()
    rows = run_tasks([t for ts in per_study for t in ts], progress=_stage(progress, "hard ground"), **run)
    timings["hard_ground (wall)"] = time.perf_counter() - t0
    i = 0
    for s, ts in zip(hg, per_study):
        mine = rows[i:i + len(ts)]
        i += len(ts)
        t1 = time.perf_counter()
        studies[s.name] = s.summarize(mine)
        # CPU seconds of the study's optimizations (a condition shared by two studies counts in
        # both; a cached condition counts the time it took when it was computed).
        timings[f"{s.name} (task CPU)"] = sum(r.get("seconds", 0.0) for r in mine) + time.perf_counter() - t1


def _frequency_turn(studies, timings, robot=None):
    t1 = time.perf_counter()
    freq = frequency_turn_sweep() if robot is None else frequency_turn_sweep(n_joints=robot.n_joints, robot=robot)
    c = reference_gait_claim(studies["amplitude_modulation"], studies["spatial_frequency"], freq)
    studies["frequency_turn"] = StudyResult(name=freq.name, rows=freq.rows, claims=(c,), config=freq.config,
                                            data=freq.data)
    timings["frequency_turn (wall)"] = time.perf_counter() - t1


def _granular(quick, seed, method, studies, timings, notes, *, progress, robot=None, **run):
    f, why = _optional("granular", "granular_study")
    if f is None:
        notes["granular"] = why
        return
    if robot is not None:  # its links at the study's condition (its joint count, theta_max 90 deg)
        from .granular import THETA_MAX_DEG
        from .tasks import condition_robot
        run["robot"] = condition_robot(robot, robot.n_joints, THETA_MAX_DEG)
    t1 = time.perf_counter()
    # Same cache as the hard-ground tasks: the study's hard-ground optima are among them.
    studies["granular"] = f(quick=quick, seed=seed, method=method, progress=_stage(progress, "granular"), **run)
    timings["granular (wall)"] = time.perf_counter() - t1


def _engine(quick, seed, studies, timings, notes, *, progress, robot=None, **run):
    if robot is not None:
        run["robot"] = robot
    for name, (module, func) in ENGINE_STUDIES.items():
        f, why = _optional(module, func)
        if f is None:
            notes[name] = why
            continue
        t1 = time.perf_counter()
        studies[name] = f(quick=quick, seed=seed, progress=_stage(progress, name), **run)
        timings[f"{name} (wall)"] = time.perf_counter() - t1


#: Why a row of each experiment may be missing: experiment -> the note that explains it.
_REASONS = {"granular": ("granular", "granular study not run"),
            "compliant": ("compliance", "compliance study not run"),
            "rock_pile": ("compliance", "rock-pile study not run")}


def merge_rows(studies: dict, notes: dict) -> list[PaperRow]:
    """One row per paper row, in the paper's order; unfilled rows carry a reason.

    Each row is filled only by a study whose model it names: the physics-engine rows
    (``rock_pile``, ``hard_ground/omega``) stay empty without MuJoCo, with the reason.

    Parameters
    ----------
    studies : dict
        Name -> :class:`StudyResult` of the studies that ran.
    notes : dict
        Study name -> why it did not run (the reason of its empty rows).
    """
    found: dict[str, PaperRow] = {}
    for s in studies.values():
        for r in s.paper_rows:
            found.setdefault(r.id, r)
    out = []
    for p in paper_rows():
        r = found.get(p["id"])
        if r is None:
            note, default = _REASONS.get(p["experiment"], (None, "no study covers this row yet"))
            reason = notes.get(note) or notes.get("mujoco") if note == "compliance" else notes.get(note)
            if p["experiment"] in ("rock_pile", "compliant"):
                reason = ("needs the MuJoCo physics engine (the quasi-static value is not substituted): "
                          + (reason or default))
            r = missing_row(p["id"], reason or default)
        out.append(r)
    return out
