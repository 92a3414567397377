"""Backend ``"hqp"``: the strict hierarchical QP cascade.

Level ``k`` is solved as one QP over the freedom the levels above leave::

    min_{x, v}  ||A_k x − b_k||² + ||v||²
    s.t.        lower_k ≤ C_k x + v ≤ upper_k          (v: this level's violation)
                A_j x = A_j x*_j                       for every j < k
                C_j x at the slack reached above       for every j < k

(Kanoun, Lamiraux & Wieber 2011). Holding the optimum of every level above
fixed means a lower level can never degrade a higher one.

The equality part of the constraints above is carried as a particular
solution ``x_p`` and an orthonormal null-space basis ``Z``: the level's
variable is ``z`` in ``x = x_p + Z z``, which removes the (often linearly
dependent) equalities from the QP altogether. Inequality rows of a level that
stay violated at its optimum have a unique value at every optimum (the
optimal slack of a strictly convex objective is unique), so they join the
equalities; the satisfied ones remain inequalities for every level below,
their bounds widened by the solver's last few ulps so that ``z = 0`` is
always feasible for the next level.

Each level first tries the closed form, a pseudo-inverse of ``A_k Z`` (the
minimum-norm least-squares step); when that step keeps every inequality it
is the QP's optimum and no QP is solved.
A last QP (or projection) picks the minimum-norm ``x`` among all the
lexicographic optima; it moves only inside the set they define.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from hqp.level import Level, row_violation
from hqp.linalg import ATOL, damped_solve_and_nullspace, nullspace_basis
from hqp.qp import solve_qp

#: Inequality rows violated by more than this at a level's optimum are held as
#: equalities below (conditioning only: the widened inequality is equivalent).
VIOLATED_ROW_TOL = 1e-6
#: Violation accepted when taking the least-squares step as the level's optimum.
FEASIBILITY_TOL = 1e-12
#: Held unit rows whose dot product exceeds ``1 − PARALLEL_TOL`` are merged.
PARALLEL_TOL = 1e-12
#: Inequality rows with ``upper − lower`` at most this are held as equalities.
PINNED_WIDTH = 1e-9
#: A level with inequality rows whose exact step is longer than this (in x's
#: units: rad/s for a joint velocity, beyond any real robot's speed limits) is
#: checked for a singularity: it takes the damped step when the exact one is
#: :data:`STEP_RATIO` times longer.
STEP_TRUST = 10.0
#: ... and so does a level whose binding rows are nearly spanned by the levels
#: above (an algorithmic singularity), whatever the length of its exact step.
STEP_RATIO = 4.0
#: A limit row keeping less than this fraction of its norm in the freedom the
#: levels above leave (``||C_i Z|| < SPANNED_RATIO ||C_i||``) is nearly spanned
#: by them: meeting it exactly takes ~1/SPANNED_RATIO of the speed it would
#: alone, against the higher levels' wishes.
SPANNED_RATIO = 0.1
#: An inequality row of smaller norm changes its value by less than
#: :data:`VIOLATED_ROW_TOL` over any step up to :data:`STEP_TRUST`: the level
#: takes it for a row of zeros (a collision pair whose distance the joints do
#: not move, 6e-10 m/rad on a Panda's first link). Left in, a QP solver's
#: tolerance alone would decide where x ends along it, and holding it would
#: pin that arbitrary value for every level below.
NEGLIGIBLE_ROW_NORM = VIOLATED_ROW_TOL / STEP_TRUST
#: ρ of the error-dependent damping (in the rows' rate units, m/s or rad/s):
#: a level asking for ``||r||`` gets ``λ_k = λ ||r|| / sqrt(||r||² + ρ²)``.
DAMPING_SCALE = 0.05


def level_damping(damping: float, level: Level, rhs: np.ndarray) -> float:
    """The damping ``λ_k`` of an equality level's step (see :func:`solve_cascade`).

    ``λ ||r|| / sqrt(||r||² + ρ²)``, with ``r`` what the level still asks for
    in the freedom left (``ρ`` = :data:`DAMPING_SCALE`): the lecture's damped
    least squares where a level asks for much (far from its target, or
    infeasible), vanishing as the level converges, so a feasible level
    converges exactly instead of stalling at a damped residual
    (Levenberg–Marquardt with error-dependent damping, Sugihara 2011). Levels
    with inequality rows are damped otherwise (:func:`solve_cascade`).
    """
    if damping == 0.0 or level.C is not None or rhs.size == 0:
        return 0.0
    r = float(np.sqrt(rhs @ rhs))
    return damping * r / float(np.sqrt(r * r + DAMPING_SCALE * DAMPING_SCALE))


def _damped_start(
    level: Level, x: np.ndarray, Z: np.ndarray, damping: float, rhs: np.ndarray, lam: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Where a damped equality level's step starts: ``(x₀, b − A x₀, λ_k)``.

    The lecture's damped least squares damps the joint velocity itself,
    ``min ||J q̇ − ẋ||² + λ²||q̇||²``. In the freedom, ``q̇ = x + Z z = x₀ + Z z'``
    with ``x₀ = x − Z Zᵀ x`` and ``z' = z + Zᵀ x``, so ``||q̇||² = ||x₀||² + ||z'||²``
    (``Z`` orthonormal): the damped step ``z'`` starts from ``x₀``, the part of ``x``
    the levels above fix, and the
    level's λ is read from what it asks from there. After equality levels
    ``x`` is orthogonal to ``Z`` and ``x₀ = x``; an inequality level above can
    leave a free component in ``x`` (a box of acceleration rows that excludes
    0 moves every joint), which damping the step from ``x`` would keep and
    trade against the level's own rows (a quadruped's feet slipping 11 mm).
    The inequalities held from above still bind the result (the QP path).
    Called for damped levels only, which have no inequality rows
    (:func:`level_damping` gives those 0).
    """
    x0 = x - Z @ (Z.T @ x)
    rhs0 = level.b - level.A @ x0
    lam0 = level_damping(damping, level, rhs0)
    if lam0 == 0.0:
        return x, rhs, lam
    return x0, rhs0, lam0


