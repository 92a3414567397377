"""Collision primitives for fast distance queries, and self-collision pair rules.

Three tools, used by the loaders:

* :func:`merge_capsules` turns a "cylinder capped by two spheres of the same
  radius" triple (how ``panda_collision.urdf`` describes each Panda link) into
  one ``coal.Capsule``.
* :func:`fit_capsule` fits a bounding capsule (or sphere) to mesh vertices, and
  :func:`capsules_from_meshes` applies it to every mesh of a geometry model.
* :func:`self_collision_pairs` chooses the pairs worth checking (SRDF rules or
  kinematic adjacency, and pairs already touching at a reference
  configuration removed).

Everything here runs once at load time; nothing runs per control tick.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

#: Sphere centres must lie this close (m) to a cylinder's end centres to be merged.
MERGE_TOLERANCE = 2e-3

#: Colour (RGBA) given to the generated collision primitives.
PRIMITIVE_COLOR = np.array([1.0, 0.55, 0.1, 0.45])


def _geometry_object(
    name: str,
    template: pin.GeometryObject,
    placement: pin.SE3,
    shape: coal.CollisionGeometry,
) -> pin.GeometryObject:
    obj = pin.GeometryObject(name, template.parentJoint, template.parentFrame, placement, shape)
    obj.meshColor = PRIMITIVE_COLOR.copy()
    return obj


def merge_capsules(geom_model: pin.GeometryModel) -> pin.GeometryModel:
    """Return a copy of ``geom_model`` where each cylinder+two-spheres triple is a capsule.

    A triple is a ``coal.Cylinder`` and two ``coal.Sphere`` objects on the
    same parent frame, with the cylinder's radius, whose centres lie within
    :data:`MERGE_TOLERANCE` of the cylinder's two end-face centres. The capsule
    keeps the cylinder's placement (axis along its local z) and length. Objects
    that are not part of a triple are copied unchanged. Capsules are named
    ``<frame>_<k>``, ``k`` counting the objects kept on that frame.

    Args:
        geom_model: A Pinocchio geometry model (not modified).

    Returns:
        A new geometry model sharing nothing mutable with the input.
    """
    objects = list(geom_model.geometryObjects)
    used: set[int] = set()
    merged: dict[int, tuple[pin.SE3, float, float]] = {}
    for i, cyl in enumerate(objects):
        if not isinstance(cyl.geometry, coal.Cylinder):
            continue
        r, h = float(cyl.geometry.radius), float(cyl.geometry.halfLength)
        axis = cyl.placement.rotation[:, 2]
        ends = [cyl.placement.translation + s * h * axis for s in (1.0, -1.0)]
        found: list[int] = []
        for end in ends:
            for j, sph in enumerate(objects):
                if (
                    j in used
                    or j in found
                    or not isinstance(sph.geometry, coal.Sphere)
                    or sph.parentFrame != cyl.parentFrame
                    or abs(float(sph.geometry.radius) - r) > 1e-9
                    or np.linalg.norm(sph.placement.translation - end) > MERGE_TOLERANCE
                ):
                    continue
                found.append(j)
                break
        if len(found) == 2:
            used.update(found)
            used.add(i)
            merged[i] = (pin.SE3(cyl.placement), r, 2.0 * h)
    out = pin.GeometryModel()
    counts: dict[int, int] = {}
    for i, obj in enumerate(objects):
        if i in used and i not in merged:
            continue
        k = counts.get(obj.parentFrame, 0)
        counts[obj.parentFrame] = k + 1
        base = obj.name.rsplit("_", 1)[0] if obj.name.rsplit("_", 1)[-1].isdigit() else obj.name
        if i in merged:
            placement, r, length = merged[i]
            out.addGeometryObject(
                _geometry_object(f"{base}_{k}", obj, placement, coal.Capsule(r, length))
            )
        else:
            copy = pin.GeometryObject(obj)
            copy.name = f"{base}_{k}"
            out.addGeometryObject(copy)
    return out


def _hull_2d(Q: np.ndarray) -> np.ndarray:
    """Vertices of the 2-D convex hull of ``Q`` (all of ``Q`` if degenerate)."""
    try:
        return Q[ConvexHull(Q).vertices]
    except QhullError:
        return Q


def min_enclosing_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest circle containing 2-D ``points`` (``trimesh.nsphere.minimum_nsphere``).

    Args:
        points: (N, 2) points.

    Returns:
        ``(centre, radius)``; the radius is the exact maximum distance from the centre.
    """
    import trimesh.nsphere  # load-time only; importing trimesh takes ~0.3 s

    P = np.asarray(points, dtype=float)
    if len(P) == 1:
        return P[0].copy(), 0.0
    centre, _ = trimesh.nsphere.minimum_nsphere(P)
    centre = np.asarray(centre, dtype=float)
    return centre, float(np.sqrt(((P - centre) ** 2).sum(axis=1).max()))


