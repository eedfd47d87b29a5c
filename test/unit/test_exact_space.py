"""The exact eroded free space (maps.exact_space): every point keeps o_p from every obstacle
square, checked independently (testing.clearance), and little of that space is lost."""

import math

import numpy as np
import pytest
import shapely

from polytope_planner.maps.exact_space import caps, exact_regions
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
    cs = caps([ring], r, tol)[0]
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
