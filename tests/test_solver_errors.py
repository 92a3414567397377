"""Bad input gets a clear error that says what and where, and nothing is solved."""

from __future__ import annotations

import numpy as np
import pytest

import hqp

GOOD = hqp.Level(A=np.eye(3), b=np.ones(3), name="ee")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"A": [[1.0, np.nan]], "b": [0.0]},
            r"level 'bad': A has a non-finite entry nan at index \(0, 1\)",
        ),
        (
            {"A": [[1.0, 2.0]], "b": [np.inf]},
            r"level 'bad': b has a non-finite entry inf at index 0",
        ),
        ({"C": [[np.inf, 0.0]], "upper": [1.0]}, r"level 'bad': C has a non-finite entry"),
        ({"C": [[1.0, 0.0]], "lower": [np.nan]}, r"level 'bad': lower has a NaN entry"),
        ({"A": [[1.0, 2.0]], "b": [0.0, 1.0]}, r"level 'bad': b has length 2, expected 1"),
        ({"A": [1.0, 2.0], "b": [0.0]}, r"level 'bad': A must be 2-D"),
        (
            {"A": [[1.0, 2.0]], "b": [0.0], "C": [[1.0, 2.0, 3.0]], "upper": 1.0},
            r"level 'bad': C has 3 columns but A has 2",
        ),
        (
            {"C": [[1.0], [1.0]], "lower": [0.0, 2.0], "upper": [1.0, 1.0]},
            r"level 'bad': lower\[1\] = 2.0 > upper\[1\] = 1.0",
        ),
        ({"C": [[1.0]], "lower": [np.inf]}, r"row 0 has bounds \[inf, inf\]"),
        ({"C": [[1.0]], "upper": [1.0, 2.0]}, r"level 'bad': upper has length 2, expected 1"),
        ({"A": [[1.0]]}, r"level 'bad': A and b go together, b is missing"),
        ({"C": [[1.0]]}, r"level 'bad': C needs lower and/or upper"),
        ({"lower": [1.0]}, r"level 'bad': lower/upper given without C"),
        ({}, r"level 'bad': needs equality rows"),
        ({"A": [["a"]], "b": [0.0]}, r"level 'bad': A is not a numeric array"),
    ],
)
def test_a_malformed_level_is_refused_with_a_message_naming_the_array(kwargs, message):
    with pytest.raises(hqp.InvalidLevelError, match=message):
        hqp.Level(**kwargs, name="bad")


def test_level_errors_are_value_errors():
    with pytest.raises(ValueError):
        hqp.Level(A=[[np.nan]], b=[0.0])


def test_levels_of_different_widths_are_refused_naming_the_level():
    other = hqp.Level(A=np.eye(2), b=np.zeros(2), name="posture")
    with pytest.raises(
        hqp.InvalidHierarchyError,
        match=r"levels\[1\] \('posture'\) has 2 columns but levels\[0\] has 3",
    ):
        hqp.solve([GOOD, other])


def test_an_empty_hierarchy_is_refused():
    with pytest.raises(hqp.InvalidHierarchyError, match="empty"):
        hqp.solve([])


def test_a_non_level_entry_is_refused_naming_its_index():
    with pytest.raises(hqp.InvalidHierarchyError, match=r"levels\[1\] is a tuple, not a Level"):
        hqp.solve([GOOD, (np.eye(3), np.ones(3))])


def test_a_single_level_instead_of_a_list_is_refused():
    with pytest.raises(hqp.InvalidHierarchyError, match="single Level"):
        hqp.solve(GOOD)


def test_an_unknown_backend_is_refused_listing_the_backends():
    with pytest.raises(hqp.UnknownBackendError) as err:
        hqp.solve([GOOD], backend="pseudo")
    for name in hqp.BACKENDS:
        assert repr(name) in str(err.value)


def test_an_unknown_solver_is_refused_listing_the_installed_solvers():
    with pytest.raises(hqp.UnknownSolverError) as err:
        hqp.solve([GOOD], solver="gurobi-but-misspelt")
    for name in hqp.installed_solvers():
        assert repr(name) in str(err.value)


def test_a_supported_but_uninstalled_solver_is_refused_as_not_installed():
    missing = next(s for s in ("piqp", "cvxopt", "clarabel") if s not in hqp.installed_solvers())
    with pytest.raises(hqp.UnknownSolverError, match="supported but not installed"):
        hqp.solve([GOOD], solver=missing)


