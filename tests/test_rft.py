"""Granular resistive force theory: the element law, its presets and user tables (CSV)."""

import functools
import json
import math

import numpy as np
import pytest

from omegaturn._validate import InputError
from omegaturn.cli import main
from omegaturn.io import load_gait
from omegaturn.media import Coulomb, parse_medium
from omegaturn.media.rft import (HALF_PI, PRESETS, GranularRFT, SurfaceRFT, TabulatedCurves,
                                 preset_table, read_curves_csv, write_curves_csv)
from omegaturn.quasistatic import SolverSettings, body_elements, simulate, wrench, wrench_jacobian
from omegaturn.robot import Robot

RNG = np.random.default_rng(5)


def _random_elements(n=300, shape=None):
    shape = (n,) if shape is None else shape
    v = RNG.normal(size=shape + (2,))
    a = RNG.uniform(0, 2 * np.pi, shape)
    t = np.stack([np.cos(a), np.sin(a)], -1)
    w = RNG.uniform(0.1, 2.0, shape)
    return v, t, w


@functools.cache
def _laws():
    """The preset laws and one read from a CSV table, built when a test first asks (about 1 s: at
    import, every pytest-xdist worker would pay for it while collecting)."""
    laws = {name: GranularRFT.from_preset(name) for name in PRESETS}
    laws["csv"] = GranularRFT.from_csv(preset_table("glass-3mm-cp"))
    return laws


LAW_NAMES = [*PRESETS, "csv"]  # the keys of _laws()


@pytest.fixture(scope="module")
def omega():
    from pathlib import Path
    return load_gait(Path(__file__).resolve().parent.parent / "examples" / "omega_turn.json")


# --------------------------------------------------------------------------------------------
# Reduction to isotropic Coulomb friction
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("law", [
    GranularRFT.isotropic(0.3),
    # The Maladen form with C_S = C_L = 0 is isotropic too: f_par = mu cos, f_perp = mu sin.
    GranularRFT(curves=SurfaceRFT(mu_sliding=0.1, k_plow=0.2, C_S=0.0, C_F=1.0, C_L=0.0, cot_gamma0=1.0)),
], ids=["k_plow=0", "C_S=C_L=0"])
def test_equal_constant_responses_are_coulomb(law):
    """Equal, constant normal and tangential responses = Coulomb, smoothing included."""
    mu = law.curve(np.array([0.0]))[0][0]
    assert mu == pytest.approx(0.3)  # both cases: total friction coefficient 0.3 (1e-12)
    v, t, w = _random_elements()
    for smooth in (1e-6, 0.3):
        F, J = law.forces(v, t, w, smooth=smooth, jacobian=True)
        Fc, Jc = Coulomb(mu).forces(v, t, w, smooth=smooth, jacobian=True)
        # Only the harmonic a_0 = b_0 = mu survives the projection: same algebra to rounding.
        assert np.max(np.abs(F - Fc)) < 1e-12
        assert np.max(np.abs(J - Jc)) < 1e-9


def test_isotropic_table_is_coulomb():
    """A CSV-style table of f_par = mu cos, f_perp = mu sin reproduces Coulomb forces."""
    ang = np.arange(0, 91, 5.0)
    tab = TabulatedCurves(tuple(ang), tuple(0.4 * np.cos(np.radians(ang))), tuple(0.4 * np.sin(np.radians(ang))))
    law = GranularRFT(curves=tab, preset="")
    v, t, w = _random_elements()
    # Periodic cubic spline of a sinusoid on a 5-deg grid: error ~ (5 deg)^4 / 384 ~ 1e-6 relative.
    err = np.max(np.abs(law.forces(v, t, w, smooth=1e-4) - Coulomb(0.4).forces(v, t, w, smooth=1e-4)))
    assert err < 2e-6 * 0.4 * w.max()


