"""Joint-space tasks: posture, the lecture's optimal pose (mid joint range), manipulability."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from hqp.errors import InvalidOptionError
from hqp.robots import Robot, RobotState

from ._base import InvalidTargetError, Task, TaskRows


def actuated_dofs(robot: Robot) -> np.ndarray:
    """Velocity indices of the one-dof joints (everything but a floating base)."""
    idx = [
        j.idx_v
        for j in robot.model.joints[1:]
        if j.nv == 1 and j.nq == 1  # revolute/prismatic; free-flyer and others excluded
    ]
    return np.array(idx, dtype=int)


def _config_indices(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(idx_q, idx_v) of the one-dof joints."""
    js = [j for j in robot.model.joints[1:] if j.nv == 1 and j.nq == 1]
    return np.array([j.idx_q for j in js], dtype=int), np.array([j.idx_v for j in js], dtype=int)


class PostureTask(Task):
    """Drive the joints to a reference configuration.

    ``e = (q ⊖ q*)`` on the actuated joints (``pinocchio.difference(q*, q)``,
    rad or m) and ``J = ∂(q ⊖ q*)/∂q`` (``pinocchio.dDifference``), so the
    floating base, if any, is left free.

    Args:
        robot: The robot (for its model and dimensions).
        target: Reference configuration ``q*`` (nq,).
        gain: Convergence rate (1/s).
        name: Task name.
    """

    kind = "regularization"

    def __init__(self, robot: Robot, target: Any, *, gain: float = 1.0, name: str = "posture"):
        super().__init__(name=name, gain=gain)
        self.model = robot.model
        self._robot = robot
        self.dofs = actuated_dofs(robot)
        self.set_target(target)

    def set_target(self, target: Any) -> None:
        """Replace ``q*`` (validated first: size nq, finite, normalised quaternions)."""
        try:
            q = self._robot.check_configuration(target, what=f"task {self.name!r}: target")
        except ValueError as exc:
            raise InvalidTargetError(str(exc)) from None
        q.setflags(write=False)
        self.target = q

    def error(self, state: RobotState) -> np.ndarray:
        """``q ⊖ q*`` on the actuated joints."""
        return pin.difference(self.model, self.target, state.q)[self.dofs]

    def jacobian(self, state: RobotState) -> np.ndarray:
        """``∂(q ⊖ q*)/∂q`` rows of the actuated joints."""
        return pin.dDifference(self.model, self.target, state.q, pin.ARG1)[self.dofs]


class JointRangeTask(Task):
    """The lecture's optimal-pose task: ``q̇ = k ∇p`` with ``p`` the distance to mid-range.

    Liégeois' criterion over the n limited joints,

        p(q) = −1/(2n) Σ_i ((q_i − q̄_i) / (q_max,i − q_min,i))²,

    is largest (0) in the middle of the joint range ``q̄``. The task's rows ask
    the actuated joints to follow ``q̇ = gain · ∇p``; lower in the hierarchy,
    this uses the remaining redundancy to stay away from the limits.

    :meth:`error` is ``∇p`` itself (what the task drives to zero) and
    :meth:`index` is ``p``; :meth:`gradient` is ``∇p`` over all nv velocities.

    Args:
        robot: The robot (its joint limits).
        gain: ``k`` in ``q̇ = k ∇p`` (1/s · rad²; the criterion is normalised).
        name: Task name.
    """

    kind = "regularization"

    def __init__(self, robot: Robot, *, gain: float = 1.0, name: str = "joint range"):
        super().__init__(name=name, gain=gain)
        iq, iv = _config_indices(robot)
        lo, hi = robot.position_lower[iq], robot.position_upper[iq]
        bounded = np.isfinite(lo) & np.isfinite(hi)
        self._iq, self._iv = iq[bounded], iv[bounded]
        self._mid = 0.5 * (lo[bounded] + hi[bounded])
        self._range = hi[bounded] - lo[bounded]
        self._nv = robot.nv

    def index(self, state: RobotState) -> float:
        """``p(q)`` (dimensionless, ≤ 0)."""
        u = (state.q[self._iq] - self._mid) / self._range
        return float(-0.5 * np.mean(u**2)) if u.size else 0.0

    def gradient(self, state: RobotState) -> np.ndarray:
        """``∇p`` (nv,): ``−(q_i − q̄_i) / (n (q_max,i − q_min,i)²)`` on limited joints."""
        g = np.zeros(self._nv)
        if self._iq.size:
            g[self._iv] = -(state.q[self._iq] - self._mid) / (self._iq.size * self._range**2)
        return g

    def error(self, state: RobotState) -> np.ndarray:
        """``∇p`` on the limited joints."""
        return self.gradient(state)[self._iv]

    def jacobian(self, state: RobotState) -> np.ndarray:
        """``∂∇p/∂q``: the (diagonal) Hessian of ``p`` on the limited joints."""
        J = np.zeros((self._iv.size, self._nv))
        J[np.arange(self._iv.size), self._iv] = -1.0 / (self._iq.size * self._range**2)
        return J

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """``q̇_i = gain · ∂p/∂q_i`` for each limited joint."""
        A = np.zeros((self._iv.size, self._nv))
        A[np.arange(self._iv.size), self._iv] = 1.0
        return TaskRows(A=A, b=self.gain * self.gradient(state)[self._iv])


