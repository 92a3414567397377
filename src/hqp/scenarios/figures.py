"""The lecture's figures, drawn from scenario runs with matplotlib.

:func:`scenario_figure` draws one scenario's lecture figure from its runs;
:func:`backends_figure` draws a scenario's metrics by backend from the
comparison table; :func:`write_figures` saves both (PNG, SVG, ...) for every
scenario of a comparison. Figures are ``matplotlib.figure.Figure`` objects
drawn without pyplot (no global state, no display needed).

A lecture figure shows one backend: it draws the runs of the first
(backend, solver, seed) of the comparison, one panel or line per parameter
variant (the priority orders, the values of α, ...); runs that use no
backend are always drawn. The seeds and the other backends are in the
backends figure and the table.
"""

from __future__ import annotations

import io
import itertools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from .core import Run, Scenario
from .registry import get

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FIGURES", "backends_figure", "scenario_figure", "write_figures"]

_DPI = 80
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


# ---------------------------------------------------------------------- helpers
def _select(runs: Sequence[Run]) -> list[Run]:
    """The runs of the first (backend, solver, seed), and every run that uses no backend."""
    done = [r for r in runs if r.ok and r.trace is not None]
    with_backend = [r for r in done if r.backend is not None]
    if not with_backend:
        first = (None, None, done[0].seed) if done else None
        return [r for r in done if (r.backend, r.solver, r.seed) == first]
    b, s, seed = with_backend[0].backend, with_backend[0].solver, with_backend[0].seed
    return [
        r
        for r in done
        if (r.backend, r.solver, r.seed) == (b, s, seed) or (r.backend is None and r.seed == seed)
    ]


def _by(runs: Sequence[Run], name: str) -> dict[Any, Run]:
    """The first run for each value of parameter ``name``, in run order."""
    out: dict[Any, Run] = {}
    for r in runs:
        out.setdefault(r.params[name], r)
    return out


def _subtitle(runs: Sequence[Run]) -> str:
    with_backend = [r for r in runs if r.backend is not None]
    parts = []
    if with_backend:
        r = with_backend[0]
        parts.append(f"backend {r.backend}" + (f" ({r.solver})" if r.solver else ""))
    if runs:
        seed = runs[0].seed
        parts.append("lecture example as stated" if seed is None else f"seed {seed}")
    return ", ".join(parts)


def _figure(scenario: Scenario, runs: Sequence[Run], size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=_DPI, layout="constrained")
    fig.suptitle(f"{scenario.name}: {scenario.lecture}\n{_subtitle(runs)}", fontsize=10)
    return fig


def _planar_points(q: np.ndarray, link_length: float = 0.5) -> np.ndarray:
    """Joint and tip positions (n + 1, 2) of the planar arm at ``q`` (m)."""
    angles = np.cumsum(q)
    steps = link_length * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


def _draw_planar(ax: Any, run: Run, *, snapshots: int = 7, title: str = "") -> None:
    trace = run.trace
    assert trace is not None
    idx = np.linspace(0, trace.ticks - 1, snapshots).round().astype(int)
    for j, k in enumerate(idx):
        p = _planar_points(trace.q[k])
        shade = 0.25 + 0.75 * j / max(len(idx) - 1, 1)
        ax.plot(p[:, 0], p[:, 1], "-o", color=(0.1, 0.3, 0.7, shade), lw=2, ms=3)
    tip = np.array([_planar_points(q)[-1] for q in trace.q])
    ax.plot(tip[:, 0], tip[:, 1], color="tab:blue", lw=0.8, label="tip path")
    if "ball" in trace.info:
        (cx, cy, _), radius = trace.info["ball"]
        ax.add_patch(_circle((cx, cy), radius, color="tab:red", alpha=0.6))
        d_safe = trace.info.get("d_safe")
        if d_safe:
            ax.add_patch(_circle((cx, cy), radius + d_safe, fill=False, ls="--", color="tab:red"))
    if "line" in trace.info:
        (x0, y0), (x1, y1) = trace.info["line"]
        ax.plot([x0, x1], [y0, y1], ":", color="k", lw=1, label="target path")
    ax.set_aspect("equal")
    ax.set_xlim(-0.3, 2.1)
    ax.set_ylim(-1.0, 1.4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)


