"""Control point counts and interval slots of the methods (paper Table I, Prop. 1)."""

import pytest

from polytope_planner.errors import InvalidParameterError
from polytope_planner.options import METHODS
from polytope_planner.path.layout import (
    control_layout,
    interval_slots,
    layout_slots,
    num_control_points,
)


def test_table_one_relation():
    """Paper Table I: degree 2, n = 34 <-> nbar = 65 (q = 17); n = 32 <-> nbar = 61 (q = 16)."""
    for q, n, nbar in ((17, 34, 65), (16, 32, 61)):
        assert num_control_points("bezier_guarantee", 2, q) == n
        assert num_control_points("bspline_guarantee", 2, q) == n
        assert (n - 2) * 2 + 1 == nbar


def test_counts_and_interval_assignment():
    assert num_control_points("bezier_min", 3, 4) == 7
    assert interval_slots("bezier_min", 3, 4).tolist() == [0, 1, 2, 3]
    # Prop. 1: interval 1 in X_1, d intervals in each middle X_k, the last one in S_q
    assert num_control_points("bezier_guarantee", 3, 4) == 11
    assert interval_slots("bezier_guarantee", 3, 4).tolist() == [0, 1, 1, 1, 2, 2, 2, 3]
    assert interval_slots("bezier_guarantee", 2, 2).tolist() == [0, 1]
    for method in METHODS:
        assert num_control_points(method, 4, 1) == 5
        assert interval_slots(method, 4, 1).tolist() == [0]
    with pytest.raises(InvalidParameterError, match="valid values"):
        num_control_points("bezier", 3, 4)


def test_paper_layout_is_proposition_one():
    for d in range(1, 6):
        for q in range(2, 9):
            kind, index = control_layout(d, q)
            assert kind.size == num_control_points("bezier_guarantee", d, q)
            assert (
                layout_slots(kind, index, d).tolist()
                == interval_slots("bezier_guarantee", d, q).tolist()
            )
    kind, index = control_layout(3, 3, [1, 0, 2])
    assert kind.tolist() == [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0]
    assert layout_slots(kind, index, 3).tolist() == [0, 0, 1, 1, 1, 2, 2, 2]
    with pytest.raises(InvalidParameterError, match="non-negative"):
        control_layout(3, 3, [1, -1, 0])
