"""The demo's scenes: which robot, which tasks in which order, what the user can drag.

A scene is plain wiring of :mod:`hqp.robots` and :mod:`hqp.tasks`; it holds
no kinematics or solver code. :func:`make_scene` builds a fresh one (new
robot, tasks, stack and obstacles) every time, so switching scenes back and
forth starts clean.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from hqp import robots
from hqp.errors import InvalidOptionError
from hqp.robots import Robot, Sphere
from hqp.tasks import (
    FrameTask,
    JointLimit,
    ObstacleLimit,
    PostureTask,
    RelativeFrameTask,
    SelfCollisionLimit,
    Stack,
    SupportPolygonLimit,
    Task,
)

Order = list[list[str]]


@dataclass
class Target:
    """A frame task whose target the user drags with a transform gizmo.

    Attributes:
        task: The :class:`~hqp.tasks.FrameTask` driven by the gizmo.
        initial: The target at reset (``pin.SE3``).
        rotations: Whether the gizmo offers rotation handles (pose tasks).
        planar: Restrict the gizmo to the world x-y plane (the planar arm).
        scale: Gizmo size (m).
        label: Shown in the panel and the scene.
    """

    task: FrameTask
    initial: pin.SE3
    rotations: bool = True
    planar: bool = False
    scale: float = 0.2
    label: str = "target"


@dataclass
class Scene:
    """Everything the app needs to show and drive one robot.

    Attributes:
        name: Scene key (``"panda"``, ``"planar"``, ...).
        title: Heading in the panel.
        description: Markdown shown under the heading.
        robot: The robot (owned by the control thread once the app runs).
        stack: The tasks by priority.
        q0: Configuration at reset.
        targets: Gizmo-driven frame tasks; the first is the one the
            out-of-reach warning watches.
        tracking: Goal tasks whose gain the "tracking gain" slider sets.
        posture: The posture task (its gain has a slider), if any.
        obstacle_task: The obstacle task (add/remove buttons), if any.
        collision_tasks: Obstacle and self-collision tasks: their closest
            points are drawn, their distances have sliders.
        obstacles: Initial obstacles (spheres, draggable).
        spawn: Where "add obstacle" puts the next spheres (cycled).
        obstacle_radius: Radius of added spheres (m).
        planar: Obstacles and targets move in the x-y plane only.
        presets: Label -> order (task names per level).
        default_preset: The preset applied at start.
        camera: ``(position, focus, up)`` for new browser tabs; the app turns the
            view so ``focus`` shows left of the control panel.
        support: The support-polygon task, drawn with the CoM (humanoid).
        relative: The slave's relative task (dual arm), whose gap has a slider.
        reach_tolerance: Error of ``targets[0].task`` above which a stalled
            robot counts as not reaching its target.
        options: Controller options the scene starts with.
    """

    name: str
    title: str
    description: str
    robot: Robot
    stack: Stack
    q0: np.ndarray
    targets: list[Target]
    tracking: list[Task]
    posture: Task | None = None
    obstacle_task: ObstacleLimit | None = None
    collision_tasks: list[Any] = field(default_factory=list)
    obstacles: list[Sphere] = field(default_factory=list)
    spawn: list[np.ndarray] = field(default_factory=list)
    obstacle_radius: float = 0.06
    planar: bool = False
    presets: dict[str, Order] = field(default_factory=dict)
    default_preset: str | None = None
    camera: tuple[Sequence[float], Sequence[float], Sequence[float]] = (
        (1.4, -1.4, 1.0),
        (0.3, 0.0, 0.4),
        (0.0, 0.0, 1.0),
    )
    support: SupportPolygonLimit | None = None
    relative: RelativeFrameTask | None = None
    relative_initial: pin.SE3 | None = None
    reach_tolerance: float = 0.01
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def tasks(self) -> tuple[Task, ...]:
        """Every task of the stack, in priority order."""
        return self.stack.tasks

    def new_obstacle(self, index: int) -> Sphere:
        """A sphere for "add obstacle": the ``index``-th spawn point, cycled."""
        p = self.spawn[index % len(self.spawn)] if self.spawn else np.zeros(3)
        return Sphere(self.obstacle_radius, position=p, name=f"obstacle {index + 1}")


def _pose(translation: Sequence[float], rotation: np.ndarray | None = None) -> pin.SE3:
    return pin.SE3(np.eye(3) if rotation is None else rotation, np.asarray(translation, float))


def _obstacle_presets() -> dict[str, list[list[str]]]:
    """The lecture's swap for a stack joint limits / obstacles / tracking / posture."""
    return {
        "obstacle over tracking": [["joint limits"], ["obstacles"], ["tracking"], ["posture"]],
        "tracking over obstacle": [["joint limits"], ["tracking"], ["obstacles"], ["posture"]],
    }


