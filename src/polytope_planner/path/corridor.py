"""Transition zones and extended polytopes of a polytope sequence (paper (6)-(8)).

For consecutive polytopes ``S_k``, ``S_{k+1}`` sharing the portal segment ``E_k``:

- ``T_k = S_{k+1} ∩ (S_k | E_k)`` (6), where ``(S_k | E_k)`` drops the half-space(s) of
  ``S_k`` on the line of ``E_k``;
- ``X_k = S_{k,k+1} = S_k ∪ T_k`` (7), computed as the convex hull of the vertices of ``S_k``
  and ``T_k``; ``X_q = S_q``.

Both directions alike (this package; the paper's sets above run from the start to the goal).
The paper's construction is directed: ``X_k`` reaches forward into ``S_{k+1}``, so the curve
may leave ``S_k`` early but may enter ``S_{k+1}`` only through ``T_k``, and the last interval
lies in ``S_q``; the reversed query gets other sets. A goal on (or a millimetre inside) the
last portal then forced a hook into ``S_q`` that the reverse did not have (demo map at
0.356 m, (9.2, 0.8) -> (5.9, 0.8): 3.3954 m against 3.3001 m reversed on a 3.30 m corridor).
Here each polytope reaches over one of its portals, chosen from the sequence's geometry
alone, so that a sequence and its reverse get the same sets (mirrored): ``S_1`` and ``S_q``
into their neighbour, any other ``S_k`` toward its neighbour of longer *stretch* (the length
of the polyline through the end polytopes' vertex means and the portal midpoints inside it;
ties to the smaller polytope id), so a short polytope such as a door reaches into the room
beside it. ``X_k = S_k ∪ T`` with ``T`` the zone (6) of the portal it reaches over, on the
neighbour's side. Per portal: the zone of the polytope that reaches over it (in the other
polytope); when both do, the zone in the polytope of larger id, and the Bézier point joining
their intervals lies in ``X_k ∩ X_{k+1}`` (``join``); when neither does, the portal segment
(as at a T-junction below). Proposition 1 holds as in the paper: every ``X_k`` is convex,
holds ``S_k`` and lies in ``S_k`` and one neighbour, every ``T_k`` lies in both sets of its
portal, so any ``d + 1`` consecutive control points of
:func:`~polytope_planner.path.layout.control_layout` (whose ``d`` points of a portal lie in
that portal's ``T_k``) lie in one set.

T-junctions. ``S_k ∪ T_k`` is convex iff the edge of ``S_k`` on the portal line lies in
``S_{k+1}``: a segment from ``p ∈ S_k`` to ``t ∈ T_k`` crosses the line of ``E_k`` at a point
of that edge, which must be in ``S_{k+1}``. When ``S_k``'s edge is (within ``tol``) inside the
shared segment the construction above is exact. Otherwise (``S_k``'s edge extends beyond the
portal) this module uses the conservative valid choice ``X_k = S_k`` and a degenerate
``T_k = E_k`` (the portal segment): Proposition 1 only needs ``T_k`` non-empty with
``T_k ⊂ X_k ∩ X_{k+1}``, ``X_k`` convex and inside the safe region, which holds. The
optimisation then makes the Bézier point joining the two polytopes lie on the portal (an
equality), see :mod:`polytope_planner.path.problem`. The map builder avoids T-junctions, so
this case is rare.

The portal's line in ``S_k`` is its declared edge (``Portal.edge_of``) plus any collinear row;
geometric tolerances are relative to the polygon's size, with a floor for the round-off of
its absolute coordinates (maps may sit 1e5 m from their origin with 1 mm cells).

Every set is stored both as half-spaces ``A x <= b`` (unit rows) and as ccw vertices. The sets
of a map are built once per map by a :class:`ConvexSetCache` that the caller owns and passes
to :func:`build_corridor`; the map itself is never modified.
"""

import math
import threading
from dataclasses import dataclass
from functools import cached_property
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..errors import InvalidParameterError
from ..maps.reuse import reuse_of

__all__ = [
    "ConvexSet",
    "ConvexSetCache",
    "Corridor",
    "SetRows",
    "build_corridor",
    "clip_polygon",
    "convex_hull",
    "padded_halfspaces",
    "portal_crossings",
]

#: absolute tolerance (m) of the geometric tests (portal containment, collinearity)
GEOM_TOL = 1e-9


