"""ros/costmap.py under load: the request activity that makes costmap updates lazy, and the
catch-up of a full rebuild overtaken by newer versions. No rospy: runs where ROS is absent."""

import threading

import numpy as np
import shapely
from polytope_checks import (
    allowed_loss,
    check_clearance,
    check_disjoint,
    check_polytopes,
    check_portals,
    check_regions,
)
from test_incremental import COVERAGE_SLACK

from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.planner import PlannerConfig, PolytopePlanner
from polytope_planner.ros.costmap import FullRebuilds, RequestActivity, updated_planner


# ------------------------------------------------------------------------- request activity
def test_updates_wait_while_a_request_plans_unless_one_waits_for_them():
    calls = []
    activity = RequestActivity(on_change=lambda: calls.append(1))
    assert not activity.defer_updates() and activity.idle()
    with activity.planning():
        assert activity.defer_updates() and not activity.idle()
        assert calls == []  # starting to plan wakes nobody
        with activity.waiting():
            assert not activity.defer_updates() and not activity.idle()
            assert calls == [1]  # the worker is woken for the waiting request
        assert activity.defer_updates()  # done waiting, still planning
    assert calls == [1, 1]  # the end of a plan wakes the worker for the deferred updates
    assert not activity.defer_updates() and activity.idle()


def test_updates_are_deferred_at_most_max_defer():
    """Overlapping requests (several clients) never leave the map behind for long."""
    now = [0.0]
    activity = RequestActivity(max_defer=0.5, clock=lambda: now[0])
    with activity.planning():
        assert activity.defer_updates()  # first deferral at t = 0
        now[0] = 0.4
        assert activity.defer_updates()
        now[0] = 0.5
        assert not activity.defer_updates()  # waited long enough: applied now
        now[0] = 0.6
        assert activity.defer_updates()  # the next pending ones may wait again
        with activity.planning():  # a second, overlapping request
            now[0] = 1.2
            assert not activity.defer_updates()


def test_request_activity_counts_concurrent_requests_and_survives_errors():
    activity = RequestActivity()
    inside, release = threading.Barrier(5), threading.Event()

    def request():
        with activity.planning():
            inside.wait(5.0)
            release.wait(5.0)

    threads = [threading.Thread(target=request) for _ in range(4)]
    for t in threads:
        t.start()
    inside.wait(5.0)
    assert activity.defer_updates() and not activity.idle()
    release.set()
    for t in threads:
        t.join(5.0)
    assert activity.idle()
    try:
        with activity.waiting():
            raise RuntimeError("a failed wait")
    except RuntimeError:
        pass
    assert activity.idle()  # the count went back down


# ------------------------------------------------------------------------- catch-up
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


def _boxed(grid, col, row, size=4):
    occ = grid.occupied.copy()
    occ[row : row + size, col : col + size] = True
    new = GridMap(occ, grid.unknown, grid.resolution, grid.origin, grid.frame_id)
    return new, (col, row, col + size, row + size)


def _free_corners(grid, n, size=4, seed=0):
    """``n`` cells (row, col) whose ``size`` x ``size`` box is free, spread over the grid."""
    rng = np.random.default_rng(seed)
    h, w = grid.shape
    out = []
    while len(out) < n:
        r, c = int(rng.integers(0, h - size)), int(rng.integers(0, w - size))
        if not (grid.occupied[r : r + size, c : c + size].any()):
            out.append((r, c))
    return out


def _union(pmap):
    return shapely.union_all([shapely.Polygon(p.vertices) for p in pmap.polytopes])


