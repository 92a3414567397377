"""Every exception hqp raises, in one place.

``except hqp.HQPError`` catches all of them. Bad input (a malformed array, an
unknown name, an option out of range) raises a subclass of both
:class:`HQPError` and :class:`ValueError`, so ``except ValueError`` catches
those too; the subclasses let a planning pipeline tell the cases apart. Three
errors are not about input values: :class:`StaleStateError` (a programming
error, also a :class:`RuntimeError`), :class:`NonFiniteResultError` (a
computation that went wrong, also a :class:`RuntimeError`) and
:class:`RobotDataNotFoundError` (a missing file, also a
:class:`FileNotFoundError`).

A failed input check never changes the object it was given to: the old value
stays in force.
"""

from __future__ import annotations

__all__ = [
    "ConfigurationInCollisionError",
    "HQPError",
    "InvalidConfigurationError",
    "InvalidDynamicsError",
    "InvalidGeometryError",
    "InvalidHierarchyError",
    "InvalidInputError",
    "InvalidLevelError",
    "InvalidOptionError",
    "InvalidStackFileError",
    "InvalidTargetError",
    "NonFiniteResultError",
    "RobotDataNotFoundError",
    "StaleStateError",
    "UnknownBackendError",
    "UnknownFrameError",
    "UnknownRobotError",
    "UnknownSolverError",
]


class HQPError(Exception):
    """Base class of every exception raised by hqp."""


class InvalidInputError(HQPError, ValueError):
    """Base class of the bad-input errors (a :class:`ValueError` too)."""


# ---------------------------------------------------------------------- solver core
class InvalidLevelError(InvalidInputError):
    """A level's arrays are malformed: wrong shape, NaN/inf, or ``lower > upper``."""


class InvalidHierarchyError(InvalidInputError):
    """The hierarchy as a whole is malformed: empty, or levels of different widths.

    Also a malformed :class:`hqp.tasks.Stack` (empty level, repeated task name).
    """


class UnknownBackendError(InvalidInputError):
    """The requested backend is not one of :data:`hqp.BACKENDS`."""


class UnknownSolverError(InvalidInputError):
    """The requested QP solver is unknown or not installed."""


class InvalidOptionError(InvalidInputError):
    """An option has a bad value or does not apply to the chosen backend."""


class InvalidDynamicsError(InvalidInputError):
    """Dynamics arrays are malformed.

    Wrong shape, NaN/inf entries, or a mass matrix that is not symmetric
    positive definite (see :mod:`hqp.formulas.dynamics`).
    """


# ---------------------------------------------------------------------- robots
class UnknownRobotError(InvalidInputError):
    """The robot name given to :func:`hqp.robots.load` is not registered."""


class UnknownFrameError(InvalidInputError):
    """A frame, joint or geometry name does not exist in the robot model."""


class InvalidConfigurationError(InvalidInputError):
    """A configuration or velocity vector has the wrong size or non-finite entries.

    Also: a unit-norm block (free-flyer quaternion, a continuous joint's
    ``(cos, sin)``) that is not normalised, and a path's start or goal outside
    the bounds of the planning grid.
    """


class ConfigurationInCollisionError(InvalidConfigurationError):
    """A configuration that must be collision-free (a path's start or goal) is in collision.

    Raised by :func:`hqp.planning.plan_path`; the message names the body, the
    obstacle (or the other body) and the contact point.
    """


class InvalidGeometryError(InvalidInputError):
    """An obstacle size or pose is malformed (non-positive size, NaN, wrong shape)."""


class RobotDataNotFoundError(HQPError, FileNotFoundError):
    """The ``example-robot-data`` files, or a URDF/SRDF/mesh file, cannot be found."""


class NonFiniteResultError(HQPError, RuntimeError):
    """A computation meant to be finite was not (a backend's velocity).

    A :class:`~hqp.control.Controller` brakes instead by default
    (``ControlOptions.on_fault``); with ``on_fault="raise"`` it raises this.
    """


class StaleStateError(HQPError, RuntimeError):
    """A :class:`~hqp.robots.RobotState` was read after its robot computed a newer state.

    Each robot owns one Pinocchio workspace; :meth:`hqp.robots.Robot.state`
    overwrites it. Use :meth:`hqp.robots.Robot.clone` to hold two live states.
    Also raised by :func:`hqp.planning.plan_path` for a
    :class:`~hqp.planning.FreeSpace` whose obstacles moved after it was sampled.
    """


# ---------------------------------------------------------------------- tasks
class InvalidTargetError(InvalidInputError):
    """A task target is malformed (NaN, wrong shape, not a rotation); the old one is kept."""


class InvalidStackFileError(InvalidInputError):
    """A stack file is malformed: the message names the file, the key path and what was expected."""
