"""The incremental polytope map against full builds (maps/incremental.py).

Random edit sequences (boxes added and removed, single cells, unknown patches, edits at the
map border) on generated maps; after every edit the updated map (chained: each update
starts from the previous update's map) is checked on every invariant of a full build,
independently of the code under test: convexity and disjointness, clearance against the
grid's obstacle squares by brute force (testing/clearance.py), portals against the edges
that the polytopes share (recomputed with shapely), regions against the components of
those shared edges, coverage of the exact eroded free space (testing/exact_free_space.py,
shapely only) against the full build's, and corridor lengths of the same queries.
"""

import math

import cv2
import numpy as np
import pytest
import shapely
from conftest import shared_map_path
from hypothesis import given
from hypothesis import strategies as st
from polytope_checks import (
    check_clearance,
    check_disjoint,
    check_polytopes,
    check_portals,
    polytope_geoms,
    shared_segments,
    union_find_labels,
)

from polytope_planner.errors import InvalidParameterError, NoFreeSpaceError, OffsetTooLargeError
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
from polytope_planner.maps.exact_space import FAN_CELLS
from polytope_planner.maps.gridmap import GridMap, load_map_yaml
from polytope_planner.maps.incremental import (
    MapArrays,
    changed_window,
    margin_cells,
    update_polytope_map,
)
from polytope_planner.maps.mapgen import random_map
from polytope_planner.maps.slamgen import slam_like_map
from polytope_planner.sequence import find_sequence
from polytope_planner.testing.exact_free_space import coverage, exact_free_space, polytope_union

#: the incremental map may cover this much less of the exact eroded free space than a full
#: build of the same grid (both are conservative; the rebuilt area's simplification and arc
#: budgets are those of its sub-grid)
COVERAGE_SLACK = 2e-3
#: corridor lengths of the same query on the two maps agree within this share + 2 cells
LENGTH_REL = 0.02
#: regions (components) smaller than this (cells^2) are not compared between the maps
REGION_MIN_CELLS = 8.0


# ---------------------------------------------------------------------- edits
def apply_edit(grid: GridMap, edit):
    """The grid after ``edit`` = (kind, row, col, rows, cols), and the edited window."""
    kind, r, c, nr, nc = edit
    h, w = grid.shape
    if kind == "border":  # a box against one of the four sides
        side = r % 4
        r = 0 if side == 0 else (h - nr if side == 1 else r % max(h - nr, 1))
        c = 0 if side == 2 else (w - nc if side == 3 else c % max(w - nc, 1))
    if kind == "cell":
        nr = nc = 1
    r, c = min(max(r, 0), h - 1), min(max(c, 0), w - 1)
    nr, nc = max(1, min(nr, h - r)), max(1, min(nc, w - c))
    occ, unk = grid.occupied.copy(), grid.unknown.copy()
    sl = (slice(r, r + nr), slice(c, c + nc))
    if kind in ("add", "border"):
        occ[sl], unk[sl] = True, False
    elif kind == "remove":
        occ[sl], unk[sl] = False, False
    elif kind == "cell":
        occ[sl] = ~occ[sl]
        unk[sl] = False
    elif kind == "unknown":  # an unknown patch (an obstacle unless unknown counts as free)
        unk[sl] = True
        occ[sl] = True
    else:
        raise AssertionError(kind)
    return GridMap(occ, unk, grid.resolution, grid.origin, grid.frame_id), (r, c, nr, nc)


def obstacles(grid, opts):
    return (
        grid.occupied | grid.unknown if opts.unknown_as_obstacle else grid.occupied & ~grid.unknown
    )


# ---------------------------------------------------------------------- independent checks
def components_by_shared_edges(pmap):
    """Per polytope, a component label from union-find over the edges the polytopes share
    (shapely, brute force): independent of the map's portals and regions."""
    pairs = shared_segments(pmap, min_len=1e-6)
    return np.array(union_find_labels(len(pmap.polytopes), pairs))


def region_areas(pmap, labels):
    """Areas (m^2) of the components ``labels``, largest first."""
    area = np.array([p.area for p in pmap.polytopes])
    _, inv = np.unique(labels, return_inverse=True)
    return np.sort(np.bincount(inv, weights=area))[::-1]