@dataclass(frozen=True)
class ConvexSet:
    """A convex polygon ``A x <= b`` with its ccw ``vertices``; ``segment`` when degenerate.

    A degenerate set (``segment = True``) is a segment whose two end points are
    ``vertices``; its half-spaces are the line (both orientations) and the two end caps.
    """

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray
    segment: bool = False

    def violation(self, points) -> np.ndarray:
        """Largest half-space violation (m, ``<= 0`` inside) of each of the ``(k, 2)`` points."""
        P = np.atleast_2d(np.asarray(points, dtype=float))
        return (P @ self.A.T - self.b[None, :]).max(axis=1)

    @cached_property
    def interior_point(self) -> np.ndarray:
        """The vertex mean: in the interior of a polygon, the midpoint of a segment (computed
        once per set: a map's sets are shared by its queries)."""
        out = self.vertices.mean(axis=0)
        out.flags.writeable = False
        return out


@dataclass(frozen=True)
class Corridor:
    """Geometry of a sequence ``S_1..S_q`` for the optimisation.

    Attributes
    ----------
    polytope_ids : indices into ``pmap.polytopes`` (``S_1..S_q``).
    polytopes : the ``S_k`` as :class:`ConvexSet`.
    extended : the set ``X_k`` of each polytope's intervals, ``k = 1..q`` (module docstring:
        ``S_k`` reaching into the neighbour ``toward[k]``).
    transitions : ``T_k`` for ``k = 1..q-1``: the zone of portal ``k`` (module docstring), in
        ``S_{k+1}`` or, ``backward``, in ``S_k``.
    tjunction : per portal, True when ``T_k`` is the portal segment ``E_k`` (no polytope
        reaches over it, at a T-junction or by the choice of each polytope's portal).
    portals : per portal, the shared segment ``(a, b)`` as a ``(2, 2)`` array.
    toward : per polytope, the neighbour its ``X_k`` reaches into: ``+1``, ``-1`` or ``0``
        (none: a T-junction); empty: the paper's ``+1`` but ``0`` for ``S_q``.
    backward : per portal, ``T_k`` lies in ``S_k`` (``S_{k+1}`` reaches back over it).
    joins : per portal, the set of the Bézier point joining an interval of ``X_k`` to one of
        ``X_{k+1}``: ``T_k``, or their intersection where both reach over the portal; empty:
        ``T_k``.
    """

    polytope_ids: Tuple[int, ...]
    polytopes: Tuple[ConvexSet, ...]
    extended: Tuple[ConvexSet, ...]
    transitions: Tuple[ConvexSet, ...]
    tjunction: Tuple[bool, ...]
    portals: Tuple[np.ndarray, ...]
    toward: Tuple[int, ...] = ()
    backward: Tuple[bool, ...] = ()
    joins: Tuple[ConvexSet, ...] = ()

    @property
    def q(self) -> int:
        return len(self.polytope_ids)

    def join(self, k: int) -> ConvexSet:
        """The set of the Bézier point joining an interval of ``X_k`` to one of ``X_{k+1}``
        (0-based ``k``)."""
        return self.joins[k] if self.joins else self.transitions[k]

    def neighbour(self, k: int) -> int:
        """The polytope (0-based) besides ``S_k`` that ``X_k`` may reach into (``k`` if
        none)."""
        if self.toward:
            return k + self.toward[k]
        return min(k + 1, self.q - 1)

    # the arrays below are computed once per corridor (a query's problems and certificates
    # share them), read-only
    @cached_property
    def polytope_halfspaces(self) -> Tuple[np.ndarray, np.ndarray]:
        """:func:`padded_halfspaces` of :attr:`polytopes`."""
        return padded_halfspaces(self.polytopes)

    @cached_property
    def extended_halfspaces(self) -> Tuple[np.ndarray, np.ndarray]:
        """:func:`padded_halfspaces` of :attr:`extended`."""
        return padded_halfspaces(self.extended)

    @cached_property
    def transition_halfspaces(self) -> Tuple[np.ndarray, np.ndarray]:
        """:func:`padded_halfspaces` of :attr:`transitions` (``(0, 1, 2)``, ``(0, 1)`` when
        ``q = 1``)."""
        return padded_halfspaces(self.transitions)

    @cached_property
    def polytope_centres(self) -> np.ndarray:
        """``(q, 2)`` the :attr:`ConvexSet.interior_point` of each ``S_k``."""
        return _centres(self.polytopes)

    @cached_property
    def transition_centres(self) -> np.ndarray:
        """``(q - 1, 2)`` the :attr:`ConvexSet.interior_point` of each ``T_k``."""
        return _centres(self.transitions)

    @cached_property
    def set_rows(self) -> "SetRows":
        """The rows of every set, stacked (:class:`SetRows`): ``X_1..X_q`` are sets
        ``0..q-1``, ``T_1..T_{q-1}`` sets ``q..2q-2``, ``S_1..S_q`` sets ``2q-1..3q-2``, the
        joins ``J_1..J_{q-1}`` (:meth:`join`) sets ``3q-1..4q-3``."""
        joins = tuple(self.join(k) for k in range(self.q - 1))
        return SetRows.of(self.extended + self.transitions + self.polytopes + joins)

    @cached_property
    def _crossings(self) -> Dict[int, tuple]:
        """:func:`portal_crossings` per polyline (by identity, the polyline kept)."""
        return {}


