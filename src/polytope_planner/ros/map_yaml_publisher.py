"""ROS node ``map_yaml_publisher``: map_server's job where map_server is not installed.

Where map_server is installed (ROS Noetic) and a ``~map_file`` is given without this node's
test options (``~republish_period``, ``~alternate``), the node replaces itself by map_server
(same name, arguments and remappings), so launch files use map_server when it exists.
Otherwise it reads the map_server yaml (image, resolution, origin, negate, occupied_thresh,
free_thresh, mode) with the core's loader and publishes it as a latched
nav_msgs/OccupancyGrid with map_server's cell values.

Published topics
    ``map`` (nav_msgs/OccupancyGrid, latched) and ``map_metadata`` (nav_msgs/MapMetaData,
    latched).

Services
    ``static_map`` (nav_msgs/GetMap) - the same grid, as map_server offers it.

"""

import os
import sys

import rospy
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap, GetMapResponse

from ..errors import PolytopePlannerError
from ..maps.gridmap import GridMap, load_map_yaml
from ..maps.mapgen import demo_map
from . import conversions as conv
from .params import MAP_YAML_PUBLISHER, MapYamlPublisherParams, parameter_doc, read_params

__all__ = ["main"]

__doc__ += parameter_doc(MAP_YAML_PUBLISHER)


def load_grid(map_file, frame_id):
    if map_file:
        return load_map_yaml(map_file, unknown_as_obstacle=False, frame_id=frame_id)
    return demo_map(frame_id=frame_id)


def variant(grid):
    """The grid with a square obstacle (a fifth of the smaller side) added at (h/4, 3w/8)."""
    occ = grid.occupied.copy()
    h, w = occ.shape
    s = max(1, min(h, w) // 10)
    r, c = h // 4, 3 * w // 8
    occ[max(0, r - s) : r + s, max(0, c - s) : c + s] = True
    unknown = grid.unknown.copy()
    unknown[occ] = False
    return GridMap(occ, unknown, grid.resolution, grid.origin, grid.frame_id)


def grid_msg(grid):
    return conv.gridmap_to_occupancy_grid(grid, values=getattr(grid, "values", None))


def find_map_server():
    """Path of map_server's executable, or None where it is not installed."""
    try:
        import roslib.packages

        paths = roslib.packages.find_node("map_server", "map_server")
    except Exception:  # noqa: BLE001 - rospkg raises several kinds when the package is absent
        return None
    return paths[0] if paths else None


def main(argv=None):
    argv = sys.argv if argv is None else argv
    rospy.init_node("map_server", argv=argv)
    try:
        params = read_params(MAP_YAML_PUBLISHER)[MapYamlPublisherParams]
    except PolytopePlannerError as exc:
        rospy.logfatal("map_yaml_publisher: %s", exc)
        return 1
    map_file, frame_id = params.map_file, params.frame_id
    period, alternate = params.republish_period, params.alternate
    exe = None if params.builtin else find_map_server()
    if map_file and exe and period <= 0 and not alternate:
        rospy.loginfo("map_yaml_publisher: handing %s over to %s", map_file, exe)
        rospy.signal_shutdown("replaced by map_server")
        # map_server takes the yaml as its argument; ROS remappings (name:=...) pass through
        ros_args = [a for a in argv[1:] if ":=" in a]
        os.execv(exe, [exe, map_file] + ros_args)
    try:
        grid = load_grid(map_file, frame_id)
    except PolytopePlannerError as exc:
        rospy.logfatal("map_yaml_publisher: cannot load %r: %s", map_file, exc)
        return 1
    msgs = [grid_msg(grid)] + ([grid_msg(variant(grid))] if alternate else [])
    current = {"k": 0}
    pub = rospy.Publisher("map", OccupancyGrid, queue_size=1, latch=True)
    pub_meta = rospy.Publisher("map_metadata", MapMetaData, queue_size=1, latch=True)

    def publish():
        msg = msgs[current["k"] % len(msgs)]
        current["k"] += 1
        msg.header.stamp = rospy.Time.now()
        msg.info.map_load_time = msg.header.stamp
        pub.publish(msg)
        pub_meta.publish(msg.info)
        current["msg"] = msg

    rospy.Service("static_map", GetMap, lambda _req: GetMapResponse(map=current["msg"]))
    publish()
    msg = msgs[0]
    rospy.loginfo(
        "map_yaml_publisher: %s (%dx%d, %.3f m/cell)",
        map_file or "demo map",
        msg.info.width,
        msg.info.height,
        msg.info.resolution,
    )
    if period > 0:
        rospy.Timer(rospy.Duration(period), lambda _e: publish())
    rospy.spin()
    return 0
