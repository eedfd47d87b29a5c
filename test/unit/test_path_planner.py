"""The B-spline path stage: corridor geometry, methods, solvers, fall-backs, certificate."""

import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from conftest import SHARED_MAPS, shared_map_path
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Polygon

from polytope_planner.errors import (
    CertificateError,
    InvalidParameterError,
    InvalidPointError,
    SolverUnavailableError,
)
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.path import plan as pp
from polytope_planner.path import problem as op
from polytope_planner.path.bezier_matrix import to_bezier
from polytope_planner.path.bspline import evaluate
from polytope_planner.path.certificate import certify_path
from polytope_planner.path.corridor import ConvexSet, Corridor, build_corridor
from polytope_planner.path.plan import PathOptions, plan_path
from polytope_planner.path.problem import (
    build_problem,
    interval_slots,
    num_control_points,
    solve_problem,
)

GUARANTEED = ("bezier_guarantee", "bspline_guarantee")


# ----------------------------------------------------------------------------- map builders
def sequence(pm, indices, start, goal, polyline=None):
    """A PolytopeSequence-like object (the API of polytope_planner.sequence)."""
    portals = tuple(pm.portal_between(a, b) for a, b in zip(indices[:-1], indices[1:]))
    return SimpleNamespace(
        indices=tuple(indices),
        portals=portals,
        start=np.asarray(start, float),
        goal=np.asarray(goal, float),
        polyline=polyline,
    )


def rung_map(q, seed, width=1.0, step=2.0, turn=0.6):
    """Convex quadrilaterals along a random walk, neighbours sharing full edges."""
    rng = np.random.default_rng(seed)
    c, ang, rungs = np.zeros(2), 0.0, []
    for _ in range(q + 1):
        nrm = np.array([-math.sin(ang), math.cos(ang)])
        w1, w2 = width * rng.uniform(0.5, 1.5, 2)
        rungs.append((c - w2 * nrm, c + w1 * nrm))
        ang += rng.uniform(-turn, turn)
        c = c + step * rng.uniform(0.6, 1.4) * np.array([math.cos(ang), math.sin(ang)])
    polys = [
        Polytope.from_vertices(
            np.array([rungs[i][0], rungs[i + 1][0], rungs[i + 1][1], rungs[i][1]])
        )
        for i in range(q)
    ]
    portals = [Portal(i, i + 1, rungs[i + 1][0], rungs[i + 1][1], 1, 3) for i in range(q - 1)]
    pm = PolytopeMap(polys, portals, params={"safety_offset": 0.2})
    return pm, polys[0].centroid, polys[-1].centroid


def is_convex_ccw(V):
    e = np.roll(V, -1, axis=0) - V
    f = np.roll(e, -1, axis=0)
    return bool(np.all(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0] > 1e-12))


def step_map(ys, xs):
    """Axis-aligned rectangles [xs[k], xs[k+1]] x ys[k]; consecutive y-ranges overlap, so the
    shared segment is in general only part of either edge (T-junctions on both sides)."""
    polys, portals = [], []
    for k, (lo, hi) in enumerate(ys):
        x0, x1 = xs[k], xs[k + 1]
        polys.append(Polytope.from_vertices([(x0, lo), (x1, lo), (x1, hi), (x0, hi)]))
    for k in range(len(ys) - 1):
        lo = max(ys[k][0], ys[k + 1][0])
        hi = min(ys[k][1], ys[k + 1][1])
        x = xs[k + 1]
        portals.append(Portal(k, k + 1, np.array([x, lo]), np.array([x, hi]), 1, 3))
    return PolytopeMap(polys, portals, params={"safety_offset": 0.1})


