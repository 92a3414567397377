"""The velocity-level control step: configuration, stack, dt and backend in; q̇ and next q out.

Two entry points:

- :func:`step`: one differential step, stateless apart from what the stack
  holds (the analogue of Pink's ``solve_ik``): for a planning pipeline that
  keeps its own loop;
- :class:`Controller`: the same step every tick, with the previous velocity
  kept for acceleration limits and a blended switch when the stack's order,
  its active entries or the options change.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from hqp._checks import in_interval, non_negative, positive
from hqp._records import fast_init
from hqp.errors import InvalidOptionError, NonFiniteResultError, UnknownBackendError
from hqp.formulas import OBSTACLE_FORMULAS, ObstacleTerms, obstacle_velocity, transition_lambda
from hqp.level import Level
from hqp.linalg import nullspace_projector, pinv
from hqp.qp import check_solver, solve_qp
from hqp.robots import Robot, RobotState
from hqp.solution import Solution
from hqp.solve import BACKENDS, KERNELS, solve
from hqp.tasks import JointLimit, Limit, Objective, Stack, Task, Tick
from hqp.tasks.stack import Levels
from hqp.warm_start import WarmStart

from .guard import PriorityGuard
from .levels import build_level, build_levels

__all__ = [
    "DEFAULT_CONTROL_DAMPING",
    "FAULT_POLICIES",
    "ControlOptions",
    "Controller",
    "StepResult",
    "step",
]

logger = logging.getLogger("hqp")

#: What a step does when computing its velocity fails (see :attr:`ControlOptions.on_fault`).
FAULT_POLICIES: tuple[str, ...] = ("brake", "raise")

#: Damping λ of each backend when :attr:`ControlOptions.damping` is ``None``.
#: For ``"hqp"`` it keeps the joint velocity bounded near algorithmic
#: singularities (an obstacle row nearly spanned by the tracking rows), where
#: and as much as :func:`hqp.backends.cascade.level_damping` says: equality
#: levels while they ask for much, limit levels only at an algorithmic
#: singularity of their violated rows (figures in docs/tasks.md).
DEFAULT_CONTROL_DAMPING: Mapping[str, float] = {
    "hqp": 0.05,
    "dls_extended": 0.1,
    "priority_dls": 0.1,
}


#: Damping of the obstacle terms on the lecture-formula path when
#: :attr:`ControlOptions.damping` is ``None`` (see :func:`hqp.formulas.obstacle_velocity`).
FORMULA_DAMPING = 0.05


@dataclass(frozen=True)
class ControlOptions:
    """How a stack becomes a joint velocity.

    Attributes:
        backend: One of :data:`hqp.BACKENDS`.
        solver: QP solver of ``"hqp"`` (qpsolvers name), ``None`` for the default.
        damping: λ of the damped least squares: per level for ``"hqp"``
            (see :func:`hqp.backends.cascade.level_damping`), of the stacked
            system for ``"dls_extended"`` and ``"priority_dls"``, of the
            obstacle terms on the formula path; ``None`` for
            :data:`DEFAULT_CONTROL_DAMPING` (formula path:
            :data:`FORMULA_DAMPING`). 0 gives the exact (undamped) solution.
        priority_ratio: ``"priority_dls"`` weights ``p_i = ratio**i`` (level i).
        alpha: Soft blend α of ``"successive"`` (kept, and unused, while another
            backend is in force: a controller's options persist across
            :meth:`Controller.configure` calls that switch backends).
        obstacle_formula: For projector backends, one of
            :data:`hqp.formulas.OBSTACLE_FORMULAS` to combine the primary task
            and the collision limits by the lecture's velocity strategies
            instead of stacking them as levels; ``None`` to stack. On this
            path the formula is the method: the lower task levels follow by
            the augmented recursion whichever projector backend is named.
        d_m: λ(d)'s ``d_m`` for ``"transition"`` (m).
        n: λ(d)'s exponent for ``"transition"``.
        kernel: Backend ``"hqp"``'s cascade: ``"auto"`` (the compiled kernel
            unless a ``solver`` is named), ``"compiled"`` or ``"python"`` (the
            numpy reference); see :func:`hqp.solve`.
        priority_guard: Backend ``"hqp"`` in a :class:`Controller`: scale down
            the steps of the levels below a goal level whose error the
            previous tick's step disturbed at second order (strict priority
            in discrete time, :mod:`hqp.control.guard`). No effect on
            :func:`step`, which keeps no state.
        on_fault: What a step does when its velocity cannot be computed (an
            entry's rows raise or are not finite, a backend raises or returns
            a non-finite velocity): ``"brake"`` (default) commands the
            previous velocity slowed by one tick of the stack's declared
            acceleration limits (:class:`~hqp.tasks.JointLimit`
            ``acceleration``; zero velocity where none is declared), reports
            the fault in :attr:`StepResult.fault` and logs it to ``"hqp"``
            once per episode, and resumes as soon as a tick computes again;
            ``"raise"`` re-raises (for debugging). A level a solver cannot
            meet is not a fault: it is solved as well as it can be and
            reported in the :class:`~hqp.Solution`.
    """

    backend: str = "hqp"
    solver: str | None = None
    damping: float | None = None
    priority_ratio: float = 10.0
    alpha: float | None = None
    obstacle_formula: str | None = None
    d_m: float = 0.1
    n: float = 2.0
    kernel: str = "auto"
    priority_guard: bool = True
    on_fault: Literal["brake", "raise"] = "brake"

    def validated(self) -> ControlOptions:
        """Self, after checking every field (raises :class:`hqp.InvalidOptionError`)."""
        if self.backend not in BACKENDS:
            raise UnknownBackendError(
                f"unknown backend {self.backend!r}; choose one of {list(BACKENDS)}"
            )
        if self.solver is not None:
            if self.backend != "hqp":
                raise InvalidOptionError(f"solver applies to backend 'hqp', not {self.backend!r}")
            check_solver(self.solver)
        if self.obstacle_formula is not None:
            if self.obstacle_formula not in OBSTACLE_FORMULAS:
                raise InvalidOptionError(
                    f"unknown obstacle formula {self.obstacle_formula!r}; choose one of "
                    f"{list(OBSTACLE_FORMULAS)}"
                )
            if self.backend == "hqp":
                raise InvalidOptionError(
                    "obstacle_formula applies to the projector backends; backend 'hqp' "
                    "treats collision limits as inequality levels"
                )
        if self.kernel not in KERNELS:
            raise InvalidOptionError(
                f"unknown kernel {self.kernel!r}; choose one of {list(KERNELS)}"
            )
        if self.on_fault not in FAULT_POLICIES:
            raise InvalidOptionError(
                f"unknown on_fault {self.on_fault!r}; choose one of {list(FAULT_POLICIES)}"
            )
        if self.damping is not None:
            non_negative(self.damping, "damping")
        if self.alpha is not None:
            in_interval(self.alpha, "alpha", 0.0, 1.0)
        positive(self.priority_ratio, "priority_ratio")
        transition_lambda(1.0, d_m=self.d_m, n=self.n)  # validates d_m and n
        return self

    @property
    def effective_damping(self) -> float | None:
        """The λ in force: :attr:`damping`, or the backend's default (``None``: not damped)."""
        if self.damping is not None:
            return float(self.damping)
        return DEFAULT_CONTROL_DAMPING.get(self.backend)


