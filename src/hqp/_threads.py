"""BLAS threads, scoped: one thread inside hqp's own numerical work, the caller's setting outside.

Multithreaded BLAS makes mid-size SVDs many times slower on small machines
(a 100 × 100 SVD: 10 ms with two OpenBLAS threads, 4 ms with one, on the
2-core machine of docs/benchmarks.md), and on a loaded machine even a tiny
triangular solve then waits for a thread now and then (a 7 × 6 one: 12 µs
typically, 24 ms in the worst 1 %). The limit is scoped with ``threadpoolctl``
to a solve or a control tick, never the user's own numpy.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

__all__ = ["SINGLE_THREAD_FROM", "blas_threads", "one_blas_thread"]

#: From this many columns on, the numpy solvers run with one BLAS thread.
SINGLE_THREAD_FROM = 16
_CONTROLLER: list[Any] = []


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """One BLAS thread inside the ``with`` block (about 10 µs to enter and leave)."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER.append(ThreadpoolController())
    with _CONTROLLER[0].limit(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def blas_threads(n: int) -> Iterator[None]:
    """One BLAS thread for the solve of an ``n``-column problem from :data:`SINGLE_THREAD_FROM` on.

    Smaller problems, where BLAS does not start its threads, skip the cost
    of the limit.
    """
    if n < SINGLE_THREAD_FROM:
        yield
        return
    with one_blas_thread():
        yield
