"""Inequality rows in the cascade: hard bounds, least violation, strict priority."""

from __future__ import annotations

import numpy as np
import pytest

import hqp

SOLVERS = [s for s in ("proxqp", "osqp", "daqp", "quadprog") if s in hqp.installed_solvers()]


@pytest.mark.parametrize("solver", SOLVERS)
def test_feasible_first_level_bounds_hold_exactly_while_the_task_below_pulls_outside(solver):
    rng = np.random.default_rng(20)
    n = 7
    bounds = hqp.Level(C=np.eye(n), lower=-0.1, upper=0.1, name="limits")
    task = hqp.Level(A=rng.standard_normal((3, n)), b=10 * rng.standard_normal(3), name="task")
    sol = hqp.solve([bounds, task], solver=solver)
    assert sol.success
    assert np.all(sol.x >= -0.1 - 1e-9) and np.all(sol.x <= 0.1 + 1e-9)
    assert sol.levels[0].violation < 1e-9
    assert sol.levels[1].status == "best_effort"


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_first_level_gets_the_least_possible_violation(solver):
    # x0 ≥ 1 and x0 ≤ −1 conflict: the least-squares violation puts x0 at 0,
    # each row violated by 1, total √2; x1 is left to the level below.
    conflict = hqp.Level(C=[[1.0, 0.0], [1.0, 0.0]], lower=[1.0, -np.inf], upper=[np.inf, -1.0])
    below = hqp.Level(A=[[1.0, 1.0]], b=[3.0])
    sol = hqp.solve([conflict, below], solver=solver)
    assert sol.success
    assert sol.x[0] == pytest.approx(0.0, abs=1e-6)
    assert sol.levels[0].violation == pytest.approx(np.sqrt(2), abs=1e-6)
    assert sol.levels[0].status == "best_effort"
    # The level below cannot move x0 (that would raise the violation above) but gets x1.
    assert sol.x[1] == pytest.approx(3.0, abs=1e-6)
    assert sol.levels[1].status == "satisfied"


@pytest.mark.parametrize("solver", SOLVERS)
def test_an_inequality_at_a_lower_level_never_beats_an_equality_above_it(solver):
    above = hqp.Level(A=[[1.0, 0.0]], b=[2.0], name="x0 = 2")
    below = hqp.Level(C=[[1.0, 0.0]], upper=[1.0], name="x0 ≤ 1")
    sol = hqp.solve([above, below], solver=solver)
    assert sol.x[0] == pytest.approx(2.0, abs=1e-7)
    assert sol.level("x0 = 2").residual < 1e-7
    assert sol.level("x0 ≤ 1").violation == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_an_inequality_above_an_equality_bounds_it(solver):
    above = hqp.Level(C=[[1.0, 0.0]], upper=[1.0])
    below = hqp.Level(A=[[1.0, 0.0]], b=[2.0])
    sol = hqp.solve([above, below], solver=solver)
    assert sol.x[0] == pytest.approx(1.0, abs=1e-7)
    assert sol.levels[1].residual == pytest.approx(1.0, abs=1e-6)


def test_all_solvers_agree_to_1e_5_on_a_mixed_hierarchy():
    rng = np.random.default_rng(21)
    n = 9
    levels = [
        hqp.Level(C=np.eye(n), lower=-0.5, upper=0.5, name="box"),
        hqp.Level(C=rng.standard_normal((3, n)), lower=0.2, name="half-spaces"),
        hqp.Level(A=rng.standard_normal((4, n)), b=rng.standard_normal(4), name="task"),
        hqp.Level(A=rng.standard_normal((4, n)), b=rng.standard_normal(4), name="posture"),
    ]
    xs = {s: hqp.solve(levels, solver=s).x for s in SOLVERS}
    ref = xs["proxqp"]
    for s, x in xs.items():
        np.testing.assert_allclose(x, ref, atol=1e-5, err_msg=s)


