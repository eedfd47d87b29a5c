"""ROS node ``bspline_path_planner_node``: certified B-spline paths on the current map.

Subscribed topics
    ``map`` (nav_msgs/OccupancyGrid, latched) - the grid; the polytope map is built from it in a
    worker thread unless ``~use_polytope_map_topic`` is set.
    ``poly_map_construct/polytope_map`` (polytope_planner/PolytopeMap; parameter
    ``~polytope_map_topic``) - used instead of building, when ``~use_polytope_map_topic``.
    ``/move_base_simple/goal`` (geometry_msgs/PoseStamped, rviz "2D Nav Goal") - plan from the
    robot pose to it and publish the result.
    ``/initialpose`` (geometry_msgs/PoseWithCovarianceStamped, rviz "2D Pose Estimate") - the
    start when tf has no ``global_frame`` -> ``robot_base_frame`` transform.

Published topics
    ``~plan`` (nav_msgs/Path) - poses along the curve, oriented along its tangent, the goal's
    orientation at the end. ``~control_points`` (visualization_msgs/Marker) - B-spline control
    points. ``~polytope_sequence`` (jsk_recognition_msgs/PolygonArray) - S_1..S_q, and the
    same as ``~sequence_markers`` (visualization_msgs/MarkerArray) for stock rviz.

Services
    ``~make_plan`` (nav_msgs/GetPlan) - move_base's contract: start, goal, tolerance -> plan;
    an empty plan on failure (the reason is logged). An empty start frame uses the robot pose.
    ``~plan_path`` (polytope_planner/PlanPath) - degree, method, solver, time limit, headings ->
    path, control points, sequence, status code, message, timings.

Parameters (private, read once; defaults in config/bspline_path_planner.yaml)
    Every core option (``~safety_offset``, ``~rdp_outer``, ``~rdp_inner``,
    ``~min_obstacle_area``, ``~unknown_as_obstacle``, ``~decomposition``, ``~degree``,
    ``~method``, ``~solver``, ``~sample_spacing``, ``~time_limit``, ``~max_move``, ...), and
    ``~global_frame`` ("map"), ``~robot_base_frame`` ("base_link"), ``~tf_timeout`` (s),
    ``~use_polytope_map_topic`` (false), ``~polytope_map_topic``, ``~polytope_map_timeout`` (s:
    without a polytope map for the current grid by then, the node builds its own),
    ``~replan_on_map_change``
    (false), ``~use_start_heading`` / ``~use_goal_heading`` (false).
"""

import collections
import dataclasses
import math
import threading
import time

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan, GetPlanResponse
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import InvalidParameterError, InvalidPointError, PolytopePlannerError
from ..planner import PolytopePlanner
from ..srv import PlanPath, PlanPathResponse
from . import conversions as conv
from .params import config_defaults, planner_config_from_params, read_params, run_node
from .poly_map_construct import LatestWorker

__all__ = ["BSplinePathPlannerNode", "main", "STATUS_NO_MAP", "STATUS_FRAME"]

#: status codes of the node itself (the core's errors carry their own ``code``)
STATUS_NO_MAP = 40
STATUS_FRAME = 41
STATUS_INTERNAL = 99

NODE_DEFAULTS = {
    "global_frame": "map",
    "robot_base_frame": "base_link",
    "tf_timeout": 0.2,
    "use_polytope_map_topic": False,
    "polytope_map_topic": "poly_map_construct/polytope_map",
    "polytope_map_timeout": 3.0,
    "replan_on_map_change": False,
    "use_start_heading": False,
    "use_goal_heading": False,
}


Planned = collections.namedtuple("Planned", "header result planner map_stamp path_msg")
#: what a request plans on, replaced as a whole when a new map is ready
MapState = collections.namedtuple("MapState", "planner stamp")


class NodeError(PolytopePlannerError):
    """A request the node cannot serve (no map yet, unknown frame, no start pose)."""

    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


