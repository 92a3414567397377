"""The browser demo in-process: a real viser server, no browser.

Gizmo drags are injected as the client's messages (drag start / update / end), so
viser's own handler sets the handle's pose and runs the app's ``on_update`` callback,
exactly as for a mouse drag; GUI inputs are set through their handles' ``.value``,
which runs their callbacks. Ticks are driven by hand (``start_loop=False``) except
in the loop-thread tests.
"""

from __future__ import annotations

import asyncio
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
from hqp.demos import FORMULATIONS, SCENES, build_app
from hqp.demos.app import ADD_OBSTACLE, DOWN, REMOVE_OBSTACLE, RESET, STEP, UP
from hqp.demos.view import TARGET_OK, TARGET_WARNING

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
        app = build_app(scene, server, **kwargs)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.stop()


def drag_gizmo(server, gizmo, position, wxyz=None):
    """Deliver a client's drag of ``gizmo`` to ``position``: start, update, end, in order."""
    wxyz = tuple(float(v) for v in (gizmo.wxyz if wxyz is None else wxyz))
    position = tuple(float(v) for v in position)
    ws = server._websock_server  # the handler viser runs for a browser's messages

    async def deliver():
        for message in (
            _messages.TransformControlsDragStartMessage(name=gizmo.name),
            _messages.TransformControlsUpdateMessage(name=gizmo.name, wxyz=wxyz, position=position),
            _messages.TransformControlsDragEndMessage(name=gizmo.name),
        ):
            await ws._handle_incoming_message(FAKE_CLIENT, message)

    asyncio.run_coroutine_threadsafe(deliver(), server.get_event_loop()).result(timeout=5)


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


# ------------------------------------------------------------------ targets converge
def test_dragging_the_panda_target_gizmo_brings_the_hand_within_2_mm_and_1_degree(make_app, server):
    app = make_app("panda")
    gizmo = app.targets[0].gizmo
    goal = np.array([0.45, -0.12, 0.52])
    yaw = pin.utils.rotate("z", 0.4) @ app.scene.targets[0].initial.rotation
    x, y, z, w = pin.Quaternion(yaw).coeffs()
    drag_gizmo(server, gizmo, goal, (w, x, y, z))
    assert np.allclose(gizmo.position, goal)
    run(app, 400)
    hand = app.state().placement(app.scene.robot.ee_frame)
    assert np.linalg.norm(hand.translation - goal) < 2e-3
    assert np.degrees(np.linalg.norm(pin.log3(yaw.T @ hand.rotation))) < 1.0


@pytest.mark.parametrize(
    "scene, offset",
    [("planar", (-0.3, 0.25, 0.0)), ("dual_arm", (0.08, 0.1, 0.05))],  # humanoid: below
)
def test_dragging_each_scenes_target_brings_its_frame_within_5_mm(make_app, server, scene, offset):
    app = make_app(scene)
    target = app.scene.targets[0]
    goal = np.array(target.initial.translation) + np.array(offset)
    drag_gizmo(server, app.targets[0].gizmo, goal)
    run(app, 500)
    assert np.linalg.norm(frame_position(app, target.task.frame) - goal) < 5e-3


def test_in_the_dual_arm_scene_the_slave_keeps_its_pose_relative_to_the_master_within_5_mm(
    make_app, server
):
    app = make_app("dual_arm")
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.1, 0.12, 0.08])
    drag_gizmo(server, app.targets[0].gizmo, goal)
    result, smallest = run(app, 500)
    assert result.errors["slave"] < 5e-3
    assert result.errors["master"] < 5e-3
    assert smallest >= app.scene.collision_tasks[0].d_safe


def test_an_8_cm_hand_gap_keeps_the_arms_5_cm_apart_until_tracking_is_put_over_collision(
    make_app,
):
    app = make_app("dual_arm")
    d_safe = app.scene.collision_tasks[0].d_safe
    app.panel.sliders["gap"].value = 0.08  # the slave's hand 8 cm from the master's
    result, smallest = run(app, 300)  # collision over tracking (the default)
    assert smallest >= d_safe
    assert result.errors["slave"] > 0.05  # the slave gives up its relative pose ...
    assert result.errors["master"] < 1e-3  # ... the master keeps its target

    app.panel.presets.value = "tracking over collision"
    result, _ = run(app, 300)
    assert result.errors["slave"] < 2e-3
    assert result.min_distance < 0.0  # the hands' capsules overlap


