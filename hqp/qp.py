"""Thin layer over qpsolvers: accurate per-solver settings and strict-convexity handling.

The cascade's level QPs are convex but often only semidefinite (fewer task
rows than free variables). Solvers that accept semidefinite Hessians
(ProxQP, OSQP, ...) get the problem as is. Solvers that need a strictly
convex problem (quadprog, DAQP) get it through a proximal-point loop:
``min f(z) + μ/2 ||z − z_j||²`` is solved repeatedly with ``z_j`` the previous
iterate, which converges to a minimiser of ``f`` itself, so the level's
optimum is not biased by the regularisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from hqp.errors import UnknownSolverError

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
    "proxqp": SolverSpec({"eps_abs": 1e-10, "eps_rel": 0.0, "backend": "dense"}),
    # OSQP 1.x prints a line on every solve when polishing finds no active
    # set, whatever `verbose` says; tight ADMM tolerances reach 1e-8 without it.
    "osqp": SolverSpec(
        {
            "eps_abs": 1e-10,
            "eps_rel": 1e-10,
            "max_iter": 200_000,
            "polishing": False,
            "adaptive_rho_interval": 25,
        },
        sparse=True,
    ),
    "daqp": SolverSpec(strictly_convex=True),
    "quadprog": SolverSpec(strictly_convex=True),
    "cvxopt": SolverSpec({"abstol": 1e-10, "reltol": 1e-10, "feastol": 1e-10}),
    "clarabel": SolverSpec(
        {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}, sparse=True
    ),
    "piqp": SolverSpec({"eps_abs": 1e-10, "eps_rel": 1e-10}),
}

#: Relative weight μ of the proximal term, times ``max(1, max diag P)``.
PROXIMAL_WEIGHT = 1e-4
#: The proximal loop stops when a step is below this, relative to ``1 + ||z||``.
PROXIMAL_TOL = 1e-12
PROXIMAL_MAX_ITER = 60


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
        hint = " (supported but not installed)" if name in SOLVER_SPECS else ""
        raise UnknownSolverError(
            f"QP solver {name!r} is not available{hint}; installed solvers: {list(installed)}"
        )
    return name


def solve_qp(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    *,
    solver: str,
) -> np.ndarray | None:
    """Solve ``min ½ xᵀP x + qᵀx  s.t.  G x ≤ h`` with accurate settings.

    Args:
        P: Symmetric positive semidefinite Hessian, shape (n, n).
        q: Linear term, shape (n,).
        G: Inequality matrix, shape (p, n), or ``None``.
        h: Inequality bounds, shape (p,), finite, or ``None``.
        solver: An installed qpsolvers solver name.

    Returns:
        The minimiser, or ``None`` if the solver failed.
    """
    spec = SOLVER_SPECS.get(solver, SolverSpec())
    if G is not None and G.shape[0] == 0:
        G = h = None
    if not spec.strictly_convex:
        return _call(P, q, G, h, solver, spec)
    mu = PROXIMAL_WEIGHT * max(1.0, float(np.max(np.diag(P))))
    H = P + mu * np.eye(P.shape[0])
    z = np.zeros(P.shape[0])
    for _ in range(PROXIMAL_MAX_ITER):
        z_next = _call(H, q - mu * z, G, h, solver, spec)
        if z_next is None:
            return None
        step = float(np.linalg.norm(z_next - z))
        z = z_next
        if step <= PROXIMAL_TOL * (1.0 + float(np.linalg.norm(z))):
            break
    return z


def _call(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None,
    h: np.ndarray | None,
    solver: str,
    spec: SolverSpec,
) -> np.ndarray | None:
    if spec.sparse:
        P = sp.csc_matrix(P)
        G = None if G is None else sp.csc_matrix(G)
    problem = qpsolvers.Problem(P, q, G, h)
    try:
        result = qpsolvers.solve_problem(problem, solver=solver, **spec.settings)
    except (qpsolvers.SolverError, ValueError, ArithmeticError):
        # Treated as a failed level by the caller: a control loop must not crash.
        return None
    if not result.found or result.x is None or not np.all(np.isfinite(result.x)):
        return None
    return np.asarray(result.x, dtype=float)
