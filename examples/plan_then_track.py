"""Plan off-line in configuration space, then track the plan with the velocity controller.

The lecture's two strategies together, on its 2-link planar arm: off-line, the
free space ES on a grid (``hqp.planning.free_space``) and a wavefront path
from A to B (``plan_path``: a potential field without local minima, here going
the other way round through ±π); on-line, a ``Controller`` whose posture
target slides along the path, with an ``ObstacleLimit`` above it for whatever
the plan did not know. The same controller with the posture target fixed at
B would stall in front of the ball (a local minimum of attraction and
repulsion).

Run: ``python examples/plan_then_track.py``
"""

from __future__ import annotations

import math

import numpy as np

import hqp.control as control
import hqp.planning as planning
import hqp.robots as robots
import hqp.tasks as tasks


def main(duration: float = 8.0, resolution: int = 64, dt: float = 0.01) -> dict[str, float]:
    """Plan, then track for ``duration`` seconds; return the plan and the tracking figures."""
    arm = robots.load("planar", n=2)  # links 0.5 m, no joint stops within ±π
    ball = robots.Sphere(0.1, position=[0.3, 0.0, 0.0], name="ball")
    a, b = np.array([-1.2, 0.5]), np.array([1.2, -0.5])  # rad
    space = planning.free_space(arm, [ball], resolution=resolution, clearance=0.06)
    path = planning.plan_path(space, a, b)
    if not path.found:
        raise RuntimeError(path.reason)

    posture = tasks.PostureTask(arm, a, gain=2.0, name="posture")
    avoid = tasks.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, gain=0.5)
    ctrl = control.Controller(arm, tasks.Stack([avoid, posture]), dt=dt)
    q, closest = a.copy(), math.inf
    for k in range(round(duration / dt)):
        posture.set_target(path.point_at(1.0 * k * dt))  # the target moves along it at 1 rad/s
        q = ctrl.step(q).q
        closest = min(closest, arm.state(q).distances([ball])[0].distance)
    wrapped = (q - b + math.pi) % (2 * math.pi) - math.pi  # B modulo 2π
    return {
        "free fraction": space.free_fraction,
        "path length (rad)": path.length,
        "error to B (rad)": float(np.linalg.norm(wrapped)),
        "closest distance (m)": closest,
    }


if __name__ == "__main__":
    for name, value in main().items():
        print(f"{name}: {value:.4g}")
