"""What arrives from a browser is checked before the demo uses it; failures are reported once.

The demo's port takes whatever a client sends. viser decodes a message into
a typed one without checking its values, so a gizmo update can carry NaN, a
position of two numbers or 1e308, a slider a value outside its range, a
dropdown a value it does not offer. Here:

* :func:`checked_pose` / :func:`checked_position`: a dragged pose is three
  finite coordinates within :data:`MAX_COORDINATE` metres (and a quaternion of
  four finite numbers of norm about 1), else an ``InvalidTargetError`` /
  ``InvalidGeometryError`` naming what is wrong (the gizmo is then put back).
* :class:`ValueCheck`: what a GUI input accepts from a client, fixed when the
  input is built (slider bounds, dropdown options), so a client's update of
  the bounds themselves does not widen them.
* :class:`Reporter`: an error that repeats (every tick, every message of a
  flood) is logged once per ``window`` seconds with the number of repeats.
* :func:`condense_websocket_logs`: the ``websockets`` server's traceback per
  connection that sent no valid HTTP request or an undecodable message
  becomes one line, at most once per ``window`` seconds.
* :func:`limit_message_rate`: each connection gets :data:`MESSAGE_RATE`
  messages per second (a page sends a few hundred at most); above that its
  messages wait (TCP pushes back on the sender), and a connection that stays
  over the budget for :data:`MESSAGE_PATIENCE` seconds is closed (code 1008).
  Unlimited, one client flooding drag messages at 15 000/s held the GIL for
  viser's event loop and dropped the control loop to ~70 Hz.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from hqp.errors import InvalidGeometryError, InvalidTargetError

__all__ = [
    "MAX_COORDINATE",
    "MESSAGE_PATIENCE",
    "MESSAGE_RATE",
    "MessageBudget",
    "Reporter",
    "ValueCheck",
    "checked_pose",
    "checked_position",
    "condense_websocket_logs",
    "limit_message_rate",
]

MAX_COORDINATE = 100.0
"""Largest accepted |coordinate| of a dragged target or obstacle (m); the scenes span 4 m."""

Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


def _numbers(values: Any, count: int, what: str, error: type[Exception]) -> tuple[float, ...]:
    try:
        numbers = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise error(f"{what} must be {count} numbers, got {values!r:.80}") from None
    if len(numbers) != count:
        raise error(f"{what} must be {count} numbers, got {len(numbers)}")
    if not all(math.isfinite(v) for v in numbers):
        raise error(f"{what} has a non-finite entry: {numbers}")
    return numbers


def checked_position(position: Any, what: str = "obstacle position") -> tuple[float, float, float]:
    """Three finite coordinates within :data:`MAX_COORDINATE` m, else ``InvalidGeometryError``."""
    p = _numbers(position, 3, what, InvalidGeometryError)
    if max(abs(v) for v in p) > MAX_COORDINATE:
        raise InvalidGeometryError(f"{what} {p} is more than {MAX_COORDINATE:g} m out")
    return p  # type: ignore[return-value]


def checked_pose(position: Any, wxyz: Any, what: str = "target") -> Pose:
    """A dragged pose (position, unit-ish quaternion ``wxyz``), else ``InvalidTargetError``.

    The quaternion may be off unit length by float rounding (a browser sends
    float32); a norm outside [0.5, 2] is not a rotation.
    """
    p = _numbers(position, 3, f"{what} position", InvalidTargetError)
    if max(abs(v) for v in p) > MAX_COORDINATE:
        raise InvalidTargetError(f"{what} position {p} is more than {MAX_COORDINATE:g} m out")
    q = _numbers(wxyz, 4, f"{what} orientation (wxyz)", InvalidTargetError)
    norm = math.sqrt(sum(v * v for v in q))
    if not 0.5 <= norm <= 2.0:
        raise InvalidTargetError(f"{what} orientation (wxyz) {q} has norm {norm:.3g}, not ~1")
    return p, q  # type: ignore[return-value]


class ValueCheck:
    """What a GUI input accepts from a client: its slider bounds or dropdown options at build time.

    Args:
        handle: A viser GUI input handle (slider, number, dropdown, checkbox, text).
    """

    def __init__(self, handle: Any) -> None:
        self.label = str(getattr(handle, "label", "input"))
        low, high = getattr(handle, "min", None), getattr(handle, "max", None)
        self.bounds = None if low is None or high is None else (float(low), float(high))
        options = getattr(handle, "options", None)
        self.options = None if options is None else tuple(options)

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is refused (``None``: accepted)."""
        if self.bounds is not None:
            low, high = self.bounds
            try:
                v = float(value)
            except (TypeError, ValueError):
                return f"{self.label}: {value!r:.40} is not a number"
            tol = 1e-9 * max(1.0, abs(low), abs(high))
            if not (math.isfinite(v) and low - tol <= v <= high + tol):
                return f"{self.label}: {v!r} is outside its range [{low:g}, {high:g}]"
        if self.options is not None and value not in self.options:
            return f"{self.label}: {value!r:.40} is not one of its options"
        return None


