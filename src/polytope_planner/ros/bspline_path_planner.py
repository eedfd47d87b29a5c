"""ROS node ``bspline_path_planner_node``: certified B-spline paths on the current map."""

import collections
import dataclasses
import threading

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan, GetPlanResponse
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import InvalidPointError, PolytopePlannerError
from ..planner import PolytopePlanner
from ..results import query_to_dict
from ..srv import PlanPath
from ..timing import Stopwatch
from . import conversions as conv
from .frames import TF_ERRORS, Frames
from .params import (
    BSPLINE_PATH_PLANNER,
    PlannerNodeParams,
    documents,
    planner_config,
    read_params,
    run_node,
)
from .worker import LatestWorker

__all__ = ["BSplinePathPlannerNode", "main", "STATUS_NO_MAP", "STATUS_FRAME", "STATUS_INTERNAL"]

#: status codes of the node itself (the core's errors carry their own ``code``)
STATUS_NO_MAP = 40
STATUS_FRAME = 41
STATUS_INTERNAL = 99

#: a planned request: the path's header, the core's PlanResult, the planner (map) it was
#: planned on, that map's stamp and the published nav_msgs/Path
Planned = collections.namedtuple("Planned", "header result planner map_stamp path_msg")
#: what a request plans on, replaced as a whole when a new map is ready
MapState = collections.namedtuple("MapState", "planner stamp")


class NodeError(PolytopePlannerError):
    """A request the node cannot serve (no map yet, unknown frame, no start pose)."""

    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


