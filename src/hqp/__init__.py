"""hqp: prioritised (hierarchical) task control of redundant robots.

The solver core takes arrays and returns arrays; it knows nothing of robots::

    import hqp
    levels = [hqp.Level(A=J1, b=xd1, name="ee"), hqp.Level(A=J2, b=xd2)]
    sol = hqp.solve(levels)              # strict QP cascade
    sol.x, sol.levels[0].residual

The layers above it, each importing only the ones below:

- :mod:`hqp.formulas`: the lecture's closed forms (obstacle velocity
  strategies, λ(d), operational-space and virtual-force torques);
- :mod:`hqp.robots`: Pinocchio models, collision geometry, per-tick kinematics
  and distances (``pip install "hqp[robots]"``);
- :mod:`hqp.tasks`: tasks, limits and stacks;
- :mod:`hqp.control`: the velocity and torque controllers, one differential
  step, inverse kinematics, simulation;
- :mod:`hqp.planning`: configuration-space planning;
- :mod:`hqp.demos`: the browser demo (``pip install "hqp[demo]"``, ``hqp demo``).

Log records (solver fallbacks, degraded solves, the demo server) go to the
``"hqp"`` logger; hqp installs no handler of its own.
"""

import importlib.metadata
import logging

from hqp.errors import (
    ConfigurationInCollisionError,
    HQPError,
    InvalidConfigurationError,
    InvalidDynamicsError,
    InvalidGeometryError,
    InvalidHierarchyError,
    InvalidInputError,
    InvalidLevelError,
    InvalidOptionError,
    InvalidStackFileError,
    InvalidTargetError,
    NonFiniteResultError,
    RobotDataNotFoundError,
    StaleStateError,
    UnknownBackendError,
    UnknownFrameError,
    UnknownRobotError,
    UnknownSolverError,
)
from hqp.level import Level
from hqp.linalg import damped_pinv, nullspace_basis, nullspace_projector, pinv
from hqp.qp import DEFAULT_SOLVER, installed_solvers
from hqp.solution import LevelResult, LevelStatus, Solution
from hqp.solve import BACKENDS, DEFAULT_DAMPING, DEFAULT_TOLERANCE, solve
from hqp.warm_start import WarmStart

try:
    __version__ = importlib.metadata.version("hqp")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a source tree on sys.path
    __version__ = "0+unknown"

logging.getLogger("hqp").addHandler(logging.NullHandler())

__all__ = [
    "BACKENDS",
    "DEFAULT_DAMPING",
    "DEFAULT_SOLVER",
    "DEFAULT_TOLERANCE",
    "ConfigurationInCollisionError",
    "HQPError",
    "InvalidConfigurationError",
    "InvalidDynamicsError",
    "InvalidGeometryError",
    "InvalidHierarchyError",
    "InvalidInputError",
    "InvalidLevelError",
    "InvalidOptionError",
    "InvalidStackFileError",
    "InvalidTargetError",
    "Level",
    "LevelResult",
    "LevelStatus",
    "NonFiniteResultError",
    "RobotDataNotFoundError",
    "Solution",
    "StaleStateError",
    "UnknownBackendError",
    "UnknownFrameError",
    "UnknownRobotError",
    "UnknownSolverError",
    "WarmStart",
    "__version__",
    "damped_pinv",
    "installed_solvers",
    "nullspace_basis",
    "nullspace_projector",
    "pinv",
    "solve",
]
