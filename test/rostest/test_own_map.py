#!/usr/bin/env python3
"""rostest: use_polytope_map_topic without poly_map_construct -> the node builds its own map."""

import sys
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from node_python import assert_node_python

from polytope_planner.srv import PlanPath, PlanPathRequest

NODE = "/bspline_path_planner_node"


def pose(x, y):
    ps = PoseStamped()
    ps.header.frame_id = "map"
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation.w = 1.0
    return ps


class TestOwnMap(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_own_map")
        rospy.wait_for_service(NODE + "/plan_path", 60)

    def test_nodes_run_under_the_intended_python(self):
        assert_node_python(self, ["/map_server", NODE])

    def test_plans_without_poly_map_construct(self):
        plan_path = rospy.ServiceProxy(NODE + "/plan_path", PlanPath)
        req = PlanPathRequest(start=pose(0.6, 3.6), goal=pose(9.3, 6.8))
        t0 = time.time()
        resp = plan_path(req)
        while resp.status != 0 and time.time() - t0 < 30:
            time.sleep(0.2)
            resp = plan_path(req)
        self.assertEqual(resp.status, 0, resp.message)
        self.assertGreater(len(resp.path.poses), 1)


if __name__ == "__main__":
    rostest.rosrun("polytope_planner", "own_map", TestOwnMap, sys.argv)
