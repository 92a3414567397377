"""The demo server under bad traffic, socket level (no browser): garbage, half-open, floods.

Each test runs the panda demo with its control loop (100 Hz) on a loopback viser
server, attacks the port for a few seconds, and asserts that the server still
answers, the loop kept above :data:`MIN_RATE` over the attack (the failure message
says whether the loop was slow or starved of CPU: its own CPU share against the
time it waited for a core), and that a new tab afterwards gets a working scene:
the robot's meshes, the gizmos and the panel, and a drag that moves the robot.

The clients are in tests/_demo_clients.py; the flood runs in a separate process so
that its CPU time and GIL are not the server's. ``python benchmarks/bench_demo_load.py``
measures the same with real browser tabs and for longer (figures in docs/demo.md).
"""

from __future__ import annotations

import json
import logging
import math
import os
import random
import socket
import threading
import time
import urllib.request

import msgspec
import numpy as np
import pytest
import viser
from _demo_clients import (
    CAMERA,
    FakeTab,
    LoopWindow,
    closed_by_peer,
    encode,
    listening_addresses,
    masked_frame,
    open_fds,
    raw_websocket,
    rss_mb,
    start_flood,
    transform_update,
    wait_until,
)
from _gc_pauses import standalone_heap

from hqp import cli
from hqp.demos import build_app
from hqp.demos import cli as demo_cli
from hqp.demos.inputs import MESSAGE_PATIENCE, MESSAGE_RATE

MIN_RATE = 90.0  # Hz, the loop's rate asked for is 100 Hz
#: The shortest window a rate is measured over: 400 ticks at 100 Hz, so the few
#: ticks a busy machine's scheduler costs stay well inside the 10 % margin (over
#: 2 s, a clean-clone CI run measured 89.99 Hz on the garbage test).
WINDOW_S = 4.0
NAN = math.nan


@pytest.fixture()
def demo():
    """The panda demo on 127.0.0.1, its loop running; stopped before the server."""
    with standalone_heap():
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        app = build_app("panda", server, preload_scenes=False)
        try:
            wait_until(lambda: app.ticks >= 30, 10.0, "the loop never started ticking")
            yield app
        finally:
            app.stop()
            server.stop()


def port_of(app) -> int:
    return app.server.get_port()


def assert_rate_held(report, what: str) -> None:
    """The loop's mean rate over an attack; the message tells slow from starved."""
    starved = report.loop_wait > 2 * report.loop_cpu
    why = (
        "the loop thread mostly waited for a core: the machine is busy, not the server"
        if starved
        else "the loop thread was not starved of CPU: the server itself fell behind"
    )
    assert report.mean_hz > MIN_RATE, f"{what}: {report}; {why}"


def assert_a_new_tab_gets_a_working_scene(app) -> FakeTab:
    """HTTP answers; a new websocket tab gets robot, gizmos and panel; its drag moves the arm."""
    port = port_of(app)
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5.0) as response:
        assert response.status == 200 and b"<html" in response.read(2048).lower()
    t0 = time.monotonic()
    tab = FakeTab(port)
    assert tab.replayed.wait(10.0), "a new tab never got the end of the scene's replay"
    replay = time.monotonic() - t0
    messages = tab.since(0)
    meshes = {m["name"] for m in messages if m["type"] == "GlbMessage"}
    gizmos = {m["name"] for m in messages if m["type"] == "TransformControlsMessage"}
    labels = {m["props"].get("label") for m in messages if isinstance(m.get("props"), dict)}
    target = app.targets[0].gizmo
    assert len([n for n in meshes if n.startswith("/hqp/panda/robot/visual/")]) >= 10, meshes
    assert target.name in gizmos and all(o.gizmo.name in gizmos for o in app.obstacles)
    assert {"Backend", "Scene", "Tracking gain"} <= labels, labels
    assert replay < 5.0, f"the scene took {replay:.1f} s to reach a new tab"

    # The tab drags the target 8 cm up; the server takes it and the arm follows.
    start = np.array(app.scene.targets[0].task.target.translation)
    goal = start + np.array([0.0, 0.0, 0.08])
    hand = app.state().position(app.scene.robot.ee_frame)
    seen = tab.count()
    path = [start + (goal - start) * k / 10 for k in range(1, 11)]
    tab.drag(target.name, [tuple(map(float, p)) for p in path], tuple(target.wxyz))
    wait_until(
        lambda: np.allclose(app.scene.targets[0].task.target.translation, goal, atol=1e-9),
        3.0,
        lambda: f"the drag never reached the task: {app.scene.targets[0].task.target}",
    )
    wait_until(
        lambda: (
            np.linalg.norm(hand - goal)
            - np.linalg.norm(app.state().position(app.scene.robot.ee_frame) - goal)
            > 0.02
        ),
        5.0,
        "the hand did not move 2 cm towards the dragged target",
    )
    poses = {m["name"] for m in tab.since(seen) if m["type"] == "SetOrientationMessage"}
    assert any(n.startswith("/hqp/panda/robot/visual/") for n in poses), poses
    assert app.running and np.isfinite(app.q).all()
    return tab


