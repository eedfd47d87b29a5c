"""The exact eroded free space (maps.exact_space): every point keeps o_p from every obstacle
square, checked independently (testing.clearance), and little of that space is lost."""

import math

import numpy as np
import pytest
import shapely

from polytope_planner.maps.cracks import crack_rings
from polytope_planner.maps.exact_space import _fans, crack_length, exact_regions, loss_bound
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import demo_map, random_map
from polytope_planner.options import MapBuildOptions
from polytope_planner.testing import exact_free_space as E
from polytope_planner.testing.clearance import min_clearance_cells

#: floating point of GEOS and the coordinate snapping (cells): 1e-6 m at 0.05 m cells
TOL_CELLS = 2e-5


def _points(regions, step=0.1):
    """Points on every region boundary (every ``step`` cells) and inside."""
    out = []
    for poly in regions:
        for ring in [poly.exterior] + list(poly.interiors):
            n = max(4, int(ring.length / step))
            out.append(
                shapely.get_coordinates(
                    shapely.line_interpolate_point(ring, np.linspace(0, 1, n), normalized=True)
                )
            )
        out.append(shapely.get_coordinates(poly.representative_point()))
    return np.concatenate(out)


def _check(grid, offset):
    free = exact_regions(grid, MapBuildOptions(safety_offset=offset))
    r = offset / grid.resolution
    obst = grid.occupied | grid.unknown
    pts = _points(free.regions)
    clear = min_clearance_cells(obst, pts, r + 1.0)
    assert clear.min() >= r - TOL_CELLS, (clear.min(), r)
    return free


@pytest.mark.parametrize("seed", range(6))
def test_every_point_keeps_the_offset_on_random_maps(seed):
    grid = random_map(seed=seed)
    _check(grid, 0.15 + 0.02 * seed)


def test_every_point_keeps_the_offset_on_the_demo_map_and_covers_it():
    grid = demo_map()
    free = _check(grid, 0.2)
    efs = E.exact_free_space(grid, 0.2)
    lo, _ = E.coverage(shapely.union_all(free.regions), efs)
    assert lo > 0.995
    lost = E.passages(shapely.union_all(free.regions), efs, 0.02, min_area=4.0)
    assert lost.split == 0 and lost.holes_lost == 0


def test_pinches_and_speckle():
    rng = np.random.default_rng(5)
    occ = rng.random((60, 80)) < 0.08  # speckle with many diagonal contacts
    occ[:, 0] = occ[:, -1] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    _check(grid, 0.1)


def test_a_cap_covers_its_disc_sector_within_the_tolerance():
    ring = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])  # ccw: obstacle inside
    r, tol = 4.0, 0.08
    # each corner's cap: the corner, then its tangent fan
    pts, cid, _, centre, _, _ = _fans([ring], r, tol)
    cs = [shapely.Polygon(np.vstack([centre[k], pts[cid == k]])) for k in range(len(centre))]
    assert len(cs) == 4
    corner = ring[2]
    sector = (
        shapely.Point(corner)
        .buffer(r, quad_segs=256)
        .intersection(shapely.box(corner[0], corner[1], corner[0] + r, corner[1] + r))
    )
    cap = [
        c
        for c in cs
        if c.distance(shapely.Point(corner)) < 1e-9
        and c.contains(shapely.Point(corner[0] + 1, corner[1] + 1))
    ][0]
    assert shapely.buffer(cap, 1e-9).covers(sector)
    far = max(shapely.Point(corner).distance(shapely.Point(p)) for p in cap.exterior.coords)
    assert r < far <= r + tol + 1e-9
    assert math.isclose(cap.area, sector.area, rel_tol=0.02)


@pytest.mark.parametrize("name", ["tb3_world", "aws_small_house", "aws_bookstore"])
def test_every_point_keeps_the_offset_on_shared_maps(name):
    from conftest import shared_map_path

    from polytope_planner.maps.gridmap import load_map_yaml

    _check(load_map_yaml(shared_map_path(name)), 0.2)


