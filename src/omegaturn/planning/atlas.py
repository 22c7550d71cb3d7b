"""Turning atlas: turning per cycle, displacement per cycle and swept area against one modulation
knob, for the optimized omega turn and the reference turns (offset, geometric).

Knob: the amplitude scale ``a`` in [0, 1] of one optimized gait (every joint angle times ``a``),
not the joint limit ``theta_max`` the paper sweeps. Why: one optimization per robot and medium
instead of one per knob value; the map from the knob to the gait is continuous by construction
(re-optimizing per ``theta_max`` can jump between local optima), every scaled gait stays inside
the joint limit of the full one, and turn-by-angle needs a continuous, monotone map from knob to
turning, which the atlas measures (``monotone``) on its grid. The swept area is the area of the
union of the link rectangles over one cycle (the paper's earlier work counts a small swept area
as an advantage of the omega turn), rasterized at body length / 200.

The atlas is cached on disk (:class:`omegaturn._jobs.Cache`: keyed by the job and by the source of
the package, so a changed optimizer recomputes it); it records which optimizer built it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .._validate import InputError, check_real, show
from ..media import Coulomb, ForceLaw
from ..quasistatic import SolverSettings
from ..robot import Robot
from ..schedule import Schedule, Segment, check_schedule, simulate_schedule, swept_area

__all__ = ["AtlasCurve", "TurningAtlas", "build_atlas", "load_atlas", "atlas_curve", "calibrate_atlas", "KNOB"]

KNOB = "amplitude scale a of every joint angle (a * theta(tau)); a = 1 is the optimized gait"
KINDS = ("omega", "geometric", "offset")


@dataclass(frozen=True)
class AtlasCurve:
    """One gait's row of the atlas: arrays over ``scales`` (deg, body lengths, BL^2).

    Parameters
    ----------
    kind : {"omega", "geometric", "offset"}
        Which turn.
    gait_file : dict
        The gait at full amplitude, in gait-file form (:meth:`gait` reads it).
    scales : tuple of float, shape (S,)
        Amplitude scales in [0, 1], increasing.
    rotation_deg_per_cycle : tuple of float, shape (S,)
        Heading change of one cycle at each scale (deg).
    displacement_bl_per_cycle : tuple of float, shape (S,)
        Centre-of-mass displacement of one cycle (body lengths).
    swept_area_bl2 : tuple of float, shape (S,)
        Area swept by the link rectangles over one cycle (body lengths^2).
    min_clearance_m : tuple of float, shape (S,)
        Minimum self-collision clearance over the cycle (m).
    monotone : bool
        The turning per cycle grows strictly (in the turning direction) along ``scales``.
    optimizer : dict
        Record of the optimizer that built the gait (function, seed, feasibility, ...).
    mujoco : dict or None
        MuJoCo's turning per cycle on the same scales (a
        :class:`~omegaturn.schedule.calibration.TurnCalibration` as a dict; :func:`calibrate_atlas`),
        or None when not measured.
    """

    kind: str
    gait_file: dict
    scales: tuple
    rotation_deg_per_cycle: tuple
    displacement_bl_per_cycle: tuple
    swept_area_bl2: tuple
    min_clearance_m: tuple
    monotone: bool
    optimizer: dict
    mujoco: dict | None = None

    def __post_init__(self):
        where = f"atlas file: curves.{show(self.kind, 20)}"
        if not isinstance(self.kind, str) or not isinstance(self.gait_file, dict):
            raise InputError(f"{where}: expected a kind name and a gait_file object")
        arrays = {}
        for name in ("scales", "rotation_deg_per_cycle", "displacement_bl_per_cycle", "swept_area_bl2",
                     "min_clearance_m"):
            v = getattr(self, name)
            if (not isinstance(v, (tuple, list)) or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in v) or not np.isfinite(np.asarray(v, float)).all()):
                raise InputError(f"{where}.{name}: expected a list of finite numbers")
            arrays[name] = tuple(float(x) for x in v)
            object.__setattr__(self, name, arrays[name])
        sc = np.asarray(arrays["scales"])
        if len(sc) < 2 or (np.diff(sc) <= 0).any() or sc[0] < 0 or sc[-1] > 1:
            raise InputError(f"{where}.scales: expected at least 2 increasing scales in [0, 1]")
        if any(len(v) != len(sc) for v in arrays.values()):
            raise InputError(f"{where}: every list must have one value per scale ({len(sc)})")
        if not isinstance(self.monotone, bool) or not isinstance(self.optimizer, dict) \
                or not (self.mujoco is None or isinstance(self.mujoco, dict)):
            raise InputError(f"{where}: monotone must be true or false, optimizer an object, mujoco an object or null")

    @property
    def calibration(self):
        """The MuJoCo calibration (:class:`~omegaturn.schedule.calibration.TurnCalibration`) or None."""
        from ..schedule.calibration import TurnCalibration
        return None if self.mujoco is None else TurnCalibration.from_dict(self.mujoco)

    def gait(self):
        from ..io import gait_from_dict
        return gait_from_dict(self.gait_file)[0]

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d) -> "AtlasCurve":
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


@dataclass(frozen=True)
class TurningAtlas:
    """The curves of one robot and medium (``curves[kind]`` for kind in omega, geometric, offset).

    Parameters
    ----------
    robot : dict
        The robot (``Robot.to_dict()``).
    medium : dict
        The friction law (``ForceLaw.describe()``).
    knob : str
        What the modulation knob is (:data:`KNOB`).
    curves : dict of str to AtlasCurve
        One curve per kind.
    """

    robot: dict
    medium: dict
    knob: str
    curves: dict

    @property
    def omega(self) -> AtlasCurve:
        return self.curves["omega"]

    def to_dict(self) -> dict:
        return {"format": "omegaturn-atlas/1", "knob": self.knob, "robot": self.robot, "medium": self.medium,
                "curves": {k: c.to_dict() for k, c in self.curves.items()}}

    @classmethod
    def from_dict(cls, d) -> "TurningAtlas":
        if not isinstance(d, dict) or d.get("format") != "omegaturn-atlas/1":
            raise InputError("atlas file: expected format 'omegaturn-atlas/1' (written by omegaturn atlas)")
        for key, kind in (("robot", dict), ("medium", dict), ("knob", str), ("curves", dict)):
            if not isinstance(d.get(key), kind):
                raise InputError(f"atlas file: {key}: expected {'an object' if kind is dict else 'a string'}"
                                 f" (written by omegaturn atlas)")
        if not all(isinstance(c, dict) for c in d["curves"].values()):
            raise InputError("atlas file: curves: expected an object of curve objects")
        if any(c.get("kind") != k for k, c in d["curves"].items()):
            raise InputError("atlas file: curves: each curve's kind must be its key (written by omegaturn atlas)")
        try:
            return cls(robot=d["robot"], medium=d["medium"], knob=d["knob"],
                       curves={k: AtlasCurve.from_dict(c) for k, c in d["curves"].items()})
        except (KeyError, TypeError) as e:
            raise InputError(f"atlas file: malformed ({type(e).__name__}: {show(str(e), 80)})") from None

    def save(self, path) -> Path:
        from .._fsio import write_text
        return write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def load_atlas(path) -> TurningAtlas:
    from ..io import read_json_file
    return TurningAtlas.from_dict(read_json_file(path, what="atlas file"))


def atlas_curve(kind: str, gait, robot: Robot, medium: ForceLaw, solver: SolverSettings, scales,
                optimizer: dict) -> AtlasCurve:
    """Simulate ``gait`` at each amplitude scale (one cycle each) and measure the atlas quantities.

    Parameters
    ----------
    kind : {"omega", "geometric", "offset"}
        Which turn (recorded in the curve).
    gait : Gait
        The gait at full amplitude.
    robot : Robot
    medium : ForceLaw
    solver : SolverSettings
    scales : array_like, shape (S,)
        Amplitude scales in [0, 1].
    optimizer : dict
        Record of the optimizer that built ``gait`` (stored as it is).

    Returns
    -------
    AtlasCurve
    """
    rot, disp, area, clear = [], [], [], []
    L = robot.body_length_m
    for a in scales:
        sched = Schedule((Segment(gait, 1, scale=float(a)),))
        res = simulate_schedule(sched, robot, medium, solver)
        if not res.converged:
            from ..quasistatic import NotConvergedError
            raise NotConvergedError(f"atlas ({kind}, scale {a:g}): {res.message}")
        rot.append(res.heading_change_deg)
        disp.append(float(np.linalg.norm(res.com[-1] - res.com[0])) / L)
        area.append(swept_area(res.link_centre, res.link_angle, robot) / L ** 2)
        clear.append(check_schedule(sched, robot, per_cycle=256).min_clearance_m)
    r = np.array(rot)
    sgn = np.sign(r[-1]) if r[-1] != 0 else 1.0
    monotone = bool(np.all(np.diff(sgn * r) > 0))
    return AtlasCurve(kind=kind, gait_file=gait.to_file_dict(), scales=tuple(float(a) for a in scales),
                      rotation_deg_per_cycle=tuple(rot), displacement_bl_per_cycle=tuple(disp),
                      swept_area_bl2=tuple(area), min_clearance_m=tuple(clear), monotone=monotone,
                      optimizer=optimizer)


#: Curve quantities a cached atlas must reproduce when its gaits are simulated again.
_CURVE_NUMBERS = ("rotation_deg_per_cycle", "displacement_bl_per_cycle", "swept_area_bl2", "min_clearance_m")


def _simulated_again(robot, medium, solver, job, optimizer):
    """The cache's ``verify`` of an atlas entry: each curve's gait (what the optimizer found,
    seconds of work) is kept, and its numbers (a few milliseconds a scale) are simulated again and
    compared (to 1e-9 relative: the same code on the same gait gives the same numbers to
    round-off). The entry must also be the job's: its robot, medium, kinds and scales, each gait of
    its kind's family (k_f, k_o) and feasible at full amplitude (the optimizer's fine check): a
    self-colliding gait put in, its numbers simulated again, agreed with itself."""
    from ..geometry.feasibility import gait_margins
    from ..gaits import Offset, TwoWave

    def misfit(kind, c):
        g = c.gait()
        want = (Offset, (job["k_f"],)) if kind == "offset" else \
            (TwoWave, (job["k_f"], 1.0 if kind == "omega" else job["k_f"]))
        k = (g.k,) if isinstance(g, Offset) else (getattr(g, "k_f", None), getattr(g, "k_o", None))
        if type(g) is not want[0] or g.n_joints != robot.n_joints or k != want[1]:
            return f"holds a {kind} curve of another gait family"
        if not np.array_equal(np.asarray(c.scales, dtype=float), np.asarray(job["scales"], dtype=float)):
            return f"holds a {kind} curve on other scales"
        m = gait_margins(g, robot, n_phase=optimizer.verify_samples)
        if m.joint_limit_margin < optimizer.min_joint_margin - 1e-12 or m.clearance < optimizer.min_clearance_m - 1e-12:
            return f"holds an infeasible {kind} gait (joint-limit margin {np.degrees(m.joint_limit_margin):.3g} deg, " \
                   f"clearance {m.clearance:.3g} m)"
        return None

    def verify(_, result):
        try:
            atlas = TurningAtlas.from_dict(result)
            same = [json.loads(json.dumps(a)) == json.loads(json.dumps(b))
                    for a, b in ((atlas.robot, job["robot"]), (atlas.medium, job["medium"]))]
            if list(atlas.curves) != list(job["kinds"]) or not all(same):
                return "is not the atlas asked for (robot, medium or curves)"
            for kind, c in atlas.curves.items():
                bad = misfit(kind, c)
                if bad:
                    return bad
                again = atlas_curve(kind, c.gait(), robot, medium, solver, c.scales, c.optimizer)
                bad = next((f for f in _CURVE_NUMBERS if not np.allclose(getattr(again, f), getattr(c, f),
                                                                         rtol=1e-9, atol=1e-12)), None)
                if bad is not None or again.monotone != c.monotone:
                    return f"of which the {kind} curve's {bad or 'monotone'} differs when simulated again"
        except (InputError, TypeError, ValueError, KeyError, RuntimeError, AttributeError) as e:  # NotConvergedError too
            return f"unreadable as an atlas ({type(e).__name__})"
        return None
    return verify


def _optimize(kind, robot, medium, k_f, optimizer, solver, seed, progress):
    from ..design import OffsetFamily, maximize_turning, optimize_two_wave
    if kind == "offset":
        opt = maximize_turning(OffsetFamily.for_robot(robot, k=k_f), robot, medium=medium, seed=seed,
                               optimizer=optimizer, solver=solver, progress=progress)
        rec = {"function": "omegaturn.design.maximize_turning (OffsetFamily)", "seed": seed,
               "feasible": bool(opt.feasible), "message": opt.message,
               "objective_deg": float(np.degrees(opt.objective)) if opt.gait is not None else None}
        return opt.gait, rec
    res = optimize_two_wave(robot, k_f=k_f, k_o=1.0 if kind == "omega" else k_f, medium=medium, seed=seed,
                            optimizer=optimizer, solver=solver, progress=progress)
    rec = {"function": "omegaturn.design.optimize_two_wave (method direct)", "seed": seed,
           "k_f": k_f, "k_o": res.k_o, "feasible": bool(res.feasible), "message": res.message,
           "objective_deg": res.objective_deg if res.gait is not None else None,
           "time_s": res.time_s, "n_evaluations": res.n_evaluations}
    return res.gait, rec


def build_atlas(robot: Robot, medium: ForceLaw | None = None, *, k_f: float = 1.5, scales=None,
                kinds=KINDS, optimizer=None, solver: SolverSettings | None = None, seed: int = 0,
                cache=None, progress: Callable | None = None, warn: Callable | None = None) -> TurningAtlas:
    """The turning atlas of ``robot`` in ``medium`` (default Coulomb hard ground).

    Parameters
    ----------
    robot : Robot
    medium : ForceLaw, optional
    k_f : float
        Spatial frequency of the forward wave (and of the offset turn's wave).
    scales : array_like, optional
        Amplitude scales in [0, 1] (default 21 values from 0 to 1).
    kinds : tuple of {"omega", "geometric", "offset"}
    optimizer : OptimizeSettings, optional
        Budgets of the optimizer (default its defaults).
    solver : SolverSettings, optional
    seed : int
        Seed of the optimizer.
    cache : Cache or folder, optional
        Where finished atlases are kept (content-addressed; recomputed when the code changes).
    progress : callable ``(done, total, note)``, optional
    warn : callable, optional
        ``warn(line)`` about a cache entry that was there but unusable (recomputed; default
        :class:`omegaturn._jobs.CacheWarning`).

    Returns
    -------
    TurningAtlas
    """
    from .._jobs import as_cache
    from ..design import OptimizeSettings
    medium = Coulomb() if medium is None else medium
    solver = SolverSettings() if solver is None else solver
    optimizer = OptimizeSettings() if optimizer is None else optimizer
    k_f = check_real("k_f", k_f, 0.0, 10.0)
    scales = np.linspace(0.0, 1.0, 21) if scales is None else np.asarray(scales, dtype=float)
    if scales.ndim != 1 or len(scales) < 2 or scales.min() < 0 or scales.max() > 1 or np.any(np.diff(scales) <= 0):
        raise InputError("scales: expected at least two increasing amplitude scales in [0, 1]")
    for k in kinds:
        if k not in KINDS:
            raise InputError(f"kinds: {show(k)} is not one of {', '.join(KINDS)}")
    cache = as_cache(cache)
    job = {"robot": robot.to_dict(), "medium": medium.describe(), "k_f": k_f, "scales": scales.tolist(),
           "kinds": list(kinds), "optimizer": optimizer.to_dict(), "seed": int(seed),
           "solver": solver}  # every field: each can change a curve
    kind_name = "omegaturn.planning.atlas"
    if cache is not None:
        key = cache.key(kind_name, job)
        found, result = cache.reuse(kind_name, key, warn=warn,
                                    verify=_simulated_again(robot, medium, solver, job, optimizer))
        if found:
            return TurningAtlas.from_dict(result)
    curves = {}
    for i, kind in enumerate(kinds):
        if progress is not None:
            progress(i, len(kinds), f"optimizing the {kind} turn")
        gait, rec = _optimize(kind, robot, medium, k_f, optimizer, solver, seed, None)
        if gait is None:
            raise InputError(f"atlas: no feasible {kind} turn for this robot ({rec['message']})")
        curves[kind] = atlas_curve(kind, gait, robot, medium, solver, scales, rec)
    if progress is not None:
        progress(len(kinds), len(kinds), "done")
    atlas = TurningAtlas(robot=robot.to_dict(), medium=medium.describe(), knob=KNOB, curves=curves)
    if cache is not None:
        cache.store(kind_name, key, job, atlas.to_dict(), warn=warn)
    return atlas


def calibrate_atlas(atlas: TurningAtlas, *, seeds: int = 3, cycles: int = 3, cache=None, workers=None,
                    progress: Callable | None = None, warn: Callable | None = None) -> TurningAtlas:
    """The atlas with each curve's turning per cycle also measured in MuJoCo (flat ground, seeded
    trials; :func:`omegaturn.schedule.calibration.calibrate_turning_mujoco`) on its scales.

    Parameters
    ----------
    atlas : TurningAtlas
        The atlas (quasi-static).
    seeds, cycles : int
        Trials per scale and cycles per trial.
    cache : Cache or folder, optional
        Where finished trials are kept.
    workers : int or None
        Processes for the trials (default all cores).
    progress : callable ``(done, total, note)``, optional
        Told after each curve.
    warn : callable, optional
        ``warn(line)`` about a cache entry that was there but unusable (recomputed).

    Returns
    -------
    TurningAtlas
        The same curves with ``mujoco`` filled in.
    """
    from dataclasses import replace

    from ..io import robot_from_dict
    from ..media import get_medium
    from ..schedule.calibration import calibrate_turning_mujoco
    med = dict(atlas.medium)
    if med.get("medium") != "coulomb":
        raise InputError(f"atlas: MuJoCo's flat ground is hard ground; calibrate a Coulomb atlas, not "
                         f"{med.get('medium')!r}")
    medium = get_medium(med.pop("medium"))(**med)
    curves = {}
    for i, (kind, c) in enumerate(atlas.curves.items()):
        if progress is not None:
            progress(i, len(atlas.curves), f"MuJoCo trials of the {kind} turn")
        gait = c.gait()
        cal = calibrate_turning_mujoco(gait, robot_from_dict(atlas.robot, gait.n_joints), c.scales, seeds=seeds,
                                       cycles=cycles, medium=medium, cache=cache,
                                       workers=workers, warn=warn)
        curves[kind] = replace(c, mujoco=cal.to_dict())
    if progress is not None:
        progress(len(atlas.curves), len(atlas.curves), "done")
    return replace(atlas, curves=curves)
