"""PolytopePlanner.updated and the costmap seam: an updated planner plans as a fresh one."""

import numpy as np
import pytest
import shapely

from polytope_planner.errors import PolytopePlannerError
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import random_map
from polytope_planner.planner import PlannerConfig, PolytopePlanner
from polytope_planner.ros.costmap import updated_planner


def _with_box(grid, r0, c0, n):
    occ = grid.occupied.copy()
    occ[r0 : r0 + n, c0 : c0 + n] = True
    return GridMap(occ, grid.unknown.copy(), grid.resolution, grid.origin)


def _pairs(planner, rng, n):
    polys = [p for p in planner.pmap.polytopes if p.region == planner.pmap.primary_region]
    out = []
    for _ in range(n):
        a, b = rng.choice(len(polys), 2, replace=False)
        out.append((polys[a].centroid, polys[b].centroid))
    return out


def _length(planner, s, t):
    try:
        return planner.plan(s, t).sequence.length
    except PolytopePlannerError as exc:
        return type(exc).__name__


def _assert_same_lengths(a_planner, b_planner, pairs):
    """The same corridor lengths (or the same error) on both planners for every pair."""
    for s, t in pairs:
        a, b = _length(a_planner, s, t), _length(b_planner, s, t)
        if isinstance(a, str) or isinstance(b, str):
            assert a == b
        else:
            assert a == pytest.approx(b, rel=2e-3, abs=1e-6)


@pytest.mark.parametrize("seed", [3, 11])
def test_updated_planner_plans_as_a_fresh_one(seed):
    grid = random_map(seed)
    old = PolytopePlanner(grid)
    old_polys = list(old.pmap.polytopes)
    new_grid = _with_box(grid, 50, 70, 8)
    # the seam's window: (x0, y0, x1, y1), x1 / y1 exclusive
    updated = updated_planner(old, new_grid, old.config, (70, 50, 78, 58))
    fresh = PolytopePlanner(new_grid)
    assert updated.update is not None and not updated.update.full_rebuild
    assert updated.update.window == (50, 70, 8, 8)
    assert 0 < updated.update.n_rebuilt < len(updated.pmap)
    assert updated.index.pmap is updated.pmap
    # the old planner is untouched (a plan in flight keeps its map)
    assert old.pmap.polytopes == old_polys and old.index.pmap is old.pmap
    rng = np.random.default_rng(seed)
    _assert_same_lengths(updated, fresh, _pairs(fresh, rng, 12))
    # and the path clears the box by the offset
    box = np.zeros_like(new_grid.occupied)
    box[50:58, 70:78] = True
    only_box = GridMap(box, np.zeros_like(box), grid.resolution, grid.origin)
    for s, t in _pairs(fresh, rng, 6):
        try:
            pts = updated.plan(s, t).path.points
        except PolytopePlannerError:
            continue
        assert only_box.clearance(pts).min() >= updated.config.map.safety_offset - 1e-6


def test_seam_builds_afresh_without_a_window_or_with_other_options():
    grid = random_map(5)
    old = PolytopePlanner(grid)
    new_grid = _with_box(grid, 40, 40, 6)
    assert updated_planner(old, new_grid, old.config, None).update is None
    other = PlannerConfig.from_dict({"safety_offset": 0.25})
    rebuilt = updated_planner(old, new_grid, other, (40, 40, 46, 46))
    assert rebuilt.update is None and rebuilt.config.map.safety_offset == 0.25
    assert updated_planner(None, new_grid, old.config, (40, 40, 46, 46)).update is None


def test_far_apart_changes_are_updated_one_window_at_a_time():
    grid = random_map(7)
    old = PolytopePlanner(grid)
    new_grid = _with_box(_with_box(grid, 10, 10, 6), 100, 140, 6)
    windows = ((10, 10, 16, 16), (140, 100, 146, 106))
    bounding = (10, 10, 146, 106)
    updated = updated_planner(old, new_grid, old.config, bounding, windows)
    assert updated.update is not None and not updated.update.full_rebuild
    assert updated.update.window == (100, 140, 6, 6)  # the last step: the second window
    assert updated.grid is new_grid
    fresh = PolytopePlanner(new_grid)
    _assert_same_lengths(updated, fresh, _pairs(fresh, np.random.default_rng(7), 10))


