"""Short versions of the soaks (``tests/stress/soak.py`` runs the long ones, issue 13.2).

Random targets (some out of reach) and 3–5 spheres sweeping through the
robot, ticked for a few thousand 10 ms steps: no exception, no NaN, no faulty
tick, joint limits held to 1e-9 by backend ``"hqp"``, and no safety breach
the previous tick could have escaped (a linear program decides).
"""

from __future__ import annotations

import numpy as np
import pytest
from stress.soak import LIMIT_TOL, REACH_ROBOTS, escape_speed, soak

import hqp


@pytest.mark.parametrize(
    ("robot", "ticks", "seed"),
    [("panda", 3000, 0), ("panda", 1500, 1), ("humanoid", 800, 0), ("dual_panda", 1000, 0)],
)
def test_a_soak_under_the_strict_hierarchy_never_crashes_leaks_or_breaks_a_limit(
    robot, ticks, seed
):
    rep = soak(robot, ticks=ticks, seed=seed)
    assert rep.ticks == ticks and rep.exceptions == []
    assert rep.non_finite == 0 and rep.faulty_ticks == 0
    assert rep.limit_violations == 0
    assert rep.position_violation_max <= LIMIT_TOL and rep.velocity_violation_max <= LIMIT_TOL
    assert rep.escapable_breaches == 0, rep.escapable_breach_ticks
    assert rep.min_distance_margin < 0.05  # the obstacles did come close


@pytest.mark.parametrize("robot", REACH_ROBOTS)
def test_a_reach_soak_on_arms_and_a_humanoid_the_scenes_do_not_use_stays_clean(robot):
    # UR5, Kinova (continuous joints), xArm7 and Talos (from its URDF and SRDF,
    # floating base): spheres sweeping through the hand's neighbourhood.
    rep = soak(robot, ticks=600, seed=3)
    assert rep.ticks == 600 and rep.exceptions == []
    assert rep.non_finite == 0 and rep.faulty_ticks == 0
    assert rep.limit_violations == 0
    assert rep.escapable_breaches == 0, rep.escapable_breach_ticks
    assert rep.min_distance_margin < 0.12  # a sphere did come within d_influence


@pytest.mark.parametrize("backend", [b for b in hqp.BACKENDS if b != "hqp"])
def test_a_soak_under_each_projector_backend_never_crashes_or_returns_nan(backend):
    rep = soak("panda", ticks=400, backend=backend, seed=2)
    assert rep.ticks == 400 and rep.exceptions == []
    assert rep.non_finite == 0 and rep.faulty_ticks == 0


@pytest.mark.parametrize(
    ("backend", "seed", "ticks"),
    [("extended", 1, 5000), ("dls_extended", 1, 5000), ("priority_dls", 0, 3500)],
)
def test_the_projector_backends_hold_the_joint_limits_over_a_long_soak(backend, seed, ticks):
    # Before: 54 ticks past a limit under "extended" and "dls_extended" (worst
    # 4.2e-3 rad), 499 under "priority_dls" (4.0e-4 rad): their active set meets
    # a limit row in least squares, traded against the tasks. The controller
    # now projects such a command on the limit rows (each widened to contain 0).
    rep = soak("panda", ticks=ticks, backend=backend, seed=seed)
    assert rep.exceptions == [] and rep.non_finite == 0
    assert rep.limit_violations == 0
    assert rep.position_violation_max <= LIMIT_TOL


def test_the_projector_backends_breach_where_an_escape_existed_and_the_soak_sees_it():
    # The same motions under the weighted DLS: its breaches are escapable ones
    # (a ball driven into the shoulder also makes hqp breach, but never so).
    rep = soak("panda", ticks=1000, backend="dls_extended", seed=0)
    assert rep.escapable_breaches > 10


def test_the_escape_speed_is_the_linear_programs_optimum():
    J = np.array([[0.1, 0.0], [0.0, 0.5]])
    # Both pairs open at 0.1 m/s at best (joint 0 at its 1 rad/s limit).
    assert escape_speed(J, np.zeros(2), -np.ones(2), np.ones(2), np.arange(2)) == pytest.approx(0.1)
    # An obstacle closing at 0.2 m/s on the first pair: 0.1 − 0.2.
    approach = np.array([0.2, 0.0])
    assert escape_speed(J, approach, -np.ones(2), np.ones(2), np.arange(2)) == pytest.approx(-0.1)
    # Capped at 1 m/s when the joints could do more.
    assert escape_speed(J * 100, np.zeros(2), -np.ones(2), np.ones(2), np.arange(2)) == 1.0
