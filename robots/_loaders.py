"""Robot loaders: the built-in robots and :func:`from_urdf`.

Built-in robots (see ``docs/robots.md``):

* ``"planar"``: N-link planar arm built in code, revolute joints about z,
  moving in the world x-y plane; one capsule per link; end frame ``"ee"``.
* ``"panda"``: Franka Emika Panda (``example-robot-data``), fingers locked,
  7 DoF, capsules from ``panda_collision.urdf``, end frame ``"panda_hand_tcp"``.
* ``"dual_panda"``: two Pandas facing each other on one base, 14 DoF, names
  prefixed ``left_`` / ``right_``.
* ``"humanoid"`` (alias ``"g1"``): Unitree G1 (29 DoF) on a free-flyer base,
  capsules fitted to the link meshes, standing ``q0`` with flat soles at z = 0.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hqp._validation import as_vector
from hqp.errors import InvalidOptionError

from ._data import robot_file, share_dir
from ._errors import (
    InvalidConfigurationError,
    RobotDataNotFoundError,
    UnknownRobotError,
)
from ._geometry import (
    PRIMITIVE_COLOR,
    capsules_from_meshes,
    fit_mesh_file,
    merge_capsules,
    remove_touching_pairs,
    self_collision_pairs,
)
from .robot import Robot

__all__ = [
    "ROBOTS",
    "available_robots",
    "dual_panda",
    "from_urdf",
    "humanoid",
    "load",
    "panda",
    "planar",
]


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _positive(value: Any, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise InvalidOptionError(f"{what} must be finite and > 0, got {x}")
    return x


def _reduce(
    model: pin.Model,
    geometries: list[pin.GeometryModel],
    locked: Iterable[str],
    q_full: np.ndarray,
) -> tuple[pin.Model, list[pin.GeometryModel], np.ndarray]:
    """Lock joints with ``pin.buildReducedModel``; return the reduced ``q_full``."""
    locked = list(locked)
    if not locked:
        return model, geometries, q_full
    ids = []
    for name in locked:
        if not model.existJointName(name):
            raise InvalidOptionError(
                f"locked joint {name!r} does not exist; joints: {', '.join(list(model.names)[1:])}"
            )
        ids.append(model.getJointId(name))
    reduced, reduced_geometries = pin.buildReducedModel(model, geometries, ids, q_full)
    q = np.zeros(reduced.nq)
    for j in range(1, reduced.njoints):
        kept = reduced.joints[j]
        source = model.joints[model.getJointId(reduced.names[j])]
        q[kept.idx_q : kept.idx_q + kept.nq] = q_full[source.idx_q : source.idx_q + source.nq]
    return reduced, list(reduced_geometries), q


# ---------------------------------------------------------------------- planar
def planar(
    *,
    n: int = 4,
    link_length: float | Sequence[float] = 0.5,
    link_radius: float = 0.05,
    link_mass: float = 1.0,
    joint_limit: float = math.pi,
    velocity_limit: float = 2.0,
    q0: Any | None = None,
) -> Robot:
    """Build an ``n``-link planar arm moving in the world x-y plane.

    Joint ``joint<i>`` (i = 1..n) is revolute about z; link ``link<i>`` runs
    along its joint's x axis from joint i to joint i+1; frame ``"ee"`` sits at
    the tip of the last link. Each link is a ``coal.Capsule`` of radius
    ``link_radius`` along it (``link<i>_0``) and a uniform rod of ``link_mass``.
    Self-collision pairs: all links two or more apart.

    Args:
        n: Number of links (>= 1).
        link_length: Length (m) of every link, or one length per link.
        link_radius: Capsule radius (m).
        link_mass: Mass (kg) of each link.
        joint_limit: Joint limits are ``[-joint_limit, joint_limit]`` (rad).
        velocity_limit: Joint speed limit (rad/s).
        q0: Default configuration (n,); default 0.3 rad at every joint (a
            gentle curl, away from the straight-arm singularity).

    Raises:
        InvalidOptionError: Bad option value.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InvalidOptionError(f"planar: n must be an integer >= 1, got {n!r}")
    n = int(n)
    lengths = (
        np.broadcast_to(np.asarray(link_length, dtype=float), (n,))
        if np.ndim(link_length) == 0
        else np.asarray(link_length, dtype=float)
    )
    if lengths.shape != (n,):
        raise InvalidOptionError(
            f"planar: link_length has {lengths.size} entries, expected 1 or n = {n}"
        )
    for i, length in enumerate(lengths):
        _positive(length, f"planar: link_length[{i}]")
    radius = _positive(link_radius, "planar: link_radius")
    mass = _positive(link_mass, "planar: link_mass")
    limit = _positive(joint_limit, "planar: joint_limit")
    vmax = _positive(velocity_limit, "planar: velocity_limit")

    model = pin.Model()
    model.name = f"planar{n}"
    geom = pin.GeometryModel()
    parent, placement, parent_frame = 0, pin.SE3.Identity(), 0
    to_x = pin.SE3(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), np.zeros(3))
    for i, length in enumerate(lengths):
        jid = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            f"joint{i + 1}",
            np.array([100.0]),
            np.array([vmax]),
            np.array([-limit]),
            np.array([limit]),
        )
        jframe = model.addJointFrame(jid, parent_frame)
        rod = np.diag([mass * radius**2 / 2.0, mass * length**2 / 12.0, mass * length**2 / 12.0])
        model.appendBodyToJoint(
            jid, pin.Inertia(mass, np.array([length / 2, 0.0, 0.0]), rod), pin.SE3.Identity()
        )
        bframe = model.addBodyFrame(f"link{i + 1}", jid, pin.SE3.Identity(), jframe)
        obj = pin.GeometryObject(
            f"link{i + 1}_0",
            jid,
            bframe,
            pin.SE3(to_x.rotation, np.array([length / 2.0, 0.0, 0.0])),
            coal.Capsule(radius, float(length)),
        )
        obj.meshColor = PRIMITIVE_COLOR.copy()
        geom.addGeometryObject(obj)
        parent, parent_frame = jid, bframe
        placement = pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
    model.addFrame(pin.Frame("ee", parent, parent_frame, placement, pin.FrameType.OP_FRAME))
    pairs = [(f"link{i + 1}_0", f"link{j + 1}_0") for i in range(n) for j in range(i + 2, n)]
    return Robot(
        name="planar",
        model=model,
        collision_model=geom,
        visual_model=None,
        q0=np.full(n, 0.3) if q0 is None else q0,
        ee_frame="ee",
        self_collision_pairs=pairs,
        description=f"{n}-link planar arm in the x-y plane (built in code)",
    )