def _circle(centre: Any, radius: float, **kw: Any) -> Any:
    from matplotlib.patches import Circle

    return Circle(centre, radius, **kw)


def _series_panel(
    ax: Any,
    lines: dict[str, tuple[np.ndarray, np.ndarray]],
    *,
    ylabel: str,
    title: str = "",
    log: bool = False,
    hlines: Sequence[tuple[float, str]] = (),
) -> None:
    for i, (label, (t, y)) in enumerate(lines.items()):
        y = np.asarray(y, dtype=float)
        if log:
            y = np.maximum(y, 1e-12)
        ax.plot(t, y, color=_COLORS[i % len(_COLORS)], label=label, lw=1.3)
    for value, label in hlines:
        ax.axhline(value, color="k", ls="--", lw=0.8, label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


# ---------------------------------------------------------------------- the lecture figures
def _priority_swap(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (10, 7.5))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1])
    for i, (order, run) in enumerate(orders.items()):
        _draw_planar(fig.add_subplot(grid[0, i]), run, title=order.replace("_", " "))
    d_safe = next(iter(orders.values())).trace.info["d_safe"]
    _series_panel(
        fig.add_subplot(grid[1, 0]),
        {o: (r.trace.t, r.trace.series["distance"]) for o, r in orders.items()},
        ylabel="ball to arm (m)",
        hlines=[(d_safe, "d_safe"), (0.0, "contact")],
    )
    _series_panel(
        fig.add_subplot(grid[1, 1]),
        {o: (r.trace.t, r.trace.errors["tracking"]) for o, r in orders.items()},
        ylabel="tracking error (m)",
        log=True,
    )
    return fig


def _priority_swap_panda(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (12, 4))
    axes = fig.subplots(1, 3)
    first = next(iter(orders.values())).trace
    (cx, cy, _), radius = first.info["ball"]
    for i, (order, run) in enumerate(orders.items()):
        hand = run.trace.series["hand"]
        axes[0].plot(hand[:, 0], hand[:, 1], color=_COLORS[i], label=order.replace("_", " "))
    start, end = first.info["start"], first.info["end"]
    axes[0].plot([start[0], end[0]], [start[1], end[1]], "k:", label="target path")
    axes[0].add_patch(_circle((cx, cy), radius, color="tab:red", alpha=0.5))
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    axes[0].set_title("hand path, seen from above", fontsize=9)
    axes[0].legend(fontsize=7)
    _series_panel(
        axes[1],
        {o: (r.trace.t, r.trace.min_distance) for o, r in orders.items()},
        ylabel="ball to arm (m)",
        hlines=[(first.info["d_safe"], "d_safe"), (0.0, "contact")],
    )
    _series_panel(
        axes[2],
        {o: (r.trace.t, r.trace.errors["tracking"]) for o, r in orders.items()},
        ylabel="tracking error (m)",
        log=True,
    )
    return fig


def _alpha_blend(scenario: Scenario, runs: list[Run]) -> Figure:
    alphas = dict(sorted(_by(runs, "alpha").items()))
    fig = _figure(scenario, runs, (11, 4))
    axes = fig.subplots(1, 3)
    a = np.array(list(alphas))
    err = np.array([r.metrics["error_max[tracking]"] for r in alphas.values()])
    dmin = np.array([r.metrics["min_distance"] for r in alphas.values()])
    axes[0].plot(a, err, "o-", color="tab:blue", label="largest tracking error (m)")
    axes[0].plot(a, dmin, "s-", color="tab:red", label="smallest ball distance (m)")
    axes[0].axhline(0.05, color="k", ls="--", lw=0.8, label="d_safe")
    axes[0].set_xlabel(r"$\alpha$")
    axes[0].set_title(r"obstacle over tracking, $(I - \alpha J^+J)$", fontsize=9)
    axes[0].grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    _series_panel(
        axes[1],
        {rf"$\alpha$ = {k:g}": (r.trace.t, r.trace.series["distance"]) for k, r in alphas.items()},
        ylabel="ball to arm (m)",
        hlines=[(0.05, "d_safe")],
    )
    _series_panel(
        axes[2],
        {rf"$\alpha$ = {k:g}": (r.trace.t, r.trace.errors["tracking"]) for k, r in alphas.items()},
        ylabel="tracking error (m)",
    )
    return fig


