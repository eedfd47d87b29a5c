"""polytope_planner: B-spline paths certified inside convex polytopes of the free space.

The core (every module of this package except :mod:`polytope_planner.ros`) never imports rospy.
Pipeline stages, one folder each: :mod:`~polytope_planner.maps` (occupancy grid -> polytope map)
-> :mod:`~polytope_planner.sequence` (polytope sequence) -> :mod:`~polytope_planner.path`
(certified B-spline path); :mod:`~polytope_planner.planner` composes them, with the options of
:mod:`~polytope_planner.options`.
"""

__version__ = "0.1.0"

#: the oldest versions of the libraries whose API the core needs (ROS Noetic's apt has
#: shapely 1.7: requirements-noetic.txt installs 2.0 from pip)
MINIMUM_VERSIONS = {"shapely": (2, 0), "numpy": (1, 17)}


def _check_versions():
    import numpy
    import shapely

    for module in (shapely, numpy):
        name = module.__name__
        have = tuple(int(p) for p in module.__version__.split(".")[:2] if p.isdigit())
        if have < MINIMUM_VERSIONS[name]:
            raise ImportError(
                "polytope_planner needs %s >= %s, found %s %s at %s (on ROS Noetic: "
                "pip3 install --user --no-build-isolation -r requirements-noetic.txt, see README)"
                % (
                    name,
                    ".".join(map(str, MINIMUM_VERSIONS[name])),
                    name,
                    module.__version__,
                    module.__file__,
                )
            )


_check_versions()
