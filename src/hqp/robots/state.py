"""The per-tick kinematic state of a robot, its dynamics, and typed distance results.

:meth:`hqp.robots.Robot.state` runs the kinematics once per control tick and
returns a :class:`RobotState`; every consumer (tasks, constraints, the viewer)
reads placements, Jacobians, the centre of mass and distances from it without
recomputing forward kinematics. Torque-level controllers also read the
dynamics from it (:meth:`RobotState.mass_matrix`,
:meth:`RobotState.nonlinear_effects`, :meth:`RobotState.frame_bias_acceleration`,
:meth:`RobotState.forward_dynamics`), computed by Pinocchio on a second
``Data`` so the tick's kinematics are never overwritten.

Frames and units: positions in metres in the world frame; Jacobians map the
velocity ``v`` (nv,) to world-frame quantities unless a ``reference`` says
otherwise; distances in metres, signed (negative when penetrating, as coal
reports).

Lifetime: a state reads its robot's Pinocchio workspace, which the next
``robot.state(...)`` overwrites; from then on every read of the old state
raises :class:`~hqp.robots.StaleStateError` instead of returning numbers of
the wrong configuration. Arrays a state returns are copies the caller owns,
or read-only arrays owned by the state (``q``, ``com``, ``com_jacobian``,
``mass_matrix()``, the fields of a :class:`DistancePair`), so they stay valid
after the next tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from hqp._checks import as_vector
from hqp.errors import InvalidGeometryError, InvalidOptionError, StaleStateError

from .distances import (
    DEFAULT_GUESS,
    DEFAULT_SUPPORT_GUESS,
    FAILED_QUERY,
    ZERO_VELOCITY,
    DistancePair,
    ObstacleWorld,
    PairArrays,
    bounding_pair,
    check_max_distance,
    distance_kernel_in_use,
    failed_query,
    recompute_failed,
    self_pair_rows,
    stack_witnesses,
    witnesses,
)
from .obstacles import STILL, Obstacle, check_obstacles

if TYPE_CHECKING:
    from .robot import Robot, _Workspace

__all__ = ["RobotState"]

_REFERENCES = (pin.LOCAL, pin.WORLD, pin.LOCAL_WORLD_ALIGNED)
#: The modes of :meth:`RobotState.frame_error` and their codes in the compiled kernel.
_FRAME_MODES = {"position": 0, "orientation": 1, "pose": 2}


_MISSING = object()
_STILL_TERMS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _still_terms(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Read-only zeros ``(V (k, 3), n_oᵀ v_o (k,))`` of ``k`` pairs with still obstacles."""
    terms = _STILL_TERMS.get(k)
    if terms is None:
        V, approach = np.zeros((k, 3)), np.zeros(k)
        V.setflags(write=False)
        approach.setflags(write=False)
        terms = _STILL_TERMS[k] = (V, approach)
    return terms


