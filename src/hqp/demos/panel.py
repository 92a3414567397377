"""The control panel: every GUI handle of a scene, and what each one asks the app to do.

Callbacks never touch the robot: they call the app's public methods, which
queue a command for the start of the next tick (see :mod:`hqp.demos.app`).
Handles are read when the command runs, so the latest value of a slider
swept fast wins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

import hqp
from hqp.control import DEFAULT_CONTROL_DAMPING
from hqp.errors import InvalidOptionError

from .browser import LINK_LABEL
from .inputs import ValueCheck
from .readouts import Plots

if TYPE_CHECKING:
    from .app import App

__all__ = [
    "ADD_OBSTACLE",
    "ALPHA_HINT",
    "ALPHA_LABEL",
    "BACKEND_NOTES",
    "DOWN",
    "FORMULATIONS",
    "FORMULA_NOTES",
    "GHOST_OFF",
    "NOT_IN_FORCE",
    "REMOVE_OBSTACLE",
    "RESET",
    "RESET_ALL",
    "SCHEME_NOTES",
    "STEP",
    "UP",
    "Panel",
    "build_panel",
    "relabel_rows",
    "sync_enabled",
]

#: Obstacle formulation labels (panel) -> ``Controller(obstacle_formula=...)``.
FORMULATIONS: dict[str, str | None] = {
    "stacked levels": None,
    "exact": "exact",
    "redefined space": "redefined",
    "approximate": "approximate",
    "task-priority transition": "transition",
}
FORMULA_LABEL = {v: k for k, v in FORMULATIONS.items()}

UP, DOWN = "▲ up", "▼ down"
NOT_IN_FORCE = "order not in force"
STEP, RESET, RESET_ALL = "Step", "Reset", "Reset all"
ADD_OBSTACLE, REMOVE_OBSTACLE = "Add obstacle", "Remove obstacle"
ALPHA_LABEL = "α (successive)"  # noqa: RUF001 - the lecture's symbol
ALPHA_HINT = "q̇ = J⁺ẋ + (I − αJ⁺J)φ̇"  # noqa: RUF001
GHOST_OFF = "off"

#: What each backend does, in one line (shown under the backend dropdown).
BACKEND_NOTES: dict[str, str] = {
    "hqp": "strict QP cascade: each level is solved in the null space of the ones above; "
    "collision limits are inequalities (velocity dampers): the arm slows down and "
    "stops at d_safe.",
    "successive": "the lecture's successive null-space projections; collision limits become "
    "escape equalities: inside d_influence the arm is pushed out to d_influence "
    "whatever the target (it parks there).",
    "augmented": "the augmented-Jacobian recursion (each level in the null space of all "
    "above); collision limits are escape equalities: the arm parks at d_influence.",
    "extended": "one extended Jacobian, every level stacked with equal weight: no "
    "priorities at all, so with obstacles listed first the hand still enters the sphere.",
    "dls_extended": "the extended Jacobian, damped (λ): no priorities, smoother near "
    "singularities; the hand can enter the sphere.",
    "priority_dls": "damped least squares with level i weighted ratio**i: soft "
    "priorities, the higher level mostly wins.",
}

#: What each lecture formula does (shown while it is in force).
FORMULA_NOTES: dict[str, str] = {
    "exact": "q̇ = J⁺ẋ + (J_o(I − J⁺J))⁺(ẋ_o − J_oJ⁺ẋ): the obstacle takes the tracking "  # noqa: RUF001
    "task's null space exactly",
    "redefined": "the obstacle velocity redefined in the null space of the tracking task",
    "approximate": "the obstacle term only approximately in the null space: it meets the "
    "obstacle task only partly",
    "transition": "λ(d) blends the escape velocity in as d falls below d_m",
}

#: What each torque scheme does.
SCHEME_NOTES: dict[str, str] = {
    "virtual_force": "τ_F = N̄ᵀ Σ J_oᵀF_o: the obstacle torque acts in the dynamically "
    "consistent null space; the hand holds its pose, the arm gives way.",
    "impedance": "τ_o = Σ J_oᵀF_o: the obstacle force acts like a push; the hand yields as "
    "an impedance, ë + K_v ė + K_p e = −J H⁻¹ J_oᵀ F_o.",  # noqa: RUF001
}


@dataclass
class Panel:
    """The GUI handles of the current scene (tests and scripts drive the app through them).

    Attributes:
        scene: Scene dropdown (kept across scene switches).
        backend, formula, solver: Solver dropdowns (``formula`` is ``None`` where the
            scene has no collision limit; ``backend`` and ``solver`` are ``None`` in
            the torque scene, ``scheme`` is set there).
        scheme: Torque scheme dropdown (torque scene).
        backend_note: Markdown under the backend: what it does, and whether it is in use.
        presets: Button group, one button per preset order.
        rows: One button group (▲ up / ▼ down) per entry; row ``i`` shows the entry at
            position ``i`` of the current order and its status (its label).
        sliders: Parameter sliders by key: ``"tracking gain"``, ``"posture gain"``,
            ``"obstacle gain"``, ``"d_safe"``, ``"d_influence"``, ``"gap"`` (dual arm),
            ``"margin"`` (support polygon), ``"alpha"``, ``"d_m"``, ``"n"``, ``"damping"``,
            ``"priority ratio"``, ``"rate"``, ``"blend time"``, and the scene's own.
        pause, animate: Checkboxes.
        actions: Button group Step / Reset / Reset all.
        obstacle_buttons: Button group "Add obstacle" / "Remove obstacle" (or None).
        scene_buttons: The scene's own buttons (e.g. "Plan to B"), by label.
        ghost, ghost_mode: Ghost checkbox and "ghost runs" dropdown.
        status: Markdown readout (loop and solve figures).
        verdicts: HTML readout (the status table).
        order: Markdown under the priority rows.
        link: Text field with the URL state.
        csv, reset_view: Buttons.
        client: The HTML element with the page script (PNG export, help).
        plots: The readout plots (:class:`~hqp.demos.readouts.Plots`; ``plots["errors"]``,
            ``"rate"``, ``"distance"``, ``"solve"`` are the uPlot handles).
        folders: Containers removed on a scene switch.
    """

    scene: Any
    backend: Any = None
    formula: Any = None
    solver: Any = None
    scheme: Any = None
    backend_note: Any = None
    presets: Any = None
    rows: list[Any] = field(default_factory=list)
    sliders: dict[str, Any] = field(default_factory=dict)
    pause: Any = None
    actions: Any = None
    animate: Any = None
    obstacle_buttons: Any = None
    scene_buttons: Any = None
    ghost: Any = None
    ghost_mode: Any = None
    status: Any = None
    verdicts: Any = None
    order: Any = None
    link: Any = None
    csv: Any = None
    reset_view: Any = None
    client: Any = None
    plots: Plots | None = None
    folders: list[Any] = field(default_factory=list)


def build_panel(app: App) -> Panel:
    """Add the scene's folders to the GUI and wire them to ``app``."""
    server = app.server
    gui = server.gui
    scene = app.scene
    panel = Panel(scene=app.scene_dropdown)

    def on(handle: Any, apply: Callable[[Any], None]) -> Any:
        guard_input(app, handle, apply)
        return handle

    # ---------------------------------------------------------------- scene
    top = gui.add_folder(scene.title, order=1.0)
    panel.folders.append(top)
    with top:
        gui.add_markdown(scene.description)
        panel.pause = on(
            gui.add_checkbox("Pause", False, hint="Freeze the controller (space)."),
            app.set_paused,
        )
        panel.actions = gui.add_button_group("Run", options=(STEP, RESET, RESET_ALL))
        run = {STEP: app.step_once, RESET: app.reset, RESET_ALL: app.reset_all}
        panel.actions.on_click(
            lambda _e: run[panel.actions.value]() if panel.actions.value in run else None
        )
        if scene.targets:
            panel.animate = on(
                gui.add_checkbox(
                    "Animate target", app.animate_enabled, hint="Move the target on a circle."
                ),
                app.set_animate,
            )
        if scene.obstacle_task is not None:
            panel.obstacle_buttons = gui.add_button_group(
                "Obstacles", options=(ADD_OBSTACLE, REMOVE_OBSTACLE)
            )
            add_remove = {ADD_OBSTACLE: app.add_obstacle, REMOVE_OBSTACLE: app.remove_obstacle}
            panel.obstacle_buttons.on_click(
                lambda _e: add_remove.get(panel.obstacle_buttons.value, lambda: None)()
            )
        if scene.buttons:
            labels = tuple(scene.buttons)
            panel.scene_buttons = {}
            for i in range(0, len(labels), 2):
                group = gui.add_button_group("Plan" if i == 0 else " ", options=labels[i : i + 2])
                group.on_click(
                    lambda _e, g=group: app.press(g.value) if g.value in scene.buttons else None
                )
                for label in labels[i : i + 2]:
                    panel.scene_buttons[label] = group

    # ---------------------------------------------------------------- solver
    solver = gui.add_folder("Solver", order=2.0)
    panel.folders.append(solver)
    options = app.driver.options
    with solver:
        if scene.torque is not None:
            panel.scheme = on(
                gui.add_dropdown(
                    "Torque scheme", options=("virtual_force", "impedance"),
                    initial_value=options.scheme,
                    hint="The lecture's two torque-level obstacle-avoidance schemes.",
                ),
                app.set_scheme,
            )  # fmt: skip
        else:
            panel.backend = on(
                gui.add_dropdown(
                    "Backend", options=hqp.BACKENDS, initial_value=options.backend,
                    hint="hqp: strict QP cascade; the others: the lecture's projector methods.",
                ),
                app.set_backend,
            )  # fmt: skip
            if scene.has_collision_limit:
                panel.formula = on(
                    gui.add_dropdown(
                        "Obstacle formula", options=tuple(FORMULATIONS),
                        initial_value=FORMULA_LABEL[options.obstacle_formula],
                        hint="Stack the collision limit as a level, or combine it with the "
                        "primary task by one of the lecture's velocity strategies (then the "
                        "priority order and the backend are not used).",
                    ),
                    app.set_formula,
                )  # fmt: skip
            panel.solver = on(
                gui.add_dropdown(
                    "QP solver", options=hqp.installed_solvers(),
                    initial_value=options.solver or hqp.DEFAULT_SOLVER,
                    hint="QP solver of backend hqp.",
                ),
                app.set_solver,
            )  # fmt: skip
        panel.backend_note = gui.add_markdown("")

    # ------------------------------------------------------------ priorities
    if scene.presets:
        priorities = gui.add_folder("Priorities", order=3.0)
        panel.folders.append(priorities)
        with priorities:
            panel.presets = gui.add_button_group("Preset", options=tuple(scene.presets))
            panel.presets.on_click(
                lambda _e: (
                    app.apply_preset(panel.presets.value)
                    if panel.presets.value in scene.presets
                    else None
                )
            )
            for i in range(len(scene.tasks)):
                row = gui.add_button_group(f"{i + 1}", options=(UP, DOWN))

                def on_row(_event: Any, i: int = i, row: Any = row) -> None:
                    if row.value in (UP, DOWN):
                        app.move_row(i, -1 if row.value == UP else 1)

                row.on_click(on_row)
                panel.rows.append(row)
            panel.order = gui.add_markdown("")

    # ---------------------------------------------------------------- ghost
    ghost = gui.add_folder("Compare: ghost robot", order=3.5)
    panel.folders.append(ghost)
    with ghost:
        from .ghost import ghost_choices

        choices = ghost_choices(scene)
        default = app.default_ghost_choice()
        panel.ghost = on(
            gui.add_checkbox(
                "Show ghost", False,
                hint="A translucent second robot, from the same targets and obstacles, "
                "run by what you pick below; both are in the plots (dashed).",
            ),
            lambda on_: app.set_ghost(app.panel.ghost_mode.value if on_ else None),
        )  # fmt: skip
        panel.ghost_mode = on(
            gui.add_dropdown("Ghost runs", options=tuple(choices), initial_value=default),
            lambda mode: app.set_ghost(mode) if app.panel.ghost.value else None,
        )

    # ------------------------------------------------------------ parameters
    params = gui.add_folder("Parameters", order=4.0, expand_by_default=False)
    panel.folders.append(params)
    s = panel.sliders

    def slider(key: str, *args: Any, **kwargs: Any) -> None:
        s[key] = on(gui.add_slider(*args, **kwargs), lambda v, key=key: app.set_parameter(key, v))

    with params:
        if scene.tracking:
            slider("tracking gain", "Tracking gain", 0.1, 10.0, 0.1,
                   float(scene.tracking[0].gain), hint="1/s")  # fmt: skip
        if scene.posture is not None:
            slider("posture gain", "Posture gain", 0.0, 5.0, 0.05, float(scene.posture.gain))
        if scene.collision_tasks:
            c = scene.collision_tasks[0]
            if scene.torque is None:
                slider("obstacle gain", "Collision gain ξ", 0.05, 2.0, 0.05, float(c.gain),
                       hint="m/s")  # fmt: skip
            slider("d_safe", "Safety distance", 0.0, 0.2, 0.005, float(c.d_safe),
                   hint="d_safe (m)")  # fmt: skip
            slider("d_influence", "Influence distance", 0.05, 0.5, 0.01,
                   float(c.d_influence), hint="Pairs closer than this get a row (m).")  # fmt: skip
        if scene.relative is not None:
            gap = float(np.linalg.norm(scene.relative_initial.translation))
            slider("gap", "Hand gap", 0.05, 0.6, 0.01, round(gap, 2), hint="m")
        if scene.support is not None:
            slider("margin", "Support margin", 0.0, 0.06, 0.005, float(scene.support.margin),
                   hint="m")  # fmt: skip
        for extra in scene.sliders:
            slider(extra.key, extra.label, extra.low, extra.high, extra.step, extra.value,
                   hint=extra.hint)  # fmt: skip
        if scene.torque is None:
            slider("alpha", ALPHA_LABEL, 0.0, 1.0, 0.01,
                   1.0 if options.alpha is None else options.alpha, hint=ALPHA_HINT)  # fmt: skip
            if scene.has_collision_limit:
                slider("d_m", "λ(d): d_m", 0.01, 0.5, 0.01, float(options.d_m),
                       hint="task-priority transition")  # fmt: skip
                slider("n", "λ(d): n", 1, 4, 1, int(options.n))
            slider("damping", "Damping λ", 0.0, 0.5, 0.005,
                   float(options.effective_damping or 0.0))  # fmt: skip
            slider("priority ratio", "Priority ratio", 1.5, 100.0, 0.5,
                   float(options.priority_ratio), hint="priority_dls: p_i = ratio**i")  # fmt: skip
        slider("rate", "Control rate", 10, 500, 10, int(app.rate), hint="Hz")
        if scene.torque is None:
            slider("blend time", "Blend time", 0.0, 2.0, 0.05, app.blend_time,
                   hint="s, after a switch")  # fmt: skip

    # ---------------------------------------------------------- share & view
    share = gui.add_folder("View, share, export", order=5.0)
    panel.folders.append(share)
    with share:
        panel.reset_view = gui.add_button("Reset view", hint="Put this tab's camera back.")
        panel.reset_view.on_click(lambda event: app.reset_view(event.client))
        panel.csv = gui.add_button("Download CSV", hint="The rolling history of the plots.")
        panel.csv.on_click(lambda event: app.send_csv(event.client))
        panel.client = gui.add_html(app.client_html())
        panel.link = on(
            gui.add_text(
                LINK_LABEL, app.url_state(),
                hint="scene, backend, formula, solver, order and ghost: the address bar "
                "shows the same; paste one here or open a URL with it.",
            ),
            app.apply_url_state,
        )  # fmt: skip

    # -------------------------------------------------------------- readouts
    # The readouts panel (docked left) lives as long as the app; a scene only
    # replaces the folder inside it.
    with app.readout_tab:
        readouts = gui.add_folder("Readouts", order=1.0)
    panel.folders.append(readouts)
    with readouts:
        panel.verdicts = gui.add_html("", order=0.0)
        panel.plots = Plots(gui, readouts, scene)
        panel.plots.build(ghost=False, rate=app.rate)
        panel.status = gui.add_markdown("", order=5.0)
    return panel