def websocket_log_lines(caplog) -> list[logging.LogRecord]:
    """What ``websockets`` logged at WARNING or above (INFO says every connection opened)."""
    return [
        r
        for r in caplog.records
        if r.name.startswith("websockets") and r.levelno >= logging.WARNING
    ]


# ---------------------------------------------------------------------- binding
def test_the_demo_listens_on_127_0_0_1_only_unless_a_host_is_asked_for():
    app = build_app("planar", start_loop=False, preload_scenes=False)  # the server it starts
    try:
        assert listening_addresses(app.server.get_port()) == {"127.0.0.1"}
    finally:
        app.server.stop()
    args = cli.build_parser().parse_args(["demo", "planar", "--host", "0.0.0.0", "--port", "0"])
    server = demo_cli.start_server(args.host, args.port)  # what `hqp demo --host 0.0.0.0` does
    try:
        assert listening_addresses(server.get_port()) == {"0.0.0.0"}
    finally:
        server.stop()


# ---------------------------------------------------------------------- garbage
def test_300_connections_of_random_bytes_keep_the_loop_above_90_hz_and_log_at_most_3_lines(
    demo, caplog
):
    caplog.set_level(logging.INFO, logger="websockets")
    rng = random.Random(13)
    port = port_of(demo)
    fds = open_fds()
    shapes = [
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03" + bytes(200),  # a TLS ClientHello
        b"GET / HTTP/1.1\r\nHost: x\r\n" + b"X-Long: " + b"a" * 70_000 + b"\r\n\r\n",
        b"BREW /pot HTCPCP/1.0\r\n\r\n",
        b"\x00" * 4096,
        b"GET /" + b"../" * 500 + b"etc/passwd HTTP/1.1\r\n\r\n",
    ]
    window = LoopWindow(demo).start()
    for i in range(300):
        payload = shapes[i] if i < len(shapes) else rng.randbytes(rng.randint(1, 4096))
        with socket.create_connection(("127.0.0.1", port), timeout=5.0) as sock:
            try:
                sock.sendall(payload)
            except OSError:
                pass  # the server already hung up on us
    time.sleep(max(0.0, WINDOW_S - (time.perf_counter() - window._t0)))
    report = window.stop()
    print(f"\n300 garbage connections: {report}")
    assert_rate_held(report, "300 garbage connections")
    wait_until(lambda: open_fds() <= fds + 2, 5.0, lambda: f"{open_fds()} fds, {fds} before")
    lines = websocket_log_lines(caplog)
    assert len(lines) <= 3, [r.getMessage() for r in lines]
    assert all(r.exc_info is None for r in lines)
    assert not demo.errors
    assert_a_new_tab_gets_a_working_scene(demo).close()


