"""Robots from URDF (and SRDF) files: :func:`from_urdf`, with defaults that work as they come.

What a URDF alone leaves open, and how :func:`from_urdf` decides it (each
choice is logged to the ``"hqp"`` logger and written into
:attr:`hqp.robots.Robot.description`):

* the end effector: the SRDF's first ``<end_effector parent_link=...>``, else
  the tip of the longest kinematic chain (most actuated joints from the root);
* the default configuration ``q0``: the SRDF group state named
  ``reference_configuration`` (default ``"default"``), else the SRDF's first
  group state, else a mid-range posture that is not singular for that end
  effector (a zero posture is singular for many arms, the UR5 for one); a
  group state's coordinate on a joint limit is moved 1 mrad (or mm) inside,
  since ``q0`` must be strictly inside the limits (Talos' grippers);
* joints whose URDF range is [0, 0] (a ``<limit>`` without ``lower`` and
  ``upper``, as free wheels are often written) get no position limit;
* contact points, for legged robots: the frames the caller names
  (``contact_frames``), each a point foot.
"""

from __future__ import annotations

import difflib
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hqp._checks import as_vector
from hqp.errors import (
    InvalidConfigurationError,
    InvalidOptionError,
    RobotDataNotFoundError,
    UnknownFrameError,
)

from .data import share_dir
from .geometry import capsules_from_meshes, self_collision_pairs
from .robot import Robot, _limits

__all__ = ["from_urdf", "reduce_model"]

logger = logging.getLogger("hqp")

#: Candidate postures tried for a non-singular default ``q0``.
_POSTURE_CANDIDATES = 32
#: Largest offset (rad or m, and fraction of a joint's half range) from mid-range.
_POSTURE_SPREAD = 0.6
#: How far inside its limit an SRDF group state's coordinate on a limit is moved
#: (rad or m; at most 1 % of the joint's range): a default configuration must be
#: strictly inside the limits.
_LIMIT_CLEARANCE = 1e-3


def reduce_model(
    model: pin.Model,
    geometries: list[pin.GeometryModel],
    locked: Iterable[str],
    q_full: np.ndarray,
) -> tuple[pin.Model, list[pin.GeometryModel], np.ndarray]:
    """Lock joints with ``pinocchio.buildReducedModel``; return the reduced ``q_full``.

    Raises:
        InvalidOptionError: A locked joint does not exist (the message lists the joints).
    """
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


def _srdf_end_effector(srdf: str | Path | None) -> str | None:
    """``parent_link`` of the SRDF's first ``<end_effector>``, if any."""
    if srdf is None:
        return None
    for element in ET.parse(str(srdf)).getroot().iter("end_effector"):
        link = element.get("parent_link")
        if link:
            return link
    return None


def _chain_tip(model: pin.Model) -> str:
    """The frame at the end of the longest chain (most moving joints from the root)."""
    depth = np.zeros(model.njoints, dtype=int)
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + (1 if model.joints[j].nv > 0 else 0)
    best, best_key = 0, (-1, -1)
    for i in range(1, model.nframes):
        frame = model.frames[i]
        # Deepest joint first; among its frames the last one declared (the link
        # tip in URDF order), bodies and operational frames only.
        if frame.type not in (pin.FrameType.BODY, pin.FrameType.OP_FRAME):
            continue
        key = (int(depth[frame.parentJoint]), i)
        if key > best_key:
            best, best_key = i, key
    return model.frames[best].name


def _open_empty_ranges(model: pin.Model) -> list[str]:
    """Give the one-coordinate joints whose URDF range is [0, 0] no position limit.

    ``lower`` and ``upper`` of a URDF ``<limit>`` default to 0, so a limit tag
    that only gives effort and velocity reads as the empty range [0, 0]:
    example-robot-data's Centauro wheels ("actually continuous") and its
    double pendulum write their free joints so. No configuration is strictly
    inside an empty range; a joint meant not to move is a fixed joint.
    Returns the names of the joints changed (the model is changed in place).
    """
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    opened = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        i = joint.idx_q
        if joint.nq == 1 and joint.nv == 1 and lower[i] == 0.0 and upper[i] == 0.0:
            lower[i], upper[i] = -np.finfo(float).max, np.finfo(float).max
            opened.append(model.names[j])
    if opened:
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    return opened


