#!/usr/bin/env python3
"""rostest / stress command: plan requests at a fixed rate while the map keeps changing.

map_yaml_publisher alternates the demo map and a variant with an extra obstacle every
``~map_period`` seconds; this node sends ``~rate`` plan_path requests per second for
``~duration`` seconds from ``~clients`` threads, with random goals (free, in obstacles, outside
the map), and also publishes goals on /move_base_simple/goal. Every answer must be a valid path
for the map it was planned on (checked against that grid, found by the response's map_stamp) or
a clear error; no call may hang. It reports p50/p95/max latency and the planner node's memory
growth (VmRSS), and fails if the growth exceeds ``~max_rss_growth_mb``.

CI runs a short form (planner_stress_short.test); ``tools/dev.sh stress`` the 60 s one.
"""

import json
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
from nav_msgs.msg import OccupancyGrid
from node_python import assert_node_python, node_pid
from rospy.numpy_msg import numpy_msg

from polytope_planner.ros import conversions as conv
from polytope_planner.srv import PlanPath, PlanPathRequest

PKG = "polytope_planner"
NODE = "/bspline_path_planner_node"


def node_rss_mb(name):
    """VmRSS of a ROS node's process, MB."""
    pid = node_pid(name, "/stress")
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS for pid %d" % pid)


class TestStress(unittest.TestCase):
    def test_stress(self):
        rospy.init_node("stress")
        duration = float(rospy.get_param("~duration", 10.0))
        rate = float(rospy.get_param("~rate", 20.0))
        clients = int(rospy.get_param("~clients", 4))
        max_growth = float(rospy.get_param("~max_rss_growth_mb", 60.0))
        report = rospy.get_param("~report", "")
        grids, grids_lock = {}, threading.Lock()

        def on_map(msg):
            grid = conv.occupancy_grid_to_gridmap(msg)
            with grids_lock:
                grids[msg.header.stamp.to_nsec()] = grid

        rospy.Subscriber("/map", numpy_msg(OccupancyGrid), on_map, queue_size=5)
        tf = tf2_ros.StaticTransformBroadcaster()
        t = TransformStamped()
        t.header.stamp = rospy.Time.now()
        t.header.frame_id, t.child_frame_id = "map", "base_link"
        t.transform.translation.x, t.transform.translation.y = 0.6, 3.6
        t.transform.rotation.w = 1.0
        tf.sendTransform(t)
        rospy.wait_for_service(NODE + "/plan_path", 60)
        probe = rospy.ServiceProxy(NODE + "/plan_path", PlanPath)
        end = time.time() + 60
        while time.time() < end and probe(PlanPathRequest(goal=self.pose(9.3, 6.8))).status:
            time.sleep(0.2)
        assert_node_python(self, ["/map_server", NODE])
        rss0 = node_rss_mb(NODE)
        goal_pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1)

        results, lock = [], threading.Lock()
        failures = []
        period = clients / rate
        t_end = time.time() + duration

        def client(seed):
            rng = np.random.default_rng(seed)
            proxy = rospy.ServiceProxy(NODE + "/plan_path", PlanPath, persistent=True)
            next_t = time.time() + rng.uniform(0, period)
            while time.time() < t_end and not rospy.is_shutdown():
                time.sleep(max(0.0, next_t - time.time()))
                next_t += period
                # goals: mostly in the map (free or not), some outside it
                x, y = rng.uniform(-1.0, 11.0), rng.uniform(-1.0, 8.5)
                req = PlanPathRequest(goal=self.pose(x, y))
                t0 = time.time()
                try:
                    resp = proxy(req)
                except Exception as exc:  # noqa: BLE001 - counted as a failure
                    with lock:
                        failures.append("call failed: %r" % (exc,))
                    proxy = rospy.ServiceProxy(NODE + "/plan_path", PlanPath, persistent=True)
                    continue
                latency = time.time() - t0
                with lock:
                    results.append((latency, resp))
                if rng.uniform() < 0.1:
                    goal_pub.publish(self.pose(x, y))

        threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
        for th in threads:
            th.start()
        for th in threads:
            th.join(duration + 60)
            self.assertFalse(th.is_alive(), "a client hung: deadlock?")
        rss1 = node_rss_mb(NODE)

        ok = errors = 0
        o_p = 0.2
        for _latency, resp in results:
            if resp.status == 0:
                ok += 1
                with grids_lock:
                    grid = grids.get(resp.map_stamp.to_nsec())
                if grid is None:
                    failures.append("plan on a map this test never saw: %s" % resp.map_stamp)
                    continue
                xy = np.array([[p.pose.position.x, p.pose.position.y] for p in resp.path.poses])
                clearance = float(grid.clearance(xy).min()) if len(xy) else -1.0
                if clearance < o_p - grid.resolution:
                    failures.append("plan with clearance %.3f m on its map" % clearance)
            else:
                errors += 1
                if not resp.message or resp.path.poses:
                    failures.append("error without a message or with poses: %r" % resp.message)
        lat = np.array([r[0] for r in results]) * 1e3
        summary = {
            "duration_s": duration,
            "rate_hz": rate,
            "requests": len(results),
            "valid_plans": ok,
            "clear_errors": errors,
            "failures": len(failures),
            "maps_seen": len(grids),
            "latency_ms": {
                "p50": float(np.percentile(lat, 50)) if len(lat) else None,
                "p95": float(np.percentile(lat, 95)) if len(lat) else None,
                "max": float(lat.max()) if len(lat) else None,
            },
            "rss_mb": {"start": rss0, "end": rss1, "growth": rss1 - rss0},
        }
        rospy.loginfo("stress summary: %s", json.dumps(summary))
        print("STRESS SUMMARY " + json.dumps(summary), file=sys.stderr)
        if report:
            with open(os.path.expanduser(report), "w") as f:
                json.dump(summary, f, indent=2)
        self.assertEqual(failures, [], failures[:5])
        self.assertGreaterEqual(len(results), 0.8 * duration * rate, "requests were not served")
        self.assertGreater(ok, 0)
        self.assertGreaterEqual(summary["maps_seen"], 2, "the map did not change")
        self.assertLess(rss1 - rss0, max_growth, "memory grew by %.1f MB" % (rss1 - rss0))
        # still serving afterwards
        self.assertEqual(probe(PlanPathRequest(goal=self.pose(9.3, 6.8))).status, 0)

    @staticmethod
    def pose(x, y):
        ps = PoseStamped()
        ps.header.frame_id = "map"
        ps.pose.position.x, ps.pose.position.y = x, y
        ps.pose.orientation.w = 1.0
        return ps


if __name__ == "__main__":
    rostest.rosrun(PKG, "stress", TestStress, sys.argv)