def test_inequality_only_levels_that_are_inactive_leave_the_minimum_norm_solution():
    # 0 satisfies the bounds: nothing to do, the minimum-norm answer is 0.
    levels = [hqp.Level(C=np.eye(3), lower=-1, upper=1)]
    sol = hqp.solve(levels)
    np.testing.assert_allclose(sol.x, 0.0, atol=1e-12)
    assert sol.levels[0].status == "satisfied"


def test_a_two_sided_row_with_equal_bounds_acts_as_an_equality():
    levels = [hqp.Level(C=[[1.0, 1.0]], lower=1.0, upper=1.0), hqp.Level(A=[[1.0, -1.0]], b=[3.0])]
    sol = hqp.solve(levels)
    np.testing.assert_allclose(sol.x, [2.0, -1.0], atol=1e-7)


@pytest.mark.parametrize("backend", [b for b in hqp.BACKENDS if b != "hqp"])
def test_projector_backends_enforce_violated_inequalities_by_an_active_set_and_say_so(backend):
    limits = hqp.Level(C=np.eye(3), lower=-0.1, upper=0.1, name="limits")
    task = hqp.Level(A=[[1.0, 1.0, 1.0]], b=[1.0], name="task")
    sol = hqp.solve([limits, task], backend)
    assert sol.levels[0].active_inequalities > 0
    assert any("active set" in note for note in sol.notes)
    if backend in ("successive", "augmented"):
        # Clamped rows sit at the highest priority: the limits hold.
        assert np.all(np.abs(sol.x) <= 0.1 + 1e-9)


def test_projector_backends_report_no_inequality_note_on_equality_only_problems():
    sol = hqp.solve([hqp.Level(A=[[1.0, 0.0]], b=[1.0])], "augmented")
    assert sol.notes == ()
    assert sol.levels[0].active_inequalities == 0


def test_a_failing_qp_solver_does_not_crash_the_loop_and_is_reported(monkeypatch):
    import hqp.backends.cascade as cascade

    monkeypatch.setattr(cascade, "solve_qp", lambda *args, **kwargs: (None, None))
    levels = [
        hqp.Level(A=[[1.0, 0.0, 0.0]], b=[1.0], name="ee"),
        hqp.Level(C=np.eye(3), lower=-0.5, upper=0.5, name="limits"),  # violated by ee
        hqp.Level(A=[[0.0, 1.0, 0.0]], b=[0.5], name="posture"),
    ]
    sol = hqp.solve(levels, kernel="python")  # the compiled kernel: tests/test_kernel.py
    assert not sol.success
    assert sol.status == "solver_failure"
    assert sol.level("limits").status == "solver_failure"
    assert sol.level("ee").status == "satisfied"  # solved in closed form before the failure
    assert np.all(np.isfinite(sol.x))
    assert any("failed" in note for note in sol.notes)


def test_when_the_requested_qp_solver_fails_a_fallback_solves_the_level_and_notes_say_which(
    monkeypatch,
):
    import hqp.qp as qp

    real_call = qp._call

    def osqp_gives_up(P, q, G, h, A, b, solver, spec):  # as at OSQP's iteration cap
        return None if solver == "osqp" else real_call(P, q, G, h, A, b, solver, spec)

    monkeypatch.setattr(qp, "_call", osqp_gives_up)
    levels = [
        hqp.Level(C=np.eye(3), lower=-0.5, upper=0.5, name="limits"),
        hqp.Level(A=[[1.0, 1.0, 0.0]], b=[2.0], name="ee"),  # needs the limits: QP path
    ]
    sol = hqp.solve(levels, solver="osqp")
    expected = hqp.solve(levels, solver="daqp")
    np.testing.assert_allclose(sol.x, expected.x, atol=1e-8)
    np.testing.assert_allclose(sol.x[:2], [0.5, 0.5], atol=1e-8)
    assert sol.level("ee").solver == "daqp"  # the first fallback
    assert sol.level("ee").status == "best_effort"
    assert any("fallback solver(s) {1: 'daqp'}" in note for note in sol.notes), sol.notes
