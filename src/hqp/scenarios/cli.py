"""``hqp compare``: run the lecture's scenarios over backends, solvers, parameters and seeds.

Registered by :mod:`hqp.cli`. Importing this module is cheap (argparse and
the names of the backends); the scenarios, pandas, matplotlib and Dask are
imported when the command runs.
"""

from __future__ import annotations

import argparse
import logging
import sys
import textwrap
from typing import Any

from hqp.solve import BACKENDS

__all__ = ["add_parser", "parse_params", "run"]

DESCRIPTION = """\
Run lecture scenarios over backends x QP solvers x parameter grids x seeds, and
write one tidy table (a row per run: what was asked, then what was measured) and
the figures (each scenario's lecture figure, and its metrics by backend when it
ran under several) into --out.

A parameter not given sweeps its grid (the lecture figure's panels, e.g. both
priority orders) or keeps its default: see --list. The same seeds give the same
table however the runs are executed (in this process, --workers N local
processes, or a Dask cluster with --scheduler); only the solve_time_* columns,
wall-clock measurements, differ.

examples:
  hqp compare --scenario priority_swap --backend all --seeds 3 --out out/swap
  hqp compare --scenario alpha_blend --param alpha=0,0.5,1 --out out/alpha
  hqp compare --scenario all --backend all --workers 2 --out out/all
  hqp compare --scenario skiing --scheduler tcp://127.0.0.1:8786 --out out/ski
  hqp compare --list
"""


def parse_params(items: list[str] | None) -> dict[str, list[str]]:
    """``["alpha=0,0.5", "steps=200"]`` -> ``{"alpha": ["0", "0.5"], "steps": ["200"]}``.

    Raises:
        InvalidOptionError: An item without ``=`` or without values.
    """
    from hqp.errors import InvalidOptionError

    out: dict[str, list[str]] = {}
    for item in items or ():
        name, sep, values = item.partition("=")
        name = name.strip()
        parts = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not name or not parts:
            raise InvalidOptionError(
                f"--param takes NAME=VALUE[,VALUE...], got {item!r} (e.g. --param alpha=0,0.5,1)"
            )
        out.setdefault(name, []).extend(parts)
    return out


def _seeds(text: str | None) -> int | list[int] | None:
    from hqp.errors import InvalidOptionError

    if text is None:
        return None
    try:
        if "," in text:
            return [int(s) for s in text.split(",") if s.strip()]
        return int(text)
    except ValueError:
        raise InvalidOptionError(
            f"--seeds takes a count N (seeds 0..N-1) or a list like 0,4,7, got {text!r}"
        ) from None


def _listing() -> str:
    import hqp.scenarios as scenarios

    lines = []
    for name in scenarios.available_scenarios():
        sc = scenarios.get(name)
        backends = ", ".join(sc.backends) if sc.backends else "none (no backend)"
        lines.append(f"{name}: {sc.title}")
        lines.append(f"    lecture: {sc.lecture}")
        lines.append(f"    robot: {sc.robot}; backends: {backends}")
        lines.append(f"    a seed {sc.perturbation}")
        for p in sc.parameters:
            grid = f"; grid {list(p.grid)}" if p.grid else ""
            doc = textwrap.shorten(p.doc, 90)
            lines.append(f"    --param {p.name}=... (default {p.default!r}{grid}): {doc}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit status (1 when a run failed, 2 on a bad option)."""
    from hqp.errors import HQPError

    if args.list:
        print(_listing())
        return 0
    level = logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(message)s")
    import hqp.scenarios as scenarios

    try:
        names: Any = args.scenario
        scenario_names: Any = "all" if not names or "all" in names else names
        backends: Any = None
        if args.backend:
            backends = "all" if "all" in args.backend else args.backend
        solvers: Any = None
        if args.solver:
            solvers = "all" if "all" in args.solver else args.solver
        figure_formats = () if args.figures == "none" else tuple(args.figures.split(","))
        df = scenarios.compare(
            scenario_names,
            backends=backends,
            solvers=solvers,
            params=parse_params(args.param),
            seeds=_seeds(args.seeds),
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            table_format=None if args.table == "none" else args.table,
            figure_formats=figure_formats,
            progress=not args.no_progress,
        )
    except HQPError as exc:
        print(f"hqp compare: {exc}", file=sys.stderr)
        return 2
    failed = int((df["status"] == "failed").sum())
    print(f"{len(df)} runs, {failed} failed" + (f"; written to {args.out}" if args.out else ""))
    if args.out is None:
        import pandas as pd

        with pd.option_context("display.width", 160, "display.max_columns", 12):
            print(df)
    return 1 if failed else 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``hqp compare`` on the ``hqp`` command's subparsers."""
    parser = sub.add_parser(
        "compare",
        help="run the lecture's scenarios over backends, solvers, parameters and seeds",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--scenario",
        action="extend",
        nargs="+",
        default=[],
        metavar="NAME",
        help="scenario name(s), or 'all' (see --list); default all",
    )
    parser.add_argument(
        "--backend",
        action="extend",
        nargs="+",
        metavar="NAME",
        help=f"backend(s) of {list(BACKENDS)}, or 'all'; default each scenario's first ('hqp')",
    )
    parser.add_argument(
        "--solver",
        action="extend",
        nargs="+",
        metavar="NAME",
        help="QP solver(s) of backend 'hqp' (qpsolvers names), or 'all' installed; default hqp's",
    )
    parser.add_argument(
        "--param",
        action="append",
        metavar="NAME=V1,V2",
        help="sweep a parameter over these values (repeat for a grid)",
    )
    parser.add_argument(
        "--seeds",
        metavar="N|S1,S2",
        help="N seeds (0..N-1) or a list; default none: the lecture's examples as stated",
    )
    parser.add_argument("--workers", type=int, default=1, help="local processes (default 1)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask distributed cluster (e.g. tcp://127.0.0.1:8786); hqp on every worker",
    )
    parser.add_argument("--out", metavar="DIR", help="folder for the table and the figures")
    parser.add_argument(
        "--table",
        choices=("csv", "parquet", "none"),
        default="csv",
        help="table file format (default csv; parquet needs pyarrow)",
    )
    parser.add_argument(
        "--figures",
        default="png,svg",
        metavar="FORMATS",
        help="figure formats, comma-separated, or 'none' (default png,svg)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--list", action="store_true", help="list the scenarios and parameters")
    parser.add_argument("-v", "--verbose", action="store_true", help="log each file written")
    parser.set_defaults(run=run, scenario=[])
    return parser
