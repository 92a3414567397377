"""The interactive demo: a viser page wired to a scene, a controller and a fixed-rate loop.

Threads and who touches what:

* The **control thread** (:class:`~hqp.demos.loop.FixedRateLoop`, 100 Hz by
  default) owns the robot, the tasks, the stack and the controller. Each
  tick it applies the queued commands, steps the controller, sends the
  poses that changed, and every ~0.1 s the readouts. It never waits for a
  browser: viser queues outgoing messages.
* **GUI callbacks** (viser's event loop and thread pool) only put commands
  on a :class:`~hqp.demos.loop.CommandQueue`; a command is applied at the
  start of the next tick. Gizmo drags and sliders are keyed, so only the
  latest value of each is pending.
* A **scene switch** takes the tick lock, so it never runs during a tick.

Every tab shares the server-level scene and GUI, hence sees the same robot.
"""

from __future__ import annotations

import math
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Hashable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

import hqp
from hqp._checks import in_interval, positive
from hqp.control import DEFAULT_CONTROL_DAMPING, Controller, StepResult
from hqp.errors import InvalidOptionError
from hqp.robots import Robot, Sphere

from .loop import CommandQueue, FixedRateLoop, LoopSnapshot, LoopStats
from .scenes import DEFAULT_SCENE, SCENES, Scene, interpolate_gap, make_scene
from .view import (
    DANGER,
    OBSTACLE,
    SAFE,
    TARGET_OK,
    TARGET_WARNING,
    DistanceSegments,
    RobotView,
    wxyz,
)

#: Obstacle formulation labels (panel) -> ``Controller(obstacle_formula=...)``.
FORMULATIONS: dict[str, str | None] = {
    "stacked levels": None,
    "exact": "exact",
    "redefined space": "redefined",
    "approximate": "approximate",
    "task-priority transition": "transition",
}
_FORMULA_LABEL = {v: k for k, v in FORMULATIONS.items()}

ROOT = "/hqp"
UP, DOWN = "▲ up", "▼ down"
STEP, RESET = "Step one tick", "Reset"
ADD_OBSTACLE, REMOVE_OBSTACLE = "Add obstacle", "Remove obstacle"
ALPHA_LABEL = "α (successive)"  # noqa: RUF001 - the lecture's symbol
ALPHA_HINT = "q̇ = J⁺ẋ + (I − αJ⁺J)φ̇"  # noqa: RUF001
READOUT_WIDTH = 360
VIEW_SHIFT_DEG = 21.0  # atan(200 px / 521 px): 200 px left of centre at fov 75°, 800 px high
_PLOT_COLORS = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
)  # fmt: skip


@dataclass
class TargetHandles:
    """A gizmo driving a frame task's target, and the marker that turns orange."""

    gizmo: Any
    marker: Any
    label: Any
    text: str
    warning: bool = False


@dataclass
class ObstacleHandles:
    """One draggable obstacle: the library object, its gizmo and the sphere drawn."""

    obstacle: Sphere
    gizmo: Any
    sphere: Any


@dataclass
class Panel:
    """The GUI handles of the current scene (tests drive the app through them).

    Attributes:
        scene: Scene dropdown (kept across scene switches).
        backend, formula, solver: Solver dropdowns.
        presets: Button group, one button per preset order.
        rows: One button group (▲ up / ▼ down) per task; row ``i`` shows the
            task at position ``i`` of the current order (its label).
        sliders: Parameter sliders by key: ``"tracking gain"``, ``"posture gain"``,
            ``"obstacle gain"``, ``"d_safe"``, ``"d_influence"``, ``"gap"`` (dual arm),
            ``"margin"`` (humanoid), ``"alpha"``, ``"d_m"``, ``"n"``, ``"damping"``,
            ``"priority ratio"``, ``"rate"``, ``"blend time"``.
        pause, animate: Checkboxes.
        actions: Button group "Step one tick" / "Reset".
        obstacle_buttons: Button group "Add obstacle" / "Remove obstacle" (or None).
        status, order: Markdown readouts.
        plots: uPlot handles: ``"errors"``, ``"distance"``, ``"solve"``, ``"rate"``.
        folders: Containers removed on a scene switch.
    """

    scene: Any
    backend: Any = None
    formula: Any = None
    solver: Any = None
    presets: Any = None
    rows: list[Any] = field(default_factory=list)
    sliders: dict[str, Any] = field(default_factory=dict)
    pause: Any = None
    actions: Any = None
    animate: Any = None
    obstacle_buttons: Any = None
    status: Any = None
    order: Any = None
    plots: dict[str, Any] = field(default_factory=dict)
    folders: list[Any] = field(default_factory=list)


@dataclass
class _Sample:
    t: float
    errors: dict[str, float]
    min_distance: float
    d_safe: float
    solve_ms: float
    tick_ms: float
    rate_hz: float


