"""Where compliance pays: maps of the compliant / open-loop omega turn in peg boards (MuJoCo).

Four maps (``omegaturn compliance-map``), each cell ``trials`` seeded trials of ``cycles`` cycles
in both modes (open loop and compliant, eq. 6, the same start poses), summarised by the mean and
sample standard deviation of the turning angle per cycle in each mode, their ratio
compliant / open loop, the stuck and unstable counts, the torque-saturation fraction and the
wedging fraction (:func:`omegaturn.sim.measure.wedged_ticks`):

* ``servo``: servo stiffness ``kp`` x torque limit, in a peg board of ``spacing_bl`` (0.3 BL).
  The back-EMF damping scales with the torque at a fixed no-load speed (``kv = limit / 6.18
  rad/s``, the AX-12A's 59 rev/min): a stronger motor of the same speed.
* ``spacing``: peg spacing x servo class (:mod:`omegaturn.actuators`; ``"default"`` is the
  package's :class:`omegaturn.sim.ServoParams`).
* ``gains``: the torque unit of eq. 6 x ``B = K`` (``M = 1``): the paper's ``M = I, B = K = 8 I``
  with the package's 4 N m unit is one cell; open-loop trials do not depend on the gains and are
  run once.
* ``friction``: the peg friction coefficient.

Every trial is one job of :func:`omegaturn._jobs.run_jobs` (all maps in one call, so a trial two
maps share runs once), cached with the same job and kind as :mod:`.compliance`'s trials: a
compliance study and a map with the same trials reuse each other's cache entries.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from .._jobs import as_cache, run_jobs
from .._validate import InputError, check_int, check_real, show
from ..actuators import SERVO_CLASSES
from ..control import AdmittanceSettings
from .compliance import MODEL, TRIAL_KIND, _study_job, servo_label, study_gaits
from .results import StudyResult, paper_result

from .. import sim as _sim  # noqa: F401,E402  (ImportError without the mujoco extra)

__all__ = ["MAPS", "MapGrid", "QUICK_GRID", "compliance_map", "map_cell", "pegboard_gain_study"]

MAPS = ("servo", "spacing", "gains", "friction")

#: No-load speed that sets kv in the servo map (rad/s): the AX-12A's 59 rev/min.
SERVO_MAP_SPEED_RAD_S = 59.0 * 2 * math.pi / 60.0


def _reals(name, values, lo, hi, *, lo_open=False):
    vals = tuple(values) if isinstance(values, (tuple, list)) else (values,)
    if not vals:
        raise InputError(f"{name}: expected at least one value")
    return tuple(check_real(name, v, lo, hi, lo_open=lo_open) for v in vals)


@dataclass(frozen=True)
class MapGrid:
    """The axes of the maps and the trials per cell (the default resolution; :data:`QUICK_GRID`).

    Parameters
    ----------
    kp_nm_per_rad : tuple of float
        Servo stiffness axis of the ``servo`` map (N m/rad), each in (0, 200].
    torque_limits_nm : tuple of float
        Torque-limit axis of the ``servo`` map (N m), each in (0, 50].
    spacings_bl : tuple of float
        Peg spacings of the ``spacing`` map (body lengths), each in [0.1, 2].
    servo_classes : tuple of str
        Servo classes of the ``spacing`` map: keys of :data:`omegaturn.actuators.SERVO_CLASSES`
        or ``"default"``.
    torque_units_nm : tuple of float
        Torque unit of eq. 6 in the ``gains`` map (N m), each in (0, 100].
    damping_stiffness : tuple of float
        ``B = K`` (multiples of the identity, ``M = 1``) in the ``gains`` map, each in (0, 1000].
    peg_friction : tuple of float
        Peg friction coefficients of the ``friction`` map, each in [0, 5].
    spacing_bl : float
        Peg spacing of the ``servo``, ``gains`` and ``friction`` maps (body lengths), in [0.1, 2].
    trials : int
        Seeded trials per cell and mode, in [1, 1000].
    cycles : int
        Gait cycles per trial, in [1, 100].
    period_s : float
        Gait period (s), in [0.5, 100] (the package's 10 s: near quasi-static).
    """

    kp_nm_per_rad: tuple = (5.0, 10.0, 20.0, 40.0)
    torque_limits_nm: tuple = (0.75, 1.5, 3.0, 6.0)
    spacings_bl: tuple = (0.2, 0.3, 0.4, 0.5, 0.6)
    servo_classes: tuple = ("default", "ax12", "xl430", "xm430", "xm540")
    torque_units_nm: tuple = (1.0, 2.0, 4.0, 8.0)
    damping_stiffness: tuple = (2.0, 8.0, 32.0)
    peg_friction: tuple = (0.1, 0.3, 0.6, 1.0)
    spacing_bl: float = 0.3
    trials: int = 6
    cycles: int = 3
    period_s: float = 10.0

    def __post_init__(self):
        f = object.__setattr__
        f(self, "kp_nm_per_rad", _reals("kp_nm_per_rad", self.kp_nm_per_rad, 0.0, 200.0, lo_open=True))
        f(self, "torque_limits_nm", _reals("torque_limits_nm", self.torque_limits_nm, 0.0, 50.0, lo_open=True))
        f(self, "spacings_bl", _reals("spacings_bl", self.spacings_bl, 0.1, 2.0))
        f(self, "torque_units_nm", _reals("torque_units_nm", self.torque_units_nm, 0.0, 100.0, lo_open=True))
        f(self, "damping_stiffness", _reals("damping_stiffness", self.damping_stiffness, 0.0, 1000.0, lo_open=True))
        f(self, "peg_friction", _reals("peg_friction", self.peg_friction, 0.0, 5.0))
        f(self, "spacing_bl", check_real("spacing_bl", self.spacing_bl, 0.1, 2.0))
        classes = tuple(self.servo_classes) if isinstance(self.servo_classes, (tuple, list)) else (self.servo_classes,)
        if not classes:
            raise InputError("servo_classes: expected at least one value")
        for c in classes:
            if c != "default" and c not in SERVO_CLASSES:
                raise InputError(f"servo_classes: {show(c)} is not one of default, {', '.join(SERVO_CLASSES)}")
        f(self, "servo_classes", classes)
        f(self, "trials", check_int("trials", self.trials, 1, 1000))
        f(self, "cycles", check_int("cycles", self.cycles, 1, 100))
        f(self, "period_s", check_real("period_s", self.period_s, 0.5, 100.0))

    def with_(self, **changes) -> "MapGrid":
        return replace(self, **changes)


#: The ``--quick`` resolution (about 160 trials of 2 cycles).
QUICK_GRID = MapGrid(kp_nm_per_rad=(5.0, 15.0, 45.0), torque_limits_nm=(0.75, 1.5, 3.0), spacings_bl=(0.2, 0.4, 0.6),
                     torque_units_nm=(1.0, 4.0), damping_stiffness=(8.0,), peg_friction=(0.1, 0.6), trials=3, cycles=2)


def _servo(key):
    from ..sim import ServoParams
    return ServoParams() if key == "default" else ServoParams.from_class(key)


def _cells(name: str, grid: MapGrid, base_model, base_control):
    """(axes, cells) of one map; a cell is (coordinates dict, spacing, ModelParams, compliant settings)."""
    sp0 = grid.spacing_bl
    if name == "servo":
        from ..sim import ServoParams
        axes = {"kp_nm_per_rad": grid.kp_nm_per_rad, "torque_limit_nm": grid.torque_limits_nm}
        cells = [({"kp_nm_per_rad": kp, "torque_limit_nm": lim}, sp0,
                  replace(base_model, servo=ServoParams(kp_nm_per_rad=kp, kv_nm_s_per_rad=lim / SERVO_MAP_SPEED_RAD_S,
                                                        torque_limit_nm=lim, servo_class="custom")), base_control)
                 for kp in grid.kp_nm_per_rad for lim in grid.torque_limits_nm]
    elif name == "spacing":
        axes = {"servo_class": grid.servo_classes, "spacing_bl": grid.spacings_bl}
        cells = [({"servo_class": c, "spacing_bl": sp}, sp, replace(base_model, servo=_servo(c)), base_control)
                 for c in grid.servo_classes for sp in grid.spacings_bl]
    elif name == "gains":
        axes = {"torque_unit_nm": grid.torque_units_nm, "damping_stiffness": grid.damping_stiffness}
        cells = [({"torque_unit_nm": u, "damping_stiffness": bk}, sp0, base_model,
                  base_control.with_(mass=1.0, damping=bk, stiffness=bk, torque_unit_nm=u))
                 for u in grid.torque_units_nm for bk in grid.damping_stiffness]
    elif name == "friction":
        axes = {"peg_friction": grid.peg_friction}
        cells = [({"peg_friction": mu}, sp0, replace(base_model, contact=replace(base_model.contact, obstacle_friction=mu)),
                  base_control) for mu in grid.peg_friction]
    else:
        raise InputError(f"maps: {show(name)} is not one of {', '.join(MAPS)}")
    return {k: list(v) for k, v in axes.items()}, cells


def _cell_jobs(spacing_bl, model, compliant, seeds, settings, robot=None):
    """The open-loop and compliant jobs of one cell (the job tuples of :mod:`.compliance`)."""
    from ..sim import OPEN_LOOP, PegBoard, flat_baseline
    omega, robot = study_gaits(robot)["omega"]
    env = PegBoard(spacing_bl=float(spacing_bl))
    baseline = flat_baseline(omega, robot, model=model, sim=settings, control=compliant) \
        if compliant.torque_reference == "baseline" else None
    jobs = []
    for mode, ctl, base in (("open-loop", OPEN_LOOP, None), ("compliant", compliant, baseline)):
        jobs += [(mode, ("omega", omega, robot, env, ctl, settings, model, s, base)) for s in seeds]
    return jobs


def _mode_summary(metrics: list[dict]) -> dict:
    from ..sim import trial_statistics
    used = [m for m in metrics if m.get("status", "ok") != "unstable"]

    def mean(key):
        vals = [m[key] for m in used if m.get(key) is not None]
        return float(np.mean(vals)) if vals else None
    return {**trial_statistics(metrics), "per_trial_deg": [m["rotation_deg_per_cycle"] for m in used],
            "wedging_fraction": mean("wedging_fraction"),
            "torque_saturation_fraction": mean("torque_saturation_fraction")}


def _ratio(a, b):
    return None if a is None or b is None or b == 0 else a / b


def _summarise_cell(coords, metrics_open, metrics_comp) -> dict:
    o, c = _mode_summary(metrics_open), _mode_summary(metrics_comp)
    return {**coords, "open_loop": o, "compliant": c,
            "ratio": _ratio(c["rotation_deg_per_cycle"], o["rotation_deg_per_cycle"]),
            "std_ratio": _ratio(c["rotation_deg_per_cycle_std"], o["rotation_deg_per_cycle_std"])}


def map_cell(spacing_bl: float = 0.3, *, model=None, control: AdmittanceSettings = AdmittanceSettings(),
             trials: int = 2, cycles: int = 1, period_s: float = 10.0, seed: int = 0, workers: int | None = 1,
             cache=None, robot=None) -> dict:
    """One map cell: ``trials`` seeded trials in both modes in a peg board; the cell's summary.

    Parameters
    ----------
    spacing_bl : float
        Peg spacing (body lengths).
    model : omegaturn.sim.ModelParams or None
        The robot's physics (default ``ModelParams()``).
    control : AdmittanceSettings
        The compliant controller (``compliant`` is forced on).
    trials, cycles, seed : int
        Trials per mode, cycles per trial, the seed of the start poses.
    period_s : float
        Gait period (s).
    workers : int or None
        Processes (1: here).
    cache : omegaturn._jobs.Cache, folder or None
        The trial cache.
    robot : Robot, optional
        The robot (see :func:`.compliance.study_gaits`; None: the default 8-joint robot).

    Returns
    -------
    dict
        ``open_loop`` and ``compliant`` summaries, ``ratio``, ``std_ratio``.
    """
    from ..sim import ModelParams, SimSettings, trial_seeds
    model = ModelParams() if model is None else model
    settings = SimSettings(cycles=check_int("cycles", cycles, 1, 100), period_s=period_s)
    seeds = trial_seeds(seed, check_int("trials", trials, 1, 1000))
    tagged = _cell_jobs(spacing_bl, model, control.with_(compliant=True), seeds, settings, robot)
    out = run_jobs(_study_job, [j for _, j in tagged], workers=workers, cache=as_cache(cache), kind=TRIAL_KIND)
    n = len(seeds)
    return _summarise_cell({"spacing_bl": float(spacing_bl)}, out[:n], out[n:])


def compliance_map(*, maps=MAPS, grid: MapGrid | None = None, quick: bool = False, seed: int = 0,
                   workers: int | None = None, progress=None, cache=None, warn=None, scheduler=None,
                   model=None, control: AdmittanceSettings = AdmittanceSettings(), robot=None) -> StudyResult:
    """Run the maps (see the module docstring).

    Parameters
    ----------
    maps : sequence of str
        Which of :data:`MAPS` to run.
    grid : MapGrid or None
        Axes and trials (default :class:`MapGrid`, or :data:`QUICK_GRID` with ``quick``).
    quick : bool
        Use :data:`QUICK_GRID` when ``grid`` is None.
    seed : int
        Seeds the start poses (trial k of every cell uses the k-th seed).
    workers, progress, cache, warn, scheduler
        As :func:`omegaturn._jobs.run_jobs`: processes, ``progress(done, total, note)``, the trial
        cache (a :class:`~omegaturn._jobs.Cache` or folder), cache warnings, a Dask cluster.
    model : omegaturn.sim.ModelParams or None
        The base physics (servo, contacts) the maps vary.
    control : AdmittanceSettings
        The base compliant controller the ``gains`` map varies.
    robot : Robot, optional
        The robot of every trial (``--robot``; see :func:`.compliance.study_gaits`; None: the
        default 8-joint robot); part of each trial's cache key.

    Returns
    -------
    StudyResult
        ``data["maps"][name]``: ``axes`` and ``cells`` (see :func:`map_cell`'s summary, plus the
        cell's coordinates); ``paper_rows``: ``compliant/pegboard/gain`` from the ``spacing`` map
        of the first servo class; ``config``; ``data["timings_s"]``.
    """
    from ..sim import ModelParams, SimSettings, trial_seeds
    grid = (QUICK_GRID if quick else MapGrid()) if grid is None else grid
    maps = tuple(maps) if not isinstance(maps, str) else (maps,)
    if not maps:
        raise InputError(f"maps: expected one or more of {', '.join(MAPS)}")
    base_model = ModelParams() if model is None else model
    compliant = control.with_(compliant=True)
    settings = SimSettings(cycles=grid.cycles, period_s=grid.period_s)
    seeds = trial_seeds(seed, grid.trials)
    t0 = time.perf_counter()
    layout, jobs = {}, []
    for name in maps:
        axes, cells = _cells(name, grid, base_model, compliant)
        layout[name] = (axes, [])
        for coords, sp, model_c, ctl in cells:
            first = len(jobs)
            jobs += [j for _, j in _cell_jobs(sp, model_c, ctl, seeds, settings, robot)]
            layout[name][1].append((coords, first))
    t_base = time.perf_counter() - t0

    def tick(done, total, note):
        if progress:
            progress(done, total, note or "compliance map")
    metrics = run_jobs(_study_job, jobs, workers=workers, progress=tick, cache=as_cache(cache), kind=TRIAL_KIND,
                       warn=warn, scheduler=scheduler)
    n = grid.trials
    data = {"maps": {}, "timings_s": {"baselines": t_base, "simulation": time.perf_counter() - t0 - t_base,
                                      "trials": len(jobs), "distinct_trials": len({id(m) for m in metrics})}}
    rows = []
    for name, (axes, cells) in layout.items():
        summ = [_summarise_cell(c, metrics[i:i + n], metrics[i + n:i + 2 * n]) for c, i in cells]
        data["maps"][name] = {"axes": axes, "cells": summ}
        rows += [{"map": name, **c} for c in summ]
    config = {"maps": list(maps), "grid": asdict(grid), "seed": seed, "quick": quick,
              "controller": compliant.to_dict(), "sim": asdict(settings), "model": base_model.to_dict(),
              "servo_classes": {k: c.describe() for k, c in SERVO_CLASSES.items()},
              "robot": None if robot is None else robot.to_dict()}
    return StudyResult(name="compliance_map", rows=tuple(rows), paper_rows=tuple(_paper_rows(data, grid)),
                       claims=(), config=config, data=data)


def _paper_rows(data, grid):
    spacing = data["maps"].get("spacing")
    if spacing is None:
        return []
    cls = grid.servo_classes[0]
    cells = [c for c in spacing["cells"] if c["servo_class"] == cls]
    comp = [c["compliant"]["rotation_deg_per_cycle"] for c in cells]
    ratios = [c["ratio"] for c in cells if c["ratio"] is not None]
    label = servo_label(_servo(cls))
    return [paper_result("compliant/pegboard/gain", None if None in comp else float(np.mean(comp)),
                         model=f"{MODEL}; servo class: {label}",
                         details={"servo_class": cls, "per_spacing": [
                             {"spacing_bl": c["spacing_bl"], "ratio_compliant_to_open_loop": c["ratio"],
                              "open_loop_deg": c["open_loop"]["rotation_deg_per_cycle"],
                              "compliant_deg": c["compliant"]["rotation_deg_per_cycle"],
                              "open_loop_std_deg": c["open_loop"]["rotation_deg_per_cycle_std"],
                              "compliant_std_deg": c["compliant"]["rotation_deg_per_cycle_std"],
                              "open_loop_wedging": c["open_loop"]["wedging_fraction"],
                              "compliant_wedging": c["compliant"]["wedging_fraction"]} for c in cells],
                             "note": "simulated_deg: compliant turning averaged over spacings (compliance-map)"},
                         extra={"simulated_ratio": float(np.mean(ratios)) if ratios else None, "paper_ratio": 1.3})]


def pegboard_gain_study(*, quick: bool = False, seed: int = 0, workers=None, progress=None, cache=None, warn=None,
                        scheduler=None) -> StudyResult:
    """The report's ``compliant/pegboard/gain`` row: the ``spacing`` map for the package's default
    servo at the compliance study's resolution (10 trials of 3 cycles at 0.2-0.6 BL; quick: 4 of 2
    at 0.2, 0.4, 0.6), so that with a shared cache the two reuse each other's trials.

    Parameters
    ----------
    quick, seed, workers, progress, cache, warn, scheduler
        As :func:`compliance_map`.

    Returns
    -------
    StudyResult
    """
    grid = MapGrid(servo_classes=("default",), spacings_bl=(0.2, 0.4, 0.6) if quick else (0.2, 0.3, 0.4, 0.5, 0.6),
                   trials=4 if quick else 10, cycles=2 if quick else 3)
    return compliance_map(maps=("spacing",), grid=grid, quick=quick, seed=seed, workers=workers, progress=progress,
                          cache=cache, warn=warn, scheduler=scheduler)