@documents(BSPLINE_PATH_PLANNER)
class BSplinePathPlannerNode:
    """Plans certified B-spline paths on the latest map.

    A request plans on one consistent snapshot (grid, polytope map, planner) and never kills
    the node: a failure is an error log plus an empty plan (``make_plan``, goals) or a
    non-zero ``status`` with a ``message`` (``plan_path``). Status codes are the core's error
    codes (:mod:`polytope_planner.errors`), :data:`STATUS_NO_MAP` (no valid map yet),
    :data:`STATUS_FRAME` (unknown frame, no start pose) and :data:`STATUS_INTERNAL`.

    Subscribed topics
        ``map`` (nav_msgs/OccupancyGrid, latched) - the grid; the polytope map is built from
        it in a worker thread unless ``~use_polytope_map_topic`` is set.
        ``poly_map_construct/polytope_map`` (polytope_planner/PolytopeMap; parameter
        ``~polytope_map_topic``) - used instead of building, with ``~use_polytope_map_topic``.
        ``/move_base_simple/goal`` (geometry_msgs/PoseStamped, rviz "2D Nav Goal") - plan
        from the robot pose to it and publish the result.
        ``/initialpose`` (geometry_msgs/PoseWithCovarianceStamped, rviz "2D Pose Estimate") -
        the start when tf has no ``~global_frame`` -> ``~robot_base_frame`` transform.

    Published topics (all latched)
        ``~plan`` (nav_msgs/Path) - poses along the curve, oriented along its tangent, the
        goal's orientation at the end (also the plans of ``make_plan`` and ``plan_path``).
        ``~control_points`` (visualization_msgs/Marker) - B-spline control points.
        ``~polytope_sequence`` (jsk_recognition_msgs/PolygonArray) - S_1..S_q.
        ``~sequence_markers`` (visualization_msgs/MarkerArray) - S_1..S_q for stock rviz.

    Services
        ``~make_plan`` (nav_msgs/GetPlan) - move_base's contract: start, goal, tolerance
        (> 0: replaces ``~max_move``) -> plan; an empty plan on failure (the reason is
        logged). An empty start frame uses the robot pose.
        ``~plan_path`` (polytope_planner/PlanPath) - start (empty frame: the robot pose),
        goal, PathOptions overrides (``degree``, ``method``, ``solver``, ``time_limit``,
        ``max_curvature``; empty or zero: the parameter), ``use_start_heading`` /
        ``use_goal_heading`` -> path, control points, sequence, status, message (the
        fall-back and curvature reasons), ``curvature_ok``, ``max_curvature``, timings (the
        fields of :func:`polytope_planner.results.query_to_dict`).
    """

    def __init__(self):
        params = read_params(BSPLINE_PATH_PLANNER)
        self.config = planner_config(params)
        self.params = params[PlannerNodeParams]
        self._state = None  # MapState: a request plans on one consistent snapshot
        self._grids = {}  # stamp -> grid, waiting for their polytope map (topic mode)
        self._plan_lock = threading.Lock()  # IPOPT (MUMPS) solves one problem at a time
        self._initial_pose = None
        self._current_goal = None
        self.frames = Frames(self.params.tf_timeout)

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
        if self.params.use_polytope_map_topic:
            self.sub_pmap = rospy.Subscriber(
                self.params.polytope_map_topic,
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
            grid = conv.occupancy_grid_to_gridmap(
                msg, self.config.map.unknown_as_obstacle, frame_id=self.params.global_frame
            )
        except PolytopePlannerError as exc:
            rospy.logerr("%s: ignoring a malformed map: %s", rospy.get_name(), exc)
            self._state = None
            return
        if self.params.use_polytope_map_topic:
            self._grids = {msg.header.stamp: grid}
            # poly_map_construct may not be running: build our own if its map does not come
            rospy.Timer(
                rospy.Duration(self.params.polytope_map_timeout),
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
                self.params.polytope_map_topic,
                stamp,
                self.params.polytope_map_timeout,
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
        if self.params.replan_on_map_change and self._current_goal is not None:
            self._on_goal(self._current_goal)

    # ------------------------------------------------------------------ poses
    def _to_map_frame(self, pose_stamped, frame):
        """(xy, yaw) of a PoseStamped in ``frame``; NodeError for an empty or unknown frame."""
        src = pose_stamped.header.frame_id
        if not src:
            raise NodeError("pose has an empty frame_id", STATUS_FRAME)
        xy, yaw = conv.pose_to_xy_yaw(pose_stamped.pose)
        try:
            return self.frames.xy_yaw(xy, yaw, src, frame)
        except TF_ERRORS as exc:
            raise NodeError(
                "unknown frame %r (no transform to %r: %s)" % (src, frame, exc), STATUS_FRAME
            ) from exc

    def robot_pose(self, frame):
        """(xy, yaw) of the robot in ``frame``: tf first, then the last /initialpose."""
        pose = self.frames.origin(self.params.robot_base_frame, frame)
        if pose is not None:
            return pose
        if self._initial_pose is not None:
            return self._to_map_frame(self._initial_pose, frame)
        raise NodeError(
            "no start pose: no tf %s -> %s and no /initialpose yet"
            % (frame, self.params.robot_base_frame),
            STATUS_FRAME,
        )

    def _on_initial_pose(self, msg):
        try:
            conv.pose_to_xy_yaw(msg.pose.pose)
        except InvalidPointError as exc:
            rospy.logerr("%s: ignoring /initialpose: %s", rospy.get_name(), exc)
            return
        self._initial_pose = PoseStamped(header=msg.header, pose=msg.pose.pose)

    # ------------------------------------------------------------------ planning
    def plan(
        self,
        start_ps,
        goal_ps,
        options=None,
        tolerance=0.0,
        use_start_heading=None,
        use_goal_heading=None,
    ):
        """Plan from ``start_ps`` to ``goal_ps`` (PoseStamped) on the current map.

        ``start_ps`` None or with an empty frame: the robot's pose. ``options``: PathOptions
        overrides (``{name: value}``); ``tolerance`` > 0 replaces ``max_move``; the heading
        flags default to the parameters and take the start's / goal's yaw. Returns a
        :data:`Planned`; raises a PolytopePlannerError (:class:`NodeError` for the node's own
        failures).
        """
        state = self._state
        if state is None:
            raise NodeError("no map yet (or the last map was invalid)", STATUS_NO_MAP)
        planner = state.planner
        frame = planner.grid.frame_id
        if start_ps is None or not start_ps.header.frame_id:
            start, start_yaw = self.robot_pose(frame)
        else:
            start, start_yaw = self._to_map_frame(start_ps, frame)
        goal, goal_yaw = self._to_map_frame(goal_ps, frame)
        overrides = dict(options or {})
        if self.params.use_start_heading if use_start_heading is None else use_start_heading:
            overrides["start_heading"] = start_yaw
        if self.params.use_goal_heading if use_goal_heading is None else use_goal_heading:
            overrides["goal_heading"] = goal_yaw
        seq_options = None
        if tolerance > 0:
            seq_options = dataclasses.replace(planner.config.sequence, max_move=float(tolerance))
        with self._plan_lock:
            result = planner.plan(start, goal, sequence_options=seq_options, **overrides)
        header = Header(stamp=rospy.Time.now(), frame_id=frame)
        poses = np.column_stack([result.path.points, result.path.headings])
        poses[-1, 2] = goal_yaw  # the tangent along the path, the goal's orientation at its end
        return Planned(header, result, planner, state.stamp, conv.poses_to_path_msg(poses, header))

    def publish(self, planned):
        """Publish a plan on ``~plan`` and its control points and sequence for rviz."""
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

    def _empty_path(self):
        return Path(header=Header(stamp=rospy.Time.now(), frame_id=self.params.global_frame))

    def _on_goal(self, msg):
        watch = Stopwatch()
        self._current_goal = msg
        try:
            planned = self.plan(None, msg)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: no plan to the goal: %s", rospy.get_name(), exc)
            self.pub_plan.publish(self._empty_path())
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
            watch.elapsed(),
        )
        if not result.path.curvature_ok:
            rospy.logwarn("%s: %s", rospy.get_name(), result.path.curvature_reason)

    def _on_make_plan(self, req):
        try:
            planned = self.plan(req.start, req.goal, tolerance=req.tolerance)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: make_plan failed: %s", rospy.get_name(), exc)
            return GetPlanResponse(plan=self._empty_path())
        except Exception:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in make_plan", rospy.get_name(), exc_info=True)
            return GetPlanResponse(plan=Path())
        self.pub_plan.publish(planned.path_msg)
        return GetPlanResponse(plan=planned.path_msg)

    def _on_plan_path(self, req):
        try:
            planned = self.plan(
                req.start,
                req.goal,
                conv.plan_path_request_to_options(req),
                use_start_heading=req.use_start_heading,
                use_goal_heading=req.use_goal_heading,
            )
        except PolytopePlannerError as exc:
            message = "%s: %s" % (type(exc).__name__, exc)
            rospy.logerr("%s: plan_path failed: %s", rospy.get_name(), message)
            empty = Path(header=Header(frame_id=self.params.global_frame))
            fields = query_to_dict(status=int(exc.code) or 1, message=message)
            return conv.dict_to_plan_path_response(fields, empty)
        except Exception as exc:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in plan_path", rospy.get_name(), exc_info=True)
            fields = query_to_dict(status=STATUS_INTERNAL, message="internal error: %r" % (exc,))
            return conv.dict_to_plan_path_response(fields)
        result = planned.result
        notes = [result.path.fallback_reason, result.path.curvature_reason]
        fields = query_to_dict(
            result, planned.planner.map_ms, message="; ".join(n for n in notes if n) or "ok"
        )
        self.publish(planned)
        return conv.dict_to_plan_path_response(fields, planned.path_msg, planned.map_stamp)


def main(argv=None):
    return run_node("bspline_path_planner_node", BSplinePathPlannerNode, argv)