def test_isotropic_law_simulates_like_coulomb(omega):
    gait, robot = omega
    a = simulate(gait, robot, GranularRFT.isotropic(0.3))
    # The same point quadrature along the links (the default Coulomb backend integrates exactly).
    b = simulate(gait, robot, Coulomb(), SolverSettings(backend="compiled"))
    # Same balance, solved by two paths to the same tolerance (relative residual 1e-7): 1e-5 deg.
    assert a.converged and b.converged
    assert a.rotation_deg_per_cycle == pytest.approx(b.rotation_deg_per_cycle, abs=1e-5)
    assert a.displacement_bl_per_cycle == pytest.approx(b.displacement_bl_per_cycle, abs=1e-7)


# --------------------------------------------------------------------------------------------
# Properties of the law
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", LAW_NAMES)
def test_forces_odd_in_velocity_and_mirror_symmetric(name):
    law = _laws()[name]
    v, t, w = _random_elements()
    F = law.forces(v, t, w, smooth=0.05)
    # Odd polynomial lift: exact up to rounding.
    assert np.max(np.abs(law.forces(-v, t, w, smooth=0.05) + F)) < 1e-13
    # Reflection across the x-axis (y -> -y) of velocity and tangent reflects the force.
    Rm = np.array([1.0, -1.0])
    assert np.max(np.abs(law.forces(v * Rm, t * Rm, w, smooth=0.05) - F * Rm)) < 1e-13
    # Rotation invariance: rotating v and t together rotates F.
    c, s = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s], [s, c]])
    assert np.max(np.abs(law.forces(v @ R.T, t @ R.T, w, smooth=0.05) - F @ R.T)) < 1e-12


@pytest.mark.parametrize("name", LAW_NAMES)
def test_rate_independent_and_dissipative(name):
    law = _laws()[name]
    v, t, w = _random_elements()
    F = law.forces(v, t, w, smooth=1e-3)
    # Speed does not matter: scaling v and the rounding speed together leaves F unchanged (1e-13).
    assert np.max(np.abs(law.forces(7.5 * v, t, w, smooth=7.5e-3) - F)) < 1e-13
    # Every element dissipates power and its force opposes each velocity component.
    psi = np.linspace(0, 2 * np.pi, 3601)
    u = np.stack([np.cos(psi), np.sin(psi)], -1)
    tx = np.broadcast_to([1.0, 0.0], u.shape)
    Fu = law.forces(u, tx, np.ones(psi.size), smooth=1e-12)
    assert np.all(np.sum(Fu * u, -1) < 0)
    assert np.all(Fu[:, 0] * u[:, 0] <= 1e-15) and np.all(Fu[:, 1] * u[:, 1] <= 1e-15)


@pytest.mark.parametrize("name", LAW_NAMES)
@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_jacobian_matches_finite_differences(name, backend):
    law = _laws()[name]
    v, t, w = _random_elements(60)
    for smooth in (1e-2, 0.5):
        F, J = law.forces(v, t, w, smooth=smooth, jacobian=True, backend=backend)
        h = 1e-6
        Jn = np.empty_like(J)
        for j in range(2):
            dv = np.zeros_like(v)
            dv[:, j] = h
            Jn[:, :, j] = (law.forces(v + dv, t, w, smooth=smooth, backend=backend)
                           - law.forces(v - dv, t, w, smooth=smooth, backend=backend)) / (2 * h)
        # Central differences: truncation ~ h^2 |F'''| / 6 and rounding ~ 1e-16 / h: 1e-6 relative.
        assert np.max(np.abs(J - Jn)) < 1e-6 * max(1.0, np.max(np.abs(J)))