@fast_init
@dataclass(frozen=True)
class StepResult:
    """One control step.

    Attributes:
        q: Next configuration ``q ⊕ v dt`` (nq,).
        v: Joint velocity applied (nv,), rad/s or m/s.
        solution: The :class:`hqp.Solution` of the order in force (``None`` on
            the lecture-formula path, which is not a hierarchy solve).
        errors: ``entry name → figure`` at the configuration the step started
            from: a task's ``||e||``, a limit's violation (0 when it holds).
        min_distance: Smallest distance watched by a collision limit (m), inf if none.
        solve_time: Wall time of the step's solve(s) in seconds.
        blend: Progress of a switch in [0, 1] (1: none under way).
        order: Entry names per level used by this step (active entries only).
        fault: ``None``, or why this step's velocity could not be computed
            and the step braked instead (``ControlOptions.on_fault``); the
            solution is then ``None``.
    """

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    solution: Solution | None
    errors: Mapping[str, float]
    min_distance: float
    solve_time: float
    blend: float = 1.0
    order: tuple[tuple[str, ...], ...] = field(default=())
    fault: str | None = None


def _velocity(
    order: Levels,
    tick: Tick,
    options: ControlOptions,
    objectives: dict[str, Objective] | None = None,
    damping_factors: tuple[float, ...] = (),
    phi_dot: Task | ArrayLike | None = None,
    warm_start: WarmStart | None = None,
) -> tuple[NDArray[np.float64], Solution | None]:
    """The joint velocity of ``order`` at ``tick`` under ``options``.

    ``damping_factors`` (backend ``"hqp"``) multiply the damping of each level;
    ``phi_dot`` is the homogeneous term (see :class:`Controller`);
    ``warm_start`` the caller's warm starts of the compiled kernel.
    """
    if options.obstacle_formula is not None:
        return _formula_velocity(order, tick, options), None
    projector = options.backend != "hqp"
    # The levels go straight to hqp.solve, which checks they are finite
    # (the compiled kernel as it reads them): no second check here.
    levels = build_levels(order, tick, projector=projector, objectives=objectives, check=False)
    kwargs: dict[str, Any] = {}
    if options.backend == "hqp":
        if options.solver is not None:
            kwargs["solver"] = options.solver
        kwargs["kernel"] = options.kernel
        if warm_start is not None:
            kwargs["warm_start"] = warm_start
    lam = options.effective_damping
    if lam is not None:
        if damping_factors and options.backend == "hqp":
            kwargs["damping"] = tuple([lam * f for f in damping_factors])
        else:
            kwargs["damping"] = lam
    if options.backend == "priority_dls":
        kwargs["priority_weights"] = tuple(options.priority_ratio**i for i in range(len(levels)))
    if options.backend == "successive" and options.alpha is not None:
        kwargs["alpha"] = options.alpha
    if phi_dot is not None:
        kwargs["phi_dot"] = _phi_dot(phi_dot, tick)
    solution = solve(levels, options.backend, **kwargs)
    if not projector:
        return solution.x, solution
    v, how = _hold_limit_rows(levels, solution.x)
    if how is not None:
        note = f"backend {options.backend!r} broke a limit row; {how} to hold the limits"
        solution.notes = (*solution.notes, note)
        logger.debug("hqp.control: %s", note)
    return v, solution


