"""The lecture's off-line strategy on its 2-link planar arm: ES, a path, and two potential fields.

CS = [-π, π] × [-π, π] (no joint limits: a torus); a ball of radius 0.1 m at
(0.3, 0, 0) m blocks the first link around ``q1 = 0`` whatever ``q2`` is, so
a band of C-obstacle crosses the torus and the way from A = (−1.2, 0.5) to
B = (1.2, −0.5) runs the other way round, through ``q1 = ±π``.

Three methods (the ``method`` parameter):

- ``"online"``: no plan; a controller pulls the posture towards B under an
  obstacle limit and stalls in front of the band (a local minimum of the
  on-line strategy);
- ``"wavefront"``: :func:`hqp.planning.plan_path`'s navigation function (no
  local minima), its path tracked by the same controller at 1 rad/s;
- ``"potential_field"``: the classic potential field of the lecture's
  figure, attractive plus repulsive (Khatib), descended from A; it stops in
  the local minimum in front of the band, where the two pulls cancel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from hqp import planning, robots, tasks
from hqp.planning import FreeSpace

from .core import Parameter, Scenario, Setup, Trace, cached_robot
from .loop import drive, trace
from .registry import register

__all__ = ["A", "B", "PotentialField", "classic_potential", "descend", "wrapped"]

A = np.array([-1.2, 0.5])
B = np.array([1.2, -0.5])


def wrapped(x: Any) -> np.ndarray:
    """Angles in [-π, π) (rad)."""
    return (np.asarray(x, dtype=float) + math.pi) % (2 * math.pi) - math.pi


class PotentialField:
    """The classic potential ``U = U_att + U_rep`` on a :class:`~hqp.planning.FreeSpace` grid.

    ``U_att(q) = ½ k_att ||q ⊖ q_goal||²`` (rad², the difference taken the
    short way round the torus) and ``U_rep(q) = ½ η (1/ρ − 1/ρ₀)²`` where
    ``ρ = d(q) − clearance`` (m) is the robot's distance to the nearest
    obstacle less the space's clearance, 0 beyond ``ρ₀``; cells that are not
    free get the largest value. Between cell centres ``U`` and ``∇U`` are
    interpolated linearly (:class:`scipy.interpolate.RegularGridInterpolator`,
    periodic axes wrapped).

    Args:
        space: The sampled ES (2 periodic axes).
        goal: ``q_goal`` (2,), rad.
        k_att: Attractive gain (1/rad²; U is dimensionless).
        eta: Repulsive gain η (m²).
        rho0: Distance of influence ρ₀ (m).
    """

    def __init__(
        self, space: FreeSpace, goal: np.ndarray, *, k_att: float, eta: float, rho0: float
    ) -> None:
        self.space = space
        self.goal = np.asarray(goal, dtype=float)
        X = np.meshgrid(*space.axes, indexing="ij")
        diff = np.stack([wrapped(x - g) for x, g in zip(X, self.goal, strict=True)])
        self.attractive = 0.5 * k_att * np.sum(diff**2, axis=0)
        rho = np.maximum(np.asarray(space.distance) - space.clearance, 1e-9)
        rep = 0.5 * eta * np.clip(1.0 / rho - 1.0 / rho0, 0.0, None) ** 2
        free = np.asarray(space.free)
        cap = float(rep[free].max()) if free.any() else 1.0
        self.repulsive = np.where(free, rep, cap)
        self.U = self.attractive + self.repulsive
        h = space.cell_size
        self.gradient = np.stack(
            [
                (np.roll(self.U, -1, axis=k) - np.roll(self.U, 1, axis=k)) / (2 * h[k])
                for k in range(2)
            ]
        )
        axes = [
            np.concatenate([[ax[0] - h[k]], ax, [ax[-1] + h[k]]]) for k, ax in enumerate(space.axes)
        ]
        self._U = RegularGridInterpolator(axes, np.pad(self.U, 1, mode="wrap"))
        self._grad = [
            RegularGridInterpolator(axes, np.pad(g, 1, mode="wrap")) for g in self.gradient
        ]

    def value(self, x: np.ndarray) -> float:
        """``U(x)`` at planned coordinates ``x`` (2,)."""
        return float(self._U(wrapped(x)[None])[0])

    def grad(self, x: np.ndarray) -> np.ndarray:
        """``∇U(x)`` (2,), 1/rad."""
        p = wrapped(x)[None]
        return np.array([g(p)[0] for g in self._grad])


def descend(
    field: PotentialField, start: np.ndarray, *, step: float, max_iterations: int = 2000
) -> tuple[np.ndarray, str]:
    """Steepest descent of ``field`` from ``start`` in steps of ``step`` (rad), halved when U rises.

    Returns:
        ``(iterates (k, 2), reason)`` with reason ``"goal"`` (within one step
        of the goal), ``"local_minimum"`` (the step shrank below 1e-4 rad: U
        rises in the descent direction) or ``"iteration_limit"``.
    """
    x = np.array(start, dtype=float)
    path = [x.copy()]
    u = field.value(x)
    for _ in range(max_iterations):
        if np.linalg.norm(wrapped(x - field.goal)) < step:
            path.append(x + wrapped(field.goal - x))
            return np.array(path), "goal"
        g = field.grad(x)
        norm = float(np.linalg.norm(g))
        if norm < 1e-12:
            return np.array(path), "local_minimum"
        candidate = x - step * g / norm
        u_new = field.value(candidate)
        if u_new >= u:
            step *= 0.5
            if step < 1e-4:
                return np.array(path), "local_minimum"
            continue
        x, u = candidate, u_new
        path.append(x.copy())
    return np.array(path), "iteration_limit"


def classic_potential(setup: Setup, space: FreeSpace) -> PotentialField:
    """The scenario's :class:`PotentialField` towards B."""
    return PotentialField(space, B, k_att=setup["k_att"], eta=setup["eta"], rho0=setup["rho0"])


