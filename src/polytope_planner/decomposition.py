"""Convex partition of polygons with holes: constrained triangulation + Hertel-Mehlhorn.

:func:`convex_partition` triangulates the polygons (GEOS constrained Delaunay triangulation,
no Steiner points, so every triangle vertex is an input vertex, bit for bit), then removes
diagonals (Hertel-Mehlhorn) while both end points of the diagonal stay *strictly* convex.
Because every merge keeps strictly convex corners, the result is edge-to-edge: each interior
edge of a piece is exactly one edge of exactly one neighbour (no T-junctions), and no piece
has a 180-degree vertex. Diagonals are tried longest first (a single pass is enough: a merge
only widens the angles at other diagonals' end points, so a rejected diagonal stays rejected).
"""

from typing import Tuple

import numpy as np
import shapely

from .errors import InvalidParameterError

__all__ = ["DECOMPOSITIONS", "triangulate", "hertel_mehlhorn", "convex_partition"]

#: valid values of ``MapBuildOptions.decomposition``
DECOMPOSITIONS = ("hm", "triangles")


def triangulate(polygons) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constrained triangulation of an array of polygons (with holes).

    Returns ``(coords (n, 2), triangles (t, 3) vertex ids ccw, part (t,) index of the input
    polygon)``. Vertex ids identify equal coordinates exactly.
    """
    polys = np.asarray(polygons, dtype=object).ravel()
    if len(polys) == 0:
        return np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    tri_coll = shapely.constrained_delaunay_triangles(polys)
    tris, owner = shapely.get_parts(tri_coll, return_index=True)
    if len(tris) == 0:
        return np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    xy = shapely.get_coordinates(tris)  # triangles: 4 coordinates each, no hole
    xy = xy.reshape(len(tris), 4, 2)[:, :3, :]
    # exact identity of coordinates; a complex view sorts like rows (x first, then y) and is
    # much faster than np.unique(axis=0)
    flat = np.ascontiguousarray(xy.reshape(-1, 2))
    uniq, inv = np.unique(flat.view(np.complex128).ravel(), return_inverse=True)
    coords = np.column_stack([uniq.real, uniq.imag])
    ids = inv.reshape(-1, 3).astype(np.int64)
    a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    cw = cross < 0
    ids[cw] = ids[cw][:, ::-1]
    keep = cross != 0
    return coords, ids[keep], owner[keep].astype(np.int64)


def _interior_edges(tris: np.ndarray, n_vertices: int):
    """Pairs of triangles sharing an edge: (t, s, u, v) with u->v in t and v->u in s."""
    t_idx = np.repeat(np.arange(len(tris)), 3)
    u = tris.ravel()
    v = np.roll(tris, -1, axis=1).ravel()
    key = u * n_vertices + v
    rkey = v * n_vertices + u
    order = np.argsort(key)
    pos = np.searchsorted(key[order], rkey)
    pos = np.minimum(pos, len(order) - 1)
    match = key[order][pos] == rkey
    other = order[pos]
    sel = match & (u < v)
    return t_idx[sel], t_idx[other[sel]], u[sel], v[sel]


def hertel_mehlhorn(
    coords: np.ndarray, tris: np.ndarray, sin_tol: float = 1e-9, return_roots: bool = False
):
    """Merge triangles into convex polygons by removing diagonals (longest first).

    A diagonal is removed only when the merged polygon is strictly convex at both of its end
    points (sine of the turn > ``sin_tol``). Returns ccw vertex-id lists (and, with
    ``return_roots``, the index of one triangle of each piece).
    """
    n_tri = len(tris)
    if n_tri == 0:
        return []
    t, s, u, v = _interior_edges(tris, len(coords))
    d = coords[u] - coords[v]
    order = np.argsort(-(d[:, 0] ** 2 + d[:, 1] ** 2), kind="stable")
    X = coords[:, 0].tolist()
    Y = coords[:, 1].tolist()
    polys = tris.tolist()
    parent = list(range(n_tri))

    # (the loop is hot: union-find and the convexity tests are written inline)
    for tk, sk, uu, vv in zip(
        t[order].tolist(), s[order].tolist(), u[order].tolist(), v[order].tolist()
    ):
        p = tk
        while parent[p] != p:
            p = parent[p]
        q = sk
        while parent[q] != q:
            q = parent[q]
        if p == q:
            continue
        parent[tk] = p  # path shortcut
        parent[sk] = q
        P = polys[p]
        Q = polys[q]
        iu = P.index(uu)
        m = len(P)
        if P[(iu + 1) % m] != vv:  # orientation: make P the piece with u -> v
            P, Q, p, q = Q, P, q, p
            iu = P.index(uu)
            m = len(P)
        jv = Q.index(vv)
        n = len(Q)
        # strict left turns, relative to the edge lengths (cross > sin_tol |e1| |e2|):
        # at u: P[iu-1] -> u -> Q[jv+2];  at v: Q[jv-1] -> v -> P[iu+2]
        a = P[iu - 1]
        c = Q[(jv + 2) % n]
        ux, uy = X[uu] - X[a], Y[uu] - Y[a]
        wx, wy = X[c] - X[uu], Y[c] - Y[uu]
        cr = ux * wy - uy * wx
        if not cr > sin_tol * ((ux * ux + uy * uy) * (wx * wx + wy * wy)) ** 0.5:
            continue
        a = Q[jv - 1]
        c = P[(iu + 2) % m]
        ux, uy = X[vv] - X[a], Y[vv] - Y[a]
        wx, wy = X[c] - X[vv], Y[c] - Y[vv]
        cr = ux * wy - uy * wx
        if not cr > sin_tol * ((ux * ux + uy * uy) * (wx * wx + wy * wy)) ** 0.5:
            continue
        # merged: P from v round to u, then Q strictly between u and v
        rest = Q[jv + 2 :] + Q[:jv] if jv + 1 < n else Q[1:jv]
        polys[p] = P[iu + 1 :] + P[: iu + 1] + rest
        parent[q] = p
        polys[q] = None
    roots = [i for i in range(n_tri) if parent[i] == i]
    if return_roots:
        return [polys[i] for i in roots], roots
    return [polys[i] for i in roots]


def convex_partition(polygons, method: str = "hm", sin_tol: float = 1e-9):
    """Convex partition of an array of polygons (with holes).

    Returns ``(coords (n, 2), pieces: list of ccw vertex-id lists, part: (len(pieces),) index of
    the input polygon of each piece)``.
    """
    if method not in DECOMPOSITIONS:
        raise InvalidParameterError(
            "unknown decomposition %r; valid values: %s" % (method, ", ".join(DECOMPOSITIONS))
        )
    coords, tris, owner = triangulate(polygons)
    if method == "triangles":
        pieces = [list(tr) for tr in tris.tolist()]
        return coords, pieces, owner
    pieces, roots = hertel_mehlhorn(coords, tris, sin_tol, return_roots=True)
    return coords, pieces, owner[np.asarray(roots, dtype=np.int64)]
