"""Force balance for force laws without a convex dissipation potential (anisotropic Coulomb, RFT).

Called by :func:`omegaturn.quasistatic.solve_body_velocity` with the elements of the body, the
smoothing speed of each problem and the target relative residual; returns the improved body
velocities (..., T, 3). Convergence is judged by the caller from the final residual.

Without a convex potential, Newton's method on the wrench residual ``R(xi) = 0`` is only locally
convergent, so it is globalized in three layers, each applied only to the problems (time steps)
the previous one left unsolved:

1. damped Newton: the Newton step with Armijo backtracking on the merit ``m = |S R|^2`` (``S``
   scales the torque by the body's length scale); the Newton step is a descent direction of ``m``
   wherever the Jacobian is regular;
2. Levenberg-Marquardt: where backtracking fails (singular or badly conditioned Jacobian, a local
   minimum of ``m`` along the Newton direction), steps ``(J^T J + lambda D) d = -J^T R`` with
   ``lambda`` raised until the merit decreases and lowered after each success; this descends
   ``m`` for any Jacobian;
3. local continuation: a problem still unsolved is solved again from its starting point along
   finer smoothing stages, from 10 (then 100, 1000) times its smoothing speed down to it in
   quarter decades; the default stages of the caller step by whole decades, and a sharp stage can
   leave a problem in the basin of a spurious local minimum of the merit, which the finer path
   avoids (tested on random gaits, ``tests/test_rft_solver.py``);
4. restarts: a problem still unsolved restarts from the solution of a neighbouring time step
   (the balance varies continuously along the cycle), keeping the better of the two.

A problem whose Jacobian is identically zero (a force that does not depend on the velocity) is
given up at once: no step can change its residual, so iterating would only burn time; the caller
reports it as not converged.

Steps are capped at a few times the problem's speed scale (a trust region), so no iterate can
run off to infinity where every force rounds to zero and the residual would look small.

Every problem is iterated on its own: the arrays are compressed to the active problems at each
iteration, so a few hard time steps do not make the whole batch pay.

Before the stages, :func:`warm_start` gives laws with a compiled sequential solver (granular RFT)
the chance to solve each gait's time steps in order at the final smoothing, each warm-started from
the previous step's solution (the balance varies continuously along the cycle), falling back to
the smoothing stages from the Coulomb start when that fails; whatever it cannot solve is left at
its Coulomb start for the staged, globalized path above. Both paths solve the same equations to
the same tolerance (tested against each other).
"""

from __future__ import annotations

import numpy as np

from .residual import (element_velocities, force_sum, problem_scales, relative_residual, solve3, wrench,
                       wrench_jacobian)
from .settings import stage_schedule

__all__ = ["newton_general", "warm_start"]

_ARMIJO = 1e-4
_MAX_HALVINGS = 30
_LM_TRIES = 12
_STEP_CAP = 4.0  # trust radius, in units of the problem's speed scale


