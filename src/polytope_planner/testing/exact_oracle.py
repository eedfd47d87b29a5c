"""Exact shortest paths with clearance on an occupancy grid: the reference of path optimality.

The obstacle set ``O`` is the union of the closed squares of the obstacle cells (occupied, plus
unknown ones by default) and everything outside the map's rectangle; the free space is
``F_r = {p : dist(p, O) >= r}`` with ``r`` the safety offset. :class:`ExactOracle` gives the
exact shortest path in ``F_r`` between two points, made of straight segments and circular arcs
of radius ``r``, or None when there is none.

Written independently of the package's geometry (no free space, decomposition, sequence or path
code): it reads the masks, resolution and origin of a :class:`~polytope_planner.maps.gridmap.
GridMap` and uses numpy, scipy and shapely only.

Method (cell units inside, ``r_cells = r / resolution``): the boundary of ``F_r`` consists of
straight offsets of cell edges and arcs of radius ``r`` around the *convex corners* of ``O``
(grid vertices with exactly one obstacle cell among the four around them). A shortest path
bends only along such arcs, so it is a chain of tangent segments (corner circle to corner
circle, start/goal to circle, start to goal) and arcs between tangent points. Each arc lies in
the 90 degree *window* of its corner (the quadrant facing away from the obstacle cell): every
other point of the circle is closer than ``r`` to that cell. A diagonal pinch (two obstacle
cells touching at a vertex) is a convex corner of both cells, but each cell's window is the
other cell, so no point of either circle is free there: such vertices carry no arc.

The tangent graph (tens of millions of window-valid tangents on the larger shared maps) is
searched lazily by A* with partial expansion: a node is a tangent point (an arrival on a corner
circle in one winding direction); its successors are the tangents that leave the circle inside
the window, after the arrival point in the winding direction, sorted by
``f = g + |arrival - goal|`` (admissible and consistent), and they are tested in batches in
that order only as far as the search needs them (the node goes back into the queue with the
``f`` of its next untested successor). An arrival is skipped when an earlier expanded arrival
on the same circle reaches it along a free arc at no greater cost. A segment is usable when its
exact distance to every obstacle square is ``>= r - TOL`` (``TOL = 1e-9`` cells): a sampled
pre-filter rejects it when one sample is provably closer than that (exact distance to the
obstacle square that the Euclidean distance transform names as nearest to the sample's cell),
a shapely ``STRtree`` ``dwithin`` query (distance ``r + 1e-6``) lists the candidate squares of
the rest, and the decision is the exact segment-to-box distance computed here. Arcs are tested
with an exact arc-to-box distance (end points, radial feet of the box corners, the axis points
of the circle and circle-edge crossings). Before searching, start and goal must lie in one
8-connected component of the cells whose clearance may reach ``r`` (a proof of "no path"
otherwise). The corners' successor lists and their segment test results are kept between
queries (up to ``cache_limit`` tangents), so later queries on the same map are faster.

Exactness: every accepted piece keeps a clearance ``>= r - TOL`` (exact distances; floating
point only in the construction of the tangents, ~1e-12 cells), and every piece of a true
shortest path is accepted, so the length found lies between the optimum for ``r`` and the
optimum for ``r - TOL``.

>>> import numpy as np
>>> from polytope_planner.maps.gridmap import GridMap
>>> occ = np.zeros((10, 20), bool)
>>> grid = GridMap(occ, np.zeros_like(occ), 1.0)
>>> oracle = ExactOracle(grid, 1.0)
>>> round(oracle.shortest_path((2.0, 5.0), (18.0, 5.0)).length, 9)
16.0
>>> oracle.shortest_path((0.5, 5.0), (18.0, 5.0)) is None   # start closer than r to the border
True
"""

import collections
import heapq
import math
import time
from dataclasses import dataclass
from typing import Optional, Tuple, Union

import numpy as np
import shapely
from scipy import ndimage

__all__ = ["TOL", "Arc", "ExactOracle", "ExactPath", "Segment"]

#: a piece is usable when its exact distance to the obstacles is >= r - TOL (cells)
TOL = 1e-9
#: tolerance of the window tests (components of unit normals) and of the winding order (rad)
_EPS_DIR = 1e-9
#: distance margin (cells) of the STRtree ``dwithin`` candidate queries (a filter only)
_MARGIN = 1e-6
#: length (cells) of the pieces a segment is cut into for the candidate query
_PIECE = 8.0
#: fewest successors tested per expansion (amortises the numpy calls)
_BATCH = 128
_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class Segment:
    """A straight piece of a path, world coordinates (m)."""

    start: Tuple[float, float]
    end: Tuple[float, float]

    @property
    def length(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    def points(self, step: float) -> np.ndarray:
        """(k, 2) points from start to end (both included), spacing <= step."""
        n = max(1, int(math.ceil(self.length / step)))
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        a, b = np.asarray(self.start), np.asarray(self.end)
        return a + t * (b - a)


@dataclass(frozen=True)
class Arc:
    """A circular piece: ``centre + radius * (cos a, sin a)`` for ``a`` from ``start_angle`` to
    ``start_angle + sweep`` (rad; sweep > 0 counter-clockwise), world coordinates (m)."""

    centre: Tuple[float, float]
    radius: float
    start_angle: float
    sweep: float

    @property
    def length(self) -> float:
        return self.radius * abs(self.sweep)

    def points(self, step: float) -> np.ndarray:
        """(k, 2) points from start to end (both included), spacing <= step along the arc."""
        n = max(1, int(math.ceil(self.length / step)))
        a = self.start_angle + self.sweep * np.linspace(0.0, 1.0, n + 1)
        return np.column_stack(
            [self.centre[0] + self.radius * np.cos(a), self.centre[1] + self.radius * np.sin(a)]
        )


@dataclass(frozen=True)
class ExactPath:
    """A shortest path: ``length`` (m), ``pieces`` (:class:`Segment` and :class:`Arc`, in
    order, world coordinates), its end points, and ``clearance`` = the safety offset (m)."""

    length: float
    pieces: Tuple[Union[Segment, Arc], ...]
    start: Tuple[float, float]
    goal: Tuple[float, float]
    clearance: float

    def polyline(self, step: float) -> np.ndarray:
        """(k, 2) world points along the path, start and goal included, spacing <= ``step`` (m)
        along every piece (the points of an arc lie on it)."""
        if not step > 0:
            raise ValueError("step must be > 0, got %r" % (step,))
        out = [np.asarray(self.start, float)[None]]
        for p in self.pieces:
            out.append(p.points(step)[1:])
        out.append(np.asarray(self.goal, float)[None])
        pts = np.vstack(out)
        keep = np.ones(len(pts), bool)
        keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 0, axis=1)
        return pts[keep]


