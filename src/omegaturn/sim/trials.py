"""Many seeded trials of one configuration, run over processes, and their statistics.

Statistics (:func:`trial_statistics`) are taken over the trials whose physics held: an unstable
trial (:mod:`omegaturn.sim.stability`) publishes no turning number and is left out of the mean
and standard deviation, and counted. Trials that got stuck or turned the wrong way are physical
outcomes: they stay in the means and are counted separately (``n_stuck``, ``n_wrong_way``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._fsio import write_text
from .._jobs import run_jobs
from .._validate import check_int
from ..control import AdmittanceSettings
from ..gaits.base import Gait
from ..robot import Robot
from .environments import Environment, FlatGround
from .model import ModelParams
from .scene import OPEN_LOOP, SimSettings, resolve_sim
from .stability import STATUSES, UnstableSimulationError
from .trial import TrialResult, expected_turn_sign, flat_baseline, run_trial

__all__ = ["TrialSet", "trial_statistics", "trial_seeds", "run_trials"]


def trial_statistics(metrics) -> dict:
    """Mean and sample standard deviation (ddof = 1; 0 for one trial) of the turning angle per
    cycle over the trials that were not unstable, and the count of every status.

    Parameters
    ----------
    metrics : sequence of dict
        ``TrialResult.metrics()`` of each trial (keys ``rotation_deg_per_cycle`` and ``status``;
        a dict without ``status`` counts as "ok", or "stuck" if its ``stuck`` is true).

    Returns
    -------
    dict
        ``rotation_deg_per_cycle`` (None when no trial is usable), ``rotation_deg_per_cycle_std``,
        ``trials`` (all), ``n_used`` (in the means), ``n_ok``, ``n_unstable``, ``n_stuck``,
        ``n_wrong_way``, and ``stuck_trials`` (= ``n_stuck``, the older name).
    """
    status = [m.get("status", "stuck" if m.get("stuck") else "ok") for m in metrics]
    rot = np.array([m["rotation_deg_per_cycle"] for m, s in zip(metrics, status) if s != "unstable"], dtype=float)
    counts = {f"n_{s}": sum(x == s for x in status) for s in STATUSES}
    return {"rotation_deg_per_cycle": float(rot.mean()) if len(rot) else None,
            "rotation_deg_per_cycle_std": float(rot.std(ddof=1)) if len(rot) > 1 else (0.0 if len(rot) else None),
            "trials": len(status), "n_used": len(rot), **counts, "stuck_trials": counts["n_stuck"]}


@dataclass
class TrialSet:
    """Seeded trials of one configuration: mean and standard deviation of the turning angle over
    the trials whose physics held (see the module docstring).

    Parameters
    ----------
    trials : list of TrialResult
        Every trial, in seed order.
    seed : int
        The seed the per-trial seeds were drawn from (:func:`trial_seeds`).
    """

    trials: list[TrialResult]
    seed: int

    @property
    def usable(self) -> list[TrialResult]:
        """The trials in the statistics (every one but the unstable ones)."""
        return [r for r in self.trials if not r.unstable]

    @property
    def rotations_deg(self) -> np.ndarray:
        """Turning angle per cycle (deg) of the usable trials."""
        return np.array([r.rotation_deg_per_cycle for r in self.usable], dtype=float)

    def _stats(self) -> dict:
        return trial_statistics([r.metrics() for r in self.trials])

    def _checked(self, value):
        if value is None:
            raise UnstableSimulationError(f"all {len(self.trials)} trial(s) were unstable: "
                                          f"{self.trials[0].message}")
        return value

    @property
    def mean_deg(self) -> float:
        """Mean turning angle per cycle (deg) of the usable trials; raises if there is none."""
        r = self.rotations_deg
        return self._checked(float(r.mean()) if len(r) else None)

    @property
    def std_deg(self) -> float:
        """Sample standard deviation over the usable trials (ddof = 1; 0 for one trial)."""
        r = self.rotations_deg
        return self._checked(float(r.std(ddof=1)) if len(r) > 1 else (0.0 if len(r) else None))

    def count(self, status: str) -> int:
        """Number of trials with ``status`` (one of :data:`omegaturn.sim.stability.STATUSES`).

        Parameters
        ----------
        status : str
            One of :data:`omegaturn.sim.stability.STATUSES`.
        """
        return sum(r.status == status for r in self.trials)

    @property
    def n_unstable(self) -> int:
        return self.count("unstable")

    @property
    def n_wrong_way(self) -> int:
        return self.count("wrong_way")

    @property
    def stuck_trials(self) -> int:
        """Trials with status "stuck"."""
        return self.count("stuck")

    def to_dict(self) -> dict:
        first = self.trials[0]
        per_trial = [r.metrics() for r in self.trials]
        return {
            **trial_statistics(per_trial),
            "mode": first.mode,
            "seed": int(self.seed),
            "environment": first.environment.describe(),
            "gait": first.gait.to_file_dict(),
            "controller": first.control.to_dict(),
            "sim": asdict(first.settings),
            "model": first.model.to_dict(),
            "per_trial": per_trial,
        }

    def save_json(self, path) -> Path:
        """Write :meth:`to_dict` as JSON, atomically.

        Parameters
        ----------
        path : str or pathlib.Path
            Output file.
        """
        return write_text(path, json.dumps(self.to_dict(), indent=1))


def trial_seeds(seed: int, trials: int) -> list[int]:
    """Independent per-trial seeds from one seed (the same whatever the number of workers).

    Parameters
    ----------
    seed : int
        The one seed.
    trials : int
        Number of seeds.
    """
    from .._validate import check_int
    seed = check_int("seed", seed, 0, 2 ** 63 - 1)
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(trials)]


@dataclass(frozen=True)
class TrialJob:
    """Everything one trial needs (picklable), for :func:`omegaturn._jobs.run_jobs`.

    Parameters
    ----------
    gait : Gait
        The gait.
    robot : Robot
        The robot.
    environment : Environment
        The environment's parameters.
    model : ModelParams
        The MuJoCo model's physical parameters.
    sim : SimSettings
        Time scales and thresholds.
    control : AdmittanceSettings
        The controller's settings.
    seed : int
        The trial's seed.
    baseline : numpy.ndarray or None
        Expected torques, shape (P, N) (N m), for ``torque_reference='baseline'``.
    expected_sign : int or None
        The direction the gait should turn (-1, 0, +1); None: :func:`expected_turn_sign`.
    """

    gait: Gait
    robot: Robot
    environment: Environment
    model: ModelParams
    sim: SimSettings
    control: AdmittanceSettings
    seed: int
    baseline: object = None
    expected_sign: int | None = None


def run_trial_job(job: TrialJob) -> TrialResult:
    """:func:`run_trial` of one :class:`TrialJob` (module level, for process pools).

    Parameters
    ----------
    job : TrialJob
        The trial to run.
    """
    return run_trial(job.gait, job.robot, job.environment, model=job.model, sim=job.sim, control=job.control,
                     seed=job.seed, baseline=job.baseline, expected_sign=job.expected_sign)


def run_trials(gait: Gait, robot: Robot | None = None, environment: Environment = FlatGround(), *,
               trials: int = 10, seed: int = 0, model: ModelParams = ModelParams(),
               sim: SimSettings | None = None, control: AdmittanceSettings = OPEN_LOOP,
               workers: int | None = None, progress=None, baseline=None, expected_sign: int | None = None,
               settings=None) -> TrialSet:
    """``trials`` seeded trials (seeds from :func:`trial_seeds`) over ``workers`` processes.

    ``progress(done, total, note)`` is called after each finished trial (or pass None / False for
    none); ``settings=`` is the deprecated alias of ``sim=``. See :func:`run_trial` for the rest.

    Parameters
    ----------
    gait : Gait
        The gait.
    robot : Robot or None
        The robot; None is ``Robot(n_joints=gait.n_joints)``.
    environment : Environment
        The environment's parameters.
    trials : int
        Number of trials (1..100000).
    seed : int
        Seed of the per-trial seeds.
    model : ModelParams
        The MuJoCo model's physical parameters.
    sim : SimSettings or None
        Time scales and thresholds; None: the defaults.
    control : AdmittanceSettings
        ``OPEN_LOOP`` (default) or compliant settings.
    workers : int or None
        Number of worker processes; None: the job runner's default.
    progress : callable or None
        ``progress(done, total, note)``, or None / False.
    baseline : numpy.ndarray or None
        Expected torques, shape (P, N) (N m); computed once by :func:`flat_baseline` when needed.
    expected_sign : int or None
        The direction the gait should turn; None: computed once by :func:`expected_turn_sign`.
    settings : SimSettings or None
        Deprecated alias of ``sim``.
    """
    sim = resolve_sim(sim, settings)
    robot = Robot(n_joints=gait.n_joints) if robot is None else robot
    trials = check_int("trials", trials, 1, 100000)
    if control.compliant and control.torque_reference == "baseline" and baseline is None:
        baseline = flat_baseline(gait, robot, model=model, sim=sim, control=control)
    if expected_sign is None:  # once here, not in every worker
        expected_sign = expected_turn_sign(gait, robot, control=control, stuck_deg=sim.stuck_deg)
    jobs = [TrialJob(gait, robot, environment, model, sim, control, s, baseline, expected_sign)
            for s in trial_seeds(seed, trials)]
    results = run_jobs(run_trial_job, jobs, workers=workers, progress=progress if callable(progress) else None)
    return TrialSet(trials=results, seed=int(seed))
