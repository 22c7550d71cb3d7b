"""The lattice planner (issue 13): plans that the simulator confirms, peg clearance of the simulated
body (also in a 0.4 BL peg board), mirror symmetry on a mirrored scene, unreachable goals, and the
closed-loop re-planning logic on fake measured poses."""

import json
import math

import numpy as np
import pytest

from omegaturn.cli import main
from omegaturn.planning import PlanNotFoundError, Scene, build_primitives, plan_path
from omegaturn.gaits import Serpenoid
from omegaturn.planning.execute import first_step, goal_reached, no_progress, run_closed_loop
from omegaturn.quasistatic import SolverSettings, se2_compose, se2_inverse
from omegaturn.robot import Robot
from omegaturn.schedule import Schedule, load_schedule, simulate_schedule

ROBOT = Robot()
L = ROBOT.body_length_m


@pytest.fixture(scope="module")
def prims():
    return build_primitives(ROBOT, angles_deg=(90.0, 180.0), forward_cycles=(1, 4))


def _scene():
    """A 1 BL peg board with a few pegs removed on one side only (no mirror symmetry of its own)."""
    sc = Scene.pegboard(ROBOT, 1.0, extent_bl=5.0)
    keep = ~((sc.centres[:, 1] > 0.5 * L) & (sc.centres[:, 0] > 1.0 * L) & (sc.centres[:, 0] < 2.6 * L))
    return Scene(sc.centres[keep], sc.radii[keep])


START = (0.5 * L, math.sqrt(3) / 6 * L, 0.0)


def _dist_links_to_pegs(res, start, scene):
    c, s = math.cos(start[2]), math.sin(start[2])
    h = ROBOT.link_length_m / 2
    lc, la = res.link_centre.reshape(-1, 2), res.link_angle.reshape(-1)
    u = h * np.stack([np.cos(la), np.sin(la)], -1)
    a, b = lc - u, lc + u
    R = np.array([[c, -s], [s, c]])
    a, b = a @ R.T + start[:2], b @ R.T + start[:2]
    out = np.inf
    for pc, r in zip(scene.centres, scene.radii):
        ab = b - a
        t = np.clip(np.sum((pc - a) * ab, -1) / np.sum(ab * ab, -1), 0, 1)
        out = min(out, float(np.min(np.linalg.norm(pc - (a + t[:, None] * ab), axis=-1)) - r))
    return out


@pytest.mark.slow(reason="plans and simulates a whole path")
def test_plan_reaches_goal_and_simulation_confirms_it(prims):
    scene = _scene()
    goal = (START[0] + 2.5 * L, START[1] + 1.0 * L, None)
    plan = plan_path(START, goal, prims, scene, ROBOT)
    assert math.hypot(plan.poses[-1][0] - goal[0], plan.poses[-1][1] - goal[1]) <= 0.25 * L
    res = simulate_schedule(plan.schedule(), ROBOT)
    end = se2_compose(np.array(START), res.final_pose())
    # primitives compose exactly (same shape at every junction; the model is memoryless): round-off only
    assert np.max(np.abs(end - plan.poses[-1])) < 1e-9
    # every instant of the simulated body (64 steps per cycle, twice the planner's samples) keeps
    # half a link width from the pegs, less 3 mm for the motion between the planner's samples
    assert _dist_links_to_pegs(res, START, scene) >= ROBOT.link_width_m / 2 - 0.003


def test_plan_animation(prims, tmp_path):
    from omegaturn.planning.plots import animate_plan
    plan = plan_path(START, (START[0] + 0.5 * L, START[1], None), prims, _scene(), ROBOT)
    res = simulate_schedule(plan.schedule(), ROBOT)
    gif = animate_plan(plan, res, _scene(), ROBOT, tmp_path / "p.gif", max_frames=3)
    from PIL import Image
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 3


def test_goal_heading_is_reached(prims):
    goal = (START[0] + 1.5 * L, START[1] + 1.5 * L, math.pi / 2)
    plan = plan_path(START, goal, prims, Scene.flat(), ROBOT)
    assert abs(math.remainder(plan.poses[-1][2] - math.pi / 2, 2 * math.pi)) <= math.radians(22.5)


