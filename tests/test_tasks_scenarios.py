"""The lecture's scenarios, closed loop: priority swaps, obstacle strategies, CoM, IK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

import hqp
from hqp import control, robots
from hqp import tasks as T

XY = np.array([True, True, False])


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


def _planar_run(order, *, ball_at, x, backend="hqp", steps=300, **options):
    """The 4-link planar arm tracks a target moving down the line ``x`` past a ball.

    Returns per tick: the ball's distance to the arm, the tracking error and the
    joint-velocity jump from the previous tick.
    """
    r = robots.load("planar", n=4, link_length=0.5)
    ball = robots.Sphere(0.1, position=ball_at, name="ball")
    track = T.FrameTask("ee", [x, 0.8, 0.0], mode="position", mask=XY, gain=5.0, name="tracking")
    avoid = T.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, gain=0.5, name="obstacle")
    by_name = {"tracking": track, "obstacle": avoid}
    stack = T.Stack(
        [T.JointLimit(r), *[by_name[n] for n in order], T.PostureTask(r, r.q0, gain=0.5)]
    )
    ctrl = control.Controller(r, stack, dt=0.01, backend=backend, **options)
    q = r.q0
    for _ in range(200):  # settle on the start of the path
        q = ctrl.step(q).q
    speed = np.array([0.0, -1.6 / (steps * 0.01), 0.0])
    distances, errors, jumps = [], [], []
    v_prev = ctrl.velocity
    for k in range(steps):
        track.set_target([x, 0.8 - 1.6 * k / steps, 0.0], velocity=speed)
        step = ctrl.step(q)
        q = step.q
        distances.append(r.state(q).distances([ball])[0].distance)
        errors.append(step.errors["tracking"])
        jumps.append(np.linalg.norm(step.v - v_prev))
        v_prev = step.v
    return np.array(distances), np.array(errors), np.array(jumps)


def _planar_swap(order, **options):
    """The target's path runs through the ball: tracking and avoidance conflict."""
    return _planar_run(order, ball_at=[1.2, 0.0, 0.0], x=1.2, **options)


def _planar_behind(order, **options):
    """The target's path is clear, but the links pass the ball on the way."""
    distances, errors, _ = _planar_run(order, ball_at=[0.7, 0.1, 0.0], x=1.4, **options)
    return distances, errors


def test_planar_obstacle_over_tracking_keeps_the_safety_distance_and_gives_up_tracking():
    d, err, _ = _planar_swap(["obstacle", "tracking"])
    assert d.min() >= 0.05  # d_safe, at every tick
    assert err.max() > 0.3  # the target runs through the ball: tracking must give way


def test_planar_tracking_over_obstacle_tracks_exactly_and_lets_the_distance_fall():
    d, err, _ = _planar_swap(["tracking", "obstacle"])
    assert err.max() < 2e-3  # feed-forward + strict priority: the target is followed
    assert d.min() < 0.0  # ... straight through the ball


def _panda_swap(order, steps=250):
    """The Panda's hand follows a line that runs through a ball; orientation is free."""
    r = robot("panda")
    start = r.state(r.q0).position(r.ee_frame)
    ball_centre = start + np.array([0.0, 0.25, 0.0])
    ball = robots.Sphere(0.06, position=ball_centre, name="ball")
    track = T.FrameTask(r.ee_frame, start, mode="position", gain=5.0, name="tracking")
    avoid = T.ObstacleLimit([ball], d_safe=0.03, d_influence=0.2, gain=0.3, name="obstacle")
    by_name = {"tracking": track, "obstacle": avoid}
    stack = T.Stack(
        [T.JointLimit(r), *[by_name[n] for n in order], T.PostureTask(r, r.q0, gain=0.2)]
    )
    ctrl = control.Controller(r, stack, dt=0.01)
    q = r.q0
    velocity = np.array([0.0, 0.5 / (steps * 0.01), 0.0])
    distances, errors = [], []
    for k in range(steps):
        track.set_target(start + k / steps * np.array([0.0, 0.5, 0.0]), velocity=velocity)
        step = ctrl.step(q)
        q = step.q
        assert r.within_limits(q)
        distances.append(step.min_distance)
        errors.append(step.errors["tracking"])
    return np.array(distances), np.array(errors)


def test_panda_obstacle_over_tracking_keeps_the_safety_distance_at_every_tick():
    d, err = _panda_swap(["obstacle", "tracking"])
    assert d.min() >= 0.03
    assert err.max() > 0.05


def test_panda_tracking_over_obstacle_tracks_and_runs_into_the_ball():
    d, err = _panda_swap(["tracking", "obstacle"])
    assert err.max() < 2e-3
    assert d.min() < 0.0


