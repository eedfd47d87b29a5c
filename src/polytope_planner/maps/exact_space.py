"""The free space eroded by exactly ``o_p`` from the obstacle cell squares, conservatively.

Every obstacle cell is its square (:mod:`~polytope_planner.maps.cracks` traces their union
exactly), grown by a disc of radius ``r = o_p``; everything outside the map is an obstacle.
The result is inside that exact eroded free space (every point at least ``r`` from every
obstacle square, up to floating point) and close to it:

1. *contours*: the crack rings of the obstacle mask (obstacle on the left), and the *necks*
   of the free space (:func:`necks`): pairs of obstacle features (corner-corner,
   corner-edge) that face each other a little more than ``2 r`` apart, where the eroded free
   space is a narrow passage;
2. *rdp*: one-sided Ramer-Douglas-Peucker (:func:`~polytope_planner.maps.cracks.
   simplify_rings`): chords may only move into the free space, by at most ``eps``; a
   staircase becomes the line through its outer corners. The tolerance adapts: the vertices
   at necks are kept (no simplification there), and a chord whose offset would lose more than
   ``LOSS_CELLS`` of the eroded free space (a long wall with a one-cell step, a shallow
   staircase, a concave corner) is split;
3. *polygons*: at each convex obstacle corner (a left turn of a ring) a tiny fan of
   tangents of a circle of radius ``FAN_CELLS`` (:func:`_fanned`); at a neck one tangent is
   perpendicular to the neck, so that the passage keeps its exact width there; the number of
   tangents per corner is what ``arc_tolerance`` asks for at the necks, and elsewhere as few
   as a per-map loss budget allows (:func:`arc_segments`, ``ARC_SHARE``, ``COARSE_ARC``); a
   corner whose cap another obstacle cell's grown disc covers (:func:`covered_caps`) gets
   one tangent per right angle, necks or not: it costs no area, and its fan vanishes in the
   union (fewer vertices to offset, and more budget for the visible arcs);
4. *offset*: the free regions' outer rings shrunk and the obstacle rings grown by ``r`` with
   mitre joins: every straight side is offset exactly, and each fan becomes the cap of its
   corner, the tangents of the circle of radius ``r + FAN_CELLS`` (the arc approximated from
   outside, at most ``arc_tol`` beyond it); a convex obstacle ring (a
   cell, a rectangle) is grown without an offset (:func:`grown_convex`: its fan of that
   radius), and a shell of many vertices is shrunk tile by tile (:func:`eroded_tiles`);
5. *difference*: each free region (a clockwise ring) minus the grown obstacles inside it,
   and *clean* as in :mod:`~polytope_planner.maps.free_space`.

Cell units, as :func:`~polytope_planner.maps.free_space.eroded_regions` (same result type).
"""

import math
from typing import List, NamedTuple, Optional, Sequence

import cv2
import numpy as np
import shapely

from ..options import MapBuildOptions
from ..timing import Stopwatch
from . import geos_threads
from .cracks import crack_rings, envelope_pairs, simplify_rings
from .free_space import CellFreeSpace, _clean, _threshold, no_region_error, subtract_owned
from .gridmap import GridMap

__all__ = [
    "NeckDirs",
    "Necks",
    "arc_loss",
    "arc_segments",
    "covered_caps",
    "crack_length",
    "exact_regions",
    "free_area_estimate",
    "loss_bound",
    "necks",
]

#: one-sided simplification: chords move at most this far into the free space (cells); 1.5
#: cells turn staircases of any slope into lines through their outer corners
SIMPLIFY_CELLS = 1.5
#: chords may pass this far outside skipped vertices and are then moved out (cells)
PUSH_CELLS = 0.5
#: a chord may lose at most this much of the eroded free space (cells, estimated): this share
#: of the map's mean free width (eroded free area / obstacle boundary length), within
#: ``[LOSS_MIN_CELLS, SIMPLIFY_CELLS]``; narrow maps keep their walls' details, open ones
#: (whose walls hold little of the area) simplify more
LOSS_SHARE = 0.02
LOSS_MIN_CELLS = 0.1
#: the arcs may lose up to this share of the eroded free area (:func:`free_area_estimate`;
#: the loss estimated as if no cap were covered, :func:`arc_loss`, about twice the true one),
#: spent where it saves the most fan vertices (:func:`arc_segments`); where ``arc_tolerance``
#: alone loses that much, nothing more. Every fan's corners stay within ``COARSE_ARC`` r of
#: its arc (0.0824 r: a right angle in two segments, 45 degrees in one) and the corners at
#: necks keep ``arc_tolerance``
ARC_SHARE = 0.008
COARSE_ARC = 0.0824
#: a cap counts as hidden by an obstacle cell when it is this much (cells) inside the cell's
#: disc (:func:`covered_caps`): its corners stay clear of the free space's boundary
CAP_MARGIN = 1e-3
#: the radius of the tiny tangent fans put at convex corners before the mitre offset (cells)
FAN_CELLS = 1e-4
#: mitre limit of the offsets (the fans' corners turn by less than 30 degrees)
MITRE_LIMIT = 10.0
#: shells with more vertices (fans included) than this are shrunk tile by tile
#: (:func:`eroded_tiles`), tiles of about this many vertices
TILE_VERTICES = 2500
#: angles (radians) within this of a cone's edge count as inside it
_ANGLE_TOL = 1e-9
#: the bounds of a corner's cone (:func:`necks`) grown by this much (cells), for the
#: directions that :data:`_ANGLE_TOL` lets in
CONE_MARGIN = 1e-6


class NeckDirs(NamedTuple):
    """Directions of the necks at convex corners (:func:`_neck_corners`): one row per corner
    and direction, by corner."""

    key: np.ndarray  # (k,) sorted packed (ring, vertex) keys of the corners (:func:`_key`)
    angle: np.ndarray  # (k,) a neck's direction from the corner (radians)


class Necks(NamedTuple):
    """The necks of a set of rings (see :func:`necks`)."""

    protect: List[np.ndarray]  # per ring: a boolean per vertex, kept by the simplification
    corner: np.ndarray  # (k,) global vertex index (rings stacked) of a convex corner ...
    angle: np.ndarray  # (k,) ... and the direction (radians) of the neck from it


