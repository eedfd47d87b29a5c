"""No cusps (issue 15, item 3): a path that misses the curvature bound is still the best the
run found, and never keeps a near-reversal (more than 90 degrees of heading change within
0.05 m) where a certified path without one was found; one that stays says so.

The pairs are from ``benchmark/bench_exactness.py --pairs 100 --seed 0 --free-space exact``
on aws_small_house (0.2 m): both corridors pass a fan of thin polytopes whose common apex is
at (-2.2, 0.467), where the path without the bound nearly stops (1.7e6 1/m and 5.2e4 1/m,
166 and 159 degrees within 0.05 m). The heading change is measured by the test itself, on
chords of the curve evaluated by de Boor's algorithm (:func:`test_curvature.dense_turn`).
"""

import math

import numpy as np
import pytest
from conftest import shared_map_path
from test_curvature import dense_turn

from polytope_planner.options import MapBuildOptions, PathOptions
from polytope_planner.path.solvers import resolve_solver
from polytope_planner.planner import PlannerConfig, PolytopePlanner

#: no time limit: the attempts (and so the paths) do not depend on the machine's speed
DETERMINISTIC = dict(time_limit=600.0, curvature_budget=math.inf)
#: a near-reversal: more than this heading change (rad) within 0.05 m
REVERSAL = math.radians(90.0)
#: pair 80: the path without the bound stops at the fan's apex (166 degrees in 0.05 m)
FAN_PAIR = ((-1.09623491, 2.89409293), (-3.70995148, 0.78723004))
#: pair 21: every certified attempt reverses there
FORCED_PAIR = ((-1.53827738, 3.48916707), (-8.90878969, -1.42774655))


@pytest.fixture(scope="module")
def small_house():
    from polytope_planner.maps.gridmap import load_map_yaml

    grid = load_map_yaml(shared_map_path("aws_small_house"))
    opts = MapBuildOptions(safety_offset=0.2, free_space="exact")
    return PolytopePlanner(grid, PlannerConfig(map=opts))


def polyline_length(p):
    p = np.asarray(p, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def test_a_near_reversal_gives_way_to_a_certified_path_without_one(small_house):
    res = small_house.plan(*FAN_PAIR, **DETERMINISTIC)
    path = res.path
    assert path.certificate is not None and path.min_clearance >= 0.2 - 1e-3
    turn = dense_turn(path.control_points, path.degree)
    assert turn < REVERSAL, math.degrees(turn)
    # not a long detour: at most 5 % longer than the corridor's shortest polyline
    assert path.length <= 1.05 * polyline_length(res.sequence.polyline)
    if not path.curvature_ok:
        assert "near-reversal" not in path.curvature_reason
    # the curvature attempts are solved by the default curvature back-end: PIQP where it is
    # installed (it is, in every test environment), else the own IPM
    solvers = {a.solver for a in path.record.curvature_attempts if a.solver is not None}
    assert PathOptions().curvature_solver == "auto"
    assert solvers == {resolve_solver("auto")}


def test_a_near_reversal_that_stays_is_said(small_house):
    res = small_house.plan(*FORCED_PAIR, **DETERMINISTIC)
    path = res.path
    assert path.certificate is not None
    turn = dense_turn(path.control_points, path.degree)
    said = path.curvature_reason is not None and "near-reversal" in path.curvature_reason
    # 1e-3 rad: the sampling of the two measures
    if abs(turn - REVERSAL) > 1e-3:
        assert said == (turn > REVERSAL), (math.degrees(turn), path.curvature_reason)
    if said:
        assert not path.curvature_ok and path.max_curvature * 0.05 > REVERSAL