class _Problems:
    """The body elements of a batch of balance problems, flattened to (M, P, ...)."""

    def __init__(self, el, smooth, length, *, fused=True):
        self.p = np.ascontiguousarray(el.p.reshape((-1,) + el.p.shape[-2:]), dtype=float)
        self.u = np.ascontiguousarray(el.u.reshape((-1,) + el.u.shape[-2:]), dtype=float)
        self.t = np.ascontiguousarray(el.t.reshape((-1,) + el.t.shape[-2:]), dtype=float)
        self.w = np.ascontiguousarray(el.w.reshape((-1, el.w.shape[-1])), dtype=float)
        self.fused = fused
        m = self.w.shape[0]
        self.smooth = np.array(np.broadcast_to(smooth, el.w.shape[:-1]).reshape(m), dtype=float)
        self.length = np.broadcast_to(length, el.w.shape[:-1]).reshape(m)
        self.lsc = np.stack([np.ones(m), np.ones(m), 1 / self.length], -1)
        speed, _ = problem_scales(el.p, el.u, el.w)
        self.speed = np.maximum(np.broadcast_to(speed, el.w.shape[:-1]).reshape(m), 1e-300)
        #: Problems given up: the Jacobian is identically zero, so no step can change the residual.
        self.dead = np.zeros(m, bool)

    def cap(self, step, idx):
        """Scale steps (k, 3) down to the trust radius of their problems."""
        size = np.sqrt(step[:, 0] ** 2 + step[:, 1] ** 2 + (step[:, 2] * self.length[idx]) ** 2)
        radius = _STEP_CAP * self.speed[idx]
        f = np.where(size > radius, radius / np.maximum(size, 1e-300), 1.0)
        return step * f[:, None]

    def evaluate(self, law, xi, idx, *, jacobian):
        """Residual R (k, 3), relative residual (k,), merit (k,) [and J (k, 3, 3)] of problems idx.

        Laws with a fused ``balance`` method (compiled wrench assembly, e.g. granular RFT) use it;
        the others go through the force contract and the wrench assembly of the quasi-static module.
        """
        fused = None
        if self.fused and hasattr(law, "balance"):
            fused = law.balance(xi, idx, self.p, self.u, self.t, self.w, self.smooth, jacobian=jacobian)
        if fused is not None:
            R, fabs = fused[0], fused[1]
            J = fused[2] if jacobian else None
            rel = relative_residual(R, fabs, self.length[idx])
        else:
            p, t, w = self.p[idx], self.t[idx], self.w[idx]
            v = element_velocities(xi, p, self.u[idx])
            out = law.forces(v, t, w, smooth=self.smooth[idx, None], jacobian=jacobian)
            F, dF = out if jacobian else (out, None)
            R = wrench(F, p)
            rel = relative_residual(R, force_sum(F), self.length[idx])
            J = wrench_jacobian(dF, p) if jacobian else None
        merit = np.sum((R * self.lsc[idx]) ** 2, -1)
        bad = ~(np.isfinite(merit) & np.all(np.isfinite(xi), -1))
        rel = np.where(bad, np.inf, rel)
        merit = np.where(bad, np.inf, merit)
        if not jacobian:
            return R, rel, merit
        return R, rel, merit, J


def _newton_step(J, R):
    step = -solve3(J, R)
    bad = ~np.all(np.isfinite(step), -1)
    return np.where(bad[:, None], 0.0, step), bad


def _lm_step(J, R, lsc, lam):
    """Levenberg-Marquardt step on the scaled residual S R, with Marquardt's diagonal scaling."""
    Js = J * lsc[:, :, None]
    Rs = R * lsc
    JtJ = np.swapaxes(Js, -1, -2) @ Js
    g = np.einsum("kji,kj->ki", Js, Rs)
    d = np.maximum(np.einsum("kii->ki", JtJ), 1e-300 + 1e-12 * np.abs(JtJ).max(axis=(-1, -2))[:, None])
    A = JtJ + lam[:, None, None] * (d[:, :, None] * np.eye(3))
    step = -np.linalg.solve(A, g[..., None])[..., 0]
    return np.where(np.all(np.isfinite(step), -1, keepdims=True), step, 0.0), g


def _iterate(law, prob, xi, idx, iters, rtol):
    """Damped Newton with a Levenberg-Marquardt fallback on the problems ``idx`` (in place on xi).

    ``rtol``: target relative residual, a scalar or one value per problem (shape (M,)).
    """
    lam = np.full(xi.shape[0], 1e-3)
    rtol = np.broadcast_to(np.asarray(rtol, dtype=float), (xi.shape[0],))
    for _ in range(iters):
        if idx.size == 0:
            break
        R, rel, m0, J = prob.evaluate(law, xi[idx], idx, jacobian=True)
        # Early exit: where dR/dxi vanishes identically the force does not depend on the velocity
        # and no step (Newton, Levenberg-Marquardt or continuation) can balance it.
        dead = ~np.any(J != 0.0, axis=(-1, -2))
        prob.dead[idx[dead]] = True
        keep = (rel > rtol[idx]) & ~dead
        idx, R, m0, J = idx[keep], R[keep], m0[keep], J[keep]
        if idx.size == 0:
            break
        step, _ = _newton_step(J, R)
        step = prob.cap(step, idx)
        alpha = np.ones(idx.size)
        pending = np.arange(idx.size)
        for _ls in range(_MAX_HALVINGS):
            trial = xi[idx[pending]] + alpha[pending, None] * step[pending]
            _, _, m1 = prob.evaluate(law, trial, idx[pending], jacobian=False)
            ok = m1 <= (1 - _ARMIJO * alpha[pending]) * m0[pending]
            pending = pending[~ok]
            if pending.size == 0:
                break
            alpha[pending] *= 0.5
        newton_ok = np.ones(idx.size, bool)
        newton_ok[pending] = False
        xi[idx[newton_ok]] += alpha[newton_ok, None] * step[newton_ok]
        # Levenberg-Marquardt where the Newton direction did not descend.
        lm = np.flatnonzero(~newton_ok)
        if lm.size:
            gi = idx[lm]
            Jl, Rl, ml = J[lm], R[lm], m0[lm]
            done = np.zeros(lm.size, bool)
            for _try in range(_LM_TRIES):
                todo = np.flatnonzero(~done)
                if todo.size == 0:
                    break
                st, _ = _lm_step(Jl[todo], Rl[todo], prob.lsc[gi[todo]], lam[gi[todo]])
                st = prob.cap(st, gi[todo])
                trial = xi[gi[todo]] + st
                _, _, m1 = prob.evaluate(law, trial, gi[todo], jacobian=False)
                ok = m1 < ml[todo]
                acc = todo[ok]
                xi[gi[acc]] = trial[ok]
                lam[gi[acc]] = np.maximum(lam[gi[acc]] / 10, 1e-12)
                done[acc] = True
                rej = todo[~ok]
                lam[gi[rej]] = np.minimum(lam[gi[rej]] * 10, 1e10)
    return xi


