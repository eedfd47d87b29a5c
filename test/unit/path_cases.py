"""Shared cases of the path stage's tests: small polytope maps built by hand, real maps,
queries, and the check every returned path must pass."""

import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import shared_map_path

from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.path.bezier_matrix import to_bezier
from polytope_planner.path.solvers import SolveResult

GUARANTEED = ("bezier_guarantee", "bspline_guarantee")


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
    pm = PolytopeMap(polys, portals, safety_offset=0.2)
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
    return PolytopeMap(polys, portals, safety_offset=0.1)


def wedge_map(L=10.0):
    """A straight corridor where bezier_min is infeasible for d = 2..4: wedge-shaped end
    polytopes reach into the long middle one only by small triangles ``L`` apart (the middle
    one, taller than the portals, cannot reach back over them), but bezier_min has a single
    interval in the long middle polytope (its middle control point is near both at once)."""
    S1 = Polytope.from_vertices([(-1, -5), (0, -1), (0, 1), (-1, 5)])
    S2 = Polytope.from_vertices([(0, -1.5), (L, -1.5), (L, 1.5), (0, 1.5)])
    S3 = Polytope.from_vertices([(L, -1), (L + 1, -5), (L + 1, 5), (L, 1)])
    portals = [
        Portal(0, 1, np.array([0.0, -1.0]), np.array([0.0, 1.0]), 1, 3),
        Portal(1, 2, np.array([L, -1.0]), np.array([L, 1.0]), 1, 3),
    ]
    pm = PolytopeMap([S1, S2, S3], portals)
    return pm, sequence(pm, (0, 1, 2), (-0.5, 0.0), (L + 0.5, 0.0))


def fan_map(K=8, depth=1.0):
    """A straight corridor through a fan of ``K`` thin triangles around the apex (0, 0) (as
    around a rounded obstacle corner), between two quadrilaterals; every portal is a full
    edge of both neighbours. The straight line y = -0.1 crosses the fan where it is
    narrowest."""
    A = np.array([0.0, 0.0])
    B = [np.array([-depth + 2 * depth * i / K, -depth]) for i in range(K + 1)]
    polys = [Polytope.from_vertices([(-3.0, -depth), B[0], A, (-3.0, 0.0)])]
    polys += [Polytope.from_vertices([A, B[i], B[i + 1]]) for i in range(K)]
    polys.append(Polytope.from_vertices([B[K], (3.0, -depth), (3.0, 0.0), A]))

    def edge(poly, u, v):
        V = poly.vertices
        for e in range(len(V)):
            w = V[(e + 1) % len(V)]
            if {tuple(V[e]), tuple(w)} == {tuple(u), tuple(v)}:
                return e
        raise ValueError("no such edge")

    portals = [
        Portal(i, i + 1, A, B[i], edge(polys[i], A, B[i]), edge(polys[i + 1], A, B[i]))
        for i in range(K + 1)
    ]
    pm = PolytopeMap(polys, portals, safety_offset=0.1)
    return pm, sequence(pm, range(len(polys)), (-2.5, -0.1), (2.5, -0.1))


def _edge_index(poly, u, v):
    """The edge of ``poly`` from vertex ``u`` to ``v`` (either way round)."""
    V = poly.vertices
    for e in range(len(V)):
        if {tuple(V[e]), tuple(V[(e + 1) % len(V)])} == {tuple(u), tuple(v)}:
            return e
    raise ValueError("no such edge")


def corner_fan_map(K=8, offset=0.2):
    """A left turn around the obstacle corner (0, 0) (the quadrant x > 0, y < 0): up a 1 m
    wide corridor, through a fan of ``K`` thin triangles around the corner (as the exact free
    space rounds it), and right along another; the corridor's shortest polyline turns by
    68 degrees at the apex. Returns ``(pmap, sequence, polyline length)``."""
    from polytope_planner.sequence.funnel import corridor_shortest_path

    A = (0.0, 0.0)
    ang = np.linspace(np.pi, np.pi / 2, K + 1)
    B = [(float(np.cos(a)), float(np.sin(a))) for a in ang]
    B[0], B[-1] = (-1.0, 0.0), (0.0, 1.0)
    polys = [Polytope.from_vertices([(-1.0, -3.0), (0.0, -3.0), A, B[0]])]
    polys += [Polytope.from_vertices([A, B[i + 1], B[i]]) for i in range(K)]
    polys.append(Polytope.from_vertices([A, (3.0, 0.0), (3.0, 1.0), B[K]]))
    edges = [
        (_edge_index(polys[i], A, B[i]), _edge_index(polys[i + 1], A, B[i])) for i in range(K + 1)
    ]
    portals = [Portal(i, i + 1, np.array(A), np.array(B[i]), *edges[i]) for i in range(K + 1)]
    pm = PolytopeMap(polys, portals, safety_offset=offset)
    s, g = (-0.5, -2.5), (2.5, 0.5)
    polyline, length = corridor_shortest_path(pm, range(K + 2), s, g)
    return pm, sequence(pm, range(K + 2), s, g, polyline), length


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
    assert path.length**2 <= path.cost * (1 + 1e-9)  # Cauchy-Schwarz: L^2 <= int |z'|^2 on [0, 1]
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


def failing_solver(*args, **kwargs):
    return SolveResult(None, False, "forced failure", False, 0, 0.0, "test")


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


def pyomo_rows(block, index, n):
    """The rows ``M x <= rhs`` of a Pyomo constraint block (each ``body <= upper``), with
    ``index`` mapping ``id(variable)`` to its column of ``n``."""
    import pyomo.environ as pyo
    from pyomo.repn import generate_standard_repn

    M = np.zeros((len(block), n))
    rhs = np.zeros(len(block))
    for r, con in enumerate(block.values()):
        rp = generate_standard_repn(con.body)
        for v, c in zip(rp.linear_vars, rp.linear_coefs):
            M[r, index[id(v)]] += c
        rhs[r] = pyo.value(con.upper) - rp.constant
    return M, rhs
