"""find_portals on small hand-made partitions: exact shared edges and partial overlaps."""

import numpy as np
import shapely

from polytope_planner.maps.adjacency import EdgeTable, boundary_keys, find_portals


def partition(pieces_xy):
    """(coords, vertex-id pieces) of pieces given by their ccw coordinates."""
    flat = np.array([p for piece in pieces_xy for p in piece], dtype=float)
    coords, inv = np.unique(flat, axis=0, return_inverse=True)
    inv = inv.ravel()
    out, k = [], 0
    for piece in pieces_xy:
        out.append(inv[k : k + len(piece)].tolist())
        k += len(piece)
    return coords, out


def test_edge_table_rows():
    edges = EdgeTable([[0, 1, 2], [2, 1, 3, 4]])
    assert edges.counts.tolist() == [3, 4] and edges.starts.tolist() == [0, 3]
    assert edges.u.tolist() == [0, 1, 2, 2, 1, 3, 4]
    assert edges.v.tolist() == [1, 2, 0, 1, 3, 4, 2]
    assert edges.piece.tolist() == [0, 0, 0, 1, 1, 1, 1]
    assert edges.local.tolist() == [0, 1, 2, 0, 1, 2, 3]
    assert edges.keys(10).tolist() == [1, 12, 2, 12, 13, 34, 24]


def test_shared_edges_are_found_exactly():
    coords, pieces = partition([[(0, 0), (1, 0), (1, 1), (0, 1)], [(1, 0), (2, 0), (2, 1), (1, 1)]])
    seg = find_portals(EdgeTable(pieces), coords, tol=1e-6)
    assert (seg.i.tolist(), seg.j.tolist()) == ([0], [1])
    assert (seg.edge_i.tolist(), seg.edge_j.tolist()) == ([1], [3])  # right / left edge
    assert seg.a.tolist() == [[1, 0]] and seg.b.tolist() == [[1, 1]]  # along piece 0's edge
    assert seg.n_by_tolerance == 0
    # without the boundary every other edge is unmatched; with it, none is
    assert seg.n_unmatched == 6
    # the partitioned polygon's ring holds every vertex of the pieces
    region = shapely.Polygon([(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1)])
    bound = boundary_keys([region], coords)
    assert len(bound) == 6
    assert find_portals(EdgeTable(pieces), coords, 1e-6, boundary=bound).n_unmatched == 0


def test_t_junctions_are_found_by_overlap():
    # piece 0 below, pieces 1 and 2 on top of it: piece 0's top edge meets two edges
    coords, pieces = partition(
        [
            [(0, 0), (2, 0), (2, 1), (0, 1)],
            [(0, 1), (1, 1), (1, 2), (0, 2)],
            [(1, 1), (2, 1), (2, 2), (1, 2)],
        ]
    )
    seg = find_portals(EdgeTable(pieces), coords, tol=1e-6)
    got = sorted(
        (int(i), int(j), int(ei), int(ej), tuple(a), tuple(b))
        for i, j, ei, ej, a, b in zip(seg.i, seg.j, seg.edge_i, seg.edge_j, seg.a, seg.b)
    )
    assert got == [
        (0, 1, 2, 0, (1.0, 1.0), (0.0, 1.0)),  # a -> b along piece 0's top edge (2,1)->(0,1)
        (0, 2, 2, 0, (2.0, 1.0), (1.0, 1.0)),
        (1, 2, 1, 3, (1.0, 1.0), (1.0, 2.0)),  # exact
    ]
    assert seg.n_by_tolerance == 2
