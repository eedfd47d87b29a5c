#!/usr/bin/env python3
"""rostest: bspline_path_planner_node following a costmap (map_source costmap).

The test is move_base's global costmap: it publishes the demo map as costmap_2d's publisher
would (costmap_stand_in.py: the full grid, then window updates, costmap_2d's values), adds a
box on the route, removes it, and after each version calls plan_path with that version's
stamp as ``costmap_stamp``. Each answer must be planned on that version (``map_stamp``) and
keep the requested safety offset from that version's lethal cells, measured here on the
cells themselves. Bad updates and a bad full grid must be logged and change nothing.
"""

import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from costmap_stand_in import LETHAL, CostmapStandIn, costs_of_grid
from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan, GetPlanRequest
from node_python import assert_node_python
from rosgraph_msgs.msg import Log

from polytope_planner.maps.mapgen import demo_map
from polytope_planner.srv import PlanPath, PlanPathRequest

PKG = "polytope_planner"
NODE = "/bspline_path_planner_node"
TOPIC = "/costmap_stand_in/costmap"
START, GOAL = (6.0, 3.6), (9.5, 3.6)
OFFSET = 0.25  # as the plugin sends the costmap's inscribed radius
BOX = 0.6  # m, side of the box put on the route


def pose(x, y, frame="map"):
    ps = PoseStamped()
    ps.header.frame_id = frame
    ps.pose.position.x, ps.pose.position.y = x, y
    ps.pose.orientation.w = 1.0
    return ps


def path_points(resp):
    return np.array([[p.pose.position.x, p.pose.position.y] for p in resp.path.poses])


def clearance(points, costs, resolution, origin=(0.0, 0.0)):
    """Smallest distance from the polyline ``points`` (densified) to a lethal cell's square."""
    fine = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        t = np.linspace(0.0, 1.0, 6)[1:, None]
        fine.append(a + t * (b - a))
    pts = np.concatenate(fine)
    rows, cols = np.nonzero(costs == LETHAL)
    cx = origin[0] + (cols + 0.5) * resolution
    cy = origin[1] + (rows + 0.5) * resolution
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    near = (cx > lo[0]) & (cx < hi[0]) & (cy > lo[1]) & (cy < hi[1])
    cx, cy = cx[near], cy[near]
    if not len(cx):
        return np.inf
    dx = np.maximum(np.abs(pts[:, None, 0] - cx[None, :]) - resolution / 2, 0.0)
    dy = np.maximum(np.abs(pts[:, None, 1] - cy[None, :]) - resolution / 2, 0.0)
    return float(np.sqrt(dx * dx + dy * dy).min())


def length(points):
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


