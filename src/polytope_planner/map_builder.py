"""Polytope map from an occupancy grid (algorithm notes section 6, paper section V-A).

Pipeline (all geometry in cell units, converted to metres in the map frame at the end):

1. *threshold*: obstacle mask (unknown cells counted as obstacles unless
   ``unknown_as_obstacle=False``), padded with one ring of obstacle cells (the outside of the
   map is an obstacle).
2. *contours*: ``cv2.findContours(RETR_TREE)`` on the obstacle mask (8-connected obstacles,
   4-connected free space). Contours at odd depth of the tree are the outer boundaries of the
   free regions (the workspace polygons); their children are the obstacles inside them
   (islands); free islands nested inside obstacles are again odd-depth contours, so nesting is
   handled to any depth. Contours pass through obstacle cell *centres*, half a cell inside the
   obstacles, so every offset below is ``o_p + 0.5 cell``.
3. *rdp*: Ramer-Douglas-Peucker (``cv2.approxPolyDP``) with ``rdp_outer`` for the workspace
   boundaries and ``rdp_inner`` for the obstacles. Obstacle islands whose contour area is
   below ``min_obstacle_area`` are dropped (default 0: none; a positive value ignores those
   cells, which is unsafe with respect to them).
4. *offset*: every boundary ring of a region is dilated by ``o_p + 0.5 cell`` (shapely
   buffer of the ring lines, mitre joins: the mitre corner lies outside the exact round
   offset, so the result is conservative; with ``join_style="round"`` the radius is divided
   by ``cos(pi / (4 quad_segs))`` so that the chords stay outside the exact arcs).
   Dilating the ring *lines* rather than buffering the polygon keeps one-cell-thick walls
   (zero-width spikes of the contour) as obstacles.
5. *difference*: workspace polygon minus its islands minus the dilated rings = the eroded
   free space (the shrunk workspace minus the grown obstacles). Its connected components are
   the regions, numbered by decreasing area; nearly collinear vertices (within
   ``1e-4`` cell) are removed.
6. *partition*: constrained Delaunay triangulation merged by Hertel-Mehlhorn with strictly
   convex merges only (:mod:`polytope_planner.decomposition`): edge-to-edge, no T-junctions.
7. *adjacency*: interior edges hashed by their vertex-id pair (exact, the partition is
   edge-to-edge), plus a tolerance-based check of the remaining edges for partial overlaps.

Safety: with RDP tolerances ``eps`` (cells), every polytope point has clearance at least
``o_p - eps - 0.21 cell`` from the obstacle cell squares (0.21 = sqrt(2)/2 - 1/2, the worst
case of a 45-degree staircase wall); along axis-aligned walls the offset is exact.
"""

import logging
import math
import time
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np
import shapely

from .decomposition import DECOMPOSITIONS, convex_partition
from .errors import InvalidParameterError, NoFreeSpaceError, OffsetTooLargeError
from .gridmap import GridMap
from .polytope_map import Polytope, PolytopeMap, Portal

__all__ = [
    "MapBuildOptions",
    "JOIN_STYLES",
    "build_polytope_map",
    "eroded_free_space",
]

LOG = logging.getLogger("polytope_planner")

#: valid values of ``MapBuildOptions.join_style``
JOIN_STYLES = ("mitre", "round")

#: vertices closer than this (cells) to the line of their neighbours are removed
COLLINEAR_TOL_CELLS = 1e-4


