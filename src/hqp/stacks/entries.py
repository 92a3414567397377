"""The entry types of a stack file's ``tasks`` section: how each is read and written.

Each :class:`EntryType` maps a ``type`` key to a class of :mod:`hqp.tasks`,
reads its keys (with the class's own defaults for the keys left out) and
writes them back. Targets given as ``start`` are taken at the file's start
configuration ``q0``. :data:`ENTRY_TYPES` is the registry; the schema of
each type is in ``docs/stacks.md``.
"""

from __future__ import annotations

import re
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hqp.errors import HQPError
from hqp.robots import Box, Capsule, Obstacle, Robot, RobotState, Sphere
from hqp.tasks import (
    ComTask,
    FrameTask,
    JointLimit,
    JointRangeTask,
    ManipulabilityTask,
    ObstacleLimit,
    PostureTask,
    RelativeFrameTask,
    SelfCollisionLimit,
    StackItem,
    SupportPolygonLimit,
)

from ._reader import Node
from .motion import Fixed, Motion, read_motion

__all__ = [
    "ENTRY_TYPES",
    "OBSTACLE_SHAPES",
    "BuildContext",
    "Built",
    "DumpContext",
    "EntryType",
    "dump_obstacle",
    "dump_pose",
    "entry_type_of",
    "read_obstacle",
    "read_pose",
]

_ALIAS = re.compile(r"\$(ee_frame|hand_frames\[(\d+)\]|foot_frames\[(\d+)\])\Z")

# Construction keywords a class does not keep as attributes, recorded for the
# entries a file built, so that writing them back is exact.
_BUILT_WITH: weakref.WeakKeyDictionary[StackItem, dict[str, Any]] = weakref.WeakKeyDictionary()


@dataclass
class BuildContext:
    """What the readers of entries share.

    Attributes:
        robot: The robot.
        q0: The start configuration (nq,).
        state: Kinematics at ``q0`` (on a clone of ``robot``, so it stays valid).
        obstacles: The file's obstacles by name.
    """

    robot: Robot
    q0: NDArray[np.float64]
    state: RobotState
    obstacles: Mapping[str, Obstacle]


@dataclass
class DumpContext:
    """What the writers of entries share: the start configuration and the motions by task name."""

    robot: Robot
    q0: NDArray[np.float64]
    motions: Mapping[str, Motion] = field(default_factory=dict)


@dataclass
class Built:
    """An entry read from a file, with its target at the start and the target's motion."""

    item: StackItem
    target: Any = None
    motion: Motion | None = None


@dataclass(frozen=True)
class EntryType:
    """One ``type`` of the ``tasks`` section.

    Attributes:
        name: The ``type`` key.
        cls: The class it builds.
        keys: The keys it takes besides ``type``.
        read: ``(keys, entry name, context) -> Built``.
        write: ``(entry, context) -> keys`` (without ``type``).
    """

    name: str
    cls: type[StackItem]
    keys: tuple[str, ...]
    read: Callable[[dict[str, Node], str, BuildContext], Built]
    write: Callable[[Any, DumpContext], dict[str, Any]]


# ---------------------------------------------------------------------------- helpers
def _floats(a: Any) -> Any:
    return np.asarray(a, dtype=float).tolist()


def _frame(node: Node, robot: Robot) -> str:
    name = node.string(what="a frame name")
    if name.startswith("$"):
        m = _ALIAS.match(name)
        if m is None:
            raise node.error("a frame name, or $ee_frame, $hand_frames[i] or $foot_frames[i]", name)
        if m.group(1) == "ee_frame":
            return robot.ee_frame
        frames = robot.hand_frames if m.group(2) is not None else robot.foot_frames
        i = int(m.group(2) if m.group(2) is not None else m.group(3))
        if i >= len(frames):
            raise node.error(f"an index below {len(frames)} ({robot.name}: {list(frames)})", name)
        return frames[i]
    try:
        robot.frame_id(name)
    except HQPError as exc:
        raise node.fail(f"expected a frame of {robot.name}: {exc}") from None
    return name


def _gain_weight(m: dict[str, Node], *, weight: bool = True) -> dict[str, float]:
    out = {}
    if "gain" in m:
        out["gain"] = m["gain"].positive(what="a gain > 0 (1/s)")
    if weight and "weight" in m:
        out["weight"] = m["weight"].positive(what="a weight > 0")
    return out


