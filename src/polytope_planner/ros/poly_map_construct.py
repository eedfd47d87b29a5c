"""ROS node ``poly_map_construct``: the polytope map of every occupancy grid on ``map``.

Subscribed topics
    ``map`` (nav_msgs/OccupancyGrid, latched; remap it) - each new grid triggers a rebuild in a
    worker thread; while one build runs, only the newest waiting grid is kept (latest wins).

Published topics (all latched)
    ``~polytopes`` (jsk_recognition_msgs/PolygonArray) - one polygon per polytope, labels =
    region id. ``~polytope_map`` (polytope_planner/PolytopeMap) - vertices, half-spaces,
    adjacency and region ids, so a planner need not rebuild. ``~markers``
    (visualization_msgs/MarkerArray) - filled polytopes and outlines for stock rviz.

Parameters (private, read once; defaults in config/poly_map_construct.yaml)
    ``~safety_offset`` (m), ``~rdp_outer`` / ``~rdp_inner`` (m, Ramer-Douglas-Peucker
    tolerances), ``~min_obstacle_area`` (m^2), ``~unknown_as_obstacle`` (bool),
    ``~decomposition`` (str), ``~robot_pose_source`` ("tf" or "none": pick the primary region
    from the robot's pose in tf, else the largest region), ``~global_frame`` (default "map"),
    ``~robot_base_frame`` (default "base_link"), ``~tf_timeout`` (s).
"""

import dataclasses
import threading
import time

import rospy
import tf2_ros
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from ..errors import PolytopePlannerError
from ..maps.builder import build_polytope_map
from ..maps.polytope_map import PolytopeMap
from . import conversions as conv
from .params import config_defaults, planner_config_from_params, read_params, run_node

__all__ = ["PolyMapConstruct", "main", "LatestWorker"]

NODE_DEFAULTS = {
    "robot_pose_source": "tf",
    "global_frame": "map",
    "robot_base_frame": "base_link",
    "tf_timeout": 0.2,
}


class LatestWorker:
    """Runs ``fn(item)`` in a thread for the newest submitted item; older waiting ones drop."""

    def __init__(self, fn, name="worker"):
        self._fn = fn
        self._cv = threading.Condition()
        self._item = None
        self._has_item = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item):
        with self._cv:
            self._item, self._has_item = item, True
            self._cv.notify()

    def _run(self):
        while not rospy.is_shutdown():
            with self._cv:
                while not self._has_item:
                    self._cv.wait(0.5)
                    if rospy.is_shutdown():
                        return
                item, self._item, self._has_item = self._item, None, False
            try:
                self._fn(item)
            except Exception:  # noqa: BLE001 - the worker must survive anything
                rospy.logerr("%s: unexpected error", rospy.get_name(), exc_info=True)


class PolyMapConstruct:
    """Builds and publishes polytope maps; see the module docstring for the ROS interface."""

    def __init__(self):
        defaults = config_defaults()
        defaults.update(NODE_DEFAULTS)
        self.params = read_params(defaults)
        self.config = planner_config_from_params(self.params)
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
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
        if self.params["robot_pose_source"] != "tf":
            return None
        try:
            t = self.tf_buffer.lookup_transform(
                frame,
                self.params["robot_base_frame"],
                rospy.Time(0),
                rospy.Duration(self.params["tf_timeout"]),
            )
        except (
            tf2_ros.LookupException,
            tf2_ros.ExtrapolationException,
            tf2_ros.ConnectivityException,
            tf2_ros.TimeoutException,
        ):
            return None
        return (t.transform.translation.x, t.transform.translation.y)

    def build(self, msg):
        t0 = time.perf_counter()
        header = Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id or "map")
        try:
            grid = conv.occupancy_grid_to_gridmap(msg, self.config.map.unknown_as_obstacle)
            options = dataclasses.replace(
                self.config.map, robot=self.robot_position(header.frame_id)
            )
            pmap = build_polytope_map(grid, options)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: cannot build the polytope map: %s", rospy.get_name(), exc)
            pmap = PolytopeMap(
                polytopes=[], portals=[], frame_id=header.frame_id, stats={"error": str(exc)}
            )
        self.publish(pmap, header)
        rospy.loginfo(
            "%s: %d polytopes from a %dx%d map in %.1f ms",
            rospy.get_name(),
            len(pmap),
            msg.info.width,
            msg.info.height,
            (time.perf_counter() - t0) * 1e3,
        )

    def publish(self, pmap, header):
        self.pub_map.publish(conv.polytope_map_to_msg(pmap, header))
        self.pub_polygons.publish(conv.polytope_map_to_polygon_array(pmap, header))
        self.pub_markers.publish(conv.polytope_map_to_markers(pmap, header))


def main(argv=None):
    return run_node("poly_map_construct", PolyMapConstruct, argv)