@dataclass(frozen=True)
class MapBuildOptions:
    """Parameters of :func:`build_polytope_map` (lengths in metres, areas in m^2).

    Attributes
    ----------
    safety_offset : o_p, clearance kept from every obstacle (m), >= 0.
    rdp_outer : RDP tolerance of the workspace boundary (m); None = half a cell.
    rdp_inner : RDP tolerance of the obstacle boundaries (m); None = half a cell.
    min_obstacle_area : obstacles whose contour (through the cell centres) encloses less area
        are ignored (m^2). Default 0: every obstacle cell is kept.
    min_region_area : eroded free regions smaller than this are dropped (m^2); None = 4 cells.
    unknown_as_obstacle : unknown cells are obstacles (True) or free (False).
    decomposition : "hm" (constrained triangulation + Hertel-Mehlhorn) or "triangles".
    join_style : "mitre" (default) or "round" joins of the offset.
    quad_segs : segments per quarter circle of round joins.
    robot : optional (x, y) in the map frame; its region is the primary one.
    """

    safety_offset: float = 0.2
    rdp_outer: Optional[float] = None
    rdp_inner: Optional[float] = None
    min_obstacle_area: float = 0.0
    min_region_area: Optional[float] = None
    unknown_as_obstacle: bool = True
    decomposition: str = "hm"
    join_style: str = "mitre"
    quad_segs: int = 4
    robot: Optional[Tuple[float, float]] = None

    def __post_init__(self):
        def number(name, allow_none=False):
            val = getattr(self, name)
            if val is None and allow_none:
                return
            try:
                f = float(val)
            except (TypeError, ValueError) as exc:
                raise InvalidParameterError("%s must be a number, got %r" % (name, val)) from exc
            if not math.isfinite(f) or f < 0:
                raise InvalidParameterError("%s must be finite and >= 0, got %r" % (name, val))

        number("safety_offset")
        number("rdp_outer", True)
        number("rdp_inner", True)
        number("min_obstacle_area")
        number("min_region_area", True)
        if self.decomposition not in DECOMPOSITIONS:
            raise InvalidParameterError(
                "unknown decomposition %r; valid values: %s"
                % (self.decomposition, ", ".join(DECOMPOSITIONS))
            )
        if self.join_style not in JOIN_STYLES:
            raise InvalidParameterError(
                "unknown join_style %r; valid values: %s"
                % (self.join_style, ", ".join(JOIN_STYLES))
            )
        if not isinstance(self.quad_segs, (int, np.integer)) or self.quad_segs < 1:
            raise InvalidParameterError(
                "quad_segs must be an integer >= 1, got %r" % (self.quad_segs,)
            )
        if self.robot is not None:
            r = np.asarray(self.robot, dtype=float).ravel()
            if r.shape != (2,) or not np.all(np.isfinite(r)):
                raise InvalidParameterError("robot must be a finite (x, y), got %r" % (self.robot,))

    def resolved(self, resolution: float) -> Dict:
        """The parameters with defaults resolved for a grid resolution (metres)."""
        d = asdict(self)
        if d["rdp_outer"] is None:
            d["rdp_outer"] = 0.5 * resolution
        if d["rdp_inner"] is None:
            d["rdp_inner"] = 0.5 * resolution
        if d["min_region_area"] is None:
            d["min_region_area"] = 4.0 * resolution * resolution
        if d["robot"] is not None:
            d["robot"] = [float(v) for v in np.asarray(d["robot"], dtype=float).ravel()]
        for k in (
            "safety_offset",
            "rdp_outer",
            "rdp_inner",
            "min_obstacle_area",
            "min_region_area",
        ):
            d[k] = float(d[k])
        d["resolution"] = float(resolution)
        d["quad_segs"] = int(d["quad_segs"])
        return d


# ---------------------------------------------------------------------- free space
class _Timer:
    def __init__(self):
        self.t = time.perf_counter()
        self.times: Dict[str, float] = {}

    def lap(self, name):
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + (now - self.t) * 1e3
        self.t = now


def _contour_depths(parent: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(parent), dtype=np.int64)
    p = parent.copy()
    while True:
        has = p >= 0
        if not has.any():
            return depth
        depth[has] += 1
        p[has] = parent[p[has]]


