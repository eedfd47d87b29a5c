"""The local steps of the incremental polytope map (maps/incremental.py) against independent
references: the rebuilt window's exact free space against the shapely construction of
testing/exact_free_space.py, the region components patched from the old map's against a
breadth-first search, the components an update hands to the indexes against a fresh index's,
and chained edits on the paths these steps take (the window's exact free space, the
sub-grid's full construction when small obstacles are ignored, the patched components and
their fall-back) against every invariant of a full build (test_incremental.check_map).
"""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from test_incremental import apply_edit, check_map, coverage_low, make_grid

from polytope_planner.errors import InvalidParameterError
from polytope_planner.maps import incremental
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.incremental import margin_cells, update_polytope_map
from polytope_planner.planner import MapIndex
from polytope_planner.sequence.locate import first_appearance_labels
from polytope_planner.testing.exact_free_space import exact_free_space


# ---------------------------------------------------------------------- the window's free space
@st.composite
def windows(draw):
    """A generated map, options and a box ``z`` (row0, col0, row1, col1) in it, at times
    against the grid's edge."""
    recipe = (
        "random",
        dict(
            seed=draw(st.integers(0, 2**31 - 1)),
            height=draw(st.integers(30, 60)),
            width=draw(st.integers(30, 60)),
            n_rects=draw(st.integers(0, 8)),
            n_discs=draw(st.integers(0, 6)),
            resolution=draw(st.sampled_from([0.05, 0.1])),
            origin=(0.0, 0.0, 0.0),
            border=draw(st.booleans()),
            unknown_fraction=draw(st.sampled_from([0.0, 0.3])),
        ),
    )
    grid = make_grid(recipe)
    res = recipe[1]["resolution"]
    opts = MapBuildOptions(
        safety_offset=draw(st.floats(0.5, 3.5)) * res,
        unknown_as_obstacle=draw(st.booleans()),
    )
    h, w = grid.shape
    r0, c0 = draw(st.integers(0, h - 2)), draw(st.integers(0, w - 2))
    r1, c1 = draw(st.integers(r0 + 1, h)), draw(st.integers(c0 + 1, w))
    return grid, opts, (r0, c0, r1, c1)


@settings(max_examples=60, deadline=None)
@given(windows())
def test_window_free_space_is_the_exact_one(case):
    """Inside the box: no point nearer than o_p to an obstacle cell or the grid's outside (a
    subset of the exact eroded free space's outer bound), and every point of its inner bound
    held but the arcs' slivers (at most arc_tolerance deep along the boundary)."""
    grid, opts, z = case
    got = incremental._exact_window(grid, opts, z)
    assert len(got) <= 1
    geom = got[0] if len(got) else shapely.Polygon()
    assert geom.is_valid
    efs = exact_free_space(grid, opts.safety_offset, opts.unknown_as_obstacle)
    box = shapely.box(z[1], z[0], z[3], z[2])
    assert shapely.difference(geom, box).area <= 1e-9
    assert shapely.difference(geom, efs.outer).area <= 1e-9
    arc = opts.resolved(grid.resolution)["arc_tolerance"] / grid.resolution
    missing = shapely.difference(shapely.intersection(efs.inner, box), geom).area
    assert missing <= arc * (geom.length + box.length) + 1e-9, (missing, geom.length)


def test_window_free_space_of_an_empty_and_a_full_box():
    res = 0.1
    free = np.zeros((40, 40), dtype=bool)
    grid = GridMap(free, np.zeros_like(free), res)
    opts = MapBuildOptions(safety_offset=0.2)
    r = 0.2 / res
    # away from the edge: the whole box; at the edge: the band of r cut off
    (inside,) = incremental._exact_window(grid, opts, (10, 10, 20, 25))
    assert inside.area == pytest.approx(10 * 15)
    (edge,) = incremental._exact_window(grid, opts, (0, 0, 10, 10))
    assert edge.area == pytest.approx((10 - r) ** 2, rel=1e-4)
    full = grid.occupied.copy()
    full[5:35, 5:35] = True
    blocked = GridMap(full, np.zeros_like(full), res)
    assert len(incremental._exact_window(blocked, opts, (10, 10, 30, 30))) == 0


# ---------------------------------------------------------------------- patched components
def bfs_labels(n, i, j):
    """Component labels by breadth-first search (independent of the code under test)."""
    adj = [[] for _ in range(n)]
    for a, b in zip(i, j):
        adj[a].append(b)
        adj[b].append(a)
    lab = [-1] * n
    count = 0
    for s in range(n):
        if lab[s] >= 0:
            continue
        lab[s] = count
        todo = [s]
        while todo:
            u = todo.pop()
            for v in adj[u]:
                if lab[v] < 0:
                    lab[v] = count
                    todo.append(v)
        count += 1
    return np.array(lab, dtype=np.int64)


