"""Screening runs in lockstep (issue 12's speed): the batched evaluations and the lockstep SLSQP
driver give every run exactly the numbers it gets alone.

Every comparison here is exact (``==`` on floats): each point's gait is solved, differentiated and
checked on its own inside the batched kernels, and the lockstep driver follows scipy's own SLSQP
loop, so a difference in the last bit would be a bug (or a scipy whose reverse-communication
kernel changed: then :func:`omegaturn.design.lockstep.available` must say no).
"""

import numpy as np
import pytest

from omegaturn import Robot, SolverSettings
from omegaturn.design import OptimizeSettings, TwoWaveFamily, optimize_two_wave
from omegaturn.design import lockstep
from omegaturn.design.derivatives import constraint_jacobians
from omegaturn.design.local import LocalJob, run_local
from omegaturn.design.problem import Failure, Problem, Tally
from omegaturn.media import Coulomb, parse_medium
from omegaturn.quasistatic import gradient
from omegaturn.quasistatic.gradient import cycle_gradients

DEG = np.pi / 180
SOLVER = SolverSettings(n_steps=32)
SMALL = OptimizeSettings(n_starts=12, n_screen=6, screen_iter=8, n_local=2, phase_samples=32, verify_samples=512)


def problem(n_joints=6, theta_max=75 * DEG, solver=SOLVER, optimizer=SMALL, medium=None):
    robot = Robot(n_joints=n_joints, theta_max=theta_max)
    return Problem(TwoWaveFamily.for_robot(robot, k_f=1.5, k_o=1.0), robot, medium or Coulomb(), solver, optimizer)


def points(pr, n, seed=0):
    sb = pr.family.sample_box
    return np.random.default_rng(seed).uniform(sb[:, 0], sb[:, 1], size=(n, pr.family.dim))


def test_batched_evaluations_are_the_single_ones_bit_for_bit():
    pr = problem()
    X = points(pr, 5)
    extra = np.array([0.4, 2.5])
    tallies = [Tally() for _ in X]
    many = pr.rotations_and_gradients_later(X, tallies)
    cons = pr.constraints_and_jacobians_later(X, extra, far=0.5)
    assert [t.n for t in tallies] == [1] * len(X)
    grads = cycle_gradients([g.item for _, _, g in many])
    jacs = constraint_jacobians([J for _, J in cons])
    for k, x in enumerate(X):
        rot, ok, g = pr.rotation_and_gradient_later(x, Tally())
        c, J = pr.constraints_and_jacobian_later(x, extra, far=0.5)
        assert (many[k][0], many[k][1]) == (rot, ok)
        assert np.array_equal(grads[k], g()) and np.array_equal(many[k][2](), g())
        assert np.array_equal(cons[k][0], c) and np.array_equal(jacs[k], J())
    # the Jacobians taken over all points at once are the per-point formulas' numbers
    for k, (c, J) in enumerate(cons):
        assert np.array_equal(jacs[k], _jacobian_one_point(pr, J))
    # the family's batched angles: the compiled kernel for K points, each as alone
    fam, tau = pr.family, np.linspace(0, 2 * np.pi, 17)
    th, dth, Jb, dJb = fam.angle_jacobian_batch(X, tau)
    rows = np.array([[1, 5, 16], [0, 3, 3], [2, 2, 9], [16, 0, 1], [4, 8, 12]])
    Jr = fam.jacobian_at_batch(X, tau, rows)
    for k, x in enumerate(X):
        single = fam.angle_jacobian(x, tau)
        assert all(np.array_equal(a, b) for a, b in zip((th[k], dth[k], Jb[k], dJb[k]), single))
        assert np.array_equal(fam.shape_angles_batch(X, tau)[k], fam.shape_angles(x, tau))
        assert np.array_equal(Jr[k], fam.jacobian_at(x, tau, rows[k]))


