"""ROS node ``poly_map_construct``: the polytope map of every occupancy grid on ``map``."""

import dataclasses

import rospy
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from ..errors import PolytopePlannerError
from ..maps.builder import build_polytope_map
from ..maps.polytope_map import PolytopeMap
from ..options import MapBuildOptions
from ..timing import Stopwatch
from . import conversions as conv
from .frames import Frames
from .params import POLY_MAP_CONSTRUCT, PolyMapConstructParams, documents, read_params, run_node
from .worker import LatestWorker

__all__ = ["PolyMapConstruct", "main"]


@documents(POLY_MAP_CONSTRUCT)
class PolyMapConstruct:
    """Builds and publishes the polytope map of every grid on ``map``.

    It reads only the map options (MapBuildOptions) and its own parameters, and warns once at
    start about any other key in its private namespace. A grid the map cannot be built from
    gives an empty polytope map whose ``stats_json`` has the ``error``.

    Subscribed topics
        ``map`` (nav_msgs/OccupancyGrid, latched; remap it) - each new grid triggers a rebuild
        in a worker thread; while one build runs, only the newest waiting grid is kept.

    Published topics (all latched)
        ``~polytopes`` (jsk_recognition_msgs/PolygonArray) - one polygon per polytope,
        labels = region id.
        ``~polytope_map`` (polytope_planner/PolytopeMap) - vertices, half-spaces, adjacency,
        region ids and safety offset, so a planner need not rebuild.
        ``~markers`` (visualization_msgs/MarkerArray) - filled polytopes and outlines for
        stock rviz.

    Services
        none.
    """

    def __init__(self):
        params = read_params(POLY_MAP_CONSTRUCT)
        self.options = params[MapBuildOptions]
        self.params = params[PolyMapConstructParams]
        self.frames = Frames(self.params.tf_timeout)
        self.pub_polygons = rospy.Publisher(
            "~polytopes", conv.PolygonArray, queue_size=1, latch=True
        )
        self.pub_map = rospy.Publisher(
            "~polytope_map", conv.PolytopeMapMsg, queue_size=1, latch=True
        )
        self.pub_markers = rospy.Publisher("~markers", MarkerArray, queue_size=1, latch=True)
        self.worker = LatestWorker(self.build, name="poly_map_build")
        self.sub = rospy.Subscriber(
            "map", numpy_msg(OccupancyGrid), self.worker.submit, queue_size=1
        )

    def robot_position(self, frame):
        """(x, y) of the robot in ``frame`` from tf, or None (no transform, or
        ``robot_pose_source`` none)."""
        if self.params.robot_pose_source != "tf":
            return None
        pose = self.frames.origin(self.params.robot_base_frame, frame)
        return None if pose is None else tuple(float(v) for v in pose[0])

    def build(self, msg):
        """Build the polytope map of one grid message and publish it (empty on failure)."""
        watch = Stopwatch()
        header = Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id)
        header.frame_id = header.frame_id or self.params.global_frame
        try:
            grid = conv.occupancy_grid_to_gridmap(
                msg, self.options.unknown_as_obstacle, frame_id=header.frame_id
            )
            options = dataclasses.replace(self.options, robot=self.robot_position(header.frame_id))
            pmap = build_polytope_map(grid, options)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: cannot build the polytope map: %s", rospy.get_name(), exc)
            pmap = PolytopeMap(
                polytopes=[],
                portals=[],
                frame_id=header.frame_id,
                safety_offset=self.options.safety_offset,
                stats={"error": str(exc)},
            )
        self.publish(pmap, header)
        rospy.loginfo(
            "%s: %d polytopes from a %dx%d map in %.1f ms",
            rospy.get_name(),
            len(pmap),
            msg.info.width,
            msg.info.height,
            watch.elapsed(),
        )

    def publish(self, pmap, header):
        self.pub_map.publish(conv.polytope_map_to_msg(pmap, header))
        self.pub_polygons.publish(conv.polytope_map_to_polygon_array(pmap, header))
        self.pub_markers.publish(conv.polytope_map_to_markers(pmap, header))


def main(argv=None):
    return run_node("poly_map_construct", PolyMapConstruct, argv)
