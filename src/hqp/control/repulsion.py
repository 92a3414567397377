"""Repulsive forces from obstacles on a robot's bodies (the torque level's ``F_o``).

Each close robot body / obstacle pair (coal's closest points, see
:meth:`hqp.robots.RobotState.distances`) gets the repulsive force

    F_o = k (d_influence − d)₊ n_o      (N; k in N/m, distances in m)

at the body's closest point, along the unit normal ``n_o`` from the obstacle
to the body; ``J_o`` is the linear Jacobian of that point (world frame), so
``J_oᵀ F_o = |F_o| J_doᵀ`` with the lecture's ``J_do = n_oᵀ J_o``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hqp._checks import non_negative, positive
from hqp.errors import InvalidOptionError
from hqp.robots import DistancePair, Obstacle, Robot, RobotState
from hqp.robots.obstacles import check_obstacles

__all__ = ["ObstacleForce", "ObstacleRepulsion"]


@dataclass(frozen=True)
class ObstacleForce:
    """The repulsive force on one robot body close to one obstacle.

    Attributes:
        pair: The :class:`hqp.robots.DistancePair` (body, obstacle, signed
            distance ``d``, closest points, normal ``n_o``).
        magnitude: ``k (d_influence − d)₊`` (N).
        force: ``F_o = magnitude · n_o`` (3,), N, world frame, acting at ``pair.point``.
        jacobian: ``J_o`` (3, nv), the linear Jacobian of ``pair.point`` (world frame).
    """

    pair: DistancePair
    magnitude: float
    force: np.ndarray
    jacobian: np.ndarray


class ObstacleRepulsion:
    """Repulsive forces ``F_o = k (d_influence − d)₊ n_o`` from obstacles on the robot's bodies.

    One force per (robot collision body, obstacle) pair closer than
    ``d_influence``, at the body's closest point, along the normal from the
    obstacle to the body. The force grows linearly from 0 at ``d_influence``
    to ``k · d_influence`` at contact (and keeps growing if the body
    penetrates, ``d < 0``).

    Args:
        obstacles: :class:`hqp.robots.Obstacle` objects (poses read every tick).
        stiffness: ``k`` in N/m, ≥ 0.
        d_influence: Distance below which a pair is pushed (m), > 0.
        bodies: Robot geometry names to push (default: all).

    Raises:
        InvalidOptionError: A negative stiffness, a non-positive ``d_influence``,
            or an entry that is not an obstacle.
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        *,
        stiffness: float = 300.0,
        d_influence: float = 0.15,
        bodies: Sequence[str] | None = None,
    ) -> None:
        self.stiffness = non_negative(stiffness, "ObstacleRepulsion: stiffness (N/m)")
        self.d_influence = positive(d_influence, "ObstacleRepulsion: d_influence (m)")
        self.bodies = None if bodies is None else tuple(bodies)
        self.obstacles: tuple[Obstacle, ...] = ()
        self.set_obstacles(obstacles)

    def set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Replace the obstacles (each must be an :class:`hqp.robots.Obstacle`)."""
        self.obstacles = check_obstacles(obstacles, "ObstacleRepulsion", error=InvalidOptionError)

    def validate(self, robot: Robot) -> None:
        """The body names must be collision geometries of ``robot`` (UnknownFrameError)."""
        for body in self.bodies or ():
            robot.geometry_id(body)

    def magnitude(self, d: Any) -> np.ndarray:
        """``k (d_influence − d)₊`` (N) for distances ``d`` (m)."""
        return self.stiffness * np.clip(self.d_influence - np.asarray(d, dtype=float), 0.0, None)

    def pairs(self, state: RobotState) -> list[DistancePair]:
        """Body/obstacle pairs closer than ``d_influence``, nearest first."""
        if not self.obstacles:
            return []
        return state.distances(self.obstacles, max_distance=self.d_influence, bodies=self.bodies)

    def forces(self, state: RobotState) -> tuple[ObstacleForce, ...]:
        """One :class:`ObstacleForce` per close pair, nearest first."""
        out = []
        for pair in self.pairs(state):
            f = float(self.magnitude(pair.distance))
            F = f * np.asarray(pair.normal)
            J = state.point_jacobian(pair.body_frame, pair.point)
            F.setflags(write=False)
            J.setflags(write=False)
            out.append(ObstacleForce(pair, f, F, J))
        return tuple(out)
