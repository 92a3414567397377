"""Stack files: a robot, its tasks and obstacles, the stack and the controller in one YAML file.

:func:`load_stack` reads a file into a :class:`StackSetup` (which unpacks
as ``robot, stack, controller``); :func:`save_stack` writes one that loads
back to the same stack. The schema is in ``docs/stacks.md``; in short::

    hqp_stack: 1
    robot: {preset: panda}
    tasks:
      joint limits: {type: joint_limit}
      tracking: {type: frame, frame: panda_hand_tcp, mode: pose, gain: 2.0,
                 target: {position: [0.45, 0.0, 0.40], rotation: start}}
      posture: {type: posture, gain: 0.5}
    stack: tracking / 0.1 * posture << 'joint limits'
    controller: {backend: hqp, dt: 0.01}

A malformed file raises :class:`StackFileError` (an
:class:`hqp.errors.InvalidStackFileError`) naming the file, the key path
and what was expected, before anything is returned: a file loads whole or
not at all.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import inspect
import logging
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import reduce
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
import yaml
from numpy.typing import NDArray

from hqp.control import Controller, ControlOptions
from hqp.errors import HQPError, InvalidOptionError
from hqp.robots import Obstacle, Robot, available_robots, from_urdf, load
from hqp.tasks import ComTask, FrameTask, Limit, Stack, StackItem, Task
from hqp.tasks.expressions import TaskRows, WeightedTask, format_entry, format_stack, parse_stack

from ._reader import Node, StackFileError, parse_yaml
from .entries import (
    ENTRY_TYPES,
    BuildContext,
    DumpContext,
    dump_obstacle,
    entry_type_of,
    read_obstacle,
)
from .motion import Motion

__all__ = [
    "FORMAT_VERSION",
    "Camera",
    "Gizmo",
    "RobotSpec",
    "StackFileError",
    "StackSetup",
    "ViewHints",
    "dump_stack",
    "load_stack",
    "load_stack_text",
    "save_stack",
    "scene_file",
    "scene_files",
]

logger = logging.getLogger(__name__)

#: The version of the format this module reads and writes (the ``hqp_stack`` key).
FORMAT_VERSION = 1

_REQUIRED = ("hqp_stack", "robot", "tasks", "stack")
_OPTIONAL = (
    "name", "description", "obstacles", "inactive", "presets", "default_preset",
    "controller", "view",
)  # fmt: skip
_DEFAULT_DT = 0.01
_DEFAULT_BLEND = 0.3


# ---------------------------------------------------------------------------- typed parts
@dataclass(frozen=True)
class RobotSpec:
    """How a stack file names its robot: a preset, or a URDF (with an SRDF).

    Attributes:
        preset: A name of :func:`hqp.robots.available_robots`, or ``None``.
        urdf: A URDF path as written in the file (relative to the file's folder).
        srdf: An SRDF path (likewise), or ``None``.
        options: Keyword options of :func:`hqp.robots.load` (preset) or
            :func:`hqp.robots.from_urdf` (URDF).
        q0: The start configuration (nq,), or ``None`` for the robot's ``q0``.
    """

    preset: str | None = None
    urdf: str | None = None
    srdf: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    q0: tuple[float, ...] | None = None

    def load(self, base_dir: str | Path | None = None) -> Robot:
        """The robot (URDF and SRDF paths relative to ``base_dir``, default the working folder).

        A preset is loaded once per process and handed out as a
        :meth:`~hqp.robots.Robot.clone` (shared models, its own workspace), so
        loading a file twice does not parse the URDF and fit the meshes twice.

        Raises:
            HQPError: Unknown preset or option, missing file, bad model.
        """
        if self.preset is not None:
            return _preset(self.preset, dict(self.options))
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        options = dict(self.options)
        if "package_dirs" in options:
            options["package_dirs"] = [base / p for p in options["package_dirs"]]
        srdf = None if self.srdf is None else base / self.srdf
        return from_urdf(base / str(self.urdf), srdf=srdf, **options)

    def to_dict(self) -> dict[str, Any]:
        """The ``robot`` section."""
        out: dict[str, Any] = {}
        if self.preset is not None:
            out["preset"] = self.preset
        else:
            out["urdf"] = self.urdf
            if self.srdf is not None:
                out["srdf"] = self.srdf
        if self.options:
            out["options"] = dict(self.options)
        if self.q0 is not None:
            out["q0"] = [float(x) for x in self.q0]
        return out


_PRESETS: dict[tuple[str, str], Robot] = {}
_PRESETS_LOCK = threading.Lock()


def _preset(name: str, options: dict[str, Any]) -> Robot:
    key = (name, repr(sorted(options.items())))
    with _PRESETS_LOCK:
        robot = _PRESETS.get(key)
        if robot is None:
            robot = _PRESETS[key] = load(name, **options)
    return robot.clone()


@dataclass(frozen=True)
class Camera:
    """A viewer's camera: ``position``, ``focus`` (the point looked at), ``up``; world frame, m."""

    position: tuple[float, float, float]
    focus: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Gizmo:
    """A frame task whose target a viewer lets the user drag.

    Attributes:
        task: The task's name (a ``frame`` entry).
        rotations: Offer rotation handles (pose targets).
        planar: Keep the gizmo in the world x-y plane.
        scale: Gizmo size (m).
        label: Shown beside it.
    """

    task: str
    rotations: bool = True
    planar: bool = False
    scale: float = 0.2
    label: str = "target"


@dataclass(frozen=True)
class ViewHints:
    """The ``view`` section: what a viewer (``hqp demo --stack``) shows; no effect on control.

    Attributes:
        title: Heading.
        description: Markdown shown under it.
        camera: Initial camera, or ``None``.
        planar: Targets and obstacles move in the x-y plane only.
        top_view: Look down the z axis (a planar robot).
        gizmos: Draggable frame targets; the first is the one an
            out-of-reach warning watches.
        tracking: Tasks whose gain a "tracking gain" control sets.
        spawn: Where an "add obstacle" control puts new spheres (m, world), cycled.
        obstacle_radius: Radius of added spheres (m).
        reach_tolerance: Error of the first gizmo's task above which a robot
            at rest counts as not reaching its target.
        extra: Keys of a particular viewer, kept as written (the demo's
            ``units``, ``tolerances``, ``ghost``, ...): not checked here.
    """

    title: str | None = None
    description: str | None = None
    camera: Camera | None = None
    planar: bool = False
    top_view: bool = False
    gizmos: tuple[Gizmo, ...] = ()
    tracking: tuple[str, ...] = ()
    spawn: tuple[tuple[float, float, float], ...] = ()
    obstacle_radius: float | None = None
    reach_tolerance: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``view`` section (keys left at their default are left out)."""
        out: dict[str, Any] = {}
        if self.title is not None:
            out["title"] = self.title
        if self.description is not None:
            out["description"] = self.description
        if self.camera is not None:
            out["camera"] = {
                "position": list(self.camera.position),
                "focus": list(self.camera.focus),
                "up": list(self.camera.up),
            }
        if self.planar:
            out["planar"] = True
        if self.top_view:
            out["top_view"] = True
        if self.gizmos:
            out["gizmos"] = [dataclasses.asdict(g) for g in self.gizmos]
        if self.tracking:
            out["tracking"] = list(self.tracking)
        if self.spawn:
            out["spawn"] = [list(p) for p in self.spawn]
        if self.obstacle_radius is not None:
            out["obstacle_radius"] = self.obstacle_radius
        if self.reach_tolerance is not None:
            out["reach_tolerance"] = self.reach_tolerance
        if self.extra:
            out["extra"] = dict(self.extra)
        return out


Order = tuple[tuple[str, ...], ...]


@dataclass(eq=False)
class StackSetup:
    """What a stack file builds: unpacks as ``robot, stack, controller``.

    Attributes:
        name: The file's ``name`` (default: its stem).
        robot: The robot.
        stack: The stack (its entries are the file's tasks, or views of them).
        controller: A :class:`~hqp.control.Controller` of the stack on the robot.
        q0: The start configuration (nq,).
        entries: The file's tasks and limits by name (the tasks themselves:
            ``0.1 * posture`` in the stack is a view of ``entries["posture"]``).
        obstacles: The file's obstacles by name.
        targets: Target at t = 0 by task name: ``pin.SE3`` (frame and
            relative-frame tasks), (3,) (CoM), (nq,) (posture).
        target_motions: Motion of a task's target position, by task name
            (frame and CoM tasks with a ``motion``).
        obstacle_motions: Motion of each obstacle, by name (:class:`Fixed` if none).
        presets: Named orders of the stack's entry names (for a viewer's
            buttons: ``stack.reorder(presets[label])``).
        default_preset: The preset the stack starts in, or ``None``.
        robot_spec: How the file named the robot.
        description: The file's ``description``.
        view: Hints for a viewer.
        path: The file, or ``None`` for text.
    """

    name: str
    robot: Robot
    stack: Stack
    controller: Controller
    q0: NDArray[np.float64]
    entries: Mapping[str, StackItem]
    obstacles: Mapping[str, Obstacle]
    targets: Mapping[str, Any]
    target_motions: Mapping[str, Motion]
    obstacle_motions: Mapping[str, Motion]
    presets: Mapping[str, Order]
    default_preset: str | None
    robot_spec: RobotSpec
    description: str | None = None
    view: ViewHints = field(default_factory=ViewHints)
    path: Path | None = None
    _obstacle_rotations: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)

    def __iter__(self) -> Iterator[Any]:
        """``robot, stack, controller = load_stack(path)``."""
        return iter((self.robot, self.stack, self.controller))

    @property
    def moving(self) -> bool:
        """Whether any target or obstacle has a motion that moves."""
        motions = [*self.target_motions.values(), *self.obstacle_motions.values()]
        return any(m.moving for m in motions)

    def apply_motions(self, t: float) -> None:
        """Put every moving target and obstacle where its motion is at time ``t`` (s).

        A frame target keeps its rotation at t = 0 and, in ``"position"``
        mode, gets the motion's velocity as feed-forward; an obstacle gets its
        velocity too (``Obstacle.set_pose(pose, velocity=...)``), which the
        collision limits use.
        """
        for name, motion in self.target_motions.items():
            if not motion.moving:
                continue
            p, v = motion.sample(t)
            task = self.entries[name]
            if isinstance(task, FrameTask):
                pose = pin.SE3(np.array(self.targets[name].rotation), p)
                task.set_target(pose, velocity=v if task.mode == "position" else None)
            elif isinstance(task, ComTask):
                task.set_target(p)
        for name, motion in self.obstacle_motions.items():
            if not motion.moving:
                continue
            p, v = motion.sample(t)
            rotation = self._obstacle_rotations.get(name, np.eye(3))
            self.obstacles[name].set_pose(pin.SE3(rotation, p), velocity=v)

    def reset(self) -> None:
        """Targets and obstacles back to t = 0, the controller's previous velocity forgotten."""
        for name, target in self.targets.items():
            task = self.entries[name]
            task.set_target(target)  # type: ignore[attr-defined]
        self.apply_motions(0.0)
        self.controller.reset()

    def order(self) -> Order:
        """The stack's entry names per level now."""
        return tuple(tuple(level) for level in self.stack.names())

    def gizmo_targets(self) -> list[tuple[Gizmo, FrameTask, pin.SE3]]:
        """Each of :attr:`view`'s gizmos with its frame task and that task's target at t = 0."""
        out = []
        for gizmo in self.view.gizmos:
            task = self.entries[gizmo.task]
            out.append((gizmo, task, pin.SE3(self.targets[gizmo.task])))  # type: ignore[arg-type]
        return out

    def entries_of_type(self, cls: type[StackItem]) -> list[StackItem]:
        """The file's entries that are ``cls`` instances, in file order (e.g. ``PostureTask``)."""
        return [item for item in self.entries.values() if isinstance(item, cls)]


