"""Polytope sequence search: which connected polytopes S_1..S_q to plan in (Section V-B).

Given a :class:`~polytope_planner.maps.polytope_map.PolytopeMap`, a start and a goal (metres, map
frame), :func:`find_sequence` returns a :class:`PolytopeSequence`: the polytope indices
S_1..S_q, the portals (shared segments) between consecutive polytopes, the points actually
used and the shortest collision-free polyline through the corridor with its length.

Point location (:func:`find_suitable_zone`, Remark 3 of the paper)
    The polytope that contains a point, found with a bounding-box filter and a half-space test
    built once per map and cached on the map object. A point on a shared edge belongs to every
    polytope that contains it; the deepest one is returned. A start outside every polytope (a
    robot inside the safety margin, next to a wall) is moved to the nearest point of the primary
    region; a goal outside the map, inside an obstacle or in an isolated region is moved to the
    nearest point of the region that holds the start. Moved points end ``move_margin`` metres
    (towards the polytope's interior) strictly inside their polytope. Each move is reported
    (:class:`PointMove`); a move longer than ``max_move`` raises
    :class:`~polytope_planner.errors.PointTooFarError`.

Sequence, ``rule="shortest"`` (default): exact
    The seed (``gen_map``) enumerates every route and keeps the one whose polyline through the
    shared-edge midpoints is shortest: exponential, and not the shortest route. Here the search
    is an any-angle A* over the polytopes in the manner of Polyanya (Cui, Harabor, Grastien,
    IJCAI 2017): a search node is an interval of a portal together with a root (the start or a
    corner vertex where the path turns), its cost ``g`` the exact length of the path to the root
    and its heuristic the exact Euclidean bound ``min_{p in interval} |root p| + |p goal|``.
    Expanding a node projects the interval through the next polytope; the parts of the far
    portals visible from the root keep the root, the parts hidden behind an interval end point
    that is an obstacle corner get that corner as their new root. Since the heuristic never
    overestimates and a node that enters the goal's polytope has ``f`` equal to the length of a
    real path, the first such node popped gives the shortest path in the union of the polytopes
    reachable through portals (root-level pruning, as in Polyanya, keeps this exact). The
    polytopes the winning node chain passes through are the returned corridor, and its shortest
    polyline is computed independently with the funnel algorithm; the two lengths agree (the
    difference is reported in ``stats["search_gap"]``). Hence the returned corridor contains the
    globally shortest collision-free polyline of the region.

Sequence, ``rule="midpoint"``: the seed's rule, for comparison
    The route whose polyline start -> portal midpoints -> goal is shortest (Dijkstra over
    directed portals, which finds the same route as enumerating every simple route), then the
    funnel algorithm inside that corridor.

>>> from polytope_planner.maps.polytope_map import Polytope, Portal, PolytopeMap
>>> import numpy as np
>>> sq = lambda x: Polytope.from_vertices([[x, 0], [x + 1, 0], [x + 1, 1], [x, 1]])
>>> pm = PolytopeMap([sq(0), sq(1)], [Portal(0, 1, np.array([1., 0.]), np.array([1., 1.]), 1, 3)])
>>> seq = find_sequence(pm, (0.5, 0.5), (1.5, 0.5))
>>> seq.indices, round(seq.length, 6)
((0, 1), 1.0)
"""

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import (
    EmptyMapError,
    GoalUnreachableError,
    InvalidParameterError,
    InvalidPointError,
    NoSequenceError,
    PointTooFarError,
)
from ..maps.polytope_map import PolytopeMap, Portal
from ..options import SequenceOptions

__all__ = [
    "PointMove",
    "SequenceOptions",
    "PolytopeSequence",
    "find_suitable_zone",
    "find_sequence",
    "prepare",
    "corridor_shortest_path",
    "oriented_portals",
    "funnel",
    "MOVE_START_OUTSIDE",
    "MOVE_GOAL_OUTSIDE",
    "MOVE_GOAL_OTHER_REGION",
]

#: :attr:`PointMove.reason` of a start outside every polytope
MOVE_START_OUTSIDE = "start outside every polytope (in an obstacle or its safety margin)"
#: :attr:`PointMove.reason` of a goal outside every polytope
MOVE_GOAL_OUTSIDE = "goal outside every polytope (outside the map, in an obstacle or its margin)"
#: :attr:`PointMove.reason` of a goal in a region not connected to the start
MOVE_GOAL_OTHER_REGION = "goal in a region not connected to the start"


# relative tolerance of the search's cost comparisons (root pruning)
_REL_EPS = 1e-9
# absolute tolerance (m) of the search's orientation tests, with unit ray directions
_ORIENT_EPS = 1e-10
# portal end points closer than this (m) to an edge end are snapped onto it
_SNAP = 1e-7


# ----------------------------------------------------------------------------- result types
@dataclass(frozen=True)
class PointMove:
    """A start or goal that had to be moved to reach a polytope.

    Attributes
    ----------
    original : (2,) the point as given.
    used : (2,) the point actually used, strictly inside a polytope.
    distance : metres between the two.
    reason : why it was moved (one of the ``MOVE_*`` constants of this module).
    """

    original: np.ndarray
    used: np.ndarray
    distance: float
    reason: str


