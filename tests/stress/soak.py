"""Long closed-loop runs with random targets and obstacles: nothing crashes, leaks or cheats.

Run every soak (the Panda under every backend, the humanoid, the dual arm,
and reach soaks on robots the lecture's scenes do not use: UR5, Kinova,
xArm7 and Talos from its URDF) with::

    python tests/stress/soak.py                       # 100,000 hqp ticks, ~20 min
    python tests/stress/soak.py --quick               # 2,000 ticks each, a smoke run
    python tests/stress/soak.py --json soak.json      # also write the figures

Each soak drives a stack for many 10 ms ticks while the targets jump between
random waypoints (some out of reach) and 3–5 spheres sweep random paths that
cross the robot. Per run it counts exceptions, non-finite commands, faulty
ticks (:attr:`hqp.control.StepResult.fault`), joint position and velocity
limit violations beyond 1e-9, and safety breaches: ticks where the smallest
distance fell below ``min(d_safe, previous distance)`` by more than 1 mm.
A breach counts against the controller only where the previous tick could
have escaped: a linear program finds a joint velocity within that tick's
joint position and velocity limits (not the acceleration limits: coming too
fast to brake in time is the controller's fault) that opens every pair
within ``d_influence`` at 0.03 m/s or more, net of the obstacles' own
approach. It also reports the tick-time distribution and the growth of the
resident memory after a warm-up.
``tests/test_soak.py`` runs short versions of the same soaks in CI.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog

import hqp
from hqp import control, robots
from hqp import tasks as T

DT = 0.01
#: Position and velocity limits must hold to this (rad, rad/s) under backend "hqp".
LIMIT_TOL = 1e-9
#: A drop below min(d_safe, previous distance) by more than this is a breach (m).
BREACH_TOL = 1e-3
#: Opening speed every close pair must reach for a tick to count as escapable (m/s).
ESCAPE_MARGIN = 0.03
#: Resident memory may grow by less than this over a run, after the warm-up (MB).
RSS_BUDGET_MB = 20.0
WARMUP_TICKS = 500


@dataclass
class SoakReport:
    """What one soak measured (see the module docstring)."""

    robot: str
    backend: str
    ticks: int
    exceptions: list[str] = field(default_factory=list)
    non_finite: int = 0
    faulty_ticks: int = 0
    position_violation_max: float = 0.0
    velocity_violation_max: float = 0.0
    limit_violations: int = 0
    min_distance_margin: float = math.inf  # min(d - d_safe) over the run (m)
    breaches: int = 0
    escapable_breaches: int = 0
    escapable_breach_ticks: list[int] = field(default_factory=list)
    tick_us: dict[str, float] = field(default_factory=dict)
    rss_growth_mb: float = 0.0
    seconds: float = 0.0

    @property
    def clean(self) -> bool:
        """No exception, no NaN, no fault, no escapable breach, memory within budget."""
        return (
            not self.exceptions
            and self.non_finite == 0
            and self.faulty_ticks == 0
            and self.escapable_breaches == 0
            and self.rss_growth_mb < RSS_BUDGET_MB
        )


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


class Waypoints:
    """A smooth random path: cubic (smoothstep) moves between random points every ``period`` s."""

    def __init__(
        self, sample: Callable[[], np.ndarray], rng: np.random.Generator, period: tuple
    ) -> None:
        self._sample, self._rng, self._period = sample, rng, period
        self._a = sample()
        self._b = sample()
        self._t0, self._t1 = 0.0, float(rng.uniform(*period))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(position, velocity)`` at time ``t`` (non-decreasing calls)."""
        while t >= self._t1:
            self._a, self._b = self._b, self._sample()
            self._t0, self._t1 = self._t1, self._t1 + float(self._rng.uniform(*self._period))
        span = self._t1 - self._t0
        s = (t - self._t0) / span
        blend, rate = 3 * s * s - 2 * s**3, (6 * s - 6 * s * s) / span
        return self._a + blend * (self._b - self._a), rate * (self._b - self._a)


def _pose(p: np.ndarray) -> pin.SE3:
    return pin.SE3(np.eye(3), np.asarray(p, dtype=float))


