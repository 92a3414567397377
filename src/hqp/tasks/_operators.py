"""The operators of the math of tasks, shared by stack entries and stacks.

``a / b`` (a above b), ``a + b`` (one level), ``w * a`` (weight in its level),
``a % rows`` (a row subset), ``s << c`` (c holds for every level): each builds
a new :class:`~hqp.tasks.Stack` or view through
:func:`hqp.tasks.expressions.apply_operator` and leaves its operands unchanged.
"""

from __future__ import annotations

from typing import Any


def _apply(symbol: str, left: Any, right: Any) -> Any:
    from .expressions import apply_operator  # expressions imports the entry classes

    return apply_operator(symbol, left, right)


class ExpressionOperators:
    """Mixin: ``/``, ``+``, ``*``, ``%`` and ``<<`` (and their reflections) build stacks."""

    #: Let numpy scalars defer to these operators (``np.float64(0.1) * task``).
    __array_ufunc__ = None

    def __truediv__(self, other: Any) -> Any:
        return _apply("/", self, other)

    def __rtruediv__(self, other: Any) -> Any:
        return _apply("/", other, self)

    def __add__(self, other: Any) -> Any:
        return _apply("+", self, other)

    def __radd__(self, other: Any) -> Any:
        return _apply("+", other, self)

    def __mul__(self, other: Any) -> Any:
        return _apply("*", self, other)

    def __rmul__(self, other: Any) -> Any:
        return _apply("*", other, self)

    def __mod__(self, other: Any) -> Any:
        return _apply("%", self, other)

    def __lshift__(self, other: Any) -> Any:
        return _apply("<<", self, other)

    def __rlshift__(self, other: Any) -> Any:
        return _apply("<<", other, self)
