"""The lecture's scenarios, closed loop: priority swaps, obstacle strategies, CoM, IK.

The lecture's examples are the scenarios of :mod:`hqp.scenarios` (the same
objects ``hqp compare`` runs and the gallery draws); these tests run them as
stated (no seed) and check the lecture's claims on their traces.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

import hqp
import hqp.scenarios as scenarios
from hqp import control
from hqp import tasks as T
from hqp.scenarios.balance import inside_polygon
from hqp.scenarios.kinematic import one_dor_scene


def _central_configuration(r, rng, fraction=0.6):
    """A random configuration in the central ``fraction`` of every joint's range."""
    lo, hi = r.position_lower, r.position_upper
    return 0.5 * (lo + hi) + fraction * (rng.random(r.nq) - 0.5) * (hi - lo)


def test_the_panda_reaches_20_random_reachable_poses_with_the_limits_held_at_every_tick():
    # Targets: forward kinematics of random configurations in the central 60 % of the
    # ranges. (Nearer the limits a local controller can stall against them; IK then
    # says "unreachable", see the IK tests.)
    r = robot("panda")
    rng = np.random.default_rng(11)
    ticks = []
    for _ in range(20):
        target = r.state(_central_configuration(r, rng)).placement(r.ee_frame)
        ee = T.FrameTask(r.ee_frame, target, gain=5.0, name="ee")
        stack = T.Stack([T.JointLimit(r), ee, T.PostureTask(r, r.q0, gain=0.1)])
        ctrl = control.Controller(r, stack, dt=0.01)
        q = r.q0
        for k in range(1500):
            q = ctrl.step(q).q
            assert r.within_limits(q), f"limits violated at tick {k}"
            T_ee = r.state(q).placement(r.ee_frame)
            position_error = np.linalg.norm(T_ee.translation - target.translation)
            rotation_error = np.linalg.norm(pin.log3(target.rotation.T @ T_ee.rotation))
            if position_error < 1e-4 and rotation_error < 1e-3:
                break
        assert position_error < 1e-4 and rotation_error < 1e-3
        ticks.append(k)
    assert max(ticks) < 1000


def _planar_swap(order, **options):
    """The target's path runs through the ball: tracking and avoidance conflict.

    Returns per tick: the ball's distance to the arm (after the tick), the
    tracking error and the joint-velocity jump from the previous tick.
    """
    trace = scenarios.get("priority_swap").run(order=order, **options).trace
    return trace.series["distance"], trace.errors["tracking"], trace.series["jump"]


def _planar_behind(strategy, **options):
    """The target's path is clear, but the links pass the ball on the way."""
    trace = scenarios.get("obstacle_strategies").run(strategy=strategy, **options).trace
    return trace.series["distance"], trace.errors["tracking"]


def test_planar_obstacle_over_tracking_keeps_the_safety_distance_and_gives_up_tracking():
    d, err, _ = _planar_swap("obstacle_first")
    assert d.min() >= 0.05  # d_safe, at every tick
    assert err.max() > 0.3  # the target runs through the ball: tracking must give way


def test_planar_tracking_over_obstacle_tracks_exactly_and_lets_the_distance_fall():
    d, err, _ = _planar_swap("tracking_first")
    assert err.max() < 2e-3  # feed-forward + strict priority: the target is followed
    assert d.min() < 0.0  # ... straight through the ball


def _panda_swap(order):
    """The Panda's hand follows a line that runs through a ball; orientation is free."""
    r = robot("panda")
    trace = scenarios.get("priority_swap_panda").run(order=order).trace
    assert all(r.within_limits(q) for q in trace.q)
    return trace.min_distance, trace.errors["tracking"]


def test_panda_obstacle_over_tracking_keeps_the_safety_distance_at_every_tick():
    d, err = _panda_swap("obstacle_first")
    assert d.min() >= 0.03
    assert err.max() > 0.05


def test_panda_tracking_over_obstacle_tracks_and_runs_into_the_ball():
    d, err = _panda_swap("tracking_first")
    # First order exact; the rest is the second-order drift of the self-motion the
    # obstacle level below asks for. That level is solved exactly now (a limit is not
    # damped), and the priority guard lets a goal level drift up to its 1 mm floor
    # before it scales the levels below (hqp.control.guard): 2.5 mm here (1.6 mm
    # while limit levels were damped).
    assert err.max() < 3e-3
    assert d.min() < 0.0


def _one_dor_scene():
    """Panda, 6-D pose task (1 DOR left), a ball by the elbow: one critical point."""
    J, xd, terms = one_dor_scene()
    assert terms.J_do.shape[0] == 1
    return J, xd, terms


@pytest.mark.parametrize("formula", ["exact", "redefined", "approximate"])
def test_the_three_velocity_strategies_leave_the_end_effector_motion_untouched(formula):
    J, xd, t = _one_dor_scene()
    v = hqp.formulas.obstacle_velocity(
        formula, J, xd, J_o=t.J_o, xd_o=t.xd_o, J_do=t.J_do, xd_do=t.xd_do
    )
    np.testing.assert_allclose(J @ v, xd, atol=1e-9)  # J N = 0 in every one of them


