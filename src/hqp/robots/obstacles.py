"""Obstacles: coal primitives at a pose in the world frame, movable at run time.

Units are metres; poses are the obstacle frame expressed in the world frame
(``world_T_obstacle``). A :class:`Sphere` is centred on its frame origin, a
:class:`Box` is centred on it with its edges along the frame axes, and a
:class:`Capsule` is centred on it with its axis along the frame's z axis.

An obstacle may move: its *velocity* (the linear velocity of its frame
origin and its angular velocity, both in the world frame, m/s and rad/s) is
what the collision dampers need to keep ``d ≥ d_safe`` against an obstacle
that approaches (the lecture's ``ẋ_o``). Set it with :meth:`Obstacle.set_velocity`
or together with the pose, ``set_pose(pose, velocity=...)``; it stays until
changed (default zero: a still obstacle).

Every setter validates its input first and raises
:class:`~hqp.errors.InvalidGeometryError` (a :class:`ValueError`) without
changing the obstacle if the input is malformed. A pose or velocity update
replaces the internal (transform, centre, pose, velocity) tuple in one
attribute assignment, so a control thread reading the obstacle while a GUI
thread moves it sees either the old or the new state, never a mix.
"""

from __future__ import annotations

import itertools
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hqp._checks import as_matrix, as_vector, positive
from hqp.errors import InvalidGeometryError

__all__ = ["Box", "Capsule", "Obstacle", "Sphere"]

_counter = itertools.count()
_ROTATION_TOLERANCE = 1e-6


def _positive(value: Any, what: str) -> float:
    return positive(value, what, error=InvalidGeometryError)


def _check_rotation(R: np.ndarray, what: str) -> None:
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > _ROTATION_TOLERANCE or np.linalg.det(R) <= 0.0:
        raise InvalidGeometryError(
            f"{what}: rotation block is not a proper rotation matrix "
            f"(|R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.3g})"
        )


def as_pose(value: Any, what: str) -> pin.SE3:
    """Return ``value`` as a validated :class:`pinocchio.SE3`.

    Args:
        value: A :class:`pinocchio.SE3` or a 4x4 homogeneous matrix (array-like).
        what: Name used in error messages.

    Raises:
        InvalidGeometryError: Wrong shape, non-finite entries, a rotation block
            that is not orthonormal with determinant +1, or a last row other
            than ``[0, 0, 0, 1]``.
    """
    if isinstance(value, pin.SE3):
        value = value.homogeneous
    H = as_matrix(value, what, error=InvalidGeometryError, rows=4, cols=4)
    if not np.allclose(H[3], [0.0, 0.0, 0.0, 1.0], atol=1e-12):
        raise InvalidGeometryError(f"{what}: last row must be [0, 0, 0, 1], got {H[3].tolist()}")
    _check_rotation(H[:3, :3], what)
    return pin.SE3(H[:3, :3].copy(), H[:3, 3].copy())


def _as_position(value: Any, what: str) -> np.ndarray:
    return as_vector(value, what, error=InvalidGeometryError, size=3)


#: The twist (6,) of every obstacle that does not move (read-only, shared).
STILL = np.zeros(6)
STILL.setflags(write=False)


