"""Thin layer over qpsolvers: accurate per-solver settings and strict-convexity handling.

The cascade's level QPs are convex but often only semidefinite (fewer task
rows than free variables). Solvers that accept semidefinite Hessians
(ProxQP, OSQP, ...) get the problem as is, once, with capped iterations; if
they fail on it, the exact fallbacks get it. Solvers that need a strictly
convex problem (quadprog, DAQP) always get it through a proximal-point loop:
``min f(z) + μ/2 ||z − z_j||²`` is solved repeatedly with ``z_j`` the previous
iterate and μ shrinking, which converges to a minimiser of ``f`` itself, so
the level's optimum is not biased by the regularisation.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from hqp.errors import UnknownSolverError

_log = logging.getLogger(__name__)

#: Solver used by backend ``"hqp"`` when none is given.
DEFAULT_SOLVER = "proxqp"


@dataclass(frozen=True)
class SolverSpec:
    """How hqp calls one qpsolvers backend.

    Attributes:
        settings: Keyword arguments passed to the solver.
        strictly_convex: The solver needs a positive-definite Hessian.
        sparse: The solver wants ``scipy.sparse`` matrices.
    """

    settings: dict[str, Any] = field(default_factory=dict)
    strictly_convex: bool = False
    sparse: bool = False


# Tolerances are tight because a level's optimum becomes an equality
# constraint of every level below: a loose optimum shifts the whole hierarchy.
SOLVER_SPECS: dict[str, SolverSpec] = {
    # ProxQP stops on primal/dual residuals alone unless told to check the gap;
    # unchecked, its gap is ~2e-7 on a control tick and the KKT check refuses it.
    # Called through proxsuite's dense QP object (see _solve_proxqp): qpsolvers
    # cannot pass max_iter_in, and the default caps (10,000 outer iterations,
    # each up to 1,500 inner) let one badly conditioned level QP run for
    # minutes. Of 518 level QPs of 300 fuzzed cases that ProxQP solves
    # uncapped, 90 % need at most 14 outer iterations; one that needs more than
    # 50 (up to 6,800, 147 ms) goes to the exact fallbacks.
    "proxqp": SolverSpec(
        {
            "eps_abs": 1e-10,
            "eps_rel": 0.0,
            "check_duality_gap": True,
            "eps_duality_gap_abs": 1e-10,
            "eps_duality_gap_rel": 0.0,
            "max_iter": 50,
            "max_iter_in": 50,
        }
    ),
    # Polishing off: OSQP 1.x prints a line on every solve where polishing finds
    # no active set, whatever `verbose` says (osqp/osqp#785), and a polished
    # step can be accepted far outside tolerance (osqp/osqp#790). Tight ADMM
    # tolerances reach ~1e-9 without it, at the cost of many iterations.
    "osqp": SolverSpec(
        {
            "eps_abs": 1e-10,
            "eps_rel": 1e-10,
            "max_iter": 20_000,  # past this it is slower than the exact fallbacks
            "polishing": False,
            "adaptive_rho_interval": 25,
        },
        sparse=True,
    ),
    # DAQP's default primal tolerance (1e-6) would leak into the rows held below.
    "daqp": SolverSpec({"primal_tol": 1e-12, "dual_tol": 1e-12}, strictly_convex=True),
    "quadprog": SolverSpec(strictly_convex=True),
    "cvxopt": SolverSpec({"abstol": 1e-10, "reltol": 1e-10, "feastol": 1e-10}),
    "clarabel": SolverSpec(
        {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 100},
        sparse=True,
    ),
    "piqp": SolverSpec({"eps_abs": 1e-10, "eps_rel": 1e-10}),
}

#: Initial weight μ of the proximal term, times ``max(1, max diag P)``.
PROXIMAL_WEIGHT = 1e-4
#: μ is multiplied by this after each proximal step, down to the floor below.
PROXIMAL_SHRINK = 0.1
#: Smallest μ, times ``max(1, max diag P)``.
PROXIMAL_WEIGHT_MIN = 1e-9
#: The proximal loop stops when a step is below this, relative to ``1 + ||z||``.
PROXIMAL_TOL = 1e-12
PROXIMAL_MAX_ITER = 60
#: Largest primal and dual residual accepted from a solver, and duality gap
#: relative to its terms (:func:`is_optimal`).
KKT_TOL = 1e-7
#: Tried in turn when the requested solver fails: exact active-set solvers
#: first, then ProxQP, then the interior-point Clarabel when it is installed.
#: Active-set solvers can fail at a degenerate vertex (a G1 with acceleration
#: limits: 18 active rows of rank 14, which DAQP at its 1e-12 tolerance calls
#: infeasible and quadprog inconsistent); an interior point does not meet it.
FALLBACK_SOLVERS = ("daqp", "quadprog", "proxqp", "clarabel")


def installed_solvers() -> tuple[str, ...]:
    """Names of the QP solvers qpsolvers can use on this machine, sorted."""
    return tuple(sorted(qpsolvers.available_solvers))


def check_solver(name: object) -> str:
    """Return ``name`` if it is an installed qpsolvers solver.

    Raises:
        UnknownSolverError: Naming the installed solvers.
    """
    installed = installed_solvers()
    if not isinstance(name, str) or name not in installed:
        hint = (
            " (supported but not installed)"
            if isinstance(name, str) and name in SOLVER_SPECS
            else ""
        )
        raise UnknownSolverError(
            f"QP solver {name!r} is not available{hint}; installed solvers: {list(installed)}"
        )
    return name


def solve_qp(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    A: np.ndarray | None = None,
    b: np.ndarray | None = None,
    *,
    solver: str,
) -> tuple[np.ndarray | None, str | None]:
    """Solve ``min ½ xᵀP x + qᵀx  s.t.  G x ≤ h,  A x = b`` with accurate settings.

    An answer counts only if its KKT residuals (primal, dual, duality gap) are
    below :data:`KKT_TOL`. If ``solver`` gives none, the solvers of
    :data:`FALLBACK_SOLVERS` are tried in turn, so a control loop always gets
    the best answer some installed solver can give; the caller reports which.

    Args:
        P: Symmetric positive semidefinite Hessian, shape (n, n).
        q: Linear term, shape (n,).
        G: Inequality matrix, shape (p, n), or ``None``.
        h: Inequality bounds, shape (p,), finite, or ``None``.
        A: Equality matrix, shape (e, n), or ``None``.
        b: Equality targets, shape (e,), or ``None``.
        solver: An installed qpsolvers solver name.

    Returns:
        ``(x, name)``: the minimiser and the solver that produced it, or
        ``(None, None)`` if every solver failed.
    """
    if G is not None and G.shape[0] == 0:
        G = h = None
    if A is not None and A.shape[0] == 0:
        A = b = None
    installed = installed_solvers()
    scaled = _equilibrate(P, q, G, h, A, b)
    for name in (solver, *(s for s in FALLBACK_SOLVERS if s != solver and s in installed)):
        x = _solve_with(*scaled, name)
        if x is not None:
            return polish(P, q, G, h, A, b, x), name
    return None, None


def _equilibrate(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, Any, Any, Any, Any]:
    """The same QP (same minimiser, same feasible set) with unit-scale data.

    The objective is divided by ``max(1, |P|, |q|)`` and every constraint row
    by its largest entry. The solvers' tolerances and the KKT check are
    absolute: a level whose rows carry a scale of 1e8 has a Hessian of 1e16,
    which no solver meets to 1e-7 (DAQP and quadprog gave up at once, ProxQP
    then ran for minutes), while the scaled problem is an ordinary one.
    """
    s = max(1.0, float(np.abs(P).max(initial=0.0)), float(np.abs(q).max(initial=0.0)))
    P, q = P / s, q / s

    def rows(M: np.ndarray | None, v: np.ndarray | None) -> tuple[Any, Any]:
        if M is None:
            return M, v
        r = np.abs(M).max(axis=1, initial=0.0)
        r[r == 0.0] = 1.0  # a zero row stays as it is
        return M / r[:, None], v / r

    G, h = rows(G, h)
    A, b = rows(A, b)
    return P, q, G, h, A, b


#: Inequality rows within this of their bound at a solver's answer are tried as active
#: (a wrong guess is harmless: the polished point must keep every row).
POLISH_ACTIVE_TOL = 1e-5
#: A polished point is kept if it breaks no row by more than this.
POLISH_FEASIBILITY_TOL = 1e-12


def polish(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
    x: np.ndarray,
) -> np.ndarray:
    """Refine a solver's answer on its active set: the equality-constrained optimum, exactly.

    Iterative solvers stop ~1e-6 short at a degenerate vertex (two rows active
    where one would do, say), and that shortfall would be held by every level
    below. With the rows active at ``x`` as equalities, the KKT system of
    ``min ½ yᵀP y + qᵀy`` is solved by least squares (a minimum-norm answer
    where it is singular); the result replaces ``x`` only if it keeps every
    row and does not raise the objective.
    """
    rows, rhs = [], []
    if G is not None:
        active = G @ x >= h - POLISH_ACTIVE_TOL * (1.0 + np.abs(h))
        if active.any():
            rows.append(G[active])
            rhs.append(h[active])
    if A is not None:
        rows.append(A)
        rhs.append(b)
    n = x.size
    if rows:
        E = np.vstack(rows)
        e = np.concatenate(rhs)
        m = E.shape[0]
        K = np.block([[P, E.T], [E, np.zeros((m, m))]])
        sol = np.linalg.lstsq(K, np.concatenate([-q, e]), rcond=None)[0]
    else:
        sol = np.linalg.lstsq(P, -q, rcond=None)[0]
    y = sol[:n]
    if not np.all(np.isfinite(y)):
        return x
    if G is not None and np.any(G @ y - h > POLISH_FEASIBILITY_TOL * (1.0 + np.abs(h))):
        return x
    if A is not None and np.any(np.abs(A @ y - b) > POLISH_FEASIBILITY_TOL * (1.0 + np.abs(b))):
        return x
    f_x = 0.5 * x @ P @ x + q @ x
    f_y = 0.5 * y @ P @ y + q @ y
    return y if f_y <= f_x + 1e-15 * (1.0 + abs(f_x)) else x


def _solve_with(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
    solver: str,
) -> np.ndarray | None:
    spec = SOLVER_SPECS.get(solver, SolverSpec())
    if not spec.strictly_convex:
        # Semidefinite problems sometimes trip a solver's infeasibility
        # detection (ProxQP reports "dual infeasible" on a bounded
        # least-squares objective whose null direction carries 1e-16 of
        # round-off). The proximal loop would call such a solver up to
        # PROXIMAL_MAX_ITER times, each to its iteration cap (minutes on a
        # badly conditioned level); the exact fallbacks get the level instead.
        return _call(P, q, G, h, A, b, solver, spec)
    scale = max(1.0, float(np.max(np.diag(P))))
    mu = PROXIMAL_WEIGHT * scale
    z = np.zeros(P.shape[0])
    eye = np.eye(P.shape[0])
    for _ in range(PROXIMAL_MAX_ITER):
        z_next = _call(P + mu * eye, q - mu * z, G, h, A, b, solver, spec)
        if z_next is None:
            return None
        step = float(np.linalg.norm(z_next - z))
        z = z_next
        if step <= PROXIMAL_TOL * (1.0 + float(np.linalg.norm(z))):
            break
        # Shrinking μ makes the loop converge superlinearly where P is weakly
        # curved; the floor keeps P + μI well enough conditioned for Cholesky.
        mu = max(mu * PROXIMAL_SHRINK, PROXIMAL_WEIGHT_MIN * scale)
    return z


def _call(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
    solver: str,
    spec: SolverSpec,
) -> np.ndarray | None:
    if spec.sparse:
        P = sp.csc_matrix(P)
        G = None if G is None else sp.csc_matrix(G)
        A = None if A is None else sp.csc_matrix(A)
    problem = qpsolvers.Problem(P, q, G, h, A, b)
    try:
        # Solvers warn on the conditions handled here (OSQP's iteration cap,
        # Clarabel's "AlmostSolved", qpsolvers' and osqp's deprecations): the
        # caller reports a failed level in Solution.notes, so the warnings go
        # to the hqp logger, one line each, not to the user's console.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if solver == "proxqp":
                result = _solve_proxqp(problem, spec.settings)
            else:
                result = qpsolvers.solve_problem(problem, solver=solver, **spec.settings)
        for warning in caught:
            _log.debug("QP solver %r: %s", solver, str(warning.message).splitlines()[0])
        if not result.found or result.x is None or not np.all(np.isfinite(result.x)):
            return None
        if not is_optimal(result, KKT_TOL):
            return None  # "solved" but not to the accuracy the hierarchy needs
    except (qpsolvers.QPError, ValueError, ArithmeticError):
        # A failed QP is reported by the caller; a control loop must not crash.
        return None
    return np.asarray(result.x, dtype=float)


def _solve_proxqp(problem: qpsolvers.Problem, settings: dict[str, Any]) -> qpsolvers.Solution:
    """Solve ``problem`` (dense, no box) with ProxQP's dense QP object and ``settings``.

    The same call as qpsolvers' ``proxqp`` backend (``l = −∞ ≤ G x ≤ h``),
    with every field of ProxQP's ``Settings`` reachable.
    """
    from proxsuite import proxqp

    P, q, G, h, A, b, _, _ = problem.unpack()
    n = q.shape[0]
    n_eq = 0 if A is None else A.shape[0]
    n_in = 0 if G is None else G.shape[0]
    qp = proxqp.dense.QP(n, n_eq, n_in)
    for name, value in settings.items():
        setattr(qp.settings, name, value)
    qp.settings.verbose = False
    lower = None if G is None else np.full(n_in, -np.inf)
    qp.init(P, q, A, b, G, lower, h)
    qp.solve()
    solution = qpsolvers.Solution(problem)
    solution.found = qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
    solution.x = qp.results.x
    solution.y = qp.results.y
    solution.z = qp.results.z
    return solution


def is_optimal(result: qpsolvers.Solution, tol: float) -> bool:
    """Whether a solver's answer meets the KKT conditions of its (equilibrated) QP to ``tol``.

    Each condition is judged against the size of the terms it sums, never
    less than 1 (the QP is equilibrated, so 1 is its unit), row by row:

    - primal, each row ``i``: ``[G x − h]⁺_i < tol max(1, |h_i|)`` (and ``A``, ``b`` alike);
    - dual, each entry ``j`` of ``r = P x + q + Gᵀz + Aᵀy``:
      ``|r_j| < tol max(1, (|P||x|)_j, |q_j|, (|G|ᵀ|z|)_j, (|A|ᵀ|y|)_j)``;
    - gap ``|xᵀP x + qᵀx + hᵀz + bᵀy| < tol max(1, |xᵀP x|, |qᵀx|, |hᵀz|, |bᵀy|)``.

    The gap and the dual residual are sums of products that cancel at the
    optimum: an absolute 1e-7 refused exact answers whose terms were large
    (DAQP and quadprog in the proximal loop, gaps of 1.2e-7 to 2.4e-7 at
    primal residuals of 1e-12 to 1e-16, on degenerate levels of fuzz seeds 4
    and 21, which then failed with every solver). Entry by entry, a large
    term in one entry does not excuse an error in another.
    """
    if not result.found or result.x is None:
        return False
    P, q, G, h, A, b, _, _ = result.problem.unpack()
    x = result.x
    Px = np.asarray(P @ x).ravel()
    dual = Px + q
    # The size of the products each entry sums (|P||x|, not |P x|: no cancellation).
    dual_scale = np.maximum(1.0, np.maximum(np.asarray(abs(P) @ np.abs(x)).ravel(), np.abs(q)))
    gap_terms = [float(x @ Px), float(q @ x)]
    for M, v, duals, inequality in ((G, h, result.z, True), (A, b, result.y, False)):
        if M is None:
            continue
        if duals is None:
            return False
        residual = np.asarray(M @ x).ravel() - v
        violation = np.maximum(residual, 0.0) if inequality else np.abs(residual)
        if np.any(violation >= tol * np.maximum(1.0, np.abs(v))):
            return False
        dual = dual + np.asarray(M.T @ duals).ravel()
        dual_scale = np.maximum(dual_scale, np.asarray(abs(M).T @ np.abs(duals)).ravel())
        gap_terms.append(float(v @ duals))
    if np.any(np.abs(dual) >= tol * dual_scale):
        return False
    return abs(sum(gap_terms)) < tol * max(1.0, *(abs(t) for t in gap_terms))
