"""How many control points a path has, and which convex set holds each interval.

A clamped uniform B-spline of degree ``d`` with ``n`` control points has ``m = n - d``
intervals; interval ``j`` is a Bézier curve whose ``d + 1`` Bézier points depend on
``P_{j+1}..P_{j+d+1}`` only. For a sequence ``S_1..S_q`` (``X_k = S_{k,k+1}`` its extended
polytopes, ``T_k`` its transition zones, paper (6)-(8)) each method fixes ``n`` and assigns
every interval to one ``X_k`` (its *slot*, 0-based ``k``):

- ``bezier_min``: ``n = q + d``; interval ``j`` in ``X_j`` (the fewest control points).
- ``bezier_guarantee`` and ``bspline_guarantee``: ``n = d (q - 1) + 2``; interval 1 in
  ``X_1``, intervals ``d (k - 2) + 2 .. d (k - 1) + 1`` in ``X_k`` (``k = 2..q-1``), the last
  in ``X_q`` (paper Prop. 1; ``X_q = S_q`` there, here its mirror of ``X_1``: see
  :mod:`~polytope_planner.path.corridor`). :func:`control_layout` generalises it with extra control
  points per polytope, which keep the algebraic feasible point (paper (25)).

With ``q = 1`` every method has ``n = d + 1`` and one interval in ``S_1``.

>>> num_control_points("bezier_guarantee", 2, 17)   # paper Table I: n = 34, nbar = 65
34
>>> interval_slots("bezier_guarantee", 3, 4).tolist()
[0, 1, 1, 1, 2, 2, 2, 3]
"""

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InvalidParameterError
from ..options import METHODS, choice, degree
from .corridor import Corridor, portal_crossings

__all__ = [
    "control_layout",
    "extra_points_by_length",
    "extra_points_graded",
    "guide_extents",
    "interval_slots",
    "layout_extra",
    "layout_slots",
    "num_control_points",
]


def num_control_points(method: str, d: int, q: int) -> int:
    """``n`` of ``method`` (one of :data:`~polytope_planner.options.METHODS`) for degree ``d``
    and ``q`` polytopes; ``d + 1`` when ``q = 1``."""
    choice(method, "method", METHODS)
    d = degree(d)
    if q < 1:
        raise InvalidParameterError("sequence length q must be >= 1, got %r" % (q,))
    if q == 1:
        return d + 1
    if method == "bezier_min":
        return q + d
    return d * (q - 1) + 2


