"""More arms and legged robots from ``example-robot-data``, through :func:`~hqp.robots.from_urdf`.

Each is a URDF with its SRDF (collision filters, reference postures); the
table below names the file, the end effector and, for legged robots, the feet.
Collision geometry: capsules fitted to the link meshes.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..data import robot_file
from ..robot import Robot
from ..urdf import from_urdf

__all__ = ["EXAMPLE_ROBOTS", "example_robot"]


@dataclass(frozen=True)
class _Spec:
    urdf: str
    srdf: str
    ee_frame: str | None  # None: from_urdf's default (the SRDF's end effector)
    reference: str = "default"
    floating_base: bool = False
    feet: tuple[str, ...] = ()
    description: str = ""


#: name -> how to load it.
EXAMPLE_ROBOTS: dict[str, _Spec] = {
    "ur5": _Spec(
        "ur_description/urdf/ur5_robot.urdf",
        "ur_description/srdf/ur5.srdf",
        "tool0",
        description="Universal Robots UR5, 6 DoF",
    ),
    "kinova": _Spec(
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",
        None,
        reference="arm_up",
        description="Kinova Jaco 2 (j2s6s200), 6 DoF, three continuous joints",
    ),
    "xarm7": _Spec(
        "xarm_description/urdf/xarm7.urdf",
        "xarm_description/srdf/xarm7.srdf",
        "link_eef",
        reference="hold-up",
        description="UFactory xArm7, 7 DoF",
    ),
    "solo12": _Spec(
        "solo_description/robots/solo12.urdf",
        "solo_description/srdf/solo.srdf",
        "FL_FOOT",
        reference="standing",
        floating_base=True,
        feet=("FL_FOOT", "FR_FOOT", "HR_FOOT", "HL_FOOT"),
        description="ODRI Solo12 quadruped, free-flyer base, point feet",
    ),
    "go1": _Spec(
        "go1_description/urdf/go1.urdf",
        "go1_description/srdf/go1.srdf",
        "FL_foot",
        reference="standing",
        floating_base=True,
        feet=("FL_foot", "FR_foot", "RR_foot", "RL_foot"),
        description="Unitree Go1 quadruped, free-flyer base, point feet",
    ),
}


def example_robot(name: str) -> Robot:
    """Load one of :data:`EXAMPLE_ROBOTS` by name (see :func:`hqp.robots.load`)."""
    spec = EXAMPLE_ROBOTS[name]
    robot = from_urdf(
        robot_file(spec.urdf),
        srdf=robot_file(spec.srdf),
        floating_base=spec.floating_base,
        ee_frame=spec.ee_frame,
        reference_configuration=spec.reference,
        contact_frames=spec.feet,
        hand_frames=spec.feet or None,
        name=name,
    )
    robot.description = f"{spec.description} (example-robot-data; {robot.description})"
    return robot