def _ring_frames(rings: Sequence[np.ndarray]):
    """Stacked vertices of ``rings`` with, per vertex, the previous and next vertex index,
    the right normals of the edges into and out of it and its turn (> 0: left)."""
    lens = np.array([len(r) for r in rings], dtype=np.int64)
    v = np.concatenate(rings).astype(float)
    start = (lens.cumsum() - lens).repeat(lens)
    pos = np.arange(len(v)) - start
    ln = lens.repeat(lens)
    prv = start + (pos - 1) % ln
    nxt = start + (pos + 1) % ln
    e_in = v - v[prv]
    e_out = v[nxt] - v
    turn = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    return v, prv, nxt, e_in, e_out, turn


def _unit_normals(e):
    n = np.column_stack([e[:, 1], -e[:, 0]])
    return n / np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-300)[:, None]


def _obstacle_ahead(obst: np.ndarray, p: np.ndarray, bis: np.ndarray, reach: float):
    """Per convex corner ``p`` (lattice points) with its cone's bisector ``bis`` (a diagonal):
    whether an obstacle cell (or the outside) lies in the square of side ``reach`` + 1 in
    front of it, the cells along its two sides included but not its own corner cell."""
    h, w = obst.shape
    k = int(math.ceil(reach)) + 1
    src = np.ascontiguousarray(obst, dtype=np.uint8)
    pad = cv2.copyMakeBorder(src, k, k, k, k, cv2.BORDER_CONSTANT, value=1)
    S = cv2.integral(pad)  # (rows + 1, cols + 1) int32, a tenth of numpy's cumsums' cost
    sx = np.where(bis[:, 0] > 0, 1, -1)
    sy = np.where(bis[:, 1] > 0, 1, -1)
    px = np.rint(p[:, 0]).astype(np.int64) + k
    py = np.rint(p[:, 1]).astype(np.int64) + k

    def box(x0, x1, y0, y1):  # cells [x0, x1) x [y0, y1) of pad, any order of the ends
        xa, xb = np.minimum(x0, x1), np.maximum(x0, x1)
        ya, yb = np.minimum(y0, y1), np.maximum(y0, y1)
        xa, xb = np.clip(xa, 0, pad.shape[1]), np.clip(xb, 0, pad.shape[1])
        ya, yb = np.clip(ya, 0, pad.shape[0]), np.clip(yb, 0, pad.shape[0])
        return S[yb, xb] - S[ya, xb] - S[yb, xa] + S[ya, xa]

    # the quadrant's cells start at the corner (x >= px for sx > 0, x < px for sx < 0)
    qx0 = np.where(sx > 0, px, px)
    qx1 = px + sx * k
    qy0 = py
    qy1 = py + sy * k
    # one more column (row) on the far side of each side line
    ex = np.where(sx > 0, px - 1, px + 1)
    ey = np.where(sy > 0, py - 1, py + 1)
    n = box(qx0, qx1, qy0, qy1) + box(ex, qx0, qy0, qy1) + box(qx0, qx1, ey, qy0)
    return n > 0


def necks(
    rings: Sequence[np.ndarray], r: float, reach: float, obst: Optional[np.ndarray] = None
) -> Necks:
    """The narrow passages of the free space around ``rings`` (obstacle on the left).

    A neck is a pair of obstacle features that face each other across the free space at a
    distance ``d`` with ``2 r < d < reach``: a vertex ``p`` and the nearest point ``q`` of an
    edge, where the direction ``u`` from ``p`` to ``q`` is in ``p``'s cone (between the
    normals of its two edges) and either ``q`` is inside the edge with ``p`` straight in front
    of it, or ``q`` is a vertex whose cone holds ``-u``. These are where the eroded free
    space is at most ``reach - 2 r`` wide. The vertices of both features and their ring
    neighbours are protected; at a convex corner whose neck is oblique, the neck's direction
    is returned (the caps put a tangent there).

    Only convex corners can face a feature that way; with the obstacle mask ``obst`` (rows,
    cols; the rings' grid) only those with an obstacle cell in the square of side ``reach``
    in front of them (an integral image) are looked at.
    """
    n_rings = len(rings)
    lens = [len(x) for x in rings]
    protect = [np.zeros(n, dtype=bool) for n in lens]
    none = Necks(protect, np.zeros(0, dtype=np.int64), np.zeros(0))
    ok = [n >= 3 for n in lens]
    if not any(ok) or reach <= 2 * r:
        return none
    v, prv, nxt, e_in, e_out, turn = _ring_frames(rings)
    n_in, n_out = _unit_normals(e_in), _unit_normals(e_out)
    bis = n_in + n_out
    bis /= np.maximum(np.hypot(bis[:, 0], bis[:, 1]), 1e-300)[:, None]
    cos_half = np.einsum("ij,ij->i", bis, n_in) - _ANGLE_TOL
    cand = np.nonzero(turn > 0)[0]
    if obst is not None and len(cand):
        cand = cand[_obstacle_ahead(obst, v[cand], bis[cand], reach)]
    if len(cand) == 0:
        return none
    # the edges whose bounds meet the bounds of the corner's cone within reach: the nearest
    # point of a neck's edge is in the cone, and the distances follow (an envelope query,
    # for the right angles of crack rings the quadrant in front of the corner; willow_2010:
    # 79 000 pairs, the same necks in 45 ms instead of 130 with GEOS's dwithin, and the
    # same pairs from buckets, envelope_pairs: no line strings and no tree to build)
    pc = v[cand]
    ext = [pc, pc + reach * n_in[cand], pc + reach * n_out[cand]]
    for axis in np.eye(2).tolist() + (-np.eye(2)).tolist():
        inside = bis[cand] @ np.array(axis) >= cos_half[cand]
        ext.append(np.where(inside[:, None], pc + reach * np.array(axis), pc))
    lo = np.min(ext, axis=0) - CONE_MARGIN
    hi = np.max(ext, axis=0) + CONE_MARGIN
    w = v[nxt]
    pi, ei = envelope_pairs(lo, hi, np.minimum(v, w), np.maximum(v, w), reach)
    pi = cand[pi]
    own = (ei == pi) | (ei == prv[pi])
    pi, ei = pi[~own], ei[~own]
    if len(pi) == 0:
        return none
    p = v[pi]
    a = v[ei]
    ab = v[nxt[ei]] - a
    s = np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    s = np.clip(s, 0.0, 1.0)
    q = a + s[:, None] * ab
    pq = q - p
    d = np.hypot(pq[:, 0], pq[:, 1])
    near = (d > 2 * r) & (d < reach)
    pi, ei, s, pq, d = pi[near], ei[near], s[near], pq[near], d[near]
    u = pq / d[:, None]
    facing = np.einsum("ij,ij->i", u, bis[pi]) >= cos_half[pi]
    inner = (s > 1e-9) & (s < 1 - 1e-9)
    # inside the edge: p straight in front of it (u against the edge's normal)
    front = -np.einsum("ij,ij->i", u, n_out[ei]) >= 1 - 1e-9
    qv = np.where(s >= 0.5, nxt[ei], ei)
    back = -np.einsum("ij,ij->i", u, bis[qv]) >= cos_half[qv]
    hit = facing & np.where(inner, front, back)
    pi, ei, qv, u, inner = pi[hit], ei[hit], qv[hit], u[hit], inner[hit]
    mark = np.zeros(len(v), dtype=bool)
    mark[pi] = True
    mark[ei[inner]] = mark[nxt[ei[inner]]] = True
    mark[qv[~inner]] = True
    grown = mark.copy()
    grown[prv[mark]] = True
    grown[nxt[mark]] = True
    offs = np.concatenate(([0], np.cumsum(lens)))
    protect = [grown[offs[k] : offs[k + 1]] for k in range(n_rings)]
    # oblique necks at convex corners: a tangent perpendicular to the neck
    ob = ~inner
    corner = np.concatenate([pi[ob], qv[ob]])
    ang = np.concatenate([np.arctan2(u[ob, 1], u[ob, 0]), np.arctan2(-u[ob, 1], -u[ob, 0])])
    convex = turn[corner] > 0
    corner, ang = corner[convex], ang[convex]
    return Necks(protect, corner, ang)