# ---------------------------------------------------------------------------- scenes
def scene_files() -> dict[str, Path]:
    """The stack files shipped with hqp (the demo's scenes), name -> path.

    ``panda``, ``planar``, ``dual_arm`` and ``humanoid``: each is also an
    example of the format (``hqp run $(python -c ...) --duration 2``).
    """
    root = importlib.resources.files("hqp.stacks") / "scenes"
    files = sorted((p for p in root.iterdir() if p.name.endswith(".yaml")), key=lambda p: p.name)
    return {p.name[: -len(".yaml")]: Path(str(p)) for p in files}


def scene_file(name: str) -> Path:
    """The shipped stack file ``name`` (see :func:`scene_files`).

    Raises:
        InvalidOptionError: Unknown name (the message lists the scenes).
    """
    files = scene_files()
    if name not in files:
        raise InvalidOptionError(f"no shipped stack file {name!r}; scenes: {list(files)}")
    return files[name]


# ---------------------------------------------------------------------------- loading
def load_stack(path: str | Path) -> StackSetup:
    """Read a stack file: the robot, the stack, the controller and what a viewer needs.

    Paths in the file (URDF, SRDF, package folders) are relative to its folder.

    Raises:
        StackFileError: The file is missing or malformed (the message names the
            file, the key path and what was expected); nothing is returned
            half-built.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise StackFileError(str(path), "", f"expected a readable file: {exc.strerror}") from None
    return load_stack_text(text, file=str(path), base_dir=path.parent, path=path)


def load_stack_text(
    text: str,
    *,
    file: str = "<string>",
    base_dir: str | Path | None = None,
    path: Path | None = None,
) -> StackSetup:
    """Read a stack file's text (see :func:`load_stack`).

    Args:
        text: The YAML document.
        file: Its name in error messages.
        base_dir: Folder of relative paths (default: the working folder).
        path: Recorded as :attr:`StackSetup.path`.

    Raises:
        StackFileError: See :func:`load_stack`.
    """
    root = Node(parse_yaml(text, file), "", file)
    top = root.mapping(required=_REQUIRED, optional=_OPTIONAL, what="a stack file")
    version = top["hqp_stack"]
    if version.value != FORMAT_VERSION or isinstance(version.value, bool):
        raise version.error(f"the format version {FORMAT_VERSION}", version.value)
    name = top["name"].string() if "name" in top else (path.stem if path else "stack")
    description = top["description"].string() if "description" in top else None
    spec = _read_robot_spec(top["robot"])
    task_nodes = _read_task_heads(top["tasks"])
    obstacles, obstacle_motions, rotations = _read_obstacles(top.get("obstacles"))
    options, dt, blend_time = _read_controller(top.get("controller"))
    inactive = top["inactive"].strings(what="entry names") if "inactive" in top else []

    robot = _load_robot(spec, top["robot"], base_dir)
    q0 = _start_configuration(robot, spec, top["robot"])
    scratch = robot.clone()  # its own workspace: the start state stays valid while tasks build
    ctx = BuildContext(robot=robot, q0=q0, state=scratch.state(q0), obstacles=obstacles)
    entries: dict[str, StackItem] = {}
    targets: dict[str, Any] = {}
    target_motions: dict[str, Motion] = {}
    for entry_name, (entry_type, keys, node) in task_nodes.items():
        try:
            built = entry_type.read(keys, entry_name, ctx)
            built.item.validate(robot)
        except StackFileError:
            raise
        except HQPError as exc:
            raise node.fail(str(exc)) from None
        entries[entry_name] = built.item
        if built.target is not None:
            targets[entry_name] = built.target
        if built.motion is not None:
            target_motions[entry_name] = built.motion

    stack = _read_stack(top["stack"], entries)
    try:
        stack.bind(robot)  # row subsets of tasks whose size needs the robot
    except HQPError as exc:
        raise top["stack"].fail(str(exc)) from None
    _check_all_used(stack, entries, top["tasks"])
    for i, entry_name in enumerate(inactive):
        try:
            stack.deactivate(entry_name)
        except HQPError as exc:
            raise top["inactive"].child(i, entry_name).fail(str(exc)) from None
    presets = _read_presets(top.get("presets"), stack)
    default_preset = None
    if "default_preset" in top:
        default_preset = top["default_preset"].string(choices=presets)
        if presets[default_preset] != tuple(tuple(level) for level in stack.names()):
            raise top["default_preset"].fail(
                f"expected a preset whose order is the stack's, {stack.names()}; preset "
                f"{default_preset!r} is {[list(level) for level in presets[default_preset]]}"
            )
    view = _read_view(top.get("view"), entries)
    try:
        controller = Controller(robot, stack, dt=dt, blend_time=blend_time, **options)
    except HQPError as exc:
        raise (top.get("controller") or root).fail(str(exc)) from None
    setup = StackSetup(
        name=name,
        robot=robot,
        stack=stack,
        controller=controller,
        q0=q0,
        entries=entries,
        obstacles=obstacles,
        targets=targets,
        target_motions=target_motions,
        obstacle_motions=obstacle_motions,
        presets=presets,
        default_preset=default_preset,
        robot_spec=spec,
        description=description,
        view=view,
        path=path,
        _obstacle_rotations=rotations,
    )
    setup.apply_motions(0.0)
    for entry_name in target_motions:  # the targets at t = 0 are where the motions start
        targets[entry_name] = _current_target(entries[entry_name])
    logger.debug("loaded stack file %s: %s", file, format_stack(stack))
    return setup


def _current_target(task: StackItem) -> Any:
    target = task.target  # type: ignore[attr-defined]
    return pin.SE3(target) if isinstance(target, pin.SE3) else np.array(target)


def _read_robot_spec(node: Node) -> RobotSpec:
    m = node.mapping(optional=("preset", "urdf", "srdf", "options", "q0"), what="a robot")
    if ("preset" in m) == ("urdf" in m):
        raise node.fail("expected one of the keys preset (a robot name) or urdf (a path), not both")
    options: dict[str, Any] = {}
    if "options" in m:
        options = {k: v.value for k, v in m["options"].mapping(what="robot options").items()}
    q0 = None
    if "q0" in m:
        q0 = tuple(float(x) for x in m["q0"].vector(what="numbers (the start configuration)"))
    if "preset" in m:
        preset = m["preset"].string(choices=available_robots())
        if "srdf" in m:
            raise m["srdf"].fail("expected no srdf with a preset (presets bring their own)")
        return RobotSpec(preset=preset, options=options, q0=q0)
    accepted = [
        p.name
        for p in inspect.signature(from_urdf).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY and p.name != "srdf"
    ]
    for key in options:
        if key not in accepted:
            raise (
                m["options"]
                .child(key, None)
                .fail(f"unknown option of from_urdf; expected one of: {', '.join(accepted)}")
            )
    srdf = m["srdf"].string(what="an SRDF path") if "srdf" in m else None
    return RobotSpec(urdf=m["urdf"].string(what="a URDF path"), srdf=srdf, options=options, q0=q0)


def _load_robot(spec: RobotSpec, node: Node, base_dir: str | Path | None) -> Robot:
    m = node.mapping(optional=("preset", "urdf", "srdf", "options", "q0"))
    if spec.urdf is not None:
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        for key, value in (("urdf", spec.urdf), ("srdf", spec.srdf)):
            if value is not None and not (base / value).is_file():
                raise m[key].error(f"an existing {key.upper()} file (relative to {base})", value)
    try:
        return spec.load(base_dir)
    except HQPError as exc:
        key = "options" if isinstance(exc, InvalidOptionError) and "options" in m else ""
        raise (m[key] if key else node).fail(str(exc)) from None


def _start_configuration(robot: Robot, spec: RobotSpec, node: Node) -> NDArray[np.float64]:
    if spec.q0 is None:
        return np.array(robot.q0)
    where = node.mapping(optional=("preset", "urdf", "srdf", "options", "q0"))["q0"]
    if len(spec.q0) != robot.nq:
        raise where.error(f"{robot.nq} numbers (nq of {robot.name})", list(spec.q0))
    try:
        return robot.check_configuration(np.array(spec.q0), what="q0")
    except HQPError as exc:
        raise where.fail(str(exc)) from None


def _read_task_heads(node: Node) -> dict[str, tuple[Any, dict[str, Node], Node]]:
    named = node.named(what="tasks")
    if not named:
        raise node.error("at least one task", node.value)
    out = {}
    for name, entry in named.items():
        head = entry.mapping(what="a task")
        if "type" not in head:
            raise entry.child("type", None).fail(
                f"missing: expected one of {', '.join(ENTRY_TYPES)}"
            )
        kind = head["type"].string(choices=ENTRY_TYPES)
        entry_type = ENTRY_TYPES[kind]
        keys = entry.mapping(optional=("type", *entry_type.keys), what=f"a {kind} entry")
        for required in ("frame", "root"):
            if required in entry_type.keys and required not in keys:
                raise entry.child(required, None).fail(
                    f"missing: a {kind} entry needs a {required}"
                )
        keys.pop("type")
        out[name] = (entry_type, keys, entry)
    return out


def _read_obstacles(
    node: Node | None,
) -> tuple[dict[str, Obstacle], dict[str, Motion], dict[str, NDArray[np.float64]]]:
    obstacles: dict[str, Obstacle] = {}
    motions: dict[str, Motion] = {}
    rotations: dict[str, NDArray[np.float64]] = {}
    if node is None or node.value is None:
        return obstacles, motions, rotations
    for name, entry in node.named(what="obstacles").items():
        obstacle, motion = read_obstacle(name, entry)
        obstacles[name] = obstacle
        motions[name] = motion
        rotations[name] = obstacle.rotation
    return obstacles, motions, rotations


def _field_kind(f: dataclasses.Field) -> tuple[str, bool]:
    text = str(f.type)
    optional = "None" in text
    for kind in ("bool", "float", "int", "str"):
        if kind in text:
            return kind, optional
    return "any", optional  # pragma: no cover - every ControlOptions field has one of these


def _read_controller(node: Node | None) -> tuple[dict[str, Any], float, float]:
    if node is None or node.value is None:
        return {}, _DEFAULT_DT, _DEFAULT_BLEND
    fields = {f.name: f for f in dataclasses.fields(ControlOptions)}
    m = node.mapping(optional=("dt", "blend_time", *fields), what="controller options")
    dt = m["dt"].positive(what="a control period > 0 (s)") if "dt" in m else _DEFAULT_DT
    blend = _DEFAULT_BLEND
    if "blend_time" in m:
        blend = m["blend_time"].number(what="a blend time ≥ 0 (s)")
        if blend < 0:
            raise m["blend_time"].error("a blend time ≥ 0 (s)", blend)
    options: dict[str, Any] = {}
    for key, f in fields.items():
        if key not in m:
            continue
        sub = m[key]
        kind, optional = _field_kind(f)
        if sub.value is None:
            if not optional:
                raise sub.error(f"a {kind} (this option cannot be null)", None)
            options[key] = None
        elif kind == "bool":
            options[key] = sub.boolean()
        elif kind in ("float", "int"):
            options[key] = sub.number(what="a number")
        elif kind == "str":
            options[key] = sub.string()
        else:  # pragma: no cover
            options[key] = sub.value
    backend = {"backend": options["backend"]} if "backend" in options else {}
    for key, value in options.items():
        try:
            ControlOptions(**{**backend, key: value}).validated()
        except HQPError as exc:
            raise m[key].fail(str(exc)) from None
    try:
        ControlOptions(**options).validated()
    except HQPError as exc:
        raise node.fail(str(exc)) from None
    return options, dt, blend


def _read_level(node: Node, entries: Mapping[str, StackItem]) -> Stack:
    values = node.value if isinstance(node.value, list) else [node.value]
    where = node.items(what="entries") if isinstance(node.value, list) else [node]
    if not values:
        raise node.error("a level: an entry name or expression, or a list of them", node.value)
    parts = []
    for sub in where:
        if not isinstance(sub.value, str):
            raise sub.error("an entry name or expression (a string)", sub.value)
        try:
            part = parse_stack(sub.value, entries)
        except HQPError as exc:
            raise sub.fail(str(exc)) from None
        if len(part.levels) != 1:
            raise sub.error("one level (the list gives the levels; use + inside one)", sub.value)
        parts.append(part)
    try:
        return reduce(lambda a, b: a + b, parts)
    except HQPError as exc:
        raise node.fail(str(exc)) from None


def _read_stack(node: Node, entries: Mapping[str, StackItem]) -> Stack:
    if isinstance(node.value, str):
        try:
            return parse_stack(node.value, entries)
        except HQPError as exc:
            raise node.fail(str(exc)) from None
    levels = [_read_level(sub, entries) for sub in node.items(what="levels", min_length=1)]
    try:
        return reduce(lambda a, b: a / b, levels)
    except HQPError as exc:
        raise node.fail(str(exc)) from None


def _base(item: StackItem) -> StackItem:
    return item.base if isinstance(item, (WeightedTask, TaskRows)) else item


def _check_all_used(stack: Stack, entries: Mapping[str, StackItem], node: Node) -> None:
    used = {id(_base(t)) for t in stack.tasks}
    for name, item in entries.items():
        if id(item) not in used:
            raise node.child(name, None).fail(
                f"defined but not in the stack ({format_stack(stack)}); use it or remove it"
            )


def _read_order(node: Node, stack: Stack) -> Order:
    by_name = {t.name: t for t in stack.tasks}
    if isinstance(node.value, str):
        try:
            parsed = parse_stack(node.value, by_name)
        except HQPError as exc:
            raise node.fail(str(exc)) from None
        for t in parsed.tasks:
            if by_name.get(t.name) is not t:
                raise node.fail(
                    f"expected an order of the stack's entries; {format_entry(t)} is not one "
                    "(weights and row subsets belong in the stack)"
                )
        order = tuple(tuple(t.name for t in level) for level in parsed.levels)
    else:
        levels = node.items(what="levels (lists of entry names)", min_length=1)
        order = tuple(
            tuple(sub.strings(what="entry names")) if isinstance(sub.value, list)
            else (sub.string(what="an entry name"),)
            for sub in levels
        )  # fmt: skip
    flat = [n for level in order for n in level]
    if sorted(flat) != sorted(by_name) or any(not level for level in order):
        raise node.error(f"every entry of the stack once, {sorted(by_name)}", flat)
    return order


def _read_presets(node: Node | None, stack: Stack) -> dict[str, Order]:
    if node is None or node.value is None:
        return {}
    return {label: _read_order(sub, stack) for label, sub in node.named(what="presets").items()}


def _vector3(node: Node) -> tuple[float, float, float]:
    x, y, z = node.vector(3, what="numbers (m)")
    return (float(x), float(y), float(z))


def _read_view(node: Node | None, entries: Mapping[str, StackItem]) -> ViewHints:
    if node is None or node.value is None:
        return ViewHints()
    keys = ("title", "description", "camera", "planar", "top_view", "gizmos", "tracking",
            "spawn", "obstacle_radius", "reach_tolerance", "extra")  # fmt: skip
    m = node.mapping(optional=keys, what="view hints")
    camera = None
    if "camera" in m:
        c = m["camera"].mapping(required=("position", "focus"), optional=("up",), what="a camera")
        up = _vector3(c["up"]) if "up" in c else (0.0, 0.0, 1.0)
        camera = Camera(_vector3(c["position"]), _vector3(c["focus"]), up)
    gizmos = []
    if "gizmos" in m:
        for sub in m["gizmos"].items(what="gizmos"):
            g = sub.mapping(
                required=("task",), optional=("rotations", "planar", "scale", "label"),
                what="a gizmo",
            )  # fmt: skip
            task = g["task"].string(
                choices=[n for n, t in entries.items() if isinstance(t, FrameTask)]
            )
            gizmos.append(
                Gizmo(
                    task=task,
                    rotations=g["rotations"].boolean() if "rotations" in g else True,
                    planar=g["planar"].boolean() if "planar" in g else False,
                    scale=g["scale"].positive(what="a size > 0 (m)") if "scale" in g else 0.2,
                    label=g["label"].string() if "label" in g else "target",
                )
            )
    tracking: tuple[str, ...] = ()
    if "tracking" in m:
        names = m["tracking"].strings(what="task names")
        goals = [k for k, t in entries.items() if isinstance(t, Task)]
        for i, n in enumerate(names):
            if n not in goals:
                raise m["tracking"].child(i, n).error(f"a task of the file ({', '.join(goals)})", n)
        tracking = tuple(names)
    spawn = ()
    if "spawn" in m:
        spawn = tuple(_vector3(sub) for sub in m["spawn"].items(what="positions [x, y, z] (m)"))
    extra: dict[str, Any] = {}
    if "extra" in m and m["extra"].value is not None:
        extra = {k: v.value for k, v in m["extra"].mapping(what="viewer options").items()}
    return ViewHints(
        extra=extra,
        title=m["title"].string() if "title" in m else None,
        description=m["description"].string() if "description" in m else None,
        camera=camera,
        planar=m["planar"].boolean() if "planar" in m else False,
        top_view=m["top_view"].boolean() if "top_view" in m else False,
        gizmos=tuple(gizmos),
        tracking=tracking,
        spawn=spawn,
        obstacle_radius=(
            m["obstacle_radius"].positive(what="a radius > 0 (m)")
            if "obstacle_radius" in m
            else None
        ),
        reach_tolerance=(
            m["reach_tolerance"].positive(what="an error > 0") if "reach_tolerance" in m else None
        ),
    )


# ---------------------------------------------------------------------------- saving
def _bases(stack: Stack) -> dict[str, StackItem]:
    out: dict[str, StackItem] = {}
    for t in stack.tasks:
        base = _base(t)
        if base.name in out and out[base.name] is not base:
            raise InvalidOptionError(
                f"two different entries are named {base.name!r}: a stack file names each once"
            )
        out[base.name] = base
    return out


def dump_stack(
    source: StackSetup | Stack,
    *,
    robot: RobotSpec | str | None = None,
    controller: Controller | None = None,
    style: Literal["expression", "levels"] = "expression",
) -> str:
    """The text of a stack file for ``source`` (see :func:`save_stack`)."""
    if isinstance(source, StackSetup):
        setup: StackSetup | None = source
        stack, spec, ctrl = source.stack, source.robot_spec, controller or source.controller
        robot_obj, q0 = source.robot, source.q0
    elif isinstance(source, Stack):
        setup, stack, ctrl = None, source, controller
        if robot is None:
            raise InvalidOptionError("save_stack(stack, ...) needs robot= (a RobotSpec or preset)")
        spec = RobotSpec(preset=robot) if isinstance(robot, str) else robot
        robot_obj = ctrl.robot if ctrl is not None else spec.load()
        q0 = np.array(spec.q0) if spec.q0 is not None else np.array(robot_obj.q0)
    else:
        raise InvalidOptionError(
            f"save_stack needs a StackSetup or an hqp.tasks.Stack, got {type(source).__name__}"
        )
    if style not in ("expression", "levels"):
        raise InvalidOptionError(f"style must be 'expression' or 'levels', got {style!r}")
    motions = dict(setup.target_motions) if setup else {}
    dctx = DumpContext(robot=robot_obj, q0=q0, motions=motions)

    doc: dict[str, Any] = {"hqp_stack": FORMAT_VERSION}
    if setup is not None:
        doc["name"] = setup.name
        if setup.description is not None:
            doc["description"] = setup.description
    doc["robot"] = spec.to_dict()

    bases = _bases(stack)
    obstacles: dict[str, Obstacle] = {}
    for base in bases.values():
        for ob in getattr(base, "obstacles", ()) if isinstance(base, Limit) else ():
            if ob.name in obstacles and obstacles[ob.name] is not ob:
                raise InvalidOptionError(
                    f"two different obstacles are named {ob.name!r}: a stack file names each once"
                )
            obstacles[ob.name] = ob
    if setup is not None:
        for name, ob in setup.obstacles.items():
            obstacles.setdefault(name, ob)
    if obstacles:
        obstacle_motions = setup.obstacle_motions if setup else {}
        doc["obstacles"] = {
            name: dump_obstacle(ob, obstacle_motions.get(name)) for name, ob in obstacles.items()
        }
    tasks: dict[str, Any] = {}
    for name, base in bases.items():
        entry_type = entry_type_of(base)
        if entry_type is None:
            raise InvalidOptionError(
                f"cannot write {base!r}: a {type(base).__name__} is not a stack-file type; "
                f"types: {', '.join(ENTRY_TYPES)}"
            )
        tasks[name] = {"type": entry_type.name, **entry_type.write(base, dctx)}
    doc["tasks"] = tasks
    if style == "expression":
        doc["stack"] = format_stack(stack)
    else:
        doc["stack"] = [[format_entry(t) for t in level] for level in stack.levels]
    inactive = [t.name for t in stack.tasks if not stack.is_active(t.name)]
    if inactive:
        doc["inactive"] = inactive
    if setup is not None and setup.presets:
        doc["presets"] = {k: [list(level) for level in v] for k, v in setup.presets.items()}
        if setup.default_preset is not None and setup.presets.get(setup.default_preset) == tuple(
            tuple(level) for level in stack.names()
        ):
            doc["default_preset"] = setup.default_preset
    if ctrl is not None:
        options = dataclasses.asdict(ctrl.options)
        doc["controller"] = {"dt": ctrl.dt, "blend_time": ctrl.blend_time, **options}
    if setup is not None:
        view = setup.view.to_dict()
        if view:
            doc["view"] = view
    text = yaml.dump(doc, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100)
    return "# hqp stack file (format: docs/stacks.md)\n" + text


class _Dumper(yaml.SafeDumper):
    """Mappings in block style, lists of plain values in flow style (``[0.45, 0.0, 0.4]``)."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    flat = all(not isinstance(x, (list, dict)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat)


