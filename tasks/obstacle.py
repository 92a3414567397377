"""Collision avoidance: robot bodies against obstacles, and against each other.

Each close pair (distance below ``d_influence``) gives one row,
``J_d = n_oᵀ J_o`` (the lecture: one degree of redundancy per pair), from
the closest points and normal that coal computes (see
:meth:`hqp.robots.RobotState.distances`).

- Backend ``"hqp"``: an inequality velocity damper per pair (Faverjon &
  Tournassoud), ``J_d q̇ ≥ −ξ (d − d_s) / (d_influence − d_s)``: the
  distance may shrink no faster than in proportion to the margin left, so
  it never falls below ``d_s`` (in continuous time; at a step ``dt`` when
  ``ξ dt < d_influence − d_s``). ``d_s`` is ``d_safe`` plus a 2 mm buffer
  for the second-order drift the linear rows cannot see.
- Projector backends: the lecture's escape velocity, an equality row
  ``J_d q̇ = ẋ_do`` with ``ẋ_do = ξ (d_influence − d)/(d_influence − d_safe)``
  (m/s), zero at the edge of the influence zone and ``ξ`` at ``d_safe``;
  :meth:`terms` gives ``J_o``, ``ẋ_o``, ``J_do``, ``ẋ_do`` for
  :func:`hqp.obstacle_velocity`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hqp.errors import InvalidOptionError
from hqp.robots import DistancePair, Obstacle, RobotState
from hqp.robots.obstacles import check_obstacles

from ._base import Task, TaskRows


@dataclass(frozen=True)
class ObstacleTerms:
    """The lecture's obstacle quantities for the k close pairs of one tick.

    Attributes:
        J_o: (3k, nv) linear Jacobians of the critical points (relative to the
            other body's point for a self pair), world frame.
        xd_o: (3k,) desired escape velocities ``ẋ_do n_o`` (m/s, world frame).
        J_do: (k, nv) ``n_oᵀ J_o``.
        xd_do: (k,) desired escape speeds along the normals (m/s).
        distances: (k,) distances (m).
    """

    J_o: np.ndarray
    xd_o: np.ndarray
    J_do: np.ndarray
    xd_do: np.ndarray
    distances: np.ndarray


def _check_distances(d_safe: Any, d_influence: Any, owner: str) -> tuple[float, float]:
    try:
        ds, di = float(d_safe), float(d_influence)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{owner}: d_safe and d_influence must be numbers (m)") from None
    if not (np.isfinite(ds) and np.isfinite(di) and 0 <= ds < di):
        raise InvalidOptionError(
            f"{owner}: need 0 ≤ d_safe < d_influence (m), got d_safe={d_safe}, "
            f"d_influence={d_influence}"
        )
    return ds, di


class _CollisionTask(Task):
    """Shared rows of the obstacle and self-collision tasks."""

    kind = "constraint"

    #: The damper aims this far above ``d_safe`` (m). The rows bound the
    #: distance's first-order rate; a link sliding along an obstacle also
    #: drifts by a second-order term (~1e-5 m a tick at 100 Hz and 0.5 m/s),
    #: which this buffer absorbs so that ``d ≥ d_safe`` holds at every tick.
    BUFFER = 2e-3

    def __init__(self, *, d_safe: float, d_influence: float, gain: float, name: str) -> None:
        super().__init__(name=name, gain=gain)
        self.d_safe, self.d_influence = _check_distances(d_safe, d_influence, f"task {name!r}")
        self._cache: tuple[RobotState | None, list[DistancePair]] = (None, [])
        self.buffer = min(self.BUFFER, 0.5 * (self.d_influence - self.d_safe))

    def set_distances(self, *, d_safe: float, d_influence: float) -> None:
        """Change ``d_safe`` and ``d_influence`` (validated first)."""
        self.d_safe, self.d_influence = _check_distances(d_safe, d_influence, f"task {self.name!r}")
        self.buffer = min(self.BUFFER, 0.5 * (self.d_influence - self.d_safe))

    def pairs(self, state: RobotState) -> list[DistancePair]:
        """Close pairs (distance < ``d_influence``), sorted by (body, other) name.

        Computed once per state: the rows, the error and the reported
        distances of one tick all read the same pairs.
        """
        cached_state, cached = self._cache
        if cached_state is state:
            return cached
        found = sorted(self._query(state), key=lambda p: (p.body, p.other))
        self._cache = (state, found)
        return found

    def _query(self, state: RobotState) -> list[DistancePair]:
        raise NotImplementedError  # each concrete task asks coal for its own pairs

    def error(self, state: RobotState) -> np.ndarray:
        """Distances of the close pairs (m), in :meth:`pairs` order."""
        return np.array([p.distance for p in self.pairs(state)])

    def jacobian(self, state: RobotState) -> np.ndarray:
        """Rows ``J_d = n_oᵀ (J_a − J_b)`` of the close pairs (k, nv)."""
        return self._rows(self.pairs(state), state.model.nv)[0]

    @staticmethod
    def _rows(pairs: list[DistancePair], nv: int) -> tuple[np.ndarray, np.ndarray]:
        if not pairs:
            return np.zeros((0, nv)), np.zeros(0)
        return np.array([p.jacobian for p in pairs]), np.array([p.distance for p in pairs])

    def escape_speed(self, d: np.ndarray) -> np.ndarray:
        """``ẋ_do = ξ (d_influence − d) / (d_influence − d_safe)``, ≥ 0 (m/s)."""
        span = self.d_influence - self.d_safe
        return self.gain * np.clip((self.d_influence - d) / span, 0.0, None)

    def rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """Dampers ``J_d q̇ ≥ −ξ (d − d_s)/(d_influence − d_s)``, ``d_s = d_safe + buffer``."""
        J, d = self._rows(self.pairs(state), state.model.nv)
        d_s = self.d_safe + self.buffer
        lower = -self.gain * (d - d_s) / (self.d_influence - d_s)
        return TaskRows(C=J, lower=lower, upper=np.full(d.size, np.inf))

    def projector_rows(self, state: RobotState, *, dt: float) -> TaskRows:
        """Escape rows ``J_d q̇ = ẋ_do`` for the projector backends."""
        J, d = self._rows(self.pairs(state), state.model.nv)
        return TaskRows(A=J, b=self.escape_speed(d))

    def terms(self, state: RobotState) -> ObstacleTerms:
        """``J_o, ẋ_o, J_do, ẋ_do`` of the close pairs, for :func:`hqp.obstacle_velocity`."""
        pairs = self.pairs(state)
        nv = state.model.nv
        J_do, d = self._rows(pairs, nv)
        xd_do = self.escape_speed(d)
        if not pairs:
            return ObstacleTerms(np.zeros((0, nv)), np.zeros(0), J_do, xd_do, d)
        J_o = np.vstack([self._point_jacobian(state, p) for p in pairs])
        xd_o = np.concatenate([s * p.normal for s, p in zip(xd_do, pairs, strict=True)])
        return ObstacleTerms(J_o, xd_o, J_do, xd_do, d)

    @staticmethod
    def _point_jacobian(state: RobotState, pair: DistancePair) -> np.ndarray:
        J = state.point_jacobian(pair.body_frame, pair.point)
        if pair.other_frame is not None:
            J = J - state.point_jacobian(pair.other_frame, pair.other_point)
        return J

    def min_distance(self, state: RobotState) -> float:
        """Smallest distance of any pair this task watches (m), inf if none is close."""
        d = self.error(state)
        return float(d.min()) if d.size else float("inf")

    def error_norm(self, state: RobotState) -> float:
        """How far below ``d_safe`` the closest pair is (m), 0 when all are clear."""
        return float(max(0.0, self.d_safe - self.min_distance(state)))


class ObstacleAvoidanceTask(_CollisionTask):
    """Keep the robot's collision bodies at least ``d_safe`` from obstacles.

    Args:
        obstacles: :class:`hqp.robots.Obstacle` objects; their poses are read
            every tick, so moving an obstacle moves the constraint. The list
            can be replaced with :meth:`set_obstacles`.
        d_safe: Distance to keep (m).
        d_influence: Distance below which a pair gets a row (m).
        gain: ξ, the damper's approach speed at ``d_influence`` (m/s).
        bodies: Robot geometry names to watch (default: all).
        name: Task name.
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle],
        *,
        d_safe: float = 0.05,
        d_influence: float = 0.25,
        gain: float = 0.5,
        bodies: Sequence[str] | None = None,
        name: str = "obstacles",
    ) -> None:
        super().__init__(d_safe=d_safe, d_influence=d_influence, gain=gain, name=name)
        self.set_obstacles(obstacles)
        self.bodies = None if bodies is None else tuple(bodies)

    def validate(self, robot) -> None:
        """Watched body names must be collision geometries of the robot."""
        for body in self.bodies or ():
            robot.geometry_id(body)

    def set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Replace the obstacles (each must be an :class:`hqp.robots.Obstacle`)."""
        self.obstacles = check_obstacles(obstacles, f"task {self.name!r}", error=InvalidOptionError)
        self._cache = (None, [])

    def _query(self, state: RobotState) -> list[DistancePair]:
        if not self.obstacles:
            return []
        return state.distances(self.obstacles, max_distance=self.d_influence, bodies=self.bodies)


class SelfCollisionTask(_CollisionTask):
    """Keep the robot's own bodies apart (e.g. the two arms of ``dual_panda``).

    Pairs come from ``robot.self_collision_pairs`` (SRDF-filtered). The
    defaults keep ``d_influence`` below the gaps of an arm at rest (a Panda's
    wrist is 0.17 m from its own fingers): inside the influence zone the
    projector backends' escape row pushes continuously, so a wide zone would
    make an idle arm drift.

    Args:
        d_safe: Distance to keep (m).
        d_influence: Distance below which a pair gets a row (m).
        gain: ξ (m/s).
        name: Task name.
    """

    def __init__(
        self,
        *,
        d_safe: float = 0.03,
        d_influence: float = 0.12,
        gain: float = 0.5,
        name: str = "self collision",
    ) -> None:
        super().__init__(d_safe=d_safe, d_influence=d_influence, gain=gain, name=name)

    def _query(self, state: RobotState) -> list[DistancePair]:
        return state.self_distances(max_distance=self.d_influence)
