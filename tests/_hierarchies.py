"""Random hierarchies shared by the solver tests."""

from __future__ import annotations

import numpy as np

import hqp


def random_equality_hierarchy(
    rng: np.random.Generator, n: int, rows: list[int], *, rank_deficient: bool = False
) -> list[hqp.Level]:
    """Equality levels with the given row counts; low-rank blocks when asked."""
    levels = []
    for i, m in enumerate(rows):
        if rank_deficient and m >= 2:
            r = max(1, m // 2)
            A = rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
        else:
            A = rng.standard_normal((m, n))
        levels.append(hqp.Level(A=A, b=rng.standard_normal(m), name=f"L{i}"))
    return levels


def lexicographic_value(level: hqp.Level, x: np.ndarray) -> float:
    """The quantity a level minimises: squared residual plus squared violation."""
    return level.residual(x) ** 2 + level.violation(x) ** 2
