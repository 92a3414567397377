"""The velocity of a dragged obstacle, for the collision limits that account for moving obstacles.

A browser sends a gizmo's pose at its own rate (about 60 Hz while the mouse
moves, nothing when it stops), so the position the control loop sees is a
staircase. :class:`VelocityEstimator` differentiates it once per tick and
low-passes the result (first order, time constant ``tau``): a drag at
constant speed reads that speed within a few ``tau``, a drag that stops
decays to zero at the same rate and is cut to exactly zero below
``floor``, so a still obstacle is reported still.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["VelocityEstimator"]


class VelocityEstimator:
    """Filtered finite difference of a position sampled once per tick.

    Args:
        tau: Time constant of the low-pass filter (s).
        floor: Speeds below this (m/s) are reported as zero.
        max_speed: Speeds above this (m/s) are clipped: a jump (a reset, an
            obstacle dropped somewhere else) is not a velocity.
    """

    def __init__(self, *, tau: float = 0.08, floor: float = 1e-3, max_speed: float = 3.0) -> None:
        self.tau = float(tau)
        self.floor = float(floor)
        self.max_speed = float(max_speed)
        self._last: NDArray[np.float64] | None = None
        self._velocity = np.zeros(3)

    @property
    def velocity(self) -> NDArray[np.float64]:
        """The current estimate (3,), m/s (a copy)."""
        return self._velocity.copy()

    def reset(self, position: ArrayLike | None = None) -> None:
        """Forget the motion (the obstacle was put somewhere: no velocity)."""
        self._last = None if position is None else np.array(position, dtype=float)
        self._velocity = np.zeros(3)

    def update(self, position: ArrayLike, dt: float) -> NDArray[np.float64]:
        """Feed the position at this tick, ``dt`` (s) after the previous one; the estimate."""
        p = np.array(position, dtype=float)
        if self._last is None or dt <= 0.0:
            self._last = p
            return self.velocity
        raw = (p - self._last) / dt
        self._last = p
        speed = float(np.linalg.norm(raw))
        if speed > self.max_speed:
            raw *= self.max_speed / speed
        a = 1.0 - math.exp(-dt / self.tau)
        self._velocity = self._velocity + a * (raw - self._velocity)
        if float(np.linalg.norm(self._velocity)) < self.floor:
            self._velocity = np.zeros(3)
        return self.velocity
