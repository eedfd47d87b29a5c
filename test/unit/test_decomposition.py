"""Constrained Delaunay triangulation and convex partition (decomposition), checked against
definitions: tiling, edge-to-edge, empty circles, and GEOS's triangulation where shapely has it."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from polytope_planner.maps.decomposition import convex_partition, delaunay_flips, triangulate


def triangle_set(coords, tris):
    """Triangles as sets of coordinate tuples (independent of ids and rotation)."""
    return {frozenset(map(tuple, coords[t].tolist())) for t in tris}


def check_triangulation(polys, coords, tris, owner):
    polys = np.asarray(polys, dtype=object)
    a, b, c = coords[tris[:, 0]], coords[tris[:, 1]], coords[tris[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (cross > 0).all(), "every triangle ccw with positive area"
    # a tiling of each polygon: the areas add up and every triangle is inside its polygon
    area = np.bincount(owner, weights=0.5 * cross, minlength=len(polys))
    np.testing.assert_allclose(area, shapely.area(polys), rtol=1e-9)
    tri_geoms = shapely.polygons(np.concatenate([a, b, c, a], axis=1).reshape(-1, 4, 2))
    centroids = shapely.centroid(tri_geoms)
    assert shapely.contains(polys[owner], centroids).all()
    # no Steiner point: the vertices are the polygons' own, bit for bit
    ring_xy = {tuple(p) for p in shapely.get_coordinates(polys).tolist()}
    assert {tuple(p) for p in coords[np.unique(tris)].tolist()} <= ring_xy
    # edge-to-edge: an edge of one triangle only lies on a polygon's boundary
    edges = {}
    for t in tris.tolist():
        for i in range(3):
            edges[(t[i], t[(i + 1) % 3])] = True
    lone = [(u, v) for (u, v) in edges if (v, u) not in edges]
    boundary = shapely.boundary(polys)
    segs = shapely.linestrings(
        np.stack([coords[[u for u, _ in lone]], coords[[v for _, v in lone]]], 1)
    )
    all_boundary = shapely.union_all(boundary)
    for seg in segs:
        on = shapely.intersection(seg, all_boundary).length
        assert on == pytest.approx(seg.length, rel=1e-9), "an edge through a vertex"
    # empty circles: for every interior edge, the opposite vertex is not inside the circle
    ids = {}
    for k, t in enumerate(tris.tolist()):
        for i in range(3):
            ids[(t[i], t[(i + 1) % 3])] = (k, t[(i + 2) % 3])
    for (u, v), (_, w) in ids.items():
        if (v, u) not in ids or u > v:
            continue
        x = ids[(v, u)][1]
        P = coords[[u, v, w]] - coords[x]
        M = np.column_stack([P, (P**2).sum(1)])
        scale = np.abs(P).max() ** 4
        assert np.linalg.det(M) <= 1e-9 * scale, "an illegal edge is left"


CASES = {
    "square with a hole": shapely.Polygon(
        [(0, 0), (10, 0), (10, 10), (0, 10)], [[(2, 2), (2, 8), (8, 8), (8, 2)]]
    ),
    # a hole whose corners line up with the outer ring's vertices (ear clipping bridges along
    # the line and leaves edges through vertices unless repaired)
    "collinear bridge": shapely.Polygon(
        [(0, 0), (4, 0), (4, 6), (5, 6), (5, 0), (30, 0), (30, 12), (0, 12)],
        [[(17, 6.0), (18, 6.0), (18, 9), (17, 9)]],
    ),
    "comb": shapely.Polygon(
        [(0, 0), (12, 0), (12, 1), (11, 1), (11, 5), (10, 5), (10, 1), (8, 1), (8, 5), (7, 5)]
        + [(7, 1), (5, 1), (5, 5), (4, 5), (4, 1), (2, 1), (2, 5), (1, 5), (1, 1), (0, 1)]
    ),
    "grid staircase": shapely.Polygon(
        [(0, 0), (6, 0), (6, 1), (5, 1), (5, 2), (4, 2), (4, 3), (3, 3), (3, 4), (0, 4)]
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_triangulation_of_hand_made_polygons(name):
    polys = np.array([CASES[name]], dtype=object)
    coords, tris, owner = triangulate(polys)
    check_triangulation(polys, coords, tris, owner)
    # a triangulation of a simple polygon with h holes and n vertices has n + 2h - 2 triangles
    n = len(shapely.get_coordinates(polys)) - 1 - len(CASES[name].interiors)
    assert len(tris) == n + 2 * len(CASES[name].interiors) - 2


def test_the_result_does_not_depend_on_the_starting_triangulation():
    # a grid polygon: many vertices on common circles, where only the tie-break decides
    poly = shapely.Polygon(
        [
            (0, 0),
            (1, 0),
            (2, 0),
            (3, 0),
            (4, 0),
            (4, 1),
            (4, 2),
            (3, 2),
            (2, 2),
            (1, 2),
            (0, 2),
            (0, 1),
        ]
    )
    coords, tris, _ = triangulate(np.array([poly], dtype=object))
    ref = triangle_set(coords, tris)
    # other starting triangulations: fans from every vertex of the (convex) rectangle
    ring_ids = [
        int(np.nonzero((coords == p).all(1))[0][0]) for p in np.array(poly.exterior.coords)[:-1]
    ]
    for start in range(len(ring_ids)):
        r = ring_ids[start:] + ring_ids[:start]
        fan = np.array([[r[0], r[i], r[i + 1]] for i in range(1, len(r) - 1)], dtype=np.int64)
        # a fan from a vertex in the middle of a side has zero-area triangles: flipped away
        out = delaunay_flips(coords, fan)
        a, b, c = coords[out[:, 0]], coords[out[:, 1]], coords[out[:, 2]]
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (
            c[:, 0] - a[:, 0]
        )
        assert (cross > 0).all(), start
        assert triangle_set(coords, out) == ref, start


def random_polygon_with_holes(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    ang = np.sort(rng.choice(3600, n, replace=False)) * (2 * np.pi / 3600)
    rad = 5 + 4 * rng.random(n)
    outer = shapely.Polygon(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
    holes = []
    for _ in range(int(rng.integers(0, 4))):
        c = rng.random(2) * 6 - 3
        k = int(rng.integers(3, 8))
        a = np.sort(rng.choice(360, k, replace=False)) * (2 * np.pi / 360)
        r = 0.3 + 0.6 * rng.random(k)
        h = shapely.Polygon(c + np.column_stack([r * np.cos(a), r * np.sin(a)]))
        if outer.buffer(-0.2).contains(h) and all(h.distance(o) > 0.1 for o in holes):
            holes.append(h)
    return shapely.Polygon(outer.exterior, [h.exterior for h in holes])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_random_polygons_with_holes(seed):
    poly = random_polygon_with_holes(seed)
    if not poly.is_valid:  # a hole too close to a spike of the outer ring
        return
    polys = np.array([poly], dtype=object)
    coords, tris, owner = triangulate(polys)
    check_triangulation(polys, coords, tris, owner)
    if hasattr(shapely, "constrained_delaunay_triangles"):  # shapely >= 2.1: GEOS's own CDT
        ref = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
        ref_set = {frozenset(map(tuple, np.asarray(t.exterior.coords)[:3].tolist())) for t in ref}
        # random coordinates: no four vertices on a circle, so the CDT is unique
        assert triangle_set(coords, tris) == ref_set
    # and the convex partition tiles the polygon with convex pieces
    coords, pieces, _ = convex_partition(polys)
    areas = []
    for p in pieces:
        g = shapely.Polygon(coords[p])
        assert g.is_valid and g.convex_hull.area == pytest.approx(g.area, rel=1e-9, abs=1e-12)
        areas.append(g.area)
    assert sum(areas) == pytest.approx(poly.area, rel=1e-9)


def test_unknown_method_lists_the_valid_ones():
    from polytope_planner.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="bayazit.*hm, triangles"):
        convex_partition(np.array([shapely.box(0, 0, 1, 1)], dtype=object), "bayazit")


def check_partition(polys, coords, pieces, part):
    """Strictly convex ccw pieces that tile the polygons edge-to-edge."""
    polys = np.asarray(polys, dtype=object)
    area = np.zeros(len(polys))
    directed = set()
    for p, k in zip(pieces, np.asarray(part).tolist()):
        v = coords[p]
        e = np.roll(v, -1, axis=0) - v
        f = np.roll(e, -1, axis=0)
        cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
        norm = np.hypot(*e.T) * np.hypot(*f.T)
        assert (cross > 1e-9 * norm).all(), "a reflex or 180-degree corner"
        area[k] += 0.5 * float(
            np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(np.roll(v[:, 0], -1), v[:, 1])
        )
        directed |= {(a, b) for a, b in zip(p, p[1:] + p[:1])}
    np.testing.assert_allclose(area, shapely.area(polys), rtol=1e-9)
    # edge-to-edge: an edge without its reverse lies on the polygons' boundary
    lone = [(a, b) for a, b in directed if (b, a) not in directed]
    boundary = shapely.union_all(shapely.boundary(polys))
    segs = shapely.linestrings(
        np.stack([coords[[a for a, _ in lone]], coords[[b for _, b in lone]]], 1)
    )
    np.testing.assert_allclose(
        shapely.length(shapely.intersection(segs, boundary)), shapely.length(segs), rtol=1e-9
    )


def pillars(n_x=4, n_y=3):
    """A room with a grid of octagonal pillars: 8 reflex vertices each, 45 degrees apiece."""
    a = np.pi / 8 + np.arange(8) * np.pi / 4
    octagon = 1.5 * np.column_stack([np.cos(a), np.sin(a)])
    holes = [octagon[::-1] + (6.0 + 7.0 * i, 5.0 + 6.5 * j) for i in range(n_x) for j in range(n_y)]
    return shapely.Polygon(
        [(0, 0), (7.0 * n_x + 5, 0), (7.0 * n_x + 5, 6.5 * n_y + 4), (0, 6.5 * n_y + 4)], holes
    )


def test_pillars_take_few_pieces():
    """Every reflex vertex of a pillar needs a diagonal, and a diagonal between two pillars
    serves two: at least ``reflex / 2 + 1 - holes`` pieces (37 here), ``reflex + 1 - holes``
    (85) with one diagonal per reflex vertex; Hertel-Mehlhorn (longest diagonal first) takes
    61."""
    poly = pillars()
    polys = np.array([poly], dtype=object)
    coords, pieces, part = convex_partition(polys)
    check_partition(polys, coords, pieces, part)
    reflex, holes = 8 * 12, 12
    assert len(pieces) <= 0.8 * reflex + 1 - holes, len(pieces)


@pytest.mark.parametrize("name", sorted(CASES))
def test_convex_partition_of_the_cases(name):
    polys = np.array([CASES[name]], dtype=object)
    coords, pieces, part = convex_partition(polys)
    check_partition(polys, coords, pieces, part)


@pytest.mark.parametrize("shuffle", [False, True])
def test_t_junctions_are_split_in_as_many_passes_as_needed(shuffle):
    """A triangle whose two edges run through vertices (a bottom and a left midpoint) is
    split edge-to-edge: the first pass splits one edge, the next the other (looking only at
    the triangles the first added). With the coordinates in x order the candidates of an
    edge are a slice of them; shuffled, every vertex is a candidate."""
    from polytope_planner.maps.decomposition import _split_t_junctions

    pts = np.array([[0.0, 0.0], [0.0, 2.0], [0.0, 4.0], [2.0, 0.0], [4.0, 0.0]])
    ring = [0, 3, 4, 2, 1]  # ccw: (0,0) (2,0) (4,0) (0,4) (0,2)
    perm = np.random.default_rng(1).permutation(5) if shuffle else np.arange(5)
    coords = pts[perm]
    new_id = np.argsort(perm)  # old id -> new id
    n = len(coords)
    ids = new_id[ring]
    boundary = np.sort(
        [min(a, b) * n + max(a, b) for a, b in zip(ids.tolist(), np.roll(ids, -1).tolist())]
    )
    tris = np.array([new_id[[0, 4, 2]]], dtype=np.int64)  # the big triangle, edges through
    out, owner = _split_t_junctions(coords, tris, np.zeros(1, dtype=np.int64), boundary)
    assert (owner == 0).all()
    poly = shapely.Polygon(pts[ring])
    check_triangulation([poly], coords, out, owner)
    assert len(out) == 3  # the first pass's two triangles, one of them split again
