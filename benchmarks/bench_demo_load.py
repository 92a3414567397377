"""The demo server under load, the long version: real browser tabs, or bad traffic, for longer.

    python benchmarks/bench_demo_load.py [--tabs 10] [--dragging 6] [--closing 5] [--rounds 5]
    python benchmarks/bench_demo_load.py --traffic [--seconds 20]

A benchmark, not a test (the figures depend on the machine and its load); the
short versions are tests/e2e/test_demo_load.py and tests/test_demo_traffic.py.

The first form runs the panda demo (control loop at 100 Hz) and
``browser_tab_load`` from tests/_demo_clients.py: ``--tabs`` headless Chromium
tabs open at once, ``--dragging`` of them drag the target with the real mouse,
``--closing`` are closed mid-drag and reopened, ``--rounds`` times, then a new tab
drags the hand. The second form attacks the port for ``--seconds`` each with
garbage connections, half-open connections held open, and an unpaced drag flood
from a separate process (slowed, then closed by the server: the flood restarts).

Both print the loop's rate sampled every 0.5 s over the run (median, min; each
sample is the rate over the previous 2 s), the mean rate (ticks / seconds), the
tick-time percentiles, the CPU shares of the loop thread and of viser's event
loop and the time they waited for a core, and the load average.
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "e2e"))

from _demo_clients import (
    FakeTab,
    LoopWindow,
    browser_tab_load,
    start_flood,
    wait_until,
)
from viser_harness import CHROMIUM_ARGS, CHROMIUM_PATH, start_viser_server

from hqp.demos import build_app


class RateSampler:
    """``app.snapshot().rate_hz`` every ``period`` s in a thread (the rate over the last 2 s)."""

    def __init__(self, app, period: float = 0.5) -> None:
        self.app, self.period = app, period
        self.samples: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> RateSampler:
        time.sleep(2.0)  # a full rate window after the stats reset
        self._thread.start()
        return self

    def __exit__(self, *_exc) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            self.samples.append(self.app.snapshot().rate_hz)

    def describe(self) -> str:
        s = self.samples or [0.0]
        return (
            f"loop rate sampled every {self.period:g} s: median {statistics.median(s):.1f} Hz, "
            f"min {min(s):.1f} Hz, {sum(v < 90.0 for v in s)} of {len(s)} samples under 90 Hz"
        )


def run_tabs(args: argparse.Namespace) -> None:
    from playwright.sync_api import sync_playwright

    server = start_viser_server()
    app = build_app("panda", server, preload_scenes=False)
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=str(CHROMIUM_PATH), headless=True, args=list(CHROMIUM_ARGS)
            )
            t0 = time.monotonic()
            app.stats.reset()
            with RateSampler(app) as sampler:
                result = browser_tab_load(
                    app, browser, tabs=args.tabs, dragging=args.dragging,
                    closing=args.closing, rounds=args.rounds, log=print,
                )  # fmt: skip
            browser.close()
        print(f"{time.monotonic() - t0:.0f} s wall; {result}")
        print(sampler.describe())
        print(f"reported errors: {list(app.errors) or 'none'}; clients left: "
              f"{len(server.get_clients())}")  # fmt: skip
    finally:
        app.stop()
        server.stop()


def garbage(port: int, seconds: float) -> int:
    rng, sent, deadline = random.Random(13), 0, time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.create_connection(("127.0.0.1", port), timeout=5.0) as sock:
            try:
                sock.sendall(rng.randbytes(rng.randint(1, 4096)))
            except OSError:
                pass
        sent += 1
    return sent


def half_open(port: int, seconds: float, count: int = 200) -> int:
    held = []
    try:
        for i in range(count):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
            sock.sendall([b"", b"GET / HTTP/1.1\r\n", b"GE"][i % 3])
            held.append(sock)
        time.sleep(seconds)
    finally:
        for sock in held:
            sock.close()
    return len(held)


def flood(app, seconds: float) -> int:
    target, restarts, deadline = app.targets[0].gizmo, 0, time.monotonic() + seconds
    while time.monotonic() < deadline:
        process = start_flood(app.server.get_port(), target.name, deadline - time.monotonic(),
                              wxyz=tuple(target.wxyz))  # fmt: skip
        process.communicate()
        restarts += 1
    return restarts


def run_traffic(args: argparse.Namespace) -> None:
    server = start_viser_server()
    app = build_app("panda", server, preload_scenes=False)
    port = server.get_port()
    try:
        wait_until(lambda: app.ticks > 30, 10.0, "the loop never started")
        watcher = FakeTab(port, keep=False)
        attacks = [
            ("garbage connections", lambda: f"{garbage(port, args.seconds)} connections"),
            ("half-open connections held", lambda: f"{half_open(port, args.seconds)} held"),
            ("unpaced drag flood", lambda: f"{flood(app, args.seconds)} flood processes"),
        ]
        for what, attack in attacks:
            window = LoopWindow(app).start()
            with RateSampler(app) as sampler:
                done = attack()
            report = window.stop()
            print(f"{what} for {args.seconds:g} s ({done}): {report}")
            print(f"  {sampler.describe()}")
        tab = FakeTab(port)
        assert tab.replayed.wait(10.0), "a new tab got no scene"
        print(f"then a new tab got {tab.count()} messages; watcher open: "
              f"{not watcher.closed.is_set()}; errors: {list(app.errors) or 'none'}")  # fmt: skip
        tab.close()
        watcher.close()
    finally:
        app.stop()
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tabs", type=int, default=10)
    parser.add_argument("--dragging", type=int, default=6)
    parser.add_argument("--closing", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--traffic", action="store_true", help="socket-level attacks instead")
    parser.add_argument("--seconds", type=float, default=20.0, help="per attack (--traffic)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start")
    run_traffic(args) if args.traffic else run_tabs(args)


if __name__ == "__main__":
    main()
