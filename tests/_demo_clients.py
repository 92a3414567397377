"""Fake browser clients of the demo's viser server, and what the server costs while they run.

Used by tests/test_demo_traffic.py (socket level), tests/e2e/test_demo_load.py and
benchmarks/bench_demo_load.py.

* :class:`FakeTab` speaks viser's client protocol over a real websocket (the
  ``viser-v<version>`` subprotocol, msgpack messages up; zstd-compressed msgpack
  windows down), reads everything the server sends and keeps the decoded messages,
  so a test can check what a new tab would be given (robot meshes, gizmos, panel)
  and drag a gizmo the way the page does (``TransformControls*`` messages).
* Run as a script, this file is a separate process (so that its CPU time and GIL
  are not the server's): ``flood`` sends transform updates as fast as it can (or
  at ``--rate``), ``tabs`` keeps ``--count`` reading tabs connected. Each prints one
  JSON line when done.
* :class:`LoopWindow` measures the demo's loop over a stretch of time: the mean
  rate (ticks / seconds), the tick percentiles, and from /proc the CPU time and
  the run-queue wait (runnable, but no free core) of the loop thread and of
  viser's event-loop thread, the server process's CPU and the load average:
  enough to tell a server that is too slow from a machine that is too busy. It
  also counts the cyclic garbage collector's pauses, which stop every thread.
* :func:`standalone_heap` (from ``_gc_pauses``) freezes the test process's heap while a
  demo runs in it: the demo then pays for its own garbage, as in ``hqp demo``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import viser
import zstandard
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parent / "e2e"))  # the browser harness
from _gc_pauses import GcPauses
from viser_harness import wait_until as _harness_wait_until

SUBPROTOCOL = f"viser-v{viser.__version__}"

# What the page sends first: viser registers a client on its first camera message.
CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (0.35, 0.15, 0.35, 0.85),
    "position": (1.6, -1.6, 1.0),
    "fov": 1.3,
    "near": 0.01,
    "far": 100.0,
    "image_height": 540,
    "image_width": 960,
    "look_at": (0.0, 0.0, 0.3),
    "up_direction": (0.0, 0.0, 1.0),
}


def encode(message: dict[str, Any]) -> bytes:
    """A client -> server message as the page sends it (plain msgpack with a ``type``)."""
    return msgspec.msgpack.encode(message)


def decode_window(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one server -> client frame (viser's hybrid zstd/msgpack layout)."""
    inner = int.from_bytes(frame[:8], "little")
    size = int.from_bytes(frame[8:16], "little")
    payload = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + size], max_output_size=inner)
    return msgspec.msgpack.decode(payload)["messages"]


def transform_update(name: str, position: Sequence[Any], wxyz: Sequence[Any]) -> dict[str, Any]:
    """The message a page sends while a transform-controls gizmo is dragged."""
    return {
        "type": "TransformControlsUpdateMessage",
        "name": name,
        "wxyz": tuple(float(v) if isinstance(v, (int, float)) else v for v in wxyz),
        "position": tuple(float(v) if isinstance(v, (int, float)) else v for v in position),
        "owner": "",
    }


