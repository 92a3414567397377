"""The compiled cascade kernel against the numpy reference cascade.

Run: ``python benchmarks/bench_kernel.py [--repeats N] [--solver proxqp]``.

Both solve the same hierarchies: :func:`hqp.backends.cascade.solve_cascade`
(the reference, with qpsolvers' ``--solver``; BLAS limited to one thread for
its whole measurement, as multithreaded BLAS makes its mid-size SVDs many
times slower on a 2-core machine) and
:func:`hqp.backends.compiled.solve_cascade_compiled` (Eigen, single-threaded),
warm-started from the previous call as in a control loop, and cold. Problems:

- bench_solver's two (7 columns, 4 levels; 40 columns, 6 levels);
- a Panda-like tick (7 columns): joint-velocity limits that the task pushes
  against / 2 obstacle rows / 6-row pose / 7-row posture;
- a humanoid-like tick (35 columns, 5 levels): limits / 12 contact rows /
  3 CoM rows / 12 hand rows / posture;
- 100 columns, 5 levels: limits / half-spaces / 6-row and 12-row tasks / posture;
- 20 columns with 1 to 8 levels (limits, 3-row tasks, posture).

Reported: median and 95th percentile wall time per call in µs, the ratio of
the medians, and the largest difference in x. The machines are shared and
noisy: compare ratios measured in one run, not absolute times across runs.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from _timing import measure, summary
from bench_solver import PROBLEMS, problem
from threadpoolctl import threadpool_limits

import hqp
from hqp.backends.cascade import solve_cascade
from hqp.backends.compiled import solve_cascade_compiled


def panda_like(seed: int = 3) -> list[hqp.Level]:
    rng = np.random.default_rng(seed)
    n = 7
    J = rng.standard_normal((6, n))
    return [
        hqp.Level(C=np.eye(n), lower=-0.5, upper=0.5, name="limits"),
        hqp.Level(C=rng.standard_normal((2, n)), lower=[0.3, -0.1], name="obstacles"),
        hqp.Level(A=J, b=1.5 * rng.standard_normal(6), name="pose"),
        hqp.Level(A=np.eye(n), b=0.2 * rng.standard_normal(n), name="posture"),
    ]


def humanoid_like(seed: int = 4) -> list[hqp.Level]:
    rng = np.random.default_rng(seed)
    n = 35
    return [
        hqp.Level(C=np.eye(n), lower=-0.3, upper=0.3, name="limits"),
        hqp.Level(A=rng.standard_normal((12, n)), b=np.zeros(12), name="contacts"),
        hqp.Level(A=rng.standard_normal((3, n)), b=rng.standard_normal(3), name="com"),
        hqp.Level(A=rng.standard_normal((12, n)), b=rng.standard_normal(12), name="hands"),
        hqp.Level(A=np.eye(n), b=0.1 * rng.standard_normal(n), name="posture"),
    ]


def levels_sweep(k: int, n: int = 20, seed: int = 5) -> list[hqp.Level]:
    rng = np.random.default_rng(seed)
    levels = [hqp.Level(C=np.eye(n), lower=-0.2, upper=0.2, name="limits")]
    for i in range(k - 2):
        levels.append(
            hqp.Level(A=rng.standard_normal((3, n)), b=rng.standard_normal(3), name=f"t{i}")
        )
    if k >= 2:
        levels.append(hqp.Level(A=np.eye(n), b=0.1 * rng.standard_normal(n), name="posture"))
    return levels


def _repeats(fn, wanted: int, budget: float) -> int:
    """At most `wanted` calls, fewer if one call is slow (`budget` seconds per measurement)."""
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-6)
    return int(max(20, min(wanted, budget / once)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1000)
    parser.add_argument("--solver", default=hqp.DEFAULT_SOLVER, help="reference's QP solver")
    parser.add_argument("--budget", type=float, default=3.0, help="seconds per measurement")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")

    problems = {
        **{f"bench_solver {k}": v for k, v in PROBLEMS.items()},
        "Panda-like, 7 cols, 4 levels": panda_like(),
        "humanoid-like, 35 cols, 5 levels": humanoid_like(),
        "100 cols, 5 levels": problem(100, [6, 12], 5, seed=6),
        **{f"20 cols, {k} level{'s' if k > 1 else ''}": levels_sweep(k) for k in range(1, 9)},
    }

    print(f"reference: solve_cascade(solver={args.solver!r}), one BLAS thread; times in µs")
    header = (
        f"{'problem':<34}{'ref med':>9}{'ref p95':>9}{'kern med':>10}{'kern p95':>10}"
        f"{'cold med':>10}{'ratio':>8}{'max |dx|':>10}  methods"
    )
    print(header)
    print("-" * len(header))
    for title, levels in problems.items():
        lv = tuple(levels)

        def reference(lv=lv):
            return solve_cascade(lv, solver=args.solver)

        warm = hqp.WarmStart()  # as a control loop keeps one

        def kernel(lv=lv, warm=warm):
            return solve_cascade_compiled(lv, warm_start=warm)

        def cold(lv=lv):
            return solve_cascade_compiled(lv)

        # One BLAS thread for the reference's whole measurement (entering
        # threadpool_limits on every call would cost more than a small solve).
        with threadpool_limits(limits=1, user_api="blas"):
            ref_med, ref_p95 = summary(
                measure(reference, repeats=_repeats(reference, args.repeats, args.budget), warmup=3)
            )
            ref = reference()
        k_med, k_p95 = summary(measure(kernel, repeats=_repeats(kernel, args.repeats, args.budget)))
        c_med, _ = summary(measure(cold, repeats=_repeats(cold, args.repeats, args.budget)))
        ker = kernel()
        dx = float(np.max(np.abs(ref.x - ker.x)))
        print(
            f"{title:<34}{ref_med:>9.0f}{ref_p95:>9.0f}{k_med:>10.1f}{k_p95:>10.1f}"
            f"{c_med:>10.1f}{ref_med / k_med:>8.0f}{dx:>10.1e}  {','.join(ker.methods)}"
        )


if __name__ == "__main__":
    main()
