"""Tests of polytope_planner.sequence: point location, moves, exact corridor search, funnel."""

import dataclasses
import math
import os

import numpy as np
import pytest
import shapely
from conftest import shared_map_path
from hypothesis import given
from hypothesis import strategies as st
from sequence_oracle import (
    VisibilityOracle,
    brute_force_best,
    grid_map,
    guillotine_map,
    make_map,
    sample_points,
    triangle_map,
)
from shapely.geometry import LineString, Polygon

from polytope_planner.errors import (
    EmptyMapError,
    GoalUnreachableError,
    InvalidParameterError,
    InvalidPointError,
    NoSequenceError,
    PointTooFarError,
)
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.sequence import (
    MOVE_GOAL_OTHER_REGION,
    MOVE_GOAL_OUTSIDE,
    MOVE_START_OUTSIDE,
    SequenceOptions,
    corridor_shortest_path,
    find_sequence,
    find_suitable_zone,
    funnel,
)

EXACT = SequenceOptions(max_move=0.0)
REL = 1e-7


def _components(pmap):
    from polytope_planner.sequence import _index

    return _index(pmap).comp


def _check_sequence(pmap, seq, tol=1e-7):
    """Structural invariants every returned sequence must satisfy."""
    idx = seq.indices
    assert len(seq.portals) == len(idx) - 1 == len(seq.portal_sides) == len(seq.portal_indices)
    assert len(set(idx)) == len(idx), "a corridor never repeats a polytope"
    assert pmap.polytopes[idx[0]].contains(seq.start, 1e-9)
    assert pmap.polytopes[idx[-1]].contains(seq.goal, 1e-9)
    for k, (port, pi, (left, right)) in enumerate(
        zip(seq.portals, seq.portal_indices, seq.portal_sides)
    ):
        a, b = idx[k], idx[k + 1]
        assert port is pmap.portals[pi]
        assert {port.i, port.j} == {a, b}
        # the portal lies on the edge of S_k that edge_of names
        poly = pmap.polytopes[a]
        e = port.edge_of(a)
        for p in (port.a, port.b):
            assert abs(poly.A[e] @ p - poly.b[e]) < 1e-7
        # left / right as seen leaving S_k through that edge (outward normal A[e])
        n = poly.A[e]
        d = left - right
        assert n[0] * d[1] - n[1] * d[0] > 0.0
    np.testing.assert_allclose(seq.polyline[0], seq.start)
    np.testing.assert_allclose(seq.polyline[-1], seq.goal)
    seg = np.diff(seq.polyline, axis=0)
    assert math.isclose(seq.length, float(np.sum(np.hypot(seg[:, 0], seg[:, 1]))), rel_tol=1e-12)
    corridor = shapely.union_all([Polygon(pmap.polytopes[k].vertices) for k in idx])
    if len(seq.polyline) >= 2 and seq.length > 1e-12:  # GEOS 3.11 misjudges shorter lines
        assert corridor.buffer(tol).covers(LineString(seq.polyline))
    for p in seq.polyline:
        assert corridor.buffer(tol).covers(shapely.Point(p))


# ----------------------------------------------------------------------------- hand-made maps
def _two_squares():
    return make_map([[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]])


def _u_corridor_triangles():
    """A U of unit squares, each split into two triangles: left arm, bottom, right arm."""
    cells = [(0, 0), (0, 1), (0, 2), (1, 0), (2, 0), (2, 1), (2, 2)]
    tris = []
    for i, j in cells:
        a, b, c, d = (i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)
        if (i + j) % 2:
            tris += [[a, b, c], [a, c, d]]
        else:
            tris += [[a, b, d], [b, c, d]]
    return make_map(tris)


