"""The control step: configuration, stack, dt and backend in; joint velocity and next q out."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

import hqp
from hqp.errors import InvalidOptionError
from hqp.linalg import nullspace_projector, pinv
from hqp.qp import check_solver
from hqp.robots import Robot, RobotState

from ._base import Task, TaskRows, check_dt
from .limits import JointLimitsTask
from .obstacle import ObstacleTerms, _CollisionTask
from .stack import Levels, Stack


@dataclass(frozen=True)
class ControlOptions:
    """How the controller turns a stack into a joint velocity.

    Attributes:
        backend: One of :data:`hqp.BACKENDS`.
        solver: QP solver of ``"hqp"`` (qpsolvers name), ``None`` for the default.
        damping: λ of the DLS backends.
        hqp_damping: Per-level damping λ of backend ``"hqp"`` (see
            :func:`hqp.solve`). The default 0.05 keeps the joint velocity
            bounded near algorithmic singularities (an active obstacle row
            nearly spanned by the tracking rows): on the lecture's planar
            swap without a joint-limits level, the largest tick-to-tick
            ``||Δq̇||`` drops from 733 rad/s (λ = 0) to 2.6 rad/s (figures in
            docs/tasks.md §7.3); 0 gives the exact lexicographic optimum.
        priority_ratio: ``"priority_dls"`` weights ``p_i = ratio**i`` (level i).
        alpha: Soft blend α of ``"successive"``.
        obstacle_formula: For projector backends, one of :data:`hqp.OBSTACLE_FORMULAS`
            to combine the primary task and the collision tasks by the lecture's
            velocity strategies instead of stacking them as levels; ``None`` to stack.
        d_m: λ(d)'s ``d_m`` for ``"transition"`` (m).
        n: λ(d)'s exponent for ``"transition"``.
    """

    backend: str = "hqp"
    solver: str | None = None
    damping: float | None = None
    hqp_damping: float = 0.05
    priority_ratio: float = 10.0
    alpha: float | None = None
    obstacle_formula: str | None = None
    d_m: float = 0.1
    n: float = 2.0

    def validated(self) -> ControlOptions:
        """Self, after checking every field (raises :class:`hqp.InvalidOptionError`)."""
        if self.backend not in hqp.BACKENDS:
            raise hqp.UnknownBackendError(
                f"unknown backend {self.backend!r}; choose one of {list(hqp.BACKENDS)}"
            )
        if self.solver is not None:
            check_solver(self.solver)
        if self.obstacle_formula is not None:
            if self.obstacle_formula not in hqp.OBSTACLE_FORMULAS:
                raise InvalidOptionError(
                    f"unknown obstacle formula {self.obstacle_formula!r}; choose one of "
                    f"{list(hqp.OBSTACLE_FORMULAS)}"
                )
            if self.backend == "hqp":
                raise InvalidOptionError(
                    "obstacle_formula applies to the projector backends; backend 'hqp' "
                    "treats collision tasks as inequality levels"
                )
        for name in ("hqp_damping", "damping"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise InvalidOptionError(f"{name} must be a finite number ≥ 0, got {value!r}")
        if self.alpha is not None and not (0.0 <= self.alpha <= 1.0):
            raise InvalidOptionError(f"alpha must be in [0, 1], got {self.alpha!r}")
        if not (math.isfinite(self.priority_ratio) and self.priority_ratio > 0):
            raise InvalidOptionError(f"priority_ratio must be positive, got {self.priority_ratio}")
        hqp.transition_lambda(1.0, d_m=self.d_m, n=self.n)  # validates d_m and n
        return self


@dataclass(frozen=True)
class StepResult:
    """One control tick.

    Attributes:
        q: Next configuration ``q ⊕ v dt`` (nq,).
        v: Joint velocity applied (nv,), rad/s or m/s.
        solution: The :class:`hqp.Solution` of the new order (``None`` on the
            lecture-formula path, which is not a hierarchy solve).
        errors: ``task name → ||e||`` at the configuration the tick started from.
        min_distance: Smallest distance watched by a collision task (m), inf if none.
        solve_time: Wall time of the tick's solve(s) in seconds.
        blend: Progress of a priority/option switch in [0, 1] (1: none under way).
        order: Task names per level used by this tick.
    """

    q: np.ndarray
    v: np.ndarray
    solution: hqp.Solution | None
    errors: Mapping[str, float]
    min_distance: float
    solve_time: float
    blend: float = 1.0
    order: tuple[tuple[str, ...], ...] = field(default=())


def _stack_rows(parts: list[TaskRows], nv: int, name: str) -> hqp.Level:
    """One level from its tasks' rows (zero rows allowed)."""
    A = [p.A for p in parts if p.A is not None]
    b = [p.b for p in parts if p.b is not None]
    C = [p.C for p in parts if p.C is not None]
    lo = [
        np.full(p.C.shape[0], -np.inf) if p.lower is None else p.lower
        for p in parts
        if p.C is not None
    ]
    hi = [
        np.full(p.C.shape[0], np.inf) if p.upper is None else p.upper
        for p in parts
        if p.C is not None
    ]
    kwargs: dict[str, Any] = {"name": name}
    if A:
        kwargs.update(A=np.vstack(A), b=np.concatenate(b))
    if C:
        kwargs.update(C=np.vstack(C), lower=np.concatenate(lo), upper=np.concatenate(hi))
    if not A and not C:
        kwargs.update(A=np.zeros((0, nv)), b=np.zeros(0))
    return hqp.Level(**kwargs)


