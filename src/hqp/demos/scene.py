"""What a demo scene is: a robot, its tasks in priority order, and what the user can drag.

A :class:`Scene` is plain wiring of :mod:`hqp.robots`, :mod:`hqp.tasks` and
:mod:`hqp.control`; it holds no kinematics or solver code. The builders in
:mod:`hqp.demos.scenes` and :mod:`hqp.demos.lecture` make a fresh one every
time, so switching scenes back and forth starts clean.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pinocchio as pin

from hqp.robots import Robot, Sphere
from hqp.tasks import (
    ObstacleLimit,
    RelativeFrameTask,
    SelfCollisionLimit,
    Stack,
    StackItem,
    SupportPolygonLimit,
    Task,
)

if TYPE_CHECKING:
    from hqp.control import TorqueController

    from .lecture import CSpaceSetup

__all__ = [
    "Entry",
    "Order",
    "Scene",
    "Slider",
    "Target",
    "TorqueSetup",
    "interpolate_gap",
    "pose",
]

Order = list[list[str]]


@dataclass
class Target:
    """A task target the user drags with a transform gizmo.

    Attributes:
        task: The frame task driven by the gizmo (``set_target(SE3)``).
        initial: The target at reset (``pin.SE3``).
        rotations: Whether the gizmo offers rotation handles (pose tasks).
        planar: Restrict the gizmo to the world x-y plane (the planar arm).
        scale: Gizmo size (m).
        label: Shown in the panel and the scene.
        watch: Name of the stack entry whose status the marker shows (default
            ``task.name``).
        point: The task's target is a point (``set_target(position)``, e.g. a
            :class:`hqp.tasks.ComTask`), not a pose.
    """

    task: Any
    initial: pin.SE3
    rotations: bool = True
    planar: bool = False
    scale: float = 0.2
    label: str = "target"
    watch: str | None = None
    point: bool = False

    @property
    def entry(self) -> str:
        """The stack entry this target belongs to."""
        return self.watch or self.task.name

    def set(self, M: pin.SE3) -> None:
        """Give the task the new target."""
        self.task.set_target(np.array(M.translation) if self.point else M)


@dataclass(frozen=True)
class Entry:
    """How the panel shows one stack entry.

    Attributes:
        name: Entry name (as in the stack and ``StepResult.errors``).
        kind: ``"goal"``, ``"regularization"`` (tasks) or ``"constraint"`` (limits).
        tolerance: Below this figure a task counts as met, a limit as held.
        unit: Unit of the figure (``"m"``, ``"rad"``, ``"m, rad"``).
    """

    name: str
    kind: str
    tolerance: float
    unit: str


@dataclass
class Slider:
    """An extra parameter slider of a scene (its ``apply`` runs in the control thread).

    Attributes:
        key: Key in ``Panel.sliders``.
        label: Slider label.
        low, high, step: Range and step.
        value: Initial value.
        apply: Called with the new value at the start of a tick.
        hint: Tooltip.
    """

    key: str
    label: str
    low: float
    high: float
    step: float
    value: float
    apply: Callable[[float], None]
    hint: str | None = None


@dataclass
class TorqueSetup:
    """A torque-level scene: the lecture's virtual-force / impedance controller.

    Attributes:
        controller: The :class:`hqp.control.TorqueController` (its ``repulsion``
            holds the obstacles).
        make_controller: Builds an independent controller on a robot clone with
            the same obstacles (the ghost's), given a scheme.
        tracking: The frame task whose target the gizmo moves: the controller
            tracks its target; the stack holds it (and an obstacle limit) only
            to report errors and distances, it is not solved.
        substep: Forward-dynamics step (s); a tick integrates as many as fit.
    """

    controller: TorqueController
    make_controller: Callable[[Robot, str], TorqueController]
    tracking: Task
    substep: float = 0.004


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
        targets: Gizmo-driven targets; their markers show their task's status.
        tracking: Goal tasks whose gain the "tracking gain" slider sets.
        posture: The posture task (its gain has a slider), if any.
        obstacle_task: The obstacle limit (add/remove buttons), if any.
        collision_tasks: Obstacle and self-collision limits: their closest
            points are drawn, their distances have sliders.
        obstacles: Initial obstacles (spheres, draggable).
        spawn: Where "add obstacle" puts the next spheres (cycled).
        obstacle_radius: Radius of added spheres (m).
        planar: Obstacles and targets move in the x-y plane only.
        top_view: Start new tabs looking straight down (the planar scenes).
        presets: Label -> order (task names per level).
        default_preset: The preset applied at start.
        camera: ``(position, focus, up)`` for new browser tabs; the app turns the
            view so ``focus`` shows between the readouts and the control panel.
        support: The support-polygon limit, drawn with the CoM.
        relative: The slave's relative task (dual arm), whose gap has a slider.
        relative_initial: Its target at reset.
        tolerances: Entry name -> tolerance of its figure (defaults: 1 cm for
            goal tasks, 1 mm for limits, 0.1 for regularisation tasks).
        units: Entry name -> unit of its figure (default ``"m"``).
        options: Controller options the scene starts with.
        sliders: Extra parameter sliders.
        buttons: Extra buttons, label -> action (run in the control thread).
        on_tick: Called as ``on_tick(t, dt)`` before each controller step
            (targets that move by themselves: the skiing lean, a planned path).
        on_reset: Called by *Reset*.
        ghost: Default comparison for the ghost, e.g. ``{"backend": "successive"}``
            or ``{"order": "tracking over obstacle"}``.
        torque: Set for a torque-level scene (no stack solve: the lecture's schemes).
        cspace: Set for the configuration-space scene (the map drawn beside the arm).
        decorations: Static scene objects, e.g. ``{"kind": "box", "name": "ski",
            "dimensions": (1.2, 0.1, 0.01), "position": (0, 0, 0), "color": (30, 90, 200)}``.
    """

    name: str
    title: str
    description: str
    robot: Robot
    stack: Stack
    q0: np.ndarray
    targets: list[Target] = field(default_factory=list)
    tracking: list[Task] = field(default_factory=list)
    posture: Task | None = None
    obstacle_task: ObstacleLimit | None = None
    collision_tasks: list[ObstacleLimit | SelfCollisionLimit] = field(default_factory=list)
    obstacles: list[Sphere] = field(default_factory=list)
    spawn: list[np.ndarray] = field(default_factory=list)
    obstacle_radius: float = 0.06
    planar: bool = False
    top_view: bool = False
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
    tolerances: dict[str, float] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    sliders: list[Slider] = field(default_factory=list)
    buttons: dict[str, Callable[[], None]] = field(default_factory=dict)
    on_tick: Callable[[float, float], None] | None = None
    on_reset: Callable[[], None] | None = None
    ghost: dict[str, str] = field(default_factory=dict)
    torque: TorqueSetup | None = None
    cspace: CSpaceSetup | None = None
    decorations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def tasks(self) -> tuple[StackItem, ...]:
        """Every entry of the stack, in priority order."""
        return self.stack.tasks

    @property
    def driver(self) -> Literal["velocity", "torque"]:
        """How the scene is driven: the velocity controller, or the torque schemes."""
        return "torque" if self.torque is not None else "velocity"

    @property
    def reach_tolerance(self) -> float:
        """Tolerance of the first target's task (m)."""
        return self.entry(self.targets[0].entry).tolerance if self.targets else 0.01

    def entry(self, name: str) -> Entry:
        """How entry ``name`` is shown (kind, tolerance, unit)."""
        item = self.stack.task(name)
        kind = item.kind
        default = {"goal": 0.01, "constraint": 1e-3}.get(kind, 0.1)
        unit = self.units.get(name, "rad" if kind == "regularization" else "m")
        return Entry(name, kind, float(self.tolerances.get(name, default)), unit)

    @property
    def entries(self) -> list[Entry]:
        """Every entry, in priority order."""
        return [self.entry(item.name) for item in self.tasks]

    @property
    def has_collision_limit(self) -> bool:
        """Whether the lecture's obstacle formulas apply (a collision limit in the stack)."""
        return bool(self.collision_tasks) and self.torque is None

    def new_obstacle(self, index: int) -> Sphere:
        """A sphere for "add obstacle": the ``index``-th spawn point, cycled."""
        p = self.spawn[index % len(self.spawn)] if self.spawn else np.zeros(3)
        return Sphere(self.obstacle_radius, position=p, name=f"obstacle {index + 1}")


def pose(translation: Sequence[float], rotation: np.ndarray | None = None) -> pin.SE3:
    """``pin.SE3`` from a translation and an optional rotation matrix."""
    return pin.SE3(np.eye(3) if rotation is None else rotation, np.asarray(translation, float))


def interpolate_gap(initial: pin.SE3, gap: float) -> pin.SE3:
    """``initial`` with its translation rescaled to length ``gap`` (m), rotation kept."""
    p = np.array(initial.translation)
    norm = float(np.linalg.norm(p))
    direction = p / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    return pin.SE3(initial.rotation, direction * gap)


def finite_or(value: float, default: float) -> float:
    """``value`` if finite, else ``default``."""
    return value if math.isfinite(value) else default