class FakeTab:
    """A websocket client that behaves like a page: camera first, then reads everything.

    Args:
        port: The demo server's port on 127.0.0.1.
        keep: Keep the decoded messages (``messages``); ``False`` only counts them.
    """

    def __init__(self, port: int, *, keep: bool = True, timeout: float = 10.0) -> None:
        self.port = port
        self.keep = keep
        self.messages: list[dict[str, Any]] = []
        self.received = 0
        self.replayed = threading.Event()
        self.closed = threading.Event()
        self.error: BaseException | None = None
        self._lock = threading.Lock()
        self.ws = connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            max_size=None,
            open_timeout=timeout,
            compression=None,
        )
        self._reader = threading.Thread(target=self._read, name="fake-tab", daemon=True)
        self._reader.start()
        self.send(CAMERA)

    def send(self, message: dict[str, Any]) -> None:
        self.ws.send(encode(message))

    def _read(self) -> None:
        try:
            for frame in self.ws:
                assert isinstance(frame, bytes)
                window = decode_window(frame)
                with self._lock:
                    self.received += len(window)
                    if self.keep:
                        self.messages.extend(window)
                if any(m.get("type") == "ReplayDoneMessage" for m in window):
                    self.replayed.set()
        except Exception as error:  # the connection closed (or a frame did not decode)
            self.error = error
        finally:
            self.closed.set()

    def since(self, start: int) -> list[dict[str, Any]]:
        """The messages received after the first ``start`` ones."""
        with self._lock:
            return list(self.messages[start:])

    def count(self) -> int:
        with self._lock:
            return len(self.messages)

    def drag(
        self, name: str, path: Iterable[Sequence[float]], wxyz: Sequence[float], *, end: bool = True
    ) -> None:
        """Press the gizmo ``name``, move it through ``path``, release (unless ``end=False``)."""
        self.send({"type": "TransformControlsDragStartMessage", "name": name, "owner": ""})
        for p in path:
            self.send(transform_update(name, p, wxyz))
        if end:
            self.send({"type": "TransformControlsDragEndMessage", "name": name, "owner": ""})

    def close(self) -> None:
        """A clean close (close frame)."""
        self.ws.close()
        self.closed.wait(5.0)

    def abort(self) -> None:
        """Drop the TCP connection without a close frame (RST): a crashed or killed tab."""
        sock = self.ws.socket
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        sock.close()
        self.closed.wait(5.0)


def raw_websocket(port: int) -> socket.socket:
    """A raw socket that completed viser's websocket handshake (for hand-made frames)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    sock.sendall(
        (
            "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
        ).encode()
    )
    reply = b""
    while b"\r\n\r\n" not in reply:
        chunk = sock.recv(4096)
        assert chunk, f"the server closed during the handshake: {reply!r}"
        reply += chunk
    assert reply.startswith(b"HTTP/1.1 101"), reply[:200]
    return sock


def masked_frame(opcode: int, payload: bytes, *, fin: bool = True, rsv: int = 0) -> bytes:
    """A client -> server websocket frame (RFC 6455), masked as clients must."""
    head = bytes([(0x80 if fin else 0) | (rsv << 4) | opcode])
    n = len(payload)
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 1 << 16:
        head += bytes([0x80 | 126]) + n.to_bytes(2, "big")
    else:
        head += bytes([0x80 | 127]) + n.to_bytes(8, "big")
    mask = os.urandom(4)
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def closed_by_peer(sock: socket.socket, timeout: float) -> bool:
    """Whether the server closes ``sock`` (EOF or reset) within ``timeout`` s (reads away data)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            if not sock.recv(1 << 16):
                return True
        except TimeoutError:
            return False
        except OSError:
            return True
    return False


# ------------------------------------------------------------------ the server's costs
def listening_addresses(port: int) -> set[str]:
    """Addresses with a socket in LISTEN state on ``port`` (Linux /proc/net/tcp{,6})."""
    found = set()
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.split(":")
            if state != "0A" or int(port_hex, 16) != port:
                continue
            raw = bytes.fromhex(address)
            if width == 8:
                found.add(".".join(str(b) for b in raw[::-1]))
            else:  # four little-endian 32-bit words
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                found.add(b"".join(words).hex())
    return found


def rss_mb(pid: int | str = "self") -> float:
    """Resident memory of a process (MB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    """File descriptors this process holds."""
    return len(os.listdir("/proc/self/fd"))


def thread_times(native_id: int) -> tuple[float, float]:
    """(CPU seconds, run-queue wait seconds) of one of our threads (/proc schedstat)."""
    on_cpu, waiting, _ = Path(f"/proc/self/task/{native_id}/schedstat").read_text().split()
    return int(on_cpu) / 1e9, int(waiting) / 1e9


def process_cpu(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def descendants(root: int) -> list[int]:
    """Every process below ``root`` in the process tree."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            children.setdefault(ppid, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def browser_pids() -> list[int]:
    """Chromium processes started by this process (Playwright's driver and its browsers)."""
    pids = []
    for pid in descendants(os.getpid()):
        try:
            if "chrom" in Path(f"/proc/{pid}/comm").read_text():
                pids.append(pid)
        except OSError:
            continue
    return pids


