"""Joint-space tasks: posture, the lecture's optimal pose (mid joint range), manipulability.

They act on every joint of the robot (revolute, prismatic and continuous
alike; a floating base is left free): :attr:`hqp.robots.Robot.joint_velocity_indices`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hqp.errors import InvalidOptionError, InvalidTargetError
from hqp.robots import Robot, RobotState

from .base import Task, selection

__all__ = ["JointRangeTask", "ManipulabilityTask", "PostureTask"]


class PostureTask(Task):
    """Drive the joints to a reference configuration.

    ``e = q* ⊖ q`` on the robot's joints (``pinocchio.difference(q, q*)``, rad
    or m: the velocity that reaches ``q*`` in unit time) and
    ``J = −∂e/∂q = −pinocchio.dDifference(q, q*, ARG0)``, so continuous joints
    take the short way round and a floating base is left free.

    Args:
        robot: The robot (for its model and dimensions).
        target: Reference configuration ``q*`` (nq,).
        gain: Convergence rate (1/s).
        weight: Weight inside its level.
        name: Task name.
    """

    kind = "regularization"

    def __init__(
        self,
        robot: Robot,
        target: Any,
        *,
        gain: float = 1.0,
        weight: float = 1.0,
        name: str = "posture",
    ) -> None:
        super().__init__(name=name, gain=gain, weight=weight)
        self.model = robot.model
        self._robot = robot
        self.dofs = robot.joint_velocity_indices
        self._vector_rows = _vector_space_rows(robot)
        self.set_target(target)

    def validate(self, robot: Robot) -> None:
        """The robot must have the model this task was built for (same nq, nv)."""
        if (robot.nq, robot.nv) != (self._robot.nq, self._robot.nv):
            raise InvalidTargetError(
                f"task {self.name!r} was built for {self._robot.name} (nq={self._robot.nq}), "
                f"not {robot.name} (nq={robot.nq})"
            )

    def set_target(self, target: Any) -> None:
        """Replace ``q*`` (validated first: size nq, finite, normalised unit blocks)."""
        try:
            q = self._robot.check_configuration(target, what=f"task {self.name!r}: target")
        except ValueError as exc:
            raise InvalidTargetError(str(exc)) from None
        q.setflags(write=False)
        self.target = q

    def set_target_from_state(self, state: RobotState) -> None:
        """Make the current configuration the target."""
        self.set_target(state.q)

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """``q* ⊖ q`` on the joints."""
        if self._vector_rows is not None:
            iq, _ = self._vector_rows
            return self.target - state.q if iq is None else self.target[iq] - state.q[iq]
        return pin.difference(self.model, state.q, self.target)[self.dofs]

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """``−∂(q* ⊖ q)/∂q`` rows of the joints."""
        if self._vector_rows is not None:
            return self._vector_rows[1]
        return -pin.dDifference(self.model, state.q, self.target, pin.ARG0)[self.dofs]


def _vector_space_rows(robot: Robot) -> tuple[NDArray[np.intp] | None, NDArray[np.float64]] | None:
    """``(iq, J)`` when every joint's position is one coordinate per velocity, else ``None``.

    Then ``q* ⊖ q`` on the joints is ``(q* − q)[iq]`` (``iq`` ``None``: all of
    ``q``, in order) and ``J`` the constant selection of their velocities
    (read-only): ``pinocchio.difference`` of a vector space is the plain
    difference and ``−dDifference`` its identity, to the last bit, with no
    Pinocchio call per tick. Continuous joints ((cos, sin)) keep Pinocchio's
    Lie-group difference. Confirmed once on two configurations, in case a
    joint type keeps ``nq == nv`` without being a vector space.
    """
    iq, iv, model = robot.joint_position_indices, robot.joint_velocity_indices, robot.model
    if (iq < 0).any():
        return None
    q_a = robot.q0
    q_b = q_a.copy()
    q_b[iq] += 0.25 + 0.5 * np.arange(iq.size) / max(iq.size, 1)
    if not np.array_equal(pin.difference(model, q_a, q_b)[iv], (q_b - q_a)[iq]):
        return None
    J = selection(iv, robot.nv)
    J.setflags(write=False)
    everything = iq.size == robot.nq and np.array_equal(iq, np.arange(robot.nq))
    return (None if everything else iq), J


class JointRangeTask(Task):
    """The lecture's optimal-pose task: ``q̇ = k ∇p`` with ``p`` the distance to mid-range.

    Liégeois' criterion over the n joints with finite limits,

        p(q) = −1/(2n) Σ_i ((q_i − q̄_i) / (q_max,i − q_min,i))²,

    is largest (0) in the middle of the joint range ``q̄``. A gradient task:
    ``e = ∇p`` on those joints and ``J`` the selection of their velocities, so
    the rows are ``q̇_i = gain · ∂p/∂q_i``; lower in the hierarchy this uses
    the remaining redundancy to stay away from the limits. :meth:`index` is
    ``p``; :meth:`gradient` is ``∇p`` over all nv velocities. Continuous
    joints have no range and are left out.

    Args:
        robot: The robot (its joint limits).
        gain: ``k`` in ``q̇ = k ∇p`` (1/s · rad²; the criterion is normalised).
        weight: Weight inside its level.
        name: Task name.
    """

    kind = "regularization"

    def __init__(
        self, robot: Robot, *, gain: float = 1.0, weight: float = 1.0, name: str = "joint range"
    ):
        super().__init__(name=name, gain=gain, weight=weight)
        bounded = robot.joint_position_bounded
        self._iv = robot.joint_velocity_indices[bounded]
        self._iq = robot.joint_position_indices[bounded]
        lo, hi = robot.position_lower[self._iq], robot.position_upper[self._iq]
        self._mid = 0.5 * (lo + hi)
        self._range = hi - lo
        self._nv = robot.nv

    def index(self, state: RobotState) -> float:
        """``p(q)`` (dimensionless, ≤ 0)."""
        u = (state.q[self._iq] - self._mid) / self._range
        return float(-0.5 * np.mean(u**2)) if u.size else 0.0

    def gradient(self, state: RobotState) -> NDArray[np.float64]:
        """``∇p`` (nv,): ``−(q_i − q̄_i) / (n (q_max,i − q_min,i)²)`` on bounded joints."""
        g = np.zeros(self._nv)
        if self._iq.size:
            g[self._iv] = -(state.q[self._iq] - self._mid) / (self._iq.size * self._range**2)
        return g

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """``∇p`` on the bounded joints."""
        return self.gradient(state)[self._iv]

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """Selection rows of the bounded joints' velocities."""
        return selection(self._iv, self._nv)


