"""Stacks as expressions: ``a / b``, ``a + b``, ``w * a``, ``a % rows``, ``stack << c``.

OpenSoT's "math of tasks" on :class:`~hqp.tasks.Task` and
:class:`~hqp.tasks.Limit` objects; every expression evaluates to an ordinary
:class:`~hqp.tasks.Stack` (or, for ``w * a`` and ``a % rows``, to a task
view that is an entry of one)::

    stack = (ee + 0.1 * posture) / com << limits
    stack.names()   # [['joint limits'], ['ee', 'posture'], ['com']]
    str(stack)      # "(ee + 0.1 * posture) / com << 'joint limits'"

The operators, with Python's precedence (``*``, ``/`` and ``%`` bind tighter
than ``+``, which binds tighter than ``<<``; parenthesise a shared level
above another: ``(a + b) / c``):

- ``a / b``: ``a`` above ``b``: the levels of ``b`` follow those of ``a``.
- ``a + b``: ``a`` and ``b`` in one level (each side must be one level).
- ``w * a`` (or ``a * w``): task ``a`` weighted by ``w`` (finite, > 0) inside
  its level: a level minimises ``Σ w_i ||J_i q̇ − ẋ_i||²``. ``w * (a + b)``
  weights every task of the level. The result is a :class:`WeightedTask`,
  a *view*: ``a`` itself is not changed, so it can serve in other stacks
  with its own weight; the view's weight is ``w × a.weight``, and
  ``2 * (3 * a)`` is ``6 * a``.
- ``a % [0, 1, 2]``: the rows 0, 1 and 2 of task ``a`` (its error, Jacobian
  and feed-forward; indices ≥ 0, distinct, in the order given), a
  :class:`TaskRows` view named ``"a[0,1,2]"`` so that the name stays unique
  in a stack (``a % [0, 1] / a % [2]`` puts the first two rows above the
  third). ``(w * a) % rows`` is ``w * (a % rows)``.
- ``s << c``: constraint ``c`` (a :class:`~hqp.tasks.Limit`, or limits
  joined by ``+`` or ``/``) holds for every level of ``s``: it becomes a new
  top level, which all the others inherit (``s << c`` is ``c / s``).

Views forward everything else to their task (``view.target``,
``view.set_target(...)``, ``view.gain = 2.0`` read or change the task), so
a GUI that drives the task drives every view of it.

Errors name the operator and the task: a weight ≤ 0 or not finite, a row
index out of range (checked at once for tasks of known size, else when the
stack is bound to a robot and at every tick), a constraint weighted or
sub-rowed as if it were a goal, a goal after ``<<``, and the same task
twice (two entries of one name, or one task twice except as disjoint row
subsets) raise :class:`~hqp.errors.InvalidHierarchyError` or, for bad
numbers, :class:`~hqp.errors.InvalidOptionError`.

:func:`format_stack` (``str(stack)``) prints a stack back as an expression
and :func:`parse_stack` reads one, with the entries given by name (quoted
when a name is not a Python identifier: ``'joint limits' / ee``), so the
same text serves in Python and in a stack file (:mod:`hqp.stacks`).
"""

from __future__ import annotations

import ast
import difflib
import keyword
import math
import numbers
import re
from collections import defaultdict
from collections.abc import Iterable, Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from hqp.errors import InvalidHierarchyError, InvalidOptionError
from hqp.robots import Robot, RobotState

from .base import Limit, Measurement, Objective, StackItem, Task, TaskKind, Tick
from .com import ComTask
from .frame import FrameTask, RelativeFrameTask
from .posture import PostureTask
from .stack import Levels, Stack

__all__ = [
    "OPERATORS",
    "TaskRows",
    "WeightedTask",
    "apply_operator",
    "format_entry",
    "format_name",
    "format_stack",
    "parse_stack",
]

#: The operators of the expression syntax, as written.
OPERATORS = ("/", "+", "*", "%", "<<")

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_MAX_SHOWN = 80  # characters of an operand quoted in an error message


