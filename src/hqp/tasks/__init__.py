"""Tasks, limits and stacks: what a robot should do, and in which order.

A :class:`Task` reads one :class:`hqp.robots.RobotState` and writes equality
rows ``J q̇ = ẋ* + gain · e``; a :class:`Limit` writes inequality rows
``lower ≤ C q̇ ≤ upper`` that every level below it keeps; a :class:`Stack`
orders them by priority::

    import hqp.robots, hqp.tasks as tasks

    robot = hqp.robots.load("panda")
    ee = tasks.FrameTask(robot.ee_frame, target, mode="pose", gain=2.0)
    stack = tasks.Stack([tasks.JointLimit(robot), ee, tasks.PostureTask(robot, robot.q0)])
    stack = ee / tasks.PostureTask(robot, robot.q0) << tasks.JointLimit(robot)  # the same levels

``/`` (above), ``+`` (one level), ``w * task`` (weight), ``task % rows`` and
``stack << limit`` build stacks as expressions (:mod:`hqp.tasks.expressions`).

The controllers that turn a stack into joint velocities or torques are in
:mod:`hqp.control`. Formulas beside each class: ``docs/tasks.md``.
"""

from hqp.errors import InvalidTargetError

from .base import Constraint, Limit, Measurement, Objective, StackItem, Task, Tick
from .collision import CollisionLimit, ObstacleLimit, SelfCollisionLimit
from .com import ComTask
from .expressions import TaskRows, WeightedTask, format_stack, parse_stack
from .frame import FrameTask, RelativeFrameTask
from .limits import JointLimit
from .posture import JointRangeTask, ManipulabilityTask, PostureTask
from .stack import Levels, Stack
from .support import SupportPolygonLimit

__all__ = [
    "CollisionLimit",
    "ComTask",
    "Constraint",
    "FrameTask",
    "InvalidTargetError",
    "JointLimit",
    "JointRangeTask",
    "Levels",
    "Limit",
    "ManipulabilityTask",
    "Measurement",
    "Objective",
    "ObstacleLimit",
    "PostureTask",
    "RelativeFrameTask",
    "SelfCollisionLimit",
    "Stack",
    "StackItem",
    "SupportPolygonLimit",
    "Task",
    "TaskRows",
    "Tick",
    "WeightedTask",
    "format_stack",
    "parse_stack",
]
