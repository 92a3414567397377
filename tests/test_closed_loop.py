"""Issue 9's guarantees, in the closed loop over many ticks, on robots other tests do not use.

Moving obstacles (Panda), continuous joints (Kinova), history-free distances
(UR5), a lower level under a higher one in discrete time (xArm7), safety rows
that damping does not soften, the lecture's homogeneous term, the obstacle
formulas near duplicate critical points, URDF defaults (Kinova, UR5, Go1,
Solo12), IK restarts, acceleration limits through a priority switch, a pose
tracked past a crossing ball (UR5, Kinova, xArm7) and a CoM sway under four
planted feet (Solo12, Go1).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import robot

import hqp
from hqp import control, formulas, robots
from hqp import tasks as T

DT = 0.01


def _pose(p):
    H = np.eye(4)
    H[:3, 3] = p
    return H


# ---------------------------------------------------------------------- 1. moving obstacles
def _ball_at_the_hand(speed, *, travel=0.35, d_safe=0.05):
    """A ball drifting at the idle Panda's hand at ``speed`` m/s, then stopping 10 cm short."""
    r = robot("panda")
    hand = r.state(r.q0).position(r.ee_frame)
    direction = np.array([-1.0, 0.0, 0.0])
    start = hand - 0.45 * direction
    ball = robots.Sphere(0.05, position=start, name="ball")
    stack = T.Stack(
        [T.JointLimit(r), T.ObstacleLimit([ball], d_safe=d_safe), T.PostureTask(r, r.q0)]
    )
    ctrl = control.Controller(r, stack, dt=DT)
    q, d = r.q0, []
    for k in range(int(travel / speed / DT) + 100):
        s = min(travel, speed * DT * k)
        ball.set_pose(
            _pose(start + s * direction), velocity=(speed if s < travel else 0.0) * direction
        )
        step = ctrl.step(q)
        q = step.q
        d.append(step.min_distance)
    return np.array(d)


@pytest.mark.parametrize("speed", [0.05, 0.1, 0.2])
def test_a_ball_moving_at_the_idle_hand_never_brings_it_under_d_safe(speed):
    # Before the obstacle velocity entered the dampers: 39, 33 and 29 mm (d_safe 50 mm).
    d = _ball_at_the_hand(speed)
    assert d.min() >= 0.05


def _sphere_paths(seed):
    """Three segments, each from 35 cm off a Panda link (clear) to 12 cm off it (under 6 cm)."""
    r = robot("panda").clone()
    state = r.state(r.q0)
    rng = np.random.default_rng(seed)
    links = ["panda_link3", "panda_link4", "panda_link5", "panda_link6", "panda_hand_tcp"]
    paths = []
    while len(paths) < 3:
        centre = state.position(links[rng.integers(len(links))])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        far, near = centre + 0.35 * u, centre + 0.12 * u
        d_far = min(p.distance for p in state.distances(robots.Sphere(0.05, position=far)))
        d_near = min(p.distance for p in state.distances(robots.Sphere(0.05, position=near)))
        if d_far > 0.15 and 0.0 < d_near < 0.06:
            paths.append((far, near))
    return paths


def _escape_margin(pairs, v_max):
    """Largest s with J_d v − n_oᵀv_o ≥ s for every pair, |v| ≤ v_max (a linear program)."""
    from scipy.optimize import linprog

    nv = len(v_max)
    A = np.array([np.append(-p.jacobian, 1.0) for p in pairs])  # −J_d v + s ≤ −n_oᵀv_o
    b = np.array([-p.approach_speed for p in pairs])
    bounds = [(-vm, vm) for vm in v_max] + [(None, None)]
    res = linprog(np.append(np.zeros(nv), -1.0), A_ub=A, b_ub=b, bounds=bounds)
    return -res.fun


@pytest.mark.parametrize("speed", [0.05, 0.1, 0.2])
def test_three_spheres_on_smooth_paths_never_come_closer_than_d_safe(speed):
    r = robot("panda")
    worst, closest, escapable = math.inf, math.inf, math.inf
    for seed in (0, 1):
        paths = _sphere_paths(seed)
        phase = np.random.default_rng(seed + 100).uniform(0, 2 * np.pi, 3)
        spheres = [robots.Sphere(0.05, name=f"s{i}") for i in range(3)]

        def place(t, paths=paths, phase=phase, spheres=spheres):
            for (far, near), ph, s in zip(paths, phase, spheres, strict=True):
                length = np.linalg.norm(near - far)
                u = (near - far) / length
                omega = np.pi * speed / length  # back and forth, peak speed `speed`
                x = 0.5 * length * (1 - np.cos(omega * t + ph))
                v = 0.5 * length * omega * np.sin(omega * t + ph)
                s.set_pose(_pose(far + x * u), velocity=v * u)

        place(0.0)
        limit = T.ObstacleLimit(spheres, d_safe=0.04, d_influence=0.2, gain=0.5)
        stack = T.Stack([T.JointLimit(r), limit, T.PostureTask(r, r.q0, gain=0.5)])
        ctrl = control.Controller(r, stack, dt=DT)
        q = r.q0
        for k in range(round(2.5 * 0.23 / speed / DT)):  # 1.25 back-and-forth cycles
            place(k * DT)
            step = ctrl.step(q)
            q = step.q
            worst = min(worst, step.min_distance - limit.d_safe)
            closest = min(closest, step.min_distance)
            if step.min_distance < 0.08 and k % 5 == 0:
                # The premise: some velocity opens every close pair faster than it closes.
                near = [p for p in limit.pairs(r.state(q)) if p.distance < 0.08]
                escapable = min(escapable, _escape_margin(near, r.velocity_limit))
    assert escapable > 0.03  # m/s to spare, as the linear program found
    # Before the obstacle velocity entered the dampers: −8.3, −15.4 and −53 mm.
    assert worst >= 0.0
    assert closest < 0.06  # the spheres did come close


