"""ros/costmap.py: costmap_2d's cost translation, the costmap tracker (full grids, window
updates, bad input) and the planner seam. No rospy: runs where ROS is absent."""

import math
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from polytope_planner.errors import InvalidMapError, InvalidParameterError
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.planner import PlannerConfig
from polytope_planner.ros.costmap import (
    COST_TRANSLATION,
    CostmapTracker,
    FullRebuilds,
    check_cells,
    merge_windows,
    obstacle_value,
    translate_costs,
    updated_planner,
)


def reference_translation(cost):
    """costmap_2d_publisher.cpp's table, written out from its source, one cost at a time."""
    if cost == 0:
        return 0
    if cost == 253:
        return 99
    if cost == 254:
        return 100
    if cost == 255:
        return -1
    return 1 + (97 * (cost - 1)) // 251


# ------------------------------------------------------------------------- translation
def test_translation_table_is_costmap_2d_s():
    assert COST_TRANSLATION.dtype == np.int8
    assert [int(v) for v in COST_TRANSLATION] == [reference_translation(c) for c in range(256)]
    # the scaled range fills 1..98 without gaps and never reaches the special values
    scaled = COST_TRANSLATION[1:253]
    assert set(scaled.tolist()) == set(range(1, 99))
    assert np.all(np.diff(scaled.astype(int)) >= 0)
    with pytest.raises(ValueError):
        COST_TRANSLATION[0] = 5  # read-only


def test_translate_costs_keeps_shape_and_refuses_non_costs():
    costs = np.array([[0, 254], [255, 128]])
    out = translate_costs(costs)
    assert out.shape == (2, 2) and out.dtype == np.int8
    assert out.tolist() == [[0, 100], [-1, reference_translation(128)]]
    for bad in ([256], [-1]):
        with pytest.raises(InvalidParameterError):
            translate_costs(bad)


@pytest.mark.parametrize("threshold", range(1, 255))
def test_obstacle_value_never_misses_an_obstacle(threshold):
    """Every cost >= threshold is an obstacle after the translation; for 253 and 254 exactly
    those costs are (the scaled range loses resolution, so below that it errs on the safe
    side only)."""
    value = obstacle_value(threshold)
    costs = np.arange(0, 255)
    as_obstacle = COST_TRANSLATION[costs] >= value
    assert np.all(as_obstacle[costs >= threshold])
    if threshold >= 253:
        assert np.array_equal(as_obstacle, costs >= threshold)
    else:  # the lower costs counted as obstacles share the threshold's value
        extra = costs[as_obstacle & (costs < threshold)]
        assert all(reference_translation(int(c)) == value for c in extra)
    assert COST_TRANSLATION[255] < value  # no information is never an obstacle by value


@pytest.mark.parametrize("bad", [0, 255, 1.5, True, "254"])
def test_obstacle_value_refuses_other_thresholds(bad):
    with pytest.raises(InvalidParameterError):
        obstacle_value(bad)


# ------------------------------------------------------------------------- tracker
def full(tracker, values, stamp=1, resolution=0.05, origin=(-1.0, 2.0, 0.0)):
    h, w = values.shape
    tracker.set_full(values.ravel(), w, h, resolution, origin, "odom", stamp)


def test_full_grid_to_gridmap_follows_the_threshold_and_unknown():
    rng = np.random.default_rng(3)
    costs = rng.integers(0, 256, size=(7, 9))
    t = CostmapTracker()
    full(t, translate_costs(costs))
    snap = t.take()
    assert snap.full and snap.window is None and snap.merged == 1
    grid = snap.to_gridmap()  # lethal only, unknown as obstacle
    assert grid.frame_id == "odom" and grid.resolution == 0.05
    assert grid.origin == (-1.0, 2.0, 0.0)
    np.testing.assert_array_equal(grid.unknown, costs == 255)
    np.testing.assert_array_equal(grid.occupied, (costs == 254) | (costs == 255))
    grid = snap.to_gridmap(obstacle_cost=253, unknown_as_obstacle=False)
    np.testing.assert_array_equal(grid.occupied, (costs == 253) | (costs == 254))


