"""inherit_tables: the corridor search's per-polytope rows and slots carried over a map
update equal those the new mesh fills itself."""

import numpy as np
import pytest

from polytope_planner.errors import PolytopePlannerError
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import random_map
from polytope_planner.planner import PolytopePlanner
from polytope_planner.ros.costmap import updated_planner
from polytope_planner.sequence import find_sequence, search
from polytope_planner.sequence.search import inherit_tables


def _fill_all(mesh):
    table = search._edge_table(mesh)
    for k in range(mesh.n):
        table.rows_of(k)
    return table


def _fresh(mesh):
    """The mesh's entries made from scratch (a table of its own, no source)."""
    fresh = search._EdgeTable(mesh)
    for k in range(mesh.n):
        fresh.rows_of(k)
    return fresh


def _box(grid, rng):
    h, w = grid.shape
    n = int(rng.integers(2, 9))
    return int(rng.integers(1, w - n - 1)), int(rng.integers(1, h - n - 1)), n


def _edit(rng, grid, boxes=1):
    """Random boxes of cells made obstacles or freed; the grid and their (x0, y0, x1, y1)
    windows."""
    occ = grid.occupied.copy()
    windows = []
    for _ in range(boxes):
        c0, r0, n = _box(grid, rng)
        occ[r0 : r0 + n, c0 : c0 + n] = bool(rng.random() < 0.7)
        windows.append((c0, r0, c0 + n, r0 + n))
    new = GridMap(occ, grid.unknown.copy(), grid.resolution, grid.origin)
    return new, windows


def _hull(windows):
    w = np.array(windows)
    return tuple(int(v) for v in (*w[:, :2].min(axis=0), *w[:, 2:].max(axis=0)))


def _check_against_fresh(old_table, old_mesh, new):
    """Fill every polytope of ``new``'s mesh; the entries equal freshly made ones, and the
    carried ones are the old table's own tuples. Returns how many were carried."""
    mesh = new.index.sequence.mesh
    table = _fill_all(mesh)
    fresh = _fresh(mesh)
    assert table.rows == fresh.rows
    assert table.slots == fresh.slots
    carried = 0
    kept = np.asarray(new.update.kept)
    for ko in np.flatnonzero(kept >= 0):
        k = int(kept[ko])
        if old_table.rows[ko] is not None and table.rows[k] is old_table.rows[ko]:
            carried += 1
    assert carried == table.carried
    return carried


@pytest.mark.parametrize("seed", [2, 5])
def test_carried_entries_equal_freshly_made_ones(seed):
    rng = np.random.default_rng(seed)
    planner = PolytopePlanner(random_map(seed))
    _fill_all(planner.index.sequence.mesh)
    carried = 0
    for _ in range(6):
        grid, windows = _edit(rng, planner.grid)
        old_mesh = planner.index.sequence.mesh
        old_table = search._edge_table(old_mesh)
        new = updated_planner(planner, grid, planner.config, windows[0])
        if not new.update.full_rebuild:
            carried += _check_against_fresh(old_table, old_mesh, new)
        planner = new
    assert carried > 0


def test_carried_through_an_update_of_several_windows():
    # the intermediate versions of a multi-window update are never searched: the final
    # one carries from the last searched version, through both mappings
    rng = np.random.default_rng(8)
    planner = PolytopePlanner(random_map(7))
    old_table = _fill_all(planner.index.sequence.mesh)
    carried = 0
    for _ in range(4):
        grid, windows = _edit(rng, planner.grid, boxes=3)
        new = updated_planner(planner, grid, planner.config, _hull(windows), windows=windows)
        if new.update.full_rebuild:
            planner = new
            old_table = _fill_all(planner.index.sequence.mesh)
            continue
        mesh = new.index.sequence.mesh
        table = _fill_all(mesh)
        fresh = _fresh(mesh)
        assert table.rows == fresh.rows and table.slots == fresh.slots
        olds = {id(r) for r in old_table.rows if r is not None}
        assert sum(id(r) in olds for r in table.rows) == table.carried
        carried += table.carried
        planner, old_table = new, table
    assert carried > 0


def test_inherit_tables_without_old_table_or_onto_itself():
    planner = PolytopePlanner(random_map(4))
    mesh = planner.index.sequence.mesh
    other = PolytopePlanner(random_map(4)).index.sequence.mesh
    assert not inherit_tables(other, mesh)  # no searches on ``other`` yet
    _fill_all(mesh)
    assert not inherit_tables(mesh, mesh)
    # an equal mesh built anew: every polytope is carried (same views, offsets, corners)
    assert inherit_tables(mesh, other)
    table = _fill_all(other)
    assert table.carried == mesh.n and table.made == 0
    fresh = _fresh(other)
    assert table.rows == fresh.rows and table.slots == fresh.slots


def test_a_changed_neighbour_offset_is_not_carried():
    # the same polytopes with one polytope's sub-edges renumbered in the flat order: a
    # view whose neighbour moved there is made afresh, with the new twin's flat id
    planner = PolytopePlanner(random_map(4))
    mesh = planner.index.sequence.mesh
    old = _fill_all(mesh)
    other = PolytopePlanner(random_map(4)).index.sequence.mesh
    table = search._edge_table(other)
    inherit_tables(mesh, other)
    moved = 3
    shifted = list(table.first)
    for k in range(moved + 1, len(shifted)):
        shifted[k] += 1  # as if polytope ``moved`` had one more sub-edge
    table.first = tuple(shifted)
    table.slots = [None] * (shifted[-1] + 1)
    for k in range(other.n):
        nbs = other.polys[k][3]
        rows = table.rows_of(k)
        far = any(nb > moved for nb in nbs if nb >= 0)
        assert (rows is old.rows[k]) == (not far)
        # the twin's flat id in each row is this table's (the shifted offsets)
        twins = [tw for nb, tw in zip(nbs, other.polys[k][5]) if nb >= 0]
        assert [row[9] for row in rows] == [shifted[row[7]] + tw for row, tw in zip(rows, twins)]


def _sequence(planner, s, t):
    return find_sequence(planner.pmap, s, t, planner.config.sequence, index=planner.index.sequence)


def test_updated_planner_searches_as_before_with_carried_tables():
    rng = np.random.default_rng(9)
    planner = PolytopePlanner(random_map(6))
    polys = [p for p in planner.pmap.polytopes if p.region == planner.pmap.primary_region]
    pairs = [tuple(polys[i].centroid for i in rng.choice(len(polys), 2, replace=False))]
    pairs += [tuple(polys[i].centroid for i in rng.choice(len(polys), 2, replace=False))]
    for s, t in pairs:
        try:
            _sequence(planner, s, t)
        except PolytopePlannerError:
            pass
    grid, windows = _edit(rng, planner.grid)
    new = updated_planner(planner, grid, planner.config, windows[0])
    fresh = PolytopePlanner(grid, planner.config, pmap=new.pmap)  # no carried table
    for s, t in pairs:
        try:
            a = _sequence(new, s, t)
        except PolytopePlannerError as exc:  # the same failure on both
            with pytest.raises(type(exc)):
                _sequence(fresh, s, t)
            continue
        b = _sequence(fresh, s, t)
        assert a.indices == b.indices and a.length == b.length
        assert a.stats["expanded"] == b.stats["expanded"]
