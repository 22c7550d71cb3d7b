"""Local connections and height functions: exact cases, small loops, frames, whole gaits."""

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from omegaturn import Coulomb, Robot, SolverSettings, TwoWave, Viscous
from omegaturn.geometry.connection import integrate_path, local_connection
from omegaturn.geometry.height import (finite_difference, height_function, lie_bracket,
                                       predict_rotation)
from omegaturn.geometry.shape_space import SPACES, gait_path
from omegaturn.quasistatic import rotation_per_cycle

DEG = np.pi / 180
ROBOT = Robot()
# The repository's example omega turn (examples/omega_turn.json).
OMEGA = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=38 * DEG, gamma=0.14, phi_f=154 * DEG,
                A_o=45 * DEG, phi_o=-149 * DEG, psi=135 * DEG)
SOLVER = SolverSettings(n_quad=4)
# Points of each sub-space at which the small-loop checks are centred (rad).
CENTRES = {"tau_f,A_f": (2.0, 0.3), "tau_o,A_o": (3.5, 0.6), "tau_f,tau_o": (1.0, 2.0)}


def circle(x0, r, T=256):
    s = 2 * np.pi * (np.arange(T) + 0.5) / T
    c = np.stack([np.cos(s), np.sin(s)], -1)
    return np.asarray(x0) + r * c, r * np.stack([-np.sin(s), np.cos(s)], -1)


def patch(space, x0, r, medium, n=13, linearization="axes"):
    """Height functions on a local grid around x0 (a patch, differenced non-periodically)."""
    x1 = np.linspace(x0[0] - 1.25 * r, x0[0] + 1.25 * r, n)
    x2 = np.linspace(x0[1] - 1.25 * r, x0[1] + 1.25 * r, n)
    return height_function(space, OMEGA, ROBOT, x1=x1, x2=x2, medium=medium, solver=SOLVER,
                           linearization=linearization)


def disk_integral(hf, x0, r, row=2):
    """Integral of a height function over the disk |x - x0| < r (cubic interpolation, polar Gauss)."""
    f = RegularGridInterpolator((hf.x1, hf.x2), hf.height[..., row], method="cubic")
    rho, w = np.polynomial.legendre.leggauss(10)
    rho, w = r * (rho + 1) / 2, w * r / 2
    phi = 2 * np.pi * np.arange(48) / 48
    P = np.asarray(x0) + rho[:, None, None] * np.stack([np.cos(phi), np.sin(phi)], -1)[None]
    v = f(P.reshape(-1, 2)).reshape(len(rho), len(phi))
    return float(np.sum(v * (rho * w)[:, None]) * 2 * np.pi / len(phi))


def test_finite_differences_are_fourth_order():
    for n in (32, 64):
        x = 2 * np.pi * np.arange(n) / n
        h = x[1] - x[0]
        d = finite_difference(np.sin(3 * x), h, 0, True)
        err = np.abs(d - 3 * np.cos(3 * x)).max()
        # periodic 4th-order stencil: error ~ (3h)^4 * 3 / 30 -> 1.2e-2 at n=32, 7e-4 at n=64
        assert err < 0.1 * (3 * h) ** 4 * 3
    x = np.linspace(-1, 2, 11)
    f = x ** 2 - 3 * x
    # second-order edges and fourth-order interior are exact on a quadratic (rounding only)
    assert np.allclose(finite_difference(f, x[1] - x[0], 0, False), 2 * x - 3, atol=1e-12)


def test_lie_bracket_is_the_se2_commutator():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 5, 3))

    def hat(v):
        m = np.zeros(v.shape[:-1] + (3, 3))
        m[..., 0, 1], m[..., 1, 0] = -v[..., 2], v[..., 2]
        m[..., 0, 2], m[..., 1, 2] = v[..., 0], v[..., 1]
        return m

    C = hat(a) @ hat(b) - hat(b) @ hat(a)
    br = lie_bracket(a, b)
    assert np.allclose(hat(br), C, atol=1e-14)


@pytest.mark.parametrize("space", SPACES)
def test_viscous_small_loops_are_exact(space):
    # Linear drag: the connection is exact and the rotation abelian, so the surface integral of
    # H_omega over a disc equals the loop's integrated rotation up to discretization (4th-order
    # differences, cubic interpolation, h = r / 5): measured 4e-5, 4e-5, 2e-4; asserted 5e-4.
    x0, r = CENTRES[space], 0.2
    hf = patch(space, x0, r, Viscous())
    x, dx = circle(x0, r)
    motion, ok = integrate_path(space, OMEGA, ROBOT, x, dx, medium=Viscous(), solver=SOLVER)
    assert ok
    assert abs(motion[2]) > 1e-4
    assert np.isclose(disk_integral(hf, x0, r), motion[2], rtol=5e-4, atol=0)