def test_updates_write_their_window_and_merge_until_taken():
    """Random windows applied to the tracker and to a plain array the test keeps: same cells,
    and the merged window holds every cell that changed."""
    rng = np.random.default_rng(7)
    h, w = 20, 30
    ref = np.zeros((h, w), dtype=np.int8)
    t = CostmapTracker()
    full(t, ref, stamp=0)
    t.take()
    for round_ in range(20):
        before = ref.copy()
        for k in range(int(rng.integers(1, 5))):
            x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
            uw, uh = int(rng.integers(1, w - x + 1)), int(rng.integers(1, h - y + 1))
            data = rng.choice([0, 50, 99, 100, -1], size=uh * uw).astype(np.int8)
            t.apply_update(x, y, uw, uh, data, stamp=round_ * 10 + k + 1)
            ref[y : y + uh, x : x + uw] = data.reshape(uh, uw)
        snap = t.take()
        np.testing.assert_array_equal(snap.values, ref)
        assert not snap.full and snap.stamp == round_ * 10 + k + 1 and snap.merged == k + 1
        x0, y0, x1, y1 = snap.window
        changed = np.argwhere(before != ref)
        if len(changed):
            assert changed[:, 0].min() >= y0 and changed[:, 0].max() < y1
            assert changed[:, 1].min() >= x0 and changed[:, 1].max() < x1
    snap.values[:] = 1  # a snapshot is a copy
    assert t.take() is None
    t.apply_update(0, 0, 1, 1, [5], stamp=1000)
    assert t.take().values[0, 1] == ref[0, 1]


def test_a_full_grid_after_updates_makes_the_snapshot_full():
    t = CostmapTracker()
    full(t, np.zeros((4, 4), np.int8), stamp=1)
    t.take()
    t.apply_update(0, 0, 2, 2, [100] * 4, stamp=2)
    full(t, np.zeros((5, 6), np.int8), stamp=3)  # resized
    t.apply_update(5, 4, 1, 1, [100], stamp=4)
    snap = t.take()
    assert snap.full and snap.window is None and snap.merged == 3
    assert snap.values.shape == (5, 6) and snap.values.sum() == 100 and snap.stamp == 4


def test_an_empty_update_only_moves_the_stamp():
    t = CostmapTracker()
    full(t, np.zeros((3, 3), np.int8), stamp=1)
    t.take()
    t.apply_update(0, 0, 0, 0, [], stamp=5)
    snap = t.take()
    assert not snap.full and snap.window is None and snap.stamp == 5
    assert not snap.values.any()


@pytest.mark.parametrize(
    "update, what",
    [
        ((3, 0, 2, 1, [0, 0]), "outside"),  # x + width beyond the 4 columns
        ((0, 3, 1, 1, [0]), "outside"),  # y beyond the 3 rows
        ((-1, 0, 1, 1, [0]), "outside"),
        ((0, 0, 2, 2, [0, 0, 0]), "values"),  # data length != width * height
        ((0, 0, 1, 1, [300]), "int8"),
    ],
)
def test_a_bad_update_leaves_the_costmap_as_it_was(update, what):
    t = CostmapTracker()
    grid = np.arange(12, dtype=np.int8).reshape(3, 4)
    full(t, grid, stamp=1)
    t.take()
    with pytest.raises(InvalidMapError, match=what):
        t.apply_update(*update, stamp=2)
    assert t.take() is None and t.stamp == 1
    t.apply_update(0, 0, 1, 1, [-1], stamp=3)  # a good one still applies
    snap = t.take()
    expected = grid.copy()
    expected[0, 0] = -1
    np.testing.assert_array_equal(snap.values, expected)


