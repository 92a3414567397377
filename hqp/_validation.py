"""Array checks shared by the core, robots and tasks layers.

Each check copies its input into a fresh float64 array, so a validated object
never aliases a caller's buffer, and raises the given error class with a
message naming where the bad value is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hqp.errors import InvalidOptionError


def _first_bad(a: np.ndarray, *, allow_inf: bool) -> tuple[int, ...] | None:
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if not bad.any():
        return None
    return tuple(int(i) for i in np.argwhere(bad)[0])


def as_matrix(
    value: Any,
    what: str,
    *,
    error: type[ValueError] = ValueError,
    rows: int | None = None,
    cols: int | None = None,
) -> np.ndarray:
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
    value: Any,
    what: str,
    *,
    error: type[ValueError] = ValueError,
    size: int | None = None,
    allow_inf: bool = False,
) -> np.ndarray:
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


def check_damping(damping: Any) -> float:
    """A damping factor λ: a finite number ≥ 0.

    Raises:
        InvalidOptionError: If ``damping`` is not a number, not finite or negative.
    """
    try:
        lam = float(damping)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"damping must be a finite number ≥ 0, got {damping!r}") from None
    if not (math.isfinite(lam) and lam >= 0):
        raise InvalidOptionError(f"damping must be a finite number ≥ 0, got {damping}")
    return lam
