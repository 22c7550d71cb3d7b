"""The time resolution of one simulated cycle: :func:`solve_resolved` doubles the steps per cycle
until the body turns at most ``max_step_turn`` and a joint moves at most ``max_step_joint`` per
step, and the rotation per cycle agrees with the one at twice the steps (``resolution_tol``):
the step limits alone let kinks of the Coulomb and granular connections through.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..gaits.base import phase_grid
from .se2 import compose_steps, se2_exp_steps

__all__ = ["solve_resolved", "max_joint_step"]


def _solve_at(gait, robot, law, solver, cycle_twists):
    """Body velocities of one cycle at ``solver.n_steps`` (by ``cycle_twists``, the solver's entry
    point), the largest turn and joint motion of a step (rad) and the rotation per cycle (rad; NaN
    unless converged)."""
    n = solver.n_steps
    tau_mid = phase_grid(n, midpoints=True)
    bv, _ = cycle_twists(*gait.angles_and_rates(tau_mid), robot, law, solver, gait.support(tau_mid))
    turn = float(np.max(np.abs(bv.xi[:, 2]))) * 2 * np.pi / n
    joint = max_joint_step(gait.angles(np.arange(n + 1) * (2 * np.pi / n)))
    rot = float(compose_steps(se2_exp_steps(bv.xi, 2 * np.pi / n))[-1, 2]) if bv.converged.all() else math.nan
    return bv, turn, joint, rot


def solve_resolved(gait, robot, law, solver, cycle_twists):
    """Body velocities of one cycle at ``solver.n_steps``, doubled (when ``solver.refine``, up to
    ``solver.max_steps``) until the body turns at most ``solver.max_step_turn`` and a joint moves at
    most ``solver.max_step_joint`` per step, and then until the rotation per cycle agrees with the
    one at twice the steps (``solver.resolution_limit``): the coarser of the two is returned.

    Parameters
    ----------
    gait : Gait
        The gait.
    robot : Robot
        The robot.
    law : ForceLaw
        The medium.
    solver : SolverSettings
        Where to start (``n_steps``) and the limits.
    cycle_twists : callable
        :func:`omegaturn.quasistatic.cycle_twists` (passed in: it lives in the module that uses
        this one).

    Returns
    -------
    tuple
        ``(BodyVelocity, solver actually used, max turn per step (rad), max joint motion per step
        (rad), rotation per cycle (rad), change of the rotation from half the steps (rad) where that
        comparison failed at max_steps, else None)``.
    """
    bv, turn, joint, rot = _solve_at(gait, robot, law, solver, cycle_twists)
    change = None
    while bv.converged.all() and np.isfinite(turn) and solver.refine and 2 * solver.n_steps <= solver.max_steps:
        fine = replace(solver, n_steps=2 * solver.n_steps)
        bv2, turn2, joint2, rot2 = _solve_at(gait, robot, law, fine, cycle_twists)
        change = None
        if solver.under_resolved(turn, joint, solver.n_steps) is None:  # the step limits hold: compare
            if not bv2.converged.all():
                break  # nothing to compare with: the coarser result stands, unchecked
            change = abs(math.remainder(rot2 - rot, 2 * math.pi))
            if change <= solver.resolution_limit(rot):
                return bv, solver, turn, joint, rot, None
        bv, solver, turn, joint, rot = bv2, fine, turn2, joint2, rot2
    return bv, solver, turn, joint, rot, change


def max_joint_step(theta) -> float:
    """Largest change of a joint angle between consecutive samples (rad).

    Parameters
    ----------
    theta : ndarray, shape (K+1, N)
        Joint angles at the ends of ``K`` time steps.
    """
    theta = np.asarray(theta, dtype=float)
    return float(np.max(np.abs(np.diff(theta, axis=0)))) if theta.shape[0] > 1 and theta.size else 0.0
