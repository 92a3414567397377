"""The browser demo in-process: a real viser server, no browser, driven through ``App``'s methods.

The app's public methods are what the page's callbacks call (``set_target`` is a
gizmo drag, ``set_parameter`` a slider, ``apply_preset`` a preset button, ...):
each queues a command that the next tick applies. One test at the end checks
that viser's own handler for a browser's drag messages reaches the same path.
Ticks are driven by hand (``start_loop=False``) except in the loop-thread tests.
"""

from __future__ import annotations

import asyncio
import csv
import io
import itertools
import math
import threading
import time

import numpy as np
import pinocchio as pin
import pytest
import viser
from viser import _messages

import hqp
from hqp.demos import FORMULATIONS, SCENES, App, build_app
from hqp.demos.panel import DOWN, NOT_IN_FORCE, UP
from hqp.demos.readouts import ERROR_FLOOR
from hqp.demos.view import DANGER, SAFE, TARGET_OK, TARGET_WARNING

FAKE_CLIENT = 0  # no browser: the messages come from a client id viser does not know


@pytest.fixture()
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture()
def make_app(server):
    apps = []

    def make(scene="panda", **kwargs):
        kwargs.setdefault("start_loop", False)
        kwargs.setdefault("preload_scenes", False)
        if kwargs["start_loop"]:
            app = build_app(scene, server, **kwargs)
        else:
            # Ticks driven by hand: the app's clock advances one period a tick, as at
            # the real rate. On the wall clock a faster machine makes fewer verdict
            # readouts (every 0.1 s) in the same motion, and the verdicts lag it.
            now = [0.0]
            app = build_app(scene, server, clock=lambda: now[0], **kwargs)
            tick = app.tick

            def tick_in_time(*args, **kw):
                now[0] += 1.0 / app.rate
                return tick(*args, **kw)

            app.tick = tick_in_time
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.stop()


def run(app, ticks):
    """Tick ``ticks`` times; the last result and the smallest distance seen."""
    smallest = math.inf
    result = None
    for _ in range(ticks):
        result = app.tick()
        smallest = min(smallest, result.min_distance)
    return result, smallest


def frame_position(app, frame):
    return app.state().position(frame)


def state_of(app, name):
    return app.verdict(name).state


def beside_the_obstacle(app):
    """The target 2 cm outside the safety distance of obstacle 1's surface."""
    obstacle = app.obstacles[0].obstacle
    c, r = obstacle.position, obstacle.bounding_radius
    return c + np.array([0.0, r + 0.05 + 0.02, 0.0])


# ------------------------------------------------------------------ targets converge
def test_dragging_the_panda_target_brings_the_hand_within_2_mm_and_1_degree(make_app):
    app = make_app("panda")
    goal = np.array([0.45, -0.12, 0.52])
    yaw = pin.utils.rotate("z", 0.4) @ app.scene.targets[0].initial.rotation
    x, y, z, w = pin.Quaternion(yaw).coeffs()
    app.set_target(0, goal, (w, x, y, z))
    assert np.allclose(app.targets[0].gizmo.position, goal)
    run(app, 400)
    hand = app.state().placement(app.scene.robot.ee_frame)
    assert np.linalg.norm(hand.translation - goal) < 2e-3
    assert np.degrees(np.linalg.norm(pin.log3(yaw.T @ hand.rotation))) < 1.0
    assert state_of(app, "tracking") == "met"
    assert tuple(app.targets[0].marker.color) == TARGET_OK


@pytest.mark.parametrize(
    "scene, offset",
    [("planar", (-0.3, 0.25, 0.0)), ("dual_arm", (0.08, 0.1, 0.05))],  # humanoid: below
)
def test_dragging_each_scenes_target_brings_its_frame_within_5_mm(make_app, scene, offset):
    app = make_app(scene)
    target = app.scene.targets[0]
    goal = np.array(target.initial.translation) + np.array(offset)
    app.set_target(0, goal)
    run(app, 500)
    assert np.linalg.norm(frame_position(app, target.task.frame) - goal) < 5e-3


def test_in_the_dual_arm_scene_the_slave_keeps_its_pose_relative_to_the_master_within_5_mm(
    make_app,
):
    app = make_app("dual_arm")
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.1, 0.12, 0.08])
    app.set_target(0, goal)
    result, smallest = run(app, 500)
    assert result.errors["slave"] < 5e-3
    assert result.errors["master"] < 5e-3
    assert smallest >= app.scene.collision_tasks[0].d_safe


def test_an_8_cm_hand_gap_makes_the_slave_give_way_to_self_collision_until_tracking_goes_first(
    make_app,
):
    app = make_app("dual_arm")
    d_safe = app.scene.collision_tasks[0].d_safe
    app.set_parameter("gap", 0.08)  # the slave's hand 8 cm from the master's
    result, smallest = run(app, 300)  # collision over tracking (the default)
    assert smallest >= d_safe
    assert result.errors["slave"] > 0.05  # the slave gives up its relative pose ...
    assert result.errors["master"] < 1e-3  # ... the master keeps its target
    assert app.verdict("slave").state == "gave way"
    assert app.verdict("slave").to == ("self collision",)
    assert app._wanted.warning  # the slave's wanted-pose marker turns amber

    app.apply_preset("tracking over collision")
    result, _ = run(app, 300)
    assert result.errors["slave"] < 2e-3
    assert result.min_distance < 0.0  # the hands' capsules overlap
    assert state_of(app, "self collision") == "broken" and state_of(app, "slave") == "met"


