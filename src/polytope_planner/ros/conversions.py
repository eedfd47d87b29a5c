"""Conversions between ROS messages and the core's types (the only place that knows both).

Names are symmetric: ``occupancy_grid_to_gridmap`` / ``gridmap_to_occupancy_grid``,
``polytope_map_to_msg`` / ``msg_to_polytope_map``, and ``..._to_path_msg`` etc.
"""

import json
import math

import numpy as np
from geometry_msgs.msg import Point, Point32, PolygonStamped, Pose, PoseStamped, Quaternion
from nav_msgs.msg import OccupancyGrid, Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import InvalidMapError, InvalidPointError
from ..maps.gridmap import grid_from_occupancy
from ..maps.polytope_map import Polytope, PolytopeMap, Portal

try:  # upstream or the wire-compatible copy the set-up provides
    from jsk_recognition_msgs.msg import PolygonArray
except ImportError:  # pragma: no cover - the set-up always provides one
    PolygonArray = None

from ..msg import Polytope as PolytopeMsg
from ..msg import PolytopeMap as PolytopeMapMsg
from ..msg import Portal as PortalMsg

__all__ = [
    "yaw_to_quaternion",
    "quaternion_to_yaw",
    "pose_to_xy_yaw",
    "occupancy_grid_to_gridmap",
    "gridmap_to_occupancy_grid",
    "polytope_map_to_msg",
    "msg_to_polytope_map",
    "polytope_map_to_polygon_array",
    "polytope_map_to_markers",
    "points_to_path_msg",
    "points_to_marker",
]


