"""Polytope map from an occupancy grid: convex polygons of the eroded free space.

:func:`build_polytope_map` runs three stages, each a group of timing keys of
:attr:`~polytope_planner.maps.polytope_map.PolytopeMap.timings_ms`:

1. the eroded free space, in cell units (*threshold*, *contours*, *rdp*, *polygons*,
   *offset*, *difference*, *clean*): the free cells shrunk by the safety offset ``o_p``,
   one polygon with holes per region; with ``free_space: contours`` (default) from the
   cell-centre contours (:mod:`polytope_planner.maps.free_space`), with ``exact`` every
   obstacle cell square grown by exactly ``o_p`` (:mod:`polytope_planner.maps.exact_space`);
2. *partition*: constrained Delaunay triangulation merged by Hertel-Mehlhorn with strictly
   convex merges only (:mod:`polytope_planner.maps.decomposition`): edge-to-edge, no
   T-junctions, no 180-degree vertex; slivers below ``MIN_PIECE_AREA_CELLS`` are dropped
   (triangles left between two rings of the free space that nearly touch; a passage that
   thin is useless);
3. *adjacency*: the portals (:mod:`polytope_planner.maps.adjacency`), interior edges hashed
   by their vertex-id pair (exact, the partition is edge-to-edge); and *output*: the
   polytopes and portals in metres in the map frame, and the primary region.

Coverage: the polytopes tile the eroded free space exactly, so they keep its clearance:
with ``contours`` at least ``o_p - eps - 0.21 cell`` from the obstacle cell squares with RDP
tolerances ``eps`` (:mod:`~polytope_planner.maps.free_space`), exact along axis-aligned
walls; with ``exact`` at least ``o_p`` (to floating point).
"""

from typing import List, NamedTuple, Optional, Tuple

import numpy as np
import shapely

from ..errors import InvalidParameterError
from ..options import JOIN_STYLES, MapBuildOptions
from ..timing import Stopwatch
from .adjacency import EdgeTable, PortalSegments, boundary_keys, find_portals
from .decomposition import convex_partition
from .exact_space import exact_regions
from .free_space import CellFreeSpace, eroded_free_space, eroded_regions
from .gridmap import GridMap
from .polytope_map import (
    Polytope,
    PolytopeMap,
    Portal,
    polytopes_from_rows,
    portals_from_rows,
)

__all__ = [
    "JOIN_STYLES",
    "MIN_PIECE_AREA_CELLS",
    "MapBuildOptions",
    "build_polytope_map",
    "eroded_free_space",
]

#: pieces of the partition smaller than this (cells^2) are dropped as slivers
MIN_PIECE_AREA_CELLS = 1e-6

#: distance and overlap tolerance (cells) of the partial-overlap portal search
PORTAL_TOL_CELLS = 1e-6


class _Partition(NamedTuple):
    """The convex pieces of the eroded free space, cell units, slivers dropped."""

    coords: np.ndarray  # (n, 2) vertex coordinates, lexicographically sorted
    edges: EdgeTable  # the pieces' edges
    region: np.ndarray  # (p,) region of each piece
    boundary: Optional[np.ndarray]  # sorted keys of the region boundaries and sliver edges
    covered_cells: float  # area of the pieces, cells^2
    n_slivers: int


def _without_slivers(regions, coords, pieces, part_of) -> _Partition:
    """The partition without its slivers; the slivers' edges count as boundary."""
    edges = EdgeTable(pieces)
    bkeys = boundary_keys(regions, coords) if len(coords) else None
    x0, y0 = coords[edges.u, 0], coords[edges.u, 1]
    x1, y1 = coords[edges.v, 0], coords[edges.v, 1]
    piece_area = 0.5 * np.bincount(edges.piece, weights=x0 * y1 - x1 * y0, minlength=len(pieces))
    sliver = piece_area < MIN_PIECE_AREA_CELLS
    covered = float(piece_area[~sliver].sum())  # shoelace, as Polytope.area
    n_slivers = int(np.count_nonzero(sliver))
    if n_slivers:
        bkeys = np.unique(np.concatenate([bkeys, edges.keys(len(coords), sliver[edges.piece])]))
        keep = np.nonzero(~sliver)[0]
        pieces = [pieces[k] for k in keep.tolist()]
        part_of = part_of[keep]
        edges = EdgeTable(pieces)
    return _Partition(coords, edges, part_of, bkeys, covered, n_slivers)


def _polytopes(grid: GridMap, part: _Partition) -> List[Polytope]:
    """Polytopes in the map frame with their unit-normal half-spaces (all edges at once)."""
    return polytopes_of(grid.cells_to_world(part.coords), part.edges, part.region)


