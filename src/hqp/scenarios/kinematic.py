"""The lecture's velocity-level examples on one arm: priority swaps, α-blend, obstacle strategies.

Planar arm: ``load("planar", n=4, link_length=0.5)`` moving in the world x-y
plane; its tip follows a target down the line ``x = const`` from ``y = 0.8``
to ``y = −0.8`` m in 3 s after settling on the start for 2 s. Panda: its
hand follows a line 0.5 m along +y through a ball.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hqp import robots, tasks
from hqp.formulas import OBSTACLE_FORMULAS, ObstacleTerms
from hqp.linalg import nullspace_basis

from .core import Parameter, Scenario, Setup, Trace, cached_robot
from .loop import drive
from .registry import register

__all__ = ["ORDERS", "one_dor_scene", "planar_line"]

#: The planar arm's task masks: x-y position.
XY = np.array([True, True, False])

#: Priority orders of a tracking task and an obstacle limit, by parameter value.
ORDERS: dict[str, tuple[str, ...]] = {
    "obstacle_first": ("obstacle", "tracking"),
    "tracking_first": ("tracking", "obstacle"),
    "tracking_only": ("tracking",),
}

_JITTER = Parameter("jitter", 0.02, "standard deviation of a seed's shift of the obstacle (m)")


def _jumps(trace: Trace) -> np.ndarray:
    """``||q̇_k − q̇_{k−1}||`` per tick (rad/s), the first from the velocity before the recording."""
    return np.linalg.norm(np.diff(np.vstack([trace.v_before, trace.v]), axis=0), axis=1)


def planar_line(
    setup: Setup,
    *,
    order: Sequence[str],
    ball_at: Sequence[float],
    x: float,
    steps: int = 300,
    d_safe: float = 0.05,
    d_influence: float = 0.25,
    settle: int = 200,
    **options: Any,
) -> Trace:
    """The 4-link planar arm tracks a target moving down the line ``x`` past a ball.

    Stack: joint limits / the entries of ``order`` (``"tracking"``: the tip's
    x-y position, gain 5; ``"obstacle"``: the ball, ξ = 0.5 m/s) / posture
    (gain 0.5). ``settle`` ticks (200) settle on ``(x, 0.8)``, then the target runs to
    ``(x, −0.8)`` in ``steps`` ticks of 10 ms with its velocity fed forward.
    A seed shifts the ball in x-y by the ``jitter`` parameter.

    Series: ``distance`` (ball to arm after each tick, m), ``jump`` (rad/s).
    """
    r = cached_robot("planar", n=4, link_length=0.5)
    centre = np.asarray(ball_at, dtype=float) + setup.jitter(setup.params.get("jitter", 0.0), 3) * [
        1.0,
        1.0,
        0.0,
    ]
    ball = robots.Sphere(0.1, position=centre, name="ball")
    track = tasks.FrameTask(
        "ee", [x, 0.8, 0.0], mode="position", mask=XY, gain=5.0, name="tracking"
    )
    avoid = tasks.ObstacleLimit(
        [ball], d_safe=d_safe, d_influence=d_influence, gain=0.5, name="obstacle"
    )
    by_name = {"tracking": track, "obstacle": avoid}
    stack = tasks.Stack(
        [tasks.JointLimit(r), *[by_name[n] for n in order], tasks.PostureTask(r, r.q0, gain=0.5)]
    )
    speed = np.array([0.0, -1.6 / (steps * 0.01), 0.0])

    def before(k: int, t: float) -> None:
        track.set_target([x, 0.8 - 1.6 * k / steps, 0.0], velocity=speed)

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        return {"distance": r.state(q).distances([ball])[0].distance}

    info = {
        "ball": (centre, 0.1),
        "d_safe": d_safe,
        "d_influence": d_influence,
        "line": ((x, 0.8), (x, -0.8)),
        "order": tuple(order),
        "robot": ("planar", {"n": 4, "link_length": 0.5}),
    }
    trace = drive(
        r, stack, r.q0, setup, ticks=steps, settle=settle, before=before, after=after, info=info,
        **options,
    )  # fmt: skip
    trace.series["jump"] = _jumps(trace)
    return trace


# ---------------------------------------------------------------------- priority swap
def _priority_swap(setup: Setup) -> Trace:
    return planar_line(
        setup,
        order=ORDERS[setup["order"]],
        ball_at=[1.2, 0.0, 0.0],
        x=1.2,
        steps=setup["steps"],
        d_safe=setup["d_safe"],
        d_influence=setup["d_influence"],
        settle=setup["settle"],
    )


_ORDER = Parameter(
    "order",
    "obstacle_first",
    "priority order of the tracking task and the obstacle limit",
    choices=("obstacle_first", "tracking_first"),
    grid=("obstacle_first", "tracking_first"),
)

register(
    Scenario(
        name="priority_swap",
        title="planar arm: a target running through a ball, tracking over obstacle or the reverse",
        lecture="Priority based on null-space: primary tracking / secondary obstacle, and swapped",
        robot="planar",
        parameters=(
            _ORDER,
            Parameter("steps", 300, "ticks of 10 ms for the target's 1.6 m run"),
            Parameter("settle", 200, "ticks of 10 ms on the start of the line before it runs"),
            Parameter("d_safe", 0.05, "distance the obstacle limit keeps (m)"),
            Parameter("d_influence", 0.25, "distance below which the obstacle limit acts (m)"),
            _JITTER,
        ),
        perturbation="shifts the ball in the x-y plane, normal, sd = jitter (0.02 m)",
        execute=_priority_swap,
    )
)


# ---------------------------------------------------------------------- α-blend
def _alpha_blend(setup: Setup) -> Trace:
    return planar_line(
        setup,
        order=ORDERS["obstacle_first"],
        ball_at=[1.2, 0.0, 0.0],
        x=1.2,
        steps=setup["steps"],
        alpha=setup["alpha"],
    )


register(
    Scenario(
        name="alpha_blend",
        title="planar arm, obstacle over tracking, blended by alpha: projector (I - alpha J+J)",
        lecture="Priority based on null-space, third panel: (I - alpha J+J), primary obstacle",
        robot="planar",
        parameters=(
            Parameter(
                "alpha",
                1.0,
                "alpha of the successive backend's projectors (1: strict, 0: no priority)",
                grid=(0.0, 0.25, 0.5, 0.75, 1.0),
            ),
            Parameter("steps", 300, "ticks of 10 ms for the target's 1.6 m run"),
            _JITTER,
        ),
        perturbation="shifts the ball in the x-y plane, normal, sd = jitter (0.02 m)",
        execute=_alpha_blend,
        backends=("successive",),
    )
)


# ---------------------------------------------------------------------- priority switch
def _priority_switch(setup: Setup) -> Trace:
    """Obstacle over tracking, then at ``switch`` tracking is raised above the obstacle."""
    r = cached_robot("planar", n=4, link_length=0.5)
    steps, switch = setup["steps"], setup["switch"]
    centre = np.array([1.2, 0.0, 0.0]) + setup.jitter(setup["jitter"], 3) * [1.0, 1.0, 0.0]
    ball = robots.Sphere(0.1, position=centre, name="ball")
    track = tasks.FrameTask(
        "ee", [1.2, 0.8, 0.0], mode="position", mask=XY, gain=5.0, name="tracking"
    )
    avoid = tasks.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, name="obstacle")
    stack = tasks.Stack([tasks.JointLimit(r), avoid, track, tasks.PostureTask(r, r.q0)])

    def before(k: int, t: float) -> None:
        if k == switch:
            stack.reorder([["joint limits"], ["tracking"], ["obstacle"], ["posture"]])
        track.set_target(
            [1.2, 0.8 - 1.6 * k / steps, 0.0], velocity=[0.0, -1.6 / (steps * 0.01), 0.0]
        )

    # The switch's own window: the blend and 5 ticks after it. Later jumps are the
    # hierarchy's own (an active set changing as the arm saturates inside the ball).
    window = math.ceil(setup["blend_time"] / 0.01 - 1e-9) + 5
    info = {
        "switch": switch,
        "window": window,
        "ball": (centre, 0.1),
        "line": ((1.2, 0.8), (1.2, -0.8)),
    }
    trace = drive(
        r, stack, r.q0, setup, ticks=steps, settle=200, before=before, info=info,
        blend_time=setup["blend_time"],
    )  # fmt: skip
    trace.series["jump"] = _jumps(trace)
    return trace


def _switch_metrics(trace: Trace) -> dict[str, float]:
    switch = trace.info["switch"]
    jumps = trace.series["jump"]
    window = trace.info["window"]
    return {"jump_after_switch_max": float(jumps[switch : switch + window].max())}


register(
    Scenario(
        name="priority_switch",
        title="planar arm: the priorities swap mid-motion, at once or blended over blend_time",
        lecture="Multiple tasks: 'priority of the tasks can change during execution'",
        robot="planar",
        parameters=(
            Parameter(
                "blend_time",
                0.3,
                "duration of the controller's raised-cosine blend after the swap (s)",
                grid=(0.0, 0.3),
            ),
            Parameter("steps", 300, "ticks of 10 ms for the target's 1.6 m run"),
            Parameter("switch", 150, "tick at which tracking is raised above the obstacle"),
            _JITTER,
        ),
        perturbation="shifts the ball in the x-y plane, normal, sd = jitter (0.02 m)",
        execute=_priority_switch,
        extra_metrics=_switch_metrics,
    )
)


# ---------------------------------------------------------------------- Panda swap
def _panda_swap(setup: Setup) -> Trace:
    """The Panda's hand follows a line that runs through a ball; orientation is free."""
    r = cached_robot("panda")
    steps = setup["steps"]
    start = r.state(r.q0).position(r.ee_frame)
    centre = start + np.array([0.0, 0.25, 0.0]) + setup.jitter(setup["jitter"], 3)
    ball = robots.Sphere(0.06, position=centre, name="ball")
    track = tasks.FrameTask(r.ee_frame, start, mode="position", gain=5.0, name="tracking")
    avoid = tasks.ObstacleLimit([ball], d_safe=0.03, d_influence=0.2, gain=0.3, name="obstacle")
    by_name = {"tracking": track, "obstacle": avoid}
    stack = tasks.Stack(
        [
            tasks.JointLimit(r),
            *[by_name[n] for n in ORDERS[setup["order"]]],
            tasks.PostureTask(r, r.q0, gain=0.2),
        ]
    )
    velocity = np.array([0.0, 0.5 / (steps * 0.01), 0.0])

    def before(k: int, t: float) -> None:
        track.set_target(start + k / steps * np.array([0.0, 0.5, 0.0]), velocity=velocity)

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        return {"hand": r.state(q).position(r.ee_frame)}

    info = {
        "ball": (centre, 0.06),
        "d_safe": 0.03,
        "start": start,
        "end": start + np.array([0.0, 0.5, 0.0]),
    }
    return drive(r, stack, r.q0, setup, ticks=steps, before=before, after=after, info=info)