def test_an_older_update_and_an_update_before_any_grid_are_refused():
    t = CostmapTracker()
    assert not t.has_grid
    with pytest.raises(InvalidMapError, match="before any full grid"):
        t.apply_update(0, 0, 1, 1, [0], stamp=1)
    full(t, np.zeros((2, 2), np.int8), stamp=10)
    with pytest.raises(InvalidMapError, match="older"):
        t.apply_update(0, 0, 1, 1, [100], stamp=9)
    assert t.take().values.sum() == 0


@pytest.mark.parametrize(
    "change, what",
    [
        (dict(resolution=float("nan")), "resolution"),
        (dict(resolution=0.0), "resolution"),
        (dict(resolution=-0.05), "resolution"),
        (dict(origin=(float("nan"), 0.0, 0.0)), "origin"),
        (dict(data_len=5), "values"),
        (dict(width=0), "empty"),
        (dict(width=5, height=5, data_len=25), "max_cells"),
    ],
)
def test_a_bad_full_grid_keeps_the_last_good_costmap(change, what):
    t = CostmapTracker(max_cells=20)
    good = np.full((2, 3), 7, np.int8)
    full(t, good, stamp=1)
    t.take()
    w, h = change.get("width", 3), change.get("height", 2)
    data = np.zeros(change.get("data_len", w * h), np.int8)
    with pytest.raises(InvalidMapError, match=what):
        t.set_full(
            data,
            w,
            h,
            change.get("resolution", 0.05),
            change.get("origin", (0.0, 0.0, 0.0)),
            "map",
            stamp=2,
        )
    assert t.take() is None and t.stamp == 1
    t.apply_update(0, 0, 1, 1, [1], stamp=3)
    snap = t.take()
    assert snap.values.shape == (2, 3) and snap.values[1, 2] == 7 and snap.resolution == 0.05


def test_check_cells_and_merge_windows():
    assert check_cells(4, 5, 20) == (4, 5)
    assert check_cells(4000, 5000, None) == (4000, 5000)
    with pytest.raises(InvalidMapError, match="max_cells"):
        check_cells(5000, 5001, 25_000_000)
    assert merge_windows(None, (1, 2, 3, 4)) == (1, 2, 3, 4)
    assert merge_windows((0, 5, 2, 6), (1, 2, 3, 4)) == (0, 2, 3, 6)
    assert merge_windows(None, None) is None


def test_tracker_doctests():
    import doctest

    from polytope_planner.ros import costmap

    assert doctest.testmod(costmap).failed == 0


