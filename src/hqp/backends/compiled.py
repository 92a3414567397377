"""Backend ``"hqp"``'s cascade as a compiled kernel (C++, Eigen, :mod:`hqp._cascade`).

The kernel runs the same strict lexicographic cascade as
:func:`hqp.backends.cascade.solve_cascade`, which remains the reference
implementation: the numpy code says what is computed and why, and the kernel
(``src/cpp/cascade.cpp``) follows it step for step with the same tolerances:
null-space elimination ``x = x_p + Z z``, the closed-form (damped)
least-squares step, its acceptance test, the damping of each level (the
reference's rules, with its ``DAMPING_SCALE``, ``STEP_TRUST``, ``STEP_RATIO``
and ``SPANNED_RATIO``), which inequality rows are
held below as equalities and which are inherited (normalised, parallel rows
merged, bounds widened to contain ``x``), the round-off zeroing of projected
rows, and the final step to the optimum nearest ``φ̇`` (the minimum-norm one
by default). Inside, it differs in three ways:

- Rank decisions take the reference's floors (a singular value counts iff it
  exceeds ``max(ATOL, RTOL σ_max)``); a QR replaces the SVD wherever a bound
  on its triangular factor proves full rank under those floors. A level
  ``A = c I`` (a posture task over every joint) needs neither: ``M = c Z``
  has orthogonal columns of norm ``|c|``. The basis ``Z`` of a level of ``m``
  rows is updated by ``m`` Householder reflections rather than a product
  with the new ``r × (r − m)`` basis.
- Level QPs are solved by the kernel's own dense dual active-set solver
  (Goldfarb & Idnani), reported as ``"hqp-kernel"`` in
  :attr:`~hqp.backends.cascade.CascadeResult.solvers`, in a basis where the
  Hessian is diagonal; a singular one goes through the proximal-point loop
  of :mod:`hqp.qp`.
- Given a :class:`~hqp.warm_start.WarmStart`, each QP is warm-started from
  the active set of that caller's previous call of the same shape (a control
  loop solves nearly the same problem every tick). A guessed active set is
  only accepted if it satisfies the optimality conditions, so warm and cold
  solves agree to round-off (3e-14 in a Panda loop), not to the last bit:
  the state is the caller's, and without one every QP starts cold, so a
  solve never depends on what another caller solved before.

If the kernel's QP fails on a level (iteration cap, numerical breakdown), that
one QP is posed exactly as the reference poses it and re-solved by
:func:`hqp.qp.solve_qp` with ``fallback_solver`` (and its own fallbacks); the
level's ``solvers`` entry then names the solver that succeeded. With
``fallback_solver=None``, or if those fail too, the level is reported failed
as the reference does: skipped, ``x`` and ``Z`` unchanged, nothing held; a
failed final QP gives ``minimum_norm=False``.

The two are held equal by ``tests/test_kernel.py``: ``x`` to 1e-9 on
property-based hierarchies (rank-deficient, conflicting, infeasible
inequality levels, pinned rows) and on random robot-sized problems; with
damping, ``x`` and every ``λ_k`` wherever the damped optimum is well defined
(a damped step starts from the point the levels above reached, which after a
semidefinite level's QP depends on the QP solver: there the reference's own
solvers disagree).
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from hqp import _cascade
from hqp.backends import cascade as _reference
from hqp.backends.cascade import CascadeResult
from hqp.errors import InvalidHierarchyError, InvalidOptionError
from hqp.level import Level
from hqp.qp import check_solver, solve_qp
from hqp.warm_start import WarmStart, _check_warm_start

#: Name in :attr:`CascadeResult.solvers` of the levels whose QP the kernel solved.
KERNEL_SOLVER = _cascade.KERNEL_SOLVER
#: qpsolvers solver that re-solves a QP the kernel fails on.
DEFAULT_FALLBACK_SOLVER = "daqp"
#: Problem shapes whose workspaces are kept for cold starts.
MAX_CACHED_SHAPES = 32

# The reference's damping constants, handed to the kernel on every call so that
# the two damp alike (a missing one switches its rule off, as in the reference).
_DAMPING_SCALE = float(getattr(_reference, "DAMPING_SCALE", 0.0))
_STEP_TRUST = float(getattr(_reference, "STEP_TRUST", math.inf))
_STEP_RATIO = float(getattr(_reference, "STEP_RATIO", math.inf))
_SPANNED_RATIO = float(getattr(_reference, "SPANNED_RATIO", 0.0))

# Workspaces of the solves without a WarmStart: every call starts cold, so the
# history they keep is never read.
_COLD = WarmStart(max_shapes=MAX_CACHED_SHAPES)


def solve_cascade_compiled(
    levels: Sequence[Level],
    *,
    damping: float | Sequence[float] = 0.0,
    phi_dot: ArrayLike | None = None,
    fallback_solver: str | None = DEFAULT_FALLBACK_SOLVER,
    warm_start: WarmStart | None = None,
) -> CascadeResult:
    """Solve the hierarchy lexicographically with the compiled kernel.

    Same problem, same result (to round-off) and same :class:`CascadeResult`
    as :func:`hqp.backends.cascade.solve_cascade`; see this module's docstring
    for how the two differ inside. Releases the GIL while it solves.

    Args:
        levels: Levels of equal width ``n``, highest priority first.
        damping: λ ≥ 0, or one per level, as in
            :func:`~hqp.backends.cascade.solve_cascade`.
        phi_dot: The homogeneous term ``φ̇`` (n,): the optimum nearest it is
            returned; ``None`` for the minimum-norm optimum.
        fallback_solver: qpsolvers solver for a QP the kernel fails on, or
            ``None`` to report such a level failed.
        warm_start: Start each QP from the active set this
            :class:`~hqp.warm_start.WarmStart` kept from its previous call of
            the same shape (the result agrees with a cold start to round-off);
            ``None``: every QP starts cold.

    Returns:
        The cascade's result; ``solvers`` says ``"hqp-kernel"`` for the levels
        whose QP the kernel solved.

    Raises:
        InvalidHierarchyError: Empty hierarchy, a non-``Level`` entry, or
            levels of different widths.
        InvalidOptionError: ``damping`` negative, not finite or of the wrong
            length; ``phi_dot`` of the wrong shape or not finite.
        UnknownSolverError: ``fallback_solver`` is not installed.
    """
    _check_warm_start(warm_start)
    arrays = []
    shape = []
    for k, level in enumerate(levels):
        if not isinstance(level, Level):
            raise InvalidHierarchyError(f"level {k} is a {type(level).__name__}, not an hqp.Level")
        A, C = level.A, level.C
        arrays.append((A, level.b, C, level.lower, level.upper))
        shape.append(
            (level.n, None if A is None else A.shape[0], None if C is None else C.shape[0])
        )
    if not arrays:
        raise InvalidHierarchyError("the hierarchy has no levels")
    n = shape[0][0]
    if any(width != n for width, _, _ in shape):
        raise InvalidHierarchyError(f"levels have different widths: {[w for w, _, _ in shape]}")
    lams = _dampings(damping, len(arrays))
    phi = None
    if phi_dot is not None:
        phi = np.asarray(phi_dot, dtype=float)
        if phi.shape != (n,) or not np.all(np.isfinite(phi)):
            raise InvalidOptionError(f"phi_dot must be a finite vector of {n} entries")
    fallback = None if fallback_solver is None else _fallback(fallback_solver)
    return _solve(arrays, tuple(shape), n, lams, phi, fallback, warm_start)


def _solve_checked(
    levels: Sequence[Level],
    damping: float | Sequence[float],
    phi_dot: np.ndarray | None,
    fallback_solver: str,
    warm_start: WarmStart | None = None,
) -> tuple[np.ndarray, list[str], list[str | None], list[float], list[int], bool, np.ndarray]:
    """:func:`solve_cascade_compiled` of arguments :func:`hqp.solve` has checked already.

    ``levels`` are ``Level`` objects of one width, ``damping`` is a float or
    a tuple of floats (one per level), each finite and ≥ 0, ``phi_dot`` is
    ``None`` or a finite float vector of that width, ``fallback_solver``
    is installed and ``warm_start`` is ``None`` or a ``WarmStart``; nothing
    is checked again.

    Returns:
        ``(x, methods, solvers, times, failed, minimum_norm, partial)``, the
        fields of a :class:`CascadeResult` but for ``partial``, one array
        (levels, n) whose rows are the partial solutions (no dataclass and
        no list of rows: :func:`hqp.solve` makes its own tuple of them).
    """
    arrays = []
    shape = []
    for level in levels:
        A, C = level.A, level.C
        arrays.append((A, level.b, C, level.lower, level.upper))
        shape.append(
            (level.n, None if A is None else A.shape[0], None if C is None else C.shape[0])
        )
    n = shape[0][0]
    x = np.empty(n)
    partial = np.empty((len(arrays), n))
    kernel = _kernel(tuple(shape), warm_start)
    _, methods, solvers, times, failed, minimum_norm, _, _ = kernel.solve(
        arrays,
        damping if type(damping) is float else list(damping),
        warm_start is not None,
        _fallback(fallback_solver),
        -1,
        _DAMPING_SCALE,
        _STEP_TRUST,
        _STEP_RATIO,
        _SPANNED_RATIO,
        phi_dot,
        x,
        partial,
    )
    return x, methods, solvers, times, failed, minimum_norm, partial


def _solve(
    arrays: list[tuple],
    shape: tuple,
    n: int,
    lams: float | list[float],
    phi: np.ndarray | None,
    fallback: Callable[..., tuple[np.ndarray | None, str | None]] | None,
    warm_start: WarmStart | None,
) -> CascadeResult:
    """One call of the kernel of ``shape`` on checked arguments."""
    x = np.empty(n)
    partial = np.empty((len(arrays), n))
    kernel = _kernel(shape, warm_start)
    _, methods, solvers, times, failed, minimum_norm, _, used = kernel.solve(
        arrays,
        lams,
        warm_start is not None,
        fallback,
        -1,
        _DAMPING_SCALE,
        _STEP_TRUST,
        _STEP_RATIO,
        _SPANNED_RATIO,
        phi,
        x,
        partial,
    )
    return CascadeResult(
        x=x,
        methods=methods,
        solvers=solvers,
        times=times,
        failed=failed,
        minimum_norm=minimum_norm,
        partial=list(partial),
        damping=used,
    )


def _dampings(damping: float | Sequence[float], k: int) -> float | list[float]:
    """One λ ≥ 0 for every level, or one per level (checked)."""
    scalar = type(damping) is float or type(damping) is int or isinstance(damping, numbers.Real)
    if scalar:
        values = [float(damping)]  # type: ignore[arg-type]
    else:
        try:
            values = [float(v) for v in damping]  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise InvalidOptionError(
                f"damping must be a number or one number per level, got {damping!r}"
            ) from None
        if len(values) != k:
            raise InvalidOptionError(f"damping has {len(values)} entries for {k} levels")
    for value in values:
        if not (math.isfinite(value) and value >= 0.0):
            raise InvalidOptionError(f"damping must be finite and >= 0, got {damping!r}")
    return values[0] if scalar else values


def _kernel(shape: tuple, warm_start: WarmStart | None) -> _cascade.Kernel:
    """The kernel of ``shape``: the caller's (its warm starts), or one of the cold pool."""
    return (_COLD if warm_start is None else warm_start).kernel(shape)


@functools.cache
def _fallback(solver: str) -> Callable[..., tuple[np.ndarray | None, str | None]]:
    """What the kernel calls for a QP it fails on: :func:`hqp.qp.solve_qp` with ``solver``.

    Raises:
        UnknownSolverError: ``solver`` is not installed.
    """
    check_solver(solver)

    def fallback(
        P: np.ndarray,
        q: np.ndarray,
        G: np.ndarray,
        h: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
    ) -> tuple[np.ndarray | None, str | None]:
        return solve_qp(P, q, G, h, A, b, solver=solver)

    return fallback
