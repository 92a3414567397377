"""Shared plumbing of the projector backends, which work on equality rows only.

Inequality rows are handled by an active set, the classic "clamping" of
inverse kinematics: solve with the equality rows; every inequality row the
result violates becomes an equality row at its nearest bound, at its level;
solve again, until no row is violated or every row is active. Rows never
leave the set, so this ends after at most one pass per inequality row. It
gives no optimality guarantee; backend ``"hqp"`` is the reference for
inequalities. Each level's number of enforced rows is reported in
:attr:`hqp.LevelResult.active_inequalities`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hqp.level import Level, row_violation

#: A task as the lecture writes it: Jacobian ``J_i`` (m_i, n) and target ``ẋ_i`` (m_i,).
Task = tuple[np.ndarray, np.ndarray]

#: Rows violated by more than this join the active set.
ACTIVE_SET_TOL = 1e-9

INEQUALITY_NOTE = (
    "inequality rows enforced by an active set (violated rows clamped to their "
    "nearest bound as equality rows, then re-solved); no optimality guarantee"
)


def solve_with_active_set(
    levels: tuple[Level, ...],
    solve_tasks: Callable[[list[Task]], np.ndarray],
) -> tuple[np.ndarray, list[int]]:
    """Run an equality-only method on a hierarchy that may hold inequality rows.

    Args:
        levels: Validated levels, highest priority first.
        solve_tasks: The method: list of ``(J_i, ẋ_i)`` → ``q̇``.

    Returns:
        ``(x, active)``: the method's result and, per level, the number of
        inequality rows enforced as equalities.
    """
    n = levels[0].n
    active = [np.zeros(lv.n_ineq, dtype=bool) for lv in levels]
    targets = [np.zeros(lv.n_ineq) for lv in levels]
    total = sum(lv.n_ineq for lv in levels)
    for _ in range(total + 1):
        tasks: list[Task] = []
        for lv, act, tgt in zip(levels, active, targets, strict=True):
            J = [np.zeros((0, n))] if lv.A is None else [lv.A]
            xd = [np.zeros(0)] if lv.b is None else [lv.b]
            if lv.C is not None:
                J.append(lv.C[act])
                xd.append(tgt[act])
            tasks.append((np.vstack(J), np.concatenate(xd)))
        x = solve_tasks(tasks)
        grew = False
        for lv, act, tgt in zip(levels, active, targets, strict=True):
            if lv.C is None:
                continue
            values = lv.C @ x
            new = ~act & (row_violation(values, lv.lower, lv.upper) > ACTIVE_SET_TOL)
            if new.any():
                tgt[new] = np.clip(values[new], lv.lower[new], lv.upper[new])
                act |= new
                grew = True
        if not grew:
            break
    return x, [int(a.sum()) for a in active]
