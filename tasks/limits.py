"""Joint position, velocity and acceleration limits as inequality rows on q̇."""

from __future__ import annotations

from typing import Any

import numpy as np

from hqp.errors import InvalidOptionError
from hqp.robots import Robot, RobotState

from ._base import Task, TaskRows, check_dt
from .posture import _config_indices


class JointLimitsTask(Task):
    """Keep the joints inside their limits over the next control period ``dt``.

    For each one-dof joint ``i`` (the floating base is free), rows on its velocity::

        max(−v_max,  (q_min − q)/dt · gain·dt,  q̇_prev − a_max dt)
          ≤ q̇_i ≤
        min( v_max,  (q_max − q)/dt · gain·dt,  q̇_prev + a_max dt)

    With ``gain = 1/dt`` (the default ``gain=None``) the position bound is the
    exact one for the step, ``q_min ≤ q + q̇ dt ≤ q_max``; a smaller gain
    approaches the limit more gently. The acceleration rows need the previous
    joint velocity (:meth:`set_previous_velocity`; the controller does it).
    When ``q`` is already outside its range the position bound asks to come
    back: where position and velocity/acceleration bounds conflict, the
    position bound wins, so the rows stay consistent (``lower ≤ upper``).

    ``error`` is the joints' positions (the bounded quantity) and ``jacobian``
    the selection rows of their velocities; ``error_norm`` is how far the
    worst joint is outside its range (0 inside).

    Args:
        robot: The robot (limits from its model).
        velocity: Include the velocity limits.
        acceleration: Acceleration limit(s) (rad/s²), scalar or one per joint;
            ``None`` for none.
        gain: Rate of approach to the position limits (1/s); ``None`` for ``1/dt``.
        margin: Guard band inside each position limit (rad or m): a QP solution
            meets its bounds to ~1e-12, and the limits must hold exactly.
        name: Task name.
    """

    kind = "constraint"

    def __init__(
        self,
        robot: Robot,
        *,
        velocity: bool = True,
        acceleration: Any = None,
        gain: float | None = None,
        margin: float = 1e-6,
        name: str = "joint limits",
    ) -> None:
        super().__init__(name=name, gain=1.0 if gain is None else gain)
        self._exact_step = gain is None
        iq, iv = _config_indices(robot)
        self._iq, self._iv = iq, iv
        if not (np.isfinite(margin) and margin >= 0):
            raise InvalidOptionError(f"task {name!r}: margin must be ≥ 0, got {margin!r}")
        self._lo = robot.position_lower[iq] + margin
        self._hi = robot.position_upper[iq] - margin
        self._vmax = robot.velocity_limit[iv] if velocity else np.full(iv.size, np.inf)
        self._nv = robot.nv
        if acceleration is None:
            self._amax = None
        else:
            a = np.broadcast_to(np.asarray(acceleration, dtype=float), (iv.size,)).copy()
            if not np.all(a > 0):
                raise InvalidOptionError(
                    f"task {name!r}: acceleration limits must be positive, got {acceleration!r}"
                )
            self._amax = a
        self._v_prev = np.zeros(robot.nv)

    def set_previous_velocity(self, v: np.ndarray) -> None:
        """The joint velocity applied in the last period (nv,), for the acceleration rows."""
        self._v_prev = np.array(v, dtype=float)

    def error(self, state: RobotState) -> np.ndarray:
        """Positions of the one-dof joints (rad or m): the quantity the rows bound."""
        return state.q[self._iq].copy()

    def jacobian(self, state: RobotState) -> np.ndarray:
        """Selection rows of the one-dof joints' velocities."""
        J = np.zeros((self._iv.size, self._nv))
        J[np.arange(self._iv.size), self._iv] = 1.0
        return J

    def bounds(self, state: RobotState, *, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` on the one-dof joints' velocities (rad/s or m/s)."""
        dt = check_dt(dt)
        rate = 1.0 / dt if self._exact_step else self.gain
        q = state.q[self._iq]
        lo_pos = rate * (self._lo - q)  # ±inf for an unbounded joint
        hi_pos = rate * (self._hi - q)
        others_lo, others_hi = -self._vmax, self._vmax
        if self._amax is not None:
            v = self._v_prev[self._iv]
            others_lo = np.maximum(others_lo, v - self._amax * dt)
            others_hi = np.minimum(others_hi, v + self._amax * dt)
            # Moving faster than v_max + a_max dt: the velocity limit wins over
            # the acceleration limit (brake to the nearest allowed velocity).
            braking = others_lo > others_hi
            if braking.any():
                nearest = np.clip(v, -self._vmax, self._vmax)
                others_lo = np.where(braking, nearest, others_lo)
                others_hi = np.where(braking, nearest, others_hi)
        lower = np.maximum(lo_pos, others_lo)
        upper = np.minimum(hi_pos, others_hi)
        # Where the position bound conflicts with the velocity/acceleration ones
        # (outside the range, or braking harder than allowed), positions win:
        # take the point of the position interval nearest the others.
        conflict = lower > upper
        if conflict.any():
            value = np.where(hi_pos < others_lo, hi_pos, lo_pos)
            lower = np.where(conflict, value, lower)
            upper = np.where(conflict, value, upper)
        return lower, upper

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """Inequality rows ``lower ≤ q̇_i ≤ upper`` (see the class docstring)."""
        lower, upper = self.bounds(state, dt=dt)
        return TaskRows(C=self.jacobian(state), lower=lower, upper=upper)

    def error_norm(self, state: RobotState) -> float:
        """Largest distance of a joint outside its range (0 when all are inside)."""
        q = state.q[self._iq]
        outside = np.maximum(self._lo - q, 0.0) + np.maximum(q - self._hi, 0.0)
        return float(outside.max()) if outside.size else 0.0
