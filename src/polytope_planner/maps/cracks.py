"""Exact boundaries of the obstacle cell squares of a grid: crack contours.

The union of the obstacle cell squares is a rectilinear region whose boundary runs along the
cell edges (the *cracks* between an obstacle cell and a free one). :func:`crack_rings` traces
those boundaries exactly, vectorised (no per-cell Python loop): every crack is a unit edge of
the vertex lattice, directed with the obstacle on its left; at each lattice vertex the next
edge is the only one leaving it, or, where two obstacle cells touch only at a corner (a
*pinch*), the left turn, so that such cells belong to different rings (obstacles are
4-connected, free space 8-connected). The rings are the cycles of that successor map, found
by pointer jumping; each keeps only its corner vertices.

Everything outside the grid counts as obstacle (a robot never leaves the map), so the free
regions' outer boundaries are rings too. Cell units as in :mod:`polytope_planner.maps.gridmap`
(cell ``(row r, col c)`` covers ``[c, c+1] x [r, r+1]``). Rings with the obstacle on the left
are counter-clockwise around an obstacle and clockwise around free space.

>>> occ = np.zeros((3, 4), bool); occ[1, 1:3] = True
>>> rings = crack_rings(occ)
>>> [r.tolist() for r, ccw in zip(rings.rings, rings.ccw) if ccw]
[[[1.0, 1.0], [3.0, 1.0], [3.0, 2.0], [1.0, 2.0]]]
>>> int(np.count_nonzero(~rings.ccw))  # the map's free region: one clockwise ring
1
"""

import math
from typing import List, NamedTuple, Optional, Sequence

import cv2
import numpy as np
import shapely

__all__ = [
    "CrackRings",
    "EnvelopeIndex",
    "crack_rings",
    "envelope_pairs",
    "free_polygons",
    "obstacle_polygons",
    "segments_meet",
    "simplify_rings",
]

# directions: 0 = +x, 1 = +y, 2 = -x, 3 = -y (y up); a left turn is d + 1 mod 4
_DX = np.array([1, 0, -1, 0])
_DY = np.array([0, 1, 0, -1])
# the cell (column, row offsets from the edge's start) left and right of an edge, by direction
_LEFT_DX = np.array([0, -1, -1, 0])
_LEFT_DY = np.array([0, 0, -1, -1])
_RIGHT_DX = np.array([0, 0, -1, -1])
_RIGHT_DY = np.array([-1, 0, 0, -1])


class CrackRings(NamedTuple):
    """Closed crack rings, corner vertices only (cell units), obstacle on the left."""

    rings: List[np.ndarray]  # (k, 2) float, not closed (first vertex not repeated)
    ccw: np.ndarray  # (n,) bool: counter-clockwise, around an obstacle component
    obstacle: np.ndarray  # (n,) the 4-connected obstacle component on the left (0: outside)
    free: np.ndarray  # (n,) the 8-connected free region on the right (1, 2, ...)
    pinched: np.ndarray  # (n,) the ring passes a pinch vertex (it may touch another ring)
    area: np.ndarray  # (n,) signed area enclosed (cells^2; > 0: ccw)


def _cycles(succ: np.ndarray):
    """``(head, position)`` of every element of the permutation ``succ``: ``head`` the
    smallest element of its cycle, ``position`` the number of steps from the head."""
    n = len(succ)
    head = np.arange(n)
    jump = succ.copy()
    span = 1
    while span < n:
        head = np.minimum(head, head[jump])
        jump = jump[jump]
        span *= 2
    # list ranking with each cycle cut before its head: steps to the cut
    is_head = head == np.arange(n)
    ptr = np.where(is_head[succ], -1, succ)
    to_end = (ptr >= 0).astype(np.int64)
    live = np.nonzero(ptr >= 0)[0]
    while len(live):
        nxt = ptr[live]
        to_end[live] += to_end[nxt]
        ptr[live] = ptr[nxt]
        live = live[ptr[live] >= 0]
    length = np.bincount(head, minlength=n)
    return head, length[head] - 1 - to_end