class TestPlannerCostmap(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("costmap_stand_in")
        cls.errors = []
        cls.errors_cv = threading.Condition()
        rospy.Subscriber("/rosout", Log, cls._on_log, queue_size=100)
        grid = demo_map()
        cls.resolution = grid.resolution
        cls.stand_in = CostmapStandIn(
            TOPIC, costs_of_grid(grid.occupied, grid.resolution), grid.resolution
        )
        rospy.wait_for_service(NODE + "/plan_path", 60)
        cls.plan_path = rospy.ServiceProxy(NODE + "/plan_path", PlanPath)
        cls.make_plan = rospy.ServiceProxy(NODE + "/make_plan", GetPlan)
        cls.versions = {}

    @classmethod
    def _on_log(cls, msg):
        if msg.name == NODE and msg.level >= Log.ERROR:
            with cls.errors_cv:
                cls.errors.append(msg.msg)
                cls.errors_cv.notify_all()

    def wait_error(self, n, words, timeout=10.0):
        """The node's next error log after the first ``n``; it must contain ``words``."""
        end = time.time() + timeout
        with self.errors_cv:
            while len(self.errors) <= n and time.time() < end:
                self.errors_cv.wait(0.1)
            self.assertGreater(len(self.errors), n, "no error logged (expected %r)" % words)
            text = self.errors[n]
        self.assertIn(words, text)
        return text

    def request(self, stamp, start=START, goal=GOAL, offset=OFFSET):
        return self.plan_path(
            PlanPathRequest(
                start=pose(*start), goal=pose(*goal), costmap_stamp=stamp, safety_offset=offset
            )
        )

    def assert_planned_on(self, resp, stamp, costs):
        """A plan of this version: its stamp, and the safety offset kept from its lethal cells."""
        self.assertEqual(resp.status, 0, resp.message)
        self.assertEqual(resp.map_stamp, stamp)
        pts = path_points(resp)
        self.assertGreater(len(pts), 1)
        np.testing.assert_allclose(pts[0], START, atol=1e-6)
        np.testing.assert_allclose(pts[-1], GOAL, atol=1e-6)
        self.assertEqual((resp.start_moved, resp.goal_moved), (0.0, 0.0))
        self.assertFalse(resp.goal_other_region)
        self.assertGreaterEqual(clearance(pts, costs, self.resolution), OFFSET - 2e-3)
        self.assertEqual(resp.path.header.frame_id, "map")
        return pts

    def box(self, centre):
        r = self.resolution
        cols = slice(int((centre[0] - BOX / 2) / r), int((centre[0] + BOX / 2) / r))
        rows = slice(int((centre[1] - BOX / 2) / r), int((centre[1] + BOX / 2) / r))
        return rows, cols

    # ------------------------------------------------------------------ tests
    def test_0_nodes_run_under_the_intended_python(self):
        assert_node_python(self, [NODE])

    def test_1_versions_box_added_then_removed(self):
        si = self.stand_in
        # before any costmap: a bounded wait, then a clear "no map"
        resp = self.request(rospy.Time.now())
        self.assertEqual(resp.status, 40, resp.message)
        s0 = si.publish_full()
        costs0 = si.costs.copy()
        resp = self.request(s0)
        p0 = self.assert_planned_on(resp, s0, costs0)
        l0 = length(p0)

        # a box (lethal) around the middle of the plan, sent as one update window
        centre = p0[len(p0) // 2]
        rows, cols = self.box(centre)
        before = si.costs[rows, cols].copy()
        si.set_costs(rows, cols, LETHAL)
        s1 = si.publish_update()
        costs1 = si.costs.copy()
        self.assertEqual(clearance(p0, costs1, self.resolution), 0.0, "the box is on the route")
        resp = self.request(s1)
        p1 = self.assert_planned_on(resp, s1, costs1)
        self.assertGreater(length(p1), l0 + 0.05, "goes around the box")

        # the box removed again: the same route as before (the polytopes around the box, made
        # by the incremental update, differ from the first full build's, and with them the
        # B-spline: its length within 3 %)
        si.set_costs(rows, cols, before)
        s2 = si.publish_update()
        resp = self.request(s2)
        p2 = self.assert_planned_on(resp, s2, si.costs.copy())
        self.assertAlmostEqual(length(p2), l0, delta=0.03 * l0)
        # no change: no update; the same stamp plans on the same version at once
        self.assertIsNone(si.publish_update())
        t0 = time.time()
        self.assert_planned_on(self.request(s2), s2, si.costs.copy())
        self.assertLess(time.time() - t0, 1.0)
        type(self).versions.update(last=s2, centre=centre, box=(rows, cols), l0=l0)

    def test_2_updates_coalesce(self):
        """Several updates in a row (the box in four strips): the version of the last stamp
        holds all of them."""
        si = self.stand_in
        rows, cols = self.versions["box"]
        stamps = []
        for k in range(4):
            strip = slice(
                rows.start + k * (rows.stop - rows.start) // 4,
                rows.start + (k + 1) * (rows.stop - rows.start) // 4,
            )
            si.set_costs(strip, cols, LETHAL)
            stamps.append(si.publish_update())
            time.sleep(0.01)
        resp = self.request(stamps[-1])
        p = self.assert_planned_on(resp, stamps[-1], si.costs.copy())
        self.assertGreater(length(p), self.versions["l0"] + 0.05)
        type(self).versions["last"] = stamps[-1]

    def test_3_bad_input_is_logged_and_ignored(self):
        si = self.stand_in
        last = self.versions["last"]
        good = si.costs.copy()
        h, w = si.costs.shape
        bad = []
        msg = si.update_message(window=(w - 5, 0, w + 5, 10))  # beyond the grid's columns
        bad.append((msg, "outside"))
        msg = si.update_message(window=(0, 0, 10, 10))
        msg.data = msg.data[:-1]  # one value short
        bad.append((msg, "values"))
        for msg, words in bad:
            n = len(self.errors)
            si.pub_update.publish(msg)
            self.wait_error(n, words)
            # that version never comes: a bounded wait and a clear status
            resp = self.request(msg.header.stamp)
            self.assertEqual(resp.status, 42, resp.message)
            self.assertIn("within", resp.message)
            # the last good version still plans
            self.assert_planned_on(self.request(last), last, good)
        n = len(self.errors)
        msg = si.full_message(resolution=float("nan"))
        si.pub_full.publish(msg)
        self.wait_error(n, "resolution")
        self.assertEqual(self.request(msg.header.stamp).status, 42)
        self.assert_planned_on(self.request(last), last, good)
        # a good update after all that applies
        rows, cols = self.versions["box"]
        si.set_costs(rows, cols, 0)
        s = si.publish_update()
        p = self.assert_planned_on(self.request(s), s, si.costs.copy())
        self.assertAlmostEqual(length(p), self.versions["l0"], delta=0.02 * self.versions["l0"])
        type(self).versions["last"] = s

    def test_4_moved_goal_is_reported_and_make_plan_keeps_its_tolerance(self):
        si = self.stand_in
        rows, cols = self.versions["box"]
        si.set_costs(rows, cols, LETHAL)
        s = si.publish_update()
        centre = tuple(self.versions["centre"])
        resp = self.request(s, goal=centre)  # the goal inside the box
        self.assertEqual(resp.status, 0, resp.message)
        self.assertEqual(resp.map_stamp, s)
        self.assertEqual(resp.start_moved, 0.0)
        # out of the box and its safety margin: at least the margin, at most max_move
        self.assertGreater(resp.goal_moved, OFFSET)
        self.assertLessEqual(resp.goal_moved, 1.0)
        self.assertFalse(resp.goal_other_region)
        end = path_points(resp)[-1]
        self.assertAlmostEqual(float(np.linalg.norm(end - centre)), resp.goal_moved, places=4)
        # make_plan: tolerance 0 -> an empty plan; 1 m -> a plan (the map has the node's
        # own offset now, the last request's)
        req = GetPlanRequest(start=pose(*START), goal=pose(*centre), tolerance=0.0)
        self.assertEqual(len(self.make_plan(req).plan.poses), 0)
        req.tolerance = 1.0
        self.assertGreater(len(self.make_plan(req).plan.poses), 1)


if __name__ == "__main__":
    rostest.rosrun(PKG, "planner_costmap", TestPlannerCostmap, sys.argv)
