"""Step 1 of the lecture's off-line strategy: the empty space ES of a few joints, on a grid.

:func:`free_space` samples a grid over the chosen joints and asks coal
(through :meth:`hqp.robots.RobotState.distances`) for the distance of every
robot body to every obstacle at each cell centre; :class:`FreeSpace` holds the
result and certifies straight joint-space segments collision-free (see
:mod:`hqp.planning` for the continuity argument).

Units: radians for revolute joints, metres for prismatic joints and distances.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.sparse import coo_matrix, csr_matrix

from hqp._checks import as_vector, readonly
from hqp.errors import InvalidConfigurationError, InvalidOptionError
from hqp.robots import Obstacle, Robot
from hqp.robots.obstacles import check_obstacles

__all__ = ["FreeSpace", "free_space"]

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_TURN = 2.0 * math.pi
_TURN_TOLERANCE = 1e-9
#: A segment whose margin falls to this (m) is not certified collision-free.
_MIN_MARGIN = 1e-6
#: Conservative-advancement steps before a segment is declared not certified.
_MAX_ADVANCE_STEPS = 5000


@dataclass(frozen=True, repr=False, eq=False)
class FreeSpace:
    """The empty space ES sampled on a grid over some joints (from :func:`free_space`).

    Cell ``i`` along joint ``k`` has its centre at ``axes[k][i] = lo_k + (i + 1/2) h_k``
    with ``h_k = cell_size[k] = (hi_k - lo_k) / resolution_k``. Arrays indexed by
    cell have shape :attr:`shape`, axis ``k`` for ``joints[k]``, and are read-only.

    Attributes:
        robot: A clone of the robot (its own Pinocchio workspace; the caller's
            states stay valid).
        obstacles: The obstacles; the space holds for the poses they had at
            construction (:func:`plan_path` refuses a space whose obstacles moved).
        joints: Names of the planned joints, in grid-axis order.
        q_indices: Index in ``q`` of each planned joint.
        bounds: ``(lo, hi)`` per planned joint (rad or m).
        wrap: Per planned joint, whether the axis is periodic (a revolute joint
            whose bounds span one full turn): cell ``n - 1`` neighbours cell 0.
        axes: Cell-centre coordinates per planned joint (rad or m).
        cell_size: Grid spacing per planned joint (rad or m).
        reference: Configuration (nq,) of the joints that are not planned.
        clearance: A cell is free when every body is more than this (m) from
            every obstacle.
        self_collision: Whether self-collision pairs count (free: distance > 0).
        free: Boolean ES mask, True where the cell centre is collision-free.
        margin: Slack (m) of the tightest constraint at each cell centre: the
            smallest of ``distance to the nearest obstacle - clearance`` over the
            bodies and of the self-pair distances; > 0 exactly on free cells.
        distance: Smallest robot-obstacle distance at each cell centre (m,
            signed, negative when penetrating; inf without obstacles).
        constraints: What each row of :attr:`reach` bounds: a collision body's
            name (its distance to every obstacle), then ``"a|b"`` per self pair.
        reach: (len(constraints), dim) ``r_gj``: bound (m/rad; 1 for a
            prismatic joint; 0 when joint ``j`` does not move it) on how far a
            point of the body is from joint ``j`` (a self pair: the sum of its
            bodies'). A segment ``dq`` moves the body by at most ``reach @ |dq|`` (m).
        build_time: Wall time of the sampling (s).
        certified_edges: Grid edges between free cells whose segment the margins
            certify collision-free (the graph :func:`plan_path` searches).
        uncertified_edges: Edges between free cells too close to obstacles for
            the margins to certify at this resolution (not used).
    """

    robot: Robot
    obstacles: tuple[Obstacle, ...]
    joints: tuple[str, ...]
    q_indices: tuple[int, ...]
    bounds: tuple[tuple[float, float], ...]
    wrap: tuple[bool, ...]
    axes: tuple[np.ndarray, ...]
    cell_size: np.ndarray
    reference: np.ndarray
    clearance: float
    self_collision: bool
    free: np.ndarray
    margin: np.ndarray
    distance: np.ndarray
    constraints: tuple[str, ...]
    reach: np.ndarray
    build_time: float
    certified_edges: int
    uncertified_edges: int
    _poses: tuple[np.ndarray, ...] = field(repr=False)
    _self_rows: dict[tuple[str, str], int] = field(repr=False)
    _graph: csr_matrix = field(repr=False)
    _loose_graph: csr_matrix = field(repr=False)

    # ------------------------------------------------------------------ shape
    @property
    def shape(self) -> tuple[int, ...]:
        """Number of cells along each planned joint."""
        return tuple(int(n) for n in self.free.shape)

    @property
    def dim(self) -> int:
        """Number of planned joints."""
        return len(self.joints)

    @property
    def n_cells(self) -> int:
        """Total number of cells."""
        return int(self.free.size)

    @property
    def free_fraction(self) -> float:
        """Fraction of the cells that are free, in [0, 1]."""
        return float(self.free.mean())

    # ------------------------------------------------------------------ coordinates
    def centre(self, index: Sequence[int]) -> np.ndarray:
        """Planned-joint coordinates (dim,) of the centre of cell ``index`` (rad or m)."""
        if len(index) != self.dim:
            raise InvalidOptionError(f"cell index has {len(index)} entries, expected {self.dim}")
        return np.array([ax[int(i)] for ax, i in zip(self.axes, index, strict=True)])

    def configuration(self, x: Any) -> np.ndarray:
        """Full configuration (nq,): :attr:`reference` with the planned joints set to ``x``.

        Raises:
            InvalidConfigurationError: ``x`` is not a finite (dim,) vector.
        """
        x = as_vector(x, "planned coordinates", error=InvalidConfigurationError, size=self.dim)
        q = np.array(self.reference)
        q[list(self.q_indices)] = x
        return q

    def cell(self, x: Any) -> tuple[int, ...]:
        """Index of the cell holding planned coordinates ``x`` (dim,).

        Periodic axes take ``x`` modulo one turn; other axes are clipped to the grid.
        """
        x = as_vector(x, "planned coordinates", error=InvalidConfigurationError, size=self.dim)
        out = []
        for k in range(self.dim):
            lo, _ = self.bounds[k]
            n = self.free.shape[k]
            i = math.floor((x[k] - lo) / self.cell_size[k])
            out.append(i % n if self.wrap[k] else min(max(i, 0), n - 1))
        return tuple(out)

    # ------------------------------------------------------------------ queries
    def margin_at(self, x: Any) -> float:
        """Margin (m) of planned coordinates ``x`` (dim,) from fresh coal distances.

        Same definition as :attr:`margin`: the slack of the tightest constraint.
        """
        return float(_slacks(self, self.configuration(x))[0].min())

    def is_free(self, x: Any) -> bool:
        """Whether planned coordinates ``x`` (dim,) are in ES (fresh coal distances)."""
        return self.margin_at(x) > 0.0

    def segment_is_free(self, x_from: Any, x_to: Any) -> bool:
        """Whether the straight segment between two planned points is certified in ES.

        Conservative advancement: at each point the slacks ``m_g`` (fresh coal
        distances) certify the next ``min_g m_g / W_g`` of the segment, ``W_g =
        sum_j r_gj |dx_j|``. ``False`` when a slack falls below 1e-6 m or after
        5000 steps, so ``True`` is a proof and ``False`` may be conservative.
        Coordinates are taken as given (no wrapping): the segment is the
        straight line between them.
        """
        a = as_vector(x_from, "x_from", error=InvalidConfigurationError, size=self.dim)
        b = as_vector(x_to, "x_to", error=InvalidConfigurationError, size=self.dim)
        return _segment_clear(self, a, b)

    def __repr__(self) -> str:
        dims = " x ".join(str(n) for n in self.shape)
        return (
            f"FreeSpace({self.robot.name!r}, joints={list(self.joints)}, {dims} cells, "
            f"free {100 * self.free_fraction:.1f}%, clearance={self.clearance} m, "
            f"{len(self.obstacles)} obstacles)"
        )


# ---------------------------------------------------------------------- free_space
def _check_obstacles(obstacles: Obstacle | Sequence[Obstacle]) -> tuple[Obstacle, ...]:
    if isinstance(obstacles, Obstacle):
        return (obstacles,)
    return check_obstacles(obstacles, "free_space")


def _planned_joints(robot: Robot, joints: Sequence[str] | None) -> list[int]:
    """Pinocchio joint ids of the planned joints (1-DoF revolute or prismatic)."""
    model = robot.model
    if joints is None:
        ids = [
            j
            for j in range(1, model.njoints)
            if model.joints[j].shortname() in _REVOLUTE | _PRISMATIC
        ]
        if not ids:
            raise InvalidOptionError(
                f"free_space: {robot.name} has no revolute or prismatic joint to plan"
            )
        return ids
    if isinstance(joints, str):
        joints = [joints]
    ids = []
    names = list(model.names)
    for name in joints:
        if not isinstance(name, str) or not model.existJointName(name):
            raise InvalidOptionError(
                f"free_space: {robot.name} has no joint {name!r}; joints: {', '.join(names[1:])}"
            )
        j = model.getJointId(name)
        kind = model.joints[j].shortname()
        if kind not in _REVOLUTE | _PRISMATIC:
            raise InvalidOptionError(
                f"free_space: joint {name!r} is a {kind}; only 1-DoF revolute and prismatic "
                "joints can be planned on a grid"
            )
        ids.append(j)
    if not ids or len(set(ids)) != len(ids):
        raise InvalidOptionError(f"free_space: joints must be distinct and non-empty, got {joints}")
    return ids


def _per_joint(value: Any, dim: int, what: str) -> list[Any]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        return [value] * dim
    values = list(value)
    if len(values) != dim:
        raise InvalidOptionError(f"free_space: {what} has {len(values)} entries, expected {dim}")
    return values


def _axis_setup(
    robot: Robot,
    ids: list[int],
    bounds: Any,
    wrap: Any,
    resolution: Any,
) -> tuple[list[tuple[float, float]], list[bool], list[int]]:
    model = robot.model
    dim = len(ids)
    bounds_in = [None] * dim if bounds is None else _per_joint(bounds, dim, "bounds")
    wraps_in = _per_joint(wrap, dim, "wrap")
    res_in = _per_joint(resolution, dim, "resolution")
    out_bounds, out_wrap, out_res = [], [], []
    for k, j in enumerate(ids):
        name = model.names[j]
        iq = model.joints[j].idx_q
        revolute = model.joints[j].shortname() in _REVOLUTE
        lo_lim, hi_lim = robot.position_lower[iq], robot.position_upper[iq]
        limited = bool(robot.limited[iq])
        full_turn = revolute and (not limited or hi_lim - lo_lim >= _TURN - _TURN_TOLERANCE)
        b = bounds_in[k]
        if b is None:
            if full_turn:
                lo, hi = -math.pi, math.pi
            elif limited:
                lo, hi = float(lo_lim), float(hi_lim)
            else:
                raise InvalidOptionError(
                    f"free_space: prismatic joint {name!r} has no limits; give bounds=(lo, hi) in m"
                )
        else:
            try:
                lo, hi = (float(v) for v in b)
            except (TypeError, ValueError):
                raise InvalidOptionError(
                    f"free_space: bounds for {name!r} must be a (lo, hi) pair, got {b!r}"
                ) from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InvalidOptionError(
                    f"free_space: bounds for {name!r} must be finite with lo < hi, got ({lo}, {hi})"
                )
            if revolute and hi - lo > _TURN + _TURN_TOLERANCE:
                raise InvalidOptionError(
                    f"free_space: bounds for {name!r} span {hi - lo:.6g} rad, more than one turn"
                )
            if not full_turn and limited and (lo < lo_lim or hi > hi_lim):
                raise InvalidOptionError(
                    f"free_space: bounds ({lo}, {hi}) for {name!r} leave its joint limits "
                    f"[{lo_lim}, {hi_lim}]"
                )
        spans_turn = revolute and abs((hi - lo) - _TURN) <= _TURN_TOLERANCE
        w = wraps_in[k]
        if w is None:
            w = full_turn and spans_turn
        elif not isinstance(w, (bool, np.bool_)):
            raise InvalidOptionError(f"free_space: wrap must be None or bool, got {w!r}")
        elif w and not (full_turn and spans_turn):
            raise InvalidOptionError(
                f"free_space: joint {name!r} cannot wrap: only a revolute joint without "
                "limits (or limits a full turn apart) whose bounds span one turn can"
            )
        n = res_in[k]
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)):
            raise InvalidOptionError(f"free_space: resolution must be an integer, got {n!r}")
        least = 4 if w else 2
        if n < least:
            raise InvalidOptionError(
                f"free_space: resolution {n} for {name!r} is below {least} cells"
            )
        out_bounds.append((lo, hi))
        out_wrap.append(bool(w))
        out_res.append(int(n))
    return out_bounds, out_wrap, out_res


def _constraints(robot: Robot, self_collision: bool) -> tuple[list[str], dict]:
    """Constraint names (bodies, then self pairs ``"a|b"``) and the self-pair rows."""
    names = list(robot.geometry_names)
    rows: dict[tuple[str, str], int] = {}
    if self_collision:
        for a, b in robot.self_collision_pairs:
            rows[(a, b)] = len(names)
            names.append(f"{a}|{b}")
    return names, rows


def _reach(
    robot: Robot,
    ids: list[int],
    reference: np.ndarray,
    bounds: list[tuple[float, float]],
    self_rows: dict[tuple[str, str], int],
) -> np.ndarray:
    """``r_gj``: a bound on the distance from planned joint ``j`` to any point of body ``g``.

    Along the chain from joint ``j`` to a body, the distance between successive
    joint origins is fixed for revolute joints and at most the placement plus
    the largest ``|q|`` for prismatic ones (planned: over its bounds; other
    joints: at ``reference``); add the body's bounding sphere in its joint frame.
    """
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, reference)
    planned = {j: bounds[k] for k, j in enumerate(ids)}
    link = np.zeros(model.njoints)  # distance from parent joint origin to joint origin
    for m in range(1, model.njoints):
        if m in planned and model.joints[m].shortname() in _PRISMATIC:
            lo, hi = planned[m]
            link[m] = np.linalg.norm(model.jointPlacements[m].translation) + max(abs(lo), abs(hi))
        else:
            link[m] = np.linalg.norm(data.liMi[m].translation)
    objects = list(robot.collision_model.geometryObjects)
    out = np.zeros((len(objects) + len(self_rows), len(ids)))
    for g, obj in enumerate(objects):
        chain = list(model.supports[obj.parentJoint])
        shape = obj.geometry
        shape.computeLocalAABB()
        body = float(
            np.linalg.norm(obj.placement.act(np.array(shape.aabb_center))) + shape.aabb_radius
        )
        for k, j in enumerate(ids):
            if j not in chain:
                continue
            if model.joints[j].shortname() in _PRISMATIC:
                out[g, k] = 1.0
            else:
                out[g, k] = sum(link[m] for m in chain[chain.index(j) + 1 :]) + body
    for (a, b), row in self_rows.items():
        out[row] = out[robot.geometry_id(a)] + out[robot.geometry_id(b)]
    return out


def _slacks(space: Any, q: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-constraint slacks (K,) (m) at full configuration ``q``, and the obstacle distance.

    Body ``g``: its distance to the nearest obstacle minus the clearance (inf
    without obstacles); self pair: its distance. From coal, no cut-off.
    """
    robot = space.robot
    state = robot.state(q)
    m = np.full(space.reach.shape[0], math.inf)
    # The arrays, not the pair objects: a grid asks this once per cell.
    arrays = state.distance_arrays(space.obstacles) if space.obstacles else None
    selfs = state.self_distances() if space._self_rows else []
    nearest = math.inf
    if arrays is not None:
        np.minimum.at(m, arrays.body, arrays.distance - space.clearance)
        nearest = float(arrays.distance.min())
    for p in selfs:
        m[space._self_rows[(p.body, p.other)]] = p.distance
    return m, nearest


def _offsets(dim: int) -> np.ndarray:
    """Neighbour offsets in {-1, 0, 1}^dim whose first non-zero entry is +1 (one per pair)."""
    out = [
        o
        for o in itertools.product((-1, 0, 1), repeat=dim)
        if any(o) and o[next(i for i, v in enumerate(o) if v)] == 1
    ]
    return np.array(out, dtype=int)


def _edges(
    shape: tuple[int, ...],
    wrap: list[bool],
    h: np.ndarray,
    reach: np.ndarray,
    free: np.ndarray,
    slacks: np.ndarray,
) -> tuple[csr_matrix, csr_matrix]:
    """The certified and the loose (free-to-free) neighbour graphs over the flat cells.

    ``slacks`` is (n_cells, K); an edge is certified when every constraint's
    slacks at its two ends exceed that constraint's sweep along it.
    """
    n = int(np.prod(shape))
    idx = np.indices(shape).reshape(len(shape), -1)
    flat_free = free.ravel()
    rows, cols, weights, certified = [], [], [], []
    for o in _offsets(len(shape)):
        nb = idx + o[:, None]
        valid = np.ones(n, dtype=bool)
        for k, size in enumerate(shape):
            if wrap[k]:
                nb[k] %= size
            else:
                valid &= (nb[k] >= 0) & (nb[k] < size)
        a = np.flatnonzero(valid)
        b = np.ravel_multi_index(tuple(nb[:, a]), shape)
        both = flat_free[a] & flat_free[b]
        a, b = a[both], b[both]
        sweep = reach @ (np.abs(o) * h)  # (K,), m
        rows.append(a)
        cols.append(b)
        weights.append(np.full(a.size, float(np.linalg.norm(o * h))))
        certified.append(np.all(slacks[a] + slacks[b] > sweep, axis=1))
    r, c, w, ok = (np.concatenate(v) for v in (rows, cols, weights, certified))
    graph = coo_matrix((w[ok], (r[ok], c[ok])), shape=(n, n)).tocsr()
    loose = coo_matrix((w, (r, c)), shape=(n, n)).tocsr()
    return graph, loose


def free_space(
    robot: Robot,
    obstacles: Obstacle | Sequence[Obstacle],
    *,
    joints: Sequence[str] | None = None,
    resolution: int | Sequence[int] = 64,
    clearance: float = 0.0,
    bounds: Sequence[tuple[float, float]] | None = None,
    wrap: bool | Sequence[bool | None] | None = None,
    reference: Any | None = None,
    self_collision: bool = True,
    max_cells: int = 1_000_000,
) -> FreeSpace:
    """Step 1 of the lecture's off-line strategy: sample the empty space ES on a grid.

    Every cell centre is one configuration: ``reference`` with the planned
    joints set to the centre's coordinates. It is free when coal's distance
    from every robot collision body to every obstacle is > ``clearance``
    (:meth:`hqp.robots.RobotState.distances`, no cut-off) and, with
    ``self_collision``, every self-collision pair is apart (distance > 0).
    The sampling runs on a clone of ``robot``, so the caller's states stay valid.

    Cost: ``prod(resolution)`` kinematics passes and coal queries (about
    0.2-0.4 ms a cell on the planar arms): this is for one to three joints.

    Args:
        robot: The robot.
        obstacles: One obstacle or a sequence of them (world frame, poses read now).
        joints: Names of the joints spanning the grid (1-DoF revolute or
            prismatic). Default: every such joint of the robot.
        resolution: Cells per joint, one integer or one per joint (>= 4 on a
            periodic axis, >= 2 otherwise).
        clearance: Distance (m, >= 0) a free configuration keeps from every obstacle.
        bounds: ``(lo, hi)`` per planned joint (rad or m). Default: ``[-pi, pi]``
            for a revolute joint without limits or with limits a full turn apart
            (the lecture's CS), the joint limits otherwise. Bounds must stay
            inside finite limits narrower than a turn.
        wrap: Whether each axis is periodic (cell ``n - 1`` next to cell 0), one
            value or one per joint; ``None`` (default) wraps every revolute joint
            without limits (or with limits a full turn apart) whose bounds span
            one turn. Give ``False`` when the limits at +-pi are hard (e.g. with a
            :class:`~hqp.tasks.JointLimit`), as the path then never crosses them.
        reference: Configuration (nq,) of the joints not planned (default ``robot.q0``).
        self_collision: Count the robot's self-collision pairs.
        max_cells: Refuse grids with more cells than this.

    Returns:
        The :class:`FreeSpace`: grid axes, ES mask, margins, free fraction.

    Raises:
        InvalidOptionError: A bad joint name or type, resolution, bounds, wrap,
            clearance, or a grid larger than ``max_cells``.
        InvalidGeometryError: An entry of ``obstacles`` is not an obstacle.
        InvalidConfigurationError: ``reference`` is malformed.
    """
    t0 = time.perf_counter()
    obstacles = _check_obstacles(obstacles)
    try:
        clearance = float(clearance)
    except (TypeError, ValueError):
        raise InvalidOptionError(
            f"free_space: clearance must be a number (m), got {clearance!r}"
        ) from None
    if not (math.isfinite(clearance) and clearance >= 0.0):
        raise InvalidOptionError(
            f"free_space: clearance must be finite and >= 0 m, got {clearance}"
        )
    ids = _planned_joints(robot, joints)
    axis_bounds, axis_wrap, shape = _axis_setup(robot, ids, bounds, wrap, resolution)
    n_cells = int(np.prod(shape))
    if n_cells > max_cells:
        raise InvalidOptionError(
            f"free_space: {' x '.join(map(str, shape))} = {n_cells} cells exceeds max_cells = "
            f"{max_cells}; a grid grows as resolution**dim: lower the resolution or plan fewer "
            "joints"
        )
    q_ref = robot.check_configuration(
        robot.q0 if reference is None else reference, what=f"{robot.name}: reference"
    )
    model = robot.model
    q_indices = tuple(int(model.joints[j].idx_q) for j in ids)
    h = np.array([(hi - lo) / n for (lo, hi), n in zip(axis_bounds, shape, strict=True)])
    axes = tuple(
        readonly(lo + (np.arange(n) + 0.5) * hk)
        for (lo, _), n, hk in zip(axis_bounds, shape, h, strict=True)
    )
    clone = robot.clone()
    names, self_rows = _constraints(robot, bool(self_collision))
    reach = _reach(robot, ids, q_ref, axis_bounds, self_rows)
    probe = _Probe(clone, obstacles, clearance, reach, self_rows)
    slacks = np.empty((n_cells, len(names)))
    distance = np.empty(n_cells)
    q = np.array(q_ref)
    cols = list(q_indices)
    for flat, x in enumerate(itertools.product(*axes)):
        q[cols] = x
        slacks[flat], distance[flat] = _slacks(probe, q)
    margin = slacks.min(axis=1, initial=math.inf).reshape(shape)
    distance = distance.reshape(shape)
    free = margin > 0.0
    graph, loose = _edges(tuple(shape), axis_wrap, h, reach, free, slacks)
    q_ref.setflags(write=False)
    return FreeSpace(
        robot=clone,
        obstacles=obstacles,
        joints=tuple(model.names[j] for j in ids),
        q_indices=q_indices,
        bounds=tuple(axis_bounds),
        wrap=tuple(axis_wrap),
        axes=axes,
        cell_size=readonly(h),
        reference=q_ref,
        clearance=clearance,
        self_collision=bool(self_collision),
        free=readonly(free),
        margin=readonly(margin),
        distance=readonly(distance),
        constraints=tuple(names),
        reach=readonly(reach),
        build_time=time.perf_counter() - t0,
        certified_edges=int(graph.nnz),
        uncertified_edges=int(loose.nnz - graph.nnz),
        _poses=tuple(readonly(np.array(ob.pose.homogeneous)) for ob in obstacles),
        _self_rows=self_rows,
        _graph=graph,
        _loose_graph=loose,
    )


@dataclass(frozen=True)
class _Probe:
    """What :func:`_slacks` needs while the space is being built."""

    robot: Robot
    obstacles: tuple[Obstacle, ...]
    clearance: float
    reach: np.ndarray
    _self_rows: dict[tuple[str, str], int]


def _segment_clear(space: FreeSpace, a: np.ndarray, b: np.ndarray) -> bool:
    """Conservative advancement from ``a`` to ``b`` (planned coordinates, no wrapping)."""
    delta = b - a
    sweep = space.reach @ np.abs(delta)  # (K,), m over the whole segment
    moving = sweep > 0.0
    t = 0.0
    for _ in range(_MAX_ADVANCE_STEPS):
        m = _slacks(space, space.configuration(a + t * delta))[0]
        if m.min(initial=math.inf) <= _MIN_MARGIN:
            return False
        step = float(np.min(m[moving] / sweep[moving], initial=math.inf))
        if t + step > 1.0:
            return True
        t += step
    return False
