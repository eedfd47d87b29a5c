"""Eroded free space of an occupancy grid: the free cells shrunk by the safety offset.

All geometry is in cell units (cell ``(row r, col c)`` covers ``[c, c+1] x [r, r+1]``); only
:func:`eroded_free_space` converts to metres in the map frame. The steps, each a timing key
of :attr:`~polytope_planner.maps.polytope_map.PolytopeMap.timings_ms`:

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
   (:func:`~polytope_planner.maps.ring_repair.make_valid_evenodd`): RDP can make a thin part
   of a ring cross itself, and one-cell walls are traced forth and back (zero width); those
   come out as lines, which are dilated on both sides like obstacles. Holes created in a
   workspace ring (obstacles pinched to the boundary at a one-cell neck) join the obstacles.
5. *offset*: workspace polygons shrunk and obstacles (polygons and lines) grown by
   ``r = o_p + 0.5 cell`` (shapely buffer). Mitre joins (default): the mitre corner lies
   outside the exact round offset, so the result is conservative; where GEOS bevels a mitre
   longer than ``MITRE_LIMIT`` offsets (corners sharper than ~23 deg), a square of half-side
   ``r`` around the corner is added to the obstacles. Round joins: the radius is divided by
   ``cos(pi / (4 quad_segs))`` so that the chords stay outside the exact arcs.
6. *difference*: the shrunk workspace minus the grown obstacles = the eroded free space. Its
   connected components are the regions.
7. *clean*: coordinates snapped to ``SNAP_CELLS``, nearly collinear vertices (within
   ``COLLINEAR_TOL_CELLS``) removed, regions smaller than ``min_region_area`` dropped, the
   rest numbered by decreasing area.

Safety: with RDP tolerances ``eps`` (cells), every point of the eroded free space has
clearance at least ``o_p - eps - 0.21 cell`` from the obstacle cell squares (0.21 >
sqrt(2)/2 - 1/2, the worst case of a 45-degree staircase wall, plus the snapping); along
axis-aligned walls the offset is exact. With respect to the erosion computed on the grid, the
losses are the RDP tolerance, half a cell at diagonal contacts of obstacle cells, and (mitre
joins) the mitre corners at convex obstacle corners.
"""

import math
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import cv2
import numpy as np
import shapely

from ..errors import NoFreeSpaceError, OffsetTooLargeError
from ..options import MapBuildOptions
from ..timing import Stopwatch
from . import geos_threads
from .gridmap import GridMap
from .parts import explode
from .parts import rings as get_rings
from .ring_repair import make_valid_evenodd

__all__ = [
    "COLLINEAR_TOL_CELLS",
    "MITRE_LIMIT",
    "SNAP_CELLS",
    "CellFreeSpace",
    "eroded_free_space",
    "eroded_regions",
]

#: GEOS mitre limit (a mitre longer than this many offsets is bevelled)
MITRE_LIMIT = 5.0

#: vertices closer than this (cells) to the line of their neighbours are removed
COLLINEAR_TOL_CELLS = 1e-4

#: the eroded free space is snapped to a grid of this size (cells) before the partition
SNAP_CELLS = 1e-5

#: obstacle corners sharper than this (degrees) get a square of half-side r (mitre joins)
SHARP_CORNER_DEG = 30.0

#: below this many polygons a plain union_all is cheaper than grouping them first
SUBSET_UNION_MIN = 8


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of the graph on ``n`` nodes with edges ``a[k] - b[k]``: each
    node's label is the smallest node of its component (min-label propagation with pointer
    jumping; a few rounds of array calls, cheaper than scipy's csgraph on small graphs)."""
    label = np.arange(n)
    while True:
        old = label
        label = label.copy()
        np.minimum.at(label, a, old[b])
        np.minimum.at(label, b, old[a])
        label = label[label]
        if np.array_equal(label, old):
            return label


