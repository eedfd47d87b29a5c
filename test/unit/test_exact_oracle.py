"""The exact shortest-path oracle with clearance (testing/exact_oracle): closed forms, narrow
gaps, diagonal pinches, a sandwich between two polygonal approximations solved by the
independent VisibilityOracle, and the clearance of every returned path by
testing/clearance.min_clearance_cells."""

import doctest
import math

import numpy as np
import pytest
import shapely
from conftest import shared_map_path

from polytope_planner.maps.gridmap import GridMap, load_map_yaml
from polytope_planner.testing import exact_oracle as eo
from polytope_planner.testing.clearance import min_clearance_cells, to_cells
from polytope_planner.testing.exact_oracle import Arc, ExactOracle, Segment
from polytope_planner.testing.oracle import VisibilityOracle


def make_grid(obst, resolution=1.0, origin=(0.0, 0.0, 0.0), unknown=None):
    obst = np.asarray(obst, bool)
    unk = np.zeros_like(obst) if unknown is None else np.asarray(unknown, bool)
    return GridMap(obst | unk, unk, resolution, origin)


def world(oracle, *pts_cells):
    """World points (m) of cell-unit points."""
    return oracle.to_world(np.array(pts_cells, float))


def check_path(oracle, path, start, goal, need=None):
    """Pieces join up, start to goal; the finely sampled path keeps the clearance by the
    independent brute force of testing/clearance; the polyline is as long as the path."""
    res = oracle.resolution
    assert np.allclose(path.start, start, atol=1e-9) and np.allclose(path.goal, goal, atol=1e-9)
    ends = [np.asarray(path.start)]
    for p in path.pieces:
        a = p.points(10.0)
        assert np.allclose(a[0], ends[-1], atol=1e-9 * max(1.0, res))
        ends.append(a[-1])
    assert np.allclose(ends[-1], path.goal, atol=1e-9 * max(1.0, res))
    assert abs(sum(p.length for p in path.pieces) - path.length) < 1e-9 * max(1.0, path.length)
    pts = path.polyline(0.02 * res)
    assert np.allclose(pts[0], start) and np.allclose(pts[-1], goal)
    poly_len = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    assert path.length - 1e-3 * res <= poly_len <= path.length + 1e-9
    r = oracle.r if need is None else need
    clr = min_clearance_cells(oracle.obstacles, to_cells(oracle.grid, pts), r)
    assert clr.min() >= r - 1e-6, clr.min()


def test_docstring_examples():
    assert doctest.testmod(eo, optionflags=doctest.ELLIPSIS).failed == 0


