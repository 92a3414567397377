"""A control loop in steady state makes no garbage cycles and no work for a full collection.

Python's cycle collector holds the GIL and stops every thread while it runs: a
full collection over a large heap takes 20-250 ms (``tests/_gc_pauses.py``,
:class:`GcPauses`), far beyond a 1 kHz period. Objects freed by reference
counting cost it nothing; a reference cycle made every tick, or a cache that
grows, would make the young collections find work and, as survivors pile up,
start full ones. These loops run with moving obstacles and targets (the
obstacle limit active every tick) and check that nothing is left for the
collector: no cycle (``gc.DEBUG_SAVEALL`` keeps whatever it frees), no growth
of the tracked objects, no full collection.

The young collections themselves still run, about one per 100 ticks with
obstacles: Pinocchio's and coal's bindings leave the collector's allocation
count a few objects higher per distance query than they free (the same with
the numpy reference kernel; resident memory and the object count stay flat
over 100 000 queries). Each walks only the objects allocated since the last.
"""

from __future__ import annotations

import gc

import numpy as np
import pinocchio as pin
import pytest
from _gc_pauses import GcPauses

from hqp import control, robots
from hqp import tasks as T

WARM_UP, TICKS = 200, 1500


def _panda_with_moving_obstacles():
    r = robots.load("panda")
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    ee = T.FrameTask(r.ee_frame, home, gain=5.0, name="ee")
    hand = state.geometry_placement("panda_link7_0").translation
    balls = [
        robots.Sphere(0.05, position=hand + np.array([0.08, 0.0, 0.0]), name="near"),
        robots.Box([0.1, 0.1, 0.1], position=hand + np.array([0.0, 0.3, 0.0]), name="box"),
    ]
    stack = T.Stack([
        T.JointLimit(r, acceleration=20.0),
        T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.2),
        ee,
        T.PostureTask(r, r.q0, gain=0.5),
    ])  # fmt: skip
    ctrl = control.Controller(r, stack, dt=0.002)

    def move(k: int) -> None:  # one lap a second (500 ticks of 2 ms)
        s = 2 * np.pi * k / 500
        circle = home.translation + 0.1 * np.array([np.cos(s), np.sin(s), 0.0])
        ee.set_target(pin.SE3(home.rotation, circle))
        balls[0].set_pose(
            pin.SE3(np.eye(3), hand + np.array([0.08, 0.05 * np.sin(s), 0.0])),
            velocity=[0.0, 0.05 * 2 * np.pi * np.cos(s), 0.0],
        )

    return r, ctrl, move


def _g1_balancing():
    r = robots.load("g1")
    state = r.state(r.q0)
    feet = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.03)
    home = state.position(r.hand_frames[0])
    hand = T.FrameTask(r.hand_frames[0], home, mode="position", gain=2.0, name="hand")
    stack = T.Stack([T.JointLimit(r), support, feet, hand, T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=0.01)

    def move(k: int) -> None:
        s = 2 * np.pi * k / 300
        hand.set_target(home + np.array([0.1 + 0.15 * np.cos(s), 0.15 * np.sin(s), 0.0]))

    return r, ctrl, move


@pytest.mark.parametrize("scene", [_panda_with_moving_obstacles, _g1_balancing],
                         ids=["panda-moving-obstacles", "g1-balancing"])  # fmt: skip
def test_a_steady_control_loop_leaves_no_cycles_and_starts_no_full_collection(scene):
    robot, ctrl, move = scene()
    q = robot.q0.copy()
    for k in range(WARM_UP):
        move(k)
        q = ctrl.step(q).q
    gc.collect()
    objects = len(gc.get_objects())
    near = 0  # ticks with an obstacle inside the limit's influence distance (0.2 m)
    pauses = GcPauses().start()
    gc.set_debug(gc.DEBUG_SAVEALL)  # what a collection frees stays in gc.garbage
    try:
        for k in range(WARM_UP, WARM_UP + TICKS):
            move(k)
            result = ctrl.step(q)
            q = result.q
            near += result.min_distance < 0.2
        grown = len(gc.get_objects()) - objects
        gc.collect()
        cycles = list(gc.garbage)
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
        pauses.stop()
    generations = [generation for generation, _ in pauses.pauses]
    assert np.isfinite(q).all() and result.fault is None
    if scene is _panda_with_moving_obstacles:
        assert near == TICKS  # the obstacle rows were built on every tick
    assert cycles == [], f"{len(cycles)} objects in reference cycles after {TICKS} ticks"
    assert grown < 50, f"{grown} more tracked objects after {TICKS} ticks"
    assert 2 not in generations[:-1], f"a full collection during the loop: {generations}"
    assert len(generations) - 1 <= TICKS // 50, generations  # young ones, and the final one
