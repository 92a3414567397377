"""Proof of concept: drive a live viser scene with a real mouse in headless Chromium.

Each test starts a bare ViserServer in-process, opens it in Chromium, poses the camera
from the server so the projection is known, then presses and drags where the projected
gizmo handles are and checks what the SERVER saw (callbacks, handle poses).
"""

from __future__ import annotations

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
    gizmo_plane_point,
    open_viser,
    ray_plane_intersection,
    set_camera,
)

Z = np.array([0.0, 0.0, 1.0])

# A target gizmo off the origin, seen from the front-right and a little above: the x
# arrow runs left-to-right across the screen, nearly perpendicular to the view.
TARGET = np.array([0.2, -0.1, 0.3])
TARGET_CAMERA = TARGET + np.array([1.0, -2.8, 1.2])

IDENTITY = (1.0, 0.0, 0.0, 0.0)


def record_transform_events(handle) -> EventLog:
    """Log (phase, position) of every transform-controls event, in arrival order."""
    log = EventLog()

    @handle.on_update
    async def _(event) -> None:  # async: runs on viser's event loop, so in order
        log.record((event.phase, tuple(float(v) for v in event.target.position)))

    return log


@pytest.mark.parametrize("yaw_deg", [0.0, 35.0], ids=["aligned", "yawed"])
def test_dragging_the_x_arrow_of_a_gizmo_moves_the_target_along_that_arrow_on_the_server(
    viser_server, page, screenshot, yaw_deg
):
    # The arrows live in the gizmo's own frame: a yawed target drags along its local x.
    scale = 1.0
    half = np.deg2rad(yaw_deg) / 2.0
    wxyz = (float(np.cos(half)), 0.0, 0.0, float(np.sin(half)))
    target = viser_server.scene.add_transform_controls(
        "/target", scale=scale, position=tuple(TARGET), wxyz=wxyz
    )
    events = record_transform_events(target)

    client = open_viser(page, viser_server, nodes=["/target"])
    cam = set_camera(page, client, position=TARGET_CAMERA, look_at=TARGET)
    screenshot("before")

    axis = gizmo_axis(wxyz, "x")
    grab = gizmo_arrow_point(TARGET, wxyz, "x", scale)
    start = np.array(cam.project(grab))
    end = start + 160.0 * cam.screen_direction(grab, axis)
    drag(page, start, end)

    events.wait_for(lambda e: e[0] == "end", what="transform-controls drag end")
    screenshot("after")
    phases = [phase for phase, _ in events.events]
    assert phases[0] == "start" and phases[-1] == "end" and "update" in phases, phases

    displacement = np.array(target.position) - TARGET
    # An arrow drag translates along its axis only ...
    along = float(displacement @ axis)
    assert np.linalg.norm(displacement - along * axis) < 1e-5, displacement
    # ... by how far the release ray's closest approach to the grabbed line (through the
    # point where the press ray entered the arrow's hit cylinder) is from that point.
    pressed = gizmo_arrow_hit(cam, start, TARGET, axis, scale)
    expected = closest_point_parameter(pressed, axis, *cam.ray(end))
    assert expected > 0.2, "test geometry: the drag should be a sizeable move"
    assert along == pytest.approx(expected, abs=0.005)  # measured: 1.4-2.2 mm
    # Orientation untouched; the last update the callback saw is the final pose.
    assert np.allclose(np.abs(np.array(target.wxyz) @ np.array(wxyz)), 1.0, atol=1e-6)
    assert np.allclose(events.events[-1][1], target.position)
    assert_no_page_errors(page)


def test_dragging_the_xy_plane_of_an_obstacle_gizmo_moves_the_sphere_in_that_plane(
    viser_server, page, screenshot
):
    # The idiomatic draggable obstacle: the sphere is a CHILD of a transform control,
    # so it rides along with the gizmo. The world position of the obstacle is the
    # gizmo handle's `.position`; the sphere keeps its local pose (the origin).
    scale = 0.8
    center = np.array([0.0, 0.3, 0.2])
    gizmo = viser_server.scene.add_transform_controls(
        "/obstacle", scale=scale, position=tuple(center), disable_rotations=True
    )
    sphere = viser_server.scene.add_icosphere("/obstacle/sphere", radius=0.12, color=(230, 120, 30))
    events = record_transform_events(gizmo)

    client = open_viser(page, viser_server, nodes=["/obstacle", "/obstacle/sphere"])
    # Look down steeply at the XY plane: from a shallow angle the ZX slider, sitting at
    # (a, 0, a), projects right over the XY slider at (a, a, 0) and steals the press
    # (three.js picks the nearest hit).
    cam = set_camera(page, client, position=center + np.array([0.4, -0.9, 2.2]), look_at=center)

    grab = gizmo_plane_point(center, IDENTITY, "xy", scale)
    start = np.array(cam.project(grab))
    end = start + np.array([-120.0, -70.0])
    drag(page, start, end)

    events.wait_for(lambda e: e[0] == "end", what="transform-controls drag end")
    screenshot("after")
    moved = np.array(gizmo.position)
    assert moved[2] == pytest.approx(center[2], abs=1e-6), "plane drag must keep z"
    press = ray_plane_intersection(grab, Z, *cam.ray(start))
    release = ray_plane_intersection(grab, Z, *cam.ray(end))
    expected = center + (release - press)
    assert np.linalg.norm(expected - center) > 0.2, "test geometry: sizeable move"
    assert moved == pytest.approx(expected, abs=1e-3)  # measured: ~1e-8
    assert tuple(sphere.position) == pytest.approx((0.0, 0.0, 0.0))
    assert_no_page_errors(page)


