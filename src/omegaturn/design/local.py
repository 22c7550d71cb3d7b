"""One local run of the direct method: SLSQP on the integrated rotation, with an exchange method.

Gradients are exact where the medium allows (isotropic Coulomb friction: the implicit-function
gradient of :mod:`omegaturn.quasistatic.gradient`, with the constraints' Jacobian of
:meth:`.Problem.constraints_and_jacobian`; one solve per point), else central finite differences
(one-sided at the bounds), all stencil points simulated in one batched call. The semi-infinite constraint "at every instant" is handled by exchange: when
the end point fails the fine check, the phases where it fails are added to the constraint grid and
SLSQP restarts from there (at most ``exchanges`` times); a point that still fails has its amplitudes
shrunk towards the neutral point, else is pulled back towards the (verified) start.

A run (a screen or a full run) is written once, as the generator :func:`local_run` over a
pluggable SLSQP solve: :func:`run_local` drives it with ``scipy.optimize.minimize``
(:func:`minimize_slsqp`), :mod:`.lockstep` drives many at once with scipy's kernel step by step.
:func:`run_local` is module-level and takes one picklable :class:`LocalJob`, the form
:func:`omegaturn._jobs.run_jobs` needs; the record it returns carries its own evaluation count.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .._threads import one_blas_thread
from .problem import FAR_CLEARANCE, Failure, Problem, Tally

__all__ = ["LocalJob", "run_local", "local_run", "minimize_slsqp", "Evaluations", "screen_record", "run_record"]


@dataclass(frozen=True)
class LocalJob:
    """Maximize ``sign * rotation`` of ``problem`` from the verified-feasible start ``x0``.

    Parameters
    ----------
    problem : Problem
        The design problem.
    x0 : tuple of float
        The start, in the family's coordinates.
    sign : float
        +1 to turn counter-clockwise, -1 clockwise.
    exchanges : int
        Most restarts with the violating phases added to the constraints.
    max_iter : int or None
        SLSQP iterations (None: ``optimizer.max_iter``).
    screen : bool
        A *screening* run: it stops at ``max_iter`` and returns its best point feasible on the
        constraint grid, unverified, with its value.
    anchor : tuple of float or None
        A verified-feasible point (the family's coordinates) the end is pulled back towards when
        it fails the fine check (None: ``x0``, which must then be verified); lets a run start from
        an unverified point.
    """

    problem: Problem
    x0: tuple
    sign: float
    exchanges: int = 5
    #: SLSQP iterations (None: ``optimizer.max_iter``); a *screening* run (``screen=True``) stops
    #: there and returns its best point feasible on the constraint grid, unverified, with its value.
    max_iter: int | None = None
    screen: bool = False
    #: A verified-feasible point the end is pulled back towards when it fails the fine check
    #: (None: ``x0``, which must then be verified); lets a run start from an unverified point.
    anchor: tuple | None = None


class Evaluations:
    """The objective and constraints one SLSQP solve asks for, each point simulated once: values
    (``sign * rotation``, constraints on the dense grid plus the extra phases ``tau``) and, when
    asked, gradients (exact, or central differences of the simulator, one-sided at the bounds).
    Updates ``best`` (feasible on that grid) and counts simulated gaits in ``tally``.

    :meth:`store` and :meth:`fail` let a caller that evaluated a point elsewhere (in a batch with
    other runs' points, :mod:`.lockstep`) hand the same numbers in: :meth:`point` then finds them.

    Parameters
    ----------
    problem : Problem
        The design problem.
    sign : float
        +1 to turn counter-clockwise, -1 clockwise (the objective is ``sign * rotation``).
    tau : ndarray, shape (E,)
        Extra constraint phases (rad) beyond the dense grid.
    best : dict
        ``{"x", "f"}``: the best point feasible on the grid so far and its objective, updated.
    tally : Tally
        Counter of simulated gaits, updated.
    """

    def __init__(self, problem: Problem, sign: float, tau, best: dict, tally: Tally):
        self.problem, self.sign, self.tau, self.best, self.tally = problem, sign, tau, best, tally
        self.cache: dict[bytes, tuple] = {}
        self.grads: dict[bytes, tuple] = {}
        self.later: dict[bytes, tuple] = {}  # exact gradients not yet asked for
        self.exact = problem.use_exact_gradient

    def store(self, x, rot: float, gradient, c, jacobian) -> None:
        """Record the exact path's numbers at ``x`` (convergence already checked).

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        rot : float
            Its rotation per cycle (rad).
        gradient : callable
            Returns the rotation's gradient (:meth:`.Problem.rotation_and_gradient_later`).
        c : ndarray
            The constraints (:meth:`.Problem.constraints_and_jacobian_later`).
        jacobian : callable
            Returns their Jacobian.
        """
        key = np.asarray(x, dtype=float).tobytes()
        f = self.sign * rot
        self.cache[key], self.later[key] = (f, c), (gradient, jacobian)
        if c.min() >= 0 and f > self.best["f"]:
            self.best["x"], self.best["f"] = np.array(x, dtype=float), f

    def fail(self, x, error: Failure) -> None:
        """Record that ``x`` could not be evaluated: :meth:`point` raises ``error`` there.

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        error : Failure
            What evaluating it raised.
        """
        self.cache[np.asarray(x, dtype=float).tobytes()] = error

    def has(self, x) -> bool:
        """Whether ``x`` was evaluated (or failed).

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        """
        return np.asarray(x, dtype=float).tobytes() in self.cache

    def point(self, x):
        """(``sign * rotation``, constraints) at ``x``; raises Failure on non-convergence.

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        """
        key = np.asarray(x, dtype=float).tobytes()
        if key not in self.cache and self.exact:  # one solve; its exact gradients when SLSQP asks
            problem = self.problem
            try:
                rot, ok, g = problem.rotation_and_gradient_later(x, self.tally)
                if not ok:
                    raise Failure.unconverged(x)
            except Failure as e:
                self.fail(x, e)
                raise
            self.store(x, rot, g, *problem.constraints_and_jacobian_later(x, self.tau, far=FAR_CLEARANCE))
        if key not in self.cache:
            problem = self.problem
            gs = problem.gaits([x])
            c = problem.constraints(gs, self.tau)[0]
            rot, ok = problem.rotation(gs, self.tally)
            if not ok[0]:
                raise Failure.unconverged(x)
            f = self.sign * float(rot[0])
            self.cache[key] = (f, c)
            if c.min() >= 0 and f > self.best["f"]:
                self.best["x"], self.best["f"] = np.array(x, dtype=float), f
        value = self.cache[key]
        if isinstance(value, Failure):
            raise value
        return value

    def gradient_later(self, x):
        """The (gradient, Jacobian) callables stored for ``x`` whose gradient was not asked for
        yet, or None.

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        """
        return self.later.get(np.asarray(x, dtype=float).tobytes())

    def store_gradient(self, x, gradient, jacobian) -> None:
        """Record the exact gradient and the constraints' Jacobian at a point :meth:`store`
        recorded, computed elsewhere (the numbers its callables return).

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        gradient : ndarray, shape (D,)
            The rotation's gradient (rad per unit parameter), without the sign.
        jacobian : ndarray, shape (M, D)
            The constraints' Jacobian.
        """
        key = np.asarray(x, dtype=float).tobytes()
        self.later.pop(key)
        self.grads[key] = (self.sign * gradient, jacobian)

    def stencil(self, x):
        """(d(``sign * rotation``)/dx, constraints' Jacobian) at ``x``.

        Parameters
        ----------
        x : array_like, shape (D,)
            The point.
        """
        key = np.asarray(x, dtype=float).tobytes()
        if self.exact:
            self.point(x)
            if key not in self.grads:
                g, J = self.later.pop(key)
                self.grads[key] = (self.sign * g(), J())
        if key not in self.grads:
            self.grads[key] = self._differences(np.asarray(x, dtype=float))
        return self.grads[key]

    def _differences(self, x):
        problem, s = self.problem, self.problem.optimizer
        D = len(x)
        lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
        E = np.eye(D) * s.fd_step
        Xp = np.minimum(x + E, hi)  # central differences, one-sided at the bounds
        Xm = np.maximum(x - E, lo)
        span = np.diag(Xp - Xm).copy()
        span[span == 0] = 1.0
        gs = problem.gaits(np.concatenate([Xp, Xm]))
        C = problem.constraints(gs, self.tau)
        rot, ok = problem.rotation(gs, self.tally)
        if not ok.all():
            raise Failure("force balance did not converge in a finite-difference stencil")
        g = self.sign * (rot[:D] - rot[D:]) / span
        J = ((C[:D] - C[D:]) / span[:, None]).T  # (2T, D)
        return g, J


def minimize_slsqp(ev: "Evaluations", x0, max_iter: int, trace: list):
    """One SLSQP solve by ``scipy.optimize.minimize`` of ``ev`` (its constraints on the dense grid
    plus its extra phases), from ``x0``; updates ``ev.best`` (feasible there) and ``trace``.
    A generator that asks for nothing (the form of :func:`.lockstep.solve_steps`, which asks for
    each point): returns ``(exit mode, iterations, message)``. Raises Failure on non-convergence.

    Parameters
    ----------
    ev : Evaluations
        The points' values and gradients.
    x0 : array_like, shape (D,)
        The start.
    max_iter : int
        SLSQP iterations.
    trace : list of float
        Appended ``sign * rotation`` (deg) after each iteration.
    """
    problem = ev.problem
    bounds = problem.bounds

    def callback(xk):
        trace.append(float(np.degrees(ev.point(xk)[0])))

    ev.point(x0)
    res = minimize(lambda x: -ev.point(x)[0], np.clip(np.asarray(x0, dtype=float), bounds[:, 0], bounds[:, 1]),
                   jac=lambda x: -ev.stencil(x)[0], method="SLSQP", bounds=bounds,
                   constraints=[{"type": "ineq", "fun": lambda x: ev.point(x)[1],
                                 "jac": lambda x: ev.stencil(x)[1]}],
                   callback=callback, options={"maxiter": max_iter, "ftol": problem.optimizer.ftol})
    return int(res.status), int(res.nit), str(res.message)
    yield  # pragma: no cover - unreachable: makes this a generator that asks for nothing


def _repair(problem: Problem, best_x, x0, msg: str):
    """A verified end point from ``best_x``: as is, amplitudes shrunk, or pulled back to ``x0``."""
    x_end, lam = best_x, 1.0
    if not problem.verify(x_end)[0]:
        # Shrink the amplitudes towards the neutral point (keeps the phases, loses little), else
        # step back towards the start.
        z = problem.family.neutral(x_end)
        x_end, lam = (problem.pull_back(x_end, z, lo=0.9) if z is not None else (x_end, 0.0))
        if lam <= 0.9:
            x_end, lam = problem.pull_back(best_x, x0)
        else:
            msg = f"{msg}; amplitudes shrunk to {lam:.5f} to pass the fine check"
            lam = 1.0 if lam > 0.999 else lam
    return x_end, lam, msg


def screen_record(x0, sign: float, best: dict, tally: Tally, trace: list, message: str, iterations: int,
                  success: bool, seconds: float) -> dict:
    """The record of a screening run: its best point feasible on the constraint grid (unverified)
    and its value, with what the solve said.

    Parameters
    ----------
    x0 : ndarray, shape (D,)
        The start.
    sign : float
        +1 counter-clockwise, -1 clockwise.
    best : dict
        ``{"x", "f"}`` of the run's :class:`Evaluations`.
    tally : Tally
        Its simulated gaits.
    trace : list of float
        ``sign * rotation`` (deg) after each iteration.
    message : str
        SLSQP's message or the failure's.
    iterations : int
        SLSQP iterations.
    success : bool
        SLSQP's verdict.
    seconds : float
        The run's time.
    """
    f = best["f"]
    return {"x0": x0.tolist(), "x": np.asarray(best["x"]).tolist(), "sign": sign, "success": success,
            "message": message, "iterations": iterations,
            "screen_deg": float(np.degrees(f)) if np.isfinite(f) else None,
            "trace_deg": [sign * t for t in trace], "n_evaluations": tally.n, "time_s": seconds}


def run_local(job: LocalJob) -> dict:
    """Run one :class:`LocalJob` (module level, so a job runner can run it in a worker), with one BLAS
    thread, so the record does not depend on the machine's core count (:mod:`omegaturn._threads`).

    Parameters
    ----------
    job : LocalJob
        The local run.

    Returns
    -------
    dict
        A JSON-ready record (``x0``, ``x``, ``success``, ``message``, ``iterations``,
        ``trace_deg``, ``n_evaluations``, ...).
    """
    with one_blas_thread():
        t0 = time.perf_counter()
        gen = local_run(job, minimize_slsqp)
        try:
            while True:
                next(gen)  # minimize_slsqp asks for nothing: the points are evaluated as SLSQP asks
        except StopIteration as stop:
            record = stop.value
        record["time_s"] = time.perf_counter() - t0
        return record


def local_run(job: LocalJob, solve, run: dict | None = None):
    """One local run as a generator: a screen (``job.screen``: one SLSQP solve, its best point
    feasible on the constraint grid, :func:`screen_record`) or a full run (SLSQP solves, each
    followed by the fine check and, where it fails, the violated phases added to the constraints
    for the next, the exchange method; then the repair, :func:`run_record`). Returns its record
    (``time_s`` 0: the driver's to fill).

    Parameters
    ----------
    job : LocalJob
        The run.
    solve : generator function
        ``solve(ev, x0, max_iter, trace)``: one SLSQP solve of the :class:`Evaluations` ``ev``,
        returning ``(exit mode, iterations, message)``; what it yields, the run yields
        (:func:`minimize_slsqp` yields nothing; :func:`.lockstep.solve_steps` yields each point
        it is about to ask ``ev`` for, so that a driver can evaluate the points of many runs in
        batches).
    run : dict, optional
        Given, ``run["ev"]`` is kept the current solve's :class:`Evaluations` (the driver's handle).
    """
    problem, sign, tally = job.problem, job.sign, Tally()
    x0 = np.asarray(job.x0, dtype=float)
    x, best, trace, tau = x0, {"x": x0, "f": -np.inf}, [], np.zeros(0)
    status, msg, nit, success = None, "", 0, False
    max_iter = problem.optimizer.max_iter if job.max_iter is None else job.max_iter
    try:
        for _ in range(1 if job.screen else job.exchanges + 1):
            best = {"x": x, "f": -np.inf}
            ev = Evaluations(problem, sign, tau, best, tally)
            if run is not None:
                run["ev"] = ev
            status, it, msg = yield from solve(ev, x, max_iter, trace)
            nit, success = nit + it, status == 0
            if job.screen or problem.verify(best["x"])[0]:
                break
            tau = np.union1d(tau, problem.violated_phases(best["x"]))
            x = best["x"]
    except Failure as e:
        success, msg = False, str(e)
    if job.screen:
        return screen_record(x0, sign, best, tally, trace, msg, nit, success, 0.0)
    return run_record(job, best, tally, trace, tau, status, msg, nit, success, 0.0)


def run_record(job: LocalJob, best: dict, tally: Tally, trace: list, tau, status, message: str, iterations: int,
               success: bool, seconds: float) -> dict:
    """The record of a full local run (not a screen): its best point, verified on the fine
    grid (repaired, or pulled back towards its anchor, when it fails there), and what the solves
    said.

    Parameters
    ----------
    job : LocalJob
        The run.
    best : dict
        ``{"x", "f"}`` of its last solve's :class:`Evaluations`.
    tally : Tally
        Its simulated gaits.
    trace : list of float
        ``sign * rotation`` (deg) after each iteration.
    tau : ndarray
        The extra constraint phases its exchanges added (rad).
    status : int or None
        The last solve's SLSQP exit mode (None: no solve finished).
    message : str
        The last solve's message, or the failure's.
    iterations : int
        SLSQP iterations over its solves.
    success : bool
        The last solve's verdict.
    seconds : float
        The run's time.
    """
    x0, sign = np.asarray(job.x0, dtype=float), job.sign
    safe = x0 if job.anchor is None else np.asarray(job.anchor, dtype=float)
    x_end, lam, msg = _repair(job.problem, best["x"], safe, message)
    if lam < 1.0:
        success = False
        msg = f"{msg}; pulled back to {lam:.4f} of the way from the start to pass the fine check"
    return {"x0": x0.tolist(), "x": np.asarray(x_end).tolist(), "sign": sign, "success": success,
            "status": status, "message": msg, "iterations": iterations, "extra_phases": int(len(tau)),
            "trace_deg": [sign * t for t in trace], "n_evaluations": tally.n, "time_s": seconds}