class _Limits:
    """Joint position/velocity limits of a robot, to check a trajectory against."""

    def __init__(self, r: robots.Robot) -> None:
        bounded = r.joint_position_bounded
        self.iq = r.joint_position_indices[bounded]
        self.lo, self.hi = r.position_lower[self.iq], r.position_upper[self.iq]
        self.iv = r.joint_velocity_indices
        self.vmax = r.velocity_limit[self.iv]

    def violations(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        qb = q[self.iq]
        pos = max(
            0.0, float(np.max(self.lo - qb, initial=0.0)), float(np.max(qb - self.hi, initial=0.0))
        )
        vel = max(0.0, float(np.max(np.abs(v[self.iv]) - self.vmax, initial=0.0)))
        return pos, vel


def escape_speed(
    J: np.ndarray, approach: np.ndarray, lower: np.ndarray, upper: np.ndarray, columns: np.ndarray
) -> float:
    """The largest ``s`` with ``J v − approach ≥ s`` for every row, ``lower ≤ v[columns] ≤ upper``.

    A linear program (HiGHS through scipy) in ``(v, s)``, ``s ≤ 1``; ``-inf`` if
    the limit rows alone are infeasible.
    """
    nv = J.shape[1]
    bounds = [(None, None)] * nv
    for i, c in enumerate(columns.tolist()):
        lo = None if not math.isfinite(lower[i]) else float(lower[i])
        hi = None if not math.isfinite(upper[i]) else float(upper[i])
        bounds[c] = (lo, hi)
    c = np.zeros(nv + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-J, np.ones((J.shape[0], 1))])
    res = linprog(c, A_ub=A_ub, b_ub=-approach, bounds=[*bounds, (None, 1.0)], method="highs")
    return float(res.x[-1]) if res.status == 0 else -math.inf


@dataclass
class _World:
    """A soak's robot, stack pieces and random motions."""

    robot: robots.Robot
    stack: T.Stack
    limit: T.JointLimit
    collision: T.ObstacleLimit | None
    self_collision: T.SelfCollisionLimit | None
    move: Callable[[float], None]
    q0: np.ndarray


def _spheres(rng: np.random.Generator, count: int, box: tuple, speed: float) -> list[Waypoints]:
    lo, hi = np.array(box[0]), np.array(box[1])
    period = (float(np.linalg.norm(hi - lo)) / speed / 2, float(np.linalg.norm(hi - lo)) / speed)
    return [Waypoints(lambda: rng.uniform(lo, hi), rng, period) for _ in range(count)]


def _move_spheres(balls: list[robots.Sphere], paths: list[Waypoints], t: float) -> None:
    """Put each sphere where its path is at time ``t``, with the path's velocity."""
    for ball, path in zip(balls, paths, strict=True):
        p, v = path.at(t)
        ball.set_pose(_pose(p), velocity=v)


def panda_world(rng: np.random.Generator) -> _World:
    """Panda: limits / 3–5 moving spheres / hand pose / posture; targets partly out of reach."""
    r = robots.load("panda")
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    n = int(rng.integers(3, 6))
    balls = [robots.Sphere(float(rng.uniform(0.04, 0.1)), name=f"ball{i}") for i in range(n)]
    paths = _spheres(rng, n, ((-0.3, -0.7, 0.0), (0.9, 0.7, 1.2)), speed=0.3)
    target = Waypoints(lambda: rng.uniform((0.0, -0.9, -0.1), (1.1, 0.9, 1.3)), rng, (1.0, 3.0))
    tilt = Waypoints(lambda: rng.uniform(-0.6, 0.6, 3), rng, (1.0, 3.0))
    hand = T.FrameTask(r.ee_frame, home, gain=5.0, name="hand")
    limit = T.JointLimit(r, acceleration=20.0)
    collision = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.15, gain=0.5)
    stack = T.Stack([limit, collision, hand, T.PostureTask(r, r.q0, gain=0.5)])

    def move(t: float) -> None:
        _move_spheres(balls, paths, t)
        p, v = target.at(t)
        w, _ = tilt.at(t)
        hand.set_target(pin.SE3(home.rotation @ pin.exp3(w), p), velocity=np.r_[v, 0.0, 0.0, 0.0])

    return _World(r, stack, limit, collision, None, move, r.q0)