def test_the_humanoid_hand_gives_way_to_balance_and_the_com_turns_red_only_past_1_mm(make_app):
    app = make_app("humanoid")
    start = {f: frame_position(app, f) for f in app.scene.robot.foot_frames}
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.6, 0.0, -0.2])
    app.set_target(0, goal)

    result, _ = run(app, 300)  # balance over tracking (the default)
    state = app.state()
    violation = app.scene.support.violation(state)
    assert violation < 1e-3  # CoM inside the polygon's margin, within the 1 mm tolerance
    assert app._support_nodes.outside is False  # so drawn green, even at 5e-7 m
    assert tuple(app._support_nodes.com.color) == tuple(SAFE)
    assert result.errors["tracking"] > 0.1  # ... so the hand stops more than 10 cm short
    assert app.verdict("tracking").state == "gave way"
    assert "support" in app.verdict("tracking").to
    assert app.verdict("support").state == "active"
    for foot, p in start.items():
        assert np.linalg.norm(state.position(foot) - p) < 1e-3

    app.apply_preset("tracking over balance")
    result, _ = run(app, 350)
    state = app.state()
    assert result.errors["tracking"] < 2e-3
    assert app.scene.support.violation(state) > 0.05  # the CoM left the polygon
    assert app._support_nodes.outside is True  # drawn red
    assert tuple(app._support_nodes.com.color) == tuple(DANGER)
    assert app.verdict("support").state == "broken"
    for foot, p in start.items():
        assert np.linalg.norm(state.position(foot) - p) < 1e-3


# ------------------------------------------------------------------ the lecture's swaps
def test_planar_obstacle_over_tracking_keeps_5_cm_and_tracking_over_obstacle_tracks_to_1_mm(
    make_app,
):
    app = make_app("planar")
    d_safe = app.scene.obstacle_task.d_safe
    app.set_target(0, beside_the_obstacle(app))

    app.apply_preset("obstacle over tracking")
    result, smallest = run(app, 300)
    assert result.order[1] == ("obstacles",)
    assert smallest >= d_safe  # at every tick
    assert result.errors["tracking"] > 0.02  # the link tip cannot get there
    assert app.verdict("tracking").state == "gave way"
    assert app.verdict("tracking").to == ("obstacles",)
    assert app.target_warning and tuple(app.targets[0].marker.color) == TARGET_WARNING
    assert app.targets[0].label.text == "target ⚠ gave way"

    app.apply_preset("tracking over obstacle")
    result, _ = run(app, 300)
    assert result.order[1] == ("tracking",)
    assert result.errors["tracking"] < 1e-3
    assert result.min_distance < d_safe - 0.02
    assert state_of(app, "tracking") == "met" and state_of(app, "obstacles") == "broken"
    assert not app.target_warning and tuple(app.targets[0].marker.color) == TARGET_OK


def test_panda_target_dragged_onto_an_obstacle_is_refused_until_tracking_is_put_first(make_app):
    app = make_app("panda")
    d_safe = app.scene.obstacle_task.d_safe
    obstacle = app.obstacles[0]
    below = np.array([0.5, 0.0, 0.15])  # under the hand, well clear of it
    app.move_obstacle(0, below)
    result, _ = run(app, 100)
    assert np.allclose(obstacle.obstacle.position, below) and result.min_distance > 0.1
    # The target 3 cm above the sphere: the fingers would have to come within d_safe.
    app.set_target(0, below + np.array([0.0, 0.0, obstacle.obstacle.bounding_radius + 0.03]))
    result, smallest = run(app, 300)
    assert smallest >= d_safe  # at every tick
    assert result.errors["tracking"] > 0.02

    app.apply_preset("tracking over obstacle")
    result, _ = run(app, 300)
    assert result.errors["tracking"] < 1e-3
    assert result.min_distance < d_safe - 0.02


def test_lowering_alpha_of_the_successive_backend_trades_obstacle_distance_for_tracking(
    make_app,
):
    app = make_app("planar")
    app.set_target(0, beside_the_obstacle(app))
    app.set_backend("successive")
    outcomes = []
    for alpha in (1.0, 0.5, 0.0):
        app.set_parameter("alpha", alpha)
        result, _ = run(app, 300)
        configured = app.controller.options.alpha
        assert (1.0 if configured is None else configured) == alpha  # None means 1
        assert app.panel.sliders["alpha"].value == alpha
        outcomes.append((result.errors["tracking"], result.min_distance))
    errors, distances = zip(*outcomes, strict=True)
    assert errors[0] > errors[1] > errors[2]  # tracking gets more of its way ...
    assert distances[0] > distances[1] > distances[2]  # ... at the obstacle's expense


def test_the_lecture_formulations_exact_and_redefined_keep_d_safe_and_approximate_comes_closer(
    make_app,
):
    app = make_app("planar")
    d_safe = app.scene.obstacle_task.d_safe
    smallest = {}
    for label, formula in FORMULATIONS.items():
        if formula is None:
            continue
        app.reset()
        app.set_formula(label)
        result, smallest[formula] = run(app, 200)
        assert app.controller.options.obstacle_formula == formula
        assert app.controller.options.backend == "augmented"  # hqp was the backend
        assert result.solution is None  # the lecture-formula path, not a hierarchy solve
    assert smallest["exact"] >= d_safe and smallest["redefined"] >= d_safe
    assert smallest["transition"] >= d_safe
    # "The approximate one meets the obstacle task only partly."
    assert smallest["approximate"] < min(smallest["exact"], smallest["redefined"]) - 0.1
    app.set_formula("stacked levels")  # back: the backend the user had
    app.tick()
    assert app.controller.options.obstacle_formula is None
    assert app.controller.options.backend == "hqp"
    assert not app.errors


