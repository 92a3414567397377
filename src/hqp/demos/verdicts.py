"""Which task is met and which gave way: the status of every stack entry, with its tolerance.

A goal task whose error is above its tolerance either still *converges*
(it gets the velocity it asks for, ``J q̇ = ẋ* + K e``, and its error
shrinks), *gave way* (the solution denies it that velocity although the
robot could give it: a higher-priority entry took the freedom), or is
*out of reach* (not even the task alone could get that velocity: the arm is
stretched or singular). The test, per task at the tick's state and the
applied ``q̇``::

    ρ       = ||J q̇ − b|| / ||b||          what the task was denied (b = ẋ* + K e)
    ρ_alone = ||J J⁺ b − b|| / ||b||        what it would be denied on its own

``ρ`` above :data:`GAVE_WAY` (averaged over a few readouts) means it did not
get its velocity; ``ρ_alone`` above it too means the robot could not have
given it. Without the rows (the torque-level scenes), a task above tolerance
whose error stops shrinking for half a second counts as given way.

Limits *hold* (violation at most their tolerance), are *active* (holding at
their bound: a pair inside the influence zone, the CoM near the polygon's
margin, a joint near its limit) or are *broken*. Regularisation tasks
(posture) are *met* or take what is left (*best effort*).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "BAD_STATES",
    "GAVE_WAY",
    "STATE_COLORS",
    "Judge",
    "Verdict",
    "denial",
    "format_figure",
    "limit_activity",
    "task_denials",
]

#: ρ above which a task counts as denied its velocity.
GAVE_WAY = 0.3

#: Badge colour (CSS) of each state.
STATE_COLORS: Mapping[str, str] = {
    "met": "#2e9e5b",
    "holds": "#2e9e5b",
    "active": "#2a7fd4",
    "converging": "#2a7fd4",
    "best effort": "#8a8f98",
    "off": "#8a8f98",
    "gave way": "#e08a00",
    "out of reach": "#e08a00",
    "broken": "#d32f2f",
}

#: States a new user should notice.
BAD_STATES = frozenset({"gave way", "out of reach", "broken"})


def format_figure(value: float, unit: str) -> str:
    """``0.036`` m -> ``"3.6 cm"``, ``0.001`` m -> ``"1.0 mm"``; other units keep three digits."""
    if not math.isfinite(value):
        return "—"
    if unit == "m":
        if abs(value) < 1e-4:
            return f"{value * 1e3:.3f} mm"
        if abs(value) < 0.01:
            return f"{value * 1e3:.1f} mm"
        if abs(value) < 1.0:
            return f"{value * 1e2:.1f} cm"
        return f"{value:.2f} m"
    return f"{value:.3g} {unit}"


@dataclass(frozen=True)
class Verdict:
    """The status of one stack entry at one readout.

    Attributes:
        name: Entry name.
        kind: ``"goal"``, ``"regularization"`` or ``"constraint"``.
        state: ``"met"``, ``"converging"``, ``"gave way"``, ``"out of reach"``,
            ``"best effort"`` (tasks); ``"holds"``, ``"active"``, ``"broken"``
            (limits); ``"off"`` (deactivated).
        figure: The task's ``||e||`` or the limit's violation.
        tolerance: Its tolerance (same unit).
        unit: The unit.
        to: For ``"gave way"``: the entries it gave way to.
        detail: Extra text (a distance and ``d_safe``, ...).
    """

    name: str
    kind: str
    state: str
    figure: float
    tolerance: float
    unit: str
    to: tuple[str, ...] = ()
    detail: str = ""

    @property
    def bad(self) -> bool:
        """Whether the state is one to notice (gave way, out of reach, broken)."""
        return self.state in BAD_STATES

    @property
    def color(self) -> str:
        """Badge colour (CSS hex)."""
        return STATE_COLORS.get(self.state, "#8a8f98")

    @property
    def symbol(self) -> str:
        """✓ for a good state, ✗ for a bad one, · otherwise."""
        if self.bad:
            return "✗"
        return "✓" if self.state in ("met", "holds", "active") else "·"

    def describe(self) -> str:
        """One line, e.g. ``"tracking: gave way to obstacles, ‖e‖ 3.6 cm (met ≤ 1.0 cm)"``."""
        figure = format_figure(self.figure, self.unit)
        tol = format_figure(self.tolerance, self.unit)
        if self.kind == "constraint":
            what = f"violation {figure} (tolerance {tol})"
        else:
            what = f"‖e‖ {figure} (met ≤ {tol})"
        state = self.state + (f" to {', '.join(self.to)}" if self.to else "")
        detail = f"; {self.detail}" if self.detail else ""
        return f"{self.name}: {state}, {what}{detail}"


class Judge:
    """Turns per-tick figures into :class:`Verdict` s (one judge per controller).

    Args:
        window: Seconds over which an error that stops shrinking counts as
            given way (only without rows, see the module docstring).
        smoothing: Readouts over which ``ρ`` is averaged.
    """

    def __init__(self, *, window: float = 0.5, smoothing: int = 3) -> None:
        self.window = window
        self._errors: dict[str, deque[tuple[float, float]]] = {}
        self._rho: dict[str, deque[tuple[float, float]]] = {}
        self._smoothing = smoothing
        self._moved: dict[str, float] = {}

    def reset(self) -> None:
        """Forget everything (reset, scene switch)."""
        self._errors.clear()
        self._rho.clear()
        self._moved.clear()

    def target_moved(self, name: str, t: float) -> None:
        """Task ``name``'s target moved at ``t``: its lag is not "gave way" for a while."""
        self._moved[name] = t
        self._errors.pop(name, None)

    def observe(self, t: float, errors: Mapping[str, float]) -> None:
        """Record one tick's figures (``StepResult.errors``) at time ``t`` (s)."""
        for name, e in errors.items():
            history = self._errors.setdefault(name, deque())
            history.append((t, float(e)))
            while history and history[0][0] < t - self.window:
                history.popleft()

    def observe_rows(self, rho: Mapping[str, tuple[float, float]]) -> None:
        """Record ``(ρ, ρ_alone)`` per goal task for this readout (see the module docstring)."""
        for name, pair in rho.items():
            history = self._rho.setdefault(name, deque(maxlen=self._smoothing))
            history.append(pair)

    def _stalled(self, name: str, t: float) -> bool:
        history = self._errors.get(name)
        if not history:
            return False
        oldest_t, oldest = history[0]
        _, now = history[-1]
        if t - oldest_t < 0.9 * self.window:
            return False
        return (oldest - now) < max(0.05 * oldest, 1e-4)

    def verdicts(
        self,
        t: float,
        entries: Sequence[object],
        errors: Mapping[str, float],
        *,
        active: Mapping[str, bool] | None = None,
        details: Mapping[str, str] | None = None,
        order: Sequence[Sequence[str]] = (),
        formula: bool = False,
        inactive: Iterable[str] = (),
    ) -> list[Verdict]:
        """The verdict of every entry.

        Args:
            t: Time of the readout (s).
            entries: :class:`hqp.demos.scene.Entry` objects, in priority order.
            errors: The last step's figures.
            active: Limit name -> whether it holds at its bound.
            details: Entry name -> extra text.
            order: The order in force (entry names per level), to name what a
                task gave way to.
            formula: A lecture obstacle formula is in force: the order does not
                apply, so a task that gave way names every active limit.
            inactive: Entries switched off.
        """
        active = active or {}
        details = details or {}
        off = set(inactive)
        level_of = {} if formula else {n: i for i, level in enumerate(order) for n in level}
        out = []
        for entry in entries:
            name, kind = entry.name, entry.kind  # type: ignore[attr-defined]
            tol, unit = entry.tolerance, entry.unit  # type: ignore[attr-defined]
            figure = float(errors.get(name, math.nan))
            to: tuple[str, ...] = ()
            if name in off:
                state = "off"
            elif kind == "constraint":
                if figure > tol:
                    state = "broken"
                else:
                    state = "active" if active.get(name) else "holds"
            elif not math.isfinite(figure):
                state = "converging"
            elif figure <= tol:
                state = "met"
            elif kind != "goal":
                state = "best effort"
            else:
                state = self._goal_state(name, t)
                if state == "gave way":
                    to = self._gave_way_to(name, level_of, active, errors, entries)
            out.append(Verdict(name, kind, state, figure, tol, unit, to, details.get(name, "")))
        return out

    def _goal_state(self, name: str, t: float) -> str:
        rho = self._rho.get(name)
        if rho:
            denied = float(np.mean([r for r, _ in rho]))
            alone = float(np.mean([a for _, a in rho]))
            if denied <= GAVE_WAY:
                return "converging"
            return "out of reach" if alone > GAVE_WAY else "gave way"
        moved = self._moved.get(name)
        if moved is not None and t - moved < self.window:
            return "converging"
        return "gave way" if self._stalled(name, t) else "converging"

    @staticmethod
    def _gave_way_to(
        name: str,
        level_of: Mapping[str, int],
        active: Mapping[str, bool],
        errors: Mapping[str, float],
        entries: Sequence[object],
    ) -> tuple[str, ...]:
        mine = level_of.get(name)
        above = [
            e
            for e in entries
            if mine is None or level_of.get(e.name, math.inf) < mine  # type: ignore[attr-defined]
        ]
        limits = tuple(
            e.name  # type: ignore[attr-defined]
            for e in above
            if e.kind == "constraint" and active.get(e.name)  # type: ignore[attr-defined]
        )
        if limits:
            return limits
        return tuple(
            e.name  # type: ignore[attr-defined]
            for e in above
            if e.kind == "goal" and e.name != name  # type: ignore[attr-defined]
        )


