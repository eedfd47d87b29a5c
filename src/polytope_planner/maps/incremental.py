"""Incremental polytope map: rebuild only the polytopes that a change of the grid touches.

:func:`update_polytope_map` turns the polytope map of ``old_grid`` into one of ``new_grid``
when the two differ in a window of cells (a live costmap under move_base changes in small
windows at several Hz). With the change ``C`` (the cells whose obstacle state differs, as a
box) and ``r = o_p`` in cells:

1. *window*: ``C`` is grown by the margin ``m`` (:func:`margin_cells`) into the box ``Z``,
   and ``Z`` by ``m`` again into the sub-grid ``S``;
2. *touched*: the old polytopes that meet ``Z`` grown by ``TOUCH_CELLS`` (one numpy pass over
   their bounding boxes, then an exact test of the few candidates); the others are kept as
   they are (the same :class:`~polytope_planner.maps.polytope_map.Polytope` objects, unless
   their region label changes);
3. *free space*: the new free space in the touched area is ``N = (D \\ Z) u (L n Z)``: ``D``
   the union of the touched polytopes, ``L n Z`` the exact eroded free space inside ``Z``
   (:func:`_exact_window`: the box minus every obstacle cell within ``r`` of it grown by
   ``r`` from outside, the arcs within ``arc_tolerance``, and minus the band of width ``r``
   along the grid's edge; no simplification), snapped to the ``SNAP_CELLS`` lattice of the
   full build. With ``min_obstacle_area > 0`` (small obstacles ignored, which only the full
   construction does) ``L`` is instead the full construction of ``S`` alone
   (:func:`~polytope_planner.maps.exact_space.exact_regions`, everything outside ``S`` an
   obstacle). When cells only
   became obstacles (none was freed) and no other obstacle cell (nor the grid's edge) is
   within the reach of a neck of them (:func:`_near_obstacles`), the new exact eroded free
   space is the old one minus the added cells grown by ``r``, so instead ``N = D \\ G``:
   ``G`` the added cells' rectangles grown by ``r`` from outside (the arcs within
   ``arc_tolerance``), the touched polytopes those within ``TOUCH_CELLS`` of ``G`` (fewer
   polytopes touched, and the old boundary kept where it was). Nearer to other
   obstacles the new passage is a neck, which a full build keeps exact while the old
   polytopes' boundary there may be simplified: ``Z`` is rebuilt;
4. *partition* and *adjacency*: ``N`` is partitioned as in a full build
   (:func:`~polytope_planner.maps.decomposition.convex_partition`, slivers dropped,
   :func:`~polytope_planner.maps.adjacency.find_portals`); the boundary between rebuilt and
   kept polytopes is an edge of a kept polytope on both sides (its vertices are vertices of
   ``N``, matched by their lattice coordinates), so the portals across it are found by
   vertex pairs and the partition stays edge-to-edge;
5. *regions*: the connected components of the new portal graph, labelled by decreasing
   area as in a full build (a change may split or join regions); new components smaller than
   ``min_region_area`` are dropped; the primary region as in a full build. When the old map
   was made by an update (its regions are then its components), they are patched from the
   old ones and the rebuilt area (:func:`_patched_components`) unless a region may have
   split there; otherwise the whole graph is searched. The labels are the update's
   ``components`` (:mod:`polytope_planner.maps.reuse`), which the indexes take.

Why the margin suffices. Clearance: the kept polytopes and ``D \\ Z`` lie outside ``Z``, at
least ``m > r`` (Chebyshev, so Euclidean too) from every changed cell, so their distance to
the obstacle squares is what it was, ``>= r``; ``L n Z`` keeps ``r`` (plus ``FAN_CELLS`` on
the straight sides) from every obstacle cell within ``r`` of ``Z`` and from the grid's
outside (the sub-grid's ``L``: from every obstacle square of ``S`` and from everything
outside ``S``, a superset of the grid's obstacles). Coverage: the
exact eroded free space changes only within ``r`` of ``C``; the full build's conservative
boundary is moved into the free space by at most the simplification (``SIMPLIFY_CELLS`` +
``PUSH_CELLS``) and the coarse arcs (``COARSE_ARC r``) beyond that, so outside ``Z`` the old
boundary is one of the new free space too (one cell more for the cell squares' round-off);
inside ``Z``, :func:`_exact_window` holds all of the exact eroded free space but the arcs'
slivers (more than a full build's conservative boundary), and a neck through ``Z`` stays
open as wide as it is. The sub-grid's ``L`` is the full construction of a grid whose
artificial frame is ``m`` away
from ``Z``, farther than anything the frame moves (its erosion ``r``, its simplification, its
arcs, the necks it forms with obstacles: a neck only keeps more detail). The budgets that a
full build shares over the map (the loss bound of the simplification, the arcs' area
budget) are those of ``S``: the same rules on a smaller map, not the same choices, so ``L``
differs from what a full build would give in the window by a few mm^2, never in clearance.
With cells only added, ``D \\ G`` keeps ``r`` from the old obstacles (``D`` did) and from the
added ones (``G`` holds every point nearer than ``r`` to them), and loses nothing of the
exact eroded free space that ``D`` held: its new boundary is the exact one within
``arc_tolerance``.

Falls back to a full build (:func:`~polytope_planner.maps.builder.build_polytope_map`,
``full_rebuild`` True, ``reason`` says why) when the grids differ in size, resolution, origin
or frame; when the options are not those the map was built with or not ``free_space:
exact``; when ``S`` covers more than ``MAX_LOCAL_SHARE`` of the grid (a full build is then
about as cheap); or when the local construction cannot guarantee the invariants (a kept
polytope's edge on the boundary of the rebuilt area is not an edge of a rebuilt one, the
local construction failed, or the old map is not edge-to-edge there).

The result is a new :class:`~polytope_planner.maps.polytope_map.PolytopeMap`; the old one is
never modified. Indices are stable (:func:`_slots`; :class:`MapUpdate`: ``kept``,
``changed``, ``kept_portals``): a kept polytope keeps its index, the rebuilt ones fill the
slots of the removed ones in increasing order, the extra ones appended; when fewer are made
than removed, the list shrinks and the last kept polytopes move down into the freed slots
left below the new length (the only kept polytopes whose index changes). The portals
likewise: a kept portal (both polytopes kept) keeps its index (a new object, ``i < j``,
where a polytope of it moved), the new ones, sorted by ``(i, j)``, fill the freed portal
slots, then are appended, the last kept ones moved down when fewer. So the indexes of the
new map (:meth:`polytope_planner.planner.MapIndex.updated`) copy nearly all of the old
ones' per-polytope and per-portal data as array slices. A kept polytope
whose region label changes (labels follow the areas) is a new object with the same arrays.
``stats`` as a full build's, where ``eroded_area`` is the old one corrected by the rebuilt
area's change, ``region_areas`` the polytopes' areas per region, and the counts of the
construction (``n_boundary_vertices``, ``n_dropped_obstacles``, ``n_vertices``) those of the
last full build; ``n_updates`` counts the updates since it.

Cost. The local steps cost what the rebuilt area costs (a 1 m change at 0.1 m: ``Z`` 22 x
22 cells, a few tens of polytopes; the exact window a few unions of small polygons, a
fraction of the full construction of a sub-grid, whose cost is mostly fixed whatever its
size); what is left is linear in the map but vectorised: the bounding boxes, the region
components (scipy, where they are not patched), copies of the map's lists (only the new
items and the few moved ones are Python objects made). The flat arrays of the map
(:class:`MapArrays`: vertices, bounds, regions, areas, portal pairs) come with each update
for the next one, so a chain of updates makes no pass over the whole map in Python; the
first update of a map builds them (a few ms on willow_2010).
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import cv2
import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InvalidParameterError, MapError
from ..options import MapBuildOptions
from .adjacency import find_portals
from .builder import PORTAL_TOL_CELLS, _without_slivers, build_polytope_map, polytopes_of
from .decomposition import convex_partition
from .exact_space import (
    COARSE_ARC,
    FAN_CELLS,
    PUSH_CELLS,
    SIMPLIFY_CELLS,
    exact_regions,
    grown_convex,
)
from .free_space import SNAP_CELLS
from .gridmap import GridMap
from .map_arrays import MapArrays, vertex_rows, world_to_cells
from .polytope_map import Polytope, PolytopeMap, Portal
from .reuse import RowGather
from .ring_repair import coverage_union

__all__ = [
    "MAX_LOCAL_SHARE",
    "MapArrays",
    "MapUpdate",
    "TOUCH_CELLS",
    "changed_window",
    "margin_cells",
    "update_polytope_map",
]

#: a change whose sub-grid ``S`` covers more than this share of the grid is rebuilt in full
MAX_LOCAL_SHARE = 0.25
#: old polytopes within this distance (cells) of the box ``Z`` (of the grown added cells
#: ``G``) count as touched: the kept ones stay strictly outside it, so no vertex of the local
#: construction lands on them
TOUCH_CELLS = 1e-3

Window = Tuple[int, int, int, int]  # (row0, col0, rows, cols)


@dataclass(frozen=True)
class MapUpdate:
    """The polytope map of a changed grid, made by :func:`update_polytope_map`.

    Attributes
    ----------
    polytope_map : PolytopeMap
        The new map (a new object; the old one is unchanged).
    kept : (n_old,) int array
        Per polytope of the old map, its index in the new map, or -1 where it was removed
        or rebuilt. A kept polytope has the same vertices and half-spaces (the same object
        unless its region label changed) and, after a local update, the same index, except
        the last ones moved down into freed slots when fewer polytopes were made than
        removed (see the module docstring).
    changed : (k,) int array
        The indices of the new map's new or rebuilt polytopes (increasing): the slots of
        the removed ones, lowest first, then appended ones.
    full_rebuild : bool
        The map was built from scratch (``kept`` all -1, ``changed`` every polytope).
    reason : str
        Why the update was a full build, or what the local update did.
    window : (row0, col0, rows, cols) or None
        The changed cell window (None when no cell changed).
    kept_portals : (m_old,) int array
        Per portal of the old map, its index in the new map, or -1 (removed or replaced);
        the same stable-index rule as ``kept``. A kept portal has the same edges and end
        points (the same object unless one of its polytopes moved).
    timings_ms : dict
        Wall time of each step, milliseconds (``total`` included).
    arrays : MapArrays or None
        The flat arrays of the new map, for the next update (None after a full build).
    fresh_polytopes, fresh_portals : int arrays or None
        The new indices whose polytope (portal) may be another object than the old map's at
        the same index: the new lists are copies of the old ones written at these indices
        only (see :mod:`polytope_planner.maps.reuse`); None after a full build.
    components : int array or None
        Per new polytope, the label of its portal component (see
        :mod:`polytope_planner.maps.reuse`): after a local update its region label (the
        regions are the components of the new portal graph, which the update computed);
        None after a full build or when no cell changed.
    """

    polytope_map: PolytopeMap
    kept: np.ndarray
    changed: np.ndarray
    full_rebuild: bool
    reason: str
    window: Optional[Window]
    kept_portals: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    timings_ms: Dict[str, float] = field(default_factory=dict)
    arrays: Optional["MapArrays"] = field(default=None, repr=False)
    fresh_polytopes: Optional[np.ndarray] = field(default=None, repr=False)
    fresh_portals: Optional[np.ndarray] = field(default=None, repr=False)
    components: Optional[np.ndarray] = field(default=None, repr=False)

    @property
    def n_rebuilt(self) -> int:
        """Number of new or rebuilt polytopes."""
        return int(len(self.changed))


def margin_cells(options: MapBuildOptions, resolution: float) -> int:
    """The margin (whole cells) by which the change is grown into the rebuilt box ``Z``,
    and ``Z`` into the sub-grid ``S`` (see the module docstring): the offset ``r``, the
    simplification's reach (``SIMPLIFY_CELLS + PUSH_CELLS``), the coarse arcs
    (``COARSE_ARC r``) and the arc tolerance, rounded up, plus one cell."""
    prm = options.resolved(resolution)
    r = prm["safety_offset"] / resolution
    arc = prm["arc_tolerance"] / resolution
    return int(math.ceil(r * (1.0 + COARSE_ARC) + SIMPLIFY_CELLS + PUSH_CELLS + arc)) + 1


def changed_window(old_grid: GridMap, new_grid: GridMap, unknown_as_obstacle: bool = True):
    """The smallest window ``(row0, col0, rows, cols)`` that holds every cell whose obstacle
    state (:meth:`~polytope_planner.maps.gridmap.GridMap.obstacle_mask`) differs between
    the two grids (of one shape), or None when none does.

    >>> a = GridMap(np.zeros((4, 5), bool), np.zeros((4, 5), bool), 0.1)
    >>> occ = np.zeros((4, 5), bool); occ[1, 2] = occ[2, 3] = True
    >>> changed_window(a, GridMap(occ, np.zeros((4, 5), bool), 0.1))
    (1, 2, 2, 2)
    """
    diff = old_grid.obstacle_mask(unknown_as_obstacle) != new_grid.obstacle_mask(
        unknown_as_obstacle
    )
    rows = np.nonzero(diff.any(axis=1))[0]
    if len(rows) == 0:
        return None
    cols = np.nonzero(diff.any(axis=0))[0]
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
    return (r0, c0, r1 - r0 + 1, c1 - c0 + 1)


# ---------------------------------------------------------------------- helpers
class _Lookup:
    """Exact world coordinates of the old vertices by their lattice key (cell coordinates
    on the ``SNAP_CELLS`` lattice)."""

    def __init__(self, cells: np.ndarray, world: np.ndarray):
        key = _lattice_keys(cells)
        self.keys, first = np.unique(key, return_index=True)
        self.world = world[first]

    def find(self, cells: np.ndarray) -> np.ndarray:
        """Per point, the row of :attr:`world` with its key, or -1."""
        key = _lattice_keys(cells)
        if len(self.keys) == 0:
            return np.full(len(key), -1, dtype=np.int64)
        pos = np.minimum(np.searchsorted(self.keys, key), len(self.keys) - 1)
        return np.where(self.keys[pos] == key, pos, -1)


def _lattice_keys(cells: np.ndarray) -> np.ndarray:
    """One key per point: its cell coordinates in ``SNAP_CELLS`` lattice steps (whole
    numbers, exact in floating point below 2^53 steps), as a complex number, which numpy
    sorts and searches lexicographically."""
    q = np.rint(np.asarray(cells, dtype=float).reshape(-1, 2) / SNAP_CELLS)
    key = np.empty(len(q), dtype=np.complex128)
    key.real, key.imag = q[:, 0], q[:, 1]
    return key


class _LocalFailure(Exception):
    """The local construction cannot guarantee the invariants (the message says why)."""


# ---------------------------------------------------------------------- entry point
def update_polytope_map(
    pmap: PolytopeMap,
    old_grid: GridMap,
    new_grid: GridMap,
    options: Optional[MapBuildOptions] = None,
    window: Optional[Window] = None,
    arrays: Optional["MapArrays"] = None,
) -> MapUpdate:
    """The polytope map of ``new_grid``, rebuilt only around where it differs from
    ``old_grid`` (see the module docstring).

    Parameters
    ----------
    pmap : PolytopeMap
        The map of ``old_grid`` (built by :func:`~polytope_planner.maps.builder.
        build_polytope_map` with ``options``, or by an earlier update); never modified.
    old_grid, new_grid : GridMap
    options : MapBuildOptions, optional
        The options ``pmap`` was built with (default ``MapBuildOptions()``).
    window : (row0, col0, rows, cols), optional
        The cells that changed (clipped to the grid); None: the difference of the grids'
        obstacle masks (:func:`changed_window`). Cells outside it must not differ.
    arrays : MapArrays, optional
        ``pmap``'s arrays (:attr:`MapUpdate.arrays` of the update that made it): spares a
        pass over the whole map; ignored unless :meth:`MapArrays.is_for` ``pmap``.

    Returns
    -------
    MapUpdate

    Raises
    ------
    InvalidParameterError
        A grid is not a :class:`GridMap`, ``pmap`` not a :class:`PolytopeMap`, ``options``
        not :class:`MapBuildOptions`, or ``window`` malformed.
    NoFreeSpaceError, OffsetTooLargeError
        As :func:`~polytope_planner.maps.builder.build_polytope_map` on ``new_grid``.
    """
    t0 = time.perf_counter()
    if options is None:
        options = MapBuildOptions()
    for g, name in ((old_grid, "old_grid"), (new_grid, "new_grid")):
        if not isinstance(g, GridMap):
            raise InvalidParameterError("%s must be a GridMap, got %r" % (name, type(g).__name__))
    if not isinstance(pmap, PolytopeMap):
        raise InvalidParameterError("pmap must be a PolytopeMap, got %r" % (type(pmap).__name__,))
    if not isinstance(options, MapBuildOptions):
        raise InvalidParameterError(
            "options must be MapBuildOptions, got %r" % (type(options).__name__,)
        )
    why = _incompatible(pmap, old_grid, new_grid, options)
    if why:
        return _full(pmap, new_grid, options, why, None, t0)
    uao = bool(options.unknown_as_obstacle)
    if window is None:
        window = changed_window(old_grid, new_grid, uao)
    else:
        window = _clip_window(window, new_grid.shape)
    if window is None:
        return _unchanged(pmap, new_grid, arrays, t0)
    m = margin_cells(options, new_grid.resolution)
    h, w = new_grid.shape
    r0, c0, nr, nc = window
    z = (max(r0 - m, 0), max(c0 - m, 0), min(r0 + nr + m, h), min(c0 + nc + m, w))
    s = (max(z[0] - m, 0), max(z[1] - m, 0), min(z[2] + m, h), min(z[3] + m, w))
    share = (s[2] - s[0]) * (s[3] - s[1]) / float(h * w)
    if share > MAX_LOCAL_SHARE:
        why = "the change's sub-grid covers %.0f %% of the grid (> %.0f %%)" % (
            100 * share,
            100 * MAX_LOCAL_SHARE,
        )
        return _full(pmap, new_grid, options, why, window, t0)
    try:
        return _local(pmap, old_grid, new_grid, options, window, z, s, arrays, t0)
    except _LocalFailure as exc:
        return _full(pmap, new_grid, options, str(exc), window, t0)


def _incompatible(pmap, old_grid, new_grid, options) -> str:
    """Why the map cannot be updated locally, or ''."""
    if old_grid.shape != new_grid.shape:
        return "the grid's size changed (%r -> %r)" % (old_grid.shape, new_grid.shape)
    if old_grid.resolution != new_grid.resolution:
        return "the grid's resolution changed (%r -> %r)" % (
            old_grid.resolution,
            new_grid.resolution,
        )
    if tuple(old_grid.origin) != tuple(new_grid.origin):
        return "the grid's origin changed (%r -> %r)" % (old_grid.origin, new_grid.origin)
    if old_grid.frame_id != new_grid.frame_id:
        return "the grid's frame changed (%r -> %r)" % (old_grid.frame_id, new_grid.frame_id)
    if options.free_space != "exact":
        return "free_space %r has no local update (only 'exact')" % (options.free_space,)
    if pmap.params and pmap.params != options.resolved(new_grid.resolution):
        return "the options differ from those the map was built with"
    if pmap.stats.get("n_portals_by_tolerance", 0):
        return "the map is not edge-to-edge (portals found by tolerance)"
    return ""


def _clip_window(window, shape) -> Optional[Window]:
    try:
        r0, c0, nr, nc = (int(v) for v in window)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            "window must be (row0, col0, rows, cols) integers, got %r" % (window,)
        ) from None
    if nr < 0 or nc < 0:
        raise InvalidParameterError("window must have rows, cols >= 0, got %r" % (window,))
    h, w = shape
    a0, b0 = max(r0, 0), max(c0, 0)
    a1, b1 = min(r0 + nr, h), min(c0 + nc, w)
    if a1 <= a0 or b1 <= b0:
        return None
    return (a0, b0, a1 - a0, b1 - b0)


def _ms(t: float) -> float:
    return 1e3 * (time.perf_counter() - t)


def _full(pmap, new_grid, options, reason, window, t0) -> MapUpdate:
    """The full build of ``new_grid`` as an update."""
    new = build_polytope_map(new_grid, options)
    timings = dict(new.timings_ms)
    timings["total"] = _ms(t0)
    return MapUpdate(
        polytope_map=new,
        kept=np.full(len(pmap.polytopes), -1, dtype=np.int64),
        changed=np.arange(len(new.polytopes), dtype=np.int64),
        full_rebuild=True,
        reason=reason,
        window=window,
        kept_portals=np.full(len(pmap.portals), -1, dtype=np.int64),
        timings_ms=timings,
    )


def _unchanged(pmap, grid, arrays, t0, window=None) -> MapUpdate:
    """No cell changed (in ``window``): a new map object holding the same polytopes and
    portals."""
    new = dataclasses.replace(
        pmap, polytopes=list(pmap.polytopes), portals=list(pmap.portals), timings_ms={}
    )
    if arrays is not None and arrays.is_for(pmap, grid):
        arrays = MapArrays.from_parts(
            new, grid, arrays.counts, arrays.world, arrays.region, arrays.area, arrays.pi, arrays.pj
        )
    else:
        arrays = None
    new.timings_ms["total"] = _ms(t0)
    return MapUpdate(
        polytope_map=new,
        kept=np.arange(len(pmap.polytopes), dtype=np.int64),
        changed=np.zeros(0, dtype=np.int64),
        full_rebuild=False,
        reason="no cell changed",
        window=window,
        kept_portals=np.arange(len(pmap.portals), dtype=np.int64),
        timings_ms=dict(new.timings_ms),
        arrays=arrays,
        fresh_polytopes=np.zeros(0, dtype=np.int64),
        fresh_portals=np.zeros(0, dtype=np.int64),
    )


# ---------------------------------------------------------------------- the local update
def _obstacles(grid: GridMap, unknown_as_obstacle: bool, box) -> np.ndarray:
    """The obstacle mask of the cells ``box`` (row0, col0, row1, col1) of ``grid``, as
    :meth:`~polytope_planner.maps.gridmap.GridMap.obstacle_mask` gives it."""
    occ = grid.occupied[box[0] : box[2], box[1] : box[3]]
    unk = grid.unknown[box[0] : box[2], box[1] : box[3]]
    return occ | unk if unknown_as_obstacle else occ & ~unk


def _local_free_space(grid: GridMap, options: MapBuildOptions, s) -> np.ndarray:
    """The exact eroded free space of the sub-grid ``s`` (row0, col0, row1, col1) of
    ``grid`` alone, in the grid's cell units: its regions, none dropped for their size."""
    obst = _obstacles(grid, options.unknown_as_obstacle, s)
    sub = GridMap(np.ascontiguousarray(obst), np.zeros_like(obst), grid.resolution)
    local = dataclasses.replace(options, min_region_area=0.0, robot=None)
    try:
        regions = exact_regions(sub, local).regions
    except MapError:  # no free cell, or no region left: no free space in the sub-grid
        return np.zeros(0, dtype=object)
    shift = np.array([float(s[1]), float(s[0])])
    return shapely.transform(regions, lambda c: c + shift)