def _eroded_cells(grid: GridMap, opts: MapBuildOptions, prm: Dict, timer: _Timer):
    """Eroded free space in cell units: list of (polygon, source index), plus counts."""
    res = grid.resolution
    obst = grid.obstacle_mask(opts.unknown_as_obstacle)
    n_free = int(obst.size - np.count_nonzero(obst))
    if n_free == 0:
        raise NoFreeSpaceError(
            "the grid (%d x %d cells) has no free cell%s"
            % (
                grid.width,
                grid.height,
                " (unknown counted as obstacle)"
                if opts.unknown_as_obstacle and grid.unknown.any()
                else "",
            )
        )
    pad = np.pad(obst, 1, constant_values=True).view(np.uint8)
    timer.lap("threshold")

    contours, hierarchy = cv2.findContours(pad, cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    parent = hierarchy[0][:, 3].astype(np.int64) if hierarchy is not None else np.zeros(0, int)
    depth = _contour_depths(parent)
    timer.lap("contours")

    r_cells = prm["safety_offset"] / res + 0.5
    eps_o = prm["rdp_outer"] / res
    eps_i = prm["rdp_inner"] / res
    min_obst = prm["min_obstacle_area"] / (res * res)

    # candidate regions: odd-depth contours whose bounding box survives the erosion
    shells = []
    for k in np.nonzero(depth % 2 == 1)[0].tolist():
        c = contours[k]
        x, y, w, h = cv2.boundingRect(c)
        if w - 1 > 2 * r_cells and h - 1 > 2 * r_cells:
            shells.append(k)
    children: Dict[int, List[int]] = {k: [] for k in shells}
    for k in np.nonzero((depth % 2 == 0) & (depth > 0))[0].tolist():
        pk = int(parent[k])
        if pk in children:
            children[pk].append(k)

    polys = []  # per candidate region: workspace polygon with its obstacle holes
    extra = []  # (points (k, 2), region) of lines that must be dilated on both sides
    rings = []  # (ring (k, 2), region) for the sharp-vertex check
    n_dropped = 0
    n_in_vertices = 0
    off = np.array([-0.5, -0.5])  # padded pixel index -> cell-unit coordinates of the centre
    tiny = np.array([[0.0, 0.0], [1e-9, 0.0]])
    for k in shells:
        sh = cv2.approxPolyDP(contours[k], eps_o, True).reshape(-1, 2) + off
        if len(sh) < 3:
            continue
        reg = len(polys)
        holes = []
        for j in children[k]:
            c = contours[j]
            if min_obst > 0 and len(c) >= 3 and cv2.contourArea(c) < min_obst:
                n_dropped += 1
                continue
            if len(c) >= 3:
                hj = cv2.approxPolyDP(c, eps_i, True).reshape(-1, 2) + off
            else:
                hj = c.reshape(-1, 2) + off
            n_in_vertices += len(hj)
            if len(hj) >= 3:
                holes.append(hj)
                rings.append((hj, reg))
            elif len(hj) == 2:
                extra.append((hj, reg))
            else:  # a single obstacle cell: a tiny segment, square caps
                extra.append((hj + tiny, reg))
        n_in_vertices += len(sh)
        rings.append((sh, reg))
        polys.append(shapely.Polygon(sh, holes))
    timer.lap("rdp")
    if not polys:
        return [], n_free, n_dropped, n_in_vertices

    # make_valid keeps zero-width parts (one-cell walls traced forth and back, collapsed
    # obstacles) as lines: they are dilated on both sides below.
    valid = shapely.make_valid(np.array(polys, dtype=object), method="linework")
    parts, reg_of = shapely.get_parts(valid, return_index=True)
    while True:
        multi = shapely.get_type_id(parts) >= 4
        if not multi.any():
            break
        sub, si = shapely.get_parts(parts[multi], return_index=True)
        reg_of = np.concatenate([reg_of[~multi], reg_of[multi][si]])
        parts = np.concatenate([parts[~multi], sub])
    tid = shapely.get_type_id(parts)
    areas_p = parts[tid == 3]
    areas_reg = reg_of[tid == 3]
    for g, rg in zip(parts[(tid == 1) | (tid == 2)], reg_of[(tid == 1) | (tid == 2)]):
        extra.append((shapely.get_coordinates(g), int(rg)))
    # sharp vertices (interior angle < 30 deg): a limited mitre join bevels there, so a
    # square of half-side r around the vertex restores the conservative offset
    if rings:
        lens = np.array([len(r) for r, _ in rings])
        pts = np.concatenate([r for r, _ in rings])
        rid = np.repeat(np.array([g for _, g in rings]), lens)
        start = np.repeat(np.cumsum(lens) - lens, lens)
        loc = np.arange(len(pts)) - start
        ln = np.repeat(lens, lens)
        e1 = pts - pts[start + (loc - 1) % ln]
        e2 = pts[start + (loc + 1) % ln] - pts
        n1 = np.hypot(e1[:, 0], e1[:, 1])
        n2 = np.hypot(e2[:, 0], e2[:, 1])
        cosang = np.einsum("ij,ij->i", e1, e2) / np.maximum(n1 * n2, 1e-300)
        for i in np.nonzero(cosang < -math.cos(math.radians(30.0)))[0].tolist():
            extra.append((pts[i] + tiny, int(rid[i])))
    timer.lap("polygons")

    if prm["join_style"] == "round":
        q = prm["quad_segs"]
        radius = r_cells / math.cos(math.pi / (4.0 * q))
        kw = dict(quad_segs=q, join_style="round", cap_style="square")
    else:
        radius = r_cells
        kw = dict(join_style="mitre", cap_style="square", mitre_limit=5.0)
    eroded = shapely.buffer(areas_p, -radius, **kw)
    band = np.full(len(polys), None, dtype=object)
    if extra:
        by_reg: Dict[int, list] = {}
        for line, rg in extra:
            by_reg.setdefault(rg, []).append(line)
        regs = sorted(by_reg)
        geoms = [shapely.MultiLineString(by_reg[rg]) for rg in regs]
        band[regs] = shapely.buffer(np.array(geoms, dtype=object), radius, **kw)
    timer.lap("offset")
    sel = np.nonzero(shapely.is_geometry(band[areas_reg]) & ~shapely.is_empty(eroded))[0]
    if len(sel):
        eroded[sel] = shapely.difference(eroded[sel], band[areas_reg[sel]])
    timer.lap("difference")
    out = shapely.get_parts(eroded)
    out = out[shapely.get_type_id(out) == 3]  # polygons only
    return list(out), n_free, n_dropped, n_in_vertices


def _regions(grid: GridMap, opts: MapBuildOptions, prm: Dict, timer: _Timer):
    """Eroded free regions (cell units), sorted by decreasing area, cleaned for partition."""
    parts, n_free, n_dropped, n_in = _eroded_cells(grid, opts, prm, timer)
    res = grid.resolution
    min_area = prm["min_region_area"] / (res * res)
    if parts:
        parts = np.array(parts, dtype=object)
        parts = shapely.simplify(parts, COLLINEAR_TOL_CELLS, preserve_topology=True)
        parts = shapely.get_parts(parts)  # simplification never splits, but stay safe
        parts = parts[shapely.get_type_id(parts) == 3]
        areas = shapely.area(parts)
        keep = areas >= max(min_area, 1e-9)
        parts, areas = parts[keep], areas[keep]
        order = np.argsort(-areas, kind="stable")
        parts = list(parts[order])
    if not parts:
        raise OffsetTooLargeError(
            "safety_offset %.4g m leaves no free region of at least %.4g m^2 "
            "(resolution %.4g m, %d free cells)"
            % (prm["safety_offset"], prm["min_region_area"], res, n_free)
        )
    return parts, n_free, n_dropped, n_in


def eroded_free_space(grid: GridMap, options: MapBuildOptions = MapBuildOptions()) -> List:
    """The eroded free space, in metres in the map frame: one shapely Polygon (with holes) per
    region, indexed by region id (the same ids as :func:`build_polytope_map`)."""
    prm = options.resolved(grid.resolution)
    parts, _, _, _ = _regions(grid, options, prm, _Timer())
    return [_to_world_geom(grid, p) for p in parts]


def _to_world_geom(grid: GridMap, geom):
    R = grid._rotation() * grid.resolution
    o = np.asarray(grid.origin[:2])
    return shapely.transform(geom, lambda xy: xy @ R.T + o)


# ---------------------------------------------------------------------- adjacency
def _adjacency(pieces: List[List[int]], coords: np.ndarray, tol: float):
    """Portals between pieces: exact edge hashing + tolerance-based partial overlaps.

    Returns a list of (i, j, edge_i, edge_j, a (2,), b (2,)) in the coordinates of ``coords``
    and the number of portals found by the tolerance check.
    """
    n = len(coords)
    counts = np.array([len(p) for p in pieces], dtype=np.int64)
    if len(pieces) == 0:
        return [], 0
    flat = np.fromiter((v for p in pieces for v in p), dtype=np.int64, count=int(counts.sum()))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    piece = np.repeat(np.arange(len(pieces)), counts)
    local = np.arange(len(flat)) - np.repeat(starts, counts)
    nxt = np.where(
        local + 1 < np.repeat(counts, counts), np.arange(len(flat)) + 1, np.repeat(starts, counts)
    )
    u, v = flat, flat[nxt]
    key = np.minimum(u, v) * n + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    dup = np.nonzero(ks[1:] == ks[:-1])[0]
    e1, e2 = order[dup], order[dup + 1]
    out = []
    matched = np.zeros(len(flat), dtype=bool)
    matched[e1] = True
    matched[e2] = True
    for a_, b_ in zip(e1.tolist(), e2.tolist()):
        pa, pb = int(piece[a_]), int(piece[b_])
        if pa == pb:
            continue
        if pa > pb:
            a_, b_, pa, pb = b_, a_, pb, pa
        out.append((pa, pb, int(local[a_]), int(local[b_]), coords[u[a_]], coords[v[a_]]))

    # tolerance fallback: unmatched edges overlapping collinearly with positive length
    n_tol = 0
    um = np.nonzero(~matched)[0]
    if len(um) > 1:
        P0 = coords[u[um]]
        P1 = coords[v[um]]
        segs = shapely.linestrings(np.stack([P0, P1], axis=1))
        tree = shapely.STRtree(segs)
        ia, ib = tree.query(segs, predicate="dwithin", distance=tol)
        sel = (ia < ib) & (piece[um[ia]] != piece[um[ib]])
        ia, ib = ia[sel], ib[sel]
        if len(ia):
            d = P1[ia] - P0[ia]
            L = np.linalg.norm(d, axis=1)
            dn = d / L[:, None]
            nrm = np.column_stack([-dn[:, 1], dn[:, 0]])
            off0 = np.abs(np.einsum("ij,ij->i", P0[ib] - P0[ia], nrm))
            off1 = np.abs(np.einsum("ij,ij->i", P1[ib] - P0[ia], nrm))
            t0 = np.einsum("ij,ij->i", P0[ib] - P0[ia], dn)
            t1 = np.einsum("ij,ij->i", P1[ib] - P0[ia], dn)
            lo = np.maximum(np.minimum(t0, t1), 0.0)
            hi = np.minimum(np.maximum(t0, t1), L)
            ok = (off0 <= tol) & (off1 <= tol) & (hi - lo > tol)
            for k in np.nonzero(ok)[0].tolist():
                ea, eb = um[ia[k]], um[ib[k]]
                pa, pb = int(piece[ea]), int(piece[eb])
                a_pt = P0[ia[k]] + lo[k] * dn[k]
                b_pt = P0[ia[k]] + hi[k] * dn[k]
                if pa > pb:
                    ea, eb, pa, pb = eb, ea, pb, pa
                out.append((pa, pb, int(local[ea]), int(local[eb]), a_pt, b_pt))
                n_tol += 1
    return out, n_tol


# ---------------------------------------------------------------------- main entry
def build_polytope_map(grid: GridMap, options: MapBuildOptions = MapBuildOptions()) -> PolytopeMap:
    """Convex polytopes of the eroded free space of ``grid`` with their adjacency.

    Raises :class:`~polytope_planner.errors.NoFreeSpaceError` when the grid has no free cell
    and :class:`~polytope_planner.errors.OffsetTooLargeError` when the safety offset removes
    every free region.
    """
    if not isinstance(grid, GridMap):
        raise InvalidParameterError("grid must be a GridMap, got %r" % (type(grid).__name__,))
    t_start = time.perf_counter()
    timer = _Timer()
    res = grid.resolution
    prm = options.resolved(res)
    parts, n_free, n_dropped, n_in = _regions(grid, options, prm, timer)
    timer.lap("clean")

    coords, pieces, part_of = convex_partition(np.array(parts, dtype=object), options.decomposition)
    timer.lap("partition")

    # drop degenerate pieces (never expected; keeps the area bound)
    portals_raw, n_tol = _adjacency(pieces, coords, tol=1e-6)
    timer.lap("adjacency")

    world = grid.cells_to_world(coords)
    polytopes = [Polytope.from_vertices(world[pc], int(part_of[k])) for k, pc in enumerate(pieces)]
    portals = [
        Portal(i, j, grid.cells_to_world(a)[0], grid.cells_to_world(b)[0], ei, ej)
        for (i, j, ei, ej, a, b) in portals_raw
    ]
    portals.sort(key=lambda p: (p.i, p.j))

    # primary region: the one holding the robot (nearest within o_p + 1 cell), else largest
    region_areas = [float(a) * res * res for a in shapely.area(np.array(parts, dtype=object))]
    primary = 0
    robot_region = None
    if options.robot is not None:
        rc = grid.world_to_cells(np.asarray(options.robot, dtype=float))[0]
        pt = shapely.Point(rc)
        dists = shapely.distance(np.array(parts, dtype=object), pt)
        k = int(np.argmin(dists))
        if dists[k] <= prm["safety_offset"] / res + 1.0:
            primary = robot_region = k
    timer.lap("output")
    total = (time.perf_counter() - t_start) * 1e3

    covered = float(sum(p.area for p in polytopes))
    eroded = float(sum(region_areas))
    timings = dict(timer.times)
    timings["total"] = total
    stats = {
        "free_area": n_free * res * res,
        "eroded_area": eroded,
        "covered_area": covered,
        "coverage_ratio": covered / eroded if eroded > 0 else 0.0,
        "n_polytopes": len(polytopes),
        "n_portals": len(portals),
        "n_regions": len(parts),
        "region_areas": region_areas,
        "robot_region": robot_region,
        "n_boundary_vertices": int(n_in),
        "n_dropped_obstacles": int(n_dropped),
        "n_portals_by_tolerance": int(n_tol),
        "n_vertices": int(len(coords)),
    }
    return PolytopeMap(
        polytopes=polytopes,
        portals=portals,
        primary_region=primary,
        frame_id=grid.frame_id,
        params=prm,
        timings_ms=timings,
        stats=stats,
    )
