"""A stack: an ordered list of levels, each a list of tasks, whose order may change at run time."""

from __future__ import annotations

import threading
from collections.abc import Iterable, Sequence

from hqp.errors import InvalidHierarchyError, InvalidOptionError

from ._base import Task

Levels = tuple[tuple[Task, ...], ...]


def _check_levels(levels: Iterable[Task | Iterable[Task]]) -> Levels:
    out = []
    for i, level in enumerate(levels):
        tasks = (level,) if isinstance(level, Task) else tuple(level)
        if not tasks:
            raise InvalidHierarchyError(f"stack level {i} has no tasks")
        for t in tasks:
            if not isinstance(t, Task):
                raise InvalidHierarchyError(
                    f"stack level {i} holds a {type(t).__name__}, not an hqp.tasks.Task"
                )
        out.append(tasks)
    if not out:
        raise InvalidHierarchyError("the stack is empty: give at least one level of tasks")
    names = [t.name for level in out for t in level]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InvalidHierarchyError(f"task names must be unique in a stack; repeated: {dupes}")
    return tuple(out)


class Stack:
    """Tasks ordered by priority: ``levels[0]`` first; tasks in one level share it.

    The order may change while the robot moves (the lecture: "priority of the
    tasks can change during execution"); every change bumps :attr:`version`,
    which is how a :class:`~hqp.tasks.Controller` knows to blend. Changes and
    :meth:`snapshot` are thread-safe, so a GUI thread may reorder while a
    control thread reads.

    Args:
        levels: A sequence of levels; a level is a task or a sequence of tasks.

    Raises:
        InvalidHierarchyError: Empty stack, an empty level, a non-task entry, or
            repeated task names.
    """

    def __init__(self, levels: Iterable[Task | Iterable[Task]]) -> None:
        self._lock = threading.RLock()
        self._levels = _check_levels(levels)
        self._version = 0

    @property
    def levels(self) -> Levels:
        """The levels, highest priority first (an immutable snapshot)."""
        return self._levels

    @property
    def version(self) -> int:
        """Incremented by every change of order."""
        return self._version

    def snapshot(self) -> tuple[int, Levels]:
        """``(version, levels)`` read together."""
        with self._lock:
            return self._version, self._levels

    @property
    def tasks(self) -> tuple[Task, ...]:
        """Every task, in priority order."""
        return tuple(t for level in self._levels for t in level)

    def task(self, name: str) -> Task:
        """The task called ``name``.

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
        """Index of the level holding task ``name``."""
        task = self.task(name)
        return next(i for i, level in enumerate(self._levels) if task in level)

    def names(self) -> list[list[str]]:
        """Task names per level, e.g. ``[["joint limits"], ["ee pose"], ["posture"]]``."""
        return [[t.name for t in level] for level in self._levels]

    def set_levels(self, levels: Iterable[Task | Iterable[Task]]) -> None:
        """Replace the whole order (validated first; a bad order changes nothing)."""
        new = _check_levels(levels)
        with self._lock:
            self._levels = new
            self._version += 1

    def reorder(self, names: Sequence[Sequence[str]]) -> None:
        """Set the order by task names, e.g. ``[["obstacles"], ["ee pose"], ["posture"]]``.

        Every task of the stack must appear exactly once.
        """
        with self._lock:
            self._reorder(names)

    def _reorder(self, names: Sequence[Sequence[str]]) -> None:
        by_name = {t.name: t for t in self.tasks}
        flat = [n for level in names for n in level]
        if sorted(flat) != sorted(by_name):
            raise InvalidHierarchyError(
                f"reorder must name every task once: got {flat}, the stack has {sorted(by_name)}"
            )
        self.set_levels([[by_name[n] for n in level] for level in names])

    def move(self, name: str, direction: int) -> None:
        """Move task ``name`` one level up (``direction=-1``) or down (``+1``).

        A task alone in its level swaps places with the neighbouring level; a
        task sharing a level leaves it for a new level of its own just above
        or below. Moving the top task up or the bottom task down changes nothing.
        """
        if direction not in (-1, 1):
            raise InvalidOptionError(f"direction must be -1 (up) or +1 (down), got {direction!r}")
        with self._lock:  # read-modify-write: a concurrent change must not be lost
            self._move(name, direction)

    def _move(self, name: str, direction: int) -> None:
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

    def __repr__(self) -> str:
        return f"Stack({self.names()})"
