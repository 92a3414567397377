"""Regenerate ``docs/demo.png``: the panda scene in headless Chromium, 1280x800.

    python tests/e2e/demo_screenshot.py [out.png]

Not a test (pytest does not collect it). It starts the demo on a free loopback port,
puts the target beside an obstacle (obstacle over tracking: the hand stops 5 cm short,
the target turns orange, the closest-point segments go orange/red), lets the plots fill
for a few seconds and saves the page.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from viser_harness import (  # noqa: E402
    CHROMIUM_ARGS,
    CHROMIUM_PATH,
    VIEWPORT,
    open_viser,
    start_viser_server,
    wait_for_frames,
)

from hqp.demos import build_app  # noqa: E402
from hqp.demos.app import _initial_view  # noqa: E402


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    server = start_viser_server()
    app = build_app("panda", server)
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
            )
            page = browser.new_context(viewport=dict(VIEWPORT), device_scale_factor=1).new_page()
            client = open_viser(page, server, nodes=[app.targets[0].gizmo.name], timeout=60.0)
            position, look_at, _ = _initial_view((1.2, -0.9, 0.8), (0.32, 0.0, 0.33), (0, 0, 1))
            client.camera.position, client.camera.look_at = tuple(position), tuple(look_at)
            for button in page.locator(".mantine-Notification-closeButton").all():
                button.click()
            time.sleep(2.0)
            # The same commands a drag would queue: a sphere just under the target.
            obstacle = app.obstacles[0]
            target = app.scene.targets[0]
            below = np.array([0.5, 0.05, 0.2])
            app.commands.put(lambda: app._move_obstacle(obstacle.obstacle, below))
            obstacle.gizmo.position = tuple(below)
            goal = below + np.array([0.0, 0.0, obstacle.obstacle.bounding_radius + 0.03])
            app.commands.put(lambda: target.task.set_target(pin.SE3(target.initial.rotation, goal)))
            app.targets[0].gizmo.position = tuple(goal)
            time.sleep(5.0)
            wait_for_frames(page)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        app.stop()
        server.stop()
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parents[1] / "docs" / "demo.png")
