"""The Unitree G1 humanoid on a free-flyer base: ``load("humanoid")`` (alias ``"g1"``)."""

from __future__ import annotations

import functools
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ..data import robot_file, share_dir
from ..geometry import PRIMITIVE_COLOR, capsules_from_meshes, fit_mesh_file, self_collision_pairs
from ..robot import Robot

__all__ = ["G1_STANDING", "humanoid"]


_G1_URDF = "g1_description/urdf/g1_29dof_rev_1_0.urdf"
_G1_SIDES = ("left", "right")
#: Links whose collision mesh is dropped: a decorative plate inside the torso capsule.
_G1_SKIP = ("logo_link_0",)
#: Standing posture: knees slightly bent, hip + knee + ankle pitch = 0 keeps the soles flat.
G1_STANDING = {
    "hip_pitch_joint": -0.1,
    "knee_joint": 0.3,
    "ankle_pitch_joint": -0.2,
    "shoulder_pitch_joint": 0.2,
    "shoulder_roll_joint": 0.4,
    "elbow_joint": 0.6,
}


@functools.cache
def _g1_geometry() -> tuple[tuple[Any, ...], ...]:
    """Collision primitives and sole contact points of the G1, computed once per process.

    Returns tuples ``(kind, data...)``: ``("shape", name, joint_name, frame_name,
    placement, shape)`` for collision primitives and ``("contact", side,
    joint_name, frame_name, points)`` for the soles.
    """
    urdf = str(robot_file(_G1_URDF))
    model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    raw = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[str(share_dir())])
    out: list[tuple[Any, ...]] = []
    feet = {f"{side}_ankle_roll_link" for side in _G1_SIDES}
    meshes = pin.GeometryModel()
    contacts: dict[str, list[np.ndarray]] = {}
    for obj in raw.geometryObjects:
        frame = model.frames[obj.parentFrame].name
        if frame in feet and isinstance(obj.geometry, coal.Sphere):
            # Sole contact: the lowest point of each small sphere.
            p = obj.placement.translation - np.array([0.0, 0.0, float(obj.geometry.radius)])
            contacts.setdefault(frame, []).append(p)
        elif obj.name not in _G1_SKIP:
            meshes.addGeometryObject(obj)
    for obj in capsules_from_meshes(meshes).geometryObjects:
        out.append(
            (
                "shape",
                obj.name,
                model.names[obj.parentJoint],
                model.frames[obj.parentFrame].name,
                pin.SE3(obj.placement),
                obj.geometry,
            )
        )
    for side in _G1_SIDES:
        frame = f"{side}_ankle_roll_link"
        joint = model.frames[model.getFrameId(frame)].parentJoint
        pts = np.array(contacts[frame])
        centre = pts.mean(axis=0)
        order = np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))
        pts = pts[order]
        out.append(("contact", side, model.names[joint], frame, pts))
        # Foot: the capsule inscribed in the contact rectangle, its lower surface on the sole.
        half_width = 0.5 * float(pts[:, 1].max() - pts[:, 1].min())
        r = half_width
        x_lo, x_hi = float(pts[:, 0].min()) + r, float(pts[:, 0].max()) - r
        sole_z = float(pts[:, 2].mean())
        placement = pin.SE3(
            np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
            np.array([0.5 * (x_lo + x_hi), centre[1], sole_z + r]),
        )
        out.append(
            (
                "shape",
                f"{frame}_0",
                model.names[joint],
                frame,
                placement,
                coal.Capsule(r, x_hi - x_lo),
            )
        )
        # Hand: the URDF gives it no collision geometry; fit its visual mesh.
        hand = f"{side}_rubber_hand"
        shape, local = fit_mesh_file(robot_file(f"g1_description/meshes/{hand}.STL"))
        hand_frame = model.frames[model.getFrameId(hand)]
        out.append(
            (
                "shape",
                f"{hand}_0",
                model.names[hand_frame.parentJoint],
                hand,
                hand_frame.placement * local,
                shape,
            )
        )
    return tuple(out)


