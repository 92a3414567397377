"""Exceptions raised by :mod:`hqp.robots`.

Input errors are :class:`hqp.errors.HQPError` subclasses (hence
:class:`ValueError`), like the rest of hqp. Reading a state after its robot
has computed a newer one (or planning in a free space whose obstacles moved)
is a programming error, not bad input, and raises :class:`StaleStateError`
(a :class:`RuntimeError`).
"""

from __future__ import annotations

from hqp.errors import HQPError


class UnknownRobotError(HQPError):
    """The robot name given to :func:`hqp.robots.load` is not registered."""


class UnknownFrameError(HQPError):
    """A frame, joint or geometry name does not exist in the robot model."""


class InvalidConfigurationError(HQPError):
    """A configuration or velocity vector has the wrong size or non-finite entries.

    Also: a path's start or goal outside the bounds of the planning grid.
    """


class ConfigurationInCollisionError(InvalidConfigurationError):
    """A configuration that must be collision-free (a path's start or goal) is in collision.

    Raised by :func:`hqp.robots.plan_path`; the message names the body, the
    obstacle (or the other body) and the contact point.
    """


class InvalidGeometryError(HQPError):
    """An obstacle size or pose is malformed (non-positive size, NaN, wrong shape)."""


class RobotDataNotFoundError(FileNotFoundError):
    """The ``example-robot-data`` files, or a URDF/SRDF/mesh file, cannot be found."""


class StaleStateError(RuntimeError):
    """A :class:`~hqp.robots.RobotState` was read after its robot computed a newer state.

    Each robot owns one Pinocchio workspace; :meth:`hqp.robots.Robot.state`
    overwrites it. Use :meth:`hqp.robots.Robot.clone` to hold two live states.
    Also raised by :func:`hqp.robots.plan_path` for a
    :class:`~hqp.robots.FreeSpace` whose obstacles moved after it was sampled.
    """
