"""Golden numbers: the headline results at default settings, pinned so that any change that shifts
them is seen (issues 10 and 11: refactors must be provably behaviour-neutral).

The values were measured on main before the redesign with
``omegaturn simulate examples/NAME.json --json`` (quasi-static, hard ground, 64 steps, closed-form
link friction). The balance is now solved past the tolerance to a residual of 1e-13 ("polish",
issue 10's start-up work): that moved them by 1.2e-7 deg and 3e-10 BL (omega turn), 3e-8 deg
(offset turn), from answers that were within the tolerance 1e-7 to answers that no longer depend on
the path to them (compiled or numpy kernel, warm or cold start). If a change moves one of them on purpose (a physics fix), update the number here in
the same commit and say why in its message.
"""

import math

import pytest

from omegaturn.io import load_gait
from omegaturn.media import parse_medium
from omegaturn.quasistatic import simulate

# (rotation deg per cycle, displacement body lengths per cycle)
GOLDEN_QS = {
    "omega_turn": (85.16482662866872, 0.13252727103719159),
    "serpenoid": (0.0, 0.011365411862178392),
    "offset_turn": (12.059048123452557, 0.01348963873324204),
}


@pytest.mark.parametrize("name", sorted(GOLDEN_QS))
def test_examples_hard_ground(name):
    """Tolerance 1e-9 deg / 1e-9 BL: the balance is polished to a relative residual of 1e-13, so the
    body velocities are within ~1e-13 of the minimizer (the compiled and the numpy kernel agree to
    6e-13 deg here); 1e-9 leaves room for floating-point reordering only, not for a changed model."""
    gait, robot = load_gait(f"examples/{name}.json")
    res = simulate(gait, robot)
    rot, disp = GOLDEN_QS[name]
    assert res.rotation_deg_per_cycle == pytest.approx(rot, abs=1e-9)
    assert res.displacement_bl_per_cycle == pytest.approx(disp, abs=1e-9)


def test_omega_turn_granular():
    """Granular RFT (plastic-6mm preset), non-convex balance solved to a relative residual of 1e-7:
    a different (equally valid) iteration path moves the rotation by up to ~1e-5 deg, so 1e-4."""
    gait, robot = load_gait("examples/omega_turn.json")
    res = simulate(gait, robot, parse_medium("granular:plastic-6mm"))
    assert res.rotation_deg_per_cycle == pytest.approx(57.24087340206632, abs=1e-4)
    assert res.displacement_bl_per_cycle == pytest.approx(0.1477658277750652, abs=1e-6)


def test_omega_turn_mujoco():
    """MuJoCo flat ground, one 4 s cycle: the simulation is deterministic for a given model, so a
    behaviour-neutral change reproduces it to round-off; 1e-6 deg allows for reordered sums."""
    pytest.importorskip("mujoco")
    from omegaturn.sim import SimSettings, run_trial
    gait, robot = load_gait("examples/omega_turn.json")
    tr = run_trial(gait, robot, sim=SimSettings(period_s=4.0, cycles=1))
    assert math.isfinite(tr.rotation_deg_per_cycle)
    assert tr.rotation_deg_per_cycle == pytest.approx(84.03219850963403, abs=1e-6)
