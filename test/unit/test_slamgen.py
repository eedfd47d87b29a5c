"""Generated maps (polytope_planner.maps.mapgen): the SLAM-like maps have the features they
document, are deterministic per seed, keep their free space in one region, and the pipeline
(polytope map, planner) works on them."""

import functools

import cv2
import numpy as np
import pytest

from polytope_planner.errors import InvalidMapError, InvalidParameterError
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.slamgen import (
    SLAM_KINDS,
    free_start,
    main_free_region,
    slam_like_map,
)
from polytope_planner.options import MapBuildOptions
from polytope_planner.planner import PlannerConfig, PolytopePlanner

KINDS = sorted(SLAM_KINDS)
SEEDS = (0, 1, 2)
CASES = [(kind, seed) for kind in KINDS for seed in SEEDS]


@functools.lru_cache(maxsize=None)
def slam(kind, seed):
    return slam_like_map(kind, seed=seed)


def components(mask, connectivity=8):
    """(areas, centroids (x, y) in cells, stats) of the components of ``mask``."""
    _, _, stats, centroids = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=connectivity
    )
    return stats[1:, cv2.CC_STAT_AREA], centroids[1:], stats[1:]


def shift(a, dr, dc):
    """``out[r, c] = a[r + dr, c + dc]``, False outside."""
    out = np.zeros_like(a)
    h, w = a.shape
    out[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)] = a[
        max(0, dr) : h - max(0, -dr), max(0, dc) : w - max(0, -dc)
    ]
    return out


def wall_gaps(grid):
    """Number of 1-2-cell runs of free cells in a thin wall: two occupied cells on either
    side of the run along the wall, no occupied cell next to the run across it."""
    count = 0
    for occ, free in ((grid.lethal, grid.free), (grid.lethal.T, grid.free.T)):
        across = ~shift(occ, -1, 0) & ~shift(occ, 1, 0)
        for n in (1, 2):
            run = free & across
            for k in range(1, n):
                run &= shift(free, 0, k) & shift(across, 0, k)
            for k in (-2, -1, n, n + 1):
                run &= shift(occ, 0, k)
            count += int(np.count_nonzero(run))
    return count


# ---------------------------------------------------------------------- API and sizes
@pytest.mark.parametrize("kind", KINDS)
def test_deterministic_per_seed(kind):
    a, b = slam_like_map(kind, seed=5), slam_like_map(kind, seed=5)
    assert np.array_equal(a.values, b.values)
    assert np.array_equal(a.occupied, b.occupied) and np.array_equal(a.unknown, b.unknown)
    assert not np.array_equal(a.values, slam_like_map(kind, seed=6).values)


@pytest.mark.parametrize("kind", KINDS)
def test_size_and_values_as_documented(kind):
    grid = slam(kind, 0)
    width, height = SLAM_KINDS[kind]
    assert grid.shape == (round(height / 0.05), round(width / 0.05))
    assert grid.resolution == 0.05
    assert set(np.unique(grid.values).tolist()) == {-1, 0, 100}
    assert np.array_equal(grid.unknown, grid.values == -1)
    assert np.array_equal(grid.occupied, grid.values != 0)  # unknown counts as obstacle
    small = slam_like_map(kind, seed=1, resolution=0.1, size_m=(20.0, 12.0), origin=(1, 2, 0))
    assert small.shape == (120, 200) and small.resolution == 0.1
    assert small.origin == (1.0, 2.0, 0.0)


def test_warehouse_is_large():
    assert slam("warehouse", 0).shape == (1000, 1600)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(kind="castle"), ["castle", "office", "house", "warehouse"]),
        (dict(kind="house", resolution=0.0), ["resolution"]),
        (dict(kind="house", size_m=(5.0, 12.0)), ["width"]),
    ],
)
def test_invalid_arguments_say_what_is_wrong(kwargs, words):
    with pytest.raises(InvalidParameterError) as info:
        slam_like_map(**kwargs)
    assert all(w in str(info.value) for w in words)


