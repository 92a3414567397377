"""Joint position, velocity and acceleration limits as inequality rows on q̇."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp._checks import as_vector, non_negative, positive
from hqp.errors import InvalidOptionError
from hqp.robots import Robot, RobotState
from hqp.robots.distances import distance_kernel_in_use

from .base import Constraint, Limit, Tick, selection

__all__ = ["JointLimit"]


class JointLimit(Limit):
    """Keep the joints inside their limits over the next control period ``dt``.

    For each joint velocity ``i`` (revolute, prismatic or continuous; a
    floating base is free), rows on ``q̇_i``::

        max(−v_max,  rate · (q_min − q),  q̇_prev − a_max dt)
          ≤ q̇_i ≤
        min( v_max,  rate · (q_max − q),  q̇_prev + a_max dt)

    The position terms exist for joints with finite limits (not for
    continuous joints). With ``rate = 1/dt`` (the default ``gain=None``) the
    position bound is the exact one for the step, ``q_min ≤ q + q̇ dt ≤
    q_max``; a smaller ``gain`` approaches the limit more gently. The
    acceleration rows read the previous joint velocity from the
    :class:`~hqp.tasks.Tick` (zero at the first tick). With acceleration
    limits the position bound also keeps the joint able to stop before its
    limit, ``q̇ dt + q̇²/(2 a_max) ≤ q_max − q``, so approaching a limit never
    asks for more than ``a_max`` (every tick then keeps the acceleration
    limits, through a priority switch too); a ``gain`` below ``1/dt`` only
    softens the approach, its bound giving way to ``q̇_prev ∓ a_max dt``
    where it would ask to brake harder. When ``q`` is already
    outside its range the position bound asks to come back: where position
    and velocity/acceleration bounds conflict, the position bound wins, so
    the rows stay consistent (``lower ≤ upper``).

    Args:
        robot: The robot (limits from its model).
        velocity: Include the velocity limits.
        acceleration: Acceleration limit(s) (rad/s² or m/s²), a scalar or one
            per joint velocity; ``None`` for none.
        gain: Rate of approach to the position limits (1/s); ``None`` for ``1/dt``.
        margin: Guard band inside each position limit (rad or m): a QP solution
            meets its bounds to ~1e-12, and the limits must hold exactly.
        name: Name in the stack.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        velocity: bool = True,
        acceleration: ArrayLike | None = None,
        gain: float | None = None,
        margin: float = 1e-6,
        name: str = "joint limits",
    ) -> None:
        super().__init__(name=name)
        self.gain = None if gain is None else positive(gain, f"limit {name!r}: gain")
        margin = non_negative(margin, f"limit {name!r}: margin")
        #: Whether the velocity limits are rows (as given).
        self.velocity = bool(velocity)
        #: Guard band inside each position limit (rad or m, as given).
        self.margin = margin
        self._robot_name, self._nq, self._nv = robot.name, robot.nq, robot.nv
        self._iv = robot.joint_velocity_indices
        bounded = robot.joint_position_bounded
        self._bounded = bounded
        # Every joint bounded (an arm): the position rows need no -inf/+inf fill.
        self._all_bounded = bool(bounded.all())
        self._iq = robot.joint_position_indices[bounded]
        # Every coordinate of q bounded, in order (an arm): q itself, not a gathered copy.
        self._iq_all = bool(np.array_equal(self._iq, np.arange(self._nq)))
        self._lo = robot.position_lower[self._iq] + margin
        self._hi = robot.position_upper[self._iq] - margin
        self._vmax = robot.velocity_limit[self._iv] if velocity else np.full(self._iv.size, np.inf)
        self._neg_vmax = -self._vmax
        if acceleration is None:
            self.acceleration = None
        else:
            a = as_vector(
                acceleration,
                f"limit {name!r}: acceleration (rad/s²)",
                error=InvalidOptionError,
                size=self._iv.size,
            )
            if not np.all(a > 0):
                raise InvalidOptionError(
                    f"limit {name!r}: acceleration limits must be > 0, got {acceleration!r}"
                )
            self.acceleration = a
        self._S = selection(self._iv, self._nv)
        self._S.setflags(write=False)
        # One entry a row for the robots kernel's joint_bounds: the row's index
        # in q (-1: no position limits) and its (margined) position limits.
        rows = self._iv.size
        self._rows_iq = np.full(rows, -1, dtype=np.int64)
        self._rows_iq[bounded] = self._iq
        self._rows_lo = np.full(rows, -np.inf)
        self._rows_lo[bounded] = self._lo
        self._rows_hi = np.full(rows, np.inf)
        self._rows_hi[bounded] = self._hi
        # (q, violation) of the last compiled bounds: violation() of that q reads it.
        self._last_violation: tuple[np.ndarray, float] | None = None

    def validate(self, robot: Robot) -> None:
        """The robot must have the model this limit was built for (same nq, nv)."""
        if (robot.nq, robot.nv) != (self._nq, self._nv):
            raise InvalidOptionError(
                f"limit {self.name!r} was built for {self._robot_name} (nv={self._nv}), "
                f"not {robot.name} (nv={robot.nv})"
            )

    @property
    def velocity_indices(self) -> NDArray[np.intp]:
        """Indices in ``v`` of the joint velocities bounded, in row order."""
        return self._iv

    def bounds(
        self, state: RobotState, *, dt: float, previous_velocity: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lower, upper)`` on the joint velocities (rad/s or m/s), in row order.

        Args:
            state: The tick's kinematics.
            dt: Control period (s).
            previous_velocity: The velocity (nv,) of the previous period (zero if ``None``).
        """
        dt = positive(dt, "dt")
        return self._bounds(state.q, dt, previous_velocity)

    def _bounds(
        self, q_full: NDArray[np.float64], dt: float, previous_velocity: ArrayLike | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`bounds` at ``q_full`` for a checked ``dt`` (a tick's)."""
        rate = 1.0 / dt if self.gain is None else self.gain
        if self.acceleration is None:
            kernel = distance_kernel_in_use()
            if kernel is not None:  # the same arithmetic, and the violation, in one call
                lower, upper = np.empty(self._iv.size), np.empty(self._iv.size)
                violation = kernel.joint_bounds(  # type: ignore[attr-defined]
                    q_full, self._rows_iq, self._rows_lo, self._rows_hi, self._vmax, rate,
                    lower, upper,
                )  # fmt: skip
                self._last_violation = (q_full, violation)
                return lower, upper
        q = q_full if self._iq_all else q_full[self._iq]
        if self._all_bounded:
            lo_pos = rate * (self._lo - q)
            hi_pos = rate * (self._hi - q)
        else:
            lo_pos = np.full(self._iv.size, -np.inf)
            hi_pos = np.full(self._iv.size, np.inf)
            lo_pos[self._bounded] = rate * (self._lo - q)
            hi_pos[self._bounded] = rate * (self._hi - q)
        if self.acceleration is not None:
            v_prev = (
                np.zeros(self._iv.size)
                if previous_velocity is None
                else np.asarray(previous_velocity, dtype=float)[self._iv]
            )
            if self.gain is not None:
                # A gentler approach than 1/dt must not ask to brake harder than
                # a_max: inside the range, the gain's bound gives way to the
                # acceleration rows, q̇_prev ∓ a_max dt (the stopping bound below
                # still keeps the limit; outside it, the position bound wins).
                hi_soft, lo_soft = v_prev - self.acceleration * dt, v_prev + self.acceleration * dt
                if not self._all_bounded:
                    hi_soft, lo_soft = hi_soft[self._bounded], lo_soft[self._bounded]
                hi_gain, lo_gain = rate * (self._hi - q), rate * (self._lo - q)
                hi_gain = np.where(hi_gain >= 0.0, np.maximum(hi_gain, hi_soft), hi_gain)
                lo_gain = np.where(lo_gain <= 0.0, np.minimum(lo_gain, lo_soft), lo_gain)
                if self._all_bounded:
                    hi_pos, lo_pos = hi_gain, lo_gain
                else:
                    hi_pos[self._bounded], lo_pos[self._bounded] = hi_gain, lo_gain
            # A joint must still be able to stop before its limit braking at a_max:
            # v dt + v²/(2 a) ≤ q_max − q  ⇔  v ≤ a (√(dt² + 2 (q_max − q)/a) − dt).
            room_hi = np.maximum(self._hi - q, 0.0)
            room_lo = np.maximum(q - self._lo, 0.0)
            if self._all_bounded:  # every row: no masked reads and writes
                a = self.acceleration
                hi_pos = np.minimum(hi_pos, a * (np.sqrt(dt * dt + 2.0 * room_hi / a) - dt))
                lo_pos = np.maximum(lo_pos, -a * (np.sqrt(dt * dt + 2.0 * room_lo / a) - dt))
            else:
                a = self.acceleration[self._bounded]
                hi_pos[self._bounded] = np.minimum(
                    hi_pos[self._bounded], a * (np.sqrt(dt * dt + 2.0 * room_hi / a) - dt)
                )
                lo_pos[self._bounded] = np.maximum(
                    lo_pos[self._bounded], -a * (np.sqrt(dt * dt + 2.0 * room_lo / a) - dt)
                )
        others_lo, others_hi = self._neg_vmax, self._vmax
        if self.acceleration is not None:
            v = v_prev
            others_lo = np.maximum(others_lo, v - self.acceleration * dt)
            others_hi = np.minimum(others_hi, v + self.acceleration * dt)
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

    def constraint(self, tick: Tick) -> Constraint:
        """Rows ``lower ≤ q̇_i ≤ upper`` (see the class docstring)."""
        lower, upper = self._bounds(tick.state.q, tick.dt, tick.previous_velocity)
        return Constraint(self._S, lower, upper)

    def violation(self, state: RobotState) -> float:
        """Largest distance of a joint outside its range (rad or m; 0 when all are inside)."""
        last = self._last_violation
        q = state.q
        if last is not None and last[0] is q:  # the bounds of this q (read-only) found it
            return last[1]
        q = q if self._iq_all else q[self._iq]
        if not q.size:
            return 0.0
        # lo < hi: a joint is outside on one side at most. A few joints: the
        # largest gap in Python floats costs less than numpy's reductions.
        return max(0.0, max((self._lo - q).tolist()), max((q - self._hi).tolist()))
