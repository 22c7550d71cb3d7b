"""Exact gradients of the turning problem (issue 12) against finite differences of the simulator.

The rotation per cycle's gradient comes from the implicit function theorem on the convex Coulomb
dissipation (``omegaturn.quasistatic.gradient``); the constraints' Jacobian from eq. (1) + (4) and
the chain kinematics (``Problem.constraints_and_jacobian``).
"""

import numpy as np
import pytest

from omegaturn import Robot, SolverSettings
from omegaturn.design import OffsetFamily, OptimizeSettings, TwoWaveFamily
from omegaturn.design.problem import Problem, Tally
from omegaturn.gaits.base import phase_grid
from omegaturn.media import Coulomb, parse_medium
from omegaturn.quasistatic import rotation_per_cycle
from omegaturn.quasistatic.gradient import implicit_rotation_and_gradient_later, rotation_gradient

DEG = np.pi / 180
# A tight solver tolerance: the differences divide the solver's residual by the step, and a 1e-12
# residual keeps that noise (~1e-8 relative at h = 5e-5) far below the tolerance checked.
TIGHT = SolverSettings(tol=1e-12)


def richardson(f, x, h=1e-4):
    """Central differences of ``f`` (vector -> vector of K) at steps h and h/2, extrapolated
    (the h^2 truncation term removed, leaving O(h^4)): (K, D)."""
    out = []
    for s in (h, h / 2):
        out.append(np.array([(f(x + s * e) - f(x - s * e)) / (2 * s) for e in np.eye(len(x))]).T)
    return (4 * out[1] - out[0]) / 3


def problem(n_joints=8, k_f=1.5, k_o=1.0, theta_max=90 * DEG, solver=TIGHT, **kw):
    robot = Robot(n_joints=n_joints, theta_max=theta_max)
    fam = TwoWaveFamily.for_robot(robot, k_f=k_f, k_o=k_o)
    return Problem(fam, robot, Coulomb(), solver, OptimizeSettings(**kw))


@pytest.mark.parametrize("n_joints,k_f,k_o", [(8, 1.5, 1.0), (6, 1.0, 0.5), (7, 2.0, 0.0)])
def test_rotation_gradient_matches_finite_differences(n_joints, k_f, k_o):
    # relative 1e-6 of the gradient's size: the smooth case (O(h^4) truncation ~1e-9 and solver
    # noise ~1e-8); measured 1e-9 .. 3e-8.
    assert checked_against_differences(problem(n_joints, k_f, k_o), n_joints, 4, h=1e-4) >= 3


def checked_against_differences(pr, seed, n, h):
    """Gradients of ``n`` random gaits of ``pr`` against Richardson-extrapolated differences of the
    simulator (step ``h``), within 1e-6 of the gradient's size; returns how many converged."""
    rng = np.random.default_rng(seed)
    sb = pr.family.sample_box
    checked = 0
    for _ in range(n):
        x = rng.uniform(sb[:, 0], sb[:, 1])
        rot, g, ok = pr.rotation_and_gradient(x, Tally())
        if not ok:  # the tight residual is out of reach at this gait; nothing to compare
            continue
        r0, _ = rotation_per_cycle(pr.family.gait(x), pr.robot, pr.medium, pr.solver)
        assert rot == r0  # the same solve as the simulator's
        fd = richardson(lambda z: pr.rotation(pr.gaits([z]), Tally())[0], x, h=h)[0]
        assert np.abs(g - fd).max() <= 1e-6 * np.abs(g).max()
        checked += 1
    return checked


def test_gradient_of_every_parameter_is_used():
    # psi, the phase lag of eq. (4), enters only through tau_f: its derivative must not vanish.
    pr = problem()
    _, g, _ = pr.rotation_and_gradient(np.array([0.8, 0.3, 1.0, 0.6, -0.5, 2.0]), Tally())
    assert np.all(np.abs(g) > 1e-4)


