"""The exact eroded free space bracket and the coverage / passage measures of testing."""

import math

import numpy as np
import pytest
import shapely

from polytope_planner.maps.gridmap import GridMap
from polytope_planner.testing import exact_free_space as E


def _grid(occ, res=0.05):
    occ = np.asarray(occ, dtype=bool)
    return GridMap(occ, np.zeros_like(occ), res)


def test_obstacle_squares_are_the_union_of_the_cells():
    rng = np.random.default_rng(4)
    for _ in range(5):
        occ = rng.random((17, 23)) < 0.3
        rows, cols = np.nonzero(occ)
        want = shapely.union_all(shapely.box(cols, rows, cols + 1, rows + 1))
        got = E.obstacle_squares(occ)
        assert shapely.symmetric_difference(got, want).area < 1e-9
    assert E.obstacle_squares(np.zeros((3, 3), bool)).is_empty


def test_one_square_has_the_analytic_area_inside_the_bracket():
    occ = np.zeros((80, 100), bool)
    occ[40, 50] = True
    r = 0.2 / 0.05
    efs = E.exact_free_space(_grid(occ), 0.2)
    exact = (100 - 2 * r) * (80 - 2 * r) - (1 + 4 * r + math.pi * r * r)
    lo, hi = efs.area_bounds
    assert lo <= exact <= hi
    # the bracket is tight: at most its tolerance times the square's grown boundary apart
    assert hi - lo <= efs.tolerance * (4 + 2 * math.pi * r) + 1e-9
    assert shapely.covers(shapely.buffer(efs.outer, 1e-9), efs.inner)
    # the square's corner arcs: a point at distance r - 1e-3 from a corner is outside inner
    corner = np.array([51.0, 41.0])
    p = corner + (r - 1e-3) * np.array([1.0, 1.0]) / math.sqrt(2)
    assert not shapely.contains_xy(efs.inner, *p) and not shapely.contains_xy(efs.outer, *p)
    p = corner + (r + efs.tolerance + 1e-3) * np.array([1.0, 1.0]) / math.sqrt(2)
    assert shapely.contains_xy(efs.inner, *p)


def _wall_with_gap(gap_cells):
    occ = np.zeros((60, 60), bool)
    occ[29:31, :] = True
    occ[29:31, 30 : 30 + gap_cells] = False
    return occ


def test_a_passage_cut_by_the_polytopes_is_found():
    r = 0.2  # 4 cells; a gap of 9 cells leaves a 1-cell passage
    efs = E.exact_free_space(_grid(_wall_with_gap(9)), r)
    assert E.topology(efs.inner) == (1, 0)
    assert E.passages(efs.inner, efs, 0.02).split == 0  # the exact space keeps it
    cut = shapely.difference(efs.inner, shapely.box(0, 28, 60, 32))  # across the door
    found = E.passages(cut, efs, 0.02)
    assert found.split == 1 and found.largest_cut_off > 100
    # a gap of 8 cells is exactly 2 r: closed, nothing to keep
    closed = E.exact_free_space(_grid(_wall_with_gap(8)), r)
    assert E.topology(closed.inner)[0] == 2


def test_a_loop_cut_by_the_polytopes_loses_a_hole():
    occ = np.zeros((60, 60), bool)
    occ[25:35, 25:35] = True  # a block in the middle: one hole
    efs = E.exact_free_space(_grid(occ), 0.2)
    assert E.topology(efs.inner) == (1, 1)
    cut = shapely.difference(efs.inner, shapely.box(29, 0, 31, 23))  # below the block
    assert E.passages(cut, efs, 0.02) == (1, 0, 1, 0.0)


@pytest.mark.parametrize("unknown_as_obstacle", [True, False])
def test_coverage_of_the_bracket_itself(unknown_as_obstacle):
    occ = np.zeros((40, 40), bool)
    occ[10:14, 10:30] = True
    unknown = np.zeros_like(occ)
    unknown[25:30, 5:15] = True
    g = GridMap(occ, unknown, 0.05)
    efs = E.exact_free_space(g, 0.15, unknown_as_obstacle=unknown_as_obstacle)
    lo, hi = E.coverage(efs.inner, efs)
    assert lo <= 1.0 <= hi + 1e-12 or hi == pytest.approx(1.0)
    assert lo > 0.99
    assert bool(shapely.intersects_xy(efs.outer, 10.0, 27.0)) is (not unknown_as_obstacle)
