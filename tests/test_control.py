"""The amplitude admittance controller (eq. 6), plain numpy: exactness, equilibria, stability."""

import math

import numpy as np
import pytest

from omegaturn.control import (PAPER_GAINS, AdmittanceController, AdmittanceSettings, AmplitudeDynamics,
                               nominal_gait, wave_basis)
from omegaturn.gaits import Geometric, Offset, TwoWave

D = math.pi / 180
OMEGA = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=38 * D, gamma=0.14, phi_f=154 * D, A_o=45 * D,
                phi_o=-149 * D, psi=135 * D)
RAW = AdmittanceSettings(torque_reference="raw", deadband_nm=0.0, filter_s=0.0, torque_unit_nm=1.0)


def ticks(period=10.0, rate=50.0, cycles=1):
    return np.arange(int(cycles * period * rate) + 1) / rate


@pytest.mark.parametrize("gait", [OMEGA, Geometric(n_joints=7, k_f=1.5, a_f=30 * D, gamma=0.5, phi_f=0.0,
                                                   A_o=30 * D, phi_o=0.3, psi=1.0),
                                  Offset(n_joints=6, k=1.5, A=45 * D, kappa=20 * D)])
def test_zero_external_torque_reproduces_open_loop_exactly(gait):
    """tau_ext = 0: compliant commands are bit-for-bit the open-loop commands (same code path) and
    equal the gait's own angles to float accuracy (1e-12 rad: two algebraically equal formulas)."""
    open_loop = AdmittanceController(gait, period_s=10.0, theta_max=math.pi, settings=RAW.with_(compliant=False))
    compliant = AdmittanceController(gait, period_s=10.0, theta_max=math.pi, settings=RAW)
    zeros = np.zeros(gait.n_joints)
    for t in ticks():
        a = open_loop.step(t, zeros)
        b = compliant.step(t, zeros)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(a, gait.angles(np.asarray(2 * math.pi * t / 10.0)), atol=1e-12)
    np.testing.assert_array_equal(compliant.deviation, 0.0)


def test_open_loop_ignores_torques():
    c = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=RAW.with_(compliant=False))
    for t in ticks():
        cmd = c.step(t, np.full(8, 1.3))
    np.testing.assert_allclose(cmd, OMEGA.angles(np.asarray(2 * math.pi)), atol=1e-12)


def test_step_response_matches_closed_form_and_is_stable():
    """Paper's gains M = 1, B = 8, K = 8: poles -4 +- 2 sqrt 2 (real, negative: overdamped, no
    overshoot). The zero-order-hold update is exact for a constant force, so the discrete response
    equals the closed form at every tick (1e-12)."""
    m, b, k = PAPER_GAINS
    dyn = AmplitudeDynamics(2, m, b, k)
    poles = np.sort(dyn.poles.real)
    np.testing.assert_allclose(poles, [-4 - 2 * math.sqrt(2), -4 + 2 * math.sqrt(2)], atol=1e-12)
    assert np.all(dyn.poles.imag == 0)
    f = np.array([0.8, -0.4])
    s1, s2 = poles
    xs = []
    for j in range(1, 501):
        x = dyn.step(0.02, f)
        t = 0.02 * j
        closed = f / k * (1 - (s2 * math.exp(s1 * t) - s1 * math.exp(s2 * t)) / (s2 - s1))
        np.testing.assert_allclose(x, closed, atol=1e-12)
        xs.append(x.copy())
    xs = np.array(xs)
    assert np.all(np.diff(xs[:, 0]) >= -1e-15)  # monotone rise: no overshoot
    np.testing.assert_allclose(xs[-1], dyn.equilibrium(f), rtol=1e-4)  # 10 s >> 1/|slow pole| = 0.85 s


@pytest.mark.parametrize("dt", [1e-3, 0.02, 0.5, 5.0])
def test_discretization_stable_for_any_step(dt):
    dyn = AmplitudeDynamics(1, 1.0, 0.5, 400.0)  # light damping, stiff: explicit Euler would blow up at 0.02
    dyn.x[:] = 1.0
    peak = max(abs(dyn.step(dt, [0.0])[0]) for _ in range(int(20 / dt) + 1))
    assert peak <= 1.0 + 1e-12  # energy never grows


