"""The force balance with granular RFT (no convex potential): convergence, paths, symmetries."""

import numpy as np
import pytest

from omegaturn.gaits import Offset, TwoWave, mirror, phase_grid, reverse
from omegaturn.media.rft import PRESETS, GranularRFT
from omegaturn.quasistatic import (NotConvergedError, SolverSettings, body_elements, cycle_twists,
                                   rotation_per_cycle, simulate, solve_body_velocity)
from omegaturn.robot import Robot, self_collision_clearance

ROBOT = Robot()
LAWS = {name: GranularRFT.from_preset(name) for name in PRESETS}


def random_feasible_gaits(n, seed):
    """Seeded random gaits of the studies' families, feasible under theta_max and self-collision."""
    rng = np.random.default_rng(seed)
    tau = phase_grid(64)
    out = []
    while len(out) < n:
        if rng.uniform() < 0.2:
            g = Offset(8, rng.uniform(0.5, 2.5), np.radians(rng.uniform(5, 80)), np.radians(rng.uniform(-40, 40)))
        else:
            k_f = rng.choice([1.0, 1.5, 2.0])
            g = TwoWave(8, k_f, rng.uniform(0, k_f), np.radians(rng.uniform(0, 70)), rng.uniform(-1.5, 1.5),
                        rng.uniform(-np.pi, np.pi), np.radians(rng.uniform(0, 50)), rng.uniform(-np.pi, np.pi),
                        rng.uniform(-np.pi, np.pi))
        th = g.angles(tau)
        if np.abs(th).max() <= ROBOT.theta_max and self_collision_clearance(th, ROBOT).min() >= 0:
            out.append(g)
    return out


GAITS = random_feasible_gaits(40, seed=11)


@pytest.mark.parametrize("name", list(PRESETS))
def test_converges_on_random_feasible_gaits(name):
    tm = phase_grid(64, midpoints=True)
    th = np.stack([g.angles(tm) for g in GAITS])
    dth = np.stack([g.rates(tm) for g in GAITS])
    bv, _ = cycle_twists(th, dth, ROBOT, LAWS[name], SolverSettings())
    # Every time step of every gait meets the relative residual 1e-7 (the caller's test).
    assert bv.converged.all(), f"{(~bv.converged).sum()} of {bv.converged.size} steps did not converge"
    assert bv.residual.max() <= 1e-7


def test_compiled_and_staged_paths_agree():
    """Warm-started compiled pass vs the staged, globalized numpy path: same solutions."""
    law = LAWS["glass-3mm-lp"]  # the most anisotropic preset (8.2), the hardest balance
    gaits = GAITS[:12]
    a, ok_a = rotation_per_cycle(gaits, ROBOT, law)
    b, ok_b = rotation_per_cycle(gaits, ROBOT, law, SolverSettings(backend="numpy"))
    assert ok_a.all() and ok_b.all()
    # Both meet the relative residual 1e-8 at the same smoothing: 1e-4 deg per cycle.
    assert np.max(np.abs(np.degrees(a - b))) < 1e-4


def test_globalization_solves_what_plain_newton_leaves():
    """A nearly straight, slowly rotating body (elements near zero velocity): the case that needs
    the local continuation of the staged path. Each step must converge from the Coulomb start."""
    g = TwoWave(8, 1.0, 0.328, np.radians(0.3), -1.394, 0.315, np.radians(3.79), -1.869, -1.048)
    law = LAWS["glass-3mm-lp"]
    s = SolverSettings(backend="numpy")
    tm = phase_grid(s.n_steps, midpoints=True)
    el = body_elements(g.angles(tm), g.rates(tm), ROBOT, n_quad=s.n_quad)
    bv, _ = cycle_twists(g.angles(tm), g.rates(tm), ROBOT, law, s)
    assert bv.converged.all()
    # Solving again from the staged solution stays there (a fixed point of the iteration): the
    # velocities move by less than the final smoothing accuracy (1e-6 of the speed scale).
    again = solve_body_velocity(el, law, s, xi0=bv.xi)
    assert again.converged.all()
    assert np.max(np.abs(again.xi - bv.xi)) <= 1e-6 * np.max(np.abs(bv.xi))


