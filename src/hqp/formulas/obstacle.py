"""The lecture's velocity strategies for obstacle avoidance (arrays in, arrays out).

Notation (lecture 4): ``J`` and ``ẋ_c`` are the primary (tracking) task,
``N = I − J⁺J`` its null-space projector; ``J_o`` (3k × n) stacks the linear
Jacobians of the k critical points on the robot, ``ẋ_o`` (3k) their desired
escape velocities; ``J_do = n_oᵀ J_o`` (k × n) and ``ẋ_do`` (k) are the same
in the redefined, one-dimensional space along each obstacle normal
``n_o = d_o / ||d_o||``.

- exact solution, common approach:   ``q̇ = J⁺ẋ_c + (J_o N)⁺ (ẋ_o − J_o J⁺ẋ_c)``
- exact solution, redefined space:   ``q̇ = J⁺ẋ_c + (J_do N)⁺ (ẋ_do − J_do J⁺ẋ_c)``
- approximate solution:              ``q̇ = J⁺ẋ_c + N J_do⁺ ẋ_do``
- task-priority transition:          ``q̇ = J_do⁺ ẋ_do + N'_o J⁺ ẋ_c``,
  ``N'_o = I − λ(d) J_do⁺ J_do``

The exact solutions never disturb the primary task (the obstacle motion
lives in ``N``); they meet the obstacle task only as far as the redundancy
allows. The approximate one projects a joint velocity computed without
regard to the primary task, so it is cheaper but meets the obstacle task
only partly. The transition puts the obstacle first and lets the primary
task pass through as the obstacle recedes (``λ → 0``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from hqp._checks import non_negative
from hqp.errors import InvalidOptionError
from hqp.formulas.transition import transition_projector
from hqp.linalg import damped_pinv, nullspace_projector, pinv

#: Critical-point rows this parallel (|cos| of their unit rows) are one point.
PARALLEL_CRITICAL_POINTS = 0.995


@dataclass(frozen=True)
class ObstacleTerms:
    """The lecture's obstacle quantities for the k critical points of one tick.

    Attributes:
        J_o: (3k, n) linear Jacobians of the critical points (relative to the
            other body's point for a self pair), world frame.
        xd_o: (3k,) desired escape velocities ``ẋ_do n_o`` (m/s, world frame).
        J_do: (k, n) ``n_oᵀ J_o``.
        xd_do: (k,) desired escape speeds along the normals (m/s).
        distances: (k,) distances (m).
    """

    J_o: np.ndarray
    xd_o: np.ndarray
    J_do: np.ndarray
    xd_do: np.ndarray
    distances: np.ndarray

    @classmethod
    def empty(cls, n: int) -> ObstacleTerms:
        """No critical point (k = 0) for ``n`` joint velocities."""
        z = np.zeros((0, n))
        return cls(z, np.zeros(0), z, np.zeros(0), np.zeros(0))

    def deduplicated(self, *, parallel: float = PARALLEL_CRITICAL_POINTS) -> ObstacleTerms:
        """The critical points without near-duplicates, the nearest of each kept.

        A ball by a joint has a closest point on each of the two capsules that
        meet there, with nearly the same row ``J_do``: two rows asking the one
        direction twice, and ``σ_min(J_do N) ≈ 0`` makes the undamped formulas
        answer with tens of rad/s. Rows whose unit vectors have
        ``|cos| ≥ parallel`` count as one critical point.
        """
        k = self.J_do.shape[0]
        if k < 2:
            return self
        norms = np.linalg.norm(self.J_do, axis=1)
        unit = self.J_do / np.where(norms > 0.0, norms, 1.0)[:, None]
        kept: list[int] = []
        for i in np.argsort(self.distances, kind="stable"):
            if norms[i] == 0.0 or all(abs(float(unit[i] @ unit[j])) < parallel for j in kept):
                kept.append(int(i))
        if len(kept) == k:
            return self
        kept.sort()
        rows3 = np.concatenate([np.arange(3 * i, 3 * i + 3) for i in kept])
        return ObstacleTerms(
            self.J_o[rows3],
            self.xd_o[rows3],
            self.J_do[kept],
            self.xd_do[kept],
            self.distances[kept],
        )

    @classmethod
    def merge(cls, terms: Sequence[ObstacleTerms], n: int) -> ObstacleTerms:
        """All critical points of several sources, stacked in order."""
        if not terms:
            return cls.empty(n)
        return cls(
            np.vstack([t.J_o for t in terms]),
            np.concatenate([t.xd_o for t in terms]),
            np.vstack([t.J_do for t in terms]),
            np.concatenate([t.xd_do for t in terms]),
            np.concatenate([t.distances for t in terms]),
        )


#: The formulas :func:`obstacle_velocity` implements.
OBSTACLE_FORMULAS: tuple[str, ...] = ("exact", "redefined", "approximate", "transition")

ObstacleFormula = Literal["exact", "redefined", "approximate", "transition"]


def obstacle_velocity(
    formula: ObstacleFormula,
    J: np.ndarray,
    xd_c: np.ndarray,
    *,
    J_o: np.ndarray,
    xd_o: np.ndarray,
    J_do: np.ndarray,
    xd_do: np.ndarray,
    lambda_: float = 1.0,
    damping: float = 0.0,
) -> np.ndarray:
    """Joint velocity of the primary task plus obstacle avoidance, by the lecture's formulas.

    Args:
        formula: ``"exact"``, ``"redefined"``, ``"approximate"`` or ``"transition"``.
        J: Primary task Jacobian (m, n).
        xd_c: Primary task velocity ẋ_c (m,).
        J_o: Critical points' linear Jacobians, stacked (3k, n) (``"exact"``).
        xd_o: Their escape velocities (3k,), world frame, m/s (``"exact"``).
        J_do: ``n_oᵀ J_o`` per critical point (k, n).
        xd_do: Escape speeds along each normal (k,), m/s.
        lambda_: λ(d) in [0, 1] for ``"transition"`` (see :func:`hqp.formulas.transition_lambda`).
        damping: λ ≥ 0 of the obstacle terms' inverses, the lecture's DLS
            applied there: ``(J_o N)^#``, ``(J_do N)^#``, ``J_do^#`` become
            ``Mᵀ(M Mᵀ + λ²I)⁻¹``, so an obstacle row nearly spanned by the
            primary task (``σ_min(J_do N) → 0``) gives a bounded velocity
            instead of tens of rad/s. The primary task's ``J⁺`` and the
            projector ``N`` stay exact. 0 (default): the formulas verbatim.

    Returns:
        ``q̇`` (n,). With no critical point (k = 0) every formula gives ``J⁺ẋ_c``.

    Raises:
        InvalidOptionError: Unknown formula.
    """
    if formula not in OBSTACLE_FORMULAS:
        raise InvalidOptionError(
            f"unknown obstacle formula {formula!r}; choose one of {list(OBSTACLE_FORMULAS)}"
        )
    lam = non_negative(damping, "damping")
    q_c = pinv(J) @ xd_c
    if J_do.shape[0] == 0:
        return q_c
    if formula == "transition":
        return damped_pinv(J_do, lam) @ xd_do + transition_projector(J_do, lambda_) @ q_c
    N = nullspace_projector(J)
    if formula == "exact":
        return q_c + damped_pinv(J_o @ N, lam) @ (xd_o - J_o @ q_c)
    if formula == "redefined":
        return q_c + damped_pinv(J_do @ N, lam) @ (xd_do - J_do @ q_c)
    return q_c + N @ (damped_pinv(J_do, lam) @ xd_do)