def test_with_a_formula_in_force_the_rows_and_backend_are_greyed_and_the_primary_task_named(
    make_app,
):
    app = make_app("panda")
    app.set_formula("exact")
    app.tick()
    panel = app.panel
    assert all(tuple(row.options) == (NOT_IN_FORCE,) for row in panel.rows)
    assert tuple(panel.presets.options) == (NOT_IN_FORCE,)
    assert panel.backend.disabled and panel.solver.disabled
    assert "primary task **tracking**" in panel.backend_note.content
    assert "unused" in panel.backend_note.content
    assert "Formula exact in force" in panel.verdicts.content
    assert panel.order.content.startswith("~~Order")
    app.set_formula(None)
    app.tick()
    assert all(tuple(row.options) == (UP, DOWN) for row in panel.rows)
    assert tuple(panel.presets.options) == tuple(app.scene.presets) and not panel.backend.disabled
    assert panel.backend_note.content.startswith("**hqp**: strict QP cascade")


def test_the_humanoid_offers_no_obstacle_formula_and_refuses_one_keeping_its_support_task(
    make_app,
):
    app = make_app("humanoid")
    assert app.panel.formula is None  # no collision limit in the scene
    app.set_formula("exact")
    app.tick()
    assert app.errors and "has no collision limit" in app.errors[-1]
    assert app.controller.options.obstacle_formula is None
    assert "support" in [n for level in app.last.order for n in level]


def test_raising_lambda_d_m_from_5_to_20_cm_keeps_the_arm_farther_out_and_tracking_further_off(
    make_app,
):
    app = make_app("planar")
    goal = beside_the_obstacle(app)
    app.set_formula("task-priority transition")
    outcome = {}
    for d_m in (0.05, 0.2):
        app.reset()
        app.set_parameter("d_m", d_m)
        app.tick()
        app.set_target(0, goal)
        result, _ = run(app, 300)
        assert app.controller.options.d_m == d_m
        outcome[d_m] = (result.errors["tracking"], result.min_distance)
    assert outcome[0.2][1] > outcome[0.05][1] + 0.05  # λ = 1 out to d_m: more clearance
    assert outcome[0.2][0] > outcome[0.05][0] + 0.1  # ... paid for by the tracking


def test_the_strict_backends_track_a_free_panda_target_to_1_mm_and_the_weighted_ones_compromise(
    make_app,
):
    app = make_app("panda")
    assert tuple(app.panel.backend.options) == hqp.BACKENDS
    for _ in list(app.obstacles):  # projector backends treat obstacles as escape equalities
        app.remove_obstacle()
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.0, -0.1, 0.1])
    app.set_parameter("tracking gain", 5.0)
    error = {}
    for backend in hqp.BACKENDS:
        app.reset()
        app.set_backend(backend)
        app.tick()
        app.set_target(0, goal)
        run(app, 150)
        assert app.controller.options.backend == backend
        error[backend] = float(np.linalg.norm(frame_position(app, app.scene.robot.ee_frame) - goal))
    for strict in ("hqp", "successive", "augmented"):
        assert error[strict] < 1e-3, error
    # The extended Jacobian treats tracking and posture equally; priority_dls weights
    # them 1 : 10: the posture pulls the hand away by centimetres.
    for weighted in ("extended", "dls_extended", "priority_dls"):
        assert error[weighted] > 0.05, error
    assert not app.errors


@pytest.mark.parametrize("scene", list(SCENES))
def test_every_backend_drives_each_scene_from_reset_inside_its_limits(make_app, scene):
    app = make_app(scene)
    robot = app.scene.robot
    names = [task.name for task in app.scene.tasks]
    if app.scene.torque is not None:
        methods = [("virtual_force", None), ("impedance", None)]
    else:
        formulas = [f for f in FORMULATIONS if FORMULATIONS[f]] if scene == "planar" else []
        methods = [(b, None) for b in hqp.BACKENDS] + [("augmented", f) for f in formulas]
    for method, formula in methods:
        if app.scene.torque is not None:
            app.set_scheme(method)
        else:
            app.set_formula(formula)
            app.set_backend(method)
        app.reset()
        for _ in range(40):
            result = app.tick()
            where = f"{scene}, {method}, {formula}, tick {app.ticks}"
            assert np.isfinite(result.q).all() and np.isfinite(result.v).all(), where
            if app.scene.cspace is None:  # the C-space arm turns freely through ±π
                assert robot.within_limits(result.q), where
        assert sorted(result.errors) == sorted(names)
        assert all(np.isfinite(e) and e >= 0.0 for e in result.errors.values())
    assert not app.errors


def test_at_rest_the_panda_obstacles_are_outside_the_escape_zone_so_projector_backends_track(
    make_app,
):
    # Inside d_influence the lecture's escape rows push on every tick, whatever the
    # target: spheres that start inside the zone would push the idle arm into its limits.
    app = make_app("panda")
    assert app.scene.obstacle_task.pairs(app.state()) == []
    for backend in ("successive", "augmented"):
        app.set_backend(backend)
        for formula in ("exact", "redefined space", "approximate"):
            app.set_formula(formula)
            app.reset()
            result, _ = run(app, 300)
            assert result.errors["tracking"] < 2e-3, (backend, formula, result.errors)
        app.set_formula(None)
    assert not app.errors


