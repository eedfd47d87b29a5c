"""ROS node ``bspline_path_planner_node``: certified B-spline paths on the current map."""

import collections
import dataclasses
import threading
import time

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from map_msgs.msg import OccupancyGridUpdate
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan, GetPlanResponse
from rospy.numpy_msg import numpy_msg
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import (
    InvalidMapError,
    InvalidParameterError,
    InvalidPointError,
    PointTooFarError,
    PolytopePlannerError,
)
from ..planner import PolytopePlanner
from ..results import query_to_dict
from ..srv import PlanPath
from ..timing import Stopwatch
from . import conversions as conv
from .costmap import CostmapTracker, FullRebuilds, RequestActivity, updated_planner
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

__all__ = [
    "BSplinePathPlannerNode",
    "main",
    "STATUS_NO_MAP",
    "STATUS_FRAME",
    "STATUS_MAP_TIMEOUT",
    "STATUS_INTERNAL",
]

#: status codes of the node itself (the core's errors carry their own ``code``)
STATUS_NO_MAP = 40
STATUS_FRAME = 41
STATUS_MAP_TIMEOUT = 42
STATUS_INTERNAL = 99

#: a planned request: the path's header, the core's PlanResult, the planner (map) it was
#: planned on, that map's stamp and the published nav_msgs/Path
Planned = collections.namedtuple("Planned", "header result planner map_stamp path_msg lock_ms")
#: what a request plans on, replaced as a whole when a new map is ready: the planner (None
#: when the map could not be built, ``error`` says why), the stamp of the grid or costmap
#: version, the grid (to rebuild it with another safety offset) and the offset it keeps
MapState = collections.namedtuple("MapState", "planner stamp grid offset error")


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
    :data:`STATUS_FRAME` (unknown frame, no start pose), :data:`STATUS_MAP_TIMEOUT` (the map
    version a request asks for did not come in time) and :data:`STATUS_INTERNAL`.

    Subscribed topics
        ``map`` (nav_msgs/OccupancyGrid, latched; ``~map_source`` map) - the grid; the
        polytope map is built from it in a worker thread unless ``~use_polytope_map_topic``
        is set.
        ``costmap`` (nav_msgs/OccupancyGrid; parameter ``~costmap_topic``; ``~map_source``
        costmap) - full grids of a costmap with costmap_2d's values (0 free, 1..98 scaled
        costs, 99 inscribed, 100 lethal, -1 no information): cells of cost >=
        ``~obstacle_cost`` are obstacles, -1 unknown. Frames are its ``header.frame_id``.
        ``costmap_updates`` (map_msgs/OccupancyGridUpdate; ``~costmap_topic`` + ``_updates``)
        - windows of changed cells, applied to the last full grid; the polytope map follows
        them lazily: while a request plans, updates wait (they would compete with it for the
        interpreter) unless a request waits for them, and all the windows that arrived
        meanwhile are applied together as one new version
        (:class:`~polytope_planner.ros.costmap.RequestActivity`); when no request is in
        flight, as they come. A bad grid
        or update (outside the grid, wrong data length, bad resolution, more than
        ``~max_cells`` cells, an update before any full grid) is logged and ignored: the last
        good map stays. The map follows the changed windows incrementally; after
        ``~full_rebuild_updates`` such versions or ``~full_rebuild_period`` seconds it is
        built in full in a background thread (started when no request is in flight), caught
        up with the versions that came meanwhile and swapped in
        (:class:`~polytope_planner.ros.costmap.FullRebuilds`: resets the slight drift of
        chained updates; requests go on with the current map meanwhile).
        ``poly_map_construct/polytope_map`` (polytope_planner/PolytopeMap; parameter
        ``~polytope_map_topic``) - used instead of building, with ``~use_polytope_map_topic``.
        ``~goal_topic`` (default ``/move_base_simple/goal``; geometry_msgs/PoseStamped, rviz
        "2D Nav Goal"; empty: not subscribed, as under move_base) - plan
        from the robot pose to it and publish the result.
        ``/initialpose`` (geometry_msgs/PoseWithCovarianceStamped, rviz "2D Pose Estimate") -
        the start when tf has no ``~global_frame`` -> ``~robot_base_frame`` transform.

    Published topics (all latched)
        ``~plan`` (nav_msgs/Path) - poses along the curve, oriented along its tangent, the
        goal's orientation at the end (also the plans of ``make_plan`` and ``plan_path``).
        ``~control_points`` (visualization_msgs/Marker) - B-spline control points.
        ``~polytope_sequence`` (jsk_recognition_msgs/PolygonArray) - S_1..S_q.
        ``~sequence_markers`` (visualization_msgs/MarkerArray) - S_1..S_q for stock rviz.
        (These three follow ``~plan`` from a background thread, off the request's time.)

    Services
        ``~make_plan`` (nav_msgs/GetPlan) - move_base's contract: start, goal, tolerance
        (> 0: replaces ``~max_move``) -> plan; an empty plan on failure (the reason is
        logged). An empty start frame uses the robot pose.
        ``~plan_path`` (polytope_planner/PlanPath) - start (empty frame: the robot pose),
        goal, PathOptions overrides (``degree``, ``method``, ``solver``, ``time_limit``,
        ``max_curvature``; empty or zero: the parameter), ``use_start_heading`` /
        ``use_goal_heading``, ``max_move`` and ``safety_offset`` (0: the parameter; a new
        offset rebuilds the map), ``costmap_stamp`` (plan on the first map version stamped
        at or after it, waiting up to ``~costmap_timeout``; 0: the current one) -> path,
        control points, sequence, status, message (the fall-back and curvature reasons),
        ``map_stamp`` (the version planned on), ``start_moved`` / ``goal_moved`` (m) and
        ``goal_other_region``, ``curvature_ok``, ``max_curvature``, timings (the fields of
        :func:`polytope_planner.results.query_to_dict`).
    """

    def __init__(self):
        params = read_params(BSPLINE_PATH_PLANNER)
        self.config = planner_config(params)
        self.params = params[PlannerNodeParams]
        self._state = None  # MapState: a request plans on one consistent snapshot
        self._state_cv = threading.Condition()  # notified on every new state
        self._offset = self.config.map.safety_offset  # the offset maps are built with
        self._pending = None  # (grid, stamp) of /map waiting for the worker
        self._pending_lock = threading.Lock()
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
        self.worker = LatestWorker(self._refresh, name="planner_map_build")
        self.marker_worker = LatestWorker(self._publish_markers, name="plan_markers")
        # costmap updates wait while a request plans (unless one waits for them)
        self.activity = RequestActivity(on_change=lambda: self.worker.submit(None))
        self.costmap = None
        if self.params.map_source == "costmap":
            self.costmap = CostmapTracker(self.params.max_cells)
            self.rebuilds = FullRebuilds(
                self.params.full_rebuild_updates,
                self.params.full_rebuild_period,
                on_done=lambda: self.worker.submit(None),  # the worker swaps it in
            )
            if self.params.full_rebuild_period > 0:  # a rebuild by time needs no new costmap
                self.rebuild_timer = rospy.Timer(
                    rospy.Duration(min(self.params.full_rebuild_period, 1.0)),
                    lambda _event: self.worker.submit(None),
                )
            topic = self.params.costmap_topic
            self.sub_costmap = rospy.Subscriber(
                topic, numpy_msg(OccupancyGrid), self._on_costmap, queue_size=1
            )
            # every update counts (a dropped window would leave stale cells): no queue bound
            self.sub_costmap_updates = rospy.Subscriber(
                topic + "_updates",
                numpy_msg(OccupancyGridUpdate),
                self._on_costmap_update,
                queue_size=None,
            )
        else:
            self.sub_map = rospy.Subscriber(
                "map", numpy_msg(OccupancyGrid), self._on_map, queue_size=1
            )
        if self.params.use_polytope_map_topic and self.costmap is None:
            self.sub_pmap = rospy.Subscriber(
                self.params.polytope_map_topic,
                conv.PolytopeMapMsg,
                self._on_polytope_map,
                queue_size=1,
            )
        self.sub_goal = None
        if self.params.goal_topic:
            self.sub_goal = rospy.Subscriber(
                self.params.goal_topic, PoseStamped, self._on_goal, queue_size=1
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
                msg,
                self.config.map.unknown_as_obstacle,
                frame_id=self.params.global_frame,
                max_cells=self.params.max_cells,
            )
        except PolytopePlannerError as exc:
            rospy.logerr(
                "%s: ignoring a malformed map (the last good map stays): %s", rospy.get_name(), exc
            )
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
            self._submit_grid(grid, msg.header.stamp)

    def _submit_grid(self, grid, stamp):
        with self._pending_lock:
            self._pending = (grid, stamp)
        self.worker.submit(None)

    def _on_costmap(self, msg):
        info = msg.info
        try:
            xy, yaw = conv.pose_to_xy_yaw(info.origin)
            self.costmap.set_full(
                msg.data,
                info.width,
                info.height,
                info.resolution,
                (float(xy[0]), float(xy[1]), yaw),
                msg.header.frame_id or self.params.global_frame,
                msg.header.stamp,
            )
        except PolytopePlannerError as exc:
            rospy.logerr(
                "%s: ignoring a malformed costmap on %s (the last good map stays): %s",
                rospy.get_name(),
                self.sub_costmap.resolved_name,
                exc,
            )
            return
        self.worker.submit(None)

    def _on_costmap_update(self, msg):
        if not self.costmap.has_grid:
            rospy.logwarn(
                "%s: costmap update before any full grid on %s: ignored",
                rospy.get_name(),
                self.sub_costmap.resolved_name,
            )
            return
        try:
            self.costmap.apply_update(
                msg.x, msg.y, msg.width, msg.height, msg.data, msg.header.stamp
            )
        except InvalidMapError as exc:
            rospy.logerr(
                "%s: ignoring a bad costmap update (the last good map stays): %s",
                rospy.get_name(),
                exc,
            )
            return
        self.worker.submit(None)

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
            self._submit_grid(grid, stamp)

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
            reason = pmap.stats.get("error", "no polytope")
            rospy.logerr("%s: the polytope map is empty (%s)", rospy.get_name(), reason)
            error = "poly_map_construct's polytope map is empty (%s)" % reason
            self._set_state(MapState(None, msg.header.stamp, grid, pmap.safety_offset, error))
            return
        planner = PolytopePlanner(grid, self.config, pmap=pmap)
        if self._state is None:
            planner.warm_up()  # the first request should not pay for the solver's start-up
        self._set_state(MapState(planner, msg.header.stamp, grid, pmap.safety_offset, None))

    def _refresh(self, _token):
        """Worker: bring the map up to date with everything pending (the latest /map grid, or
        every costmap change since the last build; a request's new safety offset)."""
        state, offset = self._state, self._offset
        if self.costmap is not None:
            if self.activity.defer_updates():
                return  # a request plans: woken again when it is done or one waits
            state = self._swap_rebuilt(state)
            snap = self.costmap.take()
            if snap is not None:
                same = state is not None and state.planner is not None and state.offset == offset
                if not snap.full and snap.window is None and same:  # only the stamp moved on
                    self._set_state(state._replace(stamp=snap.stamp))
                    return
                grid = snap.to_gridmap(
                    self.params.obstacle_cost, self.config.map.unknown_as_obstacle
                )
                window = None if snap.full or not same else snap.window
                windows = () if window is None else snap.windows
                self._build(
                    grid, snap.stamp, offset, state.planner if same else None, window, windows
                )
                # counts the new version (its windows: a rebuild under way catches up with
                # them), may start a rebuild
                self._swap_rebuilt(self._state, None if window is None else windows or (window,))
                return
        else:
            with self._pending_lock:
                pending, self._pending = self._pending, None
            if pending is not None:
                self._build(pending[0], pending[1], offset)
                return
        if state is not None and state.grid is not None and state.offset != offset:
            self._build(state.grid, state.stamp, offset)

    def _swap_rebuilt(self, state, windows=None):
        """Worker: the state with the background full build of its grid when one is ready
        (made current), else ``state``; starts a rebuild when one is due and no request is in
        flight. ``windows``: the changed cells of a new version (None: unknown)."""
        if state is None or state.planner is None:
            return state
        rebuilt = self.rebuilds.step(state.planner, windows, may_start=self.activity.idle())
        if self.rebuilds.last_error is not None:
            rospy.logwarn(
                "%s: background full rebuild failed (the updated map stays): %s",
                rospy.get_name(),
                self.rebuilds.last_error,
            )
            self.rebuilds.last_error = None
        if rebuilt is None:
            return state
        rospy.loginfo(
            "%s: full rebuild swapped in for the map of %s (%d polytopes, after %d incremental "
            "versions; rebuilds started %d, caught up %d, swapped %d, dropped %d)",
            rospy.get_name(),
            state.stamp,
            len(rebuilt.pmap),
            self.rebuilds.versions_since_full,
            self.rebuilds.started,
            self.rebuilds.caught_up,
            self.rebuilds.swapped,
            self.rebuilds.dropped,
        )
        state = state._replace(planner=rebuilt)
        self._set_state(state)
        self.rebuilds.step(rebuilt)  # a full build: the schedule starts over
        return state

    def _build(self, grid, stamp, offset, previous=None, window=None, windows=()):
        config = self.config
        if offset != config.map.safety_offset:
            config = dataclasses.replace(
                config, map=dataclasses.replace(config.map, safety_offset=offset)
            )
        try:
            planner = updated_planner(previous, grid, config, window, windows)
        except PolytopePlannerError as exc:
            rospy.logerr("%s: cannot build the polytope map: %s", rospy.get_name(), exc)
            self._set_state(MapState(None, stamp, grid, offset, str(exc)))
            return
        first = self._state is None or self._state.planner is None
        warm_ms = planner.warm_up() if first else 0.0
        update = planner.update
        rospy.loginfo(
            "%s: %d polytopes%s in %.1f ms (map of %s, %s, safety offset %.3f m; solver "
            "warm-up %.1f ms)",
            rospy.get_name(),
            len(planner.pmap),
            ""
            if update is None
            else " (full rebuild: %s)" % update.reason
            if update.full_rebuild
            else " (%d rebuilt, index %.1f ms)" % (update.n_rebuilt, planner.index_ms),
            planner.map_ms,
            stamp,
            "whole grid"
            if window is None
            else "cells x %d..%d, y %d..%d changed%s"
            % (
                window[0],
                window[2],
                window[1],
                window[3],
                " in %d windows" % len(windows) if len(windows) > 1 else "",
            ),
            offset,
            warm_ms,
        )
        self._set_state(MapState(planner, stamp, grid, offset, None))

    def _set_state(self, state):
        with self._state_cv:
            self._state = state
            self._state_cv.notify_all()
        if self.params.replan_on_map_change and self._current_goal is not None:
            self._on_goal(self._current_goal)

    def _wait_state(self, costmap_stamp=None, offset=None):
        """The map state to plan on: the current one, or the first of stamp >= ``costmap_stamp``
        built with ``offset`` (None: any), waiting up to ``~costmap_timeout``."""
        stamp = None if costmap_stamp is None or costmap_stamp.is_zero() else costmap_stamp
        if offset is not None and offset != self._offset:
            if self.params.use_polytope_map_topic and self.costmap is None:
                raise InvalidParameterError(
                    "safety_offset %.3f m requested, but the polytope map comes from "
                    "poly_map_construct (safety offset %.3f m): send 0" % (offset, self._offset)
                )
            self._offset = offset
            self.worker.submit(None)

        if stamp is None and offset is None:
            return self._state

        def ready(st):
            return (
                st is not None
                and (stamp is None or st.stamp >= stamp)
                and (offset is None or st.offset == offset)
            )

        timeout = self.params.costmap_timeout
        deadline = time.monotonic() + timeout
        state = self._state
        if not ready(state):
            with self.activity.waiting():  # the worker applies the updates it waits for
                with self._state_cv:
                    while not ready(self._state):
                        remaining = deadline - time.monotonic()
                        if remaining <= 0.0 or rospy.is_shutdown():
                            break
                        self._state_cv.wait(min(remaining, 0.1))
                    state = self._state
        if ready(state):
            return state
        if state is None:
            raise NodeError("no map yet (waited %.1f s)" % timeout, STATUS_NO_MAP)
        raise NodeError(
            "no map version %s%swithin %.1f s (latest: %s)"
            % (
                "" if stamp is None else "stamped >= %s " % stamp,
                "" if offset is None else "with safety offset %.3f m " % offset,
                timeout,
                "none"
                if state is None
                else "stamp %s, offset %.3f m" % (state.stamp, state.offset),
            ),
            STATUS_MAP_TIMEOUT,
        )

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
        max_move=0.0,
        use_start_heading=None,
        use_goal_heading=None,
        state=None,
    ):
        """Plan from ``start_ps`` to ``goal_ps`` (PoseStamped) on ``state`` (a
        :data:`MapState`; None: the current map).

        ``start_ps`` None or with an empty frame: the robot's pose. ``options``: PathOptions
        overrides (``{name: value}``); ``max_move`` > 0 replaces ``~max_move``; the heading
        flags default to the parameters and take the start's / goal's yaw. Returns a
        :data:`Planned`; raises a PolytopePlannerError (:class:`NodeError` for the node's own
        failures).
        """
        state = self._state if state is None else state
        if state is None:
            raise NodeError("no map yet (or no valid one)", STATUS_NO_MAP)
        if state.planner is None:
            raise NodeError(
                "no map to plan on: the map of %s could not be built: %s"
                % (state.stamp, state.error),
                STATUS_NO_MAP,
            )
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
        if max_move > 0:
            seq_options = dataclasses.replace(planner.config.sequence, max_move=float(max_move))
        t_lock = time.perf_counter()
        with self._plan_lock:
            lock_ms = (time.perf_counter() - t_lock) * 1e3
            result = planner.plan(start, goal, sequence_options=seq_options, **overrides)
        header = Header(stamp=rospy.Time.now(), frame_id=frame)
        poses = np.column_stack([result.path.points, result.path.headings])
        poses[-1, 2] = goal_yaw  # the tangent along the path, the goal's orientation at its end
        path_msg = conv.poses_to_path_msg(poses, header)
        return Planned(header, result, planner, state.stamp, path_msg, lock_ms)

    def publish(self, planned):
        """Publish a plan on ``~plan`` now, and its control points and sequence for rviz from
        a background thread (off the request's time; the newest plan's when they come faster
        than they are published)."""
        self.pub_plan.publish(planned.path_msg)
        self.marker_worker.submit(planned)

    def _publish_markers(self, planned):
        """Marker worker: the control points and the polytope sequence of ``planned``."""
        header, result = planned.header, planned.result
        self.pub_cp.publish(conv.points_to_marker(result.path.control_points, header))
        pmap, indices = planned.planner.pmap, result.sequence.indices
        self.pub_seq.publish(conv.polytope_map_to_polygon_array(pmap, header, indices))
        self.pub_seq_markers.publish(
            conv.polytope_map_to_markers(
                pmap, header, ns="sequence", indices=indices, color=(1.0, 0.85, 0.1), alpha=0.5
            )
        )

    def _empty_path(self):
        state = self._state
        frame = self.params.global_frame
        if state is not None and state.grid is not None:
            frame = state.grid.frame_id
        return Path(header=Header(stamp=rospy.Time.now(), frame_id=frame))

    def _on_goal(self, msg):
        watch = Stopwatch()
        self._current_goal = msg
        try:
            with self.activity.planning():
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
        # GetPlan's contract: tolerance is how far the goal may move (0: not at all); the
        # start may move up to ~max_move (the robot often stands in the safety margin)
        tolerance = max(float(req.tolerance), 0.0)
        try:
            max_move = max(self.config.sequence.max_move, tolerance)
            with self.activity.planning():
                planned = self.plan(req.start, req.goal, max_move=max_move)
            goal_move = planned.result.sequence.goal_move
            if goal_move is not None and goal_move.distance > tolerance:
                raise PointTooFarError(
                    "the goal would move %.3f m onto the polytope map (%s), more than the "
                    "tolerance %.3f m" % (goal_move.distance, goal_move.reason, tolerance)
                )
        except PolytopePlannerError as exc:
            rospy.logerr("%s: make_plan failed: %s", rospy.get_name(), exc)
            return GetPlanResponse(plan=self._empty_path())
        except Exception:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in make_plan", rospy.get_name(), exc_info=True)
            return GetPlanResponse(plan=Path())
        self.pub_plan.publish(planned.path_msg)
        return GetPlanResponse(plan=planned.path_msg)

    def _on_plan_path(self, req):
        watch, cpu = Stopwatch(), time.thread_time()
        with self.activity.planning():
            response, planned = self._plan_path(req, watch)
        # where the request's time went (bench_costmap_load.py collects these lines); cpu:
        # this thread's CPU time (the rest of total: waiting, for the map, the CPU, the GIL)
        times = watch.timings()
        times["cpu"] = (time.thread_time() - cpu) * 1e3
        if planned is not None:
            times["lock"] = planned.lock_ms
            times["plan"] -= planned.lock_ms
        rospy.logdebug(
            "%s: plan_path timing: %s",
            rospy.get_name(),
            "; ".join("%s=%.1f" % kv for kv in sorted(times.items())),
        )
        return response

    def _plan_path(self, req, watch):
        """plan_path's response and Planned (None on failure); laps ``wait`` (for the map
        version), ``plan`` (from the poses to the path, the lock included), ``publish`` and
        ``response`` on ``watch``."""
        try:
            state = self._wait_state(
                req.costmap_stamp, req.safety_offset if req.safety_offset > 0 else None
            )
            watch.lap("wait")
            planned = self.plan(
                req.start,
                req.goal,
                conv.plan_path_request_to_options(req),
                max_move=req.max_move,
                use_start_heading=req.use_start_heading,
                use_goal_heading=req.use_goal_heading,
                state=state,
            )
            watch.lap("plan")
        except PolytopePlannerError as exc:
            message = "%s: %s" % (type(exc).__name__, exc)
            rospy.logerr("%s: plan_path failed: %s", rospy.get_name(), message)
            empty = self._empty_path()
            fields = query_to_dict(status=int(exc.code) or 1, message=message)
            return conv.dict_to_plan_path_response(fields, empty), None
        except Exception as exc:  # noqa: BLE001
            rospy.logerr("%s: unexpected error in plan_path", rospy.get_name(), exc_info=True)
            fields = query_to_dict(status=STATUS_INTERNAL, message="internal error: %r" % (exc,))
            return conv.dict_to_plan_path_response(fields), None
        result = planned.result
        notes = [result.path.fallback_reason, result.path.curvature_reason]
        fields = query_to_dict(
            result, planned.planner.map_ms, message="; ".join(n for n in notes if n) or "ok"
        )
        self.publish(planned)
        watch.lap("publish")
        response = conv.dict_to_plan_path_response(fields, planned.path_msg, planned.map_stamp)
        watch.lap("response")
        return response, planned


def main(argv=None):
    return run_node("bspline_path_planner_node", BSplinePathPlannerNode, argv)
