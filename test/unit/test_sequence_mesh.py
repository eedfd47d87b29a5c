"""Tests of polytope_planner.sequence.mesh: sub-edges, twins, shared vertices and corners."""

import math

from sequence_checks import tjunction_map, two_squares

from polytope_planner.sequence.mesh import NavigationMesh
from polytope_planner.testing.oracle import grid_map


def _check_twins(mesh):
    for k in range(mesh.n):
        for s, (nb, tw, pi) in enumerate(
            zip(mesh.neighbours[k], mesh.twins[k], mesh.portal_ids[k])
        ):
            if nb < 0:
                assert tw == -1 and pi == -1
                continue
            assert mesh.neighbours[nb][tw] == k and mesh.twins[nb][tw] == s
            assert mesh.portal_ids[nb][tw] == pi
            # the twin runs the other way: its ends are this sub-edge's ends swapped
            m, mn = len(mesh.xs[k]), len(mesh.xs[nb])
            ids = mesh.vertex_ids[k]
            nids = mesh.vertex_ids[nb]
            assert (ids[s], ids[(s + 1) % m]) == (nids[(tw + 1) % mn], nids[tw])
        assert mesh.exits[k] == sum(nb >= 0 for nb in mesh.neighbours[k])


def test_two_squares():
    mesh = NavigationMesh.build(two_squares())
    assert mesh.n == 2 and mesh.n_vertices == 6
    assert [len(x) for x in mesh.xs] == [4, 4]
    assert mesh.exits == (1, 1)
    _check_twins(mesh)
    # every vertex is on the outer boundary: all are corners
    assert all(mesh.corner)
    assert mesh.portal_midpoints.tolist() == [[1.0, 0.5]]
    assert mesh.poly_portals == (((0, 1),), ((0, 0),))


def test_tjunction_edges_are_split_at_portal_ends():
    pm = tjunction_map()
    mesh = NavigationMesh.build(pm)
    # the right edge of the tall polytope: a portal, a wall, a portal
    assert len(mesh.xs[0]) == 4 + 2
    assert sorted(nb for nb in mesh.neighbours[0] if nb >= 0) == [1, 2]
    assert mesh.exits[0] == 2 and mesh.exits[3] == 2
    _check_twins(mesh)


def test_interior_vertices_are_not_corners():
    pm = grid_map(3, 3)
    mesh = NavigationMesh.build(pm)
    _check_twins(mesh)
    k = 4  # the centre cell; grid_map numbers cells row by row or column by column
    centre = [(x, y) for x, y in zip(mesh.xs[k], mesh.ys[k])]
    assert all(1.0 <= x <= 2.0 and 1.0 <= y <= 2.0 for x, y in centre)
    assert not any(mesh.corner[v] for v in mesh.vertex_ids[k])
    assert sum(mesh.corner) == 12  # the boundary vertices of the 4 x 4 lattice
    assert math.isclose(len(mesh.corner), 16)