@dataclass(frozen=True)
class PolytopeSequence:
    """The polytopes S_1..S_q to plan in, with the corridor's shortest polyline.

    Attributes
    ----------
    indices : S_1..S_q, indices into ``pmap.polytopes``; start in S_1, goal in S_q.
    portals : the q-1 :class:`~polytope_planner.maps.polytope_map.Portal` objects between
        consecutive polytopes (``portals[k]`` joins ``indices[k]`` and ``indices[k + 1]``; use
        ``Portal.edge_of(indices[k])`` for the edge of S_k that holds it).
    start, goal : (2,) the points actually used.
    start_move, goal_move : the :class:`PointMove` of a moved point, else None.
    polyline : (k, 2) shortest polyline from start to goal inside the corridor.
    length : its length (m).
    timings_ms : wall time of each step (``locate``, ``search``, ``funnel``, ``total``).
    portal_indices : indices of ``portals`` into ``pmap.portals``.
    portal_sides : per portal, ``(left, right)`` end points as seen travelling from S_k
        to S_{k+1}.
    rule : the rule that chose the corridor.
    stats : search figures (expanded / generated nodes, ``search_length``, ``search_gap``,
        ``midpoint_length`` for the midpoint rule, ``fallback``).
    """

    indices: Tuple[int, ...]
    portals: Tuple[Portal, ...]
    start: np.ndarray
    goal: np.ndarray
    start_move: Optional[PointMove]
    goal_move: Optional[PointMove]
    polyline: np.ndarray
    length: float
    timings_ms: Dict[str, float] = field(default_factory=dict)
    portal_indices: Tuple[int, ...] = ()
    portal_sides: Tuple[Tuple[np.ndarray, np.ndarray], ...] = ()
    rule: str = "shortest"
    stats: Dict = field(default_factory=dict)

    @property
    def q(self) -> int:
        """Number of polytopes in the sequence."""
        return len(self.indices)


