"""The lecture's stability examples: CoM and tracking, the skiing robot, a quadruped's swing foot.

Stability is the centre of mass's ground projection inside the support
polygon (:class:`hqp.tasks.SupportPolygonLimit`, with a margin); the
``past_margin`` series is how far past that margin the CoM is after each
tick (m, ≤ 0 inside).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from hqp import tasks

from .core import Parameter, Scenario, Setup, Trace, cached_robot
from .loop import drive
from .registry import register

__all__ = ["inside_polygon"]


def inside_polygon(
    polygon: np.ndarray, points: np.ndarray, *, tolerance: float = 1e-9
) -> np.ndarray:
    """Whether each x-y point (k, 2) is in the convex CCW ``polygon`` (m, 2), to ``tolerance``."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, polygon)
    return np.all(np.atleast_2d(points) @ normals.T <= offsets + tolerance, axis=1)


# ---------------------------------------------------------------------- CoM + tracking
def _com_tracking(setup: Setup) -> Trace:
    """The humanoid's hand reaches far outside balance; feet held, support polygon kept."""
    r = cached_robot("humanoid")
    state = r.state(r.q0)
    feet = [tasks.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = tasks.SupportPolygonLimit.from_state(state, margin=0.03, gain=10.0)
    hand = r.hand_frames[0]
    reach = state.position(hand) + np.array([0.9, 0.0, -0.2]) + setup.jitter(setup["jitter"], 3)
    start_error = float(np.linalg.norm(state.position(hand) - reach))
    hand_task = tasks.FrameTask(hand, reach, mode="position", gain=2.0, name="hand")
    posture = tasks.PostureTask(r, r.q0, gain=1.0)
    middle: list[Any] = {
        "com_first": [support, hand_task],
        "tracking_first": [hand_task, support],
        "one_level": [[support, hand_task]],
    }[setup["order"]]
    stack = tasks.Stack([tasks.JointLimit(r), feet, *middle, posture])

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        s = r.state(q)
        return {"com": s.com, "past_margin": (-support.slack(s)).max(), "hand": s.position(hand)}

    info = {
        "polygon": support.vertices.copy(),
        "margin": support.margin,
        "reach": reach,
        "start_error": start_error,
        "hand_start": state.position(hand),
        "com_start": state.com.copy(),
    }
    return drive(r, stack, r.q0, setup, ticks=setup["steps"], after=after, info=info)


register(
    Scenario(
        name="com_tracking",
        title="humanoid: a hand reaching too far, with balance first, tracking first or one level",
        lecture="Example: Stability (CoM) and tracking, three panels",
        robot="humanoid",
        parameters=(
            Parameter(
                "order",
                "com_first",
                "'com_first' (support polygon over the hand), 'tracking_first' or "
                "'one_level' (both in one level: the extended Jacobian's compromise)",
                choices=("tracking_first", "com_first", "one_level"),
                grid=("tracking_first", "com_first", "one_level"),
            ),
            Parameter("steps", 300, "ticks of 10 ms"),
            Parameter(
                "jitter", 0.05, "standard deviation of a seed's shift of the hand target (m)"
            ),
        ),
        perturbation="shifts the hand's target in 3-D, normal, sd = jitter (0.05 m)",
        execute=_com_tracking,
    )
)


# ---------------------------------------------------------------------- skiing
def _skiing(setup: Setup) -> Trace:
    """The lecture's skiing robot, standing: feet on the skis, a periodic inclination.

    The inclination is the angle of the feet-to-CoM line in the y-z plane; its
    target ``θ(t) = A(t) sin(2πt / period)`` grows in amplitude from 0.04 to
    0.25 rad (plus a seed's shift), past what the support polygon allows.
    Stack: limits / skis / stability (support polygon) / inclination (CoM
    ground projection) / posture, or with the two middle tasks swapped.

    Series: ``theta`` (commanded, rad), ``reached`` (rad), ``past_margin`` (m),
    ``feet`` (the skis' largest error, m and rad).
    """
    r = cached_robot("humanoid")
    period, duration = setup["period"], setup["duration"]
    growth = 0.21 + float(setup.jitter(setup["jitter"]))  # rad over the run
    state = r.state(r.q0)
    skis = [tasks.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = tasks.SupportPolygonLimit.from_state(state, margin=0.02, gain=10.0)
    feet_mid = np.mean([state.position(f) for f in r.foot_frames], axis=0)
    c0 = state.com.copy()
    height = c0[2] - feet_mid[2]
    inclination = tasks.ComTask(c0, axes="xy", gain=10.0, name="inclination")
    stability_first = setup["order"] == "stability_first"
    middle = [support, inclination] if stability_first else [inclination, support]
    stack = tasks.Stack([tasks.JointLimit(r), skis, *middle, tasks.PostureTask(r, r.q0, gain=1.0)])
    thetas: list[float] = []

    def before(k: int, t: float) -> None:
        amplitude = 0.04 + growth * t / duration
        theta = amplitude * np.sin(2 * np.pi * t / period)
        thetas.append(theta)
        inclination.set_target(c0 + np.array([0.0, height * np.tan(theta), 0.0]))

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        s = r.state(q)
        return {
            "theta": thetas[k],
            "reached": np.arctan2(s.com[1] - feet_mid[1], s.com[2] - feet_mid[2]),
            "past_margin": (-support.slack(s)).max(),
            "feet": max(step.errors[f] for f in r.foot_frames),
        }

    edge = support.vertices[:, 1].max() - support.margin
    info = {"limit": float(np.arctan2(edge, height)), "height": height, "period": period}
    return drive(
        r, stack, r.q0, setup, ticks=round(duration / 0.01), before=before, after=after, info=info
    )


def _skiing_metrics(trace: Trace) -> dict[str, float]:
    return {
        "lean_max": float(np.abs(trace.series["reached"]).max()),
        "lean_limit": trace.info["limit"],
        "past_margin_max": float(trace.series["past_margin"].max()),
    }


register(
    Scenario(
        name="skiing",
        title="humanoid on skis: a periodic lean of growing amplitude, balance first or lean first",
        lecture="Example: Skiing robot (stability / path / posture), a lean of growing amplitude",
        robot="humanoid",
        parameters=(
            Parameter(
                "order",
                "stability_first",
                "'stability_first' (support polygon over the inclination) or 'tracking_first'",
                choices=("stability_first", "tracking_first"),
                grid=("stability_first", "tracking_first"),
            ),
            Parameter("period", 4.0, "period of the commanded inclination (s)"),
            Parameter("duration", 12.0, "length of the run (s)"),
            Parameter(
                "jitter", 0.02, "standard deviation of a seed's change of the final amplitude (rad)"
            ),
        ),
        perturbation="changes the final amplitude 0.25 rad, normal, sd = jitter (0.02 rad)",
        execute=_skiing,
        extra_metrics=_skiing_metrics,
    )
)


# ---------------------------------------------------------------------- legged robot
def _quadruped(setup: Setup) -> Trace:
    """A quadruped lifts its front-left foot: the support polygon shrinks to the stance triangle.

    Stack: joint limits / the three stance feet (positions) / support polygon
    of the stance feet (margin) / the swing foot / posture + trunk
    orientation; ``swing_first`` swaps the middle two, ``no_support`` drops
    the polygon (the lecture's "without reflexive behaviour"). The swing
    foot rises ``lift`` and moves ``stride`` forward over ``swing_time``
    (raised cosine, velocity fed forward), then holds.
    """
    r = cached_robot(setup["robot"])
    state = r.state(r.q0)
    swing, *stance = r.foot_frames
    held = [
        tasks.FrameTask(f, state.position(f), mode="position", gain=5.0, name=f) for f in stance
    ]
    points = state.contact_positions()[1:, :2]  # foot_frames order: the swing foot first
    triangle = points[ConvexHull(points).vertices]  # counter-clockwise
    support = tasks.SupportPolygonLimit(triangle, margin=setup["margin"], gain=10.0)
    start = state.position(swing)
    swing_task = tasks.FrameTask(swing, start, mode="position", gain=5.0, name="swing foot")
    trunk = tasks.FrameTask(
        "root_joint", state.placement("root_joint"), mode="orientation", gain=2.0, name="trunk"
    )
    rest = [tasks.PostureTask(r, r.q0, gain=1.0), trunk]
    order = setup["order"]
    middle: list[Any] = {
        "support_first": [support, swing_task],
        "swing_first": [swing_task, support],
        "no_support": [swing_task],
    }[order]
    stack = tasks.Stack([tasks.JointLimit(r), held, *middle, rest])
    motion = np.array([setup["stride"], 0.0, setup["lift"]]) + setup.jitter(setup["jitter"], 3)
    swing_time = setup["swing_time"]

    def before(k: int, t: float) -> None:
        s = min(t / swing_time, 1.0)
        rate = 0.5 * np.pi / swing_time * np.sin(np.pi * s) if s < 1.0 else 0.0
        swing_task.set_target(
            start + (0.5 - 0.5 * np.cos(np.pi * s)) * motion, velocity=rate * motion
        )

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        s = r.state(q)
        return {
            "com": s.com,
            "past_margin": (-support.slack(s)).max(),
            "swing": s.position(swing),
        }

    info = {
        "polygon": triangle,
        "feet": state.contact_positions(),
        "margin": support.margin,
        "swing_target": start + motion,
        "com_start": state.com.copy(),
    }
    return drive(r, stack, r.q0, setup, ticks=setup["steps"], after=after, before=before, info=info)


def _quadruped_metrics(trace: Trace) -> dict[str, float]:
    past = trace.series["past_margin"]
    return {
        "past_margin_max": float(past.max()),
        "past_margin_final": float(past[-1]),
    }


register(
    Scenario(
        name="quadruped",
        title="quadruped: a swing foot lifts; the CoM kept over the stance triangle, or not",
        lecture="Example: Stability of the legged robot (with and without reflexive behaviour)",
        robot="solo12",
        parameters=(
            Parameter(
                "order",
                "support_first",
                "'support_first', 'swing_first' or 'no_support' (no polygon: no reflex)",
                choices=("support_first", "swing_first", "no_support"),
                grid=("support_first", "swing_first", "no_support"),
            ),
            Parameter("robot", "solo12", "the quadruped", choices=("solo12", "go1")),
            Parameter("lift", 0.06, "how high the swing foot rises (m)"),
            Parameter("stride", 0.08, "how far forward the swing foot moves (m)"),
            Parameter("swing_time", 1.0, "duration of the swing (s)"),
            Parameter("margin", 0.02, "distance the CoM keeps inside the stance triangle (m)"),
            Parameter("steps", 200, "ticks of 10 ms"),
            Parameter(
                "jitter", 0.01, "standard deviation of a seed's change of the foot's motion (m)"
            ),
        ),
        perturbation="changes the swing foot's motion in 3-D, normal, sd = jitter (0.01 m)",
        execute=_quadruped,
        extra_metrics=_quadruped_metrics,
    )
)
