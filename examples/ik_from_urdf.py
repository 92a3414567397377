"""Inverse kinematics with restarts on a robot loaded from a URDF that no preset wraps.

``hqp.robots.from_urdf`` on example-robot-data's UR10 (``ur_description``,
found with ``hqp.robots.example_robot_data_share()``) with every default: no
SRDF, so the end effector is the tip of the longest chain (``tool0``) and
``q0`` a non-singular mid-range posture (both logged to the ``"hqp"``
logger). Then ``hqp.control.inverse_kinematics`` reaches poses of random
configurations from ``q0``; a run that stalls in a local minimum (a UR arm's
joints turn ±2π, so many targets have several solutions, some far from
``q0``) is retried from random configurations (``restarts``, seeded by ``rng``).

Run: ``python examples/ik_from_urdf.py``
"""

from __future__ import annotations

import logging

import numpy as np

import hqp.control as control
import hqp.robots as robots
import hqp.tasks as tasks

URDF = "example-robot-data/robots/ur_description/urdf/ur10_robot.urdf"


def main(targets: int = 6, restarts: int = 5, seed: int = 1) -> dict[str, float]:
    """Solve ``targets`` random reachable poses; return how many converged, in how many runs."""
    robot = robots.from_urdf(robots.example_robot_data_share() / URDF)
    rng = np.random.default_rng(seed)
    converged = attempts = iterations = 0
    worst = 0.0
    for _ in range(targets):
        target = robot.state(robot.random_configuration(rng)).placement(robot.ee_frame)
        stack = tasks.Stack([tasks.FrameTask(robot.ee_frame, target, name="tool")])
        result = control.inverse_kinematics(robot, stack, robot.q0, restarts=restarts, rng=rng)
        converged += result.converged
        attempts += result.attempts
        iterations += result.iterations
        worst = max(worst, result.errors["tool"])
    return {
        "targets": targets,
        "converged": converged,
        "runs (1 + restarts used)": attempts,
        "mean iterations of the returned run": iterations / targets,
        "largest pose error (m, rad)": worst,
    }


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")  # from_urdf's choices
    for name, value in main().items():
        print(f"{name}: {value:.4g}")