# ---------------------------------------------------------------------- 2. continuous joints
def test_every_kinova_joint_gets_a_limit_row_and_continuous_ones_keep_their_speed_limit():
    r = robot("kinova")
    assert [r.model.joints[j].nq for j in range(1, r.model.njoints)] == [2, 1, 1, 2, 1, 2]
    limit = T.JointLimit(r)
    C = limit.constraint(T.Tick(r.state(r.q0), DT)).C
    assert C.shape == (6, 6)  # one row per joint, the three continuous ones included
    target = r.state(r.q0).position(r.ee_frame) + np.array([0.0, 0.25, -0.1])
    ee = T.FrameTask(r.ee_frame, target, mode="position", gain=10.0, name="ee")
    ctrl = control.Controller(r, T.Stack([limit, ee, T.PostureTask(r, r.q0)]), dt=DT)
    q, peak = r.q0, 0.0
    for _ in range(300):
        step = ctrl.step(q)
        q = step.q
        peak = max(peak, abs(step.v[0]))
    # Before: 12.9 rad/s on joint 1 against its 0.628 rad/s limit.
    assert peak <= r.velocity_limit[0] + 1e-9
    assert step.errors["ee"] < 1e-6


def test_a_kinova_posture_task_brings_back_every_joint_continuous_ones_included():
    r = robot("kinova")
    q = r.integrate(r.q0, np.full(r.nv, 0.5))
    ctrl = control.Controller(r, T.Stack([T.JointLimit(r), T.PostureTask(r, r.q0, gain=2.0)]))
    for _ in range(500):
        q = ctrl.step(q).q
    # Before: 0.5 rad left on the continuous joints 1, 4 and 6.
    assert np.abs(r.difference(q, r.q0)).max() < 1e-4


def test_a_cos_sin_pair_that_is_not_unit_length_is_refused_naming_the_joint():
    r = robot("kinova")
    q = r.q0.copy()
    q[0:2] = [0.9, 0.1]
    with pytest.raises(hqp.InvalidConfigurationError, match=r"j2s6s200_joint_1.*q\[0:2\]"):
        r.state(q)
    with pytest.raises(hqp.InvalidTargetError):
        T.PostureTask(r, q)


# ---------------------------------------------------------------------- 3. distances
def test_the_same_ur5_configuration_gives_the_same_self_distance_rows_whatever_came_before():
    r = robot("ur5")
    pair = ("wrist_2_link_0", "ee_link_0")
    assert pair in r.self_collision_pairs or pair[::-1] in r.self_collision_pairs
    rng = np.random.default_rng(3)
    q = r.random_configuration(rng)

    def rows():
        found = [p for p in r.state(q).self_distances() if {p.body, p.other} == set(pair)]
        p = found[0]
        return p.distance, np.array(p.point), np.array(p.jacobian)

    first = rows()
    for _ in range(20):  # other queries in between (coal's warm start used to remember them)
        r.state(r.random_configuration(rng)).self_distances()
        again = rows()
        assert abs(again[0] - first[0]) < 1e-9
        np.testing.assert_allclose(again[1], first[1], atol=1e-9)
        np.testing.assert_allclose(again[2], first[2], atol=1e-8)


# ---------------------------------------------------------------------- 4. lower vs higher level
Q_B = np.array([-0.0114, -0.4514, 0.4332, 2.2375, 0.2518, 1.1986, -0.5158])
Q_A = np.array([-0.3342, 0.1599, 0.3241, 1.2722, 0.2173, 0.9777, 0.1198])


def _com_over_hand(q_com, q_hand, *, with_hand=True, ticks=600, idle_entry=False):
    r = robot("xarm7")
    com = T.ComTask(r.state(q_com).com.copy(), gain=5.0, name="com")
    hand = T.FrameTask("link_eef", r.state(q_hand).placement("link_eef"), gain=5.0, name="hand")
    idle = [T.PostureTask(r, r.q0, name="idle posture")] if idle_entry else []
    stack = T.Stack([T.JointLimit(r), com, *([hand] if with_hand else []), *idle])
    if idle_entry:
        stack.deactivate("idle posture")
    ctrl = control.Controller(r, stack, dt=DT)
    q = 0.5 * (r.position_lower + r.position_upper)
    v, errors = [], []
    for _ in range(ticks):
        step = ctrl.step(q)
        q = step.q
        v.append(step.v)
        errors.append(step.errors["com"])
    return np.array(errors), np.array(v)


def test_the_xarm7_com_converges_under_a_hand_task_it_conflicts_with_and_nothing_chatters():
    alone, _ = _com_over_hand(Q_B, Q_A, with_hand=False)
    errors, v = _com_over_hand(Q_B, Q_A)
    # Before: the CoM held at 1.1e-3 m, the joints flipping at 3.1 rad/s every tick.
    assert alone[-1] < 1e-6
    assert errors[-1] < 1e-9
    assert np.abs(v[-100:]).max() < 1e-3


def test_an_inactive_entry_in_the_stack_does_not_switch_the_priority_guard_off():
    # The stack's active levels were a new tuple on every read while an entry was
    # inactive, and the guard took each for a new order: it reset its trust every
    # tick, and the CoM chattered under the hand task as it did without the guard.
    errors, v = _com_over_hand(Q_B, Q_A, idle_entry=True)
    assert errors[-1] < 1e-9
    assert np.abs(v[-100:]).max() < 1e-3


@pytest.mark.slow
def test_com_over_hand_converges_as_the_com_alone_on_random_pairs():
    r = robot("xarm7")
    rng = np.random.default_rng(0)
    worse = []
    for i in range(20):
        q_com, q_hand = r.random_configuration(rng), r.random_configuration(rng)
        alone, _ = _com_over_hand(q_com, q_hand, with_hand=False, ticks=500)
        errors, v = _com_over_hand(q_com, q_hand, ticks=500)
        if errors[-1] > max(10 * alone[-1], 1e-5) or np.abs(v[-50:]).max() > 0.05:
            worse.append((i, alone[-1], errors[-1]))
    assert not worse  # before: about 1 pair in 10 stalled at ~1e-3 m or chattered


def test_the_trust_region_scales_only_the_levels_below_the_disturbed_one():
    from hqp.control.guard import PriorityGuard

    guard = PriorityGuard()
    x1, x2, x3 = np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0]), np.array([1.0, 2.0, 3.0])
    solution = hqp.Solution(x3, (), "hqp", "daqp", 0.0, 1e-6, (), (x1, x2, x3))
    np.testing.assert_allclose(guard.velocity(solution, [1.0, 1.0, 1.0]), x3)
    np.testing.assert_allclose(guard.velocity(solution, [1.0, 0.5, 0.25]), [1.0, 1.0, 0.75])


