"""The demo tells the truth at a glance, checked in a real browser (headless Chromium).

Each test builds the demo on the harness's loopback server with its control loop
running, opens the page and looks at what a user sees: the status table's badges,
the formula note and the inert priority rows, the shells, the top view and *Reset
view*, the ghost and the plots' legends, the URL, the keyboard, the downloads, the
loop-behind banner and the lecture's other scenes. What the server did is checked
on the server; what the page shows, in the DOM.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from viser_harness import (
    assert_no_page_errors,
    open_viser,
    server_url,
    set_camera,
    wait_for_frames,
    wait_for_scene_nodes,
    wait_until,
)

from hqp.demos import build_app


@pytest.fixture()
def make_app(viser_server):
    apps = []

    def make(scene: str = "panda", **kwargs):
        kwargs.setdefault("preload_scenes", False)
        app = build_app(scene, viser_server, **kwargs)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.stop()


def close_notifications(page) -> None:
    """Dismiss viser's "software WebGL" notice so it covers nothing."""
    buttons = page.locator(".mantine-Notification-closeButton")
    for i in range(buttons.count()):
        buttons.nth(i).click()


def open_demo(page, app):
    client = open_viser(page, app.server, nodes=[f"/hqp/{app.scene.name}/robot/visual"],
                        timeout=60.0)  # fmt: skip
    close_notifications(page)
    return client


def row_state(page, name: str) -> str | None:
    return page.locator(f'tr.hqp-row[data-name="{name}"]').first.get_attribute("data-state")


def focus_page(page) -> None:
    """Give the keyboard to the page (not an input): Escape, then a click on the readouts tab."""
    page.keyboard.press("Escape")
    page.get_by_role("tab", name="Readouts").click()


def test_the_panda_page_says_tracking_gave_way_to_obstacles_draws_the_shells_and_greys_the_order(
    make_app, page
):
    app = make_app("panda")
    below = np.array([0.5, 0.0, 0.15])
    app.move_obstacle(0, below)
    r = app.obstacles[0].obstacle.bounding_radius
    app.set_target(0, below + np.array([0.0, 0.0, r + 0.03]))
    open_demo(page, app)
    shells = [f"/hqp/panda/obstacles/obstacle_1/{d}" for d in ("d_safe", "d_influence")]
    wait_for_scene_nodes(page, shells)
    wait_until(lambda: row_state(page, "tracking") == "gave way", 15.0,
               lambda: f"tracking row shows {row_state(page, 'tracking')}")  # fmt: skip
    row = page.locator('tr.hqp-row[data-name="tracking"]').first
    assert "to obstacles" in row.inner_text() and "(met ≤ 0.01 m, rad)" in row.inner_text()
    assert row_state(page, "obstacles") == "active"
    badge = row.locator(".hqp-badge")
    assert badge.evaluate("b => getComputedStyle(b).backgroundColor") == "rgb(224, 138, 0)"

    # A lecture formula: the order does not apply, the backend is unused, the primary task named.
    page.get_by_role("combobox", name="Obstacle formula").click()
    page.get_by_role("option", name="exact", exact=True).click()
    wait_until(lambda: app.controller.options.obstacle_formula == "exact", 5.0, "formula not set")
    wait_until(lambda: page.locator(".hqp-formula").count() > 0, 5.0, "no formula note")
    assert "Primary task: tracking" in page.locator(".hqp-formula").first.inner_text()
    wait_until(lambda: page.get_by_role("button", name="order not in force").count() >= 4, 5.0,
               "the priority rows still offer up/down")  # fmt: skip
    assert page.get_by_role("combobox", name="Backend").is_disabled()
    assert "Formula: exact (backend unused)" in page.locator(".hqp-method").first.inner_text()
    assert_no_page_errors(page)


def test_the_planar_page_is_seen_from_above_obeys_the_keyboard_and_plots_the_ghost(make_app, page):
    app = make_app("planar")
    client = open_demo(page, app)
    # The keyboard: space pauses, s steps, r resets, ? shows the help, Escape hides it.
    focus_page(page)
    page.keyboard.press("Space")
    wait_until(lambda: app.paused, 5.0, "space did not pause")
    wait_until(lambda: page.locator(".hqp-paused").count() > 0, 5.0, "no paused banner")
    ticks = app.ticks
    page.keyboard.press("s")
    wait_until(lambda: app.ticks == ticks + 1, 5.0, lambda: f"s: {app.ticks - ticks} ticks")
    app.set_target(0, app.scene.targets[0].initial.translation + np.array([0.2, 0.0, 0.0]))
    page.keyboard.press("Space")
    wait_until(lambda: not app.paused and np.abs(app.q - app.scene.q0).max() > 0.01, 5.0,
               "did not resume and move")  # fmt: skip
    page.keyboard.press("r")
    wait_until(
        lambda: np.allclose(
            app.scene.targets[0].task.target.translation, app.scene.targets[0].initial.translation
        ),
        5.0,
        "r: no reset",
    )
    help_overlay = page.locator("#hqp-help")
    page.keyboard.press("?")
    wait_until(lambda: help_overlay.count() and help_overlay.is_visible(), 5.0, "? shows no help")
    assert "pause / resume" in help_overlay.inner_text()
    page.keyboard.press("Escape")
    wait_until(lambda: not help_overlay.is_visible(), 5.0, "Escape did not close the help")

    # A top view; Reset view undoes an orbit.
    look = np.asarray(client.camera.look_at) - np.asarray(client.camera.position)
    assert look[2] / np.linalg.norm(look) < -0.999  # straight down: a top view

    focus = np.asarray(app.start_camera[1])
    set_camera(page, client, position=focus + np.array([1.5, -1.5, 1.0]), look_at=focus)
    page.get_by_role("button", name="Reset view").click()
    want = np.asarray(app.start_camera[0])
    wait_until(lambda: np.allclose(client.camera.position, want, atol=1e-3), 5.0,
               lambda: f"camera at {client.camera.position}, not {want}")  # fmt: skip

    page.get_by_label("Show ghost").check()
    wait_until(lambda: app.ghost is not None, 5.0, "no ghost on the server")
    wait_for_scene_nodes(page, ["/hqp/planar/ghost/order_tracking_over_obstacle/visual"])
    labels = page.locator(".u-legend .u-label")
    wait_until(lambda: "tracking (ghost)" in labels.all_inner_texts(), 10.0,
               lambda: f"legends: {labels.all_inner_texts()}")  # fmt: skip
    assert "--" not in " ".join(page.locator(".u-legend").all_inner_texts())
    rate = page.locator(".uplot", has=page.locator(".u-title", has_text="Loop rate"))
    box = rate.first.bounding_box()
    assert box is not None and box["y"] + box["height"] <= 800  # above the fold

    def points() -> list[int]:
        return page.evaluate(
            "() => Object.values(window.__viserTestpoints.uplots).map(u => u.chart.data[0].length)"
        )

    app.set_paused(True)
    wait_until(lambda: app.paused, 5.0, "not paused")
    time.sleep(0.3)
    frozen = points()
    time.sleep(1.0)
    assert points() == frozen  # paused: the plots do not scroll
    assert_no_page_errors(page)


