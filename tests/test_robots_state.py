"""The per-tick state: input checks, lifetime, Jacobians against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import numeric_jacobian

from hqp import robots
from hqp.errors import InvalidOptionError

H = 1e-6


def tilted_humanoid_q(humanoid: robots.Robot, seed: int) -> np.ndarray:
    """Random joints and a base that is translated and rotated about every axis."""
    base = pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.3, 0.7), np.array([0.1, -0.2, 0.75]))
    return humanoid.random_configuration(seed, base=pin.SE3ToXYZQUAT(base))


def central_difference(robot: robots.Robot, q: np.ndarray, fn) -> np.ndarray:
    """d fn / d v at q, v in Pinocchio's tangent space (perturbing with integrate)."""
    return numeric_jacobian(robot, fn, q, h=H)


# ---------------------------------------------------------------- input checks
def test_a_configuration_of_the_wrong_size_is_rejected_naming_the_expected_size(panda):
    good = panda.state(panda.q0)
    with pytest.raises(robots.InvalidConfigurationError, match="panda: q has length 6, expected 7"):
        panda.state(np.zeros(6))
    with pytest.raises(robots.InvalidConfigurationError, match="must be 1-D"):
        panda.state(np.zeros((7, 1)))
    # Nothing changed: the previous state is still live and unchanged.
    np.testing.assert_array_equal(good.q, panda.q0)
    np.testing.assert_allclose(good.position("panda_hand_tcp"), [0.30687, 0.0, 0.48688], atol=1e-4)


def test_a_nan_configuration_is_rejected_with_its_index_and_changes_nothing(panda):
    good = panda.state(panda.q0)
    bad = panda.q0
    bad[3] = math.nan
    with pytest.raises(robots.InvalidConfigurationError, match=r"non-finite entry nan at index 3"):
        panda.state(bad)
    assert good.placement("panda_link4").translation[2] > 0.3
    np.testing.assert_array_equal(good.q, panda.q0)


def test_a_non_unit_base_quaternion_is_rejected(humanoid):
    q = humanoid.q0
    q[3:7] = [0.0, 0.0, 0.0, 0.9]
    with pytest.raises(
        robots.InvalidConfigurationError, match=r"q\[3:7\] has norm 0.9, expected 1"
    ):
        humanoid.state(q)


