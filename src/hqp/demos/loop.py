"""The demo's fixed-rate loop, its command queue and its timing statistics.

Nothing here knows about robots or viser: a :class:`FixedRateLoop` calls a
function at a fixed rate in its own thread, a :class:`CommandQueue` carries
work from GUI callbacks (any thread) to the start of the next tick,
:class:`LoopStats` measures what the loop achieved, and :class:`PeriodMeter`
gives each tick the time that really passed since the previous one, which
the controller integrates, so the robot moves in real time even when the
loop falls behind its rate.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Hashable
from dataclasses import dataclass

import numpy as np

Command = Callable[[], None]

logger = logging.getLogger("hqp.demos")


class CommandQueue:
    """Thread-safe queue of zero-argument commands, drained at the start of a tick.

    A command put under a ``key`` replaces a pending command with the same key
    (and moves to the end): a gizmo dragged at 60 Hz or a slider swept fast
    leaves one pending update, the latest, instead of a backlog. Commands put
    without a key (``key=None``) are never merged.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: OrderedDict[Hashable, Command] = OrderedDict()
        self._serial = 0

    def put(self, command: Command, key: Hashable | None = None) -> None:
        """Queue ``command``; with a ``key``, drop the pending command of that key."""
        with self._lock:
            if key is None:
                self._serial += 1
                key = ("__unique__", self._serial)
            self._pending.pop(key, None)
            self._pending[key] = command

    def drain(self) -> list[Command]:
        """Take every pending command, oldest first."""
        with self._lock:
            commands = list(self._pending.values())
            self._pending.clear()
        return commands

    def __len__(self) -> int:
        with self._lock:
            return len(self._pending)


@dataclass(frozen=True)
class LoopSnapshot:
    """What the loop achieved recently.

    Attributes:
        rate_hz: Ticks per second over the last ``rate_window`` seconds (0 if < 2 ticks).
        target_hz: The rate asked for.
        tick_ms: Percentiles (p50, p95, p99, max) of the tick's own compute time,
            milliseconds, over the last ``window`` ticks.
        ticks: Ticks measured since the last reset.
        late: Ticks that took longer than one period since the last reset.
    """

    rate_hz: float
    target_hz: float
    tick_ms: tuple[float, float, float, float]
    ticks: int
    late: int

    def describe(self) -> str:
        """One line: rate, target, tick-time p50/p95/p99/max in ms, late ticks."""
        p50, p95, p99, mx = self.tick_ms
        return (
            f"{self.rate_hz:.1f} Hz (target {self.target_hz:g}) · tick p50 {p50:.2f} / "
            f"p95 {p95:.2f} / p99 {p99:.2f} / max {mx:.2f} ms · late {self.late} of {self.ticks}"
        )


class LoopStats:
    """Tick start times and durations; thread-safe."""

    def __init__(self, window: int = 2000, rate_window: float = 2.0) -> None:
        self._lock = threading.Lock()
        self._starts: deque[float] = deque(maxlen=window)
        self._durations: deque[float] = deque(maxlen=window)
        self._rate_window = rate_window
        self._ticks = 0
        self._late = 0
        self.target_hz = 0.0

    def reset(self) -> None:
        """Forget every measurement (after a scene switch or a rate change)."""
        with self._lock:
            self._starts.clear()
            self._durations.clear()
            self._ticks = 0
            self._late = 0

    def record(self, start: float, duration: float, period: float) -> None:
        """One tick that started at ``start`` (perf_counter s) and took ``duration`` s."""
        with self._lock:
            self._starts.append(start)
            self._durations.append(duration)
            self._ticks += 1
            if duration > period:
                self._late += 1

    def snapshot(self) -> LoopSnapshot:
        """Rate and tick-time percentiles now."""
        with self._lock:
            starts = list(self._starts)
            durations = np.array(self._durations, dtype=float)
            ticks, late = self._ticks, self._late
        rate = 0.0
        if len(starts) >= 2:
            recent = [t for t in starts if t >= starts[-1] - self._rate_window]
            if len(recent) >= 2 and recent[-1] > recent[0]:
                rate = (len(recent) - 1) / (recent[-1] - recent[0])
        if durations.size:
            p = np.percentile(durations, [50, 95, 99]) * 1e3
            tick_ms = (float(p[0]), float(p[1]), float(p[2]), float(durations.max() * 1e3))
        else:
            tick_ms = (0.0, 0.0, 0.0, 0.0)
        return LoopSnapshot(rate, self.target_hz, tick_ms, ticks, late)