def _new_polytopes(grid: GridMap, part, lookup: _Lookup, region: np.ndarray):
    """The rebuilt pieces (``part``, cell units) as polytopes in the map frame, and the
    world coordinates of ``part.coords``: the vertices of old polytopes keep their old
    world coordinates exactly (found by their lattice key), the others are converted."""
    edges = part.edges
    world = grid.cells_to_world(part.coords)
    hit = lookup.find(part.coords)
    world[hit >= 0] = lookup.world[hit[hit >= 0]]
    polys = polytopes_of(world, edges, region)
    return polys, world


def _bounds_near(arr: MapArrays, x0: float, y0: float, x1: float, y1: float, e: float):
    """Indices of the polytopes whose bounding boxes come within ``e`` of the box ``x0, y0,
    x1, y1`` (cell units): the candidates of an exact test."""
    return np.nonzero(
        (arr.lo[:, 0] <= x1 + e)
        & (arr.hi[:, 0] >= x0 - e)
        & (arr.lo[:, 1] <= y1 + e)
        & (arr.hi[:, 1] >= y0 - e)
    )[0]


def _touched(arr: MapArrays, z) -> Tuple[np.ndarray, np.ndarray]:
    """The old polytopes within ``TOUCH_CELLS`` of the box ``z`` (row0, col0, row1, col1):
    their indices and their polygons (cell units). One pass over the bounds, then an exact
    test of the candidates."""
    zx0, zy0, zx1, zy1 = float(z[1]), float(z[0]), float(z[3]), float(z[2])
    e = TOUCH_CELLS
    cand = _bounds_near(arr, zx0, zy0, zx1, zy1, e)
    if len(cand) == 0:
        return cand, np.zeros(0, dtype=object)
    geoms = arr.polygons(cand)
    near = shapely.intersects(geoms, shapely.box(zx0 - e, zy0 - e, zx1 + e, zy1 + e))
    return cand[near], geoms[near]


