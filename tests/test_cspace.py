"""Off-line planning in configuration space (planning.free_space / plan_path).

The lecture's 2-link planar arm (links 0.5 m, capsules of radius 0.05 m, no
joint limits: CS = [-pi, pi] x [-pi, pi], a torus) and a ball of radius 0.1 m
at (0.3, 0, 0) m: it blocks the first link around q1 = 0 whatever q2 is, so a
band of C-obstacle crosses the whole torus and the way from A (q1 = -1.2) to
B (q1 = +1.2) runs the other way round, through q1 = +-pi.
"""

from __future__ import annotations

import itertools
import math

import coal
import numpy as np
import pytest

import hqp.tasks as T
from hqp import control, planning, robots
from hqp.errors import InvalidOptionError

A = np.array([-1.2, 0.5])
B = np.array([1.2, -0.5])
CLEARANCE = 0.06  # m: the online obstacle task below keeps d_safe = 0.05 m


def _wrapped(x):
    """Angles in [-pi, pi)."""
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(scope="module")
def arm():
    return robots.load("planar", n=2)


@pytest.fixture(scope="module")
def ball():
    return robots.Sphere(0.1, position=[0.3, 0.0, 0.0], name="ball")


@pytest.fixture(scope="module")
def space(arm, ball):
    return planning.free_space(arm, [ball], resolution=64, clearance=CLEARANCE)


@pytest.fixture(scope="module")
def path(space):
    return planning.plan_path(space, A, B)


def _direct_min_distance(robot, q, obstacles):
    """coal.distance between every collision object and every obstacle, without RobotState."""
    state = robot.state(q)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    best = math.inf
    for obj in robot.collision_model.geometryObjects:
        M = state.geometry_placement(obj.name)
        tf = coal.Transform3s(M.rotation, M.translation)
        for ob in obstacles:
            P = ob.pose
            result.clear()
            d = coal.distance(
                obj.geometry, tf, ob.shape, coal.Transform3s(P.rotation, P.translation),
                request, result,
            )  # fmt: skip
            best = min(best, d)
    return best


def _dense_min_distance(robot, waypoints, obstacles, *, step=0.005, self_pairs=False):
    """Smallest distance (m) along straight segments sampled every ``step`` rad or finer.

    With ``self_pairs``, also the smallest self-pair distance: ``(obstacles, self)``.
    """
    best, best_self = math.inf, math.inf
    for a, b in itertools.pairwise(waypoints):
        n = max(2, math.ceil(np.abs(b - a).max() / step) + 1)
        for t in np.linspace(0.0, 1.0, n):
            state = robot.state((1 - t) * a + t * b)
            best = min(best, state.distances(obstacles)[0].distance)
            if self_pairs:
                best_self = min(best_self, state.self_distances()[0].distance)
    return (best, best_self) if self_pairs else best


# ---------------------------------------------------------------------- step 1: ES
def test_the_grid_spans_the_lectures_torus_with_cell_centres_and_wraps_both_joints(space):
    assert space.joints == ("joint1", "joint2")
    assert space.shape == (64, 64) and space.n_cells == 4096
    assert space.wrap == (True, True)  # limits +-pi are a full turn: the lecture's "no limits"
    assert space.bounds == ((-math.pi, math.pi), (-math.pi, math.pi))
    h = 2 * math.pi / 64
    np.testing.assert_allclose(space.cell_size, [h, h])
    np.testing.assert_allclose(space.axes[0][[0, -1]], [-math.pi + h / 2, math.pi - h / 2])
    assert space.free.dtype == bool and not space.free.flags.writeable


def test_the_free_fraction_is_the_share_of_free_cells_and_the_ball_takes_thirty_percent(space):
    assert space.free_fraction == pytest.approx(space.free.sum() / 4096)
    assert space.free_fraction == pytest.approx(0.698, abs=0.001)
    # The band the ball cuts: q1 within asin((0.1 + 0.05 + 0.06) / 0.3) = 0.775 rad of 0.
    column = space.free[:, 32]  # q2 ~ 0
    blocked = space.axes[0][~column]
    assert blocked.min() == pytest.approx(-0.775, abs=space.cell_size[0])
    assert blocked.max() == pytest.approx(0.775, abs=space.cell_size[0])


