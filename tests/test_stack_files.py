"""Stack files: the shipped scenes are the demo's, files round-trip, bad files say where, what."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from _robot_fixtures import robot

from hqp import control
from hqp import tasks as T
from hqp.demos.scenes import make_scene
from hqp.errors import InvalidStackFileError
from hqp.robots import Sphere
from hqp.robots.data import robot_file
from hqp.stacks import (
    Fixed,
    Periodic,
    RobotSpec,
    StackFileError,
    Waypoints,
    dump_stack,
    load_stack,
    load_stack_text,
    save_stack,
    scene_file,
    scene_files,
)

SCENES = ("dual_arm", "humanoid", "panda", "planar")


@pytest.fixture(scope="module")
def loaded():
    """Every shipped file, loaded once (the humanoid takes about a second)."""
    return {name: load_stack(path) for name, path in scene_files().items()}


def test_the_four_demo_scenes_are_shipped_as_stack_files():
    files = scene_files()
    assert sorted(files) == list(SCENES)
    assert all(p.is_file() and p.suffix == ".yaml" for p in files.values())
    assert scene_file("planar") == files["planar"]
    with pytest.raises(ValueError, match=r"no shipped stack file 'plnar'; scenes: \["):
        scene_file("plnar")


# ------------------------------------------------------------------ the scenes are the demo's
def _same_pose(a, b):
    return np.allclose(a.homogeneous, b.homogeneous, rtol=0, atol=1e-12)


def _assert_same_entry(mine, theirs):
    assert type(mine) is type(theirs), mine.name
    for attr in ("frame", "root", "mode", "gain", "weight", "d_safe", "d_influence", "margin",
                 "axes", "acceleration"):  # fmt: skip
        if hasattr(theirs, attr):
            assert getattr(mine, attr) == getattr(theirs, attr), (mine.name, attr)
    if hasattr(theirs, "mask"):
        np.testing.assert_array_equal(mine.mask, theirs.mask)
    if isinstance(theirs, (T.FrameTask, T.RelativeFrameTask)):
        assert _same_pose(mine.target, theirs.target), mine.name
    if isinstance(theirs, T.PostureTask):
        np.testing.assert_array_equal(mine.target, theirs.target)
    if isinstance(theirs, T.SupportPolygonLimit):
        np.testing.assert_allclose(mine.vertices, theirs.vertices, rtol=0, atol=1e-12)
    if isinstance(theirs, T.ObstacleLimit):
        assert [(o.name, o.radius) for o in mine.obstacles] == [
            (o.name, o.radius) for o in theirs.obstacles
        ]
        for a, b in zip(mine.obstacles, theirs.obstacles, strict=True):
            np.testing.assert_allclose(a.position, b.position, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", SCENES)
def test_each_shipped_file_builds_the_demo_scene_of_its_name(loaded, name):
    setup, scene = loaded[name], make_scene(name)
    assert setup.stack.names() == scene.stack.names()
    for mine, theirs in zip(setup.stack.tasks, scene.stack.tasks, strict=True):
        _assert_same_entry(mine, theirs)
    np.testing.assert_array_equal(setup.q0, scene.q0)
    assert setup.presets == {k: tuple(map(tuple, v)) for k, v in scene.presets.items()}
    assert setup.default_preset == scene.default_preset
    # The view hints a viewer needs (the demo's wording and camera are its own to tune).
    view = setup.view
    assert (view.title, view.planar) == (scene.title, scene.planar)
    assert view.description and view.camera is not None
    assert [(g.task, g.rotations, g.planar, g.scale, g.label) for g in view.gizmos] == [
        (t.task.name, t.rotations, t.planar, t.scale, t.label) for t in scene.targets
    ]
    for gizmo, target in zip(view.gizmos, scene.targets, strict=True):
        assert _same_pose(setup.targets[gizmo.task], target.initial)
    assert list(view.tracking) == [t.name for t in scene.tracking]
    np.testing.assert_allclose(
        np.array(view.spawn).reshape(-1, 3), np.array(scene.spawn).reshape(-1, 3)
    )
    if scene.spawn:
        assert view.obstacle_radius == scene.obstacle_radius
    assert setup.controller.dt == 0.01 and setup.controller.options.backend == "hqp"


def test_a_setup_unpacks_to_the_robot_the_stack_and_the_controller(loaded):
    setup = loaded["panda"]
    robot_, stack, ctrl = setup
    assert (robot_, stack, ctrl) == (setup.robot, setup.stack, setup.controller)
    assert isinstance(ctrl, control.Controller) and ctrl.stack is stack and ctrl.robot is robot_
    assert str(stack) == "obstacles / tracking / posture << 'joint limits'"
    assert set(setup.obstacles) == {"obstacle 1", "obstacle 2"}
    assert stack.task("obstacles").obstacles == tuple(setup.obstacles.values())


# ------------------------------------------------------------------ round trips
def _first_velocity(setup):
    setup.reset()
    return setup.controller.step(setup.q0).v


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("style", ["expression", "levels"])
def test_every_shipped_file_saved_and_loaded_back_is_the_same_stack(loaded, tmp_path, name, style):
    setup = loaded[name]
    path = save_stack(tmp_path / f"{name}.yaml", setup, style=style)
    again = load_stack(path)
    assert str(again.stack) == str(setup.stack)
    assert again.stack.names() == setup.stack.names()
    for mine, theirs in zip(again.stack.tasks, setup.stack.tasks, strict=True):
        _assert_same_entry(mine, theirs)
    assert again.presets == setup.presets and again.default_preset == setup.default_preset
    assert again.view == setup.view and again.robot_spec == setup.robot_spec
    assert again.controller.options == setup.controller.options
    np.testing.assert_array_equal(_first_velocity(again), _first_velocity(setup))
    assert dump_stack(again, style=style) == path.read_text()  # writing is stable


def test_a_stack_built_in_python_saves_with_its_weights_rows_and_inactive_entries(tmp_path):
    r = robot("planar", n=4)
    ball = T.ObstacleLimit(
        [Sphere(0.1, position=[1.2, 0.4, 0.0], name="ball")], d_safe=0.04, d_influence=0.2,
        name="avoid",
    )  # fmt: skip
    ee = T.FrameTask("ee", [1.5, 0.7, 0.0], mode="position", gain=3.0, name="ee")
    posture = T.PostureTask(r, r.q0, gain=0.2)
    rng = T.JointRangeTask(r, gain=0.3)
    stack = (ee % [0, 1] + 0.01 * posture) / (0.5 * rng) << ball << T.JointLimit(r)
    stack.deactivate("joint range")
    ctrl = control.Controller(r, stack, dt=0.02, backend="dls_extended", damping=0.2)
    path = save_stack(
        tmp_path / "mine.yaml",
        stack,
        robot=RobotSpec(preset="planar", options={"n": 4}),
        controller=ctrl,
    )
    again = load_stack(path)
    assert (
        str(again.stack)
        == str(stack)
        == ("avoid / (ee % [0, 1] + 0.01 * posture) / (0.5 * 'joint range') << 'joint limits'")
    )
    assert not again.stack.is_active("joint range")
    assert again.controller.dt == 0.02 and again.controller.options == ctrl.options
    assert [t.weight for t in again.stack.levels[2]] == [1.0, 0.01]
    state_q = r.q0 + 0.1
    v_mine = control.step(r, stack, state_q, dt=0.02, backend="dls_extended", damping=0.2).v
    v_back = control.step(
        again.robot, again.stack, state_q, dt=0.02, backend="dls_extended", damping=0.2
    ).v
    np.testing.assert_array_equal(v_back, v_mine)


def test_a_urdf_robot_with_its_srdf_is_loaded_from_paths_relative_to_the_file(tmp_path):
    (tmp_path / "ur5.urdf").symlink_to(robot_file("ur_description/urdf/ur5_robot.urdf"))
    (tmp_path / "ur5.srdf").symlink_to(robot_file("ur_description/srdf/ur5.srdf"))
    text = """
