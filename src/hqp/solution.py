"""Typed results of :func:`hqp.solve`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

#: Outcome of one level.
#:
#: - ``"satisfied"``: residual and violation are within the tolerance.
#: - ``"best_effort"``: not satisfiable given the levels above; the result is the
#:   least residual/violation possible there (backend ``"hqp"`` only).
#: - ``"unsatisfied"``: not met by a projector backend, which gives no optimality
#:   guarantee for a level it cannot meet.
#: - ``"solver_failure"``: every QP solver (the requested one and the fallbacks)
#:   failed on this level; the result keeps the higher levels' solution and this
#:   level did not move it.
LevelStatus = Literal["satisfied", "best_effort", "unsatisfied", "solver_failure"]


@dataclass(frozen=True)
class LevelResult:
    """How one level fared in the returned solution.

    Attributes:
        index: Position in the hierarchy (0 = highest priority).
        name: The level's name, or ``None``.
        residual: Equality residual ``||A x − b||₂`` at the returned ``x``.
        violation: Inequality violation ``||max(lower − C x, 0, C x − upper)||₂``.
        status: See :data:`LevelStatus`.
        method: How the level was solved: ``"svd"`` (closed-form least squares in
            the remaining null space), ``"qp"`` (a QP through qpsolvers),
            ``"projector"`` (a projector formula), or ``"none"`` (no freedom left).
        solver: The QP solver that produced this level's step (after a failure of
            the requested one, the fallback that succeeded), or ``None`` when no
            QP was solved for it.
        active_inequalities: For projector backends, how many inequality rows
            were enforced as equalities at their nearest bound (active set);
            0 for ``"hqp"``, which treats inequalities exactly.
        solve_time: Wall time spent on this level in seconds (``"hqp"``), else 0.
    """

    index: int
    name: str | None
    residual: float
    violation: float
    status: LevelStatus
    method: str
    solver: str | None = None
    active_inequalities: int = 0
    solve_time: float = 0.0

    @property
    def satisfied(self) -> bool:
        """Whether the level is met within the tolerance."""
        return self.status == "satisfied"


class Solution:
    """The result of :func:`hqp.solve`.

    Attributes:
        x: The solution vector, shape (n,). For velocity-level control this is
            the joint velocity.
        levels: One :class:`LevelResult` per level, highest priority first
            (computed on first access: a control loop that only reads ``x``
            does not pay for residuals).
        backend: The backend used (one of :data:`hqp.BACKENDS`).
        solver: The QP solver for ``"hqp"``, else ``None``.
        solve_time: Wall time of the whole solve in seconds.
        tolerance: Threshold on residual and violation for ``"satisfied"``.
        notes: Remarks on how the problem was treated (e.g. inequality handling
            of a projector backend, a QP failure).
        partial: Backend ``"hqp"``: per level, the solution once that level
            and those above are solved (before the minimum-norm finish), so
            ``partial[k] − partial[k − 1]`` is level k's own step in the freedom
            the levels above left. Empty for the projector backends.
        partial_array: The same rows as one (levels, n) array (read-only;
            (0, n) for the projector backends).
    """

    __slots__ = (
        "_levels",
        "_partial",
        "backend",
        "notes",
        "solve_time",
        "solver",
        "tolerance",
        "x",
    )

    def __init__(
        self,
        x: np.ndarray,
        levels: tuple[LevelResult, ...] | Callable[[], tuple[LevelResult, ...]],
        backend: str,
        solver: str | None,
        solve_time: float,
        tolerance: float,
        notes: tuple[str, ...] = (),
        partial: tuple[np.ndarray, ...] | np.ndarray = (),
    ) -> None:
        self.x = x
        self._levels = levels
        self.backend = backend
        self.solver = solver
        self.solve_time = solve_time
        self.tolerance = tolerance
        self.notes = notes
        # One (levels, n) array: the compiled kernel writes it so, and the
        # priority guard reads it so; `partial` gives its rows.
        rows = partial if isinstance(partial, np.ndarray) else np.array(partial, dtype=float)
        # A read-only view: the caller's array itself stays writable.
        self._partial = (rows.reshape(-1, x.shape[0]) if rows.size == 0 else rows).view()
        self._partial.setflags(write=False)

    @property
    def partial(self) -> tuple[np.ndarray, ...]:
        """Per level, the solution once that level and those above are solved (see the class)."""
        return tuple(self._partial)

    @property
    def partial_array(self) -> np.ndarray:
        """:attr:`partial` as one read-only (levels, n) array."""
        return self._partial

    @property
    def levels(self) -> tuple[LevelResult, ...]:
        """One :class:`LevelResult` per level, highest priority first."""
        if callable(self._levels):
            self._levels = self._levels()
        return self._levels

    def __repr__(self) -> str:
        return (
            f"Solution(backend={self.backend!r}, solver={self.solver!r}, n={self.x.shape[0]}, "
            f"status={self.status!r}, solve_time={self.solve_time:.3g})"
        )

    @property
    def success(self) -> bool:
        """``False`` when a QP solver failed on some level."""
        return all(lv.status != "solver_failure" for lv in self.levels)

    @property
    def status(self) -> LevelStatus:
        """The worst level status: failure, then best effort/unsatisfied, then satisfied."""
        order = ("solver_failure", "unsatisfied", "best_effort", "satisfied")
        return min((lv.status for lv in self.levels), key=order.index)

    @property
    def residuals(self) -> np.ndarray:
        """Equality residual of each level, shape (k,)."""
        return np.array([lv.residual for lv in self.levels])

    @property
    def violations(self) -> np.ndarray:
        """Inequality violation of each level, shape (k,)."""
        return np.array([lv.violation for lv in self.levels])

    def level(self, name: str) -> LevelResult:
        """The result of the level called ``name``.

        Raises:
            KeyError: No level has that name (the message lists the names).
        """
        for lv in self.levels:
            if lv.name == name:
                return lv
        names = [lv.name for lv in self.levels if lv.name is not None]
        raise KeyError(f"no level named {name!r}; levels are named {names}")
