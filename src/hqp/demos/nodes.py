"""The scene nodes a demo scene adds besides the robot: gizmos, markers, shells, polygons, maps.

Each class adds its nodes once and afterwards only updates what changed
(colours on a status change, poses when they move), from the control thread.

* :class:`TargetNodes`: a target's gizmo, its marker (blue: met, amber: gave
  way or not reached) and its label;
* :class:`ObstacleNodes`: a draggable sphere with its ``d_safe`` (red) and
  ``d_influence`` (amber) shells and the velocity estimate of its drag;
* :class:`SupportNodes`: the support polygon, its margin (dashed), the CoM with
  a plumb line to the floor and a label there that no foot hides;
* :class:`WantedPose`: a hollow marker where a relative task wants its frame
  (the dual arm's slave hand);
* :class:`CSpaceMap`: the configuration-space map beside the planar arm, with
  the planned path and the arm's configuration on it.
"""

from __future__ import annotations

import asyncio
import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from hqp.errors import InvalidGeometryError, InvalidTargetError
from hqp.robots import RobotState, Sphere
from hqp.tasks import RelativeFrameTask, SupportPolygonLimit

from .inputs import Pose, checked_pose, checked_position
from .motion import VelocityEstimator
from .scene import Target
from .view import DANGER, OBSTACLE, SAFE, TARGET_OK, TARGET_WARNING, WARN, wxyz

__all__ = [
    "CSpaceMap",
    "ObstacleNodes",
    "SupportNodes",
    "TargetNodes",
    "WantedPose",
    "add_decoration",
]


class TargetNodes:
    """A target's gizmo, its marker and its label.

    Args:
        server: The viser server.
        base: Scene-tree prefix of the scene.
        index: The target's index in ``scene.targets``.
        target: The :class:`~hqp.demos.scene.Target`.
        on_drag: Called with ``(index, position, wxyz)`` for every gizmo update whose pose
            passes :func:`~hqp.demos.inputs.checked_pose`.
        on_refused: Called with the error of an update that does not (NaN, a far-away or
            malformed pose: not from a page); the gizmo is put back where it was.
    """

    def __init__(
        self,
        server: Any,
        base: str,
        index: int,
        target: Target,
        on_drag: Callable[[int, tuple[float, ...], tuple[float, ...]], None],
        on_refused: Callable[[Exception], None] | None = None,
    ) -> None:
        M = target.initial
        scene = server.scene
        self.target = target
        self.gizmo = scene.add_transform_controls(
            f"{base}/target_{index}",
            scale=target.scale,
            disable_rotations=not target.rotations,
            active_axes=(True, True, False) if target.planar else (True, True, True),
            # depth_test=False would draw the gizmo through the hand, but makes the
            # viser client re-render slowly every few frames (400 ms under SwiftShader).
            position=tuple(M.translation),
            wxyz=tuple(wxyz(M.rotation)),
        )
        self.marker = scene.add_icosphere(
            f"{base}/target_{index}/marker", radius=0.03, color=TARGET_OK, opacity=0.9
        )
        self.text = target.label
        self.label = scene.add_label(f"{base}/target_{index}/label", target.label)
        self.warning = False
        self.accepted: Pose = (tuple(self.gizmo.position), tuple(self.gizmo.wxyz))  # type: ignore[assignment]

        async def on_update(event: Any) -> None:  # ordered: runs on viser's event loop
            try:
                pose = checked_pose(event.target.position, event.target.wxyz, f"target {index}")
            except InvalidTargetError as error:
                refuse(self.gizmo, self.accepted, error, on_refused)
                return
            self.accepted = pose
            on_drag(index, *pose)

        self.gizmo.on_update(on_update)

    def move(self, M: pin.SE3) -> None:
        """Put the gizmo at ``M`` (a reset, an animation, a public drag)."""
        p = tuple(float(v) for v in M.translation)
        q = tuple(float(v) for v in wxyz(M.rotation))
        self.accepted = (p, q)  # type: ignore[assignment]
        self.gizmo.position = p
        self.gizmo.wxyz = q

    def show(self, state: str | None) -> None:
        """Colour and label for a verdict state (``None``: no verdict yet)."""
        warning = state in ("gave way", "out of reach")
        if warning != self.warning:
            self.warning = warning
            self.marker.color = TARGET_WARNING if warning else TARGET_OK
        text = self.text if not warning else f"{self.text} ⚠ {state}"
        if self.label.text != text:
            self.label.text = text


