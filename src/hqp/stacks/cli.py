"""``hqp run FILE --duration S [--out run.csv]``: run a stack file headless.

Registered by :mod:`hqp.cli`.

Importing this module is cheap (argparse only); the robots and the
controller are imported when the command runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run_file"]

RUN_DESCRIPTION = """\
Load a stack file (a YAML file naming the robot, the tasks, the obstacles, the
stack and the controller options; format: docs/stacks.md), run its controller
from the start configuration for S seconds of simulated time (--duration), with the
targets and obstacles moving as the file says, and write the time series as CSV:

  t                    time at the start of each tick (s)
  q[i]                 the configuration at t, i = 0..nq-1
  qdot[i]              the joint velocity applied over the tick, i = 0..nv-1
  error[NAME]          each stack entry's figure at t: a task's ||e||, a limit's
                       violation (0 when it holds); empty while inactive
  min_distance         the smallest distance a collision limit watches (m; inf if none)

FILE is a path, or the name of a stack file shipped with hqp: {scenes}.
A summary (ticks, wall time, final errors) goes to stderr.
"""


def _scene_names() -> str:
    from importlib.resources import files

    root = files("hqp.stacks") / "scenes"
    return ", ".join(sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml")))


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``hqp run`` on the ``hqp`` command's subparsers."""
    run = sub.add_parser(
        "run",
        help="run a stack file headless and write q, qdot, errors and distances as CSV",
        description=RUN_DESCRIPTION.format(scenes=_scene_names()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("file", metavar="FILE", help="stack file (.yaml), or a shipped scene's name")
    run.add_argument(
        "--duration", type=float, required=True, metavar="S",
        help="simulated time to run (s)",
    )  # fmt: skip
    run.add_argument(
        "--out", default=None, metavar="CSV",
        help="write the time series here (default: standard output)",
    )  # fmt: skip
    run.set_defaults(run=run_file)
    return run


def run_file(args: argparse.Namespace) -> int:
    """Run the command described by parsed ``args``; returns the exit status (2: bad input)."""
    if not (math.isfinite(args.duration) and args.duration > 0):
        print(f"hqp run: --duration must be > 0 s, got {args.duration:g}", file=sys.stderr)
        return 2
    from hqp.errors import HQPError
    from hqp.stacks import load_stack, run_stack, scene_files

    path = Path(args.file)
    scenes = scene_files()
    if not path.exists() and args.file in scenes:
        path = scenes[args.file]
    try:
        setup = load_stack(path)
    except HQPError as exc:
        print(f"hqp run: {exc}", file=sys.stderr)
        return 2
    try:
        log = run_stack(setup, duration=args.duration)
    except HQPError as exc:
        print(f"hqp run: {path}: the run failed: {exc}", file=sys.stderr)
        return 1
    if args.out is None:
        log.write_csv(sys.stdout)
    else:
        try:
            log.write_csv(args.out)
        except OSError as exc:
            print(f"hqp run: cannot write {args.out}: {exc.strerror}", file=sys.stderr)
            return 2
    finals = ", ".join(
        f"{name} {log.errors[name][-1]:.3g}"
        for name in log.names
        if not math.isnan(log.errors[name][-1])
    )
    d = float(log.min_distance.min())
    closest = f"; smallest distance {d:.4f} m" if math.isfinite(d) else ""
    print(
        f"hqp run {path.name}: {log.t.size} ticks of {setup.controller.dt * 1e3:g} ms "
        f"({log.t.size * setup.controller.dt:g} s) in {log.wall_time:.2f} s; final errors: "
        f"{finals}{closest}" + (f"; wrote {args.out}" if args.out else ""),
        file=sys.stderr,
    )
    return 0