@pytest.mark.parametrize(
    ("backend", "kwargs", "message"),
    [
        (
            "hqp",
            {"alpha": 0.5},
            r"backend 'hqp' does not take \['alpha'\]; "
            r"it takes \['damping', 'kernel', 'solver', 'warm_start'\]",
        ),
        ("augmented", {"solver": "proxqp"}, r"backend 'augmented' does not take \['solver'\]"),
        ("successive", {"alpha": 1.5}, r"alpha must be in \[0, 1\], got 1.5"),
        ("hqp", {"damping": -0.1}, r"damping must be finite and ≥ 0, got -0.1"),
        ("dls_extended", {"damping": -1.0}, r"damping must be finite and ≥ 0, got -1.0"),
        ("dls_extended", {"damping": float("nan")}, r"damping must be finite and ≥ 0"),
        (
            "priority_dls",
            {"priority_weights": (1, 2)},
            r"priority_weights has 2 entries for 1 levels",
        ),
        (
            "priority_dls",
            {"priority_weights": (0,)},
            r"priority_weights\[0\] = 0.0 must be positive",
        ),
        (
            "priority_dls",
            {"priority_weights": "ab"},
            r"priority_weights has 2 entries|must be a sequence",
        ),
        ("hqp", {"tolerance": 0.0}, r"tolerance must be finite and > 0"),
    ],
)
def test_a_bad_option_is_refused_with_what_the_backend_takes(backend, kwargs, message):
    with pytest.raises(hqp.InvalidOptionError, match=message):
        hqp.solve([GOOD], backend, **kwargs)


def test_a_level_never_aliases_the_callers_arrays():
    A, b = np.eye(2), np.ones(2)
    level = hqp.Level(A=A, b=b)
    A[0, 0] = 100.0
    b[:] = -5.0
    assert level.A[0, 0] == 1.0 and np.all(level.b == 1.0)
    with pytest.raises(ValueError):
        level.A[0, 0] = 3.0  # read-only


def test_solving_does_not_modify_the_levels():
    level = hqp.Level(A=np.eye(3), b=np.ones(3), C=np.eye(3), lower=-0.5, upper=0.5)
    before = [
        level.A.copy(),
        level.b.copy(),
        level.C.copy(),
        level.lower.copy(),
        level.upper.copy(),
    ]
    for backend in hqp.BACKENDS:
        hqp.solve([level], backend)
    after = [level.A, level.b, level.C, level.lower, level.upper]
    for x, y in zip(before, after, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_result_is_looked_up_by_level_name_and_an_unknown_name_lists_the_names():
    sol = hqp.solve([GOOD])
    assert sol.level("ee").index == 0
    with pytest.raises(KeyError, match=r"no level named 'posture'; levels are named \['ee'\]"):
        sol.level("posture")


def test_scalar_bounds_broadcast_to_every_row():
    level = hqp.Level(C=np.eye(3), lower=-1.0, upper=2.0)
    np.testing.assert_array_equal(level.lower, [-1.0, -1.0, -1.0])
    np.testing.assert_array_equal(level.upper, [2.0, 2.0, 2.0])


def test_a_level_with_zero_rows_is_accepted_and_is_trivially_satisfied():
    # A task with no active rows this tick (e.g. no obstacle close) keeps its place.
    empty = hqp.Level(C=np.zeros((0, 3)), lower=np.zeros(0), name="obstacles")
    sol = hqp.solve([empty, GOOD])
    assert sol.level("obstacles").status == "satisfied"
    np.testing.assert_allclose(sol.x, 1.0)


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ((np.array([[1.0, np.nan, 0.0]]), np.zeros(1), None, None, None), "A has a non-finite"),
        ((np.eye(3), np.array([0.0, np.inf, 0.0]), None, None, None), "b has a non-finite"),
        ((None, None, np.array([[np.inf, 0.0, 0.0]]), np.zeros(1), np.ones(1)), "C has a non"),
        ((None, None, np.eye(3)[:1], np.array([np.nan]), np.ones(1)), "lower has a NaN"),
    ],
)
@pytest.mark.parametrize(
    "how",
    [
        {"backend": "hqp", "kernel": "compiled"},
        {"backend": "hqp", "kernel": "python"},
        {"backend": "extended"},
        {"backend": "priority_dls"},
    ],
)
def test_a_level_whose_finite_check_was_deferred_gets_the_same_error_from_every_solve(
    arrays, message, how
):
    # A controller's tick builds its levels with check=False: hqp.solve checks
    # them (the compiled kernel as it reads them), with the error from_rows gives.
    with pytest.raises(hqp.InvalidLevelError, match=f"level 'hand': {message}"):
        hqp.Level.from_rows(*arrays, name="hand")
    deferred = hqp.Level.from_rows(*arrays, name="hand", check=False)
    with pytest.raises(hqp.InvalidLevelError, match=f"level 'hand': {message}"):
        hqp.solve([GOOD, deferred], **how)
    # A finite deferred level solves as a checked one does, to the last bit.
    finite = [np.nan_to_num(a, nan=0.5, posinf=2.0) if a is not None else None for a in arrays]
    a = hqp.solve([GOOD, hqp.Level.from_rows(*finite, name="hand")], **how)
    b = hqp.solve([GOOD, hqp.Level.from_rows(*finite, name="hand", check=False)], **how)
    np.testing.assert_array_equal(a.x, b.x)
