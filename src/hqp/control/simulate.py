"""Closed-loop simulation at the torque level: Pinocchio's forward dynamics under a controller."""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hqp._checks import positive
from hqp.errors import InvalidOptionError
from hqp.robots import RobotState

from .torque import TorqueController, TorqueResult

__all__ = ["TorqueTrajectory", "simulate_torque"]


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
    v = np.zeros(robot.nv) if v is None else robot.check_velocity(v)
    dt = positive(dt, "dt")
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
