"""Every script of examples/ runs headless with a short horizon and reaches the outcome it shows.

Each example is imported from its file and its ``main`` run with the
arguments below; the assertions are the claims of its docstring, in numbers.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def example(name: str):
    """The module ``examples/<name>.py`` (imported once, as ``hqp_example_<name>``)."""
    module_name = f"hqp_example_{name}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(autouse=True)
def one_blas_thread():
    # The examples' matrices are 7x7 to 35x35: a multi-threaded BLAS only adds
    # synchronisation (5x slower ticks on a loaded 2-core machine).
    with threadpool_limits(limits=1):
        yield


def test_every_example_has_a_test_here_and_a_docstring_that_says_how_to_run_it():
    tested = {
        name.removeprefix("test_").split("_shows")[0]
        for name in globals()
        if name.startswith("test_") and "_shows" in name
    }
    scripts = {p.stem for p in EXAMPLES.glob("*.py")}
    assert scripts == tested, (
        f"untested: {sorted(scripts - tested)}, stale: {sorted(tested - scripts)}"
    )
    for name in scripts:
        doc = example(name).__doc__
        assert doc and f"python examples/{name}.py" in doc, f"{name}: docstring lacks 'Run: ...'"
        assert len((EXAMPLES / f"{name}.py").read_text().splitlines()) <= 90, f"{name} is long"


def test_solver_core_shows_hqp_keeping_the_bounds_meeting_task_1_closest_to_task_2():
    figures = example("solver_core").main(repeats=3)
    assert set(figures) == {"hqp", "successive", "augmented", "extended", "dls_extended",
                            "priority_dls"}  # fmt: skip
    best = figures["hqp"]
    assert best["bounds violation"] < 1e-9 and best["task 1 residual"] < 1e-9
    for backend, other in figures.items():
        if backend == "hqp":
            continue
        gave_up = (
            other["bounds violation"] > 1e-6
            or other["task 1 residual"] > 1e-6
            or other["task 2 residual"] > best["task 2 residual"] + 1e-6
        )
        assert gave_up, backend
    assert figures["extended"]["task 1 residual"] > 0.1  # no priority at all


def test_panda_reach_shows_the_moving_sphere_kept_at_d_safe_and_the_target_reached():
    module = example("panda_reach")
    figures = module.main(duration=5.0)
    assert figures["closest distance (m)"] >= module.D_SAFE
    assert figures["hand error (m)"] < 1e-3
    assert figures["within limits"] == 1.0


def test_priority_swap_shows_the_safety_distance_kept_or_the_target_followed_by_order():
    module = example("priority_swap")
    figures = module.main(duration=3.0)
    obstacle_first, tracking_first = figures["obstacle first"], figures["tracking first"]
    assert obstacle_first["smallest distance (m)"] >= module.D_SAFE  # d ≥ d_safe every tick
    assert obstacle_first["largest tracking error (m)"] > 0.3  # ... at the target's expense
    assert tracking_first["largest tracking error (m)"] < 2e-3  # the target is followed
    assert tracking_first["smallest distance (m)"] < 0.0  # ... straight through the ball


def test_humanoid_balance_shows_the_com_kept_over_the_feet_and_the_hand_stopped_short():
    figures = example("humanoid_balance").main(duration=3.0)
    assert figures["smallest CoM slack to the margin (m)"] > -1e-5  # inside the margin band
    assert figures["largest foot error"] < 5e-3
    assert figures["hand error at the end (m)"] < figures["hand error at start (m)"] - 0.3
    assert figures["hand error at the end (m)"] > 0.2  # balance stopped it short


def test_dual_arm_shows_the_slave_following_the_master():
    figures = example("dual_arm").main(duration=2.0)
    assert figures["master raised (m)"] > 0.25
    assert figures["largest slave error"] < 5e-3
    assert figures["relative position drift (m)"] < 5e-3
    assert figures["closest self pair (m)"] >= 0.03


def test_torque_virtual_forces_shows_the_elbow_pushed_out_and_the_hand_held():
    figures = example("torque_virtual_forces").main(duration=1.0)
    assert figures["distance at the start (m)"] == pytest.approx(0.05, abs=1e-3)
    assert figures["distance at the end (m)"] > 0.15  # out of the 0.15 m influence zone
    assert figures["largest hand position error (m)"] < 1e-4


def test_plan_then_track_shows_b_reached_around_the_ball():
    figures = example("plan_then_track").main(duration=8.0, resolution=32)
    assert figures["path length (rad)"] == pytest.approx(4.010, abs=1e-3)
    assert figures["error to B (rad)"] < 1e-3
    assert figures["closest distance (m)"] > 0.05


def test_ik_from_urdf_shows_every_target_converged_with_restarts():
    figures = example("ik_from_urdf").main(targets=6, restarts=5, seed=1)
    assert figures["converged"] == 6  # with the restarts, every target
    assert 6 <= figures["runs (1 + restarts used)"] <= 6 * 6
    assert figures["largest pose error (m, rad)"] < 1e-6