#: Limit rows broken by more than this make a projector backend's command change.
LIMIT_ROW_TOL = 1e-12


def _hold_limit_rows(
    levels: tuple[Level, ...], v: NDArray[np.float64]
) -> tuple[NDArray[np.float64], str | None]:
    """A projector backend's command moved the least that makes every limit row hold.

    The projector backends meet inequality rows through an active set of
    equalities they then trade against the other rows (``extended`` and the
    damped ones solve them in least squares), so a joint limit can be broken
    by the step (4e-3 rad under ``extended``, 4e-4 under ``priority_dls`` on
    the Panda soak). Every limit row, its interval widened to contain 0
    (``min(lower, 0) ≤ C w ≤ max(upper, 0)``: stopping is always allowed, so
    a joint too fast to brake within its acceleration bound still stops
    short of its position limit, and a collision row inside ``d_safe`` at
    least does not approach), has a common solution, 0; when one is broken,
    the command becomes its projection on them, ``argmin ||w − v||²``
    (:func:`hqp.qp.solve_qp`): the least change, so the tasks and the escape
    rows keep all the motion the limits allow (scaling the whole command
    down instead cost the collision rows their escape: 94 escapable
    breaches in 10,000 soak ticks under ``priority_dls``). Should that QP
    fail, the command is scaled down, ``s = min(1, upper_i/(C v)_i,
    lower_i/(C v)_i)`` over the broken rows.

    Returns:
        ``(w, how)``: the command, and ``None`` or how it was changed.
    """
    rows, upper, lower = [], [], []
    for level in levels:
        if level.C is not None:
            rows.append(level.C)
            upper.append(level.upper)
            lower.append(level.lower)
    if not rows:
        return v, None
    # Each interval widened to contain 0: a joint too fast to brake within its
    # acceleration bound before its position limit has an empty row
    # (lower > upper); stopping short of the position limit comes first.
    C = np.vstack(rows)
    hi = np.maximum(np.concatenate(upper), 0.0)
    lo = np.minimum(np.concatenate(lower), 0.0)
    values = C @ v
    over, under = values > hi + LIMIT_ROW_TOL, values < lo - LIMIT_ROW_TOL
    if not (over.any() or under.any()):
        return v, None
    up, dn = np.isfinite(hi), np.isfinite(lo)
    G = np.vstack([C[up], -C[dn]])
    h = np.concatenate([hi[up], -lo[dn]])
    n = v.size
    w, _ = solve_qp(np.eye(n), -v, G, h, solver="daqp")
    if w is not None and np.all(G @ w <= h + 1e-9 * (1.0 + np.abs(h))):
        change = float(np.linalg.norm(w - v))
        return w, f"the command was projected on the limit rows (|Δq̇| = {change:.3g})"
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.concatenate([hi[over] / values[over], lo[under] / values[under]])
    scale = max(0.0, min(1.0, float(np.min(ratios))))
    return v * scale, f"the command was scaled by {scale:.6g}"