class ObstacleNodes:
    """A draggable obstacle sphere, its ``d_safe`` / ``d_influence`` shells, its drag velocity.

    Args:
        server: The viser server.
        base: Scene-tree prefix of the scene.
        obstacle: The library's :class:`hqp.robots.Sphere`.
        planar: Drag in the x-y plane only.
        distances: ``(d_safe, d_influence)`` of the limit watching it, or ``None``.
        on_drag: Called with ``(obstacle, position)`` for every gizmo update whose position
            passes :func:`~hqp.demos.inputs.checked_position`.
        on_refused: Called with the error of an update that does not; the gizmo is put back.
    """

    def __init__(
        self,
        server: Any,
        base: str,
        obstacle: Sphere,
        *,
        planar: bool,
        distances: tuple[float, float] | None,
        on_drag: Callable[[Sphere, tuple[float, ...]], None],
        on_refused: Callable[[Exception], None] | None = None,
    ) -> None:
        scene = server.scene
        self.obstacle = obstacle
        self.key = obstacle.name.replace(" ", "_")
        r = obstacle.bounding_radius
        self.gizmo = scene.add_transform_controls(
            f"{base}/obstacles/{self.key}",
            scale=max(0.15, 2.2 * r),
            disable_rotations=True,
            active_axes=(True, True, False) if planar else (True, True, True),
            position=tuple(obstacle.position),
        )
        self.sphere = scene.add_icosphere(
            f"{base}/obstacles/{self.key}/sphere", radius=r, color=OBSTACLE, opacity=0.9
        )
        self.shells: dict[str, Any] = {}
        if distances is not None:
            d_safe, d_influence = distances
            self.shells["d_safe"] = scene.add_icosphere(
                f"{base}/obstacles/{self.key}/d_safe", radius=r + d_safe,
                color=tuple(DANGER), opacity=0.18, subdivisions=3,
            )  # fmt: skip
            self.shells["d_influence"] = scene.add_icosphere(
                f"{base}/obstacles/{self.key}/d_influence", radius=r + d_influence,
                color=tuple(WARN), opacity=0.07, subdivisions=3,
            )  # fmt: skip
        self.estimator = VelocityEstimator()
        self.estimator.reset(obstacle.position)
        self.accepted: Pose = (tuple(self.gizmo.position), tuple(self.gizmo.wxyz))  # type: ignore[assignment]

        async def on_update(event: Any) -> None:
            try:
                p = checked_position(event.target.position, f"{obstacle.name} position")
            except InvalidGeometryError as error:
                refuse(self.gizmo, self.accepted, error, on_refused)
                return
            self.accepted = (p, self.accepted[1])
            on_drag(obstacle, p)

        self.gizmo.on_update(on_update)

    def set_distances(self, d_safe: float, d_influence: float) -> None:
        """Resize the shells."""
        r = self.obstacle.bounding_radius
        if self.shells:
            self.shells["d_safe"].radius = r + d_safe
            self.shells["d_influence"].radius = r + d_influence

    def place(self, position: Any) -> None:
        """Put the obstacle somewhere without a velocity (reset, spawn)."""
        self.obstacle.set_pose(
            pin.SE3(np.eye(3), np.asarray(position, float)), velocity=np.zeros(3)
        )
        p = tuple(float(v) for v in position)
        self.accepted = (p, self.accepted[1])  # type: ignore[assignment]
        self.gizmo.position = p
        self.estimator.reset(position)

    def track_velocity(self, dt: float) -> None:
        """Estimate the drag velocity from this tick's position and give it to the obstacle."""
        before = self.obstacle.velocity
        v = self.estimator.update(self.obstacle.position, dt)
        if np.any(v != before):
            self.obstacle.set_velocity(v)

    def remove(self) -> None:
        """Remove its nodes (the gizmo is their parent)."""
        self.gizmo.remove()


def refuse(
    gizmo: Any, pose: Pose, error: Exception, on_refused: Callable[[Exception], None] | None
) -> None:
    """Put a gizmo back at its last accepted ``pose`` after an update that was refused.

    Called from the gizmo's update callback on viser's event loop. viser echoes
    an update to the other tabs *after* the callbacks (and keeps the echo for
    tabs that connect later), so the pose is put back on the next turn of the
    loop, after that echo, and every tab ends up showing the accepted pose.
    """
    if on_refused is not None:
        on_refused(error)

    def put_back() -> None:
        if gizmo._impl.removed:
            return
        # viser stored the refused values as they came (NaN, two numbers, ...): reset
        # them so that the setters below see a change of the right shape and send it.
        gizmo._impl.position = np.full(3, np.nan)
        gizmo._impl.wxyz = np.full(4, np.nan)
        gizmo.position, gizmo.wxyz = pose

    asyncio.get_running_loop().call_soon(put_back)


