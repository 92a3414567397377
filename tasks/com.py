"""Balance tasks: the centre of mass (the lecture's stability task) and the support polygon."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from hqp.errors import InvalidOptionError
from hqp.robots import RobotState

from ._base import InvalidTargetError, Task, TaskRows, check_target_vector


class ComTask(Task):
    """Drive the centre of mass ``c`` to a target (world frame).

    ``e = c − c*`` (m) and ``J = J_c`` (Pinocchio's CoM Jacobian), over the
    selected axes: ``axes="xy"`` drives only the ground projection, the
    usual stability objective; ``"xyz"`` drives the full position.

    Args:
        target: ``c*`` (3,) in metres, world frame (only the selected axes matter).
        axes: ``"xyz"`` or ``"xy"``.
        gain: Convergence rate (1/s).
        name: Task name.
    """

    def __init__(
        self,
        target: Any,
        *,
        axes: Literal["xyz", "xy"] = "xyz",
        gain: float = 1.0,
        name: str = "com",
    ) -> None:
        super().__init__(name=name, gain=gain)
        if axes not in ("xyz", "xy"):
            raise InvalidOptionError(f"task {name!r}: axes must be 'xyz' or 'xy', got {axes!r}")
        self.axes = axes
        self._rows = slice(0, 3) if axes == "xyz" else slice(0, 2)
        self.target = check_target_vector(target, 3, f"task {name!r}: target")

    def set_target(self, target: Any) -> None:
        """Replace ``c*`` (validated first)."""
        self.target = check_target_vector(target, 3, f"task {self.name!r}: target")

    def error(self, state: RobotState) -> np.ndarray:
        """``c − c*`` over the selected axes (m)."""
        return (state.com - self.target)[self._rows]

    def jacobian(self, state: RobotState) -> np.ndarray:
        """CoM Jacobian rows (world frame)."""
        return state.com_jacobian[self._rows]


class SupportPolygonTask(Task):
    """Keep the CoM ground projection inside a convex polygon (inequality rows).

    For each edge ``i`` of the polygon (counter-clockwise vertices, world x-y),
    with outward unit normal ``n_i`` and offset ``d_i`` (``n_iᵀ p = d_i`` on the
    edge), the margin constraint is ``n_iᵀ c_xy ≤ d_i − margin``. As rows on
    the joint velocity it becomes the damper

        n_iᵀ J_c,xy q̇ ≤ gain · (d_i − margin − n_iᵀ c_xy)

    so the CoM may approach an edge no faster than exponentially. ``error``
    is the vector of ``n_iᵀ c_xy − (d_i − margin)`` (m, ≤ 0 when inside);
    ``jacobian`` is ``n_iᵀ J_c,xy``.

    The polygon is held fixed (the feet are expected to stay put, held by
    higher-priority tasks); use :meth:`from_state` to take it from the
    robot's contact points and :meth:`set_polygon` to change it.

    Args:
        vertices: (k, 2) convex polygon, counter-clockwise, metres, k ≥ 3.
        margin: Distance kept from each edge (m, ≥ 0).
        gain: Damper rate (1/s); at most ``1/dt`` to stay inside in one step.
        name: Task name.
    """

    kind = "constraint"

    def __init__(
        self, vertices: Any, *, margin: float = 0.02, gain: float = 10.0, name: str = "support"
    ) -> None:
        super().__init__(name=name, gain=gain)
        if not (np.isfinite(margin) and margin >= 0):
            raise InvalidOptionError(f"task {name!r}: margin must be ≥ 0, got {margin!r}")
        self.margin = float(margin)
        self.set_polygon(vertices)

    @classmethod
    def from_state(
        cls, state: RobotState, *, margin: float = 0.02, gain: float = 10.0, name: str = "support"
    ) -> SupportPolygonTask:
        """The support polygon of the robot's contact points at this state."""
        return cls(state.support_polygon(), margin=margin, gain=gain, name=name)

    def set_polygon(self, vertices: Any) -> None:
        """Replace the polygon (validated first: convex, counter-clockwise, k ≥ 3)."""
        V = np.asarray(vertices, dtype=float)
        if V.ndim != 2 or V.shape[1] != 2 or V.shape[0] < 3 or not np.all(np.isfinite(V)):
            raise InvalidTargetError(
                f"task {self.name!r}: polygon must be (k, 2) finite vertices with k ≥ 3, "
                f"got shape {V.shape}"
            )
        edges = np.roll(V, -1, axis=0) - V
        cross = (
            edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
            - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        )
        if np.any(cross <= 0):
            raise InvalidTargetError(
                f"task {self.name!r}: polygon must be convex with counter-clockwise vertices"
            )
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self.vertices = V.copy()
        self.normals = normals
        self.offsets = np.einsum("ij,ij->i", normals, V)

    def error(self, state: RobotState) -> np.ndarray:
        """``n_iᵀ c_xy − (d_i − margin)`` per edge (m); all ≤ 0 means inside with margin."""
        return self.normals @ state.com[:2] - (self.offsets - self.margin)

    def jacobian(self, state: RobotState) -> np.ndarray:
        """``n_iᵀ J_c,xy`` per edge."""
        return self.normals @ state.com_jacobian[:2]

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """``n_iᵀ J_c,xy q̇ ≤ −gain · error_i``: the CoM never crosses an edge."""
        return TaskRows(C=self.jacobian(state), upper=-self.gain * self.error(state))

    def error_norm(self, state: RobotState) -> float:
        """How far outside the polygon (with margin) the CoM is, 0 when inside (m)."""
        return float(max(0.0, np.max(self.error(state))))
