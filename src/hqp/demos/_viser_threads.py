"""A thread-safety fix for viser 1.x's message buffers, installed before the demo's server starts.

The demo's control loop runs in its own thread and sets viser handles from it
(poses, readouts, plots). Each update ends in
``AsyncMessageBuffer.push``, which calls ``message_event.set()`` directly from
the calling thread, then again through ``event_loop.call_soon_threadsafe``.
``asyncio.Event.set`` iterates the event's waiters, which the event loop's
thread adds and removes at the same time: under load this raised
``RuntimeError: deque mutated during iteration`` in the control loop (the
4-tab real-browser test caught it in a clean-clone CI run, and the 10-tab run
of an earlier session once).

The fix gives every buffer a :class:`LoopEvent`, whose ``set()`` outside the
event loop's thread does nothing: the ``call_soon_threadsafe`` that viser
issues right after (at once, or at the end of an atomic block) sets it on
the loop, where waking the waiters is safe. No viser code reads the flag
synchronously after a push, so nothing else changes. :func:`install` checks
that the buffer class looks as expected and leaves it alone otherwise.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
from typing import Any

__all__ = ["LoopEvent", "install"]

logger = logging.getLogger("hqp.demos")


class LoopEvent(asyncio.Event):
    """An :class:`asyncio.Event` that only its own event loop's thread sets.

    Args:
        loop: The event loop whose tasks wait on it.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._owner = loop

    def set(self) -> None:
        """Set the event when called on its loop; elsewhere, nothing (see the module docstring)."""
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._owner:
            super().set()


def install() -> bool:
    """Give viser's message buffers a :class:`LoopEvent` (once per process).

    Returns:
        Whether the fix is in place (``False``: this viser's buffer class
        does not look like the 1.x one; it is left as it is).
    """
    try:
        from viser.infra import _async_message_buffer as buffers
    except ImportError:
        return False
    cls: Any = getattr(buffers, "AsyncMessageBuffer", None)
    if cls is None or not dataclasses.is_dataclass(cls):
        return False
    if getattr(cls, "_hqp_loop_event", False):
        return True
    names = {f.name for f in dataclasses.fields(cls)}
    if not {"event_loop", "message_event"} <= names:
        logger.debug("hqp.demos: viser's AsyncMessageBuffer has changed; left as it is")
        return False
    original = cls.__init__

    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        self.message_event = LoopEvent(self.event_loop)

    init.__wrapped__ = original  # type: ignore[attr-defined]
    cls.__init__ = init
    cls._hqp_loop_event = True
    return True
