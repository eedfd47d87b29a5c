#!/usr/bin/env python3
"""rostest: map in -> polytopes out; goals, make_plan and plan_path; bad requests.

Runs against real nodes (map_yaml_publisher with the package's demo map, poly_map_construct,
bspline_path_planner_node). The test publishes the robot's tf itself, at a free point it picks
from the core's own polytope map of the same grid.
"""

import dataclasses
import io
import math
import os
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import PoseStamped, TransformStamped
from jsk_recognition_msgs.msg import PolygonArray
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan, GetPlanRequest
from node_python import NODE_PYTHON_ENV, assert_node_python
from visualization_msgs.msg import MarkerArray

from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.msg import PolytopeMap as PolytopeMapMsg
from polytope_planner.planner import PlannerConfig
from polytope_planner.ros import conversions as conv
from polytope_planner.srv import PlanPath, PlanPathRequest

PKG = "polytope_planner"
NODE = "/bspline_path_planner_node"


def pose(x, y, yaw=0.0, frame="map"):
    ps = PoseStamped()
    ps.header.frame_id = frame
    ps.header.stamp = rospy.Time.now()
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation = conv.yaw_to_quaternion(yaw)
    return ps


class Latest:
    """Keeps the last message of a topic; wait() blocks until a message newer than a mark."""

    def __init__(self, topic, klass):
        self.msg, self.count = None, 0
        self.cv = threading.Condition()
        self.sub = rospy.Subscriber(topic, klass, self._cb)

    def _cb(self, msg):
        with self.cv:
            self.msg, self.count = msg, self.count + 1
            self.cv.notify_all()

    def wait_for(self, predicate, timeout=30.0):
        """The first message (the last one, or one yet to come) for which predicate holds."""
        end = time.time() + timeout
        with self.cv:
            while time.time() < end:
                if self.msg is not None and predicate(self.msg):
                    return self.msg
                self.cv.wait(0.1)
        return None

    def wait(self, after=0, timeout=30.0):
        end = time.time() + timeout
        with self.cv:
            while self.count <= after and time.time() < end:
                self.cv.wait(0.1)
            return self.msg if self.count > after else None