# ------------------------------------------------------------------------- the seam
def test_updated_planner_plans_on_the_new_grid():
    """The seam's planner is the new grid's: a box on the straight route is avoided by the
    safety offset, measured on the new grid's cells (with the clearance bound inherited from
    the old grid)."""
    grid = demo_map()
    planner = updated_planner(None, grid, PlannerConfig())
    assert planner.grid is grid
    res = grid.resolution
    ox, oy = grid.origin[:2]
    before = planner.plan((6.0, 3.6), (9.5, 3.6)).path.points
    mx, my = before[len(before) // 2]  # a 0.6 m box on the route
    occ = grid.occupied.copy()
    rows = slice(int((my - 0.3 - oy) / res), int((my + 0.3 - oy) / res))
    cols = slice(int((mx - 0.3 - ox) / res), int((mx + 0.3 - ox) / res))
    occ[rows, cols] = True
    boxed = GridMap(occ, grid.unknown, res, grid.origin, grid.frame_id)
    window = (cols.start, rows.start, cols.stop, rows.stop)
    new = updated_planner(planner, boxed, PlannerConfig(), window)
    assert new.grid is boxed
    # the certificate's clearance bound came from the old grid's, loosened at the box
    assert boxed._cache.get("bound_generation") == 1
    offset = new.config.map.safety_offset
    result = new.plan((6.0, 3.6), (9.5, 3.6))
    cells = np.argwhere(occ)
    centres = np.column_stack([ox + (cells[:, 1] + 0.5) * res, oy + (cells[:, 0] + 0.5) * res])
    pts = result.path.points
    # distance from each path point to the nearest obstacle cell square
    d = np.full(len(pts), math.inf)
    for c in np.array_split(centres, max(1, len(centres) // 2000)):
        dx = np.maximum(np.abs(pts[:, None, 0] - c[None, :, 0]) - res / 2, 0.0)
        dy = np.maximum(np.abs(pts[:, None, 1] - c[None, :, 1]) - res / 2, 0.0)
        d = np.minimum(d, np.sqrt(dx * dx + dy * dy).min(axis=1))
    assert d.min() >= offset - 1e-6


# ------------------------------------------------------------------------- full rebuilds
class _Spawned:
    """A ``spawn`` that keeps the background jobs to run them when the test says so."""

    def __init__(self):
        self.jobs = []

    def __call__(self, fn):
        self.jobs.append(fn)

    def run(self):
        jobs, self.jobs = self.jobs, []
        for fn in jobs:
            fn()


class _Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def _version(grid, full=False):
    """A stand-in for a planner version: what FullRebuilds reads of one."""
    update = None if full else SimpleNamespace(full_rebuild=False)
    return SimpleNamespace(update=update, grid=grid, config=PlannerConfig())


def _boxed(grid, col, row, size=4):
    occ = grid.occupied.copy()
    occ[row : row + size, col : col + size] = True
    return GridMap(occ, grid.unknown, grid.resolution, grid.origin, grid.frame_id), (
        col,
        row,
        col + size,
        row + size,
    )


def test_full_rebuild_after_the_versions_and_only_of_the_current_grid():
    """After ``every_updates`` incremental versions one full build of the current grid runs
    in the background; it is handed over for that version, equal to a build from scratch, and
    the schedule starts over on it."""
    grid = demo_map()
    spawned, done = _Spawned(), []
    rebuilds = FullRebuilds(every_updates=2, spawn=spawned, on_done=lambda: done.append(1))
    planner = updated_planner(None, grid, PlannerConfig())
    assert rebuilds.step(planner) is None and not spawned.jobs  # a full build: no drift
    free = np.argwhere(~grid.occupied)
    for k, (r, c) in enumerate(free[:: max(1, len(free) // 3)][1:3]):
        g, win = _boxed(planner.grid, int(c), int(r))
        planner = updated_planner(planner, g, PlannerConfig(), win)
        assert planner.update is not None and not planner.update.full_rebuild
        assert rebuilds.step(planner) is None
        assert len(spawned.jobs) == k  # started at the second version, not before
    assert rebuilds.running and rebuilds.started == 1
    assert rebuilds.step(planner) is None and len(spawned.jobs) == 1  # one at a time
    spawned.run()
    assert done == [1]
    rebuilt = rebuilds.step(planner)
    assert rebuilt is not None and rebuilt is not planner and rebuilds.swapped == 1
    assert rebuilt.grid is planner.grid and rebuilt.update is None
    fresh = updated_planner(None, planner.grid, PlannerConfig())
    assert len(rebuilt.pmap.polytopes) == len(fresh.pmap.polytopes)
    for a, b in zip(rebuilt.pmap.polytopes, fresh.pmap.polytopes):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    # the caller makes it current: a full build, nothing due any more
    assert rebuilds.step(rebuilt) is None and rebuilds.versions_since_full == 0
    assert not rebuilds.due() and not rebuilds.running


def test_an_overtaken_rebuild_is_dropped_and_tried_again_later():
    grid = demo_map()
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=2, spawn=spawned)
    rebuilds.step(_version(grid, full=True))
    v1, v2, v3 = _version(grid), _version(grid), _version(grid)
    rebuilds.step(v1)
    rebuilds.step(v2)
    assert len(spawned.jobs) == 1  # the grid of v2 is being rebuilt
    spawned.run()
    assert rebuilds.step(v3) is None  # a newer version overtook it: never v2's map for v3
    assert rebuilds.dropped == 1 and rebuilds.swapped == 0 and not rebuilds.running
    assert rebuilds.versions_since_full == 3  # the drift stays counted
    assert not spawned.jobs  # again only after as many versions
    rebuilds.step(_version(grid))
    assert not spawned.jobs
    v5 = _version(grid)
    rebuilds.step(v5)
    assert len(spawned.jobs) == 1
    spawned.run()
    assert rebuilds.step(v5) is not None and rebuilds.swapped == 1


def test_full_rebuild_by_time_needs_an_updated_map():
    grid = demo_map()
    spawned, clock = _Spawned(), _Clock()
    rebuilds = FullRebuilds(period=10.0, spawn=spawned, clock=clock)
    full = _version(grid, full=True)
    rebuilds.step(full)
    clock.now += 60.0
    rebuilds.step(full)
    assert not spawned.jobs  # a full build has no drift to reset, however old
    v1 = _version(grid)
    rebuilds.step(v1)  # 60 s after the full build: due at once
    assert len(spawned.jobs) == 1
    spawned.run()
    assert rebuilds.step(v1) is not None
    rebuilds.step(_version(grid, full=True))  # the rebuilt one made current
    v2 = _version(grid)
    clock.now += 5.0
    rebuilds.step(v2)
    assert not spawned.jobs  # 5 s of 10
    clock.now += 5.0
    rebuilds.step(v2)  # woken by the node's timer, no new version
    assert len(spawned.jobs) == 1


def test_a_failed_rebuild_keeps_the_current_map(monkeypatch):
    import polytope_planner.ros.costmap as costmap

    def failing(grid, config):
        raise InvalidMapError("no free space")

    monkeypatch.setattr(costmap, "PolytopePlanner", failing)
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=1, spawn=spawned)
    v1 = _version(demo_map())
    rebuilds.step(v1)
    spawned.run()
    assert rebuilds.step(v1) is None
    assert isinstance(rebuilds.last_error, InvalidMapError) and rebuilds.dropped == 1
    assert len(spawned.jobs) == 0 and not rebuilds.running


def test_full_rebuilds_disabled_and_bad_parameters():
    spawned = _Spawned()
    rebuilds = FullRebuilds(0, 0.0, spawn=spawned)
    assert not rebuilds.enabled
    for _ in range(5):
        rebuilds.step(_version(demo_map()))
    assert not spawned.jobs and rebuilds.step(None) is None
    for bad in ((-1, 0.0), (0, -1.0), (1.5, 0.0), (True, 0.0), (0, float("nan"))):
        with pytest.raises(InvalidParameterError):
            FullRebuilds(*bad)


def test_full_rebuild_in_a_thread_while_the_current_planner_plans():
    """The default spawn is a thread: queries on the current planner go on meanwhile, and the
    rebuilt planner comes once ``on_done`` has been called."""
    grid = demo_map()
    ready = threading.Event()
    rebuilds = FullRebuilds(every_updates=1, on_done=ready.set)
    planner = updated_planner(None, grid, PlannerConfig())
    rebuilds.step(planner)
    g, win = _boxed(grid, 10, 10)
    planner = updated_planner(planner, g, PlannerConfig(), win)
    assert rebuilds.step(planner) is None and rebuilds.running
    before = planner.plan((1.0, 1.0), (8.0, 6.0)).path.length  # while it builds
    assert ready.wait(60.0)
    rebuilt = rebuilds.step(planner)
    assert rebuilt is not None and rebuilt.grid is g
    assert rebuilt.plan((1.0, 1.0), (8.0, 6.0)).path.length == pytest.approx(before, rel=0.05)
