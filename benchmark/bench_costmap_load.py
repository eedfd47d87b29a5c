"""Load test of bspline_path_planner_node in costmap mode: updates at 10 Hz, plans at 5 Hz.

A private ROS master, the node (``map_source: costmap``) started from the sourced workspace,
and in this process a costmap stand-in (``test/rostest/costmap_stand_in.py``: the full grid,
then map_msgs/OccupancyGridUpdate windows exactly as costmap_2d publishes them). For
``--seconds``: every 1 / ``--update-hz`` s a random 1 m x 1 m box of lethal cells is added, or
an earlier one removed; every 1 / ``--plan-hz`` s a ``plan_path`` request between random free
points carries the stamp of the newest costmap version. Afterwards each returned path is
checked against the costmap version it says it was planned on (``map_stamp``: the edits up
to that stamp replayed on the first grid): its 5 cm samples at least the safety offset from
every lethal or unknown cell square (exact distances, independent of the planner's own
certificate), and ``map_stamp`` not older than the request's stamp. Reported: statuses,
latency (median, p95, max), violations, the node's resident memory over the run, and whether
it still answers at the end.

    source build/ws/devel/setup.bash
    build/venv/bin/python benchmark/bench_costmap_load.py --map willow_2010 --seconds 60

The node runs the package of ``--src`` (default: this checkout's ``src``; another checkout's
``src`` times "before"), with the generated messages and services of the sourced workspace;
its first log line names the package file it runs. The node logs each ``plan_path``
request's time split (waiting for the asked version, planning, the response); the summary
gives their medians and p95s (``breakdown``).
"""

import argparse
import os
import re
import subprocess
import sys
import threading
import time

import numpy as np
from peers import _RosSession, _stop

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "test", "rostest"))
SRC = os.path.join(os.path.dirname(HERE), "src")

#: run the node of the package in sys.argv[1], the workspace's generated msg/srv added to it
_BOOTSTRAP = """
import os, sys
src = os.path.abspath(sys.argv.pop(1))
sys.path.insert(0, src)
import polytope_planner
for p in sys.path[1:]:
    gen = os.path.join(p, "polytope_planner")
    if os.path.isdir(os.path.join(gen, "srv")) and gen not in polytope_planner.__path__:
        polytope_planner.__path__.append(gen)
print("bench_costmap_load: node package", polytope_planner.__file__, flush=True)
from polytope_planner.ros.bspline_path_planner import main
sys.exit(main())
"""

#: the node's per-request debug line (see BSplinePathPlannerNode._on_plan_path)
_TIMING = re.compile(r"plan_path timing: ([a-z_ =0-9.;]+)")
#: the node's line per map version: the incremental update (map and index), ms
_VERSION = re.compile(r"polytopes(?: \([^)]*\))? in ([0-9.]+) ms \(map of")

LETHAL, NO_INFORMATION = 254, 255


