"""GEOS operations of the map build in a few threads.

shapely >= 2 releases the GIL while GEOS works, so the independent offsets of a map build
(the grown obstacles, the shrunk shells and their tiles) and the unions of disjoint groups
of grown obstacles run side by side. Each operation's geometries are cut into chunks of
about equal numbers of vertices, largest first, each chunk one vectorised shapely call; the
results are the same geometries, bit for bit, as one call on all of them. The threads live
for one call (a pool per call: no state between builds).

>>> import shapely
>>> cells = [shapely.box(x, 0, x + 1, 1) for x in range(0, 40, 2)]
>>> grown = buffer(cells, 0.25, threads=2, min_vertices=0)
>>> bool(shapely.equals_exact(grown, shapely.buffer(cells, 0.25), 0).all())
True
"""

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, List, Optional, Sequence

import numpy as np
import shapely

__all__ = ["GEOS_THREADS", "PARALLEL_MIN_VERTICES", "balanced_bins", "buffer", "map_threads"]


def _cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


#: threads of the GEOS steps: the CPUs this process may use, at most 2 (the measured case;
#: the union's largest group of grown obstacles is 70 % of its work on willow_2010, so the
#: union gains nothing from a third)
GEOS_THREADS = min(2, _cpus())
#: below this many vertices an operation runs in one call (a thread costs ~0.1 ms)
PARALLEL_MIN_VERTICES = 4000
#: chunks per thread (the chunks go to whichever thread is free: a load balance)
CHUNKS_PER_THREAD = 4


def balanced_bins(cost: np.ndarray, n_bins: int) -> List[np.ndarray]:
    """The indices of ``cost`` in at most ``n_bins`` non-empty bins of about equal summed
    cost, the largest items in the first bins (sorted by decreasing cost, cut where the
    running sum crosses a multiple of ``sum / n_bins``).

    >>> [b.tolist() for b in balanced_bins(np.array([1, 5, 1, 1, 2]), 2)]
    [[1], [4, 0, 2, 3]]
    """
    cost = np.asarray(cost, dtype=float)
    order = np.argsort(-cost, kind="stable")
    if len(cost) == 0:
        return []
    total = float(cost.sum())
    ends = np.searchsorted(np.cumsum(cost[order]), total * np.arange(1, n_bins) / n_bins)
    return [b for b in np.split(order, np.unique(np.minimum(ends + 1, len(order)))) if len(b)]


def map_threads(fn: Callable, items: Sequence, threads: Optional[int] = None) -> list:
    """``[fn(x) for x in items]``, in ``threads`` threads (default :data:`GEOS_THREADS`)
    when there are several items."""
    threads = GEOS_THREADS if threads is None else threads
    if threads <= 1 or len(items) < 2:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(min(threads, len(items))) as pool:
        return list(pool.map(fn, items))


def buffer(
    geoms,
    distance,
    threads: Optional[int] = None,
    min_vertices: Optional[int] = None,
    **kw,
) -> np.ndarray:
    """``shapely.buffer(geoms, distance, **kw)`` (``distance`` a scalar or one per
    geometry) in ``threads`` threads (default :data:`GEOS_THREADS`), in chunks of about
    equal numbers of vertices; in one call below ``min_vertices`` (default
    :data:`PARALLEL_MIN_VERTICES`) vertices or with one thread."""
    threads = GEOS_THREADS if threads is None else threads
    min_vertices = PARALLEL_MIN_VERTICES if min_vertices is None else min_vertices
    geoms = np.asarray(geoms, dtype=object).ravel()
    dist = np.broadcast_to(np.asarray(distance, dtype=float), geoms.shape)
    cost = shapely.get_num_coordinates(geoms)
    if threads <= 1 or len(geoms) < 2 or int(cost.sum()) < min_vertices:
        return shapely.buffer(geoms, dist, **kw)
    chunks = balanced_bins(cost, CHUNKS_PER_THREAD * threads)
    out = np.empty(len(geoms), dtype=object)
    done = map_threads(lambda c: shapely.buffer(geoms[c], dist[c], **kw), chunks, threads)
    for c, g in zip(chunks, done):
        out[c] = g
    return out
