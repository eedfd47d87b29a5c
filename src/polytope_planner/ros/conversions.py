"""Conversions between ROS messages and the core's types (the only module that knows both).

Names are symmetric, ``<core>_to_<msg>`` and ``<msg>_to_<core>``:

=========================================  ===============================================
core -> message                            message -> core
=========================================  ===============================================
``yaw_to_quaternion``                      ``quaternion_to_yaw``
``xy_yaw_to_pose``                         ``pose_to_xy_yaw`` (validated)
``gridmap_to_occupancy_grid``              ``occupancy_grid_to_gridmap`` (validated)
``polytope_map_to_msg``                    ``msg_to_polytope_map`` (validated)
``polytope_map_to_polygon_array``          ``polygon_array_to_polygons``
``poses_to_path_msg``                      ``path_msg_to_poses``
``points_to_point_msgs``                   ``point_msgs_to_points``
``points_to_marker``                       ``marker_to_points``
``dict_to_plan_path_response``             ``plan_path_request_to_options``
=========================================  ===============================================

plus ``polytope_map_to_markers`` (rviz only) and ``transform_xy_yaw`` (a tf transform applied
to a 2D pose). The ``msg_to_...`` functions that validate raise the core's
:class:`~polytope_planner.errors.InvalidPointError` / ``InvalidMapError``.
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
from ..options import PathOptions, option_table, point
from ..results import timing_fields
from .costmap import check_cells

try:  # upstream or the wire-compatible copy the set-up provides
    from jsk_recognition_msgs.msg import PolygonArray
except ImportError:  # pragma: no cover - the set-up always provides one
    PolygonArray = None

from ..msg import Polytope as PolytopeMsg
from ..msg import PolytopeMap as PolytopeMapMsg
from ..msg import Portal as PortalMsg
from ..srv import PlanPathResponse

__all__ = [
    "PolygonArray",
    "PolytopeMapMsg",
    "dict_to_plan_path_response",
    "gridmap_to_occupancy_grid",
    "marker_to_points",
    "msg_to_polytope_map",
    "occupancy_grid_to_gridmap",
    "path_msg_to_poses",
    "plan_path_request_to_options",
    "point_msgs_to_points",
    "points_to_marker",
    "points_to_point_msgs",
    "polygon_array_to_polygons",
    "polytope_map_to_markers",
    "polytope_map_to_msg",
    "polytope_map_to_polygon_array",
    "pose_to_xy_yaw",
    "poses_to_path_msg",
    "quaternion_to_yaw",
    "transform_xy_yaw",
    "xy_yaw_to_pose",
    "yaw_to_quaternion",
]


# ------------------------------------------------------------------------- poses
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


def xy_yaw_to_pose(xy, yaw=0.0):
    """geometry_msgs/Pose at ``xy`` (z = 0) rotated by ``yaw`` about z."""
    pose = Pose()
    pose.position.x, pose.position.y = float(xy[0]), float(xy[1])
    pose.orientation = yaw_to_quaternion(float(yaw))
    return pose


def pose_to_xy_yaw(pose):
    """``(np.array([x, y]), yaw)`` of a geometry_msgs/Pose; raises InvalidPointError for a
    non-finite position or a zero / non-finite quaternion."""
    xy = point([pose.position.x, pose.position.y], "position")
    return xy, quaternion_to_yaw(pose.orientation)


def transform_xy_yaw(transform, xy, yaw):
    """``(xy, yaw)`` of a 2D pose moved by a geometry_msgs/Transform (its yaw part only)."""
    t_yaw = quaternion_to_yaw(transform.rotation)
    c, s = math.cos(t_yaw), math.sin(t_yaw)
    x = transform.translation.x + c * xy[0] - s * xy[1]
    y = transform.translation.y + s * xy[0] + c * xy[1]
    return np.array([x, y]), yaw + t_yaw


# ------------------------------------------------------------------------- grids and maps
def occupancy_grid_to_gridmap(
    msg, unknown_as_obstacle=True, occupied_thresh=65, frame_id="map", max_cells=None
):
    """GridMap of a nav_msgs/OccupancyGrid (validated: size, at most ``max_cells`` cells when
    given, resolution, origin); in ``frame_id`` when the message's header has no frame."""
    info = msg.info
    check_cells(info.width, info.height, max_cells)  # before any allocation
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
        frame_id=msg.header.frame_id or frame_id,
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
    """polytope_planner/PolytopeMap of a core PolytopeMap (construction parameters, figures
    as JSON)."""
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
    msg.safety_offset = float(pmap.safety_offset)
    msg.params_json = json.dumps(pmap.params)
    msg.stats_json = json.dumps(pmap.stats)
    return msg