def limit_activity(
    items: Iterable[object], robot: Any, state: Any
) -> tuple[dict[str, bool], dict[str, str]]:
    """Which limits hold at their bound at ``state``, and a detail text for each.

    Active: a collision pair inside the influence zone; the CoM within 1 cm of
    the support polygon's margin; a joint within 0.02 rad (m) of a limit.
    """
    from hqp.tasks import CollisionLimit, JointLimit, SupportPolygonLimit

    active: dict[str, bool] = {}
    details: dict[str, str] = {}
    for item in items:
        if isinstance(item, CollisionLimit):
            d = item.min_distance(state)
            active[item.name] = math.isfinite(d)
            shown = "none within d_influence" if not math.isfinite(d) else format_figure(d, "m")
            details[item.name] = f"closest {shown} (d_safe {format_figure(item.d_safe, 'm')})"
        elif isinstance(item, SupportPolygonLimit):
            slack = float(np.min(item.slack(state)))
            active[item.name] = slack < 0.01
            where = "inside" if slack >= 0 else "outside"
            details[item.name] = f"CoM {format_figure(abs(slack), 'm')} {where} the margin"
        elif isinstance(item, JointLimit):
            idx = robot.joint_position_indices[robot.joint_position_bounded]
            q = state.q[idx]
            near = np.minimum(q - robot.position_lower[idx], robot.position_upper[idx] - q) < 0.02
            active[item.name] = bool(near.any())
            if near.any():
                details[item.name] = f"{int(near.sum())} joint(s) at a limit"
    return active, details


