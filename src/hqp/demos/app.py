"""The interactive demo: a viser page wired to a scene, a controller and a fixed-rate loop.

Threads and who touches what:

* The **control thread** (:class:`~hqp.demos.loop.FixedRateLoop`, 100 Hz by
  default) owns the robot, the tasks, the stack and the controller. Each
  tick it applies the queued commands, steps the controller (and the ghost's)
  integrating the period that really passed (:class:`~hqp.demos.loop.PeriodMeter`),
  sends the poses that changed, and every ~0.1 s the readouts. It never waits
  for a browser: viser queues outgoing messages.
* **GUI callbacks** (viser's event loop and thread pool) and scripts call the
  app's public methods (:meth:`~hqp.demos.commands.Commands.set_backend`,
  :meth:`~hqp.demos.commands.Commands.set_target`, ...),
  which only put commands on a :class:`~hqp.demos.loop.CommandQueue`; a command
  is applied at the start of the next tick. Drags and sliders are keyed, so
  only the latest value of each is pending.
* A **scene switch** takes the tick lock, so it never runs during a tick.

Every tab shares the server-level scene and GUI, hence sees the same robot.
The panel is built by :mod:`hqp.demos.panel`, the readouts by
:mod:`hqp.demos.readouts`, the verdicts (met / gave way) by
:mod:`hqp.demos.verdicts`, the scene nodes by :mod:`hqp.demos.nodes` and
:mod:`hqp.demos.view`, the page script by :mod:`hqp.demos.browser`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import hqp
from hqp.control import StepResult
from hqp.errors import InvalidOptionError
from hqp.robots import Robot, RobotState, Sphere
from hqp.tasks import Stack

from . import _viser_threads, browser
from .commands import Commands, check_rate
from .drivers import TorqueDriver, VelocityDriver
from .ghost import Ghost
from .inputs import Reporter, condense_websocket_logs, limit_message_rate
from .loop import CommandQueue, FixedRateLoop, LoopSnapshot, LoopStats, PeriodMeter
from .nodes import CSpaceMap, ObstacleNodes, SupportNodes, TargetNodes, WantedPose, add_decoration
from .panel import (
    ADD_OBSTACLE,
    DOWN,
    FORMULATIONS,
    REMOVE_OBSTACLE,
    RESET,
    RESET_ALL,
    STEP,
    UP,
    Panel,
    build_panel,
    guard_input,
    relabel_rows,
    sync_enabled,
)
from .readouts import (
    History,
    Sample,
    behind_text,
    formula_note,
    method_text,
    status_html,
    status_text,
)
from .scene import Scene
from .scenes import DEFAULT_SCENE, SCENES, preload, scene_from_stack
from .verdicts import Judge, Verdict, limit_activity, task_denials
from .view import DistanceSegments, RobotVisualizer, framing

# Before any server of the demo's exists: the control loop sets viser handles from
# its own thread (see hqp.demos._viser_threads).
_viser_threads.install()

__all__ = [
    "ADD_OBSTACLE",
    "DOWN",
    "FORMULATIONS",
    "REMOVE_OBSTACLE",
    "RESET",
    "RESET_ALL",
    "STEP",
    "UP",
    "App",
    "Ghost",
    "Panel",
    "build_app",
]

logger = logging.getLogger("hqp.demos")

ROOT = "/hqp"
READOUT_WIDTH = 340


class App(Commands):
    """The demo application. Build it with :func:`build_app`.

    Attributes:
        server: The viser server.
        scene: The current :class:`~hqp.demos.scene.Scene`.
        driver: What moves the robot: a :class:`~hqp.demos.drivers.VelocityDriver`
            (``driver.controller`` is the :class:`hqp.control.Controller`) or a
            :class:`~hqp.demos.drivers.TorqueDriver`.
        panel: GUI handles (:class:`~hqp.demos.panel.Panel`).
        targets: :class:`~hqp.demos.nodes.TargetNodes` of ``scene.targets`` (same order).
        obstacles: Draggable obstacles (:class:`~hqp.demos.nodes.ObstacleNodes`).
        ghost: The :class:`Ghost`, or ``None``.
        stats: Loop timing (:class:`~hqp.demos.loop.LoopStats`).
        history: The plots' rolling history (:class:`~hqp.demos.readouts.History`).
        last: The last :class:`hqp.control.StepResult` (``None`` before the first step).
        verdicts: The last readout's :class:`~hqp.demos.verdicts.Verdict` per entry.
        errors: The last exceptions raised by commands (text), newest last.
        hotkeys: viser commands by key (``"space"``, ``"S"``, ``"R"``, ``"shift+R"``).
        draw_hz: Most scene updates per second of controller time (default 50).

    Args:
        server: A ``viser.ViserServer``.
        scene: Scene to start with.
        rate: Control rate (Hz).
        readout_hz: Readout (plots, status) rate (Hz).
        history: Seconds of history in the plots.
        scene_options: Per scene, keyword options of its builder.
        options: Controller options every scene starts with (e.g. ``backend``).
        animate: Move the target on a circle from the start.
        light_rendering: Draw without environment map and shadows.
        clock: Monotonic time (s) for the loop statistics and the measured period.
        preload_scenes: Load every scene's robot in a background thread once a
            browser connects, so that a scene switch takes well under 2 s.
        extra_scenes: More scenes (name -> builder), e.g. a stack file's.

    Attributes:
        scenes: Every scene the dropdown offers, name -> builder.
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
        clock: Callable[[], float] = time.perf_counter,
        preload_scenes: bool = True,
        extra_scenes: dict[str, Callable[..., Scene]] | None = None,
    ) -> None:
        self.scenes: dict[str, Callable[..., Scene]] = {**SCENES, **(extra_scenes or {})}
        if scene not in self.scenes:
            raise InvalidOptionError(f"unknown scene {scene!r}; choose one of {list(self.scenes)}")
        self.server = server
        self.commands = CommandQueue()
        self.stats = LoopStats()
        self._clock = clock
        self._meter = PeriodMeter(clock)
        self._initial_rate = check_rate(rate)
        self.rate = self._initial_rate
        self.stats.target_hz = self.rate
        self.readout_period = 1.0 / readout_hz
        self.history = History(seconds=history, rate=readout_hz)
        self._scene_options = dict(scene_options or {})
        self._initial_options = dict(options or {})
        self._initial_animate = animate
        self._tick_lock = threading.RLock()
        self._generation = 0
        self._loop: FixedRateLoop | None = None
        self.errors: deque[str] = deque(maxlen=5)
        self._reporter = Reporter(logger)
        condense_websocket_logs()
        limit_message_rate(server)
        self.last: StepResult | None = None
        self.ghost: Ghost | None = None
        self.verdicts: list[Verdict] = []
        self.ticks = 0
        self._written_link: str | None = None
        self.draw_hz = 50.0

        server.gui.configure_theme(control_width="medium", show_share_button=False)
        self._root = server.scene.add_frame(ROOT, show_axes=False)
        self.scene_dropdown = server.gui.add_dropdown(
            "Scene", options=tuple(self.scenes), initial_value=scene, order=0.0,
            hint="Switch robot and tasks; every open tab follows.",
        )  # fmt: skip
        guard_input(self, self.scene_dropdown, self._on_scene_dropdown)
        self._readout_panel = server.gui.add_panel()
        self._readout_panel.dock_left()
        self._readout_panel.set_width(READOUT_WIDTH)
        self.readout_tab = self._readout_panel.add_tab("Readouts")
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
        self.hotkeys = self._add_hotkeys()
        self.scene: Scene
        self._build(scene)
        self._preloading = False
        if preload_scenes:
            # When the first browser connects: a script or test without one loads only
            # the scenes it switches to.
            server.on_client_connect(lambda _client: self._start_preload())

    # ================================================================ properties
    @property
    def q(self) -> np.ndarray:
        """Current configuration (a copy)."""
        return np.array(self._q)

    @property
    def paused(self) -> bool:
        """Whether the controller is paused (commands still apply)."""
        return self._paused

    @property
    def start_camera(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(position, look_at, up)`` of a new tab (and of *Reset view*)."""
        return self._camera

    @property
    def sim_time(self) -> float:
        """Seconds of motion integrated since the scene started (pauses do not count)."""
        return self._sim_time

    @property
    def controller(self) -> Any:
        """The driver's controller (:class:`hqp.control.Controller` or ``TorqueController``)."""
        return self.driver.controller

    @property
    def animate_enabled(self) -> bool:
        """Whether the first target moves on a circle."""
        return self._animate

    @property
    def blend_time(self) -> float:
        """Blend time after a switch (s)."""
        return self._blend_time

    @property
    def target_warning(self) -> bool:
        """True while target 0 shows the warning colour (gave way or out of reach)."""
        return bool(self.targets) and self.targets[0].warning

    @property
    def running(self) -> bool:
        """Whether the control thread runs."""
        return self._loop is not None and self._loop.running

    @property
    def light_rendering(self) -> bool:
        """Whether the page is drawn without environment map and shadows."""
        return self._light_node is not None

    def state(self) -> RobotState:
        """A fresh :class:`hqp.robots.RobotState` at the current configuration.

        Built on a private clone of the robot, so it is safe from any thread and
        stays valid while the control thread runs.
        """
        return self.scene.robot.clone().state(self.q)

    def snapshot(self) -> LoopSnapshot:
        """Loop rate and tick-time percentiles now."""
        return self.stats.snapshot()

    def verdict(self, name: str) -> Verdict:
        """The last readout's verdict of entry ``name``."""
        for v in self.verdicts:
            if v.name == name:
                return v
        raise InvalidOptionError(f"no entry {name!r}; entries: {[v.name for v in self.verdicts]}")

    # ================================================================ the loop
    def start(self) -> None:
        """Start the control thread (idempotent)."""
        if self._loop is None or not self._loop.running:
            self._meter.reset()
            self._loop = FixedRateLoop(
                self.loop_tick,
                lambda: self.rate,
                on_error=self._report,
                clock=self._clock,
            )
            self._loop.start()

    def stop(self) -> None:
        """Stop the control thread (the server keeps running; stop it yourself)."""
        if self._loop is not None:
            self._loop.stop()
            self._loop = None

    def loop_tick(self) -> StepResult | None:
        """One tick integrating the time since the previous one (what the control thread runs).

        A loop that falls behind its rate (a 500 Hz setting on a slow machine)
        still moves the robot in real time: each tick integrates the period
        that really passed (clipped to 50 ms, see :class:`~hqp.demos.loop.PeriodMeter`).
        """
        return self.tick(self._meter.period(1.0 / self.rate))

    def tick(self, dt: float | None = None) -> StepResult | None:
        """One control tick: commands, a step (unless paused), the scene, the readouts.

        Called by the control thread with the measured period; call it directly when
        the app was built with ``start_loop=False``.

        Args:
            dt: Seconds to integrate (default: one nominal period, ``1 / rate``).

        Returns:
            The step's result, or ``None`` when paused.
        """
        with self._tick_lock:
            start = self._clock()
            for command in self.commands.drain():
                try:
                    command()
                except Exception as error:  # a bad option must not stop the loop
                    self._report(error)
            dt = 1.0 / self.rate if dt is None else float(dt)
            result = None
            if not self._paused or self._step_once:
                self._step_once = False
                result = self._step(dt)
            readout = start - self._last_readout >= self.readout_period
            if self._sim_time - self._drawn_at >= 1.0 / self.draw_hz or (readout and not result):
                self.draw()
            if readout:
                self._last_readout = start
                self._readouts()
            self.stats.record(start, self._clock() - start, 1.0 / self.rate)
            return result

    def _step(self, dt: float) -> StepResult:
        scene = self.scene
        if self._animate and self.targets:
            self._animate_target(dt)
        if scene.on_tick is not None:
            scene.on_tick(self._sim_time, dt)
        for handles in self.obstacles:
            handles.track_velocity(dt)
        self._q_before = self._q
        result = self.driver.step(self._q, dt)
        self._q = result.q
        self.last = result
        self.ticks += 1
        self._sim_time += dt
        if scene.cspace is not None:
            scene.cspace.q = self._q
        self._judge.observe(self._sim_time, result.errors)
        ghost = self.ghost
        if ghost is not None:
            ghost_result = ghost.step(dt, self.driver.options)
            ghost.judge.observe(self._sim_time, ghost_result.errors)
        return result

    # ================================================================ public commands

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
        if name not in self.scenes:
            raise InvalidOptionError(f"unknown scene {name!r}; choose one of {list(self.scenes)}")
        with self._tick_lock:
            if name == self.scene.name:
                return
            self._teardown()
            self._build(name)
            if self.scene_dropdown.value != name:
                self.scene_dropdown.value = name

    # ================================================================ building
    def _build(self, name: str) -> None:
        t0 = time.perf_counter()
        self._generation += 1
        self.commands.drain()
        scene = self.scenes[name](**self._scene_options.get(name, {}))
        self.scene = scene
        self._q = np.array(scene.q0)
        self._q_before = self._q
        self._paused = False
        self._step_once = False
        self._animate = self._initial_animate
        self._sim_time = 0.0
        self._drawn_at = -math.inf
        self._anim_t = 0.0
        self._obstacle_count = len(scene.obstacles)
        self.history.clear()
        self._last_readout = -math.inf
        self.last = None
        self.ghost = None
        self.verdicts = []
        self.ticks = 0
        self.stats.reset()
        self._meter.reset()
        self._judge = Judge()
        self._initial_obstacles = [ob.position for ob in scene.obstacles]
        self._plot_scales: dict[str, Any] = {}
        self._plot_ghost = False
        self._plotted: tuple[Any, ...] = ()
        if scene.default_preset:
            scene.stack.reorder(scene.presets[scene.default_preset])
        self._columns = [item.name for item in scene.tasks]  # the CSV's, fixed
        self._blend_time = 0.3
        self.driver = self._make_driver(scene.robot, scene.stack, override={})
        options = self.driver.options
        self._backend_before_formula = getattr(options, "backend", "hqp")
        if getattr(options, "obstacle_formula", None) is not None:
            self._backend_before_formula = "hqp"

        # ------------------------------------------------------------ scene nodes
        server = self.server
        base = f"{ROOT}/{name}"
        self._base = base
        self._scene_root = server.scene.add_frame(base, show_axes=False)
        server.scene.add_grid(
            f"{base}/grid", width=4.0, height=4.0, cell_size=0.1, section_size=0.5,
            position=(0.0, 0.0, -0.001),
        )  # fmt: skip
        self._view_robot: Robot = scene.robot.clone()
        self._probe_robot: Robot = scene.robot.clone()
        self.view = RobotVisualizer(server, scene.robot, f"{base}/robot")
        self.segments = DistanceSegments(server, f"{base}/closest_points")
        self.targets = [
            TargetNodes(server, base, i, t, self._on_target_drag, self._report)
            for i, t in enumerate(scene.targets)
        ]
        self.obstacles = [self._obstacle_nodes(ob) for ob in scene.obstacles]
        self._support_nodes = SupportNodes(server, base, scene.support) if scene.support else None
        self._wanted = WantedPose(server, base, scene.relative) if scene.relative else None
        self._map = CSpaceMap(server, base, scene.cspace) if scene.cspace is not None else None
        for spec in scene.decorations:
            add_decoration(server, base, spec)
        self._camera = framing(*scene.camera, top_view=scene.top_view)
        position, look_at, up = self._camera
        server.initial_camera.position = tuple(position)
        server.initial_camera.look_at = tuple(look_at)
        server.initial_camera.up = tuple(up)
        self.reset_view()

        self.panel = build_panel(self)
        self._row_names = relabel_rows(self)
        sync_enabled(self)
        self.draw()
        self._readouts()
        logger.info("scene %s built in %.2f s", name, time.perf_counter() - t0)

    def _make_driver(
        self, robot: Robot, stack: Stack, *, override: dict[str, Any]
    ) -> VelocityDriver | TorqueDriver:
        scene = self.scene
        if scene.torque is not None:
            setup = scene.torque
            if robot is scene.robot:
                controller = setup.controller
            else:
                controller = setup.make_controller(robot, override.get("scheme", "impedance"))
            return TorqueDriver(robot, stack, controller, setup.tracking, substep=setup.substep)
        options = {**scene.options, **self._initial_options, **override}
        return VelocityDriver(
            robot, stack, dt=1.0 / self.rate, blend_time=self._blend_time, options=options
        )

    def _rebuild_scene(self) -> None:
        name = self.scene.name
        self._teardown()
        self._build(name)

    def _teardown(self) -> None:
        self.commands.drain()
        for folder in self.panel.folders:
            folder.remove()
        self._scene_root.remove()

    def _start_preload(self) -> None:
        if not self._preloading:
            self._preloading = True
            threading.Thread(target=self._preload, name="hqp-demo-preload", daemon=True).start()

    def _preload(self) -> None:
        try:
            preload()
        except Exception as error:
            logger.warning("preloading the scenes failed: %s", error)

    def _obstacle_nodes(self, obstacle: Sphere) -> ObstacleNodes:
        limit = self.scene.obstacle_task
        distances = None if limit is None else (limit.d_safe, limit.d_influence)
        return ObstacleNodes(
            self.server, self._base, obstacle, planar=self.scene.planar, distances=distances,
            on_drag=self._on_obstacle_drag, on_refused=self._report,
        )  # fmt: skip

    def _add_hotkeys(self) -> dict[str, Any]:
        gui = self.server.gui
        keys: dict[str, Any] = {}

        def command(key: str, label: str, action: Callable[[], None], **kwargs: Any) -> None:
            handle = gui.add_command(label, **kwargs)
            handle.on_trigger(lambda _event: action())
            keys[key] = handle

        # The space bar is handled by the page script (viser's hotkeys miss it).
        command("space", "Pause / resume (space)", lambda: self.set_paused(not self._paused),
                description="Freeze or resume the controller")  # fmt: skip
        command("S", "Step one tick", self.step_once, hotkey="S",
                description="Pause and advance one control tick")  # fmt: skip
        command("R", "Reset", self.reset, hotkey="R",
                description="Robot, targets and obstacles back")  # fmt: skip
        command("shift+R", "Reset all", self.reset_all, hotkey="R", modifier="shift",
                description="Also priorities, backend, parameters and the ghost")  # fmt: skip
        return keys

    # ---------------------------------------------------------------- plots

    # ================================================================ commands

    # ================================================================ per tick
    def _animate_target(self, dt: float) -> None:
        """Move target 0 on a circle of 0.12 m around its initial position (8 s period)."""
        target = self.scene.targets[0]
        self._anim_t += dt
        phase = 2.0 * math.pi * self._anim_t / 8.0
        centre = np.array(target.initial.translation)
        if target.planar:
            offset = np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])
        else:
            offset = np.array([0.0, math.sin(phase), 1.0 - math.cos(phase)])
        p = centre + 0.12 * offset * (2.0 if target.planar else 1.0)
        M = pin.SE3(target.initial.rotation, p)
        target.set(M)
        self._judge.target_moved(target.entry, self._sim_time)
        self.targets[0].gizmo.position = tuple(p)

    def draw(self) -> None:
        """Send what changed: robot poses, closest-point segments, CoM marks, ghost, map.

        The loop calls it at most :attr:`draw_hz` times a second of controller time
        (a browser shows 60 frames a second at best), and on every readout while paused.
        """
        self._drawn_at = self._sim_time
        state = self._view_robot.state(self._q)
        self._draw_state = state
        with self.server.atomic():
            self.view.display_state(state)
            pairs = []
            for task in self.scene.collision_tasks:
                pairs += [(p, task.d_safe, task.d_influence) for p in task.pairs(state)]
            self.segments.update(pairs)
            if self._support_nodes is not None:
                tol = self.scene.entry(self.scene.support.name).tolerance
                self._support_nodes.update(state, tolerance=tol)
            if self._wanted is not None:
                v = next((v for v in self.verdicts if v.name == self._wanted.task.name), None)
                self._wanted.update(state, None if v is None else v.state)
            if self._map is not None:
                self._map.update(self._q)
            if self.ghost is not None:
                self.ghost.visual.display(self.ghost.q)

    def _judge_now(self) -> list[Verdict]:
        """Every entry's verdict (and the ghost's), from the last step."""
        scene = self.scene
        self.verdicts = self._verdicts_of(
            scene.robot, self._draw_state, self.driver, scene.stack, self._judge,
            self.last, self._q_before,
        )  # fmt: skip
        ghost = self.ghost
        if ghost is not None and ghost.last is not None:
            ghost.verdicts = tuple(
                self._verdicts_of(
                    ghost.robot,
                    ghost.probe.state(ghost.q),
                    ghost.driver,
                    ghost.stack,
                    ghost.judge,
                    ghost.last,
                    ghost.q if ghost.q_before is None else ghost.q_before,
                )
            )
        return self.verdicts

    def _verdicts_of(
        self,
        robot: Robot,
        state: RobotState,
        driver: VelocityDriver | TorqueDriver,
        stack: Stack,
        judge: Judge,
        last: StepResult | None,
        q_before: np.ndarray,
    ) -> list[Verdict]:
        scene = self.scene
        active, details = limit_activity(scene.tasks, robot, state)
        if last is not None and not self._paused and driver.kind == "velocity":
            rows_state = self._probe_robot.state(q_before)
            judge.observe_rows(task_denials(stack.active_levels, rows_state, driver.dt, last.v))
        return judge.verdicts(
            self._sim_time, scene.entries, dict(last.errors) if last is not None else {},
            active=active, details=details, order=stack.names(),
            formula=getattr(driver.options, "obstacle_formula", None) is not None,
            inactive=[t.name for t in scene.tasks if not stack.is_active(t.name)],
        )  # fmt: skip

    def _readouts(self) -> None:
        """Verdicts, rolling plots, the status table and text (throttled to ``readout_hz``)."""
        snap = self.stats.snapshot()
        result = self.last
        verdicts = self._judge_now()
        for handles, target in zip(self.targets, self.scene.targets, strict=True):
            v = next((v for v in verdicts if v.name == target.entry), None)
            handles.show(None if v is None else v.state)
        if result is not None and not self._paused:
            ghost = self.ghost
            self.history.append(
                Sample(
                    t=self._sim_time,
                    errors=dict(result.errors),
                    min_distance=result.min_distance,
                    solve_ms=result.solve_time * 1e3,
                    tick_ms=snap.tick_ms[0],
                    rate_hz=snap.rate_hz,
                    target_hz=self.rate,
                    ghost_errors=dict(ghost.last.errors) if ghost and ghost.last else {},
                    ghost_min_distance=ghost.last.min_distance
                    if ghost and ghost.last
                    else math.inf,
                    ghost_solve_ms=ghost.last.solve_time * 1e3
                    if ghost and ghost.last
                    else math.nan,
                )
            )
        self.panel.plots.update(self.history, ghost=self.ghost is not None, rate=self.rate)
        panel = self.panel
        options = self.driver.options
        formula = getattr(options, "obstacle_formula", None)
        blend = self.last.blend if self.last is not None else 1.0
        content = status_html(
            method=method_text(options),
            method_note="" if blend >= 1.0 else f"blending {100 * blend:.0f} %",
            verdicts=verdicts,
            levels={n: i for i, level in enumerate(self.scene.stack.names()) for n in level},
            formula_note=None if formula is None else formula_note(formula, self.primary_task()),
            behind=behind_text(snap, self.rate),
            ghost_method=None if self.ghost is None else self.ghost.mode,
            ghost_verdicts=() if self.ghost is None else self.ghost.verdicts,
            paused=self._paused,
            error=self.errors[-1] if self.errors else None,
        )
        if panel.verdicts.content != content:
            panel.verdicts.content = content
        plan = self.scene.cspace.message if self.scene.cspace is not None else ""
        panel.status.content = status_text(snap, self.last, options, self.scene, plan=plan)
        self._row_names = relabel_rows(self)
        self._sync_link()

    def _sync_link(self) -> None:
        if len(self.commands):
            return  # state still changing: write it when it has settled
        state = self.url_state()
        if state == self._written_link:
            return
        self._written_link = state
        if self.panel.link.value != state:
            self.panel.link.value = state
        self.panel.client.content = browser.client_html(state)

    def _report(self, error: BaseException) -> None:
        """Show an error in the readouts and log it (a repeat: once per 5 s, with a count).

        Called from any thread: a failed command or tick (control thread), a
        refused drag (viser's event loop). Bad input (:class:`hqp.HQPError`) is
        logged at INFO, anything else at ERROR with its traceback.
        """
        text = f"{type(error).__name__}: {error}"
        if not self.errors or self.errors[-1] != text:
            self.errors.append(text)
        if isinstance(error, hqp.HQPError):
            self._reporter.report(error, level=logging.INFO)
        else:
            self._reporter.report(error, level=logging.ERROR, traceback=True)

    def _on_scene_dropdown(self, name: str) -> None:
        if name != self.scene.name:
            self.switch_scene(name)  # an error is reported by guard_input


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
    preload_scenes: bool = True,
    stack: str | Path | None = None,
    clock: Callable[[], float] = time.perf_counter,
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
        preload_scenes: Load every scene's robot in the background (fast switches).
        stack: A stack file (:mod:`hqp.stacks`) to start with, as an extra scene named
            after the file (``scene`` is then ignored).
        clock: Monotonic time (s) of the loop and the readouts (see :class:`App`); a
            test that drives :meth:`App.tick` by hand can pass one that follows its ticks.

    Returns:
        The :class:`App`.
    """
    if server is None:
        import viser

        server = viser.ViserServer(host="127.0.0.1", port=8080, verbose=False)
    scene_options = {} if obstacles is None else {"panda": {"obstacles": int(obstacles)}}
    options = {} if backend is None else {"backend": backend}
    extra: dict[str, Callable[..., Scene]] = {}
    if stack is not None:
        from hqp.stacks import load_stack

        setup = load_stack(stack)  # errors name the file and the key, before a server starts
        name = f"file: {setup.name}"
        first = [setup]

        def from_file() -> Scene:
            # The first build uses the setup read above; later ones read the file again.
            return scene_from_stack(first.pop() if first else load_stack(stack), name=name)

        extra[name] = from_file
        scene = name
    app = App(
        server, scene, rate=rate, scene_options=scene_options, options=options,
        animate=animate, light_rendering=light_rendering, preload_scenes=preload_scenes,
        extra_scenes=extra, clock=clock,
    )  # fmt: skip
    if start_loop:
        app.start()
    return app