def _key(ring, xy, shape):
    """Packed integer keys of ``(ring, lattice point)`` of a grid of ``shape`` (rows, cols);
    -1 where a point is off the lattice."""
    h, w = shape
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ix = np.rint(xy).astype(np.int64)
    eq = ix == xy
    on = eq[:, 0] & eq[:, 1]
    key = (np.asarray(ring, dtype=np.int64) * (w + 3) + ix[:, 0] + 1) * (h + 3) + ix[:, 1] + 1
    return np.where(on, key, -1)


def _key_ring(key, shape):
    h, w = shape
    return key // (h + 3) // (w + 3)


def _fans(
    rings,
    r: float,
    arc_tol: float,
    neck_dirs=None,
    shape=(0, 0),
    scale=None,
    segments=None,
    with_ends: bool = True,
):
    """The tangent fans of the convex corners (left turns) of ``rings``: per corner the
    points ``v + r n1``, the vertices of the tangents of the circle of radius ``r`` around
    ``v`` (at most ``arc_tol`` beyond it) and ``v + r n2``; a corner of one tangent segment
    has only its mitre tip (the mitre corner of its edges offset by ``r``: 2 points fewer per
    hidden corner, :func:`covered_caps`, in the offsets). Without ``with_ends`` no corner has
    the points ``v + r n1``, ``v + r n2``: they lie on the lines of its first and last
    tangent (the offset edges), so the fans keep their lines with 2 points fewer per corner.
    ``neck_dirs`` (:class:`NeckDirs`: packed corner keys, see :func:`_key`, with directions
    in radians) adds a tangent at each given direction.
    ``segments`` (per ring, an int per vertex, as :func:`arc_segments`) sets the number of
    tangent segments of a corner without neck directions where it is > 0 (fewer than
    ``arc_tol`` asks for: a coarser arc).

    Returns ``(points, corner, ring, centre, ring_convex)``: the points (k, 2) with the
    number of their corner (in ring order), per corner its ring and position, and per ring
    whether every turn is a left turn (a convex ring)."""
    lens = np.array([len(x) for x in rings], dtype=np.int64)
    n_r = len(rings)
    ok = lens >= 3
    empty = (np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))
    none = np.zeros(0, np.int64)
    if not ok.any():
        return empty + (np.zeros(n_r, dtype=bool), none)
    use = np.nonzero(ok)[0]
    v, _, _, e_in, e_out, turn = _ring_frames([rings[k] for k in use.tolist()])
    ring_of = np.repeat(use, lens[use])
    convex_ring = np.zeros(n_r, dtype=bool)
    n_left = np.bincount(ring_of, weights=(turn > 0).astype(float), minlength=n_r)
    convex_ring[use] = n_left[use] == lens[use]
    k = np.nonzero(turn > 0)[0]
    if len(k) == 0:
        return empty + (convex_ring, none)
    step = 2.0 * math.acos(r / (r + arc_tol)) if r > 0 else math.pi
    a1 = np.arctan2(e_in[k, 1], e_in[k, 0]) - math.pi / 2  # right normal, incoming
    a2 = np.arctan2(e_out[k, 1], e_out[k, 0]) - math.pi / 2
    sweep = np.mod(a2 - a1, 2 * math.pi)  # ccw from n1 to n2 (a left turn)
    # sub-sweeps: a corner's sweep cut at its neck directions, each split into m equal
    # tangent segments (a tangent at every cut)
    lo = np.zeros(len(k))
    hi = sweep.copy()
    sub_corner = np.arange(len(k))
    if neck_dirs is not None and len(neck_dirs.key):
        keys = _key(ring_of[k], v[k], shape)
        first = np.searchsorted(neck_dirs.key, keys, side="left")
        n_dir = np.searchsorted(neck_dirs.key, keys, side="right") - first
        hit = np.nonzero(n_dir > 0)[0]
        if len(hit):
            # each corner's cuts (its neck directions from n1, inside its sweep), between 0
            # and the sweep: the bounds of its sub-sweeps, corner by corner
            n_dir = n_dir[hit]
            cut_c = np.repeat(hit, n_dir)
            rank = np.arange(len(cut_c)) - np.repeat(np.cumsum(n_dir) - n_dir, n_dir)
            cut = neck_dirs.angle[np.repeat(first[hit], n_dir) + rank]
            cut = np.mod(cut - a1[cut_c], 2 * math.pi)
            inside = (cut > 1e-9) & (cut < sweep[cut_c] - 1e-9)
            b_c = np.concatenate([hit, cut_c[inside], hit])
            bound = np.concatenate([np.zeros(len(hit)), cut[inside], sweep[hit]])
            order = np.lexsort((bound, b_c))
            b_c, bound = b_c[order], bound[order]
            pair = np.nonzero(b_c[1:] == b_c[:-1])[0]
            extra_lo, extra_hi, extra_c = bound[pair], bound[pair + 1], b_c[pair]
            plain = np.ones(len(k), dtype=bool)
            plain[hit] = False
            lo = np.concatenate([lo[plain], extra_lo])
            hi = np.concatenate([hi[plain], extra_hi])
            sub_corner = np.concatenate([np.nonzero(plain)[0], extra_c])
            order = np.lexsort((lo, sub_corner))
            lo, hi, sub_corner = lo[order], hi[order], sub_corner[order]
    m = np.maximum(1, np.ceil((hi - lo) / step - 1e-12)).astype(np.int64)
    if segments is not None:
        seg = np.concatenate([np.asarray(segments[j], dtype=np.int64) for j in use.tolist()])
        want = seg[k][sub_corner]
        whole = np.bincount(sub_corner, minlength=len(k))[sub_corner] == 1
        m = np.where(whole & (want > 0), np.minimum(m, np.maximum(want, 1)), m)
    half = (hi - lo) / (2 * m)
    rr = r if scale is None else scale
    R = rr / np.cos(half)
    sid = np.arange(len(m)).repeat(m)
    j = np.arange(len(sid)) - (m.cumsum() - m).repeat(m)
    ang_arc = a1[sub_corner][sid] + lo[sid] + (2 * j + 1) * half[sid]
    rad_arc = R[sid]
    c_arc = sub_corner[sid]
    # the two end points of every corner (on the offset edges), before and after its arc;
    # a corner of one segment is its mitre tip alone (the end points are on its edges)
    nc = len(k)
    ends = np.nonzero(np.bincount(sub_corner, weights=m, minlength=nc) > 1)[0]
    if not with_ends:
        ends = ends[:0]
    ne = len(ends)
    ang = np.concatenate([a1[ends], ang_arc, a1[ends] + sweep[ends]])
    rad = np.concatenate([np.full(ne, rr), rad_arc, np.full(ne, rr)])
    cid = np.concatenate([ends, c_arc, ends])
    rank = np.concatenate([np.zeros(ne), 1 + np.arange(len(c_arc)), np.full(ne, 2 + len(c_arc))])
    order = np.lexsort((rank, cid))
    ang, rad, cid = ang[order], rad[order], cid[order]
    pts = v[k][cid] + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return pts, cid, ring_of[k], v[k], convex_ring, k


