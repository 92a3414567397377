"""The demo's loop machinery on a fake clock: schedule, backlog, errors, queue, statistics.

No real time is measured here: a fake clock advances by what each tick "costs" and by
what the loop waits, so every due time is an exact number.
"""

from __future__ import annotations

import threading

import pytest

from hqp.demos import CommandQueue, FixedRateLoop, LoopStats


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