def _phi_dot(phi_dot: Task | ArrayLike, tick: Tick) -> NDArray[np.float64]:
    """``φ̇`` this tick: a task's rows solved alone (``J⁺ (ẋ* + gain e)``), or the vector given."""
    if isinstance(phi_dot, Task):
        obj = phi_dot.objective(tick)
        return pinv(obj.A) @ obj.b
    return tick.state.robot.check_velocity(phi_dot, "phi_dot")


def _check_phi_dot(phi_dot: object, robot: Robot) -> Task | NDArray[np.float64] | None:
    if phi_dot is None or isinstance(phi_dot, Task):
        if isinstance(phi_dot, Task):
            phi_dot.validate(robot)
        return phi_dot
    return robot.check_velocity(phi_dot, "phi_dot")


def _formula_velocity(order: Levels, tick: Tick, options: ControlOptions) -> NDArray[np.float64]:
    """The lecture's obstacle strategies: primary task + collision limits, then the rest.

    The primary task is the highest level holding a goal task; the collision
    limits' terms (:meth:`hqp.tasks.Limit.obstacle_terms`) are merged; the
    other task levels (posture, ...) follow, in stack order, in the null space
    of both by the augmented recursion; the other limits (joint limits, a
    support polygon), which the formulas know nothing of, scale the result
    down uniformly until their rows hold (:func:`_scale_into`).
    """
    nv = tick.state.model.nv
    limits = [t for level in order for t in level if isinstance(t, Limit)]
    terms_list = []
    bounds = []
    for limit in limits:
        terms = limit.obstacle_terms(tick)
        if terms is None:
            bounds.append(limit)
        else:
            terms_list.append(terms)
    levels = [[t for t in level if isinstance(t, Task)] for level in order]
    primary = next((lv for lv in levels if any(t.kind == "goal" for t in lv)), None)
    if primary is None:
        raise InvalidOptionError("the lecture's obstacle formulas need a goal task to track")
    others = [lv for lv in levels if lv and lv is not primary]
    first = build_level(primary, tick, projector=True)
    J, xd = first.A, first.b
    terms = ObstacleTerms.merge(terms_list, nv).deduplicated()
    d_min = float(terms.distances.min()) if terms.distances.size else math.inf
    lam = transition_lambda(d_min, d_m=options.d_m, n=options.n)
    v = obstacle_velocity(
        options.obstacle_formula,  # type: ignore[arg-type]  # not None on this path
        J,
        xd,
        J_o=terms.J_o,
        xd_o=terms.xd_o,
        J_do=terms.J_do,
        xd_do=terms.xd_do,
        lambda_=lam,
        damping=FORMULA_DAMPING if options.damping is None else options.damping,
    )
    J_A = np.vstack([J, terms.J_do])
    for items in others:
        level = build_level(items, tick, projector=True)
        N_A = nullspace_projector(J_A)
        v = v + pinv(level.A @ N_A) @ (level.b - level.A @ v)
        J_A = np.vstack([J_A, level.A])
    for limit in bounds:
        v = _scale_into(v, limit, tick)
    return v


