"""The polytope map as flat numpy arrays: the state of the incremental update.

:class:`MapArrays` holds a :class:`~polytope_planner.maps.polytope_map.PolytopeMap`'s
vertices (metres and cell units), bounds, regions, areas and portal pairs, so that
:func:`~polytope_planner.maps.incremental.update_polytope_map` finds the polytopes a change
touches in one numpy pass and makes the new map's arrays from the kept rows, with no pass
over the map in Python. Like the per-map indexes, an explicit object built from a map that
never modifies it.
"""

import math

import numpy as np
import shapely

from .gridmap import GridMap
from .polytope_map import PolytopeMap

__all__ = ["MapArrays", "shoelace_areas", "vertex_rows", "world_to_cells"]


def world_to_cells(grid: GridMap, xy: np.ndarray) -> np.ndarray:
    """World -> cell units, element by element (the same rounding for every copy of a
    vertex, whatever array it is in)."""
    c, s = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    x = xy[:, 0] - grid.origin[0]
    y = xy[:, 1] - grid.origin[1]
    if s == 0.0 and c == 1.0:
        return np.column_stack([x / grid.resolution, y / grid.resolution])
    return np.column_stack([(c * x + s * y) / grid.resolution, (c * y - s * x) / grid.resolution])


def vertex_rows(starts: np.ndarray, counts: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """The rows of the stacked vertices of the polytopes ``sel``, polytope by polytope."""
    c = counts[sel]
    if len(c) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.repeat(starts[sel] - (np.cumsum(c) - c), c) + np.arange(int(c.sum()))


def shoelace_areas(xy: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Signed area of each polygon of the stacked vertices ``xy`` (rows ``starts[k]`` to
    ``starts[k] + counts[k] - 1``)."""
    if len(counts) == 0:
        return np.zeros(0)
    nxt = np.arange(1, len(xy) + 1)
    nxt[starts + counts - 1] = starts
    cross = xy[:, 0] * xy[nxt, 1] - xy[nxt, 0] * xy[:, 1]
    return 0.5 * np.add.reduceat(cross, starts)


class MapArrays:
    """The polytope map as flat arrays, the state the incremental update works on.

    Built from a map and its grid in one pass over the polytopes and portals (a few ms on
    willow_2010's 7000 polytopes), or returned by an update for the map it made
    (:attr:`~polytope_planner.maps.incremental.MapUpdate.arrays`, from the kept rows and the
    rebuilt ones, :meth:`from_parts`), so that a chain of updates makes no pass over the
    whole map. Like a
    :class:`~polytope_planner.sequence.index.SequenceIndex` it is an explicit object that
    never modifies the map, and it serves that map only, as long as its ``polytopes`` and
    ``portals`` lists are not replaced or resized (:meth:`is_for`).

    Attributes
    ----------
    counts, starts : (n,) int arrays
        Number of vertices of each polytope and its first row in ``world`` / ``cells``.
    world, cells : (V, 2) arrays
        The stacked vertices in metres and in the grid's cell units.
    lo, hi : (n, 2) arrays
        Bounds of each polytope, cell units.
    region, area : (n,) arrays
        Region label and area (m^2) of each polytope.
    pi, pj : (m,) int arrays
        The polytopes of each portal.

    Examples
    --------
    >>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
    >>> grid = GridMap(np.zeros((2, 2), bool), np.zeros((2, 2), bool), 0.5)
    >>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])], [])
    >>> arrays = MapArrays(pm, grid)
    >>> arrays.is_for(pm, grid), arrays.hi.tolist(), arrays.area.tolist()
    (True, [[2.0, 2.0]], [1.0])
    """

    __slots__ = (
        "counts",
        "starts",
        "world",
        "cells",
        "lo",
        "hi",
        "region",
        "area",
        "pi",
        "pj",
        "_polytopes",
        "_portals",
        "_sizes",
        "_frame",
    )

    def __init__(self, pmap: PolytopeMap, grid: GridMap):
        polys = pmap.polytopes
        verts = [p.vertices for p in polys]
        counts = np.fromiter(map(len, verts), dtype=np.int64, count=len(verts))
        world = np.concatenate(verts) if verts else np.zeros((0, 2))
        region = np.fromiter((p.region for p in polys), dtype=np.int64, count=len(polys))
        ports = pmap.portals
        ij = np.fromiter(
            (x for q in ports for x in (q.i, q.j)), dtype=np.int64, count=2 * len(ports)
        )
        self._set(pmap, grid, counts, world, region, None, ij[0::2], ij[1::2])

    @classmethod
    def from_parts(cls, pmap, grid, counts, world, region, area, pi, pj, cells=None, bounds=None):
        """The arrays of ``pmap`` from their parts, as :meth:`__init__` would compute them
        (``cells`` and ``bounds`` computed when not given); not checked against ``pmap``."""
        out = cls.__new__(cls)
        out._set(pmap, grid, counts, world, region, area, pi, pj, cells, bounds)
        return out

    def _set(self, pmap, grid, counts, world, region, area, pi, pj, cells=None, bounds=None):
        self.counts = counts
        self.starts = np.cumsum(counts) - counts
        self.world = world
        self.cells = world_to_cells(grid, world) if cells is None else cells
        if bounds is not None:
            self.lo, self.hi = bounds
        elif len(counts):
            self.lo = np.minimum.reduceat(self.cells, self.starts)
            self.hi = np.maximum.reduceat(self.cells, self.starts)
        else:
            self.lo = self.hi = np.zeros((0, 2))
        self.region = region
        self.area = shoelace_areas(world, self.starts, counts) if area is None else area
        self.pi, self.pj = pi, pj
        self._polytopes, self._portals = pmap.polytopes, pmap.portals
        self._sizes = (len(pmap.polytopes), len(pmap.portals))
        self._frame = (grid.shape, grid.resolution, tuple(grid.origin))

    def is_for(self, pmap: PolytopeMap, grid: GridMap) -> bool:
        """Whether these are the arrays of ``pmap`` (the same lists, of the same sizes) in
        the cell units of ``grid`` (same shape, resolution and origin)."""
        return (
            pmap.polytopes is self._polytopes
            and pmap.portals is self._portals
            and (len(pmap.polytopes), len(pmap.portals)) == self._sizes
            and (grid.shape, grid.resolution, tuple(grid.origin)) == self._frame
        )

    def polygons(self, sel: np.ndarray) -> np.ndarray:
        """Shapely polygons of the polytopes ``sel``, cell units."""
        ring = np.repeat(np.arange(len(sel)), self.counts[sel])
        rows = vertex_rows(self.starts, self.counts, sel)
        return shapely.polygons(shapely.linearrings(self.cells[rows], indices=ring))
