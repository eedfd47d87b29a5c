"""Helpers of the polytope sequence tests: invariants of a result, small maps, shared maps."""

import math

import numpy as np
import shapely
from conftest import shared_map_path
from shapely.geometry import LineString, Polygon

from polytope_planner.sequence import SequenceIndex, SequenceOptions
from polytope_planner.testing.oracle import make_map

#: the shortest rule with no move allowed
EXACT = SequenceOptions(max_move=0.0)
#: relative tolerance of a length against the visibility oracle
REL = 1e-7


def components(pmap):
    """The portal component of each polytope."""
    return SequenceIndex(pmap).components


def check_sequence(pmap, seq, tol=1e-7):
    """Structural invariants every returned sequence must satisfy."""
    idx = seq.indices
    assert len(seq.portals) == len(idx) - 1 == len(seq.portal_sides) == len(seq.portal_indices)
    assert len(set(idx)) == len(idx), "a corridor never repeats a polytope"
    assert pmap.polytopes[idx[0]].contains(seq.start, 1e-9)
    assert pmap.polytopes[idx[-1]].contains(seq.goal, 1e-9)
    for k, (port, pi, (left, right)) in enumerate(
        zip(seq.portals, seq.portal_indices, seq.portal_sides)
    ):
        a, b = idx[k], idx[k + 1]
        assert port is pmap.portals[pi]
        assert {port.i, port.j} == {a, b}
        # the portal lies on the edge of S_k that edge_of names
        poly = pmap.polytopes[a]
        e = port.edge_of(a)
        for p in (port.a, port.b):
            assert abs(poly.A[e] @ p - poly.b[e]) < 1e-7
        # left / right as seen leaving S_k through that edge (outward normal A[e])
        n = poly.A[e]
        d = left - right
        assert n[0] * d[1] - n[1] * d[0] > 0.0
    np.testing.assert_allclose(seq.polyline[0], seq.start)
    np.testing.assert_allclose(seq.polyline[-1], seq.goal)
    seg = np.diff(seq.polyline, axis=0)
    assert math.isclose(seq.length, float(np.sum(np.hypot(seg[:, 0], seg[:, 1]))), rel_tol=1e-12)
    corridor = shapely.union_all([Polygon(pmap.polytopes[k].vertices) for k in idx])
    if len(seq.polyline) >= 2 and seq.length > 1e-12:  # GEOS 3.11 misjudges shorter lines
        assert corridor.buffer(tol).covers(LineString(seq.polyline))
    for p in seq.polyline:
        assert corridor.buffer(tol).covers(shapely.Point(p))


# ----------------------------------------------------------------------------- hand-made maps
def two_squares():
    return make_map([[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]])


def u_corridor_triangles():
    """A U of unit squares, each split into two triangles: left arm, bottom, right arm."""
    cells = [(0, 0), (0, 1), (0, 2), (1, 0), (2, 0), (2, 1), (2, 2)]
    tris = []
    for i, j in cells:
        a, b, c, d = (i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)
        if (i + j) % 2:
            tris += [[a, b, c], [a, c, d]]
        else:
            tris += [[a, b, d], [b, c, d]]
    return make_map(tris)


def tjunction_map():
    """A tall polytope whose right edge carries two portals (a T-junction) and a wall."""
    return make_map(
        [
            [[0, 0], [1, 0], [1, 3], [0, 3]],
            [[1, 0], [2, 0], [2, 1], [1, 1]],
            [[1, 2], [2, 2], [2, 3], [1, 3]],
            [[2, 0], [3, 0], [3, 3], [2, 3]],
        ]
    )


# ----------------------------------------------------------------------------- shared maps
_BUILT = {}


def shared(name):
    """``(grid, pmap, index)`` of a shared map (safety offset 0.2 m), built once per session;
    skips the test when the shared maps are absent."""
    if name not in _BUILT:
        from polytope_planner.maps.builder import build_polytope_map
        from polytope_planner.maps.gridmap import load_map_yaml
        from polytope_planner.options import MapBuildOptions

        grid = load_map_yaml(shared_map_path(name))
        pmap = build_polytope_map(grid, MapBuildOptions(safety_offset=0.2))
        _BUILT[name] = (grid, pmap, SequenceIndex(pmap))
    return _BUILT[name]
