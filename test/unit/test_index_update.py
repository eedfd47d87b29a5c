"""Tests of the index updates (MapIndex.updated and its parts): after a map update, the
updated index answers like an index built from scratch on the new map, and the old index is
untouched and still serves the old map.

Updates are made up by polytope_planner.testing.map_updates (a window re-partitioned, polytopes
removed, or two full builds of grids that differ in a box); the checks compare with a fresh
MapIndex of the new map and with brute force on the map itself (containment by each polytope's
half-spaces, components by a breadth-first search over the portals).
"""

import threading
from collections import deque

import numpy as np
import pytest
from sequence_checks import shared

from polytope_planner.errors import InvalidParameterError
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.polytope_map import Polytope
from polytope_planner.maps.reuse import reuse_of
from polytope_planner.options import MapBuildOptions
from polytope_planner.path.corridor import build_corridor
from polytope_planner.planner import MapIndex
from polytope_planner.sequence import SequenceOptions, find_sequence
from polytope_planner.testing.map_updates import MadeUpdate, in_box, matched_update, split_update
from polytope_planner.testing.oracle import grid_map, sample_points

TOL = 1e-9
#: no point moves: both indexes must locate every sampled point
EXACT = SequenceOptions(max_move=0.0)


# ----------------------------------------------------------------------------- independent checks
def _brute_containing(pmap, p, tol=TOL):
    return {k for k, poly in enumerate(pmap.polytopes) if poly.contains(p, tol)}


def _bfs_components(pmap):
    """Sets of polytopes joined through portals, by a breadth-first search (frozensets)."""
    adj = [[] for _ in pmap.polytopes]
    for q in pmap.portals:
        adj[q.i].append(q.j)
        adj[q.j].append(q.i)
    seen, out = set(), set()
    for s in range(len(adj)):
        if s in seen:
            continue
        comp, todo = {s}, deque([s])
        seen.add(s)
        while todo:
            for nb in adj[todo.popleft()]:
                if nb not in seen:
                    seen.add(nb)
                    comp.add(nb)
                    todo.append(nb)
        out.add(frozenset(comp))
    return out


def _labels_to_sets(labels):
    groups = {}
    for k, c in enumerate(np.asarray(labels).tolist()):
        groups.setdefault(c, set()).add(k)
    return {frozenset(g) for g in groups.values()}


def _same_partition(a, b):
    """Two labellings of the same items name the same sets (up to relabelling)."""
    pairs = set(zip(np.asarray(a).tolist(), np.asarray(b).tolist()))
    return len(pairs) == len(set(np.asarray(a).tolist())) == len(set(np.asarray(b).tolist()))


def _points(pmap, k, seed):
    """``k`` points in the polytopes, ``k`` uniform in their bounding box (many outside)."""
    rng = np.random.default_rng(seed)
    inside = sample_points(pmap, k, rng)
    allv = np.concatenate([p.vertices for p in pmap.polytopes])
    lo, hi = allv.min(axis=0) - 0.5, allv.max(axis=0) + 0.5
    return np.concatenate([inside, lo + rng.random((k, 2)) * (hi - lo)])


def check_equivalent(updated, new_map, seed=0, n_points=150, n_pairs=25):
    """``updated`` (a MapIndex) serves ``new_map`` exactly as a fresh index does."""
    fresh = MapIndex(new_map)
    assert updated.pmap is new_map and updated.sequence.is_for(new_map)
    assert updated.convex_sets.pmap is new_map
    u, f = updated.sequence, fresh.sequence
    # point location: the same polytopes as brute force, deepest first as the fresh index
    for p in _points(new_map, n_points, seed):
        got = u.locator.containing(p, TOL)
        assert got == f.locator.containing(p, TOL)
        assert set(got) == _brute_containing(new_map, p)
    # components, against a breadth-first search over the new map's portals
    assert _labels_to_sets(u.components) == _bfs_components(new_map)
    assert _same_partition(u.components, f.components)
    np.testing.assert_array_equal(u.locator.region, [p.region for p in new_map.polytopes])
    # the mesh, sub-edge by sub-edge (shared vertex ids up to relabelling)
    mu, mf = u.mesh, f.mesh
    for name in (
        "first",
        "xs",
        "ys",
        "neighbours",
        "portal_ids",
        "twins",
        "exits",
        "poly_portal_first",
    ):
        assert getattr(mu, name) == getattr(mf, name), name
    assert _same_partition(mu.vertex_ids, mf.vertex_ids)
    assert [mu.corner[v] for v in mu.vertex_ids] == [mf.corner[v] for v in mf.vertex_ids]
    np.testing.assert_array_equal(mu.portal_midpoints, mf.portal_midpoints)
    assert mu.poly_portal_ids == mf.poly_portal_ids and mu.poly_portal_nbrs == mf.poly_portal_nbrs
    # queries: the same corridors and lengths, for both rules
    rng = np.random.default_rng(seed + 1)
    starts, goals = sample_points(new_map, n_pairs, rng), sample_points(new_map, n_pairs, rng)
    for s, g in zip(starts, goals):
        for rule in ("shortest", "midpoint"):
            opts = SequenceOptions(max_move=0.0, rule=rule)
            a = find_sequence(new_map, s, g, opts, index=u)
            b = find_sequence(new_map, s, g, opts, index=f)
            assert a.indices == b.indices and a.length == b.length
            assert a.portal_indices == b.portal_indices
    return fresh


