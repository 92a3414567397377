"""The fuzz suite's short budget: seeded random hierarchies and invalid input, in CI.

The generators and checks are ``tests/_fuzz.py``'s, shared with the long run
``tests/stress/fuzz.py`` (see docs/reliability.md, "Fuzz"). Here: every
backend, both kernels of ``"hqp"`` and every installed QP solver on a few
dozen seeded small hierarchies; the compiled kernel and the projector
backends on more, of every size; hundreds of seeded invalid inputs and
hypothesis-drawn wrong option values; and one regression test per silent
acceptance or crash the fuzzing found.

The seeds are fixed, so a failure names a case that ``hierarchy_case(seed,
size=..., max_levels=...)`` rebuilds exactly.
"""

from __future__ import annotations

import logging
import time
import warnings

import _fuzz
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hqp

warnings.filterwarnings("ignore", category=UserWarning)

CONFIGS = _fuzz.configs()
#: The configurations without the python kernel (fast: the compiled kernel's
#: own QP, the projector backends' closed forms).
FAST = [c for c in CONFIGS if c.kernel != "python"]
#: Small hierarchies every configuration solves: n 1-4, at most 4 levels.
SMALL_SEEDS = range(30)
#: Small and medium hierarchies the fast configurations solve.
MEDIUM_SEEDS = range(60)
INVALID_SEEDS = range(600)
#: Hierarchies of any size (seeds 0-14 of the long run), for the compiled kernel.
LARGE_SEEDS = range(15)


def _small(seed: int) -> _fuzz.Case:
    return _fuzz.hierarchy_case(seed, size="n 1-4", max_levels=4)


def _medium(seed: int) -> _fuzz.Case:
    size = ("n 1-4", "n 5-12")[seed % 2]
    return _fuzz.hierarchy_case(seed, size=size, max_levels=4)


def _findings(cases, config: _fuzz.Config) -> list[_fuzz.Finding]:
    findings = []
    for case in cases:
        findings += _fuzz.check_valid(case, _fuzz.run(case, config))
    return findings


# ---------------------------------------------------------------------- the generators


def test_the_generator_draws_the_same_case_from_the_same_seed():
    a, b = _fuzz.hierarchy_case(12345), _fuzz.hierarchy_case(12345)
    assert a.features == b.features
    assert len(a.levels) == len(b.levels)
    for la, lb in zip(a.levels, b.levels, strict=True):
        for name in ("A", "b", "C", "lower", "upper"):
            va, vb = getattr(la, name), getattr(lb, name)
            assert (va is None) == (vb is None)
            if va is not None:
                np.testing.assert_array_equal(va, vb)


def test_the_seeded_cases_cover_every_size_class_style_and_hard_feature():
    cases = [_fuzz.hierarchy_case(seed) for seed in range(300)]
    sizes = {c.size_class for c in cases}
    features = set().union(*(c.features for c in cases))
    assert sizes == set(_fuzz.SIZE_CLASSES)
    assert {c.n for c in cases} >= {1, 60}
    assert {len(c.levels) for c in cases} == set(range(1, _fuzz.MAX_LEVELS + 1))
    for style in _fuzz.STYLES:
        assert f"eq_{style}" in features and f"ineq_{style}" in features
    for feature in (
        "conflict",
        "infeasible_box",
        "infeasible_zero_row",
        "infinite_bounds",
        "pinned_rows",
        "empty_level",
        "case_scale",
        "level_scale",
        "row_scales",
    ):
        assert feature in features, feature
    scales = [
        float(np.max(np.abs(lv.A)))
        for c in cases
        for lv in c.levels
        if lv.A is not None and lv.n_eq
    ]
    assert min(scales) < 1e-6 and max(scales) > 1e6


def test_every_backend_both_kernels_and_every_installed_solver_are_fuzzed():
    names = {c.name for c in CONFIGS}
    assert {c.backend for c in CONFIGS} == set(hqp.BACKENDS)
    for solver in hqp.installed_solvers():
        assert f"hqp/python/{solver}" in names and f"hqp/compiled+{solver}" in names
    assert "hqp/compiled" in names
    assert len(CONFIGS) == 1 + 2 * len(hqp.installed_solvers()) + len(hqp.BACKENDS) - 1


