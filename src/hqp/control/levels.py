"""From a stack's entries to the solver's levels: one :class:`hqp.Level` per priority level.

Tasks give equality rows (scaled by ``√weight``, so a level minimises
``Σ weight_i ||J_i q̇ − ẋ_i||²``); limits give inequality rows, or, for the
projector backends, their escape rows where they have them. This is the one
place where rows of a tick become solver input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hqp.errors import InvalidHierarchyError
from hqp.level import Level
from hqp.tasks import Limit, Objective, StackItem, Task, Tick
from hqp.tasks.stack import Levels

__all__ = ["build_level", "build_levels", "level_name"]


def level_name(items: Sequence[StackItem]) -> str:
    """The name of a level in results: its entries' names joined by ``" + "``."""
    return " + ".join(t.name for t in items)


#: Task or Limit, by type of stack entry: an ABC's isinstance costs ~0.4 µs an entry a tick.
_ROLES: dict[type, type] = {}


def _role(item: StackItem) -> type:
    """``Task`` or ``Limit`` for ``item`` (kept by type), or :class:`InvalidHierarchyError`."""
    if isinstance(item, Task):
        role: type = Task
    elif isinstance(item, Limit):
        role = Limit
    else:
        raise InvalidHierarchyError(f"{item!r} is neither an hqp.tasks.Task nor an hqp.tasks.Limit")
    _ROLES[type(item)] = role
    return role


def _task_rows(
    task: Task, tick: Tick, objectives: dict[str, Objective] | None
) -> tuple[np.ndarray, np.ndarray]:
    """A task's rows ``(√w A, √w b)`` at ``tick``; its own rows stored in ``objectives``."""
    obj = task.objective(tick)
    if objectives is not None:
        objectives[task.name] = obj
    if task.weight != 1.0:
        w = math.sqrt(task.weight)
        return w * obj.A, w * obj.b
    return obj.A, obj.b


def build_level(
    items: Sequence[StackItem],
    tick: Tick,
    *,
    projector: bool = False,
    objectives: dict[str, Objective] | None = None,
    check: bool = True,
) -> Level:
    """One level from its entries' rows at ``tick`` (zero rows allowed).

    Args:
        items: The entries sharing the level.
        tick: The tick's state, period and previous velocity.
        projector: Rows for a projector backend: limits give their escape
            rows where they have them (:meth:`hqp.tasks.Limit.escape_objective`).
        objectives: If given, each task's own (unweighted) rows are stored
            in it by task name.
        check: ``False`` for levels that go straight to :func:`hqp.solve`,
            which then checks that every entry is finite (see
            :meth:`hqp.Level.from_rows`).
    """
    if len(items) == 1:  # the usual level: its entry's rows as they are
        return _single_entry_level(items[0], tick, projector, objectives, check)
    A: list[np.ndarray] = []
    b: list[np.ndarray] = []
    C: list[np.ndarray] = []
    lo: list[np.ndarray] = []
    hi: list[np.ndarray] = []
    for item in items:
        if (_ROLES.get(type(item)) or _role(item)) is Task:
            rows, target = _task_rows(item, tick, objectives)
            A.append(rows)
            b.append(target)
            continue
        escape = item.escape_objective(tick) if projector else None
        if escape is not None:
            A.append(escape.A)
            b.append(escape.b)
            continue
        con = item.constraint(tick)
        C.append(con.C)
        lo.append(con.lower)
        hi.append(con.upper)
    name = " + ".join([t.name for t in items])  # level_name(items), without its call
    Am = bm = Cm = lom = him = None
    if A:
        Am, bm = (A[0], b[0]) if len(A) == 1 else (np.vstack(A), np.concatenate(b))
    if C:
        if len(C) == 1:
            Cm, lom, him = C[0], lo[0], hi[0]
        else:
            Cm, lom, him = np.vstack(C), np.concatenate(lo), np.concatenate(hi)
    if Am is None and Cm is None:
        nv = tick.state.model.nv
        Am, bm = np.zeros((0, nv)), np.zeros(0)
    # The rows come from the stack's own entries, in the right shapes: one
    # finite check instead of the constructor's validation and copies.
    return Level.from_rows(Am, bm, Cm, lom, him, name=name, check=check)


def _single_entry_level(
    item: StackItem,
    tick: Tick,
    projector: bool,
    objectives: dict[str, Objective] | None,
    check: bool,
) -> Level:
    """:func:`build_level` of one entry (no lists to join; the level's name is the entry's)."""
    if (_ROLES.get(type(item)) or _role(item)) is Task:
        A, b = _task_rows(item, tick, objectives)
        return Level.from_rows(A, b, None, None, None, name=item.name, check=check)
    escape = item.escape_objective(tick) if projector else None
    if escape is not None:
        return Level.from_rows(escape.A, escape.b, None, None, None, name=item.name, check=check)
    con = item.constraint(tick)
    return Level.from_rows(None, None, con.C, con.lower, con.upper, name=item.name, check=check)


def build_levels(
    order: Levels,
    tick: Tick,
    *,
    projector: bool = False,
    objectives: dict[str, Objective] | None = None,
    check: bool = True,
) -> list[Level]:
    """The levels of ``order`` (highest priority first) at ``tick`` (see :func:`build_level`)."""
    return [
        build_level(items, tick, projector=projector, objectives=objectives, check=check)
        for items in order
    ]
