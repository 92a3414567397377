"""The cyclic garbage collector's pauses, and a heap frozen while a measured loop runs.

Used by tests/_demo_clients.py (the demo's loop reports) and tests/test_tick_garbage.py.
"""

from __future__ import annotations

import contextlib
import gc
import threading
import time
from collections.abc import Iterator


class GcPauses:
    """The cyclic garbage collector's runs from :meth:`start` to :meth:`stop`.

    A collection holds the GIL, so it stops the demo's loop whichever thread ran
    it; a full one over a test process's heap took 150-230 ms (300 000 objects,
    after 800 tests), which a 100 Hz loop cannot make up.
    """

    def __init__(self) -> None:
        self.pauses: list[tuple[int, float]] = []  # (generation, seconds)
        self._began: dict[int, float] = {}

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._began[threading.get_ident()] = time.perf_counter()
            return
        began = self._began.pop(threading.get_ident(), None)
        if began is not None:
            self.pauses.append((info["generation"], time.perf_counter() - began))

    def start(self) -> GcPauses:
        gc.callbacks.append(self._callback)
        return self

    def stop(self) -> GcPauses:
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)
        return self

    @property
    def total(self) -> float:
        """Seconds paused in all."""
        return sum(p for _, p in self.pauses)

    @property
    def longest(self) -> float:
        """The longest pause (s), 0 without any."""
        return max((p for _, p in self.pauses), default=0.0)

    def __str__(self) -> str:
        full = sum(1 for g, _ in self.pauses if g == 2)
        return (
            f"garbage collector {len(self.pauses)} runs ({full} full), "
            f"{1e3 * self.total:.0f} ms in all, longest {1e3 * self.longest:.1f} ms"
        )


@contextlib.contextmanager
def standalone_heap() -> Iterator[None]:
    """Run a demo in the test process as if it had the process to itself.

    Every object the earlier tests left alive is moved out of the collector's
    reach (``gc.freeze``) until the block ends: a full collection then walks the
    demo's own objects, as in an ``hqp demo`` process (100 000 objects, full
    collections of 20-50 ms, two of them in 20 s, both at start-up), instead of
    the whole suite's heap (150-230 ms each, several a minute, whichever test
    thread triggered them).
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