@dataclass
class LoopReport:
    """What a :class:`LoopWindow` measured."""

    seconds: float
    ticks: int
    mean_hz: float
    describe: str
    loop_cpu: float  # share of one core the loop thread ran
    loop_wait: float  # share of the time it was runnable but waited for a core
    event_cpu: float  # the same for viser's event-loop thread
    event_wait: float
    server_cpu: float  # the whole server process (all threads), share of one core
    browser_cpu: float  # this process's Chromium children, share of one core
    load: tuple[float, float]  # 1-min load average at start and end
    cores: int = field(default_factory=lambda: os.cpu_count() or 1)
    gc: GcPauses | None = None  # the garbage collector's pauses (every thread stops)

    def __str__(self) -> str:
        return (
            f"{self.mean_hz:.1f} Hz mean over {self.seconds:.1f} s ({self.describe}); "
            f"loop thread {100 * self.loop_cpu:.0f} % CPU, {100 * self.loop_wait:.0f} % waiting "
            f"for a core; viser event loop {100 * self.event_cpu:.0f} % CPU, "
            f"{100 * self.event_wait:.0f} % waiting; server process {100 * self.server_cpu:.0f} %;"
            f" browsers {100 * self.browser_cpu:.0f} %; load {self.load[0]:.1f} -> "
            f"{self.load[1]:.1f} on {self.cores} cores"
            + ("" if self.gc is None else f"; {self.gc}")
        )


class LoopWindow:
    """Measure the demo's loop from :meth:`start` to :meth:`stop` (see :class:`LoopReport`).

    Args:
        app: A running :class:`hqp.demos.App`.
    """

    def __init__(self, app: Any) -> None:
        self.app = app
        self._loop_tid = app._loop._thread.native_id
        self._event_tid = app.server._websock_server._server_thread.native_id

    def start(self) -> LoopWindow:
        self.app.stats.reset()
        self._t0 = time.perf_counter()
        self._loop0 = thread_times(self._loop_tid)
        self._event0 = thread_times(self._event_tid)
        self._cpu0 = process_cpu(os.getpid())
        self._browsers = {pid: process_cpu(pid) for pid in browser_pids()}
        self._load0 = os.getloadavg()[0]
        self._gc = GcPauses().start()
        return self

    def stop(self) -> LoopReport:
        seconds = time.perf_counter() - self._t0
        self._gc.stop()
        snapshot = self.app.snapshot()  # every tick since start(), paused ones too
        ticks = snapshot.ticks
        loop1, event1 = thread_times(self._loop_tid), thread_times(self._event_tid)
        browsers = {pid: process_cpu(pid) for pid in browser_pids()}
        browser = sum(cpu - self._browsers.get(pid, 0.0) for pid, cpu in browsers.items())
        return LoopReport(
            seconds=seconds,
            ticks=ticks,
            mean_hz=ticks / seconds,
            describe=snapshot.describe(),
            loop_cpu=(loop1[0] - self._loop0[0]) / seconds,
            loop_wait=(loop1[1] - self._loop0[1]) / seconds,
            event_cpu=(event1[0] - self._event0[0]) / seconds,
            event_wait=(event1[1] - self._event0[1]) / seconds,
            server_cpu=(process_cpu(os.getpid()) - self._cpu0) / seconds,
            browser_cpu=browser / seconds,
            load=(self._load0, os.getloadavg()[0]),
            gc=self._gc,
        )


def wait_until(predicate: Callable[[], Any], timeout: float, message: str | Callable[[], str]):
    """Poll ``predicate`` every 10 ms until truthy (returned); fail with ``message``."""
    return _harness_wait_until(predicate, timeout, message, interval=0.01)


# ------------------------------------------------------------------ separate processes
def start_flood(
    port: int, name: str, seconds: float, *, rate: float = 0.0, wxyz: Sequence[float]
) -> Any:
    """A process that drags gizmo ``name`` with ``rate`` updates/s (0: as fast as it can)."""
    import subprocess

    # "--wxyz=...": the value may start with "-", which argparse takes for an option.
    command = [sys.executable, __file__, "flood", "--port", str(port), "--name", name,
               "--seconds", str(seconds), "--rate", str(rate),
               "--wxyz=" + ",".join(repr(float(v)) for v in wxyz)]  # fmt: skip
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def flood_path(k: int) -> tuple[float, float, float]:
    """The k-th position a flood sends: a 10 cm circle in front of the Panda."""
    phase = 2.0 * math.pi * k / 2000.0
    return (0.45, 0.1 * math.sin(phase), 0.4 + 0.1 * (1.0 - math.cos(phase)))


