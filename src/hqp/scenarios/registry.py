"""The registry of scenarios, by name."""

from __future__ import annotations

import difflib

from .core import Scenario, UnknownScenarioError
from .metrics import RESERVED

__all__ = ["SCENARIOS", "available_scenarios", "get", "register"]

#: Every registered scenario, by name, in registration order (the lecture's order).
SCENARIOS: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    """Add ``scenario`` to :data:`SCENARIOS` (a name may be registered once)."""
    if scenario.name in SCENARIOS:
        raise ValueError(f"scenario {scenario.name!r} is registered twice")
    clash = sorted({p.name for p in scenario.parameters} & RESERVED)
    if clash:
        raise ValueError(f"scenario {scenario.name!r}: parameter(s) {clash} are table columns")
    SCENARIOS[scenario.name] = scenario
    return scenario


def available_scenarios() -> tuple[str, ...]:
    """The registered names, in the lecture's order."""
    return tuple(SCENARIOS)


def get(name: str) -> Scenario:
    """The scenario called ``name``.

    Raises:
        UnknownScenarioError: Unknown name (the message lists close matches and every name).
    """
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), SCENARIOS, n=3, cutoff=0.5)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
        raise UnknownScenarioError(
            f"unknown scenario {name!r}{hint}; available: {', '.join(SCENARIOS)}"
        ) from None
