"""Step 2 of the lecture's off-line strategy: a continuous curve in ES from A to B.

:func:`plan_path` builds a potential field without local minima, the
wavefront (Dijkstra distance to the goal over the free cells of a
:class:`~hqp.planning.FreeSpace`, wrapping around at ±π for unlimited revolute
joints), descends it from the start, and shortcuts the result; every segment
of the returned :class:`PathResult` is certified collision-free.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from hqp._checks import readonly
from hqp.errors import (
    ConfigurationInCollisionError,
    InvalidConfigurationError,
    InvalidOptionError,
    StaleStateError,
)

from .space import _TURN, FreeSpace, _segment_clear

__all__ = ["PathResult", "plan_path"]


@dataclass(frozen=True, repr=False, eq=False)
class PathResult:
    """A path found (or not) by :func:`plan_path`.

    Attributes:
        found: Whether a collision-free path joins the start and the goal.
        waypoints: (k, nq) configurations, the start first and the goal last,
            joined by straight joint-space segments, every one certified
            collision-free. Periodic joints are unwrapped (continuous), so the
            last waypoint equals the goal modulo one turn on those joints
            (exactly the goal elsewhere). (0, nq) when not found.
        length: Joint-space length of the path, sum of the segments' Euclidean
            norms over the planned joints (rad; m for prismatic joints); inf
            when not found.
        grid_length: Length of the path through the grid before smoothing
            (inf when not found).
        reason: Why no path was found; ``None`` when found.
        potential: The navigation function: distance (rad) from each cell to
            the goal through certified edges, inf where unreachable or not free
            (read-only, shape ``space.shape``).
        cells: Number of grid cells the path visits (0 when not found).
        plan_time: Wall time of the search, descent and smoothing (s).
        joints: Names of the planned joints (the columns of :attr:`joint_waypoints`).
    """

    found: bool
    waypoints: np.ndarray
    length: float
    grid_length: float
    reason: str | None
    potential: np.ndarray
    cells: int
    plan_time: float
    joints: tuple[str, ...]
    _q_indices: tuple[int, ...] = field(repr=False)

    @property
    def joint_waypoints(self) -> np.ndarray:
        """(k, dim) planned-joint coordinates of the waypoints."""
        return self.waypoints[:, list(self._q_indices)]

    def point_at(self, s: float) -> np.ndarray:
        """Configuration (nq,) at arc length ``s`` (rad) along the path, clamped to its ends.

        Linear interpolation between waypoints; ``s`` is measured as
        :attr:`length` is. Use it to move a posture target along the path.

        Raises:
            InvalidOptionError: No path was found, or ``s`` is not a finite number.
        """
        if not self.found:
            raise InvalidOptionError(f"no path to sample: {self.reason}")
        try:
            s = float(s)
        except (TypeError, ValueError):
            raise InvalidOptionError(f"s must be a number (rad), got {s!r}") from None
        if not math.isfinite(s):
            raise InvalidOptionError(f"s must be finite (rad), got {s}")
        x = self.joint_waypoints
        seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        q = np.array(self.waypoints[-1 if s >= cum[-1] else 0])
        if 0.0 < s < cum[-1]:
            k = int(np.searchsorted(cum, s, side="right") - 1)
            t = (s - cum[k]) / seg[k] if seg[k] > 0 else 0.0
            q = (1.0 - t) * self.waypoints[k] + t * self.waypoints[k + 1]
        return q

    def __repr__(self) -> str:
        if not self.found:
            return f"PathResult(found=False, reason={self.reason!r})"
        return (
            f"PathResult(found=True, {len(self.waypoints)} waypoints, length={self.length:.3f} "
            f"rad, grid_length={self.grid_length:.3f} rad, {self.cells} cells)"
        )


def _check_endpoint(space: FreeSpace, value: Any, what: str) -> np.ndarray:
    """Planned coordinates (dim,) of a start or goal, or raise (nothing is changed)."""
    robot = space.robot
    dim, nq = space.dim, robot.nq
    try:
        raw = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidConfigurationError(
            f"plan_path: {what} is not a numeric vector: {value!r}"
        ) from None
    if raw.ndim != 1 or raw.shape[0] not in (dim, nq):
        sizes = f"{dim}" if dim == nq else f"{dim} (the planned joints) or nq = {nq}"
        raise InvalidConfigurationError(
            f"plan_path: {what} has shape {raw.shape}, expected a vector of length {sizes}"
        )
    if not np.isfinite(raw).all():
        k = int(np.argmax(~np.isfinite(raw)))
        raise InvalidConfigurationError(f"plan_path: {what}[{k}] is {raw[k]} (must be finite)")
    if raw.shape[0] == dim:
        x = raw
    else:
        others = np.ones(nq, dtype=bool)
        others[list(space.q_indices)] = False
        gap = np.abs(raw - space.reference) * others
        if gap.max(initial=0.0) > 1e-9:
            k = int(np.argmax(gap))
            raise InvalidConfigurationError(
                f"plan_path: {what}[{k}] = {raw[k]} differs from the space's reference "
                f"{space.reference[k]}, and joint {k} is not planned"
            )
        x = raw[list(space.q_indices)]
    for k in range(dim):
        lo, hi = space.bounds[k]
        if not space.wrap[k] and not (lo <= x[k] <= hi):
            raise InvalidConfigurationError(
                f"plan_path: {what} {space.joints[k]} = {x[k]:.6g} is outside the grid's "
                f"bounds [{lo:.6g}, {hi:.6g}]"
            )
    q = space.configuration(x)
    state = space.robot.state(q)
    pairs = state.distances(space.obstacles) if space.obstacles else []
    selfs = state.self_distances() if space._self_rows else []
    if pairs and pairs[0].distance <= space.clearance:
        p = pairs[0]
        raise ConfigurationInCollisionError(
            f"plan_path: {what} q = {np.round(x, 4).tolist()} is in collision: {p.body} is "
            f"{p.distance:.4g} m from {p.other} (clearance {space.clearance} m), at "
            f"{np.round(p.point, 4).tolist()} m in the world frame"
        )
    if selfs and selfs[0].distance <= 0.0:
        p = selfs[0]
        raise ConfigurationInCollisionError(
            f"plan_path: {what} q = {np.round(x, 4).tolist()} is in self-collision: "
            f"{p.body} and {p.other} are {p.distance:.4g} m apart, at "
            f"{np.round(p.point, 4).tolist()} m in the world frame"
        )
    return x


def _nearest_image(space: FreeSpace, x: np.ndarray, near: np.ndarray) -> np.ndarray:
    """``x`` shifted by whole turns on periodic axes to be closest to ``near``."""
    out = np.array(x, dtype=float)
    for k in range(space.dim):
        if space.wrap[k]:
            out[k] = near[k] + math.remainder(x[k] - near[k], _TURN)
    return out


def _connections(space: FreeSpace, x: np.ndarray) -> list[tuple[int, float]]:
    """Free cells near ``x`` reachable from it by a certified segment: ``(flat, length)``."""
    home = space.cell(x)
    out = []
    for o in itertools.product((-1, 0, 1), repeat=space.dim):
        index = []
        for k, (i, d) in enumerate(zip(home, o, strict=True)):
            n = space.shape[k]
            j = i + d
            if space.wrap[k]:
                j %= n
            elif not 0 <= j < n:
                break
            index.append(j)
        else:
            if not space.free[tuple(index)]:
                continue
            c = _nearest_image(space, space.centre(index), x)
            if _segment_clear(space, x, c):
                flat = int(np.ravel_multi_index(tuple(index), space.shape))
                out.append((flat, float(np.linalg.norm(c - x))))
    return out


def _length(x: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum()) if len(x) > 1 else 0.0


def _shortcut(space: FreeSpace, x: np.ndarray) -> np.ndarray:
    """Greedy shortcuts: from each anchor, the farthest waypoint a certified segment reaches."""
    out = [x[0]]
    i, last = 0, len(x) - 1
    while i < last:
        j = i + 1
        while j < last and _segment_clear(space, x[i], x[j + 1]):
            j += 1
        out.append(x[j])
        i = j
    return np.array(out)


def _not_found(space: FreeSpace, reason: str, potential: np.ndarray, t0: float) -> PathResult:
    return PathResult(
        found=False,
        waypoints=readonly(np.zeros((0, space.robot.nq))),
        length=math.inf,
        grid_length=math.inf,
        reason=reason,
        potential=readonly(potential),
        cells=0,
        plan_time=time.perf_counter() - t0,
        joints=space.joints,
        _q_indices=space.q_indices,
    )


def plan_path(space: FreeSpace, start: Any, goal: Any, *, smooth: bool = True) -> PathResult:
    """Step 2 of the lecture's off-line strategy: a continuous curve in ES from A to B.

    The potential field is the wavefront (navigation function) ``phi``: the
    Dijkstra distance (rad, Euclidean steps between neighbouring cell centres,
    all ``3**dim - 1`` neighbours, across +-pi on periodic axes) from the goal
    to every free cell through certified edges (see the module docstring). It
    has no local minimum but the goal, so descending it from the start (each
    step to the neighbour ``n`` minimising ``w(c, n) + phi(n)``, Dijkstra's
    predecessor) reaches the goal whenever ES connects them at this resolution.
    The start and the goal join the grid by certified straight segments to
    nearby free cell centres. With ``smooth``, greedy shortcuts replace runs of
    waypoints by single segments, each certified collision-free.

    The coal queries run on ``space.robot`` (the space's own clone): plan in
    one space from one thread at a time.

    Args:
        space: The empty space from :func:`free_space`.
        start: Configuration A: the planned joints (dim,) or a full ``q`` (nq,)
            whose other joints equal ``space.reference``.
        goal: Configuration B, likewise. Periodic joints accept any angle.
        smooth: Shorten the grid path by certified shortcuts.

    Returns:
        A :class:`PathResult`; ``found=False`` with a ``reason`` when no path
        exists in the sampled ES (a goal enclosed by C-obstacles is a normal result).

    Raises:
        InvalidConfigurationError: ``start`` or ``goal`` has the wrong size, a
            NaN/inf entry, lies outside the bounds of a non-periodic axis, or
            differs from ``space.reference`` on a joint that is not planned.
        ConfigurationInCollisionError: ``start`` or ``goal`` is itself in
            collision (the message names the body, the obstacle and the point).
        StaleStateError: An obstacle moved since ``space`` was built.
    """
    t0 = time.perf_counter()
    for ob, pose in zip(space.obstacles, space._poses, strict=True):
        if not np.array_equal(ob.pose.homogeneous, pose):
            raise StaleStateError(
                f"plan_path: obstacle {ob.name!r} moved since free_space() sampled this space; "
                "build a new one"
            )
    xs = _check_endpoint(space, start, "start")
    xg = _check_endpoint(space, goal, "goal")
    n = space.n_cells
    unreached = np.full(space.shape, math.inf)
    goal_links = _connections(space, xg)
    if not goal_links:
        return _not_found(
            space,
            f"the goal is free (margin {space.margin_at(xg):.4g} m) but no neighbouring free "
            "cell centre is reachable from it by a certified segment: refine the grid",
            unreached,
            t0,
        )
    start_links = _connections(space, xs)
    if not start_links:
        return _not_found(
            space,
            f"the start is free (margin {space.margin_at(xs):.4g} m) but no neighbouring free "
            "cell centre is reachable from it by a certified segment: refine the grid",
            unreached,
            t0,
        )
    # The goal is a virtual node n, joined to its cells by their segment lengths.
    g = space._graph.tocoo()
    extra_rows = np.array([c for c, _ in goal_links])
    extra_w = np.array([max(w, 1e-12) for _, w in goal_links])
    graph = coo_matrix(
        (
            np.concatenate([g.data, extra_w]),
            (
                np.concatenate([g.row, extra_rows]),
                np.concatenate([g.col, np.full(extra_rows.size, n)]),
            ),
        ),
        shape=(n + 1, n + 1),
    ).tocsr()
    phi, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
    potential = phi[:n].reshape(space.shape)
    totals = [w + phi[c] for c, w in start_links]
    best = int(np.argmin(totals))
    if not math.isfinite(totals[best]):
        _, labels = connected_components(space._loose_graph, directed=False)
        start_comp = {labels[c] for c, _ in start_links}
        goal_comp = {labels[c] for c, _ in goal_links}
        if start_comp & goal_comp:
            reason = (
                "the free cells of the start and the goal connect only through edges too "
                "close to obstacles to certify at this resolution (a passage narrower than "
                "about one cell): refine the grid"
            )
        else:
            size = int(np.isin(labels[:n], list(start_comp)).sum())
            reason = (
                "the goal is not connected to the start in the sampled empty space: the "
                f"start's component has {size} of the {int(space.free.sum())} free cells "
                "and C-obstacles enclose the goal's"
            )
        return _not_found(space, reason, potential, t0)
    cells = [start_links[best][0]]
    while pred[cells[-1]] != n:
        cells.append(int(pred[cells[-1]]))
    points = [xs]
    for c in cells:
        centre = space.centre(np.unravel_index(c, space.shape))
        points.append(_nearest_image(space, centre, points[-1]))
    points.append(_nearest_image(space, xg, points[-1]))
    x = np.array(points)
    grid_length = _length(x)
    if smooth:
        x = _shortcut(space, x)
    waypoints = np.repeat(space.reference[None, :], len(x), axis=0)
    waypoints[:, list(space.q_indices)] = x
    return PathResult(
        found=True,
        waypoints=readonly(waypoints),
        length=_length(x),
        grid_length=grid_length,
        reason=None,
        potential=readonly(potential),
        cells=len(cells),
        plan_time=time.perf_counter() - t0,
        joints=space.joints,
        _q_indices=space.q_indices,
    )
