"""The constrained turning problem: objective, constraints and the fine feasibility check.

A :class:`Problem` is immutable and picklable (a family, a robot, a medium and two settings), so
it travels to worker processes by value. It holds no counter: every function that simulates gaits
adds what it simulated to a :class:`Tally` owned by its caller (one per local run, created where
that run executes), and the engine returns the counts in its results.

Constraints at every instant are enforced in two stages:

* during the search, on a dense phase grid (``phase_samples * OVERSAMPLE`` phases in
  ``constraint_windows`` windows, each window's minimum one constraint, plus the phases an exchange
  step adds; fewer, wider windows keep SLSQP's subproblem small), with
  small safety margins ``SAFETY_RAD`` / ``SAFETY_M`` so that the optimum also passes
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
from ..quasistatic.gradient import (has_exact_gradient, has_implicit_gradient, implicit_rotation_and_gradient_later,
                                    rotation_and_gradient_later)
from ..robot import Robot, joint_limit_margin
from ._clearance_grad import clearance_and_gradient
from .parameters import GaitFamily
from .settings import OptimizeSettings

__all__ = ["Problem", "Tally", "Failure", "SAFETY_RAD", "SAFETY_M", "OVERSAMPLE"]

#: Safety margins added to the requirements while searching on the phase grid, so that the optimum
#: also passes the fine check between grid phases (0.006 deg and 0.1 mm).
SAFETY_RAD = 1e-4
SAFETY_M = 1e-4
#: Dense constraint phases per constraint window (see :meth:`Problem.constraints`).
OVERSAMPLE = 4
#: Step (rad) of the central differences of the clearance in joint space (geometry only).
CLEARANCE_FD_STEP = 1e-7
#: Clearance constraints above this (link lengths, 7 cm for the default robot) get no gradient in
#: the local runs (see :meth:`Problem.constraints_and_jacobian`).
FAR_CLEARANCE = 0.5


def clearance_gradient(th, robot: Robot) -> np.ndarray:
    """d clearance / d theta (M, N) of shapes ``th`` (M, N): exact (:mod:`._clearance_grad`), central
    differences (step ``CLEARANCE_FD_STEP``) where the closest pair penetrates.

    Parameters
    ----------
    th : ndarray, shape (M, N)
        Joint angles (rad).
    robot : Robot
        The robot (link lengths and widths).
    """
    _, dc, pen = clearance_and_gradient(th, robot.lengths, robot.widths)
    if pen.any():
        N, h = th.shape[-1], CLEARANCE_FD_STEP
        E = np.eye(N) * h
        t = th[pen]
        cs = clearance(np.concatenate([t[:, None, :] + E, t[:, None, :] - E], 1), robot)
        dc[pen] = (cs[:, :N] - cs[:, N:]) / (2 * h)
    return dc


@functools.lru_cache(maxsize=16)
def _grid(n: int, midpoints: bool) -> np.ndarray:
    """:func:`~omegaturn.gaits.base.phase_grid`, computed once per size (read only)."""
    g = phase_grid(n, midpoints=midpoints)
    g.setflags(write=False)
    return g


def _binding_joint(theta, robot: Robot) -> np.ndarray:
    """Index of the joint that sets the joint-limit margin at each instant (..., N) -> (...,):
    the extreme joint for a uniform robot, the one of smallest ``theta_max_i - |theta_i|`` else."""
    if robot.joint_limits is None:
        return np.abs(theta).argmax(-1)
    return (robot.limits - np.abs(theta)).argmin(-1)


class Failure(RuntimeError):
    """A force balance did not converge (or a gait could not be built) at a point we needed."""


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
        With ``far`` (link lengths), clearance rows whose value exceeds it get a
        zero row instead (the local runs pass :data:`FAR_CLEARANCE`: such a constraint is far
        from active, SLSQP's subproblem treats it as inactive, and a step that breaks it anyway is
        caught by the line search, which evaluates the constraints themselves).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        extra : array_like or None
            E extra phases (rad), as in :meth:`constraints`.
        far : float or None
            Clearance (link lengths) above which a row's gradient is set to zero (see above).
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
            Clearance (link lengths) above which a row's gradient is set to zero.
        """
        x = np.asarray(x, dtype=float)
        extra = np.zeros(0) if extra is None else np.asarray(extra, dtype=float)
        tau_c = self.tau_c
        Td, W = len(tau_c), self.windows
        tau = np.concatenate([tau_c, extra])
        theta = self.family.shape_angles(x, tau)
        jm = joint_limit_margin(theta, self.robot)
        rest = Td + np.arange(len(extra))  # the extra phases, each its own constraint
        kj = np.concatenate([jm[:Td].reshape(W, Td // W).argmin(-1) + np.arange(W) * (Td // W), rest])
        cw, kw = window_clearance(theta[:Td], self.robot, Td // W)  # window minima and where
        kc = np.concatenate([kw, rest])
        cl = np.concatenate([cw, clearance(theta[Td:], self.robot)])
        s = self.optimizer
        cc = (cl - s.min_clearance_m - SAFETY_M) / self.robot.link_length_m

        def jacobian():
            # At the phases that set the constraints only (the same numbers as the Jacobian's rows
            # at every phase: elementwise in the phase).
            J = self.family.jacobian_at(x, tau, np.concatenate([kj, kc]))
            Jj, Jc = J[:, :len(kj)], J[:, len(kj):]
            i = _binding_joint(theta[kj], self.robot)
            gj = -np.sign(theta[kj, i])[:, None] * Jj[:, np.arange(len(kj)), i].T  # (W+E, D)
            near = np.ones(len(kc), dtype=bool) if far is None else cc <= far
            dc = clearance_gradient(theta[kc[near]], self.robot)  # (M, N)
            gc = np.zeros((len(kc), J.shape[0]))
            gc[near] = np.einsum("mn,dmn->md", dc, Jc[:, near, :])
            return np.concatenate([gj, gc / self.robot.link_length_m])

        return np.concatenate([jm[kj] - s.min_joint_margin - SAFETY_RAD, cc]), jacobian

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
        tally.n += 1
        x = np.asarray(x, dtype=float)
        try:
            self.family.check(x)  # validate the candidate
        except InputError as e:
            raise Failure(f"a candidate is not a valid gait: {e}") from None
        th, dth, J, dJ = self.family.angle_jacobian(x, _grid(self.solver.n_steps, True))
        if self.gradient_path == "implicit":
            rot, ok, gradient = implicit_rotation_and_gradient_later(th, dth, self.robot, self.medium, self.solver)
        else:
            rot, ok, gradient = rotation_and_gradient_later(th, dth, self.robot, self.solver)
        return rot, ok, lambda: gradient(J, dJ)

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
        """The fine check of ``x``: (requirements met, margins dict in degrees and metres).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        g = self.family.gait(np.asarray(x, dtype=float))
        m = gait_margins(g, self.robot, n_phase=self.optimizer.verify_samples)
        ok = (m.joint_limit_margin >= self.optimizer.min_joint_margin
              and m.clearance >= self.optimizer.min_clearance_m)
        return bool(ok), m.to_dict()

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
        out = X.copy()
        ok = np.zeros(len(X), dtype=bool)
        if not verify and len(X):  # the points themselves in one batch, then the shrunk ones
            ok = self.constraints(self.gaits(X)).min(axis=-1) >= 0
            self._shrink_batched(X, lam, out, ok)
            return out, ok
        for i, x in enumerate(X):
            if ok[i]:
                continue
            z = self.family.neutral(x)
            cands = [x] if z is None else [z + l * (x - z) for l in lam]
            if verify:
                for c in cands:
                    if self.verify(c)[0]:
                        out[i], ok[i] = c, True
                        break
                continue
            C = self.constraints(self.gaits(cands)).min(axis=-1)
            j = np.flatnonzero(C >= 0)
            if len(j):
                out[i], ok[i] = cands[j[0]], True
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
            C = self.constraints(self.gaits(cands)).min(axis=-1).reshape(len(todo), len(ls)) >= 0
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
        if self.verify(x)[0]:
            return np.asarray(x, dtype=float), 1.0
        x, x_safe = np.asarray(x, dtype=float), np.asarray(x_safe, dtype=float)
        if lo > 0 and not self.verify(x_safe + lo * (x - x_safe))[0]:
            return x, lo
        hi = 1.0
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            if self.verify(x_safe + mid * (x - x_safe))[0]:
                lo = mid
            else:
                hi = mid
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