def test_generic_family_angle_derivatives_feed_the_same_gradient():
    # The offset family has no closed-form angle derivatives (central differences of the angles,
    # accurate to ~1e-10), and the balance's derivative is still exact.
    robot = Robot(n_joints=6, theta_max=80 * DEG)
    fam = OffsetFamily.for_robot(robot, k=1.5)
    pr = Problem(fam, robot, Coulomb(), TIGHT, OptimizeSettings())
    x = np.array([0.7, 0.4])
    _, g, ok = pr.rotation_and_gradient(x, Tally())
    fd = richardson(lambda z: pr.rotation(pr.gaits([z]), Tally())[0], x)[0]
    assert ok and np.abs(g - fd).max() <= 1e-6 * np.abs(g).max()


def test_two_wave_angle_jacobian_is_the_derivative_of_the_template():
    pr = problem()
    tau = phase_grid(16, midpoints=True)
    x = np.array([0.7, 0.3, 1.1, 0.5, -0.4, 2.2])
    th, dth, J, dJ = pr.family.angle_jacobian(x, tau)
    a, b = pr.family.gait(x).angles_and_rates(tau)
    assert np.array_equal(th, a) and np.array_equal(dth, b)
    Jfd = richardson(lambda z: pr.family.gait(z).angles(tau).ravel(), x, h=1e-3)
    dJfd = richardson(lambda z: pr.family.gait(z).angles_and_rates(tau)[1].ravel(), x, h=1e-3)
    # O(h^4) = 1e-12 truncation, rounding ~1e-13 / 1e-3: agreement to 1e-9 rad
    assert np.abs(J.reshape(6, -1).T - Jfd).max() < 1e-9
    assert np.abs(dJ.reshape(6, -1).T - dJfd).max() < 1e-9


def test_constraint_jacobian_matches_finite_differences():
    pr = problem(phase_samples=64, constraint_windows=16)
    x = np.array([0.7, 0.3, 1.1, 0.5, -0.4, 2.2])
    extra = np.array([0.3, 2.0])
    c, J = pr.constraints_and_jacobian(x, extra)
    assert np.allclose(c, pr.constraints([pr.family.gait(x)], extra)[0], rtol=0, atol=1e-14)
    Jfd = richardson(lambda z: pr.constraints([pr.family.gait(z)], extra)[0], x, h=1e-6)
    # Window minima are piecewise smooth (the minimizing phase or link pair changes at a kink); at
    # this gait no kink lies within the step, so both agree to the clearance's joint-space
    # difference error (step 1e-7 rad: ~1e-8 per link length).
    assert np.abs(J - Jfd).max() < 1e-6 * max(1.0, np.abs(J).max())


def test_clearance_gradient_is_exact_and_its_value_the_kernels():
    # The compiled closest-pair gradient (design/_clearance_grad.py) on random shapes of a
    # non-uniform robot: the clearance equals the geometry kernel's bit for bit (the same pairs,
    # the same arithmetic), and the gradient matches central differences (step 1e-7 rad, error
    # ~1e-8 relative) except at ties between two closest pairs (a kink: measured on < 1 % of
    # random shapes; those are left out by comparing the median and the 95th percentile).
    from omegaturn.design._clearance_grad import clearance_and_gradient
    from omegaturn.design.derivatives import clearance_gradient
    from omegaturn.geometry.feasibility import clearance
    robot = Robot(n_joints=7, link_lengths_m=[0.12, 0.14, 0.16, 0.13, 0.15, 0.14, 0.12, 0.13])
    rng = np.random.default_rng(3)
    th = rng.uniform(-1.7, 1.7, size=(400, 7))
    c, g, pen = clearance_and_gradient(th, robot.lengths, robot.widths)
    assert np.array_equal(c, clearance(th, robot))
    assert np.array_equal(pen, c < 0) and pen.any() and (~pen).any()
    h, E = 1e-7, np.eye(7) * 1e-7
    fd = np.stack([(clearance(th + e, robot) - clearance(th - e, robot)) / (2 * h) for e in E], -1)
    free = ~pen
    err = np.abs(g[free] - fd[free]).max(-1) / np.maximum(np.abs(fd[free]).max(-1), 1e-3)
    assert np.median(err) < 1e-6 and np.quantile(err, 0.95) < 1e-5
    # the penetrating rows (no closest-point gradient) are filled by differences in Problem's wrapper
    assert np.abs(clearance_gradient(th[pen], robot) - fd[pen]).max() < 1e-6