def _one_dor_scene():
    """Panda, 6-D pose task (1 degree of redundancy left), a ball by the elbow.

    The ball sits along the direction the elbow moves under the self-motion,
    so the one DOR can move the elbow away from it (``J_do N ≠ 0``).
    """
    r = robot("panda")
    q = r.q0.copy()
    state = r.state(q)
    target = state.placement(r.ee_frame)
    target.translation += np.array([0.02, -0.01, 0.01])
    ee = T.FrameTask(r.ee_frame, target, gain=5.0)
    rows = ee.objective(T.Tick(state, 0.01))
    self_motion = hqp.nullspace_basis(rows.A)[:, 0]
    elbow = state.geometry_placement("panda_link4_0").translation
    J_elbow = state.point_jacobian("panda_link4", elbow)
    direction = J_elbow @ self_motion
    centre = elbow + 0.16 * direction / np.linalg.norm(direction)
    ball = robots.Sphere(0.05, position=centre, name="ball")
    # One critical point (the elbow's capsule), as in the lecture's figures.
    avoid = T.ObstacleLimit(
        [ball], d_safe=0.02, d_influence=0.3, gain=0.3, bodies=["panda_link4_0"]
    )
    terms = avoid.obstacle_terms(T.Tick(r.state(q), 0.01))
    assert terms.J_do.shape[0] == 1
    return rows.A, rows.b, terms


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
    d, err = _planar_behind(["tracking"])
    assert err.max() < 2e-3
    assert d.min() < 0.05


def test_with_enough_redundancy_tracking_over_obstacle_both_tracks_and_avoids():
    # The lecture: "without changing the motion of the end-effector, the
    # reconfiguration into a collision-free configuration can be done only if the
    # manipulator has redundant DOF" — here it has two.
    d, err = _planar_behind(["tracking", "obstacle"])
    assert err.max() < 2e-3
    assert d.min() >= 0.05


@pytest.mark.parametrize("formula", hqp.formulas.OBSTACLE_FORMULAS)
def test_every_obstacle_strategy_runs_closed_loop_and_reports_finite_figures(formula):
    d, err = _planar_behind(["tracking", "obstacle"], backend="augmented", obstacle_formula=formula)
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(err))
    if formula == "transition":
        assert d.min() > 0.05  # the obstacle task comes first whenever it is close


def test_a_priority_switch_is_blended_so_the_joint_velocity_does_not_jump():
    # Obstacle over tracking blocks the arm short of the target; half-way, tracking
    # is raised above the obstacle, and the arm heads for the target at once.
    r = robots.load("planar", n=4, link_length=0.5)

    def largest_jump_after_the_switch(blend_time, steps=300, switch=150):
        ball = robots.Sphere(0.1, position=[1.2, 0.0, 0.0], name="ball")
        track = T.FrameTask(
            "ee", [1.2, 0.8, 0.0], mode="position", mask=XY, gain=5.0, name="tracking"
        )
        avoid = T.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, name="obstacle")
        stack = T.Stack([T.JointLimit(r), avoid, track, T.PostureTask(r, r.q0)])
        ctrl = control.Controller(r, stack, dt=0.01, blend_time=blend_time)
        q = r.q0
        for _ in range(200):
            q = ctrl.step(q).q
        v_prev, jumps = ctrl.velocity, []
        for k in range(steps):
            if k == switch:
                stack.reorder([["joint limits"], ["tracking"], ["obstacle"], ["posture"]])
            track.set_target(
                [1.2, 0.8 - 1.6 * k / steps, 0.0], velocity=[0.0, -1.6 / (steps * 0.01), 0.0]
            )
            step = ctrl.step(q)
            q = step.q
            jumps.append(np.linalg.norm(step.v - v_prev))
            v_prev = step.v
        return max(jumps[switch : switch + 60])

    hard = largest_jump_after_the_switch(0.0)
    blended = largest_jump_after_the_switch(0.3)
    assert hard > 4.0  # rad/s from one tick to the next
    assert blended < 0.5 * hard
    assert blended < 2.0


def test_the_humanoid_keeps_its_com_over_the_feet_while_a_hand_reaches_too_far():
    r = robot("humanoid")
    state = r.state(r.q0)
    feet = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.03, gain=10.0)
    polygon = support.vertices.copy()
    hand = r.hand_frames[0]
    reach = state.position(hand) + np.array([0.9, 0.0, -0.2])  # far outside balance
    hand_task = T.FrameTask(hand, reach, mode="position", gain=2.0, name="hand")
    stack = T.Stack([T.JointLimit(r), feet, support, hand_task, T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=0.01)
    q = r.q0
    start_error = np.linalg.norm(state.position(hand) - reach)
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, polygon)
    for _ in range(300):
        step = ctrl.step(q)
        q = step.q
        com = r.state(q).com
        assert np.all(normals @ com[:2] <= offsets + 1e-9)  # inside the polygon every tick
        assert max(step.errors[f] for f in r.foot_frames) < 5e-3  # feet held (m, rad)
    final = step.errors["hand"]
    assert final < start_error - 0.1  # the hand went a good way towards the target
    assert final > 0.2  # but balance stopped it short
    assert (-support.slack(r.state(q))).max() > -0.01  # the CoM sits at the margin


