#!/usr/bin/env python3
"""rostest: no map yet, malformed maps, /initialpose as the start without tf, NaN poses.

The nodes start with no map and no tf. The test publishes malformed grids first (each must be
refused with an empty polytope map and "no map" answers), then a valid one (the demo map),
and checks that the start comes from /initialpose.
"""

import math
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan, GetPlanRequest
from node_python import assert_node_python

from polytope_planner.maps.mapgen import demo_map
from polytope_planner.msg import PolytopeMap as PolytopeMapMsg
from polytope_planner.ros import conversions as conv
from polytope_planner.ros.bspline_path_planner import STATUS_FRAME, STATUS_NO_MAP
from polytope_planner.srv import PlanPath, PlanPathRequest

PKG = "polytope_planner"
NODE = "/bspline_path_planner_node"


def pose(x, y, yaw=0.0, frame="map"):
    ps = PoseStamped()
    ps.header.frame_id = frame
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation = conv.yaw_to_quaternion(yaw)
    return ps


class TestBadInput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_bad_input")
        cls.map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
        cls.init_pub = rospy.Publisher(
            "/initialpose", PoseWithCovarianceStamped, queue_size=1, latch=True
        )
        cls.pmaps = []
        cls.cv = threading.Condition()
        rospy.Subscriber("/poly_map_construct/polytope_map", PolytopeMapMsg, cls._on_pmap)
        rospy.wait_for_service(NODE + "/plan_path", 60)
        cls.plan_path = rospy.ServiceProxy(NODE + "/plan_path", PlanPath)
        cls.make_plan = rospy.ServiceProxy(NODE + "/make_plan", GetPlan)
        cls.good = conv.gridmap_to_occupancy_grid(demo_map())

    @classmethod
    def _on_pmap(cls, msg):
        with cls.cv:
            cls.pmaps.append(msg)
            cls.cv.notify_all()

    def publish_map(self, msg):
        """Publish a grid; returns the PolytopeMap poly_map_construct answers with."""
        with self.cv:
            n = len(self.pmaps)
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = "map"
        self.map_pub.publish(msg)
        end = time.time() + 30
        with self.cv:
            while len(self.pmaps) <= n and time.time() < end:
                self.cv.wait(0.1)
            self.assertGreater(len(self.pmaps), n, "poly_map_construct did not answer")
            return self.pmaps[-1]

    def assert_no_map(self):
        resp = self.plan_path(PlanPathRequest(start=pose(0.6, 3.6), goal=pose(9.3, 6.8)))
        self.assertEqual(resp.status, STATUS_NO_MAP, resp.message)
        self.assertIn("no map", resp.message)
        plan = self.make_plan(GetPlanRequest(start=pose(0.6, 3.6), goal=pose(9.3, 6.8)))
        self.assertEqual(len(plan.plan.poses), 0)

    def malformed(self, **changes):
        msg = conv.gridmap_to_occupancy_grid(demo_map())
        for key, value in changes.items():
            if key == "data":
                msg.data = value
            elif key == "resolution":
                msg.info.resolution = value
            elif key == "origin_x":
                msg.info.origin.position.x = value
            elif key == "zero_quaternion":
                msg.info.origin.orientation.w = 0.0
            elif key == "width":
                msg.info.width = value
        return msg

    def test_0_nodes_run_under_the_intended_python(self):
        assert_node_python(self, ["/poly_map_construct", NODE])

    def test_1_before_any_map(self):
        self.assert_no_map()

    def test_2_malformed_maps_are_refused(self):
        cases = {
            "data length != width x height": self.malformed(data=[0] * 10),
            "zero resolution": self.malformed(resolution=0.0),
            "NaN origin": self.malformed(origin_x=float("nan")),
            "zero quaternion origin": self.malformed(zero_quaternion=True),
            "zero width": self.malformed(width=0, data=[]),
        }
        for name, msg in cases.items():
            pmap = self.publish_map(msg)
            self.assertEqual(len(pmap.polytopes), 0, name)
            self.assertIn("error", pmap.stats_json, name)
            time.sleep(0.3)  # the planner node handles the same map
            self.assert_no_map()
        all_occupied = self.malformed(data=[100] * (len(self.good.data)))
        pmap = self.publish_map(all_occupied)
        self.assertEqual(len(pmap.polytopes), 0)

    def test_3_valid_map_then_initialpose_start(self):
        pmap = self.publish_map(self.good)
        self.assertGreater(len(pmap.polytopes), 0)
        # no tf in this test: without /initialpose there is no start
        end = time.time() + 30
        while time.time() < end:
            resp = self.plan_path(PlanPathRequest(goal=pose(9.3, 6.8)))
            if resp.status != STATUS_NO_MAP:
                break
            time.sleep(0.2)
        self.assertEqual(resp.status, STATUS_FRAME, resp.message)
        self.assertIn("initialpose", resp.message)
        init = PoseWithCovarianceStamped()
        init.header.frame_id = "map"
        init.header.stamp = rospy.Time.now()
        init.pose.pose.position.x, init.pose.pose.position.y = 0.6, 3.6
        init.pose.pose.orientation.w = 1.0
        self.init_pub.publish(init)
        end = time.time() + 10
        while time.time() < end:
            resp = self.plan_path(PlanPathRequest(goal=pose(9.3, 6.8)))
            if resp.status == 0:
                break
            time.sleep(0.2)
        self.assertEqual(resp.status, 0, resp.message)
        first = resp.path.poses[0].pose.position
        np.testing.assert_allclose([first.x, first.y], [0.6, 3.6], atol=1e-6)
        plan = self.make_plan(GetPlanRequest(goal=pose(9.3, 6.8)))  # empty start: the robot
        self.assertGreater(len(plan.plan.poses), 1)
        # NaN / inf poses and an unknown frame: clear errors, node still serving
        for bad in (
            pose(float("nan"), 1.0),
            pose(1.0, float("inf")),
            pose(9.3, 6.8, frame="elsewhere"),
        ):
            resp = self.plan_path(PlanPathRequest(start=pose(0.6, 3.6), goal=bad))
            self.assertNotEqual(resp.status, 0)
            self.assertTrue(resp.message)
        resp = self.plan_path(PlanPathRequest(start=pose(0.6, math.nan), goal=pose(9.3, 6.8)))
        self.assertNotEqual(resp.status, 0)
        resp = self.plan_path(PlanPathRequest(goal=pose(9.3, 6.8)))
        self.assertEqual(resp.status, 0, resp.message)


if __name__ == "__main__":
    rostest.rosrun(PKG, "bad_input", TestBadInput, sys.argv)
