"""Seeded random hierarchies, invalid inputs and the checks of the fuzz suite.

Shared by ``tests/test_fuzz.py`` (a short budget, in CI) and
``tests/stress/fuzz.py`` (the long run, 10,000 cases). Every case is drawn
from ``numpy.random.default_rng(seed)`` alone, so a finding is reproduced
from its seed: ``hierarchy_case(seed)`` or ``bad_input(seed)``.

Valid hierarchies (:func:`hierarchy_case`) cover widths 1–60 in four size
classes, 1–8 levels, equality, inequality and mixed levels, and per level
one matrix style: Gaussian, small integers (exact degeneracy),
rank-deficient, near-singular (singular values down to 1e-12), duplicated
rows, zero rows, nearly parallel rows. On top: conflicting levels (rows of
a level above with other targets), infeasible boxes (disjoint intervals on
one row, a zero row whose interval excludes 0), pinned rows
(``lower == upper``), one-sided and free rows (infinite bounds), levels
without rows, and scales from 1e-8 to 1e8 (a whole level, or row by row).
Each case also draws the options a backend takes (damping, φ̇, α, priority
weights, tolerance).

Invalid inputs (:func:`bad_input`) corrupt a valid case: NaN/inf anywhere,
wrong shapes, wrong dtypes (object arrays, strings, complex, bool, ragged
lists, dicts), ``lower > upper``, unsatisfiable bounds, missing partners,
empty levels, zero columns, levels of different widths, non-``Level``
entries, unknown backends, solvers and kernels, options a backend does not
take, and options of the wrong type or out of range. Each names the error
class it must raise and the words its message must contain.

The checks (:func:`check_valid`, :func:`check_lexicographic`,
:func:`check_invalid`) return :class:`Finding` records instead of
asserting, so the long run can count them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import hqp
from hqp.solve import KERNELS

#: Size classes by number of columns ``n``: name -> (smallest, largest).
SIZE_CLASSES: dict[str, tuple[int, int]] = {
    "n 1-4": (1, 4),
    "n 5-12": (5, 12),
    "n 13-30": (13, 30),
    "n 31-60": (31, 60),
}
MAX_LEVELS = 8
#: Matrix styles a level's rows are drawn in.
STYLES = (
    "gaussian",
    "integer",
    "rank_deficient",
    "near_singular",
    "duplicated",
    "zero_rows",
    "near_parallel",
)
#: Relative tolerance of the level-by-level comparison of two ``"hqp"`` results
#: (times the level's scale, see :func:`level_scale`).
LEXICOGRAPHIC_RTOL = 1e-6
#: The ``"hqp"`` configuration the others are compared with: the numpy
#: reference cascade with DAQP (exact active sets at 1e-12), as in test_kernel.py.
REFERENCE = "hqp/python/daqp"


# ---------------------------------------------------------------------- configurations
@dataclass(frozen=True)
class Config:
    """One way of solving: a backend and, for ``"hqp"``, a kernel and a QP solver.

    Attributes:
        name: Label in reports, e.g. ``"hqp/compiled"``, ``"hqp/python/osqp"``.
        backend: One of :data:`hqp.BACKENDS`.
        kernel: ``"compiled"`` or ``"python"`` for ``"hqp"``, else ``None``.
        solver: The QP solver (for the compiled kernel: its fallback), or ``None``.
    """

    name: str
    backend: str
    kernel: str | None = None
    solver: str | None = None

    @property
    def strict(self) -> bool:
        """Whether the backend promises the lexicographic optimum (``"hqp"``)."""
        return self.backend == "hqp"


def configs(solvers: Sequence[str] | None = None) -> tuple[Config, ...]:
    """Every backend; ``"hqp"`` with both kernels and every installed QP solver.

    The compiled kernel runs once with its default fallback and once per
    solver named as its fallback; the python kernel once per solver.
    """
    solvers = hqp.installed_solvers() if solvers is None else tuple(solvers)
    out = [Config("hqp/compiled", "hqp", "compiled")]
    out += [Config(f"hqp/compiled+{s}", "hqp", "compiled", s) for s in solvers]
    out += [Config(f"hqp/python/{s}", "hqp", "python", s) for s in solvers]
    out += [Config(b, b) for b in hqp.BACKENDS if b != "hqp"]
    return tuple(out)


# ---------------------------------------------------------------------- valid cases
@dataclass(frozen=True)
class Case:
    """A valid hierarchy and the options drawn with it.

    Attributes:
        seed: The seed it was drawn from.
        levels: The hierarchy, levels named ``"L0"``, ``"L1"``, ...
        features: What the generator put in (styles, conflicts, scales, ...).
        damping: ``"hqp"``'s damping: ``None``, one λ or one per level.
        phi_dot: φ̇ for every backend, or ``None``.
        alpha: ``"successive"``'s α, or ``None``.
        priority_weights: ``"priority_dls"``'s weights, or ``None``.
        tolerance: The status tolerance, or ``None`` (the default).
    """

    seed: int
    levels: tuple[hqp.Level, ...]
    features: frozenset[str]
    damping: float | tuple[float, ...] | None = None
    phi_dot: np.ndarray | None = None
    alpha: float | None = None
    priority_weights: tuple[float, ...] | None = None
    tolerance: float | None = None

    @property
    def n(self) -> int:
        """Number of columns."""
        return self.levels[0].n

    @property
    def size_class(self) -> str:
        """The name of the size class of ``n`` (:data:`SIZE_CLASSES`)."""
        return size_class(self.n)

    @property
    def rows(self) -> int:
        """Number of rows, every level counted."""
        return sum(lv.n_eq + lv.n_ineq for lv in self.levels)

    def kwargs(self, config: Config) -> dict[str, Any]:
        """The keyword arguments of :func:`hqp.solve` for ``config``."""
        kw: dict[str, Any] = {}
        if config.kernel is not None:
            kw["kernel"] = config.kernel
        if config.solver is not None:
            kw["solver"] = config.solver
        if self.phi_dot is not None:
            kw["phi_dot"] = self.phi_dot
        if self.tolerance is not None:
            kw["tolerance"] = self.tolerance
        if config.backend == "hqp" and self.damping is not None:
            kw["damping"] = self.damping
        if config.backend in ("dls_extended", "priority_dls") and np.ndim(self.damping) == 0:
            if self.damping is not None:
                kw["damping"] = self.damping
        if config.backend == "successive" and self.alpha is not None:
            kw["alpha"] = self.alpha
        if config.backend == "priority_dls" and self.priority_weights is not None:
            kw["priority_weights"] = self.priority_weights
        return kw


def size_class(n: int) -> str:
    """The name of the size class holding ``n`` columns."""
    for name, (lo, hi) in SIZE_CLASSES.items():
        if lo <= n <= hi:
            return name
    raise ValueError(f"no size class holds n = {n}")


def _matrix(
    rng: np.random.Generator, m: int, n: int, style: str, above: list[np.ndarray]
) -> np.ndarray:
    """``m`` rows of ``n`` columns in ``style`` (see :data:`STYLES`)."""
    if m == 0:
        return np.zeros((0, n))
    if style == "integer":
        return rng.integers(-2, 3, size=(m, n)).astype(float)
    if style == "rank_deficient" and m >= 2:
        r = int(rng.integers(1, max(2, min(m, n))))
        return rng.standard_normal((m, r)) @ rng.standard_normal((r, n))
    if style == "near_singular":
        U, _ = np.linalg.qr(rng.standard_normal((m, m)))
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        s = np.ones(min(m, n))
        small = rng.random(s.size) < 0.5
        s[small] = 10.0 ** rng.uniform(-12, -5, size=int(small.sum()))
        return (U[:, : s.size] * s) @ V[:, : s.size].T
    if style == "duplicated":
        base = rng.standard_normal((max(1, m // 2), n))
        return base[rng.integers(0, base.shape[0], size=m)]
    if style == "zero_rows":
        M = rng.standard_normal((m, n))
        M[rng.random(m) < 0.5] = 0.0
        return M
    if style == "near_parallel":
        row = rng.standard_normal(n) if not above else above[int(rng.integers(len(above)))]
        return row + 10.0 ** rng.uniform(-12, -6) * rng.standard_normal((m, n))
    return rng.standard_normal((m, n))


def _row_exponents(
    rng: np.random.Generator, rows: int, level_exponent: float, features: set[str]
) -> np.ndarray:
    """Each row's power of ten: the level's, plus a row's own now and then, within [-8, 8]."""
    e = np.full(rows, level_exponent)
    if rows and rng.random() < 0.15:
        features.add("row_scales")
        e = e + rng.uniform(-8, 8, size=rows)
    return np.clip(e, -8.0, 8.0)