class ManipulabilityTask(Task):
    """Climb the gradient of Yoshikawa's manipulability of a frame: ``q̇ = k ∇w``.

    ``w(q) = sqrt(det(J Jᵀ))`` with ``J`` the selected rows of the frame's
    Jacobian in ``LOCAL_WORLD_ALIGNED`` (``axes`` indexes ``[vx, vy, vz, ωx,
    ωy, ωz]``; e.g. ``(0, 1)`` for a planar arm's x-y position, where the
    full ``J Jᵀ`` is singular). ``∇w`` is taken by central differences of
    ``w`` along each joint's tangent direction, on a private copy of the
    robot's kinematics (2 Pinocchio passes per joint; Pinocchio has no closed
    form for it). A gradient task: ``e = ∇w`` on the joints and ``J`` the
    selection of their velocities; :meth:`index` is ``w``.

    Args:
        robot: The robot.
        frame: Frame whose manipulability is increased.
        axes: Rows of the Jacobian used (default: all six).
        gain: ``k`` (1/s per unit of ``w``).
        weight: Weight inside its level.
        name: Task name.
    """

    kind = "regularization"

    #: Step of the central differences (rad or m).
    STEP = 1e-6

    def __init__(
        self,
        robot: Robot,
        frame: str,
        *,
        axes: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
        gain: float = 1.0,
        weight: float = 1.0,
        name: str | None = None,
    ):
        super().__init__(name=name or f"{frame} manipulability", gain=gain, weight=weight)
        robot.frame_id(frame)  # validates the name (lists close matches)
        if not axes or any(a not in range(6) for a in axes) or len(set(axes)) != len(axes):
            raise InvalidOptionError(
                f"task {self.name!r}: axes must be distinct indices in 0..5, got {axes!r}"
            )
        self.frame = frame
        self.axes = tuple(axes)
        self._scratch = robot.clone()  # its own Pinocchio data: the tick's state stays valid
        self.dofs = robot.joint_velocity_indices

    def validate(self, robot: Robot) -> None:
        """The frame must exist."""
        robot.frame_id(self.frame)

    def _w(self, state: RobotState) -> float:
        J = state.jacobian(self.frame, pin.LOCAL_WORLD_ALIGNED)[list(self.axes)]
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def index(self, state: RobotState) -> float:
        """``w = sqrt(det(J Jᵀ))``."""
        return self._w(state)

    def gradient(self, state: RobotState) -> NDArray[np.float64]:
        """``∇w`` (nv,), by central differences on the joints."""
        robot, q, h = self._scratch, state.q, self.STEP
        g = np.zeros(state.model.nv)
        for k in self.dofs:
            dv = np.zeros(state.model.nv)
            dv[k] = h
            w_plus = self._w(robot.state(robot.integrate(q, dv)))
            w_minus = self._w(robot.state(robot.integrate(q, -dv)))
            g[k] = (w_plus - w_minus) / (2 * h)
        return g

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """``∇w`` on the joints."""
        return self.gradient(state)[self.dofs]

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """Selection rows of the joints' velocities."""
        return selection(self.dofs, state.model.nv)
