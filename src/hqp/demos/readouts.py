"""The readouts: a rolling history, plots with fixed or robust axes, the status table, CSV.

* :class:`History` keeps the last ``seconds`` of readout samples (10 a
  second). Paused, nothing is appended: the plots freeze.
* Task errors are plotted **divided by their tolerance, on a log axis**
  (10⁻³ … 10³) with a line at 1: below it met, above it not; a 2.2 rad
  posture error no longer flattens a 0.15 m tracking error.
* The distance axis is fixed, −5 cm (a penetration) to a little beyond
  ``d_influence`` (pairs farther away are not computed), with ``d_safe`` and
  ``d_influence`` lines;
  the loop-rate axis is 0 to 1.2 × the target rate; the solve/tick-time
  axis is the p99 of the history rounded up to 1-2-5, so a 300 ms spike
  cannot squash the usual 2 ms.
* :func:`status_html` is the table at the top of the readouts: the backend
  (or the formula in force), each entry's verdict as a coloured badge with
  its figure and tolerance, the ghost's, and the banner when the loop runs
  below 90 % of its rate.
"""

from __future__ import annotations

import csv
import html
import io
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .verdicts import Verdict, format_figure

__all__ = [
    "BEHIND",
    "ERROR_FLOOR",
    "PLOT_COLORS",
    "History",
    "Sample",
    "behind_text",
    "formula_note",
    "method_text",
    "nice_ceiling",
    "robust_range",
    "status_html",
    "status_text",
]

#: Smallest error / tolerance plotted (log axis floor).
ERROR_FLOOR = 1e-3
#: Lower end of the distance axis (m): a penetration shows below 0.
DISTANCE_FLOOR = -0.05
ERROR_CEILING = 1e3
PLOT_COLORS = (
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
)  # fmt: skip
GHOST_SUFFIX = " (ghost)"
#: Below this fraction of its rate, the loop shows a banner.
BEHIND = 0.9


@dataclass(frozen=True)
class Sample:
    """One readout (10 a second).

    Attributes:
        t: Controller time (s): paused time does not count.
        errors: Entry name -> figure (task ‖e‖, limit violation).
        min_distance: Smallest watched distance (m), inf if none close.
        solve_ms: Solve (or simulation) time of the last step (ms).
        tick_ms: p50 of the tick time (ms).
        rate_hz: Achieved loop rate (Hz).
        target_hz: The rate asked for (Hz).
        ghost_errors: The ghost's figures (empty without a ghost).
        ghost_min_distance: The ghost's smallest distance.
        ghost_solve_ms: The ghost's solve time.
    """

    t: float
    errors: Mapping[str, float]
    min_distance: float
    solve_ms: float
    tick_ms: float
    rate_hz: float
    target_hz: float
    ghost_errors: Mapping[str, float] = field(default_factory=dict)
    ghost_min_distance: float = math.inf
    ghost_solve_ms: float = math.nan


def nice_ceiling(x: float) -> float:
    """The smallest 1, 2 or 5 × 10ᵏ at or above ``x`` (> 0)."""
    if not math.isfinite(x) or x <= 0:
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= x * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)  # pragma: no cover