def test_200_half_open_connections_held_open_leave_the_loop_above_90_hz_and_let_a_new_tab_in(
    demo,
):
    port = port_of(demo)
    fds = open_fds()
    rss = rss_mb()
    handshake = (
        b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
    )
    held: list[socket.socket] = []
    window = LoopWindow(demo).start()
    try:
        for i in range(200):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
            if i % 4 == 1:
                sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # no blank line
            elif i % 4 == 2:
                sock.sendall(handshake)  # a websocket upgrade, never finished
            elif i % 4 == 3:
                sock.sendall(b"GE")  # half a request line
            held.append(sock)
        # Five websockets that complete the handshake, register as a tab and never read:
        # the server's sends to them back up (the Panda's meshes alone are megabytes).
        for _ in range(5):
            sock = raw_websocket(port)
            sock.sendall(masked_frame(0x2, encode(CAMERA)))
            held.append(sock)
        wait_until(lambda: len(demo.server.get_clients()) == 5, 5.0, "the 5 silent tabs")
        tab = assert_a_new_tab_gets_a_working_scene(demo)  # while all of them are open
        held_rss = rss_mb()  # each silent tab holds what was sent to it and not read
        time.sleep(2.0)
        report = window.stop()
        grown = rss_mb() - held_rss
    finally:
        for sock in held:
            sock.close()
    print(
        f"\n205 half-open connections: {report}; RSS +{held_rss - rss:.1f} MB when they were "
        f"open, +{grown:.1f} MB in the next 2 s"
    )
    assert_rate_held(report, "205 half-open connections held open")
    assert grown < 5.0, f"RSS grew {grown:.1f} MB in 2 s with 205 half-open connections open"
    assert held_rss - rss < 80.0, f"205 half-open connections took {held_rss - rss:.0f} MB"
    tab.close()
    wait_until(lambda: not demo.server.get_clients(), 5.0, "the silent tabs were not dropped")
    wait_until(lambda: open_fds() <= fds + 2, 5.0, lambda: f"{open_fds()} fds, {fds} before")
    assert not demo.errors


# ---------------------------------------------------------------------- bad websockets
BAD_MESSAGES: dict[str, bytes | str] = {
    "a text frame": "hello",
    "random bytes": bytes(random.Random(1).randbytes(300)),
    "msgpack, not a map": msgspec.msgpack.encode(5),
    "a map without a type": msgspec.msgpack.encode({"a": 1}),
    "an unknown type": msgspec.msgpack.encode({"type": "NoSuchMessage"}),
    "a type without its fields": msgspec.msgpack.encode({"type": "ViewerCameraMessage"}),
    "fields of the wrong type": msgspec.msgpack.encode(
        {**CAMERA, "position": [[1], "x", None], "fov": "wide"}
    ),
    "a 4 MB message of nothing": msgspec.msgpack.encode({"type": "X", "pad": bytes(4 << 20)}),
}

BAD_FRAMES: dict[str, bytes] = {
    "an unmasked frame": bytes([0x82, 0x03]) + b"abc",
    "a reserved opcode": masked_frame(0x3, b"abc"),
    "reserved bits set": masked_frame(0x2, b"abc", rsv=0b111),
    "a fragmented ping": masked_frame(0x9, b"abc", fin=False),
    "a continuation out of nowhere": masked_frame(0x0, b"abc"),
    "a 2**63-byte length": bytes([0x82, 0xFF]) + (1 << 63).to_bytes(8, "big") + os.urandom(4),
    "a close frame with 1 byte": masked_frame(0x8, b"\x03"),
}


