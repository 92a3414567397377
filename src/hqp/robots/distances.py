"""Closest points between a robot's collision bodies and obstacles, or between its own bodies.

Distances, witness points and normals come from coal (``coal.distance`` for
robot-obstacle pairs, ``pinocchio.computeDistance`` for the self pairs
registered in the collision model); this module turns them into typed
:class:`DistancePair` results with the lecture's row ``J_d = n_oᵀ J_o``.

Every query runs with an explicit GJK/EPA tolerance (:data:`GJK_TOLERANCE`)
and without coal's cached initial guess: with coal's defaults (1e-6 and a warm
start) the same configuration gives distances that differ by ~1e-6 m, and
closest points by ~0.3 mm, depending on the queries before it. Here the same
``q`` gives the same rows.

Units: metres, world frame. Nothing here is specific to one robot: a
:class:`CollisionBodies` index is built once per robot and shared by its clones.

The robot-obstacle pairs of a tick run through a compiled kernel,
``hqp.robots._distances`` (C++ against Pinocchio's and coal's API, built with
the package): one call computes the distances, reads the witnesses and forms
the rows, where the numpy reference reads coal's results back pair by pair
from Python. Both give the same arrays (``tests/test_distance_kernel.py``);
:func:`set_distance_kernel` chooses, and the reference runs wherever the
kernel is missing or was built against another Pinocchio, coal or Boost than
the ones imported (:func:`distance_kernel_status` says which and why). The same
module computes a frame's error and Jacobian against a target
(:meth:`hqp.robots.RobotState.frame_error`), under the same choice.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from importlib import metadata
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from hqp.errors import InvalidGeometryError, InvalidOptionError

from .geometry import bounding_spheres

logger = logging.getLogger("hqp.robots")

__all__ = [
    "GJK_TOLERANCE",
    "ZERO_VELOCITY",
    "CollisionBodies",
    "DistancePair",
    "ObstacleWorld",
    "PairArrays",
    "check_max_distance",
    "configure_geometry_data",
    "distance_kernel_in_use",
    "distance_kernel_status",
    "distance_request",
    "self_pair_rows",
    "set_distance_kernel",
    "stack_witnesses",
    "witnesses",
]

#: Tolerance of coal's GJK and EPA iterations (m). coal's default, 1e-6, makes
#: results depend on the previous query through the cached guess.
GJK_TOLERANCE = 1e-12
#: Iteration caps raised with the tighter tolerance (coal's defaults: 128, 64).
GJK_MAX_ITERATIONS = 1000
EPA_MAX_ITERATIONS = 1000
#: Below this length a normal from coal is treated as missing.
_MIN_NORMAL = 1e-12
#: EPA (penetrating pairs) gives up on curved shapes at GJK_TOLERANCE: an ellipsoid
#: 7 cm into a UR5 forearm returned ``-DBL_MAX`` and witness points of 1e307 m. Such
#: a pair is computed again at these looser EPA tolerances (m), first success kept.
EPA_RETRY_TOLERANCES = (1e-10, 1e-8, 1e-6)
#: A distance or witness coordinate of this size (m) or more is a failed query.
FAILED_QUERY = 1e100


def failed_query(result: coal.DistanceResult) -> bool:
    """Whether coal gave up on the pair (EPA gives ``-DBL_MAX``; or NaN)."""
    return not abs(result.min_distance) < FAILED_QUERY


def bounding_pair(
    body_centre: np.ndarray, body_radius: float, other_centre: np.ndarray, other_radius: float
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(d, p, p_other, n)`` of two bounding spheres, for a pair coal failed at every tolerance.

    ``d`` is a lower bound of the true distance (the spheres contain the
    shapes), so a collision limit errs on the safe side; ``n`` points from
    the other centre to the body's (world z if they coincide).
    """
    gap = body_centre - other_centre
    length = math.sqrt(float(gap @ gap))
    n = gap / length if length >= _MIN_NORMAL else np.array([0.0, 0.0, 1.0])
    d = length - body_radius - other_radius
    return d, body_centre - body_radius * n, other_centre + other_radius * n, n