class App:
    """The demo application. Build it with :func:`build_app`.

    Attributes:
        server: The viser server.
        scene: The current :class:`~hqp.demos.scenes.Scene`.
        controller: The :class:`~hqp.control.Controller` of the scene.
        panel: GUI handles (:class:`Panel`).
        targets: Gizmo handles of ``scene.targets`` (same order).
        obstacles: Draggable obstacles (:class:`ObstacleHandles`).
        stats: Loop timing (:class:`~hqp.demos.loop.LoopStats`).
        last: The last :class:`~hqp.control.StepResult` (``None`` before the first step).
    """

    def __init__(
        self,
        server: Any,
        scene: str = DEFAULT_SCENE,
        *,
        rate: float = 100.0,
        readout_hz: float = 10.0,
        history: float = 20.0,
        scene_options: dict[str, dict[str, Any]] | None = None,
        options: dict[str, Any] | None = None,
        animate: bool = False,
        light_rendering: bool = True,
    ) -> None:
        self.server = server
        self.commands = CommandQueue()
        self.stats = LoopStats()
        self.rate = _check_rate(rate)
        self.stats.target_hz = self.rate
        self.readout_period = 1.0 / readout_hz
        self._history: deque[_Sample] = deque(maxlen=max(2, int(history * readout_hz)))
        self._scene_options = dict(scene_options or {})
        self._initial_options = dict(options or {})
        self._initial_animate = animate
        self._tick_lock = threading.RLock()
        self._generation = 0
        self._loop: FixedRateLoop | None = None
        self.errors: deque[str] = deque(maxlen=5)
        self.last: StepResult | None = None
        self.ticks = 0

        server.gui.configure_theme(control_width="large", show_share_button=False)
        self._root = server.scene.add_frame(ROOT, show_axes=False)
        self._scene_dropdown = server.gui.add_dropdown(
            "Scene", options=tuple(SCENES), initial_value=scene, order=0.0,
            hint="Switch robot and tasks; every open tab follows.",
        )  # fmt: skip
        self._scene_dropdown.on_update(self._on_scene_dropdown)
        self._readout_panel = server.gui.add_panel()
        self._readout_panel.dock_left()
        self._readout_panel.set_width(READOUT_WIDTH)
        self._readout_tab = self._readout_panel.add_tab("Readouts")
        self._light_node: Any = None
        self._light_checkbox = server.gui.add_checkbox(
            "Light rendering", light_rendering, order=0.5,
            hint="No environment map and no shadows. Untick for the nicer look if your "
            "browser has a GPU (software WebGL draws it about 3x slower).",
        )  # fmt: skip
        self._light_checkbox.on_update(
            lambda _e: self.set_light_rendering(self._light_checkbox.value)
        )
        self.set_light_rendering(light_rendering)
        self.scene: Scene
        self._build(scene)

    # ================================================================ public API
    @property
    def q(self) -> np.ndarray:
        """Current configuration (a copy)."""
        return np.array(self._q)

    @property
    def paused(self) -> bool:
        """Whether the controller is paused (commands still apply)."""
        return self._paused

    def state(self):
        """A fresh :class:`hqp.robots.RobotState` at the current configuration.

        Built on a private clone of the robot, so it is safe from any thread and
        stays valid while the control thread runs.
        """
        robot = self.scene.robot.clone()
        return robot.state(self.q)

    def start(self) -> None:
        """Start the control thread (idempotent)."""
        if self._loop is None or not self._loop.running:
            self._loop = FixedRateLoop(self.tick, lambda: self.rate, on_error=self._report)
            self._loop.start()

    def stop(self) -> None:
        """Stop the control thread (the server keeps running; stop it yourself)."""
        if self._loop is not None:
            self._loop.stop()
            self._loop = None

    @property
    def running(self) -> bool:
        """Whether the control thread runs."""
        return self._loop is not None and self._loop.running

    def snapshot(self) -> LoopSnapshot:
        """Loop rate and tick-time percentiles now."""
        return self.stats.snapshot()

    def tick(self) -> StepResult | None:
        """One control tick: commands, controller step (unless paused), scene, readouts.

        Called by the control thread; call it directly when the app was built
        with ``start_loop=False``. Returns the step's result, or ``None`` when paused.
        """
        with self._tick_lock:
            start = time.perf_counter()
            for command in self.commands.drain():
                try:
                    command()
                except Exception as error:  # a bad option must not stop the loop
                    self._report(error)
            result = None
            if not self._paused or self._step_once:
                self._step_once = False
                if self._animate:
                    self._animate_target()
                result = self.controller.step(self._q)
                self._q = result.q
                self.last = result
                self.ticks += 1
                self._sim_time += self.controller.dt
                self._watch_reach(result)
            self._draw()
            if start - self._last_readout >= self.readout_period:
                self._last_readout = start
                self._readouts()
            self.stats.record(start, time.perf_counter() - start, 1.0 / self.rate)
            return result

    @property
    def light_rendering(self) -> bool:
        """Whether the page is drawn without environment map and shadows."""
        return self._light_node is not None

    def set_light_rendering(self, light: bool) -> None:
        """Draw without environment map and shadows (cheap, the default), or with them."""
        scene = self.server.scene
        if light and self._light_node is None:
            scene.configure_environment_map(None)
            scene.configure_default_lights(True, cast_shadow=False)
            self._light_node = scene.add_light_hemisphere(
                "/hqp_light", sky_color=(255, 255, 255), ground_color=(120, 120, 130),
                intensity=2.0,
            )  # fmt: skip
        elif not light and self._light_node is not None:
            self._light_node.remove()
            self._light_node = None
            scene.configure_environment_map()
            scene.configure_default_lights(True, cast_shadow=True)
        if self._light_checkbox.value != light:
            self._light_checkbox.value = light

    def switch_scene(self, name: str) -> None:
        """Replace the scene (robot, tasks, panel, scene nodes); the loop keeps running."""
        if name not in SCENES:
            raise InvalidOptionError(f"unknown scene {name!r}; choose one of {list(SCENES)}")
        with self._tick_lock:
            if name == self.scene.name:
                return
            self._teardown()
            self._build(name)
            if self._scene_dropdown.value != name:
                self._scene_dropdown.value = name

    # ================================================================ building
    def _build(self, name: str) -> None:
        self._generation += 1
        self.commands.drain()
        scene = make_scene(name, **self._scene_options.get(name, {}))
        self.scene = scene
        self._q = np.array(scene.q0)
        self._paused = False
        self._step_once = False
        self._animate = self._initial_animate
        self._sim_time = 0.0
        self._reach: deque[tuple[float, float]] = deque()
        self._obstacle_count = len(scene.obstacles)
        self._history.clear()
        self._t0 = time.perf_counter()
        self._last_readout = -math.inf
        self.last = None
        self.ticks = 0
        self.stats.reset()

        self._anim_t = 0.0
        self._initial_obstacles = [ob.position for ob in scene.obstacles]
        if scene.default_preset:
            scene.stack.reorder(scene.presets[scene.default_preset])
        options = {**scene.options, **self._initial_options}
        self._blend_time = 0.3
        self.controller = Controller(
            scene.robot, scene.stack, dt=1.0 / self.rate, blend_time=self._blend_time, **options
        )

        # ------------------------------------------------------------ scene nodes
        server = self.server
        self._scene_root = server.scene.add_frame(f"{ROOT}/{name}", show_axes=False)
        base = f"{ROOT}/{name}"
        server.scene.add_grid(
            f"{base}/grid", width=4.0, height=4.0, cell_size=0.1, section_size=0.5,
            position=(0.0, 0.0, -0.001),
        )  # fmt: skip
        self._view_robot: Robot = scene.robot.clone()
        self.view = RobotView(server, scene.robot, f"{base}/robot")
        self.segments = DistanceSegments(server, f"{base}/closest_points")
        self.targets = [self._add_target(base, i, t) for i, t in enumerate(scene.targets)]
        self.obstacles = [self._add_obstacle_nodes(base, ob) for ob in scene.obstacles]
        self._support_nodes = self._add_support_nodes(base) if scene.support else None
        position, look_at, up = _initial_view(*scene.camera)
        server.initial_camera.position = tuple(position)
        server.initial_camera.look_at = tuple(look_at)
        server.initial_camera.up = tuple(up)
        for client in server.get_clients().values():
            client.camera.up_direction = tuple(up)
            client.camera.position = tuple(position)
            client.camera.look_at = tuple(look_at)

        self.panel = self._build_panel()
        self._relabel_rows()
        self._sync_enabled()
        self._draw()
        self._readouts()

    def _teardown(self) -> None:
        self.commands.drain()
        for folder in self.panel.folders:
            folder.remove()
        self._scene_root.remove()

    def _add_target(self, base: str, index: int, target) -> TargetHandles:
        M = target.initial
        gizmo = self.server.scene.add_transform_controls(
            f"{base}/target_{index}",
            scale=target.scale,
            disable_rotations=not target.rotations,
            active_axes=(True, True, False) if target.planar else (True, True, True),
            # depth_test=False would draw the gizmo through the hand, but makes the
            # viser client re-render slowly every few frames (400 ms under SwiftShader).
            position=tuple(M.translation),
            wxyz=tuple(wxyz(M.rotation)),
        )
        marker = self.server.scene.add_icosphere(
            f"{base}/target_{index}/marker", radius=0.03, color=TARGET_OK, opacity=0.9
        )
        label = self.server.scene.add_label(f"{base}/target_{index}/label", target.label)

        async def on_update(event) -> None:  # ordered: runs on viser's event loop
            pose = (tuple(event.target.position), tuple(event.target.wxyz))
            self._put(lambda: self._set_target(index, *pose), key=("target", index))

        gizmo.on_update(on_update)
        return TargetHandles(gizmo, marker, label, target.label)

    def _add_obstacle_nodes(self, base: str, obstacle: Sphere) -> ObstacleHandles:
        key = obstacle.name.replace(" ", "_")
        gizmo = self.server.scene.add_transform_controls(
            f"{base}/obstacles/{key}",
            scale=max(0.15, 2.2 * obstacle.bounding_radius),
            disable_rotations=True,
            active_axes=(True, True, False) if self.scene.planar else (True, True, True),
            position=tuple(obstacle.position),
        )
        sphere = self.server.scene.add_icosphere(
            f"{base}/obstacles/{key}/sphere",
            radius=obstacle.bounding_radius,
            color=OBSTACLE,
            opacity=0.85,
        )

        async def on_update(event) -> None:
            position = tuple(event.target.position)
            self._put(lambda: self._move_obstacle(obstacle, position), key=("obstacle", key))

        gizmo.on_update(on_update)
        return ObstacleHandles(obstacle, gizmo, sphere)

    def _add_support_nodes(self, base: str) -> dict[str, Any]:
        V = self.scene.support.vertices
        loop = np.stack([V, np.roll(V, -1, axis=0)], axis=1)
        points = np.concatenate([loop, np.full((len(V), 2, 1), 0.002)], axis=2)
        scene = self.server.scene
        return {
            "polygon": scene.add_line_segments(
                f"{base}/support_polygon", points=points, colors=(40, 120, 220), thickness=0.006
            ),
            "com": scene.add_icosphere(f"{base}/com", radius=0.025, color=tuple(SAFE)),
            "com_ground": scene.add_icosphere(
                f"{base}/com_ground", radius=0.018, color=tuple(SAFE)
            ),
        }

    # ---------------------------------------------------------------- the panel
    def _build_panel(self) -> Panel:
        gui = self.server.gui
        scene = self.scene
        panel = Panel(scene=self._scene_dropdown)
        g = self._generation

        def keyed(handle: Any, apply: Callable[[Any], None]) -> None:
            # Read the handle's value when the command runs: thread-pool callbacks may
            # run out of order, the handle always holds the latest value.
            def callback(_event: Any) -> None:
                self._put(lambda: apply(handle.value), key=("gui", id(handle)), generation=g)

            handle.on_update(callback)

        # ------------------------------------------------------------- scene
        top = gui.add_folder(scene.title, order=1.0)
        panel.folders.append(top)
        with top:
            gui.add_markdown(scene.description)
            panel.pause = gui.add_checkbox("Pause", False, hint="Freeze the controller.")
            keyed(panel.pause, self._set_paused)
            panel.actions = gui.add_button_group("Run", options=(STEP, RESET))
            panel.actions.on_click(
                lambda _e: self._put(
                    self._request_step if panel.actions.value == STEP else self._reset,
                    generation=g,
                )
            )
            panel.animate = gui.add_checkbox(
                "Animate target", self._animate, hint="Move the target on a circle."
            )
            keyed(panel.animate, self._set_animate)
            if scene.obstacle_task is not None:
                panel.obstacle_buttons = gui.add_button_group(
                    "Obstacles", options=(ADD_OBSTACLE, REMOVE_OBSTACLE)
                )
                panel.obstacle_buttons.on_click(
                    lambda _e: self._put(
                        self._add_obstacle
                        if panel.obstacle_buttons.value == ADD_OBSTACLE
                        else self._remove_obstacle,
                        generation=g,
                    )
                )

        # ------------------------------------------------------------ solver
        solver = gui.add_folder("Solver", order=2.0)
        panel.folders.append(solver)
        options = self.controller.options
        with solver:
            panel.backend = gui.add_dropdown(
                "Backend", options=hqp.BACKENDS, initial_value=options.backend,
                hint="hqp: strict QP cascade; the others: the lecture's projector methods.",
            )  # fmt: skip
            keyed(panel.backend, self._set_backend)
            panel.formula = gui.add_dropdown(
                "Obstacle formula", options=tuple(FORMULATIONS),
                initial_value=_FORMULA_LABEL[options.obstacle_formula],
                hint="Projector backends: stack the collision task as a level, or combine "
                "it with the primary task by one of the lecture's velocity strategies.",
            )  # fmt: skip
            keyed(panel.formula, self._set_formula)
            solvers = hqp.installed_solvers()
            panel.solver = gui.add_dropdown(
                "QP solver", options=solvers,
                initial_value=options.solver or hqp.DEFAULT_SOLVER,
                hint="QP solver of backend hqp.",
            )  # fmt: skip
            keyed(panel.solver, self._set_solver)

        # -------------------------------------------------------- priorities
        priorities = gui.add_folder("Priorities", order=3.0)
        panel.folders.append(priorities)
        with priorities:
            panel.presets = gui.add_button_group("Preset", options=tuple(scene.presets))
            panel.presets.on_click(
                lambda _e: self._put(
                    lambda label=panel.presets.value: self._apply_preset(label), generation=g
                )
            )
            for i in range(len(scene.tasks)):
                row = gui.add_button_group(f"{i + 1}", options=(UP, DOWN))

                def on_row(event: Any, i: int = i, row: Any = row) -> None:
                    name = self._row_names[i]  # the task shown on this row now
                    direction = -1 if row.value == UP else 1
                    self._put(lambda: self._move_task(name, direction), generation=g)

                row.on_click(on_row)
                panel.rows.append(row)
            panel.order = gui.add_markdown("")

        # -------------------------------------------------------- parameters
        params = gui.add_folder("Parameters", order=4.0, expand_by_default=False)
        panel.folders.append(params)
        s = panel.sliders
        with params:
            s["tracking gain"] = gui.add_slider(
                "Tracking gain", 0.1, 10.0, 0.1, float(scene.tracking[0].gain), hint="1/s"
            )
            keyed(s["tracking gain"], self._set_tracking_gain)
            if scene.posture is not None:
                s["posture gain"] = gui.add_slider(
                    "Posture gain", 0.0, 5.0, 0.05, float(scene.posture.gain)
                )
                keyed(s["posture gain"], self._set_posture_gain)
            if scene.collision_tasks:
                c = scene.collision_tasks[0]
                s["obstacle gain"] = gui.add_slider(
                    "Collision gain ξ", 0.05, 2.0, 0.05, float(c.gain), hint="m/s"
                )
                keyed(s["obstacle gain"], self._set_collision_gain)
                s["d_safe"] = gui.add_slider(
                    "Safety distance", 0.0, 0.2, 0.005, float(c.d_safe), hint="d_safe (m)"
                )
                keyed(s["d_safe"], lambda v: self._set_distances(d_safe=v))
                s["d_influence"] = gui.add_slider(
                    "Influence distance", 0.05, 0.5, 0.01, float(c.d_influence),
                    hint="Pairs closer than this get a row (m).",
                )  # fmt: skip
                keyed(s["d_influence"], lambda v: self._set_distances(d_influence=v))
            if scene.relative is not None:
                gap = float(np.linalg.norm(scene.relative_initial.translation))
                s["gap"] = gui.add_slider("Hand gap", 0.05, 0.6, 0.01, round(gap, 2), hint="m")
                keyed(s["gap"], self._set_gap)
            if scene.support is not None:
                s["margin"] = gui.add_slider(
                    "Support margin", 0.0, 0.06, 0.005, float(scene.support.margin), hint="m"
                )
                keyed(s["margin"], self._set_margin)
            s["alpha"] = gui.add_slider(
                ALPHA_LABEL, 0.0, 1.0, 0.01, 1.0 if options.alpha is None else options.alpha,
                hint=ALPHA_HINT,
            )  # fmt: skip
            keyed(s["alpha"], lambda v: self._configure(alpha=float(v)))
            s["d_m"] = gui.add_slider(
                "λ(d): d_m", 0.01, 0.5, 0.01, float(options.d_m), hint="task-priority transition"
            )
            keyed(s["d_m"], lambda v: self._configure(d_m=float(v)))
            s["n"] = gui.add_slider("λ(d): n", 1, 4, 1, int(options.n))
            keyed(s["n"], lambda v: self._configure(n=float(v)))
            damping = options.effective_damping or 0.0
            s["damping"] = gui.add_slider("Damping λ", 0.0, 0.5, 0.005, float(damping))
            keyed(s["damping"], lambda v: self._configure(damping=float(v)))
            s["priority ratio"] = gui.add_slider(
                "Priority ratio", 1.5, 100.0, 0.5, float(options.priority_ratio),
                hint="priority_dls: p_i = ratio**i",
            )  # fmt: skip
            keyed(s["priority ratio"], lambda v: self._configure(priority_ratio=float(v)))
            s["rate"] = gui.add_slider("Control rate", 10, 500, 10, int(self.rate), hint="Hz")
            keyed(s["rate"], self._set_rate)
            s["blend time"] = gui.add_slider(
                "Blend time", 0.0, 2.0, 0.05, self._blend_time, hint="s, after a switch"
            )
            keyed(s["blend time"], self._set_blend_time)

        # ---------------------------------------------------------- readouts
        # The readouts panel (docked left) lives as long as the app; a scene only
        # replaces the folder inside it.
        with self._readout_tab:
            readouts = gui.add_folder("Readouts", order=1.0)
        panel.folders.append(readouts)
        with readouts:
            panel.status = gui.add_markdown("")
            names = [t.name for t in scene.tasks]
            panel.plots["errors"] = self._plot("Task errors ‖e‖", names)
            if scene.collision_tasks:
                panel.plots["distance"] = self._plot("Smallest distance (m)", ["min", "d_safe"])
            panel.plots["solve"] = self._plot("Solve / tick time (ms)", ["solve", "tick"])
            panel.plots["rate"] = self._plot("Loop rate (Hz)", ["rate"])
        return panel

    def _plot(self, title: str, names: list[str]) -> Any:
        import viser.uplot as uplot

        series = [uplot.Series(label="t (s)")] + [
            uplot.Series(label=n, stroke=_PLOT_COLORS[i % len(_PLOT_COLORS)], width=1.5)
            for i, n in enumerate(names)
        ]
        data = tuple(np.zeros(1) for _ in range(len(names) + 1))
        return self.server.gui.add_uplot(
            data, tuple(series), title=title, aspect=2.2,
            scales={"x": uplot.Scale(time=False)},
        )  # fmt: skip

    # ================================================================ commands
    def _put(self, command: Callable[[], None], key: Hashable | None = None, generation=None):
        g = self._generation if generation is None else generation

        def guarded() -> None:
            if g == self._generation:  # dropped if the scene changed meanwhile
                command()

        self.commands.put(guarded, key=key)

    def _set_target(self, index: int, position, wxyz) -> None:
        target = self.scene.targets[index]
        p = np.array(position, float)
        if target.planar:
            p[2] = 0.0
        R = pin.Quaternion(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).normalized().matrix()
        target.task.set_target(pin.SE3(R, p))
        if index == 0:
            # A moving target leaves a steady lag (speed / gain): that is not "out of reach".
            self._reach.clear()

    def _move_obstacle(self, obstacle: Sphere, position) -> None:
        p = np.array(position, float)
        if self.scene.planar:
            p[2] = 0.0
        obstacle.position = p

    def _add_obstacle(self) -> None:
        task = self.scene.obstacle_task
        obstacle = self.scene.new_obstacle(self._obstacle_count)
        self._obstacle_count += 1
        self.obstacles.append(self._add_obstacle_nodes(f"{ROOT}/{self.scene.name}", obstacle))
        task.set_obstacles([h.obstacle for h in self.obstacles])

    def _remove_obstacle(self) -> None:
        if not self.obstacles:
            return
        handles = self.obstacles.pop()
        self.scene.obstacle_task.set_obstacles([h.obstacle for h in self.obstacles])
        handles.gizmo.remove()

    def _set_backend(self, backend: str) -> None:
        formula = FORMULATIONS[self.panel.formula.value]
        self.controller.configure(
            backend=backend, obstacle_formula=None if backend == "hqp" else formula
        )
        self._sync_enabled()

    def _set_formula(self, label: str) -> None:
        if self.controller.options.backend != "hqp":
            self.controller.configure(obstacle_formula=FORMULATIONS[label])
        self._sync_enabled()

    def _set_solver(self, solver: str) -> None:
        self.controller.configure(solver=solver)

    def _configure(self, **changes: Any) -> None:
        self.controller.configure(**changes)

    def _apply_preset(self, label: str) -> None:
        self.scene.stack.reorder(self.scene.presets[label])
        self._relabel_rows()

    def _move_task(self, name: str, direction: int) -> None:
        self.scene.stack.move(name, direction)
        self._relabel_rows()

    def _set_tracking_gain(self, gain: float) -> None:
        for task in self.scene.tracking:
            task.gain = positive(gain, "tracking gain")

    def _set_posture_gain(self, gain: float) -> None:
        # A zero posture gain is allowed in the panel: it switches the posture off.
        self.scene.posture.gain = max(float(gain), 1e-9)

    def _set_collision_gain(self, gain: float) -> None:
        for task in self.scene.collision_tasks:
            task.gain = positive(gain, "collision gain")

    def _set_distances(self, *, d_safe: float | None = None, d_influence: float | None = None):
        for task in self.scene.collision_tasks:
            ds = task.d_safe if d_safe is None else float(d_safe)
            di = task.d_influence if d_influence is None else float(d_influence)
            di = max(di, ds + 0.01)  # keep d_safe < d_influence whichever slider moved
            task.set_distances(d_safe=ds, d_influence=di)

    def _set_gap(self, gap: float) -> None:
        self.scene.relative.set_target(interpolate_gap(self.scene.relative_initial, float(gap)))

    def _set_margin(self, margin: float) -> None:
        self.scene.support.margin = max(0.0, float(margin))

    def _set_rate(self, rate: float) -> None:
        self.rate = _check_rate(rate)
        self.stats.target_hz = self.rate
        self.stats.reset()
        self._rebuild_controller()

    def _set_blend_time(self, blend_time: float) -> None:
        self._blend_time = max(0.0, float(blend_time))
        self._rebuild_controller()

    def _rebuild_controller(self) -> None:
        options = asdict(self.controller.options)
        self.controller = Controller(
            self.scene.robot, self.scene.stack, dt=1.0 / self.rate,
            blend_time=self._blend_time, **options,
        )  # fmt: skip

    def _set_paused(self, paused: bool) -> None:
        self._paused = bool(paused)

    def _request_step(self) -> None:
        self._step_once = True

    def _set_animate(self, on: bool) -> None:
        self._animate = bool(on)
        self._anim_t = 0.0

    def _reset(self) -> None:
        scene = self.scene
        self._q = np.array(scene.q0)
        for target, handles in zip(scene.targets, self.targets, strict=True):
            target.task.set_target(target.initial)
            handles.gizmo.position = tuple(target.initial.translation)
            handles.gizmo.wxyz = tuple(wxyz(target.initial.rotation))
        for i, handles in enumerate(self.obstacles):
            if i < len(self._initial_obstacles):
                p = self._initial_obstacles[i]
            else:
                p = scene.spawn[i % len(scene.spawn)]
            handles.obstacle.position = p
            handles.gizmo.position = tuple(p)
        self._reach.clear()
        self._sim_time = 0.0
        self._anim_t = 0.0
        self._rebuild_controller()

    # ================================================================ per tick
    def _animate_target(self) -> None:
        """Move target 0 on a circle of 0.12 m around its initial position (8 s period)."""
        target = self.scene.targets[0]
        self._anim_t += self.controller.dt
        phase = 2.0 * math.pi * self._anim_t / 8.0
        centre = np.array(target.initial.translation)
        if target.planar:
            offset = np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])
        else:
            offset = np.array([0.0, math.sin(phase), 1.0 - math.cos(phase)])
        p = centre + 0.12 * offset * (2.0 if target.planar else 1.0)
        M = pin.SE3(target.task.target.rotation, p)
        target.task.set_target(M)
        self._reach.clear()  # see _set_target: no warning while the target moves
        self.targets[0].gizmo.position = tuple(p)

    def _watch_reach(self, result: StepResult) -> None:
        """Target 0 turns orange when its error stays above tolerance and stops shrinking.

        The 0.5 s window restarts whenever the target moves, so only a target held
        still can be flagged: while it is dragged or animated, the error is tracking lag.
        """
        task = self.scene.targets[0].task
        error = result.errors.get(task.name, 0.0)
        t = self._sim_time
        self._reach.append((t, error))
        window = 0.5
        while self._reach and self._reach[0][0] < t - window:
            self._reach.popleft()
        oldest_t, oldest = self._reach[0]
        stalled = t - oldest_t >= 0.9 * window and (oldest - error) < max(0.05 * oldest, 1e-4)
        warning = error > self.scene.reach_tolerance and stalled
        handles = self.targets[0]
        if warning != handles.warning:
            handles.warning = warning
            handles.marker.color = TARGET_WARNING if warning else TARGET_OK
            handles.label.text = f"{handles.text} ⚠ not reached" if warning else handles.text

    @property
    def target_warning(self) -> bool:
        """True while target 0 is shown in the warning colour (out of reach or blocked)."""
        return self.targets[0].warning

    def _draw(self) -> None:
        """Send what changed: robot poses, closest-point segments, CoM marker."""
        state = self._view_robot.state(self._q)
        with self.server.atomic():
            self.view.update(state)
            pairs = []
            for task in self.scene.collision_tasks:
                pairs += [(p, task.d_safe, task.d_influence) for p in task.pairs(state)]
            self.segments.update(pairs)
            if self._support_nodes is not None:
                com = state.com
                outside = self.scene.support.violation(state) > 0.0
                color = tuple(DANGER if outside else SAFE)
                nodes = self._support_nodes
                nodes["com"].position = tuple(com)
                nodes["com_ground"].position = (float(com[0]), float(com[1]), 0.003)
                if nodes.get("outside") != outside:
                    nodes["outside"] = outside
                    nodes["com"].color = color
                    nodes["com_ground"].color = color

    def _readouts(self) -> None:
        """Rolling plots and the status text (throttled to ``readout_hz``)."""
        snap = self.stats.snapshot()
        result = self.last
        collision = self.scene.collision_tasks
        d_safe = collision[0].d_safe if collision else 0.0
        d_cap = collision[0].d_influence if collision else 0.0
        if result is not None:
            self._history.append(
                _Sample(
                    t=time.perf_counter() - self._t0,
                    errors=dict(result.errors),
                    min_distance=min(result.min_distance, d_cap),
                    d_safe=d_safe,
                    solve_ms=result.solve_time * 1e3,
                    tick_ms=snap.tick_ms[0],
                    rate_hz=snap.rate_hz,
                )
            )
        panel = self.panel
        h = list(self._history)
        if len(h) >= 2:
            t = np.array([s.t for s in h])
            names = [task.name for task in self.scene.tasks]
            # Errors below 1e-9 are noise (and make uPlot label every tick "0").
            panel.plots["errors"].data = (
                t,
                *[_denoise(np.array([s.errors.get(n, 0.0) for s in h])) for n in names],
            )
            if "distance" in panel.plots:
                panel.plots["distance"].data = (
                    t, np.array([s.min_distance for s in h]), np.array([s.d_safe for s in h]),
                )  # fmt: skip
            panel.plots["solve"].data = (
                t, np.array([s.solve_ms for s in h]), np.array([s.tick_ms for s in h]),
            )  # fmt: skip
            panel.plots["rate"].data = (t, np.array([s.rate_hz for s in h]))
        panel.status.content = self._status_text(snap)

    def _status_text(self, snap: LoopSnapshot) -> str:
        r = self.last
        lines = [f"**Loop** {snap.describe()}"]
        if r is not None:
            options = self.controller.options
            what = options.backend
            if options.backend == "hqp":
                what += f" ({options.solver or hqp.DEFAULT_SOLVER})"
            elif options.obstacle_formula:
                what += f" + {_FORMULA_LABEL[options.obstacle_formula]}"
            blend = "" if r.blend >= 1.0 else f" · blending {100 * r.blend:.0f} %"
            lines.append(f"**Solve** {what}: {1e3 * r.solve_time:.2f} ms{blend}")
            errs = " · ".join(f"{n} {v:.3g}" for n, v in r.errors.items())
            lines.append(f"**Errors** {errs}")
            if self.scene.collision_tasks:
                d = r.min_distance
                ds = self.scene.collision_tasks[0].d_safe
                shown = "clear" if math.isinf(d) else f"{d:.3f} m"
                flag = " ⚠ below d_safe" if d < ds else ""
                lines.append(f"**Smallest distance** {shown} (d_safe {ds:.3f} m){flag}")
        if self.targets and self.targets[0].warning:
            lines.append("**Target** ⚠ not reached (out of reach or blocked)")
        if self._paused:
            lines.append("**Paused**")
        if self.errors:
            lines.append(f"**Last error** `{self.errors[-1]}`")
        return "  \n".join(lines)

    def _relabel_rows(self) -> None:
        names: list[str] = []
        labels: list[str] = []
        for level, tasks in enumerate(self.scene.stack.names()):
            for name in tasks:
                names.append(name)
                labels.append(f"{level + 1}. {name}")
        self._row_names = names
        for row, label in zip(self.panel.rows, labels, strict=True):
            row.label = label
        order = " ▸ ".join(" + ".join(level) for level in self.scene.stack.names())
        self.panel.order.content = f"Order: {order}"

    def _sync_enabled(self) -> None:
        """Grey out the controls that do not apply to the chosen backend."""
        p, o = self.panel, self.controller.options
        p.formula.disabled = o.backend == "hqp"
        p.solver.disabled = o.backend != "hqp"
        p.sliders["alpha"].disabled = o.backend != "successive"
        p.sliders["damping"].disabled = o.backend not in DEFAULT_CONTROL_DAMPING
        p.sliders["priority ratio"].disabled = o.backend != "priority_dls"
        transition = o.obstacle_formula == "transition"
        p.sliders["d_m"].disabled = not transition
        p.sliders["n"].disabled = not transition

    def _report(self, error: BaseException) -> None:
        text = f"{type(error).__name__}: {error}"
        self.errors.append(text)
        if not isinstance(error, hqp.HQPError):
            traceback.print_exception(error)

    def _on_scene_dropdown(self, event: Any) -> None:
        name = self._scene_dropdown.value
        if name != self.scene.name:
            try:
                self.switch_scene(name)
            except Exception as error:
                self._report(error)


