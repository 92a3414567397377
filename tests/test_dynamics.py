"""Torque-level control: the lecture's identities, Pinocchio's dynamics, obstacle scenarios.

Identities are checked on the Panda at random configurations; the scenarios
simulate it with ``pinocchio.aba`` (semi-implicit Euler, 1 ms) holding its
hand pose while a sphere sits 5 cm from the elbow capsule.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import interior_configuration

import hqp
from hqp import control, robots, tasks
from hqp.errors import InvalidDynamicsError, InvalidOptionError

SEEDS = range(5)
ELBOW = "panda_link4_0"
#: 25 cm beside the elbow along +y (its self-motion direction at q0): 5 cm from the capsule.
BALL_CENTRE = [-0.165, 0.25, 0.615]
K_P = [100.0, 100.0, 100.0, 50.0, 50.0, 50.0]  # 1/s², position rows then orientation rows


def random_state(robot, seed):
    rng = np.random.default_rng(seed)
    q = interior_configuration(robot, rng)
    v = rng.normal(scale=0.5, size=robot.nv)
    return q, v, rng


def elbow_distance(robot, q, ball):
    return robot.state(q).distances([ball], bodies=[ELBOW])[0].distance


# ---------------------------------------------------------------- the core formulas
@pytest.mark.parametrize("seed", SEEDS)
def test_j_times_the_dynamically_consistent_inverse_is_the_identity_on_the_panda(panda, seed):
    q, _, _ = random_state(panda, seed)
    state = panda.state(q)
    J, H = state.jacobian(panda.ee_frame), state.mass_matrix()
    J_bar = hqp.formulas.dynamically_consistent_pinv(J, H)
    np.testing.assert_allclose(J @ J_bar, np.eye(6), atol=1e-9)
    # The textbook formula H⁻¹Jᵀ(J H⁻¹ Jᵀ)⁻¹, formed explicitly here only as the oracle.
    HiJt = np.linalg.solve(H, J.T)
    np.testing.assert_allclose(J_bar, HiJt @ np.linalg.inv(J @ HiJt), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_virtual_force_torque_does_not_accelerate_the_end_effector(panda, seed):
    q, v, rng = random_state(panda, seed)
    state = panda.state(q)
    J, H = state.jacobian(panda.ee_frame), state.mass_matrix()
    N_bar = hqp.formulas.dynamic_nullspace_projector(J, H)
    # Three arbitrary forces at points on the arm, through their linear Jacobians.
    J_o = [state.point_jacobian(f, state.position(f)) for f in ("panda_link3", "panda_link4")]
    J_o.append(state.jacobian("panda_link5")[:3])
    F_o = [rng.normal(scale=20.0, size=3) for _ in J_o]
    tau_F = hqp.formulas.virtual_force_torque(N_bar, J_o, F_o)
    assert np.linalg.norm(tau_F) > 0.1
    # J H⁻¹ N̄ᵀ τ = 0 ...
    assert np.abs(J @ np.linalg.solve(H, tau_F)).max() < 1e-9
    assert np.abs(J @ np.linalg.solve(H, N_bar.T @ rng.normal(size=7))).max() < 1e-9
    # ... and the same through Pinocchio's forward dynamics: adding τ_F leaves ẍ unchanged.
    tau = state.nonlinear_effects(v) + rng.normal(size=7)
    qdd, qdd_F = state.forward_dynamics(v, tau), state.forward_dynamics(v, tau + tau_F)
    assert np.abs(J @ (qdd_F - qdd)).max() < 1e-9
    assert np.abs(qdd_F - qdd).max() > 1e-2  # the arm itself does accelerate


def test_the_virtual_force_torque_is_n_transpose_times_the_sum_of_jo_transpose_fo():
    rng = np.random.default_rng(0)
    N = rng.normal(size=(4, 4))
    J1, J2 = rng.normal(size=(3, 4)), rng.normal(size=(1, 4))
    F1, F2 = rng.normal(size=3), rng.normal(size=1)
    expected = N.T @ (J1.T @ F1 + J2.T @ F2)
    np.testing.assert_allclose(hqp.formulas.virtual_force_torque(N, [J1, J2], [F1, F2]), expected)
    np.testing.assert_allclose(
        hqp.formulas.obstacle_torque([J1, J2], [F1, F2]), J1.T @ F1 + J2.T @ F2
    )
    np.testing.assert_array_equal(hqp.formulas.virtual_force_torque(N, [], []), np.zeros(4))


def test_a_singular_jacobian_gives_a_bounded_generalised_inverse_and_damping_shrinks_it():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5))
    H = A @ A.T + 5 * np.eye(5)
    J = rng.normal(size=(3, 5))
    J[2] = J[0]  # rank 2
    J_bar = hqp.formulas.dynamically_consistent_pinv(J, H)
    assert np.abs(J_bar).max() < 10.0
    np.testing.assert_allclose(J @ J_bar @ J, J, atol=1e-9)  # still a generalised inverse
    N_bar = hqp.formulas.dynamic_nullspace_projector(J, H)
    assert np.abs(J @ np.linalg.solve(H, N_bar.T)).max() < 1e-9
    damped = hqp.formulas.dynamically_consistent_pinv(J, H, damping=0.5)
    assert np.linalg.norm(damped, 2) < np.linalg.norm(J_bar, 2)


def test_the_operational_space_torque_is_the_lecture_formula():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(4, 4))
    H = A @ A.T + np.eye(4)
    J = rng.normal(size=(2, 4))
    nle, e, e_dot, Jdq, xdd = (rng.normal(size=k) for k in (4, 2, 2, 2, 2))
    phi, e_n = rng.normal(size=4), rng.normal(size=4)
    J_bar = np.linalg.solve(H, J.T) @ np.linalg.inv(J @ np.linalg.solve(H, J.T))
    N_bar = np.eye(4) - J_bar @ J
    task = xdd + 3.0 * e_dot + 9.0 * e - Jdq
    tau = hqp.formulas.operational_space_torque(
        J, H, nle, e=e, e_dot=e_dot, Jdot_qdot=Jdq, xdd_d=xdd, K_p=9.0, K_v=3.0
    )
    np.testing.assert_allclose(tau, H @ J_bar @ task + nle, rtol=1e-10)
    tau_n = hqp.formulas.operational_space_torque(
        J, H, nle, e=e, e_dot=e_dot, Jdot_qdot=Jdq, xdd_d=xdd, K_p=[9.0, 9.0], K_v=3.0,
        phi_dd=phi, e_n_dot=e_n, K_n=2.0,
    )  # fmt: skip
    np.testing.assert_allclose(tau_n, H @ (J_bar @ task + N_bar @ (phi + 2.0 * e_n)) + nle)


def test_malformed_dynamics_arrays_are_rejected_with_the_argument_named():
    H, J = np.eye(3), np.ones((2, 3))
    with pytest.raises(InvalidDynamicsError, match=r"H \(mass matrix\) is not symmetric"):
        hqp.formulas.dynamically_consistent_pinv(J, [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(
        InvalidDynamicsError, match=r"not positive definite \(smallest eigenvalue -1"
    ):
        hqp.formulas.dynamic_nullspace_projector(J, np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(InvalidDynamicsError, match="J has 2 columns, expected 3"):
        hqp.formulas.dynamically_consistent_pinv(np.ones((2, 2)), H)
    with pytest.raises(InvalidDynamicsError, match=r"H \(mass matrix\) must be square"):
        hqp.formulas.dynamically_consistent_pinv(J, np.ones((3, 2)))
    with pytest.raises(InvalidDynamicsError, match="J has a non-finite entry nan"):
        hqp.formulas.dynamically_consistent_pinv([[1, math.nan, 0]], H)
    kw = {"e": [0, 0], "e_dot": [0, 0], "Jdot_qdot": [0, 0]}
    with pytest.raises(InvalidDynamicsError, match=r"nle \(h \+ g\) has length 2, expected 3"):
        hqp.formulas.operational_space_torque(J, H, [0, 0], **kw)
    with pytest.raises(InvalidDynamicsError, match="e_dot has length 3, expected 2"):
        hqp.formulas.operational_space_torque(J, H, np.zeros(3), **{**kw, "e_dot": [0, 0, 0]})
    with pytest.raises(InvalidOptionError, match="K_p must be ≥ 0"):
        hqp.formulas.operational_space_torque(J, H, np.zeros(3), K_p=-1.0, **kw)
    with pytest.raises(InvalidOptionError, match=r"K_v must be a scalar, \(2,\) or \(2, 2\)"):
        hqp.formulas.operational_space_torque(J, H, np.zeros(3), K_v=[1, 2, 3], **kw)
    with pytest.raises(InvalidOptionError, match="damping must be finite and ≥ 0"):
        hqp.formulas.dynamically_consistent_pinv(J, H, damping=-0.1)
    with pytest.raises(InvalidDynamicsError, match="2 Jacobians J_o but 1 forces F_o"):
        hqp.formulas.virtual_force_torque(H, [J, J], [np.ones(2)])
    with pytest.raises(InvalidDynamicsError, match=r"F_o_list\[0\] has length 3, expected 2"):
        hqp.formulas.obstacle_torque([J], [np.ones(3)])
    with pytest.raises(InvalidDynamicsError, match="torque size n is unknown"):
        hqp.formulas.obstacle_torque([], [])
    assert issubclass(InvalidDynamicsError, ValueError)


# ---------------------------------------------------------------- Pinocchio's dynamics
@pytest.mark.parametrize("seed", SEEDS)
def test_the_states_mass_matrix_equals_pinocchio_crba_and_is_symmetric(panda, seed):
    q, _, _ = random_state(panda, seed)
    H = panda.state(q).mass_matrix()
    M = pin.crba(panda.model, panda.model.createData(), q)
    np.testing.assert_allclose(H, np.triu(M) + np.triu(M, 1).T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(H, H.T)
    assert np.linalg.eigvalsh(H)[0] > 1e-3
    assert not H.flags.writeable


@pytest.mark.parametrize("seed", SEEDS)
def test_nonlinear_effects_and_forward_dynamics_agree_with_rnea(panda, seed):
    q, v, rng = random_state(panda, seed)
    state = panda.state(q)
    data = panda.model.createData()
    np.testing.assert_allclose(
        state.nonlinear_effects(v), pin.rnea(panda.model, data, q, v, np.zeros(7)), atol=1e-12
    )
    np.testing.assert_allclose(state.gravity_torque(), state.nonlinear_effects(np.zeros(7)))
    a = rng.normal(size=7)
    tau = pin.rnea(panda.model, data, q, v, a)
    np.testing.assert_allclose(state.forward_dynamics(v, tau), a, atol=1e-9)
    H = state.mass_matrix()
    np.testing.assert_allclose(H @ a + state.nonlinear_effects(v), tau, atol=1e-9)


@pytest.mark.parametrize("reference", [pin.LOCAL_WORLD_ALIGNED, pin.LOCAL, pin.WORLD])
@pytest.mark.parametrize("seed", SEEDS[:3])
def test_the_frame_bias_acceleration_is_the_time_derivative_of_j_at_constant_v(
    panda, seed, reference
):
    q, v, _ = random_state(panda, seed)
    frame, h = panda.ee_frame, 1e-6
    bias = panda.state(q).frame_bias_acceleration(frame, v, reference)
    ahead = panda.state(panda.integrate(q, v, h)).jacobian(frame, reference) @ v
    behind = panda.state(panda.integrate(q, v, -h)).jacobian(frame, reference) @ v
    np.testing.assert_allclose(bias, (ahead - behind) / (2 * h), atol=1e-7)
    assert np.abs(bias).max() > 0.05


def test_dynamics_queries_leave_the_ticks_kinematics_untouched(panda):
    q, v, rng = random_state(panda, 7)
    state = panda.state(q)
    J = state.jacobian(panda.ee_frame)
    M = state.placement("panda_link4")
    oMf = [pin.SE3(x) for x in state.data.oMf]
    ball = robots.Sphere(0.05, position=[0.4, 0.2, 0.5])
    d = state.distances([ball])[0].distance
    state.mass_matrix()
    state.nonlinear_effects(v)
    state.frame_bias_acceleration("panda_link4", v)
    state.forward_dynamics(v, rng.normal(size=7))
    np.testing.assert_array_equal(state.jacobian(panda.ee_frame), J)
    assert state.placement("panda_link4").isApprox(M, 0.0)
    assert all(a.isApprox(b, 0.0) for a, b in zip(state.data.oMf, oMf, strict=True))
    assert state.distances([ball])[0].distance == d


def test_dynamics_queries_check_v_and_tau_and_refuse_a_stale_state(panda):
    state = panda.state(panda.q0)
    with pytest.raises(robots.InvalidConfigurationError, match="panda: v has length 6, expected 7"):
        state.nonlinear_effects(np.zeros(6))
    with pytest.raises(robots.InvalidConfigurationError, match="panda: tau has a non-finite"):
        state.forward_dynamics(np.zeros(7), [0, 0, math.inf, 0, 0, 0, 0])
    with pytest.raises(robots.UnknownFrameError, match="no frame 'panda_hnad'"):
        state.frame_bias_acceleration("panda_hnad", np.zeros(7))
    with pytest.raises(InvalidOptionError, match="reference must be"):
        state.frame_bias_acceleration(panda.ee_frame, np.zeros(7), reference="world")
    panda.state(panda.q0)
    with pytest.raises(robots.StaleStateError):
        state.mass_matrix()
    with pytest.raises(robots.StaleStateError):
        state.forward_dynamics(np.zeros(7), np.zeros(7))


# ---------------------------------------------------------------- the controller
@pytest.mark.parametrize("seed", SEEDS)
def test_with_zero_gains_and_no_force_the_torque_is_h_plus_g_and_aba_gives_zero_acceleration(
    panda, seed
):
    q, v, _ = random_state(panda, seed)
    ctrl = control.TorqueController(panda, K_p=0.0, K_v=0.0, null_damping=0.0)
    state = panda.state(q)
    at_rest = ctrl.compute(state, np.zeros(7))
    np.testing.assert_allclose(at_rest.torque, state.nonlinear_effects(np.zeros(7)), atol=1e-9)
    np.testing.assert_allclose(at_rest.torque, state.gravity_torque(), atol=1e-9)
    assert np.abs(state.forward_dynamics(np.zeros(7), at_rest.torque)).max() < 1e-9
    # Moving: the torque is h + g − H J̄ J̇q̇, so the hand's acceleration J q̈ + J̇q̇ is zero.
    moving = ctrl.compute(state, v)
    qdd = state.forward_dynamics(v, moving.torque)
    xdd = state.jacobian(panda.ee_frame) @ qdd + state.frame_bias_acceleration(panda.ee_frame, v)
    assert np.abs(xdd).max() < 1e-9
    assert np.all(moving.obstacle_torque == 0.0) and moving.min_distance == math.inf


def near_elbow_setup(panda, seed, scheme):
    """Random state near q0, a moving target off the current pose, a ball 2-4 cm from the elbow."""
    rng = np.random.default_rng(seed)
    q = panda.q0 + rng.normal(scale=0.1, size=7)
    v = rng.normal(scale=0.5, size=7)
    state = panda.state(q)
    target = state.placement(panda.ee_frame) * pin.exp6(rng.normal(scale=0.05, size=6))
    elbow = state.position("panda_link4")
    ball = robots.Sphere(0.05, position=elbow + np.array([0.0, 0.23, 0.0]))
    repulsion = control.ObstacleRepulsion([ball], stiffness=300.0, d_influence=0.15)
    ctrl = control.TorqueController(
        panda,
        target=target,
        repulsion=repulsion,
        scheme=scheme,
        K_p=K_P,
        K_v=20.0,
        null_damping=5.0,
        null_stiffness=4.0,
    )
    xd, xdd = rng.normal(size=6), rng.normal(size=6)  # feed-forward ẋ_d, ẍ_d
    ctrl.set_target(target, velocity=xd, acceleration=xdd)
    return q, v, ctrl, xd, xdd


def closed_loop_terms(panda, q, v, ctrl, result, xd, xdd):
    """``ë + K_v ė + K_p e`` from aba, and ``−J H⁻¹ τ_o``."""
    state = panda.state(q)
    frame = panda.ee_frame
    J, H = state.jacobian(frame), state.mass_matrix()
    M, T = state.placement(frame), ctrl.target
    e = np.concatenate([T.translation - M.translation, pin.log3(T.rotation @ M.rotation.T)])
    e_dot = xd - J @ v
    qdd = state.forward_dynamics(v, result.torque)  # the physical robot: Pinocchio's aba
    e_ddot = xdd - (J @ qdd + state.frame_bias_acceleration(frame, v))
    lhs = e_ddot + 20.0 * e_dot + np.array(K_P) * e
    tau_o = hqp.formulas.obstacle_torque(
        [f.jacobian for f in result.forces], [f.force for f in result.forces]
    )
    return lhs, hqp.formulas.operational_space_disturbance(J, H, tau_o), qdd, state, tau_o


@pytest.mark.parametrize("seed", SEEDS[:3])
def test_under_impedance_control_the_task_error_obeys_the_lectures_equation(panda, seed):
    q, v, ctrl, xd, xdd = near_elbow_setup(panda, seed, "impedance")
    result = ctrl.torque(q, v)
    assert result.forces and 0.02 < result.min_distance < 0.04
    np.testing.assert_allclose(
        result.obstacle_torque, sum(f.jacobian.T @ f.force for f in result.forces)
    )
    lhs, rhs, qdd, state, tau_o = closed_loop_terms(panda, q, v, ctrl, result, xd, xdd)
    # ë + K_v ė + K_p e = −J H⁻¹ J_oᵀ F_o, with a disturbance that is not small:
    assert np.linalg.norm(rhs) > 0.1
    np.testing.assert_allclose(lhs, rhs, atol=1e-9)
    # Self-motion: N̄(ë_n + K_n ė_n) = −N̄ H⁻¹ J_oᵀ F_o, ë_n = φ̈ − q̈, ė_n = −q̇.
    J, H = state.jacobian(panda.ee_frame), state.mass_matrix()
    N_bar = hqp.formulas.dynamic_nullspace_projector(J, H)
    phi = 4.0 * panda.difference(q, panda.q0)
    np.testing.assert_allclose(
        N_bar @ ((phi - qdd) + 5.0 * -v), -N_bar @ np.linalg.solve(H, tau_o), atol=1e-9
    )


@pytest.mark.parametrize("seed", SEEDS[:3])
def test_under_virtual_forces_the_task_error_obeys_the_undisturbed_equation(panda, seed):
    q, v, ctrl, xd, xdd = near_elbow_setup(panda, seed, "virtual_force")
    result = ctrl.torque(q, v)
    assert result.forces and np.linalg.norm(result.obstacle_torque) > 1.0
    lhs, rhs, _, _, _ = closed_loop_terms(panda, q, v, ctrl, result, xd, xdd)
    assert np.linalg.norm(rhs) > 0.1  # what the same force would do unprojected
    assert np.abs(lhs).max() < 1e-9  # ë + K_v ė + K_p e = 0


def test_the_repulsive_force_is_k_times_the_depth_into_the_influence_zone_along_the_normal(panda):
    ball = robots.Sphere(0.05, position=BALL_CENTRE, name="ball")
    rep = control.ObstacleRepulsion([ball], stiffness=300.0, d_influence=0.15)
    np.testing.assert_allclose(rep.magnitude([0.2, 0.15, 0.1, 0.0, -0.01]), [0, 0, 15, 45, 48])
    state = panda.state(panda.q0)
    forces = rep.forces(state)
    assert [f.pair.body for f in forces] == [ELBOW, "panda_link3_0", "panda_link5_0"]
    np.testing.assert_allclose([f.pair.distance for f in forces], [0.05, 0.1325, 0.1334], atol=1e-4)
    np.testing.assert_allclose([f.magnitude for f in forces], [30.0, 5.25, 4.98], atol=0.02)
    for f in forces:
        np.testing.assert_allclose(f.force, f.magnitude * f.pair.normal)
        # J_oᵀ F_o = |F_o| J_doᵀ, the lecture's J_do = n_oᵀ J_o
        np.testing.assert_allclose(
            f.jacobian.T @ f.force, f.magnitude * f.pair.jacobian, atol=1e-12
        )
    assert forces[0].force[1] < -29.0  # the ball is on +y: the elbow is pushed along −y


# ---------------------------------------------------------------- scenarios on the Panda
@pytest.fixture(scope="module")
def runs(panda):
    """1 s from rest at q0 holding the hand pose, ball 5 cm from the elbow, 1 ms steps."""
    out = {}
    for name, scheme, push in (
        ("virtual", "virtual_force", True),
        ("none", "virtual_force", False),
        ("impedance", "impedance", True),
    ):
        ball = robots.Sphere(0.05, position=BALL_CENTRE, name="ball")
        repulsion = control.ObstacleRepulsion([ball]) if push else None  # k = 300 N/m, 15 cm
        ctrl = control.TorqueController(panda, repulsion=repulsion, scheme=scheme)
        run = control.simulate_torque(ctrl, panda.q0, dt=1e-3, steps=1000)
        d = np.array([elbow_distance(panda, q, ball) for q in run.q[::100]])
        out[name] = (run, d)
    return out


def hand_errors(run):
    return (
        max(r.errors["position"] for r in run.results),
        max(r.errors["orientation"] for r in run.results),
    )


def test_under_virtual_forces_the_elbow_clears_the_ball_while_the_hand_holds_its_pose(panda, runs):
    run, d = runs["virtual"]
    # 0.050 m at rest; 0.071, 0.104, 0.130 m after 0.1, 0.2, 0.3 s; 0.157 m at 1 s.
    np.testing.assert_allclose(d[[0, 1, 2, 3, 10]], [0.050, 0.071, 0.104, 0.130, 0.157], atol=1e-3)
    assert np.all(np.diff(d) > 0) and d[-1] > 0.15  # out of the 15 cm influence zone
    position, orientation = hand_errors(run)
    assert position < 3e-5 and orientation < 4e-5  # measured 2.7e-5 m and 3.1e-5 rad
    assert run.results[-1].errors["position"] < 1e-6
    assert panda.within_limits(run.q[-1]) and np.abs(run.v).max() < panda.velocity_limit[0]
    assert abs(run.q[-1][0] - panda.q0[0]) > 0.4  # the arm swung its elbow round (joint 1)


def test_without_the_virtual_force_the_elbow_stays_5_cm_from_the_ball(runs):
    run, d = runs["none"]
    np.testing.assert_allclose(d, 0.05, atol=1e-6)
    assert np.ptp(d) < 1e-12  # not a micron of motion
    position, orientation = hand_errors(run)
    assert position < 1e-12 and orientation < 1e-12
    assert np.abs(run.v).max() < 1e-12


def test_under_impedance_control_the_elbow_clears_the_ball_and_the_hand_yields_a_little(runs):
    run, d = runs["impedance"]
    np.testing.assert_allclose(d[[0, 1, 2, 3, 10]], [0.050, 0.071, 0.104, 0.130, 0.157], atol=1e-3)
    position, orientation = hand_errors(run)
    # measured: 1.2 mm and 0.027 rad at most, 1e-5 m and 2.4e-4 rad once the force is gone
    assert 5e-4 < position < 2e-3 and 0.01 < orientation < 0.04
    virtual_position, _ = hand_errors(runs["virtual"][0])
    assert position > 30 * virtual_position
    assert run.results[-1].errors["position"] < 2e-5


def test_the_virtual_force_schemes_residual_hand_error_is_integration_error_and_halves_with_dt(
    panda,
):
    errors = []
    for dt in (1e-3, 5e-4):
        ball = robots.Sphere(0.05, position=BALL_CENTRE)
        ctrl = control.TorqueController(panda, repulsion=control.ObstacleRepulsion([ball]))
        run = control.simulate_torque(ctrl, panda.q0, dt=dt, steps=round(0.2 / dt))
        errors.append(hand_errors(run)[0])
    assert 1.8 < errors[0] / errors[1] < 2.2


# ---------------------------------------------------------------- bad input
def test_an_unknown_frame_or_body_is_refused_at_construction(panda):
    with pytest.raises(robots.UnknownFrameError, match="close matches: panda_hand_tcp"):
        control.TorqueController(panda, frame="panda_hand_tpc")
    rep = control.ObstacleRepulsion([robots.Sphere(0.1)], bodies=["panda_link4"])
    with pytest.raises(robots.UnknownFrameError, match="no geometry 'panda_link4'"):
        control.TorqueController(panda, repulsion=rep)


def test_a_nan_target_is_refused_and_the_old_target_is_kept(panda):
    ctrl = control.TorqueController(panda, target=[0.3, 0.0, 0.5])
    with pytest.raises(tasks.InvalidTargetError, match="non-finite"):
        ctrl.set_target([0.3, math.nan, 0.5])
    with pytest.raises(tasks.InvalidTargetError, match="velocity has a non-finite entry nan"):
        ctrl.set_target([0.3, 0.1, 0.5], velocity=[0, 0, math.nan])
    with pytest.raises(tasks.InvalidTargetError, match=r"must have 3 \(linear\) or 6"):
        ctrl.set_target([0.3, 0.1, 0.5], acceleration=np.zeros(4))
    np.testing.assert_array_equal(ctrl.target.translation, [0.3, 0.0, 0.5])
    with pytest.raises(tasks.InvalidTargetError):
        control.TorqueController(panda, target=np.full((4, 4), math.nan))


def test_a_wrong_size_q_or_v_is_refused_before_anything_is_computed(panda):
    ctrl = control.TorqueController(panda)
    state = panda.state(panda.q0)
    with pytest.raises(robots.InvalidConfigurationError, match="panda: q has length 6, expected 7"):
        ctrl.torque(np.zeros(6), np.zeros(7))
    with pytest.raises(robots.InvalidConfigurationError, match="panda: v has length 8, expected 7"):
        ctrl.torque(panda.q0, np.zeros(8))
    with pytest.raises(robots.InvalidConfigurationError, match="v has a non-finite entry nan"):
        ctrl.torque(panda.q0, [math.nan] * 7)
    assert ctrl.target is None  # no target latched
    assert state.mass_matrix().shape == (7, 7)  # the caller's state is still live
    with pytest.raises(robots.InvalidConfigurationError, match="v has length 3"):
        control.simulate_torque(ctrl, panda.q0, np.zeros(3), steps=1)


def test_negative_gains_and_unknown_options_are_refused_and_change_nothing(panda):
    with pytest.raises(InvalidOptionError, match=r"K_p \(1/s²\) must be ≥ 0"):
        control.TorqueController(panda, K_p=-1.0)
    with pytest.raises(InvalidOptionError, match=r"K_v \(1/s\) must be a scalar, \(6,\)"):
        control.TorqueController(panda, K_v=[1.0, 2.0])
    with pytest.raises(InvalidOptionError, match="unknown scheme 'potential'"):
        control.TorqueController(panda, scheme="potential")
    with pytest.raises(InvalidOptionError, match=r"stiffness \(N/m\) must be finite and ≥ 0"):
        control.ObstacleRepulsion([], stiffness=-5.0)
    with pytest.raises(InvalidOptionError, match=r"d_influence \(m\) must be finite and > 0"):
        control.ObstacleRepulsion([], d_influence=0.0)
    with pytest.raises(InvalidOptionError, match=r"not an hqp\.robots\.Obstacle"):
        control.ObstacleRepulsion([(0.0, 0.0, 0.0)])
    ctrl = control.TorqueController(panda, mode="position", K_p=[1.0, 2.0, 3.0])
    with pytest.raises(InvalidOptionError, match=r"null_damping \(1/s\) must be ≥ 0"):
        ctrl.configure(null_damping=-1.0)
    with pytest.raises(InvalidOptionError, match=r"K_p \(1/s²\) must be a scalar, \(6,\)"):
        ctrl.configure(mode="pose")  # the 3 position gains do not fit 6 rows
    assert ctrl.options.mode == "position" and ctrl.options.null_damping == 10.0
    assert ctrl.torque(panda.q0, np.zeros(7)).errors.keys() == {"position", "velocity"}
    with pytest.raises(InvalidOptionError, match="steps must be ≥ 0"):
        control.simulate_torque(ctrl, panda.q0, steps=-1)
    with pytest.raises(InvalidOptionError, match="dt must be finite and > 0"):
        control.simulate_torque(ctrl, panda.q0, dt=0.0, steps=1)