# ---------------------------------------------------------------------- valid input


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.name)
def test_small_random_hierarchies_give_a_finite_x_and_statuses_that_match_the_residuals(config):
    # No exception, x finite with n entries, each level's reported residual and
    # violation those of x, "satisfied" iff both are within the tolerance.
    assert _findings([_small(seed) for seed in SMALL_SEEDS], config) == []


@pytest.mark.parametrize("config", FAST, ids=lambda c: c.name)
def test_medium_random_hierarchies_give_a_finite_x_and_honest_statuses(config):
    assert _findings([_medium(seed) for seed in MEDIUM_SEEDS], config) == []


def test_the_compiled_kernel_solves_random_hierarchies_13_to_60_wide_with_up_to_8_levels():
    # Seeds 0-14 of the long run. Not drawn at random here: a level whose QP
    # the kernel fails goes to the fallback solvers, and ProxQP there can take
    # minutes (an open finding, docs/reliability.md "Fuzz"; e.g.
    # hierarchy_case(1010, size="n 5-12")), too long for a CI budget.
    cases = [c for c in map(_fuzz.hierarchy_case, LARGE_SEEDS) if c.n >= 13]
    assert len(cases) >= 7 and max(c.n for c in cases) >= 50
    assert max(len(c.levels) for c in cases) >= 7
    for config in FAST:
        if config.kernel == "compiled":
            assert _findings(cases, config) == []


def test_the_compiled_kernel_is_lexicographically_as_good_as_the_reference_cascade():
    # check_lexicographic compares level by level, to 1e-6 of the level's scale.
    exact = [c for c in CONFIGS if c.kernel == "compiled" or c.solver in ("daqp", "quadprog")]
    exact.append(_fuzz.Config(_fuzz.REFERENCE, "hqp", "python", "daqp"))
    compared = 0
    for seed in SMALL_SEEDS:
        case = _small(seed)
        outcomes = [_fuzz.run(case, c) for c in dict.fromkeys(exact)]
        assert _fuzz.check_lexicographic(case, outcomes) == []
        compared += case.damping is None
    assert compared >= 15


def test_on_integer_hierarchies_the_compiled_kernel_returns_the_python_kernels_x():
    # As in test_kernel.py: the minimum-norm lexicographic optimum is unique,
    # so x agrees to 1e-9 (1 + ||x||); DAQP's proximal loop now and then stops
    # ~1e-8 short, then quadprog's reference decides.
    compared = 0
    for seed in range(200):
        case = _small(seed)
        scaled = case.features & {"case_scale", "level_scale", "row_scales"}
        if "integer" not in case.features or scaled or case.damping is not None:
            continue
        compared += 1
        kernel = hqp.solve(case.levels, "hqp", kernel="compiled", phi_dot=case.phi_dot)
        for solver in ("daqp", "quadprog"):
            ref = hqp.solve(
                case.levels, "hqp", kernel="python", solver=solver, phi_dot=case.phi_dot
            )
            gap = float(np.max(np.abs(kernel.x - ref.x))) / (1.0 + np.linalg.norm(ref.x))
            if gap <= 1e-9:
                break
        assert gap <= 1e-9, (seed, gap)
    assert compared >= 10


# ---------------------------------------------------------------------- invalid input


def test_seeded_invalid_inputs_raise_documented_errors_that_name_what_is_wrong():
    # Every kind: NaN/inf, shapes, dtypes, lower > upper, empty levels,
    # unknown backends/solvers/kernels, options not taken, wrong types.
    kinds = set()
    findings = []
    for seed in INVALID_SEEDS:
        bad = _fuzz.bad_input(seed)
        kinds.add(bad.kind.split(":")[0].split(" (")[0])
        findings += _fuzz.check_invalid(bad)
    assert findings == []
    for kind in ("level A", "level b", "level C", "level lower", "level upper", "hierarchy"):
        assert kind in kinds, kind
    for option in ("backend", "solver", "kernel", "damping", "alpha", "tolerance", "phi_dot"):
        assert option in kinds, option
    assert "priority_weights" in kinds


@given(seed=st.integers(0, 2**32 - 1))
def test_any_seeded_invalid_input_raises_a_documented_error(seed):
    assert _fuzz.check_invalid(_fuzz.bad_input(seed)) == []


LEVELS = [hqp.Level(A=np.eye(2), b=[1.0, 2.0], name="task")]
NOT_NUMBERS = st.one_of(
    st.text(max_size=5),
    st.booleans(),
    st.complex_numbers(allow_nan=False, min_magnitude=1e-3).filter(lambda z: z.imag != 0),
    st.none().map(lambda _: {"value": 0.1}),
    st.lists(st.floats(0.1, 1.0), min_size=2, max_size=3).map(set),
)


