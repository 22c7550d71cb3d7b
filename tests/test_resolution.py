"""The default time resolution is enough for the gait it is given, or the result says it is not
(issue 10: with 200 joints the default 64 steps gave 2400.3 deg against 2373.6 deg at 1024 steps,
silently).

:func:`omegaturn.quasistatic.simulate` doubles ``n_steps`` until the body turns at most
``SolverSettings.max_step_turn`` (10 deg) and no joint moves more than
``SolverSettings.max_step_joint`` (30 deg) in one step. A 48-joint omega turn shows the problem
quickly: it turns 468.5 deg per cycle, 25.8 deg in its fastest step at 64 steps.
"""

import json

import numpy as np
import pytest

from omegaturn.io import gait_from_dict
from omegaturn.quasistatic import SolverSettings, simulate


def _omega(n_joints, examples_dir):
    d = json.loads((examples_dir / "omega_turn.json").read_text())
    d["joints"] = n_joints
    return gait_from_dict(d)


def test_many_joints_are_refined_to_the_stated_accuracy(examples_dir):
    gait, robot = _omega(48, examples_dir)
    auto = simulate(gait, robot)
    coarse = simulate(gait, robot, solver=SolverSettings(refine=False))
    fine = simulate(gait, robot, solver=SolverSettings(n_steps=512, refine=False))
    assert auto.converged and coarse.converged and fine.converged
    assert auto.resolved and auto.solver.n_steps == 256  # 64 -> 128 -> 256 (6.5 deg per step)
    assert np.degrees(auto.max_step_turn_rad) <= 10.0
    assert auto.metrics()["n_steps"] == 256 and auto.metrics()["resolved"] is True
    # The midpoint rule's error grows like the square of the turn per step: at most 10 deg per
    # step keeps a cycle within 0.05 deg of the fine limit (measured: 0.006 deg at 256 steps),
    # while the unrefined 64 steps are 0.25 deg off.
    ref = fine.rotation_deg_per_cycle
    assert abs(auto.rotation_deg_per_cycle - ref) < 0.05
    assert abs(coarse.rotation_deg_per_cycle - ref) > 0.2


def test_unrefined_result_says_it_is_under_resolved(examples_dir):
    gait, robot = _omega(48, examples_dir)
    res = simulate(gait, robot, solver=SolverSettings(refine=False))
    assert res.converged and not res.resolved
    assert "under-resolved" in res.message and "raise n_steps" in res.message
    m = res.metrics()
    assert m["resolved"] is False and m["n_steps"] == 64
    assert m["max_step_turn_deg"] == pytest.approx(25.8, abs=0.1)  # measured 25.84 deg
    # The cap of the refinement also reports instead of refining further.
    capped = simulate(gait, robot, solver=SolverSettings(max_steps=127))
    assert not capped.resolved and capped.solver.n_steps == 64


@pytest.mark.parametrize("name", ["omega_turn", "offset_turn", "serpenoid"])
def test_examples_keep_the_default_64_steps(name, examples_dir):
    # The three examples turn at most 4.3 deg per step at 64 steps: no refinement, so their
    # golden numbers (tests/test_golden.py) are those of 64 steps.
    from omegaturn.io import load_gait
    res = simulate(*load_gait(examples_dir / f"{name}.json"))
    assert res.resolved and res.solver.n_steps == 64
    assert np.degrees(res.max_step_turn_rad) < 4.5


def test_a_coarse_step_where_the_body_does_not_turn_is_refined_or_reported(examples_dir):
    # The body's rotation alone cannot see this: the example serpenoid does not turn, and at 4
    # steps per cycle its joints move 49.5 deg per step and it moves 20 % less than at 1024 steps
    # (measured: -20.16 %). SolverSettings.max_step_joint (30 deg) refines it to 8 steps
    # (26.8 deg per step), within 1 % of the fine limit (measured +0.66 %).
    from omegaturn.io import load_gait
    gait, robot = load_gait(examples_dir / "serpenoid.json")
    fine = simulate(gait, robot, solver=SolverSettings(n_steps=1024, refine=False)).displacement_m_per_cycle
    coarse = simulate(gait, robot, solver=SolverSettings(n_steps=4, refine=False))
    assert coarse.converged and not coarse.resolved
    assert "a joint moves 49.5 deg in one of the 4 time steps" in coarse.message, coarse.message
    assert coarse.metrics()["max_step_joint_deg"] == pytest.approx(49.5, abs=0.05)
    assert abs(coarse.displacement_m_per_cycle / fine - 1) > 0.15
    auto = simulate(gait, robot, solver=SolverSettings(n_steps=4))
    assert auto.resolved and auto.solver.n_steps == 8 and auto.message == "converged"
    assert np.degrees(auto.max_step_joint_rad) <= 30.0
    assert abs(auto.displacement_m_per_cycle / fine - 1) < 0.01


def test_a_schedule_is_held_to_the_same_joint_step():
    from omegaturn.gaits import Serpenoid
    from omegaturn.schedule import Schedule, Segment, simulate_schedule
    sched = Schedule((Segment(Serpenoid(8, k=1.5, A=0.9), 2),))
    coarse = simulate_schedule(sched, solver=SolverSettings(n_steps=4, refine=False))
    assert coarse.converged and not coarse.resolved and "a joint moves" in coarse.message
    assert coarse.metrics()["max_step_joint_deg"] > 30.0
    auto = simulate_schedule(sched, solver=SolverSettings(n_steps=4))
    assert auto.resolved and auto.steps_per_cycle >= 8 and np.degrees(auto.max_step_joint_rad) <= 30.0


@pytest.mark.parametrize("value", [0.0, -1.0, 7.0, float("nan"), "30"])
def test_max_step_joint_outside_its_range_is_one_line(value):
    from omegaturn._validate import InputError
    with pytest.raises(InputError, match=r"^max_step_joint"):
        SolverSettings(max_step_joint=value)


def test_still_steps_are_not_solved_at_a_zero_smoothing_speed():
    # A step where the shape does not change is still (its answer is 0); the nonconvex Newton
    # solved it anyway at a zero smoothing speed, got 0/0 (a RuntimeWarning from media/coulomb.py),
    # and its NaN went through every continuation and restart: an anisotropic turn's 65-step
    # schedule took 35 s instead of 0.03 s (`omegaturn turn --medium anisotropic --steps 32
    # --quad 6`, a review). A segment at amplitude scale 0 is still throughout.
    import warnings

    from omegaturn import TwoWave
    from omegaturn.media import AnisotropicCoulomb
    from omegaturn.schedule import Schedule, Segment, simulate_schedule
    sched = Schedule((Segment(TwoWave.example(), 1, scale=0.0), Segment(TwoWave.example(), 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = simulate_schedule(sched, medium=AnisotropicCoulomb(), solver=SolverSettings(n_steps=32, n_quad=6))
    assert res.converged
    first = res.s <= 2 * np.pi  # the still cycle
    assert np.ptp(res.heading[first]) < 1e-12 and np.ptp(res.com[first], axis=0).max() < 1e-12