def _g1_visuals(model: pin.Model) -> pin.GeometryModel:
    urdf = str(robot_file(_G1_URDF))
    return pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=[str(share_dir())])


def humanoid() -> Robot:
    """Load the Unitree G1 humanoid (29 joints) on a free-flyer base (nq = 36, nv = 35).

    From ``g1_description/urdf/g1_29dof_rev_1_0.urdf`` with
    ``pinocchio.JointModelFreeFlyer()`` as root joint (``"root_joint"``, body
    ``"pelvis"``). Added frames: ``left_sole`` / ``right_sole`` (sole centre,
    axes of the ankle-roll link, z up when flat) and ``<side>_sole_contact_<k>``
    (k = 0..3, the URDF's four sole contact spheres, lowest points,
    counter-clockwise). Hands: ``left_rubber_hand`` / ``right_rubber_hand``.

    Collision primitives: one capsule fitted to each link's collision mesh
    (shoulder cylinders become their bounding capsules), a foot capsule
    inscribed in the sole contact rectangle, a capsule fitted to each hand's
    visual mesh (the URDF has no hand collision). Self pairs: all pairs on
    different joints, minus kinematic neighbours up to two bodies apart (the
    hip, shoulder and wrist links are nested within a few centimetres) and
    pairs touching at ``q0``.

    ``q0``: standing, knees slightly bent (:data:`G1_STANDING`), soles flat at
    world z = 0, pelvis above the origin.
    """
    urdf = str(robot_file(_G1_URDF))
    model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    spec = _g1_geometry()
    contact_frames: dict[str, tuple[str, ...]] = {}
    for item in spec:
        if item[0] != "contact":
            continue
        _, side, joint_name, frame_name, pts = item
        joint = model.getJointId(joint_name)
        parent = model.getFrameId(frame_name)
        centre = pts.mean(axis=0)
        sole = f"{side}_sole"
        model.addFrame(
            pin.Frame(sole, joint, parent, pin.SE3(np.eye(3), centre), pin.FrameType.OP_FRAME)
        )
        names = []
        for k, p in enumerate(pts):
            name = f"{side}_sole_contact_{k}"
            model.addFrame(
                pin.Frame(name, joint, parent, pin.SE3(np.eye(3), p), pin.FrameType.OP_FRAME)
            )
            names.append(name)
        contact_frames[sole] = tuple(names)
    collision = pin.GeometryModel()
    for item in spec:
        if item[0] != "shape":
            continue
        _, name, joint_name, frame_name, placement, shape = item
        obj = pin.GeometryObject(
            name,
            model.getJointId(joint_name),
            model.getFrameId(frame_name),
            pin.SE3(placement),
            shape.clone(),
        )
        obj.meshColor = PRIMITIVE_COLOR.copy()
        collision.addGeometryObject(obj)

    q0 = _g1_standing(model)
    pairs = self_collision_pairs(model, collision, q_reference=q0, neighbour_hops=2)
    return Robot(
        name="humanoid",
        model=model,
        collision_model=collision,
        visual_model=lambda: _g1_visuals(model),
        q0=q0,
        ee_frame="left_rubber_hand",
        hand_frames=("left_rubber_hand", "right_rubber_hand"),
        foot_frames=("left_sole", "right_sole"),
        contact_points=contact_frames,
        self_collision_pairs=pairs,
        description="Unitree G1 humanoid, 29 joints, free-flyer base (example-robot-data)",
    )


def _g1_standing(model: pin.Model) -> np.ndarray:
    q = np.array(pin.neutral(model), dtype=float)
    for side in _G1_SIDES:
        for joint, value in G1_STANDING.items():
            sign = -1.0 if (side == "right" and "roll" in joint) else 1.0
            q[model.joints[model.getJointId(f"{side}_{joint}")].idx_q] = sign * value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    q[2] = -0.5 * sum(data.oMf[model.getFrameId(f"{s}_sole")].translation[2] for s in _G1_SIDES)
    return q