#: relative area difference (of the sum of the parts' areas) within which a coverage union
#: is taken for the union of the parts (round-off of the areas; a union that lost or doubled
#: a part differs by that part's area)
_COVERAGE_AREA_RTOL = 1e-9


def _components(n: int, i: np.ndarray, j: np.ndarray):
    """``(count, labels)``: the connected components of the graph on ``n`` nodes with the
    edges ``i[r] - j[r]``, from its compressed rows made directly (the checks and
    conversions of a coo_matrix cost several times the search)."""
    # 16-bit keys when they fit: numpy sorts them by radix, in linear time
    order = np.argsort(i.astype(np.uint16) if n <= 1 << 16 else i, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(i, minlength=n), out=indptr[1:])
    graph = csr_matrix(
        (np.ones(len(i), dtype=np.int8), j[order].astype(np.int32), indptr), shape=(n, n)
    )
    return connected_components(graph, directed=True, connection="weak")


def _small_components(n: int, i: np.ndarray, j: np.ndarray) -> Tuple[int, np.ndarray]:
    """``(count, labels)``: the connected components of a small graph (``n`` nodes, edges
    ``i[r] - j[r]``) by union-find in Python: for the few tens of nodes of a rebuilt area a
    fraction of the fixed cost of a sparse-graph search (:func:`_components`). Labels in order
    of each component's first node."""
    parent = list(range(n))
    for a, b in zip(i.tolist(), j.tolist()):
        while parent[a] != a:
            parent[a] = a = parent[parent[a]]
        while parent[b] != b:
            parent[b] = b = parent[parent[b]]
        if a != b:
            parent[max(a, b)] = min(a, b)
    labels = [0] * n
    count = 0
    for k in range(n):  # a root is its set's lowest node: it comes first
        root = k
        while parent[root] != root:
            root = parent[root]
        if root == k:
            labels[k] = count
            count += 1
        else:
            labels[k] = labels[root]
    return count, np.array(labels, dtype=np.int64)