# ---------------------------------------------------------------------------- views
class _TaskView(Task):
    """A task seen through a weight or a row subset; everything else is the task's."""

    _OWN: ClassVar[frozenset[str]] = frozenset({"name", "task", "factor", "rows"})

    task: Task

    def __getattr__(self, attr: str) -> Any:
        # Called only for attributes the view lacks: target, frame, set_target, ...
        if attr.startswith("__") or attr in _TaskView._OWN:
            raise AttributeError(attr)
        return getattr(self.task, attr)

    def __setattr__(self, attr: str, value: Any) -> None:
        if (
            attr in self._OWN
            or attr.startswith("_")
            or isinstance(getattr(type(self), attr, None), property)
        ):
            object.__setattr__(self, attr, value)
        else:
            setattr(self.task, attr, value)

    @property
    def kind(self) -> TaskKind:  # type: ignore[override]
        """The task's kind (``"goal"`` or ``"regularization"``)."""
        return self.task.kind

    @property
    def gain(self) -> float:  # type: ignore[override]
        """The task's gain (1/s); setting it sets the task's."""
        return self.task.gain

    @gain.setter
    def gain(self, value: float) -> None:
        self.task.gain = value

    @property
    def base(self) -> Task:
        """The task under every view (a plain task, never a view)."""
        task = self.task
        while isinstance(task, _TaskView):
            task = task.task
        return task

    def validate(self, robot: Robot) -> None:
        """The task's check (frames, sizes)."""
        self.task.validate(robot)

    def __str__(self) -> str:
        return format_entry(self)


