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

import mapbox_earcut
import numpy as np
import shapely

from .errors import InvalidParameterError

__all__ = ["DECOMPOSITIONS", "triangulate", "hertel_mehlhorn", "convex_partition"]

#: valid values of ``MapBuildOptions.decomposition``
DECOMPOSITIONS = ("hm", "triangles")


def _rings(polys):
    """Per polygon: its ring coordinates without closing vertices, stacked, and the end offset
    of each ring (earcut's input), as lists."""
    rings, owner = shapely.get_rings(polys, return_index=True)
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    last = np.r_[rid[1:] != rid[:-1], True]  # the closing vertex of each ring
    xy, rid = xy[~last], rid[~last]
    ring_len = np.bincount(rid, minlength=len(rings))
    ring_end = np.cumsum(ring_len)
    ring_start = ring_end - ring_len
    first_ring = np.searchsorted(owner, np.arange(len(polys)))
    last_ring = np.searchsorted(owner, np.arange(len(polys)), side="right")
    return xy, ring_start, ring_end, first_ring, last_ring


def _incircle(X, Y, rank, a, b, c, d):
    """Incircle test of ``d`` against the ccw triangle ``a, b, c``, symbolically perturbed.

    Returns ``(det, tie, eps)``: ``det > 0`` when ``d`` is strictly inside the circle through
    ``a, b, c``; ``tie`` where ``|det|`` is within the rounding band of a scale that depends on
    the four points only (so that both diagonals of a quad agree on it); ``eps`` the derivative
    of ``det`` when each point's lifted height ``x^2 + y^2`` is raised by ``epsilon * rank``
    (a canonical tie-break: the result of the flips does not depend on the triangulation they
    start from, even where grid maps put four or more vertices on one circle).
    """
    xd, yd = X[d], Y[d]
    adx, ady = X[a] - xd, Y[a] - yd
    bdx, bdy = X[b] - xd, Y[b] - yd
    cdx, cdy = X[c] - xd, Y[c] - yd
    la = adx * adx + ady * ady
    lb = bdx * bdx + bdy * bdy
    lc = cdx * cdx + cdy * cdy
    ma = bdx * cdy - cdx * bdy
    mb = cdx * ady - adx * cdy
    mc = adx * bdy - bdx * ady
    det = la * ma + lb * mb + lc * mc
    # spread of the four points around their centroid (relative to d)
    gx = 0.25 * (adx + bdx + cdx)
    gy = 0.25 * (ady + bdy + cdy)
    spread = gx * gx + gy * gy
    for qx, qy in ((adx, ady), (bdx, bdy), (cdx, cdy)):
        spread = np.maximum(spread, (qx - gx) ** 2 + (qy - gy) ** 2)
    tie = np.abs(det) <= INCIRCLE_TOL * spread * spread
    rd = rank[d]
    eps = (rank[a] - rd) * ma + (rank[b] - rd) * mb + (rank[c] - rd) * mc
    return det, tie, eps


def _orient(X, Y, a, b, c):
    """Twice the signed area of the triangles ``a, b, c`` (> 0: counter-clockwise)."""
    xa, ya = X[a], Y[a]
    return (X[b] - xa) * (Y[c] - ya) - (Y[b] - ya) * (X[c] - xa)


#: incircle determinants below this fraction of (squared spread of the four points)^2 are ties,
#: decided by the symbolic perturbation
INCIRCLE_TOL = 1e-10

#: at most this many rounds of simultaneous flips (each round flips every illegal edge that
#: shares no triangle with a more illegal one)
MAX_FLIP_ROUNDS = 2_000


