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