def test_undecodable_messages_and_invalid_frames_close_only_their_connection_within_2_s(
    demo, caplog
):
    caplog.set_level(logging.INFO, logger="websockets")
    port = port_of(demo)
    watcher = FakeTab(port, keep=False)
    assert watcher.replayed.wait(10.0)
    window = LoopWindow(demo).start()
    survivors = []
    for what, payload in BAD_MESSAGES.items():
        tab = FakeTab(port, keep=False)
        assert tab.replayed.wait(10.0)
        tab.ws.send(payload)
        if not tab.closed.wait(2.0):
            survivors.append(what)
    for what, frame in BAD_FRAMES.items():
        sock = raw_websocket(port)
        sock.sendall(frame)
        if not closed_by_peer(sock, 2.0):
            survivors.append(what)
        sock.close()
    received = watcher.received
    time.sleep(max(0.3, WINDOW_S - (time.perf_counter() - window._t0)))
    report = window.stop()
    print(f"\n{len(BAD_MESSAGES) + len(BAD_FRAMES)} bad websockets: {report}")
    assert not survivors, f"the server kept these connections open: {survivors}"
    assert not watcher.closed.is_set() and watcher.received > received  # the good tab lives on
    assert_rate_held(report, "bad websockets")
    lines = websocket_log_lines(caplog)
    assert len(lines) <= 4 and all(r.exc_info is None for r in lines), [
        r.getMessage() for r in lines
    ]
    assert not demo.errors
    watcher.close()
    assert_a_new_tab_gets_a_working_scene(demo).close()


BAD_POSES = {
    "NaN": ((NAN, 0.0, 0.4), (1.0, 0.0, 0.0, 0.0)),
    "infinity": ((0.4, math.inf, 0.4), (1.0, 0.0, 0.0, 0.0)),
    "1e308 m": ((1e308, 0.0, 0.4), (1.0, 0.0, 0.0, 0.0)),
    "1 km": ((1000.0, 0.0, 0.4), (1.0, 0.0, 0.0, 0.0)),
    "two coordinates": ((0.4, 0.1), (1.0, 0.0, 0.0, 0.0)),
    "a zero quaternion": ((0.4, 0.1, 0.4), (0.0, 0.0, 0.0, 0.0)),
    "a NaN quaternion": ((0.4, 0.1, 0.4), (NAN, 0.0, 0.0, 1.0)),
}


def test_drag_messages_with_nan_far_or_malformed_poses_are_refused_and_every_tab_shows_it_back(
    demo,
):
    """Each bad pose on its own (one pending drag per gizmo: a later one would hide it).

    Before the checks: NaN and infinity were refused by the task but left the gizmo at
    NaN in every tab; 1e308 m put the target at inf and the obstacle's velocity
    estimate at NaN (an error every tick); 1 km was taken as a target.
    """
    port = port_of(demo)
    attacker, watcher = FakeTab(port), FakeTab(port)
    assert attacker.replayed.wait(10.0) and watcher.replayed.wait(10.0)
    target, obstacle = demo.targets[0], demo.obstacles[0]
    before = np.array(demo.scene.targets[0].task.target.translation)
    obstacle_before = np.array(obstacle.obstacle.position)
    names = (target.gizmo.name, obstacle.gizmo.name)

    def shows_the_accepted_poses(tab) -> bool:
        shown = {
            m["name"]: m["position"]
            for m in tab.since(0)
            if m["type"] == "SetPositionMessage" and m["name"] in names
        }

        def at(name: str, accepted: np.ndarray) -> bool:
            # viser may relay the refused pose itself (a 2-vector too) before the
            # server's correction: not there yet, rather than a broadcasting error.
            position = np.asarray(shown.get(name, accepted), dtype=float)
            return position.shape == accepted.shape and np.allclose(position, accepted)

        return at(names[0], before) and at(names[1], obstacle_before)

    def ticks_later(count: int) -> None:
        ticks = demo.snapshot().ticks
        wait_until(lambda: demo.snapshot().ticks >= ticks + count, 2.0, "the loop stopped")

    window = LoopWindow(demo).start()
    for what, (position, wxyz) in BAD_POSES.items():
        attacker.send(transform_update(target.gizmo.name, position, wxyz))
        if "quaternion" not in what:  # an obstacle does not turn: only its position counts
            attacker.send(transform_update(obstacle.gizmo.name, position, (1.0, 0.0, 0.0, 0.0)))
        ticks_later(3)
        assert np.array_equal(demo.scene.targets[0].task.target.translation, before), what
        assert np.allclose(obstacle.obstacle.position, obstacle_before), what
        assert not any("velocity" in e for e in demo.errors), (what, list(demo.errors))
        # The server's gizmos and every tab (the attacker too) show the accepted poses again.
        assert np.allclose(target.gizmo.position, before), (what, target.gizmo.position)
        assert np.allclose(obstacle.gizmo.position, obstacle_before), what
        for tab in (watcher, attacker):
            wait_until(lambda tab=tab: shows_the_accepted_poses(tab), 2.0, f"{what}: a tab")
    # At least 15 readouts, and the window every rate here is measured over: over
    # 1.5 s, one 231 ms tick (the loop not starved) read as 85.3 Hz in a clean-clone CI.
    time.sleep(max(0.0, WINDOW_S - (time.perf_counter() - window._t0)))
    report = window.stop()
    assert any("InvalidTargetError" in e for e in demo.errors), list(demo.errors)
    assert any("InvalidGeometryError" in e for e in demo.errors), list(demo.errors)
    assert np.isfinite(demo.q).all() and demo.last is not None
    assert all(math.isfinite(v) for v in demo.last.errors.values()), demo.last.errors
    assert "Hz (target 100)" in demo.panel.status.content  # the readouts still update
    assert_rate_held(report, "refused drags")
    attacker.close()
    watcher.close()
    demo.errors.clear()
    assert_a_new_tab_gets_a_working_scene(demo).close()


