"""Torque-level control with online obstacle avoidance (lecture 4).

The velocity-level :class:`~hqp.control.Controller` outputs ``q̇``; this module
outputs joint torques ``τ`` for a robot whose dynamics are
``H q̈ + h + g = τ`` (Pinocchio's model, read from
:class:`hqp.robots.RobotState`). The end effector follows an
operational-space PD law and obstacles push the arm away, by either of the
lecture's two schemes:

- ``"virtual_force"`` (*obstacle avoidance using virtual forces*)::

      τ = H J̄(ẍ_d + K_v ė + K_p e − J̇q̇) + h + g + H N̄(φ̈ + K_n ė_n) + τ_F
      τ_F = N̄ᵀ Σᵢ J_o,iᵀ F_o,i

  The obstacle torque is projected by the dynamically consistent null space
  ``N̄ = I − J̄ J``, so it does not accelerate the end effector
  (``J H⁻¹ N̄ᵀ = 0``): the arm reconfigures, the hand holds its pose.
- ``"impedance"`` (*obstacle avoidance using impedance control*)::

      τ = H (J̄(ẍ_d + K_v ė + K_p e − J̇q̇) + N̄(φ̈ + K_n ė_n)) + h + g + τ_o
      τ_o = Σᵢ J_o,iᵀ F_o,i

  The obstacle force acts like a physical external force; the end effector
  yields as an impedance, ``ë + K_v ė + K_p e = −J H⁻¹ J_oᵀ F_o``, and the
  self-motion as ``N̄(ë_n + K_n ė_n) = −N̄ H⁻¹ J_oᵀ F_o``.

The null-space term is the same in both (the lecture's virtual-force
formula has none: set ``null_damping=0`` and ``null_stiffness=0`` to get it
verbatim). ``e = x_d − x`` and ``ė = ẋ_d − J q̇`` are desired minus actual;
``φ̈ = null_stiffness · (q_n ⊖ q)`` pulls towards a posture ``q_n`` and
``ė_n = −q̇`` damps the self-motion.

The obstacle forces are :class:`~hqp.control.ObstacleRepulsion`'s
(:mod:`hqp.control.repulsion`); :func:`~hqp.control.simulate_torque`
integrates the closed loop with Pinocchio's forward dynamics.

Formulas beside each function: ``docs/dynamics.md``; the arrays-only
formulas are in :mod:`hqp.formulas`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from hqp._checks import as_vector, non_negative
from hqp._threads import one_blas_thread
from hqp.errors import InvalidOptionError, InvalidTargetError
from hqp.formulas import (
    dynamic_nullspace_projector,
    gain_matrix,
    obstacle_torque,
    operational_space_torque,
    virtual_force_torque,
)
from hqp.robots import Robot, RobotState
from hqp.tasks.frame import as_se3

from .repulsion import ObstacleForce, ObstacleRepulsion

__all__ = ["TORQUE_SCHEMES", "TorqueController", "TorqueOptions", "TorqueResult"]

#: The obstacle-avoidance schemes of :class:`TorqueController`.
TORQUE_SCHEMES: tuple[str, ...] = ("virtual_force", "impedance")
_MODES = ("position", "pose")
_SIZE = {"position": 3, "pose": 6}


@dataclass(frozen=True)
class TorqueOptions:
    """Gains and scheme of :class:`TorqueController`.

    Attributes:
        scheme: ``"virtual_force"`` (obstacle torque projected by ``N̄ᵀ``) or
            ``"impedance"`` (obstacle torque applied as an external force).
        mode: ``"pose"`` (6 rows: position and orientation) or ``"position"``
            (3 rows) of the end-effector frame.
        K_p: Task stiffness (1/s²): scalar, diagonal (m,) or (m, m), ≥ 0.
        K_v: Task damping (1/s), same forms (``2 √K_p`` is critical damping).
        null_damping: ``K_n`` (1/s) of the null-space term, ``ė_n = −q̇``: scalar,
            (nv,) or (nv, nv), ≥ 0.
        null_stiffness: Pull of the self-motion towards the posture (1/s²), ≥ 0:
            ``φ̈ = null_stiffness · (q_n ⊖ q)``.
        damping: λ of the dynamically consistent inverse ``J̄`` (0: floors only).
    """

    scheme: str = "virtual_force"
    mode: str = "pose"
    K_p: Any = 100.0
    K_v: Any = 20.0
    null_damping: Any = 10.0
    null_stiffness: float = 0.0
    damping: float = 0.0

    def gains(self, nv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(K_p, K_v, K_n)`` as matrices, after checking every field.

        Raises:
            InvalidOptionError: Unknown scheme or mode, negative or malformed gains.
        """
        if self.scheme not in TORQUE_SCHEMES:
            raise InvalidOptionError(
                f"unknown scheme {self.scheme!r}; choose one of {list(TORQUE_SCHEMES)}"
            )
        if self.mode not in _MODES:
            raise InvalidOptionError(f"mode must be one of {list(_MODES)}, got {self.mode!r}")
        m = _SIZE[self.mode]
        Kp = gain_matrix(self.K_p, m, "K_p (1/s²)")
        Kv = gain_matrix(self.K_v, m, "K_v (1/s)")
        Kn = gain_matrix(self.null_damping, nv, "null_damping (1/s)")
        non_negative(self.null_stiffness, "null_stiffness (1/s²)")
        non_negative(self.damping, "damping")
        return Kp, Kv, Kn