def test_with_one_degree_of_redundancy_only_the_redefined_space_meets_the_escape_velocity():
    J, xd, t = _one_dor_scene()
    kw = {"J_o": t.J_o, "xd_o": t.xd_o, "J_do": t.J_do, "xd_do": t.xd_do}
    v_red = hqp.formulas.obstacle_velocity("redefined", J, xd, **kw)
    v_exact = hqp.formulas.obstacle_velocity("exact", J, xd, **kw)
    v_approx = hqp.formulas.obstacle_velocity("approximate", J, xd, **kw)
    # One critical point needs exactly the one DOR the pose task leaves.
    np.testing.assert_allclose(t.J_do @ v_red, t.xd_do, atol=1e-9)
    # The common approach asks for a 3-D escape velocity: 3 DOR it does not have.
    assert np.linalg.norm(t.J_o @ v_exact - t.xd_o) > 1e-3
    # The approximate one projects J_do⁺ẋ_do, computed ignoring the primary task.
    red_gap = np.linalg.norm(t.J_do @ v_red - t.xd_do)
    approx_gap = np.linalg.norm(t.J_do @ v_approx - t.xd_do)
    assert approx_gap > red_gap + 1e-3


def test_the_task_priority_transition_disturbs_tracking_near_the_obstacle_and_not_far():
    J, xd, t = _one_dor_scene()
    kw = {"J_o": t.J_o, "xd_o": t.xd_o, "J_do": t.J_do, "xd_do": t.xd_do}
    near = hqp.formulas.obstacle_velocity("transition", J, xd, lambda_=1.0, **kw)
    far = hqp.formulas.obstacle_velocity("transition", J, xd, lambda_=0.0, **kw)
    np.testing.assert_allclose(t.J_do @ near, t.xd_do, atol=1e-9)  # obstacle task first
    assert np.linalg.norm(J @ near - xd) > 1e-3  # ... at the expense of tracking
    np.testing.assert_allclose(far, hqp.pinv(t.J_do) @ t.xd_do + hqp.pinv(J) @ xd, atol=1e-12)


def test_without_avoidance_the_links_pass_too_close_to_the_ball():
    d, err = _planar_behind("none")
    assert err.max() < 2e-3
    assert d.min() < 0.05


def test_with_enough_redundancy_tracking_over_obstacle_both_tracks_and_avoids():
    # The lecture: "without changing the motion of the end-effector, the
    # reconfiguration into a collision-free configuration can be done only if the
    # manipulator has redundant DOF" — here it has two.
    d, err = _planar_behind("stacked")
    assert err.max() < 2e-3
    assert d.min() >= 0.05


@pytest.mark.parametrize("formula", hqp.formulas.OBSTACLE_FORMULAS)
def test_every_obstacle_strategy_runs_closed_loop_and_reports_finite_figures(formula):
    # The formula replaces the backend's solve (the scenario runs it on "augmented").
    d, err = _planar_behind(formula)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(err))
    if formula == "transition":
        assert d.min() > 0.05  # the obstacle task comes first whenever it is close


def test_a_priority_switch_is_blended_so_the_joint_velocity_does_not_jump():
    # Obstacle over tracking blocks the arm short of the target; half-way, tracking
    # is raised above the obstacle, and the arm heads for the target at once.
    def largest_jump_after_the_switch(blend_time, switch=150):
        run = scenarios.get("priority_switch").run(blend_time=blend_time, switch=switch)
        jumps = run.trace.series["jump"]
        window = round(blend_time / 0.01) + 5  # the blend and 5 ticks after it
        assert run.metrics["jump_after_switch_max"] == max(jumps[switch : switch + window])
        return max(jumps[switch : switch + window])

    hard = largest_jump_after_the_switch(0.0)
    blended = largest_jump_after_the_switch(0.3)
    assert hard > 4.0  # rad/s from one tick to the next
    assert blended < 0.2 * hard
    assert blended < 0.5


def test_the_humanoid_keeps_its_com_over_the_feet_while_a_hand_reaches_too_far():
    r = robot("humanoid")
    run = scenarios.get("com_tracking").run(order="com_first")
    trace = run.trace
    polygon = trace.info["polygon"]
    start_error = trace.info["start_error"]
    # inside the polygon every tick
    assert np.all(inside_polygon(polygon, trace.series["com"][:, :2], tolerance=1e-9))
    feet = np.max([trace.errors[f] for f in r.foot_frames], axis=0)
    assert feet.max() < 5e-3  # feet held at every tick (m, rad)
    final = trace.errors["hand"][-1]
    assert final < start_error - 0.1  # the hand went a good way towards the target
    assert final > 0.2  # but balance stopped it short
    assert trace.series["past_margin"][-1] > -0.01  # the CoM sits at the margin