def test_a_tracking_gain_of_1e308_from_a_client_is_refused_and_the_loop_keeps_ticking(demo):
    """Before the guard the slider took 1e308 (its range is 0.1-10) and the loop froze."""
    attacker = FakeTab(port_of(demo))
    assert attacker.replayed.wait(10.0)
    slider = next(
        h
        for h in demo.server.gui._gui_input_handle_from_uuid.values()
        if getattr(h, "label", "") == "Tracking gain" and not h._impl.removed
    )
    gain = demo.scene.tracking[0].gain
    demo.set_target(0, tuple(np.array(demo.targets[0].gizmo.position) + np.array([0, 0.1, 0.05])))
    attacker.send({"type": "GuiUpdateMessage", "uuid": slider._impl.uuid,
                   "updates": {"value": 1e308}})  # fmt: skip
    ticks = demo.snapshot().ticks
    wait_until(lambda: demo.snapshot().ticks >= ticks + 50, 5.0, "the loop stopped ticking")
    assert demo.scene.tracking[0].gain == gain and slider.value == gain
    assert any("Tracking gain" in e and "outside its range" in e for e in demo.errors), list(
        demo.errors
    )
    assert np.isfinite(demo.q).all()
    attacker.close()


FUZZ_VALUES = [NAN, math.inf, -math.inf, 1e308, -1e308, -1.0, 1e9, "", "zz", "scene=nope"]


