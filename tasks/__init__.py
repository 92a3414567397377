"""Tasks of the lecture, stacks, the control loop and IK for planning pipelines.

A task reads one :class:`hqp.robots.RobotState` and writes the rows of a
level; a :class:`Stack` orders tasks by priority; a :class:`Controller`
turns a stack into a joint velocity every tick; :func:`solve_ik` iterates
one to convergence::

    import hqp.robots, hqp.tasks as tasks

    robot = hqp.robots.load("panda")
    ee = tasks.FrameTask(robot.ee_frame, target, mode="pose", gain=2.0)
    stack = tasks.Stack([tasks.JointLimitsTask(robot), ee, tasks.PostureTask(robot, robot.q0)])
    ctrl = tasks.Controller(robot, stack, dt=0.01)
    q = robot.q0
    for _ in range(300):
        q = ctrl.step(q).q

Torque-level control with obstacle avoidance (the lecture's virtual-force and
impedance schemes): :class:`TorqueController`, :func:`simulate_torque`.

Formulas beside each class: ``docs/tasks.md`` (velocity level) and
``docs/dynamics.md`` (torque level).
"""

from ._base import InvalidTargetError, Task, TaskRows
from .com import ComTask, SupportPolygonTask
from .controller import Controller, ControlOptions, StepResult
from .dynamics import (
    TORQUE_SCHEMES,
    ObstacleForce,
    ObstacleRepulsion,
    TorqueController,
    TorqueOptions,
    TorqueResult,
    TorqueTrajectory,
    simulate_torque,
)
from .frame import FrameTask, RelativeFrameTask
from .ik import IKResult, solve_ik
from .limits import JointLimitsTask
from .obstacle import ObstacleAvoidanceTask, ObstacleTerms, SelfCollisionTask
from .posture import JointRangeTask, ManipulabilityTask, PostureTask
from .stack import Stack

__all__ = [
    "TORQUE_SCHEMES",
    "ComTask",
    "ControlOptions",
    "Controller",
    "FrameTask",
    "IKResult",
    "InvalidTargetError",
    "JointLimitsTask",
    "JointRangeTask",
    "ManipulabilityTask",
    "ObstacleAvoidanceTask",
    "ObstacleForce",
    "ObstacleRepulsion",
    "ObstacleTerms",
    "PostureTask",
    "RelativeFrameTask",
    "SelfCollisionTask",
    "Stack",
    "StepResult",
    "SupportPolygonTask",
    "Task",
    "TaskRows",
    "TorqueController",
    "TorqueOptions",
    "TorqueResult",
    "TorqueTrajectory",
    "simulate_torque",
    "solve_ik",
]