def _fanned(rings, r: float, arc_tol: float, neck_dirs=None, shape=(0, 0), segments=None):
    """``rings`` with each convex corner (left turn) replaced by its tangent fan scaled to
    the radius ``FAN_CELLS`` (:func:`_fans`): the ring moves out of its obstacle by at most
    ``FAN_CELLS / cos(half step)``, and its mitre offset by ``r`` has, at that corner, the
    tangents of the circle of radius ``r + FAN_CELLS`` in the fan's directions (the offsets
    of the fan's tiny edges), within ``arc_tol`` of it: a cap built by the buffer itself.
    The fans have no end points (``with_ends=False``): the ring's edge into a corner ends at
    the fan's first vertex, at least as far out of the obstacle as the edge's own end (its
    offset by ``r`` then is too; willow_2010: 26 000 vertices into the offsets, not 37 000)."""
    lens = np.array([len(x) for x in rings], dtype=np.int64)
    pts, cid, _, _, _, k = _fans(
        rings, r, arc_tol, neck_dirs, shape, scale=FAN_CELLS, segments=segments, with_ends=False
    )
    use = np.nonzero(lens >= 3)[0]
    out = [np.asarray(x, dtype=float) for x in rings]
    if len(k) == 0:
        return out
    v = np.concatenate([out[j] for j in use.tolist()])
    ring_of = np.repeat(use, lens[use])
    plain = np.ones(len(v), dtype=bool)
    plain[k] = False
    # the plain vertices, then each corner's fan in its place
    vid = np.concatenate([np.nonzero(plain)[0], k[cid]])
    rank = np.concatenate([np.zeros(int(plain.sum())), 1 + np.arange(len(cid))])
    xy = np.concatenate([v[plain], pts])
    order = np.lexsort((rank, vid))
    xy, rid = xy[order], ring_of[vid[order]]
    bounds = np.concatenate(([0], np.cumsum(np.bincount(rid, minlength=len(rings)))))
    for j in use.tolist():
        out[j] = xy[bounds[j] : bounds[j + 1]]
    return out


def arc_loss(sweep, m, r: float):
    """The area (cells) between an arc of radius ``r`` and angle ``sweep`` and its ``m``
    tangents of equal angles (the fan of :func:`_fans`): ``r^2 (m tan(sweep / 2m) - sweep
    / 2)``."""
    sweep = np.asarray(sweep, dtype=float)
    m = np.maximum(np.asarray(m, dtype=float), 1.0)
    return r * r * (m * np.tan(sweep / (2.0 * m)) - 0.5 * sweep)


