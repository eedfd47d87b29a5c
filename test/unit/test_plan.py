"""plan_path: the methods, the fall-back policy and its record, bad input, and real maps."""

import math

import numpy as np
import pytest
from conftest import SHARED_MAPS
from hypothesis import given
from hypothesis import strategies as st
from path_cases import (
    GUARANTEED,
    check_path,
    corner_fan_map,
    failing_solver,
    fan_map,
    is_convex_ccw,
    queries,
    real_map,
    rung_map,
    sequence,
    step_map,
    wedge_map,
)

from polytope_planner.errors import InvalidParameterError, InvalidPointError
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
from polytope_planner.options import METHODS
from polytope_planner.path import plan as pp
from polytope_planner.path import solvers
from polytope_planner.path.bspline import evaluate
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.fallback import CERTIFIED, INFEASIBLE, SOLVER_FAILED, FallbackRecord
from polytope_planner.path.layout import num_control_points
from polytope_planner.path.plan import STEPS, PathOptions, attempt_order, plan_path
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import solve_problem


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("d", [1, 2, 3, 4, 5])
def test_methods_on_a_hand_built_corridor(method, d):
    pm, s, g = rung_map(7, 3)
    seq = sequence(pm, range(7), s, g)
    opts = PathOptions(degree=d, method=method, intervals="paper")  # Table I
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == method
    assert path.control_points.shape[0] == num_control_points(method, d, 7)
    assert math.isnan(path.min_clearance)  # no grid given
    assert "clearance" not in path.certificate.checks


@pytest.mark.parametrize("method", METHODS)
def test_tjunction_corridor_all_methods(method):
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cor = build_corridor(pm, seq.indices)
    # S_1 and S_3 cannot reach over their longer edges; S_4 reaches back over portal 3
    assert cor.tjunction == (True, False, False) and cor.toward == (0, 1, 0, -1)
    for d in (2, 3, 5):
        opts = PathOptions(degree=d, method=method)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method in (method, "bezier_guarantee")


def test_straight_segment_when_start_and_goal_share_a_polytope():
    pm, _, _ = rung_map(3, 1)
    V = pm.polytopes[1].vertices
    s, g = 0.7 * V[0] + 0.3 * V[2], 0.2 * V[1] + 0.8 * V[3]
    for method in METHODS:
        for d in (1, 2, 3, 5):
            opts = PathOptions(degree=d, method=method)
            path = plan_path(pm, sequence(pm, (1,), s, g), options=opts)
            assert path.control_points.shape == (d + 1, 2)
            np.testing.assert_allclose(path.control_points, np.linspace(s, g, d + 1), atol=1e-12)
            assert path.length == pytest.approx(np.linalg.norm(g - s), rel=1e-12)
            assert path.cost == pytest.approx(np.linalg.norm(g - s) ** 2, rel=1e-12)
            assert path.method == method and path.interval_polytopes.tolist() == [1]


def test_bezier_min_infeasible_falls_back_to_bezier_guarantee():
    pm, seq = wedge_map()
    for d in (2, 3, 4):
        problem = build_problem(
            build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(d, "bezier_min")
        )
        # a proof of infeasibility (HiGHS, an active-set method, where it is installed)
        proof = "ipopt" if solvers.solver_unavailable("highs") else "highs"
        assert solve_problem(problem, proof).infeasible
        opts = PathOptions(degree=d, method="bezier_min")
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method == "bezier_guarantee"
        assert path.fallback_reason.startswith("bezier_min: infeasible")


@pytest.mark.parametrize("method", METHODS)
def test_solver_failure_gives_the_algebraic_point(monkeypatch, method):
    monkeypatch.setattr(pp, "solve_problem", failing_solver)
    pm, s, g = rung_map(6, 2)
    seq = sequence(pm, range(6), s, g)
    opts = PathOptions(degree=3, method=method, intervals="paper")  # (25)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "algebraic" and "forced failure" in path.fallback_reason
    # (25): d coincident points inside every transition zone
    cor = build_corridor(pm, seq.indices)
    P = path.control_points
    for k, T in enumerate(cor.transitions):
        pts = P[1 + 3 * k : 1 + 3 * (k + 1)]
        assert np.all(T.violation(pts) < 0.0)  # interior


