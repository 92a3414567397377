"""Drawing robots and distances in a viser scene, cheaply enough for every tick.

:class:`RobotVisualizer` is Pinocchio's own
:class:`pinocchio.visualize.ViserVisualizer` with three changes the demo
needs: it draws the visual model only (no collision model, no axes for
each of the model's frames: a G1 has 89 frames, which would be 89 more
scene nodes to send and mount at every scene switch), it draws capsules
(the planar arm's links; Pinocchio's raises on them) and parses each mesh
file once per process (:func:`mesh_asset`), and :meth:`~RobotVisualizer.display`
sends only the poses that changed, once per tick, instead of every pose.
A colour override (``visual_color``) draws a translucent "ghost" copy.

:class:`DistanceSegments` draws closest-point segments coloured by distance;
:func:`distance_color` gives the colour.
"""

from __future__ import annotations

import io
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
import viser.transforms as vtf
from pinocchio.visualize import ViserVisualizer

from hqp.robots import DistancePair, Robot, RobotState

__all__ = [
    "DANGER",
    "GHOST",
    "OBSTACLE",
    "SAFE",
    "TARGET_OK",
    "TARGET_WARNING",
    "WARN",
    "DistanceSegments",
    "RobotVisualizer",
    "distance_color",
    "framing",
    "mesh_asset",
    "wxyz",
]

# Colours (RGB 0-255). Obstacles are violet so that nothing else shares the
# warning colours: amber for "gave way / not reached", red for "below d_safe".
SAFE = np.array([40, 170, 90])
WARN = np.array([245, 170, 20])
DANGER = np.array([220, 30, 45])
TARGET_OK = (40, 150, 240)
TARGET_WARNING = (245, 150, 0)
OBSTACLE = (125, 95, 215)
GHOST = (0.60, 0.42, 0.95, 0.25)  # RGBA 0-1, Pinocchio's colour convention

#: The free part of the canvas, between the readouts (docked left) and the control
#: panel (floating right), is left of the canvas centre by about this much view.
VIEW_SHIFT_DEG = 19.0

_POSE_EPS = 3e-4  # m / quaternion units: smaller changes are not sent (invisible)


@dataclass(frozen=True)
class MeshAsset:
    """A mesh file parsed once: GLB bytes (COLLADA, with its materials) and triangles."""

    glb: bytes | None
    vertices: np.ndarray
    faces: np.ndarray


_ASSETS: dict[str, MeshAsset] = {}
_ASSETS_LOCK = threading.Lock()


def mesh_asset(path: str) -> MeshAsset:
    """The parsed mesh file, cached per process (COLLADA as GLB too, to keep its colours)."""
    with _ASSETS_LOCK:
        cached = _ASSETS.get(path)
    if cached is not None:
        return cached
    import trimesh  # slow import; pycollada is needed for .dae

    glb = None
    if Path(path).suffix.lower() == ".dae":
        scene = trimesh.load_scene(path)
        with io.BytesIO() as buffer:
            scene.export(buffer, file_type="glb")
            glb = buffer.getvalue()
        mesh = scene.to_mesh()
    else:
        mesh = trimesh.load_mesh(path, force="mesh")
    asset = MeshAsset(glb, np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32))
    with _ASSETS_LOCK:
        return _ASSETS.setdefault(path, asset)