def robust_range(values: Sequence[float], *, quantile: float = 99.0, floor: float = 1.0) -> float:
    """Upper axis limit: the ``quantile`` of the finite values, rounded up to 1-2-5 (≥ floor)."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return nice_ceiling(floor)
    return nice_ceiling(max(float(np.percentile(v, quantile)) * 1.1, floor))


class History:
    """The last ``seconds`` of :class:`Sample` s."""

    def __init__(self, *, seconds: float = 20.0, rate: float = 10.0) -> None:
        self._samples: deque[Sample] = deque(maxlen=max(2, int(seconds * rate)))

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        """Forget every sample."""
        self._samples.clear()

    def append(self, sample: Sample) -> None:
        """Add a sample (the oldest goes when full)."""
        self._samples.append(sample)

    @property
    def samples(self) -> list[Sample]:
        """The samples, oldest first (a copy)."""
        return list(self._samples)

    def csv(self, entries: Sequence[str], *, ghost: bool = False) -> str:
        """The history as CSV: time, each entry's figure, distances, times, rates, the ghost's."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        header = ["t_s", *entries, "min_distance_m", "solve_ms", "tick_p50_ms", "rate_hz",
                  "target_hz"]  # fmt: skip
        if ghost:
            header += [f"{n}{GHOST_SUFFIX}" for n in entries]
            header += [f"min_distance_m{GHOST_SUFFIX}", f"solve_ms{GHOST_SUFFIX}"]
        writer.writerow(header)
        for s in self._samples:
            row: list[Any] = [f"{s.t:.3f}"]
            row += [_g(s.errors.get(n, math.nan)) for n in entries]
            row += [_g(s.min_distance), _g(s.solve_ms), _g(s.tick_ms), _g(s.rate_hz),
                    _g(s.target_hz)]  # fmt: skip
            if ghost:
                row += [_g(s.ghost_errors.get(n, math.nan)) for n in entries]
                row += [_g(s.ghost_min_distance), _g(s.ghost_solve_ms)]
            writer.writerow(row)
        return out.getvalue()

    def series(
        self, entries: Sequence[Any], *, ghost_entries: Sequence[Any] = ()
    ) -> dict[str, tuple[np.ndarray, ...]]:
        """Plot data: ``"errors"`` (÷ tolerance), ``"distance"``, ``"solve"``, ``"rate"``."""
        h = self._samples
        t = np.array([s.t for s in h])

        def normalised(name: str, tol: float, ghost: bool) -> np.ndarray:
            key = "ghost_errors" if ghost else "errors"
            v = np.array([getattr(s, key).get(name, math.nan) for s in h], dtype=float)
            return np.clip(v / max(tol, 1e-12), ERROR_FLOOR, ERROR_CEILING)

        errors = [normalised(e.name, e.tolerance, False) for e in entries]
        errors += [normalised(e.name, e.tolerance, True) for e in ghost_entries]
        ones = np.ones_like(t)
        return {
            "errors": (t, *errors, ones),
            "distance": (
                t,
                np.array([s.min_distance for s in h]),
                *((np.array([s.ghost_min_distance for s in h]),) if ghost_entries else ()),
            ),
            "solve": (
                t,
                np.array([s.solve_ms for s in h]),
                np.array([s.tick_ms for s in h]),
                *((np.array([s.ghost_solve_ms for s in h]),) if ghost_entries else ()),
            ),
            "rate": (t, np.array([s.rate_hz for s in h]), np.array([s.target_hz for s in h])),
        }


def _g(x: float) -> str:
    return "" if not math.isfinite(x) else f"{x:.6g}"


# ------------------------------------------------------------------------------ status
def behind_text(snap: Any, rate: float) -> str | None:
    """The banner's text when the loop makes less than :data:`BEHIND` of ``rate``, else ``None``.

    Only after half a second of measurement (20 ticks at least).
    """
    measured = snap.ticks / snap.rate_hz if snap.rate_hz > 0 else 0.0  # seconds
    if snap.ticks < 20 or measured < 0.5 or snap.rate_hz >= BEHIND * rate:
        return None
    period = 1e3 / max(snap.rate_hz, 1e-9)
    return (
        f"Loop behind: {snap.rate_hz:.0f} Hz of {rate:g} Hz. Motion stays in real "
        f"time: each tick integrates the measured period (~{period:.1f} ms)."
    )


def method_text(options: Any) -> str:
    """What computes the velocity: the backend (and QP solver), the formula, or the scheme."""
    from hqp.qp import DEFAULT_SOLVER

    from .panel import FORMULA_LABEL

    if hasattr(options, "scheme"):
        return f"Torque scheme: {options.scheme}"
    if options.obstacle_formula is not None:
        return f"Formula: {FORMULA_LABEL[options.obstacle_formula]} (backend unused)"
    what = f"Backend: {options.backend}"
    if options.backend == "hqp":
        what += f" ({options.solver or DEFAULT_SOLVER})"
    return what


def formula_note(formula: str, primary: str) -> str:
    """The note shown while one of the lecture's obstacle formulas is in force."""
    from .panel import FORMULA_LABEL

    return (
        f"Formula {FORMULA_LABEL[formula]} in force: the priority order does not apply. "
        f"Primary task: {primary}; collision limits enter by the formula; "
        "the other tasks follow in their null space."
    )