def _scale_into(v: NDArray[np.float64], limit: Limit, tick: Tick) -> NDArray[np.float64]:
    """Scale ``v`` down uniformly until it meets the limit's rows (keeps its direction).

    Scaling, unlike clipping each joint, keeps ``J v`` parallel to the task
    velocity the formula asked for. Rows that 0 itself breaks (a joint
    outside its range) cannot be met by scaling: a selection row (one joint)
    is then clipped, other rows are left as they are.
    """
    con = limit.constraint(tick)
    values = con.C @ v
    scale = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        over = (values > con.upper) & (con.upper >= 0)
        under = (values < con.lower) & (con.lower <= 0)
        if over.any():
            scale = min(scale, float(np.min(con.upper[over] / values[over])))
        if under.any():
            scale = min(scale, float(np.min(con.lower[under] / values[under])))
    v = v * max(scale, 0.0)
    unit = (np.abs(con.C).sum(axis=1) == 1.0) & (np.abs(con.C).max(axis=1) == 1.0)
    if unit.any():
        joints = np.abs(con.C[unit]).argmax(axis=1)
        v[joints] = np.clip(v[joints], con.lower[unit], con.upper[unit])
    return v


def _report(
    order: Levels,
    state: RobotState,
    objectives: Mapping[str, Objective] | None = None,
    norms: Mapping[str, float] | None = None,
) -> tuple[dict[str, float], float]:
    """Every entry's figure (task error, limit violation) and the smallest watched distance.

    A task whose rows this tick already carry its error reports ``||e||`` from
    them (``Task.measure`` would compute the error a second time), or from
    ``norms`` (the priority guard's, of the same rows) when it has it.
    """
    errors: dict[str, float] = {}
    d_min = math.inf
    for level in order:
        for item in level:
            if norms:
                norm = norms.get(item.name)
                if norm is not None:
                    errors[item.name] = norm
                    continue
            # Only tasks have objectives, and names are unique in a stack.
            obj = None if objectives is None else objectives.get(item.name)
            if obj is not None and obj.error is not None:
                e = obj.error
                errors[item.name] = math.sqrt(e @ e)
                continue
            m = item.measure(state)
            errors[item.name] = m.error
            d_min = min(d_min, m.min_distance)
    return errors, d_min


def _brake(order: Levels, robot: Robot, v_prev: NDArray[np.float64] | None, dt: float):
    """The previous velocity slowed by one tick of the declared acceleration limits.

    Joints no :class:`~hqp.tasks.JointLimit` of ``order`` gives an
    acceleration limit stop at once (zero velocity).
    """
    if v_prev is None:
        return np.zeros(robot.nv)
    step = np.zeros(robot.nv)  # the largest change allowed this tick, per joint
    for level in order:
        for item in level:
            if isinstance(item, JointLimit) and item.acceleration is not None:
                idx = item.velocity_indices
                step[idx] = np.maximum(step[idx], item.acceleration * dt)
    return np.where(step > 0.0, v_prev - np.clip(v_prev, -step, step), 0.0)


def _describe_fault(error: BaseException | None, backend: str) -> str:
    if error is None:
        return f"backend {backend!r} returned a non-finite joint velocity"
    return f"{type(error).__name__}: {error}"


def _integrate(robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], dt: float):
    """``q ⊕ v dt`` (``pinocchio.integrate``) for a checked ``q`` and a solver's ``v``."""
    if robot.vector_space:  # what pinocchio.integrate computes there, to the last bit
        return q + v * dt
    q_next = pin.integrate(robot.model, q, v * dt)
    return q_next if type(q_next) is np.ndarray else np.asarray(q_next, dtype=float)


