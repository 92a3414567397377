"""Running a stack file headless: the series of q, q̇, every entry's figure, the smallest distance.

:func:`run_stack` steps a :class:`~hqp.stacks.StackSetup`'s controller from
its start configuration for a duration, moving targets and obstacles as the
file says; :meth:`RunLog.write_csv` writes the series with the columns of
:func:`csv_columns` (``hqp run FILE --duration S --out run.csv``):

- ``t``: time at the start of the tick (s);
- ``q[i]``, i = 0..nq−1: the configuration at ``t``;
- ``qdot[i]``, i = 0..nv−1: the joint velocity applied over ``[t, t + dt]``;
- ``error[NAME]``, one per stack entry in priority order: a task's ``||e||``
  or a limit's violation (0 when it holds) at ``t``; empty while the entry
  is inactive;
- ``min_distance``: the smallest distance a collision limit watches (m),
  ``inf`` when none is within its influence distance.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from hqp._checks import positive
from hqp.control import StepResult

from .files import StackSetup

__all__ = ["RunLog", "csv_columns", "run_stack"]


def csv_columns(nq: int, nv: int, names: Sequence[str]) -> list[str]:
    """The header of a run's CSV (see the module docstring)."""
    return [
        "t",
        *(f"q[{i}]" for i in range(nq)),
        *(f"qdot[{i}]" for i in range(nv)),
        *(f"error[{name}]" for name in names),
        "min_distance",
    ]


@dataclass(frozen=True)
class RunLog:
    """The time series of one run, one row per tick.

    Attributes:
        t: Tick start times (N,), s.
        q: Configurations at ``t`` (N, nq).
        v: Joint velocities applied from ``t`` (N, nv), rad/s or m/s.
        names: The stack's entry names, in priority order at the start.
        errors: Entry name -> figure at ``t`` (N,) (NaN while inactive).
        min_distance: Smallest watched distance at ``t`` (N,), m (inf if none).
        q_final: The configuration after the last tick (nq,).
        wall_time: Seconds the run took.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    names: tuple[str, ...]
    errors: dict[str, NDArray[np.float64]]
    min_distance: NDArray[np.float64]
    q_final: NDArray[np.float64]
    wall_time: float

    @property
    def columns(self) -> list[str]:
        """The CSV header (:func:`csv_columns`)."""
        return csv_columns(self.q.shape[1], self.v.shape[1], self.names)

    def write_csv(self, out: str | Path | IO[str]) -> None:
        """Write the series as CSV (a path, or an open text stream such as ``sys.stdout``)."""
        if isinstance(out, (str, Path)):
            with open(out, "w", newline="", encoding="utf-8") as f:
                self._write(f)
        else:
            self._write(out)

    def to_csv(self) -> str:
        """The CSV text."""
        buffer = io.StringIO()
        self._write(buffer)
        return buffer.getvalue()

    def _write(self, f: IO[str]) -> None:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(self.columns)
        for k in range(self.t.size):
            row: list[str] = [repr(float(self.t[k]))]
            row += [repr(float(x)) for x in self.q[k]]
            row += [repr(float(x)) for x in self.v[k]]
            for name in self.names:
                e = float(self.errors[name][k])
                row.append("" if math.isnan(e) else repr(e))
            row.append(repr(float(self.min_distance[k])))
            writer.writerow(row)


def run_stack(
    setup: StackSetup,
    *,
    duration: float,
    on_tick: Callable[[float, StepResult], None] | None = None,
) -> RunLog:
    """Run ``setup``'s controller from its start configuration for ``duration`` seconds.

    ``round(duration / dt)`` ticks (at least one); before tick ``k`` the
    targets and obstacles are put where their motions are at ``t = k dt``
    (:meth:`StackSetup.apply_motions`). The setup is reset first (targets,
    obstacles, the controller's previous velocity), so two runs of one setup
    give the same series.

    Args:
        setup: What :func:`~hqp.stacks.load_stack` returned.
        duration: Simulated time (s), > 0.
        on_tick: Called after each tick with ``(t, result)``.

    Raises:
        InvalidOptionError: ``duration`` not finite and > 0.
    """
    duration = positive(duration, "duration (s)")
    ctrl = setup.controller
    n = max(1, round(duration / ctrl.dt))
    names = tuple(t.name for t in setup.stack.tasks)
    setup.reset()
    q = np.array(setup.q0, dtype=float)
    t = np.arange(n) * ctrl.dt
    qs = np.empty((n, setup.robot.nq))
    vs = np.empty((n, setup.robot.nv))
    errors = {name: np.full(n, np.nan) for name in names}
    d_min = np.empty(n)
    start = time.perf_counter()
    for k in range(n):
        setup.apply_motions(float(t[k]))
        result = ctrl.step(q)
        qs[k], vs[k], d_min[k] = q, result.v, result.min_distance
        for name, value in result.errors.items():
            if name in errors:
                errors[name][k] = value
        if on_tick is not None:
            on_tick(float(t[k]), result)
        q = result.q
    return RunLog(
        t=t,
        q=qs,
        v=vs,
        names=names,
        errors=errors,
        min_distance=d_min,
        q_final=q,
        wall_time=time.perf_counter() - start,
    )
