"""The per-tick kinematic state of a robot and typed distance results.

:meth:`hqp.robots.Robot.state` runs the kinematics once per control tick and
returns a :class:`RobotState`; every consumer (tasks, constraints, the viewer)
reads placements, Jacobians, the centre of mass and distances from it without
recomputing forward kinematics.

Frames and units: positions in metres in the world frame; Jacobians map the
velocity ``v`` (nv,) to world-frame quantities unless a ``reference`` says
otherwise; distances in metres, signed (negative when penetrating, as coal
reports).

Lifetime: a state reads its robot's Pinocchio workspace, which the next
``robot.state(...)`` overwrites; from then on every read of the old state
raises :class:`~hqp.robots.StaleStateError` instead of returning numbers of
the wrong configuration. Arrays a state returns are copies the caller owns
(or read-only views, for :attr:`RobotState.q`), so they stay valid.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from hqp._validation import as_vector
from hqp.errors import InvalidOptionError

from ._errors import InvalidGeometryError, StaleStateError
from .obstacles import Obstacle

if TYPE_CHECKING:
    from .robot import Robot, _Workspace

__all__ = ["DistancePair", "RobotState"]

_REFERENCES = (pin.LOCAL, pin.WORLD, pin.LOCAL_WORLD_ALIGNED)


@dataclass(frozen=True, slots=True)
class DistancePair:
    """Closest points between a robot collision body and another object.

    All vectors are in the world frame, in metres. The arrays are read-only.

    Attributes:
        body: Name of the robot collision geometry (see ``Robot.geometry_names``).
        other: Obstacle name, or the other robot geometry for a self pair.
        distance: Signed distance (m): positive when apart, negative when
            penetrating (then the penetration depth, as coal reports it).
        point: Closest point on ``body`` (3,), world frame.
        other_point: Closest point on ``other`` (3,), world frame.
        normal: Unit vector (3,) from ``other`` towards ``body``, world frame;
            moving ``point`` along it increases ``distance``.
        jacobian: Row (nv,) ``d distance / d q = normal^T (J_point - J_other_point)``,
            the lecture's ``J_d = n_o^T J_o``; ``J_other_point`` is zero for an
            obstacle. Multiply by a velocity ``v`` to get the distance rate (m/s).
        body_frame: Pinocchio frame the body is attached to.
        other_frame: Frame of the other body for a self pair, ``None`` for an obstacle.
    """

    body: str
    other: str
    distance: float
    point: np.ndarray
    other_point: np.ndarray
    normal: np.ndarray
    jacobian: np.ndarray
    body_frame: str
    other_frame: str | None


def _frozen(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def _check_max_distance(value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidGeometryError(
            f"max_distance must be a number in metres, got {value!r}"
        ) from None
    if math.isnan(x):
        raise InvalidGeometryError("max_distance is NaN; use math.inf for no cut-off")
    return x


class RobotState:
    """Kinematics of one robot at one configuration (see the module docstring).

    Do not build directly: call :meth:`hqp.robots.Robot.state`.
    """

    __slots__ = (
        "_centres",
        "_com",
        "_com_jacobian",
        "_generation",
        "_joint_jacobians",
        "_q",
        "_robot",
        "_transform_ready",
        "_ws",
    )

    def __init__(
        self,
        robot: Robot,
        workspace: _Workspace,
        q: np.ndarray,
        com: np.ndarray,
        com_jacobian: np.ndarray,
    ) -> None:
        self._robot = robot
        self._ws = workspace
        self._generation = workspace.generation
        self._q = q
        com.setflags(write=False)
        com_jacobian.setflags(write=False)
        self._com = com
        self._com_jacobian = com_jacobian
        self._joint_jacobians: dict[int, np.ndarray] = {}
        self._centres: np.ndarray | None = None
        self._transform_ready: set[int] = set()

    # ------------------------------------------------------------------ basics
    def _live(self) -> _Workspace:
        ws = self._ws
        if ws.generation != self._generation:
            raise StaleStateError(
                f"this {self._robot.name} state is stale: robot.state() was called since "
                "(each robot keeps one workspace; use robot.clone() to keep two states)"
            )
        return ws

    @property
    def robot(self) -> Robot:
        """The robot this state belongs to."""
        return self._robot

    @property
    def q(self) -> np.ndarray:
        """The configuration (nq,) this state was computed at (read-only)."""
        self._live()
        return self._q

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (shared, read-only)."""
        return self._robot.model

    @property
    def data(self) -> pin.Data:
        """The Pinocchio data holding this tick's kinematics.

        It is the robot's workspace: valid only until the next ``robot.state()``.
        ``oMi``, ``oMf``, ``J`` (joint Jacobians), ``com[0]`` and ``Jcom`` are filled.
        """
        return self._live().data

    @property
    def geometry_data(self) -> pin.GeometryData:
        """Pinocchio geometry data with this tick's collision placements (``oMg``)."""
        return self._live().geometry_data

    def _frame(self, name: str) -> int:
        return self._robot.frame_id(name)

    def placement(self, frame: str) -> pin.SE3:
        """Pose of ``frame`` in the world frame (``world_T_frame``), a copy.

        Raises:
            UnknownFrameError: If the frame does not exist (close matches listed).
        """
        fid = self._frame(frame)
        return pin.SE3(self._live().data.oMf[fid])

    def position(self, frame: str) -> np.ndarray:
        """Origin of ``frame`` in the world frame (3,), metres."""
        fid = self._frame(frame)
        return np.array(self._live().data.oMf[fid].translation)

    def rotation(self, frame: str) -> np.ndarray:
        """Orientation of ``frame`` in the world frame (3, 3): its columns are the frame axes."""
        fid = self._frame(frame)
        return np.array(self._live().data.oMf[fid].rotation)

    def jacobian(
        self, frame: str, reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
    ) -> np.ndarray:
        """Frame Jacobian (6, nv): rows ``[linear; angular]`` velocity of ``frame``.

        Read with ``pinocchio.getFrameJacobian`` from the stored joint Jacobians.

        Args:
            frame: Frame name.
            reference: ``pinocchio.LOCAL_WORLD_ALIGNED`` (default: velocity of the
                frame origin, world axes), ``pinocchio.LOCAL`` (frame axes) or
                ``pinocchio.WORLD`` (spatial velocity at the world origin).

        Raises:
            UnknownFrameError: Unknown frame.
            InvalidOptionError: ``reference`` is not a ``pinocchio.ReferenceFrame``.
        """
        if reference not in _REFERENCES:
            raise InvalidOptionError(
                "jacobian: reference must be pinocchio.LOCAL, WORLD or "
                f"LOCAL_WORLD_ALIGNED, got {reference!r}"
            )
        fid = self._frame(frame)
        ws = self._live()
        return np.array(pin.getFrameJacobian(self._robot.model, ws.data, fid, reference))

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (3,) in the world frame, metres (read-only)."""
        self._live()
        return self._com

    @property
    def com_jacobian(self) -> np.ndarray:
        """Centre-of-mass Jacobian (3, nv), world frame (read-only)."""
        self._live()
        return self._com_jacobian

    # ------------------------------------------------------------------ points
    def _joint_jacobian(self, joint: int) -> np.ndarray:
        J = self._joint_jacobians.get(joint)
        if J is None:
            ws = self._live()
            if joint == 0:
                J = np.zeros((6, self._robot.nv))
            else:
                J = pin.getJointJacobian(self._robot.model, ws.data, joint, pin.LOCAL_WORLD_ALIGNED)
            self._joint_jacobians[joint] = J
        return J

    def point_jacobian(self, frame: str, point: Any) -> np.ndarray:
        """Linear Jacobian (3, nv) of a world point rigidly attached to ``frame``'s body.

        ``J_p = J_v - [p - o]_x J_w`` with ``J_v, J_w`` Pinocchio's
        ``LOCAL_WORLD_ALIGNED`` joint Jacobian at the body's joint origin ``o``.

        Args:
            frame: Any frame (joint names are frames too) on the body.
            point: The point (3,) in the world frame, metres, at this configuration.

        Raises:
            UnknownFrameError: Unknown frame.
            InvalidGeometryError: ``point`` is not a finite (3,) vector.
        """
        p = as_vector(point, "point_jacobian: point", error=InvalidGeometryError, size=3)
        joint = self._robot.model.frames[self._frame(frame)].parentJoint
        ws = self._live()
        J = self._joint_jacobian(joint)
        r = p - ws.data.oMi[joint].translation if joint else p
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        return J[:3] - skew @ J[3:]

    def _row(self, joint: int, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """``n^T J_p`` for point ``p`` on joint ``joint``'s body, as ``[n, r x n] . J``."""
        if joint == 0:
            return np.zeros(self._robot.nv)
        J = self._joint_jacobian(joint)
        o = self._ws.data.oMi[joint].translation
        r0, r1, r2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
        f = np.array(
            [n[0], n[1], n[2], r1 * n[2] - r2 * n[1], r2 * n[0] - r0 * n[2], r0 * n[1] - r1 * n[0]]
        )
        return f @ J

    # ------------------------------------------------------------------ geometry
    def geometry_placement(self, name: str) -> pin.SE3:
        """Pose of collision geometry ``name`` in the world frame, a copy.

        Raises:
            UnknownFrameError: Unknown geometry name (close matches listed).
        """
        gid = self._robot.geometry_id(name)
        return pin.SE3(self._live().geometry_data.oMg[gid])

    def _geometry_centres(self) -> np.ndarray:
        if self._centres is None:
            ws = self._live()
            robot = self._robot
            centres = np.array([M.translation for M in ws.geometry_data.oMg]).reshape(-1, 3)
            local = robot._geom_centres
            for g in np.flatnonzero(np.abs(local).sum(axis=1) > 0.0):
                centres[g] = ws.geometry_data.oMg[int(g)].act(local[g])
            self._centres = centres
        return self._centres

    def _transform(self, g: int) -> coal.Transform3s:
        tf = self._ws.transforms[g]
        if g not in self._transform_ready:
            M = self._ws.geometry_data.oMg[g]
            tf.setTransform(M.rotation, M.translation)
            self._transform_ready.add(g)
        return tf

    def _bodies(self, bodies: Iterable[str] | None) -> np.ndarray:
        if bodies is None:
            return np.arange(len(self._robot.geometry_names))
        if isinstance(bodies, str):
            bodies = [bodies]
        return np.array([self._robot.geometry_id(b) for b in bodies], dtype=np.intp)

    def distances(
        self,
        obstacles: Obstacle | Sequence[Obstacle],
        *,
        max_distance: float = math.inf,
        bodies: Iterable[str] | None = None,
    ) -> list[DistancePair]:
        """Closest points between robot collision bodies and obstacles.

        Pairs whose bounding spheres are farther apart than ``max_distance``
        are skipped without calling coal; coal computes the rest (reusing one
        request/result and one transform per body across ticks).

        Args:
            obstacles: One obstacle or a sequence of them (poses read now).
            max_distance: Cut-off in metres; pairs farther apart are not
                returned. ``inf`` (default) returns every pair.
            bodies: Robot geometry names to test (default: all).

        Returns:
            One :class:`DistancePair` per (body, obstacle) pair within
            ``max_distance``, nearest first.

        Raises:
            InvalidGeometryError: An entry is not an obstacle, or ``max_distance`` is NaN.
            UnknownFrameError: Unknown body name.
        """
        if isinstance(obstacles, Obstacle):
            obstacles = [obstacles]
        obstacles = list(obstacles)
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, Obstacle):
                raise InvalidGeometryError(
                    f"distances: obstacles[{i}] is a {type(ob).__name__}, expected an "
                    "hqp.robots obstacle (Sphere, Box or Capsule)"
                )
        md = _check_max_distance(max_distance)
        idx = self._bodies(bodies)
        ws = self._live()
        robot = self._robot
        out: list[DistancePair] = []
        if len(idx) == 0 or not obstacles:
            return out
        centres = self._geometry_centres()[idx]
        radii = robot._geom_radii[idx]
        req, res = ws.request, ws.result
        shapes, joints, frames, names = (
            robot._geom_shapes,
            robot._geom_joint,
            robot._geom_frame,
            robot.geometry_names,
        )
        for ob in obstacles:
            tf_o, c_o = ob._snapshot()
            if math.isinf(md) and md > 0:
                candidates = idx
            else:
                gaps = np.linalg.norm(centres - c_o, axis=1) - radii - ob.bounding_radius
                candidates = idx[gaps <= md]
            for g in candidates:
                g = int(g)
                res.clear()
                coal.distance(shapes[g], self._transform(g), ob.shape, tf_o, req, res)
                d = float(res.min_distance)
                if d > md:
                    continue
                pa = np.array(res.getNearestPoint1())
                pb = np.array(res.getNearestPoint2())
                n = -np.array(res.normal)
                n /= np.linalg.norm(n)
                row = self._row(int(joints[g]), pa, n)
                out.append(
                    DistancePair(
                        names[g],
                        ob.name,
                        d,
                        _frozen(pa),
                        _frozen(pb),
                        _frozen(n),
                        _frozen(row),
                        frames[g],
                        None,
                    )
                )
        out.sort(key=lambda p: p.distance)
        return out

    def self_distances(self, *, max_distance: float = math.inf) -> list[DistancePair]:
        """Closest points of the robot's self-collision pairs.

        Uses the pairs in ``robot.self_collision_pairs`` (registered in the
        collision model) and ``pinocchio.computeDistance``, after the same
        bounding-sphere pre-filter as :meth:`distances`. For pair ``(a, b)``,
        ``body = a``, ``other = b``, ``normal`` points from ``b`` to ``a`` and
        ``jacobian = normal^T (J_a(point) - J_b(other_point))``.

        Args:
            max_distance: Cut-off in metres (default ``inf``: every pair).

        Returns:
            One :class:`DistancePair` per pair within ``max_distance``, nearest first.

        Raises:
            InvalidGeometryError: ``max_distance`` is NaN.
        """
        md = _check_max_distance(max_distance)
        ws = self._live()
        robot = self._robot
        pairs = robot._pair_index
        out: list[DistancePair] = []
        if len(pairs) == 0:
            return out
        if math.isinf(md) and md > 0:
            candidates = range(len(pairs))
        else:
            c = self._geometry_centres()
            r = robot._geom_radii
            gaps = (
                np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
                - r[pairs[:, 0]]
                - r[pairs[:, 1]]
            )
            candidates = np.flatnonzero(gaps <= md)
        gm, gd = robot.collision_model, ws.geometry_data
        joints, frames, names = robot._geom_joint, robot._geom_frame, robot.geometry_names
        for k in candidates:
            k = int(k)
            res = pin.computeDistance(gm, gd, k)
            d = float(res.min_distance)
            if d > md:
                continue
            a, b = int(pairs[k, 0]), int(pairs[k, 1])
            pa = np.array(res.getNearestPoint1())
            pb = np.array(res.getNearestPoint2())
            n = -np.array(res.normal)
            n /= np.linalg.norm(n)
            row = self._row(int(joints[a]), pa, n) - self._row(int(joints[b]), pb, n)
            out.append(
                DistancePair(
                    names[a],
                    names[b],
                    d,
                    _frozen(pa),
                    _frozen(pb),
                    _frozen(n),
                    _frozen(row),
                    frames[a],
                    frames[b],
                )
            )
        out.sort(key=lambda p: p.distance)
        return out

    # ------------------------------------------------------------------ contacts
    def contact_positions(self) -> np.ndarray:
        """World positions (k, 3) of every contact point of every foot, metres.

        Order: ``robot.foot_frames`` in order, each foot's points as in
        ``robot.contact_points`` (counter-clockwise). Empty (0, 3) for arms.
        """
        data = self._live().data
        rows = [
            data.oMf[self._frame(p)].translation
            for foot in self._robot.foot_frames
            for p in self._robot.contact_points.get(foot, ())
        ]
        return np.array(rows, dtype=float).reshape(-1, 3)

    def support_polygon(self) -> np.ndarray:
        """Convex hull (m, 2) of the contact points projected on the world x-y plane.

        Vertices are counter-clockwise, in metres. Meaningful when the feet
        are on the ground; empty (0, 2) for a robot without contact points.
        """
        pts = self.contact_positions()[:, :2]
        if len(pts) < 3:
            return pts.copy()
        hull = ConvexHull(pts)
        return pts[hull.vertices]

    def __repr__(self) -> str:
        stale = "" if self._ws.generation == self._generation else ", stale"
        return f"RobotState({self._robot.name!r}, nq={self._robot.nq}{stale})"
