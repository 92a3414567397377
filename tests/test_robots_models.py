"""Loading the built-in robots: dimensions, limits, frames, geometry, names, errors."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from hqp import robots
from hqp.errors import HQPError, InvalidOptionError

ROBOT_DIR = robots.example_robot_data_share() / "example-robot-data" / "robots"
PANDA_URDF = ROBOT_DIR / "panda_description/urdf/panda_collision.urdf"
PANDA_SRDF = ROBOT_DIR / "panda_description/srdf/panda.srdf"
PANDA_DEFAULT = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]


def capsule_segment(obj: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """Segment end points of a capsule object, in its parent joint frame."""
    h = obj.geometry.halfLength
    z = obj.placement.rotation[:, 2]
    c = obj.placement.translation
    return c + h * z, c - h * z


# ---------------------------------------------------------------- the example-robot-data files
def test_the_robot_data_share_folder_is_found_from_the_installed_distribution():
    assert (ROBOT_DIR / "panda_description" / "urdf" / "panda.urdf").is_file()
    assert ROBOT_DIR.parent.parent.name == "share"


# ---------------------------------------------------------------- panda
def test_panda_has_seven_joints_and_starts_at_the_srdf_default_pose(panda):
    assert (panda.nq, panda.nv) == (7, 7)
    np.testing.assert_allclose(panda.q0, PANDA_DEFAULT, atol=1e-12)
    assert panda.within_limits(panda.q0, strict=True)
    assert np.all((panda.q0 > panda.position_lower) & (panda.q0 < panda.position_upper))
    assert panda.ee_frame == "panda_hand_tcp" and "panda_hand_tcp" in panda.frames
    np.testing.assert_allclose(panda.velocity_limit, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(panda.position_lower[3], -3.0718)
    np.testing.assert_allclose(panda.position_upper[5], 3.7525)


def test_locking_the_panda_fingers_leaves_the_arm_kinematics_unchanged(panda):
    full = pin.buildModelFromUrdf(str(PANDA_URDF))
    data = full.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = panda.random_configuration(rng)
        q_full = np.concatenate([q, [0.001, 0.001]])
        pin.framesForwardKinematics(full, data, q_full)
        expected = data.oMf[full.getFrameId("panda_hand_tcp")]
        got = panda.state(q).placement("panda_hand_tcp")
        np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=1e-12)


def test_panda_tcp_at_q0_is_in_front_of_the_base(panda):
    p = panda.state(panda.q0).position(panda.ee_frame)
    np.testing.assert_allclose(p, [0.30687, 0.0, 0.48688], atol=1e-4)


def test_panda_collision_model_is_thirteen_capsules_on_the_urdf_spheres(panda):
    model = pin.buildModelFromUrdf(str(PANDA_URDF))
    raw = pin.buildGeomFromUrdf(model, str(PANDA_URDF), pin.COLLISION)
    spheres = {}
    for obj in raw.geometryObjects:
        if isinstance(obj.geometry, coal.Sphere):
            link = model.frames[obj.parentFrame].name
            spheres.setdefault(link, []).append((obj.geometry.radius, obj.placement.translation))
    objects = list(panda.collision_model.geometryObjects)
    assert len(objects) == 13
    assert all(isinstance(o.geometry, coal.Capsule) for o in objects)
    # Each capsule end is the centre of a URDF sphere of the same radius on the same link
    # (compared in the world frame, the full URDF model at the same configuration).
    state = panda.state(panda.q0)
    full_data = model.createData()
    q_full = np.concatenate([panda.q0, [0.001, 0.001]])
    pin.framesForwardKinematics(model, full_data, q_full)
    matched = 0
    for obj in objects:
        link = panda.frames[obj.parentFrame]
        M = state.geometry_placement(obj.name)
        ends = [M.act(np.array([0.0, 0.0, s * obj.geometry.halfLength])) for s in (1.0, -1.0)]
        oMl = full_data.oMi[model.frames[model.getFrameId(link)].parentJoint]
        for end in ends:
            dists = [
                np.linalg.norm(oMl.act(c) - end)
                for r, c in spheres[link]
                if abs(r - obj.geometry.radius) < 1e-12
            ]
            assert min(dists) < 1e-4
            matched += 1
    assert matched == 26


def test_panda_self_collision_pairs_follow_the_srdf(panda):
    pairs = set(panda.self_collision_pairs)
    assert len(pairs) == 28
    assert ("panda_link0_0", "panda_link1_0") not in pairs  # Adjacent
    assert ("panda_link1_0", "panda_link3_0") not in pairs  # Never
    assert ("panda_link5_0", "panda_hand_0") not in pairs  # Default
    assert ("panda_link1_0", "panda_hand_0") in pairs
    assert ("panda_link2_0", "panda_link7_1") in pairs


# ---------------------------------------------------------------- dual panda
def test_dual_panda_has_fourteen_prefixed_joints_and_arms_facing_each_other(dual):
    assert (dual.nq, dual.nv) == (14, 14)
    names = list(dual.model.names)[1:]
    assert names[:7] == [f"left_panda_joint{i}" for i in range(1, 8)]
    assert names[7:] == [f"right_panda_joint{i}" for i in range(1, 8)]
    assert dual.hand_frames == ("left_panda_hand_tcp", "right_panda_hand_tcp")
    assert dual.within_limits(dual.q0, strict=True)
    state = dual.state(dual.q0)
    left, right = state.placement("left_panda_link0"), state.placement("right_panda_link0")
    np.testing.assert_allclose(left.translation, [0.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(right.translation, [0.0, -0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(left.rotation[:, 0], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(right.rotation[:, 0], [0.0, 1.0, 0.0], atol=1e-12)
    # The two TCPs mirror each other across the x-z plane, 0.307 m in front of each base.
    pl, pr = state.position("left_panda_hand_tcp"), state.position("right_panda_hand_tcp")
    np.testing.assert_allclose(pl, [0.0, 0.5 - 0.30687, 0.48688], atol=1e-4)
    np.testing.assert_allclose(pr, pl * [1.0, -1.0, 1.0], atol=1e-12)


def test_dual_panda_spacing_option_moves_the_bases():
    dual = robots.load("dual_panda", spacing=0.7)
    state = dual.state(dual.q0)
    np.testing.assert_allclose(state.position("left_panda_link0"), [0.0, 0.35, 0.0], atol=1e-12)
    with pytest.raises(InvalidOptionError, match="spacing must be finite and > 0, got -1"):
        robots.load("dual_panda", spacing=-1.0)


def test_dual_panda_self_pairs_include_left_right_pairs_and_exclude_adjacent_links(dual):
    pairs = set(dual.self_collision_pairs)
    assert ("left_panda_hand_0", "right_panda_hand_0") in pairs
    assert ("left_panda_link3_0", "right_panda_link5_1") in pairs
    assert ("left_panda_link0_0", "right_panda_link4_0") in pairs
    for side in ("left_", "right_"):
        for i in range(7):
            adjacent = (f"{side}panda_link{i}_0", f"{side}panda_link{i + 1}_0")
            assert adjacent not in pairs and adjacent[::-1] not in pairs
        assert (f"{side}panda_link5_0", f"{side}panda_hand_0") not in pairs
    assert ("left_panda_link0_0", "right_panda_link0_0") not in pairs  # both fixed
    left_right = [p for p in pairs if p[0].startswith("left_") and p[1].startswith("right_")]
    assert len(left_right) == 13 * 13 - 1
    assert len(pairs) == 2 * 28 + 13 * 13 - 1


# ---------------------------------------------------------------- humanoid
def test_humanoid_has_a_free_flyer_base_and_nq_is_nv_plus_one(humanoid):
    assert humanoid.floating_base
    assert (humanoid.nq, humanoid.nv) == (36, 35)
    assert humanoid.model.names[1] == "root_joint"
    lo, hi = humanoid.position_lower, humanoid.position_upper
    assert np.all(np.isinf(lo[:3])) and np.all(np.isinf(hi[:3]))
    np.testing.assert_array_equal(lo[3:7], -1.0)
    np.testing.assert_array_equal(hi[3:7], 1.0)
    assert not humanoid.limited[:7].any() and humanoid.limited[7:].all()
    assert np.all(np.isinf(humanoid.velocity_limit[:6]))
    assert np.all(np.isfinite(humanoid.velocity_limit[6:]))


def test_humanoid_q0_stands_with_both_soles_flat_at_ground_level(humanoid):
    q0 = humanoid.q0
    assert humanoid.within_limits(q0, strict=True)
    m = humanoid.limited
    assert np.all((q0[m] > humanoid.position_lower[m]) & (q0[m] < humanoid.position_upper[m]))
    state = humanoid.state(q0)
    assert humanoid.foot_frames == ("left_sole", "right_sole")
    for foot in humanoid.foot_frames:
        M = state.placement(foot)
        assert abs(M.translation[2]) < 1e-12
        np.testing.assert_allclose(M.rotation, np.eye(3), atol=1e-12)
        assert len(humanoid.contact_points[foot]) == 4
    contacts = state.contact_positions()
    assert contacts.shape == (8, 3)
    np.testing.assert_allclose(contacts[:, 2], 0.0, atol=1e-12)
    # Left foot on +y, right foot on -y, mirror images.
    np.testing.assert_allclose(contacts[4:, 1].sum(), -contacts[:4, 1].sum(), atol=1e-12)
    assert np.all(contacts[:4, 1] > 0.05) and np.all(contacts[4:, 1] < -0.05)


def test_humanoid_standing_com_is_inside_the_support_polygon(humanoid):
    state = humanoid.state(humanoid.q0)
    poly = state.support_polygon()
    assert poly.shape == (4, 2)
    com = state.com[:2]
    edges = np.roll(poly, -1, axis=0) - poly
    cross = edges[:, 0] * (com[1] - poly[:, 1]) - edges[:, 1] * (com[0] - poly[:, 0])
    inside = cross / np.linalg.norm(edges, axis=1)  # signed distance to each edge
    assert np.all(inside > 0.05)  # counter-clockwise polygon, CoM > 5 cm inside each edge
    assert 0.6 < state.com[2] < 0.75
    np.testing.assert_allclose(
        state.com,
        pin.centerOfMass(humanoid.model, humanoid.model.createData(), humanoid.q0),
        atol=1e-12,
    )


def test_humanoid_exposes_hand_frames_and_the_g1_alias_loads_the_same_robot(humanoid):
    assert humanoid.hand_frames == ("left_rubber_hand", "right_rubber_hand")
    state = humanoid.state(humanoid.q0)
    left, right = state.position("left_rubber_hand"), state.position("right_rubber_hand")
    np.testing.assert_allclose(left, right * [1.0, -1.0, 1.0], atol=1e-4)  # URDF: 10 um off
    assert left[1] > 0.2
    g1 = robots.load("g1")
    assert (g1.nq, g1.nv) == (36, 35)
    np.testing.assert_array_equal(g1.q0, humanoid.q0)


def test_humanoid_collision_model_is_primitives_with_no_pair_touching_at_q0(humanoid):
    objects = list(humanoid.collision_model.geometryObjects)
    assert len(objects) == 31
    assert all(isinstance(o.geometry, (coal.Capsule, coal.Sphere)) for o in objects)
    state = humanoid.state(humanoid.q0)
    closest = state.self_distances()
    assert len(closest) == len(humanoid.self_collision_pairs) > 300
    assert closest[0].distance > 0.02
    pairs = set(humanoid.self_collision_pairs)
    assert ("left_knee_link_0", "right_knee_link_0") in pairs
    assert ("torso_link_0", "left_rubber_hand_0") in pairs
    assert ("left_knee_link_0", "left_ankle_pitch_link_0") not in pairs  # parent and child


def test_the_humanoid_feet_rest_on_the_ground_plane(humanoid):
    ground = robots.Box([2.0, 2.0, 0.1], position=[0.0, 0.0, -0.05], name="ground")
    state = humanoid.state(humanoid.q0)
    pairs = {p.body: p for p in state.distances(ground, max_distance=0.01)}
    assert set(pairs) == {"left_ankle_roll_link_0", "right_ankle_roll_link_0"}
    for p in pairs.values():
        assert abs(p.distance) < 1e-9
        np.testing.assert_allclose(p.normal, [0.0, 0.0, 1.0], atol=1e-9)


# ---------------------------------------------------------------- planar
def test_planar_arm_moves_in_the_xy_plane_with_the_given_link_lengths():
    arm = robots.load("planar", n=3, link_length=[0.5, 0.4, 0.3])
    assert (arm.nq, arm.nv) == (3, 3) and arm.ee_frame == "ee"
    np.testing.assert_allclose(arm.state([0.0, 0.0, 0.0]).position("ee"), [1.2, 0.0, 0.0])
    np.testing.assert_allclose(
        arm.state([math.pi / 2, 0.0, 0.0]).position("ee"), [0.0, 1.2, 0.0], atol=1e-12
    )
    np.testing.assert_allclose(
        arm.state([0.0, math.pi / 2, -math.pi / 2]).position("ee"), [0.8, 0.4, 0.0], atol=1e-12
    )
    np.testing.assert_allclose(arm.position_upper, math.pi)
    assert arm.self_collision_pairs == (("link1_0", "link3_0"),)
    J = arm.state(arm.q0).jacobian("ee")
    np.testing.assert_allclose(J[2:5], 0.0, atol=1e-15)  # no z motion, no roll/pitch


def test_planar_link_capsules_span_each_link():
    arm = robots.load("planar", n=2, link_length=0.5, link_radius=0.05)
    state = arm.state([0.0, 0.0])
    for i, name in enumerate(("link1_0", "link2_0")):
        M = state.geometry_placement(name)
        np.testing.assert_allclose(M.translation, [0.25 + 0.5 * i, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(M.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(InvalidOptionError, match=r"link_length has 3 entries, expected 1 or n = 2"):
        robots.load("planar", n=2, link_length=[0.5, 0.4, 0.3])


# ---------------------------------------------------------------- names and errors
def test_an_unknown_robot_name_lists_the_available_robots():
    with pytest.raises(robots.UnknownRobotError) as info:
        robots.load("pandas")
    message = str(info.value)
    for name in ("planar", "panda", "dual_panda", "humanoid", "g1"):
        assert repr(name) in message or name in message
    assert "did you mean 'panda'" in message
    assert isinstance(info.value, ValueError) and isinstance(info.value, HQPError)


def test_an_unknown_option_names_the_options_the_robot_takes():
    with pytest.raises(InvalidOptionError, match=r"does not take option\(s\) links; it takes: n,"):
        robots.load("planar", links=3)


def test_an_unknown_frame_lists_close_matches(panda):
    with pytest.raises(robots.UnknownFrameError, match="close matches: panda_hand_tcp") as info:
        panda.frame_id("panda_hand_tpc")
    assert isinstance(info.value, ValueError)
    with pytest.raises(robots.UnknownFrameError, match="panda_link7"):
        panda.state(panda.q0).placement("panda_link_7")
    assert panda.frame_id("panda_hand_tcp") == panda.model.getFrameId("panda_hand_tcp")


# ---------------------------------------------------------------- configurations
def test_random_configurations_are_strictly_inside_the_limits_and_reproducible(panda, humanoid):
    qs = np.array([panda.random_configuration(np.random.default_rng(i)) for i in range(200)])
    assert np.all(qs > panda.position_lower) and np.all(qs < panda.position_upper)
    assert np.ptp(qs[:, 0]) > 4.0  # spread over the joint range, not stuck at q0
    np.testing.assert_array_equal(panda.random_configuration(7), panda.random_configuration(7))
    base = [0.3, -0.2, 0.8, 0.0, 0.0, math.sin(0.2), math.cos(0.2)]
    q = humanoid.random_configuration(5, base=base)
    np.testing.assert_array_equal(q[:7], base)
    assert humanoid.within_limits(q, strict=True)
    np.testing.assert_array_equal(humanoid.random_configuration(5)[:7], humanoid.q0[:7])


def test_integrate_and_difference_are_pinocchio_on_the_floating_base(humanoid):
    rng = np.random.default_rng(0)
    q = humanoid.random_configuration(rng)
    v = rng.normal(size=humanoid.nv)
    q1 = humanoid.integrate(q, v, 0.01)
    np.testing.assert_allclose(q1, pin.integrate(humanoid.model, q, 0.01 * v), atol=1e-15)
    assert abs(np.linalg.norm(q1[3:7]) - 1.0) < 1e-12
    np.testing.assert_allclose(humanoid.difference(q, q1), 0.01 * v, atol=1e-12)
    with pytest.raises(robots.InvalidConfigurationError, match="v has length 36, expected 35"):
        humanoid.integrate(q, np.zeros(36), 0.01)


def test_from_urdf_loads_the_panda_like_the_builtin_loader(panda):
    mine = robots.from_urdf(
        PANDA_URDF,
        srdf=PANDA_SRDF,
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
        ee_frame="panda_hand_tcp",
        name="my_panda",
    )
    assert mine.name == "my_panda" and (mine.nq, mine.nv) == (7, 7)
    np.testing.assert_allclose(mine.q0, PANDA_DEFAULT, atol=1e-12)
    q = panda.random_configuration(11)
    np.testing.assert_allclose(
        mine.state(q).placement("panda_hand_tcp").homogeneous,
        panda.state(q).placement("panda_hand_tcp").homogeneous,
        atol=1e-12,
    )
    with pytest.raises(robots.RobotDataNotFoundError, match="no URDF file at"):
        robots.from_urdf(ROBOT_DIR / "nope.urdf")
    with pytest.raises(InvalidOptionError, match="locked joint 'finger' does not exist"):
        robots.from_urdf(PANDA_URDF, locked_joints=["finger"])


def test_from_urdf_gives_joints_with_an_empty_urdf_range_no_position_limit():
    # A URDF <limit> with effort and velocity only reads as [0, 0]: the double
    # pendulum's joints and Centauro's wheels ("actually continuous"). No q0 is
    # strictly inside [0, 0], so both failed to load.
    from hqp import control
    from hqp import tasks as T

    pendulum = robots.from_urdf(ROBOT_DIR / "double_pendulum_description/urdf/double_pendulum.urdf")
    assert pendulum.position_lower.tolist() == [-math.inf, -math.inf]
    assert pendulum.position_upper.tolist() == [math.inf, math.inf]
    assert "['joint1', 'joint2'] have the empty range [0, 0]" in pendulum.description
    centauro = robots.from_urdf(
        ROBOT_DIR / "centauro_description/urdf/centauro.urdf", floating_base=True
    )
    wheels = [f"j_wheel_{i}" for i in range(1, 5)]
    for wheel in wheels:
        iq = centauro.model.joints[centauro.model.getJointId(wheel)].idx_q
        assert (centauro.position_lower[iq], centauro.position_upper[iq]) == (-math.inf, math.inf)
    assert str(wheels) in centauro.description
    assert np.isfinite(centauro.position_lower[7:12]).all()  # the leg joints keep theirs

    # In the closed loop a free joint turns past ±π to its posture target.
    target = np.array([4.0, -4.0])
    stack = T.Stack([T.JointLimit(pendulum), T.PostureTask(pendulum, target, gain=5.0)])
    ctrl = control.Controller(pendulum, stack, dt=0.01)
    q = pendulum.q0
    for _ in range(400):
        step = ctrl.step(q)
        assert step.fault is None
        q = step.q
    np.testing.assert_allclose(q, target, atol=1e-6)


def test_from_urdf_moves_an_srdf_state_on_a_joint_limit_just_inside_it():
    # Talos' half_sitting has both grippers on their upper limit 0: it failed to load.
    from hqp import control
    from hqp import tasks as T

    talos = robots.from_urdf(
        ROBOT_DIR / "talos_data/robots/talos_reduced.urdf",
        srdf=ROBOT_DIR / "talos_data/srdf/talos.srdf",
        floating_base=True,
    )
    model = pin.buildModelFromUrdf(
        str(ROBOT_DIR / "talos_data/robots/talos_reduced.urdf"), pin.JointModelFreeFlyer()
    )
    pin.loadReferenceConfigurations(model, str(ROBOT_DIR / "talos_data/srdf/talos.srdf"))
    half_sitting = np.array(model.referenceConfigurations["half_sitting"])
    grippers = [
        talos.model.joints[talos.model.getJointId(f"gripper_{side}_joint")].idx_q
        for side in ("left", "right")
    ]
    assert half_sitting[grippers].tolist() == [0.0, 0.0] == talos.position_upper[grippers].tolist()
    np.testing.assert_allclose(talos.q0[grippers], [-1e-3, -1e-3], atol=1e-15)
    others = np.ones(talos.nq, dtype=bool)
    others[grippers] = False
    np.testing.assert_array_equal(talos.q0[others], half_sitting[others])
    assert "['gripper_left_joint', 'gripper_right_joint'] moved 0.001 inside" in talos.description
    with pytest.raises(robots.InvalidConfigurationError, match="not strictly inside"):
        robots.Robot(
            name="on the limit", model=talos.model, collision_model=talos.collision_model,
            q0=half_sitting, ee_frame=talos.ee_frame,
        )  # fmt: skip  # a q0 given explicitly is still refused on a limit

    # The closed loop: a hand reaching while the grippers sit 1 mrad from their limit.
    start = talos.state(talos.q0).position("gripper_right_base_link")
    hand = T.FrameTask(
        "gripper_right_base_link", start + np.array([0.1, -0.05, 0.1]),
        mode="position", gain=5.0, name="hand",
    )  # fmt: skip
    stack = T.Stack([T.JointLimit(talos, acceleration=10.0), hand, T.PostureTask(talos, talos.q0)])
    ctrl = control.Controller(talos, stack, dt=0.01)
    q = talos.q0
    limited = talos.model.lowerPositionLimit > -1e300
    limited[:7] = False
    for _ in range(200):
        step = ctrl.step(q)
        assert step.fault is None
        q = step.q
        assert (q[limited] >= talos.position_lower[limited] - 1e-9).all()
        assert (q[limited] <= talos.position_upper[limited] + 1e-9).all()
    assert step.errors["hand"] < 1e-3


def test_from_urdf_fits_capsules_that_contain_every_collision_mesh_vertex():
    urdf = ROBOT_DIR / "panda_description/urdf/panda.urdf"  # mesh collision geometry
    robot = robots.from_urdf(urdf, ee_frame="panda_hand_tcp")
    model = pin.buildModelFromUrdf(str(urdf))
    raw = pin.buildGeomFromUrdf(
        model, str(urdf), pin.COLLISION, package_dirs=[str(robots.example_robot_data_share())]
    )
    fitted = {o.name: o for o in robot.collision_model.geometryObjects}
    checked = 0
    for obj in raw.geometryObjects:
        if not isinstance(obj.geometry, coal.BVHModelBase):
            continue
        cap = fitted[obj.name]
        assert isinstance(cap.geometry, coal.Capsule)
        # Mesh vertices in the capsule frame: distance to the z segment <= radius.
        V = np.asarray(obj.geometry.vertices())
        M = cap.placement.inverse() * obj.placement
        local = (M.rotation @ V.T).T + M.translation
        h = cap.geometry.halfLength
        z = np.clip(local[:, 2], -h, h)
        d = np.linalg.norm(local - np.column_stack([0 * z, 0 * z, z]), axis=1)
        assert d.max() <= cap.geometry.radius + 1e-9
        assert d.max() >= cap.geometry.radius - 1e-6  # tight: some vertex touches
        checked += 1
    assert checked == 9  # link0..link7 and the hand


def test_fit_capsule_recovers_a_capsule_mesh():
    mesh = trimesh.creation.capsule(height=0.4, radius=0.1, count=[32, 32])
    R = pin.rpy.rpyToMatrix(0.3, -0.5, 1.1)
    V = (R @ mesh.vertices.T).T + np.array([0.1, 0.2, 0.3])
    shape, placement = robots.fit_capsule(V)
    assert isinstance(shape, coal.Capsule)
    assert abs(shape.radius - 0.1) < 1e-3
    assert abs(2 * shape.halfLength - 0.4) < 2e-3
    np.testing.assert_allclose(placement.translation, [0.1, 0.2, 0.3], atol=1e-3)
    assert abs(abs(placement.rotation[:, 2] @ R[:, 2]) - 1.0) < 1e-6


def test_fit_capsule_returns_a_sphere_for_a_round_blob():
    V = trimesh.creation.icosphere(subdivisions=3, radius=0.05).vertices + np.array([1.0, 0.0, 0.0])
    shape, placement = robots.fit_capsule(V)
    assert isinstance(shape, coal.Sphere)
    assert abs(shape.radius - 0.05) < 1e-6
    np.testing.assert_allclose(placement.translation, [1.0, 0.0, 0.0], atol=1e-6)


def test_visual_models_load_lazily_from_the_meshes():
    arm = robots.load("planar", n=2)
    assert arm.visual_model is arm.collision_model
    panda = robots.load("panda")
    assert panda._visual_cell[0] is None  # not loaded yet
    visual = panda.visual_model
    assert len(visual.geometryObjects) == 11
    assert visual.geometryObjects[0].meshPath.endswith("link0.dae")
    assert panda.visual_model is visual


def test_a_collision_body_on_a_joint_without_any_frame_is_refused_naming_it():
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "spin")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    geometry = pin.GeometryModel()
    geometry.addGeometryObject(
        pin.GeometryObject("disc", joint, pin.SE3.Identity(), coal.Sphere(0.1))
    )  # built from the joint alone: no parent frame, and the joint has none
    model.addFrame(pin.Frame("tip", 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(robots.InvalidGeometryError, match=r"'disc' has no parent frame.*'spin'"):
        robots.Robot(name="bare", model=model, collision_model=geometry, q0=[0.0], ee_frame="tip")
