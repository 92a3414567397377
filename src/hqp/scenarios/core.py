"""What a scenario is: a named, parameterised run of a lecture example, and its recorded trace.

A :class:`Scenario` names a robot, a stack, how targets and obstacles move
over time and which series it records; :meth:`Scenario.run` executes it
once (one backend, one QP solver, one seed, one value per parameter) and
returns a :class:`Run`: the per-tick :class:`Trace` and the metrics of
:func:`hqp.scenarios.metrics.summarise`.

Seeds: ``seed=None`` is the lecture's example as stated (the tests'
numbers); an integer seed perturbs it as the scenario's ``perturbation``
says (an obstacle's position, a target, ...), with a NumPy generator
``default_rng(seed)``, so the same seed gives the same run in any process.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hqp.errors import InvalidOptionError, UnknownBackendError
from hqp.qp import check_solver
from hqp.robots import Robot, load
from hqp.solve import BACKENDS

__all__ = [
    "Parameter",
    "Run",
    "Scenario",
    "Setup",
    "Trace",
    "UnknownScenarioError",
    "cached_robot",
]


class UnknownScenarioError(InvalidOptionError):
    """The scenario name is not in :data:`hqp.scenarios.SCENARIOS`."""


_robot_cache: dict[tuple[str, tuple[tuple[str, Any], ...]], Robot] = {}
_robot_lock = threading.Lock()


def cached_robot(name: str, **options: Any) -> Robot:
    """``hqp.robots.load(name, **options)`` loaded once per process, handed out as a clone.

    Each call returns :meth:`~hqp.robots.Robot.clone` of the cached robot (its
    own Pinocchio workspace), so two runs in two threads of one process (a
    Dask worker with several threads) never share kinematics.
    """
    key = (name, tuple(sorted(options.items())))
    with _robot_lock:
        robot = _robot_cache.get(key)
        if robot is None:
            robot = _robot_cache[key] = load(name, **options)
    return robot.clone()


# ---------------------------------------------------------------------- parameters
_TYPES: dict[type, str] = {float: "number", int: "integer", str: "string", bool: "boolean"}


@dataclass(frozen=True)
class Parameter:
    """One parameter of a scenario.

    Attributes:
        name: Keyword of :meth:`Scenario.run` and column of the comparison table.
        default: Value of a run that does not set it.
        doc: What it sets, with its unit.
        choices: The allowed values of a string parameter (``None``: any value of its type).
        grid: Values :func:`hqp.scenarios.compare` sweeps when the parameter is
            not given (the lecture figure's panels, e.g. both priority orders);
            ``None``: the default alone.
    """

    name: str
    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    grid: tuple[Any, ...] | None = None

    @property
    def type(self) -> type:
        """The type of the values (that of the default)."""
        return type(self.default)

    def check(self, value: Any, owner: str) -> Any:
        """``value`` converted to the parameter's type (strings are parsed), or raise.

        Raises:
            InvalidOptionError: Not convertible, not finite, or not one of :attr:`choices`.
        """
        kind = self.type
        what = f"scenario {owner!r}: parameter {self.name!r}"
        try:
            if kind is bool:
                if isinstance(value, str):
                    if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                        raise ValueError(value)
                    value = value.lower() in ("true", "1", "yes")
                elif not isinstance(value, (bool, np.bool_)):
                    raise ValueError(value)
                out: Any = bool(value)
            elif kind is int:
                if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                    raise ValueError(value)
                out = int(value)
            elif kind is float:
                if isinstance(value, bool):
                    raise ValueError(value)
                out = float(value)
                if not math.isfinite(out):
                    raise ValueError(value)
            else:
                if not isinstance(value, str):
                    raise ValueError(value)
                out = value
        except (TypeError, ValueError):
            raise InvalidOptionError(
                f"{what} must be a finite {_TYPES.get(kind, kind.__name__)}, got {value!r}"
            ) from None
        if self.choices is not None and out not in self.choices:
            raise InvalidOptionError(f"{what} must be one of {list(self.choices)}, got {out!r}")
        return out


# ---------------------------------------------------------------------- the trace
@dataclass
class Trace:
    """What one run recorded, one entry per control tick (the settling ticks excluded).

    Attributes:
        t: Time of each tick (T,), s, from the start of the recorded motion.
        q: Configuration after each tick (T, nq).
        v: Joint velocity applied at each tick (T, nv), rad/s or m/s.
        v_before: Joint velocity just before the first recorded tick (nv,),
            for the first velocity jump.
        errors: Stack entry name -> its figure per tick (T,), at the
            configuration the tick started from: a task's ``||e||`` (its
            units), a limit's violation (0 when it holds).
        kinds: Entry name -> ``"task"``, ``"collision"`` (obstacle and
            self-collision limits: the violation is how far below ``d_safe``)
            or ``"limit"`` (joint limits, a support polygon).
        min_distance: Smallest distance a collision limit watched at each
            tick (T,), m; inf when nothing was within its influence distance.
        solve_time: Wall time of the tick's solve (T,), s.
        position_lower: Lower position bounds (nq,) of the robot (``-inf`` where free).
        position_upper: Upper position bounds (nq,).
        limited: Mask (nq,) of the coordinates with finite joint limits.
        velocity_limit: Joint speed limits (nv,), ``inf`` where unlimited.
        series: Scenario-specific series, name -> array with T rows (e.g. a
            commanded and a reached angle).
        info: Scenario constants (polygons, the balance limit, the planned
            path, ...): anything the figures or the tests need.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    v_before: NDArray[np.float64]
    errors: dict[str, NDArray[np.float64]]
    kinds: dict[str, str]
    min_distance: NDArray[np.float64]
    solve_time: NDArray[np.float64]
    position_lower: NDArray[np.float64]
    position_upper: NDArray[np.float64]
    limited: NDArray[np.bool_]
    velocity_limit: NDArray[np.float64]
    series: dict[str, NDArray[Any]] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def ticks(self) -> int:
        """Number of recorded ticks."""
        return int(self.t.size)