def _same_set(a, b):
    np.testing.assert_array_equal(a.A, b.A)
    np.testing.assert_array_equal(a.b, b.b)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert a.segment == b.segment


def _fill_convex_sets(index, n_pairs, seed):
    """Query corridors on ``index`` so that its convex-set cache holds entries."""
    pm = index.pmap
    rng = np.random.default_rng(seed)
    for s, g in zip(sample_points(pm, n_pairs, rng), sample_points(pm, n_pairs, rng)):
        seq = find_sequence(pm, s, g, EXACT, index=index.sequence)
        build_corridor(pm, seq.indices, seq.portals, sets=index.convex_sets)


def _snapshot(index):
    loc, mesh = index.sequence.locator, index.sequence.mesh
    arrays = {k: getattr(loc, k).copy() for k in ("A", "b", "edge_a", "xmin", "components")}
    tuples = {k: getattr(mesh, k) for k in ("first", "xs", "neighbours", "twins", "vertex_ids")}
    return arrays, tuples, len(index.convex_sets)


def _window_updates(pmap, count, seed, size=1.0):
    """Updates that re-partition the polytopes of ``count`` windows of ``size`` metres."""
    rng = np.random.default_rng(seed)
    out = []
    for c in sample_points(pmap, count, rng):
        sel = in_box(pmap, c - 0.5 * size, c + 0.5 * size)
        out.append(split_update(pmap, sel))
    return out


# ----------------------------------------------------------------------------- tests
def test_docstring_examples():
    import doctest

    from polytope_planner.testing import map_updates

    assert doctest.testmod(map_updates).failed == 0


@pytest.mark.parametrize("name", ["tb3_world", "aws_bookstore"])
def test_a_window_re_partitioned(name):
    _, pm, _ = shared(name)
    old = MapIndex(pm)
    _fill_convex_sets(old, 15, seed=3)
    for up in _window_updates(pm, 3, seed=7):
        assert len(up.changed) > 0
        new = old.updated(up)
        fresh = check_equivalent(new, up.polytope_map)
        # the convex sets built before the update are reused for the kept polytopes, and
        # equal the ones a fresh cache builds
        reused = dict(new.convex_sets._polytopes)
        assert reused
        assert all(up.kept[i] in reused for i in old.convex_sets._polytopes if up.kept[i] >= 0)
        for k, cs in reused.items():
            assert up.polytope_map.polytopes[k] is pm.polytopes[int(up.kept.tolist().index(k))]
            _same_set(cs, fresh.convex_sets.polytope(k))
        for (i, j, _, _), (X, T, junction) in dict(new.convex_sets._transitions).items():
            portal = up.polytope_map.portal_between(i, j)
            X2, T2, junction2 = fresh.convex_sets.transition(i, j, portal)
            _same_set(X, X2)
            _same_set(T, T2)
            assert junction == junction2


def test_polytopes_removed_and_regions_split():
    # a corridor of 5 x 1 cells: removing the middle one splits it into two components
    pm = grid_map(5, 1)
    old = MapIndex(pm)
    up = split_update(pm, split=[0], remove=[2])
    assert up.kept[2] == -1 and len(up.polytope_map.polytopes) == 5
    new = old.updated(up)
    check_equivalent(new, up.polytope_map, n_pairs=0)
    assert len(set(new.sequence.components.tolist())) == 2
    assert len(set(old.sequence.components.tolist())) == 1


