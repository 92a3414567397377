"""hqp compare and hqp.scenarios.compare: the table, the figures, and the same table however it ran.

The runs are the priority swap, shortened (``steps``, ``settle``) so that a
comparison of every backend takes seconds.
"""

from __future__ import annotations

import pandas as pd
import pytest

import hqp
import hqp.scenarios as scenarios
from hqp.cli import main
from hqp.errors import InvalidOptionError, UnknownBackendError
from hqp.scenarios.cli import parse_params

SHORT = {"steps": [25], "settle": [20]}


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    """The table without the wall-clock columns."""
    return df.drop(columns=list(scenarios.TIMING_METRICS))


def test_hqp_compare_on_priority_swap_with_every_backend_and_three_seeds_writes_table_and_figures(
    tmp_path, capsys
):
    out = tmp_path / "swap"
    argv = ["compare", "--scenario", "priority_swap", "--backend", "all", "--seeds", "3"]
    argv += ["--param", "steps=25", "--param", "settle=20", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert "36 runs, 0 failed" in capsys.readouterr().out
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 2 * 6 * 3  # orders × backends × seeds
    assert list(df.columns[:4]) == ["scenario", "backend", "solver", "seed"]
    assert set(df["backend"]) == set(hqp.BACKENDS)
    assert sorted(df["seed"].unique()) == [0, 1, 2]
    assert set(df["order"]) == {"obstacle_first", "tracking_first"}
    assert (df["status"] == "ok").all() and (df["ticks"] == 25).all()
    for column in ("error_max[tracking]", "min_distance", "safety_violation_max"):
        assert df[column].notna().all()
    assert {"joint_limit_violation_max", "velocity_jump_max", "solve_time_mean"} <= set(df.columns)
    # a row per run, in job order: scenario, order, backend, seed
    first = df.iloc[:3]
    assert list(first["seed"]) == [0, 1, 2] and set(first["backend"]) == {"hqp"}
    for name in ("priority_swap", "priority_swap-backends"):
        for fmt in ("png", "svg"):
            path = out / f"{name}.{fmt}"
            assert path.stat().st_size > 10_000
    assert (out / "priority_swap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_local_dask_cluster_gives_the_same_table_as_two_worker_processes_and_as_one():
    distributed = pytest.importorskip("distributed")
    kw = {"backends": ["hqp", "augmented"], "params": SHORT, "seeds": 2}
    in_process = scenarios.compare("priority_swap", **kw)
    processes = scenarios.compare("priority_swap", workers=2, **kw)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_cluster = scenarios.compare("priority_swap", scheduler=cluster.scheduler_address, **kw)
        on_client = scenarios.compare("priority_swap", scheduler=client, **kw)
    assert len(in_process) == 2 * 2 * 2
    pd.testing.assert_frame_equal(_comparable(processes), _comparable(on_cluster))
    pd.testing.assert_frame_equal(_comparable(processes), _comparable(in_process))
    pd.testing.assert_frame_equal(_comparable(on_client), _comparable(on_cluster))
    assert (processes["solve_time_mean"] > 0).all()  # measured, just not comparable


def test_runs_that_use_no_backend_run_once_and_backends_a_scenario_lacks_are_skipped():
    jobs = scenarios.expand(
        ["obstacle_strategies", "alpha_blend"],
        backends=["hqp", "successive"],
        params={"strategy": ["stacked", "exact"], "alpha": [0.5]},
    )
    got = [(j.scenario, j.params[0][1], j.backend) for j in jobs]
    assert got == [
        ("obstacle_strategies", "stacked", "hqp"),
        ("obstacle_strategies", "stacked", "successive"),
        ("obstacle_strategies", "exact", None),  # the formula replaces the solve
        ("alpha_blend", 0.5, "successive"),  # alpha_blend runs under successive only
    ]
    solvers = scenarios.expand("priority_swap", backends="all", solvers=["proxqp", "daqp"])
    pairs = {(j.backend, j.solver) for j in solvers}
    assert ("hqp", "proxqp") in pairs and ("hqp", "daqp") in pairs
    assert ("augmented", None) in pairs and ("augmented", "daqp") not in pairs
    assert len(solvers) == 2 * (2 + 5)  # orders × (hqp's two solvers + five projector backends)


def test_a_failed_run_is_a_row_with_its_error_and_the_study_goes_on(monkeypatch):
    import hqp.scenarios.kinematic as kinematic

    calls = []
    real = kinematic.planar_line

    def flaky(setup, **kw):
        calls.append(setup.params["order"])
        if setup.params["order"] == "tracking_first":
            raise RuntimeError("solver exploded")
        return real(setup, **kw)

    monkeypatch.setattr(kinematic, "planar_line", flaky)
    df = scenarios.compare("priority_swap", params=SHORT)
    assert calls == ["obstacle_first", "tracking_first"]
    assert list(df["status"]) == ["ok", "failed"]
    assert df.loc[1, "error"] == "RuntimeError: solver exploded"
    assert pd.isna(df.loc[1, "min_distance"]) and df.loc[0, "ticks"] == 25


def test_bad_comparisons_are_refused_before_anything_runs(tmp_path):
    with pytest.raises(
        InvalidOptionError, match=r"no scenario of \['priority_swap'\] takes .*'alpha'"
    ):
        scenarios.compare("priority_swap", params={"alpha": [0.5]})
    with pytest.raises(scenarios.UnknownScenarioError, match="unknown scenario 'swap'"):
        scenarios.compare("swap")
    with pytest.raises(UnknownBackendError, match="unknown backend 'fast'"):
        scenarios.compare("priority_swap", backends=["fast"])
    with pytest.raises(InvalidOptionError, match=r"runs under backends \['successive'\], none of"):
        scenarios.compare("alpha_blend", backends=["hqp"])
    with pytest.raises(InvalidOptionError, match="unknown table format 'xlsx'"):
        scenarios.compare("priority_swap", table_format="xlsx", out=tmp_path)
    with pytest.raises(InvalidOptionError, match="seeds must be ≥ 1"):
        scenarios.compare("priority_swap", seeds=0)
    with pytest.raises(InvalidOptionError, match="workers must be an integer ≥ 1"):
        scenarios.run_jobs([], workers=0)
    with pytest.raises(InvalidOptionError, match=r"--param takes NAME=VALUE"):
        parse_params(["alpha"])
    assert parse_params(["alpha=0, 0.5", "steps=9"]) == {"alpha": ["0", "0.5"], "steps": ["9"]}
    assert not list(tmp_path.iterdir())


def test_the_command_says_what_is_wrong_and_lists_the_scenarios(capsys):
    assert main(["compare", "--scenario", "priority_swap", "--param", "alpha=1"]) == 2
    assert "takes parameter(s) ['alpha']" in capsys.readouterr().err
    assert main(["compare", "--list"]) == 0
    listing = capsys.readouterr().out
    for name in scenarios.available_scenarios():
        assert f"{name}: " in listing
    assert "--param alpha=... (default 1.0; grid [0.0, 0.25, 0.5, 0.75, 1.0])" in listing


def test_the_table_can_be_written_as_parquet(tmp_path):
    pytest.importorskip("pyarrow")
    df = scenarios.compare(
        "priority_swap", params=SHORT, out=tmp_path, table_format="parquet", figure_formats=()
    )
    back = pd.read_parquet(tmp_path / "results.parquet")
    pd.testing.assert_frame_equal(back, df)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.parquet"]
