"""Numerical robustness of the whole pipeline on hand-made hard cases.

Nearly collinear vertices (shallow slanted walls), slivers, free space touching at a point,
huge coordinates (origin at 1e5 m), tiny (1 mm) and coarse (1 m) resolutions. Where a path
exists it must be found and certified; the checks here are independent of the planner.
"""

import numpy as np
import pytest

from polytope_planner.errors import PolytopePlannerError
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.planner import PlannerConfig, PolytopePlanner


def walled(h, w):
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ


def plan_and_check(occ, resolution, origin, start_cells, goal_cells, offset_cells=1.0):
    grid = GridMap(occ, np.zeros_like(occ), resolution, origin)
    config = PlannerConfig.from_dict({"safety_offset": offset_cells * resolution})
    planner = PolytopePlanner(grid, config)
    start = grid.cells_to_world(np.array([start_cells], dtype=float))[0]
    goal = grid.cells_to_world(np.array([goal_cells], dtype=float))[0]
    result = planner.plan(start, goal)
    path = result.path
    scale = max(1.0, float(np.abs(path.points).max()))
    np.testing.assert_allclose(path.points[0], start, atol=1e-9 * scale)
    np.testing.assert_allclose(path.points[-1], goal, atol=1e-9 * scale)
    o_p = planner.pmap.safety_offset
    assert grid.clearance(path.points).min() >= o_p - resolution * (1 + 1e-9)
    assert path.certificate is not None
    return planner, result


def shallow_wall_map(n=200):
    """A long wall with slope 1/97: its contour has many nearly collinear vertices."""
    occ = walled(60, n)
    for x in range(10, n - 10):
        y = 20 + (x - 10) // 97
        occ[y : y + 2, x] = True
    return occ


@pytest.mark.parametrize("resolution", [0.001, 0.05, 1.0])
@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (1e5, -1e5, 0.0), (1e5, 1e5, 0.7)])
def test_nearly_collinear_walls(resolution, origin):
    plan_and_check(shallow_wall_map(), resolution, origin, (5.5, 5.5), (190.5, 50.5))


@pytest.mark.parametrize("resolution", [0.001, 1.0])
def test_sliver_gap_and_point_contact(resolution):
    """Two rooms joined by a 3-cell door, plus obstacles touching at a corner only."""
    occ = walled(40, 60)
    occ[:, 30] = True
    occ[18:21, 30] = False  # the door
    occ[10:15, 10:15] = True
    occ[15:20, 15:20] = True  # touches the first block at one corner
    plan_and_check(occ, resolution, (0.0, 0.0, 0.0), (3.5, 3.5), (55.5, 35.5), 0.5)


def test_free_space_touching_at_a_point_is_not_a_passage():
    """Two free squares that touch only at a corner (diagonal): no path, a typed error."""
    occ = np.ones((20, 20), dtype=bool)
    occ[2:10, 2:10] = False
    occ[10:18, 10:18] = False
    grid = GridMap(occ, np.zeros_like(occ), 0.1, (0.0, 0.0, 0.0))
    planner = PolytopePlanner(grid, PlannerConfig.from_dict({"safety_offset": 0.01}))
    start = grid.cells_to_world(np.array([[5.0, 5.0]]))[0]
    goal = grid.cells_to_world(np.array([[15.0, 15.0]]))[0]
    try:
        result = planner.plan(start, goal)
    except PolytopePlannerError:
        return  # the goal is in another region (or too far to move): a typed error
    # the goal was moved into the start's region (Remark 3): the path stays in that region
    region = planner.pmap.polytopes[result.sequence.indices[0]].region
    assert all(planner.pmap.polytopes[k].region == region for k in result.sequence.indices)
    assert result.sequence.goal_move is not None


def test_huge_origin_tiny_cells_match_origin_zero():
    """The same map at origin 0 and at 1e5 m gives the same path up to round-off."""
    occ = shallow_wall_map(120)
    _, r0 = plan_and_check(occ, 0.001, (0.0, 0.0, 0.0), (5.5, 5.5), (110.5, 50.5))
    _, r1 = plan_and_check(occ, 0.001, (1e5, 1e5, 0.0), (5.5, 5.5), (110.5, 50.5))
    assert r0.sequence.indices == r1.sequence.indices
    assert abs(r0.path.length - r1.path.length) <= 1e-6 * r0.path.length