def test_an_overtaken_rebuild_is_caught_up_to_the_current_grid():
    """A full rebuild started at version 2 finishes after versions 3 and 4 came: it is updated
    through their windows to version 4's grid in the background and handed over for version
    4, with every invariant of a map of that grid and the full build's coverage."""
    config = PlannerConfig()
    grid = demo_map()
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=2, spawn=spawned)
    planner = updated_planner(None, grid, config)
    rebuilds.step(planner)
    corners = _free_corners(grid, 4)
    versions = []
    for r, c in corners:
        g, win = _boxed(planner.grid, c, r)
        planner = updated_planner(planner, g, config, win)
        assert not planner.update.full_rebuild
        assert rebuilds.step(planner, windows=(win,)) is None
        versions.append(planner)
        if len(versions) == 2:
            assert len(spawned.jobs) == 1  # the rebuild of version 2's grid
    assert rebuilds.started == 1 and rebuilds.running
    spawned.run()  # the full build of version 2, two versions behind now
    assert rebuilds.step(planner) is None
    assert rebuilds.caught_up == 1 and rebuilds.dropped == 0 and len(spawned.jobs) == 1
    spawned.run()  # the catch-up through the windows of versions 3 and 4
    caught = rebuilds.step(planner)
    assert caught is not None and caught is not planner and rebuilds.swapped == 1
    assert caught.grid is planner.grid  # version 4's grid, the current one
    np.testing.assert_array_equal(caught.grid.occupied[corners[3][0], corners[3][1]], True)
    pmap, opts = caught.pmap, config.map
    check_polytopes(pmap)
    check_disjoint(pmap)
    check_portals(pmap, edge_to_edge=True)
    check_regions(pmap)
    check_clearance(pmap, caught.grid, opts.safety_offset, allowed_loss(opts, grid.resolution))
    fresh = PolytopePlanner(planner.grid, config)
    full_union = _union(fresh.pmap)
    lost = full_union.difference(_union(pmap)).area
    assert lost <= COVERAGE_SLACK * full_union.area
    assert caught.index.pmap is caught.pmap
    # made current, it counts as a full build: the drift starts over, nothing is due
    assert rebuilds.step(caught) is None and rebuilds.versions_since_full == 0
    assert not rebuilds.due() and not rebuilds.running and not spawned.jobs


def test_a_catch_up_overtaken_again_catches_up_again():
    config = PlannerConfig()
    grid = demo_map()
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=1, spawn=spawned)
    planner = updated_planner(None, grid, config)
    rebuilds.step(planner)
    corners = iter(_free_corners(grid, 4, seed=1))

    def next_version(p):
        r, c = next(corners)
        g, win = _boxed(p.grid, c, r)
        new = updated_planner(p, g, config, win)
        assert rebuilds.step(new, windows=(win,)) is None
        return new

    planner = next_version(planner)  # rebuild of version 1 starts
    assert len(spawned.jobs) == 1
    planner = next_version(planner)
    spawned.run()
    assert rebuilds.step(planner) is None and rebuilds.caught_up == 1  # to version 2
    planner = next_version(planner)  # version 3 comes while the catch-up runs
    spawned.run()
    assert rebuilds.step(planner) is None and rebuilds.caught_up == 2  # on to version 3
    spawned.run()
    caught = rebuilds.step(planner)
    assert caught is not None and caught.grid is planner.grid and rebuilds.swapped == 1
    check_clearance(
        caught.pmap,
        caught.grid,
        config.map.safety_offset,
        allowed_loss(config.map, grid.resolution),
    )


def test_a_rebuild_is_dropped_when_a_version_changed_unknown_cells():
    config = PlannerConfig()
    grid = demo_map()
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=1, spawn=spawned)
    planner = updated_planner(None, grid, config)
    rebuilds.step(planner)
    (r0, c0), (r1, c1) = _free_corners(grid, 2, seed=2)
    g, win = _boxed(planner.grid, c0, r0)
    planner = updated_planner(planner, g, config, win)
    rebuilds.step(planner, windows=(win,))
    assert len(spawned.jobs) == 1
    g, win = _boxed(planner.grid, c1, r1)
    planner = updated_planner(planner, g, config, win)
    rebuilds.step(planner)  # no windows: the changes since the rebuild's grid are unknown
    spawned.run()
    assert rebuilds.step(planner) is None
    assert rebuilds.dropped == 1 and rebuilds.caught_up == 0 and not rebuilds.running


def test_a_due_rebuild_waits_until_it_may_start():
    config = PlannerConfig()
    grid = demo_map()
    spawned = _Spawned()
    rebuilds = FullRebuilds(every_updates=1, spawn=spawned)
    planner = updated_planner(None, grid, config)
    rebuilds.step(planner)
    ((r, c),) = _free_corners(grid, 1, seed=3)
    g, win = _boxed(planner.grid, c, r)
    planner = updated_planner(planner, g, config, win)
    assert rebuilds.step(planner, windows=(win,), may_start=False) is None
    assert rebuilds.due() and not spawned.jobs and rebuilds.started == 0
    assert rebuilds.step(planner, may_start=True) is None  # the node is idle again
    assert len(spawned.jobs) == 1 and rebuilds.started == 1
