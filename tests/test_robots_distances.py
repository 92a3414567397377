"""Obstacles and distance queries: against coal, analytic cases and finite differences."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from hqp import robots

H = 1e-6


def distance_of(pair: robots.DistancePair, self_pairs: bool, obstacles=()):
    """A function state -> distance of the same (body, other) pair."""

    cut = pair.distance + 0.05  # the pre-filter keeps the pair under small perturbations

    def fn(state: robots.RobotState) -> float:
        if self_pairs:
            found = state.self_distances(max_distance=cut)
        else:
            found = state.distances(obstacles, max_distance=cut)
        return next(p.distance for p in found if (p.body, p.other) == (pair.body, pair.other))

    return fn


def central_difference(robot: robots.Robot, q: np.ndarray, fn) -> np.ndarray:
    out = np.zeros(robot.nv)
    for k in range(robot.nv):
        e = np.zeros(robot.nv)
        e[k] = H
        out[k] = fn(robot.state(robot.integrate(q, e))) - fn(robot.state(robot.integrate(q, -e)))
        out[k] /= 2 * H
    return out


def arms_close_together(dual: robots.Robot) -> np.ndarray:
    """Both Pandas reaching forward (asymmetrically, so no capsules are parallel)."""
    q = dual.q0
    q[[0, 1, 3]] += [0.3, 0.45, 0.1]
    q[[7, 8, 10]] += [0.25, 0.5, -0.05]
    return q


def obstacles_near(point: np.ndarray) -> list[robots.Obstacle]:
    point = np.asarray(point, dtype=float)
    pose = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.4, 0.2), point + np.array([0.0, -0.15, 0.12]))
    return [
        robots.Sphere(0.04, position=point + np.array([0.13, 0.04, 0.02]), name="ball"),
        robots.Box([0.08, 0.12, 0.1], pose=pose, name="crate"),
        robots.Capsule(
            0.03, 0.2, pose=pin.SE3(pose.rotation.T, point + np.array([0.0, 0.17, -0.1]))
        ),
    ]


# ---------------------------------------------------------------- obstacles reject bad input
@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: robots.Sphere(0.0), "sphere radius must be finite and > 0, got 0.0"),
        (lambda: robots.Sphere(-0.1), "sphere radius must be .* got -0.1"),
        (lambda: robots.Sphere(math.nan), "sphere radius must be .* got nan"),
        (lambda: robots.Box([0.1, 0.0, 0.2]), "box size along y must be .* got 0.0"),
        (lambda: robots.Box([0.1, 0.2]), "box size has length 2, expected 3"),
        (lambda: robots.Capsule(0.1, -0.3), "capsule length must be .* got -0.3"),
        (lambda: robots.Capsule(0.0, 0.3), "capsule radius must be .* got 0.0"),
        (lambda: robots.Sphere(0.1, position=[0.0, math.nan, 0.0]), "position has a non-finite"),
        (lambda: robots.Box([1, 1, 1], pose=np.eye(3)), "pose has 3 rows, expected 4"),
        (lambda: robots.Box([1, 1, 1], pose=np.eye(4), position=[0, 0, 0]), "not both"),
    ],
)
def test_obstacles_reject_bad_sizes_and_poses_with_a_clear_message(make, message):
    with pytest.raises(robots.InvalidGeometryError, match=message) as info:
        make()
    assert isinstance(info.value, ValueError)


def test_moving_an_obstacle_to_a_bad_pose_raises_and_keeps_the_old_pose():
    ball = robots.Sphere(0.1, position=[0.5, 0.0, 0.3], name="ball")
    with pytest.raises(
        robots.InvalidGeometryError, match=r"sphere 'ball': position has a non-finite"
    ):
        ball.position = [0.4, math.nan, 0.3]
    with pytest.raises(robots.InvalidGeometryError, match="position has length 2, expected 3"):
        ball.position = [0.4, 0.3]
    skewed = np.eye(4)
    skewed[0, 1] = 0.3
    with pytest.raises(robots.InvalidGeometryError, match="not a proper rotation matrix"):
        ball.set_pose(skewed)
    mirrored = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(robots.InvalidGeometryError, match="det = -1"):
        ball.pose = mirrored
    np.testing.assert_array_equal(ball.position, [0.5, 0.0, 0.3])
    np.testing.assert_array_equal(ball.rotation, np.eye(3))


def test_obstacle_poses_accept_se3_and_homogeneous_matrices():
    box = robots.Box([0.2, 0.2, 0.2], name="crate")
    assert box.bounding_radius == pytest.approx(math.sqrt(3) * 0.1)
    M = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([1.0, 2.0, 3.0]))
    box.set_pose(M)
    np.testing.assert_allclose(box.pose.homogeneous, M.homogeneous)
    box.pose = np.eye(4)
    np.testing.assert_array_equal(box.position, [0.0, 0.0, 0.0])
    box.position = [0.0, 0.0, 1.0]
    np.testing.assert_array_equal(box.pose.translation, [0.0, 0.0, 1.0])
    assert robots.Capsule(0.1, 0.4).bounding_radius == pytest.approx(0.3)
    a, b = robots.Sphere(0.1), robots.Sphere(0.1)
    assert a.name != b.name and a.name.startswith("sphere_")


# ---------------------------------------------------------------- distances: exact values
def test_obstacle_distances_equal_coal_called_directly_at_random_configurations(panda):
    rng = np.random.default_rng(20)
    checked = 0
    for _ in range(5):
        q = panda.random_configuration(rng)
        state = panda.state(q)
        obstacles = obstacles_near(state.position("panda_link6"))
        pairs = state.distances(obstacles)
        assert len(pairs) == 13 * 3
        assert [p.distance for p in pairs] == sorted(p.distance for p in pairs)
        by_name = {o.name: o for o in obstacles}
        for p in pairs:
            geom = panda.collision_model.geometryObjects[panda.geometry_id(p.body)]
            M = state.geometry_placement(p.body)
            ob = by_name[p.other]
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            d = coal.distance(
                geom.geometry,
                coal.Transform3s(M.rotation, M.translation),
                ob.shape,
                coal.Transform3s(ob.rotation, ob.position),
                req,
                res,
            )
            assert p.distance == pytest.approx(d, abs=1e-12)
            np.testing.assert_allclose(p.point, res.getNearestPoint1(), atol=1e-12)
            np.testing.assert_allclose(p.other_point, res.getNearestPoint2(), atol=1e-12)
            assert np.linalg.norm(p.normal) == pytest.approx(1.0)
            if p.distance > 1e-6:
                np.testing.assert_allclose(
                    p.normal, (p.point - p.other_point) / p.distance, atol=1e-9
                )
            checked += 1
    assert checked == 5 * 39


def test_the_planar_arm_distance_and_jacobian_match_the_hand_computation():
    arm = robots.load("planar", n=4, link_length=0.5, link_radius=0.05)
    ball = robots.Sphere(0.1, position=[0.25, 0.3, 0.0], name="ball")
    state = arm.state(np.zeros(4))
    link1 = state.distances([ball], bodies=["link1_0"])[0]
    assert link1.distance == pytest.approx(0.3 - 0.05 - 0.1)
    np.testing.assert_allclose(link1.normal, [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(link1.point, [0.25, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(link1.other_point, [0.25, 0.2, 0.0], atol=1e-12)
    # J_d = n^T J_o: rotating joint 1 moves the point (0.25, 0.05) with velocity (-0.05, 0.25).
    np.testing.assert_allclose(link1.jacobian, [-0.25, 0.0, 0.0, 0.0], atol=1e-12)
    J_o = state.point_jacobian(link1.body_frame, link1.point)
    np.testing.assert_allclose(link1.jacobian, link1.normal @ J_o, atol=1e-15)


def test_a_penetrating_obstacle_gives_a_negative_distance(panda):
    state = panda.state(panda.q0)
    centre = state.geometry_placement("panda_link3_0").translation
    ball = robots.Sphere(0.05, position=centre, name="inside")
    pair = state.distances(ball, bodies="panda_link3_0")[0]
    assert pair.distance == pytest.approx(-(0.09 + 0.05), abs=1e-9)
    assert np.linalg.norm(pair.normal) == pytest.approx(1.0)


def test_max_distance_keeps_exactly_the_pairs_within_it(panda):
    rng = np.random.default_rng(5)
    for _ in range(5):
        state = panda.state(panda.random_configuration(rng))
        obstacles = obstacles_near(state.position("panda_hand_tcp"))
        obstacles.append(robots.Sphere(0.1, position=[5.0, 5.0, 5.0], name="far"))
        everything = state.distances(obstacles)
        for cut in (0.0, 0.05, 0.2, 0.5):
            near = state.distances(obstacles, max_distance=cut)
            assert [(p.body, p.other, p.distance) for p in near] == [
                (p.body, p.other, p.distance) for p in everything if p.distance <= cut
            ]
        assert state.distances(obstacles[-1], max_distance=1.0) == []
        assert len(state.distances(obstacles[-1])) == 13


def test_self_distance_max_distance_keeps_exactly_the_pairs_within_it(dual):
    state = dual.state(arms_close_together(dual))
    everything = state.self_distances()
    assert len(everything) == len(dual.self_collision_pairs)
    near = state.self_distances(max_distance=0.15)
    assert 0 < len(near) < len(everything)
    assert [(p.body, p.other) for p in near] == [
        (p.body, p.other) for p in everything if p.distance <= 0.15
    ]


def test_distances_follow_an_obstacle_moved_after_the_state_was_computed(panda):
    state = panda.state(panda.q0)
    tcp = state.position("panda_hand_tcp")
    ball = robots.Sphere(0.02, position=tcp + np.array([0.1, 0.2, -0.5]), name="ball")
    before = state.distances(ball, bodies=["panda_hand_0"])[0]
    ball.position = ball.position + 0.1 * before.normal  # towards the hand
    after = state.distances(ball, bodies=["panda_hand_0"])[0]
    assert after.distance == pytest.approx(before.distance - 0.1, abs=1e-12)
    np.testing.assert_allclose(after.point, before.point, atol=1e-12)


def test_distance_queries_reject_bad_arguments(panda):
    state = panda.state(panda.q0)
    with pytest.raises(robots.InvalidGeometryError, match=r"obstacles\[1\] is a list"):
        state.distances([robots.Sphere(0.1), [0.0, 0.0, 0.0]])
    with pytest.raises(robots.InvalidGeometryError, match="max_distance is NaN"):
        state.distances(robots.Sphere(0.1), max_distance=math.nan)
    with pytest.raises(robots.UnknownFrameError, match="close matches: panda_link3_0"):
        state.distances(robots.Sphere(0.1), bodies=["panda_link3"])


# ---------------------------------------------------------------- Jacobian rows vs FD
def test_the_obstacle_distance_jacobian_matches_finite_differences_on_the_panda(panda):
    rng = np.random.default_rng(30)
    checked = 0
    for _ in range(3):
        q = panda.random_configuration(rng)
        state = panda.state(q)
        obstacles = obstacles_near(state.position("panda_link6"))
        apart = [p for p in state.distances(obstacles) if p.distance > 1e-3][:6]
        assert len(apart) == 6
        for pair in apart:  # apart: the closest points move smoothly
            fd = central_difference(panda, q, distance_of(pair, False, obstacles))
            np.testing.assert_allclose(pair.jacobian, fd, atol=1e-6)
            checked += 1
    assert checked == 18


def test_the_obstacle_distance_jacobian_matches_finite_differences_with_a_floating_base(
    humanoid,
):
    base = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.4), np.array([0.2, 0.1, 0.8]))
    q = humanoid.random_configuration(3, base=pin.SE3ToXYZQUAT(base))
    state = humanoid.state(q)
    obstacles = obstacles_near(state.position("left_rubber_hand"))
    pairs = state.distances(obstacles, max_distance=0.3)[:4]
    assert len(pairs) == 4
    for pair in pairs:
        assert pair.distance > 1e-3
        fd = central_difference(humanoid, q, distance_of(pair, False, obstacles))
        np.testing.assert_allclose(pair.jacobian, fd, atol=1e-6)
        assert np.abs(pair.jacobian[:6]).max() > 0.1  # the base moves the body


def test_the_self_distance_jacobian_matches_finite_differences_on_the_dual_panda(dual):
    q = arms_close_together(dual)
    state = dual.state(q)
    cross = [
        p
        for p in state.self_distances()
        if p.body.startswith("left_") and p.other.startswith("right_")
    ]
    assert 0.01 < cross[0].distance < 0.2
    for pair in cross[:5]:
        assert pair.distance > 1e-3
        fd = central_difference(dual, q, distance_of(pair, True))
        np.testing.assert_allclose(pair.jacobian, fd, atol=1e-6)
        # Both arms can change a left-right distance.
        assert np.abs(pair.jacobian[:7]).max() > 1e-3 and np.abs(pair.jacobian[7:]).max() > 1e-3
        assert pair.other_frame is not None and pair.other_frame.startswith("right_")


def test_the_self_distance_jacobian_matches_finite_differences_on_the_humanoid(humanoid):
    base = pin.SE3(pin.rpy.rpyToMatrix(-0.3, 0.1, 0.2), np.array([0.0, 0.0, 0.7]))
    q = humanoid.random_configuration(17, base=pin.SE3ToXYZQUAT(base))
    state = humanoid.state(q)
    pairs = [p for p in state.self_distances(max_distance=0.2) if p.distance > 1e-3][:4]
    assert len(pairs) == 4
    for pair in pairs:
        fd = central_difference(humanoid, q, distance_of(pair, True))
        np.testing.assert_allclose(pair.jacobian, fd, atol=1e-6)
        # A rigid motion of the whole robot does not change a self distance.
        np.testing.assert_allclose(pair.jacobian[:6], 0.0, atol=1e-9)


def test_distance_results_are_frozen_and_read_only(panda):
    pair = panda.state(panda.q0).distances(robots.Sphere(0.1, position=[0.5, 0.0, 0.5]))[0]
    with pytest.raises(AttributeError):
        pair.distance = 0.0
    with pytest.raises(ValueError, match="read-only"):
        pair.jacobian[0] = 1.0
    assert pair.jacobian.shape == (7,) and pair.other_frame is None
    assert pair.body_frame in panda.frames


def test_capsules_whose_axes_cross_get_a_unit_normal_and_a_finite_row_not_nan():
    # coal returns a zero normal when the segments of two capsules intersect (both
    # witness points coincide); normalising it gave NaN rows that a solver rejects.
    arm = robots.load("planar", n=3)
    q = np.array([0.0, 2 * np.pi / 3, 5 * np.pi / 6])  # link 3 crosses link 1 at x = 0.25
    (pair,) = arm.state(q).self_distances()
    assert pair.distance == pytest.approx(-0.1)  # −(r1 + r2): fully crossed
    np.testing.assert_allclose(pair.point, [0.25, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pair.other_point, pair.point, atol=1e-12)
    # the fallback: from link 3's centre (above) to link 1's centre, i.e. −y
    np.testing.assert_allclose(pair.normal, [0.0, -1.0, 0.0], atol=1e-12)
    assert np.all(np.isfinite(pair.jacobian))
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, (2000, 3)):  # 6 of these cross
        for p in arm.state(q).self_distances():
            assert np.linalg.norm(p.normal) == pytest.approx(1.0, abs=1e-12), q
            assert np.all(np.isfinite(p.jacobian)), q
    sphere = robots.Sphere(0.05, position=[0.25, 0.0, 0.0])  # centred on link 1's axis
    for p in arm.state(np.zeros(3)).distances([sphere]):
        assert np.linalg.norm(p.normal) == pytest.approx(1.0, abs=1e-12)