def status_text(snap: Any, last: Any, options: Any, scene: Any, *, plan: str = "") -> str:
    """The markdown under the plots: loop figures, solve time, smallest distance, plan."""
    lines = [f"**Loop** {snap.describe()}"]
    if last is not None:
        blend = "" if last.blend >= 1.0 else f" · blending {100 * last.blend:.0f} %"
        lines.append(f"**Solve** {method_text(options)}: {1e3 * last.solve_time:.2f} ms{blend}")
        if scene.collision_tasks:
            d = last.min_distance
            ds = scene.collision_tasks[0].d_safe
            shown = "clear" if math.isinf(d) else f"{d:.3f} m"
            flag = " ⚠ below d_safe" if d < ds else ""
            lines.append(f"**Smallest distance** {shown} (d_safe {ds:.3f} m){flag}")
    if plan:
        lines.append(f"**Plan** {plan}")
    return "  \n".join(lines)


def _badge(v: Verdict) -> str:
    return (
        f'<span class="hqp-badge" data-state="{html.escape(v.state)}" style="background:'
        f"{v.color};color:white;border-radius:4px;padding:0 5px;white-space:nowrap;"
        f'font-weight:600">{v.symbol} {html.escape(v.state)}</span>'
    )


def _figure(v: Verdict) -> str:
    figure = format_figure(v.figure, v.unit)
    tol = format_figure(v.tolerance, v.unit)
    if v.kind == "constraint":
        text = "" if v.figure <= v.tolerance else f"violated by {figure}; "
        text += html.escape(v.detail) if v.detail else "held"
        text += f" <span style='color:#999'>(tol. {tol})</span>"
    else:
        text = f"‖e‖ {figure} <span style='color:#999'>(met ≤ {tol})</span>"
        if v.to:
            text += f"<br><i>to {html.escape(', '.join(v.to))}</i>"
    return text


def verdict_table(verdicts: Sequence[Verdict], *, levels: Mapping[str, int], dim: bool) -> str:
    """The entries, their badges and their figures, as an HTML table."""
    rows = []
    for v in verdicts:
        level = levels.get(v.name)
        number = "" if level is None else f"{level + 1}."
        style = "opacity:0.55;" if dim and v.kind != "constraint" else ""
        rows.append(
            f'<tr class="hqp-row" data-name="{html.escape(v.name)}" data-state="{v.state}" '
            f'style="{style}"><td style="padding-right:4px;color:#888">{number}</td>'
            f"<td>{html.escape(v.name)}</td><td>{_badge(v)}</td>"
            f'<td style="font-size:0.85em;color:#444">{_figure(v)}</td></tr>'
        )
    return (
        '<table style="width:100%;border-collapse:collapse;font-size:0.85em;line-height:1.5">'
        + "".join(rows)
        + "</table>"
    )


def status_html(
    *,
    method: str,
    method_note: str,
    verdicts: Sequence[Verdict],
    levels: Mapping[str, int],
    formula_note: str | None,
    behind: str | None,
    ghost_method: str | None = None,
    ghost_verdicts: Sequence[Verdict] = (),
    paused: bool = False,
    error: str | None = None,
) -> str:
    """The status block at the top of the readouts (see the module docstring)."""
    parts = ['<div class="hqp-status" style="font-size:0.92em">']
    if behind:
        parts.append(
            '<div class="hqp-behind" style="background:#c62828;color:white;padding:4px 6px;'
            f'border-radius:4px;margin-bottom:4px;font-weight:600">⚠ {html.escape(behind)}</div>'
        )
    if paused:
        parts.append(
            '<div class="hqp-paused" style="background:#555;color:white;padding:2px 6px;'
            'border-radius:4px;margin-bottom:4px">⏸ Paused (space to resume, s to step)</div>'
        )
    parts.append(
        f'<div class="hqp-method"><b>{html.escape(method)}</b> '
        f'<span style="color:#555">{html.escape(method_note)}</span></div>'
    )
    if formula_note:
        parts.append(
            '<div class="hqp-formula" style="background:#fff3cd;border-left:4px solid #e0a800;'
            f'padding:2px 6px;margin:3px 0">{html.escape(formula_note)}</div>'
        )
    parts.append(verdict_table(verdicts, levels=levels, dim=formula_note is not None))
    if ghost_method is not None:
        bad = [v for v in ghost_verdicts if v.bad]
        summary = (
            ", ".join(f"{html.escape(v.name)} {_badge(v)}" for v in bad)
            if bad
            else "every task met or converging, every limit held"
        )
        parts.append(
            '<div class="hqp-ghost" style="margin-top:4px;border-left:4px solid #8c4de6;'
            f'padding:2px 6px"><b>Ghost</b> ({html.escape(ghost_method)}): {summary}</div>'
        )
    if error:
        parts.append(
            f'<div class="hqp-error" style="color:#c62828">Last error: {html.escape(error)}</div>'
        )
    parts.append("</div>")
    return "".join(parts)