def test_the_es_mask_agrees_exactly_with_direct_coal_queries_at_random_cell_centres(
    arm, ball, space
):
    rng = np.random.default_rng(0)
    cells = rng.integers(0, 64, size=(300, 2))
    agree = 0
    for i, j in cells:
        q = space.centre((i, j))
        d = _direct_min_distance(arm, q, [ball])
        assert space.free[i, j] == (d > CLEARANCE)
        assert space.distance[i, j] == d  # the same coal query, bit for bit
        agree += 1
    assert agree == 300
    assert 0.2 < space.free[cells[:, 0], cells[:, 1]].mean() < 0.9  # both kinds were drawn


def test_the_margin_at_a_cell_centre_bounds_the_margin_anywhere_in_the_cell_by_the_reach(
    arm, ball, space
):
    # m(q) >= m(c) - max_g reach_g . |q - c|: the Lipschitz bound the planner's certificates use.
    np.testing.assert_allclose(space.reach, [[0.558, 0.0], [1.058, 0.558]], atol=1e-3)
    rng = np.random.default_rng(1)
    for _ in range(200):
        x = rng.uniform(-math.pi, math.pi, size=2)
        c = space.centre(space.cell(x))
        assert np.abs(x - c).max() <= space.cell_size[0] / 2 + 1e-12
        bound = space.margin[space.cell(x)] - (space.reach @ np.abs(x - c)).max()
        assert space.margin_at(x) >= bound - 1e-12


def test_the_callers_state_stays_valid_while_the_space_is_sampled(arm, ball):
    state = arm.state(A)
    planning.free_space(arm, [ball], resolution=8)
    assert state.distances([ball])[0].distance > 0.0  # not stale: sampling ran on a clone


# ---------------------------------------------------------------------- step 2: path
def test_the_planned_path_starts_at_a_ends_at_b_and_goes_round_through_pi(path):
    assert path.found and path.reason is None
    x = path.joint_waypoints
    np.testing.assert_array_equal(x[0], A)
    np.testing.assert_allclose(_wrapped(x[-1]), B, atol=1e-12)
    # The front (q1 through 0) is blocked by the band; the path turns q1 the other way.
    assert x[-1, 0] == pytest.approx(B[0] - 2 * math.pi)
    assert path.length == pytest.approx(math.hypot(2 * math.pi - 2.4, 1.0), abs=1e-9)  # 4.010
    assert path.grid_length == pytest.approx(4.275, abs=1e-3)
    assert path.cells == 38
    assert len(path.waypoints) == 2  # smoothing: one certified straight segment


def test_every_densely_interpolated_point_of_the_path_keeps_the_clearance(arm, ball, path, space):
    d = _dense_min_distance(arm, path.waypoints, [ball])
    assert d > CLEARANCE
    assert d == pytest.approx(0.130, abs=2e-3)
    grid = planning.plan_path(space, A, B, smooth=False)
    assert len(grid.waypoints) == grid.cells + 2 == 40
    assert grid.length == pytest.approx(path.grid_length)
    assert _dense_min_distance(arm, grid.waypoints, [ball]) > CLEARANCE


def test_the_potential_is_a_navigation_function_without_local_minima(space, path):
    phi = path.potential
    reachable = np.isfinite(phi)
    assert reachable.sum() > 0.95 * space.free.sum()
    lowest = np.full(phi.shape, np.inf)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                lowest = np.minimum(lowest, np.roll(phi, (di, dj), axis=(0, 1)))
    goal_cells = reachable & (phi <= math.hypot(*space.cell_size))  # joined to B directly
    assert np.all(lowest[reachable & ~goal_cells] < phi[reachable & ~goal_cells])
    assert phi[space.cell(A)] == pytest.approx(path.grid_length, abs=0.2)


def test_wrap_around_is_used_when_it_is_shorter(arm):
    far_ball = robots.Sphere(0.1, position=[0.8, 0.0, 0.0], name="far")  # only link 2 meets it
    a, b = np.array([2.8, 0.0]), np.array([-2.8, 0.0])
    wrapped = planning.plan_path(planning.free_space(arm, [far_ball], resolution=48), a, b)
    assert wrapped.found
    assert wrapped.length == pytest.approx(2 * math.pi - 5.6, abs=1e-9)  # 0.683 rad across pi
    assert wrapped.joint_waypoints[-1, 0] == pytest.approx(-2.8 + 2 * math.pi)
    flat = planning.free_space(arm, [far_ball], resolution=48, wrap=False)
    assert flat.wrap == (False, False)
    straight = planning.plan_path(flat, a, b)
    assert straight.found and straight.length > 5.6  # through q1 = 0, around the ball's blob
    assert np.all(np.abs(straight.joint_waypoints) <= math.pi)


