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
"""

import importlib
import math
import os
import subprocess
import sys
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


def _importable(module: str) -> bool:
    try:
        importlib.import_module(module)
        return True
    except Exception:  # noqa: BLE001 - a broken install is as good as a missing one
        return False


def ensure_peers(names, install: bool = True, log=print) -> Dict[str, str]:
    """Import the peers' modules; pip-install ``requirements-bench.txt`` when some are missing.

    Returns ``{name: ""}`` for usable peers and ``{name: reason}`` for unusable ones.
    """
    missing = [n for n in names if not _importable(PEER_MODULES[n][0])]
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
        if _importable(PEER_MODULES[n][0]):
            out[n] = ""
        else:
            out[n] = (
                "module %s not importable (pip package %s; install with `%s -m pip install"
                " -r %s`)" % (PEER_MODULES[n][0], PEER_MODULES[n][1], sys.executable, REQUIREMENTS)
            )
    return out


def peer_versions() -> Dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("pyastar2d", "scikit-image", "drake"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "-"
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