def test_compiled_kernels_match_numpy():
    law = _laws()["glass-3mm-lp"]
    v, t, w = _random_elements(shape=(7, 40))
    sm = RNG.uniform(0, 0.3, (7, 1))
    F1, J1 = law.forces(v, t, w, smooth=sm, jacobian=True)
    F2, J2 = law.forces(v, t, w, smooth=sm, jacobian=True, backend="numpy")
    # Same arithmetic in another order: rounding only.
    assert np.max(np.abs(F1 - F2)) < 1e-13 and np.max(np.abs(J1 - J2)) < 1e-12
    # The fused wrench kernel of the solver against force contract + wrench assembly.
    p = RNG.normal(size=(7, 40, 2)) * 0.3
    xi = RNG.normal(size=(7, 3))
    vel = np.stack([xi[:, None, 0] - xi[:, None, 2] * p[..., 1] + v[..., 0],
                    xi[:, None, 1] + xi[:, None, 2] * p[..., 0] + v[..., 1]], -1)
    Fx, dF = law.forces(vel, t, w, smooth=sm, jacobian=True, backend="numpy")
    R, fabs, Jw = law.balance(xi, np.arange(7), p, v, t, w, np.ravel(sm), jacobian=True)
    assert np.max(np.abs(R - wrench(Fx, p))) < 1e-12
    assert np.max(np.abs(fabs - np.linalg.norm(Fx, axis=-1).sum(-1))) < 1e-12
    assert np.max(np.abs(Jw - wrench_jacobian(dF, p))) < 1e-11


def test_block_kernel_is_each_element_alone():
    """The compiled law evaluates elements a block at a time (``media/_rft_kernel.py``): three
    blocks and a part of one, elements at rest (no rounding) among them, give each element's
    numbers exactly as the element alone does; the solver's wrench, sum |F| and Jacobian are the
    element sums taken in order (exact: ``==``, the same operations in the same order)."""
    from omegaturn.media._rft_kernel import _BLOCK, rft_balance, rft_forces
    law = _laws()["plastic-6mm"]
    n = 3 * _BLOCK + 88
    v, t, w = _random_elements(n)
    sm = RNG.uniform(0, 0.3, n)
    v[::9] = 0.0
    sm[::18] = 0.0  # every 18th element at rest with no rounding: no force
    C = law._coefs
    for jac in (False, True):
        out = rft_forces(v, t, w, sm, C, jac)
        alone = [rft_forces(v[i:i + 1], t[i:i + 1], w[i:i + 1], sm[i:i + 1], C, jac) for i in range(n)]
        F = out[0] if jac else out
        assert np.array_equal(F, np.concatenate([a[0] if jac else a for a in alone]))
        if jac:
            assert np.array_equal(out[1], np.concatenate([a[1] for a in alone]))
    assert np.all(F[::18] == 0.0) and np.all(out[1][::18] == 0.0) and np.all(np.isfinite(F))
    # One problem of 108 elements (the default 9 links x 12 points), at rest elements included.
    P = 108
    p, u = RNG.normal(size=(2, 1, P, 2)) * 0.2
    tt = t[None, :P]
    ww = w[None, :P]
    xi = np.array([[0.1, -0.2, 0.7]])
    u[0, ::10] = -(xi[0, :2] + xi[0, 2] * np.stack([-p[0, ::10, 1], p[0, ::10, 0]], -1))  # v = 0 there
    R, fabs, J = rft_balance(xi, np.array([0]), p, u, tt, ww, np.array([0.0]), C, True)
    vel = np.stack([xi[0, 0] - xi[0, 2] * p[0, :, 1] + u[0, :, 0], xi[0, 1] + xi[0, 2] * p[0, :, 0] + u[0, :, 1]], -1)
    Fe, dFe = rft_forces(vel, tt[0], ww[0], np.zeros(P), C, True)
    rest = np.hypot(vel[:, 0], vel[:, 1]) == 0.0
    assert rest.sum() >= 10
    fx = fy = tz = fa = 0.0
    Js = [0.0] * 9
    for q in range(P):
        if rest[q]:
            continue
        (Fx, Fy), (d00, d01), (d10, d11) = Fe[q], dFe[q, 0], dFe[q, 1]
        px, py = p[0, q]
        fx += Fx
        fy += Fy
        tz += px * Fy - py * Fx
        fa += math.sqrt(Fx * Fx + Fy * Fy)
        g02, g12 = -d00 * py + d01 * px, -d10 * py + d11 * px
        for r, x in enumerate((d00, d01, g02, d10, d11, g12, px * d10 - py * d00, px * d11 - py * d01,
                               px * g12 - py * g02)):
            Js[r] += x
    assert R[0].tolist() == [fx, fy, tz] and fabs[0] == fa and J[0].ravel().tolist() == Js


