"""The loop every velocity-level scenario runs: a :class:`hqp.control.Controller`, tick by tick.

:func:`drive` settles the robot on the start of its motion, then records
``ticks`` ticks: before each it lets the scenario move its targets and
obstacles, after each it lets it read what it wants to plot (a distance
after the step, a reached angle, ...). :func:`trace` builds the same
:class:`~hqp.scenarios.core.Trace` for loops that are not a controller's
(the torque level, a potential-field descent).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp.control import Controller, StepResult
from hqp.robots import Robot
from hqp.tasks import CollisionLimit, Limit, Stack

from .core import Setup, Trace

__all__ = ["drive", "entry_kinds", "trace"]

#: ``before(k, t)``: move targets and obstacles for tick ``k`` at time ``t`` (s).
Before = Callable[[int, float], None]
#: ``after(k, step, q)``: the scenario's own figures of tick ``k`` (``q``: after the step).
After = Callable[[int, StepResult, NDArray[np.float64]], Mapping[str, Any] | None]


def entry_kinds(stack: Stack) -> dict[str, str]:
    """Entry name -> ``"task"``, ``"collision"`` or ``"limit"`` (see :class:`Trace`)."""
    out = {}
    for item in stack.tasks:
        if isinstance(item, CollisionLimit):
            out[item.name] = "collision"
        elif isinstance(item, Limit):
            out[item.name] = "limit"
        else:
            out[item.name] = "task"
    return out


def trace(
    robot: Robot,
    *,
    dt: float,
    q: list[NDArray[np.float64]],
    v: list[NDArray[np.float64]],
    v_before: ArrayLike | None = None,
    errors: Mapping[str, list[float]] | None = None,
    kinds: Mapping[str, str] | None = None,
    min_distance: list[float] | None = None,
    solve_time: list[float] | None = None,
    series: Mapping[str, list[Any]] | None = None,
    info: Mapping[str, Any] | None = None,
) -> Trace:
    """A :class:`Trace` from per-tick lists (T entries each; ``dt`` in s)."""
    ticks = len(q)
    return Trace(
        t=dt * np.arange(ticks),
        q=np.array(q, dtype=float).reshape(ticks, robot.nq),
        v=np.array(v, dtype=float).reshape(ticks, robot.nv),
        v_before=np.zeros(robot.nv) if v_before is None else np.array(v_before, dtype=float),
        errors={k: np.array(e, dtype=float) for k, e in (errors or {}).items()},
        kinds=dict(kinds or {}),
        min_distance=(
            np.full(ticks, math.inf) if min_distance is None else np.array(min_distance, float)
        ),
        solve_time=np.zeros(ticks) if solve_time is None else np.array(solve_time, float),
        position_lower=np.array(robot.position_lower),
        position_upper=np.array(robot.position_upper),
        limited=np.array(robot.limited),
        velocity_limit=np.array(robot.velocity_limit),
        series={k: np.array(s) for k, s in (series or {}).items()},
        info=dict(info or {}),
    )


def drive(
    robot: Robot,
    stack: Stack,
    q: ArrayLike,
    setup: Setup,
    *,
    ticks: int,
    dt: float = 0.01,
    settle: int = 0,
    before: Before | None = None,
    after: After | None = None,
    info: Mapping[str, Any] | None = None,
    **options: Any,
) -> Trace:
    """Run ``stack`` on ``robot`` from ``q`` under the setup's backend and solver.

    Args:
        robot: The robot.
        stack: Its tasks and limits.
        q: Start configuration (nq,).
        setup: The run's setup (backend and solver are read from it).
        ticks: Ticks recorded.
        dt: Control period (s).
        settle: Ticks run before the recording starts, targets as they are
            (the arm settles on the start of its path); not recorded.
        before: Called before every recorded tick.
        after: Called after every recorded tick; the mapping it returns is
            appended to the trace's series.
        info: Scenario constants for the trace.
        **options: More keyword options of :class:`hqp.control.Controller`
            (``blend_time``, ``obstacle_formula``, ``alpha``, ...).
    """
    ctrl = Controller(robot, stack, dt=dt, **{**setup.control_options(), **options})
    q = np.array(q, dtype=float)
    for _ in range(settle):
        q = ctrl.step(q).q
    v_before = ctrl.velocity
    qs, vs, d, st = [], [], [], []
    errors: dict[str, list[float]] = {}
    series: dict[str, list[Any]] = {}
    for k in range(ticks):
        if before is not None:
            before(k, k * dt)
        step = ctrl.step(q)
        q = step.q
        qs.append(q)
        vs.append(step.v)
        d.append(step.min_distance)
        st.append(step.solve_time)
        for name, value in step.errors.items():
            errors.setdefault(name, [math.nan] * k).append(value)
        for column in errors.values():  # an entry switched off this tick
            if len(column) < k + 1:
                column.append(math.nan)
        if after is not None:
            for name, value in (after(k, step, q) or {}).items():
                series.setdefault(name, []).append(value)
    return trace(
        robot,
        dt=dt,
        q=qs,
        v=vs,
        v_before=v_before,
        errors=errors,
        kinds=entry_kinds(stack),
        min_distance=d,
        solve_time=st,
        series=series,
        info=info,
    )
