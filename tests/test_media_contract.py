"""Contract test over every registered medium (the ForceLaw contract of ``media/base.py``).

For each law of the registry, built with its defaults: forces and Jacobians have the promised
shapes and are finite, the force is odd in the velocity and proportional to the load, a rotation
of velocity and element rotates the force, the Jacobian is the derivative of the force, a convex law's dissipation is its potential, the force
scale is a positive number, and the same input gives the same result.
"""

import numpy as np
import pytest

from omegaturn.media import MEDIA

RNG = np.random.default_rng(20261215)
SHAPE = (3, 5, 7)  # (batch, time, points)


def _inputs(rng):
    v = rng.normal(size=SHAPE + (2,))
    a = rng.uniform(0, 2 * np.pi, SHAPE)
    t = np.stack([np.cos(a), np.sin(a)], -1)
    w = rng.uniform(0.1, 2.0, SHAPE)
    smooth = rng.uniform(1e-3, 0.3, SHAPE[:-1] + (1,))
    return v, t, w, smooth


@pytest.fixture(params=sorted(MEDIA))
def law(request):
    return MEDIA[request.param]()


def test_registry_is_not_empty():
    assert {"coulomb", "anisotropic", "viscous", "granular"} <= set(MEDIA)


def test_shapes_and_finite(law):
    v, t, w, sm = _inputs(np.random.default_rng(1))
    F = law.forces(v, t, w, smooth=sm)
    F2, J = law.forces(v, t, w, smooth=sm, jacobian=True)
    assert F.shape == SHAPE + (2,) and J.shape == SHAPE + (2, 2)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(J))
    # With and without the Jacobian the force is the same (rounding: 1e-14).
    assert np.max(np.abs(F - F2)) <= 1e-14 * np.max(np.abs(F))


def test_odd_in_velocity(law):
    v, t, w, sm = _inputs(np.random.default_rng(2))
    F = law.forces(v, t, w, smooth=sm)
    # Point symmetry, every law: reversing the motion and the element, F(-v, -t) = -F(v, t)
    # (rounding: 1e-14).
    assert np.max(np.abs(F + law.forces(-v, -t, w, smooth=sm))) <= 1e-14 * np.max(np.abs(F))
    Fm = law.forces(-v, t, w, smooth=sm)
    if law.odd_in_velocity:  # F(-v) = -F(v)
        assert np.max(np.abs(F + Fm)) <= 1e-14 * np.max(np.abs(F))
    else:  # the declared exception must be real (forward and backward friction differ)
        assert np.max(np.abs(F + Fm)) > 1e-3 * np.max(np.abs(F))


def test_proportional_to_the_load(law):
    v, t, w, sm = _inputs(np.random.default_rng(3))
    F = law.forces(v, t, w, smooth=sm)
    F3 = law.forces(v, t, 3.0 * w, smooth=sm)
    assert np.max(np.abs(F3 - 3.0 * F)) <= 1e-14 * np.max(np.abs(F3))
    assert np.all(np.sum(F * v, -1) < 0)  # resistive: the force opposes the motion


def test_jacobian_is_the_derivative(law):
    v, t, w, sm = _inputs(np.random.default_rng(4))
    _, J = law.forces(v, t, w, smooth=sm, jacobian=True)
    h = 1e-6
    for k in range(2):
        dv = np.zeros(2)
        dv[k] = h
        Jk = (law.forces(v + dv, t, w, smooth=sm) - law.forces(v - dv, t, w, smooth=sm)) / (2 * h)
        # Central differences: O(h^2 |F'''|) with speeds >= ~1e-2 here, so 1e-5 relative.
        assert np.max(np.abs(J[..., :, k] - Jk)) <= 1e-5 * np.max(np.abs(J))


def test_a_rotation_of_velocity_and_element_rotates_the_force(law):
    # F(R v, R t) = R F(v, t): a law sees the velocity relative to its element, never a fixed
    # direction of the plane (the body frame turns with the body). The implicit-function
    # gradient's tangent-angle derivative, J F - dF/dv J v, rests on it
    # (omegaturn.quasistatic.gradient). Rounding: 1e-13.
    v, t, w, sm = _inputs(np.random.default_rng(6))
    F = law.forces(v, t, w, smooth=sm)
    for a in (0.3, 2.0, -1.1):
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        FR = law.forces(v @ R.T, t @ R.T, w, smooth=sm)
        assert np.max(np.abs(FR - F @ R.T)) <= 1e-13 * np.max(np.abs(F))


def test_convex_dissipation_is_the_potential(law):
    if not law.convex:
        pytest.skip("no dissipation potential (solved by Newton iteration on the balance)")
    v, t, w, sm = _inputs(np.random.default_rng(5))
    F = law.forces(v, t, w, smooth=sm)
    h = 1e-6
    for k in range(2):
        dv = np.zeros(2)
        dv[k] = h
        g = (law.dissipation(v + dv, t, w, smooth=sm) - law.dissipation(v - dv, t, w, smooth=sm)) / (2 * h)
        assert np.max(np.abs(g + F[..., k])) <= 1e-6 * np.max(np.abs(F))  # -grad D = F


def test_force_scale_and_determinism(law):
    s = law.force_scale()
    assert np.isfinite(s) and s > 0
    v, t, w, sm = _inputs(np.random.default_rng(6))
    a = law.forces(v, t, w, smooth=sm, jacobian=True)
    b = law.forces(v.copy(), t.copy(), w.copy(), smooth=sm.copy(), jacobian=True)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    d = law.describe()
    assert d["medium"] == law.NAME