def check_regions_exact(pmap, grid, opts):
    """Region labels are exactly the components of shared edges, numbered 0.. by decreasing
    area, the primary region one of them; each component at least min_region_area."""
    comp = components_by_shared_edges(pmap)
    reg = pmap.regions
    n = len(pmap.polytopes)
    # same partition of the polytopes
    pairs = set(zip(comp.tolist(), reg.tolist()))
    assert len(pairs) == len(set(comp.tolist())) == len(set(reg.tolist()))
    assert sorted(set(reg.tolist())) == list(range(len(set(reg.tolist()))))
    area = np.array([p.area for p in pmap.polytopes])
    per = np.bincount(reg, weights=area) if n else np.zeros(0)
    assert np.all(np.diff(per) <= 1e-9 * max(1.0, per.max() if len(per) else 1.0))
    assert pmap.stats["n_regions"] == len(per)
    # an update sums the polytopes' areas; a full build (also what an update that changed no
    # cell returns) gives the eroded free space's areas, which the polytopes tile but for the
    # dropped slivers
    assert np.allclose(pmap.stats["region_areas"], per, rtol=1e-6, atol=1e-12)
    min_region = opts.resolved(grid.resolution)["min_region_area"]
    assert np.all(per >= min_region * (1 - 1e-9))
    assert 0 <= pmap.primary_region < max(len(per), 1)


def check_same_regions(inc, full, res):
    """The components of the two maps that are larger than REGION_MIN_CELLS match in
    number, and the largest is no more than 1 % smaller than the full build's (the maps
    differ only by the conservative approximation; larger is fine: the clearance check
    bounds it by the exact free space, and a full build's budgets, shared over the map,
    may coarsen it anywhere after a small change)."""
    big = REGION_MIN_CELLS * res * res
    a = region_areas(inc, components_by_shared_edges(inc))
    b = region_areas(full, components_by_shared_edges(full))
    a_big, b_big = a[a > big], b[b > big]
    # a component near the threshold may fall on either side
    near = np.sum(np.abs(b - big) < 0.05 * big + 2 * big)
    assert abs(len(a_big) - len(b_big)) <= near, (a_big, b_big)
    if len(a_big) and len(b_big):
        assert a_big[0] >= 0.99 * b_big[0] - 2 * res * res, (a_big[0], b_big[0])


def query_points(grid, opts, rng, k=6):
    """Up to ``k`` cell centres with clearance >= o_p + 2 cells (world coordinates)."""
    free = np.pad(~obstacles(grid, opts), 1, constant_values=False).astype(np.uint8)
    edt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    rows, cols = np.nonzero(edt - math.sqrt(0.5) >= opts.safety_offset / grid.resolution + 2.0)
    if len(rows) == 0:
        return np.zeros((0, 2))
    pick = rng.choice(len(rows), size=min(k, len(rows)), replace=False)
    return grid.cells_to_world(np.column_stack([cols[pick] + 0.5, rows[pick] + 0.5]))


def locate(pmap, pts):
    """Per point, the region of a polytope that contains it, or -1."""
    geoms = polytope_geoms(pmap)
    out = np.full(len(pts), -1)
    if len(geoms) == 0:
        return out
    tree = shapely.STRtree(geoms)
    pi, gi = tree.query(shapely.points(pts), predicate="intersects")
    reg = pmap.regions
    out[pi] = reg[gi]
    return out


def check_queries(inc, full, grid, opts, rng):
    """The same queries (pairs of points well inside the free space, in one region of both
    maps) have corridors of the same length, within LENGTH_REL + 2 cells."""
    pts = query_points(grid, opts, rng)
    ri, rf = locate(inc, pts), locate(full, pts)
    for a in range(len(pts)):
        for b in range(a + 1, len(pts)):
            if ri[a] < 0 or rf[a] < 0 or ri[a] != ri[b] or rf[a] != rf[b]:
                continue
            la = find_sequence(inc, pts[a], pts[b]).length
            lb = find_sequence(full, pts[a], pts[b]).length
            assert la == pytest.approx(lb, rel=LENGTH_REL, abs=2 * grid.resolution), (a, b)


def coverage_low(pmap, grid, opts):
    """Lower bound of the covered share of the exact eroded free space (None: empty)."""
    efs = exact_free_space(grid, opts.safety_offset, opts.unknown_as_obstacle)
    if efs.inner.area <= 0:
        return None
    return coverage(polytope_union(pmap, grid), efs)[0]