def fit_capsule(vertices: np.ndarray) -> tuple[coal.ShapeBase, pin.SE3]:
    """Fit a bounding capsule to a point set (a sphere if the capsule degenerates).

    For each of the three principal axes of the points' convex hull, the axis
    line is placed at the centre of the smallest circle enclosing the points
    projected on the orthogonal plane (radius ``R``); the segment along the
    axis is the shortest one whose ``R``-capsule contains every point. The
    smallest-volume candidate is returned. Every input point lies inside the
    result (up to 1e-9 m).

    Args:
        vertices: Points (N, 3) in metres, in the frame of the mesh.

    Returns:
        ``(shape, placement)``: a ``coal.Capsule`` (axis along local z), or a
        ``coal.Sphere`` when the best segment has zero length, and its
        placement in the frame of the points.
    """
    P = np.asarray(vertices, dtype=float).reshape(-1, 3)
    try:
        P = P[ConvexHull(P).vertices]
    except QhullError:  # flat or tiny point sets: use all points
        pass
    mean = P.mean(axis=0)
    X = P - mean
    _, E = np.linalg.eigh(X.T @ X)
    candidates: list[tuple[float, coal.ShapeBase, pin.SE3]] = []
    for k in (2, 1, 0):
        axis = E[:, k]
        u = E[:, (k + 1) % 3]
        w = np.cross(axis, u)
        t = X @ axis
        Q = np.stack([X @ u, X @ w], axis=1)
        c2, R = min_enclosing_circle(_hull_2d(Q))
        R = R * (1.0 + 1e-9) + 1e-9
        s = np.sqrt(np.maximum(R * R - ((Q - c2) ** 2).sum(axis=1), 0.0))
        lo, hi = float((t + s).min()), float((t - s).max())
        length = max(hi - lo, 0.0)
        volume = math.pi * R * R * length + 4.0 / 3.0 * math.pi * R**3
        centre = mean + c2[0] * u + c2[1] * w + 0.5 * (lo + hi) * axis
        rotation = np.column_stack([u, w, axis])
        shape = coal.Capsule(R, length) if length > 0.0 else coal.Sphere(R)
        candidates.append((volume, shape, pin.SE3(rotation, centre)))
    _, shape, placement = min(candidates, key=lambda c: c[0])
    return shape, placement


def _mesh_vertices(obj: pin.GeometryObject) -> np.ndarray:
    geometry = obj.geometry
    if isinstance(geometry, coal.BVHModelBase):
        return np.asarray(geometry.vertices(), dtype=float)
    import trimesh  # load-time only; importing trimesh takes ~0.3 s

    mesh = trimesh.load(obj.meshPath, force="mesh", process=False)
    return np.asarray(mesh.vertices, dtype=float) * np.asarray(obj.meshScale)


def fit_mesh_file(path: str | Path, *, scale: Sequence[float] = (1.0, 1.0, 1.0)):
    """Fit a capsule to the vertices of a mesh file (see :func:`fit_capsule`).

    Args:
        path: Mesh file readable by trimesh (STL, DAE, OBJ, ...).
        scale: Per-axis scale applied to the vertices, as in a URDF ``<mesh scale>``.

    Returns:
        ``(shape, placement)`` as :func:`fit_capsule`, in the mesh frame.
    """
    import trimesh  # load-time only; importing trimesh takes ~0.3 s

    mesh = trimesh.load(str(path), force="mesh", process=False)
    return fit_capsule(np.asarray(mesh.vertices, dtype=float) * np.asarray(scale, dtype=float))


def capsules_from_meshes(
    geom_model: pin.GeometryModel, *, skip: Iterable[str] = ()
) -> pin.GeometryModel:
    """Return a copy of ``geom_model`` with meshes and cylinders replaced by capsules.

    Each mesh object is replaced by :func:`fit_capsule` of its vertices; each
    ``coal.Cylinder`` of radius ``r`` and length ``l`` by the capsule of radius
    ``r`` and segment length ``l`` (the smallest capsule containing it along its
    axis). Spheres, capsules, boxes and other primitives are copied. Objects
    whose name is in ``skip`` are dropped.

    Args:
        geom_model: A Pinocchio geometry model (not modified).
        skip: Names of geometry objects to drop.

    Returns:
        A new geometry model; object names are kept.
    """
    skip = set(skip)
    out = pin.GeometryModel()
    for obj in geom_model.geometryObjects:
        if obj.name in skip:
            continue
        geometry = obj.geometry
        if isinstance(geometry, coal.Cylinder):
            shape = coal.Capsule(float(geometry.radius), 2.0 * float(geometry.halfLength))
            out.addGeometryObject(_geometry_object(obj.name, obj, pin.SE3(obj.placement), shape))
        elif isinstance(geometry, coal.BVHModelBase) or obj.meshPath.lower().endswith(
            (".stl", ".dae", ".obj", ".ply")
        ):
            shape, local = fit_capsule(_mesh_vertices(obj))
            out.addGeometryObject(_geometry_object(obj.name, obj, obj.placement * local, shape))
        else:
            out.addGeometryObject(pin.GeometryObject(obj))
    return out


