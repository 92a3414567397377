"""How a stack file's targets and obstacles move: fixed, through waypoints, or periodically.

A motion gives a position (m, world frame) and its velocity (m/s, world
frame) at time ``t`` (s, from the start of the run). It moves a position
only: a frame target keeps its rotation, an obstacle its orientation.

- :class:`Fixed`: stays where it starts.
- :class:`Waypoints`: straight lines through ``positions`` reached at
  ``times``; at ``positions[0]`` until ``times[0]``, at the last point after
  the last time, or, with ``loop``, again from the start every
  ``times[-1] − times[0]`` seconds (repeat the first point last for a closed
  path). The velocity is the slope of the segment.
- :class:`Periodic`: ``center + amplitude ⊙ sin(2π·frequency·t + phase)``
  per axis, velocity ``amplitude ⊙ 2π·frequency·cos(…)``; amplitudes of two
  axes with phases a quarter turn apart draw an ellipse.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._reader import Node

__all__ = ["MOTION_TYPES", "Fixed", "Motion", "Periodic", "Waypoints", "read_motion"]


def _floats(a: NDArray[np.float64]) -> list[Any]:
    return np.asarray(a, dtype=float).tolist()


class Motion(ABC):
    """A position over time; :meth:`sample` gives it and its velocity."""

    #: The ``type`` key of the motion in a stack file.
    type: str

    @abstractmethod
    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(position (3,) in m, velocity (3,) in m/s)``, world frame, at time ``t`` (s)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The motion as written in a stack file."""

    @property
    def moving(self) -> bool:
        """Whether the position ever changes."""
        return True


@dataclass(frozen=True, eq=False)
class Fixed(Motion):
    """A position that stays at ``position`` (m, world frame)."""

    position: NDArray[np.float64]
    type = "fixed"

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(position, 0)``."""
        return np.array(self.position, dtype=float), np.zeros(3)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "fixed"}``."""
        return {"type": "fixed"}

    @property
    def moving(self) -> bool:
        """``False``."""
        return False


@dataclass(frozen=True, eq=False)
class Waypoints(Motion):
    """Straight segments through ``positions`` (k, 3) at ``times`` (k,), s, strictly increasing."""

    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    loop: bool = False
    type = "waypoints"

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position and the segment's velocity at ``t`` (see the module docstring)."""
        times, points = self.times, self.positions
        if times.size == 1 or t <= times[0]:
            return np.array(points[0]), np.zeros(3)
        if self.loop:
            t = times[0] + (t - times[0]) % (times[-1] - times[0])
        elif t >= times[-1]:
            return np.array(points[-1]), np.zeros(3)
        i = int(np.searchsorted(times, t, side="right")) - 1
        i = min(max(i, 0), times.size - 2)
        span = times[i + 1] - times[i]
        s = (t - times[i]) / span
        velocity = (points[i + 1] - points[i]) / span
        return points[i] + s * (points[i + 1] - points[i]), velocity

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "waypoints", "times": ..., "positions": ..., "loop": ...}``."""
        return {
            "type": "waypoints",
            "times": _floats(self.times),
            "positions": _floats(self.positions),
            "loop": self.loop,
        }


@dataclass(frozen=True, eq=False)
class Periodic(Motion):
    """``center + amplitude ⊙ sin(2π f t + phase)`` (m), per axis, world frame.

    Attributes:
        center: (3,) m.
        amplitude: (3,) m.
        frequency: f, Hz (> 0).
        phase: (3,) rad.
    """

    center: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    frequency: float
    phase: NDArray[np.float64]
    type = "periodic"

    def sample(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position and velocity at ``t``."""
        omega = 2.0 * math.pi * self.frequency
        angle = omega * t + self.phase
        return (
            self.center + self.amplitude * np.sin(angle),
            self.amplitude * omega * np.cos(angle),
        )

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "periodic", "center", "amplitude", "frequency", "phase"}``."""
        return {
            "type": "periodic",
            "center": _floats(self.center),
            "amplitude": _floats(self.amplitude),
            "frequency": float(self.frequency),
            "phase": _floats(self.phase),
        }


#: Motion ``type`` -> class.
MOTION_TYPES: dict[str, type[Motion]] = {
    "fixed": Fixed,
    "waypoints": Waypoints,
    "periodic": Periodic,
}


def read_motion(node: Node, initial: NDArray[np.float64]) -> Motion:
    """The motion a stack file describes at ``node``, starting from ``initial`` (3,), m.

    ``fixed`` (or no ``motion`` key) is :class:`Fixed`; a mapping with
    ``type: waypoints`` takes ``times`` and either ``positions`` (m, world) or
    ``offsets`` (m, added to ``initial``), and ``loop``; ``type: periodic``
    takes ``amplitude`` (3 numbers, m), ``frequency`` (Hz), ``phase`` (rad, a
    number or 3) and ``center`` (default ``initial``).

    Raises:
        StackFileError: Naming the key and what was expected.
    """
    initial = np.asarray(initial, dtype=float)
    if node.value is None or node.value == "fixed":
        return Fixed(initial)
    if isinstance(node.value, str):
        raise node.error("fixed, or a mapping with type waypoints or periodic", node.value)
    head = node.mapping(what="a motion")
    if "type" not in head:
        raise node.child("type", None).fail(f"missing: expected one of {', '.join(MOTION_TYPES)}")
    kind = head["type"].string(choices=MOTION_TYPES)
    if kind == "fixed":
        node.mapping(required=("type",), what="a fixed motion")
        return Fixed(initial)
    if kind == "waypoints":
        m = node.mapping(
            required=("type", "times"),
            optional=("positions", "offsets", "loop"),
            what="a waypoint motion",
        )
        times = m["times"].vector(what="times (s)")
        if np.any(times < 0) or np.any(np.diff(times) <= 0):
            raise m["times"].error("times ≥ 0 (s), strictly increasing", m["times"].value)
        if ("positions" in m) == ("offsets" in m):
            raise node.fail(
                "expected one of the keys positions (m, world) or offsets (m), not both"
            )
        key = "positions" if "positions" in m else "offsets"
        points = m[key].matrix(times.size, 3, what="numbers (m), one row per time")
        if key == "offsets":
            points = points + initial
        loop = m["loop"].boolean() if "loop" in m else False
        if loop and times.size < 2:
            raise m["loop"].error("false for a single waypoint (nothing to repeat)", True)
        return Waypoints(times, points, loop)
    m = node.mapping(
        required=("type", "amplitude", "frequency"),
        optional=("phase", "center"),
        what="a periodic motion",
    )
    amplitude = m["amplitude"].vector(3, what="numbers (m)")
    frequency = m["frequency"].positive(what="a frequency > 0 (Hz)")
    phase = np.zeros(3)
    if "phase" in m:
        value = m["phase"].value
        phase = (
            np.full(3, m["phase"].number(what="a phase (rad) or 3 of them"))
            if not isinstance(value, list)
            else m["phase"].vector(3, what="phases (rad)")
        )
    center = m["center"].vector(3, what="numbers (m)") if "center" in m else initial
    return Periodic(center, amplitude, frequency, phase)