def _cspace(setup: Setup) -> Trace:
    arm = cached_robot("planar", n=2)
    centre = np.array([0.3, 0.0, 0.0]) + setup.jitter(setup["jitter"], 3) * [1.0, 1.0, 0.0]
    ball = robots.Sphere(0.1, position=centre, name="ball")
    space = planning.free_space(
        arm, [ball], resolution=setup["resolution"], clearance=setup["clearance"]
    )
    path = planning.plan_path(space, A, B)
    field = classic_potential(setup, space)
    info: dict[str, Any] = {
        "A": A,
        "B": B,
        "ball": (centre, 0.1),
        "axes": space.axes,
        "free": np.array(space.free),
        "wavefront": np.array(path.potential),
        "path": np.array(path.joint_waypoints) if path.found else np.zeros((0, 2)),
        "path_found": path.found,
        "path_length": path.length,
        "field": field.U,
        "free_fraction": space.free_fraction,
    }
    method = setup["method"]
    if method == "potential_field":
        iterates, reason = descend(field, A, step=setup["step"])
        info.update(reason=reason, gradient_end=field.grad(iterates[-1]))
        qs = [space.configuration(x) for x in iterates]
        d = [arm.state(q).distances([ball])[0].distance for q in qs]
        goal = [float(np.linalg.norm(wrapped(q - B))) for q in qs]
        steps = np.diff(np.vstack([iterates[:1], iterates]), axis=0)
        out = trace(
            arm,
            dt=1.0,  # one descent iteration per "tick"
            q=qs,
            v=list(steps),
            errors={"goal": goal},
            kinds={"goal": "task"},
            min_distance=d,
            series={"distance": d, "potential": [field.value(x) for x in iterates]},
            info=info,
        )
        out.limited[:] = False  # the lecture's CS: no joint limits, q1 and q2 wrap at ±π
        return out
    posture = tasks.PostureTask(arm, A, gain=2.0, name="posture")
    avoid = tasks.ObstacleLimit([ball], d_safe=0.05, d_influence=0.25, gain=0.5)
    stack = tasks.Stack([avoid, posture])
    if method == "wavefront" and not path.found:
        info["reason"] = path.reason
    target = (lambda t: path.point_at(t)) if method == "wavefront" and path.found else (lambda t: B)

    def before(k: int, t: float) -> None:
        posture.set_target(target(t))

    def after(k: int, step: Any, q: np.ndarray) -> Mapping[str, Any]:
        return {
            "distance": arm.state(q).distances([ball])[0].distance,
            "goal": float(np.linalg.norm(wrapped(q - B))),
        }

    out = drive(arm, stack, A, setup, ticks=setup["steps"], before=before, after=after, info=info)
    out.limited[:] = False  # the lecture's CS: no joint limits, q1 and q2 wrap at ±π
    return out


def _cspace_metrics(trace: Trace) -> dict[str, float]:
    goal = trace.series["goal"] if "goal" in trace.series else trace.errors["goal"]
    return {
        "goal_error_final": float(goal[-1]),
        "reached": float(goal[-1] < 1e-3),
        "path_length": float(trace.info["path_length"]),
        "free_fraction": float(trace.info["free_fraction"]),
    }


register(
    Scenario(
        name="cspace_planning",
        title="2-link planar arm: ES on a grid, the wavefront path, a classic potential field's "
        "local minimum, and the on-line controller's stall",
        lecture="Path planning: find ES, a path in ES; potential fields (and their local minima)",
        robot="planar",
        parameters=(
            Parameter(
                "method",
                "wavefront",
                "'online' (controller pulled to B, no plan), 'wavefront' (the planned path, "
                "tracked) or 'potential_field' (classic attractive + repulsive descent)",
                choices=("online", "wavefront", "potential_field"),
                grid=("online", "wavefront", "potential_field"),
            ),
            Parameter("resolution", 64, "grid cells per joint"),
            Parameter("clearance", 0.06, "distance a free cell keeps from the ball (m)"),
            Parameter("steps", 800, "controller ticks of 10 ms (online, wavefront)"),
            Parameter("k_att", 1.0, "attractive gain of the classic field (1/rad²)"),
            Parameter("eta", 0.002, "repulsive gain η of the classic field (m²)"),
            Parameter("rho0", 0.25, "distance of influence ρ₀ of the classic field (m)"),
            Parameter("step", 0.02, "descent step of the classic field (rad)"),
            Parameter("jitter", 0.02, "standard deviation of a seed's shift of the ball (m)"),
        ),
        perturbation="shifts the ball in the x-y plane, normal, sd = jitter (0.02 m)",
        execute=_cspace,
        uses_backend=lambda p: p["method"] != "potential_field",
        extra_metrics=_cspace_metrics,
    )
)
