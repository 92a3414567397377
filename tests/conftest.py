"""Shared pytest configuration."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

from hqp import robots

# `HYPOTHESIS_PROFILE=thorough pytest tests/test_solver_properties.py` for a long search.
settings.register_profile(
    "ci", max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "thorough", max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# The robots the tests share, loaded once per module (the humanoid takes ~1 s).
@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


@pytest.fixture(scope="module")
def dual():
    return robots.load("dual_panda")


@pytest.fixture(scope="module")
def humanoid():
    return robots.load("humanoid")
