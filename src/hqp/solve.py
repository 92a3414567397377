"""``hqp.solve``: one function over every backend."""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Collection, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import qpsolvers
from numpy.typing import ArrayLike

from hqp._checks import as_vector, in_interval, non_negative, number, positive
from hqp._threads import blas_threads
from hqp.backends._equality import INEQUALITY_NOTE, solve_with_active_set
from hqp.backends.augmented import augmented
from hqp.backends.cascade import solve_cascade
from hqp.backends.dls import dls_extended, priority_dls
from hqp.backends.extended import extended
from hqp.backends.successive import successive
from hqp.errors import (
    InvalidHierarchyError,
    InvalidOptionError,
    UnknownBackendError,
)
from hqp.level import Level, check_deferred
from hqp.qp import DEFAULT_SOLVER, check_solver
from hqp.solution import LevelResult, LevelStatus, Solution
from hqp.warm_start import WarmStart, _check_warm_start

logger = logging.getLogger("hqp")

#: Every backend :func:`solve` accepts. ``"hqp"`` is the strict QP cascade;
#: the others are the lecture's projector methods, kept as references.
BACKENDS: tuple[str, ...] = (
    "hqp",
    "successive",
    "augmented",
    "extended",
    "dls_extended",
    "priority_dls",
)

#: Damping λ of the DLS backends when none is given.
DEFAULT_DAMPING = 0.1
#: Residual and violation below which a level counts as satisfied.
DEFAULT_TOLERANCE = 1e-6

# Which keyword options each backend takes (others are refused, not ignored).
_OPTIONS: dict[str, frozenset[str]] = {
    "hqp": frozenset({"solver", "damping", "kernel", "warm_start"}),
    "successive": frozenset({"alpha"}),
    "augmented": frozenset(),
    "extended": frozenset(),
    "dls_extended": frozenset({"damping"}),
    "priority_dls": frozenset({"damping", "priority_weights"}),
}


