"""The demo in a real browser: headless Chromium drives the page with the mouse.

Each test builds the demo app on the harness's loopback server with its control loop
running, opens the page, poses the camera from the server, drags a gizmo where it is
drawn, and checks what the SERVER saw: the obstacle or target moved, and the robot
responded.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from viser_harness import (
    EventLog,
    assert_no_page_errors,
    closest_point_parameter,
    drag,
    gizmo_arrow_hit,
    gizmo_arrow_point,
    gizmo_axis,
    open_viser,
    save_screenshot,
    set_camera,
    wait_for_frames,
    wait_for_scene_nodes,
    wait_until,
)

from hqp.demos import build_app

IDENTITY = (1.0, 0.0, 0.0, 0.0)
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture()
def app(viser_server):
    """The panda demo, control loop running at 100 Hz; stopped before the server."""
    demo = build_app("panda", viser_server, preload_scenes=False)
    try:
        yield demo
    finally:
        demo.stop()


def record_gizmo(handle) -> EventLog:
    """Log (phase, position) of a gizmo's events, in arrival order."""
    log = EventLog()

    @handle.on_update
    async def _(event) -> None:
        log.record((event.phase, tuple(float(v) for v in event.target.position)))

    return log


def close_notifications(page) -> None:
    """Dismiss viser's "software WebGL" notice so it covers nothing in screenshots."""
    buttons = page.locator(".mantine-Notification-closeButton")
    for i in range(buttons.count()):
        buttons.nth(i).click()
    wait_for_frames(page)


def open_demo(page, app):
    nodes = [app.targets[0].gizmo.name, *(o.gizmo.name for o in app.obstacles)]
    client = open_viser(page, app.server, nodes=nodes, timeout=40.0)
    close_notifications(page)
    return client


def hand_position(app) -> np.ndarray:
    return app.state().position(app.scene.robot.ee_frame)


def smallest_distance_while(app, seconds: float) -> float:
    """The smallest ``min_distance`` of the ticks run during the next ``seconds``."""
    seen, last = [], None
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        result = app.last
        if result is not last:
            seen.append(result.min_distance)
            last = result
        time.sleep(0.002)
    return min(seen)


def test_dragging_an_obstacle_onto_the_hand_moves_it_on_the_server_and_the_arm_backs_off_to_5_cm(
    viser_server, app, page
):
    obstacle = app.obstacles[0]
    start = np.array(obstacle.gizmo.position)
    scale = float(obstacle.gizmo.scale)
    d_safe = app.scene.obstacle_task.d_safe
    events = record_gizmo(obstacle.gizmo)
    client = open_demo(page, app)
    hand_before = hand_position(app)
    cam = set_camera(page, client, position=start + np.array([1.3, 0.25, 0.55]), look_at=start)

    # Pull the sphere along its y arrow towards the hand (which is at y = 0).
    grab = gizmo_arrow_point(start, IDENTITY, "y", scale)
    press = np.array(cam.project(grab))
    release = np.array(cam.project(grab - 0.26 * Y))
    drag(page, press, release, steps=8)
    events.wait_for(lambda e: e[0] == "end", what="obstacle drag end")

    moved = np.array(obstacle.gizmo.position)
    pressed = gizmo_arrow_hit(cam, press, start, Y, scale)
    expected = closest_point_parameter(pressed, Y, *cam.ray(release))
    assert moved - start == pytest.approx(expected * Y, abs=5e-3)
    assert expected < -0.2  # the sphere came 20+ cm towards the hand
    # The control thread applies the move at its next tick ...
    wait_until(
        lambda: np.allclose(obstacle.obstacle.position, moved, atol=1e-9),
        2.0,
        "obstacle never moved on the server",
    )
    # ... and the arm, obstacle over tracking, backs off until 5 cm are clear again.
    wait_until(
        lambda: (
            app.last.min_distance >= d_safe - 1e-3
            and np.linalg.norm(hand_position(app) - hand_before) > 0.02
        ),
        6.0,
        lambda: f"arm did not back off: min distance {app.last.min_distance:.4f} m",
    )
    assert smallest_distance_while(app, 0.5) >= d_safe - 1e-3
    assert app.target_warning or app.last.errors["tracking"] > 0.01  # it gave way
    save_screenshot(page, "test_demo_browser/obstacle-drag")
    assert not app.errors
    assert_no_page_errors(page)


def test_dragging_the_target_gizmo_up_10_cm_brings_the_hand_there_within_1_cm(
    viser_server, app, page
):
    target = app.targets[0].gizmo
    start = np.array(target.position)
    wxyz = tuple(float(v) for v in target.wxyz)
    scale = float(target.scale)
    events = record_gizmo(target)
    client = open_demo(page, app)
    # The hand's gizmo is turned (the TCP points down): its local axes are not the world's.
    axis = gizmo_axis(wxyz, "z")
    cam = set_camera(page, client, position=start + np.array([0.9, -0.9, 0.35]), look_at=start)

    grab = gizmo_arrow_point(start, wxyz, "z", scale)
    press = np.array(cam.project(grab))
    release = press + 40.0 * cam.screen_direction(grab, Z)
    drag(page, press, release, steps=8)
    events.wait_for(lambda e: e[0] == "end", what="target drag end")

    moved = np.array(target.position)
    pressed = gizmo_arrow_hit(cam, press, start, axis, scale)
    expected = start + closest_point_parameter(pressed, axis, *cam.ray(release)) * axis
    assert moved == pytest.approx(expected, abs=5e-3)
    assert moved[2] - start[2] > 0.08
    wait_until(
        lambda: np.allclose(app.scene.targets[0].task.target.translation, moved, atol=1e-9),
        2.0,
        "target never reached the task",
    )
    wait_until(
        lambda: np.linalg.norm(hand_position(app) - moved) < 0.01,
        6.0,
        lambda: f"hand at {hand_position(app)}, target {moved}",
    )
    assert not app.target_warning
    assert_no_page_errors(page)


