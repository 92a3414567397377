"""The task interface: a task reads one robot state and writes the rows of a level."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from hqp._validation import as_vector
from hqp.errors import HQPError, InvalidOptionError
from hqp.robots import Robot, RobotState

TaskKind = Literal["goal", "regularization", "constraint"]


class InvalidTargetError(HQPError):
    """A task target is malformed (NaN, wrong shape, not a rotation); the old one is kept."""


@dataclass(frozen=True)
class TaskRows:
    """Rows one task contributes to its level, in joint-velocity space (nv columns).

    Equality rows ``A q̇ ≈ b`` and/or inequality rows ``lower ≤ C q̇ ≤ upper``;
    a part a task does not have is ``None``. Zero rows are allowed (an
    obstacle task with no obstacle near writes none).
    """

    A: np.ndarray | None = None
    b: np.ndarray | None = None
    C: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None


def check_gain(gain: Any, what: str = "gain") -> float:
    """A positive, finite gain in 1/s (or the task's stated unit)."""
    try:
        g = float(gain)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{what} must be a number, got {gain!r}") from None
    if not (math.isfinite(g) and g > 0):
        raise InvalidOptionError(f"{what} must be positive and finite, got {gain!r}")
    return g


def check_dt(dt: Any) -> float:
    """A positive, finite time step in seconds."""
    return check_gain(dt, "dt")


class Task(ABC):
    """One task of a stack.

    A task has an error ``e(q)`` (in its own units) and its Jacobian
    ``J = ∂e/∂q`` in the tangent space of the configuration, so that
    ``e(q ⊕ δ) ≈ e(q) + J δ`` where ``q ⊕ δ = pinocchio.integrate(q, δ)``.
    :meth:`rows` turns them into the rows of its level; the default is the
    first-order error dynamics ``J q̇ = −gain · e``, which makes the error
    decay as ``exp(−gain · t)`` when the task is met.

    Attributes:
        kind: ``"goal"`` (has a target; counts for IK convergence),
            ``"regularization"`` (posture-like, never "converged") or
            ``"constraint"`` (inequality rows: limits, obstacles, balance).
        name: Label used in stacks, results and error messages.
        gain: Convergence rate in 1/s.
    """

    kind: ClassVar[TaskKind] = "goal"

    def __init__(self, *, name: str, gain: float = 1.0) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidOptionError(f"task name must be a non-empty string, got {name!r}")
        self.name = name
        self.gain = check_gain(gain, f"task {name!r}: gain")

    def validate(self, robot: Robot) -> None:
        """Check that the task fits ``robot`` (frame names, sizes); raise a clear error if not.

        Called by :class:`~hqp.tasks.Controller` before the first tick, so a
        misspelt frame fails at set-up, not in the control loop. The
        default accepts any robot (tasks without names to check).
        """
        return None

    @abstractmethod
    def error(self, state: RobotState) -> np.ndarray:
        """The task error ``e(q)`` at this state (see the class docstring for units)."""

    @abstractmethod
    def jacobian(self, state: RobotState) -> np.ndarray:
        """``∂e/∂q`` (m, nv) at this state."""

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """Rows for backend ``"hqp"``: by default ``J q̇ = −gain · e``.

        Args:
            state: The tick's kinematics.
            dt: Control period in seconds (used by tasks with bounds).
        """
        return TaskRows(A=self.jacobian(state), b=-self.gain * self.error(state))

    def projector_rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """Rows for the projector backends (equality rows); by default :meth:`rows`."""
        return self.rows(state, dt=dt)

    def error_norm(self, state: RobotState) -> float:
        """``||e(q)||₂``, the figure reported per task by the controller and IK."""
        return float(np.linalg.norm(self.error(state)))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


def check_target_vector(value: Any, size: int, what: str) -> np.ndarray:
    """A finite vector of ``size`` entries, read-only, or :class:`InvalidTargetError`."""
    v = as_vector(value, what, error=InvalidTargetError, size=size)
    v.setflags(write=False)
    return v