# ------------------------------------------------------------------------------- plots
def plot_entries(scene: Any) -> list[Any]:
    """The entries plotted: limits, the tracked tasks and the posture (held feet are not)."""
    tracked = {t.name for t in scene.tracking}
    posture = scene.posture.name if scene.posture is not None else None
    return [
        e for e in scene.entries
        if e.kind == "constraint" or e.name in tracked or e.name == posture
    ]  # fmt: skip


def ghost_plot_entries(scene: Any) -> list[Any]:
    """The ghost's entries plotted (dashed): the tracked tasks."""
    tracked = {t.name for t in scene.tracking}
    return [e for e in scene.entries if e.name in tracked]


class Plots:
    """The readout plots: errors ÷ tolerance, loop rate, smallest distance, solve/tick time.

    A plot whose axis must change (the p99 of the solve time moved to another
    1-2-5 step, ``d_influence`` changed, the ghost came or went) is rebuilt
    rather than re-scaled: the viser client keeps a plot's x zoom across a
    change of its scales, which would leave it zoomed on the first seconds.

    Args:
        gui: ``server.gui``.
        folder: The readouts folder (the plots go inside it).
        scene: The scene.
    """

    def __init__(self, gui: Any, folder: Any, scene: Any) -> None:
        self.gui = gui
        self.folder = folder
        self.scene = scene
        self.handles: dict[str, Any] = {}
        self._ranges: dict[str, tuple[float, float]] = {}
        self._ghost = False
        self._mark: tuple[Any, ...] = ()

    def __getitem__(self, key: str) -> Any:
        return self.handles[key]

    def __contains__(self, key: object) -> bool:
        return key in self.handles

    def build(self, *, ghost: bool, rate: float) -> None:
        """(Re)build every plot."""
        self.remove()
        self._ghost = ghost
        self._ranges = {
            "rate": (0.0, round(1.2 * rate, 1)),
            "distance": self._distance_range(),
            "solve": (0.0, 5.0),
        }
        for key in ("errors", "rate", "distance", "solve"):
            self._add(key)

    def remove(self) -> None:
        """Remove every plot."""
        for handle in self.handles.values():
            handle.remove()
        self.handles.clear()
        self._mark = ()

    def _distance_range(self) -> tuple[float, float]:
        limits = self.scene.collision_tasks
        d_inf = max(c.d_influence for c in limits) if limits else 0.2
        return (DISTANCE_FLOOR, round(1.25 * d_inf, 3))

    def _add(self, key: str) -> None:
        import viser.uplot as uplot

        scene = self.scene
        legend = uplot.Legend(live=False)
        x = uplot.Scale(time=False)

        def line(label: str, color: str, *, dashed: bool = False, width: float = 1.5):
            return uplot.Series(
                label=label, stroke=color, width=width, **({"dash": (6.0, 4.0)} if dashed else {})
            )

        def thin(label: str, color: str):
            return uplot.Series(label=label, stroke=color, width=1.0, dash=(2.0, 3.0))

        t = uplot.Series(label="t (s)")
        if key == "errors":
            entries = plot_entries(scene)
            colour = {e.name: PLOT_COLORS[i % len(PLOT_COLORS)] for i, e in enumerate(entries)}
            series = [t, *(line(e.name, colour[e.name]) for e in entries)]
            if self._ghost:
                series += [line(e.name + GHOST_SUFFIX, colour.get(e.name, "#8c4de6"), dashed=True)
                           for e in ghost_plot_entries(scene)]  # fmt: skip
            series.append(thin("tolerance", "#666"))
            handle = self.gui.add_uplot(
                tuple(np.zeros(2) for _ in series), tuple(series),
                title="Errors ÷ tolerance (log; below 1: met)", aspect=2.2, legend=legend,
                scales={"x": x, "y": uplot.Scale(distr=3, log=10,
                                                 range=(ERROR_FLOOR, ERROR_CEILING))},
                order=1.0,
            )  # fmt: skip
        elif key == "rate":
            series = [t, line("rate", "#2ca02c"), thin("target", "#666")]
            handle = self.gui.add_uplot(
                tuple(np.zeros(2) for _ in series), tuple(series), title="Loop rate (Hz)",
                height=120, legend=legend,
                scales={"x": x, "y": uplot.Scale(range=self._ranges["rate"])}, order=2.0,
            )  # fmt: skip
        elif key == "distance":
            if not scene.collision_tasks:
                return
            series = [t, line("smallest", "#1f77b4")]
            if self._ghost:
                series.append(line("smallest" + GHOST_SUFFIX, "#8c4de6", dashed=True))
            series += [line("d_safe", "#d32f2f", width=1.0), thin("d_influence", "#e0a800")]
            handle = self.gui.add_uplot(
                tuple(np.zeros(2) for _ in series), tuple(series), title="Smallest distance (m)",
                aspect=3.0, legend=legend,
                scales={"x": x, "y": uplot.Scale(range=self._ranges["distance"])}, order=3.0,
            )  # fmt: skip
        else:
            series = [t, line("solve", "#1f77b4"), line("tick p50", "#d62728", width=1.0)]
            if self._ghost:
                series.append(line("solve" + GHOST_SUFFIX, "#8c4de6", dashed=True))
            handle = self.gui.add_uplot(
                tuple(np.zeros(2) for _ in series), tuple(series),
                title="Solve / tick time (ms; axis at the p99)", aspect=3.2, legend=legend,
                scales={"x": x, "y": uplot.Scale(range=self._ranges["solve"])}, order=4.0,
            )  # fmt: skip
        self.handles[key] = handle

    def _set_range(self, key: str, y_range: tuple[float, float]) -> None:
        if self._ranges.get(key) == y_range or key not in self.handles:
            return
        self._ranges[key] = y_range
        self.handles.pop(key).remove()
        with self.folder:
            self._add(key)

    def update(self, history: History, *, ghost: bool, rate: float) -> None:
        """Show the history (nothing new, e.g. paused: nothing is sent)."""
        samples = history.samples
        if ghost != self._ghost:
            with self.folder:
                self.build(ghost=ghost, rate=rate)
        if len(samples) < 2:
            return
        mark = (len(samples), samples[-1].t, ghost, rate)
        if mark == self._mark:
            return
        self._mark = mark
        scene = self.scene
        ghost_entries = ghost_plot_entries(scene) if ghost else []
        data = history.series(plot_entries(scene), ghost_entries=ghost_entries)
        self.handles["errors"].data = data["errors"]
        self._set_range("rate", (0.0, round(1.2 * rate, 1)))
        self.handles["rate"].data = data["rate"]
        if "distance" in self.handles:
            t, *d = data["distance"]
            c = scene.collision_tasks[0]
            cap = 1.25 * c.d_influence
            d = [np.clip(np.where(np.isfinite(v), v, cap), DISTANCE_FLOOR, cap) for v in d]
            self._set_range("distance", self._distance_range())
            self.handles["distance"].data = (
                t, *d, np.full_like(t, c.d_safe), np.full_like(t, c.d_influence),
            )  # fmt: skip
        values = [s.solve_ms for s in samples] + [s.tick_ms for s in samples]
        values += [s.ghost_solve_ms for s in samples]
        top, now = robust_range(values), self._ranges["solve"][1]
        # Rebuilt (see the class docstring) only when the p99 leaves [top/5, top]: a
        # 1-2-5 step either way is not worth a new plot.
        if top > now or top < now / 5.0:
            self._set_range("solve", (0.0, top))
        self.handles["solve"].data = data["solve"]