def _order_names(order: Levels) -> tuple[tuple[str, ...], ...]:
    return tuple([tuple([t.name for t in level]) for level in order])


def step(
    robot: Robot,
    stack: Stack,
    q: ArrayLike,
    *,
    dt: float,
    previous_velocity: ArrayLike | None = None,
    phi_dot: Task | ArrayLike | None = None,
    **options: Any,
) -> StepResult:
    """One differential step of ``stack`` from configuration ``q`` (stateless).

    One kinematics pass (``robot.state(q)``), every active entry's rows, one
    solve, ``q_next = q ⊕ v dt`` (``pinocchio.integrate``). Nothing is kept
    between calls but what the stack itself holds (targets, obstacles).

    Args:
        robot: The robot.
        stack: Its tasks and limits by priority (validated against ``robot``).
        q: Configuration (nq,).
        dt: Step (s), > 0: the period the limits' rows are computed for.
        previous_velocity: The joint velocity (nv,) of the previous step, for
            acceleration limits (zero if ``None``).
        phi_dot: The lecture's homogeneous term ``φ̇`` (see :class:`Controller`).
        **options: Fields of :class:`ControlOptions` (backend, solver, damping, ...).

    Raises:
        hqp.errors.InvalidConfigurationError: Malformed ``q``, ``previous_velocity`` or ``phi_dot``.
        hqp.errors.InvalidOptionError: A bad option or period.
    """
    opts = ControlOptions(**options).validated()
    dt = positive(dt, "dt")
    q = robot.check_configuration(q)
    v_prev = (
        None
        if previous_velocity is None
        else robot.check_velocity(previous_velocity, "previous_velocity")
    )
    phi = _check_phi_dot(phi_dot, robot)
    stack.bind(robot)
    _, order = stack.snapshot()
    state = robot._checked_state(q)
    tick = Tick(state, dt, v_prev)
    objectives: dict[str, Objective] = {}
    t0 = time.perf_counter()
    fault: str | None = None
    try:
        v, solution = _velocity(order, tick, opts, objectives, phi_dot=phi)
    except Exception as error:
        if opts.on_fault == "raise":
            raise
        v, solution, fault = None, None, _describe_fault(error, opts.backend)
        logger.warning("hqp.control.step: %s; braking", fault, exc_info=error)
    else:
        if not np.isfinite(v).all():
            fault = _describe_fault(None, opts.backend)
            if opts.on_fault == "raise":
                raise NonFiniteResultError(fault)
            v, solution = None, None
            logger.warning("hqp.control.step: %s; braking", fault)
    solve_time = time.perf_counter() - t0
    if v is None:
        v = _brake(order, robot, v_prev, dt)
    try:
        errors, d_min = _report(order, state, objectives)
    except Exception:
        if fault is None:
            raise
        errors, d_min = {}, math.nan
    return StepResult(
        q=_integrate(robot, q, v, dt),
        v=v,
        solution=solution,
        errors=errors,
        min_distance=d_min,
        solve_time=solve_time,
        order=_order_names(order),
        fault=fault,
    )