def test_the_humanoid_hand_stops_short_to_keep_the_com_inside_unless_tracking_is_put_first(
    make_app, server
):
    app = make_app("humanoid")
    start = {f: frame_position(app, f) for f in app.scene.robot.foot_frames}
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.6, 0.0, -0.2])
    drag_gizmo(server, app.targets[0].gizmo, goal)

    result, _ = run(app, 300)  # balance over tracking (the default)
    state = app.state()
    assert app.scene.support.violation(state) < 1e-4  # CoM inside the polygon, with margin
    assert result.errors["tracking"] > 0.1  # ... so the hand stops more than 10 cm short
    for foot, p in start.items():
        assert np.linalg.norm(state.position(foot) - p) < 1e-3

    app.panel.presets.value = "tracking over balance"
    result, _ = run(app, 350)
    state = app.state()
    assert result.errors["tracking"] < 2e-3
    assert app.scene.support.violation(state) > 0.05  # the CoM left the polygon
    assert app._support_nodes["outside"] is True  # drawn red
    for foot, p in start.items():
        assert np.linalg.norm(state.position(foot) - p) < 1e-3


# ------------------------------------------------------------------ the lecture's swaps
def _beside_the_obstacle(app):
    """Put the target 2 cm outside the safety distance of obstacle 1's surface."""
    obstacle = app.obstacles[0].obstacle
    c, r = obstacle.position, obstacle.bounding_radius
    return c + np.array([0.0, r + 0.05 + 0.02, 0.0])


def test_planar_obstacle_over_tracking_keeps_5_cm_and_tracking_over_obstacle_tracks_to_1_mm(
    make_app, server
):
    app = make_app("planar")
    d_safe = app.scene.obstacle_task.d_safe
    drag_gizmo(server, app.targets[0].gizmo, _beside_the_obstacle(app))

    app.panel.presets.value = "obstacle over tracking"
    result, smallest = run(app, 300)
    assert result.order[1] == ("obstacles",)
    assert smallest >= d_safe  # at every tick
    assert result.errors["tracking"] > 0.02  # the link tip cannot get there

    app.panel.presets.value = "tracking over obstacle"
    result, _ = run(app, 300)
    assert result.order[1] == ("tracking",)
    assert result.errors["tracking"] < 1e-3
    assert result.min_distance < d_safe - 0.02


def test_panda_target_dragged_onto_an_obstacle_is_refused_until_tracking_is_put_first(
    make_app, server
):
    app = make_app("panda")
    d_safe = app.scene.obstacle_task.d_safe
    obstacle = app.obstacles[0]
    below = np.array([0.5, 0.0, 0.15])  # under the hand, well clear of it
    drag_gizmo(server, obstacle.gizmo, below)
    result, _ = run(app, 100)
    assert np.allclose(obstacle.obstacle.position, below) and result.min_distance > 0.1
    # The target 3 cm above the sphere: the fingers would have to come within d_safe.
    goal = below + np.array([0.0, 0.0, obstacle.obstacle.bounding_radius + 0.03])
    drag_gizmo(server, app.targets[0].gizmo, goal)
    result, smallest = run(app, 300)
    assert smallest >= d_safe  # at every tick
    assert result.errors["tracking"] > 0.02

    app.panel.presets.value = "tracking over obstacle"
    result, _ = run(app, 300)
    assert result.errors["tracking"] < 1e-3
    assert result.min_distance < d_safe - 0.02


def test_lowering_alpha_of_the_successive_backend_trades_obstacle_distance_for_tracking(
    make_app, server
):
    app = make_app("planar")
    drag_gizmo(server, app.targets[0].gizmo, _beside_the_obstacle(app))
    app.panel.backend.value = "successive"
    outcomes = []
    for alpha in (1.0, 0.5, 0.0):
        app.panel.sliders["alpha"].value = alpha
        result, _ = run(app, 300)
        configured = app.controller.options.alpha
        assert (1.0 if configured is None else configured) == alpha  # None means 1
        outcomes.append((result.errors["tracking"], result.min_distance))
    errors, distances = zip(*outcomes, strict=True)
    assert errors[0] > errors[1] > errors[2]  # tracking gets more of its way ...
    assert distances[0] > distances[1] > distances[2]  # ... at the obstacle's expense


def test_the_lecture_formulations_exact_and_redefined_keep_d_safe_and_approximate_comes_closer(
    make_app,
):
    app = make_app("planar")
    d_safe = app.scene.obstacle_task.d_safe
    app.panel.backend.value = "augmented"
    smallest = {}
    for label, formula in FORMULATIONS.items():
        if formula is None:
            continue
        app.panel.actions.value = RESET
        app.panel.formula.value = label
        result, smallest[formula] = run(app, 200)
        assert app.controller.options.obstacle_formula == formula
        assert result.solution is None  # the lecture-formula path, not a hierarchy solve
    assert smallest["exact"] >= d_safe and smallest["redefined"] >= d_safe
    assert smallest["transition"] >= d_safe
    # "The approximate one meets the obstacle task only partly."
    assert smallest["approximate"] < min(smallest["exact"], smallest["redefined"]) - 0.1
    assert not app.errors