class SetRows(NamedTuple):
    """The rows of a list of sets, stacked (read-only): set ``c``'s inequalities are rows
    ``ineq_first[c] : ineq_first[c + 1]`` of ``ineq_a`` / ``ineq_b``, its equalities likewise.
    A degenerate (segment) set gives one equality (its line) and two inequalities (its end
    caps); a polygon its half-spaces as inequalities."""

    ineq_first: np.ndarray
    ineq_a: np.ndarray
    ineq_b: np.ndarray
    eq_first: np.ndarray
    eq_a: np.ndarray
    eq_b: np.ndarray

    @classmethod
    def of(cls, sets: Sequence[ConvexSet]) -> "SetRows":
        """The rows of ``sets``, in their order."""
        ineq = [(s.A[2:], s.b[2:]) if s.segment else (s.A, s.b) for s in sets]
        eq = [(s.A[:1], s.b[:1]) if s.segment else (s.A[:0], s.b[:0]) for s in sets]
        out = []
        for rows in (ineq, eq):
            cnt = np.array([b.size for _, b in rows], dtype=np.int64)
            first = np.concatenate([[0], np.cumsum(cnt)])
            A = np.concatenate([a for a, _ in rows] + [np.zeros((0, 2))], axis=0)
            b = np.concatenate([b for _, b in rows] + [np.zeros(0)])
            out.extend([first, A.reshape(-1, 2).astype(float), b.astype(float)])
        for a in out:
            a.flags.writeable = False
        return cls(*out)

    def gather(self, codes: np.ndarray):
        """``(ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b)``: the rows of the set
        ``codes[p]`` of every point ``p``, point by point."""
        out = []
        for first, A, b in (
            (self.ineq_first, self.ineq_a, self.ineq_b),
            (self.eq_first, self.eq_a, self.eq_b),
        ):
            start, c = first[codes], first[codes + 1] - first[codes]
            total = int(c.sum())
            rows = np.repeat(start - (np.cumsum(c) - c), c) + np.arange(total)
            out.extend([np.repeat(np.arange(codes.size), c), A[rows], b[rows]])
        return tuple(out)


def padded_halfspaces(sets: Sequence[ConvexSet]) -> Tuple[np.ndarray, np.ndarray]:
    """``(len(sets), R, 2)`` rows and ``(len(sets), R)`` offsets, padded with ``0 <= 1``
    (read-only)."""
    R = max([s.b.size for s in sets], default=1)
    A = np.zeros((len(sets), R, 2))
    b = np.ones((len(sets), R))
    for k, s in enumerate(sets):
        A[k, : s.b.size] = s.A
        b[k, : s.b.size] = s.b
    A.flags.writeable = False
    b.flags.writeable = False
    return A, b


def _centres(sets: Sequence[ConvexSet]) -> np.ndarray:
    out = np.array([s.interior_point for s in sets], dtype=float).reshape(-1, 2)
    out.flags.writeable = False
    return out


