"""Strict priority in discrete time: lower levels may not hold back a higher goal level.

The cascade keeps every level's rows exactly to first order: a lower level's
step ``Δ_k`` lies in the freedom the levels above left. But a control step
is finite: ``e(q ⊕ v dt) = e(q) + dt (ẋ* − J v) + O(dt² ||v||²)``, and a lower
level moving fast along a curved null space disturbs a higher level by that
second-order term every tick. A higher level then converges only to the floor
the disturbance sets, or chatters with it (an xArm7 CoM task above a hand task
its target conflicts with: the CoM held at 1e-3 m, the joints flipping at the
velocity limit every tick).

:class:`PriorityGuard` is a trust region per level, read one tick late at no
extra kinematics cost. Each tick keeps, for every goal task, its Jacobian
``J`` and the part ``r = v − x_j`` of the applied velocity that the levels
below it asked for (``x_j`` the cascade's solution down to the task's level).
The next tick estimates the second-order drift those lower levels caused,
``½ dt ||(J(q⁺) − J(q)) r||`` (the change of the Jacobian along the motion,
applied to the lower levels' share of it). When a goal task is above its
``floor`` error (1 mm by default: below it a goal counts as met) and that drift
exceeds ``share · gain · dt · ||e||`` (it would eat more than ``share`` of the
decrease the task asked for), the trust ``β_j`` of its level halves; an
undisturbed level's trust recovers (``β ← min(1, 1.5 β + 0.05)``). The
velocity applied scales each level's own step by the trust of every goal
level above it,

    v = Σ_k s_k Δ_k,    s_k = Π_{j<k} β_j,

a convex combination of the cascade's partial solutions, so every level
above a scaled one is still met to first order and every inequality level
above it still holds. With no disturbance every ``β = 1`` and ``v`` is the
cascade's solution.

The same trust region keeps a level from overshooting on its own, the
Gauss-Newton oscillation of a task that cannot be met (its constrained
optimum has a residual, and the residual's curvature makes each step
overshoot): a level whose own step reverses direction from one tick to the
next has its damping doubled (up to ``max_damping_factor``), and the factor
decays back to 1 while the steps keep their direction (Levenberg–Marquardt's
rule, with the reversal as the sign of a failed step).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np
from numpy.typing import NDArray

from hqp.robots import RobotState
from hqp.solution import Solution
from hqp.solve import compiled_kernel_available
from hqp.tasks import Objective, Task
from hqp.tasks.stack import Levels

__all__ = ["PriorityGuard"]

_KERNEL_SOLVER: str | None = None
_SCALED_STEPS: Callable[..., list[float]] = None  # type: ignore[assignment]  # hqp._cascade's, once built
_DRIFT_NORM: Callable[..., float] | None = None  # hqp._cascade.drift_norm, once found built


def _kernel_solver() -> str:
    """The ``Solution.solver`` of the compiled kernel's solutions ("" when it is not built)."""
    global _KERNEL_SOLVER, _SCALED_STEPS, _DRIFT_NORM
    if _KERNEL_SOLVER is None:
        _KERNEL_SOLVER = ""
        if compiled_kernel_available():
            from hqp import _cascade
            from hqp.backends.compiled import KERNEL_SOLVER

            _KERNEL_SOLVER, _SCALED_STEPS = KERNEL_SOLVER, _cascade.scaled_steps
            _DRIFT_NORM = _cascade.drift_norm
    return _KERNEL_SOLVER


