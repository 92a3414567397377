"""Bad input to tasks, stacks and the controller: a clear error, and nothing changes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

import hqp
from hqp import control, robots
from hqp import tasks as T


def test_an_unknown_frame_is_refused_at_set_up_listing_close_matches():
    r = robot("panda")
    stack = T.Stack([T.FrameTask("panda_hand_tpc", np.zeros(3), mode="position")])
    with pytest.raises(robots.UnknownFrameError, match="close matches: panda_hand_tcp"):
        control.Controller(r, stack)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.array([0.1, np.nan, 0.3]), "non-finite"),
        (np.zeros(4), r"got shape \(4,\)"),
        (np.eye(4) * 2, "not a rotation matrix"),
        ("up", "must be a pinocchio.SE3"),
    ],
)
def test_a_bad_frame_target_is_refused_and_the_old_target_kept(bad, message):
    task = T.FrameTask("ee", [1.0, 2.0, 3.0], mode="position")
    with pytest.raises(T.InvalidTargetError, match=message):
        task.set_target(bad)
    np.testing.assert_array_equal(task.target.translation, [1.0, 2.0, 3.0])


def test_a_pose_target_velocity_needs_the_six_entries_of_a_twist_and_a_bad_one_changes_nothing():
    task = T.FrameTask("ee", pin.SE3.Identity(), mode="pose")
    with pytest.raises(T.InvalidTargetError, match="velocity has length 3, expected 6"):
        task.set_target(pin.SE3.Random(), velocity=[0.0, 0.1, 0.0])
    assert task.target.isIdentity() and task.target_velocity is None


def test_a_bad_com_target_is_refused_and_the_old_target_kept():
    task = T.ComTask([0.0, 0.0, 0.7])
    with pytest.raises(T.InvalidTargetError, match="has length 2, expected 3"):
        task.set_target([0.0, 0.1])
    np.testing.assert_array_equal(task.target, [0.0, 0.0, 0.7])


def test_a_configuration_of_the_wrong_size_is_refused_by_the_controller():
    r = robot("panda")
    ctrl = control.Controller(r, T.Stack([T.PostureTask(r, r.q0)]))
    with pytest.raises(robots.InvalidConfigurationError, match="7"):
        ctrl.step(np.zeros(6))
    np.testing.assert_array_equal(ctrl.velocity, np.zeros(7))  # nothing ran


def test_a_nan_configuration_is_refused():
    r = robot("panda")
    ctrl = control.Controller(r, T.Stack([T.PostureTask(r, r.q0)]))
    q = r.q0.copy()
    q[3] = np.nan
    with pytest.raises(robots.InvalidConfigurationError):
        ctrl.step(q)


@pytest.mark.parametrize("size", [-0.1, 0.0, float("nan")])
def test_an_obstacle_with_a_non_positive_size_is_refused(size):
    with pytest.raises(robots.InvalidGeometryError):
        robots.Sphere(size, position=[0.0, 0.0, 0.0])


def test_a_stack_level_with_no_tasks_is_refused():
    r = robot("panda")
    with pytest.raises(hqp.InvalidHierarchyError, match="stack level 1 has no tasks"):
        T.Stack([T.PostureTask(r, r.q0), []])


def test_an_empty_stack_and_repeated_names_are_refused():
    r = robot("panda")
    with pytest.raises(hqp.InvalidHierarchyError, match="empty"):
        T.Stack([])
    with pytest.raises(hqp.InvalidHierarchyError, match=r"repeated: \['posture'\]"):
        T.Stack([T.PostureTask(r, r.q0), T.PostureTask(r, r.q0)])


def test_a_bad_reorder_changes_nothing():
    r = robot("panda")
    stack = T.Stack([T.JointLimit(r), T.PostureTask(r, r.q0)])
    before = stack.names(), stack.version
    with pytest.raises(hqp.InvalidHierarchyError, match="must name every task once"):
        stack.reorder([["posture"]])
    assert (stack.names(), stack.version) == before


def test_moving_a_task_swaps_or_splits_levels():
    r = robot("panda")
    a, b, c = T.PostureTask(r, r.q0, name="a"), T.JointRangeTask(r, name="b"), T.JointLimit(r)
    stack = T.Stack([[c], [a, b]])
    stack.move("b", -1)
    assert stack.names() == [["joint limits"], ["b"], ["a"]]
    stack.move("b", -1)
    assert stack.names() == [["b"], ["joint limits"], ["a"]]
    stack.move("b", -1)  # already on top: nothing changes
    assert stack.names() == [["b"], ["joint limits"], ["a"]]
    with pytest.raises(hqp.InvalidOptionError, match="no task named 'z'"):
        stack.move("z", 1)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"backend": "pseudo"}, hqp.UnknownBackendError, "unknown backend 'pseudo'"),
        ({"solver": "nope"}, hqp.UnknownSolverError, "installed solvers"),
        ({"obstacle_formula": "exact"}, hqp.InvalidOptionError, "applies to the projector"),
        (
            {"backend": "augmented", "obstacle_formula": "magic"},
            hqp.InvalidOptionError,
            "unknown obstacle formula",
        ),
        ({"d_m": -1.0}, hqp.InvalidOptionError, r"d_m \(m\) must be finite and > 0"),
    ],
)
def test_bad_controller_options_are_refused_and_the_old_ones_kept(options, error, message):
    r = robot("panda")
    ctrl = control.Controller(r, T.Stack([T.PostureTask(r, r.q0)]))
    before = ctrl.options
    with pytest.raises(error, match=message):
        ctrl.configure(**options)
    assert ctrl.options == before


@pytest.mark.parametrize(
    "kwargs", [{"d_safe": 0.3, "d_influence": 0.2}, {"d_safe": -0.01}, {"gain": 0.0}]
)
def test_bad_collision_task_parameters_are_refused(kwargs):
    with pytest.raises(hqp.InvalidOptionError):
        T.ObstacleLimit([], **kwargs)


def test_ik_refuses_a_start_outside_the_limits_naming_the_joints():
    r = robot("panda")
    q = r.q0.copy()
    q[3] = 0.5  # joint 4's range is [-3.07, -0.07]
    with pytest.raises(robots.InvalidConfigurationError, match=r"indices \[3\]"):
        control.inverse_kinematics(r, T.Stack([T.PostureTask(r, r.q0)]), q)