class TestPlannerNodes(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_planner_nodes")
        # the grid as the nodes see it: through an OccupancyGrid (float32 resolution/origin)
        buf = io.BytesIO()
        conv.gridmap_to_occupancy_grid(demo_map()).serialize(buf)
        msg = OccupancyGrid()
        msg.deserialize(buf.getvalue())
        msg.data = np.array(msg.data, dtype=np.int8)
        cls.grid = conv.occupancy_grid_to_gridmap(msg)
        cls.config = PlannerConfig()
        cls.pmap = build_polytope_map(cls.grid, cls.config.map)
        big = sorted(range(len(cls.pmap)), key=lambda k: -cls.pmap.polytopes[k].area)
        prim = [k for k in big if cls.pmap.polytopes[k].region == cls.pmap.primary_region]
        cls.start = cls.pmap.polytopes[prim[0]].centroid
        # the goal: the primary-region centroid farthest from the start
        cents = [cls.pmap.polytopes[k].centroid for k in prim]
        cls.goal = max(cents, key=lambda c: np.linalg.norm(c - cls.start))
        t = TransformStamped()
        t.header.stamp = rospy.Time.now()
        t.header.frame_id, t.child_frame_id = "map", "base_link"
        t.transform.translation.x, t.transform.translation.y = cls.start
        t.transform.rotation.w = 1.0
        cls.tf = tf2_ros.StaticTransformBroadcaster()
        cls.tf.sendTransform(t)
        cls.plan_topic = Latest(NODE + "/plan", Path)
        cls.polygons = Latest("/poly_map_construct/polytopes", PolygonArray)
        cls.pmap_topic = Latest("/poly_map_construct/polytope_map", PolytopeMapMsg)
        cls.markers = Latest("/poly_map_construct/markers", MarkerArray)
        rospy.wait_for_service(NODE + "/make_plan", 60)
        rospy.wait_for_service(NODE + "/plan_path", 60)
        cls.make_plan = rospy.ServiceProxy(NODE + "/make_plan", GetPlan)
        cls.plan_path = rospy.ServiceProxy(NODE + "/plan_path", PlanPath)
        cls.goal_pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1)
        # the planner node has a map once plan_path stops answering "no map yet"
        end = time.time() + 60
        while time.time() < end:
            if cls.plan_path(PlanPathRequest(goal=pose(*cls.goal))).status == 0:
                break
            time.sleep(0.2)

    # ---------------------------------------------------------------- helpers
    def assert_clear_path(self, path_msg, start=None, goal=None):
        self.assertGreater(len(path_msg.poses), 1)
        self.assertEqual(path_msg.header.frame_id, "map")
        xy = np.array([[p.pose.position.x, p.pose.position.y] for p in path_msg.poses])
        # clearance against the grid, checked here and independently of the planner
        o_p = self.pmap.safety_offset
        clearance = self.grid.clearance(xy)
        self.assertGreaterEqual(float(clearance.min()), o_p - self.grid.resolution)
        if start is not None:
            np.testing.assert_allclose(xy[0], start, atol=1e-6)
        if goal is not None:
            np.testing.assert_allclose(xy[-1], goal, atol=1e-6)
        return xy

    # ---------------------------------------------------------------- tests
    def test_nodes_run_under_the_intended_python(self):
        assert_node_python(self, ["/map_server", "/poly_map_construct", NODE])

    def test_polytopes_match_core(self):
        msg = self.pmap_topic.wait()
        self.assertIsNotNone(msg, "no PolytopeMap on ~polytope_map")
        got = conv.msg_to_polytope_map(msg)
        # poly_map_construct picks the primary region from the robot's tf when it has one at
        # build time: the reference is the core's map with or without that robot position
        robot = None if got.params.get("robot") is None else tuple(got.params["robot"])
        ref = build_polytope_map(self.grid, dataclasses.replace(self.config.map, robot=robot))
        self.assertEqual(got.safety_offset, ref.safety_offset)
        self.assertEqual(got.safety_offset, self.config.map.safety_offset)
        if os.environ.get(NODE_PYTHON_ENV):
            # the node under another Python and GEOS: the exact free space's tangent fans
            # come out of GEOS buffers, whose vertices differ a little between versions (as in
            # test_reference_results.py): the same free space, a few polytopes more or less
            self.assertLessEqual(abs(len(got) - len(ref)), 0.03 * len(ref) + 1)
            area = [sum(p.area for p in m.polytopes) for m in (got, ref)]
            self.assertAlmostEqual(area[0] / area[1], 1.0, delta=1e-3)
            # the same primary region: the same area
            prim = [
                sum(p.area for p in m.polytopes if p.region == m.primary_region) for m in (got, ref)
            ]
            self.assertAlmostEqual(prim[0] / prim[1], 1.0, delta=1e-3)
            return
        self.assertEqual(got.primary_region, ref.primary_region)
        self.assertEqual(len(got), len(ref))
        self.assertEqual(len(got.portals), len(ref.portals))
        for a, b in zip(got.polytopes, ref.polytopes):
            np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-12)
            np.testing.assert_allclose(a.A, b.A, atol=1e-12)
            self.assertEqual(a.region, b.region)
        for a, b in zip(got.portals, ref.portals):
            self.assertEqual((a.i, a.j, a.edge_i, a.edge_j), (b.i, b.j, b.edge_i, b.edge_j))
        arr = self.polygons.wait()
        self.assertIsNotNone(arr, "no PolygonArray on ~polytopes")
        polygons, labels = conv.polygon_array_to_polygons(arr)
        self.assertEqual(len(polygons), len(ref))
        self.assertEqual(labels, [int(p.region) for p in ref.polytopes])
        for xy, p in zip(polygons, ref.polytopes):
            np.testing.assert_allclose(xy, p.vertices, atol=1e-5)  # Point32 is float32
        markers = self.markers.wait()
        self.assertIsNotNone(markers)
        self.assertEqual(len(markers.markers), 2)
        self.assertGreater(len(markers.markers[0].points), 0)

    def test_goal_topic_gives_plan(self):
        yaw = 0.7
        sent = rospy.Time.now()
        msg = None
        for _ in range(30):  # a goal published before the connection is up is lost: repeat
            self.goal_pub.publish(pose(self.goal[0], self.goal[1], yaw))
            # ~plan also carries the service calls' plans: wait for one planned after the goal
            msg = self.plan_topic.wait_for(
                lambda m: m.header.stamp >= sent and len(m.poses) > 1, timeout=1.0
            )
            if msg is not None:
                break
        self.assertIsNotNone(msg, "no ~plan after a goal")
        self.assert_clear_path(msg, start=self.start, goal=self.goal)
        self.assertAlmostEqual(conv.quaternion_to_yaw(msg.poses[-1].pose.orientation), yaw, 6)
        # the orientations follow the tangent of the curve
        p0, p1 = msg.poses[0].pose.position, msg.poses[1].pose.position
        tangent = math.atan2(p1.y - p0.y, p1.x - p0.x)
        yaw0 = conv.quaternion_to_yaw(msg.poses[0].pose.orientation)
        self.assertLess(abs(math.remainder(yaw0 - tangent, 2 * math.pi)), 0.2)

    def test_make_plan(self):
        req = GetPlanRequest(start=pose(*self.start), goal=pose(*self.goal), tolerance=0.0)
        resp = self.make_plan(req)
        self.assert_clear_path(resp.plan, start=self.start, goal=self.goal)

    def test_make_plan_empty_start_uses_tf(self):
        req = GetPlanRequest(goal=pose(*self.goal))
        resp = self.make_plan(req)
        self.assert_clear_path(resp.plan, start=self.start, goal=self.goal)

    def test_plan_path_methods_and_degrees(self):
        for method, degree in (
            ("bezier_guarantee", 3),
            ("bspline_guarantee", 2),
            ("bezier_min", 4),
        ):
            resp = self.plan_path(
                PlanPathRequest(goal=pose(*self.goal), degree=degree, method=method)
            )
            self.assertEqual(resp.status, 0, resp.message)
            self.assert_clear_path(resp.path, start=self.start, goal=self.goal)
            self.assertGreater(len(resp.sequence), 0)
            self.assertGreater(len(resp.control_points), degree)
            self.assertIn(resp.method, ("bezier_min", "bezier_guarantee", "bspline_guarantee"))
            self.assertGreaterEqual(
                resp.min_clearance, self.pmap.safety_offset - self.grid.resolution
            )
            self.assertGreater(resp.total_ms, 0.0)

    def test_headings_from_tf_and_goal(self):
        """Leave along the robot's tf yaw (0 here), arrive along the goal arrow's yaw."""
        goal_yaw = 1.2
        resp = self.plan_path(
            PlanPathRequest(
                goal=pose(self.goal[0], self.goal[1], goal_yaw),
                use_start_heading=True,
                use_goal_heading=True,
            )
        )
        self.assertEqual(resp.status, 0, resp.message)
        self.assertTrue(resp.start_heading_honoured, resp.message)
        self.assertTrue(resp.goal_heading_honoured, resp.message)
        self.assert_clear_path(resp.path, start=self.start, goal=self.goal)
        yaws = [conv.quaternion_to_yaw(p.pose.orientation) for p in resp.path.poses]
        self.assertAlmostEqual(yaws[0], 0.0, 6)  # the curve's tangent at the start
        self.assertAlmostEqual(yaws[-1], goal_yaw, 6)
        # the path really leaves along the heading and arrives along the goal's yaw
        p0, p1 = resp.path.poses[0].pose.position, resp.path.poses[1].pose.position
        self.assertLess(abs(math.atan2(p1.y - p0.y, p1.x - p0.x)), 0.2)
        q0, q1 = resp.path.poses[-2].pose.position, resp.path.poses[-1].pose.position
        arrive = math.atan2(q1.y - q0.y, q1.x - q0.x)
        self.assertLess(abs(math.remainder(arrive - goal_yaw, 2 * math.pi)), 0.2)

    def test_bad_requests_then_still_serving(self):
        h, w = self.grid.occupied.shape
        far_outside = self.grid.cell_to_world(np.array([[h * 10.0, w * 10.0]]))[0]
        bad = {
            "NaN goal": pose(float("nan"), 1.0),
            "outside the map, beyond max_move": pose(*far_outside),
            "unknown frame": pose(self.goal[0], self.goal[1], frame="no_such_frame"),
            "empty frame": pose(self.goal[0], self.goal[1], frame=""),
        }
        zero_q = pose(*self.goal)
        zero_q.pose.orientation.w = 0.0
        bad["zero quaternion"] = zero_q
        for name, goal in bad.items():
            resp = self.plan_path(PlanPathRequest(goal=goal))
            self.assertNotEqual(resp.status, 0, name)
            self.assertTrue(resp.message, name)
            self.assertEqual(len(resp.path.poses), 0, name)
            plan = self.make_plan(GetPlanRequest(start=pose(*self.start), goal=goal))
            self.assertEqual(len(plan.plan.poses), 0, name)
        resp = self.plan_path(PlanPathRequest(goal=pose(*self.goal), method="no_such_method"))
        self.assertNotEqual(resp.status, 0)
        self.assertIn("bezier_guarantee", resp.message)  # the error lists the valid methods
        resp = self.plan_path(PlanPathRequest(goal=pose(*self.goal), degree=9))
        self.assertNotEqual(resp.status, 0)
        # still serving
        resp = self.plan_path(PlanPathRequest(goal=pose(*self.goal)))
        self.assertEqual(resp.status, 0, resp.message)


if __name__ == "__main__":
    rostest.rosrun(PKG, "planner_nodes", TestPlannerNodes, sys.argv)