def test_the_qp_solver_dropdown_switches_the_cascade_solver_and_it_still_tracks(make_app):
    app = make_app("panda")
    other = next(s for s in hqp.installed_solvers() if s != hqp.DEFAULT_SOLVER)
    app.set_solver(other)
    result, _ = run(app, 100)
    assert app.controller.options.solver == other
    assert result.solution.solver == other
    assert app.panel.solver.value == other


# ------------------------------------------------------------------ the ghost
def test_a_ghost_with_the_other_order_reaches_the_target_while_the_main_robot_gives_way(make_app):
    app = make_app("planar")
    d_safe = app.scene.obstacle_task.d_safe
    app.set_target(0, beside_the_obstacle(app))
    app.set_ghost("order: tracking over obstacle")
    result, smallest = run(app, 300)
    ghost = app.ghost
    assert ghost is not None and ghost.stack is not app.scene.stack
    assert smallest >= d_safe and result.errors["tracking"] > 0.02  # main: obstacle first
    assert ghost.last.errors["tracking"] < 5e-3  # ghost: tracking first, same target
    assert ghost.last.min_distance < d_safe - 0.02
    states = {v.name: v.state for v in ghost.verdicts}
    assert states["tracking"] == "met" and states["obstacles"] == "broken"
    assert app.verdict("tracking").state == "gave way"
    assert "Ghost</b> (order: tracking over obstacle)" in app.panel.verdicts.content
    # Both are in the plots: the ghost's tracking error is a dashed series.
    labels = [s["label"] for s in app.panel.plots["errors"].series]
    assert "tracking (ghost)" in labels and "smallest (ghost)" in [
        s["label"] for s in app.panel.plots["distance"].series
    ]
    app.set_ghost(None)
    app.tick()
    assert app.ghost is None and not app.panel.ghost.value


def test_a_successive_ghost_parks_the_panda_at_d_influence_where_hqp_stops_at_d_safe(make_app):
    app = make_app("panda")
    limit = app.scene.obstacle_task
    below = np.array([0.5, 0.0, 0.15])
    app.move_obstacle(0, below)
    r = app.obstacles[0].obstacle.bounding_radius
    app.set_target(0, below + np.array([0.0, 0.0, r + 0.03]))
    app.set_ghost("backend: successive")
    result, _ = run(app, 300)
    assert app.ghost.driver.options.backend == "successive"
    assert limit.d_safe <= result.min_distance < limit.d_safe + 0.01  # hqp: the damper
    assert app.ghost.last.min_distance > limit.d_influence - 0.005  # successive: escape rows
    assert app.ghost.last.errors["tracking"] > 5 * result.errors["tracking"]


# ------------------------------------------------------------------ priorities panel
def test_the_priority_rows_move_a_task_up_and_the_switch_is_blended_over_0_3_s(make_app):
    app = make_app("panda")
    run(app, 50)
    labels = [row.label.split(" ✓")[0].split(" ✗")[0].split(" ·")[0] for row in app.panel.rows]
    assert labels == ["1. joint limits", "2. obstacles", "3. tracking", "4. posture"]
    app.move_row(2, -1)  # row 3 shows "tracking": move it above "obstacles"
    first = app.tick()
    assert first.order == (("joint limits",), ("tracking",), ("obstacles",), ("posture",))
    assert first.blend < 1.0
    assert app.panel.rows[1].label.startswith("2. tracking")
    assert app.panel.rows[2].label.startswith("3. obstacles")
    blends = [first.blend] + [app.tick().blend for _ in range(40)]
    assert blends[-1] == 1.0 and sum(b < 1.0 for b in blends) in (29, 30)  # 0.3 s at 100 Hz
    app.move_row(3, 1)  # the bottom task cannot go lower: nothing changes
    assert app.tick().order == first.order


def test_each_priority_row_shows_met_or_gave_way_with_the_error(make_app):
    app = make_app("planar")
    app.set_target(0, beside_the_obstacle(app))
    run(app, 299)
    app.readout_period = 0.0  # readouts every ~0.1 s of wall time: make the last tick's current
    app.tick()
    rows = {row.label.split(". ", 1)[1].split(" ")[0]: row.label for row in app.panel.rows}
    assert rows["obstacles"].endswith("✓")
    error = app.last.errors["tracking"]
    assert rows["tracking"] == f"3. tracking ✗ {error:.2g}"
    table = app.panel.verdicts.content
    assert 'data-name="tracking" data-state="gave way"' in table
    assert 'data-name="obstacles" data-state="active"' in table
    assert "to obstacles" in table and "(met ≤ 1.0 cm)" in table


def test_a_priority_change_never_makes_the_joint_velocity_jump_more_than_0_05_rad_s(make_app):
    app = make_app("planar")
    app.set_target(0, beside_the_obstacle(app))
    run(app, 200)
    app.apply_preset("tracking over obstacle")
    velocities = [app.tick().v for _ in range(35)]  # the 0.3 s blend and a little after
    jumps = [np.abs(b - a).max() for a, b in itertools.pairwise(velocities)]
    assert max(jumps) < 0.05


