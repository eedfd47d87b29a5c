#!/usr/bin/env python3
"""rostest with the real move_base: the global plan follows the live costmap.

The fake robot's simulated lidar (scripts/fake_laser_scan) sees a panel placed on
/fake_obstacles across the straight route. move_base's ``make_plan`` (our plugin on the global
costmap) must then go around it, clear of the costmap's lethal cells by the safety offset;
the robot drives to the goal through the move_base action; when the panel is removed and the
lidar has cleared its cells, the plan back is straight again.
"""

import math
import sys
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import Point32, PolygonStamped, PoseStamped
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan

from polytope_planner.ros.conversions import PolygonArray

OFFSET = 0.2  # robot_radius in config/move_base/costmap_common.yaml
COSTMAP = "/move_base/global_costmap/costmap"


def pose(x, y, yaw=0.0):
    ps = PoseStamped()
    ps.header.frame_id = "map"
    ps.header.stamp = rospy.Time.now()
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation.z, ps.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return ps


def path_xy(path):
    return np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses]).reshape(-1, 2)


def dist_to_rect(pts, lo, hi):
    """Exact distance of points to an axis-aligned rectangle (0 inside)."""
    d = np.maximum(np.maximum(lo - pts, pts - hi), 0.0)
    return np.hypot(d[:, 0], d[:, 1])


def lethal_clearance(pts, grid):
    """Smallest exact distance of the points to the cell squares at lethal cost (100)."""
    info = grid.info
    data = np.asarray(grid.data, dtype=np.int16).reshape(info.height, info.width)
    rows, cols = np.nonzero(data == 100)
    if not len(rows):
        return np.inf
    res = info.resolution
    lo = np.column_stack([cols, rows]) * res + (info.origin.position.x, info.origin.position.y)
    best = np.inf
    for p in pts:
        best = min(best, float(dist_to_rect(p[None], lo, lo + res).min()))
    return best


class TestMoveBaseBox(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_move_base_box")
        cls.start = (rospy.get_param("~start_x"), rospy.get_param("~start_y"))
        cls.goal = (rospy.get_param("~goal_x"), rospy.get_param("~goal_y"))
        cls.box = np.array(rospy.get_param("~box"), dtype=float)
        cls.box_lo, cls.box_hi = cls.box.min(axis=0), cls.box.max(axis=0)
        cls.pub_box = rospy.Publisher("/fake_obstacles", PolygonArray, queue_size=1, latch=True)
        rospy.wait_for_service("/move_base/make_plan", 120)
        cls.make_plan = rospy.ServiceProxy("/move_base/make_plan", GetPlan)
        cls.client = actionlib.SimpleActionClient("move_base", MoveBaseAction)
        assert cls.client.wait_for_server(rospy.Duration(120))

    def set_box(self, present):
        msg = PolygonArray()
        msg.header.frame_id = "map"
        msg.header.stamp = rospy.Time.now()
        if present:
            ps = PolygonStamped(header=msg.header)
            ps.polygon.points = [Point32(x=x, y=y) for x, y in self.box]
            msg.polygons.append(ps)
        self.pub_box.publish(msg)

    def plan_until(self, start, goal, ok, timeout):
        """make_plan until ``ok(points)`` holds; returns the last points."""
        t_end = time.time() + timeout
        pts = np.zeros((0, 2))
        while time.time() < t_end:
            try:
                resp = self.make_plan(start=pose(*start), goal=pose(*goal), tolerance=0.0)
                pts = path_xy(resp.plan)
            except rospy.ServiceException:
                pts = np.zeros((0, 2))
            if len(pts) > 1 and ok(pts):
                return pts
            time.sleep(0.5)
        return pts

    def test_box_on_the_route(self):
        start = self.start
        straight = math.hypot(self.goal[0] - start[0], self.goal[1] - start[1])

        def crosses_box(pts):
            return dist_to_rect(pts, self.box_lo, self.box_hi).min() < 1e-9

        def length(pts):
            return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))

        # 1. no box: straight, through where the box will be
        self.set_box(False)
        pts = self.plan_until(start, self.goal, lambda p: length(p) < straight * 1.01, 30)
        self.assertGreater(len(pts), 1, "no plan without the box")
        self.assertLess(length(pts), straight * 1.01)
        self.assertTrue(crosses_box(pts), "the box must be on the straight route")
        rospy.loginfo("before: straight plan, %.2f m", length(pts))

        # 2. box seen by the lidar: the plan goes around it, clear of the costmap's obstacles
        self.set_box(True)
        pts = self.plan_until(
            start, self.goal, lambda p: dist_to_rect(p, self.box_lo, self.box_hi).min() > 0.1, 30
        )
        self.assertGreater(len(pts), 1, "no plan with the box")
        self.assertGreater(
            dist_to_rect(pts, self.box_lo, self.box_hi).min(),
            OFFSET - 0.06,
            "the plan must go around the box",
        )
        grid = rospy.wait_for_message(COSTMAP, OccupancyGrid, timeout=10)
        self.assertGreater(lethal_clearance(pts, grid), OFFSET - 0.06)
        rospy.loginfo("during: around the box, %.2f m", length(pts))

        # 3. the robot drives there
        goal = MoveBaseGoal(target_pose=pose(*self.goal))
        self.client.send_goal(goal)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(150)), "goal timed out")
        self.assertEqual(self.client.get_state(), GoalStatus.SUCCEEDED)

        # 4. box removed: the lidar clears its cells, the plan back is straight again
        self.set_box(False)
        pts = self.plan_until(
            self.goal, start, lambda p: crosses_box(p) and length(p) < straight * 1.02, 40
        )
        self.assertGreater(len(pts), 1)
        self.assertLess(length(pts), straight * 1.05, "the plan must go straight again")
        self.assertTrue(crosses_box(pts), "the plan must go through where the box was")
        rospy.loginfo("after: straight again, %.2f m (straight line %.2f m)", length(pts), straight)


if __name__ == "__main__":
    rostest.rosrun("polytope_planner", "move_base_box", TestMoveBaseBox, sys.argv)