class Controller:
    """Runs a stack on a robot, one tick at a time.

    Every tick: one kinematics pass (``robot.state(q)``), every active entry's
    rows read from it, one solve, ``q_next = q ⊕ v dt`` (``pinocchio.integrate``).
    The velocity applied is kept for the next tick's acceleration limits.
    When the stack's order or active entries, or the options, change, the
    joint velocity is blended from the old solution to the new one over
    ``blend_time`` seconds (a raised-cosine ramp), so a switch never makes it
    jump; both solutions are computed with the same previous velocity, so
    acceleration limits hold through the blend.

    Args:
        robot: The robot.
        stack: The tasks and limits, by priority; bound to ``robot`` (every
            entry, now and later, is validated against it).
        dt: Control period (s).
        blend_time: Duration of the blend after a switch (s); 0 to switch at once.
        phi_dot: The lecture's homogeneous term ``φ̇``, the motion wanted in
            the freedom every level leaves (``hqp.solve``'s ``phi_dot``): a
            velocity (nv,), or a task whose rows give it each tick
            (``φ̇ = J⁺(ẋ* + gain·e)``, e.g. a :class:`~hqp.tasks.PostureTask`
            or the lecture's :class:`~hqp.tasks.JointRangeTask`, ``q̇ = k∇p``);
            ``None`` for 0. Settable later as :attr:`phi_dot`.
        **options: Fields of :class:`ControlOptions` (backend, solver, ...).

    Raises:
        InvalidOptionError: A bad option or period.
        HQPError: An entry of the stack (or ``phi_dot``) does not fit the robot.
    """

    def __init__(
        self,
        robot: Robot,
        stack: Stack,
        *,
        dt: float = 0.01,
        blend_time: float = 0.3,
        phi_dot: Task | ArrayLike | None = None,
        **options: Any,
    ) -> None:
        if not isinstance(stack, Stack):
            raise InvalidOptionError(
                f"stack must be an hqp.tasks.Stack, got {type(stack).__name__}"
            )
        self.robot = robot
        self.stack = stack
        self.dt = positive(dt, "dt")
        self.blend_time = non_negative(blend_time, "blend_time (s)")
        self._options = ControlOptions(**options).validated()
        self._phi_dot = _check_phi_dot(phi_dot, robot)
        stack.bind(robot)
        version, order = stack.snapshot()
        self._current = (version, self._options)
        self._current_order = order
        self._previous: tuple[Levels, ControlOptions] | None = None
        self._blend_elapsed = 0.0
        self._v = np.zeros(robot.nv)
        self._started = False
        self._guard = PriorityGuard()
        # The compiled kernel's active sets from this controller's own ticks:
        # never another's, so a run repeated in one process repeats exactly.
        self._warm_start = WarmStart()
        self._fault_ticks = 0
        # StepResult.order of the last order seen (the stack hands out the same
        # tuple until it changes).
        self._named: tuple[Levels, tuple[tuple[str, ...], ...]] = (order, _order_names(order))

    @property
    def options(self) -> ControlOptions:
        """The options in force."""
        return self._options

    def configure(self, **changes: Any) -> None:
        """Change options (validated first; bad options change nothing). Blends like a reorder."""
        self._options = replace(self._options, **changes).validated()

    @property
    def velocity(self) -> NDArray[np.float64]:
        """The joint velocity of the last tick (nv,)."""
        return self._v.copy()

    @property
    def phi_dot(self) -> Task | NDArray[np.float64] | None:
        """The homogeneous term ``φ̇`` (a velocity, a task, or ``None``)."""
        return self._phi_dot

    @phi_dot.setter
    def phi_dot(self, value: Task | ArrayLike | None) -> None:
        self._phi_dot = _check_phi_dot(value, self.robot)

    def reset(self, velocity: ArrayLike | None = None) -> None:
        """Forget the previous velocity (or set it, e.g. a robot already moving) and any blend.

        The priority guard's trust and the kernel's warm starts go too: the next
        ticks run as those of a new controller would.
        """
        self._v = (
            np.zeros(self.robot.nv) if velocity is None else self.robot.check_velocity(velocity)
        )
        self._started = velocity is not None
        self._previous = None
        self._guard.reset()
        self._warm_start.clear()

    def _command(
        self, order: Levels, tick: Tick, objectives: dict[str, Objective]
    ) -> tuple[NDArray[np.float64], Solution | None, float]:
        """``(v, solution, blend)`` of this tick: the solve, the guard and any blend."""
        options = self._options
        guarded = (
            options.priority_guard
            and options.backend == "hqp"
            and options.obstacle_formula is None
            and self._previous is None
        )
        factors = self._guard.damping_factors if guarded else ()
        v, solution = _velocity(
            order, tick, options, objectives, factors, self._phi_dot, self._warm_start
        )
        if guarded and solution is not None:
            scales = self._guard.scales(order, objectives, self.dt)
            v = self._guard.velocity(solution, scales)
        s = 1.0
        if self._previous is not None:
            self._blend_elapsed += self.dt
            s = min(1.0, self._blend_elapsed / self.blend_time)
            if s >= 1.0:
                self._previous = None
            else:
                v_old, _ = _velocity(
                    self._previous[0], tick, self._previous[1], phi_dot=self._phi_dot,
                    warm_start=self._warm_start,
                )  # fmt: skip
                w = 0.5 - 0.5 * math.cos(math.pi * s)  # raised cosine: zero slope at both ends
                v = (1 - w) * v_old + w * v
        if guarded:
            self._guard.record(order, tick.state, objectives, solution, v, self.dt)
        else:
            self._guard.reset()
        return v, solution, s

    @property
    def faulty_ticks(self) -> int:
        """Ticks in a row, up to the last one, whose velocity could not be computed."""
        return self._fault_ticks

    def levels(self, state: RobotState, order: Levels | None = None, *, projector: bool = False):
        """The :class:`hqp.Level` list of ``order`` (default: the active levels) at ``state``."""
        order = self.stack.snapshot()[1] if order is None else order
        tick = Tick(state, self.dt, self._v if self._started else None)
        return build_levels(order, tick, projector=projector)

    def step(self, q: ArrayLike) -> StepResult:
        """One tick from configuration ``q`` (nq,).

        Raises:
            hqp.errors.InvalidConfigurationError: ``q`` of the wrong size or not finite.
        """
        q = self.robot.check_configuration(q)
        state = self.robot._checked_state(q)
        version, order = self.stack.snapshot()
        signature = (version, self._options)
        if signature != self._current:
            if self.blend_time > 0:
                self._previous = (self._current_order, self._current[1])
                self._blend_elapsed = 0.0
            self._current = signature
            self._current_order = order
            self._guard.reset()

        v_prev = self._v if self._started else None
        tick = Tick(state, self.dt, v_prev)
        objectives: dict[str, Objective] = {}
        t0 = time.perf_counter()
        v, solution, blend, fault, error = self._guarded_command(order, tick, objectives)
        solve_time = time.perf_counter() - t0
        if fault is None:
            if self._fault_ticks:
                logger.warning(
                    "hqp.Controller: recovered after %d faulty tick(s)", self._fault_ticks
                )
                self._fault_ticks = 0
            errors, d_min = _report(order, state, objectives, self._guard.error_norms())
        else:
            v = _brake(order, self.robot, v_prev, self.dt)
            self._guard.reset()
            self._fault_ticks += 1
            if self._fault_ticks == 1:
                logger.warning(
                    "hqp.Controller: %s; braking until a tick computes again", fault, exc_info=error
                )
            try:
                errors, d_min = _report(order, state, objectives)
            except Exception:  # the fault may be in the entries themselves
                errors, d_min = {}, math.nan
        self._v = v
        self._started = True
        return StepResult(
            q=_integrate(self.robot, q, v, self.dt),
            v=v,
            solution=solution,
            errors=errors,
            min_distance=d_min,
            solve_time=solve_time,
            blend=blend,
            order=self._order_names(order),
            fault=fault,
        )

    def _order_names(self, order: Levels) -> tuple[tuple[str, ...], ...]:
        if order is not self._named[0]:
            self._named = (order, _order_names(order))
        return self._named[1]

    def _guarded_command(self, order: Levels, tick: Tick, objectives: dict[str, Objective]):
        """:meth:`_command`, or ``(None, None, 1, fault, error)`` when it fails (``on_fault``)."""
        policy = self._options.on_fault
        try:
            v, solution, blend = self._command(order, tick, objectives)
        except Exception as error:
            if policy == "raise":
                raise
            return None, None, 1.0, _describe_fault(error, self._options.backend), error
        # A finite v·v proves every entry finite (one call); else the entries decide.
        if not math.isfinite(v @ v) and not np.isfinite(v).all():
            fault = _describe_fault(None, self._options.backend)
            if policy == "raise":
                raise NonFiniteResultError(fault)
            return None, None, blend, fault, None
        return v, solution, blend, None, None