def wedge_map(L=10.0):
    """A straight corridor where bezier_min is infeasible for d = 2..4: wedge-shaped end
    polytopes make T_1 and T_2 small and ``L`` apart, but bezier_min has a single interval in
    the long middle polytope (its middle control point is near T_1 and near T_2 at once)."""
    S1 = Polytope.from_vertices([(-1, -2), (0, -1), (0, 1), (-1, 2)])
    S2 = Polytope.from_vertices([(0, -1), (L, -1), (L, 1), (0, 1)])
    S3 = Polytope.from_vertices([(L, -1), (L + 1, -2), (L + 1, 2), (L, 1)])
    portals = [
        Portal(0, 1, np.array([0.0, -1.0]), np.array([0.0, 1.0]), 1, 3),
        Portal(1, 2, np.array([L, -1.0]), np.array([L, 1.0]), 1, 3),
    ]
    pm = PolytopeMap([S1, S2, S3], portals)
    return pm, sequence(pm, (0, 1, 2), (-0.5, 0.0), (L + 0.5, 0.0))


def check_path(path, seq, options):
    """What every returned path must satisfy."""
    d = path.degree
    P, Pb = path.control_points, path.bezier_points
    n = P.shape[0]
    assert path.knots.shape == (n + d + 1,)
    assert Pb.shape == ((n - d) * d + 1, 2)
    np.testing.assert_allclose(to_bezier(P, d), Pb, atol=1e-12)
    np.testing.assert_allclose(P[0], seq.start, atol=0)
    np.testing.assert_allclose(P[-1], seq.goal, atol=0)
    np.testing.assert_allclose(path.points[[0, -1]], [seq.start, seq.goal], atol=1e-12)
    gaps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert gaps.max() <= options.sample_spacing * (1 + 1e-6)
    assert path.interval_polytopes.shape == (n - d,)
    assert set(path.interval_polytopes) <= set(seq.indices)
    assert path.certificate is not None and path.certificate.containment_violation <= 1e-9
    assert path.headings.shape == (path.points.shape[0],)
    assert path.poses.shape == (path.points.shape[0], 3)
    assert path.length >= np.linalg.norm(seq.goal - seq.start) - 1e-9
    assert path.length**2 <= path.cost * (1 + 1e-9)  # Cauchy-Schwarz (notes §5)
    assert path.requested_method == options.method
    if path.method != options.method:
        assert path.fallback_reason
    dropped = (options.start_heading is not None and not path.start_heading_honoured) or (
        options.goal_heading is not None and not path.goal_heading_honoured
    )
    assert bool(path.fallback_reason) == (path.method != options.method or dropped)
    for end, want, got, leg in (
        (0, options.start_heading, path.start_heading_honoured, path.start_heading_length),
        (1, options.goal_heading, path.goal_heading_honoured, path.goal_heading_length),
    ):
        if got:  # the certified end tangent is the heading
            v = P[1] - P[0] if end == 0 else P[-1] - P[-2]
            assert abs(math.remainder(math.atan2(v[1], v[0]) - want, 2 * math.pi)) <= 1e-6
            assert leg == pytest.approx(float(np.hypot(v[0], v[1])), rel=1e-12)
            assert path.certificate.heading_error <= 1e-6
            assert "headings" in path.certificate.checks
        else:
            assert math.isnan(leg)
    if options.start_heading is None and options.goal_heading is None:
        assert path.heading_reason is None


# ----------------------------------------------------------------------------- counts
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
    for method in op.METHODS:
        assert num_control_points(method, 4, 1) == 5
        assert interval_slots(method, 4, 1).tolist() == [0]
    with pytest.raises(InvalidParameterError, match="valid methods"):
        num_control_points("bezier", 3, 4)


