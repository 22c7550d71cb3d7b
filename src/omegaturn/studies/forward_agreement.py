"""The forward serpenoid in MuJoCo against the quasi-static model on flat ground (needs ``omegaturn[sim]``).

:func:`forward_agreement` sweeps serpenoids (a grid of spatial frequency ``k`` and amplitude ``A``)
on flat hard ground (isotropic Coulomb friction in both models): per gait, seeded MuJoCo trials
(:func:`omegaturn.sim.run_trial`, start heading drawn from the seed, the default robot model and
:class:`~omegaturn.sim.SimSettings`) against :func:`omegaturn.schedule.simulate_schedule` of one
cycle (the planner's forward primitive). Both give, per cycle, the centre-of-mass displacement
(body lengths), its direction relative to the heading (deg, CCW positive; measured against the
heading half-way through the motion) and the rotation (deg). The agreement error of a gait is
``|v_mj - v_qs| / |v_qs|``, ``v`` the per-cycle displacement as a vector in the heading frame (the
MuJoCo vector averaged over the seeds): 0 is perfect, 1 is as wrong as standing still.
Also reported: the quasi-static prediction from the joint angles MuJoCo's servos reached in the
last cycle (servo tracking separated from everything else).

:func:`support_check` runs one gait in a MuJoCo session and records how the ground carries each
link (:class:`omegaturn.sim.support.GroundLoadProbe`), then gives the measured angles *and* the
measured load sharing to the quasi-static model: if that reproduces MuJoCo's motion, the
disagreement is the load sharing, not inertia or the contact geometry.

:func:`pick_forward_gait` is the selection rule used for MuJoCo execution (see its docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jobs import as_cache, run_jobs
from ..gaits import Serpenoid
from ..quasistatic import SolverSettings, simulate
from ..robot import Robot
from ..schedule import Schedule, Segment, simulate_schedule
from .mujoco_agreement import RecordedGait
from .results import StudyResult

from .. import sim as _sim  # noqa: F401,E402  (ImportError without the mujoco extra)

__all__ = ["GRID_K", "GRID_A_DEG", "forward_agreement", "pick_forward_gait", "support_check", "planar_motion",
           "RecordedSupportGait"]

#: Default grid: spatial frequencies (waves per body) and amplitudes (deg).
GRID_K = (0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
GRID_A_DEG = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0)


def planar_motion(com, heading, cycles: float, body_length_m: float) -> dict:
    """Per-cycle motion of a recorded run: displacement (BL), its direction relative to the
    heading half-way (deg), rotation (deg), and the displacement vector in that heading frame (BL).

    Parameters
    ----------
    com : ndarray, shape (K, 2)
        Centre of mass (m) over the run.
    heading : ndarray, shape (K,)
        Heading (rad, unwrapped) over the run.
    cycles : float
        Cycles the run lasted.
    body_length_m : float
        Body length (m).
    """
    d = np.asarray(com[-1], float) - np.asarray(com[0], float)
    mid = 0.5 * (float(heading[0]) + float(heading[-1]))
    c, s = math.cos(mid), math.sin(mid)
    v = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) / cycles / body_length_m
    return {"displacement_bl": float(np.hypot(*v)), "direction_deg": math.degrees(math.atan2(v[1], v[0])),
            "rotation_deg": math.degrees(float(heading[-1]) - float(heading[0])) / cycles, "vector_bl": v.tolist()}


def _quasistatic(gait, robot, solver=None, recorded=False):
    if recorded:  # a recorded gait may carry a support (not a planar schedule gait)
        res = simulate(gait, robot, solver=solver)
    else:
        res = simulate_schedule(Schedule((Segment(gait, 1),)), robot, None, solver)
    if not res.converged:  # no motion from balances that did not converge
        from ..quasistatic import NotConvergedError
        raise NotConvergedError(f"forward gait {gait!r}: {res.message}")
    out = planar_motion(res.com, res.heading, 1.0, robot.body_length_m)
    return out, res


def _serpenoid(robot, k, a_deg):
    return Serpenoid(robot.n_joints, k=float(k), A=min(math.radians(a_deg), float(robot.theta_max)))


def _trial_job(job):
    from ..sim import FlatGround, ModelParams, SimSettings, run_trial
    robot, k, a_deg, seed, cycles, period_s, model = job
    g = _serpenoid(robot, k, a_deg)
    sim = SimSettings(period_s=period_s, cycles=cycles)
    res = run_trial(g, robot, FlatGround(random_heading=True), model=ModelParams() if model is None else model,
                    sim=sim, seed=seed, expected_sign=0)
    if res.unstable:
        return {"seed": seed, "stable": False, "message": res.message}
    out = planar_motion(res.com, res.heading, cycles, robot.body_length_m)
    P = int(round(period_s * sim.control_rate_hz))
    rec = RecordedGait(n_joints=g.n_joints, samples=tuple(map(tuple, res.theta[-P - 1:-1])))
    qs_rec, _ = _quasistatic(rec, robot, SolverSettings(n_steps=P), True)
    return {"seed": seed, "stable": True, **out, "tracking_rms_deg": res.metrics()["tracking_rms_deg"],
            "qs_measured_angles": qs_rec}


def _row(robot, k, a_deg, trials):
    g = _serpenoid(robot, k, a_deg)
    qs, res = _quasistatic(g, robot)
    ok = [t for t in trials if t["stable"]]
    row = {"k": float(k), "A_deg": float(math.degrees(g.A)), "qs": qs, "self_collision": bool(np.min(res.clearance) < 0),
           "trials": trials, "stable_trials": len(ok)}
    if not ok:
        return row
    v = np.mean([t["vector_bl"] for t in ok], axis=0)
    vq = np.asarray(qs["vector_bl"])
    row["mujoco"] = {"displacement_bl": float(np.hypot(*v)), "direction_deg": math.degrees(math.atan2(v[1], v[0])),
                     "rotation_deg": float(np.mean([t["rotation_deg"] for t in ok])), "vector_bl": v.tolist(),
                     "displacement_spread_bl": float(np.std([t["displacement_bl"] for t in ok])),
                     "tracking_rms_deg": float(np.mean([t["tracking_rms_deg"] for t in ok]))}
    row["error"] = float(np.hypot(*(v - vq)) / max(np.hypot(*vq), 1e-12))
    row["ratio"] = float(np.dot(v, vq) / max(np.dot(vq, vq), 1e-24))  # MuJoCo's progress along the QS motion
    vr = np.mean([t["qs_measured_angles"]["vector_bl"] for t in ok], axis=0)
    row["qs_measured_angles"] = {"displacement_bl": float(np.hypot(*vr)),
                                 "direction_deg": math.degrees(math.atan2(vr[1], vr[0]))}
    return row


def forward_agreement(robot: Robot | None = None, *, ks=GRID_K, amplitudes_deg=GRID_A_DEG, seeds=(0, 1, 2),
                      cycles: int = 3, period_s: float = 10.0, model=None, workers: int | None = None,
                      cache=None, progress=None) -> StudyResult:
    """Forward serpenoids in MuJoCo vs the quasi-static model (see the module docstring).

    Parameters
    ----------
    robot : Robot or None
        The robot of both models (default ``Robot()``).
    ks, amplitudes_deg : sequence of float
        The grid: spatial frequencies and amplitudes (deg; clipped at the joint limit).
    seeds : sequence of int
        MuJoCo trials per gait (the seed draws the start heading).
    cycles : int
        Gait cycles per MuJoCo trial.
    period_s : float
        Gait period in MuJoCo (s).
    model : ModelParams or None
        MuJoCo model (default the documented robot).
    workers : int or None
        Processes (default all cores).
    cache : Cache, folder or None
        Keeps each trial (:func:`omegaturn._jobs.run_jobs`).
    progress : callable or None
        ``progress(done, total, note)``.

    Returns
    -------
    StudyResult
        ``rows``: one per gait (``qs``, ``mujoco``, ``error``, ``ratio``, ``qs_measured_angles``,
        ``trials``); ``data["pick"]``: :func:`pick_forward_gait` of the rows.
    """
    robot = Robot() if robot is None else robot
    grid = [(float(k), float(a)) for k in ks for a in amplitudes_deg]
    jobs = [(robot, k, a, int(s), int(cycles), float(period_s), model) for k, a in grid for s in seeds]
    out = run_jobs(_trial_job, jobs, workers=workers, progress=progress, cache=as_cache(cache),
                   kind="forward-agreement")
    n = len(seeds)
    rows = tuple(_row(robot, k, a, out[i * n:(i + 1) * n]) for i, (k, a) in enumerate(grid))
    return StudyResult(name="forward_agreement", rows=rows,
                       config={"ks": list(ks), "amplitudes_deg": list(amplitudes_deg), "seeds": list(seeds),
                               "cycles": cycles, "period_s": period_s, "robot": robot.to_dict(),
                               "model": None if model is None else model.to_dict()},
                       data={"pick": pick_forward_gait(rows)})


def pick_forward_gait(rows, *, max_error: float = 0.25, fast_fraction: float = 0.5) -> dict:
    """The forward gait for MuJoCo execution: the fastest gait (quasi-static speed) whose MuJoCo
    motion agrees with the quasi-static model, ``error <= max_error`` (the per-cycle displacement
    vector within a quarter of the predicted one's length by default), no self-collision and every
    MuJoCo trial stable. A plan is only as good as its prediction, so agreement comes first and speed
    second. The record also names the best-agreeing gait among the fast ones (quasi-static speed at
    least ``fast_fraction`` of the grid's fastest), agreeing or not.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`forward_agreement`.
    max_error : float
        Largest agreement error accepted.
    fast_fraction : float
        Share of the fastest quasi-static speed a gait must reach to count as fast.

    Returns
    -------
    dict
        ``agrees`` (bool: some gait is within ``max_error``), and when it is: ``k``, ``A_deg``,
        ``error``, ``ratio``, ``qs_bl_per_cycle``, ``mujoco_bl_per_cycle``; ``best_fast`` (the
        best-agreeing fast gait: ``k``, ``A_deg``, ``error``, ``ratio``) and ``rule`` (in words).
    """
    ok = [r for r in rows if "error" in r and not r.get("self_collision") and r["stable_trials"] == len(r["trials"])]
    rule = (f"the fastest (quasi-static) serpenoid with |v_mj - v_qs| / |v_qs| <= {max_error:g}, no self-collision, "
            "every MuJoCo trial stable")
    out = {"agrees": False, "rule": rule}
    if not ok:
        return out

    def brief(r):
        return {"k": r["k"], "A_deg": r["A_deg"], "error": r["error"], "ratio": r["ratio"],
                "qs_bl_per_cycle": r["qs"]["displacement_bl"], "mujoco_bl_per_cycle": r["mujoco"]["displacement_bl"]}
    vmax = max(r["qs"]["displacement_bl"] for r in ok)
    out["best_fast"] = brief(min((r for r in ok if r["qs"]["displacement_bl"] >= fast_fraction * vmax),
                                 key=lambda r: r["error"]))
    agree = [r for r in ok if r["error"] <= max_error]
    if agree:
        out.update(brief(max(agree, key=lambda r: r["qs"]["displacement_bl"])), agrees=True)
    return out


@dataclass(frozen=True)
class RecordedSupportGait(RecordedGait):
    """A :class:`~omegaturn.studies.mujoco_agreement.RecordedGait` that also carries each link's
    measured load fraction (periodic, linear interpolation, as the angles).

    Parameters
    ----------
    n_joints : int
        Number of joints ``N``.
    samples : tuple
        Joint angles at P equal phases, shape (P, N) (rad).
    support_samples : tuple
        Load fraction of each link at the same phases, shape (P, N+1).
    """

    support_samples: tuple = ()

    NAME = "recorded-support"

    def support(self, tau):
        sup = np.asarray(self.support_samples, dtype=float)
        _, P, k, w = self._locate(tau)
        return (1 - w) * sup[k] + w * sup[(k + 1) % P]


def support_check(gait, robot: Robot | None = None, *, cycles: int = 3, model=None, sim=None, seed: int = 0) -> dict:
    """One MuJoCo run of ``gait`` on flat ground with the ground's load on every link recorded, and
    the quasi-static model given (a) the nominal gait, (b) MuJoCo's joint angles, (c) MuJoCo's angles
    and load sharing (each of the last cycle).

    Parameters
    ----------
    gait : Gait
        The gait.
    robot : Robot or None
        Default ``Robot()``.
    cycles : int
        Cycles run.
    model : ModelParams or None
        MuJoCo model.
    sim : SimSettings or None
        Time scales (its ``cycles`` is replaced by ``cycles``).
    seed : int
        Scene seed.

    Returns
    -------
    dict
        ``mujoco``, ``qs_nominal``, ``qs_measured_angles``, ``qs_measured_angles_and_support``
        (:func:`planar_motion` records), ``friction_at_cone_fraction`` (share of ground contacts,
        last cycle, whose friction force is at least 0.95 of ``mu`` times the normal force: sliding
        as Coulomb says, not held by MuJoCo's soft friction), ``unloaded_link_fraction`` (share of link-instants with no
        ground contact, last cycle), ``load_cv`` (mean over instants of the std / mean of the link
        loads over weights), ``load_mean`` (mean load over weight) and ``no_contact_tick_fraction``.
    """
    from ..schedule.mujoco_run import MujocoScheduleSession
    from ..sim import SimSettings
    from ..sim.support import GroundLoadProbe
    robot = Robot() if robot is None else robot
    sim = (SimSettings() if sim is None else sim).with_(cycles=cycles)
    sched = Schedule((Segment(gait, cycles),))
    S = MujocoScheduleSession(sched, robot, None, model, sim, seed)
    probe = GroundLoadProbe(S.m, robot)
    yq = np.array([S.m.joint(f"yaw_{i}").qposadr[0] for i in range(1, robot.n_joints + 1)])
    P = int(round(sim.period_s * sim.control_rate_hz))
    theta, load, count, use = [], [], [], []
    for k in range(cycles * P):
        S.advance(sched, 2 * np.pi * (k + 1) / P)
        f, n, u = probe(S.d)
        if k >= (cycles - 1) * P:
            use.append(u)
        theta.append(S.d.qpos[yq].copy())
        load.append(f / probe.weights_n)
        count.append(n)
    run = S.result(0.0)
    th, ld, nc = np.array(theta[-P:]), np.array(load[-P:]), np.array(count[-P:])
    w = probe.weights_n  # each instant's loads scaled to carry the whole weight (vertical balance)
    rec = RecordedGait(n_joints=robot.n_joints, samples=tuple(map(tuple, th)))
    tot = ld @ w
    air = tot <= 0  # no ground contact at all at this tick (the body hops): uniform support there
    sup = np.where(air[:, None], 1.0, ld * w.sum() / np.where(air, 1.0, tot)[:, None])
    rec_s = RecordedSupportGait(n_joints=robot.n_joints, samples=tuple(map(tuple, th)),
                                support_samples=tuple(map(tuple, sup)))
    fine = SolverSettings(n_steps=P)
    return {"mujoco": planar_motion(run.com, run.heading, cycles, robot.body_length_m),
            "qs_nominal": _quasistatic(gait, robot)[0], "qs_measured_angles": _quasistatic(rec, robot, fine, True)[0],
            "qs_measured_angles_and_support": _quasistatic(rec_s, robot, fine, True)[0],
            "unloaded_link_fraction": float(np.mean(nc == 0)),
            "load_cv": float(np.mean(sup.std(axis=1) / sup.mean(axis=1))), "load_mean": float(ld.mean()),
            "no_contact_tick_fraction": float(np.mean(air)),
            "friction_at_cone_fraction": float(np.mean(np.concatenate(use) >= 0.95)) if use else float("nan"),
            "stable": bool(run.stable)}