def hierarchy_case(
    seed: int,
    *,
    size: str | None = None,
    max_levels: int = MAX_LEVELS,
    max_rows: int | None = None,
) -> Case:
    """A valid random hierarchy with its options, from ``seed`` alone.

    Rows are drawn at unit scale (targets and bounds from them), then each
    row is scaled with its targets or bounds by a power of ten in
    [1e-8, 1e8]: the whole hierarchy's, a level's, a row's own (summed and
    clipped), so a scaled row asks for the same thing in other units.

    Args:
        seed: Seed of the generator.
        size: One of :data:`SIZE_CLASSES` (default: drawn, each class equally likely).
        max_levels: Most levels.
        max_rows: Most rows per level and kind (default ``n + 3``, at most 30).
    """
    rng = np.random.default_rng(seed)
    name = size or list(SIZE_CLASSES)[int(rng.integers(len(SIZE_CLASSES)))]
    lo, hi = SIZE_CLASSES[name]
    n = int(rng.integers(lo, hi + 1))
    k = int(rng.integers(1, max_levels + 1))
    cap = max_rows if max_rows is not None else min(n + 3, 30)
    features: set[str] = set()
    integer = rng.random() < 0.2
    if integer:
        features.add("integer")
    x_star = rng.integers(-2, 3, size=n).astype(float) if integer else rng.standard_normal(n)
    case_exponent = 0.0
    if rng.random() < 0.15:
        case_exponent = float(rng.uniform(-8, 8))
        features.add("case_scale")
    above: list[np.ndarray] = []  # every unit-scale row so far: conflicts, near-parallel rows
    levels = []
    for i in range(k):
        kind = rng.choice(["eq", "ineq", "mixed", "empty"], p=[0.45, 0.25, 0.25, 0.05])
        m = int(rng.integers(1, cap + 1)) if kind in ("eq", "mixed") else 0
        p = int(rng.integers(1, cap + 1)) if kind in ("ineq", "mixed") else 0
        kw: dict[str, Any] = {}
        level_exponent = case_exponent
        if rng.random() < 0.15:
            level_exponent += float(rng.uniform(-8, 8))
            features.add("level_scale")
        if kind == "empty":
            features.add("empty_level")
            if rng.random() < 0.5:
                kw.update(A=np.zeros((0, n)), b=np.zeros(0))
            else:
                kw.update(C=np.zeros((0, n)), lower=np.zeros(0))
        if m:
            style = "integer" if integer else str(rng.choice(STYLES))
            features.add(f"eq_{style}")
            A = _matrix(rng, m, n, style, above)
            if above and rng.random() < 0.2:  # conflicting level: rows from above
                features.add("conflict")
                picks = rng.integers(0, len(above), max(1, m // 2))
                A[: picks.size] = np.array(above)[picks]
            b = A @ x_star
            if rng.random() < 0.4:  # targets that need not agree with x_star
                if integer:
                    b = rng.integers(-3, 4, size=m).astype(float)
                else:
                    b = rng.standard_normal(m) * max(1.0, float(np.abs(b).max(initial=0.0)))
            above.extend(A)
            scale = 10.0 ** _row_exponents(rng, m, level_exponent, features)
            kw.update(A=A * scale[:, None], b=b * scale)
        if p:
            style = "integer" if integer else str(rng.choice(STYLES))
            features.add(f"ineq_{style}")
            C = _matrix(rng, p, n, style, above)
            centre = C @ x_star
            if rng.random() < 0.3:  # boxes that need not contain x_star
                centre = centre + rng.standard_normal(p) * (1.0 + np.abs(centre))
            width = np.abs(rng.standard_normal(p)) * (1.0 + np.abs(centre))
            if integer:
                centre, width = np.round(centre), np.round(width)
            pinned = rng.random(p) < 0.1
            width[pinned] = 0.0
            if pinned.any():
                features.add("pinned_rows")
            lower = centre - rng.random(p) * width
            upper = lower + width
            side = rng.choice(["both", "lower", "upper", "free"], size=p, p=[0.5, 0.2, 0.2, 0.1])
            lower[(side == "upper") | (side == "free")] = -np.inf
            upper[(side == "lower") | (side == "free")] = np.inf
            if (side != "both").any():
                features.add("infinite_bounds")
            if p >= 2 and rng.random() < 0.2:  # an infeasible box: disjoint intervals on one row
                features.add("infeasible_box")
                C[1] = C[0] * rng.choice([1.0, -1.0, 2.0])
                value = float(C[0] @ x_star)
                ratio = float(C[1] @ C[0] / (C[0] @ C[0])) if C[0].any() else 1.0
                lower[0], upper[0] = -np.inf, value  # C[0] x <= value, C[0] x >= value + gap
                bound = ratio * (value + 1.0 + abs(value))
                lower[1], upper[1] = (bound, np.inf) if ratio > 0 else (-np.inf, bound)
            if rng.random() < 0.1:  # a zero row whose interval excludes 0
                features.add("infeasible_zero_row")
                C[-1] = 0.0
                lower[-1], upper[-1] = 1.0, np.inf
            above.extend(C)
            scale = 10.0 ** _row_exponents(rng, p, level_exponent, features)
            kw.update(C=C * scale[:, None], lower=lower * scale, upper=upper * scale)
        levels.append(hqp.Level(**kw, name=f"L{i}"))

    damping: float | tuple[float, ...] | None = None
    u = rng.random()
    if u < 0.2:
        damping = float(rng.choice([1e-3, 0.05, 0.1, 1.0]))
    elif u < 0.3:
        damping = tuple(float(v) for v in rng.choice([0.0, 0.01, 0.1, 1.0], size=k))
    phi_dot = rng.standard_normal(n) if rng.random() < 0.2 else None
    alpha = float(rng.uniform(0, 1)) if rng.random() < 0.3 else None
    weights = None
    if rng.random() < 0.3:
        weights = tuple(float(w) for w in np.cumprod(10.0 ** rng.uniform(0, 3, size=k)))
    tolerance = float(10.0 ** rng.uniform(-9, -3)) if rng.random() < 0.1 else None
    return Case(
        seed,
        tuple(levels),
        frozenset(features),
        damping,
        phi_dot,
        alpha,
        weights,
        tolerance,
    )


# ---------------------------------------------------------------------- running
@dataclass
class Outcome:
    """What one configuration returned on one case.

    Attributes:
        config: The configuration.
        solution: The solution, or ``None`` if it raised.
        error: The exception raised, or ``None``.
        wall: Wall time of the call to :func:`hqp.solve`, s.
        cpu: CPU time of the process during the call, s (every thread).
    """

    config: Config
    solution: hqp.Solution | None
    error: BaseException | None
    wall: float
    cpu: float


def run(case: Case, config: Config) -> Outcome:
    """Solve ``case`` with ``config``; exceptions are caught and returned."""
    kwargs = case.kwargs(config)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        solution = hqp.solve(case.levels, config.backend, **kwargs)
        error = None
    except Exception as exc:  # every exception is a finding
        solution, error = None, exc
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return Outcome(config, solution, error, wall, cpu)


@dataclass(frozen=True)
class Finding:
    """One broken promise.

    Attributes:
        category: ``"crash"``, ``"non_finite"``, ``"status"``, ``"lexicographic"``,
            ``"silent_acceptance"``, ``"undocumented_error"``, ``"unclear_message"``
            or ``"slow"``.
        config: The configuration's name (or the invalid input's kind).
        seed: The case's seed.
        detail: What was seen.
    """

    category: str
    config: str
    seed: int
    detail: str


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


def check_valid(case: Case, outcome: Outcome) -> list[Finding]:
    """A valid case solved: no exception, a finite ``x`` of the right shape, honest statuses.

    Statuses: ``"satisfied"`` iff residual and violation are within the
    tolerance, except ``"solver_failure"``; otherwise ``"best_effort"``
    (``"hqp"``) or ``"unsatisfied"`` (projector backends). The reported
    residual and violation are those of the returned ``x``.
    """
    name, seed = outcome.config.name, case.seed
    if outcome.error is not None:
        return [Finding("crash", name, seed, _describe(outcome.error))]
    sol = outcome.solution
    assert sol is not None
    x = sol.x
    if not isinstance(x, np.ndarray) or x.shape != (case.n,):
        return [Finding("crash", name, seed, f"x is {type(x).__name__} {np.shape(x)}")]
    if not np.all(np.isfinite(x)):
        return [Finding("non_finite", name, seed, f"x has {int((~np.isfinite(x)).sum())} entries")]
    findings = []
    tol = sol.tolerance
    unmet = "best_effort" if outcome.config.strict else "unsatisfied"
    if len(sol.levels) != len(case.levels):
        findings.append(Finding("status", name, seed, f"{len(sol.levels)} level results"))
    for lv, res in zip(case.levels, sol.levels, strict=False):
        r, v = lv.residual(x), lv.violation(x)
        if not (math.isfinite(res.residual) and math.isfinite(res.violation)):
            findings.append(Finding("non_finite", name, seed, f"{lv.name}: {res}"))
            continue
        if res.residual != r or res.violation != v:
            findings.append(
                Finding(
                    "status",
                    name,
                    seed,
                    f"{lv.name}: reported residual/violation {res.residual:.3g}/"
                    f"{res.violation:.3g}, at x {r:.3g}/{v:.3g}",
                )
            )
        if res.status == "solver_failure":
            continue
        expected = "satisfied" if r <= tol and v <= tol else unmet
        if res.status != expected:
            findings.append(
                Finding(
                    "status",
                    name,
                    seed,
                    f"{lv.name}: {res.status!r} with residual {r:.3g}, violation {v:.3g}, "
                    f"tolerance {tol:.3g} (expected {expected!r})",
                )
            )
    return findings


def level_scale(level: hqp.Level, *xs: np.ndarray) -> float:
    """The size of the numbers a level's residual is computed from.

    ``1 + ||b|| + ||finite bounds|| + (||A|| + ||C||) max ||x||``: a residual
    difference below ``LEXICOGRAPHIC_RTOL`` times this is round-off.
    """
    x_norm = max((float(np.linalg.norm(x)) for x in xs), default=0.0)
    scale = 1.0
    if level.A is not None:
        scale += float(np.linalg.norm(level.b)) + float(np.linalg.norm(level.A)) * x_norm
    if level.C is not None:
        bounds = np.concatenate([level.lower, level.upper])
        scale += float(np.linalg.norm(bounds[np.isfinite(bounds)]))
        scale += float(np.linalg.norm(level.C)) * x_norm
    return scale


def lexicographic_gap(
    levels: Sequence[hqp.Level], x: np.ndarray, reference: np.ndarray
) -> tuple[int, float] | None:
    """Where ``x`` is lexicographically worse than ``reference``, or ``None`` if it is not.

    Level by level, ``e = sqrt(residual² + violation²)``: the first level
    whose two values differ by more than :data:`LEXICOGRAPHIC_RTOL` times
    :func:`level_scale` decides. Returns ``(level, (e_x − e_ref) / scale)``
    if ``x`` is the worse one there.
    """
    for k, lv in enumerate(levels):
        e_x = math.hypot(lv.residual(x), lv.violation(x))
        e_ref = math.hypot(lv.residual(reference), lv.violation(reference))
        scale = level_scale(lv, x, reference)
        if abs(e_x - e_ref) > LEXICOGRAPHIC_RTOL * scale:
            return (k, (e_x - e_ref) / scale) if e_x > e_ref else None
    return None


def check_lexicographic(case: Case, outcomes: Sequence[Outcome]) -> list[Finding]:
    """Every ``"hqp"`` result is lexicographically no worse than :data:`REFERENCE`'s.

    Only for undamped cases (damping trades a level's residual for a
    shorter step: the lexicographic optimum is then not the target) and for
    results without ``"solver_failure"`` levels (a failed level is skipped
    and reported, not optimised).
    """
    if case.damping is not None and np.any(np.asarray(case.damping) != 0.0):
        return []
    by_name = {o.config.name: o for o in outcomes}
    ref = by_name.get(REFERENCE)
    if ref is None or ref.solution is None or not ref.solution.success:
        return []
    findings = []
    for o in outcomes:
        if not o.config.strict or o.config.name == REFERENCE or o.solution is None:
            continue
        if not np.all(np.isfinite(o.solution.x)) or not o.solution.success:
            continue
        gap = lexicographic_gap(case.levels, o.solution.x, ref.solution.x)
        if gap is not None:
            k, rel = gap
            findings.append(
                Finding(
                    "lexicographic",
                    o.config.name,
                    case.seed,
                    f"level L{k} worse than {REFERENCE} by {rel:.3g} (relative to its scale)",
                )
            )
    return findings


# ---------------------------------------------------------------------- invalid inputs
@dataclass(frozen=True)
class BadInput:
    """An invalid input and what it must raise.

    Attributes:
        kind: What is wrong, e.g. ``"A: NaN"``, ``"damping: string"``.
        seed: The seed it was drawn from.
        call: Builds the levels and calls :func:`hqp.solve`; must raise.
        error: The documented error class it must raise.
        names: Substrings the message must contain (the level, the array, the option).
    """

    kind: str
    seed: int
    call: Callable[[], object] = field(repr=False)
    error: type[Exception]
    names: tuple[str, ...]


def check_invalid(bad: BadInput) -> list[Finding]:
    """The invalid input raises its documented error, with a message naming what is wrong.

    Bad input raises a subclass of :class:`hqp.HQPError` and of
    :class:`ValueError` (an unknown keyword argument stays Python's own
    :class:`TypeError`, which names it).
    """
    try:
        result = bad.call()
    except Exception as exc:  # the class is what is checked
        if bad.error is TypeError:  # Python's own check of keyword names
            documented = isinstance(exc, TypeError)
        else:
            documented = (
                isinstance(exc, bad.error)
                and isinstance(exc, hqp.HQPError)
                and isinstance(exc, ValueError)
            )
        if not documented:
            return [
                Finding(
                    "undocumented_error",
                    bad.kind,
                    bad.seed,
                    f"expected {bad.error.__name__}, got {_describe(exc)}",
                )
            ]
        message = str(exc)
        missing = [w for w in bad.names if w not in message]
        if missing:
            return [
                Finding(
                    "unclear_message",
                    bad.kind,
                    bad.seed,
                    f"message {message[:200]!r} does not name {missing}",
                )
            ]
        return []
    detail = type(result).__name__
    if isinstance(result, hqp.Solution):
        detail = f"a Solution with x = {np.array2string(result.x[:4], precision=3)}"
    return [Finding("silent_acceptance", bad.kind, bad.seed, f"no error; returned {detail}")]


def _arrays(level: hqp.Level) -> dict[str, Any]:
    """The keyword arrays that rebuild ``level``."""
    kw: dict[str, Any] = {}
    if level.A is not None:
        kw.update(A=np.array(level.A), b=np.array(level.b))
    if level.C is not None:
        kw.update(C=np.array(level.C), lower=np.array(level.lower), upper=np.array(level.upper))
    return kw


def _solve_with(
    levels: Sequence[hqp.Level], i: int, kw: dict[str, Any], name: Any, backend: str
) -> Callable[[], object]:
    """A call that builds level ``i`` from ``kw`` and solves the hierarchy with it."""

    def call() -> object:
        bad = hqp.Level(**kw, name=name)
        return hqp.solve([*levels[:i], bad, *levels[i + 1 :]], backend)

    return call


def _corrupt_level(rng: np.random.Generator, case: Case, seed: int) -> BadInput:
    """One level's arrays made invalid: values, shapes, dtypes, bounds, partners."""
    i = int(rng.integers(len(case.levels)))
    level = case.levels[i]
    name = level.name or f"L{i}"
    label = f"level {name!r}"
    kw = _arrays(level)
    backend = str(rng.choice(hqp.BACKENDS))
    present = [a for a in ("A", "b", "C", "lower", "upper") if a in kw and kw[a].size]
    kinds = ["missing_partner", "empty", "zero_columns", "name"]
    if present:
        kinds += ["nan", "inf", "dtype", "dtype", "dtype", "length", "ndim"]
    if "C" in kw and kw["C"].shape[0]:
        kinds += ["lower_gt_upper", "unsatisfiable_bound"]
    if "A" in kw and "C" in kw:
        kinds.append("column_mismatch")
    kind = str(rng.choice(kinds))

    def bad(what: str, *names: str, error: type[Exception] = hqp.InvalidLevelError) -> BadInput:
        return BadInput(
            f"level {what}", seed, _solve_with(case.levels, i, kw, name, backend), error, names
        )

    if kind == "nan" or kind == "inf":
        a = str(rng.choice(present))
        arr = kw[a]
        idx = tuple(int(rng.integers(s)) for s in arr.shape)
        value = np.nan if kind == "nan" else float(rng.choice([np.inf, -np.inf]))
        if a == "lower" and kind == "inf":
            value = np.inf  # -inf is a valid lower bound
        if a == "upper" and kind == "inf":
            value = -np.inf
        arr[idx] = value
        if kind == "inf" and a in ("lower", "upper"):
            return bad(f"{a}: {value}", f"{label}: ")  # lower > upper or an empty interval
        return bad(f"{a}: {kind}", f"{label}: {a} has a")
    if kind == "dtype":
        a = str(rng.choice(present))
        arr = kw[a]
        style = str(
            rng.choice(["object_none", "object_str", "str", "complex", "bool", "ragged", "dict"])
        )
        if style == "object_none":
            obj = arr.astype(object)
            obj.flat[int(rng.integers(obj.size))] = None
            kw[a] = obj
        elif style == "object_str":
            obj = arr.astype(object)
            obj.flat[int(rng.integers(obj.size))] = "1.0"
            kw[a] = obj
        elif style == "str":
            kw[a] = arr.astype(str)
        elif style == "complex":
            kw[a] = arr.astype(complex) + 1j * rng.integers(0, 2)
        elif style == "bool":
            kw[a] = arr != 0
        elif style == "ragged":
            rows = arr.tolist() if arr.ndim == 2 else [arr.tolist()]
            rows[-1] = [*rows[-1], 0.0] if arr.ndim == 2 else rows[-1]
            kw[a] = rows if arr.ndim == 2 and len(rows) > 1 else [[1.0], [1.0, 2.0]]
        else:
            kw[a] = {"values": arr.tolist()}
        return bad(f"{a}: {style}", f"{label}: {a} ")
    if kind == "length":
        a = str(rng.choice([v for v in present if v in ("b", "lower", "upper")] or ["A"]))
        arr = kw[a]
        if a == "A":
            kw[a] = arr[:-1] if rng.random() < 0.5 else np.vstack([arr, arr[:1]])
            return bad("A: rows", f"{label}: b has length")
        kw[a] = arr[:-1] if rng.random() < 0.5 else np.concatenate([arr, arr[:1]])
        return bad(f"{a}: length", f"{label}: {a} has length")
    if kind == "ndim":
        a = str(rng.choice(present))
        arr = kw[a]
        if arr.ndim == 2:
            kw[a] = arr.ravel() if rng.random() < 0.5 else arr[None]
            return bad(f"{a}: ndim", f"{label}: {a} must be 2-D")
        kw[a] = arr[:, None]
        return bad(f"{a}: ndim", f"{label}: {a} must be 1-D")
    if kind == "lower_gt_upper":
        p = kw["C"].shape[0]
        j = int(rng.integers(p))
        lo, up = kw["lower"], kw["upper"]
        base = up[j] if np.isfinite(up[j]) else (lo[j] if np.isfinite(lo[j]) else 0.0)
        lo[j], up[j] = base + 1.0 + abs(base), base
        return bad("lower > upper", f"{label}: lower[{j}]", f"upper[{j}]")
    if kind == "unsatisfiable_bound":
        p = kw["C"].shape[0]
        j = int(rng.integers(p))
        if rng.random() < 0.5:
            kw["lower"][j], kw["upper"][j] = np.inf, np.inf
        else:
            kw["lower"][j], kw["upper"][j] = -np.inf, -np.inf
        return bad("bounds: unsatisfiable", f"{label}: row {j} has bounds")
    if kind == "column_mismatch":
        C = kw["C"]
        kw["C"] = np.hstack([C, np.ones((C.shape[0], 1))])
        return bad("C: columns", f"{label}: C has", "columns but A has")
    if kind == "missing_partner":
        options = [a for a in ("A", "b", "C") if a in kw] or ["lower"]
        a = str(rng.choice(options))
        if a == "C":
            if rng.random() < 0.5:
                kw.pop("lower")
                kw.pop("upper")
                return bad("C: no bounds", label, "C needs lower and/or upper")
            kw.pop("C")
            return bad("bounds: no C", label, "lower/upper given without C")
        if a == "lower":
            kw["lower"] = np.zeros(1)
            return bad("bounds: no C", label, "lower/upper given without C")
        kw.pop(a)
        return bad(f"{a}: partner missing", label, "A and b go together")
    if kind == "empty":
        kw.clear()
        return bad("empty", label, "needs equality rows")
    if kind == "zero_columns":
        m = int(rng.integers(0, 3))
        kw.clear()
        kw.update(A=np.zeros((m, 0)), b=np.zeros(m))
        return bad("zero columns", label, "0 columns")
    # kind == "name"
    wrong = [3, 1.5, b"L", ("L",), ["L"]][int(rng.integers(5))]
    return BadInput(
        f"level name: {type(wrong).__name__}",
        seed,
        _solve_with(case.levels, i, kw, wrong, backend),
        hqp.InvalidLevelError,
        ("level name must be a string",),
    )


def _corrupt_hierarchy(rng: np.random.Generator, case: Case, seed: int) -> BadInput:
    """The hierarchy made invalid: empty, a non-``Level`` entry, widths that differ."""
    levels = list(case.levels)
    backend = str(rng.choice(hqp.BACKENDS))
    kind = str(rng.choice(["empty", "entry", "width", "single", "not_a_sequence"]))
    if kind == "empty":
        return BadInput(
            "hierarchy: empty",
            seed,
            lambda: hqp.solve([], backend),
            hqp.InvalidHierarchyError,
            ("empty",),
        )
    if kind == "entry":
        i = int(rng.integers(len(levels) + 1))
        entry = [None, (np.eye(case.n), np.ones(case.n)), {"A": 1}, np.eye(case.n), "L", 3.0][
            int(rng.integers(6))
        ]
        bad_levels = [*levels[:i], entry, *levels[i:]]
        return BadInput(
            f"hierarchy: {type(entry).__name__} entry",
            seed,
            lambda: hqp.solve(bad_levels, backend),
            hqp.InvalidHierarchyError,
            (f"levels[{i}]", "not a Level"),
        )
    if kind == "width":
        i = int(rng.integers(1, len(levels) + 1))
        n = case.n + int(rng.choice([-1, 1])) if case.n > 1 else 2
        other = hqp.Level(A=np.ones((1, n)), b=np.zeros(1), name="wide")
        bad_levels = [*levels[:i], other, *levels[i:]]
        return BadInput(
            "hierarchy: widths differ",
            seed,
            lambda: hqp.solve(bad_levels, backend),
            hqp.InvalidHierarchyError,
            (f"levels[{i}] ('wide') has {n} columns", f"levels[0] has {case.n}"),
        )
    if kind == "single":
        return BadInput(
            "hierarchy: single Level",
            seed,
            lambda: hqp.solve(levels[0], backend),
            hqp.InvalidHierarchyError,
            ("single Level",),
        )
    value = [None, 3, 2.5][int(rng.integers(3))]
    return BadInput(
        f"hierarchy: {type(value).__name__}",
        seed,
        lambda: hqp.solve(value, backend),
        hqp.InvalidHierarchyError,
        ("sequence of Level",),
    )


def _not_taken(backend: str) -> list[str]:
    taken = {
        "hqp": {"solver", "damping", "kernel"},
        "successive": {"alpha"},
        "dls_extended": {"damping"},
        "priority_dls": {"damping", "priority_weights"},
    }.get(backend, set())
    return sorted({"solver", "damping", "kernel", "alpha", "priority_weights"} - taken)


#: Wrong values per option: (description, value), for every backend taking the option.
_BAD_NUMBERS: tuple[tuple[str, Any], ...] = (
    ("string", "0.1"),
    ("word", "much"),
    ("negative", -0.1),
    ("NaN", float("nan")),
    ("inf", float("inf")),
    ("bool", True),
    ("complex", 0.1 + 0.5j),
    ("dict", {"value": 0.1}),
    ("1-D array", np.array([0.1])),
    ("set", {0.1}),
)


def _corrupt_option(rng: np.random.Generator, case: Case, seed: int) -> BadInput:
    """An option made invalid: unknown names, options not taken, wrong types or ranges."""
    levels = case.levels
    k, n = len(levels), case.n
    solvers = hqp.installed_solvers()
    kind = str(
        rng.choice(
            [
                "backend",
                "solver",
                "kernel",
                "not_taken",
                "keyword",
                "damping",
                "damping_sequence",
                "priority_weights",
                "alpha",
                "phi_dot",
                "tolerance",
            ]
        )
    )

    def bad(what: str, error: type[Exception], names: tuple[str, ...], *args: Any, **kw: Any):
        return BadInput(what, seed, lambda: hqp.solve(levels, *args, **kw), error, names)

    if kind == "backend":
        value = [
            "HQP",
            "hqp ",
            "dls",
            "",
            None,
            3,
            ["hqp"],
            ("hqp",),
            np.array(["hqp"]),
            np.array(["hqp", "augmented"]),
            {"hqp": 1},
        ][int(rng.integers(11))]
        return bad(f"backend: {value!r}", hqp.UnknownBackendError, ("backend",), value)
    if kind == "solver":
        missing = [s for s in ("piqp", "cvxopt", "gurobi", "mosek") if s not in solvers]
        value = [
            "PROXQP",
            "daqp ",
            "",
            3,
            ["daqp"],
            ("daqp",),
            {"daqp"},
            np.array(["daqp", "osqp"]),
            *missing,
        ][int(rng.integers(8 + len(missing)))]
        kernel = str(rng.choice(KERNELS))
        return bad(
            f"solver: {value!r}",
            hqp.UnknownSolverError,
            ("solver",),
            "hqp",
            solver=value,
            kernel=kernel,
        )
    if kind == "kernel":
        value = ["c++", "", "Compiled", 3, None, ["python"], np.array(["auto", "python"])][
            int(rng.integers(7))
        ]
        return bad(f"kernel: {value!r}", hqp.InvalidOptionError, ("kernel",), "hqp", kernel=value)
    if kind == "not_taken":
        backend = str(rng.choice(hqp.BACKENDS))
        option = str(rng.choice(_not_taken(backend)))
        value = {
            "solver": "daqp",
            "damping": 0.1,
            "kernel": "python",
            "alpha": 0.5,
            "priority_weights": (1.0,) * k,
        }[option]
        return bad(
            f"{option} given to {backend}",
            hqp.InvalidOptionError,
            (option, repr(backend)),
            backend,
            **{option: value},
        )
    if kind == "keyword":
        word = str(rng.choice(["dampnig", "solvers", "lambda_", "weights", "phidot", "tol"]))
        return bad(f"unknown keyword {word}", TypeError, (word,), "hqp", **{word: 0.1})
    if kind in ("damping", "alpha", "tolerance"):
        backend = {
            "damping": str(rng.choice(["hqp", "dls_extended", "priority_dls"])),
            "alpha": "successive",
            "tolerance": str(rng.choice(hqp.BACKENDS)),
        }[kind]
        choices = list(_BAD_NUMBERS)
        if kind == "alpha":
            choices = [c for c in choices if c[0] != "inf"] + [("above 1", 1.5)]
        if kind == "tolerance":
            choices += [("zero", 0.0)]
        if kind == "damping" and backend == "hqp":
            choices = [c for c in choices if c[0] != "1-D array" or k != 1]
        what, value = choices[int(rng.integers(len(choices)))]
        return bad(
            f"{kind}: {what} ({backend})",
            hqp.InvalidOptionError,
            (kind,),
            backend,
            **{kind: value},
        )
    if kind == "damping_sequence":
        what, value = [
            ("too long", [0.1] * (k + 1)),
            ("too short", [0.1] * (k - 1)),
            ("negative entry", [0.1] * (k - 1) + [-1.0]),
            ("NaN entry", [float("nan")] * k),
            ("string entries", ["0.1"] * k),
            ("nested", [[0.1]] * k),
            ("string", "0" * k if k > 1 else "01"),
        ][int(rng.integers(7))]
        return bad(
            f"damping: {what} (hqp)",
            hqp.InvalidOptionError,
            ("damping",),
            "hqp",
            damping=value,
        )
    if kind == "priority_weights":
        ok = [float(10**i) for i in range(k)]
        what, value = [
            ("too long", [*ok, 1e9]),
            ("too short", ok[:-1]),
            ("zero entry", [0.0, *ok[1:]]),
            ("negative entry", [-1.0, *ok[1:]]),
            ("NaN entry", [float("nan"), *ok[1:]]),
            ("inf entry", [float("inf"), *ok[1:]]),
            ("string", "1" * k),
            ("string entries", [str(w) for w in ok]),
            ("bool entries", [True] * k),
            ("scalar", 1.0),
            ("nested", [[w] for w in ok]),
        ][int(rng.integers(11))]
        return bad(
            f"priority_weights: {what}",
            hqp.InvalidOptionError,
            ("priority_weights",),
            "priority_dls",
            priority_weights=value,
        )
    # kind == "phi_dot"
    backend = str(rng.choice(hqp.BACKENDS))
    good = np.linspace(-1.0, 1.0, n)
    nan = good.copy()
    nan[int(rng.integers(n))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    what, value = [
        ("too long", np.ones(n + 1)),
        ("too short", np.ones(n - 1) if n > 1 else np.ones(2)),
        ("non-finite", nan),
        ("2-D", good[None]),
        ("strings", good.astype(str)),
        ("complex", good + 1j),
        ("bool", good > 0),
        ("scalar", 0.5),
        ("dict", {"v": 1.0}),
    ][int(rng.integers(9))]
    return bad(
        f"phi_dot: {what} ({backend})",
        hqp.InvalidOptionError,
        ("phi_dot",),
        backend,
        phi_dot=value,
    )


def bad_input(seed: int, *, size: str | None = None) -> BadInput:
    """An invalid input drawn from ``seed``: a corrupted level, hierarchy or option.

    The valid case it corrupts is ``hierarchy_case(seed, size=size)``.
    """
    case = hierarchy_case(seed, size=size)
    rng = np.random.default_rng([seed, 1])
    u = rng.random()
    if u < 0.5:
        return _corrupt_level(rng, case, seed)
    if u < 0.65:
        return _corrupt_hierarchy(rng, case, seed)
    return _corrupt_option(rng, case, seed)