def test_paper_layout_is_proposition_one():
    for d in range(1, 6):
        for q in range(2, 9):
            kind, index = op.control_layout(d, q)
            assert kind.size == num_control_points("bezier_guarantee", d, q)
            assert (
                op.layout_slots(kind, index, d).tolist()
                == interval_slots("bezier_guarantee", d, q).tolist()
            )
    kind, index = op.control_layout(3, 3, [1, 0, 2])
    assert kind.tolist() == [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0]
    assert op.layout_slots(kind, index, 3).tolist() == [0, 0, 1, 1, 1, 2, 2, 2]
    with pytest.raises(InvalidParameterError, match="non-negative"):
        op.control_layout(3, 3, [1, -1, 0])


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
    problem = build_problem(cor, s, g, d, method, extra=extra[:q])
    assert problem.n == d * (q - 1) + 2 + sum(extra[:q])
    x = problem.x_feasible
    assert problem.max_violation(x) <= 1e-12
    certify_path(problem.bezier_points(x), d, cor, problem.slots, s, g)
    r = solve_problem(problem, "ipm")
    assert r.ok
    certify_path(problem.bezier_points(r.x), d, cor, problem.slots, s, g)


# ----------------------------------------------------------------------------- corridor
def poly(V):
    return Polygon(np.asarray(V))