# ---------------------------------------------------------------------- exact primitives
def test_segment_box_distance_matches_shapely():
    rng = np.random.default_rng(3)
    a = rng.uniform(-3, 3, size=(400, 2))
    b = a + rng.uniform(-4, 4, size=(400, 2)) * (rng.random((400, 1)) < 0.9)
    b[:20, 0] = a[:20, 0]  # vertical ones
    b[20:40, 1] = a[20:40, 1]  # horizontal ones
    lo = rng.uniform(-1, 0.5, size=(400, 2))
    hi = lo + rng.uniform(0.1, 2.0, size=(400, 2))
    d = eo._segment_box(a[:, 0], a[:, 1], b[:, 0], b[:, 1], lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    pt = np.all(a == b, axis=1)  # (GEOS warns about zero-length lines: points there)
    geoms = shapely.linestrings(np.stack([a, b], axis=1))
    geoms[pt] = shapely.points(a[pt])
    ref = shapely.distance(geoms, shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    assert np.allclose(d, ref, atol=1e-12)
    assert np.count_nonzero(d == 0) > 20 and np.count_nonzero(d > 0) > 100


def test_arc_box_distance_matches_dense_sampling():
    rng = np.random.default_rng(4)
    n = 300
    c = rng.uniform(-1, 1, size=(n, 2))
    r = rng.uniform(0.2, 2.0, size=n)
    ta = rng.uniform(-4, 4, size=n)
    tb = ta + rng.uniform(0, math.pi / 2, size=n)
    tb[:30] = ta[:30]  # single points
    lo = rng.uniform(-2, 1.5, size=(n, 2))
    hi = lo + rng.uniform(0.05, 2.0, size=(n, 2))
    d = eo._arc_box(c[:, 0], c[:, 1], r, ta, tb, lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    k = 20001
    t = ta[:, None] + (tb - ta)[:, None] * np.linspace(0, 1, k)[None, :]
    px = c[:, 0, None] + r[:, None] * np.cos(t)
    py = c[:, 1, None] + r[:, None] * np.sin(t)
    ref = eo._point_box(px, py, lo[:, 0, None], lo[:, 1, None], hi[:, 0, None], hi[:, 1, None])
    ref = ref.min(axis=1)
    step = r * (tb - ta) / (k - 1)
    assert np.all(d <= ref + 1e-12)
    assert np.all(d >= ref - step - 1e-12)
    assert np.count_nonzero(d == 0) > 10 and np.count_nonzero(d > 0) > 100


# ---------------------------------------------------------------------- closed forms
def test_single_square_closed_form_in_world_coordinates():
    obst = np.zeros((20, 20), bool)
    obst[9, 9] = True  # the square [9, 10] x [9, 10] (cells)
    oracle = ExactOracle(make_grid(obst, 0.1, (1.0, -2.0, 0.3)), 0.1)  # r = 1 cell
    assert oracle.r == pytest.approx(1.0)
    assert len(oracle.corners) == 4 and oracle.pinches == 0
    s, g = (5.0, 9.5), (14.0, 9.5)
    sw, gw = world(oracle, s, g)
    path = oracle.shortest_path(sw, gw)
    # around the square (either side, by symmetry): tangent, arc, the offset edge, arc, tangent
    v = (9.0, 10.0)
    d1 = math.hypot(s[0] - v[0], s[1] - v[1])
    normal = math.atan2(s[1] - v[1], s[0] - v[0]) % (2 * math.pi) - math.acos(1.0 / d1)
    arc = normal - math.pi / 2
    expected = 2 * (math.sqrt(d1 * d1 - 1.0) + arc) + 1.0
    assert path.length == pytest.approx(expected * 0.1, rel=1e-12)
    kinds = [type(p) for p in path.pieces]
    assert kinds == [Segment, Arc, Segment, Arc, Segment]
    assert all(p.radius == pytest.approx(0.1) for p in path.pieces if isinstance(p, Arc))
    assert path.pieces[2].length == pytest.approx(0.1)
    check_path(oracle, path, sw, gw)
    back = oracle.shortest_path(gw, sw)
    assert back.length == pytest.approx(path.length, rel=1e-12)


def test_straight_free_line_is_euclidean():
    obst = np.zeros((30, 40), bool)
    obst[10:20, 15:18] = True
    oracle = ExactOracle(make_grid(obst, 0.05, (-3.0, 4.0, -1.1)), 0.2)  # r = 4 cells
    rng = np.random.default_rng(5)
    done = 0
    while done < 10:
        s, g = rng.uniform([4, 4], [36, 26], size=(2, 2))
        seg = shapely.LineString([s, g])
        if seg.distance(shapely.box(15, 10, 18, 20)) < 4.0 + 1e-6:
            continue
        sw, gw = world(oracle, s, g)
        path = oracle.shortest_path(sw, gw)
        assert path.length == pytest.approx(0.05 * math.hypot(*(g - s)), rel=1e-12)
        assert len(path.pieces) == 1 and isinstance(path.pieces[0], Segment)
        done += 1


def test_points_closer_than_r_are_not_free():
    obst = np.zeros((20, 20), bool)
    obst[9, 9] = True
    oracle = ExactOracle(make_grid(obst, 0.1, (2.0, 1.0, 0.7)), 0.15)  # r = 1.5 cells
    goal = world(oracle, (3.0, 3.0))[0]
    for p, ok in (
        ((10.0 + 1.5 - 1e-3, 9.5), False),  # right of the square
        ((10.0 + 1.5 + 1e-3, 9.5), True),
        ((10.0 + 1.5 / math.sqrt(2) - 1e-3, 10.0 + 1.5 / math.sqrt(2) - 1e-3), False),  # corner
        ((10.0 + 1.5 / math.sqrt(2) + 1e-3, 10.0 + 1.5 / math.sqrt(2) + 1e-3), True),
        ((1.5 - 1e-3, 5.0), False),  # the map's border
        ((5.0, 20 - 1.5 + 1e-3), False),
        ((9.5, 9.5), False),  # inside the obstacle
        ((-1.0, 5.0), False),  # outside the map
    ):
        pw = world(oracle, p)[0]
        assert oracle.is_free(pw) is ok, p
        assert (oracle.shortest_path(pw, goal) is not None) is ok, p
        assert (oracle.shortest_path(goal, pw) is not None) is ok, p
    assert oracle.clearance(world(oracle, (12.0, 9.5))[0]) == pytest.approx(0.2, abs=1e-12)
    assert oracle.clearance(world(oracle, (9.5, 9.5))[0]) == 0.0
    with pytest.raises(ValueError):
        ExactOracle(make_grid(obst), 0.0)


def test_clearance_is_exact():
    rng = np.random.default_rng(6)
    obst = rng.random((25, 30)) < 0.15
    grid = make_grid(obst, 0.05, (1.0, 2.0, 0.4))
    oracle = ExactOracle(grid, 0.1)
    pts = rng.uniform([-1, -1], [31, 26], size=(1500, 2))
    pts[:100] = np.round(pts[:100])  # on grid vertices and edges
    c = oracle.clearance_cells(pts)
    ref = min_clearance_cells(obst, pts, 16.0)  # exact below 16 cells (all here)
    assert np.allclose(c, ref, atol=1e-12)
    # the package's own exact clearance agrees too
    pw = oracle.to_world(pts)
    assert np.allclose(oracle.clearance(pw), grid.clearance(pw), atol=1e-9)


# ---------------------------------------------------------------------- narrow passages
@pytest.mark.parametrize("components", [True, False])
@pytest.mark.parametrize("margin", [1e-3, -1e-3])
def test_gap_of_two_r_plus_minus(margin, components):
    obst = np.zeros((15, 20), bool)
    obst[:, 9:11] = True
    obst[6:9, 9:11] = False  # a gap of 3 cells, y in [6, 9]
    r = (3.0 - margin) / 2  # gap = 2 r + margin
    oracle = ExactOracle(make_grid(obst, 0.05, (0.5, 0.5, 0.2)), r * 0.05)
    oracle._use_components = components
    s, g = world(oracle, (3.0, 3.0), (17.0, 12.0))
    path = oracle.shortest_path(s, g)
    if margin > 0:
        assert path is not None
        assert path.length > 0.05 * math.hypot(14.0, 9.0)
        assert any(isinstance(p, Arc) for p in path.pieces)
        check_path(oracle, path, s, g)
    else:
        assert path is None
        assert oracle.is_free(s) and oracle.is_free(g)


# ---------------------------------------------------------------------- diagonal pinches
@pytest.mark.parametrize("components", [True, False])
def test_diagonal_staircase_blocks(components):
    obst = np.zeros((12, 12), bool)
    for k in range(12):
        obst[k, k] = True  # cells touch only at their corners
    oracle = ExactOracle(make_grid(obst), 0.01)
    oracle._use_components = components
    assert oracle.pinches == 11
    s, g = world(oracle, (2.0, 8.0), (8.0, 2.0))
    assert oracle.is_free(s) and oracle.is_free(g)
    assert oracle.shortest_path(s, g) is None
    s2 = world(oracle, (1.0, 9.0))[0]
    check_path(oracle, oracle.shortest_path(s, s2), s, s2)


def test_isolated_pinch_pair():
    obst = np.zeros((12, 12), bool)
    obst[5, 5] = obst[6, 6] = True  # [5, 6]^2 and [6, 7]^2 touch at (6, 6)
    r = 0.2
    oracle = ExactOracle(make_grid(obst), r)
    assert oracle.pinches == 1 and len(oracle.corners) == 6
    assert not np.any(np.all(oracle.corners == 6.0, axis=1))  # the pinch carries no arc
    s, g = (4.0, 8.0), (8.0, 4.0)  # the straight line runs through the pinch
    path = oracle.shortest_path(s, g)
    check_path(oracle, path, s, g)
    # around one of the two cells' far corners: (6, 7), (7, 7), (7, 6) or its mirror image
    polygonal = 2 * math.sqrt(5.0) + 2.0
    assert polygonal < path.length < polygonal + math.pi * r
    lo, hi = sandwich(obst, r, 16, s, g)
    assert lo - 1e-6 <= path.length <= hi + 1e-6
    assert hi - lo < 1e-3
    # the two free cells beside the pinch: no way through it
    a, b = (5.5, 6.5), (6.5, 5.5)
    assert oracle.shortest_path(a, b).length > 4.0


# ---------------------------------------------------------------------- sandwich
def buffered_free(obst, r, q):
    """Free space of the polygonal buffer of O by r with q segments per quarter circle,
    cut into unit tiles (polygons without holes, as VisibilityOracle takes them), and the
    whole free polygon."""
    h, w = obst.shape
    rr, cc = np.nonzero(obst)
    free = shapely.box(r, r, w - r, h - r)
    if len(rr):
        cells = shapely.union_all(shapely.box(cc, rr, cc + 1.0, rr + 1.0))
        free = free.difference(cells.buffer(r, quad_segs=q))
    xs, ys = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    tiles = shapely.box(xs.ravel(), ys.ravel(), xs.ravel() + 1, ys.ravel() + 1)
    polys = []
    for piece in shapely.intersection(free, tiles):
        for part in shapely.get_parts(piece):
            if part.geom_type == "Polygon" and part.area > 1e-12:
                assert len(part.interiors) == 0
                polys.append(np.asarray(part.exterior.coords)[:-1])
    return polys, free


def sandwich(obst, r, q, s, g):
    """Shortest lengths (cells) in complement(buffer(O, r)) (chords inside the discs: a
    superset of F_r) and in complement(buffer(O, r / cos(pi / 4q))) (a subset)."""
    out = []
    for rad in (r, r / math.cos(math.pi / (4 * q))):
        polys, free = buffered_free(obst, rad, q)
        if not (free.covers(shapely.Point(s)) and free.covers(shapely.Point(g))):
            out.append(math.inf)
            continue
        out.append(VisibilityOracle(polys).shortest(np.asarray(s), np.asarray(g))[0])
    return out


def test_sandwich_between_polygonal_buffers():
    rng = np.random.default_rng(7)
    checked, bent = 0, 0
    for trial in range(8):
        h, w = (int(v) for v in rng.integers(7, 11, size=2))
        obst = rng.random((h, w)) < 0.2
        if trial % 2:
            yy, xx = np.mgrid[:h, :w]  # many diagonal pinches
            obst = ((xx + yy) % 2 == 0) & (rng.random((h, w)) < 0.4)
        r = float(rng.uniform(0.1, 0.9))
        oracle = ExactOracle(make_grid(obst), r)
        _, inner = buffered_free(obst, r / math.cos(math.pi / 8), 2)
        pts = rng.uniform([0, 0], [w, h], size=(500, 2))
        pts = pts[shapely.covers(inner, shapely.points(pts))][:6]
        for s, g in zip(pts[0::2], pts[1::2]):
            path = oracle.shortest_path(s, g)
            length = math.inf if path is None else path.length
            gaps = []
            for q in (2, 4, 8):
                lo, hi = sandwich(obst, r, q, s, g)
                assert lo <= length + 1e-6 and length <= hi + 1e-6, (trial, q, lo, length, hi)
                gaps.append(hi - lo)
            if path is not None:
                check_path(oracle, path, s, g)
                checked += 1
                if gaps[0] > 1e-6:
                    bent += 1
                    assert gaps[2] < gaps[0]
                    assert gaps[2] < 0.05
    assert checked >= 15 and bent >= 5


# ---------------------------------------------------------------------- random grids
def test_random_grids_paths_keep_clearance():
    rng = np.random.default_rng(8)
    for _ in range(6):
        obst = rng.random((30, 36)) < 0.12
        obst[rng.integers(0, 30, 3), :20] = True  # a few walls
        origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-3, 3)))
        res = 0.05
        r = float(rng.uniform(0.3, 2.5))
        oracle = ExactOracle(make_grid(obst, res, origin), r * res)
        pts = rng.uniform([0, 0], [36, 30], size=(2000, 2))
        pts = pts[oracle.clearance_cells(pts) >= r][:12]
        for s, g in zip(oracle.to_world(pts[0::2]), oracle.to_world(pts[1::2])):
            path = oracle.shortest_path(s, g)
            oracle._use_components = False
            plain = oracle.shortest_path(s, g)
            oracle._use_components = True
            back = oracle.shortest_path(g, s)
            assert (path is None) == (plain is None) == (back is None)
            if path is None:
                continue
            assert plain.length == pytest.approx(path.length, rel=1e-12)
            assert back.length == pytest.approx(path.length, rel=1e-9)
            assert path.length >= math.hypot(*(g - s)) - 1e-12
            check_path(oracle, path, s, g)


