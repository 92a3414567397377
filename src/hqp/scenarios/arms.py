"""Lecture two-arm examples on ``dual_panda``: a clap (self-collision first or last), master/slave.

The right arm's hand is the master, the left arm's the slave
(``right_panda_hand_tcp``, ``left_panda_hand_tcp``); the bases are 1 m apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hqp import tasks

from .core import Parameter, Scenario, Setup, Trace, cached_robot
from .loop import drive
from .registry import register

__all__ = ["MASTER", "SLAVE"]

MASTER, SLAVE = "right_panda_hand_tcp", "left_panda_hand_tcp"

_CLAP_ORDERS = {
    "self_collision_first": ("self collision", "master", "slave"),
    "self_collision_last": ("master", "slave", "self collision"),
}


def _two_arms(setup: Setup) -> Trace:
    """The master's hand is driven 0.45 m along +y, into the slave's hand, in ``steps`` ticks."""
    r = cached_robot("dual_panda", spacing=1.0)
    steps = setup["steps"]
    state = r.state(r.q0)
    p_master, p_slave = state.position(MASTER), state.position(SLAVE)
    by_name = {
        "master": tasks.FrameTask(MASTER, p_master, mode="position", gain=5.0, name="master"),
        "slave": tasks.FrameTask(SLAVE, p_slave, mode="position", gain=5.0, name="slave"),
        "self collision": tasks.SelfCollisionLimit(d_safe=0.05, d_influence=0.2, gain=0.5),
    }
    stack = tasks.Stack(
        [
            tasks.JointLimit(r),
            *[by_name[n] for n in _CLAP_ORDERS[setup["order"]]],
            tasks.PostureTask(r, r.q0, gain=0.5),
        ]
    )
    travel = np.array([0.0, 0.45, 0.0]) + setup.jitter(setup["jitter"], 3)
    velocity = travel / (steps * 0.01)

    def before(k: int, t: float) -> None:
        by_name["master"].set_target(p_master + velocity * 0.01 * k, velocity=velocity)

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        s = r.state(q)
        return {"master": s.position(MASTER), "slave": s.position(SLAVE)}

    info = {"d_safe": 0.05, "master_start": p_master, "slave_start": p_slave, "travel": travel}
    return drive(r, stack, r.q0, setup, ticks=steps, before=before, after=after, info=info)


register(
    Scenario(
        name="two_arms",
        title="two Pandas: the master's hand driven into the slave's, self-collision first or last",
        lecture="Examples: multi-arm self-collision avoidance ('prevent collision by all means')",
        robot="dual_panda",
        parameters=(
            Parameter(
                "order",
                "self_collision_first",
                "'self_collision_first' (over both hands) or 'self_collision_last'",
                choices=tuple(_CLAP_ORDERS),
                grid=tuple(_CLAP_ORDERS),
            ),
            Parameter("steps", 300, "ticks of 10 ms for the master's 0.45 m run"),
            Parameter(
                "jitter", 0.03, "standard deviation of a seed's change of the master's run (m)"
            ),
        ),
        perturbation="changes the master's 0.45 m run in 3-D, normal, sd = jitter (0.03 m)",
        execute=_two_arms,
    )
)


def _master_slave(setup: Setup) -> Trace:
    """The master rises at ``speed``; the slave keeps its pose relative to the master's hand."""
    r = cached_robot("dual_panda", spacing=1.0)
    state = r.state(r.q0)
    p0 = state.position(MASTER)
    offset = state.placement(MASTER).actInv(state.placement(SLAVE))  # master_T_slave
    master_task = tasks.FrameTask(MASTER, p0, mode="position", gain=5.0, name="master")
    slave_task = tasks.RelativeFrameTask(SLAVE, MASTER, offset, gain=5.0, name="slave")
    stack = tasks.Stack(
        [
            tasks.JointLimit(r),
            tasks.SelfCollisionLimit(),
            master_task,
            slave_task,
            tasks.PostureTask(r, r.q0, gain=0.5),
        ]
    )
    velocity = np.array([0.0, 0.0, setup["speed"]]) + setup.jitter(setup["jitter"], 3)

    def before(k: int, t: float) -> None:
        master_task.set_target(p0 + velocity * 0.01 * k, velocity=velocity)

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        s = r.state(q)
        rel = s.placement(MASTER).actInv(s.placement(SLAVE))
        return {
            "master": s.position(MASTER),
            "slave": s.position(SLAVE),
            "relative": rel.translation,
        }

    info = {"master_start": p0, "offset": np.array(offset.translation), "velocity": velocity}
    return drive(r, stack, r.q0, setup, ticks=setup["steps"], before=before, after=after, info=info)


register(
    Scenario(
        name="master_slave",
        title="two Pandas: the slave keeps its pose relative to the master's hand as it rises",
        lecture="Examples: the slave tracks the master while they are not close to each other",
        robot="dual_panda",
        parameters=(
            Parameter("speed", 0.15, "the master's upward speed (m/s)"),
            Parameter("steps", 200, "ticks of 10 ms"),
            Parameter(
                "jitter",
                0.03,
                "standard deviation of a seed's change of the master's velocity (m/s)",
            ),
        ),
        perturbation="changes the master's velocity in 3-D, normal, sd = jitter (0.03 m/s)",
        execute=_master_slave,
    )
)
