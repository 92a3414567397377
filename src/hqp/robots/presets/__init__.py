"""The built-in robots, by name: :func:`load` and :func:`available_robots`.

* ``"planar"``: N-link planar arm built in code, revolute joints about z,
  moving in the world x-y plane; one capsule per link; end frame ``"ee"``.
* ``"panda"``: Franka Emika Panda (``example-robot-data``), fingers locked,
  7 DoF, capsules from ``panda_collision.urdf``, end frame ``"panda_hand_tcp"``.
* ``"dual_panda"``: two Pandas facing each other on one base, 14 DoF, names
  prefixed ``left_`` / ``right_``.
* ``"humanoid"`` (alias ``"g1"``): Unitree G1 (29 DoF) on a free-flyer base,
  capsules fitted to the link meshes, standing ``q0`` with flat soles at z = 0.
* ``"ur5"``, ``"kinova"``, ``"xarm7"``, ``"solo12"``, ``"go1"``: from
  ``example-robot-data`` through :func:`hqp.robots.from_urdf` (see
  :mod:`hqp.robots.presets.example_robots`).
"""

from __future__ import annotations

import difflib
import functools
import inspect
from collections.abc import Callable
from typing import Any

from hqp.errors import InvalidOptionError, UnknownRobotError

from ..robot import Robot
from .example_robots import EXAMPLE_ROBOTS, example_robot
from .g1 import G1_STANDING, humanoid
from .panda import PANDA_EE, dual_panda, panda
from .planar import planar

__all__ = [
    "G1_STANDING",
    "PANDA_EE",
    "ROBOTS",
    "available_robots",
    "dual_panda",
    "humanoid",
    "load",
    "panda",
    "planar",
]


ROBOTS: dict[str, Callable[..., Robot]] = {
    "planar": planar,
    "panda": panda,
    "dual_panda": dual_panda,
    "humanoid": humanoid,
    "g1": humanoid,
    **{name: functools.partial(example_robot, name) for name in EXAMPLE_ROBOTS},
}


def available_robots() -> tuple[str, ...]:
    """Names accepted by :func:`load` (``"g1"`` is an alias of ``"humanoid"``)."""
    return tuple(ROBOTS)


def load(name: str, **options: Any) -> Robot:
    """Load a built-in robot by name.

    Args:
        name: One of :func:`available_robots`: ``"planar"``, ``"panda"``,
            ``"dual_panda"``, ``"humanoid"`` (alias ``"g1"``), and from
            example-robot-data ``"ur5"``, ``"kinova"``, ``"xarm7"``,
            ``"solo12"``, ``"go1"``.
        **options: Keyword options of the robot's builder, e.g.
            ``load("planar", n=3)`` or ``load("dual_panda", spacing=0.8)``.

    Raises:
        UnknownRobotError: Unknown name; the message lists the available ones.
        InvalidOptionError: An option the robot does not take, or a bad value.
    """
    builder = ROBOTS.get(name) if isinstance(name, str) else None
    if builder is None:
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