def test_two_squares():
    pm = _two_squares()
    seq = find_sequence(pm, (0.5, 0.5), (1.5, 0.25))
    assert seq.indices == (0, 1)
    assert seq.q == 2
    assert seq.start_move is None and seq.goal_move is None
    assert math.isclose(seq.length, math.hypot(1.0, 0.25))
    assert seq.polyline.shape == (2, 2)
    _check_sequence(pm, seq)
    assert set(seq.timings_ms) >= {"locate", "search", "funnel", "total"}


def test_same_polytope_gives_q1():
    pm = _two_squares()
    seq = find_sequence(pm, (0.1, 0.2), (0.9, 0.7))
    assert seq.indices == (0,) and seq.portals == ()
    assert math.isclose(seq.length, math.hypot(0.8, 0.5))
    _check_sequence(pm, seq)


def test_u_corridor_bends_at_the_inner_corners():
    pm = _u_corridor_triangles()
    seq = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), EXACT)
    expect = 2 * math.hypot(0.5, 1.5) + 1.0
    assert math.isclose(seq.length, expect, rel_tol=1e-12)
    np.testing.assert_allclose(seq.polyline, [[0.5, 2.5], [1, 1], [2, 1], [2.5, 2.5]], atol=1e-12)
    _check_sequence(pm, seq)
    best, _, n_routes = brute_force_best(pm, seq.start, seq.goal, seq.indices[0], seq.indices[-1])
    assert n_routes >= 1 and seq.length <= best + 1e-12
    mid = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), SequenceOptions(rule="midpoint"))
    _check_sequence(pm, mid)
    assert mid.stats["midpoint_length"] >= mid.length - 1e-12 >= seq.length - 2e-12


def test_tjunctions_are_crossed():
    """A tall polytope whose right edge carries two portals (a T-junction) and a wall."""
    pm = make_map(
        [
            [[0, 0], [1, 0], [1, 3], [0, 3]],
            [[1, 0], [2, 0], [2, 1], [1, 1]],
            [[1, 2], [2, 2], [2, 3], [1, 3]],
            [[2, 0], [3, 0], [3, 3], [2, 3]],
        ]
    )
    seq = find_sequence(pm, (0.5, 1.5), (2.5, 1.5), EXACT)
    _check_sequence(pm, seq)
    # through the lower or the upper gap, bending at (1, 1) and (2, 1) or at y = 2
    assert math.isclose(seq.length, 2 * math.hypot(0.5, 0.5) + 1.0, rel_tol=1e-12)
    assert seq.indices in ((0, 1, 3), (0, 2, 3))


def test_midpoint_rule_can_choose_a_worse_corridor():
    pm = guillotine_map(np.random.default_rng(28), 14, drop=0.2)
    s, g = pm.polytopes[0].centroid, pm.polytopes[11].centroid
    best = find_sequence(pm, s, g, EXACT)
    mid = find_sequence(pm, s, g, dataclasses.replace(EXACT, rule="midpoint"))
    _check_sequence(pm, best)
    _check_sequence(pm, mid)
    assert mid.rule == "midpoint" and best.rule == "shortest"
    assert mid.length > best.length * 1.03
    bf, _, _ = brute_force_best(pm, s, g, 0, 11)
    assert math.isclose(best.length, bf, rel_tol=1e-12)


def test_funnel_examples():
    # a straight corridor: no corner
    pts = funnel((0, 0), (3, 0), [((1, 1), (1, -1)), ((2, 1), (2, -1))])
    np.testing.assert_allclose(pts, [[0, 0], [3, 0]])
    # a portal whose right end is above the line forces a corner there
    pts = funnel((0, 0), (2, 0), [((1, 2), (1, 0.5))])
    np.testing.assert_allclose(pts, [[0, 0], [1, 0.5], [2, 0]])
    # the same on the left
    pts = funnel((0, 0), (2, 0), [((1, -0.5), (1, -2))])
    np.testing.assert_allclose(pts, [[0, 0], [1, -0.5], [2, 0]])
    # no portal
    np.testing.assert_allclose(funnel((0, 0), (1, 1), []), [[0, 0], [1, 1]])