def same_partition(a, b):
    pairs = set(zip(np.asarray(a).tolist(), np.asarray(b).tolist()))
    return len(pairs) == len(set(np.asarray(a).tolist())) == len(set(np.asarray(b).tolist()))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_patched_components_are_the_new_graphs(seed):
    """Random old graphs (their labels: their components), a random set of nodes replaced by
    random pieces joined to the old nodes next to them: where the patch answers, its labels
    are the new graph's components (breadth-first search)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 40))
    m = int(rng.integers(0, 2 * n))
    oi, oj = rng.integers(0, n, m), rng.integers(0, n, m)
    old_label = bfs_labels(n, oi.tolist(), oj.tolist())
    touched = rng.random(n) < rng.uniform(0.05, 0.5)
    if not touched.any():
        touched[int(rng.integers(n))] = True
    keep = np.flatnonzero(~touched)
    prov = np.full(n, -1)
    prov[keep] = np.arange(len(keep))
    # the kept nodes next to a touched one (the seam); pieces joined among them and to it
    seam_nodes = sorted(
        {int(b) for a, b in zip(oi, oj) if touched[a] and not touched[b]}
        | {int(a) for a, b in zip(oi, oj) if touched[b] and not touched[a]}
    )
    n_new = int(rng.integers(0, 8))
    ni = rng.integers(0, max(n_new, 1), int(rng.integers(0, 10))) if n_new else np.zeros(0, int)
    nj = rng.integers(0, max(n_new, 1), len(ni)) if n_new else np.zeros(0, int)
    sk, sp = [], []
    if n_new:
        for u in seam_nodes:  # every seam node meets a rebuilt piece (the seam portals)
            for _ in range(int(rng.integers(1, 3))):
                sk.append(int(prov[u]))
                sp.append(int(rng.integers(n_new)))
    elif seam_nodes:
        return  # a kept polytope next to the rebuilt area always meets a piece
    sk, sp = np.array(sk, dtype=np.int64), np.array(sp, dtype=np.int64)
    kept_pairs = [(prov[a], prov[b]) for a, b in zip(oi, oj) if not touched[a] and not touched[b]]
    n_keep = len(keep)
    gi = [a for a, _ in kept_pairs] + sk.tolist() + (n_keep + ni).tolist()
    gj = [b for _, b in kept_pairs] + (n_keep + sp).tolist() + (n_keep + nj).tolist()
    truth = bfs_labels(n_keep + n_new, gi, gj)
    got = incremental._patched_components(
        old_label[keep],
        sk,
        sp,
        ni.astype(np.int64),
        nj.astype(np.int64),
        n_new,
        old_label[touched],
    )
    if got is None:
        return  # a component may have split: the caller searches the whole graph
    count, labels = got
    assert len(labels) == n_keep + n_new
    assert count == len(set(labels.tolist())) and set(labels.tolist()) == set(range(count))
    assert same_partition(labels, truth)


def test_small_components_by_union_find():
    count, lab = incremental._small_components(
        6, np.array([4, 1, 5], dtype=np.int64), np.array([2, 3, 1], dtype=np.int64)
    )
    assert count == 3 and lab.tolist() == [0, 1, 2, 1, 2, 1]
    assert incremental._small_components(0, np.zeros(0, int), np.zeros(0, int))[0] == 0


def test_first_appearance_labels():
    assert first_appearance_labels(np.array([3, 3, 0, 9, 0, 1])).tolist() == [0, 0, 1, 2, 1, 3]
    same = np.array([0, 1, 1, 2])
    assert first_appearance_labels(same).tolist() == [0, 1, 1, 2]
    assert len(first_appearance_labels(np.zeros(0, dtype=np.int64))) == 0


# ---------------------------------------------------------------------- chained edits
def corridor_rooms(res=0.1):
    """Two rooms joined by two corridors: a box in one corridor keeps them one region, boxes
    in both split them (two regions), and removing one box joins them again."""
    occ = np.ones((60, 80), dtype=bool)
    occ[5:25, 5:75] = False  # room A
    occ[35:55, 5:75] = False  # room B
    occ[25:35, 15:22] = False  # corridor 1
    occ[25:35, 58:65] = False  # corridor 2
    return GridMap(occ, np.zeros_like(occ), res)


def chained(grid, opts, edits, rng):
    """Apply ``edits`` (test_incremental.apply_edit) one after the other, each update from the
    previous one's map; every map checked against a full build. Returns the updates."""
    pm = build_polytope_map(grid, opts)
    cov = coverage_low(pm, grid, opts)
    index, arrays, out = MapIndex(pm), None, []
    for edit in edits:
        new, win = apply_edit(grid, edit)
        up = update_polytope_map(pm, grid, new, opts, win, arrays)
        assert not up.full_rebuild, up.reason
        cov = check_map(up.polytope_map, build_polytope_map(new, opts), new, opts, rng, cov)
        # the index made with the update's components numbers them as a fresh one does
        index = index.updated(up)
        fresh = MapIndex(up.polytope_map)
        np.testing.assert_array_equal(index.sequence.components, fresh.sequence.components)
        out.append(up)
        pm, grid, arrays = up.polytope_map, new, up.arrays
    return out


