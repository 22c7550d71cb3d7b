"""The quasi-static force and torque balance of each time step, solved for the body velocity.

At every instant the ground-reaction forces on the body elements must balance (no inertia):

    sum_j F_j = 0,   sum_j p_j x F_j = 0,   F_j = F(v_j),   v_j = G(p_j) xi + u_j

(:mod:`.residual`). The solver for a law is chosen from what the law can do (a table keyed by its
capabilities, not by its type):

* ``closed_form == "isotropic-coulomb"`` (the paper's hard ground): a compiled kernel
  (:mod:`._coulomb_points` on the element points here; :mod:`._coulomb_links`, the friction
  integrated in closed form along each link, straight from the joint angles in
  :mod:`omegaturn.quasistatic.simulation`, with its numpy twin :mod:`._coulomb_links_np` for
  one-gait solves before numba is loaded);
* ``convex`` laws (isotropic Coulomb, viscous): the balance is the stationary point of the total
  dissipation ``D(xi) = sum_j phi(v_j)``, a convex function of ``xi``; minimized by Newton's method
  with Armijo backtracking on ``D`` (:func:`minimize_dissipation`), on a sequence of smoothed
  problems ``|v| -> sqrt(|v|^2 + eps^2)`` whose ``eps`` shrinks to ``eps_final`` times the body's
  speed scale (:func:`.settings.stage_schedule`); Newton on a smooth strictly convex function with
  a line search converges from any start;
* other laws: the globalized Newton iteration of :mod:`._nonconvex`, started from the isotropic
  Coulomb solution; convergence is checked, never assumed.

A time step whose relative residual stays above ``tol`` is reported as not converged. Every solve
is dimensionless (:mod:`.scaling`): the loads and lengths are rescaled by powers of two first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import deprecated_alias
from ..media import Coulomb, ForceLaw
from ._nonconvex import newton_general, warm_start
from .elements import BodyElements
from .residual import (element_velocities, force_sum, problem_scales, relative_residual, solve3,
                       viscous_start, wrench, wrench_jacobian)
from .scaling import length_factor, scale_loads
from .settings import GRAVITY, SolverSettings, stage_schedule

__all__ = ["BodyVelocity", "solve_body_velocity", "minimize_dissipation", "solver_argument"]

#: The law capability that selects the compiled isotropic-Coulomb kernels.
ISOTROPIC_COULOMB = "isotropic-coulomb"


@dataclass(frozen=True)
class BodyVelocity:
    """Solution of the force balance at each time step.

    Parameters
    ----------
    xi : ndarray, shape (..., T, 3)
        Body velocity ``(v_x, v_y, omega)`` of the body frame, per unit phase.
    residual : ndarray, shape (..., T)
        Relative residual ``|R| / sum |F|``.
    converged : ndarray of bool, shape (..., T)
        Whether the residual met the tolerance.
    """

    xi: np.ndarray
    residual: np.ndarray
    converged: np.ndarray

    @classmethod
    def checked(cls, xi, residual, tol) -> "BodyVelocity":
        """Velocities and residuals, converged where the residual is finite and <= ``tol``.

        Parameters
        ----------
        xi : ndarray, shape (..., T, 3)
            Body velocities per unit phase.
        residual : ndarray, shape (..., T)
            Relative residuals ``|R| / sum |F|``.
        tol : float
            Tolerance on the relative residual.
        """
        return cls(xi=xi, residual=residual, converged=(residual <= tol) & np.isfinite(residual))


def have_numba() -> bool:
    """Whether the compiled kernels are available (imports numba on first use, not at import)."""
    from ._kernel_common import HAVE_NUMBA
    return HAVE_NUMBA


def cycle_links(theta, dtheta, robot, solver, support, fl, fw, polish):
    """Mean-frame body velocities and residuals of the closed-form link kernel (compiled or its
    numpy twin, :func:`_numpy_links`), lengths scaled by ``fl`` and loads by ``fw``."""
    kw = dict(link_length=robot.lengths * fl, masses=robot.masses * fw, gravity=GRAVITY, support=support,
              stages=solver.eps_stages, tol=solver.tol, max_iter=solver.max_iter, polish=polish)
    if _numpy_links(theta, polish):
        from ._coulomb_links_np import cycle_links_numpy
        return cycle_links_numpy(theta, dtheta, robot, **kw)
    from . import _coulomb_links  # compiled on first use (numba is imported lazily)
    return _coulomb_links.cycle_coulomb_exact(theta, dtheta, **kw)


#: Time steps (summed over calls) that the numpy twin of the link kernel solves in a process that
#: has not loaded numba: one gait at the default resolution costs about 15 ms there, while loading
#: numba and its cached kernels costs about a second (benchmarks/bench_startup.py), so a one-gait
#: command never loads numba and a long job switches to the compiled kernel once the twin has
#: spent about as long as the load would (a JIT's tiering, by the same rule).
NUMPY_LINKS_BUDGET = 4096
_numpy_links_used = [0]


def _numpy_links(theta, polish) -> bool:
    """Whether this closed-form link problem goes to the numpy twin (:mod:`._coulomb_links_np`): a
    polished solve while numba is not loaded and the twin's budget (``NUMPY_LINKS_BUDGET`` time
    steps per process) lasts, or any solve without numba. Polished answers of both agree to about
    1e-13 relative (``tests/test_coulomb_numpy.py``; 6e-13 deg of the example omega turn's 85.16
    deg), so the choice changes time, and results only far below any tolerance a number is
    reported, cached or compared with (1e-9 deg in the golden tests); not bit for bit."""
    import sys
    steps = int(np.prod(np.shape(theta)[:-1]))
    if polish and "numba" not in sys.modules and _numpy_links_used[0] + steps <= NUMPY_LINKS_BUDGET:
        _numpy_links_used[0] += steps
        return True
    return not have_numba()


def _cycle_points(theta, dtheta, robot, solver, support, fl, fw, polish):
    from . import _coulomb_points
    return _coulomb_points.cycle_coulomb(
        theta, dtheta, link_length=robot.lengths * fl, masses=robot.masses * fw,
        n_quad=solver.n_quad, gravity=GRAVITY, support=support, stages=solver.eps_stages,
        tol=solver.tol, max_iter=solver.max_iter)


#: Kernels straight from the joint angles, keyed by (law capability, backend); they solve in the
#: mean frame. "auto" means the closed-form link integration.
CYCLE_BACKENDS = {(ISOTROPIC_COULOMB, "auto"): cycle_links, (ISOTROPIC_COULOMB, "exact"): cycle_links,
                   (ISOTROPIC_COULOMB, "compiled"): _cycle_points}


def solver_argument(solver, settings, where: str) -> SolverSettings:
    """The solver settings from ``solver=`` or its deprecated alias ``settings=``.

    Parameters
    ----------
    solver : SolverSettings or None
        The new keyword's value.
    settings : SolverSettings or None
        The deprecated keyword's value (warns).
    where : str
        The calling function, for the warning.

    Returns
    -------
    SolverSettings
        The settings (default ``SolverSettings()``).
    """
    return deprecated_alias(solver, settings, name="solver", cls=SolverSettings, where=where)

def minimize_dissipation(law, xi, el, smooth, length, iters, rtol):
    """Minimize the total dissipation by Newton + Armijo backtracking (batched, convex laws).

    Problems whose relative residual is below ``rtol`` are left alone; stops when all are.

    Parameters
    ----------
    law : ForceLaw
        A convex law.
    xi : ndarray, shape (..., T, 3)
        Start.
    el : BodyElements
        The elements.
    smooth : ndarray, shape (..., T)
        Smoothing speed of each problem.
    length : ndarray, shape (..., T)
        Length scale of each problem (m).
    iters : int
        Most Newton iterations.
    rtol : float
        Relative residual to reach.

    Returns
    -------
    ndarray, shape (..., T, 3)
        The body velocities.
    """
    sm = smooth[..., None]
    for _ in range(iters):
        v = element_velocities(xi, el.p, el.u)
        F, dF = law.forces(v, el.t, el.w, smooth=sm, jacobian=True)
        grad = -wrench(F, el.p)  # dD/dxi
        active = relative_residual(grad, force_sum(F), length) > rtol
        if not active.any():
            break
        H = -wrench_jacobian(dF, el.p)  # positive definite
        step = -solve3(H, grad)
        D0 = law.dissipation(v, el.t, el.w, smooth=sm).sum(-1)
        slope = np.sum(grad * step, -1)  # = -(Newton decrement)^2 <= 0
        active &= -slope > 1e-300
        if not active.any():
            break
        alpha = np.where(active, 1.0, 0.0)
        pending = active.copy()
        for _ls in range(40):
            trial = xi + alpha[..., None] * step
            D1 = law.dissipation(element_velocities(trial, el.p, el.u), el.t, el.w, smooth=sm).sum(-1)
            ok = D1 <= D0 + 1e-4 * alpha * slope + 1e-15 * np.abs(D0)
            pending &= ~ok
            if not pending.any():
                break
            alpha = np.where(pending, 0.5 * alpha, alpha)
        alpha = np.where(pending, 0.0, alpha)
        xi = xi + alpha[..., None] * step
    return xi


def _run_stages(method, law, xi, el, speed, length, schedule):
    """Apply ``method`` stage by stage: ``schedule`` is (eps, rtol, iters), one entry per stage."""
    for e, rtol, iters in zip(*schedule):
        xi = method(law, xi, el, e * speed, length, iters, rtol)
    return xi


def _law_schedule(law, solver):
    eps, rtol, iters = stage_schedule(solver)
    if law.direction_only:
        return eps, rtol, iters
    return eps[-1:], rtol[-1:], iters[-1:]  # a smooth law needs no rounding-off stages


def _residual_of(law, xi, el, smooth, length):
    F = law.forces(element_velocities(xi, el.p, el.u), el.t, el.w, smooth=smooth[..., None])
    return relative_residual(wrench(F, el.p), force_sum(F), length)


def _solve_points(law, el, solver, xi0):
    """Isotropic Coulomb on the element points, compiled. The coefficient cancels from the
    balance and the kernel drops it, so the loads are rescaled for a total of order one alone."""
    from ._coulomb_points import solve_coulomb
    return solve_coulomb(el.p, el.u, scale_loads(el.w), stages=solver.eps_stages, tol=solver.tol,
                         max_iter=solver.max_iter)


def _coulomb_starts(el, solver):
    """``start_of(index)`` of :func:`._nonconvex.warm_start`: the compiled isotropic Coulomb
    solution of some gaits and steps of ``el``, exactly as :func:`_solve_points` solves them in
    the whole batch (the same power-of-two load factor, each gait's steps in order)."""
    from ._coulomb_points import solve_coulomb
    w = scale_loads(el.w)
    p, u = el.p.reshape((-1,) + el.p.shape[-3:]), el.u.reshape((-1,) + el.u.shape[-3:])
    w = w.reshape((-1,) + w.shape[-2:])

    def start_of(index):
        return solve_coulomb(p[index], u[index], w[index], stages=solver.eps_stages, tol=solver.tol,
                             max_iter=solver.max_iter)[0]
    return start_of


def _solve_iterative(law, el, solver, xi0):
    """Convex laws by dissipation minimization, the others by the globalized Newton iteration."""
    speed, length = problem_scales(el.p, el.u, el.w)
    still = speed <= 1e-14 * length  # no shape change: the body does not move
    # a still step's answer is 0 (set below); solved at a zero smoothing speed it is 0/0, and its
    # NaN sent the nonconvex Newton through every continuation and restart (an anisotropic turn's
    # 65-step schedule took 35 s instead of 0.03 s): solve it at the body's length scale instead
    speed = np.where(still, length, speed)
    xi = viscous_start(el.p, el.u, el.w) if xi0 is None else np.array(xi0, dtype=float)
    schedule = _law_schedule(law, solver)
    handled = False
    if law.convex:
        xi = _run_stages(minimize_dissipation, law, xi, el, speed, length, schedule)
    else:
        if law.direction_only:
            # Start from the isotropic Coulomb solution. A law with a compiled warm-started solver
            # (granular RFT) then solves everything in _nonconvex.warm_start.
            if xi0 is None and solver.backend != "numpy" and have_numba():
                # the Coulomb starts computed where the law's kernel needs them (_nonconvex.warm_start)
                xi, handled = warm_start(law, None, el, solver, start_of=_coulomb_starts(el, solver))
                if not handled:
                    xi, _ = _solve_points(Coulomb(), el, solver, None)
            else:
                eps = solver.eps_stages
                xi = _run_stages(minimize_dissipation, Coulomb(), xi, el, speed, length,
                                 (eps, tuple(10 * e for e in eps), (solver.max_iter,) * len(eps)))
        if not handled:
            xi = _run_stages(newton_general, law, xi, el, speed, length, schedule)
    res = _residual_of(law, xi, el, schedule[0][-1] * speed, length)
    return np.where(still[..., None], 0.0, xi), np.where(still, 0.0, res)


def _element_backend(law: ForceLaw, solver: SolverSettings, xi0):
    """The backend table: which solver a law gets, from its capabilities and the settings."""
    if (xi0 is None and getattr(law, "closed_form", "") == ISOTROPIC_COULOMB
            and solver.backend != "numpy" and have_numba()):
        return _solve_points
    return _solve_iterative


def solve_body_velocity(el: BodyElements, law: ForceLaw, solver: SolverSettings | None = None,
                        *, xi0=None, settings: SolverSettings | None = None) -> BodyVelocity:
    """Body velocity from the quasi-static force and torque balance, batched over ``(..., T)``.

    Parameters
    ----------
    el : BodyElements
        Elements in the body frame, arrays (..., T, P, ...).
    law : ForceLaw
        The medium.
    solver : SolverSettings, optional
        Solver settings (default ``SolverSettings()``).
    xi0 : ndarray, shape (..., T, 3), optional
        Initial guess (default: the isotropic viscous solution).
    settings : SolverSettings, optional
        Deprecated alias of ``solver``.

    Returns
    -------
    BodyVelocity with ``xi`` (..., T, 3) per unit phase, in the units of ``el``.
    """
    solver = solver_argument(solver, settings, "solve_body_velocity")
    if solver.backend == "compiled" and not have_numba():  # pragma: no cover
        from .._validate import InputError
        raise InputError("backend: 'compiled' needs numba, which is not installed")
    # Dimensionless problem (exact power-of-two rescaling, see .scaling).
    fl = length_factor(np.max(np.abs(el.p))) if el.p.size else 1.0
    scaled = BodyElements(el.p * fl, el.u * fl, el.t, scale_loads(el.w, law), el.frame_angle,
                          el.frame_origin, el.mean_angle)
    x0 = None if xi0 is None else rescale_twist(np.asarray(xi0, dtype=float), fl)
    xi, res = _element_backend(law, solver, xi0)(law, scaled, solver, x0)
    return BodyVelocity.checked(rescale_twist(xi, 1.0 / fl), res, solver.tol)


def rescale_twist(xi, factor):
    """Body velocities (..., 3) with their translational part multiplied by ``factor``."""
    out = np.array(xi, dtype=float)
    out[..., :2] *= factor
    return out