def bounding_spheres(geom_model: pin.GeometryModel) -> tuple[np.ndarray, np.ndarray]:
    """Return each object's bounding sphere in its own frame.

    Returns:
        ``(centres, radii)``: (G, 3) centres in each object's local frame and
        (G,) radii, in metres, from coal's local AABB (exact for spheres and
        capsules centred on their frame).
    """
    n = len(geom_model.geometryObjects)
    centres = np.zeros((n, 3))
    radii = np.zeros(n)
    for i, obj in enumerate(geom_model.geometryObjects):
        g = obj.geometry
        if isinstance(g, coal.Sphere):
            radii[i] = float(g.radius)
        elif isinstance(g, coal.Capsule):
            radii[i] = float(g.radius) + float(g.halfLength)
        else:
            g.computeLocalAABB()
            centres[i] = np.asarray(g.aabb_center, dtype=float)
            radii[i] = float(g.aabb_radius)
    return centres, radii


def _collision_ancestors(model: pin.Model, joint: int, carriers: set[int], hops: int) -> set[int]:
    """The ``hops`` nearest strict ancestors of ``joint`` that carry geometry (0: universe)."""
    out: set[int] = set()
    j = joint
    for _ in range(hops):
        j = model.parents[j]
        while j > 0 and j not in carriers:
            j = model.parents[j]
        out.add(j)
        if j == 0:
            break
    return out


def self_collision_pairs(
    model: pin.Model,
    geom_model: pin.GeometryModel,
    *,
    srdf: str | Path | None = None,
    q_reference: np.ndarray | None = None,
    touching_margin: float = 0.0,
    neighbour_hops: int = 1,
) -> list[tuple[str, str]]:
    """Choose the self-collision pairs of a robot.

    Candidates are all pairs of geometry objects on different joints. Then:

    * with an SRDF, its ``disable_collisions`` entries are removed
      (Pinocchio's ``removeCollisionPairs``);
    * without one, pairs of kinematic neighbours are removed: a body and its
      ``neighbour_hops`` nearest ancestor bodies that carry geometry (joints
      without geometry are skipped, so e.g. a torso after two bare waist joints
      neighbours the pelvis);
    * with ``q_reference``, pairs closer than ``touching_margin`` (m) at that
      configuration are removed (they touch by design, like MoveIt's
      "Default" pairs).

    Args:
        model: Kinematic model.
        geom_model: Collision model (its collision pairs are overwritten).
        srdf: Optional SRDF file.
        q_reference: Optional configuration (nq,) for the touching test.
        touching_margin: Distance (m) at or below which a pair counts as touching.
        neighbour_hops: How many geometry-carrying ancestors count as neighbours
            (1: parent only; 2: parent and grandparent). Unused with an SRDF.

    Returns:
        Pairs of geometry object names, in geometry-model order.
    """
    objects = list(geom_model.geometryObjects)
    carriers = {obj.parentJoint for obj in objects}
    geom_model.removeAllCollisionPairs()
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            ji, jj = objects[i].parentJoint, objects[j].parentJoint
            if ji == jj:
                continue
            if srdf is None and (
                jj in _collision_ancestors(model, ji, carriers, neighbour_hops)
                or ji in _collision_ancestors(model, jj, carriers, neighbour_hops)
            ):
                continue
            geom_model.addCollisionPair(pin.CollisionPair(i, j))
    if srdf is not None:
        pin.removeCollisionPairs(model, geom_model, str(srdf))
    if q_reference is not None:
        remove_touching_pairs(model, geom_model, q_reference, margin=touching_margin)
    return [(objects[cp.first].name, objects[cp.second].name) for cp in geom_model.collisionPairs]


def remove_touching_pairs(
    model: pin.Model,
    geom_model: pin.GeometryModel,
    q: np.ndarray,
    *,
    margin: float = 0.0,
) -> list[tuple[str, str]]:
    """Remove from ``geom_model`` the collision pairs closer than ``margin`` (m) at ``q``.

    Returns:
        The removed pairs, as geometry object names.
    """
    data = model.createData()
    geom_data = pin.GeometryData(geom_model)
    pin.updateGeometryPlacements(model, data, geom_model, geom_data, np.asarray(q, dtype=float))
    removed = []
    for k, cp in enumerate(geom_model.collisionPairs):
        if pin.computeDistance(geom_model, geom_data, k).min_distance <= margin:
            removed.append((int(cp.first), int(cp.second)))  # copy: cp is a live proxy
    for first, second in removed:
        geom_model.removeCollisionPair(pin.CollisionPair(first, second))
    names = [o.name for o in geom_model.geometryObjects]
    return [(names[a], names[b]) for a, b in removed]
