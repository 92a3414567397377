"""The lecture's torque-level obstacle avoidance: virtual forces and impedance, on the Panda.

The Panda holds its hand pose from rest at ``q0`` while a ball of radius
5 cm sits 5 cm from the elbow capsule (``panda_link4_0``), on the side the
elbow's self-motion moves it to; :func:`hqp.control.simulate_torque`
integrates Pinocchio's forward dynamics at 1 ms. No backend: the torque is
the lecture's closed form (:class:`hqp.control.TorqueController`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from hqp import control, robots

from .core import Parameter, Scenario, Setup, Trace, cached_robot
from .loop import trace
from .registry import register

__all__ = ["BALL_CENTRE", "ELBOW"]

ELBOW = "panda_link4_0"
#: 25 cm beside the elbow along +y (its self-motion direction at q0): 5 cm from the capsule.
BALL_CENTRE = np.array([-0.165, 0.25, 0.615])


class _TimedController(control.TorqueController):
    """A :class:`~hqp.control.TorqueController` that keeps the wall time of its last tick."""

    last_time = 0.0

    def compute(self, state: robots.RobotState, v: Any) -> control.TorqueResult:
        t0 = time.perf_counter()
        result = super().compute(state, v)
        self.last_time = time.perf_counter() - t0
        return result


def _torque(setup: Setup) -> Trace:
    panda = cached_robot("panda")
    centre = BALL_CENTRE + setup.jitter(setup["jitter"], 3)
    ball = robots.Sphere(0.05, position=centre, name="ball")
    scheme = setup["scheme"]
    repulsion = (
        None
        if scheme == "none"
        else control.ObstacleRepulsion(
            [ball], stiffness=setup["stiffness"], d_influence=setup["d_influence"]
        )
    )
    ctrl = _TimedController(
        panda, repulsion=repulsion, scheme="virtual_force" if scheme == "none" else scheme
    )
    elbow, nearest, times = [], [], []
    errors: dict[str, list[float]] = {"position": [], "orientation": [], "ball": []}

    def on_step(k: int, state: robots.RobotState, result: control.TorqueResult) -> None:
        elbow.append(state.distances([ball], bodies=[ELBOW])[0].distance)
        d = state.distances([ball])[0].distance
        nearest.append(d)
        times.append(ctrl.last_time)
        errors["position"].append(result.errors["position"])
        errors["orientation"].append(result.errors["orientation"])
        errors["ball"].append(max(0.0, -d))  # penetration depth (m)

    dt = setup["dt"]
    run = control.simulate_torque(ctrl, panda.q0, dt=dt, steps=setup["steps"], on_step=on_step)
    final = panda.state(run.q[-1])
    info = {
        "ball": (centre, 0.05),
        "d_influence": setup["d_influence"],
        "elbow_final": final.distances([ball], bodies=[ELBOW])[0].distance,
        "scheme": scheme,
    }
    return trace(
        panda,
        dt=dt,
        q=list(run.q[1:]),
        v=list(run.v[1:]),
        v_before=run.v[0],
        errors=errors,
        kinds={"position": "task", "orientation": "task", "ball": "collision"},
        min_distance=nearest,
        solve_time=times,
        series={"elbow": elbow},
        info=info,
    )


def _torque_metrics(trace: Trace) -> dict[str, float]:
    return {"elbow_distance_final": float(trace.info["elbow_final"])}


register(
    Scenario(
        name="torque_obstacle",
        title="Panda at the torque level: the hand holds its pose, a ball by the elbow; "
        "virtual forces, impedance, or no force",
        lecture="Obstacle avoidance using virtual forces; using impedance control",
        robot="panda",
        parameters=(
            Parameter(
                "scheme",
                "virtual_force",
                "'virtual_force' (τ_F = N̄ᵀ J_oᵀ F_o), 'impedance' (τ_o = J_oᵀ F_o) or 'none'",
                choices=("virtual_force", "impedance", "none"),
                grid=("virtual_force", "impedance", "none"),
            ),
            Parameter("steps", 1000, "simulation steps"),
            Parameter("dt", 1e-3, "simulation step (s)"),
            Parameter(
                "stiffness", 300.0, "k of the repulsive force F_o = k (d_influence - d) (N/m)"
            ),
            Parameter("d_influence", 0.15, "distance below which a body is pushed (m)"),
            Parameter("jitter", 0.01, "standard deviation of a seed's shift of the ball (m)"),
        ),
        perturbation="shifts the ball in 3-D, normal, sd = jitter (0.01 m)",
        execute=_torque,
        backends=(),
        extra_metrics=_torque_metrics,
    )
)
