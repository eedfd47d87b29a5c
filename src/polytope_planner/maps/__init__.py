"""Polytope map: occupancy grid -> eroded free space -> convex polytopes with adjacency.

One concept per module:

- :mod:`~polytope_planner.maps.gridmap`: :class:`GridMap` (occupancy masks in metres) and
  its loaders (map_server yaml, ``nav_msgs/OccupancyGrid`` data, MovingAI maps);
- :mod:`~polytope_planner.maps.cracks`: the exact boundaries of the obstacle cell squares;
- :mod:`~polytope_planner.maps.free_space`: the free space shrunk by the safety offset;
- :mod:`~polytope_planner.maps.parts`: parts and rings of geometry arrays (fast on numpy
  1.17);
- :mod:`~polytope_planner.maps.ring_repair`: self-intersecting rings made valid by the
  even-odd rule;
- :mod:`~polytope_planner.maps.decomposition`: convex partition (constrained Delaunay
  triangulation + Hertel-Mehlhorn);
- :mod:`~polytope_planner.maps.adjacency`: the portals between the pieces;
- :mod:`~polytope_planner.maps.builder`: :func:`build_polytope_map`, the stages in order;
- :mod:`~polytope_planner.maps.polytope_map`: the result (:class:`PolytopeMap`) and its
  ``.npz`` file format;
- :mod:`~polytope_planner.maps.mapgen`: small grids the package builds itself;
- :mod:`~polytope_planner.maps.slamgen`: grids that look like laser SLAM maps (office, house,
  warehouse) for tests and benchmarks.

Import the submodules directly; this package itself imports nothing.
"""
