"""MuJoCo trials: agreement with the quasi-static model, determinism, parallel runs, CLI, outputs."""

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from omegaturn.cli import main  # noqa: E402
from omegaturn.gaits import Offset, TwoWave  # noqa: E402
from omegaturn.robot import Robot  # noqa: E402
from omegaturn.sim import PegBoard, SimSettings, run_trial, run_trials  # noqa: E402
from omegaturn.studies.mujoco_agreement import TOLERANCE, mujoco_agreement  # noqa: E402

D = math.pi / 180
OMEGA = TwoWave(n_joints=8, k_f=1.5, k_o=1.0, a_f=38 * D, gamma=0.14, phi_f=154 * D, A_o=45 * D,
                phi_o=-149 * D, psi=135 * D)
SHORT = SimSettings(period_s=4.0, cycles=1)  # short runs for the logic checks (not quasi-static)


@pytest.fixture(scope="module")
def agreement():
    # One 10 s cycle per gait (quick): ~2 s of CPU per gait.
    return {r["gait"]: r for r in mujoco_agreement(quick=True, workers=1, progress=False)["rows"]}


@pytest.mark.parametrize("name", ["omega", "offset"])
def test_flat_ground_agrees_with_quasistatic(agreement, name):
    """Issue 6: slow gaits on flat ground turn as the quasi-static model predicts, within 15 %
    (measured: omega -1.6 %, offset -1.3 % at a 10 s period, 10 ms steps)."""
    r = agreement[name]
    assert abs(r["relative_difference"]) <= TOLERANCE
    assert np.sign(r["mujoco_deg"]) == np.sign(r["quasistatic_deg"])


def test_geometric_turn_difference_is_bounded_and_not_tracking(agreement):
    """The geometric turn (-8 deg/cycle quasi-static) turns 14 % (10 ms steps) to 25 % (5 ms) more
    in MuJoCo (README, section mujoco: friction dependent, not servo tracking), too close to the 15 %
    line for a stable test; we bound it at 35 % and check that the
    quasi-static model fed MuJoCo's measured joint angles stays within 10 % of the commanded
    prediction, i.e. tracking error is not the cause."""
    r = agreement["geometric"]
    assert np.sign(r["mujoco_deg"]) == np.sign(r["quasistatic_deg"])
    assert abs(r["relative_difference"]) <= 0.35
    assert abs(r["quasistatic_on_measured_angles_deg"] / r["quasistatic_deg"] - 1) <= 0.10


def test_mirror_gait_turns_the_other_way():
    """Symmetry: kappa -> -kappa mirrors the offset turn up to a half-cycle phase shift
    (-A sin(x) - kappa = A sin(x + pi) - kappa); MuJoCo's turn flips sign and keeps its size within
    15 % (the two runs start from different shapes, and a 4 s period is not quasi-static: measured
    9 %)."""
    g = Offset(n_joints=8, k=1.5, A=45 * D, kappa=20 * D)
    a = run_trial(g, Robot(), sim=SHORT).rotation_deg_per_cycle
    b = run_trial(g.replace(kappa=-20 * D), Robot(), sim=SHORT).rotation_deg_per_cycle
    assert a > 2  # counter-clockwise positive, as `omegaturn simulate`
    assert b == pytest.approx(-a, rel=0.15)


def test_deterministic_and_parallel_equals_serial():
    env = PegBoard(spacing_bl=0.4)
    s1 = run_trials(OMEGA, Robot(), env, trials=2, seed=7, sim=SHORT, workers=1, progress=False)
    s2 = run_trials(OMEGA, Robot(), env, trials=2, seed=7, sim=SHORT, workers=2, progress=False)
    # Same seed, same results, bit for bit, whatever the number of processes.
    np.testing.assert_array_equal(s1.rotations_deg, s2.rotations_deg)
    np.testing.assert_array_equal(s1.trials[1].backbone, s2.trials[1].backbone)
    assert s1.trials[0].layout.start_xy != s1.trials[1].layout.start_xy  # trials differ from each other
    d = s1.to_dict()
    assert d["trials"] == 2 and d["environment"]["name"] == "pegboard"
    assert d["rotation_deg_per_cycle"] == pytest.approx(np.mean(s1.rotations_deg))
    assert d["rotation_deg_per_cycle_std"] == pytest.approx(np.std(s1.rotations_deg, ddof=1))


