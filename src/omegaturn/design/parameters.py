"""The parameter vector <-> gait map of each optimizable family (names, bounds, neutral point).

The search engine (:mod:`.search`) sees a gait family as a flat vector ``x`` (D,) in SI units
(radians for angles). A :class:`GaitFamily` says what every slot means -- by name, never by a magic
index -- and carries:

* ``names``: the order of the vector (e.g. :data:`TWO_WAVE_PARAMS`);
* ``bounds`` / ``sample_bounds``: the search box and the box of the random starts (D pairs);
* the *neutral point* of a vector: the same gait with its ``AMPLITUDES`` set to zero (a straight,
  still body, feasible for every robot), towards which infeasible starts are shrunk;
* ``PHASES``: the slots wrapped to (-pi, pi] on output.

Families are frozen dataclasses: picklable by value, so the engine can hand them to worker
processes through :func:`omegaturn._jobs.run_jobs` (a lambda could not travel). :class:`CallableFamily`
wraps a plain ``x -> Gait`` callable for callers that have one (it runs serially unless the callable
itself pickles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from .._registry import Registry
from .._validate import InputError, check_int
from ..gaits import Offset
from ..gaits.base import Gait
from ..robot import Robot

__all__ = ["GaitFamily", "OffsetFamily", "CallableFamily", "FAMILIES", "TWO_WAVE_PARAMS"]

#: Order of the parameter vector of the two-wave template (radians for angles).
TWO_WAVE_PARAMS = ("a_f", "gamma", "phi_f", "A_o", "phi_o", "psi")

#: Step (in parameter units) of the central differences of a family's joint angles when it has no
#: closed-form derivative (:meth:`GaitFamily.angle_jacobian`).
ANGLE_FD_STEP = 1e-6

#: Families the ``optimize`` command can search, by name.
FAMILIES = Registry("family")


def _box(name: str, pairs) -> tuple[tuple[float, float], ...]:
    """Validated bounds as a tuple of (lo, hi) pairs (hashable, frozen)."""
    try:
        b = np.asarray(pairs, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected D pairs (lo, hi) of numbers") from None
    if b.ndim != 2 or b.shape[1] != 2 or not np.all(np.isfinite(b)) or np.any(b[:, 1] < b[:, 0]):
        raise InputError(f"{name}: expected D pairs (lo, hi) of finite numbers with lo <= hi")
    return tuple((float(lo), float(hi)) for lo, hi in b)


class GaitFamily:
    """A parameter vector <-> gait map (see the module docstring). Subclasses are frozen
    dataclasses with fields ``bounds`` and ``sample_bounds`` and implement :meth:`gait`."""

    NAMES: ClassVar[tuple[str, ...]] = ()
    AMPLITUDES: ClassVar[tuple[str, ...]] = ()
    PHASES: ClassVar[tuple[str, ...]] = ()
    bounds: tuple
    sample_bounds: tuple

    def _check_boxes(self):
        object.__setattr__(self, "bounds", _box("bounds", self.bounds))
        sb = self.bounds if self.sample_bounds is None else self.sample_bounds
        object.__setattr__(self, "sample_bounds", _box("sample_bounds", sb))
        for name, box in (("bounds", self.bounds), ("sample_bounds", self.sample_bounds)):
            if len(box) != len(self.names):
                raise InputError(f"{name}: expected {len(self.names)} pairs (one per parameter "
                                 f"{', '.join(self.names)}), got {len(box)}")

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, in vector order."""
        return self.NAMES

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def box(self) -> np.ndarray:
        """Search box (D, 2)."""
        return np.asarray(self.bounds, dtype=float)

    @property
    def sample_box(self) -> np.ndarray:
        """Random-start box (D, 2)."""
        return np.asarray(self.sample_bounds, dtype=float)

    def gait(self, x) -> Gait:
        """The gait of the parameter vector ``x`` (D,) (SI units).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        raise NotImplementedError

    def angles(self, gaits, tau) -> np.ndarray:
        """Joint angles (K, T, N) of K gaits of this family at phases ``tau`` (T,).

        Parameters
        ----------
        gaits : sequence of Gait
            K gaits of this family.
        tau : array_like
            Phases, shape (T,) (rad).
        """
        return np.stack([g.angles(tau) for g in gaits])

    def angles_at(self, X, tau) -> np.ndarray:
        """:meth:`angles` of the gaits of K points ``X`` (K, D) at phases ``tau`` (T,); raises
        :class:`~omegaturn._validate.InputError` for a point that is not a valid gait (families
        with a compiled form compute them without building the gaits, the same numbers).

        Parameters
        ----------
        X : array_like
            Parameter vectors, shape (K, D).
        tau : array_like
            Phases, shape (T,) (rad).
        """
        return self.angles([self.gait(np.asarray(x, dtype=float)) for x in X], tau)

    def check(self, x) -> None:
        """Raise :class:`~omegaturn._validate.InputError` where ``x`` is not a valid gait of this
        family, as :meth:`gait` does (the default builds the gait; families override it cheaply).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        self.gait(x)

    def neutral(self, x) -> np.ndarray | None:
        """The neutral point of ``x``: the ``AMPLITUDES`` set to zero (a straight body).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        z = np.array(x, dtype=float)
        for n in self.AMPLITUDES:
            z[self.names.index(n)] = 0.0
        return z

    def wrap(self, x) -> np.ndarray:
        """``x`` with the ``PHASES`` wrapped to (-pi, pi] (the form written to gait files).

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        """
        x = np.array(x, dtype=float)
        for n in self.PHASES:
            k = self.names.index(n)
            x[k] = math.remainder(x[k], 2 * np.pi)
        return x

    def vector(self, gait) -> np.ndarray:
        """The parameter vector (D,) of a gait of this family (inverse of :meth:`gait`).

        Parameters
        ----------
        gait : Gait
            A gait of this family.
        """
        return np.array([float(getattr(gait, n)) for n in self.names])

    def shape_angles_batch(self, X, tau) -> np.ndarray:
        """:meth:`shape_angles` of K points, stacked (K, T, N) (the same numbers; families with a
        compiled form compute them in one call).

        Parameters
        ----------
        X : sequence of array_like
            K parameter vectors, each of shape (D,).
        tau : array_like
            Phases, shape (T,) (rad).
        """
        return np.stack([self.shape_angles(x, tau) for x in X])

    def jacobian_at_batch(self, X, tau, rows) -> np.ndarray:
        """:meth:`jacobian_at` of K points, each at its own phases ``tau[rows[k]]``, stacked
        (K, D, R, N) (the same numbers; families with a compiled form compute them in one call).

        Parameters
        ----------
        X : sequence of array_like
            K parameter vectors, each of shape (D,).
        tau : array_like
            Phases, shape (T,) (rad).
        rows : (K, R) array_like of int
            Indices into ``tau``, one row per point.
        """
        return np.stack([self.jacobian_at(x, tau, r) for x, r in zip(X, rows)])

    def angle_jacobian_batch(self, X, tau):
        """:meth:`angle_jacobian` of K points, stacked: theta, dtheta (K, T, N), J, dJ (K, D, T, N)
        (the same numbers; families with a compiled form compute them in one call).

        Parameters
        ----------
        X : sequence of array_like
            K parameter vectors, each of shape (D,).
        tau : array_like
            Phases, shape (T,) (rad).
        """
        parts = [self.angle_jacobian(x, tau) for x in X]
        return tuple(np.stack([p[j] for p in parts]) for j in range(4))

    def shape_angles(self, x, tau) -> np.ndarray:
        """Joint angles (T, N) of ``gait(x)`` at the phases ``tau`` (T,), the same numbers as
        :meth:`angle_jacobian`'s.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        tau : array_like
            Phases, shape (T,) (rad).
        """
        return self.gait(np.asarray(x, dtype=float)).angles_and_rates(tau)[0]

    def jacobian_at(self, x, tau, rows) -> np.ndarray:
        """:meth:`angle_jacobian`'s ``J`` (D, R, N) at the phases ``tau[rows]`` only.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        tau : array_like
            Phases, shape (T,) (rad).
        rows : array_like of int
            Indices into ``tau``, shape (R,).
        """
        return self.angle_jacobian(x, np.asarray(tau, dtype=float)[np.asarray(rows, dtype=int)], rates=False)[2]

    def angle_jacobian(self, x, tau, *, rates: bool = True):
        """Joint angles and rates (T, N) at ``tau`` and their derivatives (D, T, N) with respect to
        ``x``: central differences of the gait's angles (geometry only, step ``ANGLE_FD_STEP``,
        error about 1e-10 rad per unit parameter; one-sided at the box's bounds); families with a
        closed form override this.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (D,) (SI units: rad for angles).
        tau : array_like
            Phases, shape (T,) (rad).
        rates : bool
            False skips the rates and their derivatives (returned as None).
        """
        x = np.asarray(x, dtype=float)
        theta, dtheta = self.gait(x).angles_and_rates(tau)
        lo, hi = self.box[:, 0], self.box[:, 1]
        J, dJ = [], []
        for e in np.eye(len(x)):  # one-sided at the bounds (where the gait may not exist beyond)
            xp, xm = np.minimum(x + ANGLE_FD_STEP * e, hi), np.maximum(x - ANGLE_FD_STEP * e, lo)
            span = max(float((xp - xm) @ e), 1e-300)
            ap, bp = self.gait(xp).angles_and_rates(tau)
            am, bm = self.gait(xm).angles_and_rates(tau)
            J.append((ap - am) / span)
            dJ.append((bp - bm) / span)
        return theta, dtheta, np.array(J), np.array(dJ)


@dataclass(frozen=True)
class OffsetFamily(GaitFamily):
    """Offset turns (eq. 5) of fixed N and k: x = (A, kappa); neutral point the straight body.

    Parameters
    ----------
    n_joints : int
        Number of joints N.
    k : float
        Spatial frequency.
    bounds : tuple of (float, float)
        Search box, one ``(lo, hi)`` per coordinate (rad for angles).
    sample_bounds : tuple of (float, float), optional
        Box of the random starts (default ``bounds``).
    """

    n_joints: int
    k: float
    bounds: tuple
    sample_bounds: tuple | None = None

    NAMES: ClassVar = ("A", "kappa")
    AMPLITUDES: ClassVar = ("A", "kappa")

    def __post_init__(self):
        object.__setattr__(self, "n_joints", check_int("joints", self.n_joints, 2, 200))
        self._check_boxes()

    @classmethod
    def for_robot(cls, robot: Robot, *, k: float) -> "OffsetFamily":
        """A in [0, theta_max], kappa in [-theta_max, theta_max], with ``theta_max`` the smallest
        joint limit also for per-joint limits: every joint of the offset turn swings through
        ``kappa +- A`` over a cycle, so a gait is feasible exactly when ``A + |kappa|`` is within
        every joint's limit, and this box is the tight one around that set.

        Parameters
        ----------
        robot : Robot
            The robot (its smallest joint limit ``theta_max``).
        k : float
            Spatial frequency of the serpenoid (waves on the body).
        """
        tm = robot.theta_max
        return cls(robot.n_joints, k, bounds=((0.0, tm), (-tm, tm)))

    def gait(self, x) -> Offset:
        return Offset(self.n_joints, k=self.k, A=float(x[0]), kappa=float(x[1]))


@dataclass(frozen=True)
class CallableFamily(GaitFamily):
    """A family from a plain callable ``make(x) -> Gait`` (the form :func:`.maximize_turning` also
    accepts). ``neutral`` is None (infeasible starts are dropped), a (D,) point, or a callable
    ``x -> (D,)``. Picklable only when ``make`` (and ``neutral``) are.

    Parameters
    ----------
    make : callable
        ``make(x) -> Gait`` for a point ``x`` of shape (D,).
    bounds : tuple of (float, float)
        Search box, one ``(lo, hi)`` per coordinate (rad for angles).
    sample_bounds : tuple of (float, float), optional
        Box of the random starts (default ``bounds``).
    neutral_point : None, array_like of shape (D,), or callable
        Where infeasible random starts are shrunk towards (None: they are dropped).
    """

    make: Callable
    bounds: tuple
    sample_bounds: tuple | None = None
    neutral_point: object = None

    def __post_init__(self):
        if not callable(self.make):
            raise InputError(f"make_gait: expected a callable x -> Gait, got {type(self.make).__name__}")
        object.__setattr__(self, "bounds", _box("bounds", self.bounds))
        self._check_boxes()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"x{k}" for k in range(len(self.bounds)))

    def gait(self, x) -> Gait:
        return self.make(np.asarray(x, dtype=float))

    def neutral(self, x) -> np.ndarray | None:
        z = self.neutral_point
        if z is None:
            return None
        if callable(z):
            return np.asarray(z(np.asarray(x, dtype=float)), dtype=float)
        return np.asarray(z, dtype=float)
