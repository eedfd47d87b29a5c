"""Tests of polytope_planner.sequence.find_sequence: the query end to end, its options, its
timings, the index argument, and the corridors of the shared maps against an exact oracle."""

import math
import os

import numpy as np
import pytest
from sequence_checks import check_sequence, shared, two_squares, u_corridor_triangles

from polytope_planner.errors import EmptyMapError, InvalidParameterError, InvalidPointError
from polytope_planner.maps.polytope_map import PolytopeMap
from polytope_planner.sequence import (
    PolytopeSequence,
    SequenceIndex,
    SequenceOptions,
    find_sequence,
)
from polytope_planner.testing.oracle import VisibilityOracle, sample_points


def test_two_squares():
    pm = two_squares()
    seq = find_sequence(pm, (0.5, 0.5), (1.5, 0.25))
    assert isinstance(seq, PolytopeSequence)
    assert seq.indices == (0, 1)
    assert seq.q == 2
    assert seq.start_move is None and seq.goal_move is None
    assert math.isclose(seq.length, math.hypot(1.0, 0.25))
    assert seq.polyline.shape == (2, 2)
    check_sequence(pm, seq)


def test_timings_name_the_steps():
    pm = two_squares()
    seq = find_sequence(pm, (0.5, 0.5), (1.5, 0.25), index=SequenceIndex(pm))
    assert set(seq.timings_ms) == {"index", "locate", "search", "funnel", "total"}
    assert all(v >= 0.0 for v in seq.timings_ms.values())
    steps = sum(v for k, v in seq.timings_ms.items() if k != "total")
    assert steps <= seq.timings_ms["total"] + 1e-9


def test_same_polytope_gives_q1():
    pm = two_squares()
    seq = find_sequence(pm, (0.1, 0.2), (0.9, 0.7))
    assert seq.indices == (0,) and seq.portals == ()
    assert math.isclose(seq.length, math.hypot(0.8, 0.5))
    assert seq.stats["expanded"] == 0
    check_sequence(pm, seq)


def test_the_result_owns_its_points():
    pm = two_squares()
    s, g = np.array([0.5, 0.5]), np.array([1.5, 0.25])
    seq = find_sequence(pm, s, g)
    s[:] = g[:] = 9.0
    np.testing.assert_allclose(seq.start, [0.5, 0.5])
    np.testing.assert_allclose(seq.goal, [1.5, 0.25])


@pytest.mark.parametrize(
    "bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0), (1.0,), (1, 2, 3), "ab", None]
)
def test_invalid_points(bad):
    pm = two_squares()
    with pytest.raises(InvalidPointError):
        find_sequence(pm, bad, (0.5, 0.5))
    with pytest.raises(InvalidPointError):
        find_sequence(pm, (0.5, 0.5), bad)


def test_empty_map():
    with pytest.raises(EmptyMapError):
        find_sequence(PolytopeMap([], []), (0, 0), (1, 1))
    empty = PolytopeMap([], [])
    with pytest.raises(EmptyMapError):
        find_sequence(empty, (0, 0), (1, 1), index=SequenceIndex(empty))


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
        find_sequence(two_squares(), (0.5, 0.5), (1.5, 0.5), {"rule": "midpoint"})


def test_a_given_index_gives_the_same_sequence():
    pm = u_corridor_triangles()
    index = SequenceIndex(pm)
    for rule in ("shortest", "midpoint"):
        opts = SequenceOptions(rule=rule)
        a = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), opts)
        b = find_sequence(pm, (0.5, 2.5), (2.5, 2.5), opts, index=index)
        assert a.indices == b.indices and a.portal_indices == b.portal_indices
        assert a.length == b.length
        np.testing.assert_array_equal(a.polyline, b.polyline)
        assert a.stats == b.stats


def test_npz_round_trip_gives_the_same_sequence(tmp_path):
    pm = u_corridor_triangles()
    path = os.path.join(str(tmp_path), "u.npz")
    pm.save(path)
    again = PolytopeMap.load(path)
    a = find_sequence(pm, (0.5, 2.5), (2.5, 2.5))
    b = find_sequence(again, (0.5, 2.5), (2.5, 2.5))
    assert a.indices == b.indices and math.isclose(a.length, b.length)


# ----------------------------------------------------------------------------- shared maps
@pytest.mark.parametrize(
    "name, n", [("tb3_world", 25), ("aws_small_house", 15), ("aws_bookstore", 10)]
)
def test_shared_maps_match_the_visibility_oracle(name, n):
    _, pm, index = shared(name)
    region = [p.vertices for p in pm.polytopes if p.region == pm.primary_region]
    oracle = VisibilityOracle(region)
    rng = np.random.default_rng(7)
    starts, goals = sample_points(pm, n, rng), sample_points(pm, n, rng)
    for s, g in zip(starts, goals):
        seq = find_sequence(pm, s, g, index=index)
        check_sequence(pm, seq, tol=1e-6)
        assert seq.start_move is None and seq.goal_move is None
        length, _ = oracle.shortest(s, g)
        assert math.isclose(seq.length, length, rel_tol=1e-6), (name, s, g)
        mid = find_sequence(pm, s, g, SequenceOptions(rule="midpoint"), index=index)
        assert mid.length >= seq.length - 1e-9
        assert mid.stats["midpoint_length"] >= mid.length - 1e-9


@pytest.mark.parametrize("name", ["willow_2010", "nav2_planner_bench_100by100_20"])
def test_large_shared_maps_give_valid_corridors(name):
    _, pm, index = shared(name)
    rng = np.random.default_rng(3)
    starts, goals = sample_points(pm, 5, rng), sample_points(pm, 5, rng)
    for s, g in zip(starts, goals):
        seq = find_sequence(pm, s, g, index=index)
        check_sequence(pm, seq, tol=1e-6)
        assert abs(seq.stats["search_gap"]) <= 1e-9 * max(1.0, seq.length)
        mid = find_sequence(pm, s, g, SequenceOptions(rule="midpoint"), index=index)
        assert mid.length >= seq.length - 1e-9