@pytest.mark.parametrize("n", [3, 7, 35])
def test_the_compiled_guard_arithmetic_gives_the_numpy_references_velocity_and_damping(n):
    # The compiled kernel's solutions get hqp._cascade.scaled_steps, the
    # reference's the numpy code: the same sequence of partial solutions must
    # give both the same velocities and the same damping factors, tick by tick.
    from hqp.backends.compiled import KERNEL_SOLVER
    from hqp.control.guard import PriorityGuard

    rng = np.random.default_rng(n)
    compiled, reference = (
        PriorityGuard(max_damping_factor=8.0),
        PriorityGuard(max_damping_factor=8.0),
    )
    direction = rng.standard_normal((4, n))
    reversals = 0
    for tick in range(200):
        # Steps that keep their direction, and now and then reverse it (the
        # rule doubles μ) or vanish (no direction: μ decays).
        sign = -1.0 if tick % 7 in (3, 4) else 1.0
        steps = sign * direction + 0.3 * rng.standard_normal((4, n))
        steps[2] *= tick % 11 != 5
        partial = np.cumsum(steps, axis=0)
        x = partial[-1] + 0.1 * rng.standard_normal(n)
        scales = [1.0, *np.cumprod(rng.uniform(0.2, 1.0, 3)).tolist()]
        v_c = compiled.velocity(
            hqp.Solution(x, (), "hqp", KERNEL_SOLVER, 0.0, 1e-6, (), partial), scales
        )
        v_r = reference.velocity(hqp.Solution(x, (), "hqp", "daqp", 0.0, 1e-6, (), partial), scales)
        np.testing.assert_allclose(v_c, v_r, rtol=0, atol=1e-13 * (1 + np.abs(v_r).max()))
        assert compiled.damping_factors == reference.damping_factors
        reversals += max(reference.damping_factors) > 1.0
    assert reversals > 20  # the rule did act
    assert np.all(np.array(reference.damping_factors) >= 1.0)


@pytest.mark.parametrize("shape", [(3, 7), (6, 7), (2, 35)])
def test_the_compiled_drift_is_the_numpy_expressions_for_any_strides(shape):
    # PriorityGuard.scales reads the drift ½ dt ||(J(q⁺) − J(q)) r|| from
    # hqp._cascade.drift_norm when the kernel is built, else from numpy.
    from hqp import _cascade

    rng = np.random.default_rng(shape[1])
    for _ in range(50):
        A, J = rng.standard_normal(shape), rng.standard_normal(shape)
        r = rng.standard_normal(shape[1])
        expected = math.sqrt(float(((A - J) @ r) @ ((A - J) @ r)))
        frozen = J.copy()
        frozen.setflags(write=False)
        for a, j, x in ((A, J, r), (np.asfortranarray(A), frozen, np.repeat(r, 2)[::2])):
            assert _cascade.drift_norm(a, j, x) == pytest.approx(expected, rel=1e-13, abs=1e-15)
    with pytest.raises(ValueError, match="drift_norm"):
        _cascade.drift_norm(np.eye(3), np.eye(2), np.ones(3))
    with pytest.raises(TypeError, match="drift_norm"):
        _cascade.drift_norm(np.eye(3, dtype=int), np.eye(3), np.ones(3))


# ---------------------------------------------------------------------- 5. damping and safety rows
def test_damping_never_trades_a_well_posed_limit_level_against_the_step_size():
    # A damper asking for 0.3 m/s along a well-conditioned row, then a posture level.
    C = np.array([[0.4, 0.3, 0.0, 0.2]])
    levels = [
        hqp.Level(C=C, lower=0.3, upper=np.inf, name="damper"),
        hqp.Level(np.eye(4), np.zeros(4), name="posture"),
    ]
    sol = hqp.solve(levels, damping=0.5)
    assert sol.level("damper").violation < 1e-9  # damped, it would stop short of 0.3 m/s
    np.testing.assert_allclose(C @ sol.x, [0.3], atol=1e-9)


def test_a_near_singular_limit_level_below_a_task_is_damped_and_bounded():
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    row = np.array([[1.0, 0.0, 1e-4]])  # nearly spanned by the task above
    levels = [
        hqp.Level(J, np.zeros(2), name="task"),
        hqp.Level(C=row, lower=0.2, upper=np.inf, name="limit"),
    ]
    exact = hqp.solve(levels).x
    damped = hqp.solve(levels, damping=0.05).x
    assert np.abs(exact).max() > 1e3  # 0.2 / 1e-4: the algorithmic singularity
    assert np.abs(damped).max() < 1.0


def test_dual_arm_self_collision_first_keeps_the_arms_d_safe_apart_while_they_clap():
    r = robot("dual_panda", spacing=1.0)
    left, right = r.hand_frames
    s = r.state(r.q0)
    pl, pr = s.position(left), s.position(right)
    mid = 0.5 * (pl + pr)
    tl = T.FrameTask(left, pl, mode="position", gain=5.0, name="left")
    tr = T.FrameTask(right, pr, mode="position", gain=5.0, name="right")
    collision = T.SelfCollisionLimit(d_safe=0.05, d_influence=0.2, gain=0.5)
    stack = T.Stack([T.JointLimit(r), collision, tl, tr, T.PostureTask(r, r.q0, gain=0.5)])
    ctrl = control.Controller(r, stack, dt=DT)
    ul, ur = (mid - pl) / np.linalg.norm(mid - pl), (mid - pr) / np.linalg.norm(mid - pr)
    q, d, speed = r.q0, [], 0.5
    for k in range(300):
        s = min(k * DT * speed, np.linalg.norm(mid - pl) + 0.05)
        tl.set_target(pl + s * ul, velocity=speed * ul)
        tr.set_target(pr + s * ur, velocity=speed * ur)
        step = ctrl.step(q)
        q = step.q
        d.append(step.min_distance)
    assert min(d) >= 0.05
    assert min(d) < 0.06  # the hands were pressed together