def covered_caps(rings, r: float, padded: np.ndarray) -> List[np.ndarray]:
    """Per ring (obstacle on the left), a boolean per vertex: a convex corner whose cap is
    hidden by a single other obstacle cell, grown by ``r``.

    The cap of a convex corner ``v`` (the part of its mitre corner outside the disc of radius
    ``r`` around ``v``) lies in the triangle of the points ``v + r n1``, ``v + r n2`` (on the
    offset edges) and the mitre tip. When those three points are within ``r - CAP_MARGIN``
    of one obstacle cell square (``padded``: the obstacle mask with a frame of obstacle
    cells, everything outside the grid an obstacle), so is the triangle (the distance to a
    square is convex): the cell's disc around its square covers the cap, and the corner may
    take the coarsest fan (its tangents' corners lie inside the exact grown cell, in no free
    space) at no loss. Such a cell meets the three discs of radius ``r`` around the points:
    the cells of a window of ``ceil(r) + 2`` cells a side from the low corner of their common
    bounding box are looked at (all of them for a right angle). In cluttered maps most hidden
    corners are inside clusters of obstacle cells (willow_2010: 2300 of 8900 corners)."""
    out = [np.zeros(len(x), dtype=bool) for x in rings]
    use = [j for j, x in enumerate(rings) if len(x) >= 3]
    if not use or r <= 0:
        return out
    lens = np.array([len(rings[j]) for j in use], dtype=np.int64)
    v, _, _, e_in, e_out, turn = _ring_frames([rings[j] for j in use])
    k = np.nonzero(turn > 0)[0]
    hid = np.zeros(len(v), dtype=bool)
    if len(k):
        n1, n2 = _unit_normals(e_in[k]), _unit_normals(e_out[k])
        p = v[k]
        tip = p + (r / (1.0 + np.einsum("ij,ij->i", n1, n2)))[:, None] * (n1 + n2)
        pts = np.stack([p + r * n1, p + r * n2, tip], axis=1)  # (c, 3, 2)
        lo = np.ceil(pts.max(axis=1) - r).astype(np.int64) - 1  # (c, 2) the window's cell
        off = np.arange(int(math.ceil(r)) + 2)
        ox, oy = np.meshgrid(off, off, indexing="ij")
        cx = lo[:, :1] + ox.ravel()
        cy = lo[:, 1:] + oy.ravel()
        h, w = padded.shape  # cell (x, y) is padded[y + 1, x + 1]; outside: obstacle
        ci, oi = np.nonzero(padded[np.clip(cy + 1, 0, h - 1), np.clip(cx + 1, 0, w - 1)])
        x0, y0 = cx[ci, oi].astype(float), cy[ci, oi].astype(float)
        q = pts[ci]  # (h, 3, 2)
        dx = np.maximum(np.maximum(x0[:, None] - q[:, :, 0], q[:, :, 0] - x0[:, None] - 1), 0)
        dy = np.maximum(np.maximum(y0[:, None] - q[:, :, 1], q[:, :, 1] - y0[:, None] - 1), 0)
        inside = (dx * dx + dy * dy).max(axis=1) <= (r - CAP_MARGIN) ** 2
        hid[k[ci[inside]]] = True
    offs = np.concatenate(([0], np.cumsum(lens)))
    for i, jr in enumerate(use):
        out[jr] = hid[offs[i] : offs[i + 1]]
    return out


def arc_segments(
    rings,
    r: float,
    arc_tol: float,
    budget: float,
    fixed=None,
    coarse_tol: float = 0.0,
    hidden=None,
) -> List[np.ndarray]:
    """Per ring (obstacle on the left), the number of tangent segments of each convex corner
    (0 at the other vertices): at most what ``arc_tol`` asks for, fewer where that buys the
    most vertices for the area.

    A corner of sweep ``a`` needs ``m = ceil(a / step)`` segments to stay within ``arc_tol``
    of its arc (``step = 2 acos(r / (r + arc_tol))``); each segment less loses
    :func:`arc_loss` ``(a, m - 1) - arc_loss(a, m)`` more of the eroded free space (at most:
    less where another grown obstacle covers the cap). The segments are taken away cheapest
    first (a loss per segment that grows as ``m`` falls: a greedy allocation), until all the
    corners' arcs lose ``budget`` (cells^2, estimated as if each cap were uncovered; nothing
    is taken away where ``arc_tol`` alone loses that much), down to the ``m`` of the
    tolerance ``coarse_tol`` (the fan's corners at most that far beyond the arc). Corners
    marked in ``fixed`` (per ring, a boolean per vertex: the necks) keep ``arc_tol``. Corners
    marked in ``hidden`` (:func:`covered_caps`: their caps lie inside another grown cell,
    necks or not) take one segment per right angle and cost nothing.
    """
    out = [np.zeros(len(x), dtype=np.int64) for x in rings]
    use = [j for j, x in enumerate(rings) if len(x) >= 3]
    if not use or r <= 0:
        return out
    lens = np.array([len(rings[j]) for j in use], dtype=np.int64)
    _, _, _, e_in, e_out, turn = _ring_frames([rings[j] for j in use])
    a1 = np.arctan2(e_in[:, 1], e_in[:, 0])
    a2 = np.arctan2(e_out[:, 1], e_out[:, 0])
    sweep = np.where(turn > 0, np.mod(a2 - a1, 2 * math.pi), 0.0)
    step = 2.0 * math.acos(r / (r + arc_tol))
    fine = np.where(turn > 0, np.maximum(1, np.ceil(sweep / step - 1e-12)), 0).astype(np.int64)
    m = fine.copy()
    coarse = fine.copy()
    if coarse_tol > arc_tol:
        step_c = 2.0 * math.acos(r / (r + coarse_tol))
        coarse = np.minimum(fine, np.maximum(1, np.ceil(sweep / step_c - 1e-12)))
        coarse = np.where(turn > 0, coarse, 0).astype(np.int64)
    if fixed is not None:
        fx = np.concatenate([np.asarray(fixed[j], dtype=bool) for j in use])
        coarse = np.where(fx, fine, coarse)
    hide = np.zeros(len(fine), dtype=bool)
    if hidden is not None:
        hide = np.concatenate([np.asarray(hidden[j], dtype=bool) for j in use])
        hide &= turn > 0
        # at most a right angle per segment: the mitre joins of the fans stay short
        quarter = np.maximum(1, np.ceil(sweep / (0.5 * math.pi) - 1e-12)).astype(np.int64)
        m = np.where(hide, np.minimum(fine, quarter), m)
        coarse = np.where(hide, m, coarse)
        fine = np.where(hide, m, fine)
    n_step = fine - coarse
    budget -= float(arc_loss(sweep, fine, r)[(turn > 0) & ~hide].sum())
    if n_step.sum() > 0 and budget > 0:
        c = np.arange(len(fine)).repeat(n_step)
        # the steps of each corner: from m = fine down to coarse + 1
        j = np.arange(len(c)) - (n_step.cumsum() - n_step).repeat(n_step)
        mm = fine[c] - j
        cost = arc_loss(sweep[c], mm - 1, r) - arc_loss(sweep[c], mm, r)
        order = np.lexsort((-mm, cost))  # cheapest first; per corner its larger m first
        taken = np.cumsum(cost[order]) <= budget
        np.subtract.at(m, c[order[taken]], 1)
    offs = np.concatenate(([0], np.cumsum(lens)))
    for i, jr in enumerate(use):
        out[jr] = m[offs[i] : offs[i + 1]]
    return out


