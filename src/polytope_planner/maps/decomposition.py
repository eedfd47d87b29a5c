"""Convex partition of polygons with holes: constrained Delaunay triangulation + Hertel-Mehlhorn.

:func:`triangulate` ear-clips each polygon (mapbox earcut, ISC licence), repairs the edges that
ear clipping runs through collinear vertices, and flips edges until the triangulation is the
constrained Delaunay triangulation (:func:`delaunay_flips`, Lawson's algorithm with a
canonical tie-break, so the result is the same whatever earcut version made the start). No
Steiner points: every triangle vertex is an input vertex, bit for bit.
:func:`hertel_mehlhorn` then removes diagonals while both end points of the diagonal stay
*strictly* convex. Because every merge keeps strictly convex corners, the result is
edge-to-edge: each interior edge of a piece is exactly one edge of exactly one neighbour (no
T-junctions), and no piece has a 180-degree vertex. Diagonals are tried longest first (a single
pass is enough: a merge only widens the angles at other diagonals' end points, so a rejected
diagonal stays rejected).
"""

from typing import Tuple

import mapbox_earcut
import numpy as np
import shapely

from ..options import DECOMPOSITIONS, choice
from .parts import parts as get_parts
from .parts import rings as get_rings

__all__ = [
    "DECOMPOSITIONS",
    "triangulate",
    "delaunay_flips",
    "hertel_mehlhorn",
    "convex_partition",
]


def _rings(polys):
    """Per polygon: its ring coordinates without closing vertices, stacked, and the end offset
    of each ring (earcut's input), as lists."""
    rings, owner = get_rings(polys)
    xy, rid = shapely.get_coordinates(rings, return_index=True)
    last = np.concatenate((rid[1:] != rid[:-1], [True]))  # the closing vertex of each ring
    xy, rid = xy[~last], rid[~last]
    ring_len = np.bincount(rid, minlength=len(rings))
    ring_end = np.cumsum(ring_len)
    ring_start = ring_end - ring_len
    first_ring = np.searchsorted(owner, np.arange(len(polys)))
    last_ring = np.searchsorted(owner, np.arange(len(polys)), side="right")
    return xy, ring_start, ring_end, first_ring, last_ring