@dataclass(frozen=True)
class TorqueResult:
    """One torque-control tick.

    Attributes:
        torque: Joint torque to apply (nv,), N·m: ``control_torque + obstacle_torque``.
        control_torque: ``τ_c``, the operational-space and null-space part (nv,).
        obstacle_torque: ``τ_F = N̄ᵀ Σ J_oᵀF_o`` (``"virtual_force"``) or
            ``τ_o = Σ J_oᵀF_o`` (``"impedance"``), (nv,).
        errors: ``"position"``: ``||p_d − p||`` (m); ``"orientation"``:
            ``||log₃(R_d Rᵀ)||`` (rad, pose mode only); ``"velocity"``: ``||ė||``
            (m/s and rad/s stacked), at the tick's state.
        min_distance: Smallest distance of a pushed pair (m), inf if none is
            within ``d_influence`` (or no repulsion).
        forces: The obstacle forces of this tick, nearest first.
        scheme: The scheme used.
    """

    torque: np.ndarray
    control_torque: np.ndarray
    obstacle_torque: np.ndarray
    errors: Mapping[str, float]
    min_distance: float
    forces: tuple[ObstacleForce, ...]
    scheme: str


class TorqueController:
    """Operational-space torque control of a frame with obstacle avoidance.

    Every call reads ``H``, ``h + g``, the frame's Jacobian ``J`` (world
    axes, ``LOCAL_WORLD_ALIGNED``) and ``J̇q̇`` from one
    :class:`hqp.robots.RobotState`, and returns the lecture's torque (module
    docstring) for the chosen ``scheme``. The task error is
    ``e = [p_d − p; log₃(R_d Rᵀ)]`` (m, rad, world axes; position rows only in
    ``"position"`` mode) and ``ė = ẋ_d − J q̇``. The orientation part of ``ė``
    is ``ω_d − ω``, the exact derivative of ``log₃(R_d Rᵀ)`` only to first
    order in the error.

    Args:
        robot: The robot (fixed or floating base).
        frame: Controlled frame (default ``robot.ee_frame``).
        target: ``world_T_target`` (``pinocchio.SE3``, (4, 4) or a position (3,));
            ``None`` holds the frame's pose at the first tick.
        repulsion: The obstacle forces, or ``None`` for none.
        posture: ``q_n`` (nq,) of the null-space pull (default ``robot.q0``).
        **options: Fields of :class:`TorqueOptions`.

    Raises:
        UnknownFrameError: Unknown frame, or unknown body of ``repulsion``.
        InvalidTargetError: Malformed target.
        InvalidOptionError: Bad options (unknown scheme, negative gain, ...).
        InvalidConfigurationError: Malformed posture.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        frame: str | None = None,
        target: Any = None,
        repulsion: ObstacleRepulsion | None = None,
        posture: Any = None,
        **options: Any,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidOptionError(
                f"robot must be an hqp.robots.Robot, got {type(robot).__name__}"
            )
        self.robot = robot
        self.frame = robot.ee_frame if frame is None else frame
        robot.frame_id(self.frame)
        if repulsion is not None and not isinstance(repulsion, ObstacleRepulsion):
            raise InvalidOptionError(
                f"repulsion must be an ObstacleRepulsion or None, got {type(repulsion).__name__}"
            )
        if repulsion is not None:
            repulsion.validate(robot)
        self.repulsion = repulsion
        self._options = TorqueOptions(**options)
        self._gains = self._options.gains(robot.nv)
        self._posture = robot.check_configuration(
            robot.q0 if posture is None else posture, what=f"{robot.name}: posture"
        )
        self._target: pin.SE3 | None = None
        self._velocity = np.zeros(6)
        self._acceleration = np.zeros(6)
        if target is not None:
            self.set_target(target)

    # ------------------------------------------------------------------ settings
    @property
    def options(self) -> TorqueOptions:
        """The options in force."""
        return self._options

    def configure(self, **changes: Any) -> None:
        """Change options; they are checked first, and bad ones change nothing.

        Raises:
            InvalidOptionError: Bad options.
        """
        options = replace(self._options, **changes)
        gains = options.gains(self.robot.nv)
        self._options, self._gains = options, gains

    @property
    def target(self) -> pin.SE3 | None:
        """``world_T_target`` (a copy), or ``None`` until the first tick latches one."""
        return None if self._target is None else pin.SE3(self._target)

    def set_target(self, target: Any, *, velocity: Any = None, acceleration: Any = None) -> None:
        """Set the target pose and its feed-forward velocity and acceleration.

        Args:
            target: ``world_T_target``: ``pinocchio.SE3``, (4, 4) matrix or position (3,).
            velocity: ``ẋ_d`` (6,) ``[linear; angular]`` (m/s, rad/s, world axes),
                or (3,) linear only; default zero.
            acceleration: ``ẍ_d``, same shapes (m/s², rad/s²); default zero.

        Raises:
            InvalidTargetError: Non-finite or malformed values; the old target is kept.
        """
        pose = as_se3(target, "TorqueController target")
        vel = self._feed_forward(velocity, "velocity")
        acc = self._feed_forward(acceleration, "acceleration")
        self._target, self._velocity, self._acceleration = pose, vel, acc

    @staticmethod
    def _feed_forward(value: Any, what: str) -> np.ndarray:
        if value is None:
            return np.zeros(6)
        a = as_vector(value, f"TorqueController target {what}", error=InvalidTargetError)
        if a.shape not in ((3,), (6,)):
            raise InvalidTargetError(
                f"TorqueController target {what} must have 3 (linear) or 6 "
                f"([linear; angular]) entries, got {a.shape[0]}"
            )
        return np.concatenate([a, np.zeros(6 - a.size)])

    # ------------------------------------------------------------------ ticks
    def _check_velocity(self, v: Any) -> np.ndarray:
        return self.robot.check_velocity(v)

    def torque(self, q: Any, v: Any) -> TorqueResult:
        """The torque at configuration ``q`` (nq,) and velocity ``v`` (nv,).

        Runs ``robot.state(q)`` (so an older state of this robot goes stale).

        Raises:
            InvalidConfigurationError: ``q`` or ``v`` of the wrong size or not
                finite; checked before anything is computed.
        """
        q = self.robot.check_configuration(q)
        v = self._check_velocity(v)
        return self.compute(self.robot.state(q), v)

    def compute(self, state: RobotState, v: Any) -> TorqueResult:
        """The torque at a state the caller already has, and velocity ``v`` (nv,).

        Raises:
            InvalidOptionError: ``state`` belongs to another robot model.
            InvalidConfigurationError: ``v`` of the wrong size or not finite.
        """
        with one_blas_thread():  # small dense solves: BLAS threads only add waits
            return self._compute(state, v)

    def _compute(self, state: RobotState, v: Any) -> TorqueResult:
        if not isinstance(state, RobotState) or state.model is not self.robot.model:
            raise InvalidOptionError("compute: state must be a RobotState of this robot")
        v = self._check_velocity(v)
        options = self._options
        Kp, Kv, Kn = self._gains
        nv = self.robot.nv
        H = state.mass_matrix()
        nle = state.nonlinear_effects(v)
        M = state.placement(self.frame)
        if self._target is None:
            self._target = pin.SE3(M)
        J = state.jacobian(self.frame)
        Jdq = state.frame_bias_acceleration(self.frame, v)
        e_p = self._target.translation - M.translation
        e_o = np.asarray(pin.log3(self._target.rotation @ M.rotation.T), dtype=float)
        rows = slice(0, _SIZE[options.mode])
        e = np.concatenate([e_p, e_o])[rows]
        J, Jdq = J[rows], Jdq[rows]
        e_dot = self._velocity[rows] - J @ v
        phi_dd = options.null_stiffness * self.robot.difference(state.q, self._posture)
        tau_c = operational_space_torque(
            J,
            H,
            nle,
            e=e,
            e_dot=e_dot,
            Jdot_qdot=Jdq,
            xdd_d=self._acceleration[rows],
            K_p=Kp,
            K_v=Kv,
            phi_dd=phi_dd,
            e_n_dot=-v,
            K_n=Kn,
            damping=options.damping,
        )
        forces = self.repulsion.forces(state) if self.repulsion is not None else ()
        J_o = [f.jacobian for f in forces]
        F_o = [f.force for f in forces]
        if options.scheme == "virtual_force":
            N_bar = dynamic_nullspace_projector(J, H, damping=options.damping)
            tau_o = virtual_force_torque(N_bar, J_o, F_o)
        else:
            tau_o = obstacle_torque(J_o, F_o) if forces else np.zeros(nv)
        errors = {"position": float(np.linalg.norm(e_p))}
        if options.mode == "pose":
            errors["orientation"] = float(np.linalg.norm(e_o))
        errors["velocity"] = float(np.linalg.norm(e_dot))
        return TorqueResult(
            torque=tau_c + tau_o,
            control_torque=tau_c,
            obstacle_torque=tau_o,
            errors=errors,
            min_distance=min((f.pair.distance for f in forces), default=math.inf),
            forces=forces,
            scheme=options.scheme,
        )