def _priority_switch(scenario: Scenario, runs: list[Run]) -> Figure:
    blends = _by(runs, "blend_time")
    fig = _figure(scenario, runs, (11, 4))
    axes = fig.subplots(1, 2)
    first = next(iter(blends.values())).trace
    t_switch = first.t[first.info["switch"]]
    speeds = {
        f"blend {k:g} s": (r.trace.t, np.linalg.norm(r.trace.v, axis=1)) for k, r in blends.items()
    }
    _series_panel(
        axes[0],
        speeds,
        ylabel="||q̇|| (rad/s)",
        title="joint speed; the swap at the dotted line",
    )
    _series_panel(
        axes[1],
        {f"blend {k:g} s": (r.trace.t, r.trace.series["jump"]) for k, r in blends.items()},
        ylabel=r"$\|\dot q_k - \dot q_{k-1}\|$ (rad/s)",
        title="tick-to-tick jump of the joint velocity",
    )
    for ax in axes:
        ax.axvline(t_switch, color="k", ls=":", lw=1)
    return fig


def _obstacle_strategies(scenario: Scenario, runs: list[Run]) -> Figure:
    from hqp.formulas import OBSTACLE_FORMULAS, obstacle_velocity, transition_lambda

    from .kinematic import one_dor_scene

    strategies = _by(runs, "strategy")
    fig = _figure(scenario, runs, (12, 7))
    axes = fig.subplots(2, 2)
    first = next(iter(strategies.values())).trace
    d_m = first.info.get("d_m", 0.1)
    d = np.linspace(0.0, 0.5, 300)
    for n in (1, 2, 3):
        lam = [transition_lambda(x, d_m=d_m, n=n) for x in d]
        axes[0, 0].plot(d, lam, label=f"n = {n}")
    axes[0, 0].axvline(d_m, color="k", ls=":", lw=1, label="d_m")
    axes[0, 0].set_xlabel("||d₀|| (m)")
    axes[0, 0].set_ylabel("λ(d)")
    axes[0, 0].set_title("task-priority transition: λ(d) = (d_m / ||d||)ⁿ, 1 below d_m", fontsize=9)
    axes[0, 0].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    J, xd, t = one_dor_scene()
    kw = {"J_o": t.J_o, "xd_o": t.xd_o, "J_do": t.J_do, "xd_do": t.xd_do}
    gaps_obstacle, gaps_primary = [], []
    for formula in OBSTACLE_FORMULAS:
        v = obstacle_velocity(formula, J, xd, **kw)
        gaps_obstacle.append(float(np.linalg.norm(t.J_do @ v - t.xd_do)))
        gaps_primary.append(float(np.linalg.norm(J @ v - xd)))
    x = np.arange(len(OBSTACLE_FORMULAS))
    ax = axes[0, 1]
    ax.bar(
        x - 0.2,
        np.maximum(gaps_obstacle, 1e-16),
        0.4,
        label=r"$\|J_{do}\dot q - \dot x_{do}\|$ (m/s)",
    )
    ax.bar(
        x + 0.2, np.maximum(gaps_primary, 1e-16), 0.4, label=r"$\|J\dot q - \dot x\|$ (pose rows)"
    )
    ax.set_yscale("log")
    ax.set_xticks(x, OBSTACLE_FORMULAS)
    ax.set_title("Panda, pose task, 1 DOR left, one critical point (λ = 1)", fontsize=9)
    ax.legend(fontsize=7)
    _series_panel(
        axes[1, 0],
        {s: (r.trace.t, r.trace.series["distance"]) for s, r in strategies.items()},
        ylabel="ball to arm (m)",
        title="planar arm, links passing the ball",
        hlines=[(0.05, "d_safe")],
    )
    _series_panel(
        axes[1, 1],
        {s: (r.trace.t, r.trace.errors["tracking"]) for s, r in strategies.items()},
        ylabel="tracking error (m)",
        log=True,
    )
    return fig


