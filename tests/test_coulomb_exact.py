"""Checks of the exact-link Coulomb kernel (omegaturn.quasistatic._coulomb_links; a kernel test, so it reads the kernel module): closed-form link integrals
against quadrature and finite differences, elements against the point model, and whole cycles
against the numpy reference path at fine quadrature."""

import numpy as np
import pytest

from omegaturn import Robot, TwoWave
from omegaturn.quasistatic._coulomb_links import KAPPA, cycle_coulomb_exact, link_elements, link_integrals
from omegaturn._validate import InputError
from omegaturn.gaits import mirror, phase_grid
from omegaturn.io import load_gait
from omegaturn.media import Coulomb
from omegaturn.quasistatic import (GRAVITY, SolverSettings, body_elements, rotation_per_cycle,
                                   solve_body_velocity)

L = 0.14
ROBOT = Robot()
SETTINGS = SolverSettings()
XG, WG = np.polynomial.legendre.leggauss(40)
SEEDS = {"generic": 1, "near-translating": 2, "zero inside": 3, "tiny eps": 4}


def _link_velocity(c, t, uc, da, xi):
    n = np.array([-t[1], t[0]])
    a = np.array([xi[0] - xi[2] * c[1] + uc[0], xi[1] + xi[2] * c[0] + uc[1]])
    return a, xi[2] + da, n


def reference(c, t, uc, da, W, xi, eps):
    """Composite Gauss quadrature (40 points per panel) of one link's integrals.

    Panels are graded geometrically (ratio 4) around the point s0 where y(s) = a.n + s b vanishes,
    starting at the smoothing width X/|b|, so the kink of |v| is resolved for any eps; elsewhere
    the integrand is analytic on each panel and the rule is exact to rounding. Nodes are offsets
    from s0 (when s0 is near the link) and y = (a.n + b s0) + b (s - s0) is formed from them, so
    |v| near the kink (down to 1e-12 of the link's speed) carries no rounding from cancelling a.n
    against s b.
    Returns D, gradient (F_x, F_y, torque), Hessian (3, 3), int |v|^2/r^2, int |v|/r (load-weighted).
    """
    a, b, n = _link_velocity(c, t, uc, da, xi)
    # x = a.t and a.n written out as the kernel forms them: for a link whose zero-velocity point
    # is inside, x is itself a cancellation (1e-9 of |a|), and the Hessian depends on it through
    # log(1/X), so both sides must round it identically.
    x = a[0] * t[0] + a[1] * t[1]
    beta = a[0] * n[0] + a[1] * n[1]
    s0 = -beta / b if b != 0.0 else np.inf
    sr = float(np.clip(s0, -L, L))  # offsets are taken from here (s0 when it is near the link)
    lo_d, hi_d = -L / 2 - sr, L / 2 - sr
    bps = [lo_d, hi_d]
    if abs(s0) < 2 * L:
        h = np.hypot(x, eps) / abs(b)
        while h < 4 * L:
            bps += [s0 - sr - h, s0 - sr + h]
            h *= 4.0
        bps.append(s0 - sr)
    bps = np.unique(np.clip(bps, lo_d, hi_d))
    d = np.concatenate([0.5 * (lo + hi) + 0.5 * (hi - lo) * XG for lo, hi in zip(bps[:-1], bps[1:])])
    w = np.concatenate([0.5 * (hi - lo) * WG for lo, hi in zip(bps[:-1], bps[1:])]) * W / L
    y = (beta + b * sr) + b * d
    p = c + (sr + d)[:, None] * t
    v = x * t + y[:, None] * n
    v2 = x * x + y * y
    r = np.sqrt(v2 + eps ** 2)
    f = w[:, None] * v / r[:, None]
    g = np.array([f[:, 0].sum(), f[:, 1].sum(), (p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0]).sum()])
    G = np.zeros((d.size, 2, 3))
    G[:, 0, 0] = G[:, 1, 1] = 1.0
    G[:, 0, 2] = -p[:, 1]
    G[:, 1, 2] = p[:, 0]
    M = (np.eye(2) * r[:, None, None] ** 2 - v[:, :, None] * v[:, None, :]) / r[:, None, None] ** 3
    H = np.einsum("q,qia,qij,qjb->ab", w, G, M, G)
    return (w * r).sum(), g, H, (w * v2 / r ** 2).sum(), (w * np.sqrt(v2) / r).sum()


