"""The compiled distance kernel (``hqp.robots._distances``) against its numpy reference.

The kernel computes the robot-obstacle distances through Pinocchio's and coal's
C++ API and forms the rows ``J_d = nᵀ J_p`` in one call; the reference reads
coal's results back pair by pair in Python. Both must give the same arrays on
every robot, every obstacle shape, moving or not, and the same closed-loop run.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

from hqp import control, errors, robots
from hqp import tasks as T
from hqp.robots import distances

ROBOTS = ("panda", "ur5", "kinova", "xarm7", "solo12", "go1", "g1", "dual_panda", "humanoid")


@pytest.fixture
def kernel():
    """Run a test's body under a distance kernel, restoring the choice afterwards."""
    previous = distances.set_distance_kernel("auto")
    yield distances.set_distance_kernel
    distances.set_distance_kernel(previous)


def both(kernel, query):
    """``query()`` under the numpy reference, then under the compiled kernel."""
    out = []
    for choice in ("python", "compiled"):
        kernel(choice)
        out.append(query())
    return out


def assert_same(a: robots.distances.PairArrays | None, b, *, atol=1e-12):
    assert (a is None) == (b is None)
    if a is None:
        return
    for field in a._fields:
        x, y = getattr(a, field), getattr(b, field)
        assert x.shape == y.shape, field
        assert not y.flags.writeable, field
        np.testing.assert_allclose(y, x, rtol=0, atol=atol, err_msg=field)


def test_the_compiled_distance_kernel_is_built_and_matches_the_imported_libraries():
    # `pip install` builds it; a build without it would silently run 3x slower ticks.
    assert distances.distance_kernel_status().startswith("compiled"), (
        distances.distance_kernel_status()
    )


def test_an_unknown_distance_kernel_is_refused_and_the_choice_is_kept(kernel):
    kernel("python")
    with pytest.raises(errors.InvalidOptionError, match="one of"):
        kernel("fast")
    with pytest.raises(ValueError):
        kernel(None)  # type: ignore[arg-type]
    assert distances.distance_kernel_status() == "python (chosen)"


def _obstacles(rng: np.random.Generator, near: np.ndarray, *, moving: bool) -> list:
    """One obstacle of every kind around ``near``: closed-form shapes and GJK shapes."""
    obstacles = [
        robots.Sphere(0.06, position=near + rng.normal(0, 0.08, 3)),
        robots.Box((0.1, 0.2, 0.05), position=near + rng.normal(0, 0.1, 3)),
        robots.Capsule(0.03, 0.2, position=near + rng.normal(0, 0.1, 3)),
        robots.Obstacle(
            coal.Cylinder(0.04, 0.15), pose=None, position=near + rng.normal(0, 0.1, 3), name=None
        ),
        robots.Obstacle(
            coal.Ellipsoid(0.05, 0.08, 0.03),
            pose=None,
            position=near + rng.normal(0, 0.1, 3),
            name=None,
        ),
    ]
    if moving:
        for ob in obstacles[::2]:
            ob.set_velocity(rng.normal(0, 0.3, 3), angular_velocity=rng.normal(0, 1.0, 3))
    return obstacles


@pytest.mark.parametrize("name", ROBOTS)
def test_the_kernel_gives_the_references_pairs_on_every_robot_and_obstacle_shape(kernel, name):
    r = robot(name)
    rng = np.random.default_rng(7)
    checked = 0
    for trial in range(12):
        q = r.random_configuration(rng)
        body = r.geometry_names[int(rng.integers(len(r.geometry_names)))]
        near = r.state(q).geometry_placement(body).translation
        obstacles = _obstacles(rng, near, moving=trial % 2 == 1)
        for max_distance, bodies in ((0.25, None), (np.inf, None), (0.1, [body])):
            a, b = both(
                kernel,
                lambda: r.state(q).distance_arrays(  # noqa: B023
                    obstacles,  # noqa: B023
                    max_distance=max_distance,  # noqa: B023
                    bodies=bodies,  # noqa: B023
                ),
            )
            assert_same(a, b)
            checked += 0 if a is None else len(a.distance)
    assert checked > 50  # the draws put obstacles near the bodies, not all far away


