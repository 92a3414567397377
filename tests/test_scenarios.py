"""The scenarios of hqp.scenarios: the lecture examples the older tests did not cover, and the API.

The lecture examples that tests/test_tasks_scenarios.py checks run through
these same objects; here: the α-blend sweep, CoM + tracking's three panels,
the quadruped's swing foot, the classic potential field's local minimum, the
torque-level schemes, the metrics, the seeds and the refusals.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hqp
import hqp.scenarios as scenarios
from hqp.errors import InvalidOptionError, UnknownBackendError, UnknownSolverError
from hqp.scenarios import Trace, summarise
from hqp.scenarios.figures import FIGURES
from hqp.scenarios.planning import B, wrapped


def test_every_lecture_example_is_registered_in_the_lectures_order():
    assert scenarios.available_scenarios() == (
        "priority_swap",
        "alpha_blend",
        "priority_switch",
        "priority_swap_panda",
        "obstacle_strategies",
        "com_tracking",
        "skiing",
        "quadruped",
        "two_arms",
        "master_slave",
        "cspace_planning",
        "torque_obstacle",
    )
    for name in scenarios.available_scenarios():
        sc = scenarios.get(name)
        assert sc.lecture and sc.title and sc.perturbation
        assert set(sc.backends) <= set(hqp.BACKENDS)
        assert name in FIGURES


def test_lowering_alpha_trades_the_obstacle_distance_for_tracking():
    # Obstacle over tracking with the successive backend's (I − α J⁺J): α = 1 keeps the
    # ball far and gives up tracking, α = 0 adds the two velocities and runs into it.
    runs = {a: scenarios.get("alpha_blend").run(alpha=a) for a in (1.0, 0.5, 0.0)}
    err = {a: r.metrics["error_max[tracking]"] for a, r in runs.items()}
    d = {a: r.metrics["min_distance"] for a, r in runs.items()}
    assert err[1.0] > err[0.5] > err[0.0]
    assert d[1.0] > d[0.5] > d[0.0]
    assert err[1.0] == pytest.approx(1.054, abs=0.01) and d[1.0] == pytest.approx(0.225, abs=0.01)
    assert d[0.5] < 0.0 and d[0.0] == pytest.approx(-0.088, abs=0.01)  # into the ball
    assert all(r.backend == "successive" for r in runs.values())


def test_the_three_com_and_tracking_panels_reach_fall_out_or_compromise():
    runs = {
        o: scenarios.get("com_tracking").run(order=o)
        for o in ("tracking_first", "com_first", "one_level")
    }
    hand = {o: r.trace.errors["hand"][-1] for o, r in runs.items()}
    past = {o: r.trace.series["past_margin"].max() for o, r in runs.items()}
    assert hand["tracking_first"] < 0.01 and past["tracking_first"] > 0.2  # reaches, falls
    assert hand["com_first"] > 0.3 and past["com_first"] < 1e-6  # balanced, short
    # one level: the compromise of the extended Jacobian, between the two
    assert hand["tracking_first"] < hand["one_level"] < hand["com_first"]
    assert past["com_first"] < past["one_level"] < past["tracking_first"]
    assert hand["one_level"] == pytest.approx(0.242, abs=0.005)
    assert past["one_level"] == pytest.approx(0.059, abs=0.005)


def test_the_quadruped_moves_its_com_into_the_stance_triangle_only_with_the_support_limit():
    # solo12 stands with its CoM on the diagonal FR-HL, the edge of the stance triangle
    # once the front-left foot lifts: 2 cm past the 2 cm margin.
    runs = {o: scenarios.get("quadruped").run(order=o) for o in ("support_first", "no_support")}
    for order, run in runs.items():
        trace = run.trace
        assert trace.series["past_margin"][0] == pytest.approx(0.019, abs=2e-3)
        assert trace.series["swing"][-1][2] == pytest.approx(0.079, abs=1e-3)  # lifted 6 cm
        assert trace.errors["swing foot"][-1] < 1e-3, order
        for foot in ("FR_FOOT", "HR_FOOT", "HL_FOOT"):
            assert trace.errors[foot].max() < 1e-3  # the stance feet stay put
    balanced = runs["support_first"].trace
    late = balanced.t >= 0.5
    assert balanced.series["past_margin"][late].max() < 1e-3  # inside the margin
    falling = runs["no_support"].trace
    # without the reflex the CoM stays on the edge, just outside the triangle
    assert falling.series["past_margin"][-1] > falling.info["margin"]


def test_the_classic_potential_field_stops_in_a_local_minimum_in_front_of_the_band():
    run = scenarios.get("cspace_planning").run(method="potential_field")
    trace = run.trace
    assert run.backend is None  # an off-line descent: no controller
    assert trace.info["reason"] == "local_minimum"
    q_end = trace.q[-1]
    assert q_end[0] == pytest.approx(-1.075, abs=0.01)  # short of the C-obstacle band
    assert q_end[1] == pytest.approx(-0.5, abs=0.01)  # q2 went where B is
    assert run.metrics["goal_error_final"] == pytest.approx(2.27, abs=0.02)  # far from B
    assert np.linalg.norm(trace.info["gradient_end"]) < 2e-3  # attraction and repulsion cancel
    assert trace.series["potential"][-1] < trace.series["potential"][0]
    assert run.metrics["min_distance"] > 0.06  # it never touched the clearance zone


def test_the_wavefront_path_reaches_b_where_the_online_controller_stalls():
    online = scenarios.get("cspace_planning").run(method="online")
    planned = scenarios.get("cspace_planning").run(method="wavefront")
    assert online.metrics["goal_error_final"] == pytest.approx(1.94, abs=0.01)
    assert planned.metrics["reached"] == 1.0
    assert np.linalg.norm(wrapped(planned.trace.q[-1] - B)) < 1e-3
    assert planned.metrics["min_distance"] == pytest.approx(0.130, abs=2e-3)
    assert planned.trace.info["path_found"] and planned.metrics["path_length"] == pytest.approx(
        4.010, abs=1e-3
    )


def test_at_the_torque_level_virtual_forces_clear_the_elbow_and_hold_the_hand_impedance_yields():
    runs = {
        s: scenarios.get("torque_obstacle").run(scheme=s, steps=120)
        for s in ("virtual_force", "impedance", "none")
    }
    elbow = {s: r.trace.series["elbow"] for s, r in runs.items()}
    np.testing.assert_allclose(
        elbow["virtual_force"][[0, 50, 100]], [0.05, 0.056, 0.071], atol=1e-3
    )
    np.testing.assert_allclose(elbow["none"], 0.05, atol=1e-6)
    hand = {s: r.metrics["error_max[position]"] for s, r in runs.items()}
    assert hand["virtual_force"] < 3e-5  # N̄ᵀ keeps the force off the hand
    assert 5e-4 < hand["impedance"] < 2e-3  # the hand yields like an impedance
    assert runs["none"].metrics["velocity_peak"] < 1e-12
    assert all(r.backend is None for r in runs.values())


# ---------------------------------------------------------------------- seeds
def test_a_seed_perturbs_the_example_reproducibly_and_no_seed_is_the_example_as_stated():
    sc = scenarios.get("priority_swap")
    nominal = sc.run(steps=40, settle=20)
    again = sc.run(steps=40, settle=20, seed=3)
    same = sc.run(steps=40, settle=20, seed=3)
    other = sc.run(steps=40, settle=20, seed=4)
    assert nominal.seed is None and again.seed == 3
    np.testing.assert_array_equal(again.trace.q, same.trace.q)
    assert {k: v for k, v in again.metrics.items() if "solve_time" not in k} == {
        k: v for k, v in same.metrics.items() if "solve_time" not in k
    }
    ball = lambda run: run.trace.info["ball"][0]  # noqa: E731
    np.testing.assert_array_equal(ball(nominal), [1.2, 0.0, 0.0])
    assert 0.0 < np.linalg.norm(ball(again) - ball(nominal)) < 0.1
    assert ball(again)[2] == 0.0  # the planar arm's plane
    assert not np.array_equal(ball(again), ball(other))


# ---------------------------------------------------------------------- metrics
def test_the_metrics_of_a_trace_are_its_errors_distances_limits_jumps_and_times():
    t = np.arange(4) * 0.01
    trace = Trace(
        t=t,
        q=np.array([[0.0, 0.0], [0.5, 0.0], [1.2, 0.0], [0.9, -1.1]]),
        v=np.array([[1.0, 0.0], [1.0, 0.0], [-2.0, 0.0], [0.0, 0.0]]),
        v_before=np.zeros(2),
        errors={
            "ee": np.array([0.3, 0.2, 0.1, 0.05]),
            "ball": np.array([0.0, 0.01, 0.0, 0.02]),
            "joint limits": np.zeros(4),
        },
        kinds={"ee": "task", "ball": "collision", "joint limits": "limit"},
        min_distance=np.array([0.2, 0.04, math.inf, 0.03]),
        solve_time=np.array([1e-3, 2e-3, 3e-3, 4e-3]),
        position_lower=np.array([-1.0, -1.0]),
        position_upper=np.array([1.0, 1.0]),
        limited=np.array([True, True]),
        velocity_limit=np.array([2.0, np.inf]),
    )
    m = summarise(trace)
    assert m["ticks"] == 4 and m["recorded_time"] == pytest.approx(0.03)
    assert (m["error_final[ee]"], m["error_max[ee]"]) == (0.05, 0.3)
    assert m["error_mean[ee]"] == pytest.approx(0.1625)
    assert m["violation_max[ball]"] == 0.02 and m["violation_ticks[ball]"] == 2
    assert m["safety_violation_max"] == 0.02 and m["safety_violation_ticks"] == 2
    assert m["min_distance"] == 0.03
    assert m["joint_limit_violation_max"] == pytest.approx(0.2)  # q = 1.2 past 1.0
    assert m["joint_limit_violation_ticks"] == 2  # and q2 = -1.1
    assert m["velocity_peak"] == 2.0 and m["velocity_limit_ratio"] == 1.0
    assert m["velocity_jump_max"] == 3.0  # from +1 to -2 rad/s
    assert m["solve_time_max"] == 4e-3 and m["solve_time_mean"] == pytest.approx(2.5e-3)
    assert set(scenarios.TIMING_METRICS) <= set(m)


# ---------------------------------------------------------------------- refusals
def test_unknown_names_and_bad_values_are_refused_with_what_is_wrong():
    with pytest.raises(scenarios.UnknownScenarioError, match=r"did you mean 'priority_swap'"):
        scenarios.get("priority_swp")
    assert issubclass(scenarios.UnknownScenarioError, ValueError)
    sc = scenarios.get("priority_swap")
    with pytest.raises(InvalidOptionError, match=r"no parameter 'alpha'; it takes \['order'"):
        sc.run(alpha=0.5)
    with pytest.raises(InvalidOptionError, match=r"'order' must be one of \['obstacle_first'"):
        sc.run(order="sideways")
    with pytest.raises(InvalidOptionError, match=r"'steps' must be a finite integer, got 2\.5"):
        sc.run(steps=2.5)
    with pytest.raises(UnknownBackendError, match="unknown backend 'qp'"):
        sc.run(backend="qp")
    with pytest.raises(
        InvalidOptionError, match=r"runs under backends \['successive'\], not 'hqp'"
    ):
        scenarios.get("alpha_blend").run(backend="hqp")
    with pytest.raises(
        InvalidOptionError, match="solver applies to backend 'hqp', not 'augmented'"
    ):
        sc.run(backend="augmented", solver="daqp")
    with pytest.raises(UnknownSolverError, match="'nosuch' is not available"):
        sc.run(solver="nosuch")
    with pytest.raises(InvalidOptionError, match="uses no backend"):
        scenarios.get("torque_obstacle").run(backend="hqp")
    with pytest.raises(InvalidOptionError, match="seed must be an integer"):
        sc.run(seed=1.5)