def _skiing(stability_first: bool, *, period=4.0, duration=12.0):
    """The lecture's skiing robot, standing: feet on the skis, a periodic inclination.

    The inclination is the angle of the feet-to-CoM line in the y-z plane; its target
    ``θ(t) = A(t) sin(2πt / period)`` grows in amplitude from 0.04 to 0.25 rad, past
    what the support polygon allows. Stack: limits / skis / stability (support
    polygon) / inclination (CoM ground projection) / posture, or with the two middle
    tasks swapped. Returns per tick: t, commanded θ, reached θ, support error
    (signed distance past the margin, m) and the feet's error.
    """
    r = robot("humanoid")
    state = r.state(r.q0)
    skis = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.02, gain=10.0)
    feet_mid = np.mean([state.position(f) for f in r.foot_frames], axis=0)
    c0 = state.com.copy()
    height = c0[2] - feet_mid[2]
    inclination = T.ComTask(c0, axes="xy", gain=10.0, name="inclination")
    middle = [support, inclination] if stability_first else [inclination, support]
    stack = T.Stack([T.JointLimit(r), skis, *middle, T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=0.01)
    q, rows = r.q0, []
    for k in range(round(duration / ctrl.dt)):
        t = k * ctrl.dt
        amplitude = 0.04 + 0.21 * t / duration
        theta = amplitude * np.sin(2 * np.pi * t / period)
        inclination.set_target(c0 + np.array([0.0, height * np.tan(theta), 0.0]))
        step = ctrl.step(q)
        q = step.q
        s = r.state(q)
        reached = np.arctan2(s.com[1] - feet_mid[1], s.com[2] - feet_mid[2])
        feet = max(step.errors[f] for f in r.foot_frames)
        rows.append((t, theta, reached, (-support.slack(s)).max(), feet))
    edge = support.vertices[:, 1].max() - support.margin
    return np.array(rows), np.arctan2(edge, height)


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


def _two_arms(order, steps=300):
    """dual_panda: the master's (right) hand is driven into the slave's (left) hand."""
    r = robot("dual_panda", spacing=1.0)
    state = r.state(r.q0)
    master, slave = "right_panda_hand_tcp", "left_panda_hand_tcp"
    p_master, p_slave = state.position(master), state.position(slave)
    by_name = {
        "master": T.FrameTask(master, p_master, mode="position", gain=5.0, name="master"),
        "slave": T.FrameTask(slave, p_slave, mode="position", gain=5.0, name="slave"),
        "self collision": T.SelfCollisionLimit(d_safe=0.05, d_influence=0.2, gain=0.5),
    }
    stack = T.Stack(
        [T.JointLimit(r), *[by_name[n] for n in order], T.PostureTask(r, r.q0, gain=0.5)]
    )
    ctrl = control.Controller(r, stack, dt=0.01)
    q = r.q0
    velocity = np.array([0.0, 0.45 / (steps * 0.01), 0.0])
    distances, master_errors, slave_errors = [], [], []
    for k in range(steps):
        by_name["master"].set_target(p_master + velocity * 0.01 * k, velocity=velocity)
        step = ctrl.step(q)
        q = step.q
        distances.append(step.min_distance)
        master_errors.append(step.errors["master"])
        slave_errors.append(step.errors["slave"])
    return np.array(distances), np.array(master_errors), np.array(slave_errors)


def test_self_collision_first_keeps_the_arms_apart_even_at_the_slaves_expense():
    # The lecture: "the left robot arm has to prevent collision with the right arm
    # by all means, even if it can not preserve the desired position".
    d, master, slave = _two_arms(["self collision", "master", "slave"])
    assert d.min() >= 0.05
    assert master.max() < 5e-3  # the master still has the redundancy to track
    assert slave.max() > 0.1  # the slave is pushed off its position


def test_self_collision_last_lets_the_arms_collide_while_both_track():
    d, master, slave = _two_arms(["master", "slave", "self collision"])
    assert d.min() < 0.0
    assert max(master.max(), slave.max()) < 5e-3


def test_the_slave_tracks_the_master_through_a_relative_frame_task():
    r = robot("dual_panda", spacing=1.0)
    state = r.state(r.q0)
    master, slave = "right_panda_hand_tcp", "left_panda_hand_tcp"
    p0 = state.position(master)
    offset = state.placement(master).actInv(state.placement(slave))  # master_T_slave
    master_task = T.FrameTask(master, p0, mode="position", gain=5.0, name="master")
    slave_task = T.RelativeFrameTask(slave, master, offset, gain=5.0, name="slave")
    stack = T.Stack(
        [
            T.JointLimit(r),
            T.SelfCollisionLimit(),
            master_task,
            slave_task,
            T.PostureTask(r, r.q0, gain=0.5),
        ]
    )
    ctrl = control.Controller(r, stack, dt=0.01)
    q = r.q0
    velocity = np.array([0.0, 0.0, 0.15])
    for k in range(200):
        master_task.set_target(p0 + velocity * 0.01 * k, velocity=velocity)
        step = ctrl.step(q)
        q = step.q
        assert step.errors["slave"] < 5e-3
    final = r.state(q)
    assert final.position(master)[2] > p0[2] + 0.25  # the master went up 30 cm ...
    rel = final.placement(master).actInv(final.placement(slave))
    np.testing.assert_allclose(
        rel.translation, offset.translation, atol=5e-3
    )  # ... and so did the slave
