"""One control tick (kinematics + distances + rows + solve + integrate), per backend.

Run: ``python benchmarks/bench_control_tick.py [--ticks N]``.

Scenes:

- Panda, 4 levels: joint limits / 3 sphere obstacles / end-effector pose / posture,
  the target moving on a circle so that the tick's work changes with time.
- The same Panda tasks without obstacles, next to ``pin-pink`` solving its
  weighted single QP (frame task + posture task, configuration limits) on the
  same model in the same run: the peer ratio.
- Humanoid (G1, floating base), 5 levels: joint limits / support polygon /
  feet / hand / posture.

Reported: median and 95th percentile wall time per tick over ``--ticks`` ticks
(after a warm-up), and ratios to a baseline measured in the same run: these
machines are shared and noisy, so compare the ratios, not the microseconds.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pinocchio as pin
from _timing import summary

import hqp
from hqp import control, robots
from hqp import tasks as T

CONFIGS = [("hqp", {"solver": s}) for s in ("proxqp", "daqp", "quadprog", "osqp")] + [
    (b, {}) for b in hqp.BACKENDS if b != "hqp"
]


#: Where each benchmark ball sits relative to its link's capsule centre (m).
OFFSET = np.array([0.12, 0.0, 0.05])


def _circle(centre: np.ndarray, k: int, radius: float = 0.08) -> np.ndarray:
    a = 2 * np.pi * k / 400
    return centre + radius * np.array([0.0, np.cos(a) - 1.0, np.sin(a)])


def panda_tick_times(ticks: int, *, obstacles: bool, backend: str, **options) -> np.ndarray:
    r = robots.load("panda")
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    balls = [
        robots.Sphere(
            0.05, position=state.geometry_placement(g).translation + OFFSET, name=f"ball{i}"
        )
        for i, g in enumerate(("panda_link3_0", "panda_link5_0", "panda_link7_0"))
    ]
    ee = T.FrameTask(r.ee_frame, home, gain=5.0, name="ee")
    levels = [T.JointLimit(r)]
    if obstacles:
        levels.append(T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.2))
    levels += [ee, T.PostureTask(r, r.q0, gain=0.5)]
    ctrl = control.Controller(r, T.Stack(levels), dt=0.01, backend=backend, **options)
    q = r.q0
    out = np.empty(ticks)
    for k in range(-100, ticks):
        target = pin.SE3(home.rotation, _circle(home.translation, k))
        ee.set_target(target)
        t0 = time.perf_counter()
        q = ctrl.step(q).q
        if k >= 0:
            out[k] = time.perf_counter() - t0
    return out


def pink_tick_times(ticks: int) -> np.ndarray:
    import pink
    from pink.tasks import FrameTask, PostureTask

    r = robots.load("panda")
    model = r.model
    data = model.createData()
    home = r.state(r.q0).placement(r.ee_frame)
    ee = FrameTask(r.ee_frame, position_cost=1.0, orientation_cost=1.0, gain=5.0 * 0.01)
    posture = PostureTask(cost=1e-3)
    posture.set_target(r.q0)
    q = r.q0.copy()
    out = np.empty(ticks)
    for k in range(-100, ticks):
        ee.set_target(pin.SE3(home.rotation, _circle(home.translation, k)))
        t0 = time.perf_counter()
        configuration = pink.Configuration(model, data, q)
        v = pink.solve_ik(configuration, [ee, posture], 0.01, solver="proxqp")
        q = pin.integrate(model, q, v * 0.01)
        if k >= 0:
            out[k] = time.perf_counter() - t0
    return out


def humanoid_tick_times(ticks: int, *, backend: str, **options) -> np.ndarray:
    r = robots.load("humanoid")
    state = r.state(r.q0)
    feet = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.03)
    hand_home = state.position(r.hand_frames[0])
    hand = T.FrameTask(r.hand_frames[0], hand_home, mode="position", gain=2.0, name="hand")
    stack = T.Stack([T.JointLimit(r), support, feet, hand, T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=0.01, backend=backend, **options)
    q = r.q0
    out = np.empty(ticks)
    for k in range(-100, ticks):
        hand.set_target(_circle(hand_home + np.array([0.1, 0.0, 0.0]), k, radius=0.15))
        t0 = time.perf_counter()
        q = ctrl.step(q).q
        if k >= 0:
            out[k] = time.perf_counter() - t0
    return out


def _row(label: str, times: np.ndarray, base: float) -> str:
    med, p95 = summary(times)
    return f"| {label} | {med:.0f} | {p95:.0f} | {med / base:.2f} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    n = args.ticks

    print(f"\nPanda, limits / 3 obstacles / ee pose / posture ({n} ticks), µs per tick")
    print("| backend | median | p95 | / hqp[proxqp] |\n|---|---|---|---|")
    rows = {}
    for backend, opts in CONFIGS:
        rows[(backend, opts.get("solver"))] = panda_tick_times(
            n, obstacles=True, backend=backend, **opts
        )
    base = summary(rows[("hqp", "proxqp")])[0]
    for (backend, solver), times in rows.items():
        print(_row(backend + (f" [{solver}]" if solver else ""), times, base))

    print(f"\nPanda without obstacles vs pin-pink ({n} ticks), µs per tick")
    print("| controller | median | p95 | / pink |\n|---|---|---|---|")
    pink_times = pink_tick_times(n)
    base = summary(pink_times)[0]
    print(_row("pink (weighted single QP, proxqp)", pink_times, base))
    for solver in ("proxqp", "daqp"):
        times = panda_tick_times(n, obstacles=False, backend="hqp", solver=solver)
        print(_row(f"hqp [{solver}] limits / ee / posture", times, base))

    print(f"\nHumanoid, limits / support / feet / hand / posture ({n} ticks), µs per tick")
    print("| backend | median | p95 | / hqp[proxqp] |\n|---|---|---|---|")
    rows = {}
    for backend, opts in [
        ("hqp", {"solver": "proxqp"}),
        ("hqp", {"solver": "daqp"}),
        ("augmented", {}),
        ("dls_extended", {}),
    ]:
        rows[(backend, opts.get("solver"))] = humanoid_tick_times(n, backend=backend, **opts)
    base = summary(rows[("hqp", "proxqp")])[0]
    for (backend, solver), times in rows.items():
        print(_row(backend + (f" [{solver}]" if solver else ""), times, base))


if __name__ == "__main__":
    main()