def disjoint_subset_union(geoms: np.ndarray):
    """Union of polygons that fall into many mutually disjoint groups (grown obstacles): each
    group of overlapping envelopes is united on its own, and the groups are put together
    without an overlay (their envelopes are disjoint). What GEOS >= 3.12's
    ``disjoint_subset_union_all`` does, for shapely < 2.1 (Python 3.8)."""
    n = len(geoms)
    if n < SUBSET_UNION_MIN:
        return shapely.union_all(geoms)
    a, b = shapely.STRtree(geoms).query(geoms)
    label = _components(n, a, b)
    order = np.argsort(label, kind="stable")
    groups = np.split(order, np.nonzero(np.diff(label[order]))[0] + 1)
    united = [geoms[g[0]] if len(g) == 1 else shapely.union_all(geoms[g]) for g in groups]
    parts, _ = explode(np.array(united, dtype=object))
    return shapely.multipolygons(parts[shapely.get_type_id(parts) == 3])


#: union of the grown obstacles: shapely >= 2.1's own, else :func:`disjoint_subset_union`
_union = getattr(shapely, "disjoint_subset_union_all", disjoint_subset_union)


def threaded_union(geoms: np.ndarray, threads: Optional[int] = None):
    """The union of polygons (grown obstacles) as :data:`_union` makes it, in ``threads``
    threads: the groups of overlapping envelopes (mutually disjoint, as in
    :func:`disjoint_subset_union`) in bins of about equal numbers of vertices, each bin
    united by :data:`_union`, and the bins' polygons put together without an overlay. One
    call below ``PARALLEL_MIN_VERTICES`` vertices or with one thread (default
    :data:`~polytope_planner.maps.geos_threads.GEOS_THREADS`)."""
    threads = geos_threads.GEOS_THREADS if threads is None else threads
    n = len(geoms)
    cost = shapely.get_num_coordinates(geoms)
    if threads <= 1 or n < SUBSET_UNION_MIN or int(cost.sum()) < geos_threads.PARALLEL_MIN_VERTICES:
        return _union(geoms)
    a, b = shapely.STRtree(geoms).query(geoms)
    label = _components(n, a, b)
    roots, group = np.unique(label, return_inverse=True)
    group = group.ravel()
    bin_of = np.zeros(len(roots), dtype=np.int64)
    for k, g in enumerate(geos_threads.balanced_bins(np.bincount(group, weights=cost), threads)):
        bin_of[g] = k
    member = bin_of[group]
    bins = [np.nonzero(member == k)[0] for k in range(int(member.max()) + 1)]
    united = geos_threads.map_threads(lambda g: _union(geoms[g]), bins, threads)
    parts, _ = explode(np.array(united, dtype=object))
    return shapely.multipolygons(parts[shapely.get_type_id(parts) == 3])


#: padded pixel index -> cell-unit coordinates of the cell centre
_CENTRE = np.array([-0.5, -0.5])
#: a single obstacle cell becomes this tiny segment (square caps make it a square)
_TINY = np.array([[0.0, 0.0], [1e-9, 0.0]])


class CellFreeSpace(NamedTuple):
    """The eroded free space of a grid, in cell units.

    Attributes
    ----------
    regions : numpy.ndarray of shapely Polygon
        One polygon (with holes) per connected region, by decreasing area; never empty.
    n_free_cells : int
        Free cells of the grid (unknown cells counted as the options say).
    n_dropped_obstacles : int
        Obstacle components ignored for being smaller than ``min_obstacle_area``.
    n_boundary_vertices : int
        Vertices of the simplified contours (workspace rings, obstacle rings and lines).
    """

    regions: np.ndarray
    n_free_cells: int
    n_dropped_obstacles: int
    n_boundary_vertices: int


class _CellParams(NamedTuple):
    """The build options that the free space uses, lengths in cells."""

    radius: float  # o_p + 0.5: the contours run through the obstacle cell centres
    rdp_outer: float
    rdp_inner: float
    min_obstacle_cells: float
    min_region_cells: float
    join_style: str
    quad_segs: int
    unknown_as_obstacle: bool