def _flood(args: argparse.Namespace) -> dict[str, Any]:
    tab = FakeTab(args.port, keep=False)
    tab.replayed.wait(20.0)
    wxyz = tuple(float(v) for v in args.wxyz.split(","))
    tab.send({"type": "TransformControlsDragStartMessage", "name": args.name, "owner": ""})
    t0 = time.perf_counter()
    sent = 0
    closed: dict[str, Any] | None = None  # the server's close frame, if it closed us
    try:
        while True:
            elapsed = time.perf_counter() - t0
            if elapsed >= args.seconds:
                break
            for _ in range(50):  # a batch, then look at the clock
                tab.send(transform_update(args.name, flood_path(sent), wxyz))
                sent += 1
            if args.rate > 0:
                ahead = sent / args.rate - (time.perf_counter() - t0)
                if ahead > 0:
                    time.sleep(ahead)
        tab.send({"type": "TransformControlsDragEndMessage", "name": args.name, "owner": ""})
    except ConnectionClosed as error:
        frame = error.rcvd
        closed = {"code": None if frame is None else frame.code,
                  "reason": None if frame is None else frame.reason,
                  "after": time.perf_counter() - t0}  # fmt: skip
    elapsed = time.perf_counter() - t0
    last = flood_path(sent - 1)
    tab.close()
    return {"sent": sent, "seconds": elapsed, "rate": sent / elapsed, "last": last,
            "closed": closed}  # fmt: skip