def test_the_url_keeps_the_state_the_history_and_plots_download_and_a_slow_loop_shows_a_banner(
    make_app, page
):
    app = make_app("panda")
    query = "?scene=planar&backend=successive&order=tracking+over+obstacle"
    page.goto(server_url(app.server) + query, wait_until="domcontentloaded")
    wait_until(lambda: app.scene.name == "planar", 60.0, "the URL did not switch the scene")
    wait_until(
        lambda: (
            app.controller.options.backend == "successive"
            and app.scene.stack.names()[1] == ["tracking"]
        ),
        10.0,
        lambda: f"backend {app.controller.options.backend}, {app.scene.stack.names()}",
    )
    wait_for_scene_nodes(page, ["/hqp/planar/robot/visual"], timeout=60.0)
    close_notifications(page)
    app.set_backend("hqp")  # the server changes: the address bar follows

    def address() -> str:  # evaluate, not page.url: it lets Playwright take the page's events
        return page.evaluate("() => location.search")

    wait_until(lambda: "backend=hqp" in address() and "scene=planar" in address(), 10.0,
               lambda: f"address bar {address()}")  # fmt: skip

    with page.expect_download() as download:
        page.get_by_role("button", name="Download CSV").click()
    text = download.value.path().read_text()
    assert text.startswith("t_s,joint limits,obstacles,tracking,posture,min_distance_m,")
    assert len(text.splitlines()) > 5
    with page.expect_download() as download:
        page.get_by_role("button", name="Plots as PNG").click()
    png = download.value.path().read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000

    page.get_by_role("button", name="Reset all").click()
    wait_until(lambda: app.scene.stack.names()[1] == ["obstacles"], 10.0, "reset all: order kept")
    # This machine ticks the planar scene at 2 kHz without a browser: a slow
    # machine is made by a step that takes 2 ms, so the loop makes <= 500 Hz.
    step = app._step

    def slow_step(dt):
        time.sleep(2e-3)
        return step(dt)

    app._step = slow_step
    app.set_rate(2000)
    banner = page.locator(".hqp-behind")
    wait_until(lambda: banner.count() and banner.first.is_visible(), 10.0, "no behind banner")
    assert "Loop behind" in banner.first.inner_text() and "real time" in banner.first.inner_text()
    app.set_rate(100)  # a rate the loop makes: the banner goes
    wait_until(lambda: banner.count() == 0, 10.0, "the behind banner stayed at 100 Hz")
    assert_no_page_errors(page)


def test_the_lectures_other_scenes_switch_in_the_page_and_the_cspace_map_shows_the_plan(
    make_app, page
):
    app = make_app("planar")
    open_demo(page, app)
    times = {}

    def switch(scene: str) -> None:
        t0 = time.monotonic()
        page.get_by_role("combobox", name="Scene").click()
        page.get_by_role("option", name=scene, exact=True).click()
        wait_until(lambda: app.scene.name == scene, 20.0, f"{scene} not switched")
        wait_for_scene_nodes(page, [f"/hqp/{scene}/robot/visual"], timeout=60.0)
        times[scene] = time.monotonic() - t0
        wait_until(lambda: page.locator("tr.hqp-row").count() >= 2, 10.0, "no status table")

    for scene in ("legged", "torque", "cspace"):
        switch(scene)
    page.get_by_role("button", name="Plan to B").click()
    wait_until(lambda: app.scene.cspace.path is not None, 20.0, "no plan")
    wait_for_scene_nodes(page, ["/hqp/cspace/cspace_map", "/hqp/cspace/cspace_path"])
    wait_until(lambda: row_state(page, "path") in ("met", "converging"), 10.0, "path row")
    switch("skiing")  # last: software WebGL answers slowly once the G1 is on screen
    wait_until(lambda: row_state(page, "inclination") is not None, 10.0, "inclination row")
    print(f"\nscene switch, click to robot mounted: {times}")  # measured, not asserted
    wait_for_frames(page)
    assert app.running and not app.errors
    assert_no_page_errors(page)
