"""Helpers shared by the tests and the benchmarks (ROS-free, not used by the planner itself).

- :mod:`polytope_planner.testing.shared_maps`: the table of the shared public maps and where
  they are (``POLYTOPE_PLANNER_MAPS``).
- :mod:`polytope_planner.testing.oracle`: independent references for the polytope sequence (an
  exact visibility-graph shortest path, a brute-force corridor search) and small synthetic
  polytope maps.

Import the submodules directly, e.g.
``from polytope_planner.testing.oracle import VisibilityOracle``; this package itself imports
nothing, so importing it costs nothing.
"""