def check_coverage(inc, full, grid, opts, before):
    """The incremental map covers the exact eroded free space about as well as the full
    build of the grid, or as the map it was made from (``before``, on its grid: outside the
    rebuilt area the map is that one, and a full build's budgets, shared over the whole map,
    may move a little with any change), within COVERAGE_SLACK."""
    lo_inc = coverage_low(inc, grid, opts)
    if lo_inc is None:
        return None
    lo_full = coverage_low(full, grid, opts)
    ref = lo_full if before is None else min(lo_full, before)
    assert lo_inc >= ref - COVERAGE_SLACK, (lo_inc, lo_full, before)
    return lo_inc


def snapshot(pmap):
    return (
        [p.vertices.copy() for p in pmap.polytopes],
        [p.region for p in pmap.polytopes],
        [(q.i, q.j, q.a.copy(), q.b.copy(), q.edge_i, q.edge_j) for q in pmap.portals],
    )


def same_snapshot(a, b):
    assert len(a[0]) == len(b[0]) and all(np.array_equal(x, y) for x, y in zip(a[0], b[0]))
    assert a[1] == b[1]
    assert len(a[2]) == len(b[2])
    for x, y in zip(a[2], b[2]):
        assert x[:2] == y[:2] and x[4:] == y[4:]
        assert np.array_equal(x[2], y[2]) and np.array_equal(x[3], y[3])


def check_stable_slots(kept, changed, n_new):
    """The stable-index rule, checked from ``kept`` (old -> new, -1: removed) and the new
    items ``changed``: every new index is named once; a kept item keeps its index unless it
    is one of the last ones moved down into a freed slot (only when fewer items are made
    than removed); the new items take the lowest freed slots."""
    kept = np.asarray(kept)
    n_old = len(kept)
    live = np.flatnonzero(kept >= 0)
    assert sorted(kept[live].tolist() + list(changed)) == list(range(n_new))
    moved = live[kept[live] != live]
    freed = np.flatnonzero(kept < 0)
    if len(changed) >= len(freed):
        assert len(moved) == 0
        assert sorted(changed) == freed.tolist() + list(range(n_old, n_new))
    else:
        assert sorted(changed) == freed[: len(changed)].tolist()
        # the moved ones are the last kept ones, into the other freed slots below n_new
        assert moved.tolist() == live[live >= n_new].tolist()
        assert sorted(kept[moved].tolist()) == [f for f in freed[len(changed) :] if f < n_new]
        assert kept[moved].tolist() == sorted(kept[moved].tolist())


def check_contract(old, up, grid):
    """kept / changed / kept_portals as documented: stable indices. A kept polytope keeps
    its index and its old geometry (the same object where its region held), except the last
    ones, which move down into the slots left free when fewer polytopes are made than
    removed; the rebuilt ones fill the removed ones' slots, then are appended. The kept
    portals likewise (with the indices of their polytopes in the new map)."""
    new = up.polytope_map
    assert new is not old
    n_old, n_new = len(old.polytopes), len(new.polytopes)
    assert up.kept.shape == (n_old,)
    if up.full_rebuild:
        assert np.all(up.kept < 0)
        assert np.array_equal(up.changed, np.arange(n_new))
    else:
        check_stable_slots(up.kept, up.changed, n_new)
    for o, k in enumerate(up.kept.tolist()):
        if k < 0:
            continue
        p, q = old.polytopes[o], new.polytopes[k]
        assert np.array_equal(p.vertices, q.vertices)
        assert np.array_equal(p.A, q.A) and np.array_equal(p.b, q.b)
        if p.region == q.region:
            assert p is q
    assert up.kept_portals.shape == (len(old.portals),)
    if not up.full_rebuild:
        added = np.setdiff1d(np.arange(len(new.portals)), up.kept_portals[up.kept_portals >= 0])
        check_stable_slots(up.kept_portals, added, len(new.portals))
    for o, k in enumerate(up.kept_portals.tolist()):
        if k < 0:
            continue
        p, q = old.portals[o], new.portals[k]
        a, b = up.kept[p.i], up.kept[p.j]
        assert (q.i, q.j) == (min(a, b), max(a, b))
        assert np.array_equal(p.a, q.a) and np.array_equal(p.b, q.b)
        edges = (p.edge_i, p.edge_j) if a < b else (p.edge_j, p.edge_i)
        assert (q.edge_i, q.edge_j) == edges
    if up.arrays is not None:
        assert up.arrays.is_for(new, grid)
    # the fresh entries: every other entry of the new lists is the old list's object there
    for fresh, olds, news in (
        (up.fresh_polytopes, old.polytopes, new.polytopes),
        (up.fresh_portals, old.portals, new.portals),
    ):
        if fresh is None:
            assert up.full_rebuild
            continue
        fresh = set(np.asarray(fresh).tolist())
        assert fresh <= set(range(len(news)))
        for k, item in enumerate(news):
            if k not in fresh:
                assert k < len(olds) and item is olds[k]
    assert new.stats["n_polytopes"] == n_new and new.stats["n_portals"] == len(new.portals)
    covered = sum(p.area for p in new.polytopes)
    assert new.stats["covered_area"] == pytest.approx(covered, rel=1e-9, abs=1e-12)


