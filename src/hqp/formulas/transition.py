"""The lecture's task-priority transition for obstacle avoidance.

    q̇_TP = J_do⁺ ẋ_do + N'_o J⁺ ẋ_c
    N'_o = I − λ(d) J_do⁺ J_do
    λ(d) = (d_m / ||d||)ⁿ   if ||d|| ≥ d_m,   1 otherwise

Far from the obstacle (``λ → 0``) the primary task passes unprojected; once
closer than ``d_m`` (``λ = 1``) it is confined to the obstacle task's null
space. The weight rises continuously, so the joint velocity does not jump
when the priority changes.
"""

from __future__ import annotations

import math

import numpy as np

from hqp._checks import positive
from hqp.errors import InvalidOptionError
from hqp.linalg import nullspace_projector


def transition_lambda(distance: float, *, d_m: float, n: float = 1) -> float:
    """Transition weight λ(d) in [0, 1].

    Args:
        distance: ``||d||``, the obstacle distance in metres (≤ 0 means contact).
        d_m: Distance below which the obstacle task has full priority, metres, > 0.
        n: Exponent of the decay, > 0 (the lecture uses 1, 2, 3, ...).

    Raises:
        InvalidOptionError: ``d_m`` or ``n`` not positive and finite, or a NaN distance.
    """
    d_m = positive(d_m, "d_m (m)")
    n = positive(n, "n")
    if math.isnan(distance):
        raise InvalidOptionError("distance is NaN")
    if distance < d_m:
        return 1.0
    return (d_m / distance) ** n


def transition_projector(J: np.ndarray, lambda_: float) -> np.ndarray:
    """``N' = I − λ J⁺J``: the null-space projector of ``J``, blended by λ.

    Args:
        J: Obstacle-task Jacobian ``J_do``, shape (m, n).
        lambda_: λ(d) in [0, 1], e.g. from :func:`transition_lambda`.

    Raises:
        InvalidOptionError: λ outside [0, 1].
    """
    if not (0.0 <= lambda_ <= 1.0):
        raise InvalidOptionError(f"lambda_ must be in [0, 1], got {lambda_}")
    return nullspace_projector(J, alpha=lambda_)
