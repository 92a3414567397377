"""The demo's scenes: which robot, which tasks in which order, what the user can drag.

A scene is plain wiring of :mod:`hqp.robots` and :mod:`hqp.tasks`; it holds
no kinematics or solver code. :func:`make_scene` builds a fresh one (new
tasks, stack and obstacles; the robot model is loaded once per process and
cloned) every time, so switching scenes back and forth starts clean.

The four scenes of the lecture's priority swap (``panda``, ``planar``,
``dual_arm``, ``humanoid``) are the stack files shipped with
:mod:`hqp.stacks` (``hqp.stacks.scene_files()``), read by
:func:`scene_from_stack`, which also reads any other stack file
(``hqp demo --stack FILE``). The lecture's other examples (``skiing``,
``legged``, ``torque``, ``cspace``) are built in :mod:`hqp.demos.lecture`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hqp.errors import InvalidOptionError
from hqp.robots import Robot, Sphere
from hqp.tasks import (
    CollisionLimit,
    ObstacleLimit,
    PostureTask,
    RelativeFrameTask,
    SupportPolygonLimit,
)

from .scene import Entry, Scene, Slider, Target, interpolate_gap

__all__ = [
    "DEFAULT_SCENE",
    "SCENES",
    "Entry",
    "Scene",
    "Slider",
    "Target",
    "interpolate_gap",
    "load_robot",
    "make_scene",
    "preload",
    "scene_from_stack",
]


def load_robot(name: str, **options: Any) -> Robot:
    """``hqp.robots.load(name, **options)`` once per process, handed out as a clone.

    The same cache as the stack files' (:meth:`hqp.stacks.files.RobotSpec.load`):
    the clone shares the models (and the visual model, parsed on first use)
    and has its own kinematics workspace, so a scene switch does not reload a
    URDF or re-fit the G1's meshes.
    """
    from hqp.stacks import RobotSpec

    return RobotSpec(preset=name, options=options).load()


#: The demo's framing of the shipped files: (position, focus, up). The files'
#: cameras are viewer-neutral; the demo's readouts and control panel cover
#: about 40 % of a 1280-px page, so it comes closer (the app then turns the
#: view so the focus shows between the panels).
CAMERAS: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    "panda": ((1.3, -0.9, 0.85), (0.35, 0.0, 0.38), (0.0, 0.0, 1.0)),
    "planar": ((1.0, 0.4, 2.5), (1.0, 0.4, 0.0), (0.0, 1.0, 0.0)),
    "dual_arm": ((0.95, -1.75, 1.15), (0.0, 0.0, 0.4), (0.0, 0.0, 1.0)),
    "humanoid": ((1.55, -1.1, 1.1), (0.15, 0.0, 0.55), (0.0, 0.0, 1.0)),
}


def scene_from_stack(setup: Any, *, name: str | None = None, camera: Any = None) -> Scene:
    """A demo scene from a loaded stack file (:func:`hqp.stacks.files.load_stack`).

    The file's ``view`` section gives the title, description, camera,
    gizmos, tracked tasks, spawn points and obstacle radius; its
    ``view.extra`` the demo's own keys: ``tolerances`` and ``units`` (entry
    name -> value) and ``ghost`` (the default comparison, e.g.
    ``{order: tracking over obstacle}``). Moving targets and obstacles
    (``motion`` in the file) move as the file says.

    Args:
        setup: The :class:`hqp.stacks.files.StackSetup`.
        name: Scene key (default: the file's ``name``).
        camera: ``(position, focus, up)`` instead of the file's camera.
    """
    view = setup.view
    extra = dict(view.extra or {})
    robot = setup.robot
    stack = setup.stack
    targets = [
        Target(task, M, rotations=g.rotations, planar=g.planar, scale=g.scale, label=g.label)
        for g, task, M in setup.gizmo_targets()
    ]
    collision = list(setup.entries_of_type(CollisionLimit))
    obstacle_limits = [e for e in collision if isinstance(e, ObstacleLimit)]
    obstacle_task = obstacle_limits[0] if obstacle_limits else None
    watched = obstacle_task.obstacles if obstacle_task is not None else ()
    spheres = [o for o in watched if isinstance(o, Sphere)]
    postures = setup.entries_of_type(PostureTask)
    supports = setup.entries_of_type(SupportPolygonLimit)
    relatives = setup.entries_of_type(RelativeFrameTask)
    relative = relatives[0] if relatives else None
    tolerances = {str(k): float(v) for k, v in dict(extra.get("tolerances", {})).items()}
    if view.reach_tolerance is not None and targets:
        tolerances.setdefault(targets[0].entry, float(view.reach_tolerance))
    if camera is None and view.camera is not None:
        camera = (view.camera.position, view.camera.focus, view.camera.up)
    file_options = setup.controller.options
    defaults = type(file_options)()
    options = {
        f.name: getattr(file_options, f.name)
        for f in dataclasses.fields(file_options)
        if getattr(file_options, f.name) != getattr(defaults, f.name)
    }

    def on_tick(t: float, dt: float) -> None:
        setup.apply_motions(t)

    def on_reset() -> None:
        for key, target in setup.targets.items():
            setup.entries[key].set_target(target)
        setup.apply_motions(0.0)

    radius = view.obstacle_radius
    if radius is None:
        radius = spheres[0].bounding_radius if spheres else 0.06
    return Scene(
        name=name or setup.name,
        title=view.title or setup.name,
        description=view.description or setup.description or "",
        robot=robot,
        stack=stack,
        q0=np.array(setup.q0),
        targets=targets,
        tracking=[setup.entries[n] for n in view.tracking],
        posture=postures[0] if postures else None,
        obstacle_task=obstacle_task,
        collision_tasks=collision,
        obstacles=spheres,
        spawn=[np.array(p, float) for p in view.spawn],
        obstacle_radius=float(radius),
        planar=view.planar,
        top_view=view.top_view,
        presets={k: [list(level) for level in v] for k, v in setup.presets.items()},
        default_preset=setup.default_preset,
        **({"camera": camera} if camera is not None else {}),
        support=supports[0] if supports else None,
        relative=relative,
        relative_initial=setup.targets.get(relative.name) if relative is not None else None,
        tolerances=tolerances,
        units={str(k): str(v) for k, v in dict(extra.get("units", {})).items()},
        options=options,
        on_tick=on_tick if setup.moving else None,
        on_reset=on_reset,
        ghost={str(k): str(v) for k, v in dict(extra.get("ghost", {})).items()},
    )


def stack_scene(path: str | Path, *, name: str | None = None) -> Scene:
    """A scene from a stack file on disk (``hqp demo --stack FILE``)."""
    from hqp.stacks import load_stack

    return scene_from_stack(load_stack(path), name=name)


def _shipped(name: str) -> Callable[..., Scene]:
    def build(**options: Any) -> Scene:
        from hqp.stacks import load_stack, scene_file

        scene = scene_from_stack(load_stack(scene_file(name)), name=name, camera=CAMERAS[name])
        if name == "panda" and "obstacles" in options:
            _set_obstacle_count(scene, int(options.pop("obstacles")))
        if options:
            raise InvalidOptionError(f"scene {name!r} takes no option(s) {sorted(options)}")
        return scene

    build.__name__ = f"{name}_scene"
    build.__doc__ = f"The {name!r} stack file shipped with :mod:`hqp.stacks`, as a scene."
    return build


def _set_obstacle_count(scene: Scene, count: int) -> None:
    """Trim or extend the scene's obstacle spheres to ``count`` (spawn points, cycled)."""
    if count < 0:
        raise InvalidOptionError(f"obstacles must be >= 0, got {count}")
    spheres = list(scene.obstacles[:count])
    while len(spheres) < count:
        spheres.append(scene.new_obstacle(len(spheres)))
    scene.obstacles = spheres
    if scene.obstacle_task is not None:
        scene.obstacle_task.set_obstacles(spheres)


def _lecture(name: str) -> Callable[..., Scene]:
    def build(**options: Any) -> Scene:
        from . import lecture

        return getattr(lecture, f"{name}_scene")(**options)

    build.__name__ = f"{name}_scene"
    build.__doc__ = f"The lecture's {name} scene (:mod:`hqp.demos.lecture`)."
    return build


SCENES: dict[str, Callable[..., Scene]] = {
    "panda": _shipped("panda"),
    "planar": _shipped("planar"),
    "dual_arm": _shipped("dual_arm"),
    "humanoid": _shipped("humanoid"),
    "skiing": _lecture("skiing"),
    "legged": _lecture("legged"),
    "torque": _lecture("torque"),
    "cspace": _lecture("cspace"),
}
"""Scene name -> builder. ``"panda"`` is the default."""

DEFAULT_SCENE = "panda"

#: The robots each scene loads, for :func:`preload`.
SCENE_ROBOTS: dict[str, tuple[str, dict[str, Any]]] = {
    "panda": ("panda", {}),
    "planar": ("planar", {"n": 4}),
    "dual_arm": ("dual_panda", {"spacing": 1.0}),
    "humanoid": ("humanoid", {}),
    "skiing": ("humanoid", {}),
    "legged": ("solo12", {}),
    "torque": ("panda", {}),
    "cspace": ("planar", {"n": 2}),
}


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


def preload(names: list[str] | None = None) -> None:
    """Load every scene's robot, its visual model and its meshes (for a scene switch under 2 s).

    Runs in a background thread at start-up; a scene switched to before it is
    done loads what it needs itself.
    """
    from .view import mesh_asset

    for scene in names or list(SCENES):
        robot_name, options = SCENE_ROBOTS[scene]
        robot = load_robot(robot_name, **options)
        for obj in robot.visual_model.geometryObjects:
            if obj.meshPath:
                mesh_asset(obj.meshPath)