@settings(max_examples=60)
@given(value=NOT_NUMBERS)
def test_an_option_that_is_not_a_number_is_refused_naming_the_option(value):
    for backend, option in (
        ("hqp", "damping"),
        ("dls_extended", "damping"),
        ("successive", "alpha"),
        ("augmented", "tolerance"),
    ):
        with pytest.raises(hqp.InvalidOptionError, match=option):
            hqp.solve(LEVELS, backend, **{option: value})


@given(
    kind=st.sampled_from(["U", "S", "b", "c"]),
    name=st.sampled_from(["A", "b"]),
)
def test_a_level_array_that_is_not_numeric_is_refused_naming_the_array(kind, name):
    arrays = {"A": np.eye(2), "b": np.array([1.0, 2.0])}
    arrays[name] = {
        "U": arrays[name].astype(str),
        "S": arrays[name].astype(bytes),
        "b": arrays[name] != 0,
        "c": arrays[name] + 1j,
    }[kind]
    with pytest.raises(hqp.InvalidLevelError, match=f"{name} is not a numeric array"):
        hqp.Level(**arrays, name="task")


# ---------------------------------------------------------------------- regressions
# Each failed on the code before the fix (see docs/reliability.md, "Fuzz").


def test_a_string_array_is_refused_not_read_as_numbers():
    with pytest.raises(hqp.InvalidLevelError, match="level 'task': A is not a numeric array"):
        hqp.Level(A=np.array([["1", "0"], ["0", "1"]]), b=[1.0, 2.0], name="task")


def test_a_boolean_array_is_refused_not_read_as_zeros_and_ones():
    with pytest.raises(hqp.InvalidLevelError, match="C is not a numeric array: it holds booleans"):
        hqp.Level(C=np.eye(2) > 0, lower=[0.0, 0.0], name="task")


def test_a_complex_array_is_refused_not_stripped_of_its_imaginary_part():
    with pytest.raises(hqp.InvalidLevelError, match="b is not a numeric array: it holds complex"):
        hqp.Level(A=np.eye(2), b=np.array([1.0 + 2.0j, 2.0]), name="task")


def test_a_string_inside_an_object_array_is_refused_naming_its_index():
    A = np.eye(2).astype(object)
    A[1, 0] = "1.0"
    with pytest.raises(hqp.InvalidLevelError, match=r"A is not a numeric array: str .*\(1, 0\)"):
        hqp.Level(A=A, b=[1.0, 2.0], name="task")


def test_a_string_damping_is_refused_not_read_as_a_number():
    with pytest.raises(hqp.InvalidOptionError, match=r"damping must be a number, got '0\.1'"):
        hqp.solve(LEVELS, "hqp", damping="0.1")


def test_a_string_of_digits_is_refused_as_per_level_damping():
    levels = [*LEVELS, hqp.Level(A=[[1.0, 1.0]], b=[0.0], name="sum")]
    with pytest.raises(hqp.InvalidOptionError, match="damping must be a number, got '00'"):
        hqp.solve(levels, "hqp", damping="00")


def test_a_boolean_tolerance_is_refused_not_read_as_1():
    with pytest.raises(hqp.InvalidOptionError, match="tolerance must be a number, got True"):
        hqp.solve(LEVELS, "augmented", tolerance=True)


def test_a_boolean_alpha_is_refused_not_read_as_1():
    with pytest.raises(hqp.InvalidOptionError, match="alpha must be a number, got True"):
        hqp.solve(LEVELS, "successive", alpha=True)


def test_priority_weights_given_as_a_string_are_refused_not_read_digit_by_digit():
    with pytest.raises(hqp.InvalidOptionError, match="priority_weights must be a sequence"):
        hqp.solve(LEVELS, "priority_dls", priority_weights="1")


def test_string_and_boolean_priority_weights_are_refused_naming_the_entry():
    levels = [*LEVELS, hqp.Level(A=[[1.0, 1.0]], b=[0.0], name="sum")]
    with pytest.raises(hqp.InvalidOptionError, match=r"priority_weights\[0\] must be a number"):
        hqp.solve(levels, "priority_dls", priority_weights=["1", "10"])
    with pytest.raises(hqp.InvalidOptionError, match=r"priority_weights\[1\] must be a number"):
        hqp.solve(levels, "priority_dls", priority_weights=[1.0, True])