def check_corridor(pm, cor):
    for k in range(cor.q - 1):
        S, Sn = pm.polytopes[cor.polytope_ids[k]], pm.polytopes[cor.polytope_ids[k + 1]]
        X, T = cor.extended[k], cor.transitions[k]
        assert is_convex_ccw(X.vertices)
        union = shapely.union(poly(S.vertices), poly(Sn.vertices))
        assert poly(X.vertices).difference(union).area < 1e-9  # X_k ⊂ S_k ∪ S_{k+1}
        assert poly(S.vertices).difference(poly(X.vertices)).area < 1e-9  # S_k ⊂ X_k
        np.testing.assert_allclose(X.violation(X.vertices), 0.0, atol=1e-9)
        if cor.tjunction[k]:
            assert T.segment and X is cor.polytopes[k]
        else:
            assert not T.segment and poly(T.vertices).area > 1e-6  # interior
            # (6) T_k = X_k ∩ S_{k+1}, (8) T_k ⊂ X_{k+1}
            sym = poly(T.vertices).symmetric_difference(
                poly(X.vertices).intersection(poly(Sn.vertices))
            )
            assert sym.area < 1e-9
        assert np.all(cor.extended[k + 1].violation(T.vertices) <= 1e-9)
        assert np.all(X.violation(T.vertices) <= 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_corridor_geometry_without_tjunctions(seed):
    pm, _, _ = rung_map(8, seed)
    cor = build_corridor(pm, range(8))
    assert cor.tjunction == (False,) * 7
    check_corridor(pm, cor)
    assert cor.extended[-1] is cor.polytopes[-1]  # X_q = S_q


def test_tjunction_rule():
    # S_1's edge x = 2 (y 0..2) is longer than the shared segment: S_1 ∪ T_1 is not convex,
    # so the fall-back X_1 = S_1, T_1 = portal segment is used
    pm = step_map([(0.0, 2.0), (0.5, 1.5)], [0.0, 2.0, 3.0])
    cor = build_corridor(pm, (0, 1))
    assert cor.tjunction == (True,)
    check_corridor(pm, cor)
    np.testing.assert_allclose(cor.transitions[0].vertices, [[2.0, 0.5], [2.0, 1.5]])
    # reversed: S_1's edge lies inside S_2's edge, so X_1 = hull(S_1 ∪ T_1) is exact
    pm = step_map([(0.5, 1.5), (0.0, 2.0)], [1.0, 2.0, 4.0])
    cor = build_corridor(pm, (0, 1))
    assert cor.tjunction == (False,)
    check_corridor(pm, cor)
    assert poly(cor.extended[0].vertices).equals(Polygon([(1, 0.5), (4, 0.5), (4, 1.5), (1, 1.5)]))


def hull_contains(H, pts, tol=1e-9):
    from polytope_planner.maps.polytope_map import halfspaces_from_vertices

    A, b = halfspaces_from_vertices(H)
    return float((np.asarray(pts) @ A.T - b).max()) <= tol


def test_convex_hull_with_round_off_on_a_vertical_edge():
    """Regression (aws_bookstore): three points on x = -0.35 whose x differ by 1e-16 sort out
    of order along the line; the true end point (-0.35, -2.968) must stay a vertex."""
    from polytope_planner.path.corridor import convex_hull

    pts = [
        [0.23180194846605495, -2.3999999999999995],
        [0.7000000000000011, -1.9318019484660542],
        [-0.34999999999999964, -2.0],
        [-0.34999999999999964, -2.968198051533946],
        [-0.34999999999999976, -1.3933913364835517],
        [0.7000000000000011, -0.9318019484660542],
        [0.5568019484660542, -0.7249999999999996],
        [0.331569509214944, -0.39976756074888975],
    ]
    H = convex_hull(pts)
    assert hull_contains(H, pts) and is_convex_ccw(H)
    assert [-0.34999999999999964, -2.968198051533946] in H.tolist()
    assert len(H) == 7  # (-0.35, -2.0) is on the edge, dropped


@given(
    n=st.integers(3, 12),
    seed=st.integers(0, 2**31),
    jitter=st.sampled_from([0.0, 1e-16, 1e-13, 1e-10]),
)
def test_convex_hull_contains_its_points(n, seed, jitter):
    from polytope_planner.path.corridor import convex_hull

    rng = np.random.default_rng(seed)
    V = rng.uniform(-5, 5, size=(n, 2))
    # add points on edges and copies with round-off: the hard cases
    t = rng.uniform(0, 1, size=(n, 1))
    pts = np.vstack(
        [V, V + t * (np.roll(V, -1, axis=0) - V), V + rng.normal(scale=jitter, size=V.shape)]
    )
    pts[:, 0] = np.where(rng.uniform(size=len(pts)) < 0.3, np.round(pts[:, 0], 1), pts[:, 0])
    H = convex_hull(pts)
    if len(H) < 3:
        return
    assert is_convex_ccw(H)
    assert hull_contains(H, pts, tol=1e-8)


@pytest.mark.parametrize("name", ["aws_bookstore", "willow_2010"])
def test_corridor_invariants_on_every_portal_of_a_real_map(name):
    """S_k ⊂ X_k, T_k ⊂ X_k ∩ S_{k+1} (so T_k ⊂ X_{k+1}), X_k convex, for every directed
    portal of the map."""
    _, pm = real_map(name)
    for p in pm.portals:
        for a, b in ((p.i, p.j), (p.j, p.i)):
            cor = build_corridor(pm, (a, b))
            X, T = cor.extended[0], cor.transitions[0]
            assert X.violation(pm.polytopes[a].vertices).max() <= 1e-9
            assert X.violation(T.vertices).max() <= 1e-9
            assert cor.polytopes[1].violation(T.vertices).max() <= 1e-9
            assert is_convex_ccw(X.vertices)


@pytest.mark.parametrize("offset", [(0.0, 1e5), (-3e4, 7e4)])
@pytest.mark.parametrize("scale", [0.01, 1.0])
def test_small_polygons_far_from_the_origin(offset, scale):
    """Regression (pipeline fuzz test): tolerances relative to the absolute coordinates
    (1e5 m) matched other edges of centimetre-sized polygons and X_k left S_k ∪ S_{k+1}."""
    base, s, g = rung_map(6, 12)
    off = np.array(offset)
    polys = [Polytope.from_vertices(p.vertices * scale + off) for p in base.polytopes]
    portals = [
        Portal(p.i, p.j, p.a * scale + off, p.b * scale + off, p.edge_i, p.edge_j)
        for p in base.portals
    ]
    pm = PolytopeMap(polys, portals)
    cor = build_corridor(pm, range(6))
    assert cor.tjunction == (False,) * 5
    check_corridor(pm, cor)
    seq = sequence(pm, range(6), s * scale + off, g * scale + off)
    for method in op.METHODS:
        opts = PathOptions(degree=3, method=method, sample_spacing=0.05 * scale)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method == method


def test_corridor_rejects_non_neighbours():
    pm, _, _ = rung_map(4, 0)
    with pytest.raises(InvalidParameterError, match="not neighbours"):
        build_corridor(pm, (0, 2))
    with pytest.raises(InvalidParameterError, match="out of range"):
        build_corridor(pm, (0, 9))


# ----------------------------------------------------------------------------- planning
@pytest.mark.parametrize("method", op.METHODS)
@pytest.mark.parametrize("d", [1, 2, 3, 4, 5])
def test_methods_on_a_hand_built_corridor(method, d):
    pm, s, g = rung_map(7, 3)
    seq = sequence(pm, range(7), s, g)
    opts = PathOptions(degree=d, method=method)
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == method
    assert path.control_points.shape[0] == num_control_points(method, d, 7)
    assert math.isnan(path.min_clearance)  # no grid given
    assert "clearance" not in path.certificate.checks


@pytest.mark.parametrize("method", op.METHODS)
def test_tjunction_corridor_all_methods(method):
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cor = build_corridor(pm, seq.indices)
    assert cor.tjunction == (True, False, True)
    for d in (2, 3, 5):
        opts = PathOptions(degree=d, method=method)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method in (method, "bezier_guarantee")


def test_straight_segment_when_start_and_goal_share_a_polytope():
    pm, _, _ = rung_map(3, 1)
    V = pm.polytopes[1].vertices
    s, g = 0.7 * V[0] + 0.3 * V[2], 0.2 * V[1] + 0.8 * V[3]
    for method in op.METHODS:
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
            build_corridor(pm, seq.indices), seq.start, seq.goal, d, "bezier_min"
        )
        # a proof of infeasibility (HiGHS, an active-set method, where it is installed)
        proof = "ipopt" if op.solver_unavailable("highs") else "highs"
        assert solve_problem(problem, proof).infeasible
        opts = PathOptions(degree=d, method="bezier_min")
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method == "bezier_guarantee"
        assert path.fallback_reason.startswith("bezier_min: infeasible")


