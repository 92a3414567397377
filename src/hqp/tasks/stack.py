"""A stack: levels of tasks and limits by priority, whose order may change at run time."""

from __future__ import annotations

import threading
import weakref
from collections.abc import Iterable, Sequence

from hqp.errors import InvalidHierarchyError, InvalidOptionError
from hqp.robots import Robot

from ._operators import ExpressionOperators
from .base import StackItem

__all__ = ["Levels", "Stack"]

Levels = tuple[tuple[StackItem, ...], ...]


def _check_levels(levels: Iterable[StackItem | Iterable[StackItem]]) -> Levels:
    out = []
    for i, level in enumerate(levels):
        items = (level,) if isinstance(level, StackItem) else tuple(level)
        if not items:
            raise InvalidHierarchyError(f"stack level {i} has no tasks")
        for t in items:
            if not isinstance(t, StackItem):
                raise InvalidHierarchyError(
                    f"stack level {i} holds a {type(t).__name__}, not an hqp.tasks.Task or "
                    "hqp.tasks.Limit"
                )
        out.append(items)
    if not out:
        raise InvalidHierarchyError("the stack is empty: give at least one level of tasks")
    names = [t.name for level in out for t in level]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InvalidHierarchyError(f"task names must be unique in a stack; repeated: {dupes}")
    return tuple(out)


