"""The ``hqp`` command: a thin dispatcher over the commands of the layers above the core.

Each command lives with what it runs and is imported only to register its
arguments (cheap); what it runs is imported when it runs:

- ``hqp demo``: the browser demo (:mod:`hqp.demos.cli`);
- ``hqp run``: a stack file, headless, to CSV (:mod:`hqp.stacks.cli`);
- ``hqp compare``: scenarios over backends, solvers, parameters and seeds
  (:mod:`hqp.scenarios.cli`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import hqp

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``hqp`` command, with every command registered."""
    from hqp.demos import cli as demo_cli
    from hqp.scenarios import cli as compare_cli
    from hqp.stacks import cli as run_cli

    parser = argparse.ArgumentParser(
        prog="hqp",
        description="hqp: prioritised (hierarchical) task control of redundant robots.",
        epilog="Run 'hqp COMMAND --help' for a command's options, e.g. 'hqp demo --help' "
        "for the interactive browser demo.",
    )
    parser.add_argument("--version", action="version", version=f"hqp {hqp.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo_cli.add_parser(sub)
    run_cli.add_parser(sub)
    compare_cli.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hqp`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    run = getattr(args, "run", None)
    if run is None:
        parser.print_help()
        return 0
    return run(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