def _jacobian_one_point(pr, jc):
    """The constraints' Jacobian of one point, written out row by row (the formulas that
    ``constraint_jacobians`` evaluates over arrays of points)."""
    from omegaturn.design.derivatives import clearance_gradient
    _, x, tau, theta, kj, kc, cc, far = jc.args
    J = pr.family.jacobian_at(x, tau, np.concatenate([kj, kc]))  # (D, 2 (W+E), N)
    rows = []
    for r, k in enumerate(kj):
        i = int(np.abs(theta[k]).argmax())  # the extreme joint (a uniform robot)
        rows.append(-np.sign(theta[k, i]) * J[:, r, i])
    for r, k in enumerate(kc):
        if far is not None and cc[r] > far:
            rows.append(np.zeros(J.shape[0]))
        else:
            dc = clearance_gradient(theta[k][None], pr.robot)[0]
            rows.append(np.einsum("mn,dmn->md", dc[None], J[:, len(kj) + r][:, None])[0] / pr.robot.link_length_m)
    return np.array(rows)


def test_an_invalid_candidate_fails_alone_in_a_batch():
    pr = problem()
    X = points(pr, 3)
    bad = X[1].copy()
    bad[1] = np.nan  # gamma: not a number
    out = pr.rotations_and_gradients_later([X[0], bad, X[2]], [Tally(), Tally(), Tally()])
    assert isinstance(out[1], Failure) and "not a valid gait" in str(out[1])
    assert out[0][0] == pr.rotation_and_gradient_later(X[0], Tally())[0]
    assert out[2][0] == pr.rotation_and_gradient_later(X[2], Tally())[0]


def test_feasible_is_the_sign_of_the_constraints():
    pr = problem()
    X = np.concatenate([points(pr, 40, seed=3), 0.3 * points(pr, 20, seed=4)])
    gaits = pr.gaits(X)
    ok = pr.feasible(X)
    assert np.array_equal(ok, pr.constraints(gaits).min(axis=-1) >= 0)
    assert 0 < ok.sum() < len(X)  # both kinds are there: the test could fail
    # the clearance is measured only below the requirement: the same sign, with and without one
    # (11 cm: 5 of the candidates pass the joint limits and fail the clearance, 19 pass both)
    import dataclasses
    for req, n_clear in ((0.0, 0), (0.11, 5)):
        p2 = dataclasses.replace(pr, optimizer=dataclasses.replace(SMALL, min_clearance_m=req))
        C, W = p2.constraints(gaits), p2.windows
        assert np.array_equal(p2.feasible(X), C.min(axis=-1) >= 0)
        assert ((C[:, :W].min(-1) >= 0) & (C[:, W:].min(-1) < 0)).sum() == n_clear
    assert pr.feasible([]).shape == (0,)
    # the two-wave family's angles of points, without building the gaits: the gaits' numbers
    fam = pr.family
    assert np.array_equal(fam.angles_at(X, pr.tau_c), fam.angles(gaits, pr.tau_c))
    bad = X[:2].copy()
    bad[1, 1] = np.nan  # gamma: not a number
    with pytest.raises(Failure, match="not a valid gait"):
        pr.feasible(bad)


def _strip(rec):
    return {k: v for k, v in rec.items() if k != "time_s"}


@pytest.mark.skipif(not lockstep.available(problem()), reason="scipy without the reverse-communication SLSQP kernel")
def test_lockstep_screens_are_the_runs_alone():
    pr = problem()
    coarse = problem(solver=SolverSettings(n_steps=16))
    X = points(pr, 6, seed=1)
    jobs = [LocalJob(coarse, tuple(map(float, x)), s, max_iter=it, screen=True)
            for x, s, it in zip(X, (1.0, -1.0, 1.0, -1.0, 1.0, -1.0), (8, 8, 3, 30, 8, 1))]
    together = lockstep.run_lockstep(jobs)
    alone = [run_local(j) for j in jobs]
    assert [_strip(r) for r in together] == [_strip(r) for r in alone]
    msgs = {r["message"] for r in alone}
    assert "Iteration limit reached" in msgs and len(msgs) >= 2  # ended in more than one way
    # a force balance that cannot converge (one Newton iteration): every run fails the same way
    stiff = problem(solver=SolverSettings(n_steps=16, max_iter=1, tol=1e-14))
    jobs = [LocalJob(stiff, tuple(map(float, x)), 1.0, max_iter=5, screen=True) for x in X[:3]]
    together, alone = lockstep.run_lockstep(jobs), [run_local(j) for j in jobs]
    assert [_strip(r) for r in together] == [_strip(r) for r in alone]
    assert all("did not converge" in r["message"] for r in together)


