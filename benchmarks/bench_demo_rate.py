"""Measure the demo's control loop with browser tabs connected (headless Chromium).

    python benchmarks/bench_demo_rate.py [--scene panda] [--obstacles 5] [--seconds 10]
                                         [--tabs 1] [--full-rendering]

A benchmark, not a test: the rate depends on the machine and its load. Starts the
demo with the target animated (so the robot, the segments and the readouts change every
tick), opens ``--tabs`` pages, waits until they have drawn the scene, discards 2 s of
warm-up and prints the achieved rate and tick-time percentiles. ``hqp demo --measure``
does the same without a browser.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# The browser harness of the real-browser tests (Chromium path, flags, readiness waits).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "e2e"))

from viser_harness import (
    CHROMIUM_ARGS,
    CHROMIUM_PATH,
    VIEWPORT,
    start_viser_server,
    wait_for_scene_nodes,
    wait_until,
)

from hqp.demos import build_app


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="panda")
    parser.add_argument("--obstacles", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--tabs", type=int, default=1)
    parser.add_argument("--full-rendering", action="store_true")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    server = start_viser_server()
    app = build_app(
        args.scene, server, obstacles=args.obstacles, animate=True,
        light_rendering=not args.full_rendering,
    )  # fmt: skip
    url = f"http://127.0.0.1:{server.get_port()}/"
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
            )
            pages = []
            for _ in range(args.tabs):
                page = browser.new_context(viewport=dict(VIEWPORT)).new_page()
                page.goto(url, wait_until="domcontentloaded")
                wait_for_scene_nodes(page, [app.targets[0].gizmo.name], timeout=60.0)
                pages.append(page)
            wait_until(lambda: len(server.get_clients()) == args.tabs, 30.0, "tabs missing")
            time.sleep(2.0)
            app.stats.reset()
            load0 = os.getloadavg()[0]
            time.sleep(args.seconds)
            snap = app.snapshot()
            load1 = os.getloadavg()[0]
            browser.close()
    finally:
        app.stop()
        server.stop()
    print(
        f"{args.scene}, {len(app.obstacles)} obstacles, {args.tabs} tab(s), "
        f"{'full' if args.full_rendering else 'light'} rendering, {args.seconds:g} s: "
        f"{snap.describe()} (load average {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores)"
    )


if __name__ == "__main__":
    main()
