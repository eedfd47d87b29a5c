"""Occupancy grids in metres: loading map_server / OccupancyGrid / MovingAI maps, clearance.

A :class:`GridMap` holds boolean masks in ``nav_msgs/OccupancyGrid`` order: row 0 is the row at
the map origin (y up in the grid frame), column = x. Cell ``(row r, col c)`` covers
``[c, c+1] x [r, r+1]`` in cell units, and

    world = origin_xy + R(yaw) @ (resolution * [x_cell, y_cell])

so the centre of cell ``(r, c)`` is at cell coordinates ``(c + 0.5, r + 0.5)``.

Image files of map_server (pgm/png) store the top image row first; :func:`load_map_yaml` flips
them, exactly as map_server does, so that row 0 is at the origin.

The loaders also keep the cell values of the ``nav_msgs/OccupancyGrid`` that map_server
(ROS Noetic, ``map_server/src/image_loader.cpp``) publishes for the map (:attr:`GridMap.values`),
so that a republished grid is map_server's, scale-mode values included.

Clearance (:meth:`GridMap.clearance`) is the exact Euclidean distance from a point to the
nearest occupied cell *square*, where everything outside the grid counts as occupied (a robot
never leaves the map). Points inside an occupied cell or outside the grid have clearance 0.
:meth:`GridMap.min_clearance` gives the same minimum over many points at a fraction of the
cost: a cached distance transform bounds every point's clearance from below, and only the
points whose bound does not exceed the minimum get the exact computation.

The exact clearance of a few points scans the grid around each of them; a large batch builds
a k-d tree of the obstacle boundary. The grid is immutable; what it derives from its masks (that
k-d tree, the distance transform) is computed on first use and cached whole under one key, so that
threads that plan on the same grid at once at worst compute it twice.
"""

import logging
import math
import os
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple

import numpy as np

from ..errors import InvalidMapError, InvalidParameterError, InvalidPointError, MapFileError
from ..options import choice, number, point

__all__ = [
    "GridMap",
    "MAP_MODES",
    "load_map_yaml",
    "grid_from_occupancy",
    "grid_shape",
    "grid_from_image",
    "load_movingai_map",
]

LOG = logging.getLogger("polytope_planner")

#: valid values of the map_server ``mode`` key
MAP_MODES = ("trinary", "scale", "raw")

#: float32 rounding of OpenCV's distance transform, absolute and relative (cells); the
#: lower bounds of :meth:`GridMap.clearance_lower_bound_cells` subtract it (observed: 1e-6 at
#: 100 cells against scipy's float64 transform, i.e. 1e-8 relative)
FIELD_ROUNDING_ABS = 1e-5
FIELD_ROUNDING_REL = 1e-6
#: a grid's clearance bound field is inherited from its predecessor's at most this many times
#: in a row (:meth:`GridMap.inherit_clearance_bound`), then computed afresh
MAX_BOUND_GENERATIONS = 50
#: :meth:`GridMap.clearance_cells` of at most this many points scans the grid around each
#: point (:meth:`GridMap._window_clearance`); larger batches build and query a k-d tree
WINDOW_POINTS = 2048
#: cells gathered at once by the window scan (bounds its memory)
WINDOW_CELLS = 1 << 20
#: a window of radius R settles a point whose least distance found is below R less this
#: (cells; far above the rounding of the distances, which are below the grid size)
WINDOW_SLACK = 1e-9

#: MovingAI terrain characters that are passable (the others are obstacles)
MOVINGAI_PASSABLE = frozenset(".GS")


def _map_value(check, value, name: str, **kw):
    """``check(value, name, **kw)`` (a validator of :mod:`polytope_planner.options`), its
    error raised as :class:`InvalidMapError`."""
    try:
        return check(value, name, **kw)
    except (InvalidParameterError, InvalidPointError) as exc:
        raise InvalidMapError(str(exc)) from None


def _validate_resolution(resolution) -> float:
    """A finite resolution > 0 (m/cell), or :class:`InvalidMapError`."""
    return _map_value(number, resolution, "resolution", lo=0.0, lo_open=True, unit="m/cell")


def _validate_origin(origin) -> Tuple[float, float, float]:
    """``(x, y, yaw)`` of ``(x, y)`` or ``(x, y, yaw)`` finite numbers (yaw 0 when omitted),
    or :class:`InvalidMapError`."""
    try:
        vals = list(origin)
    except TypeError:
        vals = []
    if len(vals) not in (2, 3):
        raise InvalidMapError("origin must be (x, y) or (x, y, yaw), got %r" % (origin,))
    x, y = _map_value(point, vals[:2], "origin (x, y)")
    yaw = _map_value(number, vals[2], "origin yaw", unit="rad") if len(vals) == 3 else 0.0
    return (float(x), float(y), yaw)


