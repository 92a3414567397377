"""The ghost: a second robot from the same targets and obstacles, run another way.

The ghost has its own robot clone and configuration and its own driver. It
shares the scene's tasks and obstacles (so a drag moves both targets), and
differs from the main robot by one thing the user picks (*Ghost runs*):

* ``"backend: <b>"``: another backend (no lecture formula);
* ``"formula: <label>"``: one of the lecture's obstacle formulas;
* ``"order: <preset>"``: another priority order (its own stack of the same tasks);
* ``"solver: <s>"``: backend ``"hqp"`` with another QP solver;
* ``"scheme: <s>"`` (torque scene): the other torque scheme.

Every other option follows the main controller's (:func:`ghost_options`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

import hqp
from hqp.control import ControlOptions, StepResult
from hqp.errors import InvalidOptionError
from hqp.robots import Robot
from hqp.tasks import Stack

from .drivers import TorqueDriver, VelocityDriver
from .panel import FORMULATIONS
from .verdicts import Judge, Verdict
from .view import RobotVisualizer

__all__ = ["Ghost", "ghost_choices", "ghost_options", "parse_ghost"]


@dataclass
class Ghost:
    """The second robot (see the module docstring).

    Attributes:
        mode: What it runs, e.g. ``"backend: successive"``.
        robot: Its own robot clone.
        stack: Its stack (the main one, or a copy in another order).
        driver: Its driver.
        override: Options that differ from the main controller's.
        q: Its configuration.
        judge: Its verdicts' memory.
        visual: Its translucent robot in the scene.
        probe: A robot clone for its readouts.
        q_before: The configuration its last step started from.
        last: Its last step.
        verdicts: Its last verdicts.
    """

    mode: str
    robot: Robot
    stack: Stack
    driver: VelocityDriver | TorqueDriver
    override: dict[str, Any]
    q: np.ndarray
    judge: Judge
    visual: RobotVisualizer
    probe: Robot
    q_before: np.ndarray | None = None
    last: StepResult | None = None
    verdicts: tuple[Verdict, ...] = ()

    def step(self, dt: float, main_options: Any) -> StepResult:
        """One tick, with the main controller's options but for its override."""
        if isinstance(self.driver, VelocityDriver):
            want = ghost_options(main_options, self.override)
            if want != self.driver.options:
                self.driver.configure(**want.__dict__)
        self.q_before = self.q
        result = self.driver.step(self.q, dt)
        self.q = result.q
        self.last = result
        return result


def ghost_choices(scene: Any) -> list[str]:
    """What the ghost may run in ``scene``, as *Ghost runs* labels."""
    if scene.torque is not None:
        return [f"scheme: {s}" for s in ("virtual_force", "impedance")]
    out = [f"backend: {b}" for b in hqp.BACKENDS]
    if scene.has_collision_limit:
        out += [f"formula: {k}" for k, v in FORMULATIONS.items() if v is not None]
    out += [f"order: {p}" for p in scene.presets]
    out += [f"solver: {s}" for s in hqp.installed_solvers()]
    return out


def parse_ghost(scene: Any, mode: str) -> tuple[str, str, dict[str, Any]]:
    """``(kind, value, override)`` of a *Ghost runs* label.

    Raises:
        InvalidOptionError: Not one of :func:`ghost_choices`.
    """
    choices = ghost_choices(scene)
    if mode not in choices:
        raise InvalidOptionError(f"unknown ghost {mode!r}; choose one of {choices}")
    kind, value = (s.strip() for s in mode.split(":", 1))
    override: dict[str, Any] = {}
    if kind == "backend":
        override = {"backend": value, "obstacle_formula": None}
    elif kind == "formula":
        override = {"obstacle_formula": FORMULATIONS[value]}
    elif kind == "solver":
        override = {"backend": "hqp", "solver": value, "obstacle_formula": None}
    elif kind == "scheme":
        override = {"scheme": value}
    return kind, value, override


def ghost_options(main: ControlOptions, override: dict[str, Any]) -> ControlOptions:
    """The main options with the ghost's override, made consistent.

    A lecture formula needs a projector backend (``"augmented"`` replaces
    ``"hqp"``); a QP solver applies to ``"hqp"`` only.
    """
    want = replace(main, **override)
    if want.obstacle_formula is not None and want.backend == "hqp":
        want = replace(want, backend="augmented")
    if want.backend != "hqp":
        want = replace(want, solver=None)
    return want