def test_a_box_of_the_grid_changed_and_the_map_rebuilt():
    grid, pm, _ = shared("tb3_world")
    options = MapBuildOptions(safety_offset=0.2)
    old = MapIndex(pm)
    free = np.argwhere(~grid.occupied)
    rng = np.random.default_rng(11)
    for _ in range(2):
        r, c = free[rng.integers(len(free))]
        occ = grid.occupied.copy()
        occ[r : r + 8, c : c + 8] = True  # a 0.4 m box becomes an obstacle
        changed_grid = GridMap(occ, grid.unknown, grid.resolution, grid.origin)
        up = matched_update(pm, build_polytope_map(changed_grid, options))
        assert 0 < len(up.changed) < len(up.polytope_map.polytopes)
        check_equivalent(old.updated(up), up.polytope_map, seed=int(r))


def test_successive_updates():
    _, pm, _ = shared("aws_bookstore")
    index = MapIndex(pm)
    for step in range(4):
        up = _window_updates(index.pmap, 1, seed=20 + step, size=1.5)[0]
        index = index.updated(up)
        assert index.pmap is up.polytope_map
    check_equivalent(index, index.pmap, n_pairs=10)


def test_an_update_that_keeps_everything():
    _, pm, _ = shared("tb3_world")
    up = split_update(pm, [])
    assert len(up.changed) == 0 and up.polytope_map is not pm
    check_equivalent(MapIndex(pm).updated(up), up.polytope_map, n_pairs=5)


def test_the_old_index_is_unchanged_and_still_serves_its_map():
    _, pm, _ = shared("tb3_world")
    old = MapIndex(pm)
    _fill_convex_sets(old, 10, seed=5)
    rng = np.random.default_rng(8)
    pairs = list(zip(sample_points(pm, 20, rng), sample_points(pm, 20, rng)))
    before = [find_sequence(pm, s, g, EXACT, index=old.sequence) for s, g in pairs]
    arrays, tuples, n_sets = _snapshot(old)
    up = _window_updates(pm, 1, seed=9, size=2.0)[0]
    new = old.updated(up)
    arrays2, tuples2, n_sets2 = _snapshot(old)
    for k in arrays:
        np.testing.assert_array_equal(arrays[k], arrays2[k])
    assert tuples == tuples2 and n_sets == n_sets2
    assert old.sequence.is_for(pm) and old.pmap is pm and old.convex_sets.pmap is pm
    after = [find_sequence(pm, s, g, EXACT, index=old.sequence) for s, g in pairs]
    assert [a.indices for a in after] == [b.indices for b in before]
    assert [a.length for a in after] == [b.length for b in before]
    # the two indexes serve their own map only
    with pytest.raises(InvalidParameterError):
        find_sequence(pm, pairs[0][0], pairs[0][1], EXACT, index=new.sequence)
    # the new index is read-only like a fresh one
    with pytest.raises(AttributeError):
        new.sequence = None
    with pytest.raises(ValueError):
        new.sequence.locator.A[0, 0] = 0.0


def test_queries_on_the_old_index_while_updating():
    _, pm, _ = shared("aws_bookstore")
    old = MapIndex(pm)
    rng = np.random.default_rng(2)
    pairs = list(zip(sample_points(pm, 30, rng), sample_points(pm, 30, rng)))
    expect = [find_sequence(pm, s, g, EXACT, index=old.sequence).indices for s, g in pairs]
    got, errors = [], []

    def plan():
        try:
            for s, g in pairs:
                seq = find_sequence(pm, s, g, EXACT, index=old.sequence)
                build_corridor(pm, seq.indices, seq.portals, sets=old.convex_sets)
                got.append(seq.indices)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    worker = threading.Thread(target=plan)
    worker.start()
    updates = _window_updates(pm, 3, seed=4)
    news = [old.updated(up) for up in updates]
    worker.join()
    assert not errors and got == expect
    for new, up in zip(news, updates):
        assert new.pmap is up.polytope_map


def test_a_sequence_index_alone_can_be_updated():
    _, pm, index = shared("tb3_world")
    up = _window_updates(pm, 1, seed=13)[0]
    seq_index = index.updated(up)
    fresh = MapIndex(up.polytope_map).sequence
    assert seq_index.is_for(up.polytope_map)
    assert seq_index.mesh.xs == fresh.mesh.xs and seq_index.mesh.twins == fresh.mesh.twins
    np.testing.assert_array_equal(seq_index.locator.b, fresh.locator.b)


