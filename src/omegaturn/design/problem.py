"""The constrained turning problem: objective, constraints and the fine feasibility check.

A :class:`Problem` is immutable and picklable (a family, a robot, a medium and two settings), so it
travels to worker processes by value. It holds no counter: every function that simulates gaits adds
what it simulated to a :class:`Tally` owned by its caller (one per local run, where it executes).

Constraints at every instant are enforced in two stages:

* during the search, on a dense phase grid (``phase_samples * OVERSAMPLE`` phases in
  ``constraint_windows`` windows, each window's minimum one constraint, plus the phases an exchange
  step adds; fewer, wider windows keep SLSQP's subproblem small), with small safety margins
  ``SAFETY_RAD`` / ``SAFETY_M`` so that the optimum also passes
* the final check, :func:`verify`, on ``verify_samples`` phases with zoomed minima
  (:func:`omegaturn.geometry.feasibility.gait_margins`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._validate import InputError
from ..gaits.base import phase_grid
from ..geometry.feasibility import clearance, gait_margins, phase_margins, window_clearance, zoom_minima
from ..media import ForceLaw
from ..quasistatic import SolverSettings, rotation_per_cycle
from ..quasistatic.gradient import ImplicitCycles, SolvedCycles, has_exact_gradient, has_implicit_gradient
from ..robot import Robot, joint_limit_margin
from .derivatives import LaterGradient, _ConstraintJacobian, clearance_gradient
from .parameters import GaitFamily
from .settings import OptimizeSettings

__all__ = ["Problem", "Tally", "Failure", "SAFETY_RAD", "SAFETY_M", "OVERSAMPLE", "clearance_gradient"]

#: Safety margins added to the requirements while searching on the phase grid, so that the optimum
#: also passes the fine check between grid phases (0.006 deg and 0.1 mm).
SAFETY_RAD = 1e-4
SAFETY_M = 1e-4
#: Dense constraint phases per constraint window (see :meth:`Problem.constraints`).
OVERSAMPLE = 4
#: Clearance constraints above this (link lengths, 7 cm for the default robot) get no gradient in
#: the local runs (see :meth:`Problem.constraints_and_jacobian`). With ``far``, a window is measured
#: only until it is known to be far (its value then just above ``far``): SLSQP reads a positive
#: constraint with a zero gradient row only through ``max(-c, 0)`` and a zero multiplier, so the
#: runs take the same steps (docs/concepts/optimizer.md).
FAR_CLEARANCE = 0.5
CAP_FAR_WINDOWS = True  # False: every window measured in full (the tests compare both)


@functools.lru_cache(maxsize=16)
def _grid(n: int, midpoints: bool) -> np.ndarray:
    """:func:`~omegaturn.gaits.base.phase_grid`, computed once per size (read only)."""
    g = phase_grid(n, midpoints=midpoints)
    g.setflags(write=False)
    return g


class Failure(RuntimeError):
    """A force balance did not converge (or a gait could not be built) at a point we needed."""

    @classmethod
    def unconverged(cls, x) -> "Failure":
        """The failure of a candidate ``x`` whose force balance did not converge.

        Parameters
        ----------
        x : array_like, shape (D,)
            The candidate.
        """
        return cls(f"force balance did not converge at a candidate (x = {np.round(x, 4).tolist()})")


class Tally:
    """Gaits simulated by one caller (never shared between processes)."""

    def __init__(self):
        self.n = 0


@dataclass(frozen=True)
class Problem:
    """Maximize |rotation per cycle| of ``family.gait(x)`` for ``robot`` in ``medium`` under the
    joint-limit and self-collision requirements of ``optimizer`` (see the module docstring).

    Parameters
    ----------
    family : GaitFamily
        The gaits searched (coordinates, bounds, neutral point).
    robot : Robot
        The robot.
    medium : ForceLaw
        The ground.
    solver : SolverSettings
        Resolution of the quasi-static objective.
    optimizer : OptimizeSettings
        Budgets and requirements.
    """

    family: GaitFamily
    robot: Robot
    medium: ForceLaw
    solver: SolverSettings
    optimizer: OptimizeSettings

    @property
    def bounds(self) -> np.ndarray:
        return self.family.box

    @property
    def tau_c(self) -> np.ndarray:
        """Dense constraint grid (``phase_samples * OVERSAMPLE`` phases), grouped into windows
        (read only)."""
        return _grid(self.optimizer.phase_samples * OVERSAMPLE, False)

    @property
    def windows(self) -> int:
        """Constraint functions per margin: ``optimizer.constraint_windows`` (at most
        ``phase_samples``, reduced until it divides the dense grid)."""
        Td = self.optimizer.phase_samples * OVERSAMPLE
        W = min(self.optimizer.constraint_windows, self.optimizer.phase_samples)
        while Td % W:
            W -= 1
        return W

    def gaits(self, X) -> list:
        try:
            return [self.family.gait(np.asarray(x, dtype=float)) for x in X]
        except InputError as e:
            raise Failure(f"a candidate is not a valid gait: {e}") from None

    def constraints(self, gaits, extra=None) -> np.ndarray:
        """(K, 2 (W + E)): joint margins (rad) and clearances (link lengths) minus the requirements
        and the search's safety margins: the minimum over each of the W (:attr:`windows`)
        windows of the dense phase grid, then at the E ``extra`` phases (exchange method).

        Taking window minima of a grid ``OVERSAMPLE`` times denser than the constraint count keeps
        the optimizer from slipping a brief self-penetration between two constraint phases.

        Parameters
        ----------
        gaits : sequence of Gait
            K gaits of the problem's family.
        extra : array_like or None
            E extra phases (rad) to check beyond the windows (None: none).
        """
        extra = np.zeros(0) if extra is None else extra
        tau_c = self.tau_c
        theta = self.family.angles(gaits, np.concatenate([tau_c, extra]))
        K, Td, W = len(gaits), len(tau_c), self.windows
        jm = joint_limit_margin(theta, self.robot)
        cw = window_clearance(theta[:, :Td].reshape(K * Td, -1), self.robot, Td // W)[0].reshape(K, W)
        parts = [np.concatenate([jm[:, :Td].reshape(K, W, Td // W).min(axis=-1), jm[:, Td:]], axis=-1),
                 np.concatenate([cw, clearance(theta[:, Td:], self.robot)], axis=-1)]
        s = self.optimizer
        return np.concatenate([parts[0] - s.min_joint_margin - SAFETY_RAD,
                               (parts[1] - s.min_clearance_m - SAFETY_M) * (1.0 / self.robot.link_length_m)],
                              axis=-1)

    def feasible(self, X) -> np.ndarray:
        """Whether the gait of each point ``X`` (K, D) passes the search's constraints on the dense
        grid: the booleans ``constraints(gaits(X)).min(axis=-1) >= 0`` (K,), with the clearance
        (the costly half) only for the gaits whose joint-limit margins pass, each gait's minimum
        measured only below the requirement (+1e-9 m: the same sign), and the angles by the family's
        :meth:`~.parameters.GaitFamily.angles_at` (without building gaits). Raises Failure as :meth:`gaits` does.

        Parameters
        ----------
        X : array_like
            Points, shape (K, D).
        """
        if not len(X):
            return np.zeros(0, dtype=bool)
        try:
            theta = self.family.angles_at(np.asarray(X, dtype=float), self.tau_c)
        except InputError as e:
            raise Failure(f"a candidate is not a valid gait: {e}") from None
        return self._feasible_angles(theta)

    def _feasible_angles(self, theta) -> np.ndarray:
        tau_c, s = self.tau_c, self.optimizer
        K, Td, W = len(theta), len(tau_c), self.windows
        jm = joint_limit_margin(theta, self.robot).reshape(K, W, Td // W).min(axis=-1)
        ok = (jm - s.min_joint_margin - SAFETY_RAD).min(axis=-1, initial=np.inf) >= 0
        idx = np.flatnonzero(ok)
        if len(idx):
            cw = window_clearance(theta[idx].reshape(len(idx) * Td, -1), self.robot, Td, s.min_clearance_m + SAFETY_M + 1e-9)[0]
            ok[idx] = ((cw - s.min_clearance_m - SAFETY_M) * (1.0 / self.robot.link_length_m)) >= 0
        return ok

    def constraints_and_jacobian(self, x, extra=None, *, far: float | None = None
                                 ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`constraints` of ``x`` (one point) and their Jacobian (2 (W + E), D).

        Each window's value is that of its minimizing phase, so its derivative is the derivative
        there (a subgradient where two phases or joints tie). The joint-limit margin
        ``theta_max - |theta_i|`` of the extreme joint is differentiated exactly through the
        family's :meth:`~.parameters.GaitFamily.angle_jacobian` (eq. (1) with eq. (4)); with
        per-joint limits the joint is the one of smallest margin ``theta_max_i - |theta_i|``; the
        clearance by the chain rule ``d clearance / d theta . d theta / dx``, its joint-space
        gradient exact (:func:`clearance_gradient`; central differences where links penetrate).
        With ``far`` (link lengths), clearance rows whose value exceeds it get a zero row instead
        and (far > 0) a window above it a value just above ``far`` (:data:`CAP_FAR_WINDOWS`; the local
        runs pass :data:`FAR_CLEARANCE`: such a constraint is far from active, SLSQP's subproblem
        treats it as inactive, and a step that breaks it anyway is caught by the line search).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        extra : array_like or None
            E extra phases (rad), as in :meth:`constraints`.
        far : float or None
            Clearance (link lengths) above which a row is far (see above).
        """
        c, jacobian = self.constraints_and_jacobian_later(x, extra, far=far)
        return c, jacobian()

    def constraints_and_jacobian_later(self, x, extra=None, *, far: float | None = None):
        """:meth:`constraints_and_jacobian` in two steps: the constraints (2 (W + E),) now, and a
        callable that returns their Jacobian (the same numbers) when asked for (a line search's
        points never need it).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        extra : array_like or None
            E extra phases (rad), as in :meth:`constraints`.
        far : float or None
            Clearance (link lengths) above which a row is far (:meth:`constraints_and_jacobian`).
        """
        return self.constraints_and_jacobians_later([x], extra, far=far)[0]

    def constraints_and_jacobians_later(self, X, extra=None, *, far: float | None = None) -> list:
        """:meth:`constraints_and_jacobian_later` of K points, their clearances in one compiled
        call: for each point (constraints, Jacobian callable), the same numbers as one by one.

        Parameters
        ----------
        X : sequence of array_like
            K parameter vectors, each of shape (D,).
        extra : array_like or None
            E extra phases (rad), as in :meth:`constraints`, the same for every point.
        far : float or None
            Clearance (link lengths) above which a row is far (:meth:`constraints_and_jacobian`).
        """
        X = [np.asarray(x, dtype=float) for x in X]
        extra = np.zeros(0) if extra is None else np.asarray(extra, dtype=float)
        tau_c = self.tau_c
        Td, W, K = len(tau_c), self.windows, len(X)
        tau = np.concatenate([tau_c, extra])
        theta = self.family.shape_angles_batch(X, tau)  # (K, Td + E, N)
        jm = joint_limit_margin(theta, self.robot)
        rest = Td + np.arange(len(extra))  # the extra phases, each its own constraint
        s = self.optimizer
        above = (np.inf if far is None or not far > 0 or not CAP_FAR_WINDOWS  # a far row's value: just above far
                 else s.min_clearance_m + SAFETY_M + (far + max(1e-9 * far, 1e-9)) * self.robot.link_length_m)
        cw, kw = window_clearance(theta[:, :Td].reshape(K * Td, -1), self.robot, Td // W, above)  # window minima, where
        ce = clearance(theta[:, Td:], self.robot)
        E = np.broadcast_to(rest, (K, len(rest)))
        kj = np.concatenate([jm[:, :Td].reshape(K, W, Td // W).argmin(-1) + np.arange(W) * (Td // W), E], axis=1)
        kc = np.concatenate([kw.reshape(K, W) - (np.arange(K) * Td)[:, None], E], axis=1)
        cc = (np.concatenate([cw.reshape(K, W), ce.reshape(K, -1)], axis=1) - s.min_clearance_m - SAFETY_M
              ) / self.robot.link_length_m
        c = np.concatenate([np.take_along_axis(jm, kj, 1) - s.min_joint_margin - SAFETY_RAD, cc], axis=1)
        return [(c[k], _ConstraintJacobian(self, X[k], tau, theta[k], kj[k], kc[k], cc[k], far)) for k in range(K)]

    @property
    def exact_gradient(self) -> bool:
        """Whether the objective has the closed-form implicit-function gradient of
        :mod:`omegaturn.quasistatic.gradient` (isotropic Coulomb friction on the links)."""
        return has_exact_gradient(self.medium, self.solver)

    @functools.cached_property
    def gradient_path(self) -> str:
        """How the local runs differentiate the rotation: "exact" (closed form, isotropic Coulomb),
        "implicit" (the implicit-function gradient of any law solved on the body's elements, through
        the law's own Jacobian: :func:`~omegaturn.quasistatic.gradient.implicit_rotation_and_gradient_later`)
        or "fd" (central differences of the simulator), from ``optimizer.gradient``: "auto" takes
        the first that applies; "exact" and "implicit" require theirs. Decided once per problem
        (every evaluated point asks)."""
        mode = self.optimizer.gradient
        if mode == "fd":
            return "fd"
        if mode in ("auto", "exact") and self.exact_gradient:
            return "exact"
        if mode == "exact":
            raise InputError("gradient: 'exact' needs isotropic Coulomb friction (--medium coulomb) and "
                             "the compiled solver; use 'auto', 'implicit' or 'fd'")
        if has_implicit_gradient(self.medium, self.solver):
            return "implicit"
        if mode == "implicit":
            raise InputError("gradient: 'implicit' needs a law solved on the body's elements (not "
                             "isotropic Coulomb on the links, which has 'exact'); use 'auto' or 'fd'")
        return "fd"

    @property
    def use_exact_gradient(self) -> bool:
        """Whether the local runs use an implicit-function gradient ("exact" or "implicit" in
        :attr:`gradient_path`) rather than differences of the simulator."""
        return self.gradient_path != "fd"

    def rotation_and_gradient(self, x, tally: Tally) -> tuple[float, np.ndarray, bool]:
        """Rotation per cycle (rad) of ``family.gait(x)``, its exact gradient (D,) and convergence
        (requires :attr:`exact_gradient`); counted in ``tally`` as one simulated gait.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        tally : Tally
            Counter of simulated gaits, updated in place.
        """
        rot, ok, gradient = self.rotation_and_gradient_later(x, tally)
        return rot, gradient(), ok

    def rotation_and_gradient_later(self, x, tally: Tally):
        """:meth:`rotation_and_gradient` in two steps: (rotation, convergence, a callable that
        returns the gradient, the same numbers, when asked for); counted in ``tally`` as one gait.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        tally : Tally
            Counter of simulated gaits, updated in place.
        """
        out = self.rotations_and_gradients_later([x], [tally])[0]
        if isinstance(out, Failure):
            raise out
        return out

    def rotations_and_gradients_later(self, X, tallies) -> list:
        """:meth:`rotation_and_gradient_later` of K points, each counted in its own tally: for each
        (rotation, convergence, gradient callable), or the :class:`Failure` it raised. The exact
        path solves the gaits in one call of the compiled kernel (each gait on its own: the same
        numbers as one by one), the implicit path in one call of the balance, and their gradient
        callables are :class:`~.derivatives.LaterGradient` s, whose items their batch's class
        also takes together (``SolvedCycles.gradients``, ``ImplicitCycles.gradients``).

        Parameters
        ----------
        X : sequence of array_like
            K parameter vectors, each of shape (D,).
        tallies : sequence of Tally
            One counter per point, updated in place.
        """
        out, todo = [], []
        for x, tally in zip(X, tallies):
            tally.n += 1
            x = np.asarray(x, dtype=float)
            try:
                self.family.check(x)  # validate the candidate
            except InputError as e:
                out.append(Failure(f"a candidate is not a valid gait: {e}"))
                continue
            todo.append(len(out))
            out.append(x)
        if not todo:
            return out
        th, dth, J, dJ = self.family.angle_jacobian_batch([out[i] for i in todo], _grid(self.solver.n_steps, True))
        cycles = (ImplicitCycles(th, dth, self.robot, self.medium, self.solver) if self.gradient_path == "implicit"
                  else SolvedCycles(th, dth, self.robot, self.solver))
        for k, i in enumerate(todo):
            out[i] = (float(cycles.rotation[k]), bool(cycles.converged[k]), LaterGradient(cycles, k, J[k], dJ[k]))
        return out

    def rotation(self, gaits, tally: Tally) -> tuple[np.ndarray, np.ndarray]:
        """Rotation per cycle (K,) rad and convergence flags (K,) of ``gaits``; counted in ``tally``.

        Parameters
        ----------
        gaits : sequence of Gait
            K gaits to simulate.
        tally : Tally
            Counter of simulated gaits, updated in place.
        """
        tally.n += len(gaits)
        rot, ok = rotation_per_cycle(list(gaits), self.robot, self.medium, self.solver)
        return np.atleast_1d(rot), np.atleast_1d(ok)

    def verify(self, x) -> tuple[bool, dict]:
        """The fine check of ``x``: (requirements met, margins dict in degrees and metres), once per point
        (a search asks again; the memo is no field: not in equality or cache keys).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        x = np.asarray(x, dtype=float)
        memo = self.__dict__.setdefault("_verified", {})
        if (key := x.tobytes()) not in memo:
            m = gait_margins(self.family.gait(x), self.robot, n_phase=self.optimizer.verify_samples)
            memo[key] = (bool(m.joint_limit_margin >= self.optimizer.min_joint_margin
                              and m.clearance >= self.optimizer.min_clearance_m), m.to_dict())
        return memo[key][0], dict(memo[key][1])

    def shrink_to_feasible(self, X, *, verify: bool = False):
        """Pull each point towards its neutral point until the phase-sampled constraints hold.

        Returns the new points (K, D) and a mask of those that became feasible. ``verify`` checks
        the fine phase grid instead (slower; used for the final candidates).

        Parameters
        ----------
        X : array_like
            Points, shape (K, D).
        verify : bool
            Check the fine phase grid instead of the phase samples.
        """
        X = np.array(X, dtype=float)
        lam = np.concatenate([[1.0], np.linspace(0.95, 0.05, 19)])
        out, ok = X.copy(), np.zeros(len(X), dtype=bool)
        if not verify:  # the points themselves in one batch, then the shrunk ones
            if len(X):
                ok = self.feasible(X)
                self._shrink_batched(X, lam, out, ok)
            return out, ok
        for i, x in enumerate(X):
            z = self.family.neutral(x)
            for c in [x] if z is None else [z + l * (x - z) for l in lam]:
                if self.verify(c)[0]:
                    out[i], ok[i] = c, True
                    break
        return out, ok

    def _shrink_batched(self, X, lam, out, ok, chunk: int = 4):
        """For each infeasible ``X[i]``, the first ``lam`` (in order) whose shrunk point passes the
        phase-sampled constraints, into ``out`` and ``ok``: all points' candidates ``chunk``
        factors at a time in one batch (the same answer as one by one, in fewer calls)."""
        todo = [(i, z) for i in np.flatnonzero(~ok) if (z := self.family.neutral(X[i])) is not None]
        for a in range(1, len(lam), chunk):
            if not todo:
                break
            ls = lam[a:a + chunk]
            cands = [z + l * (X[i] - z) for i, z in todo for l in ls]
            C = self.feasible(np.asarray(cands)).reshape(len(todo), len(ls))
            left = []
            for (i, z), row in zip(todo, C):
                j = np.flatnonzero(row)
                if len(j):
                    out[i], ok[i] = z + ls[j[0]] * (X[i] - z), True
                else:
                    left.append((i, z))
            todo = left

    def pull_back(self, x, x_safe, *, iters: int = 24, lo: float = 0.0):
        """Largest step from ``x_safe`` towards ``x`` that passes :meth:`verify`, searched in
        [lo, 1] by bisection (``x_safe`` must pass when ``lo`` is 0). Returns (point, step); step
        == lo when nothing above ``lo`` was found. 24 halvings place the step to 6e-8 of
        ``1 - lo`` (each costs one fine check, ~5 ms; 40 placed it to 1e-12 for nothing).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        x_safe : array_like
            A point that passes :meth:`verify` (when ``lo`` is 0), shape (D,).
        iters : int
            Bisection steps.
        lo : float
            Smallest step searched, in [0, 1].
        """
        x, x_safe = np.asarray(x, dtype=float), np.asarray(x_safe, dtype=float)
        if self.verify(x)[0]:
            return x, 1.0
        if lo > 0 and not self.verify(x_safe + lo * (x - x_safe))[0]:
            return x, lo
        hi = 1.0
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.verify(x_safe + mid * (x - x_safe))[0] else (lo, mid)
        return x_safe + lo * (x - x_safe), lo

    def violated_phases(self, x) -> np.ndarray:
        """Phases where a margin has a (refined) local minimum below half the search's safety
        margin, each with a few neighbours (a quarter of a fine step apart), so that the next
        solve cannot slip the same brief event just beside the added phase.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        s, robot = self.optimizer, self.robot
        tau = phase_grid(s.verify_samples)
        g = self.family.gait(np.asarray(x, dtype=float))
        jm, cl = phase_margins(g.angles(tau), robot)
        out = []
        for v, f, req, safety in (
                (jm, lambda t: joint_limit_margin(g.angles(t), robot), s.min_joint_margin, SAFETY_RAD),
                (cl, lambda t: clearance(g.angles(t), robot), s.min_clearance_m, SAFETY_M)):
            vals, phases = zoom_minima(f, v, tau, n_minima=6)
            out.append(phases[vals - req < 0.5 * safety])
        p = np.concatenate(out)
        d = 0.25 * (tau[1] - tau[0]) * np.arange(-2, 3)
        return np.mod((p[:, None] + d[None, :]).ravel(), 2 * np.pi)
