"""The lecture's examples as named, parameterised scenarios, and a harness that compares them.

A scenario is one lecture example, runnable with any backend, QP solver,
parameter values and seed; it records a per-tick trace and measures it::

    import hqp.scenarios as scenarios

    run = scenarios.get("priority_swap").run(order="tracking_first", backend="augmented")
    run.metrics["error_max[tracking]"], run.metrics["min_distance"]
    run.trace.series["distance"]                 # ball to arm after each tick (m)

    table = scenarios.compare(["priority_swap"], backends="all", seeds=3, workers=2)

:func:`compare` runs scenarios × backends × solvers × parameter grids ×
seeds (in this process, in local processes, or on a Dask cluster) and
returns one tidy table, a row per run; with ``out=`` it also writes the
table and the figures (:mod:`hqp.scenarios.figures`). The command line is
``hqp compare`` (:mod:`hqp.scenarios.cli`); the figures of every lecture
example are in ``docs/gallery.md``.

The registry, in the lecture's order: ``priority_swap``,
``priority_swap_panda``, ``alpha_blend``, ``priority_switch``,
``obstacle_strategies``, ``com_tracking``, ``skiing``, ``quadruped``,
``two_arms``, ``master_slave``, ``cspace_planning``, ``torque_obstacle``
(:func:`available_scenarios`; each one's parameters: ``hqp compare --list``).
"""

# The lecture's order: importing a module registers its scenarios.
from . import kinematic, balance, arms, planning, torque  # noqa: F401, I001
from .compare import TABLE_FORMATS, compare, expand, run_jobs, table
from .core import Parameter, Run, Scenario, Setup, Trace, UnknownScenarioError, cached_robot
from .metrics import TIMING_METRICS, summarise
from .registry import SCENARIOS, available_scenarios, get, register

__all__ = [
    "SCENARIOS",
    "TABLE_FORMATS",
    "TIMING_METRICS",
    "Parameter",
    "Run",
    "Scenario",
    "Setup",
    "Trace",
    "UnknownScenarioError",
    "available_scenarios",
    "cached_robot",
    "compare",
    "expand",
    "get",
    "register",
    "run_jobs",
    "summarise",
    "table",
]