# ----------------------------------------------------------------------------- input checks
def _as_point(p, name: str) -> np.ndarray:
    try:
        a = np.array(p, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidPointError("%s %r is not a 2D point" % (name, p)) from exc
    if a.shape != (2,):
        raise InvalidPointError("%s %r is not a 2D point (shape %s)" % (name, p, a.shape))
    if not np.all(np.isfinite(a)):
        raise InvalidPointError("%s %s is not finite" % (name, a.tolist()))
    return a


# ----------------------------------------------------------------------------- per-map index
class _MapIndex:
    """Structures built once per map: boxes, stacked half-spaces, edges, components, mesh."""

    def __init__(self, pmap: PolytopeMap):
        polys = pmap.polytopes
        n = len(polys)
        self.n = n
        self.signature = _signature(pmap)
        counts = np.array([len(p.vertices) for p in polys], dtype=np.int64)
        self.counts = counts
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        verts = np.concatenate([p.vertices for p in polys]).astype(float)
        self.A = np.concatenate([p.A for p in polys]).astype(float)
        self.b = np.concatenate([p.b for p in polys]).astype(float)
        self.owner = np.repeat(np.arange(n), counts)
        nxt = np.concatenate([np.roll(p.vertices, -1, axis=0) for p in polys]).astype(float)
        self.edge_a = verts
        self.edge_d = nxt - verts
        self.edge_l2 = np.einsum("ij,ij->i", self.edge_d, self.edge_d)
        self.edge_l2[self.edge_l2 <= 0.0] = 1.0
        lo = np.array([p.vertices.min(axis=0) for p in polys])
        hi = np.array([p.vertices.max(axis=0) for p in polys])
        self.xmin, self.ymin = lo[:, 0].copy(), lo[:, 1].copy()
        self.xmax, self.ymax = hi[:, 0].copy(), hi[:, 1].copy()
        self.centre = np.array([p.vertices.mean(axis=0) for p in polys])
        self.region = np.array([p.region for p in polys], dtype=np.int64)
        self.primary_region = int(pmap.primary_region)
        self.portals = pmap.portals
        self.comp = self._components(n, pmap.portals)
        self._edge_sets: Dict = {}
        self._build_mesh(pmap)
        self._build_midpoint_graph(pmap)

    # -- connectivity through portals (the search's notion of a region)
    @staticmethod
    def _components(n, portals) -> np.ndarray:
        parent = list(range(n))

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for p in portals:
            ri, rj = find(p.i), find(p.j)
            if ri != rj:
                parent[ri] = rj
        roots = np.array([find(k) for k in range(n)], dtype=np.int64)
        _, comp = np.unique(roots, return_inverse=True)
        return comp.astype(np.int64)

    # -- the navigation mesh: every polytope edge split at portal end points
    def _build_mesh(self, pmap: PolytopeMap):
        polys = pmap.polytopes
        n = self.n
        on_edge: List[Dict[int, list]] = [dict() for _ in range(n)]
        for pi, p in enumerate(pmap.portals):
            for k, e, nb in ((p.i, p.edge_i, p.j), (p.j, p.edge_j, p.i)):
                on_edge[k].setdefault(int(e), []).append((pi, nb, p.a, p.b))
        vid_of: Dict[Tuple[int, int], int] = {}
        angle_sum: List[float] = []
        self.RX: List[List[float]] = []
        self.RY: List[List[float]] = []
        self.RV: List[List[int]] = []
        self.RN: List[List[int]] = []
        self.RP: List[List[int]] = []
        sub_of_portal: Dict[Tuple[int, int], int] = {}
        for k in range(n):
            v = polys[k].vertices
            m = len(v)
            xs: List[float] = []
            ys: List[float] = []
            nbrs: List[int] = []
            pids: List[int] = []
            for e in range(m):
                a = v[e]
                d = v[(e + 1) % m] - a
                length = float(math.hypot(d[0], d[1]))
                l2 = length * length if length > 0 else 1.0
                snap = _SNAP / length if length > 0 else 0.0
                spans = []
                cuts = [0.0, 1.0]
                for pi, nb, pa, pb in on_edge[k].get(e, ()):
                    ta = float(np.dot(pa - a, d)) / l2
                    tb = float(np.dot(pb - a, d)) / l2
                    t0, t1 = (ta, tb) if ta <= tb else (tb, ta)
                    t0 = min(max(t0, 0.0), 1.0)
                    t1 = min(max(t1, 0.0), 1.0)
                    spans.append((t0, t1, pi, nb))
                    cuts.extend((t0, t1))
                cuts.sort()
                ts = [cuts[0]]
                for t in cuts[1:]:
                    if t - ts[-1] > snap:
                        ts.append(t)
                ts[-1] = 1.0
                if len(ts) < 2:
                    ts = [0.0, 1.0]
                for s in range(len(ts) - 1):
                    t = ts[s]
                    if s == 0:
                        x, y = float(a[0]), float(a[1])
                    else:
                        x, y = float(a[0] + t * d[0]), float(a[1] + t * d[1])
                    xs.append(x)
                    ys.append(y)
                    tm = 0.5 * (ts[s] + ts[s + 1])
                    nb_here, pi_here = -1, -1
                    for t0, t1, pi, nb in spans:
                        if t0 < tm < t1:
                            nb_here, pi_here = int(nb), int(pi)
                            break
                    if pi_here >= 0:
                        sub_of_portal[(k, pi_here)] = len(nbrs)
                    nbrs.append(nb_here)
                    pids.append(pi_here)
            mm = len(xs)
            vids = []
            for r in range(mm):
                key = (int(round(xs[r] / _SNAP)), int(round(ys[r] / _SNAP)))
                vid = vid_of.get(key)
                if vid is None:
                    vid = len(angle_sum)
                    vid_of[key] = vid
                    angle_sum.append(0.0)
                vids.append(vid)
                px, py = xs[r - 1] - xs[r], ys[r - 1] - ys[r]
                qx, qy = xs[(r + 1) % mm] - xs[r], ys[(r + 1) % mm] - ys[r]
                # interior angle of a ccw convex polygon at r: angle from (next - v) to (prev - v)
                ang = math.atan2(qx * py - qy * px, qx * px + qy * py)
                if ang < 0.0:
                    ang += 2.0 * math.pi
                angle_sum[vid] += ang
            self.RX.append(xs)
            self.RY.append(ys)
            self.RV.append(vids)
            self.RN.append(nbrs)
            self.RP.append(pids)
        # a vertex is a corner (a shortest path may turn there) unless the polytopes around it
        # fill a whole neighbourhood
        self.corner = [s < 2.0 * math.pi - 1e-6 for s in angle_sum]
        self.n_vertices = len(angle_sum)
        # twin sub-edge: the same portal seen from the neighbour
        self.RT: List[List[int]] = []
        self.nexits: List[int] = []
        for k in range(n):
            tw = []
            ex = 0
            for nb, pi in zip(self.RN[k], self.RP[k]):
                if nb >= 0:
                    t = sub_of_portal.get((nb, pi), -1)
                    if t < 0:  # the neighbour lost this portal while snapping: treat as a wall
                        tw.append(-1)
                        continue
                    tw.append(t)
                    ex += 1
                else:
                    tw.append(-1)
            self.RT.append(tw)
            self.nexits.append(ex)
        for k in range(n):
            for s, t in enumerate(self.RT[k]):
                if t < 0:
                    self.RN[k][s] = -1
                    self.RP[k][s] = -1

    # -- directed portals for the midpoint rule
    def _build_midpoint_graph(self, pmap: PolytopeMap):
        self.mid = np.array([p.midpoint for p in pmap.portals], dtype=float).reshape(-1, 2)
        self.poly_portals: List[List[Tuple[int, int]]] = [[] for _ in range(self.n)]
        for pi, p in enumerate(pmap.portals):
            self.poly_portals[p.i].append((pi, p.j))
            self.poly_portals[p.j].append((pi, p.i))

    # -- queries
    def containing(self, p: np.ndarray, tol: float, mask=None) -> List[int]:
        """Polytopes containing ``p`` within ``tol``, deepest first."""
        x, y = float(p[0]), float(p[1])
        sel = (self.xmin <= x + tol) & (x - tol <= self.xmax)
        sel &= (self.ymin <= y + tol) & (y - tol <= self.ymax)
        if mask is not None:
            sel &= mask
        cand = np.flatnonzero(sel)
        if len(cand) == 0:
            return []
        found = []
        for k in cand:
            lo, hi = self.offsets[k], self.offsets[k + 1]
            viol = float(np.max(self.A[lo:hi] @ p - self.b[lo:hi]))
            if viol <= tol:
                found.append((viol, int(k)))
        found.sort()
        return [k for _, k in found]

    def edge_rows(self, key, mask: np.ndarray) -> np.ndarray:
        rows = self._edge_sets.get(key)
        if rows is None:
            rows = np.flatnonzero(mask[self.owner])
            self._edge_sets[key] = rows
        return rows

    def nearest(self, p: np.ndarray, rows: np.ndarray) -> Tuple[int, np.ndarray, float]:
        """Nearest polytope (owner of one of ``rows``) and nearest point on its boundary."""
        a = self.edge_a[rows]
        d = self.edge_d[rows]
        t = np.einsum("ij,ij->i", p - a, d) / self.edge_l2[rows]
        np.clip(t, 0.0, 1.0, out=t)
        q = a + t[:, None] * d
        dist2 = np.einsum("ij,ij->i", q - p, q - p)
        r = int(np.argmin(dist2))
        return int(self.owner[rows[r]]), q[r], float(math.sqrt(dist2[r]))

    def poly_A_b(self, k: int):
        lo, hi = self.offsets[k], self.offsets[k + 1]
        return self.A[lo:hi], self.b[lo:hi]


def _signature(pmap: PolytopeMap):
    return (id(pmap.polytopes), len(pmap.polytopes), id(pmap.portals), len(pmap.portals))


_CACHE_ATTR = "_polytope_planner_sequence_index"


def _index(pmap: PolytopeMap) -> _MapIndex:
    """The map's cached :class:`_MapIndex` (rebuilt when the polytope or portal list changed)."""
    idx = getattr(pmap, _CACHE_ATTR, None)
    if idx is None or idx.signature != _signature(pmap):
        idx = _MapIndex(pmap)
        try:
            setattr(pmap, _CACHE_ATTR, idx)
        except AttributeError:  # pragma: no cover - a map class with __slots__
            pass
    return idx


def prepare(pmap: PolytopeMap) -> None:
    """Build (once) and cache the per-map structures the queries use.

    :func:`find_sequence` and :func:`find_suitable_zone` do this on their first call; call it
    right after building or loading a map to keep that one-off cost (tens of ms on large maps)
    out of the first query. The cache lives on the map object and is rebuilt if its polytope
    or portal list is replaced.
    """
    _index(pmap)


# ----------------------------------------------------------------------------- point location
def find_suitable_zone(pmap: PolytopeMap, point, tol: float = 1e-9, region=None) -> Optional[int]:
    """Index of the polytope that contains ``point`` (within ``tol`` metres), else None.

    A point on an edge shared by several polytopes belongs to all of them; the one it is
    deepest in is returned (ties: the lowest index). ``region`` restricts the search to the
    polytopes of that region id. Raises :class:`~polytope_planner.errors.InvalidPointError` for
    a non-finite or non-2D point. An empty map gives None.

    >>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
    >>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])], [])
    >>> find_suitable_zone(pm, (0.5, 0.5)), find_suitable_zone(pm, (2.0, 0.5))
    (0, None)
    """
    p = _as_point(point, "point")
    if not pmap.polytopes:
        return None
    idx = _index(pmap)
    mask = None if region is None else (idx.region == int(region))
    found = idx.containing(p, float(tol), mask)
    return found[0] if found else None


def _move_into(idx: _MapIndex, p: np.ndarray, rows: np.ndarray, margin: float):
    """Nearest point of the polytopes owning ``rows``, moved ``margin`` inside: (k, q, dist)."""
    k, q, _ = idx.nearest(p, rows)
    A, b = idx.poly_A_b(k)
    c = idx.centre[k]
    depth_c = float(np.min(b - A @ c))
    step = margin
    used = q
    for _ in range(60):
        dvec = c - q
        nd = float(math.hypot(dvec[0], dvec[1]))
        if nd <= step or depth_c <= 0.0:
            used = c.copy()
            break
        used = q + dvec * (step / nd)
        if float(np.max(A @ used - b)) < 0.0:
            break
        step *= 2.0
    return k, used, float(math.hypot(used[0] - p[0], used[1] - p[1]))


# ----------------------------------------------------------------------------- funnel
def oriented_portals(pmap: PolytopeMap, indices: Sequence[int], portal_indices=None):
    """``[(left, right), ...]`` end points of each portal as seen going from S_k to S_{k+1}.

    Raises :class:`~polytope_planner.errors.NoSequenceError` when two consecutive polytopes
    share no portal.
    """
    out = []
    for k in range(len(indices) - 1):
        a, b = int(indices[k]), int(indices[k + 1])
        if portal_indices is not None:
            port = pmap.portals[portal_indices[k]]
        else:
            port = pmap.portal_between(a, b)
        if port is None or {port.i, port.j} != {a, b}:
            raise NoSequenceError("polytopes %d and %d share no portal" % (a, b))
        v = pmap.polytopes[a].vertices
        e = port.edge_of(a)
        d = v[(e + 1) % len(v)] - v[e]
        # S_a lies left of its ccw edge; leaving through it, the later point is on the left
        if float(np.dot(port.b - port.a, d)) >= 0.0:
            out.append((np.asarray(port.b, float), np.asarray(port.a, float)))
        else:
            out.append((np.asarray(port.a, float), np.asarray(port.b, float)))
    return out


def funnel(start, goal, portals, touch: float = 1e-9) -> np.ndarray:
    """Shortest polyline from ``start`` to ``goal`` crossing the segments ``portals`` in order.

    ``portals`` is a sequence of ``(left, right)`` points as seen by a traveller going from the
    start to the goal, consecutive portals bounding one convex cell (the simple stupid funnel
    algorithm, exact for such a corridor). Portals that pass within ``touch`` metres of the
    current apex are already crossed there and are skipped (a corridor that winds around a
    vertex, a start on a portal). Returns a (k, 2) array.

    >>> funnel((0, 0), (2, 0), [((1, 1), (1, 0.5))]).tolist()
    [[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]]
    """
    sx, sy = float(start[0]), float(start[1])
    gx, gy = float(goal[0]), float(goal[1])
    pl = [(sx, sy)] + [(float(lf[0]), float(lf[1])) for lf, _ in portals] + [(gx, gy)]
    pr = [(sx, sy)] + [(float(rt[0]), float(rt[1])) for _, rt in portals] + [(gx, gy)]
    npt = len(pl)
    t2 = touch * touch

    def touches(i, ax, ay):
        (x0, y0), (x1, y1) = pl[i], pr[i]
        dx, dy = x1 - x0, y1 - y0
        dd = dx * dx + dy * dy
        t = 0.0 if dd <= 0.0 else ((ax - x0) * dx + (ay - y0) * dy) / dd
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        ex, ey = x0 + t * dx - ax, y0 + t * dy - ay
        return ex * ex + ey * ey <= t2

    pts = [(sx, sy)]
    ax, ay = sx, sy
    lx, ly = sx, sy
    rx, ry = sx, sy
    ai = li = ri = 0
    i = 1
    while i < npt - 1 and touches(i, ax, ay):
        i += 1
    while i < npt:
        nlx, nly = pl[i]
        nrx, nry = pr[i]
        apex_moved = False
        # right side: tighten when the new right point is left of (or on) the right ray
        if (rx - ax) * (nry - ay) - (ry - ay) * (nrx - ax) >= 0.0:
            if (ax == rx and ay == ry) or ((lx - ax) * (nry - ay) - (ly - ay) * (nrx - ax) < 0.0):
                rx, ry, ri = nrx, nry, i
            else:  # crosses the left side: the left point is a corner of the path
                ax, ay, ai = lx, ly, li
                apex_moved = True
        # left side: tighten when the new left point is right of (or on) the left ray
        if not apex_moved and (lx - ax) * (nly - ay) - (ly - ay) * (nlx - ax) <= 0.0:
            if (ax == lx and ay == ly) or ((rx - ax) * (nly - ay) - (ry - ay) * (nlx - ax) > 0.0):
                lx, ly, li = nlx, nly, i
            else:
                ax, ay, ai = rx, ry, ri
                apex_moved = True
        if apex_moved:
            pts.append((ax, ay))
            lx, ly, rx, ry = ax, ay, ax, ay
            li = ri = ai
            i = ai + 1
            while i < npt - 1 and touches(i, ax, ay):
                i += 1
            continue
        i += 1
    if pts[-1] != (gx, gy) or len(pts) == 1:
        pts.append((gx, gy))
    return np.array(pts, dtype=float)


def _polyline_length(pts: np.ndarray) -> float:
    if len(pts) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def corridor_shortest_path(pmap: PolytopeMap, indices: Sequence[int], start, goal):
    """Shortest polyline (k, 2) and its length from ``start`` to ``goal`` inside the corridor
    ``indices`` (consecutive polytopes must share a portal)."""
    s = _as_point(start, "start")
    g = _as_point(goal, "goal")
    pts = funnel(s, g, oriented_portals(pmap, indices))
    return pts, _polyline_length(pts)


# ----------------------------------------------------------------------------- search
def _h_value(rx, ry, lx, ly, qx, qy, tx, ty):
    """min over p in segment [l, q] of |r p| + |p t| (Polyanya's heuristic)."""
    ux, uy = qx - lx, qy - ly
    uu = ux * ux + uy * uy
    if uu <= 0.0:
        return math.hypot(lx - rx, ly - ry) + math.hypot(tx - lx, ty - ly)
    cr = ux * (ry - ly) - uy * (rx - lx)
    ct = ux * (ty - ly) - uy * (tx - lx)
    if (cr > 0.0 and ct > 0.0) or (cr < 0.0 and ct < 0.0):
        # same side: reflect the target through the line of the interval
        f = 2.0 * ct / uu
        tx, ty = tx + f * uy, ty - f * ux
        ct = -ct
    den = cr - ct
    if abs(den) <= 1e-300:
        via_l = math.hypot(lx - rx, ly - ry) + math.hypot(tx - lx, ty - ly)
        via_q = math.hypot(qx - rx, qy - ry) + math.hypot(tx - qx, ty - qy)
        return min(via_l, via_q)
    w = cr / den
    xx, xy = rx + w * (tx - rx), ry + w * (ty - ry)
    s = ((xx - lx) * ux + (xy - ly) * uy) / uu
    if s < 0.0:
        return math.hypot(lx - rx, ly - ry) + math.hypot(tx - lx, ty - ly)
    if s > 1.0:
        return math.hypot(qx - rx, qy - ry) + math.hypot(tx - qx, ty - qy)
    return math.hypot(tx - rx, ty - ry)


def _search_shortest(idx: _MapIndex, start, goal, start_polys, goal_polys):
    """Polyanya-style exact search. Returns (chain of (poly, portal)), cost, stats) or None."""
    RX, RY, RV, RN, RT, RP = idx.RX, idx.RY, idx.RV, idx.RN, idx.RT, idx.RP
    corner = idx.corner
    nexits = idx.nexits
    goal_set = set(goal_polys)
    sx, sy = float(start[0]), float(start[1])
    tx, ty = float(goal[0]), float(goal[1])
    # node: (g, rx, ry, rvid, lx, ly, qx, qy, l_at_vertex, r_at_vertex, poly, entry, parent,
    #        portal); interval end points: l = left, q = right, seen from the root
    nodes: list = []
    heap: list = []
    best_root: Dict[int, float] = {}
    push = heapq.heappush
    pop = heapq.heappop
    hyp = math.hypot
    counter = 0
    generated = 0
    expanded = 0
    oeps = _ORIENT_EPS

    def admit(nb):
        return nexits[nb] > 1 or nb in goal_set

    # initial nodes: every portal of every polytope holding the start
    for sp in start_polys:
        xs, ys, nbs, tws, pis = RX[sp], RY[sp], RN[sp], RT[sp], RP[sp]
        m = len(xs)
        for j in range(m):
            nb = nbs[j]
            if nb < 0 or not admit(nb):
                continue
            j1 = j + 1 if j + 1 < m else 0
            ax, ay, bx, by = xs[j], ys[j], xs[j1], ys[j1]
            ex, ey = bx - ax, by - ay
            el = hyp(ex, ey)
            if el <= 0.0:
                continue
            if abs(ex * (sy - ay) - ey * (sx - ax)) <= oeps * el:
                # the start is on this sub-edge's line: on the sub-edge itself, the neighbour
                # holds the start too (it is a start polytope); else the expansion of this
                # edge-on interval turns at its nearer end point
                tt = (ex * (sx - ax) + ey * (sy - ay)) / (el * el)
                if -oeps <= tt * el <= el + oeps:
                    continue
            # seen from inside, the sub-edge's first point is on the right
            node = (0.0, sx, sy, -1, bx, by, ax, ay, True, True, nb, tws[j], -1 - sp, pis[j])
            f = _h_value(sx, sy, bx, by, ax, ay, tx, ty)
            nodes.append(node)
            push(heap, (f, 0.0, counter, len(nodes) - 1))
            counter += 1
            generated += 1

    final = -1
    final_cost = math.inf
    while heap:
        f, _, _, ni = pop(heap)
        node = nodes[ni]
        g, rx, ry, rv, lx, ly, qx, qy, lv, qv, P, e = node[:12]
        if P in goal_set:
            final, final_cost = ni, f
            break
        if rv >= 0 and best_root.get(rv, math.inf) * (1.0 + _REL_EPS) + _REL_EPS < g:
            continue
        expanded += 1
        xs, ys, vs, nbs, tws, pis = RX[P], RY[P], RV[P], RN[P], RT[P], RP[P]
        m = len(xs)
        dqx, dqy = qx - rx, qy - ry
        dlx, dly = lx - rx, ly - ry
        nq = hyp(dqx, dqy)
        nl = hyp(dlx, dly)
        succ = []  # (root kind: 0 same, 1 right end, 2 left end, j, t0, t1)
        # the interval as seen from the root must turn counter-clockwise from right to left
        collinear = nq <= 1e-12 or nl <= 1e-12 or (dqx * dly - dqy * dlx) <= 1e-12 * nq * nl
        if collinear:
            # the root sees the interval edge-on: turn at its nearer end point, if possible
            if nl <= 1e-12 or (nq > 1e-12 and nl <= nq):
                kind, at_v, vtx = 2, lv, vs[e]
                if nl <= 1e-12:
                    kind = 0  # the root is that end point
            else:
                kind, at_v, vtx = 1, qv, vs[(e + 1) % m]
                if nq <= 1e-12:
                    kind = 0
            if kind != 0 and not (at_v and corner[vtx]):
                continue
            for s in range(1, m):
                j = (e + s) % m
                if nbs[j] >= 0 and admit(nbs[j]):
                    succ.append((kind, j, 0.0, 1.0))
        else:
            uqx, uqy = dqx / nq, dqy / nq
            ulx, uly = dlx / nl, dly / nl
            turn_r = qv and corner[vs[(e + 1) % m]]
            turn_l = lv and corner[vs[e]]
            for s in range(1, m):
                j = (e + s) % m
                nb = nbs[j]
                if nb < 0 or not admit(nb):
                    continue
                j1 = j + 1 if j + 1 < m else 0
                ax, ay, bx, by = xs[j], ys[j], xs[j1], ys[j1]
                # signed distances to the right ray (> 0: inside) and to the left ray (< 0: in)
                sra = uqx * (ay - ry) - uqy * (ax - rx)
                srb = uqx * (by - ry) - uqy * (bx - rx)
                sla = ulx * (ay - ry) - uly * (ax - rx)
                slb = ulx * (by - ry) - uly * (bx - rx)
                if -oeps <= sra <= oeps:
                    sra = 0.0
                if -oeps <= srb <= oeps:
                    srb = 0.0
                if -oeps <= sla <= oeps:
                    sla = 0.0
                if -oeps <= slb <= oeps:
                    slb = 0.0
                # part with sr >= 0
                if sra >= 0.0 and srb >= 0.0:
                    r0, r1 = 0.0, 1.0
                elif sra < 0.0 and srb < 0.0:
                    r0, r1 = 2.0, -1.0
                elif sra < 0.0:
                    r0, r1 = sra / (sra - srb), 1.0
                else:
                    r0, r1 = 0.0, sra / (sra - srb)
                # part with sl <= 0
                if sla <= 0.0 and slb <= 0.0:
                    l0, l1 = 0.0, 1.0
                elif sla > 0.0 and slb > 0.0:
                    l0, l1 = 2.0, -1.0
                elif sla <= 0.0:
                    l0, l1 = 0.0, sla / (sla - slb)
                else:
                    l0, l1 = sla / (sla - slb), 1.0
                t0 = r0 if r0 > l0 else l0
                t1 = r1 if r1 < l1 else l1
                if t0 <= t1:
                    succ.append((0, j, t0, t1))
                if turn_r:
                    # right of the right ray: sr < 0
                    if sra < 0.0 and srb < 0.0:
                        succ.append((1, j, 0.0, 1.0))
                    elif sra < 0.0:
                        succ.append((1, j, 0.0, sra / (sra - srb)))
                    elif srb < 0.0:
                        succ.append((1, j, sra / (sra - srb), 1.0))
                if turn_l:
                    if sla > 0.0 and slb > 0.0:
                        succ.append((2, j, 0.0, 1.0))
                    elif slb > 0.0:
                        succ.append((2, j, sla / (sla - slb), 1.0))
                    elif sla > 0.0:
                        succ.append((2, j, 0.0, sla / (sla - slb)))
        gq = gl = -1.0
        for kind, j, t0, t1 in succ:
            j1 = j + 1 if j + 1 < m else 0
            ax, ay, bx, by = xs[j], ys[j], xs[j1], ys[j1]
            ex, ey = bx - ax, by - ay
            elen = hyp(ex, ey)
            if t0 * elen <= 1e-12:
                t0 = 0.0
            if (1.0 - t1) * elen <= 1e-12:
                t1 = 1.0
            if (t1 - t0) * elen <= 1e-12:
                continue
            if kind == 0:
                ng, nrx, nry, nrv = g, rx, ry, rv
            elif kind == 1:
                if gq < 0.0:
                    gq = g + nq
                ng, nrx, nry, nrv = gq, qx, qy, vs[(e + 1) % m]
            else:
                if gl < 0.0:
                    gl = g + nl
                ng, nrx, nry, nrv = gl, lx, ly, vs[e]
            if kind != 0 and nrv >= 0:
                old = best_root.get(nrv)
                if old is not None and old * (1.0 + _REL_EPS) + _REL_EPS < ng:
                    continue
                if old is None or ng < old:
                    best_root[nrv] = ng
            # successor interval on sub-edge j: right end at t0 (near a), left end at t1
            if t0 == 0.0:
                sqx, sqy = ax, ay
            else:
                sqx, sqy = ax + t0 * ex, ay + t0 * ey
            if t1 == 1.0:
                slx, sly = bx, by
            else:
                slx, sly = ax + t1 * ex, ay + t1 * ey
            nb = nbs[j]
            child = (
                ng,
                nrx,
                nry,
                nrv,
                slx,
                sly,
                sqx,
                sqy,
                t1 == 1.0,
                t0 == 0.0,
                nb,
                tws[j],
                ni,
                pis[j],
            )
            h = _h_value(nrx, nry, slx, sly, sqx, sqy, tx, ty)
            nodes.append(child)
            push(heap, (ng + h, -ng, counter, len(nodes) - 1))
            counter += 1
            generated += 1
    stats = {"expanded": expanded, "generated": generated}
    if final < 0:
        return None, math.inf, stats
    chain = []
    ni = final
    while ni >= 0:
        node = nodes[ni]
        chain.append((node[10], node[13]))
        ni = node[12]
    chain.append((-1 - ni, -1))
    chain.reverse()
    return chain, final_cost, stats


def _search_midpoint(idx: _MapIndex, start, goal, start_polys, goal_polys):
    """Dijkstra over directed portals with midpoint-to-midpoint costs (the seed's rule)."""
    mid = idx.mid
    goal_set = set(goal_polys)
    sx, sy = float(start[0]), float(start[1])
    tx, ty = float(goal[0]), float(goal[1])
    dist: Dict[Tuple[int, int], float] = {}
    prev: Dict[Tuple[int, int], Tuple] = {}
    heap: list = []
    counter = 0
    for sp in start_polys:
        for pi, nb in idx.poly_portals[sp]:
            state = (pi, nb)
            d = math.hypot(mid[pi, 0] - sx, mid[pi, 1] - sy)
            if d < dist.get(state, math.inf):
                dist[state] = d
                prev[state] = (-1 - sp,)
                heapq.heappush(heap, (d, counter, state))
                counter += 1
    best = math.inf
    best_state = None
    expanded = 0
    while heap:
        d, _, state = heapq.heappop(heap)
        if d > dist.get(state, math.inf) or d >= best:
            continue
        expanded += 1
        pi, P = state
        mx, my = mid[pi, 0], mid[pi, 1]
        if P in goal_set:
            tot = d + math.hypot(tx - mx, ty - my)
            if tot < best:
                best, best_state = tot, state
        for pj, nb in idx.poly_portals[P]:
            if pj == pi:
                continue
            nd = d + math.hypot(mid[pj, 0] - mx, mid[pj, 1] - my)
            st = (pj, nb)
            if nd < dist.get(st, math.inf):
                dist[st] = nd
                prev[st] = state
                heapq.heappush(heap, (nd, counter, st))
                counter += 1
    stats = {"expanded": expanded, "generated": counter}
    if best_state is None:
        return None, math.inf, stats
    chain = []
    st = best_state
    while len(st) == 2:
        chain.append((st[1], st[0]))
        st = prev[st]
    chain.append((-1 - st[0], -1))
    chain.reverse()
    return chain, best, stats


def _remove_loops(chain):
    """Drop the cycles of a (polytope, entry portal) chain (a corridor never needs one)."""
    out: List[Tuple[int, int]] = []
    where: Dict[int, int] = {}
    for poly, portal in chain:
        if poly in where:
            cut = where[poly]
            for pp, _ in out[cut + 1 :]:
                where.pop(pp, None)
            del out[cut + 1 :]
            continue
        where[poly] = len(out)
        out.append((poly, portal))
    return out


# ----------------------------------------------------------------------------- main entry
def find_sequence(
    pmap: PolytopeMap, start, goal, options: Optional[SequenceOptions] = None
) -> PolytopeSequence:
    """The sequence of connected polytopes S_1..S_q from ``start`` to ``goal`` (metres).

    See the module documentation for the rules. Raises
    :class:`~polytope_planner.errors.InvalidPointError` (start or goal not a finite 2D point),
    :class:`~polytope_planner.errors.EmptyMapError` (no polytope),
    :class:`~polytope_planner.errors.PointTooFarError` (a point would move more than
    ``options.max_move``), :class:`~polytope_planner.errors.GoalUnreachableError` (goal in
    another region and ``goal_other_region="error"``),
    :class:`~polytope_planner.errors.InvalidParameterError` (bad options).
    """
    if options is None:
        options = SequenceOptions()
    t_start = time.perf_counter()
    if not isinstance(options, SequenceOptions):
        raise InvalidParameterError(
            "options must be a SequenceOptions, got %s" % type(options).__name__
        )
    s_orig = _as_point(start, "start")
    g_orig = _as_point(goal, "goal")
    if not pmap.polytopes:
        raise EmptyMapError("the polytope map has no polytope")
    idx = _index(pmap)
    tol = options.zone_tol
    timings: Dict[str, float] = {}

    # -- start
    start_polys = idx.containing(s_orig, tol)
    s_used, start_move = s_orig, None
    if not start_polys:
        primary = idx.region == idx.primary_region
        if not primary.any():
            primary = np.ones(idx.n, dtype=bool)
        rows = idx.edge_rows(("region", idx.primary_region), primary)
        k, s_used, dist = _move_into(idx, s_orig, rows, options.move_margin)
        if dist > options.max_move:
            raise PointTooFarError(
                "start (%.6g, %.6g) is %.3f m from the free space of the primary region, "
                "more than max_move = %.3f m" % (s_orig[0], s_orig[1], dist, options.max_move)
            )
        start_move = PointMove(s_orig.copy(), s_used, dist, MOVE_START_OUTSIDE)
        start_polys = idx.containing(s_used, tol) or [k]
    comp = int(idx.comp[start_polys[0]])
    if len(start_polys) > 1:
        # a start where polytopes of several regions touch: prefer the region of the goal
        start_comps = set(int(idx.comp[k]) for k in start_polys)
        if len(start_comps) > 1:
            for k in idx.containing(g_orig, tol):
                if int(idx.comp[k]) in start_comps:
                    comp = int(idx.comp[k])
                    break
    start_polys = [k for k in start_polys if idx.comp[k] == comp]

    # -- goal
    in_comp = idx.comp == comp
    goal_polys = idx.containing(g_orig, tol, in_comp)
    g_used, goal_move = g_orig, None
    if not goal_polys:
        elsewhere = idx.containing(g_orig, tol)
        if elsewhere and options.goal_other_region == "error":
            raise GoalUnreachableError(
                "goal (%.6g, %.6g) is in polytope %d (region %d), not connected to the start's "
                "region (polytope %d, region %d)"
                % (
                    g_orig[0],
                    g_orig[1],
                    elsewhere[0],
                    idx.region[elsewhere[0]],
                    start_polys[0],
                    idx.region[start_polys[0]],
                )
            )
        reason = MOVE_GOAL_OTHER_REGION if elsewhere else MOVE_GOAL_OUTSIDE
        rows = idx.edge_rows(("comp", comp), in_comp)
        k, g_used, dist = _move_into(idx, g_orig, rows, options.move_margin)
        if dist > options.max_move:
            raise PointTooFarError(
                "goal (%.6g, %.6g) is %.3f m from the free space of the start's region (%s), "
                "more than max_move = %.3f m"
                % (g_orig[0], g_orig[1], dist, reason, options.max_move)
            )
        goal_move = PointMove(g_orig.copy(), g_used, dist, reason)
        goal_polys = idx.containing(g_used, tol, in_comp) or [k]
    t_located = time.perf_counter()
    timings["locate"] = (t_located - t_start) * 1e3

    stats: Dict = {}
    common = [k for k in start_polys if k in set(goal_polys)]
    if common:
        chain = [(common[0], -1)]
        search_cost = math.hypot(g_used[0] - s_used[0], g_used[1] - s_used[1])
        stats.update(expanded=0, generated=0)
    else:
        if options.rule == "midpoint":
            chain, search_cost, st = _search_midpoint(idx, s_used, g_used, start_polys, goal_polys)
        else:
            chain, search_cost, st = _search_shortest(idx, s_used, g_used, start_polys, goal_polys)
            if chain is None:  # pragma: no cover - numerical failure of the exact search
                chain, _, st2 = _search_midpoint(idx, s_used, g_used, start_polys, goal_polys)
                st["fallback"] = "exact search found no route; midpoint rule used"
                st["fallback_stats"] = st2
        stats.update(st)
        if chain is None:
            raise NoSequenceError(  # pragma: no cover - same component implies a route
                "no sequence of polytopes joins start %s and goal %s"
                % (s_used.tolist(), g_used.tolist())
            )
        chain = _remove_loops(chain)
    t_searched = time.perf_counter()
    timings["search"] = (t_searched - t_located) * 1e3

    indices = tuple(int(k) for k, _ in chain)
    pidx = tuple(int(p) for _, p in chain[1:])
    sides = oriented_portals(pmap, indices, pidx)
    polyline = funnel(s_used, g_used, sides)
    length = _polyline_length(polyline)
    t_done = time.perf_counter()
    timings["funnel"] = (t_done - t_searched) * 1e3
    timings["total"] = (t_done - t_start) * 1e3
    if options.rule == "midpoint":
        stats["midpoint_length"] = float(search_cost)
    else:
        stats["search_length"] = float(search_cost)
        stats["search_gap"] = float(length - search_cost)
    return PolytopeSequence(
        indices=indices,
        portals=tuple(pmap.portals[p] for p in pidx),
        start=s_used,
        goal=g_used,
        start_move=start_move,
        goal_move=goal_move,
        polyline=polyline,
        length=length,
        timings_ms=timings,
        portal_indices=pidx,
        portal_sides=tuple(sides),
        rule=options.rule,
        stats=stats,
    )