class PriorityGuard:
    """The per-level trust of one controller (see the module docstring).

    Args:
        floor: Error (a goal task's units, m or rad) below which the task
            counts as met and lower levels move freely.
        share: Largest part of a goal task's commanded decrease a lower
            level may take from it, in (0, 1].
        max_damping_factor: Largest multiple of a level's damping the
            reversal rule may reach.
    """

    def __init__(
        self, *, floor: float = 1e-3, share: float = 0.5, max_damping_factor: float = 64.0
    ) -> None:
        self.floor = floor
        self.share = share
        self.max_damping_factor = max_damping_factor
        self._beta: list[float] = []
        self._mu: list[float] = []
        self._steps: NDArray[np.float64] | None = None  # (levels, n): last tick's Δ_k
        self._steps_sq: list[float] | None = None  # (levels,): their ||Δ_k||²
        # Per goal task: (its level, J, the lower levels' share r of v, the drift allowed).
        self._predicted: dict[str, tuple[int, NDArray[np.float64], NDArray[np.float64], float]]
        self._predicted = {}
        self._goals: list[tuple[int, Task]] = []  # the order's goal tasks and their levels
        self._order: Levels | None = None
        self._norms: dict[str, float] = {}  # ||e|| of the goal tasks record() saw this tick

    def reset(self) -> None:
        """Forget the trust and the predictions (after a switch of order or options)."""
        self._beta = []
        self._mu = []
        self._steps = None
        self._steps_sq = None
        self._predicted = {}
        self._goals = []
        self._order = None
        self._norms = {}

    def error_norms(self) -> Mapping[str, float]:
        """``||e||`` per goal task whose rows carried their error, from the last :meth:`record`.

        The controller's report reads them instead of computing them again.
        """
        return self._norms

    @property
    def damping_factors(self) -> tuple[float, ...]:
        """Each level's damping multiplier (empty before the first tick)."""
        return tuple(self._mu)

    @property
    def trust(self) -> tuple[float, ...]:
        """``β_j`` per level of the current order (empty before the first tick)."""
        return tuple(self._beta)

    def scales(self, order: Levels, objectives: Mapping[str, Objective], dt: float) -> list[float]:
        """Update the trust from the last tick's steps; return ``s_k`` per level.

        ``objectives`` are this tick's rows of the tasks (their Jacobians are
        compared with the previous tick's).
        """
        if order is not self._order:
            self._order = order
            self._beta = [1.0] * len(order)
            self._mu = [1.0] * len(order)
            self._steps = self._steps_sq = None
            self._predicted = {}
            # The goal tasks and their levels: what record() keeps, once per order.
            self._goals = [
                (j, task)
                for j, level in enumerate(order)
                for task in level
                if isinstance(task, Task) and task.kind == "goal"
            ]
        disturbed: dict[int, bool] = {}  # level → whether a goal task of it was disturbed
        drift_norm = _DRIFT_NORM if _kernel_solver() else None
        for name, (j, J_last, lower, allowed) in self._predicted.items():
            obj = objectives.get(name)
            if obj is None or J_last.shape != obj.A.shape:
                continue
            # The second-order drift the lower levels' share of the step caused:
            # ½ dt (J(q⁺) − J(q)) r, the change of the Jacobian along the
            # motion applied to the lower levels' part r of the velocity.
            if drift_norm is not None:  # one compiled call for the three numpy ones
                drift = 0.5 * dt * drift_norm(obj.A, J_last, lower)
            else:
                change = (obj.A - J_last) @ lower
                drift = 0.5 * dt * math.sqrt(float(change @ change))
            disturbed[j] = disturbed.get(j, False) or drift > allowed
        beta = self._beta
        for j, hit in disturbed.items():
            b = beta[j]
            beta[j] = 0.5 * b if hit else min(1.0, 1.5 * b + 0.05)
        out, s = [], 1.0
        for b in beta:
            out.append(s)
            s *= b
        return out

    def velocity(self, solution: Solution, scales: list[float]) -> NDArray[np.float64]:
        """``Σ_k s_k Δ_k`` from the cascade's partial solutions (the finish scaled as the last).

        Also updates each level's damping factor from the direction of its own step.
        A solution of the compiled kernel gets the compiled arithmetic
        (``hqp._cascade.scaled_steps``), the numpy reference's gets this numpy
        code; the two agree to round-off (``tests/test_closed_loop.py``).
        """
        partial = solution.partial_array
        if not partial.shape[0]:
            return solution.x
        if solution.solver == _kernel_solver():
            return self._velocity_compiled(solution.x, partial, scales)
        steps = partial.copy()
        steps[1:] -= partial[:-1]  # Δ_k = x_k − x_{k−1}
        v = np.array(scales) @ steps
        v += scales[-1] * (solution.x - partial[-1])
        self._adapt_damping(steps)
        return v

    def _velocity_compiled(
        self, x: NDArray[np.float64], partial: NDArray[np.float64], scales: list[float]
    ) -> NDArray[np.float64]:
        """:meth:`velocity` in one call of the compiled kernel's ``scaled_steps``."""
        scaled_steps = _SCALED_STEPS  # set by _kernel_solver(), which named the solution's kernel
        levels = partial.shape[0]
        if len(self._mu) < levels:
            self._mu += [1.0] * (levels - len(self._mu))
        steps = np.empty_like(partial)
        v = np.empty_like(x)
        mu = scaled_steps(
            partial, x, scales, self._steps, self._mu[:levels], self.max_damping_factor, steps, v
        )
        self._mu[:levels] = mu
        self._steps, self._steps_sq = steps, None
        return v

    def _adapt_damping(self, steps: NDArray[np.float64]) -> None:
        """Levenberg–Marquardt's rule on each level's step (see the module docstring)."""
        last, last_sq = self._steps, self._steps_sq
        # ||Δ_k||² kept for the next tick, which compares its steps with these.
        sq = (steps * steps).sum(axis=1).tolist()
        self._steps, self._steps_sq = steps, sq
        if len(self._mu) < len(steps):
            self._mu += [1.0] * (len(steps) - len(self._mu))
        if last is None or last_sq is None or last.shape != steps.shape:
            return
        dots = (steps * last).sum(axis=1).tolist()
        mu = self._mu
        # A few levels: the test in Python floats costs less than six ufuncs
        # (the same IEEE products, square roots and comparisons).
        for k, (dot, s, s_last) in enumerate(zip(dots, sq, last_sq, strict=True)):
            norm = math.sqrt(s * s_last)
            if norm > 0.0 and dot < -0.5 * norm:  # the step reversed
                mu[k] = min(self.max_damping_factor, 2.0 * mu[k])
            else:
                mu[k] = max(1.0, mu[k] / 1.25)

    def record(
        self,
        order: Levels,
        state: RobotState,
        objectives: Mapping[str, Objective],
        solution: Solution | None,
        v: NDArray[np.float64],
        dt: float,
    ) -> None:
        """Keep each goal task's Jacobian and the lower levels' share of ``v`` for the next tick."""
        self._predicted = {}
        self._norms = norms = {}
        if solution is None or not solution.partial_array.shape[0] or order is not self._order:
            return
        partial = solution.partial_array
        lower = None  # v − x_j, computed once per level holding a goal task
        last_j = -1
        for j, task in self._goals:
            obj = objectives.get(task.name)
            if obj is None:
                continue
            if j != last_j:
                lower, last_j = v - partial[j], j
            if obj.error is not None:
                norm = norms[task.name] = math.sqrt(obj.error @ obj.error)
            else:
                xd = task.feedforward(state)
                e = (obj.b - (0.0 if xd is None else xd)) / task.gain
                norm = math.sqrt(float(e @ e))
            # Below the floor a goal counts as met, whatever moves below it.
            allowed = math.inf if norm <= self.floor else self.share * task.gain * dt * norm
            self._predicted[task.name] = (j, obj.A, lower, allowed)