@pytest.mark.parametrize("name", list(PRESETS))
def test_sideways_drag_exceeds_axial_drag(name):
    """A straight body dragged sideways meets more resistance than one dragged along its axis."""
    robot = Robot()
    law = _laws()[name]
    theta = np.zeros((1, robot.n_joints))
    el = body_elements(theta, theta, robot, n_quad=6, frame="head")
    for_side = law.forces(np.broadcast_to([0.0, 1.0], el.p.shape), el.t, el.w, smooth=1e-9).sum(-2)
    for_axis = law.forces(np.broadcast_to([1.0, 0.0], el.p.shape), el.t, el.w, smooth=1e-9).sum(-2)
    ratio = np.linalg.norm(for_side) / np.linalg.norm(for_axis)
    # The resistances are f_perp(90 deg) and f_par(0 deg) times the weight: their ratio is the
    # preset's anisotropy, at least 2.9 for every preset (>= 2 leaves room for any refit).
    assert ratio == pytest.approx(law.anisotropy, rel=1e-9)
    assert ratio > 2.0


def test_harmonic_series_follows_the_analytic_curves():
    psi = np.linspace(0, HALF_PI, 1801)
    for name in PRESETS:
        law = _laws()[name]
        fp, fn = law.curve(psi)
        tp, tn = law.curves.f_par(psi), law.curves.f_perp(psi)
        # f_perp is smooth on the circle: spectral accuracy (1e-5 of its peak with 16 harmonics).
        assert np.max(np.abs(fn - tn)) < 1e-5 * tn.max()
        # Maladen's axial fit has a cusp at psi = 0 (slope C_L != 0 after the even extension):
        # 1/K convergence there, 2.5 % of the peak; away from it (> 15 deg) 0.3 %.
        assert np.max(np.abs(fp - tp)) < 0.025 * tp.max()
        far = psi > math.radians(15)
        assert np.max(np.abs(fp - tp)[far]) < 0.003 * tp.max()
        # Continuity at the symmetry points holds exactly for the odd harmonics.
        assert abs(law.curve(np.array([HALF_PI]))[0][0]) < 1e-14
        assert abs(law.curve(np.array([0.0]))[1][0]) < 1e-14


# --------------------------------------------------------------------------------------------
# Tables (CSV)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(PRESETS))
def test_csv_of_a_preset_reproduces_the_preset(name, tmp_path, omega):
    law = _laws()[name]
    path = write_curves_csv(tmp_path / f"{name}.csv", law)
    user = parse_medium(f"granular:{path}")
    v, t, w = _random_elements()
    F, Fu = law.forces(v, t, w, smooth=1e-3), user.forces(v, t, w, smooth=1e-3)
    # Periodic cubic spline through 1-deg samples of the law's own series, projected again:
    # 1e-5 of the largest force (the spline error at the smoothed cusp dominates).
    assert np.max(np.abs(F - Fu)) < 1e-5 * np.max(np.abs(F))
    gait, robot = omega
    settings = SolverSettings(n_steps=32, n_quad=6)
    a = simulate(gait, robot, law, settings).rotation_deg_per_cycle
    b = simulate(gait, robot, user, settings).rotation_deg_per_cycle
    assert a == pytest.approx(b, abs=1e-3)  # forces agree to 1e-5: rotation to 1e-3 deg


@pytest.mark.parametrize("name", list(PRESETS))
def test_shipped_tables_are_the_presets(name):
    """data/granular_NAME.csv holds the preset's curves (regenerated, compared to 1e-9)."""
    tab = read_curves_csv(preset_table(name))
    fp, fn = _laws()[name].curve(np.radians(np.asarray(tab.attack_angle_deg)))
    assert np.max(np.abs(np.asarray(tab.f_parallel) - np.maximum(fp, 0))) < 1e-9  # 10 digits written
    assert np.max(np.abs(np.asarray(tab.f_perpendicular) - np.maximum(fn, 0))) < 1e-9


