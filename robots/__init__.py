"""Robot models and geometry for hqp: loading, per-tick kinematics, distances.

This layer wraps Pinocchio (kinematics, Jacobians, centre of mass) and coal
(distances between collision primitives); it knows nothing of tasks::

    import hqp.robots as robots

    robot = robots.load("panda")                 # 7-DoF Franka, capsule geometry
    ball = robots.Sphere(0.05, position=[0.5, 0.0, 0.4], name="ball")
    state = robot.state(robot.q0)                # one kinematics pass per tick
    J = state.jacobian(robot.ee_frame)           # (6, nv), LOCAL_WORLD_ALIGNED
    for pair in state.distances([ball], max_distance=0.2):
        pair.distance, pair.normal, pair.jacobian   # J_d = n^T J_o, (nv,)

Off-line planning for robots with few joints (the lecture's path planning in
configuration space)::

    space = robots.free_space(arm, [ball], resolution=64)   # ES on a grid
    path = robots.plan_path(space, q_a, q_b)                 # wavefront descent

Units: metres, radians, seconds. Frames: world unless stated. See
``docs/robots.md`` and ``docs/planning.md``.
"""

from ._data import share_dir as example_robot_data_share
from ._errors import (
    ConfigurationInCollisionError,
    InvalidConfigurationError,
    InvalidGeometryError,
    RobotDataNotFoundError,
    StaleStateError,
    UnknownFrameError,
    UnknownRobotError,
)
from ._geometry import fit_capsule
from ._loaders import (
    ROBOTS,
    available_robots,
    dual_panda,
    from_urdf,
    humanoid,
    load,
    panda,
    planar,
)
from .cspace import FreeSpace, PathResult, free_space, plan_path
from .obstacles import Box, Capsule, Obstacle, Sphere
from .robot import Robot
from .state import DistancePair, RobotState

__all__ = [
    "ROBOTS",
    "Box",
    "Capsule",
    "ConfigurationInCollisionError",
    "DistancePair",
    "FreeSpace",
    "InvalidConfigurationError",
    "InvalidGeometryError",
    "Obstacle",
    "PathResult",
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
    "free_space",
    "from_urdf",
    "humanoid",
    "load",
    "panda",
    "plan_path",
    "planar",
]
