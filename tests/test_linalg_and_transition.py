"""Pseudo-inverse floors, projectors and the task-priority transition λ(d)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import hqp
import hqp.formulas  # a sub-package: imported by name, not by "import hqp" alone


def test_pinv_satisfies_the_moore_penrose_identities():
    rng = np.random.default_rng(30)
    M = rng.standard_normal((4, 2)) @ rng.standard_normal((2, 6))  # rank 2
    P = hqp.pinv(M)
    np.testing.assert_allclose(M @ P @ M, M, atol=1e-12)
    np.testing.assert_allclose(P @ M @ P, P, atol=1e-12)
    np.testing.assert_allclose((M @ P).T, M @ P, atol=1e-12)
    np.testing.assert_allclose((P @ M).T, P @ M, atol=1e-12)


def test_pinv_does_not_invert_the_round_off_of_a_projected_jacobian():
    # J (I − J⁺J) is exactly 0; computed, it is ~1e-16. A relative cut-off alone
    # would invert that noise into an O(1e16) matrix.
    rng = np.random.default_rng(31)
    J = rng.standard_normal((3, 7))
    JN = J @ hqp.nullspace_projector(J)
    assert 0 < np.abs(JN).max() < 1e-14
    np.testing.assert_array_equal(hqp.pinv(JN), np.zeros((7, 3)))


def test_nullspace_basis_is_orthonormal_and_annihilated():
    rng = np.random.default_rng(32)
    M = rng.standard_normal((3, 8))
    Z = hqp.nullspace_basis(M)
    assert Z.shape == (8, 5)
    np.testing.assert_allclose(Z.T @ Z, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(M @ Z, 0.0, atol=1e-12)


def test_nullspace_projector_is_idempotent_and_alpha_blends_linearly():
    rng = np.random.default_rng(33)
    J = rng.standard_normal((2, 5))
    N = hqp.nullspace_projector(J)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
    half = hqp.nullspace_projector(J, alpha=0.5)
    np.testing.assert_allclose(half, 0.5 * (np.eye(5) + N), atol=1e-12)


def test_damped_pinv_matches_the_closed_form():
    rng = np.random.default_rng(34)
    J = rng.standard_normal((3, 6))
    lam = 0.3
    expected = J.T @ np.linalg.inv(J @ J.T + lam**2 * np.eye(3))
    np.testing.assert_allclose(hqp.damped_pinv(J, lam), expected, atol=1e-12)


@pytest.mark.parametrize(
    ("distance", "n", "expected"),
    [
        (0.05, 1, 1.0),
        (0.1, 1, 1.0),
        (0.2, 1, 0.5),
        (0.2, 2, 0.25),
        (0.4, 3, 1 / 64),
        (-0.01, 2, 1.0),
    ],
)
def test_transition_lambda_follows_the_lectures_piecewise_law(distance, n, expected):
    assert hqp.formulas.transition_lambda(distance, d_m=0.1, n=n) == pytest.approx(
        expected, rel=1e-12
    )


def test_transition_lambda_is_continuous_at_d_m_and_decreases_with_distance():
    d_m = 0.15
    assert hqp.formulas.transition_lambda(d_m - 1e-12, d_m=d_m, n=2) == 1.0
    assert hqp.formulas.transition_lambda(d_m + 1e-12, d_m=d_m, n=2) == pytest.approx(1.0, abs=1e-9)
    ds = np.linspace(d_m, 2.0, 50)
    lams = [hqp.formulas.transition_lambda(d, d_m=d_m, n=2) for d in ds]
    assert all(a > b for a, b in itertools.pairwise(lams))


def test_transition_projector_goes_from_identity_far_away_to_the_null_space_projector_close():
    rng = np.random.default_rng(35)
    J_do = rng.standard_normal((1, 6))
    np.testing.assert_allclose(hqp.formulas.transition_projector(J_do, 0.0), np.eye(6), atol=1e-15)
    np.testing.assert_allclose(
        hqp.formulas.transition_projector(J_do, 1.0), hqp.nullspace_projector(J_do), atol=1e-15
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"d_m": 0.0}, r"d_m \(m\) must be finite and > 0"),
        ({"d_m": 0.1, "n": 0}, "n must be finite and > 0"),
    ],
)
def test_transition_lambda_refuses_bad_parameters(kwargs, message):
    with pytest.raises(hqp.InvalidOptionError, match=message):
        hqp.formulas.transition_lambda(0.2, **kwargs)


def test_transition_projector_refuses_a_weight_outside_0_1():
    with pytest.raises(hqp.InvalidOptionError, match=r"lambda_ must be in \[0, 1\]"):
        hqp.formulas.transition_projector(np.ones((1, 3)), 1.5)