# ---------------------------------------------------------------------- exact distances
def _point_box(px, py, x0, y0, x1, y1):
    """Distance from points to closed axis-aligned boxes (broadcasting)."""
    dx = np.maximum(np.maximum(x0 - px, px - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - py, py - y1), 0.0)
    return np.hypot(dx, dy)


def _point_segment(px, py, ax, ay, bx, by):
    """Distance from points to segments a-b (broadcasting)."""
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((px - ax) * dx + (py - ay) * dy) / ll
    t = np.where(ll > 0, np.clip(t, 0.0, 1.0), 0.0)
    return np.hypot(ax + t * dx - px, ay + t * dy - py)


def _slab(a, d, lo, hi):
    """Parameter interval of ``a + t d`` inside ``[lo, hi]`` (d may be 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - a) / d
        t1 = (hi - a) / d
    inside = (a >= lo) & (a <= hi)
    flat = d == 0
    tmin = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    tmax = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    return tmin, tmax


def _segment_box(ax, ay, bx, by, x0, y0, x1, y1):
    """Exact distance from segments a-b to closed boxes: 0 where the segment meets the box
    (slab clipping), else the least of the end points' distances to the box and the box
    corners' distances to the segment (the closest pair of two disjoint convex polygons has a
    vertex of one of them)."""
    dx, dy = bx - ax, by - ay
    lx, hx = _slab(ax, dx, x0, x1)
    ly, hy = _slab(ay, dy, y0, y1)
    hit = np.maximum(np.maximum(lx, ly), 0.0) <= np.minimum(np.minimum(hx, hy), 1.0)
    d = np.minimum(_point_box(ax, ay, x0, y0, x1, y1), _point_box(bx, by, x0, y0, x1, y1))
    for cx, cy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
        d = np.minimum(d, _point_segment(cx, cy, ax, ay, bx, by))
    return np.where(hit, 0.0, d)


def _on_arc(t, ta, span):
    m = np.mod(t - ta, _TWO_PI)
    return (m <= span + _EPS_DIR) | (m >= _TWO_PI - _EPS_DIR)


def _arc_box(cx, cy, r, ta, tb, x0, y0, x1, y1):
    """Exact distance from the arcs ``c + r (cos t, sin t)``, ``ta <= t <= tb`` (``tb - ta`` in
    [0, pi]), to closed boxes (broadcasting).

    The minimum is attained at an arc end point (distance to the box), or at an interior arc
    point whose closest box point is a box corner (then the arc point is the corner's radial
    foot, distance ``| |w - c| - r |``) or an edge point (then the arc point is one of the four
    axis points of the circle), or it is 0 where the arc crosses an edge of the box.
    """
    span = tb - ta
    d = np.minimum(
        _point_box(cx + r * np.cos(ta), cy + r * np.sin(ta), x0, y0, x1, y1),
        _point_box(cx + r * np.cos(tb), cy + r * np.sin(tb), x0, y0, x1, y1),
    )
    for wx, wy in ((x0, y0), (x1, y0), (x0, y1), (x1, y1)):
        ex, ey = wx - cx, wy - cy
        rho = np.hypot(ex, ey)
        ok = (rho == 0) | _on_arc(np.arctan2(ey, ex), ta, span)
        d = np.where(ok, np.minimum(d, np.abs(rho - r)), d)
    for k, (ux, uy) in enumerate(((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))):
        ok = _on_arc(k * _HALF_PI, ta, span)
        d = np.where(ok, np.minimum(d, _point_box(cx + r * ux, cy + r * uy, x0, y0, x1, y1)), d)
    zero = np.zeros(np.broadcast(d, x0).shape, bool)
    for xe in (x0, x1):  # circle meets the line x = xe
        cv = (xe - cx) / r
        a = np.arccos(np.clip(cv, -1.0, 1.0))
        for t in (a, -a):
            y = cy + r * np.sin(t)
            zero |= (np.abs(cv) <= 1.0) & (y >= y0) & (y <= y1) & _on_arc(t, ta, span)
    for ye in (y0, y1):  # circle meets the line y = ye
        sv = (ye - cy) / r
        a = np.arcsin(np.clip(sv, -1.0, 1.0))
        for t in (a, math.pi - a):
            x = cx + r * np.cos(t)
            zero |= (np.abs(sv) <= 1.0) & (x >= x0) & (x <= x1) & _on_arc(t, ta, span)
    return np.where(zero, 0.0, d)


def _tangents(ax, ay, ka, bx, by, kb):
    """Directed common tangents from circle (a, |ka|) to circle (b, |kb|) (broadcasting).

    ``ka = s_a * rho_a`` with s = +1 when the path winds counter-clockwise around that circle
    (centre on its left), -1 clockwise; rho = 0 for a point. The tangent leaves a at
    ``a + rho_a n_a`` with unit outward normal ``n_a = s_a (u_y, -u_x)`` and reaches b at
    ``b + rho_b n_b``, ``n_b = s_b (u_y, -u_x)``, along the unit direction u, length L.
    Returns (L, ux, uy, ok), ok False where no such tangent exists.
    """
    dx, dy = bx - ax, by - ay
    d2 = dx * dx + dy * dy
    k = kb - ka
    l2 = d2 - k * k
    ok = (d2 > 0) & (l2 >= -1e-12 * np.maximum(d2, 1.0))
    ll = np.sqrt(np.maximum(l2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = np.where(ok, (ll * dx + k * dy) / d2, 0.0)
        uy = np.where(ok, (-k * dx + ll * dy) / d2, 0.0)
    return ll, ux, uy, ok


# ---------------------------------------------------------------------- the oracle
class _Cands:
    """Successor tangents of one source (a corner circle in one winding direction, or the
    start point): target corner ``j``, its winding ``sj``, the window angles at both ends
    (``phid`` at the source, ``phia`` at the target), the length, and the segment test
    results (``status``: 0 unknown, 1 free, 2 blocked). The tangent points are recomputed
    when needed (:meth:`points`), which keeps a cached source at 30 bytes per successor."""

    __slots__ = ("ax", "ay", "ka", "base_key", "j", "sj", "phid", "phia", "length", "status")
    __slots__ += ("query", "heur")

    def __init__(self, ax, ay, ka, base_key, j, sj, phid, phia, length):
        self.ax, self.ay, self.ka, self.base_key = ax, ay, ka, base_key
        self.j, self.sj, self.phid, self.phia, self.length = j, sj, phid, phia, length
        self.status = np.zeros(len(j), np.int8)
        self.query, self.heur = -1, None

    def points(self, corners, r, idx):
        """Tangent points (k, 2) at the source and at the target of successors ``idx``."""
        j = self.j[idx]
        kb = self.sj[idx] * r
        _, ux, uy, _ = _tangents(self.ax, self.ay, self.ka, corners[j, 0], corners[j, 1], kb)
        pa = np.column_stack([self.ax + self.ka * uy, self.ay - self.ka * ux])
        pb = corners[j] + kb[:, None] * np.column_stack([uy, -ux])
        return pa, pb

    def key(self, c):
        """Key of the tangent edge of successor c (unique per source, target and windings)."""
        return self.base_key + 2 * int(self.j[c]) + (0 if self.sj[c] > 0 else 1)


class ExactOracle:
    """Exact shortest paths with clearance ``safety_offset`` (m) on ``grid``.

    Parameters
    ----------
    grid : GridMap
    safety_offset : float > 0, metres.
    unknown_as_obstacle : count unknown cells as obstacles (default) or as free.
    cache_limit : most successor tangents (with their segment test results) kept between
        queries, 30 bytes each; the least recently used corners' lists are dropped first.

    Attributes
    ----------
    r : safety offset in cells.
    corners : (N, 2) convex corners of the obstacles (cell units, x = column, y = row).
    pinches : number of diagonal pinch vertices (a convex corner of two cells, no arc).
    boxes : (B, 4) rectangles ``x0, y0, x1, y1`` (cell units) covering the obstacle cells that
        touch a free cell (8-neighbourhood) and the ring outside the map; every distance from a
        free point to ``O`` is a distance to them.
    last_stats : counters of the last :meth:`shortest_path` call (expanded and dominated
        arrivals, pushed nodes, segments tested and tested exactly, cached corner lists,
        seconds).

    Methods: :meth:`shortest_path`, :meth:`distance`, :meth:`clearance`, :meth:`is_free`
    (world coordinates, metres) and :meth:`clearance_cells`, :meth:`to_cells`,
    :meth:`to_world`.
    """

    def __init__(
        self,
        grid,
        safety_offset: float,
        unknown_as_obstacle: bool = True,
        cache_limit: int = 4_000_000,
    ):
        r_m = float(safety_offset)
        if not (math.isfinite(r_m) and r_m > 0):
            raise ValueError(
                "safety_offset must be a finite number > 0 m, got %r" % (safety_offset,)
            )
        self.grid = grid
        self.resolution = float(grid.resolution)
        self.origin = tuple(float(v) for v in grid.origin)
        self.safety_offset = r_m
        self.r = r_m / self.resolution
        obst = np.asarray(grid.obstacle_mask(unknown_as_obstacle), bool)
        self.obstacles = obst
        self.height, self.width = obst.shape
        pad = np.pad(obst, 1, mode="constant", constant_values=True)
        self._pad = pad
        self._init_corners(pad)
        self._init_boxes(pad)
        # nearest obstacle cell (by centre distance) of every padded cell: x0, y0 of its square
        idx = ndimage.distance_transform_edt(~pad, return_distances=False, return_indices=True)
        self._near_x = (idx[1] - 1).astype(np.int32)
        self._near_y = (idx[0] - 1).astype(np.int32)
        del idx
        self._step = min(max(0.5 * self.r, 0.5), 2.0)  # sample spacing of the pre-filter
        self._init_arcs()
        self._labels = None
        self._cands = collections.OrderedDict()
        self._cached = 0
        self.cache_limit = int(cache_limit)
        self._query = 0
        self._use_components = True
        self.last_stats = {}

    # ------------------------------------------------------------------ set-up
    def _init_corners(self, pad):
        sw, se = pad[:-1, :-1], pad[:-1, 1:]  # [j, i]: the cells around vertex (x=i, y=j)
        nw, ne = pad[1:, :-1], pad[1:, 1:]
        cnt = sw.astype(np.int8) + se + nw + ne
        self.pinches = int(np.count_nonzero((cnt == 2) & (sw == ne) & (se == nw)))
        one = cnt == 1
        verts, e1 = [], []
        # obstacle quadrant -> first axis of the window (the exterior quadrant, ccw order)
        for mask, axis in (
            (sw, (1.0, 0.0)),
            (se, (0.0, 1.0)),
            (ne, (-1.0, 0.0)),
            (nw, (0.0, -1.0)),
        ):
            jj, ii = np.nonzero(one & mask)
            verts.append(np.column_stack([ii, jj]).astype(float))
            e1.append(np.tile(axis, (len(ii), 1)))
        self.corners = np.vstack(verts)
        self._e1 = np.vstack(e1)
        self._e2 = np.column_stack([-self._e1[:, 1], self._e1[:, 0]])
        self._base = np.arctan2(self._e1[:, 1], self._e1[:, 0])
        self.n_corners = len(self.corners)

    def _init_boxes(self, pad):
        h2, w2 = pad.shape
        fp = np.pad(~pad, 1, mode="constant", constant_values=False)
        near_free = np.zeros_like(pad)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                near_free |= fp[1 + dr : 1 + dr + h2, 1 + dc : 1 + dc + w2]
        bnd = pad & near_free
        # runs of boundary cells in each row, then runs with equal columns in consecutive rows
        z = np.zeros((h2, 1), np.int8)
        d = np.diff(np.hstack([z, bnd.astype(np.int8), z]), axis=1)
        rs, cs = np.nonzero(d == 1)
        _, ce = np.nonzero(d == -1)  # the same runs in the same order
        order = np.lexsort((rs, ce, cs))
        rs, cs, ce = rs[order], cs[order], ce[order]
        new = np.ones(len(rs), bool)
        new[1:] = (cs[1:] != cs[:-1]) | (ce[1:] != ce[:-1]) | (rs[1:] != rs[:-1] + 1)
        first = np.nonzero(new)[0]
        last = np.append(first[1:] - 1, len(rs) - 1)
        # padded (row, col) -> cell units: x = col - 1, y = row - 1
        self.boxes = np.column_stack(
            [cs[first] - 1.0, rs[first] - 1.0, ce[first] - 1.0, rs[last] - 1.0 + 1.0]
        )
        b = self.boxes
        self._bx0, self._by0, self._bx1, self._by1 = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
        self._tree = shapely.STRtree(shapely.box(b[:, 0], b[:, 1], b[:, 2], b[:, 3]))

    def _init_arcs(self):
        """Boxes within 2r of each corner (CSR) and whether the whole window arc is free."""
        n = self.n_corners
        self._arc_ptr = np.zeros(n + 1, np.int64)
        self._arc_box = np.zeros(0, np.int64)
        self._arc_free = np.ones(n, bool)
        if n == 0:
            return
        qi, bi = self._tree.query(
            shapely.points(self.corners), predicate="dwithin", distance=2 * self.r + _MARGIN
        )
        order = np.lexsort((bi, qi))
        qi, bi = qi[order], bi[order]
        self._arc_ptr[1:] = np.cumsum(np.bincount(qi, minlength=n))
        self._arc_box = bi
        c = self.corners[qi]
        ta = self._base[qi]
        d = _arc_box(
            c[:, 0], c[:, 1], self.r, ta, ta + _HALF_PI,
            self._bx0[bi], self._by0[bi], self._bx1[bi], self._by1[bi],
        )  # fmt: skip
        bad = d < self.r - TOL
        self._arc_free[np.unique(qi[bad])] = False

    def _components(self):
        """8-connected labels of the cells that may hold a point of F_r (an upper bound of
        the clearance over the cell: the largest distance of its corners to the square named
        nearest by the distance transform); different labels prove that no path exists."""
        if self._labels is None:
            h2, w2 = self._pad.shape
            ok = np.zeros((h2, w2), bool)
            need = self.r - TOL - 1e-9
            for r0 in range(0, h2, 256):
                r1 = min(h2, r0 + 256)
                qx = self._near_x[r0:r1].astype(float)
                qy = self._near_y[r0:r1].astype(float)
                ys = np.arange(r0, r1, dtype=float)[:, None] - 1.0
                xs = np.arange(w2, dtype=float)[None, :] - 1.0
                ub = np.zeros(qx.shape)
                for cx in (xs, xs + 1.0):
                    for cy in (ys, ys + 1.0):
                        ub = np.maximum(ub, _point_box(cx, cy, qx, qy, qx + 1.0, qy + 1.0))
                ok[r0:r1] = ub >= need
            ok &= ~self._pad
            self._labels, _ = ndimage.label(ok, structure=np.ones((3, 3), int))
        return self._labels

    # ------------------------------------------------------------------ coordinates
    def to_cells(self, xy) -> np.ndarray:
        """(k, 2) world (m) -> cell units (x = column, y = row, origin at the grid corner)."""
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        p = np.asarray(xy, dtype=float).reshape(-1, 2) - np.asarray(self.origin[:2])
        return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]]) / (
            self.resolution
        )

    def to_world(self, xy_cells) -> np.ndarray:
        """(k, 2) cell units -> world (m)."""
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2) * self.resolution
        return np.column_stack(
            [self.origin[0] + c * p[:, 0] - s * p[:, 1], self.origin[1] + s * p[:, 0] + c * p[:, 1]]
        )

    # ------------------------------------------------------------------ clearance
    def clearance_cells(self, xy_cells) -> np.ndarray:
        """(k,) exact distance (cells) from cell-unit points to O (0 inside O or outside)."""
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        out = np.zeros(len(p))
        inside = np.all(np.isfinite(p), axis=1)
        inside &= (p[:, 0] >= 0) & (p[:, 0] <= self.width) & (p[:, 1] >= 0)
        inside &= p[:, 1] <= self.height
        idx = np.nonzero(inside)[0]
        if len(idx) == 0:
            return out
        q = p[idx]
        cx = np.clip(np.floor(q[:, 0]).astype(np.int64), 0, self.width - 1)
        cy = np.clip(np.floor(q[:, 1]).astype(np.int64), 0, self.height - 1)
        free = ~self.obstacles[cy, cx]
        idx, q, cx, cy = idx[free], q[free], cx[free], cy[free]
        nx = self._near_x[cy + 1, cx + 1]
        ny = self._near_y[cy + 1, cx + 1]
        ub = _point_box(q[:, 0], q[:, 1], nx, ny, nx + 1.0, ny + 1.0)
        qi, bi = self._tree.query(shapely.points(q), predicate="dwithin", distance=ub + _MARGIN)
        d = _point_box(
            q[qi, 0], q[qi, 1], self._bx0[bi], self._by0[bi], self._bx1[bi], self._by1[bi]
        )
        best = ub.copy()
        np.minimum.at(best, qi, d)
        out[idx] = best
        return out

    def clearance(self, xy):
        """Exact distance (m) from world points to O: a float for one point, else (k,)."""
        single = np.asarray(xy, dtype=float).ndim == 1
        d = self.clearance_cells(self.to_cells(xy)) * self.resolution
        return float(d[0]) if single else d

    def is_free(self, xy):
        """Clearance >= the safety offset (TOL cells allowed): a bool, or (k,) for many."""
        single = np.asarray(xy, dtype=float).ndim == 1
        ok = self.clearance_cells(self.to_cells(xy)) >= self.r - TOL
        return bool(ok[0]) if single else ok

    # ------------------------------------------------------------------ piece tests
    def _sample_hits(self, px, py):
        """True where a point is provably closer than r - TOL to O (exact distance to the
        square the distance transform names nearest to its cell)."""
        cx = np.clip(np.floor(px).astype(np.int64) + 1, 0, self.width + 1)
        cy = np.clip(np.floor(py).astype(np.int64) + 1, 0, self.height + 1)
        nx = self._near_x[cy, cx]
        ny = self._near_y[cy, cx]
        return _point_box(px, py, nx, ny, nx + 1.0, ny + 1.0) < self.r - TOL

    def _segments_free(self, ax, ay, bx, by):
        """(k,) bool: the segment a-b keeps an exact distance >= r - TOL from O."""
        k = len(ax)
        free = np.ones(k, bool)
        if k == 0:
            return free
        dx, dy = bx - ax, by - ay
        length = np.hypot(dx, dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = np.where(length > 0, dx / length, 0.0)
            uy = np.where(length > 0, dy / length, 0.0)
        self._stats["segments"] += k
        # pre-filter: samples spaced _step, near ones first, in growing chunks
        h = self._step
        idx = np.arange(k)
        m0, m = 0, 8
        while len(idx):
            t = np.minimum((m0 + np.arange(m))[None, :] * h, length[idx, None])
            hit = self._sample_hits(
                ax[idx, None] + ux[idx, None] * t, ay[idx, None] + uy[idx, None] * t
            ).any(axis=1)
            free[idx[hit]] = False
            idx = idx[~hit & (length[idx] > (m0 + m - 1) * h)]
            m0 += m
            m = min(2 * m, 512)
        cand = np.nonzero(free)[0]
        if len(cand) == 0:
            return free
        self._stats["exact_segments"] += len(cand)
        # exact test: candidate boxes of short pieces, exact distance of the whole segment
        npc = np.maximum(1, np.ceil(length[cand] / _PIECE)).astype(np.int64)
        seg = np.repeat(cand, npc)
        npr = np.repeat(npc, npc)
        kk = np.arange(len(seg)) - np.repeat(np.cumsum(npc) - npc, npc)
        t0 = (kk / npr)[:, None]
        t1 = ((kk + 1) / npr)[:, None]
        a = np.column_stack([ax[seg], ay[seg]])
        b = np.column_stack([bx[seg], by[seg]])
        lines = shapely.linestrings(np.stack([a + t0 * (b - a), a + t1 * (b - a)], axis=1))
        qi, bi = self._tree.query(lines, predicate="dwithin", distance=self.r + _MARGIN)
        if len(qi) == 0:
            return free
        s = seg[qi]
        pair = np.unique(s * len(self.boxes) + bi)
        s, bi = pair // len(self.boxes), pair % len(self.boxes)
        d = _segment_box(
            ax[s], ay[s], bx[s], by[s], self._bx0[bi], self._by0[bi], self._bx1[bi], self._by1[bi]
        )
        free[s[d < self.r - TOL]] = False
        return free

    def _arcs_free(self, i, lo, hi):
        """(k,) bool: the arcs of corner i between window angles lo <= hi are free."""
        if self._arc_free[i] or len(lo) == 0:
            return np.ones(len(lo), bool)
        b = self._arc_box[self._arc_ptr[i] : self._arc_ptr[i + 1]]
        cx, cy = self.corners[i]
        d = _arc_box(
            cx, cy, self.r, self._base[i] + lo[:, None], self._base[i] + hi[:, None],
            self._bx0[b][None], self._by0[b][None], self._bx1[b][None], self._by1[b][None],
        )  # fmt: skip
        return np.all(d >= self.r - TOL, axis=1)

    # ------------------------------------------------------------------ tangents
    def _window(self, idx, nx, ny):
        """Window tests and angles (0..pi/2 from the first axis) of normals at corners idx."""
        c = nx * self._e1[idx, 0] + ny * self._e1[idx, 1]
        s = nx * self._e2[idx, 0] + ny * self._e2[idx, 1]
        ok = (c >= -_EPS_DIR) & (s >= -_EPS_DIR)
        return ok, np.clip(np.arctan2(s, c), 0.0, _HALF_PI)

    def _make_cands(self, ax, ay, ka, si, i, base_key):
        """Tangents from circle (a, |ka|) (winding si; i = its corner or -1) to every corner
        circle in both windings, those inside the windows at both ends.

        A tangent that leaves (reaches) a corner inside its window runs in the quarter of
        directions ``u`` with ``u . e2 >= 0, u . e1 <= 0`` (winding +1) or ``u . e1 >= 0,
        u . e2 <= 0`` (winding -1), and both tangent points are within r of the centres: the
        same bounds, less 2r, on the centres' offset pick the corners worth computing."""
        r = self.r
        out = []
        off = self.corners - (ax, ay)
        lim = -2.0 * r - 1e-6
        near = np.ones(self.n_corners, bool)
        if i >= 0:
            near[i] = False
            p1 = off @ self._e1[i]
            p2 = off @ self._e2[i]
            near &= ((p2 >= lim) & (p1 <= -lim)) if si > 0 else ((p1 >= lim) & (p2 <= -lim))
        q1 = np.einsum("ij,ij->i", off, self._e1)
        q2 = np.einsum("ij,ij->i", off, self._e2)
        for sj in (1, -1):
            cone = ((q2 >= lim) & (q1 <= -lim)) if sj > 0 else ((q1 >= lim) & (q2 <= -lim))
            j = np.nonzero(near & cone)[0]
            cj = self.corners[j]
            ll, ux, uy, ok = _tangents(ax, ay, ka, cj[:, 0], cj[:, 1], sj * r)
            if i >= 0:
                oka, phid = self._window(i, si * uy, -si * ux)
                ok &= oka
            else:
                phid = np.zeros(len(j))
            okb, phia = self._window(j, sj * uy, -sj * ux)
            ok &= okb
            k = np.nonzero(ok)[0]
            out.append(
                (j[k].astype(np.int32), np.full(len(k), sj, np.int8), phid[k], phia[k], ll[k])
            )
        parts = [np.concatenate(p) for p in zip(*out)]
        return _Cands(ax, ay, ka, base_key, *parts)

    def _corner_cands(self, i, si):
        """The successors of corner i in winding si, from the cache (least recently used
        sources are dropped beyond ``cache_limit`` successors in all)."""
        ck = 2 * i + (0 if si > 0 else 1)
        c = self._cands.get(ck)
        if c is None:
            ax, ay = self.corners[i]
            c = self._make_cands(float(ax), float(ay), si * self.r, si, i, ck * 2 * self.n_corners)
            self._cands[ck] = c
            self._cached += len(c.j)
            while self._cached > self.cache_limit and len(self._cands) > 1:
                _, old = self._cands.popitem(last=False)
                self._cached -= len(old.j)
        else:
            self._cands.move_to_end(ck)
        return c

    def _heuristic(self, cand, gx, gy):
        """Distances from the successors' arrival points to the goal (once per query)."""
        if cand.query != self._query:
            _, pb = cand.points(self.corners, self.r, np.arange(len(cand.j)))
            cand.heur = np.hypot(pb[:, 0] - gx, pb[:, 1] - gy)
            cand.query = self._query
        return cand.heur

    # ------------------------------------------------------------------ search
    def shortest_path(self, start_xy, goal_xy) -> Optional[ExactPath]:
        """Exact shortest path in F_r between two world points, or None (a point not in F_r,
        or no path)."""
        t0 = time.perf_counter()
        self._stats = {
            "expanded": 0,
            "dominated": 0,
            "pushed": 0,
            "segments": 0,
            "exact_segments": 0,
        }
        self.last_stats = self._stats
        s, g = self.to_cells(np.vstack([start_xy, goal_xy]).reshape(2, 2))
        res = self._search(s, g)
        self._stats["cached_sources"] = len(self._cands)
        self._stats["seconds"] = time.perf_counter() - t0
        if res is None:
            return None
        length, pieces = res
        return self._to_world(length, pieces, s, g)

    def distance(self, start_xy, goal_xy) -> Optional[float]:
        """Length (m) of :meth:`shortest_path`, or None."""
        p = self.shortest_path(start_xy, goal_xy)
        return None if p is None else p.length

    def _search(self, s, g):
        r = self.r
        clr = self.clearance_cells(np.vstack([s, g]))
        if not np.all(clr >= r - TOL):
            return None
        if s[0] == g[0] and s[1] == g[1]:
            return 0.0, []
        if self._use_components:
            lab = self._components()
            ls = lab[int(math.floor(s[1])) + 1, int(math.floor(s[0])) + 1]
            lg = lab[int(math.floor(g[1])) + 1, int(math.floor(g[0])) + 1]
            if ls == 0 or ls != lg:
                return None
        n = self.n_corners
        gx, gy = float(g[0]), float(g[1])
        start_key = 4 * n * n
        # per query: successors of the start, heuristics, tangents to the goal
        start_c = self._make_cands(float(s[0]), float(s[1]), 0.0, 0, -1, start_key)
        self._query += 1
        to_goal = {}
        # nodes: corner (-1 = start), winding, arrival angle, g, parent, piece from the parent
        n_i, n_s, n_phi, n_g, n_par, n_piece = [-1], [0], [0.0], [0.0], [-1], [None]
        n_kids, n_key = [None], [-1]
        best = {}
        seen = {}
        heap = [(math.hypot(gx - s[0], gy - s[1]), 0, 0)]
        tie = 1
        goal_node = -2  # marker of the goal among the successors
        while heap:
            f, _, nid = heapq.heappop(heap)
            if nid < 0:  # the goal
                return self._reconstruct(-nid - 1, n_i, n_s, n_phi, n_par, n_piece, s, g, f)
            i, si, phi, gv = n_i[nid], n_s[nid], n_phi[nid], n_g[nid]
            kids = n_kids[nid]
            if kids is False:
                continue
            if kids is None:
                if nid and gv > best[n_key[nid]]:
                    continue  # a shorter way along the same tangent was found since
                if i >= 0 and self._dominated(i, si, phi, gv, seen):
                    continue
                self._stats["expanded"] += 1
                if i < 0:
                    cand = start_c
                    delta = np.zeros(len(cand.j))
                    valid = np.arange(len(cand.j))
                else:
                    cand = self._corner_cands(i, si)
                    dd = si * (cand.phid - phi)
                    valid = np.nonzero(dd >= -_EPS_DIR)[0]
                    delta = np.maximum(dd, 0.0)
                hv = self._heuristic(cand, gx, gy)
                fv = gv + r * delta[valid] + cand.length[valid] + hv[valid]
                # the tangent to the goal
                tg = self._goal_tangent(i, si, s, gx, gy, to_goal)
                gl = None
                if tg is not None:
                    dg = si * (tg[1] - phi) if i >= 0 else 0.0
                    if dg >= -_EPS_DIR:
                        gl = (gv + r * max(dg, 0.0) + tg[0], tg[1], tg)
                order = np.argsort(fv, kind="mergesort")
                ids = valid[order]
                fs = fv[order]
                if gl is not None:
                    pos = int(np.searchsorted(fs, gl[0], side="right"))
                    ids = np.insert(ids, pos, goal_node)
                    fs = np.insert(fs, pos, gl[0])
                kids = [cand, ids, fs, 0, gl, delta]
                n_kids[nid] = kids
            cand, ids, fs, cur, gl, delta = kids
            if cur >= len(ids):
                continue
            limit = heap[0][0] if heap else fs[cur]
            end = int(np.searchsorted(fs, limit, side="right"))
            end = min(len(ids), max(end, cur + _BATCH))
            batch = ids[cur:end]
            kids[3] = end
            if end < len(ids):
                heapq.heappush(heap, (float(fs[end]), tie, nid))
                tie += 1
            else:
                n_kids[nid] = False  # exhausted: free the arrays
            if np.any(batch == goal_node):
                ok = self._goal_free(gl[2], gx, gy)
                if ok and i >= 0:
                    lo, hi = sorted((phi, gl[1]))
                    ok = bool(self._arcs_free(i, np.array([lo]), np.array([hi]))[0])
                if ok:
                    key = -(nid + 1)
                    heapq.heappush(heap, (gl[0], tie, key))
                    tie += 1
                batch = batch[batch != goal_node]
            if len(batch) == 0:
                continue
            st = cand.status[batch]
            unk = batch[st == 0]
            if len(unk):
                pa, pb = cand.points(self.corners, r, unk)
                fr = self._segments_free(pa[:, 0], pa[:, 1], pb[:, 0], pb[:, 1])
                cand.status[unk] = np.where(fr, 1, 2)
            vis = batch[cand.status[batch] == 1]
            if len(vis) and i >= 0:
                lo = np.minimum(phi, cand.phid[vis])
                hi = np.maximum(phi, cand.phid[vis])
                vis = vis[self._arcs_free(i, lo, hi)]
            if len(vis) == 0:
                continue
            hv = cand.heur
            pa, pb = cand.points(self.corners, r, vis)
            for k, c in enumerate(vis.tolist()):
                gc = gv + r * delta[c] + cand.length[c]
                key = cand.key(c)
                if gc >= best.get(key, math.inf) - 1e-12:
                    continue
                best[key] = gc
                n_i.append(int(cand.j[c]))
                n_s.append(int(cand.sj[c]))
                n_phi.append(float(cand.phia[c]))
                n_g.append(gc)
                n_par.append(nid)
                n_piece.append((pa[k], pb[k], float(cand.phid[c])))
                n_kids.append(None)
                n_key.append(key)
                heapq.heappush(heap, (gc + float(hv[c]), tie, len(n_i) - 1))
                tie += 1
                self._stats["pushed"] += 1
        return None

    def _dominated(self, i, si, phi, gv, seen):
        """True when an expanded arrival on the same circle and winding, before ``phi``,
        reaches ``phi`` along a free arc at no greater cost (then it reaches every successor
        of this arrival at no greater cost); else records this arrival."""
        key = 2 * i + (0 if si > 0 else 1)
        lst = seen.get(key)
        if lst is None:
            seen[key] = [(phi, gv)]
            return False
        arr = np.array(lst)
        d = si * (phi - arr[:, 0])
        cand = np.nonzero(
            (d >= -_EPS_DIR) & (arr[:, 1] + self.r * np.maximum(d, 0.0) <= gv + 1e-12)
        )[0]
        if len(cand):
            lo = np.minimum(arr[cand, 0], phi)
            hi = np.maximum(arr[cand, 0], phi)
            if np.any(self._arcs_free(i, lo, hi)):
                self._stats["dominated"] += 1
                return True
        lst.append((phi, gv))
        return False

    def _goal_tangent(self, i, si, s, gx, gy, cache):
        """[length, window angle at i, tangent point, segment test (0 unknown, 1 free,
        2 blocked)] of the tangent from source i (or the start) to the goal, or None outside
        the window; cached per query."""
        key = (i, si)
        if key in cache:
            return cache[key]
        res = None
        if i < 0:
            a = np.array([float(s[0]), float(s[1])])
            res = [math.hypot(gx - a[0], gy - a[1]), 0.0, a, 0]
        else:
            ax, ay = self.corners[i]
            ll, ux, uy, ok = _tangents(ax, ay, si * self.r, gx, gy, 0.0)
            if bool(ok):
                oka, phid = self._window(i, si * uy, -si * ux)
                if bool(oka):
                    a = np.array([ax + si * self.r * float(uy), ay - si * self.r * float(ux)])
                    res = [float(ll), float(phid), a, 0]
        cache[key] = res
        return res

    def _goal_free(self, tg, gx, gy):
        if tg[3] == 0:
            a = tg[2]
            fr = self._segments_free(
                np.array([a[0]]), np.array([a[1]]), np.array([gx]), np.array([gy])
            )[0]
            tg[3] = 1 if fr else 2
        return tg[3] == 1

    def _reconstruct(self, nid, n_i, n_s, n_phi, n_par, n_piece, s, g, length):
        """Pieces (cell units) of the path that ends with the goal tangent of node nid."""
        chain = []
        k = nid
        while k >= 0:
            chain.append(k)
            k = n_par[k]
        chain.reverse()
        pieces = []
        r = self.r
        for pos, k in enumerate(chain):
            if pos > 0:
                pa, pb, phid = n_piece[k]
                prev = chain[pos - 1]
                if n_i[prev] >= 0:
                    pieces.append(self._arc_piece(n_i[prev], n_s[prev], n_phi[prev], phid))
                pieces.append(("seg", np.array(pa, float), np.array(pb, float)))
        last = chain[-1]
        gx, gy = float(g[0]), float(g[1])
        if n_i[last] >= 0:
            i, si = n_i[last], n_s[last]
            ax, ay = self.corners[i]
            ll, ux, uy, ok = _tangents(ax, ay, si * r, gx, gy, 0.0)
            _, phid = self._window(i, si * uy, -si * ux)
            pieces.append(self._arc_piece(i, si, n_phi[last], float(phid)))
            pa = np.array([ax + si * r * float(uy), ay - si * r * float(ux)])
        else:
            pa = np.array([float(s[0]), float(s[1])])
        pieces.append(("seg", pa, np.array([gx, gy])))
        return length, pieces

    def _arc_piece(self, i, si, phi0, phi1):
        return ("arc", self.corners[i].copy(), self._base[i] + phi0, phi1 - phi0)

    def _to_world(self, length, pieces, s, g):
        res, yaw = self.resolution, self.origin[2]
        out = []
        for p in pieces:
            if p[0] == "seg":
                a, b = self.to_world(np.vstack([p[1], p[2]]))
                out.append(Segment((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))))
            else:
                c = self.to_world(p[1])[0]
                out.append(
                    Arc((float(c[0]), float(c[1])), self.r * res, float(p[2] + yaw), float(p[3]))
                )
        sw, gw = self.to_world(np.vstack([s, g]))
        return ExactPath(
            float(length) * res,
            tuple(out),
            (float(sw[0]), float(sw[1])),
            (float(gw[0]), float(gw[1])),
            self.safety_offset,
        )
