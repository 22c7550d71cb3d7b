"""The runner end to end: real SDK (PortHandler, GroupSyncWrite/Read) against the pty emulator.

Every safety exit path (normal end, Ctrl-C, a bus error, a watchdog trip) must leave torque
disabled on every emulated servo, and the run phase must send exactly the exported trajectory.
"""

import json
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")  # the optional "hardware" extra

import omegaturn.hardware
from omegaturn import Robot, Serpenoid, TwoWave
from omegaturn.cli import main
from omegaturn.control import AdmittanceController, AdmittanceSettings
from omegaturn.export import CommandSettings, joint_commands
from omegaturn.hardware import BusEmulator, RunSettings, run_gait, servo_model
from omegaturn.schedule import Schedule, Segment, save_schedule, schedule_commands

XL = servo_model("xl430")
GAIT = TwoWave.example()
ROBOT = Robot(n_joints=GAIT.n_joints)
IDS = tuple(range(1, 17))
# A schedule: one forward cycle, then the omega turn (blended in over 0.3 cycles); 6 s at 3 s/cycle
SCHEDULE = Schedule((Segment(Serpenoid.example(), 1), Segment(GAIT, 1, blend=0.3)))


def _run(emu, trajectory=GAIT, robot=ROBOT, **kw):
    control = kw.pop("control", AdmittanceSettings(compliant=False))
    # latency 100 ms and a 1 s watchdog margin: the emulator shares 2 loaded CPU cores with the test
    # (and other work); the SDK's 16 ms can time out and a 100 ms stall can happen. The watchdog
    # test sets its own margin.
    settings = RunSettings(**{"period_s": 3.0, "rate_hz": 50.0, "latency_ms": 100.0, "watchdog_margin_s": 1.0,
                              "bus_watchdog_s": 2.0, **kw})
    return run_gait(trajectory, robot, port=emu.port_name, servo=XL, settings=settings, control=control)


def _goals(emu, ids):
    return np.array([[d[i] for i in ids] for _, d in emu.goal_log])


def _torque_off_last(emu, ids):
    """Torque Enable ends at 0 on every servo, and the last torque write to each was the 0."""
    assert set(emu.torque_enabled().values()) == {0}
    last = {}
    for _, i, v in emu.torque_log:
        last[i] = v
    assert last == {i: 0 for i in ids}


@pytest.mark.slow(reason="runs the servo emulator in real time")
def test_commands_received_equal_export_and_rate_holds():
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        r = _run(emu)
        goals = _goals(emu, IDS)
    assert (r.status, r.message, r.torque_off_unconfirmed) == ("ok", "done", ())
    _torque_off_last(emu, IDS)
    exported = XL.to_ticks(joint_commands(GAIT, CommandSettings(period_s=3.0, rate_hz=50.0)).angles)
    run = goals[r.phase == 2]
    assert run.shape == exported.shape == (151, 16)
    assert np.array_equal(run, exported)          # exact: the same samples, the same rounding
    assert np.array_equal(r.run_ticks(), exported)
    # homing from the centre ticks to the first sample, never faster than 1/4 of the velocity limit
    home = goals[r.phase == 0]
    assert len(home) > 0 and np.array_equal(home[-1], exported[0])
    step = np.abs(np.diff(np.vstack([np.full(16, 2048), home]), axis=0)).max() * XL.rad_per_tick * 50
    assert step <= 0.25 * XL.velocity_limit + 50 * XL.rad_per_tick  # + one tick of rounding
    # rate: the schedule is absolute (tick k starts k / 50 s after the first), so lateness does
    # not accumulate: the median tick starts within 5 ms of its time (0.14 ms here unloaded). A loop
    # sleeping one period after each ~3 ms tick would run ~15 % slow, its median tick ~250 ms late
    # over these 180 ticks. The mean rate from the first to the last tick is not asserted: how
    # late the last tick happens to be decides it (48.7 Hz once in CI, the machine overloaded).
    # Period jitter: bounds loose enough for a 2-core machine at load ~8 (measured there: median
    # 1.0 ms, p95 16 ms; unloaded 0.2 ms std)
    assert np.median(r.start_s - r.scheduled_s) < 5e-3
    d = np.abs(np.diff(r.start_s) - 0.02)
    assert np.median(d) < 5e-3 and np.percentile(d, 95) < 40e-3
    assert r.watchdog_worst_s < 1.0
    # the servos' own Bus Watchdog(98) was set (2 s = 100 units) after torque on, and cleared at the end
    assert sorted(i for _, i, a, d in emu.write_log if a == 98 and d == bytes([100])) == list(IDS)
    assert all(emu.register(i, 98, 1) == 0 for i in IDS)


