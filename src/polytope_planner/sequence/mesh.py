"""The navigation mesh the corridor search walks: polytope edges split at portal end points.

Every edge of every polytope is cut where a portal starts or ends, so that each piece (a
*sub-edge*) is either a wall or part of exactly one portal. Pieces are listed per polytope in
counter-clockwise order; the same portal seen from the neighbour is its *twin*. Vertices are
shared between polytopes (merged on a grid of ``_SNAP`` metres), and a vertex is a *corner*,
where a shortest path may turn, unless the polytopes around it fill a whole neighbourhood
(their interior angles sum to 2 pi).
"""

import math
from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

from ..maps.polytope_map import PolytopeMap

__all__ = ["NavigationMesh"]

# portal end points closer than this (m) to an edge end are snapped onto it
_SNAP = 1e-7
# a vertex whose interior angles sum to less than 2 pi minus this (rad) is a corner
_FULL_TURN_EPS = 1e-6


@dataclass(frozen=True, eq=False, repr=False)
class NavigationMesh:
    """Sub-edges, shared vertices, corners and portal adjacency of a polytope map
    (:meth:`build`).

    Per polytope ``k`` (tuples, one entry per sub-edge in counter-clockwise order; sub-edge
    ``s`` runs from point ``s`` to point ``s + 1``):

    - ``xs[k]``, ``ys[k]``: the coordinates of the sub-edges' first points (m);
    - ``vertex_ids[k]``: the shared vertex id of those points (``corner[id]`` tells whether a
      path may turn there);
    - ``neighbours[k]``: the polytope across the sub-edge, -1 for a wall;
    - ``portal_ids[k]``: the index of its portal in ``pmap.portals``, -1 for a wall;
    - ``twins[k]``: the index of the same sub-edge in the neighbour's lists, -1 for a wall;
    - ``exits[k]``: the number of sub-edges of ``k`` that lead to a neighbour.

    For the midpoint rule: ``portal_midpoints`` (P, 2) and ``poly_portals[k]``, the
    ``(portal index, neighbour)`` pairs of polytope ``k``.

    Frozen, made of tuples and a read-only array, so one mesh may serve several threads.
    """

    n: int
    xs: Tuple[Tuple[float, ...], ...]
    ys: Tuple[Tuple[float, ...], ...]
    vertex_ids: Tuple[Tuple[int, ...], ...]
    neighbours: Tuple[Tuple[int, ...], ...]
    portal_ids: Tuple[Tuple[int, ...], ...]
    twins: Tuple[Tuple[int, ...], ...]
    exits: Tuple[int, ...]
    corner: Tuple[bool, ...]
    n_vertices: int
    portal_midpoints: np.ndarray
    poly_portals: Tuple[Tuple[Tuple[int, int], ...], ...]

    @classmethod
    def build(cls, pmap: PolytopeMap) -> "NavigationMesh":
        """The mesh of ``pmap`` (which may be empty; it is not modified)."""
        n = len(pmap.polytopes)
        on_edge = _portals_on_edges(pmap)
        vertex_of: Dict[Tuple[int, int], int] = {}
        angle_sum: List[float] = []
        sub_of_portal: Dict[Tuple[int, int], int] = {}
        xs, ys, vids, nbrs, pids = [], [], [], [], []
        for k, poly in enumerate(pmap.polytopes):
            x, y, nb, pi = _split_edges(k, poly.vertices, on_edge[k], sub_of_portal)
            xs.append(x)
            ys.append(y)
            nbrs.append(nb)
            pids.append(pi)
            vids.append(_vertex_ids(x, y, vertex_of, angle_sum))
        twins, exits = _twins(nbrs, pids, sub_of_portal)
        mid = np.array([p.midpoint for p in pmap.portals], dtype=float).reshape(-1, 2)
        mid.flags.writeable = False
        poly_portals: List[List[Tuple[int, int]]] = [[] for _ in range(n)]
        for pi, p in enumerate(pmap.portals):
            poly_portals[p.i].append((pi, p.j))
            poly_portals[p.j].append((pi, p.i))
        return cls(
            n=n,
            xs=_tuples(xs),
            ys=_tuples(ys),
            vertex_ids=_tuples(vids),
            neighbours=_tuples(nbrs),
            portal_ids=_tuples(pids),
            twins=_tuples(twins),
            exits=tuple(exits),
            corner=tuple(s < 2.0 * math.pi - _FULL_TURN_EPS for s in angle_sum),
            n_vertices=len(angle_sum),
            portal_midpoints=mid,
            poly_portals=_tuples(poly_portals),
        )