def test_corridor_shortest_path_rejects_non_adjacent_polytopes():
    pm = grid_map(3, 1)
    with pytest.raises(NoSequenceError):
        corridor_shortest_path(pm, [0, 2], (0.5, 0.5), (2.5, 0.5))


# ----------------------------------------------------------------------------- generated maps
def _compare_on(pm, rng, n_queries, degenerate=False, brute=True):
    comp = _components(pm)
    big = int(np.bincount(comp).argmax())
    ks = [k for k in range(len(pm)) if comp[k] == big]
    oracle = VisibilityOracle([pm.polytopes[k].vertices for k in ks])
    done = 0
    for _ in range(n_queries):
        a, b = rng.choice(ks, 2)
        pts = []
        for k in (a, b):
            v = pm.polytopes[k].vertices
            mode = int(rng.integers(3)) if degenerate else 2
            i = int(rng.integers(len(v)))
            if mode == 0:
                pts.append(v[i].copy())  # on a vertex
            elif mode == 1:
                pts.append(0.5 * (v[i] + v[(i + 1) % len(v)]))  # on an edge
            else:
                w = rng.random(len(v))
                pts.append((w / w.sum()) @ v)
        s, g = pts
        seq = find_sequence(pm, s, g, EXACT)
        _check_sequence(pm, seq)
        length, _ = oracle.shortest(s, g)
        assert math.isclose(seq.length, length, rel_tol=REL, abs_tol=1e-9), (s, g, seq.indices)
        assert abs(seq.stats["search_gap"]) <= 1e-9 * max(1.0, seq.length)
        if brute:
            bf, _, _ = brute_force_best(pm, s, g, seq.indices[0], seq.indices[-1], limit=5000)
            assert seq.length <= bf + 1e-9
        done += 1
    return done


@pytest.mark.parametrize("seed", range(6))
def test_grid_maps_match_brute_force_and_oracle(seed):
    rng = np.random.default_rng(seed)
    blocked = {(i, j) for i in range(6) for j in range(5) if rng.random() < 0.3}
    assert _compare_on(grid_map(6, 5, blocked), rng, 4, degenerate=seed % 2 == 1) == 4


@pytest.mark.parametrize("seed", range(6))
def test_tjunction_maps_match_brute_force_and_oracle(seed):
    rng = np.random.default_rng(100 + seed)
    decimals = 1 if seed % 2 else None
    pm = guillotine_map(rng, int(rng.integers(6, 18)), decimals=decimals)
    assert _compare_on(pm, rng, 4, degenerate=seed % 2 == 1) == 4


@pytest.mark.parametrize("seed", range(6))
def test_triangle_maps_match_brute_force_and_oracle(seed):
    rng = np.random.default_rng(200 + seed)
    pm = triangle_map(rng, int(rng.integers(10, 25)))
    assert _compare_on(pm, rng, 4, degenerate=seed % 2 == 1, brute=seed < 3) == 4


@given(
    blocked=st.sets(st.tuples(st.integers(0, 4), st.integers(0, 3)), max_size=8),
    a=st.tuples(st.floats(0, 5), st.floats(0, 4)),
    b=st.tuples(st.floats(0, 5), st.floats(0, 4)),
)
def test_property_grid_length_is_the_exact_shortest(blocked, a, b):
    pm = grid_map(5, 4, blocked)
    if len(pm) == 0:
        return
    try:
        seq = find_sequence(pm, a, b, SequenceOptions(max_move=10.0))
    except PointTooFarError:
        return
    _check_sequence(pm, seq)
    comp = _components(pm)
    region = [pm.polytopes[k].vertices for k in range(len(pm)) if comp[k] == comp[seq.indices[0]]]
    length, _ = VisibilityOracle(region).shortest(seq.start, seq.goal)
    assert math.isclose(seq.length, length, rel_tol=REL, abs_tol=1e-9)