def test_a_search_is_the_same_with_and_without_lockstep(monkeypatch):
    robot = Robot(n_joints=6, theta_max=75 * DEG)
    a = optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=SMALL, solver=SOLVER)
    monkeypatch.setattr(lockstep, "available", lambda problem: False)
    b = optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=SMALL, solver=SOLVER)
    assert a.objective_deg == b.objective_deg and a.gait == b.gait
    assert a.n_evaluations == b.n_evaluations
    assert a.history["screens"] == b.history["screens"]


def test_far_windows_measured_or_not_give_the_same_search(monkeypatch):
    """A far clearance window (zero gradient row) is measured only until it is known to be far:
    SLSQP reads its value only through max(-c, 0) and a zero multiplier, so every step is the same
    (compared with ``==`` on the whole record), and windows were cut short (counted)."""
    from omegaturn.design import problem as problem_module
    from omegaturn.geometry import feasibility

    robot = Robot(n_joints=8, theta_max=90 * DEG)
    capped, wc = [0, 0], feasibility.window_clearance

    def counting(theta, robot, window, above=np.inf):
        m, k = wc(theta, robot, window, above)
        capped[0] += int((m == above).sum())
        capped[1] += len(m)
        return m, k

    monkeypatch.setattr(problem_module, "window_clearance", counting)
    a = optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=SMALL, solver=SOLVER).to_dict()
    assert 0.1 * capped[1] < capped[0] < capped[1]  # many windows far, not all
    monkeypatch.setattr(problem_module, "CAP_FAR_WINDOWS", False)
    b = optimize_two_wave(robot, k_f=1.5, k_o=1.0, optimizer=SMALL, solver=SOLVER).to_dict()
    assert _untimed(a) == _untimed(b)


@pytest.mark.parametrize("far", [-0.1, 0.0, 1e-12, 0.2, 0.5])
def test_a_far_window_is_above_far_and_a_near_one_exact(monkeypatch, far):
    """Whatever ``far`` (even none above zero): the rows at or below it have their exact values
    and gradients, and a window cut short reports a value above ``far`` with a zero row."""
    from omegaturn.design import problem as problem_module

    pr = problem(n_joints=8, theta_max=90 * DEG)
    X, extra = points(pr, 6, seed=5), np.array([1.1])
    capped = [(c, J()) for c, J in pr.constraints_and_jacobians_later(X, extra, far=far)]
    monkeypatch.setattr(problem_module, "CAP_FAR_WINDOWS", False)
    exact = [(c, J()) for c, J in pr.constraints_and_jacobians_later(X, extra, far=far)]
    W = pr.windows + len(extra)  # the joint rows, then the clearance rows
    n_near = 0
    for (c, J), (c0, J0) in zip(capped, exact):
        near = c0[W:] <= far
        n_near += near.sum()
        assert np.array_equal(c[:W], c0[:W]) and np.array_equal(J[:W], J0[:W])
        assert np.array_equal(c[W:][near], c0[W:][near]) and np.array_equal(J[W:][near], J0[W:][near])
        assert np.all(c[W:][~near] > far) and not J[W:][~near].any() and not J0[W:][~near].any()
    assert n_near > 0


def _untimed(d):
    """A result's record without its times (wall clock)."""
    if isinstance(d, dict):
        return {k: _untimed(v) for k, v in d.items() if k != "time_s"}
    return [_untimed(v) for v in d] if isinstance(d, list) else d


@pytest.mark.skipif(not lockstep.available(problem()), reason="scipy without the reverse-communication SLSQP kernel")
def test_the_implicit_path_batched_and_in_lockstep_is_the_same(monkeypatch):
    """Granular RFT (the implicit gradient): its balances solved together, its gradients in chunks
    of two (so that a chunk boundary falls inside the batch), each point's numbers as alone."""
    monkeypatch.setattr(gradient, "IMPLICIT_CHUNK", 2)
    pr = problem(medium=parse_medium("granular"), solver=SolverSettings(n_steps=16))
    assert pr.gradient_path == "implicit" and lockstep.available(pr)
    X = points(pr, 3, seed=5)
    many = pr.rotations_and_gradients_later(X, [Tally() for _ in X])
    grads = gradient.implicit_gradients([g.item for _, _, g in many])
    for k, x in enumerate(X):
        rot, ok, g = pr.rotation_and_gradient_later(x, Tally())
        assert (many[k][0], many[k][1]) == (rot, ok) and np.array_equal(grads[k], g())
    jobs = [LocalJob(pr, tuple(map(float, x)), s, max_iter=3, screen=True) for x, s in zip(X, (1.0, -1.0, 1.0))]
    assert [_strip(r) for r in lockstep.run_lockstep(jobs)] == [_strip(r) for r in (run_local(j) for j in jobs)]