def polytopes_of(world: np.ndarray, edges: EdgeTable, region: np.ndarray) -> List[Polytope]:
    """The pieces of ``edges`` (an :class:`EdgeTable` over vertices at ``world``, map frame)
    as polytopes with their unit-normal half-spaces, all edges at once; ``region`` per piece."""
    vx = world[edges.u]
    ed = world[edges.v] - vx
    nrm = np.column_stack([ed[:, 1], -ed[:, 0]])
    nrm /= np.hypot(nrm[:, 0], nrm[:, 1])[:, None]
    bb = np.einsum("ij,ij->i", nrm, vx)
    lo = edges.starts.tolist()
    hi = (edges.starts + edges.counts).tolist()
    return polytopes_from_rows(
        (vx[a:b], nrm[a:b], bb[a:b], r) for a, b, r in zip(lo, hi, np.asarray(region).tolist())
    )


def _portals(grid: GridMap, seg: PortalSegments) -> List[Portal]:
    """Portals in the map frame, sorted by ``(i, j)``."""
    order = np.lexsort((seg.j, seg.i))
    PA, PB = grid.cells_to_world(seg.a[order]), grid.cells_to_world(seg.b[order])
    i, j, ei, ej = (x[order].tolist() for x in (seg.i, seg.j, seg.edge_i, seg.edge_j))
    return portals_from_rows(zip(i, j, PA, PB, ei, ej))


def _primary_region(
    grid: GridMap, regions: np.ndarray, options: MapBuildOptions
) -> Tuple[int, Optional[int]]:
    """``(primary region, robot region)``: the region nearest to the robot when it is within
    ``o_p + 1 cell`` of it (then both are that region), else region 0 (the largest) and
    None."""
    if options.robot is None:
        return 0, None
    res = grid.resolution
    rc = grid.world_to_cells(np.asarray(options.robot, dtype=float))[0]
    dists = shapely.distance(regions, shapely.Point(rc))
    k = int(np.argmin(dists))
    if dists[k] <= options.safety_offset / res + 1.0:
        return k, k
    return 0, None


def _stats(
    grid: GridMap, free: CellFreeSpace, part: _Partition, seg: PortalSegments, robot_region
) -> dict:
    """The figures of :attr:`PolytopeMap.stats` (areas in m^2)."""
    res = grid.resolution
    region_areas = [float(a) * res * res for a in shapely.area(free.regions)]
    eroded = float(sum(region_areas))
    covered = part.covered_cells * res * res
    return {
        "free_area": free.n_free_cells * res * res,
        "eroded_area": eroded,
        "covered_area": covered,
        "coverage_ratio": covered / eroded if eroded > 0 else 0.0,
        "n_polytopes": len(part.region),
        "n_portals": len(seg.i),
        "n_regions": len(free.regions),
        "region_areas": region_areas,
        "robot_region": robot_region,
        "n_boundary_vertices": int(free.n_boundary_vertices),
        "n_dropped_obstacles": int(free.n_dropped_obstacles),
        "n_dropped_slivers": part.n_slivers,
        "n_portals_by_tolerance": int(seg.n_by_tolerance),
        "n_unmatched_interior_edges": int(seg.n_unmatched),
        "n_vertices": int(len(part.coords)),
    }


def build_polytope_map(grid: GridMap, options: Optional[MapBuildOptions] = None) -> PolytopeMap:
    """Convex polytopes of the eroded free space of ``grid`` with their adjacency.

    Parameters
    ----------
    grid : GridMap
    options : MapBuildOptions, optional
        Defaults to ``MapBuildOptions()``.

    Returns
    -------
    PolytopeMap
        Polytopes and portals in metres in the grid's frame, ``safety_offset`` the options'
        ``o_p``, ``params`` the resolved options, ``timings_ms`` per step, ``stats``.

    Raises
    ------
    InvalidParameterError
        ``grid`` is not a :class:`GridMap`.
    NoFreeSpaceError
        The grid has no free cell.
    OffsetTooLargeError
        The safety offset removes every free region.
    """
    if options is None:
        options = MapBuildOptions()
    if not isinstance(grid, GridMap):
        raise InvalidParameterError("grid must be a GridMap, got %r" % (type(grid).__name__,))
    watch = Stopwatch()
    stage = exact_regions if options.free_space == "exact" else eroded_regions
    free = stage(grid, options, watch)

    coords, pieces, part_of = convex_partition(free.regions, options.decomposition)
    watch.lap("partition")

    part = _without_slivers(free.regions, coords, pieces, part_of)
    seg = find_portals(part.edges, part.coords, tol=PORTAL_TOL_CELLS, boundary=part.boundary)
    watch.lap("adjacency")

    polytopes = _polytopes(grid, part)
    portals = _portals(grid, seg)
    primary, robot_region = _primary_region(grid, free.regions, options)
    watch.lap("output")
    timings = watch.timings()

    return PolytopeMap(
        polytopes=polytopes,
        portals=portals,
        primary_region=primary,
        frame_id=grid.frame_id,
        safety_offset=options.safety_offset,
        params=options.resolved(grid.resolution),
        timings_ms=timings,
        stats=_stats(grid, free, part, seg, robot_region),
    )
