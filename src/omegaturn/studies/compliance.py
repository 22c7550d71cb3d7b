"""The compliant omega turn in peg boards and on a rock pile (MuJoCo; needs ``omegaturn[sim]``).

Two experiments of the paper's Results ("Compliant Omega Turn", "Omega Turn on Complex Terrain"):

* **Peg boards** (hexagonal, spacings 0.2 to 0.6 BL): the omega turn open loop and compliant
  (eq. 6, :mod:`omegaturn.control`), ``trials`` seeded random start poses per spacing and mode
  (the same start poses for both modes), ``cycles`` cycles each: mean and sample standard deviation
  of the turning angle per cycle, stuck trials, and the ratio compliant / open loop per spacing.
* **Terrain**: the compliant omega turn and the open-loop offset, geometric and frequency turns on a
  rock pile (rocks ~0.3 BL) and on hard ground (flat, random headings), plus the open-loop omega
  turn on both. The frequency turn (``omegaturn.gaits.FrequencyTurn``, its example: k_h = 1.5,
  k_v = 1, 45 / 20 deg) drives the pitch joints with its vertical wave.

Returns a :class:`~omegaturn.studies.results.StudyResult` (no files, no plots); every trial's
metrics go through the package's job cache (:class:`omegaturn._jobs.Cache`, keyed by the trial's
full configuration and the code that simulates it), so a rerun only simulates what is new.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from .._jobs import as_cache, run_jobs
from ..control import AdmittanceSettings
from ..io import gait_from_dict
from .mujoco_agreement import AGREEMENT_GAITS
from .results import Claim, PaperRow, StudyResult, claim, paper_result

from .. import sim as _sim  # noqa: F401,E402  (ImportError without the mujoco extra, for reproduce)

__all__ = ["compliance_study", "SPACINGS_BL", "study_gaits"]

SPACINGS_BL = (0.2, 0.3, 0.4, 0.5, 0.6)

#: Seeded trials per gait on the rock pile and on hard ground (issue 15: 20).
ROCK_TRIALS = 20

#: (gait, mode) pairs of the terrain experiment (rock pile and hard ground).
TERRAIN_RUNS = (("omega", "compliant"), ("omega", "open-loop"), ("offset", "open-loop"),
                ("geometric", "open-loop"), ("frequency", "open-loop"))


#: The agreement gaits plus the frequency turn (the template's example), as gait-file dicts.
STUDY_GAITS = dict(AGREEMENT_GAITS, frequency={"template": "frequency", "joints": 8, "k_h": 1.5,
                                               "A_h_deg": 45.0, "k_v": 1.0, "A_v_deg": 20.0})


def study_gaits(robot=None) -> dict:
    """The gaits of the study (gait, robot): the omega turn of ``examples/omega_turn.json``, the
    reference offset and geometric turns of :mod:`.mujoco_agreement` and the frequency turn.

    With ``robot`` (a :class:`omegaturn.robot.Robot`, e.g. from ``--robot``) each gait is the same
    template with the robot's joint count, paired with that robot (its link geometry and joint
    limits); without it, the default 8-joint robot.

    Parameters
    ----------
    robot : Robot, optional
        The robot of every gait (None: the default 8-joint robot).
    """
    if robot is None:
        return {k: gait_from_dict(v) for k, v in STUDY_GAITS.items()}
    return {k: gait_from_dict(dict(v, joints=robot.n_joints), robot=robot) for k, v in STUDY_GAITS.items()}


#: The job kind of one trial in the cache.
TRIAL_KIND = "compliance-trial"


def _study_job(job):
    from ..sim import run_trial
    gname, gait, robot, env, control, settings, model, seed, baseline = job
    r = run_trial(gait, robot, env, model=model, sim=settings, control=control, seed=seed, baseline=baseline)
    m = r.metrics()
    dev = np.degrees(np.abs(r.amplitudes - r.nominal_amplitudes).max(axis=0)) if r.nominal_amplitudes is not None \
        else np.zeros(0)
    m["max_amplitude_deviation_deg"] = dev.tolist()
    return m


def _run(jobs, *, workers, progress, cache, warn=None, scheduler=None):
    """Metrics of every job, from the cache where present (digest-checked: a MuJoCo trial is too
    costly to re-simulate on reuse); the rest in parallel."""
    def tick(done, total, note):
        if progress:
            progress(done, total, note or "compliance study")
    return run_jobs(_study_job, jobs, workers=workers, progress=tick, cache=cache, kind=TRIAL_KIND, warn=warn,
                    scheduler=scheduler, prepare=prepare_trials)


def prepare_trials(jobs, workers):
    """Before the trial pool forks: pour every rock pile the trials still to run need, once, in
    parallel (:func:`omegaturn.sim.rockpile.prepare_piles`), so no worker pours one again."""
    from ..sim.rockpile import RockPile, prepare_piles
    prepare_piles([j[3].pile_request(j[2].body_length_m, j[7]) for j in jobs if isinstance(j[3], RockPile)],
                  workers=workers)


def _summary(metrics: list[dict]) -> dict:
    """Statistics of one configuration's trials: unstable trials (physics blew up) are left out of
    the means and counted (:func:`omegaturn.sim.trial_statistics`)."""
    from ..sim import trial_statistics
    stats = trial_statistics(metrics)
    used = [m for m in metrics if m.get("status", "ok") != "unstable"]
    dev = [m["max_amplitude_deviation_deg"] for m in used if m.get("max_amplitude_deviation_deg")]
    return {**stats,
            "per_trial_deg": [m["rotation_deg_per_cycle"] for m in used],
            "obstacle_contact_fraction": float(np.mean([m["obstacle_contact_fraction"] for m in used]))
            if used else None,
            "torque_saturation_fraction": float(np.mean([m["torque_saturation_fraction"] for m in used]))
            if used else None,
            "max_amplitude_deviation_deg": np.max(dev, axis=0).tolist() if dev else []}


MODEL = "MuJoCo physics engine (sim/), position servos, Coulomb contacts"


def servo_label(servo) -> str:
    """How a report row names the servo class of its trials (issue 15: the class in the row).

    Parameters
    ----------
    servo : omegaturn.sim.ServoParams
        The yaw servos of the trials.
    """
    from ..actuators import SERVO_CLASSES
    if servo.servo_class == "ax12-like":
        return (f"package default (AX-12A-like: kp {servo.kp_nm_per_rad:g} N m/rad, "
                f"{servo.torque_limit_nm:g} N m)")
    if servo.servo_class in SERVO_CLASSES:
        return SERVO_CLASSES[servo.servo_class].name
    return f"{servo.servo_class} (kp {servo.kp_nm_per_rad:g} N m/rad, {servo.torque_limit_nm:g} N m)"


def compliance_study(*, spacings_bl=SPACINGS_BL, trials: int = 10, cycles: int = 3, seed: int = 0,
                     workers: int | None = None, quick: bool = False, progress=None, cache=None,
                     rock_trials: int | None = None, control: AdmittanceSettings = AdmittanceSettings(),
                     settings=None, model=None, warn=None, cache_dir=None, scheduler=None,
                     robot=None) -> StudyResult:
    """Open-loop vs compliant omega turn in peg boards, and the turning gaits on a rock pile.

    Parameters
    ----------
    spacings_bl : peg spacings (body lengths, centre to centre).
    trials : seeded trials per spacing and mode (the same start poses for both modes).
    cycles : gait cycles per trial.
    seed : seeds the start poses and rocks (trial k of every configuration uses the k-th seed).
    workers : processes (default all cores).
    progress : ``progress(done, total, note)`` after each trial.
    quick : 3 spacings (0.2, 0.4, 0.6), 4 trials of 2 cycles, 4 rock-pile trials.
    cache : :class:`omegaturn._jobs.Cache` or folder: per-trial metrics (``cache_dir=`` is the old
        spelling).
    rock_trials : trials per gait on the rock pile and on hard ground (default :data:`ROCK_TRIALS`,
        4 in quick mode).
    control : the compliant controller's settings (``compliant`` is forced on for compliant runs).
    settings, model : :class:`omegaturn.sim.SimSettings` / :class:`omegaturn.sim.ModelParams`.
    warn : ``warn(line)``: told about each cache entry that was rejected and recomputed.
    scheduler : a Dask cluster (:mod:`omegaturn.cluster`) to run the jobs on (default: the local pool).
    cache_dir : str or pathlib.Path or None
        Deprecated spelling of ``cache`` (a folder).
    robot : Robot, optional
        The robot of every trial (see :func:`study_gaits`; default the 8-joint default robot);
        part of each trial's cache key.

    Returns
    -------
    StudyResult: ``paper_rows`` (``compliant/pegboard/gain``, ``rock_pile/omega``,
    ``hard_ground/omega``), ``claims``, ``config``; ``data``: ``pegboard`` (rows per spacing and
    mode), ``ratios`` (compliant / open loop per spacing), ``mean_ratio``, ``terrain`` (rows per
    gait, environment and mode), ``timings_s``.
    """
    from ..sim import ModelParams, SimSettings
    from .._validate import check_int, check_real
    trials = check_int("trials", trials, 1, 100000)
    cycles = check_int("cycles", cycles, 1, 10000)
    spacings_bl = tuple(check_real("spacing_bl", sp, 0.0, 10.0, lo_open=True) for sp in spacings_bl)
    if quick:
        spacings_bl, trials, cycles = (0.2, 0.4, 0.6), min(trials, 4), min(cycles, 2)
    rock_trials = (4 if quick else ROCK_TRIALS) if rock_trials is None \
        else check_int("rock_trials", rock_trials, 1, 100000)
    settings = SimSettings(cycles=cycles) if settings is None else settings.with_(cycles=cycles)
    model = ModelParams() if model is None else model
    compliant = control.with_(compliant=True)
    t0 = time.perf_counter()
    jobs, index = _trial_jobs(spacings_bl, trials, rock_trials, seed, settings, model, compliant, robot)
    metrics = _run(jobs, workers=workers, progress=progress, cache=as_cache(cache if cache is not None else cache_dir),
                   warn=warn, scheduler=scheduler)
    t_sim = time.perf_counter() - t0
    groups: dict[tuple, list] = {}
    for key, m in zip(index, metrics):
        groups.setdefault(key, []).append(m)
    peg_rows = [{"spacing_bl": float(sp), "mode": mode, **_summary(groups[("pegboard", float(sp), mode, "omega")])}
                for sp in spacings_bl for mode in ("open-loop", "compliant")]
    ratios = _ratios(peg_rows, spacings_bl)
    valid = [r["ratio_compliant_to_open_loop"] for r in ratios if r["ratio_compliant_to_open_loop"] is not None]
    mean_ratio = float(np.mean(valid)) if valid else None
    terr_rows = [{"gait": gname, "environment": env_name, "mode": mode, **_summary(groups[(env_name, None, mode, gname)])}
                 for env_name in ("rock_pile", "hard_ground") for gname, mode in TERRAIN_RUNS]
    config = {"spacings_bl": [float(s) for s in spacings_bl], "trials": trials, "rock_trials": rock_trials,
              "cycles": cycles, "seed": seed, "quick": quick, "controller": compliant.to_dict(),
              "sim": asdict(settings), "model": model.to_dict(), "gaits": dict(STUDY_GAITS),
              "robot": jobs[0][2].to_dict()}
    return StudyResult(name="compliance", rows=tuple(peg_rows + terr_rows),
                       paper_rows=tuple(_paper_rows(ratios, mean_ratio, terr_rows, model)),
                       claims=tuple(_claims(ratios, mean_ratio, terr_rows)), config=config,
                       data={"pegboard": peg_rows, "ratios": ratios, "mean_ratio": mean_ratio, "terrain": terr_rows,
                             "timings_s": {"simulation": t_sim, "trials": len(jobs)}})


def _trial_jobs(spacings_bl, trials, rock_trials, seed, settings, model, compliant, robot=None):
    """Every trial of the study as a job, and its group (experiment, spacing, mode, gait)."""
    from ..sim import OPEN_LOOP, FlatGround, PegBoard, RockPile, flat_baseline
    from ..sim import trial_seeds
    gaits = study_gaits(robot)
    omega, robot = gaits["omega"]
    baseline = flat_baseline(omega, robot, model=model, sim=settings, control=compliant) \
        if compliant.torque_reference == "baseline" else None
    seeds = trial_seeds(seed, max(trials, rock_trials))
    jobs, index = [], []
    for sp in spacings_bl:
        env = PegBoard(spacing_bl=float(sp))
        for mode, ctl in (("open-loop", OPEN_LOOP), ("compliant", compliant)):
            for k in range(trials):
                jobs.append(("omega", omega, robot, env, ctl, settings, model, seeds[k],
                             baseline if ctl.compliant else None))
                index.append(("pegboard", float(sp), mode, "omega"))
    for env_name, env in (("rock_pile", RockPile()), ("hard_ground", FlatGround(random_heading=True))):
        for gname, mode in TERRAIN_RUNS:
            g, r = gaits[gname]
            ctl = compliant if mode == "compliant" else OPEN_LOOP
            for k in range(rock_trials):
                jobs.append((gname, g, r, env, ctl, settings, model, seeds[k], baseline if ctl.compliant else None))
                index.append((env_name, None, mode, gname))
    return jobs, index


def _ratio(a, b):
    """a / b, or None where either is missing (no usable trial) or b is zero."""
    return None if a is None or b is None or b == 0 else a / b


def _ratios(peg_rows, spacings_bl) -> list[dict]:
    out = []
    for sp in spacings_bl:
        o = next(r for r in peg_rows if r["spacing_bl"] == float(sp) and r["mode"] == "open-loop")
        c = next(r for r in peg_rows if r["spacing_bl"] == float(sp) and r["mode"] == "compliant")
        out.append({"spacing_bl": float(sp),
                    "ratio_compliant_to_open_loop": _ratio(c["rotation_deg_per_cycle"], o["rotation_deg_per_cycle"]),
                    "std_ratio": _ratio(c["rotation_deg_per_cycle_std"], o["rotation_deg_per_cycle_std"]),
                    "open_loop_deg": o["rotation_deg_per_cycle"], "compliant_deg": c["rotation_deg_per_cycle"],
                    "open_loop_std_deg": o["rotation_deg_per_cycle_std"],
                    "compliant_std_deg": c["rotation_deg_per_cycle_std"],
                    "open_loop_stuck": o["stuck_trials"], "compliant_stuck": c["stuck_trials"]})
    return out


def _terrain(terr_rows, g, env, mode):
    return next(r for r in terr_rows if r["gait"] == g and r["environment"] == env and r["mode"] == mode)


def _claims(ratios, mean_ratio, terr_rows) -> list[Claim]:
    rock_c, hard_c = _terrain(terr_rows, "omega", "rock_pile", "compliant"), \
        _terrain(terr_rows, "omega", "hard_ground", "compliant")
    refs = [_terrain(terr_rows, g, "rock_pile", "open-loop") for g in ("offset", "geometric", "frequency")]
    # A configuration whose every trial was unstable has no number: its claims are "not tested".
    rock, hard = rock_c["rotation_deg_per_cycle"], hard_c["rotation_deg_per_cycle"]
    ref_rot = [r["rotation_deg_per_cycle"] for r in refs]
    beats = None if rock is None or None in ref_rot else all(abs(rock) > abs(x) for x in ref_rot)
    stds = [(r["compliant_std_deg"], r["open_loop_std_deg"]) for r in ratios]
    smaller = None if any(None in p for p in stds) else all(c < o for c, o in stds)
    return [
        Claim("compliant omega turn turns more than open loop at every peg spacing",
              all(r["ratio_compliant_to_open_loop"] is not None and r["ratio_compliant_to_open_loop"] > 1
                  for r in ratios),
              {str(r["spacing_bl"]): r["ratio_compliant_to_open_loop"] for r in ratios}),
        Claim("compliant omega turn has a smaller spread (std) than open loop at every spacing",
              smaller,
              {str(r["spacing_bl"]): [r["open_loop_std_deg"], r["compliant_std_deg"]] for r in ratios}),
        claim("about 30 % more turning with compliance (paper ratio 1.3; holds if the mean ratio is in 1.15-1.45)",
              None if mean_ratio is None else 1.15 <= mean_ratio <= 1.45, mean_ratio=mean_ratio),
        Claim("on the rock pile the compliant omega turn beats the offset, geometric and frequency turns",
              beats, {"omega": rock_c["rotation_deg_per_cycle"],
                           **{r["gait"]: r["rotation_deg_per_cycle"] for r in refs}}),
        claim("on the rock pile the omega turn keeps most of its hard-ground turning (paper 100.1 vs 108.0: 93 %)",
              None if rock is None or hard is None else abs(rock) >= 0.85 * abs(hard),
              rock_pile=rock_c["rotation_deg_per_cycle"], hard_ground=hard_c["rotation_deg_per_cycle"]),
    ]


def _paper_rows(ratios, mean_ratio, terr_rows, model) -> list[PaperRow]:
    row_model = f"{MODEL}; servo class: {servo_label(model.servo)}"
    from ..sim import RockPile
    rock_c = _terrain(terr_rows, "omega", "rock_pile", "compliant")
    hard_c = _terrain(terr_rows, "omega", "hard_ground", "compliant")
    comp = [r["compliant_deg"] for r in ratios]
    comp_mean = None if None in comp else float(np.mean(comp))
    return [
        paper_result("compliant/pegboard/gain", comp_mean, model=row_model,
                     details={"per_spacing": ratios, "note": "simulated_deg: compliant turning averaged over spacings"},
                     extra={"simulated_ratio": mean_ratio, "paper_ratio": 1.3}),
        paper_result("rock_pile/omega", rock_c["rotation_deg_per_cycle"], model=row_model,
                     details={"std_deg": rock_c["rotation_deg_per_cycle_std"], "trials": rock_c["trials"],
                              "stuck_trials": rock_c["stuck_trials"], "mode": "compliant",
                              "environment": RockPile().describe()},
                     extra={"simulated_std_deg": rock_c["rotation_deg_per_cycle_std"]}),
        paper_result("hard_ground/omega", hard_c["rotation_deg_per_cycle"], model=row_model,
                     details={"std_deg": hard_c["rotation_deg_per_cycle_std"], "trials": hard_c["trials"],
                              "mode": "compliant",
                              "open_loop_deg": _terrain(terr_rows, "omega", "hard_ground", "open-loop")[
                                  "rotation_deg_per_cycle"]},
                     extra={"simulated_std_deg": hard_c["rotation_deg_per_cycle_std"]}),
    ]