def _rss_kb(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _cpu_s(pid):
    """User + system CPU seconds of process ``pid`` (all its threads) so far."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def _free_points(grid, clearance, rng, n):
    free = np.argwhere(~grid.occupied)
    out = []
    while len(out) < n:
        r, c = free[rng.integers(len(free))]
        p = np.asarray(grid.origin[:2]) + (np.array([c, r]) + 0.5) * grid.resolution
        if grid.clearance(p[None])[0] >= clearance:
            out.append(p)
    return out


def _debug_log(node):
    """Switch ``node``'s own log messages to debug (its ``set_logger_level`` service)."""
    import rospy
    from roscpp.srv import SetLoggerLevel

    rospy.wait_for_service(node + "/set_logger_level", 30)
    rospy.ServiceProxy(node + "/set_logger_level", SetLoggerLevel)(logger="rosout", level="debug")


def _breakdown(path):
    """(median, p95 in ms, count) of each part of the node's ``plan_path timing`` lines, of
    its map versions' build times (``map_version``) and the count of full rebuilds swapped
    in, and the package file the node ran (its first log line)."""
    parts, package = {}, None
    with open(path) as f:
        for line in f:
            if package is None and line.startswith("bench_costmap_load: node package"):
                package = line.split()[-1]
            m = _TIMING.search(line)
            if m:
                for item in m.group(1).split(";"):
                    if "=" in item:
                        k, v = item.split("=")
                        parts.setdefault(k.strip(), []).append(float(v))
            m = _VERSION.search(line)
            if m:
                parts.setdefault("map_version", []).append(float(m.group(1)))
            if "full rebuild" in line and "swapped in" in line:
                parts.setdefault("rebuild_swaps", []).append(1.0)
    out = {
        k: (round(float(np.median(v)), 1), round(float(np.percentile(v, 95)), 1), len(v))
        for k, v in parts.items()
    }
    return out, package


def _add_generated():
    """Let ``polytope_planner.srv`` come from the sourced workspace when the package itself
    comes from a source tree (which has no generated messages)."""
    import polytope_planner

    for p in sys.path:
        gen = os.path.join(p, "polytope_planner")
        if os.path.isdir(os.path.join(gen, "srv")) and gen not in polytope_planner.__path__:
            polytope_planner.__path__.append(gen)


def run(args):
    session = _RosSession.get()  # private master + this process's node
    _add_generated()
    import rospy
    from costmap_stand_in import CostmapStandIn, costs_of_grid
    from geometry_msgs.msg import PoseStamped

    from polytope_planner.maps.gridmap import GridMap, load_map_yaml
    from polytope_planner.srv import PlanPath, PlanPathRequest
    from polytope_planner.testing.shared_maps import map_path

    grid = load_map_yaml(map_path(args.map))
    res = float(grid.resolution)
    base = costs_of_grid(grid.occupied & ~grid.unknown, res, inscribed=args.offset)
    base[grid.unknown] = NO_INFORMATION
    topic = "/load_costmap/costmap"
    stand_in = CostmapStandIn(topic, base, res, origin=tuple(grid.origin[:2]))
    log = open(os.path.join(session.log_dir, "node.log"), "w")
    node = subprocess.Popen(
        [
            sys.executable,
            "-c",
            _BOOTSTRAP,
            args.src,
            "__name:=bspline_path_planner_node",
            "_map_source:=costmap",
            "_costmap_topic:=" + topic,
            "_safety_offset:=%g" % args.offset,
            "_costmap_timeout:=%g" % args.costmap_timeout,
        ],
        env=session.env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        rospy.wait_for_service("/bspline_path_planner_node/plan_path", 60)
        _debug_log("/bspline_path_planner_node")  # the node's per-request timing lines
        plan_path = rospy.ServiceProxy(
            "/bspline_path_planner_node/plan_path", PlanPath, persistent=True
        )
        time.sleep(1.0)
        rng = np.random.default_rng(args.seed)
        points = _free_points(grid, args.offset + 0.1, rng, 400)
        lock = threading.Lock()
        edits = []  # (stamp, rows slice, cols slice, values) in publish order
        first = stand_in.publish_full()
        latest = [first]

        def pose(p):
            ps = PoseStamped()
            ps.header.frame_id = "map"
            ps.pose.position.x, ps.pose.position.y = float(p[0]), float(p[1])
            ps.pose.orientation.w = 1.0
            return ps

        # the node is ready once it plans on the first version
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end:
            resp = plan_path(
                PlanPathRequest(start=pose(points[0]), goal=pose(points[1]), costmap_stamp=first)
            )
            if resp.status == 0:
                break
            time.sleep(0.5)
        else:
            raise RuntimeError("the node never planned on the first costmap")

        boxes = []  # (rows, cols, saved values)
        side = max(1, int(round(1.0 / res)))
        h, w = base.shape
        stop = threading.Event()

        def updater():
            period = 1.0 / args.update_hz
            next_t = time.monotonic()
            while not stop.is_set():
                with lock:
                    if boxes and (rng.random() < 0.5 or len(boxes) >= args.max_boxes):
                        rows, cols, saved = boxes.pop(int(rng.integers(len(boxes))))
                        stand_in.set_costs(rows, cols, saved)
                    else:
                        r0, c0 = int(rng.integers(0, h - side)), int(rng.integers(0, w - side))
                        rows, cols = slice(r0, r0 + side), slice(c0, c0 + side)
                        boxes.append((rows, cols, stand_in.costs[rows, cols].copy()))
                        stand_in.set_costs(rows, cols, LETHAL)
                    values = stand_in.costs[rows, cols].copy()
                    stamp = stand_in.publish_update()
                    if stamp is not None:
                        edits.append((stamp, rows, cols, values))
                        latest[0] = stamp
                next_t += period
                time.sleep(max(0.0, next_t - time.monotonic()))

        thread = threading.Thread(target=updater, daemon=True)
        rss = [_rss_kb(node.pid)]
        rss_t = []  # (s since the start, RSS kB)
        cpu0, load0 = _cpu_s(node.pid), os.getloadavg()[0]
        thread.start()
        results = []
        period = 1.0 / args.plan_hz
        t0 = next_t = time.monotonic()
        last_rss = t0
        while time.monotonic() - t0 < args.seconds:
            a, b = rng.choice(len(points), 2, replace=False)
            with lock:
                stamp = latest[0]
            req = PlanPathRequest(start=pose(points[a]), goal=pose(points[b]), costmap_stamp=stamp)
            t_call = time.monotonic()
            try:
                resp = plan_path(req)
                ms = (time.monotonic() - t_call) * 1e3
                pts = np.array([(q.pose.position.x, q.pose.position.y) for q in resp.path.poses])
                results.append((stamp, ms, resp.status, resp.map_stamp, pts, resp.message))
            except rospy.ServiceException as exc:
                results.append((stamp, (time.monotonic() - t_call) * 1e3, -1, None, None, str(exc)))
            if time.monotonic() - last_rss >= 1.0:
                rss.append(_rss_kb(node.pid))
                last_rss = time.monotonic()
                rss_t.append((last_rss - t0, rss[-1]))
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        stop.set()
        thread.join(5.0)
        rss.append(_rss_kb(node.pid))
        node_cpu = _cpu_s(node.pid) - cpu0
        load = (load0, os.getloadavg()[0])  # the machine's 1-min load average, start / end
        # still alive and answering?
        alive = node.poll() is None
        try:
            final = plan_path(
                PlanPathRequest(
                    start=pose(points[0]), goal=pose(points[1]), costmap_stamp=latest[0]
                )
            )
            answers = True
            final_status = final.status
        except rospy.ServiceException:
            answers, final_status = False, None
    finally:
        _stop(node)
    # certify every returned path against its version
    ok = [r for r in results if r[2] == 0]
    violations, stale = 0, 0
    worst = np.inf
    costs = base.copy()
    k = 0
    for stamp, _ms, _status, map_stamp, pts, _msg in sorted(ok, key=lambda r: r[3]):
        while k < len(edits) and edits[k][0] <= map_stamp:
            _, rows, cols, values = edits[k]
            costs[rows, cols] = values
            k += 1
        if map_stamp < stamp:
            stale += 1
        blocked = costs >= LETHAL
        version = GridMap(blocked, costs == NO_INFORMATION, res, tuple(grid.origin))
        c = float(version.clearance(pts).min()) if len(pts) else np.inf
        worst = min(worst, c)
        if c < args.offset - 1e-3:
            violations += 1
    log.close()
    breakdown, package = _breakdown(os.path.join(session.log_dir, "node.log"))
    lat = np.array([r[1] for r in results])
    statuses = {}
    for r in results:
        statuses[r[2]] = statuses.get(r[2], 0) + 1
    rss_kb = [v for v in rss if v is not None]
    return {
        "map": args.map,
        "requests": len(results),
        "updates": len(edits),
        "statuses": statuses,
        "ok": len(ok),
        "latency_median": float(np.median(lat)) if len(lat) else float("nan"),
        "latency_p95": float(np.percentile(lat, 95)) if len(lat) else float("nan"),
        "latency_ok_p95": float(np.percentile([r[1] for r in ok], 95)) if ok else float("nan"),
        "latency_max": float(lat.max()) if len(lat) else float("nan"),
        "violations": violations,
        "stale": stale,
        "min_clearance": worst,
        "rss_mb": (rss_kb[0] / 1024, max(rss_kb) / 1024, rss_kb[-1] / 1024) if rss_kb else None,
        "alive": alive,
        "answers": answers,
        "final_status": final_status,
        "node_cpu_s": node_cpu,
        "load_average": load,
        # the node's largest RSS (MB) up to the end of each 30 s of the run
        "rss_mb_every_30s": [
            round(max(v for t, v in rss_t if t < k + 30 and v is not None) / 1024, 1)
            for k in range(0, int(args.seconds), 30)
            if any(k <= t < k + 30 and v is not None for t, v in rss_t)
        ],
        "breakdown": breakdown,
        "node_package": package,
        "messages": sorted({r[5].split(":")[0] for r in results if r[2] != 0})[:5],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map", default="willow_2010", help="a shared map's name")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--update-hz", type=float, default=10.0)
    ap.add_argument("--plan-hz", type=float, default=5.0)
    ap.add_argument("--max-boxes", type=int, default=20)
    ap.add_argument("--offset", type=float, default=0.2)
    ap.add_argument("--costmap-timeout", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--src", default=SRC, help="the package source tree the node runs")
    ap.add_argument("--out", default=None, help="append a markdown line here")
    args = ap.parse_args(argv)
    r = run(args)
    line = (
        "| %s | %.0f s | %d | %d | %s | %.1f / %.1f / %.1f | %.1f | %d | %d | %.3f | %.0f / %.0f "
        "/ %.0f | %s |"
        % (
            r["map"],
            args.seconds,
            r["updates"],
            r["requests"],
            ", ".join("%s: %d" % kv for kv in sorted(r["statuses"].items())),
            r["latency_median"],
            r["latency_p95"],
            r["latency_max"],
            r["latency_ok_p95"],
            r["violations"],
            r["stale"],
            r["min_clearance"],
            *(r["rss_mb"] or (float("nan"),) * 3),
            "yes" if r["alive"] and r["answers"] else "NO",
        )
    )
    print(r)
    print(
        "| map | run | updates | requests | statuses | latency ms median / p95 / max | "
        "p95 of the planned | violations | stale | min clearance m | node RSS MB start / max / "
        "end | answers at the end |"
    )
    print(line)
    if args.out:
        with open(args.out, "a") as f:
            f.write(line + "\n")
    return 0 if r["violations"] == 0 and r["stale"] == 0 and r["answers"] else 1


if __name__ == "__main__":
    sys.exit(main())
