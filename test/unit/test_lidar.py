"""The simulated lidar (testing/lidar.py) against brute-force marching and closed forms."""

import math

import numpy as np
import pytest

from polytope_planner.testing.lidar import (
    beam_angles,
    grid_ranges,
    polygon_ranges,
    simulate_scan,
)


def _march(blocked, origin, res, x, y, d, range_max, step=1e-4):
    """First distance along d at which the point is inside a blocked cell (brute force)."""
    t = np.arange(0.0, range_max, step)
    px = x + t * d[0]
    py = y + t * d[1]
    c = np.floor((px - origin[0]) / res).astype(int)
    r = np.floor((py - origin[1]) / res).astype(int)
    rows, cols = blocked.shape
    ok = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
    hit = np.zeros(len(t), dtype=bool)
    hit[ok] = blocked[r[ok], c[ok]]
    k = np.nonzero(hit)[0]
    return t[k[0]] if len(k) else np.inf


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grid_ranges_match_marching(seed):
    rng = np.random.default_rng(seed)
    blocked = rng.random((30, 40)) < 0.08
    origin, res = (-1.0, 0.5), 0.1
    x, y = -1.0 + 2.03, 0.5 + 1.37
    blocked[13, 20] = False  # the sensor's own cell is free
    angles = beam_angles(-math.pi, 2 * math.pi / 97, 97)
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    got = grid_ranges(blocked, origin, res, x, y, d, 2.5)
    for k in range(len(d)):
        want = _march(blocked, origin, res, x, y, d[k], 2.5)
        if np.isinf(want):
            assert np.isinf(got[k]) or got[k] > 2.5 - 2e-4
        else:
            assert got[k] == pytest.approx(want, abs=2e-4)


def test_axis_aligned_wall_and_no_return():
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[:, 7] = True  # cells x in [0.7, 0.8)
    r = simulate_scan(blocked, (0.0, 0.0), 0.1, (0.25, 0.55, 0.0), [0.0, math.pi], 3.0, depth=0)
    assert r[0] == pytest.approx(0.45)
    assert np.isinf(r[1])  # off the grid: free, nothing within range
    # range_max cuts the return
    r = simulate_scan(blocked, (0.0, 0.0), 0.1, (0.25, 0.55, 0.0), [0.0], 0.4)
    assert np.isinf(r[0])


def test_polygon_box_and_yaw():
    box = [(2.0, -0.5), (3.0, -0.5), (3.0, 0.5), (2.0, 0.5)]
    blocked = np.zeros((1, 1), dtype=bool)
    r = simulate_scan(
        blocked,
        (100.0, 100.0),
        0.1,
        (0.0, 0.0, math.pi / 2),
        [-math.pi / 2, 0.0],
        5.0,
        polygons=[box],
    )
    assert r[0] == pytest.approx(2.0 + 1e-3)  # yaw + angle = 0: at the box, 1 mm inside it
    assert np.isinf(r[1])
    # a beam through the corner region at 45 degrees from (1.5, -1) hits the bottom edge
    d = np.array([[math.cos(math.pi / 4), math.sin(math.pi / 4)]])
    got = polygon_ranges([box], 1.5, -1.0, d, 5.0)
    assert got[0] == pytest.approx(0.5 * math.sqrt(2))


def test_range_min_and_inside_obstacle():
    blocked = np.ones((4, 4), dtype=bool)
    r = grid_ranges(blocked, (0, 0), 1.0, 1.5, 1.5, np.array([[1.0, 0.0]]), 10.0)
    assert r[0] == 0.0
    r = simulate_scan(blocked, (0, 0), 1.0, (1.5, 1.5, 0.0), [0.0], 10.0, range_min=0.1)
    assert np.isinf(r[0])


def test_returns_mark_the_obstacle_cell_from_either_side():
    """The return point is in the blocked cell whichever face the beam hits (a point on the
    far face of a cell would be in the free neighbour)."""
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[5, 5] = True  # the square [0.5, 0.6) x [0.5, 0.6)
    for x, angle in ((0.2, 0.0), (0.9, math.pi)):
        r = simulate_scan(blocked, (0.0, 0.0), 0.1, (x, 0.55, 0.0), [angle], 3.0)
        hit_x = x + r[0] * math.cos(angle)
        assert int(math.floor(hit_x / 0.1 + 1e-12)) == 5, hit_x