# ------------------------------------------------------------------ obstacles, warnings
def test_add_obstacle_adds_a_draggable_sphere_with_its_shells_and_remove_takes_the_last_away(
    make_app, server
):
    app = make_app("panda")
    task = app.scene.obstacle_task
    assert len(task.obstacles) == 2
    for _ in range(3):
        app.add_obstacle()
    app.tick()
    assert len(task.obstacles) == len(app.obstacles) == 5
    newest = app.obstacles[-1]
    r = newest.obstacle.bounding_radius
    assert newest.shells["d_safe"].radius == pytest.approx(r + task.d_safe)
    assert newest.shells["d_influence"].radius == pytest.approx(r + task.d_influence)
    app.move_obstacle(4, (0.3, 0.3, 0.3))
    app.tick()
    assert np.allclose(task.obstacles[-1].position, (0.3, 0.3, 0.3))
    app.remove_obstacle()
    app.tick()
    assert len(task.obstacles) == 4
    assert newest.gizmo.name not in server.scene._handle_from_node_name


def test_a_dragged_obstacle_gets_its_filtered_velocity_and_keeps_none_once_dropped(make_app):
    app = make_app("panda")
    obstacle = app.obstacles[0]
    start = obstacle.obstacle.position
    for k in range(1, 41):  # 0.2 m/s along -y, a browser update every other tick (50 Hz)
        if k % 2 == 0:
            app.move_obstacle(0, start + np.array([0.0, -0.2 * 0.01 * k, 0.0]))
        app.tick()
    v = obstacle.obstacle.velocity
    assert v[1] == pytest.approx(-0.2, rel=0.1) and abs(v[0]) < 1e-9 and abs(v[2]) < 1e-9
    run(app, 60)  # dropped: 0.6 s, seven time constants of the filter
    assert np.array_equal(obstacle.obstacle.velocity, np.zeros(3))


def test_the_target_turns_amber_out_of_reach_and_blue_again_when_brought_back(server):
    # The verdicts are read out every 0.1 s of the app's clock: a clock that
    # follows the ticks (one period each, as at the real rate), or a faster
    # machine makes fewer readouts in the same motion and the verdict lags it.
    now = [0.0]
    app = App(server, "panda", clock=lambda: now[0], preload_scenes=False)

    def run_in_time(ticks):
        for _ in range(ticks):
            now[0] += 1.0 / app.rate
            app.tick()

    try:
        run_in_time(100)
        assert not app.target_warning and tuple(app.targets[0].marker.color) == TARGET_OK
        assert app.targets[0].label.text == "target"
        app.set_target(0, (1.6, 0.0, 0.5))  # the Panda reaches ~0.85 m
        run_in_time(200)
        assert app.verdict("tracking").state == "out of reach"  # not even tracking alone gets it
        assert app.target_warning and tuple(app.targets[0].marker.color) == TARGET_WARNING
        assert app.targets[0].label.text == "target ⚠ out of reach"
        app.set_target(0, app.scene.targets[0].initial.translation)
        run_in_time(300)
        assert not app.target_warning and tuple(app.targets[0].marker.color) == TARGET_OK
    finally:
        app.stop()


def test_a_slow_drag_within_reach_never_turns_the_target_amber_even_though_the_hand_lags(
    make_app,
):
    app = make_app("panda")
    run(app, 50)
    start = np.array(app.targets[0].gizmo.position)
    lags = []
    for step in range(1, 51):  # 10 cm up at 4 cm/s: a 2 mm move every 5 ticks (50 ms)
        app.set_target(0, start + np.array([0.0, 0.0, 0.002 * step]))
        for _ in range(5):
            result = app.tick()
            assert not app.target_warning, f"warned at move {step}"
        lags.append(result.errors["tracking"])
    assert min(lags[25:]) > app.scene.reach_tolerance  # the hand lags by more than 1 cm
    assert app.verdict("tracking").state == "converging"
    result, _ = run(app, 200)  # gain 2/s: 2 s take the lag down by e^-4
    assert result.errors["tracking"] < 1e-3
    assert not app.target_warning


def test_the_closest_point_segments_show_one_segment_per_close_pair_red_below_d_safe(make_app):
    app = make_app("planar")
    app.set_target(0, beside_the_obstacle(app))
    app.apply_preset("tracking over obstacle")
    run(app, 300)
    app.draw()
    pairs = app.scene.obstacle_task.pairs(app.state())
    assert app.segments.visible and app.segments.points.shape == (len(pairs), 2, 3)
    below = [i for i, p in enumerate(pairs) if p.distance <= app.scene.obstacle_task.d_safe]
    assert below and all(tuple(app.segments.colors[i, 0]) == tuple(DANGER) for i in below)


# ------------------------------------------------------------------ pause, step, reset
def test_pause_freezes_the_robot_and_the_plots_step_advances_one_tick_and_reset_restores_q0(
    make_app,
):
    app = make_app("panda")
    app.set_target(0, (0.4, 0.2, 0.5))
    run(app, 20)
    app.set_paused(True)
    app.tick()
    q, samples = app.q, len(app.history)
    assert all(app.tick() is None for _ in range(30)) and np.array_equal(app.q, q)
    assert len(app.history) == samples  # frozen while paused
    app.step_once()
    assert app.tick() is not None and not np.array_equal(app.q, q)
    assert app.tick() is None and app.paused
    app.reset()
    app.tick()
    assert np.array_equal(app.q, app.scene.q0)
    assert np.allclose(app.targets[0].gizmo.position, app.scene.targets[0].initial.translation)


