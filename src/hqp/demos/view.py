"""Drawing a robot and its distances in a viser scene, cheaply enough for every tick.

:class:`RobotView` adds one scene node per visual geometry once (COLLADA
meshes as GLB with their materials, other meshes as plain triangle meshes,
capsules/spheres/boxes as primitives) and afterwards only sends the poses
that changed. Mesh files are parsed once per process (:func:`mesh_asset`),
so switching scenes back and forth does not reload them.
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

from hqp.robots import DistancePair, Robot, RobotState

# Colours (RGB 0-255).
SAFE = np.array([40, 190, 90])
WARN = np.array([250, 160, 20])
DANGER = np.array([225, 30, 30])
TARGET_OK = (40, 170, 240)
TARGET_WARNING = (250, 120, 0)
OBSTACLE = (240, 130, 40)

_POSE_EPS = 1e-4  # m / quaternion units: smaller changes are not sent (invisible)


@dataclass(frozen=True)
class _Glb:
    data: bytes


@dataclass(frozen=True)
class _Triangles:
    vertices: np.ndarray
    faces: np.ndarray


_ASSETS: dict[str, _Glb | _Triangles] = {}
_ASSETS_LOCK = threading.Lock()


def mesh_asset(path: str) -> _Glb | _Triangles:
    """The parsed mesh file, cached per process: GLB bytes for COLLADA, else triangles."""
    with _ASSETS_LOCK:
        cached = _ASSETS.get(path)
    if cached is not None:
        return cached
    import trimesh  # slow import; pycollada is needed for .dae

    if Path(path).suffix.lower() == ".dae":
        scene = trimesh.load_scene(path)
        with io.BytesIO() as buffer:
            scene.export(buffer, file_type="glb")
            asset: _Glb | _Triangles = _Glb(buffer.getvalue())
    else:
        mesh = trimesh.load_mesh(path, force="mesh")
        asset = _Triangles(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32))
    with _ASSETS_LOCK:
        _ASSETS.setdefault(path, asset)
    return asset


def _rgb(color: Any) -> tuple[int, int, int]:
    c = np.clip(np.asarray(color, float)[:3], 0.0, 1.0)
    return tuple(round(255 * float(v)) for v in c)  # type: ignore[return-value]


def wxyz(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` viser takes for a rotation matrix."""
    return np.asarray(vtf.SO3.from_matrix(np.asarray(rotation, dtype=float)).wxyz)


class RobotView:
    """One robot's visual geometry under ``root`` in a viser scene.

    Args:
        server: The viser server (or any object with a ``scene`` API).
        robot: The robot whose ``visual_model`` is drawn.
        root: Scene-tree prefix, e.g. ``"/hqp/robot"``.
    """

    def __init__(self, server: Any, robot: Robot, root: str) -> None:
        self.robot = robot
        self.model = robot.model
        self.visual_model = robot.visual_model
        self.visual_data = pin.GeometryData(self.visual_model)
        self.handles: list[Any] = []
        scene = server.scene
        for i, obj in enumerate(self.visual_model.geometryObjects):
            self.handles.append(self._add(scene, f"{root}/{i:02d}_{obj.name}", obj))
        n = len(self.handles)
        self._sent = np.full((n, 7), np.inf)

    @staticmethod
    def _add(scene: Any, name: str, obj: pin.GeometryObject) -> Any:
        geom = obj.geometry
        rgb = _rgb(obj.meshColor)
        opacity_arg = None  # robot links are drawn opaque (the planar arm's URDF alpha is 0.45)
        if isinstance(geom, coal.Capsule):
            import trimesh

            mesh = trimesh.creation.capsule(height=2.0 * geom.halfLength, radius=geom.radius)
            return scene.add_mesh_simple(
                name, mesh.vertices, mesh.faces, color=rgb, opacity=opacity_arg
            )
        if isinstance(geom, coal.Sphere):
            return scene.add_icosphere(name, radius=geom.radius, color=rgb, opacity=opacity_arg)
        if isinstance(geom, coal.Box):
            return scene.add_box(
                name, dimensions=tuple(2.0 * geom.halfSide), color=rgb, opacity=opacity_arg
            )
        if obj.meshPath:
            asset = mesh_asset(obj.meshPath)
            scale = tuple(float(s) for s in obj.meshScale)
            if isinstance(asset, _Glb):
                return scene.add_glb(name, asset.data, scale=scale)
            return scene.add_mesh_simple(
                name, asset.vertices, asset.faces, color=rgb, opacity=opacity_arg, scale=scale
            )
        raise ValueError(f"cannot draw geometry {obj.name!r} of type {type(geom).__name__}")

    def update(self, state: RobotState) -> int:
        """Send the poses of the geometries that moved; returns how many were sent."""
        pin.updateGeometryPlacements(self.model, state.data, self.visual_model, self.visual_data)
        poses = np.empty_like(self._sent)
        for i, M in enumerate(self.visual_data.oMg):
            poses[i, :3] = M.translation
            poses[i, 3:] = wxyz(M.rotation)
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
    """Red at or below ``d_safe``, orange to green across the influence zone."""
    if d <= d_safe:
        return DANGER
    s = min(1.0, (d - d_safe) / max(d_influence - d_safe, 1e-9))
    return (1.0 - s) * WARN + s * SAFE


class DistanceSegments:
    """Closest-point segments (robot point to obstacle/other-body point), coloured by distance."""

    def __init__(self, server: Any, name: str, thickness: float = 0.01) -> None:
        self._handle = server.scene.add_line_segments(
            name,
            points=np.zeros((1, 2, 3), np.float32),
            colors=np.zeros((1, 2, 3), np.uint8),
            thickness=thickness,
            visible=False,
        )
        self._last: np.ndarray | None = None

    def update(self, pairs: list[tuple[DistancePair, float, float]]) -> None:
        """``pairs``: (pair, d_safe, d_influence) to draw; an empty list hides the node."""
        if not pairs:
            if self._handle.visible:
                self._handle.visible = False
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
        if not self._handle.visible:
            self._handle.visible = True
        self._last = points