def test_gui_updates_outside_every_inputs_range_or_options_are_refused_and_the_loop_keeps_ticking(
    demo, capfd
):
    port = port_of(demo)
    attacker = FakeTab(port)
    assert attacker.replayed.wait(10.0)
    # Not the checkboxes: viser casts what a client sends for one with bool() before any
    # callback sees it, so NaN or "zz" is a click on it (which any tab may do).
    inputs = {
        uuid: handle
        for uuid, handle in demo.server.gui._gui_input_handle_from_uuid.items()
        if not handle._impl.removed and not isinstance(handle, viser.GuiCheckboxHandle)
    }
    sliders = {h.label: h.value for h in inputs.values() if hasattr(h, "min")}
    assert len(sliders) >= 10, sliders
    gains = (demo.scene.tracking[0].gain, demo.scene.posture.gain)
    window = LoopWindow(demo).start()
    for uuid in inputs:
        for value in FUZZ_VALUES:
            attacker.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})
    ticks = demo.ticks
    wait_until(lambda: demo.ticks > ticks + 50, 5.0, "the loop stopped ticking")
    time.sleep(max(0.0, WINDOW_S - (time.perf_counter() - window._t0)))
    report = window.stop()
    assert demo.scene.name == "panda" and demo.running
    for handle in inputs.values():
        if hasattr(handle, "min"):
            assert handle.min <= handle.value <= handle.max, (handle.label, handle.value)
        if getattr(handle, "options", None) is not None and hasattr(handle, "on_update"):
            assert handle.value in handle.options, (handle.label, handle.value)
    assert (demo.scene.tracking[0].gain, demo.scene.posture.gain) == gains
    assert demo.rate == 100.0 and np.isfinite(demo.q).all()
    assert any("refused a client's update" in e for e in demo.errors), list(demo.errors)
    assert "Traceback" not in capfd.readouterr().err
    assert_rate_held(report, "GUI fuzz")
    attacker.close()
    demo.errors.clear()
    assert_a_new_tab_gets_a_working_scene(demo).close()


# ---------------------------------------------------------------------- floods
def count_updates(gizmo) -> list[int]:
    """How many ``update`` events the gizmo's callbacks got (not its drag start / end)."""
    handled = [0]

    @gizmo.on_update
    async def _(event) -> None:
        if event.phase == "update":
            handled[0] += 1

    return handled


def run_flood(demo, seconds: float, rate: float = 0.0):
    """Drag the target from another process: (its JSON line, updates handled, report, RSS)."""
    target = demo.targets[0]
    handled = count_updates(target.gizmo)
    flood = start_flood(port_of(demo), target.gizmo.name, seconds, rate=rate,
                        wxyz=tuple(target.gizmo.wxyz))  # fmt: skip
    wait_until(lambda: handled[0] > 0 or flood.poll() is not None, 20.0, "the flood never started")
    assert handled[0] > 0, f"the flood process exited: {flood.communicate()[1][-2000:]}"
    window = LoopWindow(demo).start()
    samples = []
    while flood.poll() is None:
        samples.append((time.perf_counter() - window._t0, rss_mb()))
        time.sleep(0.25)
    report = window.stop()
    out, err = flood.communicate(timeout=10.0)
    assert flood.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1]), handled[0], report, samples


def _rss_growth(samples: list[tuple[float, float]]) -> float:
    """Rise of the resident memory (MB) after the first second over its lowest in that second.

    A peak inside the first second that is given back (the allocator freeing what an
    earlier test left) is not growth.
    """
    return max(r for t, r in samples if t >= 1.0) - min(r for t, r in samples if t < 1.0)


def test_a_drag_stream_of_400_updates_a_second_is_all_handled_and_coalesced_with_flat_memory(
    demo,
):
    watcher = FakeTab(port_of(demo), keep=False)  # the echo of every update goes to the others
    assert watcher.replayed.wait(10.0)
    sent, handled, report, samples = run_flood(demo, 4.0, rate=400.0)
    goal = np.array(sent["last"])
    wait_until(
        lambda: np.allclose(demo.scene.targets[0].task.target.translation, goal, atol=1e-12),
        1.0,
        "the last update of the stream did not reach the task within 1 s (a backlog)",
    )
    growth = _rss_growth(samples)
    buffer = demo.server._websock_server._broadcast_buffer
    print(
        f"\n400 updates/s: {sent['sent']} updates in {sent['seconds']:.1f} s, {handled} handled;"
        f" {report}; RSS {samples[0][1]:.0f} MB, +{growth:.1f} MB after the first second"
    )
    assert sent["closed"] is None and handled == sent["sent"]  # within budget: nothing lost
    assert growth < 15.0, f"RSS grew {growth:.1f} MB during the stream: {samples}"
    assert len(buffer.message_from_id) < 1000
    assert len(demo.commands) <= 2  # the target's pending update, at most one more
    assert_rate_held(report, "a stream of 400 drag updates/s")
    assert not watcher.closed.is_set()
    watcher.close()
    assert not demo.errors
    assert_a_new_tab_gets_a_working_scene(demo).close()