@pytest.mark.parametrize("seed", [1, 4])
def test_the_polytope_map_of_the_exact_free_space_meets_every_invariant(seed):
    from polytope_checks import check_all

    from polytope_planner.maps.builder import build_polytope_map

    grid = random_map(seed=seed)
    opts = MapBuildOptions(safety_offset=0.2, free_space="exact")
    pmap = build_polytope_map(grid, opts)
    assert pmap.params["free_space"] == "exact"
    worst = check_all(pmap, grid, opts)  # convex, disjoint, portals, regions, clearance
    assert worst >= 0.2 / grid.resolution - 2e-5


# ---------------------------------------------------------------------- coverage and passages
def _measure(grid, offset=0.2):
    """The regions' union checked against the independent bracket of the exact eroded free
    space: (coverage low bound, passages lost with gaps of 1 mm allowed)."""
    free = _check(grid, offset)
    union = shapely.union_all(free.regions)
    efs = E.exact_free_space(grid, offset)
    lo, _ = E.coverage(union, efs)
    lost = E.passages(union, efs, 0.001 / grid.resolution, min_area=4.0)
    return lo, lost


def _neck_grid(dx=8, dy=1):
    """Two wall blocks across a 70 x 45 map, the corner of one ``(dx, dy)`` cells from the
    facing corner of the other: the only way between the map's halves (at 0.05 m cells and
    o_p = 0.2 m, (8, 1) leaves a passage of sqrt(65) - 8 = 0.062 cells = 3.1 mm)."""
    occ = np.zeros((45, 70), bool)
    occ[20:22, :30] = True  # corner (30, 22): its top right
    occ[22 + dy : 24 + dy, 30 + dx :] = True  # corner (30 + dx, 22 + dy): bottom left
    return GridMap(occ, np.zeros_like(occ), 0.05)


def test_a_corner_corner_neck_of_3_mm_stays_open():
    grid = _neck_grid()
    lo, lost = _measure(grid)
    assert lost.checked == 1  # the exact eroded free space is one piece ...
    assert lost.split == 0 and lost.holes_lost == 0  # ... and so are the regions
    assert lo > 0.995


def test_the_neck_is_found_with_its_direction():
    from polytope_planner.maps.cracks import crack_rings
    from polytope_planner.maps.exact_space import necks

    grid = _neck_grid()
    cr = crack_rings(grid.occupied)
    nk = necks(cr.rings, 4.0, 10.0, grid.occupied)
    v = np.concatenate(cr.rings)
    got = {(tuple(v[c].tolist()), round(a, 6)) for c, a in zip(nk.corner, nk.angle)}
    ang = math.atan2(1, 8)
    assert ((30.0, 22.0), round(ang, 6)) in got
    assert ((38.0, 23.0), round(ang - math.pi, 6)) in got
    # both corners and their ring neighbours are protected from the simplification
    prot = np.concatenate(nk.protect)
    for p in [(30.0, 22.0), (38.0, 23.0)]:
        assert prot[np.all(v == p, axis=1)].all()
    # with a reach below the corners' distance sqrt(65): no neck
    wide = necks(cr.rings, 4.0, 8.05, grid.occupied)
    assert len(wide.corner) == 0 and not np.concatenate(wide.protect).any()


def test_a_closed_neck_stays_closed():
    # corners 8 cells apart at o_p = 4 cells: the exact space is closed there (two pieces)
    grid = _neck_grid(dx=8, dy=0)
    lo, lost = _measure(grid)
    assert lost.checked == 2 and lost.split == 0
    assert lo > 0.995


def test_a_room_pinched_to_the_outside_keeps_its_own_region():
    # a room whose wall touches a free cell outside at a corner only (8-connected free space
    # through a pinch): its obstacles are those inside it, not the wall's outer ring
    occ = np.zeros((60, 60), bool)
    occ[10:40, 10:40] = True
    occ[12:38, 12:38] = False  # the room
    # free cells in the wall on its diagonal: the room touches the outside at corners only
    occ[10, 10] = occ[11, 11] = False
    occ[25, 25] = True  # a pillar in the room
    occ[:, 0] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    lo, lost = _measure(grid)
    assert lost.checked == 2 and lost.split == 0 and lost.holes_lost == 0
    assert lo > 0.995