class Obstacle:
    """A rigid coal shape placed in the world frame.

    Use the subclasses :class:`Sphere`, :class:`Box` and :class:`Capsule`.
    The shape itself is fixed at construction; the pose may change at any
    time through :meth:`set_pose` or the :attr:`position` setter.

    Attributes:
        name: Name reported as ``DistancePair.other`` by distance queries.
    """

    _kind = "obstacle"

    def __init__(
        self,
        shape: coal.ShapeBase,
        *,
        pose: Any | None,
        position: Any | None,
        name: str | None,
    ) -> None:
        if pose is not None and position is not None:
            raise InvalidGeometryError(f"{self._kind}: give either pose= or position=, not both")
        if name is None:
            name = f"{self._kind}_{next(_counter)}"
        elif not isinstance(name, str) or not name:
            raise InvalidGeometryError(
                f"{self._kind}: name must be a non-empty string, got {name!r}"
            )
        self.name: str = name
        self._shape = shape
        shape.computeLocalAABB()
        self._bounding_radius = float(self._compute_bounding_radius())
        if pose is not None:
            M = as_pose(pose, f"{self._kind} {name!r}: pose")
        elif position is not None:
            M = pin.SE3(np.eye(3), _as_position(position, f"{self._kind} {name!r}: position"))
        else:
            M = pin.SE3.Identity()
        self._commit(M, np.zeros(6))

    def _compute_bounding_radius(self) -> float:  # pragma: no cover - overridden
        return float(self._shape.aabb_radius)

    def _commit(self, M: pin.SE3, twist: np.ndarray | None = None) -> None:
        tf = coal.Transform3s(M.rotation, M.translation)
        centre = np.array(M.translation, dtype=float)
        centre.setflags(write=False)
        if twist is None:
            twist = self._posed[3]
        elif not np.any(twist):
            twist = STILL  # shared: readers tell a still obstacle by identity
        else:
            twist = np.array(twist, dtype=float)
            twist.setflags(write=False)
        # One assignment: readers see the old or the new state, never a mix.
        # (coal transform, centre (3,), pose, twist (6,) or STILL), all read-only;
        # RobotState's distance queries read the tuple as it is.
        self._posed = (tf, centre, pin.SE3(M), twist)

    @property
    def shape(self) -> coal.ShapeBase:
        """The coal shape, in the obstacle frame. Do not modify it."""
        return self._shape

    @property
    def bounding_radius(self) -> float:
        """Radius (m) of a sphere centred on :attr:`position` that contains the shape."""
        return self._bounding_radius

    @property
    def pose(self) -> pin.SE3:
        """Obstacle frame in the world frame (a copy; assign with :meth:`set_pose`)."""
        return pin.SE3(self._posed[2])

    @pose.setter
    def pose(self, value: Any) -> None:
        self.set_pose(value)

    def set_pose(self, pose: Any, *, velocity: Any = None, angular_velocity: Any = None) -> None:
        """Move the obstacle, and optionally set its velocity in the same update.

        Args:
            pose: World pose of the obstacle frame, a :class:`pinocchio.SE3` or a
                4x4 homogeneous matrix, translation in metres.
            velocity: Linear velocity (3,) of the frame origin, m/s, world
                frame; ``None`` keeps the current one.
            angular_velocity: Angular velocity (3,), rad/s, world frame;
                ``None`` keeps the current one.

        Raises:
            InvalidGeometryError: If an argument is malformed; the obstacle is unchanged.
        """
        M = as_pose(pose, f"{self._kind} {self.name!r}: pose")
        self._commit(M, self._checked_twist(velocity, angular_velocity))

    def set_velocity(self, velocity: Any, angular_velocity: Any = None) -> None:
        """Set the obstacle's velocity (the pose is unchanged).

        Args:
            velocity: Linear velocity (3,) of the frame origin, m/s, world frame.
            angular_velocity: Angular velocity (3,), rad/s, world frame; ``None``
                keeps the current one.

        Raises:
            InvalidGeometryError: If a vector is malformed; the obstacle is unchanged.
        """
        twist = self._checked_twist(velocity, angular_velocity)
        self._commit(self._posed[2], twist)

    def _checked_twist(self, velocity: Any, angular_velocity: Any) -> np.ndarray | None:
        if velocity is None and angular_velocity is None:
            return None
        twist = np.array(self._posed[3])
        if velocity is not None:
            twist[:3] = _as_position(velocity, f"{self._kind} {self.name!r}: velocity")
        if angular_velocity is not None:
            twist[3:] = _as_position(
                angular_velocity, f"{self._kind} {self.name!r}: angular_velocity"
            )
        return twist

    @property
    def velocity(self) -> np.ndarray:
        """Linear velocity (3,) of the frame origin, m/s, world frame (a copy)."""
        return np.array(self._posed[3][:3])

    @property
    def angular_velocity(self) -> np.ndarray:
        """Angular velocity (3,), rad/s, world frame (a copy)."""
        return np.array(self._posed[3][3:])

    @property
    def moving(self) -> bool:
        """Whether the obstacle has a non-zero velocity."""
        return bool(np.any(self._posed[3]))

    def point_velocity(self, point: Any) -> np.ndarray:
        """Velocity (3,) of a world point rigidly attached to the obstacle, m/s.

        ``v + ω × (p − o)`` with ``o`` the frame origin.
        """
        p = _as_position(point, f"{self._kind} {self.name!r}: point")
        _, centre, _, twist = self._posed
        return twist[:3] + np.cross(twist[3:], p - centre)

    @property
    def position(self) -> np.ndarray:
        """Position (m, world frame) of the obstacle frame origin, shape (3,), a copy."""
        return np.array(self._posed[1])

    @position.setter
    def position(self, value: Any) -> None:
        p = _as_position(value, f"{self._kind} {self.name!r}: position")
        self._commit(pin.SE3(self._posed[2].rotation, p))

    @property
    def rotation(self) -> np.ndarray:
        """Rotation (3, 3) of the obstacle frame in the world frame, a copy."""
        return np.array(self._posed[2].rotation)

    def __repr__(self) -> str:
        p = np.round(self._posed[1], 4).tolist()
        return f"{type(self).__name__}({self._describe()}, position={p}, name={self.name!r})"

    def _describe(self) -> str:  # pragma: no cover - overridden
        return ""