class BSplinePathPlannerNode:
    """Plans on the latest map; see the module docstring for the ROS interface."""

    def __init__(self):
        defaults = config_defaults()
        defaults.update(NODE_DEFAULTS)
        self.params = read_params(defaults)
        self.config = planner_config_from_params(self.params)
        self.global_frame = self.params["global_frame"]
        self._state = None  # MapState: a request plans on one consistent snapshot
        self._grids = {}  # stamp -> grid, waiting for their polytope map (topic mode)
        self._plan_lock = threading.Lock()  # IPOPT (MUMPS) solves one problem at a time
        self._initial_pose = None
        self._current_goal = None
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)

        self.pub_plan = rospy.Publisher("~plan", Path, queue_size=1, latch=True)
        self.pub_cp = rospy.Publisher("~control_points", Marker, queue_size=1, latch=True)
        self.pub_seq = rospy.Publisher(
            "~polytope_sequence", conv.PolygonArray, queue_size=1, latch=True
        )
        self.pub_seq_markers = rospy.Publisher(
            "~sequence_markers", MarkerArray, queue_size=1, latch=True
        )
        self.worker = LatestWorker(self._build_from_grid, name="planner_map_build")
        self.sub_map = rospy.Subscriber("map", numpy_msg(OccupancyGrid), self._on_map, queue_size=1)
        if self.params["use_polytope_map_topic"]:
            self.sub_pmap = rospy.Subscriber(
                self.params["polytope_map_topic"],
                conv.PolytopeMapMsg,
                self._on_polytope_map,
                queue_size=1,
            )
        self.sub_goal = rospy.Subscriber(
            "/move_base_simple/goal", PoseStamped, self._on_goal, queue_size=1
        )
        self.sub_init = rospy.Subscriber(
            "/initialpose", PoseWithCovarianceStamped, self._on_initial_pose, queue_size=1
        )
        self.srv_make_plan = rospy.Service("~make_plan", GetPlan, self._on_make_plan)
        self.srv_plan_path = rospy.Service("~plan_path", PlanPath, self._on_plan_path)

    # ------------------------------------------------------------------ maps
    def _on_map(self, msg):
        try:
            grid = conv.occupancy_grid_to_gridmap(msg, self.config.map.unknown_as_obstacle)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: ignoring a malformed map: %s", rospy.get_name(), exc)
            self._state = None
            return
        if self.params["use_polytope_map_topic"]:
            self._grids = {msg.header.stamp: grid}
            # poly_map_construct may not be running: build our own if its map does not come
            rospy.Timer(
                rospy.Duration(self.params["polytope_map_timeout"]),
                lambda _event: self._own_map_if_missing(grid, msg.header.stamp),
                oneshot=True,
            )
        else:
            self.worker.submit((grid, msg.header.stamp))

    def _own_map_if_missing(self, grid, stamp):
        state = self._state
        if self._grids.get(stamp) is grid and (state is None or state.stamp != stamp):
            rospy.logwarn(
                "%s: no polytope map on %s for the map of %s within %.1f s: building my own",
                rospy.get_name(),
                self.params["polytope_map_topic"],
                stamp,
                self.params["polytope_map_timeout"],
            )
            self.worker.submit((grid, stamp))

    def _on_polytope_map(self, msg):
        grid = self._grids.get(msg.header.stamp)
        if grid is None:
            rospy.logwarn(
                "%s: polytope map of an unknown grid (stamp %s) ignored",
                rospy.get_name(),
                msg.header.stamp,
            )
            return
        try:
            pmap = conv.msg_to_polytope_map(msg)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: malformed polytope map: %s", rospy.get_name(), exc)
            return
        if not len(pmap):
            rospy.logerr(
                "%s: the polytope map is empty (%s)",
                rospy.get_name(),
                pmap.stats.get("error", "no polytope"),
            )
            self._state = None
            return
        planner = PolytopePlanner(grid, self.config, pmap=pmap)
        if self._state is None:
            planner.warm_up()  # the first request should not pay for the solver's start-up
        self._set_state(MapState(planner, msg.header.stamp))

    def _build_from_grid(self, item):
        grid, stamp = item
        try:
            planner = PolytopePlanner(grid, self.config)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: cannot build the polytope map: %s", rospy.get_name(), exc)
            self._state = None
            return
        warm_ms = planner.warm_up() if self._state is None else 0.0
        rospy.loginfo(
            "%s: %d polytopes in %.1f ms (solver warm-up %.1f ms)",
            rospy.get_name(),
            len(planner.pmap),
            planner.map_ms,
            warm_ms,
        )
        self._set_state(MapState(planner, stamp))

    def _set_state(self, state):
        self._state = state
        if self.params["replan_on_map_change"] and self._current_goal is not None:
            self._on_goal(self._current_goal)

    # ------------------------------------------------------------------ poses
    def _to_map_frame(self, pose_stamped, frame):
        """(xy, yaw) of a PoseStamped in ``frame`` (tf when the frames differ)."""
        src = pose_stamped.header.frame_id
        if not src:
            raise NodeError("pose has an empty frame_id", STATUS_FRAME)
        xy, yaw = conv.pose_to_xy_yaw(pose_stamped.pose)
        if src.lstrip("/") == frame.lstrip("/"):
            return xy, yaw
        try:
            t = self.tf_buffer.lookup_transform(
                frame, src, rospy.Time(0), rospy.Duration(self.params["tf_timeout"])
            )
        except (
            tf2_ros.LookupException,
            tf2_ros.ExtrapolationException,
            tf2_ros.ConnectivityException,
            tf2_ros.TimeoutException,
        ) as exc:
            raise NodeError(
                "unknown frame %r (no transform to %r: %s)" % (src, frame, exc), STATUS_FRAME
            ) from exc
        return _apply_transform(t.transform, xy, yaw)

    def robot_pose(self, frame):
        """(xy, yaw) of the robot in ``frame``: tf first, then the last /initialpose."""
        try:
            t = self.tf_buffer.lookup_transform(
                frame,
                self.params["robot_base_frame"],
                rospy.Time(0),
                rospy.Duration(self.params["tf_timeout"]),
            )
            tr = t.transform
            return _apply_transform(tr, np.zeros(2), 0.0)
        except (
            tf2_ros.LookupException,
            tf2_ros.ExtrapolationException,
            tf2_ros.ConnectivityException,
            tf2_ros.TimeoutException,
        ):
            pass
        if self._initial_pose is not None:
            return self._to_map_frame(self._initial_pose, frame)
        raise NodeError(
            "no start pose: no tf %s -> %s and no /initialpose yet"
            % (frame, self.params["robot_base_frame"]),
            STATUS_FRAME,
        )

    def _on_initial_pose(self, msg):
        ps = PoseStamped(header=msg.header, pose=msg.pose.pose)
        try:
            conv.pose_to_xy_yaw(ps.pose)
        except InvalidPointError as exc:
            rospy.logerr("%s: ignoring /initialpose: %s", rospy.get_name(), exc)
            return
        self._initial_pose = ps

    # ------------------------------------------------------------------ planning
    def plan(
        self,
        start_ps,
        goal_ps,
        tolerance=0.0,
        degree=0,
        method="",
        solver="",
        time_limit=0.0,
        use_start_heading=None,
        use_goal_heading=None,
    ):
        """Plan; returns a :class:`Planned` or raises PolytopePlannerError."""
        state = self._state
        if state is None:
            raise NodeError("no map yet (or the last map was invalid)", STATUS_NO_MAP)
        planner = state.planner
        frame = planner.grid.frame_id or self.global_frame
        if start_ps is None or not start_ps.header.frame_id:
            start, start_yaw = self.robot_pose(frame)
        else:
            start, start_yaw = self._to_map_frame(start_ps, frame)
        goal, goal_yaw = self._to_map_frame(goal_ps, frame)
        overrides = {}
        if degree:
            overrides["degree"] = int(degree)
        if method:
            overrides["method"] = method
        if solver:
            overrides["solver"] = solver
        if time_limit > 0:
            overrides["time_limit"] = float(time_limit)
        if use_start_heading is None:
            use_start_heading = self.params["use_start_heading"]
        if use_goal_heading is None:
            use_goal_heading = self.params["use_goal_heading"]
        path_fields = {f.name for f in dataclasses.fields(planner.config.path)}
        if use_start_heading and "start_heading" in path_fields:
            overrides["start_heading"] = start_yaw
        if use_goal_heading and "goal_heading" in path_fields:
            overrides["goal_heading"] = goal_yaw
        seq_options = None
        if tolerance and tolerance > 0:
            seq_options = dataclasses.replace(planner.config.sequence, max_move=float(tolerance))
        try:
            with self._plan_lock:
                result = planner.plan(start, goal, sequence_options=seq_options, **overrides)
        except TypeError as exc:  # an override the options refuse
            raise InvalidParameterError(str(exc)) from exc
        header = Header(stamp=rospy.Time.now(), frame_id=frame)
        yaws = _tangent_yaws(result.path)
        if len(yaws):
            yaws[-1] = goal_yaw
        path_msg = conv.points_to_path_msg(result.path.points, yaws, header)
        return Planned(header, result, planner, state.stamp, path_msg)

    def publish(self, planned):
        header, result = planned.header, planned.result
        self.pub_plan.publish(planned.path_msg)
        self.pub_cp.publish(conv.points_to_marker(result.path.control_points, header))
        pmap, indices = planned.planner.pmap, result.sequence.indices
        self.pub_seq.publish(conv.polytope_map_to_polygon_array(pmap, header, indices))
        self.pub_seq_markers.publish(
            conv.polytope_map_to_markers(
                pmap, header, ns="sequence", indices=indices, color=(1.0, 0.85, 0.1), alpha=0.5
            )
        )

    def _on_goal(self, msg):
        t0 = time.perf_counter()
        self._current_goal = msg
        try:
            planned = self.plan(None, msg)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: no plan to the goal: %s", rospy.get_name(), exc)
            self.pub_plan.publish(
                Path(header=Header(stamp=rospy.Time.now(), frame_id=self.global_frame))
            )
            return
        except Exception:  # noqa: BLE001 - never a dead node
            rospy.logerr("%s: unexpected error while planning", rospy.get_name(), exc_info=True)
            return
        self.publish(planned)
        result = planned.result
        rospy.loginfo(
            "%s: plan of %.2f m through %d polytopes (%s), goal to plan %.1f ms",
            rospy.get_name(),
            result.path.length,
            len(result.sequence.indices),
            result.path.method,
            (time.perf_counter() - t0) * 1e3,
        )

    def _on_make_plan(self, req):
        try:
            planned = self.plan(req.start, req.goal, tolerance=req.tolerance)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: make_plan failed: %s", rospy.get_name(), exc)
            return GetPlanResponse(
                plan=Path(header=Header(stamp=rospy.Time.now(), frame_id=self.global_frame))
            )
        except Exception:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in make_plan", rospy.get_name(), exc_info=True)
            return GetPlanResponse(plan=Path())
        self.pub_plan.publish(planned.path_msg)
        return GetPlanResponse(plan=planned.path_msg)

    def _on_plan_path(self, req):
        resp = PlanPathResponse()
        t0 = time.perf_counter()
        try:
            start = req.start if req.start.header.frame_id else None
            planned = self.plan(
                start,
                req.goal,
                degree=req.degree,
                method=req.method,
                solver=req.solver,
                time_limit=req.time_limit,
                use_start_heading=req.use_start_heading,
                use_goal_heading=req.use_goal_heading,
            )
        except PolytopePlannerError as exc:
            resp.status = int(getattr(exc, "code", 1)) or 1
            resp.message = "%s: %s" % (type(exc).__name__, exc)
            resp.path.header.frame_id = self.global_frame
            rospy.logerr("%s: plan_path failed: %s", rospy.get_name(), resp.message)
            return resp
        except Exception as exc:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in plan_path", rospy.get_name(), exc_info=True)
            resp.status = STATUS_INTERNAL
            resp.message = "internal error: %r" % (exc,)
            return resp
        result = planned.result
        path = result.path
        resp.status = 0
        resp.message = path.fallback_reason or "ok"
        resp.path = planned.path_msg
        resp.control_points = [conv.Point(float(x), float(y), 0.0) for x, y in path.control_points]
        resp.sequence = [int(k) for k in result.sequence.indices]
        resp.map_stamp = planned.map_stamp
        resp.method = path.method
        resp.length = float(path.length)
        resp.min_clearance = float(path.min_clearance)
        resp.start_heading_honoured = bool(getattr(path, "start_heading_honoured", False))
        resp.goal_heading_honoured = bool(getattr(path, "goal_heading_honoured", False))
        resp.map_ms = float(planned.planner.map_ms)
        resp.sequence_ms = float(result.timings_ms["sequence"])
        resp.optimisation_ms = float(result.timings_ms["optimisation"])
        resp.total_ms = (time.perf_counter() - t0) * 1e3
        self.publish(planned)
        return resp


def _apply_transform(tr, xy, yaw):
    """Apply a geometry_msgs/Transform (its yaw part) to a 2D pose."""
    t_yaw = conv.quaternion_to_yaw(tr.rotation)
    c, s = math.cos(t_yaw), math.sin(t_yaw)
    x = tr.translation.x + c * xy[0] - s * xy[1]
    y = tr.translation.y + s * xy[0] + c * xy[1]
    return np.array([x, y]), yaw + t_yaw


def _tangent_yaws(path):
    """Yaw of the curve's tangent at each path point (a copy: the caller may change it)."""
    return np.array(path.headings, dtype=float)


def main(argv=None):
    return run_node("bspline_path_planner_node", BSplinePathPlannerNode, argv)