def test_a_long_wall_with_a_step_is_not_cut_by_the_simplification():
    occ = np.zeros((40, 80), bool)
    occ[30:, :] = True
    occ[29, 40:] = True  # a one-cell step half way
    occ[:, 0] = occ[:, -1] = True
    lo, lost = _measure(GridMap(occ, np.zeros_like(occ), 0.05))
    assert lo > 0.998 and lost.split == 0


@pytest.mark.parametrize("kind", ["house", "office"])
def test_generated_slam_maps_are_covered_with_every_passage(kind):
    from polytope_planner.maps.slamgen import slam_like_map

    grid = slam_like_map(kind, seed=0)
    if kind == "office":  # a corner of it (the full map takes a few seconds)
        grid = GridMap(grid.occupied[:240, :360], grid.unknown[:240, :360], grid.resolution)
    lo, lost = _measure(grid)
    assert lo >= 0.995, lo
    assert lost.split == 0 and lost.holes_lost == 0, lost


def test_a_shared_map_with_a_pocket_behind_a_neck_keeps_it():
    from conftest import shared_map_path

    from polytope_planner.maps.gridmap import load_map_yaml

    # aws_small_house: a pocket of 0.27 m^2 behind a 3 mm neck between two pillars' arcs
    lo, lost = _measure(load_map_yaml(shared_map_path("aws_small_house")))
    assert lo >= 0.995, lo
    assert lost.split == 0 and lost.holes_lost == 0, lost


def test_no_free_region_gives_the_same_message_in_both_modes():
    from polytope_planner.errors import OffsetTooLargeError
    from polytope_planner.maps.free_space import eroded_regions

    occ = np.zeros((12, 12), bool)
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    msgs = []
    for f, mode in [(eroded_regions, "contours"), (exact_regions, "exact")]:
        with pytest.raises(OffsetTooLargeError) as err:
            f(grid, MapBuildOptions(safety_offset=0.5, free_space=mode))
        msgs.append(str(err.value))
    assert msgs[0] == msgs[1] and "safety_offset 0.5 m" in msgs[0]


# ------------------------------------------------- direct growth of convex obstacles, tiling
def test_convex_rings_are_the_obstacles_that_turn_left_everywhere():
    from polytope_planner.maps.exact_space import _convex_rings

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    ell = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])
    got = _convex_rings([square, square[::-1], ell, square[:0]])
    assert got.tolist() == [True, False, False, False]


@pytest.mark.parametrize("seed", range(4))
def test_a_convex_obstacle_grown_directly_keeps_r_and_covers_its_exact_offset(seed):
    from shapely.geometry.polygon import orient

    from polytope_planner.maps.exact_space import FAN_CELLS, grown_convex

    rng = np.random.default_rng(seed)
    r, tol = float(rng.uniform(1.0, 5.0)), float(rng.uniform(0.01, 0.1))
    rings = []
    for _ in range(5):  # rectangles and a random convex polygon (ccw: obstacle inside)
        x, y = rng.uniform(0, 50, 2)
        w, h = rng.integers(1, 4, 2)
        rings.append(np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], dtype=float))
    pts = rng.uniform(0, 10, (12, 2)) + 60
    hull = orient(shapely.MultiPoint(pts).convex_hull, 1.0)  # ccw
    rings.append(np.asarray(hull.exterior.coords)[:-1])
    polys = grown_convex(rings + [rings[0][:0]], r, tol)
    assert len(polys) == len(rings)
    for ring, got in zip(rings, polys):
        obst = shapely.Polygon(ring)
        assert got.is_valid
        # every boundary point at least r from the obstacle (the exact offset is inside) ...
        b = got.exterior
        pts = shapely.line_interpolate_point(b, np.linspace(0, 1, 2000), normalized=True)
        d = shapely.distance(obst, pts)
        assert d.min() >= r - 1e-9
        assert shapely.buffer(got, 1e-9).covers(shapely.buffer(obst, r, quad_segs=64))
        # ... and at most the arc tolerance beyond it (scaled by (r + FAN) / r)
        assert d.max() <= (r + FAN_CELLS) * (1 + tol / r) + 1e-9
        # the mitre offset of the fanned ring gives the same polygon
        from polytope_planner.maps.exact_space import MITRE_LIMIT, _fanned

        ref = shapely.buffer(
            shapely.Polygon(_fanned([ring], r, tol)[0]),
            r,
            join_style="mitre",
            mitre_limit=MITRE_LIMIT,
        )
        assert shapely.symmetric_difference(ref, got).area <= 1e-6 * got.area