class Controller:
    """Runs a stack on a robot, one tick at a time.

    Every tick: one kinematics pass (``robot.state(q)``), every task's rows
    read from it, one solve, ``q_next = q ⊕ v dt`` (Pinocchio's ``integrate``).
    When the stack's order or the options change, the joint velocity is
    blended from the old solution to the new one over ``blend_time`` seconds
    (a raised-cosine ramp), so a priority switch never makes it jump.

    Args:
        robot: The robot.
        stack: The tasks, by priority.
        dt: Control period (s).
        blend_time: Duration of the blend after a switch (s); 0 to switch at once.
        **options: Fields of :class:`ControlOptions` (backend, solver, ...).

    Raises:
        InvalidOptionError: A bad option or period.
    """

    def __init__(
        self, robot: Robot, stack: Stack, *, dt: float = 0.01, blend_time: float = 0.3, **options
    ) -> None:
        if not isinstance(stack, Stack):
            raise InvalidOptionError(
                f"stack must be an hqp.tasks.Stack, got {type(stack).__name__}"
            )
        for task in stack.tasks:
            task.validate(robot)
        self.robot = robot
        self.stack = stack
        self.dt = check_dt(dt)
        if not (math.isfinite(blend_time) and blend_time >= 0):
            raise InvalidOptionError(f"blend_time must be ≥ 0 seconds, got {blend_time!r}")
        self.blend_time = float(blend_time)
        self._options = ControlOptions(**options).validated()
        self._current = (stack.version, self._options)
        self._previous: tuple[Levels, ControlOptions] | None = None
        self._blend_elapsed = 0.0
        self._current_levels = stack.levels
        self._v = np.zeros(robot.nv)

    @property
    def options(self) -> ControlOptions:
        """The options in force."""
        return self._options

    def configure(self, **changes: Any) -> None:
        """Change options (validated first; bad options change nothing). Blends like a reorder."""
        self._options = replace(self._options, **changes).validated()

    @property
    def velocity(self) -> np.ndarray:
        """The joint velocity of the last tick (nv,)."""
        return self._v.copy()

    def levels(self, state: RobotState, order: Levels | None = None, *, projector: bool = False):
        """The :class:`hqp.Level` list of ``order`` (default: the stack's) at ``state``."""
        order = self.stack.levels if order is None else order
        nv = self.robot.nv
        out = []
        for i, tasks in enumerate(order):
            parts = [
                t.projector_rows(state, dt=self.dt) if projector else t.rows(state, dt=self.dt)
                for t in tasks
            ]
            out.append(_stack_rows(parts, nv, " + ".join(t.name for t in tasks) or f"level {i}"))
        return out

    def step(self, q: Any) -> StepResult:
        """One tick from configuration ``q`` (nq,).

        Raises:
            hqp.robots.InvalidConfigurationError: ``q`` of the wrong size or not finite.
        """
        q = self.robot.check_configuration(q)
        state = self.robot.state(q)
        version, order = self.stack.snapshot()
        signature = (version, self._options)
        if signature != self._current:
            if self.blend_time > 0:
                self._previous = (self._current_levels, self._current[1])
                self._blend_elapsed = 0.0
            self._current = signature
            self._current_levels = order

        t0 = time.perf_counter()
        v, solution = self._velocity(state, order, self._options)
        s = 1.0
        if self._previous is not None:
            self._blend_elapsed += self.dt
            s = min(1.0, self._blend_elapsed / self.blend_time)
            if s >= 1.0:
                self._previous = None
            else:
                v_old, _ = self._velocity(state, *self._previous)
                w = 0.5 - 0.5 * math.cos(math.pi * s)  # raised cosine: zero slope at both ends
                v = (1 - w) * v_old + w * v
        solve_time = time.perf_counter() - t0

        errors = {t.name: t.error_norm(state) for level in order for t in level}
        distances = [
            t.min_distance(state) for level in order for t in level if isinstance(t, _CollisionTask)
        ]
        self._v = v
        for level in order:
            for t in level:
                if isinstance(t, JointLimitsTask):
                    t.set_previous_velocity(v)
        return StepResult(
            q=self.robot.integrate(q, v, self.dt),
            v=v,
            solution=solution,
            errors=errors,
            min_distance=min(distances, default=math.inf),
            solve_time=solve_time,
            blend=s,
            order=tuple(tuple(t.name for t in level) for level in order),
        )

    # ------------------------------------------------------------------ solving
    def _velocity(
        self, state: RobotState, order: Levels, options: ControlOptions
    ) -> tuple[np.ndarray, hqp.Solution | None]:
        if options.obstacle_formula is not None:
            return self._formula_velocity(state, order, options), None
        projector = options.backend != "hqp"
        levels = self.levels(state, order, projector=projector)
        kwargs: dict[str, Any] = {}
        if options.backend == "hqp" and options.solver is not None:
            kwargs["solver"] = options.solver
        if options.backend == "hqp":
            kwargs["damping"] = options.hqp_damping
        if options.backend in ("dls_extended", "priority_dls") and options.damping is not None:
            kwargs["damping"] = options.damping
        if options.backend == "priority_dls":
            kwargs["priority_weights"] = tuple(
                options.priority_ratio**i for i in range(len(levels))
            )
        if options.backend == "successive" and options.alpha is not None:
            kwargs["alpha"] = options.alpha
        solution = hqp.solve(levels, options.backend, **kwargs)
        return solution.x, solution

    def _formula_velocity(
        self, state: RobotState, order: Levels, options: ControlOptions
    ) -> np.ndarray:
        """The lecture's obstacle strategies: primary task + collision tasks, then the rest.

        The primary task is the highest level holding a goal task; the
        collision tasks' terms are merged; the other non-constraint levels
        (posture, ...) follow, in stack order, in the null space of both by the
        augmented recursion; other constraint tasks (support polygon) have no
        place in the lecture's formulas and are left out; joint limits, if in
        the stack, scale the result down uniformly (the formulas know no bounds).
        """
        nv = self.robot.nv
        collision = [t for level in order for t in level if isinstance(t, _CollisionTask)]
        limits = [t for level in order for t in level if isinstance(t, JointLimitsTask)]
        levels = [[t for t in level if t.kind != "constraint"] for level in order]
        primary = next((lv for lv in levels if any(t.kind == "goal" for t in lv)), None)
        if primary is None:
            raise InvalidOptionError("the lecture's obstacle formulas need a goal task to track")
        others = [primary, *(lv for lv in levels if lv and lv is not primary)]
        rows = [
            _stack_rows([t.projector_rows(state, dt=self.dt) for t in level], nv, "")
            for level in others
        ]
        J, xd = rows[0].A, rows[0].b
        terms = _merge_terms([t.terms(state) for t in collision], nv)
        d_min = float(terms.distances.min()) if terms.distances.size else math.inf
        lam = hqp.transition_lambda(d_min, d_m=options.d_m, n=options.n)
        v = hqp.obstacle_velocity(
            options.obstacle_formula,
            J,
            xd,
            J_o=terms.J_o,
            xd_o=terms.xd_o,
            J_do=terms.J_do,
            xd_do=terms.xd_do,
            lambda_=lam,
        )
        J_A = np.vstack([J, terms.J_do])
        for level in rows[1:]:
            N_A = nullspace_projector(J_A)
            v = v + pinv(level.A @ N_A) @ (level.b - level.A @ v)
            J_A = np.vstack([J_A, level.A])
        for t in limits:
            v = _scale_into(v, t, state, self.dt)
        return v


