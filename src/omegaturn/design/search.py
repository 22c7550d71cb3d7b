"""The constrained multi-start engine: maximize |rotation per cycle| of a gait family.

:func:`maximize_turning` draws ``n_starts`` starts (a scrambled Sobol sequence, seeded) in the family's start box, shrinks
each towards its neutral point until the phase-sampled constraints hold, simulates them in one
batched call, screens the best ``n_screen`` of them by short local runs (``screen_iter`` SLSQP
iterations, which rank the basins far better than the starts' own values: a narrow basin of the
best optimum is often entered from a mediocre start) and refines the ends of the best ``n_local``
screens that ended at different optima by full local runs (:mod:`.local`, SLSQP with exact gradients and an exchange method), all
over processes through :func:`omegaturn._jobs.run_jobs`. The result is the best
verified-feasible point among all refined runs *and* all starts, so it is never worse than any
start; it records how many gaits were simulated, how many starts there were and which one won.

A force balance that did not converge makes its candidate a failure (never a number). A result
that violates a constraint is never reported as optimal (``feasible=False``, ``converged=False``
and the message says why).
"""

from __future__ import annotations

import dataclasses
import pickle
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .._jobs import run_jobs
from .._threads import one_blas_thread
from .._validate import InputError, check_int, deprecated_alias
from ..gaits.base import Gait
from ..media import Coulomb, ForceLaw
from ..quasistatic import SolverSettings
from ..robot import Robot
from . import lockstep
from .local import LocalJob, run_local
from .parameters import CallableFamily, GaitFamily
from .problem import Problem, Tally
from .settings import OptimizeSettings
from .sobol import scrambled_sobol

__all__ = ["TurningOptimum", "maximize_turning", "resolve_optimizer", "sobol_points", "distinct_optima",
           "confirmations"]

#: Two local runs' ends count as the same local optimum when their |rotation| differ by less (deg).
DISTINCT_TOL_DEG = 0.01


@dataclass(frozen=True)
class TurningOptimum:
    """Result of :func:`maximize_turning` (and of the height method).

    Parameters
    ----------
    x : ndarray, shape (D,)
        Best parameter vector (SI units), phases as searched (not wrapped); NaN when none.
    gait : Gait or None
        The best verified gait; None when none was feasible.
    objective : float
        Signed rotation per cycle of ``gait`` (rad), from the ``solver`` settings.
    converged : bool
        The local optimizer that produced ``x`` met its tolerance (False for a start that no local
        run beat, for a failed run, or when the result is infeasible).
    feasible : bool
        The verified margins meet the requirements.
    margins : dict
        :meth:`omegaturn.geometry.feasibility.GaitMargins.to_dict` of ``gait`` (degrees, metres).
    history : dict
        ``starts`` (every start: x, objective), ``runs`` (every local run: start, end, trace,
        status, its evaluations) and ``selected`` (which run or start gave the result).
    message : str
        One line on the outcome.
    n_evaluations : int
        Gaits simulated, all processes together.
    time_s : float
        Wall time (s).
    n_starts : int
        Feasible starts simulated.
    selected_start : int or None
        Index (into ``history["starts"]``) of the start whose run, or which itself, won.
    """

    x: np.ndarray
    gait: Gait | None
    objective: float
    converged: bool
    feasible: bool
    margins: dict
    history: dict
    message: str
    n_evaluations: int
    time_s: float
    n_starts: int = 0
    selected_start: int | None = None

    @property
    def objective_deg(self) -> float:
        return float(np.degrees(self.objective))


def failed(dim: int, message: str, *, history: dict, n_evaluations: int, t0: float,
           n_starts: int = 0) -> TurningOptimum:
    """A result with no gait (every failure path of the engines)."""
    return TurningOptimum(x=np.full(dim, np.nan), gait=None, objective=float("nan"), converged=False,
                          feasible=False, margins={}, history=history, message=message,
                          n_evaluations=n_evaluations, time_s=time.perf_counter() - t0,
                          n_starts=n_starts, selected_start=None)


def resolve_optimizer(optimizer, settings, where: str) -> OptimizeSettings:
    """``optimizer=`` with the deprecated ``settings=`` alias (an OptimizeSettings either way).

    Parameters
    ----------
    optimizer : OptimizeSettings or None
        The new keyword's value.
    settings : OptimizeSettings or None
        The deprecated keyword's value (warns).
    where : str
        The calling function, for the messages.

    Returns
    -------
    OptimizeSettings
        The settings (default ``OptimizeSettings()``).
    """
    return deprecated_alias(optimizer, settings, name="optimizer", cls=OptimizeSettings, where=where)