def _write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


GOOD = "attack_angle_deg,f_parallel,f_perpendicular\n0,0.3,0\n30,0.35,0.6\n60,0.2,0.8\n90,0,0.85\n"


@pytest.mark.parametrize("text, field", [
    ("angle,f_parallel,f_perpendicular\n0,1,0\n", "attack_angle_deg"),
    ("attack_angle_deg,f_parallel\n0,1\n", "f_perpendicular"),
    (GOOD.replace("0.35", "abc"), "f_parallel"),
    (GOOD.replace("\n0,0.3,0", "\n5,0.3,0"), "attack_angle_deg"),
    (GOOD.replace("60,0.2", "20,0.2"), "attack_angle_deg"),
    (GOOD.replace("0.6", "-0.6"), "f_perpendicular"),
    (GOOD.replace("0,0.3,0\n", "0,0.3,0.2\n"), "f_perpendicular"),
    (GOOD.replace("90,0,", "90,0.3,"), "f_parallel"),
    ("attack_angle_deg,f_parallel,f_perpendicular\n0,1,0\n90,0,1\n", "attack_angle_deg"),
    ("# only a comment\n", "medium"),
])
def test_bad_tables_name_the_field(tmp_path, text, field):
    with pytest.raises(InputError) as e:
        GranularRFT.from_spec(_write(tmp_path, text))
    msg = str(e.value)
    assert msg.startswith(field) and "\n" not in msg


def test_good_table_with_comments_and_extra_columns(tmp_path):
    text = "# measured drag, N per unit load\n" + GOOD.replace("f_perpendicular\n", "f_perpendicular,note\n")
    text = text.replace("0.85\n", "0.85,broadside\n")
    law = GranularRFT.from_spec(_write(tmp_path, text))
    fp, fn = law.curve(np.radians([0.0, 30.0, 60.0, 90.0]))
    # The spline passes through the samples; 16 harmonics of a C2 spline: within 2 % of the peak.
    assert np.allclose(fp, [0.3, 0.35, 0.2, 0.0], atol=0.02 * 0.35)
    assert np.allclose(fn, [0.0, 0.6, 0.8, 0.85], atol=0.02 * 0.85)
    json.dumps(law.describe())  # plain JSON types


def test_specs_and_presets():
    assert parse_medium("granular").preset == "plastic-6mm"  # the paper's pool is the default
    assert GranularRFT() == GranularRFT.from_preset("plastic-6mm")
    for name in PRESETS:
        assert parse_medium(f"granular:{name}").preset == name
    with pytest.raises(InputError, match="granular preset 'sand' is not one of"):
        parse_medium("granular:sand")
    with pytest.raises(InputError, match="cannot read granular table"):
        parse_medium("granular:/nonexistent/table.csv")
    with pytest.raises(InputError, match="C_L"):
        SurfaceRFT(mu_sliding=0.1, k_plow=1.0, C_S=1.0, C_F=0.5, C_L=-0.6, cot_gamma0=2.0)
    with pytest.raises(InputError, match="n_harmonics"):
        GranularRFT(n_harmonics=0)


# --------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------

def test_cli_simulate_granular(capsys, examples_dir, tmp_path):
    g = str(examples_dir / "omega_turn.json")
    assert main(["simulate", g, "--medium", "granular:glass-3mm-lp", "--steps", "32", "--quad", "6"]) == 0
    assert "rotation per cycle" in capsys.readouterr().out
    csv = write_curves_csv(tmp_path / "mine.csv", _laws()["plastic-6mm"])
    assert main(["simulate", g, "--medium", f"granular:{csv}", "--steps", "32", "--quad", "6", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["converged"] is True
    for bad in ("granular:nope", f"granular:{_write(tmp_path, GOOD.replace('0.35', 'x'), 'bad.csv')}"):
        assert main(["simulate", g, "--medium", bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("omegaturn: error:") and err.count("\n") == 1