def test_a_scalar_phi_dot_is_refused_not_broadcast_to_every_joint():
    with pytest.raises(hqp.InvalidOptionError, match="phi_dot must be 1-D"):
        hqp.solve(LEVELS, "extended", phi_dot=0.5)


def test_a_backend_name_in_an_array_is_refused_as_an_unknown_backend():
    for value in (np.array(["hqp"]), np.array(["hqp", "augmented"])):
        with pytest.raises(hqp.UnknownBackendError, match="unknown backend"):
            hqp.solve(LEVELS, value)


def test_a_kernel_name_in_an_array_is_refused_as_an_unknown_kernel():
    with pytest.raises(hqp.InvalidOptionError, match="unknown kernel"):
        hqp.solve(LEVELS, "hqp", kernel=np.array(["auto", "python"]))


def test_a_solver_name_in_a_list_is_refused_as_an_unknown_solver_not_a_type_error():
    with pytest.raises(hqp.UnknownSolverError, match=r"QP solver \['daqp'\] is not available"):
        hqp.solve(LEVELS, "hqp", solver=["daqp"], kernel="python")


@pytest.mark.parametrize("seed", [15, 25])
def test_a_level_with_rows_scaled_by_1e8_is_solved_at_once_not_ground_by_the_fallbacks(seed):
    # Seed 15: a 51-column first level with rows scaled by 3.5e8 (its QP's Hessian
    # 1.6e17). Against absolute tolerances DAQP and quadprog gave up at once and
    # ProxQP ran for more than 10 minutes per call; the QP is now equilibrated
    # (objective and rows to unit scale) before a solver sees it.
    case = _fuzz.hierarchy_case(seed)
    config = _fuzz.Config("hqp/python/daqp", "hqp", "python", "daqp")
    outcome = _fuzz.run(case, config)
    assert outcome.error is None and outcome.wall < 5.0
    assert np.isfinite(outcome.solution.x).all()
    assert not [r for r in outcome.solution.levels if r.status == "solver_failure"]
    assert _fuzz.check_valid(case, outcome) == []
    compiled = _fuzz.run(case, _fuzz.Config("hqp/compiled", "hqp", "compiled"))
    assert _fuzz.check_lexicographic(case, [outcome, compiled]) == []


# The fuzz findings of the scaling issue: each failed on the code before its fix.

#: The issue's level: a row of scale 1e8 beside one of scale 1 and an inequality.
SCALED_LEVEL = dict(A=np.diag([1e8, 1.0]), b=[1e8, 1.0], C=[[1.0, 1.0]], upper=0.5)


@pytest.mark.parametrize("solver", hqp.installed_solvers())
@pytest.mark.parametrize("kernel", ["compiled", "python"])
def test_a_level_scaled_by_1e8_beside_a_unit_row_is_solved_by_every_solver(kernel, solver):
    # Before: 7 s of CPU (16 s at 3e8), status solver_failure and x = [0, 0] on
    # every solver. The level's inequality is a task row like the others (its
    # slack is minimised), so x1 = 1 and the rest is traded at the 1e-16 of the
    # level's scale that the 1e16 Hessian leaves.
    start = time.process_time()
    sol = hqp.solve([hqp.Level(**SCALED_LEVEL)], kernel=kernel, solver=solver)
    assert time.process_time() - start < 1.0
    assert sol.levels[0].status == "best_effort"
    assert abs(sol.x[0] - 1.0) < 1e-7
    assert np.isfinite(sol.x).all() and abs(sol.x[1]) < 1.0


@pytest.mark.parametrize("seed", [179, 246, 493])
def test_proxqp_named_for_the_reference_cascade_stops_at_its_iteration_cap(seed):
    # Seeds that ran past 120 s a case (one ProxQP call 1.7-1.9 s, 8 a case):
    # ProxQP's default caps (10,000 outer iterations of up to 1,500 inner) are
    # now 50 and 50, and a level it cannot solve goes to the exact fallbacks.
    case = _fuzz.hierarchy_case(seed)
    outcome = _fuzz.run(case, _fuzz.Config("hqp/python/proxqp", "hqp", "python", "proxqp"))
    assert outcome.error is None and outcome.cpu < 2.0
    assert _fuzz.check_valid(case, outcome) == []