def test_with_many_obstacles_the_kernel_keeps_the_pairs_the_references_prefilter_keeps(kernel):
    # Past PREFILTER_PAIRS the reference drops far pairs by their bounding spheres
    # before coal is called; the kernel computes them all (up to its own, higher
    # threshold) and keeps those within max_distance: the same pairs.
    r = robot("panda")
    rng = np.random.default_rng(3)
    q = r.random_configuration(rng)
    obstacles = [robots.Sphere(0.04, position=rng.uniform(-0.6, 0.6, 3)) for _ in range(20)]
    pairs = len(r.geometry_names) * len(obstacles)
    assert robots.RobotState.PREFILTER_PAIRS < pairs < robots.RobotState.PREFILTER_PAIRS_COMPILED
    a, b = both(kernel, lambda: r.state(q).distance_arrays(obstacles, max_distance=0.3))
    assert a is not None and len(a.distance) > 3
    assert_same(a, b)


def test_the_kernel_gives_a_unit_normal_where_coal_has_none(kernel):
    # A sphere centred on a capsule's axis: coal's witness points coincide with no
    # normal; both kernels fall back to the centre-to-centre direction.
    arm = robots.load("planar", n=3)
    sphere = robots.Sphere(0.05, position=[0.25, 0.0, 0.0])
    a, b = both(kernel, lambda: arm.state(np.zeros(3)).distance_arrays([sphere]))
    assert_same(a, b)
    assert np.allclose(np.linalg.norm(b.normal, axis=1), 1.0, atol=1e-12)
    assert np.all(np.isfinite(b.jacobian))


def test_the_same_configuration_gives_the_same_rows_whatever_was_queried_before(kernel):
    # coal's GJK keeps a guess between queries; both kernels start every GJK pair afresh.
    r = robot("xarm7")
    rng = np.random.default_rng(11)
    q = r.random_configuration(rng)
    near = r.state(q).geometry_placement(r.geometry_names[-1]).translation
    obstacles = _obstacles(rng, near, moving=False)
    kernel("compiled")
    first = r.state(q).distance_arrays(obstacles, max_distance=0.5)
    for _ in range(5):
        r.state(r.random_configuration(rng)).distance_arrays(obstacles, max_distance=0.5)
    again = r.state(q).distance_arrays(obstacles, max_distance=0.5)
    assert_same(first, again, atol=0.0)


@pytest.mark.parametrize("name", ["panda", "kinova", "g1"])
def test_a_closed_loop_with_moving_obstacles_runs_the_same_under_both_kernels(kernel, name):
    # 300 ticks of a controller whose obstacles sweep through the robot: the same
    # joint trajectory to rounding, the obstacle level active on most ticks.
    r = robot(name)
    state = r.state(r.q0)
    frame = r.ee_frame if r.ee_frame is not None else r.frames[-1]
    home, com = state.placement(frame), state.com.copy()
    runs = []
    for choice in ("python", "compiled"):
        kernel(choice)
        balls = [
            robots.Sphere(0.05, position=home.translation + np.array([0.25, -0.2, 0.0])),
            robots.Sphere(0.04, position=com + np.array([0.3, 0.2, 0.1])),
        ]
        limit = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.25)
        ee = T.FrameTask(frame, home, gain=2.0, name="ee")
        stack = T.Stack([T.JointLimit(r), limit, ee, T.PostureTask(r, r.q0, gain=0.5)])

        def sweep(balls=balls) -> None:
            for ball, sign in zip(balls, (1.0, -1.0), strict=True):
                velocity = sign * np.array([-0.2, 0.15, 0.0])
                ball.set_pose(
                    pin.SE3(np.eye(3), ball.position + 0.01 * velocity), velocity=velocity
                )

        runs.append(_closed_loop(r, stack, ticks=300, near=0.25, before_tick=sweep))
    (q_py, active_py), (q_c, active_c) = runs
    assert active_py == active_c and active_c > 100
    np.testing.assert_allclose(q_c, q_py, rtol=0, atol=1e-9)