def _represent_dict(dumper: yaml.SafeDumper, data: dict[str, Any]) -> yaml.Node:
    return dumper.represent_mapping("tag:yaml.org,2002:map", data, flow_style=False)


_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(dict, _represent_dict)


def save_stack(
    path: str | Path,
    source: StackSetup | Stack,
    *,
    robot: RobotSpec | str | None = None,
    controller: Controller | None = None,
    style: Literal["expression", "levels"] = "expression",
) -> Path:
    """Write a stack file that :func:`load_stack` reads back to the same stack.

    Everything is written explicitly (every parameter, targets as absolute
    poses, the controller's options), so the file does not depend on the
    defaults of the version that reads it. Targets and obstacles are written
    where they are now; their motions as loaded.

    Args:
        path: The file to write (its folder must exist).
        source: A :class:`StackSetup` (from :func:`load_stack`, possibly
            changed since: reordered, gains, targets), or a bare
            :class:`~hqp.tasks.Stack`.
        robot: For a bare stack: the robot as a :class:`RobotSpec` or a preset
            name. URDF paths are written as given (relative to the file's folder).
        controller: The controller whose options to write (default: the
            setup's; none for a bare stack).
        style: ``"expression"`` writes ``stack`` as an expression,
            ``"levels"`` as a list of levels.

    Returns:
        The path written.

    Raises:
        InvalidOptionError: An entry of a type a stack file cannot hold, or
            two entries (or obstacles) of one name.
    """
    text = dump_stack(source, robot=robot, controller=controller, style=style)
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path