def _without_negligible_rows(level: Level) -> Level:
    """``level`` without its inequality rows of norm ≤ :data:`NEGLIGIBLE_ROW_NORM`.

    The level is the same object when it has none. A level that loses all
    its inequality rows keeps an empty ``C`` (0, n): it stays a limit level
    (:func:`level_damping`). Its results are still measured on every row.
    """
    C = level.C
    if C is None:
        return level
    keep = np.einsum("ij,ij->i", C, C) > NEGLIGIBLE_ROW_NORM * NEGLIGIBLE_ROW_NORM
    if keep.all():
        return level
    return Level.from_rows(
        level.A, level.b, C[keep], level.lower[keep], level.upper[keep], name=level.name
    )


def _hopeless_rows_relaxed(level: Level, x: np.ndarray, Z: np.ndarray) -> Level:
    """``level`` with each weak row it cannot meet within a trusted step held where it is.

    A row violated at ``x`` (the point the levels above reached) by more than
    :data:`STEP_TRUST` times its norm in the freedom left, ``viol_i > STEP_TRUST
    ||C_i Z||``, needs a step longer than any trusted one to be met. When it is
    not nearly spanned by the levels above (those rows take the damped step of
    :func:`_trusted_step`), the row itself is weak: a collision pair whose
    distance the free joints barely move (a Panda's first link under a ball,
    1e-7 to 1e-6 m/rad). The exact step would run those joints into their
    limits for micrometres per second, and where it ends along them the QP
    solver's tolerance decides (the kernels differed by 2 rad/s there).
    Such a row's violated bound is relaxed to its value at ``x``, as a unit
    row: this level and those below may reduce its violation, never make it
    worse, and they keep the freedom it would have taken. Damped cascades
    only (λ > 0); results are still measured on the rows given. The same
    object when no row is relaxed.
    """
    values = level.C @ x
    viol = row_violation(values, level.lower, level.upper)
    violated = np.flatnonzero(viol > VIOLATED_ROW_TOL)
    if not violated.size:
        return level
    rows = level.C[violated]
    RZ = rows @ Z
    kept = np.einsum("ij,ij->i", RZ, RZ)
    full = np.einsum("ij,ij->i", rows, rows)
    # Rows nearly spanned above are the trusted step's (its damped step).
    weak = (viol[violated] ** 2 > STEP_TRUST * STEP_TRUST * kept) & (
        kept >= SPANNED_RATIO * SPANNED_RATIO * full
    )
    rows = violated[weak]
    if not rows.size:
        return level
    C, lower, upper = level.C.copy(), level.lower.copy(), level.upper.copy()
    lower[rows] = np.minimum(lower[rows], values[rows])
    upper[rows] = np.maximum(upper[rows], values[rows])
    # As unit rows: the same set, and tolerances that do not depend on how
    # weak the row is (its values are ~1e-7 of the step's).
    scale = 1.0 / np.sqrt(np.einsum("ij,ij->i", C[rows], C[rows]))
    C[rows] *= scale[:, None]
    lower[rows] *= scale
    upper[rows] *= scale
    return Level.from_rows(level.A, level.b, C, lower, upper, name=level.name)