class Stack(ExpressionOperators):
    """Tasks and limits ordered by priority: ``levels[0]`` first; entries in one level share it.

    The order may change while the robot moves (the lecture: "priority of the
    tasks can change during execution"), and entries may be switched off and
    on (:meth:`deactivate`, :meth:`activate`); every change bumps
    :attr:`version`, which is how a :class:`~hqp.control.Controller` knows to
    blend. Changes and :meth:`snapshot` are thread-safe, so a GUI thread may
    reorder while a control thread reads.

    A stack bound to a robot (:meth:`bind`; a controller binds its stack)
    validates every entry that joins it against that robot, however it
    joins, before the change takes effect.

    Args:
        levels: A sequence of levels; a level is an entry or a sequence of entries.

    Raises:
        InvalidHierarchyError: Empty stack, an empty level, a non-task entry, or
            repeated names.
    """

    def __init__(self, levels: Iterable[StackItem | Iterable[StackItem]]) -> None:
        self._lock = threading.RLock()
        self._levels = _check_levels(levels)
        self._inactive: frozenset[str] = frozenset()
        self._version = 0
        self._active_cache: tuple[int, Levels] | None = None
        self._robots: weakref.WeakSet[Robot] = weakref.WeakSet()

    # ------------------------------------------------------------------ reading
    @property
    def levels(self) -> Levels:
        """Every level, highest priority first, inactive entries included (a snapshot)."""
        return self._levels

    @property
    def version(self) -> int:
        """Incremented by every change of order or activation."""
        return self._version

    def snapshot(self) -> tuple[int, Levels]:
        """``(version, active levels)`` read together: the levels without inactive entries.

        Levels left empty by deactivation are dropped.
        """
        with self._lock:
            return self._version, self._active_levels()

    def _active_levels(self) -> Levels:
        if not self._inactive:
            return self._levels
        # One tuple per version: readers (the controller's priority guard) tell
        # an unchanged order by identity, and a new tuple every read would look
        # like a reorder every tick.
        cached = self._active_cache
        if cached is not None and cached[0] == self._version:
            return cached[1]
        out = []
        for level in self._levels:
            kept = tuple(t for t in level if t.name not in self._inactive)
            if kept:
                out.append(kept)
        active = tuple(out)
        self._active_cache = (self._version, active)
        return active

    @property
    def active_levels(self) -> Levels:
        """The levels without inactive entries (empty levels dropped)."""
        with self._lock:
            return self._active_levels()

    @property
    def tasks(self) -> tuple[StackItem, ...]:
        """Every entry, in priority order, inactive ones included."""
        return tuple(t for level in self._levels for t in level)

    def task(self, name: str) -> StackItem:
        """The entry called ``name``.

        Raises:
            InvalidOptionError: Unknown name (the message lists the names).
        """
        for t in self.tasks:
            if t.name == name:
                return t
        raise InvalidOptionError(
            f"no task named {name!r} in the stack; tasks: {[t.name for t in self.tasks]}"
        )

    def level_of(self, name: str) -> int:
        """Index of the level holding entry ``name`` (in :attr:`levels`)."""
        task = self.task(name)
        return next(i for i, level in enumerate(self._levels) if task in level)

    def names(self) -> list[list[str]]:
        """Entry names per level, e.g. ``[["joint limits"], ["ee pose"], ["posture"]]``."""
        return [[t.name for t in level] for level in self._levels]

    def is_active(self, name: str) -> bool:
        """Whether entry ``name`` writes rows (see :meth:`deactivate`)."""
        self.task(name)
        return name not in self._inactive

    # ------------------------------------------------------------------ robots
    def bind(self, robot: Robot) -> None:
        """Validate every entry against ``robot`` now and every entry that joins later.

        Raises:
            HQPError: An entry does not fit the robot (an unknown frame, a
                different model); the stack stays unbound to it.
        """
        with self._lock:
            for t in self.tasks:
                t.validate(robot)
            self._robots.add(robot)

    def _validate(self, levels: Levels) -> None:
        known = {id(t) for t in self.tasks}
        new = [t for level in levels for t in level if id(t) not in known]
        for robot in list(self._robots):
            for t in new:
                t.validate(robot)

    # ------------------------------------------------------------------ changes
    def set_levels(self, levels: Iterable[StackItem | Iterable[StackItem]]) -> None:
        """Replace the whole order (validated first; a bad order changes nothing).

        New entries are validated against the robots the stack is bound to.
        Inactive entries that are no longer in the stack are forgotten.
        """
        new = _check_levels(levels)
        with self._lock:
            self._validate(new)
            names = {t.name for level in new for t in level}
            self._levels = new
            self._inactive = self._inactive & names
            self._version += 1

    def reorder(self, names: Sequence[Sequence[str]]) -> None:
        """Set the order by entry names, e.g. ``[["obstacles"], ["ee pose"], ["posture"]]``.

        Every entry of the stack must appear exactly once.
        """
        with self._lock:
            by_name = {t.name: t for t in self.tasks}
            flat = [n for level in names for n in level]
            if sorted(flat) != sorted(by_name):
                raise InvalidHierarchyError(
                    f"reorder must name every task once: got {flat}, the stack has "
                    f"{sorted(by_name)}"
                )
            self.set_levels([[by_name[n] for n in level] for level in names])

    def move(self, name: str, direction: int) -> None:
        """Move entry ``name`` one level up (``direction=-1``) or down (``+1``).

        An entry alone in its level swaps places with the neighbouring level; an
        entry sharing a level leaves it for a new level of its own just above
        or below. Moving the top entry up or the bottom entry down changes nothing.
        """
        if direction not in (-1, 1):
            raise InvalidOptionError(f"direction must be -1 (up) or +1 (down), got {direction!r}")
        with self._lock:  # read-modify-write: a concurrent change must not be lost
            levels = [list(level) for level in self._levels]
            i = self.level_of(name)
            task = self.task(name)
            if len(levels[i]) == 1:
                j = i + direction
                if not 0 <= j < len(levels):
                    return
                levels[i], levels[j] = levels[j], levels[i]
            else:
                levels[i].remove(task)
                levels.insert(i if direction < 0 else i + 1, [task])
            self.set_levels(levels)

    def deactivate(self, name: str) -> None:
        """Switch entry ``name`` off: it writes no rows and reports no error until activated.

        A controller blends the change like a reorder. Deactivating an inactive
        entry changes nothing.

        Raises:
            InvalidOptionError: Unknown name.
        """
        with self._lock:
            self.task(name)
            if name not in self._inactive:
                self._inactive = self._inactive | {name}
                self._version += 1

    def activate(self, name: str) -> None:
        """Switch entry ``name`` back on (see :meth:`deactivate`).

        Raises:
            InvalidOptionError: Unknown name.
        """
        with self._lock:
            self.task(name)
            if name in self._inactive:
                self._inactive = self._inactive - {name}
                self._version += 1

    def __repr__(self) -> str:
        inactive = f", inactive={sorted(self._inactive)}" if self._inactive else ""
        return f"Stack({self.names()}{inactive})"

    # ------------------------------------------------------------ expressions
    def __str__(self) -> str:
        """The expression that builds this stack (:func:`hqp.tasks.expressions.format_stack`)."""
        from .expressions import format_stack

        return format_stack(self)