def test_mirror_symmetry(prims):
    scene = _scene()
    goal = (START[0] + 2.5 * L, START[1] + 1.0 * L, None)
    a = plan_path(START, goal, prims, scene, ROBOT)
    mstart, mgoal = (START[0], -START[1], -START[2]), (goal[0], -goal[1], None)
    b = plan_path(mstart, mgoal, [p.mirrored() for p in prims], scene.mirrored(), ROBOT)
    assert b.cycles == a.cycles and b.expansions == a.expansions
    assert [p.turn_deg for p in b.primitives] == [-p.turn_deg for p in a.primitives]
    np.testing.assert_allclose(b.poses * [1, -1, -1], a.poses, atol=1e-12)
    # and the mirrored primitives are what the simulator predicts for the mirrored gaits: the full
    # form from rest, and the window after one forward cycle
    m = [p.mirrored() for p in prims][-1]
    res = simulate_schedule(Schedule(m.first.segments), ROBOT)
    np.testing.assert_allclose(res.final_pose(), m.first.delta, atol=1e-8)
    i0 = res.steps_per_cycle
    window = se2_compose(se2_inverse(np.array([*res.com[i0], res.heading[i0]])), res.final_pose())
    np.testing.assert_allclose(window, m.delta, atol=1e-8)


def test_enclosed_goal_is_unreachable(prims):
    ring = np.array([[3 * L + 0.12 * L * math.cos(t), 0.12 * L * math.sin(t)]
                     for t in np.linspace(0, 2 * np.pi, 24, endpoint=False)])
    scene = Scene(ring, np.full(len(ring), 0.0125))
    with pytest.raises(PlanNotFoundError, match="goal unreachable: every reachable lattice pose within 0.5 body lengths"):
        plan_path((0.0, 0.0, 0.0), (3 * L, 0.0, None), prims, scene, ROBOT, workspace_pad_m=0.5 * L)