def _family(make_gait, bounds, sample_bounds, neutral) -> GaitFamily:
    if isinstance(make_gait, GaitFamily):
        if bounds is not None or sample_bounds is not None or neutral is not None:
            raise InputError("bounds: a GaitFamily carries its own bounds, sample bounds and neutral point")
        return make_gait
    if bounds is None:
        raise InputError("bounds: required with a plain make_gait callable")
    return CallableFamily(make_gait, bounds=bounds, sample_bounds=sample_bounds, neutral_point=neutral)


def _picklable(obj) -> bool:
    try:
        pickle.dumps(obj)
        return True
    except Exception:
        return False


def sobol_points(n: int, dim: int, seed: int) -> np.ndarray:
    """``n`` points (n, dim) of a scrambled Sobol sequence in the unit cube (seeded): starts spread
    more evenly than independent uniform draws, so that fewer of them leave a basin unvisited.

    Parameters
    ----------
    n : int
        Number of points (the sequence is drawn to the next power of two, then cut to ``n``).
    dim : int
        Dimension of the cube (the family's number of parameters).
    seed : int
        Seed of the scrambling: the same seed gives the same points.

    Returns
    -------
    ndarray, shape (n, dim)
        Points in [0, 1)^dim.
    """
    m = max(0, int(np.ceil(np.log2(max(n, 1)))))
    return scrambled_sobol(m, dim, seed)[:n]  # scipy.stats.qmc's points, without importing scipy.stats


def confirmations(runs, best_deg: float) -> int:
    """Local runs whose end lies within max(1 deg, 2 %) of ``best_deg`` (|rotation|): 2 or more
    means two independent runs found the optimum; 1 means only one did (the result is less sure).

    Parameters
    ----------
    runs : sequence of dict
        The local runs; each run's ``"objective_deg"`` is its end's rotation per cycle (deg), or
        None for a run with no feasible end (not counted).
    best_deg : float
        The best rotation per cycle found (deg); only its magnitude counts.

    Returns
    -------
    int
    """
    tol = max(1.0, 0.02 * abs(best_deg))
    return sum(1 for r in runs if r.get("objective_deg") is not None
               and abs(r["objective_deg"]) >= abs(best_deg) - tol)


def distinct_optima(runs, *, tol_deg: float = DISTINCT_TOL_DEG) -> int:
    """Distinct local optima among the local runs' ends: |objective| values more than ``tol_deg``
    apart (mirror images, which turn the other way by the same angle, count once).

    Parameters
    ----------
    runs : sequence of dict
        The local runs; each run's ``"objective_deg"`` is its end's rotation per cycle (deg), or
        None for a run with no feasible end (not counted).
    tol_deg : float
        Least difference of |rotation| (deg) between two distinct optima; default
        :data:`DISTINCT_TOL_DEG` (0.01 deg).

    Returns
    -------
    int
    """
    vals = sorted(abs(r["objective_deg"]) for r in runs if r.get("objective_deg") is not None)
    n, last = 0, -np.inf
    for v in vals:
        if v > last + tol_deg:
            n, last = n + 1, v
    return n


def _start_population(problem: Problem, x0s, seed: int) -> np.ndarray:
    fam, s = problem.family, problem.optimizer
    sb = fam.sample_box
    X = sb[:, 0] + (sb[:, 1] - sb[:, 0]) * sobol_points(s.n_starts, fam.dim, seed)
    if x0s is not None:
        x0s = np.atleast_2d(np.asarray(x0s, dtype=float))
        if x0s.shape[1] != fam.dim:
            raise InputError(f"x0s: expected starts of {fam.dim} parameters, got {x0s.shape[1]}")
        X = np.concatenate([np.clip(x0s, fam.box[:, 0], fam.box[:, 1]), X])
    return X


def _verified_starts(problem: Problem, X, rot, order):
    """Verified starts: the best n_local (shrunk further if the fine check fails) become local
    runs; the starts in order down to the first that passes unchanged are candidates (it dominates
    the rest, so the result is never worse than any start). Returns (candidates, jobs)."""
    final, jobs = [], []
    for i in order:
        x = X[i]
        passed = problem.verify(x)[0]
        if not passed:
            xv, okv = problem.shrink_to_feasible([x], verify=True)
            if not okv[0]:
                continue
            x = xv[0]
        final.append(("start", int(i), x, False, "start"))
        if len(jobs) < problem.optimizer.n_local:
            jobs.append((int(i), LocalJob(problem, tuple(map(float, x)), 1.0 if rot[i] >= 0 else -1.0)))
        if passed and len(jobs) >= problem.optimizer.n_local:
            break
    return final, jobs