# ---------------------------------------------------------------------- 6. homogeneous term
@pytest.mark.parametrize("backend", hqp.BACKENDS)
def test_phi_dot_moves_in_the_freedom_every_level_leaves_on_every_backend(backend):
    rng = np.random.default_rng(5)
    J1, J2 = rng.normal(size=(2, 6)), rng.normal(size=(2, 6))
    levels = [hqp.Level(J1, rng.normal(size=2)), hqp.Level(J2, rng.normal(size=2))]
    phi = rng.normal(size=6)
    x0 = hqp.solve(levels, backend).x
    x1 = hqp.solve(levels, backend, phi_dot=phi).x
    J_E = np.vstack([J1, J2])
    N = np.eye(6) - np.linalg.pinv(J_E) @ J_E
    if backend == "successive":  # Π (I − J_i⁺J_i) φ̇, the lecture's product of projectors
        N1 = np.eye(6) - np.linalg.pinv(J1) @ J1
        N2 = np.eye(6) - np.linalg.pinv(J2) @ J2
        np.testing.assert_allclose(x1 - x0, N1 @ N2 @ phi, atol=1e-10)
    else:  # (I − J_E⁺J_E) φ̇, the undamped projector for the DLS variants too
        np.testing.assert_allclose(x1 - x0, N @ phi, atol=1e-9)


def test_a_joint_range_task_as_phi_dot_centres_the_panda_joints_without_moving_the_hand():
    r = robot("panda")
    q_start = r.integrate(r.q0, np.full(7, 0.4))
    hand = r.state(q_start).position(r.ee_frame)
    ee = T.FrameTask(r.ee_frame, hand, mode="position", gain=5.0, name="ee")
    rng_task = T.JointRangeTask(r, gain=50.0)
    index0 = rng_task.index(r.state(q_start))
    for backend in ("extended", "hqp"):
        ctrl = control.Controller(
            r, T.Stack([T.JointLimit(r), ee]), backend=backend, phi_dot=rng_task
        )
        q = q_start
        for _ in range(300):
            step = ctrl.step(q)
            q = step.q
        assert step.errors["ee"] < 1e-4
        assert rng_task.index(r.state(q)) > 0.5 * index0  # halfway to mid-range (p = 0 there)


# ---------------------------------------------------------------------- 7. obstacle formulas
def test_near_duplicate_critical_points_count_once_and_the_damped_formula_stays_bounded():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(3, 7))
    row = rng.normal(size=7)
    twin = row + 1e-3 * rng.normal(size=7)
    N = np.eye(7) - np.linalg.pinv(J) @ J
    J_do = np.vstack([row, twin])
    terms = formulas.ObstacleTerms(
        rng.normal(size=(6, 7)),
        rng.normal(size=6),
        J_do,
        np.array([0.3, 0.5]),
        np.array([0.04, 0.041]),
    )
    assert np.linalg.svd(J_do @ N, compute_uv=False)[-1] < 5e-3
    kept = terms.deduplicated()
    assert kept.J_do.shape == (1, 7) and kept.distances[0] == 0.04  # the nearest kept
    xd = rng.normal(size=3)
    kw = {"J_o": terms.J_o, "xd_o": terms.xd_o, "J_do": terms.J_do, "xd_do": terms.xd_do}
    wild = formulas.obstacle_velocity("redefined", J, xd, **kw)
    calm = formulas.obstacle_velocity("redefined", J, xd, **kw, damping=0.05)
    assert np.abs(wild).max() > 20.0  # the undamped inverse of σ_min ≈ 1e-3
    assert np.abs(calm).max() < 10.0
    np.testing.assert_allclose(J @ calm, J @ wild, atol=1e-8)  # the primary task untouched


@pytest.mark.parametrize("formula", ["exact", "redefined"])
def test_the_lecture_formulas_keep_tracking_on_the_panda_with_a_ball_at_the_elbow(formula):
    r = robot("panda")
    s = r.state(r.q0)
    elbow = s.position("panda_link4")
    hand = s.position(r.ee_frame)
    balls = [robots.Sphere(0.05, position=elbow + np.array([0.1, 0.08, 0.0]), name="ball")]
    track = T.FrameTask(r.ee_frame, hand, mode="position", gain=2.0, name="tracking")
    avoid = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.15, gain=0.5)
    stack = T.Stack([T.JointLimit(r), avoid, track, T.PostureTask(r, r.q0, gain=0.5)])
    ctrl = control.Controller(r, stack, backend="augmented", obstacle_formula=formula)
    q, errors, peak = r.q0, [], 0.0
    for k in range(400):
        t = k * DT
        track.set_target(
            hand + 0.15 * np.array([0.0, math.sin(t), 0.5 * (1 - math.cos(t))]),
            velocity=0.15 * np.array([0.0, math.cos(t), 0.5 * math.sin(t)]),
        )
        step = ctrl.step(q)
        q = step.q
        errors.append(step.errors["tracking"])
        peak = max(peak, float(np.abs(step.v).max()))
    assert peak <= r.velocity_limit.max() + 1e-9
    assert max(errors) < 0.01  # tracking never freezes (before: grew to 1.22 m)


@pytest.mark.parametrize("mode", ["pose", "orientation"])
def test_a_pose_target_moving_with_its_twist_as_feed_forward_is_tracked_without_lag(mode):
    r = robot("panda")
    start = r.state(r.q0).placement(r.ee_frame)
    v, w = np.array([0.0, 0.1, 0.05]), np.array([0.0, 0.0, 0.3])  # m/s, rad/s, world frame

    def largest_lag(feed_forward):
        task = T.FrameTask(r.ee_frame, start, mode=mode, gain=5.0, name="ee")
        ctrl = control.Controller(r, T.Stack([T.JointLimit(r), task]), dt=DT)
        q, lag = r.q0, []
        for k in range(150):
            t = k * DT
            target = pin.SE3(pin.exp3(w * t) @ start.rotation, start.translation + v * t)
            twist = np.concatenate([v, w]) if mode == "pose" else w
            task.set_target(target, velocity=twist if feed_forward else None)
            step = ctrl.step(q)
            q = step.q
            lag.append(step.errors["ee"])
        return max(lag[50:])

    without = largest_lag(False)
    assert without > 0.05  # the lag speed / gain of a target without feed-forward
    assert largest_lag(True) < 0.02 * without


