"""Backend ``"hqp"``: the strict hierarchical QP cascade.

Level ``k`` is solved as one QP over the freedom the levels above leave::

    min_{x, v}  ||A_k x − b_k||² + ||v||²
    s.t.        lower_k ≤ C_k x + v ≤ upper_k          (v: this level's violation)
                A_j x = A_j x*_j                       for every j < k
                C_j x at the slack reached above       for every j < k

(Kanoun, Lamiraux & Wieber 2011). Holding the optimum of every level above
fixed means a lower level can never degrade a higher one.

The equality part of the constraints above is carried as a particular
solution ``x_p`` and an orthonormal null-space basis ``Z``: the level's
variable is ``z`` in ``x = x_p + Z z``, which removes the (often linearly
dependent) equalities from the QP altogether. Inequality rows of a level that
stay violated at its optimum have a unique value at every optimum (the
optimal slack of a strictly convex objective is unique), so they join the
equalities; the satisfied ones remain inequalities for every level below,
their bounds widened by the solver's last few ulps so that ``z = 0`` is
always feasible for the next level.

Levels without inequality rows, and with none inherited, are solved in closed
form by a pseudo-inverse of ``A_k Z``: the minimum-norm least-squares step.
A last QP (or projection) picks the minimum-norm ``x`` among all the
lexicographic optima; it moves only inside the set they define.
"""

from __future__ import annotations

import time

import numpy as np

from hqp.level import Level, row_violation
from hqp.linalg import nullspace_basis, pinv
from hqp.qp import solve_qp

#: Inequality rows violated by more than this at a level's optimum are held as
#: equalities below (conditioning only: the widened inequality is equivalent).
VIOLATED_ROW_TOL = 1e-7


