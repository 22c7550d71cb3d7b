"""The two-wave template (eq. (1) with eq. (4)) as a gait family: its search and start boxes, and
its angles and their exact derivatives with respect to the six parameters, compiled
(:mod:`._two_wave_kernel`), for one point or a batch of points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import check_int, check_real
from ..gaits import TwoWave
from ..gaits.two_wave import fixed_wave_terms, two_wave_angles
from ..robot import Robot
from ._two_wave_kernel import two_wave_jacobian, two_wave_jacobians
from .parameters import FAMILIES, TWO_WAVE_PARAMS, GaitFamily

__all__ = ["TwoWaveFamily", "two_wave_bounds"]


def two_wave_bounds(robot: Robot, optimizer=None):
    """Search box and random-start box (6, 2) of :data:`TWO_WAVE_PARAMS` for a robot (rad).

    Amplitude scales up to ``min(pi, 2 theta_max)`` (a_f) and ``min(pi, theta_max)`` (A_o, whose
    wave reaches 2 A_o); phases within +-2 pi in the search (wrapped to (-180, 180] deg on output)
    and +-pi for the starts; ``|gamma| <= optimizer.gamma_max`` (default 3).

    Per-joint limits: the two waves add up differently at each joint, so a joint of a large limit
    can take amplitudes a joint of a small limit cannot. The search box uses the *largest* limit
    (it contains every gait the robot's per-joint constraint allows; the optimizer's constraint
    then holds each joint to its own limit), the random starts the *smallest* (starts that are
    more often feasible). A uniform robot gets the box of its ``theta_max``, bit for bit.

    Parameters
    ----------
    robot : Robot
        The robot (its joint limits, :attr:`~omegaturn.robot.Robot.limits`).
    optimizer : OptimizeSettings, optional
        Settings (their ``gamma_max``).

    Returns
    -------
    search, sample : ndarray, shape (6, 2)
        Lower and upper bounds of each parameter (rad for angles).
    """
    tm, big = robot.theta_max, float(np.max(robot.limits))  # smallest and largest limit
    g = 3.0 if optimizer is None else optimizer.gamma_max
    search = np.array([[0, min(np.pi, 2 * big)], [-g, g], [-2 * np.pi, 2 * np.pi],
                       [0, min(np.pi, big)], [-2 * np.pi, 2 * np.pi], [-2 * np.pi, 2 * np.pi]])
    sample = np.array([[0, min(np.pi, tm)], [-min(g, 1.5), min(g, 1.5)], [-np.pi, np.pi],
                       [0, min(np.pi, tm)], [-np.pi, np.pi], [-np.pi, np.pi]])
    return search, sample


#: Allowed ranges (2, 6) of :data:`TWO_WAVE_PARAMS` in SI units, as :class:`~omegaturn.gaits.TwoWave`
#: validates them.
_TWO_WAVE_RANGE = np.array([{p.name: p for p in TwoWave.PARAMS}[n].si_range for n in TWO_WAVE_PARAMS]).T

@FAMILIES.register("two-wave")
@dataclass(frozen=True)
class TwoWaveFamily(GaitFamily):
    """Two-wave gaits (eq. 1 with eq. 4) of fixed N, k_f, k_o; x ordered as :data:`TWO_WAVE_PARAMS`.

    Parameters
    ----------
    n_joints : int
        Number of joints N.
    k_f, k_o : float
        Spatial frequencies of the forward and the omega wave.
    bounds : tuple of (float, float)
        Search box, one ``(lo, hi)`` per coordinate (rad for angles).
    sample_bounds : tuple of (float, float), optional
        Box of the random starts (default ``bounds``).
    """

    n_joints: int
    k_f: float
    k_o: float
    bounds: tuple
    sample_bounds: tuple | None = None

    NAMES: ClassVar = TWO_WAVE_PARAMS
    AMPLITUDES: ClassVar = ("a_f", "A_o")
    PHASES: ClassVar = ("phi_f", "phi_o", "psi")

    def __post_init__(self):
        object.__setattr__(self, "n_joints", check_int("joints", self.n_joints, 3, 200))
        object.__setattr__(self, "k_f", check_real("k_f", self.k_f, 0.0, 10.0))
        object.__setattr__(self, "k_o", check_real("k_o", self.k_o, 0.0, 10.0))
        self._check_boxes()

    @classmethod
    def for_robot(cls, robot: Robot, *, k_f: float, k_o: float, optimizer=None) -> "TwoWaveFamily":
        """The family with the boxes of :func:`two_wave_bounds` for ``robot`` (``optimizer``: an
        OptimizeSettings for ``gamma_max``).

        Parameters
        ----------
        robot : Robot
            The robot (joint limit and number of joints set the boxes).
        k_f, k_o : float
            Spatial frequencies of the forward and omega waves (waves on the body).
        optimizer : OptimizeSettings or None
            Settings whose ``gamma_max`` bounds gamma (None: the defaults).
        """
        search, sample = two_wave_bounds(robot, optimizer)
        return cls(robot.n_joints, k_f, k_o, bounds=search, sample_bounds=sample)

    def gait(self, x) -> TwoWave:
        return TwoWave(self.n_joints, self.k_f, self.k_o, *map(float, x))

    def check(self, x) -> None:
        """As :meth:`GaitFamily.check`: a vector of six numbers inside the ranges the gait validates
        (:attr:`~omegaturn.gaits.base.Param.si_range`) passes without building the gait (N, k_f and
        k_o were checked with the family); anything else gets the gait's own error.

        Parameters
        ----------
        x : array_like
            Parameter vector, shape (6,) (SI units: rad for angles).
        """
        v = np.asarray(x, dtype=float)
        if not (v.shape == (6,) and bool(np.all((v >= _TWO_WAVE_RANGE[0]) & (v <= _TWO_WAVE_RANGE[1])))):
            self.gait(x)

    def shape_angles(self, x, tau) -> np.ndarray:
        """Joint angles (T, N) at ``tau``: :meth:`angle_jacobian`'s, computed alone (the same numbers).

        Parameters
        ----------
        x : (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        """
        return self._compiled(x, tau, jacobian=False)[0]

    def jacobian_at(self, x, tau, rows) -> np.ndarray:
        """:meth:`angle_jacobian`'s ``J`` at the phases ``tau[rows]`` only (the same numbers).

        Parameters
        ----------
        x : (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        rows : (R,) array_like of int, indices into ``tau``
        """
        return self._compiled(x, tau, rows=rows, theta=False)[1]

    def angles_at(self, X, tau) -> np.ndarray:
        """As :meth:`GaitFamily.angles_at`: the points checked as :meth:`check` does (one range
        test for the batch), the angles by :meth:`shape_angles_batch` (the gaits' numbers bit for
        bit; tested).

        Parameters
        ----------
        X : (K, 6) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        """
        X = np.asarray(X, dtype=float)
        lo, hi = _TWO_WAVE_RANGE
        if not (X.ndim == 2 and X.shape[1] == 6 and bool(np.all((X >= lo) & (X <= hi)))):
            for x in X:  # one range test for the batch; a point outside gets the gait's own error
                self.check(x)
        return self.shape_angles_batch(X, tau)

    def shape_angles_batch(self, X, tau) -> np.ndarray:
        """:meth:`shape_angles` of K points (K, T, N) in one compiled call (the same numbers).

        Parameters
        ----------
        X : sequence of (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        """
        tau = np.asarray(tau, dtype=float)
        return two_wave_jacobians(np.asarray(X, dtype=float), tau, *self._terms(tau), jacobian=False)[0]

    def angle_jacobian_batch(self, X, tau):
        """:meth:`angle_jacobian` of K points in one compiled call: theta, dtheta (K, T, N), J, dJ
        (K, 6, T, N) (the same numbers).

        Parameters
        ----------
        X : sequence of (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        """
        tau = np.asarray(tau, dtype=float)
        th, J, dth, dJ = two_wave_jacobians(np.asarray(X, dtype=float), tau, *self._terms(tau), rates=True)
        return th, dth, J, dJ

    def jacobian_at_batch(self, X, tau, rows) -> np.ndarray:
        """:meth:`jacobian_at` of K points, each at its own phases ``tau[rows[k]]``, in one
        compiled call: (K, 6, R, N) (the same numbers).

        Parameters
        ----------
        X : sequence of (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        rows : (K, R) array_like of int, indices into ``tau``
        """
        tau = np.asarray(tau, dtype=float)
        return two_wave_jacobians(np.asarray(X, dtype=float), tau, *self._terms(tau), rows=rows, theta=False)[1]

    def _terms(self, tau):
        return fixed_wave_terms(self.n_joints, self.k_f, self.k_o, tau[:, None])

    def _compiled(self, x, tau, **kw):
        """:func:`._two_wave_kernel.two_wave_jacobian` with the cached omega-wave terms of ``tau``."""
        tau = np.asarray(tau, dtype=float)
        jf, So, Co = fixed_wave_terms(self.n_joints, self.k_f, self.k_o, tau[:, None])
        return two_wave_jacobian(x, tau, jf, So, Co, **kw)

    def angle_jacobian(self, x, tau, *, rates: bool = True):
        """Joint angles, phase rates and their exact derivatives with respect to ``x``.

        Eq. (1) with eq. (4) differentiated by hand: with ``u_f = tau + psi + phi_f``,
        ``A_f = a_f (gamma + sin u_f)`` and ``A_o = A_o (1 + sin(tau + phi_o))``, ``theta_i = A_f sin p_f
        + A_o sin p_o`` and ``theta_i' = A_f' sin p_f + A_f cos p_f + A_o' sin p_o + A_o cos p_o``
        (``p_f = tau + psi + 2 pi k_f i / N``, ``p_o = tau + 2 pi k_o i / N``); ``psi`` moves every
        forward-wave term along ``tau_f``.

        Parameters
        ----------
        x : (6,) array_like, the parameters (:data:`TWO_WAVE_PARAMS`, rad)
        tau : (T,) array_like, phases (rad)
        rates : bool
            False skips the rates and their derivatives (returned as None): the constraints need
            the angles only.

        Returns
        -------
        theta, dtheta : (T, N); J, dJ : (6, T, N) d theta / dx and d theta' / dx.
        """
        th, J, dth, dJ = self._compiled(x, tau, rates=rates)  # as written above, compiled
        return th, dth, J, dJ

    def angles(self, gaits, tau) -> np.ndarray:
        """Two-wave gaits in one vectorized evaluation of :func:`omegaturn.gaits.two_wave.two_wave_angles`.

        Parameters
        ----------
        gaits : sequence of TwoWave
            K two-wave gaits.
        tau : array_like
            Phases, shape (T,) (rad).
        """
        if not gaits or not all(type(g) is TwoWave for g in gaits):
            return super().angles(gaits, tau)
        names = ("k_f", "k_o") + TWO_WAVE_PARAMS
        P = {n: np.array([[getattr(g, n)] for g in gaits]) for n in names}  # (K, 1) each
        return two_wave_angles(tau, n_joints=gaits[0].n_joints, **P)