@pytest.mark.parametrize(("solver", "seed"), [("osqp", 341), ("clarabel", 79)])
def test_a_first_order_solver_that_fails_a_level_hands_it_over_once_not_sixty_times(solver, seed):
    # Before: a failed call started a proximal loop of up to 60 calls of the
    # same solver, each to its iteration cap (over 120 s a case).
    case = _fuzz.hierarchy_case(seed)
    outcome = _fuzz.run(case, _fuzz.Config(f"hqp/python/{solver}", "hqp", "python", solver))
    assert outcome.error is None and outcome.cpu < 2.0
    assert _fuzz.check_valid(case, outcome) == []


@pytest.mark.parametrize(
    ("backend", "options", "option"),
    [
        ("hqp", {"tolerance": None}, "tolerance"),
        ("hqp", {"tolerance": "1e-6"}, "tolerance"),
        ("successive", {"alpha": "half"}, "alpha"),
        ("successive", {"alpha": [0.5]}, "alpha"),
        ("hqp", {"damping": 10**400}, "damping"),
    ],
)
def test_an_option_of_the_wrong_type_is_refused_with_the_librarys_error(backend, options, option):
    with pytest.raises(hqp.InvalidOptionError, match=option) as info:
        hqp.solve([hqp.Level(A=np.eye(3), b=np.ones(3))], backend, **options)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("name", ["A", "b"])
def test_an_integer_beyond_the_float_range_is_refused_not_an_overflow_error(name):
    arrays = {"A": [[1.0]], "b": [0.0]}
    arrays[name] = [[10**400]] if name == "A" else [10**400]
    match = f"{name} is not a numeric array: .*float range"
    with pytest.raises(hqp.InvalidLevelError, match=match):
        hqp.Level(**arrays)


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "proxqp"])
def test_solver_warnings_go_to_the_hqp_logger_not_the_console(solver, caplog):
    # Before: qpsolvers' and osqp's deprecation warnings, OSQP's "dual
    # infeasible" and Clarabel's "AlmostSolved" reached the user's console.
    if solver not in hqp.installed_solvers():
        pytest.fail(f"{solver} is a dependency of hqp[dev] and must be installed")
    level = hqp.Level(**SCALED_LEVEL)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with caplog.at_level(logging.DEBUG, logger="hqp"):
            sol = hqp.solve([level, level], kernel="python", solver=solver)
    assert np.isfinite(sol.x).all()
    if solver == "osqp":
        assert any("QP solver 'osqp'" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("seed", [4, 21])
def test_a_degenerate_level_is_solved_when_the_duality_gap_is_small_against_its_terms(seed):
    # Seeds 4 and 21: DAQP's and quadprog's answers had residuals of 1e-12 to 1e-16
    # and gaps of 1.2e-7 to 2.4e-7 against terms of order 1-10; an absolute 1e-7
    # refused them and the level failed with every solver (solver_failure).
    case = _fuzz.hierarchy_case(seed)
    outcome = _fuzz.run(case, _fuzz.Config("hqp/python/daqp", "hqp", "python", "daqp"))
    assert outcome.error is None
    assert [r.index for r in outcome.solution.levels if r.status == "solver_failure"] == []
    assert _fuzz.check_valid(case, outcome) == []


def test_the_kkt_check_refuses_a_point_that_is_not_the_optimum_whatever_its_scale():
    import qpsolvers

    from hqp.qp import KKT_TOL, is_optimal

    # min ½||x||² − (1e3, 0)ᵀx  s.t.  x₀ ≤ 1: optimum (1, 0), multiplier 999.
    for scale in (1.0, 1e6):
        problem = qpsolvers.Problem(
            np.eye(2), scale * np.array([-1e3, 0.0]), np.array([[1.0, 0.0]]), np.array([1.0])
        )
        exact = qpsolvers.Solution(problem)
        exact.found, exact.x, exact.z = True, np.array([1.0, 0.0]), np.array([scale * 1e3 - 1])
        assert is_optimal(exact, KKT_TOL)
        # Off by 1e-5 where the terms are of order 1, or a multiplier 1e-4 off.
        z_off = (scale * 1e3 - 1) * (1 - 1e-4)
        for x, z in (([1.0, 1e-5], [scale * 1e3 - 1]), ([1.0, 0.0], [z_off])):
            wrong = qpsolvers.Solution(problem)
            wrong.found, wrong.x, wrong.z = True, np.array(x), np.array(z)
            assert not is_optimal(wrong, KKT_TOL), (scale, x, z)