# ----------------------------------------------------------------------------- point location
def test_find_suitable_zone():
    pm = _two_squares()
    assert find_suitable_zone(pm, (0.5, 0.5)) == 0
    assert find_suitable_zone(pm, (1.7, 0.5)) == 1
    assert find_suitable_zone(pm, (1.0, 0.5)) in (0, 1)  # the shared edge
    assert find_suitable_zone(pm, (1.0 + 1e-12, 0.5)) in (0, 1)
    assert find_suitable_zone(pm, (1.0 + 1e-6, 0.5)) == 1  # deepest
    assert find_suitable_zone(pm, (3.0, 0.5)) is None
    assert find_suitable_zone(pm, (2.0 + 1e-7, 0.5)) is None
    assert find_suitable_zone(pm, (2.0 + 1e-7, 0.5), tol=1e-6) == 1
    assert find_suitable_zone(PolytopeMap([], []), (0, 0)) is None
    two = make_map(
        [[[0, 0], [1, 0], [1, 1], [0, 1]], [[5, 0], [6, 0], [6, 1], [5, 1]]], regions=[0, 1]
    )
    assert find_suitable_zone(two, (5.5, 0.5)) == 1
    assert find_suitable_zone(two, (5.5, 0.5), region=0) is None


@pytest.mark.parametrize(
    "bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0), (1.0,), (1, 2, 3), "ab", None]
)
def test_invalid_points(bad):
    pm = _two_squares()
    with pytest.raises(InvalidPointError):
        find_sequence(pm, bad, (0.5, 0.5))
    with pytest.raises(InvalidPointError):
        find_sequence(pm, (0.5, 0.5), bad)
    with pytest.raises(InvalidPointError):
        find_suitable_zone(pm, bad)


def test_empty_map():
    with pytest.raises(EmptyMapError):
        find_sequence(PolytopeMap([], []), (0, 0), (1, 1))


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"rule": "astar"}, "shortest, midpoint"),
        ({"goal_other_region": "ignore"}, "move, error"),
        ({"max_move": -1.0}, "max_move"),
        ({"max_move": math.nan}, "max_move"),
        ({"max_move": "far"}, "max_move"),
        ({"move_margin": 0.0}, "move_margin"),
        ({"zone_tol": -1e-9}, "zone_tol"),
    ],
)
def test_options_are_validated(kwargs, word):
    with pytest.raises(InvalidParameterError, match=word):
        SequenceOptions(**kwargs)


def test_options_must_be_sequence_options():
    with pytest.raises(InvalidParameterError):
        find_sequence(_two_squares(), (0.5, 0.5), (1.5, 0.5), {"rule": "midpoint"})


def test_moves_are_reported_and_bounded():
    pm = _two_squares()
    # start left of the map: moved onto polytope 0, strictly inside
    seq = find_sequence(pm, (-0.3, 0.5), (1.5, 0.5))
    mv = seq.start_move
    assert mv is not None and mv.reason == MOVE_START_OUTSIDE
    np.testing.assert_allclose(mv.original, [-0.3, 0.5])
    np.testing.assert_allclose(mv.used, [0.0, 0.5], atol=1e-5)
    assert np.all(pm.polytopes[0].A @ mv.used < pm.polytopes[0].b)
    assert math.isclose(mv.distance, float(np.hypot(*(mv.used - mv.original))))
    assert 0.3 < mv.distance < 0.3 + 1e-5
    np.testing.assert_allclose(seq.start, mv.used)
    assert seq.goal_move is None
    # goal above the map
    seq = find_sequence(pm, (0.5, 0.5), (1.5, 1.4))
    assert seq.goal_move.reason == MOVE_GOAL_OUTSIDE
    assert np.all(pm.polytopes[1].A @ seq.goal < pm.polytopes[1].b)
    _check_sequence(pm, seq)
    # too far
    with pytest.raises(PointTooFarError, match="max_move"):
        find_sequence(pm, (-2.0, 0.5), (1.5, 0.5))
    with pytest.raises(PointTooFarError, match="goal"):
        find_sequence(pm, (0.5, 0.5), (5.0, 0.5))
    seq = find_sequence(pm, (0.5, 0.5), (5.0, 0.5), SequenceOptions(max_move=math.inf))
    assert math.isclose(seq.goal_move.distance, 3.0, rel_tol=1e-5)
    # a point outside by less than zone_tol is not moved
    assert find_sequence(pm, (-1e-10, 0.5), (1.5, 0.5)).start_move is None