# ---------------------------------------------------------------------- 8. robots from URDF
def test_urdf_robots_get_a_real_end_effector_a_regular_posture_and_their_feet():
    kinova = robot("kinova")
    assert kinova.ee_frame == "j2s6s200_end_effector"  # the SRDF's, not a finger tip
    assert "end effector 'j2s6s200_end_effector' from the SRDF" in kinova.description
    ur5 = robot("ur5")
    J = ur5.state(ur5.q0).jacobian(ur5.ee_frame)
    assert np.linalg.svd(J, compute_uv=False)[-1] > 0.05  # all-zeros q0 had σ_min 2e-17
    go1 = robot("go1")
    assert go1.ee_frame == "FL_foot" and "ultraSound" not in go1.ee_frame
    for name in ("go1", "solo12"):
        legged = robot(name)
        support = T.SupportPolygonLimit.from_state(legged.state(legged.q0))
        assert support.vertices.shape == (4, 2)
        assert support.violation(legged.state(legged.q0)) == 0.0  # standing: CoM inside


def test_from_urdf_without_an_srdf_takes_the_longest_chains_tip_and_says_so():
    share = robots.example_robot_data_share() / "example-robot-data" / "robots"
    r = robots.from_urdf(share / "ur_description/urdf/ur5_robot.urdf")
    assert r.ee_frame in ("tool0", "ee_link")
    assert "tip of the longest chain" in r.description
    assert "mid-range posture" in r.description


def test_a_legged_robot_without_named_feet_gets_a_clear_support_error():
    share = robots.example_robot_data_share() / "example-robot-data" / "robots"
    go1 = robots.from_urdf(share / "go1_description/urdf/go1.urdf", floating_base=True)
    with pytest.raises(hqp.InvalidTargetError, match="contact_frames"):
        T.SupportPolygonLimit.from_state(go1.state(go1.q0))


# ---------------------------------------------------------------------- 9. IK restarts
def _pose_targets(r, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = r.position_lower, r.position_upper
    out = []
    for _ in range(n):
        q = r.random_configuration(rng)
        q[r.limited] = np.clip(q[r.limited], lo[r.limited] + 0.05, hi[r.limited] - 0.05)
        out.append(r.state(q).placement(r.ee_frame))
    return out


def test_ik_restarts_from_a_local_minimum_and_says_which_it_was():
    r = robot("xarm7")
    targets = _pose_targets(r, 30, seed=4)
    stuck = None
    for target in targets:
        stack = T.Stack([T.FrameTask(r.ee_frame, target, name="ee")])
        once = control.inverse_kinematics(r, stack, r.q0)
        if once.reason == "local_minimum":
            stuck = target
            break
    assert stuck is not None
    stack = T.Stack([T.FrameTask(r.ee_frame, stuck, name="ee")])
    again = control.inverse_kinematics(r, stack, r.q0, restarts=10, rng=1)
    assert again.converged and again.attempts > 1
    far = r.state(r.q0).position(r.ee_frame) + np.array([3.0, 0.0, 0.0])
    stack = T.Stack([T.FrameTask(r.ee_frame, far, mode="position", name="ee")])
    out = control.inverse_kinematics(r, stack, r.q0, restarts=5, rng=1)
    assert out.reason == "unreachable" and out.attempts == 1  # proven: no restart wasted


@pytest.mark.slow
@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_ik_with_restarts_reaches_99_of_100_reachable_pose_targets(name):
    r = robot(name)
    reached = 0
    for target in _pose_targets(r, 100, seed=9):
        stack = T.Stack([T.FrameTask(r.ee_frame, target, name="ee")])
        result = control.inverse_kinematics(r, stack, r.q0, restarts=5, rng=0)
        reached += result.converged
        assert r.within_limits(result.q)
    # Without restarts: 91 (Panda) and 97 (xArm7); Pink 4.4: 92 and 97.
    assert reached >= 99


# ---------------------------------------------------------------------- 10. acceleration limits
def test_declared_acceleration_limits_hold_at_every_tick_through_and_after_a_switch():
    r = robots.load("planar", n=4, link_length=0.5)
    a_max = 20.0  # rad/s²
    ball = robots.Sphere(0.1, position=[1.2, 0.0, 0.0], name="ball")
    track = T.FrameTask("ee", [1.2, 0.8, 0.0], mode="position", mask=[True, True, False], gain=5.0)
    avoid = T.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, name="obstacle")
    limits = T.JointLimit(r, acceleration=a_max)
    stack = T.Stack([limits, avoid, track, T.PostureTask(r, r.q0)])
    ctrl = control.Controller(r, stack, dt=DT, blend_time=0.3)
    q = r.q0
    for _ in range(200):
        q = ctrl.step(q).q
    v_prev, jumps = ctrl.velocity, []
    for k in range(300):
        if k == 150:
            stack.reorder([["joint limits"], [track.name], ["obstacle"], ["posture"]])
        track.set_target([1.2, 0.8 - 1.6 * k / 300, 0.0], velocity=[0.0, -1.6 / 3.0, 0.0])
        step = ctrl.step(q)
        q = step.q
        jumps.append(np.abs(step.v - v_prev).max())
        v_prev = step.v
    assert max(jumps) <= a_max * DT + 1e-9  # 0.2 rad/s a tick, before, during and after
    assert max(jumps[150:]) > 0.5 * a_max * DT  # the switch did ask for a change


@pytest.mark.parametrize("name", ["ur5", "xarm7", "kinova"])
@pytest.mark.parametrize("gain", [None, 20.0, 5.0])
def test_a_gentle_approach_gain_keeps_the_acceleration_limits_when_joints_run_into_their_limits(
    name, gain
):
    # A posture target 0.5 rad past every upper limit: each bounded joint runs
    # into it at full speed. With gain 20 (or 5) the gain's bound alone asked the
    # UR5's joint 2 to slow from 0.79 to 0.63 rad/s in a tick: |Δq̇| 0.157 for
    # a_max dt = 0.1 (up to 59 % over on these arms).
    r = robot(name)
    dt, a_max = 0.01, 10.0
    limits = T.JointLimit(r, acceleration=a_max, gain=gain)
    bounded = r.joint_position_indices[r.joint_position_bounded]
    target = r.q0.copy()
    target[bounded] = r.position_upper[bounded] + 0.5
    ctrl = control.Controller(r, T.Stack([limits, T.PostureTask(r, target, gain=5.0)]), dt=dt)
    q, v_prev, jumps, near = r.q0, np.zeros(r.nv), [], 0
    for _ in range(400):
        step = ctrl.step(q)
        q = step.q
        jumps.append(np.abs(step.v - v_prev).max())
        v_prev = step.v
        near += np.any(r.position_upper[bounded] - q[bounded] < 0.01)
    assert max(jumps) <= a_max * dt + 1e-9
    assert r.within_limits(q) and near > 100  # the joints did reach their limits
    assert step.fault is None