def test_a_second_tab_shows_the_same_poses_and_closing_it_mid_drag_leaves_the_loop_ticking(
    viser_server, app, page, browser
):
    open_demo(page, app)
    first_ids = set(viser_server.get_clients())
    # A small second tab: two software-rendered tabs share the two cores.
    other = browser.new_context(viewport={"width": 960, "height": 540}, device_scale_factor=1)
    second = other.new_page()
    second.goto(f"http://127.0.0.1:{viser_server.get_port()}/", wait_until="domcontentloaded")
    wait_until(
        lambda: set(viser_server.get_clients()) - first_ids, 30.0, "second tab never connected"
    )
    (second_id,) = set(viser_server.get_clients()) - first_ids
    second_client = viser_server.get_clients()[second_id]
    nodes = [app.targets[0].gizmo.name, app.obstacles[1].gizmo.name]
    wait_for_scene_nodes(second, nodes, timeout=40.0)
    close_notifications(second)

    # Drag obstacle 2 in the FIRST tab; the second tab's copy follows.
    obstacle = app.obstacles[1]
    start = np.array(obstacle.gizmo.position)
    scale = float(obstacle.gizmo.scale)
    events = record_gizmo(obstacle.gizmo)
    first_client = viser_server.get_clients()[next(iter(first_ids))]
    cam = set_camera(page, first_client, position=start + np.array([1.3, -0.3, 0.6]), look_at=start)
    grab = gizmo_arrow_point(start, IDENTITY, "z", scale)
    press = np.array(cam.project(grab))
    drag(page, press, press + 90.0 * cam.screen_direction(grab, Z), steps=4)
    events.wait_for(lambda e: e[0] == "end", what="drag end in the first tab")
    moved = np.array(obstacle.gizmo.position)
    assert moved[2] - start[2] > 0.05

    def shown_in_second_tab() -> np.ndarray:
        return np.array(
            second.evaluate(
                "(n) => window.__viserMutable.nodeRefFromName[n].position.toArray()",
                obstacle.gizmo.name,
            )
        )

    wait_until(
        lambda: np.allclose(shown_in_second_tab(), moved, atol=1e-6),
        5.0,
        lambda: f"second tab shows {shown_in_second_tab()}, server {moved}",
    )

    # Now grab the target in the SECOND tab and close it mid-drag.
    target = app.targets[0].gizmo
    cam2 = set_camera(
        second, second_client, position=np.array(target.position) + np.array([0.9, -0.9, 0.35]),
        look_at=target.position,
    )  # fmt: skip
    grab = gizmo_arrow_point(target.position, target.wxyz, "z", float(target.scale))
    p = np.array(cam2.project(grab))
    second.mouse.move(*p)
    wait_for_frames(second)
    second.mouse.down()
    second.mouse.move(*(p + np.array([0.0, -40.0])), steps=3)
    other.close()  # the tab goes away with the button still down
    wait_until(lambda: second_id not in viser_server.get_clients(), 5.0, "tab never left")

    # The loop goes on: ticks keep coming and nothing was reported. How fast it goes
    # with a tab open is measured by benchmarks/bench_demo_rate.py (docs/demo.md).
    ticks = app.ticks
    wait_until(lambda: app.ticks - ticks >= 50, 10.0, "the loop stopped ticking")
    print(f"\npanda, 2 obstacles, one headless tab: {app.snapshot().describe()}")
    assert app.running and not app.errors
    assert app.targets[0].gizmo.name in viser_server.scene._handle_from_node_name
    assert_no_page_errors(page)


def test_clicking_a_preset_a_backend_and_a_scene_in_the_page_changes_them_on_the_server(
    viser_server, app, page
):
    open_demo(page, app)
    page.get_by_role("button", name="tracking over obstacle").click()
    wait_until(
        lambda: app.scene.stack.names()[1] == ["tracking"], 3.0, "preset never reached the stack"
    )
    wait_until(
        lambda: page.get_by_text("2. tracking").count() > 0, 3.0, "priority rows not relabelled"
    )

    page.get_by_role("combobox", name="Backend").click()
    page.get_by_role("option", name="successive").click()
    wait_until(
        lambda: app.controller.options.backend == "successive", 3.0, "backend never switched"
    )

    page.get_by_role("combobox", name="Scene").click()
    page.get_by_role("option", name="planar").click()
    wait_until(lambda: app.scene.name == "planar", 10.0, "scene never switched")
    wait_for_scene_nodes(page, ["/hqp/planar/target_0", "/hqp/planar/obstacles/obstacle_1"])
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/hqp/panda'] == null")
    assert app.running and not app.errors
    # Readout updates already in the browser's queue when the old panel is removed are
    # dropped by the client ("Tried to update non-existent component": benign).
    assert_no_page_errors(page)
