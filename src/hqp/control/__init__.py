"""Controllers: a stack of tasks and limits in, joint velocities or torques out.

Velocity level (the lecture's differential kinematics)::

    import hqp.control as control

    result = control.step(robot, stack, q, dt=0.01)       # one step, stateless
    ctrl = control.Controller(robot, stack, dt=0.01)      # a control loop
    for _ in range(300):
        q = ctrl.step(q).q
    ik = control.inverse_kinematics(robot, stack, q, restarts=5, rng=0)

Torque level (the lecture's virtual-force and impedance schemes):
:class:`TorqueController`, :class:`ObstacleRepulsion`, :func:`simulate_torque`.

See ``docs/tasks.md`` (velocity level) and ``docs/dynamics.md`` (torque level).
"""

from .controller import DEFAULT_CONTROL_DAMPING, Controller, ControlOptions, StepResult, step
from .ik import IKResult, StopReason, inverse_kinematics, reach_bound
from .levels import build_level, build_levels
from .repulsion import ObstacleForce, ObstacleRepulsion
from .simulate import TorqueTrajectory, simulate_torque
from .torque import TORQUE_SCHEMES, TorqueController, TorqueOptions, TorqueResult

__all__ = [
    "DEFAULT_CONTROL_DAMPING",
    "TORQUE_SCHEMES",
    "ControlOptions",
    "Controller",
    "IKResult",
    "ObstacleForce",
    "ObstacleRepulsion",
    "StepResult",
    "StopReason",
    "TorqueController",
    "TorqueOptions",
    "TorqueResult",
    "TorqueTrajectory",
    "build_level",
    "build_levels",
    "inverse_kinematics",
    "reach_bound",
    "simulate_torque",
    "step",
]