def _inset(polygon: np.ndarray, margin: float) -> np.ndarray:
    """The convex CCW polygon with every edge moved ``margin`` (m) inwards."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, polygon) - margin
    out = []
    for i in range(len(polygon)):  # vertex i: edges i - 1 and i meet
        n = np.stack([normals[i - 1], normals[i]])
        out.append(np.linalg.solve(n, [offsets[i - 1], offsets[i]]))
    return np.array(out)


def _polygon_panel(ax: Any, polygon: np.ndarray, margin: float, com: np.ndarray, title: str):
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(polygon, closed=True, fill=False, color="k", lw=1.2, label="support"))
    inner = _inset(polygon, margin)
    ax.add_patch(
        Polygon(inner, closed=True, fill=False, color="k", ls="--", lw=0.8, label="margin")
    )
    ax.plot(com[:, 0], com[:, 1], color="tab:blue", lw=1.5, label="CoM (ground)")
    ax.plot(com[0, 0], com[0, 1], "o", color="tab:blue", ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)


def _com_tracking(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (12, 7.5))
    grid = fig.add_gridspec(2, max(len(orders), 1), height_ratios=[1.3, 1])
    for i, (order, run) in enumerate(orders.items()):
        tr = run.trace
        ax = fig.add_subplot(grid[0, i])
        _polygon_panel(ax, tr.info["polygon"], tr.info["margin"], tr.series["com"], "")
        hand = tr.series["hand"]
        ax.plot(hand[:, 0], hand[:, 1], color="tab:green", lw=1, label="hand (ground)")
        ax.plot(*tr.info["reach"][:2], "x", color="tab:red", ms=8, label="hand target")
        past = tr.series["past_margin"].max()
        ax.set_title(
            f"{order.replace('_', ' ')}: hand error {tr.errors['hand'][-1]:.2f} m, "
            f"CoM past margin {1000 * max(past, 0):.0f} mm",
            fontsize=9,
        )
        ax.set_xlim(-0.3, 1.1)
        ax.set_ylim(-0.4, 0.6)
        ax.legend(fontsize=6, loc="upper right")
    _series_panel(
        fig.add_subplot(grid[1, :]),
        {o: (r.trace.t, r.trace.errors["hand"]) for o, r in orders.items()},
        ylabel="hand error (m)",
    )
    return fig


def _skiing(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (11, 7))
    axes = fig.subplots(len(orders) + 1, 1, sharex=True)
    for ax, (order, run) in zip(axes, orders.items(), strict=False):
        tr = run.trace
        limit = tr.info["limit"]
        ax.plot(tr.t, tr.series["theta"], color="k", lw=0.8, ls="--", label="commanded θ")
        ax.plot(tr.t, tr.series["reached"], color="tab:blue", lw=1.5, label="reached θ")
        ax.axhline(limit, color="tab:red", lw=0.8, label="balance limit atan(edge/height)")
        ax.axhline(-limit, color="tab:red", lw=0.8)
        ax.set_ylabel("inclination (rad)")
        ax.set_title(order.replace("_", " "), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    _series_panel(
        axes[-1],
        {o: (r.trace.t, r.trace.series["past_margin"]) for o, r in orders.items()},
        ylabel="CoM past the margin (m)",
        hlines=[(0.0, "margin")],
    )
    return fig


def _quadruped(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (12, 7))
    grid = fig.add_gridspec(2, max(len(orders), 1), height_ratios=[1.2, 1])
    for i, (order, run) in enumerate(orders.items()):
        tr = run.trace
        ax = fig.add_subplot(grid[0, i])
        _polygon_panel(ax, tr.info["polygon"], tr.info["margin"], tr.series["com"], "")
        feet = tr.info["feet"]
        ax.plot(feet[:, 0], feet[:, 1], "s", color="k", ms=5, label="feet")
        ax.plot(feet[0, 0], feet[0, 1], "s", color="tab:orange", ms=7, label="swing foot")
        past = tr.series["past_margin"].max()
        ax.set_title(
            f"{order.replace('_', ' ')}: CoM past margin {1000 * max(past, 0):.0f} mm", fontsize=9
        )
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.55, 1.0))
    ax = fig.add_subplot(grid[1, : max(len(orders) - 1, 1)])
    _series_panel(
        ax,
        {o: (r.trace.t, r.trace.series["past_margin"]) for o, r in orders.items()},
        ylabel="CoM past the margin (m)",
        hlines=[(0.0, "margin")],
    )
    if len(orders) > 1:
        _series_panel(
            fig.add_subplot(grid[1, -1]),
            {o: (r.trace.t, r.trace.series["swing"][:, 2]) for o, r in orders.items()},
            ylabel="swing foot height (m)",
        )
    return fig


def _two_arms(scenario: Scenario, runs: list[Run]) -> Figure:
    orders = _by(runs, "order")
    fig = _figure(scenario, runs, (12, 4))
    axes = fig.subplots(1, 3)
    d_safe = next(iter(orders.values())).trace.info["d_safe"]
    _series_panel(
        axes[0],
        {o: (r.trace.t, r.trace.min_distance) for o, r in orders.items()},
        ylabel="closest self pair (m)",
        hlines=[(d_safe, "d_safe"), (0.0, "contact")],
    )
    for ax, who in zip(axes[1:], ("master", "slave"), strict=True):
        _series_panel(
            ax,
            {o: (r.trace.t, r.trace.errors[who]) for o, r in orders.items()},
            ylabel=f"{who} hand error (m)",
            log=True,
        )
    return fig


def _master_slave(scenario: Scenario, runs: list[Run]) -> Figure:
    run = runs[0]
    tr = run.trace
    fig = _figure(scenario, runs, (11, 4))
    axes = fig.subplots(1, 2)
    _series_panel(
        axes[0],
        {"master": (tr.t, tr.series["master"][:, 2]), "slave": (tr.t, tr.series["slave"][:, 2])},
        ylabel="hand height z (m)",
    )
    rel = np.linalg.norm(tr.series["relative"] - tr.info["offset"], axis=1)
    _series_panel(
        axes[1],
        {
            "slave's relative-pose error": (tr.t, tr.errors["slave"]),
            "relative position error": (tr.t, rel),
            "master error": (tr.t, tr.errors["master"]),
        },
        ylabel="error (m, rad)",
        log=True,
    )
    return fig


def _wrapped_segments(x: np.ndarray) -> list[np.ndarray]:
    """A joint-space polyline, densified, wrapped into [-π, π)², split where it jumps a turn."""
    x = np.asarray(x, dtype=float)
    if len(x) > 1:
        t = np.linspace(0.0, 1.0, 100)[:, None]
        x = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(x)])
    w = (x + math.pi) % (2 * math.pi) - math.pi
    cut = np.flatnonzero(np.abs(np.diff(w, axis=0)).max(axis=1) > math.pi) + 1
    return np.split(w, cut)


def _cspace(scenario: Scenario, runs: list[Run]) -> Figure:
    from .planning import A, B

    methods = _by(runs, "method")
    tr = next(iter(methods.values())).trace
    info = tr.info
    q1, q2 = info["axes"]
    extent = (q1[0], q1[-1], q2[0], q2[-1])
    fig = _figure(scenario, runs, (13, 4.6))
    axes = fig.subplots(1, 3)
    # workspace
    ax = axes[0]
    for q, style, label in ((A, "-o", "A"), (B, "-s", "B")):
        p = _planar_points(q)
        ax.plot(p[:, 0], p[:, 1], style, lw=3, label=label)
    (cx, cy, _), radius = info["ball"]
    ax.add_patch(_circle((cx, cy), radius, color="tab:red", alpha=0.6))
    ax.set_aspect("equal")
    ax.set_xlim(-1.1, 1.1)
    ax.set_ylim(-1.1, 1.1)
    ax.set_title("workspace: the arm at A and B, the ball", fontsize=9)
    ax.legend(fontsize=7)
    # ES, wavefront, path, online stall
    ax = axes[1]
    blocked = ~info["free"].T
    ax.imshow(blocked, origin="lower", extent=extent, cmap="Greys", alpha=0.5, aspect="auto")
    wave = np.where(np.isfinite(info["wavefront"]), info["wavefront"], np.nan)
    ax.contour(q1, q2, wave.T, levels=15, linewidths=0.6, cmap="viridis")
    if info["path_found"]:
        for seg in _wrapped_segments(info["path"]):
            ax.plot(seg[:, 0], seg[:, 1], color="tab:green", lw=2)
    if "online" in methods:
        q = methods["online"].trace.q
        for seg in _wrapped_segments(q):
            ax.plot(seg[:, 0], seg[:, 1], color="tab:orange", lw=2)
    ax.plot(*A, "o", color="k")
    ax.plot(*B, "s", color="k")
    ax.set_xlabel("q1 (rad)")
    ax.set_ylabel("q2 (rad)")
    ax.set_title(
        f"CS: C-obstacle (grey), wavefront, path (green); on-line stall (orange); "
        f"ES {100 * info['free_fraction']:.0f} %",
        fontsize=8,
    )
    # classic potential field
    ax = axes[2]
    U = np.log10(info["field"] + 1e-3)
    ax.contourf(q1, q2, U.T, levels=25, cmap="magma")
    ax.imshow(blocked, origin="lower", extent=extent, cmap="Greys", alpha=0.3, aspect="auto")
    if "potential_field" in methods:
        ptr = methods["potential_field"].trace
        x = ptr.q
        for seg in _wrapped_segments(x):
            ax.plot(seg[:, 0], seg[:, 1], color="cyan", lw=2)
        end = x[-1]
        ax.plot(end[0], end[1], "*", color="cyan", ms=14, label=f"stop: {ptr.info['reason']}")
        ax.legend(fontsize=7, loc="upper right")
    ax.plot(*A, "o", color="w")
    ax.plot(*B, "s", color="w")
    ax.set_xlabel("q1 (rad)")
    ax.set_title("classic potential field, log U (attractive + repulsive), descent", fontsize=8)
    return fig


def _torque(scenario: Scenario, runs: list[Run]) -> Figure:
    schemes = _by(runs, "scheme")
    fig = _figure(scenario, runs, (12, 4))
    axes = fig.subplots(1, 3)
    first = next(iter(schemes.values())).trace
    _series_panel(
        axes[0],
        {s: (r.trace.t, r.trace.series["elbow"]) for s, r in schemes.items()},
        ylabel="elbow to ball (m)",
        hlines=[(first.info["d_influence"], "d_influence")],
    )
    _series_panel(
        axes[1],
        {s: (r.trace.t, r.trace.errors["position"]) for s, r in schemes.items()},
        ylabel="hand position error (m)",
        log=True,
    )
    _series_panel(
        axes[2],
        {s: (r.trace.t, r.trace.errors["orientation"]) for s, r in schemes.items()},
        ylabel="hand orientation error (rad)",
        log=True,
    )
    return fig


#: Scenario name -> ``draw(scenario, runs) -> Figure`` (runs already selected).
FIGURES: dict[str, Callable[[Scenario, list[Run]], Figure]] = {
    "priority_swap": _priority_swap,
    "priority_swap_panda": _priority_swap_panda,
    "alpha_blend": _alpha_blend,
    "priority_switch": _priority_switch,
    "obstacle_strategies": _obstacle_strategies,
    "com_tracking": _com_tracking,
    "skiing": _skiing,
    "quadruped": _quadruped,
    "two_arms": _two_arms,
    "master_slave": _master_slave,
    "cspace_planning": _cspace,
    "torque_obstacle": _torque,
}


def scenario_figure(scenario: Scenario, runs: Sequence[Run]) -> Figure:
    """The lecture figure of ``scenario`` from its runs (see the module docstring).

    Raises:
        ValueError: No completed run of this scenario, or no figure for it.
    """
    own = _select([r for r in runs if r.scenario == scenario.name])
    if not own:
        raise ValueError(f"no completed run of scenario {scenario.name!r} to draw")
    draw = FIGURES.get(scenario.name)
    if draw is None:
        raise ValueError(f"scenario {scenario.name!r} has no figure")
    return draw(scenario, own)


# ---------------------------------------------------------------------- backends
def _variant(row: Any, varying: Sequence[str]) -> str:
    return ", ".join(f"{row[p]}" for p in varying) or "default"


def backends_figure(df: pd.DataFrame, scenario: str) -> Figure:
    """A scenario's key metrics by backend (mean over seeds, bars from min to max).

    Panels: the largest error of each goal task (posture excluded), the
    smallest distance, the largest velocity jump, the mean solve time; one
    bar per backend and parameter variant.
    """
    rows = df[(df["scenario"] == scenario) & (df["status"] == "ok")].copy()
    sc = get(scenario)
    params = [p.name for p in sc.parameters if rows[p.name].nunique(dropna=False) > 1]
    rows["variant"] = [_variant(r, params) for _, r in rows.iterrows()]
    rows["who"] = rows["backend"].fillna("-").astype(str) + [
        f" ({s})" if isinstance(s, str) else "" for s in rows["solver"]
    ]
    goals = [
        c
        for c in rows.columns
        if c.startswith("error_max[") and "posture" not in c and rows[c].notna().any()
    ][:2]
    metrics = [*goals, "min_distance", "velocity_jump_max", "solve_time_mean"]
    metrics = [m for m in metrics if m in rows and np.isfinite(rows[m].astype(float)).any()]
    fig = Figure(figsize=(3.4 * len(metrics), 4.2), dpi=_DPI, layout="constrained")
    fig.suptitle(f"{scenario}: by backend ({rows['seed'].nunique(dropna=False)} seed(s))")
    axes = np.atleast_1d(fig.subplots(1, len(metrics)))
    whos = list(dict.fromkeys(rows["who"]))
    variants = list(dict.fromkeys(rows["variant"]))
    width = 0.8 / max(len(variants), 1)
    for ax, metric in zip(axes, metrics, strict=True):
        for j, variant in enumerate(variants):
            sub = rows[rows["variant"] == variant]
            stats = sub.groupby("who", sort=False)[metric].agg(["mean", "min", "max"])
            stats = stats.reindex(whos)
            x = np.arange(len(whos)) + (j - (len(variants) - 1) / 2) * width
            mean, lo, hi = (
                np.where(np.isfinite(a), a, np.nan)
                for a in (stats[k].to_numpy(float) for k in ("mean", "min", "max"))
            )
            err = np.nan_to_num(np.vstack([mean - lo, hi - mean]))
            ax.bar(x, mean, width, yerr=err, label=variant, color=_COLORS[j % 6])
        ax.set_xticks(np.arange(len(whos)), whos, rotation=45, ha="right", fontsize=7)
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
        if metric in ("solve_time_mean",) or metric.startswith("error_max"):
            ax.set_yscale("log")
    axes[0].legend(fontsize=7)
    return fig


def _save(fig: Figure, path: Path, formats: Sequence[str]) -> list[Path]:
    """Save ``fig`` as ``path.<format>`` for each format; PNGs in 256 colours (a third the size)."""
    out = []
    for fmt in formats:
        target = path.with_suffix(f".{fmt}")
        if fmt == "png":
            from PIL import Image

            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", metadata={"Software": None})
            buffer.seek(0)
            with Image.open(buffer) as image:
                image.convert("RGB").quantize(colors=256).save(target, optimize=True)
        else:
            metadata = {"Date": None} if fmt in ("svg", "pdf") else {}
            fig.savefig(target, format=fmt, metadata=metadata)
        out.append(target)
    return out


def write_figures(
    runs: Sequence[Run], df: pd.DataFrame, folder: Path, *, formats: Sequence[str]
) -> list[Path]:
    """Save every scenario's lecture figure, and its backends figure when it ran under several.

    Files: ``<scenario>.<format>`` and ``<scenario>-backends.<format>`` in ``folder``.
    """
    written: list[Path] = []
    for name in dict.fromkeys(r.scenario for r in runs):
        scenario = get(name)
        own = [r for r in runs if r.scenario == name]
        if any(r.ok for r in own):
            written += _save(scenario_figure(scenario, own), folder / name, formats)
        rows = df[df["scenario"] == name]
        if rows["backend"].nunique() > 1:
            written += _save(backends_figure(df, name), folder / f"{name}-backends", formats)
    return written