def test_an_unpaced_flood_of_drag_updates_is_slowed_then_closed_and_the_loop_stays_above_90_hz(
    demo, caplog
):
    caplog.set_level(logging.WARNING, logger="hqp.demos")
    watcher = FakeTab(port_of(demo), keep=False)
    assert watcher.replayed.wait(10.0)
    sent, handled, report, samples = run_flood(demo, 10.0)  # as fast as it can, for 10 s
    growth = _rss_growth(samples)
    print(
        f"\nunpaced flood: {sent['sent']} updates written in {sent['seconds']:.1f} s "
        f"({sent['rate']:.0f}/s), {handled} handled, closed {sent['closed']}; {report}; "
        f"RSS +{growth:.1f} MB"
    )
    # Before the budget: ~15 000 updates/s handled for 10 s, the loop at ~70 Hz.
    # The server closed it (code 1008; a sender blocked on a full socket may only see the reset).
    assert sent["closed"] is not None and sent["closed"]["code"] in (None, 1008), sent
    assert sent["closed"]["after"] < MESSAGE_PATIENCE + 2.0, sent
    # Slowed from ~15 000/s to the order of the budget: a read that waits still hands
    # over what the socket buffer already held, so under load up to about twice the
    # budget gets through (2157-2343 handled in 2.5 s of 33 000-36 000 sent, 2026-12-16).
    assert handled <= 2 * MESSAGE_RATE * (sent["seconds"] + 1.0) + 100, (handled, sent)
    assert growth < 15.0, f"RSS grew {growth:.1f} MB during the flood: {samples}"
    assert_rate_held(report, f"a flood of {sent['rate']:.0f} drag updates/s")
    assert any("messages/s" in r.getMessage() for r in caplog.records), caplog.records
    assert not watcher.closed.is_set()
    watcher.close()
    assert not demo.errors
    assert_a_new_tab_gets_a_working_scene(demo).close()


def test_20_tabs_dropped_abruptly_half_of_them_mid_drag_leave_no_client_drag_or_fd_behind(demo):
    port = port_of(demo)
    fds = open_fds()
    target = demo.targets[0]
    start = np.array(target.gizmo.position)
    window = LoopWindow(demo).start()
    tabs = [FakeTab(port, keep=False) for _ in range(20)]
    for tab in tabs:
        assert tab.replayed.wait(10.0)
    wait_until(lambda: len(demo.server.get_clients()) == 20, 5.0, "20 tabs")
    for k, tab in enumerate(tabs[:10]):
        path = [start + np.array([0.0, 0.01 * k, 0.002 * j]) for j in range(5)]
        tab.drag(target.gizmo.name, [tuple(map(float, p)) for p in path], tuple(target.gizmo.wxyz),
                 end=False)  # fmt: skip
    scene = demo.server.scene
    wait_until(lambda: len(scene._active_transform_drag_handles) == 10, 5.0, "10 drags")
    threads = [threading.Thread(target=t.abort) for t in tabs[:15]]
    threads += [threading.Thread(target=t.close) for t in tabs[15:]]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(10.0)
    wait_until(lambda: not demo.server.get_clients(), 5.0, "clients left behind")
    wait_until(lambda: not scene._active_transform_drag_handles, 2.0, "drags left behind")
    assert not demo.server._websock_server._client_state_from_id
    wait_until(lambda: open_fds() <= fds + 2, 5.0, lambda: f"{open_fds()} fds, {fds} before")
    time.sleep(max(0.0, WINDOW_S - (time.perf_counter() - window._t0)))
    report = window.stop()
    print(f"\n20 tabs, 15 dropped abruptly (10 mid-drag): {report}")
    assert_rate_held(report, "20 tabs connecting and dropping")
    assert not demo.errors
    assert_a_new_tab_gets_a_working_scene(demo).close()