def test_time_limit_gives_the_algebraic_point():
    pm, s, g = rung_map(6, 4)
    seq = sequence(pm, range(6), s, g)
    opts = PathOptions(degree=3, time_limit=1e-9)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "algebraic" and "time limit" in path.fallback_reason


@pytest.mark.parametrize("method", ["bezier_guarantee", "bezier_min"])
def test_the_path_after_a_failed_solve_runs_along_the_shortest_polyline(monkeypatch, method):
    # the algebraic point (25) pulls its points a quarter of the way to the vertex means of
    # the transition zones (here 5 % longer than the polyline); the point with lam = 0 is
    # the polyline itself, stopping at each portal crossing
    monkeypatch.setattr(pp, "solve_problem", failing_solver)
    pm, seq, length = corner_fan_map(8)
    opts = PathOptions(method=method)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "algebraic" and not path.curvature_ok
    assert path.length == pytest.approx(length, rel=1e-6)
    # where the polyline is not given: along the portal midpoints, still certified
    seq.polyline = None
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "algebraic" and path.length > length


def test_headings_follow_the_tangent():
    pm, s, g = rung_map(6, 7)
    path = plan_path(pm, sequence(pm, range(6), s, g), options=PathOptions(sample_spacing=0.02))
    t = np.linspace(0, 1, 2001)
    v = evaluate(path.control_points, 3, t, der=1)
    # nearest dense sample of every path point, its derivative direction
    z = evaluate(path.control_points, 3, t)
    k = np.argmin(np.linalg.norm(z[None, :, :] - path.points[:, None, :], axis=2), axis=1)
    ref = np.arctan2(v[k, 1], v[k, 0])
    err = np.abs(np.angle(np.exp(1j * (path.headings - ref))))
    assert err.max() < 0.05


@pytest.mark.parametrize("d", [2, 3, 5])
def test_smoothing_trades_a_little_length_for_curvature(d):
    from polytope_planner.path.bspline import smoothness_matrix

    pm, s, g = rung_map(8, 3, turn=1.0)
    seq = sequence(pm, range(8), s, g)
    out = {}
    for sm in (0.0, 0.1, 0.5):
        opts = PathOptions(degree=d, smoothing=sm, weighting="uniform")  # cost = objective
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        P = path.control_points
        H2 = smoothness_matrix(P.shape[0], d)
        out[sm] = (path.cost, float(np.einsum("ic,ij,jc->", P, H2, P)))
    # the pure int |z'|^2 optimum has the least cost; more smoothing, less int |z''|^2
    assert out[0.0][0] <= out[0.1][0] * (1 + 1e-7) <= out[0.5][0] * (1 + 1e-7)
    assert out[0.5][1] <= out[0.1][1] * (1 + 1e-7) <= out[0.0][1] * (1 + 1e-7)
    assert out[0.5][1] < out[0.0][1]
    # a straight segment is smooth already
    pm1 = PolytopeMap([Polytope.from_vertices([[0, 0], [4, 0], [4, 2], [0, 2]])], [])
    seq1 = sequence(pm1, (0,), (0.5, 1.0), (3.5, 1.0))
    path = plan_path(pm1, seq1, options=PathOptions(degree=d, smoothing=0.5))
    assert path.length == pytest.approx(3.0, rel=1e-12)


def test_bad_options_are_rejected():
    for kwargs, pattern in (
        (dict(degree=0), "degree"),
        (dict(degree=9), "degree"),
        (dict(method="fastest"), "valid values: bezier_guarantee, bezier_min"),
        (dict(solver="gurobi"), "valid values: ipopt"),
        (dict(sample_spacing=0.0), "sample_spacing"),
        (dict(sample_spacing=float("nan")), "sample_spacing"),
        (dict(time_limit=-1.0), "time_limit"),
        (dict(margin=1.0), "margin"),
        (dict(intervals="many"), "valid values: paper, length"),
        (dict(smoothing=-0.1), "smoothing"),
        (dict(smoothing=float("inf")), "smoothing"),
        (dict(heading_min_length=-1.0), "heading_min_length"),
    ):
        with pytest.raises(InvalidParameterError, match=pattern):
            PathOptions(**kwargs)


