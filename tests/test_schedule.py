"""Schedules (issue 13): C1 transitions, the fine-grid constraint check, the simulation of a whole
schedule against the periodic simulator, files and the CLI."""

import json
import math

import numpy as np
import pytest

from omegaturn.cli import main
from omegaturn.export import CommandSettings
from omegaturn.gaits import Serpenoid, TwoWave, mirror
from omegaturn.quasistatic import simulate
from omegaturn.robot import Robot
from omegaturn.schedule import (Schedule, Segment, check_schedule, load_schedule, resolve_transitions,
                                save_schedule, schedule_commands, simulate_schedule)

ROBOT = Robot()
OMEGA = TwoWave.example()
FORWARD = Serpenoid.example()


def _mixed():
    return Schedule((Segment(FORWARD, 1), Segment(OMEGA, 2, blend=0.3), Segment(OMEGA, 1, scale=0.4),
                     Segment(FORWARD, 1, blend=0.5)))


def test_one_segment_schedule_is_the_periodic_simulation():
    # same steps, same solver: only round-off may differ (1e-9 deg / 1e-12 m is far above it)
    res = simulate(OMEGA, ROBOT, cycles=3)
    sr = simulate_schedule(Schedule((Segment(OMEGA, cycles=3),)), ROBOT)
    assert np.max(np.abs(np.degrees(sr.heading - res.heading))) < 1e-9
    assert np.max(np.abs(sr.link_centre - res.link_centre)) < 1e-12
    assert sr.heading_change_deg == pytest.approx(3 * res.rotation_deg_per_cycle, abs=1e-9)


def test_transitions_are_c1():
    """Angles and phase rates continuous at every span boundary; the rates are the derivative of
    the angles (central differences, error O(h^2) ~ 1e-8 rad/rad at h = 1e-5)."""
    sched = _mixed()
    for sp in sched.spans[1:]:
        eps = 1e-9
        th, dth = sched.angles_and_rates(np.array([sp.start - eps, sp.start + eps]))
        assert np.max(np.abs(th[1] - th[0])) < 1e-7
        assert np.max(np.abs(dth[1] - dth[0])) < 1e-6
    s = np.linspace(1e-3, sched.total_phase - 1e-3, 3001)
    h = 1e-5
    _, dth = sched.angles_and_rates(s)
    fd = (sched.angles(s + h) - sched.angles(s - h)) / (2 * h)
    assert np.max(np.abs(fd - dth)) < 1e-6


def test_hard_switch_without_blend_would_jump():
    # the check above could not fail if the gaits agreed anyway: they do not at the switch
    a, _ = OMEGA.angles_and_rates(np.zeros(1))
    b, _ = FORWARD.angles_and_rates(np.zeros(1))
    assert np.max(np.abs(a - b)) > math.radians(10)


def test_constraint_check_and_lengthening():
    chk = check_schedule(_mixed(), ROBOT)
    assert chk.ok and chk.joint_limit_margin_deg > 0
    # a joint limit below the gaits' peak: refused in one line naming the excess
    with pytest.raises(ValueError, match="exceeds theta_max_deg"):
        resolve_transitions(_mixed(), Robot(theta_max=math.radians(60)))
    # wide links: the omega turn itself collides -> refused, naming the segment
    with pytest.raises(ValueError, match=r"segments\[1\]: the body collides"):
        resolve_transitions(_mixed(), Robot(link_width_m=0.12))


def test_collisions_found_per_span():
    """A serpenoid of half a wave at 75 deg curls the body through itself: the fine grid finds the
    penetration in that segment (and in the transition into it), not in the feasible omega turn."""
    sched = Schedule((Segment(OMEGA, 1), Segment(Serpenoid(8, k=0.5, A=1.3), 2, blend=0.1)))
    chk = check_schedule(sched, ROBOT)
    assert not chk.ok and chk.min_clearance_m < -0.01
    assert chk.span_clearance_m[0] > 0 and chk.span_clearance_m[2] < 0
    with pytest.raises(ValueError, match=r"segments\[1\]: the body collides"):
        resolve_transitions(sched, ROBOT)


