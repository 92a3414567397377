"""Torque-level obstacle avoidance: virtual forces push the elbow away, the hand holds its pose.

The lecture's *obstacle avoidance using virtual forces*: the Panda holds its
hand pose under an operational-space PD law while a repulsive force
``F_o = k (d_influence − d)₊ n_o`` acts on every body near a sphere placed
5 cm from the elbow. The force's torque is projected by the dynamically
consistent null space ``N̄ᵀ``, so it moves the elbow and not the hand.
Simulated with Pinocchio's forward dynamics (``simulate_torque``, 1 kHz); set
``scheme="impedance"`` to see the hand yield instead.

Run: ``python examples/torque_virtual_forces.py``
"""

from __future__ import annotations

import numpy as np

import hqp.control as control
import hqp.robots as robots


def main(duration: float = 1.0, scheme: str = "virtual_force") -> dict[str, float]:
    """Simulate ``duration`` seconds from rest; return the elbow's escape and the hand's drift."""
    robot = robots.load("panda")
    ball = robots.Sphere(0.05, position=[-0.165, 0.25, 0.615], name="ball")  # 5 cm from the elbow
    repulsion = control.ObstacleRepulsion([ball], stiffness=300.0, d_influence=0.15)
    ctrl = control.TorqueController(robot, repulsion=repulsion, scheme=scheme)  # holds the pose
    dt = 1e-3
    run = control.simulate_torque(ctrl, robot.q0, dt=dt, steps=round(duration / dt))

    def clearance(q: np.ndarray) -> float:
        return min(p.distance for p in robot.state(q).distances([ball]))

    return {
        "distance at the start (m)": clearance(run.q[0]),
        "distance at the end (m)": clearance(run.q[-1]),
        "largest hand position error (m)": max(r.errors["position"] for r in run.results),
        "largest torque (N·m)": float(max(np.abs(r.torque).max() for r in run.results)),
    }


if __name__ == "__main__":
    for scheme in ("virtual_force", "impedance"):
        figures = main(scheme=scheme)
        print(scheme + ": " + ", ".join(f"{k} {v:.3g}" for k, v in figures.items()))