def newton_general(law, xi, el, smooth, length, iters, rtol):
    """Solve the wrench balance for a non-convex law (batched; see the module docstring).

    Parameters
    ----------
    law : ForceLaw
    xi : (..., T, 3) initial body velocities (per unit phase).
    el : BodyElements with arrays (..., T, P, ...).
    smooth : (..., T) smoothing speed of each problem.
    length : (..., T) length scale of each problem (m).
    iters : int
        Newton / Levenberg-Marquardt iterations per problem.
    rtol : float
        Target relative residual |R| / sum |F|.

    Returns
    -------
    (..., T, 3) improved body velocities.
    """
    shape = xi.shape
    prob = _Problems(el, smooth, length)
    x0 = np.array(xi, dtype=float).reshape(-1, 3)
    all_idx = np.arange(x0.shape[0])
    x = _iterate(law, prob, x0.copy(), all_idx, iters, rtol)
    _, rel, merit = prob.evaluate(law, x, all_idx, jacobian=False)
    bad = np.flatnonzero((rel > rtol) & ~prob.dead)
    # Local continuation in the smoothing speed from the starting point.
    for decades in (1, 2, 3):
        if bad.size == 0:
            break
        target = prob.smooth[bad].copy()
        trial = x0.copy()
        n_sub = 4 * decades
        for j in range(n_sub + 1):
            e = target * 10.0 ** (decades * (1 - j / n_sub))
            prob.smooth[bad] = e
            tol_j = np.full(x0.shape[0], rtol)
            if j < n_sub:
                tol_j[bad] = np.maximum(rtol, 10 * e / prob.speed[bad])
            trial = _iterate(law, prob, trial, bad.copy(), iters, tol_j)
        prob.smooth[bad] = target
        bad, rel, merit = _keep_better(law, prob, x, trial, bad, rel, merit, rtol)
    # Restarts from a neighbouring time step for what is left (time is axis -2 of xi).
    if bad.size and len(shape) >= 2 and shape[-2] > 1:
        T = shape[-2]
        for shift in (1, -1):
            if bad.size == 0:
                break
            tt = bad % T
            nb = bad - tt + (tt + shift) % T
            trial = x.copy()
            trial[bad] = x[nb]
            trial = _iterate(law, prob, trial, bad.copy(), iters, rtol)
            bad, rel, merit = _keep_better(law, prob, x, trial, bad, rel, merit, rtol)
    return x.reshape(shape)


def _keep_better(law, prob, x, trial, bad, rel, merit, rtol):
    """Take trial values where they lower the merit; return the still-unsolved problems."""
    _, rel_t, merit_t = prob.evaluate(law, trial[bad], bad, jacobian=False)
    better = merit_t < merit[bad]
    x[bad[better]] = trial[bad[better]]
    merit[bad[better]] = merit_t[better]
    rel[bad[better]] = rel_t[better]
    return bad[(rel[bad] > rtol) & ~prob.dead[bad]], rel, merit


