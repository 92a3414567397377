"""Balance as a limit: keep the CoM's ground projection inside the support polygon."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp._checks import non_negative, positive
from hqp.errors import InvalidTargetError
from hqp.robots import RobotState

from .base import Constraint, Limit, Tick

__all__ = ["SupportPolygonLimit"]


class SupportPolygonLimit(Limit):
    """Keep the CoM ground projection inside a convex polygon (inequality rows).

    For each edge ``i`` of the polygon (counter-clockwise vertices, world x-y),
    with outward unit normal ``n_i`` and offset ``d_i`` (``n_iᵀ p = d_i`` on the
    edge), the margin constraint is ``n_iᵀ c_xy ≤ d_i − margin``. As rows on
    the joint velocity it becomes the damper

        n_iᵀ J_c,xy q̇ ≤ gain · (d_i − margin − n_iᵀ c_xy)

    so the CoM may approach an edge no faster than exponentially.
    :meth:`slack` is ``d_i − margin − n_iᵀ c_xy`` per edge (m, ≥ 0 inside).

    The polygon is held fixed (the feet are expected to stay put, held by
    higher-priority tasks); use :meth:`from_state` to take it from the
    robot's contact points and :meth:`set_polygon` to change it.

    Args:
        vertices: (k, 2) convex polygon, counter-clockwise, metres, k ≥ 3.
        margin: Distance kept from each edge (m, ≥ 0).
        gain: Damper rate (1/s); at most ``1/dt`` to stay inside in one step.
        name: Name in the stack.
    """

    def __init__(
        self,
        vertices: ArrayLike,
        *,
        margin: float = 0.02,
        gain: float = 10.0,
        name: str = "support",
    ) -> None:
        super().__init__(name=name)
        self.gain = positive(gain, f"limit {name!r}: gain")
        self.margin = non_negative(margin, f"limit {name!r}: margin (m)")
        self.set_polygon(vertices)

    @classmethod
    def from_state(
        cls, state: RobotState, *, margin: float = 0.02, gain: float = 10.0, name: str = "support"
    ) -> SupportPolygonLimit:
        """The support polygon of the robot's contact points at this state.

        Raises:
            InvalidTargetError: The robot has fewer than 3 contact points
                (name its feet: ``from_urdf(..., contact_frames=[...])``).
        """
        points = state.contact_positions()
        if len(points) < 3:
            raise InvalidTargetError(
                f"limit {name!r}: {state.robot.name} has {len(points)} contact points, a "
                "support polygon needs 3 or more; name its feet with "
                "hqp.robots.from_urdf(..., contact_frames=[...]) or give the vertices"
            )
        return cls(state.support_polygon(), margin=margin, gain=gain, name=name)

    def set_polygon(self, vertices: Any) -> None:
        """Replace the polygon (validated first: convex, counter-clockwise, k ≥ 3)."""
        V = np.asarray(vertices, dtype=float)
        if V.ndim != 2 or V.shape[1] != 2 or V.shape[0] < 3 or not np.all(np.isfinite(V)):
            raise InvalidTargetError(
                f"limit {self.name!r}: polygon must be (k, 2) finite vertices with k ≥ 3, "
                f"got shape {V.shape}"
            )
        edges = np.roll(V, -1, axis=0) - V
        cross = (
            edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
            - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        )
        if np.any(cross <= 0):
            raise InvalidTargetError(
                f"limit {self.name!r}: polygon must be convex with counter-clockwise vertices"
            )
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self.vertices = V.copy()
        self.normals = normals
        self.offsets = np.einsum("ij,ij->i", normals, V)

    def slack(self, state: RobotState) -> NDArray[np.float64]:
        """``d_i − margin − n_iᵀ c_xy`` per edge (m); all ≥ 0 means inside with margin.

        Computed once per state and margin (:meth:`hqp.robots.RobotState.memo`: the
        tick's rows and its report share it), read-only.
        """
        return state.memo(("support slack", id(self), self.margin), lambda: self._slack(state))

    def _slack(self, state: RobotState) -> NDArray[np.float64]:
        s = (self.offsets - self.margin) - self.normals @ state.com[:2]
        s.setflags(write=False)
        return s

    def constraint(self, tick: Tick) -> Constraint:
        """``n_iᵀ J_c,xy q̇ ≤ gain · slack_i``: the CoM never crosses an edge."""
        C = self.normals @ tick.state.com_jacobian[:2]
        upper = self.gain * self.slack(tick.state)
        return Constraint(C, np.full(upper.size, -np.inf), upper)

    def violation(self, state: RobotState) -> float:
        """How far outside the polygon (with margin) the CoM is, 0 when inside (m)."""
        return max(0.0, -float(self.slack(state).min()))