def test_reset_all_puts_back_priorities_backend_parameters_and_removes_the_ghost(make_app):
    app = make_app("planar")
    app.apply_preset("tracking over obstacle")
    app.set_backend("successive")
    app.set_parameter("tracking gain", 7.0)
    app.set_ghost("backend: extended")
    run(app, 5)
    app.reset_all()
    app.tick()
    assert app.scene.stack.names()[1] == ["obstacles"]
    assert app.controller.options.backend == "hqp"
    assert app.scene.tracking[0].gain == 2.0 and app.panel.sliders["tracking gain"].value == 2.0
    assert app.ghost is None and not app.panel.ghost.value


def test_parameter_sliders_reach_the_tasks_the_controller_and_the_shells(make_app):
    app = make_app("panda")
    for key, value in {
        "tracking gain": 4.0, "d_safe": 0.08, "d_influence": 0.3, "obstacle gain": 1.0,
        "damping": 0.2, "d_m": 0.2, "n": 3, "rate": 200, "blend time": 0.5,
        "priority ratio": 50.0, "posture gain": 1.5,
    }.items():  # fmt: skip
        app.set_parameter(key, value)
    app.tick()
    task, avoid = app.scene.targets[0].task, app.scene.obstacle_task
    assert task.gain == 4.0
    assert (avoid.d_safe, avoid.d_influence, avoid.gain) == (0.08, 0.3, 1.0)
    o = app.controller.options
    assert (o.damping, o.d_m, o.n, o.priority_ratio) == (0.2, 0.2, 3.0, 50.0)
    assert app.scene.posture.gain == 1.5
    assert app.controller.dt == pytest.approx(0.005) and app.controller.blend_time == 0.5
    r = app.obstacles[0].obstacle.bounding_radius
    assert app.obstacles[0].shells["d_influence"].radius == pytest.approx(r + 0.3)
    app.set_parameter("d_safe", 0.15)  # above d_influence - 0.01: d_influence is pushed up
    app.set_parameter("d_influence", 0.1)
    app.tick()
    assert avoid.d_safe == 0.15 and avoid.d_influence == pytest.approx(0.16)


# ------------------------------------------------------------------ real time, plots
def test_a_loop_behind_its_rate_integrates_the_measured_period_and_shows_a_banner(server):
    now = [100.0]
    app = App(server, "planar", clock=lambda: now[0], preload_scenes=False)  # a fake clock
    try:
        app.set_rate(500)
        app.tick()
        now[0] += 0.0125
        app.loop_tick()  # the first measured period is the nominal one
        t0 = app.sim_time
        for _ in range(80):  # each tick "takes" 12.5 ms: the loop makes 80 Hz of 500
            now[0] += 0.0125
            app.loop_tick()
        # 80 ticks of 12.5 ms: 1.0 s of motion, not 80 x 2 ms = 0.16 s.
        assert app.sim_time - t0 == pytest.approx(1.0, abs=1e-9)
        assert app.controller.dt == pytest.approx(0.0125)
        snap = app.snapshot()
        assert snap.rate_hz == pytest.approx(80.0) and snap.target_hz == 500.0
        assert 'class="hqp-behind"' in app.panel.verdicts.content
        assert "Loop behind: 80 Hz of 500 Hz" in app.panel.verdicts.content
    finally:
        app.stop()


def test_errors_are_plotted_over_their_tolerance_on_a_log_axis_and_the_solve_axis_is_the_p99(
    make_app,
):
    app = make_app("planar")
    app.set_target(0, beside_the_obstacle(app))
    for _ in range(30):
        run(app, 10)
        app._last_readout = -math.inf  # a readout every 10 ticks (fast in a test)
        app.tick()
    plots = app.panel.plots
    errors = plots["errors"]
    assert errors.scales["y"]["distr"] == 3 and errors.scales["y"]["range"] == (1e-3, 1e3)
    labels = [s["label"] for s in errors.series]
    tracking = np.asarray(errors.data[labels.index("tracking")])
    tol = app.scene.entry("tracking").tolerance
    assert tracking[-1] == pytest.approx(app.history.samples[-1].errors["tracking"] / tol)
    assert np.asarray(errors.data[labels.index("joint limits")]).min() == ERROR_FLOOR
    assert np.all(np.asarray(errors.data[labels.index("tolerance")]) == 1.0)
    assert plots["distance"].scales["y"]["range"] == (-0.05, round(1.25 * 0.3, 3))
    assert plots["rate"].scales["y"]["range"] == (0.0, 120.0)
    solve = [s.solve_ms for s in app.history.samples] + [s.tick_ms for s in app.history.samples]
    top = plots["solve"].scales["y"]["range"][1]
    assert top >= np.percentile(solve, 99) and top <= 5 * max(np.percentile(solve, 99), 1.0)
    assert all(p.legend == {"live": False} for p in plots.handles.values())


def test_the_history_downloads_as_csv_with_every_entry_and_the_ghosts_columns(make_app):
    app = make_app("planar")
    app.set_ghost("order: tracking over obstacle")
    for _ in range(5):
        run(app, 5)
        app._last_readout = -math.inf
        app.tick()
    rows = list(csv.reader(io.StringIO(app.history_csv())))
    header = rows[0]
    assert header[:5] == ["t_s", "joint limits", "obstacles", "tracking", "posture"]
    assert "tracking (ghost)" in header and "min_distance_m (ghost)" in header
    assert len(rows) - 1 == len(app.history) >= 5
    last = dict(zip(header, rows[-1], strict=True))
    assert float(last["tracking"]) == pytest.approx(
        app.history.samples[-1].errors["tracking"], rel=1e-5
    )


