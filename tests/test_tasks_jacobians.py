"""Every task's Jacobian and every limit's rows against finite differences.

Tasks: ``J = −∂e/∂q`` (the error is desired minus actual). Limits: their rows
``C`` are the derivative of the quantity they bound (a joint position, the
CoM's edge slack, a distance). Robots: planar, Panda, the G1 humanoid (a
floating base) and the Kinova Jaco (three continuous joints).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import interior_configuration, numeric_jacobian, robot

from hqp import robots
from hqp import tasks as T

ROBOTS = ["planar", "panda", "humanoid", "kinova"]


def _target(r, rng):
    """A reachable target pose: forward kinematics of another random configuration."""
    q = interior_configuration(r, rng)
    return r.state(q).placement(r.ee_frame)


def _tasks(r, rng):
    """One instance of every error-driven task, for robot ``r``."""
    com0 = r.state(r.q0).com.copy()  # read now: the next robot.state() makes the state stale
    out = [
        T.FrameTask(r.ee_frame, _target(r, rng), mode="position"),
        T.FrameTask(r.ee_frame, _target(r, rng), mode="orientation"),
        T.FrameTask(r.ee_frame, _target(r, rng), mode="pose"),
        T.FrameTask(
            r.ee_frame, _target(r, rng), mode="pose", mask=np.array([1, 0, 1, 0, 1, 1], bool)
        ),
        T.ComTask(com0 + 0.05, axes="xyz"),
        T.ComTask(com0, axes="xy", name="com xy"),
        T.PostureTask(r, r.q0),
    ]
    other = r.frames[len(r.frames) // 2]
    out.append(T.RelativeFrameTask(r.ee_frame, other, pin.SE3.Random(), name="relative pose"))
    out.append(
        T.RelativeFrameTask(r.ee_frame, other, np.zeros(3), mode="position", name="relative pos")
    )
    return out


def _rows(limit, r, q):
    return limit.constraint(T.Tick(r.state(q), 0.01)).C


@pytest.mark.parametrize("name", ROBOTS)
def test_every_task_jacobian_is_minus_the_derivative_of_its_error(name):
    r = robot(name)
    rng = np.random.default_rng(100)
    for task in _tasks(r, rng):
        for _ in range(3):
            q = interior_configuration(r, rng)
            J = task.jacobian(r.state(q))
            J_fd = numeric_jacobian(r, task.error, q)
            np.testing.assert_allclose(J, -J_fd, atol=1e-6, err_msg=f"{name}: {task.name}")
            e, J2 = task.error_and_jacobian(r.state(q))
            np.testing.assert_array_equal(J2, J)
            np.testing.assert_array_equal(e, task.error(r.state(q)))


@pytest.mark.parametrize("name", ROBOTS)
def test_every_task_objective_is_the_lectures_closed_loop_rows(name):
    r = robot(name)
    rng = np.random.default_rng(105)
    q = interior_configuration(r, rng)
    for task in _tasks(r, rng):
        task.gain = 3.0
        obj = task.objective(T.Tick(r.state(q), 0.01))
        np.testing.assert_array_equal(obj.A, task.jacobian(r.state(q)))
        np.testing.assert_allclose(obj.b, 3.0 * task.error(r.state(q)), rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_limit_rows_select_every_joint_velocity_and_support_rows_are_minus_the_slack_rate(
    name,
):
    r = robot(name)
    rng = np.random.default_rng(106)
    q = interior_configuration(r, rng)
    limit = T.JointLimit(r)
    C = _rows(limit, r, q)
    # one row per joint velocity, continuous joints included; a floating base is free
    assert C.shape == (r.nv - (6 if r.floating_base else 0), r.nv)
    np.testing.assert_array_equal(C.sum(axis=1), 1.0)
    com0 = r.state(r.q0).com.copy()
    square = np.array([[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]])
    support = T.SupportPolygonLimit(square + com0[:2])
    C = _rows(support, r, q)
    C_fd = numeric_jacobian(r, support.slack, q)
    np.testing.assert_allclose(C, -C_fd, atol=1e-6)


def test_a_support_slack_is_computed_once_per_state_and_margin_and_read_only():
    r = robot("humanoid")
    state = r.state(r.q0)
    com = state.com[:2]
    square = np.array([[-0.3, -0.2], [0.3, -0.2], [0.3, 0.2], [-0.3, 0.2]]) + com
    support = T.SupportPolygonLimit(square)
    slack = support.slack(state)
    assert support.slack(state) is slack  # the rows and the report share it
    assert not slack.flags.writeable
    np.testing.assert_allclose(slack, support.offsets - support.margin - support.normals @ com)
    support.margin = 0.25  # a changed margin is a new slack, in the same state
    assert support.slack(state) is not slack
    np.testing.assert_allclose(support.slack(state), support.offsets - 0.25 - support.normals @ com)
    assert support.violation(state) == pytest.approx(0.05)  # 0.25 m of margin, 0.2 m to an edge
    rows = support.constraint(T.Tick(state, 0.01))
    np.testing.assert_array_equal(rows.upper, support.gain * support.slack(state))


@pytest.mark.parametrize("name", ["panda", "humanoid"])
def test_obstacle_rows_match_finite_differences_of_the_distances(name):
    r = robot(name)
    rng = np.random.default_rng(101)
    checked = 0
    for _ in range(6):
        q = interior_configuration(r, rng)
        state = r.state(q)
        # Put spheres 5-15 cm from bodies of this configuration.
        spheres = []
        for body in r.geometry_names[:: max(1, len(r.geometry_names) // 3)][:3]:
            centre = state.geometry_placement(body).translation + rng.normal(size=3) * 0.02
            above = centre + np.array([0.0, 0.0, 0.18])
            spheres.append(robots.Sphere(0.05, position=above, name=body))
        task = T.ObstacleLimit(spheres, d_safe=0.02, d_influence=0.6)
        e = task.distances(r.state(q))
        if e.size == 0:
            continue
        J = _rows(task, r, q)
        J_fd = numeric_jacobian(r, task.distances, q)
        assert J_fd.shape == J.shape  # the same pairs at the perturbed configurations
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        checked += 1
    assert checked >= 3


def test_a_collision_limits_report_after_its_rows_is_what_it_measures_alone():
    # The report of a tick reads the smallest distance its constraint() found on
    # that state; another state, or a change of d_influence, measures again.
    r = robot("panda")
    state = r.state(r.q0)
    ball = robots.Sphere(0.05, position=state.geometry_placement("panda_link5_0").translation)
    limit = T.ObstacleLimit([ball], d_safe=0.03, d_influence=0.3)
    alone = limit.measure(state)
    limit.constraint(T.Tick(state, 0.01, None))
    assert limit.measure(state) == alone and alone.min_distance < 0.0 < alone.error
    limit.set_distances(d_safe=0.03, d_influence=0.31)
    assert limit.measure(state) == alone  # the same closest pair, measured again
    q = r.integrate(r.q0, np.full(7, 0.3))
    moved = r.state(q)
    assert limit.measure(moved) == T.ObstacleLimit([ball], d_safe=0.03, d_influence=0.31).measure(
        moved
    )


def test_self_collision_rows_match_finite_differences_on_the_dual_panda():
    r = robot("dual_panda", spacing=0.6)
    rng = np.random.default_rng(102)
    task = T.SelfCollisionLimit(d_safe=0.02, d_influence=0.4)
    checked = 0
    for _ in range(8):
        q = interior_configuration(r, rng)
        if task.distances(r.state(q)).size == 0:
            continue
        J_fd = numeric_jacobian(r, task.distances, q)
        J = _rows(task, r, q)
        if J_fd.shape != J.shape:
            continue  # a pair crossed d_influence within the 1e-6 step; vanishingly rare
        np.testing.assert_allclose(J, J_fd, atol=1e-5)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_range_gradient_is_the_gradient_of_its_index(name):
    r = robot(name)
    task = T.JointRangeTask(r)
    q = interior_configuration(r, np.random.default_rng(103))
    g_fd = numeric_jacobian(r, lambda s: np.array([task.index(s)]), q)[0]
    np.testing.assert_allclose(task.gradient(r.state(q)), g_fd, atol=1e-8)


def test_joint_range_index_is_zero_exactly_in_the_middle_of_the_range():
    r = robot("panda")
    task = T.JointRangeTask(r)
    mid = 0.5 * (r.position_lower + r.position_upper)
    assert task.index(r.state(mid)) == 0.0
    np.testing.assert_array_equal(task.gradient(r.state(mid)), 0.0)


def test_manipulability_of_a_two_link_arm_is_l1_l2_sin_q2_with_its_gradient():
    r = robots.load("planar", n=2, link_length=0.5)
    task = T.ManipulabilityTask(r, "ee", axes=(0, 1))
    for q2 in (0.3, 0.9, 2.0):
        state = r.state(np.array([0.4, q2]))
        assert task.index(state) == pytest.approx(0.25 * abs(np.sin(q2)), rel=1e-12)
        np.testing.assert_allclose(
            task.gradient(state), [0.0, 0.25 * np.cos(q2) * np.sign(np.sin(q2))], atol=1e-8
        )


def test_manipulability_gradient_on_the_panda_matches_a_coarser_difference():
    r = robot("panda")
    task = T.ManipulabilityTask(r, r.ee_frame)
    q = interior_configuration(r, np.random.default_rng(104))
    g = task.gradient(r.state(q))
    g_fd = numeric_jacobian(r, lambda s: np.array([task.index(s)]), q, h=1e-4)[0]
    np.testing.assert_allclose(g, g_fd, atol=1e-6)
    assert np.linalg.norm(g) > 1e-3


@pytest.mark.parametrize("name", ["panda", "ur5", "solo12", "g1", "kinova"])
def test_the_posture_rows_are_pinocchios_difference_and_its_derivative_to_the_last_bit(name):
    # Joints of one coordinate (fixed or floating base) take the plain difference
    # and a constant selection, with no Pinocchio call a tick; continuous joints
    # (kinova) keep Pinocchio's Lie-group difference. Either way the rows are
    # pinocchio.difference and -dDifference on the joints, exactly.
    r = robot(name)
    rng = np.random.default_rng(21)
    task = T.PostureTask(r, interior_configuration(r, rng), gain=2.0)
    assert (task._vector_rows is None) == (name == "kinova")
    dofs = r.joint_velocity_indices
    for _ in range(5):
        q = r.random_configuration(rng)
        e, J = task.error_and_jacobian(r.state(q))
        np.testing.assert_array_equal(e, pin.difference(r.model, q, task.target)[dofs])
        np.testing.assert_array_equal(J, -pin.dDifference(r.model, q, task.target, pin.ARG0)[dofs])
        obj = task.objective(T.Tick(r.state(q), 0.01, None))
        np.testing.assert_array_equal(obj.b, 2.0 * e)
