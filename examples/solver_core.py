"""The solver core alone: arrays in, arrays out, the six backends on one conflicting hierarchy.

Shows ``hqp.Level`` (equality rows ``A x ≈ b``, inequality rows
``lower ≤ C x ≤ upper``) and ``hqp.solve`` with every backend of
``hqp.BACKENDS`` on a 7-variable hierarchy whose two task levels conflict and
whose box bounds cut into both: ``"hqp"`` keeps the bounds, meets the first
task exactly and, given both, comes closest to the second; each projector
backend gives up one of these. Needs only ``pip install hqp`` (no robot
libraries).

Run: ``python examples/solver_core.py``
"""

from __future__ import annotations

import time

import numpy as np

import hqp


def hierarchy(seed: int = 0) -> list[hqp.Level]:
    """Box bounds / a 3-row task / a 3-row task that half-contradicts it / posture."""
    rng = np.random.default_rng(seed)
    J1 = rng.standard_normal((3, 7))
    J2 = np.vstack([J1[:2] + 0.1 * rng.standard_normal((2, 7)), rng.standard_normal((1, 7))])
    return [
        hqp.Level(C=np.eye(7), lower=-0.4, upper=0.4, name="bounds"),
        hqp.Level(A=J1, b=np.array([0.5, -0.3, 0.2]), name="task 1"),
        hqp.Level(A=J2, b=np.array([-0.5, 0.3, 0.4]), name="task 2"),  # fights task 1
        hqp.Level(A=np.eye(7), b=np.zeros(7), name="posture"),
    ]


def main(repeats: int = 200) -> dict[str, dict[str, float]]:
    """Solve the hierarchy with every backend; return per backend the figures it reached.

    Args:
        repeats: Solves per backend for the timing (the median is reported).
    """
    levels = hierarchy()
    out = {}
    for backend in hqp.BACKENDS:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            sol = hqp.solve(levels, backend)
            times.append(time.perf_counter() - t0)
        out[backend] = {
            "bounds violation": sol.level("bounds").violation,
            "task 1 residual": sol.level("task 1").residual,
            "task 2 residual": sol.level("task 2").residual,
            "|x|": float(np.linalg.norm(sol.x)),
            "median µs": 1e6 * float(np.median(times)),
        }
    return out


if __name__ == "__main__":
    results = main()
    print(f"{'backend':14}" + "".join(f"{k:>18}" for k in next(iter(results.values()))))
    for backend, figures in results.items():
        print(f"{backend:14}" + "".join(f"{v:18.4g}" for v in figures.values()))
