"""Where the shared public maps are: one table for the tests and the benchmarks.

The maps are not in the repository. They are read from the folder named by the environment
variable ``POLYTOPE_PLANNER_MAPS`` or, by default, from ``../shared/maps`` beside the source
checkout (each map folder there has a SOURCE.txt). Plain module, no pytest.

>>> sorted(SHARED_MAPS)[0]
'aws_bookstore'
>>> map_path("tb3_world").endswith(os.path.join("tb3_world", "map.yaml"))
True
"""

import os

__all__ = ["MAPS_DIR", "MOVINGAI_MAPS", "REPO", "SHARED_MAPS", "map_path"]

#: the source checkout this module lives in (``<REPO>/src/polytope_planner/testing``)
_HERE = os.path.dirname(os.path.realpath(__file__))  # real path: catkin links the package
REPO = os.path.dirname(os.path.dirname(os.path.dirname(_HERE)))

#: the folder that holds the shared maps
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


def map_path(name: str) -> str:
    """Absolute path of the shared map ``name`` (a key of SHARED_MAPS or MOVINGAI_MAPS).

    The file may be absent (no shared maps on this machine): check with ``os.path.exists``.
    Raises KeyError, listing the known names, for any other name.
    """
    rel = SHARED_MAPS.get(name) or MOVINGAI_MAPS.get(name)
    if rel is None:
        raise KeyError(
            "unknown shared map %r; known: %s"
            % (name, ", ".join(sorted(SHARED_MAPS) + sorted(MOVINGAI_MAPS)))
        )
    return os.path.join(MAPS_DIR, rel)