def guard_input(app: App, handle: Any, apply: Callable[[Any], None]) -> None:
    """Call ``apply(value)`` on every update of ``handle`` that the page could have sent.

    A page sends a slider's value within its bounds and a dropdown's value among
    its options; an update from a client that is outside them (a crafted
    message: NaN, 1e308, a name the dropdown does not offer) is refused: it is
    reported in the readouts and the input is set back to its last accepted
    value in every tab. The bounds and options are the ones the input was built
    with (:class:`~hqp.demos.inputs.ValueCheck`). Updates made on the server
    (``handle.value = ...``, ``client_id`` is ``None``) are always applied.
    """
    check = ValueCheck(handle)
    accepted = [handle.value]

    def on_update(event: Any) -> None:
        value = handle.value
        if getattr(event, "client_id", None) is not None:
            problem = check.problem(value)
            if problem is not None:
                app._report(InvalidOptionError(f"refused a client's update: {problem}"))
                handle.value = accepted[0]  # every tab shows the accepted value again
                return
        accepted[0] = value
        try:
            apply(value)
        except Exception as error:  # e.g. a pasted link naming an unknown scene
            app._report(error)

    handle.on_update(on_update)


def sync_enabled(app: App) -> None:
    """Grey out what does not apply to the options in force; rows greyed under a formula."""
    p, o, scene = app.panel, app.driver.options, app.scene
    if scene.torque is not None:
        note = SCHEME_NOTES[o.scheme]
        p.backend_note.content = f"**{o.scheme}**: {note}"
        return
    formula = o.obstacle_formula
    p.backend.disabled = formula is not None
    p.solver.disabled = o.backend != "hqp" or formula is not None
    if p.formula is not None:
        p.formula.disabled = False
    s = p.sliders
    s["alpha"].disabled = o.backend != "successive" or formula is not None
    s["damping"].disabled = o.backend not in DEFAULT_CONTROL_DAMPING or formula is not None
    s["priority ratio"].disabled = o.backend != "priority_dls" or formula is not None
    if "d_m" in s:
        s["d_m"].disabled = formula != "transition"
        s["n"].disabled = formula != "transition"
    # viser's button groups cannot be disabled: under a formula the rows and presets
    # show one inert button instead, saying that the order does not apply.
    rows = (NOT_IN_FORCE,) if formula is not None else (UP, DOWN)
    for row in p.rows:
        if tuple(row.options) != rows:
            row.options = rows
    if p.presets is not None:
        presets = (NOT_IN_FORCE,) if formula is not None else tuple(scene.presets)
        if tuple(p.presets.options) != presets:
            p.presets.options = presets
    if formula is not None:
        p.backend_note.content = (
            f"**Formula *{FORMULA_LABEL[formula]}* in force**: {FORMULA_NOTES[formula]}. "
            f"The backend (*{o.backend}*, unused) and the priority order do not apply: "
            f"primary task **{app.primary_task()}**, collision limits by the formula, "
            "the other tasks in the null space of both."
        )
    else:
        p.backend_note.content = f"**{o.backend}**: {BACKEND_NOTES[o.backend]}"


def relabel_rows(app: App) -> list[str]:
    """Label each priority row with its entry, verdict and (when bad) figure; the names shown.

    Row ``i`` shows the entry at position ``i`` of the current order, e.g.
    ``"3. tracking ✗ 0.036"``; the markdown under the rows gives the order.
    """
    names: list[str] = []
    labels: list[str] = []
    by_name = {v.name: v for v in app.verdicts}
    levels = app.scene.stack.names()
    for level, entries in enumerate(levels):
        for name in entries:
            names.append(name)
            v = by_name.get(name)
            mark = ""
            if v is not None:
                mark = f" {v.symbol}" + (f" {v.figure:.2g}" if v.bad else "")
            labels.append(f"{level + 1}. {name}{mark}")
    panel = app.panel
    for row, label in zip(panel.rows, labels, strict=False):
        if row.label != label:
            row.label = label
    if panel.order is not None:
        text = "Order: " + " ▸ ".join(" + ".join(level) for level in levels)
        if getattr(app.driver.options, "obstacle_formula", None) is not None:
            text = f"~~{text}~~ (not in force: a lecture formula is)"
        if panel.order.content != text:
            panel.order.content = text
    return names