hqp_stack: 1
robot: {urdf: ur5.urdf, srdf: ur5.srdf, options: {ee_frame: tool0, name: ur5}}
tasks:
  limits: {type: joint_limit}
  tool: {type: frame, frame: $ee_frame, mode: position, target: {offset: [0.0, 0.1, 0.0]}}
  rest: {type: joint_range}
stack: tool / rest << limits
"""
    (tmp_path / "ur5.yaml").write_text(text)
    setup = load_stack(tmp_path / "ur5.yaml")
    assert setup.robot.nq == 6 and setup.entries["tool"].frame == "tool0"
    start = setup.robot.state(setup.q0).position("tool0")
    np.testing.assert_allclose(setup.targets["tool"].translation, start + np.array([0.0, 0.1, 0.0]))
    saved = save_stack(tmp_path / "again.yaml", setup)
    assert load_stack(saved).robot_spec == setup.robot_spec  # paths kept relative


# ------------------------------------------------------------------ motions
MOVING = """
hqp_stack: 1
robot: {preset: planar, options: {n: 4}}
obstacles:
  ball:
    shape: sphere
    radius: 0.1
    position: [1.0, -0.5, 0.0]
    motion: {type: periodic, amplitude: [0.0, 0.2, 0.0], frequency: 0.5}