def _rotation(m: dict[str, Node], node: Node, start: NDArray[np.float64]) -> NDArray[np.float64]:
    given = [k for k in ("rotation", "rpy", "quaternion") if k in m]
    if len(given) > 1:
        raise node.fail(f"expected one of rotation, rpy, quaternion, got {', '.join(given)}")
    if not given:
        return np.array(start)
    key = given[0]
    if key == "rpy":
        return np.array(pin.rpy.rpyToMatrix(*m["rpy"].vector(3, what="angles (rad)")))
    if key == "quaternion":
        x, y, z, w = m["quaternion"].vector(4, what="numbers x, y, z, w")
        norm = float(np.sqrt(x * x + y * y + z * z + w * w))
        if abs(norm - 1.0) > 1e-6:
            raise m["quaternion"].error("a unit quaternion [x, y, z, w]", m["quaternion"].value)
        return np.array(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())
    value = m["rotation"].value
    if value == "start":
        return np.array(start)
    if value == "identity":
        return np.eye(3)
    R = m["rotation"].matrix(3, 3)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise m["rotation"].error(
            "a rotation matrix (orthonormal, det +1), start or identity", value
        )
    return R


_POSE_KEYS = ("position", "offset", "rotation", "rpy", "quaternion")


def read_pose(node: Node, start: pin.SE3) -> pin.SE3:
    """A pose: ``start``, 3 numbers (a position, ``start``'s rotation), or a mapping.

    The mapping's keys: ``position`` (m, default ``start``'s), ``offset`` (m,
    added), and one of ``rotation`` (3x3, ``start`` or ``identity``), ``rpy``
    (rad, roll-pitch-yaw) or ``quaternion`` ([x, y, z, w]); default ``start``'s.
    """
    if node.value is None or node.value == "start":
        return pin.SE3(start)
    if isinstance(node.value, list):
        return pin.SE3(np.array(start.rotation), node.vector(3, what="numbers (m)"))
    if isinstance(node.value, str):
        raise node.error("start, a position [x, y, z] (m) or a mapping", node.value)
    m = node.mapping(optional=_POSE_KEYS, what="a pose")
    p = m["position"].vector(3, what="numbers (m)") if "position" in m else start.translation
    if "offset" in m:
        p = p + m["offset"].vector(3, what="numbers (m)")
    return pin.SE3(_rotation(m, node, np.array(start.rotation)), np.array(p, dtype=float))


def dump_pose(pose: pin.SE3) -> dict[str, Any]:
    """``{"position": [...], "rotation": identity | 3x3}`` (exact: no conversion)."""
    R = np.array(pose.rotation)
    rotation: Any = "identity" if np.array_equal(R, np.eye(3)) else _floats(R)
    return {"position": _floats(pose.translation), "rotation": rotation}


def _motion(m: dict[str, Node], initial: NDArray[np.float64]) -> Motion | None:
    return read_motion(m["motion"], initial) if "motion" in m else None


def _with_motion(out: dict[str, Any], name: str, ctx: DumpContext) -> dict[str, Any]:
    motion = ctx.motions.get(name)
    if motion is not None and not isinstance(motion, Fixed):
        out["motion"] = motion.to_dict()
    return out