def _initial_view(position, focus, up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera pose that shows ``focus`` left of centre, clear of the floating control panel.

    The readouts are docked left and the control panel floats over the right of
    the canvas, so the free part of a 1280-px-wide page is left of the canvas
    centre by about 20 degrees of view: turn the view direction right by that.
    """
    position, focus, up = (np.asarray(v, float) for v in (position, focus, up))
    direction = focus - position
    right = np.cross(direction, up)
    camera_up = np.cross(right, direction)  # the screen's vertical, seen from the camera
    turn = pin.AngleAxis(-math.radians(VIEW_SHIFT_DEG), camera_up / np.linalg.norm(camera_up))
    return position, position + turn.matrix() @ direction, up


def _denoise(values: np.ndarray) -> np.ndarray:
    return np.where(np.abs(values) < 1e-9, 0.0, values)


def _check_rate(rate: Any) -> float:
    return in_interval(rate, "control rate (Hz)", 1.0, 2000.0)


def build_app(
    scene: str = DEFAULT_SCENE,
    server: Any = None,
    *,
    start_loop: bool = True,
    rate: float = 100.0,
    obstacles: int | None = None,
    backend: str | None = None,
    animate: bool = False,
    light_rendering: bool = True,
) -> App:
    """Build the demo on a viser server and (by default) start its control loop.

    Args:
        scene: One of :data:`~hqp.demos.scenes.SCENES` (default ``"panda"``).
        server: A ``viser.ViserServer``; ``None`` starts one on 127.0.0.1:8080.
        start_loop: Start the control thread; ``False`` to drive :meth:`App.tick` by hand.
        rate: Control rate (Hz).
        obstacles: Initial number of obstacle spheres of the panda scene.
        backend: Initial backend (one of :data:`hqp.BACKENDS`).
        animate: Move the target on a circle from the start.
        light_rendering: Draw without environment map and shadows (the default: software
            WebGL draws it 3x faster); ``False`` for viser's environment-mapped look.

    Returns:
        The :class:`App`.
    """
    if server is None:
        import viser

        server = viser.ViserServer(host="127.0.0.1", port=8080, verbose=False)
    scene_options = {} if obstacles is None else {"panda": {"obstacles": int(obstacles)}}
    options = {} if backend is None else {"backend": backend}
    app = App(
        server, scene, rate=rate, scene_options=scene_options, options=options,
        animate=animate, light_rendering=light_rendering,
    )  # fmt: skip
    if start_loop:
        app.start()
    return app
