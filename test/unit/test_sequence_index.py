"""Tests of polytope_planner.sequence.index: the explicit per-map index (never attached to the
map, read-only, shared by threads)."""

import copy
import threading

import numpy as np
import pytest
from sequence_checks import shared, two_squares, u_corridor_triangles

from polytope_planner.errors import InvalidParameterError
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.sequence import (
    SequenceIndex,
    find_sequence,
    locate_point,
    prepare,
)
from polytope_planner.testing.oracle import sample_points


def _state(pmap):
    return {k: v for k, v in vars(pmap).items()}


def test_the_map_is_never_modified():
    pm = u_corridor_triangles()
    before = _state(pm)
    polys, portals = list(pm.polytopes), list(pm.portals)
    index = SequenceIndex(pm)
    find_sequence(pm, (0.5, 2.5), (2.5, 2.5))
    find_sequence(pm, (0.5, 2.5), (2.5, 2.5), index=index)
    locate_point(pm, (0.5, 0.5))
    locate_point(pm, (0.5, 0.5), index=index)
    prepare(pm)
    after = _state(pm)
    assert after.keys() == before.keys()
    assert all(after[k] is before[k] for k in before)
    assert pm.polytopes == polys and pm.portals == portals


def test_prepare_returns_a_new_index():
    pm = two_squares()
    a, b = prepare(pm), prepare(pm)
    assert isinstance(a, SequenceIndex) and a is not b
    assert a.pmap is pm and a.is_for(pm)
    assert "2 polytopes" in repr(a)


def test_the_index_is_read_only():
    index = SequenceIndex(two_squares())
    with pytest.raises(AttributeError):
        index.mesh = None
    with pytest.raises(AttributeError):
        index.extra = 1
    loc = index.locator
    for a in (loc.A, loc.b, loc.edge_a, loc.edge_d, loc.xmin, loc.centre, loc.components):
        with pytest.raises(ValueError):
            a[0] = 0
    with pytest.raises(ValueError):
        index.mesh.portal_midpoints[0, 0] = 0.0
    with pytest.raises(TypeError):
        index.mesh.xs[0] = 0.0
    for a in tuple(index.mesh.arrays) + tuple(index.mesh.portal_arrays):
        if a.size:
            with pytest.raises(ValueError):
                a[0] = 0
    for part in (index.locator, index.mesh):
        with pytest.raises(AttributeError):
            part.n = 5
        with pytest.raises(AttributeError):
            del part.n


def test_an_index_serves_its_own_map_only():
    pm = two_squares()
    index = SequenceIndex(pm)
    other = copy.deepcopy(pm)
    assert not index.is_for(other)
    with pytest.raises(InvalidParameterError, match="another polytope map"):
        find_sequence(other, (0.5, 0.5), (1.5, 0.5), index=index)
    with pytest.raises(InvalidParameterError, match="another polytope map"):
        locate_point(other, (0.5, 0.5), index=index)
    with pytest.raises(InvalidParameterError, match="SequenceIndex"):
        find_sequence(pm, (0.5, 0.5), (1.5, 0.5), index=index.locator)


def test_a_replaced_polytope_list_needs_a_new_index():
    pm = two_squares()
    first = SequenceIndex(pm)
    pm.polytopes = pm.polytopes + [Polytope.from_vertices([[2, 0], [3, 0], [3, 1], [2, 1]])]
    pm.portals = pm.portals + [Portal(1, 2, np.array([2.0, 0.0]), np.array([2.0, 1.0]), 1, 3)]
    pm.__post_init__()
    assert not first.is_for(pm)
    with pytest.raises(InvalidParameterError):
        find_sequence(pm, (0.5, 0.5), (2.5, 0.5), index=first)
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    assert seq.indices == (0, 1, 2)
    assert find_sequence(pm, (0.5, 0.5), (2.5, 0.5), index=SequenceIndex(pm)).indices == (0, 1, 2)


def test_index_of_an_empty_map():
    index = SequenceIndex(PolytopeMap([], []))
    assert len(index.components) == 0 and index.mesh.n_vertices == 0


def test_threads_share_one_index():
    _, pm, index = shared("tb3_world")
    rng = np.random.default_rng(4)
    pairs = list(zip(sample_points(pm, 40, rng), sample_points(pm, 40, rng)))
    expect = [find_sequence(pm, s, g, index=index) for s, g in pairs]
    got = [None] * 4
    errors = []

    def work(w):
        try:
            got[w] = [find_sequence(pm, s, g, index=index) for s, g in pairs]
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for res in got:
        assert [r.indices for r in res] == [e.indices for e in expect]
        assert [r.length for r in res] == [e.length for e in expect]