def test_ipm_backend_on_tjunctions_and_infeasible_problems():
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cor = build_corridor(pm, seq.indices)
    for method in op.METHODS:
        problem = build_problem(cor, seq.start, seq.goal, 3, method)
        assert problem.A_eq.shape[0] > 0  # the T-junction portal lines
        ref, r = solve_problem(problem, "ipopt"), solve_problem(problem, "ipm")
        assert r.ok and problem.cost(r.x) == pytest.approx(problem.cost(ref.x), rel=1e-6)
        assert problem.max_violation(r.x) <= 1e-9
    pm, seq = wedge_map()
    problem = build_problem(build_corridor(pm, seq.indices), seq.start, seq.goal, 3, "bezier_min")
    assert not solve_problem(problem, "ipm").ok
    opts = PathOptions(method="bezier_min", solver="ipm")
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "bezier_guarantee" and path.solver == "ipm"


def failing_solver(*args, **kwargs):
    return op.SolveResult(None, False, "forced failure", False, 0, 0.0, "test")


@pytest.mark.parametrize("method", op.METHODS)
def test_solver_failure_gives_the_algebraic_point(monkeypatch, method):
    monkeypatch.setattr(pp, "solve_problem", failing_solver)
    pm, s, g = rung_map(6, 2)
    seq = sequence(pm, range(6), s, g)
    opts = PathOptions(degree=3, method=method)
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


class WallGrid:
    """A grid stub whose obstacles are everywhere (clearance 0)."""

    resolution = 0.05

    def clearance(self, xy):
        return np.zeros(len(xy))


class OpenGrid(WallGrid):
    def clearance(self, xy):
        return np.full(len(xy), 5.0)


def test_clearance_failure_is_an_error_never_a_path():
    pm, s, g = rung_map(4, 5)
    seq = sequence(pm, range(4), s, g)
    with pytest.raises(CertificateError, match="algebraic feasible point failed too"):
        plan_path(pm, seq, WallGrid())
    path = plan_path(pm, seq, OpenGrid())
    assert path.min_clearance == 5.0 and "clearance" in path.certificate.checks
    assert path.certificate.required_clearance == pytest.approx(0.2 - 0.05)