def _patched_components(
    kept_label, seam_kept, seam_piece, new_i, new_j, n_new: int, touched_label
) -> Optional[Tuple[int, np.ndarray]]:
    """``(count, labels)`` of the new portal graph (nodes: the kept polytopes, then the
    ``n_new`` rebuilt pieces), from the old map's components and the rebuilt area only, or
    None when a component may have split (then the whole graph is searched,
    :func:`_components`).

    ``kept_label``: per kept polytope its old component (a local update's region labels are
    the components of its portal graph); ``seam_kept``, ``seam_piece``: the seam portals'
    kept polytope and piece; ``new_i``, ``new_j``: the portals between pieces;
    ``touched_label``: the old components of the touched polytopes. An old component that
    lost no polytope is a component still. One that lost some stays connected when its kept
    polytopes next to the rebuilt area (its seam) are joined through the pieces: an old path
    between two of its kept polytopes leaves and re-enters the kept ones at seam polytopes,
    which the pieces join. Components joined through pieces are one, and pieces that reach no
    seam make new components. So the graph searched is that of the pieces and the seam
    polytopes (some tens of nodes), then that of the old labels and those local sets
    (:func:`_small_components`)."""
    n_lab = int(max(kept_label.max(initial=-1), touched_label.max(initial=-1))) + 1
    seam_nodes, seam_of = np.unique(seam_kept, return_inverse=True)
    seam_of = seam_of.reshape(-1)
    n_loc = n_new + len(seam_nodes)
    if n_loc:
        n_lc, lc = _small_components(
            n_loc,
            np.concatenate([new_i, seam_piece]).astype(np.int64),
            np.concatenate([new_j, n_new + seam_of]).astype(np.int64),
        )
    else:
        n_lc, lc = 0, np.zeros(0, dtype=np.int64)
    lab_s, comp_s = kept_label[seam_nodes], lc[n_new:]
    lost = np.zeros(n_lab, dtype=bool)
    lost[touched_label] = True
    if len(lab_s) and not lost[lab_s].all():
        return None  # a seam polytope outside the touched components: labels not components
    # every component that lost polytopes has its seam in one local set, or no kept one left
    order = np.lexsort((comp_s, lab_s))
    ls, cs = lab_s[order], comp_s[order]
    if np.any((ls[1:] == ls[:-1]) & (cs[1:] != cs[:-1])):
        return None
    has_seam = np.zeros(n_lab, dtype=bool)
    has_seam[lab_s] = True
    n_kept = np.bincount(kept_label, minlength=n_lab)
    if np.any(lost & ~has_seam & (n_kept > 0)):
        return None
    # the seam's old labels and the local sets, joined by the seam (an old label without a
    # seam keeps its own number); then numbered over the used ones
    labs, lab_of = np.unique(lab_s, return_inverse=True)
    n_u = len(labs)
    n_j, cj = _small_components(n_u + n_lc, lab_of.reshape(-1), n_u + comp_s)
    lab_map = np.arange(n_lab, dtype=np.int64)
    lab_map[labs] = n_lab + cj[:n_u]
    comp = np.concatenate([lab_map[kept_label], n_lab + cj[n_u + lc[:n_new]]])
    used = np.zeros(n_lab + n_j, dtype=bool)
    used[comp] = True
    rank = np.cumsum(used) - 1
    return int(rank[-1]) + 1 if len(rank) else 0, rank[comp]


def _first_nodes(labels: np.ndarray, count: int) -> np.ndarray:
    """(count,) the first node of each label of ``labels`` (labels ``0..count-1``, each
    used): where the running maximum grows when the labels come in order of first appearance
    (as scipy numbers components), else by a stable sort."""
    top = np.maximum.accumulate(labels) if len(labels) else labels
    grows = np.ones(len(labels), dtype=bool)
    grows[1:] = top[1:] != top[:-1]
    first = np.flatnonzero(grows)
    if len(labels) and labels[0] == 0 and len(first) == count and top[-1] == count - 1:
        return first  # each step of the running maximum is +1: a new label's first node
    # a stable sort by label (16-bit keys, sorted by radix, when they fit): each label's
    # first node heads its run
    keys = labels.astype(np.uint16) if count <= 1 << 16 else labels
    order = np.argsort(keys, kind="stable")
    head = np.ones(len(order), dtype=bool)
    head[1:] = keys[order][1:] != keys[order][:-1]
    return order[head]


def _polytope_union(polygons: np.ndarray):
    """The union of ``polygons``, polytopes of one map (interiors disjoint, edge-to-edge
    where they meet): their coverage union (GEOS dissolves the shared edges, a tenth of the
    cost of an overlay union) when it is a valid geometry of their total area, else (a
    T-junction between them, which a coverage union does not dissolve) their overlay
    union."""
    cover = coverage_union(polygons)  # an overlay union already where GEOS rejects it
    if shapely.is_valid(cover):
        total = float(shapely.area(polygons).sum())
        if abs(float(shapely.area(cover)) - total) <= _COVERAGE_AREA_RTOL * max(total, 1.0):
            return cover
    return shapely.union_all(polygons)


def _polygon_parts(geom) -> np.ndarray:
    """The polygons of ``geom`` with a positive area."""
    parts = shapely.get_parts(geom)
    return parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) > 0)]