def _capsule_sweep(r: robots.Robot):
    """Panda: a capsule sweeping through the forearm, the hand on a circle.

    Returns the controller and ``run(ticks)``, which gives q per tick from ``q0``.
    """
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    through = state.geometry_placement("panda_link5_0").translation
    capsule = robots.Capsule(
        0.05, 0.2, position=through + np.array([0.0, 0.4, 0.0]), name="capsule"
    )
    ee = T.FrameTask(r.ee_frame, home, mode="position", gain=5.0, name="ee")
    stack = T.Stack([
        T.JointLimit(r, acceleration=15.0),
        T.ObstacleLimit([capsule], d_safe=0.03, d_influence=0.15, gain=0.5),
        ee,
        T.PostureTask(r, r.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(r, stack, dt=DT)

    def run(ticks: int) -> tuple[np.ndarray, int]:
        q, trajectory, near = r.q0, [], 0
        for k in range(ticks):
            t = k * DT
            capsule.set_pose(
                pin.SE3(
                    pin.rpy.rpyToMatrix(0.0, 0.0, t),
                    through + np.array([0.0, 0.4 * math.cos(0.8 * t), 0.0]),
                ),
                velocity=[0.0, -0.32 * math.sin(0.8 * t), 0.0],
                angular_velocity=[0.0, 0.0, 1.0],
            )
            ee.set_target(home.translation + 0.1 * np.array([math.cos(t), math.sin(t), 0.0]))
            step = ctrl.step(q)
            assert step.fault is None
            q = step.q
            trajectory.append(q)
            near += step.min_distance < 0.15
        return np.array(trajectory), near

    return ctrl, run


def test_a_closed_loop_run_twice_in_one_process_repeats_to_the_last_bit():
    # The compiled kernel's warm starts were kept per problem shape for the whole
    # process: the second run started from the first one's active sets and
    # differed from tick 608 on (1e-16, growing to 4e-7 rad by tick 2000; 2e-4 on
    # the Kinova). Each controller now keeps its own, and reset() clears them.
    r = robot("panda")
    first, near = _capsule_sweep(r)[1](1000)
    assert near > 300  # the obstacle rows were in the solve on most ticks
    assert np.array_equal(_capsule_sweep(r)[1](1000)[0], first)  # a new controller
    ctrl, run = _capsule_sweep(r)
    run(300)
    ctrl.reset()
    assert np.array_equal(run(1000)[0], first)  # the same one, reset


def _each_solve_against_the_reference(monkeypatch):
    """Repeat every compiled solve of the controllers with the numpy reference (DAQP).

    Returns the list the largest |x_compiled − x_reference| of each solve goes to.
    """
    import hqp.control.controller as controller

    solve, gaps = controller.solve, []

    def both(levels, backend="hqp", **options):
        solution = solve(levels, backend, **options)
        options.pop("warm_start", None)
        reference = solve(levels, backend, **{**options, "kernel": "python", "solver": "daqp"})
        gaps.append(float(np.abs(solution.x - reference.x).max()))
        return solution

    monkeypatch.setattr(controller, "solve", both)
    return gaps


def _moving_shapes_loop(r: robots.Robot, ticks: int) -> None:
    """Limits with acceleration and gain / a sphere, a box and a capsule circling the
    hand, spinning / the hand's pose on a circle / posture."""
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    p = home.translation
    obstacles = [
        robots.Sphere(0.06, position=p + np.array([0.25, 0.0, 0.0])),
        robots.Box([0.08, 0.1, 0.06], position=p + np.array([0.0, 0.3, 0.1])),
        robots.Capsule(0.04, 0.2, position=p + np.array([0.0, -0.25, 0.0])),
    ]
    ee = T.FrameTask(r.ee_frame, home, gain=5.0, name="ee")
    stack = T.Stack([
        T.JointLimit(r, acceleration=20.0, gain=10.0),
        T.ObstacleLimit(obstacles, d_safe=0.03, d_influence=0.2),
        ee,
        T.PostureTask(r, r.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(r, stack, dt=DT)
    q = r.q0
    for k in range(ticks):
        t = k * DT
        for i, ob in enumerate(obstacles):
            a = t + 2 * i
            centre = p + 0.2 * np.array([math.cos(a), math.sin(a), 0.1 * math.sin(3 * t)])
            ob.set_pose(
                pin.SE3(pin.exp3(np.array([0.0, 0.0, t])), centre),
                velocity=0.2 * np.array([-math.sin(a), math.cos(a), 0.3 * math.cos(3 * t)]),
                angular_velocity=[0.0, 0.0, 1.0],
            )
        ee.set_target(pin.SE3(home.rotation, p + 0.1 * np.array([math.sin(t), 0, math.cos(t) - 1])))
        step = ctrl.step(q)
        assert step.fault is None
        q = step.q


@pytest.mark.parametrize("name", ["ur5", "kinova", "xarm7"])
def test_the_compiled_kernel_gives_the_references_velocity_on_every_tick_of_moving_obstacles(
    name, monkeypatch
):
    gaps = _each_solve_against_the_reference(monkeypatch)
    _moving_shapes_loop(robot(name), 250)
    assert len(gaps) == 250
    assert max(gaps) < 1e-7


def test_the_compiled_kernel_gives_the_references_velocity_with_balls_inside_the_arm(monkeypatch):
    # The benchmark's Panda: three balls start inside the arm's safety distance, one
    # above the first link, whose distance joint 1 moves by 1e-10 to 1e-6 m/rad.
    # That row, violated, made the obstacle level's exact step depend on the QP
    # solver's tolerance: 381 of 400 ticks differed by more than 1e-6 (up to
    # 1.96 rad/s), and DAQP, quadprog and ProxQP disagreed among themselves.
    gaps = _each_solve_against_the_reference(monkeypatch)
    r = robot("panda")
    state = r.state(r.q0)
    offset = np.array([0.12, 0.0, 0.05])
    balls = [
        robots.Sphere(0.05, position=state.geometry_placement(g).translation + offset)
        for g in ("panda_link3_0", "panda_link5_0", "panda_link7_0")
    ]
    home = state.placement(r.ee_frame)
    ee = T.FrameTask(r.ee_frame, home, gain=5.0, name="ee")
    stack = T.Stack([
        T.JointLimit(r),
        T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.2),
        ee,
        T.PostureTask(r, r.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(r, stack, dt=DT)
    q, smallest = r.q0, math.inf
    for k in range(300):
        a = 2 * math.pi * k / 200
        ee.set_target(
            pin.SE3(
                home.rotation, home.translation + 0.1 * np.array([0, math.cos(a) - 1, math.sin(a)])
            )
        )
        step = ctrl.step(q)
        q, smallest = step.q, min(smallest, step.min_distance)
    assert max(gaps) < 1e-7
    assert smallest < 0.03  # the balls were inside d_safe: the obstacle level was violated


def test_a_priority_switch_is_blended_with_the_same_previous_velocity_for_both_orders():
    r = robot("panda")
    tgt = r.state(r.q0).placement(r.ee_frame)
    ee = T.FrameTask(r.ee_frame, tgt, gain=5.0, name="ee")
    post = T.PostureTask(r, r.integrate(r.q0, np.full(7, 0.3)), gain=2.0)
    stack = T.Stack([T.JointLimit(r, acceleration=5.0), ee, post])
    ctrl = control.Controller(r, stack, dt=DT, blend_time=0.2)
    q = r.q0
    for _ in range(30):
        q = ctrl.step(q).q
    stack.reorder([["joint limits"], ["posture"], ["ee"]])
    v_prev = ctrl.velocity
    for _ in range(60):
        step = ctrl.step(q)
        q = step.q
        assert np.abs(step.v - v_prev).max() <= 5.0 * DT + 1e-9
        v_prev = step.v
    assert step.blend == 1.0


# ------------------------------------------------------------ every Pinocchio joint type
def _every_joint_robot() -> robots.Robot:
    """A hand-built chain with one joint of each kind hqp must handle.

    A planar mobile base (x, y, cos, sin), a prismatic lift, a spherical
    shoulder (quaternion), a revolute elbow, an unbounded revolute forearm
    about a skew axis (cos, sin), a helical screw (rotation coupled to
    translation) and a universal wrist (two angles); one capsule per link,
    its GeometryObject built from the joint alone (no parent frame).
    """
    import coal

    model = pin.Model()
    model.name = "every_joint"
    geometry = pin.GeometryModel()
    inertia = pin.Inertia.FromCylinder(1.0, 0.04, 0.3)

    def up(z):
        return pin.SE3(np.eye(3), np.array([0.0, 0.0, z]))

    skew = pin.JointModelRevoluteUnboundedUnaligned()
    skew.axis = np.array([0.0, 0.6, 0.8])
    joints = [
        ("base", pin.JointModelPlanar(), up(0.0)),
        ("lift", pin.JointModelPZ(), up(0.1)),
        ("shoulder", pin.JointModelSpherical(), up(0.3)),
        ("elbow", pin.JointModelRY(), up(0.3)),
        ("forearm", skew, up(0.3)),
        ("screw", pin.JointModelHZ(0.05), up(0.2)),
        ("wrist", pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])), up(0.1)),
    ]
    parent = 0
    for name, joint, placement in joints:
        parent = model.addJoint(parent, joint, placement, name)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame(f"{name}_link", parent, pin.SE3.Identity(), pin.FrameType.BODY))
        geometry.addGeometryObject(
            pin.GeometryObject(f"{name}_capsule", parent, up(0.1), coal.Capsule(0.03, 0.15))
        )
    model.addFrame(pin.Frame("tool", parent, up(0.1), pin.FrameType.OP_FRAME))
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    for name, lo, hi in (("lift", 0.0, 0.3), ("elbow", -2.0, 2.0), ("screw", -3.0, 3.0)):
        iq = model.joints[model.getJointId(name)].idx_q
        lower[iq], upper[iq] = lo, hi
    iq = model.joints[model.getJointId("wrist")].idx_q
    lower[iq : iq + 2], upper[iq : iq + 2] = -1.5, 1.5
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    model.velocityLimit = np.full(model.nv, 2.0)
    q0 = pin.neutral(model)
    q0[model.joints[model.getJointId("lift")].idx_q] = 0.15
    q0[model.joints[model.getJointId("elbow")].idx_q] = 0.5
    return robots.Robot(
        name="every_joint", model=model, collision_model=geometry, q0=q0, ee_frame="tool"
    )


def test_the_task_and_distance_rows_of_every_joint_type_match_finite_differences():
    r = _every_joint_robot()
    assert (r.nq, r.nv) == (15, 12)
    rng = np.random.default_rng(4)
    q = pin.integrate(r.model, r.q0, 0.3 * rng.standard_normal(r.nv))
    state = r.state(q)
    goal = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.4])), np.array([0.3, -0.4, 1.2]))
    ball = robots.Sphere(0.05, position=state.position("elbow_link") + np.array([0.12, 0.05, 0.1]))
    tasks = [T.FrameTask("tool", goal), T.PostureTask(r, pin.neutral(r.model))]
    h = 1e-6
    other = r.clone()  # a second workspace: the two states stay valid together
    for _ in range(5):
        v = rng.standard_normal(r.nv)
        moved = other.state(pin.integrate(r.model, q, h * v))
        for task in tasks:
            e, J = task.error_and_jacobian(state)
            # e is desired minus actual: it changes by −J v along v.
            np.testing.assert_allclose((task.error(moved) - e) / h, -J @ v, atol=2e-5)
        rows = state.distance_arrays([ball], max_distance=0.5)
        rows_moved = moved.distance_arrays([ball], max_distance=0.5)
        assert rows is not None and rows.distance.size >= 2
        np.testing.assert_allclose(
            (rows_moved.distance - rows.distance) / h, rows.jacobian @ v, atol=2e-5
        )


