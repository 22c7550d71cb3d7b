"""Calibrating a turning gait's turning per cycle on the simulator the schedule runs on (MuJoCo).

The quasi-static model and MuJoCo agree on the full omega turn to about 1 % but not at a reduced
amplitude: on flat ground (10 s period) MuJoCo turns 7 % less at scale 0.9, 11 % at 0.8, 15 % at
0.6 and 20 % at 0.4 for ``TwoWave.example()`` (up to 35 % at small scales for an optimized omega
turn). Measured causes and non-causes: the servos reach the commanded amplitude (achieved/commanded
1.000 +- 0.002 at every scale; the tracking error is a constant 0.75 deg RMS, so relatively larger
at small amplitude); a stiffer contact or a finer time step barely changes the ratio (0.857 to
0.874 at scale 0.6 for solref 0.01-0.02 s and 5-10 ms steps) but a slower gait does (0.915 at a 20 s
period): MuJoCo's regularized friction is not rate independent, and the net turning of a cycle is a
small difference of large back-and-forth rotations, the more so the smaller the amplitude. A turn
planned on the quasi-static model therefore falls short in MuJoCo by a few degrees per
reduced-amplitude cycle.

:func:`calibrate_turning_mujoco` measures, for each amplitude scale, MuJoCo's mean turning per
cycle over seeded flat-ground trials (the seed draws the start heading, which changes MuJoCo's
contact sequence: per-cycle turning varies by about +-1.5 deg between cycles and seeds) and divides
it by the quasi-static turning per cycle. :meth:`TurnCalibration.predict` then predicts MuJoCo's
heading change of a whole schedule from its quasi-static simulation: each cycle's quasi-static
heading change times the ratio at that cycle's amplitude (cycles of other gaits count as they are).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import InputError, check_int
from ..gaits.base import Gait
from ..robot import Robot

__all__ = ["TurnCalibration", "calibrate_turning_mujoco"]

#: Below this quasi-static turning per cycle (rad) a ratio is not measured (noise over signal);
#: the ratio of the nearest measured scale is used instead.
MIN_TURN_RAD = math.radians(2.0)


@dataclass(frozen=True)
class TurnCalibration:
    """MuJoCo's turning per cycle over the quasi-static model's, against the amplitude scale.

    Parameters
    ----------
    scales : tuple of float, shape (S,)
        Amplitude scales in [0, 1], increasing.
    ratio : tuple of float, shape (S,)
        MuJoCo / quasi-static turning per cycle at each scale (filled from the nearest measured
        scale where the quasi-static turning is under 2 deg per cycle).
    mujoco_deg_per_cycle : tuple of float, shape (S,)
        MuJoCo's mean turning per cycle (deg) over all cycles and seeds.
    spread_deg_per_cycle : tuple of float, shape (S,)
        Standard deviation of the single cycles' turning (deg).
    qs_deg_per_cycle : tuple of float, shape (S,)
        The quasi-static turning per cycle (deg).
    trials : dict
        How it was measured (seeds, cycles, environment, simulation settings).
    """

    scales: tuple
    ratio: tuple
    mujoco_deg_per_cycle: tuple
    spread_deg_per_cycle: tuple
    qs_deg_per_cycle: tuple
    trials: dict

    def __post_init__(self):
        s = np.asarray(self.scales, dtype=float)
        r = np.asarray(self.ratio, dtype=float)
        if s.ndim != 1 or len(s) < 2 or s.shape != r.shape or np.any(np.diff(s) <= 0) or not np.all(np.isfinite(r)):
            raise InputError("calibration: expected at least two increasing scales with one finite ratio each")
        if np.any(r <= 0) or np.any(r > 10):
            raise InputError("calibration.ratio: expected ratios in (0, 10]")

    def ratio_at(self, scale) -> np.ndarray:
        """Ratio at amplitude ``|scale|`` (linear interpolation; mirror images share it).

        Parameters
        ----------
        scale : array_like
            Amplitude scales (a negative one is the mirror image).
        """
        return np.interp(np.abs(np.asarray(scale, dtype=float)), self.scales, self.ratio)

    def predict(self, result, gait: Gait) -> np.ndarray:
        """MuJoCo's predicted heading (rad, shape (K+1,), from 0) along a quasi-static schedule result:
        each whole cycle's quasi-static heading change times the ratio at the scale of the segment
        it belongs to, where that segment runs ``gait`` (other gaits' cycles count as they are).

        Parameters
        ----------
        result : ScheduleResult
            The quasi-static simulation of the schedule.
        gait : Gait
            The calibrated gait.
        """
        sched, n = result.schedule, result.steps_per_cycle
        dh = np.diff(result.heading)
        seg = sched.segment_index(0.5 * (result.s[1:] + result.s[:-1]))
        w = np.ones(len(dh))
        cyc = np.minimum(np.arange(len(dh)) // n, int(round(sched.total_cycles)) - 1)
        owner = seg[np.minimum(cyc * n + n // 2, len(dh) - 1)]  # the segment in the middle of the cycle
        for i, s in enumerate(sched.segments):
            if s.gait == gait:
                w[owner == i] = float(self.ratio_at(s.scale))
        return np.concatenate([[0.0], np.cumsum(w * dh)])

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d) -> "TurnCalibration":
        try:
            return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})
        except TypeError as e:
            raise InputError(f"calibration: malformed ({e})") from None


def _trial(job) -> dict:
    """One seeded flat-ground MuJoCo run of ``cycles`` cycles at one scale: per-cycle turning (rad)."""
    from ..io import gait_from_dict, robot_from_dict
    from ..sim import FlatGround
    from .mujoco_run import run_schedule_mujoco
    from .segments import Schedule, Segment
    gait = gait_from_dict(job["gait"])[0]
    robot = robot_from_dict(job["robot"], gait.n_joints)
    sched = Schedule((Segment(gait, job["cycles"], scale=job["scale"]),))
    run = run_schedule_mujoco(sched, robot, FlatGround(random_heading=True), seed=job["seed"])
    if not run.stable:
        return {"stable": False, "message": run.message, "per_cycle_rad": []}
    k = np.searchsorted(run.t, job["period_s"] * np.arange(job["cycles"] + 1) - 1e-9)
    return {"stable": True, "message": "ok", "per_cycle_rad": np.diff(run.heading[k]).tolist()}


def calibrate_turning_mujoco(gait: Gait, robot: Robot, scales, *, seeds: int = 3, cycles: int = 3,
                             medium=None, solver=None, cache=None, workers: int | None = None,
                             progress=None, warn=None) -> TurnCalibration:
    """Measure MuJoCo's turning per cycle of ``gait`` at each amplitude scale (flat ground, default
    scene and 10 s period) over ``seeds`` seeded trials of ``cycles`` cycles each, against the
    quasi-static model.

    Parameters
    ----------
    gait : Gait
        The turning gait at full amplitude.
    robot : Robot
        The robot.
    scales : array_like, shape (S,)
        Amplitude scales in [0, 1], increasing.
    seeds : int
        Trials per scale (seeds 0..seeds-1; each draws a random start heading), 1..100.
    cycles : int
        Cycles per trial, from rest, 1..100.
    medium, solver : ForceLaw or None, SolverSettings or None
        Of the quasi-static reference (default Coulomb, ``SolverSettings()``).
    cache : Cache or folder, optional
        Where finished trials are kept (:func:`omegaturn._jobs.run_jobs`).
    warn : callable, optional
        ``warn(line)`` about a cache entry that was there but unusable (recomputed).
    workers : int or None
        Processes for the trials (default all cores).
    progress : callable ``(done, total, note)``, optional
        Told after each trial.

    Returns
    -------
    TurnCalibration
    """
    from .._jobs import run_jobs
    from ..sim import SimSettings
    from .segments import Schedule, Segment
    from .simulation import simulate_schedule
    seeds, cycles = check_int("seeds", seeds, 1, 100), check_int("cycles", cycles, 1, 100)
    scales = np.asarray(scales, dtype=float)
    if scales.ndim != 1 or len(scales) < 2 or scales.min() < 0 or scales.max() > 1 or np.any(np.diff(scales) <= 0):
        raise InputError("scales: expected at least two increasing amplitude scales in [0, 1]")
    sim = SimSettings()
    base = {"gait": gait.to_file_dict(), "robot": robot.to_dict(), "cycles": cycles, "period_s": sim.period_s}
    jobs = [dict(base, scale=float(a), seed=s) for a in scales for s in range(seeds)]
    out = run_jobs(_trial, jobs, workers=workers, cache=cache, progress=progress, warn=warn)
    bad = [(j["scale"], j["seed"], o["message"]) for j, o in zip(jobs, out) if not o["stable"]]
    if bad:  # the physics, not the input: exit 3 as any answer that could not be computed
        from ..sim.stability import UnstableSimulationError
        raise UnstableSimulationError(f"calibration: MuJoCo unstable at scale {bad[0][0]:g}, seed {bad[0][1]} "
                                      f"({bad[0][2]})")
    per = np.array([o["per_cycle_rad"] for o in out]).reshape(len(scales), seeds * cycles)
    qs = np.array([simulate_schedule(Schedule((Segment(gait, 1, scale=float(a)),)), robot, medium, solver)
                   .heading_change_rad for a in scales])
    mj = per.mean(1)
    ok = np.abs(qs) >= MIN_TURN_RAD
    if not ok.any():
        raise InputError(f"calibration: the gait turns under {math.degrees(MIN_TURN_RAD):g} deg per cycle "
                         "at every scale; nothing to calibrate")
    ratio = np.where(ok, mj / np.where(ok, qs, 1.0), np.nan)
    idx = np.flatnonzero(ok)
    fill = idx[np.argmin(np.abs(np.arange(len(scales))[:, None] - idx[None, :]), axis=1)]
    ratio = np.where(ok, ratio, ratio[fill])
    return TurnCalibration(scales=tuple(scales.tolist()), ratio=tuple(ratio.tolist()),
                           mujoco_deg_per_cycle=tuple(np.degrees(mj).tolist()),
                           spread_deg_per_cycle=tuple(np.degrees(per.std(1)).tolist()),
                           qs_deg_per_cycle=tuple(np.degrees(qs).tolist()),
                           trials={"simulator": "MuJoCo (omegaturn.sim defaults)", "environment": "flat",
                                   "random_start_heading": True, "seeds": seeds, "cycles": cycles,
                                   "period_s": sim.period_s, "timestep_s": sim.timestep_s,
                                   "control_rate_hz": sim.control_rate_hz})