def test_transition_motion_is_simulated():
    sr = simulate_schedule(_mixed(), ROBOT)
    spans = sr.segment_motion()
    trans = [s for s in spans if s["span"] == "transition"]
    assert len(trans) == 3
    # the spans add up to the whole motion
    assert sum(s["heading_change_deg"] for s in spans) == pytest.approx(sr.heading_change_deg, abs=1e-9)
    # and a transition between different gaits moves the body (it is not ignored)
    assert abs(trans[0]["heading_change_deg"]) > 0.1


def test_mirrored_schedule_mirrors_the_motion():
    s1 = _mixed()
    s2 = Schedule(tuple(Segment(mirror(s.gait), s.cycles, scale=s.scale, blend=s.blend) for s in s1.segments))
    a, b = simulate_schedule(s1, ROBOT), simulate_schedule(s2, ROBOT)
    assert b.heading_change_deg == pytest.approx(-a.heading_change_deg, abs=1e-7)
    assert np.max(np.abs(b.com[:, 1] + a.com[:, 1])) < 1e-9


def test_file_round_trip_and_commands(tmp_path):
    p = tmp_path / "s.json"
    save_schedule(p, _mixed(), ROBOT)
    sched, robot = load_schedule(p)
    assert sched == _mixed() and robot == ROBOT
    cmd = schedule_commands(sched, CommandSettings(period_s=2.0, rate_hz=50.0))
    assert cmd.angles.shape == (int(round(sched.total_cycles * 100)) + 1, 16)
    np.testing.assert_allclose(cmd.angles[:, 0::2], sched.angles(2 * np.pi * cmd.time_s / 2.0), atol=1e-12)
    assert np.all(cmd.angles[:, 1::2] == 0)


