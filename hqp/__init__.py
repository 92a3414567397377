"""hqp: prioritised (hierarchical) task control of redundant robots.

The solver core takes arrays and returns arrays; it knows nothing of robots::

    import hqp
    levels = [hqp.Level(A=J1, b=xd1, name="ee"), hqp.Level(A=J2, b=xd2)]
    sol = hqp.solve(levels)              # strict QP cascade, ProxQP
    sol.x, sol.levels[0].residual

Robot models live in :mod:`hqp.robots`, tasks in :mod:`hqp.tasks`.
"""

from hqp.errors import (
    HQPError,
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
    "installed_solvers",
    "nullspace_basis",
    "nullspace_projector",
    "obstacle_velocity",
    "pinv",
    "solve",
    "transition_lambda",
    "transition_projector",
]
