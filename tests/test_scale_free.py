"""Quasi-static motion does not depend on the scale of the loads (issue 10, "silent wrong numbers").

Every force law is linear in the element load and the balance is homogeneous in the forces, so
multiplying every mass, or every coefficient of a law, by any factor must give the same motion.
Before the solve was made dimensionless, ``link_mass_kg = 1e-300`` gave +108 deg instead of
+85.16 deg for the example omega turn, reported as converged. Here each scale from 1e-300 upwards
either gives the unscaled rotation to 1e-9 deg, or is refused with one line naming the field.

Tolerance 1e-9 deg: the rescaled problem differs from the unscaled one only by the rounding of
its inputs (the solver works in units where the weight and the law's force scale are of order
one, :mod:`omegaturn.quasistatic.scaling`); the Newton iterations converge quadratically far
below the residual tolerance, so the answers agree to ~1e-12 deg and 1e-9 leaves room for one
extra or one fewer iteration, not for a wrong model.
"""

import numpy as np
import pytest

from omegaturn import Robot, TwoWave
from omegaturn._validate import InputError
from omegaturn.media import AnisotropicCoulomb, Coulomb, Viscous
from omegaturn.media.rft import GranularRFT, TabulatedCurves
from omegaturn.quasistatic import SolverSettings, rotation_per_cycle, simulate

GAIT = TwoWave.example()
ROBOT = Robot()
FAST = SolverSettings(n_steps=32, n_quad=4, refine=False)
SCALES = [1e-300, 1e-200, 1e-120, 1e-40, 1e-3, 1.0, 1e3, 1e40, 1e120, 1e200, 1e300]
TOL_DEG = 1e-9


def _deg(robot, law, solver=FAST):
    rot, ok = rotation_per_cycle(GAIT, robot, law, solver)
    assert ok, "the solve must converge at every representable scale"
    return float(np.degrees(rot))


def _check(make, scale, reference, field):
    """``make(scale)`` builds the scaled input; it is either refused naming ``field`` or exact."""
    try:
        robot, law, solver = make(scale)
    except InputError as e:
        assert str(e).startswith(field) and "\n" not in str(e)
        assert scale > 1, "only scales above the field's physical range may be refused"
        return
    assert _deg(robot, law, solver) == pytest.approx(reference, abs=TOL_DEG)


@pytest.mark.parametrize("scale", SCALES)
def test_link_mass_scale(scale):
    ref = _deg(ROBOT, None)
    _check(lambda s: (ROBOT.with_(link_mass_kg=0.2 * s), None, FAST), scale, ref, "link_mass_kg")


@pytest.mark.parametrize("scale", SCALES)
def test_link_masses_scale(scale):
    masses = tuple(0.1 + 0.05 * k for k in range(ROBOT.n_links))
    ref = _deg(ROBOT.with_(link_masses_kg=masses), None)
    _check(lambda s: (ROBOT.with_(link_masses_kg=tuple(m * s for m in masses)), None, FAST),
           scale, ref, "link_masses_kg")


LAWS = {
    # The numpy path evaluates mu (the compiled Coulomb kernels drop it, as it cancels).
    "coulomb-numpy": (lambda s: Coulomb(mu=0.3 * s), "mu", SolverSettings(n_steps=32, n_quad=4, refine=False,
                                                                          backend="numpy")),
    "viscous": (lambda s: Viscous(c_t=1.0 * s, c_n=2.0 * s), "c_t", FAST),
    "anisotropic": (lambda s: AnisotropicCoulomb(0.11 * s, 0.14 * s, 0.19 * s), "mu_forward", FAST),
}


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("name", sorted(LAWS))
def test_law_coefficient_scale(name, scale):
    make_law, field, solver = LAWS[name]
    ref = _deg(ROBOT, make_law(1.0), solver)
    _check(lambda s: (ROBOT, make_law(s), solver), scale, ref, field)


def _granular_table(scale):
    base = GranularRFT.from_preset("plastic-6mm")
    ang = np.arange(0.0, 91.0, 5.0)
    fp, fn = base.curve(np.radians(ang))
    fp[-1], fn[0] = 0.0, 0.0
    curves = TabulatedCurves(tuple(ang), tuple(np.maximum(fp, 0) * scale), tuple(np.maximum(fn, 0) * scale))
    return GranularRFT(curves=curves, preset="")


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-50, 1e50, 1e200, 1e300])
def test_granular_table_scale(scale):
    # A measured table in any force unit (its common factor does not change the motion): the
    # scaled table of issue 10 (1e-200) gave +163.9 deg instead of +57.
    solver = SolverSettings(n_steps=16, refine=False)
    ref = _deg(ROBOT, _granular_table(1.0), solver)
    assert _deg(ROBOT, _granular_table(scale), solver) == pytest.approx(ref, abs=TOL_DEG)


@pytest.mark.parametrize("length", [1e-149, 1e-120, 1e-20, 1e-10, 1e-8, 1e-7, 1e-4, 5.0])
@pytest.mark.parametrize("law", [None, Viscous()], ids=["coulomb", "viscous"])
def test_length_scale(length, law):
    """Lengths scale the translation and leave the rotation (the body frame's turn) unchanged: the
    rotation to 1e-9 deg and the displacement in body lengths to 1e-9 relative. Links of 1e-10 to
    1e-7 m (inside the loads' 2^-32..2^32 range, so not rescaled) converged at no time step, and at
    1e-200 m the displacement read 0.0 BL (its square underflowed), both as converged runs. Links
    below 1e-150 m are refused (Robot: squared lengths and areas in body lengths must stay normal
    floats), the 1e-149 m body still 9 links of its width ratio."""
    ref = simulate(GAIT, ROBOT, law, FAST).metrics()
    robot = ROBOT.with_(link_length_m=length, link_width_m=length * ROBOT.link_width_m / ROBOT.link_length_m)
    m = simulate(GAIT, robot, law, FAST).metrics()
    assert m["converged"]
    assert m["rotation_deg_per_cycle"] == pytest.approx(ref["rotation_deg_per_cycle"], abs=TOL_DEG)
    assert m["displacement_bl_per_cycle"] == pytest.approx(ref["displacement_bl_per_cycle"], rel=1e-9)
    # the self-collision clearance scales with the body (at 1e-250 m its squares underflowed: a
    # collision of a body that has none)
    assert m["self_collision"] == ref["self_collision"]
    assert m["min_clearance_m"] / robot.body_length_m == pytest.approx(ref["min_clearance_m"] / ROBOT.body_length_m,
                                                                      rel=1e-9)


def test_extremes_at_once():
    # Tiny masses and tiny coefficients together: the two rescalings are applied one after the
    # other (their product alone would overflow).
    solver = LAWS["coulomb-numpy"][2]
    ref = _deg(ROBOT, Coulomb(0.3), solver)
    tiny = _deg(ROBOT.with_(link_mass_kg=1e-300), Coulomb(mu=1e-300), solver)
    assert tiny == pytest.approx(ref, abs=TOL_DEG)


def test_issue_case_example_omega_turn():
    """The reported case, at default settings: +85.16 deg, not +108.07 deg."""
    res = simulate(GAIT, ROBOT.with_(link_mass_kg=1e-300))
    assert res.converged
    ref = simulate(GAIT, ROBOT).rotation_deg_per_cycle
    assert res.rotation_deg_per_cycle == pytest.approx(ref, abs=TOL_DEG)
