"""Backend ``"extended"``: all tasks stacked with equal priority.

    q̇ = J_E⁺ ẋ_E,   J_E = [J₁ᵀ, …, J_kᵀ]ᵀ,   ẋ_E = [ẋ₁ᵀ, …, ẋ_kᵀ]ᵀ

With the homogeneous part ``(I − J_E⁺J_E) φ̇`` (``phi_dot``; 0 by default,
the minimum-norm least-squares solution of the stacked system). When the tasks
conflict, every task absorbs part of the error: nothing is prioritised.
"""

from __future__ import annotations

import numpy as np

from hqp.backends._equality import Task
from hqp.linalg import nullspace_projector, pinv


def stack(tasks: list[Task]) -> tuple[np.ndarray, np.ndarray]:
    """``(J_E, ẋ_E)``: the tasks' rows stacked in priority order."""
    return np.vstack([J for J, _ in tasks]), np.concatenate([xd for _, xd in tasks])


def extended(tasks: list[Task], *, phi_dot: np.ndarray | None = None) -> np.ndarray:
    """Joint velocity by the extended Jacobian method.

    Args:
        tasks: ``(J_i, ẋ_i)`` per level; the order does not matter.
        phi_dot: ``φ̇`` (n,) of the homogeneous term ``(I − J_E⁺J_E) φ̇``; ``None`` for 0.

    Returns:
        ``q̇`` of shape (n,).
    """
    J_E, xd_E = stack(tasks)
    return pinv(J_E) @ xd_E + homogeneous(J_E, phi_dot)


def homogeneous(J_E: np.ndarray, phi_dot: np.ndarray | None) -> np.ndarray | float:
    """``(I − J_E⁺J_E) φ̇`` with the undamped pseudo-inverse (0 when ``φ̇`` is ``None``)."""
    if phi_dot is None:
        return 0.0
    return nullspace_projector(J_E) @ phi_dot
