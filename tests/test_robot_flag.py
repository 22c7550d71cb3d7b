"""``--robot FILE|PRESET`` on every command (issue 14), and the commands that run on the given robot.

The loop test walks every registered subcommand (nested ones too): a new command must take
``--robot`` or be added to :data:`NO_ROBOT_FLAG` with the reason it has none.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict

import numpy as np
import pytest

from omegaturn.cli import build_parser, main
from omegaturn.robot import Robot
from omegaturn.robots import preset

#: Commands without ``--robot``, each with its reason. Extend it (with a reason) only for a command
#: that has no robot to choose.
NO_ROBOT_FLAG = {
    "gaits": "lists the gait templates and their keys; no robot is involved",
    "robot show": "takes the robot itself as its positional FILE|PRESET argument",
    "robot list": "lists the presets; no robot is chosen",
}


def _leaf_commands(parser, prefix=()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield " ".join(prefix), parser
        return
    for name, p in subs[0].choices.items():
        yield from _leaf_commands(p, prefix + (name,))


COMMANDS = dict(_leaf_commands(build_parser()))


def test_the_exclusion_list_names_only_registered_commands():
    assert set(NO_ROBOT_FLAG) <= set(COMMANDS), set(NO_ROBOT_FLAG) - set(COMMANDS)
    assert len(COMMANDS) > len(NO_ROBOT_FLAG) + 10  # the walk found the commands, not just a few


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_accepts_robot(name):
    """``--robot`` parses on every command (value kept in ``robot_spec`` for the shared helpers)."""
    parser = COMMANDS[name]
    if name in NO_ROBOT_FLAG:
        assert "--robot" not in parser._option_string_actions, f"{name} has --robot: drop it from NO_ROBOT_FLAG"
        return
    action = parser._option_string_actions.get("--robot")
    assert action is not None, f"omegaturn {name}: no --robot (add it, or list it in NO_ROBOT_FLAG with a reason)"
    assert action.dest == "robot_spec" and action.help


def test_condition_robot_keeps_the_links_at_the_condition():
    """paper-16 at N = 6: the 7 cm head and tail links stay, five 14 cm links between; every joint
    at the condition's limit. A uniform robot stays the uniform robot of the condition."""
    from omegaturn.studies.tasks import condition_robot
    r = condition_robot(preset("paper-16"), 6, 60.0)
    assert r.lengths == pytest.approx([0.07] + [0.14] * 5 + [0.07], abs=1e-15)
    assert r.masses == pytest.approx([0.1] + [0.2] * 5 + [0.1], abs=1e-15)
    assert r.modules == (1,) + (2,) * 5 + (1,)
    assert r.limits == pytest.approx([math.radians(60)] * 6, abs=1e-15)
    big = condition_robot(preset("paper-16"), 10, 90.0)
    assert big.lengths == pytest.approx([0.07] + [0.14] * 9 + [0.07], abs=1e-15)
    assert condition_robot(Robot(), 7, 75.0) == Robot(n_joints=7, theta_max=math.radians(75))


def test_study_tasks_on_a_uniform_robot_are_the_tasks_without_one():
    """reproduce --robot uniform-9x14 asks for the same tasks (same cache keys) as no --robot."""
    from omegaturn.studies.hard_ground import StudyConfig
    with_r = StudyConfig(robot_json=json.dumps(Robot().to_dict(), sort_keys=True))
    for n, th in ((8, 60.0), (6, 90.0)):
        assert with_r.task(n_joints=n, theta_max_deg=th, k_o=1.0) == StudyConfig().task(n_joints=n, theta_max_deg=th,
                                                                                         k_o=1.0)
    t = StudyConfig(robot_json=json.dumps(preset("paper-16").to_dict())).task(n_joints=7, theta_max_deg=75.0)
    assert t.robot_json is not None and t.robot.lengths[0] == pytest.approx(0.07) and t.robot.n_joints == 7
    assert t.key() != StudyConfig().task(n_joints=7, theta_max_deg=75.0).key()