# ------------------------------------------------------------------ URL state, scenes
def test_the_url_state_names_scene_backend_order_and_ghost_and_applying_one_restores_them(
    make_app,
):
    app = make_app("panda")
    app.tick()
    assert app.url_state() == "scene=panda&backend=hqp&order=obstacle+over+tracking"
    app.apply_url_state("?scene=humanoid&backend=successive&order=tracking+over+balance"
                        "&ghost=backend%3A+hqp")  # fmt: skip
    app.tick()
    app.tick()
    assert app.scene.name == "humanoid"
    assert app.controller.options.backend == "successive"
    assert app.scene.stack.names()[2] == ["tracking"]
    assert app.ghost is not None and app.ghost.mode == "backend: hqp"
    state = app.url_state()
    assert state == (
        "scene=humanoid&backend=successive&order=tracking+over+balance&ghost=backend%3A+hqp"
    )
    app._readouts()
    assert (
        app.panel.link.value == state
        and f'data-state="{state}"'.replace("&", "&amp;") in app.panel.client.content
    )


def test_the_scene_dropdown_replaces_robot_panel_and_scene_nodes(make_app, server):
    app = make_app("panda")
    assert tuple(app.panel.scene.options) == tuple(SCENES)
    old_nodes = [n for n in server.scene._handle_from_node_name if n.startswith("/hqp/panda")]
    assert old_nodes
    app.switch_scene("planar")
    assert app.scene.name == "planar" and app.scene.robot.nq == 4
    assert not any(n.startswith("/hqp/panda") for n in server.scene._handle_from_node_name)
    assert len(app.panel.rows) == 4 and app.panel.rows[2].label.startswith("3. tracking")
    result, _ = run(app, 10)
    assert result.q.shape == (4,)
    app.switch_scene("humanoid")
    assert app.scene.robot.nv == 35 and run(app, 3)[0].q.shape == (36,)


def test_a_command_queued_for_the_old_scene_is_dropped_after_a_switch(make_app):
    app = make_app("panda")
    app.set_parameter("tracking gain", 7.0)  # queued, not yet applied
    app.switch_scene("planar")
    app.tick()
    assert app.scene.targets[0].task.gain == 2.0
    assert not app.errors


def test_a_stack_file_starts_as_its_own_scene_with_its_gizmo_presets_and_motions(
    make_app, tmp_path
):
    path = tmp_path / "arm.yaml"
    path.write_text(
        "hqp_stack: 1\nname: arm\nrobot: {preset: planar, options: {n: 3}}\n"
        "obstacles:\n  ball: {shape: sphere, radius: 0.1, position: [0.9, 0.5, 0.0],\n"
        "         motion: {type: periodic, amplitude: [0.0, 0.2, 0.0], frequency: 0.5}}\n"
        "tasks:\n  avoid: {type: obstacle_limit, obstacles: [ball], d_safe: 0.05,"
        " d_influence: 0.2}\n"
        "  tip: {type: frame, frame: ee, mode: position, mask: [true, true, false],"
        " target: {position: [1.0, 0.6, 0.0]}}\n"
        "  posture: {type: posture, target: start}\n"
        "stack: avoid / tip / posture\n"
        "presets:\n  safe: avoid / tip / posture\n  reach: tip / avoid / posture\n"
        "view: {title: My arm, planar: true, top_view: true, gizmos: [{task: tip, planar: true}]}\n"
    )
    app = make_app(stack=path)
    assert app.scene.name == "file: arm" and app.panel.scene.value == "file: arm"
    assert "file: arm" in app.panel.scene.options and app.scene.title == "My arm"
    assert list(app.scene.presets) == ["safe", "reach"] and len(app.targets) == 1
    ball = app.scene.obstacles[0]
    y0 = ball.position[1]
    run(app, 50)  # the file's motion moves the ball (0.5 s of a 2 s period)
    assert abs(ball.position[1] - y0) > 0.1 and ball.moving
    app.apply_preset("reach")
    app.tick()
    assert app.scene.stack.names()[0] == ["tip"]


# ------------------------------------------------------------------ the lecture's other scenes
def test_the_skier_leans_only_to_the_skis_margin_and_with_the_swap_leans_out(make_app):
    app = make_app("skiing")
    past = []
    for _ in range(350):  # 3.5 s: two peaks of a 0.25 rad lean (4 s period)
        app.tick()
        past.append(-float(np.min(app.scene.support.slack(app.state()))))
    assert max(past) < 1e-3  # the CoM never past the margin by more than 1 mm
    ghost_app = make_app("skiing")
    ghost_app.apply_preset("inclination over stability")
    outside = []
    for _ in range(350):
        ghost_app.tick()
        outside.append(ghost_app.scene.support.violation(ghost_app.state()))
    assert max(outside) > 0.02  # it leans out by centimetres


