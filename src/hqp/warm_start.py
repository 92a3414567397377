"""The compiled cascade's warm starts, owned by whoever solves the problems.

Each QP of the compiled kernel (:mod:`hqp.backends.compiled`) can start from the
active set of the previous call of the same shape: a control loop solves nearly
the same problem every tick, and the guess saves up to half of a solve (the
40-column, 6-level ``bench_kernel`` problem: 221 µs warm, 433 µs cold). A guess is
only kept if it satisfies the optimality conditions, but a warm and a cold solve of
the same problem may still differ in the last bits (up to 3e-14 in a Panda loop),
which a closed loop amplifies over a few hundred ticks.

So the warm-start state belongs to its caller, never to the process: a
:class:`WarmStart` holds it for one sequence of solves (a
:class:`~hqp.control.Controller` keeps one), and :func:`hqp.solve` without one
starts every QP cold. The same run, repeated in the same process, then gives the
same result to the last bit, whatever else was solved in between.
"""

from __future__ import annotations

import numbers
import threading
from collections import OrderedDict
from typing import Any

from hqp.errors import InvalidOptionError

__all__ = ["WarmStart"]


class WarmStart:
    """The compiled kernel's workspaces and last active sets, by problem shape.

    Pass one to :func:`hqp.solve` (``warm_start=``) for a sequence of related
    problems, e.g. the ticks of one control loop; use one per loop. A shape is
    the number of columns and of equality and inequality rows of every level.

    Args:
        max_shapes: Shapes kept (the least recently used is dropped beyond).

    Raises:
        InvalidOptionError: ``max_shapes`` is not an integer ≥ 1.
    """

    def __init__(self, *, max_shapes: int = 32) -> None:
        if isinstance(max_shapes, bool) or not isinstance(max_shapes, numbers.Integral):
            raise InvalidOptionError(
                f"WarmStart: max_shapes must be an integer, got {max_shapes!r}"
            )
        if max_shapes < 1:
            raise InvalidOptionError(f"WarmStart: max_shapes must be ≥ 1, got {max_shapes}")
        #: Shapes kept.
        self.max_shapes = int(max_shapes)
        self._kernels: OrderedDict[tuple, Any] = OrderedDict()
        self._lock = threading.Lock()

    def kernel(self, shape: tuple) -> Any:
        """The kernel (an ``hqp._cascade.Kernel``) of ``shape``, created on first use."""
        with self._lock:
            kernel = self._kernels.get(shape)
            if kernel is None:
                from hqp import _cascade

                kernel = self._kernels[shape] = _cascade.Kernel()
                while len(self._kernels) > self.max_shapes:
                    self._kernels.popitem(last=False)
            else:
                self._kernels.move_to_end(shape)
            return kernel

    def clear(self) -> None:
        """Forget every shape's active sets (the next solves start cold)."""
        with self._lock:
            self._kernels.clear()

    def __len__(self) -> int:
        return len(self._kernels)

    def __repr__(self) -> str:
        return f"WarmStart({len(self._kernels)} shapes, max_shapes={self.max_shapes})"


def _check_warm_start(warm_start: object) -> None:
    """Refuse a ``warm_start`` that is neither ``None`` nor a :class:`WarmStart`."""
    if warm_start is not None and not isinstance(warm_start, WarmStart):
        raise InvalidOptionError(
            f"warm_start must be an hqp.WarmStart or None, got {type(warm_start).__name__} "
            f"{warm_start!r}"
        )