def test_bad_points_are_rejected():
    pm, s, g = rung_map(3, 8)
    with pytest.raises(InvalidPointError, match="coincide"):
        plan_path(pm, sequence(pm, (0, 1, 2), s, s))
    with pytest.raises(InvalidPointError, match="finite"):
        plan_path(pm, sequence(pm, (0, 1, 2), (np.nan, 0.0), g))
    with pytest.raises(InvalidPointError, match="finite"):
        plan_path(pm, sequence(pm, (0, 1, 2), s, (1.0, np.inf)))
    with pytest.raises(InvalidPointError, match="outside its polytope"):
        plan_path(pm, sequence(pm, (0, 1, 2), g, s))
    with pytest.raises(InvalidParameterError, match="PathOptions"):
        plan_path(pm, sequence(pm, (0, 1, 2), s, g), options={"degree": 3})
    with pytest.raises(InvalidParameterError, match="empty"):
        plan_path(pm, sequence(pm, (), s, g))


@given(
    q=st.integers(2, 12),
    seed=st.integers(0, 2**31),
    d=st.integers(1, 5),
    method=st.sampled_from(GUARANTEED),
    turn=st.floats(0.0, 1.2),
    intervals=st.sampled_from(("paper", "length")),
)
def test_guarantee_methods_are_never_infeasible(q, seed, d, method, turn, intervals):
    pm, s, g = rung_map(q, seed, turn=turn)
    if not all(is_convex_ccw(p.vertices) for p in pm.polytopes):
        return  # the random walk folded a quadrilateral: not a polytope map
    seq = sequence(pm, range(q), s, g)
    opts = PathOptions(degree=d, method=method, intervals=intervals)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == method, path.fallback_reason


@given(
    data=st.lists(
        st.tuples(st.floats(0.0, 2.0), st.floats(0.3, 3.0), st.floats(0.3, 3.0)),
        min_size=2,
        max_size=7,
    ),
    d=st.integers(1, 5),
    method=st.sampled_from(GUARANTEED),
    intervals=st.sampled_from(("paper", "length")),
)
def test_guarantee_methods_with_tjunctions(data, d, method, intervals):
    """Rectangles with overlapping y-ranges: T-junctions on either side of every portal."""
    ys, xs, lo_prev, hi_prev = [], [0.0], None, None
    for lo, height, width in data:
        if lo_prev is not None:  # overlap the previous range by at least 0.2
            lo = min(max(lo, lo_prev - height + 0.2), hi_prev - 0.2)
        ys.append((lo, lo + height))
        xs.append(xs[-1] + width)
        lo_prev, hi_prev = ys[-1]
    pm = step_map(ys, xs)
    q = len(ys)
    s = (0.5 * xs[1], 0.5 * sum(ys[0]))
    g = (0.5 * (xs[-2] + xs[-1]), 0.5 * sum(ys[-1]))
    seq = sequence(pm, range(q), s, g)
    opts = PathOptions(degree=d, method=method, intervals=intervals)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == method, path.fallback_reason


@pytest.mark.parametrize("name", sorted(SHARED_MAPS))
def test_all_methods_on_the_shared_maps(name):
    grid, pm = real_map(name)
    o_p = pm.safety_offset
    for seq in queries(pm, 2, seed=len(name)):
        for method in METHODS:
            for d in (2, 3, 4, 5):
                opts = PathOptions(degree=d, method=method)
                path = plan_path(pm, seq, grid, opts)
                check_path(path, seq, opts)
                assert path.method in (method, "bezier_guarantee")
                assert path.min_clearance >= o_p - grid.resolution - 1e-9
                assert path.length >= seq.length * (1 - 1e-9)  # seq.length is the shortest
                assert path.length <= 1.5 * seq.length
        opts = PathOptions(intervals="length")
        path = plan_path(pm, seq, grid, opts)
        check_path(path, seq, opts)
        assert path.method == "bezier_guarantee"
        assert path.control_points.shape[0] >= num_control_points("bezier_guarantee", 3, seq.q)
        assert seq.length * (1 - 1e-9) <= path.length <= 1.2 * seq.length


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_maps(seed):
    from polytope_planner.maps.builder import build_polytope_map
    from polytope_planner.maps.mapgen import demo_map, random_map

    grid = demo_map() if seed == 0 else random_map(seed)
    pm = build_polytope_map(grid)
    for seq in queries(pm, 2, seed=seed + 100):
        for method in METHODS:
            opts = PathOptions(degree=2 + seed, method=method)
            path = plan_path(pm, seq, grid, opts)
            check_path(path, seq, opts)
            assert path.min_clearance >= pm.safety_offset - grid.resolution - 1e-9


