"""The lecture's planar arm, built in code: ``load("planar")``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hqp._checks import positive
from hqp.errors import InvalidOptionError

from ..geometry import PRIMITIVE_COLOR
from ..robot import Robot

__all__ = ["planar"]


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
        positive(length, f"planar: link_length[{i}]")
    radius = positive(link_radius, "planar: link_radius")
    mass = positive(link_mass, "planar: link_mass")
    limit = positive(joint_limit, "planar: joint_limit")
    vmax = positive(velocity_limit, "planar: velocity_limit")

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