def interval_slots(method: str, d: int, q: int) -> np.ndarray:
    """``(n - d,)``: the sequence position (0-based ``k``, set ``X_k``) of each interval."""
    n = num_control_points(method, d, q)
    m = n - d
    if q == 1:
        return np.zeros(m, dtype=np.int64)
    if method == "bezier_min":
        return np.arange(m, dtype=np.int64)
    slots = np.empty(m, dtype=np.int64)
    slots[0] = 0
    slots[1 : m - 1] = 1 + (np.arange(m - 2) // d)
    slots[m - 1] = q - 1
    return slots


def control_layout(
    d: int, q: int, extra: Optional[Sequence[int]] = None
) -> Tuple[np.ndarray, np.ndarray]:
    """Labels of the control points of the guarantee methods, ``(kind (n,), index (n,))``.

    Layout (paper Prop. 1, generalised): ``P_1 = P_s`` (in ``S_1``), ``extra[0]`` points in
    ``S_1``, ``d`` points in ``T_1``, ``extra[1]`` points in ``S_2``, ``d`` points in
    ``T_2``, ..., ``extra[q-1]`` points in ``S_q``, ``P_n = P_f``. ``kind`` is 0 for a point of
    ``S_k`` (``index = k``) and 1 for a point of ``T_k``. With ``extra = 0`` this is the
    paper's ``n = d (q - 1) + 2``. Any ``d + 1`` consecutive points lie in one extended
    polytope (a window cannot hold points of ``S_k`` and ``S_{k+2}`` or ``T_{k+1}`` without the
    whole ``d``-point block of ``T_k``), so the algebraic point of the proof of Prop. 1 exists
    for every ``extra``.

    >>> control_layout(3, 3, [1, 0, 2])[0].tolist()
    [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0]
    """
    e = [0] * q if extra is None else [int(v) for v in extra]
    if len(e) != q or min(e) < 0:
        raise InvalidParameterError("extra must be q = %d non-negative counts, got %r" % (q, extra))
    kind, index = [0], [0]
    for k in range(q):
        kind += [0] * e[k]
        index += [k] * e[k]
        if k < q - 1:
            kind += [1] * d
            index += [k] * d
    kind.append(0)
    index.append(q - 1)
    return np.array(kind, dtype=np.int64), np.array(index, dtype=np.int64)


def layout_slots(kind: np.ndarray, index: np.ndarray, d: int) -> np.ndarray:
    """Extended polytope of each interval (window of ``d + 1`` points) of a layout: the
    smallest ``k`` with every point in ``X_k`` (``S_k`` -> ``{k}``, ``T_k`` -> ``{k, k+1}``)."""
    n = kind.size
    lo = index  # smallest admissible slot of each point
    hi = np.where(kind == 0, index, index + 1)  # largest
    m = n - d
    win = np.arange(m)[:, None] + np.arange(d + 1)[None, :]
    a = lo[win].max(axis=1)
    b = hi[win].min(axis=1)
    if np.any(a > b):  # cannot happen for control_layout
        raise InvalidParameterError("control point layout with a window in no extended polytope")
    return a


def layout_extra(layout: Tuple[np.ndarray, np.ndarray]) -> List[int]:
    """The ``extra`` counts per polytope of a :func:`control_layout` ``(kind, index)``."""
    kind, index = layout
    q = int(index[-1]) + 1
    return np.bincount(index[1:-1][kind[1:-1] == 0], minlength=q).tolist()


def extra_points_by_length(
    corridor: Corridor, d: int, start, goal, polyline=None, min_intervals: int = 0
) -> List[int]:
    """Extra control points per polytope (:func:`control_layout`) so that each polytope gets
    a number of intervals roughly proportional to the length of the shortest path inside it,
    at least the paper's (1 for ``S_1`` and ``S_q``, ``d`` for the others).

    The length per interval is the total length (``start``, the portal crossings of
    ``polyline``, ``goal``) over ``max(paper's interval count, min_intervals)``, so the count
    at most doubles (plus ``q``) when ``min_intervals`` is small.
    """
    q = corridor.q
    if q < 2:
        return [0] * q
    x = np.vstack([start, portal_crossings(corridor, polyline), goal])
    ell = np.linalg.norm(np.diff(x, axis=0), axis=1)  # (q,)
    base = np.full(q, d)
    base[0] = base[-1] = 1
    m_paper = int(base.sum())
    total = float(ell.sum())
    if total <= 0:
        return [0] * q
    h = total / max(m_paper, int(min_intervals))
    want = np.maximum(base, np.ceil(ell / h - 1e-9).astype(np.int64))
    return (want - base).tolist()


# --------------------------------------------------------------------------- graded
def _guide(corridor: Corridor, start, goal, polyline) -> np.ndarray:
    """The corridor's shortest polyline from ``start`` to ``goal`` (through the portal
    crossings when ``polyline`` is None), without repeated points."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if polyline is not None and np.asarray(polyline).reshape(-1, 2).shape[0] >= 2:
        inner = np.asarray(polyline, dtype=float).reshape(-1, 2)[1:-1]
    else:
        inner = portal_crossings(corridor, None)
    G = np.vstack([start, inner, goal])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(G, axis=0), axis=1) > 1e-9])
    G = G[keep]
    return G if G.shape[0] >= 2 else np.vstack([start, goal])


def _locate(G: np.ndarray, arc: np.ndarray, p: np.ndarray, first: int) -> Tuple[float, int]:
    """Arc length of the point of segment ``first`` or later of ``G`` nearest ``p``, and its
    segment (the first one within 1e-9 m)."""
    best, where, seg = math.inf, float(arc[-1]), first
    for i in range(first, G.shape[0] - 1):
        a, e = G[i], G[i + 1] - G[i]
        ee = float(e @ e)
        t = 0.0 if ee <= 0 else min(1.0, max(0.0, float((p - a) @ e) / ee))
        dist = float(np.linalg.norm(a + t * e - p))
        if dist < best - 1e-12:
            best, where, seg = dist, float(arc[i] + t * math.sqrt(ee)), i
        if best < 1e-9:
            break
    return where, seg


def _run_inside(G, arc, s0: float, seg: int, A: np.ndarray, b: np.ndarray) -> float:
    """Length of ``G`` from arc length ``s0`` (on segment ``seg``) on inside ``A x <= b``."""
    run = 0.0
    for i in range(seg, G.shape[0] - 1):
        lo, hi = max(s0, float(arc[i])), float(arc[i + 1])
        if hi <= lo:
            continue
        e = (G[i + 1] - G[i]) / (arc[i + 1] - arc[i])
        p = G[i] + (lo - arc[i]) * e
        slack = b + 1e-9 - A @ p
        if np.any(slack < 0):
            return run
        rate = A @ e
        with np.errstate(divide="ignore", invalid="ignore"):
            lim = np.where(rate > 1e-15, slack / rate, np.inf)
        step = float(min(hi - lo, lim.min()))
        run += step
        if step < hi - lo:
            return run
    return run


def guide_extents(corridor: Corridor, start, goal, polyline=None):
    """``(length, crossing (q - 1,), transit (q - 1,))``: the shortest polyline's length,
    the arc length where it crosses each portal, and its length inside ``T_k`` on the far
    side of that crossing (0 for a degenerate ``T_k``): beyond it, or, for a zone of the
    corridor's mirrored part (``corridor.backward``, ``T_k`` in ``S_k``), before it, as a
    negative length."""
    G = _guide(corridor, start, goal, polyline)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(G, axis=0), axis=1))])
    x = portal_crossings(corridor, polyline)
    back = corridor.backward or (False,) * (corridor.q - 1)
    Gr, arc_r = None, None
    cross, transit = [], []
    seg = 0
    for k in range(corridor.q - 1):
        s, seg = _locate(G, arc, x[k], seg)
        T = corridor.transitions[k]
        cross.append(s)
        if T.segment:
            transit.append(0.0)
        elif not back[k]:
            transit.append(_run_inside(G, arc, s, seg, T.A, T.b))
        else:  # along the reversed guide, from the crossing
            if Gr is None:
                Gr = G[::-1]
                arc_r = arc[-1] - arc[::-1]
            s_r, seg_r = _locate(Gr, arc_r, x[k], 0)
            transit.append(-_run_inside(Gr, arc_r, s_r, seg_r, T.A, T.b))
    return float(arc[-1]), np.array(cross, dtype=float), np.array(transit, dtype=float)


def extra_points_graded(
    corridor: Corridor,
    d: int,
    start,
    goal,
    polyline=None,
    minimum: Optional[Sequence[int]] = None,
    min_intervals: int = 0,
    growth: float = 0.3,
) -> List[int]:
    """Extra control points per polytope (:func:`control_layout`) for intervals of slowly
    varying length: about the length per interval of :func:`extra_points_by_length`, but
    shorter toward a polytope whose stretch of the shortest path is short for the
    ``minimum`` intervals it must hold (``minimum[k]``; the layout's counts without extras
    by default): the length grows by ``growth`` times the distance from that stretch.

    A polytope's stretch runs from where the path crosses into it to the end of its run
    inside ``T_k`` (where the intervals of the next polytope may start); in the corridor's
    mirrored part, from the start of its run inside the zone before it. The curve's speed
    (in its uniform parameter) follows the interval lengths, so graded lengths let it slow
    down gradually into a short polytope instead of hooking (a curvature bound needs that).
    """
    q = corridor.q
    if q < 2:
        return [0] * q
    if minimum is None:
        minimum = np.bincount(layout_slots(*control_layout(d, q), d), minlength=q)
    minimum = np.asarray(minimum, dtype=np.int64)
    L, cross, transit = guide_extents(corridor, start, goal, polyline)
    if L <= 0:
        return [0] * q
    ahead, behind = np.maximum(transit, 0.0), np.maximum(-transit, 0.0)
    lo = np.concatenate([[0.0], cross - behind])
    hi = np.concatenate([cross + ahead, [L]])
    mid = np.concatenate([[0.0], cross + 0.5 * transit, [L]])
    h_len = L / max(int(minimum.sum()), int(min_intervals), 1)
    s = np.linspace(0.0, L, 4096)
    h = np.full(s.shape, h_len)
    for a, b, c in zip(lo.tolist(), hi.tolist(), minimum.tolist()):
        short = max(b - a, 1e-6 * L) / max(c, 1)
        if short < h_len:
            dist = np.maximum(0.0, np.maximum(a - s, s - b))
            h = np.minimum(h, short + growth * dist)
    inv = 1.0 / h
    N = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))])
    want = np.round(np.diff(np.interp(mid, s, N))).astype(np.int64)
    return np.maximum(0, want - minimum).tolist()
