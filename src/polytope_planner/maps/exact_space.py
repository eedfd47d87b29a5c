"""The free space eroded by exactly ``o_p`` from the obstacle cell squares, conservatively.

Every obstacle cell is its square (:mod:`~polytope_planner.maps.cracks` traces their union
exactly), grown by a disc of radius ``r = o_p``; everything outside the map is an obstacle.
The result is inside that exact eroded free space (every point at least ``r`` from every
obstacle square, up to floating point) and close to it:

1. *contours*: the crack rings of the obstacle mask (obstacle on the left);
2. *rdp*: one-sided Ramer-Douglas-Peucker (:func:`~polytope_planner.maps.cracks.
   simplify_rings`): chords may only move into the free space, by at most ``eps``; a
   staircase becomes the line through its outer corners;
3. *offset*: the free regions' outer rings shrunk and the obstacle rings grown by ``r`` with
   bevel joins, so that every straight side is offset exactly;
4. *caps*: at each convex obstacle corner (a left turn of a ring) the bevel cuts the disc;
   a fan of tangents of the circle (the arc approximated from outside, at most ``arc_tol``
   beyond it) covers it;
5. *difference* and *clean* as in :mod:`~polytope_planner.maps.free_space`.

Cell units, as :func:`~polytope_planner.maps.free_space.eroded_regions` (same result type).
"""

import math
from typing import Optional

import numpy as np
import shapely

from ..errors import OffsetTooLargeError
from ..options import MapBuildOptions
from ..timing import Stopwatch
from .cracks import crack_rings, simplify_rings
from .free_space import CellFreeSpace, _clean, _threshold, disjoint_subset_union
from .gridmap import GridMap

__all__ = ["exact_regions", "caps"]

#: one-sided simplification: chords move at most this far into the free space (cells); 1.5
#: cells turn staircases of any slope into lines through their outer corners
SIMPLIFY_CELLS = 1.5
#: chords may pass this far outside skipped vertices and are then moved out (cells)
PUSH_CELLS = 0.5


def caps(rings, r: float, arc_tol: float):
    """Per ring, the cap polygons of its convex obstacle corners (left turns): the region
    between the bevel chord and the tangents of the circle of radius ``r`` around the
    corner, with segments short enough that they stay within ``arc_tol`` of the circle."""
    step = 2.0 * math.acos(r / (r + arc_tol)) if r > 0 else math.pi
    out = []
    for ring in rings:
        v = np.asarray(ring, dtype=float)
        if len(v) < 3:
            out.append([])
            continue
        e_in = v - np.roll(v, 1, axis=0)
        e_out = np.roll(v, -1, axis=0) - v
        turn = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        polys = []
        for k in np.nonzero(turn > 0)[0].tolist():
            a1 = math.atan2(e_in[k, 1], e_in[k, 0]) - math.pi / 2  # right normal, incoming
            a2 = math.atan2(e_out[k, 1], e_out[k, 0]) - math.pi / 2
            sweep = (a2 - a1) % (2 * math.pi)  # ccw from n1 to n2 (a left turn)
            m = max(1, int(math.ceil(sweep / step)))
            half = sweep / (2 * m)
            R = r / math.cos(half)
            ang = a1 + (2 * np.arange(m) + 1) * half
            pts = [v[k], v[k] + r * np.array([math.cos(a1), math.sin(a1)])]
            pts += list(v[k] + R * np.column_stack([np.cos(ang), np.sin(ang)]))
            pts.append(v[k] + r * np.array([math.cos(a2), math.sin(a2)]))
            polys.append(shapely.Polygon(pts))
        out.append(polys)
    return out


def exact_regions(
    grid: GridMap, options: MapBuildOptions, watch: Optional[Stopwatch] = None
) -> CellFreeSpace:
    """The conservative exact eroded free space of ``grid`` in cell units (see the module
    docstring), one polygon per region; laps ``threshold``, ``contours``, ``rdp``,
    ``polygons``, ``offset``, ``difference``, ``clean``."""
    watch = Stopwatch() if watch is None else watch
    prm = options.resolved(grid.resolution)
    r = prm["safety_offset"] / grid.resolution
    arc_tol = prm["arc_tolerance"] / grid.resolution
    min_region = prm["min_region_area"] / grid.resolution**2
    padded, n_free = _threshold(grid, prm["unknown_as_obstacle"])
    watch.lap("threshold")
    cr = crack_rings(padded[1:-1, 1:-1].astype(bool))
    watch.lap("contours")
    rings = simplify_rings(cr.rings, SIMPLIFY_CELLS, push=PUSH_CELLS)
    watch.lap("rdp")
    shells, shell_reg, obst, obst_reg = [], [], [], []
    for ring, ccw, reg in zip(rings, cr.ccw.tolist(), cr.free.tolist()):
        if len(ring) < 3:
            continue
        if ccw:
            obst.append(ring)
            obst_reg.append(reg)
        else:
            lo, hi = ring.min(axis=0), ring.max(axis=0)
            if (hi - lo).min() > 2 * r:
                shells.append(ring[::-1])
                shell_reg.append(reg)
    regions = np.zeros(0, dtype=object)
    if shells:
        shell_p = np.array([shapely.Polygon(s) for s in shells], dtype=object)
        obst_p = np.array([shapely.Polygon(o) for o in obst], dtype=object)
        shell_reg = np.array(shell_reg)
        obst_reg = np.array(obst_reg, dtype=np.int64)
        watch.lap("polygons")
        shrunk = shapely.buffer(shell_p, -r, join_style="bevel")
        grown = shapely.buffer(obst_p, r, join_style="bevel")
        cap = caps(rings, r, arc_tol)
        cap_geoms = np.array([c for cs in cap for c in cs], dtype=object)
        cap_reg = np.array(
            [reg for cs, reg in zip(cap, cr.free.tolist()) for _ in cs], dtype=np.int64
        )
        watch.lap("offset")
        out = []
        for k, sh in enumerate(shrunk):
            if sh.is_empty:
                continue
            cut = [grown[obst_reg == shell_reg[k]], cap_geoms[cap_reg == shell_reg[k]]]
            cut = np.concatenate([c for c in cut if len(c)]) if any(len(c) for c in cut) else []
            if len(cut):
                tree = shapely.STRtree(cut)
                near = tree.query(sh, predicate="intersects")
                if len(near):
                    sh = shapely.difference(sh, disjoint_subset_union(cut[near]))
            out.append(sh)
        regions = np.array(out, dtype=object)
        parts = shapely.get_parts(regions)
        regions = parts[shapely.get_type_id(parts) == 3]
        watch.lap("difference")
        regions = _clean(regions, min_region)
    watch.lap("clean")
    if len(regions) == 0:
        raise OffsetTooLargeError(
            "safety_offset %.4g m leaves no free region of at least %.4g m^2 "
            "(resolution %.4g m, %d free cells)"
            % (prm["safety_offset"], prm["min_region_area"], grid.resolution, n_free)
        )
    return CellFreeSpace(regions, n_free, 0, sum(len(x) for x in rings))
