"""Portals of a convex partition: the boundary segments that two pieces share.

The pieces are lists of vertex ids into one coordinate array in which equal coordinates
have one id (as :func:`~polytope_planner.maps.decomposition.convex_partition` returns them).
An edge-to-edge partition shares whole edges: an interior edge is found exactly by hashing
its undirected vertex-id pair. Edges that are neither shared that way nor on the boundary of
the partitioned polygons go to a tolerance-based search for collinear partial overlaps
(T-junctions), which an edge-to-edge partition never needs.
"""

from itertools import chain
from typing import List, NamedTuple, Optional

import numpy as np
import shapely

from .parts import rings as get_rings

__all__ = ["EdgeTable", "PortalSegments", "boundary_keys", "find_portals"]


class EdgeTable:
    """The pieces' vertex-id lists flattened: one row per directed edge ``u -> v``.

    Attributes
    ----------
    counts, starts : (p,) int arrays
        Number of vertices of each piece and the row of its first edge.
    u, v : (e,) int arrays
        Vertex ids of each edge, ``v`` the vertex after ``u`` in its piece.
    piece, local : (e,) int arrays
        Piece of each edge and its index within the piece (edge ``k`` runs from vertex ``k``
        to vertex ``k + 1``).
    nxt : (e,) int array
        Row of the next edge of the same piece.
    """

    def __init__(self, pieces: List[List[int]]):
        self.counts = np.fromiter(map(len, pieces), dtype=np.int64, count=len(pieces))
        total = int(self.counts.sum())
        self.u = np.fromiter(chain.from_iterable(pieces), dtype=np.int64, count=total)
        self.starts = np.cumsum(self.counts) - self.counts
        self.piece = np.repeat(np.arange(len(pieces)), self.counts)
        self.local = np.arange(total) - self.starts[self.piece]
        last = self.local + 1 == self.counts[self.piece]
        self.nxt = np.where(last, self.starts[self.piece], np.arange(total) + 1)
        self.v = self.u[self.nxt]

    def keys(self, n_vertices: int, rows=slice(None)) -> np.ndarray:
        """Undirected edge keys ``min(u, v) * n_vertices + max(u, v)`` of the rows."""
        u, v = self.u[rows], self.v[rows]
        return np.minimum(u, v) * n_vertices + np.maximum(u, v)


def boundary_keys(parts, coords: np.ndarray) -> np.ndarray:
    """Sorted undirected edge keys (vertex-id pairs) of the rings of the polygons ``parts``.

    ``coords`` are the rows of :func:`numpy.unique` (lexicographically sorted) that hold
    every ring vertex; a ring edge whose end points are not both found is left out.
    """
    rings, _ = get_rings(parts)
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    n = len(coords)
    # lexicographic search of each ring vertex among the sorted unique coordinates (a
    # complex view sorts like rows, x first, and is searched several times faster than a
    # structured one)
    view = np.ascontiguousarray(coords, dtype=float).view(np.complex128).ravel()
    q = np.ascontiguousarray(xy, dtype=float).view(np.complex128).ravel()
    ids = np.searchsorted(view, q)
    ids = np.minimum(ids, n - 1)
    hit = coords[ids] == xy
    found = hit[:, 0] & hit[:, 1]  # (a reduction along a short axis is many times slower)
    same = rid[1:] == rid[:-1]
    a, b = ids[:-1][same], ids[1:][same]
    ok = found[:-1][same] & found[1:][same]
    return np.unique(np.minimum(a, b)[ok] * n + np.maximum(a, b)[ok])


class PortalSegments(NamedTuple):
    """Portals as arrays, one row per portal, in no particular order.

    ``a -> b`` runs along the edge ``edge_i`` of piece ``i < j``; ``a``, ``b`` are (k, 2) in
    the coordinates of the partition.
    """

    i: np.ndarray
    j: np.ndarray
    edge_i: np.ndarray
    edge_j: np.ndarray
    a: np.ndarray
    b: np.ndarray
    n_by_tolerance: int  # portals found by the tolerance search
    n_unmatched: int  # edges neither shared exactly nor on the boundary


def _shared_edges(edges: EdgeTable, key: np.ndarray):
    """Rows ``(e1, e2)`` of the edges that two different pieces share exactly, the lower
    piece first, and the mask of every matched row."""
    piece = edges.piece
    order = np.argsort(key, kind="stable")
    ks = key[order]
    dup = np.nonzero(ks[1:] == ks[:-1])[0]
    e1, e2 = order[dup], order[dup + 1]
    keep = piece[e1] != piece[e2]
    e1, e2 = e1[keep], e2[keep]
    matched = np.zeros(len(key), dtype=bool)
    matched[e1] = True
    matched[e2] = True
    swap = piece[e1] > piece[e2]
    return np.where(swap, e2, e1), np.where(swap, e1, e2), matched


