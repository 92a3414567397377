"""The long fuzz run: thousands of random hierarchies over every backend and QP solver.

    .venv/bin/python tests/stress/fuzz.py --cases 10000 --seed 0 --json fuzz.json

Case ``i`` is the valid hierarchy ``hierarchy_case(seed + i)`` of
``tests/_fuzz.py``, solved by every configuration (each backend; ``"hqp"``
with the compiled kernel, alone and with each installed QP solver as its
fallback, and with the python kernel and each solver), and the invalid input
``bad_input(seed + i)``. Each case runs in a worker process, so a crash of
the process itself (a segfault in a compiled solver) or a hang is recorded
too; ``--timeout`` bounds a case.

Recorded: crashes (any exception on valid input, a dead worker, a hang),
non-finite ``x``, statuses inconsistent with the residuals, ``"hqp"``
results lexicographically worse than the reference cascade, invalid input
accepted silently or refused with an undocumented error or a message that
does not name what is wrong, and slow solves: wall and CPU time both above
100x the median of their configuration and size class (CPU time keeps a
loaded machine's preemptions out). A finding is reproduced from its seed
(the case alone, every configuration and its invalid input)::

    .venv/bin/python tests/stress/fuzz.py --cases 1 --seed SEED

or in Python, ``_fuzz.hierarchy_case(SEED)`` and ``_fuzz.bad_input(SEED)``.

Prints a summary table (findings per configuration, time per size class:
median, p99, max) and writes a JSON summary with ``--json``.
"""

from __future__ import annotations

import argparse
import collections
import datetime
import json
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

TESTS = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(TESTS))

import _fuzz  # noqa: E402

import hqp  # noqa: E402

#: A solve is slow above this multiple of its configuration's and size class's median.
SLOW_FACTOR = 100.0
CATEGORIES = ("crash", "non_finite", "status", "lexicographic", "slow")
INVALID_CATEGORIES = ("silent_acceptance", "undocumented_error", "unclear_message", "crash")


def _quiet() -> None:
    """Solver warnings off in a worker (qpsolvers and OSQP warn on the hard cases)."""
    warnings.simplefilter("ignore")
    import logging

    logging.getLogger("hqp").setLevel(logging.ERROR)


def run_case(seed: int, configs: tuple[_fuzz.Config, ...], report) -> dict[str, Any]:
    """Solve one case with every configuration and check its invalid input.

    ``report(name)`` is called before each solve, so a parent that loses
    the worker knows which one it was in.
    """
    case = _fuzz.hierarchy_case(seed)
    outcomes = []
    findings: list[_fuzz.Finding] = []
    times = {}
    failures = {}
    for config in configs:
        report(config.name)
        outcome = _fuzz.run(case, config)
        outcomes.append(outcome)
        findings += _fuzz.check_valid(case, outcome)
        times[config.name] = (outcome.wall, outcome.cpu)
        if outcome.solution is not None:
            failures[config.name] = sum(
                lv.status == "solver_failure" for lv in outcome.solution.levels
            )
    findings += _fuzz.check_lexicographic(case, outcomes)
    report("invalid input")
    bad = _fuzz.bad_input(seed)
    invalid = _fuzz.check_invalid(bad)
    return {
        "seed": seed,
        "size": case.size_class,
        "n": case.n,
        "levels": len(case.levels),
        "rows": case.rows,
        "times": times,
        "failures": failures,
        "findings": [f.__dict__ for f in findings],
        "invalid_kind": bad.kind,
        "invalid": [f.__dict__ for f in invalid],
    }


def _worker(conn, configs: tuple[_fuzz.Config, ...]) -> None:
    _quiet()
    while True:
        seed = conn.recv()
        if seed is None:
            return
        result = run_case(seed, configs, lambda name: conn.send(("at", name)))
        conn.send(("done", result))


