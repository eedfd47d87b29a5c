"""Property tests of the polytope map on random grids (hypothesis; HYPOTHESIS_PROFILE=long)."""

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from polytope_checks import check_all

from polytope_planner.errors import NoFreeSpaceError, OffsetTooLargeError
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import random_map


@st.composite
def maps_and_options(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    h = draw(st.integers(20, 90))
    w = draw(st.integers(20, 90))
    grid = random_map(
        seed,
        height=h,
        width=w,
        n_rects=draw(st.integers(0, 12)),
        n_discs=draw(st.integers(0, 8)),
        resolution=draw(st.sampled_from([0.05, 0.1])),
        origin=(draw(st.floats(-5, 5)), draw(st.floats(-5, 5)), draw(st.floats(-3.2, 3.2))),
        border=draw(st.booleans()),
        unknown_fraction=draw(st.sampled_from([0.0, 0.3])),
    )
    res = grid.resolution
    opts = MapBuildOptions(
        safety_offset=draw(st.floats(0.0, 5.0)) * res,
        rdp_outer=draw(st.floats(0.0, 0.5)) * res,
        rdp_inner=draw(st.floats(0.0, 0.5)) * res,
        join_style=draw(st.sampled_from(["mitre", "round"])),
        decomposition=draw(st.sampled_from(["hm", "hm", "triangles"])),
        unknown_as_obstacle=draw(st.booleans()),
    )
    return grid, opts


@given(maps_and_options())
def test_random_maps(case):
    grid, opts = case
    try:
        pm = build_polytope_map(grid, opts)
    except (NoFreeSpaceError, OffsetTooLargeError):
        return
    check_all(pm, grid, opts)
    assert 0 <= pm.primary_region < pm.stats["n_regions"]
    assert pm.stats["coverage_ratio"] == pytest.approx(1.0, abs=1e-6)


@st.composite
def noisy_grids(draw):
    """Salt-and-pepper grids: one-cell walls, diagonal contacts, specks (the hard cases)."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    h, w = draw(st.integers(15, 60)), draw(st.integers(15, 60))
    occ = rng.random((h, w)) < draw(st.floats(0.0, 0.35))
    return GridMap(occ, np.zeros_like(occ), 0.05)


@given(noisy_grids(), st.floats(0.0, 0.15))
def test_noisy_grids(grid, offset):
    opts = MapBuildOptions(safety_offset=offset)
    try:
        pm = build_polytope_map(grid, opts)
    except (NoFreeSpaceError, OffsetTooLargeError):
        return
    check_all(pm, grid, opts)


#: a salt-and-pepper grid (row 0 at y = 0) on which three hole corners lie exactly on one line:
#: GEOS's Delaunay triangulation spanned them with one edge (a T-junction, a portal that is
#: not a whole edge) until the T-junction split ran on its triangles too
COLLINEAR_CORNERS = """
...#...................#.......................
...............................................
............................#..................
...............#.........#.....................
........................................#.....#
....................#..........................
..................................##...........
.......#..........................#............
.#.........................#.......#...........
........#.......................#.........#....
...............................................
......................#........................
...............................................
.#.............................................
..........................#...............#....
.#...................#...........#.............
"""


def test_collinear_hole_corners_stay_edge_to_edge():
    occ = np.array([[c == "#" for c in row] for row in COLLINEAR_CORNERS.split()])
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.0078125)
    pm = build_polytope_map(grid, opts)
    assert pm.stats["n_portals_by_tolerance"] == 0
    check_all(pm, grid, opts)


@pytest.mark.xfail(
    shapely.geos_version >= (3, 12),
    strict=True,
    raises=AssertionError,
    reason="known defect (session 8) with GEOS 3.14 (shapely 2.2; GEOS 3.11 is exact here): at "
    "an exactly 2 o_p wide pinch between an obstacle corner's arc and a wall, one polytope "
    "vertex lies 4e-6 m (8e-5 cells) beyond o_p, above the exact map's 2e-5 cells of round-off "
    "(the certificate's 1 mm still holds)",
)
def test_pinch_of_exactly_twice_the_offset_keeps_the_offset():
    """Found by Hypothesis in test_random_maps: a 10-cell gap (0.5 m = 2 o_p) between a block
    and the border. With GEOS 3.11 (Noetic's shapely 2.0.7, noble's 2.0.3) the map keeps the
    offset; with GEOS 3.14 it does not yet. Strict: when the defect is fixed this test fails
    as XPASS there, and the marker must go."""
    occ = np.zeros((52, 44), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[1:7, 29:33] = occ[3:5, 8:19] = occ[18:22, 14:22] = occ[18:27, 25:31] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05, (0.0, 0.0, 0.0))
    opts = MapBuildOptions(safety_offset=0.25, unknown_as_obstacle=False)
    check_all(build_polytope_map(grid, opts), grid, opts)