def test_the_state_configuration_is_a_read_only_copy(panda):
    q = panda.q0
    state = panda.state(q)
    q[0] = 1.0
    assert state.q[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        state.q[0] = 2.0


def test_a_state_read_after_the_next_tick_raises_instead_of_returning_other_numbers(panda):
    old = panda.state(panda.q0)
    panda.state(panda.random_configuration(1))
    with pytest.raises(robots.StaleStateError, match="stale"):
        old.placement("panda_hand_tcp")
    with pytest.raises(robots.StaleStateError):
        _ = old.com
    with pytest.raises(robots.StaleStateError):
        old.distances(robots.Sphere(0.1))


def test_a_clone_keeps_its_own_state_alive(panda):
    twin = panda.clone()
    a = panda.state(panda.q0)
    b = twin.state(panda.random_configuration(2))
    np.testing.assert_allclose(a.position("panda_hand_tcp"), [0.30687, 0.0, 0.48688], atol=1e-4)
    assert np.linalg.norm(b.position("panda_hand_tcp") - a.position("panda_hand_tcp")) > 1e-3
    assert twin.model is panda.model


def test_an_unknown_jacobian_reference_is_rejected(panda):
    with pytest.raises(InvalidOptionError, match=r"reference must be pinocchio\.LOCAL"):
        panda.state(panda.q0).jacobian("panda_hand_tcp", reference="world")


# ---------------------------------------------------------------- one pass, many readers
def test_the_state_matches_pinocchio_computed_from_scratch(humanoid):
    q = tilted_humanoid_q(humanoid, 4)
    state = humanoid.state(q)
    model = humanoid.model
    data = model.createData()
    frame = model.getFrameId("left_rubber_hand")
    for ref in (pin.LOCAL, pin.WORLD, pin.LOCAL_WORLD_ALIGNED):
        expected = pin.computeFrameJacobian(model, data, q, frame, ref)
        np.testing.assert_allclose(state.jacobian("left_rubber_hand", ref), expected, atol=1e-12)
    pin.framesForwardKinematics(model, data, q)
    np.testing.assert_allclose(
        state.placement("right_sole").homogeneous,
        data.oMf[model.getFrameId("right_sole")].homogeneous,
        atol=1e-12,
    )
    np.testing.assert_allclose(state.com, pin.centerOfMass(model, data, q), atol=1e-12)
    np.testing.assert_allclose(
        state.com_jacobian, pin.jacobianCenterOfMass(model, data, q), atol=1e-12
    )


# ---------------------------------------------------------------- Jacobians vs finite differences
def test_the_frame_jacobian_linear_rows_are_the_derivative_of_the_frame_position(panda):
    q = panda.random_configuration(8)
    J = panda.state(q).jacobian("panda_hand_tcp")
    fd = central_difference(panda, q, lambda s: s.position("panda_hand_tcp"))
    np.testing.assert_allclose(J[:3], fd, atol=1e-6)


def test_the_point_jacobian_matches_finite_differences_on_the_panda(panda):
    q = panda.random_configuration(9)
    state = panda.state(q)
    M = state.placement("panda_link5")
    local = np.array([0.03, -0.05, 0.12])
    J = state.point_jacobian("panda_link5", M.act(local))
    fd = central_difference(panda, q, lambda s: s.placement("panda_link5").act(local))
    np.testing.assert_allclose(J, fd, atol=1e-6)
    assert np.abs(J[:, 5:]).max() == 0.0  # joints 6 and 7 do not move link 5
    # Same numbers as Pinocchio's getFrameJacobian at that point (joint name also accepted).
    state = panda.state(q)  # the finite differences moved the robot on
    joint = panda.model.getJointId("panda_joint5")
    oMi = state.data.oMi[joint]
    placement = pin.SE3(np.eye(3), oMi.actInv(M.act(local)))
    expected = pin.getFrameJacobian(
        panda.model, state.data, joint, placement, pin.LOCAL_WORLD_ALIGNED
    )[:3]
    np.testing.assert_allclose(state.point_jacobian("panda_joint5", M.act(local)), expected)


def test_the_point_jacobian_matches_finite_differences_with_a_floating_base(humanoid):
    q = tilted_humanoid_q(humanoid, 10)
    state = humanoid.state(q)
    local = np.array([0.05, 0.01, -0.02])
    p = state.placement("right_wrist_pitch_link").act(local)
    J = state.point_jacobian("right_wrist_pitch_link", p)
    fd = central_difference(humanoid, q, lambda s: s.placement("right_wrist_pitch_link").act(local))
    np.testing.assert_allclose(J, fd, atol=1e-6)
    assert np.abs(J[:, :6]).max() > 0.1  # the base moves it


def test_the_com_jacobian_matches_finite_differences_including_the_base(humanoid):
    q = tilted_humanoid_q(humanoid, 12)
    J = humanoid.state(q).com_jacobian
    assert J.shape == (3, 35)
    fd = central_difference(humanoid, q, lambda s: s.com)
    np.testing.assert_allclose(J, fd, atol=1e-6)
    # A pure base translation moves the CoM rigidly: the base columns hold R_base.
    R = pin.Quaternion(q[6], *q[3:6]).toRotationMatrix()
    np.testing.assert_allclose(J[:, :3], R, atol=1e-12)


def test_the_point_jacobian_rejects_a_malformed_point(panda):
    state = panda.state(panda.q0)
    with pytest.raises(robots.InvalidGeometryError, match="point_world has length 2, expected 3"):
        state.point_jacobian("panda_link3", [0.0, 0.1])