def _bad(pm, **fields):
    up = split_update(pm, [0])
    values = dict(up._asdict())
    values.update(fields)
    return MadeUpdate(**values)


def test_updates_that_do_not_fit_are_rejected():
    pm = grid_map(3, 2)
    index = MapIndex(pm)
    good = split_update(pm, [0])
    n_new = len(good.polytope_map.polytopes)
    cases = [
        (object(), "attributes polytope_map, kept and changed"),
        (_bad(pm, polytope_map="map"), "must be a PolytopeMap"),
        (_bad(pm, kept=good.kept[:-1]), "entries"),
        (_bad(pm, kept=np.where(good.kept == 1, n_new, good.kept)), "not -1 or a polytope"),
        (_bad(pm, kept=good.kept.astype(float)), "integer"),
        (_bad(pm, changed=[n_new]), "not a polytope of the new map"),
        (_bad(pm, changed=good.changed[:1]), "named 0 times"),
        (_bad(pm, kept=np.where(good.kept == 1, 2, good.kept)), "named (0|2) times"),
    ]
    # a kept polytope must be the old Polytope object
    polys = list(good.polytope_map.polytopes)
    polys[0] = Polytope.from_vertices(polys[0].vertices.copy(), polys[0].region)
    other = split_update(pm, [0])._replace(polytope_map=good.polytope_map)
    other.polytope_map.polytopes = polys
    cases.append((other, "is not old polytope"))
    for update, message in cases:
        with pytest.raises(InvalidParameterError, match=message):
            index.updated(update)
    # a checked update of another map is refused too
    with pytest.raises(InvalidParameterError, match="another map"):
        other_map = grid_map(3, 2)
        index.updated(reuse_of(other_map, split_update(other_map, [0])))


def test_made_updates_follow_the_contract():
    _, pm, _ = shared("tb3_world")
    up = _window_updates(pm, 1, seed=1)[0]
    new = up.polytope_map
    kept = up.kept[up.kept >= 0]
    # kept polytopes: same objects, old relative order, first; then the changed ones
    assert list(kept) == list(range(len(kept)))
    assert up.changed.tolist() == list(range(len(kept), len(new.polytopes)))
    for i, j in enumerate(up.kept.tolist()):
        if j >= 0:
            assert new.polytopes[j] is pm.polytopes[i]
    # the new map tiles the same free space: same total area, portals on both polytopes
    area = sum(p.area for p in pm.polytopes)
    assert abs(sum(p.area for p in new.polytopes) - area) < 1e-9 * area
    for q in new.portals:
        assert q.i < q.j
        for k in (q.i, q.j):
            poly, e = new.polytopes[k], q.edge_of(k)
            for end in (q.a, q.b):
                assert abs(poly.A[e] @ end - poly.b[e]) < 1e-9


@pytest.mark.parametrize("max_runs", [0, 512])
def test_row_gather_copies_each_polytopes_rows(monkeypatch, max_runs):
    # max_runs 0: rows gathered by index; 512: runs of rows copied as slices
    from polytope_planner.sequence.mesh import RowGather

    monkeypatch.setattr(RowGather, "MAX_RUNS", max_runs)
    monkeypatch.setattr(RowGather, "ROWS_PER_RUN", 1)
    rng = np.random.default_rng(6)
    old_counts = rng.integers(0, 5, 40)
    fresh_counts = rng.integers(1, 5, 7)
    old = [rng.random((c, 2)) for c in old_counts]
    fresh = [rng.random((c, 2)) for c in fresh_counts]
    kept = np.flatnonzero(rng.random(40) < 0.8)
    source = np.concatenate([kept, -1 - np.arange(7)])
    counts = np.array([old_counts[s] if s >= 0 else fresh_counts[-1 - s] for s in source])
    offsets = [np.concatenate([[0], np.cumsum(c)]) for c in (old_counts, fresh_counts)]
    stacked = [np.concatenate(parts) for parts in (old, fresh)]
    gather = RowGather(source, offsets[0], offsets[1], counts)
    expect = np.concatenate([old[s] if s >= 0 else fresh[-1 - s] for s in source])
    got = gather.take(stacked[0], stacked[1])
    np.testing.assert_array_equal(got, expect)
    np.testing.assert_array_equal(gather.offsets, np.concatenate([[0], np.cumsum(counts)]))
    column = gather.take(stacked[0][:, 0], stacked[1][:, 0])
    np.testing.assert_array_equal(column, expect[:, 0])


