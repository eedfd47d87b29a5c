"""Peer planners for the benchmark (bench_run.py), run on the same maps and start/goal pairs.

None of these is a dependency of the package: they are pinned in
``benchmark/requirements-bench.txt`` and installed on demand by :func:`ensure_peers`.

- :class:`GridPeer` ``"astar"``: grid A* of ``pyastar2d`` (8-connected; a move, straight or
  diagonal, costs the weight of the cell it enters, heuristic the L-infinity norm: shortest in
  the Chebyshev metric, so among many equally cheap staircases it returns any one).
- ``"astar_poly"``: the same A* with the cells whose centre lies outside the primary region's
  polytopes blocked too (:func:`polytope_mask`): the same free space as ours, so its length
  ratio measures the grid's discretisation alone (the plain inflation keeps some narrow
  passages that the polytope map's conservative erosion closes).
- :class:`GridPeer` ``"mcp"``: ``skimage.graph.MCP_Geometric`` (Dijkstra, 8-connected, a step
  costs its Euclidean length: the octile-shortest grid path).

  Both run on the grid inflated by the same safety offset: a cell is blocked when its centre
  is closer than ``safety_offset`` to an obstacle cell square (exact distance, as
  :meth:`GridMap.clearance`), see :func:`inflate`. The path is start -> cell centres -> goal;
  when the start (goal) cell is blocked by the inflation (possible within half a cell of the
  eroded free space's border) the nearest free cell is used and the pair counts as snapped.
- :class:`GcsPeer`: Drake's ``GcsTrajectoryOptimization`` on the same polytopes (one
  ``HPolyhedron`` per polytope of the primary region, edges = our portals, both directions),
  Bezier order 3, ``AddPathLengthCost``, ``AddPathContinuityConstraints(1)``, convex
  relaxation + preprocessing + rounding (``max_rounded_paths=5``), solver chosen by Drake
  (Clarabel; Mosek needs a licence). Path continuity of ``r(s)`` admits ``r'(s) = 0`` at a
  junction, so the optimum may stop and turn at a polytope corner: the length is the
  polyline's, the curve is not curvature-bounded (reported as the max turning angle).
- :class:`GlobalPlannerPeer` ``"global_planner"``: ROS navigation's C++ ``global_planner``
  itself (its ``planner`` node, ``plan_node.cpp``), run where a sourced catkin workspace
  provides it (not a dependency, never installed by the benchmark: the README says how to build
  it in a scratch workspace). The benchmark starts a ROS master on a free private port, publishes
  the map as a latched ``nav_msgs/OccupancyGrid`` on ``/map`` and times the node's
  ``make_plan`` service (see :data:`GLOBAL_PLANNER_PARAMS`).
"""

import atexit
import importlib
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REQUIREMENTS = os.path.join(HERE, "requirements-bench.txt")

#: peer name -> (module to import, pip requirement name)
PEER_MODULES = {
    "astar": ("pyastar2d", "pyastar2d"),
    "astar_poly": ("pyastar2d", "pyastar2d"),
    "mcp": ("skimage.graph", "scikit-image"),
    "gcs": ("pydrake.planning", "drake"),
}
#: every peer the benchmark knows: the pip peers, then ROS navigation's global_planner, which
#: comes from a sourced catkin workspace instead of pip
PEER_NAMES = tuple(PEER_MODULES) + ("global_planner",)
#: why ``global_planner`` is skipped when no sourced workspace provides it
NAV_MISSING = "navigation stack not found (source a workspace that has global_planner)"


def _importable(module: str) -> bool:
    try:
        importlib.import_module(module)
        return True
    except Exception:  # noqa: BLE001 - a broken install is as good as a missing one
        return False


