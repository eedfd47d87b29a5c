"""Tests of polytope_planner.sequence.locate: point location and moving a start or goal onto
the polytope map."""

import math

import numpy as np
import pytest
from sequence_checks import check_sequence, shared, two_squares

from polytope_planner.errors import (
    GoalUnreachableError,
    InvalidPointError,
    NoSequenceError,
    PointTooFarError,
)
from polytope_planner.maps.polytope_map import PolytopeMap
from polytope_planner.sequence import (
    MOVE_GOAL_OTHER_REGION,
    MOVE_GOAL_OUTSIDE,
    MOVE_START_OUTSIDE,
    SequenceIndex,
    SequenceOptions,
    find_sequence,
    find_suitable_zone,
    locate_point,
)
from polytope_planner.sequence.locate import PointLocator, portal_components
from polytope_planner.testing.oracle import grid_map, make_map, sample_points


def _two_regions():
    return make_map(
        [
            [[0, 0], [1, 0], [1, 1], [0, 1]],
            [[1, 0], [2, 0], [2, 1], [1, 1]],
            [[2.5, 0], [3, 0], [3, 1], [2.5, 1]],
        ],
        regions=[0, 0, 1],
    )


def test_locate_point():
    pm = two_squares()
    assert locate_point(pm, (0.5, 0.5)) == 0
    assert locate_point(pm, (1.7, 0.5)) == 1
    assert locate_point(pm, (1.0, 0.5)) in (0, 1)  # the shared edge
    assert locate_point(pm, (1.0 + 1e-12, 0.5)) in (0, 1)
    assert locate_point(pm, (1.0 + 1e-6, 0.5)) == 1  # deepest
    assert locate_point(pm, (3.0, 0.5)) is None
    assert locate_point(pm, (2.0 + 1e-7, 0.5)) is None
    assert locate_point(pm, (2.0 + 1e-7, 0.5), tol=1e-6) == 1
    assert locate_point(PolytopeMap([], []), (0, 0)) is None
    two = make_map(
        [[[0, 0], [1, 0], [1, 1], [0, 1]], [[5, 0], [6, 0], [6, 1], [5, 1]]], regions=[0, 1]
    )
    assert locate_point(two, (5.5, 0.5)) == 1
    assert locate_point(two, (5.5, 0.5), region=0) is None


def test_locate_point_is_find_suitable_zone_and_takes_an_index():
    assert find_suitable_zone is locate_point
    pm = grid_map(4, 3, blocked={(1, 1)})
    index = SequenceIndex(pm)
    rng = np.random.default_rng(0)
    for p in rng.uniform(-0.5, 4.5, size=(200, 2)):
        assert locate_point(pm, p, index=index) == locate_point(pm, p)
        assert locate_point(pm, p, 1e-3, 0, index) == locate_point(pm, p, tol=1e-3, region=0)


@pytest.mark.parametrize(
    "bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0), (1.0,), (1, 2, 3), "ab", None]
)
def test_invalid_points(bad):
    with pytest.raises(InvalidPointError):
        locate_point(two_squares(), bad)
    with pytest.raises(InvalidPointError):
        find_suitable_zone(two_squares(), bad)


def test_deepest_first_and_ties_to_the_lowest_index():
    pm = two_squares()
    loc = PointLocator.build(pm)
    assert loc.containing(np.array([1.0, 0.5]), 1e-9) == [0, 1]
    assert loc.containing(np.array([1.2, 0.5]), 0.5) == [1, 0]
    assert loc.containing(np.array([1.2, 0.5]), 0.5, mask=np.array([True, False])) == [0]
    assert loc.containing(np.array([9.0, 9.0]), 0.5) == []


def test_locator_of_an_empty_map():
    loc = PointLocator.build(PolytopeMap([], []))
    assert loc.n == 0 and loc.locate(np.array([0.0, 0.0])) is None
    assert len(loc.components) == 0


def test_portal_components():
    pm = _two_regions()
    assert portal_components(len(pm), pm.portals).tolist() == [0, 0, 1]
    assert portal_components(3, []).tolist() == [0, 1, 2]