def _project(rows: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``rows @ Z`` with round-off zeroed.

    A row in the span of the held rows projects to ~1e-16, not 0; left as is,
    a QP would read it as a real (tiny) coefficient and take huge steps
    along it.
    """
    RZ = rows @ Z
    scale = np.maximum(np.linalg.norm(rows, axis=1, keepdims=True), 1.0)
    RZ[np.abs(RZ) <= ATOL * scale] = 0.0
    return RZ


def _two_sided_to_one_sided(
    G: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``lo ≤ G z ≤ hi`` as ``G' z ≤ h'``, dropping the infinite sides.

    Rows of zeros are dropped too: a held row that no longer depends on ``z``
    is constant, and was kept feasible by construction; passed on, its
    round-off (``0 ≤ −1e-16``) would make the QP infeasible.
    """
    live = np.any(G != 0.0, axis=1)
    up = np.isfinite(hi) & live
    dn = np.isfinite(lo) & live
    return np.vstack([G[up], -G[dn]]), np.concatenate([hi[up], -lo[dn]])


class _Inherited:
    """Inequality rows held from higher levels: ``lower ≤ C x ≤ upper``.

    Rows are stored normalised (unit norm, first non-zero entry positive) and
    parallel rows are merged into one by intersecting their intervals: two
    rows ``c x ≤ 0`` and ``c x ≥ 0`` (a velocity limit and a position limit
    on the same joint, say) would otherwise enclose a zero-width sliver that
    defeats interior-point and ALM solvers.
    """

    def __init__(self, n: int) -> None:
        self.C = np.zeros((0, n))
        self.lower = np.zeros(0)
        self.upper = np.zeros(0)

    def add(self, C: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Hold rows; return the merged rows whose interval closed (to hold as equalities)."""
        norms = np.linalg.norm(C, axis=1)
        live = norms > ATOL  # a constant row is feasible by construction
        C, lower, upper, norms = C[live], lower[live], upper[live], norms[live]
        if C.shape[0] == 0:
            return np.zeros((0, self.C.shape[1]))
        leading = np.argmax(np.abs(C) > ATOL * norms[:, None], axis=1)
        sign = np.sign(C[np.arange(C.shape[0]), leading])
        C = C * (sign / norms)[:, None]
        lo = np.where(sign > 0, lower, -upper) / norms
        hi = np.where(sign > 0, upper, -lower) / norms
        C = np.vstack([self.C, C])
        lo = np.concatenate([self.lower, lo])
        hi = np.concatenate([self.upper, hi])
        # Unit rows with the same leading sign are parallel iff their dot is 1.
        same = (C @ C.T) > 1.0 - PARALLEL_TOL
        rep = np.argmax(same, axis=1)  # first row parallel to each row
        if np.any(rep != np.arange(C.shape[0])):  # parallel rows: intersect intervals
            firsts, group = np.unique(rep, return_inverse=True)
            merged_lo = np.full(firsts.size, -np.inf)
            merged_hi = np.full(firsts.size, np.inf)
            np.maximum.at(merged_lo, group, lo)
            np.minimum.at(merged_hi, group, hi)
            C, lo, hi = C[firsts], merged_lo, merged_hi
        closed = hi - lo <= PINNED_WIDTH
        self.C, self.lower, self.upper = C[~closed], lo[~closed], hi[~closed]
        return C[closed]

    def include(self, x: np.ndarray) -> None:
        """Widen the bounds to contain ``x`` (absorbs the solver's residual error)."""
        if self.C.shape[0]:
            values = self.C @ x
            self.lower = np.minimum(self.lower, values)
            self.upper = np.maximum(self.upper, values)

    def holds(self, x: np.ndarray) -> bool:
        """Whether ``x`` keeps every held row (within :data:`FEASIBILITY_TOL`)."""
        if self.C.shape[0] == 0:
            return True
        violation = row_violation(self.C @ x, self.lower, self.upper)
        return bool(np.all(violation <= FEASIBILITY_TOL))

    def in_nullspace(self, x: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The held rows as ``G z ≤ h`` for ``x + Z z``."""
        Cx = self.C @ x
        return _two_sided_to_one_sided(_project(self.C, Z), self.lower - Cx, self.upper - Cx)

    def __len__(self) -> int:
        return self.C.shape[0]


@dataclass
class CascadeResult:
    """What :func:`solve_cascade` found.

    Attributes:
        x: The minimum-norm lexicographic optimum.
        methods: Per level: ``"svd"``, ``"qp"`` or ``"none"`` (no freedom left).
        solvers: Per level: the QP solver that produced its step (it differs
            from the requested one after a fallback), or ``None`` without a QP.
        times: Per level wall time in seconds.
        failed: Indices of the levels whose QP failed (skipped, nothing held).
        minimum_norm: Whether the final minimum-norm step succeeded (if not,
            ``x`` is a lexicographic optimum but not necessarily the smallest).
        partial: Per level, the solution once that level and those above are
            solved (before the minimum-norm finish): ``partial[k] − partial[k−1]``
            is level k's own step, inside the freedom the levels above left.
        damping: Per level, the damping λ_k its step used.
    """

    x: np.ndarray
    methods: list[str] = field(default_factory=list)
    solvers: list[str | None] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    minimum_norm: bool = True
    partial: list[np.ndarray] = field(default_factory=list)
    damping: list[float] = field(default_factory=list)


def solve_cascade(
    levels: tuple[Level, ...],
    *,
    solver: str,
    damping: float | Sequence[float] = 0.0,
    phi_dot: np.ndarray | None = None,
) -> CascadeResult:
    """Solve the hierarchy lexicographically.

    Args:
        levels: Validated levels of equal width ``n``, highest priority first.
        solver: Installed qpsolvers solver name.
        damping: λ ≥ 0. With λ > 0 each equality level minimises
            ``||A x − b||² + λ_k² ||Δx||²`` over its step ``Δx = Z z``
            (damped least squares inside the freedom left, as in the lecture's
            DLS), with ``λ_k`` from :func:`level_damping`: near an algorithmic
            singularity, where a level's rows are almost spanned by the rows
            above, it gives up a little of that level instead of answering
            with a huge step, and the damping fades as the level converges.
            A level with inequality rows is solved exactly, unless the exact
            step is :data:`STEP_RATIO` times longer than the damped one and
            either longer than :data:`STEP_TRUST` or asked by rows nearly
            spanned by the levels above (:data:`SPANNED_RATIO`, an
            algorithmic singularity): then the damped step is taken (a limit
            the levels above leave room for is never traded against the step
            size). A violated limit row too weak to be met within a step of
            :data:`STEP_TRUST` is held where the levels above left it
            (:func:`_hopeless_rows_relaxed`). Every level still
            holds what it reached, so priorities stay strict; λ = 0 (default)
            is the exact lexicographic optimum (but for rows of round-off norm,
            :func:`_without_negligible_rows`, at every λ). A sequence gives one
            λ per level.
        phi_dot: ``φ̇`` (n,), the lecture's homogeneous term: among the
            lexicographic optima, the one nearest ``φ̇`` is returned (the
            freedom left after every level moves towards it, ``Z Zᵀ φ̇``);
            ``None`` for the minimum-norm optimum.
    """
    n = levels[0].n
    x = np.zeros(n)
    Z = np.eye(n)
    inherited = _Inherited(n)
    result = CascadeResult(x)
    lams = [float(damping)] * len(levels) if np.ndim(damping) == 0 else list(damping)

    for k, level in enumerate(levels):
        t0 = time.perf_counter()
        level = _without_negligible_rows(level)
        r = Z.shape[1]
        if r == 0:
            result.methods.append("none")
            result.solvers.append(None)
            result.damping.append(0.0)
            result.partial.append(x.copy())
            result.times.append(time.perf_counter() - t0)
            continue

        if lams[k] > 0.0 and level.C is not None:
            level = _hopeless_rows_relaxed(level, x, Z)
        M = _project(level.A, Z) if level.A is not None else np.zeros((0, r))
        rhs = level.b - level.A @ x if level.A is not None else np.zeros(0)
        x_above = x  # the point the levels above reached (kept if this level fails)
        lam = level_damping(lams[k], level, rhs)
        if lam > 0.0:
            x, rhs, lam = _damped_start(level, x, Z, lams[k], rhs, lam)

        # Unconstrained least squares first: when it keeps every inequality
        # (this level's with zero slack, and those held from above) it is the
        # QP's optimum too, since it minimises a lower bound of the objective.
        # In a control loop this is the common case (limits not active).
        z, N_M = damped_solve_and_nullspace(M, rhs, lam)
        if _keeps_inequalities(level, inherited, x + Z @ z):
            result.methods.append("svd")
            result.solvers.append(None)
        else:
            result.methods.append("qp")
            z, used = _level_qp(level, x, Z, M, rhs, inherited, solver=solver, damping=lam)
            if z is not None and level.C is not None and lams[k] > 0.0:
                # A limit level is solved exactly unless that takes a step far
                # longer than the damped one: an algorithmic singularity.
                z, used, lam = _trusted_step(
                    z, used, lams[k], functools.partial(
                        _level_qp, level, x, Z, M, rhs, inherited, solver=solver
                    ), spanned=_binding_rows_spanned(level, x, Z),
                )  # fmt: skip
            result.solvers.append(used)
            if z is None:
                # Keep the higher levels' solution and hold nothing for this
                # level, so the levels below keep all the freedom they had.
                x = x_above
                result.damping.append(lam)
                result.failed.append(k)
                result.partial.append(x.copy())
                result.times.append(time.perf_counter() - t0)
                continue
        result.damping.append(lam)
        x = x + Z @ z
        result.partial.append(x.copy())

        # Hold this level's optimum for every level below.
        held = []
        if level.C is not None:
            values = level.C @ x
            viol = row_violation(values, level.lower, level.upper)
            # A row at the same value at every optimum is an equality below:
            # violated rows (unique optimal slack) and zero-width intervals.
            pinned = (viol > VIOLATED_ROW_TOL) | (level.upper - level.lower <= PINNED_WIDTH)
            held.append(_project(level.C[pinned], Z))
            free = ~pinned
            # Widen to the values reached, so that x stays feasible below.
            closed = inherited.add(
                level.C[free],
                np.minimum(level.lower[free], values[free]),
                np.maximum(level.upper[free], values[free]),
            )
            held.append(_project(closed, Z))
        inherited.include(x)
        held = [rows for rows in held if rows.shape[0]]
        if held:  # rows besides A_k to hold: one more SVD on all of them
            Z = Z @ nullspace_basis(np.vstack([M, *held]))
        elif M.shape[0]:
            Z = Z @ N_M  # A_k alone: its null space came with the step
        result.times.append(time.perf_counter() - t0)

    result.x, result.minimum_norm = _minimum_norm(x, Z, inherited, solver=solver, phi_dot=phi_dot)
    return result


def _trusted_step(
    z: np.ndarray,
    used: str | None,
    damping: float,
    solve: Callable[..., tuple[np.ndarray | None, str | None]],
    *,
    spanned: bool,
) -> tuple[np.ndarray, str | None, float]:
    """The exact step of a limit level, or its damped step at a singularity.

    A limit the levels above leave room for is met exactly, never traded
    against the step size (a ball closing in on the arm is kept at
    ``d_safe`` however fast the arm must move away). Two cases make the exact
    step ~1/σ: rows nearly spanned by the levels above (``spanned``: an
    obstacle row below a tracking task as the hand passes the ball, the
    algorithmic singularity), or an exact step longer than
    :data:`STEP_TRUST`; then, when the exact step is :data:`STEP_RATIO`
    times longer than the damped step (``damping``), the damped one is taken.

    Returns:
        ``(z, solver, λ)`` of the step kept.
    """
    norm = float(np.sqrt(z @ z))
    if norm <= STEP_TRUST and not spanned:
        return z, used, 0.0
    z_damped, used_damped = solve(damping=damping)
    if z_damped is None or norm <= STEP_RATIO * float(np.sqrt(z_damped @ z_damped)):
        return z, used, 0.0
    return z_damped, used_damped, damping


def _binding_rows_spanned(level: Level, x: np.ndarray, Z: np.ndarray) -> bool:
    """Whether a row of the level binding at ``x`` is nearly spanned by the levels above.

    Binding: at or outside its bounds (within :data:`VIOLATED_ROW_TOL`) at the
    point the levels above reached, the rows the level must act on. (Read at
    the exact step's end instead, the answer depended on which of an
    inequality level's many optima the QP returned: the two kernels, both
    exact, then took different steps on a Talos obstacle level.)
    Spanned: ``||C_i Z|| < SPANNED_RATIO ||C_i||`` (:data:`SPANNED_RATIO`).
    """
    C = level.C
    values = C @ x
    tol = VIOLATED_ROW_TOL
    binding = (values >= level.upper - tol) | (values <= level.lower + tol)
    if not binding.any():
        return False
    rows = C[binding]
    kept = np.einsum("ij,ij->i", rows @ Z, rows @ Z)
    full = np.einsum("ij,ij->i", rows, rows)
    return bool(np.any(kept < SPANNED_RATIO * SPANNED_RATIO * full))


def _keeps_inequalities(level: Level, inherited: _Inherited, x: np.ndarray) -> bool:
    """Whether ``x`` satisfies the level's inequality rows and the inherited ones."""
    if level.C is not None:
        if np.any(row_violation(level.C @ x, level.lower, level.upper) > FEASIBILITY_TOL):
            return False
    return inherited.holds(x)


def _level_qp(
    level: Level,
    x: np.ndarray,
    Z: np.ndarray,
    M: np.ndarray,
    rhs: np.ndarray,
    inherited: _Inherited,
    *,
    solver: str,
    damping: float,
) -> tuple[np.ndarray | None, str | None]:
    """Solve one level's QP in ``y = (z, v)``; return ``z`` and the solver used."""
    r = Z.shape[1]
    p = level.n_ineq
    # Objective ½||M z − rhs||² + ½||v||² (+ ½λ²||z||² when damped).
    P = np.zeros((r + p, r + p))
    P[:r, :r] = M.T @ M + damping**2 * np.eye(r)
    P[r:, r:] = np.eye(p)
    q = np.concatenate([-(M.T @ rhs), np.zeros(p)])

    G_blocks, h_blocks = [], []
    A_eq = b_eq = None
    if p:
        # lower − C x ≤ C Z z + v ≤ upper − C x. A zero-width interval is an
        # equality row (two opposite inequalities are degenerate for active-set
        # solvers); the slack keeps every such row feasible and independent.
        Cx = level.C @ x
        Gk = np.hstack([_project(level.C, Z), np.eye(p)])
        lo, hi = level.lower - Cx, level.upper - Cx
        pinned = level.upper - level.lower <= PINNED_WIDTH
        if pinned.any():
            A_eq, b_eq = Gk[pinned], 0.5 * (lo[pinned] + hi[pinned])
        G1, h1 = _two_sided_to_one_sided(Gk[~pinned], lo[~pinned], hi[~pinned])
        G_blocks.append(G1)
        h_blocks.append(h1)
    if len(inherited):
        G2, h2 = inherited.in_nullspace(x, Z)
        G_blocks.append(np.hstack([G2, np.zeros((G2.shape[0], p))]))
        h_blocks.append(h2)
    G = np.vstack(G_blocks) if G_blocks else None
    h = np.concatenate(h_blocks) if h_blocks else None
    y, used = solve_qp(P, q, G, h, A_eq, b_eq, solver=solver)
    return (None, None) if y is None else (y[:r], used)


def _minimum_norm(
    x: np.ndarray,
    Z: np.ndarray,
    inherited: _Inherited,
    *,
    solver: str,
    phi_dot: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """The point of ``{x + Z z}`` nearest ``φ̇`` (default 0) that keeps every inherited inequality.

    Returns:
        The point, and ``False`` if its QP failed (then ``x`` is returned as is).
    """
    r = Z.shape[1]
    if r == 0:
        return x, True
    offset = x if phi_dot is None else x - phi_dot
    x_proj = x - Z @ (Z.T @ offset)
    if inherited.holds(x_proj):
        return x_proj, True
    # min ½||x + Z z − φ̇||² = ½ zᵀz + (Zᵀ(x − φ̇))ᵀz + const   (ZᵀZ = I)
    G, h = inherited.in_nullspace(x, Z)
    z, _ = solve_qp(np.eye(r), Z.T @ offset, G, h, solver=solver)
    return (x, False) if z is None else (x + Z @ z, True)
