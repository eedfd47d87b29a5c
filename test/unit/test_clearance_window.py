"""GridMap's exact clearance from the grid directly (the window scan) against brute force
over every obstacle square, and against the k-d tree of the obstacle boundary."""

import numpy as np
import pytest
from conftest import shared_map_path

from polytope_planner.maps import gridmap as gridmap_module
from polytope_planner.maps.gridmap import GridMap, load_map_yaml


def _brute_force(grid, pts):
    """Distance (cells) from each point to every obstacle square: the occupied cells and
    every cell of a ring two cells wide around the grid; 0 inside an obstacle cell."""
    occ = np.pad(grid.occupied, 2, constant_values=True)
    rows, cols = np.nonzero(occ)
    lo = np.column_stack([cols - 2, rows - 2]).astype(float)  # lower corners, cell units
    out = np.empty(len(pts))
    for i, p in enumerate(pts):
        d = np.maximum(np.maximum(lo - p, p - (lo + 1.0)), 0.0)
        out[i] = np.sqrt((d * d).sum(axis=1)).min()
    return out


def _window(grid, pts):
    """``clearance_cells`` by the window scan, whatever the batch size."""
    h, w = grid.shape
    cell = np.clip(np.floor(pts).astype(np.int64), 0, [w - 1, h - 1])
    inside = grid.occupied[cell[:, 1], cell[:, 0]]
    out = np.zeros(len(pts))
    free = ~inside
    out[free] = grid._window_clearance(pts[free], cell[free])
    return out


def _random_points(rng, grid, n):
    h, w = grid.shape
    pts = rng.random((n, 2)) * [w, h]
    pts[: n // 4] = np.round(pts[: n // 4] * 2.0) / 2.0  # corners and edge midpoints
    return pts


@pytest.mark.parametrize("seed", range(6))
def test_window_clearance_is_exact_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    for density in (0.0, 0.01, 0.1, 0.4, 0.8):
        h, w = (int(v) for v in rng.integers(1, 45, 2))
        occ = rng.random((h, w)) < density
        grid = GridMap(occ, np.zeros_like(occ), 0.05)
        pts = _random_points(rng, grid, 60)
        expected = _brute_force(grid, pts)
        got = grid.clearance_cells(pts)
        assert len(pts) <= gridmap_module.WINDOW_POINTS and "tree" not in grid._cache
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        # the same values as the k-d tree's, bit for bit
        tree = GridMap(occ, np.zeros_like(occ), 0.05)
        tree._boundary_tree()
        assert np.array_equal(tree.clearance_cells(pts), got)


def test_window_clearance_with_an_inherited_loose_bound():
    # the bound field only sizes the first windows: a loose one (inherited across versions,
    # lower near the changed window) must not change the values
    rng = np.random.default_rng(7)
    occ = rng.random((60, 70)) < 0.03
    old = GridMap(occ, np.zeros_like(occ), 0.05)
    old._centre_bound_field()
    occ2 = occ.copy()
    occ2[20:30, 25:40] = True
    occ2[5:8, 50:52] = False
    new = GridMap(occ2, np.zeros_like(occ2), 0.05)
    assert new.inherit_clearance_bound(old, [(25, 20, 40, 30), (50, 5, 52, 8)])
    pts = _random_points(rng, new, 200)
    np.testing.assert_allclose(new.clearance_cells(pts), _brute_force(new, pts), atol=1e-12)
    m, i = new.min_clearance_cells(pts)
    full = _brute_force(new, pts)
    assert m == pytest.approx(full.min(), abs=1e-12) and full[i] == pytest.approx(m, abs=1e-12)


def test_window_clearance_grows_the_window_in_open_space():
    # a large grid with one obstacle: the first windows hold nothing, then are doubled
    occ = np.zeros((120, 150), dtype=bool)
    occ[60, 75] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    pts = np.array([[75.5, 40.0], [10.2, 100.7], [140.0, 60.5], [76.0, 61.0], [74.25, 59.5]])
    np.testing.assert_allclose(grid.clearance_cells(pts), _brute_force(grid, pts), atol=1e-12)


@pytest.mark.parametrize("name", ["tb3_world", "willow_2010"])
def test_window_clearance_on_real_maps(name):
    grid = load_map_yaml(shared_map_path(name))
    rng = np.random.default_rng(3)
    free = np.argwhere(~grid.occupied)
    rc = free[rng.integers(len(free), size=120)]
    pts = np.vstack([rc[:, ::-1] + rng.random((120, 2)), _random_points(rng, grid, 40)])
    got = _window(grid, pts)
    np.testing.assert_allclose(got, _brute_force(grid, pts), rtol=0, atol=1e-12)
    # a batch above WINDOW_POINTS takes the k-d tree: the same values, bit for bit
    many = np.vstack([pts] * (gridmap_module.WINDOW_POINTS // len(pts) + 1))
    assert np.array_equal(grid.clearance_cells(many)[: len(pts)], got)
    assert "tree" in grid._cache
    assert np.array_equal(grid.clearance_cells(pts), got)