@pytest.mark.parametrize("renumber", [False, True])
def test_updated_meshes_keep_vertex_ids_until_renumbered(monkeypatch, renumber):
    # real map updates (stable indices, kept_portals) chained: a point copied from the old
    # mesh keeps its vertex id; with no slack for unused ids every update renumbers them
    # afresh (consecutive, as a built mesh); either way the index equals a fresh one
    from polytope_planner.maps.incremental import update_polytope_map
    from polytope_planner.sequence import mesh as mesh_module

    if renumber:
        monkeypatch.setattr(mesh_module, "_MAX_ID_GROWTH", 1.0)
        monkeypatch.setattr(mesh_module, "_ID_SLACK", 0)
    grid, pm, _ = shared("tb3_world")
    options = MapBuildOptions(safety_offset=0.2)
    index, g, arrays = MapIndex(pm), grid, None
    rng = np.random.default_rng(17)
    free = np.argwhere(~(grid.occupied | grid.unknown))
    for step in range(6):
        r, c = (int(v) for v in free[rng.integers(len(free))])
        occ = g.occupied.copy()  # the boxes pile up
        occ[r : r + 10, c : c + 10] = True
        new_grid = GridMap(occ, grid.unknown, grid.resolution, grid.origin)
        up = update_polytope_map(index.pmap, g, new_grid, options, (r, c, 10, 10), arrays)
        if up.full_rebuild:
            continue
        new = index.updated(up)
        old_mesh, mesh = index.sequence.mesh, new.sequence.mesh
        ids = np.asarray(mesh.vertex_ids)
        if renumber:
            assert sorted(set(ids.tolist())) == list(range(mesh.n_vertices))
        else:  # the polytopes kept at their index with the same sub-edges keep their ids
            same = 0
            for k in range(min(old_mesh.n, mesh.n)):
                if up.kept[k] == k and old_mesh.polygon(k).xs == mesh.polygon(k).xs:
                    assert old_mesh.polygon(k).vertex_ids == mesh.polygon(k).vertex_ids
                    same += 1
            assert same > 0.5 * mesh.n
            # and their per-polytope tuples are the old mesh's (copied references, not remade)
            shared_views = sum(a is b for a, b in zip(old_mesh.polys, mesh.polys))
            assert shared_views > 0.5 * mesh.n
        check_equivalent(new, up.polytope_map, seed=step, n_points=60, n_pairs=6)
        index, g, arrays = new, new_grid, up.arrays


def test_convex_sets_follow_chained_updates_with_moved_polytopes():
    # real map updates (stable indices: when fewer polytopes are made than removed, the last
    # kept ones move into the freed slots) on a warm cache: every entry of the updated cache
    # is the set a fresh cache builds for that index of the new map, every set of a polytope
    # kept (at its index or moved) is carried over, and the old cache is unchanged
    from polytope_planner.maps.incremental import update_polytope_map

    grid, pm, _ = shared("tb3_world")
    options = MapBuildOptions(safety_offset=0.2)
    index, g, arrays = MapIndex(pm), grid, None
    # a seed whose boxes make fewer polytopes than they remove at some step (moves)
    rng = np.random.default_rng(3)
    free = np.argwhere(~(grid.occupied | grid.unknown))
    moved = 0
    for step in range(6):
        _fill_convex_sets(index, 8, seed=step)
        for q in index.pmap.portals[::3]:  # transitions both ways, of every part of the map
            index.convex_sets.transition(q.i, q.j, q)
            index.convex_sets.transition(q.j, q.i, q)
        if step % 2 == 0:  # a box added, then removed again
            r, c = (int(v) for v in free[rng.integers(len(free))])
            window = (r, c, 10, 10)
        occ = grid.occupied.copy()
        if step % 2 == 0:
            occ[r : r + 10, c : c + 10] = True
        new_grid = GridMap(occ, grid.unknown, grid.resolution, grid.origin)
        up = update_polytope_map(index.pmap, g, new_grid, options, window, arrays)
        if up.full_rebuild:
            index, g, arrays = MapIndex(up.polytope_map), new_grid, None
            continue
        old_sets = index.convex_sets
        before = (dict(old_sets._polytopes), dict(old_sets._transitions))
        ids_before = {k: id(v) for d in before for k, v in d.items()}
        new = index.updated(up)
        sets = new.convex_sets
        kept = up.kept
        moved += int(np.count_nonzero((kept >= 0) & (kept != np.arange(len(kept)))))
        assert set(sets._polytopes) == {int(kept[i]) for i in before[0] if kept[i] >= 0}
        fresh = MapIndex(up.polytope_map).convex_sets
        for k, cs in sets._polytopes.items():
            _same_set(cs, fresh.polytope(k))
        expect = {
            (int(kept[i]), int(kept[j]), a, b)
            for (i, j, a, b) in before[1]
            if kept[i] >= 0 and kept[j] >= 0
        }
        assert set(sets._transitions) == expect
        for (i, j, a, b), (X, T, junction) in sets._transitions.items():
            portal = up.polytope_map.portal_between(i, j)
            if portal is None or (
                np.asarray(portal.a, dtype=float).tobytes(),
                np.asarray(portal.b, dtype=float).tobytes(),
            ) != (a, b):
                continue  # the pair's portal changed: an entry no query asks for
            X2, T2, junction2 = fresh.transition(i, j, portal)
            _same_set(X, X2)
            _same_set(T, T2)
            assert junction == junction2
        # the old cache is the one it was
        after = (dict(old_sets._polytopes), dict(old_sets._transitions))
        assert [set(d) for d in after] == [set(d) for d in before]
        assert {k: id(v) for d in after for k, v in d.items()} == ids_before
        index, g, arrays = new, new_grid, up.arrays
    assert moved > 0  # the renumbering was exercised