@pytest.mark.parametrize("unit", [1.0, 4.0])
def test_constant_torque_reaches_static_equilibrium(unit):
    """A constant external torque pattern at frozen phase (period 1e9 s: J constant over the run)
    drives A to K (A - A_0) = J tau_ext / unit (eq. 6 at rest); relative 1e-6 after 30 s (slow
    pole 1.17/s)."""
    tau_ext = np.array([0.3, -0.2, 0.1, 0.0, 0.25, -0.1, 0.05, 0.2])
    c = AdmittanceController(OMEGA, period_s=1e9, theta_max=math.pi, settings=RAW.with_(torque_unit_nm=unit))
    for t in np.arange(0, 30.0, 0.02):
        c.step(t, -tau_ext)  # the servo holds against the environment: tau_servo = -tau_ext
    J = wave_basis(OMEGA).sines(c.phase(t))
    np.testing.assert_allclose(PAPER_GAINS[2] * unit * c.deviation, J @ tau_ext, rtol=1e-6)
    np.testing.assert_allclose(c.amplitudes - wave_basis(OMEGA).amplitudes(c.phase(t)), c.deviation, atol=1e-15)


def test_external_torque_makes_the_joint_yield():
    """The environment pushing joint 3 in +theta (servo torque < 0) raises joint 3's command."""
    c = AdmittanceController(OMEGA, period_s=1e9, theta_max=math.pi, settings=RAW)
    ref = AdmittanceController(OMEGA, period_s=1e9, theta_max=math.pi, settings=RAW.with_(compliant=False))
    push = np.zeros(8)
    push[2] = -0.5
    for t in np.arange(0, 5.0, 0.02):
        cmd, base = c.step(t, push), ref.step(t, np.zeros(8))
    assert cmd[2] - base[2] > 0.01  # rad; = J_3^T K^-1 J_3 * 0.5 > 0 at any phase where J_3 != 0


def test_deadband_filter_and_limits():
    s = AdmittanceSettings(torque_reference="raw", deadband_nm=0.2, filter_s=0.0)
    c = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=s)
    for t in ticks():
        c.step(t, np.full(8, 0.15))  # inside the deadband: no effect at all
    np.testing.assert_array_equal(c.deviation, 0.0)
    c.step(10.02, np.full(8, -0.5))
    np.testing.assert_allclose(c.tau_ext, 0.3)  # soft deadband: 0.5 - 0.2
    # Filter: a step of torque reaches 1 - e^-1 of its value after one time constant.
    f = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi,
                             settings=AdmittanceSettings(torque_reference="raw", deadband_nm=0.0, filter_s=0.1))
    for t in np.arange(0, 0.1 + 1e-9, 0.001):
        f.step(t, np.full(8, -1.0))
    np.testing.assert_allclose(f.tau_ext, 1 - math.exp(-1), rtol=1e-3)
    # Deviation limit and joint limit.
    lim = AdmittanceController(OMEGA, period_s=1e9, theta_max=60 * D,
                               settings=RAW.with_(max_deviation_deg=10.0, stiffness=0.01))
    for t in np.arange(0, 20.0, 0.02):
        cmd = lim.step(t, np.full(8, -50.0))
    assert np.all(np.abs(lim.deviation) <= 10 * D + 1e-15)
    assert np.all(np.abs(cmd) <= 60 * D + 1e-15)


def test_nominal_amplitudes_and_jacobians():
    """A_0 overrides the gait's amplitude parameters (a_f, A_o); J is the paper's sine terms
    ("sines") or d theta / d (a_f, A_o) ("parameters", checked against central differences of the
    gait's own angles: error O(h^2) ~ 1e-10)."""
    s = RAW.with_(nominal_amplitudes_deg=(45.0, 45.0))
    g = nominal_gait(OMEGA, s)
    assert (g.a_f, g.A_o) == (pytest.approx(45 * D), pytest.approx(45 * D)) and g.psi == OMEGA.psi
    c = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=s)
    c.step(0.0, np.zeros(8))
    af, ao = g.wave_amplitudes(np.asarray(0.0))
    np.testing.assert_allclose(c.amplitudes, [af, ao], atol=1e-15)
    i = np.arange(1, 9)
    tau = 0.7
    np.testing.assert_allclose(c.jacobian(tau), np.stack([np.sin(tau + OMEGA.psi + 2 * np.pi * 1.5 * i / 8),
                                                          np.sin(tau + 2 * np.pi * i / 8)]), atol=1e-15)
    p = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=RAW.with_(jacobian="parameters"))
    h = 1e-5
    fd = np.stack([(OMEGA.replace(a_f=OMEGA.a_f + h).angles(np.asarray(tau))
                    - OMEGA.replace(a_f=OMEGA.a_f - h).angles(np.asarray(tau))) / (2 * h),
                   (OMEGA.replace(A_o=OMEGA.A_o + h).angles(np.asarray(tau))
                    - OMEGA.replace(A_o=OMEGA.A_o - h).angles(np.asarray(tau))) / (2 * h)])
    np.testing.assert_allclose(p.jacobian(tau), fd, atol=1e-9)