def _cell_params(prm: Dict) -> _CellParams:
    """:class:`_CellParams` of resolved options (:meth:`MapBuildOptions.resolved`)."""
    res = prm["resolution"]
    return _CellParams(
        radius=prm["safety_offset"] / res + 0.5,
        rdp_outer=prm["rdp_outer"] / res,
        rdp_inner=prm["rdp_inner"] / res,
        min_obstacle_cells=prm["min_obstacle_area"] / (res * res),
        min_region_cells=prm["min_region_area"] / (res * res),
        join_style=prm["join_style"],
        quad_segs=prm["quad_segs"],
        unknown_as_obstacle=prm["unknown_as_obstacle"],
    )


# ---------------------------------------------------------------------- threshold, contours
def _threshold(grid: GridMap, unknown_as_obstacle: bool) -> Tuple[np.ndarray, int]:
    """The obstacle mask padded with one ring of obstacle cells (uint8), and the number of
    free cells; :class:`NoFreeSpaceError` when there is none."""
    obst = grid.obstacle_mask(unknown_as_obstacle)
    n_free = int(obst.size - np.count_nonzero(obst))
    if n_free == 0:
        why = " (unknown counted as obstacle)" if unknown_as_obstacle and grid.unknown.any() else ""
        raise NoFreeSpaceError(
            "the grid (%d x %d cells) has no free cell%s" % (grid.width, grid.height, why)
        )
    padded = np.ones((obst.shape[0] + 2, obst.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = obst
    return padded, n_free


class _ContourTree(NamedTuple):
    contours: Sequence[np.ndarray]  # (k, 1, 2) int pixel coordinates of the padded mask
    parent: np.ndarray  # index of the enclosing contour, -1 at the top
    depth: np.ndarray  # 0 at the top: even = obstacle boundary, odd = free-region boundary


def _contour_depths(parent: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(parent), dtype=np.int64)
    p = parent.copy()
    while True:
        has = p >= 0
        if not has.any():
            return depth
        depth[has] += 1
        p[has] = parent[p[has]]


def _contour_tree(padded: np.ndarray) -> _ContourTree:
    contours, hierarchy = cv2.findContours(padded, cv2.RETR_TREE, cv2.CHAIN_APPROX_SIMPLE)
    parent = hierarchy[0][:, 3].astype(np.int64) if hierarchy is not None else np.zeros(0, int)
    return _ContourTree(contours, parent, _contour_depths(parent))


# ---------------------------------------------------------------------- rdp
def _cells_enclosed(contour) -> float:
    """Number of cells enclosed by a contour through cell centres (Pick's theorem: area +
    half the boundary lattice points + 1), e.g. 1 for a single cell."""
    c = contour.reshape(-1, 2).astype(np.int64)
    steps = np.abs(np.roll(c, -1, axis=0) - c).max(axis=1).sum() if len(c) > 1 else 0
    area = cv2.contourArea(contour) if len(c) >= 3 else 0.0
    return area + 0.5 * float(steps) + 1.0


def _candidate_shells(tree: _ContourTree, radius: float) -> Dict[int, List[int]]:
    """Odd-depth contours whose bounding box survives the erosion by ``radius``, each with
    its child contours (the obstacles inside it), in contour order."""
    children: Dict[int, List[int]] = {}
    for k in np.nonzero(tree.depth % 2 == 1)[0].tolist():
        x, y, w, h = cv2.boundingRect(tree.contours[k])
        if w - 1 > 2 * radius and h - 1 > 2 * radius:
            children[k] = []
    for k in np.nonzero((tree.depth % 2 == 0) & (tree.depth > 0))[0].tolist():
        pk = int(tree.parent[k])
        if pk in children:
            children[pk].append(k)
    return children


class _Rings(NamedTuple):
    """Simplified contours; the index of a shell is the id of its candidate region."""

    shells: List[np.ndarray]  # workspace rings (k, 2), padded pixel coordinates
    obstacles: List[np.ndarray]  # obstacle rings with >= 3 vertices, padded pixel coordinates
    obstacle_region: List[int]
    lines: List[Tuple[np.ndarray, int]]  # (points (k, 2) in cells, region): 1-2 point contours
    n_dropped: int

    @property
    def n_vertices(self) -> int:
        n = sum(len(x) for x in self.shells) + sum(len(x) for x in self.obstacles)
        return n + sum(len(x) for x, _ in self.lines)


def _simplified_rings(tree: _ContourTree, cp: _CellParams) -> _Rings:
    """RDP of the candidate regions' workspace rings and of their obstacles; obstacles below
    ``min_obstacle_cells`` dropped, contours of one or two points kept as lines."""
    shells: List[np.ndarray] = []
    obstacles: List[np.ndarray] = []
    obstacle_region: List[int] = []
    lines: List[Tuple[np.ndarray, int]] = []
    n_dropped = 0
    for k, kids in _candidate_shells(tree, cp.radius).items():
        sh = cv2.approxPolyDP(tree.contours[k], cp.rdp_outer, True).reshape(-1, 2)
        if len(sh) < 3:
            continue
        reg = len(shells)
        shells.append(sh)
        for j in kids:
            c = tree.contours[j]
            if cp.min_obstacle_cells > 0 and _cells_enclosed(c) < cp.min_obstacle_cells:
                n_dropped += 1
                continue
            if len(c) >= 3:
                hj = cv2.approxPolyDP(c, cp.rdp_inner, True).reshape(-1, 2)
            else:
                hj = c.reshape(-1, 2)
            if len(hj) >= 3:
                obstacles.append(hj)
                obstacle_region.append(reg)
            elif len(hj) == 2:
                lines.append((hj + _CENTRE, reg))
            else:  # a single obstacle cell: a tiny segment, square caps
                lines.append((hj + _CENTRE + _TINY, reg))
    return _Rings(shells, obstacles, obstacle_region, lines, n_dropped)


# ---------------------------------------------------------------------- polygons
class _Outline(NamedTuple):
    """Valid polygons and lines before the offset (cell units), each with its region."""

    workspace: np.ndarray  # polygons with free space inside, no holes
    workspace_region: np.ndarray
    obstacles: np.ndarray  # polygons with obstacle inside
    obstacle_region: np.ndarray
    lines: np.ndarray  # zero-width obstacles, dilated on both sides
    line_region: np.ndarray
    n_regions: int


def _valid_ring_polygons(rings: _Rings) -> Tuple[np.ndarray, np.ndarray]:
    """One polygon per ring (shells first, then obstacles), each invalid one made valid on
    its own by the even-odd rule; and the region of each ring.

    Rings of different obstacle components are at least sqrt(2) cells apart, so with
    tolerances below ~0.7 cell they never cross and each ring can be repaired alone.
    """
    rings_all = rings.shells + rings.obstacles
    n_reg = len(rings.shells)
    ring_reg = np.concatenate([np.arange(n_reg), rings.obstacle_region]).astype(np.int64)
    lens = np.array([len(r) for r in rings_all], dtype=np.int64)
    pts = np.concatenate(rings_all).astype(float) + _CENTRE
    ring_id = np.repeat(np.arange(len(rings_all)), lens)
    polys = shapely.polygons(shapely.linearrings(pts, indices=ring_id))
    bad = np.nonzero(~shapely.is_valid(polys))[0]
    if len(bad):
        try:
            polys[bad] = make_valid_evenodd(polys[bad])
        except shapely.errors.GEOSException:  # noding failed (never seen): GEOS's own repair
            polys[bad] = shapely.make_valid(polys[bad])  # the "linework" method
    return polys, ring_reg


def _sharp_corners(sh_parts, sh_reg, ob_parts, ob_reg, max_angle_deg: float = SHARP_CORNER_DEG):
    """Sharp convex corners of the obstacles (angle < ``max_angle_deg``), with their region.

    GEOS replaces a mitre longer than ``mitre_limit * r`` by a bevel through the offset end
    points, which cuts into the exact round offset near the corner; a square of half-side r
    around each such corner (a point buffered with square caps) restores a conservative
    offset. ``sh_parts`` have free space inside their exterior ring, ``ob_parts`` obstacle.
    Returns the corners (k, 2) and their regions (k,).
    """
    geoms = np.concatenate([sh_parts, ob_parts])
    if len(geoms) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    regs = np.concatenate([sh_reg, ob_reg]).astype(np.int64)
    obstacle_inside = np.concatenate([np.zeros(len(sh_parts), bool), np.ones(len(ob_parts), bool)])
    rings, owner = get_rings(geoms)
    first = np.concatenate(([True], owner[1:] != owner[:-1]))  # exterior rings come first
    inside = np.where(first, obstacle_inside[owner], ~obstacle_inside[owner])
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    # drop the closing vertex of each ring
    last = np.concatenate((rid[1:] != rid[:-1], [True]))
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


def _holes_to_obstacles(sh_parts, sh_reg, ob_parts, ob_reg):
    """Holes of the workspace parts (obstacles pinched to the outer boundary at a one-cell
    neck) moved to the obstacles: GEOS offsets a polygon with many holes much more slowly
    than its exterior alone. Returns ``(sh_parts, sh_reg, ob_parts, ob_reg)``."""
    n_holes = shapely.get_num_interior_rings(sh_parts)
    if not n_holes.any():
        return sh_parts, sh_reg, ob_parts, ob_reg
    hole_rings, hole_src = get_rings(sh_parts[n_holes > 0])
    is_ext = np.concatenate(([True], hole_src[1:] != hole_src[:-1]))
    hole_polys = shapely.polygons(hole_rings[~is_ext])
    hole_reg = sh_reg[n_holes > 0][hole_src[~is_ext]]
    ob_parts = np.concatenate([ob_parts, hole_polys])
    ob_reg = np.concatenate([ob_reg, hole_reg]).astype(np.int64)
    return shapely.polygons(shapely.get_exterior_ring(sh_parts)), sh_reg, ob_parts, ob_reg


def _outline(rings: _Rings, cp: _CellParams) -> _Outline:
    """The rings as valid workspace polygons, obstacle polygons and zero-width lines (plus,
    for mitre joins, a tiny segment at each sharp obstacle corner)."""
    n_reg = len(rings.shells)
    polys, ring_reg = _valid_ring_polygons(rings)
    parts, src = explode(polys)
    tid = shapely.get_type_id(parts)
    is_poly = tid == 3
    is_line = (tid == 1) | (tid == 2)
    is_shell = src < n_reg
    sh_parts, sh_reg = parts[is_poly & is_shell], ring_reg[src[is_poly & is_shell]]
    ob_parts, ob_reg = parts[is_poly & ~is_shell], ring_reg[src[is_poly & ~is_shell]]
    line_parts, line_reg = parts[is_line], ring_reg[src[is_line]]
    if rings.lines:
        ex = shapely.linestrings(
            np.concatenate([x for x, _ in rings.lines]),
            indices=np.repeat(np.arange(len(rings.lines)), [len(x) for x, _ in rings.lines]),
        )
        line_parts = np.concatenate([line_parts, ex])
        line_reg = np.concatenate([line_reg, [rg for _, rg in rings.lines]]).astype(np.int64)
    if cp.join_style != "round":
        sq, sq_reg = _sharp_corners(sh_parts, sh_reg, ob_parts, ob_reg)
        if len(sq):
            line_parts = np.concatenate(
                [line_parts, shapely.linestrings(np.stack([sq, sq + _TINY[1]], axis=1))]
            )
            line_reg = np.concatenate([line_reg, sq_reg])
    sh_parts, sh_reg, ob_parts, ob_reg = _holes_to_obstacles(sh_parts, sh_reg, ob_parts, ob_reg)
    return _Outline(sh_parts, sh_reg, ob_parts, ob_reg, line_parts, line_reg, n_reg)


# ---------------------------------------------------------------------- offset, difference
def _buffer_style(cp: _CellParams) -> Tuple[float, Dict]:
    """The buffer distance and the keyword arguments of ``shapely.buffer`` for the offset."""
    if cp.join_style == "round":
        q = cp.quad_segs
        radius = cp.radius / math.cos(math.pi / (4.0 * q))
        return radius, dict(quad_segs=q, join_style="round", cap_style="square")
    return cp.radius, dict(join_style="mitre", cap_style="square", mitre_limit=MITRE_LIMIT)


class _Offset(NamedTuple):
    shrunk: np.ndarray  # workspace polygons shrunk by r
    grown: np.ndarray  # obstacle polygons grown by r
    band: np.ndarray  # per region: its lines dilated by r (one geometry) or None


def _offset(outline: _Outline, cp: _CellParams) -> _Offset:
    radius, kw = _buffer_style(cp)
    shrunk = shapely.buffer(outline.workspace, -radius, **kw)
    grown = shapely.buffer(outline.obstacles, radius, **kw)
    band = np.full(outline.n_regions, None, dtype=object)
    if len(outline.lines):
        # the lines of a region are buffered in one call (GEOS unites them on the way, which
        # is much cheaper than buffering them one by one and uniting afterwards)
        lregs, linv = np.unique(outline.line_region, return_inverse=True)
        lorder = np.argsort(linv, kind="stable")
        multi = shapely.multilinestrings(outline.lines[lorder], indices=linv[lorder])
        band[lregs] = shapely.buffer(multi, radius, **kw)
    return _Offset(shrunk, grown, band)


def _difference(outline: _Outline, off: _Offset) -> np.ndarray:
    """Shrunk workspace minus grown obstacles and bands of the same region: the polygons of
    the eroded free space.

    The obstacles are united per workspace part (only those that reach into it) and
    subtracted; the band of the region (one geometry) is subtracted after that, which is
    cheaper than uniting it with the rest.
    """
    shrunk, grown = off.shrunk, off.grown
    sh_reg = outline.workspace_region
    eroded = subtract_owned(shrunk, sh_reg, grown, outline.obstacle_region)
    band = off.band[sh_reg]
    sel = np.nonzero(shapely.is_geometry(band) & ~shapely.is_empty(eroded))[0]
    if len(sel):
        eroded[sel] = shapely.difference(eroded[sel], band[sel])
    out, _ = explode(eroded)
    return out[shapely.get_type_id(out) == 3]  # polygons only


# ---------------------------------------------------------------------- clean
def _clean(parts: np.ndarray, min_region_cells: float) -> np.ndarray:
    """Regions snapped to ``SNAP_CELLS``, without nearly collinear vertices, at least
    ``min_region_cells`` in area, sorted by decreasing area (possibly none)."""
    if len(parts) == 0:
        return parts
    # snap to a fine grid (merges vertices closer than that, e.g. where a hole nearly
    # touches the outer ring), then drop nearly collinear vertices
    try:
        snapped = shapely.remove_repeated_points(
            shapely.set_precision(parts, SNAP_CELLS, mode="pointwise")
        )
        # plain Douglas-Peucker (a tenth of the topology-preserving one's cost); where it
        # or the snapping broke the topology, snap with repair and preserve the topology
        simple = shapely.simplify(snapped, COLLINEAR_TOL_CELLS, preserve_topology=False)
        bad = ~shapely.is_valid(simple)
    except shapely.errors.GEOSException:  # a ring collapsed: snap with topology repair
        simple = parts.copy()
        bad = np.ones(len(parts), dtype=bool)
    if bad.any():
        simple[bad] = shapely.simplify(
            shapely.set_precision(parts[bad], SNAP_CELLS),
            COLLINEAR_TOL_CELLS,
            preserve_topology=True,
        )
    parts = simple
    parts, _ = explode(parts)
    parts = parts[shapely.get_type_id(parts) == 3]
    areas = shapely.area(parts)
    keep = areas >= max(min_region_cells, 1e-9)
    parts, areas = parts[keep], areas[keep]
    return parts[np.argsort(-areas, kind="stable")]


# ---------------------------------------------------------------------- entry points
def eroded_regions(
    grid: GridMap, options: MapBuildOptions, watch: Optional[Stopwatch] = None
) -> CellFreeSpace:
    """The eroded free space of ``grid`` in cell units, one polygon per region.

    Parameters
    ----------
    grid : GridMap
    options : MapBuildOptions
    watch : Stopwatch, optional
        Receives the laps ``threshold``, ``contours``, ``rdp``, ``polygons``, ``offset``,
        ``difference`` and ``clean``.

    Raises
    ------
    NoFreeSpaceError
        The grid has no free cell.
    OffsetTooLargeError
        The safety offset leaves no region of at least ``min_region_area``.
    """
    watch = Stopwatch() if watch is None else watch
    prm = options.resolved(grid.resolution)
    cp = _cell_params(prm)
    padded, n_free = _threshold(grid, cp.unknown_as_obstacle)
    watch.lap("threshold")
    tree = _contour_tree(padded)
    watch.lap("contours")
    rings = _simplified_rings(tree, cp)
    watch.lap("rdp")
    regions = np.zeros(0, dtype=object)
    if rings.shells:
        outline = _outline(rings, cp)
        watch.lap("polygons")
        off = _offset(outline, cp)
        watch.lap("offset")
        regions = _difference(outline, off)
        watch.lap("difference")
        regions = _clean(regions, cp.min_region_cells)
    watch.lap("clean")
    if len(regions) == 0:
        raise no_region_error(prm, grid, n_free)
    return CellFreeSpace(regions, n_free, rings.n_dropped, rings.n_vertices)


def subtract_owned(shells, shell_owner, cuts, cut_owner):
    """Each of ``shells`` minus the union of the ``cuts`` that intersect it and have the
    same owner (``shell_owner[i] == cut_owner[j]``); a copy, the shells without a cut as
    they are."""
    out = shells.copy()
    if len(cuts) and len(shells):
        tree = shapely.STRtree(cuts)
        si, ci = tree.query(shells, predicate="intersects")
        same = np.asarray(cut_owner)[ci] == np.asarray(shell_owner)[si]
        si, ci = si[same], ci[same]
        if len(si):
            order = np.argsort(si, kind="stable")
            si, ci = si[order], ci[order]
            brk = np.nonzero(np.concatenate(([True], si[1:] != si[:-1])))[0]
            hit = si[brk]
            united = [threaded_union(cuts[g]) for g in np.split(ci, brk[1:])]
            out[hit] = shapely.difference(shells[hit], np.array(united, dtype=object))
    return out


def no_region_error(prm: Dict, grid: GridMap, n_free: int) -> OffsetTooLargeError:
    """The error of a safety offset that leaves no region (``prm``: the resolved options);
    both free-space modes raise it."""
    return OffsetTooLargeError(
        "safety_offset %.4g m leaves no free region of at least %.4g m^2 "
        "(resolution %.4g m, %d free cells)"
        % (prm["safety_offset"], prm["min_region_area"], grid.resolution, n_free)
    )


def eroded_free_space(grid: GridMap, options: Optional[MapBuildOptions] = None) -> List:
    """The eroded free space in metres in the map frame (of either ``free_space`` option).

    Returns
    -------
    list of shapely Polygon
        One polygon (with holes) per region, indexed by region id: the same ids as the
        polytopes of :func:`~polytope_planner.maps.builder.build_polytope_map` with the same
        options, whose union it is.

    Raises
    ------
    NoFreeSpaceError, OffsetTooLargeError
        As :func:`eroded_regions`.
    """
    if options is None:
        options = MapBuildOptions()
    if options.free_space == "exact":
        from .exact_space import exact_regions  # (it builds on this module)

        free = exact_regions(grid, options)
    else:
        free = eroded_regions(grid, options)
    return [shapely.transform(p, grid.cells_to_world) for p in free.regions]
