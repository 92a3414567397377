"""Regenerate the demo's screenshots: every scene in headless Chromium, 1280x800.

    python tests/e2e/demo_screenshot.py [scene ...]       # default: every scene

Not a test (pytest does not collect it). For each scene it starts the demo on a
free loopback port, sets up the lesson the scene is about through the app's
public methods (a target beside an obstacle, a hand target out of balance, ...)
with the ghost robot showing the other choice, lets the plots fill and saves
``docs/demo/<scene>.png`` (and ``docs/demo.png`` from the panda scene).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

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

from hqp.demos import SCENES, build_app  # noqa: E402

DOCS = HERE.parents[1] / "docs"


def _panda(app) -> None:
    below = np.array([0.5, 0.05, 0.2])
    app.move_obstacle(0, below)
    r = app.obstacles[0].obstacle.bounding_radius
    app.set_target(0, below + np.array([0.0, 0.0, r + 0.03]))
    app.set_ghost("backend: successive")


def _planar(app) -> None:
    obstacle = app.obstacles[0].obstacle
    app.set_target(0, obstacle.position + np.array([0.0, obstacle.bounding_radius + 0.07, 0.0]))
    app.set_ghost("order: tracking over obstacle")


def _dual_arm(app) -> None:
    app.set_parameter("gap", 0.08)
    app.set_ghost("order: tracking over collision")


def _humanoid(app) -> None:
    start = app.scene.targets[0].initial.translation
    app.set_target(0, start + np.array([0.6, 0.0, -0.2]))
    app.set_ghost("order: tracking over balance")


def _skiing(app) -> None:
    app.set_ghost("order: inclination over stability")


def _legged(app) -> None:
    start = app.scene.targets[0].initial.translation
    app.set_target(0, start + np.array([0.08, 0.08, 0.0]))
    app.set_ghost("order: lean over balance")


def _torque(app) -> None:
    app.move_obstacle(0, np.array([-0.1, 0.22, 0.62]))
    app.set_ghost("scheme: impedance")


def _cspace(app) -> None:
    app.press("Plan to B")


def _state(name: str, *states: str) -> Callable:
    """Until entry ``name``'s verdict is one of ``states``."""
    return lambda app: any(v.name == name and v.state in states for v in app.verdicts)


#: Scene -> (set-up, seconds to let the plots fill, then until this holds (or 15 s more)).
SETUPS: dict[str, tuple[Callable, float, Callable]] = {
    "panda": (_panda, 6.0, _state("tracking", "gave way")),
    "planar": (_planar, 6.0, _state("tracking", "gave way")),
    "dual_arm": (_dual_arm, 6.0, _state("slave", "gave way")),
    "humanoid": (_humanoid, 7.0, _state("tracking", "gave way")),
    "skiing": (_skiing, 6.0, _state("inclination", "gave way")),
    "legged": (_legged, 6.0, _state("body lean", "gave way")),
    "torque": (_torque, 6.0, lambda app: True),
    "cspace": (_cspace, 4.0, lambda app: app.scene.cspace.path is not None),
}


def _shrink(path: Path) -> None:
    """Save the PNG in 256 colours (Pillow), a third of the size, if Pillow is installed."""
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover
        return
    with Image.open(path) as image:
        image.convert("RGB").quantize(256, dither=Image.Dither.NONE).save(path, optimize=True)


def shoot(scene: str, out: Path, playwright) -> None:
    """One scene's screenshot."""
    server = start_viser_server()
    app = build_app(scene, server, preload_scenes=False)
    try:
        browser = playwright.chromium.launch(
            executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
        )
        page = browser.new_context(viewport=dict(VIEWPORT), device_scale_factor=1).new_page()
        open_viser(page, server, nodes=[f"/hqp/{scene}/robot/visual"], timeout=90.0)
        for button in page.locator(".mantine-Notification-closeButton").all():
            button.click()
        time.sleep(1.0)
        setup, seconds, ready = SETUPS[scene]
        setup(app)
        time.sleep(seconds)
        deadline = time.monotonic() + 15.0
        while not ready(app) and time.monotonic() < deadline:
            time.sleep(0.05)
        wait_for_frames(page)
        page.screenshot(path=str(out))
        browser.close()
        _shrink(out)
    finally:
        app.stop()
        server.stop()
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} kB)")


def main(scenes: list[str]) -> None:
    from playwright.sync_api import sync_playwright

    (DOCS / "demo").mkdir(exist_ok=True)
    with sync_playwright() as playwright:
        for scene in scenes:
            shoot(scene, DOCS / "demo" / f"{scene}.png", playwright)
            if scene == "panda":
                (DOCS / "demo.png").write_bytes((DOCS / "demo" / "panda.png").read_bytes())


if __name__ == "__main__":
    main(sys.argv[1:] or list(SCENES))