# ----------------------------------------------------------------------------- the record
def test_the_record_lists_the_attempts_in_order():
    pm, seq = wedge_map()
    opts = PathOptions(degree=3, method="bezier_min", start_heading=0.0)
    assert attempt_order(opts) == [
        ("bezier_min", (0.0, None)),
        ("bezier_guarantee", (0.0, None)),
        ("bezier_guarantee", (None, None)),
    ]
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    rec = path.record
    assert isinstance(rec, FallbackRecord) and rec.method == path.method == "bezier_guarantee"
    assert [(a.method, a.headings, a.outcome) for a in rec.attempts] == [
        ("bezier_min", True, INFEASIBLE),
        ("bezier_guarantee", True, CERTIFIED),
    ]
    assert rec.certified is rec.attempts[-1] and rec.solver == path.solver == "ipopt"
    assert path.fallback_reason == rec.attempts[0].text()
    assert path.fallback_reason.startswith("bezier_min with headings: infeasible")
    assert [h.honoured for h in rec.headings] == [True]
    assert path.solver_status == rec.attempts[-1].status
    assert tuple(path.timings_ms) == STEPS and all(v >= 0 for v in path.timings_ms.values())


def test_the_record_of_the_algebraic_point(monkeypatch):
    monkeypatch.setattr(pp, "solve_problem", failing_solver)
    pm, s, g = rung_map(4, 2)
    seq = sequence(pm, range(4), s, g)
    path = plan_path(pm, seq, options=PathOptions(goal_heading=0.5))
    rec = path.record
    assert rec.method == path.method == "algebraic" and rec.certified is None
    assert [a.outcome for a in rec.attempts] == [SOLVER_FAILED, SOLVER_FAILED]
    assert [a.headings for a in rec.attempts] == [True, False]
    assert path.solver == "none" and path.solver_status == "forced failure"
    assert [(h.end, h.honoured) for h in rec.headings] == [("goal", False)]
    assert path.heading_reason == rec.headings[0].text()
    assert "the problem with it was not solved" in path.heading_reason
    assert path.fallback_reason == "; ".join(
        [a.text() for a in rec.attempts] + [path.heading_reason]
    )


def test_a_heading_without_room_skips_its_attempt():
    pm = PolytopeMap([Polytope.from_vertices([(0, 0), (10, 0), (10, 10), (0, 10)])], [])
    seq = sequence(pm, (0,), (0.0, 5.0), (9.0, 5.0))  # on the boundary, heading outward
    path = plan_path(pm, seq, options=PathOptions(start_heading=math.pi))
    assert [(a.method, a.headings) for a in path.record.attempts] == [("bezier_guarantee", False)]
    assert not path.start_heading_honoured and "dropped" in path.fallback_reason


def test_route_weights_keep_the_curve_on_the_short_way_through_a_fan():
    pm, seq = fan_map()
    got = {}
    for w in ("uniform", "route"):
        opts = PathOptions(weighting=w, max_curvature=float("inf"))
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        got[w] = path
    # the straight line is 5 m long; uniform weights spread the intervals of the fan's
    # transition zones by going down where the triangles are wider
    assert got["uniform"].length > 5.25 and got["uniform"].points[:, 1].min() < -0.8
    assert got["route"].length < 5.15 and got["route"].points[:, 1].min() > -0.6
    # the reported cost is the unweighted int |z'|^2 for both
    from polytope_planner.path.bspline import cost_matrix

    for path in got.values():
        P = path.control_points - path.control_points[0]
        H = cost_matrix(P.shape[0], path.degree)
        assert path.cost == pytest.approx(float(np.einsum("ic,ij,jc->", P, H, P)), rel=1e-9)