def _two_sided_to_one_sided(
    G: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``lo ≤ G z ≤ hi`` as ``G' z ≤ h'``, dropping the infinite sides."""
    up = np.isfinite(hi)
    dn = np.isfinite(lo)
    return np.vstack([G[up], -G[dn]]), np.concatenate([hi[up], -lo[dn]])


class _Inherited:
    """Inequality rows held from higher levels: ``lower ≤ C x ≤ upper``."""

    def __init__(self, n: int) -> None:
        self.C = np.zeros((0, n))
        self.lower = np.zeros(0)
        self.upper = np.zeros(0)

    def add(self, C: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.C = np.vstack([self.C, C])
        self.lower = np.concatenate([self.lower, lower])
        self.upper = np.concatenate([self.upper, upper])

    def include(self, x: np.ndarray) -> None:
        """Widen the bounds to contain ``x`` (absorbs the solver's residual error)."""
        if self.C.shape[0]:
            values = self.C @ x
            self.lower = np.minimum(self.lower, values)
            self.upper = np.maximum(self.upper, values)

    def __len__(self) -> int:
        return self.C.shape[0]


def solve_cascade(
    levels: tuple[Level, ...], *, solver: str
) -> tuple[np.ndarray, list[str], list[float], list[str]]:
    """Solve the hierarchy lexicographically.

    Args:
        levels: Validated levels of equal width ``n``, highest priority first.
        solver: Installed qpsolvers solver name.

    Returns:
        ``(x, methods, times, failed)``: the minimum-norm lexicographic optimum,
        the method per level (``"svd"``, ``"qp"``, ``"none"``), the wall time
        per level in seconds, and per level ``"ok"`` or ``"failed"``.
    """
    n = levels[0].n
    x = np.zeros(n)
    Z = np.eye(n)
    inherited = _Inherited(n)
    methods: list[str] = []
    times: list[float] = []
    outcome: list[str] = []

    for level in levels:
        t0 = time.perf_counter()
        r = Z.shape[1]
        if r == 0:
            methods.append("none")
            outcome.append("ok")
            times.append(time.perf_counter() - t0)
            continue

        M = level.A @ Z if level.A is not None else np.zeros((0, r))
        rhs = level.b - level.A @ x if level.A is not None else np.zeros(0)
        p = level.n_ineq

        if p == 0 and len(inherited) == 0:
            z = pinv(M) @ rhs
            methods.append("svd")
            failed = False
        else:
            z = _level_qp(level, x, Z, M, rhs, inherited, solver=solver)
            methods.append("qp")
            failed = z is None
        if failed:
            # Keep the higher levels' solution and hold nothing for this level,
            # so the levels below keep all the freedom they had.
            outcome.append("failed")
            times.append(time.perf_counter() - t0)
            continue
        x_new = x + Z @ z

        # Hold this level's optimum for every level below.
        held = [M]
        if p:
            values = level.C @ x_new
            viol = row_violation(values, level.lower, level.upper)
            violated = viol > VIOLATED_ROW_TOL
            held.append(level.C[violated] @ Z)
            inherited.add(
                level.C[~violated],
                np.minimum(level.lower[~violated], values[~violated]),
                np.maximum(level.upper[~violated], values[~violated]),
            )
        inherited.include(x_new)
        E = np.vstack(held)
        if E.shape[0]:
            Z = Z @ nullspace_basis(E)
        x = x_new
        outcome.append("ok")
        times.append(time.perf_counter() - t0)

    x = _minimum_norm(x, Z, inherited, solver=solver)
    return x, methods, times, outcome


def _level_qp(
    level: Level,
    x: np.ndarray,
    Z: np.ndarray,
    M: np.ndarray,
    rhs: np.ndarray,
    inherited: _Inherited,
    *,
    solver: str,
) -> np.ndarray | None:
    """Solve one level's QP in ``(z, v)``; return ``z`` or ``None`` on failure."""
    r = Z.shape[1]
    p = level.n_ineq
    # Variables y = [z (r), v (p)]; objective ½||M z − rhs||² + ½||v||².
    P = np.zeros((r + p, r + p))
    P[:r, :r] = M.T @ M
    P[r:, r:] = np.eye(p)
    q = np.concatenate([-(M.T @ rhs), np.zeros(p)])

    blocks_G = []
    blocks_h = []
    if p:
        # lower − C x ≤ C Z z + v ≤ upper − C x
        Cx = level.C @ x
        Gk = np.hstack([level.C @ Z, np.eye(p)])
        G1, h1 = _two_sided_to_one_sided(Gk, level.lower - Cx, level.upper - Cx)
        blocks_G.append(G1)
        blocks_h.append(h1)
    if len(inherited):
        Cx = inherited.C @ x
        Gi = np.hstack([inherited.C @ Z, np.zeros((len(inherited), p))])
        G2, h2 = _two_sided_to_one_sided(Gi, inherited.lower - Cx, inherited.upper - Cx)
        blocks_G.append(G2)
        blocks_h.append(h2)
    G = np.vstack(blocks_G) if blocks_G else None
    h = np.concatenate(blocks_h) if blocks_h else None
    y = solve_qp(P, q, G, h, solver=solver)
    return None if y is None else y[:r]


def _minimum_norm(
    x: np.ndarray, Z: np.ndarray, inherited: _Inherited, *, solver: str
) -> np.ndarray:
    """The minimum-norm point of ``{x + Z z}`` that keeps every inherited inequality."""
    r = Z.shape[1]
    if r == 0:
        return x
    x_proj = x - Z @ (Z.T @ x)
    if len(inherited) == 0:
        return x_proj
    values = inherited.C @ x_proj
    if np.all(values >= inherited.lower) and np.all(values <= inherited.upper):
        return x_proj
    # min ½||x + Z z||² = ½ zᵀz + (Zᵀx)ᵀz + const   (ZᵀZ = I)
    Cx = inherited.C @ x
    G, h = _two_sided_to_one_sided(inherited.C @ Z, inherited.lower - Cx, inherited.upper - Cx)
    z = solve_qp(np.eye(r), Z.T @ x, G, h, solver=solver)
    return x if z is None else x + Z @ z