def test_parameters_mode_zero_torque_is_open_loop_too():
    p = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=RAW.with_(jacobian="parameters"))
    for t in ticks()[::25]:
        np.testing.assert_allclose(p.step(t, np.zeros(8)), OMEGA.angles(np.asarray(2 * math.pi * t / 10)), atol=1e-12)


def test_single_wave_gait_has_one_amplitude():
    g = Offset(n_joints=8, k=1.5, A=45 * D, kappa=20 * D)
    c = AdmittanceController(g, period_s=10.0, theta_max=math.pi, settings=RAW)
    c.step(0.0, np.zeros(8))
    assert c.basis.names == ("A",) and c.amplitudes.shape == (1,)


def test_bad_input():
    with pytest.raises(ValueError, match="baseline"):
        AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=AdmittanceSettings())
    with pytest.raises(ValueError, match="baseline"):
        AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, baseline=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="damping"):
        AdmittanceSettings(damping=0.0)
    with pytest.raises(ValueError, match="nominal_amplitudes_deg"):
        nominal_gait(OMEGA, AdmittanceSettings(nominal_amplitudes_deg=(45.0,)))
    c = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=RAW)
    c.step(1.0, np.zeros(8))
    with pytest.raises(ValueError, match="backwards"):
        c.step(0.5, np.zeros(8))


def test_baseline_is_subtracted_periodically():
    """External torque = -(measured - baseline(phase)); the baseline table wraps around the cycle."""
    P = 4
    base = np.arange(P * 8, dtype=float).reshape(P, 8)
    c = AdmittanceController(OMEGA, period_s=8.0, theta_max=math.pi, baseline=base,
                             settings=AdmittanceSettings(deadband_nm=0.0, filter_s=0.0))
    np.testing.assert_allclose(c.expected_torque(2 * math.pi * 0.125), 0.5 * (base[0] + base[1]))
    np.testing.assert_allclose(c.expected_torque(2 * math.pi * 0.875), 0.5 * (base[3] + base[0]))
    np.testing.assert_allclose(c.external_torque(0.0, base[0]), 0.0)


def test_per_joint_limits_clip_each_joint_to_its_own():
    """theta_max as one limit per joint: joint i is clipped to its own limit; a scalar and the
    same value for every joint give bit-identical commands."""
    lim = np.array([20, 30, 40, 50, 60, 70, 80, 90]) * D
    per = AdmittanceController(OMEGA, period_s=10.0, theta_max=lim, settings=RAW)
    free = AdmittanceController(OMEGA, period_s=10.0, theta_max=math.pi, settings=RAW)
    same = AdmittanceController(OMEGA, period_s=10.0, theta_max=np.full(8, 60 * D), settings=RAW)
    scalar = AdmittanceController(OMEGA, period_s=10.0, theta_max=60 * D, settings=RAW)
    tq = np.linspace(-0.5, 0.5, 8)  # a push, so the compliant path runs too
    out, raw = [], []
    for t in ticks():
        out.append(per.step(t, tq))
        raw.append(free.step(t, tq))
        assert np.array_equal(same.step(t, tq), scalar.step(t, tq))
    out, raw = np.array(out), np.array(raw)
    assert np.all(np.abs(out) <= lim)
    assert np.array_equal(out, np.clip(raw, -lim, lim))  # the clip is the only difference
    # the wider joints use their room: joint 8 (90 deg) goes beyond the smallest limit (20 deg)
    assert np.abs(out[:, 7]).max() > 80 * D and np.abs(out[:, 0]).max() == pytest.approx(20 * D)
    assert isinstance(scalar.theta_max, float)