class Worker:
    """A process solving cases one at a time; replaced when it dies or hangs."""

    def __init__(self, configs: tuple[_fuzz.Config, ...]) -> None:
        self.configs = configs
        self._start()

    def _start(self) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker, args=(child, self.configs), daemon=True)
        self.process.start()
        child.close()
        self.seed: int | None = None
        self.at = "start"
        self.started = 0.0

    def submit(self, seed: int) -> None:
        self.seed, self.at, self.started = seed, "start", time.perf_counter()
        self.conn.send(seed)

    def poll(self, timeout: float) -> dict[str, Any] | None:
        """The finished case, a crash or hang record, or ``None`` (still running)."""
        try:
            while self.conn.poll(0.05):
                kind, value = self.conn.recv()
                if kind == "at":
                    self.at = value
                else:
                    self.seed = None
                    return value
        except (EOFError, ConnectionError):
            pass
        dead = not self.process.is_alive()
        hung = time.perf_counter() - self.started > timeout
        if not (dead or hung):
            return None
        seed, at = self.seed, self.at
        detail = (
            f"worker died (exit code {self.process.exitcode}) in {at}"
            if dead
            else f"no answer after {timeout:.0f} s in {at}"
        )
        self.process.kill()
        self.process.join()
        self._start()
        return {"seed": seed, "lost": {"category": "crash", "config": at, "detail": detail}}

    def close(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()


def run(
    seeds: list[int],
    configs: tuple[_fuzz.Config, ...],
    jobs: int,
    timeout: float,
    budget: float | None = None,
) -> list[dict[str, Any]]:
    """Every case's record, in seed order; progress on stderr.

    With ``budget`` (seconds), no case is started after it has run out: the
    cases finished by then are the run (the first ones in seed order, with
    at most ``jobs`` gaps where a case was still out).
    """
    workers = [Worker(configs) for _ in range(jobs)]
    queue = collections.deque(seeds)
    results: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    last = t0
    try:
        while queue or any(w.seed is not None for w in workers):
            if budget is not None and queue and time.perf_counter() - t0 > budget:
                print(f"  budget of {budget:.0f} s spent: no more cases", file=sys.stderr)
                queue.clear()
            for w in workers:
                if w.seed is None and queue:
                    w.submit(queue.popleft())
                if w.seed is not None:
                    result = w.poll(timeout)
                    if result is not None:
                        results.append(result)
            now = time.perf_counter()
            if now - last > 30 or len(results) == len(seeds):
                last = now
                found = sum(len(r.get("findings", ())) + ("lost" in r) for r in results)
                print(
                    f"  {len(results)}/{len(seeds)} cases, {now - t0:.0f} s, {found} findings",
                    file=sys.stderr,
                    flush=True,
                )
            time.sleep(0.001)
    finally:
        for w in workers:
            w.close()
    return sorted(results, key=lambda r: r["seed"])


def summarise(results: list[dict[str, Any]], configs: tuple[_fuzz.Config, ...]) -> dict[str, Any]:
    """Counts per configuration and category, times per size class, and every finding."""
    findings = [f for r in results for f in r.get("findings", ())]
    findings += [dict(r["lost"], seed=r["seed"]) for r in results if "lost" in r]
    # Slow solves: wall and CPU time both above SLOW_FACTOR x the median of their
    # configuration and size class.
    groups: dict[tuple[str, str], list[tuple[int, float, float]]] = collections.defaultdict(list)
    for r in results:
        for name, (wall, cpu) in r.get("times", {}).items():
            groups[(name, r["size"])].append((r["seed"], wall, cpu))
    timing = {}
    for (name, size), rows in sorted(groups.items()):
        wall = np.array([w for _, w, _ in rows])
        cpu = np.array([c for _, _, c in rows])
        med_wall, med_cpu = float(np.median(wall)), float(np.median(cpu))
        slow = [
            (seed, w)
            for seed, w, c in rows
            if w > SLOW_FACTOR * med_wall and c > SLOW_FACTOR * max(med_cpu, 1e-6)
        ]
        for seed, w in slow:
            findings.append(
                {
                    "category": "slow",
                    "config": name,
                    "seed": seed,
                    "detail": f"{w * 1e3:.1f} ms against a median of {med_wall * 1e3:.3f} ms "
                    f"({size})",
                }
            )
        timing.setdefault(name, {})[size] = {
            "cases": len(rows),
            "median_ms": med_wall * 1e3,
            "p99_ms": float(np.percentile(wall, 99)) * 1e3,
            "max_ms": float(wall.max()) * 1e3,
            "max_over_median": float(wall.max() / med_wall) if med_wall > 0 else 0.0,
        }
    counts = {c.name: dict.fromkeys(CATEGORIES, 0) for c in configs}
    for f in findings:
        counts.setdefault(f["config"], dict.fromkeys(CATEGORIES, 0))
        counts[f["config"]][f["category"]] = counts[f["config"]].get(f["category"], 0) + 1
    failures = collections.Counter()
    for r in results:
        for name, k in r.get("failures", {}).items():
            failures[name] += k
    invalid = collections.Counter()
    invalid_findings = []
    for r in results:
        if "invalid_kind" not in r:
            continue
        invalid[r["invalid_kind"].split(":")[0]] += 1
        invalid_findings += r["invalid"]
    solved = collections.Counter(name for r in results for name in r.get("times", {}))
    return {
        "cases": len(results),
        "solves": dict(solved),
        "findings_per_config": counts,
        "solver_failure_levels": dict(failures),
        "timing": timing,
        "invalid_inputs": sum(invalid.values()),
        "invalid_kinds": dict(sorted(invalid.items())),
        "invalid_findings": collections.Counter(f["category"] for f in invalid_findings),
        "findings": findings,
        "invalid_finding_list": invalid_findings,
    }


def print_summary(summary: dict[str, Any], elapsed: float) -> None:
    """The tables: findings per configuration, then times per size class."""
    sizes = list(_fuzz.SIZE_CLASSES)
    print(f"\n{summary['cases']} cases in {elapsed:.0f} s\n")
    head = f"{'configuration':<22}{'solves':>8}" + "".join(f"{c:>15}" for c in CATEGORIES)
    print(head + f"{'failed levels':>15}")
    print("-" * (len(head) + 15))
    for name, counts in summary["findings_per_config"].items():
        row = f"{name:<22}{summary['solves'].get(name, 0):>8}"
        row += "".join(f"{counts.get(c, 0):>15}" for c in CATEGORIES)
        print(row + f"{summary['solver_failure_levels'].get(name, 0):>15}")
    print("\nsolve time, ms: median / p99 / max per size class")
    print(f"{'configuration':<22}" + "".join(f"{s:>26}" for s in sizes))
    for name, per_size in summary["timing"].items():
        cells = []
        for s in sizes:
            t = per_size.get(s)
            cells.append(
                f"{t['median_ms']:.3g} / {t['p99_ms']:.3g} / {t['max_ms']:.3g}" if t else "-"
            )
        print(f"{name:<22}" + "".join(f"{c:>26}" for c in cells))
    inv = summary["invalid_findings"]
    print(
        f"\ninvalid inputs: {summary['invalid_inputs']} "
        f"({', '.join(f'{k} {v}' for k, v in summary['invalid_kinds'].items())})"
    )
    print("  " + ", ".join(f"{c}: {inv.get(c, 0)}" for c in INVALID_CATEGORIES))
    shown = summary["findings"] + summary["invalid_finding_list"]
    if shown:
        print(f"\nfindings ({len(shown)}; first 40):")
        for f in shown[:40]:
            print(f"  [{f['category']}] {f['config']} seed {f['seed']}: {f['detail']}")


def machine() -> dict[str, Any]:
    """Where and when the run happened."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=TESTS,
            check=False,
        ).stdout.strip()
    except OSError:
        commit = ""
    return {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "hqp": hqp.__version__,
        "commit": commit,
        "solvers": list(hqp.installed_solvers()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=10_000, help="number of cases")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first case")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="seconds before a case counts as hung"
    )
    parser.add_argument(
        "--budget",
        type=float,
        help="seconds after which no new case starts (the report says how many ran)",
    )
    parser.add_argument("--json", type=Path, help="write the summary (and every finding) here")
    args = parser.parse_args(argv)
    configs = _fuzz.configs()
    start = machine()
    print(
        f"{args.cases} cases from seed {args.seed}, {len(configs)} configurations, "
        f"{args.jobs} worker(s); {start['cpus']} CPUs, load {start['load_average']}",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    seeds = list(range(args.seed, args.seed + args.cases))
    results = run(seeds, configs, args.jobs, args.timeout, args.budget)
    elapsed = time.perf_counter() - t0
    summary = summarise(results, configs)
    print_summary(summary, elapsed)
    if args.json:
        end = machine()
        summary["machine"] = dict(start, load_average_end=end["load_average"])
        summary["elapsed_s"] = elapsed
        summary["arguments"] = {
            "cases": args.cases,
            "seed": args.seed,
            "jobs": args.jobs,
            "budget_s": args.budget,
        }
        args.json.write_text(json.dumps(summary, indent=1, default=str))
        print(f"\nsummary written to {args.json}")
    return 1 if summary["findings"] or summary["invalid_finding_list"] else 0


if __name__ == "__main__":
    sys.exit(main())
