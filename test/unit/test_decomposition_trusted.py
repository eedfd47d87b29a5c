"""The local update's fast path of the triangulation (``trust_start``: GEOS's constrained
Delaunay triangulation where shapely has it, else GEOS's Delaunay triangles kept as they are
and flips over the ear-clipped polygons only), the flips' ``seeds`` and the eager row lists
of the sequential flips, checked against the definitions (tiling, edge-to-edge, empty
circles) and against the canonical path."""

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st
from test_decomposition import CASES, check_triangulation, random_polygon_with_holes

from polytope_planner.maps import decomposition
from polytope_planner.maps.decomposition import convex_partition, delaunay_flips, triangulate


def grid_polygon(seed, n=12):
    """A random union of unit cells minus a few of them: integer vertices, many of them on
    common circles (the ties where GEOS's choice and the canonical one may differ)."""
    rng = np.random.default_rng(seed)
    cells = [shapely.box(c, r, c + 1, r + 1) for r, c in np.argwhere(rng.random((n, n)) < 0.7)]
    geom = shapely.union_all(cells)
    parts = shapely.get_parts(geom)
    return parts[np.argmax(shapely.area(parts))]


@pytest.fixture(params=["geos_cdt", "flips"])
def fast_path(request, monkeypatch):
    """Both fast paths: GEOS's constrained triangulation (where shapely has it) and the
    trusted Delaunay start with the flips of the ear-clipped polygons."""
    if request.param == "geos_cdt" and not decomposition._HAS_GEOS_CDT:
        pytest.skip("shapely < 2.1: no constrained_delaunay_triangles")
    if request.param == "flips":
        monkeypatch.setattr(decomposition, "_HAS_GEOS_CDT", False)
    return request.param


def check_convex_tiling(poly, coords, pieces):
    areas = []
    for p in pieces:
        g = shapely.Polygon(coords[p])
        assert g.is_valid and g.convex_hull.area == pytest.approx(g.area, rel=1e-9, abs=1e-12)
        assert shapely.Polygon(poly).buffer(1e-9).contains(g)
        areas.append(g.area)
    assert sum(areas) == pytest.approx(poly.area, rel=1e-9)


@pytest.mark.parametrize("name", sorted(CASES))
def test_trusted_start_on_the_hand_made_polygons(name, fast_path):
    polys = np.array([CASES[name]], dtype=object)
    coords, tris, owner = triangulate(polys, trust_start=True)
    check_triangulation(polys, coords, tris, owner)
    coords, pieces, _ = convex_partition(polys, trust_start=True)
    check_convex_tiling(CASES[name], coords, pieces)


@pytest.mark.parametrize("path", ["geos_cdt", "flips"])
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_trusted_start_is_a_constrained_delaunay_tiling(path, seed):
    if path == "geos_cdt" and not decomposition._HAS_GEOS_CDT:
        pytest.skip("shapely < 2.1: no constrained_delaunay_triangles")
    has = decomposition._HAS_GEOS_CDT
    decomposition._HAS_GEOS_CDT = has and path == "geos_cdt"
    try:
        _check_trusted(seed)
    finally:
        decomposition._HAS_GEOS_CDT = has


def _check_trusted(seed):
    polys = [grid_polygon(seed)]
    poly = random_polygon_with_holes(seed)
    if poly.is_valid:
        polys.append(poly)
    polys = np.array(polys, dtype=object)
    coords, tris, owner = triangulate(polys, trust_start=True)
    check_triangulation(polys, coords, tris, owner)
    coords, pieces, part = convex_partition(polys, trust_start=True)
    for k, poly in enumerate(polys):
        check_convex_tiling(poly, coords, [p for p, q in zip(pieces, part.tolist()) if q == k])


def test_trusted_start_equals_the_canonical_one_without_ties(fast_path):
    # random coordinates: no four vertices on a circle, one constrained Delaunay triangulation
    for seed in range(30):
        poly = random_polygon_with_holes(seed)
        if not poly.is_valid:
            continue
        polys = np.array([poly], dtype=object)
        a, b = triangulate(polys), triangulate(polys, trust_start=True)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_flips_from_seeds_equal_flips_from_all_triangles():
    # a legal triangulation of one polygon and an illegal one (a fan) of another: seeding
    # the fan's triangles only gives what seeding all of them gives
    poly = shapely.Polygon([(0, 0), (1, 0), (2, 0), (3, 0), (3, 2), (2, 2), (1, 2), (0, 2)])
    other = shapely.affinity.translate(poly, 10.0, 0.3)
    polys = np.array([poly, other], dtype=object)
    coords, tris, owner = triangulate(polys)
    legal = tris[owner == 0]
    ring = [
        int(np.nonzero((coords == p).all(1))[0][0]) for p in np.array(other.exterior.coords)[:-1]
    ]
    fan = np.array([[ring[0], ring[i], ring[i + 1]] for i in range(1, len(ring) - 1)])
    start = np.concatenate([legal, fan])
    seeds = np.arange(len(legal), len(start))
    ref = delaunay_flips(coords, start)
    np.testing.assert_array_equal(delaunay_flips(coords, start, seeds), ref)
    np.testing.assert_array_equal(delaunay_flips(coords, start, np.arange(len(start))), ref)
    # and no seed: nothing is looked at, the start comes back
    np.testing.assert_array_equal(delaunay_flips(coords, start, np.zeros(0, dtype=int)), start)
    assert not np.array_equal(ref, start)  # the fan had illegal edges


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_eager_row_lists_make_the_same_flips(seed, monkeypatch):
    polys = np.array([grid_polygon(seed, 16), random_polygon_with_holes(seed)], dtype=object)
    polys = polys[shapely.is_valid(polys)]
    # ear clipping for all (more flips), the sequential flips with row lists made lazily ...
    monkeypatch.setattr(decomposition, "DELAUNAY_START_MAX_VERTICES", 0)
    monkeypatch.setattr(decomposition, "EAGER_ROWS", 0)
    lazy = triangulate(polys)
    # ... and at once
    monkeypatch.setattr(decomposition, "EAGER_ROWS", 10**9)
    eager = triangulate(polys)
    for x, y in zip(lazy, eager):
        np.testing.assert_array_equal(x, y)
    check_triangulation(polys, *eager)


def test_geos_triangulation_is_refused_unless_it_tiles_with_the_polygons_vertices(monkeypatch):
    if not decomposition._HAS_GEOS_CDT:
        pytest.skip("shapely < 2.1: no constrained_delaunay_triangles")
    poly = CASES["comb"]
    polys = np.array([poly], dtype=object)
    ref = triangulate(polys, trust_start=True)
    real = shapely.constrained_delaunay_triangles

    def one_triangle_less(geoms):
        out = shapely.get_parts(real(geoms))
        return np.array([shapely.GeometryCollection(list(out[1:]))], dtype=object)

    calls = []
    geos_constrained = decomposition._geos_constrained

    def fallback(*args):
        out = geos_constrained(*args)
        calls.append(out is None)
        return out

    monkeypatch.setattr(shapely, "constrained_delaunay_triangles", one_triangle_less)
    monkeypatch.setattr(decomposition, "_geos_constrained", fallback)
    coords, tris, owner = triangulate(polys, trust_start=True)
    assert calls == [True]  # refused: a triangle missing ...
    check_triangulation(polys, coords, tris, owner)  # ... and the flips' path tiles it
    assert len(tris) == len(ref[1])