@dataclass(frozen=True)
class Setup:
    """What a scenario's run function receives.

    Attributes:
        scenario: The scenario's name.
        params: Every parameter's value (defaults filled in, checked).
        backend: One of :data:`hqp.BACKENDS`, or ``None`` when the run uses none.
        solver: QP solver of backend ``"hqp"`` (qpsolvers name), ``None`` for the default.
        seed: The seed, ``None`` for the lecture's example as stated.
    """

    scenario: str
    params: Mapping[str, Any]
    backend: str | None
    solver: str | None
    seed: int | None

    @functools.cached_property
    def rng(self) -> np.random.Generator | None:
        """``numpy.random.default_rng(seed)``, ``None`` without a seed."""
        return None if self.seed is None else np.random.default_rng(self.seed)

    def jitter(self, scale: float, size: int | tuple[int, ...] = ()) -> NDArray[np.float64]:
        """Normal draws of standard deviation ``scale``; zeros without a seed."""
        if self.rng is None or scale == 0.0:
            return np.zeros(size)
        return scale * self.rng.standard_normal(size)

    def control_options(self) -> dict[str, Any]:
        """``backend`` and ``solver`` as keyword options of :class:`hqp.control.Controller`."""
        out: dict[str, Any] = {}
        if self.backend is not None:
            out["backend"] = self.backend
        if self.solver is not None:
            out["solver"] = self.solver
        return out

    def __getitem__(self, name: str) -> Any:
        return self.params[name]


