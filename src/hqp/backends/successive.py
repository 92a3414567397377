"""Backend ``"successive"``: recursive null-space projection (the lecture's product formula).

    q̇ = J₁⁺ẋ₁ + Σ_{i=2..k} ( Π_{j=1..i-1} (I − α J_j⁺J_j) ) J_i⁺ẋ_i

Each task's joint velocity ``J_i⁺ẋ_i`` is projected into the null space of
every higher task *separately*. The product of projectors is not the
projector onto the intersection of their null spaces unless the tasks'
rows are mutually orthogonal, so a lower task can disturb a higher one:
the method is not strictly prioritised in general.

With ``α < 1`` (the lecture's soft blend ``I − α J⁺J``), a lower task leaks
into the range of the higher one in proportion to ``1 − α``.
"""

from __future__ import annotations

import numpy as np

from hqp.backends._equality import Task
from hqp.linalg import nullspace_projector, pinv


def successive(
    tasks: list[Task], *, alpha: float = 1.0, phi_dot: np.ndarray | None = None
) -> np.ndarray:
    """Joint velocity by the successive approach.

    Args:
        tasks: ``(J_i, ẋ_i)`` per level, highest priority first.
        alpha: Blend α of each projector ``I − α J_i⁺J_i``.
        phi_dot: ``φ̇`` (n,), projected through every level's projector and
            added: ``+ Π_i (I − α J_i⁺J_i) φ̇``; ``None`` for none.

    Returns:
        ``q̇`` of shape (n,).
    """
    n = tasks[0][0].shape[1]
    q = np.zeros(n)
    N = np.eye(n)  # Π_{j<i} (I − α J_j⁺J_j)
    for J, xd in tasks:
        q += N @ (pinv(J) @ xd)
        N = N @ nullspace_projector(J, alpha=alpha)
    if phi_dot is not None:
        q += N @ phi_dot
    return q