def test_unknown_cells_as_obstacles_or_free():
    occ = np.zeros((10, 20), bool)
    unk = np.zeros_like(occ)
    unk[:, 9] = True  # a wall of unknown cells
    grid = make_grid(occ, 0.1, unknown=unk)
    s, g = (0.5, 0.5), (1.5, 0.5)
    assert ExactOracle(grid, 0.1).shortest_path(s, g) is None
    path = ExactOracle(grid, 0.1, unknown_as_obstacle=False).shortest_path(s, g)
    assert path.length == pytest.approx(1.0)


# ---------------------------------------------------------------------- shared maps
@pytest.mark.parametrize(
    "name, corners, pinches", [("tb3_world", 202, 1), ("aws_small_house", 323, 1)]
)
def test_shared_maps(name, corners, pinches):
    grid = load_map_yaml(shared_map_path(name))
    oracle = ExactOracle(grid, 0.2)
    assert len(oracle.corners) == corners and oracle.pinches == pinches
    rng = np.random.default_rng(9)
    pts = rng.uniform([0, 0], [grid.width, grid.height], size=(20000, 2))
    pts = pts[oracle.clearance_cells(pts) >= oracle.r][:40]
    found = 0
    for s, g in zip(oracle.to_world(pts[0::2]), oracle.to_world(pts[1::2])):
        path = oracle.shortest_path(s, g)
        if path is None:
            continue
        found += 1
        assert path.length >= math.hypot(*(g - s)) - 1e-12
        check_path(oracle, path, s, g)
    assert found >= 5
