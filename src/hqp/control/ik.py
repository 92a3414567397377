"""Inverse kinematics for planning pipelines: iterate the stack to convergence, with restarts.

:func:`inverse_kinematics` repeats :func:`~hqp.control.step` with ``dt = 1``
(each goal task takes a damped Gauss-Newton step ``J Δq = e`` in priority
order) until the goal tasks converge, and says why it stopped. A stall is
either a target out of reach, when a reach bound proves it, or a local
minimum (against joint limits, at a singularity, or held by a higher-priority
entry); ``restarts`` tries again from random configurations.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp._checks import positive
from hqp.errors import InvalidConfigurationError, InvalidOptionError
from hqp.robots import Robot, RobotState
from hqp.tasks import FrameTask, JointLimit, Stack, Task

from .controller import Controller, ControlOptions

__all__ = ["IKResult", "StopReason", "inverse_kinematics", "reach_bound"]

StopReason = Literal["converged", "local_minimum", "unreachable", "iteration_limit"]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`inverse_kinematics`.

    Attributes:
        q: Final configuration (nq,); inside the joint limits. With restarts,
            the best of all attempts (smallest goal error).
        converged: Every goal task's error is below the tolerance.
        iterations: Steps taken by the attempt that gave ``q``.
        errors: ``entry name → figure`` at ``q`` (a task's ``||e||``, a limit's violation).
        reason: ``"converged"``; ``"unreachable"`` (a frame target lies beyond
            the reach of its chain: no configuration can meet it);
            ``"local_minimum"`` (the goal error stopped decreasing although no
            bound proves the target out of reach: joint limits, a singularity
            or a higher-priority entry hold it; restarts may help);
            ``"iteration_limit"``.
        attempts: Runs made (1 + the restarts used).
        limits_added: A :class:`~hqp.tasks.JointLimit` was put on top of the
            stack because it had none.
    """

    q: NDArray[np.float64]
    converged: bool
    iterations: int
    errors: Mapping[str, float]
    reason: StopReason
    attempts: int = 1
    limits_added: bool = False


def reach_bound(robot: Robot, frame: str) -> tuple[NDArray[np.float64], float] | None:
    """A ball ``(centre, radius)`` (world frame, m) that holds every position of ``frame``.

    The centre is the origin of the first moving joint of the frame's chain
    (fixed in the world for a fixed-base robot); the radius is the sum of the
    offsets between the chain's joints, the frame's offset and the range of
    its prismatic joints. ``None`` when no such bound exists (a floating
    base, an unbounded prismatic joint).
    """
    model = robot.model
    f = model.frames[robot.frame_id(frame)]
    chain = [int(j) for j in model.supports[f.parentJoint]][1:]
    if not chain:
        return np.array(f.placement.translation, dtype=float), 0.0
    if robot.floating_base:
        return None
    centre = np.array(model.jointPlacements[chain[0]].translation, dtype=float)
    radius = float(np.linalg.norm(f.placement.translation))
    for j in chain[1:]:
        radius += float(np.linalg.norm(model.jointPlacements[j].translation))
    for j in chain:
        joint = model.joints[j]
        if joint.shortname().startswith("JointModelP"):  # prismatic: its travel adds to the reach
            lo = float(model.lowerPositionLimit[joint.idx_q])
            hi = float(model.upperPositionLimit[joint.idx_q])
            if not (math.isfinite(lo) and math.isfinite(hi)) or max(abs(lo), abs(hi)) > 1e300:
                return None
            radius += max(abs(lo), abs(hi))
    return centre, radius


def _out_of_reach(robot: Robot, goals: list[Task]) -> bool:
    """Whether some frame position target lies beyond its chain's reach bound."""
    for task in goals:
        if not isinstance(task, FrameTask) or task.mode == "orientation":
            continue
        bound = reach_bound(robot, task.frame)
        if bound is None:
            continue
        centre, radius = bound
        if float(np.linalg.norm(task.target.translation - centre)) > radius * (1 + 1e-9):
            return True
    return False