def crack_rings(obst: np.ndarray) -> CrackRings:
    """The crack rings of a (rows, cols) obstacle mask, the outside of the grid an obstacle."""
    obst = np.asarray(obst, dtype=bool)
    h, w = obst.shape
    P = np.ones((h + 2, w + 2), dtype=bool)
    P[1:-1, 1:-1] = obst
    # horizontal cracks on lattice line y = i - 1 between padded rows i - 1 and i (x: j - 1 .. j)
    hi, hj = np.nonzero(P[1:, :] != P[:-1, :])
    hi = hi + 1
    h_dir = np.where(P[hi, hj], 0, 2)  # obstacle above (row i): +x, else -x
    hx0 = np.where(h_dir == 0, hj - 1, hj)
    hy0 = hi - 1
    # vertical cracks on lattice line x = j - 1 between padded columns j - 1 and j (y: i - 1 .. i)
    vi, vj = np.nonzero(P[:, 1:] != P[:, :-1])
    vj = vj + 1
    v_dir = np.where(P[vi, vj - 1], 1, 3)  # obstacle left (column j - 1): +y, else -y
    vx0 = vj - 1
    vy0 = np.where(v_dir == 1, vi - 1, vi)
    x0 = np.concatenate([hx0, vx0])
    y0 = np.concatenate([hy0, vy0])
    d = np.concatenate([h_dir, v_dir])
    n = len(d)
    empty = np.zeros(0, dtype=np.int64)
    if n == 0:
        return CrackRings([], np.zeros(0, bool), empty, empty, np.zeros(0, bool), np.zeros(0))
    x1, y1 = x0 + _DX[d], y0 + _DY[d]
    # lattice vertex ids (x, y in -1 .. w + 1, -1 .. h + 1)
    stride = w + 3
    start = (y0 + 1) * stride + (x0 + 1)
    end = (y1 + 1) * stride + (x1 + 1)
    # outgoing edges by (start vertex, direction): at most one per pair
    key_out = start * 4 + d
    order = np.argsort(key_out)
    sorted_out = key_out[order]
    # the next edge: the only one leaving the end vertex, or the left turn at a pinch
    n_out = np.bincount(start, minlength=(h + 3) * stride)
    pinch = n_out[end] == 2
    want = np.where(pinch, (d + 1) % 4, -1)
    succ = np.empty(n, dtype=np.int64)
    # single outgoing edge: the one starting at the end vertex (any direction)
    first_at = np.searchsorted(sorted_out, end * 4)  # first outgoing key of that vertex
    succ[~pinch] = order[first_at[~pinch]]
    pk = end[pinch] * 4 + want[pinch]
    succ[pinch] = order[np.searchsorted(sorted_out, pk)]
    head, pos = _cycles(succ)
    seq = np.lexsort((pos, head))
    head_s = head[seq]
    d_s = d[seq]
    prev_d = np.empty_like(d_s)
    # previous edge of the same ring (cyclic): the one before in seq, or the ring's last
    ring_start = np.concatenate(([True], head_s[1:] != head_s[:-1]))
    ring_id = np.cumsum(ring_start) - 1
    starts = np.nonzero(ring_start)[0]
    ends = np.concatenate((starts[1:], [n])) - 1
    prev_d[1:] = d_s[:-1]
    prev_d[starts] = d_s[ends]
    corner = d_s != prev_d
    cx = x0[seq][corner].astype(float)
    cy = y0[seq][corner].astype(float)
    rid = ring_id[corner]
    counts = np.bincount(rid, minlength=len(starts))
    bounds = np.concatenate(([0], np.cumsum(counts)))
    xy = np.column_stack([cx, cy])
    rings = [xy[a:b] for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist())]
    pv = end[pinch]
    pinch_xy = np.unique((pv % stride - 1) + 1j * (pv // stride - 1))
    if len(pinch_xy):  # only a ring through a pinch vertex can pass a vertex twice
        at_pinch = _member(cx + 1j * cy, pinch_xy)
        split = np.bincount(rid[at_pinch], minlength=len(rings)) > 1
        if split.any():
            rings = [
                piece
                for r, sp in zip(rings, split.tolist())
                for piece in (_split_at_pinches(r) if sp else [r])
            ]
    lens = np.array([len(r) for r in rings])
    allv = np.concatenate(rings)
    first_i = np.cumsum(lens) - lens
    nxt_i = np.arange(len(allv)) + 1
    nxt_i[first_i + lens - 1] = first_i
    ring_of = np.repeat(np.arange(len(rings)), lens)
    area2 = np.bincount(
        ring_of,
        weights=allv[:, 0] * allv[nxt_i, 1] - allv[nxt_i, 0] * allv[:, 1],
        minlength=len(rings),
    )
    first = allv[first_i]
    second = allv[first_i + 1]
    # the cells on either side of each ring's first edge: obstacle left, free right
    step = second - first
    ed = np.where(step[:, 0] > 0, 0, np.where(step[:, 1] > 0, 1, np.where(step[:, 0] < 0, 2, 3)))
    ex, ey = first[:, 0].astype(np.int64), first[:, 1].astype(np.int64)
    # cell left of an edge from (x, y) in direction d: for +x the cell above (row y), etc.
    lcol = ex + _LEFT_DX[ed]
    lrow = ey + _LEFT_DY[ed]
    rcol = ex + _RIGHT_DX[ed]
    rrow = ey + _RIGHT_DY[ed]
    _, obst_lab = cv2.connectedComponents(P.view(np.uint8), connectivity=4)
    _, free_lab = cv2.connectedComponents((~P).view(np.uint8), connectivity=8)
    obstacle = obst_lab[lrow + 1, lcol + 1].astype(np.int64)
    obstacle = np.where(obstacle == obst_lab[0, 0], 0, obstacle)
    free = free_lab[rrow + 1, rcol + 1].astype(np.int64)
    pinched = np.zeros(len(rings), dtype=bool)
    if len(pinch_xy):
        hit = _member(allv[:, 0] + 1j * allv[:, 1], pinch_xy)
        pinched[ring_of[hit]] = True
    return CrackRings(rings, area2 > 0, obstacle, free, pinched, 0.5 * area2)


def _member(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """``np.isin(keys, sorted_keys)`` for a sorted, non-empty array (complex keys)."""
    pos = np.minimum(sorted_keys.searchsorted(keys), len(sorted_keys) - 1)
    return sorted_keys[pos] == keys


def _split_at_pinches(ring: np.ndarray) -> List[np.ndarray]:
    """A ring that passes a vertex twice (a pinch), cut there into simple rings (each keeps
    the obstacle on its left: the loop of a pocket comes out clockwise, a hole). One pass
    over the repeated vertices: the ring between two of them is a chunk; a chunk that starts
    where an earlier chunk of the current path starts closes a loop."""
    key = np.ascontiguousarray(ring).view(np.complex128).ravel()
    order = np.argsort(key, kind="stable")
    same = key[order[1:]] == key[order[:-1]]
    if not same.any():
        return [ring]
    rep = np.zeros(len(key), dtype=bool)
    rep[order[1:][same]] = rep[order[:-1][same]] = True
    cut = np.nonzero(rep)[0]
    # rotate so that the ring starts at a repeated vertex: every chunk starts at one
    ring = np.roll(ring, -int(cut[0]), axis=0)
    key = np.roll(key, -int(cut[0]))
    cut = (cut - cut[0]).tolist() + [len(key)]
    out: List[np.ndarray] = []
    path: List[int] = []  # chunk numbers
    start_of: dict = {}  # vertex key -> its position in path
    for m in range(len(cut) - 1):
        k = key[cut[m]]
        j = start_of.get(k)
        if j is not None:
            loop = np.concatenate([ring[cut[c] : cut[c + 1]] for c in path[j:]])
            out.append(_corners_only(loop))
            for c in path[j:]:
                start_of.pop(key[cut[c]], None)
            del path[j:]
        start_of[k] = len(path)
        path.append(m)
    out.append(_corners_only(np.concatenate([ring[cut[c] : cut[c + 1]] for c in path])))
    return [r for r in out if len(r) >= 3]


def _corners_only(ring: np.ndarray) -> np.ndarray:
    """The ring without vertices where it goes straight on (axis-aligned rings)."""
    prev = _before(ring)
    nxt = _after(ring)
    cross = (ring[:, 0] - prev[:, 0]) * (nxt[:, 1] - ring[:, 1]) - (ring[:, 1] - prev[:, 1]) * (
        nxt[:, 0] - ring[:, 0]
    )
    return ring[cross != 0]


def obstacle_polygons(obst: np.ndarray, include_outside: bool = False) -> np.ndarray:
    """The union of the obstacle cell squares as valid polygons: one per 4-connected obstacle
    component inside the grid (holes = the free space inside it). The components that touch
    the outside are part of it; with ``include_outside`` it comes first, as the one-cell
    frame around the grid with those components, its holes the free regions."""
    cr = crack_rings(obst)
    h, w = np.shape(obst)
    shells: dict = {}
    holes: dict = {}
    pinched: dict = {}
    for r, k, c, pc in zip(cr.rings, cr.obstacle.tolist(), cr.ccw.tolist(), cr.pinched.tolist()):
        (shells if c else holes).setdefault(k, []).append(r)
        pinched[k] = pinched.get(k, False) or pc
    if include_outside:
        frame = np.array([[-1.0, -1.0], [w + 1.0, -1.0], [w + 1.0, h + 1.0], [-1.0, h + 1.0]])
        shells[0] = [frame]
    else:
        shells.pop(0, None)
    polys, check = [], []
    for k in sorted(shells):
        new = _with_holes(shells[k], holes.get(k, []))
        polys += new
        check += [pinched.get(k, False)] * len(new)
    return _repaired(polys, check)


def free_polygons(obst: np.ndarray) -> np.ndarray:
    """The free cells of the grid as valid polygons: per 8-connected free region its outer
    boundary (the clockwise rings, reversed) with the obstacles inside it as holes; a region
    pinched at a corner comes in parts that touch there."""
    cr = crack_rings(obst)
    shells: dict = {}
    holes: dict = {}
    pinched: dict = {}
    for r, f, c, pc in zip(cr.rings, cr.free.tolist(), cr.ccw.tolist(), cr.pinched.tolist()):
        (holes if c else shells).setdefault(f, []).append(r[::-1])
        pinched[f] = pinched.get(f, False) or pc
    polys, check = [], []
    for f in sorted(shells):
        new = _with_holes(shells[f], holes.get(f, []))
        polys += new
        check += [pinched.get(f, False)] * len(new)
    return _repaired(polys, check)


def _with_holes(shells: List[np.ndarray], holes: List[np.ndarray]) -> List:
    """Polygons of the shell rings with each hole in the shell that covers it."""
    if len(shells) == 1:
        return [shapely.Polygon(shells[0], holes)]
    outer = _polygons(shells)
    inner = _polygons(holes)
    owner = np.zeros(len(holes), dtype=np.int64)
    for i, o in enumerate(outer):
        owner[shapely.covers(o, inner)] = i
    return [
        shapely.Polygon(sh, [hl for hl, ow in zip(holes, owner.tolist()) if ow == i])
        for i, sh in enumerate(shells)
    ]


def _repaired(polys, check) -> np.ndarray:
    """Polygons as an array; those with a ring through a pinch (``check``) made valid by
    GEOS where they are not (a hole touching its shell at two pinches: the interior falls
    apart there)."""
    out = np.array(polys, dtype=object)
    bad = np.array(check, dtype=bool)
    if bad.any():
        bad[bad] = ~shapely.is_valid(out[bad])
        if bad.any():
            out[bad] = shapely.make_valid(out[bad])
    return out


#: the buffer of the enclosure check of :func:`simplify_rings`
_NUDGE = dict(join_style="mitre", mitre_limit=5.0)


def simplify_rings(
    rings: Sequence[np.ndarray],
    eps: float,
    tol: float = 1e-9,
    push: float = 0.0,
    protect: Optional[Sequence[np.ndarray]] = None,
    radius: float = 0.0,
    loss: float = math.inf,
) -> List[np.ndarray]:
    """Ramer-Douglas-Peucker on closed rings, one-sided: every ring only grows its obstacle.

    With the obstacle on the left (as :func:`crack_rings` gives them), a chord may skip
    vertices that lie on its left (inside the obstacle, up to ``eps``) but none more than
    ``tol`` on its right: the simplified ring encloses the original obstacle, so the free
    space only shrinks, by at most ``eps``. A 45-degree staircase becomes the line through
    its outer corners (its inner corners are 0.71 cell inside). With ``push > 0`` a chord may
    also pass up to ``push`` left of skipped vertices (an irregular staircase's outer
    corners); it is then moved right until it passes through the outermost one, and the
    vertices become the crossings of consecutive moved chords. All rings at once: each round
    splits every span that has a violating vertex at its worst one (Ramer-Douglas-Peucker's
    recursion, vectorised by rounds). Rings of 3 vertices or fewer are kept as they are; a
    ring that the result would not enclose (a chord cutting across another part of a thin,
    bent ring) is kept too.

    ``protect`` (per ring, a boolean per vertex) marks vertices that are always kept where
    they are (the narrow passages of the free space): the chords next to them are not
    pushed. With ``radius > 0`` a chord is also split where the
    free space eroded by ``radius`` would lose more than ``loss`` (cells) by it: the chord's
    offset is compared with the discs of radius ``radius`` around the skipped vertices and
    the midpoints of the skipped edges (:func:`_eroded_loss`), so a staircase (outer corners
    a cell or two apart) still becomes one line, but a long wall with a one-cell step or a
    shallow staircase (runs longer than about ``sqrt(2 radius loss)``) is kept.
    """
    out = [np.asarray(r, dtype=float) for r in rings]
    todo = [k for k, r in enumerate(out) if len(r) > 4]
    if not todo:
        return out
    lens = np.array([len(out[k]) for k in todo])
    offs = np.concatenate(([0], np.cumsum(lens)))
    xy = np.concatenate([out[k] for k in todo])
    # anchors, always kept: each ring's first and middle vertex and the vertices a ring
    # passes twice (pinches: no chord may cross them); spans (a, b) between consecutive
    # anchors as global vertex indices, the last one wrapping (b = its index + ring length)
    ring_of = np.repeat(np.arange(len(todo)), lens)
    first = offs[:-1]
    keep = np.zeros(len(xy), dtype=bool)
    keep[first] = keep[first + lens // 2] = True
    guard = np.zeros(len(xy), dtype=bool)
    if protect is not None:
        guard = np.concatenate([np.asarray(protect[k], dtype=bool) for k in todo])
        keep |= guard
    key = np.stack([ring_of.astype(float), xy[:, 0], xy[:, 1]], axis=1)
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))
    eq = key[order[1:]] == key[order[:-1]]
    same = eq[:, 0] & eq[:, 1] & eq[:, 2]
    keep[order[1:][same]] = keep[order[:-1][same]] = True
    anchor = np.nonzero(keep)[0]
    a_ring = ring_of[anchor]
    nxt = np.concatenate((anchor[1:], [0]))
    last = np.concatenate((a_ring[1:] != a_ring[:-1], [True]))
    nxt[last] = first[a_ring[last]] + lens[a_ring[last]]  # wrap to the ring's first vertex
    a, b = anchor, nxt
    rlen = lens[a_ring]
    rbase = first[a_ring]
    # the rings' own edges: a chord must not touch its ring outside its span
    nxt_v = np.arange(len(xy)) + 1
    nxt_v[offs[1:] - 1] = offs[:-1]
    edges = _edge_index(xy, nxt_v)
    edge_pos = np.arange(len(xy)) - first[ring_of]
    while len(a):
        n = b - a - 1  # skipped vertices per span
        has = n > 0
        a, b, rlen, rbase, n = a[has], b[has], rlen[has], rbase[has], n[has]
        if len(a) == 0:
            break
        # (array methods, not the numpy functions: their wrappers cost more than the work
        # on a small sub-grid's rings, round after round)
        span = np.arange(len(a)).repeat(n)
        starts = n.cumsum() - n  # every span has a skipped vertex: reduceat per span
        step = np.arange(len(span)) - starts.repeat(n) + 1
        idx_raw = a.repeat(n) + step  # may pass the ring's end: wrap
        base, ln = rbase.repeat(n), rlen.repeat(n)
        idx = base + (idx_raw - base) % ln
        pa = xy[rbase + (a - rbase) % rlen][span]
        pb = xy[rbase + (b - rbase) % rlen][span]
        d = pb - pa
        L = np.hypot(d[:, 0], d[:, 1])
        L = np.where(L > 0, L, 1.0)
        q = xy[idx] - pa
        right = (q[:, 0] * d[:, 1] - q[:, 1] * d[:, 0]) / L  # > 0: right of a -> b
        # distance to the chord segment (not its line) bounds the loss by eps
        t = np.minimum(np.maximum((q[:, 0] * d[:, 0] + q[:, 1] * d[:, 1]) / (L * L), 0.0), 1.0)
        off = np.hypot(q[:, 0] - t * d[:, 0], q[:, 1] - t * d[:, 1])
        # no push next to a protected vertex: it stays where it is
        ia = rbase + (a - rbase) % rlen
        ib = rbase + (b - rbase) % rlen
        slack = np.where(guard[ia] | guard[ib], tol, max(tol, push))
        v_push = right - slack[span]
        viol = np.maximum(v_push, off - eps)
        if radius > 0 and math.isfinite(loss):
            along = (q[:, 0] * d[:, 0] + q[:, 1] * d[:, 1]) / L
            lost = _eroded_loss(span, starts, along, right, L, radius)
            worst = np.maximum.reduceat(viol, starts)
            # split where the plain rule would (the vertex farthest out, else the farthest
            # in), and a span that only loses too much at its worst loss
            only_loss = (worst <= 0)[span]
            viol = np.where(only_loss, lost - loss, viol)
        worst = np.maximum.reduceat(viol, starts)
        bad = worst > 0
        cross = _crossing_spans(
            (~bad).nonzero()[0], a, b, n, rlen, rbase, xy, edges, ring_of, edge_pos
        )
        if len(cross):  # split those at their vertex farthest from the chord
            bad[cross] = True
            score = np.where(np.isin(span, cross), off, viol)
            worst[cross] = -np.inf
            np.maximum.at(worst, span, np.where(np.isin(span, cross), score, -np.inf))
            viol = score
        if not bad.any():
            break
        # the worst vertex of each bad span: first position where viol == worst
        hit = bad[span] & (viol == worst[span])
        first_hit = np.full(len(a), -1)
        pos = hit.nonzero()[0]
        first_hit[span[pos[::-1]]] = pos[::-1]
        sel = bad.nonzero()[0]
        m_raw = idx_raw[first_hit[sel]]
        keep[idx[first_hit[sel]]] = True
        a = np.concatenate([a[sel], m_raw])
        b = np.concatenate([m_raw, b[sel]])
        rlen = np.concatenate([rlen[sel], rlen[sel]])
        rbase = np.concatenate([rbase[sel], rbase[sel]])
    if push > 0:
        simple = _pushed(xy, keep, offs)
    else:
        simple = [xy[offs[j] : offs[j + 1]][keep[offs[j] : offs[j + 1]]] for j in range(len(todo))]
    # a chord can still cut across another part of its ring (a thin, bent ring): where the
    # simplified ring is not valid or does not enclose the original obstacle, keep the ring
    orig = _polygons([out[k] for k in todo])
    ok = np.array([len(r) >= 3 for r in simple])
    new = np.full(len(todo), None, dtype=object)
    new[ok] = _polygons([r for r, g in zip(simple, ok) if g])
    valid = ok.copy()
    valid[ok] = shapely.is_valid(new[ok])
    ccw = np.bincount(ring_of, weights=_cross_next(xy, nxt_v), minlength=len(todo)) > 0
    grow, shrink = valid & ccw, valid & ~ccw
    fine = ~ok & ~ccw  # a free ring that vanished: its region is lost, conservatively
    # (mitre joins: a vertex per vertex, a fifth of the round buffer's cost; within 5e-9)
    fine[grow] = shapely.covers(shapely.buffer(new[grow], 1e-9, **_NUDGE), orig[grow])
    fine[shrink] = shapely.covers(shapely.buffer(orig[shrink], 1e-9, **_NUDGE), new[shrink])
    for j, k in enumerate(todo):
        if fine[j]:
            out[k] = simple[j]
    return out


def _eroded_loss(span, starts, along, right, L, r) -> np.ndarray:
    """Per skipped vertex (grouped by ``span``, in ring order): an estimate of how far the
    chord's offset by ``r`` lies inside the offset of the skipped part of the ring, at the
    vertex and at the midpoints of its two edges (cells). ``starts``: the first position of
    each span (none is empty).

    In chord coordinates (``along`` the chord, depth ``h`` into the obstacle after the chord
    is pushed out past the vertices ``right`` of it), the offset of the ring at ``t`` is the
    envelope of the discs around its points: the loss is ``min_s h(s) + r - sqrt(r^2 -
    (t - s)^2)``, here over the vertex, its neighbours (the chord's ends for the first and
    last) and the edge midpoints nearby.
    """
    shift = np.maximum(np.maximum.reduceat(right, starts), 0.0)
    h = shift[span] - right  # depth into the obstacle, >= 0
    first = np.concatenate(([True], span[1:] != span[:-1]))
    last = np.concatenate((span[1:] != span[:-1], [True]))
    # the neighbours in ring order, the chord's ends (depth = shift) at the span's ends
    tp = np.where(first, 0.0, _before(along))
    hp = np.where(first, shift[span], _before(h))
    tn = np.where(last, L[span], _after(along))
    hn = np.where(last, shift[span], _after(h))
    # the edge midpoints into and out of the vertex
    tm1, hm1 = 0.5 * (tp + along), 0.5 * (hp + h)
    tm2, hm2 = 0.5 * (along + tn), 0.5 * (h + hn)
    # the discs (centre tc at depth hc) at the points t: at the vertex (2), at the midpoint
    # in (3) and out (3), in one evaluation
    tc = np.concatenate([tp, tn, tp, along, tn, along, tn, tp]).reshape(8, -1)
    hc = np.concatenate([hp, hn, hp, h, hn, h, hn, hp]).reshape(8, -1)
    t = np.concatenate([along, along, tm1, tm1, tm1, tm2, tm2, tm2]).reshape(8, -1)
    r2 = r * r
    x2 = (t - tc) ** 2
    disc = np.where(x2 < r2, hc + r - np.sqrt(np.maximum(r2 - x2, 0.0)), np.inf)
    at_v = np.minimum(h, np.minimum(disc[0], disc[1]))
    m_in = np.minimum(hm1, disc[2:5].min(axis=0))
    m_out = np.minimum(hm2, disc[5:8].min(axis=0))
    return np.maximum.reduce([at_v, m_in, m_out])


def _before(x: np.ndarray) -> np.ndarray:
    """``x`` shifted by one place: ``out[i] = x[i - 1]`` (cyclic), ``np.roll(x, 1)`` without
    its per-call overhead (the rounds of :func:`simplify_rings` call it thousands of times)."""
    out = np.empty_like(x)
    out[1:] = x[:-1]
    out[:1] = x[-1:]
    return out


def _after(x: np.ndarray) -> np.ndarray:
    """``out[i] = x[i + 1]`` (cyclic), ``np.roll(x, -1)``."""
    out = np.empty_like(x)
    out[:-1] = x[1:]
    out[-1:] = x[:1]
    return out


def _crossing_spans(cand, a, b, n, rlen, rbase, xy, edges, ring_of, edge_pos) -> np.ndarray:
    """The spans among ``cand`` whose chord touches an edge of its own ring outside the span
    (the edges it skips and the two at its ends may touch it). ``edges``: the rings' edges
    as :func:`_edge_index` gives them."""
    if len(cand) == 0:
        return cand
    ca = rbase[cand] + (a[cand] - rbase[cand]) % rlen[cand]
    cb = rbase[cand] + (b[cand] - rbase[cand]) % rlen[cand]
    if isinstance(edges, shapely.STRtree):
        chords = shapely.linestrings(np.concatenate([xy[ca], xy[cb]], axis=1).reshape(-1, 2, 2))
        ci, ei = edges.query(chords, predicate="intersects")
        same = ring_of[ei] == ring_of[ca[ci]]
        ci, ei = ci[same], ei[same]
    else:  # lattice rings: the exact test on the pairs of overlapping bounds
        index, nxt_v = edges
        p, q = xy[ca], xy[cb]
        ci, ei = index.query(np.minimum(p, q), np.maximum(p, q))
        same = ring_of[ei] == ring_of[ca[ci]]
        ci, ei = ci[same], ei[same]
        meet = segments_meet(p[ci], q[ci], xy[ei], xy[nxt_v[ei]])
        ci, ei = ci[meet], ei[meet]
    ln = rlen[cand][ci]
    p = (edge_pos[ei] - (a[cand][ci] - rbase[cand][ci]) % ln) % ln
    nn = n[cand][ci]
    inside = (p <= nn) | (p == ln - 1) | (p == nn + 1)
    return cand[np.unique(ci[~inside])]


#: the bucket side (cells) of the :class:`EnvelopeIndex` of :func:`simplify_rings`' chords
_BUCKET_CELLS = 4.0
#: coordinates (integers) below this in magnitude make exact orientation tests in float64
_EXACT_COORD = 2.0**24


def _edge_index(xy: np.ndarray, nxt_v: np.ndarray):
    """The edges ``xy[i] -> xy[nxt_v[i]]`` for :func:`_crossing_spans`: on an integer
    lattice (crack rings) their bounds (the tests are exact there, :func:`segments_meet`),
    else an STRtree of them (GEOS's predicate)."""
    w = xy[nxt_v]
    if len(xy) and np.array_equal(xy, np.rint(xy)) and np.abs(xy).max() < _EXACT_COORD:
        return EnvelopeIndex(np.minimum(xy, w), np.maximum(xy, w), _BUCKET_CELLS), nxt_v
    return shapely.STRtree(shapely.linestrings(np.stack([xy, w], axis=1)))


def segments_meet(p1, p2, q1, q2) -> np.ndarray:
    """Per row, whether the closed segments ``p1 p2`` and ``q1 q2`` ((n, 2) each) share a
    point (touching and collinear overlap included; a segment may be a point), as GEOS's
    ``intersects`` of the two line strings: the sign tests of the four orientations, and
    the bounds where all four are zero. Exact for integer coordinates below ``2**24`` in
    magnitude (the products stay below ``2**53``). (GEOS's answer for a zero-length line
    string depends on its version: 3.11 finds it at the other's end points only, 3.14
    nowhere; here a point meets the segments through it, so that a chord between the two
    passes of a ring through a pinch counts as touching the ring there.)

    >>> P = np.array([[0.0, 0.0]]); Q = np.array([[2.0, 2.0]])
    >>> segments_meet(P, Q, np.array([[0.0, 2.0]]), np.array([[2.0, 0.0]])).tolist()
    [True]
    >>> segments_meet(P, Q, np.array([[3.0, 3.0]]), np.array([[4.0, 4.0]])).tolist()
    [False]
    """

    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    o1 = np.sign(orient(p1, p2, q1))
    o2 = np.sign(orient(p1, p2, q2))
    o3 = np.sign(orient(q1, q2, p1))
    o4 = np.sign(orient(q1, q2, p2))
    cross = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    flat = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    lo_p, hi_p = np.minimum(p1, p2), np.maximum(p1, p2)
    lo_q, hi_q = np.minimum(q1, q2), np.maximum(q1, q2)
    overlap = (lo_p[:, 0] <= hi_q[:, 0]) & (lo_q[:, 0] <= hi_p[:, 0])
    overlap &= (lo_p[:, 1] <= hi_q[:, 1]) & (lo_q[:, 1] <= hi_p[:, 1])
    return cross & (~flat | overlap)


class EnvelopeIndex:
    """Boxes ``[elo[j], ehi[j]]`` ((n, 2) corners) in square buckets of side ``cell``, for
    the pairs of :meth:`query`: an STRtree's envelope query, vectorised, for boxes of about
    ``cell`` (a box is registered in every bucket that its bounds meet; cheap while they are
    few buckets long: the segments of crack rings)."""

    def __init__(self, elo: np.ndarray, ehi: np.ndarray, cell: float):
        self.elo, self.ehi, self.cell = elo, ehi, float(cell)
        self.n = len(elo)
        if self.n == 0:
            return
        self.origin = elo.min(axis=0)
        self.e0, e1 = self._cells(elo), self._cells(ehi)
        self.top = e1.max(axis=0)  # the largest bucket coordinates
        self.width = int(self.top[0]) + 1
        item, key = self._register(self.e0, e1)
        order = key.argsort(kind="stable")
        self.item, self.key = item[order], key[order]
        # (1-d columns: gathers from them are several times faster than from (n, 2) arrays)
        (self.x0, self.y0), (self.x1, self.y1) = (
            np.ascontiguousarray(elo.T),
            np.ascontiguousarray(ehi.T),
        )

    def _cells(self, a):
        return np.floor((a - self.origin) / self.cell).astype(np.int64)

    def _register(self, c0, c1):
        """(item, bucket key) of every bucket from ``c0`` to ``c1`` (inclusive) per row."""
        nx = c1[:, 0] - c0[:, 0] + 1
        cnt = nx * (c1[:, 1] - c0[:, 1] + 1)
        item = np.arange(len(c0)).repeat(cnt)
        k = np.arange(len(item)) - (cnt.cumsum() - cnt).repeat(cnt)
        nxi = nx[item]
        return item, (c0[item, 1] + k // nxi) * self.width + c0[item, 0] + k % nxi

    def query(self, lo: np.ndarray, hi: np.ndarray):
        """All pairs ``(i, j)`` of a box ``[lo[i], hi[i]]`` and an indexed box ``j`` that
        meet, their boundaries included (what an STRtree of the indexed boxes queried with
        the boxes returns, grouped by ``i``). A pair is reported in the bucket of the lower
        left corner of the two boxes' intersection only (no pair twice)."""
        empty = np.zeros(0, dtype=np.int64)
        if len(lo) == 0 or self.n == 0:
            return empty, empty
        # the buckets of the boxes, clipped to those of the index (none is outside them)
        b0 = np.maximum(self._cells(lo), 0)
        b1 = np.minimum(self._cells(hi), self.top)
        ok = (b0[:, 0] <= b1[:, 0]) & (b0[:, 1] <= b1[:, 1])
        rows = np.nonzero(ok)[0]
        b_item, b_key = self._register(b0[rows], b1[rows])
        b_item = rows[b_item]
        first = self.key.searchsorted(b_key)
        n = self.key.searchsorted(b_key, side="right") - first
        pi = b_item.repeat(n)
        ej = self.item[np.arange(len(pi)) - (n.cumsum() - n - first).repeat(n)]
        (lx, ly), (hx, hy) = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
        # the boxes meet ...
        hit = (lx[pi] <= self.x1[ej]) & (self.x0[ej] <= hx[pi])
        hit &= (ly[pi] <= self.y1[ej]) & (self.y0[ej] <= hy[pi])
        pi, ej, key = pi[hit], ej[hit], b_key.repeat(n)[hit]
        # ... and this bucket holds the lower left corner of their intersection (floor is
        # monotone: its bucket is the larger of the two lower left buckets)
        cx = np.maximum(b0[pi, 0], self.e0[ej, 0])
        cy = np.maximum(b0[pi, 1], self.e0[ej, 1])
        own = cy * self.width + cx == key
        return pi[own], ej[own]


def envelope_pairs(lo, hi, elo, ehi, cell: float):
    """All pairs ``(i, j)`` of a box ``[lo[i], hi[i]]`` and a box ``[elo[j], ehi[j]]`` ((n,
    2) corners) that meet, their boundaries included: :meth:`EnvelopeIndex.query` of the
    second boxes in buckets of side ``cell``."""
    return EnvelopeIndex(elo, ehi, cell).query(lo, hi)


def _pushed(xy: np.ndarray, keep: np.ndarray, offs: np.ndarray) -> List[np.ndarray]:
    """The kept vertices' chords, each moved right (out of the obstacle) until no skipped
    vertex is right of it; the ring's vertices are the crossings of consecutive chords (two
    points where consecutive chords are nearly parallel). All rings at once (``offs``: the
    rings' start offsets in ``xy``, and the end), bit for bit what a loop over the rings
    gives (willow_2010: 10 ms instead of 90)."""
    n_r = len(offs) - 1
    lens = np.diff(offs)
    ring_of = np.arange(n_r).repeat(lens)
    K = np.nonzero(keep)[0]  # global kept indices, ring by ring
    kr = ring_of[K]
    n_k = np.bincount(kr, minlength=n_r)
    k_first = n_k.cumsum() - n_k
    pos = np.arange(len(K)) - k_first[kr]
    last = pos + 1 == n_k[kr]
    nxt = np.where(last, k_first[kr], np.arange(len(K)) + 1)
    prv = np.where(pos == 0, k_first[kr] + n_k[kr] - 1, np.arange(len(K)) - 1)
    a = xy[K]
    d = xy[K[nxt]] - a
    L = np.hypot(d[:, 0], d[:, 1])
    L = np.where(L > 0, L, 1.0)
    nrm = np.column_stack([d[:, 1], -d[:, 0]]) / L[:, None]  # right normal
    # the largest right offset of each chord's skipped vertices
    ln = lens[kr]
    gaps = (K[nxt] - K) % ln
    gaps[gaps == 0] = ln[gaps == 0]
    cnt = gaps - 1
    span = np.arange(len(K)).repeat(cnt)
    step = np.arange(len(span)) - (cnt.cumsum() - cnt).repeat(cnt) + 1
    base = offs[kr][span]
    idx = base + (K[span] - base + step) % ln[span]
    off = np.einsum("ij,ij->i", xy[idx] - a[span], nrm[span])
    shift = np.zeros(len(K))
    np.maximum.at(shift, span, off)
    # chord i: nrm_i . x = c_i with c_i = nrm_i . a_i + shift_i; vertex i between i-1, i
    c = np.einsum("ij,ij->i", a, nrm) + shift
    pn, pc = nrm[prv], c[prv]
    det = pn[:, 0] * nrm[:, 1] - pn[:, 1] * nrm[:, 0]
    moved = (shift > 0) | (shift[prv] > 0)
    cross = moved & (np.abs(det) > 0.1)
    two = moved & ~cross  # nearly parallel: the vertex moved onto each chord
    sdet = np.where(cross, det, 1.0)
    first = a.copy()
    first[cross, 0] = ((pc * nrm[:, 1] - c * pn[:, 1]) / sdet)[cross]
    first[cross, 1] = ((pn[:, 0] * c - nrm[:, 0] * pc) / sdet)[cross]
    onto_p = a + pn * (pc - np.einsum("ij,ij->i", pn, a))[:, None]
    onto_c = a + nrm * (c - np.einsum("ij,ij->i", nrm, a))[:, None]
    first[two] = onto_p[two]
    # each kept vertex's point, and after it the second one of the parallel pairs
    pts = np.concatenate([first, onto_c[two]])
    at = np.concatenate([np.arange(len(K)), np.nonzero(two)[0]])
    pts = pts[np.argsort(at, kind="stable")]
    per_ring = np.bincount(kr, weights=1 + two, minlength=n_r).astype(np.int64)
    ends = np.cumsum(per_ring).tolist()
    return [pts[e - m : e] for e, m in zip(ends, per_ring.tolist())]


def _polygons(rings) -> np.ndarray:
    """One polygon per ring (each of >= 3 vertices, not closed)."""
    if not rings:
        return np.zeros(0, dtype=object)
    lens = [len(r) for r in rings]
    idx = np.repeat(np.arange(len(rings)), lens)
    return shapely.polygons(shapely.linearrings(np.concatenate(rings), indices=idx))


def _cross_next(xy: np.ndarray, nxt: np.ndarray) -> np.ndarray:
    """Per vertex of stacked rings (``nxt``: the index of the next vertex of its ring), its
    term of the shoelace formula: their sum over a ring is twice its signed area."""
    return xy[:, 0] * xy[nxt, 1] - xy[nxt, 0] * xy[:, 1]