register(
    Scenario(
        name="priority_swap_panda",
        title="Panda: the hand's line runs through a ball, tracking over obstacle or the reverse",
        lecture="Priority based on null-space, on a 7-DoF arm (orientation left free)",
        robot="panda",
        parameters=(
            _ORDER,
            Parameter("steps", 250, "ticks of 10 ms for the hand's 0.5 m run"),
            Parameter("jitter", 0.02, "standard deviation of a seed's shift of the ball (m)"),
        ),
        perturbation="shifts the ball in 3-D, normal, sd = jitter (0.02 m)",
        execute=_panda_swap,
    )
)


# ---------------------------------------------------------------------- obstacle strategies
#: Values of ``strategy``: no obstacle entry, a stacked obstacle level, or a lecture formula.
STRATEGIES: tuple[str, ...] = ("none", "stacked", *OBSTACLE_FORMULAS)


def _strategies(setup: Setup) -> Trace:
    strategy = setup["strategy"]
    options: dict[str, Any] = {}
    if strategy in OBSTACLE_FORMULAS:
        # The formula replaces the backend's solve; the controller needs a projector backend.
        options = {"backend": "augmented", "obstacle_formula": strategy}
        options["d_m"], options["n"] = setup["d_m"], setup["n"]
    order = ORDERS["tracking_only"] if strategy == "none" else ORDERS["tracking_first"]
    trace = planar_line(setup, order=order, ball_at=[0.7, 0.1, 0.0], x=1.4, **options)
    trace.info.update(strategy=strategy, d_m=setup["d_m"], n=setup["n"])
    return trace