def test_without_wrap_around_the_band_of_the_near_ball_leaves_no_way_and_says_why(arm, ball):
    flat = planning.free_space(arm, [ball], resolution=32, clearance=CLEARANCE, wrap=False)
    result = planning.plan_path(flat, A, B)
    assert not result.found
    assert "not connected" in result.reason
    assert result.waypoints.shape == (0, 2) and result.length == math.inf


def test_a_goal_enclosed_by_c_obstacles_gives_found_false_with_a_reason(arm):
    # Balls above and below the base stop link 1 at q1 = +-pi/2 for every q2: two bands
    # cut the torus in two, and q1 = pi lies in the other half from q1 = 0.
    walls = [
        robots.Sphere(0.1, position=[0.0, 0.3, 0.0], name="up"),
        robots.Sphere(0.1, position=[0.0, -0.3, 0.0], name="down"),
    ]
    enclosed = planning.free_space(arm, walls, resolution=48)
    assert enclosed.free_fraction == pytest.approx(0.576, abs=0.001)
    result = planning.plan_path(enclosed, [0.0, 0.0], [math.pi, 0.0])
    assert not result.found and result.cells == 0
    assert "not connected" in result.reason and "enclose" in result.reason
    assert np.isinf(result.potential[enclosed.cell([0.0, 0.0])])
    inside = planning.plan_path(enclosed, [0.0, 0.0], [0.5, 1.0])  # same half: fine
    assert inside.found


def test_three_joints_plan_on_a_coarse_grid_and_the_path_avoids_the_ball(arm):
    arm3 = robots.load("planar", n=3, link_length=0.4)
    ball = robots.Sphere(0.1, position=[0.3, 0.0, 0.0], name="ball")
    space3 = planning.free_space(arm3, [ball], resolution=20, clearance=0.02)
    assert space3.shape == (20, 20, 20)
    assert space3.constraints == ("link1_0", "link2_0", "link3_0", "link1_0|link3_0")
    a, b = np.array([-1.2, 0.3, 0.3]), np.array([1.2, -0.3, -0.3])
    result = planning.plan_path(space3, a, b)
    assert result.found
    assert result.joint_waypoints[-1, 0] == pytest.approx(1.2 - 2 * math.pi)
    d, d_self = _dense_min_distance(arm3, result.waypoints, [ball], self_pairs=True)
    assert d > 0.02 and d_self > 0.0
    assert space3.free_fraction == pytest.approx(0.5285)  # 4228 of 8000 cells
    assert result.length == pytest.approx(3.975, abs=1e-3)


def test_planning_one_joint_keeps_the_others_at_the_reference_and_accepts_full_configurations(
    arm, ball
):
    reference = np.array([0.0, 0.4])
    line = planning.free_space(
        arm, [ball], joints=["joint1"], resolution=90, clearance=CLEARANCE, reference=reference
    )
    assert line.shape == (90,)
    result = planning.plan_path(line, [-1.2, 0.4], [1.2, 0.4])  # full q: joint2 = reference
    assert result.found
    np.testing.assert_array_equal(result.waypoints[:, 1], 0.4)
    assert result.length == pytest.approx(2 * math.pi - 2.4)
    with pytest.raises(robots.InvalidConfigurationError, match="joint 1 is not planned"):
        planning.plan_path(line, [-1.2, 0.0], [1.2, 0.4])


# ---------------------------------------------------------------------- bad inputs
def test_a_start_in_collision_raises_naming_the_body_the_obstacle_and_the_point(space):
    before = space.free.copy()
    with pytest.raises(robots.ConfigurationInCollisionError, match=r"start .*link1_0.*ball"):
        planning.plan_path(space, [0.0, 0.0], B)
    with pytest.raises(ValueError, match=r"goal .* in collision"):
        planning.plan_path(space, A, [0.1, 0.3])
    np.testing.assert_array_equal(space.free, before)


