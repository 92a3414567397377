"""Measure the demo's loop with browser tabs connected (headless Chromium), and its scene switches.

    python benchmarks/bench_demo_rate.py [--scene panda] [--obstacles 5] [--seconds 10]
                                         [--tabs 1] [--ghost MODE] [--full-rendering]
    python benchmarks/bench_demo_rate.py --switch [--rounds 2]

A benchmark, not a test: the rate depends on the machine and its load. The first
form starts the demo with the target animated (so the robot, the segments and the
readouts change every tick), optionally with a ghost robot (``--ghost "backend:
successive"``), opens ``--tabs`` pages, waits until they have drawn the scene,
discards 2 s of warm-up and prints the achieved rate and tick-time percentiles.
``hqp demo --measure`` does the same without a browser.

``--switch`` opens one page and switches through every scene from the Scene
dropdown, ``--rounds`` times; it prints, per scene, the server's switch (tick lock
held: teardown and build), how long the click took to go through (a page busy
drawing the previous scene in software WebGL answers late), and the time from the
click until the page has mounted the new robot. The first round may load robots
the background preload has not reached yet.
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

from hqp.demos import SCENES, build_app


def measure_rate(args: argparse.Namespace, playwright) -> None:
    server = start_viser_server()
    app = build_app(
        args.scene, server, obstacles=args.obstacles, animate=True,
        light_rendering=not args.full_rendering,
    )  # fmt: skip
    if args.ghost:
        app.set_ghost(args.ghost)
    url = f"http://127.0.0.1:{server.get_port()}/"
    try:
        browser = playwright.chromium.launch(
            executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
        )
        for _ in range(args.tabs):
            page = browser.new_context(viewport=dict(VIEWPORT)).new_page()
            page.goto(url, wait_until="domcontentloaded")
            wait_for_scene_nodes(page, [app.targets[0].gizmo.name], timeout=60.0)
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
    ghost = f", ghost {args.ghost!r}" if args.ghost else ""
    print(
        f"{args.scene}, {len(app.obstacles)} obstacles{ghost}, {args.tabs} tab(s), "
        f"{'full' if args.full_rendering else 'light'} rendering, {args.seconds:g} s: "
        f"{snap.describe()} (load average {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores)"
    )


def measure_switches(args: argparse.Namespace, playwright) -> None:
    server = start_viser_server()
    app = build_app("panda", server)
    builds: dict[str, float] = {}
    switch = app.switch_scene

    def timed(name: str) -> None:  # the server's part: tick lock held, teardown + build
        t0 = time.perf_counter()
        switch(name)
        builds[name] = time.perf_counter() - t0

    app.switch_scene = timed  # type: ignore[method-assign]
    try:
        browser = playwright.chromium.launch(
            executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
        )
        page = browser.new_context(viewport=dict(VIEWPORT)).new_page()
        page.goto(f"http://127.0.0.1:{server.get_port()}/", wait_until="domcontentloaded")
        wait_for_scene_nodes(page, ["/hqp/panda/robot/visual"], timeout=60.0)
        order = [s for s in SCENES if s != "panda"] + ["panda"]
        for round_ in range(args.rounds):
            for scene in order:
                t0 = time.monotonic()
                page.get_by_role("combobox", name="Scene").click()
                page.get_by_role("option", name=scene, exact=True).click()
                clicked = time.monotonic() - t0
                wait_until(lambda scene=scene: app.scene.name == scene, 30.0, scene)
                wait_for_scene_nodes(page, [f"/hqp/{scene}/robot/visual"], timeout=60.0)
                shown = time.monotonic() - t0
                build = builds.get(scene, 0.0)
                print(f"round {round_ + 1} {scene:<9} server {build:5.2f} s; page: click "
                      f"{clicked:5.2f} s, to the robot mounted {shown:5.2f} s")  # fmt: skip
        browser.close()
    finally:
        app.stop()
        server.stop()
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="panda")
    parser.add_argument("--obstacles", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--tabs", type=int, default=1)
    parser.add_argument("--ghost", default=None, help='e.g. "backend: successive"')
    parser.add_argument("--full-rendering", action="store_true")
    parser.add_argument("--switch", action="store_true", help="time the scene switches")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        if args.switch:
            measure_switches(args, playwright)
        else:
            measure_rate(args, playwright)


if __name__ == "__main__":
    main()
