"""Collision avoidance as limits: robot bodies against obstacles, and against each other.

Each close pair (distance below ``d_influence``) gives one row,
``J_d = n_oᵀ J_o`` (the lecture: one degree of redundancy per pair), from
the closest points and normal that coal computes (see
:meth:`hqp.robots.RobotState.distances`). An obstacle may move: its point's
velocity ``v_o`` changes the distance at ``ḋ = J_d q̇ − n_oᵀ v_o``, and every
row below carries the term ``n_oᵀ v_o`` (the lecture's ``ẋ_o``).

- Backend ``"hqp"``: an inequality velocity damper per pair (Faverjon &
  Tournassoud), ``J_d q̇ ≥ −ξ (d − d_s) / (d_influence − d_s) + n_oᵀ v_o``:
  the distance may shrink no faster than in proportion to the margin left, so
  it never falls below ``d_s`` (in continuous time; at a step ``dt`` when
  ``ξ dt < d_influence − d_s``), whatever the obstacle does as long as the
  robot can move away faster than it approaches. ``d_s`` is ``d_safe`` plus a
  2 mm buffer for the second-order drift the linear rows cannot see.
- Projector backends: the lecture's escape velocity, an equality row
  ``J_d q̇ = ẋ_do + n_oᵀ v_o`` with ``ẋ_do = ξ (d_influence − d)/(d_influence − d_safe)``
  (m/s), zero at the edge of the influence zone and ``ξ`` at ``d_safe``;
  :meth:`CollisionLimit.obstacle_terms` gives ``J_o``, ``ẋ_o``, ``J_do``,
  ``ẋ_do`` for :func:`hqp.formulas.obstacle_velocity`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from hqp._checks import positive
from hqp.errors import InvalidOptionError
from hqp.formulas.obstacle import ObstacleTerms
from hqp.robots import DistancePair, Obstacle, Robot, RobotState
from hqp.robots.obstacles import check_obstacles

from .base import Constraint, Limit, Measurement, Objective, Tick

__all__ = ["CollisionLimit", "ObstacleLimit", "SelfCollisionLimit"]


def _check_distances(d_safe: object, d_influence: object, owner: str) -> tuple[float, float]:
    try:
        ds, di = float(d_safe), float(d_influence)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{owner}: d_safe and d_influence must be numbers (m)") from None
    if not (np.isfinite(ds) and np.isfinite(di) and 0 <= ds < di):
        raise InvalidOptionError(
            f"{owner}: need 0 ≤ d_safe < d_influence (m), got d_safe={d_safe}, "
            f"d_influence={d_influence}"
        )
    return ds, di


class CollisionLimit(Limit):
    """Shared rows of the obstacle and self-collision limits (see the module docstring).

    Args:
        d_safe: Distance to keep (m).
        d_influence: Distance below which a pair gets a row (m).
        gain: ξ, the damper's approach speed at ``d_influence`` (m/s).
        name: Name in the stack.
    """

    #: The damper aims this far above ``d_safe`` (m). The rows bound the
    #: distance's first-order rate; a link sliding along an obstacle also
    #: drifts by a second-order term (~1e-5 m a tick at 100 Hz and 0.5 m/s),
    #: which this buffer absorbs so that ``d ≥ d_safe`` holds at every tick.
    BUFFER = 2e-3

    def __init__(self, *, d_safe: float, d_influence: float, gain: float, name: str) -> None:
        super().__init__(name=name)
        self.gain = positive(gain, f"limit {name!r}: gain (m/s)")
        # (state, smallest distance) of the last constraint(): min_distance() of
        # the same state (the tick's report) reads it, not the state's memo again.
        self._last_min: tuple[RobotState, float] | None = None
        self.set_distances(d_safe=d_safe, d_influence=d_influence)

    def set_distances(self, *, d_safe: float, d_influence: float) -> None:
        """Change ``d_safe`` and ``d_influence`` (validated first)."""
        self.d_safe, self.d_influence = _check_distances(
            d_safe, d_influence, f"limit {self.name!r}"
        )
        self._last_min = None  # the pairs watched change with d_influence
        self.buffer = min(self.BUFFER, 0.5 * (self.d_influence - self.d_safe))

    def pairs(self, state: RobotState) -> list[DistancePair]:
        """Close pairs (distance < ``d_influence``), sorted by (body, other) name.

        Computed once per state (:meth:`hqp.robots.RobotState.memo`): the rows,
        the report and the formulas of one tick all read the same pairs.
        """
        key = ("collision pairs", id(self), self.d_influence)
        return state.memo(key, lambda: sorted(self._query(state), key=lambda p: (p.body, p.other)))

    def _query(self, state: RobotState) -> list[DistancePair]:
        raise NotImplementedError  # pragma: no cover - each subclass asks coal for its own pairs

    def distances(self, state: RobotState) -> NDArray[np.float64]:
        """Distances of the close pairs (m), in the order of the constraint's rows."""
        return self._arrays(state)[1]

    def _arrays(self, state: RobotState) -> tuple[NDArray[np.float64], ...]:
        """``(J_d, d, n_oᵀ v_o)`` of the close pairs this tick, in some fixed order."""
        return self._rows(self.pairs(state), state.model.nv)

    @staticmethod
    def _rows(
        pairs: list[DistancePair], nv: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(J_d, d, n_oᵀ v_o)`` of the pairs."""
        if not pairs:
            return np.zeros((0, nv)), np.zeros(0), np.zeros(0)
        return (
            np.array([p.jacobian for p in pairs]),
            np.array([p.distance for p in pairs]),
            np.array([p.approach_speed for p in pairs]),
        )

    def escape_speed(self, d: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ẋ_do = ξ (d_influence − d) / (d_influence − d_safe)``, ≥ 0 (m/s)."""
        span = self.d_influence - self.d_safe
        return self.gain * np.clip((self.d_influence - d) / span, 0.0, None)

    def constraint(self, tick: Tick) -> Constraint:
        """Dampers ``J_d q̇ ≥ −ξ (d − d_s)/(d_influence − d_s) + n_oᵀ v_o``."""
        J, d, approach = self._arrays(tick.state)
        self._last_min = (tick.state, _smallest(d))
        d_s = self.d_safe + self.buffer
        lower = (d - d_s) * (-self.gain / (self.d_influence - d_s))
        lower += approach
        return Constraint(J, lower, _infinities(d.size))

    def escape_objective(self, tick: Tick) -> Objective:
        """Escape rows ``J_d q̇ = ẋ_do + n_oᵀ v_o`` for the projector backends."""
        J, d, approach = self._arrays(tick.state)
        return Objective(J, self.escape_speed(d) + approach)

    def obstacle_terms(self, tick: Tick) -> ObstacleTerms:
        """``J_o, ẋ_o, J_do, ẋ_do`` of the close pairs, for :func:`hqp.formulas.obstacle_velocity`.

        ``ẋ_o = ẋ_do n_o`` with ``ẋ_do`` the escape speed plus the obstacle's
        approach ``n_oᵀ v_o``: only the normal motion changes the distance.
        """
        state = tick.state
        pairs = self.pairs(state)
        nv = state.model.nv
        J_do, d, approach = self._rows(pairs, nv)
        xd_do = self.escape_speed(d) + approach
        if not pairs:
            return ObstacleTerms(np.zeros((0, nv)), np.zeros(0), J_do, xd_do, d)
        J_o = np.vstack([self._point_jacobian(state, p) for p in pairs])
        xd_o = np.concatenate([s * p.normal for s, p in zip(xd_do, pairs, strict=True)])
        return ObstacleTerms(J_o, xd_o, J_do, xd_do, d)

    @staticmethod
    def _point_jacobian(state: RobotState, pair: DistancePair) -> NDArray[np.float64]:
        J = state.point_jacobian(pair.body_frame, pair.point)
        if pair.other_frame is not None:
            J = J - state.point_jacobian(pair.other_frame, pair.other_point)
        return J

    def min_distance(self, state: RobotState) -> float:
        """Smallest distance of any pair this limit watches (m), inf if none is close."""
        last = self._last_min
        if last is not None and last[0] is state:  # constraint() of this state found it
            return last[1]
        return _smallest(self._arrays(state)[1])

    def violation(self, state: RobotState) -> float:
        """How far below ``d_safe`` the closest pair is (m), 0 when all are clear."""
        return float(max(0.0, self.d_safe - self.min_distance(state)))

    def measure(self, state: RobotState) -> Measurement:
        """The violation and the smallest distance watched."""
        d = self.min_distance(state)
        return Measurement(float(max(0.0, self.d_safe - d)), d)


class ObstacleLimit(CollisionLimit):
    """Keep the robot's collision bodies at least ``d_safe`` from obstacles.

    Args:
        obstacles: :class:`hqp.robots.Obstacle` objects; their poses and
            velocities are read every tick, so moving an obstacle moves the
            constraint. The list can be replaced with :meth:`set_obstacles`.
        d_safe: Distance to keep (m).
        d_influence: Distance below which a pair gets a row (m).
        gain: ξ, the damper's approach speed at ``d_influence`` (m/s).
        bodies: Robot geometry names to watch (default: all).
        name: Name in the stack.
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

    def validate(self, robot: Robot) -> None:
        """Watched body names must be collision geometries of the robot."""
        for body in self.bodies or ():
            robot.geometry_id(body)

    def set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Replace the obstacles (each must be an :class:`hqp.robots.Obstacle`)."""
        self.obstacles = check_obstacles(
            obstacles, f"limit {self.name!r}", error=InvalidOptionError
        )
        self._last_min = None

    def _query(self, state: RobotState) -> list[DistancePair]:
        if not self.obstacles:
            return []
        return state.distances(self.obstacles, max_distance=self.d_influence, bodies=self.bodies)

    def _arrays(self, state: RobotState) -> tuple[NDArray[np.float64], ...]:
        """``(J_d, d, n_oᵀ v_o)`` straight from the state's distance arrays (no pair objects)."""
        # The obstacles were checked by set_obstacles, d_influence by the constructor.
        arrays = (
            state._memo_distance_arrays(self.obstacles, self.d_influence, self.bodies)
            if self.obstacles
            else None
        )
        if arrays is None:
            nv = state.model.nv
            return np.zeros((0, nv)), np.zeros(0), np.zeros(0)
        return arrays.jacobian, arrays.distance, arrays.approach_speed


class SelfCollisionLimit(CollisionLimit):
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
        name: Name in the stack.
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

    def _arrays(self, state: RobotState) -> tuple[NDArray[np.float64], ...]:
        """``(J_d, d, 0)`` straight from the state's self-pair arrays.

        The same rows in the same order as :meth:`pairs` gives them (sorted by
        body and other name), without a :class:`~hqp.robots.DistancePair` per pair.
        """
        found = state._self_arrays(float(self.d_influence))
        if found is None:
            nv = state.model.nv
            return np.zeros((0, nv)), np.zeros(0), np.zeros(0)
        a, b, d, rows = found[0], found[1], found[2], found[6]
        rank = state.robot.bodies.name_rank
        order = np.lexsort((rank[b], rank[a]))
        return rows[order], d[order], np.zeros(d.size)


def _smallest(d: NDArray[np.float64]) -> float:
    """The smallest of the distances ``d`` (m), inf if there are none."""
    # A few pairs: Python's min of the list costs less than a numpy reduction.
    return min(d.tolist()) if d.size else math.inf


_INFINITIES: dict[int, NDArray[np.float64]] = {}


def _infinities(k: int) -> NDArray[np.float64]:
    """A read-only vector of ``k`` infinities (the dampers' upper bounds)."""
    inf = _INFINITIES.get(k)
    if inf is None:
        inf = _INFINITIES[k] = np.full(k, np.inf)
        inf.setflags(write=False)
    return inf
