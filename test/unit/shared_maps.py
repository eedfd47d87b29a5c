"""Where the shared public maps are: one table for the tests and the benchmarks.

The maps are not in the repository; they are read from ``POLYTOPE_PLANNER_MAPS`` or, by default,
``<repo>/../shared/maps`` (each folder there has a SOURCE.txt). Plain module (no pytest), so
benchmark scripts import it too.
"""

import os

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MAPS_DIR = os.environ.get(
    "POLYTOPE_PLANNER_MAPS", os.path.join(os.path.dirname(REPO), "shared", "maps")
)

#: map_server maps: name -> yaml path relative to MAPS_DIR
SHARED_MAPS = {
    "tb3_world": "tb3_world/map.yaml",
    "aws_bookstore": "aws_bookstore/map.yaml",
    "aws_small_house": "aws_small_house/map.yaml",
    "nav2_depot": "nav2_depot/depot.yaml",
    "willow_2010": "willow_2010/willow-2010-02-18-0.10.yaml",
    "nav2_planner_bench_100by100_20": "nav2_planner_bench_100by100_20/100by100_20.yaml",
}

#: MovingAI grid maps: name -> .map path relative to MAPS_DIR (cells have no unit)
MOVINGAI_MAPS = {
    "movingai_room_32room_000": "movingai_room_32room_000/32room_000.map",
}
