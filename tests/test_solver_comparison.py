"""Backend comparison: every backend on the same problems, with the lecture's claims asserted."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _hierarchies import random_equality_hierarchy

import hqp

SHAPES = [
    pytest.param(7, [3, 2, 2], id="7cols-3-levels-square"),
    pytest.param(7, [3, 3, 3], id="7cols-over-full"),
    pytest.param(10, [6, 4, 4, 3], id="10cols-over-full-4-levels"),
    pytest.param(5, [1, 1, 1], id="5cols-single-rows"),
    pytest.param(12, [2, 3, 4], id="12cols-under-full"),
]


@pytest.mark.parametrize("rank_deficient", [False, True], ids=["full-rank", "rank-deficient"])
@pytest.mark.parametrize(("n", "rows"), SHAPES)
def test_hqp_and_augmented_give_the_same_minimum_norm_solution(n, rows, rank_deficient):
    rng = np.random.default_rng(1000 * n + sum(rows) + rank_deficient)
    for _ in range(10):
        levels = random_equality_hierarchy(rng, n, rows, rank_deficient=rank_deficient)
        x_hqp = hqp.solve(levels, "hqp").x
        x_aug = hqp.solve(levels, "augmented").x
        np.testing.assert_allclose(x_hqp, x_aug, atol=1e-8, rtol=0)


def test_hqp_strict_priority_leaves_the_first_level_exact_when_it_is_feasible():
    rng = np.random.default_rng(3)
    levels = random_equality_hierarchy(rng, 7, [4, 4, 4])
    sol = hqp.solve(levels)
    assert sol.levels[0].residual < 1e-10
    assert sol.levels[0].status == "satisfied"
    # 7 columns, 4 rows used by level 0: level 1 (4 rows) cannot be met exactly.
    assert sol.levels[1].status == "best_effort"
    assert sol.levels[2].method == "none"  # no freedom left after 7 independent rows


def test_extended_equals_hqp_on_the_single_merged_level():
    rng = np.random.default_rng(4)
    for rows in ([3, 2, 2], [3, 3, 3], [2, 5]):
        levels = random_equality_hierarchy(rng, 7, rows, rank_deficient=True)
        merged = hqp.Level(
            A=np.vstack([lv.A for lv in levels]), b=np.concatenate([lv.b for lv in levels])
        )
        x_ext = hqp.solve(levels, "extended").x
        x_merged = hqp.solve([merged], "hqp").x
        np.testing.assert_allclose(x_ext, x_merged, atol=1e-9, rtol=0)


def _orthogonal_tasks(rng, n, rows):
    """Tasks whose row spaces are mutually orthogonal: J_i = R_i Q_i, Q_i disjoint rows of Q."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    levels, start = [], 0
    for m in rows:
        J = rng.standard_normal((m, m)) @ Q[start : start + m]
        levels.append(hqp.Level(A=J, b=rng.standard_normal(m)))
        start += m
    return levels


def test_successive_equals_augmented_when_the_tasks_rows_are_mutually_orthogonal():
    rng = np.random.default_rng(5)
    for _ in range(10):
        levels = _orthogonal_tasks(rng, 8, [3, 2, 2])
        np.testing.assert_allclose(
            hqp.solve(levels, "successive").x, hqp.solve(levels, "augmented").x, atol=1e-10
        )


def test_successive_lets_a_lower_task_disturb_a_higher_one_and_augmented_does_not():
    # The lecture: with the augmented approach "the execution of the i-th task does
    # not disturb the i-1 tasks with higher priority"; the successive product of
    # separate projectors does not have that property for non-orthogonal tasks.
    rng = np.random.default_rng(6)
    n = 7
    J1, J2, J3 = (rng.standard_normal((2, n)) for _ in range(3))
    x1, x2, x3 = (rng.standard_normal(2) for _ in range(3))

    def task2_output(backend, x3_target):
        levels = [hqp.Level(A=J1, b=x1), hqp.Level(A=J2, b=x2), hqp.Level(A=J3, b=x3_target)]
        return J2 @ hqp.solve(levels, backend).x

    succ_shift = np.linalg.norm(task2_output("successive", x3) - task2_output("successive", 0 * x3))
    aug_shift = np.linalg.norm(task2_output("augmented", x3) - task2_output("augmented", 0 * x3))
    assert succ_shift > 1e-2
    assert aug_shift < 1e-10
    # And the first task is met exactly by both (it projects everything else out).
    levels = [hqp.Level(A=J1, b=x1), hqp.Level(A=J2, b=x2), hqp.Level(A=J3, b=x3)]
    for backend in ("successive", "augmented"):
        assert hqp.solve(levels, backend).levels[0].residual < 1e-10


