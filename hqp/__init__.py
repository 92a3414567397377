"""hqp: prioritised (hierarchical) task control of redundant robots.

The solver core takes arrays and returns arrays; it knows nothing of robots::

    import hqp
    levels = [hqp.Level(A=J1, b=xd1, name="ee"), hqp.Level(A=J2, b=xd2)]
    sol = hqp.solve(levels)              # strict QP cascade, ProxQP
    sol.x, sol.levels[0].residual

Torque-level formulas (operational-space control, virtual forces) are in
:mod:`hqp.dynamics`. Robot models live in :mod:`hqp.robots`, tasks in :mod:`hqp.tasks`.
"""

from hqp.dynamics import (
    dynamic_nullspace_projector,
    dynamically_consistent_pinv,
    obstacle_torque,
    operational_space_disturbance,
    operational_space_torque,
    virtual_force_torque,
)
from hqp.errors import (
    HQPError,
    InvalidDynamicsError,
    InvalidHierarchyError,
    InvalidLevelError,
    InvalidOptionError,
    UnknownBackendError,
    UnknownSolverError,
)
from hqp.level import Level
from hqp.linalg import damped_pinv, nullspace_basis, nullspace_projector, pinv
from hqp.obstacle import OBSTACLE_FORMULAS, obstacle_velocity
from hqp.qp import DEFAULT_SOLVER, installed_solvers
from hqp.solution import LevelResult, LevelStatus, Solution
from hqp.solve import BACKENDS, DEFAULT_DAMPING, DEFAULT_TOLERANCE, solve
from hqp.transition import transition_lambda, transition_projector

__version__ = "0.1.0"

__all__ = [
    "BACKENDS",
    "DEFAULT_DAMPING",
    "DEFAULT_SOLVER",
    "DEFAULT_TOLERANCE",
    "OBSTACLE_FORMULAS",
    "HQPError",
    "InvalidDynamicsError",
    "InvalidHierarchyError",
    "InvalidLevelError",
    "InvalidOptionError",
    "Level",
    "LevelResult",
    "LevelStatus",
    "Solution",
    "UnknownBackendError",
    "UnknownSolverError",
    "__version__",
    "damped_pinv",
    "dynamic_nullspace_projector",
    "dynamically_consistent_pinv",
    "installed_solvers",
    "nullspace_basis",
    "nullspace_projector",
    "obstacle_torque",
    "obstacle_velocity",
    "operational_space_disturbance",
    "operational_space_torque",
    "pinv",
    "solve",
    "transition_lambda",
    "transition_projector",
    "virtual_force_torque",
]
