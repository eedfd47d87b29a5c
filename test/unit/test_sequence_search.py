"""Tests of polytope_planner.sequence.search: the exact corridor search and the midpoint rule,
against brute force over routes and an exact visibility-graph oracle."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from sequence_checks import (
    EXACT,
    REL,
    check_sequence,
    components,
    tjunction_map,
    u_corridor_triangles,
)

from polytope_planner.errors import PointTooFarError
from polytope_planner.sequence import SequenceIndex, SequenceOptions, find_sequence
from polytope_planner.sequence.search import (
    _h_value,
    remove_loops,
    search_corridor,
    search_midpoint,
    search_shortest,
)
from polytope_planner.testing.oracle import (
    VisibilityOracle,
    brute_force_best,
    grid_map,
    guillotine_map,
    triangle_map,
)


def test_u_corridor_bends_at_the_inner_corners():
    pm = u_corridor_triangles()
    seq = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), EXACT)
    expect = 2 * math.hypot(0.5, 1.5) + 1.0
    assert math.isclose(seq.length, expect, rel_tol=1e-12)
    np.testing.assert_allclose(seq.polyline, [[0.5, 2.5], [1, 1], [2, 1], [2.5, 2.5]], atol=1e-12)
    check_sequence(pm, seq)
    best, _, n_routes = brute_force_best(pm, seq.start, seq.goal, seq.indices[0], seq.indices[-1])
    assert n_routes >= 1 and seq.length <= best + 1e-12
    mid = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), SequenceOptions(rule="midpoint"))
    check_sequence(pm, mid)
    assert mid.stats["midpoint_length"] >= mid.length - 1e-12 >= seq.length - 2e-12


def test_tjunctions_are_crossed():
    pm = tjunction_map()
    seq = find_sequence(pm, (0.5, 1.5), (2.5, 1.5), EXACT)
    check_sequence(pm, seq)
    # through the lower or the upper gap, bending at (1, 1) and (2, 1) or at y = 2
    assert math.isclose(seq.length, 2 * math.hypot(0.5, 0.5) + 1.0, rel_tol=1e-12)
    assert seq.indices in ((0, 1, 3), (0, 2, 3))


def test_midpoint_rule_can_choose_a_worse_corridor():
    pm = guillotine_map(np.random.default_rng(28), 14, drop=0.2)
    s, g = pm.polytopes[0].centroid, pm.polytopes[11].centroid
    best = find_sequence(pm, s, g, EXACT)
    mid = find_sequence(pm, s, g, dataclasses.replace(EXACT, rule="midpoint"))
    check_sequence(pm, best)
    check_sequence(pm, mid)
    assert mid.rule == "midpoint" and best.rule == "shortest"
    assert mid.length > best.length * 1.03
    bf, _, _ = brute_force_best(pm, s, g, 0, 11)
    assert math.isclose(best.length, bf, rel_tol=1e-12)


def test_search_results_and_stats():
    pm = tjunction_map()
    mesh = SequenceIndex(pm).mesh
    s, g = np.array([0.5, 1.5]), np.array([2.5, 1.5])
    exact = search_shortest(mesh, s, g, [0], [3])
    assert exact.chain[0] == (0, -1) and exact.chain[-1][0] == 3
    assert math.isclose(exact.cost, 2 * math.hypot(0.5, 0.5) + 1.0, rel_tol=1e-12)
    assert exact.stats["generated"] >= exact.stats["expanded"] > 0
    mid = search_midpoint(mesh, s, g, [0], [3])
    assert mid.chain[0] == (0, -1) and mid.chain[-1][0] == 3
    assert mid.cost >= exact.cost
    # no route between polytopes of a map without portals
    lone = grid_map(3, 1, blocked={(1, 0)})
    none = search_shortest(
        SequenceIndex(lone).mesh, np.array([0.5, 0.5]), np.array([2.5, 0.5]), [0], [1]
    )
    assert none.chain is None and none.cost == math.inf


def test_search_corridor_of_one_polytope():
    pm = tjunction_map()
    mesh = SequenceIndex(pm).mesh
    found = search_corridor(mesh, np.array([0.5, 0.5]), np.array([0.5, 2.5]), [0], [0], "shortest")
    assert found.chain == [(0, -1)] and math.isclose(found.cost, 2.0)
    assert found.stats == {"expanded": 0, "generated": 0}


def test_remove_loops():
    assert remove_loops([(0, -1), (1, 4), (2, 5), (1, 5), (3, 6)]) == [(0, -1), (1, 4), (3, 6)]
    assert remove_loops([(0, -1), (1, 2), (0, 2), (1, 2), (2, 3)]) == [(0, -1), (1, 2), (2, 3)]
    assert remove_loops([(4, -1)]) == [(4, -1)]


_coord = st.floats(-3, 3, allow_nan=False)


@given(
    r=st.tuples(_coord, _coord),
    a=st.tuples(_coord, _coord),
    b=st.tuples(_coord, _coord),
    t=st.tuples(_coord, _coord),
)
@example(r=(0.0, 1.0), a=(0.0, 0.0), b=(0.0, 2.0), t=(0.0, 1.0))  # all on one line
@example(r=(0.0, -1.0), a=(0.0, 0.0), b=(0.0, 2.0), t=(0.0, 3.0))
@example(r=(0.0, 3.0), a=(0.0, 0.0), b=(0.0, 2.0), t=(0.0, 4.0))
def test_heuristic_is_the_minimum_over_the_interval(r, a, b, t):
    """``_h_value`` is min over p in [a, b] of |r p| + |p t| (never above any sample)."""
    h = _h_value(r[0], r[1], a[0], a[1], b[0], b[1], t[0], t[1])
    s = np.linspace(0.0, 1.0, 401)[:, None]
    p = np.asarray(a) + s * (np.asarray(b) - np.asarray(a))
    sampled = np.hypot(*(p - r).T) + np.hypot(*(p - t).T)
    assert h <= sampled.min() + 1e-9
    assert h >= math.hypot(t[0] - r[0], t[1] - r[1]) - 1e-9
    # the sampled minimum is within the sampling step of the exact one
    seg = math.hypot(b[0] - a[0], b[1] - a[1])
    assert sampled.min() <= h + 2.0 * seg / 400 + 1e-9


# ----------------------------------------------------------------------------- generated maps
def _compare_on(pm, rng, n_queries, degenerate=False, brute=True):
    comp = components(pm)
    big = int(np.bincount(comp).argmax())
    ks = [k for k in range(len(pm)) if comp[k] == big]
    oracle = VisibilityOracle([pm.polytopes[k].vertices for k in ks])
    index = SequenceIndex(pm)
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
        seq = find_sequence(pm, s, g, EXACT, index=index)
        check_sequence(pm, seq)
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
    check_sequence(pm, seq)
    comp = components(pm)
    region = [pm.polytopes[k].vertices for k in range(len(pm)) if comp[k] == comp[seq.indices[0]]]
    length, _ = VisibilityOracle(region).shortest(seq.start, seq.goal)
    assert math.isclose(seq.length, length, rel_tol=REL, abs_tol=1e-9)