def _skiing(stability_first: bool):
    """The lecture's skiing robot, standing: feet on the skis, a periodic inclination.

    Returns per tick (t, commanded θ, reached θ, support error past the margin,
    the feet's error) and the lean the support polygon allows (rad).
    """
    order = "stability_first" if stability_first else "tracking_first"
    trace = scenarios.get("skiing").run(order=order).trace
    s = trace.series
    rows = np.stack([trace.t, s["theta"], s["reached"], s["past_margin"], s["feet"]], axis=1)
    return rows, trace.info["limit"]


def test_the_skiing_robot_keeps_its_balance_first_and_leans_only_as_far_as_the_skis_allow():
    run, limit = _skiing(stability_first=True)
    t, theta, reached, past_margin, feet = run.T
    assert past_margin.max() < 2e-4  # CoM inside the (margin) polygon at every tick
    assert feet.max() < 5e-4  # the skis stay put (m, rad)
    early = t < 5.0  # amplitude below 0.13 rad: the inclination is tracked
    assert np.abs(reached - theta)[early].max() < 0.02  # lag of the gain-10 task only
    last_cycle = t >= 8.0  # commanded peaks of 0.21 and 0.23 rad (t = 9 s, 11 s)
    assert np.abs(theta[last_cycle]).max() > limit + 0.04
    # the lean saturates where the CoM meets the polygon's margin, atan(edge / height)
    assert np.abs(reached[last_cycle]).max() == pytest.approx(limit, abs=3e-3)
    assert 0.17 < limit < 0.2


def test_the_skiing_robot_with_tracking_over_stability_follows_the_lean_and_falls_out():
    run, limit = _skiing(stability_first=False)
    t, _, reached, past_margin, feet = run.T
    last_cycle = t >= 8.0
    assert np.abs(reached[last_cycle]).max() > limit + 0.04  # it leans as commanded
    assert past_margin.max() > 0.03  # and the CoM leaves the polygon by centimetres
    assert feet.max() < 5e-4


def test_ik_converges_and_keeps_the_limits_at_every_iterate():
    r = robot("panda")
    rng = np.random.default_rng(12)
    target = r.state(_central_configuration(r, rng)).placement(r.ee_frame)
    stack = T.Stack([T.FrameTask(r.ee_frame, target, name="ee"), T.PostureTask(r, r.q0, gain=0.1)])
    path = []
    result = control.inverse_kinematics(r, stack, r.q0, on_iterate=lambda k, q: path.append(q))
    assert result.converged and result.reason == "converged"
    assert result.limits_added
    assert result.errors["ee"] < 1e-6
    assert len(path) == result.iterations
    assert all(r.within_limits(q) for q in path)


def test_ik_reports_an_unreachable_target_as_best_effort():
    r = robot("panda")
    far = r.state(r.q0).position(r.ee_frame) + np.array([2.0, 0.0, 0.0])
    stack = T.Stack([T.FrameTask(r.ee_frame, far, mode="position", name="ee")])
    result = control.inverse_kinematics(r, stack, r.q0, max_iterations=300)
    assert result.reason == "unreachable" and not result.converged
    assert 1.0 < result.errors["ee"] < 2.0  # stretched towards it as far as it goes
    assert r.within_limits(result.q)


def test_ik_stops_at_the_iteration_limit_when_told():
    r = robot("panda")
    target = r.state(_central_configuration(r, np.random.default_rng(13))).placement(r.ee_frame)
    result = control.inverse_kinematics(
        r, T.Stack([T.FrameTask(r.ee_frame, target)]), r.q0, max_iterations=2
    )
    assert result.reason == "iteration_limit" and result.iterations == 2


def _two_arms(order):
    """dual_panda: the master's (right) hand is driven into the slave's (left) hand."""
    trace = scenarios.get("two_arms").run(order=order).trace
    return trace.min_distance, trace.errors["master"], trace.errors["slave"]


def test_self_collision_first_keeps_the_arms_apart_even_at_the_slaves_expense():
    # The lecture: "the left robot arm has to prevent collision with the right arm
    # by all means, even if it can not preserve the desired position".
    d, master, slave = _two_arms("self_collision_first")
    assert d.min() >= 0.05
    assert master.max() < 5e-3  # the master still has the redundancy to track
    assert slave.max() > 0.1  # the slave is pushed off its position


def test_self_collision_last_lets_the_arms_collide_while_both_track():
    d, master, slave = _two_arms("self_collision_last")
    assert d.min() < 0.0
    assert max(master.max(), slave.max()) < 5e-3


def test_the_slave_tracks_the_master_through_a_relative_frame_task():
    trace = scenarios.get("master_slave").run().trace
    p0, offset = trace.info["master_start"], trace.info["offset"]
    assert np.all(trace.errors["slave"] < 5e-3)  # at every tick
    assert trace.series["master"][-1][2] > p0[2] + 0.25  # the master went up 30 cm ...
    np.testing.assert_allclose(
        trace.series["relative"][-1], offset, atol=5e-3
    )  # ... and so did the slave
