"""The demo under load in a real browser: 10 Chromium tabs at once, drags, tabs closed mid-drag.

The panda demo runs with its control loop (100 Hz) on the harness's loopback server.
Ten headless Chromium tabs open at once and wait until each has mounted the robot
and the gizmos; six of them press the target's arrow with the real mouse (each from
its own camera) and drag it in interleaved steps; halfway, five of those tabs are
closed with the button still down, and five new ones are opened. Then one more tab
opens and drags the target up: the hand must follow. Over the whole run the loop's
mean rate must stay above 90 Hz (the failure message says whether the loop thread
was slow or waited for a core), the server must have dropped the closed tabs and
their drags, and nothing may have been reported.

The scenario is ``browser_tab_load`` in tests/_demo_clients.py; the long version is
``python benchmarks/bench_demo_load.py`` (figures in docs/demo.md, "Under load").
"""

from __future__ import annotations

import pytest
from _demo_clients import browser_tab_load

from hqp.demos import build_app

MIN_RATE = 90.0  # Hz, the loop's rate asked for is 100 Hz


@pytest.fixture()
def app(viser_server):
    """The panda demo, control loop running at 100 Hz; stopped before the server."""
    demo = build_app("panda", viser_server, preload_scenes=False)
    try:
        yield demo
    finally:
        demo.stop()


def test_10_tabs_at_once_dragging_in_6_with_5_closed_mid_drag_keep_the_loop_above_90_hz(
    viser_server, app, browser
):
    result = browser_tab_load(app, browser, tabs=10, dragging=6, closing=5, log=print)
    print(f"\n{result}")
    report = result.report
    starved = report.loop_wait > 2 * report.loop_cpu
    why = (
        "the loop thread mostly waited for a core: the machine is busy, not the server"
        if starved
        else "the loop thread was not starved of CPU: the server itself fell behind"
    )
    assert report.mean_hz > MIN_RATE, f"{result}; {why}"
    assert result.closed_mid_drag == 5 and result.drags >= 7  # a missed press is retried
    assert result.updates > 0  # the drags reached the server
    assert not viser_server.get_clients()  # every tab closed: none left behind
    assert not viser_server.scene._active_transform_drag_handles
    assert app.running and not app.errors
