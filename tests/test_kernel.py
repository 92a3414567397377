"""The compiled cascade kernel equals the numpy reference cascade.

The reference is :func:`hqp.backends.cascade.solve_cascade` with DAQP (an exact
active-set solver at 1e-12 tolerances); the kernel is
:func:`hqp.backends.compiled.solve_cascade_compiled`. Both return the
minimum-norm lexicographic optimum, which is unique, so ``x`` must agree to
round-off whatever each does inside.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from _hierarchies import random_equality_hierarchy
from hypothesis import given
from hypothesis import strategies as st

import hqp
from hqp import _cascade
from hqp.backends import compiled
from hqp.backends.cascade import solve_cascade
from hqp.backends.compiled import KERNEL_SOLVER, solve_cascade_compiled

try:  # the strategy may move next to the other shared hierarchies
    from _hierarchies import hierarchies
except ImportError:
    from test_solver_properties import hierarchies

REFERENCE_SOLVER = "daqp"
TOL = 1e-9


def _reference(levels, damping=0.0, phi_dot=None, solver=REFERENCE_SOLVER):
    return solve_cascade(tuple(levels), solver=solver, damping=damping, phi_dot=phi_dot)


def _assert_same_x(kernel, reference):
    scale = 1.0 + np.linalg.norm(reference.x)
    np.testing.assert_allclose(kernel.x, reference.x, rtol=0, atol=TOL * scale)


def _assert_equal(kernel, reference, levels=None, *, records=True, tol=TOL, **options):
    """x (and the per-level records) of the kernel are the reference's.

    DAQP's proximal loop now and then stops ~1e-8 short of a level's optimum
    (its own tolerance); then the reference cascade run with quadprog, ProxQP
    and Clarabel decides: on a degenerate level (pinned rows, an optimum that
    the objective fixes only to ~1e-15, so x only to ~3e-8) the active-set
    solvers and ProxQP can agree with each other and not with the kernel, which
    then agrees with the interior-point Clarabel to 1e-15 (and the other way
    round). Unless the kernel is lexicographically strictly better
    (:func:`_strictly_better`), x must match one of the four.
    """
    scale = 1.0 + np.linalg.norm(reference.x)
    if levels is not None:
        for solver in ("quadprog", "proxqp", "clarabel"):
            if np.max(np.abs(kernel.x - reference.x)) <= tol * scale:
                break
            reference = _reference(levels, solver=solver, **options)
    if levels is None or not _strictly_better(kernel.x, reference.x, levels):
        np.testing.assert_allclose(kernel.x, reference.x, rtol=0, atol=tol * scale)
    # The reference's solvers fail now and then on a level pinned at a vertex
    # (x does not move there, so x still agrees); the kernel must not fail more.
    assert set(kernel.failed) <= set(reference.failed)
    assert kernel.minimum_norm == reference.minimum_norm
    assert len(kernel.methods) == len(kernel.solvers) == len(kernel.times) == len(kernel.partial)
    for method, solver in zip(kernel.methods, kernel.solvers, strict=True):
        assert solver == (KERNEL_SOLVER if method == "qp" else None)
    if records:  # λ_k depends on the point reached above: where that is unique
        for k, (mine, theirs) in enumerate(zip(kernel.damping, reference.damping, strict=True)):
            if abs(mine - theirs) <= 1e-9 * max(mine, theirs) + 1e-12:
                continue
            # Damped or not, a level whose step is round-off has the same answer
            # (the reference's rule then compares the lengths of ~1e-16 steps).
            for result in (kernel, reference):
                before = result.partial[k - 1] if k else np.zeros_like(result.x)
                assert np.linalg.norm(result.partial[k] - before) <= 1e-9 * scale, (k, mine, theirs)


def _level_objective(level, x):
    """``||A x − b||² + ||dist(C x, [lower, upper])||²``: what the level minimises."""
    value = 0.0
    if level.A is not None:
        value += float(np.sum((level.A @ x - level.b) ** 2))
    if level.C is not None:
        Cx = level.C @ x
        value += float(
            np.sum(np.maximum(level.lower - Cx, 0) ** 2 + np.maximum(Cx - level.upper, 0) ** 2)
        )
    return value


def _strictly_better(x, x_ref, levels):
    """Whether ``x`` beats ``x_ref`` lexicographically: at the first level whose
    objectives differ by more than round-off (1e-18, a residual of 1e-9, plus
    1e-12 relative), ``x``'s is the lower.

    On degenerate levels (pinned rows, several optima) the reference's QP
    solvers now and then stop ~1e-14 short of a level's optimum, which moves x
    by ~1e-7: the kernel, exact there, is not held to that x.
    """
    for level in levels:
        mine, theirs = _level_objective(level, x), _level_objective(level, x_ref)
        if abs(mine - theirs) > 1e-18 + 1e-12 * theirs:
            return mine < theirs
    return False


def _arrays(levels):
    return [(lv.A, lv.b, lv.C, lv.lower, lv.upper) for lv in levels]


# ---------------------------------------------------------------- property-based


@given(levels=hierarchies())
def test_the_kernel_returns_the_reference_x_on_random_small_hierarchies(levels):
    _assert_equal(solve_cascade_compiled(levels), _reference(levels), levels)


@given(levels=hierarchies(), data=st.data())
def test_with_a_homogeneous_term_the_kernel_returns_the_reference_x(levels, data):
    phi = np.array(
        data.draw(st.lists(st.integers(-3, 3), min_size=levels[0].n, max_size=levels[0].n))
    )
    kernel = solve_cascade_compiled(levels, phi_dot=phi)
    _assert_equal(kernel, _reference(levels, phi_dot=phi), levels, phi_dot=phi)


@st.composite
def equality_hierarchies(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 8))
    rows = draw(st.lists(st.integers(1, 5), min_size=1, max_size=4))
    return random_equality_hierarchy(rng, n, rows, rank_deficient=draw(st.booleans()))


@given(levels=equality_hierarchies(), damping=st.sampled_from([1e-3, 0.1, 1.0]))
def test_with_damping_on_equality_hierarchies_the_kernel_returns_the_reference_x(levels, damping):
    kernel = solve_cascade_compiled(levels, damping=damping)
    _assert_equal(kernel, _reference(levels, damping), levels, damping=damping)


@given(levels=hierarchies(), damping=st.sampled_from([1e-3, 0.1, 1.0]))
def test_with_damping_below_the_limits_the_kernel_returns_the_reference_x(levels, damping):
    # Equality levels first, inequality levels after: every damped step starts
    # from a unique point, so the damped answer is unique too.
    # (Which limit level takes its damped step is decided on the lengths of
    # steps that can be round-off; x is compared, not the λ_k records.)
    # Unique but not always sharp: below a step damped by λ = 1e-3, a level of
    # equalities and pinned rows that uses up the last freedom fixes x only to
    # ~2e-8 (its objective is flat to round-off over that distance; the
    # reference's solvers split into two answers 1.8e-8 apart, and the kernel
    # sides with one or the other), hence 1e-7 here.
    levels = sorted(levels, key=lambda lv: lv.C is not None)
    kernel = solve_cascade_compiled(levels, damping=damping)
    reference = _reference(levels, damping)
    _assert_equal(kernel, reference, levels, records=False, tol=1e-7, damping=damping)


@given(levels=hierarchies(), damping=st.sampled_from([1e-3, 0.1, 1.0]))
def test_with_damping_anywhere_the_kernel_is_near_the_reference_x(levels, damping):
    # A damped step starts from the point the levels above reached. Below a
    # level with several optima (a semidefinite QP: an inequality level with
    # freedom to spare) the reference picks one by a least-squares polish and
    # the kernel by its proximal loop, and the damped answers differ: by up to
    # ~2e-6 (relative) on 6000 random draws of these hierarchies, and ~3e-5 in
    # the worst case hypothesis has found.
    kernel = solve_cascade_compiled(levels, damping=damping)
    reference = _reference(levels, damping)
    _assert_equal(kernel, reference, levels, records=False, tol=1e-4, damping=damping)


@given(
    levels=hierarchies(),
    scale=st.sampled_from([1.0, 0.3, -2.0]),
    bounded=st.booleans(),
    damping=st.sampled_from([0.0, 0.1]),
    data=st.data(),
)
def test_a_scaled_identity_level_below_any_hierarchy_returns_the_reference_x(
    levels, scale, bounded, damping, data
):
    # A = c I (a posture task over every joint) skips the kernel's factorisation
    # (M = c Z has orthogonal columns of norm |c|). With ``bounded`` the level
    # has an inequality row of its own, so its QP is posed in that basis.
    n = levels[0].n
    b = np.array(data.draw(st.lists(st.integers(-3, 3), min_size=n, max_size=n)), dtype=float)
    extra = {"C": np.ones((1, n)), "lower": -0.5, "upper": 0.5} if bounded else {}
    levels = [*levels, hqp.Level(A=scale * np.eye(n), b=b, **extra)]
    if damping:  # a damped step is unique below equality levels only (see above)
        levels = sorted(levels, key=lambda lv: lv.C is not None)
    kernel = solve_cascade_compiled(levels, damping=damping)
    _assert_equal(kernel, _reference(levels, damping), levels, records=not damping, damping=damping)


def test_one_damping_per_level_is_applied_to_its_level():
    levels = _robot_like(14, 8, tasks=[6, 6], half_spaces=4)
    lams = [0.0, 0.0, 0.3, 0.0, 0.05]
    kernel = solve_cascade_compiled(levels, damping=lams)
    _assert_equal(kernel, _reference(levels, lams))
    assert kernel.damping[2] > 0.0 and kernel.damping[3] == 0.0


def test_a_limit_level_takes_the_damped_step_only_where_the_exact_one_is_far_too_long():
    # The task fixes x₀ + x₁; the limit row x₀ + 1.001 x₁ ≤ −1 keeps 0.07 % of
    # its norm in the freedom left: meeting it exactly takes a step of ~1400,
    # an algorithmic singularity. The well-posed limit x₂ ≤ −0.5 is exact.
    levels = [
        hqp.Level(A=np.array([[1.0, 1.0, 0.0]]), b=[1.0]),
        hqp.Level(C=np.array([[1.0, 1.001, 0.0]]), upper=-1.0),
        hqp.Level(C=np.array([[0.0, 0.0, 1.0]]), upper=-0.5),
        hqp.Level(A=np.eye(3), b=np.zeros(3)),
    ]
    exact = solve_cascade_compiled(levels)
    assert np.linalg.norm(exact.partial[1] - exact.partial[0]) > 1000.0
    kernel = solve_cascade_compiled(levels, damping=0.1)
    _assert_equal(kernel, _reference(levels, 0.1))
    assert kernel.damping[1] == 0.1 and kernel.damping[2] == 0.0
    assert kernel.methods[1:3] == ["qp", "qp"]
    assert np.linalg.norm(kernel.partial[1] - kernel.partial[0]) < 100.0


def test_levels_with_inequality_rows_are_not_damped_away_from_singularities():
    rng = np.random.default_rng(5)
    levels = [
        hqp.Level(C=np.eye(4), lower=-0.3, upper=0.3),
        hqp.Level(C=rng.standard_normal((3, 4)), lower=0.5),  # violated at 0: a QP
        hqp.Level(C=rng.standard_normal((2, 4)), lower=-1.0, upper=0.0),
    ]
    undamped = _reference(levels)
    for damping in (0.1, 1.0):
        kernel = solve_cascade_compiled(levels, damping=damping)
        _assert_equal(kernel, undamped)
        assert kernel.methods[1] == "qp"
        # Level 1 moves x by 0.44 to meet its rows, exactly; level 2's step is
        # nil, so whether it counts as damped is immaterial.
        assert kernel.damping[:2] == [0.0, 0.0]
        assert np.linalg.norm(kernel.partial[1] - kernel.partial[0]) > 0.4


@st.composite
def degenerate_hierarchies(draw):
    """Rank-deficient rows, copies of rows above, pinned and crossing inequality rows."""
    n = draw(st.integers(2, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pool = rng.integers(-2, 3, size=(4, n)).astype(float)  # rows are drawn from a few
    levels = []
    for i in range(draw(st.integers(2, 5))):
        kind = draw(st.sampled_from(["eq", "ineq", "both"]))
        kwargs = {"name": f"L{i}"}
        if kind in ("eq", "both"):
            m = draw(st.integers(1, 4))
            A = rng.integers(-1, 2, size=(m, 4)).astype(float) @ pool  # rank ≤ 4, repeats
            kwargs.update(A=A, b=rng.integers(-3, 4, size=m).astype(float))
        if kind in ("ineq", "both"):
            p = draw(st.integers(1, 4))
            C = rng.integers(-1, 2, size=(p, 4)).astype(float) @ pool
            lower = rng.integers(-3, 2, size=p).astype(float)
            width = draw(st.sampled_from([0.0, 1e-10, 0.5, 2.0]))  # pinned, nearly, open
            upper = lower + width * rng.integers(0, 2, size=p)
            lower = np.where(rng.random(p) < 0.2, -np.inf, lower)
            kwargs.update(C=C, lower=lower, upper=np.maximum(upper, lower))
        if kind == "ineq" and not np.any(kwargs["C"]):
            kwargs["C"] = np.ones((1, n))
            kwargs.update(lower=np.array([1.0]), upper=np.array([np.inf]))
        if "A" in kwargs and not kwargs["A"].any():
            kwargs["A"] = np.eye(n)[:1]
            kwargs["b"] = np.ones(1)
        levels.append(hqp.Level(**kwargs))
    return levels


@given(levels=degenerate_hierarchies())
def test_on_degenerate_hierarchies_the_kernel_returns_the_reference_x(levels):
    _assert_equal(solve_cascade_compiled(levels), _reference(levels), levels)


def test_an_infeasible_inequality_level_is_met_best_effort_as_in_the_reference():
    # x₀ ≥ 1 and x₀ ≤ −1 on one level: the optimum splits the violation.
    levels = [
        hqp.Level(C=np.array([[1.0, 0.0], [1.0, 0.0]]), lower=[1.0, -np.inf], upper=[np.inf, -1.0]),
        hqp.Level(A=np.eye(2), b=[3.0, 4.0]),
    ]
    kernel = solve_cascade_compiled(levels)
    _assert_equal(kernel, _reference(levels))
    np.testing.assert_allclose(kernel.x, [0.0, 4.0], atol=1e-12)
    assert kernel.methods == ["qp", "svd"]


# ---------------------------------------------------------------- robot-sized problems


def _robot_like(n: int, seed: int, *, tasks: list[int], half_spaces: int) -> list[hqp.Level]:
    """Joint box, obstacle-like half-spaces, tasks, posture (like a control tick)."""
    rng = np.random.default_rng(seed)
    levels = [
        hqp.Level(C=np.eye(n), lower=-0.2, upper=0.2, name="limits"),
        hqp.Level(C=rng.standard_normal((half_spaces, n)), lower=-0.05, name="obstacles"),
    ]
    for i, m in enumerate(tasks):
        A = rng.standard_normal((m, n))
        levels.append(hqp.Level(A=A, b=rng.standard_normal(m), name=f"task{i}"))
    levels.append(hqp.Level(A=np.eye(n), b=0.1 * rng.standard_normal(n), name="posture"))
    return levels


@pytest.mark.parametrize(
    ("n", "tasks", "half_spaces"),
    [(7, [6], 3), (14, [6, 6], 4), (35, [6, 6, 12], 5), (100, [6, 12, 24], 5)],
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_on_robot_sized_problems_the_kernel_returns_the_reference_x(n, tasks, half_spaces, seed):
    levels = _robot_like(n, seed, tasks=tasks, half_spaces=half_spaces)
    kernel = solve_cascade_compiled(levels)
    reference = _reference(levels)
    _assert_equal(kernel, reference, levels)
    assert kernel.methods == reference.methods


def test_a_robot_sized_problem_with_damping_returns_the_reference_x():
    levels = _robot_like(35, 7, tasks=[6, 6, 12], half_spaces=5)
    _assert_equal(
        solve_cascade_compiled(levels, damping=0.05), _reference(levels, 0.05), levels, damping=0.05
    )


def test_rank_deficient_tasks_of_a_large_problem_return_the_reference_x():
    # A task that repeats rows of the one above, and one spanned by two above.
    rng = np.random.default_rng(3)
    n = 30
    A1 = rng.standard_normal((6, n))
    A2 = np.vstack([A1[:3], rng.standard_normal((3, n))])
    A3 = rng.standard_normal((8, 2)) @ rng.standard_normal((2, n))
    levels = [
        hqp.Level(C=np.eye(n), lower=-0.3, upper=0.3),
        hqp.Level(A=A1, b=rng.standard_normal(6)),
        hqp.Level(A=A2, b=rng.standard_normal(6)),
        hqp.Level(A=A3, b=rng.standard_normal(8)),
        hqp.Level(A=np.eye(n), b=np.zeros(n)),
    ]
    _assert_equal(solve_cascade_compiled(levels), _reference(levels))


# ---------------------------------------------------------------- warm start


def test_warm_starts_along_a_slowly_moving_target_give_the_cold_start_x():
    levels0 = _robot_like(14, 11, tasks=[6], half_spaces=4)
    task = levels0[2]
    kernel = _cascade.Kernel()
    for t in np.linspace(0.0, 1.0, 25):
        levels = list(levels0)
        levels[2] = hqp.Level(A=task.A, b=task.b * np.cos(t) + 0.3 * np.sin(3 * t))
        warm = kernel.solve(_arrays(levels), 0.0, True, None)
        cold = _cascade.Kernel().solve(_arrays(levels), 0.0, False, None)
        np.testing.assert_allclose(warm[0], cold[0], rtol=0, atol=1e-12)
        assert warm[1] == cold[1]
        _assert_same_x(solve_cascade_compiled(levels), _reference(levels))


def test_a_warm_start_from_a_different_problem_of_the_same_shape_gives_the_cold_x():
    a = _robot_like(35, 1, tasks=[6, 6], half_spaces=5)
    b = _robot_like(35, 2, tasks=[6, 6], half_spaces=5)
    kernel = _cascade.Kernel()
    kernel.solve(_arrays(a), 0.0, True, None)  # active sets of a
    warm_b = kernel.solve(_arrays(b), 0.0, True, None)
    cold_b = _cascade.Kernel().solve(_arrays(b), 0.0, False, None)
    np.testing.assert_allclose(warm_b[0], cold_b[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kernel", ["compiled", "python"])
def test_a_damped_level_below_a_box_that_excludes_rest_compensates_the_motion_the_box_forces(
    kernel,
):
    # Six joints must keep moving (an acceleration box that excludes 0, as on a
    # quadruped braking); the task below can cancel their effect with the six
    # others. Damping the task's step from the box's point kept that forced
    # motion in the trade: residual 6.35e-3, more than ||b|| = 6.31e-3, worse
    # than not moving in task space. The damped start (x − Z Zᵀ x, the lecture's
    # DLS on q̇ itself) leaves 1.2e-4.
    rng = np.random.default_rng(3)
    n = 12
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    lower[:6] = 0.6
    box = hqp.Level(C=np.eye(n), lower=lower, upper=upper, name="box")
    task = hqp.Level(A=0.3 * rng.standard_normal((3, n)), b=0.002 * rng.standard_normal(3))
    damped = hqp.solve([box, task], damping=0.05, kernel=kernel)
    exact = hqp.solve([box, task], kernel=kernel)
    b = np.linalg.norm(task.b)
    assert exact.levels[1].residual < 1e-9  # the compensation exists
    assert np.linalg.norm(task.A @ damped.partial[0] - task.b) > 100 * b  # the box's point
    assert damped.levels[1].residual < 0.03 * b
    assert damped.levels[0].violation < 1e-9  # the box still holds
    other = hqp.solve(
        [box, task], damping=0.05, kernel="python" if kernel == "compiled" else "compiled"
    )
    np.testing.assert_allclose(damped.x, other.x, rtol=0, atol=1e-9)


def test_both_kernels_take_the_same_step_on_a_talos_obstacle_level_with_many_exact_optima():
    # One tick of a Talos loop (joint limits / feet / CoM / obstacles / hands /
    # posture, λ = 0.05, tests/data/talos_obstacle_tick.npz): the obstacle level
    # has no equality rows, so its exact step is one of many optima. Whether its
    # binding rows were nearly spanned above was read at the end of that step,
    # so the answer followed the QP's pick: the compiled kernel took the damped
    # step (violation 1.7e-2, best_effort), the reference the exact one
    # (satisfied), and x differed by 0.34. It is now read at the point the
    # levels above reached.
    data = np.load(Path(__file__).parent / "data" / "talos_obstacle_tick.npz")
    levels = [
        hqp.Level(
            name=str(data[f"{k}_name"]),
            **{
                f: data[f"{k}_{f}"] for f in ("A", "b", "C", "lower", "upper") if f"{k}_{f}" in data
            },
        )
        for k in range(6)
    ]
    damping = tuple(float(v) for v in data["damping"])
    compiled = hqp.solve(levels, damping=damping, kernel="compiled")
    reference = hqp.solve(levels, damping=damping, kernel="python")
    assert [lv.status for lv in compiled.levels] == [lv.status for lv in reference.levels]
    np.testing.assert_allclose(compiled.x, reference.x, rtol=0, atol=1e-6)
    assert compiled.levels[2].status == "satisfied"  # feet and CoM held exactly


def _saved_levels(name):
    data = np.load(Path(__file__).parent / "data" / name)
    levels, k = [], 0
    while f"{k}_name" in data:
        rows = {
            f: data[f"{k}_{f}"] for f in ("A", "b", "C", "lower", "upper") if f"{k}_{f}" in data
        }
        levels.append(hqp.Level(name=str(data[f"{k}_name"]), **rows))
        k += 1
    return levels, tuple(float(v) for v in data["damping"])


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "proxqp"])
def test_an_inequality_row_of_round_off_size_is_a_row_of_zeros_for_every_qp_solver(solver):
    # A collision row the joints do not move (6e-10 m/rad), violated: the exact
    # level pushed x along it as far as the QP's tolerance let it, then held
    # that value, so the task below lost x₀ at a point each solver chose
    # (DAQP 0.0992, ProxQP 1.4e-5, the task asking 0.5). It is now a row of zeros.
    C = np.array([[6e-10, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    levels = [
        hqp.Level(C=C, lower=[0.003, -1.0, -1.0, -1.0], upper=[np.inf, 1.0, 1.0, 1.0]),
        hqp.Level(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]), [0.5, 0.2], name="task"),
        hqp.Level(np.eye(3), np.zeros(3), name="posture"),
    ]
    for solution in (
        hqp.solve(levels, kernel="python", solver=solver),
        hqp.solve(levels, kernel="compiled"),
    ):
        np.testing.assert_allclose(solution.x, [0.5, 0.1, 0.1], rtol=0, atol=1e-9)
        assert solution.levels[0].violation == pytest.approx(0.003)  # still reported
        assert solution.level("task").status == "satisfied"


@pytest.mark.parametrize("solver", ["daqp", "quadprog", "proxqp"])
def test_a_weak_collision_row_is_held_where_it_is_and_both_kernels_agree(solver):
    # A Panda tick (limits / 3 balls / pose / posture, damped; the levels in
    # tests/data/panda_weak_row_tick.npz): a ball inside the first link's safety
    # distance, whose distance joint 1 moves by 1.9e-7 m/rad, asks 3.2e-3 m/s,
    # a step of 17 000 rad/s. The exact step ran joint 1 into its limit (2.175
    # rad/s) for 4e-7 m/s, the QP solver's tolerance deciding where along it,
    # and the pose task behind lost that joint (residual 1.81). The row is now
    # held at its value where the levels above left it: never worse, and the
    # freedom stays with the levels below.
    levels, damping = _saved_levels("panda_weak_row_tick.npz")
    weak = levels[1].C[1]
    assert 1e-7 < np.linalg.norm(weak) < 1e-6
    assert levels[1].lower[1] > 3e-3
    compiled = hqp.solve(levels, damping=damping, kernel="compiled")
    reference = hqp.solve(levels, damping=damping, kernel="python", solver=solver)
    np.testing.assert_allclose(compiled.x, reference.x, rtol=0, atol=1e-9)
    for solution in (compiled, reference):
        assert weak @ solution.x >= -1e-15  # its value at x = 0, where the limits left it
        assert abs(solution.x[0]) < 0.01  # joint 1 not run into its limit
        assert np.linalg.norm(levels[2].A @ solution.x - levels[2].b) < 1.3


def test_a_degenerate_vertex_the_active_set_solvers_fail_on_is_solved_by_the_last_fallback():
    # A G1 tick (limits / support / feet / obstacles / hand out of reach / posture,
    # 5 rad/s² acceleration limits, a ball inside the torso): the hand level's
    # optimum has 18 active acceleration rows of rank 14 in the freedom left.
    # DAQP (1e-12) called it infeasible, quadprog inconsistent, ProxQP ran out of
    # iterations: the reference skipped the hand level (x off by 0.1 rad/s).
    # Clarabel, the last fallback, solves it; the compiled kernel already did.
    assert "clarabel" in hqp.installed_solvers()
    levels, damping = _saved_levels("g1_degenerate_vertex_tick.npz")
    compiled = hqp.solve(levels, damping=damping, kernel="compiled")
    reference = hqp.solve(levels, damping=damping, kernel="python", solver="daqp")
    assert [lv.status for lv in reference.levels] == [lv.status for lv in compiled.levels]
    assert "solver_failure" not in [lv.status for lv in reference.levels]
    assert reference.levels[4].solver == "clarabel"
    np.testing.assert_allclose(reference.x, compiled.x, rtol=0, atol=1e-8)


def test_a_solutions_partial_solutions_are_one_read_only_array_whose_rows_partial_gives():
    levels = _robot_like(7, 3, tasks=[3, 2], half_spaces=2)
    for kernel in ("compiled", "python"):
        solution = hqp.solve(levels, kernel=kernel)
        rows = solution.partial_array
        assert rows.shape == (len(levels), 7) and not rows.flags.writeable
        assert all(np.array_equal(p, q) for p, q in zip(solution.partial, rows, strict=True))
    mine = np.zeros((2, 3))
    hqp.Solution(np.zeros(3), (), "hqp", None, 0.0, 1e-6, (), mine)
    mine[0, 0] = 1.0  # the caller's own array is left writable
    projector = hqp.solve([hqp.Level(A=np.eye(3), b=np.ones(3))], "augmented")
    assert projector.partial == () and projector.partial_array.shape == (0, 3)


def test_the_same_levels_give_the_same_x_to_the_last_bit_whatever_was_solved_before():
    a = _robot_like(35, 1, tasks=[6, 6], half_spaces=5)
    b = _robot_like(35, 2, tasks=[6, 6], half_spaces=5)
    first = hqp.solve(a, kernel="compiled").x
    hqp.solve(b, kernel="compiled")  # same shape: a shared warm start would guess from b
    assert np.array_equal(hqp.solve(a, kernel="compiled").x, first)
    # Two warm starts fed the same sequence keep the same history, and agree with cold.
    runs = []
    for warm in (hqp.WarmStart(), hqp.WarmStart()):
        runs.append([hqp.solve(lv, kernel="compiled", warm_start=warm).x for lv in (b, a, b, a)])
    assert all(np.array_equal(x, y) for x, y in zip(*runs, strict=True))
    np.testing.assert_allclose(runs[0][-1], first, rtol=0, atol=1e-12)


def test_a_warm_start_keeps_at_most_max_shapes_and_forgets_on_clear():
    warm = hqp.WarmStart(max_shapes=2)
    for n in (5, 6, 7):
        hqp.solve([hqp.Level(A=np.eye(n), b=np.ones(n))], warm_start=warm)
    assert len(warm) == 2
    warm.clear()
    assert len(warm) == 0


@pytest.mark.parametrize("bad", [0, 2.5, True, "4"])
def test_a_warm_start_with_a_bad_shape_count_is_refused(bad):
    with pytest.raises(hqp.InvalidOptionError, match="max_shapes"):
        hqp.WarmStart(max_shapes=bad)


def test_a_warm_start_that_is_not_one_or_given_to_a_projector_backend_is_refused():
    levels = [hqp.Level(A=np.eye(3), b=np.ones(3))]
    with pytest.raises(hqp.InvalidOptionError, match=r"warm_start must be an hqp\.WarmStart"):
        hqp.solve(levels, warm_start=True)
    with pytest.raises(ValueError, match=r"does not take \['warm_start'\]"):
        hqp.solve(levels, "extended", warm_start=hqp.WarmStart())
    with pytest.raises(hqp.InvalidOptionError, match="warm_start must be"):
        solve_cascade_compiled(levels, warm_start={})


# ---------------------------------------------------------------- failures and bad input


def test_a_level_whose_qp_fails_is_skipped_and_reported_like_the_reference_does():
    # With no iterations allowed every QP fails; only the task needs one here.
    levels = [
        hqp.Level(C=np.eye(3), lower=-0.2, upper=0.2, name="box"),
        hqp.Level(A=np.array([[1.0, 1.0, 0.0]]), b=[2.0], name="task"),  # leaves the box
        hqp.Level(A=np.eye(3), b=[0.05, 0.0, 0.1], name="posture"),  # stays inside
    ]
    x, methods, solvers, _, failed, minimum_norm, *_ = _cascade.Kernel().solve(
        _arrays(levels), 0.0, False, None, 0
    )
    assert failed == [1]
    assert methods == ["svd", "qp", "svd"]
    assert solvers == [None, None, None]
    assert minimum_norm
    # A skipped level holds nothing: as if it were not in the hierarchy.
    without = _reference([levels[0], levels[2]])
    np.testing.assert_allclose(x, without.x, atol=1e-12)
    np.testing.assert_allclose(x, [0.05, 0.0, 0.1], atol=1e-12)


def test_a_level_whose_kernel_qp_fails_is_solved_by_the_reference_solver_and_named():
    levels = [
        hqp.Level(C=np.eye(3), lower=-0.2, upper=0.2, name="box"),
        hqp.Level(A=np.array([[1.0, 1.0, 0.0]]), b=[2.0], name="task"),
        hqp.Level(A=np.eye(3), b=[0.05, 0.0, 0.1], name="posture"),
    ]
    fallback = compiled._fallback(REFERENCE_SOLVER)
    x, _, solvers, _, failed, *_ = _cascade.Kernel().solve(_arrays(levels), 0.0, False, fallback, 0)
    assert failed == []
    assert solvers == [None, REFERENCE_SOLVER, REFERENCE_SOLVER]  # the posture needs one too
    np.testing.assert_allclose(x, _reference(levels).x, atol=1e-9)
    np.testing.assert_allclose(x, [0.2, 0.2, 0.1], atol=1e-9)


def test_a_failed_minimum_norm_step_keeps_x_and_says_so():
    # x₁ + x₂ + x₃ ≥ 1 with x₁ ≤ 0.2: the level's QP lands on that row, and the
    # projection onto the free directions (all three) breaks it: a final QP.
    levels = [
        hqp.Level(C=np.eye(3), lower=-1.0, upper=[0.2, 1.0, 1.0]),
        hqp.Level(C=np.ones((1, 3)), lower=1.0),
    ]
    calls = []

    def fails_last(*qp):  # kernel QPs fail (no iterations allowed); this one decides
        calls.append(qp)
        if len(calls) == expected_calls:
            return None, None
        return compiled._fallback(REFERENCE_SOLVER)(*qp)

    expected_calls = 0
    minimum_norm = _cascade.Kernel().solve(_arrays(levels), 0.0, False, fails_last, 0)[5]
    assert minimum_norm and len(calls) == 2  # the level's QP, then the final one
    calls.clear()
    expected_calls = 2
    x, methods, solvers, _, failed, minimum_norm, *_ = _cascade.Kernel().solve(
        _arrays(levels), 0.0, False, fails_last, 0
    )
    assert (methods, solvers, failed, minimum_norm) == (["svd", "qp"], [None, "daqp"], [], False)
    level_qp = calls[0]
    y, _ = compiled._fallback(REFERENCE_SOLVER)(*level_qp)
    np.testing.assert_allclose(x, y[:3], atol=1e-12)  # the level's optimum, kept as is
    np.testing.assert_allclose(x.sum(), 1.0, atol=1e-9)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_broken_fallback_is_reported_as_a_failed_level_not_raised():
    def broken(*_):
        raise RuntimeError("boom")

    levels = [
        hqp.Level(C=np.eye(2), lower=-0.2, upper=0.2),
        hqp.Level(A=np.eye(2), b=[1.0, 1.0]),
    ]
    out = _cascade.Kernel().solve(_arrays(levels), 0.0, False, broken, 0)
    assert out[4] == [1]
    np.testing.assert_array_equal(out[0], [0.0, 0.0])


def test_huge_entries_give_a_finite_answer_or_a_failed_level_not_a_crash():
    levels = [
        hqp.Level(C=np.eye(2), lower=-1.0, upper=1.0),
        hqp.Level(A=np.array([[1e200, 1.0]]), b=[1e200]),
        hqp.Level(A=np.eye(2), b=[0.5, 0.5]),
    ]
    result = solve_cascade_compiled(levels)
    assert len(result.methods) == 3
    assert result.failed or np.all(np.isfinite(result.x))


@pytest.mark.parametrize(
    ("levels", "message"),
    [
        ([], "no levels"),
        ([(np.eye(2), np.ones(3), None, None, None)], "b has 3 entries"),
        (
            [(np.eye(2), np.ones(2), None, None, None), (np.eye(3), np.ones(3), None, None, None)],
            "columns",
        ),
        ([(np.array([[np.nan, 1.0]]), np.ones(1), None, None, None)], "finite"),
        ([(None, None, np.eye(2), np.ones(2), np.zeros(2))], "lower > upper"),
        ([(None, None, np.eye(2), np.ones(2), None)], "lower and upper"),
        ([(np.eye(2), None, None, None, None)], "go together"),
        ([(None, None, None, None, None)], "needs"),
        ([(np.ones(2), np.ones(2), None, None, None)], "2-D"),
        ([(np.eye(2), np.ones(2), None)], "tuple"),
    ],
)
def test_malformed_levels_raise_a_clear_value_error(levels, message):
    with pytest.raises(ValueError, match=message):
        _cascade.Kernel().solve(levels, 0.0)


def test_malformed_arguments_raise_clear_python_errors():
    kernel = _cascade.Kernel()
    with pytest.raises(TypeError):
        kernel.solve("levels", 0.0)
    with pytest.raises(ValueError, match="damping"):
        kernel.solve([(np.eye(2), np.ones(2), None, None, None)], -1.0)
    with pytest.raises(hqp.InvalidHierarchyError):
        solve_cascade_compiled([])
    with pytest.raises(hqp.InvalidHierarchyError, match="widths"):
        solve_cascade_compiled(
            [hqp.Level(A=np.eye(2), b=np.ones(2)), hqp.Level(A=np.eye(3), b=np.ones(3))]
        )
    with pytest.raises(hqp.InvalidHierarchyError, match=r"not an hqp\.Level"):
        solve_cascade_compiled([np.eye(2)])
    one = [hqp.Level(A=np.eye(2), b=np.ones(2))]
    with pytest.raises(hqp.InvalidOptionError, match="damping"):
        solve_cascade_compiled(one, damping=float("nan"))
    with pytest.raises(hqp.InvalidOptionError, match="2 entries for 1 levels"):
        solve_cascade_compiled(one, damping=[0.1, 0.1])
    with pytest.raises(hqp.InvalidOptionError, match="phi_dot"):
        solve_cascade_compiled(one, phi_dot=np.ones(3))
    with pytest.raises(ValueError, match="phi_dot"):
        kernel.solve([(np.eye(2), np.ones(2), None, None, None)], 0.0, phi_dot=np.ones(3))
    with pytest.raises(ValueError, match="damping has 2 entries"):
        kernel.solve([(np.eye(2), np.ones(2), None, None, None)], [0.1, 0.2])


def _map_arrays(levels, f):
    return [tuple(None if a is None else f(a) for a in t) for t in _arrays(levels)]


def test_arrays_in_fortran_order_strided_views_and_other_dtypes_give_the_same_x():
    levels = _robot_like(7, 5, tasks=[6], half_spaces=3)
    base = _cascade.Kernel().solve(_arrays(levels), 0.0, False, None)[0]
    fortran = _map_arrays(levels, np.asfortranarray)
    strided = _map_arrays(levels, lambda a: np.repeat(a, 2, axis=-1)[..., ::2])

    def read_only(a):
        a = a.copy()
        a.setflags(write=False)
        return a

    # The same entries through negative strides, or read-only.
    reversed_ = _map_arrays(levels, lambda a: a[::-1].copy()[::-1])
    frozen = _map_arrays(levels, read_only)
    for variant in (fortran, strided, reversed_, frozen):
        np.testing.assert_array_equal(_cascade.Kernel().solve(variant, 0.0, False, None)[0], base)
    as_int = [(np.eye(2, dtype=int), np.array([1, 2]), None, None, None)]
    np.testing.assert_allclose(_cascade.Kernel().solve(as_int, 0.0)[0], [1.0, 2.0])
    single = _map_arrays(levels, lambda a: a.astype(np.float32))
    x32 = _cascade.Kernel().solve(single, 0.0)[0]
    np.testing.assert_allclose(x32, base, atol=1e-5)


def test_solves_from_several_threads_at_once_give_the_same_x():
    levels = _robot_like(35, 4, tasks=[6, 6], half_spaces=5)
    expected = solve_cascade_compiled(levels).x
    results = []

    def worker():
        for _ in range(20):
            results.append(solve_cascade_compiled(levels).x)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 80
    for x in results:
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-12)
