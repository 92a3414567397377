"""Backend ``"augmented"``: the augmented-Jacobian recursion (strict priority).

    q̇₁ = J₁⁺ẋ₁
    q̇_i = q̇_{i−1} + ( J_i (I − J_{A,i−1}⁺ J_{A,i−1}) )⁺ (ẋ_i − J_i q̇_{i−1})
    J_{A,i} = [J₁ᵀ, …, J_iᵀ]ᵀ

The correction of task ``i`` lies in the null space of all higher tasks
together, so it never disturbs them; task ``i`` is met only as far as the
freedom left allows. On equality rows this is the same minimum-norm
lexicographic optimum as backend ``"hqp"``.
"""

from __future__ import annotations

import numpy as np

from hqp.backends._equality import Task
from hqp.linalg import nullspace_projector, pinv


def augmented(tasks: list[Task], *, phi_dot: np.ndarray | None = None) -> np.ndarray:
    """Joint velocity by the augmented approach.

    Args:
        tasks: ``(J_i, ẋ_i)`` per level, highest priority first.
        phi_dot: ``φ̇`` (n,), added in the null space of every task,
            ``+ (I − J_A⁺J_A) φ̇`` with ``J_A`` all the tasks stacked; ``None`` for none.

    Returns:
        ``q̇`` of shape (n,).
    """
    n = tasks[0][0].shape[1]
    q = np.zeros(n)
    J_A = np.zeros((0, n))
    for J, xd in tasks:
        N_A = nullspace_projector(J_A)  # I − J_A⁺ J_A of the tasks above
        q = q + pinv(J @ N_A) @ (xd - J @ q)
        J_A = np.vstack([J_A, J])
    if phi_dot is not None:
        q = q + nullspace_projector(J_A) @ phi_dot
    return q