def test_the_quadrupeds_lean_gives_way_to_the_stance_triangle_until_it_is_put_first(make_app):
    app = make_app("legged")
    app.set_target(0, app.scene.targets[0].initial.translation + np.array([0.1, 0.1, 0.0]))
    result, _ = run(app, 300)
    assert result.errors["support"] < 1e-9 and result.errors["body lean"] > 0.1
    assert app.verdict("body lean").state == "gave way" and "support" in app.verdict("body lean").to
    app.apply_preset("lean over balance")
    result, _ = run(app, 400)
    assert result.errors["body lean"] < 2e-3 and result.errors["support"] > 0.1
    assert app.verdict("support").state == "broken"
    assert max(result.errors[f"{f} held"] for f in app.scene.robot.foot_frames[1:]) < 1e-3


def test_virtual_forces_keep_the_hand_where_impedance_lets_it_yield(make_app):
    app = make_app("torque")
    assert app.driver.kind == "torque" and app.panel.scheme.value == "virtual_force"
    app.set_ghost("scheme: impedance")
    worst, ghost_worst = 0.0, 0.0
    for _ in range(150):
        result = app.tick()
        worst = max(worst, result.errors["tracking"])
        ghost_worst = max(ghost_worst, app.ghost.last.errors["tracking"])
    assert worst < 1e-3  # the obstacle torque acts in the null space: the hand holds
    assert ghost_worst > 5e-3  # the same push as an external force: the hand yields
    assert result.min_distance > 0.1  # the elbow was pushed away (from 5 cm)
    assert {v.name: v.state for v in app.ghost.verdicts}["tracking"] in ("gave way", "met")


def test_the_cspace_arm_follows_its_plan_to_b_while_going_straight_stalls_at_the_obstacle(
    make_app,
):
    app = make_app("cspace")
    setup = app.scene.cspace
    setup.plan_to("B", app.q, wait=True)  # what "Plan to B" does, in this thread
    assert setup.path.found and "planned to B" in setup.message
    result, smallest = run(app, 650)
    wrapped = (app.q + np.pi) % (2 * np.pi) - np.pi
    assert np.allclose(wrapped, setup.goals["B"], atol=0.02)
    assert smallest >= app.scene.obstacle_task.d_safe
    app.draw()
    assert app._map.image is not None and app._map.path.visible

    app.reset()
    app.press("Straight to B")
    result, _ = run(app, 400)
    assert result.errors["path"] > 1.0  # it stalls in front of the obstacle
    assert app.verdict("path").state == "gave way" and app.verdict("path").to == ("obstacles",)


# ------------------------------------------------------------------ viser's own handlers
def test_viser_s_handler_for_a_browser_drag_reaches_the_same_command_as_set_target(
    make_app, server
):
    app = make_app("panda")
    gizmo = app.targets[0].gizmo
    goal = (0.45, -0.1, 0.5)
    ws = server._websock_server  # the handler viser runs for a browser's messages

    async def deliver():
        wxyz = tuple(float(v) for v in gizmo.wxyz)
        for message in (
            _messages.TransformControlsDragStartMessage(name=gizmo.name),
            _messages.TransformControlsUpdateMessage(name=gizmo.name, wxyz=wxyz, position=goal),
            _messages.TransformControlsDragEndMessage(name=gizmo.name),
        ):
            await ws._handle_incoming_message(FAKE_CLIENT, message)

    asyncio.run_coroutine_threadsafe(deliver(), server.get_event_loop()).result(timeout=5)
    app.tick()
    assert np.allclose(app.scene.targets[0].task.target.translation, goal)


# ------------------------------------------------------------------ the loop thread
def test_with_5_obstacles_the_loop_thread_ticks_the_panda_and_the_panel_shows_the_measured_rate(
    make_app,
):
    # Liveness and wiring only: the schedule is checked on a fake clock in
    # test_demo_loop.py, and the rate this machine holds is measured by
    # benchmarks/bench_demo_rate.py and `hqp demo --measure` (figures in docs/demo.md).
    app = make_app("panda", start_loop=True, obstacles=5, animate=True)
    assert len(app.scene.obstacle_task.obstacles) == 5
    deadline = time.monotonic() + 10.0
    while app.stats.snapshot().ticks < 50 and time.monotonic() < deadline:
        time.sleep(0.05)
    snap = app.snapshot()
    assert snap.ticks >= 50, f"the loop thread ran {snap.ticks} ticks in 10 s"
    assert snap.target_hz == 100.0 and snap.rate_hz > 0.0
    assert app.running and not app.errors
    # The control thread refreshes the panel's status at 10 Hz with what it measured.
    deadline = time.monotonic() + 2.0
    while "Hz (target 100)" not in app.panel.status.content and time.monotonic() < deadline:
        time.sleep(0.02)
    assert "Hz (target 100) · tick p50" in app.panel.status.content


def test_target_drags_from_another_thread_while_the_loop_runs_end_at_the_last_pose(make_app):
    app = make_app("panda", start_loop=True)
    path = [np.array([0.45, -0.2 + 0.4 * k / 50, 0.45]) for k in range(51)]
    worker = threading.Thread(target=lambda: [app.set_target(0, p) for p in path])
    worker.start()
    worker.join(10)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        if np.allclose(app.scene.targets[0].task.target.translation, path[-1]):
            break
        time.sleep(0.01)
    assert np.allclose(app.scene.targets[0].task.target.translation, path[-1])
    assert app.running and not app.errors


def test_stop_ends_the_control_thread_within_a_second(make_app):
    app = make_app("planar", start_loop=True)
    time.sleep(0.1)
    t0 = time.monotonic()
    app.stop()
    assert not app.running and time.monotonic() - t0 < 1.0
    ticks = app.ticks
    time.sleep(0.05)
    assert app.ticks == ticks