BAD = [
    ({"segments": []}, "format"),
    ({"format": "omegaturn-schedule/1", "segments": []}, "segments: expected a non-empty"),
    ({"format": "omegaturn-schedule/1", "segments": [{"cycles": 1}]}, r"segments\[0\].gait: missing"),
    ({"format": "omegaturn-schedule/1", "segments": [{"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35},
                                                       "cycles": 1.5}]}, r"segments\[0\].cycles"),
    ({"format": "omegaturn-schedule/1", "segments": [{"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35},
                                                       "speed": 1}]}, r"segments\[0\].speed: unknown key"),
    ({"format": "omegaturn-schedule/1", "segments": [{"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 999}}]},
     r"segments\[0\].gait.A_deg"),
    ({"format": "omegaturn-schedule/1", "segments": [{"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35},
                                                       "scale": "big"}]}, r"segments\[0\].scale"),
    ({"format": "omegaturn-schedule/1", "segments": [{"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35}},
                                                      {"gait": {"template": "serpenoid", "k": 1.5, "A_deg": 35},
                                                       "blend_cycles": 3}]}, r"segments\[1\].blend_cycles"),
]


@pytest.mark.parametrize("doc,match", BAD)
def test_bad_schedule_files_one_line_exit_2(tmp_path, capsys, doc, match):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    for argv in (["simulate", str(p)], ["export", str(p), "-o", str(tmp_path / "c.csv")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("omegaturn: error: ")
        import re
        assert re.search(match, err), err
    assert not (tmp_path / "c.csv").exists()


def test_cli_simulate_and_export_schedule(tmp_path, capsys):
    p = tmp_path / "s.json"
    save_schedule(p, _mixed(), ROBOT)
    assert main(["simulate", str(p), "--json", "--frames", str(tmp_path / "f.png")]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["heading_change_deg"] == pytest.approx(simulate_schedule(_mixed(), ROBOT).heading_change_deg, abs=1e-9)
    assert m["constraints"]["ok"] is True
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    out = tmp_path / "c.json"
    assert main(["export", str(p), "-o", str(out), "--period-s", "1", "--rate-hz", "20"]) == 0
    d = json.loads(out.read_text())
    assert len(d["time_s"]) == int(round(_mixed().total_cycles * 20)) + 1


def test_mujoco_runs_a_schedule(tmp_path, capsys):
    """One full cycle of the example omega turn, open loop on flat ground: MuJoCo turns it by the
    quasi-static prediction within 5 deg (the issue's open-loop goal; measured 2.2 deg)."""
    pytest.importorskip("mujoco")
    p = tmp_path / "s.json"
    save_schedule(p, Schedule((Segment(OMEGA, 1),)), ROBOT)
    assert main(["mujoco", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trials"][0]["stable"] is True
    assert out["quasistatic_heading_change_deg"] == pytest.approx(85.16, abs=0.01)
    assert abs(out["mean_error_deg"]) <= 5.0
    assert main(["mujoco", str(p), "--compliant"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not available for schedule files" in err


def test_schedule_metrics_check_each_joint_against_its_own_limit():
    """The omega turn peaks at 88.6 deg (yaw joint 4) but only 66.1 deg on yaw joint 2: limits 70
    deg there and 90 deg elsewhere admit it (the smallest limit, 70 deg, would not); 60 deg on
    joint 2 does not."""
    sched = Schedule((Segment(OMEGA, 1),))
    ok = Robot(joint_limits=tuple(np.radians([80, 70, 90, 90, 90, 90, 90, 90])))
    bad = Robot(joint_limits=tuple(np.radians([80, 60, 90, 90, 90, 90, 90, 90])))
    m = simulate_schedule(sched, ok).metrics()
    assert m["joint_limit_ok"] and m["max_abs_joint_deg"] > ok.theta_max_deg + 15
    assert not simulate_schedule(sched, bad).metrics()["joint_limit_ok"]


def test_schedule_commands_carry_exact_velocities():
    """The ROS 2 export of a schedule has velocities: the blended trajectory's phase derivative
    times 2 pi / period, which central differences of the positions reproduce (1 kHz samples: the
    O(dt^2) truncation, measured 4.8e-5 rad/s at peaks of 7.1 rad/s; bound 1e-4) through segments
    and blends."""
    cmd = schedule_commands(_mixed(), CommandSettings(period_s=2.0, rate_hz=1000.0))
    assert cmd.velocities.shape == cmd.angles.shape and cmd.rate_hz == 1000.0
    fd = (cmd.angles[2:] - cmd.angles[:-2]) * (1000.0 / 2)
    assert np.abs(cmd.velocities[1:-1] - fd).max() < 1e-4
    assert np.abs(cmd.velocities).max() > 1.0 and np.all(cmd.velocities[:, 1::2] == 0)
    pt = cmd.to_ros2()["points"][500]
    assert pt["velocities"] == list(cmd.velocities[500]) and pt["time_from_start"] == {"sec": 0, "nanosec": 500_000_000}


def test_an_unconverged_schedule_gives_no_pose():
    """Balances that did not converge (one iteration to a 1e-300 residual): the end pose and every
    number taken from it raise or are None; the planner's verification printed and saved it."""
    from omegaturn.quasistatic import NotConvergedError, SolverSettings
    from omegaturn.schedule import simulate_schedule
    from omegaturn.studies.forward_agreement import _quasistatic
    g = Serpenoid(8, k=1.25, A=math.radians(50))
    bad = SolverSettings(n_steps=16, tol=1e-300, max_iter=1, eps_stages=(1e-1,), refine=False)
    res = simulate_schedule(Schedule((Segment(g, 1),)), Robot(n_joints=8), None, bad)
    assert not res.converged
    with pytest.raises(NotConvergedError):
        res.final_pose()
    m = res.metrics()
    assert m["final_pose"] is None and m["heading_change_deg"] is None and m["converged"] is False
    with pytest.raises(NotConvergedError, match="forward gait"):
        _quasistatic(g, Robot(n_joints=8), bad)
    good = simulate_schedule(Schedule((Segment(g, 1),)), Robot(n_joints=8), None, SolverSettings(n_steps=16))
    assert good.converged and np.isfinite(good.final_pose()).all()


def test_swept_area_draws_each_link_with_its_own_length_and_width():
    """A still, straight body covers exactly the sum of its link rectangles (they meet end to end):
    paper-16's 7 cm end links and 14 cm middle links, not 17 links of the mean length (-14 %
    before), within 1 % (the raster's cells are a 200th of the body length)."""
    from omegaturn.robots import get_robot
    from omegaturn.schedule import swept_area
    robot = get_robot("paper-16")
    L = robot.lengths
    x = np.concatenate([[0.0], np.cumsum(L)])[:-1] + L / 2  # centres along x, end to end
    centre = np.stack([x, np.zeros_like(x)], -1)[None].repeat(3, axis=0)
    area = swept_area(centre, np.zeros((3, robot.n_links)), robot)
    exact = float(np.sum(robot.lengths * robot.widths))
    assert abs(area / exact - 1) < 0.01, (area, exact)
    assert not np.allclose(robot.lengths, robot.link_length_m)  # the test means something