def recompute_failed(
    geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData, k: int
) -> bool:
    """Pair ``k`` again at each of :data:`EPA_RETRY_TOLERANCES` until coal succeeds.

    The request's own tolerance is restored. Returns whether one succeeded
    (the pair's result in ``geometry_data`` is then that one).
    """
    request = geometry_data.distanceRequests[k]
    tolerance = request.epa_tolerance
    try:
        for retry in EPA_RETRY_TOLERANCES:
            request.epa_tolerance = retry
            request.cached_gjk_guess = DEFAULT_GUESS
            request.cached_support_func_guess = DEFAULT_SUPPORT_GUESS
            if not failed_query(pin.computeDistance(geometry_model, geometry_data, k)):
                return True
        return False
    finally:
        request.epa_tolerance = tolerance


def _load_kernel() -> tuple[object | None, str]:
    """The compiled distance kernel, if built and built against the imported libraries."""
    try:
        from hqp.robots import _distances  # type: ignore[attr-defined]
    except ImportError as error:
        return None, f"not built ({error})"
    wanted = {
        "Pinocchio": (_distances.PINOCCHIO_VERSION, pin.__version__),
        "coal": (_distances.COAL_VERSION, coal.__version__),
    }
    try:
        boost = metadata.version("cmeel-boost")
    except metadata.PackageNotFoundError:
        boost = None  # not the cmeel wheels: Pinocchio's version has to do
    if boost is not None:
        b = int(_distances.BOOST_VERSION)
        wanted["Boost"] = (f"{b // 100000}.{b // 100 % 1000}.{b % 100}", boost)
    for name, (built, imported) in wanted.items():
        if built != imported.split("+")[0]:
            return None, f"built against {name} {built}, but {name} {imported} is imported"
    return _distances, f"compiled (Pinocchio {pin.__version__}, coal {coal.__version__})"


_KERNEL, _KERNEL_STATUS = _load_kernel()
_KERNEL_CHOICES = ("auto", "compiled", "python")
_kernel_choice = "auto"
if _KERNEL is None:
    logger.info("hqp.robots: no distance kernel, %s: numpy reference in use", _KERNEL_STATUS)


def set_distance_kernel(kernel: str) -> str:
    """Choose how robot-obstacle distances and rows, and frame errors, are computed.

    The robots layer's compiled kernel serves both :meth:`~hqp.robots.RobotState.distance_arrays`
    (and the collision limits' rows) and :meth:`~hqp.robots.RobotState.frame_error` (the frame
    tasks' rows); the choice applies to both. Returns the previous choice.

    Args:
        kernel: ``"auto"`` (default: the compiled kernel when available),
            ``"compiled"`` (the C++ kernel; refused when it is unavailable) or
            ``"python"`` (the numpy reference, which reads coal's results pair
            by pair).

    Raises:
        InvalidOptionError: Another value, or ``"compiled"`` without the kernel
            (the message says why it is unavailable).
    """
    global _kernel_choice
    if not isinstance(kernel, str) or kernel not in _KERNEL_CHOICES:
        raise InvalidOptionError(
            f"distance kernel must be one of {list(_KERNEL_CHOICES)}, got {kernel!r}"
        )
    if kernel == "compiled" and _KERNEL is None:
        raise InvalidOptionError(f"the compiled distance kernel is unavailable: {_KERNEL_STATUS}")
    previous, _kernel_choice = _kernel_choice, kernel
    return previous


def distance_kernel_status() -> str:
    """Which distance kernel runs (``"compiled (…)"`` or why the numpy reference does)."""
    if _kernel_choice == "python":
        return "python (chosen)"
    if _KERNEL is None:
        return f"python (the compiled kernel is {_KERNEL_STATUS})"
    return _KERNEL_STATUS


def distance_kernel_in_use() -> object | None:
    """The compiled kernel module when it runs the queries, ``None`` when the reference does."""
    return None if _kernel_choice == "python" else _KERNEL