def random_links(kind, count, seed):
    """Random links (c, t, uc, dalpha, W, xi, eps) of one kind."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        ang = rng.uniform(0, 2 * np.pi)
        t = np.array([np.cos(ang), np.sin(ang)])
        n = np.array([-t[1], t[0]])
        c = rng.normal(size=2) * 0.3
        uc = rng.normal(size=2) * 0.1
        xi = rng.normal(size=3) * np.array([0.1, 0.1, 1.0])
        W = rng.uniform(0.5, 3.0)
        a, _, _ = _link_velocity(c, t, uc, 0.0, xi)
        da = rng.normal() * 2.0
        eps = 1e-3 * np.linalg.norm(a)
        if kind == "near-translating":
            # |b| L / sqrt(X^2 + (a.n)^2) spread over 1e-5..1 across the branch switch (KAPPA), or 0.
            ratio = 0.0 if rng.uniform() < 0.1 else 10 ** rng.uniform(-5, 0)
            da = ratio * np.linalg.norm(a) / L * rng.choice([-1, 1]) - xi[2]
        elif kind == "zero inside":
            # a along the normal, so v(s) = (a.n + s b) n vanishes at s0 inside the link.
            b = rng.choice([-1, 1]) * rng.uniform(0.5, 5.0)
            s0 = rng.uniform(-0.45, 0.45) * L
            a_target = -s0 * b * n + rng.normal() * 1e-9 * t
            uc = a_target - np.array([xi[0] - xi[2] * c[1], xi[1] + xi[2] * c[0]])
            da = b - xi[2]
            eps = 10 ** rng.uniform(-12, -3) * abs(b) * L
        elif kind == "tiny eps":
            eps = 1e-12 * np.linalg.norm(a)
        out.append((c, t, uc, da, W, xi, eps))
    return out


def _exact(links):
    cols = list(zip(*links))
    c, t, uc, da, W, xi, eps = (np.array(x, dtype=float) for x in cols)
    return link_integrals(c, t, uc, da, W, L, xi, eps)


@pytest.mark.parametrize("kind", ["generic", "near-translating", "zero inside", "tiny eps"])
def test_link_integrals_match_quadrature(kind):
    links = random_links(kind, 60, seed=SEEDS[kind])
    D, D_line, g, H, fab = _exact(links)
    for k, ln in enumerate(links):
        c, t, uc, da, W, xi, eps = ln
        Dr, gr, Hr, fab2r, fabr = reference(*ln)
        # Dissipation and force: rounding of the closed form (amplified at most ~10x near the
        # branch switch at |b| L = KAPPA R) and of the reference sum: 1e-12 of the link's load.
        assert D[k] == pytest.approx(Dr, rel=1e-12)
        assert np.abs(g[k, :2] - gr[:2]).max() <= 1e-12 * W
        # Torque, measured against load x (distance + length): the same rounding argument.
        assert abs(g[k, 2] - gr[2]) <= 1e-12 * W * (np.linalg.norm(c) + L)
        # The line-search routine returns the same dissipation to rounding.
        assert D_line[k] == pytest.approx(D[k], rel=1e-14)
        # Hessian: entries up to 1/eps large when the zero-velocity point is inside; the closed
        # form's cancellation is largest at the branch switch (about 1e-14 measured): 1e-11 of
        # the largest entry.
        assert np.abs(H[k] - Hr).max() <= 1e-11 * np.abs(Hr).max()
        assert np.allclose(H[k], H[k].T, rtol=0, atol=0)
        # Residual scale: int |v|^2/r^2, with the eps^2 atan term dropped when eps^2 < 1e-8 X^2
        # (documented bound 6.3e-8 of the load), and never above int |v|/r (the point kernel's).
        assert fab[k] == pytest.approx(fab2r, rel=1e-7)
        assert fab[k] <= fabr * (1 + 1e-7)


def test_both_branches_agree_at_the_switch():
    # Just above |b| L = KAPPA sqrt(X^2 + (a.n)^2) the closed form is used, below it the Gauss
    # rule; a jump between them would upset the Armijo test. The closed-form value at f = 1 + 1e-9
    # is compared with the linear extrapolation of two Gauss-rule values (f = 1 - 1e-9, 1 - 3e-9);
    # curvature over that 4e-9 span is far below rounding. Agreement within 1e-13 relative.
    rng = np.random.default_rng(7)
    for _ in range(40):
        (c, t, uc, _, W, xi, eps), = random_links("generic", 1, int(rng.integers(1 << 30)))
        a, _, n = _link_velocity(c, t, uc, 0.0, xi)
        R = np.sqrt((a @ t) ** 2 + eps ** 2 + (a @ n) ** 2)
        sign = rng.choice([-1, 1])
        fs = (1 + 1e-9, 1 - 1e-9, 1 - 3e-9)
        D, D_line, g, H, _ = _exact([(c, t, uc, sign * f * KAPPA * R / L - xi[2], W, xi, eps)
                                     for f in fs])

        def extrap(q):
            return 2 * q[1] - q[2]

        assert D[0] == pytest.approx(extrap(D), rel=1e-13)
        assert D_line[0] == pytest.approx(extrap(D_line), rel=1e-13)
        assert np.abs(g[0] - extrap(g)).max() <= 1e-13 * W * (1 + np.linalg.norm(c))
        assert np.abs(H[0] - extrap(H)).max() <= 1e-12 * np.abs(H[0]).max()


@pytest.mark.parametrize("kind", ["generic", "near-translating", "zero inside"])
def test_gradient_and_hessian_match_finite_differences(kind):
    links = random_links(kind, 20, seed=10 + SEEDS[kind])
    for c, t, uc, da, W, xi, eps in links:
        # Smoothing large enough that third derivatives stay moderate (the kink has width eps).
        a, b, _ = _link_velocity(c, t, uc, da, xi)
        eps = max(eps, 0.05 * (np.linalg.norm(a) + abs(b) * L))
        scale = np.array([1.0, 1.0, 1.0 / max(np.linalg.norm(c) + L, 1e-3)])
        h = 1e-5 * (np.linalg.norm(a) + abs(b) * L + eps) * scale
        D0, _, g0, H0, _ = _exact([(c, t, uc, da, W, xi, eps)])
        for j in range(3):
            e = np.zeros(3)
            e[j] = h[j]
            Dp, _, gp, _, _ = _exact([(c, t, uc, da, W, xi + e, eps)])
            Dm, _, gm, _, _ = _exact([(c, t, uc, da, W, xi - e, eps)])
            # Central differences: truncation O(h^2) ~ 1e-10 relative, rounding 1e-16/1e-5:
            # agreement to 1e-7 of the natural scale (load, Hessian norm).
            assert (Dp[0] - Dm[0]) / (2 * h[j]) == pytest.approx(g0[0, j], abs=1e-7 * W / scale[j])
            assert np.abs((gp[0] - gm[0]) / (2 * h[j]) - H0[0, :, j]).max() <= 1e-6 * np.abs(H0).max()


def test_link_integrals_reject_nonpositive_eps():
    with pytest.raises(InputError, match="eps"):
        link_integrals(np.zeros((1, 2)), [[1.0, 0.0]], np.zeros((1, 2)), [0.0], [1.0], L,
                       np.zeros((1, 3)), [0.0])


def test_link_elements_reproduce_the_point_elements():
    # The points of quasistatic.body_elements (mean frame) are c + s t with shape velocity
    # uc + s dalpha n and load W w_q / 2: identical kinematics, to rounding (1e-13 m, m/rad, N).
    g = TwoWave.example()
    tau = phase_grid(16, midpoints=True)
    rng = np.random.default_rng(3)
    sup = rng.uniform(0.2, 1.0, size=(16, ROBOT.n_links))
    Q = 5
    el = body_elements(g.angles(tau), g.rates(tau), ROBOT, n_quad=Q, support=sup)
    c, t, uc, da, W = link_elements(g.angles(tau), g.rates(tau), link_length=L, masses=ROBOT.masses,
                                    gravity=GRAVITY, support=sup)
    x, wq = np.polynomial.legendre.leggauss(Q)
    s = 0.5 * L * x
    n = np.stack([-t[..., 1], t[..., 0]], -1)
    p = c[..., :, None, :] + s[:, None] * t[..., :, None, :]
    u = uc[..., :, None, :] + (s[:, None] * da[..., :, None, None]) * n[..., :, None, :]
    shp = (16, ROBOT.n_links * Q, 2)
    assert np.abs(p.reshape(shp) - el.p).max() < 1e-13
    assert np.abs(u.reshape(shp) - el.u).max() < 1e-13
    assert np.abs(np.repeat(t, Q, axis=-2) - el.t).max() < 1e-13
    assert np.abs((W[..., None] * 0.5 * wq).reshape(shp[:-1]) - el.w).max() < 1e-13


def _gaits():
    from pathlib import Path
    ex = Path(__file__).resolve().parent.parent / "examples"
    gaits = [("TwoWave.example", TwoWave.example())]
    gaits += [(f.name, load_gait(f)[0]) for f in sorted(ex.glob("*.json"))]
    return gaits


@pytest.fixture(scope="module")
def reference_rotations():
    """Rotation per cycle of each example gait by the numpy path at 64 points per link."""
    names, gaits = zip(*_gaits())
    fine = SolverSettings(n_steps=64, n_quad=64, backend="numpy")
    rot, ok = rotation_per_cycle(list(gaits), ROBOT, solver=fine)
    assert ok.all()
    return dict(zip(names, rot))


@pytest.mark.parametrize("name,gait", _gaits())
def test_cycle_rotation_matches_fine_quadrature(name, gait, reference_rotations):
    exact = SolverSettings(n_steps=64, backend="exact")
    rot, ok = rotation_per_cycle(gait, ROBOT, solver=exact)
    assert ok  # every time step's relative residual below tol
    # The numpy path at 64 points per link keeps a quadrature error (measured 3e-4 deg for the
    # omega turn, 4e-3 deg for the offset turn: the jump of the force where a link's velocity
    # vanishes); the exact kernel has none, and both use the same 64 time steps: within 0.01 deg.
    assert np.degrees(rot) == pytest.approx(np.degrees(reference_rotations[name]), abs=1e-2)


def test_cycle_residuals_and_point_quadrature_convergence():
    g = TwoWave.example()
    tau = phase_grid(64, midpoints=True)
    th, dth = g.angles(tau), g.rates(tau)
    kw = dict(link_length=L, masses=ROBOT.masses, gravity=GRAVITY, support=None,
              stages=SETTINGS.eps_stages, tol=SETTINGS.tol, max_iter=SETTINGS.max_iter)
    xi, res = cycle_coulomb_exact(th, dth, **kw)
    assert res.shape == (64,) and xi.shape == (64, 3)
    assert np.all(res <= SETTINGS.tol)
    # The point quadrature converges to the exact-link answer as points are added: the error in
    # the body velocities shrinks with n_quad (slowly: the force's jump where a link's velocity
    # vanishes limits a Gauss rule to O(1/n)); at 48 points it is below 1e-3 of |xi|.
    errs = []
    for nq in (6, 16, 48):
        el = body_elements(th, dth, ROBOT, n_quad=nq)
        bv = solve_body_velocity(el, Coulomb(), SETTINGS)
        errs.append(np.abs(bv.xi - xi).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3 * np.abs(xi).max()


def test_support_and_batch_balance_forces_by_independent_quadrature():
    # A varying support (load fraction per link, down to 0.1) and a batch of two gaits. Each
    # solution must balance force and torque when the friction is integrated by the independent
    # graded quadrature of this file (not the kernel's closed forms): the relative residual there
    # is the solver's (<= tol) plus the closed-form/quadrature difference (1e-12), so <= 2 tol.
    # (The point model is no reference here: at some steps the Hessian is ill-conditioned, with
    # eigenvalues 3 and 165, and the O(1/n) error of a Gauss rule on the force's jump where a
    # link's velocity vanishes moves its solution by 2e-3 even at 64 points.)
    g = TwoWave.example()
    gaits = [g, g.replace(psi=g.psi + 0.5)]
    T = 16
    tau = phase_grid(T, midpoints=True)
    th = np.stack([x.angles(tau) for x in gaits])
    dth = np.stack([x.rates(tau) for x in gaits])
    sup = 0.55 + 0.45 * np.sin(tau[None, :, None] + np.arange(ROBOT.n_links)[None, None, :]
                               + np.array([0.0, 1.0])[:, None, None])
    kw = dict(link_length=L, masses=ROBOT.masses, gravity=GRAVITY, stages=SETTINGS.eps_stages,
              tol=SETTINGS.tol, max_iter=SETTINGS.max_iter)
    xi, res = cycle_coulomb_exact(th, dth, support=sup, **kw)
    assert xi.shape == (2, T, 3) and np.all(res <= SETTINGS.tol)
    c, t, uc, da, W = link_elements(th, dth, link_length=L, masses=ROBOT.masses, gravity=GRAVITY,
                                    support=sup)
    for m in range(2):
        for k in range(T):
            speed = np.sqrt((W[m, k] * ((uc[m, k] ** 2).sum(-1) + da[m, k] ** 2 * L * L / 12)).sum()
                            / W[m, k].sum())
            length = np.sqrt((W[m, k] * ((c[m, k] ** 2).sum(-1) + L * L / 12)).sum() / W[m, k].sum())
            eps = SETTINGS.eps_stages[-1] * speed
            R = np.zeros(3)
            Fabs = 0.0
            for i in range(ROBOT.n_links):
                _, gr, _, fab2, _ = reference(c[m, k, i], t[m, k, i], uc[m, k, i], da[m, k, i],
                                              W[m, k, i], xi[m, k], eps)
                R += gr
                Fabs += fab2
            rel = np.sqrt(R[0] ** 2 + R[1] ** 2 + (R[2] / length) ** 2) / Fabs
            assert rel <= 2 * SETTINGS.tol
    # Each batch member equals its own single solve (same arithmetic): to rounding.
    xi1, _ = cycle_coulomb_exact(th[1], dth[1], support=sup[1], **kw)
    assert np.abs(xi1 - xi[1]).max() <= 1e-14 * np.abs(xi).max()


def test_mirror_symmetry_and_mass_scale_invariance():
    g = TwoWave.example()
    s = SolverSettings(n_steps=32, backend="exact")
    rot, ok = rotation_per_cycle([g, mirror(g)], ROBOT, solver=s)
    assert ok.all()
    # Mirroring maps every link velocity to its mirror image exactly: opposite rotation to 1e-9 deg
    # (the solves are the mirror images of each other up to rounding and solver tolerance).
    assert np.degrees(rot[1]) == pytest.approx(-np.degrees(rot[0]), abs=1e-6)
    # Quasi-static Coulomb motion does not depend on the weight (every force scales with it).
    heavy, _ = rotation_per_cycle(g, ROBOT.with_(link_mass_kg=7.0), solver=s)
    assert heavy == pytest.approx(rot[0], abs=1e-9)


def test_the_solves_hessians_are_the_closed_form_at_the_solution():
    """``solve_links(hessians=True)`` hands out the terms the solver last evaluated at each
    solution (the implicit gradient's ``H``): the numbers of ``hessians`` at the same point and
    smoothing speed, with ``==``, on warm-started and restarted steps (a still step, then a
    moving one, restarts the warm start), with the solver polishing or not."""
    from omegaturn.gaits import Serpenoid
    from omegaturn.quasistatic._coulomb_links import hessians, solve_links

    robot = Robot(n_joints=6)
    tau = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    gaits = [TwoWave.example().replace(n_joints=6), Serpenoid.example().replace(n_joints=6)]
    theta = np.stack([g.angles(tau) for g in gaits])
    dtheta = np.stack([g.rates(tau) for g in gaits])
    dtheta[0, 5:8] = 0.0  # still steps: xi = 0 and H = I, then a restart
    s = SolverSettings()
    el = link_elements(theta, dtheta, link_length=robot.link_length_m, masses=robot.masses, gravity=GRAVITY)
    for polish in (False, True):
        xi, res, H = solve_links(*el, link_length=robot.link_length_m, stages=s.eps_stages, tol=s.tol,
                                 max_iter=s.max_iter, polish=polish, hessians=True)
        xi2, res2 = solve_links(*el, link_length=robot.link_length_m, stages=s.eps_stages, tol=s.tol,
                                max_iter=s.max_iter, polish=polish)
        assert np.array_equal(xi, xi2) and np.array_equal(res, res2)
        still = np.all(xi == 0.0, -1)
        assert still[0, 5:8].all() and not still[1].any()
        for k in range(len(gaits)):
            ref = hessians(*(e[k] for e in el), xi[k], link_length=robot.link_length_m, eps_rel=s.eps_stages[-1])
            assert np.array_equal(H[k], ref) and np.array_equal(H[k][still[k]], np.broadcast_to(np.eye(3), (still[k].sum(), 3, 3)))
