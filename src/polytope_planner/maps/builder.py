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
   boundaries and ``rdp_inner`` for the obstacles. Obstacle components covering fewer cells
   than ``min_obstacle_area`` are dropped (default 0: none; a positive value ignores those
   cells, which is unsafe with respect to them).
4. *polygons*: each invalid ring is made valid on its own with the even-odd rule of the ring
   (:func:`_make_valid_evenodd`: noding, polygonising, the faces the ring winds around an odd
   number of times are kept): RDP can make a thin part of a ring cross itself, and one-cell
   walls are traced forth and back (zero width); those come out as lines, which are dilated
   on both sides like obstacles. Holes created in a workspace ring (obstacles pinched to the
   boundary at a one-cell neck) join the obstacles.
5. *offset*: workspace polygons shrunk and obstacles (polygons and lines) grown by
   ``o_p + 0.5 cell`` (shapely buffer). Mitre joins (default): the mitre corner lies outside
   the exact round offset, so the result is conservative; where GEOS bevels a mitre longer
   than ``MITRE_LIMIT`` offsets (corners sharper than ~23 deg), a square of half-side
   ``o_p + 0.5 cell`` around the corner is added to the obstacles. Round joins: the radius is
   divided by ``cos(pi / (4 quad_segs))`` so that the chords stay outside the exact arcs.
6. *difference*: the shrunk workspace minus the grown obstacles = the eroded free space. Its
   connected components are the regions, numbered by decreasing area.
7. *clean*: coordinates snapped to ``SNAP_CELLS``, nearly collinear vertices (within
   ``COLLINEAR_TOL_CELLS``) removed, regions smaller than ``min_region_area`` dropped.
8. *partition*: constrained Delaunay triangulation (Lawson flips) merged by Hertel-Mehlhorn
   with strictly convex merges only (:mod:`polytope_planner.maps.decomposition`): edge-to-edge, no
   T-junctions, no 180-degree vertex; slivers below ``MIN_PIECE_AREA_CELLS`` are dropped.
9. *adjacency*: interior edges hashed by their vertex-id pair (exact, the partition is
   edge-to-edge); edges that are neither shared nor on the boundary of the free space go to a
   tolerance-based check for partial overlaps (none on any map tried).

