"""The math of tasks (hqp.tasks.expressions): operators build the stacks nested lists build.

Also activation at run time: a switched-off entry writes no rows and reports
nothing, and the controller blends the switch within the raised cosine's bound.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from _robot_fixtures import interior_configuration, robot

import hqp
from hqp import control
from hqp import tasks as T
from hqp.errors import InvalidHierarchyError, InvalidOptionError
from hqp.tasks.expressions import TaskRows, WeightedTask, format_stack, parse_stack

POSE_ROWS = [True, True, True, False, False, False]
ROTATION_ROWS = [False, False, False, True, True, True]


@pytest.fixture(scope="module")
def arm():
    """The Panda, a configuration away from the limits, and a few tasks on it."""
    r = robot("panda")
    q = interior_configuration(r, np.random.default_rng(3), margin=0.3)
    state = r.state(r.q0)
    target = state.placement(r.ee_frame)
    target.translation += np.array([0.1, -0.2, 0.05])
    return {
        "robot": r,
        "q": q,
        "target": pin.SE3(target),
        "com_target": np.array(state.com) + np.array([0.02, 0.0, 0.0]),
    }


def _tasks(arm, **weights):
    r = arm["robot"]
    return {
        "ee": T.FrameTask(r.ee_frame, arm["target"], gain=2.0, name="ee"),
        "posture": T.PostureTask(r, r.q0, gain=0.5, weight=weights.get("posture", 1.0)),
        "com": T.ComTask(arm["com_target"], gain=1.0, name="com"),
        "limits": T.JointLimit(r),
    }


def _velocities(r, stack, q, backend):
    return control.step(r, stack, q, dt=0.01, backend=backend).v


# ------------------------------------------------------------------ same stacks, same x
@pytest.mark.parametrize("backend", hqp.BACKENDS)
def test_a_weighted_level_above_another_under_limits_solves_as_the_nested_lists_do(arm, backend):
    t = _tasks(arm)
    expr = (t["ee"] + 0.1 * t["posture"]) / t["com"] << t["limits"]
    h = _tasks(arm, posture=0.1)  # the same tasks, weighted by the constructor
    nested = T.Stack([[h["limits"]], [h["ee"], h["posture"]], [h["com"]]])
    assert isinstance(expr, T.Stack)
    assert expr.names() == nested.names() == [["joint limits"], ["ee", "posture"], ["com"]]
    x_expr = _velocities(arm["robot"], expr, arm["q"], backend)
    x_nested = _velocities(arm["robot"], nested, arm["q"], backend)
    assert np.abs(x_expr).max() > 1e-3  # the step moves the robot
    np.testing.assert_allclose(x_expr, x_nested, rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", hqp.BACKENDS)
def test_row_subsets_in_two_levels_solve_as_two_masked_frame_tasks_do(arm, backend):
    r, t = arm["robot"], _tasks(arm)
    expr = t["ee"] % [0, 1, 2] / (t["ee"] % [3, 4, 5]) / t["posture"]
    position = T.FrameTask(r.ee_frame, arm["target"], gain=2.0, mask=POSE_ROWS, name="p")
    rotation = T.FrameTask(r.ee_frame, arm["target"], gain=2.0, mask=ROTATION_ROWS, name="r")
    nested = T.Stack([[position], [rotation], [T.PostureTask(r, r.q0, gain=0.5)]])
    assert expr.names() == [["ee[0,1,2]"], ["ee[3,4,5]"], ["posture"]]
    np.testing.assert_allclose(
        _velocities(r, expr, arm["q"], backend),
        _velocities(r, nested, arm["q"], backend),
        rtol=0,
        atol=1e-12,
    )


def test_dividing_by_a_number_is_refused_with_the_parenthesised_form(arm):
    t = _tasks(arm)
    with pytest.raises(InvalidHierarchyError, match=r"'joint limits' / 3\.0: .*a / \(w \* b\)"):
        t["limits"] / 3.0 * (t["ee"] + t["com"])


@pytest.mark.parametrize("backend", hqp.BACKENDS)
def test_a_weighted_level_solves_as_tasks_weighted_one_by_one(arm, backend):
    r, t = arm["robot"], _tasks(arm)
    expr = t["limits"] / (3.0 * (t["ee"] + 0.5 * t["posture"])) / t["com"]
    ee_w = T.FrameTask(r.ee_frame, arm["target"], gain=2.0, weight=3.0, name="ee")
    posture_w = T.PostureTask(r, r.q0, gain=0.5, weight=1.5)
    nested = T.Stack([[T.JointLimit(r)], [ee_w, posture_w], [t["com"]]])
    assert [t.weight for t in expr.levels[1]] == [3.0, 1.5]
    np.testing.assert_allclose(
        _velocities(r, expr, arm["q"], backend),
        _velocities(r, nested, arm["q"], backend),
        rtol=0,
        atol=1e-12,
    )


# ------------------------------------------------------------------ printing and parsing
@pytest.mark.parametrize(
    "build, text",
    [
        (lambda t: t["ee"] / t["posture"], "ee / posture"),
        (lambda t: t["ee"] + t["posture"], "ee + posture"),
        (lambda t: (t["ee"] + 0.1 * t["posture"]) / t["com"] << t["limits"],
         "(ee + 0.1 * posture) / com << 'joint limits'"),
        (lambda t: t["limits"] / t["ee"], "ee << 'joint limits'"),
        (lambda t: t["ee"] % [0, 1, 2] / t["posture"], "(ee % [0, 1, 2]) / posture"),
        (lambda t: 2 * t["ee"] % [2, 0] + t["com"], "2.0 * ee % [2, 0] + com"),
        (lambda t: t["ee"] / (t["com"] << t["limits"]), "ee / 'joint limits' / com"),
    ],
)  # fmt: skip
def test_str_of_a_stack_is_an_expression_that_parses_back_to_the_same_levels(arm, build, text):
    t = _tasks(arm)
    stack = build(t)
    assert str(stack) == format_stack(stack) == text
    entries = {"ee": t["ee"], "posture": t["posture"], "com": t["com"], "joint limits": t["limits"]}
    again = parse_stack(text, entries)
    assert again.names() == stack.names()
    assert [[format_stack(T.Stack([[e]])) for e in level] for level in again.levels] == [
        [format_stack(T.Stack([[e]])) for e in level] for level in stack.levels
    ]
    assert str(again) == text


def test_python_precedence_holds_a_shared_level_needs_parentheses(arm):
    t = _tasks(arm)
    with pytest.raises(
        InvalidHierarchyError, match=r"`\+` joins entries in one level.*\(a \+ b\) / c"
    ):
        t["ee"] / t["posture"] + t["com"]
    assert ((t["ee"] + t["posture"]) / t["com"]).names() == [["ee", "posture"], ["com"]]
    with pytest.raises(InvalidHierarchyError, match="its right side"):
        t["ee"] + t["posture"] / t["com"]


def test_parse_stack_refuses_unknown_names_with_suggestions_and_any_other_python(arm):
    t = _tasks(arm)
    entries = {"ee": t["ee"], "posture": t["posture"]}
    with pytest.raises(
        InvalidHierarchyError, match=r"no task named 'postur' \(did you mean 'posture'\?\)"
    ):
        parse_stack("ee / postur", entries)
    with pytest.raises(InvalidHierarchyError, match=r"`__import__\('os'\)` is not allowed"):
        parse_stack("__import__('os') / ee", entries)
    with pytest.raises(InvalidHierarchyError, match="invalid syntax at column"):
        parse_stack("ee / / posture", entries)
    with pytest.raises(InvalidHierarchyError, match="`ee - posture` is not allowed"):
        parse_stack("ee - posture", entries)


# ------------------------------------------------------------------ views
def test_a_weighted_view_leaves_the_task_alone_and_forwards_everything_else(arm):
    t = _tasks(arm)
    ee = t["ee"]
    view = 0.25 * ee
    assert isinstance(view, WeightedTask) and isinstance(view, T.Task)
    assert (view.name, view.weight, ee.weight, view.factor) == ("ee", 0.25, 1.0, 0.25)
    assert (2 * view).weight == 0.5 and (2 * view).task is ee  # 2 * (0.25 * ee) is 0.5 * ee
    assert np.float64(0.5) * ee is not None and (np.float64(0.5) * ee).weight == 0.5
    ee.weight = 4.0  # the task's own weight multiplies the view's factor
    assert view.weight == 1.0
    ee.weight = 1.0
    view.gain = 7.0  # gain, targets: the task's
    assert ee.gain == 7.0
    moved = pin.SE3(arm["target"])
    moved.translation += np.array([0.0, 0.0, 0.1])
    view.set_target(moved)
    np.testing.assert_array_equal(ee.target.translation, moved.translation)
    assert view.frame == ee.frame and view.kind == "goal"
    state = arm["robot"].state(arm["q"])
    np.testing.assert_array_equal(view.error(state), ee.error(state))
    assert view.measure(state) == ee.measure(state)  # the weight does not scale the report
    view.weight = 2.0  # sets the factor, not the task's weight
    assert (view.factor, ee.weight) == (2.0, 1.0)


def test_a_row_subset_is_named_by_its_rows_and_selects_error_jacobian_and_feedforward(arm):
    r = arm["robot"]
    ee = T.FrameTask(r.ee_frame, arm["target"].translation, mode="position", name="ee")
    ee.set_target(arm["target"].translation, velocity=[0.1, 0.2, 0.3])
    sub = ee % [2, 0]
    assert isinstance(sub, TaskRows) and sub.name == "ee[2,0]" and str(sub) == "ee % [2, 0]"
    state = r.state(arm["q"])
    e, J = ee.error_and_jacobian(state)
    np.testing.assert_array_equal(sub.error(state), e[[2, 0]])
    np.testing.assert_array_equal(sub.jacobian(state), J[[2, 0]])
    np.testing.assert_array_equal(sub.feedforward(state), [0.3, 0.1])
    obj = sub.objective(T.Tick(state, 0.01))
    full = ee.objective(T.Tick(state, 0.01))
    np.testing.assert_array_equal(obj.b, full.b[[2, 0]])
    assert sub.error_norm(state) == pytest.approx(np.linalg.norm(e[[2, 0]]))
    assert (sub % [1]).name == "ee[0]" and (sub % [1]).task is ee  # rows of rows
    weighted = 0.5 * ee % [1]  # (0.5 * ee) % [1] is 0.5 * (ee % [1])
    assert isinstance(weighted, WeightedTask) and weighted.task.name == "ee[1]"


def test_rows_of_a_task_of_unknown_size_are_checked_when_the_stack_meets_the_robot(arm):
    r = arm["robot"]
    rng_task = T.JointRangeTask(r)  # 7 rows on the Panda, known only from the robot
    stack = T.Stack([[rng_task % [6]]])
    stack.bind(r)
    bad = T.Stack([[rng_task % [7]]])
    with pytest.raises(InvalidOptionError, match=r"'joint range' % \[7\]: row 7 is out of range; "
                       r"'joint range' has 7 rows \(0\.\.6\) on panda at its q0"):  # fmt: skip
        control.Controller(r, bad)


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    "build, error, message",
    [
        (lambda t: 0 * t["ee"], InvalidOptionError, r"0 \* ee: a weight must be finite and > 0"),
        (lambda t: -0.5 * t["ee"], InvalidOptionError, r"-0\.5 \* ee: a weight must be finite"),
        (lambda t: math.inf * t["ee"], InvalidOptionError, r"inf \* ee: a weight must be finite"),
        (lambda t: math.nan * t["ee"], InvalidOptionError, r"nan \* ee: a weight must be finite"),
        (lambda t: True * t["ee"], InvalidOptionError, r"True \* ee: a weight must be a number"),
        (lambda t: t["ee"] * t["com"], InvalidHierarchyError, r"ee \* com: `\*` weights a task"),
        (lambda t: t["ee"] % [6], InvalidOptionError,
         r"ee % \[6\]: row 6 is out of range; 'ee' has 6 rows \(0\.\.5\)"),
        (lambda t: t["com"] % [0, 3], InvalidOptionError, r"com % \[0, 3\]: row 3 is out of range"),
        (lambda t: t["ee"] % [-1], InvalidOptionError, r"ee % \[-1\]: row indices must be ≥ 0"),
        (lambda t: t["ee"] % [1, 1], InvalidOptionError, r"ee % \[1, 1\]: .*distinct"),
        (lambda t: t["ee"] % [], InvalidOptionError, r"ee % \[\]: select at least one row"),
        (lambda t: t["ee"] % [0.5], InvalidOptionError, r"row indices must be integers"),
        (lambda t: 0.5 * t["limits"], InvalidHierarchyError,
         r"0\.5 \* 'joint limits': 'joint limits' is a constraint \(JointLimit\), used as a goal"),
        (lambda t: t["limits"] % [0], InvalidHierarchyError,
         r"'joint limits' % \[0\]: 'joint limits' is a constraint \(JointLimit\), used as a goal"),
        (lambda t: t["ee"] << t["com"], InvalidHierarchyError,
         r"ee << com: `<<` adds constraints .* 'com' is a ComTask \(a goal\)"),
        (lambda t: t["ee"] / t["ee"], InvalidHierarchyError,
         r"ee / ee: the task 'ee' appears twice"),
        (lambda t: t["ee"] + 0.1 * t["ee"], InvalidHierarchyError,
         r"ee \+ 0\.1 \* ee: the task 'ee' appears twice"),
        (lambda t: t["ee"] % [0, 1] / t["ee"], InvalidHierarchyError,
         r"the task 'ee' appears twice \(ee % \[0, 1\], ee\)"),
        (lambda t: t["ee"] % [0, 1] / (t["ee"] % [1, 2]), InvalidHierarchyError,
         r"row 1 is in two entries"),
        (lambda t: (t["ee"] / t["com"]) % [0], InvalidHierarchyError,
         r"\(ee / com\) % \[0\]: `%` selects rows of one task, not of a stack"),
        (lambda t: 2.0 * (t["ee"] / t["com"]), InvalidHierarchyError,
         r"2\.0 \* \(ee / com\): a weight applies inside one level"),
        (lambda t: t["ee"] + 1, InvalidHierarchyError, r"ee \+ 1: `\+` joins two tasks"),
        (lambda t: t["ee"] << 2, InvalidHierarchyError, r"ee << 2: `<<` adds constraints"),
    ],
)  # fmt: skip
def test_what_makes_no_sense_is_refused_naming_the_task_and_the_operator(
    arm, build, error, message
):
    with pytest.raises(error, match=message):
        build(_tasks(arm))


def test_an_operand_of_another_type_gives_pythons_type_error(arm):
    with pytest.raises(TypeError):
        _tasks(arm)["ee"] / "posture"


def test_disjoint_row_subsets_of_one_task_may_share_a_stack(arm):
    t = _tasks(arm)
    stack = (t["ee"] % [0, 1] + t["ee"] % [2]) / t["posture"]
    assert stack.names() == [["ee[0,1]", "ee[2]"], ["posture"]]


def test_operators_build_new_stacks_and_change_no_operand(arm):
    t = _tasks(arm)
    upper = t["ee"] / t["com"]
    upper.deactivate("com")
    version = upper.version
    combined = upper / t["posture"] << t["limits"]
    assert upper.names() == [["ee"], ["com"]] and upper.version == version
    assert combined.names() == [["joint limits"], ["ee"], ["com"], ["posture"]]
    assert not combined.is_active("com")  # activation is carried over
    assert combined.tasks[1] is t["ee"]  # the same task objects: shareable
    assert t["ee"].weight == 1.0


# ------------------------------------------------------------------ activation at run time
def _blend_run(r, stack, q0, *, blend_time, switch_at, ticks, switch):
    """Run a controller, calling ``switch(stack)`` before tick ``switch_at``; q and v per tick."""
    ctrl = control.Controller(r, stack, dt=0.01, blend_time=blend_time)
    q, qs, vs, results = q0, [], [], []
    for k in range(ticks):
        if k == switch_at:
            switch(stack)
        qs.append(q)
        result = ctrl.step(q)
        vs.append(result.v)
        results.append(result)
        q = result.q
    return ctrl, np.array(qs), np.array(vs), results


def test_deactivating_a_task_mid_run_blends_within_the_raised_cosines_bound(arm):
    r = arm["robot"]

    def make():
        ee = T.FrameTask(r.ee_frame, arm["target"], gain=2.0, name="ee")
        return ee / T.PostureTask(r, r.q0, gain=0.5) << T.JointLimit(r), ee

    dt, T_blend, k0 = 0.01, 0.1, 15
    stack, _ = make()
    _, qs, vs, results = _blend_run(
        r, stack, r.q0, blend_time=T_blend, switch_at=k0, ticks=40,
        switch=lambda s: s.deactivate("ee"),
    )  # fmt: skip
    # The two solutions the controller blends, from the same state and previous velocity.
    before, _ = make()
    after, _ = make()
    after.deactivate("ee")
    n_blend = round(T_blend / dt)
    a, b, w = [], [], []
    for j, k in enumerate(range(k0, k0 + n_blend)):
        a.append(_step(r, before, qs[k], vs[k - 1]))
        b.append(_step(r, after, qs[k], vs[k - 1]))
        s = min(1.0, (j + 1) * dt / T_blend)
        w.append(0.5 - 0.5 * math.cos(math.pi * s))
        assert results[k].blend == pytest.approx(s)
        np.testing.assert_allclose(vs[k], (1 - w[-1]) * a[-1] + w[-1] * b[-1], atol=1e-9)
    a, b = np.array(a), np.array(b)
    gap = np.linalg.norm(b - a, axis=1).max()
    natural = max(np.linalg.norm(np.diff(a, axis=0), axis=1).max(),
                  np.linalg.norm(np.diff(b, axis=0), axis=1).max())  # fmt: skip
    bound = natural + 0.5 * math.pi * dt / T_blend * gap  # |Δw| ≤ (π/2) dt / T
    jumps = np.linalg.norm(np.diff(vs[k0 : k0 + n_blend], axis=0), axis=1)
    assert jumps.max() <= bound + 1e-9
    # Into and out of the blend too: the ticks before and after it are the plain solutions.
    edges = np.linalg.norm(np.diff(vs[k0 - 1 : k0 + n_blend + 1], axis=0), axis=1)
    assert edges.max() <= bound + 1e-9
    assert gap > 0.1  # the switch changes the velocity a lot ...
    assert jumps.max() < 0.25 * gap  # ... the blend spreads it out
    # Without a blend the velocity jumps by the whole gap at once.
    stack0, _ = make()
    _, _, vs0, _ = _blend_run(
        r, stack0, r.q0, blend_time=0.0, switch_at=k0, ticks=k0 + 2,
        switch=lambda s: s.deactivate("ee"),
    )  # fmt: skip
    assert np.linalg.norm(vs0[k0] - vs0[k0 - 1]) > 0.5 * gap


def _step(r, stack, q, v_prev):
    return control.step(r, stack, q, dt=0.01, previous_velocity=v_prev).v


def test_an_inactive_task_writes_no_rows_reports_no_error_and_comes_back_when_activated(arm):
    r = arm["robot"]
    ee = T.FrameTask(r.ee_frame, arm["target"], gain=2.0, name="ee")
    stack = ee / T.PostureTask(r, r.q0, gain=0.5) << T.JointLimit(r)
    calls = []
    original = ee.objective
    ee.objective = lambda tick: calls.append(1) or original(tick)  # count the rows it writes
    ctrl = control.Controller(r, stack, dt=0.01, blend_time=0.05)
    q = r.q0
    for _ in range(3):
        result = ctrl.step(q)
        q = result.q
    assert "ee" in result.errors and calls
    stack.deactivate("ee")
    for _ in range(10):  # past the blend (5 ticks), which still solves the old order
        result = ctrl.step(q)
        q = result.q
    calls.clear()
    result = ctrl.step(q)
    assert not calls  # no rows
    assert "ee" not in result.errors and result.order == (("joint limits",), ("posture",))
    levels = ctrl.levels(r.state(q))
    assert [lv.name for lv in levels] == ["joint limits", "posture"]
    assert stack.names() == [["joint limits"], ["ee"], ["posture"]]  # still in the stack
    error_before = ee.error_norm(r.state(q))
    stack.activate("ee")
    for _ in range(60):
        result = ctrl.step(q)
        q = result.q
    assert calls and result.errors["ee"] < 0.5 * error_before
