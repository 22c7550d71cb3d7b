"""Settings of the quasi-static solver and its one error type.

:class:`SolverSettings` holds the resolution and tolerances of :mod:`omegaturn.quasistatic`;
:class:`NotConvergedError` is what a caller gets when it asks an unconverged result for a number.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from .._validate import InputError, NotConvergedError, check_choice, check_int, check_real

__all__ = ["GRAVITY", "SolverSettings", "NotConvergedError", "schedule_of", "stage_schedule",
           "schedule_arrays"]

#: Gravitational acceleration (m/s^2) turning link masses into normal loads.
GRAVITY = 9.81




@dataclass(frozen=True)
class SolverSettings:
    """Resolution and tolerances of the quasi-static model.

    Parameters
    ----------
    n_steps : int
        Time steps per gait cycle (midpoint rule on SE(2)). The default, 64, keeps the rotation per
        cycle within 0.1 deg of the fine-resolution limit for the example gaits
        (``tests/test_convergence.py``; 64 and 512 steps differ by about 1e-3 deg for the omega turn).
        :func:`~omegaturn.quasistatic.simulate` starts here and doubles it while the body turns by
        more than ``max_step_turn`` in one step (see ``refine``).
    max_step_turn : float
        Largest body rotation in one time step (rad) for a resolved result; default 10 deg. The
        midpoint rule's error grows like the square of the turn per step: 26 deg per step (a
        48-joint omega turn at 64 steps) is 0.26 deg off per cycle, 6.5 deg per step 0.002 deg;
        the example gaits turn at most 4.3 deg per step at 64 steps.
    max_step_joint : float
        Largest change of any joint angle in one time step (rad) for a resolved result; default 30
        deg. The rotation alone does not show a coarse step where the body does not turn: the
        example serpenoid at 4 steps per cycle (49.5 deg of joint motion per step) moves 20 % less
        than at 1024, at 8 steps (26.8 deg) 0.7 % more, at 16 (13.4 deg) 0.9 % less; the example
        offset turn at 8 steps (34.4 deg) 1.2 % less, at 16 (17.2 deg) 1.2 % more; the example
        omega turn moves 12.7 deg per step at the default 64.
    resolution_tol : float
        Largest change of the rotation per cycle from ``n_steps`` to ``2 n_steps`` for a resolved
        result of :func:`~omegaturn.quasistatic.simulate` (rad), or 1e-3 of the rotation if that is
        larger; default 0.1 deg. The step limits alone let kinks of the Coulomb and granular
        connections through: random gaits turning 1.7 to 6.8 deg per step were 0.15 to 0.59 deg
        off (up to 24 %) and marked resolved; the example gaits change by at most 0.058 deg from
        64 to 128 steps (the omega turn in the granular and anisotropic media).
    refine : bool
        Let :func:`~omegaturn.quasistatic.simulate` double ``n_steps`` (up to ``max_steps``) until
        ``max_step_turn`` and ``max_step_joint`` hold and the rotation per cycle agrees with the one
        at twice the steps (``resolution_tol``; the result is the coarser of the two); when False,
        or at ``max_steps``, a coarser result is returned marked ``resolved = False`` with a
        message (without ``refine`` the agreement is not checked).
    max_steps : int
        Upper limit of the refinement.
    n_quad : int
        Gauss-Legendre points per link where the friction is integrated by quadrature: every law
        other than isotropic Coulomb, the head frame, and the "compiled" and "numpy" backends. With
        Coulomb friction the quadrature error dominates (the integrand has a kink where an element's
        velocity passes through zero): 12 points are within 0.06 deg for the example gaits.
        The default Coulomb path integrates along each link in closed form and ignores it.
    tol : float
        Relative force/torque residual below which a time step counts as converged.
    max_iter : int
        Newton iterations per smoothing stage (the last stage gets three times as many).
    eps_stages : tuple of float
        Smoothing speeds for direction-only laws, relative to the body's speed scale; the last one
        is the final accuracy (the solution error is of that order).
    frame : {"mean", "head"}
        Body frame in which the balance is solved: centre of mass with the mass-weighted mean link
        orientation (default), or the head link. The results do not depend on it (tested).
    backend : {"auto", "exact", "compiled", "numpy"}
        "auto" (= "exact" for isotropic Coulomb friction in the mean frame): the friction
        integrated in closed form along each link (no quadrature error), on the compiled kernel or,
        while a process has not loaded numba and for its first 4096 time steps, on the kernel's
        numpy twin (one command's simulation then skips numba's one-second load; the polished
        answers agree to about 1e-13, see :func:`~omegaturn.quasistatic.cycle_twists`);
        "compiled": compiled kernel on the Gauss points; "numpy": the vectorized numpy path on the
        Gauss points (the reference, and the path of every other law).
    """

    n_steps: int = 64
    n_quad: int = 12
    tol: float = 1e-7
    max_iter: int = 12
    eps_stages: tuple[float, ...] = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
    frame: str = "mean"
    backend: str = "auto"
    max_step_turn: float = math.radians(10.0)
    max_step_joint: float = math.radians(30.0)
    refine: bool = True
    max_steps: int = 4096
    resolution_tol: float = math.radians(0.1)

    def __post_init__(self):
        object.__setattr__(self, "n_steps", check_int("n_steps", self.n_steps, 4, 100000))
        object.__setattr__(self, "n_quad", check_int("n_quad", self.n_quad, 1, 64))
        object.__setattr__(self, "tol", check_real("tol", self.tol, 0.0, 1e-2, lo_open=True))
        object.__setattr__(self, "max_iter", check_int("max_iter", self.max_iter, 1, 1000))
        stages = tuple(float(e) for e in self.eps_stages)
        if not stages or any(not (0 < e < 1) for e in stages):
            raise InputError("eps_stages: each value must lie in (0, 1)")
        object.__setattr__(self, "eps_stages", stages)
        check_choice("frame", self.frame, ("mean", "head"))
        check_choice("backend", self.backend, ("auto", "numpy", "compiled", "exact"))
        object.__setattr__(self, "max_step_turn",
                           check_real("max_step_turn", self.max_step_turn, 0.0, math.pi, lo_open=True))
        object.__setattr__(self, "max_step_joint",
                           check_real("max_step_joint", self.max_step_joint, 0.0, 2 * math.pi, lo_open=True))
        if not isinstance(self.refine, bool):
            raise InputError("refine: must be true or false")
        object.__setattr__(self, "max_steps", check_int("max_steps", self.max_steps, 4, 100000))
        object.__setattr__(self, "resolution_tol",
                           check_real("resolution_tol", self.resolution_tol, 0.0, math.pi, lo_open=True))

    def resolution_limit(self, rotation: float) -> float:
        """The largest change of a rotation per cycle of ``rotation`` (rad) between ``n`` and ``2 n``
        steps for a resolved result: ``resolution_tol``, or 1e-3 of the rotation if larger (rad).

        Parameters
        ----------
        rotation : float
            Rotation per cycle (rad).
        """
        return max(self.resolution_tol, 1e-3 * abs(rotation))

    def under_resolved(self, turn: float, joint: float, n_steps: int, change: float | None = None,
                       rotation: float = 0.0) -> str | None:
        """Why a converged result at ``n_steps`` per cycle is too coarse (the body turns more than
        ``max_step_turn``, or a joint moves more than ``max_step_joint``, in one step, or its
        rotation per cycle changed by more than :meth:`resolution_limit` from half the steps), or None.

        Parameters
        ----------
        turn : float
            Largest body rotation in one time step (rad).
        joint : float
            Largest change of a joint angle in one time step (rad).
        n_steps : int
            Time steps per cycle of the result.
        change : float, optional
            Change of the rotation per cycle from ``n_steps / 2`` steps (rad); None: not checked.
        rotation : float
            The rotation per cycle (rad), for the relative part of the limit.
        """
        if turn > self.max_step_turn:
            return (f"the body turns {math.degrees(turn):.1f} deg in one of the {n_steps} time steps per "
                    f"cycle (limit {math.degrees(self.max_step_turn):.1f} deg)")
        if joint > self.max_step_joint:
            return (f"a joint moves {math.degrees(joint):.1f} deg in one of the {n_steps} time steps per "
                    f"cycle (limit {math.degrees(self.max_step_joint):.1f} deg)")
        if change is not None and change > self.resolution_limit(rotation):
            return (f"the rotation per cycle changes by {math.degrees(change):.3g} deg from {n_steps // 2} to "
                    f"{n_steps} time steps per cycle (limit {math.degrees(self.resolution_limit(rotation)):.3g} deg)")
        return None


def schedule_of(stages, tol, max_iter):
    """The smoothing-stage schedule shared by every solver path (numpy and compiled).

    Stage ``k`` smooths direction-only laws at ``eps[k] = stages[k]`` times the problem's speed
    scale and stops at the relative residual ``rtol[k]``: ``10 eps[k]`` for the intermediate stages
    (they only need to land in the next stage's basin) and ``0.1 tol`` for the last one, which gets
    ``iters[k] = 4 max_iter`` Newton iterations instead of ``max_iter``.

    Parameters
    ----------
    stages : sequence of float
        Smoothing speeds, relative to the problem's speed scale, largest first.
    tol : float
        Final relative force/torque residual.
    max_iter : int
        Newton iterations per intermediate stage.

    Returns
    -------
    eps, rtol : tuple of float, one per stage.
    iters : tuple of int, one per stage.
    """
    st = tuple(float(e) for e in stages)
    n = len(st)
    rtol = tuple(0.1 * float(tol) if k == n - 1 else 10.0 * e for k, e in enumerate(st))
    iters = tuple(int(max_iter) * (4 if k == n - 1 else 1) for k in range(n))
    return st, rtol, iters


def stage_schedule(settings: SolverSettings):
    """:func:`schedule_of` the settings' ``eps_stages``, ``tol`` and ``max_iter``.

    Parameters
    ----------
    settings : SolverSettings
        The solver settings.

    Returns
    -------
    eps, rtol : tuple of float
        Smoothing and stopping residual of each stage.
    iters : tuple of int
        Newton iterations of each stage.
    """
    return schedule_of(settings.eps_stages, settings.tol, settings.max_iter)


def schedule_arrays(stages, tol, max_iter):
    """:func:`schedule_of` as contiguous arrays (float, float, int64) for the compiled kernels.

    Parameters
    ----------
    stages : sequence of float
        Smoothing speeds, relative to the problem's speed scale, largest first.
    tol : float
        Final relative force/torque residual.
    max_iter : int
        Newton iterations per intermediate stage.

    Returns
    -------
    eps, rtol : ndarray of float, shape (S,)
        Smoothing and stopping residual of each stage.
    iters : ndarray of int64, shape (S,)
        Newton iterations of each stage.
    """
    return _schedule_arrays(tuple(float(e) for e in stages), float(tol), int(max_iter))


@functools.lru_cache(maxsize=64)
def _schedule_arrays(stages, tol, max_iter):
    """:func:`schedule_arrays` of hashable arguments, built once (read-only: the kernels only read
    them, and every solve asks)."""
    import numpy as np
    eps, rtol, iters = schedule_of(stages, tol, max_iter)
    out = np.array(eps), np.array(rtol), np.array(iters, dtype=np.int64)
    for a in out:
        a.flags.writeable = False
    return out