def test_regions_split_and_joined_along_a_chain(monkeypatch):
    """After a first update (whose old map, a full build, is searched whole), splits and
    joins of regions through the patched components or their fall-back."""
    calls = []
    patch = incremental._patched_components

    def spy(*args):
        out = patch(*args)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(incremental, "_patched_components", spy)
    grid = corridor_rooms()
    opts = MapBuildOptions(safety_offset=0.2)
    edits = [
        ("add", 10, 40, 3, 3),  # a box in room A (one region)
        ("add", 27, 15, 6, 7),  # corridor 1 closed (still one region)
        ("add", 27, 58, 6, 7),  # corridor 2 closed: two regions
        ("remove", 27, 15, 6, 7),  # corridor 1 open: one region
        ("remove", 10, 40, 3, 3),
        ("remove", 27, 58, 6, 7),
    ]
    ups = chained(grid, opts, edits, np.random.default_rng(0))
    regions = [u.polytope_map.stats["n_regions"] for u in ups]
    assert regions == [1, 1, 2, 1, 1, 1], regions
    assert len(calls) == len(edits) - 1  # every update but the first one's
    assert any(calls)  # some were patched (joins, and changes that split nothing)
    assert not all(calls)  # and a split fell back to the whole graph


def test_small_obstacles_ignored_take_the_sub_grid(monkeypatch):
    """With min_obstacle_area > 0 (which only the full construction applies) a freed window
    is rebuilt from the sub-grid's full construction; the maps meet every invariant."""
    used = []
    local = incremental._local_free_space

    def spy(*args):
        used.append(True)
        return local(*args)

    monkeypatch.setattr(incremental, "_local_free_space", spy)
    grid = corridor_rooms()
    opts = MapBuildOptions(safety_offset=0.2, min_obstacle_area=0.5 * 0.1**2)
    edits = [("add", 10, 40, 3, 3), ("remove", 10, 40, 3, 3), ("add", 40, 30, 4, 4)]
    chained(grid, opts, edits, np.random.default_rng(1))
    assert used


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_chained_random_boxes_on_a_generated_map(seed):
    """Random boxes added and removed on a generated map, every update local and checked
    against a full build (the window's exact free space, the patched components)."""
    rng = np.random.default_rng(seed)
    grid = make_grid(
        (
            "random",
            dict(seed=seed, height=70, width=90, n_rects=6, n_discs=4, resolution=0.1),
        )
    )
    opts = MapBuildOptions(safety_offset=0.2)
    m = margin_cells(opts, grid.resolution)
    h, w = grid.shape
    edits = []
    for _ in range(3):
        r = int(rng.integers(2 * m, h - 2 * m - 8))
        c = int(rng.integers(2 * m, w - 2 * m - 8))
        edits += [("add", r, c, 6, 6), ("remove", r, c, 6, 6)]
    chained(grid, opts, edits, rng)


def test_update_components_are_checked():
    grid = corridor_rooms()
    opts = MapBuildOptions(safety_offset=0.2)
    pm = build_polytope_map(grid, opts)
    new, win = apply_edit(grid, ("add", 10, 40, 3, 3))
    up = update_polytope_map(pm, grid, new, opts, win)
    assert up.components is not None and len(up.components) == len(up.polytope_map.polytopes)

    class Wrong:
        polytope_map, kept, changed = up.polytope_map, up.kept, up.changed
        components = up.components[:-1]

    with pytest.raises(InvalidParameterError, match="components"):
        MapIndex(pm).updated(Wrong())