class FixedRateLoop:
    """Call ``tick()`` every ``1/rate`` seconds in a daemon thread.

    The schedule is absolute (``next += period``), so the average rate is
    exact as long as a tick takes less than a period on average: a tick that
    starts late (the OS or another thread held the CPU) is followed by the
    next one at once until the loop is back on schedule. Behind by more than
    ``max_backlog`` seconds (a suspended process, a scene switch), it restarts
    the schedule from now instead of bursting through the missed ticks. An
    exception in ``tick`` is passed to ``on_error`` (one raised there is logged)
    and the loop goes on.

    Args:
        tick: Called once per period, in the loop's thread.
        rate: Returns the rate to keep (Hz); read after every tick, so a
            change applies from the next period.
        on_error: Receives what ``tick`` raised.
        max_backlog: How far behind schedule (s) the loop may fall before it
            restarts the schedule from now.
        name: The thread's name.
        clock: Monotonic time in seconds (``time.perf_counter``).
        wait: Sleeps for the given seconds; by default a wait that ``stop``
            interrupts. ``clock`` and ``wait`` are replaceable so the schedule
            can be checked with a fake clock instead of real time.
    """

    def __init__(
        self,
        tick: Callable[[], None],
        rate: Callable[[], float],
        *,
        on_error: Callable[[BaseException], None] | None = None,
        max_backlog: float = 0.1,
        name: str = "hqp-demo-loop",
        clock: Callable[[], float] = time.perf_counter,
        wait: Callable[[float], object] | None = None,
    ) -> None:
        self._tick = tick
        self._max_backlog = max_backlog
        self._rate = rate
        self._on_error = on_error
        self._clock = clock
        self._stop = threading.Event()
        self._wait = self._stop.wait if wait is None else wait
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    @property
    def running(self) -> bool:
        """True while the thread is alive."""
        return self._thread.is_alive()

    def start(self) -> None:
        """Start the thread (once)."""
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Ask the thread to finish and wait for it (not from inside a tick)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _run(self) -> None:
        next_time = self._clock()
        while not self._stop.is_set():
            next_time = self.run_once(next_time)

    def run_once(self, scheduled: float) -> float:
        """One tick due at ``scheduled`` (clock s): tick, wait; return the next due time.

        ``start`` runs this in a loop in the thread; it is public so the schedule
        can be driven by hand with a fake ``clock``.
        """
        try:
            self._tick()
        except Exception as error:  # a broken tick must not kill the demo
            if self._on_error is not None:
                try:
                    self._on_error(error)
                except Exception:  # nor a broken error handler
                    logger.exception("the loop's error handler failed on %r", error)
        period = 1.0 / max(self._rate(), 1e-3)
        next_time = scheduled + period
        delay = next_time - self._clock()
        if delay > 0:
            self._wait(delay)
        elif delay < -max(self._max_backlog, period):
            next_time = self._clock()
        return next_time


class PeriodMeter:
    """The time since the previous tick, for the controller to integrate (real-time motion).

    A loop behind its rate (500 Hz asked, 80 Hz made) that integrated its
    nominal period would move the robot six times slower than real time.
    Integrating the measured period instead keeps the motion in real time;
    it is clipped to ``[min_period, max_period]`` so that a stall (a
    suspended process, a scene switch) does not become one huge step.

    Args:
        clock: Monotonic time in seconds.
        max_period: Longest period integrated in one tick (s).
        min_period: Shortest (s): catch-up ticks that run back to back still move.
    """

    def __init__(
        self,
        clock: Callable[[], float] = time.perf_counter,
        *,
        max_period: float = 0.05,
        min_period: float = 1e-4,
    ) -> None:
        self._clock = clock
        self.max_period = max_period
        self.min_period = min_period
        self._last: float | None = None

    def reset(self) -> None:
        """The next period is the nominal one (after a pause, a rate change, a switch)."""
        self._last = None

    def period(self, nominal: float) -> float:
        """Seconds since the previous call, clipped; ``nominal`` on the first call."""
        now = self._clock()
        last, self._last = self._last, now
        if last is None:
            return nominal
        return min(max(now - last, self.min_period), max(self.max_period, nominal))
