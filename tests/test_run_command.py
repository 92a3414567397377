"""``hqp run FILE --duration S [--out run.csv]``: every shipped file runs headless to a CSV."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from hqp.cli import main
from hqp.stacks import csv_columns, load_stack, load_stack_text, run_stack, scene_files

DOCS = Path(__file__).resolve().parent.parent / "docs" / "stacks.md"


def _read(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


@pytest.mark.parametrize("name", sorted(scene_files()))
def test_hqp_run_on_every_shipped_file_finishes_and_writes_the_documented_columns(
    name, tmp_path, capsys
):
    out = tmp_path / f"{name}.csv"
    assert main(["run", str(scene_files()[name]), "--duration", "0.05", "--out", str(out)]) == 0
    summary = capsys.readouterr().err
    assert (
        f"hqp run {name}.yaml: 5 ticks of 10 ms (0.05 s)" in summary and f"wrote {out}" in summary
    )
    header, rows = _read(out.read_text())
    setup = load_stack(scene_files()[name])
    names = [t.name for t in setup.stack.tasks]
    assert header == csv_columns(setup.robot.nq, setup.robot.nv, names)
    assert header[0] == "t" and header[-1] == "min_distance"
    assert header[1 : 1 + setup.robot.nq] == [f"q[{i}]" for i in range(setup.robot.nq)]
    assert [h for h in header if h.startswith("error[")] == [f"error[{n}]" for n in names]
    assert len(rows) == 5
    values = np.array([[float(x) for x in row] for row in rows])
    np.testing.assert_allclose(values[:, 0], [0.0, 0.01, 0.02, 0.03, 0.04])
    np.testing.assert_array_equal(values[0, 1 : 1 + setup.robot.nq], setup.q0)  # starts at q0
    assert np.isfinite(values[:, :-1]).all()


def test_the_csv_columns_are_those_docs_stacks_md_names():
    text = DOCS.read_text()
    for column in ("`t`", "`q[i]`", "`qdot[i]`", "`error[NAME]`", "`min_distance`"):
        assert column in text, column


def test_a_shipped_scene_runs_by_name_and_writes_csv_to_standard_output(capsys):
    assert main(["run", "planar", "--duration", "0.03"]) == 0
    captured = capsys.readouterr()
    header, rows = _read(captured.out)
    assert header[:2] == ["t", "q[0]"] and len(rows) == 3
    assert "error[tracking]" in header and "hqp run planar.yaml" in captured.err


def test_the_run_follows_the_controller_and_the_motions_of_the_file():
    text = """
hqp_stack: 1
robot: {preset: planar, options: {n: 4}}
obstacles:
  ball:
    shape: sphere
    radius: 0.1
    position: [1.2, -0.8, 0.0]
    motion: {type: waypoints, times: [0.0, 0.5], positions: [[1.2, -0.8, 0.0], [1.2, 0.3, 0.0]]}
tasks:
  limits: {type: joint_limit}
  avoid: {type: obstacle_limit, d_safe: 0.05, d_influence: 0.25}
  tip: {type: frame, frame: ee, mode: position, mask: [true, true, false], target: [1.4, 0.6, 0]}
  posture: {type: posture, gain: 0.2}
stack: avoid / tip / posture << limits
controller: {dt: 0.02}
"""
    setup = load_stack_text(text)
    log = run_stack(setup, duration=1.0)
    assert log.t.size == 50 and log.q.shape == (50, 4) and log.v.shape == (50, 4)
    # The ball comes up into the arm's influence zone and the damper keeps d_safe.
    assert math.isinf(log.min_distance[0]) and np.isfinite(log.min_distance[-10:]).all()
    assert log.min_distance.min() >= 0.05 - 1e-3
    np.testing.assert_allclose(setup.obstacles["ball"].position, [1.2, 0.3, 0.0])
    np.testing.assert_allclose(log.q[1:], log.q[:-1] + 0.02 * log.v[:-1], atol=1e-12)
    again = run_stack(setup, duration=1.0)  # a run resets the setup first: the same series
    np.testing.assert_array_equal(again.q, log.q)
    header, rows = _read(log.to_csv())
    assert rows[0][header.index("min_distance")] == "inf"


def test_an_inactive_entry_leaves_its_error_column_empty():
    setup = load_stack(scene_files()["planar"])
    setup.stack.deactivate("posture")
    try:
        log = run_stack(setup, duration=0.02)
        header, rows = _read(log.to_csv())
        column = header.index("error[posture]")
        assert [row[column] for row in rows] == ["", ""]
        assert np.isnan(log.errors["posture"]).all()
    finally:
        setup.stack.activate("posture")


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["run", "nowhere.yaml", "--duration", "1"],
            "hqp run: nowhere.yaml: expected a readable file",
        ),
        (["run", "planar", "--duration", "0"], "hqp run: --duration must be > 0 s, got 0"),
    ],
)
def test_a_bad_file_or_duration_exits_with_status_2_and_says_why(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_malformed_file_is_reported_with_its_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("hqp_stack: 1\nrobot: {preset: panda}\ntasks: {a: {type: frme}}\nstack: a\n")
    assert main(["run", str(bad), "--duration", "1"]) == 2
    assert f"{bad}: tasks.a.type: expected one of frame" in capsys.readouterr().err
