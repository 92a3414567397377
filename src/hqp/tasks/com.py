"""The lecture's stability task: the centre of mass towards a target."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from hqp.errors import InvalidOptionError
from hqp.robots import RobotState

from .base import Task, check_target_vector

__all__ = ["ComTask"]


class ComTask(Task):
    """Drive the centre of mass ``c`` to a target (world frame).

    ``e = c* − c`` (m) and ``J = J_c`` (Pinocchio's CoM Jacobian), over the
    selected axes: ``axes="xy"`` drives only the ground projection, the
    usual stability objective; ``"xyz"`` drives the full position.

    Args:
        target: ``c*`` (3,) in metres, world frame (only the selected axes matter).
        axes: ``"xyz"`` or ``"xy"``.
        gain: Convergence rate (1/s).
        weight: Weight inside its level.
        name: Task name.
    """

    def __init__(
        self,
        target: Any,
        *,
        axes: Literal["xyz", "xy"] = "xyz",
        gain: float = 1.0,
        weight: float = 1.0,
        name: str = "com",
    ) -> None:
        super().__init__(name=name, gain=gain, weight=weight)
        if axes not in ("xyz", "xy"):
            raise InvalidOptionError(f"task {name!r}: axes must be 'xyz' or 'xy', got {axes!r}")
        self.axes = axes
        self._rows = slice(0, 3) if axes == "xyz" else slice(0, 2)
        self.target = check_target_vector(target, 3, f"task {name!r}: target")

    def set_target(self, target: Any) -> None:
        """Replace ``c*`` (validated first)."""
        self.target = check_target_vector(target, 3, f"task {self.name!r}: target")

    def set_target_from_state(self, state: RobotState) -> None:
        """Make the current centre of mass the target."""
        self.set_target(state.com)

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """``c* − c`` over the selected axes (m)."""
        return (self.target - state.com)[self._rows]

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """CoM Jacobian rows (world frame)."""
        return state.com_jacobian[self._rows]