def test_a_robot_with_every_joint_type_tracks_a_pose_past_a_moving_ball_within_its_limits():
    r = _every_joint_robot()
    home = r.state(r.q0).placement("tool")
    goal = pin.SE3(
        pin.exp3(np.array([0.3, -0.2, 0.4])) @ home.rotation,
        home.translation + np.array([0.3, -0.4, 0.1]),
    )
    start = home.translation + np.array([0.15, -0.2, -0.35])
    ball = robots.Sphere(0.05, position=start, name="ball")
    tool = T.FrameTask("tool", goal, gain=5.0, name="tool")
    stack = T.Stack(
        [
            T.JointLimit(r, acceleration=10.0),
            T.ObstacleLimit([ball], d_safe=0.03, d_influence=0.15),
            tool,
            T.PostureTask(r, r.q0, gain=0.5),
        ]
    )
    ctrl = control.Controller(r, stack, dt=DT)
    q, d_min, v_prev = r.q0, math.inf, np.zeros(r.nv)
    bounded = r.joint_position_indices[r.joint_position_bounded]
    joints = r.joint_velocity_indices  # the planar base is free, as a floating base is
    assert joints.tolist() == list(range(3, 12))
    for k in range(600):
        # The ball sweeps 0.2 m to and fro across the arm at up to 0.2 m/s.
        y = 0.2 * math.sin(k / 100)
        ball.set_pose(
            _pose(start + np.array([0.0, y, 0.0])), velocity=[0.0, 0.2 * math.cos(k / 100), 0.0]
        )
        step = ctrl.step(q)
        assert step.fault is None
        q, v = step.q, step.v
        assert np.all(q[bounded] >= r.position_lower[bounded] - 1e-9)
        assert np.all(q[bounded] <= r.position_upper[bounded] + 1e-9)
        assert np.all(np.abs(v[joints]) <= 2.0 + 1e-9)  # the velocity limits
        assert np.all(np.abs(v - v_prev)[joints] <= 10.0 * DT + 1e-9)  # the acceleration limits
        v_prev = v
        d_min = min(d_min, step.min_distance)
    # Unit blocks stay unit: the base's (cos, sin), the quaternion, the forearm's (cos, sin).
    for start, size in ((2, 2), (5, 4), (10, 2)):
        assert np.linalg.norm(q[start : start + size]) == pytest.approx(1.0, abs=1e-12)
    assert step.errors["tool"] < 1e-4
    assert 0.03 - 1e-3 <= d_min < 0.15  # the ball came within d_influence, d_safe held