# ---------------------------------------------------------------------- panda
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
    reduced, geometries, q0 = _reduce(model, geometries, _PANDA_FINGERS, q_full)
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
    spacing = _positive(spacing, "dual_panda: spacing")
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


# ---------------------------------------------------------------------- humanoid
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


# ---------------------------------------------------------------------- from_urdf
def from_urdf(
    path: str | Path,
    *,
    package_dirs: Sequence[str | Path] | None = None,
    srdf: str | Path | None = None,
    floating_base: bool = False,
    ee_frame: str | None = None,
    q0: Any | None = None,
    reference_configuration: str = "default",
    locked_joints: Sequence[str] = (),
    fit_capsules: bool = True,
    name: str | None = None,
) -> Robot:
    """Load a robot from a URDF file.

    Args:
        path: URDF file.
        package_dirs: Folders in which ``package://<pkg>/...`` mesh paths are
            resolved (a folder containing ``<pkg>``). Default: the three
            folders above the URDF, then example-robot-data's share folder.
        srdf: Optional SRDF: its ``disable_collisions`` entries filter the self
            pairs and its group states provide ``q0``.
        floating_base: Put a ``pinocchio.JointModelFreeFlyer()`` root joint.
        ee_frame: Default end-effector frame (default: the model's last frame).
        q0: Default configuration (nq of the model after locking). Default: the
            SRDF group state ``reference_configuration`` if present, otherwise the
            middle of each limited joint's range and neutral elsewhere.
        reference_configuration: SRDF group state used for ``q0``.
        locked_joints: Joints to lock (``pinocchio.buildReducedModel``) at their value in
            the default configuration described for ``q0``.
        fit_capsules: Replace collision meshes by fitted capsules and cylinders
            by capsules (see :func:`hqp.robots.fit_capsule`); ``False`` keeps
            the URDF's collision geometry (meshes are slow to query).
        name: Robot name (default: the URDF's robot name).

    Raises:
        RobotDataNotFoundError: Missing URDF/SRDF file.
        InvalidOptionError: Unknown locked joint.
        InvalidConfigurationError: ``q0`` malformed or not strictly inside the limits.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotDataNotFoundError(f"from_urdf: no URDF file at {str(path)!r}")
    if srdf is not None and not Path(srdf).is_file():
        raise RobotDataNotFoundError(f"from_urdf: no SRDF file at {str(srdf)!r}")
    if package_dirs is None:
        dirs = [str(p) for p in list(path.resolve().parents)[:3]]
        try:
            dirs.append(str(share_dir()))
        except RobotDataNotFoundError:
            pass
    else:
        dirs = [str(Path(p)) for p in package_dirs]
    urdf = str(path)

    def build(visuals: bool) -> tuple[pin.Model, list[pin.GeometryModel], np.ndarray]:
        model = (
            pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
            if floating_base
            else pin.buildModelFromUrdf(urdf)
        )
        geoms = [pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=dirs)]
        if fit_capsules:
            geoms[0] = capsules_from_meshes(geoms[0])
        if visuals:
            geoms.append(pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=dirs))
        q_full = _default_q(model, srdf, reference_configuration)
        return _reduce(model, geoms, locked_joints, q_full)

    model, geoms, q_default = build(False)
    collision = geoms[0]
    robot_name = name or model.name or path.stem
    q_start = q_default
    if q0 is not None:
        q_start = as_vector(q0, f"{robot_name}: q0", error=InvalidConfigurationError, size=model.nq)
    pairs = self_collision_pairs(model, collision, srdf=srdf, q_reference=q_start)
    return Robot(
        name=robot_name,
        model=model,
        collision_model=collision,
        visual_model=lambda: build(True)[1][1],
        q0=q_start,
        ee_frame=ee_frame if ee_frame is not None else model.frames[model.nframes - 1].name,
        self_collision_pairs=pairs,
        description=f"from {path.name}",
    )


def _default_q(model: pin.Model, srdf: str | Path | None, reference: str) -> np.ndarray:
    if srdf is not None:
        pin.loadReferenceConfigurations(model, str(srdf))
        if reference in model.referenceConfigurations:
            return np.array(model.referenceConfigurations[reference], dtype=float)
    from .robot import _limits

    q = np.array(pin.neutral(model), dtype=float)
    lower, upper, limited = _limits(model)
    q[limited] = 0.5 * (lower[limited] + upper[limited])
    return q


# ---------------------------------------------------------------------- registry
ROBOTS: dict[str, Callable[..., Robot]] = {
    "planar": planar,
    "panda": panda,
    "dual_panda": dual_panda,
    "humanoid": humanoid,
    "g1": humanoid,
}


def available_robots() -> tuple[str, ...]:
    """Names accepted by :func:`load` (``"g1"`` is an alias of ``"humanoid"``)."""
    return tuple(ROBOTS)


def load(name: str, **options: Any) -> Robot:
    """Load a built-in robot by name.

    Args:
        name: One of :func:`available_robots`: ``"planar"``, ``"panda"``,
            ``"dual_panda"``, ``"humanoid"`` (alias ``"g1"``).
        **options: Keyword options of the robot's builder, e.g.
            ``load("planar", n=3)`` or ``load("dual_panda", spacing=0.8)``.

    Raises:
        UnknownRobotError: Unknown name; the message lists the available ones.
        InvalidOptionError: An option the robot does not take, or a bad value.
    """
    builder = ROBOTS.get(name) if isinstance(name, str) else None
    if builder is None:
        import difflib

        close = difflib.get_close_matches(str(name), ROBOTS, n=3, cutoff=0.5)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
        raise UnknownRobotError(f"unknown robot {name!r}{hint}; available: {', '.join(ROBOTS)}")
    accepted = [
        p.name
        for p in inspect.signature(builder).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise InvalidOptionError(
            f"robot {name!r} does not take option(s) {', '.join(unknown)}; "
            f"it takes: {', '.join(accepted) if accepted else 'no options'}"
        )
    return builder(**options)