def test_constraint_jacobian_with_per_joint_limits_matches_finite_differences():
    """Per-joint limits (50 and 60 deg at the ends, 90 deg between): the joint that sets a
    window's margin is the one of smallest theta_max_i - |theta_i| (here joints 1, 3, 7 and 8),
    not the extreme joint (every joint is somewhere in the cycle); differentiating the extreme
    joint's margin was off by up to 1.2 in these rows."""
    robot = Robot(n_joints=8, joint_limits=tuple(np.radians([50, 90, 90, 90, 90, 90, 90, 60])))
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    pr = Problem(fam, robot, Coulomb(), TIGHT, OptimizeSettings(phase_samples=64, constraint_windows=16))
    x = np.array([0.7, 0.3, 1.1, 0.5, -0.4, 2.2])
    extra = np.array([0.3, 2.0])
    c, J = pr.constraints_and_jacobian(x, extra)
    assert np.allclose(c, pr.constraints([pr.family.gait(x)], extra)[0], rtol=0, atol=1e-14)
    theta = fam.angles([fam.gait(x)], np.concatenate([pr.tau_c, extra]))[0]
    assert set(np.abs(theta).argmax(-1)) != set((robot.limits - np.abs(theta)).argmin(-1))
    Jfd = richardson(lambda z: pr.constraints([pr.family.gait(z)], extra)[0], x, h=1e-6)
    # as in the uniform case: no kink within the step at this gait (measured: 1e-9 in the joint rows)
    assert np.abs(J - Jfd).max() < 1e-6 * max(1.0, np.abs(J).max())


def test_other_media_take_the_implicit_gradient_and_exact_is_refused():
    robot = Robot(n_joints=6, theta_max=80 * DEG)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    granular = Problem(fam, robot, parse_medium("granular"), SolverSettings(), OptimizeSettings())
    assert granular.exact_gradient is False and granular.gradient_path == "implicit"
    assert granular.use_exact_gradient is True
    assert Problem(fam, robot, parse_medium("granular"), SolverSettings(),
                   OptimizeSettings(gradient="fd")).gradient_path == "fd"
    refused = Problem(fam, robot, parse_medium("granular"), SolverSettings(), OptimizeSettings(gradient="exact"))
    with pytest.raises(ValueError, match="gradient"):
        _ = refused.use_exact_gradient
    coulomb = Problem(fam, robot, Coulomb(), SolverSettings(), OptimizeSettings(gradient="implicit"))
    with pytest.raises(ValueError, match="gradient: 'implicit'"):  # the links path has the closed form
        _ = coulomb.gradient_path
    assert Problem(fam, robot, Coulomb(), SolverSettings(), OptimizeSettings()).gradient_path == "exact"
    assert Problem(fam, robot, Coulomb(), SolverSettings(), OptimizeSettings(gradient="fd")).use_exact_gradient is False


# The implicit-function gradient of laws without the closed form (granular RFT, viscous,
# anisotropic Coulomb) against Richardson-extrapolated differences of the simulator, at the
# default smoothing (the force derivatives are the law's own Jacobian, so a quadrature point at
# the smoothing scale is differentiated as exactly as any other; differencing the residual at
# fixed xi instead was off by up to 13 % there, measured). Tolerance 1e-10 keeps the simulator's
# noise (residual / step) far below the bound; measured 3e-11 .. 4.5e-9 relative to the
# gradient's size, bound 1e-6.
IMPLICIT = SolverSettings(tol=1e-10)


@pytest.mark.parametrize("spec", ["granular", "viscous", pytest.param("anisotropic", marks=pytest.mark.slow(
    reason="differences of the anisotropic simulator"))])
