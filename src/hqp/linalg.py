"""Pseudo-inverses, null spaces and projectors with explicit singular-value floors.

Every routine here cuts singular values below ``max(atol, rtol * sigma_max)``.
The absolute floor matters: for a projected Jacobian such as ``J (I - J⁺J)``
the exact value is 0 but the computed one is ~1e-16; a relative cut-off alone
would scale with that noise and invert it into an O(1) garbage direction.
"""

from __future__ import annotations

import numpy as np

#: Singular values below this are treated as zero, whatever the matrix's scale.
ATOL = 1e-10
#: Singular values below ``RTOL * sigma_max`` are treated as zero.
RTOL = 1e-12


def _rank_cut(s: np.ndarray, atol: float, rtol: float) -> int:
    """Number of singular values (sorted descending) above the floor."""
    if s.size == 0:
        return 0
    floor = max(atol, rtol * float(s[0]))
    return int(np.count_nonzero(s > floor))


def pinv(M: np.ndarray, *, atol: float = ATOL, rtol: float = RTOL) -> np.ndarray:
    """Moore-Penrose pseudo-inverse ``M⁺`` with absolute and relative floors.

    Args:
        M: Matrix of shape (m, n).
        atol: Absolute singular-value floor.
        rtol: Relative singular-value floor (times the largest singular value).

    Returns:
        ``M⁺`` of shape (n, m).
    """
    m, n = M.shape
    if m == 0 or n == 0:
        return np.zeros((n, m))
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    r = _rank_cut(s, atol, rtol)
    return (Vt[:r].T / s[:r]) @ U[:, :r].T


def damped_pinv(
    M: np.ndarray,
    damping: float,
    *,
    atol: float = ATOL,
    rtol: float = RTOL,
) -> np.ndarray:
    """Damped least-squares inverse ``Mᵀ (M Mᵀ + λ² I)⁻¹``.

    Computed from the SVD as ``V diag(σ / (σ² + λ²)) Uᵀ``, which is the same
    matrix without forming ``M Mᵀ`` (whose condition number is squared).
    With ``damping == 0`` this is :func:`pinv`.

    Args:
        M: Matrix of shape (m, n).
        damping: λ ≥ 0, in the units of M's singular values.
        atol: Absolute singular-value floor (below it, σ counts as 0).
        rtol: Relative singular-value floor.

    Returns:
        The damped inverse, shape (n, m).
    """
    if damping == 0.0:
        return pinv(M, atol=atol, rtol=rtol)
    m, n = M.shape
    if m == 0 or n == 0:
        return np.zeros((n, m))
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    # Floor the noise singular values too: as λ → 0, σ/(σ² + λ²) → 1/σ would
    # otherwise invert round-off of a rank-deficient M.
    r = _rank_cut(s, atol, rtol)
    return (Vt[:r].T * (s[:r] / (s[:r] ** 2 + damping**2))) @ U[:, :r].T


def damped_solve_and_nullspace(
    M: np.ndarray, rhs: np.ndarray, damping: float, *, atol: float = ATOL, rtol: float = RTOL
) -> tuple[np.ndarray, np.ndarray]:
    """``(damped_pinv(M, damping) @ rhs, nullspace_basis(M))`` from one SVD.

    Args:
        M: Matrix of shape (m, n).
        rhs: Right-hand side (m,).
        damping: λ ≥ 0 (0 gives the pseudo-inverse).
        atol: Absolute singular-value floor.
        rtol: Relative singular-value floor.

    Returns:
        The (damped) minimum-norm least-squares solution (n,), and an orthonormal
        null-space basis of ``M``, (n, n − rank).
    """
    m, n = M.shape
    if m == 0:
        return np.zeros(n), np.eye(n)
    U, s, Vt = np.linalg.svd(M, full_matrices=True)
    r = _rank_cut(s, atol, rtol)
    s = s[:r]
    x = Vt[:r].T @ ((s / (s**2 + damping**2)) * (U[:, :r].T @ rhs))
    return x, Vt[r:].T.copy()


def nullspace_basis(M: np.ndarray, *, atol: float = ATOL, rtol: float = RTOL) -> np.ndarray:
    """Orthonormal basis ``Z`` of the null space of ``M`` (``M Z ≈ 0``, ``ZᵀZ = I``).

    Args:
        M: Matrix of shape (m, n).
        atol: Absolute singular-value floor.
        rtol: Relative singular-value floor.

    Returns:
        ``Z`` of shape (n, n - rank(M)).
    """
    m, n = M.shape
    if m == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(M, full_matrices=True)
    r = _rank_cut(s, atol, rtol)
    return Vt[r:].T.copy()


def nullspace_projector(
    J: np.ndarray,
    *,
    alpha: float = 1.0,
    atol: float = ATOL,
    rtol: float = RTOL,
) -> np.ndarray:
    """Null-space projector ``N = I − α J⁺J``.

    ``alpha = 1`` is the exact projector onto the null space of ``J``;
    ``0 ≤ alpha < 1`` is the lecture's soft priority blend, which lets the
    lower-priority motion leak into the range of ``J``.

    Args:
        J: Task Jacobian, shape (m, n).
        alpha: Blend factor α in [0, 1].
        atol: Absolute singular-value floor for ``J⁺``.
        rtol: Relative singular-value floor for ``J⁺``.

    Returns:
        ``N`` of shape (n, n).
    """
    n = J.shape[1]
    return np.eye(n) - alpha * (pinv(J, atol=atol, rtol=rtol) @ J)
