"""The :class:`Robot` object: a Pinocchio model, its geometry, limits and frames.

Conventions (all of :mod:`hqp.robots`):

* Lengths in metres, angles in radians, velocities in rad/s or m/s.
* ``q`` has ``nq`` entries (Pinocchio's configuration: a free-flyer base is
  ``[x, y, z, qx, qy, qz, qw]``), velocities have ``nv`` entries (a free-flyer
  base is ``[v_local, omega_local]``, Pinocchio's tangent space).
* The world frame is Pinocchio's ``universe``; z is up for the Panda robots and
  the humanoid, and the planar arm moves in the world x-y plane.

Threading: a robot owns one Pinocchio ``Data``/``GeometryData`` workspace that
:meth:`Robot.state` overwrites. One robot object belongs to one control loop
(one thread). For a second thread, or to keep two states alive at once, use
:meth:`Robot.clone`, which shares the (read-only) models and has its own
workspace.
"""

from __future__ import annotations

import difflib
import math
import threading
from collections.abc import Callable, Iterable, Mapping
from types import MappingProxyType
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hqp._checks import as_vector, readonly
from hqp.errors import InvalidConfigurationError, UnknownFrameError

from .distances import (
    CollisionBodies,
    ObstacleWorld,
    configure_geometry_data,
    distance_request,
)
from .state import RobotState

__all__ = ["Robot"]

_BIG = 1e300  # Pinocchio stores "no limit" as +-max double
#: A unit-norm block of q (quaternion, (cos, sin)) may be off by this much.
UNIT_NORM_TOLERANCE = 1e-6

#: Joint models whose configuration has a unit-norm block: shortname -> (offset, size).
_UNIT_BLOCKS = {
    "JointModelFreeFlyer": (3, 4),  # [x, y, z, qx, qy, qz, qw]
    "JointModelSpherical": (0, 4),  # quaternion
    "JointModelPlanar": (2, 2),  # [x, y, cos, sin]
    "JointModelRUBX": (0, 2),  # continuous revolute joints: (cos, sin)
    "JointModelRUBY": (0, 2),
    "JointModelRUBZ": (0, 2),
    "JointModelRevoluteUnboundedUnaligned": (0, 2),
}


def _unit_blocks(model: pin.Model) -> tuple[tuple[int, int, str], ...]:
    """``(start, size, joint name)`` of every unit-norm block of ``q``."""
    out = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        block = _UNIT_BLOCKS.get(joint.shortname())
        if block is not None:
            out.append((joint.idx_q + block[0], block[1], model.names[j]))
    return tuple(out)


def _limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position bounds (nq,) and the mask of coordinates that are real joint limits."""
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    limited = np.zeros(model.nq, dtype=bool)
    for joint in list(model.joints)[1:]:
        iq, nq, nv = joint.idx_q, joint.nq, joint.nv
        kind = joint.shortname()
        if nq == nv:
            lo, hi = lower[iq : iq + nq], upper[iq : iq + nq]
            lo[lo <= -_BIG] = -math.inf
            hi[hi >= _BIG] = math.inf
            limited[iq : iq + nq] = np.isfinite(lo) & np.isfinite(hi)
        elif kind == "JointModelFreeFlyer":
            lower[iq : iq + 3], upper[iq : iq + 3] = -math.inf, math.inf
            lower[iq + 3 : iq + 7], upper[iq + 3 : iq + 7] = -1.0, 1.0
        elif kind == "JointModelPlanar":
            lower[iq : iq + 2], upper[iq : iq + 2] = -math.inf, math.inf
            lower[iq + 2 : iq + 4], upper[iq + 2 : iq + 4] = -1.0, 1.0
        else:  # unit-norm parametrisations: spherical quaternion, continuous (cos, sin)
            lower[iq : iq + nq], upper[iq : iq + nq] = -1.0, 1.0
    return lower, upper, limited


def _is_vector_space(model: pin.Model) -> bool:
    """Whether ``pinocchio.integrate(model, q, v)`` is ``q + v`` (see ``Robot.vector_space``).

    Every joint must have as many coordinates as velocities; confirmed once on
    a configuration and a velocity, in case a joint type keeps ``nq == nv``
    without being a vector space.
    """
    if model.nq != model.nv or any(j.nq != j.nv for j in model.joints[1:]):
        return False
    q = pin.neutral(model)
    v = 0.25 + 0.5 * np.arange(model.nv) / max(model.nv, 1)
    return bool(np.array_equal(pin.integrate(model, q, v), q + v))


def _joint_dofs(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity indices of the joints (the floating base excluded) and their position bounds.

    Returns:
        ``(idx_v, idx_q, bounded)``: for every joint velocity but a free-flyer
        or planar base's, its index in ``v``; the index in ``q`` of its
        position when the joint has one scalar coordinate (revolute,
        prismatic), else -1 (continuous joints: (cos, sin)); and whether that
        coordinate has finite limits.
    """
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    idx_v, idx_q, bounded = [], [], []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.shortname() in ("JointModelFreeFlyer", "JointModelPlanar") and j == 1:
            continue  # a floating base: not a joint of the robot's own
        for k in range(joint.nv):
            idx_v.append(joint.idx_v + k)
            if joint.nq == joint.nv:
                iq = joint.idx_q + k
                idx_q.append(iq)
                bounded.append(bool(-_BIG < lower[iq] and upper[iq] < _BIG))
            else:
                idx_q.append(-1)
                bounded.append(False)
    return (
        np.array(idx_v, dtype=np.intp),
        np.array(idx_q, dtype=np.intp),
        np.array(bounded, dtype=bool),
    )