def check_map(inc, full, grid, opts, rng, before=None):
    """Every invariant of a full build, checked independently (see the module docstring);
    returns the coverage (``before``: that of the map the update started from)."""
    check_polytopes(inc)
    check_disjoint(inc)
    check_portals(inc, edge_to_edge=True)
    check_regions_exact(inc, grid, opts)
    # the full build itself comes up to 6e-5 cells (3 um at 5 cm cells) short of o_p on some
    # generated maps (test_random_edit_sequences found one): allowed up to the fans' radius
    check_clearance(inc, grid, opts.safety_offset, FAN_CELLS, opts.unknown_as_obstacle)
    cov = check_coverage(inc, full, grid, opts, before)
    check_same_regions(inc, full, grid.resolution)
    check_queries(inc, full, grid, opts, rng)
    return cov


def run_edits(grid, opts, edits, give_window, seed=0):
    """Apply ``edits`` one after the other, each update starting from the previous one's
    map; check each against a full build. Returns the updates."""
    rng = np.random.default_rng(seed)
    pm = build_polytope_map(grid, opts)
    cov = coverage_low(pm, grid, opts)
    arrays = None
    out = []
    for k, edit in enumerate(edits):
        new, win = apply_edit(grid, edit)
        window = win if give_window[k % len(give_window)] else None
        try:
            full = build_polytope_map(new, opts)
        except (NoFreeSpaceError, OffsetTooLargeError) as exc:
            with pytest.raises(type(exc)):
                update_polytope_map(pm, grid, new, opts, window, arrays)
            return out
        before = snapshot(pm)
        up = update_polytope_map(pm, grid, new, opts, window, arrays)
        same_snapshot(before, snapshot(pm))  # the old map is never modified
        check_contract(pm, up, new)
        cov = check_map(up.polytope_map, full, new, opts, rng, cov)
        out.append(up)
        pm, grid, arrays = up.polytope_map, new, up.arrays
    return out


# ---------------------------------------------------------------------- property tests
@st.composite
def edits(draw, h, w, max_box):
    kind = draw(st.sampled_from(["add", "add", "remove", "remove", "cell", "unknown", "border"]))
    return (
        kind,
        draw(st.integers(0, h - 1)),
        draw(st.integers(0, w - 1)),
        draw(st.integers(1, max_box)),
        draw(st.integers(1, max_box)),
    )


def make_grid(recipe):
    """The generated map of a recipe drawn by :func:`cases` (reproducible from its repr)."""
    kind, kw = recipe
    if kind == "slam":
        return slam_like_map(**kw)
    return random_map(**kw)


