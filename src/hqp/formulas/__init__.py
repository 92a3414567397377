"""The lecture's closed-form control laws, arrays in and arrays out.

These sit beside the solver core (they use only :mod:`hqp.linalg`) and know
nothing of robots:

- :func:`obstacle_velocity`: the velocity strategies for obstacle avoidance
  (exact, redefined space, approximate, task-priority transition);
- :func:`transition_lambda` and :func:`transition_projector`: λ(d) and
  ``N' = I − λ J⁺J``;
- the torque level: :func:`dynamically_consistent_pinv` (``J̄``),
  :func:`dynamic_nullspace_projector` (``N̄``), :func:`operational_space_torque`,
  :func:`virtual_force_torque`, :func:`obstacle_torque` and
  :func:`operational_space_disturbance`.

Formulas beside each function; derivations in ``docs/theory.md`` and
``docs/dynamics.md``.
"""

from hqp.formulas.dynamics import (
    dynamic_nullspace_projector,
    dynamically_consistent_pinv,
    gain_matrix,
    obstacle_torque,
    operational_space_disturbance,
    operational_space_torque,
    virtual_force_torque,
)
from hqp.formulas.obstacle import (
    OBSTACLE_FORMULAS,
    ObstacleFormula,
    ObstacleTerms,
    obstacle_velocity,
)
from hqp.formulas.transition import transition_lambda, transition_projector

__all__ = [
    "OBSTACLE_FORMULAS",
    "ObstacleFormula",
    "ObstacleTerms",
    "dynamic_nullspace_projector",
    "dynamically_consistent_pinv",
    "gain_matrix",
    "obstacle_torque",
    "obstacle_velocity",
    "operational_space_disturbance",
    "operational_space_torque",
    "transition_lambda",
    "transition_projector",
    "virtual_force_torque",
]
