"""The default resolution is converged (issue: within 0.1 deg of the fine-resolution limit)."""

import numpy as np
import pytest

from omegaturn.io import load_gait
from omegaturn.media import Viscous
from omegaturn.quasistatic import SolverSettings, rotation_per_cycle, simulate

EXAMPLES = ["omega_turn", "offset_turn", "serpenoid"]


@pytest.mark.parametrize("name", EXAMPLES)
def test_default_resolution_is_within_a_tenth_of_a_degree(name, examples_dir):
    gait, robot = load_gait(examples_dir / f"{name}.json")
    default, ok = rotation_per_cycle(gait, robot, solver=SolverSettings())
    # Reference: 8x the time steps of the default, and friction by 48-point quadrature per link
    # (independent of the default's closed-form link integration).
    fine, ok_f = rotation_per_cycle(gait, robot, solver=SolverSettings(n_steps=512, n_quad=48,
                                                                         backend="compiled"))
    assert ok and ok_f
    # 0.1 deg: the accuracy the issue asks of the defaults (a tenth of the paper's smallest std).
    assert abs(np.degrees(default - fine)) < 0.1


def test_time_step_convergence_rotation_spectral_displacement_second_order(examples_dir):
    # With a smooth force law (viscous) the quadrature along the links is exact enough that the
    # time-step error shows alone. (Under Coulomb friction the kink of |v| along a link makes the
    # quadrature error dominate; see the test above.) The rotation per cycle is the sum of the
    # steps' turning rates at their midpoints, the midpoint rule of a smooth periodic function
    # over its period: its error falls faster than any power of the step (measured: 4.8e-3 deg at
    # 16 steps, 2.4e-7 at 32, below 1e-12 at 64). The displacement composes the steps in SE(2),
    # which does not commute: second order (measured ratios 4.00 and 4.01 per halving).
    gait, robot = load_gait(examples_dir / "omega_turn.json")
    law = Viscous(1.0, 2.0)
    r = {n: np.degrees(rotation_per_cycle(gait, robot, law, SolverSettings(n_steps=n, n_quad=4))[0])
         for n in (16, 32, 64, 1024)}
    e16, e32, e64 = (abs(r[n] - r[1024]) for n in (16, 32, 64))
    # Spectral: one halving cuts the error by far more than a power law of order 4 would (16);
    # at 64 steps it is at rounding (1e-12 deg, a thousand times the 1e-15 relative of a sum
    # of 64 terms of about one degree).
    assert e16 > 1e-4 and e16 / e32 > 1e3 and e64 < 1e-9
    d = {n: simulate(gait, robot, law, SolverSettings(n_steps=n, n_quad=4)) for n in (64, 128, 256, 4096)}
    assert all(d[n].solver.n_steps == n for n in d)  # no refinement: each at its own step
    e = [abs(d[n].displacement_m_per_cycle - d[4096].displacement_m_per_cycle) for n in (64, 128, 256)]
    # Second order: halving the step cuts the error by 4; 3.5 to 4.5 leaves room for the
    # reference's own error (1/256 of e64) and the next order's term.
    assert e[0] > 1e-7 and 3.5 < e[0] / e[1] < 4.5 and 3.5 < e[1] / e[2] < 4.5


# Two gaits of a review (2026-12-25, random draws) whose rotation per cycle the step limits alone
# left 0.15 deg (24 %) and 0.59 deg off, marked resolved: the connection kinks (Coulomb, granular).
_KINKED = {
    "granular-8": (dict(n_joints=8, k_f=0.7701930100448224, k_o=1.5822325102911226, a_f=0.42028345798058075,
                        gamma=0.31024187555895566, phi_f=-0.08899906526957402, A_o=0.5336927006094001,
                        phi_o=2.7271758421328762, psi=-0.8934991306479332), "granular", 0.7791),
    "coulomb-16": (dict(n_joints=16, k_f=0.579372836918, k_o=1.7024966076378099, a_f=0.768056733620941,
                        gamma=0.8540090713418452, phi_f=-2.8229745511235587, A_o=0.20319605002813107,
                        phi_o=-1.1435196331453783, psi=-2.4333709073271734), None, 30.734),
}


@pytest.mark.parametrize("case", sorted(_KINKED))
def test_a_resolved_rotation_agrees_with_twice_the_steps(case):
    """simulate() also doubles the steps until the rotation per cycle agrees with the one at twice
    the steps (SolverSettings.resolution_tol, 0.1 deg): then the result is within 0.1 deg of the
    fine limit (1024 steps: converged to 0.01 deg for both, measured), or it says it is not."""
    from omegaturn import Robot, TwoWave
    from omegaturn.media import parse_medium
    params, medium, coarse_deg = _KINKED[case]
    gait, robot, law = TwoWave(**params), Robot(n_joints=params["n_joints"]), parse_medium(medium)
    at64, ok = rotation_per_cycle(gait, robot, law, SolverSettings())
    assert ok and np.degrees(at64) == pytest.approx(coarse_deg, abs=1e-3)  # what was reported before
    fine, ok = rotation_per_cycle(gait, robot, law, SolverSettings(n_steps=1024))
    res = simulate(gait, robot, law)
    assert ok and res.resolved and res.solver.n_steps > 64
    assert abs(res.rotation_deg_per_cycle - np.degrees(fine)) < 0.1  # 0.059 and 0.085 deg here
    capped = simulate(gait, robot, law, SolverSettings(max_steps=res.solver.n_steps))  # not allowed to agree
    assert not capped.resolved and "the rotation per cycle changes by" in capped.message