# ---------------------------------------------------------------------------- tasks
def _read_frame(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    frame = _frame(m["frame"], ctx.robot)
    mode = m["mode"].string(choices=("position", "orientation", "pose")) if "mode" in m else "pose"
    start = ctx.state.placement(frame)
    target = read_pose(m["target"], start) if "target" in m else pin.SE3(start)
    kwargs: dict[str, Any] = _gain_weight(m)
    if "mask" in m:
        size = 6 if mode == "pose" else 3
        value = m["mask"].value
        if not (
            isinstance(value, list)
            and len(value) == size
            and all(isinstance(b, bool) for b in value)
        ):
            raise m["mask"].error(f"{size} booleans for mode {mode!r}", value)
        kwargs["mask"] = np.array(value, dtype=bool)
    task = FrameTask(frame, target, mode=mode, name=name, **kwargs)  # type: ignore[arg-type]
    motion = _motion(m, target.translation)
    return Built(task, pin.SE3(target), motion)


def _write_frame(task: FrameTask, ctx: DumpContext) -> dict[str, Any]:
    out: dict[str, Any] = {"frame": task.frame, "mode": task.mode, "target": dump_pose(task.target)}
    if not task.mask.all():
        out["mask"] = [bool(b) for b in task.mask]
    out.update(gain=task.gain, weight=task.weight)
    return _with_motion(out, task.name, ctx)


def _read_relative(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    frame = _frame(m["frame"], ctx.robot)
    root = _frame(m["root"], ctx.robot)
    mode = m["mode"].string(choices=("pose", "position")) if "mode" in m else "pose"
    start = ctx.state.placement(root).actInv(ctx.state.placement(frame))
    target = read_pose(m["target"], start) if "target" in m else pin.SE3(start)
    task = RelativeFrameTask(frame, root, target, mode=mode, name=name, **_gain_weight(m))  # type: ignore[arg-type]
    return Built(task, pin.SE3(target))


def _write_relative(task: RelativeFrameTask, ctx: DumpContext) -> dict[str, Any]:
    return {
        "frame": task.frame,
        "root": task.root,
        "mode": task.mode,
        "target": dump_pose(task.target),
        "gain": task.gain,
        "weight": task.weight,
    }


def _read_com(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    start = np.array(ctx.state.com, dtype=float)
    if "target" in m:
        target = read_pose(m["target"], pin.SE3(np.eye(3), start)).translation
    else:
        target = start
    axes = m["axes"].string(choices=("xyz", "xy")) if "axes" in m else "xyz"
    task = ComTask(target, axes=axes, name=name, **_gain_weight(m))  # type: ignore[arg-type]
    return Built(task, np.array(task.target), _motion(m, np.array(task.target)))


def _write_com(task: ComTask, ctx: DumpContext) -> dict[str, Any]:
    out = {
        "target": _floats(task.target),
        "axes": task.axes,
        "gain": task.gain,
        "weight": task.weight,
    }
    return _with_motion(out, task.name, ctx)


def _read_posture(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    target = ctx.q0
    if "target" in m and m["target"].value != "start":
        target = m["target"].vector(ctx.robot.nq, what=f"numbers (nq = {ctx.robot.nq}), or start")
    task = PostureTask(ctx.robot, target, name=name, **_gain_weight(m))
    return Built(task, np.array(task.target))


def _write_posture(task: PostureTask, ctx: DumpContext) -> dict[str, Any]:
    target: Any = "start" if np.array_equal(task.target, ctx.q0) else _floats(task.target)
    return {"target": target, "gain": task.gain, "weight": task.weight}


def _read_joint_range(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    return Built(JointRangeTask(ctx.robot, name=name, **_gain_weight(m)))


def _write_joint_range(task: JointRangeTask, ctx: DumpContext) -> dict[str, Any]:
    return {"gain": task.gain, "weight": task.weight}


def _read_manipulability(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    frame = _frame(m["frame"], ctx.robot)
    kwargs: dict[str, Any] = _gain_weight(m)
    if "axes" in m:
        value = m["axes"].value
        if not (
            isinstance(value, list)
            and value
            and all(isinstance(a, int) and not isinstance(a, bool) for a in value)
        ):
            raise m["axes"].error(
                "a list of distinct indices in 0..5 ([vx, vy, vz, wx, wy, wz])", value
            )
        kwargs["axes"] = tuple(value)
    return Built(ManipulabilityTask(ctx.robot, frame, name=name, **kwargs))


def _write_manipulability(task: ManipulabilityTask, ctx: DumpContext) -> dict[str, Any]:
    return {"frame": task.frame, "axes": list(task.axes), "gain": task.gain, "weight": task.weight}


# ---------------------------------------------------------------------------- limits
def _read_joint_limit(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    kwargs: dict[str, Any] = {}
    if "velocity" in m:
        kwargs["velocity"] = m["velocity"].boolean()
    if "acceleration" in m and m["acceleration"].value is not None:
        value = m["acceleration"].value
        kwargs["acceleration"] = (
            m["acceleration"].vector(what="accelerations > 0 (rad/s²), one per joint")
            if isinstance(value, list)
            else m["acceleration"].positive(what="an acceleration > 0 (rad/s²), or one per joint")
        )
    if "gain" in m and m["gain"].value is not None:
        kwargs["gain"] = m["gain"].positive(what="a gain > 0 (1/s), or null for 1/dt")
    if "margin" in m:
        margin = m["margin"].number(what="a margin ≥ 0 (rad or m)")
        if margin < 0:
            raise m["margin"].error("a margin ≥ 0 (rad or m)", margin)
        kwargs["margin"] = margin
    limit = JointLimit(ctx.robot, name=name, **kwargs)
    _BUILT_WITH[limit] = {
        "velocity": kwargs.get("velocity", True),
        "margin": kwargs.get("margin", 1e-6),
    }
    return Built(limit)


def _write_joint_limit(limit: JointLimit, ctx: DumpContext) -> dict[str, Any]:
    recorded = _BUILT_WITH.get(limit)
    if recorded is not None:
        velocity, margin = recorded["velocity"], recorded["margin"]
    else:  # JointLimit keeps neither: read them back from its bounds
        vmax = getattr(limit, "_vmax", None)
        velocity = bool(vmax is None or np.isfinite(vmax).any())
        lo, iq = getattr(limit, "_lo", None), getattr(limit, "_iq", None)
        margin = 1e-6
        if lo is not None and iq is not None and np.size(lo):
            margin = float(np.median(lo - ctx.robot.position_lower[iq]))
    acceleration: Any = None
    if limit.acceleration is not None:
        a = np.asarray(limit.acceleration, dtype=float)
        acceleration = float(a[0]) if np.all(a == a[0]) else _floats(a)
    return {
        "velocity": velocity,
        "acceleration": acceleration,
        "gain": limit.gain,
        "margin": margin,
    }


def _collision_keys(m: dict[str, Node]) -> dict[str, float]:
    out = {}
    for key in ("d_safe", "d_influence"):
        if key in m:
            out[key] = m[key].number(what="a distance (m)")
    if "gain" in m:
        out["gain"] = m["gain"].positive(what="a gain > 0 (m/s)")
    return out


def _read_obstacle_limit(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    if "obstacles" in m:
        names = m["obstacles"].strings(what="obstacle names")
        known = ", ".join(ctx.obstacles) or "none defined"
        for i, obstacle in enumerate(names):
            if obstacle not in ctx.obstacles:
                where = m["obstacles"].child(i, obstacle)
                raise where.error(f"an obstacle of the file ({known})", obstacle)
        obstacles = [ctx.obstacles[n] for n in names]
    else:
        obstacles = list(ctx.obstacles.values())
    kwargs: dict[str, Any] = _collision_keys(m)
    if "bodies" in m and m["bodies"].value is not None:
        bodies = m["bodies"].strings(what="collision geometry names")
        for i, body in enumerate(bodies):
            try:
                ctx.robot.geometry_id(body)
            except HQPError as exc:
                raise m["bodies"].child(i, body).fail(f"expected a collision body: {exc}") from None
        kwargs["bodies"] = bodies
    return Built(ObstacleLimit(obstacles, name=name, **kwargs))


def _write_obstacle_limit(limit: ObstacleLimit, ctx: DumpContext) -> dict[str, Any]:
    return {
        "obstacles": [o.name for o in limit.obstacles],
        "d_safe": limit.d_safe,
        "d_influence": limit.d_influence,
        "gain": limit.gain,
        "bodies": None if limit.bodies is None else list(limit.bodies),
    }


def _read_self_collision(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    return Built(SelfCollisionLimit(name=name, **_collision_keys(m)))


def _write_self_collision(limit: SelfCollisionLimit, ctx: DumpContext) -> dict[str, Any]:
    return {"d_safe": limit.d_safe, "d_influence": limit.d_influence, "gain": limit.gain}


def _read_support(m: dict[str, Node], name: str, ctx: BuildContext) -> Built:
    kwargs: dict[str, Any] = {}
    if "margin" in m:
        kwargs["margin"] = m["margin"].number(what="a margin ≥ 0 (m)")
    if "gain" in m:
        kwargs["gain"] = m["gain"].positive(what="a gain > 0 (1/s)")
    if "vertices" not in m or m["vertices"].value == "start":
        limit = SupportPolygonLimit.from_state(ctx.state, name=name, **kwargs)
    else:
        vertices = m["vertices"].matrix(None, 2, what="numbers (m): x, y per vertex")
        limit = SupportPolygonLimit(vertices, name=name, **kwargs)
    return Built(limit)


def _write_support(limit: SupportPolygonLimit, ctx: DumpContext) -> dict[str, Any]:
    return {"vertices": _floats(limit.vertices), "margin": limit.margin, "gain": limit.gain}


_TASK_KEYS = ("gain", "weight")

#: ``type`` -> :class:`EntryType`, in the order the docs list them.
ENTRY_TYPES: dict[str, EntryType] = {
    t.name: t
    for t in (
        EntryType("frame", FrameTask, ("frame", "mode", "target", "mask", "motion", *_TASK_KEYS),
                  _read_frame, _write_frame),
        EntryType("relative_frame", RelativeFrameTask,
                  ("frame", "root", "mode", "target", *_TASK_KEYS),
                  _read_relative, _write_relative),
        EntryType("com", ComTask, ("target", "axes", "motion", *_TASK_KEYS), _read_com, _write_com),
        EntryType("posture", PostureTask, ("target", *_TASK_KEYS), _read_posture, _write_posture),
        EntryType("joint_range", JointRangeTask, _TASK_KEYS, _read_joint_range, _write_joint_range),
        EntryType("manipulability", ManipulabilityTask, ("frame", "axes", *_TASK_KEYS),
                  _read_manipulability, _write_manipulability),
        EntryType("joint_limit", JointLimit, ("velocity", "acceleration", "gain", "margin"),
                  _read_joint_limit, _write_joint_limit),
        EntryType("obstacle_limit", ObstacleLimit,
                  ("obstacles", "d_safe", "d_influence", "gain", "bodies"),
                  _read_obstacle_limit, _write_obstacle_limit),
        EntryType("self_collision", SelfCollisionLimit, ("d_safe", "d_influence", "gain"),
                  _read_self_collision, _write_self_collision),
        EntryType("support_polygon", SupportPolygonLimit, ("vertices", "margin", "gain"),
                  _read_support, _write_support),
    )
}  # fmt: skip


def entry_type_of(item: StackItem) -> EntryType | None:
    """The entry type that writes ``item`` (its exact class), or ``None``."""
    for t in ENTRY_TYPES.values():
        if type(item) is t.cls:
            return t
    return None


# ---------------------------------------------------------------------------- obstacles
#: ``shape`` -> the keys it takes besides ``shape``, the pose keys and ``motion``.
OBSTACLE_SHAPES: dict[str, tuple[str, ...]] = {
    "sphere": ("radius",),
    "box": ("size",),
    "capsule": ("radius", "length"),
}


def read_obstacle(name: str, node: Node) -> tuple[Obstacle, Motion]:
    """An obstacle (``shape`` sphere, box or capsule, a pose, a motion) and its motion."""
    head = node.mapping(what="an obstacle")
    if "shape" not in head:
        raise node.child("shape", None).fail(
            f"missing: expected one of {', '.join(OBSTACLE_SHAPES)}"
        )
    shape = head["shape"].string(choices=OBSTACLE_SHAPES)
    own = OBSTACLE_SHAPES[shape]
    m = node.mapping(
        required=("shape", *own), optional=(*_POSE_KEYS, "motion"), what=f"a {shape} obstacle"
    )
    pose_node = Node({k: v.value for k, v in m.items() if k in _POSE_KEYS}, node.path, node.file)
    pose = read_pose(pose_node, pin.SE3.Identity())
    try:
        obstacle: Obstacle
        if shape == "sphere":
            obstacle = Sphere(
                m["radius"].positive(what="a radius > 0 (m)"), position=pose.translation, name=name
            )
        elif shape == "box":
            size = m["size"].vector(3, what="edge lengths > 0 (m)")
            if np.any(size <= 0):
                raise m["size"].error("3 edge lengths > 0 (m)", m["size"].value)
            obstacle = Box(size, pose=pose, name=name)
        else:
            obstacle = Capsule(
                m["radius"].positive(what="a radius > 0 (m)"),
                m["length"].positive(what="a length > 0 (m)"),
                pose=pose,
                name=name,
            )
    except HQPError as exc:
        if hasattr(exc, "file"):
            raise
        raise node.fail(str(exc)) from None
    motion = (
        read_motion(m["motion"], pose.translation) if "motion" in m else Fixed(pose.translation)
    )
    return obstacle, motion


def dump_obstacle(obstacle: Obstacle, motion: Motion | None) -> dict[str, Any]:
    """An obstacle as written in a stack file."""
    if isinstance(obstacle, Sphere):
        out: dict[str, Any] = {"shape": "sphere", "radius": obstacle.radius}
    elif isinstance(obstacle, Box):
        out = {"shape": "box", "size": list(obstacle.size)}
    elif isinstance(obstacle, Capsule):
        out = {"shape": "capsule", "radius": obstacle.radius, "length": obstacle.length}
    else:  # pragma: no cover - Obstacle has these three subclasses
        raise TypeError(f"cannot write a {type(obstacle).__name__}")
    out.update(dump_pose(obstacle.pose))
    if isinstance(obstacle, Sphere) and out["rotation"] == "identity":
        del out["rotation"]
    if motion is not None and not isinstance(motion, Fixed):
        out["motion"] = motion.to_dict()
    return out