def _rebuilt_area(arr: MapArrays, grid: GridMap, options, z, s, timings):
    """Cells were freed (or added near obstacles): the touched polytopes are those that meet
    the box ``z``, and the new free space of the area ``N = (D \\ Z) u (L n Z)`` (see the
    module docstring): ``L n Z`` by :func:`_exact_window`, or, when obstacles smaller than
    ``min_obstacle_area`` are ignored (which only the full construction does), from the
    full construction of the sub-grid ``s`` (:func:`_local_free_space`).
    Returns ``(touched, their polygons, the polygons of N)``."""
    t = time.perf_counter()
    box = shapely.box(float(z[1]), float(z[0]), float(z[3]), float(z[2]))
    hit, tg = _touched(arr, z)
    outside = np.zeros(0, dtype=object)
    if len(hit):
        outside = np.array([shapely.difference(_polytope_union(tg), box)], dtype=object)
    timings["touched"] = _ms(t)
    t = time.perf_counter()
    if options.min_obstacle_area > 0:
        free = _local_free_space(grid, options, s)
        inside = shapely.intersection(free, box) if len(free) else free
    else:
        inside = _exact_window(grid, options, z)
    timings["free_space"] = _ms(t)
    t = time.perf_counter()
    both = np.concatenate([outside, inside])
    both = both[~shapely.is_empty(both)] if len(both) else both
    parts = np.zeros(0, dtype=object)
    if len(both):
        parts = _polygon_parts(shapely.union_all(both, grid_size=SNAP_CELLS))
    timings["merge"] = _ms(t)
    return hit, tg, parts


def _exact_window(grid: GridMap, options: MapBuildOptions, z) -> np.ndarray:
    """The exact eroded free space of ``grid`` inside the box ``z`` (row0, col0, row1, col1),
    cell units, as an array of at most one geometry: the box minus every obstacle cell
    within ``r`` of it grown by ``r`` (the cells' rectangles, :func:`_cell_rectangles`,
    grown from outside by :func:`~polytope_planner.maps.exact_space.grown_convex`: straight
    sides ``r + FAN_CELLS`` away, the arcs within ``arc_tolerance``), and minus the band of
    width ``r + FAN_CELLS`` along the grid's edge (the outside of the grid is an obstacle).

    No simplification, so no budget shared with the rest of the map: ``L n Z`` holds
    every point of the exact eroded free space in ``Z`` but the arcs' slivers (at most
    ``arc_tolerance`` deep), more than the full construction's conservative boundary, and
    a neck through ``Z`` stays open exactly as wide as it is. Costs a few unions of small
    polygons, a fraction of the full construction of the sub-grid (whose cost is mostly
    fixed, whatever its size)."""
    prm = options.resolved(grid.resolution)
    res = grid.resolution
    r = prm["safety_offset"] / res
    h, w = grid.shape
    k = int(math.ceil(r)) + 1  # the obstacle cells within r of z
    b = (max(z[0] - k, 0), max(z[1] - k, 0), min(z[2] + k, h), min(z[3] + k, w))
    e = r + FAN_CELLS
    area = shapely.box(float(z[1]), float(z[0]), float(z[3]), float(z[2]))
    if z[0] < e or z[1] < e or z[2] > h - e or z[3] > w - e:  # near the grid's edge
        area = shapely.intersection(area, shapely.box(e, e, w - e, h - e))
    mask = _obstacles(grid, options.unknown_as_obstacle, b)
    if mask.any() and not area.is_empty:
        rect = _cell_rectangles(mask)
        rect[:, [0, 2]] += b[1]
        rect[:, [1, 3]] += b[0]
        if r > 0:
            rings = [
                np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
                for x0, y0, x1, y1 in rect.tolist()
            ]  # counter-clockwise: the obstacle on the left
            grown = grown_convex(rings, r, prm["arc_tolerance"] / res)
        else:
            grown = shapely.box(rect[:, 0], rect[:, 1], rect[:, 2], rect[:, 3])
        area = shapely.difference(area, shapely.union_all(grown))
    if area.is_empty:
        return np.zeros(0, dtype=object)
    return np.array([area], dtype=object)


def _cell_rectangles(mask: np.ndarray) -> np.ndarray:
    """``mask`` (rows, cols) as disjoint rectangles of cells ``(x0, y0, x1, y1)``: the runs
    of each row, merged with the same run of the rows below."""
    pad = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    pad[:, 1:-1] = mask
    step = np.diff(pad, axis=1)
    y, x0 = np.nonzero(step == 1)
    _, x1 = np.nonzero(step == -1)
    order = np.lexsort((y, x1, x0))
    y, x0, x1 = y[order], x0[order], x1[order]
    new = np.ones(len(y), dtype=bool)
    new[1:] = (x0[1:] != x0[:-1]) | (x1[1:] != x1[:-1]) | (y[1:] != y[:-1] + 1)
    first = np.nonzero(new)[0]
    last = np.append(first[1:], len(y)) - 1
    return np.column_stack([x0[first], y[first], x1[first], y[last] + 1]).astype(float)


def _near_obstacles(old_grid: GridMap, uao: bool, added: np.ndarray, corner, prm) -> bool:
    """Whether an old obstacle cell (or the outside of the grid) is within the reach of a
    neck of the ``added`` cells (the window's mask, its cell (0, 0) at ``corner``): within
    ``2 r + 2 arc_tolerance + SIMPLIFY_CELLS + PUSH_CELLS`` (cells, Chebyshev, rounded up).
    A full build keeps such a passage exact (no simplification, a tangent across it); the
    old polytopes' boundary there may be simplified by up to ``SIMPLIFY_CELLS +
    PUSH_CELLS``, which may narrow or close the new passage, so it is rebuilt from the
    sub-grid instead of cut."""
    res = prm["resolution"]
    r = prm["safety_offset"] / res
    reach = 2 * r + 2 * prm["arc_tolerance"] / res + SIMPLIFY_CELLS + PUSH_CELLS
    k = int(math.ceil(reach)) + 1
    h, w = old_grid.shape
    r0, c0 = corner
    nr, nc = added.shape
    box = (r0 - k, c0 - k, r0 + nr + k, c0 + nc + k)
    if box[0] < 0 or box[1] < 0 or box[2] > h or box[3] > w:
        return True  # the outside of the grid is an obstacle
    mask = np.zeros((nr + 2 * k, nc + 2 * k), dtype=np.uint8)
    mask[k : k + nr, k : k + nc] = added
    grown = cv2.dilate(mask, np.ones((2 * k + 1, 2 * k + 1), dtype=np.uint8)).astype(bool)
    return bool(np.any(grown & _obstacles(old_grid, uao, box)))


def _cut_area(arr: MapArrays, added: np.ndarray, corner, prm, timings):
    """Cells became obstacles (``added``: the window's mask, its cell (0, 0) at ``corner``
    (row, col)) and none was freed: the new exact eroded free space is the old one minus
    the added cells grown by ``r``, so ``N = D \\ G`` with ``G`` their rectangles grown
    by ``r`` from outside (:func:`~polytope_planner.maps.exact_space.grown_convex`: the
    arcs within ``arc_tolerance``), ``D`` the union of the polytopes within ``TOUCH_CELLS``
    of ``G`` (the others keep their clearance: ``G`` holds every point nearer than ``r``
    to an added cell). Returns ``(touched, their polygons, the polygons of N)``."""
    t = time.perf_counter()
    res = prm["resolution"]
    r = prm["safety_offset"] / res
    rect = _cell_rectangles(added)
    rect[:, [0, 2]] += corner[1]
    rect[:, [1, 3]] += corner[0]
    x0, y0, x1, y1 = rect.T
    rings = [
        np.array([[a, b], [c, b], [c, d], [a, d]]) for a, b, c, d in rect.tolist()
    ]  # counter-clockwise: the obstacle on the left
    if r > 0:
        grown = grown_convex(rings, r, prm["arc_tolerance"] / res)
    else:
        grown = shapely.box(x0, y0, x1, y1)
    cut = shapely.union_all(grown)
    timings["free_space"] = _ms(t)
    t = time.perf_counter()
    e = TOUCH_CELLS
    cand = _bounds_near(arr, *shapely.bounds(cut).tolist(), e)
    hit, tg = cand, np.zeros(0, dtype=object)
    if len(cand):
        geoms = arr.polygons(cand)
        near = shapely.dwithin(geoms, cut, e)
        hit, tg = cand[near], geoms[near]
    timings["touched"] = _ms(t)
    t = time.perf_counter()
    parts = np.zeros(0, dtype=object)
    if len(hit):
        parts = _polygon_parts(shapely.difference(_polytope_union(tg), cut, grid_size=SNAP_CELLS))
    timings["merge"] = _ms(t)
    return hit, tg, parts