class WeightedTask(_TaskView):
    """Task ``task`` weighted by ``factor`` inside its level: what ``factor * task`` builds.

    A view: rows, error, target and gain are the task's; only the weight the
    level builder reads differs, ``weight = factor × task.weight`` (the rows
    are scaled by its square root). The task is not changed.

    Args:
        task: The task (a :class:`Task` or a :class:`TaskRows` view).
        factor: Weight factor, finite and > 0.

    Raises:
        InvalidOptionError: ``factor`` not finite or ≤ 0.
        InvalidHierarchyError: ``task`` is a limit (constraints have no weight).
    """

    def __init__(self, task: Task, factor: float) -> None:
        _check_goal(task, f"{_show_number(factor)} * {_show(task)}", "has a weight")
        factor = _check_weight(factor, task)
        if isinstance(task, WeightedTask):  # 2 * (3 * a) is 6 * a
            factor, task = factor * task.factor, task.task
        StackItem.__init__(self, name=task.name)
        self.task = task
        self.factor = factor

    @property
    def weight(self) -> float:  # type: ignore[override]
        """``factor × task.weight``; setting it sets :attr:`factor` (the task keeps its own)."""
        return self.factor * self.task.weight

    @weight.setter
    def weight(self, value: float) -> None:
        self.factor = _check_weight(value, self.task) / self.task.weight

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """The task's error."""
        return self.task.error(state)

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """The task's Jacobian."""
        return self.task.jacobian(state)

    def error_and_jacobian(
        self, state: RobotState
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The task's error and Jacobian."""
        return self.task.error_and_jacobian(state)

    def feedforward(self, state: RobotState) -> NDArray[np.float64] | None:
        """The task's feed-forward velocity."""
        return self.task.feedforward(state)

    def objective(self, tick: Tick) -> Objective:
        """The task's rows, unscaled (the level builder applies ``√weight``)."""
        return self.task.objective(tick)

    def error_norm(self, state: RobotState) -> float:
        """The task's ``||e||`` (the weight does not scale what is reported)."""
        return self.task.error_norm(state)

    def measure(self, state: RobotState) -> Measurement:
        """The task's figures."""
        return self.task.measure(state)

    def __repr__(self) -> str:
        return f"WeightedTask({self.task!r}, {self.factor!r})"


class TaskRows(_TaskView):
    """Rows ``rows`` of task ``task``: what ``task % rows`` builds.

    A view named ``"<task>[i,j,...]"``: its error is ``e[rows]``, its
    Jacobian ``J[rows]`` and its feed-forward ``ẋ*[rows]``; weight, gain and
    target are the task's.

    Args:
        task: A plain :class:`Task` (a view's rows are taken from its task:
            ``(a % [0, 1, 2]) % [2]`` is ``a % [2]``).
        rows: Row indices, ≥ 0, distinct, at least one.

    Raises:
        InvalidOptionError: Bad indices, or an index beyond the task's rows
            when they are known without a robot (frame, CoM, posture tasks).
        InvalidHierarchyError: ``task`` is a limit.
    """

    def __init__(self, task: Task, rows: Iterable[int] | int) -> None:
        _check_goal(task, f"{_show(task)} % {_show_rows(rows)}", "has rows to select")
        if isinstance(task, WeightedTask):
            raise InvalidHierarchyError(  # apply_operator turns (w * a) % r into w * (a % r)
                f"TaskRows({task!r}): take the rows of the task, then weight them"
            )
        picked = _check_rows(rows, task)
        if isinstance(task, TaskRows):
            n = len(task.rows)
            bad = [i for i in picked if i >= n]
            if bad:
                raise InvalidOptionError(
                    f"{_show(task)} % {list(picked)}: row {bad[0]} is out of range; "
                    f"{task.name!r} has {n} rows (0..{n - 1})"
                )
            picked = tuple(task.rows[i] for i in picked)
            task = task.task
        else:
            size = _row_count(task)
            if size is not None:
                _check_in_range(picked, size, task, "")
        StackItem.__init__(self, name=f"{task.name}[{','.join(map(str, picked))}]")
        self.task = task
        self.rows = picked
        self._index = np.array(picked, dtype=np.intp)
        self._index.setflags(write=False)

    @property
    def weight(self) -> float:  # type: ignore[override]
        """The task's weight; setting it sets the task's."""
        return self.task.weight

    @weight.setter
    def weight(self, value: float) -> None:
        self.task.weight = value

    def _pick(self, values: NDArray[np.float64], where: str) -> NDArray[np.float64]:
        a = np.asarray(values, dtype=float)
        _check_in_range(self.rows, a.shape[0], self.task, where)
        return a[self._index]

    def validate(self, robot: Robot) -> None:
        """The task's check, then the rows against its size on ``robot`` (at its q0)."""
        self.task.validate(robot)
        if _row_count(self.task) is None:
            scratch = robot.clone()  # own workspace: a state the caller holds stays valid
            size = np.asarray(self.task.error(scratch.state(scratch.q0))).shape[0]
            _check_in_range(self.rows, size, self.task, f" on {robot.name} at its q0")

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """``e[rows]``."""
        return self._pick(self.task.error(state), " at this state")

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """``J[rows]``."""
        return self._pick(self.task.jacobian(state), " at this state")

    def error_and_jacobian(
        self, state: RobotState
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(e[rows], J[rows])``."""
        e, J = self.task.error_and_jacobian(state)
        return self._pick(e, " at this state"), self._pick(J, " at this state")

    def feedforward(self, state: RobotState) -> NDArray[np.float64] | None:
        """``ẋ*[rows]``, or ``None`` for a still target."""
        xd = self.task.feedforward(state)
        return None if xd is None else self._pick(xd, " at this state")

    def objective(self, tick: Tick) -> Objective:
        """The selected rows of the task's ``J q̇ = ẋ* + gain · e``."""
        obj = self.task.objective(tick)
        return Objective(self._pick(obj.A, " at this tick"), self._pick(obj.b, " at this tick"))

    def __repr__(self) -> str:
        return f"TaskRows({self.task!r}, {list(self.rows)!r})"


def _row_count(task: Task) -> int | None:
    """The number of rows of ``task`` when it is known without a robot, else ``None``."""
    if isinstance(task, TaskRows):
        return len(task.rows)
    if isinstance(task, WeightedTask):
        return _row_count(task.task)
    if isinstance(task, FrameTask):
        return int(np.count_nonzero(task.mask))
    if isinstance(task, RelativeFrameTask):
        return 6 if task.mode == "pose" else 3
    if isinstance(task, ComTask):
        return len(task.axes)
    if isinstance(task, PostureTask):
        return int(np.asarray(task.dofs).size)
    return None


def _check_in_range(rows: tuple[int, ...], size: int, task: Task, where: str) -> None:
    bad = [i for i in rows if i >= size]
    if bad:
        raise InvalidOptionError(
            f"{_show(task)} % {list(rows)}: row {bad[0]} is out of range; {task.name!r} has "
            f"{size} rows (0..{size - 1}){where}"
        )


def _check_rows(rows: Any, task: Task) -> tuple[int, ...]:
    where = f"{_show(task)} % {_show_rows(rows)}"
    values = [rows] if isinstance(rows, numbers.Integral) else rows
    try:
        picked = list(values)
    except TypeError:
        raise InvalidOptionError(
            f"{where}: `%` takes a row index or a list of row indices, got {type(rows).__name__}"
        ) from None
    for i in picked:
        if isinstance(i, bool) or not isinstance(i, numbers.Integral):
            raise InvalidOptionError(f"{where}: row indices must be integers, got {i!r}")
        if i < 0:
            raise InvalidOptionError(f"{where}: row indices must be ≥ 0, got {i}")
    if not picked:
        raise InvalidOptionError(f"{where}: select at least one row")
    if len(set(picked)) != len(picked):
        raise InvalidOptionError(f"{where}: row indices must be distinct, got {picked}")
    return tuple(int(i) for i in picked)


def _check_weight(weight: Any, task: StackItem) -> float:
    where = f"{_show_number(weight)} * {_show(task)}"
    if isinstance(weight, bool) or not isinstance(weight, numbers.Real):
        raise InvalidOptionError(f"{where}: a weight must be a number, got {weight!r}")
    w = float(weight)
    if not (math.isfinite(w) and w > 0.0):
        raise InvalidOptionError(f"{where}: a weight must be finite and > 0, got {weight!r}")
    return w


def _check_goal(item: Any, where: str, what: str) -> None:
    if isinstance(item, Limit):
        raise InvalidHierarchyError(
            f"{where}: {item.name!r} is a constraint ({type(item).__name__}), used as a goal: "
            f"only a task {what}. A constraint holds whole: put it in a level of its own or "
            "after `<<`"
        )
    if not isinstance(item, Task):
        raise InvalidHierarchyError(
            f"{where}: expected an hqp.tasks.Task, got {type(item).__name__}"
        )


# ---------------------------------------------------------------------------- operators
def _is_operand(x: Any) -> bool:
    return isinstance(x, (StackItem, Stack))


def _is_number(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _levels(x: StackItem | Stack) -> Levels:
    return ((x,),) if isinstance(x, StackItem) else x.levels


def _inactive(x: StackItem | Stack) -> set[str]:
    if isinstance(x, StackItem):
        return set()
    return {t.name for t in x.tasks if not x.is_active(t.name)}


def _make(levels: Levels, where: str, inactive: set[str]) -> Stack:
    _check_unique(levels, where)
    stack = Stack(levels)
    for name in sorted(inactive):
        stack.deactivate(name)
    return stack


def _base_and_rows(item: StackItem) -> tuple[StackItem, tuple[int, ...] | None]:
    if isinstance(item, WeightedTask):
        item = item.task
    if isinstance(item, TaskRows):
        return item.task, item.rows
    return item, None


def _check_unique(levels: Levels, where: str) -> None:
    """No name twice; one task twice only as disjoint row subsets."""
    items = [t for level in levels for t in level]
    names = [t.name for t in items]
    for name in names:
        if names.count(name) > 1:
            raise InvalidHierarchyError(
                f"{where}: the task {name!r} appears twice; an entry has one place in a stack "
                "(to split a task's rows between levels, use task % [rows])"
            )
    groups: dict[int, list[tuple[StackItem, tuple[int, ...] | None, StackItem]]] = defaultdict(list)
    for item in items:
        base, rows = _base_and_rows(item)
        groups[id(base)].append((base, rows, item))
    for group in groups.values():
        if len(group) < 2:
            continue
        base = group[0][0]
        shown = ", ".join(format_entry(item) for _, _, item in group)
        if any(rows is None for _, rows, _ in group):
            raise InvalidHierarchyError(
                f"{where}: the task {base.name!r} appears twice ({shown}); a task has one "
                "place in a stack, or disjoint row subsets in several"
            )
        seen: set[int] = set()
        for _, rows, _ in group:
            overlap = seen & set(rows or ())
            if overlap:
                raise InvalidHierarchyError(
                    f"{where}: the task {base.name!r} appears twice ({shown}): row "
                    f"{min(overlap)} is in two entries; row subsets of one task must be disjoint"
                )
            seen |= set(rows or ())


def _show(x: Any) -> str:
    """An operand as it reads in an expression (shortened), for messages."""
    if isinstance(x, Stack):  # levels in order: `a / b`, not `b << a`, reads plainly here
        text = _chain(x.levels)
        text = f"({text})" if len(x.levels) > 1 or len(x.levels[0]) > 1 else text
    elif isinstance(x, StackItem):
        text = format_entry(x)
    elif _is_number(x):
        text = _show_number(x)
    else:
        text = repr(x)
    return text if len(text) <= _MAX_SHOWN else text[: _MAX_SHOWN - 1] + "…"


def _show_number(x: Any) -> str:
    if isinstance(x, numbers.Real) and not isinstance(x, bool):
        return repr(float(x)) if not isinstance(x, numbers.Integral) else str(int(x))
    return repr(x)


def _show_rows(rows: Any) -> str:
    try:
        return str([int(i) for i in rows]) if not isinstance(rows, numbers.Integral) else str(rows)
    except (TypeError, ValueError):
        return repr(rows)


def _one_level(x: StackItem | Stack, where: str, side: str) -> tuple[StackItem, ...]:
    levels = _levels(x)
    if len(levels) != 1:
        raise InvalidHierarchyError(
            f"{where}: `+` joins entries in one level, but its {side} side {_show(x)} has "
            f"{len(levels)} levels; `/` binds tighter than `+`: write (a + b) / c for a shared "
            "level above c"
        )
    return levels[0]


def apply_operator(op: str, left: Any, right: Any) -> Any:
    """``left op right`` for ``op`` in :data:`OPERATORS` (what the dunder methods call).

    Returns:
        A :class:`~hqp.tasks.Stack` for ``/``, ``+`` and ``<<``; a
        :class:`WeightedTask` (a single task) or a one-level stack for ``*``;
        a :class:`TaskRows` for ``%``; ``NotImplemented`` when neither side is
        a task or stack (so Python raises its usual ``TypeError``).

    Raises:
        InvalidHierarchyError: An operator applied to what it does not apply
            to (see the module docstring), or the same task twice.
        InvalidOptionError: A bad weight or row index.
    """
    if op == "/":
        return _divide(left, right)
    if op == "+":
        return _join(left, right)
    if op == "*":
        return _weigh(left, right)
    if op == "%":
        return _select(left, right)
    if op == "<<":
        return _constrain(left, right)
    raise InvalidOptionError(f"unknown stack operator {op!r}; operators: {list(OPERATORS)}")


def _not_a_number(left: Any, right: Any, op: str, hint: str) -> None:
    if _is_number(left) or _is_number(right):
        raise InvalidHierarchyError(f"{_show(left)} {op} {_show(right)}: {hint}")


def _divide(left: Any, right: Any) -> Any:
    _not_a_number(
        left, right, "/",
        "`/` puts a task above another, not a number; to weight a task inside a level "
        "write a / (w * b)",
    )  # fmt: skip
    if not (_is_operand(left) and _is_operand(right)):
        return NotImplemented
    where = f"{_show(left)} / {_show(right)}"
    return _make(_levels(left) + _levels(right), where, _inactive(left) | _inactive(right))


def _join(left: Any, right: Any) -> Any:
    _not_a_number(left, right, "+", "`+` joins two tasks in one level, not a number")
    if not (_is_operand(left) and _is_operand(right)):
        return NotImplemented
    where = f"{_show(left)} + {_show(right)}"
    level = _one_level(left, where, "left") + _one_level(right, where, "right")
    return _make((level,), where, _inactive(left) | _inactive(right))


def _weigh(left: Any, right: Any) -> Any:
    # Booleans are numbers to Python: take them here, so the weight check refuses them.
    if isinstance(left, numbers.Real) and _is_operand(right):
        weight, x = left, right
    elif isinstance(right, numbers.Real) and _is_operand(left):
        weight, x = right, left
    elif _is_operand(left) and _is_operand(right):
        raise InvalidHierarchyError(
            f"{_show(left)} * {_show(right)}: `*` weights a task by a number; to put two "
            "tasks in one level write a + b"
        )
    else:
        return NotImplemented
    if isinstance(x, StackItem):
        return WeightedTask(x, weight)  # type: ignore[arg-type]  # a Limit is refused there
    if len(x.levels) != 1:
        raise InvalidHierarchyError(
            f"{_show_number(weight)} * {_show(x)}: a weight applies inside one level, and this "
            f"stack has {len(x.levels)}; weight its tasks one by one"
        )
    level = tuple(WeightedTask(t, weight) for t in x.levels[0])  # type: ignore[arg-type]
    return _make((level,), f"{_show_number(weight)} * {_show(x)}", _inactive(x))


def _select(left: Any, right: Any) -> Any:
    if isinstance(left, Stack):
        raise InvalidHierarchyError(
            f"{_show(left)} % {_show_rows(right)}: `%` selects rows of one task, not of a "
            "stack; `/` and `%` bind alike, left to right: write a / (b % [rows])"
        )
    if not isinstance(left, StackItem):
        return NotImplemented
    if isinstance(left, WeightedTask):  # (w * a) % rows is w * (a % rows)
        return WeightedTask(TaskRows(left.task, right), left.factor)
    return TaskRows(left, right)  # type: ignore[arg-type]  # a Limit is refused there


def _constrain(left: Any, right: Any) -> Any:
    _not_a_number(left, right, "<<", "`<<` adds constraints (limits) to a stack, not a number")
    if not (_is_operand(left) and _is_operand(right)):
        return NotImplemented
    where = f"{_show(left)} << {_show(right)}"
    for level in _levels(right):
        for item in level:
            if not isinstance(item, Limit):
                raise InvalidHierarchyError(
                    f"{where}: `<<` adds constraints that every level inherits, and "
                    f"{item.name!r} is a {type(item).__name__} (a goal), not an "
                    "hqp.tasks.Limit; put a goal in a level with `/` or `+`"
                )
    return _make(_levels(right) + _levels(left), where, _inactive(left) | _inactive(right))


# ---------------------------------------------------------------------------- printing
def format_name(name: str) -> str:
    """``name`` as it reads in an expression: bare if a Python identifier, else quoted."""
    if _IDENTIFIER.match(name) and not keyword.iskeyword(name):
        return name
    return repr(name)


def format_entry(item: StackItem) -> str:
    """One stack entry as an expression: ``ee``, ``0.1 * posture``, ``ee % [0, 1, 2]``."""
    if isinstance(item, WeightedTask):
        return f"{_show_number(item.factor)} * {format_entry(item.task)}"
    if isinstance(item, TaskRows):
        return f"{format_name(item.task.name)} % [{', '.join(map(str, item.rows))}]"
    return format_name(item.name)


def _level_text(level: tuple[StackItem, ...]) -> str:
    return " + ".join(format_entry(t) for t in level)


def _chain(levels: Levels) -> str:
    if len(levels) == 1:
        return _level_text(levels[0])
    parts = []
    for level in levels:
        text = _level_text(level)
        bare = len(level) == 1 and text == format_name(level[0].name)
        parts.append(text if bare else f"({text})")
    return " / ".join(parts)


def format_stack(stack: Stack) -> str:
    """The expression that builds ``stack`` (its levels, inactive entries included).

    Levels are joined by ``/``, entries of a level by ``+``; a top level that
    holds only limits, above other levels, is written last after ``<<``.
    :func:`parse_stack` of the text, with the same entries, gives the same
    levels.
    """
    levels = stack.levels
    top = levels[0]
    if len(levels) > 1 and all(isinstance(t, Limit) for t in top):
        constraints = _level_text(top)
        if len(top) > 1:
            constraints = f"({constraints})"
        return f"{_chain(levels[1:])} << {constraints}"
    return _chain(levels)


# ---------------------------------------------------------------------------- parsing
_BINARY = {ast.Div: "/", ast.Add: "+", ast.Mult: "*", ast.Mod: "%", ast.LShift: "<<"}


def parse_stack(text: str, entries: Mapping[str, StackItem]) -> Stack:
    """The stack an expression builds, its names looked up in ``entries``.

    The syntax is Python's, restricted to the operators of :data:`OPERATORS`,
    parentheses, entry names (bare identifiers or quoted strings, e.g.
    ``'joint limits'``), numbers (weights) and lists of integers (rows).
    Nothing is evaluated as Python. A text that is exactly an entry's name
    is that entry alone (no quotes needed: ``"joint limits"``).

    Args:
        text: E.g. ``"(ee + 0.1 * posture) / com << 'joint limits'"``.
        entries: Name → task or limit.

    Raises:
        InvalidHierarchyError: A syntax error, an unknown name (the message
            lists the names), or anything the operators refuse.
        InvalidOptionError: A bad weight or row index.
    """
    if not isinstance(text, str) or not text.strip():
        raise InvalidHierarchyError(f"a stack expression must be a non-empty string, got {text!r}")
    source = text.strip()
    if source in entries:  # a name alone needs no quotes: "joint limits"
        return Stack([[entries[source]]])
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise InvalidHierarchyError(
            f"stack expression {source!r}: invalid syntax at column {exc.offset}"
        ) from None
    value = _evaluate(tree.body, source, entries)
    if isinstance(value, StackItem):
        return Stack([[value]])
    if not isinstance(value, Stack):
        raise InvalidHierarchyError(
            f"stack expression {source!r} gives a {type(value).__name__}, not a stack of tasks"
        )
    return value


def _segment(source: str, node: ast.AST) -> str:
    return ast.get_source_segment(source, node) or ast.unparse(node)


def _lookup(name: str, entries: Mapping[str, StackItem], source: str) -> StackItem:
    try:
        return entries[name]
    except KeyError:
        close = difflib.get_close_matches(name, list(entries), n=3, cutoff=0.6)
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise InvalidHierarchyError(
            f"stack expression {source!r}: no task named {name!r}{hint}; tasks: {list(entries)}"
        ) from None


def _evaluate(node: ast.AST, source: str, entries: Mapping[str, StackItem]) -> Any:
    if isinstance(node, ast.Name):
        return _lookup(node.id, entries, source)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, str):
            return _lookup(node.value, entries, source)
        if _is_number(node.value):
            return node.value
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _evaluate(node.operand, source, entries)
        if _is_number(value):
            return -value if isinstance(node.op, ast.USub) else value
    elif isinstance(node, (ast.List, ast.Tuple)):
        values = [_evaluate(e, source, entries) for e in node.elts]
        if all(_is_number(v) for v in values):
            return values
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        op = _BINARY[type(node.op)]
        left = _evaluate(node.left, source, entries)
        right = _evaluate(node.right, source, entries)
        result = apply_operator(op, left, right)
        if result is NotImplemented:
            raise InvalidHierarchyError(
                f"stack expression {source!r}: `{_segment(source, node)}`: {op} does not apply "
                f"to {type(left).__name__} and {type(right).__name__}"
            )
        return result
    raise InvalidHierarchyError(
        f"stack expression {source!r}: `{_segment(source, node)}` is not allowed; use task "
        f"names, numbers, lists of row indices, parentheses and {' '.join(OPERATORS)}"
    )