def _views(ints: np.ndarray, floats: np.ndarray, nv: int) -> tuple[np.ndarray, ...]:
    """Read-only ``(first, second, d, P, Q, N, J)`` views of a kernel's two flat buffers.

    The kernel packs each quantity as a contiguous block (views cost a fraction
    of an exported array each); read-only before slicing, so the views are too.
    """
    K = ints.size // 2
    ints.setflags(write=False)
    floats.setflags(write=False)
    return (
        ints[:K],
        ints[K:],
        floats[:K],
        floats[K : 4 * K].reshape(K, 3),
        floats[4 * K : 7 * K].reshape(K, 3),
        floats[7 * K : 10 * K].reshape(K, 3),
        floats[10 * K :].reshape(K, nv),
    )


def self_pair_rows(
    model: pin.Model,
    data: pin.Data,
    collision_model: pin.GeometryModel,
    geometry_data: pin.GeometryData,
    candidates: np.ndarray,
    max_distance: float,
    centres: np.ndarray,
    radii: np.ndarray,
) -> tuple[np.ndarray, ...] | None:
    """The self pairs ``candidates`` through the compiled kernel, or ``None`` when not in use.

    ``geometry_data``'s placements and ``data``'s joint Jacobians must be up to
    date. Returns ``(a, b, d, P, Q, N, J)`` of the pairs within
    ``max_distance``, in candidate order: the bodies of each pair, signed
    distances, witness points on ``a`` and on ``b``, unit normals from ``b``
    to ``a`` and the rows ``J_d = nᵀ (J_a(p) − J_b(q))`` (K, nv); world frame.
    """
    kernel = distance_kernel_in_use()
    if kernel is None:
        return None
    ints, floats = kernel.self_pairs(  # type: ignore[attr-defined]
        model, data, collision_model, geometry_data, candidates, max_distance, centres, radii
    )
    return _views(ints, floats, model.nv)


class DistancePair(NamedTuple):
    """Closest points between a robot collision body and another object.

    An immutable named tuple (fields below; compare pairs by identity, not
    value). All vectors are in the world frame, in metres, and read-only.

    Attributes:
        body: Name of the robot collision geometry (see ``Robot.geometry_names``).
        other: Obstacle name, or the other robot geometry for a self pair.
        distance: Signed distance (m): positive when apart, negative when
            penetrating (then the penetration depth, as coal reports it).
        point: Closest point on ``body`` (3,), world frame.
        other_point: Closest point on ``other`` (3,), world frame.
        normal: Unit vector (3,) from ``other`` towards ``body``, world frame;
            moving ``point`` along it increases ``distance``. Where coal gives
            none (capsules whose axes cross), the direction from ``other``'s
            centre to ``body``'s.
        jacobian: Row (nv,) ``∂d/∂q = nᵀ (J_point − J_other_point)``, the
            lecture's ``J_d = n_oᵀ J_o``; ``J_other_point`` is zero for an
            obstacle. ``jacobian @ v`` is the distance rate due to the robot (m/s).
        body_frame: Pinocchio frame the body is attached to.
        other_frame: Frame of the other body for a self pair, ``None`` for an obstacle.
        other_velocity: Velocity (3,) of ``other_point`` due to the obstacle's
            own motion (m/s, world frame; zero for a still obstacle and for a
            self pair, whose motion is in ``jacobian``). The distance rate is
            ``ḋ = jacobian @ v − normal @ other_velocity``.
    """

    body: str
    other: str
    distance: float
    point: NDArray[np.float64]
    other_point: NDArray[np.float64]
    normal: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    body_frame: str
    other_frame: str | None
    other_velocity: NDArray[np.float64]

    @property
    def approach_speed(self) -> float:
        """``nᵀ v_o``: how fast the other object closes the distance by its own motion (m/s)."""
        return float(self.normal @ self.other_velocity)

    # Tuple equality would compare arrays element-wise (ambiguous): use identity.
    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__


