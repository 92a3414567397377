"""Property-based tests: the cascade reaches the lexicographic optimum, level by level.

The oracle is independent of the cascade: it solves each level as one QP in
the full space ``(x, w, v)`` with the higher levels' optimal residuals ``w*``
and slacks ``v*`` written as explicit constraints (Kanoun et al.'s literal
formulation), with no null-space elimination, no row classification and no
closed-form shortcut.
"""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
from _hierarchies import lexicographic_value
from hypothesis import given
from hypothesis import strategies as st

import hqp

warnings.filterwarnings("ignore", message="Converted matrix", module="qpsolvers")

SOLVERS = [s for s in ("proxqp", "daqp", "quadprog", "osqp") if s in hqp.installed_solvers()]


@st.composite
def hierarchies(draw):
    n = draw(st.integers(1, 6))
    k = draw(st.integers(1, 4))
    small = st.integers(-2, 2)
    levels = []
    for i in range(k):
        m = draw(st.integers(0, 3))
        p = draw(st.integers(0, 3))
        if m + p == 0:
            m = 1
        kwargs = {"name": f"L{i}"}
        if m:
            kwargs["A"] = np.array(
                draw(st.lists(st.lists(small, min_size=n, max_size=n), min_size=m, max_size=m)),
                dtype=float,
            )
            kwargs["b"] = np.array(
                draw(st.lists(st.integers(-3, 3), min_size=m, max_size=m)), dtype=float
            )
        if p:
            kwargs["C"] = np.array(
                draw(st.lists(st.lists(small, min_size=n, max_size=n), min_size=p, max_size=p)),
                dtype=float,
            )
            lo = np.array(draw(st.lists(st.integers(-3, 3), min_size=p, max_size=p)), dtype=float)
            width = np.array(draw(st.lists(st.integers(0, 4), min_size=p, max_size=p)), dtype=float)
            hi = lo + width
            sides = draw(
                st.lists(st.sampled_from(["both", "lower", "upper"]), min_size=p, max_size=p)
            )
            lo = np.where([s == "upper" for s in sides], -np.inf, lo)
            hi = np.where([s == "lower" for s in sides], np.inf, hi)
            kwargs.update(lower=lo, upper=hi)
        levels.append(hqp.Level(**kwargs))
    return levels


def _solve_oracle(build) -> np.ndarray:
    """Solve an oracle QP ``build(slack)``; accept an answer only if feasible to 1e-6.

    ``slack`` is how far held inequalities may be exceeded: the values held
    from the levels above carry the oracle's own round-off (~1e-8), which can
    make a fully determined system miss a bound by that much.
    """
    for slack in (1e-7, 1e-6):
        problem = build(slack)
        # The full-space formulation is one the cascade never builds. The last
        # resort makes the problem strictly convex for active-set solvers: a
        # 1e-9 weight on ||y||² moves the optimal values by O(1e-9), far below
        # the tolerance the tests assert.
        strict = qpsolvers.Problem(
            problem.P + 1e-9 * np.eye(problem.P.shape[0]),
            problem.q,
            problem.G,
            problem.h,
            problem.A,
            problem.b,
        )
        attempts = [
            (problem, "proxqp", {"eps_abs": 1e-10, "eps_rel": 0.0, "backend": "dense"}),
            (problem, "clarabel", {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}),
            (problem, "clarabel", {}),
            (strict, "daqp", {"primal_tol": 1e-12, "dual_tol": 1e-12}),
        ]
        for candidate, solver, kwargs in attempts:
            result = qpsolvers.solve_problem(candidate, solver, **kwargs)
            y = result.x
            if not result.found or y is None:
                continue
            if problem.G is not None and np.any(problem.G @ y > problem.h + 1e-6):
                continue
            if problem.A is not None and np.any(np.abs(problem.A @ y - problem.b) > 1e-6):
                continue
            return y
    raise AssertionError("every oracle QP failed: the test cannot judge this case")


