"""Per-tick cost of the robots layer: one kinematics pass and distance queries.

Run: ``python benchmarks/bench_robot_kinematics.py [--repeats N]``.

Timed calls (median and 95th percentile wall time, microseconds):

- ``robot.state(q)``: validation, forward kinematics + joint Jacobians, frame
  placements, CoM and its Jacobian, collision placements (Panda, humanoid).
- ``state.distances(spheres)`` to 3 and 5 spheres for the Panda (13 capsules),
  with no cut-off (every pair, 39 / 65 results) and with a 0.1 m cut-off (the
  bounding-sphere pre-filter skips far pairs).
- ``state.distance_arrays(spheres, max_distance=0.2)`` (what the collision limits
  read: arrays and rows, no pair objects) with the compiled distance kernel and
  with its numpy reference.
- ``state.self_distances(max_distance=0.1)`` for the dual Panda and the humanoid.
- For reference: the same 3-sphere query against the Panda's URDF collision
  *meshes* (``from_urdf(..., fit_capsules=False)``), which the capsules replace.

Configurations cycle through 50 random ones, so no call repeats the previous q.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
import pinocchio as pin
from _timing import measure, summary

from hqp import robots
from hqp.robots import distances


def spheres_around(robot: robots.Robot, count: int, seed: int) -> list[robots.Sphere]:
    """Spheres scattered in the arm's workspace (some near, some far)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        p = rng.uniform([-0.6, -0.6, 0.0], [0.8, 0.6, 1.0])
        out.append(robots.Sphere(rng.uniform(0.03, 0.08), position=p, name=f"s{i}"))
    return out


def cycling(qs: list[np.ndarray]):
    it = itertools.cycle(qs)
    return lambda: next(it)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    n = args.repeats

    panda = robots.load("panda")
    dual = robots.load("dual_panda")
    humanoid = robots.load("humanoid")
    rng = np.random.default_rng(0)
    panda_qs = [panda.random_configuration(rng) for _ in range(50)]
    dual_qs = [dual.random_configuration(rng) for _ in range(50)]
    base = pin.SE3ToXYZQUAT(pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.75])))
    humanoid_qs = [humanoid.random_configuration(rng, base=base) for _ in range(50)]

    rows: list[tuple[str, float, float, str]] = []

    def add(label: str, fn, note: str = "") -> None:
        rows.append((label, *summary(measure(fn, repeats=n)), note))

    next_q = cycling(panda_qs)
    add("panda      state(q)", lambda: panda.state(next_q()))
    next_q = cycling(humanoid_qs)
    add("humanoid   state(q)", lambda: humanoid.state(next_q()))
    next_q = cycling(dual_qs)
    add("dual_panda state(q)", lambda: dual.state(next_q()))

    for count in (3, 5):
        spheres = spheres_around(panda, count, seed=count)
        next_q = cycling(panda_qs)
        pairs = len(panda.state(panda.q0).distances(spheres))
        add(
            f"panda      distances({count} spheres)",
            lambda s=spheres, nq=next_q: panda.state(nq()).distances(s),
            f"state + query, {pairs} pairs",
        )
        state = panda.state(panda.q0)
        add(
            f"panda      distances({count} spheres) only",
            lambda s=spheres, st=state: st.distances(s),
            f"{pairs} pairs, state reused",
        )
        near = np.mean([len(panda.state(q).distances(spheres, max_distance=0.1)) for q in panda_qs])
        add(
            f"panda      distances({count} spheres, 0.1 m)",
            lambda s=spheres, nq=next_q: panda.state(nq()).distances(s, max_distance=0.1),
            f"state + query, {near:.1f} pairs kept on average",
        )

    # The collision limits' query: arrays, no pair objects; compiled kernel and reference.
    spheres = spheres_around(panda, 3, seed=3)
    for kernel in ("compiled", "python"):
        previous = distances.set_distance_kernel(kernel)
        next_q = cycling(panda_qs)
        add(
            f"panda      distance_arrays(3 spheres, 0.2 m) [{kernel}]",
            lambda s=spheres, nq=next_q: panda.state(nq()).distance_arrays(s, max_distance=0.2),
            "state + query, the rows J_d included",
        )
        distances.set_distance_kernel(previous)

    next_q = cycling(dual_qs)
    kept = np.mean([len(dual.state(q).self_distances(max_distance=0.1)) for q in dual_qs])
    add(
        "dual_panda self_distances(0.1 m)",
        lambda: dual.state(next_q()).self_distances(max_distance=0.1),
        f"state + query, {len(dual.self_collision_pairs)} pairs, {kept:.1f} kept",
    )
    next_q = cycling(humanoid_qs)
    kept = np.mean([len(humanoid.state(q).self_distances(max_distance=0.1)) for q in humanoid_qs])
    add(
        "humanoid   self_distances(0.1 m)",
        lambda: humanoid.state(next_q()).self_distances(max_distance=0.1),
        f"state + query, {len(humanoid.self_collision_pairs)} pairs, {kept:.1f} kept",
    )

    urdf = robots.example_robot_data_share() / "example-robot-data/robots"
    meshes = robots.from_urdf(
        urdf / "panda_description/urdf/panda.urdf",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
        fit_capsules=False,
    )
    spheres = spheres_around(panda, 3, seed=3)
    state = meshes.state(meshes.q0)
    add(
        "panda URDF meshes distances(3 spheres) only",
        lambda: state.distances(spheres),
        f"reference: {len(meshes.geometry_names)} mesh/box bodies",
    )

    width = max(len(r[0]) for r in rows)
    print(f"{'call':<{width}}  {'median us':>10}  {'p95 us':>8}  note")
    for label, median, p95, note in rows:
        print(f"{label:<{width}}  {median:>10.1f}  {p95:>8.1f}  {note}")


if __name__ == "__main__":
    main()