@st.composite
def cases(draw):
    if draw(st.integers(0, 3)) == 0:
        recipe = (
            "slam",
            dict(
                kind=draw(st.sampled_from(["house", "office"])),
                seed=draw(st.integers(0, 2**16)),
                resolution=0.1,
                size_m=(8.0 + draw(st.integers(0, 4)), 8.0),
            ),
        )
    else:
        recipe = (
            "random",
            dict(
                seed=draw(st.integers(0, 2**31 - 1)),
                height=draw(st.integers(50, 100)),
                width=draw(st.integers(50, 100)),
                n_rects=draw(st.integers(0, 10)),
                n_discs=draw(st.integers(0, 8)),
                resolution=draw(st.sampled_from([0.05, 0.1])),
                origin=(
                    draw(st.floats(-5, 5)),
                    draw(st.floats(-5, 5)),
                    draw(st.floats(-3.2, 3.2)),
                ),
                border=draw(st.booleans()),
                unknown_fraction=draw(st.sampled_from([0.0, 0.3])),
            ),
        )
    res = recipe[1]["resolution"]
    opts = MapBuildOptions(
        safety_offset=draw(st.floats(0.5, 3.5)) * res,
        decomposition=draw(st.sampled_from(["hm", "hm", "triangles"])),
        unknown_as_obstacle=draw(st.booleans()),
    )
    # slam maps: the margin makes them larger than their size_m
    h = w = 80
    seq = draw(st.lists(edits(h, w, 12), min_size=1, max_size=3))
    give = draw(st.lists(st.booleans(), min_size=1, max_size=3))
    return recipe, opts, seq, give


@given(cases(), st.integers(0, 1000))
def test_random_edit_sequences(case, seed):
    recipe, opts, seq, give = case
    grid = make_grid(recipe)
    try:
        build_polytope_map(grid, opts)
    except (NoFreeSpaceError, OffsetTooLargeError):
        return
    run_edits(grid, opts, seq, give, seed)