class Sphere(Obstacle):
    """A sphere obstacle centred on its frame origin.

    Args:
        radius: Radius in metres, finite and > 0.
        position: Centre in the world frame (m), shape (3,). Default: origin.
        name: Name used in distance results; default ``"sphere_<n>"``.

    Raises:
        InvalidGeometryError: Non-positive/non-finite radius or bad position.
    """

    _kind = "sphere"

    def __init__(self, radius: float, *, position: Any | None = None, name: str | None = None):
        self.radius: float = _positive(radius, "sphere radius")
        super().__init__(coal.Sphere(self.radius), pose=None, position=position, name=name)

    def _compute_bounding_radius(self) -> float:
        return self.radius

    def _describe(self) -> str:
        return f"radius={self.radius}"


class Box(Obstacle):
    """A box obstacle centred on its frame origin, edges along the frame axes.

    Args:
        size: Full edge lengths (x, y, z) in metres, each finite and > 0.
        pose: World pose of the box frame (:class:`pinocchio.SE3` or 4x4 matrix).
        position: Centre in the world frame (m) with identity rotation; give
            ``pose`` or ``position``, not both. Default: identity pose.
        name: Name used in distance results; default ``"box_<n>"``.

    Raises:
        InvalidGeometryError: Bad size or pose.
    """

    _kind = "box"

    def __init__(
        self,
        size: Any,
        *,
        pose: Any | None = None,
        position: Any | None = None,
        name: str | None = None,
    ):
        s = as_vector(size, "box size", error=InvalidGeometryError, size=3)
        for axis, value in zip("xyz", s, strict=True):
            _positive(value, f"box size along {axis}")
        self.size: tuple[float, float, float] = (float(s[0]), float(s[1]), float(s[2]))
        super().__init__(coal.Box(*self.size), pose=pose, position=position, name=name)

    def _compute_bounding_radius(self) -> float:
        return 0.5 * float(np.linalg.norm(self.size))

    def _describe(self) -> str:
        return f"size={list(self.size)}"


class Capsule(Obstacle):
    """A capsule obstacle: a segment of ``length`` along the frame z axis, swept by a sphere.

    Args:
        radius: Radius in metres, finite and > 0.
        length: Length of the inner segment (the cylindrical part) in metres,
            finite and > 0; the total extent along z is ``length + 2 * radius``.
            Use :class:`Sphere` for a zero length.
        pose: World pose of the capsule frame (:class:`pinocchio.SE3` or 4x4 matrix).
        position: Centre in the world frame (m), axis along world z; give
            ``pose`` or ``position``, not both. Default: identity pose.
        name: Name used in distance results; default ``"capsule_<n>"``.

    Raises:
        InvalidGeometryError: Bad radius, length or pose.
    """

    _kind = "capsule"

    def __init__(
        self,
        radius: float,
        length: float,
        *,
        pose: Any | None = None,
        position: Any | None = None,
        name: str | None = None,
    ):
        self.radius: float = _positive(radius, "capsule radius")
        self.length: float = _positive(length, "capsule length")
        super().__init__(
            coal.Capsule(self.radius, self.length), pose=pose, position=position, name=name
        )

    def _compute_bounding_radius(self) -> float:
        return self.radius + 0.5 * self.length

    def _describe(self) -> str:
        return f"radius={self.radius}, length={self.length}"


def check_obstacles(
    obstacles: Any, owner: str, *, error: type[InvalidGeometryError] = InvalidGeometryError
) -> tuple[Obstacle, ...]:
    """``obstacles`` as a tuple, each entry checked to be an :class:`Obstacle`.

    Args:
        obstacles: An iterable of obstacles.
        owner: Who asks, for the message (``"distances"``, ``"task 'obstacles'"``).
        error: The exception class to raise (an :class:`hqp.errors.InvalidInputError`).

    Raises:
        error: Naming the first entry that is not an obstacle and its type.
    """
    out = tuple(obstacles)
    for i, ob in enumerate(out):
        if not isinstance(ob, Obstacle):
            raise error(
                f"{owner}: obstacles[{i}] is a {type(ob).__name__}, not an "
                "hqp.robots.Obstacle (Sphere, Box or Capsule)"
            )
    return out
