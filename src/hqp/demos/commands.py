"""What the GUI, the keyboard, the URL and scripts may ask the app: its public commands.

Every public method here is thread-safe: it puts a command on the app's
:class:`~hqp.demos.loop.CommandQueue`, and the control thread applies it at
the start of the next tick (a command queued for a scene that was switched
away is dropped). Applying a command also shows its value in the panel (the
handle's own callback then queues a no-op), so a script and the browser
always agree. Drags and sliders are keyed: only the latest value of each is
pending.

:class:`Commands` is a mixin of :class:`hqp.demos.app.App`; read the attributes
it uses there.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

import hqp
from hqp._checks import in_interval, positive
from hqp.errors import InvalidOptionError
from hqp.robots import Sphere
from hqp.tasks import Stack, Task

from . import browser
from .ghost import Ghost, ghost_choices, ghost_options, parse_ghost
from .inputs import checked_pose, checked_position
from .panel import FORMULA_LABEL, FORMULATIONS, relabel_rows, sync_enabled
from .scene import interpolate_gap
from .verdicts import Judge
from .view import GHOST, RobotVisualizer

__all__ = ["Commands", "check_rate"]


def check_rate(rate: Any) -> float:
    """A control rate in [1, 2000] Hz."""
    return in_interval(rate, "control rate (Hz)", 1.0, 2000.0)


class Commands:
    """The app's public commands (a mixin of :class:`hqp.demos.app.App`)."""

    def set_paused(self, paused: bool) -> None:
        """Pause or resume the controller (commands such as drags still apply)."""

        def apply() -> None:
            self._paused = bool(paused)
            self._meter.reset()
            self._sync(self.panel.pause, self._paused)

        self._put(apply, key="pause")

    def step_once(self) -> None:
        """Pause (if running) and advance one tick."""

        def apply() -> None:
            self._paused = True
            self._step_once = True
            self._sync(self.panel.pause, True)

        self._put(apply)

    def reset(self) -> None:
        """Robot to ``q0``, targets and obstacles back, no blend (priorities and options kept)."""
        self._put(self._reset)

    def reset_all(self) -> None:
        """Everything back to how the scene starts: also priorities, backend, parameters, ghost."""

        def apply() -> None:
            self.rate = self._initial_rate
            self.stats.target_hz = self.rate
            self._rebuild_scene()

        self._put(apply)

    def set_backend(self, backend: str) -> None:
        """Use ``backend`` (one of :data:`hqp.BACKENDS`); a formula in force stays in force."""

        def apply() -> None:
            if self.scene.torque is not None:
                raise InvalidOptionError("the torque scene has no backend; use set_scheme")
            if backend not in hqp.BACKENDS:
                raise InvalidOptionError(
                    f"unknown backend {backend!r}; choose one of {list(hqp.BACKENDS)}"
                )
            if backend == self.driver.options.backend:
                self._sync(self.panel.backend, backend)
                return  # unchanged (e.g. the dropdown showing what a formula set)
            self._backend_before_formula = backend
            if self.driver.options.obstacle_formula is not None:
                # A formula is in force (it needs a projector backend, and does not use
                # it): keep the choice for when the formula is switched off.
                if backend != "hqp":
                    self.driver.configure(backend=backend)
            else:
                solver = self.driver.options.solver if backend == "hqp" else None
                self.driver.configure(backend=backend, solver=solver)
            self._sync(self.panel.backend, self.driver.options.backend)
            sync_enabled(self)

        self._put(apply, key="backend")

    def set_formula(self, formula: str | None) -> None:
        """Put one of the lecture's obstacle formulas in force, or ``None`` / "stacked levels".

        Accepts a panel label (``"exact"``, ``"redefined space"``, ...) or a
        ``Controller(obstacle_formula=...)`` key. The formulas are projector
        methods: under backend ``"hqp"`` the backend is set to ``"augmented"``
        while one is in force (the recursion the formula uses for the other
        tasks) and restored after.
        """

        def apply() -> None:
            key = FORMULATIONS.get(formula, formula) if formula is not None else None
            if key is not None and key not in FORMULA_LABEL:
                raise InvalidOptionError(
                    f"unknown obstacle formula {formula!r}; choose one of {list(FORMULATIONS)}"
                )
            if key is not None and not self.scene.has_collision_limit:
                raise InvalidOptionError(
                    f"scene {self.scene.name!r} has no collision limit: the lecture's "
                    "obstacle formulas do not apply"
                )
            options = self.driver.options
            if key is None and options.obstacle_formula is None:
                pass
            elif key is None:
                self.driver.configure(obstacle_formula=None, backend=self._backend_before_formula)
            else:
                if options.obstacle_formula is None:
                    self._backend_before_formula = options.backend
                backend = "augmented" if options.backend == "hqp" else options.backend
                self.driver.configure(backend=backend, solver=None, obstacle_formula=key)
            if self.panel.formula is not None:
                self._sync(self.panel.formula, FORMULA_LABEL[key])
            self._sync(self.panel.backend, self.driver.options.backend)
            sync_enabled(self)

        self._put(apply, key="formula")

    def set_solver(self, solver: str) -> None:
        """QP solver of backend ``"hqp"`` (one of :func:`hqp.installed_solvers`)."""

        def apply() -> None:
            if self.driver.options.backend != "hqp":
                self._sync(self.panel.solver, solver)
                return
            self.driver.configure(solver=solver)
            self._sync(self.panel.solver, solver)

        self._put(apply, key="solver")

    def set_scheme(self, scheme: str) -> None:
        """Torque scene: ``"virtual_force"`` or ``"impedance"``."""

        def apply() -> None:
            if self.scene.torque is None:
                raise InvalidOptionError("only the torque scene has torque schemes")
            self.driver.configure(scheme=scheme)
            self._sync(self.panel.scheme, scheme)
            sync_enabled(self)

        self._put(apply, key="scheme")

    def apply_preset(self, label: str) -> None:
        """Reorder the stack by one of the scene's presets (blended)."""

        def apply() -> None:
            if label not in self.scene.presets:
                raise InvalidOptionError(
                    f"unknown preset {label!r}; presets: {list(self.scene.presets)}"
                )
            self.scene.stack.reorder(self.scene.presets[label])
            self._row_names = relabel_rows(self)

        self._put(apply)

    def set_order(self, levels: Sequence[Sequence[str]]) -> None:
        """Reorder the stack by entry names per level (blended)."""
        names = [list(level) for level in levels]

        def apply() -> None:
            self.scene.stack.reorder(names)
            self._row_names = relabel_rows(self)

        self._put(apply)

    def move_task(self, name: str, direction: int) -> None:
        """Move entry ``name`` one level up (-1) or down (+1)."""

        def apply() -> None:
            self.scene.stack.move(name, direction)
            self._row_names = relabel_rows(self)

        self._put(apply)

    def move_row(self, row: int, direction: int) -> None:
        """Move the entry shown on priority row ``row`` (0-based) up (-1) or down (+1)."""
        name = self._row_names[row]  # the entry on this row now
        self.move_task(name, direction)

    def set_target(self, index: int, position: Sequence[float], wxyz: Any = None) -> None:
        """Move target ``index`` (as a gizmo drag does); ``wxyz`` keeps the rotation if ``None``.

        Raises:
            InvalidTargetError: A non-finite or malformed pose, or a position more
                than :data:`~hqp.demos.inputs.MAX_COORDINATE` m out (what a drag
                message carrying it gets: refused, the gizmo put back).
        """
        handles = self.targets[index]
        p, q = checked_pose(
            position, handles.gizmo.wxyz if wxyz is None else wxyz, f"target {index}"
        )
        handles.accepted = (p, q)
        handles.gizmo.position = p
        handles.gizmo.wxyz = q
        self._on_target_drag(index, p, q)

    def move_obstacle(self, index: int, position: Sequence[float]) -> None:
        """Move obstacle ``index`` (as a gizmo drag does); its velocity is estimated per tick.

        Raises:
            InvalidGeometryError: A non-finite or malformed position, or one more
                than :data:`~hqp.demos.inputs.MAX_COORDINATE` m out.
        """
        handles = self.obstacles[index]
        p = checked_position(position, f"{handles.obstacle.name} position")
        handles.accepted = (p, handles.accepted[1])
        handles.gizmo.position = p
        self._on_obstacle_drag(handles.obstacle, p)

    def add_obstacle(self) -> None:
        """Add a sphere at the scene's next spawn point (panda, planar, torque, cspace)."""
        self._put(self._add_obstacle)

    def remove_obstacle(self) -> None:
        """Remove the last obstacle."""
        self._put(self._remove_obstacle)

    def set_parameter(self, key: str, value: float) -> None:
        """Set a parameter (a key of ``Panel.sliders``) as its slider does."""
        self._put(lambda: self._apply_parameter(key, value), key=("parameter", key))

    def set_rate(self, rate: float) -> None:
        """Control rate (Hz, 1-2000; the slider goes to 500)."""
        self._put(lambda: self._apply_parameter("rate", rate), key=("parameter", "rate"))

    def set_animate(self, on: bool) -> None:
        """Move the first target on a circle (or stop)."""

        def apply() -> None:
            self._animate = bool(on)
            self._anim_t = 0.0
            self._sync(self.panel.animate, self._animate)

        self._put(apply, key="animate")

    def press(self, label: str) -> None:
        """Press one of the scene's own buttons (e.g. ``"Plan to B"``)."""

        def apply() -> None:
            action = self.scene.buttons.get(label)
            if action is None:
                raise InvalidOptionError(
                    f"no button {label!r}; buttons: {list(self.scene.buttons)}"
                )
            action()

        self._put(apply)

    def set_ghost(self, mode: str | None) -> None:
        """Show a ghost robot running ``mode`` (see the panel's *Ghost runs*), or none.

        ``mode`` is ``"backend: <backend>"``, ``"formula: <label>"``,
        ``"order: <preset>"``, ``"solver: <solver>"`` or (torque scene)
        ``"scheme: <scheme>"``; ``None`` removes the ghost.
        """
        self._put(lambda: self._apply_ghost(mode), key="ghost")

    def reset_view(self, client: Any = None) -> None:
        """Put a tab's camera (``None``: every tab's) back to the scene's start view."""
        position, look_at, up = self._camera
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            c.camera.up_direction = tuple(up)
            c.camera.position = tuple(position)
            c.camera.look_at = tuple(look_at)

    def history_csv(self) -> str:
        """The rolling history as CSV (what the plots show, with the ghost's if any).

        One column per entry in the scene's starting order (a reorder does not move
        the columns).
        """
        return self.history.csv(self._columns, ghost=self.ghost is not None)

    def send_csv(self, client: Any) -> None:
        """Send the history's CSV to a tab as a download."""
        data = self.history_csv().encode()
        target = client if client is not None else self.server
        target.send_file_download(f"hqp-{self.scene.name}-history.csv", data, save_immediately=True)

    def url_state(self) -> str:
        """The state the address bar shows: ``scene=...&backend=...&order=...`` (no ``?``)."""
        scene = self.scene
        options = self.driver.options
        state: dict[str, str | None] = {"scene": scene.name}
        if scene.torque is not None:
            state["backend"] = options.scheme
        else:
            state["backend"] = options.backend
            if options.obstacle_formula is not None:
                state["formula"] = options.obstacle_formula
            if options.backend == "hqp" and options.solver:
                state["solver"] = options.solver
        if scene.presets:
            names = scene.stack.names()
            preset = next((k for k, v in scene.presets.items() if v == names), None)
            state["order"] = preset or browser.format_order(names)
        if self.ghost is not None:
            state["ghost"] = self.ghost.mode
        return browser.format_state(state)

    def apply_url_state(self, query: str) -> None:
        """Apply a URL state, e.g. ``scene=humanoid&backend=successive`` (see :meth:`url_state`).

        The scene switches at once; the rest is queued. Unknown keys are ignored,
        bad values reported in the readouts.
        """
        if query == self._written_link:
            return  # the server's own update of the Link field
        state = browser.parse_state(query)
        if not state:
            return
        name = state.get("scene")
        if name is not None and name != self.scene.name:
            self.switch_scene(name)
        formula = state.get("formula")
        if formula in ("none", ""):
            formula = None
        if self.scene.torque is not None:
            if "backend" in state:
                self.set_scheme(state["backend"])
        elif formula is not None:
            if "backend" in state:
                self.set_backend(state["backend"])
            if self.scene.has_collision_limit:
                self.set_formula(formula)
        else:
            if self.scene.has_collision_limit:
                self.set_formula(None)
            if "backend" in state:
                self.set_backend(state["backend"])
        if "solver" in state:
            self.set_solver(state["solver"])
        if "order" in state:
            order = state["order"]
            if order in self.scene.presets:
                self.apply_preset(order)
            else:
                self.set_order(browser.parse_order(order))
        if "ghost" in state:
            self.set_ghost(state["ghost"])

    def client_html(self) -> str:
        """The page script's element for the current state (see :mod:`hqp.demos.browser`)."""
        return browser.client_html(self.url_state())

    def primary_task(self) -> str:
        """The lecture formulas' primary task: the highest level holding a goal task."""
        for level in self.scene.stack.active_levels:
            for item in level:
                if isinstance(item, Task) and item.kind == "goal":
                    return item.name
        return "—"

    def default_ghost_choice(self) -> str:
        """The scene's default comparison, as a *Ghost runs* label."""
        choices = ghost_choices(self.scene)
        for kind, value in self.scene.ghost.items():
            label = f"{kind}: {value}"
            if label in choices:
                return label
        return choices[min(1, len(choices) - 1)]

    def _put(self, command: Callable[[], None], key: Hashable | None = None) -> None:
        g = self._generation

        def guarded() -> None:
            if g == self._generation:  # dropped if the scene changed meanwhile
                command()

        self.commands.put(guarded, key=key)

    @staticmethod
    def _sync(handle: Any, value: Any) -> None:
        """Show ``value`` in a GUI handle (its callback then queues a no-op)."""
        if handle is not None and handle.value != value:
            handle.value = value

    def _on_target_drag(self, index: int, position: tuple, wxyz: tuple) -> None:
        self._put(lambda: self._apply_target(index, position, wxyz), key=("target", index))

    def _on_obstacle_drag(self, obstacle: Sphere, position: tuple) -> None:
        self._put(lambda: self._apply_obstacle(obstacle, position), key=("obstacle", id(obstacle)))

    def _apply_target(self, index: int, position: Sequence[float], wxyz: Sequence[float]) -> None:
        target = self.scene.targets[index]
        p = np.array(position, float)
        if target.planar:
            p[2] = 0.0
        R = pin.Quaternion(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).normalized().matrix()
        target.set(pin.SE3(R, p))
        # A moving target leaves a steady lag (speed / gain): that is not "gave way".
        self._judge.target_moved(target.entry, self._sim_time)

    def _apply_obstacle(self, obstacle: Sphere, position: Sequence[float]) -> None:
        p = np.array(position, float)
        if self.scene.planar:
            p[2] = 0.0
        obstacle.position = p  # the velocity is estimated at each tick (ObstacleNodes)

    def _add_obstacle(self) -> None:
        scene = self.scene
        obstacle = scene.new_obstacle(self._obstacle_count)
        self._obstacle_count += 1
        self.obstacles.append(self._obstacle_nodes(obstacle))
        self._set_obstacles()

    def _remove_obstacle(self) -> None:
        if not self.obstacles:
            return
        handles = self.obstacles.pop()
        self._set_obstacles()
        handles.remove()

    def _set_obstacles(self) -> None:
        obstacles = [h.obstacle for h in self.obstacles]
        self.scene.obstacle_task.set_obstacles(obstacles)
        if self.scene.torque is not None:
            self.driver.controller.repulsion.set_obstacles(obstacles)
            if self.ghost is not None:
                self.ghost.driver.controller.repulsion.set_obstacles(obstacles)
        if self.scene.cspace is not None:
            self.scene.cspace.obstacles[:] = obstacles

    def _apply_parameter(self, key: str, value: float) -> None:
        scene = self.scene
        value = float(value)
        if key == "tracking gain":
            for task in scene.tracking:
                task.gain = positive(value, "tracking gain")
        elif key == "posture gain":
            scene.posture.gain = max(value, 1e-9)  # 0 in the panel switches the posture off
        elif key == "obstacle gain":
            for task in scene.collision_tasks:
                task.gain = positive(value, "collision gain")
        elif key in ("d_safe", "d_influence"):
            for task in scene.collision_tasks:
                ds = value if key == "d_safe" else task.d_safe
                di = value if key == "d_influence" else task.d_influence
                task.set_distances(d_safe=ds, d_influence=max(di, ds + 0.01))
            for handles in self.obstacles:
                c = scene.collision_tasks[0]
                handles.set_distances(c.d_safe, c.d_influence)
            if self.scene.torque is not None:
                c = scene.collision_tasks[0]
                self.driver.controller.repulsion.d_influence = c.d_influence
        elif key == "gap":
            scene.relative.set_target(interpolate_gap(scene.relative_initial, value))
        elif key == "margin":
            scene.support.margin = max(0.0, value)
        elif key == "alpha":
            self.driver.configure(alpha=value)
        elif key == "d_m":
            self.driver.configure(d_m=value)
        elif key == "n":
            self.driver.configure(n=value)
        elif key == "damping":
            self.driver.configure(damping=value)
        elif key == "priority ratio":
            self.driver.configure(priority_ratio=value)
        elif key == "rate":
            if check_rate(value) == self.rate:
                return  # unchanged (the slider showing a rate set elsewhere)
            self.rate = check_rate(value)
            self.stats.target_hz = self.rate
            self.stats.reset()
            self._meter.reset()
            self._rebuild_controllers()
        elif key == "blend time":
            if max(0.0, value) == self._blend_time:
                return
            self._blend_time = max(0.0, value)
            self._rebuild_controllers()
        else:
            extra = next((s for s in scene.sliders if s.key == key), None)
            if extra is None:
                raise InvalidOptionError(f"unknown parameter {key!r}")
            extra.apply(value)
        handle = self.panel.sliders.get(key)
        in_range = handle is not None and handle.min <= value <= handle.max
        if in_range and abs(float(handle.value) - value) > 1e-12:
            handle.value = value

    def _rebuild_controllers(self) -> None:
        self.driver.rebuild(dt=1.0 / self.rate, blend_time=self._blend_time)
        if self.ghost is not None:
            self.ghost.driver.rebuild(dt=1.0 / self.rate, blend_time=self._blend_time)

    def _reset(self) -> None:
        scene = self.scene
        self._q = np.array(scene.q0)
        self._q_before = self._q
        for target, handles in zip(scene.targets, self.targets, strict=True):
            target.set(target.initial)
            handles.move(target.initial)
        for i, handles in enumerate(self.obstacles):
            if i < len(self._initial_obstacles):
                p = self._initial_obstacles[i]
            else:
                p = scene.spawn[i % len(scene.spawn)]
            handles.place(p)
        if scene.on_reset is not None:
            scene.on_reset()
        self._sim_time = 0.0
        self._drawn_at = -math.inf
        self._anim_t = 0.0
        self._judge.reset()
        self._rebuild_controllers()
        if self.ghost is not None:
            self.ghost.q = np.array(scene.q0)
            self.ghost.judge.reset()
            self.ghost.last = None

    def _apply_ghost(self, mode: str | None) -> None:
        old = self.ghost
        if old is not None and old.mode == mode:
            return
        if old is not None:
            old.visual.remove()
            self.ghost = None
        if mode is None or mode == "off":
            self._sync(self.panel.ghost, False)
            return
        scene = self.scene
        kind, value, override = parse_ghost(scene, mode)
        robot = scene.robot.clone()
        stack = scene.stack  # shared: the ghost follows the main order ...
        if kind == "order":  # ... unless the order is what it compares
            stack = Stack(scene.stack.levels)
            stack.reorder(scene.presets[value])
        driver = self._make_driver(robot, stack, override=override)
        if kind != "scheme":
            driver.configure(**ghost_options(self.driver.options, override).__dict__)
        name = f"{self._base}/ghost/{kind}_{value}".replace(" ", "_")
        visual = RobotVisualizer(self.server, robot, name, visual_color=GHOST)
        start = np.array(self._q if old is None else old.q)
        self.ghost = Ghost(
            mode, robot, stack, driver, override, start, Judge(), visual, robot.clone()
        )
        self._sync(self.panel.ghost_mode, mode)
        self._sync(self.panel.ghost, True)
