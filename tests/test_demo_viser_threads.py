"""viser's message buffers are woken only from their event loop's thread (hqp.demos._viser_threads).

The demo's control thread sets viser handles; viser's ``push`` called
``asyncio.Event.set`` from that thread, which iterates the waiters the event
loop adds and removes at the same time ("deque mutated during iteration" in a
clean-clone CI run of the 4-tab browser test). These tests watch every
iteration of the waiters and the thread it happens on.
"""

from __future__ import annotations

import asyncio
import collections
import threading
from collections.abc import Iterator

import pytest
from viser import _messages
from viser.infra._async_message_buffer import AsyncMessageBuffer

from hqp.demos import _viser_threads


class WatchedWaiters(collections.deque):
    """A waiter deque that records the thread of every iteration over it."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        self.threads: list[int] = []

    def __iter__(self) -> Iterator:
        self.threads.append(threading.get_ident())
        return super().__iter__()


@pytest.fixture
def loop():
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    loop_thread = thread.ident
    yield loop, loop_thread
    loop.call_soon_threadsafe(loop.stop)
    thread.join(5.0)
    loop.close()


def _buffer(loop: asyncio.AbstractEventLoop) -> AsyncMessageBuffer:
    async def make() -> AsyncMessageBuffer:
        return AsyncMessageBuffer(loop, persistent_messages=False)

    return asyncio.run_coroutine_threadsafe(make(), loop).result(5.0)


def test_the_fix_is_installed_by_importing_the_demo_app():
    import hqp.demos.app  # noqa: F401

    assert _viser_threads.install() is True
    assert getattr(AsyncMessageBuffer, "_hqp_loop_event", False)
    loop = asyncio.new_event_loop()
    try:
        buffer = AsyncMessageBuffer(loop, persistent_messages=False)
        assert isinstance(buffer.message_event, _viser_threads.LoopEvent)
    finally:
        loop.close()


def test_a_push_from_another_thread_wakes_the_consumer_without_touching_the_waiters_there(loop):
    loop, loop_thread = loop
    _viser_threads.install()
    buffer = _buffer(loop)
    waiters = WatchedWaiters()
    buffer.message_event._waiters = waiters  # type: ignore[attr-defined]

    async def wait() -> bool:
        await asyncio.wait_for(buffer.message_event.wait(), 5.0)
        return True

    woken = asyncio.run_coroutine_threadsafe(wait(), loop)
    while not waiters:  # the consumer is parked on the event
        threading.Event().wait(0.001)
    buffer.push(_messages.SetSceneNodeVisibilityMessage("node", True))  # this (test) thread
    assert woken.result(5.0) is True
    assert waiters.threads and set(waiters.threads) == {loop_thread}


def test_a_loop_event_set_outside_its_loop_changes_nothing_and_on_it_sets(loop):
    loop, _ = loop
    event = _viser_threads.LoopEvent(loop)
    event.set()  # not on its loop
    assert not event.is_set()
    asyncio.run_coroutine_threadsafe(asyncio.sleep(0), loop).result(5.0)
    loop.call_soon_threadsafe(event.set)
    asyncio.run_coroutine_threadsafe(asyncio.sleep(0), loop).result(5.0)
    assert event.is_set()