def test_kept_portals_are_checked_and_only_a_hint():
    # a malformed kept_portals is refused; a wrong but well-formed one (every portal said
    # removed, or the kept ones pointed at other portals) gives the same index as a fresh one
    import dataclasses

    from polytope_planner.maps.incremental import update_polytope_map

    grid, pm, _ = shared("aws_bookstore")
    free = np.argwhere(~(grid.occupied | grid.unknown))
    r, c = (int(v) for v in free[len(free) // 3])
    occ = grid.occupied.copy()
    occ[r : r + 12, c : c + 12] = True
    new_grid = GridMap(occ, grid.unknown, grid.resolution, grid.origin)
    up = update_polytope_map(pm, grid, new_grid, MapBuildOptions(safety_offset=0.2))
    assert not up.full_rebuild and np.count_nonzero(up.kept_portals >= 0) > 10
    index = MapIndex(pm)
    n_new = len(up.polytope_map.portals)
    for bad in (up.kept_portals[:-1], np.where(up.kept_portals >= 0, n_new, -1)):
        with pytest.raises(InvalidParameterError, match="kept_portals"):
            index.updated(dataclasses.replace(up, kept_portals=bad))
    dup = up.kept_portals.copy()
    live = np.flatnonzero(dup >= 0)
    dup[live[1]] = dup[live[0]]
    with pytest.raises(InvalidParameterError, match="distinct"):
        index.updated(dataclasses.replace(up, kept_portals=dup))
    rolled = up.kept_portals.copy()
    rolled[live] = np.roll(rolled[live], 1)
    for hint in (np.full(len(pm.portals), -1, dtype=np.int64), rolled):
        check_equivalent(index.updated(dataclasses.replace(up, kept_portals=hint)), up.polytope_map)
    check_equivalent(index.updated(up), up.polytope_map)


def test_patched_ids_read_only_the_fresh_entries():
    from polytope_planner.maps.reuse import object_ids, patched_ids

    old = [object() for _ in range(6)]
    new = list(old[:5]) + [object(), object()]
    new[2] = object()
    old_ids = object_ids(old)
    fresh = np.array([2, 5, 6])
    assert patched_ids(new, old_ids, fresh).tolist() == [id(x) for x in new]
    # an appended entry not named: every entry is read
    assert patched_ids(new, old_ids, np.array([2, 5])).tolist() == [id(x) for x in new]
    # without old ids or a hint: read
    assert patched_ids(new, None, fresh).tolist() == [id(x) for x in new]
    assert patched_ids(new, old_ids, None).tolist() == [id(x) for x in new]
    # the hint is trusted: an entry it does not name keeps the old id
    assert patched_ids(new, old_ids, np.array([5, 6]))[2] == id(old[2])
