"""build_polytope_map on the demo map, the shared maps and small hand-made grids."""

import math

import numpy as np
import pytest
import shapely
from conftest import shared_map_path
from polytope_checks import allowed_loss, check_all, grid_eroded_coverage, polytope_geoms

from polytope_planner.errors import (
    InvalidParameterError,
    NoFreeSpaceError,
    OffsetTooLargeError,
)
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
from polytope_planner.maps.gridmap import GridMap, grid_from_occupancy, load_map_yaml
from polytope_planner.maps.mapgen import demo_map, draw_rect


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
    assert demo_pmap.safety_offset == 0.2 and isinstance(demo_pmap.safety_offset, float)
    prm = demo_pmap.params
    assert prm["safety_offset"] == demo_pmap.safety_offset
    assert prm["rdp_outer"] == pytest.approx(0.025) and prm["rdp_inner"] == pytest.approx(0.025)
    assert prm["resolution"] == 0.05 and prm["decomposition"] == "hm"
    # the step names of the benchmark table, in pipeline order, then the total
    assert list(demo_pmap.timings_ms) == [
        "threshold",
        "contours",
        "rdp",
        "polygons",
        "offset",
        "difference",
        "clean",
        "partition",
        "adjacency",
        "output",
        "total",
    ]
    assert all(v >= 0 for v in demo_pmap.timings_ms.values())
    st = demo_pmap.stats
    assert st["n_polytopes"] == len(demo_pmap.polytopes)
    assert st["n_portals"] == len(demo_pmap.portals)
    assert 0 < st["eroded_area"] < st["free_area"]
    assert st["covered_area"] == pytest.approx(st["eroded_area"], rel=1e-6)
    assert st["covered_area"] == pytest.approx(sum(p.area for p in demo_pmap.polytopes), rel=1e-9)
    assert st["coverage_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert st["free_area"] == pytest.approx(np.count_nonzero(~demo.occupied) * 0.05**2)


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
    assert worst * grid.resolution >= 0.2 - grid.resolution  # within one cell of o_p
    assert pm.stats["n_regions"] >= 1 and len(pm) > 10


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
