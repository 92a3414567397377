"""Configuration-space planning for robots with few joints: the lecture's off-line strategy.

The lecture treats obstacle avoidance two ways: on-line, as a control problem
(:class:`hqp.tasks.ObstacleLimit`), and off-line, as path planning in
the configuration space CS (for its 2-link planar arm, ``[-pi, pi] x [-pi, pi]``
with no joint limits, a torus). The off-line steps are:

1. find the empty space ES, every configuration where no collision occurs:
   :func:`free_space` samples a grid over the chosen joints and asks coal
   (through :meth:`hqp.robots.RobotState.distances`) for the distance of every
   robot body to every obstacle at each cell centre;
2. find a connected continuous curve in ES from A to B: :func:`plan_path`
   builds a potential field without local minima, the wavefront (Dijkstra
   distance to the goal over the free cells, wrapping around at +-pi for
   unlimited revolute joints), and descends it from the start.

A grid has ``resolution ** dim`` cells, each one kinematics pass and one coal
query per (body, obstacle) pair, about 0.2-0.4 ms a cell on the planar arms
(64 x 64 cells in 0.8-1.1 s, 32**3 in 12-13 s on a loaded 2-core machine), so
it is for ``dim <= 3``;
``max_cells`` guards the size.

Continuity between samples: coal's distance is 1-Lipschitz in the motion of a
body, and a straight joint-space segment ``dq`` moves every point of body ``g``
by at most ``W_g = sum_j r_gj |dq_j|`` (m), with ``r_gj``
(:attr:`FreeSpace.reach`) a configuration-independent bound on how far a
point of ``g`` is from joint ``j`` (m/rad; 1 for a prismatic joint, 0 if ``j``
does not move ``g``). So a configuration whose body ``g`` has slack ``m_g``
(metres to spare before it touches the clearance zone of an obstacle)
certifies every configuration within that sweep. :func:`plan_path` uses this
twice: a grid edge between two free cells is used only when, for every body,
the slacks at its two ends cover the whole segment (``m_g(a) + m_g(b) >
W_g``), and every other straight segment (start and goal to the grid,
shortcuts) is certified by conservative advancement, stepping by
``min_g m_g / W_g`` along it with fresh coal distances. A self-collision
pair counts as one more "body" whose sweep is the sum of its two bodies'.
Every returned path is therefore collision-free along its whole length, not
only at its waypoints. The price: passages narrower than about a cell's
sweep are closed at a coarse resolution (the result's ``reason`` says when a
finer grid may help).

Units: radians for revolute joints, metres for prismatic joints and distances.
Positions are in the world frame; joint coordinates are Pinocchio's ``q``.
See ``docs/planning.md``::

    import hqp.planning as planning
    space = planning.free_space(arm, [ball], resolution=64)   # ES on a grid
    path = planning.plan_path(space, q_a, q_b)                 # wavefront descent
"""

from hqp.planning.path import PathResult, plan_path
from hqp.planning.space import FreeSpace, free_space

__all__ = ["FreeSpace", "PathResult", "free_space", "plan_path"]