def test_trial_records_contacts_and_torques():
    res = run_trial(OMEGA, Robot(), PegBoard(spacing_bl=0.2), sim=SHORT, seed=1)
    m = res.metrics()
    K = len(res.t)
    assert res.backbone.shape == (K, 10, 3) and res.markers.shape == (K, 8, 3) and res.torque.shape == (K, 8)
    # A 0.2 BL peg board cannot be crossed without touching pegs.
    assert m["obstacle_contact_fraction"] > 0 and m["max_obstacle_force_n"] > 0
    # Servo torques never exceed the stall torque (1.5 N m) beyond float noise.
    assert np.abs(res.torque).max() <= 1.5 + 1e-9
    assert np.all(np.isfinite(res.heading))
    assert res.metrics()["stuck"] == bool(abs(res.per_cycle_rad[0]) < math.radians(SHORT.stuck_deg))


@pytest.mark.slow(reason="simulates MuJoCo trials through the CLI with every output")
def test_cli_json_and_outputs(tmp_path, examples_dir, capsys):
    gif = tmp_path / "a.gif"
    xml = tmp_path / "scene.xml"
    # --control-hz 10: the GIF has one frame per control tick (21 here instead of 101 at 50 Hz, each
    # ~0.1 s of matplotlib); this test checks which files are written and what they hold, not the motion.
    rc = main([ "mujoco", str(examples_dir / "omega_turn.json"), "--env", "pegboard", "--spacing-bl", "0.3",
               "--cycles", "1", "--period-s", "2", "--control-hz", "10", "--trials", "2", "--seed", "1", "--json",
               "--workers", "1", "--no-progress", "--animate", str(gif), "--mjcf", str(xml), "-o", str(tmp_path / "t1.npz")])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("rotation_deg_per_cycle", "rotation_deg_per_cycle_std", "trials", "stuck_trials", "environment"):
        assert k in d
    assert d["trials"] == 2 and d["environment"]["spacing_bl"] == 0.3
    assert gif.stat().st_size > 1000
    with np.load(tmp_path / "t1.npz") as z:  # trial 1's arrays, written atomically under the given name
        zm = json.loads(str(z["metrics"]))["metrics"]
        assert z["backbone"].shape[1:] == (10, 3)
    # The file holds the first trial: its metrics are the JSON's first per-trial record. (Not a fixed
    # status: whether this peg-board trial gets stuck changed between MuJoCo 4.1.0 and 4.2.0.)
    first = d["per_trial"][0]
    assert zm["status"] in ("ok", "stuck", "wrong_way", "unstable") and zm["status"] == first["status"]
    assert zm["rotation_deg_per_cycle"] == first["rotation_deg_per_cycle"] and zm["seed"] == first["seed"]
    assert d["per_trial"][1]["seed"] != first["seed"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "scene.xml", "t1.npz"]  # no temporaries
    m = mujoco.MjModel.from_xml_path(str(xml))  # the saved scene opens in MuJoCo
    assert m.nkey == 1 and m.body("module_00") is not None


