"""Closest points between a robot's collision bodies and obstacles, or between its own bodies.

Distances, witness points and normals come from coal (``coal.distance`` for
robot-obstacle pairs, ``pinocchio.computeDistance`` for the self pairs
registered in the collision model); this module turns them into typed
:class:`DistancePair` results with the lecture's row ``J_d = n_oᵀ J_o``.

Every query runs with an explicit GJK/EPA tolerance (:data:`GJK_TOLERANCE`)
and without coal's cached initial guess: with coal's defaults (1e-6 and a warm
start) the same configuration gives distances that differ by ~1e-6 m, and
closest points by ~0.3 mm, depending on the queries before it. Here the same
``q`` gives the same rows.

Units: metres, world frame. Nothing here is specific to one robot: a
:class:`CollisionBodies` index is built once per robot and shared by its clones.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hqp.errors import InvalidGeometryError

from .geometry import bounding_spheres

__all__ = [
    "GJK_TOLERANCE",
    "ZERO_VELOCITY",
    "CollisionBodies",
    "DistancePair",
    "check_max_distance",
    "configure_geometry_data",
    "distance_request",
    "stack_witnesses",
]

#: Tolerance of coal's GJK and EPA iterations (m). coal's default, 1e-6, makes
#: results depend on the previous query through the cached guess.
GJK_TOLERANCE = 1e-12
#: Iteration caps raised with the tighter tolerance (coal's defaults: 128, 64).
GJK_MAX_ITERATIONS = 1000
EPA_MAX_ITERATIONS = 1000
#: Below this length a normal from coal is treated as missing.
_MIN_NORMAL = 1e-12


class DistancePair(NamedTuple):
    """Closest points between a robot collision body and another object.

    An immutable named tuple (fields below; compare pairs by identity, not
    value). All vectors are in the world frame, in metres, and read-only.

    Attributes:
        body: Name of the robot collision geometry (see ``Robot.geometry_names``).
        other: Obstacle name, or the other robot geometry for a self pair.
        distance: Signed distance (m): positive when apart, negative when
            penetrating (then the penetration depth, as coal reports it).
        point: Closest point on ``body`` (3,), world frame.
        other_point: Closest point on ``other`` (3,), world frame.
        normal: Unit vector (3,) from ``other`` towards ``body``, world frame;
            moving ``point`` along it increases ``distance``. Where coal gives
            none (capsules whose axes cross), the direction from ``other``'s
            centre to ``body``'s.
        jacobian: Row (nv,) ``∂d/∂q = nᵀ (J_point − J_other_point)``, the
            lecture's ``J_d = n_oᵀ J_o``; ``J_other_point`` is zero for an
            obstacle. ``jacobian @ v`` is the distance rate due to the robot (m/s).
        body_frame: Pinocchio frame the body is attached to.
        other_frame: Frame of the other body for a self pair, ``None`` for an obstacle.
        other_velocity: Velocity (3,) of ``other_point`` due to the obstacle's
            own motion (m/s, world frame; zero for a still obstacle and for a
            self pair, whose motion is in ``jacobian``). The distance rate is
            ``ḋ = jacobian @ v − normal @ other_velocity``.
    """

    body: str
    other: str
    distance: float
    point: NDArray[np.float64]
    other_point: NDArray[np.float64]
    normal: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    body_frame: str
    other_frame: str | None
    other_velocity: NDArray[np.float64]

    @property
    def approach_speed(self) -> float:
        """``nᵀ v_o``: how fast the other object closes the distance by its own motion (m/s)."""
        return float(self.normal @ self.other_velocity)

    # Tuple equality would compare arrays element-wise (ambiguous): use identity.
    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__


def distance_request() -> coal.DistanceRequest:
    """A coal distance request with the explicit tolerances of this module."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = GJK_TOLERANCE
    request.gjk_max_iterations = GJK_MAX_ITERATIONS
    request.epa_max_iterations = EPA_MAX_ITERATIONS
    request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess  # no warm start
    request.enable_signed_distance = True
    return request


def configure_geometry_data(geometry_data: pin.GeometryData) -> None:
    """Give every pair's distance request in ``geometry_data`` the tolerances of this module."""
    for request in geometry_data.distanceRequests:
        request.gjk_tolerance = GJK_TOLERANCE
        request.epa_tolerance = GJK_TOLERANCE
        request.gjk_max_iterations = GJK_MAX_ITERATIONS
        request.epa_max_iterations = EPA_MAX_ITERATIONS
        request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


def check_max_distance(value: object) -> float:
    """A distance cut-off in metres: a number, not NaN (``inf`` for none)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidGeometryError(
            f"max_distance must be a number in metres, got {value!r}"
        ) from None
    if math.isnan(x):
        raise InvalidGeometryError("max_distance is NaN; use math.inf for no cut-off")
    return x


class CollisionBodies:
    """Read-only index of a robot's collision bodies, built once per robot.

    Attributes:
        names: Geometry names, in collision-model order.
        joints: (G,) parent joint index of each body.
        frames: Parent frame name of each body.
        shapes: coal shape of each body (in its own frame).
        local_centres: (G, 3) bounding-sphere centres in each body's frame (m).
        radii: (G,) bounding-sphere radii (m).
        pairs: (P, 2) indices of the self-collision pairs, collision-model order.
    """

    def __init__(self, model: pin.Model, collision_model: pin.GeometryModel) -> None:
        objects = list(collision_model.geometryObjects)
        frames = [f.name for f in model.frames]
        self.names: tuple[str, ...] = tuple(o.name for o in objects)
        self.joints = np.array([o.parentJoint for o in objects], dtype=np.intp)
        self.frames: tuple[str, ...] = tuple(frames[o.parentFrame] for o in objects)
        self.shapes: tuple[coal.ShapeBase, ...] = tuple(o.geometry for o in objects)
        self.local_centres, self.radii = bounding_spheres(collision_model)
        self.offset: tuple[int, ...] = tuple(
            int(g) for g in np.flatnonzero(self.local_centres.any(axis=1))
        )
        self.pairs = np.array(
            [[cp.first, cp.second] for cp in collision_model.collisionPairs], dtype=np.intp
        ).reshape(-1, 2)
        for a in (self.joints, self.local_centres, self.radii, self.pairs):
            a.setflags(write=False)

    def __len__(self) -> int:
        return len(self.names)


#: The velocity of a still obstacle's point (read-only, shared).
ZERO_VELOCITY = np.zeros(3)
ZERO_VELOCITY.setflags(write=False)


def stack_witnesses(
    triples: list[np.ndarray], fallback: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read-only (K, 3) witness points and unit normals from flat ``[p1, p2, n, ...]``.

    Normals are flipped to point from ``other`` (coal's o2) to ``body`` (o1).
    Where coal has no normal (two capsules whose axes cross: both witness points
    coincide and its normal is zero), the pair's ``fallback`` direction is used
    (the centre of ``other`` to the centre of ``body``), then world z, so a row is
    never NaN.
    """
    A = np.array(triples, dtype=float)
    P, Q, N = A[0::3], A[1::3], -A[2::3]
    norms = np.sqrt((N * N).sum(axis=1))
    degenerate = norms < _MIN_NORMAL
    if degenerate.any():
        F = np.array(fallback, dtype=float)[degenerate]
        f_norms = np.sqrt((F * F).sum(axis=1))
        F[f_norms < _MIN_NORMAL] = (0.0, 0.0, 1.0)
        N[degenerate] = F
        norms = np.sqrt((N * N).sum(axis=1))
    N /= norms[:, None]
    for a in (P, Q, N):
        a.setflags(write=False)
    return P, Q, N
