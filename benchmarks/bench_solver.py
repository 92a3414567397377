"""Per-backend solve time of :func:`hqp.solve` on two fixed hierarchies.

Run: ``python benchmarks/bench_solver.py [--repeats N]``.

Problems (both mix the kinds of rows a control tick produces):

- 7 columns, 4 levels: box bounds (7 rows) / 3 half-spaces / 6-row task / 7-row posture.
- 40 columns, 6 levels: box bounds (40) / 5 half-spaces / 6-row task / 6-row task /
  12-row task / 40-row posture.

Backend ``"hqp"`` runs once with its compiled kernel (``kernel="compiled"``)
and once per installed QP solver (the numpy reference cascade, each level QP
through qpsolvers with that solver).

Reported: median and 95th percentile wall time per call, and the ratio of the
median to that of backend ``"extended"`` (one SVD) measured in the same run,
which is the figure to compare across machines.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from _timing import measure, summary

import hqp


def problem(n: int, task_rows: list[int], half_spaces: int, seed: int) -> list[hqp.Level]:
    rng = np.random.default_rng(seed)
    levels = [
        hqp.Level(C=np.eye(n), lower=-0.2, upper=0.2, name="box"),
        hqp.Level(C=rng.standard_normal((half_spaces, n)), lower=-0.05, name="half-spaces"),
    ]
    for i, m in enumerate(task_rows):
        levels.append(
            hqp.Level(A=rng.standard_normal((m, n)), b=rng.standard_normal(m), name=f"task{i}")
        )
    levels.append(hqp.Level(A=np.eye(n), b=0.1 * rng.standard_normal(n), name="posture"))
    return levels


PROBLEMS = {
    "7 cols, 4 levels": problem(7, [6], 3, seed=1),
    "40 cols, 6 levels": problem(40, [6, 6, 12], 5, seed=2),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=500)
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    # The compiled kernel first; a named QP solver runs the numpy reference cascade.
    # With a WarmStart, as a control loop solves (hqp.Controller keeps one).
    configs: list[tuple[str, dict]] = [
        ("hqp", {"kernel": "compiled", "warm_start": hqp.WarmStart()}),
        ("hqp", {"kernel": "compiled"}),
    ]
    configs += [("hqp", {"solver": s}) for s in hqp.installed_solvers()]
    configs += [(b, {}) for b in hqp.BACKENDS if b != "hqp"]
    for title, levels in PROBLEMS.items():
        base = np.median(measure(lambda lv=levels: hqp.solve(lv, "extended"), repeats=args.repeats))
        print(f"\n{title} ({args.repeats} runs)")
        print(
            f"{'backend':<24}{'median µs':>11}{'p95 µs':>10}{'/ extended':>12}"
            f"{'level-2 residual':>18}"
        )
        for backend, opts in configs:
            times = measure(
                lambda lv=levels, b=backend, o=opts: hqp.solve(lv, b, **o), repeats=args.repeats
            )
            med, p95 = summary(times)
            sol = hqp.solve(levels, backend, **opts)
            label = backend + (f" [{next(iter(opts.values()))}]" if opts else "")
            label += ", warm" if "warm_start" in opts else ""
            print(
                f"{label:<24}{med:>11.0f}{p95:>10.0f}{med / (base * 1e6):>12.1f}"
                f"{sol.levels[2].residual:>18.6f}"
            )


if __name__ == "__main__":
    main()
