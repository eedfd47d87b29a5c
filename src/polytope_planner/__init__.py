"""polytope_planner: B-spline paths certified inside convex polytopes of the free space.

The core (every module of this package except :mod:`polytope_planner.ros`) never imports rospy.
Pipeline stages, one module each: :mod:`gridmap` -> :mod:`map_builder` (a
:class:`~polytope_planner.polytope_map.PolytopeMap`) -> :mod:`sequence` -> :mod:`path_planner`.
"""

__version__ = "0.1.0"