def ensure_peers(names, install: bool = True, log=print) -> Dict[str, str]:
    """Import the peers' modules; pip-install ``requirements-bench.txt`` when some are missing.

    Returns ``{name: ""}`` for usable peers and ``{name: reason}`` for unusable ones.
    ``global_planner`` is never installed: it is usable when :func:`find_global_planner`
    finds it in the sourced workspaces, else its reason is :data:`NAV_MISSING`.
    """
    missing = [n for n in names if n in PEER_MODULES and not _importable(PEER_MODULES[n][0])]
    if missing and install:
        cmd = [sys.executable, "-m", "pip", "install", "-q", "-r", REQUIREMENTS]
        log(
            "peer planner(s) %s not installed: installing the pinned peers into %s with\n  %s"
            % (", ".join(missing), sys.prefix, " ".join(cmd))
        )
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if proc.returncode != 0:
            log("pip install failed (exit %d):\n%s" % (proc.returncode, proc.stdout[-2000:]))
        importlib.invalidate_caches()
    out = {}
    for n in names:
        if n == "global_planner":
            out[n] = "" if find_global_planner() else NAV_MISSING
        elif _importable(PEER_MODULES[n][0]):
            out[n] = ""
        else:
            out[n] = (
                "module %s not importable (pip package %s; install with `%s -m pip install"
                " -r %s`)" % (PEER_MODULES[n][0], PEER_MODULES[n][1], sys.executable, REQUIREMENTS)
            )
    return out