@pytest.mark.parametrize("name", list(PRESETS))
def test_mirror_and_time_reversal_negate_rotation(name):
    law = LAWS[name]
    g = TwoWave(8, 1.5, 1.0, np.radians(38), 0.14, np.radians(154), np.radians(45), np.radians(-149),
                np.radians(135))
    rot, ok = rotation_per_cycle([g, mirror(g), reverse(g)], ROBOT, law)
    assert ok.all()
    # Mirror: every element velocity and tangent reflects, and the law is mirror symmetric
    # (exact), so the solution reflects up to the solver tolerance: 1e-6 deg.
    assert rot[1] == pytest.approx(-rot[0], abs=np.radians(1e-6))
    # Time reversal: every shape velocity flips and the law is odd, so every body velocity flips;
    # the midpoint grid maps onto itself: up to the solver tolerance, 1e-5 deg.
    assert rot[2] == pytest.approx(-rot[0], abs=np.radians(1e-5))
    assert abs(np.degrees(rot[0])) > 10  # a real turn, not a trivial zero


def test_straight_serpenoid_swims_against_its_wave():
    """Lateral undulation in an anisotropic medium propels the body opposite to the wave travel
    (RFT's classic result); isotropic friction gives almost nothing. The serpenoid's wave
    theta_i = A sin(tau + 2 pi k i / N) travels from the tail (i = N) to the head (i = 1), so the
    body moves towards the tail, -x of the head frame."""
    from omegaturn.gaits import Serpenoid
    g = Serpenoid(8, 1.5, np.radians(40))
    res = simulate(g, ROBOT, LAWS["plastic-6mm"])
    iso = simulate(g, ROBOT, GranularRFT.isotropic())
    dx = res.com[-1, 0] - res.com[0, 0]
    assert dx < -0.02  # 0.08 m measured; at least a quarter of that
    assert abs(iso.com[-1, 0] - iso.com[0, 0]) < abs(dx) / 3


def test_unreachable_tolerance_is_reported_not_returned():
    g = GAITS[0]
    # Rounding leaves relative residuals of ~1e-17: 1e-30 cannot be met.
    res = simulate(g, ROBOT, LAWS["plastic-6mm"], SolverSettings(n_steps=8, n_quad=4, tol=1e-30))
    assert not res.converged
    assert "did not converge" in res.message
    with pytest.raises(NotConvergedError):
        _ = res.rotation_deg_per_cycle
    assert res.metrics()["rotation_deg_per_cycle"] is None


def test_still_body_does_not_move():
    g = TwoWave(8, 1.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    rot, ok = rotation_per_cycle([g], ROBOT, LAWS["plastic-6mm"])
    assert ok.all() and rot[0] == 0.0


def test_the_coulomb_starts_are_computed_where_the_kernel_needs_them_with_the_same_numbers():
    """The compiled pass warm-starts each step from the previous ones, so the isotropic Coulomb
    start (a full solve of its own) is computed first for each gait's first step only; a gait with
    a step that needed its own start is run again with all of them. Per gait the kernel depends on
    nothing else, so the numbers are the eager starts' bit for bit."""
    from omegaturn.quasistatic._nonconvex import warm_start
    from omegaturn.quasistatic.balance import _coulomb_starts
    s = SolverSettings()
    tm = phase_grid(64, midpoints=True)
    law = LAWS["glass-3mm-lp"]  # the most anisotropic preset: some gaits need a second pass
    el = body_elements(np.stack([g.angles(tm) for g in GAITS]), np.stack([g.rates(tm) for g in GAITS]), ROBOT,
                       n_quad=s.n_quad)
    start_of = _coulomb_starts(el, s)
    asked = []

    def counted(index):
        asked.append(index)
        return start_of(index)
    x_lazy, ok_lazy = warm_start(law, None, el, s, start_of=counted)
    x_eager, ok_eager = warm_start(law, start_of((slice(None),)), el, s)
    assert ok_lazy and ok_eager
    assert np.array_equal(x_lazy, x_eager)
    assert asked[0] == (slice(None), slice(0, 1))  # first: each gait's first step
    redone = len(asked[1][0]) if len(asked) > 1 else 0
    assert len(asked) == 2 and 1 <= redone < len(GAITS) / 4  # then the few gaits that needed more (4 of 40 here)