def yaw_to_quaternion(yaw):
    """Quaternion of a rotation by ``yaw`` about z."""
    return Quaternion(0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def quaternion_to_yaw(q):
    """Yaw of a quaternion; raises InvalidPointError for a zero or non-finite quaternion."""
    v = np.array([q.x, q.y, q.z, q.w], dtype=float)
    if not np.all(np.isfinite(v)):
        raise InvalidPointError("orientation is not finite: %s" % (v.tolist(),))
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise InvalidPointError("orientation is a zero quaternion")
    x, y, z, w = v / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_to_xy_yaw(pose):
    """``(np.array([x, y]), yaw)`` of a geometry_msgs/Pose, validated (finite, unit quaternion)."""
    xy = np.array([pose.position.x, pose.position.y], dtype=float)
    if not np.all(np.isfinite(xy)):
        raise InvalidPointError("position is not finite: %s" % (xy.tolist(),))
    return xy, quaternion_to_yaw(pose.orientation)


def occupancy_grid_to_gridmap(msg, unknown_as_obstacle=True, occupied_thresh=65):
    """GridMap of a nav_msgs/OccupancyGrid (validated: size, resolution, origin)."""
    info = msg.info
    o = info.origin
    origin = np.array([o.position.x, o.position.y], dtype=float)
    if not np.all(np.isfinite(origin)):
        raise InvalidMapError("map origin is not finite: %s" % (origin.tolist(),))
    try:
        yaw = quaternion_to_yaw(o.orientation)
    except InvalidPointError as exc:
        raise InvalidMapError("map origin orientation: %s" % exc) from exc
    # numpy_msg(OccupancyGrid) gives an int8 array; a plain message a tuple of ints
    data = msg.data if isinstance(msg.data, np.ndarray) else np.array(msg.data, dtype=np.int16)
    return grid_from_occupancy(
        data,
        int(info.width),
        int(info.height),
        float(info.resolution),
        origin=(float(origin[0]), float(origin[1]), yaw),
        frame_id=msg.header.frame_id or "map",
        unknown_as_obstacle=unknown_as_obstacle,
        occupied_thresh=occupied_thresh,
    )


def gridmap_to_occupancy_grid(grid, values=None, stamp=None):
    """nav_msgs/OccupancyGrid of a GridMap: 100 occupied, 0 free, -1 unknown.

    ``values`` (int8 array of the grid's shape) overrides the derived cell values, for
    publishers that want to keep map_server's scale mode values.
    """
    msg = OccupancyGrid()
    msg.header.frame_id = grid.frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    h, w = grid.occupied.shape
    msg.info.width, msg.info.height = w, h
    msg.info.resolution = float(grid.resolution)
    msg.info.origin = Pose()
    msg.info.origin.position.x = float(grid.origin[0])
    msg.info.origin.position.y = float(grid.origin[1])
    msg.info.origin.orientation = yaw_to_quaternion(float(grid.origin[2]))
    if values is None:
        values = np.zeros((h, w), dtype=np.int8)
        values[grid.occupied] = 100
        values[grid.unknown] = -1
    msg.data = np.asarray(values, dtype=np.int8).ravel().tolist()
    return msg


def polytope_map_to_msg(pmap, header):
    """polytope_planner/PolytopeMap of a core PolytopeMap."""
    msg = PolytopeMapMsg()
    msg.header = header
    for p in pmap.polytopes:
        m = PolytopeMsg()
        m.x = p.vertices[:, 0].tolist()
        m.y = p.vertices[:, 1].tolist()
        m.a_x = p.A[:, 0].tolist()
        m.a_y = p.A[:, 1].tolist()
        m.b = p.b.tolist()
        m.region = int(p.region)
        msg.polytopes.append(m)
    for q in pmap.portals:
        m = PortalMsg()
        m.i, m.j, m.edge_i, m.edge_j = int(q.i), int(q.j), int(q.edge_i), int(q.edge_j)
        m.a = Point(float(q.a[0]), float(q.a[1]), 0.0)
        m.b = Point(float(q.b[0]), float(q.b[1]), 0.0)
        msg.portals.append(m)
    msg.primary_region = int(pmap.primary_region)
    msg.params_json = json.dumps(pmap.params)
    msg.stats_json = json.dumps(pmap.stats)
    return msg


def msg_to_polytope_map(msg):
    """Core PolytopeMap of a polytope_planner/PolytopeMap message (validated)."""
    polys = []
    n = len(msg.polytopes)
    for k, m in enumerate(msg.polytopes):
        v = np.column_stack([np.asarray(m.x, dtype=float), np.asarray(m.y, dtype=float)])
        if len(v) < 3 or not np.all(np.isfinite(v)):
            raise InvalidMapError("polytope %d has %d vertices or non-finite ones" % (k, len(v)))
        A = np.column_stack([np.asarray(m.a_x, dtype=float), np.asarray(m.a_y, dtype=float)])
        b = np.asarray(m.b, dtype=float)
        if A.shape == v.shape and b.shape == (len(v),) and np.all(np.isfinite(A)):
            polys.append(Polytope(vertices=v, A=A, b=b, region=int(m.region)))
        else:  # half-spaces missing or inconsistent: derive them from the vertices
            polys.append(Polytope.from_vertices(v, int(m.region)))
    portals = []
    for m in msg.portals:
        if not (m.i < n and m.j < n):
            raise InvalidMapError("portal %d-%d names a polytope beyond %d" % (m.i, m.j, n))
        portals.append(
            Portal(
                int(m.i),
                int(m.j),
                np.array([m.a.x, m.a.y]),
                np.array([m.b.x, m.b.y]),
                int(m.edge_i),
                int(m.edge_j),
            )
        )
    return PolytopeMap(
        polytopes=polys,
        portals=portals,
        primary_region=int(msg.primary_region),
        frame_id=msg.header.frame_id or "map",
        params=json.loads(msg.params_json or "{}"),
        stats=json.loads(msg.stats_json or "{}"),
    )


def polytope_map_to_polygon_array(pmap, header, indices=None):
    """jsk_recognition_msgs/PolygonArray: one polygon per polytope, labels = region id."""
    msg = PolygonArray()
    msg.header = header
    idx = range(len(pmap.polytopes)) if indices is None else indices
    for k in idx:
        p = pmap.polytopes[k]
        ps = PolygonStamped()
        ps.header = header
        ps.polygon.points = [Point32(float(x), float(y), 0.0) for x, y in p.vertices]
        msg.polygons.append(ps)
        msg.labels.append(int(p.region))
        msg.likelihood.append(1.0)
    return msg


_PALETTE = [
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.4, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
]


def polytope_map_to_markers(pmap, header, ns="polytopes", indices=None, color=None, alpha=0.35):
    """MarkerArray for stock rviz: filled polytopes (one TRIANGLE_LIST) and outlines.

    ``indices`` selects polytopes (default all); ``color`` (r, g, b) fills them all alike
    (default: a palette).
    """
    fill = Marker()
    fill.header = header
    fill.ns = ns + "/fill"
    fill.id = 0
    fill.type = Marker.TRIANGLE_LIST
    fill.action = Marker.ADD
    fill.pose.orientation.w = 1.0
    fill.scale.x = fill.scale.y = fill.scale.z = 1.0
    fill.color = ColorRGBA(1.0, 1.0, 1.0, alpha)  # rviz needs a non-zero alpha besides colors
    lines = Marker()
    lines.header = header
    lines.ns = ns + "/outline"
    lines.id = 1
    lines.type = Marker.LINE_LIST
    lines.action = Marker.ADD
    lines.pose.orientation.w = 1.0
    lines.scale.x = 0.02
    lines.color = ColorRGBA(0.1, 0.1, 0.1, 0.9)
    idx = range(len(pmap.polytopes)) if indices is None else indices
    for k in idx:
        r, g, b = color if color is not None else _PALETTE[k % len(_PALETTE)]
        rgba = ColorRGBA(r, g, b, alpha)
        v = pmap.polytopes[k].vertices
        for t in range(1, len(v) - 1):  # fan triangulation of a convex polygon
            for w in (v[0], v[t], v[t + 1]):
                fill.points.append(Point(float(w[0]), float(w[1]), 0.0))
                fill.colors.append(rgba)
        for t in range(len(v)):
            a, c = v[t], v[(t + 1) % len(v)]
            lines.points.append(Point(float(a[0]), float(a[1]), 0.0))
            lines.points.append(Point(float(c[0]), float(c[1]), 0.0))
    out = MarkerArray()
    out.markers = [fill, lines]
    return out


def points_to_path_msg(points, yaws, header):
    """nav_msgs/Path of (k, 2) points and (k,) yaws (the curve's tangent, goal yaw at the end)."""
    msg = Path()
    msg.header = header
    for (x, y), yaw in zip(np.asarray(points, dtype=float), np.asarray(yaws, dtype=float)):
        ps = PoseStamped()
        ps.header = header
        ps.pose.position.x = float(x)
        ps.pose.position.y = float(y)
        ps.pose.orientation = yaw_to_quaternion(float(yaw))
        msg.poses.append(ps)
    return msg


def points_to_marker(points, header, ns="control_points", color=(0.9, 0.1, 0.1), scale=0.08):
    """A SPHERE_LIST marker of (k, 2) points (e.g. the B-spline control points)."""
    m = Marker()
    m.header = header
    m.ns = ns
    m.id = 0
    m.type = Marker.SPHERE_LIST
    m.action = Marker.ADD if len(points) else Marker.DELETE
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = ColorRGBA(color[0], color[1], color[2], 1.0)
    m.points = [Point(float(x), float(y), 0.0) for x, y in np.asarray(points).reshape(-1, 2)]
    return m