def solve(
    levels: Sequence[Level],
    backend: str = "hqp",
    *,
    solver: str | None = None,
    damping: float | Sequence[float] | None = None,
    priority_weights: Sequence[float] | None = None,
    alpha: float | None = None,
    phi_dot: ArrayLike | None = None,
    kernel: str = "auto",
    warm_start: WarmStart | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> Solution:
    """Solve a hierarchy of levels, highest priority first.

    Args:
        levels: The hierarchy; all levels must have the same number of columns.
        backend: One of :data:`BACKENDS`.
        solver: QP solver of backend ``"hqp"``, by its qpsolvers name
            (default ``"proxqp"``); see :func:`hqp.installed_solvers`.
        damping: λ of ``"dls_extended"`` and ``"priority_dls"`` (default 0.1);
            for ``"hqp"``, the per-level damping of the step, one λ or one per
            level (default 0: the
            exact lexicographic optimum; see :func:`hqp.backends.cascade.solve_cascade`).
        priority_weights: ``(p₁, …, p_k)`` of ``"priority_dls"``, one positive
            weight per level, smaller = higher priority (default ``10**i``).
        alpha: Soft-priority blend α in [0, 1] of ``"successive"`` (default 1).
        phi_dot: The lecture's homogeneous term ``φ̇`` (n,), every backend:
            the projector methods add it through their null-space projector
            (``Π(I − αJ_i⁺J_i) φ̇``, ``(I − J_A⁺J_A) φ̇``, ``(I − J_E⁺J_E) φ̇`` —
            the DLS variants with the undamped pseudo-inverse); ``"hqp"``
            returns the lexicographic optimum nearest ``φ̇`` instead of the
            smallest. ``None`` (default): ``φ̇ = 0``.
        kernel: How ``"hqp"`` runs its cascade: ``"compiled"`` (the C++ kernel,
            :mod:`hqp.backends.compiled`, with its own active-set QP; a named
            ``solver`` re-solves a QP it fails on), ``"python"`` (the numpy
            reference, :mod:`hqp.backends.cascade`, each level QP through
            qpsolvers with ``solver``) or ``"auto"`` (default: the compiled
            kernel unless a ``solver`` is named, so that comparing QP solvers
            compares them). Both give the same ``x`` (``tests/test_kernel.py``).
        warm_start: For the compiled kernel, a :class:`~hqp.WarmStart` whose
            active sets (of the previous solve of the same shape) start each
            QP: pass one for the ticks of a loop (a
            :class:`~hqp.control.Controller` keeps its own). ``None``
            (default): every QP starts cold, and the same levels always give
            the same ``x`` to the last bit. Warm and cold agree to round-off.
        tolerance: Residual/violation threshold for a level to count as satisfied.

    Returns:
        A :class:`Solution`; ``solution.x`` is the result. A level that cannot
        be met is reported, not raised: see :attr:`LevelResult.status`.

    Raises:
        InvalidHierarchyError: Empty hierarchy, a non-``Level`` entry, or
            levels of different widths.
        UnknownBackendError: ``backend`` not in :data:`BACKENDS`.
        UnknownSolverError: ``solver`` unknown or not installed.
        InvalidOptionError: An option out of range or not taken by ``backend``.
    """
    levels = _check_levels(levels)
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise UnknownBackendError(f"unknown backend {backend!r}; choose one of {list(BACKENDS)}")
    # "hqp" takes solver, damping, kernel and warm_start: only the other two can be extra.
    if backend != "hqp" or priority_weights is not None or alpha is not None:
        _check_options(backend, solver, damping, priority_weights, alpha, kernel, warm_start)
    if warm_start is not None and type(warm_start) is not WarmStart:
        _check_warm_start(warm_start)
    if not (type(tolerance) is float and 0.0 < tolerance < math.inf):
        tolerance = positive(tolerance, "tolerance")
    phi = (
        None
        if phi_dot is None
        else as_vector(phi_dot, "phi_dot", size=levels[0].n, broadcast=False)
    )

    notes: list[str] = []
    if backend == "hqp":
        compiled = _use_kernel(kernel, solver)
        lam = 0.0 if damping is None else _level_dampings(damping, len(levels))
        t0 = time.perf_counter()
        if compiled:
            kernel_module = _compiled_module()
            qp_solver = kernel_module.KERNEL_SOLVER
            fallback = DEFAULT_FALLBACK if solver is None else solver
            # check_solver sorts the installed list on every call: only for a miss.
            if type(fallback) is not str or fallback not in qpsolvers.available_solvers:
                fallback = check_solver(fallback)
            # Levels, damping, phi_dot and fallback are checked: not again in there.
            # The kernel checks every entry is finite as it reads the arrays: a
            # level whose check was deferred gets its own error only if it fails.
            try:
                x, methods, solvers, times, failed, minimum_norm, partial = (
                    kernel_module._solve_checked(levels, lam, phi, fallback, warm_start)
                )
            except ValueError:
                check_deferred(levels)
                raise
        else:
            check_deferred(levels)
            qp_solver = check_solver(DEFAULT_SOLVER if solver is None else solver)
            with blas_threads(levels[0].n):
                cascade = solve_cascade(levels, solver=qp_solver, damping=lam, phi_dot=phi)
            x, methods, solvers, times = cascade.x, cascade.methods, cascade.solvers, cascade.times
            failed, minimum_norm, partial = cascade.failed, cascade.minimum_norm, cascade.partial
        elapsed = time.perf_counter() - t0
        if failed:
            notes.append(
                f"QP solver {qp_solver!r} failed on level(s) {failed}; those "
                "levels were skipped and the higher levels' solution kept"
            )
        for used in solvers:  # a plain loop: the dict only when a fallback solved a level
            if used is not None and used != qp_solver:
                fallbacks = {
                    k: used for k, used in enumerate(solvers) if used not in (None, qp_solver)
                }
                notes.append(
                    f"QP solver {qp_solver!r} failed on level(s) {sorted(fallbacks)}; solved "
                    f"with the fallback solver(s) {fallbacks}"
                )
                break
        if not minimum_norm:
            notes.append(
                f"QP solver {qp_solver!r} failed on the final minimum-norm step: x is a "
                "lexicographic optimum but not necessarily the smallest one"
            )
        for note in notes:
            logger.warning("hqp.solve: %s", note)
        results = functools.partial(
            _results, levels, x, tolerance, "best_effort", methods, solvers, times, None, failed
        )
        return Solution(x, results, backend, qp_solver, elapsed, tolerance, tuple(notes), partial)

    check_deferred(levels)
    method = _projector_method(backend, levels, damping, priority_weights, alpha, phi)
    t0 = time.perf_counter()
    with blas_threads(levels[0].n):
        x, active = solve_with_active_set(levels, method)
    elapsed = time.perf_counter() - t0
    if any(lv.n_ineq for lv in levels):
        notes.append(INEQUALITY_NOTE)
    results = functools.partial(
        _results, levels, x, tolerance, "unsatisfied", ["projector"] * len(levels), active=active
    )
    return Solution(x, results, backend, None, elapsed, tolerance, tuple(notes))


#: QP solver that re-solves a level the compiled kernel fails on.
DEFAULT_FALLBACK = "daqp"
#: The cascade kernels :func:`solve` accepts for backend ``"hqp"``.
KERNELS: tuple[str, ...] = ("auto", "compiled", "python")


def _use_kernel(kernel: object, solver: str | None) -> bool:
    """Whether backend ``"hqp"`` runs the compiled kernel (see :func:`solve`)."""
    if not isinstance(kernel, str) or kernel not in KERNELS:
        raise InvalidOptionError(f"unknown kernel {kernel!r}; choose one of {list(KERNELS)}")
    if kernel == "python":
        return False
    available = compiled_kernel_available()
    if kernel == "compiled" and not available:
        raise InvalidOptionError(
            "the compiled kernel (hqp._cascade) is not built in this installation; "
            "reinstall hqp (pip install .) or use kernel='python'"
        )
    return available and (kernel == "compiled" or solver is None)


def compiled_kernel_available() -> bool:
    """Whether the compiled cascade kernel (``hqp._cascade``) can be imported."""
    global _KERNEL_AVAILABLE
    if _KERNEL_AVAILABLE is None:
        try:
            import hqp._cascade  # noqa: F401
        except ImportError as error:
            logger.warning(
                "hqp: the compiled cascade kernel is unavailable (%s); using numpy", error
            )
            _KERNEL_AVAILABLE = False
        else:
            _KERNEL_AVAILABLE = True
    return _KERNEL_AVAILABLE


_KERNEL_AVAILABLE: bool | None = None
_COMPILED: ModuleType | None = None


def _compiled_module() -> ModuleType:
    """:mod:`hqp.backends.compiled`, imported on first use (it needs the built kernel)."""
    global _COMPILED
    if _COMPILED is None:
        from hqp.backends import compiled

        _COMPILED = compiled
    return _COMPILED


def _check_options(
    backend: str,
    solver: object,
    damping: object,
    priority_weights: object,
    alpha: object,
    kernel: object,
    warm_start: object = None,
) -> None:
    """Refuse the options :func:`solve` was given that ``backend`` does not take."""
    given = {
        k
        for k, v in {
            "solver": solver,
            "damping": damping,
            "priority_weights": priority_weights,
            "alpha": alpha,
            "kernel": None if isinstance(kernel, str) and kernel == "auto" else kernel,
            "warm_start": warm_start,
        }.items()
        if v is not None
    }
    extra = given - _OPTIONS[backend]
    if extra:
        takes = sorted(_OPTIONS[backend]) or "no options"
        raise InvalidOptionError(
            f"backend {backend!r} does not take {sorted(extra)}; it takes {takes}"
        )


def _level_dampings(damping: Any, k: int) -> float | tuple[float, ...]:
    """Backend ``"hqp"``'s damping: one λ ≥ 0, or one per level (a list, tuple or array)."""
    per_level = isinstance(damping, list | tuple) or (
        isinstance(damping, np.ndarray) and damping.ndim > 0
    )
    if not per_level:  # one number (a string, a bool or a dict is refused there)
        if type(damping) is float and 0.0 <= damping < math.inf:
            return damping
        return non_negative(damping, "damping")
    values = damping if type(damping) is tuple else tuple(damping)
    if len(values) != k:
        raise InvalidOptionError(f"damping has {len(values)} entries for {k} levels")
    # Floats in range (a controller's) are what non_negative would return.
    for v in values:
        if not (type(v) is float and 0.0 <= v < math.inf):
            break
    else:
        return values
    return tuple(non_negative(v, f"damping[{i}]") for i, v in enumerate(values))


def _check_levels(levels: Any) -> tuple[Level, ...]:
    # What a controller passes: a list or tuple of Level objects of one width.
    if (type(levels) is list or type(levels) is tuple) and levels:
        n = levels[0].n if type(levels[0]) is Level else None
        for lv in levels:
            if type(lv) is not Level or lv.n != n:
                break
        else:
            return tuple(levels)
    if isinstance(levels, Level):
        raise InvalidHierarchyError("levels must be a sequence of Level, got a single Level")
    try:
        levels = tuple(levels)
    except TypeError:
        raise InvalidHierarchyError(
            f"levels must be a sequence of Level, got {type(levels).__name__}"
        ) from None
    if not levels:
        raise InvalidHierarchyError("the hierarchy is empty: give at least one Level")
    for i, lv in enumerate(levels):
        if not isinstance(lv, Level):
            raise InvalidHierarchyError(f"levels[{i}] is a {type(lv).__name__}, not a Level")
    n = levels[0].n
    for i, lv in enumerate(levels):
        if lv.n != n:
            label = f" ({lv.name!r})" if lv.name else ""
            raise InvalidHierarchyError(
                f"levels[{i}]{label} has {lv.n} columns but levels[0] has {n}"
            )
    return levels


def _projector_method(
    backend: str,
    levels: tuple[Level, ...],
    damping: float | None,
    priority_weights: Sequence[float] | None,
    alpha: float | None,
    phi_dot: np.ndarray | None,
):
    if backend == "successive":
        a = 1.0 if alpha is None else in_interval(alpha, "alpha", 0.0, 1.0)
        return lambda tasks: successive(tasks, alpha=a, phi_dot=phi_dot)
    if backend == "augmented":
        return lambda tasks: augmented(tasks, phi_dot=phi_dot)
    if backend == "extended":
        return lambda tasks: extended(tasks, phi_dot=phi_dot)
    lam = DEFAULT_DAMPING if damping is None else non_negative(damping, "damping")
    if backend == "dls_extended":
        return lambda tasks: dls_extended(tasks, damping=lam, phi_dot=phi_dot)
    if priority_weights is None:
        weights = tuple(10.0**i for i in range(len(levels)))
    else:
        try:
            if isinstance(priority_weights, str | bytes):
                raise TypeError  # a string is a sequence, of characters
            weights = tuple(
                number(w, f"priority_weights[{i}]") for i, w in enumerate(priority_weights)
            )
        except TypeError:
            raise InvalidOptionError(
                f"priority_weights must be a sequence of numbers, got {priority_weights!r}"
            ) from None
        if len(weights) != len(levels):
            raise InvalidOptionError(
                f"priority_weights has {len(weights)} entries for {len(levels)} levels"
            )
        bad = [i for i, w in enumerate(weights) if not (math.isfinite(w) and w > 0)]
        if bad:
            raise InvalidOptionError(
                f"priority_weights[{bad[0]}] = {weights[bad[0]]} must be positive and finite"
            )
    return lambda tasks: priority_dls(tasks, damping=lam, priority_weights=weights, phi_dot=phi_dot)


def _results(
    levels: tuple[Level, ...],
    x: np.ndarray,
    tolerance: float,
    unmet: LevelStatus,
    methods: list[str],
    solvers: list[str | None] | None = None,
    times: list[float] | None = None,
    active: list[int] | None = None,
    failed: Collection[int] = (),
) -> tuple[LevelResult, ...]:
    out = []
    for i, lv in enumerate(levels):
        res, viol = lv.residual(x), lv.violation(x)
        status: LevelStatus
        if i in failed:
            status = "solver_failure"
        elif res <= tolerance and viol <= tolerance:
            status = "satisfied"
        else:
            status = unmet
        out.append(
            LevelResult(
                index=i,
                name=lv.name,
                residual=res,
                violation=viol,
                status=status,
                method=methods[i],
                solver=None if solvers is None else solvers[i],
                active_inequalities=0 if active is None else active[i],
                solve_time=0.0 if times is None else times[i],
            )
        )
    return tuple(out)