class Reporter:
    """Log an error once, then at most once per ``window`` seconds with the count of repeats.

    Keyed by the error's text (type and message): a target that stays
    unreachable, a readout that fails every 0.1 s or a flood of refused drags
    writes one line per ``window``, not one per occurrence. Thread-safe.

    Args:
        logger: Where to log.
        window: Seconds between two lines of the same text.
        clock: Monotonic time (s).
    """

    def __init__(
        self,
        logger: logging.Logger,
        window: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.logger = logger
        self.window = float(window)
        self._clock = clock
        self._lock = threading.Lock()
        self._seen: dict[str, tuple[float, int]] = {}  # text -> (last logged at, repeats since)

    def report(self, error: BaseException, *, level: int, traceback: bool = False) -> bool:
        """Log ``error`` at ``level`` unless the same text was logged under ``window`` s ago.

        Returns:
            Whether a line was written.
        """
        text = f"{type(error).__name__}: {error}"
        now = self._clock()
        with self._lock:
            logged_at, repeats = self._seen.get(text, (-math.inf, 0))
            if now - logged_at < self.window:
                self._seen[text] = (logged_at, repeats + 1)
                return False
            self._seen[text] = (now, 0)
            if len(self._seen) > 256:  # many distinct texts: forget the oldest
                oldest = min(self._seen, key=lambda k: self._seen[k][0])
                self._seen.pop(oldest)
        if repeats:
            elapsed = now - logged_at
            self.logger.log(level, "%s (and %d more times in %.0f s)", text, repeats, elapsed)
        else:
            self.logger.log(level, "%s", text, exc_info=error if traceback else None)
        return True


class _CondensedHandshakeLogs(logging.Filter):
    """Turn the ``websockets`` server's per-connection tracebacks into rate-limited one-liners."""

    MESSAGES: Sequence[str] = ("opening handshake failed", "connection handler failed")

    def __init__(self, window: float) -> None:
        super().__init__("hqp.demos")
        self.window = window
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._dropped: dict[str, int] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if message not in self.MESSAGES:
            return True
        cause = record.exc_info[1] if record.exc_info else None
        while cause is not None and cause.__cause__ is not None:
            cause = cause.__cause__
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(message, -math.inf) < self.window:
                self._dropped[message] = self._dropped.get(message, 0) + 1
                return False
            self._last[message] = now
            dropped = self._dropped.pop(message, 0)
        if "handshake" in message:
            what = "a connection that sent no valid HTTP request"
        else:
            what = "a websocket whose message could not be handled"
        reason = "" if cause is None else f": {type(cause).__name__}: {cause}"
        more = f" ({dropped} more since the last line)" if dropped else ""
        record.msg, record.args = f"closed {what}{reason}{more}", ()
        record.exc_info, record.exc_text = None, None
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True


_condensed: _CondensedHandshakeLogs | None = None


def condense_websocket_logs(window: float = 10.0) -> None:
    """Install (once per process) the filter that condenses ``websockets.server`` tracebacks.

    Each connection that is not a valid HTTP request (a port scan, garbage, a
    half-sent handshake) and each websocket that sends a message viser cannot
    decode make ``websockets`` log an ERROR with a traceback; under bad
    traffic that is a traceback per connection. With the filter the log gets
    one WARNING line per kind and ``window`` seconds, naming the cause and how
    many were dropped since.
    """
    global _condensed
    if _condensed is None:
        _condensed = _CondensedHandshakeLogs(window)
        logging.getLogger("websockets.server").addFilter(_condensed)


MESSAGE_RATE = 500.0
"""Messages per second a connection may send (with a burst of as many) before it waits."""

MESSAGE_PATIENCE = 2.0
"""Seconds a connection may stay over :data:`MESSAGE_RATE` before it is closed."""

_logger = logging.getLogger("hqp.demos")


class MessageBudget:
    """A token bucket of ``rate`` messages/s (``burst`` at once) that says how long to wait.

    A sender is over budget from the first message that finds the bucket empty
    until the bucket is half full again; over it for ``patience`` seconds,
    :meth:`wait` returns ``None``.

    Args:
        rate: Sustained messages per second.
        burst: Messages that may come at once after a quiet spell.
        patience: Seconds a sender may stay over budget before :meth:`wait` gives ``None``.
        clock: Monotonic time (s).
    """

    def __init__(
        self,
        rate: float = MESSAGE_RATE,
        burst: float | None = None,
        patience: float = MESSAGE_PATIENCE,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.rate = float(rate)
        self.burst = float(rate if burst is None else burst)
        self.patience = float(patience)
        self._clock = clock
        self._tokens = self.burst
        self._last = clock()
        self._over_since: float | None = None

    def wait(self) -> float | None:
        """Seconds the next message must wait (0: within budget); ``None``: over it too long."""
        now = self._clock()
        self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
        self._last = now
        self._tokens -= 1.0
        if self._tokens >= 0.5 * self.burst:  # quiet enough to have saved half a burst
            self._over_since = None
        if self._tokens >= 0.0:
            return 0.0
        if self._over_since is None:
            self._over_since = now
        elif now - self._over_since > self.patience:
            return None
        return -self._tokens / self.rate


def limit_message_rate(
    server: Any, rate: float = MESSAGE_RATE, patience: float = MESSAGE_PATIENCE
) -> None:
    """Give every websocket of ``server`` (a ``viser.ViserServer``) a :class:`MessageBudget`.

    viser reads a connection's messages as fast as they come and handles each
    on its event loop; a client sending thousands a second (not a page: a
    page sends one per pointer move or animation frame) would keep the GIL
    busy and starve the control loop. Each connection's reads are wrapped:
    within budget nothing changes; over it, the next read waits, so the
    client's messages back up in its socket and it is slowed down; over it
    for ``patience`` s, the connection is closed with code 1008 (policy
    violation). Installed once per server.
    """
    websock = getattr(server, "_websock_server", None)
    if websock is None or getattr(websock, "_hqp_message_budget", False):
        return
    websock._hqp_message_budget = True
    reporter = Reporter(_logger, window=10.0)

    def on_connect(client: Any) -> None:  # runs before viser starts reading the socket
        connection = websock._live_connections.get(client.client_id)
        if connection is None:
            return
        read = connection.recv
        budget = MessageBudget(rate, patience=patience)

        async def recv(*args: Any, **kwargs: Any) -> Any:
            message = await read(*args, **kwargs)
            delay = budget.wait()
            if delay is None:
                reporter.report(
                    ConnectionError(
                        f"closed a client that sent over {rate:g} messages/s for {patience:g} s"
                    ),
                    level=logging.WARNING,
                )
                connection.close_timeout = 0.5  # its close frame is behind its flood
                await connection.close(1008, f"over {rate:g} messages/s")
                return await read(*args, **kwargs)  # raises ConnectionClosed
            if delay > 0.0:
                await asyncio.sleep(delay)
            return message

        connection.recv = recv

    websock.on_client_connect(on_connect)
