"""The lecture's priority swap on the planar arm: tracking vs obstacle avoidance.

A 4-link planar arm tracks a target that moves down a line straight through a
ball. With the obstacle above the tracking task the arm keeps ``d_safe`` and
gives up the target; with tracking above the obstacle it follows the target
through the ball. The same stack runs both ways; only the order changes
(``Stack.reorder``), which a ``Controller`` blends over ``blend_time``.

Run: ``python examples/priority_swap.py``
"""

from __future__ import annotations

import numpy as np

import hqp.control as control
import hqp.robots as robots
import hqp.tasks as tasks

XY = np.array([True, True, False])  # the arm moves in the world x-y plane
D_SAFE = 0.05  # m


def run(first: str, duration: float = 3.0, dt: float = 0.01) -> dict[str, float]:
    """One run with ``first`` ("obstacle" or "tracking") above the other."""
    arm = robots.load("planar", n=4, link_length=0.5)
    ball = robots.Sphere(0.1, position=[1.2, 0.0, 0.0], name="ball")
    track = tasks.FrameTask("ee", [1.2, 0.8, 0.0], mode="position", mask=XY, gain=5.0,
                            name="tracking")  # fmt: skip
    avoid = tasks.ObstacleLimit([ball], d_safe=D_SAFE, d_influence=0.25, gain=0.5, name="obstacle")
    stack = tasks.Stack(
        [tasks.JointLimit(arm), avoid, track, tasks.PostureTask(arm, arm.q0, gain=0.5)]
    )
    second = "tracking" if first == "obstacle" else "obstacle"
    stack.reorder([["joint limits"], [first], [second], ["posture"]])
    ctrl = control.Controller(arm, stack, dt=dt)
    q = arm.q0
    for _ in range(200):  # settle on the start of the line
        q = ctrl.step(q).q
    steps = round(duration / dt)
    speed = np.array([0.0, -1.6 / duration, 0.0])  # 1.6 m down the line x = 1.2 m
    closest, worst = np.inf, 0.0
    for k in range(steps):
        track.set_target([1.2, 0.8 - 1.6 * k / steps, 0.0], velocity=speed)
        step = ctrl.step(q)
        q = step.q
        closest = min(closest, arm.state(q).distances([ball])[0].distance)
        worst = max(worst, step.errors["tracking"])
    return {"smallest distance (m)": closest, "largest tracking error (m)": worst}


def main(duration: float = 3.0) -> dict[str, dict[str, float]]:
    """Both orders; the target crosses the ball in ``duration`` seconds."""
    return {f"{first} first": run(first, duration) for first in ("obstacle", "tracking")}


if __name__ == "__main__":
    for order, figures in main().items():
        print(order + ": " + ", ".join(f"{k} {v:.4f}" for k, v in figures.items()))
