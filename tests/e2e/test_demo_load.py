"""The demo under load in a real browser: Chromium tabs at once, drags, tabs closed mid-drag.

The panda demo runs with its control loop (100 Hz) on the harness's loopback server.
Four headless Chromium tabs open at once and wait until each has mounted the robot
and the gizmos; three of them press the target's arrow with the real mouse (each from
its own camera) and drag it in interleaved steps; halfway, two of those tabs are
closed with the button still down, and two new ones are opened. Then one more tab
opens and mounts the scene, drags the target with the mouse, and the hand must follow.

Each press is on the target's x arrow: the hand sits on the target and covers its z
arrow from these cameras; and the dragging tabs are 1280 px wide, since at 960 px the
canvas centre (where the target is) lay under the floating control panel. Both made
every press miss before (0 drag updates reached the server, with one tab as with ten).
Over the whole run the loop's mean rate must stay above 90 Hz (the failure message
says whether the loop thread was slow or waited for a core), the drags must reach the
server, the server must have dropped the closed tabs and their drags, a new tab's own
drag must move the hand, and nothing may have been reported.

Four tabs, not ten: here the browsers run on the server's own two cores, and each
software-rendered (SwiftShader) page costs 30-80 % of a core whatever it shows, so
ten of them take 10 minutes to load and starve the loop of CPU (the loop thread
waited for a core 42 % of the time), which measures the test machine, not the
server. The browsers also run at the lowest CPU priority, as they would on the
users' own machines. Ten tabs at once at socket level (twenty, fifteen dropped) are
in tests/test_demo_traffic.py; ten real tabs are the long version,
``python benchmarks/bench_demo_load.py`` (figures in docs/demo.md, "Under load").

The scenario is ``browser_tab_load`` in tests/_demo_clients.py.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from _demo_clients import browser_tab_load, wait_until
from _gc_pauses import standalone_heap

from hqp.demos import build_app

MIN_RATE = 90.0  # Hz, the loop's rate asked for is 100 Hz


def _renice_descendants(pid: int, niceness: int = 19) -> int:
    """Lower the CPU priority of every process below ``pid`` (Linux ``/proc``); how many."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    todo, done = list(children.get(pid, [])), 0
    while todo:
        child = todo.pop()
        todo += children.get(child, [])
        try:
            os.setpriority(os.PRIO_PROCESS, child, niceness)
            done += 1
        except OSError:
            pass
    return done


@pytest.fixture()
def app(viser_server):
    """The panda demo, control loop running at 100 Hz; stopped before the server."""
    with standalone_heap():
        demo = build_app("panda", viser_server, preload_scenes=False)
        try:
            yield demo
        finally:
            demo.stop()


def test_4_tabs_at_once_dragging_in_3_with_2_closed_mid_drag_keep_the_loop_above_90_hz(
    viser_server, app, browser
):
    # Chromium's processes (its zygote included: new tabs inherit the priority).
    assert _renice_descendants(os.getpid()) > 0
    result = browser_tab_load(
        app, browser, tabs=4, dragging=3, closing=2, steps=4, new_tab_drag=True, log=print
    )
    print(f"\n{result}")
    report = result.report
    starved = report.loop_wait > 2 * report.loop_cpu
    why = (
        "the loop thread mostly waited for a core: the machine is busy, not the server"
        if starved
        else "the loop thread was not starved of CPU: the server itself fell behind"
    )
    assert report.mean_hz > MIN_RATE, f"{result}; {why}"
    assert result.closed_mid_drag == 2 and result.drags >= 4  # 3 in the round, the new tab's
    assert result.updates > 0, "no press reached the target's gizmo"
    print(f"drag updates handled by the server: {result.updates}")
    wait_until(lambda: not viser_server.get_clients(), 15.0, "a closed tab left behind")
    assert not viser_server.scene._active_transform_drag_handles
    assert app.running and not app.errors
