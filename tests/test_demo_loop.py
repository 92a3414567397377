"""The demo's machinery without a server: loop schedule, measured period, drag velocity,
verdicts, axes and URL state.

No real time is measured here: a fake clock advances by what each tick "costs" and by
what the loop waits, so every due time is an exact number.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from hqp.demos import CommandQueue, FixedRateLoop, LoopStats
from hqp.demos.browser import format_order, format_state, parse_order, parse_state
from hqp.demos.loop import PeriodMeter
from hqp.demos.motion import VelocityEstimator
from hqp.demos.readouts import nice_ceiling, robust_range
from hqp.demos.scene import Entry
from hqp.demos.verdicts import Judge, denial, format_figure


class FakeClock:
    """Time that moves only when a tick costs something or the loop waits."""

    def __init__(self) -> None:
        self.now = 100.0
        self.waits: list[float] = []

    def __call__(self) -> float:
        return self.now

    def wait(self, seconds: float) -> None:
        self.waits.append(seconds)
        self.now += seconds


def make_loop(costs, *, rate=100.0, max_backlog=0.1, on_error=None):
    """A loop whose i-th tick advances the fake clock by ``costs[i]`` seconds."""
    clock = FakeClock()
    starts: list[float] = []
    remaining = list(costs)

    def tick() -> None:
        starts.append(clock.now)
        cost = remaining.pop(0)
        if isinstance(cost, BaseException):
            raise cost
        clock.now += cost

    loop = FixedRateLoop(
        tick, lambda: rate, on_error=on_error, max_backlog=max_backlog, clock=clock,
        wait=clock.wait,
    )  # fmt: skip
    return loop, clock, starts


def drive(loop, clock, ticks):
    due = clock()
    for _ in range(ticks):
        due = loop.run_once(due)
    return due


def test_ticks_start_exactly_one_period_apart_when_each_takes_less_than_a_period():
    loop, clock, starts = make_loop([0.003] * 5)
    drive(loop, clock, 5)
    assert starts == pytest.approx([100.0, 100.01, 100.02, 100.03, 100.04], abs=1e-12)
    assert clock.waits == pytest.approx([0.007] * 5, abs=1e-12)


def test_a_late_tick_is_followed_at_once_until_the_schedule_is_caught_up():
    # The second tick takes 25 ms (2.5 periods): ticks 3 and 4 start without waiting,
    # tick 5 is back on the 10 ms grid.
    loop, clock, starts = make_loop([0.002, 0.025, 0.002, 0.002, 0.002, 0.002])
    drive(loop, clock, 6)
    assert starts == pytest.approx([100.0, 100.01, 100.035, 100.037, 100.04, 100.05], abs=1e-12)
    assert len(clock.waits) == 4  # ticks 2 and 3 did not wait


def test_behind_by_more_than_max_backlog_the_schedule_restarts_instead_of_bursting():
    # A 0.5 s stall (a suspended laptop, a scene switch): without the restart the loop
    # would run 50 ticks back to back to catch up.
    loop, clock, starts = make_loop([0.5, 0.002, 0.002, 0.002])
    drive(loop, clock, 4)
    assert starts == pytest.approx([100.0, 100.5, 100.51, 100.52], abs=1e-12)


def test_a_tick_that_raises_goes_to_on_error_and_the_schedule_goes_on():
    errors: list[BaseException] = []
    boom = RuntimeError("boom")
    loop, clock, starts = make_loop([0.001, boom, 0.001], on_error=errors.append)
    drive(loop, clock, 3)
    assert errors == [boom]
    assert starts == pytest.approx([100.0, 100.01, 100.02], abs=1e-12)


def test_a_rate_change_applies_from_the_next_period():
    rate = [100.0]
    clock = FakeClock()
    starts: list[float] = []

    def tick() -> None:
        starts.append(clock.now)
        if len(starts) == 2:
            rate[0] = 50.0

    loop = FixedRateLoop(tick, lambda: rate[0], clock=clock, wait=clock.wait)
    drive(loop, clock, 4)
    assert starts == pytest.approx([100.0, 100.01, 100.03, 100.05], abs=1e-12)


def test_stop_ends_the_real_thread_within_its_wait():
    ticked = threading.Event()
    loop = FixedRateLoop(ticked.set, lambda: 1.0)  # a 1 s period: stop must cut the wait
    loop.start()
    assert ticked.wait(5.0)
    loop.stop(timeout=5.0)
    assert not loop.running


def test_a_keyed_command_replaces_the_pending_one_and_unkeyed_commands_all_run_in_order():
    queue = CommandQueue()
    ran: list[str] = []
    queue.put(lambda: ran.append("drag 1"), key="gizmo")
    queue.put(lambda: ran.append("button"))
    queue.put(lambda: ran.append("drag 2"), key="gizmo")
    queue.put(lambda: ran.append("button again"))
    assert len(queue) == 3
    for command in queue.drain():
        command()
    assert ran == ["button", "drag 2", "button again"]
    assert len(queue) == 0 and queue.drain() == []


def test_loop_stats_give_the_rate_the_percentiles_and_the_late_ticks_of_what_was_recorded():
    stats = LoopStats(rate_window=2.0)
    stats.target_hz = 100.0
    durations = [0.001 * (1 + i % 10) for i in range(200)]  # 1..10 ms, 20 of each
    durations[50] = 0.012  # one tick longer than the 10 ms period
    for i, duration in enumerate(durations):
        stats.record(start=10.0 + 0.01 * i, duration=duration, period=0.01)
    snap = stats.snapshot()
    assert snap.ticks == 200 and snap.late == 1
    assert snap.rate_hz == pytest.approx(100.0, rel=1e-9)
    assert snap.tick_ms[3] == pytest.approx(12.0)
    assert snap.tick_ms[0] == pytest.approx(5.5, abs=0.51)
    assert "100.0 Hz (target 100)" in snap.describe() and "late 1 of 200" in snap.describe()
    stats.reset()
    assert stats.snapshot().ticks == 0 and stats.snapshot().rate_hz == 0.0


def test_the_period_meter_gives_the_time_since_the_last_tick_clipped_to_50_ms():
    clock = FakeClock()
    meter = PeriodMeter(clock)
    assert meter.period(0.002) == 0.002  # first call: the nominal period
    clock.now += 0.0125
    assert meter.period(0.002) == pytest.approx(0.0125)  # behind: the real period
    clock.now += 0.3  # a stall (a scene switch)
    assert meter.period(0.002) == pytest.approx(0.05)  # not one 0.3 s step
    clock.now += 0.0
    assert meter.period(0.002) == pytest.approx(1e-4)  # back to back: still moves
    meter.reset()
    clock.now += 5.0
    assert meter.period(0.01) == 0.01


def test_a_drag_at_constant_speed_reads_that_speed_and_a_stopped_one_reads_exactly_zero():
    estimator = VelocityEstimator(tau=0.08)
    p = np.zeros(3)
    estimator.reset(p)
    for k in range(60):  # 0.6 s at 100 Hz; the browser moves it every other tick
        if k % 2 == 1:
            p = p + np.array([0.004, 0.0, 0.0])  # 0.2 m/s
        v = estimator.update(p, 0.01)
    assert v[0] == pytest.approx(0.2, rel=0.1) and v[1] == v[2] == 0.0  # the staircase ripples
    for _ in range(80):  # dropped: 0.8 s of ten time constants
        v = estimator.update(p, 0.01)
    assert np.array_equal(v, np.zeros(3))
    estimator.update(p + np.array([0.0, 5.0, 0.0]), 0.01)  # a 5 m jump is no velocity
    assert np.linalg.norm(estimator.velocity) <= 3.0


def test_a_task_denied_its_velocity_gave_way_and_one_the_robot_cannot_give_is_out_of_reach():
    J = np.array([[1.0, 0.0], [0.0, 1.0]])
    b = np.array([0.1, 0.0])
    assert denial(J, b, np.array([0.1, 0.0])) == pytest.approx((0.0, 0.0), abs=0.01)  # got it
    rho, alone = denial(J, b, np.zeros(2))  # got nothing, could have had it
    assert rho == pytest.approx(1.0) and alone == pytest.approx(0.0, abs=0.01)
    rho, alone = denial(np.array([[0.0, 0.0]]), np.array([0.1]), np.zeros(2))  # singular
    assert rho == pytest.approx(1.0) and alone == pytest.approx(1.0)
    entries = [
        Entry("obstacles", "constraint", 1e-3, "m"),
        Entry("tracking", "goal", 0.01, "m"),
        Entry("posture", "regularization", 0.1, "rad"),
    ]
    order = [["obstacles"], ["tracking"], ["posture"]]
    errors = {"obstacles": 0.0, "tracking": 0.04, "posture": 0.5}
    judge = Judge(smoothing=3)
    for _ in range(3):
        judge.observe_rows({"tracking": (0.9, 0.0)})
    verdicts = {
        v.name: v
        for v in judge.verdicts(1.0, entries, errors, active={"obstacles": True}, order=order)
    }
    assert verdicts["tracking"].state == "gave way" and verdicts["tracking"].to == ("obstacles",)
    assert verdicts["obstacles"].state == "active" and verdicts["posture"].state == "best effort"
    assert verdicts["tracking"].describe() == (
        "tracking: gave way to obstacles, ‖e‖ 4.0 cm (met ≤ 1.0 cm)"
    )
    for _ in range(3):
        judge.observe_rows({"tracking": (0.9, 0.9)})
    assert judge.verdicts(1.0, entries, errors, order=order)[1].state == "out of reach"
    for _ in range(3):
        judge.observe_rows({"tracking": (0.01, 0.0)})
    assert judge.verdicts(1.0, entries, errors, order=order)[1].state == "converging"
    broken = judge.verdicts(1.0, entries, {**errors, "obstacles": 0.02}, order=order)[0]
    assert broken.state == "broken" and broken.bad


def test_without_rows_a_task_whose_error_stops_shrinking_for_half_a_second_gave_way():
    entries = [Entry("tracking", "goal", 0.005, "m")]
    judge = Judge(window=0.5)
    for k in range(100):  # the error decays for 0.37 s, then sits at 8 mm
        t = 0.01 * k
        judge.observe(t, {"tracking": max(0.008, 0.05 * np.exp(-5 * t))})
        state = judge.verdicts(t, entries, {"tracking": 0.01})[0].state
        if t < 0.6:
            assert state == "converging", t
    assert state == "gave way"  # half a second at 8 mm, above the 5 mm tolerance
    judge.target_moved("tracking", 1.0)  # a drag: the lag is not "gave way"
    assert judge.verdicts(1.05, entries, {"tracking": 0.01})[0].state == "converging"


def test_figures_read_in_mm_and_cm_and_the_axes_round_up_to_1_2_5():
    assert format_figure(0.0361, "m") == "3.6 cm" and format_figure(0.001, "m") == "1.0 mm"
    assert format_figure(5.5e-7, "m") == "0.001 mm" and format_figure(0.8, "rad") == "0.8 rad"
    assert [nice_ceiling(x) for x in (0.7, 1.0, 1.3, 2.2, 6.0, 130.0)] == [
        1.0, 1.0, 2.0, 5.0, 10.0, 200.0,
    ]  # fmt: skip
    # A 300 ms spike in 200 samples (20 s) of ~2 ms does not set the solve-time axis.
    values = [2.0] * 199 + [300.0]
    assert robust_range(values) == 5.0


def test_the_url_state_round_trips_scene_backend_order_and_ghost():
    state = {"scene": "humanoid", "backend": "successive", "formula": None,
             "order": format_order([["joint limits"], ["left foot", "right foot"], ["tracking"]]),
             "ghost": "order: tracking over balance"}  # fmt: skip
    query = format_state(state)
    assert query == (
        "scene=humanoid&backend=successive&order=joint+limits%3Eleft+foot%7Cright+foot%3E"
        "tracking&ghost=order%3A+tracking+over+balance"
    )
    parsed = parse_state("http://127.0.0.1:8080/?" + query + "&websocket=x")
    assert parsed == {k: v for k, v in state.items() if v}
    assert parse_order(parsed["order"]) == [["joint limits"], ["left foot", "right foot"],
                                            ["tracking"]]  # fmt: skip
