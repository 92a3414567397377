"""The lecture's other examples as demo scenes: skiing, a legged robot, torque level, C-space.

* ``skiing``: the G1 standing on its skis keeps its stability first and
  tracks a periodic inclination second (the lecture's skiing robot); the
  lean saturates where the CoM meets the support polygon's margin. Swap the
  two and it leans out (``tests/test_tasks_scenarios.py``, ``_skiing``).
* ``legged``: Solo12 stands on three feet with the fourth lifted; dragging its
  lean (a CoM target) towards the lifted foot takes the CoM to the stance
  triangle's edge, where balance (first) stops it, or (second) lets it out.
* ``torque``: the Panda under the lecture's torque-level obstacle avoidance,
  *virtual forces* (the obstacle torque is projected by the dynamically
  consistent null space: the hand holds its pose, the arm gives way) or
  *impedance* (the obstacle force acts like a physical one: the hand yields),
  simulated with Pinocchio's forward dynamics.
* ``cspace``: the lecture's off-line strategy on the 2-link planar arm: the
  empty space ES of the configuration space is drawn as a map beside the
  arm with the planned path and the arm's configuration on it; the arm
  follows the path, or goes straight at the goal and stalls in front of the
  obstacle (the on-line controller's local minimum).

The scenes are interactive versions of the scenarios of :mod:`hqp.scenarios`
(``skiing``, ``quadruped``, ``torque_obstacle``, ``cspace_planning``): the same
robots (one cache with the stack files), set-ups and constants (the C-space's
A, B and ball, the torque scenario's ball by the elbow). A scenario builds its
stack inside its run and hands out a trace, not the tasks, so the scenes build
their own stacks, whose targets the user can drag.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hqp import control, planning
from hqp.robots import Robot, Sphere
from hqp.tasks import (
    ComTask,
    FrameTask,
    JointLimit,
    ObstacleLimit,
    PostureTask,
    Stack,
    SupportPolygonLimit,
)

from .scene import Scene, Slider, Target, TorqueSetup, pose
from .scenes import load_robot

__all__ = [
    "CSpaceSetup",
    "PathTask",
    "cspace_scene",
    "legged_scene",
    "skiing_scene",
    "torque_scene",
]


# ------------------------------------------------------------------------------ skiing
def skiing_scene(*, amplitude: float = 0.25, period: float = 4.0) -> Scene:
    """The lecture's skiing robot: stability first, a periodic inclination second."""
    robot = load_robot("humanoid")
    state = robot.state(robot.q0)
    skis = [
        FrameTask(f, state.placement(f), mode="pose", gain=5.0, name=f"{side} ski")
        for f, side in zip(robot.foot_frames, ("left", "right"), strict=True)
    ]
    support = SupportPolygonLimit.from_state(state, margin=0.02, gain=10.0, name="stability")
    feet_mid = np.mean([state.position(f) for f in robot.foot_frames], axis=0)
    c0 = state.com.copy()
    height = float(c0[2] - feet_mid[2])
    inclination = ComTask(c0, axes="xy", gain=10.0, name="inclination")
    posture = PostureTask(robot, robot.q0, gain=1.0)
    names = [s.name for s in skis]
    presets = {
        "stability over inclination": [
            ["joint limits"], names, ["stability"], ["inclination"], ["posture"],
        ],
        "inclination over stability": [
            ["joint limits"], names, ["inclination"], ["stability"], ["posture"],
        ],
    }  # fmt: skip
    stack = Stack([[JointLimit(robot)], skis, [support], [inclination], [posture]])
    wave = {"amplitude": float(amplitude), "period": float(period), "t": 0.0}

    def lean(t: float, dt: float) -> None:
        wave["t"] += dt
        theta = wave["amplitude"] * math.sin(2.0 * math.pi * wave["t"] / wave["period"])
        inclination.set_target(c0 + np.array([0.0, height * math.tan(theta), 0.0]))

    def reset() -> None:
        wave["t"] = 0.0
        inclination.set_target(c0)

    edge = float(support.vertices[:, 1].max() - support.margin)
    limit = math.atan2(edge, height)
    return Scene(
        name="skiing",
        title="Skiing robot (lecture 4)",
        description=(
            f"The skis are held, the **inclination** (the CoM's sideways lean) follows a "
            f"periodic target, and **stability** keeps the CoM inside the skis' polygon. "
            f"Past {math.degrees(limit):.1f}° the lean saturates at the margin: inclination "
            "gives way. *inclination over stability* leans out instead."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        tracking=[inclination],
        posture=posture,
        presets=presets,
        default_preset="stability over inclination",
        camera=((2.2, -0.55, 1.05), (0.0, 0.0, 0.5), (0.0, 0.0, 1.0)),
        support=support,
        tolerances={"left ski": 1e-3, "right ski": 1e-3, "inclination": 0.01},
        units={"left ski": "m, rad", "right ski": "m, rad"},
        sliders=[
            Slider(
                "amplitude",
                "Lean amplitude",
                0.0,
                0.35,
                0.01,
                wave["amplitude"],
                lambda v: wave.__setitem__("amplitude", float(v)),
                hint=f"rad; the skis allow {limit:.3f} rad",
            ),
            Slider(
                "period",
                "Lean period",
                1.0,
                8.0,
                0.5,
                wave["period"],
                lambda v: wave.__setitem__("period", float(v)),
                hint="s",
            ),
        ],
        on_tick=lean,
        on_reset=reset,
        ghost={"order": "inclination over stability"},
        decorations=[
            {
                "kind": "box",
                "name": f"ski_{side}",
                "dimensions": (1.2, 0.09, 0.01),
                "position": (float(p[0]) + 0.05, float(p[1]), -0.006),
                "color": (30, 90, 200),
            }
            for side, p in zip(
                ("left", "right"), (state.position(f) for f in robot.foot_frames), strict=True
            )
        ],
    )


# ------------------------------------------------------------------------------ legged
def legged_scene(*, robot_name: str = "solo12") -> Scene:
    """A quadruped on three feet, the fourth lifted: drag its lean over the stance triangle."""
    robot = load_robot(robot_name)
    state = robot.state(robot.q0)
    feet = robot.foot_frames
    swing, stance = feet[0], feet[1:]
    held = [
        FrameTask(f, state.placement(f), mode="position", gain=5.0, name=f"{f} held")
        for f in stance
    ]
    points = np.array([state.position(f)[:2] for f in stance])
    centre = points.mean(axis=0)
    angles = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    support = SupportPolygonLimit(points[np.argsort(angles)], margin=0.02, gain=10.0)
    lifted = pose(state.position(swing) + np.array([0.0, 0.0, 0.08]))
    lift = FrameTask(swing, lifted, mode="position", gain=3.0, name="lifted foot")
    # The body's lean: the CoM's ground projection, dragged (a gizmo at CoM height).
    # It starts 4 cm inside the triangle (the CoM of the robot at q0 is on its edge).
    com0 = state.com.copy()
    inward = np.append(centre - com0[:2], 0.0)
    com0 += 0.04 * inward / np.linalg.norm(inward)
    body = ComTask(com0, axes="xy", gain=2.0, name="body lean")
    body_start = pose(com0)
    posture = PostureTask(robot, robot.q0, gain=1.0)
    names = [h.name for h in held]
    presets = {
        "balance over lean": [
            ["joint limits"], names, ["support"], ["lifted foot"], ["body lean"], ["posture"],
        ],
        "lean over balance": [
            ["joint limits"], names, ["lifted foot"], ["body lean"], ["support"], ["posture"],
        ],
    }  # fmt: skip
    stack = Stack([[JointLimit(robot)], held, [support], [lift], [body], [posture]])
    return Scene(
        name="legged",
        title=f"Legged robot ({robot_name}) on three feet",
        description=(
            f"{robot_name} holds **{swing}** up and stands on the other three. Drag the "
            "**lean target** (where the CoM should be) towards the lifted foot: with "
            "*balance over lean* the CoM stops at the stance triangle's margin (dashed) "
            "and the lean gives way; with *lean over balance* the CoM leaves it (red)."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[
            Target(body, body_start, rotations=False, scale=0.12, label="lean target", point=True)
        ],
        tracking=[body, lift],
        posture=posture,
        presets=presets,
        default_preset="balance over lean",
        camera=((0.7, -0.7, 0.5), (0.0, 0.0, 0.12), (0.0, 0.0, 1.0)),
        support=support,
        tolerances={**{n: 1e-3 for n in names}, "lifted foot": 0.01},
        ghost={"order": "lean over balance"},
    )


# ------------------------------------------------------------------------------ torque
def torque_scene() -> Scene:
    """The Panda under the lecture's torque-level schemes: virtual forces or impedance."""
    robot = load_robot("panda")
    state = robot.state(robot.q0)
    start = state.placement(robot.ee_frame)
    from hqp.scenarios.torque import BALL_CENTRE

    ball = Sphere(0.05, position=BALL_CENTRE, name="obstacle 1")  # 5 cm from the elbow
    d_influence, stiffness = 0.15, 300.0
    tracking = FrameTask(robot.ee_frame, start, mode="pose", gain=2.0, name="tracking")
    report = ObstacleLimit([ball], d_safe=0.03, d_influence=d_influence, gain=0.5)
    stack = Stack([[report], [tracking]])  # what is reported, not solved

    def make(r: Robot, scheme: str) -> control.TorqueController:
        repulsion = control.ObstacleRepulsion(
            report.obstacles, stiffness=stiffness, d_influence=d_influence
        )
        return control.TorqueController(
            r, target=tracking.target, repulsion=repulsion, scheme=scheme,
            null_stiffness=10.0,
        )  # fmt: skip

    controller = make(robot, "virtual_force")

    def set_stiffness(k: float) -> None:
        controller.repulsion.stiffness = float(k)

    def set_kp(kp: float) -> None:
        controller.configure(K_p=float(kp), K_v=2.0 * math.sqrt(float(kp)))

    return Scene(
        name="torque",
        title="Torque level: virtual forces / impedance",
        description=(
            "Drag the violet **obstacle** onto the elbow or the **target**. *virtual "
            "force*: the obstacle torque goes through the dynamically consistent null "
            "space, the hand holds its pose and the arm gives way. *impedance*: the force "
            "acts like a push, the hand yields. Simulated with forward dynamics."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[Target(tracking, start, rotations=True, scale=0.2)],
        tracking=[tracking],
        obstacle_task=report,
        collision_tasks=[report],
        obstacles=[ball],
        spawn=[np.array(p, float) for p in ((0.5, 0.3, 0.5), (0.45, -0.3, 0.3))],
        obstacle_radius=0.05,
        camera=((1.45, -1.1, 1.0), (0.2, 0.05, 0.45), (0.0, 0.0, 1.0)),
        units={"tracking": "m, rad"},
        tolerances={"tracking": 0.005},
        sliders=[
            Slider(
                "stiffness",
                "Repulsion k",
                0.0,
                1000.0,
                10.0,
                stiffness,
                set_stiffness,
                hint="N/m: F_o = k (d_influence − d)₊ n_o",  # noqa: RUF001
            ),
            Slider(
                "K_p",
                "Task stiffness K_p",
                10.0,
                400.0,
                10.0,
                100.0,
                set_kp,
                hint="1/s², K_v = 2√K_p",
            ),
        ],
        ghost={"scheme": "impedance"},
        torque=TorqueSetup(controller=controller, make_controller=make, tracking=tracking),
    )


# ------------------------------------------------------------------------------ C-space
class PathTask(PostureTask):
    """A joint-space target that moves along a planned path: a goal task, unlike a posture."""

    kind = "goal"


@dataclass
class CSpaceSetup:
    """The configuration-space scene's planner state (read by the app's map drawing).

    Attributes:
        robot: A clone of the arm for sampling.
        obstacles: The obstacles (shared with the obstacle limit).
        task: The path task whose target moves along the path.
        goals: Named configurations ``{"A": ..., "B": ...}``.
        resolution: Grid cells per joint.
        clearance: Free cells keep more than this from the obstacles (m).
        speed: Speed along the path (rad/s).
        space: The last sampled empty space (``None`` until the first plan).
        path: The path being followed (``None``: going straight).
        version: Bumped whenever ``space`` or ``path`` change (the map redraws).
        message: What the last plan did (shown in the panel).
    """

    robot: Robot
    obstacles: list[Sphere]
    task: PathTask
    goals: dict[str, np.ndarray]
    resolution: int = 48
    clearance: float = 0.06
    speed: float = 0.8
    space: planning.FreeSpace | None = None
    path: planning.PathResult | None = None
    version: int = 0
    message: str = ""
    _s: float = 0.0
    _straight: tuple[np.ndarray, np.ndarray, float] | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _worker: threading.Thread | None = None
    _poses: list[np.ndarray] = field(default_factory=list)
    q: np.ndarray | None = None

    @property
    def busy(self) -> bool:
        """Whether a plan is being computed in the background."""
        return self._worker is not None and self._worker.is_alive()

    def _space_is_current(self) -> bool:
        return self.space is not None and all(
            np.allclose(p, o.position) for p, o in zip(self._poses, self.obstacles, strict=True)
        )

    def sample(self) -> planning.FreeSpace:
        """Sample ES for the obstacles' current poses (cached until one moves)."""
        if not self._space_is_current():
            self._poses = [o.position for o in self.obstacles]
            self.space = planning.free_space(
                self.robot, self.obstacles, resolution=self.resolution, clearance=self.clearance
            )
            self.version += 1
        assert self.space is not None
        return self.space

    def plan_to(self, goal: str, q: np.ndarray, *, wait: bool = False) -> None:
        """Plan from ``q`` to goal ``goal`` in the background (``wait``: in this thread)."""
        if self.busy:
            return

        def work() -> None:
            try:
                space = self.sample()
                path = planning.plan_path(space, q, self.goals[goal])
            except Exception as error:
                with self._lock:
                    self.message = f"no plan: {error}"
                    self.version += 1
                return
            with self._lock:
                if path.found:
                    self.path, self._s, self._straight = path, 0.0, None
                    self.message = (
                        f"planned to {goal}: {path.length:.2f} rad, {len(path.waypoints)} "
                        f"waypoints, ES {100 * space.free_fraction:.0f} % free"
                    )
                else:
                    self.message = f"no path to {goal}: {path.reason}"
                self.version += 1

        if wait:
            work()
        else:
            self._worker = threading.Thread(target=work, name="hqp-cspace-plan", daemon=True)
            self._worker.start()

    def straight_to(self, goal: str, q: np.ndarray) -> None:
        """Go straight at goal ``goal`` in joint space (no plan: the on-line controller alone)."""
        with self._lock:
            end = np.array(self.goals[goal], dtype=float)
            length = float(np.linalg.norm(end - q))
            self.path, self._s, self._straight = None, 0.0, (np.array(q), end, length)
            self.message = f"straight to {goal} (no plan): the obstacle limit alone"
            self.version += 1

    def advance(self, dt: float) -> None:
        """Move the path task's target ``speed · dt`` along the path (or the straight line)."""
        with self._lock:
            self._s += self.speed * dt
            if self.path is not None:
                self.task.set_target(self.path.point_at(self._s))
            elif self._straight is not None:
                a, b, length = self._straight
                u = 1.0 if length <= 0 else min(1.0, self._s / length)
                self.task.set_target((1.0 - u) * a + u * b)

    def reset(self) -> None:
        """Back to A, no path."""
        with self._lock:
            self.path, self._straight, self._s = None, None, 0.0
            self.q = None
            self.task.set_target(self.goals["A"])
            self.message = ""
            self.version += 1


def cspace_scene() -> Scene:
    """The 2-link planar arm with its configuration-space map and a planned path."""
    from hqp.scenarios.planning import A, B

    robot = load_robot("planar", n=2)
    ball = Sphere(0.1, position=[0.3, 0.0, 0.0], name="obstacle 1")  # the scenario's
    avoid = ObstacleLimit([ball], d_safe=0.05, d_influence=0.2, gain=0.5)
    task = PathTask(robot, A, gain=4.0, name="path")
    stack = Stack([[avoid], [task]])
    setup = CSpaceSetup(robot.clone(), [ball], task, {"A": np.array(A), "B": np.array(B)})

    def current() -> np.ndarray:
        return np.array(setup.q if setup.q is not None else A)

    return Scene(
        name="cspace",
        title="Configuration space: plan off-line, track on-line",
        description=(
            "Beside the arm, its configuration space (q₁ across, q₂ up): white is the "
            "empty space ES, grey the C-obstacle, blue the planned path, black the arm "
            "now. *Plan to B* follows a collision-free path; *Straight to B* is the "
            "on-line controller alone: it stalls in front of the obstacle. Drag the "
            "obstacle and plan again."
        ),
        robot=robot,
        stack=stack,
        q0=A,
        tracking=[task],
        obstacle_task=avoid,
        collision_tasks=[avoid],
        obstacles=[ball],
        spawn=[np.array([0.0, 0.45, 0.0]), np.array([-0.4, -0.4, 0.0])],
        obstacle_radius=0.1,
        planar=True,
        top_view=True,
        camera=((0.75, 0.0, 3.6), (0.75, 0.0, 0.0), (0.0, 1.0, 0.0)),
        tolerances={"path": 0.02},
        units={"path": "rad"},
        buttons={
            "Plan to B": lambda: setup.plan_to("B", current()),
            "Plan to A": lambda: setup.plan_to("A", current()),
            "Straight to B": lambda: setup.straight_to("B", current()),
            "Straight to A": lambda: setup.straight_to("A", current()),
        },
        on_tick=lambda t, dt: setup.advance(dt),
        on_reset=setup.reset,
        ghost={"backend": "successive"},
        cspace=setup,
    )


def map_image(space: planning.FreeSpace, *, size: int = 192) -> np.ndarray:
    """The ES map as an RGB image (q₁ across, q₂ up): free white, C-obstacle grey by depth."""
    d = np.asarray(space.distance, dtype=float)
    free = np.asarray(space.free)
    shade = np.clip(1.0 + d / 0.3, 0.0, 1.0)  # deeper inside the obstacle: darker
    grey = (90 + 90 * shade).astype(np.uint8)
    rgb = np.where(free[..., None], np.uint8(248), grey[..., None]).repeat(3, axis=-1)
    rgb = np.ascontiguousarray(np.flipud(np.transpose(rgb, (1, 0, 2))))  # rows: q2, top = +
    scale = max(1, size // rgb.shape[0])
    return np.ascontiguousarray(rgb.repeat(scale, axis=0).repeat(scale, axis=1))


def wrap_angle(x: Any) -> np.ndarray:
    """Angles into [−π, π)."""
    return (np.asarray(x, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