@pytest.mark.slow(reason="runs reproduce on a preset")
def test_reproduce_on_a_preset_runs_every_task_on_it(tmp_path, monkeypatch, capsys):
    """reproduce --robot paper-16 (fake optimizations, no MuJoCo, no granular): every hard-ground
    task is paper-16's links at its condition, and the report's first line names the robot."""
    from omegaturn import TwoWave
    from omegaturn.studies import tasks as tasks_mod
    gait = TwoWave.example().to_file_dict()
    seen = []

    def fake(task):
        seen.append(task)
        v = 10.0 + 50 * task.k_o
        return {"task": asdict(task), "key": task.key(), "abs_rotation_deg": v, "rotation_deg": v, "feasible": True,
                "optimizer_converged": True, "message": "fake", "gait": gait, "seconds": 0.0}

    monkeypatch.setattr(tasks_mod, "run_task", fake)
    out = tmp_path / "report"
    assert main(["reproduce", "--quick", "--no-mujoco", "--no-granular", "--robot", "paper-16", "--workers", "1",
                 "--no-progress", "-o", str(out)]) == 0
    assert "robot paper-16" in capsys.readouterr().out
    assert seen and {t.n_joints for t in seen} == {6, 7, 8}
    for t in seen:
        r = t.robot
        assert r.lengths[0] == pytest.approx(0.07) and r.lengths[-1] == pytest.approx(0.07)
        assert np.allclose(r.lengths[1:-1], 0.14) and r.limits == pytest.approx(math.radians(t.theta_max_deg))
    assert (out / "README.md").read_text().splitlines()[0].endswith("; robot paper-16)")
    res = json.loads((out / "results.json").read_text())
    assert res["config"]["robot"] == preset("paper-16").to_dict()


def test_plan_on_a_preset(tmp_path):
    """plan --robot paper-16: the schedule file holds that robot and its plan is what that robot
    does (simulated again here; the uniform robot ends elsewhere)."""
    from omegaturn.schedule import load_schedule, simulate_schedule
    out = tmp_path / "plan.json"
    assert main(["plan", "--robot", "paper-16", "--turn-angles-deg", "180", "--cache", str(tmp_path / "c"),
                 "-o", str(out), "--start", "0,0,0", "--goal", "0.4,0.2"]) == 0
    sched, robot = load_schedule(out)
    assert robot == preset("paper-16")
    d = json.loads(out.read_text())["plan"]["verified"]
    assert d["max_difference_from_plan"] < 1e-9  # the planner's own check, on the file's robot
    L = robot.body_length_m
    end = simulate_schedule(sched, robot).final_pose()
    assert end[0] / L == pytest.approx(d["simulated_end_pose"]["x_bl"], abs=1e-9)
    flat = simulate_schedule(sched, Robot()).final_pose()
    assert np.max(np.abs(flat - end)) > 1e-3  # the robot matters: the uniform robot moves otherwise


def test_plan_robot_with_another_joint_count_needs_its_gaits(tmp_path, capsys):
    f = tmp_path / "r.json"
    f.write_text(json.dumps({"joints": 6}))
    assert main(["plan", "--robot", str(f), "--start", "0,0,0", "--goal", "1,0", "-o", str(tmp_path / "p.json"),
                 "--cache", "none"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "6 joints" in err[0] and "--gait" in err[0], err


def test_peg_map_on_a_preset(tmp_path):
    """peg-map --robot paper-16: the trials run on that robot (their jobs and the map's config)."""
    pytest.importorskip("omegaturn.sim")
    from omegaturn.studies.peg_map import peg_map_jobs
    jobs, _ = peg_map_jobs(gaits=("omega",), spacings_bl=(0.3,), trials=1, cycles=1, period_s=5.0, seed=0,
                           robot=preset("paper-16"))
    assert jobs[0].robot == preset("paper-16") and jobs[0].gait.n_joints == 8
    out = tmp_path / "map"
    assert main(["peg-map", "--robot", "paper-16", "-o", str(out), "--gaits", "omega", "--spacings", "0.3",
                 "--trials", "1", "--cycles", "1", "--period-s", "5", "--workers", "1", "--no-progress"]) == 0
    d = json.loads((out / "peg_map.json").read_text())
    assert d["config"]["robot"] == preset("paper-16").to_dict()
    assert [(r["gait"], r["trials"]) for r in d["rows"]] == [("omega", 1)]
