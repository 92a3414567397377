"""Exceptions raised by :mod:`hqp.robots`.

Input errors are :class:`hqp.errors.HQPError` subclasses (hence
:class:`ValueError`), like the rest of hqp. Reading a state after its robot
has computed a newer one is a programming error, not bad input, and raises
:class:`StaleStateError` (a :class:`RuntimeError`).
"""

from __future__ import annotations

from hqp.errors import HQPError


class UnknownRobotError(HQPError):
    """The robot name given to :func:`hqp.robots.load` is not registered."""


class UnknownFrameError(HQPError):
    """A frame, joint or geometry name does not exist in the robot model."""


class InvalidConfigurationError(HQPError):
    """A configuration or velocity vector has the wrong size or non-finite entries."""


class InvalidGeometryError(HQPError):
    """An obstacle size or pose is malformed (non-positive size, NaN, wrong shape)."""


class RobotDataNotFoundError(FileNotFoundError):
    """The ``example-robot-data`` files, or a URDF/SRDF/mesh file, cannot be found."""


class StaleStateError(RuntimeError):
    """A :class:`~hqp.robots.RobotState` was read after its robot computed a newer state.

    Each robot owns one Pinocchio workspace; :meth:`hqp.robots.Robot.state`
    overwrites it. Use :meth:`hqp.robots.Robot.clone` to hold two live states.
    """