def test_implicit_gradient_matches_finite_differences(spec):
    robot = Robot(n_joints=7, theta_max=90 * DEG)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    pr = Problem(fam, robot, parse_medium(spec), IMPLICIT, OptimizeSettings())
    assert pr.gradient_path == "implicit"
    assert checked_against_differences(pr, 3, 2, h=1e-5) == 2


def test_still_shape_has_zero_rotation_and_gradient():
    # The straight, still body (amplitudes 0): no shape change, no motion, derivative 0 (the
    # kernel's zero-speed steps), and no division by its zero smoothing speed.
    pr = problem(solver=SolverSettings())
    rot, g, ok = pr.rotation_and_gradient(np.array([0.0, 0.3, 1.0, 0.0, -0.5, 2.0]), Tally())
    assert ok and rot == 0.0 and np.all(np.isfinite(g))


def test_rotation_gradient_with_a_direction_along_the_rate_only():
    # A shape direction that moves only the joint rates: the rotation's derivative equals the
    # differences of the simulator with the rates perturbed alone (the velocity field enters
    # linearly but the smoothing speed and the Coulomb direction do not).
    robot = Robot(n_joints=5, theta_max=90 * DEG)
    tau = phase_grid(TIGHT.n_steps, midpoints=True)
    th = 0.6 * np.sin(tau[:, None] + np.arange(5))
    dth = 0.6 * np.cos(tau[:, None] + np.arange(5))
    d = np.cos(2 * tau[:, None] + 0.3 * np.arange(5))
    _, g, ok = rotation_gradient(th, dth, np.zeros((1,) + th.shape), d[None], robot, TIGHT)
    from omegaturn.quasistatic import cycle_twists

    def rot(s):
        bv, _ = cycle_twists(th, dth + s[0] * d, robot, Coulomb(), TIGHT)
        return np.array([bv.xi[:, 2].sum() * 2 * np.pi / TIGHT.n_steps])

    fd = richardson(rot, np.zeros(1))[0]
    assert ok and abs(g[0] - fd[0]) <= 1e-6 * abs(g[0])


def _numpy_angle_jacobian(fam, x, tau):
    """The two-wave angles, rates and their derivatives written out with numpy (the form the
    compiled kernel replaced)."""
    from omegaturn.gaits.two_wave import joint_phases
    a, g, phf, Ao, pho, psi = map(float, x)
    tau = np.asarray(tau, dtype=float)[:, None]
    pf, po = tau + psi + joint_phases(fam.n_joints, fam.k_f), tau + joint_phases(fam.n_joints, fam.k_o)
    Sf, Cf, So, Co = np.sin(pf), np.cos(pf), np.sin(po), np.cos(po)
    su, cu, so, co = np.sin(tau + psi + phf), np.cos(tau + psi + phf), np.sin(tau + pho), np.cos(tau + pho)
    Af, dAf, Am, dAm = a * (g + su), a * cu, Ao * (1 + so), Ao * co
    J = np.stack([(g + su) * Sf, a * Sf, a * cu * Sf, (1 + so) * So, Ao * co * So, dAf * Sf + Af * Cf])
    dJ = np.stack([cu * Sf + (g + su) * Cf, a * Cf, -a * su * Sf + a * cu * Cf, co * So + (1 + so) * Co,
                   -Ao * so * So + Ao * co * Co, -a * su * Sf + 2 * dAf * Cf - Af * Sf])
    return Af * Sf + Am * So, dAf * Sf + Af * Cf + dAm * So + Am * Co, J, dJ


