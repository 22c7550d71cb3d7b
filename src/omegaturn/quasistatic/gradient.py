"""Exact derivatives of the rotation per cycle with respect to the shape (isotropic Coulomb friction).

What its numbers mean: :func:`rotation_gradient` returns the rotation per cycle (rad, counter-
clockwise positive, as :func:`~omegaturn.quasistatic.rotation_per_cycle`) and its derivatives with
respect to P gait parameters, given the derivatives of the joint angles and rates at the step
midpoints with respect to those parameters. ``tests/test_gradient.py`` checks it against central
finite differences of the simulator.

Derivation. At each time step the body velocity ``xi`` (mean frame, per unit phase) minimizes the
smoothed frictional power (dissipation) ``D(xi; q)`` of the links, ``q = (theta, dtheta)`` the shape
and its rate, at the final smoothing speed ``eps = eps_stages[-1] * speed(q)`` (closed-form link
integrals of :mod:`._coulomb_links`). ``D`` is strictly convex in ``xi``, so at the solution
``g(xi; q) = dD/dxi = 0`` and the implicit function theorem gives::

    H dxi/dp = - dg/dp,      H = d^2 D / dxi^2,

and, because the rotation component of a composition of SE(2) steps is the sum of the steps'
rotations (:mod:`.se2`), the rotation per cycle ``R = h sum_k omega_k`` (``h = 2 pi / T``) has::

    dR/dp = - h sum_k lambda_k . dg_k/dp,      H_k lambda_k = e_omega,

one 3x3 solve per step (an adjoint pass): no extra simulation. ``dg/dp = dg/dq dq/dp`` (through the
link elements in the mean frame, eq. (1) and the chain kinematics, *and* the smoothing speed, which
depends on the shape) is evaluated by forward-mode differentiation of the closed-form link
integrals (compiled, :mod:`._coulomb_links_grad`: each step's values once, the P directions'
tangents alongside, branches chosen as the kernel chooses them), and ``H`` by the kernel's closed
forms (the Newton Hessian the solve last evaluated at each solution, ``solve_links(hessians=True)``:
:func:`._coulomb_links.hessians`' numbers; equal to the complex step's to 5e-16
relative, measured when it replaced three complex directions). The same module keeps the complex
step (the integrals written for complex arguments, ``Im g(q + i h dq) / h`` with ``h = 1e-30``;
``method="complex"``), the former default: the two agree to 5e-15 of the largest derivative
(``tests/test_gradient.py``), and forward mode takes about 0.4 of its time. The result is the exact derivative of the discretized, smoothed model the
simulator solves, up to the solver's residual (its effect on the derivative is of the order of the
residual relative to the curvature, 1e-8 relative at the default ``tol``).

Where the Coulomb connection kinks. Without smoothing the dissipation of a link is not twice
differentiable where the link's instantaneous centre of rotation lies on the link itself (the
velocity ``a + s b n`` passes through zero inside the link: ``x = a.t = 0`` with the zero point
between the ends); there ``int |v| ds`` behaves like ``x^2 log |x|``, the Hessian and ``dg/dq``
grow like ``log(1 / |x|)``, and ``dxi/dq`` with them. The smoothing caps this at
``log(1 / eps)`` (about 14 at the final stage), so every derivative is finite and continuous; the
rotation per cycle, a sum over steps, stays continuously differentiable, but its derivative
changes quickly (over a parameter change of order ``eps``) when a step's instant crosses such an
event, and there finite differences with steps above ``eps`` disagree with the exact derivative.
A step with no shape change (``speed`` 0: the kernel returns ``xi = 0``) has derivative 0.

Only isotropic Coulomb friction (``closed_form == "isotropic-coulomb"``) in the mean frame with a
compiled kernel has this path. Every other law (granular RFT, whose balance is solved by a
globalized Newton iteration on a force law without a convex potential; viscous; anisotropic
Coulomb) has :func:`implicit_rotation_and_gradient_later`: the same theorem applied to the
balance as a root rather than a minimum, with the force derivatives from the law's own Jacobian
(``tests/test_gradient.py``: 3e-11 to 4.5e-9 relative to Richardson-extrapolated differences at
the default smoothing).
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from .balance import ISOTROPIC_COULOMB, have_numba
from .scaling import length_factor, power_of_two_inverse
from .settings import GRAVITY, SolverSettings

__all__ = ["rotation_gradient", "rotation_and_gradient_later", "has_exact_gradient", "COMPLEX_STEP",
           "SolvedCycles", "cycle_gradients", "ImplicitCycles", "implicit_gradients",
           "implicit_rotation_and_gradient_later", "has_implicit_gradient", "IMPLICIT_FD_STEP"]

#: Complex step (relative to order-one inputs): far below any truncation, far above underflow.
COMPLEX_STEP = 1e-30


def has_exact_gradient(medium, solver: SolverSettings, support=None) -> bool:
    """Whether :func:`rotation_gradient` applies: isotropic Coulomb, mean frame, compiled kernel
    (backend "auto" or "exact"), full support.

    Parameters
    ----------
    medium : object
        The friction law (a :func:`~omegaturn.media.parse_medium` result); only isotropic Coulomb
        (its ``closed_form``) has the exact path.
    solver : SolverSettings
        Its ``frame`` must be "mean" and its ``backend`` "auto" or "exact".
    support : ndarray, shape (T, N+1), optional
        Fraction of each link's weight on the ground; the exact path needs None (full support).

    Returns
    -------
    bool
        Also False where the compiled kernel (numba) is not installed.
    """
    return (getattr(medium, "closed_form", "") == ISOTROPIC_COULOMB and solver.frame == "mean"
            and solver.backend in ("auto", "exact") and support is None and have_numba())


def rotation_gradient(theta, dtheta, theta_jac, dtheta_jac, robot: Robot, solver: SolverSettings):
    """Rotation per cycle and its exact derivatives with respect to P parameters (one gait).

    Parameters
    ----------
    theta, dtheta : (T, N) joint angles (rad) and phase rates at the ``T = solver.n_steps`` step
        midpoints.
    theta_jac, dtheta_jac : (P, T, N) their derivatives with respect to each parameter.
    robot : Robot
    solver : SolverSettings
        Must admit the exact path (:func:`has_exact_gradient` with isotropic Coulomb).

    Returns
    -------
    rotation : float (rad); gradient : (P,) rad per unit parameter; converged : bool (every step's
    relative residual <= ``solver.tol``).
    """
    rot, converged, gradient = rotation_and_gradient_later(theta, dtheta, robot, solver)
    return rot, gradient(theta_jac, dtheta_jac), converged


def rotation_and_gradient_later(theta, dtheta, robot: Robot, solver: SolverSettings):
    """:func:`rotation_gradient` in two steps: the solve now, the derivatives when asked for.

    Parameters
    ----------
    theta, dtheta : (T, N) joint angles (rad) and phase rates at the ``T = solver.n_steps`` step
        midpoints.
    robot : Robot
    solver : SolverSettings
        Must admit the exact path (:func:`has_exact_gradient` with isotropic Coulomb).

    Returns
    -------
    rotation : float (rad); converged : bool; gradient : callable, which maps ``theta_jac`` and
    ``dtheta_jac`` (P, T, N) to the derivatives (P,) (the same numbers as :func:`rotation_gradient`;
    a line search's points never need them).
    """
    cycles = SolvedCycles(np.asarray(theta, dtype=float)[None], np.asarray(dtheta, dtype=float)[None],
                          robot, solver)
    return (float(cycles.rotation[0]), bool(cycles.converged[0]),
            lambda theta_jac, dtheta_jac: cycle_gradients([(cycles, 0, theta_jac, dtheta_jac)])[0])


class SolvedCycles:
    """K gaits' cycles solved in one call of the compiled link kernel (isotropic Coulomb, the exact
    path), kept for their gradients (:func:`cycle_gradients`). Each gait is solved on its own
    (the kernel restarts its warm start at every gait), so its numbers do not depend on the others.

    Parameters
    ----------
    theta, dtheta : (K, T, N) joint angles (rad) and phase rates at the ``T = solver.n_steps``
        step midpoints.
    robot : Robot
    solver : SolverSettings
        Must admit the exact path (:func:`has_exact_gradient`).

    Attributes
    ----------
    rotation : (K,) rotation per cycle (rad); converged : (K,) bool (every step's relative
    residual <= ``solver.tol``).
    """

    def __init__(self, theta, dtheta, robot: Robot, solver: SolverSettings):
        from . import _coulomb_links
        from .simulation import POLISH_FAST_PATH  # the same as rotation_per_cycle's
        self.theta, self.dtheta, self.solver = theta, dtheta, solver
        fl = length_factor(robot.body_length_m)  # the kernel's dimensionless problem
        fw = power_of_two_inverse(robot.masses.sum() * GRAVITY)
        self.L = robot.link_length_m * fl
        self.masses = robot.masses * fw
        elements = _coulomb_links.link_elements(theta, dtheta, link_length=self.L, masses=self.masses,
                                                gravity=GRAVITY)
        self.xi, res, self.H = _coulomb_links.solve_links(
            *elements, link_length=self.L, stages=solver.eps_stages, tol=solver.tol,
            max_iter=solver.max_iter, polish=POLISH_FAST_PATH, hessians=True)  # H: d g / d xi, closed form
        h = 2 * np.pi / theta.shape[-2]
        self.rotation = self.xi[:, :, 2].sum(axis=1) * h  # each gait's sum as alone (the same pairwise sum)
        self.converged = np.all(res <= solver.tol, axis=1)

    @staticmethod
    def gradients(items) -> list:
        """:func:`cycle_gradients` (the gradients of several items of this kind at once).

        Parameters
        ----------
        items : sequence of (SolvedCycles, k, theta_jac, dtheta_jac)
            As :func:`cycle_gradients` takes them.
        """
        return cycle_gradients(items)


def cycle_gradients(items) -> list:
    """Exact gradients of several solved cycles in one pass of the compiled kernels.

    Parameters
    ----------
    items : sequence of (SolvedCycles, k, theta_jac, dtheta_jac)
        Gait ``k`` of a :class:`SolvedCycles` and its angles' and rates' derivatives (P, T, N)
        with respect to P parameters; every item of one robot, solver, T and P.

    Returns
    -------
    list of (P,) arrays: d rotation / d p (rad per unit parameter), the same numbers for each item
    as when it is alone (every step is differentiated on its own; each gait's sum is taken alone).
    """
    from ._coulomb_links_grad import direction_derivatives
    first = items[0][0]
    T = first.theta.shape[-2]
    cat = lambda get: np.concatenate([get(c)[k] for c, k, _, _ in items])  # noqa: E731 - (K T, ...)
    theta, dtheta, xi = cat(lambda c: c.theta), cat(lambda c: c.dtheta), cat(lambda c: c.xi)
    jac = [np.concatenate([np.asarray(it[j], dtype=float) for it in items], axis=1) for j in (2, 3)]
    eps_rel = first.solver.eps_stages[-1]
    dg, _ = direction_derivatives(theta, dtheta, *jac, link_length=first.L, masses=first.masses,
                                  gravity=GRAVITY, xi=xi, eps_rel=eps_rel, step=COMPLEX_STEP)  # (P, K T, 3)
    H = cat(lambda c: c.H)  # d g / d xi at the solutions, from the solve (the closed form's numbers)
    still = np.all(xi == 0.0, -1)  # the kernel's steps without shape change: xi = 0, no derivative
    H[still] = np.eye(3)
    lam = np.linalg.solve(H, np.broadcast_to(np.array([0.0, 0.0, 1.0]), (len(xi), 3))[..., None])[..., 0]
    dg[:, still] = 0.0
    h = 2 * np.pi / T
    return [-h * np.einsum("ptk,tk->p", np.ascontiguousarray(dg[:, i * T:(i + 1) * T]), lam[i * T:(i + 1) * T])
            for i in range(len(items))]


#: Step of the central differences of the body's elements (positions, shape velocities, tangents)
#: along a parameter's direction in :func:`implicit_rotation_and_gradient_later` (relative to
#: order-one angles; the geometry is smooth at the scale of the shape, so truncation, of order
#: ``step^2``, and rounding, of order ``1e-16 / step``, both stay near 1e-10 relative).
IMPLICIT_FD_STEP = 1e-5


def has_implicit_gradient(medium, solver: SolverSettings, support=None) -> bool:
    """Whether :func:`implicit_rotation_and_gradient_later` applies: a law solved on the body's
    elements (every law of :mod:`omegaturn.media` but isotropic Coulomb on the links, which has
    :func:`rotation_and_gradient_later`), full support.

    Parameters
    ----------
    medium : object
        The force law; it must have ``forces(v, t, w, smooth=..., jacobian=True)``.
    solver : SolverSettings
        Its backend and frame choose the solver's path
        (:func:`~omegaturn.quasistatic.simulation.builds_elements`).
    support : ndarray, shape (T, N+1), optional
        The implicit path needs None (full support: the loads do not depend on the parameters).
    """
    from .simulation import builds_elements
    return support is None and callable(getattr(medium, "forces", None)) and builds_elements(medium, solver)


def implicit_rotation_and_gradient_later(theta, dtheta, robot: Robot, medium, solver: SolverSettings, *,
                                         step: float = IMPLICIT_FD_STEP):
    """Rotation per cycle of any force law, and its implicit-function gradient when asked for.

    The balance of each time step is a root of the wrench ``R(xi; q) = 0`` (:mod:`.residual`), with
    the forces at the final smoothing speed, ``q`` the shape and its rate. Wherever its Jacobian
    ``J = dR/dxi`` (the solver's Newton matrix) is regular the implicit function theorem gives
    ``J dxi/dp = -dR/dp`` for the root the solver found; no convex potential is needed (granular
    RFT's balance is not a minimizer, but it is a root). The rotation per cycle
    ``h sum_k omega_k`` then has ``dR/dp = -h sum_k lambda_k . dR_k/dp`` with ``J_k^T lambda_k =
    e_omega``: one 3x3 solve per step. ``dR_k/dp`` at the solution (``xi`` held fixed) is the
    chain rule through each element's force: the elements' derivatives along the parameter
    directions (positions, shape velocities and tangent angles: central differences of the
    geometry, which is smooth at the scale of the shape), the law's own velocity Jacobian
    ``dF/dv``, its tangent-angle derivative ``J F - dF/dv J v`` (every law here depends on the
    velocity relative to the element's tangent, ``F(v, R t) = R F(R^-1 v, t)``) and its derivative
    in the smoothing speed, which moves with the shape (a relative difference of 1e-4 of it). No
    solve: a gradient costs the geometry of 2P shapes and two force evaluations, against a full
    simulation per stencil point for differences of the simulator, and it carries no solver noise.
    Differencing the residual itself at fixed ``xi`` would not do: an element whose velocity sits
    at the smoothing scale (1e-6 of the body's speed) makes it nonlinear far below any usable step
    (off by up to 13 %, measured); the law's Jacobian has no such step.

    Parameters
    ----------
    theta, dtheta : (T, N) joint angles (rad) and phase rates at the ``T = solver.n_steps`` step
        midpoints.
    robot : Robot
    medium : ForceLaw
        Any law (:func:`has_implicit_gradient`).
    solver : SolverSettings
    step : float
        Difference step of the geometry along the parameter directions (:data:`IMPLICIT_FD_STEP`).

    Returns
    -------
    rotation : float (rad), the same number as :func:`~omegaturn.quasistatic.rotation_per_cycle`;
    converged : bool; gradient : callable, which maps ``theta_jac`` and ``dtheta_jac`` (P, T, N) to
    the derivatives (P,) (rad per unit parameter).
    """
    cycles = ImplicitCycles(np.asarray(theta, dtype=float)[None], np.asarray(dtheta, dtype=float)[None],
                            robot, medium, solver, step=step)
    return (float(cycles.rotation[0]), bool(cycles.converged[0]),
            lambda theta_jac, dtheta_jac: implicit_gradients([(cycles, 0, theta_jac, dtheta_jac)])[0])


class ImplicitCycles:
    """K gaits' cycles of a law solved on the body's elements, solved in one call of the balance
    (each gait on its own: the same numbers as alone) and kept for their implicit-function
    gradients (:func:`implicit_gradients`).

    Parameters
    ----------
    theta, dtheta : (K, T, N) joint angles (rad) and phase rates at the ``T = solver.n_steps``
        step midpoints.
    robot : Robot
    medium : ForceLaw
        Any law (:func:`has_implicit_gradient`).
    solver : SolverSettings
    step : float
        Difference step of the geometry along the parameter directions (:data:`IMPLICIT_FD_STEP`).

    Attributes
    ----------
    rotation : (K,) rotation per cycle (rad); converged : (K,) bool.
    """

    def __init__(self, theta, dtheta, robot: Robot, medium, solver: SolverSettings, *, step: float = IMPLICIT_FD_STEP):
        from .simulation import cycle_twists
        self.theta, self.dtheta, self.robot, self.medium, self.solver, self.step = (theta, dtheta, robot, medium,
                                                                                   solver, step)
        self.bv, self.el = cycle_twists(theta, dtheta, robot, medium, solver)
        if self.el is None:
            raise ValueError("the implicit gradient needs the element path: isotropic Coulomb solved on the "
                             "links has its exact gradient (rotation_and_gradient_later)")
        h = 2 * np.pi / theta.shape[-2]
        self.rotation = np.array([float(self.bv.xi[k, :, 2].sum() * h) for k in range(len(theta))])
        self.converged = np.array([bool(np.all(c)) for c in self.bv.converged])

    @staticmethod
    def gradients(items) -> list:
        """:func:`implicit_gradients` (the gradients of several items of this kind at once).

        Parameters
        ----------
        items : sequence of (ImplicitCycles, k, theta_jac, dtheta_jac)
            As :func:`implicit_gradients` takes them.
        """
        return implicit_gradients(items)


#: Gaits per pass of :func:`implicit_gradients` (a pass's arrays grow with it; 48 granular gaits of
#: 32 steps took 0.086 s in passes of 4, 0.147 s of 8, 0.120 s in one pass, 0.095 s one at a time).
IMPLICIT_CHUNK = 4


def implicit_gradients(items) -> list:
    """Implicit-function gradients of several solved cycles (:func:`implicit_rotation_and_gradient_later`)
    in one pass: the shifted shapes' geometry, the forces and the wrench derivatives of every step
    of every item in one call each (each step on its own, each gait in its own units), each
    gait's adjoint sum alone.

    Parameters
    ----------
    items : sequence of (ImplicitCycles, k, theta_jac, dtheta_jac)
        Gait ``k`` of an :class:`ImplicitCycles` and its angles' and rates' derivatives (P, T, N)
        with respect to P parameters; every item of one robot, medium, solver, T and P.

    Returns
    -------
    list of (P,) arrays: d rotation / d p (rad per unit parameter), the same numbers for each item
    as when it is alone.
    """
    items = list(items)
    if len(items) > IMPLICIT_CHUNK:
        return [g for i in range(0, len(items), IMPLICIT_CHUNK)
                for g in implicit_gradients(items[i:i + IMPLICIT_CHUNK])]
    from .balance import _law_schedule
    from .elements import body_elements
    from .residual import element_velocities, problem_scales, wrench_jacobian
    first = items[0][0]
    robot, medium, solver, step = first.robot, first.medium, first.solver, first.step
    T = first.theta.shape[-2]
    Jt = np.stack([np.asarray(J, dtype=float) for _, _, J, _ in items], axis=1)  # (P, K, T, N)
    dJt = np.stack([np.asarray(dJ, dtype=float) for _, _, _, dJ in items], axis=1)
    P = Jt.shape[0]
    th = np.stack([c.theta[k] for c, k, _, _ in items])[None]
    dth = np.stack([c.dtheta[k] for c, k, _, _ in items])[None]
    # Geometry: central differences of the elements along each parameter's direction (smooth at
    # the scale of the shape, so accurate to step^2), every item's shifted shapes in one call.
    sh = body_elements(th + step * np.concatenate([Jt, -Jt]), dth + step * np.concatenate([dJt, -dJt]),
                       robot, n_quad=solver.n_quad, frame=solver.frame)
    xi, xs, p, u, t, w, dp, du, dt = _in_solver_units(items, sh, P, step, medium)
    speed, _ = problem_scales(p, u, w)
    still = speed <= 0.0  # steps without shape change: xi = 0, no derivative
    eps = _law_schedule(medium, solver)[0][-1]
    v = element_velocities(xs, p, u)
    F, dFdv = medium.forces(v, t, w, smooth=(eps * speed)[..., None], jacobian=True)
    # Forces: the law's Jacobian in v; in the tangent's angle phi by the laws' invariance under a
    # rotation of both v and t (F(v, R t) = R F(R^-1 v, t): dF/dphi = J F - dF/dv J v); in the
    # smoothing speed by a relative difference of it (the force is smooth in it at its own scale).
    rel = 1e-4
    dF_dlog = (medium.forces(v, t, w, smooth=(eps * speed * (1 + rel))[..., None])
               - medium.forces(v, t, w, smooth=(eps * speed * (1 - rel))[..., None])) / (2 * rel)
    if have_numba():
        from ._gradient_kernel import wrench_derivatives
        dR = np.empty((P, len(xs), 3))
        c = np.ascontiguousarray
        wrench_derivatives(c(xs), c(p), c(u), c(t), c(F), c(dFdv), c(dF_dlog), c(dp), c(du), c(dt),
                           c(speed), c(still), c(w), dR)
    else:
        dR = _wrench_derivatives(xs, p, u, t, v, w, F, dFdv, dF_dlog, dp, du, dt, speed, still)
    J = wrench_jacobian(dFdv, p)  # (K T, 3, 3)
    still |= np.all(xi == 0.0, -1)
    J[still] = np.eye(3)
    lam = np.linalg.solve(np.swapaxes(J, -1, -2),
                          np.broadcast_to(np.array([0.0, 0.0, 1.0]), (len(xs), 3))[..., None])[..., 0]
    dR[:, still] = 0.0
    return [-(2 * np.pi / T) * np.einsum("ptk,tk->p", np.ascontiguousarray(dR[:, i * T:(i + 1) * T]),
                                         lam[i * T:(i + 1) * T]) for i in range(len(items))]


def _in_solver_units(items, sh, P: int, step: float, medium):
    """The items' solutions, elements and elements' derivatives along the P directions (from the
    shifted shapes ``sh``), in the solver's dimensionless units (:mod:`.scaling`), per gait: the
    same exact power-of-two factors for the solution and for every shifted shape, so only the
    units change, not the root. Steps of all items in a row: (K T, ...) and (P, K T, ...)."""
    from .scaling import scale_loads
    pk = np.stack([c.el.p[k] for c, k, _, _ in items])  # (K, T, E, 2)
    K, T, E = pk.shape[:3]
    fl = np.array([length_factor(np.max(np.abs(q))) if q.size else 1.0 for q in pk])
    xi = np.stack([c.bv.xi[k] for c, k, _, _ in items])  # (K, T, 3)
    xs = np.array(xi, dtype=float)
    xs[..., :2] *= fl[:, None, None]
    f4 = fl[:, None, None, None]
    p = (pk * f4).reshape(K * T, E, 2)
    u = (np.stack([c.el.u[k] for c, k, _, _ in items]) * f4).reshape(K * T, E, 2)
    t = np.stack([c.el.t[k] for c, k, _, _ in items]).reshape(K * T, E, 2)
    w = np.stack([scale_loads(c.el.w[k], medium) for c, k, _, _ in items]).reshape(K * T, E)
    f5 = fl[None, :, None, None, None]
    dp, du, dt = (_central(a, P, f, step).reshape(P, K * T, E, 2) for a, f in ((sh.p, f5), (sh.u, f5), (sh.t, None)))
    return xi.reshape(K * T, 3), xs.reshape(K * T, 3), p, u, t, w, dp, du, dt


def _central(a, P: int, factor, step: float) -> np.ndarray:
    """``factor * (a[:P] - a[P:]) / (2 step)`` (no factor when None) in one array: the same numbers
    as the expression (each operation in place, in the same order; a product commutes exactly)
    without its two temporaries of the shifted shapes' size."""
    d = np.subtract(a[:P], a[P:])
    if factor is not None:
        np.multiply(d, factor, out=d)
    return np.divide(d, 2 * step, out=d)


def _wrench_derivatives(xs, p, u, t, v, w, F, dFdv, dF_dlog, dp, du, dt, speed, still):
    """``dR/dp`` (P, T, 3) at fixed ``xi``: the numpy twin of :func:`._gradient_kernel.wrench_derivatives`."""
    # The speed scale sqrt(sum w |u|^2 / sum w) (.residual.problem_scales), differentiated: the
    # loads do not move (full support).
    wsum = w.sum(-1)
    wsum = np.where(wsum > 0, wsum, 1.0)
    dspeed = np.einsum("te,pte->pt", w, u[None, ..., 0] * du[..., 0] + u[None, ..., 1] * du[..., 1]) / (
        wsum * np.where(still, 1.0, speed))  # (P, T)
    perp = lambda a: np.stack([-a[..., 1], a[..., 0]], -1)  # noqa: E731 - J a, a quarter turn
    dphi = perp(t)[..., 0] * dt[..., 0] + perp(t)[..., 1] * dt[..., 1]  # (P, T, E)
    dv = xs[None, :, None, 2:3] * perp(dp) + du - dphi[..., None] * perp(v)
    dlog = np.where(still, 0.0, dspeed / np.where(still, 1.0, speed))
    dF = np.stack([dFdv[..., 0, 0] * dv[..., 0] + dFdv[..., 0, 1] * dv[..., 1],
                   dFdv[..., 1, 0] * dv[..., 0] + dFdv[..., 1, 1] * dv[..., 1]], -1)
    dF = dF + dphi[..., None] * perp(F) + dF_dlog * dlog[..., None, None]
    cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # noqa: E731
    dR = np.stack([dF[..., 0].sum(-1), dF[..., 1].sum(-1),
                   (cross(dp, F) + cross(p, dF)).sum(-1)], -1)  # (P, T, 3)
    dR[:, still] = 0.0
    return dR