def test_goal_in_other_region():
    pm = make_map(
        [
            [[0, 0], [1, 0], [1, 1], [0, 1]],
            [[1, 0], [2, 0], [2, 1], [1, 1]],
            [[2.5, 0], [3, 0], [3, 1], [2.5, 1]],
        ],
        regions=[0, 0, 1],
    )
    seq = find_sequence(pm, (0.5, 0.5), (2.75, 0.5))
    assert seq.goal_move.reason == MOVE_GOAL_OTHER_REGION
    assert math.isclose(seq.goal_move.distance, 0.75, rel_tol=1e-5)
    assert seq.indices == (0, 1)
    _check_sequence(pm, seq)
    with pytest.raises(GoalUnreachableError, match="region"):
        find_sequence(pm, (0.5, 0.5), (2.75, 0.5), SequenceOptions(goal_other_region="error"))
    assert issubclass(GoalUnreachableError, NoSequenceError)
    # a start in the isolated region keeps it; the goal moves into that region
    seq = find_sequence(pm, (2.75, 0.5), (1.5, 0.5), SequenceOptions(max_move=2.0))
    assert seq.indices == (2,) and seq.start_move is None
    assert seq.goal_move.reason == MOVE_GOAL_OTHER_REGION
    # a start outside every polytope goes to the primary region, not the nearest one
    seq = find_sequence(pm, (3.2, 0.5), (0.5, 0.5), SequenceOptions(max_move=2.0))
    assert seq.start_move.reason == MOVE_START_OUTSIDE
    assert pm.polytopes[1].contains(seq.start)


def test_index_cache_is_reused_and_refreshed():
    from polytope_planner.sequence import _index

    pm = _two_squares()
    first = _index(pm)
    find_sequence(pm, (0.5, 0.5), (1.5, 0.5))
    assert _index(pm) is first
    pm.polytopes = pm.polytopes + [Polytope.from_vertices([[2, 0], [3, 0], [3, 1], [2, 1]])]
    pm.portals = pm.portals + [Portal(1, 2, np.array([2.0, 0.0]), np.array([2.0, 1.0]), 1, 3)]
    pm.__post_init__()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    assert seq.indices == (0, 1, 2)
    assert _index(pm) is not first


def test_npz_round_trip_gives_the_same_sequence(tmp_path):
    pm = _u_corridor_triangles()
    path = os.path.join(str(tmp_path), "u.npz")
    pm.save(path)
    again = PolytopeMap.load(path)
    a = find_sequence(pm, (0.5, 2.5), (2.5, 2.5))
    b = find_sequence(again, (0.5, 2.5), (2.5, 2.5))
    assert a.indices == b.indices and math.isclose(a.length, b.length)


# ----------------------------------------------------------------------------- shared maps
_BUILT = {}


def _shared(name):
    if name not in _BUILT:
        from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
        from polytope_planner.maps.gridmap import load_map_yaml

        grid = load_map_yaml(shared_map_path(name))
        _BUILT[name] = (grid, build_polytope_map(grid, MapBuildOptions(safety_offset=0.2)))
    return _BUILT[name]


