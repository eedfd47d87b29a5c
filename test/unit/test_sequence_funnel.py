"""Tests of polytope_planner.sequence.funnel: oriented portals and the funnel algorithm."""

import math

import numpy as np
import pytest
from sequence_checks import tjunction_map, two_squares

from polytope_planner.errors import InvalidPointError, NoSequenceError
from polytope_planner.sequence import corridor_shortest_path, funnel, oriented_portals
from polytope_planner.sequence.funnel import polyline_length
from polytope_planner.testing.oracle import grid_map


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


def test_funnel_skips_portals_through_the_apex():
    # the start lies on the first portal: it is crossed there
    pts = funnel((1, 0), (3, 0), [((1, 1), (1, -1)), ((2, 0.5), (2, 0.2))])
    np.testing.assert_allclose(pts, [[1, 0], [2, 0.2], [3, 0]])
    # start equal to goal
    np.testing.assert_allclose(funnel((1, 1), (1, 1), []), [[1, 1], [1, 1]])


def test_corridor_shortest_path_rejects_non_adjacent_polytopes():
    pm = grid_map(3, 1)
    with pytest.raises(NoSequenceError):
        corridor_shortest_path(pm, [0, 2], (0.5, 0.5), (2.5, 0.5))
    with pytest.raises(InvalidPointError):
        corridor_shortest_path(pm, [0, 1], (0.5, math.nan), (1.5, 0.5))


def test_corridor_shortest_path_bends_at_the_portal_end():
    pm = tjunction_map()
    pts, length = corridor_shortest_path(pm, [0, 1, 3], (0.5, 1.5), (2.5, 1.5))
    np.testing.assert_allclose(pts, [[0.5, 1.5], [1, 1], [2, 1], [2.5, 1.5]], atol=1e-12)
    assert math.isclose(length, 2 * math.hypot(0.5, 0.5) + 1.0, rel_tol=1e-12)


def test_oriented_portals_left_and_right():
    pm = two_squares()
    ((left, right),) = oriented_portals(pm, [0, 1])
    # going +x through x = 1: the left end is the upper one
    np.testing.assert_allclose(left, [1, 1])
    np.testing.assert_allclose(right, [1, 0])
    ((left, right),) = oriented_portals(pm, [1, 0], [0])
    np.testing.assert_allclose(left, [1, 0])
    np.testing.assert_allclose(right, [1, 1])
    assert oriented_portals(pm, [0]) == []


def test_polyline_length():
    assert polyline_length(np.zeros((0, 2))) == 0.0
    assert polyline_length(np.array([[1.0, 1.0]])) == 0.0
    assert polyline_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == 6.0