def humanoid_world(rng: np.random.Generator) -> _World:
    """Humanoid: limits / support polygon / feet / hand and 3 spheres / posture."""
    r = robots.load("humanoid")
    state = r.state(r.q0)
    feet = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.03, gain=10.0)
    hand_frame = r.hand_frames[0]
    start = state.position(hand_frame)
    hand = T.FrameTask(hand_frame, start, mode="position", gain=2.0, name="hand")
    balls = [robots.Sphere(0.06, name=f"ball{i}") for i in range(3)]
    box = (start + np.array([-0.3, -0.6, -0.6]), start + np.array([0.6, 0.6, 0.4]))
    paths = _spheres(rng, 3, box, speed=0.2)
    target = Waypoints(
        lambda: rng.uniform(
            start + np.array([-0.2, -0.5, -0.6]), start + np.array([1.0, 0.5, 0.5])
        ),
        rng,
        (1.5, 4.0),
    )
    limit = T.JointLimit(r)
    collision = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.15, gain=0.5)
    stack = T.Stack([limit, support, collision, feet, hand, T.PostureTask(r, r.q0, gain=1.0)])

    def move(t: float) -> None:
        _move_spheres(balls, paths, t)
        p, v = target.at(t)
        hand.set_target(p, velocity=v)

    return _World(r, stack, limit, collision, None, move, r.q0)


def dual_arm_world(rng: np.random.Generator) -> _World:
    """Two Pandas: limits / self collision / 3 spheres / both hands / posture."""
    r = robots.load("dual_panda", spacing=1.0)
    state = r.state(r.q0)
    hands = []
    targets = []
    for frame in r.hand_frames:
        start = state.position(frame)
        hands.append(T.FrameTask(frame, start, mode="position", gain=5.0, name=frame))
        targets.append(Waypoints(lambda s=start: rng.uniform(s - 0.5, s + 0.5), rng, (1.0, 3.0)))
    balls = [robots.Sphere(0.06, name=f"ball{i}") for i in range(3)]
    paths = _spheres(rng, 3, ((-0.2, -0.8, 0.1), (0.9, 0.8, 1.1)), speed=0.25)
    limit = T.JointLimit(r)
    self_collision = T.SelfCollisionLimit(d_safe=0.03, d_influence=0.12)
    collision = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.15, gain=0.5)
    stack = T.Stack([limit, self_collision, collision, hands, T.PostureTask(r, r.q0, gain=0.5)])

    def move(t: float) -> None:
        _move_spheres(balls, paths, t)
        for task, target in zip(hands, targets, strict=True):
            p, v = target.at(t)
            task.set_target(p, velocity=v)

    return _World(r, stack, limit, collision, self_collision, move, r.q0)


def _reach_world(robot: robots.Robot, rng: np.random.Generator) -> _World:
    """Any robot: limits / 3 spheres sweeping around the hand / hand position / posture.

    The hand's target jumps within 0.4 m of its start (partly out of reach);
    the spheres (radius 4–8 cm) sweep a 1 m cube centred on the hand at
    0.3 m/s, through the arm's last links.
    """
    start = robot.state(robot.q0).position(robot.ee_frame)
    balls = [robots.Sphere(float(rng.uniform(0.04, 0.08)), name=f"ball{i}") for i in range(3)]
    paths = _spheres(rng, 3, (tuple(start - 0.5), tuple(start + 0.5)), speed=0.3)
    target = Waypoints(lambda: rng.uniform(start - 0.4, start + 0.4), rng, (1.0, 3.0))
    hand = T.FrameTask(robot.ee_frame, start, mode="position", gain=5.0, name="hand")
    limit = T.JointLimit(robot, acceleration=20.0)
    collision = T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.15, gain=0.5)
    stack = T.Stack([limit, collision, hand, T.PostureTask(robot, robot.q0, gain=0.5)])

    def move(t: float) -> None:
        _move_spheres(balls, paths, t)
        p, v = target.at(t)
        hand.set_target(p, velocity=v)

    return _World(robot, stack, limit, collision, None, move, robot.q0)