def _closed_loop(r, stack, *, ticks, near, before_tick=None):
    """``(q per tick, ticks with a watched distance below near)`` of a controller from q0."""
    ctrl = control.Controller(r, stack, dt=0.01)
    q, qs, close = r.q0.copy(), [], 0
    for _ in range(ticks):
        if before_tick is not None:
            before_tick()
        step = ctrl.step(q)
        q = step.q
        qs.append(q)
        close += step.min_distance < near
    return np.array(qs), close


# An ellipsoid 7 cm into a UR5 forearm: coal's EPA gives up at the module's 1e-12
# tolerance (-DBL_MAX and witness points of 1e307 m, rows of inf before the fix).
UR5_Q = np.array([6.050137, 5.298076, 1.975097, 2.688146, 3.965148, -1.846475])
ELLIPSOID_AT = np.array([0.449549, -0.038703, 0.095508])


def _ellipsoid() -> robots.Obstacle:
    return robots.Obstacle(
        coal.Ellipsoid(0.05, 0.08, 0.03), pose=None, position=ELLIPSOID_AT, name="ellipsoid"
    )


def test_a_pair_coals_epa_gives_up_on_is_computed_again_at_a_looser_tolerance(kernel):
    r = robot("ur5")
    ellipsoid = _ellipsoid()
    a, b = both(kernel, lambda: r.state(UR5_Q).distance_arrays([ellipsoid]))
    assert_same(a, b)
    forearm = r.geometry_names.index("forearm_link_0")
    (row,) = np.flatnonzero(b.body == forearm)
    # EPA at 1e-10 and at coal's default 1e-6 agree on the depth to 1e-6 m.
    assert b.distance[row] == pytest.approx(-0.071636, abs=2e-6)
    assert np.all(np.abs(b.point) < 2.0) and np.all(np.isfinite(b.jacobian))
    assert np.allclose(np.linalg.norm(b.normal, axis=1), 1.0)


def test_a_pair_coal_fails_at_every_tolerance_gets_its_bounding_spheres_lower_bound(
    kernel, monkeypatch
):
    # Forced on the reference (no retries): the depth is over-estimated, never under.
    r = robot("ur5")
    monkeypatch.setattr(distances, "EPA_RETRY_TOLERANCES", ())
    kernel("python")
    arrays = r.state(UR5_Q).distance_arrays([_ellipsoid()])
    forearm = r.geometry_names.index("forearm_link_0")
    (row,) = np.flatnonzero(arrays.body == forearm)
    assert arrays.distance[row] < -0.071636
    centre = r.state(UR5_Q)._geometry_centres()[forearm]
    gap = np.linalg.norm(centre - ELLIPSOID_AT)
    radius = r.bodies.radii[forearm] + _ellipsoid().bounding_radius
    assert arrays.distance[row] == pytest.approx(gap - radius, abs=1e-12)
    np.testing.assert_allclose(arrays.normal[row], (centre - ELLIPSOID_AT) / gap, atol=1e-12)
    assert np.all(np.isfinite(arrays.jacobian))


def _same_pairs(a: list[robots.DistancePair], b: list[robots.DistancePair]) -> None:
    assert [(p.body, p.other) for p in a] == [(p.body, p.other) for p in b]
    for x, y in zip(a, b, strict=True):
        assert x.distance == pytest.approx(y.distance, abs=1e-12)
        for field in ("point", "other_point", "normal", "jacobian"):
            np.testing.assert_allclose(getattr(y, field), getattr(x, field), rtol=0, atol=1e-12)
            assert not getattr(y, field).flags.writeable


@pytest.mark.parametrize("name", ["dual_panda", "humanoid", "g1", "go1", "solo12"])
def test_the_kernel_gives_the_references_self_pairs(kernel, name):
    r = robot(name)
    rng = np.random.default_rng(5)
    kept = 0
    for _ in range(10):
        q = r.random_configuration(rng)
        for max_distance in (0.05, 0.2, np.inf):
            a, b = both(kernel, lambda: r.state(q).self_distances(max_distance=max_distance))  # noqa: B023
            _same_pairs(a, b)
            kept += len(b)
    assert kept > 0 or not r.self_collision_pairs


