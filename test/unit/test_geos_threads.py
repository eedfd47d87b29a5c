"""GEOS steps of the map build in threads (maps.geos_threads, free_space.threaded_union):
the same geometries as one call, whatever the number of threads."""

import numpy as np
import pytest
import shapely

from polytope_planner.maps import geos_threads as G
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.free_space import threaded_union
from polytope_planner.maps.mapgen import random_map
from polytope_planner.options import MapBuildOptions


def _blobs(seed, n=300):
    """Polygons of very different sizes (a few to a few hundred vertices), some overlapping."""
    rng = np.random.default_rng(seed)
    c = rng.random((n, 2)) * 200
    rad = rng.random(n) * 4 + 0.5
    quad = rng.integers(1, 64, n)
    return np.array(
        [shapely.Point(x, y).buffer(q, quad_segs=int(s)) for (x, y), q, s in zip(c, rad, quad)],
        dtype=object,
    )


@pytest.mark.parametrize("n_bins", [1, 2, 3, 8, 50])
def test_balanced_bins_partition_the_items(n_bins):
    rng = np.random.default_rng(n_bins)
    cost = rng.integers(1, 1000, 40)
    bins = G.balanced_bins(cost, n_bins)
    got = np.sort(np.concatenate(bins))
    assert got.tolist() == list(range(40))  # every item once
    assert 1 <= len(bins) <= n_bins and all(len(b) for b in bins)
    # each bin but those holding one large item stays near the fair share
    share = cost.sum() / n_bins
    for b in bins:
        assert cost[b].sum() <= share + cost.max()


def test_balanced_bins_empty():
    assert G.balanced_bins(np.zeros(0), 4) == []


def test_map_threads_keeps_the_order():
    items = list(range(17))
    for threads in (1, 2, 4):
        assert G.map_threads(lambda x: x * x, items, threads) == [x * x for x in items]


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_buffer_is_the_one_call_result(threads):
    geoms = _blobs(threads)
    dist = np.where(np.arange(len(geoms)) % 3 == 0, -0.3, 0.7)
    kw = dict(join_style="mitre", mitre_limit=10.0)
    ref = shapely.buffer(geoms, dist, **kw)
    got = G.buffer(geoms, dist, threads=threads, min_vertices=0, **kw)
    assert got.shape == ref.shape
    assert shapely.equals_exact(got, ref, 0.0).all()


def test_threaded_union_is_the_union():
    geoms = _blobs(7, 600)
    ref = shapely.union_all(geoms)
    for threads in (1, 2, 3):
        got = threaded_union(geoms, threads=threads)
        assert got.is_valid
        # the same point set (an independent check: the symmetric difference has no area)
        assert shapely.symmetric_difference(got, ref).area <= 1e-9 * ref.area
        assert shapely.get_num_geometries(got) == shapely.get_num_geometries(ref)


def test_map_build_does_not_depend_on_the_threads(monkeypatch):
    grid = random_map(3, height=140, width=180, n_rects=14, n_discs=10)
    opts = MapBuildOptions(safety_offset=0.15)
    maps = []
    for threads in (1, 2):
        monkeypatch.setattr(G, "GEOS_THREADS", threads)
        monkeypatch.setattr(G, "PARALLEL_MIN_VERTICES", 0)
        maps.append(build_polytope_map(grid, opts))
    a, b = maps
    assert len(a.polytopes) == len(b.polytopes) > 0
    for p, q in zip(a.polytopes, b.polytopes):
        assert np.array_equal(p.vertices, q.vertices)
        assert p.region == q.region
    assert [(x.i, x.j) for x in a.portals] == [(x.i, x.j) for x in b.portals]
