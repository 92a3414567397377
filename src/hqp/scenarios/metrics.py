"""The figures every run is measured by: one flat ``name -> value`` mapping per run.

Per stack entry (``[entry]`` is its name, e.g. ``error_final[tracking]``):

- task: ``error_final``, ``error_max``, ``error_mean`` (its units: m, rad);
- limit: ``violation_max`` (its units) and ``violation_ticks`` (ticks with
  a violation above 1e-9).

For the run:

- ``ticks``: ticks recorded; ``recorded_time``: their time span (s);
- ``min_distance``: smallest distance a collision limit watched (m; inf
  when nothing came within an influence distance);
- ``safety_violation_max``: largest violation of a collision limit, how far
  below its ``d_safe`` a pair came (m); ``safety_violation_ticks``: ticks
  with one;
- ``joint_limit_violation_max``: largest excursion of a joint past its
  position limits (rad or m; the model's limits, no margin);
  ``joint_limit_violation_ticks``;
- ``velocity_peak``: largest ``|q̇_i|`` (rad/s or m/s); ``velocity_limit_ratio``:
  largest ``|q̇_i| / q̇_max,i`` over the joints with a speed limit;
- ``velocity_jump_max``: largest tick-to-tick change ``||q̇_k − q̇_{k−1}||₂``
  (rad/s), the first tick measured from the velocity before the recording;
  ``velocity_jump_p99``: its 99th percentile;
- ``solve_time_mean``, ``solve_time_p95``, ``solve_time_max``: wall time of a
  tick's solve (s). These are measurements, not results: they differ from
  run to run (:data:`TIMING_METRICS`).
"""

from __future__ import annotations

import math

import numpy as np

from .core import Trace

__all__ = ["RESERVED", "TIMING_METRICS", "VIOLATION_TOLERANCE", "summarise"]

#: The metrics that are wall-clock measurements (excluded when two tables are compared).
TIMING_METRICS: tuple[str, ...] = ("solve_time_mean", "solve_time_p95", "solve_time_max")
#: Column names no scenario parameter may take (the table's own and the run-level metrics).
RESERVED: frozenset[str] = frozenset(
    {
        "scenario", "backend", "solver", "seed", "status", "error", "ticks", "recorded_time",
        "min_distance", "safety_violation_max", "safety_violation_ticks",
        "joint_limit_violation_max", "joint_limit_violation_ticks", "velocity_peak",
        "velocity_limit_ratio", "velocity_jump_max", "velocity_jump_p99", *TIMING_METRICS,
    }
)  # fmt: skip
#: A limit counts as violated at a tick when its figure exceeds this (its units).
VIOLATION_TOLERANCE = 1e-9


def _max(a: np.ndarray) -> float:
    """Largest finite entry (NaN-aware); 0 for an empty or all-NaN array."""
    a = np.asarray(a, dtype=float)
    a = a[~np.isnan(a)]
    return float(a.max()) if a.size else 0.0


def summarise(trace: Trace) -> dict[str, float]:
    """The metrics of one run (see the module docstring), in a fixed order."""
    out: dict[str, float] = {
        "ticks": float(trace.ticks),
        "recorded_time": float(trace.t[-1] - trace.t[0]) if trace.ticks else 0.0,
    }
    safety = np.zeros(trace.ticks)
    for name, e in trace.errors.items():
        kind = trace.kinds.get(name, "task")
        if kind == "task":
            valid = e[~np.isnan(e)]
            out[f"error_final[{name}]"] = float(valid[-1]) if valid.size else math.nan
            out[f"error_max[{name}]"] = _max(e)
            out[f"error_mean[{name}]"] = float(valid.mean()) if valid.size else math.nan
        else:
            out[f"violation_max[{name}]"] = _max(e)
            out[f"violation_ticks[{name}]"] = float(np.sum(np.nan_to_num(e) > VIOLATION_TOLERANCE))
            if kind == "collision":
                safety = np.maximum(safety, np.nan_to_num(e))
    out["min_distance"] = float(trace.min_distance.min()) if trace.ticks else math.inf
    out["safety_violation_max"] = float(safety.max()) if trace.ticks else 0.0
    out["safety_violation_ticks"] = float(np.sum(safety > VIOLATION_TOLERANCE))

    m = trace.limited
    if trace.ticks and m.any():
        q = trace.q[:, m]
        excess = np.maximum(trace.position_lower[m] - q, 0.0) + np.maximum(
            q - trace.position_upper[m], 0.0
        )
        per_tick = excess.max(axis=1)
    else:
        per_tick = np.zeros(trace.ticks)
    out["joint_limit_violation_max"] = float(per_tick.max()) if trace.ticks else 0.0
    out["joint_limit_violation_ticks"] = float(np.sum(per_tick > VIOLATION_TOLERANCE))

    v = trace.v
    out["velocity_peak"] = float(np.abs(v).max()) if v.size else 0.0
    finite = np.isfinite(trace.velocity_limit)
    out["velocity_limit_ratio"] = (
        float((np.abs(v[:, finite]) / trace.velocity_limit[finite]).max())
        if v.size and finite.any()
        else math.nan
    )
    if trace.ticks:
        jumps = np.linalg.norm(np.diff(np.vstack([trace.v_before, v]), axis=0), axis=1)
        out["velocity_jump_max"] = float(jumps.max())
        out["velocity_jump_p99"] = float(np.percentile(jumps, 99))
    else:
        out["velocity_jump_max"] = out["velocity_jump_p99"] = 0.0

    st = trace.solve_time
    out["solve_time_mean"] = float(st.mean()) if st.size else 0.0
    out["solve_time_p95"] = float(np.percentile(st, 95)) if st.size else 0.0
    out["solve_time_max"] = float(st.max()) if st.size else 0.0
    return out
