"""The path QP: extra control points keep the guarantee methods' feasible point."""

import pytest
from hypothesis import given
from hypothesis import strategies as st
from path_cases import GUARANTEED, is_convex_ccw, rung_map

from polytope_planner.errors import InvalidParameterError
from polytope_planner.path.certificate import certify_path
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import solve_problem


@given(
    q=st.integers(2, 8),
    seed=st.integers(0, 2**31),
    d=st.integers(1, 5),
    extra=st.lists(st.integers(0, 4), min_size=8, max_size=8),
    method=st.sampled_from(GUARANTEED),
)
def test_extra_points_keep_the_guarantee(q, seed, d, extra, method):
    """Any number of extra control points per polytope: the algebraic point stays feasible
    and certified, and the optimum certifies."""
    pm, s, g = rung_map(q, seed)
    if not all(is_convex_ccw(p.vertices) for p in pm.polytopes):
        return
    cor = build_corridor(pm, range(q))
    problem = build_problem(cor, s, g, ProblemSpec(d, method, extra=extra[:q]))
    assert problem.n == d * (q - 1) + 2 + sum(extra[:q])
    x = problem.x_feasible
    assert problem.max_violation(x) <= 1e-12
    certify_path(problem.bezier_points(x), d, cor, problem.slots, s, g)
    r = solve_problem(problem, "ipm")
    assert r.ok
    certify_path(problem.bezier_points(r.x), d, cor, problem.slots, s, g)


def test_the_spec_is_checked():
    with pytest.raises(InvalidParameterError, match="valid values: bezier_guarantee"):
        ProblemSpec(method="bezier")
    with pytest.raises(InvalidParameterError, match="degree"):
        ProblemSpec(degree=6)
    with pytest.raises(InvalidParameterError, match="margin"):
        ProblemSpec(margin=-1.0)
    with pytest.raises(InvalidParameterError, match="pair"):
        ProblemSpec(heading_legs=(None,))
    assert ProblemSpec(extra=[1, 0]).extra == (1, 0)


def test_extra_points_need_a_guarantee_method():
    pm, s, g = rung_map(3, 1)
    cor = build_corridor(pm, range(3))
    with pytest.raises(InvalidParameterError, match="guarantee method"):
        build_problem(cor, s, g, ProblemSpec(method="bezier_min", extra=(1, 0, 0)))
    problem = build_problem(cor, s, g)
    assert set(problem.timings_ms) == {"cost", "constraints", "start_point", "total"}