def test_self_pairs_whose_capsule_axes_cross_get_the_same_fallback_normal(kernel):
    arm = robots.load("planar", n=3)
    q = np.array([0.0, 2 * np.pi / 3, 5 * np.pi / 6])  # link 3 crosses link 1
    a, b = both(kernel, lambda: arm.state(q).self_distances())
    _same_pairs(a, b)
    np.testing.assert_allclose(b[0].normal, [0.0, -1.0, 0.0], atol=1e-12)


def test_the_dual_arm_clap_runs_the_same_under_both_kernels(kernel):
    # Two Panda arms driven into each other under a self-collision limit, 200 ticks.
    r = robot("dual_panda")
    state = r.state(r.q0)
    frames = r.hand_frames if r.hand_frames else (r.ee_frame,)
    targets = [state.position(f) for f in frames]
    middle = np.mean(targets, axis=0)
    runs = []
    for choice in ("python", "compiled"):
        kernel(choice)
        hands = [
            T.FrameTask(f, middle, mode="position", gain=2.0, name=f"hand {i}")
            for i, f in enumerate(frames)
        ]
        stack = T.Stack([T.JointLimit(r), T.SelfCollisionLimit(), hands, T.PostureTask(r, r.q0)])
        runs.append(_closed_loop(r, stack, ticks=200, near=0.12))
    (q_py, close_py), (q_c, close_c) = runs
    assert close_py == close_c and close_c > 50
    np.testing.assert_allclose(q_c, q_py, rtol=0, atol=1e-9)


def test_a_kernel_built_against_another_pinocchio_is_not_used(monkeypatch):
    # It reads boost.python objects of the pin it was built against: with another
    # pin imported, the numpy reference runs and the reason is given.
    import pinocchio

    monkeypatch.setattr(pinocchio, "__version__", "0.0.1")
    kernel, why = distances._load_kernel()
    assert kernel is None
    assert "built against Pinocchio" in why and "Pinocchio 0.0.1 is imported" in why


@pytest.mark.parametrize("name", ["dual_panda", "humanoid"])
def test_the_self_collision_rows_are_the_rows_of_its_pairs_in_their_order(name):
    # The limit reads the state's arrays, not a DistancePair per pair: the same
    # rows, distances and order (by body and other name) as pairs() gives.
    r = robot(name)
    limit = T.SelfCollisionLimit(d_influence=0.2)
    rng = np.random.default_rng(2)
    compared = 0
    for _ in range(10):
        state = r.state(r.random_configuration(rng))
        J, d, approach = limit._arrays(state)
        J_pairs, d_pairs, approach_pairs = T.SelfCollisionLimit._rows(limit.pairs(state), r.nv)
        assert np.array_equal(J, J_pairs) and np.array_equal(d, d_pairs)
        assert np.array_equal(approach, approach_pairs)
        compared += len(d)
    assert compared > 10


def _random_pose(rng: np.random.Generator, near: np.ndarray) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(0, 1.5, 3)), near + rng.normal(0, 0.3, 3))