@pytest.mark.parametrize("sig, text", [(signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM")])
def test_ctrl_c_and_sigterm_disable_torque(sig, text, sigint_raises):
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        main_id = threading.main_thread().ident
        done = threading.Event()

        def press_ctrl_c():  # the signal to the main thread once 20 goal writes have arrived
            while not done.is_set():
                if len(emu.goal_log) >= 20:
                    signal.pthread_kill(main_id, sig)
                    return
                done.wait(0.002)

        threading.Thread(target=press_ctrl_c, daemon=True).start()
        try:
            r = _run(emu, period_s=4.0)
        finally:
            done.set()
        assert r.status == "interrupted" and text in r.message
        # Stopped within a few ticks of the signal. The signal goes out once the emulator has the
        # 20th goal write; the runner records a tick after its write returns, so the signal can land
        # before the 20th tick is recorded (19: seen once in CI on 2 busy cores), never before the 19th.
        assert 19 <= len(r.phase) < 40
        _torque_off_last(emu, IDS)
        assert r.torque_off_unconfirmed == ()


def _schedule_commands():
    return schedule_commands(SCHEDULE, CommandSettings(period_s=3.0, rate_hz=50.0))


@pytest.mark.parametrize("what", ["gait", "schedule"])
def test_bus_error_disables_torque(what):
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        emu.drop_reads_after = 25                         # the servos stop answering: SDK timeout
        r = _run(emu, GAIT if what == "gait" else _schedule_commands())
        assert r.status == "comm_error" and "sync read" in r.message
        assert len(r.phase) == 24                        # 1 initial read + 24 ticks, the 26th read fails
        # the replies are lost but the broadcast torque-off sync write lands on every servo
        _torque_off_last(emu, IDS)
        assert r.torque_off_unconfirmed == IDS
        # the bus is dead: after 3 servos in a row confirmed nothing, the rest are not tried (each
        # try waits out the SDK's packet timeout); the single-servo torque writes after the failure
        # went to IDs 1-3 only, one try each (retries=1 on a comm error)
        tried = [i for t, i, a, d in emu.write_log if a == XL.table.torque_enable and d == bytes([0])]
        assert tried == [1, 2, 3], tried


@pytest.mark.parametrize("what", ["gait", "schedule"])
def test_watchdog_trip_disables_torque(what):
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        emu.read_delay_s = 0.03                       # every tick takes > 30 ms at a 20 ms period
        r = _run(emu, GAIT if what == "gait" else _schedule_commands(), watchdog_margin_s=0.05)
        assert r.status == "watchdog" and "after its deadline" in r.message
        # lateness grows >= 10 ms per tick: the trip comes within the first ~10 ticks, not at the end
        assert len(r.phase) < 20
        _torque_off_last(emu, IDS)


@pytest.mark.slow(reason="runs the servo emulator in real time")
def test_schedule_run_sends_exactly_what_export_writes(tmp_path, capsys, monkeypatch):
    """``omegaturn run SCHEDULE --emulate``: the goal positions the emulated servos receive in the
    run phase are the ticks of ``omegaturn export SCHEDULE``'s trajectory, sample for sample
    (command error 0), and torque is off at the end."""
    path = tmp_path / "schedule.json"
    save_schedule(path, SCHEDULE, ROBOT)
    traj = tmp_path / "traj.json"
    assert main(["export", str(path), "-o", str(traj), "--format", "ros2", "--period-s", "3"]) == 0
    exported = XL.to_ticks(np.array([pt["positions"] for pt in json.loads(traj.read_text())["points"]]))
    assert exported.shape == (301, 16)  # 2 cycles x 3 s x 50 Hz, both ends
    seen = []

    class Recorded(BusEmulator):  # the emulator `run --emulate` starts, kept for its logs
        def start(self):
            seen.append(self)
            return super().start()

    monkeypatch.setattr(omegaturn.hardware, "BusEmulator", Recorded)
    log = tmp_path / "run.json"
    assert main(["run", str(path), "--emulate", "--period-s", "3", "--watchdog-ms", "1000",
                 "--bus-watchdog-ms", "2000", "--latency-ms", "100", "--log", str(log)]) == 0
    assert "torque disabled on every servo" in capsys.readouterr().out
    emu, = seen
    d = json.loads(log.read_text())
    phase = np.array(d["arrays"]["phase"])
    goals = _goals(emu, IDS)
    assert d["status"] == "ok" and len(goals) == len(phase)
    assert np.array_equal(goals[phase == 2], exported)            # exact: what export writes
    assert np.array_equal(np.array(d["arrays"]["goal_ticks"])[phase == 2], exported)
    assert set(phase.tolist()) == {0, 2}                          # open loop: home, then run
    _torque_off_last(emu, IDS)


def test_schedule_cli_dry_run_refusals_and_robot_flag(tmp_path, capsys):
    path = tmp_path / "schedule.json"
    save_schedule(path, SCHEDULE, ROBOT)
    assert main(["run", str(path), "--dry-run", "--period-s", "3", "--layout", "yaw"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = np.array([list(map(float, line.split(","))) for line in out[out.index(next(
        line for line in out if line.startswith("time_s,"))) + 1:]])
    expected = schedule_commands(SCHEDULE, CommandSettings(period_s=3.0, rate_hz=50.0, layout="yaw"))
    assert np.array_equal(rows[:, 1:], XL.to_ticks(expected.angles))
    assert np.allclose(rows[:, 0], expected.time_s, atol=5e-4)
    # compliance needs a gait's waves; a robot whose joint 2 is tighter than the turn: one line, exit 2
    tight = tmp_path / "robot.json"
    tight.write_text(json.dumps({"joints": 8, "joint_limits_deg": [90, 60, 90, 90, 90, 90, 90, 90]}))
    for argv, msg in [(["--compliant", "--emulate"], "--compliant: not available for schedule files"),
                      (["--dry-run", "--robot", str(tight)], "trajectory: joint 3 (joint_03_yaw_2) reaches"),
                      (["--dry-run", "--period-s", "1"], "peak joint speed")]:
        assert main(["run", str(path), "--period-s", "3", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("omegaturn: error: ") and msg in err and err.count("\n") == 1, err


@pytest.mark.slow(reason="runs the servo emulator in real time")
def test_each_joint_runs_to_its_own_limit():
    """A robot whose smallest limit (70 deg, yaw joint 2) is below most of the turn's peaks (up to
    88.6 deg on yaw joint 4): the run sends the export unclipped (the old rule, every joint held to
    the smallest limit, refused it or clipped 7 of the 8 yaw joints)."""
    robot = Robot(n_joints=8, joint_limits=tuple(np.radians([80, 70, 90, 90, 90, 90, 90, 90])))
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        r = _run(emu, robot=robot)
        goals = _goals(emu, IDS)
    assert r.status == "ok" and r.position_clips == 0
    exported = XL.to_ticks(joint_commands(GAIT, CommandSettings(period_s=3.0, rate_hz=50.0)).angles)
    assert np.array_equal(goals[r.phase == 2], exported)
    assert np.abs(exported[:, 6] - XL.center_ticks).max() * XL.rad_per_tick > robot.theta_max + np.radians(15)
    _torque_off_last(emu, IDS)


def test_servo_position_limits_refuse_before_torque_on():
    with BusEmulator(IDS, model_number=XL.model_number) as emu:
        emu.set_register(3, 48, 4, 2100)                 # Max Position Limit(48) of ID 3: 2100 ticks
        with pytest.raises(ValueError, match=r"servo ID 3: the gait needs ticks \d+\.\.\d+ but its Min/Max "
                                             r"Position Limit\(52/48\) allow 0\.\.2100"):
            _run(emu)
        assert emu.goal_log == [] and set(emu.torque_enabled().values()) == {0}


@pytest.mark.slow(reason="runs the servo emulator in real time")
def test_compliant_run_is_the_admittance_controller_on_measured_torques():
    ids = tuple(range(1, 9))                              # yaw layout: 8 servos
    control = AdmittanceSettings(compliant=True)
    with BusEmulator(ids, model_number=XL.model_number) as emu:
        # after calibration (~3.4 s): a load on the front half, which J tau_ext does not average out
        threading.Timer(4.2, lambda: emu.set_external_raw({i: 800 for i in ids[:4]})).start()
        r = _run(emu, layout="yaw", control=control)
    assert r.status == "ok" and r.baseline.shape == (150, 8)
    run = r.phase == 2
    # replay the recorded torques through a fresh controller: the same ticks come out
    ctrl = AdmittanceController(GAIT, period_s=3.0, theta_max=ROBOT.theta_max, settings=control, baseline=r.baseline)
    replay = np.array([XL.to_ticks(ctrl.step(k / 50.0, tq)) for k, tq in enumerate(r.torque_nm[run])])
    assert r.velocity_clips == 0 and np.array_equal(replay, r.goal_ticks[run])
    # the injected load (0.6 N m per joint) moved the commands away from the open loop
    open_loop = XL.to_ticks(joint_commands(GAIT, CommandSettings(period_s=3.0, rate_hz=50.0, layout="yaw")).angles)
    assert np.abs(r.goal_ticks[run] - open_loop).max() > 10
    _torque_off_last(emu, ids)


def test_cli_dry_run_prints_ticks_without_a_port(examples_dir, capsys):
    assert main(["run", str(examples_dir / "omega_turn.json"), "--dry-run", "--period-s", "4",
                 "--rate", "10"]) == 0
    out = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(out) if line.startswith("time_s,"))
    rows = [list(map(float, line.split(","))) for line in out[header + 1:]]
    from omegaturn.io import load_gait
    g, _ = load_gait(examples_dir / "omega_turn.json")
    expected = XL.to_ticks(joint_commands(g, CommandSettings(period_s=4.0, rate_hz=10.0)).angles)
    assert np.array_equal(np.array(rows)[:, 1:], expected)


@pytest.mark.slow(reason="runs the servo emulator in real time")
def test_cli_emulate_and_log(examples_dir, tmp_path, capsys):
    log = tmp_path / "run.json"
    # margins as in _run: a stall of this process must not trip the tick or the servos' watchdog
    assert main(["run", str(examples_dir / "omega_turn.json"), "--emulate", "--period-s", "3", "--layout", "yaw",
                 "--watchdog-ms", "1000", "--bus-watchdog-ms", "2000", "--log", str(log)]) == 0
    d = json.loads(log.read_text())
    assert d["status"] == "ok" and d["ids"] == list(range(1, 9))
    assert "torque disabled on every servo" in capsys.readouterr().out


@pytest.mark.parametrize("argv, msg", [
    (["--servo", "ax12", "--dry-run"], "--servo: AX-12A speaks Dynamixel Protocol 1.0 only"),
    (["--servo", "x8-9", "--dry-run"], "--servo: x8-9 (HEBI X8-9) is not a Dynamixel servo"),
    ([], "--port: required"),
    (["--port", "/nonexistent/ttyUSB9"], "--port: cannot open"),
    (["--dry-run", "--period-s", "1"], "peak joint speed"),
    (["--dry-run", "--ids", "1-8"], "ids: 8 servo IDs for 16 joints"),
    (["--dry-run", "--ids", "1-1000000000000"], "argument --ids: '1-1000000000000': each ID is in 0..252"),  # was MemoryError
    (["--dry-run", "--ids", "1-" + "9" * 20], "each ID is in 0..252"),  # OverflowError
    # an empty range and a repeated ID said "IDs must be different, each in 0..252", naming --ids twice
    (["--dry-run", "--ids", "5-1"], "argument --ids: '5-1': an empty range (write it low-high)"),
    (["--dry-run", "--ids", "1,2,2"], "argument --ids: ID 2 is given twice; IDs must be different"),
])
def test_cli_refusals(examples_dir, capsys, argv, msg):
    try:
        code = main(["run", str(examples_dir / "omega_turn.json"), *argv])
    except SystemExit as e:  # a flag's own type: argparse's one-line error
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("omegaturn: error: ") and msg in err and err.count("\n") == 1


@pytest.mark.slow(reason="runs the servo emulator in real time in a subprocess")
def test_cli_run_sigterm_is_143_and_disables_torque(examples_dir, tmp_path):
    """SIGTERM (a batch scheduler's time limit) during an emulated run: exit 143 as every command,
    with the torque disabled (it reported 130, "interrupted")."""
    import os
    import subprocess
    import sys
    import time
    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "omegaturn.cli", "run", str(examples_dir / "omega_turn.json"),
                          "--emulate", "--period-s", "3", "--cycles", "20", "--watchdog-ms", "1000",
                          "--bus-watchdog-ms", "2000"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().startswith("emulated bus on ")
        time.sleep(4.0)  # homing, then streaming
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("omegaturn: terminated (SIGTERM)") and "Traceback" not in err
    if "ticks at" in out:  # stopped while streaming: the runner's own clean-up ran
        assert "torque disabled on every servo" in err