Safety: with RDP tolerances ``eps`` (cells), every polytope point has clearance at least
``o_p - eps - 0.21 cell`` from the obstacle cell squares (0.21 > sqrt(2)/2 - 1/2, the worst
case of a 45-degree staircase wall, plus the snapping); along axis-aligned walls the offset
is exact. Coverage: the polytopes tile the eroded free space exactly; with respect to the
erosion computed on the grid, the losses are the RDP tolerance, half a cell at diagonal
contacts of obstacle cells, and (mitre joins) the mitre corners at convex obstacle corners.
"""

import logging
import math
import time
from typing import Dict, List, Optional

import cv2
import numpy as np
import shapely

from ..errors import InvalidParameterError, NoFreeSpaceError, OffsetTooLargeError
from ..options import JOIN_STYLES, MapBuildOptions
from .decomposition import convex_partition
from .gridmap import GridMap
from .polytope_map import Polytope, PolytopeMap, Portal

__all__ = [
    "MapBuildOptions",
    "JOIN_STYLES",
    "build_polytope_map",
    "eroded_free_space",
]

LOG = logging.getLogger("polytope_planner")

#: union of polygons that fall into many mutually disjoint groups (grown obstacles):
#: shapely >= 2.1 (GEOS >= 3.12) unites each group of overlapping envelopes on its own
_union = getattr(shapely, "disjoint_subset_union_all", shapely.union_all)


def _coverage_union(faces):
    """Union of polygons that meet only along shared edges (a polygonised arrangement).

    GEOS's coverage union is exact and fast, but before GEOS 3.12 it rejects some valid
    coverages; the general union gives the same polygons there.
    """
    try:
        return shapely.coverage_union_all(faces)
    except shapely.errors.GEOSException:
        return shapely.union_all(faces)


#: pieces of the partition smaller than this (cells^2) are dropped as slivers
MIN_PIECE_AREA_CELLS = 1e-6

#: GEOS mitre limit (a mitre longer than this many offsets is bevelled)
MITRE_LIMIT = 5.0

#: vertices closer than this (cells) to the line of their neighbours are removed
COLLINEAR_TOL_CELLS = 1e-4

#: the eroded free space is snapped to a grid of this size (cells) before the partition
SNAP_CELLS = 1e-5


# ---------------------------------------------------------------------- free space
class _Timer:
    def __init__(self):
        self.t = time.perf_counter()
        self.times: Dict[str, float] = {}

    def lap(self, name):
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + (now - self.t) * 1e3
        self.t = now


def _cells_enclosed(contour) -> float:
    """Number of cells enclosed by a contour through cell centres (Pick's theorem: area +
    half the boundary lattice points + 1), e.g. 1 for a single cell."""
    c = contour.reshape(-1, 2).astype(np.int64)
    steps = np.abs(np.roll(c, -1, axis=0) - c).max(axis=1).sum() if len(c) > 1 else 0
    area = cv2.contourArea(contour) if len(c) >= 3 else 0.0
    return area + 0.5 * float(steps) + 1.0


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

    shells_xy = []  # per candidate region: the simplified workspace ring (k, 2), cells
    obst_xy = []  # simplified obstacle rings with >= 3 vertices ...
    obst_reg = []  # ... and their region
    extra = []  # (points (k, 2), region): lines dilated on both sides, square caps
    n_dropped = 0
    off = np.array([-0.5, -0.5])  # padded pixel index -> cell-unit coordinates of the centre
    tiny = np.array([[0.0, 0.0], [1e-9, 0.0]])
    for k in shells:
        sh = cv2.approxPolyDP(contours[k], eps_o, True).reshape(-1, 2)
        if len(sh) < 3:
            continue
        reg = len(shells_xy)
        shells_xy.append(sh)
        for j in children[k]:
            c = contours[j]
            if min_obst > 0 and _cells_enclosed(c) < min_obst:
                n_dropped += 1
                continue
            if len(c) >= 3:
                hj = cv2.approxPolyDP(c, eps_i, True).reshape(-1, 2)
            else:
                hj = c.reshape(-1, 2)
            if len(hj) >= 3:
                obst_xy.append(hj)
                obst_reg.append(reg)
            elif len(hj) == 2:
                extra.append((hj + off, reg))
            else:  # a single obstacle cell: a tiny segment, square caps
                extra.append((hj + off + tiny, reg))
    n_in_vertices = sum(len(x) for x in shells_xy) + sum(len(x) for x in obst_xy)
    n_in_vertices += sum(len(x) for x, _ in extra)
    timer.lap("rdp")
    if not shells_xy:
        return [], n_free, n_dropped, n_in_vertices
    n_reg = len(shells_xy)

    # Every ring is made valid on its own with the even-odd rule: RDP may make a
    # thin part cross itself, and zero-width parts (one-cell walls traced forth and back)
    # come out as lines, dilated on both sides below. Rings of different obstacle components
    # are at least sqrt(2) cells apart, so with tolerances below ~0.7 cell they never cross.
    rings_all = shells_xy + obst_xy
    ring_reg = np.concatenate([np.arange(n_reg), obst_reg]).astype(np.int64)
    lens = np.array([len(r) for r in rings_all], dtype=np.int64)
    pts = np.concatenate(rings_all).astype(float) + off
    ring_id = np.repeat(np.arange(len(rings_all)), lens)
    polys = shapely.polygons(shapely.linearrings(pts, indices=ring_id))
    bad = np.nonzero(~shapely.is_valid(polys))[0]
    if len(bad):
        try:
            polys[bad] = _make_valid_evenodd(polys[bad])
        except shapely.errors.GEOSException:  # noding failed (never seen): GEOS's own repair
            polys[bad] = shapely.make_valid(polys[bad])  # the "linework" method
    parts, src = _explode(polys)
    tid = shapely.get_type_id(parts)
    is_poly = tid == 3
    is_line = (tid == 1) | (tid == 2)
    is_shell = src < n_reg
    sh_parts, sh_reg = parts[is_poly & is_shell], ring_reg[src[is_poly & is_shell]]
    ob_parts, ob_reg = parts[is_poly & ~is_shell], ring_reg[src[is_poly & ~is_shell]]
    line_parts, line_reg = parts[is_line], ring_reg[src[is_line]]
    if extra:
        ex = shapely.linestrings(
            np.concatenate([x for x, _ in extra]),
            indices=np.repeat(np.arange(len(extra)), [len(x) for x, _ in extra]),
        )
        line_parts = np.concatenate([line_parts, ex])
        line_reg = np.concatenate([line_reg, [rg for _, rg in extra]]).astype(np.int64)
    if prm["join_style"] == "round":
        q = prm["quad_segs"]
        radius = r_cells / math.cos(math.pi / (4.0 * q))
        kw = dict(quad_segs=q, join_style="round", cap_style="square")
    else:
        radius = r_cells
        kw = dict(join_style="mitre", cap_style="square", mitre_limit=MITRE_LIMIT)
        sq, sq_reg = _sharp_corners(sh_parts, sh_reg, ob_parts, ob_reg)
        if len(sq):
            line_parts = np.concatenate(
                [line_parts, shapely.linestrings(np.stack([sq, sq + tiny[1]], axis=1))]
            )
            line_reg = np.concatenate([line_reg, sq_reg])
    # Holes of the workspace parts (obstacles pinched to the outer boundary at a one-cell
    # neck) are grown with the other obstacles: GEOS offsets a polygon with many holes much
    # more slowly than its exterior alone.
    n_holes = shapely.get_num_interior_rings(sh_parts)
    if n_holes.any():
        hole_rings, hole_src = shapely.get_rings(sh_parts[n_holes > 0], return_index=True)
        is_ext = np.r_[True, hole_src[1:] != hole_src[:-1]]
        hole_polys = shapely.polygons(hole_rings[~is_ext])
        hole_reg = sh_reg[n_holes > 0][hole_src[~is_ext]]
        ob_parts = np.concatenate([ob_parts, hole_polys])
        ob_reg = np.concatenate([ob_reg, hole_reg]).astype(np.int64)
        sh_parts = shapely.polygons(shapely.get_exterior_ring(sh_parts))
    timer.lap("polygons")

    shrunk = shapely.buffer(sh_parts, -radius, **kw)  # workspace shrunk by r
    grown = shapely.buffer(ob_parts, radius, **kw)  # obstacles grown by r
    grown_reg = ob_reg
    if len(line_parts):
        # the lines of a region are buffered in one call (GEOS unites them on the way, which
        # is much cheaper than buffering them one by one and uniting afterwards)
        lregs, linv = np.unique(line_reg, return_inverse=True)
        lorder = np.argsort(linv, kind="stable")
        multi = shapely.multilinestrings(line_parts[lorder], indices=linv[lorder])
        bands = shapely.buffer(multi, radius, **kw)
        band_of_reg = np.full(n_reg, None, dtype=object)
        band_of_reg[lregs] = bands
    else:
        band_of_reg = np.full(n_reg, None, dtype=object)
    timer.lap("offset")

    # obstacles united per workspace part (only those that reach into it) and subtracted;
    # the dilated lines of the region (one geometry) are subtracted after that (cheaper than
    # uniting them with the rest)
    eroded = shrunk.copy()
    if len(grown) and len(shrunk):
        tree = shapely.STRtree(grown)
        si, gi = tree.query(shrunk, predicate="intersects")
        same = grown_reg[gi] == sh_reg[si]
        si, gi = si[same], gi[same]
        if len(si):
            order = np.argsort(si, kind="stable")
            si, gi = si[order], gi[order]
            cuts = np.nonzero(np.r_[True, si[1:] != si[:-1]])[0]
            parts_idx = si[cuts]
            obst = [_union(grown[g]) for g in np.split(gi, cuts[1:])]
            eroded[parts_idx] = shapely.difference(shrunk[parts_idx], np.array(obst, dtype=object))
    band = band_of_reg[sh_reg]
    sel = np.nonzero(shapely.is_geometry(band) & ~shapely.is_empty(eroded))[0]
    if len(sel):
        eroded[sel] = shapely.difference(eroded[sel], band[sel])
    timer.lap("difference")
    out, _ = _explode(eroded)
    out = out[shapely.get_type_id(out) == 3]  # polygons only
    return list(out), n_free, n_dropped, n_in_vertices


def _ring_parity(ring_xy: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Even-odd rule: True where the point (px, py) is inside the closed ring ``ring_xy``
    ((k, 2), first vertex repeated last), by counting the crossings of the ray to +x."""
    a, b = ring_xy[:-1], ring_xy[1:]
    ylo = np.minimum(a[:, 1], b[:, 1])
    yhi = np.maximum(a[:, 1], b[:, 1])
    count = np.zeros(len(px), dtype=np.int64)
    step = max(1, 4_000_000 // max(len(a), 1))  # bound the (points x segments) mask
    for s in range(0, len(px), step):
        Y = py[s : s + step, None]
        pi, si = np.nonzero((ylo <= Y) & (Y < yhi))  # segments spanning the ray's height
        pi += s
        a_, b_ = a[si], b[si]
        xi = a_[:, 0] + (py[pi] - a_[:, 1]) * (b_[:, 0] - a_[:, 0]) / (b_[:, 1] - a_[:, 1])
        count += np.bincount(pi[px[pi] < xi], minlength=len(px))
    return count % 2 == 1


def _make_valid_evenodd(polys) -> np.ndarray:
    """Single-ring polygons made valid with the even-odd rule of the ring.

    Like ``shapely.make_valid(method="linework")`` (the same geometry on every shared and
    random map tried) but several times faster on long rings, and exact where a ring runs back
    along itself: GEOS dissolves such doubled edges before applying the even-odd rule, which
    can keep a region the ring does not wind around (a notch closed by a doubled edge).

    Each ring is noded and polygonised; a face of the arrangement is kept when the ring winds
    around it an odd number of times (ray crossings at an interior point of the face), and the
    kept faces of a ring are united (an exact coverage union: no new vertex). Zero-width parts
    (face edges with faces of equal parity on both sides, the outside counting as even; cut
    edges and dangles) come out as lines. Returns one GeometryCollection of polygons and line
    strings per ring.
    """
    rings = shapely.get_exterior_ring(np.asarray(polys, dtype=object))
    noded = shapely.node(rings)
    face_sets, zero_width = [], []
    for nd in noded.tolist():
        faces, cuts, dangles, _ = shapely.polygonize_full(shapely.get_parts(nd))
        face_sets.append(faces)
        zero_width += [cuts, dangles]
    faces, fring = shapely.get_parts(np.array(face_sets, dtype=object), return_index=True)
    zw, zw_ring = shapely.get_parts(np.array(zero_width, dtype=object), return_index=True)
    out_geoms = [zw]
    out_ring = [zw_ring // 2]
    if len(faces):
        # parity of each face, tested at an interior point against its own ring
        ip = shapely.get_coordinates(shapely.point_on_surface(faces))
        rxy, rid = shapely.get_coordinates(rings, return_index=True)
        rcut = np.searchsorted(rid, np.arange(len(rings) + 1))
        fcut = np.searchsorted(fring, np.arange(len(rings) + 1))
        odd = np.zeros(len(faces), dtype=bool)
        for k in np.unique(fring).tolist():
            f0, f1 = fcut[k], fcut[k + 1]
            odd[f0:f1] = _ring_parity(rxy[rcut[k] : rcut[k + 1]], ip[f0:f1, 0], ip[f0:f1, 1])
        # the face edges as exact undirected segment keys (the faces of a ring share the noded
        # coordinates bit for bit); an edge is zero-width when the faces on its two sides
        # have the same parity
        frings, fid = shapely.get_rings(faces, return_index=True)
        xy, sid = shapely.get_coordinates(frings, return_index=True)
        same = sid[1:] == sid[:-1]
        p0, p1, f = xy[:-1][same], xy[1:][same], fid[sid[:-1][same]]
        swap = (p0[:, 0] > p1[:, 0]) | ((p0[:, 0] == p1[:, 0]) & (p0[:, 1] > p1[:, 1]))
        q0 = np.where(swap[:, None], p1, p0)
        q1 = np.where(swap[:, None], p0, p1)
        order = np.lexsort((q1[:, 1], q1[:, 0], q0[:, 1], q0[:, 0], fring[f]))
        k4 = np.column_stack([fring[f], q0, q1])[order]
        start = np.r_[True, (k4[1:] != k4[:-1]).any(axis=1)]
        grp = np.cumsum(start) - 1
        first = order[start]
        cnt = np.bincount(grp)
        n_odd = np.bincount(grp, weights=odd[f[order]])
        line = np.where(cnt >= 2, n_odd != 1, n_odd == 0)
        sel = first[line]
        out_geoms.append(shapely.linestrings(np.stack([q0[sel], q1[sel]], axis=1)))
        out_ring.append(fring[f[sel]])
        # kept faces, united per ring where a ring keeps more than one
        kept, kring = faces[odd], fring[odd]
        nk = np.bincount(kring, minlength=len(rings))
        single = nk[kring] == 1
        out_geoms.append(kept[single])
        out_ring.append(kring[single])
        for k in np.nonzero(nk > 1)[0].tolist():
            u = shapely.get_parts(_coverage_union(kept[kring == k]))
            out_geoms.append(u)
            out_ring.append(np.full(len(u), k))
    geoms = np.concatenate(out_geoms)
    gring = np.concatenate(out_ring).astype(np.int64)
    out = np.empty(len(rings), dtype=object)
    out[:] = shapely.GeometryCollection()  # a ring with nothing left
    if len(geoms):
        o = np.argsort(gring, kind="stable")
        have, idx = np.unique(gring[o], return_inverse=True)
        out[have] = shapely.geometrycollections(geoms[o], indices=idx.ravel())
    return out


def _sharp_corners(sh_parts, sh_reg, ob_parts, ob_reg, max_angle_deg: float = 30.0):
    """Sharp convex corners of the obstacles (angle < ``max_angle_deg``), with their region.

    GEOS replaces a mitre longer than ``mitre_limit * r`` by a bevel through the offset end
    points, which cuts into the exact round offset near the corner; a square of half-side r
    around each such corner (a point buffered with square caps) restores a conservative
    offset. ``sh_parts`` have free space inside their exterior ring, ``ob_parts`` obstacle.
    """
    geoms = np.concatenate([sh_parts, ob_parts])
    if len(geoms) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    regs = np.concatenate([sh_reg, ob_reg]).astype(np.int64)
    obstacle_inside = np.concatenate([np.zeros(len(sh_parts), bool), np.ones(len(ob_parts), bool)])
    rings, owner = shapely.get_rings(geoms, return_index=True)
    first = np.r_[True, owner[1:] != owner[:-1]]  # exterior rings come first
    inside = np.where(first, obstacle_inside[owner], ~obstacle_inside[owner])
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    # drop the closing vertex of each ring
    last = np.r_[rid[1:] != rid[:-1], True]
    xy, rid = xy[~last], rid[~last]
    lens = np.bincount(rid, minlength=len(rings))
    start = (np.cumsum(lens) - lens)[rid]
    loc = np.arange(len(xy)) - start
    ln = lens[rid]
    prev = xy[start + (loc - 1) % ln]
    nxt = xy[start + (loc + 1) % ln]
    e1 = xy - prev
    e2 = nxt - xy
    n12 = np.hypot(e1[:, 0], e1[:, 1]) * np.hypot(e2[:, 0], e2[:, 1])
    ok = n12 > 0
    cosang = np.einsum("ij,ij->i", e1, e2) / np.where(ok, n12, 1.0)
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    area2 = np.bincount(
        rid, weights=xy[:, 0] * nxt[:, 1] - nxt[:, 0] * xy[:, 1], minlength=len(rings)
    )
    left = np.sign(area2) * np.where(inside, 1.0, -1.0)  # +1: obstacle left of the ring
    sharp = ok & (cosang < -math.cos(math.radians(max_angle_deg)))
    sharp &= cross * left[rid] >= 0
    return xy[sharp], regs[owner[rid[sharp]]]


def _explode(geoms):
    """Single parts of an array of geometries, with the index of their source geometry."""
    parts, src = shapely.get_parts(np.asarray(geoms, dtype=object), return_index=True)
    while True:
        multi = shapely.get_type_id(parts) >= 4
        if not multi.any():
            return parts, src
        sub, si = shapely.get_parts(parts[multi], return_index=True)
        src = np.concatenate([src[~multi], src[multi][si]])
        parts = np.concatenate([parts[~multi], sub])


def _regions(grid: GridMap, opts: MapBuildOptions, prm: Dict, timer: _Timer):
    """Eroded free regions (cell units), sorted by decreasing area, cleaned for partition."""
    parts, n_free, n_dropped, n_in = _eroded_cells(grid, opts, prm, timer)
    res = grid.resolution
    min_area = prm["min_region_area"] / (res * res)
    if parts:
        parts = np.array(parts, dtype=object)
        # snap to a fine grid (merges vertices closer than that, e.g. where a hole nearly
        # touches the outer ring), then drop nearly collinear vertices
        try:
            snapped = shapely.remove_repeated_points(
                shapely.set_precision(parts, SNAP_CELLS, mode="pointwise")
            )
            bad = ~shapely.is_valid(snapped)
        except shapely.errors.GEOSException:  # a ring collapsed: snap with topology repair
            snapped = parts.copy()
            bad = np.ones(len(parts), dtype=bool)
        if bad.any():  # snapping broke the topology somewhere: repair those
            snapped[bad] = shapely.set_precision(parts[bad], SNAP_CELLS)
        parts = shapely.simplify(snapped, COLLINEAR_TOL_CELLS, preserve_topology=True)
        parts, _ = _explode(parts)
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


def eroded_free_space(grid: GridMap, options: Optional[MapBuildOptions] = None) -> List:
    """The eroded free space, in metres in the map frame: one shapely Polygon (with holes) per
    region, indexed by region id (the same ids as :func:`build_polytope_map`)."""
    if options is None:
        options = MapBuildOptions()
    prm = options.resolved(grid.resolution)
    parts, _, _, _ = _regions(grid, options, prm, _Timer())
    return [_to_world_geom(grid, p) for p in parts]


def _to_world_geom(grid: GridMap, geom):
    R = grid._rotation() * grid.resolution
    o = np.asarray(grid.origin[:2])
    return shapely.transform(geom, lambda xy: xy @ R.T + o)


# ---------------------------------------------------------------------- adjacency
class _Flat:
    """The pieces' vertex-id lists flattened: one row per edge ``u -> v``."""

    def __init__(self, pieces: List[List[int]]):
        self.counts = np.array([len(p) for p in pieces], dtype=np.int64)
        total = int(self.counts.sum())
        self.u = np.fromiter((v for p in pieces for v in p), dtype=np.int64, count=total)
        self.starts = np.cumsum(self.counts) - self.counts
        self.piece = np.repeat(np.arange(len(pieces)), self.counts)
        self.local = np.arange(total) - self.starts[self.piece]
        last = self.local + 1 == self.counts[self.piece]
        self.nxt = np.where(last, self.starts[self.piece], np.arange(total) + 1)
        self.v = self.u[self.nxt]


def _boundary_keys(parts, coords: np.ndarray) -> np.ndarray:
    """Sorted undirected edge keys (vertex-id pairs) of the rings of ``parts``; ``coords`` are
    the rows of :func:`numpy.unique` (lexicographically sorted) that hold every ring vertex."""
    rings, _ = shapely.get_rings(np.asarray(parts, dtype=object), return_index=True)
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    n = len(coords)
    # lexicographic search of each ring vertex among the sorted unique coordinates
    view = np.ascontiguousarray(coords).view([("x", float), ("y", float)]).ravel()
    q = np.ascontiguousarray(xy).view([("x", float), ("y", float)]).ravel()
    ids = np.searchsorted(view, q)
    ids = np.minimum(ids, n - 1)
    found = (coords[ids] == xy).all(axis=1)
    same = rid[1:] == rid[:-1]
    a, b = ids[:-1][same], ids[1:][same]
    ok = found[:-1][same] & found[1:][same]
    return np.unique(np.minimum(a, b)[ok] * n + np.maximum(a, b)[ok])


def _adjacency(flat: _Flat, coords: np.ndarray, tol: float, boundary=None):
    """Portals between pieces: exact edge hashing + tolerance-based partial overlaps.

    Returns ``(i, j, edge_i, edge_j, a, b, n_tol, n_unmatched)``: int arrays, the segment end
    points ``a``, ``b`` (k, 2) in the coordinates of ``coords`` (``a -> b`` along the edge of
    piece ``i``), the number of portals found by the tolerance check and the number of edges
    that are neither shared exactly nor on ``boundary`` (0 for an edge-to-edge partition).
    """
    n = len(coords)
    u, v, piece, local = flat.u, flat.v, flat.piece, flat.local
    key = np.minimum(u, v) * n + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    dup = np.nonzero(ks[1:] == ks[:-1])[0]
    e1, e2 = order[dup], order[dup + 1]
    keep = piece[e1] != piece[e2]
    e1, e2 = e1[keep], e2[keep]
    matched = np.zeros(len(u), dtype=bool)
    matched[e1] = True
    matched[e2] = True
    swap = piece[e1] > piece[e2]
    e1, e2 = np.where(swap, e2, e1), np.where(swap, e1, e2)
    pi, pj, ei, ej = piece[e1], piece[e2], local[e1], local[e2]
    A, B = coords[u[e1]], coords[v[e1]]

    # tolerance fallback: unmatched edges overlapping collinearly with positive length
    n_tol = 0
    cand = ~matched
    if boundary is not None and len(boundary):
        # edges on the boundary of the free space have no neighbour: skip them
        pos = np.minimum(np.searchsorted(boundary, key), len(boundary) - 1)
        cand &= boundary[pos] != key
    um = np.nonzero(cand)[0]
    if len(um) > 1:
        P0 = coords[u[um]]
        P1 = coords[v[um]]
        tree = shapely.STRtree(shapely.linestrings(np.stack([P0, P1], axis=1)))
        ia, ib = tree.query(tree.geometries, predicate="dwithin", distance=tol)
        sel = (ia < ib) & (piece[um[ia]] != piece[um[ib]])
        ia, ib = ia[sel], ib[sel]
        if len(ia):
            d = P1[ia] - P0[ia]
            L = np.hypot(d[:, 0], d[:, 1])
            dn = d / L[:, None]
            nrm = np.column_stack([-dn[:, 1], dn[:, 0]])
            q0 = P0[ib] - P0[ia]
            q1 = P1[ib] - P0[ia]
            off0 = np.abs(np.einsum("ij,ij->i", q0, nrm))
            off1 = np.abs(np.einsum("ij,ij->i", q1, nrm))
            t0 = np.einsum("ij,ij->i", q0, dn)
            t1 = np.einsum("ij,ij->i", q1, dn)
            lo = np.maximum(np.minimum(t0, t1), 0.0)
            hi = np.minimum(np.maximum(t0, t1), L)
            ok = np.nonzero((off0 <= tol) & (off1 <= tol) & (hi - lo > tol))[0]
            if len(ok):
                ea, eb = um[ia[ok]], um[ib[ok]]
                pa = P0[ia[ok]] + lo[ok, None] * dn[ok]
                pb = P0[ia[ok]] + hi[ok, None] * dn[ok]
                sw = piece[ea] > piece[eb]
                # keep a -> b along the edge of the lower-index piece
                ea2, eb2 = np.where(sw, eb, ea), np.where(sw, ea, eb)
                pa2, pb2 = np.where(sw[:, None], pb, pa), np.where(sw[:, None], pa, pb)
                pi = np.concatenate([pi, piece[ea2]])
                pj = np.concatenate([pj, piece[eb2]])
                ei = np.concatenate([ei, local[ea2]])
                ej = np.concatenate([ej, local[eb2]])
                A = np.concatenate([A, pa2])
                B = np.concatenate([B, pb2])
                n_tol = len(ok)
    return pi, pj, ei, ej, A, B, n_tol, len(um)


def _polytopes(flat: _Flat, world: np.ndarray, regions: np.ndarray) -> List[Polytope]:
    """Polytope objects with their unit-normal half-spaces, computed for all edges at once."""
    vx = world[flat.u]
    ed = world[flat.v] - vx
    nrm = np.column_stack([ed[:, 1], -ed[:, 0]])
    nrm /= np.hypot(nrm[:, 0], nrm[:, 1])[:, None]
    bb = np.einsum("ij,ij->i", nrm, vx)
    lo = flat.starts.tolist()
    hi = (flat.starts + flat.counts).tolist()
    return [
        Polytope(vertices=vx[a:b], A=nrm[a:b], b=bb[a:b], region=r)
        for a, b, r in zip(lo, hi, regions.tolist())
    ]


# ---------------------------------------------------------------------- main entry
def build_polytope_map(grid: GridMap, options: Optional[MapBuildOptions] = None) -> PolytopeMap:
    """Convex polytopes of the eroded free space of ``grid`` with their adjacency.

    Raises :class:`~polytope_planner.errors.NoFreeSpaceError` when the grid has no free cell
    and :class:`~polytope_planner.errors.OffsetTooLargeError` when the safety offset removes
    every free region.
    """
    if options is None:
        options = MapBuildOptions()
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

    # Drop slivers (area < MIN_PIECE_AREA_CELLS): triangles left between two rings of the free
    # space that nearly touch; a passage that thin is useless. Their edges count as boundary.
    flat = _Flat(pieces)
    bkeys = _boundary_keys(parts, coords) if len(coords) else None
    x0, y0 = coords[flat.u, 0], coords[flat.u, 1]
    x1, y1 = coords[flat.v, 0], coords[flat.v, 1]
    piece_area = 0.5 * np.bincount(flat.piece, weights=x0 * y1 - x1 * y0, minlength=len(pieces))
    sliver = piece_area < MIN_PIECE_AREA_CELLS
    covered = float(piece_area[~sliver].sum()) * res * res  # shoelace, as Polytope.area
    n_slivers = int(np.count_nonzero(sliver))
    if n_slivers:
        on = sliver[flat.piece]
        n = len(coords)
        extra_keys = np.minimum(flat.u[on], flat.v[on]) * n + np.maximum(flat.u[on], flat.v[on])
        bkeys = np.unique(np.concatenate([bkeys, extra_keys]))
        keep = np.nonzero(~sliver)[0]
        pieces = [pieces[k] for k in keep.tolist()]
        part_of = part_of[keep]
        flat = _Flat(pieces)
    pi, pj, ei, ej, PA, PB, n_tol, n_unmatched = _adjacency(flat, coords, tol=1e-6, boundary=bkeys)
    timer.lap("adjacency")

    world = grid.cells_to_world(coords)
    polytopes = _polytopes(flat, world, part_of)
    PA, PB = grid.cells_to_world(PA), grid.cells_to_world(PB)
    order = np.lexsort((pj, pi))
    portals = [
        Portal(int(pi[k]), int(pj[k]), PA[k], PB[k], int(ei[k]), int(ej[k])) for k in order.tolist()
    ]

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
        "n_dropped_slivers": n_slivers,
        "n_portals_by_tolerance": int(n_tol),
        "n_unmatched_interior_edges": int(n_unmatched),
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