def _tuples(lists) -> tuple:
    return tuple(tuple(x) for x in lists)


def _portals_on_edges(pmap: PolytopeMap) -> List[Dict[int, list]]:
    """Per polytope: edge index -> ``[(portal index, neighbour, a, b), ...]`` on that edge."""
    on_edge: List[Dict[int, list]] = [dict() for _ in range(len(pmap.polytopes))]
    for pi, p in enumerate(pmap.portals):
        for k, e, nb in ((p.i, p.edge_i, p.j), (p.j, p.edge_j, p.i)):
            on_edge[k].setdefault(int(e), []).append((pi, nb, p.a, p.b))
    return on_edge


def _edge_cuts(a: np.ndarray, d: np.ndarray, portals) -> Tuple[List[float], list]:
    """Parameters ``t`` in [0, 1] where the edge ``a + t d`` is cut (snapped within
    ``_SNAP``), and the ``(t0, t1, portal, neighbour)`` spans of its portals."""
    length = float(math.hypot(d[0], d[1]))
    l2 = length * length if length > 0 else 1.0
    snap = _SNAP / length if length > 0 else 0.0
    spans = []
    cuts = [0.0, 1.0]
    for pi, nb, pa, pb in portals:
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
    return ts, spans


def _split_edges(k: int, v: np.ndarray, on_edge: Dict[int, list], sub_of_portal: Dict):
    """The sub-edges of polytope ``k`` (vertices ``v``, ccw): first points, neighbours and
    portal indices; records ``sub_of_portal[(k, portal)] = sub-edge index``."""
    m = len(v)
    xs: List[float] = []
    ys: List[float] = []
    nbrs: List[int] = []
    pids: List[int] = []
    for e in range(m):
        a = v[e]
        d = v[(e + 1) % m] - a
        ts, spans = _edge_cuts(a, d, on_edge.get(e, ()))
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
    return xs, ys, nbrs, pids


def _vertex_ids(xs: List[float], ys: List[float], vertex_of: Dict, angle_sum: List[float]):
    """Shared ids of the points ``(xs, ys)`` of one ccw convex polygon; adds each point's
    interior angle to ``angle_sum[id]`` (new ids are appended)."""
    mm = len(xs)
    vids = []
    for r in range(mm):
        key = (int(round(xs[r] / _SNAP)), int(round(ys[r] / _SNAP)))
        vid = vertex_of.get(key)
        if vid is None:
            vid = len(angle_sum)
            vertex_of[key] = vid
            angle_sum.append(0.0)
        vids.append(vid)
        px, py = xs[r - 1] - xs[r], ys[r - 1] - ys[r]
        qx, qy = xs[(r + 1) % mm] - xs[r], ys[(r + 1) % mm] - ys[r]
        # interior angle of a ccw convex polygon at r: angle from (next - v) to (prev - v)
        ang = math.atan2(qx * py - qy * px, qx * px + qy * py)
        if ang < 0.0:
            ang += 2.0 * math.pi
        angle_sum[vid] += ang
    return vids


def _twins(nbrs: List[List[int]], pids: List[List[int]], sub_of_portal: Dict):
    """``(twins, exits)``; a portal sub-edge whose neighbour lost it while snapping becomes a
    wall (its entries in ``nbrs`` and ``pids`` are set to -1)."""
    twins: List[List[int]] = []
    exits: List[int] = []
    for k in range(len(nbrs)):
        tw = []
        ex = 0
        for nb, pi in zip(nbrs[k], pids[k]):
            t = sub_of_portal.get((nb, pi), -1) if nb >= 0 else -1
            tw.append(t)
            if t >= 0:
                ex += 1
        twins.append(tw)
        exits.append(ex)
    for k in range(len(nbrs)):
        for s, t in enumerate(twins[k]):
            if t < 0:
                nbrs[k][s] = -1
                pids[k][s] = -1
    return twins, exits
