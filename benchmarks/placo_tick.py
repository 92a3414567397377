"""PlaCo's Panda frame + posture tick, run by ``bench_control_tick.py`` in PlaCo's own venv.

PlaCo pins its own Pinocchio, so this script imports neither hqp nor the dev
environment's packages: it reads one JSON object from its first argument
(``urdf``, ``frame``, ``q0`` as ``{joint: value}``, ``locked`` joints, ``ticks``,
``warmup``, ``dt``, ``radius``, ``period``) and prints one JSON object on stdout:
``times`` (s per tick), ``position_errors`` (m, every 20th tick, untimed),
``placo`` (its version) and ``pinocchio`` (the one PlaCo brought).

PlaCo's tasks have no gain: each solve asks for the whole remaining error at once
(Pink's and hqp's ticks correct 5 % of it per 10 ms tick), so PlaCo tracks closer;
the work per tick (one QP of the same size) is comparable.

A tick is ``solver.solve(True)`` (the QP built from the tasks and the joint and
velocity limits, solved, and ``q`` integrated) plus ``robot.update_kinematics()``,
the target moving on the same circle as the hqp and Pink ticks. Run by hand:
``PLACO_VENV/bin/python benchmarks/placo_tick.py '{"urdf": ..., ...}'``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from importlib.metadata import version


def _kinematic_urdf(path: str) -> str:
    """A copy of the URDF at ``path`` without visuals and collisions, in a temp file.

    The kinematic tree and the limits are all the tick uses; the meshes' ``package://``
    paths need not resolve in PlaCo's environment.
    """
    import tempfile
    import xml.etree.ElementTree as ET

    tree = ET.parse(path)
    for link in tree.getroot().iter("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
    out = tempfile.NamedTemporaryFile("wb", suffix=".urdf", delete=False)
    with out:
        tree.write(out)
    return out.name


def main() -> None:
    import numpy as np
    import placo

    cfg = json.loads(sys.argv[1])
    urdf = _kinematic_urdf(cfg["urdf"])
    try:
        robot = placo.RobotWrapper(urdf, placo.Flags.ignore_collisions)
    finally:
        os.unlink(urdf)
    for name, value in cfg["q0"].items():
        robot.set_joint(name, value)
    robot.update_kinematics()

    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(True)
    for name in cfg["locked"]:
        solver.mask_dof(name)
    solver.dt = cfg["dt"]
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)

    home = robot.get_T_world_frame(cfg["frame"]).copy()
    ee = solver.add_frame_task(cfg["frame"], home)
    ee.configure("ee", "soft", 1.0, 1.0)
    posture = solver.add_joints_task()
    posture.set_joints(cfg["q0"])
    posture.configure("posture", "soft", 1e-3)

    ticks, warmup = cfg["ticks"], cfg["warmup"]
    radius, period = cfg["radius"], cfg["period"]
    times, errors = [], []
    for k in range(-warmup, ticks):
        a = 2 * np.pi * k / period
        target = home.copy()
        target[:3, 3] = home[:3, 3] + radius * np.array([0.0, np.cos(a) - 1.0, np.sin(a)])
        ee.T_world_frame = target
        t0 = time.perf_counter()
        solver.solve(True)
        robot.update_kinematics()
        if k >= 0:
            times.append(time.perf_counter() - t0)
            if (k + 1) % 20 == 0:
                p = robot.get_T_world_frame(cfg["frame"])[:3, 3]
                errors.append(float(np.linalg.norm(p - target[:3, 3])))
    json.dump(
        {
            "times": times,
            "placo": version("placo"),
            "pinocchio": version("pin"),
            "position_errors": errors,
        },
        sys.stdout,
    )


if __name__ == "__main__":
    main()
