"""Torque-level control of redundant robots (arrays in, arrays out).

Notation (lecture 4, "Obstacle avoidance using virtual forces / using
impedance control"), for a robot with ``n`` joint velocities and an
operational-space task of ``m`` rows:

- ``H`` (n × n): joint-space inertia (mass) matrix, symmetric positive definite.
- ``h + g`` (n): Coriolis/centrifugal and gravity torques, together the
  *nonlinear effects* ``nle``; the dynamics are ``H q̈ + h + g = τ + τ_ext``.
- ``J`` (m × n): task Jacobian, ``ẋ = J q̇``; ``J̇q̇`` (m): the task
  acceleration at ``q̈ = 0``, so ``ẍ = J q̈ + J̇q̇``.
- ``J̄ = H⁻¹Jᵀ(J H⁻¹ Jᵀ)⁻¹`` (n × m): the dynamically consistent
  (inertia-weighted) generalised inverse; ``N̄ = I − J̄ J`` (n × n).
- ``e = x_d − x``, ``ė = ẋ_d − ẋ`` (desired minus actual, the lecture's sign).
- ``J_o,i`` (3 × n), ``F_o,i`` (3): the linear Jacobian of the i-th
  critical point (the closest point of a robot body to an obstacle) and the
  force acting there; ``τ_o = Σ J_o,iᵀ F_o,i``.

With ``τ = H J̄(ẍ_d + K_v ė + K_p e − J̇q̇) + h + g`` the task error obeys
``ë + K_v ė + K_p e = 0``. A torque of the form ``N̄ᵀ τ_o`` leaves the task
acceleration unchanged (``J H⁻¹ N̄ᵀ = 0``): that is the virtual-force scheme.
A force entering unprojected, ``τ_o = J_oᵀ F_o`` (a physical contact, or the
impedance scheme's obstacle force), disturbs the task as
``ë + K_v ė + K_p e = −J H⁻¹ J_oᵀ F_o``.

No routine forms ``H⁻¹``: every product with it is a Cholesky solve
(``H = L Lᵀ``). ``J̄`` is ``L⁻ᵀ (J L⁻ᵀ)⁺``, the pseudo-inverse taken by SVD
with the floors of :mod:`hqp.linalg` (optionally damped), so a singular ``J``
gives a bounded ``J̄`` instead of an overflow.

Units: SI throughout (N·m or N for torques of revolute or prismatic joints,
kg·m² or kg for ``H``); the caller chooses the task's units, and the gains
are ``K_p`` in 1/s², ``K_v`` and ``K_n`` in 1/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg

from hqp._checks import as_matrix, as_vector, non_negative
from hqp.errors import InvalidDynamicsError, InvalidOptionError
from hqp.linalg import ATOL, RTOL, damped_pinv

__all__ = [
    "dynamic_nullspace_projector",
    "dynamically_consistent_pinv",
    "gain_matrix",
    "obstacle_torque",
    "operational_space_disturbance",
    "operational_space_torque",
    "virtual_force_torque",
]

#: ``H`` may differ from ``Hᵀ`` by this much relative to its largest entry.
SYMMETRY_TOLERANCE = 1e-9


# ---------------------------------------------------------------------- checks
def _mass_factor(H: Any, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(H, L)`` with ``H = L Lᵀ`` (L lower triangular), after checking ``H``."""
    H = as_matrix(H, "H (mass matrix)", error=InvalidDynamicsError, rows=n, cols=n)
    if H.shape[0] != H.shape[1]:
        raise InvalidDynamicsError(f"H (mass matrix) must be square, got shape {H.shape}")
    scale = max(1.0, float(np.abs(H).max(initial=0.0)))
    asym = float(np.abs(H - H.T).max(initial=0.0))
    if asym > SYMMETRY_TOLERANCE * scale:
        raise InvalidDynamicsError(
            f"H (mass matrix) is not symmetric: max |H - Hᵀ| = {asym:.3g} "
            f"(tolerance {SYMMETRY_TOLERANCE:g} x {scale:.3g})"
        )
    try:
        L = scipy.linalg.cholesky(0.5 * (H + H.T), lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        w = float(np.linalg.eigvalsh(0.5 * (H + H.T))[0]) if H.size else math.nan
        raise InvalidDynamicsError(
            f"H (mass matrix) is not positive definite (smallest eigenvalue {w:.3g})"
        ) from None
    return H, L


def _jacobian(J: Any, n: int, what: str = "J") -> np.ndarray:
    """``J`` as a finite (m, n) matrix."""
    return as_matrix(J, what, error=InvalidDynamicsError, cols=n)


def _vector(x: Any, size: int, what: str) -> np.ndarray:
    """``x`` as a finite (size,) vector."""
    return as_vector(x, what, error=InvalidDynamicsError, size=size)


def gain_matrix(K: Any, m: int, what: str) -> np.ndarray:
    """A gain as an (m, m) matrix: a scalar, a diagonal (m,) or a matrix (m, m).

    Scalars and diagonals must be finite and ≥ 0; a matrix must be finite,
    symmetric and positive semi-definite.

    Raises:
        InvalidOptionError: Negative, non-finite, wrongly sized or indefinite gain.
    """
    try:
        a = np.array(K, dtype=float)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{what} must be a number or an array, got {K!r}") from None
    if not np.all(np.isfinite(a)):
        raise InvalidOptionError(f"{what} must be finite, got {K!r}")
    if a.ndim == 0 or a.shape == (m,):
        if np.any(a < 0):
            raise InvalidOptionError(f"{what} must be ≥ 0, got {K!r}")
        return np.diag(np.broadcast_to(a, (m,)).astype(float))
    if a.shape != (m, m):
        raise InvalidOptionError(
            f"{what} must be a scalar, ({m},) or ({m}, {m}), got shape {a.shape}"
        )
    if np.abs(a - a.T).max(initial=0.0) > SYMMETRY_TOLERANCE * max(1.0, np.abs(a).max()):
        raise InvalidOptionError(f"{what} must be symmetric")
    if m and float(np.linalg.eigvalsh(a)[0]) < -SYMMETRY_TOLERANCE * max(1.0, np.abs(a).max()):
        raise InvalidOptionError(f"{what} must be positive semi-definite")
    return a


def _weighted_pinv(
    J: np.ndarray, L: np.ndarray, damping: float, atol: float, rtol: float
) -> np.ndarray:
    """``J̄ = L⁻ᵀ (J L⁻ᵀ)⁺``, which is ``H⁻¹Jᵀ(J H⁻¹Jᵀ)⁻¹`` when ``J`` has full row rank."""
    A = scipy.linalg.solve_triangular(L, J.T, lower=True, check_finite=False).T  # J L⁻ᵀ
    A_pinv = damped_pinv(A, damping, atol=atol, rtol=rtol)
    return scipy.linalg.solve_triangular(L, A_pinv, lower=True, trans="T", check_finite=False)


def _h_solve(L: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``H⁻¹ x`` from the Cholesky factor (two triangular solves)."""
    return scipy.linalg.cho_solve((L, True), x, check_finite=False)


# ---------------------------------------------------------------------- formulas
def dynamically_consistent_pinv(
    J: Any, H: Any, *, damping: float = 0.0, atol: float = ATOL, rtol: float = RTOL
) -> np.ndarray:
    """Dynamically consistent generalised inverse ``J̄ = H⁻¹Jᵀ(J H⁻¹ Jᵀ)⁻¹``.

    Computed as ``L⁻ᵀ (J L⁻ᵀ)⁺`` with ``H = L Lᵀ`` (Cholesky), the SVD
    pseudo-inverse cutting singular values below ``max(atol, rtol σ_max)``
    like :func:`hqp.pinv`; with ``damping = λ > 0`` the damped inverse
    ``H⁻¹Jᵀ(J H⁻¹ Jᵀ + λ² I)⁻¹``. For a full-row-rank ``J`` and ``λ = 0``:
    ``J J̄ = I``, and ``J̄`` minimises the kinetic-energy norm ``q̈ᵀ H q̈``
    among the solutions of ``J q̈ = ẍ``.

    Args:
        J: Task Jacobian (m, n).
        H: Mass matrix (n, n), symmetric positive definite.
        damping: λ ≥ 0, in units of the singular values of ``J L⁻ᵀ``.
        atol: Absolute singular-value floor.
        rtol: Relative singular-value floor.

    Returns:
        ``J̄`` (n, m).

    Raises:
        InvalidDynamicsError: Non-finite entries, mismatched shapes, or ``H``
            not symmetric positive definite.
        InvalidOptionError: Negative or non-finite ``damping``.
    """
    H, L = _mass_factor(H)
    J = _jacobian(J, H.shape[0])
    return _weighted_pinv(J, L, non_negative(damping, "damping"), atol, rtol)


def dynamic_nullspace_projector(
    J: Any, H: Any, *, damping: float = 0.0, atol: float = ATOL, rtol: float = RTOL
) -> np.ndarray:
    """Dynamically consistent null-space projector ``N̄ = I − J̄ J``.

    ``J N̄ = 0`` and ``J H⁻¹ N̄ᵀ = 0`` (for ``damping = 0``): a torque ``N̄ᵀ τ``
    causes no task acceleration, and ``N̄ q̈`` is a self-motion.

    Args:
        J: Task Jacobian (m, n).
        H: Mass matrix (n, n), symmetric positive definite.
        damping: λ ≥ 0 of :func:`dynamically_consistent_pinv`.
        atol: Absolute singular-value floor.
        rtol: Relative singular-value floor.

    Returns:
        ``N̄`` (n, n).

    Raises:
        InvalidDynamicsError: See :func:`dynamically_consistent_pinv`.
        InvalidOptionError: Negative or non-finite ``damping``.
    """
    H, L = _mass_factor(H)
    J = _jacobian(J, H.shape[0])
    J_bar = _weighted_pinv(J, L, non_negative(damping, "damping"), atol, rtol)
    return np.eye(H.shape[0]) - J_bar @ J


def operational_space_torque(
    J: Any,
    H: Any,
    nle: Any,
    *,
    e: Any,
    e_dot: Any,
    Jdot_qdot: Any,
    xdd_d: Any = None,
    K_p: Any = 0.0,
    K_v: Any = 0.0,
    phi_dd: Any = None,
    e_n_dot: Any = None,
    K_n: Any = 0.0,
    damping: float = 0.0,
) -> np.ndarray:
    """Operational-space control torque, with an optional null-space impedance term.

    ``τ_c = H J̄(ẍ_d + K_v ė + K_p e − J̇q̇) + h + g``, and when ``phi_dd`` or
    ``e_n_dot`` is given, ``τ_c = H (J̄(…) + N̄(φ̈ + K_n ė_n)) + h + g`` (the
    lecture's impedance controller). Applied to ``H q̈ + h + g = τ``, it gives
    ``ë + K_v ė + K_p e = 0`` for the task and, in the null space,
    ``N̄(ë_n + K_n ė_n) = 0`` with ``ë_n = φ̈ − q̈`` (so ``e_n`` is a joint-space
    error, desired minus actual).

    Args:
        J: Task Jacobian (m, n).
        H: Mass matrix (n, n).
        nle: ``h + g`` (n,), the torque that holds the robot at ``q̈ = 0``.
        e: Task error ``x_d − x`` (m,).
        e_dot: Its rate ``ẋ_d − J q̇`` (m,).
        Jdot_qdot: ``J̇ q̇`` (m,).
        xdd_d: Desired task acceleration ``ẍ_d`` (m,); default zero.
        K_p: Stiffness (1/s²): scalar, diagonal (m,) or (m, m), ≥ 0.
        K_v: Damping (1/s), same forms.
        phi_dd: Desired joint acceleration ``φ̈`` (n,) projected by ``N̄``.
        e_n_dot: Null-space velocity error ``ė_n`` (n,), e.g. ``−q̇``.
        K_n: Null-space damping (1/s): scalar, (n,) or (n, n), ≥ 0.
        damping: λ of :func:`dynamically_consistent_pinv`.

    Returns:
        ``τ_c`` (n,).

    Raises:
        InvalidDynamicsError: Malformed arrays (the message names the argument).
        InvalidOptionError: Negative or malformed gains or damping.
    """
    H, L = _mass_factor(H)
    n = H.shape[0]
    J = _jacobian(J, n)
    m = J.shape[0]
    nle = _vector(nle, n, "nle (h + g)")
    e = _vector(e, m, "e")
    e_dot = _vector(e_dot, m, "e_dot")
    Jdot_qdot = _vector(Jdot_qdot, m, "Jdot_qdot")
    xdd_d = np.zeros(m) if xdd_d is None else _vector(xdd_d, m, "xdd_d")
    Kp = gain_matrix(K_p, m, "K_p")
    Kv = gain_matrix(K_v, m, "K_v")
    null = phi_dd is not None or e_n_dot is not None
    if null:
        phi_dd = np.zeros(n) if phi_dd is None else _vector(phi_dd, n, "phi_dd")
        e_n_dot = np.zeros(n) if e_n_dot is None else _vector(e_n_dot, n, "e_n_dot")
        Kn = gain_matrix(K_n, n, "K_n")
    J_bar = _weighted_pinv(J, L, non_negative(damping, "damping"), ATOL, RTOL)
    qdd = J_bar @ (xdd_d + Kv @ e_dot + Kp @ e - Jdot_qdot)
    if null:
        N_bar = np.eye(n) - J_bar @ J
        qdd = qdd + N_bar @ (phi_dd + Kn @ e_n_dot)
    return H @ qdd + nle


def _forces(
    J_o_list: Sequence[Any], F_o_list: Sequence[Any], n: int | None
) -> tuple[np.ndarray, int]:
    """``Σ J_o,iᵀ F_o,i`` after checking every pair; ``n`` from the first Jacobian if None."""
    if isinstance(J_o_list, np.ndarray) or isinstance(F_o_list, np.ndarray):
        raise InvalidDynamicsError(
            "J_o_list and F_o_list must be sequences (one Jacobian and one force per "
            "critical point), not arrays"
        )
    J_o_list, F_o_list = list(J_o_list), list(F_o_list)
    if len(J_o_list) != len(F_o_list):
        raise InvalidDynamicsError(
            f"{len(J_o_list)} Jacobians J_o but {len(F_o_list)} forces F_o: give one of each "
            "per critical point"
        )
    if n is None:
        if not J_o_list:
            raise InvalidDynamicsError("no critical point: the torque size n is unknown")
        n = as_matrix(J_o_list[0], "J_o_list[0]", error=InvalidDynamicsError).shape[1]
    tau = np.zeros(n)
    for i, (J_o, F_o) in enumerate(zip(J_o_list, F_o_list, strict=True)):
        J_o = _jacobian(J_o, n, f"J_o_list[{i}]")
        F_o = _vector(F_o, J_o.shape[0], f"F_o_list[{i}]")
        tau += J_o.T @ F_o
    return tau, n


def obstacle_torque(J_o_list: Sequence[Any], F_o_list: Sequence[Any]) -> np.ndarray:
    """Joint torque of forces at the critical points, ``τ_o = Σᵢ J_o,iᵀ F_o,i``.

    Args:
        J_o_list: One Jacobian (k_i, n) per critical point (usually the
            point's linear Jacobian, k_i = 3, world frame).
        F_o_list: The force (k_i,) at each point, in the same frame (N).

    Returns:
        ``τ_o`` (n,).

    Raises:
        InvalidDynamicsError: Different list lengths, an empty list (n unknown),
            mismatched shapes or non-finite entries.
    """
    return _forces(J_o_list, F_o_list, None)[0]


def virtual_force_torque(N: Any, J_o_list: Sequence[Any], F_o_list: Sequence[Any]) -> np.ndarray:
    """Virtual-force torque ``τ_F = Nᵀ Σᵢ J_o,iᵀ F_o,i``.

    With the dynamically consistent ``N = N̄`` (:func:`dynamic_nullspace_projector`)
    it does not accelerate the task: ``J H⁻¹ τ_F = 0``.

    Args:
        N: Null-space projector (n, n).
        J_o_list: One Jacobian (k_i, n) per critical point (may be empty).
        F_o_list: One force (k_i,) per critical point (N).

    Returns:
        ``τ_F`` (n,); zero when there is no critical point.

    Raises:
        InvalidDynamicsError: Malformed ``N``, lists of different lengths,
            mismatched shapes or non-finite entries.
    """
    N = as_matrix(N, "N (projector)", error=InvalidDynamicsError)
    if N.shape[0] != N.shape[1]:
        raise InvalidDynamicsError(f"N (projector) must be square, got shape {N.shape}")
    tau_o, _ = _forces(J_o_list, F_o_list, N.shape[0])
    return N.T @ tau_o


def operational_space_disturbance(J: Any, H: Any, tau_o: Any) -> np.ndarray:
    """Right-hand side of the impedance equation, ``−J H⁻¹ τ_o``.

    Under :func:`operational_space_torque` plus an unprojected external torque
    ``τ_o = J_oᵀ F_o``, the task error obeys ``ë + K_v ė + K_p e = −J H⁻¹ J_oᵀ F_o``.

    Args:
        J: Task Jacobian (m, n).
        H: Mass matrix (n, n).
        tau_o: External joint torque (n,).

    Returns:
        (m,) the task-acceleration disturbance.

    Raises:
        InvalidDynamicsError: Malformed arrays.
    """
    H, L = _mass_factor(H)
    J = _jacobian(J, H.shape[0])
    tau_o = _vector(tau_o, H.shape[0], "tau_o")
    return -J @ _h_solve(L, tau_o)