def _polygon_segments(V: np.ndarray, z: float, *, dashes: int = 0) -> np.ndarray:
    """Closed polygon ``V`` (k, 2) as segments (n, 2, 3) at height ``z``, optionally dashed."""
    loop = np.stack([V, np.roll(V, -1, axis=0)], axis=1)
    if dashes:
        pieces = []
        for a, b in loop:
            s = np.linspace(0.0, 1.0, 2 * dashes + 1)
            points = a + (b - a) * s[:, None]
            pieces += [[points[i], points[i + 1]] for i in range(0, 2 * dashes, 2)]
        loop = np.array(pieces)
    return np.concatenate([loop, np.full((len(loop), 2, 1), z)], axis=2)


def inset_polygon(limit: SupportPolygonLimit) -> np.ndarray:
    """The polygon shrunk by the limit's margin (the region the CoM must stay in)."""
    n, d = limit.normals, limit.offsets - limit.margin
    k = len(n)
    out = []
    for i in range(k):
        j = (i - 1) % k  # the vertex i is on edges i - 1 and i
        A = np.array([n[j], n[i]])
        out.append(np.linalg.solve(A, np.array([d[j], d[i]])))
    return np.array(out)


class SupportNodes:
    """The support polygon, its margin (dashed), the CoM, a plumb line and a floor label."""

    def __init__(self, server: Any, base: str, limit: SupportPolygonLimit) -> None:
        scene = server.scene
        self.limit = limit
        self.polygon = scene.add_line_segments(
            f"{base}/support_polygon",
            points=_polygon_segments(limit.vertices, 0.003),
            colors=(40, 110, 220),
            thickness=0.006,
        )
        self.margin = scene.add_line_segments(
            f"{base}/support_margin",
            points=_polygon_segments(inset_polygon(limit), 0.003, dashes=6),
            colors=(40, 110, 220),
            thickness=0.004,
        )
        self._margin_value = limit.margin
        self.com = scene.add_icosphere(f"{base}/com", radius=0.025, color=tuple(SAFE))
        self.plumb = scene.add_line_segments(
            f"{base}/com_plumb", points=np.zeros((1, 2, 3)),
            colors=np.array([[SAFE, SAFE]], np.uint8), thickness=0.004,
        )  # fmt: skip
        self.ground = scene.add_icosphere(f"{base}/com_ground", radius=0.015, color=tuple(SAFE))
        self.label = scene.add_label(f"{base}/com_ground/label", "CoM", font_screen_scale=0.8)
        self.outside: bool | None = None

    def update(self, state: RobotState, *, tolerance: float) -> None:
        """Move the CoM marks; red when the CoM is past the margin by more than ``tolerance``."""
        com = state.com
        ground = (float(com[0]), float(com[1]), 0.004)
        self.com.position = tuple(float(v) for v in com)
        self.ground.position = ground
        self.plumb.points = np.array([[com, ground]], np.float32)
        if self.limit.margin != self._margin_value:
            self._margin_value = self.limit.margin
            self.margin.points = _polygon_segments(inset_polygon(self.limit), 0.003, dashes=6)
        outside = self.limit.violation(state) > tolerance
        if outside != self.outside:
            self.outside = outside
            color = tuple(DANGER if outside else SAFE)
            self.com.color = color
            self.ground.color = color
            self.plumb.colors = np.array([[color, color]], np.uint8)
            self.label.text = "CoM outside" if outside else "CoM"


class WantedPose:
    """A hollow marker where a relative task wants its frame (the slave hand's goal)."""

    def __init__(self, server: Any, base: str, task: RelativeFrameTask) -> None:
        self.task = task
        self.marker = server.scene.add_icosphere(
            f"{base}/wanted_{task.name}", radius=0.04, color=TARGET_OK, wireframe=True,
            opacity=0.9,
        )  # fmt: skip
        self.label = server.scene.add_label(f"{base}/wanted_{task.name}/label", task.name)
        self.warning = False

    def update(self, state: RobotState, verdict_state: str | None) -> None:
        """Put it at ``root ⊕ target`` and colour it by the task's verdict."""
        M = state.placement(self.task.root) * self.task.target
        self.marker.position = tuple(float(v) for v in M.translation)
        warning = verdict_state in ("gave way", "out of reach")
        if warning != self.warning:
            self.warning = warning
            self.marker.color = TARGET_WARNING if warning else TARGET_OK
            self.label.text = f"{self.task.name} ⚠ {verdict_state}" if warning else self.task.name