def free_area_estimate(padded: np.ndarray, r: float) -> float:
    """The area (cells) of the free space eroded by ``r``, estimated from below: the free
    cells of the padded mask (1: obstacle) with no obstacle cell's centre within
    ``ceil(r + 0.5)`` of their centre (an erosion by a disc of cells, a few ms on 4 M
    cells)."""
    free = (padded == 0).astype(np.uint8)
    k = int(math.ceil(r + 0.5))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))
    return float(np.count_nonzero(cv2.erode(free, disc, borderValue=0)))


def loss_bound(rings, n_free: int, r: float, perimeter: Optional[float] = None) -> float:
    """The largest loss of the eroded free space a chord may cause (cells): ``LOSS_SHARE``
    of the mean free width ``(n_free - r P) / P``, ``P`` the length of the crack ``rings``
    (``perimeter`` when given: :func:`crack_length` of their mask), within
    ``[LOSS_MIN_CELLS, SIMPLIFY_CELLS]``."""
    if len(rings) == 0:
        return SIMPLIFY_CELLS
    if perimeter is None:
        v, prv, _, _, _, _ = _ring_frames(rings)
        perimeter = float(np.abs(v - v[prv]).sum())
    if perimeter <= 0:
        return SIMPLIFY_CELLS
    width = max(n_free - r * perimeter, 0.0) / perimeter
    return float(min(max(LOSS_SHARE * width, LOSS_MIN_CELLS), SIMPLIFY_CELLS))


def crack_length(padded: np.ndarray) -> float:
    """The length (cells) of the crack rings of the obstacle mask ``padded`` (with its frame
    of obstacle cells, as :func:`~polytope_planner.maps.cracks.crack_rings` pads it): the
    number of unit cell edges between an obstacle cell and a free one, the same number as
    the rings' summed edge lengths without a pass over their vertices."""
    return float(
        np.count_nonzero(padded[1:] != padded[:-1])
        + np.count_nonzero(padded[:, 1:] != padded[:, :-1])
    )


def _shell_of(cr, shell_ring: np.ndarray) -> np.ndarray:
    """Per ring of ``cr``: the candidate shell (an index into ``shell_ring``, the clockwise
    rings kept as free regions) that it bounds or lies in, -1 for none. A shell's own ring
    belongs to it; an obstacle ring to the innermost clockwise ring around it among those of
    its free region (regions that touch at a pinch share a label but not their obstacles)."""
    n = len(cr.rings)
    out = np.full(n, -1, dtype=np.int64)
    out[shell_ring] = np.arange(len(shell_ring))
    cw = np.nonzero(~cr.ccw)[0]
    obst = np.nonzero(cr.ccw)[0]
    if len(obst) == 0:
        return out
    is_shell = np.full(n, -1, dtype=np.int64)
    is_shell[shell_ring] = np.arange(len(shell_ring))
    # clockwise rings per free label
    lab = cr.free
    n_cw = np.bincount(lab[cw], minlength=int(lab.max()) + 1)
    only = np.zeros(len(n_cw), dtype=np.int64) - 1
    single = cw[n_cw[lab[cw]] == 1]
    only[lab[single]] = single
    simple = n_cw[lab[obst]] == 1
    out[obst[simple]] = is_shell[only[lab[obst[simple]]]]
    hard = obst[~simple]
    if len(hard):
        # a point in the free cell right of each ring's first edge
        first = np.array([cr.rings[k][0] for k in hard.tolist()])
        second = np.array([cr.rings[k][1] for k in hard.tolist()])
        e = second - first
        e /= np.hypot(e[:, 0], e[:, 1])[:, None]
        pt = 0.5 * (first + second) + 0.25 * np.column_stack([e[:, 1], -e[:, 0]])
        multi = cw[n_cw[lab[cw]] > 1]
        polys = shapely.polygons([shapely.linearrings(cr.rings[c][::-1]) for c in multi.tolist()])
        # the rings' polygons are the queries (prepared: fast with shapely 2.0 too)
        tree = shapely.STRtree(shapely.points(pt))
        si, pi = tree.query(polys, predicate="contains")
        same = lab[multi[si]] == lab[hard[pi]]
        pi, si = pi[same], si[same]
        best = np.full(len(hard), -1, dtype=np.int64)
        if len(pi):  # the innermost: the smallest containing ring
            area = shapely.area(polys)[si]
            order = np.lexsort((-area, pi))  # per point, largest first: the last one wins
            best[pi[order]] = multi[si[order]]
        out[hard] = np.where(best >= 0, is_shell[np.maximum(best, 0)], -1)
    return out