@pytest.mark.parametrize("seed", range(3))
def test_a_shell_shrunk_tile_by_tile_is_the_shell_shrunk_at_once(seed):
    from polytope_planner.maps import exact_space as X
    from polytope_planner.maps.cracks import crack_rings

    rng = np.random.default_rng(seed)
    occ = rng.random((90, 120)) < 0.3
    occ = np.asarray(cv2_open(occ))
    cr = crack_rings(occ)
    k = int(np.argmax([len(x) if not c else 0 for x, c in zip(cr.rings, cr.ccw)]))
    r = 2.0
    fan = X._fanned([cr.rings[k]], r, 0.04)[0]
    shell = shapely.Polygon(fan[::-1])
    kw = dict(join_style="mitre", mitre_limit=X.MITRE_LIMIT)
    ref = shapely.buffer(shell, -r, **kw)
    assert ref.area > 100
    for n in (len(fan), 9 * X.TILE_VERTICES, 49 * X.TILE_VERTICES):  # 1, 3 x 3, 7 x 7 tiles
        got = X.eroded_tiles(shell, r, n, kw)
        assert got.is_valid
        assert shapely.symmetric_difference(ref, got).area <= 1e-6 * max(ref.area, 1.0)
        # independently: the tiles' result keeps r from the outside of the shell
        pts = shapely.get_coordinates(shapely.boundary(got))
        assert shapely.distance(shell.exterior, shapely.points(pts)).min() >= r - 1e-6


