"""Polytope map construction (map_builder, decomposition) on shared and generated maps."""

import math

import numpy as np
import pytest
import shapely
from conftest import shared_map_path
from polytope_checks import (
    check_clearance,
    check_disjoint,
    check_polytopes,
    check_portals,
    check_regions,
    grid_eroded_coverage,
    polytope_geoms,
)

from polytope_planner.errors import (
    InvalidParameterError,
    NoFreeSpaceError,
    OffsetTooLargeError,
)
from polytope_planner.maps.builder import (
    MapBuildOptions,
    _make_valid_evenodd,
    build_polytope_map,
    eroded_free_space,
)
from polytope_planner.maps.gridmap import GridMap, grid_from_occupancy, load_map_yaml
from polytope_planner.maps.mapgen import demo_map, draw_rect
from polytope_planner.maps.polytope_map import PolytopeMap

#: worst clearance loss (cells) the builder documents: RDP tolerance + sqrt(2)/2 - 1/2
STAIRCASE_LOSS = math.sqrt(0.5) - 0.5


def allowed_loss(opts, res):
    rdp = max(opts.resolved(res)["rdp_outer"], opts.resolved(res)["rdp_inner"]) / res
    return rdp + STAIRCASE_LOSS + 2e-4  # + collinear-vertex removal and snapping


def check_all(pmap, grid, opts):
    check_polytopes(pmap)
    check_disjoint(pmap)
    check_portals(pmap, edge_to_edge=True)
    check_regions(pmap)
    worst = check_clearance(
        pmap,
        grid,
        opts.safety_offset,
        allowed_loss(opts, grid.resolution),
        opts.unknown_as_obstacle,
    )
    # the polytopes tile the eroded free space exactly
    union = shapely.union_all(polytope_geoms(pmap))
    free = shapely.union_all(eroded_free_space(grid, opts))
    assert shapely.symmetric_difference(union, free).area <= 1e-7 * max(free.area, 1e-12)
    assert pmap.stats["n_unmatched_interior_edges"] == 0
    return worst


@pytest.fixture(scope="module")
def demo():
    return demo_map()


@pytest.fixture(scope="module")
def demo_pmap(demo):
    return build_polytope_map(demo)


# ---------------------------------------------------------------------- demo map
def test_demo_map_all_properties(demo, demo_pmap):
    worst = check_all(demo_pmap, demo, MapBuildOptions())
    assert worst * demo.resolution >= 0.2 - demo.resolution


def test_demo_regions_and_primary(demo, demo_pmap):
    assert demo_pmap.stats["n_regions"] == 2
    regions = demo_pmap.regions
    assert set(regions.tolist()) == {0, 1}
    # region 1 is the free island inside the block at cols 119..131, rows 104..131
    for p in demo_pmap.polytopes:
        if p.region == 1:
            c = p.centroid / demo.resolution
            assert 119 <= c[0] <= 131 and 104 <= c[1] <= 131
    assert demo_pmap.primary_region == 0
    # a robot inside the island makes it the primary region
    pm = build_polytope_map(demo, MapBuildOptions(robot=(125 * 0.05, 117 * 0.05)))
    assert pm.primary_region == 1 and pm.stats["robot_region"] == 1
    # a robot in a wall next to the big region -> nearest region within o_p + 1 cell
    pm = build_polytope_map(demo, MapBuildOptions(robot=(101.5 * 0.05, 30 * 0.05)))
    assert pm.primary_region == 0
    # far from any region (in the middle of the block, 5+ cells from the island's eroded space)
    assert build_polytope_map(demo, MapBuildOptions(robot=(117 * 0.05, 102 * 0.05))).stats[
        "robot_region"
    ] in (None, 0, 1)


def test_demo_holes_not_covered(demo, demo_pmap):
    geoms = polytope_geoms(demo_pmap)
    # centre of the square pillar, of the disc, and of the L block
    for cx, cy in [(146, 36), (150, 110), (24, 40)]:
        pt = shapely.Point(cx * 0.05, cy * 0.05)
        assert not any(g.covers(pt) for g in geoms)


def test_demo_thin_wall_respected(demo, demo_pmap):
    # the one-cell wall stub at col 170, rows 60..95: nothing within o_p - loss of it
    geoms = shapely.union_all(polytope_geoms(demo_pmap))
    wall = shapely.box(170 * 0.05, 60 * 0.05, 171 * 0.05, 95 * 0.05)
    assert geoms.distance(wall) >= 0.2 - allowed_loss(MapBuildOptions(), 0.05) * 0.05