def exact_regions(
    grid: GridMap, options: MapBuildOptions, watch: Optional[Stopwatch] = None
) -> CellFreeSpace:
    """The conservative exact eroded free space of ``grid`` in cell units (see the module
    docstring), one polygon per region; laps ``threshold``, ``contours``, ``rdp``,
    ``polygons``, ``offset``, ``difference``, ``clean``."""
    watch = Stopwatch() if watch is None else watch
    prm = options.resolved(grid.resolution)
    r = prm["safety_offset"] / grid.resolution
    arc_tol = prm["arc_tolerance"] / grid.resolution
    min_region = prm["min_region_area"] / grid.resolution**2
    padded, n_free = _threshold(grid, prm["unknown_as_obstacle"])
    watch.lap("threshold")
    cr = crack_rings(padded[1:-1, 1:-1].astype(bool))
    # obstacles smaller than min_obstacle_area (their outer ring's area, cells^2) are ignored
    min_obstacle = prm["min_obstacle_area"] / grid.resolution**2
    tiny = np.zeros(len(cr.rings), dtype=bool)
    if min_obstacle > 0:
        tiny = cr.ccw & (np.abs(cr.area) < min_obstacle)
    obst_mask = padded[1:-1, 1:-1].astype(bool)
    reach = 2 * r + 2 * arc_tol + SIMPLIFY_CELLS + PUSH_CELLS + 1e-6
    nk = necks(cr.rings, r, reach, obst_mask)
    watch.lap("contours")
    loss = loss_bound(cr.rings, n_free, r, crack_length(padded))
    rings = simplify_rings(
        cr.rings, SIMPLIFY_CELLS, push=PUSH_CELLS, protect=nk.protect, radius=r, loss=loss
    )
    watch.lap("rdp")
    shell_ring = _wide_free_rings(rings, cr.ccw, 2 * r)
    regions = np.zeros(0, dtype=object)
    if len(shell_ring):
        owner = _shell_of(cr, shell_ring)
        shape = obst_mask.shape
        live = [x if o >= 0 and len(x) >= 3 else x[:0] for x, o in zip(rings, owner.tolist())]
        # every convex corner gets a tiny tangent fan (with a tangent across each neck: the
        # protected vertices are kept, so they are found by their coordinates); the mitre
        # offsets turn the fans into the caps; a hidden cap (inside another grown cell) needs
        # no tangent at its necks
        hidden = covered_caps(live, r, padded)
        neck_dirs = _neck_corners(cr.rings, nk, shape)
        n_hid = [int(h.sum()) for h in hidden]
        if sum(n_hid):
            ring_ids = np.repeat(np.arange(len(live)), n_hid)
            xy = np.concatenate([x[h] for x, h in zip(live, hidden) if len(x)])
            drop = np.isin(neck_dirs.key, _key(ring_ids, xy, shape))
            neck_dirs = NeckDirs(neck_dirs.key[~drop], neck_dirs.angle[~drop])
        segments = arc_segments(
            live,
            r,
            arc_tol,
            ARC_SHARE * free_area_estimate(padded, r),
            _at_necks(cr.rings, nk, live, neck_dirs, shape),
            COARSE_ARC * r,
            hidden,
        )
        obst = np.nonzero(cr.ccw & ~tiny & (owner >= 0) & np.array([len(x) >= 3 for x in rings]))[0]
        # convex obstacles (a cell, a rectangle) are grown directly: their offset is their
        # fan of radius r + FAN_CELLS (what the mitre offset of the fanned ring gives)
        convex = np.zeros(len(rings), dtype=bool)
        convex[obst] = _convex_rings([live[k] for k in obst.tolist()])
        direct = convex[obst]
        fan = _fanned(
            [x[:0] if c else x for x, c in zip(live, convex)],
            r,
            arc_tol,
            neck_dirs,
            shape,
            segments,
        )
        shell_p = _polygons([fan[k][::-1] for k in shell_ring.tolist()])
        obst_p = _polygons([fan[k] for k in obst[~direct].tolist()])
        cuts = np.empty(len(obst), dtype=object)
        cuts[direct] = grown_convex(
            [x if c else x[:0] for x, c in zip(live, convex)],
            r,
            arc_tol,
            neck_dirs,
            shape,
            segments,
        )
        watch.lap("polygons")
        kw = dict(join_style="mitre", mitre_limit=MITRE_LIMIT)
        cut_shell = owner[obst]
        n_fan = shapely.get_num_coordinates(shell_p)
        tiled = n_fan > TILE_VERTICES
        tiles = [_tiles(shell_p[k], r, int(n_fan[k])) for k in np.nonzero(tiled)[0].tolist()]
        # every offset in one call (in threads): the grown obstacles, the small shells and
        # the large shells' tiles (eroded_tiles)
        todo = [obst_p, shell_p[~tiled]] + [pieces for _, pieces in tiles]
        n_o, n_s = len(obst_p), int(np.count_nonzero(~tiled))
        sign = np.where(np.arange(sum(len(x) for x in todo)) < n_o, r, -r)
        done = geos_threads.buffer(np.concatenate(todo), sign, **kw)
        cuts[~direct] = done[:n_o]
        shrunk = np.empty(len(shell_p), dtype=object)
        shrunk[~tiled] = done[n_o : n_o + n_s]
        at = n_o + n_s
        for k, (rect, pieces) in zip(np.nonzero(tiled)[0].tolist(), tiles):
            shrunk[k] = _joined_tiles(done[at : at + len(pieces)], rect)
            at += len(pieces)
        watch.lap("offset")
        out = subtract_owned(shrunk, np.arange(len(shrunk)), cuts, cut_shell)
        parts = shapely.get_parts(out[~shapely.is_empty(out)])
        regions = parts[shapely.get_type_id(parts) == 3]
        watch.lap("difference")
        regions = _clean(regions, min_region)
    watch.lap("clean")
    if len(regions) == 0:
        raise no_region_error(prm, grid, n_free)
    return CellFreeSpace(regions, n_free, int(tiny.sum()), sum(len(x) for x in rings))


def _wide_free_rings(rings, ccw: np.ndarray, width: float) -> np.ndarray:
    """The indices of the free rings (clockwise, ``~ccw``) of at least 3 vertices whose
    bounds are wider than ``width`` both ways (the candidate shells: a narrower one has no
    point ``width / 2`` inside it), in ring order."""
    cand = [k for k in np.nonzero(~np.asarray(ccw, dtype=bool))[0].tolist() if len(rings[k]) >= 3]
    if not cand:
        return np.zeros(0, dtype=np.int64)
    lens = np.array([len(rings[k]) for k in cand], dtype=np.int64)
    xy = np.concatenate([rings[k] for k in cand])
    at = lens.cumsum() - lens
    ext = np.maximum.reduceat(xy, at) - np.minimum.reduceat(xy, at)
    return np.array(cand, dtype=np.int64)[np.minimum(ext[:, 0], ext[:, 1]) > width]


def _polygons(rings) -> np.ndarray:
    """One polygon per ring ((k, 2) arrays of >= 3 vertices, not closed), as
    ``shapely.Polygon(ring)`` makes them, in one call."""
    if not rings:
        return np.zeros(0, dtype=object)
    idx = np.repeat(np.arange(len(rings)), [len(x) for x in rings])
    return shapely.polygons(shapely.linearrings(np.concatenate(rings), indices=idx))