def wxyz(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` viser takes for a rotation matrix."""
    return np.asarray(vtf.SO3.from_matrix(np.asarray(rotation, dtype=float)).wxyz)


def _rgb(color: Any) -> tuple[int, int, int]:
    c = np.clip(np.asarray(color, float)[:3], 0.0, 1.0)
    return tuple(round(255 * float(v)) for v in c)  # type: ignore[return-value]


class RobotVisualizer(ViserVisualizer):
    """Pinocchio's viser visualizer, drawing one robot's visual model every tick.

    Args:
        server: The ``viser.ViserServer``.
        robot: The robot whose ``visual_model`` is drawn.
        root: Scene-tree prefix, e.g. ``"/hqp/panda/robot"``; the meshes go
            under ``root + "/visual"`` as in Pinocchio's visualizer.
        visual_color: RGBA (0-1) drawn instead of the meshes' own colours
            (a translucent ghost), or ``None`` for the robot's colours.
    """

    def __init__(self, server: Any, robot: Robot, root: str, *, visual_color: Any = None) -> None:
        super().__init__(robot.model, None, robot.visual_model)
        self.initViewer(viewer=server)
        self.handles: list[Any] = []
        self.loadViewerModel(rootNodeName=root, visual_color=visual_color)
        self._sent = np.full((len(self.handles), 7), np.inf)

    def loadViewerModel(
        self, rootNodeName: str = "pinocchio", visual_color: Any = None, **_: Any
    ) -> None:
        """Add one scene node per visual geometry (Pinocchio's layout, visual model only)."""
        self.viewerRootNodeName = rootNodeName
        self.visualRootNodeName = rootNodeName + "/visual"
        self.visualRootFrame = self.viewer.scene.add_frame(self.visualRootNodeName, show_axes=False)
        self._color = None if visual_color is None else tuple(float(c) for c in visual_color)
        for i, visual in enumerate(self.visual_model.geometryObjects):
            # The index keeps node names unique (URDFs may repeat geometry names).
            name = f"{self.visualRootNodeName}/{i:02d}_{visual.name}"
            self.handles.append(self._add(name, visual))

    def _add(self, name: str, obj: pin.GeometryObject) -> Any:
        scene = self.viewer.scene
        geom = obj.geometry
        color = self._color
        rgb = _rgb(obj.meshColor if color is None else color)
        # Robot links are drawn opaque (the planar arm's URDF alpha is 0.45), ghosts not.
        opacity = None if color is None else color[3]
        if isinstance(geom, coal.Capsule):  # Pinocchio's visualizer has no capsule
            import trimesh

            mesh = trimesh.creation.capsule(height=2.0 * geom.halfLength, radius=geom.radius)
            return scene.add_mesh_simple(
                name, mesh.vertices, mesh.faces, color=rgb, opacity=opacity
            )
        if isinstance(geom, coal.Sphere):
            return scene.add_icosphere(name, radius=geom.radius, color=rgb, opacity=opacity)
        if isinstance(geom, coal.Box):
            return scene.add_box(
                name, dimensions=tuple(2.0 * geom.halfSide), color=rgb, opacity=opacity
            )
        if obj.meshPath:
            asset = mesh_asset(obj.meshPath)
            scale = tuple(float(s) for s in obj.meshScale)
            if asset.glb is not None and color is None:
                return scene.add_glb(name, asset.glb, scale=scale)
            return scene.add_mesh_simple(
                name, asset.vertices, asset.faces, color=rgb, opacity=opacity, scale=scale
            )
        # Cylinders, convex hulls: Pinocchio's own loader.
        self.loadViewerGeometryObject(
            obj, self.visualRootNodeName, None if color is None else list(color)
        )
        return self.frames[f"{self.visualRootNodeName}/{obj.name}"]

    def display(self, q: Any = None) -> int:
        """Run the kinematics of ``q`` (if given) and send the poses that moved.

        Returns:
            How many poses were sent.
        """
        if q is not None:
            pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self._send(self.data)

    def display_state(self, state: RobotState) -> int:
        """Send the poses that moved, from a state's kinematics (no second kinematics pass)."""
        return self._send(state.data)

    def displayCollisions(self, visibility: bool) -> None:
        """No collision model is drawn (the closest-point segments show the distances)."""

    def displayFrames(self, visibility: bool) -> None:
        """No frame axes are drawn."""

    def updatePlacements(self, geometry_type: Any = None) -> None:
        """Send the visual poses that moved (Pinocchio's sends all of them)."""
        self._send(self.data)

    def remove(self) -> None:
        """Remove the robot's scene nodes."""
        self.visualRootFrame.remove()

    def _send(self, data: pin.Data) -> int:
        pin.updateGeometryPlacements(self.model, data, self.visual_model, self.visual_data)
        placements = self.visual_data.oMg
        poses = np.empty_like(self._sent)
        if len(placements):
            poses[:, :3] = [M.translation for M in placements]
            # One batched conversion (viser.transforms) for every rotation of the robot.
            poses[:, 3:] = vtf.SO3.from_matrix(np.array([M.rotation for M in placements])).wxyz
        # q and -q are the same rotation: keep the sign closest to what was sent.
        sent = np.isfinite(self._sent[:, 0])
        previous = np.where(sent[:, None], self._sent, 0.0)
        flip = sent & (np.einsum("ij,ij->i", poses[:, 3:], previous[:, 3:]) < 0)
        poses[flip, 3:] *= -1
        moved = np.abs(poses - previous).max(axis=1) > _POSE_EPS
        changed = np.flatnonzero(~sent | moved)
        for i in changed:
            handle = self.handles[i]
            handle.position = poses[i, :3]
            handle.wxyz = poses[i, 3:]
        self._sent[changed] = poses[changed]
        return int(changed.size)


def distance_color(d: float, d_safe: float, d_influence: float) -> np.ndarray:
    """Red at or below ``d_safe``, amber to green across the influence zone."""
    if d <= d_safe:
        return DANGER
    s = min(1.0, (d - d_safe) / max(d_influence - d_safe, 1e-9))
    return (1.0 - s) * WARN + s * SAFE


class DistanceSegments:
    """Closest-point segments (robot point to obstacle/other-body point), coloured by distance.

    Each segment's two ends get a small dot as well, so that a 5 cm segment
    reads as a pair of points and a line, not as a few pixels.
    """

    def __init__(self, server: Any, name: str, thickness: float = 0.006) -> None:
        scene = server.scene
        self._handle = scene.add_line_segments(
            name,
            points=np.zeros((1, 2, 3), np.float32),
            colors=np.zeros((1, 2, 3), np.uint8),
            thickness=thickness,
            visible=False,
        )
        self._dots = scene.add_point_cloud(
            f"{name}_ends",
            points=np.zeros((1, 3), np.float32),
            colors=np.zeros((1, 3), np.uint8),
            point_size=0.018,
            point_shape="circle",
            visible=False,
        )
        self._last: np.ndarray | None = None

    @property
    def points(self) -> np.ndarray:
        """The segments drawn, (n, 2, 3) (zero rows when hidden)."""
        return self._last if self._last is not None else np.zeros((0, 2, 3))

    @property
    def colors(self) -> np.ndarray:
        """Their colours, (n, 2, 3) uint8."""
        return np.asarray(self._handle.colors) if self._last is not None else np.zeros((0, 2, 3))

    @property
    def visible(self) -> bool:
        """Whether any segment is drawn."""
        return bool(self._handle.visible)

    def update(self, pairs: list[tuple[DistancePair, float, float]]) -> None:
        """``pairs``: (pair, d_safe, d_influence) to draw; an empty list hides the node."""
        if not pairs:
            if self._handle.visible:
                self._handle.visible = False
                self._dots.visible = False
            self._last = None
            return
        points = np.array([[p.point, p.other_point] for p, _, _ in pairs], np.float32)
        if self._last is not None and self._last.shape == points.shape:
            if np.abs(self._last - points).max() < _POSE_EPS:
                return
        colors = np.array(
            [[distance_color(p.distance, ds, di)] * 2 for p, ds, di in pairs], np.uint8
        )
        self._handle.points = points
        self._handle.colors = colors
        self._dots.points = points.reshape(-1, 3)
        self._dots.colors = colors.reshape(-1, 3)
        if not self._handle.visible:
            self._handle.visible = True
            self._dots.visible = True
        self._last = points


def framing(
    position: Any, focus: Any, up: Any, *, top_view: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera ``(position, look_at, up)`` that shows ``focus`` between the demo's panels.

    Turns the view direction right by :data:`VIEW_SHIFT_DEG` about the screen's
    vertical, or, for a top view (which must stay straight down), slides the
    camera right by as much.
    """
    import math

    position, focus, up = (np.asarray(v, float) for v in (position, focus, up))
    direction = focus - position
    right = np.cross(direction, up)
    right /= np.linalg.norm(right)
    if top_view:
        shift = np.linalg.norm(direction) * math.tan(math.radians(VIEW_SHIFT_DEG))
        return position + shift * right, focus + shift * right, up
    camera_up = np.cross(right, direction)  # the screen's vertical, seen from the camera
    turn = pin.AngleAxis(-math.radians(VIEW_SHIFT_DEG), camera_up / np.linalg.norm(camera_up))
    return position, position + turn.matrix() @ direction, up