def _local(pmap, old_grid, grid: GridMap, options, window, z, s, arrays, t0) -> MapUpdate:
    """The local update (see the module docstring); raises :class:`_LocalFailure`."""
    timings: Dict[str, float] = {}
    t = time.perf_counter()
    res = grid.resolution
    prm = options.resolved(res)
    arr = arrays if arrays is not None and arrays.is_for(pmap, grid) else MapArrays(pmap, grid)
    n_old = len(pmap.polytopes)
    timings["arrays"] = _ms(t)

    # -- the touched polytopes and the new free space N of the area they cover
    uao = options.unknown_as_obstacle
    r0, c0, nr, nc = window
    wbox = (r0, c0, r0 + nr, c0 + nc)
    before, after = _obstacles(old_grid, uao, wbox), _obstacles(grid, uao, wbox)
    if np.array_equal(before, after):
        return _unchanged(pmap, grid, arr, t0, window)
    added = after & ~before
    if np.any(before & ~after):  # cells freed: the exact free space of the sub-grid
        hit, tg, parts = _rebuilt_area(arr, grid, options, z, s, timings)
        how = "cells freed: the window's exact free space"
    elif _near_obstacles(old_grid, uao, added, (r0, c0), prm):
        hit, tg, parts = _rebuilt_area(arr, grid, options, z, s, timings)
        how = "cells added near obstacles: the window's exact free space"
    else:  # cells added away from the others: the grown cells cut out of the touched area
        hit, tg, parts = _cut_area(arr, added, (r0, c0), prm, timings)
        how = "cells added: the grown cells cut out"
    touched = np.zeros(n_old, dtype=bool)
    touched[hit] = True
    rows = vertex_rows(arr.starts, arr.counts, hit)
    lookup = _Lookup(arr.cells[rows], arr.world[rows])
    old_area = float(shapely.area(tg).sum()) if len(hit) else 0.0
    new_area = float(shapely.area(parts).sum()) if len(parts) else 0.0

    # -- partition and portals of the rebuilt area, as in a full build
    t = time.perf_counter()
    part = seg = None
    n_new = 0
    if len(parts):
        coords, pieces, part_of = convex_partition(parts, options.decomposition)
        if len(pieces):
            part = _without_slivers(parts, coords, pieces, part_of)
            seg = find_portals(
                part.edges, part.coords, tol=PORTAL_TOL_CELLS, boundary=part.boundary
            )
            if seg.n_by_tolerance or seg.n_unmatched:
                raise _LocalFailure("the rebuilt partition is not edge-to-edge")
            n_new = len(part.edges.counts)
    timings["partition"] = _ms(t)

    # -- the seam: each portal between a kept and a touched polytope becomes one between the
    # kept polytope and the rebuilt one that has its edge
    t = time.perf_counter()
    ti, tj = touched[arr.pi], touched[arr.pj]
    keep_idx = np.nonzero(~touched)[0]
    n_keep = len(keep_idx)
    prov = np.full(n_old, -1, dtype=np.int64)  # old index -> index among kept + rebuilt
    prov[keep_idx] = np.arange(n_keep)
    seam = _seam(pmap, arr, part, np.nonzero(ti != tj)[0], tj)
    seam_i = prov[seam[0]]
    seam_j = n_keep + seam[1]
    both_kept = np.nonzero(~ti & ~tj)[0]
    timings["seam"] = _ms(t)

    # -- regions: connected components of the new portal graph, by decreasing area
    t = time.perf_counter()
    n_tot = n_keep + n_new
    if n_tot == 0:
        raise _LocalFailure("no free space left")
    new_piece_area = np.zeros(0)
    pi_new = pj_new = np.zeros(0, dtype=np.int64)
    if seg is not None:
        pi_new, pj_new = seg.i, seg.j
        e = part.edges
        c = part.coords
        x0, y0, x1, y1 = c[e.u, 0], c[e.u, 1], c[e.v, 0], c[e.v, 1]
        new_piece_area = 0.5 * np.bincount(e.piece, weights=x0 * y1 - x1 * y0) * res * res
    patched = None
    if pmap.stats.get("n_updates", 0) > 0:  # a local update's regions: its components
        patched = _patched_components(
            arr.region[keep_idx], seam_i, seam[1], pi_new, pj_new, n_new, arr.region[hit]
        )
    if patched is None:
        gi = np.concatenate([prov[arr.pi[both_kept]], seam_i, n_keep + pi_new])
        gj = np.concatenate([prov[arr.pj[both_kept]], seam_j, n_keep + pj_new])
        n_comp, comp = _components(n_tot, gi, gj)
    else:
        n_comp, comp = patched
    area = np.concatenate([arr.area[keep_idx], new_piece_area])
    comp_area = np.bincount(comp, weights=area, minlength=n_comp)
    has_new = np.zeros(n_comp, dtype=bool)
    has_new[comp[n_keep:]] = True
    alive = ~(has_new & (comp_area < max(prm["min_region_area"], 1e-9 * res * res)))
    if not alive.any():
        raise _LocalFailure("no free region left")
    first = _first_nodes(comp, n_comp)
    live = np.nonzero(alive)[0]
    order = live[np.lexsort((first[live], -comp_area[live]))]
    label = np.full(n_comp, -1, dtype=np.int64)
    label[order] = np.arange(len(order))
    node_label = label[comp]
    node_alive = node_label >= 0
    timings["regions"] = _ms(t)

    # -- output: stable indices (see :func:`_slots`): the kept polytopes stay where they
    # were (the same objects where their label holds), the rebuilt ones fill the slots of the
    # removed ones
    t = time.perf_counter()
    polys = pmap.polytopes
    alive_k = node_alive[:n_keep]
    src = keep_idx[alive_k]
    labs = node_label[:n_keep][alive_k]
    alive_new = node_alive[n_keep:]
    n_live_new = int(alive_new.sum())
    kept_at, new_at, moved_from, moved_to = _slots(n_old, src, n_live_new)
    n_out = len(src) + n_live_new
    out = list(polys[:n_out]) if n_out <= n_old else list(polys) + [None] * (n_out - n_old)
    for a, b in zip(moved_to.tolist(), moved_from.tolist()):
        out[a] = polys[b]
    relabel = np.nonzero(labs != arr.region[src])[0]
    for at, k, lab in zip(kept_at[relabel].tolist(), src[relabel].tolist(), labs[relabel].tolist()):
        out[at] = _relabelled(polys[k], lab)
    kept = np.full(n_old, -1, dtype=np.int64)
    kept[src] = kept_at
    final = np.full(n_tot, -1, dtype=np.int64)  # node (kept, then rebuilt) -> new index
    final[np.nonzero(alive_k)[0]] = kept_at
    final[n_keep + np.nonzero(alive_new)[0]] = new_at
    new_world = np.zeros((0, 2))
    if n_new:
        new_polys, new_world = _new_polytopes(grid, part, lookup, node_label[n_keep:])
        for a, q in zip(new_at.tolist(), (q for q, v in zip(new_polys, alive_new) if v)):
            out[a] = q
    changed = np.sort(new_at)
    fresh_polys = np.unique(np.concatenate([moved_to, kept_at[relabel], new_at]).astype(np.int64))
    ports, kept_portals, pi, pj, fresh_ports = _new_portals(
        pmap, arr, part, seg, seam, both_kept, prov, final, n_keep, new_world
    )
    timings["output"] = _ms(t)

    # -- primary region, stats, the arrays of the new map
    t = time.perf_counter()
    primary, robot_region = _primary(grid, options, arr, src, labs, part, node_label[n_keep:])
    stats = _stats(pmap, old_grid, grid, options, window, out, ports)
    _region_stats(stats, area[node_alive], node_label[node_alive])
    eroded = pmap.stats.get("eroded_area", 0.0) + (new_area - old_area) * res * res
    stats["eroded_area"] = float(max(eroded, 0.0))
    covered = stats["covered_area"]
    stats["coverage_ratio"] = covered / stats["eroded_area"] if stats["eroded_area"] > 0 else 0.0
    stats["robot_region"] = robot_region
    stats["n_dropped_slivers"] = int(pmap.stats.get("n_dropped_slivers", 0)) + (
        part.n_slivers if part is not None else 0
    )
    new_map = PolytopeMap(
        polytopes=out,
        portals=ports,
        primary_region=primary,
        frame_id=grid.frame_id,
        safety_offset=options.safety_offset,
        params=prm,
        stats=stats,
    )
    timings["stats"] = _ms(t)
    t = time.perf_counter()
    # per new index, its row among the old polytopes then the rebuilt pieces
    comb = np.empty(n_out, dtype=np.int64)
    comb[kept_at] = src
    comb[new_at] = n_old + np.nonzero(alive_new)[0]
    node = np.empty(n_out, dtype=np.int64)
    node[kept_at] = np.nonzero(alive_k)[0]
    node[new_at] = n_keep + np.nonzero(alive_new)[0]
    counts_all, lo_all, hi_all = arr.counts, arr.lo, arr.hi
    w_new = c_new = np.zeros((0, 2))
    new_starts = np.zeros(0, dtype=np.int64)
    if n_new:
        e = part.edges
        w_new = new_world[e.u]
        c_new = world_to_cells(grid, w_new)
        new_starts = e.starts
        counts_all = np.concatenate([counts_all, e.counts])
        lo_all = np.concatenate([lo_all, np.minimum.reduceat(c_new, e.starts)])
        hi_all = np.concatenate([hi_all, np.maximum.reduceat(c_new, e.starts)])
    # the vertex rows: the kept polytopes' copied in runs of slices (stable indices: nearly
    # all at home), the new pieces' from their own arrays
    counts = counts_all[comb]
    rows = RowGather(np.where(comb < n_old, comb, n_old - 1 - comb), arr.starts, new_starts, counts)
    # np.take: a tenth of the cost of fancy indexing of (k, 2) rows
    new_arrays = MapArrays.from_parts(
        new_map,
        grid,
        counts,
        rows.take(arr.world, w_new),
        node_label[node],
        area[node],
        pi,
        pj,
        rows.take(arr.cells, c_new),
        (np.take(lo_all, comb, axis=0), np.take(hi_all, comb, axis=0)),
    )
    timings["arrays"] += _ms(t)
    timings["total"] = _ms(t0)
    new_map.timings_ms.update(timings)
    return MapUpdate(
        polytope_map=new_map,
        kept=kept,
        changed=changed,
        full_rebuild=False,
        reason="local (%s): %d of %d polytopes rebuilt into %d"
        % (how, len(hit), n_old, len(changed)),
        window=window,
        kept_portals=kept_portals,
        timings_ms=timings,
        arrays=new_arrays,
        fresh_polytopes=fresh_polys,
        fresh_portals=fresh_ports,
        components=new_arrays.region,
    )


