"""Faults in the closed loop (issue 13.3): the loop keeps running, brakes, reports, recovers.

Runtime faults (an entry whose rows raise or are not finite, a backend that
raises or returns a non-finite velocity) make a tick brake within the stack's
acceleration limits instead of raising; bad input set mid-run (a NaN target,
a NaN or degenerate obstacle) is refused where it is given and changes
nothing; a QP solver that returns garbage is caught by the KKT check and its
level solved by a fallback.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

import hqp
from hqp import control, robots
from hqp import qp as hqp_qp
from hqp import tasks as T

DT = 0.01
ACCELERATION = 4.0  # rad/s² on every Panda joint


class FlakyFrameTask(T.FrameTask):
    """A frame task that raises, or returns NaN rows, while ``mode`` says so."""

    failure: str | None = None

    def error_and_jacobian(self, state):
        e, J = super().error_and_jacobian(state)
        if self.failure == "raise":
            raise RuntimeError("sensor dropped out")
        if self.failure == "nan":
            return np.full_like(e, np.nan), J
        return e, J


def _panda_loop(**options):
    r = robot("panda")
    home = r.state(r.q0).placement(r.ee_frame)
    goal = pin.SE3(home.rotation, home.translation + np.array([0.15, -0.1, -0.1]))
    hand = FlakyFrameTask(r.ee_frame, goal, gain=5.0, name="hand")
    ball = robots.Sphere(0.05, position=home.translation + np.array([0.25, 0.2, 0.1]), name="ball")
    stack = T.Stack(
        [
            T.JointLimit(r, acceleration=ACCELERATION),
            T.ObstacleLimit([ball], d_safe=0.03, d_influence=0.15),
            hand,
            T.PostureTask(r, r.q0, gain=0.5),
        ]
    )
    return r, hand, ball, control.Controller(r, stack, dt=DT, **options)


@pytest.mark.parametrize("failure", ["raise", "nan"])
def test_a_task_failing_mid_run_makes_the_controller_brake_log_once_and_resume(failure, caplog):
    r, hand, _, ctrl = _panda_loop()
    q = r.q0
    for _ in range(20):  # moving towards the goal
        q = ctrl.step(q).q
    speed_before = np.abs(ctrl.velocity).max()
    assert speed_before > 0.05
    hand.failure = failure
    caplog.set_level(logging.WARNING, logger="hqp")
    faulty = []
    for _ in range(30):
        step = ctrl.step(q)
        q = step.q
        faulty.append(step)
    # Every faulty tick brakes by at most a_max dt per joint, never speeds up, stays finite.
    previous = None
    for step in faulty:
        assert step.fault is not None and step.solution is None
        assert np.isfinite(step.v).all() and np.isfinite(step.q).all()
        if previous is not None:
            assert np.all(np.abs(step.v) <= np.abs(previous) + 1e-12)
            assert np.abs(step.v - previous).max() <= ACCELERATION * DT + 1e-12
        previous = step.v
    assert np.abs(faulty[-1].v).max() == 0.0  # stopped well within 30 ticks
    expected = "sensor dropped out" if failure == "raise" else "non-finite"
    assert expected in faulty[0].fault
    assert "level 'hand'" in faulty[0].fault or failure == "raise"
    assert ctrl.faulty_ticks == 30
    warnings = [rec for rec in caplog.records if rec.name == "hqp"]
    assert len(warnings) == 1 and "braking" in warnings[0].getMessage()
    # Good input again: the next tick computes, says so once, and the hand converges.
    hand.failure = None
    step = ctrl.step(q)
    assert step.fault is None and step.solution is not None and ctrl.faulty_ticks == 0
    assert "recovered after 30 faulty tick(s)" in caplog.records[-1].getMessage()
    for _ in range(400):
        step = ctrl.step(step.q)
    assert step.errors["hand"] < 1e-3


def test_a_backend_returning_a_non_finite_velocity_brakes_instead_of_integrating_it(monkeypatch):
    r, _, _, ctrl = _panda_loop()
    q = r.q0
    for _ in range(10):
        q = ctrl.step(q).q
    real_solve = control.controller.solve

    def broken(levels, backend, **kwargs):
        solution = real_solve(levels, backend, **kwargs)
        return hqp.Solution(
            np.full_like(solution.x, np.nan), (), backend, None, 0.0, 1e-6, (), solution.partial
        )

    monkeypatch.setattr(control.controller, "solve", broken)
    step = ctrl.step(q)
    assert step.fault == "backend 'hqp' returned a non-finite joint velocity"
    assert np.isfinite(step.q).all()
    monkeypatch.setattr(control.controller, "solve", real_solve)
    assert ctrl.step(step.q).fault is None


def test_on_fault_raise_re_raises_the_fault_for_debugging():
    r, hand, _, ctrl = _panda_loop(on_fault="raise")
    hand.failure = "raise"
    with pytest.raises(RuntimeError, match="sensor dropped out"):
        ctrl.step(r.q0)
    hand.failure = "nan"
    with pytest.raises(hqp.InvalidLevelError, match="level 'hand'"):
        ctrl.step(r.q0)
    with pytest.raises(hqp.InvalidOptionError, match="on_fault"):
        control.Controller(r, T.Stack([T.PostureTask(r, r.q0)]), on_fault="ignore")


def test_the_stateless_step_brakes_on_a_fault_from_the_previous_velocity():
    r, hand, _, ctrl = _panda_loop()
    hand.failure = "raise"
    v_prev = np.full(r.nv, 0.5)
    result = control.step(r, ctrl.stack, r.q0, dt=DT, previous_velocity=v_prev)
    assert "sensor dropped out" in result.fault
    assert np.allclose(result.v, 0.5 - ACCELERATION * DT)


def test_bad_targets_and_obstacles_set_mid_run_are_refused_and_change_nothing():
    trajectories = []
    for inject in (False, True):
        r, hand, ball, ctrl = _panda_loop()
        q = r.q0
        qs = []
        for k in range(60):
            if inject and k == 20:
                with pytest.raises(hqp.InvalidTargetError, match="non-finite"):
                    hand.set_target(pin.SE3(np.eye(3), np.array([np.nan, 0.0, 0.5])))
                with pytest.raises(hqp.InvalidGeometryError, match="non-finite"):
                    ball.set_pose(pin.SE3(np.eye(3), np.array([0.3, np.inf, 0.5])))
                with pytest.raises(hqp.InvalidGeometryError, match="velocity"):
                    ball.set_pose(ball.pose, velocity=[np.nan, 0.0, 0.0])
                with pytest.raises(hqp.InvalidGeometryError, match="radius"):
                    robots.Sphere(0.0, position=[0.3, 0.0, 0.5])
            step = ctrl.step(q)
            assert step.fault is None
            q = step.q
            qs.append(q)
        trajectories.append(np.array(qs))
    # Equal to round-off: the kernel's QPs start from the previous call's active set.
    assert np.abs(trajectories[0] - trajectories[1]).max() < 1e-12


def test_an_obstacle_centred_on_a_link_gives_finite_rows_and_no_fault():
    # The closest points coincide (the ball's centre on the capsule's axis): the
    # normal comes from the geometry centres instead of the degenerate witnesses.
    r, _, ball, ctrl = _panda_loop()
    centre = r.state(r.q0).geometry_placement("panda_link5_0").translation
    ball.set_pose(pin.SE3(np.eye(3), centre))
    q = r.q0
    for _ in range(50):
        step = ctrl.step(q)
        assert step.fault is None and np.isfinite(step.v).all()
        q = step.q
    assert step.min_distance < 0.0  # inside, and reported as such


def test_a_qp_solver_returning_garbage_is_refused_and_a_fallback_solves_the_level(monkeypatch):
    r, _, ball, ctrl = _panda_loop(kernel="python", solver="proxqp")
    q = r.q0
    # Put the ball in the way so the obstacle level needs a QP.
    hand = r.state(q).position(r.ee_frame)
    ball.set_pose(pin.SE3(np.eye(3), hand + np.array([0.09, -0.05, -0.05])))
    reference = ctrl.step(q)
    assert "qp" in [lv.method for lv in reference.solution.levels]
    # hqp calls ProxQP through proxsuite's QP object (hqp.qp._solve_proxqp).
    real = hqp_qp._solve_proxqp
    rng = np.random.default_rng(0)

    def garbage(problem, settings):
        solution = real(problem, settings)
        solution.x = rng.standard_normal(solution.x.shape) * 10.0
        return solution

    monkeypatch.setattr(hqp_qp, "_solve_proxqp", garbage)
    _, _, ball2, ctrl2 = _panda_loop(kernel="python", solver="proxqp")
    ball2.set_pose(ball.pose)
    step = ctrl2.step(q)
    assert step.fault is None
    assert any("fallback" in note for note in step.solution.notes)
    assert np.allclose(step.v, reference.v, atol=1e-7)
