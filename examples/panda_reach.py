"""The Panda reaches a target while a sphere crosses its path (a moving obstacle).

Shows a velocity-level stack (joint limits / obstacles / hand position /
posture), ``hqp.control.Controller`` at 100 Hz, and an obstacle that moves:
``Sphere.set_pose(pose, velocity=...)`` every tick, so the collision dampers
carry the lecture's ``n_oᵀ v_o`` term and the arm gets out of the sphere's way
instead of only not approaching it. A second, still sphere sits beside the
path. Prints the smallest distance (it never falls below ``d_safe``) and the
hand's final error.

Run: ``python examples/panda_reach.py``
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp.control as control
import hqp.robots as robots
import hqp.tasks as tasks

D_SAFE = 0.03  # m


def main(duration: float = 5.0, dt: float = 0.01) -> dict[str, float]:
    """Run the reach for ``duration`` seconds; return the figures it reached."""
    robot = robots.load("panda")
    start = robot.state(robot.q0).position(robot.ee_frame)
    goal = start + np.array([0.0, 0.35, -0.1])
    # The moving sphere crosses the straight line from start to goal at 0.2 m/s.
    crossing = robots.Sphere(0.05, position=start + np.array([-0.45, 0.18, -0.05]), name="crossing")
    still = robots.Sphere(0.06, position=start + np.array([0.1, 0.35, 0.12]), name="still")
    hand = tasks.FrameTask(robot.ee_frame, goal, mode="position", gain=3.0, name="hand")
    stack = tasks.Stack([
        tasks.JointLimit(robot),
        tasks.ObstacleLimit([crossing, still], d_safe=D_SAFE, d_influence=0.2, gain=0.3),
        hand,
        tasks.PostureTask(robot, robot.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(robot, stack, dt=dt)
    velocity = np.array([0.2, 0.0, 0.0])
    q, closest = robot.q0, np.inf
    for _ in range(round(duration / dt)):
        position = crossing.position + velocity * dt
        crossing.set_pose(pin.SE3(np.eye(3), position), velocity=velocity)
        step = ctrl.step(q)
        q = step.q
        closest = min(closest, step.min_distance)
    return {
        "closest distance (m)": closest,
        "hand error (m)": step.errors["hand"],
        "within limits": float(robot.within_limits(q)),
    }


if __name__ == "__main__":
    for name, value in main().items():
        print(f"{name}: {value:.4g}")
