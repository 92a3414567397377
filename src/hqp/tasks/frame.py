"""Frame tasks: a frame's position, orientation or pose towards a target."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from hqp.errors import InvalidOptionError, InvalidTargetError
from hqp.robots import Robot, RobotState
from hqp.robots.state import _FRAME_MODES  # the mode codes of RobotState._frame_error

from .base import Task, check_target_vector

__all__ = ["FrameMode", "FrameTask", "RelativeFrameTask", "as_se3"]

FrameMode = Literal["position", "orientation", "pose"]
_MODES = ("position", "orientation", "pose")
_SIZE = {"position": 3, "orientation": 3, "pose": 6}
#: The bytes of a mask that selects every axis of the mode.
_ALL_AXES = {mode: b"\x01" * size for mode, size in _SIZE.items()}
#: A target rotation may deviate from orthonormal by this much (max |RᵀR − I|).
ROTATION_TOLERANCE = 1e-6


def as_se3(value: Any, what: str) -> pin.SE3:
    """A pose from a ``pinocchio.SE3``, a (4, 4) homogeneous matrix or a position (3,).

    Raises:
        InvalidTargetError: Not finite, wrong shape, or a rotation that is not
            orthonormal with determinant +1 (to 1e-6).
    """
    if isinstance(value, pin.SE3):
        R, p = np.array(value.rotation), np.array(value.translation)
    else:
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidTargetError(
                f"{what} must be a pinocchio.SE3, a (4, 4) matrix or a position (3,), got {value!r}"
            ) from None
        if a.shape == (3,):
            R, p = np.eye(3), a
        elif a.shape == (4, 4):
            R, p = a[:3, :3], a[:3, 3]
        else:
            raise InvalidTargetError(
                f"{what} must be a pinocchio.SE3, a (4, 4) matrix or a position (3,), "
                f"got shape {a.shape}"
            )
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
        raise InvalidTargetError(f"{what} has a non-finite entry")
    if np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(R) < 0:
        raise InvalidTargetError(f"{what}: the rotation part is not a rotation matrix")
    return pin.SE3(R, p)


def _check_mode(mode: Any, owner: str, modes: tuple[str, ...] = _MODES) -> str:
    if mode not in modes:
        raise InvalidOptionError(f"{owner}: mode must be one of {list(modes)}, got {mode!r}")
    return mode


def _check_mask(mask: Any, mode: str, owner: str) -> NDArray[np.bool_]:
    size = _SIZE[mode]
    if mask is None:
        return np.ones(size, dtype=bool)
    m = np.asarray(mask)
    if m.shape != (size,) or m.dtype != bool:
        raise InvalidOptionError(
            f"{owner}: mask must be {size} booleans for mode {mode!r}, got {mask!r}"
        )
    if not m.any():
        raise InvalidOptionError(f"{owner}: mask selects no axis")
    return m.copy()


class FrameTask(Task):
    """Drive a frame of the robot to a target pose in the world frame.

    Errors (desired minus actual) and task Jacobians, with ``T = world_T_frame``
    and the target ``T* = world_T_target``:

    - ``"position"``: ``e = p* − p`` (m, world axes), ``J = J_v`` (the frame
      origin's linear Jacobian, ``LOCAL_WORLD_ALIGNED``).
    - ``"orientation"``: ``e = log₃(Rᵀ R*)`` (rad, frame axes),
      ``J = Jlog₃(R*ᵀR) J_ω`` with ``J_ω`` in ``LOCAL``.
    - ``"pose"``: ``e = log₆(T⁻¹ T*)`` = ``[v; ω]`` (m, rad, frame axes),
      ``J = Jlog₆(T*⁻¹T) J`` with ``J`` in ``LOCAL``.

    In each mode ``J = −∂e/∂q``, so the rows ``J q̇ = ẋ* + gain · e`` make
    ``e`` decay as ``exp(−gain t)``.

    Args:
        frame: Name of a frame of the robot.
        target: ``world_T_target``: a ``pinocchio.SE3``, a (4, 4) matrix, or a
            position (3,) (identity rotation). Can be changed with
            :meth:`set_target`.
        mode: ``"position"``, ``"orientation"`` or ``"pose"``.
        gain: Convergence rate (1/s).
        weight: Weight inside its level (see :class:`~hqp.tasks.Task`).
        mask: Booleans selecting the error's axes (3 for position/orientation,
            6 for pose in ``[v; ω]`` order); e.g. ``[True, True, False]`` for
            a planar arm's x-y position.
        name: Task name (default: ``"<frame> <mode>"``).
    """

    def __init__(
        self,
        frame: str,
        target: Any,
        *,
        mode: FrameMode = "pose",
        gain: float = 1.0,
        weight: float = 1.0,
        mask: Any = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name=name or f"{frame} {mode}", gain=gain, weight=weight)
        self.frame = frame
        self.mode = _check_mode(mode, f"task {self.name!r}")
        self.mask = _check_mask(mask, self.mode, f"task {self.name!r}")
        self.target = as_se3(target, f"task {self.name!r}: target")
        self.target_velocity: NDArray[np.float64] | None = None

    def validate(self, robot: Robot) -> None:
        """The frame must exist (the error lists close matches)."""
        robot.frame_id(self.frame)

    def set_target(self, target: Any, *, velocity: ArrayLike | None = None) -> None:
        """Replace the target (validated first; a bad target changes nothing).

        Args:
            target: See the class docstring.
            velocity: Feed-forward velocity of a moving target, so a target
                moving at constant speed is tracked without lag: ``"position"``
                mode, ``ṗ*`` (3,) in m/s, world frame; ``"orientation"`` mode,
                ``ω*`` (3,) in rad/s, world frame; ``"pose"`` mode, ``[ṗ*; ω*]``
                (6,), world frame (the target frame's origin velocity and its
                angular velocity). The rows become ``J q̇ = ẋ* + gain · e``,
                with ``ẋ*`` expressed as the error is (the frame's axes for
                orientation and pose, to first order in the error). ``None``
                for a still target.

        Raises:
            InvalidTargetError: See :func:`as_se3`, or a bad velocity.
        """
        pose = as_se3(target, f"task {self.name!r}: target")
        size = {"position": 3, "orientation": 3, "pose": 6}[self.mode]
        feedforward = (
            None
            if velocity is None
            else check_target_vector(velocity, size, f"task {self.name!r}: velocity")
        )
        self.target, self.target_velocity = pose, feedforward

    def set_target_from_state(self, state: RobotState) -> None:
        """Make the frame's current pose the target (and the target still)."""
        self.set_target(state.placement(self.frame))

    def _full(self, state: RobotState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Error and Jacobian of every axis of the mode (see ``RobotState.frame_error``)."""
        # The frame, target and mode were checked when set: the state's unchecked call
        # (a mode changed since gets frame_error's own message).
        code = _FRAME_MODES.get(self.mode)
        if code is None:
            return state.frame_error(self.frame, self.target, mode=self.mode)
        return state._frame_error(state.robot.frame_id(self.frame), self.target, code)

    def error_and_jacobian(
        self, state: RobotState
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Error and Jacobian of the selected axes (see the class docstring)."""
        e, J = self._full(state)
        mask = self.mask
        # Every axis: no copies. Bytes all 1 mean every entry set, whatever
        # the dtype (ndarray.all() costs ~1 us more); otherwise all() decides.
        if (type(mask) is np.ndarray and mask.tobytes() == _ALL_AXES.get(self.mode)) or mask.all():
            return np.asarray(e), J
        return np.asarray(e)[mask], J[mask]

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """Error of the selected axes (see the class docstring)."""
        # The same call as the rows' (the error and the rows agree to the last bit).
        return self._full(state)[0][self.mask]

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """Task Jacobian of the selected axes (nv columns)."""
        return self._full(state)[1][self.mask]

    def feedforward(self, state: RobotState) -> NDArray[np.float64] | None:
        """``ẋ*`` of the selected axes when a target velocity is set (see :meth:`set_target`).

        Position: ``ṗ*`` (world axes). Orientation: ``Rᵀ ω*`` (frame axes).
        Pose: ``[Rᵀ (ṗ* + ω* × (p − p*)); Rᵀ ω*]``, the target's twist seen
        at the frame's origin, in the frame's axes (the error's, to first order).
        """
        if self.target_velocity is None:
            return None
        xd = self.target_velocity
        if self.mode == "position":
            return xd[self.mask]
        T = state.placement(self.frame)
        R = T.rotation
        if self.mode == "orientation":
            return (R.T @ xd)[self.mask]
        v, w = xd[:3], xd[3:]
        v_at_frame = v + np.cross(w, T.translation - self.target.translation)
        return np.concatenate([R.T @ v_at_frame, R.T @ w])[self.mask]


class RelativeFrameTask(Task):
    """Drive the pose of ``frame`` relative to ``root`` to a target (master/slave arms).

    With ``T_rel = root_T_frame = T_root⁻¹ T_frame`` and target ``T*``
    (``root_T_target``): ``e = log₆(T_rel⁻¹ T*)`` (frame axes) and
    ``J = Jlog₆(T*⁻¹T_rel) (J_frame − Ad(T_rel⁻¹) J_root)``, both Jacobians
    in ``LOCAL``. With ``mode="position"`` only the relative position in the
    root's axes is driven: ``e = p* − R_rootᵀ (p_frame − p_root)``.

    Args:
        frame: The driven frame (e.g. the slave's end effector).
        root: The reference frame (e.g. the master's end effector).
        target: ``root_T_target`` (``pinocchio.SE3``, (4, 4) or position (3,)).
        mode: ``"pose"`` or ``"position"``.
        gain: Convergence rate (1/s).
        weight: Weight inside its level.
        name: Task name.
    """

    def __init__(
        self,
        frame: str,
        root: str,
        target: Any,
        *,
        mode: Literal["pose", "position"] = "pose",
        gain: float = 1.0,
        weight: float = 1.0,
        name: str | None = None,
    ) -> None:
        super().__init__(name=name or f"{frame} in {root}", gain=gain, weight=weight)
        self.mode = _check_mode(mode, f"task {self.name!r}", ("pose", "position"))
        self.frame, self.root = frame, root
        self.target = as_se3(target, f"task {self.name!r}: target")

    def validate(self, robot: Robot) -> None:
        """Both frames must exist (the error lists close matches)."""
        robot.frame_id(self.frame)
        robot.frame_id(self.root)

    def set_target(self, target: Any) -> None:
        """Replace ``root_T_target`` (validated first)."""
        self.target = as_se3(target, f"task {self.name!r}: target")

    def set_target_from_state(self, state: RobotState) -> None:
        """Make the current relative pose the target."""
        self.set_target(self._relative(state))

    def _relative(self, state: RobotState) -> pin.SE3:
        return state.placement(self.root).actInv(state.placement(self.frame))

    def error(self, state: RobotState) -> NDArray[np.float64]:
        """Relative pose (6,) or position (3,) error, see the class docstring."""
        T_rel = self._relative(state)
        if self.mode == "position":
            return np.asarray(self.target.translation - T_rel.translation)
        return -np.asarray(pin.log6(self.target.actInv(T_rel)).vector)

    def jacobian(self, state: RobotState) -> NDArray[np.float64]:
        """Task Jacobian (nv columns)."""
        T_rel = self._relative(state)
        J_f = state.jacobian(self.frame, pin.LOCAL)
        J_r = state.jacobian(self.root, pin.LOCAL)
        J_rel = J_f - T_rel.inverse().action @ J_r  # twist of frame w.r.t. root, frame axes
        if self.mode == "position":
            # d(p_rel)/dt in root axes = R_rel · v_rel (v_rel in frame axes)
            return T_rel.rotation @ J_rel[:3]
        return pin.Jlog6(self.target.actInv(T_rel)) @ J_rel