tasks:
  limits: {type: joint_limit}
  avoid: {type: obstacle_limit, d_safe: 0.05, d_influence: 0.2}
  tip:
    type: frame
    frame: ee
    mode: position
    mask: [true, true, false]
    target: [1.5, 0.5, 0.0]
    motion: {type: waypoints, times: [0.0, 1.0, 2.0], offsets: [[0, 0, 0], [0, 0.4, 0], [0, 0, 0]]}
stack: [limits, avoid, tip]
"""


def test_targets_and_obstacles_move_as_the_file_says_with_their_velocities():
    setup = load_stack_text(MOVING)
    tip, ball = setup.entries["tip"], setup.obstacles["ball"]
    assert isinstance(setup.target_motions["tip"], Waypoints)
    assert isinstance(setup.obstacle_motions["ball"], Periodic) and setup.moving
    setup.apply_motions(0.5)
    np.testing.assert_allclose(tip.target.translation, [1.5, 0.7, 0.0])
    np.testing.assert_allclose(tip.target_velocity, [0.0, 0.4, 0.0])  # feed-forward, m/s
    omega = 2 * math.pi * 0.5
    np.testing.assert_allclose(ball.position, [1.0, -0.5 + 0.2 * math.sin(omega * 0.5), 0.0])
    np.testing.assert_allclose(ball.velocity, [0.0, 0.2 * omega * math.cos(omega * 0.5), 0.0])
    setup.apply_motions(5.0)  # after the last waypoint: held there, still
    np.testing.assert_allclose(tip.target.translation, [1.5, 0.5, 0.0])
    np.testing.assert_allclose(tip.target_velocity, [0.0, 0.0, 0.0])
    setup.reset()
    np.testing.assert_allclose(ball.position, [1.0, -0.5, 0.0])
    again = load_stack_text(dump_stack(setup))
    for t in (0.3, 1.7, 4.2):
        for name in ("tip",):
            np.testing.assert_allclose(again.target_motions[name].sample(t)[0],
                                       setup.target_motions[name].sample(t)[0])  # fmt: skip
        np.testing.assert_allclose(again.obstacle_motions["ball"].sample(t)[1],
                                   setup.obstacle_motions["ball"].sample(t)[1])  # fmt: skip


def test_motions_sample_positions_and_velocities():
    loop = Waypoints(np.array([0.0, 1.0, 2.0]), np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.0]]), True)
    np.testing.assert_allclose(loop.sample(2.5)[0], [0.5, 0.0, 0.0])  # period 2 s
    np.testing.assert_allclose(loop.sample(1.5), [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0]])
    still = Fixed(np.array([1.0, 2.0, 3.0]))
    assert not still.moving and still.sample(9.0)[0].tolist() == [1.0, 2.0, 3.0]
    circle = Periodic(np.zeros(3), np.array([0.1, 0.1, 0.0]), 1.0, np.array([math.pi / 2, 0, 0]))
    p, v = circle.sample(0.25)
    np.testing.assert_allclose(p, [0.0, 0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(v, [-0.2 * math.pi, 0.0, 0.0], atol=1e-15)


# ------------------------------------------------------------------ malformed files
BASE = {
    "hqp_stack": 1,
    "robot": {"preset": "panda"},
    "obstacles": {"ball": {"shape": "sphere", "radius": 0.05, "position": [0.5, 0.2, 0.5]}},
    "tasks": {
        "joint limits": {"type": "joint_limit"},
        "avoid": {"type": "obstacle_limit", "obstacles": ["ball"]},
        "tracking": {
            "type": "frame", "frame": "panda_hand_tcp", "target": {"position": [0.4, 0.0, 0.5]},
        },
        "posture": {"type": "posture", "gain": 0.5},
    },
    "stack": "avoid / tracking / (0.1 * posture) << 'joint limits'",
    "presets": {"swap": "tracking / avoid / posture << 'joint limits'"},
    "controller": {"backend": "hqp", "dt": 0.01},
}  # fmt: skip


def _set(doc, path, value):
    *parents, last = path
    node = doc
    for key in parents:
        node = node[key]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return doc


_DELETE = object()


def test_the_base_of_the_malformed_files_loads():
    setup = load_stack_text(yaml.safe_dump(BASE))
    assert str(setup.stack) == "avoid / tracking / (0.1 * posture) << 'joint limits'"


@pytest.mark.parametrize(
    "path, value, key, message",
    [
        (("robot",), _DELETE, "robot", "missing: a stack file needs the key 'robot'"),
        (("tasks",), _DELETE, "tasks", "missing: a stack file needs the key 'tasks'"),
        (("stack",), _DELETE, "stack", "missing: a stack file needs the key 'stack'"),
        (("stak",), "x", "stak", "unknown key (did you mean 'stack'?)"),
        (("hqp_stack",), 2, "hqp_stack", "expected the format version 1, got 2"),
        (("robot", "preset"), "pnda", "robot.preset", "expected one of planar, panda"),
        (("robot", "urdf"), "arm.urdf", "robot", "expected one of the keys preset"),
        (("robot", "options"), {"spacing": 1.0}, "robot.options",
         "robot 'panda' does not take option(s) spacing"),
        (("robot", "q0"), [0.0, 1.0], "robot.q0", "expected 7 numbers (nq of panda)"),
        (("tasks", "tracking", "type"), "frme", "tasks.tracking.type",
         "expected one of frame, relative_frame, com, posture, joint_range, manipulability, "
         "joint_limit, obstacle_limit, self_collision, support_polygon, got 'frme' "
         "(did you mean 'frame'?)"),
        (("tasks", "tracking", "type"), _DELETE, "tasks.tracking.type",
         "missing: expected one of frame"),
        (("tasks", "tracking", "frame"), "panda_hnd_tcp", "tasks.tracking.frame",
         "expected a frame of panda: panda has no frame 'panda_hnd_tcp'"),
        (("tasks", "tracking", "frame"), _DELETE, "tasks.tracking.frame",
         "missing: a frame entry needs a frame"),
        (("tasks", "tracking", "frame"), "$hand_frames[3]", "tasks.tracking.frame",
         "expected an index below 1"),
        (("tasks", "tracking", "target", "position"), [0.4, 0.0], "tasks.tracking.target.position",
         "expected a list of 3 numbers (m), got [0.4, 0.0]"),
        (("tasks", "tracking", "target", "position"), [0.4, "x", 0.1],
         "tasks.tracking.target.position",
         "expected a list of 3 numbers (m)"),
        (("tasks", "tracking", "target", "rotation"), [[1, 0, 0], [0, 1, 0], [0, 0, 2]],
         "tasks.tracking.target.rotation", "expected a rotation matrix"),
        (("tasks", "tracking", "target", "rotation"), [[1, 0, 0], [0, 1, 0]],
         "tasks.tracking.target.rotation", "expected a 3 x 3 list of lists of numbers"),
        (("tasks", "tracking", "target"), {"rotation": "start", "rpy": [0, 0, 0]},
         "tasks.tracking.target",
         "expected one of rotation, rpy, quaternion, got rotation, rpy"),
        (("tasks", "tracking", "mask"), [True, False], "tasks.tracking.mask",
         "expected 6 booleans for mode 'pose'"),
        (("tasks", "tracking", "mode"), "poses", "tasks.tracking.mode", "(did you mean 'pose'?)"),
        (("tasks", "tracking", "gain"), -1, "tasks.tracking.gain",
         "expected a gain > 0 (1/s), got -1"),
        (("tasks", "tracking", "gian"), 1, "tasks.tracking.gian",
         "unknown key (did you mean 'gain'?)"),
        (("tasks", "posture", "target"), [0.0] * 6, "tasks.posture.target",
         "expected a list of 7 numbers (nq = 7), or start"),
        (("tasks", "avoid", "obstacles"), ["bal"], "tasks.avoid.obstacles[0]",
         "expected an obstacle of the file (ball), got 'bal'"),
        (("tasks", "avoid", "d_safe"), 0.5, "tasks.avoid", "need 0 ≤ d_safe < d_influence"),
        (("tasks", "avoid", "bodies"), ["hand"], "tasks.avoid.bodies[0]",
         "expected a collision body"),
        (("tasks", "limits 2"), {"type": "joint_limit"}, "tasks['limits 2']",
         "defined but not in the stack"),
        (("obstacles", "ball", "shape"), "cube", "obstacles.ball.shape",
         "expected one of sphere, box, capsule, got 'cube'"),
        (("obstacles", "ball", "radius"), -0.1, "obstacles.ball.radius",
         "expected a radius > 0 (m)"),
        (("obstacles", "ball", "radius"), _DELETE, "obstacles.ball.radius",
         "missing: a sphere obstacle needs the key 'radius'"),
        (("obstacles", "ball", "motion"),
         {"type": "waypoints", "times": [0, 0], "positions": [[0, 0, 0], [1, 0, 0]]},
         "obstacles.ball.motion.times", "expected times ≥ 0 (s), strictly increasing"),
        (("obstacles", "ball", "motion"), {"type": "orbit"}, "obstacles.ball.motion.type",
         "expected one of fixed, waypoints, periodic"),
        (("stack",), "avoid / trackin / posture << 'joint limits'", "stack",
         "no task named 'trackin' (did you mean 'tracking'?)"),
        (("stack",), "avoid / tracking / (-0.1 * posture) << 'joint limits'", "stack",
         "-0.1 * posture: a weight must be finite and > 0"),
        (("stack",), "avoid / tracking / 0.1 * posture << 'joint limits'", "stack",
         "/ 0.1: `/` puts a task above another, not a number; to weight a task inside a level "
         "write a / (w * b)"),
        (("stack",), "avoid / tracking / posture / tracking << 'joint limits'", "stack",
         "the task 'tracking' appears twice"),
        (("stack",), "avoid / (tracking % [6]) / posture << 'joint limits'", "stack",
         "row 6 is out of range; 'tracking' has 6 rows"),
        (("stack",), "avoid / tracking / posture << posture", "stack",
         "'posture' is a PostureTask (a goal), not an hqp.tasks.Limit"),
        (("stack",), "avoid / (tracking / posture", "stack", "invalid syntax at column"),
        (("stack",), [["joint limits"], ["avoid"], [3], ["posture"]], "stack[2][0]",
         "expected an entry name or expression (a string), got 3"),
        (("stack",), [], "stack", "expected a list of at least 1 of levels"),
        (("presets", "swap"), [["tracking"], ["avoid"]], "presets.swap",
         "expected every entry of the stack once"),
        (("presets", "swap"), "tracking / avoid / (0.5 * posture) << 'joint limits'",
         "presets.swap",
         "weights and row subsets belong in the stack"),
        (("default_preset",), "swap", "default_preset",
         "expected a preset whose order is the stack's"),
        (("default_preset",), "swp", "default_preset", "expected one of swap, got 'swp'"),
        (("inactive",), ["postur"], "inactive[0]", "no task named 'postur'"),
        (("controller", "backend"), "qp", "controller.backend", "unknown backend 'qp'"),
        (("controller", "damping"), -1.0, "controller.damping", "damping must be"),
        (("controller", "solver"), "osqp_", "controller.solver", "osqp_"),
        (("controller", "dt"), 0, "controller.dt", "expected a control period > 0 (s), got 0"),
        (("controller", "rate"), 100, "controller.rate",
         "unknown key; expected one of: dt, blend_time"),
        (("view",), {"gizmos": [{"task": "posture"}]}, "view.gizmos[0].task",
         "expected one of tracking, got 'posture'"),
    ],
)  # fmt: skip
def test_a_malformed_file_names_the_file_the_key_and_what_was_expected(path, value, key, message):
    doc = _set(copy.deepcopy(BASE), path, value)
    if path == ("robot", "urdf"):
        doc["robot"]["urdf"] = value  # with the preset: both given
    with pytest.raises(StackFileError) as info:
        load_stack_text(yaml.safe_dump(doc, sort_keys=False), file="bad.yaml")
    error = info.value
    assert isinstance(error, InvalidStackFileError) and isinstance(error, ValueError)
    assert (error.file, error.key) == ("bad.yaml", key), str(error)
    assert str(error).startswith(f"bad.yaml: {key}: ")
    assert message in str(error), str(error)


@pytest.mark.parametrize(
    "text, message",
    [
        ("hqp_stack: 1\nrobot: {preset: panda}\nrobot: {preset: planar}\n",
         "bad.yaml: expected valid YAML at line 3, column 1: key 'robot' appears twice"),
        ("hqp_stack: 1\nrobot: [preset: panda\n", "bad.yaml: expected valid YAML at line"),
        ("- 1\n- 2\n", "bad.yaml: expected a stack file (keys: hqp_stack, robot, tasks, stack"),
    ],
)  # fmt: skip
def test_a_file_that_is_not_a_yaml_mapping_says_so(text, message):
    with pytest.raises(StackFileError) as info:
        load_stack_text(text, file="bad.yaml")
    assert str(info.value).startswith(message), str(info.value)


def test_a_missing_file_and_a_missing_urdf_are_errors_of_the_file(tmp_path):
    with pytest.raises(StackFileError, match=r"nowhere\.yaml: expected a readable file"):
        load_stack(tmp_path / "nowhere.yaml")
    doc = copy.deepcopy(BASE)
    doc["robot"] = {"urdf": "arm.urdf"}
    (tmp_path / "arm.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(
        StackFileError, match=r"arm\.yaml: robot\.urdf: expected an existing URDF file"
    ):
        load_stack(tmp_path / "arm.yaml")


def test_a_file_failing_late_leaves_the_tasks_it_shares_nothing_half_built():
    # The obstacles and tasks of a file are its own: a failure after they are built
    # (here: the controller options) returns nothing, and loading again starts clean.
    doc = _set(copy.deepcopy(BASE), ("controller", "obstacle_formula"), "exact")
    with pytest.raises(StackFileError, match=r"controller\.obstacle_formula: obstacle_formula app"):
        load_stack_text(yaml.safe_dump(doc), file="bad.yaml")
    setup = load_stack_text(yaml.safe_dump(BASE))
    assert setup.stack.task("avoid").obstacles[0] is setup.obstacles["ball"]


def test_a_viewer_finds_the_gizmo_targets_and_the_entries_it_drives(loaded):
    setup = loaded["dual_arm"]
    [(gizmo, task, initial)] = setup.gizmo_targets()
    assert (gizmo.task, gizmo.label, task.name) == ("master", "master target", "master")
    assert task is setup.entries["master"] and _same_pose(initial, setup.targets["master"])
    assert [t.name for t in setup.entries_of_type(T.PostureTask)] == ["posture"]
    assert [t.name for t in setup.entries_of_type(T.RelativeFrameTask)] == ["slave"]
    assert setup.view.extra["ghost"] == {"order": "tracking over collision"}