@pytest.mark.slow(reason="plans through the CLI")
def test_cli_plan_and_bad_start(tmp_path, capsys):
    out = tmp_path / "plan.json"
    base = ["plan", "--turn-angles-deg", "180", "--cache", str(tmp_path / "c"), "-o", str(out)]
    assert main(base + ["--start", "0,0,0", "--goal", "0.4,0.2"]) == 0
    sched, robot = load_schedule(out)
    d = json.loads(out.read_text())
    assert d["plan"]["verified"]["max_difference_from_plan"] < 1e-9
    assert "; no pegs\n" in capsys.readouterr().out  # flat ground: no clearance to report (was "inf cm")
    out.unlink()
    # a rock pile is planned as flat ground (the quasi-static model has no terrain), and says so
    assert main(base + ["--start", "0,0,0", "--goal", "0.4,0.2", "--env", "rockpile"]) == 0
    assert "planned as on flat ground" in capsys.readouterr().out
    d_rock = json.loads(out.read_text())
    assert d_rock["plan"]["env"]["kind"] == "rockpile" and d_rock["plan"]["cycles"] == d["plan"]["cycles"]
    out.unlink()
    assert main(base + ["--start", "0.5,0.2887,0", "--goal", "3,0", "--env", "pegboard:0.4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "overlaps a peg" in err
    assert main(base + ["--start", "0,0,0", "--goal", "1,0", "--atlas", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "atlas" in err
    with pytest.raises(SystemExit) as e:  # a bad flag: argparse's one line, exit 2
        main(base + ["--start", "0,0", "--goal", "3,0"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--start" in err


# 0.4 BL peg board: start so that the swept band of the k 1.25, A 50 deg serpenoid is centred in
# the channel between the peg rows y = 0 and y = 0.4 sqrt(3) / 2 BL (channel_forward_gait: the
# band's centre is 2.35 cm left of the start COM, and its motion 3.37 deg left of its heading)
NARROW = ["plan", "--forward", None, "--turn-angles-deg", "10", "--env", "pegboard:0.4"]
Y_CH = 0.4 * math.sqrt(3) / 4 - 0.0235 / L


@pytest.fixture(scope="module")
def narrow_args(tmp_path_factory):
    d = tmp_path_factory.mktemp("narrow")
    from omegaturn.io import save_gait
    fwd = d / "fwd.json"
    save_gait(fwd, Serpenoid(8, k=1.25, A=math.radians(50)), ROBOT)
    args = list(NARROW)
    args[2] = str(fwd)
    return args + ["--cache", str(d / "cache")], d


@pytest.mark.slow(reason="plans and simulates at three time resolutions")
def test_pegboard_04_plan_clears_the_pegs(narrow_args, capsys):
    args, d = narrow_args
    out = d / "p04.json"
    assert main(args + ["--start", f"0.1,{Y_CH},-3.37", "--goal", f"1.6,{Y_CH}", "-o", str(out)]) == 0
    sched, robot = load_schedule(out)
    plan = json.loads(out.read_text())["plan"]
    start = (0.1 * L, Y_CH * L, math.radians(-3.37))
    res = simulate_schedule(sched, ROBOT)
    end = se2_compose(np.array(start), res.final_pose())
    # reaches the goal within the 0.25 BL tolerance in the simulation of the whole schedule
    assert math.hypot(end[0] / L - 1.6, end[1] / L - Y_CH) <= 0.25
    # every simulated instant keeps half a link width from the pegs, at the planner's 64 steps per
    # cycle and at 256 (1.015 and 1.017 cm gaps); the plan's gap is a lower bound of both, within
    # the 1.25 mm half sweep step (0.89 cm)
    scene = Scene.pegboard(ROBOT, 0.4, extent_bl=4.0)
    fine = simulate_schedule(sched, ROBOT, None, SolverSettings(n_steps=256))
    gaps = [_dist_links_to_pegs(r, start, scene) - ROBOT.link_width_m / 2 for r in (res, fine)]
    assert 0 <= plan["min_peg_gap_m"] <= min(gaps) <= plan["min_peg_gap_m"] + 0.0015, (gaps, plan["min_peg_gap_m"])
    # the plan says how much its end pose moves at twice the time resolution (the review: a 39-cycle
    # plan's heading moved 0.43 deg and nothing said so): its numbers are that simulation's
    f = plan["verified"]["fine"]
    twice = simulate_schedule(sched, ROBOT, None, SolverSettings(n_steps=128, refine=False))
    e2 = se2_compose(np.array(start), twice.final_pose())
    assert f["steps_per_cycle"] == 128
    assert f["end_pose"]["x_bl"] == pytest.approx(e2[0] / L, abs=1e-12)
    assert f["heading_difference_deg"] == pytest.approx(math.degrees(e2[2] - end[2]), abs=1e-9)
    capsys.readouterr()


def test_pegboard_04_unreachable_goal_exit_3(narrow_args, capsys):
    """Off the channel lines the swept body of every primitive hits a peg: exit 3 with the reason."""
    args, d = narrow_args
    out = d / "none.json"
    capsys.readouterr()
    assert main(args + ["--start", f"0.1,{Y_CH},-3.37", "--goal", "1.0,1.0", "-o", str(out)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("omegaturn: no plan: goal unreachable: every reachable")
    assert not out.exists()


def test_closed_loop_replans_from_measured_poses(prims):
    """A fake robot that turns 4 deg per cycle more than planned: the open-loop plan misses the
    goal, the closed loop (re-planned from each measured pose) reaches it, one step per plan."""
    goal = (START[0] + 2.0 * L, START[1] + 0.5 * L, None)
    bias = math.radians(4.0)
    plan = plan_path(START, goal, prims, Scene.flat(), ROBOT)
    pose = np.array(START)
    for p in plan.primitives:
        pose = se2_compose(pose, np.array(p.delta)) + [0, 0, bias * p.cycles]
    assert not goal_reached(pose, goal, 0.25 * L, math.pi)
    seen = []

    def execute(step, first):
        seen.append((step.name, first))
        p = step.start if first else step
        pose = se2_compose(np.array(execute.pose), np.array(p.delta)) + [0, 0, bias * p.cycles]
        execute.pose = tuple(pose)
        return pose
    execute.pose = START
    res = run_closed_loop(START, goal, prims, Scene.flat(), ROBOT, execute, max_cycles=3 * plan.cycles)
    assert res.reached and goal_reached(res.poses[-1], goal, 0.25 * L, math.pi)
    assert len(res.plan_times_s) == len(res.steps) == len(seen) and seen[0][1] and not any(f for _, f in seen[1:])
    # a forward step is always one cycle (the first cycle of forward x c), so the loop re-plans every cycle
    assert all(s.cycles == 1 for s in res.steps if s.turn_deg == 0)
    assert first_step(plan, prims).cycles <= plan.primitives[0].cycles


def test_no_progress_rule():
    """The stop rule on cost-to-go histories (cycles run, cycles of the re-plan)."""
    assert no_progress([(0, 20)]) is None
    assert no_progress([(c, 20 - c) for c in range(15)]) is None  # on track: one cycle per cycle
    assert no_progress([(c, 20 - c / 4) for c in range(15)]) is None  # slow, new lows every two cycles
    still = [(c, 20) for c in range(11)]  # a robot that does not move
    assert no_progress(still[:10]) is None  # 9 cycles without a new low: goes on
    stall = no_progress(still)
    assert stall is not None and stall.startswith("stopped: no progress") and "K = 10" in stall
    # a loop that loses ground after a long turn and recovers is judged from its lowest value so far
    # (the shape of a closed-loop offset trial in MuJoCo that arrived at 57 cycles)
    assert no_progress([(0, 47), (30, 18), (38, 9), (47, 17), (53, 4)]) is None
    assert no_progress([(0, 47), (30, 18), (38, 9), (47, 17), (48, 17)]) is not None
    assert no_progress([(0, 20), (5, 19.8), (10, 19.6)]) is not None  # drops under half a cycle do not count


def _scaled_executor(start, scale):
    """A fake robot whose steps move the body ``scale`` times the predicted translation (turns exact)."""
    def execute(step, first):
        p = step.start if first else step
        dx, dy, dth = p.delta
        execute.pose = tuple(se2_compose(np.array(execute.pose), np.array([scale * dx, scale * dy, dth])))
        return execute.pose
    execute.pose = start
    return execute


def test_closed_loop_stops_when_the_robot_makes_no_progress(prims):
    """A robot that does not move (as the 80 deg serpenoid in MuJoCo on flat ground): the loop stops
    after K = 10 cycles with the reason, instead of spending its whole cycle budget."""
    goal = (START[0] + 1.0 * L, START[1], None)
    res = run_closed_loop(START, goal, prims, Scene.flat(), ROBOT, _scaled_executor(START, 0.0), max_cycles=200)
    assert not res.reached and res.message.startswith("stopped: no progress"), res.message
    assert "BL from the goal" in res.message
    longest = max(p.start.cycles for p in prims if p.turn_deg != 0)
    assert 10 <= res.cycles <= max(10, 2 * longest) + longest  # K cycles, plus at most one step to close it
    # a robot at half the predicted speed is slow, not stuck: it goes on and arrives
    res = run_closed_loop(START, goal, prims, Scene.flat(), ROBOT, _scaled_executor(START, 0.5), max_cycles=200)
    assert res.reached, res.message


def test_mujoco_open_loop_turn_primitive(prims):
    """One turn primitive from rest, run open loop in MuJoCo on flat ground (about 4 cycles)."""
    pytest.importorskip("mujoco")
    from omegaturn.planning import PlanResult
    from omegaturn.planning.execute import run_planned_trial
    p = next(q for q in prims if q.turn_deg == 90).start
    end = se2_compose(np.array(START), np.array(p.delta))
    plan = PlanResult(primitives=(p,), poses=np.array([START, end]), cycles=p.cycles, expansions=0, time_s=0.0,
                      goal=(end[0], end[1], end[2]), min_clearance_m=math.inf)
    m = run_planned_trial(plan, prims, Scene.flat(), ROBOT, {"kind": "flat"})
    assert m["stable"] and m["contacts"] == 0 and m["duration_s"] == pytest.approx(p.cycles * 10.0)
    # MuJoCo's turns track the quasi-static prediction to a few degrees (a -135 deg primitive turned
    # -135.2 deg in the benchmark; turn-by-angle's open-loop errors on flat ground are <= 10 deg)
    assert abs(m["heading_error_deg"]) <= 10.0


def test_plan_cli_picks_the_mujoco_forward_gait_only_with_mujoco(monkeypatch, capsys):
    """``plan --mujoco`` plans with the forward gait for MuJoCo execution (flat, wide boards);
    without --mujoco the quasi-static default stays; --forward wins over both."""
    import argparse

    import omegaturn.planning as planning
    from omegaturn.commands.plan import _primitives
    from omegaturn.planning.primitives import default_forward_gait, mujoco_forward_gait
    seen = []
    monkeypatch.setattr(planning, "build_primitives", lambda *a, **kw: seen.append(kw["forward_gait"]) or [])

    def args(mujoco, env=("flat", None)):
        return argparse.Namespace(forward=None, env=env, peg_diameter_m=0.025, turn_angles_deg=None, steered=False,
                                  cache="none", mujoco=mujoco)
    _primitives(args("closed"), ROBOT, None, False, None, None)
    assert seen[-1] == mujoco_forward_gait(ROBOT) and "forward gait for MuJoCo execution" in capsys.readouterr().out
    _primitives(args(None), ROBOT, None, False, None, None)
    assert seen[-1] is None  # build_primitives' own default, default_forward_gait
    assert default_forward_gait(ROBOT) != mujoco_forward_gait(ROBOT)
    # a narrow board keeps the channel gait (no gait that fits the channel agrees with MuJoCo)
    _primitives(args("open", ("pegboard", 0.4)), ROBOT, None, True, None, None)
    assert seen[-1] != mujoco_forward_gait(ROBOT) and seen[-1].A == pytest.approx(math.radians(50))


@pytest.mark.slow(reason="builds the motion primitives once per solver field")
def test_the_primitives_cache_warns_about_a_damaged_entry_and_keys_every_solver_field(tmp_path):
    from omegaturn.planning import build_primitives
    from omegaturn.quasistatic import SolverSettings
    kw = dict(angles_deg=(90.0,), forward_cycles=(1,), cache=tmp_path)
    first = build_primitives(Robot(), **kw)
    (entry,) = tmp_path.iterdir()
    entry.write_text(entry.read_text() + "garbage")
    warned = []
    again = build_primitives(Robot(), warn=warned.append, **kw)
    assert len(warned) == 1 and "not valid JSON: recomputed" in warned[0]  # it was recomputed silently
    # the same primitives (to rounding: the first build may run on the numpy twin of the kernels,
    # the second on the kernels, once the first loaded numba; they agree to about 1e-16)
    assert np.allclose([p.delta for p in again], [p.delta for p in first], rtol=0, atol=1e-12)
    # a solver differing in a field the key left out (refine) has its own entry
    build_primitives(Robot(), solver=SolverSettings(refine=False), warn=warned.append, **kw)
    assert len(list(tmp_path.iterdir())) == 2 and len(warned) == 1
    # the entry keeps the schedules, not the swept links (46 MB of them at the 2.5 mm sweep step):
    # those are simulated again on reuse, and a step that moves otherwise is recomputed with a line
    size = entry.stat().st_size
    assert size < 200_000, size
    d = json.loads(entry.read_text())
    d["result"][0]["delta"][0] += 0.01  # edited, with a digest made to match
    from omegaturn._jobs import digest
    d["digest"] = digest(d["result"])
    entry.write_text(json.dumps(d))
    third = build_primitives(Robot(), warn=warned.append, **kw)
    assert len(warned) == 2 and "moves otherwise when simulated again: recomputed" in warned[1], warned
    assert np.allclose([p.delta for p in third], [p.delta for p in first], rtol=0, atol=1e-12)
    # a turn's label (its name and nominal angle, which plan.json reports) edited to the other
    # direction, with a digest made to match: the simulated turn disagrees, so it is recomputed
    def edited(change):
        d = json.loads(entry.read_text())
        change(d["result"])
        d["digest"] = digest(d["result"])
        entry.write_text(json.dumps(d))
        return build_primitives(Robot(), warn=warned.append, **kw)

    def flip(result):
        turn = next(r for r in result if r["name"] == "turn +90")
        turn["name"], turn["turn_deg"] = "turn -90", -90.0

    fourth = edited(flip)  # now two "turn -90": not the set asked for
    assert len(warned) == 3 and "is not the primitive set asked for: recomputed" in warned[2], warned
    assert [(p.name, p.turn_deg) for p in fourth] == [(p.name, p.turn_deg) for p in first]
    fifth = edited(lambda result: next(r for r in result if r["name"] == "turn +90").update(turn_deg=91.0))
    assert len(warned) == 4 and "turn +90 turns otherwise than its label says: recomputed" in warned[3], warned
    # review 2026-12-25: a set with turns deleted planned other, longer paths; a turn may be left
    # out only where it cannot be made, which is tried again
    sixth = edited(lambda result: result.remove(next(r for r in result if r["name"] == "turn -90")))
    assert len(warned) == 5 and "lacks turn -90, which can be made: recomputed" in warned[4], warned
    assert [p.name for p in fifth] == [p.name for p in sixth] == [p.name for p in first]


def test_cli_plan_with_an_unstable_mujoco_run_prints_no_errors_and_exits_3(tmp_path, capsys, monkeypatch,
                                                                           examples_dir):
    """It printed the position and heading errors of a run whose physics went unstable, exit 0."""
    import omegaturn.planning.execute as execute
    monkeypatch.setattr(execute, "run_planned_trial", lambda *a, **k: {
        "success": False, "position_error_bl": 0.7, "heading_error_deg": 12.0, "stable": False,
        "message": "qacc NaN"})
    out = tmp_path / "p.json"
    rc = main(["plan", "--start", "0,0,0", "--goal", "0.4,0.2", "-o", str(out), "--cache", str(tmp_path / "c"),
               "--mujoco", "open", "--turn-angles-deg", "180", "--forward", str(examples_dir / "serpenoid.json")])
    cap = capsys.readouterr()
    assert rc == 3 and out.exists() and "position_error_bl" not in cap.out
    assert cap.err.startswith("omegaturn: not converged: the MuJoCo open-loop run became unstable (qacc NaN)")


def test_the_swept_links_cover_the_motion_between_simulated_steps(prims):
    """The planner's clearance test holds at every instant, not only at its samples: the links of
    a primitive are drawn at sub-steps so close that no point of a link moves more than the sweep
    step between two, and every point of the body's motion, simulated independently at 8 times
    the time resolution (512 steps per cycle), lies within half that step of a segment (plus 1 mm
    for the finer simulation's own drift over 3-4 cycles). At 32 samples per cycle a link's end
    moved up to 13 cm between two samples, and a plan passed pegs a link crossed (the review's
    board of 0.8 BL: a 4.6 mm overlap reported as clear)."""
    from scipy.spatial import cKDTree

    from omegaturn.planning.primitives import swept_links
    step = 0.05 * ROBOT.link_width_m
    for prim in prims:
        full = prim.start
        assert np.allclose(prim.pads, ROBOT.link_width_m / 2 + step / 2)
        fine = simulate_schedule(Schedule(full.segments), ROBOT, None, SolverSettings(n_steps=512, refine=False))
        i0 = 0 if prim.first is None else full.segments[0].cycles * fine.steps_per_cycle
        frame = (fine.com[i0, 0], fine.com[i0, 1], fine.heading[i0])
        pts, _ = swept_links(fine.link_centre[i0:], fine.link_angle[i0:], ROBOT, frame, 1.0)  # every fine step
        q = np.concatenate([pts[:, 0], pts[:, 1], pts.mean(axis=1)])  # both ends and the middle of each link
        # the same points of the primitive's segments (a fine end point lies within half a step of
        # the same end of the nearer of the two sub-steps around it)
        d = cKDTree(np.concatenate([prim.links[:, 0], prim.links[:, 1], prim.links.mean(axis=1)])).query(q)[0]
        assert d.max() <= step / 2 + 0.001, (prim.name, d.max())


@pytest.mark.parametrize("argv, msg", [
    (["--start", "0,0,0", "--goal", "0,0"], "--goal: the start is already at the goal (within --goal-tol-bl 0.25)"),
    (["--start", "0,0,0", "--goal", "1,0", "--env", "pegboard:0.1", "--peg-diameter-m", "1"],
     "peg_diameter_m: 1 m pegs touch at spacing 0.126 m (0.1 BL)")])
def test_cli_plan_says_what_the_user_gave_wrong(tmp_path, capsys, argv, msg):
    """A goal at the start said "segments: a schedule needs at least one segment"; pegs wider than
    their spacing gave "no forward serpenoid fits the -89.1 cm channels" (give --forward)."""
    rc = main(["plan", *argv, "-o", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and msg in err, err
    assert list(tmp_path.iterdir()) == []