class _Workspace:
    """Per-robot-object scratch: Pinocchio data, coal request/result, transforms.

    ``dynamics_data`` is a second Pinocchio ``Data`` for the dynamics queries
    of :class:`RobotState` (``crba``, ``nonLinearEffects``, ``aba``, second-order
    kinematics), so they never overwrite the tick's kinematics in ``data``.
    """

    __slots__ = (
        "data",
        "dynamics_data",
        "generation",
        "geometry_data",
        "request",
        "result",
        "self_requests",
        "transforms",
        "worlds",
    )

    def __init__(self, model: pin.Model, collision_model: pin.GeometryModel) -> None:
        self.data = model.createData()
        self.dynamics_data = model.createData()
        self.geometry_data = pin.GeometryData(collision_model)
        configure_geometry_data(self.geometry_data)
        self.self_requests = list(self.geometry_data.distanceRequests)
        self.request = distance_request()
        self.result = coal.DistanceResult()
        self.transforms = [coal.Transform3s() for _ in collision_model.geometryObjects]
        self.worlds: list[ObstacleWorld] = []  # most recent first
        self.generation = 0


class Robot:
    """A robot model with its collision/visual geometry, limits and named frames.

    Build one with :func:`hqp.robots.load` or :func:`hqp.robots.from_urdf`;
    the constructor is for loaders and advanced use. The models are shared
    with :meth:`clone` copies: treat them as read-only.

    Args:
        name: Robot name, used in messages.
        model: Kinematic model.
        collision_model: Collision geometry used by distance queries
            (primitives: capsules and spheres). Its collision pairs are
            replaced by ``self_collision_pairs``.
        visual_model: Visual geometry, or a zero-argument callable that builds it
            on first access (meshes are slow to load), or ``None`` to reuse the
            collision model.
        q0: Default configuration (nq,), strictly inside the joint limits.
        ee_frame: Default end-effector frame name.
        hand_frames: End-effector-like frames (both TCPs of a dual arm, the hands
            of a humanoid). Default: ``(ee_frame,)``.
        foot_frames: Sole frames of a legged robot (origin on the sole plane,
            z up when the foot is flat). Default: none.
        contact_points: Sole frame -> names of the frames at its contact points,
            counter-clockwise seen from above. Default: none.
        self_collision_pairs: Pairs of collision geometry names to check.
        velocity_limit: Joint speed limits (nv,), rad/s or m/s; default the
            model's ``velocityLimit`` (free-flyer and missing limits: ``inf``).
        description: One-line description.

    Raises:
        UnknownFrameError: If a named frame or geometry does not exist.
        InvalidConfigurationError: If ``q0`` or ``velocity_limit`` is malformed, or
            ``q0`` is not strictly inside the limits.
    """

    def __init__(
        self,
        *,
        name: str,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        visual_model: pin.GeometryModel | Callable[[], pin.GeometryModel] | None = None,
        q0: Any,
        ee_frame: str,
        hand_frames: Iterable[str] | None = None,
        foot_frames: Iterable[str] = (),
        contact_points: Mapping[str, Iterable[str]] | None = None,
        self_collision_pairs: Iterable[tuple[str, str]] = (),
        velocity_limit: Any | None = None,
        description: str = "",
    ) -> None:
        self.name: str = name
        self.description: str = description
        self._model = model
        self._collision_model = collision_model
        # Shared with clones: [model or None, loader or None, lock].
        if isinstance(visual_model, pin.GeometryModel):
            self._visual_cell: list[Any] = [visual_model, None, threading.Lock()]
        elif visual_model is None:
            self._visual_cell = [collision_model, None, threading.Lock()]
        else:
            self._visual_cell = [None, visual_model, threading.Lock()]

        self._frames = tuple(f.name for f in model.frames)
        self._frame_ids = {}
        for i, frame_name in enumerate(self._frames):
            self._frame_ids.setdefault(frame_name, i)
        self._geometry_names = tuple(o.name for o in collision_model.geometryObjects)
        self._geometry_ids = {n: i for i, n in enumerate(self._geometry_names)}

        lower, upper, limited = _limits(model)
        self._lower, self._upper, self._limited = readonly(lower), readonly(upper), limited
        self._limited.setflags(write=False)
        self._unit_blocks = _unit_blocks(model)
        self._vector_space = _is_vector_space(model)
        if velocity_limit is None:
            vlim = np.array(model.velocityLimit, dtype=float)
            vlim[(vlim >= _BIG) | (vlim <= 0.0)] = math.inf
        else:
            vlim = as_vector(
                velocity_limit,
                f"{name}: velocity_limit",
                error=InvalidConfigurationError,
                size=model.nv,
                allow_inf=True,
            )
            if (vlim <= 0.0).any():
                k = int(np.argmax(vlim <= 0.0))
                raise InvalidConfigurationError(
                    f"{name}: velocity_limit[{k}] = {vlim[k]} must be > 0"
                )
        self._velocity_limit = readonly(vlim)
        self._floating = model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"

        self._ee_frame = self._checked_frame(ee_frame)
        self._hand_frames = tuple(
            self._checked_frame(f) for f in (hand_frames if hand_frames is not None else [ee_frame])
        )
        self._foot_frames = tuple(self._checked_frame(f) for f in foot_frames)
        contacts = {
            self._checked_frame(k): tuple(self._checked_frame(p) for p in v)
            for k, v in (contact_points or {}).items()
        }
        self._contact_points = MappingProxyType(contacts)

        q0 = self.check_configuration(q0, what=f"{name}: q0")
        if not self.within_limits(q0, strict=True):
            k = int(np.argmax(~((q0 > self._lower) & (q0 < self._upper)) & self._limited))
            raise InvalidConfigurationError(
                f"{name}: q0[{k}] = {q0[k]} is not strictly inside its limits "
                f"[{self._lower[k]}, {self._upper[k]}]"
            )
        self._q0 = readonly(q0)
        self._neutral = readonly(pin.neutral(model))

        pairs = []
        collision_model.removeAllCollisionPairs()
        for a, b in self_collision_pairs:
            ia, ib = self.geometry_id(a), self.geometry_id(b)
            if ia == ib:
                raise UnknownFrameError(f"{name}: self-collision pair ({a!r}, {b!r}) is one body")
            collision_model.addCollisionPair(pin.CollisionPair(min(ia, ib), max(ia, ib)))
        for cp in collision_model.collisionPairs:
            pairs.append((self._geometry_names[cp.first], self._geometry_names[cp.second]))
        self._pairs = tuple(pairs)

        # support[j, k] = 1: velocity k moves the body of joint j (row 0, the universe: none).
        support = np.zeros((model.njoints, model.nv))
        for j in range(1, model.njoints):
            for s in list(model.supports[j])[1:]:
                jm = model.joints[s]
                support[j, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        self._support = readonly(support)
        self._bodies = CollisionBodies(model, collision_model)
        idx_v, idx_q, bounded = _joint_dofs(model)
        for a in (idx_v, idx_q, bounded):
            a.setflags(write=False)
        self._joint_dofs = (idx_v, idx_q, bounded)
        self._workspace = _Workspace(model, collision_model)

    # ------------------------------------------------------------------ models
    @property
    def model(self) -> pin.Model:
        """Pinocchio kinematic model (read-only by convention)."""
        return self._model

    @property
    def collision_model(self) -> pin.GeometryModel:
        """Collision geometry (capsules/spheres) with the self-collision pairs registered."""
        return self._collision_model

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry (meshes), loaded on first access and then cached."""
        cell = self._visual_cell
        if cell[0] is None:
            with cell[2]:
                if cell[0] is None:
                    cell[0] = cell[1]()
        return cell[0]

    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Size of a velocity vector (and number of Jacobian columns)."""
        return int(self._model.nv)

    @property
    def floating_base(self) -> bool:
        """Whether the first joint is a free flyer (``nq = nv + 1``)."""
        return self._floating

    @property
    def joint_support(self) -> np.ndarray:
        """(njoints, nv) read-only mask: ``[j, k]`` is 1 when velocity ``k`` moves body ``j``.

        Row 0 (the universe) is zero. Multiplying a row of world Jacobians by
        row ``j`` keeps only the joints that support body ``j``.
        """
        return self._support

    @property
    def bodies(self) -> CollisionBodies:
        """Index of the collision bodies (names, parent joints, shapes, bounding spheres)."""
        return self._bodies

    @property
    def joint_velocity_indices(self) -> np.ndarray:
        """Indices in ``v`` of every joint's velocity, the floating base excluded (read-only).

        Revolute, prismatic and continuous joints alike: what posture and
        joint-limit tasks act on.
        """
        return self._joint_dofs[0]

    @property
    def joint_position_indices(self) -> np.ndarray:
        """For each entry of :attr:`joint_velocity_indices`, its index in ``q`` (read-only).

        ``-1`` for a joint whose position is not one coordinate (a continuous
        joint is ``(cos, sin)``, two entries of ``q``).
        """
        return self._joint_dofs[1]

    @property
    def joint_position_bounded(self) -> np.ndarray:
        """Per entry of :attr:`joint_velocity_indices`: whether its position has finite limits."""
        return self._joint_dofs[2]

    # ------------------------------------------------------------------ limits
    @property
    def q0(self) -> np.ndarray:
        """Default configuration (nq,), strictly inside the joint limits (a copy)."""
        return np.array(self._q0)

    @property
    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration (nq,) (a copy); may sit on a limit."""
        return np.array(self._neutral)

    @property
    def position_lower(self) -> np.ndarray:
        """Lower position bounds (nq,), read-only.

        Joint limits from the model; ``-inf`` for the free-flyer translation and
        unlimited joints; ``-1`` for unit-quaternion (and cos/sin) components,
        which are normalised rather than bounded (see :attr:`limited`).
        """
        return self._lower

    @property
    def position_upper(self) -> np.ndarray:
        """Upper position bounds (nq,), read-only; see :attr:`position_lower`."""
        return self._upper

    @property
    def vector_space(self) -> bool:
        """Whether the configuration space is a vector space: ``q ⊕ v = q + v``, nq = nv.

        True when every joint's configuration is its coordinates (revolute joints
        with limits, prismatic joints; no floating base, no continuous or spherical
        joint), as ``pinocchio.integrate`` and ``pinocchio.difference`` then compute.
        """
        return self._vector_space

    @property
    def limited(self) -> np.ndarray:
        """Mask (nq,) of the coordinates with finite joint limits (1-DoF joints), read-only."""
        return self._limited

    @property
    def velocity_limit(self) -> np.ndarray:
        """Speed limits (nv,) in rad/s or m/s, ``inf`` where unlimited, read-only."""
        return self._velocity_limit

    def within_limits(self, q: Any, *, strict: bool = False) -> bool:
        """Whether the limited coordinates of ``q`` lie within their limits.

        Args:
            q: Configuration (nq,).
            strict: Require ``lower < q < upper`` instead of ``<=``.

        Raises:
            InvalidConfigurationError: If ``q`` is malformed.
        """
        q = self.check_configuration(q)
        m = self._limited
        if strict:
            return bool(np.all((q[m] > self._lower[m]) & (q[m] < self._upper[m])))
        return bool(np.all((q[m] >= self._lower[m]) & (q[m] <= self._upper[m])))

    # ------------------------------------------------------------------ names
    @property
    def frames(self) -> tuple[str, ...]:
        """Names of all Pinocchio frames (bodies, joints, fixed and operational frames)."""
        return self._frames

    @property
    def geometry_names(self) -> tuple[str, ...]:
        """Names of the collision geometry objects, in collision-model order."""
        return self._geometry_names

    @property
    def ee_frame(self) -> str:
        """Default end-effector frame name."""
        return self._ee_frame

    @property
    def hand_frames(self) -> tuple[str, ...]:
        """End-effector-like frames: ``(ee,)`` for a single arm, both TCPs or hands otherwise."""
        return self._hand_frames

    @property
    def foot_frames(self) -> tuple[str, ...]:
        """Sole frames of a legged robot (empty for arms)."""
        return self._foot_frames

    @property
    def contact_points(self) -> Mapping[str, tuple[str, ...]]:
        """Sole frame -> frames at its contact points, counter-clockwise seen from above."""
        return self._contact_points

    @property
    def self_collision_pairs(self) -> tuple[tuple[str, str], ...]:
        """Pairs of collision geometry names checked by :meth:`RobotState.self_distances`."""
        return self._pairs

    def _unknown(self, kind: str, name: Any, choices: Iterable[str]) -> UnknownFrameError:
        choices = list(dict.fromkeys(choices))
        close = difflib.get_close_matches(str(name), choices, n=5, cutoff=0.5)
        hint = f"; close matches: {', '.join(close)}" if close else ""
        return UnknownFrameError(
            f"{self.name} has no {kind} {name!r}{hint} ({len(choices)} {kind}s in total, "
            f"see Robot.{'frames' if kind == 'frame' else 'geometry_names'})"
        )

    def _checked_frame(self, name: str) -> str:
        self.frame_id(name)
        return name

    def frame_id(self, name: str) -> int:
        """Return the Pinocchio index of frame ``name``.

        Raises:
            UnknownFrameError: If no frame has that name; the message lists close matches.
        """
        try:
            return self._frame_ids[name]
        except (KeyError, TypeError):
            raise self._unknown("frame", name, self._frames) from None

    def geometry_id(self, name: str) -> int:
        """Return the index of collision geometry ``name``.

        Raises:
            UnknownFrameError: If no collision object has that name (close matches listed).
        """
        try:
            return self._geometry_ids[name]
        except (KeyError, TypeError):
            raise self._unknown("geometry", name, self._geometry_names) from None

    # ------------------------------------------------------------------ configurations
    def check_configuration(self, q: Any, *, what: str | None = None) -> np.ndarray:
        """Return ``q`` as a fresh float64 (nq,) array, or raise.

        Args:
            q: Configuration.
            what: Name used in messages (default ``"<robot>: q"``).

        Raises:
            InvalidConfigurationError: Wrong length (the message names ``nq``),
                NaN/inf entries, or a unit-norm block (a free-flyer or
                spherical joint's quaternion, a continuous joint's
                ``(cos, sin)``) whose norm is not 1 within 1e-6.
        """
        if (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (self.nq,)
            and math.isfinite(float(np.vdot(q, q)))
        ):  # a control loop's own q: one copy and one finite test (as as_vector's)
            q = q.copy()
        else:
            q = as_vector(
                q, what or f"{self.name}: q", error=InvalidConfigurationError, size=self.nq
            )
        for start, size, joint in self._unit_blocks:
            norm = math.sqrt(float(q[start : start + size] @ q[start : start + size]))
            if abs(norm - 1.0) > UNIT_NORM_TOLERANCE:
                what = what or f"{self.name}: q"
                kind = "quaternion (order x, y, z, w)" if size == 4 else "(cos, sin) pair"
                base = "base " if self._floating and start == 3 else ""
                raise InvalidConfigurationError(
                    f"{what}: {base}{kind} of joint {joint!r}, q[{start}:{start + size}] has "
                    f"norm {norm:.6g}, expected 1 (normalise it, e.g. with pinocchio.normalize)"
                )
        return q

    def check_velocity(self, v: Any, what: str = "v") -> np.ndarray:
        """Return ``v`` as a fresh float64 (nv,) array, or raise InvalidConfigurationError."""
        return as_vector(v, f"{self.name}: {what}", error=InvalidConfigurationError, size=self.nv)

    def integrate(self, q: Any, v: Any, dt: float = 1.0) -> np.ndarray:
        """Return ``q (+) v * dt`` on the configuration manifold (``pinocchio.integrate``).

        Args:
            q: Configuration (nq,).
            v: Velocity (nv,), rad/s or m/s; a free-flyer base velocity is in the
                base (local) frame, as Pinocchio defines it.
            dt: Time step in seconds.

        Raises:
            InvalidConfigurationError: Malformed ``q``, ``v`` or ``dt``.
        """
        q = self.check_configuration(q)
        v = self.check_velocity(v)
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise InvalidConfigurationError(
                f"{self.name}: dt must be a number, got {dt!r}"
            ) from None
        if not math.isfinite(dt):
            raise InvalidConfigurationError(f"{self.name}: dt must be finite, got {dt}")
        return np.asarray(pin.integrate(self._model, q, v * dt), dtype=float)

    def difference(self, q_from: Any, q_to: Any) -> np.ndarray:
        """Return the velocity (nv,) that integrates ``q_from`` to ``q_to`` in unit time.

        Wraps ``pinocchio.difference``.

        Raises:
            InvalidConfigurationError: Malformed configuration.
        """
        a = self.check_configuration(q_from, what=f"{self.name}: q_from")
        b = self.check_configuration(q_to, what=f"{self.name}: q_to")
        return np.asarray(pin.difference(self._model, a, b), dtype=float)

    def random_configuration(
        self,
        rng: np.random.Generator | int | None = None,
        *,
        base: Any | None = None,
    ) -> np.ndarray:
        """Draw a configuration with every limited joint strictly inside its limits.

        Pinocchio's ``randomConfiguration`` draws the joints (uniform within the
        limits shrunk by 1e-6 of their range; unlimited revolute joints in
        [-pi, pi]); its C++ generator is seeded from ``rng``, so a seeded ``rng``
        gives a reproducible draw. The generator is process-global: do not
        draw from two threads at once.

        Args:
            rng: NumPy generator or seed; ``None`` draws a fresh seed.
            base: Free-flyer base pose ``[x, y, z, qx, qy, qz, qw]`` to keep
                (default: that of :attr:`q0`). Ignored for fixed-base robots.

        Raises:
            InvalidConfigurationError: If ``base`` is malformed.
        """
        rng = np.random.default_rng(rng)
        lo = np.array(self._lower)
        hi = np.array(self._upper)
        m = self._limited
        span = hi[m] - lo[m]
        lo[m] += 1e-6 * span
        hi[m] -= 1e-6 * span
        free = ~m & ~np.isfinite(lo)
        lo[free], hi[free] = -math.pi, math.pi
        if self._floating:
            if base is None:
                base_q = self._q0[:7].copy()
            else:
                base_q = as_vector(
                    base, f"{self.name}: base", error=InvalidConfigurationError, size=7
                )
                norm = float(np.linalg.norm(base_q[3:7]))
                if abs(norm - 1.0) > UNIT_NORM_TOLERANCE:
                    raise InvalidConfigurationError(
                        f"{self.name}: base quaternion base[3:7] has norm {norm:.6g}, expected 1"
                    )
            lo[:3] = hi[:3] = base_q[:3]
        pin.seed(int(rng.integers(0, 2**31 - 1)))
        q = np.asarray(pin.randomConfiguration(self._model, lo, hi), dtype=float)
        if self._floating:
            q[:7] = base_q
        return q

    # ------------------------------------------------------------------ state
    def state(self, q: Any) -> RobotState:
        """Run the kinematics for ``q`` once and return the per-tick state.

        One pass: forward kinematics and joint Jacobians
        (``computeJointJacobians``) and frame placements; the centre of mass
        and its Jacobian and the collision-geometry placements are derived
        from the same pass on first use. The state reads from this
        robot's workspace, so the previous state becomes stale (reading it
        raises :class:`~hqp.robots.StaleStateError`).

        Args:
            q: Configuration (nq,). It may lie outside the joint limits.

        Raises:
            InvalidConfigurationError: If ``q`` has the wrong size (the message
                names ``nq``), non-finite entries or a non-unit base quaternion;
                nothing is computed and the previous state stays valid.
        """
        return self._checked_state(self.check_configuration(q))

    def _checked_state(self, q: np.ndarray) -> RobotState:
        """:meth:`state` of a ``q`` :meth:`check_configuration` returned (not checked again)."""
        ws = self._workspace
        ws.generation += 1
        model, data = self._model, ws.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        q.setflags(write=False)
        # The centre of mass and the collision placements are read on first use
        # (RobotState), from the same pass: a tick that needs neither skips them.
        return RobotState(self, ws, q)

    def clone(self) -> Robot:
        """Return a robot sharing this one's models, with its own workspace.

        Use one clone per thread, or to keep two states alive at once.
        """
        other = object.__new__(Robot)
        other.__dict__.update(self.__dict__)
        other._workspace = _Workspace(self._model, self._collision_model)
        return other

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, ee_frame={self._ee_frame!r}, "
            f"{len(self._geometry_names)} collision primitives, {len(self._pairs)} self pairs)"
        )
