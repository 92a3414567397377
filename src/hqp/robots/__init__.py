"""Robot models and geometry for hqp: loading, per-tick kinematics, distances.

This layer wraps Pinocchio (kinematics, Jacobians, centre of mass, dynamics)
and coal (distances between collision primitives); it knows nothing of tasks::

    import hqp.robots as robots

    robot = robots.load("panda")                 # 7-DoF Franka, capsule geometry
    ball = robots.Sphere(0.05, position=[0.5, 0.0, 0.4], name="ball")
    state = robot.state(robot.q0)                # one kinematics pass per tick
    J = state.jacobian(robot.ee_frame)           # (6, nv), LOCAL_WORLD_ALIGNED
    for pair in state.distances([ball], max_distance=0.2):
        pair.distance, pair.normal, pair.jacobian   # J_d = n^T J_o, (nv,)

Modules: :mod:`~hqp.robots.robot` (:class:`Robot`), :mod:`~hqp.robots.state`
(:class:`RobotState`), :mod:`~hqp.robots.distances` (:class:`DistancePair`),
:mod:`~hqp.robots.obstacles`, :mod:`~hqp.robots.geometry` (capsule fitting,
self-collision pairs), :mod:`~hqp.robots.urdf` (:func:`from_urdf`) and
:mod:`~hqp.robots.presets` (one module per built-in robot).

Units: metres, radians, seconds. Frames: world unless stated. See ``docs/robots.md``.
"""

from hqp.errors import (
    ConfigurationInCollisionError,
    InvalidConfigurationError,
    InvalidGeometryError,
    RobotDataNotFoundError,
    StaleStateError,
    UnknownFrameError,
    UnknownRobotError,
)

from .data import share_dir as example_robot_data_share
from .distances import DistancePair
from .geometry import fit_capsule
from .obstacles import Box, Capsule, Obstacle, Sphere
from .presets import ROBOTS, available_robots, dual_panda, humanoid, load, panda, planar
from .robot import Robot
from .state import RobotState
from .urdf import from_urdf

__all__ = [
    "ROBOTS",
    "Box",
    "Capsule",
    "ConfigurationInCollisionError",
    "DistancePair",
    "InvalidConfigurationError",
    "InvalidGeometryError",
    "Obstacle",
    "Robot",
    "RobotDataNotFoundError",
    "RobotState",
    "Sphere",
    "StaleStateError",
    "UnknownFrameError",
    "UnknownRobotError",
    "available_robots",
    "dual_panda",
    "example_robot_data_share",
    "fit_capsule",
    "from_urdf",
    "humanoid",
    "load",
    "panda",
    "planar",
]
