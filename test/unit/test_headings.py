"""Start and goal headings: the path leaves along the robot's heading and arrives
along the goal's, the heading constraints keep the problem a feasible convex QP, and a
heading that cannot be honoured is dropped (and said so), never a failed or invalid plan."""

import math

import numpy as np
import pytest
from conftest import SHARED_MAPS
from hypothesis import given
from hypothesis import strategies as st
from path_cases import (
    GUARANTEED,
    check_path,
    failing_solver,
    is_convex_ccw,
    queries,
    real_map,
    rung_map,
    sequence,
)

from polytope_planner.errors import CertificateError, InvalidParameterError
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.options import METHODS
from polytope_planner.path import plan as pp
from polytope_planner.path.certificate import certify_path
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.headings import HEADING_FLOOR, plan_heading_legs
from polytope_planner.path.layout import extra_points_by_length
from polytope_planner.path.plan import PathOptions, plan_path
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import solve_problem, solver_unavailable
from polytope_planner.path.solvers.pyomo_model import build_pyomo_model, qp_from_pyomo


def angle_diff(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def tangent_angle(path, end):
    P = path.control_points
    v = P[1] - P[0] if end == 0 else P[-1] - P[-2]
    return math.atan2(v[1], v[0])


def box(w=10.0, h=10.0):
    return PolytopeMap([Polytope.from_vertices([(0, 0), (w, 0), (w, h), (0, h)])], [])


def arc_headings(path, s_max):
    """Path headings (rad) of the samples within ``s_max`` metres (arc) of the start."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path.points, axis=0), axis=1))])
    return path.headings[s <= s_max]


def max_turn_deg(path):
    """Largest heading change between consecutive path samples (degrees)."""
    d = np.diff(path.headings)
    return float(np.degrees(np.max(np.abs(np.remainder(d + math.pi, 2 * math.pi) - math.pi))))


# ----------------------------------------------------------------------------- the legs
def test_legs_follow_the_room_ahead():
    cor = build_corridor(box(), (0,))
    start, goal = np.array([2.0, 5.0]), np.array([8.0, 5.0])
    # plenty of room: the requested length; the route is ahead, no turn
    leg, none = plan_heading_legs(cor, "bezier_guarantee", start, goal, 0.0, None, 0.25)
    assert none is None
    assert leg.length == 0.25 and leg.run == 0.25 and not leg.away and leg.turn == 0.0
    assert leg.reason is None and leg.room == pytest.approx(8.0, abs=1e-6)
    # 0.3 m to the wall behind: the leg and run share 80 % of it, then the loop
    s2 = np.array([0.3, 5.0])
    leg, _ = plan_heading_legs(cor, "bezier_guarantee", s2, goal, math.pi, None, 0.25)
    assert leg.away and leg.length == pytest.approx(0.8 * 0.3 / 2, rel=1e-6)
    assert leg.turn == pytest.approx(0.5) and "leg 0.12 m instead of 0.25 m" in leg.reason
    # the loop turns toward the route's side
    up, _ = plan_heading_legs(cor, "bezier_guarantee", (5, 5), (9, 9), math.pi, None)
    down, _ = plan_heading_legs(cor, "bezier_guarantee", (5, 5), (9, 1), math.pi, None)
    assert up.normal[1] > 0.99 and down.normal[1] < -0.99
    # a heading into the wall 1 cm ahead: dropped, with the room in the reason
    s3 = np.array([0.01, 5.0])
    leg, _ = plan_heading_legs(cor, "bezier_guarantee", s3, goal, math.pi, None, 0.25)
    assert leg.length is None and "dropped: 0.01 m of room after the start" in leg.reason
    # the goal is the mirror image: arriving along +x needs room *behind* the goal
    _, leg = plan_heading_legs(cor, "bezier_guarantee", start, (9.9, 5.0), None, 0.0, 0.25)
    assert leg.length == pytest.approx(0.25) and not leg.away
    _, leg = plan_heading_legs(cor, "bezier_guarantee", start, (0.05, 5.0), None, 0.0, 0.25)
    assert leg.length is None and "before the goal" in leg.reason
    with pytest.raises(InvalidParameterError, match="finite"):
        plan_heading_legs(cor, "bezier_guarantee", start, goal, math.inf, None)


def test_a_loop_needs_room_sideways():
    """A heading away from the route in a 0.1 m wide corridor has no room to loop."""
    pm = box(10.0, 0.1)
    cor = build_corridor(pm, (0,))
    leg, _ = plan_heading_legs(cor, "bezier_guarantee", (5, 0.05), (9, 0.05), math.pi, None)
    assert leg.length is None and "no room to turn" in leg.reason
    seq = sequence(pm, (0,), (5, 0.05), (9, 0.05))
    opts = PathOptions(start_heading=math.pi)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert not path.start_heading_honoured and "no room to turn" in path.fallback_reason
    assert path.length == pytest.approx(4.0)  # the straight segment, no cusp
    # along the corridor it is honoured
    opts = PathOptions(start_heading=0.0)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.start_heading_honoured and path.heading_reason is None


# ----------------------------------------------------------------------------- feasibility
@given(
    q=st.integers(1, 8),
    seed=st.integers(0, 2**31),
    d=st.integers(1, 5),
    method=st.sampled_from(GUARANTEED),
    hs=st.floats(-math.pi, math.pi),
    hg=st.floats(-math.pi, math.pi),
    length=st.sampled_from((1e-3, 0.05, 0.25, 1.0)),
    intervals=st.sampled_from((None, "length")),
)
def test_kept_headings_keep_a_feasible_point(q, seed, d, method, hs, hg, length, intervals):
    """The algebraic point with the departure points satisfies every row, and passes the
    certificate with the heading check: a kept heading never makes a guarantee method
    infeasible."""
    pm, s, g = rung_map(q, seed)
    if not all(is_convex_ccw(p.vertices) for p in pm.polytopes):
        return
    if q == 1:  # start and goal in the one polytope
        g = 0.3 * s + 0.7 * pm.polytopes[0].vertices[1]
    cor = build_corridor(pm, range(q))
    extra = None
    if intervals and q > 1:
        extra = extra_points_by_length(cor, d, s, g, min_intervals=4 * d)
    legs = plan_heading_legs(cor, method, s, g, hs, hg, length)
    problem = build_problem(cor, s, g, ProblemSpec(d, method, extra=extra, heading_legs=legs))
    x = problem.x_feasible
    assert x is not None
    assert problem.max_violation(x) <= 1e-12
    hs_used, hg_used = problem.honoured_headings
    Pb = problem.bezier_points(x)
    cert, _ = certify_path(
        Pb, d, cor, problem.slots, s, g, start_heading=hs_used, goal_heading=hg_used
    )
    if hs_used is not None or hg_used is not None:
        assert "headings" in cert.checks and cert.heading_error <= 1e-6
    for leg in problem.heading_legs:
        assert leg is not None
        assert leg.length is None or leg.length >= HEADING_FLOOR


@pytest.mark.parametrize("method", METHODS)
def test_headings_are_honoured_when_there_is_room(method):
    pm, s, g = rung_map(6, 9)
    seq = sequence(pm, range(6), s, g)
    for hs, hg in ((0.3, None), (None, -0.4), (0.5, 1.0), (math.pi, 0.0), (2.0, -2.5)):
        opts = PathOptions(degree=3, method=method, start_heading=hs, goal_heading=hg)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        legs = plan_heading_legs(
            build_corridor(pm, seq.indices), path.method, s, g, hs, hg,
            opts.heading_min_length, polyline=None,
        )  # fmt: skip
        for end, want, got, leg in (
            (0, hs, path.start_heading_honoured, legs[0]),
            (1, hg, path.goal_heading_honoured, legs[1]),
        ):
            if want is None:
                assert not got
                continue
            # kept legs are always honoured (the guarantee methods stay feasible)
            assert got == (leg.length is not None), (end, path.fallback_reason)
            if got:
                assert angle_diff(tangent_angle(path, end), want) < 1e-6
                assert angle_diff(path.headings[-end], want) < 1e-6
                length = path.start_heading_length if end == 0 else path.goal_heading_length
                assert length >= leg.length * (1 - 1e-6)
        if (hs, hg) == (0.3, None):  # an easy one: the corridor starts along +x
            assert path.start_heading_honoured and path.method == method


def test_the_path_really_leaves_along_the_heading():
    """Within 0.1 m of the start the path's direction stays within 5 degrees of the heading,
    for every heading and degree; a heading pointing backwards loops (no reversal) and runs
    along the heading first."""
    pm = box()
    seq = sequence(pm, (0,), (2, 5), (8, 5))
    for d in (2, 3, 5):
        for deg in (0, 45, 90, 135, 180, -150):
            h = math.radians(deg)
            opts = PathOptions(degree=d, start_heading=h, sample_spacing=0.01)
            path = plan_path(pm, seq, options=opts)
            check_path(path, seq, opts)
            assert path.start_heading_honoured and path.heading_reason is None
            err = [angle_diff(a, h) for a in arc_headings(path, 0.1)]
            assert max(err) < math.radians(5), (d, deg, max(err))
            assert max_turn_deg(path) < 90, (d, deg)  # 1 cm samples: no cusp
            if abs(deg) > 90:  # backwards: runs along the heading about the leg, loops
                ahead = (path.points - path.points[0]) @ np.array([math.cos(h), math.sin(h)])
                assert ahead.max() >= 0.2, (d, deg, ahead.max())
    # with a millimetre leg the heading is honoured only infinitesimally: the turn starts at
    # once (the reason the default is robot-scale)
    opts = PathOptions(degree=3, start_heading=math.pi / 2, heading_min_length=1e-3)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.start_heading_honoured
    assert max(angle_diff(a, math.pi / 2) for a in arc_headings(path, 0.1)) > math.radians(30)


def test_headings_in_a_single_polytope():
    pm = box(4.0, 3.0)
    seq = sequence(pm, (0,), (0.5, 0.5), (3.5, 0.5))
    opts = PathOptions(degree=3, start_heading=math.pi / 2, goal_heading=-math.pi / 2)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.start_heading_honoured and path.goal_heading_honoured
    assert angle_diff(tangent_angle(path, 0), math.pi / 2) < 1e-6
    assert angle_diff(tangent_angle(path, 1), -math.pi / 2) < 1e-6
    assert path.start_heading_length >= 0.25 and path.goal_heading_length >= 0.25
    assert path.length > 3.0
    with pytest.raises(InvalidParameterError, match="start_heading"):
        PathOptions(start_heading=float("nan"))
    with pytest.raises(InvalidParameterError, match="heading_min_length"):
        PathOptions(heading_min_length=0.0)


# ----------------------------------------------------------------------------- fall-backs
def test_impossible_heading_is_dropped():
    # start on the left wall of a box, heading straight into the wall
    pm = box(4.0, 2.0)
    seq = sequence(pm, (0,), (0.0, 1.0), (3.0, 1.0))
    opts = PathOptions(degree=3, start_heading=math.pi, goal_heading=0.0)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert not path.start_heading_honoured and path.goal_heading_honoured
    assert path.fallback_reason.startswith("start heading 3.142 rad dropped: 0 m of room")
    assert path.heading_reason.startswith(path.fallback_reason)
    assert path.method == "bezier_guarantee"
    # only the start heading, which is dropped: the plain straight segment
    opts = PathOptions(degree=3, start_heading=math.pi)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert not path.start_heading_honoured and path.length == pytest.approx(3.0)


def test_shortened_leg_is_reported_but_not_a_fallback():
    pm = box(4.0, 2.0)
    seq = sequence(pm, (0,), (1.0, 1.0), (3.0, 1.0))
    opts = PathOptions(start_heading=math.pi / 2)  # 1 m of room up: legs of 0.4 m fit
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.start_heading_honoured and path.heading_reason is None
    opts = PathOptions(start_heading=math.pi / 2, heading_min_length=0.5)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.start_heading_honoured and path.fallback_reason is None
    assert "leg 0.4 m instead of 0.5 m" in path.heading_reason
    assert path.start_heading_length >= 0.4 * (1 - 1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_solver_failure_with_headings_drops_them(monkeypatch, method):
    calls = []

    def fail_with_headings(problem, *args, **kwargs):
        calls.append(problem.honoured_headings)
        if any(h is not None for h in problem.honoured_headings):
            return failing_solver()
        return solve_problem(problem, *args, **kwargs)

    monkeypatch.setattr(pp, "solve_problem", fail_with_headings)
    pm, s, g = rung_map(6, 9)
    seq = sequence(pm, range(6), s, g)
    opts = PathOptions(method=method, start_heading=0.3, goal_heading=0.2)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert not path.start_heading_honoured and not path.goal_heading_honoured
    assert "with headings: solver failed (forced failure)" in path.fallback_reason
    assert "the problem with it was not solved" in path.heading_reason
    assert path.method in (method, "bezier_guarantee")
    assert calls[-1] == (None, None)


def test_certificate_checks_the_end_tangents():
    pm, s, g = rung_map(4, 3)
    seq = sequence(pm, range(4), s, g)
    path = plan_path(pm, seq, options=PathOptions(start_heading=0.2, goal_heading=0.1))
    assert path.start_heading_honoured and path.goal_heading_honoured
    cor = build_corridor(pm, seq.indices)
    Pb = path.bezier_points
    args = (Pb, 3, cor, path.interval_slots, s, g)
    cert, _ = certify_path(*args, start_heading=0.2, goal_heading=0.1)
    assert cert.heading_error <= 1e-6
    with pytest.raises(CertificateError, match="start tangent is 0.1 rad from the start heading"):
        certify_path(*args, start_heading=0.3)
    with pytest.raises(CertificateError, match="goal tangent"):
        certify_path(*args, goal_heading=0.1 + 2e-6)
    flat = Pb.copy()
    flat[1] = flat[0]  # a zero leg has no direction
    with pytest.raises(CertificateError, match="leg 0 m"):
        certify_path(flat, 3, cor, path.interval_slots, s, g, start_heading=0.2)


def test_pyomo_model_with_heading_rows_equals_the_direct_matrices():
    pyo = pytest.importorskip("pyomo.environ")
    pm, s, g = rung_map(5, 2)
    cor = build_corridor(pm, range(5))
    legs = plan_heading_legs(cor, "bezier_guarantee", s, g, 2.5, 0.4)
    spec = ProblemSpec(3, "bezier_guarantee", smoothing=0.1, heading_legs=legs)
    problem = build_problem(cor, s, g, spec)
    assert sum(~problem.ineq_tight) >= 4  # leg, run, no turning back, turn
    qp = qp_from_pyomo(build_pyomo_model(problem), problem)
    np.testing.assert_allclose(qp["Q"].toarray(), problem.Q.toarray(), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(qp["f"], problem.f, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(qp["A_in"].toarray(), problem.A_in.toarray(), atol=1e-12)
    np.testing.assert_allclose(qp["b_in"], problem.b_in, atol=1e-9)
    np.testing.assert_allclose(qp["A_eq"].toarray(), problem.A_eq.toarray(), atol=1e-12)
    np.testing.assert_allclose(qp["b_eq"], problem.b_eq, atol=1e-9)
    ref = solve_problem(problem, "ipopt")
    assert ref.ok
    for solver in ("ipm", "highs", "piqp", "pyomo_ipopt"):
        if solver_unavailable(solver):
            continue
        r = solve_problem(problem, solver, time_limit=30.0)  # the first use imports Pyomo
        assert r.ok, (solver, r.status)
        assert problem.cost(r.x) == pytest.approx(problem.cost(ref.x), rel=1e-6), solver
    assert pyo is not None


# ----------------------------------------------------------------------------- shared maps
@pytest.mark.parametrize("name", sorted(SHARED_MAPS))
def test_headings_on_the_shared_maps(name):
    """Random headings on real maps: every path is certified (containment, clearance, end
    tangents); a heading whose legs fit (room to turn) is always honoured; the ones dropped
    say why."""
    grid, pm = real_map(name)
    rng = np.random.default_rng(len(name))
    for seq in queries(pm, 3, seed=len(name) + 7):
        hs, hg = rng.uniform(-math.pi, math.pi, 2)
        opts = PathOptions(start_heading=hs, goal_heading=hg, time_limit=10.0)
        path = plan_path(pm, seq, grid, opts)
        check_path(path, seq, opts)
        assert path.min_clearance >= pm.safety_offset - grid.resolution - 1e-9
        legs = plan_heading_legs(
            build_corridor(pm, seq.indices, seq.portals), "bezier_guarantee", seq.start,
            seq.goal, hs, hg, opts.heading_min_length, opts.margin, seq.polyline,
        )  # fmt: skip
        assert path.start_heading_honoured == (legs[0].length is not None)
        assert path.goal_heading_honoured == (legs[1].length is not None)
        for leg in legs:
            if leg.length is None:
                assert leg.reason in path.fallback_reason
        # headings along the route (the shortest path's own end directions) always fit
        # when the corridor has room: honoured, and the extra length is small
        P = seq.polyline
        along = (
            math.atan2(*(P[1] - P[0])[::-1]),
            math.atan2(*(P[-1] - P[-2])[::-1]),
        )
        opts = PathOptions(start_heading=along[0], goal_heading=along[1], time_limit=10.0)
        path = plan_path(pm, seq, grid, opts)
        check_path(path, seq, opts)
        assert path.start_heading_honoured and path.goal_heading_honoured
        assert path.length <= 1.2 * seq.length


@given(
    q=st.integers(1, 8),
    seed=st.integers(0, 2**31),
    d=st.integers(1, 5),
    method=st.sampled_from(METHODS),
    hs=st.one_of(st.none(), st.floats(-4.0, 4.0)),
    hg=st.one_of(st.none(), st.floats(-4.0, 4.0)),
    length=st.sampled_from((1e-3, 0.1, 0.25, 2.0)),
    solver=st.sampled_from(("ipopt", "ipm")),
)
def test_random_headings_always_give_a_certified_path(q, seed, d, method, hs, hg, length, solver):
    pm, s, g = rung_map(q, seed, turn=1.0)
    if not all(is_convex_ccw(p.vertices) for p in pm.polytopes):
        return
    if q == 1:
        g = 0.3 * s + 0.7 * pm.polytopes[0].vertices[2]
    seq = sequence(pm, range(q), s, g)
    opts = PathOptions(
        degree=d, method=method, start_heading=hs, goal_heading=hg, heading_min_length=length,
        solver=solver, time_limit=10.0,
    )  # fmt: skip
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method != "algebraic", path.fallback_reason
    if method != "bezier_min":  # kept legs never make the guarantee methods fail
        assert path.method == method and "with headings" not in (path.fallback_reason or "")


def test_headings_along_a_short_route_do_not_run_past_the_goal():
    """A 0.4 m route with headings along it: the legs are shortened to the route, and the
    curve goes straight (no smoothing term that keeps the legs' speed and overshoots)."""
    S1 = Polytope.from_vertices([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
    S2 = Polytope.from_vertices([(1.0, 0.0), (3.0, 0.0), (3.0, 1.0), (1.0, 1.0)])
    pm = PolytopeMap([S1, S2], [Portal(0, 1, np.array([1.0, 0.0]), np.array([1.0, 1.0]), 1, 3)])
    seq = sequence(pm, (0, 1), (0.9, 0.5), (1.3, 0.5))
    for method in ("bezier_guarantee", "bspline_guarantee"):
        opts = PathOptions(method=method, start_heading=0.0, goal_heading=0.0)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.start_heading_honoured and path.goal_heading_honoured
        assert path.length <= 0.4 * (1 + 1e-6)
        assert np.all(np.diff(path.points[:, 0]) >= -1e-9)  # never backwards
        assert "of the route" in path.heading_reason  # the legs say why they are shorter