def cv2_open(occ):
    """Blobs of obstacle (a few cells wide) in a walled map: a shell with many corners."""
    import cv2

    m = cv2.morphologyEx(occ.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    m[:, 0] = m[:, -1] = m[0, :] = m[-1, :] = 1
    return m.astype(bool)


def test_arc_segments_spend_the_budget_cheapest_first():
    from polytope_planner.maps.exact_space import arc_loss, arc_segments

    r, tol = 4.0, 0.08
    # a unit square (4 right angles) and a long bar with 45-degree corners (an octagon)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    octagon = np.array([[1, 0], [5, 0], [6, 1], [6, 2], [5, 3], [1, 3], [0, 2], [0, 1]], float)
    rings = [square, octagon]
    fine = arc_segments(rings, r, tol, 0.0)
    assert fine[0].tolist() == [4] * 4 and fine[1].tolist() == [2] * 8
    # the loss of a fan, independently: its tangent polygon minus the disc sector (shapely)
    for m in (1, 2, 4):
        a = math.pi / 2
        ang = np.linspace(0, a, m + 1)
        mid = 0.5 * (ang[1:] + ang[:-1])
        R = r / math.cos(a / (2 * m))
        pts = [(r, 0.0)] + [(R * math.cos(t), R * math.sin(t)) for t in mid] + [(0.0, r)]
        fan = shapely.Polygon([(0.0, 0.0)] + pts)
        sector = shapely.Point(0, 0).buffer(r, quad_segs=4096).intersection(shapely.box(0, 0, r, r))
        assert abs(float(arc_loss(a, m, r)) - (fan.area - sector.area)) < 1e-3
    sweep = np.array([math.pi / 2] * 4 + [math.pi / 4] * 8)
    fine_m = np.concatenate(fine)
    base = float(arc_loss(sweep, fine_m, r).sum())
    prev = fine_m
    for extra in (0.5, 2.0, 5.0, 50.0):
        got = arc_segments(rings, r, tol, base + extra, coarse_tol=0.0824 * r)
        m = np.concatenate(got)
        assert (m <= fine_m).all() and (m >= 1).all() and (m <= prev).all()
        assert float(arc_loss(sweep, m, r).sum()) <= base + extra + 1e-9
        # never coarser than the coarse tolerance: a right angle in 2, 45 degrees in 1
        assert (m[:4] >= 2).all()
        prev = m
    # the cheapest segments go first: a right angle's 4th (0.13 cells^2 at r = 4) before a
    # 45-degree corner's 2nd (0.26) and a right angle's 3rd (0.39)
    some = np.concatenate(arc_segments(rings, r, tol, base + 0.5, coarse_tol=0.0824 * r))
    assert sorted(some[:4].tolist()) == [3, 3, 3, 4] and (some[4:] == 2).all()
    for extra in (0.3, 1.0, 3.0, 7.0):
        m = np.concatenate(arc_segments(rings, r, tol, base + extra, coarse_tol=0.0824 * r))
        low = np.where(sweep > 1, 2, 1)
        taken = m < fine_m
        more = m > low
        cost_taken = arc_loss(sweep, m, r) - arc_loss(sweep, m + 1, r)
        cost_next = arc_loss(sweep, m - 1, r) - arc_loss(sweep, m, r)
        if taken.any() and more.any():
            assert cost_taken[taken].max() <= cost_next[more].min() + 1e-9
    # corners at necks keep the tolerance
    fixed = [np.ones(4, bool), np.zeros(8, bool)]
    kept = arc_segments(rings, r, tol, base + 50.0, fixed, coarse_tol=0.0824 * r)
    assert kept[0].tolist() == [4] * 4 and kept[1].tolist() == [1] * 8


def _speckles(n=12, seed=3):
    """A room with single-cell speckles, well apart (no necks between them)."""
    occ = np.zeros((120, 160), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    rng = np.random.default_rng(seed)
    for k in range(n):
        occ[20 + 25 * (k // 6) + rng.integers(0, 5), 15 + 22 * (k % 6) + rng.integers(0, 5)] = 1
    return GridMap(occ, np.zeros_like(occ), 0.05)


def test_isolated_speckles_are_grown_with_coarse_fans_that_keep_the_offset(monkeypatch):
    from polytope_planner.maps import exact_space as X
    from polytope_planner.maps.builder import build_polytope_map

    grid = _speckles()
    opts = MapBuildOptions(safety_offset=0.2, free_space="exact")
    lo, lost = _measure(grid)  # clearance checked by _check, independently
    assert lo >= 0.995 and lost.split == 0 and lost.holes_lost == 0, (lo, lost)
    free = exact_regions(grid, opts)
    holes = [len(h.coords) - 1 for p in free.regions for h in p.interiors]
    assert len(holes) == 12 and max(holes) <= 8, holes  # octagons (right angles in 2)
    coarse = len(build_polytope_map(grid, opts).polytopes)
    monkeypatch.setattr(X, "ARC_SHARE", 0.0)  # arc_tolerance everywhere
    holes = [len(h.coords) - 1 for p in exact_regions(grid, opts).regions for h in p.interiors]
    assert min(holes) >= 16, holes
    assert coarse < len(build_polytope_map(grid, opts).polytopes)


@pytest.mark.parametrize("name", ["tb3_world", "aws_bookstore"])
def test_shared_maps_with_coarse_fans_keep_coverage_and_passages(name):
    from conftest import shared_map_path

    from polytope_planner.maps.gridmap import load_map_yaml

    lo, lost = _measure(load_map_yaml(shared_map_path(name)))
    assert lo >= 0.995, lo
    assert lost.split == 0 and lost.holes_lost == 0 and lost.largest_cut_off == 0, lost


def test_a_cap_inside_another_cells_disc_is_hidden():
    from polytope_planner.maps.exact_space import covered_caps

    # the corner (1, 1) of the cell [0, 1]^2 faces the cell [2, 3]^2 diagonally
    occ = np.zeros((6, 6), dtype=bool)
    occ[0, 0] = occ[2, 2] = True
    padded = np.zeros((8, 8), dtype=np.uint8)
    padded[0, :] = padded[-1, :] = padded[:, 0] = padded[:, -1] = 1
    padded[1:-1, 1:-1] = occ
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # ccw around the cell
    hid = covered_caps([ring], 2.0, padded)[0]
    assert hid[2]  # (r, 0) + v, (0, r) + v and the tip (3, 3) are within 2 of [2, 3]^2
    # a small disc does not reach across the free cell between them
    assert not covered_caps([ring], 0.5, padded)[0][2]


def test_hidden_caps_change_nothing_of_the_free_space(monkeypatch):
    """With every other arc at arc_tolerance (no budget to move around), coarsening the hidden
    caps leaves the eroded free space as it is: they are inside other grown cells."""
    from polytope_planner.maps import exact_space as X

    monkeypatch.setattr(X, "ARC_SHARE", 0.0)
    rng = np.random.default_rng(3)
    occ = rng.random((70, 90)) < 0.12  # speckle: many cells a disc's width apart
    occ[:, 0] = occ[:, -1] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.1)
    hidden = X.covered_caps
    found = []

    def counted(rings, r, padded):
        out = hidden(rings, r, padded)
        found.append(sum(int(h.sum()) for h in out))
        return out

    def none(rings, r, padded):
        return [np.zeros(len(x), dtype=bool) for x in rings]

    monkeypatch.setattr(X, "covered_caps", counted)
    coarse = shapely.union_all(exact_regions(grid, opts).regions)
    assert found[0] > 50
    monkeypatch.setattr(X, "covered_caps", none)
    fine = shapely.union_all(exact_regions(grid, opts).regions)
    assert shapely.symmetric_difference(coarse, fine).area <= 1e-6 * fine.area


@pytest.mark.parametrize("seed", range(3))
def test_fanned_rings_enclose_their_obstacles_and_their_offsets_keep_r(seed):
    """The fans have no end points on the edges: each ring's edge into a corner ends at the
    fan's first vertex. The fanned obstacle still holds the original one (free rings: the
    fanned free polygon lies in the original one) and every point of its mitre offset by r
    is at least r from the original obstacle; the fans stay within FAN_CELLS / cos(step / 2)
    (< 2 FAN_CELLS) of their corners."""
    from polytope_planner.maps import exact_space as X
    from polytope_planner.maps.cracks import crack_rings

    rng = np.random.default_rng(seed)
    cr = crack_rings(cv2_open(rng.random((60, 80)) < 0.3))
    r, tol = 2.0, 0.04
    fans = X._fanned(cr.rings, r, tol)
    kw = dict(join_style="mitre", mitre_limit=X.MITRE_LIMIT)
    for ring, fan, ccw in zip(cr.rings, fans, cr.ccw.tolist()):
        orig = shapely.Polygon(ring)
        if not orig.is_valid or len(ring) < 4:
            continue
        got = shapely.Polygon(fan)
        assert got.is_valid
        inner, outer = (orig, got) if ccw else (got, orig)  # obstacle left: inside a ccw ring
        assert shapely.covers(shapely.buffer(outer, 1e-9), inner)
        assert shapely.distance(shapely.points(fan), orig.exterior).max() < 2 * X.FAN_CELLS
        # the mitre offset into the free space keeps r from the original ring
        grown = shapely.buffer(got, r if ccw else -r, **kw)
        if grown.is_empty:
            continue
        pts = shapely.get_coordinates(
            shapely.line_interpolate_point(
                shapely.boundary(grown), np.linspace(0, 1, 4000), normalized=True
            )
        )
        assert shapely.distance(orig.exterior, shapely.points(pts)).min() >= r - 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_the_crack_length_of_the_mask_is_the_length_of_its_crack_rings(seed):
    rng = np.random.default_rng(seed)
    obst = rng.random((23, 31)) < 0.3
    padded = np.ones((25, 33), dtype=np.uint8)
    padded[1:-1, 1:-1] = obst
    rings = crack_rings(obst).rings
    # summed Euclidean edge lengths of the closed rings
    length = sum(float(np.hypot(*(np.roll(x, -1, axis=0) - x).T).sum()) for x in rings)
    assert crack_length(padded) == length
    n_free = int(np.count_nonzero(~obst))
    assert loss_bound(rings, n_free, 2.0, crack_length(padded)) == loss_bound(rings, n_free, 2.0)