def _convex_rings(rings) -> np.ndarray:
    """Per ring (obstacle on the left): whether it has at least 3 vertices and turns left at
    every vertex (a convex obstacle)."""
    out = np.zeros(len(rings), dtype=bool)
    use = [k for k, x in enumerate(rings) if len(x) >= 3]
    if not use:
        return out
    lens = np.array([len(rings[k]) for k in use], dtype=np.int64)
    _, _, _, _, _, turn = _ring_frames([rings[k] for k in use])
    n_left = np.bincount(np.repeat(np.arange(len(use)), lens), weights=turn > 0)
    out[use] = n_left == lens
    return out


def grown_convex(
    rings, r: float, arc_tol: float, neck_dirs=None, shape=(0, 0), segments=None
) -> np.ndarray:
    """The convex ``rings`` (obstacle on the left; empty ones are skipped) grown by ``r``:
    per ring a polygon, its straight sides offset by ``r + FAN_CELLS`` joined by the tangents
    of the circles of that radius around its corners (:func:`_fans`, with the neck tangents
    of ``neck_dirs``), at most ``arc_tol`` (scaled) beyond them: the mitre offset by ``r``
    of the ring fanned by :func:`_fanned`, built without an offset. No end points on the
    offset sides (``with_ends=False``: they lie on the lines of the neighbouring tangents)."""
    pts, cid, c_ring, _, _, _ = _fans(
        rings,
        r,
        arc_tol,
        neck_dirs,
        shape,
        scale=r + FAN_CELLS,
        segments=segments,
        with_ends=False,
    )
    if len(pts) == 0:
        return np.zeros(0, dtype=object)
    # corners come ring by ring, in ring order: number the rings 0, 1, ...
    _, ring = np.unique(c_ring[cid], return_inverse=True)
    return shapely.polygons(shapely.linearrings(pts, indices=ring.ravel()))


def eroded_tiles(shell, r: float, n_vertices: int, kw: dict):
    """``shell`` (a polygon of many vertices) shrunk by ``r`` (``shapely.buffer`` with
    ``kw``), tile by tile: GEOS's offset of one large polygon costs several times more per
    vertex than that of a few smaller ones. Square tiles of about ``TILE_VERTICES`` vertices
    each cover the shell's bounds; each tile's part of the result is the offset of the shell
    clipped to the tile grown by ``r + 1`` (a disc of radius ``r`` around a point of the tile
    lies in that, so the part is exact in the tile; clipping adds only convex corners, which
    a mitre offset shrinks exactly), clipped to the tile; the result is their union."""
    rect, pieces = _tiles(shell, r, n_vertices)
    return _joined_tiles(shapely.buffer(pieces, -r, **kw), rect)


def _tiles(shell, r: float, n_vertices: int):
    """The tiles of :func:`eroded_tiles`: ``(rect, pieces)``, per tile its bounds
    ``(x0, y0, x1, y1)`` and the part of ``shell`` in it grown by ``r + 1``."""
    x0, y0, x1, y1 = shell.bounds
    k = max(1, int(math.ceil(math.sqrt(n_vertices / TILE_VERTICES))))
    xs = np.linspace(x0 - 1.0, x1 + 1.0, k + 1)
    ys = np.linspace(y0 - 1.0, y1 + 1.0, k + 1)
    ix, iy = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    ix, iy = ix.ravel(), iy.ravel()
    rect = np.column_stack([xs[ix], ys[iy], xs[ix + 1], ys[iy + 1]]).tolist()
    m = r + 1.0
    pieces = [shapely.clip_by_rect(shell, a - m, b - m, c + m, d + m) for a, b, c, d in rect]
    return rect, np.array(pieces, dtype=object)


def _joined_tiles(eroded, rect):
    """The union of the shrunk tiles ``eroded`` each clipped to its ``rect``."""
    parts = [shapely.clip_by_rect(g, *b) for g, b in zip(eroded.tolist(), rect)]
    return shapely.union_all(np.array(parts, dtype=object))


def _neck_corners(orig, nk: Necks, shape) -> NeckDirs:
    """The neck directions of the neck corners of ``nk`` (vertex indices into the stacked
    ``orig`` rings), by packed ``(ring, vertex)`` key (:func:`_key`)."""
    if len(nk.corner) == 0:
        return NeckDirs(np.zeros(0, dtype=np.int64), np.zeros(0))
    lens = np.array([len(x) for x in orig], dtype=np.int64)
    ring_of = np.repeat(np.arange(len(orig)), lens)
    keys = _key(ring_of[nk.corner], np.concatenate(orig)[nk.corner], shape)
    # each (corner, direction) once (a corner faces many edge points in one direction)
    ang = np.round(nk.angle, 12)
    order = np.lexsort((ang, keys))
    keys, ang = keys[order], ang[order]
    new = np.ones(len(keys), dtype=bool)
    new[1:] = (keys[1:] != keys[:-1]) | (ang[1:] != ang[:-1])
    return NeckDirs(keys[new], ang[new])


def _at_necks(orig, nk: Necks, rings, neck_dirs: NeckDirs, shape) -> List[np.ndarray]:
    """Per ring of ``rings`` (the simplified ``orig``), a boolean per vertex: a protected
    vertex of ``nk`` or a neck corner (found by their coordinates)."""
    lens = np.array([len(x) for x in orig], dtype=np.int64)
    out = [np.zeros(len(x), dtype=bool) for x in rings]
    if len(lens) == 0 or lens.sum() == 0:
        return out
    ring_of = np.repeat(np.arange(len(orig)), lens)
    prot = np.concatenate(nk.protect) if len(nk.protect) else np.zeros(0, dtype=bool)
    keys = _key(ring_of[prot], np.concatenate(orig)[prot], shape)
    keys = np.unique(np.concatenate([keys, neck_dirs.key]))
    keys = keys[keys >= 0]
    if len(keys) == 0:
        return out
    n = np.array([len(x) for x in rings], dtype=np.int64)
    if n.sum() == 0:
        return out
    kj = _key(np.repeat(np.arange(len(rings)), n), np.concatenate(rings), shape)
    pos = np.minimum(np.searchsorted(keys, kj), len(keys) - 1)
    hit = (keys[pos] == kj) & (kj >= 0)
    offs = np.concatenate(([0], np.cumsum(n)))
    return [hit[offs[j] : offs[j + 1]] for j in range(len(rings))]