def test_dragging_a_sphere_itself_with_on_drag_moves_it_on_the_server(
    viser_server, page, screenshot
):
    # viser >= 1.1 alternative without a gizmo: scene nodes have `on_drag`; the event
    # gives the grab point and the pointer on a camera-facing plane through it.
    radius = 0.25
    center = np.array([0.1, 0.2, 0.3])
    # Without the default environment map the first lit frame takes ~0.1 s instead of
    # ~4.5 s under SwiftShader (its PMREM prefiltering is the slow part). The obstacle
    # test above keeps the default look, so both paths stay covered.
    viser_server.scene.configure_environment_map(None)
    sphere = viser_server.scene.add_icosphere(
        "/ball", radius=radius, color=(60, 140, 230), position=tuple(center)
    )
    grab_offset: dict[str, np.ndarray] = {}
    events = EventLog()

    @sphere.on_drag
    async def _(event) -> None:
        if event.phase == "start":
            grab_offset["v"] = np.array(sphere.position) - np.array(event.start_position)
        sphere.position = tuple(np.array(event.end_position) + grab_offset["v"])
        events.record((event.phase, tuple(sphere.position)))

    client = open_viser(page, viser_server, nodes=["/ball"])
    cam = set_camera(page, client, position=center + np.array([0.0, -3.0, 0.8]), look_at=center)

    start = np.array(cam.project(center))
    end = start + np.array([150.0, 40.0])
    drag(page, start, end)
    events.wait_for(lambda e: e[0] == "end", what="scene-node drag end")
    screenshot("after")

    moved = np.array(sphere.position)
    # The grabbed surface point follows the pointer on the camera-facing plane
    # through it, so the centre moves by that plane's displacement.
    forward = cam.rotation[:, 2]
    ray_origin, ray_dir = cam.ray(start)
    depth = float((center - ray_origin) @ ray_dir)  # centre is on the press ray
    grab_point = ray_origin + (depth - radius) * ray_dir
    release = ray_plane_intersection(grab_point, forward, *cam.ray(end))
    press = ray_plane_intersection(grab_point, forward, ray_origin, ray_dir)
    expected = center + (release - press)
    assert np.linalg.norm(moved - center) > 0.2
    assert moved == pytest.approx(expected, abs=0.01)  # measured: ~4 mm (faceted sphere)
    assert_no_page_errors(page)


def test_a_gui_button_and_dropdown_clicked_in_the_page_fire_their_server_callbacks(
    viser_server, page, screenshot
):
    button = viser_server.gui.add_button("Reset target")
    dropdown = viser_server.gui.add_dropdown(
        "Robot", options=("panda", "ur5", "kinova"), initial_value="panda"
    )
    clicks = EventLog()
    updates = EventLog()
    button.on_click(lambda event: clicks.record(event.client_id))
    dropdown.on_update(lambda event: updates.record(event.target.value))

    client = open_viser(page, viser_server)
    page.get_by_role("button", name="Reset target").click()
    clicks.wait_for(lambda client_id: client_id == client.client_id, what="button click")

    page.get_by_role("combobox", name="Robot").click()
    page.get_by_role("option", name="ur5").click()
    updates.wait_for(lambda value: value == "ur5", what="dropdown update")
    assert dropdown.value == "ur5"
    screenshot("after")
    assert_no_page_errors(page)


def test_the_python_camera_model_matches_the_browser_projection_to_a_pixel(viser_server, page):
    viser_server.scene.add_frame("/probe", position=tuple(TARGET), axes_length=0.5)
    client = open_viser(page, viser_server, nodes=["/probe"])
    cam = set_camera(page, client, position=TARGET_CAMERA, look_at=TARGET)

    local = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 1.0)]
    browser_px = page.evaluate(
        """([name, points]) => {
          const m = window.__viserMutable;
          const obj = m.nodeRefFromName[name];
          const Vector3 = obj.position.constructor;
          obj.updateWorldMatrix(true, false);
          m.camera.updateMatrixWorld();
          const r = m.canvas.getBoundingClientRect();
          return points.map(p => {
            const v = obj.localToWorld(new Vector3(p[0], p[1], p[2])).project(m.camera);
            return [r.x + (v.x + 1) / 2 * r.width, r.y + (1 - v.y) / 2 * r.height];
          });
        }""",
        ["/probe", local],
    )
    python_px = [cam.project(TARGET + np.array(p)) for p in local]
    assert np.abs(np.array(browser_px) - np.array(python_px)).max() < 1.0, (
        browser_px,
        python_px,
    )
    assert_no_page_errors(page)