def clip_polygon(vertices: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Clip a convex ccw polygon by the half-planes ``A x <= b`` (Sutherland-Hodgman)."""
    V = [tuple(v) for v in np.asarray(vertices, dtype=float).tolist()]
    for (ax, ay), c in zip(np.asarray(A, dtype=float).tolist(), np.asarray(b).tolist()):
        if not V:
            break
        s = [ax * x + ay * y - c for x, y in V]  # > 0 outside
        if max(s) <= 0.0:
            continue
        if min(s) > 0.0:
            return np.zeros((0, 2))
        out = []
        k = len(V)
        for i in range(k):
            j = (i + 1) % k
            si, sj = s[i], s[j]
            if si <= 0.0:
                out.append(V[i])
            if (si <= 0.0) != (sj <= 0.0):
                lam = si / (si - sj)
                out.append(
                    (V[i][0] + lam * (V[j][0] - V[i][0]), V[i][1] + lam * (V[j][1] - V[i][1]))
                )
        V = out
    return _dedupe(np.array(V, dtype=float).reshape(-1, 2))


def _dedupe(V: np.ndarray, tol: float = GEOM_TOL) -> np.ndarray:
    if V.shape[0] < 2:
        return V
    keep = np.linalg.norm(V - np.roll(V, 1, axis=0), axis=1) > tol
    if not keep.any():
        return V[:1]
    return V[keep]


def convex_hull(points, tol: float = GEOM_TOL) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain with an exact turn test), then
    the vertices within ``tol`` metres of the line through their two neighbours are dropped.

    (A tolerance inside the chain itself is wrong: points on a near-vertical line whose ``x``
    differ by round-off sort out of order along the line, and the real end point would be
    popped as "collinear".)
    """
    return np.array(_hull(points, tol), dtype=float).reshape(-1, 2)


def _hull(points, tol: float = GEOM_TOL) -> List[Tuple[float, float]]:
    """:func:`convex_hull` as a list of ``(x, y)`` tuples."""
    P = sorted(set(map(tuple, np.asarray(points, dtype=float).reshape(-1, 2).tolist())))
    if len(P) <= 2:
        return P

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: List[Tuple[float, float]] = []
    for p in P:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: List[Tuple[float, float]] = []
    for p in reversed(P):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    H = lower[:-1] + upper[:-1]
    changed = True
    while changed and len(H) > 3:
        changed = False
        for i in range(len(H)):
            o, a, b = H[i - 1], H[i], H[(i + 1) % len(H)]
            base = math.hypot(b[0] - o[0], b[1] - o[1])
            if cross(o, a, b) <= tol * base:  # a is (nearly) on the segment o-b
                del H[i]
                changed = True
                break
    return H


def _polygon_set(vertices: np.ndarray) -> ConvexSet:
    """The set of the convex hull of ``vertices``; its rows are those of
    :func:`~polytope_planner.maps.polytope_map.halfspaces_from_vertices`, computed on the
    hull's few vertices in Python floats (the same operations, in the same order: the
    same values; numpy's per-call overhead was most of a transition zone's first build)."""
    H = _hull(vertices)
    if len(H) < 3:
        raise InvalidParameterError("degenerate polygon with %d distinct vertices" % len(H))
    rows = []
    for (x0, y0), (x1, y1) in zip(H, H[1:] + H[:1]):
        nx, ny = y1 - y0, -(x1 - x0)  # outward for ccw
        norm = math.sqrt(nx * nx + ny * ny)
        ax, ay = nx / norm, ny / norm
        rows.append((ax, ay, ax * x0 + ay * y0))
    R = np.array(rows, dtype=float)
    return ConvexSet(A=R[:, :2].copy(), b=R[:, 2].copy(), vertices=np.array(H, dtype=float))


def _segment_set(a: np.ndarray, b: np.ndarray) -> ConvexSet:
    u = b - a
    L = float(np.linalg.norm(u))
    u = u / L
    nrm = np.array([u[1], -u[0]])
    A = np.array([nrm, -nrm, u, -u])
    bb = np.array([nrm @ a, -(nrm @ a), u @ b, -(u @ a)])
    return ConvexSet(A=A, b=bb, vertices=np.array([a, b], dtype=float), segment=True)


def _polytope_set(poly) -> ConvexSet:
    A = np.asarray(poly.A, dtype=float)
    b = np.asarray(poly.b, dtype=float)
    ok = np.all(np.isfinite(A), axis=1) & np.isfinite(b)
    return ConvexSet(A=A[ok], b=b[ok], vertices=np.asarray(poly.vertices, dtype=float))


def _local_tol(V: np.ndarray) -> float:
    """Geometric tolerance (m) for a polygon: relative to its size, with a floor for the
    round-off of its absolute coordinates (maps far from their origin)."""
    V = np.asarray(V, dtype=float).reshape(-1, 2)
    # the extent (ptp) and the largest |coordinate| from the corners of the bounding box
    (x0, y0), (x1, y1) = V.min(axis=0).tolist(), V.max(axis=0).tolist()
    return GEOM_TOL * max(1.0, x1 - x0, y1 - y0) + 1e-14 * max(1.0, -x0, -y0, x1, y1)


def _portal_rows(S: ConvexSet, a: np.ndarray, b: np.ndarray, edge: Optional[int]) -> np.ndarray:
    """Mask of the rows of ``S`` on the line of the portal ``[a, b]``: the declared ``edge``
    row and any row collinear with it; without a usable declared row, every row whose line
    holds both end points (local tolerance)."""
    tol = _local_tol(S.vertices)
    if edge is not None and 0 <= edge < S.b.size:
        nrm, c = S.A[edge], S.b[edge]
        if abs(nrm @ a - c) <= 1e3 * tol and abs(nrm @ b - c) <= 1e3 * tol:
            return (S.A @ nrm > 1.0 - 1e-12) & (np.abs(S.b - c) <= tol)
    return (np.abs(S.A @ a - S.b) <= tol) & (np.abs(S.A @ b - S.b) <= tol)


def _transition(Sk: ConvexSet, Sn: ConvexSet, pa: np.ndarray, pb: np.ndarray, ik: int, edge=None):
    """``(X_k, T_k, tjunction)`` for the portal ``[pa, pb]`` from ``S_k`` to ``S_{k+1}``;
    ``edge`` is the portal's declared edge (row) of ``S_k``."""
    on_line = _portal_rows(Sk, pa, pb, edge)
    if not on_line.any():
        raise InvalidParameterError("portal %s-%s is not on an edge of polytope %d" % (pa, pb, ik))
    # S_k's edge on the portal line: its vertices on that line, inside the portal segment?
    nrm = Sk.A[on_line][0]
    c = Sk.b[on_line][0]
    tol = _local_tol(Sk.vertices)
    vline = Sk.vertices[np.abs(Sk.vertices @ nrm - c) <= tol]
    L = float(np.linalg.norm(pb - pa))
    u = (pb - pa) / max(L, 1e-300)
    s = (vline - pa) @ u
    inside = bool(vline.size and s.min() >= -tol and s.max() <= L + tol)
    if inside:
        T_v = clip_polygon(Sn.vertices, Sk.A[~on_line], Sk.b[~on_line])
        try:
            T = _polygon_set(T_v)
            X = _polygon_set(np.concatenate([Sk.vertices, T.vertices]))
        except InvalidParameterError:
            inside = False
    if not inside:
        T = _segment_set(pa, pb)
        X = Sk
    return X, T, not inside


class ConvexSetCache:
    """The convex sets of one polytope map, each built once: the set ``S_i`` of every polytope
    and ``(X_k, T_k, tjunction)`` of every directed portal, on first use.

    Owned by whoever plans on the map (one per map, shared by every query on it) and passed
    to :func:`build_corridor` / :func:`polytope_planner.path.plan.plan_path`; the map itself
    is never modified. Thread-safe: entries are added under a lock, and a set is built from
    the map's immutable polytopes only, so two threads building the same entry get equal
    sets.

    >>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
    >>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])], [])
    >>> sets = ConvexSetCache(pm)
    >>> sets.polytope(0) is sets.polytope(0)
    True
    """

    def __init__(self, pmap):
        self.pmap = pmap
        self._lock = threading.Lock()
        self._polytopes: Dict[int, ConvexSet] = {}
        self._transitions: Dict[tuple, Tuple[ConvexSet, ConvexSet, bool]] = {}
        # per polytope, the keys of the transitions from or to it (a superset: the lists
        # may be shared with the caches of other versions of the map, see updated())
        self._keys_of: Dict[int, List[tuple]] = {}
        # portal segments and two-sided joins: not carried over by updated() (rebuilt when
        # first asked for)
        self._joins: Dict[tuple, ConvexSet] = {}

    def updated(self, update) -> "ConvexSetCache":
        """The cache of ``update.polytope_map`` (see :mod:`polytope_planner.maps.reuse`; a
        :class:`~polytope_planner.maps.reuse.Reuse` of this cache's map is accepted too),
        holding the sets built so far that depend on kept polytopes only: ``S_i`` of each
        kept polytope and ``(X_k, T_k, tjunction)`` of each portal between two kept polytopes
        (its key holds the portal's end points, so a portal that moved misses). Renumbered to
        the new map's indices; this cache is not modified and stays valid for its map.

        The dictionaries are copied whole (in C: a map update with stable indices keeps
        nearly every polytope at its index) and only the entries of the polytopes that did
        not stay at their index (removed, rebuilt or moved) are dropped or renumbered, found
        through the transition keys recorded per polytope: the cost does not grow with the
        Python work of the sets built so far."""
        reuse = reuse_of(self.pmap, update)
        kept = reuse.kept
        with self._lock:
            polytopes = self._polytopes.copy()
            transitions = self._transitions.copy()
            keys_of = self._keys_of.copy()
        away = np.flatnonzero(kept != np.arange(len(kept), dtype=np.int64)).tolist()
        kept = kept.tolist()
        moved_sets, moved_keys = [], {}
        for i in away:  # first every entry of a polytope that left its index ...
            s = polytopes.pop(i, None)
            if s is not None and kept[i] >= 0:
                moved_sets.append((kept[i], s))
            for key in keys_of.pop(i, ()):
                # the list may hold keys of other versions' caches: those not in this
                # dictionary are not this map's (a key in it is, and involves polytope i)
                sets = transitions.pop(key, None)
                if sets is None:
                    continue
                a, b = kept[key[0]], kept[key[1]]
                if a >= 0 and b >= 0:
                    moved_keys[(a, b) + key[2:]] = sets
        polytopes.update(moved_sets)  # ... then those kept, at their new index
        for key, sets in moved_keys.items():
            transitions[key] = sets
            for k in key[:2]:
                keys_of[k] = keys_of[k] + [key] if k in keys_of else [key]
        new = ConvexSetCache(reuse.pmap)
        new._polytopes, new._transitions, new._keys_of = polytopes, transitions, keys_of
        return new

    def __len__(self) -> int:
        """Number of sets built so far (polytopes, transitions and joins)."""
        with self._lock:
            return len(self._polytopes) + len(self._transitions) + len(self._joins)

    def polytope(self, i: int) -> ConvexSet:
        """``S_i``: the half-spaces (finite rows) and vertices of ``pmap.polytopes[i]``."""
        hit = self._polytopes.get(i)
        if hit is None:
            hit = _polytope_set(self.pmap.polytopes[i])
            with self._lock:
                hit = self._polytopes.setdefault(i, hit)
        return hit

    def transition(self, i: int, j: int, portal) -> Tuple[ConvexSet, ConvexSet, bool]:
        """``(X_k, T_k, tjunction)`` from polytope ``i`` (``S_k``) to its neighbour ``j``
        (``S_{k+1}``) through ``portal``: the extended polytope (7), the transition zone (6),
        and whether the T-junction fall-back ``X_k = S_k``, ``T_k = E_k`` was used."""
        pa = np.asarray(portal.a, dtype=float)
        pb = np.asarray(portal.b, dtype=float)
        key = (i, j, pa.tobytes(), pb.tobytes())
        hit = self._transitions.get(key)
        if hit is None:
            Si, Sj = self.polytope(i), self.polytope(j)
            try:
                edge = int(portal.edge_of(i))
            except (AttributeError, TypeError, ValueError):
                edge = None
            if Si.b.size != len(self.pmap.polytopes[i].b):
                edge = None  # rows were dropped: the declared index no longer applies
            hit = _transition(Si, Sj, pa, pb, i, edge)
            with self._lock:
                if key not in self._transitions:
                    self._transitions[key] = hit
                    for k in (i, j):
                        self._keys_of.setdefault(k, []).append(key)
                hit = self._transitions[key]
        return hit

    def segment(self, portal) -> ConvexSet:
        """The portal segment as a (degenerate) set."""
        pa = np.asarray(portal.a, dtype=float)
        pb = np.asarray(portal.b, dtype=float)
        key = ("segment", pa.tobytes(), pb.tobytes())
        hit = self._joins.get(key)
        if hit is None:
            hit = _segment_set(pa, pb)
            with self._lock:
                hit = self._joins.setdefault(key, hit)
        return hit

    def both_ways(self, i: int, j: int, portal) -> ConvexSet:
        """``X_{i→j} ∩ X_{j→i}``: where the extended polytopes of ``portal`` from both sides
        overlap (it holds both transition zones); the zone in the polytope of larger id when
        either is a T-junction or the overlap is degenerate. The same set for ``(j, i)``."""
        i, j = min(i, j), max(i, j)
        pa = np.asarray(portal.a, dtype=float)
        pb = np.asarray(portal.b, dtype=float)
        key = (i, j, pa.tobytes(), pb.tobytes())
        hit = self._joins.get(key)
        if hit is None:
            X, T, junction = self.transition(i, j, portal)
            Xb, _, back = self.transition(j, i, portal)
            hit = T
            if not (junction or back):
                try:
                    hit = _polygon_set(clip_polygon(X.vertices, Xb.A, Xb.b))
                except InvalidParameterError:
                    hit = T
            with self._lock:
                hit = self._joins.setdefault(key, hit)
        return hit


def _stretches(polytopes, segs) -> np.ndarray:
    """``(q,)`` the stretch of each polytope (m, rounded to 1e-9 m): the length of the polyline
    through the vertex mean of ``S_1``, the portal midpoints ``segs`` and the vertex mean of
    ``S_q`` inside it; the same, reversed, for the reversed sequence."""
    mids = [0.5 * (np.asarray(p[0], dtype=float) + np.asarray(p[1], dtype=float)) for p in segs]
    x = np.vstack([polytopes[0].interior_point] + mids + [polytopes[-1].interior_point])
    return np.round(np.linalg.norm(np.diff(x, axis=0), axis=1), 9)


def _longest(ell, ids, candidates) -> int:
    """The candidate of longest stretch ``ell``, ties to the smaller id."""
    return min(candidates, key=lambda k: (-float(ell[k]), int(ids[k])))


def _sequence_portal(pmap, portals, idx: Tuple[int, ...], k: int):
    """The portal from ``idx[k]`` to ``idx[k + 1]``: ``portals[k]``, else the map's."""
    portal = portals[k] if portals is not None else None
    if portal is None:
        portal = pmap.portal_between(idx[k], idx[k + 1])
    if portal is None:
        raise InvalidParameterError(
            "polytopes %d and %d of the sequence are not neighbours" % (idx[k], idx[k + 1])
        )
    if {int(portal.i), int(portal.j)} != {idx[k], idx[k + 1]}:
        raise InvalidParameterError(
            "portal %d-%d does not join polytopes %d and %d"
            % (portal.i, portal.j, idx[k], idx[k + 1])
        )
    return portal


def build_corridor(
    pmap,
    indices: Sequence[int],
    portals: Optional[Sequence] = None,
    sets: Optional[ConvexSetCache] = None,
) -> Corridor:
    """Transition zones and extended polytopes of the sequence ``indices`` of ``pmap``.

    Parameters
    ----------
    pmap : the :class:`~polytope_planner.maps.polytope_map.PolytopeMap`.
    indices : the polytope sequence ``S_1..S_q`` (indices into ``pmap.polytopes``).
    portals : the :class:`~polytope_planner.maps.polytope_map.Portal` between consecutive
        polytopes (looked up in ``pmap`` when omitted or None).
    sets : the map's :class:`ConvexSetCache`, so that each set is built once per map; without
        it the sets of this corridor are built for this call only.

    Raises
    ------
    InvalidParameterError
        An empty sequence, an index out of range, consecutive polytopes that are not
        neighbours, a portal not on an edge, or ``sets`` of another map.
    """
    if sets is None:
        sets = ConvexSetCache(pmap)
    elif sets.pmap is not pmap:
        raise InvalidParameterError("sets belong to another polytope map")
    idx = tuple(int(i) for i in indices)
    if len(idx) == 0:
        raise InvalidParameterError("empty polytope sequence")
    for i in idx:
        if not 0 <= i < len(pmap.polytopes):
            raise InvalidParameterError(
                "polytope index %d out of range 0..%d" % (i, len(pmap.polytopes) - 1)
            )
    S = tuple(sets.polytope(i) for i in idx)
    q = len(idx)
    ports = [_sequence_portal(pmap, portals, idx, k) for k in range(q - 1)]
    segs = [np.array([p.a, p.b], dtype=float) for p in ports]
    if q == 1:
        return Corridor(idx, S, S, (), (), (), toward=(0,), backward=(), joins=())
    ell = _stretches(S, segs)
    # each polytope reaches over one portal: the ends into their neighbour, the others
    # toward the neighbour of longer stretch (ties: the smaller polytope id)
    toward = [1] + [_longest(ell, idx, (k - 1, k + 1)) - k for k in range(1, q - 1)] + [-1]
    ext = list(S)
    for k in range(q):
        j = k + toward[k]
        X = sets.transition(idx[k], idx[j], ports[min(k, j)])[0]
        if X is S[k]:  # a T-junction: it cannot reach over
            toward[k] = 0
        ext[k] = X
    trans, tj, back, joins = [], [], [], []
    for k in range(q - 1):
        ahead, behind = toward[k] == 1, toward[k + 1] == -1
        if ahead and (not behind or idx[k] < idx[k + 1]):  # T in S_{k+1}
            T = sets.transition(idx[k], idx[k + 1], ports[k])[1]
        elif behind:  # T in S_k
            T = sets.transition(idx[k + 1], idx[k], ports[k])[1]
        else:  # neither reaches over: the portal segment, as at a T-junction
            T = sets.segment(ports[k])
        trans.append(T)
        tj.append(T.segment)
        back.append(behind and not (ahead and idx[k] < idx[k + 1]))
        joins.append(sets.both_ways(idx[k], idx[k + 1], ports[k]) if ahead and behind else T)
    return Corridor(
        polytope_ids=idx,
        polytopes=S,
        extended=tuple(ext),
        transitions=tuple(trans),
        tjunction=tuple(tj),
        portals=tuple(segs),
        toward=tuple(toward),
        backward=tuple(back),
        joins=tuple(joins),
    )


def portal_crossings(corridor: Corridor, polyline: Optional[np.ndarray]) -> np.ndarray:
    """``(q - 1, 2)``: where ``polyline`` crosses each portal (the midpoint when it does not).

    Read-only, computed once per corridor and ``polyline`` object (a query's problems and
    curvature attempts ask for the same crossings)."""
    memo = corridor._crossings
    hit = memo.get(id(polyline))
    if hit is not None and hit[0] is polyline:
        return hit[1]
    out = _portal_crossings(corridor, polyline)
    out.flags.writeable = False
    memo[id(polyline)] = (polyline, out)
    return out


def _portal_crossings(corridor: Corridor, polyline: Optional[np.ndarray]) -> np.ndarray:
    out = np.array([0.5 * (s[0] + s[1]) for s in corridor.portals]).reshape(-1, 2)
    if polyline is None:
        return out
    L = np.asarray(polyline, dtype=float).reshape(-1, 2)
    if L.shape[0] < 2:
        return out
    # every portal (rows) against every polyline segment (columns), in one broadcast
    seg = np.asarray(corridor.portals, dtype=float).reshape(-1, 2, 2)
    a, e = seg[:, 0], seg[:, 1] - seg[:, 0]  # (K, 2)
    p0, r = L[:-1], L[1:] - L[:-1]  # (S, 2)
    den = r[None, :, 0] * e[:, None, 1] - r[None, :, 1] * e[:, None, 0]  # (K, S)
    w = a[:, None, :] - p0[None, :, :]  # (K, S, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[:, None, 1] - w[..., 1] * e[:, None, 0]) / den
        s = (w[..., 0] * r[None, :, 1] - w[..., 1] * r[None, :, 0]) / den
        ok = (np.abs(den) > 1e-15) & (t >= -1e-9) & (t <= 1 + 1e-9) & (s >= -1e-9)
        ok &= s <= 1 + 1e-9
    hit = ok.any(axis=1)
    first = np.argmax(ok, axis=1)  # the first crossing segment of each portal
    cross = s[np.arange(a.shape[0]), first]
    out[hit] = a[hit] + np.clip(cross[hit], 0.0, 1.0)[:, None] * e[hit]
    for k in np.flatnonzero(~hit).tolist():
        # polyline vertex on the portal (funnel corner): nearest polyline vertex
        proj = np.clip(((L - a[k]) @ e[k]) / max(e[k] @ e[k], 1e-300), 0.0, 1.0)
        dist = np.linalg.norm(L - (a[k] + proj[:, None] * e[k]), axis=1)
        i = int(np.argmin(dist))
        if dist[i] < 1e-6:
            out[k] = a[k] + proj[i] * e[k]
    return out