def peer_versions() -> Dict[str, str]:
    """The peers' versions: pip distributions, and global_planner's package.xml ("-": none)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("pyastar2d", "scikit-image", "drake"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "-"
    out["global_planner"] = "-"
    if find_global_planner():
        import rospkg

        out["global_planner"] = rospkg.RosPack().get_manifest("global_planner").version
    return out


@dataclass
class PeerResult:
    """One peer query. ``points`` is the path as a polyline (m); ``time_ms`` the query time."""

    ok: bool
    points: Optional[np.ndarray] = None
    length: float = float("nan")
    time_ms: float = float("nan")
    max_turn_deg: float = float("nan")
    message: str = ""
    snapped: bool = False
    extra: Dict[str, float] = field(default_factory=dict)


def polyline_length(P: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(P, axis=0).T))) if len(P) > 1 else 0.0


def max_turn_deg(P: np.ndarray, min_seg: float = 1e-9) -> float:
    """Largest heading change (degrees) between consecutive non-degenerate segments."""
    if P is None or len(P) < 3:
        return 0.0
    d = np.diff(P, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    d = d[n > min_seg]
    if len(d) < 2:
        return 0.0
    a = np.arctan2(d[:, 1], d[:, 0])
    t = np.abs((np.diff(a) + math.pi) % (2 * math.pi) - math.pi)
    return float(np.degrees(t.max()))


def densify(P: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline with points added so that no step exceeds ``spacing``."""
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        k = max(1, int(math.ceil(np.hypot(*(b - a)) / spacing)))
        s = np.linspace(0.0, 1.0, k + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.vstack(out)


# ----------------------------------------------------------------------------- grid peers
def inflate(grid, safety_offset: float) -> np.ndarray:
    """(H, W) bool: cell blocked = occupied or centre closer than ``safety_offset`` (m) to an
    obstacle cell square (exact: the EDT between centres brackets the distance to the squares
    within [d - sqrt(1/2), d - 1/2] cells, the band in between is resolved with
    :meth:`GridMap.clearance_cells`). Outside the grid counts as obstacle."""
    res = grid.resolution
    o = safety_offset / res
    d = grid.distance_field() / res  # cells, centre to nearest obstacle centre
    blocked = grid.occupied | (d - 0.5 < o)
    band = ~blocked & (d - math.sqrt(0.5) < o)
    rows, cols = np.nonzero(band)
    if len(rows):
        c = grid.clearance_cells(np.column_stack([cols + 0.5, rows + 0.5]))
        bad = c < o
        blocked[rows[bad], cols[bad]] = True
    return blocked


def polytope_mask(grid, pmap) -> np.ndarray:
    """(H, W) bool: cell centre inside a polytope of the primary region (rasterised with
    ``cv2.fillPoly`` at 1/256 cell precision; cells on a polytope border may go either way)."""
    import cv2

    mask = np.zeros(grid.occupied.shape, dtype=np.uint8)
    shift = 8
    for p in pmap.polytopes:
        if p.region != pmap.primary_region:
            continue
        v = grid.world_to_cells(p.vertices) - 0.5  # pixel (c, r) is centred at (c, r)
        v = np.round(v * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillConvexPoly(mask, v, 1, lineType=cv2.LINE_8, shift=shift)
    return mask.astype(bool)


class GridPeer:
    """Grid planner on the inflated grid: ``backend`` ``"astar"`` (pyastar2d) or ``"mcp"``
    (scikit-image MCP_Geometric). ``prep_ms`` is the one-off inflation/set-up time."""

    def __init__(self, grid, safety_offset: float, backend: str = "astar", pmap=None):
        if backend not in ("astar", "mcp"):
            raise ValueError("unknown grid backend %r; valid: astar, mcp" % (backend,))
        from scipy.ndimage import distance_transform_edt

        t0 = time.perf_counter()
        self.grid = grid
        self.backend = backend
        self.blocked = inflate(grid, safety_offset)
        if pmap is not None:  # also block the cells whose centre is outside the polytopes
            self.blocked |= ~polytope_mask(grid, pmap)
        # nearest free cell of every cell (to snap a start/goal whose cell is blocked)
        _, self._near = distance_transform_edt(self.blocked, return_indices=True)
        if backend == "astar":
            self.weights = np.where(self.blocked, np.inf, 1.0).astype(np.float32)
        else:
            from skimage.graph import MCP_Geometric

            costs = np.where(self.blocked, np.inf, 1.0)
            self._mcp_class = MCP_Geometric
            self._costs = costs
        self.prep_ms = (time.perf_counter() - t0) * 1e3

    def _cell(self, p) -> Tuple[Tuple[int, int], bool]:
        h, w = self.blocked.shape
        xy = self.grid.world_to_cells(np.asarray(p, float))[0]
        c = int(min(max(math.floor(xy[0]), 0), w - 1))
        r = int(min(max(math.floor(xy[1]), 0), h - 1))
        if not self.blocked[r, c]:
            return (r, c), False
        return (int(self._near[0, r, c]), int(self._near[1, r, c])), True

    def plan(self, start, goal) -> PeerResult:
        t0 = time.perf_counter()
        s, s_snap = self._cell(start)
        g, g_snap = self._cell(goal)
        if self.backend == "astar":
            import pyastar2d

            rc = pyastar2d.astar_path(self.weights, s, g, allow_diagonal=True)
        else:
            mcp = self._mcp_class(self._costs, fully_connected=True)
            cum, _ = mcp.find_costs([s], [g])
            rc = np.array(mcp.traceback(g)) if np.isfinite(cum[g]) else None
        ms = (time.perf_counter() - t0) * 1e3
        if rc is None or len(rc) == 0:
            return PeerResult(False, time_ms=ms, message="no path on the inflated grid")
        rc = np.asarray(rc, dtype=float)
        centres = self.grid.cells_to_world(rc[:, ::-1] + 0.5)
        P = np.vstack([np.asarray(start, float)[None], centres, np.asarray(goal, float)[None]])
        return PeerResult(
            True,
            points=P,
            length=polyline_length(P),
            time_ms=ms,
            max_turn_deg=max_turn_deg(centres),
            snapped=s_snap or g_snap,
            extra={"cells": float(len(rc))},
        )


# ----------------------------------------------------------------------------- GCS
#: settings of the GCS peer (stated in RESULTS.md)
GCS_SETTINGS = dict(order=3, continuity=1, h_min=1e-6, h_max=20.0, max_rounded_paths=5)


class GcsPeer:
    """Drake ``GcsTrajectoryOptimization`` on the primary region's polytopes of ``pmap``.

    ``prep_ms``: building the HPolyhedra and edge list once. Each :meth:`plan` builds the
    graph (``build_ms``) and solves it (``solve_ms``); ``time_ms`` is their sum.
    """

    def __init__(self, pmap, time_limit: float = 120.0, **settings):
        from pydrake.geometry.optimization import HPolyhedron

        self.settings = dict(GCS_SETTINGS, **settings)
        self.time_limit = float(time_limit)
        t0 = time.perf_counter()
        prim = [k for k, p in enumerate(pmap.polytopes) if p.region == pmap.primary_region]
        loc = {k: i for i, k in enumerate(prim)}
        self.prim = prim
        self.regions = [HPolyhedron(pmap.polytopes[k].A, pmap.polytopes[k].b) for k in prim]
        edges: List[Tuple[int, int]] = []
        for p in pmap.portals:
            if p.i in loc and p.j in loc:
                edges += [(loc[p.i], loc[p.j]), (loc[p.j], loc[p.i])]
        self.edges = edges
        self.prep_ms = (time.perf_counter() - t0) * 1e3

    def _subset(self, keep):
        """Regions and edges restricted to the polytope indices ``keep`` (into the map)."""
        loc = {k: i for i, k in enumerate(self.prim)}
        sel = sorted(loc[k] for k in keep if k in loc)
        new = {old: i for i, old in enumerate(sel)}
        regions = [self.regions[i] for i in sel]
        edges = [(new[a], new[b]) for a, b in self.edges if a in new and b in new]
        return regions, edges

    def plan(self, start, goal, regions=None) -> PeerResult:
        """Solve from ``start`` to ``goal``; ``regions``: optional polytope indices (into the
        map) to restrict the graph to (see :func:`corridor_regions`)."""
        import logging

        from pydrake.geometry.optimization import GraphOfConvexSetsOptions, Point
        from pydrake.planning import GcsTrajectoryOptimization
        from pydrake.solvers import ClarabelSolver

        logging.getLogger("drake").setLevel(logging.WARNING)
        st = self.settings
        t0 = time.perf_counter()
        if regions is None:
            sets, edges = self.regions, self.edges
        else:
            sets, edges = self._subset(regions)
        gcs = GcsTrajectoryOptimization(2)
        main = gcs.AddRegions(sets, edges, order=st["order"], h_min=st["h_min"], h_max=st["h_max"])
        src = gcs.AddRegions([Point(np.asarray(start, float))], order=0)
        tgt = gcs.AddRegions([Point(np.asarray(goal, float))], order=0)
        gcs.AddEdges(src, main)
        gcs.AddEdges(main, tgt)
        gcs.AddPathLengthCost(1.0)
        if st["continuity"] >= 1:
            gcs.AddPathContinuityConstraints(st["continuity"])
        opt = GraphOfConvexSetsOptions()
        opt.convex_relaxation = True
        opt.preprocessing = True
        opt.max_rounded_paths = st["max_rounded_paths"]
        opt.solver_options.SetOption(ClarabelSolver.id(), "time_limit", self.time_limit)
        t1 = time.perf_counter()
        try:
            traj, res = gcs.SolvePath(src, tgt, opt)
            ok = res.is_success()
            msg = str(res.get_solution_result()).split(".")[-1]
        except RuntimeError as exc:  # e.g. no path / solver failure
            ok, msg, traj = False, str(exc).splitlines()[0][:200], None
        t2 = time.perf_counter()
        extra = {
            "build_ms": (t1 - t0) * 1e3,
            "solve_ms": (t2 - t1) * 1e3,
            "regions": float(len(sets)),
        }
        if not ok:
            return PeerResult(False, time_ms=(t2 - t0) * 1e3, message=msg, extra=extra)
        ts = np.linspace(traj.start_time(), traj.end_time(), 4000)
        P = np.array([traj.value(t).ravel() for t in ts])
        return PeerResult(
            True,
            points=P,
            length=polyline_length(P),
            time_ms=(t2 - t0) * 1e3,
            max_turn_deg=max_turn_deg(P, min_seg=1e-7),
            message=msg,
            extra=extra,
        )


def corridor_regions(pmap, indices, hops: int = 2) -> List[int]:
    """The corridor's polytopes ``indices`` and every polytope within ``hops`` portal steps."""
    keep = set(int(k) for k in indices)
    front = set(keep)
    for _ in range(hops):
        nxt = set()
        for k in front:
            for nb, _portal in pmap.neighbours(k):
                if nb not in keep:
                    nxt.add(int(nb))
        keep |= nxt
        front = nxt
    return sorted(keep)


# ----------------------------------------------------------------------------- global_planner
#: the private parameters of the ``planner`` node (``~costmap``: its Costmap2DROS, ``~planner``:
#: its GlobalPlanner) but the footprint and the inflation radius, which
#: :class:`GlobalPlannerPeer` adds from the safety offset. The costmap holds the map's
#: obstacles (static layer on ``/map``) grown by the offset (inflation layer); GlobalPlanner
#: keeps its defaults (Dijkstra, gradient descent path, quadratic potential, lethal_cost 253 so
#: that inscribed cells are obstacles) except ``publish_potential``, the potential field it
#: would otherwise convert for rviz after every plan (our timings count no visualisation).
GLOBAL_PLANNER_PARAMS = {
    "costmap": {
        "global_frame": "map",
        "robot_base_frame": "base_link",
        "rolling_window": False,
        "footprint_padding": 0.0,
        "update_frequency": 5.0,
        # only to see when the first update is done (it publishes only to subscribers)
        "publish_frequency": 5.0,
        "plugins": [
            {"name": "static_layer", "type": "costmap_2d::StaticLayer"},
            {"name": "inflation_layer", "type": "costmap_2d::InflationLayer"},
        ],
        "static_layer": {"map_topic": "/map", "subscribe_to_updates": False},
        # the cost decay beyond the inscribed radius as steep as allowed: it only exists where
        # the offset is not a whole number of cells (none of the benchmark's maps)
        "inflation_layer": {"cost_scaling_factor": 100.0},
    },
    "planner": {"use_dijkstra": True, "use_grid_path": False, "publish_potential": False},
}


def find_global_planner() -> Optional[str]:
    """The ``planner`` executable of the global_planner package in the sourced workspaces.

    Returns None when ``rospack`` does not know global_planner (no sourced workspace has it),
    when no prefix of ``CMAKE_PREFIX_PATH`` holds ``lib/global_planner/planner`` (the package
    without its node), or when the Python side it needs (rospy, tf2_ros, navfn's service type)
    is not importable: each makes the peer unusable, and the benchmark goes on without it.
    """
    if shutil.which("rospack") is None:
        return None
    found = subprocess.run(
        ["rospack", "find", "global_planner"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    if found.returncode != 0:
        return None
    if not all(_importable(m) for m in ("rospy", "tf2_ros", "navfn.srv")):
        return None
    for prefix in os.environ.get("CMAKE_PREFIX_PATH", "").split(os.pathsep):
        exe = os.path.join(prefix, "lib", "global_planner", "planner")
        if prefix and os.access(exe, os.X_OK):
            return exe
    return None


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGINT to ``proc``'s process group (roscore's children too), then SIGKILL if needed."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGINT, timeout), (signal.SIGKILL, timeout)):
        try:
            os.killpg(proc.pid, sig)
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue
        except ProcessLookupError:
            return


class _RosSession:
    """A ROS master on a free private port and this process's rospy node, for every map.

    A private master keeps the benchmark from seeing or disturbing any other ROS graph on the
    machine (and other jobs from seeing it); rospy allows one node per process, so the session
    is made once (:meth:`get`) and closed at exit. The node broadcasts the static transform
    ``map -> base_link`` that Costmap2DROS waits for before it starts (a robot pose it does not
    otherwise use) and publishes each map, latched, on ``/map``.
    """

    _instance = None

    def __init__(self, timeout: float = 30.0):
        self.log_dir = tempfile.mkdtemp(prefix="bench_ros_")
        uri = "http://127.0.0.1:%d" % _free_port()
        # before rospy is imported: it reads the master's address from the environment
        os.environ["ROS_MASTER_URI"] = uri
        os.environ["ROS_LOG_DIR"] = self.log_dir
        self.env = dict(os.environ)
        self.master = subprocess.Popen(
            ["roscore", "-p", uri.rsplit(":", 1)[1]],
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        atexit.register(self.close)
        import rosgraph

        t_end = time.monotonic() + timeout
        while not rosgraph.Master("/bench").is_online():
            if self.master.poll() is not None or time.monotonic() > t_end:
                raise RuntimeError("roscore on %s did not start" % uri)
            time.sleep(0.1)
        import rospy
        import tf2_ros
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import OccupancyGrid

        rospy.init_node("polytope_benchmark", anonymous=True, disable_signals=True)
        tf = TransformStamped()
        tf.header.stamp = rospy.Time.now()
        tf.header.frame_id, tf.child_frame_id = "map", "base_link"
        tf.transform.rotation.w = 1.0
        self.tf = tf2_ros.StaticTransformBroadcaster()
        self.tf.sendTransform(tf)
        self.map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)

    @classmethod
    def get(cls) -> "_RosSession":
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance

    def publish_map(self, grid) -> None:
        """``grid`` on ``/map``: 100 where the grid peers see an obstacle (``occupied``, which
        holds the unknown cells too), 0 elsewhere, so that the costmap's static layer sees the
        same obstacles (its default would take unknown cells for free space)."""
        import rospy
        from nav_msgs.msg import OccupancyGrid

        if abs(float(grid.origin[2])) > 1e-12:
            raise RuntimeError("costmap_2d ignores the map origin's yaw (%g)" % grid.origin[2])
        msg = OccupancyGrid()
        msg.header.frame_id = "map"
        msg.header.stamp = rospy.Time.now()
        h, w = grid.occupied.shape
        msg.info.width, msg.info.height = w, h
        msg.info.resolution = float(grid.resolution)
        msg.info.origin.position.x = float(grid.origin[0])
        msg.info.origin.position.y = float(grid.origin[1])
        msg.info.origin.orientation.w = 1.0
        msg.data = np.where(grid.occupied, 100, 0).astype(np.int8).ravel().tolist()
        self.map_pub.publish(msg)

    def close(self) -> None:
        import rospy

        if rospy.core.is_initialized():
            rospy.signal_shutdown("benchmark done")
        _stop(self.master)
        shutil.rmtree(self.log_dir, ignore_errors=True)


class GlobalPlannerPeer:
    """ROS navigation's global_planner (its ``planner`` node) on one map.

    The node runs with :data:`GLOBAL_PLANNER_PARAMS`, the inflation set from the safety offset:
    a square footprint of half side ``safety_offset`` (its inscribed radius is the offset; a
    ``robot_radius`` footprint is a 16-gon whose inscribed radius is 2 % smaller) and
    ``inflation_radius = safety_offset``, so every cell whose centre is within the offset of an
    obstacle cell's centre is inscribed (cost 253 = GlobalPlanner's lethal cost: not
    traversable) and every other cell costs nothing extra. The inscribed radius gets 1 um more
    so that a cell at exactly the offset counts as inside although the map's resolution
    travels as a float32. Measured between cell centres, this free space is up to half a cell
    larger than the grid peers' (:func:`inflate` measures to the obstacle squares): its paths
    may pass within ``safety_offset`` minus half a cell of an obstacle, as costmap_2d intends.

    Parameters
    ----------
    grid : GridMap
        The map; its ``occupied`` cells (unknown ones included) are the obstacles.
    safety_offset : float
        The benchmark's safety offset (m): the inscribed and the inflation radius.
    timeout : float
        Seconds to wait for the node's service and for its costmap to hold the map.

    Raises
    ------
    RuntimeError
        When no sourced workspace has global_planner, or its node does not start in time
        (the benchmark then goes on without it on this map).

    Notes
    -----
    ``prep_ms``: starting the node until its costmap holds the map (the one-off per-map set-up,
    as the grid peers' inflation). :meth:`plan` times the round trip of one ``make_plan`` call
    (``navfn/MakeNavPlan``, persistent connection): GlobalPlanner's potential and path plus the
    service's (de)serialisation, well under a millisecond for a few hundred poses. The node
    offsets a point by half a cell before truncating it to a cell index, so a goal in the lower
    half of a free cell next to an inscribed one lands in that inscribed cell: "Failed to get a
    plan." (its behaviour, reported as the pair's failure).
    """

    #: the node's name; its service and parameters live under it
    NODE = "/global_planner"

    def __init__(self, grid, safety_offset: float, timeout: float = 120.0):
        import rospy
        from navfn.srv import MakeNavPlan

        exe = find_global_planner()
        if exe is None:
            raise RuntimeError(NAV_MISSING)
        session = _RosSession.get()  # once per benchmark: not in this map's prep_ms
        t0 = time.perf_counter()
        r = float(safety_offset) + 1e-6
        params = {k: dict(v) for k, v in GLOBAL_PLANNER_PARAMS.items()}
        params["costmap"].update(
            footprint="[[%r, %r], [%r, %r], [%r, %r], [%r, %r]]" % (r, r, r, -r, -r, -r, -r, r),
        )
        params["costmap"]["inflation_layer"] = dict(
            params["costmap"]["inflation_layer"], inflation_radius=float(safety_offset)
        )
        rospy.set_param(self.NODE, params)
        session.publish_map(grid)
        self._log_path = os.path.join(session.log_dir, "planner.log")
        self._log = open(self._log_path, "a")  # O_APPEND: the node writes at the end
        self._complaint = ""  # the node's last error or warning (see _complaint_since)
        self.proc = subprocess.Popen(
            [exe, "__name:=" + self.NODE.lstrip("/")],
            env=session.env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        atexit.register(self.close)  # also when the benchmark stops early
        try:
            rospy.wait_for_service(self.NODE + "/make_plan", timeout=timeout)
            self._wait_costmap(int(np.count_nonzero(grid.occupied)), timeout)
        except (rospy.ROSException, RuntimeError) as exc:
            self.close()
            raise RuntimeError("global_planner did not start: %s" % exc) from exc
        self.proxy = rospy.ServiceProxy(self.NODE + "/make_plan", MakeNavPlan, persistent=True)
        self.prep_ms = (time.perf_counter() - t0) * 1e3

    def _wait_costmap(self, n_occupied: int, timeout: float) -> None:
        """Until the costmap the node publishes holds every obstacle cell of the map as lethal.

        The service is up before the costmap's update thread has copied the static layer into
        the master grid (and inflated it in the same update): a plan asked for then would see
        an empty map.
        """
        import threading

        import rospy
        from nav_msgs.msg import OccupancyGrid

        ready = threading.Event()

        def check(msg):
            if np.count_nonzero(np.frombuffer(bytes(msg.data), np.int8) == 100) >= n_occupied:
                ready.set()

        sub = rospy.Subscriber(self.NODE + "/costmap/costmap", OccupancyGrid, check, queue_size=1)
        try:
            if not ready.wait(timeout):
                raise RuntimeError("its costmap never held the map within %.0f s" % timeout)
        finally:
            sub.unregister()

    def plan(self, start, goal) -> PeerResult:
        """One ``make_plan`` call from ``start`` to ``goal`` (m, map frame), timed.

        Returns
        -------
        PeerResult
            The returned poses as the polyline (they begin at ``start`` and end at ``goal``),
            its length and the round-trip time; on failure the node's reason.
        """
        from navfn.srv import MakeNavPlanRequest

        req = MakeNavPlanRequest()
        for pose, p in ((req.start, start), (req.goal, goal)):
            pose.header.frame_id = "map"
            pose.pose.position.x, pose.pose.position.y = float(p[0]), float(p[1])
            pose.pose.orientation.w = 1.0
        log_size = os.path.getsize(self._log_path)
        t0 = time.perf_counter()
        resp = self.proxy(req)
        ms = (time.perf_counter() - t0) * 1e3
        if not resp.plan_found or not resp.path:
            why = resp.error_message or self._complaint_since(log_size)
            return PeerResult(False, time_ms=ms, message="make_plan: %s" % why)
        P = np.array([[q.pose.position.x, q.pose.position.y] for q in resp.path])
        return PeerResult(
            True,
            points=P,
            length=polyline_length(P),
            time_ms=ms,
            max_turn_deg=max_turn_deg(P),
            extra={"poses": float(len(P))},
        )

    def _complaint_since(self, offset: int) -> str:
        """The node's last error or warning written after byte ``offset`` of its log.

        ``make_plan`` answers a failure with an empty plan only; the reason (e.g. "Failed to
        get a plan.") goes to the node's stderr, at most every 5 s (ROS_ERROR_THROTTLE): a
        failure soon after another one finds none and says which reason was printed last.
        """
        with open(self._log_path, errors="replace") as f:
            f.seek(offset)
            lines = [ln for ln in f.read().splitlines() if "ERROR]" in ln or "WARN]" in ln]
        if not lines:
            return "no plan (reasons are printed at most every 5 s; the last one: %s)" % (
                self._complaint or "none"
            )
        text = re.sub(r"\x1b\[[0-9;]*m", "", lines[-1])
        self._complaint = re.sub(r"^\[ *\w+\] \[[0-9.]+\]: ", "", text)
        return self._complaint

    def close(self) -> None:
        """Stop the node (every map starts its own: a fresh costmap, no stale map)."""
        proxy = getattr(self, "proxy", None)
        if proxy is not None:
            proxy.close()
        _stop(self.proc)
        self._log.close()
        atexit.unregister(self.close)