def _track_free_target(app, server, backend, goal, ticks=150):
    app.panel.actions.value = RESET
    app.panel.backend.value = backend
    app.tick()
    drag_gizmo(server, app.targets[0].gizmo, goal)
    run(app, ticks)
    assert app.controller.options.backend == backend
    return float(np.linalg.norm(frame_position(app, app.scene.robot.ee_frame) - goal))


def test_raising_lambda_d_m_from_5_to_20_cm_keeps_the_arm_farther_out_and_tracking_further_off(
    make_app, server
):
    app = make_app("planar")
    goal = _beside_the_obstacle(app)
    app.panel.backend.value = "augmented"
    app.panel.formula.value = "task-priority transition"
    outcome = {}
    for d_m in (0.05, 0.2):
        app.panel.actions.value = RESET
        app.panel.sliders["d_m"].value = d_m
        app.tick()
        drag_gizmo(server, app.targets[0].gizmo, goal)
        result, _ = run(app, 300)
        assert app.controller.options.d_m == d_m
        outcome[d_m] = (result.errors["tracking"], result.min_distance)
    assert outcome[0.2][1] > outcome[0.05][1] + 0.05  # λ = 1 out to d_m: more clearance
    assert outcome[0.2][0] > outcome[0.05][0] + 0.2  # ... paid for by the tracking


def test_the_strict_backends_track_a_free_panda_target_to_1_mm_and_the_weighted_ones_compromise(
    make_app, server
):
    app = make_app("panda")
    assert tuple(app.panel.backend.options) == hqp.BACKENDS
    for _ in list(app.obstacles):  # projector backends treat obstacles as escape equalities
        app.panel.obstacle_buttons.value = REMOVE_OBSTACLE
    goal = np.array(app.scene.targets[0].initial.translation) + np.array([0.0, -0.1, 0.1])
    app.panel.sliders["tracking gain"].value = 5.0
    error = {b: _track_free_target(app, server, b, goal) for b in hqp.BACKENDS}
    for strict in ("hqp", "successive", "augmented"):
        assert error[strict] < 1e-3, error
    # The extended Jacobian treats tracking and posture equally; priority_dls weights
    # them 1 : 10: the posture pulls the hand away by centimetres.
    for weighted in ("extended", "dls_extended", "priority_dls"):
        assert error[weighted] > 0.05, error
    assert not app.errors


@pytest.mark.parametrize("scene", list(SCENES))
def test_every_backend_and_obstacle_formula_drives_each_scene_from_reset_inside_its_limits(
    make_app, scene
):
    app = make_app(scene)
    robot = app.scene.robot
    names = [task.name for task in app.scene.tasks]
    for backend in hqp.BACKENDS:
        app.panel.backend.value = backend
        for formula in [None] if backend == "hqp" else list(FORMULATIONS):
            if formula is not None:
                app.panel.formula.value = formula
            app.panel.actions.value = RESET
            for _ in range(60):
                result = app.tick()
                where = f"{scene}, {backend}, {formula}, tick {app.ticks}"
                assert np.isfinite(result.q).all() and np.isfinite(result.v).all(), where
                assert robot.within_limits(result.q), where
            assert app.controller.options.backend == backend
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
        app.panel.backend.value = backend
        for formula in ("exact", "redefined space", "approximate"):
            app.panel.formula.value = formula
            app.panel.actions.value = RESET
            result, _ = run(app, 300)
            assert result.errors["tracking"] < 2e-3, (backend, formula, result.errors)
    assert not app.errors


def test_the_formula_and_solver_dropdowns_are_greyed_out_where_they_do_not_apply(make_app):
    app = make_app("panda")
    panel = app.panel
    app.tick()
    assert panel.formula.disabled and not panel.solver.disabled
    panel.backend.value = "successive"
    app.tick()
    assert not panel.formula.disabled and panel.solver.disabled
    assert not panel.sliders["alpha"].disabled and panel.sliders["d_m"].disabled
    panel.formula.value = "task-priority transition"
    app.tick()
    assert not panel.sliders["d_m"].disabled and not panel.sliders["n"].disabled
    panel.backend.value = "hqp"  # back to the QP cascade: the formula no longer applies
    app.tick()
    assert app.controller.options.obstacle_formula is None
    assert panel.solver.options == hqp.installed_solvers()