def _seam(pmap, arr: MapArrays, part, seam: np.ndarray, tj: np.ndarray):
    """For the old portals ``seam`` between a kept and a touched polytope (``tj``: the
    second one is touched): ``(kept polytope, rebuilt piece, its edge in the kept one, in
    the piece, edge start, edge end)`` arrays; the segment runs along the kept polytope's
    edge. Raises :class:`_LocalFailure` where a seam edge is not exactly a boundary edge of
    one rebuilt piece."""
    empty = np.zeros(0, dtype=np.int64)
    if len(seam) == 0:
        return empty, empty, empty, empty, np.zeros((0, 2)), np.zeros((0, 2))
    if part is None:
        raise _LocalFailure("a kept polytope's edge on the rebuilt area has no neighbour")
    u = np.where(tj[seam], arr.pi[seam], arr.pj[seam])
    eu = np.array(
        [pmap.portals[k].edge_of(int(x)) for k, x in zip(seam.tolist(), u.tolist())],
        dtype=np.int64,
    )
    ra = arr.starts[u] + eu
    rb = arr.starts[u] + (eu + 1) % arr.counts[u]
    wa, wb = arr.world[ra], arr.world[rb]
    pa = np.array([pmap.portals[k].a for k in seam.tolist()])
    pb = np.array([pmap.portals[k].b for k in seam.tolist()])
    full = (np.all(pa == wa, axis=1) & np.all(pb == wb, axis=1)) | (
        np.all(pa == wb, axis=1) & np.all(pb == wa, axis=1)
    )
    if not full.all():
        raise _LocalFailure("the map is not edge-to-edge at the rebuilt area")
    vkeys = _lattice_keys(part.coords)
    vorder = np.argsort(vkeys)
    sk = vkeys[vorder]

    def vertex(cells):
        q = _lattice_keys(cells)
        pos = np.minimum(np.searchsorted(sk, q), len(sk) - 1)
        if not np.all(sk[pos] == q):
            raise _LocalFailure("a vertex of the rebuilt area's boundary was lost")
        return vorder[pos]

    ia, ib = vertex(arr.cells[ra]), vertex(arr.cells[rb])
    edges = part.edges
    n_c = len(part.coords)
    ekey = edges.keys(n_c)
    korder = np.argsort(ekey, kind="stable")
    ks = ekey[korder]
    key = np.minimum(ia, ib) * n_c + np.maximum(ia, ib)
    pos = np.searchsorted(ks, key)
    ok = pos < len(ks)
    ok[ok] = ks[pos[ok]] == key[ok]
    if not ok.all():
        raise _LocalFailure("a kept polytope's edge is not an edge of a rebuilt one")
    twice = (pos + 1 < len(ks)) & (ks[np.minimum(pos + 1, len(ks) - 1)] == key)
    if twice.any():
        raise _LocalFailure("a seam edge lies inside the rebuilt area")
    row = korder[pos]
    return u, edges.piece[row], eu, edges.local[row], wa, wb


def _reindexed(q: Portal, i: int, j: int) -> Portal:
    """``q`` with the new polytope indices ``i``, ``j`` (in this order if ``i < j``, else
    swapped with the edges: ``i < j`` in every portal): a copy of the frozen dataclass's
    fields, at half the cost of ``dataclasses.replace`` (while Portal has no
    ``__post_init__`` and no ``__slots__``). Only the portals of moved polytopes need it."""
    ei, ej = q.edge_i, q.edge_j
    if i > j:
        i, j, ei, ej = j, i, ej, ei
    if not _PLAIN_PORTAL:
        return dataclasses.replace(q, i=i, j=j, edge_i=ei, edge_j=ej)
    out = object.__new__(Portal)
    out.__dict__.update(q.__dict__, i=i, j=j, edge_i=ei, edge_j=ej)
    return out


def _new_portal(i: int, j: int, a: np.ndarray, b: np.ndarray, ei: int, ej: int) -> Portal:
    """``Portal(i, j, a, b, ei, ej)``, its fields written into its instance dict as
    :func:`_reindexed` does (a third of the cost of the frozen dataclass's ``__init__``)."""
    if not _PLAIN_PORTAL:
        return Portal(i, j, a, b, ei, ej)
    out = object.__new__(Portal)
    out.__dict__.update(i=i, j=j, a=a, b=b, edge_i=ei, edge_j=ej)
    return out


#: Portal's fields are its instance dict and nothing checks them (see :func:`_reindexed`)
_PLAIN_PORTAL = not hasattr(Portal, "__post_init__") and not hasattr(Portal, "__slots__")
#: the same of Polytope (see :func:`_relabelled`)
_PLAIN_POLYTOPE = not hasattr(Polytope, "__post_init__") and not hasattr(Polytope, "__slots__")


def _relabelled(p: Polytope, region: int) -> Polytope:
    """``p`` in region ``region``: a new Polytope with ``p``'s vertex and half-space arrays
    (a copy of the frozen dataclass's fields, as :func:`_reindexed` does; a region split or
    joined relabels whole regions of kept polytopes)."""
    if not _PLAIN_POLYTOPE:
        return Polytope(vertices=p.vertices, A=p.A, b=p.b, region=region)
    out = object.__new__(Polytope)
    out.__dict__.update(p.__dict__, region=region)
    return out