def test_viscous_translation_needs_the_lie_bracket():
    # Translations of a small loop: area * (curl + [A1, A2]) to relative error O(r); without the
    # bracket the error does not shrink with r.
    space, x0 = "tau_o,A_o", CENTRES["tau_o,A_o"]
    errs, errs_curl = [], []
    for r in (0.2, 0.1):
        hf = patch(space, x0, r, Viscous())
        x, dx = circle(x0, r)
        motion, ok = integrate_path(space, OMEGA, ROBOT, x, dx, medium=Viscous(), solver=SOLVER)
        scale = np.abs(motion[:2]).max()
        pred = np.array([disk_integral(hf, x0, r, k) for k in (0, 1)])
        errs.append(np.abs(pred - motion[:2]).max() / scale)
        curl_only = hf.height - hf.curl
        assert np.abs(curl_only[..., 2]).max() == 0  # no bracket term in the rotation row
        hf_c = type(hf)(**{**hf.__dict__, "height": hf.curl})
        pc = np.array([disk_integral(hf_c, x0, r, k) for k in (0, 1)])
        errs_curl.append(np.abs(pc - motion[:2]).max() / scale)
    # O(r): shrinks with r (measured 0.018 at r = 0.2, 0.012 at r = 0.1; without the bracket 0.29)
    assert errs[1] < 0.8 * errs[0] and errs[1] < 0.02
    assert min(errs_curl) > 2 * max(errs)  # the bracket term matters at these sizes


def _rectangle(x0, a, b, T=400):
    """Counter-clockwise axis-aligned rectangle with corner x0, sides a (x1) and b (x2)."""
    per = 2 * (a + b)
    s = (np.arange(T) + 0.5) / T * per
    x = np.empty((T, 2))
    dx = np.empty((T, 2))
    for k, si in enumerate(s):
        if si < a:
            x[k], dx[k] = (x0[0] + si, x0[1]), (1, 0)
        elif si < a + b:
            x[k], dx[k] = (x0[0] + a, x0[1] + si - a), (0, 1)
        elif si < 2 * a + b:
            x[k], dx[k] = (x0[0] + a - (si - a - b), x0[1] + b), (-1, 0)
        else:
            x[k], dx[k] = (x0[0], x0[1] + b - (si - 2 * a - b)), (0, -1)
    return x, dx * per / (2 * np.pi)  # rates per unit loop parameter over [0, 2 pi)


@pytest.mark.parametrize("space", SPACES)
def test_coulomb_axes_linearization_is_exact_along_axes(space):
    # Coulomb friction: xi(x, c e_j) = c xi(x, e_j) for any real c (rate independence and
    # xi(-u) = -xi(u)), so A = [xi(e1), xi(e2)] reproduces the integrated rotation of an
    # axis-aligned rectangle exactly: compare oint A . dx with the simulator's loop
    # (same solves up to the solver tolerance 1e-7: asserted 1e-6 relative).
    x0 = np.asarray(CENTRES[space]) - 0.15
    x, dx = _rectangle(x0, 0.3, 0.25)
    motion, ok = integrate_path(space, OMEGA, ROBOT, x, dx, medium=Coulomb(), solver=SOLVER)
    assert ok and abs(motion[2]) > 1e-4
    lin = 0.0
    h = 2 * np.pi / len(x)
    for xk, dk in zip(x, dx):
        c = local_connection(space, OMEGA, ROBOT, x1=[xk[0]], x2=[xk[1]], solver=SOLVER,
                             linearization="axes")
        lin += float(c.A[0, 0, 2] @ dk) * h
    assert np.isclose(lin, motion[2], rtol=1e-6)
    # The linearization is not the law: along a diagonal xi(e1 + e2) != xi(e1) + xi(e2).
    c = local_connection(space, OMEGA, ROBOT, x1=[x0[0]], x2=[x0[1]], solver=SOLVER,
                         linearization="axes")
    from omegaturn.geometry.connection import body_velocity
    diag = body_velocity(space, OMEGA, ROBOT, [x0], [[1.0, 1.0]], solver=SOLVER).xi[0]
    assert not np.allclose(diag, c.A[0, 0] @ [1.0, 1.0], rtol=1e-3)


def test_coulomb_small_circles_harmonic_vs_axes():
    # On a small circle the O(r^2) rotation sees only the first Fourier harmonic of xi over the
    # direction of motion: the "harmonic" fit predicts it with relative error O(r) where the
    # connection is smooth (default solver: measured 0.040 and 0.015 at r = 0.2, 0.1), the
    # "axes" one does not (measured 0.6 at both radii). Distributed Coulomb friction makes the
    # connection kink wherever a body element's velocity passes through zero, so this holds only
    # down to the kinks' spacing and away from them (see the README).
    space, x0 = "tau_f,tau_o", CENTRES["tau_f,tau_o"]
    err = {}
    for lin in ("harmonic", "axes"):
        for r in (0.2, 0.1):
            x1 = np.linspace(x0[0] - 1.25 * r, x0[0] + 1.25 * r, 17)
            x2 = np.linspace(x0[1] - 1.25 * r, x0[1] + 1.25 * r, 17)
            hf = height_function(space, OMEGA, ROBOT, x1=x1, x2=x2, linearization=lin)
            x, dx = circle(x0, r)
            motion, ok = integrate_path(space, OMEGA, ROBOT, x, dx)
            assert ok
            err[lin, r] = abs(disk_integral(hf, x0, r) - motion[2]) / abs(motion[2])
    assert err["harmonic", 0.1] < 0.6 * err["harmonic", 0.2] < 0.05
    assert min(err["axes", 0.2], err["axes", 0.1]) > 0.3


