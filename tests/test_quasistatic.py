"""Physics checks of the quasi-static model: invariants, symmetries, closed forms, exact solves."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from omegaturn import Robot, Serpenoid, TwoWave, simulate
from omegaturn.gaits import mirror, phase_grid, reverse
from omegaturn.media import AnisotropicCoulomb, Coulomb, ForceLaw, Viscous
from omegaturn.quasistatic import (BodyElements, NotConvergedError, SolverSettings, body_elements,
                                   rotation_per_cycle, solve_body_velocity)

ROBOT = Robot()
OMEGA = TwoWave.example()
FAST = SolverSettings(n_steps=48, n_quad=6)

two_wave_params = st.tuples(
    st.floats(0.0, 0.8), st.floats(0.0, 1.5), st.floats(-3.1, 3.1),  # a_f, gamma, phi_f
    st.floats(0.0, 0.8), st.floats(-3.1, 3.1), st.floats(-3.1, 3.1),  # A_o, phi_o, psi
    st.sampled_from([0.0, 0.5, 1.0, 1.5]))  # k_o


def _gait(p):
    a_f, gamma, phi_f, A_o, phi_o, psi, k_o = p
    return TwoWave(8, 1.5, k_o, a_f, gamma, phi_f, A_o, phi_o, psi)


@settings(max_examples=15, deadline=None)
@given(two_wave_params)
def test_mirror_and_time_reversal_negate_rotation(p):
    g = _gait(p)
    rot, ok = rotation_per_cycle([g, mirror(g), reverse(g)], ROBOT, solver=FAST)
    assert ok.all()
    # Mirror symmetry is exact in the discretization (every element velocity mirrors): 1e-9 deg.
    assert np.degrees(rot[1]) == pytest.approx(-np.degrees(rot[0]), abs=1e-6)
    # Time reversal flips every velocity; the midpoint grid maps onto itself, so the discrete
    # motion reverses up to the solver tolerance (relative residual 1e-7): 1e-5 deg.
    assert np.degrees(rot[2]) == pytest.approx(-np.degrees(rot[0]), abs=1e-5)


def test_time_reversal_reverses_the_whole_motion():
    fwd = simulate(OMEGA, ROBOT)
    bwd = simulate(reverse(OMEGA), ROBOT)
    assert bwd.rotation_deg_per_cycle == pytest.approx(-fwd.rotation_deg_per_cycle, abs=1e-5)
    assert bwd.displacement_bl_per_cycle == pytest.approx(fwd.displacement_bl_per_cycle, rel=1e-5)


@pytest.mark.parametrize("law_a,law_b", [(Coulomb(mu=0.05), Coulomb(mu=3.0)),
                                         (AnisotropicCoulomb(0.1, 0.2, 0.3), AnisotropicCoulomb(0.5, 1.0, 1.5)),
                                         (Viscous(1.0, 2.0), Viscous(10.0, 20.0))])
def test_friction_scale_invariance(law_a, law_b):
    # Under the quasi-static assumption the motion does not depend on the friction scale (paper,
    # section Experiment): every force scales with it. Differences are solver-tolerance level.
    ra, oka = rotation_per_cycle(OMEGA, ROBOT, law_a, FAST)
    rb, okb = rotation_per_cycle(OMEGA, ROBOT, law_b, FAST)
    assert oka and okb
    assert np.degrees(ra) == pytest.approx(np.degrees(rb), abs=1e-5)


def test_mass_scale_invariance():
    heavy = ROBOT.with_(link_mass_kg=5.0)
    assert rotation_per_cycle(OMEGA, heavy, solver=FAST)[0] == pytest.approx(
        rotation_per_cycle(OMEGA, ROBOT, solver=FAST)[0], abs=1e-9)


@pytest.mark.parametrize("gait", [OMEGA, Serpenoid.example(), TwoWave(8, 1.5, 0.0, 0.5, 0.5, 0.3, 0.3, 1.0, 2.0)])
def test_body_frame_independence(gait):
    # Same discretization in both frames (Gauss points): only the frame differs.
    mean = simulate(gait, ROBOT, solver=SolverSettings(n_steps=128, frame="mean", backend="compiled"))
    head = simulate(gait, ROBOT, solver=SolverSettings(n_steps=128, frame="head", backend="numpy"))
    # The shape repeats each cycle, so the net rotation is the same in any body-fixed frame; the
    # integration paths differ only by the discretization of each frame's own path: 1e-4 deg.
    assert head.rotation_deg_per_cycle == pytest.approx(mean.rotation_deg_per_cycle, abs=1e-4)
    # The centre-of-mass displacement differs by the midpoint rule's O(h^2) error of the two
    # frames' paths; at 128 steps that is below 1e-3 body lengths.
    assert head.displacement_bl_per_cycle == pytest.approx(mean.displacement_bl_per_cycle, abs=1e-3)


def test_frame_difference_in_displacement_shrinks_with_the_time_step():
    def gap(n):
        a = simulate(OMEGA, ROBOT, solver=SolverSettings(n_steps=n, n_quad=4, frame="mean", backend="compiled"))
        b = simulate(OMEGA, ROBOT, solver=SolverSettings(n_steps=n, n_quad=4, frame="head"))
        return abs(a.displacement_bl_per_cycle - b.displacement_bl_per_cycle)
    # Second-order integrator: doubling the steps must cut the gap by clearly more than half.
    assert gap(128) < 0.5 * gap(64)


def test_no_joint_motion_no_motion():
    still = Serpenoid(8, k=1.5, A=0.0, kappa=np.radians(30))
    res = simulate(still, ROBOT, cycles=2)
    assert res.converged
    assert np.all(res.xi == 0.0)
    assert res.rotation_deg_per_cycle == 0.0
    assert res.displacement_bl_per_cycle == 0.0


def _elements():
    tau = phase_grid(16, midpoints=True)
    return body_elements(OMEGA.angles(tau), OMEGA.rates(tau), ROBOT, n_quad=5)


def test_viscous_against_exact_linear_solve():
    law = Viscous(c_t=1.0, c_n=3.0)
    el = _elements()
    got = solve_body_velocity(el, law, SolverSettings())
    assert got.converged.all()
    # Independent exact solve: sum_j G_j^T C_j (G_j xi + u_j) = 0 assembled with explicit matrices.
    for k in range(el.p.shape[0]):
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for p, u, t, w in zip(el.p[k], el.u[k], el.t[k], el.w[k]):
            n = np.array([-t[1], t[0]])
            C = w * (1.0 * np.outer(t, t) + 3.0 * np.outer(n, n))
            G = np.array([[1, 0, -p[1]], [0, 1, p[0]]])
            A += G.T @ C @ G
            b += G.T @ C @ u
        exact = np.linalg.solve(A, -b)
        # Newton on a quadratic is exact in one step; the tolerance is rounding: 1e-9 relative.
        assert got.xi[k] == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_coulomb_solution_minimizes_frictional_power():
    el = _elements()
    sol = solve_body_velocity(el, Coulomb(), SolverSettings())
    assert sol.converged.all()
    for k in range(el.p.shape[0]):
        def power(xi):
            v = np.column_stack([xi[0] - xi[2] * el.p[k, :, 1], xi[1] + xi[2] * el.p[k, :, 0]]) + el.u[k]
            return np.sum(el.w[k] * np.linalg.norm(v, axis=1))
        ref = minimize(power, np.zeros(3), method="Nelder-Mead",
                       options=dict(xatol=1e-10, fatol=1e-12, maxiter=20000))
        # The solver's velocity is at least as good as an independent derivative-free minimizer of
        # the exact (unsmoothed) power, to 1e-8 relative, and lies close to its minimizer.
        assert power(sol.xi[k]) <= ref.fun * (1 + 1e-8)
        assert sol.xi[k] == pytest.approx(ref.x, abs=2e-4 * np.abs(ref.x).max())


def test_rigid_shape_velocity_closed_form():
    # If every element's shape velocity is one rigid motion eta of the body frame (u_j = G(p_j) eta),
    # the ground stops the body exactly: xi = -eta, every element at rest (any law).
    el = _elements()
    eta = np.array([0.3, -0.2, 0.7])
    u = np.stack([eta[0] - eta[2] * el.p[..., 1], eta[1] + eta[2] * el.p[..., 0]], -1)
    el2 = BodyElements(el.p, u, el.t, el.w, el.frame_angle, el.frame_origin, el.mean_angle)
    for law in (Coulomb(), AnisotropicCoulomb(), Viscous()):
        xi = solve_body_velocity(el2, law, SolverSettings()).xi
        assert xi == pytest.approx(np.broadcast_to(-eta, xi.shape), abs=1e-6)


def test_isotropic_limit_of_anisotropic_law():
    iso = rotation_per_cycle(OMEGA, ROBOT, Coulomb(0.3), SolverSettings(n_steps=48, n_quad=6, backend="numpy"))[0]
    ani = rotation_per_cycle(OMEGA, ROBOT, AnisotropicCoulomb(0.3, 0.3, 0.3), FAST)[0]
    assert np.degrees(ani) == pytest.approx(np.degrees(iso), abs=1e-5)


def test_compiled_and_numpy_backends_agree():
    gaits = [OMEGA, Serpenoid.example(), TwoWave(8, 1.5, 0.5, 0.4, 0.8, 1.0, 0.4, -1.0, 0.5)]
    a, oka = rotation_per_cycle(gaits, ROBOT, solver=SolverSettings(n_steps=48, n_quad=6, backend="numpy"))
    b, okb = rotation_per_cycle(gaits, ROBOT, solver=SolverSettings(n_steps=48, n_quad=6, backend="compiled"))
    assert oka.all() and okb.all()
    # Same minimization, different iteration order (warm starts): solutions agree to the
    # final smoothing accuracy (1e-6 of the speed scale) -> far below 1e-5 deg.
    assert np.degrees(a) == pytest.approx(np.degrees(b), abs=1e-5)


def test_exact_link_integration_is_the_quadrature_limit():
    # The default Coulomb path integrates |v| along each link in closed form; Gauss quadrature
    # converges to it (slowly, the integrand has kinks): 0.1 deg at 6 points, < 0.01 deg at 48.
    exact = rotation_per_cycle(OMEGA, ROBOT, solver=SolverSettings(n_steps=48))[0]
    errs = [abs(np.degrees(rotation_per_cycle(OMEGA, ROBOT, solver=SolverSettings(
        n_steps=48, n_quad=q, backend="compiled"))[0] - exact)) for q in (6, 48)]
    assert errs[1] < 0.01 and errs[1] < errs[0]


def test_batch_equals_single():
    gaits = [OMEGA, OMEGA.replace(psi=0.3), OMEGA.replace(k_o=0.5)]
    batch, _ = rotation_per_cycle(gaits, ROBOT, solver=FAST)
    single = [rotation_per_cycle(g, ROBOT, solver=FAST)[0] for g in gaits]
    assert batch == pytest.approx(single, abs=1e-12)


class _Wind(ForceLaw):
    """A constant force on every element, whatever its velocity: no velocity balances it."""

    NAME = "wind"
    convex = False

    def forces(self, v, t, w, *, smooth, jacobian=False):
        F = np.zeros_like(v)
        F[..., 0] = w
        return (F, np.zeros(v.shape + (2,))) if jacobian else F


def test_non_convergence_is_reported_not_returned():
    res = simulate(OMEGA, ROBOT, _Wind(), solver=SolverSettings(n_steps=16))
    assert not res.converged
    assert "did not converge at 16 of 16" in res.message
    assert res.metrics()["rotation_deg_per_cycle"] is None
    with pytest.raises(NotConvergedError):
        res.rotation_deg_per_cycle


def test_multiple_cycles_repeat_the_first():
    res = simulate(OMEGA, ROBOT, solver=FAST, cycles=3)
    T = FAST.n_steps
    per_cycle = np.diff(res.heading[::T])
    assert per_cycle == pytest.approx(np.full(3, np.radians(res.rotation_deg_per_cycle)), abs=1e-12)


@pytest.mark.parametrize("frame", ["mean", "head"])
def test_compiled_elements_agree_with_the_numpy_twin(frame, monkeypatch):
    """``body_elements`` runs a compiled kernel (``_elements_kernel``) unless the caller brings its
    own kinematics; the numpy version is the reference. Same formulas in the same order: they agree
    to rounding (1e-13 of quantities of order one), for a batch of gaits, a robot with unequal
    links and masses, and partial support."""
    from omegaturn.quasistatic import elements as E
    from omegaturn.robot import chain_kinematics
    rng = np.random.default_rng(3)
    robots = (ROBOT, Robot(n_joints=5, link_lengths_m=[0.10, 0.20, 0.15, 0.12, 0.10, 0.30],
                           link_masses_kg=[1.0, 2.0, 1.0, 3.0, 1.0, 2.0]))
    for robot in robots:
        th = rng.normal(size=(3, 16, robot.n_joints))
        dth = rng.normal(size=th.shape)
        for support in (None, rng.uniform(size=(3, 16, robot.n_links))):
            fast = E._compiled(th, dth, robot, 7, support, frame, E.GRAVITY)
            ref = body_elements(th, dth, robot, n_quad=7, support=support, frame=frame,
                                kin=chain_kinematics(th, robot, dth))  # own kinematics: the numpy path
            for name in ("p", "u", "t", "w", "frame_angle", "frame_origin", "mean_angle"):
                a, b = getattr(fast, name), getattr(ref, name)
                assert a.shape == b.shape, name
                assert np.abs(a - b).max() <= 1e-13 * max(1.0, np.abs(b).max()), name
    if E._use_kernel((E.KERNEL_MIN_SHAPES, 8)):  # a large batch without kinematics of its own gets the kernel
        def refuse(*a, **k):
            raise AssertionError("numpy path taken")
        monkeypatch.setattr(E, "_numpy", refuse)
        big = np.zeros((E.KERNEL_MIN_SHAPES, robots[0].n_joints))
        body_elements(big, big, robots[0], n_quad=3, frame=frame)
