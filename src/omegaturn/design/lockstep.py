"""Local runs in lockstep: many SLSQP solves advanced together, their points evaluated in batches.

A search screens its best starts by short SLSQP runs (:func:`.search._screen`), each a few hundred
evaluated points on a small problem, where the time goes to the Python around each point's
compiled kernels rather than to the kernels, and then refines the best few by full runs
(:func:`.search._local_runs`: SLSQP, the fine check, the violated phases added, again). Every
run, screen or full, is the one generator :func:`.local.local_run`; here its SLSQP solves are
:func:`solve_steps`, which follows :func:`scipy.optimize.minimize`'s SLSQP loop step by step
(scipy's own reverse-communication kernel, ``scipy.optimize._slsqplib.slsqp``, scipy >= 1.16) and
yields each point it needs. The driver evaluates the points all runs need at once
(:meth:`.Problem.rotations_and_gradients_later`,
:meth:`.Problem.constraints_and_jacobians_later`, :func:`~omegaturn.quasistatic.gradient.cycle_gradients`,
:func:`~omegaturn.quasistatic.gradient.implicit_gradients`: one call for the batch, each gait on
its own) and hands them back. Each run sees exactly the
numbers it would see alone, so its record is the same bit for bit as :func:`.local.run_local`'s
(``tests/test_design_lockstep.py`` compares them). Measured (2026-12-24, alternating with the
tree before, CPU seconds): the 4 full runs of an N = 8 hard-ground search took 0.189 -> 0.179 s
at best, the 6 of a granular study search 2.09, 1.84, 1.75, 1.69 -> 1.75, 1.67, 1.56, 1.54 s;
the 48 screens 1.32 -> 0.82 s when they were put in lockstep.

The implicit-function gradients are batched: the exact one of isotropic Coulomb friction on the
links, and the implicit one of every other law on the body's elements (granular RFT, viscous,
anisotropic Coulomb: their balances solved for the batch in one call too). :func:`available` says
whether a problem can run here; the search falls back to one run at a time otherwise (runs
with differences of the simulator, or a scipy without the reverse-communication kernel). The
kernel is scipy's private interface, so once per process :func:`_kernel_agrees` drives it through
a small constrained problem beside ``scipy.optimize.minimize`` and uses it only if both take
exactly the same steps.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from .._threads import one_blas_thread
from .derivatives import constraint_jacobians
from .local import Evaluations, local_run
from .problem import FAR_CLEARANCE, Failure, Problem

try:  # scipy >= 1.16: SLSQP as a C kernel driven by a Python loop (reverse communication)
    from scipy.optimize._slsqplib import slsqp as _slsqp_kernel
except ImportError:  # pragma: no cover - older scipy: the screens run one at a time
    _slsqp_kernel = None

__all__ = ["available", "run_lockstep"]

#: What a run waits for at a point: its value (objective and constraints) or also its gradients.
VALUE, GRADIENT = "value", "gradient"

#: scipy's messages for SLSQP's exit modes (scipy.optimize._slsqp_py), for the records.
EXIT_MODES = {-1: "Gradient evaluation required (g & a)", 0: "Optimization terminated successfully",
              1: "Function evaluation required (f & c)", 2: "More equality constraints than independent variables",
              3: "More than 3*n iterations in LSQ subproblem", 4: "Inequality constraints incompatible",
              5: "Singular matrix E in LSQ subproblem", 6: "Singular matrix C in LSQ subproblem",
              7: "Rank-deficient equality constraint subproblem HFTI",
              8: "Positive directional derivative for linesearch", 9: "Iteration limit reached"}


def available(problem: Problem) -> bool:
    """Whether screening runs of ``problem`` can run in lockstep: scipy's reverse-communication
    SLSQP kernel is there and the problem takes an implicit-function gradient (the exact one of
    isotropic Coulomb friction, or the implicit one of any other law on the body's elements).

    Parameters
    ----------
    problem : Problem
        The (screening) problem.
    """
    return problem.gradient_path in ("exact", "implicit") and _kernel_agrees()


class _Quadratic:
    """A small problem in :class:`.local.Evaluations`' form (for :func:`_kernel_agrees`): maximize
    ``-(x - a)^2`` over a box, under one linear and one quadratic inequality, from outside the
    optimum (a few iterations, line searches and an active constraint)."""

    def __init__(self):
        self.problem = self
        self.bounds = np.array([[-2.0, 2.0], [-2.0, 2.0], [-1.0, 3.0]])
        self.optimizer = self
        self.ftol = 1e-10

    def point(self, x):
        x = np.asarray(x, dtype=float)
        a = np.array([1.5, -0.7, 2.5])
        return -float(((x - a) ** 2).sum()), np.array([1.0 - x[0] - x[2], 4.0 - (x ** 2).sum()])

    def stencil(self, x):
        x = np.asarray(x, dtype=float)
        a = np.array([1.5, -0.7, 2.5])
        return -2.0 * (x - a), np.array([[-1.0, 0.0, -1.0], -2.0 * x])


@functools.lru_cache(maxsize=1)
def _kernel_agrees() -> bool:
    """Whether scipy's reverse-communication SLSQP kernel is there and :func:`solve_steps` driving it
    takes, on :class:`_Quadratic`, exactly the steps ``scipy.optimize.minimize`` takes (checked
    once per process: a scipy whose private kernel changed gets the runs one at a time)."""
    if _slsqp_kernel is None:
        return False
    from scipy.optimize import minimize
    q, x0 = _Quadratic(), np.array([-1.0, 1.0, 0.0])
    trace, gen = [], None
    try:
        gen = solve_steps(q, x0, 30, trace)
        while True:
            next(gen)
    except StopIteration as stop:
        mode, nit, _ = stop.value
    except Exception:  # noqa: BLE001 - any change of the private kernel's interface: not usable
        return False
    ref_trace = []
    ref = minimize(lambda x: -q.point(x)[0], x0, jac=lambda x: -q.stencil(x)[0], method="SLSQP",
                   bounds=q.bounds, constraints=[{"type": "ineq", "fun": lambda x: q.point(x)[1],
                                                  "jac": lambda x: q.stencil(x)[1]}],
                   callback=lambda xk: ref_trace.append(float(np.degrees(q.point(xk)[0]))),
                   options={"maxiter": 30, "ftol": q.ftol})
    return (mode, nit) == (int(ref.status), int(ref.nit)) and trace == ref_trace and nit > 1


def solve_steps(ev: Evaluations, x0, max_iter: int, trace: list):
    """One SLSQP solve as ``scipy.optimize.minimize(method="SLSQP")`` with :func:`.local.minimize_slsqp`'s
    functions runs it (``_minimize_slsqp``'s loop, bounds finite, inequality constraints only), as
    a generator: it yields ``(VALUE or GRADIENT, x)`` (a copy of ``x``) before it asks ``ev`` for
    that point's value or gradient, and returns (exit mode, iterations, scipy's message for the
    mode). Raises Failure where ``ev`` does. The arguments are :func:`.local.minimize_slsqp`'s."""
    problem = ev.problem
    bounds = problem.bounds
    xl, xu = bounds[:, 0].astype(float), bounds[:, 1].astype(float)
    yield VALUE, np.array(x0, dtype=float)
    ev.point(x0)
    x = np.clip(np.asarray(x0, dtype=float), xl, xu)  # minimize_slsqp's clip (scipy's own then changes nothing)
    yield VALUE, x.copy()
    m, n = len(ev.point(x)[1]), len(x)
    state = {"acc": problem.optimizer.ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0,
             "h3": 0.0, "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * problem.optimizer.ftol, "exact": 0,
             "inconsistent": 0, "reset": 0, "iter": 0, "itermax": int(max_iter), "line": 0, "m": m,
             "meq": 0, "mode": 0, "n": n}
    indices = np.zeros([max(m + 2 * n + 2, 1)], dtype=np.int32)
    size = n * (n + 1) // 2 + 3 * m * n + 9 * m + 8 * n * n + 35 * n + 28  # scipy's workspace, no equalities
    buffer = np.zeros(max(size + (2 * n * (n + 1) if m == 0 else 0), 1), dtype=np.float64)
    fx = -ev.point(x)[0]
    yield GRADIENT, x.copy()
    g = -ev.stencil(x)[0]
    mult = np.zeros([max(1, m + 2 * n + 2)], dtype=np.float64)
    C = np.zeros([max(1, m), n], dtype=np.float64, order="F")
    d = np.zeros([max(1, m)], dtype=np.float64)
    C[:m, :] = np.atleast_2d(ev.stencil(x)[1])
    d[:m] = np.atleast_1d(ev.point(x)[1]).ravel()
    iter_prev = 0
    while True:
        _slsqp_kernel(state, fx, g, C, d, x, mult, xl, xu, buffer, indices)
        if state["mode"] == 1:  # objective and constraints
            yield VALUE, x.copy()
            fx = -ev.point(x)[0]
            d[:m] = np.atleast_1d(ev.point(x)[1]).ravel()
        if state["mode"] == -1:  # gradients
            yield GRADIENT, x.copy()
            g = -ev.stencil(x)[0]
            C[:m, :] = np.atleast_2d(ev.stencil(x)[1])
        if state["iter"] > iter_prev:
            xk = x.copy()
            yield VALUE, xk
            trace.append(float(np.degrees(ev.point(xk)[0])))
        if abs(state["mode"]) != 1:
            break
        iter_prev = state["iter"]
    return int(state["mode"]), int(state["iter"]), EXIT_MODES[state["mode"]]


def _evaluate(pending) -> None:
    """The values of the new points the runs waiting at ``pending`` ({run's Evaluations: x}) ask
    for, in batches: the gaits solved in one call, the constraints of those with the same extra
    phases in another; a point that fails is recorded as failed for its run."""
    new = [(ev, x) for ev, x in pending.items() if not ev.has(x)]
    if new:
        problem = new[0][0].problem
        rots = problem.rotations_and_gradients_later([x for _, x in new], [ev.tally for ev, _ in new])
        good = []
        for (ev, x), r in zip(new, rots):
            if isinstance(r, Failure):
                ev.fail(x, r)
            elif not r[1]:
                ev.fail(x, Failure.unconverged(x))
            else:
                good.append((ev, x, r))
        by_tau: dict[bytes, list] = {}
        for item in good:
            by_tau.setdefault(item[0].tau.tobytes(), []).append(item)
        for items in by_tau.values():
            cons = problem.constraints_and_jacobians_later([x for _, x, _ in items], items[0][0].tau, far=FAR_CLEARANCE)
            for (ev, x, r), (c, J) in zip(items, cons):
                ev.store(x, r[0], r[2], c, J)


def _gradients(pending) -> None:
    """The gradients and constraint Jacobians the runs at ``pending`` ask for next, in one pass
    of the kernels per kind of batch (the exact path's ``SolvedCycles.gradients``, the implicit
    path's ``ImplicitCycles.gradients``)."""
    want = [(ev, x, gl) for ev, x in pending.items() if (gl := ev.gradient_later(x)) is not None]
    for kind in dict.fromkeys(gl[0].kind for _, _, gl in want):
        these = [(ev, x, gl) for ev, x, gl in want if gl[0].kind is kind]
        gs = kind.gradients([gl[0].item for _, _, gl in these])
        Js = constraint_jacobians([gl[1] for _, _, gl in these])
        for (ev, x, _), g, J in zip(these, gs, Js):
            ev.store_gradient(x, g, J)


def run_lockstep(jobs) -> list:
    """Run :class:`.local.LocalJob` s of one problem with :func:`available` (screening runs,
    ``screen=True``, or full runs, with their exchanges and repairs) in lockstep, with one BLAS
    thread; the records of :func:`.local.run_local`, in order (each record's ``time_s`` is the
    batch's time over its number of runs).

    Parameters
    ----------
    jobs : sequence of LocalJob
        The runs.
    """
    with one_blas_thread():
        return _run_lockstep(list(jobs))


def _run_lockstep(jobs: list) -> list:
    t0 = time.perf_counter()
    if any(job.problem != jobs[0].problem for job in jobs):
        raise ValueError("run_lockstep: expected runs of one problem")
    runs = []
    for job in jobs:
        run = {"ev": None, "x": None, "out": None}
        run["gen"] = local_run(job, solve_steps, run)
        runs.append(run)
    active = [r for r in runs if _advance(r)]
    while active:
        _evaluate({r["ev"]: r["x"][1] for r in active})
        _gradients({r["ev"]: r["x"][1] for r in active if r["x"][0] == GRADIENT})
        active = [r for r in active if _advance(r)]
    elapsed = (time.perf_counter() - t0) / max(1, len(runs))
    for r in runs:
        r["out"]["time_s"] = elapsed
    return [r["out"] for r in runs]


def _advance(run: dict) -> bool:
    """Resume one run to its next point; False (and its record in ``run["out"]``) when it ended."""
    try:
        run["x"] = run["gen"].send(None)
        return True
    except StopIteration as stop:
        run["out"] = stop.value
    return False