@pytest.mark.parametrize("name", [*ROBOTS, "planar"])
def test_the_kernels_frame_errors_and_jacobians_are_the_references_in_every_mode(kernel, name):
    # kinova has continuous joints, solo12/go1/g1 a floating base; the targets are
    # anywhere (errors up to ~pi rad), the frames the end effector and one more.
    r = robot(name)
    rng = np.random.default_rng(11)
    frames = [f for f in (r.ee_frame, r.frames[len(r.frames) // 2], r.frames[-1]) if f]
    for _ in range(6):
        q = r.random_configuration(rng)
        for frame in frames:
            target = _random_pose(rng, r.state(q).position(frame))
            for mode in ("position", "orientation", "pose"):
                (e_py, J_py), (e_c, J_c) = both(
                    kernel,
                    lambda: r.state(q).frame_error(frame, target, mode=mode),  # noqa: B023
                )
                size = 6 if mode == "pose" else 3
                assert e_c.shape == (size,) and J_c.shape == (size, r.nv)
                np.testing.assert_allclose(e_c, e_py, rtol=0, atol=1e-13, err_msg=mode)
                np.testing.assert_allclose(J_c, J_py, rtol=0, atol=1e-12, err_msg=mode)


def test_the_kernels_frame_rows_are_minus_the_derivative_of_the_error_on_continuous_joints(
    kernel,
):
    # Kinova Gen3's continuous joints are (cos, sin) in q: the derivative is taken
    # along the joint velocities, q ⊕ ε e_i, as pinocchio.integrate does.
    kernel("compiled")
    r = robot("kinova")
    rng = np.random.default_rng(5)
    q = r.random_configuration(rng)
    target = _random_pose(rng, r.state(q).position(r.ee_frame))
    for mode in ("position", "orientation", "pose"):
        _, J = r.state(q).frame_error(r.ee_frame, target, mode=mode)
        eps = 1e-6
        J_fd = np.empty_like(J)
        for i in range(r.nv):
            dv = np.zeros(r.nv)
            dv[i] = eps
            plus = r.state(pin.integrate(r.model, q, dv)).frame_error(r.ee_frame, target, mode=mode)
            minus = r.state(pin.integrate(r.model, q, -dv)).frame_error(
                r.ee_frame, target, mode=mode
            )
            J_fd[:, i] = (plus[0] - minus[0]) / (2 * eps)
        np.testing.assert_allclose(J, -J_fd, rtol=0, atol=1e-7, err_msg=mode)


def test_a_frame_error_of_an_unknown_mode_frame_or_target_type_is_refused(kernel):
    r = robot("panda")
    state = r.state(r.q0)
    target = state.placement(r.ee_frame)
    with pytest.raises(errors.InvalidOptionError, match="mode must be one of"):
        state.frame_error(r.ee_frame, target, mode="twist")
    with pytest.raises(errors.InvalidOptionError, match=r"pinocchio\.SE3"):
        state.frame_error(r.ee_frame, np.eye(4), mode="pose")  # type: ignore[arg-type]
    with pytest.raises(errors.UnknownFrameError):
        state.frame_error("panda_hnad", target)
    e, J = state.frame_error(r.ee_frame, target)
    np.testing.assert_allclose(e, 0.0, atol=1e-15)
    assert J.shape == (6, r.nv)


@pytest.mark.parametrize("name", ["panda", "kinova", "g1", "solo12", "planar"])
def test_the_kernels_joint_velocity_box_and_violation_are_the_references_to_the_last_bit(
    kernel, name
):
    # kinova: continuous joints (no position rows); g1, solo12: a floating base.
    # Configurations inside, on and far outside the limits (there the position
    # bound wins over the velocity limit), with and without velocity limits.
    r = robot(name)
    rng = np.random.default_rng(3)
    limits = [
        T.JointLimit(r),
        T.JointLimit(r, gain=2.0),
        T.JointLimit(r, velocity=False, margin=0.0),
    ]
    lo, hi = r.position_lower, r.position_upper
    finite = np.isfinite(lo) & np.isfinite(hi) & r.limited
    position_wins = 0  # rows where the position bound overrides the velocity limit
    for trial in range(40):
        q = r.random_configuration(rng)
        if trial % 3 == 1:  # some joints outside their range, a few far outside
            span = np.where(finite, hi - lo, 0.0)
            q = np.where(finite & (rng.random(r.nq) < 0.4), q + span * rng.normal(0, 0.6, r.nq), q)
        elif trial % 3 == 2:  # some joints exactly on a limit
            q = np.where(
                finite & (rng.random(r.nq) < 0.4), np.where(rng.random(r.nq) < 0.5, lo, hi), q
            )
        q = pin.normalize(r.model, q)
        for limit in limits:
            out = []
            for choice in ("python", "compiled"):
                kernel(choice)
                state = r.state(q)
                lower, upper = limit.bounds(state, dt=0.01)
                out.append((lower, upper, limit.violation(state)))
            (lo_py, up_py, v_py), (lo_c, up_c, v_c) = out
            np.testing.assert_array_equal(lo_c, lo_py)
            np.testing.assert_array_equal(up_c, up_py)
            assert v_c == v_py
            assert np.all(lo_c <= up_c)
            position_wins += int(np.sum(lo_c > r.velocity_limit[limit.velocity_indices]))
    assert position_wins > 3