# ---------------------------------------------------------------------- SLAM features
@pytest.mark.parametrize("kind, seed", CASES)
def test_speckle(kind, seed):
    areas, _, _ = components(slam(kind, seed).lethal)
    assert np.count_nonzero(areas == 1) >= 10  # isolated occupied cells


@pytest.mark.parametrize("kind, seed", CASES)
def test_gaps_in_thin_walls(kind, seed):
    assert wall_gaps(slam(kind, seed)) >= 1


@pytest.mark.parametrize("kind, seed", CASES)
def test_unknown_outside_and_in_patches(kind, seed):
    grid = slam(kind, seed)
    assert grid.unknown.mean() > 0.05
    border = np.concatenate([grid.unknown[0], grid.unknown[-1], grid.unknown[:, 0]])
    assert border.mean() > 0.9  # outside the building
    _, _, stats = components(grid.unknown)
    h, w = grid.shape
    x, y = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    inside = (x > 0) & (y > 0)
    inside &= (x + stats[:, cv2.CC_STAT_WIDTH] < w) & (y + stats[:, cv2.CC_STAT_HEIGHT] < h)
    assert np.count_nonzero(inside) >= 3  # furniture, shadows, closed rooms


@pytest.mark.parametrize("seed", SEEDS)
def test_office_has_chair_legs(seed):
    """Clusters of >= 4 small occupied blobs (1-2 cells) within a chair's 0.55 m."""
    grid = slam("office", seed)
    areas, centres, stats = components(grid.lethal)
    small = (areas <= 2) & (stats[:, cv2.CC_STAT_WIDTH] <= 2) & (stats[:, cv2.CC_STAT_HEIGHT] <= 2)
    c = centres[small] * grid.resolution
    near = np.linalg.norm(c[:, None] - c[None], axis=-1) < 0.55
    legs_of_chairs = np.count_nonzero(near.sum(axis=1) >= 4)  # itself and 3 more
    assert legs_of_chairs >= 12


# ---------------------------------------------------------------------- connectivity
@pytest.mark.parametrize("kind, seed", CASES)
def test_free_space_is_one_region(kind, seed):
    grid = slam(kind, seed)
    areas, _, _ = components(grid.free, connectivity=4)
    assert areas.max() >= 0.97 * np.count_nonzero(grid.free)
    region = main_free_region(grid)
    assert np.count_nonzero(region) == areas.max()
    for clearance in (0.0, 0.5):
        start = free_start(grid, clearance)
        r, c = np.floor(grid.world_to_cell([start])[0]).astype(int)
        assert region[r, c] and grid.distance_field()[r, c] >= clearance


def test_free_start_needs_a_free_region():
    full = np.ones((6, 6), dtype=bool)
    grid = GridMap(full, np.zeros_like(full), 0.05)
    assert not main_free_region(grid).any()
    with pytest.raises(InvalidMapError):
        free_start(grid)


# ---------------------------------------------------------------------- the pipeline
@pytest.mark.parametrize("kind, seed", CASES)
def test_polytope_map_and_far_apart_path(kind, seed):
    grid = slam(kind, seed)
    config = PlannerConfig(map=MapBuildOptions(safety_offset=0.2))
    pmap = build_polytope_map(grid, config.map)
    assert len(pmap.polytopes) > 50
    # the two centroids of the primary region farthest apart
    centres = np.array([p.centroid for p in pmap.polytopes if p.region == pmap.primary_region])
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    i, j = np.unravel_index(int(np.argmax(dist)), dist.shape)
    start, goal = centres[i], centres[j]
    assert dist[i, j] >= 0.4 * np.hypot(*grid.shape) * grid.resolution
    region = main_free_region(grid)
    for p in (start, goal):
        r, c = np.floor(grid.world_to_cell([p])[0]).astype(int)
        assert region[r, c]
    result = PolytopePlanner(grid, config, pmap=pmap).plan(start, goal)
    assert np.allclose(result.start_used, start) and np.allclose(result.goal_used, goal)
    assert result.path.length >= dist[i, j] - 1e-6


def test_docstring_examples():
    import doctest

    from polytope_planner.maps import slamgen

    result = doctest.testmod(slamgen, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