def _tabs(args: argparse.Namespace) -> dict[str, Any]:
    tabs = [FakeTab(args.port, keep=False) for _ in range(args.count)]
    for tab in tabs:
        tab.replayed.wait(60.0)
    print(json.dumps({"connected": len(tabs)}), flush=True)
    time.sleep(args.seconds)
    received = [tab.received for tab in tabs]
    for tab in tabs:
        tab.close()
    return {"tabs": len(tabs), "received": received, "cpu": process_cpu(os.getpid())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    flood = sub.add_parser("flood", help="drag a gizmo with a stream of transform updates")
    flood.add_argument("--port", type=int, required=True)
    flood.add_argument("--name", required=True)
    flood.add_argument("--seconds", type=float, default=3.0)
    flood.add_argument("--rate", type=float, default=0.0, help="updates/s (0: unpaced)")
    flood.add_argument("--wxyz", default="1,0,0,0")
    tabs = sub.add_parser("tabs", help="keep reading tabs connected (no rendering)")
    tabs.add_argument("--port", type=int, required=True)
    tabs.add_argument("--count", type=int, default=10)
    tabs.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    result = _flood(args) if args.command == "flood" else _tabs(args)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()


# ------------------------------------------------------------------ real browser tabs
@dataclass
class TabLoadResult:
    """What :func:`browser_tab_load` did and measured."""

    report: LoopReport
    tabs: int  # open at once
    opened: int  # page loads in all (the reopened ones and the last new tab too)
    drags: int  # drags started with the real mouse
    closed_mid_drag: int
    updates: int  # drag updates the server handled
    load_seconds: list[float]  # per page: goto until the robot and gizmos are mounted
    new_tab_seconds: float  # the last new tab: goto until its drag moved the hand

    def __str__(self) -> str:
        loads = sorted(self.load_seconds)
        return (
            f"{self.tabs} tabs open at once, {self.opened} page loads (median "
            f"{loads[len(loads) // 2]:.1f} s, max {loads[-1]:.1f} s), {self.drags} mouse drags "
            f"({self.closed_mid_drag} tabs closed mid-drag and reopened), {self.updates} drag "
            f"updates handled; a new tab dragged the hand in {self.new_tab_seconds:.1f} s; "
            f"{self.report}"
        )


def browser_tab_load(
    app: Any,
    browser: Any,
    *,
    tabs: int = 10,
    dragging: int = 6,
    closing: int = 5,
    rounds: int = 1,
    steps: int = 6,
    new_tab_drag: bool = True,
    log: Callable[[str], None] = lambda _text: None,
) -> TabLoadResult:
    """Open ``tabs`` Chromium pages at once on a running demo, drag, close mid-drag, reopen.

    Each round: ``dragging`` of the tabs press the target's x arrow with the real mouse
    (every tab's camera starts 1.3 m from the target), move in interleaved ``steps``,
    each tab its own distance up; after half of them the first
    ``closing`` tabs are closed with the button down, the others release; then as
    many new tabs are opened and wait for the scene. At the end one more tab opens,
    drags the target up and the hand must follow. The loop is measured from the first
    page load to the end (:class:`LoopWindow`).

    Needs tests/e2e on ``sys.path`` (viser_harness) and a Playwright ``browser``.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent / "e2e"))
    import numpy as np
    from viser_harness import (
        PinholeCamera,
        canvas_box,
        gizmo_arrow_point,
        wait_for_frames,
        wait_for_scene_nodes,
    )

    server = app.server
    url = f"http://127.0.0.1:{server.get_port()}/"
    target = app.targets[0].gizmo
    nodes = [target.name, *(o.gizmo.name for o in app.obstacles), f"{app._base}/robot/visual"]
    counter = itertools.count()
    handled = [0]

    @target.on_update
    async def _(event: Any) -> None:
        if event.phase == "update":
            handled[0] += 1

    def open_tab(big: bool = False) -> tuple[Any, Any]:
        # A distinct width per tab: its client is the one reporting that canvas width.
        # Tabs that drag get a 1280x540 page: the canvas (right of the readouts
        # panel) is centred on the target, and at 960 px its centre lay under the
        # floating control panel, which took every press (0 drag updates). The
        # others 720x360: ten software-rendered canvases share two cores.
        k = next(counter) % 30
        width, height = (1280 + 8 * k, 540) if big else (720 + 8 * k, 360)
        context = browser.new_context(viewport={"width": width, "height": height})
        page = context.new_page()
        page.goto(url, wait_until="commit")
        return context, page

    def mounted(page: Any, t0: float) -> float:
        wait_for_scene_nodes(page, nodes, timeout=120.0)
        return time.monotonic() - t0

    def client_of(page: Any) -> Any:
        width = round(canvas_box(page).width)
        return wait_until(
            lambda: next(
                (c for c in server.get_clients().values() if c.camera.image_width == width), None
            ),
            30.0,
            f"no client reports a {width} px wide canvas",
        )

    # Every tab starts with its camera 1.3 m from the target (posing each one from the
    # server and waiting for its echo takes ~20 s a tab when ten share two cores).
    look_at = np.array(target.position)
    eye = look_at + np.array([0.9, -0.9, 0.35])
    server.initial_camera.position = tuple(eye)
    server.initial_camera.look_at = tuple(look_at)
    server.initial_camera.up = (0.0, 0.0, 1.0)

    def camera_of(page: Any) -> Any:
        client = client_of(page)
        wait_until(
            lambda: np.allclose(client.camera.position, eye, atol=1e-3),
            30.0,
            lambda: f"a tab's camera is at {client.camera.position}, not {eye}",
        )
        return PinholeCamera.from_client(client, canvas_box(page))

    loads: list[float] = []
    drags = closed = 0
    window = LoopWindow(app).start()
    t0 = time.monotonic()

    def note(text: str) -> None:
        log(f"{time.monotonic() - t0:6.1f} s  {text}; loop {app.snapshot().rate_hz:.0f} Hz")

    # All at once, then wait for all; the dragging tabs first in the list.
    open_tabs = [open_tab(big=i < dragging) for i in range(tabs)]
    loads += [mounted(page, t0) for _, page in open_tabs]
    wait_until(lambda: len(server.get_clients()) == tabs, 30.0, f"{tabs} clients")
    note(f"{tabs} tabs mounted the scene")
    for round_ in range(rounds):
        start = np.array(target.position)
        wxyz = tuple(float(v) for v in target.wxyz)
        # The x arrow: the hand sits on the target, and its body (above the
        # fingertips' frame) covers the z arrow from these cameras (every press
        # on the z arrow missed: 0 drag updates, with one tab as with ten).
        x_axis = tuple(np.array(gizmo_arrow_point(start, wxyz, "x", 1.0)) - start)
        grab = gizmo_arrow_point(start, wxyz, "x", float(target.scale))
        pressed = []
        for i, (_, page) in enumerate(open_tabs[:dragging]):
            cam = camera_of(page)
            p = np.array(cam.project(grab))
            along = cam.screen_direction(grab, x_axis)
            page.mouse.move(*p)
            wait_for_frames(page)
            page.mouse.down()
            pressed.append((page, p, along * (20.0 + 4.0 * i)))  # each tab its own distance
        drags += len(pressed)
        note(f"round {round_ + 1}: {len(pressed)} tabs pressed the target's arrow")
        for step in range(1, steps + 1):
            if step == steps // 2:  # mid-drag: the first `closing` tabs go, button down
                for context, _ in open_tabs[:closing]:
                    context.close()
                pressed = pressed[closing:]
                closed += closing
            for page, p, delta in pressed:
                page.mouse.move(*(p + delta * step / steps), steps=2)
        for page, _, _ in pressed:
            page.mouse.up()
        wait_until(
            lambda: len(server.get_clients()) == tabs - closing, 15.0, "closed tabs still there"
        )
        wait_until(
            lambda: not server.scene._active_transform_drag_handles, 5.0, "drags left behind"
        )
        note(f"round {round_ + 1}: {closing} tabs closed mid-drag, {len(pressed)} released")
        t1 = time.monotonic()
        reopened = [open_tab(big=True) for _ in range(closing)]
        loads += [mounted(page, t1) for _, page in reopened]
        # The reopened tabs (big) drag next round, with the one that released.
        open_tabs = reopened + open_tabs[closing:]
        wait_until(lambda: len(server.get_clients()) == tabs, 30.0, f"{tabs} clients again")
        note(f"round {round_ + 1}: {closing} tabs reopened")

    # A new tab gets a working scene: its drag of the target moves the hand.
    t2 = time.monotonic()
    context, page = open_tab(big=True)
    loads.append(mounted(page, t2))
    note("a new tab mounted the scene")
    start = np.array(target.position)
    wxyz = tuple(float(v) for v in target.wxyz)
    if not new_tab_drag:  # the target moved by the server: every tab, the new one too
        app.set_target(0, start + np.array([0.0, 0.0, 0.1]))
    cam = camera_of(page)
    # The x arrow: by now the hand sits on the target, and its body (above the
    # fingertips' frame) covers the z arrow from this camera.
    x_axis = np.array(gizmo_arrow_point(start, wxyz, "x", 1.0)) - start
    grab = gizmo_arrow_point(start, wxyz, "x", float(target.scale))
    p = np.array(cam.project(grab))
    for attempt in range(3 if new_tab_drag else 0):  # a missed press (the page settling)
        page.mouse.move(*p)
        wait_for_frames(page)
        page.mouse.down()
        page.mouse.move(*(p + 40.0 * cam.screen_direction(grab, tuple(x_axis))), steps=8)
        page.wait_for_timeout(50)
        page.mouse.up()
        drags += 1
        try:
            wait_until(
                lambda: abs((np.array(target.position) - start) @ x_axis) > 0.05,
                15.0,
                "the new tab's drag",
            )
            break
        except AssertionError:
            if attempt == 2:
                raise
            note("the new tab's press missed the arrow; again")
    goal = np.array(target.position)
    wait_until(
        lambda: np.allclose(app.scene.targets[0].task.target.translation, goal, atol=1e-9),
        5.0,
        "the new tab's drag never reached the task",
    )
    ee = app.scene.robot.ee_frame
    wait_until(
        lambda: np.linalg.norm(app.state().position(ee) - goal) < 0.01,
        15.0,
        lambda: f"hand at {app.state().position(ee)}, target {goal}",
    )
    new_tab = time.monotonic() - t2
    report = window.stop()
    note("the new tab's drag moved the hand")
    for ctx, _ in [*open_tabs, (context, page)]:
        ctx.close()
    return TabLoadResult(
        report=report,
        tabs=tabs,
        opened=len(loads),
        drags=drags,
        closed_mid_drag=closed,
        updates=handled[0],
        load_seconds=loads,
        new_tab_seconds=new_tab,
    )