def add_decoration(server: Any, base: str, spec: dict[str, Any]) -> Any:
    """A static object of ``Scene.decorations`` (only ``"box"`` for now)."""
    if spec.get("kind") != "box":
        raise ValueError(f"unknown decoration {spec!r}")
    return server.scene.add_box(
        f"{base}/{spec['name']}", dimensions=tuple(spec["dimensions"]),
        position=tuple(spec["position"]), color=tuple(spec.get("color", (120, 120, 120))),
    )  # fmt: skip


class CSpaceMap:
    """The configuration-space map beside the planar arm (q₁ across, q₂ up).

    Args:
        server: The viser server.
        base: Scene-tree prefix.
        setup: The scene's :class:`~hqp.demos.lecture.CSpaceSetup`.
        centre: Where the map's centre goes (world x-y, m).
        size: Its side (m).
    """

    def __init__(self, server: Any, base: str, setup: Any, *, centre=(1.85, 0.0), size=1.2):
        self.server = server
        self.base = base
        self.setup = setup
        self.centre = np.asarray(centre, float)
        self.size = float(size)
        scene = server.scene
        self.image: Any = None
        self.path = scene.add_line_segments(
            f"{base}/cspace_path", points=np.zeros((1, 2, 3)), colors=(30, 100, 230),
            thickness=0.012, visible=False,
        )  # fmt: skip
        self.dot = scene.add_icosphere(f"{base}/cspace_q", radius=0.025, color=(20, 20, 20))
        for name, q in setup.goals.items():
            scene.add_label(f"{base}/cspace_goal_{name}", name, position=self.point(q, 0.01))
            scene.add_icosphere(
                f"{base}/cspace_goal_{name}/dot", radius=0.018,
                color=(40, 170, 90) if name == "A" else (220, 30, 45),
            )  # fmt: skip
        half = self.size / 2
        cx, cy = self.centre
        scene.add_label(f"{base}/cspace_title", "C-space: q₁ →, q₂ ↑ (ES white)",
                        position=(cx - half, cy + half + 0.08, 0.0))  # fmt: skip
        scene.add_line_segments(
            f"{base}/cspace_frame",
            points=_polygon_segments(
                np.array([[cx - half, cy - half], [cx + half, cy - half],
                          [cx + half, cy + half], [cx - half, cy + half]]), 0.001),
            colors=(60, 60, 60), thickness=0.004,
        )  # fmt: skip
        self._version = -1

    def point(self, q: Any, z: float = 0.003) -> tuple[float, float, float]:
        """Map coordinates of a configuration (angles wrapped to [−π, π))."""
        x = (np.asarray(q, float)[:2] + math.pi) % (2 * math.pi) - math.pi
        p = self.centre + x / (2 * math.pi) * self.size
        return (float(p[0]), float(p[1]), z)

    def update(self, q: np.ndarray) -> None:
        """Redraw the map and the path if they changed; move the dot to ``q``."""
        from .lecture import map_image

        setup = self.setup
        if setup.version != self._version:
            self._version = setup.version
            if setup.space is not None:
                image = map_image(setup.space)
                if self.image is None:
                    self.image = self.server.scene.add_image(
                        f"{self.base}/cspace_map", image, self.size, self.size,
                        format="png", position=(*self.centre, 0.0),
                        cast_shadow=False, receive_shadow=False,
                    )  # fmt: skip
                else:
                    self.image.image = image
            path = setup.path
            if path is not None and path.found:
                self.path.points = self._segments(path)
                self.path.visible = True
            else:
                self.path.visible = False
        self.dot.position = self.point(q, 0.02)

    def _segments(self, path: Any) -> np.ndarray:
        x = np.asarray(path.joint_waypoints, float)
        dense = [x[0]]
        for a, b in itertools.pairwise(x):
            n = max(2, int(np.linalg.norm(b - a) / 0.05))
            dense += list(a + (b - a) * np.linspace(0, 1, n)[1:, None])
        points = np.array([self.point(p, 0.006) for p in dense])
        wrapped = (np.asarray(dense) + math.pi) % (2 * math.pi) - math.pi
        keep = np.abs(np.diff(wrapped, axis=0)).max(axis=1) < math.pi  # not across ±π
        segments = np.stack([points[:-1], points[1:]], axis=1)[keep]
        return segments.astype(np.float32) if len(segments) else np.zeros((1, 2, 3), np.float32)