def _neighbours(tris: np.ndarray, n_vertices: int, rows=None) -> np.ndarray:
    """``nb[k, i]``: the triangle across edge ``i`` (``tris[k, i] -> tris[k, i + 1]``) of the
    triangles ``rows`` (default: all), matched among those rows only; -1 where none."""
    sub = tris if rows is None else tris[rows]
    ids = np.arange(len(tris)) if rows is None else rows
    u = sub.ravel()
    v = sub[:, [1, 2, 0]].ravel()
    key = u * n_vertices + v
    order = np.argsort(key, kind="stable")
    skey = key[order]
    pos = np.searchsorted(skey, v * n_vertices + u)
    pos = np.minimum(pos, len(skey) - 1)
    match = skey[pos] == v * n_vertices + u
    nb = np.where(match, ids[order[pos] // 3], -1)
    return nb.reshape(-1, 3)


def delaunay_flips(coords: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Lawson's flips: turn a triangulation into the constrained Delaunay triangulation.

    ``tris`` (t, 3) are ccw vertex ids; an edge shared by two triangles may be flipped, an
    edge of one triangle only is a constraint. An interior edge ``u v`` of the triangles
    ``u v w`` and ``v u x`` is illegal when ``x`` is inside the circle through ``u v w``
    (:func:`_incircle`, with its tie-break) or when one of the two is degenerate; it is
    replaced by ``w x`` when both new triangles have positive area. Each flip lowers the
    triangulation on the (perturbed) lifting paraboloid, so the flips end, and an edge set with
    no illegal edge is the constrained Delaunay triangulation (de Berg et al., *Computational
    Geometry*, Thm. 9.8; Chew 1989 for the constrained case). Flips are done in rounds,
    vectorised: an illegal edge is flipped in the round where it is the most illegal edge of
    both its triangles, and a round looks only at the edges of the triangles flipped in the
    round before.
    """
    tris = np.array(tris, dtype=np.int64, copy=True)
    n_tri = len(tris)
    if n_tri < 2:
        return tris
    n_v = len(coords)
    X = np.ascontiguousarray(coords[:, 0], dtype=float)
    Y = np.ascontiguousarray(coords[:, 1], dtype=float)
    rank_v = np.empty(n_v)
    rank_v[np.lexsort((Y, X))] = np.arange(n_v)
    nb = _neighbours(tris, n_v)
    nxt = np.array([1, 2, 0])
    prv = np.array([2, 0, 1])
    dirty = np.arange(n_tri)
    for _ in range(MAX_FLIP_ROUNDS):
        # candidate edges: those of the dirty triangles with a neighbour, each once
        t_idx = np.repeat(dirty, 3)
        ti = np.tile(np.arange(3), len(dirty))
        s_idx = nb[dirty].ravel()
        has = s_idx >= 0
        t_idx, ti, s_idx = t_idx[has], ti[has], s_idx[has]
        k = np.unique(np.minimum(t_idx, s_idx) * n_tri + np.maximum(t_idx, s_idx), True)[1]
        t_idx, ti, s_idx = t_idx[k], ti[k], s_idx[k]
        if len(t_idx) == 0:
            break
        sj = np.argmax(nb[s_idx] == t_idx[:, None], axis=1)
        u = tris[t_idx, ti]
        v = tris[t_idx, nxt[ti]]
        w = tris[t_idx, prv[ti]]
        x = tris[s_idx, prv[sj]]
        det, tie, eps = _incircle(X, Y, rank_v, u, v, w, x)
        area_t = _orient(X, Y, u, v, w)
        area_s = _orient(X, Y, v, u, x)
        scale = 1e-12 * np.maximum(np.abs(area_t), np.abs(area_s))
        ok = (_orient(X, Y, u, x, w) > scale) & (_orient(X, Y, x, v, w) > scale)
        degenerate = (area_t <= scale) | (area_s <= scale)
        bad = ok & (np.where(tie, eps > 0, det > 0) | degenerate)
        if not bad.any():
            break
        e = np.nonzero(bad)[0]
        # the most illegal edge of each triangle wins the round
        score = np.where(degenerate[e], np.inf, np.where(tie[e], 0.0, det[e]))
        order = e[np.argsort(-score, kind="stable")]
        rank = np.empty(len(t_idx), dtype=np.int64)
        rank[order] = np.arange(len(order))
        best = np.full(n_tri, len(t_idx), dtype=np.int64)
        np.minimum.at(best, t_idx[order], rank[order])
        np.minimum.at(best, s_idx[order], rank[order])
        win = order[(best[t_idx[order]] == rank[order]) & (best[s_idx[order]] == rank[order])]
        tw, sw = t_idx[win], s_idx[win]
        tris[tw] = np.column_stack([u[win], x[win], w[win]])
        tris[sw] = np.column_stack([x[win], v[win], w[win]])
        # neighbours again among the flipped triangles and their old neighbours; an edge of
        # an old neighbour that finds no partner there keeps its (unchanged) neighbour
        flipped = np.concatenate([tw, sw])
        around = nb[flipped].ravel()
        rows = np.unique(np.concatenate([flipped, around[around >= 0]]))
        local = _neighbours(tris, n_v, rows)
        is_flipped = np.zeros(n_tri, dtype=bool)
        is_flipped[flipped] = True
        keep_old = (local < 0) & ~is_flipped[rows][:, None]
        nb[rows] = np.where(keep_old, nb[rows], local)
        dirty = flipped
    return tris


def _split_t_junctions(coords: np.ndarray, tris: np.ndarray, owner: np.ndarray, boundary):
    """Split triangles whose edge runs through another vertex (ear clipping can bridge a hole
    along a line of collinear vertices); ``boundary`` holds the undirected keys
    ``min * n + max`` of the polygons' own edges. Returns the triangles, edge-to-edge, and
    their owners."""
    n = len(coords)
    X, Y = coords[:, 0], coords[:, 1]
    for _ in range(8):
        u = tris.ravel()
        v = tris[:, [1, 2, 0]].ravel()
        key = np.sort(u * n + v)
        rkey = v * n + u
        pos = np.minimum(np.searchsorted(key, rkey), len(key) - 1)
        lone = key[pos] != rkey
        lone &= ~np.isin(np.minimum(u, v) * n + np.maximum(u, v), boundary)
        edges = np.nonzero(lone)[0]
        if len(edges) == 0:
            break
        split = {}
        for e in edges.tolist():
            a, b = int(u[e]), int(v[e])
            dx, dy = X[b] - X[a], Y[b] - Y[a]
            L2 = dx * dx + dy * dy
            t = ((X - X[a]) * dx + (Y - Y[a]) * dy) / L2
            off = ((X - X[a]) * dy - (Y - Y[a]) * dx) ** 2 / L2
            on = np.nonzero((t > 1e-12) & (t < 1 - 1e-12) & (off <= 1e-18 * L2))[0]
            if len(on):
                split.setdefault(e // 3, []).append((e % 3, on[np.argsort(t[on])].tolist()))
        if not split:
            break
        rows, row_owner = [], []
        for k, cuts in split.items():
            # fan from the vertex opposite the first cut edge (one cut edge per triangle is
            # all ear clipping produces; further ones wait for the next pass)
            i, mids = cuts[0]
            a, b, c = tris[k, i], tris[k, (i + 1) % 3], tris[k, (i + 2) % 3]
            chain = [a] + mids + [b]
            rows += [[chain[j], chain[j + 1], c] for j in range(len(chain) - 1)]
            row_owner += [owner[k]] * (len(chain) - 1)
        keep = np.ones(len(tris), dtype=bool)
        keep[list(split)] = False
        tris = np.concatenate([tris[keep], np.array(rows, dtype=np.int64)])
        owner = np.concatenate([owner[keep], np.array(row_owner, dtype=np.int64)])
    return tris, owner


def triangulate(polygons) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constrained Delaunay triangulation of an array of polygons (with holes).

    No Steiner points: every triangle vertex is an input vertex, bit for bit. Each polygon is
    ear-clipped (mapbox earcut), then made Delaunay by :func:`delaunay_flips`, the polygon's
    edges being the constraints. Returns ``(coords (n, 2), triangles (t, 3) vertex ids ccw,
    part (t,) index of the input polygon)``. Vertex ids identify equal coordinates exactly.
    """
    polys = np.asarray(polygons, dtype=object).ravel()
    empty = np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    if len(polys) == 0:
        return empty
    xy, ring_start, ring_end, first_ring, last_ring = _rings(polys)
    tri_list, owner_list = [], []
    for k in range(len(polys)):
        r0, r1 = int(first_ring[k]), int(last_ring[k])
        if r1 <= r0:
            continue
        v0 = int(ring_start[r0])
        ends = (ring_end[r0:r1] - v0).astype(np.uint32)
        ids = mapbox_earcut.triangulate_float64(xy[v0 : int(ring_end[r1 - 1])], ends)
        if len(ids):
            tri_list.append(ids.reshape(-1, 3).astype(np.int64) + v0)
            owner_list.append(np.full(len(ids) // 3, k, dtype=np.int64))
    if not tri_list:
        return empty
    tris = np.concatenate(tri_list)
    owner = np.concatenate(owner_list)
    # exact identity of coordinates; a complex view sorts like rows (x first, then y) and is
    # much faster than np.unique(axis=0)
    flat = np.ascontiguousarray(xy)
    uniq, inv = np.unique(flat.view(np.complex128).ravel(), return_inverse=True)
    coords = np.column_stack([uniq.real, uniq.imag])
    ids = inv.ravel()[tris].astype(np.int64)
    X, Y = coords[:, 0], coords[:, 1]
    cross = _orient(X, Y, ids[:, 0], ids[:, 1], ids[:, 2])
    cw = cross < 0
    ids[cw] = ids[cw][:, ::-1]
    ring_ids = inv.ravel()
    nxt_in_ring = np.arange(1, len(ring_ids) + 1)
    nxt_in_ring[ring_end - 1] = ring_start
    n = len(coords)
    ra, rb = ring_ids, ring_ids[nxt_in_ring]
    boundary = np.unique(np.minimum(ra, rb) * n + np.maximum(ra, rb))
    ids, owner = _split_t_junctions(coords, ids, owner, boundary)
    ids = delaunay_flips(coords, ids)
    cross = _orient(X, Y, ids[:, 0], ids[:, 1], ids[:, 2])
    keep = cross > 0
    return coords, ids[keep], owner[keep]


def _interior_edges(tris: np.ndarray, n_vertices: int, return_slots: bool = False):
    """Pairs of triangles sharing an edge: (t, s, u, v) with u->v in t and v->u in s (and,
    with ``return_slots``, the slots i, j of u in t and of v in s)."""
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
    if return_slots:
        slot = np.tile(np.arange(3), len(tris))
        return (t_idx[sel], t_idx[other[sel]], u[sel], v[sel], slot[sel], slot[other[sel]])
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