# ------------------------------------------------------------------------------- panda
PANDA_SPAWN = [
    (0.50, 0.30, 0.50),
    (0.45, -0.30, 0.30),
    (0.30, 0.25, 0.80),
    (0.65, 0.00, 0.15),
    (0.20, -0.35, 0.55),
    (0.40, 0.05, 0.85),
    (0.15, 0.40, 0.35),
]


def panda_scene(*, obstacles: int = 2) -> Scene:
    """The Panda with its meshes, a pose target and draggable obstacle spheres."""
    robot = robots.load("panda")
    state = robot.state(robot.q0)
    start = state.placement(robot.ee_frame)
    target = _pose([0.45, 0.0, 0.40], start.rotation)
    spheres = [
        Sphere(0.07, position=PANDA_SPAWN[i % len(PANDA_SPAWN)], name=f"obstacle {i + 1}")
        for i in range(obstacles)
    ]
    tracking = FrameTask(robot.ee_frame, target, mode="pose", gain=2.0, name="tracking")
    avoid = ObstacleLimit(spheres, d_safe=0.05, d_influence=0.15, gain=0.5)
    limits = JointLimit(robot)
    posture = PostureTask(robot, robot.q0, gain=0.5)
    presets = _obstacle_presets()
    stack = Stack([[limits], [avoid], [tracking], [posture]])
    return Scene(
        name="panda",
        title="Panda: tracking and obstacles",
        description=(
            "Drag the **target** gizmo at the hand and the orange **obstacles**. "
            "Swap *obstacle over tracking* / *tracking over obstacle* and watch the "
            "closest-point segments (red below the safety distance)."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[Target(tracking, target, rotations=True, scale=0.2)],
        tracking=[tracking],
        posture=posture,
        obstacle_task=avoid,
        collision_tasks=[avoid],
        obstacles=spheres,
        spawn=[np.array(p, float) for p in PANDA_SPAWN],
        obstacle_radius=0.07,
        presets=presets,
        default_preset="obstacle over tracking",
        camera=((1.45, -1.0, 0.95), (0.35, 0.0, 0.35), (0.0, 0.0, 1.0)),
    )


# ------------------------------------------------------------------------------ planar
def planar_scene(*, n: int = 4) -> Scene:
    """The lecture's 2-D case: a redundant planar arm, a target and one obstacle."""
    robot = robots.load("planar", n=n)
    reach = 0.5 * n  # link_length 0.5 m
    target = _pose([0.78 * reach, 0.38 * reach, 0.0])
    obstacle = Sphere(0.15, position=[0.68 * reach, 0.14 * reach, 0.0], name="obstacle 1")
    tracking = FrameTask(
        robot.ee_frame, target, mode="position", mask=[True, True, False], gain=2.0,
        name="tracking",
    )  # fmt: skip
    avoid = ObstacleLimit([obstacle], d_safe=0.05, d_influence=0.3, gain=0.5)
    limits = JointLimit(robot)
    posture = PostureTask(robot, robot.q0, gain=0.5)
    presets = _obstacle_presets()
    stack = Stack([[limits], [avoid], [tracking], [posture]])
    return Scene(
        name="planar",
        title=f"Planar {n}-link arm (lecture 4)",
        description=(
            "The lecture's 2-D case. Put the target beside the obstacle and swap the "
            "priorities; pick backend **successive** and lower **α** for the soft blend "  # noqa: RUF001
            "`q̇ = J⁺ẋ + (I − αJ⁺J)φ̇`."  # noqa: RUF001
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[Target(tracking, target, rotations=False, planar=True, scale=0.35)],
        tracking=[tracking],
        posture=posture,
        obstacle_task=avoid,
        collision_tasks=[avoid],
        obstacles=[obstacle],
        spawn=[
            np.array([0.35 * reach, 0.55 * reach, 0.0]),
            np.array([0.9 * reach, 0.1 * reach, 0]),
        ],
        obstacle_radius=0.12,
        planar=True,
        presets=presets,
        default_preset="obstacle over tracking",
        camera=(
            (0.4 * reach, -0.65 * reach, 1.3 * reach),
            (0.4 * reach, 0.2 * reach, 0.0),
            (0, 0, 1),
        ),
    )


# ---------------------------------------------------------------------------- dual arm
def dual_arm_scene(*, spacing: float = 1.0) -> Scene:
    """Two Pandas: drag the master's (right) target, the slave (left) keeps its relative pose."""
    robot = robots.load("dual_panda", spacing=spacing)
    left, right = robot.hand_frames
    state = robot.state(robot.q0)
    master_start = state.placement(right)
    relative = master_start.actInv(state.placement(left))  # slave in master frame at q0
    master = FrameTask(right, master_start, mode="pose", gain=2.0, name="master")
    slave = RelativeFrameTask(left, right, relative, mode="pose", gain=2.0, name="slave")
    collision = SelfCollisionLimit(d_safe=0.05, d_influence=0.15, gain=0.5)
    limits = JointLimit(robot)
    posture = PostureTask(robot, robot.q0, gain=0.5)
    presets = {
        "collision over tracking": [
            ["joint limits"], ["self collision"], ["master"], ["slave"], ["posture"],
        ],
        "tracking over collision": [
            ["joint limits"], ["master"], ["slave"], ["self collision"], ["posture"],
        ],
    }  # fmt: skip
    stack = Stack([[limits], [collision], [master], [slave], [posture]])
    return Scene(
        name="dual_arm",
        title="Dual arm: master and slave",
        description=(
            "Drag the **master's** target (right arm). The left arm follows it at a "
            "fixed relative pose (*slave*); shrink the **hand gap** and the arms must "
            "avoid each other (*self collision*)."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[Target(master, master_start, rotations=True, scale=0.2, label="master target")],
        tracking=[master, slave],
        posture=posture,
        collision_tasks=[collision],
        presets=presets,
        default_preset="collision over tracking",
        camera=((2.0, -1.0, 1.25), (0.25, 0.0, 0.3), (0.0, 0.0, 1.0)),
        relative=slave,
        relative_initial=relative,
    )


# ---------------------------------------------------------------------------- humanoid
def humanoid_scene() -> Scene:
    """The floating-base G1: feet held, CoM kept over the support polygon, a hand dragged."""
    robot = robots.load("humanoid")
    state = robot.state(robot.q0)
    feet = [
        FrameTask(sole, state.placement(sole), mode="pose", gain=5.0, name=f"{side} foot")
        for sole, side in zip(robot.foot_frames, ("left", "right"), strict=True)
    ]
    support = SupportPolygonLimit.from_state(state, margin=0.02)
    hand = robot.hand_frames[1]  # right hand
    start = state.position(hand)
    target = _pose(start + np.array([0.15, 0.0, 0.05]))
    tracking = FrameTask(hand, target, mode="position", gain=2.0, name="tracking")
    limits = JointLimit(robot)
    posture = PostureTask(robot, robot.q0, gain=1.0)
    names = [f.name for f in feet]
    presets = {
        "balance over tracking": [["joint limits"], names, ["support"], ["tracking"], ["posture"]],
        "tracking over balance": [["joint limits"], names, ["tracking"], ["support"], ["posture"]],
    }
    stack = Stack([[limits], feet, [support], [tracking], [posture]])
    return Scene(
        name="humanoid",
        title="Humanoid: balance and reaching",
        description=(
            "Drag the **hand target** far forward or sideways. With *balance over "
            "tracking* the CoM (sphere on the ground) stays inside the support polygon "
            "and the hand stops short; with *tracking over balance* it reaches and the CoM "
            "leaves the polygon (red)."
        ),
        robot=robot,
        stack=stack,
        q0=robot.q0,
        targets=[Target(tracking, target, rotations=False, scale=0.2, label="hand target")],
        tracking=[tracking],
        posture=posture,
        presets=presets,
        default_preset="balance over tracking",
        camera=((1.55, -1.15, 1.15), (0.1, 0.0, 0.55), (0.0, 0.0, 1.0)),
        support=support,
    )


SCENES: dict[str, Callable[..., Scene]] = {
    "panda": panda_scene,
    "planar": planar_scene,
    "dual_arm": dual_arm_scene,
    "humanoid": humanoid_scene,
}
"""Scene name -> builder. ``"panda"`` is the default."""

DEFAULT_SCENE = "panda"


def make_scene(name: str, **options: Any) -> Scene:
    """A fresh scene by name (see :data:`SCENES`).

    Raises:
        ValueError: Unknown scene name (the message lists the scenes).
    """
    try:
        builder = SCENES[name]
    except KeyError:
        raise InvalidOptionError(f"unknown scene {name!r}; choose one of {list(SCENES)}") from None
    return builder(**options)


def interpolate_gap(initial: pin.SE3, gap: float) -> pin.SE3:
    """``initial`` with its translation rescaled to length ``gap`` (m), rotation kept."""
    p = np.array(initial.translation)
    norm = float(np.linalg.norm(p))
    direction = p / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    return pin.SE3(initial.rotation, direction * gap)


__all__ = [
    "DEFAULT_SCENE",
    "SCENES",
    "Scene",
    "Target",
    "interpolate_gap",
    "make_scene",
]