def distance_request() -> coal.DistanceRequest:
    """A coal distance request with the explicit tolerances of this module."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = GJK_TOLERANCE
    request.gjk_max_iterations = GJK_MAX_ITERATIONS
    request.epa_max_iterations = EPA_MAX_ITERATIONS
    request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess  # no warm start
    request.enable_signed_distance = True
    return request


def configure_geometry_data(geometry_data: pin.GeometryData) -> None:
    """Give every pair's distance request in ``geometry_data`` the tolerances of this module."""
    for request in geometry_data.distanceRequests:
        request.gjk_tolerance = GJK_TOLERANCE
        request.epa_tolerance = GJK_TOLERANCE
        request.gjk_max_iterations = GJK_MAX_ITERATIONS
        request.epa_max_iterations = EPA_MAX_ITERATIONS
        request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


def check_max_distance(value: object) -> float:
    """A distance cut-off in metres: a number, not NaN (``inf`` for none)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidGeometryError(
            f"max_distance must be a number in metres, got {value!r}"
        ) from None
    if math.isnan(x):
        raise InvalidGeometryError("max_distance is NaN; use math.inf for no cut-off")
    return x


class PairArrays(NamedTuple):
    """The (body, obstacle) pairs of one query as arrays (:meth:`RobotState.distance_arrays`).

    Attributes:
        body: (K,) index of each pair's robot body (``Robot.bodies``).
        other: (K,) index of each pair's obstacle, in the order given.
        distance: (K,) signed distances (m).
        point: (K, 3) closest points on the bodies, world frame.
        other_point: (K, 3) closest points on the obstacles.
        normal: (K, 3) unit normals from the obstacle to the body.
        jacobian: (K, nv) rows ``J_d = nᵀ J_o``.
        other_velocity: (K, 3) velocities of the obstacles' closest points (m/s).
        approach_speed: (K,) ``n_oᵀ v_o`` of each pair (m/s): how fast the
            obstacle closes the distance by its own motion.
    """

    body: NDArray[np.intp]
    other: NDArray[np.intp]
    distance: NDArray[np.float64]
    point: NDArray[np.float64]
    other_point: NDArray[np.float64]
    normal: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    other_velocity: NDArray[np.float64]
    approach_speed: NDArray[np.float64]


def _parent_frame(model: pin.Model, obj: pin.GeometryObject) -> int:
    """The frame a collision body hangs from: its ``parentFrame``, else the first on its joint.

    A ``GeometryObject`` built from a joint alone (``GeometryObject(name,
    joint, placement, shape)``) has no parent frame (an index past the
    model's frames); the distance rows only need a frame on the same joint.

    Raises:
        InvalidGeometryError: Neither the body nor its joint has a frame.
    """
    if obj.parentFrame < model.nframes:
        return int(obj.parentFrame)
    for i, frame in enumerate(model.frames):
        if frame.parentJoint == obj.parentJoint:
            return i
    raise InvalidGeometryError(
        f"collision geometry {obj.name!r} has no parent frame and its joint "
        f"{model.names[obj.parentJoint]!r} has none either; give the GeometryObject a "
        "parent frame or add one to the joint (pinocchio.Model.addJointFrame)"
    )


class CollisionBodies:
    """Read-only index of a robot's collision bodies, built once per robot.

    Attributes:
        names: Geometry names, in collision-model order.
        joints: (G,) parent joint index of each body.
        frames: Parent frame name of each body.
        shapes: coal shape of each body (in its own frame).
        local_centres: (G, 3) bounding-sphere centres in each body's frame (m).
        radii: (G,) bounding-sphere radii (m).
        pairs: (P, 2) indices of the self-collision pairs, collision-model order.
        all: (G,) every body's index, ``0 … G−1``.
        name_rank: (G,) each body's position in ``names`` sorted as strings.
    """

    def __init__(self, model: pin.Model, collision_model: pin.GeometryModel) -> None:
        objects = list(collision_model.geometryObjects)
        frames = [f.name for f in model.frames]
        self.names: tuple[str, ...] = tuple(o.name for o in objects)
        self.all = np.arange(len(objects), dtype=np.intp)  # every body, in order
        # Each body's place in the names sorted as strings: orders pairs by name in numpy.
        self.name_rank = np.argsort(np.argsort(np.array(self.names, dtype=object), kind="stable"))
        self.joints = np.array([o.parentJoint for o in objects], dtype=np.intp)
        self.frames: tuple[str, ...] = tuple(frames[_parent_frame(model, o)] for o in objects)
        self.shapes: tuple[coal.ShapeBase, ...] = tuple(o.geometry for o in objects)
        self.local_centres, self.radii = bounding_spheres(collision_model)
        self.offset: tuple[int, ...] = tuple(
            int(g) for g in np.flatnonzero(self.local_centres.any(axis=1))
        )
        self.pairs = np.array(
            [[cp.first, cp.second] for cp in collision_model.collisionPairs], dtype=np.intp
        ).reshape(-1, 2)
        owned = (self.all, self.name_rank, self.joints, self.local_centres, self.radii, self.pairs)
        for a in owned:
            a.setflags(write=False)

    def __len__(self) -> int:
        return len(self.names)


_CLOSED_FORM = (coal.Sphere, coal.Capsule)

#: coal's default GJK guess, and support-function guess, every query starts from.
DEFAULT_GUESS = np.array([1.0, 0.0, 0.0])
DEFAULT_SUPPORT_GUESS = np.zeros(2, dtype=np.int32)

#: The velocity of a still obstacle's point (read-only, shared).
ZERO_VELOCITY = np.zeros(3)
ZERO_VELOCITY.setflags(write=False)


def stack_witnesses(
    triples: list[np.ndarray], fallback: list[np.ndarray] | Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read-only (K, 3) witness points and unit normals from flat ``[p1, p2, n, ...]``.

    Normals are flipped to point from ``other`` (coal's o2) to ``body`` (o1).
    Where coal has no normal (two capsules whose axes cross: both witness points
    coincide and its normal is zero), the pair's ``fallback`` direction is used
    (the centre of ``other`` to the centre of ``body``; a list, or a function of
    the degenerate pairs' indices), then world z, so a row is never NaN.
    """
    A = np.array(triples, dtype=float)
    return witnesses(A[0::3], A[1::3], -A[2::3], fallback)


def witnesses(
    P: np.ndarray,
    Q: np.ndarray,
    N: np.ndarray,
    fallback: list[np.ndarray] | Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P``, ``Q`` and unit normals ``N`` (from ``other`` to ``body``), read-only (see above)."""
    norms = np.sqrt((N * N).sum(axis=1))
    degenerate = norms < _MIN_NORMAL
    if degenerate.any():
        F = (
            np.array(fallback, dtype=float)[degenerate]
            if isinstance(fallback, list)
            else np.array(fallback(np.flatnonzero(degenerate)), dtype=float)
        )
        f_norms = np.sqrt((F * F).sum(axis=1))
        F[f_norms < _MIN_NORMAL] = (0.0, 0.0, 1.0)
        N[degenerate] = F
        norms = np.sqrt((N * N).sum(axis=1))
    N /= norms[:, None]
    for a in (P, Q, N):
        a.setflags(write=False)
    return P, Q, N


class ObstacleWorld:
    """The robot's collision bodies and a fixed list of obstacles in one Pinocchio geometry model.

    One ``pinocchio.computeDistances`` call then computes every (body,
    obstacle) pair the bounding spheres leave, in C++: about 13 µs for the
    Panda's 13 capsules and 3 spheres, against ~2 µs a pair called one by one
    from Python. Moving an obstacle only moves its placement (``oMg``); the
    model is built again only when the list of obstacles changes (a robot's
    workspace keeps the last few lists' worlds, ``RobotState.MAX_WORLDS``).

    Args:
        collision_model: The robot's collision model (copied, not changed).
        obstacles: The obstacles, in order (kept: their shapes are shared).
    """

    def __init__(self, collision_model: pin.GeometryModel, obstacles: tuple) -> None:
        gm = pin.GeometryModel(collision_model)
        gm.removeAllCollisionPairs()
        n = len(gm.geometryObjects)
        m = len(obstacles)
        for o, ob in enumerate(obstacles):
            gm.addGeometryObject(
                pin.GeometryObject(f"obstacle {o}", 0, 0, pin.SE3.Identity(), ob.shape)
            )
        for g in range(n):
            for o in range(m):
                gm.addCollisionPair(pin.CollisionPair(g, n + o))
        self.obstacles = obstacles
        self.n_bodies = n
        self.model = gm
        self.data = pin.GeometryData(gm)
        configure_geometry_data(self.data)
        self._mask = np.zeros((n + m, n + m), dtype=bool)
        # Proxies to the C++ requests and results, read once (indexing is slow).
        self._requests = list(self.data.distanceRequests)
        self._results = list(self.data.distanceResults)
        self.size = n * m
        self._radii = np.array([ob.bounding_radius for ob in obstacles], dtype=float)
        self.all_pairs = np.arange(n * m, dtype=np.intp)
        self.all_pairs.setflags(write=False)
        # Sphere and capsule pairs have closed forms in coal; the others run GJK
        # and keep a guess between calls (reset in compute).
        closed = [isinstance(o.geometry, _CLOSED_FORM) for o in gm.geometryObjects]
        self._gjk = np.array(
            [not (closed[g] and closed[n + o]) for g in range(n) for o in range(m)], dtype=bool
        )

    def matches(self, obstacles: tuple) -> bool:
        """Whether this world holds exactly these obstacle objects, in this order."""
        return len(obstacles) == len(self.obstacles) and all(
            a is b for a, b in zip(obstacles, self.obstacles, strict=True)
        )

    def compute(
        self,
        model: pin.Model,
        data: pin.Data,
        placements: list[pin.SE3],
        pairs: np.ndarray,
    ) -> None:
        """Distances of the given pairs, robot placements from ``data``, obstacles' given.

        Args:
            model: The robot's kinematic model.
            data: Its data, forward kinematics done (``oMi``).
            placements: Each obstacle's pose in the world frame.
            pairs: Pair indices ``body * m + obstacle`` to compute (``m``
                obstacles); the others are switched off.
        """
        gm, gd, n = self.model, self.data, self.n_bodies
        pin.updateGeometryPlacements(model, data, gm, gd)
        for o, M in enumerate(placements):
            gd.oMg[n + o] = M
        m = len(self.obstacles)
        mask = self._mask
        mask.fill(False)
        mask[pairs // m, n + pairs % m] = True
        gd.setActiveCollisionPairs(gm, mask, True)
        # Pinocchio keeps each pair's last GJK guess in its request and starts
        # from it next time: the same q would give results that differ in the
        # last bits with the history. Start every GJK pair from coal's default.
        requests = self._requests
        for k in pairs[self._gjk[pairs]].tolist():
            request = requests[k]
            request.cached_gjk_guess = DEFAULT_GUESS
            request.cached_support_func_guess = DEFAULT_SUPPORT_GUESS
        pin.computeDistances(gm, gd)

    def rows(
        self,
        model: pin.Model,
        data: pin.Data,
        placements: list[pin.SE3],
        pairs: np.ndarray,
        max_distance: float,
        local_centres: np.ndarray,
        body_radii: np.ndarray,
    ) -> tuple[np.ndarray, ...] | None:
        """:meth:`compute`, the witnesses and the rows in one call of the compiled kernel.

        ``data`` must hold the joint Jacobians (``computeJointJacobians``). Returns
        ``None`` when the kernel is not in use (see :func:`set_distance_kernel`),
        else ``(body, obstacle, d, P, Q, N, J)`` of the pairs within ``max_distance``:
        each pair's body and obstacle index, signed distances, witness points on the bodies
        and on the obstacles, unit normals from obstacle to body (the
        degenerate ones as :func:`witnesses` gives them) and the rows
        ``J_d = nᵀ J_p`` (K, nv), all world frame.
        """
        kernel = distance_kernel_in_use()
        if kernel is None:
            return None
        ints, floats = kernel.obstacle_pairs(  # type: ignore[attr-defined]
            model,
            data,
            self.model,
            self.data,
            placements,
            pairs,
            self._gjk,
            max_distance,
            local_centres,
            body_radii,
            self._radii,
        )
        return _views(ints, floats, model.nv)

    @property
    def results(self) -> list[coal.DistanceResult]:
        """The coal result of each pair, by pair index ``body * m + obstacle``."""
        return self._results