def task_denials(
    levels: Iterable[Iterable[object]], state: Any, dt: float, v: np.ndarray
) -> dict[str, tuple[float, float]]:
    """``(ρ, ρ_alone)`` of every goal task of ``levels`` for the joint velocity ``v``."""
    from hqp.tasks import Task, Tick

    tick = Tick(state, dt, None)
    out = {}
    for level in levels:
        for item in level:
            if isinstance(item, Task) and item.kind == "goal":
                rows = item.objective(tick)
                out[item.name] = denial(rows.A, rows.b, v)
    return out


def denial(
    J: np.ndarray, b: np.ndarray, v: np.ndarray, *, damping: float = 0.05
) -> tuple[float, float]:
    """``(ρ, ρ_alone)`` of one task's rows (see the module docstring); ``(0, 0)`` if ``b = 0``.

    ``ρ_alone`` uses the damped inverse ``Jᵀ(JJᵀ + λ²I)⁻¹``: a direction the arm
    can move in only by a near-singular configuration (stretched towards a target
    out of reach) counts as one it cannot give, as a damped controller would.

    Args:
        J: The task's rows (m, nv).
        b: Its desired velocity ``ẋ* + K e`` (m,).
        v: The joint velocity applied (nv,).
        damping: λ of the damped inverse.
    """
    norm = float(np.linalg.norm(b))
    if norm < 1e-9:
        return 0.0, 0.0
    rho = float(np.linalg.norm(J @ v - b)) / norm
    U, s, _ = np.linalg.svd(J, full_matrices=False)
    gain = s**2 / (s**2 + damping**2)  # J J_λ⁺ = U diag(σ²/(σ² + λ²)) Uᵀ
    c = U.T @ b
    alone = float(np.sqrt(np.sum(((1.0 - gain) * c) ** 2) + max(norm**2 - float(c @ c), 0.0)))
    return rho, alone / norm
