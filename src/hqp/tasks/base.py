"""Two contracts for a stack's entries: :class:`Task` (equalities), :class:`Limit` (inequalities).

Both read one :class:`Tick` (the robot's state at one control tick, the
control period and the joint velocity applied in the previous period) and
write their rows in one typed container, which the level builder
concatenates:

- a :class:`Task` has an error ``e = x* ⊖ x`` (desired minus actual, the
  lecture's sign) and a task Jacobian ``J`` with ``ė = ẋ* − J q̇``, i.e.
  ``J = −∂e/∂q`` in the tangent space (``q ⊕ δ = pinocchio.integrate(q, δ)``).
  Its rows are always the lecture's closed-loop differential kinematics

      J q̇ = ẋ* + gain · e              (an :class:`Objective`)

  so ``e`` decays as ``exp(−gain · t)`` when the task is met. ``ẋ*`` is the
  target's feed-forward velocity (zero for a still target). A gradient task
  (the lecture's ``q̇ = k ∇p``: optimal pose, manipulability) is the same rows
  with ``J`` the selection of the joints it moves and ``e = ∇p``.
- a :class:`Limit` writes inequality rows ``lower ≤ C q̇ ≤ upper`` (a
  :class:`Constraint`): joint limits, collision dampers, a support polygon.
  It reports how far it is violated (0 when it holds), and it may give the
  projector backends an equality row of its own (the lecture's escape
  velocity away from an obstacle, :meth:`Limit.escape_objective`).

Neither keeps per-tick state: what changes from tick to tick (the previous
velocity for acceleration limits) arrives in the :class:`Tick`, so one task
can serve two controllers. Per-state caches (a collision limit's close pairs)
live in the state (:meth:`hqp.robots.RobotState.memo`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp._checks import as_vector, positive
from hqp._records import fast_init
from hqp.errors import InvalidOptionError, InvalidTargetError
from hqp.robots import Robot, RobotState

from ._operators import ExpressionOperators

if TYPE_CHECKING:
    from hqp.formulas.obstacle import ObstacleTerms

__all__ = [
    "Constraint",
    "Limit",
    "Measurement",
    "Objective",
    "StackItem",
    "Task",
    "TaskKind",
    "Tick",
    "check_target_vector",
    "selection",
]

TaskKind = Literal["goal", "regularization", "constraint"]


@fast_init
@dataclass(frozen=True)
class Tick:
    """What a task reads at one control tick.

    Attributes:
        state: The robot's kinematics at the tick's configuration.
        dt: Control period (s).
        previous_velocity: Joint velocity (nv,) applied over the previous
            period, or ``None`` at the first tick (acceleration limits then
            bound the change from rest).
    """

    state: RobotState
    dt: float
    previous_velocity: NDArray[np.float64] | None = None


@fast_init
@dataclass(frozen=True)
class Objective:
    """Equality rows ``A q̇ ≈ b`` (nv columns; zero rows allowed).

    Attributes:
        A: Rows (m, nv).
        b: Targets (m,).
        error: The task's error ``e`` this tick, when the task has one (a
            controller reports ``||e||`` from it without recomputing it).
    """

    A: NDArray[np.float64]
    b: NDArray[np.float64]
    error: NDArray[np.float64] | None = None


@fast_init
@dataclass(frozen=True)
class Constraint:
    """Inequality rows ``lower ≤ C q̇ ≤ upper`` (nv columns; ±inf bounds allowed)."""

    C: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


@fast_init
@dataclass(frozen=True)
class Measurement:
    """What a controller reports of one stack entry at one state.

    Attributes:
        error: A task's ``||e||``, or how far a limit is violated (0 when it
            holds), in the entry's units.
        min_distance: Smallest distance the entry watches (m); ``inf`` for
            entries that watch none.
    """

    error: float
    min_distance: float = float("inf")


class StackItem(ExpressionOperators, ABC):
    """What a :class:`~hqp.tasks.Stack` holds: a :class:`Task` or a :class:`Limit`.

    Entries combine into stacks by the math of tasks (``a / b``, ``a + b``,
    ``w * a``, ``a % rows``, ``s << c``; :mod:`hqp.tasks.expressions`).

    Attributes:
        name: Label used in stacks, results and error messages (unique in a stack).
    """

    kind: ClassVar[TaskKind]

    def __init__(self, *, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidOptionError(f"task name must be a non-empty string, got {name!r}")
        self.name = name

    def validate(self, robot: Robot) -> None:
        """Check that the entry fits ``robot`` (frame names, sizes); raise a clear error if not.

        Called whenever the entry joins a stack bound to a robot (see
        :meth:`hqp.tasks.Stack.bind`), so a misspelt frame fails at set-up,
        not in the control loop. The default accepts any robot.
        """
        return None

    @abstractmethod
    def measure(self, state: RobotState) -> Measurement:
        """The figures a controller reports for this entry at ``state``."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class Task(StackItem):
    """An equality task: rows ``J q̇ = ẋ* + gain · e`` (see the module docstring).

    Subclasses implement :meth:`error` and :meth:`jacobian` (or, to share
    work between the two, :meth:`error_and_jacobian`), and
    :meth:`feedforward` if their target can move.

    Args:
        name: Task name.
        gain: Convergence rate of the error (1/s).
        weight: Weight of the task's rows inside its level, > 0: a level
            minimises ``Σ weight_i ||J_i q̇ − ẋ_i||²`` over its tasks (as
            OpenSoT's ``t1 + 0.1*t2``). Irrelevant for a task alone in its level.

    Attributes:
        kind: ``"goal"`` (has a target; counts for IK convergence) or
            ``"regularization"`` (posture-like, never "converged").
    """

    kind: ClassVar[TaskKind] = "goal"

    def __init__(self, *, name: str, gain: float = 1.0, weight: float = 1.0) -> None:
        super().__init__(name=name)
        self.gain = positive(gain, f"task {name!r}: gain")
        self.weight = positive(weight, f"task {name!r}: weight")

    @abstractmethod
    def error(self, state: RobotState) -> NDArray[np.float64]:
        """The task error ``e = x* ⊖ x`` at this state (units per task)."""

    @abstractmethod
    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """The task Jacobian ``J = −∂e/∂q`` (m, nv) at this state."""

    def error_and_jacobian(
        self, state: RobotState
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(error(state), jacobian(state))``; override to share work between the two."""
        return self.error(state), self.jacobian(state)

    def feedforward(self, state: RobotState) -> NDArray[np.float64] | None:
        """The target's velocity ``ẋ*`` (m,), the error's units per second; ``None`` if still."""
        return None

    def objective(self, tick: Tick) -> Objective:
        """The rows ``J q̇ = ẋ* + gain · e`` at this tick."""
        e, J = self.error_and_jacobian(tick.state)
        # Float arrays already (the built-in tasks'): no np.asarray call.
        if type(e) is not np.ndarray or e.dtype != np.float64:
            e = np.asarray(e, dtype=float)
        if type(J) is not np.ndarray or J.dtype != np.float64:
            J = np.asarray(J, dtype=float)
        b = self.gain * e
        xd = self.feedforward(tick.state)
        if xd is not None:
            b = b + xd
        return Objective(J, b, e)

    def error_norm(self, state: RobotState) -> float:
        """``||e||₂``, the figure reported per task by the controller and IK."""
        return float(np.linalg.norm(self.error(state)))

    def measure(self, state: RobotState) -> Measurement:
        """``Measurement(error_norm(state))``."""
        return Measurement(self.error_norm(state))


class Limit(StackItem):
    """An inequality constraint: rows ``lower ≤ C q̇ ≤ upper`` that hold for every level below it."""

    kind: ClassVar[TaskKind] = "constraint"

    @abstractmethod
    def constraint(self, tick: Tick) -> Constraint:
        """The rows at this tick."""

    @abstractmethod
    def violation(self, state: RobotState) -> float:
        """How far the limit is broken at ``state`` (≥ 0, the limit's units; 0 when it holds)."""

    def escape_objective(self, tick: Tick) -> Objective | None:
        """Equality rows the projector backends use instead of :meth:`constraint`, or ``None``.

        The projector methods know only equalities: by default they enforce
        the constraint rows through an active set (violated rows clamped to
        their bound). A collision limit returns the lecture's escape rows
        instead.
        """
        return None

    def obstacle_terms(self, tick: Tick) -> ObstacleTerms | None:
        """The lecture's obstacle quantities (``J_o``, ``ẋ_o``, ``J_do``, ``ẋ_do``), or ``None``.

        Collision limits return them for :func:`hqp.formulas.obstacle_velocity`;
        other limits return ``None``.
        """
        return None

    def measure(self, state: RobotState) -> Measurement:
        """``Measurement(violation(state))``."""
        return Measurement(self.violation(state))


def check_target_vector(value: ArrayLike, size: int, what: str) -> NDArray[np.float64]:
    """A finite vector of ``size`` entries, read-only, or :class:`InvalidTargetError`."""
    v = as_vector(value, what, error=InvalidTargetError, size=size)
    v.setflags(write=False)
    return v


def selection(indices: NDArray[np.intp], nv: int) -> NDArray[np.float64]:
    """Rows (k, nv) selecting the velocities ``indices``."""
    S = np.zeros((indices.size, nv))
    S[np.arange(indices.size), indices] = 1.0
    return S