def test_a_changed_scipy_kernel_falls_back_to_the_runs_alone(monkeypatch):
    """The lockstep drives scipy's private SLSQP kernel; a scipy whose kernel takes other steps, or
    has another interface, is found out by the once-per-process check and the screens run alone."""
    real = lockstep._slsqp_kernel
    assert real is None or lockstep.available(problem())

    def drifted(state, fx, g, *rest):  # the same kernel seeing another gradient: another path
        return real(state, fx, 1.3 * g, *rest)

    def broken(*args):
        raise TypeError("slsqp() takes 12 positional arguments")

    try:
        for kernel in (drifted, broken):
            monkeypatch.setattr(lockstep, "_slsqp_kernel", kernel)
            lockstep._kernel_agrees.cache_clear()
            assert not lockstep.available(problem())
    finally:
        monkeypatch.undo()
        lockstep._kernel_agrees.cache_clear()
    assert lockstep.available(problem()) == (real is not None)


@pytest.mark.skipif(not lockstep.available(problem()), reason="scipy without the reverse-communication SLSQP kernel")
def test_full_runs_in_lockstep_are_the_runs_alone():
    """Full local runs (their exchanges of violated phases, fine checks and repairs) advanced
    together give the records :func:`run_local` gives each alone, bit for bit; so do runs whose
    force balance cannot converge."""
    pr = problem()
    X, ok = pr.shrink_to_feasible(points(pr, 8, seed=2), verify=True)
    X = X[ok][:5]
    jobs = [LocalJob(pr, tuple(map(float, x)), s, max_iter=it)
            for x, s, it in zip(X, (1.0, -1.0, 1.0, -1.0, 1.0), (30, 30, 2, 30, 30))]
    together, alone = lockstep.run_lockstep(jobs), [run_local(j) for j in jobs]
    assert [_strip(r) for r in together] == [_strip(r) for r in alone]
    assert any(r["extra_phases"] > 0 for r in alone)  # an exchange happened: the test could fail
    assert len({r["message"] for r in alone}) >= 2
    stiff = problem(solver=SolverSettings(n_steps=32, max_iter=1, tol=1e-14))
    jobs = [LocalJob(stiff, tuple(map(float, x)), 1.0, max_iter=5) for x in X[:2]]
    together, alone = lockstep.run_lockstep(jobs), [run_local(j) for j in jobs]
    assert [_strip(r) for r in together] == [_strip(r) for r in alone]
    assert all("did not converge" in r["message"] for r in together)


def test_a_point_is_verified_once_per_problem(monkeypatch):
    """A search asks for the fine check of the same point more than once (a screen's end before
    and in its shrinking, a run's end before its repair): computed once, handed out as a copy,
    and the memo is not part of the problem's identity (equality, cache key, a pickle's value)."""
    import pickle

    from omegaturn._jobs import canonical
    from omegaturn.design import problem as problem_module

    pr = problem()
    key, calls, gm = canonical(pr), [], problem_module.gait_margins
    monkeypatch.setattr(problem_module, "gait_margins", lambda *a, **k: calls.append(1) or gm(*a, **k))
    x = points(pr, 1)[0]
    first = pr.verify(x)
    first[1]["self_collision_clearance_m"] = -1.0  # the caller's copy
    again = pr.verify(x.copy())
    assert len(calls) == 1 and again[1]["self_collision_clearance_m"] != -1.0
    assert again == problem().verify(x) and len(calls) == 2  # a fresh problem computes the same
    assert canonical(pr) == key and pr == problem() and pickle.loads(pickle.dumps(pr)) == pr