def test_the_qp_solver_dropdown_switches_the_cascade_solver_and_it_still_tracks(make_app, server):
    app = make_app("panda")
    other = next(s for s in hqp.installed_solvers() if s != hqp.DEFAULT_SOLVER)
    app.panel.solver.value = other
    result, _ = run(app, 100)
    assert app.controller.options.solver == other
    assert result.solution.solver == other


# ------------------------------------------------------------------ priorities panel
def test_the_priority_rows_move_a_task_up_and_the_switch_is_blended_over_0_3_s(make_app):
    app = make_app("panda")
    run(app, 50)
    labels = [row.label for row in app.panel.rows]
    assert labels == ["1. joint limits", "2. obstacles", "3. tracking", "4. posture"]
    app.panel.rows[2].value = UP  # row 3 shows "tracking": move it above "obstacles"
    first = app.tick()
    assert first.order == (("joint limits",), ("tracking",), ("obstacles",), ("posture",))
    assert first.blend < 1.0
    assert [row.label for row in app.panel.rows][1:3] == ["2. tracking", "3. obstacles"]
    blends = [first.blend] + [app.tick().blend for _ in range(40)]
    assert blends[-1] == 1.0 and sum(b < 1.0 for b in blends) in (29, 30)  # 0.3 s at 100 Hz
    app.panel.rows[3].value = DOWN  # the bottom task cannot go lower: nothing changes
    assert app.tick().order == first.order


def test_a_priority_change_never_makes_the_joint_velocity_jump_more_than_0_05_rad_s(
    make_app, server
):
    app = make_app("planar")
    drag_gizmo(server, app.targets[0].gizmo, _beside_the_obstacle(app))
    run(app, 200)
    app.panel.presets.value = "tracking over obstacle"
    velocities = [app.tick().v for _ in range(60)]
    jumps = [np.abs(b - a).max() for a, b in itertools.pairwise(velocities)]
    assert max(jumps) < 0.05


# ------------------------------------------------------------------ obstacles, warnings
def test_add_obstacle_adds_a_draggable_sphere_to_the_task_and_remove_takes_the_last_away(
    make_app, server
):
    app = make_app("panda")
    task = app.scene.obstacle_task
    assert len(task.obstacles) == 2
    for _ in range(3):
        app.panel.obstacle_buttons.value = ADD_OBSTACLE
    app.tick()
    assert len(task.obstacles) == len(app.obstacles) == 5
    newest = app.obstacles[-1]
    drag_gizmo(server, newest.gizmo, (0.3, 0.3, 0.3))
    app.tick()
    assert np.allclose(task.obstacles[-1].position, (0.3, 0.3, 0.3))
    app.panel.obstacle_buttons.value = REMOVE_OBSTACLE
    app.tick()
    assert len(task.obstacles) == 4
    assert newest.gizmo.name not in server.scene._handle_from_node_name


def test_the_target_turns_orange_when_dragged_out_of_reach_and_blue_again_when_brought_back(
    make_app, server
):
    app = make_app("panda")
    run(app, 100)
    assert not app.target_warning and tuple(app.targets[0].marker.color) == TARGET_OK
    assert app.targets[0].label.text == "target"
    drag_gizmo(server, app.targets[0].gizmo, (1.6, 0.0, 0.5))  # the Panda reaches ~0.85 m
    run(app, 200)
    assert app.target_warning and tuple(app.targets[0].marker.color) == TARGET_WARNING
    assert app.targets[0].label.text == "target ⚠ not reached"
    drag_gizmo(server, app.targets[0].gizmo, app.scene.targets[0].initial.translation)
    run(app, 300)
    assert not app.target_warning and tuple(app.targets[0].marker.color) == TARGET_OK


def test_a_slow_drag_within_reach_never_turns_the_target_orange_even_though_the_hand_lags(
    make_app, server
):
    app = make_app("panda")
    run(app, 50)
    gizmo = app.targets[0].gizmo
    start = np.array(gizmo.position)
    lags = []
    for step in range(1, 51):  # 10 cm up at 4 cm/s: a 2 mm move every 5 ticks (50 ms)
        drag_gizmo(server, gizmo, start + np.array([0.0, 0.0, 0.002 * step]))
        for _ in range(5):
            result = app.tick()
            assert not app.target_warning, f"warned at move {step}"
        lags.append(result.errors["tracking"])
    assert min(lags[25:]) > app.scene.reach_tolerance  # the hand lags by more than 1 cm
    result, _ = run(app, 200)  # gain 2/s: 2 s take the lag down by e^-4
    assert result.errors["tracking"] < 1e-3
    assert not app.target_warning


