"""Backends ``"dls_extended"`` and ``"priority_dls"``: damped least squares on the stacked tasks.

DLS extended Jacobian::

    q̇ = J_E^# ẋ_E,   J_E^# = J_Eᵀ (J_E J_Eᵀ + λ² I)⁻¹

Extended priority DLS::

    J_E^# = J_Eᵀ (J_E J_Eᵀ + λ² P)⁻¹,   P = diag(p₁ I₁, …, p_k I_k)

Damping bounds the joint velocity near singularities at the price of a
tracking error (``λ → 0`` recovers ``"extended"``). ``P`` damps each task
by its own weight: by the push-through identity ``J_E^#`` minimises
``Σ_i ||J_i q̇ − ẋ_i||² / p_i + λ² ||q̇||²``, so a task with a small ``p_i``
is met first. With ``p₁ ≪ p₂ ≪ …`` (and ``λ² ≪ 1/p_k``) it approaches
strict priority, but it is a weighting, never a strict hierarchy.

Both are computed through the SVD of ``P^{-1/2} J_E`` rather than by
inverting ``J_E J_Eᵀ + λ² P``, whose condition number is squared. The
homogeneous term ``(I − J_E⁺J_E) φ̇`` (``phi_dot``) uses the undamped
pseudo-inverse, as the lecture writes it: the damped ``J_E^# J_E`` is not a
projector, and ``φ̇`` would leak into the tasks.
"""

from __future__ import annotations

import numpy as np

from hqp.backends._equality import Task
from hqp.backends.extended import homogeneous, stack
from hqp.linalg import damped_pinv


def dls_extended(
    tasks: list[Task], *, damping: float, phi_dot: np.ndarray | None = None
) -> np.ndarray:
    """Joint velocity by the DLS extended Jacobian method.

    Args:
        tasks: ``(J_i, ẋ_i)`` per level; the order does not matter.
        damping: λ ≥ 0.
        phi_dot: ``φ̇`` (n,) of the homogeneous term; ``None`` for 0.

    Returns:
        ``q̇`` of shape (n,).
    """
    J_E, xd_E = stack(tasks)
    return damped_pinv(J_E, damping) @ xd_E + homogeneous(J_E, phi_dot)


def priority_dls(
    tasks: list[Task],
    *,
    damping: float,
    priority_weights: tuple[float, ...],
    phi_dot: np.ndarray | None = None,
) -> np.ndarray:
    """Joint velocity by the extended priority DLS method.

    Args:
        tasks: ``(J_i, ẋ_i)`` per level, highest priority first.
        damping: λ ≥ 0.
        priority_weights: ``(p₁, …, p_k)``, one positive weight per level;
            a smaller weight means a higher priority.
        phi_dot: ``φ̇`` (n,) of the homogeneous term; ``None`` for 0.

    Returns:
        ``q̇`` of shape (n,).
    """
    J_E, xd_E = stack(tasks)
    p = np.concatenate(
        [np.full(J.shape[0], w) for (J, _), w in zip(tasks, priority_weights, strict=True)]
    )
    s = 1.0 / np.sqrt(p)  # P^{-1/2}
    # J_Eᵀ(J_E J_Eᵀ + λ²P)⁻¹ = J̃ᵀ(J̃ J̃ᵀ + λ²I)⁻¹ P^{-1/2},  J̃ = P^{-1/2} J_E
    return damped_pinv(J_E * s[:, None], damping) @ (s * xd_E) + homogeneous(J_E, phi_dot)