@pytest.mark.parametrize("n_joints,k_f,k_o", [(8, 1.5, 1.0), (5, 0.5, 2.0)])
def test_compiled_two_wave_jacobian_is_the_numpy_one(n_joints, k_f, k_o):
    # The compiled kernel does numpy's operations in numpy's order: the same numbers up to the
    # last bit of sin/cos (1e-15 rad; bit for bit where numpy's sin is the C library's); the
    # angles alone and the Jacobian at chosen phases are the full call's, bit for bit.
    pr = problem(n_joints, k_f, k_o)
    rng = np.random.default_rng(n_joints)
    tau = np.concatenate([phase_grid(64), rng.uniform(0, 2 * np.pi, 5)])
    for _ in range(5):
        x = rng.uniform(pr.family.box[:, 0], pr.family.box[:, 1])
        got = pr.family.angle_jacobian(x, tau)
        for a, b in zip(got, _numpy_angle_jacobian(pr.family, x, tau)):
            assert a.shape == b.shape and np.abs(a - b).max() <= 1e-14 * max(1.0, np.abs(b).max())
        th, _, J, _ = pr.family.angle_jacobian(x, tau, rates=False)
        assert np.array_equal(th, got[0]) and np.array_equal(J, got[2])
        assert np.array_equal(pr.family.shape_angles(x, tau), th)
        rows = rng.integers(0, len(tau), 20)
        assert np.array_equal(pr.family.jacobian_at(x, tau, rows), J[:, rows])


def test_forward_mode_force_derivatives_equal_the_complex_step():
    # Two exact ways to the same derivatives of the links' force and torque: forward mode (the
    # default) and the complex step; they differ by rounding only (measured 5e-15 of the largest).
    from omegaturn.quasistatic import _coulomb_links
    from omegaturn.quasistatic._coulomb_links_grad import direction_derivatives
    from omegaturn.quasistatic.settings import GRAVITY
    for n_joints in (8, 5):
        pr = problem(n_joints)
        robot, solver = pr.robot, pr.solver
        L, m = robot.link_length_m, robot.masses
        rng = np.random.default_rng(n_joints)
        for k in range(4):
            x = rng.uniform(pr.family.sample_box[:, 0], pr.family.sample_box[:, 1])
            if k == 0:
                x[[0, 3]] = 0.0  # the straight body: still steps, zero derivatives
            th, dth, J, dJ = pr.family.angle_jacobian(x, phase_grid(32, midpoints=True))
            el = _coulomb_links.link_elements(th, dth, link_length=L, masses=m, gravity=GRAVITY)
            xi, _ = _coulomb_links.solve_links(*el, link_length=L, stages=solver.eps_stages, tol=solver.tol,
                                               max_iter=solver.max_iter)
            kw = dict(link_length=L, masses=m, gravity=GRAVITY, xi=xi, eps_rel=solver.eps_stages[-1], step=1e-30)
            fwd, s1 = direction_derivatives(th, dth, J, dJ, method="forward", **kw)
            cs, s2 = direction_derivatives(th, dth, J, dJ, method="complex", **kw)
            assert np.allclose(s1, s2, rtol=1e-15, atol=0)
            assert np.abs(fwd - cs).max() <= 1e-13 * max(np.abs(cs).max(), 1e-300)
            if k == 0:
                assert not np.any(fwd)
    with pytest.raises(ValueError):
        direction_derivatives(th, dth, J, dJ, method="dual", **kw)


def test_gradients_asked_for_later_are_the_same_numbers():
    # The local runs solve at every point and differentiate only where SLSQP asks (not at a line
    # search's points): the deferred gradient and Jacobian are the eager ones, bit for bit, and a
    # deferred point counts once.
    pr = problem(phase_samples=32)
    x = np.array([0.7, 0.3, 1.1, 0.5, -0.4, 2.2])
    extra = np.array([0.3, 2.0])
    t = Tally()
    rot, ok, g = pr.rotation_and_gradient_later(x, t)
    assert t.n == 1
    r2, g2, ok2 = pr.rotation_and_gradient(x, Tally())
    assert (rot, ok) == (r2, ok2) and np.array_equal(g(), g2)
    c, J = pr.constraints_and_jacobian_later(x, extra, far=0.5)
    c2, J2 = pr.constraints_and_jacobian(x, extra, far=0.5)
    assert np.array_equal(c, c2) and np.array_equal(J(), J2)


