"""The number and array checks every layer uses (one place, one wording).

Each check returns a fresh value the caller owns (arrays are copied into new
float64 arrays, so a validated object never aliases a caller's buffer) or
raises the given error class with a message naming what is wrong and where.
The default error is :class:`hqp.errors.InvalidOptionError`; callers pass
the class that fits their layer (``InvalidLevelError``, ``InvalidTargetError``,
...), always an :class:`hqp.errors.InvalidInputError`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp.errors import InvalidInputError, InvalidOptionError

ErrorClass = type[InvalidInputError]

__all__ = [
    "as_matrix",
    "as_vector",
    "in_interval",
    "non_negative",
    "positive",
    "readonly",
]


def readonly(a: ArrayLike) -> np.ndarray:
    """A copy of ``a`` (same dtype) that cannot be written to."""
    out = np.array(a)
    out.setflags(write=False)
    return out


def _show(value: object) -> str:
    """``repr`` of a value, numpy scalars shown as plain numbers."""
    return repr(value.item()) if isinstance(value, np.generic) else repr(value)


def _number(value: object, what: str, error: ErrorClass) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {_show(value)}") from None


def positive(value: object, what: str, *, error: ErrorClass = InvalidOptionError) -> float:
    """``value`` as a float if it is finite and > 0, else ``error`` naming ``what``."""
    x = _number(value, what, error)
    if not (math.isfinite(x) and x > 0.0):
        raise error(f"{what} must be finite and > 0, got {_show(value)}")
    return x


def non_negative(value: object, what: str, *, error: ErrorClass = InvalidOptionError) -> float:
    """``value`` as a float if it is finite and ≥ 0, else ``error`` naming ``what``."""
    x = _number(value, what, error)
    if not (math.isfinite(x) and x >= 0.0):
        raise error(f"{what} must be finite and ≥ 0, got {_show(value)}")
    return x


def in_interval(
    value: object, what: str, low: float, high: float, *, error: ErrorClass = InvalidOptionError
) -> float:
    """``value`` as a float if ``low ≤ value ≤ high``, else ``error`` naming ``what``."""
    x = _number(value, what, error)
    if not (low <= x <= high):
        raise error(f"{what} must be in [{low:g}, {high:g}], got {_show(value)}")
    return x


def _first_bad(a: np.ndarray, *, allow_inf: bool) -> tuple[int, ...] | None:
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if not bad.any():
        return None
    return tuple(int(i) for i in np.argwhere(bad)[0])


def as_matrix(
    value: ArrayLike,
    what: str,
    *,
    error: ErrorClass = InvalidOptionError,
    rows: int | None = None,
    cols: int | None = None,
) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 matrix, or raise ``error``.

    Args:
        value: Array-like with two dimensions.
        what: Name used in messages, e.g. ``"level 'ee': A"``.
        error: Exception class to raise.
        rows: Required number of rows, if any.
        cols: Required number of columns, if any.
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{what} is not a numeric array: {exc}") from None
    if a.ndim != 2:
        raise error(f"{what} must be 2-D (rows, columns), got shape {a.shape}")
    if rows is not None and a.shape[0] != rows:
        raise error(f"{what} has {a.shape[0]} rows, expected {rows}")
    if cols is not None and a.shape[1] != cols:
        raise error(f"{what} has {a.shape[1]} columns, expected {cols}")
    bad = _first_bad(a, allow_inf=False)
    if bad is not None:
        raise error(f"{what} has a non-finite entry {a[bad]} at index {bad}")
    return a


def as_vector(
    value: ArrayLike,
    what: str,
    *,
    error: ErrorClass = InvalidOptionError,
    size: int | None = None,
    allow_inf: bool = False,
) -> NDArray[np.float64]:
    """Return ``value`` as a float64 vector (NaN never allowed), or raise ``error``.

    A scalar is broadcast to ``size`` when ``size`` is given.

    Args:
        value: Array-like with one dimension, or a scalar.
        what: Name used in messages.
        error: Exception class to raise.
        size: Required length, if any.
        allow_inf: Whether ±inf entries are allowed (bounds).
    """
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{what} is not a numeric array: {exc}") from None
    if a.ndim == 0 and size is not None:
        a = np.full(size, float(a))
    if a.ndim != 1:
        raise error(f"{what} must be 1-D, got shape {a.shape}")
    if size is not None and a.shape[0] != size:
        raise error(f"{what} has length {a.shape[0]}, expected {size}")
    bad = _first_bad(a, allow_inf=allow_inf)
    if bad is not None:
        kind = "NaN" if allow_inf else "non-finite"
        raise error(f"{what} has a {kind} entry {a[bad]} at index {bad[0]}")
    return a
