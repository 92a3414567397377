"""A humanoid reaches with one hand while its centre of mass stays over its feet.

The Unitree G1 (floating base, 35 velocities) with the lecture's stability
task as a limit: stack joint limits / both feet held / CoM inside the support
polygon (``SupportPolygonLimit``) / right-hand position / posture. The hand's
target is 0.9 m in front of it, farther than balance allows: the hand goes as
far as the CoM can follow and stops with the CoM on the polygon's margin.

Run: ``python examples/humanoid_balance.py``
"""

from __future__ import annotations

import numpy as np

import hqp.control as control
import hqp.robots as robots
import hqp.tasks as tasks


def main(duration: float = 3.0, dt: float = 0.01) -> dict[str, float]:
    """Reach for ``duration`` seconds; return balance and reach figures."""
    robot = robots.load("humanoid")
    state = robot.state(robot.q0)
    feet = [tasks.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in robot.foot_frames]
    support = tasks.SupportPolygonLimit.from_state(state, margin=0.03, gain=10.0)
    hand = robot.hand_frames[1]  # right_rubber_hand
    target = state.position(hand) + np.array([0.9, 0.0, -0.2])
    reach = tasks.FrameTask(hand, target, mode="position", gain=2.0, name="hand")
    stack = tasks.Stack([
        tasks.JointLimit(robot),
        feet,                                   # both feet in one level
        support,
        reach,
        tasks.PostureTask(robot, robot.q0, gain=1.0),
    ])  # fmt: skip
    ctrl = control.Controller(robot, stack, dt=dt)
    q = robot.q0
    start_error = float(np.linalg.norm(target - state.position(hand)))
    worst_slack, feet_error = np.inf, 0.0
    for _ in range(round(duration / dt)):
        step = ctrl.step(q)
        q = step.q
        worst_slack = min(worst_slack, float(support.slack(robot.state(q)).min()))
        feet_error = max(feet_error, *(step.errors[f] for f in robot.foot_frames))
    return {
        "hand error at start (m)": start_error,
        "hand error at the end (m)": step.errors["hand"],
        "smallest CoM slack to the margin (m)": worst_slack,  # ≥ 0 (to 1e-6): on or inside
        "largest foot error": feet_error,
    }


if __name__ == "__main__":
    for name, value in main().items():
        print(f"{name}: {value:.4g}")