def test_without_numba_coulomb_takes_the_numpy_links_and_differences(monkeypatch):
    # Without numba isotropic Coulomb is solved by the links' numpy twin, which builds no elements:
    # neither the closed form (compiled) nor the implicit path applies, so the search differences
    # the simulator instead of failing.
    import omegaturn.quasistatic.gradient as gradient_module
    import omegaturn.quasistatic.simulation as simulation_module
    monkeypatch.setattr(simulation_module, "have_numba", lambda: False)
    monkeypatch.setattr(gradient_module, "have_numba", lambda: False)
    robot = Robot(n_joints=6, theta_max=80 * DEG)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    assert Problem(fam, robot, Coulomb(), SolverSettings(), OptimizeSettings()).gradient_path == "fd"
    # with numba, or on the element points (numpy backend), the paths are the closed form and the
    # implicit one
    monkeypatch.undo()
    assert Problem(fam, robot, Coulomb(), SolverSettings(), OptimizeSettings()).gradient_path == "exact"
    assert Problem(fam, robot, Coulomb(), SolverSettings(backend="numpy"), OptimizeSettings()).gradient_path == "implicit"


def test_implicit_gradient_follows_the_smoothing_speed():
    # At the default smoothing (1e-6 of the body's speed) the smoothing speed's own dependence on
    # the shape hardly shows; raised to 0.1 it does: dropping that term leaves 2e-3 and 7e-3 here,
    # with it 5e-11 and 1e-10 (measured).
    robot = Robot(n_joints=7, theta_max=90 * DEG)
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    pr = Problem(fam, robot, parse_medium("granular"), SolverSettings(tol=1e-10, eps_stages=(0.3, 0.1)),
                 OptimizeSettings())
    assert checked_against_differences(pr, 3, 2, h=1e-5) == 2


def test_implicit_gradient_in_the_head_frame_of_a_robot_with_unequal_links():
    # The other body frame and per-link lengths and masses go through the same chain rule (the
    # elements' geometry is differenced in whatever frame the solver uses); measured 6e-8 and 2e-9.
    robot = Robot(n_joints=5, theta_max=90 * DEG, link_lengths_m=(0.08, 0.06, 0.07, 0.05, 0.07, 0.06),
                  link_masses_kg=(0.3, 0.2, 0.25, 0.2, 0.2, 0.35))
    fam = TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0)
    pr = Problem(fam, robot, parse_medium("granular"), SolverSettings(tol=1e-10, frame="head"), OptimizeSettings())
    assert pr.gradient_path == "implicit"
    assert checked_against_differences(pr, 5, 2, h=1e-5) == 2


@pytest.mark.parametrize("spec", ["granular", "anisotropic"])
def test_implicit_gradient_sums_compiled_and_in_numpy_agree(spec, monkeypatch):
    # dR/dp is summed by a compiled kernel (quasistatic/_gradient_kernel.py); its numpy twin is the
    # path without numba: the same formulas in another summation order, so the same derivatives to
    # rounding (1e-12 relative).
    import omegaturn.quasistatic.gradient as gradient_module
    robot = Robot(n_joints=7, theta_max=90 * DEG)
    tau = phase_grid(32, midpoints=True)
    th = 0.6 * np.sin(tau[:, None] + np.arange(7))
    dth = 0.6 * np.cos(tau[:, None] + np.arange(7))
    rng = np.random.default_rng(4)
    J, dJ = rng.normal(size=(3,) + th.shape), rng.normal(size=(3,) + th.shape)
    _, ok, grad = implicit_rotation_and_gradient_later(th, dth, robot, parse_medium(spec), SolverSettings(n_steps=32))
    assert ok
    compiled = grad(J, dJ)
    monkeypatch.setattr(gradient_module, "have_numba", lambda: False)
    numpy_twin = grad(J, dJ)
    assert np.abs(compiled - numpy_twin).max() <= 1e-12 * np.abs(numpy_twin).max()