def _member(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """``np.isin(keys, sorted_keys)`` for a sorted array (a fraction of isin's cost)."""
    if len(sorted_keys) == 0:
        return np.zeros(len(keys), dtype=bool)
    pos = sorted_keys.searchsorted(keys)
    pos[pos == len(sorted_keys)] = 0
    return sorted_keys[pos] == keys


def _incircle(X, Y, weight, a, b, c, d):
    """Incircle test of ``d`` against the ccw triangle ``a, b, c``, symbolically perturbed.

    Returns ``(illegal, det, ma, mb, mc)``: ``illegal`` where ``d`` is inside the circle
    through ``a, b, c``; the determinant (0 for a tie); the doubled signed areas
    ``ma = |d b c|``, ``mb = |a d c|``, ``mc = |a b d|`` (``|a b c| = ma + mb + mc``).

    A determinant within the rounding band of a scale that depends on the four points only
    (so both diagonals of a quad agree) is a tie. Ties are decided by the derivative of the
    determinant when each point's lifted height ``x^2 + y^2`` is raised by
    ``epsilon * weight``: a canonical tie-break, so the flips end in the same triangulation
    whatever they start from, even where grid maps put four or more vertices on one circle.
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
    # 4 x the squared distances of the four points to their centroid: symmetric in them
    gx = adx + bdx + cdx
    gy = ady + bdy + cdy
    spread = la + lb + lc - 0.25 * (gx * gx + gy * gy)
    tie = np.abs(det) <= INCIRCLE_TOL * spread * spread
    wd = weight[d]
    eps = (weight[a] - wd) * ma + (weight[b] - wd) * mb + (weight[c] - wd) * mc
    return np.where(tie, eps > 0, det > 0), np.where(tie, 0.0, det), ma, mb, mc


def _orient(X, Y, a, b, c):
    """Twice the signed area of the triangles ``a, b, c`` (> 0: counter-clockwise)."""
    xa, ya = X[a], Y[a]
    return (X[b] - xa) * (Y[c] - ya) - (Y[b] - ya) * (X[c] - xa)


#: incircle determinants below this fraction of (squared spread of the four points)^2 are ties,
#: decided by the symbolic perturbation
INCIRCLE_TOL = 1e-10

#: a round with at most this many candidate edges hands over to the sequential flips
SEQUENTIAL_FLIP_EDGES = 128

#: the sequential flips stop after this many edge checks per triangle (Lawson's flips end
#: long before; a guard against an inconsistent predicate, like MAX_FLIP_ROUNDS)
MAX_SEQUENTIAL_CHECKS_PER_TRIANGLE = 1_000

_NEXT = (1, 2, 0)
_PREV = (2, 0, 1)

#: at most this many rounds of simultaneous flips (each round flips every illegal edge that
#: shares no triangle with a more illegal one)
MAX_FLIP_ROUNDS = 2_000


def _vertex_weights(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """A pseudo-random weight in [0, 1) per vertex, a hash of its coordinates' bits.

    The tie-break of :func:`_incircle` raises each lifted height by ``epsilon * weight``; the
    weights must not be an affine function of the position (that lifts every circle to a
    plane again, so ties stay ties), which rules out ranks on a grid map. A hash of the bits
    is generic and the same on every machine and for every starting triangulation.
    """
    bx = np.ascontiguousarray(X, dtype=np.float64).view(np.uint64)
    by = np.ascontiguousarray(Y, dtype=np.float64).view(np.uint64)
    with np.errstate(over="ignore"):
        h = bx * np.uint64(0x9E3779B97F4A7C15) ^ by * np.uint64(0xC2B2AE3D27D4EB4F)
        h ^= h >> np.uint64(33)
        h *= np.uint64(0xFF51AFD7ED558CCD)
        h ^= h >> np.uint64(33)
        h *= np.uint64(0xC4CEB9FE1A85EC53)
        h ^= h >> np.uint64(33)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def _reverse_edges(u: np.ndarray, v: np.ndarray, n_vertices: int):
    """Per directed edge ``u -> v``: the index of the edge ``v -> u``, -1 where there is
    none; None where a directed edge comes twice. One sort of the undirected keys with the
    direction as the last bit: an edge and its reverse end up side by side (a third of the
    cost of searching each reversed key among the sorted keys, whose random order defeats
    the caches)."""
    lo = np.minimum(u, v)
    ck = (lo * n_vertices + np.maximum(u, v)) * 2 + (u > v)
    order = np.argsort(ck)
    sk = ck[order]
    if len(sk) > 1 and (sk[1:] == sk[:-1]).any():
        return None
    pair = (sk[1:] >> 1) == (sk[:-1] >> 1)  # the same undirected edge: both directions
    out = np.full(len(u), -1, dtype=np.int64)
    a, b = order[:-1][pair], order[1:][pair]
    out[a] = b
    out[b] = a
    return out


def _neighbours(tris: np.ndarray, n_vertices: int):
    """``nb[k, i]``: the triangle across edge ``i`` (``tris[k, i] -> tris[k, i + 1]``), -1 where
    none, and ``slot[k, i]``: the edge's index in that triangle."""
    u = tris.ravel()
    v = tris[:, [1, 2, 0]].ravel()
    other = _reverse_edges(u, v, n_vertices)
    if other is None:  # a directed edge twice (not a triangulation): the first one found
        key = u * n_vertices + v
        order = np.argsort(key, kind="stable")
        skey = key[order]
        rkey = v * n_vertices + u
        pos = np.minimum(np.searchsorted(skey, rkey), len(skey) - 1)
        other = np.where(skey[pos] == rkey, order[pos], -1)
    match = other >= 0
    nb = np.where(match, other // 3, -1).reshape(-1, 3)
    slot = np.where(match, other % 3, -1).reshape(-1, 3)
    return nb, slot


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
    X = np.ascontiguousarray(coords[:, 0], dtype=float)
    Y = np.ascontiguousarray(coords[:, 1], dtype=float)
    weight = _vertex_weights(X, Y)
    nb, slot = _neighbours(tris, len(coords))
    nxt = np.array([1, 2, 0])
    prv = np.array([2, 0, 1])
    partner = np.full(n_tri, -1, dtype=np.int64)
    is_dirty = np.ones(n_tri, dtype=bool)
    dirty = np.arange(n_tri)
    for _ in range(MAX_FLIP_ROUNDS):
        # candidate edges: those of the dirty triangles with a neighbour, each once
        t_idx = np.repeat(dirty, 3)
        ti = np.arange(3 * len(dirty)) % 3
        s_idx = nb[dirty].ravel()
        sj = slot[dirty].ravel()
        k = np.nonzero((s_idx >= 0) & ((t_idx < s_idx) | ~is_dirty[np.maximum(s_idx, 0)]))[0]
        if len(k) == 0:
            break
        if len(k) <= SEQUENTIAL_FLIP_EDGES:
            _sequential_flips(X, Y, weight, tris, nb, slot, t_idx[k], ti[k])
            break
        t_idx, ti, s_idx, sj = t_idx[k], ti[k], s_idx[k], sj[k]
        u = tris[t_idx, ti]
        v = tris[t_idx, nxt[ti]]
        w = tris[t_idx, prv[ti]]
        x = tris[s_idx, prv[sj]]
        illegal, det, new2, new1, mc = _incircle(X, Y, weight, u, v, w, x)
        # t = (u v w), s = (v u x); after a flip (u x w) and (x v w)
        area_t = new1 + new2 + mc
        area_s = -mc
        scale = 1e-12 * np.maximum(np.abs(area_t), np.abs(area_s))
        degenerate = (area_t <= scale) | (area_s <= scale)
        bad = (new1 > scale) & (new2 > scale) & (illegal | degenerate)
        if not bad.any():
            break
        e = np.nonzero(bad)[0]
        # the most illegal edge of each triangle wins the round
        # an independent set of illegal edges (no two share a triangle): an edge wins when it
        # is the most illegal of both its triangles (degenerate ones first; fewest rounds)
        order = e[np.argsort(np.where(degenerate[e], -np.inf, -det[e]), kind="stable")]
        rank = np.arange(len(order))
        best = np.full(n_tri, len(order), dtype=np.int64)
        te, se = t_idx[order], s_idx[order]
        np.minimum.at(best, te, rank)
        np.minimum.at(best, se, rank)
        win = order[(best[te] == rank) & (best[se] == rank)]
        tw, sw, tiw, sjw = t_idx[win], s_idx[win], ti[win], sj[win]
        uw, vw, ww, xw = u[win], v[win], w[win], x[win]
        # the old neighbours across the quad's four sides: v->w and w->u of t, u->x and x->v
        # of s; after the flip t = (u, x, w) and s = (x, v, w)
        nA, nB = nb[tw, nxt[tiw]], nb[tw, prv[tiw]]
        nC, nD = nb[sw, nxt[sjw]], nb[sw, prv[sjw]]
        tris[tw] = np.column_stack([uw, xw, ww])
        tris[sw] = np.column_stack([xw, vw, ww])
        nb[tw, 1], slot[tw, 1] = sw, 2
        nb[sw, 2], slot[sw, 2] = tw, 1
        partner[tw], partner[sw] = sw, tw
        zero, one, two = (np.full(len(tw), i) for i in range(3))
        T = np.concatenate([tw, tw, sw, sw])
        K = np.concatenate([zero, two, zero, one])
        N = np.concatenate([nC, nB, nD, nA])
        ea = np.concatenate([uw, ww, xw, vw])  # the side runs ea -> eb in T
        eb = np.concatenate([xw, uw, vw, ww])
        inner = N >= 0
        nb[T[~inner], K[~inner]] = -1
        T, K, N, ea, eb = T[inner], K[inner], N[inner], ea[inner], eb[inner]
        # the triangle now across the side: the old neighbour, or (when that was flipped in
        # this round too) its partner; found by the reversed side eb -> ea
        rows = tris[N]
        hit = (rows == eb[:, None]) & (rows[:, [1, 2, 0]] == ea[:, None])
        # (column by column: a reduction along a short axis is many times slower)
        miss = ~(hit[:, 0] | hit[:, 1] | hit[:, 2])
        N[miss] = partner[N[miss]]
        rows = tris[N[miss]]
        hit[miss] = (rows == eb[miss, None]) & (rows[:, [1, 2, 0]] == ea[miss, None])
        M = np.where(hit[:, 0], 0, np.where(hit[:, 1], 1, np.where(hit[:, 2], 2, 0)))  # argmax
        nb[T, K], slot[T, K] = N, M
        nb[N, M], slot[N, M] = T, K
        partner[tw] = partner[sw] = -1
        is_dirty[dirty] = False
        dirty = np.concatenate([tw, sw])
        is_dirty[dirty] = True
    return tris


class _LazyRows(dict):
    """Rows of a 2-d array as lists, each converted when first asked for (the sequential
    flips touch a few hundred of tens of thousands)."""

    def __init__(self, arr: np.ndarray):
        super().__init__()
        self.arr = arr

    def __missing__(self, k):
        row = self.arr[k].tolist()
        self[k] = row
        return row


def _sequential_flips(X, Y, weight, tris, nb, slot, seed_t, seed_i) -> None:
    """Lawson's flips one edge at a time, from the edges ``(seed_t[k], seed_i[k])`` on, with
    the same predicate as :func:`_incircle` and the same flips as :func:`delaunay_flips`
    (``tris`` is updated in place). A round of vectorised flips costs ~0.1 ms of array calls
    whatever its size; with few candidate edges left, plain Python is faster."""
    T, NB, SL = _LazyRows(tris), _LazyRows(nb), _LazyRows(slot)
    Xs, Ys, Ws = X.tolist(), Y.tolist(), weight.tolist()
    tol = INCIRCLE_TOL
    stack = list(zip(seed_t.tolist(), seed_i.tolist()))
    changed = set()
    budget = MAX_SEQUENTIAL_CHECKS_PER_TRIANGLE * len(tris) + len(stack)
    while stack and budget > 0:
        budget -= 1
        t, i = stack.pop()
        s = NB[t][i]
        if s < 0:
            continue
        i1, i2 = _NEXT[i], _PREV[i]
        Tt = T[t]
        u, v, w = Tt[i], Tt[i1], Tt[i2]
        j = SL[t][i]
        j1, j2 = _NEXT[j], _PREV[j]
        x = T[s][j2]
        xd, yd = Xs[x], Ys[x]
        adx, ady = Xs[u] - xd, Ys[u] - yd
        bdx, bdy = Xs[v] - xd, Ys[v] - yd
        cdx, cdy = Xs[w] - xd, Ys[w] - yd
        ma = bdx * cdy - cdx * bdy
        mb = cdx * ady - adx * cdy
        if ma <= 0.0 or mb <= 0.0:  # a new triangle would not be ccw: no flip (scale >= 0)
            continue
        mc = adx * bdy - bdx * ady
        area_t = mb + ma + mc
        area_s = -mc
        scale = 1e-12 * max(abs(area_t), abs(area_s))
        if mb <= scale or ma <= scale:
            continue
        if area_t > scale and area_s > scale:  # not degenerate: the incircle test decides
            la = adx * adx + ady * ady
            lb = bdx * bdx + bdy * bdy
            lc = cdx * cdx + cdy * cdy
            det = la * ma + lb * mb + lc * mc
            gx = adx + bdx + cdx
            gy = ady + bdy + cdy
            spread = la + lb + lc - 0.25 * (gx * gx + gy * gy)
            if abs(det) <= tol * spread * spread:
                wd = Ws[x]
                if not (Ws[u] - wd) * ma + (Ws[v] - wd) * mb + (Ws[w] - wd) * mc > 0:
                    continue
            elif not det > 0:
                continue
        # flip: t = (u, x, w), s = (x, v, w); the quad's sides v->w (nA), w->u (nB) of t,
        # u->x (nC), x->v (nD) of s
        NBt, SLt, NBs, SLs = NB[t], SL[t], NB[s], SL[s]
        nA, sA, nB, sB = NBt[i1], SLt[i1], NBt[i2], SLt[i2]
        nC, sC, nD, sD = NBs[j1], SLs[j1], NBs[j2], SLs[j2]
        T[t] = [u, x, w]
        T[s] = [x, v, w]
        NB[t], SL[t] = [nC, s, nB], [sC, 2, sB]
        NB[s], SL[s] = [nD, nA, t], [sD, sA, 1]
        if nC >= 0:
            NB[nC][sC], SL[nC][sC] = t, 0
        if nB >= 0:
            NB[nB][sB], SL[nB][sB] = t, 2
        if nD >= 0:
            NB[nD][sD], SL[nD][sD] = s, 0
        if nA >= 0:
            NB[nA][sA], SL[nA][sA] = s, 1
        changed.add(t)
        changed.add(s)
        stack += ((t, 0), (t, 2), (s, 0), (s, 1))
    if changed:
        rows = sorted(changed)
        tris[rows] = [T[k] for k in rows]


def _split_t_junctions(coords: np.ndarray, tris: np.ndarray, owner: np.ndarray, boundary):
    """Split triangles whose edge runs through another vertex (ear clipping can bridge a hole
    along a line of collinear vertices, GEOS's Delaunay triangulation can span three exactly
    collinear vertices); ``boundary`` holds the undirected keys
    ``min * n + max`` of the polygons' own edges. Returns the triangles, edge-to-edge, and
    their owners. Where the coordinates are sorted by x (as :func:`triangulate`'s), each
    edge looks only at the vertices in its x range; after the first pass only the triangles
    a pass added are looked at (a split leaves the other edges matched)."""
    n = len(coords)
    X, Y = coords[:, 0], coords[:, 1]
    by_x = bool(np.all(X[1:] >= X[:-1]))
    first = 0  # the rows to look at: all, then the ones a pass added (the others stay matched)
    for _ in range(8):
        key = np.sort(tris.ravel() * n + tris[:, [1, 2, 0]].ravel())
        u = tris[first:].ravel()
        v = tris[first:, [1, 2, 0]].ravel()
        rkey = v * n + u
        pos = np.minimum(np.searchsorted(key, rkey), len(key) - 1)
        lone = key[pos] != rkey
        lone &= ~_member(np.minimum(u, v) * n + np.maximum(u, v), boundary)
        edges = np.nonzero(lone)[0]
        if len(edges) == 0:
            break
        split = {}
        for e in edges.tolist():
            a, b = int(u[e]), int(v[e])
            dx, dy = X[b] - X[a], Y[b] - Y[a]
            L2 = dx * dx + dy * dy
            # the vertices within the edge's x range (and a margin far above the tolerance):
            # a slice where the coordinates are sorted by x, as triangulate's are
            lo, hi = 0, n
            if by_x:
                pad = 1e-6 * L2**0.5
                lo = int(np.searchsorted(X, min(X[a], X[b]) - pad, side="left"))
                hi = int(np.searchsorted(X, max(X[a], X[b]) + pad, side="right"))
            Xs, Ys = X[lo:hi], Y[lo:hi]
            t = ((Xs - X[a]) * dx + (Ys - Y[a]) * dy) / L2
            off = ((Xs - X[a]) * dy - (Ys - Y[a]) * dx) ** 2 / L2
            on = np.nonzero((t > 1e-12) & (t < 1 - 1e-12) & (off <= 1e-18 * L2))[0]
            if len(on):
                cuts = (on[np.argsort(t[on])] + lo).tolist()
                split.setdefault(first + e // 3, []).append((e % 3, cuts))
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
        first = int(keep.sum())
        tris = np.concatenate([tris[keep], np.array(rows, dtype=np.int64)])
        owner = np.concatenate([owner[keep], np.array(row_owner, dtype=np.int64)])
    return tris, owner


#: polygons with at most this many vertices start from GEOS's Delaunay triangulation
DELAUNAY_START_MAX_VERTICES = 200


def _next_in_rings(sel: np.ndarray, ring_next: np.ndarray) -> np.ndarray:
    """``ring_next`` (index of the next vertex of each ring vertex) restricted to ``sel``."""
    new_index = np.cumsum(sel) - 1
    return new_index[ring_next[sel]]


def _delaunay_start(polys, uniq, ring_ids, ring_poly, ring_next):
    """Triangles of the polygons whose edges all are edges of the (unconstrained) Delaunay
    triangulation of their vertices (GEOS): there, the Delaunay triangles inside the polygon
    are its constrained Delaunay triangulation, up to ties. Returns ``(tris, owner, done)``
    (``done[k]``: polygon k is triangulated)."""
    n = len(uniq)
    done = np.zeros(len(polys), dtype=bool)
    nothing = np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64), done
    try:
        parts, owner = get_parts(shapely.delaunay_triangles(polys))
    except shapely.errors.GEOSException:  # pragma: no cover - GEOS gave up: ear clipping
        return nothing
    if len(parts) == 0:
        return nothing
    xy = shapely.get_coordinates(parts)
    if len(xy) != 4 * len(parts):  # pragma: no cover - not triangles
        return nothing
    xy = xy.reshape(-1, 4, 2)[:, :3, :]
    cz = np.ascontiguousarray(xy.reshape(-1, 2)).view(np.complex128).ravel()
    pos = np.minimum(np.searchsorted(uniq, cz), n - 1)
    eq = (uniq[pos] == cz).reshape(-1, 3)
    exact = eq[:, 0] & eq[:, 1] & eq[:, 2]
    ids = pos.reshape(-1, 3).astype(np.int64)
    ids, owner, xy = ids[exact], owner[exact], xy[exact]
    # a polygon is done when each of its edges is a Delaunay edge (an edge of one of its
    # triangles; those then are edges of the inside triangles too)
    tri_keys = np.concatenate(
        [
            np.minimum(ids[:, i], ids[:, j]) * n + np.maximum(ids[:, i], ids[:, j])
            for i, j in ((0, 1), (1, 2), (2, 0))
        ]
    )
    tri_keys = np.tile(owner, 3) * (n * n) + tri_keys
    ra, rb = ring_ids, ring_ids[ring_next]
    ring_keys = ring_poly * (n * n) + np.minimum(ra, rb) * n + np.maximum(ra, rb)
    tri_keys.sort()
    missing = np.bincount(ring_poly[~_member(ring_keys, tri_keys)], minlength=len(polys))
    done = missing == 0
    sel = np.nonzero(done[owner])[0]
    if len(sel) == 0:
        return nothing
    ids, owner = ids[sel], owner[sel]
    centre = xy[sel].mean(axis=1)
    shapely.prepare(polys)
    inside = shapely.contains_xy(polys[owner], centre[:, 0], centre[:, 1])
    return ids[inside], owner[inside], done


def triangulate(polygons) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constrained Delaunay triangulation of an array of polygons (with holes).

    No Steiner points: every triangle vertex is an input vertex, bit for bit. A polygon whose
    edges are all Delaunay edges of its vertices starts from GEOS's Delaunay triangulation;
    any other is ear-clipped (mapbox earcut). Both are then made (canonically) Delaunay by
    :func:`delaunay_flips`, the polygon's edges being the constraints. Returns ``(coords (n,
    2), triangles (t, 3) vertex ids ccw, part (t,) index of the input polygon)``. Vertex ids
    identify equal coordinates exactly.
    """
    polys = np.asarray(polygons, dtype=object).ravel()
    empty = np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    if len(polys) == 0:
        return empty
    xy, ring_start, ring_end, first_ring, last_ring = _rings(polys)
    if len(xy) == 0:
        return empty
    # exact identity of coordinates; a complex view sorts like rows (x first, then y) and is
    # much faster than np.unique(axis=0)
    flat = np.ascontiguousarray(xy)
    uniq, inv = np.unique(flat.view(np.complex128).ravel(), return_inverse=True)
    coords = np.column_stack([uniq.real, uniq.imag])
    n = len(coords)
    ring_ids = inv.ravel().astype(np.int64)
    ring_next = np.arange(1, len(ring_ids) + 1)
    ring_next[ring_end - 1] = ring_start
    ring_poly = np.repeat(
        np.repeat(np.arange(len(polys)), last_ring - first_ring), ring_end - ring_start
    )
    # small polygons start from GEOS's Delaunay triangulation (fewer flip rounds than from
    # ear clipping); on large ones GEOS's triangulation and the inside test cost more than
    # the flips they save
    n_vert = np.bincount(ring_poly, minlength=len(polys))
    small = np.nonzero(n_vert <= DELAUNAY_START_MAX_VERTICES)[0]
    done = np.zeros(len(polys), dtype=bool)
    tri_list, owner_list = [], []
    if len(small):
        sel = n_vert[ring_poly] <= DELAUNAY_START_MAX_VERTICES
        remap = np.full(len(polys), -1, dtype=np.int64)
        remap[small] = np.arange(len(small))
        t0, o0, d0 = _delaunay_start(
            polys[small], uniq, ring_ids[sel], remap[ring_poly[sel]], _next_in_rings(sel, ring_next)
        )
        tri_list.append(t0)
        owner_list.append(small[o0])
        done[small[d0]] = True
    for k in np.nonzero(~done)[0].tolist():  # ear clipping
        r0, r1 = int(first_ring[k]), int(last_ring[k])
        if r1 <= r0:
            continue
        v0 = int(ring_start[r0])
        ends = (ring_end[r0:r1] - v0).astype(np.uint32)
        ids = mapbox_earcut.triangulate_float64(xy[v0 : int(ring_end[r1 - 1])], ends)
        if len(ids):
            tri_list.append(ring_ids[ids.reshape(-1, 3).astype(np.int64) + v0])
            owner_list.append(np.full(len(ids) // 3, k, dtype=np.int64))
    if not tri_list:
        return empty
    ids = np.concatenate(tri_list)
    owner = np.concatenate(owner_list)
    if len(ids) == 0:
        return empty
    X, Y = coords[:, 0], coords[:, 1]
    cross = _orient(X, Y, ids[:, 0], ids[:, 1], ids[:, 2])
    cw = cross < 0
    ids[cw] = ids[cw][:, ::-1]
    # ear clipping runs edges through collinear vertices, and so does GEOS's Delaunay
    # triangulation where a vertex lies exactly on the segment of two others (its incircle
    # test is not exact): such an edge has no twin
    ra, rb = ring_ids, ring_ids[ring_next]
    boundary = np.unique(np.minimum(ra, rb) * n + np.maximum(ra, rb))
    ids, owner = _split_t_junctions(coords, ids, owner, boundary)
    ids = delaunay_flips(coords, ids)
    cross = _orient(X, Y, ids[:, 0], ids[:, 1], ids[:, 2])
    keep = cross > 0
    ids, owner = ids[keep], owner[keep]
    # canonical order (vertex ids follow the coordinates): each triangle from its smallest id,
    # triangles sorted, so that what comes next does not depend on how the flips started
    first = np.argmin(ids, axis=1)
    ids = ids[np.arange(len(ids))[:, None], (first[:, None] + np.arange(3)) % 3]
    order = np.lexsort((ids[:, 2], ids[:, 1], ids[:, 0]))
    return coords, ids[order], owner[order]


def _interior_edges(tris: np.ndarray, n_vertices: int):
    """Pairs of triangles sharing an edge: (t, s, u, v) with u->v in t and v->u in s."""
    t_idx = np.repeat(np.arange(len(tris)), 3)
    u = tris.ravel()
    v = tris[:, [1, 2, 0]].ravel()
    other = _reverse_edges(u, v, n_vertices)
    if other is None:  # a directed edge twice (not a triangulation)
        key = u * n_vertices + v
        rkey = v * n_vertices + u
        order = np.argsort(key)
        pos = np.searchsorted(key[order], rkey)
        pos = np.minimum(pos, len(order) - 1)
        other = np.where(key[order][pos] == rkey, order[pos], -1)
    sel = (other >= 0) & (u < v)
    return t_idx[sel], t_idx[other[sel]], u[sel], v[sel]


def _mergeable(coords, tris, t, s, u, v, sin_tol: float) -> np.ndarray:
    """Per diagonal ``u -> v`` of the triangles ``t`` (``u -> v``) and ``s`` (``v -> u``):
    False where the quadrilateral of the two turns at ``u`` or ``v`` by a sine of at most
    ``sin_tol`` (relative to the edge lengths, as :func:`hertel_mehlhorn` tests it) and by
    at most 90 degrees. A merge only widens a piece's angle at a vertex, so its turn there
    only falls: such a diagonal fails the test whatever has been merged before (a turn near
    180 degrees, a needle, is left to the test itself)."""
    X, Y = coords[:, 0], coords[:, 1]
    w = tris[t].sum(axis=1) - u - v  # the third vertex of t
    x = tris[s].sum(axis=1) - u - v  # ... and of s
    out = np.ones(len(t), dtype=bool)
    for a, b, c in ((w, u, x), (x, v, w)):  # at u: w -> u -> x; at v: x -> v -> w
        ux, uy = X[b] - X[a], Y[b] - Y[a]
        wx, wy = X[c] - X[b], Y[c] - Y[b]
        cr = ux * wy - uy * wx
        flat = cr <= sin_tol * np.sqrt((ux * ux + uy * uy) * (wx * wx + wy * wy))
        out &= ~(flat & (ux * wx + uy * wy >= 0))
    return out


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
    # a diagonal that the merge of its own two triangles leaves reflex (or flat) at an end
    # point stays so: the pieces only grow, and with them their angles there. Those are
    # dropped at once, vectorised (willow_2010: 2300 of 14 400 diagonals)
    live = _mergeable(coords, tris, t, s, u, v, sin_tol)
    t, s, u, v = t[live], s[live], u[live], v[live]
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
    choice(method, "decomposition", DECOMPOSITIONS)
    coords, tris, owner = triangulate(polygons)
    if method == "triangles":
        pieces = [list(tr) for tr in tris.tolist()]
        return coords, pieces, owner
    pieces, roots = hertel_mehlhorn(coords, tris, sin_tol, return_roots=True)
    return coords, pieces, owner[np.asarray(roots, dtype=np.int64)]
