"""Inverse kinematics for planning pipelines: iterate the stack to convergence."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hqp.errors import InvalidOptionError
from hqp.robots import InvalidConfigurationError, Robot

from .controller import Controller
from .limits import JointLimitsTask
from .stack import Stack

StopReason = Literal["converged", "unreachable", "iteration_limit"]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        q: Final configuration (nq,); inside the joint limits.
        converged: Every goal task's error is below the tolerance.
        iterations: Steps taken.
        errors: ``task name → ||e||`` at ``q``.
        reason: ``"converged"``; ``"unreachable"`` (the goal error stopped
            decreasing: ``q`` is the best effort, e.g. a target out of reach or
            in conflict with a higher-priority task); ``"iteration_limit"``.
        limits_added: A :class:`JointLimitsTask` was put on top of the stack
            because it had none.
    """

    q: np.ndarray
    converged: bool
    iterations: int
    errors: Mapping[str, float]
    reason: StopReason
    limits_added: bool = False


def solve_ik(
    robot: Robot,
    stack: Stack,
    q_start: Any,
    *,
    tolerance: float = 1e-6,
    max_iterations: int = 200,
    max_step: float = 0.5,
    patience: int = 10,
    on_iterate: Callable[[int, np.ndarray], None] | None = None,
    **options: Any,
) -> IKResult:
    """Iterate the stack from ``q_start`` until its goal tasks converge.

    Each iteration is a control tick with ``dt = 1``: with gains of 1 each goal
    task takes a Gauss-Newton step ``J Δq = −e``, in priority order (damped by
    the controller's ``hqp_damping``, 0.05 by default; pass ``hqp_damping=0``
    for undamped steps). The
    joint limits hold at every iterate: the stack's :class:`JointLimitsTask`
    (or one added on top, without velocity limits, if it has none) bounds the
    step exactly, ``q_min ≤ q + Δq ≤ q_max``.

    Args:
        robot: The robot.
        stack: Tasks by priority; goal tasks (frame, CoM, ...) decide convergence.
        q_start: Initial configuration (nq,), inside the limits.
        tolerance: Largest goal-task error norm accepted (their units: m, rad).
        max_iterations: Iteration budget.
        max_step: Largest joint step per iteration (rad or m, ∞-norm); larger
            steps are scaled down (keeps far targets from overshooting).
        patience: Iterations without a 1e-9 improvement of the goal error
            before stopping as ``"unreachable"``.
        on_iterate: Called as ``on_iterate(k, q)`` after iteration ``k`` (for
            progress reports or to record the path).
        **options: Backend options, as for :class:`Controller`.

    Raises:
        InvalidOptionError: Bad tolerance, budget or step.
        hqp.robots.InvalidConfigurationError: ``q_start`` of the wrong size, not
            finite, or outside the joint limits.
    """
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise InvalidOptionError(f"tolerance must be positive, got {tolerance!r}")
    if not (isinstance(max_iterations, int) and max_iterations > 0):
        raise InvalidOptionError(f"max_iterations must be a positive int, got {max_iterations!r}")
    if not (math.isfinite(max_step) and max_step > 0):
        raise InvalidOptionError(f"max_step must be positive, got {max_step!r}")
    q = robot.check_configuration(q_start, what="q_start")
    if not robot.within_limits(q):
        raise robot_limits_error(robot, q)

    added = not any(isinstance(t, JointLimitsTask) for t in stack.tasks)
    if added:
        stack = Stack([[JointLimitsTask(robot, velocity=False)], *stack.levels])
    goals = [t for t in stack.tasks if t.kind == "goal"]
    controller = Controller(robot, stack, dt=1.0, blend_time=0.0, **options)

    def goal_error(state) -> float:
        return max((t.error_norm(state) for t in goals), default=0.0)

    best = goal_error(robot.state(q))
    stalled = 0
    reason: StopReason = "iteration_limit"
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if best <= tolerance:
            iterations -= 1
            reason = "converged"
            break
        step = controller.step(q)
        dv = step.v
        largest = float(np.abs(dv).max()) if dv.size else 0.0
        if largest > max_step:
            dv = dv * (max_step / largest)  # same direction, still inside the limits box
        q = robot.integrate(q, dv, 1.0)
        if on_iterate is not None:
            on_iterate(iterations, q.copy())
        err = goal_error(robot.state(q))
        if err < best - 1e-9 * max(1.0, best):
            stalled = 0
        else:
            stalled += 1
        best = min(best, err)
        if err <= tolerance:
            reason = "converged"
            break
        if stalled >= patience:
            reason = "unreachable"
            break
    state = robot.state(q)
    errors = {t.name: t.error_norm(state) for t in stack.tasks}
    return IKResult(
        q=q,
        converged=reason == "converged",
        iterations=iterations,
        errors=errors,
        reason=reason,
        limits_added=added,
    )


def robot_limits_error(robot: Robot, q: np.ndarray) -> InvalidConfigurationError:
    """A clear error naming the joints of ``q`` outside their limits."""
    bad = np.flatnonzero((q < robot.position_lower) | (q > robot.position_upper))
    names = [robot.model.names[int(j)] for j in range(1, robot.model.njoints)]
    return InvalidConfigurationError(
        f"q_start is outside the joint limits at configuration indices {bad.tolist()} "
        f"(joints: {names})"
    )