class RobotState:
    """Kinematics of one robot at one configuration (see the module docstring).

    Do not build directly: call :meth:`hqp.robots.Robot.state`.
    """

    __slots__ = (
        "_H",
        "_J",
        "_centres",
        "_com",
        "_com_jacobian",
        "_generation",
        "_geometry_ready",
        "_memo",
        "_oMg",
        "_q",
        "_robot",
        "_transform_ready",
        "_ws",
    )

    def __init__(self, robot: Robot, workspace: _Workspace, q: np.ndarray) -> None:
        self._robot = robot
        self._ws = workspace
        self._generation = workspace.generation
        self._q = q
        self._com: np.ndarray | None = None
        self._com_jacobian: np.ndarray | None = None
        self._geometry_ready = False
        self._J: np.ndarray | None = None
        self._centres: np.ndarray | None = None
        self._oMg: list[pin.SE3] | None = None
        self._transform_ready: set[int] = set()
        self._H: np.ndarray | None = None
        self._memo: dict[Any, Any] = {}

    # ------------------------------------------------------------------ basics
    def _live(self) -> _Workspace:
        ws = self._ws
        if ws.generation != self._generation:
            raise StaleStateError(
                f"this {self._robot.name} state is stale: robot.state() was called since "
                "(each robot keeps one workspace; use robot.clone() to keep two states)"
            )
        return ws

    def memo(self, key: Any, compute: Callable[[], Any]) -> Any:
        """``compute()``, computed once per state and key.

        Lets several readers of one tick share a result (a collision limit's
        close pairs feed its rows, its escape rows and its report) without
        keeping per-tick state in the readers.
        """
        self._live()
        try:
            return self._memo[key]
        except KeyError:
            value = self._memo[key] = compute()
            return value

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
        ``oMi``, ``oMf`` and ``J`` (joint Jacobians) are filled; ``com[0]`` and
        ``Jcom`` once :attr:`com` or :attr:`com_jacobian` has been read.
        """
        return self._live().data

    @property
    def geometry_data(self) -> pin.GeometryData:
        """Pinocchio geometry data with this tick's collision placements (``oMg``)."""
        return self._geometry()

    def _geometry(self) -> pin.GeometryData:
        """The workspace's geometry data, its placements updated from this state once."""
        ws = self._live()
        if not self._geometry_ready:
            robot = self._robot
            pin.updateGeometryPlacements(
                robot.model, ws.data, robot.collision_model, ws.geometry_data
            )
            self._geometry_ready = True
        return ws.geometry_data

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

    def frame_error(
        self, frame: str, target: pin.SE3, *, mode: str = "pose"
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Error ``e`` of ``frame`` towards ``target`` (``world_T_target``) and ``J = −∂e/∂q``.

        Desired minus actual, with ``T = world_T_frame``:

        - ``"position"``: ``e = p* − p`` (3,), metres, world axes;
          ``J = J_v`` (3, nv), the origin's linear Jacobian, ``LOCAL_WORLD_ALIGNED``.
        - ``"orientation"``: ``e = −log₃(R*ᵀ R)`` (3,), radians, frame axes;
          ``J = Jlog₃(R*ᵀ R) J_ω`` with ``J_ω`` in ``LOCAL``.
        - ``"pose"``: ``e = −log₆(T*⁻¹ T) = [v; ω]`` (6,), frame axes;
          ``J = Jlog₆(T*⁻¹ T) J`` with ``J`` in ``LOCAL``.

        One call of the robots layer's compiled kernel when it is in use
        (:func:`hqp.robots.distances.distance_kernel_status`), else the same
        Pinocchio calls from Python; both give the same numbers to round-off.

        Raises:
            UnknownFrameError: Unknown frame.
            InvalidOptionError: ``mode`` is not one of the three, or ``target``
                is not a ``pinocchio.SE3``.
        """
        code = _FRAME_MODES.get(mode) if isinstance(mode, str) else None
        if code is None:
            raise InvalidOptionError(
                f"frame_error: mode must be one of {list(_FRAME_MODES)}, got {mode!r}"
            )
        if not isinstance(target, pin.SE3):
            raise InvalidOptionError(
                f"frame_error: target must be a pinocchio.SE3, got {type(target).__name__}"
            )
        return self._frame_error(self._frame(frame), target, code)

    def _frame_error(
        self, fid: int, target: pin.SE3, code: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`frame_error` of a frame index and a mode code (0, 1, 2) checked by the caller."""
        ws = self._live()
        kernel = distance_kernel_in_use()
        if kernel is None:
            return self._frame_error_python(ws.data, fid, target, code)
        m = 6 if code == 2 else 3
        e = np.empty(m)
        J = np.empty((m, self._robot.model.nv))
        kernel.frame_rows(self._robot.model, ws.data, fid, code, target, e, J)  # type: ignore[attr-defined]
        return e, J

    def _frame_error_python(
        self, data: pin.Data, fid: int, target: pin.SE3, code: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The numpy reference of the compiled ``frame_rows`` (the same Pinocchio calls)."""
        model = self._robot.model
        if code == 0:
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            return np.asarray(target.translation - data.oMf[fid].translation), J
        J_local = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        T = data.oMf[fid]
        if code == 1:
            R_err = target.rotation.T @ T.rotation
            return -pin.log3(R_err), pin.Jlog3(R_err) @ J_local[3:]
        T_err = target.actInv(T)
        return -pin.log6(T_err).vector, pin.Jlog6(T_err) @ J_local

    def _com_terms(self) -> None:
        data = self._live().data
        J = np.array(pin.jacobianCenterOfMass(self._robot.model, data, True), dtype=float)
        c = np.array(data.com[0], dtype=float)
        J.setflags(write=False)
        c.setflags(write=False)
        self._com, self._com_jacobian = c, J

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (3,) in the world frame, metres (read-only)."""
        if self._com is None:
            self._com_terms()
        else:
            self._live()
        return self._com

    @property
    def com_jacobian(self) -> np.ndarray:
        """Centre-of-mass Jacobian (3, nv), world frame (read-only)."""
        if self._com_jacobian is None:
            self._com_terms()
        else:
            self._live()
        return self._com_jacobian

    # ------------------------------------------------------------------ dynamics
    # Every query below runs Pinocchio on the workspace's second Data
    # (``dynamics_data``): the tick's kinematics in :attr:`data` (placements,
    # Jacobians, the centre of mass) stay as ``robot.state(q)`` left them.
    def _dynamics_data(self) -> pin.Data:
        return self._live().dynamics_data

    def _velocity(self, v: Any, what: str = "v") -> np.ndarray:
        return self._robot.check_velocity(v, what)

    def mass_matrix(self) -> np.ndarray:
        """Joint-space inertia matrix ``H(q)`` (nv, nv), read-only, computed once per state.

        ``pinocchio.crba`` at :attr:`q` (armature included, as Pinocchio adds
        it), its upper triangle mirrored so ``H`` is exactly symmetric; it is
        positive definite. Units: kg·m² for revolute joints, kg for prismatic
        ones and the base translation (mixed entries kg·m). Kinetic energy is
        ``½ vᵀ H v``.
        """
        if self._H is None:
            data = self._dynamics_data()
            M = np.array(pin.crba(self._robot.model, data, self._q), dtype=float)
            H = np.triu(M) + np.triu(M, 1).T
            H.setflags(write=False)
            self._H = H
        else:
            self._live()
        return self._H

    def nonlinear_effects(self, v: Any) -> np.ndarray:
        """``h(q, v) + g(q)`` (nv,): Coriolis, centrifugal and gravity torques (N·m or N).

        ``pinocchio.nonLinearEffects``: the torque that gives zero joint
        acceleration at velocity ``v``, i.e. ``H q̈ + h + g = τ`` with ``q̈ = 0``.
        Gravity is the model's (``model.gravity``, world frame, −9.81 m/s² along z).

        Args:
            v: Joint velocity (nv,), rad/s or m/s (free-flyer: base frame).

        Raises:
            InvalidConfigurationError: ``v`` of the wrong size or not finite.
        """
        v = self._velocity(v)
        data = self._dynamics_data()
        return np.array(pin.nonLinearEffects(self._robot.model, data, self._q, v), dtype=float)

    def gravity_torque(self) -> np.ndarray:
        """``g(q)`` (nv,), the torque that holds the robot still (N·m or N).

        ``pinocchio.computeGeneralizedGravity``; equals
        :meth:`nonlinear_effects` at ``v = 0``.
        """
        data = self._dynamics_data()
        return np.array(
            pin.computeGeneralizedGravity(self._robot.model, data, self._q), dtype=float
        )

    def frame_bias_acceleration(
        self, frame: str, v: Any, reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
    ) -> np.ndarray:
        """``J̇ q̇`` (6,) of ``frame``: its acceleration at zero joint acceleration.

        Rows ``[linear; angular]`` matching :meth:`jacobian` with the same
        ``reference``, so that ``d/dt (J v) = J q̈ + J̇ q̇``. Second-order
        forward kinematics (``pinocchio.forwardKinematics(q, v, 0)``), then:

        - ``LOCAL_WORLD_ALIGNED`` (default): ``getFrameClassicalAcceleration``,
          the acceleration of the frame origin (m/s²) and the angular
          acceleration (rad/s²), world axes;
        - ``LOCAL``, ``WORLD``: ``getFrameAcceleration``, the derivative of the
          spatial velocity in the frame's axes / at the world origin.

        Args:
            frame: Frame name.
            v: Joint velocity (nv,), rad/s or m/s.
            reference: A ``pinocchio.ReferenceFrame``.

        Raises:
            UnknownFrameError: Unknown frame.
            InvalidConfigurationError: ``v`` of the wrong size or not finite.
            InvalidOptionError: ``reference`` is not a ``pinocchio.ReferenceFrame``.
        """
        if reference not in _REFERENCES:
            raise InvalidOptionError(
                "frame_bias_acceleration: reference must be pinocchio.LOCAL, WORLD or "
                f"LOCAL_WORLD_ALIGNED, got {reference!r}"
            )
        fid = self._frame(frame)
        v = self._velocity(v)
        model, data = self._robot.model, self._dynamics_data()
        pin.forwardKinematics(model, data, self._q, v, np.zeros(model.nv))
        if reference == pin.LOCAL_WORLD_ALIGNED:
            a = pin.getFrameClassicalAcceleration(model, data, fid, reference)
        else:
            a = pin.getFrameAcceleration(model, data, fid, reference)
        return np.array(a.vector, dtype=float)

    def forward_dynamics(self, v: Any, tau: Any) -> np.ndarray:
        """Joint acceleration ``q̈ = H⁻¹(τ − h − g)`` (nv,), rad/s² or m/s².

        ``pinocchio.aba`` (articulated-body algorithm, no explicit ``H``).
        External forces enter as a joint torque added to ``tau``
        (e.g. ``J_oᵀ F_o`` for a force ``F_o`` at a point with linear Jacobian
        ``J_o``, see :meth:`point_jacobian`).

        Args:
            v: Joint velocity (nv,), rad/s or m/s.
            tau: Joint torque (nv,), N·m or N (free-flyer rows: a base wrench,
                usually zero).

        Raises:
            InvalidConfigurationError: ``v`` or ``tau`` of the wrong size or not finite.
        """
        v = self._velocity(v)
        tau = self._velocity(tau, "tau")
        data = self._dynamics_data()
        return np.array(pin.aba(self._robot.model, data, self._q, v, tau), dtype=float)

    # ------------------------------------------------------------------ points
    def _world_jacobian(self) -> np.ndarray:
        """Pinocchio's ``data.J`` (6, nv): every joint's motion, WORLD convention."""
        if self._J is None:
            J = np.array(self._live().data.J, dtype=float)
            J.setflags(write=False)
            self._J = J
        return self._J

    def point_jacobian(self, frame_or_joint: str, point_world: Any) -> np.ndarray:
        """Linear Jacobian (3, nv) of a world point rigidly attached to a body.

        From Pinocchio's joint Jacobians ``data.J`` (WORLD convention: linear
        part ``J_v`` is the velocity of the body point at the world origin,
        ``J_w`` the angular velocity): ``J_p = (J_v - [p]_x J_w)`` restricted to
        the joints that support the body. Equals
        ``pinocchio.getFrameJacobian(..., LOCAL_WORLD_ALIGNED)[:3]`` of a frame
        placed at ``p``.

        Args:
            frame_or_joint: A frame on the body, or the name of its joint (every
                joint is also a Pinocchio frame).
            point_world: The point (3,) in the world frame, metres, at this
                configuration.

        Raises:
            UnknownFrameError: Unknown frame or joint name.
            InvalidGeometryError: ``point_world`` is not a finite (3,) vector.
        """
        p = as_vector(
            point_world, "point_jacobian: point_world", error=InvalidGeometryError, size=3
        )
        joint = self._robot.model.frames[self._frame(frame_or_joint)].parentJoint
        self._live()
        J = self._world_jacobian()
        skew = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        return (J[:3] - skew @ J[3:]) * self._robot.joint_support[joint]

    def _rows(
        self,
        joints: np.ndarray,
        points: np.ndarray,
        normals: np.ndarray,
    ) -> np.ndarray:
        """Rows ``n_k^T J_{p_k}`` (K, nv) for points ``p_k`` on the bodies of ``joints``.

        ``n^T (v + w x p) = [n; p x n]^T [v; w]`` with ``[v; w]`` a column of
        ``data.J``: one (K, 6) @ (6, nv) product, masked by each body's support.
        """
        p, n = points, normals
        F = np.empty((len(p), 6))
        F[:, :3] = n
        F[:, 3] = p[:, 1] * n[:, 2] - p[:, 2] * n[:, 1]  # p x n (np.cross is slow)
        F[:, 4] = p[:, 2] * n[:, 0] - p[:, 0] * n[:, 2]
        F[:, 5] = p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]
        return (F @ self._world_jacobian()) * self._robot.joint_support[joints]

    # ------------------------------------------------------------------ geometry
    def geometry_placement(self, name: str) -> pin.SE3:
        """Pose of collision geometry ``name`` in the world frame, a copy.

        Raises:
            UnknownFrameError: Unknown geometry name (close matches listed).
        """
        gid = self._robot.geometry_id(name)
        return pin.SE3(self._geometry().oMg[gid])

    def _placements(self) -> list[pin.SE3]:
        """World placements of the collision objects, read from Pinocchio once per state."""
        if self._oMg is None:
            self._oMg = list(self._geometry().oMg)
        return self._oMg

    def _geometry_centres(self) -> np.ndarray:
        """World centres (G, 3) of the collision objects' bounding spheres."""
        if self._centres is None:
            bodies = self._robot.bodies
            oMg = self._placements()
            centres = np.array([M.translation for M in oMg]).reshape(-1, 3)
            for g in bodies.offset:
                centres[g] = oMg[g].act(bodies.local_centres[g])
            self._centres = centres
        return self._centres

    def _transform(self, g: int) -> coal.Transform3s:
        """The workspace's coal transform of object ``g``, set from this state once."""
        tf = self._ws.transforms[g]
        if g not in self._transform_ready:
            M = self._placements()[g]
            tf.setTransform(M.rotation, M.translation)
            self._transform_ready.add(g)
        return tf

    def _bodies(self, bodies: Iterable[str] | None) -> np.ndarray:
        if bodies is None:
            return self._robot.bodies.all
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
        are skipped without calling coal; coal computes the rest (one request,
        result and transform per body reused across ticks; explicit GJK
        tolerance, see :mod:`hqp.robots.distances`).

        Args:
            obstacles: One obstacle or a sequence of them (poses and velocities read now).
            max_distance: Cut-off in metres; pairs farther apart are not
                returned. ``inf`` (default) returns every pair.
            bodies: Robot geometry names to test (default: all).

        Returns:
            One :class:`~hqp.robots.DistancePair` per (body, obstacle) pair
            within ``max_distance``, nearest first.

        Raises:
            InvalidGeometryError: An entry is not an obstacle, or ``max_distance`` is NaN.
            UnknownFrameError: Unknown body name.
        """
        if isinstance(obstacles, Obstacle):
            obstacles = [obstacles]
        obstacles = check_obstacles(obstacles, "distances")
        md = check_max_distance(max_distance)
        idx = self._bodies(bodies)
        self._live()
        out: list[DistancePair] = []
        if len(idx) == 0 or not obstacles:
            return out
        arrays = self._distance_arrays(obstacles, md, idx)
        if arrays is None:
            return out
        index = self._robot.bodies
        names, frames = index.names, index.frames
        body_list, obstacle_list = arrays.body.tolist(), arrays.other.tolist()
        velocities = arrays.other_velocity
        moving = velocities.any(axis=1).tolist()
        for i in np.argsort(arrays.distance, kind="stable").tolist():
            g, o = body_list[i], obstacle_list[i]
            out.append(
                DistancePair(
                    names[g],
                    obstacles[o].name,
                    float(arrays.distance[i]),
                    arrays.point[i],
                    arrays.other_point[i],
                    arrays.normal[i],
                    arrays.jacobian[i],
                    frames[g],
                    None,
                    velocities[i] if moving[i] else ZERO_VELOCITY,
                )
            )
        return out

    def distance_arrays(
        self,
        obstacles: Sequence[Obstacle],
        *,
        max_distance: float = math.inf,
        bodies: Iterable[str] | None = None,
    ) -> PairArrays | None:
        """The pairs of :meth:`distances` as arrays, for building rows (no per-pair objects).

        Computed once per state and arguments. Rows are in pair order (body
        by body, obstacles in the order given), not nearest first.

        Returns:
            A :class:`~hqp.robots.distances.PairArrays`, or ``None`` when no pair
            is within ``max_distance``.

        Raises:
            InvalidGeometryError: An entry is not an obstacle, or ``max_distance`` is NaN.
            UnknownFrameError: Unknown body name.
        """
        obstacles = check_obstacles(obstacles, "distance_arrays")
        md = check_max_distance(max_distance)
        return self._memo_distance_arrays(obstacles, md, None if bodies is None else tuple(bodies))

    def _memo_distance_arrays(
        self, obstacles: tuple[Obstacle, ...], md: float, bodies: tuple[str, ...] | None
    ) -> PairArrays | None:
        """:meth:`distance_arrays` of checked arguments (a limit's own), once per state."""
        key = ("distance arrays", *map(id, obstacles), md, bodies)
        memo = self._memo
        self._live()
        value = memo.get(key, _MISSING)  # a miss every tick: no KeyError raised and caught
        if value is _MISSING:
            value = memo[key] = self._distance_arrays(obstacles, md, self._bodies(bodies))
        return value

    def _distance_arrays(
        self, obstacles: Sequence[Obstacle], md: float, idx: np.ndarray
    ) -> PairArrays | None:
        ws = self._live()
        if len(idx) == 0 or not obstacles:
            return None
        index = self._robot.bodies
        # Each obstacle's (transform, centre, pose, twist), committed together.
        posed = [ob._posed for ob in obstacles]
        m = len(obstacles)
        world = self._world(ws, obstacles if isinstance(obstacles, tuple) else tuple(obstacles))
        # Candidate pairs, index body * m + obstacle. Computing every pair in C++
        # costs less than sorting them out in Python, up to PREFILTER_PAIRS (the
        # compiled kernel: PREFILTER_PAIRS_COMPILED, ~0.1 µs a pair against ~60 µs
        # for the filter); past that, bounding spheres (centre gap minus radii, a
        # lower bound of the distance) drop the far ones first. Either way the
        # pairs kept are those within md.
        prefilter = (
            self.PREFILTER_PAIRS
            if distance_kernel_in_use() is None
            else self.PREFILTER_PAIRS_COMPILED
        )
        if len(idx) * m > prefilter and not (math.isinf(md) and md > 0):
            m_centres = np.array([p[1] for p in posed])
            centres = self._geometry_centres()[idx]
            diff = centres[:, None, :] - m_centres[None, :, :]
            limit = (
                index.radii[idx][:, None]
                + np.array([ob.bounding_radius for ob in obstacles])[None, :]
                + md
            )
            near = ((diff * diff).sum(axis=2) <= limit * limit) & (limit >= 0.0)
            pairs = (idx[:, None] * m + np.arange(m)[None, :])[near]
        elif len(idx) == len(index):
            pairs = world.all_pairs
        else:
            pairs = (idx[:, None] * m + np.arange(m)[None, :]).ravel()
        if pairs.size == 0:
            return None
        found = world.rows(
            self._robot.model,
            ws.data,
            [p[2] for p in posed],
            pairs,
            md,
            index.local_centres,
            index.radii,
        )
        if found is None:  # the numpy reference
            snapshots = [(p[2], p[1], p[3]) for p in posed]
            found = self._distance_arrays_python(world, snapshots, pairs, md)
        if found is None or found[2].size == 0:
            return None
        body_of, obstacle_of, d, P, Q, N, rows = found
        K = d.size
        moving = [o for o, p in enumerate(posed) if p[3] is not STILL]
        if not moving:  # every pair's V and n_oᵀ v_o are zero: shared read-only zeros
            V, approach = _still_terms(K)
        else:
            # The velocity of each obstacle's closest point: v + ω × (p − o).
            V = np.zeros((K, 3))
            for o in moving:
                _, centre_o, _, twist = posed[o]
                sel = obstacle_of == o
                V[sel] = twist[:3] + np.cross(twist[3:], Q[sel] - centre_o)
            approach = np.einsum("ij,ij->i", N, V)
            V.setflags(write=False)
            approach.setflags(write=False)
        if not d.flags.writeable:  # the kernel's read-only views
            return PairArrays(body_of, obstacle_of, d, P, Q, N, rows, V, approach)
        for a in (d, body_of, obstacle_of, P, Q, N, rows):
            a.setflags(write=False)
        return PairArrays(body_of, obstacle_of, d, P, Q, N, rows, V, approach)

    def _distance_arrays_python(
        self,
        world: ObstacleWorld,
        snapshots: list[tuple[pin.SE3, np.ndarray, np.ndarray]],
        pairs: np.ndarray,
        md: float,
    ) -> tuple[np.ndarray, ...] | None:
        """The numpy reference of the compiled kernel (:meth:`ObstacleWorld.rows`).

        Distances through ``pinocchio.computeDistances``, coal's results read
        back pair by pair; ``(body, obstacle, d, P, Q, N, rows)`` of the pairs
        within md, or ``None``.
        """
        ws = self._live()
        index = self._robot.bodies
        m = len(snapshots)
        world.compute(self._robot.model, ws.data, [M for M, _, _ in snapshots], pairs)
        results = world.results
        computed = [results[k] for k in pairs.tolist()]
        d_all = np.array([res.min_distance for res in computed])
        # Pairs coal gave up on: again at looser EPA tolerances, else bounding spheres.
        lost: dict[int, tuple] = {}
        for i in np.flatnonzero(~(np.abs(d_all) < FAILED_QUERY)).tolist():
            k = int(pairs[i])
            if recompute_failed(world.model, world.data, k):
                d_all[i] = results[k].min_distance
                continue
            body, o = divmod(k, m)
            lost[i] = bounding_pair(
                self._geometry_centres()[body],
                float(index.radii[body]),
                snapshots[o][1],
                world.obstacles[o].bounding_radius,
            )
            d_all[i] = lost[i][0]
        keep = d_all <= md
        if not keep.any():
            return None
        close = pairs[keep]
        kept = np.flatnonzero(keep).tolist()
        if close.size < len(computed):
            computed = [computed[i] for i in kept]
        # One array per quantity from a list (a row-by-row copy costs more).
        P = np.array([res.getNearestPoint1() for res in computed])
        Q = np.array([res.getNearestPoint2() for res in computed])
        N = np.array([res.normal for res in computed])
        np.negative(N, out=N)  # coal's normal points from body (o1) to obstacle (o2)
        for row, i in enumerate(kept):
            if i in lost:
                _, P[row], Q[row], N[row] = lost[i]
        body_of, obstacle_of = close // m, close % m

        def fallback(bad: np.ndarray) -> list[np.ndarray]:
            centres = self._geometry_centres()
            return [centres[body_of[i]] - snapshots[obstacle_of[i]][1] for i in bad]

        P, Q, N = witnesses(P, Q, N, fallback)
        rows = self._rows(index.joints[body_of], P, N)
        rows.setflags(write=False)
        return body_of, obstacle_of, d_all[keep], P, Q, N, rows

    #: Past this many (body, obstacle) pairs, bounding spheres prefilter them.
    PREFILTER_PAIRS = 64
    #: The same with the compiled distance kernel (its pairs cost ~0.1 µs each).
    PREFILTER_PAIRS_COMPILED = 2048

    #: Obstacle worlds a workspace keeps (one per obstacle list in use).
    MAX_WORLDS = 8

    def _world(self, ws: _Workspace, obstacles: tuple[Obstacle, ...]) -> ObstacleWorld:
        """The workspace's geometry model for this obstacle list, built on first use."""
        worlds = ws.worlds
        if worlds and worlds[0].obstacles is obstacles:
            return worlds[0]
        for i, world in enumerate(worlds):
            if world.matches(obstacles):
                if i:
                    ws.worlds.insert(0, ws.worlds.pop(i))
                return world
        world = ObstacleWorld(self._robot.collision_model, tuple(obstacles))
        ws.worlds.insert(0, world)
        del ws.worlds[self.MAX_WORLDS :]
        return world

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
            One :class:`~hqp.robots.DistancePair` per pair within
            ``max_distance``, nearest first.

        Raises:
            InvalidGeometryError: ``max_distance`` is NaN.
        """
        md = check_max_distance(max_distance)
        self._live()
        index = self._robot.bodies
        out: list[DistancePair] = []
        found = self._self_arrays(md)
        if found is None:
            return out
        a_idx, b_idx, found_d, P, Q, N, rows = found
        a_list, b_list = a_idx.tolist(), b_idx.tolist()
        d_list = found_d.tolist()
        for i in np.argsort(found_d, kind="stable").tolist():
            a, b = a_list[i], b_list[i]
            out.append(
                DistancePair(
                    index.names[a],
                    index.names[b],
                    d_list[i],
                    P[i],
                    Q[i],
                    N[i],
                    rows[i],
                    index.frames[a],
                    index.frames[b],
                    ZERO_VELOCITY,
                )
            )
        return out

    def _self_arrays(self, md: float) -> tuple[np.ndarray, ...] | None:
        """``(a, b, d, P, Q, N, rows)`` of the self pairs within ``md``, in pair order, or ``None``.

        Computed once per state and cut-off (the self-collision limit's rows
        and report, and :meth:`self_distances`, share it).
        """
        return self.memo(("self arrays", md), lambda: self._compute_self_arrays(md))

    def _compute_self_arrays(self, md: float) -> tuple[np.ndarray, ...] | None:
        index = self._robot.bodies
        pairs = index.pairs
        if len(pairs) == 0:
            return None
        c = self._geometry_centres()
        if math.isinf(md) and md > 0:
            candidates: Iterable[int] = range(len(pairs))
        else:
            r = index.radii
            gaps = (
                np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
                - r[pairs[:, 0]]
                - r[pairs[:, 1]]
            )
            candidates = np.flatnonzero(gaps <= md).tolist()
        gm, gd = self._robot.collision_model, self._geometry()
        compiled = self_pair_rows(
            self._robot.model,
            self._ws.data,
            gm,
            gd,
            np.asarray(list(candidates), dtype=np.intp),
            md,
            c,
            index.radii,
        )
        if compiled is None:
            return self._self_distances_python(gm, gd, candidates, md, c)
        if compiled[2].size == 0:
            return None
        return compiled  # read-only views

    def _self_distances_python(
        self,
        gm: pin.GeometryModel,
        gd: pin.GeometryData,
        candidates: Iterable[int],
        md: float,
        c: np.ndarray,
    ) -> tuple[np.ndarray, ...] | None:
        """The numpy reference of the compiled self pairs (:func:`~.distances.self_pair_rows`)."""
        index = self._robot.bodies
        pairs = index.pairs
        requests = self._ws.self_requests
        candidates = list(candidates)
        for k in candidates:  # from coal's default guess, not the last query's (see ObstacleWorld)
            requests[k].cached_gjk_guess = DEFAULT_GUESS
            requests[k].cached_support_func_guess = DEFAULT_SUPPORT_GUESS
        found_d: list[float] = []
        found_k: list[int] = []
        triples: list[np.ndarray] = []
        for k in candidates:
            result = pin.computeDistance(gm, gd, k)
            if failed_query(result):
                if recompute_failed(gm, gd, k):
                    result = gd.distanceResults[k]
                else:
                    # coal failed at every tolerance: the bounding spheres' lower bound.
                    a, b = pairs[k]
                    d, p, p_other, n = bounding_pair(c[a], index.radii[a], c[b], index.radii[b])
                    if d <= md:
                        found_d.append(d)
                        found_k.append(k)
                        triples += (p, p_other, -n)  # stack_witnesses flips coal's normal
                    continue
            d = result.min_distance
            if d > md:
                continue
            found_d.append(d)
            found_k.append(k)
            triples += (
                result.getNearestPoint1(),
                result.getNearestPoint2(),
                np.array(result.normal),
            )
        if not found_d:
            return None
        a_idx = pairs[found_k, 0]
        b_idx = pairs[found_k, 1]
        P, Q, N = stack_witnesses(triples, list(c[a_idx] - c[b_idx]))
        rows = self._rows(index.joints[a_idx], P, N) - self._rows(index.joints[b_idx], Q, N)
        rows.setflags(write=False)
        d = np.array(found_d)
        for a in (a_idx, b_idx, d):
            a.setflags(write=False)
        return a_idx, b_idx, d, P, Q, N, rows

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
