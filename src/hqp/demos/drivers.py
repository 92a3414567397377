"""What moves a scene's robot one tick: the velocity controller, or the torque-level schemes.

Both drivers take the configuration and the period to integrate and return
an :class:`hqp.control.StepResult` (``errors`` and ``min_distance`` from the
stack's entries at the configuration the step started from), so the app,
its plots and its verdicts treat every scene alike:

* :class:`VelocityDriver` wraps :class:`hqp.control.Controller` (the stack is
  solved by the chosen backend, or by one of the lecture's obstacle formulas);
* :class:`TorqueDriver` runs :class:`hqp.control.TorqueController` under
  Pinocchio's forward dynamics (semi-implicit Euler, as
  :func:`hqp.control.simulate_torque`), a few sub-steps per tick; its stack
  is only measured (the tracking task's target is the controller's target,
  the obstacle limit reports the distances).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from hqp.control import Controller, StepResult, TorqueController
from hqp.robots import Robot
from hqp.tasks import Stack, Task

__all__ = ["TorqueDriver", "VelocityDriver"]


class VelocityDriver:
    """The velocity-level :class:`hqp.control.Controller` of a stack.

    Args:
        robot: The robot (the driver's own clone for a ghost).
        stack: The stack.
        dt: Nominal control period (s).
        blend_time: Blend after a switch (s).
        options: :class:`hqp.control.ControlOptions` fields.
    """

    kind = "velocity"

    def __init__(
        self, robot: Robot, stack: Stack, *, dt: float, blend_time: float, options: dict[str, Any]
    ) -> None:
        self.robot = robot
        self.stack = stack
        self.controller = Controller(robot, stack, dt=dt, blend_time=blend_time, **options)

    @property
    def options(self) -> Any:
        """The :class:`hqp.control.ControlOptions` in force."""
        return self.controller.options

    @property
    def dt(self) -> float:
        """The period the last step integrated (s)."""
        return self.controller.dt

    @property
    def blend_time(self) -> float:
        """Blend after a switch (s)."""
        return self.controller.blend_time

    def configure(self, **changes: Any) -> None:
        """Change controller options (validated; blended like a reorder)."""
        self.controller.configure(**changes)

    def rebuild(self, *, dt: float, blend_time: float) -> None:
        """A fresh controller with the same options (after a reset or a rate change)."""
        options = asdict(self.controller.options)
        self.controller = Controller(
            self.robot, self.stack, dt=dt, blend_time=blend_time, **options
        )

    def step(self, q: np.ndarray, dt: float) -> StepResult:
        """One tick from ``q`` integrating ``dt`` seconds (the measured period)."""
        # Controller.dt is the period its rows and its integration use: set it to the
        # period that really passed, so the motion stays in real time.
        self.controller.dt = float(dt)
        return self.controller.step(q)


class TorqueDriver:
    """The lecture's torque-level schemes, simulated with forward dynamics.

    Joint limits are hard stops here (the simulation has no contact model): a
    joint that reaches one stops there.

    Args:
        robot: The robot (the driver's own clone for a ghost).
        stack: Entries to report (a tracking task and an obstacle limit); not solved.
        controller: The :class:`hqp.control.TorqueController`.
        tracking: The task whose target the controller tracks.
        substep: Forward-dynamics step (s).
    """

    kind = "torque"

    def __init__(
        self,
        robot: Robot,
        stack: Stack,
        controller: TorqueController,
        tracking: Task,
        *,
        substep: float = 0.002,
    ) -> None:
        self.robot = robot
        self.stack = stack
        self.controller = controller
        self.tracking = tracking
        self.substep = float(substep)
        self.v = np.zeros(robot.nv)
        self._dt = substep
        self._target_sent: Any = None
        stack.bind(robot)

    @property
    def options(self) -> Any:
        """The :class:`hqp.control.TorqueOptions` in force."""
        return self.controller.options

    @property
    def dt(self) -> float:
        """The period the last step integrated (s)."""
        return self._dt

    blend_time = 0.0

    def configure(self, **changes: Any) -> None:
        """Change torque options (``scheme=``, gains), validated first."""
        self.controller.configure(**changes)

    def rebuild(self, *, dt: float, blend_time: float) -> None:
        """Forget the velocity (a reset)."""
        self.v = np.zeros(self.robot.nv)

    def _sync_target(self) -> None:
        target = getattr(self.tracking, "target", None)
        if target is not None and target is not self._target_sent:
            self.controller.set_target(target)
            self._target_sent = target

    def step(self, q: np.ndarray, dt: float) -> StepResult:
        """Integrate ``dt`` seconds in sub-steps of at most ``substep``."""
        self._sync_target()
        robot = self.robot
        n = max(1, math.ceil(dt / self.substep - 1e-9))
        h = dt / n
        self._dt = dt
        lower, upper = robot.position_lower, robot.position_upper
        iq, iv = robot.joint_position_indices, robot.joint_velocity_indices
        bounded = robot.joint_position_bounded
        q = np.array(q, dtype=float)
        v = self.v
        errors: dict[str, float] = {}
        d_min = math.inf
        t0 = time.perf_counter()
        for k in range(n):
            state = robot.state(q)
            if k == 0:  # the report is of the configuration the step started from
                for level in self.stack.levels:
                    for item in level:
                        m = item.measure(state)
                        errors[item.name] = m.error
                        d_min = min(d_min, m.min_distance)
            result = self.controller.compute(state, v)
            a = state.forward_dynamics(v, result.torque)
            v = v + h * a
            q = robot.integrate(q, v, h)
            # Hard joint stops: clamp and stop the joints that reached a limit.
            qi = q[iq[bounded]]
            lo, hi = lower[iq[bounded]], upper[iq[bounded]]
            stopped = (qi < lo) | (qi > hi)
            if stopped.any():
                q[iq[bounded]] = np.clip(qi, lo, hi)
                v = v.copy()
                v[iv[bounded][stopped]] = 0.0
        solve_time = time.perf_counter() - t0
        self.v = v
        return StepResult(
            q=q,
            v=v,
            solution=None,
            errors=errors,
            min_distance=d_min,
            solve_time=solve_time,
            blend=1.0,
            order=tuple(tuple(t.name for t in level) for level in self.stack.levels),
        )