def talos() -> robots.Robot:
    """Talos (example-robot-data's reduced model, SRDF ``half_sitting``), right hand driven."""
    share = robots.example_robot_data_share() / "example-robot-data" / "robots" / "talos_data"
    return robots.from_urdf(
        share / "robots" / "talos_reduced.urdf",
        srdf=share / "srdf" / "talos.srdf",
        floating_base=True,
        ee_frame="gripper_right_base_link",
    )


WORLDS: dict[str, Callable[[np.random.Generator], _World]] = {
    "panda": panda_world,
    "humanoid": humanoid_world,
    "dual_panda": dual_arm_world,
    # Robots the lecture's scenes do not use: three arm presets and a humanoid from its URDF.
    **{
        name: (lambda rng, name=name: _reach_world(robots.load(name), rng))
        for name in ("ur5", "kinova", "xarm7")
    },
    "talos": lambda rng: _reach_world(talos(), rng),
}
#: The reach soaks of ``--robots`` (the robots above beyond the lecture's three).
REACH_ROBOTS = ("ur5", "kinova", "xarm7", "talos")


def _close_rows(world: _World, state: robots.RobotState) -> tuple[np.ndarray, np.ndarray, float]:
    """``(J_d, approach, d_safe)`` of every watched pair within ``d_influence`` at ``state``."""
    Js, approaches = [], []
    d_safe = math.inf
    if world.collision is not None and world.collision.obstacles:
        c = world.collision
        arrays = state.distance_arrays(c.obstacles, max_distance=c.d_influence)
        if arrays is not None:
            Js.append(arrays.jacobian)
            approaches.append(arrays.approach_speed)
        d_safe = min(d_safe, c.d_safe)
    if world.self_collision is not None:
        s = world.self_collision
        pairs = state.self_distances(max_distance=s.d_influence)
        if pairs:
            Js.append(np.array([p.jacobian for p in pairs]))
            approaches.append(np.zeros(len(pairs)))
        d_safe = min(d_safe, s.d_safe)
    nv = state.model.nv
    if not Js:
        return np.zeros((0, nv)), np.zeros(0), d_safe
    return np.vstack(Js), np.concatenate(approaches), d_safe