@pytest.mark.parametrize(
    "name, n", [("tb3_world", 25), ("aws_small_house", 15), ("aws_bookstore", 10)]
)
def test_shared_maps_match_the_visibility_oracle(name, n):
    _, pm = _shared(name)
    region = [p.vertices for p in pm.polytopes if p.region == pm.primary_region]
    oracle = VisibilityOracle(region)
    rng = np.random.default_rng(7)
    starts, goals = sample_points(pm, n, rng), sample_points(pm, n, rng)
    for s, g in zip(starts, goals):
        seq = find_sequence(pm, s, g)
        _check_sequence(pm, seq, tol=1e-6)
        assert seq.start_move is None and seq.goal_move is None
        length, _ = oracle.shortest(s, g)
        assert math.isclose(seq.length, length, rel_tol=1e-6), (name, s, g)
        mid = find_sequence(pm, s, g, SequenceOptions(rule="midpoint"))
        assert mid.length >= seq.length - 1e-9
        assert mid.stats["midpoint_length"] >= mid.length - 1e-9


@pytest.mark.parametrize("name", ["willow_2010", "nav2_planner_bench_100by100_20"])
def test_large_shared_maps_give_valid_corridors(name):
    _, pm = _shared(name)
    rng = np.random.default_rng(3)
    starts, goals = sample_points(pm, 5, rng), sample_points(pm, 5, rng)
    for s, g in zip(starts, goals):
        seq = find_sequence(pm, s, g)
        _check_sequence(pm, seq, tol=1e-6)
        assert abs(seq.stats["search_gap"]) <= 1e-9 * max(1.0, seq.length)
        mid = find_sequence(pm, s, g, SequenceOptions(rule="midpoint"))
        assert mid.length >= seq.length - 1e-9


def test_tb3_start_in_the_safety_margin_is_moved():
    grid, pm = _shared("tb3_world")
    rng = np.random.default_rng(11)
    # points of the free grid that no polytope contains: inside the 0.2 m margin
    free = np.argwhere(~grid.occupied)
    cells = free[rng.choice(len(free), 4000, replace=False)]
    pts = grid.cell_to_world(cells.astype(float))
    outside = [p for p in pts if find_suitable_zone(pm, p) is None]
    assert outside, "expected free cells inside the safety margin"
    goal = sample_points(pm, 1, np.random.default_rng(1))[0]
    for p in outside[:10]:
        seq = find_sequence(pm, p, goal, SequenceOptions(max_move=0.5))
        mv = seq.start_move
        assert mv.reason == MOVE_START_OUTSIDE
        assert 0.0 < mv.distance <= 0.25  # within the offset plus the RDP tolerance
        k = seq.indices[0]
        assert np.all(pm.polytopes[k].A @ mv.used < pm.polytopes[k].b)
        _check_sequence(pm, seq, tol=1e-6)
    # a goal in an obstacle and one outside the map
    seq = find_sequence(pm, goal, outside[0])
    assert seq.goal_move.reason == MOVE_GOAL_OUTSIDE
    with pytest.raises(PointTooFarError):
        find_sequence(pm, goal, (100.0, 100.0))


def test_small_house_goal_in_an_isolated_region():
    _, pm = _shared("aws_small_house")
    others = [k for k, p in enumerate(pm.polytopes) if p.region != pm.primary_region]
    assert others, "aws_small_house has isolated regions"
    start = sample_points(pm, 1, np.random.default_rng(0))[0]
    goal = pm.polytopes[others[0]].centroid
    with pytest.raises(GoalUnreachableError):
        find_sequence(pm, start, goal, SequenceOptions(goal_other_region="error"))
    seq = find_sequence(pm, start, goal, SequenceOptions(max_move=math.inf))
    assert seq.goal_move.reason == MOVE_GOAL_OTHER_REGION
    assert pm.polytopes[seq.indices[-1]].region == pm.primary_region
    _check_sequence(pm, seq, tol=1e-6)


def test_prepare_builds_the_cache_once():
    from polytope_planner.sequence import _index, prepare

    pm = _two_squares()
    prepare(pm)
    idx = _index(pm)
    prepare(pm)
    assert _index(pm) is idx