def _clear_of_limits(model: pin.Model, q: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """``q`` with every coordinate on a joint limit moved :data:`_LIMIT_CLEARANCE` inside.

    Returns the new ``q`` and the names of the joints moved.
    """
    lower, upper, limited = _limits(model)
    step = np.minimum(_LIMIT_CLEARANCE, 0.01 * (upper - lower))
    low = limited & (q <= lower)
    high = limited & (q >= upper)
    if not (low.any() or high.any()):
        return q, []
    q = q.copy()
    q[low] = lower[low] + step[low]
    q[high] = upper[high] - step[high]
    moved = low | high
    names = [
        model.names[j]
        for j in range(1, model.njoints)
        if moved[model.joints[j].idx_q : model.joints[j].idx_q + model.joints[j].nq].any()
    ]
    return q, names


def _inside(model: pin.Model, q: np.ndarray) -> bool:
    """Whether ``q`` is within the limits (on a limit counts: joints locked there are fine)."""
    lower, upper, limited = _limits(model)
    return bool(np.all((q[limited] >= lower[limited]) & (q[limited] <= upper[limited])))


def _srdf_configuration(model: pin.Model, srdf: str | Path | None, name: str) -> tuple[Any, str]:
    """``(q, source)`` from the SRDF's group state ``name``, else its first usable one.

    A group state outside the joint limits (some SRDFs have them, e.g.
    example-robot-data's Kinova ``arm_up``) is skipped, logged like the other
    choices. ``(None, "")`` when there is none to use.
    """
    if srdf is None:
        return None, ""
    pin.loadReferenceConfigurations(model, str(srdf))
    states = model.referenceConfigurations
    names = [name] if name in states else []
    names += [
        e.get("name")
        for e in ET.parse(str(srdf)).getroot().iter("group_state")
        if e.get("name") in states and e.get("name") != name
    ]
    for state_name in names:
        q = np.array(states[state_name], dtype=float)
        if _inside(model, q):
            return q, f"SRDF group state {state_name!r}"
        logger.info(
            "from_urdf(%s): SRDF group state %r is outside the joint limits; not used",
            Path(srdf).name,
            state_name,
        )
    return None, ""


def _sigma_min(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> float:
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    rows = J if model.nv >= 6 else J[:3]
    s = np.linalg.svd(rows, compute_uv=False)
    return float(s[-1]) if s.size else 0.0


def _mid_range_posture(model: pin.Model, ee_frame: str) -> tuple[np.ndarray, str]:
    """A posture near mid-range, chosen among a few deterministic ones for the largest σ_min.

    σ_min is the smallest singular value of the end effector's Jacobian
    (LOCAL_WORLD_ALIGNED; position rows only for robots with fewer than 6
    joints). Unlimited joints start at 0.
    """
    lower, upper, limited = _limits(model)
    q_mid = np.array(pin.neutral(model), dtype=float)
    q_mid[limited] = 0.5 * (lower[limited] + upper[limited])
    data = model.createData()
    frame = model.getFrameId(ee_frame)
    rng = np.random.default_rng(0)
    best_q, best_s = q_mid, _sigma_min(model, data, q_mid, frame)
    half = np.where(limited, 0.5 * (upper - lower), math.inf)
    for _ in range(_POSTURE_CANDIDATES):
        dv = rng.uniform(-_POSTURE_SPREAD, _POSTURE_SPREAD, model.nv)
        q = np.array(pin.integrate(model, q_mid, dv), dtype=float)
        # Stay well inside the limits: at most 60 % of the half range from the middle.
        q[limited] = np.clip(
            q[limited],
            q_mid[limited] - _POSTURE_SPREAD * half[limited],
            q_mid[limited] + _POSTURE_SPREAD * half[limited],
        )
        if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
            q[:7] = q_mid[:7]
        s = _sigma_min(model, data, q, frame)
        if s > best_s:
            best_q, best_s = q, s
    return best_q, f"mid-range posture with end-effector sigma_min {best_s:.3g}"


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
    contact_frames: Sequence[str] = (),
    hand_frames: Sequence[str] | None = None,
    fit_capsules: bool = True,
    name: str | None = None,
) -> Robot:
    """Load a robot from a URDF file (see the module docstring for the defaults).

    Args:
        path: URDF file.
        package_dirs: Folders in which ``package://<pkg>/...`` mesh paths are
            resolved (a folder containing ``<pkg>``). Default: the three
            folders above the URDF, then example-robot-data's share folder.
        srdf: Optional SRDF: its ``disable_collisions`` entries filter the self
            pairs, its group states provide ``q0`` and its ``end_effector`` the
            default end effector.
        floating_base: Put a ``pinocchio.JointModelFreeFlyer()`` root joint.
        ee_frame: Default end-effector frame (default: see the module docstring).
        q0: Default configuration (nq of the model after locking). Default: see
            the module docstring.
        reference_configuration: SRDF group state preferred for ``q0``.
        locked_joints: Joints to lock (``pinocchio.buildReducedModel``) at their
            value in the default configuration.
        contact_frames: Frames of point feet (a quadruped's four feet): each
            becomes a foot with one contact point, so
            :meth:`hqp.robots.RobotState.support_polygon` is their hull.
        hand_frames: End-effector-like frames (default: ``(ee_frame,)``).
        fit_capsules: Replace collision meshes by fitted capsules and cylinders
            by capsules (see :func:`hqp.robots.fit_capsule`); ``False`` keeps
            the URDF's collision geometry (meshes are slow to query).
        name: Robot name (default: the URDF's robot name).

    Raises:
        RobotDataNotFoundError: Missing URDF/SRDF file.
        InvalidOptionError: Unknown locked joint.
        UnknownFrameError: ``ee_frame``, a contact or hand frame does not exist.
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
    choices: list[str] = []
    srdf_state: list[bool] = []  # [True] once q0 came from an SRDF group state

    def build(visuals: bool) -> tuple[pin.Model, list[pin.GeometryModel], np.ndarray]:
        model = (
            pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
            if floating_base
            else pin.buildModelFromUrdf(urdf)
        )
        opened = _open_empty_ranges(model)
        if opened and not visuals:
            choices.append(
                f"joints {opened} have the empty range [0, 0] (a URDF <limit> without "
                "lower and upper): no position limit"
            )
        geoms = [pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=dirs)]
        if fit_capsules:
            geoms[0] = capsules_from_meshes(geoms[0])
        if visuals:
            geoms.append(pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs=dirs))
        q_full, source = _srdf_configuration(model, srdf, reference_configuration)
        if q_full is None:
            q_full = np.array(pin.neutral(model), dtype=float)
            lower, upper, limited = _limits(model)
            q_full[limited] = 0.5 * (lower[limited] + upper[limited])
        elif not visuals:
            choices.append(f"q0 from the {source}")
            srdf_state.append(True)
        reduced, geoms, q = reduce_model(model, geoms, locked_joints, q_full)
        q, moved = _clear_of_limits(reduced, q)
        if moved and not visuals:
            choices.append(f"q0: {moved} moved {_LIMIT_CLEARANCE:g} inside the limit they were on")
        return reduced, geoms, q

    model, geoms, q_default = build(False)
    collision = geoms[0]
    robot_name = name or model.name or path.stem

    if ee_frame is None:
        link = _srdf_end_effector(srdf)
        if link is not None and model.existFrame(link):
            ee_frame = link
            choices.append(f"end effector {link!r} from the SRDF")
        else:
            ee_frame = _chain_tip(model)
            choices.append(f"end effector {ee_frame!r}: tip of the longest chain")
    elif not model.existFrame(ee_frame):
        frames = [f.name for f in model.frames]
        close = difflib.get_close_matches(str(ee_frame), frames, n=5, cutoff=0.5)
        hint = f"; close matches: {', '.join(close)}" if close else ""
        raise UnknownFrameError(f"{robot_name} has no frame {ee_frame!r}{hint}")

    if q0 is not None:
        q_start = as_vector(q0, f"{robot_name}: q0", error=InvalidConfigurationError, size=model.nq)
    elif srdf_state:
        q_start = q_default
    else:
        q_start, source = _mid_range_posture(model, ee_frame)
        choices.append(f"q0: {source}")
    for choice in choices:
        logger.info("from_urdf(%s): %s", path.name, choice)

    pairs = self_collision_pairs(model, collision, srdf=srdf, q_reference=q_start)
    contacts = tuple(contact_frames)
    description = f"from {path.name}"
    if choices:
        description += " (" + "; ".join(choices) + ")"
    return Robot(
        name=robot_name,
        model=model,
        collision_model=collision,
        visual_model=lambda: build(True)[1][1],
        q0=q_start,
        ee_frame=ee_frame,
        hand_frames=hand_frames,
        foot_frames=contacts,
        contact_points={f: (f,) for f in contacts},
        self_collision_pairs=pairs,
        description=description,
    )