def inverse_kinematics(
    robot: Robot,
    stack: Stack,
    q_start: ArrayLike,
    *,
    tolerance: float = 1e-6,
    max_iterations: int = 200,
    max_step: float = 0.5,
    patience: int = 10,
    restarts: int = 0,
    rng: np.random.Generator | int | None = None,
    on_iterate: Callable[[int, NDArray[np.float64]], None] | None = None,
    **options: Any,
) -> IKResult:
    """Iterate the stack from ``q_start`` until its goal tasks converge.

    Each iteration is a control step with ``dt = 1``: with gains of 1 each
    goal task takes a Gauss-Newton step ``J Δq = e``, in priority order
    (damped by the controller's default ``damping``; pass ``damping=0`` for
    undamped steps). The joint limits hold at every iterate: the stack's
    :class:`~hqp.tasks.JointLimit` (or one added on top, without velocity
    limits, if it has none) bounds the step exactly, ``q_min ≤ q + Δq ≤ q_max``.

    Args:
        robot: The robot.
        stack: Entries by priority; goal tasks (frame, CoM, ...) decide convergence.
        q_start: Initial configuration (nq,), inside the limits.
        tolerance: Largest goal-task error norm accepted (their units: m, rad).
        max_iterations: Iteration budget per attempt.
        max_step: Largest joint step per iteration (rad or m, ∞-norm); larger
            steps are scaled down (keeps far targets from overshooting).
        patience: Iterations without a 1e-9 improvement of the goal error
            before an attempt stops.
        restarts: After a ``"local_minimum"`` or ``"iteration_limit"``, try
            again up to this many times from random configurations
            (:meth:`hqp.robots.Robot.random_configuration`, base kept); the
            best attempt is returned. A target proven out of reach is not retried.
        rng: Seed or NumPy generator of the restarts (reproducible when given).
        on_iterate: Called as ``on_iterate(k, q)`` after iteration ``k`` of
            every attempt (for progress reports or to record the path).
        **options: Fields of :class:`~hqp.control.ControlOptions`.

    Raises:
        InvalidOptionError: Bad tolerance, budget, step or restarts.
        hqp.errors.InvalidConfigurationError: ``q_start`` of the wrong size, not
            finite, or outside the joint limits.
    """
    tolerance = positive(tolerance, "tolerance")
    max_step = positive(max_step, "max_step")
    for what, value, low in (("max_iterations", max_iterations, 1), ("restarts", restarts, 0)):
        try:
            ok = operator.index(value) >= low and not isinstance(value, bool)
        except TypeError:
            ok = False
        if not ok:
            raise InvalidOptionError(f"{what} must be an integer ≥ {low}, got {value!r}")
    # The guard's trust region is for control in time; IK has its own step control.
    options.setdefault("priority_guard", False)
    ControlOptions(**options).validated()
    q0 = robot.check_configuration(q_start, what="q_start")
    if not robot.within_limits(q0):
        raise robot_limits_error(robot, q0)

    added = not any(isinstance(t, JointLimit) for t in stack.tasks)
    if added:
        stack = Stack([[JointLimit(robot, velocity=False)], *stack.levels])
    goals = [t for t in stack.tasks if isinstance(t, Task) and t.kind == "goal"]
    out_of_reach = _out_of_reach(robot, goals)
    generator = np.random.default_rng(rng)

    def goal_error(state: RobotState) -> float:
        return max((t.error_norm(state) for t in goals), default=0.0)

    runs: list[tuple[float, NDArray[np.float64], int, StopReason]] = []
    q = q0
    for attempt in range(restarts + 1):
        if attempt > 0:
            q = robot.random_configuration(generator)
        controller = Controller(robot, stack, dt=1.0, blend_time=0.0, **options)
        err, q, iterations, reason = _attempt(
            robot, controller, q, goal_error, tolerance, max_iterations, max_step, patience,
            on_iterate,
        )  # fmt: skip
        if reason == "local_minimum" and out_of_reach:
            reason = "unreachable"
        runs.append((err, q, iterations, reason))
        if reason in ("converged", "unreachable"):
            break
    attempts = len(runs)
    _, q, iterations, reason = min(runs, key=lambda run: run[0])
    state = robot.state(q)
    errors = {t.name: t.measure(state).error for t in stack.tasks}
    return IKResult(
        q=q,
        converged=reason == "converged",
        iterations=iterations,
        errors=errors,
        reason=reason,
        attempts=attempts,
        limits_added=added,
    )


def _attempt(
    robot: Robot,
    controller: Controller,
    q: NDArray[np.float64],
    goal_error: Callable[[RobotState], float],
    tolerance: float,
    max_iterations: int,
    max_step: float,
    patience: int,
    on_iterate: Callable[[int, NDArray[np.float64]], None] | None,
) -> tuple[float, NDArray[np.float64], int, StopReason]:
    """One run from ``q``: ``(goal error, q, iterations, reason)``."""
    best = goal_error(robot.state(q))
    stalled = 0
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if best <= tolerance:
            return best, q, iterations - 1, "converged"
        dv = controller.step(q).v
        largest = float(np.abs(dv).max()) if dv.size else 0.0
        if largest > max_step:
            dv = dv * (max_step / largest)  # same direction, still inside the limits box
        q = robot.integrate(q, dv, 1.0)
        if on_iterate is not None:
            on_iterate(iterations, q.copy())
        err = goal_error(robot.state(q))
        stalled = 0 if err < best - 1e-9 * max(1.0, best) else stalled + 1
        best = min(best, err)
        if err <= tolerance:
            return err, q, iterations, "converged"
        if stalled >= patience:
            return err, q, iterations, "local_minimum"
    return goal_error(robot.state(q)), q, iterations, "iteration_limit"


def robot_limits_error(robot: Robot, q: NDArray[np.float64]) -> InvalidConfigurationError:
    """A clear error naming the joints of ``q`` outside their limits."""
    m = robot.limited
    bad = np.flatnonzero(((q < robot.position_lower) | (q > robot.position_upper)) & m)
    names = [robot.model.names[int(j)] for j in range(1, robot.model.njoints)]
    return InvalidConfigurationError(
        f"q_start is outside the joint limits at configuration indices {bad.tolist()} "
        f"(joints: {names})"
    )