@pytest.mark.parametrize(
    ("name", "vector_space"),
    [("panda", True), ("ur5", True), ("planar", True), ("kinova", False), ("g1", False)],
)
def test_a_vector_space_robot_integrates_as_q_plus_v_to_the_last_bit(name, vector_space):
    # kinova's continuous joints are (cos, sin), g1 has a floating base: Lie groups.
    # The controller integrates a vector-space robot's step as q + v dt.
    r = robots.load(name)
    assert r.vector_space is vector_space
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = r.random_configuration(rng)
        v = rng.normal(0, 1.0, r.nv)
        if vector_space:
            np.testing.assert_array_equal(q + v, pin.integrate(r.model, q, v))
    stack = T.Stack([T.JointLimit(r), T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=0.01)
    q = r.random_configuration(rng)
    step = ctrl.step(q)
    np.testing.assert_array_equal(step.q, pin.integrate(r.model, q, step.v * 0.01))


# ---------------------------------------------------------------------- robots of every preset
@pytest.mark.parametrize("name", ["ur5", "kinova", "xarm7"])
def test_an_arm_tracking_a_moving_pose_past_a_crossing_ball_keeps_d_safe_and_both_kernels_agree(
    name,
):
    """The hand follows a pose on a circle while a ball crosses its path at up to 0.25 m/s."""

    def run(kernel, ticks):
        r = robot(name)
        home = r.state(r.q0).placement(r.ee_frame)
        p0 = home.translation.copy()
        ball = robots.Sphere(0.05, position=p0 + np.array([-0.06, -0.35, 0.0]), name="ball")
        still = robots.Sphere(0.05, position=p0 + np.array([0.0, 0.25, 0.15]), name="still")
        hand = T.FrameTask(r.ee_frame, home, gain=3.0, name="hand")
        stack = T.Stack(
            [
                T.JointLimit(r),
                T.ObstacleLimit([ball, still], d_safe=0.03, d_influence=0.25, gain=0.5),
                hand,
                T.PostureTask(r, r.q0, gain=0.5),
            ]
        )
        ctrl = control.Controller(r, stack, dt=DT, kernel=kernel)
        q, qs, d = r.q0, [], []
        for k in range(ticks):
            t = k * DT
            circle = 0.12 * np.array([math.cos(t) - 1.0, math.sin(t), 0.3 * math.sin(2 * t)])
            hand.set_target(pin.SE3(home.rotation, p0 + circle))
            v = np.array([0.0, 0.25 * math.cos(0.8 * t), 0.02])
            ball.set_pose(_pose(ball.position + v * DT), velocity=v)
            step = ctrl.step(q)
            assert step.fault is None
            q = step.q
            assert r.within_limits(q)
            qs.append(q)
            d.append(step.min_distance)
        return np.array(qs), np.array(d), step.errors["hand"]

    qs, d, _ = run("compiled", 800)
    assert d.min() >= 0.03 - 1e-3  # the crossing ball came within d_influence, d_safe held
    assert d.min() < 0.25
    qs_python, _, _ = run("python", 150)
    np.testing.assert_allclose(qs[:150], qs_python, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["solo12", "go1"])
def test_a_quadruped_swaying_its_com_keeps_all_four_feet_where_they_stand(name):
    """Feet above the CoM: a CoM target on a 3 cm sway never moves a foot (floating base)."""
    r = robot(name)
    state = r.state(r.q0)
    feet = [
        T.FrameTask(f, state.position(f), mode="position", gain=5.0, name=f) for f in r.foot_frames
    ]
    com0 = state.com.copy()
    com = T.ComTask(com0, gain=2.0, name="com")
    stack = T.Stack([T.JointLimit(r), feet, com, T.PostureTask(r, r.q0, gain=0.5)])
    ctrl = control.Controller(r, stack, dt=DT)
    q, com_errors = r.q0, []
    for k in range(600):
        t = k * DT
        sway = np.array([0.03 * math.sin(t), 0.02 * math.sin(1.3 * t), -0.03 + 0.02 * math.cos(t)])
        com.set_target(com0 + sway)
        step = ctrl.step(q)
        assert step.fault is None
        q = step.q
        assert r.within_limits(q)
        assert max(step.errors[f] for f in r.foot_frames) < 1e-4  # the feet hold, tick after tick
        com_errors.append(step.errors["com"])
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=1e-12)  # the base quaternion
    assert np.median(com_errors[100:]) < 0.02  # the CoM follows the sway below the feet
