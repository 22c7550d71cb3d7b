"""The numpy twin of the closed-form link kernel (omegaturn.quasistatic._coulomb_links_np; a
kernel test, so it reads the kernel modules): per-link terms against the compiled kernel's,
polished cycles against the compiled kernel's polished cycles, and that a one-gait ``simulate``
in a new process never loads numba (the start-up cost it exists to avoid)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omegaturn import Robot, TwoWave
from omegaturn.gaits import mirror, phase_grid
from omegaturn.io import load_gait
from omegaturn.quasistatic import GRAVITY, SolverSettings, rotation_per_cycle, simulate
from omegaturn.quasistatic import _coulomb_links as K
from omegaturn.quasistatic import _coulomb_links_np as KN
from omegaturn.quasistatic.scaling import power_of_two_inverse

ROOT = Path(__file__).resolve().parent.parent
S = SolverSettings()


def test_constants_are_the_compiled_kernels():
    # The twin keeps its own copies (importing the kernel module would import numba).
    assert (KN.KAPPA, KN.N_GAUSS, KN.POLISH, KN.POLISH_FLOOR, KN._FAB_CUT) == (
        K.KAPPA, K.N_GAUSS, K.POLISH, K.POLISH_FLOOR, K._FAB_CUT)


@pytest.mark.parametrize("regime", ["generic", "near-translating"])
def test_link_terms_match_the_compiled_kernel(regime):
    # Random links in both branches of the closed form (|b| L / R above and below KAPPA).
    rng = np.random.default_rng(7 if regime == "generic" else 8)
    P = 400
    c = rng.normal(0, 0.3, (P, 1, 2))
    a = rng.uniform(-np.pi, np.pi, P)
    t = np.stack([np.cos(a), np.sin(a)], -1)[:, None, :]
    uc = rng.normal(0, 1.0, (P, 1, 2))
    da = rng.normal(0, 2.0, (P, 1)) * (1.0 if regime == "generic" else 1e-3)
    W = rng.uniform(0.1, 2.0, (P, 1))
    L = np.array([0.14])
    xi = rng.normal(0, 1.0, (P, 3)) * np.array([1, 1, 1.0 if regime == "generic" else 1e-3])
    eps = rng.uniform(1e-6, 1e-2, P)
    D, g, H, fab = KN.link_terms((c, t, uc, da, W, L), xi, eps)
    Dk, Dline, gk, Hk, fabk = K.link_integrals(c[:, 0], t[:, 0], uc[:, 0], da[:, 0], W[:, 0], 0.14, xi, eps)
    # Same formulas term by term; numpy and numba round a few operations differently: 1e-12
    # relative to each quantity's scale (the Hessian's largest entry is ~W/eps).
    assert np.allclose(D, Dk, rtol=1e-12, atol=0)
    assert np.abs(g - gk).max() <= 1e-12 * np.abs(gk).max()
    assert np.all(np.abs(H - Hk).max((-1, -2)) <= 1e-12 * np.abs(Hk).max((-1, -2)))
    assert np.allclose(fab, fabk, rtol=1e-12, atol=0)
    assert np.allclose(KN.dissipation((c, t, uc, da, W, L), xi, eps), Dline, rtol=1e-12, atol=0)


def _kw(robot):
    fl = power_of_two_inverse(robot.body_length_m)
    fw = power_of_two_inverse(robot.masses.sum() * GRAVITY)
    return dict(link_length=robot.lengths * fl, masses=robot.masses * fw, gravity=GRAVITY,
                stages=S.eps_stages, tol=S.tol, max_iter=S.max_iter)


def _gaits():
    out = []
    for name in ("omega_turn", "offset_turn", "serpenoid"):
        g, robot, *_ = load_gait(ROOT / "examples" / f"{name}.json")
        out.append((name, g, robot))
    rng = np.random.default_rng(3)
    base = TwoWave.example()
    for k in range(3):  # random two-wave gaits on a per-link robot
        g = base.replace(a_f=base.a_f * rng.uniform(0.5, 1.2), A_o=base.A_o * rng.uniform(0.3, 1.2),
                         psi=rng.uniform(0, 2 * np.pi))
        robot = Robot(n_joints=g.n_joints, link_lengths_m=tuple(rng.uniform(0.1, 0.18, g.n_joints + 1)),
                      link_masses_kg=tuple(rng.uniform(0.1, 0.3, g.n_joints + 1)))
        out.append((f"random-{k}", g, robot))
    return out


@pytest.mark.parametrize("name,gait,robot", _gaits(), ids=lambda v: v if isinstance(v, str) else "")
def test_polished_cycles_agree_with_the_compiled_kernel(name, gait, robot):
    # The compiled kernel warm-starts each step from the last; the twin starts every step cold. Both
    # polish to a residual of 1e-13, so they land on the same minimizer of the smoothed dissipation:
    # body velocities within 1e-11 of their scale, the rotation per cycle within 1e-9 deg (what the
    # golden tests resolve). Unpolished, the compiled answer is only within the tolerance (1e-7):
    # the check that polish is what makes the paths agree.
    tau = phase_grid(128, midpoints=True)
    th, dth = gait.angles_and_rates(tau)
    sup = gait.support(tau)
    kw = _kw(robot)
    xa, ra = K.cycle_coulomb_exact(th, dth, support=sup, **kw)
    xb, rb = KN.cycle_links_numpy(th, dth, robot, support=sup, **kw)
    xc, rc = K.cycle_coulomb_exact(th, dth, support=sup, polish=False, **kw)
    assert ra.max() <= 1e-12 and rb.max() <= 1e-12 and rc.max() <= S.tol
    scale = np.abs(xa).max()
    assert np.abs(xa - xb).max() <= 1e-11 * scale
    rot = lambda x: np.degrees(x[:, 2].sum() * 2 * np.pi / 128)
    assert rot(xa) == pytest.approx(rot(xb), abs=1e-9)
    assert np.abs(xc - xa).max() <= 1e-5 * scale  # within the tolerance, not to rounding


def test_mirror_and_still_steps_on_the_numpy_twin():
    # Mirror symmetry exactly as on the compiled kernel (to 1e-12 deg), and steps without shape
    # change give xi = 0 and residual 0 (the kernel's rule).
    g = TwoWave.example()
    robot = Robot(n_joints=g.n_joints)
    tau = phase_grid(64, midpoints=True)
    rots = []
    for h in (g, mirror(g)):
        th, dth = h.angles_and_rates(tau)
        xi, res = KN.cycle_links_numpy(th, dth, robot, support=None, **_kw(robot))
        rots.append(np.degrees(xi[:, 2].sum() * 2 * np.pi / 64))
    assert rots[0] == pytest.approx(-rots[1], abs=1e-12) and abs(rots[0]) > 10
    th = np.zeros((4, g.n_joints))
    xi, res = KN.cycle_links_numpy(th, th, robot, support=None, **_kw(robot))
    assert np.all(xi == 0) and np.all(res == 0)


def test_simulate_and_fast_path_agree_to_the_tolerance():
    # simulate polishes, rotation_per_cycle (the optimizer's fast path) stops at tol = 1e-7:
    # measured 1.2e-7 deg apart for the example omega turn; 1e-5 deg is 100x that and still far
    # below anything reported (0.01 deg).
    g = TwoWave.example()
    robot = Robot(n_joints=g.n_joints)
    fast, ok = rotation_per_cycle(g, robot)
    res = simulate(g, robot)
    assert ok and res.converged and res.solver.n_steps == 64
    assert np.degrees(fast) == pytest.approx(res.rotation_deg_per_cycle, abs=1e-5)
    polished, _ = rotation_per_cycle(g, robot, polish=True)
    assert np.degrees(polished) == pytest.approx(res.rotation_deg_per_cycle, abs=1e-9)


def test_cli_simulate_does_not_load_numba():
    # The start-up cost (benchmarks/bench_startup.py): a one-gait simulate in a new process runs on
    # the numpy twin and never imports numba; its numbers equal the compiled kernel's to 1e-9 deg.
    code = ("import sys, json; from omegaturn.cli import main; rc = main(['simulate', "
            f"{str(ROOT / 'examples' / 'omega_turn.json')!r}, '--json']); "
            "print('NUMBA' if 'numba' in sys.modules else 'NONUMBA', file=sys.stderr); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip().endswith("NONUMBA")
    cli = json.loads(out.stdout)["rotation_deg_per_cycle"]
    g, robot, *_ = load_gait(ROOT / "examples" / "omega_turn.json")
    tau = phase_grid(64, midpoints=True)
    th, dth = g.angles_and_rates(tau)
    xa, _ = K.cycle_coulomb_exact(th, dth, support=None, **_kw(robot))
    assert cli == pytest.approx(np.degrees(xa[:, 2].sum() * 2 * np.pi / 64), abs=1e-9)


@pytest.mark.slow(reason="simulates long jobs on both paths")
def test_long_jobs_switch_to_the_compiled_kernel_with_the_same_numbers():
    # The twin's budget (NUMPY_LINKS_BUDGET time steps per process, here set to 5 one-gait solves of
    # 64 steps: the rule is the same for any budget, and the default's 64 twin solves cost seconds):
    # the first solves run on the twin, a later one loads numba, and every answer is the same to
    # 1e-9 deg (both polish to the same minimizer).
    code = ("import sys, json\n"
            "from omegaturn import TwoWave, Robot, simulate\n"
            "from omegaturn.quasistatic import balance\n"
            "balance.NUMPY_LINKS_BUDGET = 5 * 64\n"
            "g = TwoWave.example(); r = Robot(n_joints=g.n_joints); out = []\n"
            "for i in range(12):\n"
            "    out.append(('numba' in sys.modules, simulate(g, r).rotation_deg_per_cycle))\n"
            "print(json.dumps(out))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"}, check=False)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    loaded = [a for a, _ in out]
    assert loaded == [False] * loaded.count(False) + [True] * loaded.count(True)  # one switch, never back
    assert 2 <= loaded.count(False) <= 6 and loaded.count(True) >= 6  # twin first, compiled once the budget is spent
    rots = np.array([b for _, b in out])
    assert np.abs(rots - rots[0]).max() <= 1e-9
