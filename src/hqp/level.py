"""One priority level of a hierarchy: equality and/or inequality rows."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hqp._checks import as_matrix, as_vector, readonly
from hqp.errors import InvalidLevelError


@dataclass(frozen=True, init=False, eq=False)
class Level:
    """One priority level: equality rows ``A x ≈ b`` and inequality rows ``lower ≤ C x ≤ upper``.

    At its level, the solver minimises ``||A x − b||² + ||v||²`` where ``v`` is
    the violation of the inequality rows (``v = 0`` when ``lower ≤ C x ≤ upper``),
    without degrading any level above.

    The arrays are copied and made read-only: a ``Level`` never aliases the
    caller's buffers, so a control loop may reuse them.

    Args:
        A: Equality rows, shape (m, n). Goes with ``b``.
        b: Equality targets, shape (m,).
        C: Inequality rows, shape (p, n). Goes with ``lower`` and/or ``upper``.
        lower: Lower bounds, shape (p,) or a scalar; ``-inf`` allowed. Default ``-inf``.
        upper: Upper bounds, shape (p,) or a scalar; ``+inf`` allowed. Default ``+inf``.
        name: Label used in results and error messages.

    Raises:
        InvalidLevelError: On a missing partner array, a shape mismatch, a NaN
            or inf in ``A``, ``b``, ``C``, a NaN bound, or ``lower > upper``.
    """

    A: np.ndarray | None
    b: np.ndarray | None
    C: np.ndarray | None
    lower: np.ndarray | None
    upper: np.ndarray | None
    name: str | None
    n: int = field(repr=False)

    def __init__(
        self,
        A: Any = None,
        b: Any = None,
        *,
        C: Any = None,
        lower: Any = None,
        upper: Any = None,
        name: str | None = None,
    ) -> None:
        label = f"level {name!r}" if name is not None else "level"
        if name is not None and not isinstance(name, str):
            raise InvalidLevelError(f"level name must be a string, got {type(name).__name__}")
        if (A is None) != (b is None):
            missing = "b" if b is None else "A"
            raise InvalidLevelError(f"{label}: A and b go together, {missing} is missing")
        if C is None and (lower is not None or upper is not None):
            raise InvalidLevelError(f"{label}: lower/upper given without C")
        if A is None and C is None:
            raise InvalidLevelError(
                f"{label}: needs equality rows (A, b) and/or inequality rows (C, lower, upper)"
            )
        if C is not None and lower is None and upper is None:
            raise InvalidLevelError(f"{label}: C needs lower and/or upper bounds")

        n = 0
        A_arr = b_arr = C_arr = lo_arr = hi_arr = None
        if A is not None:
            A_arr = as_matrix(A, f"{label}: A", error=InvalidLevelError)
            n = A_arr.shape[1]
            b_arr = as_vector(b, f"{label}: b", error=InvalidLevelError, size=A_arr.shape[0])
        if C is not None:
            C_arr = as_matrix(C, f"{label}: C", error=InvalidLevelError)
            if A_arr is not None and C_arr.shape[1] != n:
                raise InvalidLevelError(f"{label}: C has {C_arr.shape[1]} columns but A has {n}")
            n = C_arr.shape[1]
            p = C_arr.shape[0]
            lo_arr = as_vector(
                -np.inf if lower is None else lower,
                f"{label}: lower",
                error=InvalidLevelError,
                size=p,
                allow_inf=True,
            )
            hi_arr = as_vector(
                np.inf if upper is None else upper,
                f"{label}: upper",
                error=InvalidLevelError,
                size=p,
                allow_inf=True,
            )
            bad = np.flatnonzero(lo_arr > hi_arr)
            if bad.size:
                i = int(bad[0])
                raise InvalidLevelError(
                    f"{label}: lower[{i}] = {lo_arr[i]} > upper[{i}] = {hi_arr[i]}"
                )
            for i in np.flatnonzero(np.isposinf(lo_arr) | np.isneginf(hi_arr)):
                raise InvalidLevelError(
                    f"{label}: row {int(i)} has bounds [{lo_arr[i]}, {hi_arr[i]}], "
                    "which no finite value satisfies"
                )
        if n == 0:
            raise InvalidLevelError(f"{label}: matrices have 0 columns")

        object.__setattr__(self, "A", None if A_arr is None else readonly(A_arr))
        object.__setattr__(self, "b", None if b_arr is None else readonly(b_arr))
        object.__setattr__(self, "C", None if C_arr is None else readonly(C_arr))
        object.__setattr__(self, "lower", None if lo_arr is None else readonly(lo_arr))
        object.__setattr__(self, "upper", None if hi_arr is None else readonly(hi_arr))
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "n", n)

    @classmethod
    def from_rows(
        cls,
        A: np.ndarray | None,
        b: np.ndarray | None,
        C: np.ndarray | None,
        lower: np.ndarray | None,
        upper: np.ndarray | None,
        *,
        name: str | None = None,
        check: bool = True,
    ) -> Level:
        """A level from arrays a caller built itself with the right shapes (the control tick).

        One check stays, that every entry is finite (a NaN from a task must
        not reach a solver; bounds may be ±inf); shapes, partners and interval
        order are taken as given. The arrays are used as they are, not copied:
        pass arrays nobody else writes to. For anything else use the
        constructor, which validates and copies.

        Args:
            A: Equality rows (m, n), or ``None``.
            b: Their targets (m,), or ``None`` with ``A``.
            C: Inequality rows (p, n), or ``None``.
            lower: Their lower bounds (p,), ``-inf`` allowed, or ``None`` with ``C``.
            upper: Their upper bounds (p,), ``+inf`` allowed, or ``None`` with ``C``.
            name: The level's name in results and errors.
            check: ``False`` defers the finite check to :func:`hqp.solve`, for
                levels that go straight to it: the compiled kernel checks every
                entry as it reads the arrays, and every other path runs this
                check first (:func:`check_deferred`). The error is the same.

        Raises:
            InvalidLevelError: A non-finite entry (naming the level and the array).
        """
        if check:
            _check_finite(name, A, b, C, lower, upper)
        self = object.__new__(cls)
        # The fields straight into the instance dict (a frozen dataclass's
        # __setattr__ refuses them; object.__setattr__ per field costs more).
        d = self.__dict__
        d["A"] = A
        d["b"] = b
        d["C"] = C
        d["lower"] = lower
        d["upper"] = upper
        d["name"] = name
        d["n"] = (A if A is not None else C).shape[1]
        if not check:
            d[_DEFERRED] = True
        return self

    @property
    def n_eq(self) -> int:
        """Number of equality rows."""
        return 0 if self.A is None else self.A.shape[0]

    @property
    def n_ineq(self) -> int:
        """Number of inequality rows."""
        return 0 if self.C is None else self.C.shape[0]

    def residual(self, x: np.ndarray) -> float:
        """Equality residual ``||A x − b||₂`` (0 without equality rows)."""
        if self.A is None:
            return 0.0
        return float(np.linalg.norm(self.A @ x - self.b))

    def violation(self, x: np.ndarray) -> float:
        """Inequality violation ``||max(lower − C x, 0, C x − upper)||₂`` (0 without rows)."""
        if self.C is None:
            return 0.0
        return float(np.linalg.norm(row_violation(self.C @ x, self.lower, self.upper)))

    def __repr__(self) -> str:
        label = "" if self.name is None else f"{self.name!r}, "
        return f"Level({label}n={self.n}, eq={self.n_eq}, ineq={self.n_ineq})"


#: Key in a level's ``__dict__`` of a finite check deferred by ``from_rows(check=False)``.
_DEFERRED = "_finite_check_deferred"


def check_deferred(levels: Sequence[Level]) -> None:
    """Run the finite check that :meth:`Level.from_rows` deferred (``check=False``), if any.

    Raises:
        InvalidLevelError: A non-finite entry (naming the level and the array).
    """
    for level in levels:
        d = level.__dict__
        if _DEFERRED in d:
            _check_finite(d["name"], d["A"], d["b"], d["C"], d["lower"], d["upper"])


def _check_finite(
    name: str | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
    C: np.ndarray | None,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
) -> None:
    """:meth:`Level.from_rows`'s finite check (see there)."""
    # A NaN or inf entry makes an array's sum of squares NaN or inf (a NaN
    # bound makes it NaN, an infinite one only inf): the element-wise
    # check, and the label, only then (or when a square overflows). The
    # sum of squares is one BLAS dot (np.vdot), cheaper than np.add.reduce.
    sq = np.vdot
    if (
        (A is not None and not math.isfinite(sq(A, A)))
        or (b is not None and not math.isfinite(sq(b, b)))
        or (C is not None and not math.isfinite(sq(C, C)))
        or (lower is not None and math.isnan(sq(lower, lower)))
        or (upper is not None and math.isnan(sq(upper, upper)))
    ):
        _check_rows(name, A, b, C, lower, upper)


def _check_rows(
    name: str | None,
    A: np.ndarray | None,
    b: np.ndarray | None,
    C: np.ndarray | None,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
) -> None:
    """:meth:`Level.from_rows`'s element-wise check: raise naming the first bad array.

    Raises:
        InvalidLevelError: A non-finite entry of ``A``, ``b`` or ``C``, or a NaN bound.
    """
    label = f"level {name!r}" if name is not None else "level"
    for what, a in (("A", A), ("b", b), ("C", C)):
        if a is not None and not np.isfinite(a).all():
            raise InvalidLevelError(f"{label}: {what} has a non-finite entry")
    for what, a in (("lower", lower), ("upper", upper)):
        if a is not None and np.isnan(a).any():
            raise InvalidLevelError(f"{label}: {what} has a NaN entry")


def row_violation(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per-row signed-free violation: distance of each value to its interval [lower, upper]."""
    return np.maximum(lower - values, 0.0) + np.maximum(values - upper, 0.0)