def test_certificate_catches_bad_paths():
    pm, s, g = rung_map(4, 6)
    seq = sequence(pm, range(4), s, g)
    path = plan_path(pm, seq)
    cor = build_corridor(pm, seq.indices)
    slots = path.interval_slots
    cert, _ = certify_path(path.bezier_points, 3, cor, slots, s, g)
    assert cert.containment_violation <= 1e-9
    bad = path.bezier_points.copy()
    bad[5] += 50.0
    with pytest.raises(CertificateError, match="outside its extended polytope"):
        certify_path(bad, 3, cor, slots, s, g)
    with pytest.raises(CertificateError, match="end points"):
        certify_path(path.bezier_points, 3, cor, slots, s + 1e-6, g)
    # a (wrong) extended polytope larger than S_k ∪ S_{k+1}: the union check still catches it
    big = np.array([[-100.0, -100.0], [100.0, -100.0], [100.0, 100.0], [-100.0, 100.0]])
    A = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    box = ConvexSet(A=A, b=np.full(4, 100.0), vertices=big)
    forged = Corridor(
        cor.polytope_ids, cor.polytopes, (box,) * 4, cor.transitions, cor.tjunction, cor.portals
    )
    with pytest.raises(CertificateError, match="outside polytopes"):
        certify_path(bad, 3, forged, slots, s, g)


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
        opts = PathOptions(degree=d, smoothing=sm)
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


# ----------------------------------------------------------------------------- solvers
@functools.lru_cache(maxsize=None)
def solver_case(method, d):
    pm, s, g = rung_map(6, 11)
    return build_problem(build_corridor(pm, range(6)), s, g, d, method)


def skip_unless_available(solver):
    reason = op.solver_unavailable(solver)
    if reason:
        pytest.skip(reason)


@pytest.mark.parametrize("solver", ["ipm", "highs", "pyomo_ipopt", "pyomo_highs"])
@pytest.mark.parametrize("method", op.METHODS)
@pytest.mark.parametrize("d", [2, 3])
def test_solvers_agree(method, d, solver):
    skip_unless_available(solver)
    problem = solver_case(method, d)
    ref = solve_problem(problem, "ipopt")
    assert ref.ok
    c0 = problem.cost(ref.x)
    assert problem.max_violation(ref.x, tightened=True) <= 1e-8
    r = solve_problem(problem, solver)
    assert r.ok, (solver, r.status)
    assert problem.cost(r.x) == pytest.approx(c0, rel=1e-6), solver
    assert problem.max_violation(r.x) <= 1e-9


@pytest.mark.parametrize(
    "requirement, pattern",
    [
        (("no-such-solver-dist", "no_such_solver_module", "1.0"), "which is not installed"),
        (("numpy", "numpy", "999.0"), "numpy >= 999.0; this environment has numpy"),
    ],
)
def test_a_missing_or_old_optional_solver_is_a_one_line_error(monkeypatch, requirement, pattern):
    monkeypatch.setitem(op.SOLVER_REQUIREMENTS, "highs", (requirement,))
    op.solver_unavailable.cache_clear()
    try:
        with pytest.raises(SolverUnavailableError, match=pattern) as info:
            PathOptions(solver="highs")
        assert "\n" not in str(info.value) and info.value.code == 3
        problem = solver_case("bezier_guarantee", 3)
        with pytest.raises(SolverUnavailableError, match=pattern):
            solve_problem(problem, "highs")
    finally:
        op.solver_unavailable.cache_clear()