def test_params_timings_stats(demo, demo_pmap):
    prm = demo_pmap.params
    assert prm["safety_offset"] == 0.2
    assert prm["rdp_outer"] == pytest.approx(0.025) and prm["rdp_inner"] == pytest.approx(0.025)
    assert prm["resolution"] == 0.05 and prm["decomposition"] == "hm"
    for key in (
        "threshold",
        "contours",
        "rdp",
        "offset",
        "difference",
        "partition",
        "adjacency",
        "total",
    ):
        assert key in demo_pmap.timings_ms and demo_pmap.timings_ms[key] >= 0
    st = demo_pmap.stats
    assert st["n_polytopes"] == len(demo_pmap.polytopes)
    assert st["n_portals"] == len(demo_pmap.portals)
    assert 0 < st["eroded_area"] < st["free_area"]
    assert st["covered_area"] == pytest.approx(st["eroded_area"], rel=1e-6)
    assert st["covered_area"] == pytest.approx(sum(p.area for p in demo_pmap.polytopes), rel=1e-9)
    assert st["coverage_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert st["free_area"] == pytest.approx(np.count_nonzero(~demo.occupied) * 0.05**2)


def test_save_load_round_trip(tmp_path, demo_pmap):
    path = str(tmp_path / "pmap.npz")
    demo_pmap.save(path)
    back = PolytopeMap.load(path)
    assert len(back) == len(demo_pmap)
    for p, q in zip(demo_pmap.polytopes, back.polytopes):
        assert np.array_equal(p.vertices, q.vertices) and p.region == q.region
        assert np.allclose(p.A, q.A) and np.allclose(p.b, q.b)
    assert [(p.i, p.j, p.edge_i, p.edge_j) for p in back.portals] == [
        (p.i, p.j, p.edge_i, p.edge_j) for p in demo_pmap.portals
    ]
    assert back.params == demo_pmap.params
    assert back.stats["n_polytopes"] == demo_pmap.stats["n_polytopes"]
    assert back.primary_region == demo_pmap.primary_region


def test_neighbours_api(demo_pmap):
    pt = demo_pmap.portals[0]
    assert demo_pmap.portal_between(pt.i, pt.j) is pt
    assert (pt.j, 0) in demo_pmap.neighbours(pt.i)


def test_triangles_decomposition_also_valid(demo):
    opts = MapBuildOptions(decomposition="triangles")
    pm = build_polytope_map(demo, opts)
    check_all(pm, demo, opts)
    assert len(pm) > len(build_polytope_map(demo))  # HM merges triangles


def test_round_joins(demo):
    opts = MapBuildOptions(join_style="round")
    pm = build_polytope_map(demo, opts)
    check_all(pm, demo, opts)


def test_grid_coverage_up_to_rdp(demo):
    # round joins: every cell centre at least o_p + rdp (0.5 cell) + half a cell (contours
    # through the cell centres cut diagonal contacts) + the chord sagitta from the obstacles
    # is covered
    opts = MapBuildOptions(join_style="round")
    pm = build_polytope_map(demo, opts)
    frac, n = grid_eroded_coverage(pm, demo, opts.safety_offset, 0.5 + 0.5 + 0.1)
    assert n > 1000 and frac == 1.0
    # mitre joins (default) lose corners of up to (sqrt(2) - 1) r at convex obstacle corners
    pm = build_polytope_map(demo)
    frac, n = grid_eroded_coverage(pm, demo, 0.2, 0.5 + 0.5 + (math.sqrt(2) - 1) * 4.5 + 0.1)
    assert frac == 1.0


def test_rotated_origin_is_a_rigid_motion(demo):
    yaw = 0.7
    rot = GridMap(demo.occupied, demo.unknown, 0.05, (1.5, -2.0, yaw))
    a = build_polytope_map(demo)
    b = build_polytope_map(rot)
    assert len(a) == len(b)
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    for p, q in zip(a.polytopes, b.polytopes):
        assert np.allclose(p.vertices @ R.T + [1.5, -2.0], q.vertices, atol=1e-9)
    check_all(b, rot, MapBuildOptions())


def test_unknown_as_free_option():
    occ = np.zeros((60, 80), dtype=np.int8)
    occ[20:40, 30:50] = -1  # an unknown block in the middle
    g = grid_from_occupancy(occ.ravel(), 80, 60, 0.05)
    as_obst = build_polytope_map(g)
    as_free = build_polytope_map(g, MapBuildOptions(unknown_as_obstacle=False))
    assert as_free.stats["eroded_area"] > as_obst.stats["eroded_area"] + 0.5
    check_all(as_free, g, MapBuildOptions(unknown_as_obstacle=False))


def test_min_obstacle_area_drops_specks():
    occ = np.zeros((80, 80), dtype=bool)
    occ[40, 40] = True  # one-cell speck
    occ[60:62, 60:62] = True  # 2x2 speck
    occ[10:14, 10:14] = True  # 4x4 block (16 cells)
    g = GridMap(occ, np.zeros_like(occ), 0.05)
    keep = build_polytope_map(g)
    assert keep.stats["n_dropped_obstacles"] == 0
    drop = build_polytope_map(g, MapBuildOptions(min_obstacle_area=5 * 0.05**2))
    assert drop.stats["n_dropped_obstacles"] == 2
    geoms = shapely.union_all(polytope_geoms(drop))
    assert geoms.covers(shapely.Point(40.5 * 0.05, 40.5 * 0.05))  # the speck is ignored
    assert not geoms.covers(shapely.Point(12 * 0.05, 12 * 0.05))  # the block is not
    assert len(drop) < len(keep)


def test_nested_island_in_obstacle_in_free_space():
    occ = np.zeros((100, 100), dtype=bool)
    draw_rect(occ, 20, 20, 80, 80)  # big obstacle
    draw_rect(occ, 30, 30, 70, 70, value=False)  # free island inside it
    draw_rect(occ, 45, 45, 55, 55)  # obstacle inside the island
    g = GridMap(occ, np.zeros_like(occ), 0.05)
    pm = build_polytope_map(g, MapBuildOptions(safety_offset=0.1))
    assert pm.stats["n_regions"] == 2
    check_all(pm, g, MapBuildOptions(safety_offset=0.1))
    geoms = polytope_geoms(pm)
    for pt in [(50, 50), (25, 50)]:  # inner obstacle, ring obstacle
        assert not any(gm.covers(shapely.Point(pt[0] * 0.05, pt[1] * 0.05)) for gm in geoms)
    assert any(gm.covers(shapely.Point(37 * 0.05, 50 * 0.05)) for gm in geoms)  # island
    assert any(gm.covers(shapely.Point(10 * 0.05, 50 * 0.05)) for gm in geoms)  # outside


def test_zero_offset_still_inside_free_cells():
    g = demo_map()
    opts = MapBuildOptions(safety_offset=0.0)
    pm = build_polytope_map(g, opts)
    check_all(pm, g, opts)


# ---------------------------------------------------------------------- shared maps
@pytest.mark.parametrize(
    "name",
    [
        "tb3_world",
        "aws_bookstore",
        "aws_small_house",
        "nav2_depot",
        "willow_2010",
        "nav2_planner_bench_100by100_20",
    ],
)
def test_shared_maps(name):
    grid = load_map_yaml(shared_map_path(name))
    opts = MapBuildOptions(safety_offset=0.2)
    pm = build_polytope_map(grid, opts)
    worst = check_all(pm, grid, opts)
    assert worst * grid.resolution >= 0.2 - grid.resolution  # the requirement
    assert pm.stats["n_regions"] >= 1 and len(pm) > 10


# ---------------------------------------------------------------------- ring repair
def _areas_and_lines(geom):
    parts = shapely.get_parts(geom)
    tid = shapely.get_type_id(parts)
    area = shapely.union_all(parts[(tid == 3) | (tid == 6)])
    lines = shapely.union_all(parts[(tid == 1) | (tid == 2) | (tid == 5)])
    return area, lines


def _crossing_parity(ring, x, y):
    """Even-odd rule by ray casting, written out point by point."""
    inside = False
    n = len(ring)
    for k in range(n):
        (x0, y0), (x1, y1) = ring[k], ring[(k + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def test_ring_repair_matches_geos_linework_on_generic_rings():
    rng = np.random.default_rng(7)
    rings = [rng.random((int(rng.integers(4, 30)), 2)) * 10 for _ in range(300)]
    polys = np.array([shapely.Polygon(r) for r in rings], dtype=object)
    polys = polys[~shapely.is_valid(polys)]
    assert len(polys) > 200
    for poly, mine in zip(polys, _make_valid_evenodd(polys)):
        # shapely.make_valid uses the "linework" method (the only one before shapely 2.1)
        ref_area, ref_lines = _areas_and_lines(shapely.make_valid(poly))
        area, lines = _areas_and_lines(mine)
        # GEOS < 3.12 (shapely 2.0 wheels) nodes some nearly touching edges a few 1e-6 apart
        tol = 1e-9 if shapely.geos_version >= (3, 12, 0) else 1e-5
        assert shapely.symmetric_difference(area, ref_area).area <= tol * max(ref_area.area, 1)
        assert shapely.symmetric_difference(lines, ref_lines).length <= tol
        assert shapely.is_valid(area)


def test_ring_repair_is_the_crossing_parity_and_keeps_zero_width_parts():
    # a square with a one-cell wall traced forth and back (a spike), a pinch (the ring touches
    # itself at (2, 4)), a bow tie and a part running back along itself (overlapping edges)
    rings = [
        [(0, 0), (4, 0), (4, 2), (6, 2), (4, 2), (4, 4), (0, 4)],
        [(0, 0), (4, 0), (2, 4), (1, 6), (3, 6), (2, 4), (0, 4)],
        [(0, 0), (4, 4), (4, 0), (0, 4)],
        [(0, 0), (6, 0), (6, 3), (2, 3), (2, 1), (4, 1), (4, 3), (0, 3)],
    ]
    polys = np.array([shapely.Polygon(r) for r in rings], dtype=object)
    assert not shapely.is_valid(polys).any()
    out = _make_valid_evenodd(polys)
    xs, ys = np.meshgrid(np.arange(-0.63, 7, 0.5), np.arange(-0.71, 7, 0.5))
    for ring, geom in zip(rings, out):
        area, _ = _areas_and_lines(geom)
        assert shapely.is_valid(area)
        for x, y in zip(xs.ravel().tolist(), ys.ravel().tolist()):
            assert shapely.contains_xy(area, x, y) == _crossing_parity(ring, x, y), (ring, x, y)
    area, lines = _areas_and_lines(out[0])
    assert area.area == pytest.approx(16.0)
    assert lines.equals(shapely.LineString([(4, 2), (6, 2)]))  # the spike, dilated later
    area, lines = _areas_and_lines(out[1])
    assert area.area == pytest.approx(12.0 + 2.0) and lines.is_empty
    # the notch [2, 4] x [1, 3] has winding number 0 (GEOS's linework method, which dissolves
    # the doubled edge (2, 3)-(4, 3) first, keeps it); that edge has the outside on both
    # sides: a line
    area, lines = _areas_and_lines(out[3])
    assert area.area == pytest.approx(18.0 - 4.0)
    assert lines.equals(shapely.LineString([(2, 3), (4, 3)]))


# ---------------------------------------------------------------------- bad input
def test_no_free_cell():
    g = GridMap(np.ones((10, 10), bool), np.zeros((10, 10), bool), 0.05)
    with pytest.raises(NoFreeSpaceError, match="no free cell"):
        build_polytope_map(g)


def test_offset_larger_than_every_region():
    g = demo_map()
    with pytest.raises(OffsetTooLargeError, match="3"):
        build_polytope_map(g, MapBuildOptions(safety_offset=3.0))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(safety_offset=-0.1), "safety_offset"),
        (dict(safety_offset=float("nan")), "safety_offset"),
        (dict(rdp_outer=-1.0), "rdp_outer"),
        (dict(rdp_inner="x"), "rdp_inner"),
        (dict(min_obstacle_area=-1.0), "min_obstacle_area"),
        (dict(decomposition="bayazit"), "hm, triangles"),
        (dict(join_style="bevel"), "mitre, round"),
        (dict(quad_segs=0), "quad_segs"),
        (dict(robot=(float("nan"), 0.0)), "robot"),
        (dict(robot=(1.0, 2.0, 3.0)), "robot"),
    ],
)
def test_invalid_options(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        MapBuildOptions(**kwargs)


def test_grid_type_checked():
    with pytest.raises(InvalidParameterError, match="GridMap"):
        build_polytope_map(np.zeros((4, 4)))