@dataclass
class Run:
    """One run of a scenario: what was asked, what was recorded, what it measured.

    Attributes:
        scenario: The scenario's name.
        backend: The backend (``None`` when the run uses none).
        solver: The QP solver asked for (``None``: the default, or no QP).
        seed: The seed (``None``: the lecture's example as stated).
        params: Every parameter's value.
        trace: The per-tick record (``None`` if the run failed).
        metrics: Name -> value (see :func:`hqp.scenarios.metrics.summarise`).
        error: Why the run failed (``None`` if it did not).
    """

    scenario: str
    backend: str | None
    solver: str | None
    seed: int | None
    params: dict[str, Any]
    trace: Trace | None
    metrics: dict[str, float]
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the run completed."""
        return self.error is None


# ---------------------------------------------------------------------- the scenario
@dataclass(frozen=True)
class Scenario:
    """A named, parameterised lecture example.

    Attributes:
        name: Registry key (``hqp compare --scenario NAME``).
        title: One line: what the example shows.
        lecture: The lecture slide or example it reproduces.
        robot: The robot it loads (:func:`hqp.robots.load` name).
        parameters: Its parameters.
        perturbation: What a seed randomises (one sentence, with the scale).
        execute: ``execute(setup) -> Trace``: the run itself.
        backends: The backends it can run under (default: all of
            :data:`hqp.BACKENDS`); ``()`` when no run of it uses a backend
            (the torque level).
        uses_backend: ``uses_backend(params) -> bool``: whether a run with
            these parameters uses a backend (default: when :attr:`backends`
            is not empty). Runs that do not are run once, backend ``None``.
        extra_metrics: ``extra_metrics(trace) -> dict``: scenario-specific
            figures added to the generic ones.
    """

    name: str
    title: str
    lecture: str
    robot: str
    parameters: tuple[Parameter, ...]
    perturbation: str
    execute: Callable[[Setup], Trace] = field(repr=False)
    backends: tuple[str, ...] = BACKENDS
    uses_backend: Callable[[Mapping[str, Any]], bool] | None = field(default=None, repr=False)
    extra_metrics: Callable[[Trace], dict[str, float]] | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ parameters
    def parameter(self, name: str) -> Parameter:
        """The parameter called ``name``.

        Raises:
            InvalidOptionError: Unknown name (the message lists the parameters).
        """
        for p in self.parameters:
            if p.name == name:
                return p
        raise InvalidOptionError(
            f"scenario {self.name!r} has no parameter {name!r}; it takes "
            f"{[p.name for p in self.parameters] or 'no parameters'}"
        )

    def defaults(self) -> dict[str, Any]:
        """Every parameter's default value."""
        return {p.name: p.default for p in self.parameters}

    def resolve(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The defaults updated with ``params``, each checked and converted.

        Raises:
            InvalidOptionError: An unknown parameter or a bad value.
        """
        out = self.defaults()
        for name, value in params.items():
            out[name] = self.parameter(name).check(value, self.name)
        return out

    def runs_backend(self, params: Mapping[str, Any]) -> bool:
        """Whether a run with these (resolved) parameters uses a backend."""
        if not self.backends:
            return False
        return True if self.uses_backend is None else bool(self.uses_backend(params))

    def check_backend(self, backend: str | None, params: Mapping[str, Any]) -> str | None:
        """The backend a run with ``params`` uses when asked for ``backend`` (``None``: default).

        Raises:
            UnknownBackendError: Not one of :data:`hqp.BACKENDS`.
            InvalidOptionError: A backend given for a run that uses none, or one
                the scenario does not run under.
        """
        if not self.runs_backend(params):
            if backend is not None:
                raise InvalidOptionError(
                    f"scenario {self.name!r} with {dict(params)} uses no backend "
                    f"({self.title}); do not give one, got {backend!r}"
                )
            return None
        if backend is None:
            return self.backends[0]
        if backend not in BACKENDS:
            raise UnknownBackendError(
                f"unknown backend {backend!r}; choose one of {list(BACKENDS)}"
            )
        if backend not in self.backends:
            raise InvalidOptionError(
                f"scenario {self.name!r} runs under backends {list(self.backends)}, not {backend!r}"
            )
        return backend

    # ------------------------------------------------------------------ running
    def setup(
        self,
        *,
        backend: str | None = None,
        solver: str | None = None,
        seed: int | None = None,
        **params: Any,
    ) -> Setup:
        """The checked :class:`Setup` of one run (see :meth:`run`)."""
        resolved = self.resolve(params)
        backend = self.check_backend(backend, resolved)
        if solver is not None:
            if backend != "hqp":
                raise InvalidOptionError(
                    f"solver applies to backend 'hqp', not {backend!r} (scenario {self.name!r})"
                )
            check_solver(solver)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise InvalidOptionError(f"seed must be an integer or None, got {seed!r}")
        return Setup(self.name, resolved, backend, solver, None if seed is None else int(seed))

    def run(
        self,
        *,
        backend: str | None = None,
        solver: str | None = None,
        seed: int | None = None,
        **params: Any,
    ) -> Run:
        """Run the scenario once.

        Args:
            backend: One of :attr:`backends` (default: the first, ``"hqp"``);
                leave ``None`` for a run that uses no backend.
            solver: QP solver of backend ``"hqp"`` (default: hqp's default).
            seed: ``None`` for the lecture's example as stated; an integer
                perturbs it (see :attr:`perturbation`).
            **params: Parameter values (see :attr:`parameters`); the others
                keep their defaults.

        Returns:
            The :class:`Run`, with its trace and metrics.

        Raises:
            InvalidOptionError: An unknown parameter, a bad value, a backend
                or solver that does not apply.
        """
        return self.execute_setup(self.setup(backend=backend, solver=solver, seed=seed, **params))

    def execute_setup(self, setup: Setup) -> Run:
        """Run a checked :class:`Setup` (exceptions propagate)."""
        from .metrics import summarise

        trace = self.execute(setup)
        metrics = summarise(trace)
        if self.extra_metrics is not None:
            metrics.update(self.extra_metrics(trace))
        return Run(
            scenario=self.name,
            backend=setup.backend,
            solver=setup.solver,
            seed=setup.seed,
            params=dict(setup.params),
            trace=trace,
            metrics=metrics,
        )

    def grid(self, overrides: Mapping[str, Sequence[Any]] | None = None) -> list[dict[str, Any]]:
        """The parameter combinations :func:`hqp.scenarios.compare` runs, in a fixed order.

        Each parameter takes the values of ``overrides`` if given there, else
        its :attr:`Parameter.grid`, else its default; the combinations are the
        Cartesian product, the first parameter varying slowest.

        Raises:
            InvalidOptionError: A bad value (names this scenario does not take
                are the caller's business: see :func:`hqp.scenarios.compare`).
        """
        import itertools

        overrides = overrides or {}
        axes = []
        for p in self.parameters:
            if p.name in overrides:
                values = [p.check(v, self.name) for v in overrides[p.name]]
            elif p.grid is not None:
                values = list(p.grid)
            else:
                values = [p.default]
            axes.append(values)
        names = [p.name for p in self.parameters]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*axes)]

    def figure(self, runs: Sequence[Run]) -> Any:
        """The lecture figure of this scenario from its runs (a ``matplotlib.figure.Figure``).

        See :mod:`hqp.scenarios.figures`.
        """
        from .figures import scenario_figure

        return scenario_figure(self, runs)
