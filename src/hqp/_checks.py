"""The number and array checks every layer uses (one place, one wording).

Each check returns a fresh value the caller owns (arrays are copied into new
float64 arrays, so a validated object never aliases a caller's buffer) or
raises the given error class with a message naming what is wrong and where.
The default error is :class:`hqp.errors.InvalidOptionError`; callers pass
the class that fits their layer (``InvalidLevelError``, ``InvalidTargetError``,
...), always an :class:`hqp.errors.InvalidInputError`.

Numbers must be numbers: strings (``"0.1"``), booleans, complex values and
object arrays of anything else are refused, not converted (``float()`` and
``np.array(..., dtype=float)`` would accept all of them, the complex ones by
dropping their imaginary part).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hqp.errors import InvalidInputError, InvalidOptionError

ErrorClass = type[InvalidInputError]

__all__ = [
    "as_matrix",
    "as_vector",
    "in_interval",
    "non_negative",
    "number",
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


#: What an array of each non-numeric dtype kind holds, for messages.
_NOT_NUMBERS = {
    "b": "booleans",
    "c": "complex numbers",
    "U": "strings",
    "S": "bytes",
    "M": "datetimes",
    "m": "timedeltas",
    "V": "raw records",
}


def _is_real(value: object) -> bool:
    """Whether ``value`` is one real number (not a bool, a string or a complex)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def number(value: object, what: str, *, error: ErrorClass = InvalidOptionError) -> float:
    """``value`` as a float; a bool, a string or an array of several values is refused.

    ``float()`` alone would read ``"0.1"`` as 0.1 and ``True`` as 1.0: a
    misplaced argument would pass as a number.
    """
    if isinstance(value, bool | np.bool_ | str | bytes) or (
        isinstance(value, np.ndarray) and (value.ndim != 0 or value.dtype.kind not in "iuf")
    ):
        raise error(f"{what} must be a number, got {_show(value)}")
    try:
        return float(value)  # type: ignore[arg-type]
    except OverflowError:  # an int such as 10**400
        raise error(f"{what} is beyond the float range, got {_show(value)[:40]}") from None
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {_show(value)}") from None


def _float_array(value: ArrayLike, what: str, error: ErrorClass) -> NDArray[np.float64]:
    """``value`` as a new float64 array, refusing entries that only convert by accident.

    ``np.array(value, dtype=float)`` alone reads strings (``"1.5"``), booleans
    and datetimes as numbers and drops the imaginary part of complex numbers;
    each is refused here, as is an object array holding anything but real
    numbers (``None`` included).
    """
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise error(f"{what} is not a numeric array: {exc}") from None
    kind = a.dtype.kind
    if kind in _NOT_NUMBERS:
        raise error(f"{what} is not a numeric array: it holds {_NOT_NUMBERS[kind]}")
    if kind == "O":
        for index, entry in np.ndenumerate(a):
            if not _is_real(entry):
                at = f" at index {index}" if a.ndim else ""
                raise error(
                    f"{what} is not a numeric array: {type(entry).__name__} entry "
                    f"{_show(entry)[:40]}{at}"
                )
    try:
        return np.array(a, dtype=float)
    except OverflowError:  # Python ints such as 10**400 have no float
        raise error(
            f"{what} is not a numeric array: it holds an int beyond the float range"
        ) from None
    except (TypeError, ValueError) as exc:
        raise error(f"{what} is not a numeric array: {exc}") from None


def positive(value: object, what: str, *, error: ErrorClass = InvalidOptionError) -> float:
    """``value`` as a float if it is finite and > 0, else ``error`` naming ``what``."""
    x = number(value, what, error=error)
    if not (math.isfinite(x) and x > 0.0):
        raise error(f"{what} must be finite and > 0, got {_show(value)}")
    return x


def non_negative(value: object, what: str, *, error: ErrorClass = InvalidOptionError) -> float:
    """``value`` as a float if it is finite and ≥ 0, else ``error`` naming ``what``."""
    x = number(value, what, error=error)
    if not (math.isfinite(x) and x >= 0.0):
        raise error(f"{what} must be finite and ≥ 0, got {_show(value)}")
    return x


def in_interval(
    value: object, what: str, low: float, high: float, *, error: ErrorClass = InvalidOptionError
) -> float:
    """``value`` as a float if ``low ≤ value ≤ high``, else ``error`` naming ``what``."""
    x = number(value, what, error=error)
    if not (low <= x <= high):
        raise error(f"{what} must be in [{low:g}, {high:g}], got {_show(value)}")
    return x


def _first_bad(a: np.ndarray, *, allow_inf: bool) -> tuple[int, ...] | None:
    """The index of the first NaN (or, without ``allow_inf``, non-finite) entry, or ``None``."""
    # A NaN entry makes the sum of squares NaN, an infinite one inf: one BLAS
    # dot answers for the usual, clean array; the element-wise test runs only
    # when it is not finite (a bad entry, or squares that overflow).
    sq = float(np.vdot(a, a))
    clean = not math.isnan(sq) if allow_inf else math.isfinite(sq)
    if clean:
        return None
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
    a = _float_array(value, what, error)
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
    broadcast: bool = True,
) -> NDArray[np.float64]:
    """Return ``value`` as a float64 vector (NaN never allowed), or raise ``error``.

    A scalar is broadcast to ``size`` when ``size`` is given (and ``broadcast``).

    Args:
        value: Array-like with one dimension, or a scalar.
        what: Name used in messages.
        error: Exception class to raise.
        size: Required length, if any.
        allow_inf: Whether ±inf entries are allowed (bounds).
        broadcast: Whether a scalar stands for ``size`` copies of itself;
            ``False`` refuses it (a vector whose entries differ in meaning).
    """
    a = _float_array(value, what, error)
    if a.ndim == 0 and size is not None and broadcast:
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