def test_moves_are_reported_and_bounded():
    pm = two_squares()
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
    check_sequence(pm, seq)
    # too far
    with pytest.raises(PointTooFarError, match="max_move"):
        find_sequence(pm, (-2.0, 0.5), (1.5, 0.5))
    with pytest.raises(PointTooFarError, match="goal"):
        find_sequence(pm, (0.5, 0.5), (5.0, 0.5))
    seq = find_sequence(pm, (0.5, 0.5), (5.0, 0.5), SequenceOptions(max_move=math.inf))
    assert math.isclose(seq.goal_move.distance, 3.0, rel_tol=1e-5)
    # a point outside by less than zone_tol (the point-location tolerance) is not moved
    assert find_sequence(pm, (-1e-10, 0.5), (1.5, 0.5)).start_move is None


def test_move_into_a_thin_polytope_gives_its_centre():
    sliver = make_map([[[0, 0], [1, 0], [1, 1e-7], [0, 1e-7]]])
    loc = PointLocator.build(sliver)
    k, used, dist = loc.move_into(np.array([0.5, -1.0]), np.array([True]), 1e-6)
    assert k == 0
    np.testing.assert_allclose(used, loc.centre[0])
    assert math.isclose(dist, math.hypot(*(used - [0.5, -1.0])))


def test_goal_in_other_region():
    pm = _two_regions()
    seq = find_sequence(pm, (0.5, 0.5), (2.75, 0.5))
    assert seq.goal_move.reason == MOVE_GOAL_OTHER_REGION
    assert math.isclose(seq.goal_move.distance, 0.75, rel_tol=1e-5)
    assert seq.indices == (0, 1)
    check_sequence(pm, seq)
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


def test_a_start_between_components_takes_the_goal_s():
    # two squares that touch along x = 1 without a portal: two components
    pm = make_map([[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]])
    pm.portals = []
    pm.__post_init__()
    seq = find_sequence(pm, (1.0, 0.5), (1.5, 0.5))
    assert seq.indices == (1,) and seq.goal_move is None
    seq = find_sequence(pm, (1.0, 0.5), (0.5, 0.5))
    assert seq.indices == (0,) and seq.goal_move is None


# ----------------------------------------------------------------------------- shared maps
def test_tb3_start_in_the_safety_margin_is_moved():
    grid, pm, index = shared("tb3_world")
    rng = np.random.default_rng(11)
    # points of the free grid that no polytope contains: inside the 0.2 m margin
    free = np.argwhere(~grid.occupied)
    cells = free[rng.choice(len(free), 4000, replace=False)]
    pts = grid.cell_to_world(cells.astype(float))
    outside = [p for p in pts if locate_point(pm, p, index=index) is None]
    assert outside, "expected free cells inside the safety margin"
    goal = sample_points(pm, 1, np.random.default_rng(1))[0]
    for p in outside[:10]:
        seq = find_sequence(pm, p, goal, SequenceOptions(max_move=0.5), index=index)
        mv = seq.start_move
        assert mv.reason == MOVE_START_OUTSIDE
        assert 0.0 < mv.distance <= 0.25  # within the offset plus the RDP tolerance
        k = seq.indices[0]
        assert np.all(pm.polytopes[k].A @ mv.used < pm.polytopes[k].b)
        check_sequence(pm, seq, tol=1e-6)
    # a goal in an obstacle and one outside the map
    seq = find_sequence(pm, goal, outside[0], index=index)
    assert seq.goal_move.reason == MOVE_GOAL_OUTSIDE
    with pytest.raises(PointTooFarError):
        find_sequence(pm, goal, (100.0, 100.0), index=index)


def test_small_house_goal_in_an_isolated_region():
    _, pm, index = shared("aws_small_house")
    others = [k for k, p in enumerate(pm.polytopes) if p.region != pm.primary_region]
    assert others, "aws_small_house has isolated regions"
    start = sample_points(pm, 1, np.random.default_rng(0))[0]
    goal = pm.polytopes[others[0]].centroid
    with pytest.raises(GoalUnreachableError):
        find_sequence(pm, start, goal, SequenceOptions(goal_other_region="error"), index=index)
    seq = find_sequence(pm, start, goal, SequenceOptions(max_move=math.inf), index=index)
    assert seq.goal_move.reason == MOVE_GOAL_OTHER_REGION
    assert pm.polytopes[seq.indices[-1]].region == pm.primary_region
    check_sequence(pm, seq, tol=1e-6)