def _scale_into(v: np.ndarray, limits: JointLimitsTask, state: RobotState, dt: float):
    """Scale ``v`` down uniformly until it meets the limit rows (keeps its direction).

    Scaling, unlike clipping each joint, keeps ``J v`` parallel to the task
    velocity the formula asked for. Where 0 itself breaks a bound (a joint
    outside its range), that joint is then clipped.
    """
    lower, upper = limits.bounds(state, dt=dt)
    sel = limits.jacobian(state).argmax(axis=1)
    vs = v[sel]
    scale = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        over = (vs > upper) & (upper >= 0)
        under = (vs < lower) & (lower <= 0)
        if over.any():
            scale = min(scale, float(np.min(upper[over] / vs[over])))
        if under.any():
            scale = min(scale, float(np.min(lower[under] / vs[under])))
    v = v * max(scale, 0.0)
    v[sel] = np.clip(v[sel], lower, upper)
    return v


def _merge_terms(terms: Sequence[ObstacleTerms], nv: int) -> ObstacleTerms:
    if not terms:
        z = np.zeros((0, nv))
        return ObstacleTerms(z, np.zeros(0), z, np.zeros(0), np.zeros(0))
    return ObstacleTerms(
        np.vstack([t.J_o for t in terms]),
        np.concatenate([t.xd_o for t in terms]),
        np.vstack([t.J_do for t in terms]),
        np.concatenate([t.xd_do for t in terms]),
        np.concatenate([t.distances for t in terms]),
    )


__all__ = ["ControlOptions", "Controller", "StepResult", "Task"]