@pytest.mark.parametrize(
    ("start", "goal", "match"),
    [
        ([np.nan, 0.5], B, r"start\[0\] is nan"),
        (A, [1.2, np.inf], r"goal\[1\] is inf"),
        ([0.1, 0.2, 0.3], B, "start has shape .3,., expected a vector of length 2"),
        (A, [[1.2, -0.5]], "goal has shape"),
        (A, "B", "goal is not a numeric vector"),
    ],
)
def test_malformed_starts_and_goals_raise_invalid_configuration_errors(space, start, goal, match):
    with pytest.raises(robots.InvalidConfigurationError, match=match):
        planning.plan_path(space, start, goal)


def test_a_goal_outside_the_bounds_of_a_limited_joint_raises_naming_the_joint(ball):
    limited = robots.load("planar", n=2, joint_limit=2.5)
    grid = planning.free_space(limited, [ball], resolution=16)
    assert grid.wrap == (False, False) and grid.bounds[0] == (-2.5, 2.5)
    with pytest.raises(robots.InvalidConfigurationError, match=r"goal joint1 = 2.6.*\[-2.5, 2.5\]"):
        planning.plan_path(grid, [-1.2, 0.5], [2.6, 0.0])


def test_a_space_whose_obstacle_moved_is_refused(arm):
    moving = robots.Sphere(0.1, position=[0.3, 0.0, 0.0], name="moving")
    grid = planning.free_space(arm, [moving], resolution=8)
    moving.position = [0.3, 0.5, 0.0]
    with pytest.raises(robots.StaleStateError, match="'moving' moved"):
        planning.plan_path(grid, A, B)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"resolution": 3}, "below 4 cells"),
        ({"resolution": 2.5}, "must be an integer"),
        ({"resolution": 1000, "max_cells": 10_000}, "1000000 cells exceeds max_cells"),
        ({"joints": ["elbow"]}, "no joint 'elbow'"),
        ({"clearance": -0.1}, "clearance must be finite and >= 0"),
        ({"bounds": [(1.0, -1.0), (-1.0, 1.0)]}, "lo < hi"),
        ({"bounds": [(-4.0, 4.0), (-1.0, 1.0)]}, "more than one turn"),
        ({"bounds": [(-1.0, 1.0), (-1.0, 1.0)], "wrap": True}, "cannot wrap"),
    ],
)
def test_bad_grid_options_raise_invalid_option_errors(arm, ball, options, match):
    with pytest.raises(InvalidOptionError, match=match):
        planning.free_space(arm, [ball], **options)


# ---------------------------------------------------------------------- why off-line
def _run(arm, ball, target_at, *, start, ticks):
    """Controller: obstacle task above a posture task whose target is ``target_at(t)``."""
    posture = T.PostureTask(arm, start, gain=2.0, name="posture")
    avoid = T.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, gain=0.5)
    ctrl = control.Controller(arm, T.Stack([avoid, posture]), dt=0.01)
    q, closest = np.array(start), math.inf
    for k in range(ticks):
        posture.set_target(target_at(k * 0.01))
        q = ctrl.step(q).q
        closest = min(closest, arm.state(q).distances([ball])[0].distance)
    return q, closest


def test_the_online_controller_stalls_in_front_of_the_ball_and_the_planned_path_reaches_b(
    arm, ball, path
):
    # On-line only: the posture task pulls q1 straight up through 0; the obstacle task
    # stops link 1 at d_safe (+2 mm buffer) and the arm stays there, 1.94 rad short.
    q, closest = _run(arm, ball, lambda t: B, start=A, ticks=800)
    assert np.linalg.norm(_wrapped(q - B)) == pytest.approx(1.94, abs=0.01)
    assert q[0] == pytest.approx(-0.739, abs=0.01)
    assert closest == pytest.approx(0.052, abs=1e-3)
    # Off-line plan + on-line control: the target runs along the path at 1 rad/s.
    q, closest = _run(arm, ball, lambda t: path.point_at(t), start=A, ticks=800)
    assert np.linalg.norm(_wrapped(q - B)) < 1e-3
    assert closest > CLEARANCE
    assert closest == pytest.approx(0.130, abs=2e-3)