def _workers(problem: Problem) -> int:
    w = problem.optimizer.workers
    return w if w > 1 and _picklable(problem) else 1


def _screen(problem: Problem, X, rot, order) -> list:
    """Screening runs: ``screen_iter`` SLSQP iterations from each of the best ``n_screen`` starts
    (by value), on a coarser problem (half the time steps and half the constraint phases), which
    rank the basins better than the starts' own values do. Records in start order."""
    s = problem.optimizer
    idx = [int(i) for i in order[: s.n_screen]]
    # half the time steps (ranks, not answers; a quarter misranks fast-turning gaits by 10 deg)
    # and half the constraint phases (128 in 32 windows: the refined run from the screen's end
    # restores the full grid and the exchange method; measured on 7 hard conditions x 3 seeds:
    # the same optima, 4 % less time)
    coarse = dataclasses.replace(
        problem, solver=dataclasses.replace(problem.solver, n_steps=max(16, problem.solver.n_steps // 2)),
        optimizer=dataclasses.replace(s, phase_samples=max(8, s.phase_samples // 2)))
    jobs = [LocalJob(coarse, tuple(map(float, X[i])), 1.0 if rot[i] >= 0 else -1.0,
                     max_iter=s.screen_iter, screen=True) for i in idx]
    recs = _run_locally(coarse, jobs, _workers(problem))
    for r, i in zip(recs, idx):
        r["start"] = i
    return recs


def _refine_jobs(problem: Problem, screens) -> list:
    """Full local runs from the ends of the ``n_local`` best screening runs (an end that fails the
    fine check is still the start, with its shrunk, verified twin as the fallback), skipping a
    screen that ended within :data:`DISTINCT_TOL_DEG` of one already taken (the same optimum,
    reached from two starts): ``[(start index, LocalJob)]``."""
    ranked = sorted((r for r in screens if r["screen_deg"] is not None), key=lambda r: -r["screen_deg"])
    jobs, taken = [], []
    for r in ranked:
        if any(abs(r["screen_deg"] - v) <= DISTINCT_TOL_DEG for v in taken):
            r["duplicate"] = True  # ended at an optimum already taken: refine the next basin instead
            continue
        x = np.asarray(r["x"], dtype=float)
        anchor = None
        if not problem.verify(x)[0]:  # start there anyway (the exchange method repairs it), with
            xv, okv = problem.shrink_to_feasible([x], verify=True)  # a verified fallback
            if not okv[0]:
                continue
            anchor = tuple(map(float, xv[0]))
        jobs.append((r["start"], LocalJob(problem, tuple(map(float, x)), r["sign"], anchor=anchor)))
        taken.append(r["screen_deg"])
        if len(jobs) >= problem.optimizer.n_local:
            break
    return jobs


def _run_locally(problem: Problem, jobs: list, workers: int, progress=None) -> list:
    """The records of local runs of ``problem``, in order, through the job runner: each worker's
    share in lockstep where :func:`.lockstep.available` (the same records, bit for bit), else one
    job per run. ``progress(done, total, note)`` counts runs."""
    if not lockstep.available(problem):
        return run_jobs(run_local, jobs, workers=workers, progress=progress)
    size = -(-len(jobs) // workers)
    note = (lambda d, n, x: progress(min(d * size, len(jobs)), len(jobs), x)) if progress else None
    parts = run_jobs(lockstep.run_lockstep, [jobs[b:b + size] for b in range(0, len(jobs), size)],
                     workers=workers, progress=note)
    return [r for part in parts for r in part]


def _local_runs(problem: Problem, jobs, progress, total: int, checkpoint) -> list:
    """The local runs (:func:`_run_locally`; serially when the family does not pickle)."""
    workers = _workers(problem)
    batch = workers if checkpoint else max(1, len(jobs))
    runs: list = []
    for b in range(0, len(jobs), batch):
        chunk = [job for _, job in jobs[b:b + batch]]
        done0 = len(runs)
        note = (lambda d, n, _: progress(1 + done0 + d, total, f"local run {done0 + d}/{len(jobs)}")
                ) if progress else None
        runs.extend(_run_locally(problem, chunk, workers, note))
        if checkpoint:
            checkpoint(runs[done0:], done0)
    for run, (i, _) in zip(runs, jobs):
        run["start"] = i
    return runs


def _select(problem: Problem, final, runs, tally: Tally):
    """Simulate every candidate once; index of the best converged one (runs win ties) and values."""
    rotf, convf = problem.rotation(problem.gaits([f[2] for f in final]), tally)
    best, best_val = None, -np.inf
    for k, (f, r, c) in enumerate(zip(final, rotf, convf)):
        if f[0] == "run":
            runs[f[1]]["objective_deg"] = float(np.degrees(r)) if c else None
        if c and abs(r) > best_val + 1e-12:
            best, best_val = k, abs(r)
    return best, rotf


def _checkpointer(problem: Problem, checkpoint, best_start, tally: Tally):
    """Adapter: after each batch of local runs, report the best verified gait so far."""
    if checkpoint is None:
        return None
    state = {"value": abs(best_start[1]) if best_start else -np.inf}
    if best_start:
        checkpoint(problem.family.gait(best_start[0]), float(best_start[1]), "best start")

    def after(new, first):  # one batch's runs, each simulated once whatever the worker count
        xs = [np.asarray(r["x"]) for r in new]
        rot, ok = problem.rotation(problem.gaits(xs), tally)
        for k, (x, r, c) in enumerate(zip(xs, rot, ok)):
            if c and abs(r) > state["value"] + 1e-12:
                state["value"] = abs(r)
                checkpoint(problem.family.gait(x), float(r), f"after local run {first + k + 1}")

    return after


def maximize_turning(make_gait, robot: Robot, *, bounds=None, x0s=None, medium: ForceLaw | None = None,
                     seed: int = 0, optimizer: OptimizeSettings | None = None,
                     solver: SolverSettings = SolverSettings(), neutral=None, sample_bounds=None,
                     progress: Callable | None = None, checkpoint: Callable | None = None,
                     settings: OptimizeSettings | None = None) -> TurningOptimum:
    """Maximize |rotation per cycle| of a gait family under the joint-limit and self-collision
    constraints at every phase (multi-start SLSQP; the direct method of ``optimize_two_wave``).

    Parameters
    ----------
    make_gait : GaitFamily or callable ``(D,) ndarray -> Gait``
        The family (:mod:`.parameters`: it carries its bounds and neutral point; the main path,
        runs in worker processes with ``optimizer.workers > 1``), or a plain callable with
        ``bounds`` (and ``sample_bounds``, ``neutral``) given here; a callable that does not
        pickle (a lambda) runs serially.
    robot : Robot
        Supplies ``theta_max`` and the link geometry of the constraints.
    bounds, sample_bounds : sequence of D pairs (lo, hi), only with a callable
        Box of the search and of the random starts (default ``bounds``).
    x0s : (S, D) array_like, optional
        Starts tried before the random ones (shrunk towards the neutral point if infeasible).
    medium : ForceLaw, optional
        Default isotropic Coulomb friction.
    seed : int
        Seed of the starts (the scrambling of the Sobol set, :func:`sobol_points`); same seed, same
        result, for any number of workers.
    optimizer : OptimizeSettings
        ``n_starts`` Sobol starts, the best ``n_screen`` screened, the ends of the best ``n_local``
        screens refined (without exact gradients: the best ``n_local`` starts; ``settings=`` is
        the deprecated alias).
    solver : SolverSettings
        Resolution of the quasi-static objective.
    neutral : (D,) array or callable ``x -> (D,)``, optional, only with a callable
        Feasible point(s) towards which infeasible starts are shrunk; None drops them.
    progress : callable ``(done, total, note)``, optional
        Called after the start population and after each local run.
    checkpoint : callable ``(gait, objective_rad, note)``, optional
        Called with each new best verified-feasible gait (the best start, then after local runs,
        in batches of ``workers``); costs one extra simulation per local run.
    settings : OptimizeSettings, optional
        Deprecated alias of ``optimizer``.

    Returns
    -------
    TurningOptimum
        The best verified point among the runs and the starts.

    Notes
    -----
    The whole search runs with one BLAS thread, so the answer does not depend on the machine's core
    count (:mod:`omegaturn._threads`).
    """
    optimizer = resolve_optimizer(optimizer, settings, "maximize_turning")  # warns at the caller's line
    with one_blas_thread():
        return _maximize(make_gait, robot, bounds=bounds, x0s=x0s, medium=medium, seed=seed, optimizer=optimizer,
                         solver=solver, neutral=neutral, sample_bounds=sample_bounds, progress=progress,
                         checkpoint=checkpoint, settings=None)


def _maximize(make_gait, robot, *, bounds, x0s, medium, seed, optimizer, solver, neutral, sample_bounds,
              progress, checkpoint, settings) -> TurningOptimum:
    t0 = time.perf_counter()
    optimizer = resolve_optimizer(optimizer, settings, "maximize_turning")
    family = _family(make_gait, bounds, sample_bounds, neutral)
    seed = check_int("seed", seed, 0, 2 ** 63 - 1)
    problem = Problem(family, robot, Coulomb() if medium is None else medium, solver, optimizer)
    tally, D = Tally(), family.dim
    X, ok = problem.shrink_to_feasible(_start_population(problem, x0s, seed))
    X = X[ok]
    total = optimizer.n_local + 1
    if len(X) == 0:
        return failed(D, "no feasible start was found: every start violates the joint limit or "
                      "self-collides even after shrinking", history={"starts": [], "runs": []},
                      n_evaluations=tally.n, t0=t0)
    rot, conv = problem.rotation(problem.gaits(X), tally)
    starts = [{"x": x.tolist(), "objective_deg": float(np.degrees(r)) if c else None}
              for x, r, c in zip(X, rot, conv)]
    if progress:
        progress(1, total, f"{len(X)} feasible starts simulated")
    good = np.flatnonzero(conv)
    if len(good) == 0:
        return failed(D, "the force balance did not converge at any start", n_starts=len(X),
                      history={"starts": starts, "runs": []}, n_evaluations=tally.n, t0=t0)
    order = good[np.argsort(-np.abs(rot[good]), kind="stable")]
    final, jobs = _verified_starts(problem, X, rot, order)
    best_start = next(((f[2], rot[f[1]]) for f in final if np.array_equal(f[2], X[f[1]])), None)
    after_runs = _checkpointer(problem, checkpoint, best_start, tally)  # the best start, before the screens
    screens = []
    if optimizer.n_screen > optimizer.n_local and (problem.use_exact_gradient or optimizer.screen_fd):
        screens = _screen(problem, X, rot, order)
        jobs = _refine_jobs(problem, screens) or jobs
        if progress:
            progress(1, total, f"{len(screens)} screening runs")
    runs = _local_runs(problem, jobs, progress, total, after_runs)
    for run in runs:
        run["start_deg"] = float(np.degrees(rot[run["start"]]))
    return _outcome(problem, starts, runs, final, tally, t0, _screen_records(screens))


def _screen_records(screens) -> list[dict]:
    """What the result records of each screening run."""
    return [{"start": r["start"], "screen_deg": r["screen_deg"], "iterations": r["iterations"],
             "n_evaluations": r["n_evaluations"]} for r in screens]


def _outcome(problem: Problem, starts, runs, final, tally: Tally, t0: float, screens=()) -> TurningOptimum:
    """The best verified candidate among the local runs' ends and the verified starts."""
    D, n_starts = problem.family.dim, len(starts)
    final = [("run", k, np.asarray(run["x"]), run["success"], run["message"])
             for k, run in enumerate(runs)] + final  # runs first: they win ties

    def n_evals():
        return tally.n + sum(r["n_evaluations"] for r in runs) + sum(r["n_evaluations"] for r in screens)

    if not final:
        return failed(D, "no candidate passed the fine feasibility check", n_starts=n_starts,
                      history={"starts": starts, "runs": runs}, n_evaluations=n_evals(), t0=t0)
    best, rotf = _select(problem, final, runs, tally)
    if best is None:
        return failed(D, "the force balance did not converge at any verified candidate", n_starts=n_starts,
                      history={"starts": starts, "runs": runs}, n_evaluations=n_evals(), t0=t0)
    kind, idx, x, success, msg = final[best]
    feasible, margins = problem.verify(x)
    start = runs[idx]["start"] if kind == "run" else idx
    if kind == "start":
        msg = "no local run improved on the best start; the start is returned"
    elif success:
        msg = f"converged: {msg}"
    else:
        msg = f"local run did not converge: {msg}"
    if not feasible:  # pragma: no cover - verify() passed above
        success, msg = False, "the result violates a constraint"
    return TurningOptimum(
        x=x, gait=problem.family.gait(x), objective=float(rotf[best]),
        converged=bool(success and kind == "run" and feasible), feasible=bool(feasible), margins=margins,
        history={"starts": starts, "runs": runs, "selected": {"kind": kind, "index": idx, "start": start},
                 "distinct_optima": distinct_optima(runs),
                 "confirmations": confirmations(runs, float(np.degrees(rotf[best]))), "screens": list(screens)},
        message=msg, n_evaluations=n_evals(), time_s=time.perf_counter() - t0, n_starts=n_starts,
        selected_start=start)