# ---------------------------------------------------------------------- fixed cases
def test_add_then_remove_restores_coverage_and_stays_local():
    grid = slam_like_map("office", seed=3, resolution=0.1, size_m=(16.0, 12.0))
    opts = MapBuildOptions()
    h, w = grid.shape
    seq = []
    for r, c in ((40, 60), (70, 100), (5, 5), (h - 3, w // 2)):
        seq += [("add", r, c, 10, 10), ("remove", r, c, 10, 10)]
    ups = run_edits(grid, opts, seq, [True, False])
    assert len(ups) == len(seq)
    assert sum(not u.full_rebuild for u in ups) == len(seq), [u.reason for u in ups]
    # each update rebuilt only a few of the polytopes
    assert all(u.n_rebuilt < 0.2 * len(u.polytope_map.polytopes) for u in ups)


def test_split_and_join_regions():
    """A wall across a corridor splits its region in two; removing it joins them again."""
    occ = np.zeros((60, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:25, 60:62] = occ[35:, 60:62] = True  # a door 10 cells wide at column 60
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    assert pm.stats["n_regions"] == 1
    closed, _ = apply_edit(grid, ("add", 25, 60, 10, 2))
    up = update_polytope_map(pm, grid, closed, opts)
    assert not up.full_rebuild, up.reason
    assert up.polytope_map.stats["n_regions"] == 2
    check_regions_exact(up.polytope_map, closed, opts)
    full = build_polytope_map(closed, opts)
    assert full.stats["n_regions"] == 2
    up2 = update_polytope_map(up.polytope_map, closed, grid, opts, arrays=up.arrays)
    assert not up2.full_rebuild and up2.polytope_map.stats["n_regions"] == 1
    check_regions_exact(up2.polytope_map, grid, opts)
    check_portals(up2.polytope_map, edge_to_edge=True)


def test_freed_space_where_no_polytope_was():
    """Removing a block creates free space that no old polytope touched."""
    occ = np.zeros((120, 120), dtype=bool)
    occ[40:80, 40:80] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    new, win = apply_edit(grid, ("remove", 50, 50, 20, 20))
    up = update_polytope_map(pm, grid, new, opts, window=win)
    assert not up.full_rebuild, up.reason
    inc = up.polytope_map
    # the middle of the freed hole is covered, by a region of its own
    centre = grid.cells_to_world(np.array([[60.0, 60.0]]))[0]
    assert any(p.contains(centre) for p in inc.polytopes)
    assert inc.stats["n_regions"] == 2
    check_map(inc, build_polytope_map(new, opts), new, opts, np.random.default_rng(0))


def test_unknown_cells_follow_unknown_as_obstacle():
    grid = random_map(5, height=80, width=80, n_rects=3, n_discs=2)
    for uao in (True, False):
        opts = MapBuildOptions(unknown_as_obstacle=uao, safety_offset=0.1)
        ups = run_edits(grid, opts, [("unknown", 30, 30, 8, 8)], [False])
        if not uao:  # unknown counts as free: nothing changed for the builder
            assert ups[0].reason == "no cell changed"
            assert np.array_equal(ups[0].kept, np.arange(len(ups[0].kept)))
        else:
            assert ups[0].window == (30, 30, 8, 8)


def test_no_change_is_a_new_map_of_the_same_objects():
    grid = random_map(1, height=60, width=60)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    up = update_polytope_map(pm, grid, grid, opts)
    assert up.reason == "no cell changed" and not up.full_rebuild and up.window is None
    assert up.polytope_map is not pm and up.polytope_map.polytopes is not pm.polytopes
    assert all(a is b for a, b in zip(pm.polytopes, up.polytope_map.polytopes))
    assert len(up.changed) == 0


@pytest.mark.parametrize(
    "change, why",
    [
        ("shape", "size"),
        ("resolution", "resolution"),
        ("origin", "origin"),
        ("options", "options differ"),
        ("contours", "free_space"),
        ("large", "covers"),
    ],
)
def test_falls_back_to_a_full_build(change, why):
    grid = random_map(2, height=60, width=70)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    new, use = grid, opts
    if change == "shape":
        new = GridMap(grid.occupied[:50], grid.unknown[:50], grid.resolution, grid.origin)
    elif change == "resolution":
        new = GridMap(grid.occupied, grid.unknown, 0.1, grid.origin)
    elif change == "origin":
        new = GridMap(grid.occupied, grid.unknown, grid.resolution, (1.0, 0.0, 0.0))
    elif change == "options":
        use = MapBuildOptions(safety_offset=0.15)
        new, _ = apply_edit(grid, ("add", 10, 10, 3, 3))
    elif change == "contours":
        use = MapBuildOptions(safety_offset=0.1, free_space="contours")
        pm = build_polytope_map(grid, use)
        new, _ = apply_edit(grid, ("add", 10, 10, 3, 3))
    elif change == "large":
        new, _ = apply_edit(grid, ("remove", 5, 5, 50, 50))
    up = update_polytope_map(pm, grid, new, use)
    assert up.full_rebuild and why in up.reason, up.reason
    assert np.all(up.kept == -1)
    assert np.array_equal(up.changed, np.arange(len(up.polytope_map.polytopes)))
    full = build_polytope_map(new, use)
    assert len(full.polytopes) == len(up.polytope_map.polytopes)


def test_errors_as_a_full_build():
    grid = random_map(3, height=40, width=40)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    solid = GridMap(np.ones_like(grid.occupied), grid.unknown, grid.resolution, grid.origin)
    with pytest.raises(NoFreeSpaceError):
        update_polytope_map(pm, grid, solid, opts)
    with pytest.raises(InvalidParameterError):
        update_polytope_map(pm, grid, "grid", opts)
    with pytest.raises(InvalidParameterError):
        update_polytope_map(pm, grid, grid, opts, window=(0, 0, -1, 2))
    with pytest.raises(InvalidParameterError):
        update_polytope_map(pm, grid, grid, opts, window="everywhere")
    with pytest.raises(InvalidParameterError):
        update_polytope_map(pm, grid, grid, {"safety_offset": 0.1})
    with pytest.raises(InvalidParameterError):
        update_polytope_map(pm.polytopes, grid, grid, opts)


def test_changed_window_and_margin():
    grid = random_map(4, height=30, width=40)
    assert changed_window(grid, grid) is None
    new, win = apply_edit(grid, ("add", 3, 5, 4, 6))
    got = changed_window(grid, new)
    r0, c0, nr, nc = got
    assert r0 >= 3 and c0 >= 5 and r0 + nr <= 7 and c0 + nc <= 11
    # margin: more than the offset plus the simplification's reach, in whole cells
    opts = MapBuildOptions(safety_offset=0.2)
    assert margin_cells(opts, 0.1) > 0.2 / 0.1 + 2.0


def test_robot_region_is_the_primary_one():
    occ = np.zeros((60, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 80:82] = True  # two rooms, the robot in the smaller one
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.1, robot=(5.0, 1.5))
    pm = build_polytope_map(grid, opts)
    new, win = apply_edit(grid, ("add", 20, 20, 5, 5))
    up = update_polytope_map(pm, grid, new, opts, window=win)
    full = build_polytope_map(new, opts)
    inc = up.polytope_map
    assert not up.full_rebuild
    assert inc.stats["robot_region"] == inc.primary_region
    robot_poly = [k for k, p in enumerate(inc.polytopes) if p.contains(opts.robot, 1e-6)]
    assert robot_poly and inc.polytopes[robot_poly[0]].region == inc.primary_region
    assert inc.primary_region != 0  # the robot's room is the smaller region
    assert full.primary_region == inc.primary_region


def test_arrays_are_those_of_the_map():
    grid = random_map(6, height=70, width=70)
    opts = MapBuildOptions(safety_offset=0.1)
    pm = build_polytope_map(grid, opts)
    new, win = apply_edit(grid, ("add", 30, 30, 6, 6))
    up = update_polytope_map(pm, grid, new, opts, window=win)
    fresh = MapArrays(up.polytope_map, new)
    for name in ("counts", "starts", "world", "cells", "lo", "hi", "region", "pi", "pj"):
        assert np.array_equal(getattr(up.arrays, name), getattr(fresh, name)), name
    assert np.allclose(up.arrays.area, fresh.area, rtol=1e-12, atol=1e-15)
    assert up.arrays.is_for(up.polytope_map, new) and not up.arrays.is_for(pm, grid)


def test_shared_map_edits_keep_coverage():
    """Box edits (add, then remove) on a shared map: coverage of the exact eroded free space
    stays >= 99.5 %, as a full build's."""
    grid = load_map_yaml(shared_map_path("tb3_world"))
    opts = MapBuildOptions()
    rng = np.random.default_rng(7)
    free = np.argwhere(~grid.occupied)
    k = int(round(1.0 / grid.resolution))
    pm = build_polytope_map(grid, opts)
    efs = exact_free_space(grid, opts.safety_offset)
    g = grid
    for _ in range(2):
        r, c = free[rng.integers(len(free))]
        edit = ("add", int(r) - k // 2, int(c) - k // 2, k, k)
        new, win = apply_edit(g, edit)
        up = update_polytope_map(pm, g, new, opts, window=win)
        assert not up.full_rebuild, up.reason
        back = update_polytope_map(up.polytope_map, new, g, opts, window=win, arrays=up.arrays)
        assert not back.full_rebuild, back.reason
        inc = back.polytope_map
        check_portals(inc, edge_to_edge=True)
        check_clearance(inc, g, opts.safety_offset, FAN_CELLS)
        assert coverage(polytope_union(inc, g), efs)[0] >= 0.995
        pm = inc


def test_added_boxes_cut_in_the_open_and_rebuilt_at_a_neck():
    """A box in the open is cut out of the polytopes it touches; a second box that leaves a
    narrow passage to the first is rebuilt from the sub-grid, and the passage stays open
    as in a full build."""
    occ = np.zeros((140, 140), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    grid = GridMap(occ, np.zeros_like(occ), 0.05)
    opts = MapBuildOptions(safety_offset=0.1)  # r = 2 cells
    pm = build_polytope_map(grid, opts)
    one, win = apply_edit(grid, ("add", 60, 50, 20, 20))
    up = update_polytope_map(pm, grid, one, opts, window=win)
    assert "cut out" in up.reason, up.reason
    check_map(up.polytope_map, build_polytope_map(one, opts), one, opts, np.random.default_rng(1))
    # a gap of 6 cells between the boxes: 2 cells of eroded free space (a neck)
    two, win = apply_edit(one, ("add", 60, 76, 20, 20))
    up2 = update_polytope_map(up.polytope_map, one, two, opts, window=win, arrays=up.arrays)
    assert "near obstacles" in up2.reason, up2.reason
    inc, full = up2.polytope_map, build_polytope_map(two, opts)
    check_map(inc, full, two, opts, np.random.default_rng(2))
    mid = two.cells_to_world(np.array([[73.0, 70.0]]))[0]  # the middle of the passage
    assert any(p.contains(mid) for p in full.polytopes)
    assert any(p.contains(mid) for p in inc.polytopes)
    a, b = two.cells_to_world(np.array([[73.0, 40.0], [73.0, 100.0]]))
    la, lb = find_sequence(inc, a, b).length, find_sequence(full, a, b).length
    assert la == pytest.approx(lb, rel=1e-3) and la < 3.2  # straight through the passage
