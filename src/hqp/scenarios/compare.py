"""Scenarios × backends × solvers × parameter grids × seeds: run them all, tabulate, draw.

:func:`expand` lists the runs (:class:`Job`, in a fixed order), :func:`run_jobs`
executes them (in this process, in ``workers`` local processes, or on a Dask
distributed cluster given by its scheduler's address), :func:`table` makes
one tidy table of the runs (a row per run: what was asked, then what was
measured), and :func:`compare` does the three and writes the table and the
figures into a folder.

The same jobs give the same table whichever way they ran: every run is a
deterministic function of its job (its seed included) and rows come back
in job order. The timing columns (:data:`hqp.scenarios.TIMING_METRICS`)
are wall-clock measurements and differ from run to run.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import operator
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hqp.errors import InvalidOptionError, UnknownBackendError
from hqp.qp import check_solver, installed_solvers
from hqp.solve import BACKENDS

from .core import Run, Setup
from .registry import SCENARIOS, get

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["ID_COLUMNS", "TABLE_FORMATS", "Job", "compare", "expand", "run_jobs", "table"]

logger = logging.getLogger(__name__)

#: Formats :func:`compare` writes the table in (``"parquet"`` needs pyarrow or fastparquet).
TABLE_FORMATS: tuple[str, ...] = ("csv", "parquet")
#: The columns that say which run a row is, before the parameters and the metrics.
ID_COLUMNS: tuple[str, ...] = ("scenario", "backend", "solver", "seed")


@dataclass(frozen=True)
class Job:
    """One run to make: everything :meth:`hqp.scenarios.Scenario.run` needs, checked.

    Attributes:
        index: Position in the list of jobs (the row of the table).
        scenario: Scenario name.
        backend: Backend (``None``: the run uses none).
        solver: QP solver (``None``: default or none).
        seed: Seed (``None``: the lecture's example as stated).
        params: ``(name, value)`` of every parameter, in the scenario's order.
    """

    index: int
    scenario: str
    backend: str | None
    solver: str | None
    seed: int | None
    params: tuple[tuple[str, Any], ...]

    def setup(self) -> Setup:
        """The run's :class:`~hqp.scenarios.Setup`."""
        return Setup(self.scenario, dict(self.params), self.backend, self.solver, self.seed)


# ---------------------------------------------------------------------- expanding
def _names(scenarios: str | Sequence[str]) -> list[str]:
    if isinstance(scenarios, str):
        scenarios = list(SCENARIOS) if scenarios == "all" else [scenarios]
    names = list(dict.fromkeys(scenarios))
    if not names:
        raise InvalidOptionError("no scenario given")
    for name in names:
        get(name)  # raises UnknownScenarioError with the names
    return names


def _seeds(seeds: int | Sequence[int] | None) -> list[int | None]:
    if seeds is None:
        return [None]
    if isinstance(seeds, (int,)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise InvalidOptionError(f"seeds must be ≥ 1 (the number of seeds), got {seeds}")
        return list(range(seeds))
    out: list[int | None] = []
    for s in seeds:
        try:
            out.append(operator.index(s))
        except TypeError:
            raise InvalidOptionError(f"a seed must be an integer, got {s!r}") from None
    if not out:
        raise InvalidOptionError("seeds is empty")
    return out


def _solvers(solvers: str | Sequence[str] | None) -> list[str | None]:
    if solvers is None:
        return [None]
    if isinstance(solvers, str):
        solvers = list(installed_solvers()) if solvers == "all" else [solvers]
    return [check_solver(s) for s in dict.fromkeys(solvers)]


def expand(
    scenarios: str | Sequence[str] = "all",
    *,
    backends: str | Sequence[str] | None = None,
    solvers: str | Sequence[str] | None = None,
    params: Mapping[str, Sequence[Any]] | None = None,
    seeds: int | Sequence[int] | None = None,
) -> list[Job]:
    """The runs of a comparison, in order: scenario, parameters, backend, solver, seed.

    Args:
        scenarios: A name, a sequence of names, or ``"all"``.
        backends: ``None`` (each scenario's first backend, ``"hqp"`` for most),
            ``"all"`` (every backend each scenario runs under) or a name or
            names (those of them each scenario runs under). Runs that use no
            backend (the torque level, a potential-field descent) are made
            once, backend ``None``.
        solvers: QP solvers of backend ``"hqp"``: ``None`` (hqp's default),
            ``"all"`` (:func:`hqp.installed_solvers`), or a name or names.
            Other backends run once, solver ``None``.
        params: Parameter name -> the values to sweep; the other parameters
            sweep their :attr:`~hqp.scenarios.Parameter.grid` (the lecture
            figure's panels) or keep their default. A name applies to the
            scenarios that take it and must be taken by at least one.
        seeds: ``None`` (the lecture's examples as stated), a count ``N``
            (seeds ``0 … N−1``) or a sequence of seeds.

    Raises:
        UnknownScenarioError: An unknown scenario.
        UnknownBackendError, UnknownSolverError: An unknown backend or solver.
        InvalidOptionError: A parameter no scenario takes, a bad value, a
            backend none of its scenarios runs under.
    """
    names = _names(scenarios)
    params = {
        k: list(v) if not isinstance(v, (str, bytes)) else [v] for k, v in (params or {}).items()
    }
    taken = {p.name for n in names for p in get(n).parameters}
    unknown = sorted(set(params) - taken)
    if unknown:
        raise InvalidOptionError(
            f"no scenario of {names} takes parameter(s) {unknown}; they take {sorted(taken)}"
        )
    seed_list = _seeds(seeds)
    solver_list = _solvers(solvers)
    if isinstance(backends, str) and backends != "all":
        backends = [backends]
    if backends is not None and backends != "all":
        backends = list(dict.fromkeys(backends))
        for b in backends:
            if b not in BACKENDS:
                raise UnknownBackendError(f"unknown backend {b!r}; choose one of {list(BACKENDS)}")
    jobs: list[Job] = []
    for name in names:
        scenario = get(name)
        own = {k: v for k, v in params.items() if k in {p.name for p in scenario.parameters}}
        for combo in scenario.grid(own):
            if not scenario.runs_backend(combo):
                run_backends: list[str | None] = [None]
            elif backends is None:
                run_backends = [scenario.backends[0]]
            elif backends == "all":
                run_backends = list(scenario.backends)
            else:
                run_backends = [b for b in backends if b in scenario.backends]
                for b in backends:
                    if b not in scenario.backends:
                        logger.info("scenario %r does not run under backend %r: skipped", name, b)
                if not run_backends:
                    raise InvalidOptionError(
                        f"scenario {name!r} runs under backends {list(scenario.backends)}, "
                        f"none of {list(backends)}"
                    )
            for backend in run_backends:
                for solver in solver_list if backend == "hqp" else [None]:
                    for seed in seed_list:
                        setup = scenario.setup(backend=backend, solver=solver, seed=seed, **combo)
                        jobs.append(
                            Job(
                                len(jobs),
                                name,
                                setup.backend,
                                setup.solver,
                                setup.seed,
                                tuple(setup.params.items()),
                            )
                        )
    return jobs


# ---------------------------------------------------------------------- running
def execute(job: Job) -> Run:
    """Run one job; a failure is recorded in :attr:`Run.error`, not raised (a study goes on)."""
    scenario = get(job.scenario)
    try:
        return scenario.execute_setup(job.setup())
    except Exception as exc:  # one failed run must not end a study of thousands
        message = f"{type(exc).__name__}: {exc}"
        logger.warning(
            "run %d (%s, backend %s) failed: %s", job.index, job.scenario, job.backend, message
        )
        return Run(
            job.scenario, job.backend, job.solver, job.seed, dict(job.params), None, {}, message
        )


def _bar(total: int, progress: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(
        total=total, disable=not progress, desc="hqp compare", unit="run", dynamic_ncols=True
    )


def run_jobs(
    jobs: Sequence[Job],
    *,
    workers: int = 1,
    scheduler: Any = None,
    progress: bool = False,
) -> list[Run]:
    """Execute ``jobs``; the runs come back in job order however they were executed.

    Args:
        jobs: From :func:`expand`.
        workers: Local processes (1: in this process), started as a Dask nanny
            starts its workers: a fresh interpreter with one BLAS thread
            (``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``
            = 1 unless set). Ignored with ``scheduler``.
        scheduler: A Dask distributed scheduler's address (``"tcp://host:8786"``)
            or a ``distributed.Client``; every worker needs hqp installed.
        progress: Show a progress bar (tqdm, on stderr).

    Raises:
        InvalidOptionError: ``workers`` below 1.
    """
    try:
        workers = operator.index(workers)
    except TypeError:
        raise InvalidOptionError(f"workers must be an integer ≥ 1, got {workers!r}") from None
    if workers < 1:
        raise InvalidOptionError(f"workers must be an integer ≥ 1, got {workers}")
    runs: list[Run | None] = [None] * len(jobs)
    slot = {job.index: i for i, job in enumerate(jobs)}
    with _bar(len(jobs), progress) as bar:
        if scheduler is not None:
            _run_dask(jobs, scheduler, runs, slot, bar)
        elif workers == 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                bar.set_postfix_str(job.scenario, refresh=False)
                runs[i] = execute(job)
                bar.update()
        else:
            context = multiprocessing.get_context("spawn")  # a fresh interpreter, as a Dask worker
            with (
                _worker_environment(),
                ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool,
            ):
                futures = {pool.submit(execute, job): job.index for job in jobs}
                for future in as_completed(futures):
                    runs[slot[futures[future]]] = future.result()
                    bar.update()
    return [r for r in runs if r is not None]


#: What a Dask nanny sets for its workers (distributed's ``nanny.pre-spawn-environ``): one
#: BLAS thread per process, so that N processes on N cores do not fight over them.
_WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Set :data:`_WORKER_ENVIRONMENT` (where the user has not) while worker processes start."""
    added = {k: v for k, v in _WORKER_ENVIRONMENT.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def _run_dask(jobs: Sequence[Job], scheduler: Any, runs: list, slot: dict, bar: Any) -> None:
    try:
        import distributed
    except ImportError:
        raise InvalidOptionError(
            "a Dask scheduler needs the 'distributed' package: pip install distributed"
        ) from None
    own = not isinstance(scheduler, distributed.Client)
    client = distributed.Client(scheduler) if own else scheduler
    try:
        futures = client.map(execute, list(jobs), pure=False)
        index = {f.key: job.index for f, job in zip(futures, jobs, strict=True)}
        for future in distributed.as_completed(futures):
            runs[slot[index[future.key]]] = future.result()
            bar.update()
    finally:
        if own:
            client.close()


# ---------------------------------------------------------------------- the table
def table(runs: Iterable[Run]) -> pd.DataFrame:
    """One tidy table of runs, a row per run.

    Columns: ``scenario, backend, solver, seed``, the parameters (every
    scenario's, empty where a scenario does not take one), ``status`` and
    ``error``, then the metrics (empty where a run has none).

    Raises:
        InvalidOptionError: A parameter named like a metric (the columns would clash).
    """
    import pandas as pd

    runs = list(runs)
    param_cols: dict[str, None] = {}
    metric_cols: dict[str, None] = {}
    for run in runs:
        param_cols.update(dict.fromkeys(run.params))
        metric_cols.update(dict.fromkeys(run.metrics))
    clash = sorted(
        (set(param_cols) & set(metric_cols)) | (set(param_cols) & {*ID_COLUMNS, "status", "error"})
    )
    if clash:
        raise InvalidOptionError(f"parameter(s) {clash} are named like columns of the table")
    rows = []
    for run in runs:
        row: dict[str, Any] = {
            "scenario": run.scenario,
            "backend": run.backend,
            "solver": run.solver,
            "seed": run.seed,
        }
        row.update({k: run.params.get(k) for k in param_cols})
        row["status"] = "ok" if run.ok else "failed"
        row["error"] = run.error or ""
        row.update({k: run.metrics.get(k, math.nan) for k in metric_cols})
        rows.append(row)
    columns = [*ID_COLUMNS, *param_cols, "status", "error", *metric_cols]
    df = pd.DataFrame(rows, columns=columns)
    df["seed"] = df["seed"].astype("Int64")
    return df


def _write_table(df: pd.DataFrame, out: Path, fmt: str) -> Path:
    if fmt == "csv":
        path = out / "results.csv"
        df.to_csv(path, index=False)
        return path
    path = out / "results.parquet"
    try:
        df.to_parquet(path, index=False)
    except ImportError as exc:
        raise InvalidOptionError(
            f"table format 'parquet' needs pyarrow or fastparquet (pip install pyarrow): {exc}"
        ) from None
    return path


def compare(
    scenarios: str | Sequence[str] = "all",
    *,
    backends: str | Sequence[str] | None = None,
    solvers: str | Sequence[str] | None = None,
    params: Mapping[str, Sequence[Any]] | None = None,
    seeds: int | Sequence[int] | None = None,
    workers: int = 1,
    scheduler: Any = None,
    out: str | Path | None = None,
    table_format: str | None = "csv",
    figure_formats: Sequence[str] = ("png", "svg"),
    progress: bool = False,
) -> pd.DataFrame:
    """Run a comparison and return its table (see the module docstring).

    Args:
        scenarios: What to run: names or ``"all"`` (see :func:`expand`).
        backends: Backends (see :func:`expand`).
        solvers: QP solvers of backend ``"hqp"`` (see :func:`expand`).
        params: Parameter name -> values to sweep (see :func:`expand`).
        seeds: ``None``, a count or a sequence (see :func:`expand`).
        workers: Local processes (see :func:`run_jobs`).
        scheduler: A Dask scheduler's address or client (see :func:`run_jobs`).
        progress: Show a progress bar.
        out: Folder to write into (created if needed); ``None`` writes nothing.
            It gets ``results.csv`` (or ``.parquet``), ``<scenario>.<format>``
            (each scenario's lecture figure, :mod:`hqp.scenarios.figures`)
            and, for a scenario run under several backends,
            ``<scenario>-backends.<format>`` (its metrics by backend).
        table_format: ``"csv"``, ``"parquet"`` or ``None`` (no table file).
        figure_formats: Matplotlib formats of the figures (``()``: none).

    Returns:
        The table (:func:`table`), a row per run in job order.

    Raises:
        InvalidOptionError: A bad option (see :func:`expand`); an unknown
            table format, before anything runs.
    """
    if table_format is not None and table_format not in TABLE_FORMATS:
        raise InvalidOptionError(
            f"unknown table format {table_format!r}; choose one of {list(TABLE_FORMATS)}"
        )
    jobs = expand(scenarios, backends=backends, solvers=solvers, params=params, seeds=seeds)
    logger.info("hqp compare: %d runs", len(jobs))
    runs = run_jobs(jobs, workers=workers, scheduler=scheduler, progress=progress)
    df = table(runs)
    failed = int((df["status"] == "failed").sum()) if len(df) else 0
    if failed:
        logger.warning("%d of %d runs failed (see the table's 'error' column)", failed, len(df))
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        if table_format is not None:
            logger.info("wrote %s", _write_table(df, folder, table_format))
        if figure_formats:
            from .figures import write_figures

            for path in write_figures(runs, df, folder, formats=tuple(figure_formats)):
                logger.info("wrote %s", path)
    return df