def _map_mode(mode, where: str = "") -> str:
    """``mode`` if it is one of :data:`MAP_MODES`, else :class:`MapFileError` (``where``
    prefixes the message)."""
    try:
        return choice(mode, "map mode", MAP_MODES)
    except InvalidParameterError as exc:
        raise MapFileError(where + str(exc)) from None


def _validate_values(values, shape) -> np.ndarray:
    v = np.asarray(values)
    if v.shape != shape:
        raise InvalidMapError("values has shape %r, occupied %r" % (v.shape, shape))
    if v.dtype != np.int8:
        if v.dtype.kind not in "iu":
            raise InvalidMapError("values must be integers (int8), got dtype %s" % (v.dtype,))
        if v.size and (v.min() < -128 or v.max() > 127):
            raise InvalidMapError(
                "values must be in the int8 range -128..127, got %d..%d" % (v.min(), v.max())
            )
    return np.ascontiguousarray(v, dtype=np.int8)


@dataclass(frozen=True, eq=False)
class GridMap:
    """A boolean occupancy grid with its pose in the map frame.

    Attributes
    ----------
    occupied : (H, W) bool array, True = obstacle (unknown cells included when the grid was
        made with ``unknown_as_obstacle=True``); row 0 is at the origin, column = x.
    unknown : (H, W) bool array, True = unknown cell (value -1 in an OccupancyGrid).
    resolution : metres per cell.
    origin : (x, y, yaw) of the corner of cell (0, 0) in the map frame (yaw in rad).
    frame_id : frame of the coordinates.
    values : optional (H, W) int8 array, the ``nav_msgs/OccupancyGrid`` cell values the grid
        was made from, in grid row order (-1 unknown, 0..100 as map_server computes them for
        its trinary/scale/raw modes; raw mode can hold any int8 value). Filled by
        :func:`grid_from_image`, :func:`load_map_yaml` and :func:`grid_from_occupancy`; None
        when the grid was built from boolean masks. Informational: every method of the grid
        uses ``occupied`` and ``unknown`` only.
    """

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame_id: str = "map"
    values: Optional[np.ndarray] = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        occ = np.ascontiguousarray(self.occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise InvalidMapError(
                "occupied must be a non-empty 2D array, got shape %r" % (np.shape(self.occupied),)
            )
        unk = np.ascontiguousarray(self.unknown, dtype=bool)
        if unk.shape != occ.shape:
            raise InvalidMapError("unknown has shape %r, occupied %r" % (unk.shape, occ.shape))
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "unknown", unk)
        if self.values is not None:
            object.__setattr__(self, "values", _validate_values(self.values, occ.shape))
        object.__setattr__(self, "resolution", _validate_resolution(self.resolution))
        object.__setattr__(self, "origin", _validate_origin(self.origin))

    # ------------------------------------------------------------------ basic properties
    @property
    def height(self) -> int:
        return int(self.occupied.shape[0])

    @property
    def width(self) -> int:
        return int(self.occupied.shape[1])

    @property
    def shape(self) -> Tuple[int, int]:
        return self.occupied.shape

    @property
    def free(self) -> np.ndarray:
        """(H, W) bool, True where the cell is neither occupied nor (counted as) an obstacle."""
        return ~self.occupied

    @property
    def lethal(self) -> np.ndarray:
        """(H, W) bool: occupied cells that are not unknown (the real obstacles)."""
        return self.occupied & ~self.unknown

    def obstacle_mask(self, unknown_as_obstacle: bool = True) -> np.ndarray:
        """Obstacle cells with unknown cells counted as obstacles or as free."""
        if unknown_as_obstacle:
            return self.occupied | self.unknown
        return self.occupied & ~self.unknown

    def _rotation(self) -> np.ndarray:
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        return np.array([[c, -s], [s, c]])

    # ------------------------------------------------------------------ transforms
    def cells_to_world(self, xy_cells) -> np.ndarray:
        """(k, 2) cell-unit coordinates ``[x_cell, y_cell]`` -> (k, 2) world ``[x, y]``."""
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        return p @ (self.resolution * self._rotation()).T + np.asarray(self.origin[:2])

    def world_to_cells(self, xy) -> np.ndarray:
        """(k, 2) world ``[x, y]`` -> (k, 2) cell-unit coordinates ``[x_cell, y_cell]``."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2) - np.asarray(self.origin[:2])
        return (p @ self._rotation()) / self.resolution

    def cell_to_world(self, rc) -> np.ndarray:
        """(k, 2) float ``[row, col]`` -> (k, 2) world ``[x, y]``.

        Integer indices give the corner of the cell; cell centres are at ``+0.5``.
        """
        rc = np.asarray(rc, dtype=float).reshape(-1, 2)
        return self.cells_to_world(rc[:, ::-1])

    def world_to_cell(self, xy) -> np.ndarray:
        """(k, 2) world ``[x, y]`` -> (k, 2) float ``[row, col]`` (floor gives the index)."""
        return self.world_to_cells(xy)[:, ::-1]

    # ------------------------------------------------------------------ clearance
    def _boundary_tree(self):
        """``(KD-tree, centres)`` over the centres of the obstacle cells that touch a free cell
        (8-nbhd), including a ring of virtual obstacle cells just outside the grid (cell units;
        the tree is None without such cells)."""
        cached = self._cache.get("tree")
        if cached is None:
            from scipy.spatial import cKDTree

            occ = np.pad(self.occupied, 1, constant_values=True)
            free = ~occ
            near = np.zeros_like(free)
            # obstacle cells with a free cell among their 8 neighbours
            fp = np.pad(free, 1, constant_values=False)
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    if dr or dc:
                        near |= fp[1 + dr : 1 + dr + occ.shape[0], 1 + dc : 1 + dc + occ.shape[1]]
            rows, cols = np.nonzero(occ & near)
            centres = np.column_stack([cols - 1 + 0.5, rows - 1 + 0.5])  # cell units
            cached = (cKDTree(centres) if len(centres) else None, centres)
            self._cache["tree"] = cached  # one assignment: tree and centres always agree
        return cached

    def clearance_cells(self, xy_cells) -> np.ndarray:
        """Exact distance, in cells, from cell-unit points to the nearest obstacle square.

        Up to :data:`WINDOW_POINTS` points are computed from the grid directly
        (:meth:`_window_clearance`: no per-grid structure, so that the first plan on a new
        costmap version does not build one); larger batches query the k-d tree of the
        obstacle boundary (:meth:`_boundary_tree`, built on first use). Both give the same
        values, bit for bit.
        """
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        out = np.zeros(len(p))
        if len(p) == 0:
            return out
        h, w = self.shape
        ok = np.all(np.isfinite(p), axis=1)
        ok &= (p[:, 0] >= 0) & (p[:, 0] <= w) & (p[:, 1] >= 0) & (p[:, 1] <= h)
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            return out
        q = p[idx]
        c = np.clip(np.floor(q).astype(np.int64), 0, [w - 1, h - 1])
        inside_occ = self.occupied[c[:, 1], c[:, 0]]
        if len(q) <= WINDOW_POINTS and "tree" not in self._cache:
            best = np.zeros(len(q))
            free = np.nonzero(~inside_occ)[0]
            best[free] = self._window_clearance(q[free], c[free])
        else:
            best = self._tree_clearance(q)
        best[inside_occ] = 0.0
        out[idx] = best
        return out

    def _tree_clearance(self, q: np.ndarray) -> np.ndarray:
        """:meth:`clearance_cells` of points ``q`` of the grid (cells) from the k-d tree of
        the obstacle boundary (the value at points inside an obstacle cell is to be
        overwritten by the caller)."""
        tree, pts = self._boundary_tree()
        if tree is None:  # no obstacle at all cannot happen (outside ring); keep safe
            return np.zeros(len(q))

        def sqdist(points, centres):
            d = np.maximum(np.abs(points - centres) - 0.5, 0.0)
            return np.sqrt(np.sum(d * d, axis=-1))

        def nearest(points, k):
            # the least distance to the squares of the k nearest centres, and whether a
            # square beyond them may be closer (its centre within that + sqrt(2)/2)
            k = min(k, len(pts))
            dist_c, nn = tree.query(points, k=k)
            dist_c = dist_c.reshape(len(points), k)
            got = sqdist(points[:, None, :], pts[nn.reshape(len(points), k)]).min(axis=1)
            return got, dist_c[:, -1] < got + math.sqrt(0.5)

        # the 4 nearest centres settle most points; the others get 16, then a ball query
        best, unsure = nearest(q, 4)
        unsure = np.nonzero(unsure)[0]
        if len(unsure) and len(pts) > 4:
            best[unsure], more = nearest(q[unsure], 16)
            unsure = unsure[more]
        bound = best + math.sqrt(0.5)
        for i in unsure:  # rare: dense obstacle boundaries; exact ball query
            cand = tree.query_ball_point(q[i], bound[i] + 1e-9)
            best[i] = sqdist(q[i][None, :], pts[cand]).min()
        return best

    def _window_clearance(self, q: np.ndarray, cell: np.ndarray) -> np.ndarray:
        """:meth:`clearance_cells` of points ``q`` of the grid (cells) that do not lie in an
        obstacle cell (``cell`` their clipped cell indices ``(x, y)``), from the obstacle
        cells in a window of the grid around each point.

        The window of radius ``R`` holds the cells ``(cx + i, cy + j)``, ``|i|, |j| <= R``,
        cells outside the grid counting as obstacles. A square outside it is at least ``R``
        from the point along one axis, so a least distance ``< R`` over the window's obstacle
        squares is the clearance. ``R`` starts from the distance-transform bound when the
        grid has one (the clearance is at most that bound plus ``sqrt(2) + sqrt(1/2)``),
        else small; an unsettled point is redone with ``R`` above the distance it found (an
        upper bound of its clearance), or twice ``R`` when its window held no obstacle.

        The values equal the k-d tree's (:meth:`_tree_clearance`) bit for bit: the same
        formula on the same centres, and a square the tree leaves out (all 8 neighbours
        obstacles) is at least one cell farther than one of its neighbours, so it never
        attains the minimum.
        """
        n = len(q)
        best = np.full(n, np.inf)
        if n == 0:
            return best
        h, w = self.shape
        if "bound_field" in self._cache:
            lb = np.maximum(self.clearance_lower_bound_cells(q), 0.0)
            radius = np.minimum(lb + 3.0, float(max(h, w) + 2)).astype(np.int64)
        else:
            radius = np.full(n, 4, dtype=np.int64)
        todo = np.arange(n)
        while len(todo):
            again = []
            for r in np.unique(radius[todo]):
                group = todo[radius[todo] == r]
                side = 2 * int(r) + 1
                off = np.arange(-int(r), int(r) + 1, dtype=np.int64)
                step = max(1, WINDOW_CELLS // (side * side))
                for k in range(0, len(group), step):
                    part = group[k : k + step]
                    got = self._window_min(q[part], cell[part], off)
                    best[part] = got
                    again.append(part[~(got < r - WINDOW_SLACK)])
            todo = np.concatenate(again) if again else todo[:0]
            if len(todo):
                found = np.isfinite(best[todo])
                grown = np.where(
                    found, np.floor(np.where(found, best[todo], 0.0)) + 2, 2 * radius[todo]
                )
                radius[todo] = np.minimum(grown, max(h, w) + 2).astype(np.int64)
        return best

    def _window_min(self, q: np.ndarray, cell: np.ndarray, off: np.ndarray) -> np.ndarray:
        """Per point of ``q`` (cells; ``cell`` its cell ``(x, y)``), the least distance to the
        obstacle squares among the cells ``cell + (i, j)``, ``i, j`` in ``off`` (outside the
        grid: obstacles); inf where there is none."""
        h, w = self.shape
        n = len(q)
        rows = cell[:, 1, None] + off[None, :]  # (n, m)
        cols = cell[:, 0, None] + off[None, :]
        rin = (rows >= 0) & (rows < h)
        cin = (cols >= 0) & (cols < w)
        occ = self.occupied[
            np.clip(rows, 0, h - 1)[:, :, None], np.clip(cols, 0, w - 1)[:, None, :]
        ]  # (n, m, m): row j, column i
        occ |= ~(rin[:, :, None] & cin[:, None, :])
        pi, rj, ci = np.nonzero(occ)
        best = np.full(n, np.inf)
        if len(pi) == 0:
            return best
        centres = np.column_stack([cols[pi, ci] + 0.5, rows[pi, rj] + 0.5])
        d = np.maximum(np.abs(q[pi] - centres) - 0.5, 0.0)
        dist = np.sqrt(np.sum(d * d, axis=-1))
        # pi is sorted (row-major nonzero): the minimum of each point's run
        starts = np.flatnonzero(np.r_[True, pi[1:] != pi[:-1]])
        best[pi[starts]] = np.minimum.reduceat(dist, starts)
        return best

    def _centre_bound_field(self) -> np.ndarray:
        """(H + 2, W + 2) read-only float: for the centre of each cell of the grid padded with
        one ring of obstacle cells, a lower bound, in cells, on its exact clearance.

        ``D(c) - sqrt(1/2)`` less OpenCV's float32 rounding, with ``D(c)`` the distance from
        the centre ``c`` to the nearest obstacle cell *centre* (ring included): every obstacle
        square lies within ``sqrt(1/2)`` of its centre, which is at least ``D(c)`` away.
        Negative at obstacle cells (``D = 0``), which is still a lower bound.
        """
        field_ = self._cache.get("bound_field")
        if field_ is None:
            import cv2

            free = np.pad(~self.occupied, 1, constant_values=False).astype(np.uint8)
            d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(float)
            field_ = d * (1.0 - FIELD_ROUNDING_REL) - (FIELD_ROUNDING_ABS + math.sqrt(0.5))
            field_.setflags(write=False)
            self._cache["bound_field"] = field_
        return field_

    def inherit_clearance_bound(self, previous: "GridMap", windows) -> bool:
        """Seed this grid's centre bound field (:meth:`_centre_bound_field`) from
        ``previous``'s, when this grid differs from it only inside ``windows`` (``(x0, y0,
        x1, y1)`` cells, x1/y1 exclusive) and ``previous`` has computed its field: a costmap
        version then does not pay a new distance transform (18 ms on willow_2010).

        Removing obstacles only raises the distance ``D(c)`` to the nearest obstacle centre,
        and a cell made an obstacle inside a window is at least the distance to the window's
        box of cell centres away, so ``min(old bound, f(box distance))`` (``f`` the field's
        own monotone rounding) is still a lower bound of the new clearance at every centre:
        looser near the windows, which only sends more samples to the exact computation.
        After :data:`MAX_BOUND_GENERATIONS` inheritances in a row the field is left to be
        computed afresh. Returns whether it was seeded."""
        old = previous._cache.get("bound_field")
        gen = previous._cache.get("bound_generation", 0) + 1
        if (
            old is None
            or gen > MAX_BOUND_GENERATIONS
            or previous.shape != self.shape
            or "bound_field" in self._cache
        ):
            return False
        field_ = np.array(old)
        hp, wp = field_.shape
        const = FIELD_ROUNDING_ABS + math.sqrt(0.5)
        # beyond this distance from a box its bound exceeds every old one: nothing changes
        reach = int(math.ceil((float(field_.max()) + const) / (1.0 - FIELD_ROUNDING_REL))) + 1
        for x0, y0, x1, y1 in windows:
            x0, y0, x1, y1 = int(x0), int(y0), int(x1), int(y1)
            if x1 <= x0 or y1 <= y0:
                continue
            # padded indices: the window's centres span columns x0 + 1 .. x1, rows y0 + 1 .. y1
            r0, r1 = max(0, y0 + 1 - reach), min(hp, y1 + 1 + reach)
            c0, c1 = max(0, x0 + 1 - reach), min(wp, x1 + 1 + reach)
            rows = np.arange(r0, r1, dtype=float)
            cols = np.arange(c0, c1, dtype=float)
            dy = np.maximum(np.maximum(y0 + 1 - rows, rows - y1), 0.0)
            dx = np.maximum(np.maximum(x0 + 1 - cols, cols - x1), 0.0)
            box = np.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2)
            np.minimum(
                field_[r0:r1, c0:c1], box * (1.0 - FIELD_ROUNDING_REL) - const,
                out=field_[r0:r1, c0:c1],
            )  # fmt: skip
        field_.setflags(write=False)
        self._cache["bound_generation"] = gen
        self._cache["bound_field"] = field_
        return True

    def clearance_lower_bound_cells(self, xy_cells) -> np.ndarray:
        """(k,) lower bounds, in cells, on :meth:`clearance_cells` of cell-unit points (cheap:
        four look-ups in a cached distance transform per point).

        The clearance is 1-Lipschitz, so from any cell centre ``c`` it is at least
        ``B(c) - |p - c|`` with ``B`` the centre bound of :meth:`_centre_bound_field`; the
        bound is the largest of these over the four centres around ``p``. Non-finite points
        get ``-inf``, points outside the grid 0 (their clearance).
        """
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        out = np.full(len(p), -np.inf)
        if len(p) == 0:
            return out
        h, w = self.shape
        fin = np.all(np.isfinite(p), axis=1)
        q = np.where(fin[:, None], p, 0.0)
        field_ = self._centre_bound_field()
        # the centres (bx + 0.5, by + 0.5) and (bx + 1.5, by + 1.5) around q; padded index + 1
        b = np.clip(np.floor(q - 0.5).astype(np.int64), -1, [w - 1, h - 1])
        fx = q[:, 0] - b[:, 0] - 0.5
        fy = q[:, 1] - b[:, 1] - 0.5
        fx2, fy2 = fx * fx, fy * fy
        gx2, gy2 = (1.0 - fx) ** 2, (1.0 - fy) ** 2
        r, c = b[:, 1] + 1, b[:, 0] + 1
        best = field_[r, c] - np.sqrt(fx2 + fy2)
        np.maximum(best, field_[r, c + 1] - np.sqrt(gx2 + fy2), out=best)
        np.maximum(best, field_[r + 1, c] - np.sqrt(fx2 + gy2), out=best)
        np.maximum(best, field_[r + 1, c + 1] - np.sqrt(gx2 + gy2), out=best)
        outside = (q[:, 0] < 0) | (q[:, 0] > w) | (q[:, 1] < 0) | (q[:, 1] > h)
        best[outside] = np.minimum(best[outside], 0.0)
        out[fin] = best[fin]
        return out

    def cell_clearance_lower_bound_cells(self, xy_cells) -> np.ndarray:
        """(k,) lower bounds, in cells, on :meth:`clearance_cells` of cell-unit points, at or
        below :meth:`clearance_lower_bound_cells` (cheaper: one look-up per point).

        A point of the closed cell of centre ``c`` is at most ``sqrt(1/2)`` from ``c``, so its
        clearance is at least ``B(c) - sqrt(1/2)`` (``B`` the centre bound of
        :meth:`_centre_bound_field`), the term of ``c`` in
        :meth:`clearance_lower_bound_cells` at its smallest. Points outside the grid (or on
        its far edges) and non-finite points get ``-inf``.
        """
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        h, w = self.shape
        field_ = self._centre_bound_field()
        with np.errstate(invalid="ignore"):
            c = np.floor(p)
            inside = (c[:, 0] >= 0) & (c[:, 0] < w) & (c[:, 1] >= 0) & (c[:, 1] < h)
        ci = np.where(inside[:, None], c, -1.0).astype(np.int64)
        out = field_[ci[:, 1] + 1, ci[:, 0] + 1] - math.sqrt(0.5)
        out[~inside] = -np.inf
        return out

    def min_clearance_cells(self, xy_cells) -> Tuple[float, int]:
        """``(min, i)``: the exact minimum of :meth:`clearance_cells` over the points (cells) and
        the first point that attains it, as ``clearance_cells(xy_cells)`` gives them.

        Only the points whose lower bound (:meth:`clearance_lower_bound_cells`) does not
        exceed the minimum get the exact computation; the others have a larger clearance.
        The one-look-up bound (:meth:`cell_clearance_lower_bound_cells`, below the other)
        sorts the points out first: a first minimum from the 16 points of its smallest
        bounds, then the four-centre bound of only the points whose cell bound does not
        exceed it, and the exact clearance of those whose four-centre bound does not either
        (the 16 not twice). Every point of least clearance is among them (its bounds are at
        most the minimum), so the minimum and its first point are the same.
        """
        p = np.asarray(xy_cells, dtype=float).reshape(-1, 2)
        if len(p) == 0:
            raise ValueError("min_clearance of no points")
        cell = self.cell_clearance_lower_bound_cells(p)
        # a first minimum from the points of the smallest bounds, then every point whose
        # bounds do not exceed it (ties included, so that the first minimiser is found)
        first = np.argpartition(cell, min(16, len(p)) - 1)[:16]
        got = self.clearance_cells(p[first])
        m = float(got.min())
        near = np.nonzero(cell <= m)[0]
        near = near[self.clearance_lower_bound_cells(p[near]) <= m]
        known = np.zeros(len(p), dtype=bool)
        known[first] = True
        rest = near[~known[near]]
        cand = np.concatenate([first, rest])
        exact = np.concatenate([got, self.clearance_cells(p[rest])])
        m = float(exact.min())
        return m, int(cand[exact == m].min())

    def min_clearance(self, xy) -> Tuple[float, int]:
        """``(min, i)``: the minimum of :meth:`clearance` over the world points (metres, the
        same value as ``clearance(xy).min()``) and the first point of least clearance in
        cells, at a fraction of the cost (see :meth:`min_clearance_cells`)."""
        m, i = self.min_clearance_cells(self.world_to_cells(xy))
        return m * self.resolution, i

    def clearance(self, xy) -> np.ndarray:
        """(k,) metres from each world point to the nearest obstacle cell square.

        Exact Euclidean distance to the squares of the obstacle cells (``occupied``), with the
        outside of the grid counted as obstacle; 0.0 inside an obstacle cell or outside the grid.
        """
        return self.clearance_cells(self.world_to_cells(xy)) * self.resolution

    def distance_field(self) -> np.ndarray:
        """(H, W) metres from each cell centre to the nearest obstacle cell *centre*
        (exact Euclidean distance transform; the outside of the grid counts as obstacle)."""
        import cv2

        free = np.pad(~self.occupied, 1, constant_values=False).astype(np.uint8)
        d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return d[1:-1, 1:-1].astype(float) * self.resolution

    def is_free(self, xy) -> np.ndarray:
        """(k,) bool: the world point lies in a free cell of the grid."""
        c = np.floor(self.world_to_cells(xy)).astype(np.int64)
        h, w = self.shape
        ok = (c[:, 0] >= 0) & (c[:, 0] < w) & (c[:, 1] >= 0) & (c[:, 1] < h)
        out = np.zeros(len(c), dtype=bool)
        out[ok] = ~self.occupied[c[ok, 1], c[ok, 0]]
        return out


# ---------------------------------------------------------------------- constructors
def grid_shape(width, height, max_cells: Optional[int] = None) -> Tuple[int, int]:
    """``(width, height)`` as ints when the grid is not empty and has at most ``max_cells``
    cells (None: no bound), else :class:`~polytope_planner.errors.InvalidMapError` (checked
    before anything is allocated)."""
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError) as exc:
        raise InvalidMapError(
            "width/height must be integers, got %r x %r" % (width, height)
        ) from exc
    if w <= 0 or h <= 0:
        raise InvalidMapError("grid is empty: width=%r, height=%r" % (width, height))
    if max_cells is not None and w * h > max_cells:
        raise InvalidMapError(
            "grid of %d x %d = %d cells is larger than max_cells = %d" % (w, h, w * h, max_cells)
        )
    return w, h


def grid_from_occupancy(
    data,
    width: int,
    height: int,
    resolution: float,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    frame_id: str = "map",
    unknown_as_obstacle: bool = True,
    occupied_thresh: int = 65,
) -> GridMap:
    """A :class:`GridMap` from ``nav_msgs/OccupancyGrid``-style data.

    ``data`` is row-major from the origin (row 0 at the origin), values -1 (unknown) or 0..100;
    a cell is occupied when its value is ``>= occupied_thresh``; values outside -1..100 are
    treated as unknown. The values are kept in :attr:`GridMap.values` (int8; a value outside
    the int8 range, which no OccupancyGrid can carry, is kept as -1).
    """
    w, h = grid_shape(width, height)
    res = _validate_resolution(resolution)
    org = _validate_origin(origin)
    arr = np.asarray(data)
    if arr.size != w * h:
        raise InvalidMapError(
            "data has %d values but width x height = %d x %d = %d" % (arr.size, w, h, w * h)
        )
    number(occupied_thresh, "occupied_thresh", lo=0, hi=100)
    vals = arr.reshape(h, w).astype(np.int16)
    unknown = (vals < 0) | (vals > 100)
    occupied = (vals >= occupied_thresh) & ~unknown
    if unknown_as_obstacle:
        occupied = occupied | unknown
    a = arr.reshape(h, w)
    if a.dtype == np.int8:
        values = a.copy()
    else:
        values = np.where((a >= -128) & (a <= 127), vals, -1).astype(np.int8)
    return GridMap(occupied, unknown, res, org, frame_id, values=values)


def grid_from_image(
    image: np.ndarray,
    resolution: float,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
    mode: str = "trinary",
    frame_id: str = "map",
    unknown_as_obstacle: bool = True,
) -> GridMap:
    """A :class:`GridMap` from a map_server image (top row first), as map_server reads it.

    ``image`` is (H, W) or (H, W, C) uint8 with the channels in SDL's order (grey; grey +
    alpha; RGB; RGBA: alpha last); uint16 images keep their high byte, as SDL_image's
    ``png_set_strip_16`` does. The cell values are those of ROS Noetic's map_server
    (``image_loader.cpp``), kept in :attr:`GridMap.values`:

    - colour = mean of the channels as a double (alpha included in trinary mode; grey + alpha
      is read as RGBA, as SDL_image expands it), ``255 - colour`` when ``negate``;
    - raw: the colour truncated to a byte (int8 in the message: 128..255 wrap to -128..-1);
    - otherwise, with ``occ = (255 - colour) / 255``: 100 if ``occ > occupied_thresh``, else 0
      if ``occ < free_thresh``, else -1 in trinary mode or when the last channel of a
      multi-channel pixel is 0 (transparent; map_server reads the last byte of an RGB pixel,
      blue, as its alpha too), else ``trunc(1 + 98 * (occ - free_thresh) / (occupied_thresh -
      free_thresh))`` (scale mode: 1..99).

    A cell is occupied from the value 65 (costmap's usual threshold for scale maps; trinary
    maps hold only -1/0/100); values outside -1..100 (raw mode) are unknown.
    """
    _map_mode(mode)
    img = np.asarray(image)
    if img.ndim not in (2, 3) or img.size == 0:
        raise InvalidMapError("map image must be a non-empty 2D image, got shape %r" % (img.shape,))
    if img.dtype != np.uint8:
        if img.dtype == np.uint16:  # libpng's strip_16: the high byte
            img = (img >> 8).astype(np.uint8)
        else:
            if img.dtype.kind == "u":  # other unsigned depths: scale to 8 bits
                img = (img.astype(np.float64) * 255.0 / np.iinfo(img.dtype).max).round()
            img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] == 2:  # grey + alpha: SDL_image makes it RGBA
        img = img[:, :, [0, 0, 0, 1]]
    nch = img.shape[2]
    has_alpha = nch == 4
    # map_server averages every channel in trinary mode or without an alpha channel
    nav = nch - 1 if (has_alpha and mode != "trinary") else nch
    if nav == 1:
        csum = img[:, :, 0].astype(np.int64)
    else:
        csum = img[:, :, :nav].astype(np.int64).sum(axis=2)
    # value of each possible channel sum (the same double arithmetic as map_server), then one
    # table look-up per pixel
    colour = np.arange(255 * nav + 1, dtype=np.int64) / float(nav)
    if negate:
        colour = 255.0 - colour
    if mode == "raw":
        lut = np.trunc(colour).astype(np.uint8).view(np.int8)
        value = lut[csum]
    else:
        occ = (255.0 - colour) / 255.0
        full = occ > occupied_thresh
        empty = ~full & (occ < free_thresh)
        middle = ~full & ~empty
        lut = np.full(len(colour), -1, dtype=np.int8)
        lut[full] = 100
        lut[empty] = 0
        if mode == "scale" and middle.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                v = 1.0 + 98.0 * (occ[middle] - free_thresh) / (occupied_thresh - free_thresh)
            v = np.where(np.isfinite(v), v, -1.0)  # degenerate thresholds: unknown
            lut[middle] = np.clip(np.trunc(v), -1, 100).astype(np.int8)
        value = lut[csum]
        if mode == "scale" and nch > 1:
            value[middle[csum] & (img[:, :, nch - 1] == 0)] = -1  # alpha < 1
    value = value[::-1]  # image rows are top-down; grid row 0 is at the origin
    h, w = value.shape
    return grid_from_occupancy(
        value.ravel(), w, h, resolution, origin, frame_id, unknown_as_obstacle, 65
    )


def _read_image(path: str) -> np.ndarray:
    import cv2

    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise MapFileError("cannot read map image %r" % (path,))
    if img.ndim == 3:  # OpenCV gives BGR(A); map_server averages channels, keep alpha last
        if img.shape[2] == 3:
            img = img[:, :, ::-1]
        elif img.shape[2] == 4:
            img = img[:, :, [2, 1, 0, 3]]
    return img


def load_map_yaml(path: str, unknown_as_obstacle: bool = True, frame_id: str = "map") -> GridMap:
    """Load a map_server map (yaml + pgm/png).

    Keys: ``image`` (relative to the yaml; an absolute path that does not exist falls back to
    the file of that name beside the yaml, with a warning), ``resolution``, ``origin``
    ``[x, y, yaw]``, ``negate``, ``occupied_thresh``, ``free_thresh``, ``mode``
    (``trinary`` default, ``scale``, ``raw``).
    """
    import yaml

    try:
        with open(path) as f:
            meta = yaml.safe_load(f)
    except OSError as exc:
        raise MapFileError("cannot read map yaml %r: %s" % (path, exc)) from exc
    except yaml.YAMLError as exc:
        raise MapFileError("malformed map yaml %r: %s" % (path, exc)) from exc
    if not isinstance(meta, dict):
        raise MapFileError("map yaml %r is not a mapping: %r" % (path, meta))
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapFileError("map yaml %r lacks the key %r" % (path, key))
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise MapFileError("map yaml %r: image must be a file name, got %r" % (path, image))
    base = os.path.dirname(os.path.abspath(path))
    img_path = image if os.path.isabs(image) else os.path.join(base, image)
    if not os.path.exists(img_path):
        beside = os.path.join(base, os.path.basename(image))
        if os.path.isabs(image) and os.path.exists(beside):
            LOG.warning("map image %r not found; using %r beside the yaml %r", image, beside, path)
            img_path = beside
        else:
            raise MapFileError("map image %r of %r not found" % (image, path))
    mode = _map_mode(meta.get("mode", "trinary"), "map yaml %r: " % (path,))
    try:
        res = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = bool(int(meta.get("negate", 0)))
        occ_th = float(meta.get("occupied_thresh", 0.65))
        free_th = float(meta.get("free_thresh", 0.196))
    except (TypeError, ValueError) as exc:
        raise MapFileError("map yaml %r has a malformed value: %s" % (path, exc)) from exc
    img = _read_image(img_path)
    try:
        return grid_from_image(
            img, res, origin, negate, occ_th, free_th, mode, frame_id, unknown_as_obstacle
        )
    except InvalidMapError as exc:
        raise InvalidMapError("map %r: %s" % (path, exc)) from exc


def load_movingai_map(
    path: str,
    resolution: float = 0.05,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    frame_id: str = "map",
) -> GridMap:
    """Load a MovingAI ``.map`` grid (``type``/``height``/``width``/``map`` header).

    ``.``, ``G`` and ``S`` are passable, every other character is an obstacle. One character
    is one cell of ``resolution`` metres; the first text line is the top row (flipped so that
    row 0 is at the origin, like a map_server image).
    """
    try:
        with open(path) as f:
            lines = f.read().splitlines()
    except OSError as exc:
        raise MapFileError("cannot read MovingAI map %r: %s" % (path, exc)) from exc
    header = {}
    k = 0
    while k < len(lines) and lines[k].strip().lower() != "map":
        parts = lines[k].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        k += 1
    try:
        h, w = int(header["height"]), int(header["width"])
    except (KeyError, ValueError) as exc:
        raise MapFileError("MovingAI map %r has no valid height/width header" % (path,)) from exc
    rows = lines[k + 1 : k + 1 + h]
    if len(rows) != h or any(len(r) < w for r in rows):
        raise MapFileError("MovingAI map %r: expected %d rows of %d cells" % (path, h, w))
    chars = np.array([list(r[:w]) for r in rows])
    passable = np.isin(chars, list(MOVINGAI_PASSABLE))
    occ = ~passable[::-1]
    return GridMap(occ, np.zeros_like(occ), resolution, tuple(origin), frame_id)
