"""Timing helpers: medians and percentiles over many runs (these machines are shared and noisy)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def measure(fn: Callable[[], object], *, repeats: int, warmup: int = 20) -> np.ndarray:
    """Wall times of ``repeats`` calls of ``fn`` in seconds, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out


def summary(times: np.ndarray) -> tuple[float, float]:
    """Median and 95th percentile in microseconds."""
    return float(np.median(times) * 1e6), float(np.percentile(times, 95) * 1e6)


def table(header: list[str], rows: list[list[str]], *, markdown: bool = False) -> str:
    """Rows under a header, as a Markdown table or as aligned plain-text columns."""
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in rows]
        return "\n".join(lines)
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: list[str]) -> str:
        first = str(cells[0]).ljust(widths[0])
        rest = [str(c).rjust(w) for c, w in zip(cells[1:], widths[1:], strict=True)]
        return "  ".join([first, *rest]).rstrip()

    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])
