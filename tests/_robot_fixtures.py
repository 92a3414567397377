"""Robots and finite-difference helpers shared by the task tests."""

from __future__ import annotations

import numpy as np

from hqp import robots


def numeric_jacobian(robot, error, q, *, h=1e-6):
    """Central differences of ``error(robot.state(q ⊕ δ))`` along each tangent direction."""
    cols = []
    for k in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[k] = h
        e_plus = np.array(error(robot.state(robot.integrate(q, dv))), dtype=float)
        e_minus = np.array(error(robot.state(robot.integrate(q, -dv))), dtype=float)
        cols.append((e_plus - e_minus) / (2 * h))
    return np.stack(cols, axis=-1)


def interior_configuration(robot, rng, *, margin=0.2):
    """A random configuration at least ``margin`` (rad) inside every finite limit."""
    q = robot.random_configuration(rng)
    lo, hi = robot.position_lower, robot.position_upper
    finite = np.isfinite(lo) & np.isfinite(hi) & robot.limited
    q[finite] = np.clip(q[finite], lo[finite] + margin, hi[finite] - margin)
    return q


_CACHE: dict[str, robots.Robot] = {}


def robot(name: str, **options) -> robots.Robot:
    """Load once per test session (the humanoid takes about a second)."""
    key = name + repr(sorted(options.items()))
    if key not in _CACHE:
        _CACHE[key] = robots.load(name, **options)
    return _CACHE[key]