def test_add_window_merges_near_windows_only():
    from polytope_planner.ros.costmap import add_window

    w = add_window((), (0, 0, 2, 2))
    w = add_window(w, (100, 100, 102, 102))
    assert w == ((0, 0, 2, 2), (100, 100, 102, 102))
    w = add_window(w, (5, 5, 7, 7), gap=8)  # near the first: merged with it
    assert w == ((100, 100, 102, 102), (0, 0, 7, 7))
    w = add_window(w, (50, 50, 51, 51), gap=8, limit=2)  # a third: all merged
    assert w == ((0, 0, 102, 102),)


@pytest.mark.parametrize("name", ["tb3_world", "aws_bookstore"])
def test_chained_updates_plan_as_a_fresh_planner(name):
    # 30 random boxes added or removed one after the other, each update on the previous
    # one's planner: the index made by 30 chained MapIndex.updated calls answers as a fresh
    # index of the final map (locate, components, mesh, corridors), and its corridors are
    # as long as those of a planner built from scratch on the final grid
    from sequence_checks import shared
    from test_index_update import check_equivalent

    grid0, pmap0, _ = shared(name)
    planner = PolytopePlanner(grid0, pmap=pmap0)
    rng = np.random.default_rng(29)
    grid, added, n_local = grid0, [], 0
    for _ in range(30):
        if added and rng.random() < 0.4:  # remove a box added before: its cells as they were
            r0, c0, n = added.pop(int(rng.integers(len(added))))
            occ = grid.occupied.copy()
            occ[r0 : r0 + n, c0 : c0 + n] = grid0.occupied[r0 : r0 + n, c0 : c0 + n]
            grid = GridMap(occ, grid.unknown.copy(), grid.resolution, grid.origin)
        else:
            free = np.argwhere(~(grid.occupied | grid.unknown))
            r0, c0 = (int(v) for v in free[rng.integers(len(free))])
            n = int(rng.integers(4, 1 + int(round(1.0 / grid.resolution))))
            grid = _with_box(grid, r0, c0, n)
            added.append((r0, c0, n))
        before = planner
        planner = planner.updated(grid, (r0, c0, n, n))
        assert planner.index.pmap is planner.pmap and before.index.pmap is before.pmap
        n_local += not planner.update.full_rebuild
    assert n_local >= 25
    check_equivalent(planner.index, planner.pmap, seed=3, n_points=200, n_pairs=20)
    # the same map indexed afresh: the same point location and corridor lengths exactly
    same_map = PolytopePlanner(grid, pmap=planner.pmap)
    fresh = PolytopePlanner(grid)  # a full build of the final grid
    pts = [p.centroid for p in fresh.pmap.polytopes if p.region == fresh.pmap.primary_region]
    for k in rng.choice(len(pts), 20, replace=False).tolist():
        found = planner.index.sequence.locator.locate(pts[k], 1e-6)
        assert found == same_map.index.sequence.locator.locate(pts[k], 1e-6)
    # the full build's free space is covered, but for the incremental map's documented slack
    # (test_incremental.COVERAGE_SLACK: its budgets are its sub-grids'); small full-build
    # pieces at the boundary may lie in that part, so their centroids are not all located
    from test_incremental import COVERAGE_SLACK

    def union(pm):
        return shapely.union_all([shapely.Polygon(p.vertices) for p in pm.polytopes])

    full_union = union(fresh.pmap)
    lost = full_union.difference(union(planner.pmap)).area
    assert lost <= COVERAGE_SLACK * full_union.area, (lost, full_union.area)
    for s, t in _pairs(fresh, rng, 12):
        a, b, c = _length(planner, s, t), _length(same_map, s, t), _length(fresh, s, t)
        assert a == b
        if isinstance(a, str) or isinstance(c, str):
            assert a == c
        else:  # the chained map's polytopes differ from a full build's by a few mm^2
            assert a == pytest.approx(c, rel=0.03, abs=0.01)