@pytest.mark.parametrize("method", op.METHODS)
def test_pyomo_model_equals_the_direct_matrices(method):
    import pyomo.environ as pyo
    from pyomo.repn import generate_standard_repn

    problem = solver_case(method, 3)
    model = op.build_pyomo_model(problem)
    k = problem.n - 2
    index = {id(model.P[i, c]): (i - 1) + c * k for i in range(1, k + 1) for c in (0, 1)}
    N = 2 * k
    # objective: 1/2 x^T Q x + f^T x + const
    repn = generate_standard_repn(model.cost.expr, quadratic=True)
    Q = np.zeros((N, N))
    for (v1, v2), c in zip(repn.quadratic_vars, repn.quadratic_coefs):
        i, j = index[id(v1)], index[id(v2)]
        Q[i, j] += c
        Q[j, i] += c
    f = np.zeros(N)
    for v, c in zip(repn.linear_vars, repn.linear_coefs):
        f[index[id(v)]] += c
    np.testing.assert_allclose(Q, problem.Q.toarray(), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(f, problem.f, rtol=1e-12, atol=1e-9)
    assert float(repn.constant) == pytest.approx(problem.const, rel=1e-12)

    def rows(block):
        M = np.zeros((len(block), N))
        rhs = np.zeros(len(block))
        for r, con in enumerate(block.values()):
            rp = generate_standard_repn(con.body)
            for v, c in zip(rp.linear_vars, rp.linear_coefs):
                M[r, index[id(v)]] += c
            rhs[r] = pyo.value(con.upper) - rp.constant
        return M, rhs

    A_in, b_in = rows(model.inside)
    np.testing.assert_allclose(A_in, problem.A_in.toarray(), atol=1e-12)
    np.testing.assert_allclose(b_in, problem.b_in, atol=1e-9)
    A_eq, b_eq = rows(model.on_line)
    assert A_eq.shape == problem.A_eq.shape
    # the Pyomo model through cyipopt (and HiGHS, where installed) reaches IPOPT's optimum
    ref = solve_problem(problem, "ipopt")
    via_pyomo = solve_problem(problem, "pyomo_ipopt")
    assert via_pyomo.ok
    assert problem.cost(via_pyomo.x) == pytest.approx(problem.cost(ref.x), rel=1e-6)
    if not op.solver_unavailable("highs"):
        res = pyo.SolverFactory("highs").solve(model)
        assert "optimal" in str(res.solver.termination_condition).lower()
        assert pyo.value(model.cost) == pytest.approx(problem.cost(ref.x), rel=1e-6)


# ----------------------------------------------------------------------------- bad input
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


# ----------------------------------------------------------------------------- properties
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


# ----------------------------------------------------------------------------- real maps
@functools.lru_cache(maxsize=None)
def real_map(name):
    from polytope_planner.maps.builder import build_polytope_map
    from polytope_planner.maps.gridmap import load_map_yaml

    grid = load_map_yaml(shared_map_path(name))
    return grid, build_polytope_map(grid)


def queries(pm, count, seed, max_q=25):
    """Deterministic start/goal sequences of the primary region (q <= max_q)."""
    from polytope_planner.sequence import find_sequence

    rng = np.random.default_rng(seed)
    prim = [k for k, p in enumerate(pm.polytopes) if p.region == pm.primary_region]
    area = np.array([pm.polytopes[k].area for k in prim])
    out = []
    for _ in range(200):
        a, b = rng.choice(prim, size=2, p=area / area.sum())
        s = rng.dirichlet(np.ones(len(pm.polytopes[a].vertices))) @ pm.polytopes[a].vertices
        g = rng.dirichlet(np.ones(len(pm.polytopes[b].vertices))) @ pm.polytopes[b].vertices
        seq = find_sequence(pm, s, g)
        if 2 <= seq.q <= max_q:
            out.append(seq)
        if len(out) == count:
            break
    return out


@pytest.mark.parametrize("name", sorted(SHARED_MAPS))
def test_all_methods_on_the_shared_maps(name):
    grid, pm = real_map(name)
    o_p = pm.params["safety_offset"]
    for seq in queries(pm, 2, seed=len(name)):
        for method in op.METHODS:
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
        for method in op.METHODS:
            opts = PathOptions(degree=2 + seed, method=method)
            path = plan_path(pm, seq, grid, opts)
            check_path(path, seq, opts)
            assert path.min_clearance >= pm.params["safety_offset"] - grid.resolution - 1e-9