class _Held:
    """Constraints the oracle holds from the levels above, in the full space.

    Two facts keep the oracle's QPs well posed: a row violated at a level's
    optimum has the same value at every optimum (the optimal slack of a
    strictly convex objective is unique), so it is held as an equality; and
    parallel rows are merged into one interval (an equality being a
    zero-width one), so that ``c x ≤ 0`` and ``c x ≥ 0`` become ``c x = 0``
    instead of a sliver, and two copies of an equality cannot disagree by
    round-off.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: dict[bytes, list] = {}  # key -> [unit row, lo, hi]

    def hold(self, row: np.ndarray, lo: float, hi: float) -> None:
        norm = np.linalg.norm(row)
        if norm == 0:
            return
        sign = np.sign(row[np.flatnonzero(row)[0]])
        row = sign * row / norm
        lo, hi = (lo / norm, hi / norm) if sign > 0 else (-hi / norm, -lo / norm)
        key = np.round(row, 9).tobytes()
        if key in self.rows:
            entry = self.rows[key]
            entry[1], entry[2] = max(entry[1], lo), min(entry[2], hi)
        else:
            self.rows[key] = [row, lo, hi]

    def constraints(self, extra: int, slack: float):
        """``(A, b, G, h)`` over ``(x, extra variables)``, closed intervals as equalities.

        Equality rows that depend linearly on earlier ones are dropped: they
        hold at every point the earlier ones allow, and their round-off would
        make the system inconsistent by 1e-10.
        """
        A, b, G, h = [], [], [], []
        for row, lo, hi in self.rows.values():
            r = np.concatenate([row, np.zeros(extra)])
            if hi - lo <= 1e-9:  # closed (or crossed by round-off)
                if np.linalg.matrix_rank(np.array([*A, r]), tol=1e-9) > len(A):
                    A.append(r)
                    b.append(0.5 * (lo + hi))
                continue
            if np.isfinite(hi):
                G.append(r)
                h.append(hi + slack)
            if np.isfinite(lo):
                G.append(-r)
                h.append(-lo + slack)
        return A, b, G, h


def _problem(P, q, A, b, G, h) -> qpsolvers.Problem:
    return qpsolvers.Problem(
        P,
        q,
        np.array(G) if G else None,
        np.array(h) if h else None,
        np.array(A) if A else None,
        np.array(b) if b else None,
    )


def _oracle(levels: list[hqp.Level]) -> tuple[list[float], np.ndarray]:
    """Optimal value of each level given the levels above, and the min-norm optimum."""
    n = levels[0].n
    held = _Held(n)
    values = []
    for lv in levels:
        m, p = lv.n_eq, lv.n_ineq
        N = n + m + p  # variables (x, w, v): w residual, v violation
        P = np.zeros((N, N))
        P[n:, n:] = np.eye(m + p)

        def build(slack, lv=lv, m=m, p=p, P=P, N=N):
            A, b, G, h = held.constraints(m + p, slack)
            for i in range(m):  # A x − w = b
                A.append(np.concatenate([lv.A[i], -np.eye(m)[i], np.zeros(p)]))
                b.append(lv.b[i])
            for i in range(p):  # lower ≤ C x + v ≤ upper
                r = np.concatenate([lv.C[i], np.zeros(m), np.eye(p)[i]])
                if lv.upper[i] - lv.lower[i] <= 1e-9:
                    A.append(r)
                    b.append(lv.lower[i])
                    continue
                if np.isfinite(lv.upper[i]):
                    G.append(r)
                    h.append(lv.upper[i])
                if np.isfinite(lv.lower[i]):
                    G.append(-r)
                    h.append(-lv.lower[i])
            return _problem(P, np.zeros(N), A, b, G, h)

        y = _solve_oracle(build)
        x, w, v = y[:n], y[n : n + m], y[n + m :]
        values.append(float(w @ w + v @ v))
        for i in range(m):
            value = lv.A[i] @ x
            held.hold(lv.A[i], value, value)
        for i in range(p):
            value = lv.C[i] @ x
            if abs(v[i]) > 1e-7:
                held.hold(lv.C[i], value, value)
            else:
                held.hold(lv.C[i], lv.lower[i], lv.upper[i])
    x_min = _solve_oracle(
        lambda slack: _problem(np.eye(n), np.zeros(n), *held.constraints(0, slack))
    )
    return values, x_min


@given(levels=hierarchies(), solver=st.sampled_from(SOLVERS))
def test_the_cascade_reaches_each_levels_best_value_given_the_levels_above(levels, solver):
    best, _ = _oracle(levels)
    sol = hqp.solve(levels, solver=solver)
    assert sol.success
    for k, (lv, f_star) in enumerate(zip(levels, best, strict=True)):
        f = lexicographic_value(lv, sol.x)
        # Neither worse (not optimal) nor better (a higher level was degraded).
        assert abs(f - f_star) <= 1e-5 * (1 + f_star), (k, f, f_star)
        # Status is compared where the oracle's value is unambiguous.
        if f_star < 1e-14:
            assert sol.levels[k].status == "satisfied"
        elif f_star > 1e-8:
            assert sol.levels[k].status == "best_effort"


@given(levels=hierarchies(), solver=st.sampled_from(SOLVERS))
def test_the_cascade_returns_the_minimum_norm_lexicographic_optimum(levels, solver):
    _, x_min = _oracle(levels)
    x = hqp.solve(levels, solver=solver).x
    np.testing.assert_allclose(x, x_min, atol=1e-5 * (1 + np.linalg.norm(x_min)))


@given(levels=hierarchies())
def test_every_backend_returns_a_finite_vector_and_honest_metrics(levels):
    for backend in hqp.BACKENDS:
        sol = hqp.solve(levels, backend)
        assert np.all(np.isfinite(sol.x))
        for lv, res in zip(levels, sol.levels, strict=True):
            assert res.residual == lv.residual(sol.x)
            assert res.violation == lv.violation(sol.x)