register(
    Scenario(
        name="obstacle_strategies",
        title="planar arm: a clear target path, links passing a ball; the velocity strategies",
        lecture="Obstacle avoidance as control problem: exact (common, redefined space), "
        "approximate, task-priority transition with λ(d)",
        robot="planar",
        parameters=(
            Parameter(
                "strategy",
                "stacked",
                "'none' (no obstacle entry), 'stacked' (an obstacle level under tracking) "
                "or one of the lecture's formulas (exact, redefined, approximate, transition)",
                choices=STRATEGIES,
                grid=STRATEGIES,
            ),
            Parameter("d_m", 0.1, "λ(d)'s d_m of the transition (m)"),
            Parameter("n", 2.0, "λ(d)'s exponent of the transition"),
            _JITTER,
        ),
        perturbation="shifts the ball in the x-y plane, normal, sd = jitter (0.02 m)",
        execute=_strategies,
        uses_backend=lambda p: p["strategy"] in ("none", "stacked"),
    )
)


def one_dor_scene() -> tuple[np.ndarray, np.ndarray, ObstacleTerms]:
    """Panda, 6-D pose task (one degree of redundancy left), a ball by the elbow.

    The ball sits along the direction the elbow moves under the self-motion,
    so the one DOR can move the elbow away from it (``J_do N ≠ 0``). One
    critical point (the elbow's capsule), as in the lecture's figures.

    Returns:
        ``(J, ẋ, terms)``: the pose task's rows ``J q̇ = ẋ`` (6, 7) and the
        obstacle limit's :class:`hqp.formulas.ObstacleTerms` (k = 1).
    """
    r = cached_robot("panda")
    q = r.q0.copy()
    state = r.state(q)
    target = state.placement(r.ee_frame)
    target.translation += np.array([0.02, -0.01, 0.01])
    ee = tasks.FrameTask(r.ee_frame, target, gain=5.0)
    rows = ee.objective(tasks.Tick(state, 0.01))
    self_motion = nullspace_basis(rows.A)[:, 0]
    elbow = state.geometry_placement("panda_link4_0").translation
    J_elbow = state.point_jacobian("panda_link4", elbow)
    direction = J_elbow @ self_motion
    centre = elbow + 0.16 * direction / np.linalg.norm(direction)
    ball = robots.Sphere(0.05, position=centre, name="ball")
    avoid = tasks.ObstacleLimit(
        [ball], d_safe=0.02, d_influence=0.3, gain=0.3, bodies=["panda_link4_0"]
    )
    terms = avoid.obstacle_terms(tasks.Tick(r.state(q), 0.01))
    return rows.A, rows.b, terms