def msg_to_polytope_map(msg):
    """Core PolytopeMap of a polytope_planner/PolytopeMap message (validated).

    Half-spaces missing or inconsistent with the vertices are derived from them. A message
    of the definition without ``safety_offset`` (e.g. from an old bag) has the offset in
    ``params_json`` (0.0 when absent there too, as in :meth:`PolytopeMap.load`).
    """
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
    params = json.loads(msg.params_json or "{}")
    offset = getattr(msg, "safety_offset", params.get("safety_offset", 0.0))
    return PolytopeMap(
        polytopes=polys,
        portals=portals,
        primary_region=int(msg.primary_region),
        frame_id=msg.header.frame_id or "map",
        safety_offset=offset,
        params=params,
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


def polygon_array_to_polygons(msg):
    """``(vertices, labels)`` of a jsk_recognition_msgs/PolygonArray: a list of (m, 2) arrays
    and the list of labels."""
    polygons = [np.array([[q.x, q.y] for q in ps.polygon.points]) for ps in msg.polygons]
    return polygons, [int(label) for label in msg.labels]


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


# ------------------------------------------------------------------------- paths
def poses_to_path_msg(poses, header):
    """nav_msgs/Path of (k, 3) ``[x, y, yaw]`` poses, each stamped with ``header``."""
    msg = Path()
    msg.header = header
    for x, y, yaw in np.asarray(poses, dtype=float).reshape(-1, 3):
        msg.poses.append(PoseStamped(header=header, pose=xy_yaw_to_pose((x, y), yaw)))
    return msg


def path_msg_to_poses(msg):
    """(k, 3) ``[x, y, yaw]`` of a nav_msgs/Path (validated like :func:`pose_to_xy_yaw`)."""
    out = np.zeros((len(msg.poses), 3))
    for k, ps in enumerate(msg.poses):
        xy, yaw = pose_to_xy_yaw(ps.pose)
        out[k] = xy[0], xy[1], yaw
    return out


def points_to_point_msgs(points):
    """geometry_msgs/Point list (z = 0) of (k, 2) points."""
    return [Point(float(x), float(y), 0.0) for x, y in np.asarray(points, float).reshape(-1, 2)]


def point_msgs_to_points(msgs):
    """(k, 2) points of a geometry_msgs/Point list (z dropped)."""
    return np.array([[p.x, p.y] for p in msgs], dtype=float).reshape(-1, 2)


def points_to_marker(points, header, ns="control_points", color=(0.9, 0.1, 0.1), scale=0.08):
    """A SPHERE_LIST marker of (k, 2) points (e.g. the B-spline control points); DELETE when
    there are none."""
    m = Marker()
    m.header = header
    m.ns = ns
    m.id = 0
    m.type = Marker.SPHERE_LIST
    m.action = Marker.ADD if len(points) else Marker.DELETE
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color = ColorRGBA(color[0], color[1], color[2], 1.0)
    m.points = points_to_point_msgs(points)
    return m


def marker_to_points(msg):
    """(k, 2) points of a marker made by :func:`points_to_marker`."""
    return point_msgs_to_points(msg.points)


# ------------------------------------------------------------------------- PlanPath
_PATH_OPTIONS = {spec.name for spec in option_table(PathOptions)}


def plan_path_request_to_options(req):
    """``{name: value}`` PathOptions overrides of a PlanPath request.

    Every request field named like a PathOptions field is an override, unless it is empty,
    zero or negative: then the node's configured default applies.
    """
    out = {}
    for name in req.__slots__:
        if name in _PATH_OPTIONS:
            value = getattr(req, name)
            if value if isinstance(value, str) else value > 0:
                out[name] = value
    return out


def _uints(values):
    return [int(v) for v in values]


#: the conversion of a response value by the field's message type (others: as they are)
_BY_TYPE = {
    "bool": bool,
    "float64": float,
    "string": str,
    "uint8": int,
    "uint32": int,
    "uint32[]": _uints,
    "geometry_msgs/Point[]": points_to_point_msgs,
}


def dict_to_plan_path_response(fields, path_msg=None, map_stamp=None):
    """PlanPath response of :func:`polytope_planner.results.query_to_dict`'s dict.

    Each response field takes the value of the key of the same name, a field ``<step>_ms``
    the timing ``fields["timings_ms"][<step>]``; ``path`` is ``path_msg`` (the published
    nav_msgs/Path) and ``map_stamp`` the stamp of the map planned on. A None value (no query,
    or no map) leaves the field at its default. A response field without a source is a
    KeyError (``test_results.py`` checks that there is none).
    """
    values = dict(fields, **timing_fields(fields["timings_ms"]), path=path_msg)
    values["map_stamp"] = map_stamp
    resp = PlanPathResponse()
    for name, kind in zip(resp.__slots__, resp._slot_types):
        value = values[name]
        if value is not None:
            setattr(resp, name, _BY_TYPE.get(kind, lambda v: v)(value))
    return resp
