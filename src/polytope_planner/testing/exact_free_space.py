"""The grid's free space eroded by exactly ``o_p``, as bounds, and what a polytope map keeps of it.

The exact eroded free space of a grid is ``F = {p : dist(p, O) >= r}``, where ``O`` is the
union of the obstacle cell *squares* (occupied and, by default, unknown cells; everything
outside the map counts as obstacle) and ``r`` the safety offset. Its boundary has arcs of
radius ``r`` around the convex corners of ``O``, so it is not a polygon; it is bracketed by
two (cell units):

- ``outer``: the map minus ``O`` grown by ``r`` with ``quad_segs`` chords per quarter circle
  (GEOS buffer: chord vertices on the circle, chords inside it), a superset of ``F``;
- ``inner``: the same with the radius ``r / cos(pi / (4 quad_segs))``, so every chord is at
  least ``r`` from its centre: a subset of ``F``.

They differ by at most ``r (1 / cos(pi / (4 quad_segs)) - 1)`` (0.24 mm at 0.2 m with the
default 16). Written with shapely only, sharing no code with :mod:`polytope_planner.maps`:
the tests and benchmarks use it to measure the polytope maps (:func:`coverage`,
:func:`passages`). It is slow on large maps (seconds), which is fine there.
"""

import math
from typing import NamedTuple, Tuple

import numpy as np
import shapely

__all__ = [
    "ExactFreeSpace",
    "exact_free_space",
    "obstacle_squares",
    "polytope_union",
    "coverage",
    "passages",
    "Passages",
    "topology",
]

#: components and holes smaller than this (cells^2) are ignored by :func:`topology`
MIN_FEATURE_CELLS = 0.25


def obstacle_squares(obst: np.ndarray):
    """Union of the obstacle cell squares of a (rows, cols) mask, cell units (row = y)."""
    h, w = obst.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = obst
    step = np.diff(padded, axis=1)
    y0, x0 = np.nonzero(step == 1)
    _, x1 = np.nonzero(step == -1)
    if len(y0) == 0:
        return shapely.Polygon()
    # row runs; their union is the slow part on large maps (seconds), fine for tests
    return shapely.union_all(shapely.box(x0, y0, x1, y0 + 1))


class ExactFreeSpace(NamedTuple):
    """Bounds of the exact eroded free space, cell units (see the module docstring)."""

    inner: object  # shapely geometry, a subset of the exact free space
    outer: object  # shapely geometry, a superset
    radius: float  # r in cells
    tolerance: float  # cells: every point of outer is within this of inner

    @property
    def area_bounds(self) -> Tuple[float, float]:
        return float(self.inner.area), float(self.outer.area)


def exact_free_space(grid, safety_offset: float, unknown_as_obstacle: bool = True, quad_segs=16):
    """:class:`ExactFreeSpace` of ``grid`` (a GridMap) at offset ``safety_offset`` (m)."""
    obst = grid.occupied | grid.unknown if unknown_as_obstacle else grid.occupied & ~grid.unknown
    h, w = obst.shape
    r = float(safety_offset) / grid.resolution
    frame = shapely.box(0.0, 0.0, w, h)
    squares = obstacle_squares(obst)
    stretch = 1.0 / math.cos(math.pi / (4.0 * quad_segs))
    bounds = []
    room0 = shapely.buffer(frame, -r, join_style="mitre")  # the outside: exact with mitre
    for radius in (r * stretch, r):
        room = room0
        if r > 0 and not squares.is_empty:
            room = shapely.difference(room, shapely.buffer(squares, radius, quad_segs=quad_segs))
        elif not squares.is_empty:
            room = shapely.difference(room, squares)
        bounds.append(room)
    return ExactFreeSpace(bounds[0], bounds[1], r, r * (stretch - 1.0))


def polytope_union(pmap, grid):
    """Union of the polytopes of ``pmap`` in ``grid``'s cell units."""
    polys = []
    for p in pmap.polytopes:
        polys.append(shapely.Polygon(grid.world_to_cells(p.vertices)))
    if not polys:
        return shapely.Polygon()
    return shapely.union_all(np.array(polys, dtype=object))


def coverage(union, efs: ExactFreeSpace) -> Tuple[float, float]:
    """``(low, high)`` bounds of (area of ``union`` inside the exact free space) / (its area)."""
    lo_num = float(shapely.intersection(union, efs.inner).area)
    hi_num = float(shapely.intersection(union, efs.outer).area)
    inner_a, outer_a = efs.area_bounds
    return lo_num / outer_a if outer_a else 0.0, min(hi_num / inner_a, 1.0) if inner_a else 0.0


def topology(geom, min_area: float = MIN_FEATURE_CELLS) -> Tuple[int, int]:
    """``(components, holes)`` of a polygonal geometry, ignoring parts smaller than
    ``min_area``."""
    parts = shapely.get_parts(geom)
    parts = parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) >= min_area)]
    holes = 0
    for p in parts:
        holes += sum(1 for ring in p.interiors if shapely.Polygon(ring).area >= min_area)
    return len(parts), holes


class Passages(NamedTuple):
    """What :func:`passages` finds (areas in cells^2)."""

    checked: int  # components of F1 (see passages) compared
    split: int  # components the polytopes split into several pieces or miss
    holes_lost: int  # holes of those components that the polytopes merge away
    largest_cut_off: float  # largest piece of a split component apart from its main piece


def passages(union, efs: ExactFreeSpace, gap_cells: float, min_area: float = MIN_FEATURE_CELLS):
    """Passages of the exact free space that ``union`` (the polytopes) loses: a
    :class:`Passages`.

    ``F1`` is ``inner`` shrunk by ``gap_cells / 2``: it keeps every passage of the exact free
    space that is wider than ``gap_cells`` plus twice the bracket tolerance. In each component
    ``C`` of ``F1`` (area >= ``min_area``), ``union`` must keep ``C`` in one piece and keep all
    its holes: a lost passage splits ``C`` (a dead end, a door, a pocket behind a neck) or
    merges two holes, or a hole and the outside (a loop around an obstacle).
    """
    f1 = shapely.buffer(efs.inner, -0.5 * gap_cells, quad_segs=4)
    comps = shapely.get_parts(f1)
    comps = comps[(shapely.get_type_id(comps) == 3) & (shapely.area(comps) >= min_area)]
    split = lost = 0
    cut_off = 0.0
    shapely.prepare(union)
    for c in comps:
        _, h_c = topology(c, min_area)
        kept = shapely.get_parts(shapely.intersection(union, c))
        kept = kept[(shapely.get_type_id(kept) == 3) & (shapely.area(kept) >= min_area)]
        if len(kept) != 1:
            split += 1
            areas = np.sort(shapely.area(kept)) if len(kept) else np.array([c.area])
            cut_off = max(cut_off, float(areas[:-1].max()) if len(kept) > 1 else float(c.area))
            continue
        lost += max(0, h_c - topology(kept[0], min_area)[1])
    return Passages(len(comps), split, lost, cut_off)