class ManipulabilityTask(Task):
    """Climb the gradient of Yoshikawa's manipulability of a frame: ``q̇ = k ∇w``.

    ``w(q) = sqrt(det(J Jᵀ))`` with ``J`` the selected rows of the frame's
    Jacobian in ``LOCAL_WORLD_ALIGNED`` (``axes`` indexes ``[vx, vy, vz, ωx,
    ωy, ωz]``; e.g. ``(0, 1)`` for a planar arm's x-y position, where the
    full ``J Jᵀ`` is singular). ``∇w`` is taken by central differences of
    ``w`` along each tangent direction, on a private copy of the robot's
    kinematics (2·nv Pinocchio passes; Pinocchio has no closed form for it).
    The task's rows are ``q̇ = gain · ∇w`` on the actuated joints;
    :meth:`error` is ``∇w`` and :meth:`index` is ``w``.

    Args:
        robot: The robot.
        frame: Frame whose manipulability is increased.
        axes: Rows of the Jacobian used (default: all six).
        gain: ``k`` (1/s per unit of ``w``).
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
        name: str | None = None,
    ):
        super().__init__(name=name or f"{frame} manipulability", gain=gain)
        robot.frame_id(frame)  # validates the name (lists close matches)
        if not axes or any(a not in range(6) for a in axes) or len(set(axes)) != len(axes):
            raise InvalidOptionError(
                f"task {self.name!r}: axes must be distinct indices in 0..5, got {axes!r}"
            )
        self.frame = frame
        self.axes = tuple(axes)
        self._scratch = robot.clone()  # its own Pinocchio data: the tick's state stays valid
        self.dofs = actuated_dofs(robot)

    def _w(self, state: RobotState) -> float:
        J = state.jacobian(self.frame, pin.LOCAL_WORLD_ALIGNED)[list(self.axes)]
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def index(self, state: RobotState) -> float:
        """``w = sqrt(det(J Jᵀ))``."""
        return self._w(state)

    def gradient(self, state: RobotState) -> np.ndarray:
        """``∇w`` (nv,), by central differences on the actuated joints."""
        robot, q, h = self._scratch, state.q, self.STEP
        g = np.zeros(state.model.nv)
        for k in self.dofs:
            dv = np.zeros(state.model.nv)
            dv[k] = h
            w_plus = self._w(robot.state(robot.integrate(q, dv)))
            w_minus = self._w(robot.state(robot.integrate(q, -dv)))
            g[k] = (w_plus - w_minus) / (2 * h)
        return g

    def error(self, state: RobotState) -> np.ndarray:
        """``∇w`` on the actuated joints."""
        return self.gradient(state)[self.dofs]

    def jacobian(self, state: RobotState) -> np.ndarray:
        """Not provided: a gradient task has no error Jacobian to speak of.

        Raises:
            NotImplementedError: Always; use :meth:`index` and :meth:`gradient`.
        """
        raise NotImplementedError(
            "ManipulabilityTask is a gradient task: its rows are q̇ = gain · ∇w; "
            "use index() and gradient()"
        )

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """``q̇ = gain · ∇w`` on the actuated joints."""
        A = np.zeros((self.dofs.size, state.model.nv))
        A[np.arange(self.dofs.size), self.dofs] = 1.0
        return TaskRows(A=A, b=self.gain * self.gradient(state)[self.dofs])