def test_rotational_height_does_not_depend_on_the_body_frame():
    # omega in the head frame = omega in the mean frame + d(mean angle)/dtau, an exact
    # differential whose curl vanishes; only discretization remains (grid 24: 4th-order
    # differences of the smooth mean angle, measured 4e-5 of max |H|; asserted 1e-3).
    # Both on the numpy solver path (the head frame always uses it), so that only the frame differs.
    kw = dict(grid=24, medium=Coulomb(), linearization="axes")
    a = height_function("tau_o,A_o", OMEGA, ROBOT, solver=SolverSettings(n_quad=4, backend="numpy"), **kw)
    b = height_function("tau_o,A_o", OMEGA, ROBOT,
                        solver=SolverSettings(n_quad=4, frame="head", backend="numpy"), **kw)
    assert not np.allclose(a.connection.A[..., 2, :], b.connection.A[..., 2, :], atol=1e-3)
    assert np.abs(a.rotation - b.rotation).max() < 1e-3 * np.abs(a.rotation).max()


def test_viscous_whole_gait_prediction_is_exact():
    # Stokes on the cylinders / the torus with the reference lines: the prediction equals the
    # integrated rotation up to the grid's discretization (grid 32: measured 7e-5, 1e-4, 4e-4
    # relative).
    rot, ok = rotation_per_cycle([OMEGA], ROBOT, Viscous(), SOLVER)
    preds = predict_rotation(OMEGA, ROBOT, grid=32, medium=Viscous(), solver=SOLVER,
                             linearization="axes", integrated=False)
    for name, p in preds.items():
        assert p.converged
        assert np.isclose(p.predicted, rot[0], rtol=1e-3), name
        # The region term and the reference line are both needed: neither alone is the rotation.
        assert not np.isclose(p.surface, rot[0], rtol=0.05) or not np.isclose(p.reference, 0, atol=1e-3)


def test_coulomb_whole_gait_prediction():
    # Coulomb friction has no exact linear connection: the harmonic linearization predicts the
    # example omega turn (85.0 deg at n_quad = 4) as 85.2, 87.6 and 88.8 deg on the three spaces
    # (grid 32); asserted within 6 %. The sign and size are what the optimizer relies on.
    preds = predict_rotation(OMEGA, ROBOT, grid=32, solver=SOLVER)
    rot = next(iter(preds.values())).integrated
    assert rot is not None and np.degrees(rot) > 60
    for name, p in preds.items():
        assert np.isclose(p.predicted, rot, rtol=0.06), (name, p.predicted_deg, np.degrees(rot))


def test_region_weights_and_mirror_symmetry():
    hf = height_function("tau_f,tau_o", OMEGA, ROBOT, grid=16, solver=SOLVER, linearization="axes")
    w = hf.region_weights()
    assert set(np.unique(w)) <= {-1, 0, 1} and (w == 1).any() and (w == -1).any()
    # Mirror gait (phases of f1, f2 shifted by pi): negated joint angles at phase tau + pi, so the
    # predicted rotation is negated (exact symmetry of the law; grids differ by the half-period
    # shift, which is a grid shift for an even grid: 1e-9).
    mirror = OMEGA.replace(phi_f=OMEGA.phi_f + np.pi, phi_o=OMEGA.phi_o + np.pi)
    tau = np.linspace(0, 2 * np.pi, 9)
    assert np.allclose(mirror.angles(tau + np.pi), -OMEGA.angles(tau))
    for s in ("tau_o,A_o",):
        p = height_function(s, OMEGA, ROBOT, grid=16, solver=SOLVER, linearization="axes",
                            amplitude_range=1.6).predict()
        q = height_function(s, mirror, ROBOT, grid=16, solver=SOLVER, linearization="axes",
                            amplitude_range=1.6).predict()
        assert np.isclose(p.predicted, -q.predicted, rtol=1e-6, atol=1e-9)


def test_map_saves_and_reports(tmp_path):
    hf = height_function("tau_o,A_o", OMEGA, ROBOT, grid=12, solver=SOLVER, linearization="axes")
    d = hf.to_dict()
    assert d["space"] == "tau_o,A_o" and d["prediction"]["converged"]
    path = hf.save_npz(tmp_path / "h.npz")
    z = np.load(path)
    assert z["height"].shape == (12, 12, 3) and z["connection"].shape == (12, 12, 3, 2)
    other = hf.save_npz(tmp_path / "h.dat")  # the name asked for (numpy appends .npz to a name it is given)
    assert other == tmp_path / "h.dat" and np.array_equal(np.load(other)["height"], z["height"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.dat", "h.npz"]  # no temporary file left
    x, _ = gait_path("tau_o,A_o", OMEGA, np.array([0.0]))
    assert np.isclose(x[0, 1], OMEGA.wave_amplitudes(0.0)[1])