def test_alpha_blend_lets_the_lower_task_leak_into_the_higher_one_in_proportion():
    rng = np.random.default_rng(7)
    n = 5
    J1, J2 = rng.standard_normal((2, n)), rng.standard_normal((2, n))
    levels = [hqp.Level(A=J1, b=np.zeros(2)), hqp.Level(A=J2, b=rng.standard_normal(2))]
    leaks = [hqp.solve(levels, "successive", alpha=a).levels[0].residual for a in (1, 0.5, 0)]
    assert leaks[0] < 1e-12  # α = 1: exact projector, no leak
    # N = I − α J⁺J: the leak J₁ N φ = (1 − α) J₁ φ is linear in (1 − α).
    assert leaks[2] == pytest.approx(2 * leaks[1], rel=1e-9)
    assert leaks[2] > 1e-2


def test_dls_extended_tends_to_extended_as_the_damping_goes_to_zero():
    rng = np.random.default_rng(8)
    levels = random_equality_hierarchy(rng, 7, [3, 3, 3], rank_deficient=True)
    x_ext = hqp.solve(levels, "extended").x
    errors = [
        np.linalg.norm(hqp.solve(levels, "dls_extended", damping=lam).x - x_ext)
        for lam in (1e-1, 1e-2, 1e-3, 1e-4, 1e-6)
    ]
    assert all(a > b for a, b in itertools.pairwise(errors))
    assert errors[-1] < 1e-8
    np.testing.assert_allclose(hqp.solve(levels, "dls_extended", damping=0.0).x, x_ext, atol=1e-12)


def test_dls_bounds_the_joint_velocity_near_a_singularity():
    # Two nearly parallel rows: the exact inverse explodes, the damped one does not.
    A = np.array([[1.0, 0.0, 0.0], [1.0, 1e-6, 0.0]])
    levels = [hqp.Level(A=A, b=np.array([0.0, 1.0]))]
    assert np.linalg.norm(hqp.solve(levels, "extended").x) > 1e5
    assert np.linalg.norm(hqp.solve(levels, "dls_extended", damping=0.1).x) < 10


def test_priority_dls_approaches_strict_priority_as_the_weight_ratio_grows():
    rng = np.random.default_rng(9)
    levels = random_equality_hierarchy(rng, 7, [3, 3, 3])
    x_strict = hqp.solve(levels, "hqp").x
    errors = []
    for ratio in (1.0, 1e2, 1e4, 1e6):
        sol = hqp.solve(levels, "priority_dls", damping=1e-9, priority_weights=(1, ratio, ratio**2))
        errors.append(np.linalg.norm(sol.x - x_strict))
    assert all(a > b for a, b in itertools.pairwise(errors))
    assert errors[0] > 1e-1  # equal weights: no priority at all
    assert errors[-1] < 1e-4


def test_priority_dls_with_equal_weights_is_dls_extended():
    rng = np.random.default_rng(10)
    levels = random_equality_hierarchy(rng, 6, [2, 3, 2])
    a = hqp.solve(levels, "priority_dls", damping=0.3, priority_weights=(1, 1, 1)).x
    b = hqp.solve(levels, "dls_extended", damping=0.3).x
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_priority_dls_matches_the_lectures_closed_form():
    rng = np.random.default_rng(11)
    levels = random_equality_hierarchy(rng, 6, [2, 3])
    J_E = np.vstack([lv.A for lv in levels])
    x_E = np.concatenate([lv.b for lv in levels])
    lam, p = 0.2, (1.0, 25.0)
    P = np.diag([p[0]] * 2 + [p[1]] * 3)
    expected = J_E.T @ np.linalg.solve(J_E @ J_E.T + lam**2 * P, x_E)
    got = hqp.solve(levels, "priority_dls", damping=lam, priority_weights=p).x
    np.testing.assert_allclose(got, expected, atol=1e-12)


@pytest.mark.parametrize("backend", hqp.BACKENDS)
def test_every_backend_reports_the_same_metrics(backend):
    rng = np.random.default_rng(12)
    levels = random_equality_hierarchy(rng, 7, [3, 3])
    sol = hqp.solve(levels, backend)
    assert sol.backend == backend
    assert sol.x.shape == (7,)
    assert len(sol.levels) == 2
    for i, (lv, res) in enumerate(zip(levels, sol.levels, strict=True)):
        assert res.index == i and res.name == lv.name
        assert res.residual == pytest.approx(np.linalg.norm(lv.A @ sol.x - lv.b), abs=1e-15)
        assert res.violation == 0.0
    assert sol.solve_time > 0
    assert (sol.solver is not None) == (backend == "hqp")