def soak(
    robot: str,
    *,
    ticks: int,
    backend: str = "hqp",
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    **options: Any,
) -> SoakReport:
    """Run one soak (see the module docstring) and return its figures."""
    rng = np.random.default_rng(seed)
    world = WORLDS[robot](rng)
    r = world.robot
    ctrl = control.Controller(r, world.stack, dt=DT, backend=backend, **options)
    limits = _Limits(r)
    # The escape LP's box: position and velocity limits, not the acceleration
    # limits (a controller that came too fast to brake in time is at fault).
    box = T.JointLimit(r)
    report = SoakReport(robot, backend, ticks)
    q = world.q0.copy()
    d_prev = math.inf
    times = np.empty(ticks)
    rss0 = None
    t_start = time.perf_counter()
    for k in range(ticks):
        if k == min(WARMUP_TICKS, ticks // 2):
            rss0 = rss_mb()
        world.move(k * DT)
        near = d_prev < 0.2  # keep the escape LP's rows of this tick in case it breaches
        lp = None
        if near:
            state = r.state(q)
            J, approach, d_safe = _close_rows(world, state)
            lower, upper = box.bounds(state, dt=DT)
            lp = (J, approach, lower, upper)
        t0 = time.perf_counter()
        try:
            step = ctrl.step(q)
        except Exception as error:  # the point of the soak: this must never happen
            report.exceptions.append(f"tick {k}: {type(error).__name__}: {error}")
            break
        times[k] = time.perf_counter() - t0
        if step.fault is not None:
            report.faulty_ticks += 1
        if not (np.isfinite(step.v).all() and np.isfinite(step.q).all()):
            report.non_finite += 1
            break
        pos, vel = limits.violations(step.q, step.v)
        report.position_violation_max = max(report.position_violation_max, pos)
        report.velocity_violation_max = max(report.velocity_violation_max, vel)
        report.limit_violations += int(pos > LIMIT_TOL or vel > LIMIT_TOL)
        q = step.q
        d = step.min_distance
        d_safe = _d_safe(world)
        if math.isfinite(d):
            report.min_distance_margin = min(report.min_distance_margin, d - d_safe)
            if d < min(d_safe, d_prev) - BREACH_TOL:
                report.breaches += 1
                if (
                    lp is not None
                    and lp[0].shape[0]
                    and escape_speed(lp[0], lp[1], lp[2], lp[3], world.limit.velocity_indices)
                    >= ESCAPE_MARGIN
                ):
                    report.escapable_breaches += 1
                    if len(report.escapable_breach_ticks) < 20:
                        report.escapable_breach_ticks.append(k)
        d_prev = d
        if progress is not None and k % 5000 == 0:
            progress(k)
    done = times[: k + 1] * 1e6
    report.ticks = int(done.size)
    report.tick_us = {
        "median": float(np.median(done)),
        "p95": float(np.percentile(done, 95)),
        "p99": float(np.percentile(done, 99)),
        "max": float(done.max()),
    }
    report.rss_growth_mb = 0.0 if rss0 is None else rss_mb() - rss0
    report.seconds = time.perf_counter() - t_start
    return report


def _d_safe(world: _World) -> float:
    values = [c.d_safe for c in (world.collision, world.self_collision) if c is not None]
    return min(values) if values else math.inf


def _row(rep: SoakReport) -> str:
    t = rep.tick_us
    return (
        f"| {rep.robot} | {rep.backend} | {rep.ticks} | {len(rep.exceptions)} | {rep.non_finite} "
        f"| {rep.faulty_ticks} | {rep.limit_violations} ({rep.position_violation_max:.1e} rad, "
        f"{rep.velocity_violation_max:.1e} rad/s) | {rep.min_distance_margin * 1e3:+.1f} "
        f"| {rep.breaches} / {rep.escapable_breaches} | {t['median']:.0f} / {t['p99']:.0f} / "
        f"{t['max']:.0f} | {rep.rss_growth_mb:+.1f} |"
    )


HEADER = (
    "| robot | backend | ticks | exceptions | NaN | faulty ticks | limit violations (worst) "
    "| min(d - d_safe) mm | breaches / escapable | tick µs median / p99 / max | RSS MB |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> int:
    """Run the soaks and print a Markdown table; exit status 1 if one is not clean."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks-hqp", type=int, default=100_000)
    parser.add_argument("--ticks-projector", type=int, default=10_000)
    parser.add_argument("--ticks-humanoid", type=int, default=20_000)
    parser.add_argument("--ticks-dual", type=int, default=20_000)
    parser.add_argument(
        "--ticks-robots",
        type=int,
        default=20_000,
        help=f"ticks of each reach soak on {', '.join(REACH_ROBOTS)}",
    )
    parser.add_argument("--quick", action="store_true", help="2,000 ticks for every run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="write the reports to this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.ticks_hqp = args.ticks_projector = args.ticks_humanoid = args.ticks_dual = 2000
        args.ticks_robots = 2000
    runs = [("panda", "hqp", args.ticks_hqp)]
    runs += [("panda", b, args.ticks_projector) for b in hqp.BACKENDS if b != "hqp"]
    runs += [("humanoid", "hqp", args.ticks_humanoid), ("dual_panda", "hqp", args.ticks_dual)]
    runs += [(name, "hqp", args.ticks_robots) for name in REACH_ROBOTS]
    reports = []
    print(f"hqp {hqp.__version__}, seed {args.seed}, load average {os.getloadavg()[0]:.1f}")
    print(HEADER)
    for robot, backend, ticks in runs:
        rep = soak(robot, ticks=ticks, backend=backend, seed=args.seed)
        reports.append(rep)
        print(_row(rep), flush=True)
        for line in rep.exceptions[:3]:
            print(f"    {line}", file=sys.stderr)
    if args.json:
        with open(args.json, "w") as f:
            json.dump([asdict(r) for r in reports], f, indent=1)
    strict = [r for r in reports if r.backend == "hqp"]
    ok = all(r.clean and r.limit_violations == 0 for r in strict) and all(
        not r.exceptions and r.non_finite == 0 for r in reports
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