def _slots(n_old: int, kept: np.ndarray, n_new: int):
    """Stable indices of an update's output (polytopes or portals): ``kept`` (increasing) are
    the old items that stay, ``n_new`` items are new. Returns ``(kept_at, new_at,
    moved_from, moved_to)``: the new index of each kept item, those of the new ones, and the
    kept items that moved (old -> new index).

    A kept item keeps its index; the new items fill the freed slots (the removed items'
    indices, in increasing order), the extra ones appended. With fewer new items than freed
    slots the list shrinks: the freed slots left below the new length are filled by the last
    kept items (in increasing order both), the only kept items whose index changes.

    >>> [a.tolist() for a in _slots(6, np.array([0, 2, 4, 5]), 1)]
    [[0, 2, 4, 3], [1], [5], [3]]
    """
    keep = np.ones(n_old, dtype=bool)
    keep[kept] = False
    freed = np.flatnonzero(keep)
    n_out = len(kept) + n_new
    kept_at = np.asarray(kept, dtype=np.int64).copy()
    if n_new >= len(freed):
        new_at = np.concatenate([freed, np.arange(n_old, n_out, dtype=np.int64)])
        empty = np.zeros(0, dtype=np.int64)
        return kept_at, new_at, empty, empty
    new_at = freed[:n_new]
    holes = freed[n_new:]
    holes = holes[holes < n_out]
    movers = np.flatnonzero(kept_at >= n_out)  # as many as the holes: both fill [0, n_out)
    moved_from = kept_at[movers]
    kept_at[movers] = holes
    return kept_at, new_at, moved_from, holes


def _new_portals(pmap, arr, part, seg, seam, both_kept, prov, final, n_keep, new_world):
    """The portals of the new map, with stable indices (:func:`_slots`): the kept ones (both
    polytopes kept) at their old index, the same objects where their polytopes' indices
    hold; the new ones, sorted by ``(i, j)``, in the freed slots; with the old -> new
    portal index map, the new ``i``, ``j`` arrays and the indices written (moved, reindexed
    or new portals: ``fresh_portals``)."""
    old = pmap.portals
    fi, fj = final[prov[arr.pi[both_kept]]], final[prov[arr.pj[both_kept]]]
    live = fi >= 0
    src, fi, fj = both_kept[live], fi[live], fj[live]
    u, piece, eu, ep, wa, wb = seam
    ni = [final[prov[u]]]
    nj = [final[n_keep + piece]]
    nei, nej, na, nb = [eu], [ep], [wa], [wb]
    if seg is not None:
        ni.append(final[n_keep + seg.i])
        nj.append(final[n_keep + seg.j])
        nei.append(seg.edge_i)
        nej.append(seg.edge_j)
        na.append(new_world[_coord_rows(part.coords, seg.a)])
        nb.append(new_world[_coord_rows(part.coords, seg.b)])
    ni, nj = np.concatenate(ni), np.concatenate(nj)
    nei, nej = np.concatenate(nei), np.concatenate(nej)
    na, nb = np.concatenate(na), np.concatenate(nb)
    ok = np.nonzero((ni >= 0) & (nj >= 0))[0]
    # a seam portal's kept polytope may have the higher index: i < j in every portal
    swap = ni[ok] > nj[ok]
    ni[ok], nj[ok] = np.where(swap, nj[ok], ni[ok]), np.where(swap, ni[ok], nj[ok])
    nei[ok], nej[ok] = np.where(swap, nej[ok], nei[ok]), np.where(swap, nei[ok], nej[ok])
    ok = ok[np.lexsort((nj[ok], ni[ok]))]
    kept_at, new_at, moved_from, moved_to = _slots(len(old), src, len(ok))
    n_out = len(src) + len(ok)
    ports = list(old[:n_out]) if n_out <= len(old) else list(old) + [None] * (n_out - len(old))
    pi = np.empty(n_out, dtype=np.int64)
    pj = np.empty(n_out, dtype=np.int64)
    pi[kept_at], pj[kept_at] = np.minimum(fi, fj), np.maximum(fi, fj)
    for a, b in zip(moved_to.tolist(), moved_from.tolist()):
        ports[a] = old[b]
    # kept portals whose polytopes' indices changed (moved polytopes) are new objects
    moved = np.nonzero((fi != arr.pi[src]) | (fj != arr.pj[src]))[0]
    for k in moved.tolist():
        ports[int(kept_at[k])] = _reindexed(old[int(src[k])], int(fi[k]), int(fj[k]))
    pi[new_at], pj[new_at] = ni[ok], nj[ok]
    for d, a, b, pa, pb, ea, eb in zip(
        new_at.tolist(),
        ni[ok].tolist(),
        nj[ok].tolist(),
        na[ok],
        nb[ok],
        nei[ok].tolist(),
        nej[ok].tolist(),
    ):
        ports[d] = _new_portal(a, b, pa, pb, ea, eb)
    kept_portals = np.full(len(old), -1, dtype=np.int64)
    kept_portals[src] = kept_at
    fresh = np.unique(np.concatenate([moved_to, kept_at[moved], new_at]).astype(np.int64))
    return ports, kept_portals, pi, pj, fresh


def _coord_rows(coords: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Row of each of ``pts`` in the lexicographically sorted unique ``coords``."""
    view = np.ascontiguousarray(coords).view([("x", float), ("y", float)]).ravel()
    q = np.ascontiguousarray(pts, dtype=float).view([("x", float), ("y", float)]).ravel()
    return np.searchsorted(view, q)


def _primary(grid, options, arr: MapArrays, src, labs, part, new_label):
    """``(primary region, robot region)`` as a full build chooses them: the region of the
    polytope nearest to the robot when it is within ``o_p + 1 cell`` of it, else 0 and
    None. ``src``, ``labs``: the kept polytopes and their labels; ``new_label``: per
    rebuilt piece its label (-1: dropped)."""
    if options.robot is None:
        return 0, None
    rc = world_to_cells(grid, np.asarray(options.robot, dtype=float).reshape(1, 2))[0]
    reach = options.safety_offset / grid.resolution + 1.0
    pt = shapely.Point(rc)
    best, best_label = math.inf, -1
    gap = np.maximum(np.maximum(arr.lo[src] - rc, rc - arr.hi[src]), 0.0)
    cand = np.nonzero(np.hypot(gap[:, 0], gap[:, 1]) <= reach)[0]
    if len(cand):
        d = shapely.distance(arr.polygons(src[cand]), pt)
        k = int(np.argmin(d))
        best, best_label = float(d[k]), int(labs[cand[k]])
    if part is not None:
        e = part.edges
        d = shapely.distance(
            shapely.polygons(shapely.linearrings(part.coords[e.u], indices=e.piece)), pt
        )
        d = np.where(new_label >= 0, d, np.inf)
        k = int(np.argmin(d))
        if d[k] < best:
            best, best_label = float(d[k]), int(new_label[k])
    if best <= reach:
        return best_label, best_label
    return 0, None


def _stats(pmap, old_grid, grid, options, window, polys, ports) -> dict:
    """The figures of :attr:`PolytopeMap.stats` after an update (see the module docstring):
    the free area corrected by the changed window's free cells."""
    res = grid.resolution
    stats = dict(pmap.stats)
    uao = options.unknown_as_obstacle
    if "free_area" in stats:
        r0, c0, nr, nc = window
        box = (r0, c0, r0 + nr, c0 + nc)
        diff = np.count_nonzero(_obstacles(old_grid, uao, box)) - np.count_nonzero(
            _obstacles(grid, uao, box)
        )
        free_area = stats["free_area"] + float(diff) * res * res
    else:
        obst = grid.obstacle_mask(uao)
        free_area = float(obst.size - np.count_nonzero(obst)) * res * res
    stats.update(
        free_area=free_area,
        n_polytopes=len(polys),
        n_portals=len(ports),
        n_updates=int(pmap.stats.get("n_updates", 0)) + 1,
    )
    return stats


def _region_stats(stats: dict, area: np.ndarray, label: np.ndarray) -> None:
    """``covered_area``, ``n_regions`` and ``region_areas`` of the polytopes' ``area`` (m^2)
    and region ``label``."""
    n_regions = int(label.max()) + 1 if len(label) else 0
    stats.update(
        covered_area=float(area.sum()),
        n_regions=n_regions,
        region_areas=np.bincount(label, weights=area, minlength=n_regions).tolist(),
    )