def warm_start(law, xi, el, settings, *, start_of=None):
    """Solve the balance with the law's compiled warm-started solver, if it has one.

    Parameters
    ----------
    law : ForceLaw
        Uses ``law.solve_sequential`` when present (and it returns a result); otherwise ``xi``
        comes back unchanged with ``handled`` False and the caller runs its staged loop.
    xi : (..., T, 3) start (the isotropic Coulomb solution), or None with ``start_of``.
    el : BodyElements (..., T, P, ...).
    settings : SolverSettings
        Smoothing stages, tolerance (the target is the final stage's, 0.1 tol) and iterations.
    start_of : callable, optional
        ``start_of(index)`` -> the Coulomb starts (k, t, 3) of the gaits and steps ``index`` (a
        tuple indexing the (gaits, T) grid), each gait computed as in a solve of the whole batch.
        With ``xi`` None the starts are computed lazily: the kernel mostly needs only each gait's
        first step (the later ones start from their predecessors), so only those are computed
        first, and a gait with a step that needed its own start is run again with all of them
        (per gait the kernel depends on nothing else, so every number is the one the eager
        starts give, bit for bit; ``tests/test_rft_solver.py``).

    Returns
    -------
    xi : (..., T, 3)
    handled : bool
        True when every problem went through a full solve here: the compiled sequential pass, then
        the staged globalized path (:func:`newton_general`, same schedule as the caller's) for the
        problems that pass did not solve. Convergence is judged by the caller as always.
    """
    fast = getattr(law, "solve_sequential", None)
    shape = el.p.shape[:-2] + (3,)
    if fast is None or len(shape) < 2:
        return xi, False
    speed, length = problem_scales(el.p, el.u, el.w)
    prob = _Problems(el, np.zeros(speed.shape), length, fused=False)
    rtol = 0.1 * settings.tol
    eps, stage_rtol, _ = stage_schedule(settings)  # last stage: rtol itself
    T = shape[-2]
    args = (np.ravel(speed), np.ravel(length), eps, tuple(max(rtol, r) for r in stage_rtol), rtol,
            2 * settings.max_iter, T)
    if xi is None:
        out, start = _lazy_pass(fast, prob, args, start_of, T, rtol)
    else:
        start = np.asarray(xi, dtype=float).reshape(-1, 3)
        out = fast(prob.p, prob.u, prob.t, prob.w, start, *args)
    if out is None:
        return xi, False
    x, res = out
    bad = np.flatnonzero(~(res <= rtol))
    if bad.size:
        sub = _Subset(prob, bad)
        sp, ln = prob.speed[bad].reshape(-1, 1), prob.length[bad].reshape(-1, 1)
        xs = start[bad].reshape(-1, 1, 3)
        for e, rt, iters in zip(*stage_schedule(settings)):
            xs = newton_general(law, xs, sub, e * sp, ln, iters, rt)
        x[bad] = xs.reshape(-1, 3)
    return x.reshape(shape), True


def _lazy_pass(fast, prob, args, start_of, T, rtol):
    """The kernel with each gait's first start only, then again, with every start, for the gaits
    that needed one more (see :func:`warm_start`). Returns ``((xi, residual) or None, starts)``."""
    G = prob.w.shape[0] // T
    start = np.zeros((G, T, 3))
    have = np.zeros((G, T), dtype=bool)
    start[:, :1] = start_of((slice(None), slice(0, 1)))
    have[:, 0] = True
    out = fast(prob.p, prob.u, prob.t, prob.w, start.reshape(-1, 3), *args, have_start=have.ravel())
    if out is None:
        return None, start.reshape(-1, 3)
    x, res = out
    redo = np.flatnonzero((~(res.reshape(G, T) <= rtol)).any(-1))
    if redo.size:
        start[redo] = start_of((redo,))
        rows = (redo[:, None] * T + np.arange(T)).ravel()
        sp, ln, *rest = args
        x[rows], res[rows] = fast(prob.p[rows], prob.u[rows], prob.t[rows], prob.w[rows],
                                  start[redo].reshape(-1, 3), sp[rows], ln[rows], *rest)
    return (x, res), start.reshape(-1, 3)


class _Subset:
    """Some problems of a :class:`_Problems` as a body-elements-like object (arrays (k, 1, P, ...))."""

    def __init__(self, prob, idx):
        self.p = prob.p[idx][:, None]
        self.u = prob.u[idx][:, None]
        self.t = prob.t[idx][:, None]
        self.w = prob.w[idx][:, None]