def test_cli_bad_input_is_one_line(examples_dir, capsys):
    rc = main(["mujoco", str(examples_dir / "omega_turn.json"), "--env", "flat", "--spacing-bl", "0.3"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "spacing_bl" in err


def test_pitch_hook_drives_pitch_joints():
    """A gait with ``pitch_angles(tau)`` commands the pitch joints (the frequency turn's hook)."""
    from dataclasses import dataclass

    from omegaturn.gaits import Serpenoid
    from omegaturn.sim import build_scene

    @dataclass(frozen=True)
    class Lifting(Serpenoid):
        def pitch_angles(self, tau):
            p = np.zeros(9)
            p[8] = 0.3  # lift the tail module (the rear half of link 8) by bending its pitch joint
            return p

    g = Lifting(n_joints=8, k=1.0, A=0.0)
    s = SimSettings(period_s=2.0, cycles=1)
    res = run_trial(g, Robot(), sim=s)
    m = build_scene(g, Robot(), sim=s).model
    q = res.qpos[-1, m.joint("pitch_8").qposadr[0]]
    # 0.02 rad: the servo's error under the lifted module's weight (0.03 N m / 15 N m/rad = 0.002)
    # plus its motion; the sign says which way: +y axis pitch lifts the rear module (z of tail up).
    assert q == pytest.approx(0.3, abs=0.02)
    # tail tip above the tail's pitch joint by ~ sin(0.3) * 7 cm = 2.1 cm
    assert res.backbone[-1, -1, 2] - res.backbone[-1, -2, 2] == pytest.approx(0.07 * math.sin(q), abs=0.003)
    assert abs(res.qpos[-1, m.joint("pitch_2").qposadr[0]]) < 0.02  # the others stay flat


def test_open_loop_trial_commands_computed_at_once_change_nothing():
    """A trial computes an open-loop controller's commands and the nominal pitch wave for every tick
    at once. The same trials run tick by tick, through the compliant branch of the loop (``step``
    every tick, with a deadband no torque reaches: the deviation stays zero) and a pitch hook that
    answers one phase at a time, record the same arrays, bit for bit: a two-wave gait on a peg board,
    and the frequency turn, whose pitch joints carry its vertical wave, on the default robot and on
    the paper's 16-module robot (pitch joints in links 1..7 only: the ``links`` path)."""
    from dataclasses import dataclass

    from omegaturn.gaits import FrequencyTurn
    from omegaturn.robots import preset
    from omegaturn.sim import OPEN_LOOP, build_scene
    from omegaturn.sim.trial import ARRAYS, AdmittanceController

    @dataclass(frozen=True)
    class OnePhase(FrequencyTurn):  # the same wave, one phase at a time (float() refuses an array)
        def pitch_angles(self, tau):
            return FrequencyTurn.pitch_angles(self, float(tau))

    asked = []

    @dataclass(frozen=True)
    class Asked(FrequencyTurn):  # the same wave, noting the phases it is asked for
        def pitch_angles(self, tau):
            asked.append(np.array(tau))
            return FrequencyTurn.pitch_angles(self, tau)

    paper = preset("paper-16")
    freq = dict(k_h=1.5, A_h=45 * D, k_v=1.0, A_v=20 * D)
    sim = SimSettings(period_s=3.0, cycles=1)  # not a power of two: a reordered phase formula rounds differently
    inert = OPEN_LOOP.with_(compliant=True, torque_reference="raw", deadband_nm=1e3, filter_s=0.0)
    cases = [(OMEGA, OMEGA, Robot(), PegBoard(spacing_bl=0.3)),
             (Asked(n_joints=8, **freq), OnePhase(n_joints=8, **freq), Robot(), None),
             (Asked(n_joints=paper.n_joints, **freq), OnePhase(n_joints=paper.n_joints, **freq), paper, None)]
    for fast, slow, robot, env in cases:
        kw = dict(sim=sim, seed=2, **({"environment": env} if env else {}))
        a = run_trial(fast, robot, **kw)
        b = run_trial(slow, robot, control=inert, **kw)
        for name in ARRAYS + ("qpos", "nominal_amplitudes"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        if fast is not OMEGA:
            m = build_scene(fast, robot, sim=sim).model
            pitch = a.qpos[:, [m.joint(i).qposadr[0] for i in range(m.njnt) if m.joint(i).name.startswith("pitch_")]]
            assert np.abs(pitch).max() > 10 * D  # the vertical wave ran
    # the phases of every tick at once, as the controller's phase(t) gives them one by one
    ctrl = AdmittanceController(cases[1][0], period_s=3.0, theta_max=math.pi, settings=OPEN_LOOP)
    rows = [x for x in asked if x.ndim == 1]
    assert len(rows) == 2 and np.array_equal(rows[0], [ctrl.phase(k / 50.0) for k in range(151)])


def test_pitch_commands_for_many_phases_are_the_one_phase_answers():
    """``_pitch_commands`` asks a gait for every phase at once, and phase by phase where the gait's
    ``pitch_angles`` takes one phase at a time: it refuses an array, always answers one phase's
    angles, builds a list per joint (an (angles, phases) answer, here with as many phases as
    angles), or mixes the phases (``np.any``). Every answer is the stack of the one-phase answers,
    bit for bit, with and without a links subset; a wrong angle count is named as before."""
    from dataclasses import dataclass

    from omegaturn.gaits import FrequencyTurn
    from omegaturn.sim.trial import _pitch_commands

    @dataclass(frozen=True)
    class Floats(FrequencyTurn):
        def pitch_angles(self, tau):
            return FrequencyTurn.pitch_angles(self, float(tau))

    @dataclass(frozen=True)
    class Constant(FrequencyTurn):
        def pitch_angles(self, tau):
            return np.linspace(0.1, 0.2, self.n_joints)

    @dataclass(frozen=True)
    class PerJoint(FrequencyTurn):
        def pitch_angles(self, tau):
            return np.array([self.A_v * np.sin(tau + 0.4 * i) for i in range(1, self.n_joints + 1)])

    @dataclass(frozen=True)
    class Mixed(FrequencyTurn):
        def pitch_angles(self, tau):
            return FrequencyTurn.pitch_angles(self, tau) * (2.0 if np.any(np.sin(tau) > 0.9) else 1.0)

    freq = dict(n_joints=8, k_h=1.5, A_h=45 * D, k_v=1.0, A_v=20 * D)
    taus = np.linspace(0.0, 2 * np.pi, 8)  # as many phases as angles: the per-joint answer is square
    for cls in (FrequencyTurn, Floats, Constant, PerJoint, Mixed):
        g = cls(**freq)
        for n, links in ((9, None), (7, (1, 2, 3, 5, 6, 7, 8))):
            got = _pitch_commands(g, taus, n, links)
            want = np.array([_pitch_commands(g, x, n, links) for x in taus.tolist()])
            assert got.shape == (8, n) and np.array_equal(got, want), (cls.__name__, links)

    @dataclass(frozen=True)
    class Five(FrequencyTurn):
        def pitch_angles(self, tau):
            return np.zeros(np.shape(tau) + (5,))

    with pytest.raises(ValueError, match=r"pitch_angles: expected 9 angles .* got shape \(5,\)"):
        _pitch_commands(Five(**freq), taus, 9)


def test_progress_callback_and_deprecated_settings_alias():
    calls = []
    ts = run_trials(OMEGA, Robot(), trials=2, seed=3, sim=SHORT, workers=1,
                    progress=lambda done, total, note: calls.append((done, total)))
    assert calls == [(1, 2), (2, 2)]  # the one progress contract, called after each trial
    with pytest.warns(DeprecationWarning, match="sim="):
        old = run_trials(OMEGA, Robot(), trials=2, seed=3, settings=SHORT, workers=1)
    np.testing.assert_array_equal(old.rotations_deg, ts.rotations_deg)  # same trials, bit for bit


@pytest.mark.parametrize("command", ["mujoco", "compliance-study"])
def test_cli_flags_one_spelling_with_help(command):
    """Every flag has help text; old spellings parse to the same field but stay out of --help."""
    import argparse

    from omegaturn.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices[command]
    hidden = {s for a in p._actions if a.help == argparse.SUPPRESS for s in a.option_strings}
    assert hidden == ({"--save", "--period"} if command == "mujoco" else {"--out", "--period", "--spacings"})
    for a in p._actions:
        assert a.help, f"{a.option_strings or a.dest} has no help"
    assert "--output" in p.format_help() and "--save" not in p.format_help()
    for flag in ("--workers", "--seed"):  # integers, read by the parsers that name the flag
        act = next(a for a in p._actions if flag in a.option_strings)
        assert act.type.__name__ == "integer" and act.type("2") == 2
    base = ["-o", "x"] if command == "compliance-study" else ["g.json"]
    a = p.parse_args(base + ["--period", "3", "--workers", "2"])
    assert a.period_s == 3.0 and a.workers == 2


def test_contact_record_reads_the_normal_force_mj_contact_force_gives():
    """The tick record's obstacle normal force (elliptic cone: read from efc_force at each contact's
    address) equals the sum of mj_contactForce's normal components, contact by contact, exactly;
    and the self/obstacle counts equal the geoms' classes, on a body pressed into a 0.3 BL board."""
    from dataclasses import replace

    from omegaturn.sim import build_scene
    from omegaturn.sim._ticks import Probes, record_contacts
    sc = build_scene(OMEGA, Robot(n_joints=8), PegBoard(spacing_bl=0.3), seed=2)
    m, d = sc.model, sc.data
    pr = Probes.of(sc)
    assert pr.elliptic
    rec = {k: np.zeros(1) for k in ("self_contacts", "obstacle_contacts", "obstacle_force")}
    force6, seen = np.zeros(6), 0
    for k in range(80):  # one 8 s cycle of the gait, commanded open loop, among the pegs
        d.ctrl[pr.yaw_act] = OMEGA.angles(np.array(2 * np.pi * k / 80))
        mujoco.mj_step(m, d, 10)
        record_contacts(rec, 0, m, d, pr, force6)
        g1, g2 = d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]
        obst = [i for i in range(d.ncon) if (pr.is_robot[g1[i]] and pr.is_obst[g2[i]])
                or (pr.is_obst[g1[i]] and pr.is_robot[g2[i]])]
        ref = 0.0
        for i in obst:
            mujoco.mj_contactForce(m, d, i, force6)
            ref += abs(force6[0])
        assert rec["obstacle_contacts"][0] == len(obst) and rec["obstacle_force"][0] == ref
        assert rec["self_contacts"][0] == int((pr.is_robot[g1] & pr.is_robot[g2]).sum())
        loop = dict(rec)
        record_contacts(loop, 0, m, d, replace(pr, elliptic=False), force6)  # the per-contact calls
        assert loop["obstacle_force"][0] == ref
        seen += len(obst) > 0
    assert seen > 0  # the check met peg contacts


def test_compiled_tick_records_equal_the_numpy_ones():
    """The tick loop's compiled bookkeeping (``sim/_tick_kernel.py``): the records are the numpy
    copies bit for bit, and the state verdict is the stability monitor's, on a good state and on
    each kind of bad one (a warning counter, a NaN, a module out of bounds)."""
    from omegaturn.sim import build_scene
    from omegaturn.sim._ticks import Probes
    from omegaturn.sim._tick_kernel import record_tick, state_ok
    from omegaturn.sim.stability import StabilityMonitor
    sc = build_scene(OMEGA, Robot(n_joints=8), PegBoard(spacing_bl=0.3), seed=2)
    m, d = sc.model, sc.data
    pr = Probes.of(sc)
    mujoco.mj_step(m, d, 30)
    rng = np.random.default_rng(0)
    cmd, tau, ext, amps, dev = (rng.normal(size=8), rng.normal(size=8), rng.normal(size=8), rng.normal(size=2),
                                rng.normal(size=2))
    shapes = [(3,) + d.site_xpos[pr.bb_ids].shape, (3,) + d.site_xpos[pr.mk_ids].shape, (3, 8), (3, m.nq), (3, 8),
              (3, 8), (3, 8), (3, 2), (3, 2)]
    got = [np.full(s, np.nan) for s in shapes]
    record_tick(1, d.site_xpos, pr.bb_ids, pr.mk_ids, d.qpos, pr.yaw_q, cmd, tau, ext, amps, dev, *got)
    want = [d.site_xpos[pr.bb_ids], d.site_xpos[pr.mk_ids], d.qpos[pr.yaw_q], d.qpos, cmd, tau, ext, amps,
            amps - dev]
    for g, w in zip(got, want):
        assert np.array_equal(g[1], w) and np.isnan(g[0]).all() and np.isnan(g[2]).all()
    mon = StabilityMonitor(m, d, pr.body_ids, body_length_m=Robot(n_joints=8).body_length_m, escape_bl=2.0, cycles=1)
    views = (d.warning.number, d.qpos, d.qvel, d.xpos, mon.body_ids, mon.reference, mon.limits)
    assert state_ok(*views) and mon.check(0.0)
    for spoil, undo in ((lambda: d.qvel.__setitem__(3, np.nan), lambda: d.qvel.__setitem__(3, 0.0)),
                        (lambda: setattr(d.warning[2], "number", 1), lambda: setattr(d.warning[2], "number", 0)),
                        (lambda: d.xpos.__setitem__((pr.body_ids[4], 0), 99.0), lambda: mujoco.mj_forward(m, d))):
        spoil()
        assert not state_ok(*views) and not mon.check(0.0)
        undo()
        assert state_ok(*views)


@pytest.mark.parametrize("argv, msg", [
    (["--frames", "fr.txt"], "--frames: 'fr.txt' must end with .png"),
    (["--animate", "an.txt"], "--animate: 'an.txt' must end with .gif or .mp4"),
    (["-o", "out.png"], "--output: 'out.png' must end with .json or .npz"),
    (["--amplitudes", "amp"], "--amplitudes: 'amp' must end with .png"),
    (["--mjcf", "s.json"], "--mjcf: 's.json' must end with .xml"),
    (["--trials", "0"], "argument --trials: 0 is out of range; allowed range [1, 100000]"),
])
def test_mujoco_outputs_and_trials_are_checked_before_any_physics(tmp_path, examples_dir, capsys, argv, msg, monkeypatch):
    """An output named for another format failed after the trials (`--frames fr.txt`: a ValueError
    traceback) or wrote the wrong format under that name (`-o out.png` wrote JSON); `--trials 0`
    on a schedule file was an IndexError traceback."""
    from omegaturn.cli import main
    monkeypatch.chdir(tmp_path)
    try:
        rc = main(["mujoco", str(examples_dir / "serpenoid.json"), *argv])
    except SystemExit as e:  # argparse's own errors exit from the parser
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and msg in err, err
    assert list(tmp_path.iterdir()) == []


def test_mujoco_on_a_schedule_checks_the_robot_flag(tmp_path, examples_dir, capsys):
    """`--robot` with a schedule file was ignored (the schedule's own robot ran)."""
    from omegaturn.cli import main
    sched = tmp_path / "turn.json"
    assert main(["turn", "--angle", "45", "--gait", str(examples_dir / "omega_turn.json"), "-o", str(sched)]) == 0
    capsys.readouterr()
    six = tmp_path / "six.json"
    six.write_text('{"joints": 6}')
    rc = main(["mujoco", str(sched), "--robot", str(six)])
    err = capsys.readouterr().err
    assert rc == 2 and err == f"omegaturn: error: --robot: {six} has 6 yaw joints, the gait has 8\n", err


@pytest.mark.parametrize("kw, ok", [(dict(period_s=2.0, control_rate_hz=0.1, timestep_s=0.05), False),
                                    (dict(period_s=2.0, control_rate_hz=4.0, timestep_s=0.05), True),
                                    (dict(period_s=2.0, control_rate_hz=2.0, timestep_s=0.05), False)])
def test_a_control_rate_too_slow_to_command_the_gait_is_refused(kw, ok):
    """0.1 Hz at a 2 s gait period never commanded the gait (one tick in 10 s: "+0.00 +- 0.00 deg
    per cycle", exit 0); at least 8 ticks per cycle are required (4 Hz x 2 s = 8: allowed)."""
    from omegaturn._validate import InputError
    if ok:
        assert SimSettings(**kw).control_rate_hz * SimSettings(**kw).period_s >= 8
    else:
        with pytest.raises(InputError, match=r"control_rate_hz, period_s: .* commands per gait cycle of 2 s; at least 8"):
            SimSettings(**kw)