def _overlapping_edges(edges: EdgeTable, coords: np.ndarray, rows: np.ndarray, tol: float):
    """Collinear overlaps longer than ``tol`` between the edges ``rows`` of different
    pieces (within ``tol`` of each other's line).

    Returns ``(ea, eb, pa, pb)``: the edge rows, the lower piece's first, and the overlap's
    end points, ``pa -> pb`` along the edge ``ea``.
    """
    piece = edges.piece
    P0 = coords[edges.u[rows]]
    P1 = coords[edges.v[rows]]
    tree = shapely.STRtree(shapely.linestrings(np.stack([P0, P1], axis=1)))
    ia, ib = tree.query(tree.geometries, predicate="dwithin", distance=tol)
    sel = (ia < ib) & (piece[rows[ia]] != piece[rows[ib]])
    ia, ib = ia[sel], ib[sel]
    if not len(ia):
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros((0, 2)), np.zeros((0, 2))
    d = P1[ia] - P0[ia]
    L = np.hypot(d[:, 0], d[:, 1])
    dn = d / L[:, None]
    nrm = np.column_stack([-dn[:, 1], dn[:, 0]])
    q0 = P0[ib] - P0[ia]
    q1 = P1[ib] - P0[ia]
    off0 = np.abs(np.einsum("ij,ij->i", q0, nrm))
    off1 = np.abs(np.einsum("ij,ij->i", q1, nrm))
    t0 = np.einsum("ij,ij->i", q0, dn)
    t1 = np.einsum("ij,ij->i", q1, dn)
    lo = np.maximum(np.minimum(t0, t1), 0.0)
    hi = np.minimum(np.maximum(t0, t1), L)
    ok = np.nonzero((off0 <= tol) & (off1 <= tol) & (hi - lo > tol))[0]
    ea, eb = rows[ia[ok]], rows[ib[ok]]
    pa = P0[ia[ok]] + lo[ok, None] * dn[ok]
    pb = P0[ia[ok]] + hi[ok, None] * dn[ok]
    sw = piece[ea] > piece[eb]
    # keep a -> b along the edge of the lower-index piece
    ea2, eb2 = np.where(sw, eb, ea), np.where(sw, ea, eb)
    pa2, pb2 = np.where(sw[:, None], pb, pa), np.where(sw[:, None], pa, pb)
    return ea2, eb2, pa2, pb2


def find_portals(
    edges: EdgeTable, coords: np.ndarray, tol: float, boundary: Optional[np.ndarray] = None
) -> PortalSegments:
    """Portals between the pieces of ``edges``: exact edge hashing, then partial overlaps.

    Parameters
    ----------
    edges : EdgeTable
        The pieces, vertex ids into ``coords``.
    coords : (n, 2) array
        Vertex coordinates.
    tol : float
        Distance and overlap length tolerance of the partial-overlap search.
    boundary : sorted array of edge keys, optional
        Edges on the boundary of the partitioned polygons (:func:`boundary_keys`); they have
        no neighbour and skip the partial-overlap search.
    """
    n = len(coords)
    key = edges.keys(n)
    e1, e2, matched = _shared_edges(edges, key)
    piece, local = edges.piece, edges.local
    pi, pj, ei, ej = piece[e1], piece[e2], local[e1], local[e2]
    A, B = coords[edges.u[e1]], coords[edges.v[e1]]

    cand = ~matched
    if boundary is not None and len(boundary):
        pos = np.minimum(np.searchsorted(boundary, key), len(boundary) - 1)
        cand &= boundary[pos] != key
    um = np.nonzero(cand)[0]
    n_tol = 0
    if len(um) > 1:
        ea, eb, pa, pb = _overlapping_edges(edges, coords, um, tol)
        if len(ea):
            pi = np.concatenate([pi, piece[ea]])
            pj = np.concatenate([pj, piece[eb]])
            ei = np.concatenate([ei, local[ea]])
            ej = np.concatenate([ej, local[eb]])
            A = np.concatenate([A, pa])
            B = np.concatenate([B, pb])
            n_tol = len(ea)
    return PortalSegments(pi, pj, ei, ej, A, B, n_tol, len(um))
