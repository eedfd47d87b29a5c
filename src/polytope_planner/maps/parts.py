"""Parts and rings of shapely geometry arrays, by shapely's vectorised functions only.

``shapely.get_parts`` and ``shapely.get_rings`` of shapely 2.0 pass their input through a
Cython memoryview; numpy < 1.20 parses that buffer's ``"O"`` format in Python, three times a
call (about 50 us a call on Python 3.8 with focal's numpy 1.17, a tenth of a small map's build
across the builder's calls). The same results from ``get_num_geometries`` /
``get_geometry`` and ``get_num_interior_rings`` / ``get_exterior_ring`` /
``get_interior_ring`` cost a few microseconds.
"""

from typing import Tuple

import numpy as np
import shapely

__all__ = ["explode", "parts", "rings"]


def _ranks(counts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """``(owner, rank)``: for each of ``counts.sum()`` items, its group and its rank in it."""
    owner = np.arange(len(counts)).repeat(counts)
    start = counts.cumsum() - counts
    return owner, np.arange(len(owner)) - start[owner]


def parts(geoms) -> Tuple[np.ndarray, np.ndarray]:
    """``shapely.get_parts(geoms, return_index=True)``: the parts of each (multi) geometry
    (one level), with the index of its source; none for None and empty collections (an empty
    single geometry is its own part)."""
    geoms = np.asarray(geoms, dtype=object).ravel()
    n = shapely.get_num_geometries(geoms)
    owner, rank = _ranks(n)
    return shapely.get_geometry(geoms[owner], rank), owner


def rings(polys) -> Tuple[np.ndarray, np.ndarray]:
    """``shapely.get_rings(polys, return_index=True)``: each polygon's exterior ring, then its
    interior rings, with the index of the polygon; none for empty polygons, None and other
    geometries."""
    polys = np.asarray(polys, dtype=object).ravel()
    n = shapely.get_num_interior_rings(polys) + 1
    n[shapely.is_empty(polys) | (shapely.get_type_id(polys) != 3)] = 0
    owner, rank = _ranks(n)
    exterior = rank == 0
    out = np.empty(len(owner), dtype=object)
    out[exterior] = shapely.get_exterior_ring(polys[owner[exterior]])
    out[~exterior] = shapely.get_interior_ring(polys[owner[~exterior]], rank[~exterior] - 1)
    return out, owner


def explode(geoms) -> Tuple[np.ndarray, np.ndarray]:
    """Single parts of an array of geometries, with the index of their source geometry.

    Nested collections are flattened to any depth.
    """
    out, src = parts(geoms)
    while True:
        multi = shapely.get_type_id(out) >= 4
        if not multi.any():
            return out, src
        sub, si = parts(out[multi])
        src = np.concatenate([src[~multi], src[multi][si]])
        out = np.concatenate([out[~multi], sub])
