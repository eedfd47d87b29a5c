"""The eroded free space: regions, their order and ids, the steps, the offset at sharp corners."""

import cv2
import numpy as np
import pytest
import shapely
from conftest import shared_map_path
from polytope_checks import allowed_loss, check_all, polytope_geoms

from polytope_planner.errors import NoFreeSpaceError, OffsetTooLargeError
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.free_space import eroded_free_space, eroded_regions
from polytope_planner.maps.gridmap import GridMap, grid_from_occupancy, load_map_yaml
from polytope_planner.maps.mapgen import demo_map, draw_rect
from polytope_planner.options import MapBuildOptions
from polytope_planner.timing import Stopwatch


@pytest.fixture(scope="module")
def demo():
    return demo_map()


def test_regions_by_decreasing_area_with_the_polytope_region_ids(demo):
    opts = MapBuildOptions()
    free = eroded_free_space(demo, opts)
    areas = [p.area for p in free]
    assert len(free) == 2 and areas == sorted(areas, reverse=True)
    assert all(p.geom_type == "Polygon" and p.is_valid for p in free)
    pm = build_polytope_map(demo, opts)
    geoms = polytope_geoms(pm)
    for k, region in enumerate(free):
        mine = shapely.union_all([g for g, p in zip(geoms, pm.polytopes) if p.region == k])
        assert shapely.symmetric_difference(mine, region).area <= 1e-9 * region.area
    assert pm.stats["region_areas"] == pytest.approx(areas, rel=1e-12)


def test_cell_units_and_steps(demo):
    watch = Stopwatch()
    contours = MapBuildOptions(free_space="contours")
    free = eroded_regions(demo, contours, watch)
    steps = ["threshold", "contours", "rdp", "polygons", "offset", "difference", "clean"]
    assert list(watch.timings()) == steps + ["total"]
    assert free.n_free_cells == np.count_nonzero(~demo.occupied)
    assert free.n_dropped_obstacles == 0 and free.n_boundary_vertices > 0
    # the same polygons as in metres, scaled by the resolution (origin 0, yaw 0)
    metres = eroded_free_space(demo, contours)
    assert [p.area * 0.05**2 for p in free.regions] == pytest.approx([p.area for p in metres])


def test_no_free_cell_says_why():
    occ = np.full(100, -1, dtype=np.int8)
    g = grid_from_occupancy(occ, 10, 10, 0.05)
    with pytest.raises(NoFreeSpaceError, match="unknown counted as obstacle"):
        eroded_free_space(g)
    g = GridMap(np.ones((10, 10), bool), np.zeros((10, 10), bool), 0.05)
    with pytest.raises(NoFreeSpaceError, match=r"10 x 10 cells\) has no free cell$"):
        eroded_free_space(g)


def test_a_room_too_small_for_the_offset():
    occ = np.ones((30, 30), dtype=bool)
    draw_rect(occ, 10, 10, 16, 16, value=False)  # 6 x 6 free cells: 0.3 m at 0.05 m
    g = GridMap(occ, np.zeros_like(occ), 0.05)
    assert len(eroded_free_space(g, MapBuildOptions(safety_offset=0.1))) == 1
    with pytest.raises(OffsetTooLargeError, match="safety_offset 0.15 m"):
        eroded_free_space(g, MapBuildOptions(safety_offset=0.15))


@pytest.mark.parametrize("join_style", ["mitre", "round"])
def test_sharp_obstacle_corners_keep_the_offset(join_style):
    # a wedge with an 11-degree tip at cell (120, 40): longer mitres than GEOS's limit
    img = np.zeros((80, 160), np.uint8)
    cv2.fillPoly(img, [np.array([(20, 30), (120, 40), (20, 50)], np.int32)], 1)
    occ = img.astype(bool)
    g = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.3, join_style=join_style)
    pm = build_polytope_map(g, opts)
    check_all(pm, g, opts)
    tip = shapely.box(120 * 0.05, 40 * 0.05, 121 * 0.05, 41 * 0.05)
    loss = allowed_loss(opts, 0.05) * 0.05
    assert shapely.union_all(polytope_geoms(pm)).distance(tip) >= 0.3 - loss


@pytest.mark.parametrize("union", ["union_all", "disjoint_subset_union"])
def test_the_general_unions_give_the_same_free_space(monkeypatch, union):
    """shapely < 2.1 (Python 3.8) has no ``disjoint_subset_union_all``: the grown obstacles are
    united by the own :func:`disjoint_subset_union` instead. Every union gives the same eroded
    free space (forced here, so every Python runs each path; the map has more obstacles than
    ``SUBSET_UNION_MIN``)."""
    import polytope_planner.maps.free_space as fs

    grid = load_map_yaml(shared_map_path("aws_small_house"))
    here = eroded_free_space(grid, MapBuildOptions())
    general = shapely.union_all if union == "union_all" else fs.disjoint_subset_union
    monkeypatch.setattr(fs, "_union", general)
    other = eroded_free_space(grid, MapBuildOptions())
    assert len(other) == len(here)
    for a, b in zip(other, here):
        assert shapely.symmetric_difference(a, b).area <= 1e-9 * b.area


def test_disjoint_subset_union_equals_the_union():
    """Random squares in clusters: the grouped union covers exactly what union_all covers and
    is a valid (multi)polygon."""
    from polytope_planner.maps.free_space import SUBSET_UNION_MIN, disjoint_subset_union

    rng = np.random.default_rng(3)
    centres = rng.uniform(0, 100, (8, 2))
    n = 4 * SUBSET_UNION_MIN
    xy = centres[rng.integers(0, 8, n)] + rng.normal(0, 3, (n, 2))
    squares = shapely.buffer(shapely.points(xy), 1.5, cap_style="square")
    got = disjoint_subset_union(squares)
    want = shapely.union_all(squares)
    assert shapely.is_valid(got)
    assert shapely.symmetric_difference(got, want).area <= 1e-9 * want.area


def test_components_label_each_node_by_its_component_minimum():
    from polytope_planner.maps.free_space import _components

    rng = np.random.default_rng(7)
    for n in (1, 5, 40):
        a = rng.integers(0, n, 2 * n)
        b = rng.integers(0, n, 2 * n)
        label = _components(n, a, b)
        # brute force: flood fill over the adjacency
        want = np.arange(n)
        adj = {k: set() for k in range(n)}
        for u, v in zip(a.tolist(), b.tolist()):
            adj[u].add(v)
            adj[v].add(u)
        for k in range(n):
            seen, stack = {k}, [k]
            while stack:
                for v in adj[stack.pop()] - seen:
                    seen.add(v)
                    stack.append(v)
            want[k] = min(seen)
        assert label.tolist() == want.tolist()
