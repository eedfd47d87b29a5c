"""Drive the fake robot with the real move_base and PolytopeGlobalPlanner to random goals.

Where a sourced workspace has move_base (and the plugin built against it), this starts a
private ROS master, ``roslaunch polytope_planner move_base.launch`` on a map (the fake robot,
the simulated lidar, bspline_path_planner_node, move_base with the shipped configuration),
then sends random reachable goals one after the other through the move_base action and
records the robot's track from tf. Per goal: the action's final state, the distance left to
the goal, the time, the length driven, and the smallest exact distance of the robot's centre
to an obstacle cell square along the track (``GridMap.clearance`` on the map the launch
published). Goals: uniform in the free space with at least ``--goal-clearance`` to every
obstacle cell, at least ``--min-distance`` from the robot, and reachable (our planner plans to
them without moving either end).

    source build/ws/devel/setup.bash && source <nav_ws>/devel/setup.bash --extend
    build/venv/bin/python benchmark/bench_move_base.py --map demo --goals 12 --out /tmp/mb.md
"""

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
from peers import _free_port, _stop  # the benchmark's private-master helpers

HERE = os.path.dirname(os.path.abspath(__file__))


class Track:
    """The robot's pose in the map frame from tf, sampled in a thread."""

    def __init__(self, rate=20.0):
        import rospy
        import tf2_ros

        self.buffer = tf2_ros.Buffer()
        self.listener = tf2_ros.TransformListener(self.buffer)
        self.points = []
        self.lock = threading.Lock()
        self.rate = rate
        self._run = True
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()
        self._rospy = rospy

    def pose(self, timeout=0.5):
        import rospy

        t = self.buffer.lookup_transform("map", "base_link", rospy.Time(0), rospy.Duration(timeout))
        q = t.transform.rotation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        return t.transform.translation.x, t.transform.translation.y, yaw

    def _loop(self):
        while self._run:
            try:
                x, y, _ = self.pose(0.05)
                with self.lock:
                    self.points.append((x, y))
            except Exception:  # noqa: BLE001 - tf not there yet
                pass
            time.sleep(1.0 / self.rate)

    def take(self):
        with self.lock:
            pts, self.points = self.points, []
        return np.array(pts, dtype=float).reshape(-1, 2)

    def close(self):
        self._run = False


def _wait_map(timeout):
    import rospy
    from nav_msgs.msg import OccupancyGrid
    from rospy.numpy_msg import numpy_msg

    msg = rospy.wait_for_message("/map", numpy_msg(OccupancyGrid), timeout=timeout)
    from polytope_planner.ros.conversions import occupancy_grid_to_gridmap

    return occupancy_grid_to_gridmap(msg, True, frame_id="map")


def _pick_goals(grid, planner, start, n, rng, goal_clearance, min_distance):
    """Goals reachable one after the other from ``start``."""
    from polytope_planner.errors import PolytopePlannerError

    rows, cols = grid.occupied.shape
    free = np.argwhere(~grid.occupied)
    goals, here = [], np.asarray(start, dtype=float)
    tries = 0
    while len(goals) < n and tries < 20000:
        tries += 1
        r, c = free[rng.integers(len(free))]
        p = np.asarray(grid.origin[:2]) + (np.array([c, r]) + rng.random(2)) * grid.resolution
        if np.hypot(*(p - here)) < min_distance:
            continue
        if grid.clearance(p[None])[0] < goal_clearance:
            continue
        try:
            res = planner.plan(here, p)
        except PolytopePlannerError:
            continue
        if np.hypot(*(res.goal_used - p)) > 1e-6 or np.hypot(*(res.start_used - here)) > 1e-6:
            continue
        goals.append(p)
        here = p
    return goals


def _random_start(map_arg, rng, clearance):
    """A free point with ``clearance`` in the map the launch will publish."""
    from polytope_planner.maps.gridmap import load_map_yaml
    from polytope_planner.maps.mapgen import demo_map

    grid = demo_map() if map_arg == "demo" else load_map_yaml(map_arg)
    planner_grid_free = np.argwhere(~grid.occupied)
    for _ in range(20000):
        r, c = planner_grid_free[rng.integers(len(planner_grid_free))]
        p = np.asarray(grid.origin[:2]) + (np.array([c, r]) + 0.5) * grid.resolution
        if grid.clearance(p[None])[0] >= clearance:
            return float(p[0]), float(p[1])
    raise RuntimeError("no free start point with clearance %g" % clearance)


