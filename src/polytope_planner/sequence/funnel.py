"""The shortest polyline through a corridor: oriented portals and the funnel algorithm.

A corridor is a chain of convex polytopes, consecutive ones sharing a portal. The shortest
polyline from a start in the first to a goal in the last crosses the portals in order and
turns only at portal end points. The funnel algorithm (cf. Lee and Preparata, *Euclidean
shortest paths in the presence of rectilinear barriers*, Networks 14, 1984; here in the
"simple stupid funnel" form of Mononen, 2010) finds it in one pass over the portals, each seen
as a ``(left, right)`` pair by a traveller going from the start to the goal.
"""

from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..errors import NoSequenceError
from ..maps.polytope_map import PolytopeMap
from ..options import point

__all__ = ["corridor_shortest_path", "funnel", "oriented_portals", "polyline_length"]


def oriented_portals(
    pmap: PolytopeMap, indices: Sequence[int], portal_indices: Optional[Sequence[int]] = None
) -> List[Tuple[np.ndarray, np.ndarray]]:
    """``[(left, right), ...]`` end points of each portal as seen going from S_k to S_{k+1}.

    Parameters
    ----------
    pmap : the polytope map.
    indices : the corridor S_1..S_q, indices into ``pmap.polytopes``.
    portal_indices : the q-1 portals between them, indices into ``pmap.portals``; by
        default the portal :meth:`~polytope_planner.maps.polytope_map.PolytopeMap.portal_between`
        each pair.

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
    start to the goal, consecutive portals bounding one convex cell (the funnel algorithm,
    exact for such a corridor). Portals that pass within ``touch`` metres of the current apex
    are already crossed there and are skipped (a corridor that winds around a vertex, a start
    on a portal). Returns a (k, 2) array from ``start`` to ``goal``.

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


def polyline_length(pts: np.ndarray) -> float:
    """Length of the (k, 2) polyline ``pts`` (0 for fewer than two points)."""
    if len(pts) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def corridor_shortest_path(pmap: PolytopeMap, indices: Sequence[int], start, goal):
    """``(polyline, length)``: the shortest (k, 2) polyline from ``start`` to ``goal`` inside
    the corridor ``indices`` and its length (m).

    Consecutive polytopes must share a portal
    (:class:`~polytope_planner.errors.NoSequenceError` otherwise); ``start`` and ``goal``
    must be finite 2D points (:class:`~polytope_planner.errors.InvalidPointError`).
    """
    s = point(start, "start")
    g = point(goal, "goal")
    pts = funnel(s, g, oriented_portals(pmap, indices))
    return pts, polyline_length(pts)
