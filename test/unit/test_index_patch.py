"""Tests of the patched steps of the index update (issue 16, item 2): each helper against the
plain whole-array computation it replaces."""

import dataclasses

import numpy as np
import pytest
from sequence_checks import tjunction_map

from polytope_planner.errors import InvalidParameterError
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
from polytope_planner.maps.reuse import reuse_of
from polytope_planner.sequence import mesh as mesh_mod
from polytope_planner.sequence.locate import _owners, first_appearance_labels
from polytope_planner.sequence.mesh import NavigationMesh, PortalArrays
from polytope_planner.testing.oracle import grid_map


@pytest.mark.parametrize("k", [0, 1, 5, 40, mesh_mod._INSERT_RUNS + 7])
def test_inserted_is_np_insert(k):
    rng = np.random.default_rng(k)
    for n in (0, 1, 300):
        arr = np.sort(rng.random(n))
        at = np.sort(rng.integers(0, n + 1, size=k))  # repeated positions and both ends
        values = rng.random(k)
        np.testing.assert_array_equal(
            mesh_mod._inserted(arr, at, values), np.insert(arr, at, values)
        )
        ids = np.arange(n, dtype=np.int64)
        got = mesh_mod._inserted(ids, at, np.arange(k, dtype=np.int64) + n)
        assert got.dtype == ids.dtype
        np.testing.assert_array_equal(got, np.insert(ids, at, np.arange(k) + n))


def test_owners_is_the_repeat_of_the_polytope_numbers():
    rng = np.random.default_rng(3)
    for counts in (rng.integers(1, 9, size=500), np.array([3]), np.array([2, 0, 4, 0])):
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        want = np.repeat(np.arange(len(counts)), counts)
        np.testing.assert_array_equal(_owners(offsets), want)
    assert len(_owners(np.zeros(1, dtype=np.int64))) == 0


def _first_appearance(labels):
    seen = {}
    return [seen.setdefault(v, len(seen)) for v in labels.tolist()]


@pytest.mark.parametrize("top", [1, 5, 3000, 1 << 17])
def test_first_appearance_labels_against_a_dictionary(top):
    rng = np.random.default_rng(top)
    for _ in range(5):
        labels = rng.integers(0, top, size=400)
        got = first_appearance_labels(labels)
        assert got.tolist() == _first_appearance(labels)
        # already in that order: the same values back
        assert first_appearance_labels(got).tolist() == got.tolist()


def _sides_by_stacking(p):
    poly = np.stack([p.i, p.j], axis=1).reshape(-1)
    edge = np.stack([p.edge_i, p.edge_j], axis=1).reshape(-1)
    nbr = np.stack([p.j, p.i], axis=1).reshape(-1)
    pid = np.repeat(np.arange(len(p.i), dtype=np.int64), 2)
    return poly, edge, nbr, pid


@pytest.mark.parametrize("pm", [grid_map(4, 3), tjunction_map()], ids=["grid", "tjunction"])
def test_sides_interleave_both_ends_of_each_portal(pm):
    p = PortalArrays.of(pm.portals)
    for got, want in zip(mesh_mod._sides(p), _sides_by_stacking(p)):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("pm", [grid_map(5, 4), tjunction_map()], ids=["grid", "tjunction"])
def test_link_suspect_is_link_at_the_suspect_polytopes(pm):
    """The links of the suspect polytopes' sub-edges alone, in their order, equal the whole
    map's links there; the exits are the whole map's for every polytope."""
    mesh = NavigationMesh.build(pm)
    arr, portals = mesh.arrays, mesh.portal_arrays
    sides = mesh_mod._sides(portals)
    full = mesh_mod._link(arr, portals, mesh.n, sides)
    rng = np.random.default_rng(7)
    for share in (0.0, 0.2, 0.5, 1.0):
        suspect = rng.random(mesh.n) < share
        nb, pid, tw, exits = mesh_mod._link_suspect(arr, sides, suspect, full[3])
        rows = np.concatenate(
            [np.arange(arr.first[k], arr.first[k + 1]) for k in np.flatnonzero(suspect)] + [[]]
        ).astype(np.int64)
        for got, want in zip((nb, pid, tw), full[:3]):
            assert got.tolist() == want[rows].tolist()
        assert exits.tolist() == full[3].tolist()


def test_reuse_rejects_a_kept_polytope_made_of_other_vertices():
    pm = grid_map(2, 2)

    class Update:
        pass

    up = Update()
    polys = list(pm.polytopes)
    polys[1] = dataclasses.replace(polys[1], region=polys[1].region + 1)  # same vertices
    polys[3] = Polytope.from_vertices(polys[3].vertices.copy(), polys[3].region)
    up.polytope_map = PolytopeMap(polys, pm.portals)
    up.kept, up.changed = np.arange(4), np.zeros(0, dtype=np.int64)
    with pytest.raises(InvalidParameterError, match=r"update.kept\[3\] = 3"):
        reuse_of(pm, up)
    polys[3] = pm.polytopes[3]
    reuse = reuse_of(pm, up)
    assert reuse.relabelled.tolist() == [1]