def run(args):
    if args.start is None:
        args.start = _random_start(args.map, np.random.default_rng(args.seed + 1000), 0.4)
    port = _free_port()
    log_dir = tempfile.mkdtemp(prefix="bench_mb_")
    env = dict(
        os.environ,
        ROS_MASTER_URI="http://127.0.0.1:%d" % port,
        ROS_LOG_DIR=log_dir,
        ROSCONSOLE_STDOUT_LINE_BUFFERED="1",
        PYTHONUNBUFFERED="1",
    )
    os.environ.update(ROS_MASTER_URI=env["ROS_MASTER_URI"], ROS_LOG_DIR=log_dir)
    master = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    launch = None
    try:
        import rosgraph

        t_end = time.monotonic() + 30
        while not rosgraph.Master("/bench").is_online():
            if time.monotonic() > t_end:
                raise RuntimeError("roscore did not start")
            time.sleep(0.1)
        map_arg = "" if args.map == "demo" else os.path.abspath(args.map)
        launch_log = open(os.path.join(log_dir, "launch.log"), "w")
        launch = subprocess.Popen(
            [
                "roslaunch",
                "polytope_planner",
                "move_base.launch",
                "map:=%s" % map_arg,
                "robot_x:=%g" % args.start[0],
                "robot_y:=%g" % args.start[1],
            ]
            + list(args.launch_arg),
            env=env,
            stdout=launch_log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        import actionlib
        import rospy
        from actionlib_msgs.msg import GoalStatus
        from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal

        rospy.init_node("bench_move_base", anonymous=True, disable_signals=True)
        grid = _wait_map(60)
        from polytope_planner.planner import PlannerConfig, PolytopePlanner

        # goals reachable with the offset the plugin sends (inscribed radius + safety_margin)
        config = PlannerConfig.from_dict({"safety_offset": args.offset})
        planner = PolytopePlanner(grid, config)
        client = actionlib.SimpleActionClient("move_base", MoveBaseAction)
        if not client.wait_for_server(rospy.Duration(120)):
            raise RuntimeError("move_base action server did not come up (see %s)" % log_dir)
        track = Track()
        time.sleep(2.0)
        rng = np.random.default_rng(args.seed)
        start = np.array(track.pose(5.0)[:2])
        goals = _pick_goals(
            grid, planner, start, args.goals, rng, args.goal_clearance, args.min_distance
        )
        rows = []
        names = {v: k for k, v in vars(GoalStatus).items() if isinstance(v, int)}
        for k, g in enumerate(goals):
            track.take()
            goal = MoveBaseGoal()
            goal.target_pose.header.frame_id = "map"
            goal.target_pose.header.stamp = rospy.Time.now()
            goal.target_pose.pose.position.x, goal.target_pose.pose.position.y = g
            yaw = rng.uniform(-math.pi, math.pi)
            goal.target_pose.pose.orientation.z = math.sin(yaw / 2)
            goal.target_pose.pose.orientation.w = math.cos(yaw / 2)
            t0 = time.monotonic()
            client.send_goal(goal)
            finished = client.wait_for_result(rospy.Duration(args.timeout))
            elapsed = time.monotonic() - t0
            if not finished:
                client.cancel_goal()
                time.sleep(1.0)
            state = client.get_state()
            pts = track.take()
            x, y, _ = track.pose(1.0)
            left = float(np.hypot(x - g[0], y - g[1]))
            driven = float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0
            clear = float(grid.clearance(pts).min()) if len(pts) else float("nan")
            reached = finished and state == GoalStatus.SUCCEEDED and left <= args.reach_tol
            rows.append((k, g, names.get(state, str(state)), reached, left, elapsed, driven, clear))
            print(
                "goal %2d (%.2f, %.2f): %s, %.2f m left, %.1f s, %.2f m driven, centre "
                "clearance %.3f m"
                % (k, g[0], g[1], names.get(state, state), left, elapsed, driven, clear),
                flush=True,
            )
        track.close()
        return grid, rows
    finally:
        if launch is not None:
            _stop(launch)
        _stop(master)
        if not args.keep_logs:
            shutil.rmtree(log_dir, ignore_errors=True)
        else:
            print("logs in", log_dir)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map", default="demo", help="map_server yaml, or demo (the generated map)")
    ap.add_argument(
        "--start",
        type=float,
        nargs=2,
        default=None,
        help="robot start (default: a random free point)",
    )
    ap.add_argument("--goals", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=120.0, help="s per goal")
    ap.add_argument("--goal-clearance", type=float, default=0.45)
    ap.add_argument(
        "--offset",
        type=float,
        default=0.356,
        help="m, the plugin's safety offset (inscribed radius 0.206 + safety_margin 0.15)",
    )
    ap.add_argument("--min-distance", type=float, default=1.5)
    ap.add_argument("--reach-tol", type=float, default=0.25, help="m: goal counted as reached")
    ap.add_argument("--keep-logs", action="store_true")
    ap.add_argument(
        "--launch-arg", action="append", default=[], help="extra move_base.launch arg:=value"
    )
    ap.add_argument("--out", default=None, help="append a markdown table here")
    args = ap.parse_args(argv)
    if shutil.which("roslaunch") is None:
        print(
            "roslaunch not found: source build/ws/devel/setup.bash and a workspace with move_base"
        )
        return 2
    grid, rows = run(args)
    n_ok = sum(r[3] for r in rows)
    worst = min((r[7] for r in rows), default=float("nan"))
    lines = [
        "",
        "`benchmark/bench_move_base.py --map %s --start %g %g --goals %d --seed %d`: %d of %d "
        "goals reached; smallest centre clearance %.3f m"
        % (args.map, args.start[0], args.start[1], args.goals, args.seed, n_ok, len(rows), worst),
        "",
        "| goal | x, y | state | reached | left m | time s | driven m | centre clearance m |",
        "|---:|---|---|---|---:|---:|---:|---:|",
    ]
    for k, g, state, ok, left, t, d, c in rows:
        lines.append(
            "| %d | %.2f, %.2f | %s | %s | %.2f | %.1f | %.2f | %.3f |"
            % (k, g[0], g[1], state, "yes" if ok else "NO", left, t, d, c)
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "a") as f:
            f.write(text)
    return 0 if n_ok == len(rows) and len(rows) == args.goals else 1


if __name__ == "__main__":
    sys.exit(main())
