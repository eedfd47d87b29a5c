"""Tests of the exact search's portal-graph lower bounds (polytope_planner.sequence.search:
``_EdgeTable.lower_bounds``, used after ``_BOUNDS_AFTER`` expansions): they never exceed the
length still to go along a shortest path, and the search with them finds the same corridor
and length as without them (and as the exact visibility-graph oracle)."""

import math

import numpy as np
import pytest
from sequence_checks import EXACT, REL, check_sequence, components, shared
from shapely.geometry import LineString, Point

from polytope_planner.sequence import SequenceIndex, find_sequence
from polytope_planner.sequence import search as search_mod
from polytope_planner.sequence.search import _edge_table, _segments_distance
from polytope_planner.testing.oracle import (
    VisibilityOracle,
    guillotine_map,
    sample_points,
    triangle_map,
)


def _with_switch(monkeypatch, after):
    """Bounds after ``after`` expansions, from a mesh's first long search on."""
    monkeypatch.setattr(search_mod, "_BOUNDS_AFTER", after)
    monkeypatch.setattr(search_mod, "_BOUNDS_FROM", 1)


def test_segments_distance_against_sampling():
    rng = np.random.default_rng(5)
    segs = rng.uniform(-2.0, 2.0, size=(200, 8))
    d = _segments_distance(*segs.T)
    t = np.linspace(0.0, 1.0, 201)
    for row, got in zip(segs, d):
        a, b, c, e = row[0:2], row[2:4], row[4:6], row[6:8]
        p = a + t[:, None] * (b - a)
        q = c + t[:, None] * (e - c)
        sampled = np.min(np.hypot(*(p[:, None, :] - q[None, :, :]).transpose(2, 0, 1)))
        exact = LineString([a, b]).distance(LineString([c, e]))
        assert math.isclose(got, exact, abs_tol=1e-12)
        assert got <= sampled + 1e-12


@pytest.mark.parametrize("name", ["willow_2010"])
def test_bounds_never_exceed_the_length_to_go(name):
    _, pm, index = shared(name)
    mesh = index.mesh
    table = _edge_table(mesh)
    first = mesh.first
    rng = np.random.default_rng(11)
    starts, goals = sample_points(pm, 6, rng), sample_points(pm, 6, rng)
    checked = 0
    for s, g in zip(starts, goals):
        seq = find_sequence(pm, s, g, index=index)
        goal_poly = seq.indices[-1]
        bounds = table.lower_bounds({goal_poly}, float(seq.goal[0]), float(seq.goal[1]))
        view = mesh.polys[goal_poly]
        assert all(
            bounds[first[goal_poly] + j] == 0.0 for j in range(len(view[3])) if view[3][j] >= 0
        )
        line = LineString(seq.polyline)
        for k in range(1, seq.q - 1):
            P, pid = seq.indices[k], seq.portal_indices[k - 1]
            portal = seq.portals[k - 1]
            cross = line.intersection(LineString([portal.a, portal.b]))
            pts = [cross] if isinstance(cross, Point) else list(getattr(cross, "geoms", []))
            pts = [p for p in pts if isinstance(p, Point)]
            if not pts:
                continue  # the polyline runs along the portal
            to_go = line.length - max(line.project(p) for p in pts)
            view = mesh.polys[P]
            m = len(view[0])
            near = []
            for j in range(m):
                if view[4][j] != pid:
                    continue
                j1 = (j + 1) % m
                seg = LineString([(view[0][j], view[1][j]), (view[0][j1], view[1][j1])])
                if min(seg.distance(p) for p in pts) <= 1e-7:
                    near.append(bounds[first[P] + j])
            assert near, (s, g, k)
            assert min(near) <= to_go + 1e-9, (s, g, k, min(near), to_go)
            checked += 1
    assert checked > 100


@pytest.mark.parametrize("name", ["willow_2010", "aws_bookstore"])
def test_search_with_bounds_finds_the_same_corridor(name, monkeypatch):
    _, pm, index = shared(name)
    rng = np.random.default_rng(12)
    pairs = list(zip(sample_points(pm, 8, rng), sample_points(pm, 8, rng)))
    _with_switch(monkeypatch, 10**9)  # never: the Euclidean heuristic alone
    refs = [find_sequence(pm, s, g, index=index) for s, g in pairs]
    _with_switch(monkeypatch, 1)  # from the first expansion
    found = [find_sequence(pm, s, g, index=index) for s, g in pairs]
    for ref, seq in zip(refs, found):
        check_sequence(pm, seq, tol=1e-6)
        assert seq.indices == ref.indices
        assert seq.portal_indices == ref.portal_indices
        assert math.isclose(seq.length, ref.length, rel_tol=1e-9)
        assert math.isclose(seq.stats["search_length"], ref.stats["search_length"], rel_tol=1e-9)
    assert sum(s.stats["expanded"] for s in found) < sum(s.stats["expanded"] for s in refs)


def _oracle_on(pm, rng, n_queries):
    comp = components(pm)
    big = int(np.bincount(comp).argmax())
    ks = [k for k in range(len(pm)) if comp[k] == big]
    oracle = VisibilityOracle([pm.polytopes[k].vertices for k in ks])
    index = SequenceIndex(pm)
    for _ in range(n_queries):
        a, b = rng.choice(ks, 2)
        pts = []
        for k in (a, b):
            v = pm.polytopes[k].vertices
            w = rng.random(len(v))
            pts.append((w / w.sum()) @ v)
        seq = find_sequence(pm, pts[0], pts[1], EXACT, index=index)
        check_sequence(pm, seq)
        length, _ = oracle.shortest(pts[0], pts[1])
        assert math.isclose(seq.length, length, rel_tol=REL, abs_tol=1e-9)
        assert abs(seq.stats["search_gap"]) <= 1e-9 * max(1.0, seq.length)


@pytest.mark.parametrize("seed", range(4))
def test_generated_maps_with_bounds_from_the_start_match_the_oracle(seed, monkeypatch):
    _with_switch(monkeypatch, 1)
    rng = np.random.default_rng(300 + seed)
    if seed % 2:
        pm = triangle_map(rng, int(rng.integers(10, 25)))
    else:
        pm = guillotine_map(rng, int(rng.integers(6, 18)), decimals=1 if seed % 4 == 2 else None)
    _oracle_on(pm, rng, 5)