def test_the_closest_point_segments_show_one_segment_per_close_pair_red_below_d_safe(
    make_app, server
):
    app = make_app("planar")
    drag_gizmo(server, app.targets[0].gizmo, _beside_the_obstacle(app))
    app.panel.presets.value = "tracking over obstacle"
    run(app, 300)
    pairs = app.scene.obstacle_task.pairs(app._view_robot.state(app.q))
    handle = app.segments._handle
    assert handle.visible and handle.points.shape == (len(pairs), 2, 3)
    below = [i for i, p in enumerate(pairs) if p.distance <= app.scene.obstacle_task.d_safe]
    assert below and all(tuple(handle.colors[i, 0]) == (225, 30, 30) for i in below)


# ------------------------------------------------------------------ pause, step, reset
def test_pause_freezes_the_robot_step_advances_one_tick_and_reset_restores_q0(make_app, server):
    app = make_app("panda")
    drag_gizmo(server, app.targets[0].gizmo, (0.4, 0.2, 0.5))
    run(app, 20)
    app.panel.pause.value = True
    app.tick()
    q = app.q
    assert all(app.tick() is None for _ in range(5)) and np.array_equal(app.q, q)
    app.panel.actions.value = STEP
    assert app.tick() is not None and not np.array_equal(app.q, q)
    assert app.tick() is None
    app.panel.actions.value = RESET
    app.tick()
    assert np.array_equal(app.q, app.scene.q0)
    assert np.allclose(app.targets[0].gizmo.position, app.scene.targets[0].initial.translation)


def test_parameter_sliders_reach_the_tasks_and_the_controller(make_app):
    app = make_app("panda")
    s = app.panel.sliders
    s["tracking gain"].value = 4.0
    s["d_safe"].value = 0.08
    s["d_influence"].value = 0.3
    s["obstacle gain"].value = 1.0
    s["damping"].value = 0.2
    s["d_m"].value = 0.2
    s["n"].value = 3
    s["rate"].value = 200
    s["blend time"].value = 0.5
    s["priority ratio"].value = 50.0
    s["posture gain"].value = 1.5
    app.tick()
    task, avoid = app.scene.targets[0].task, app.scene.obstacle_task
    assert task.gain == 4.0
    assert (avoid.d_safe, avoid.d_influence, avoid.gain) == (0.08, 0.3, 1.0)
    o = app.controller.options
    assert (o.damping, o.d_m, o.n, o.priority_ratio) == (0.2, 0.2, 3.0, 50.0)
    assert app.scene.posture.gain == 1.5
    assert app.controller.dt == pytest.approx(0.005) and app.controller.blend_time == 0.5
    s["d_safe"].value = 0.15  # above d_influence - 0.01: d_influence is pushed up
    s["d_influence"].value = 0.1
    app.tick()
    assert avoid.d_safe == 0.15 and avoid.d_influence == pytest.approx(0.16)


# ------------------------------------------------------------------ scenes
def test_the_scene_dropdown_replaces_robot_panel_and_scene_nodes(make_app, server):
    app = make_app("panda")
    assert tuple(app.panel.scene.options) == tuple(SCENES)
    old_nodes = [n for n in server.scene._handle_from_node_name if n.startswith("/hqp/panda")]
    assert old_nodes
    app.panel.scene.value = "planar"
    assert app.scene.name == "planar" and app.scene.robot.nq == 4
    assert not any(n.startswith("/hqp/panda") for n in server.scene._handle_from_node_name)
    assert len(app.panel.rows) == 4 and app.panel.rows[2].label == "3. tracking"
    result, _ = run(app, 10)
    assert result.q.shape == (4,)
    app.panel.scene.value = "humanoid"
    assert app.scene.robot.nv == 35 and run(app, 3)[0].q.shape == (36,)


def test_a_command_queued_for_the_old_scene_is_dropped_after_a_switch(make_app, server):
    app = make_app("panda")
    app.panel.sliders["tracking gain"].value = 7.0  # queued, not yet applied
    app.switch_scene("planar")
    app.tick()
    assert app.scene.targets[0].task.gain == 2.0
    assert not app.errors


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


def test_gizmo_drags_from_another_thread_while_the_loop_runs_end_at_the_last_pose(make_app, server):
    app = make_app("panda", start_loop=True)
    gizmo = app.targets[0].gizmo
    path = [np.array([0.45, -0.2 + 0.4 * k / 50, 0.45]) for k in range(51)]
    worker = threading.Thread(target=lambda: [drag_gizmo(server, gizmo, p) for p in path])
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
