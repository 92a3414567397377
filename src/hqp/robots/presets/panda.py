"""The Franka Emika Panda (``load("panda")``) and two facing each other (``load("dual_panda")``)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin

from hqp._checks import positive

from ..data import robot_file, share_dir
from ..geometry import merge_capsules, remove_touching_pairs, self_collision_pairs
from ..robot import Robot
from ..urdf import reduce_model

__all__ = ["PANDA_EE", "dual_panda", "panda"]


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_PANDA_URDF = "panda_description/urdf/panda_collision.urdf"
_PANDA_SRDF = "panda_description/srdf/panda.srdf"
_PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
PANDA_EE = "panda_hand_tcp"


def _panda_parts(
    *, visuals: bool
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel | None, np.ndarray]:
    """Reduced 7-DoF Panda: model, capsule collision model, visual model, SRDF q0."""
    urdf, srdf = str(robot_file(_PANDA_URDF)), str(robot_file(_PANDA_SRDF))
    share = [str(share_dir())]
    model = pin.buildModelFromUrdf(urdf)
    geometries = [
        merge_capsules(pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=share))
    ]
    if visuals:
        geometries.append(pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=share))
    pin.loadReferenceConfigurations(model, srdf)
    q_full = np.array(model.referenceConfigurations["default"], dtype=float)
    finger = q_full[model.joints[model.getJointId(_PANDA_FINGERS[0])].idx_q]
    q_full[model.joints[model.getJointId(_PANDA_FINGERS[1])].idx_q] = finger  # mimic joint
    reduced, geometries, q0 = reduce_model(model, geometries, _PANDA_FINGERS, q_full)
    return reduced, geometries[0], (geometries[1] if visuals else None), q0


@functools.cache
def _panda_pair_names() -> tuple[tuple[str, str], ...]:
    model, collision, _, _ = _panda_parts(visuals=False)
    srdf = robot_file(_PANDA_SRDF)
    return tuple(self_collision_pairs(model, collision, srdf=srdf))


def panda() -> Robot:
    """Load the Franka Emika Panda arm with the fingers locked (7 DoF).

    Kinematics and visuals from ``panda_description/urdf/panda_collision.urdf``;
    each link's cylinder-plus-two-spheres collision description becomes one
    capsule (13 in all). Fingers are locked at the SRDF ``default`` opening with
    ``pinocchio.buildReducedModel``; ``q0`` is the SRDF ``default`` arm pose.
    Self-collision pairs: all pairs on different joints minus the SRDF's
    ``disable_collisions``. Visual meshes load on first access.
    """
    model, collision, _, q0 = _panda_parts(visuals=False)
    return Robot(
        name="panda",
        model=model,
        collision_model=collision,
        visual_model=lambda: _panda_parts(visuals=True)[2],
        q0=q0,
        ee_frame=PANDA_EE,
        self_collision_pairs=_panda_pair_names(),
        description="Franka Emika Panda, fingers locked (example-robot-data)",
    )


# ---------------------------------------------------------------------- dual panda
def _prefixed(
    model: pin.Model, geometries: list[pin.GeometryModel], prefix: str
) -> tuple[pin.Model, list[pin.GeometryModel]]:
    model = pin.Model(model)
    for j in range(1, model.njoints):
        model.names[j] = prefix + model.names[j]
    for i in range(model.nframes):
        frame = model.frames[i]
        if i > 0:
            frame.name = prefix + frame.name
            model.frames[i] = frame
    renamed = []
    for geom in geometries:
        out = pin.GeometryModel()
        for obj in geom.geometryObjects:
            copy = pin.GeometryObject(obj)
            copy.name = prefix + copy.name
            out.addGeometryObject(copy)
        renamed.append(out)
    return model, renamed


def _dual_parts(
    spacing: float, *, visuals: bool
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel | None, np.ndarray]:
    arm, collision, visual, q_arm = _panda_parts(visuals=visuals)
    geometries = [collision] + ([visual] if visual is not None else [])
    left, left_geoms = _prefixed(arm, geometries, "left_")
    right, right_geoms = _prefixed(arm, geometries, "right_")
    # Each Panda faces its base +x; turn them to face each other across y.
    M_left = pin.SE3(_rot_z(-math.pi / 2), np.array([0.0, spacing / 2, 0.0]))
    M_right = pin.SE3(_rot_z(math.pi / 2), np.array([0.0, -spacing / 2, 0.0]))
    base = pin.Model()
    base.name = "dual_panda"
    out_geoms = []
    model = base
    for k in range(len(geometries)):
        m, g = pin.appendModel(base, left, pin.GeometryModel(), left_geoms[k], 0, M_left)
        m, g = pin.appendModel(m, right, g, right_geoms[k], 0, M_right)
        out_geoms.append(g)
        model = m
    q0 = np.concatenate([q_arm, q_arm])
    return model, out_geoms[0], (out_geoms[1] if visuals else None), q0


def dual_panda(*, spacing: float = 1.0) -> Robot:
    """Load two Pandas on one base, facing each other (14 DoF).

    The left arm's base is at ``(0, +spacing/2, 0)`` facing -y, the right arm's
    at ``(0, -spacing/2, 0)`` facing +y (world z up), assembled with
    ``pinocchio.appendModel``. Every joint, frame and geometry name of the
    Panda is prefixed ``left_`` or ``right_``; ``q`` is ``[q_left, q_right]``.
    Self-collision pairs: each arm's SRDF-filtered pairs, plus every left-right
    pair except the two fixed bases, minus pairs already touching at ``q0``.

    Args:
        spacing: Distance (m) between the two bases, > 0.

    Raises:
        InvalidOptionError: Bad ``spacing``.
    """
    spacing = positive(spacing, "dual_panda: spacing")
    model, collision, _, q0 = _dual_parts(spacing, visuals=False)
    names = [o.name for o in collision.geometryObjects]
    joint_of = {o.name: o.parentJoint for o in collision.geometryObjects}
    pairs = [(p + a, p + b) for p in ("left_", "right_") for a, b in _panda_pair_names()]
    pairs += [
        (a, b)
        for a in names
        if a.startswith("left_")
        for b in names
        if b.startswith("right_") and not (joint_of[a] == 0 and joint_of[b] == 0)
    ]
    collision.removeAllCollisionPairs()
    ids = {n: i for i, n in enumerate(names)}
    for a, b in pairs:
        collision.addCollisionPair(pin.CollisionPair(ids[a], ids[b]))
    remove_touching_pairs(model, collision, q0)
    pairs = [(names[cp.first], names[cp.second]) for cp in collision.collisionPairs]
    return Robot(
        name="dual_panda",
        model=model,
        collision_model=collision,
        visual_model=lambda: _dual_parts(spacing, visuals=True)[2],
        q0=q0,
        ee_frame="left_" + PANDA_EE,
        hand_frames=("left_" + PANDA_EE, "right_" + PANDA_EE),
        self_collision_pairs=pairs,
        description=f"two Pandas facing each other, bases {spacing} m apart",
    )
