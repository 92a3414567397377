"""Exceptions raised by hqp.

Every error a caller can trigger with bad input is a :class:`ValueError`
subclass, so ``except ValueError`` catches them all; the subclasses let a
planning pipeline tell the cases apart.
"""

from __future__ import annotations


class HQPError(ValueError):
    """Base class of every input error raised by hqp."""


class InvalidLevelError(HQPError):
    """A level's arrays are malformed: wrong shape, NaN/inf, or ``lower > upper``."""


class InvalidHierarchyError(HQPError):
    """The hierarchy as a whole is malformed: empty, or levels of different widths."""


class UnknownBackendError(HQPError):
    """The requested backend is not one of :data:`hqp.BACKENDS`."""


class UnknownSolverError(HQPError):
    """The requested QP solver is unknown or not installed."""


class InvalidOptionError(HQPError):
    """An option has a bad value or does not apply to the chosen backend."""


class InvalidDynamicsError(HQPError):
    """Dynamics arrays are malformed.

    Wrong shape, NaN/inf entries, or a mass matrix that is not symmetric
    positive definite (see :mod:`hqp.dynamics`).
    """