@pytest.mark.parametrize("theta_max, match", [
    (np.full(7, 0.5), r"theta_max: expected one limit or 8 \(one per joint\), got shape \(7,\)"),
    (np.full((2, 8), 0.5), "got shape"),
    ([0.5] * 7 + [0.0], r"theta_max\[7\]: 0 is out of range"),
    ([0.5] * 7 + [4.0], r"theta_max\[7\]: 4 is out of range"),
    (0.0, "theta_max: 0 is out of range"),
    ("wide", "theta_max: expected a number"),
])
def test_bad_joint_limits(theta_max, match):
    with pytest.raises(ValueError, match=match):
        AdmittanceController(OMEGA, period_s=10.0, theta_max=theta_max, settings=RAW)


def test_few_amplitudes_step_on_floats_bit_for_bit():
    """``AmplitudeDynamics.step`` advances one or two amplitudes (the controller's, every tick) on
    plain floats: the same IEEE operations in the same order as the array form, so the same bits."""
    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 6):
        dyn = AmplitudeDynamics(n, 1.0, 8.0, 8.0)
        dyn.x, dyn.v = rng.normal(size=n), rng.normal(size=n)
        p00, p01, p10, p11, g0, g1 = dyn._floats.get(round(0.02, 12)) or (dyn._discrete(0.02) and
                                                                         dyn._floats[round(0.02, 12)])
        for _ in range(50):
            f = rng.normal(size=n)
            x_ref = p00 * dyn.x + p01 * dyn.v + g0 * f
            v_ref = p10 * dyn.x + p11 * dyn.v + g1 * f
            dyn.step(0.02, f)
            assert np.array_equal(dyn.x, x_ref) and np.array_equal(dyn.v, v_ref)


@pytest.mark.parametrize("jacobian", ["sines", "parameters"])
@pytest.mark.parametrize("gait", [OMEGA, Geometric(n_joints=7, k_f=1.5, a_f=30 * D, gamma=0.5, phi_f=0.0,
                                                   A_o=30 * D, phi_o=0.3, psi=1.0),
                                  Offset(n_joints=6, k=1.5, A=45 * D, kappa=20 * D), "frequency"])
def test_open_loop_ticks_are_the_steps_bit_for_bit(gait, jacobian):
    """``open_loop_ticks`` (a trial's open-loop commands, all ticks at once) gives what ``step``
    gives tick by tick, bit for bit and sign bit for sign bit, commands and amplitudes, with one
    limit and per-joint limits tight enough to clip (40 deg); a compliant controller is refused."""
    from omegaturn.control import open_loop_ticks
    from omegaturn.gaits import FrequencyTurn
    if gait == "frequency":
        gait = FrequencyTurn(n_joints=8, k_h=1.5, A_h=45 * D, k_v=1.0, A_v=20 * D)
    N = gait.n_joints
    t = ticks(cycles=2)
    for lim in (40 * D, np.linspace(30, 90, N) * D):
        c = AdmittanceController(gait, period_s=10.0, theta_max=lim, settings=RAW.with_(compliant=False,
                                                                                          jacobian=jacobian))
        cmds, amps = open_loop_ticks(c, t)
        ref, ref_amps = [], []
        for tk in t:
            ref.append(c.step(tk, np.full(N, 0.7)))
            ref_amps.append(c.amplitudes)
        ref, ref_amps = np.array(ref), np.array(ref_amps)
        assert cmds.shape == (len(t), N) and amps.shape == ref_amps.shape
        assert np.array_equal(cmds, ref) and np.array_equal(np.signbit(cmds), np.signbit(ref))
        assert np.array_equal(amps, ref_amps)
        assert np.any(np.abs(ref) == np.broadcast_to(lim, ref.shape))  # the limits were met
    with pytest.raises(ValueError, match="open-loop controller"):
        open_loop_ticks(AdmittanceController(gait, period_s=10.0, theta_max=lim, settings=RAW), t)
    for bad, why in ((t[None], rf"shape \(1, {len(t)}\)"), (t[::-1], "backwards"), (np.r_[t, np.nan], "not finite")):
        with pytest.raises(ValueError, match=f"t: expected finite, non-decreasing times .*{why}"):
            open_loop_ticks(c, bad)
