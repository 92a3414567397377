"""Torque-level control with online obstacle avoidance (lecture 4).

The velocity-level :class:`~hqp.tasks.Controller` outputs ``q̇``; this module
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

Each close robot body / obstacle pair (coal's closest points, see
:meth:`hqp.robots.RobotState.distances`) gets the repulsive force

    F_o = k (d_influence − d)₊ n_o      (N; k in N/m, distances in m)

at the body's closest point, along the unit normal ``n_o`` from the obstacle
to the body; ``J_o`` is the linear Jacobian of that point (world frame), so
``J_oᵀ F_o = |F_o| J_doᵀ`` with the lecture's ``J_do = n_oᵀ J_o``.

Formulas beside each function: ``docs/dynamics.md``; the arrays-only
formulas are in :mod:`hqp.dynamics`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

import hqp
from hqp._validation import as_vector
from hqp.dynamics import gain_matrix
from hqp.errors import InvalidOptionError
from hqp.robots import DistancePair, InvalidConfigurationError, Obstacle, Robot, RobotState
from hqp.robots.obstacles import check_obstacles

from ._base import InvalidTargetError, check_dt
from .frame import as_se3

__all__ = [
    "TORQUE_SCHEMES",
    "ObstacleForce",
    "ObstacleRepulsion",
    "TorqueController",
    "TorqueOptions",
    "TorqueResult",
    "TorqueTrajectory",
    "simulate_torque",
]

#: The obstacle-avoidance schemes of :class:`TorqueController`.
TORQUE_SCHEMES: tuple[str, ...] = ("virtual_force", "impedance")
_MODES = ("position", "pose")
_SIZE = {"position": 3, "pose": 6}


def _non_negative(value: Any, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{what} must be a number, got {value!r}") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise InvalidOptionError(f"{what} must be finite and ≥ 0, got {value!r}")
    return x


# ---------------------------------------------------------------------- obstacle forces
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
        self.stiffness = _non_negative(stiffness, "ObstacleRepulsion: stiffness (N/m)")
        d_i = _non_negative(d_influence, "ObstacleRepulsion: d_influence (m)")
        if d_i == 0.0:
            raise InvalidOptionError("ObstacleRepulsion: d_influence (m) must be > 0, got 0")
        self.d_influence = d_i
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


# ---------------------------------------------------------------------- controller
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
        _non_negative(self.null_stiffness, "null_stiffness (1/s²)")
        _non_negative(self.damping, "damping")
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
        return as_vector(
            v, f"{self.robot.name}: v", error=InvalidConfigurationError, size=self.robot.nv
        )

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
        tau_c = hqp.operational_space_torque(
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
            N_bar = hqp.dynamic_nullspace_projector(J, H, damping=options.damping)
            tau_o = hqp.virtual_force_torque(N_bar, J_o, F_o)
        else:
            tau_o = hqp.obstacle_torque(J_o, F_o) if forces else np.zeros(nv)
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


# ---------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class TorqueTrajectory:
    """A simulated run of :func:`simulate_torque`.

    Attributes:
        t: Times (T + 1,), s.
        q: Configurations (T + 1, nq); ``q[0]`` is the start.
        v: Velocities (T + 1, nv).
        results: The controller's :class:`TorqueResult` of each tick (T), at ``q[k], v[k]``.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    results: tuple[TorqueResult, ...]


def simulate_torque(
    controller: TorqueController,
    q: Any,
    v: Any = None,
    *,
    dt: float = 1e-3,
    steps: int,
    on_step: Callable[[int, RobotState, TorqueResult], None] | None = None,
) -> TorqueTrajectory:
    """Simulate the robot under ``controller`` with Pinocchio's forward dynamics.

    Semi-implicit (symplectic) Euler at step ``dt``::

        q̈_k = aba(q_k, v_k, τ_k)          (pinocchio.aba)
        v_{k+1} = v_k + dt q̈_k
        q_{k+1} = q_k ⊕ dt v_{k+1}          (pinocchio.integrate)

    with ``τ_k = result.torque``, which for ``"impedance"`` already holds the
    obstacle force as an external torque ``J_oᵀF_o``. No friction, no joint
    limits, no contact: the robot and the obstacles never touch physically.

    Args:
        controller: The controller (its robot is simulated).
        q: Start configuration (nq,).
        v: Start velocity (nv,), default zero.
        dt: Step (s), > 0.
        steps: Number of steps, ≥ 0.
        on_step: Called as ``on_step(k, state, result)`` at each tick, before
            the step is integrated (e.g. to read distances from ``state`` or
            move an obstacle). It must not call ``robot.state`` on this robot
            (that makes ``state`` stale; use ``robot.clone()``).

    Raises:
        InvalidConfigurationError: Malformed ``q`` or ``v``.
        InvalidOptionError: Bad ``dt`` or ``steps``.
    """
    robot = controller.robot
    q = robot.check_configuration(q)
    v = np.zeros(robot.nv) if v is None else controller._check_velocity(v)
    dt = check_dt(dt)
    try:
        steps = operator.index(steps)
    except TypeError:
        raise InvalidOptionError(f"steps must be an integer, got {steps!r}") from None
    if steps < 0:
        raise InvalidOptionError(f"steps must be ≥ 0, got {steps}")
    qs, vs, results = [q], [v], []
    for k in range(steps):
        state = robot.state(q)
        result = controller.compute(state, v)
        if on_step is not None:
            on_step(k, state, result)
        a = state.forward_dynamics(v, result.torque)
        v = v + dt * a
        q = robot.integrate(q, v, dt)
        qs.append(q)
        vs.append(v)
        results.append(result)
    return TorqueTrajectory(
        t=dt * np.arange(steps + 1),
        q=np.array(qs),
        v=np.array(vs),
        results=tuple(results),
    )
