"""Two arms, master and slave: the slave keeps its pose relative to the master's hand.

Two Pandas facing each other (``load("dual_panda")``, 14 velocities). The
master's hand (right) follows a target moving up at 0.15 m/s; the slave's
hand (left) holds its pose in the master's hand frame through a
``RelativeFrameTask``, as two hands holding one object. Self-collision
avoidance comes first, as in the lecture ("by all means").

Run: ``python examples/dual_arm.py``
"""

from __future__ import annotations

import numpy as np

import hqp.control as control
import hqp.robots as robots
import hqp.tasks as tasks

MASTER, SLAVE = "right_panda_hand_tcp", "left_panda_hand_tcp"


def main(duration: float = 2.0, dt: float = 0.01) -> dict[str, float]:
    """Raise the master's hand for ``duration`` seconds; return how well the slave followed."""
    robot = robots.load("dual_panda", spacing=1.0)
    state = robot.state(robot.q0)
    p0 = state.position(MASTER)
    offset = state.placement(MASTER).actInv(state.placement(SLAVE))  # master_T_slave
    master = tasks.FrameTask(MASTER, p0, mode="position", gain=5.0, name="master")
    slave = tasks.RelativeFrameTask(SLAVE, MASTER, offset, gain=5.0, name="slave")
    collisions = tasks.SelfCollisionLimit(d_safe=0.03)
    stack = tasks.Stack([
        tasks.JointLimit(robot),
        collisions,
        master,
        slave,
        tasks.PostureTask(robot, robot.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(robot, stack, dt=dt)
    velocity = np.array([0.0, 0.0, 0.15])
    q, slave_error, closest = robot.q0, 0.0, np.inf
    for k in range(round(duration / dt)):
        master.set_target(p0 + velocity * dt * k, velocity=velocity)
        step = ctrl.step(q)
        q = step.q
        slave_error = max(slave_error, step.errors["slave"])
        closest = min(closest, step.min_distance)
    final = robot.state(q)
    relative = final.placement(MASTER).actInv(final.placement(SLAVE))
    return {
        "master raised (m)": float(final.position(MASTER)[2] - p0[2]),
        "largest slave error": slave_error,  # ||log6|| of the relative pose (m, rad)
        "relative position drift (m)": float(
            np.linalg.norm(relative.translation - offset.translation)
        ),
        "closest self pair (m)": closest,
    }


if __name__ == "__main__":
    for name, value in main().items():
        print(f"{name}: {value:.4g}")
