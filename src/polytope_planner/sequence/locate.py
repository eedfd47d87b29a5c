"""Point location: which polytope holds a point, and moving a point onto the polytope map.

A point belongs to every polytope whose half-spaces it satisfies within a tolerance (a point
on a shared edge belongs to all of them); the deepest one comes first. Candidates are found
with a bounding-box filter, then checked against the stacked half-spaces ``A x <= b`` (the
point-location step of Nguyen et al., *Navigation with polytopes and B-spline path planner*,
Remark 3).

A start outside every polytope (a robot inside the safety margin, next to a wall) is moved to
the nearest point of the primary region; a goal outside the map, inside an obstacle or in a
region not connected to the start is moved to the nearest point of the start's region. A
moved point ends ``move_margin`` metres (towards the polytope's centre) strictly inside its
polytope, and the move is reported as a :class:`~polytope_planner.sequence.types.PointMove`.
"""

import math
import operator
from dataclasses import dataclass
from typing import List, NamedTuple, Optional, Tuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import GoalUnreachableError, InvalidMapError, PointTooFarError
from ..maps.polytope_map import PolytopeMap
from ..options import SequenceOptions
from .mesh import PortalArrays, RowGather, stable_order
from .types import MOVE_GOAL_OTHER_REGION, MOVE_GOAL_OUTSIDE, MOVE_START_OUTSIDE, PointMove

__all__ = [
    "Endpoints",
    "PointLocator",
    "PolytopeArrays",
    "components_of",
    "first_appearance_labels",
    "locate_endpoints",
    "portal_components",
]

# doublings of the inward step of a moved point before it falls back to the centre
_MOVE_STEPS = 60

_VERTICES, _A, _B = (operator.attrgetter(f) for f in ("vertices", "A", "b"))
_REGION = operator.attrgetter("region")


def portal_components(n: int, portals) -> np.ndarray:
    """(n,) label of the set of polytopes connected through ``portals`` (labels 0, 1, ... in
    order of each set's lowest polytope index).

    This is the search's notion of a region: two polytopes with the same label are joined by
    a sequence of portals. ``portals`` is a list of
    :class:`~polytope_planner.maps.polytope_map.Portal` or a
    :class:`~polytope_planner.sequence.mesh.PortalArrays`.
    """
    if not isinstance(portals, PortalArrays):
        portals = PortalArrays.of(portals)
    return components_of(n, portals.i, portals.j)


def components_of(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n,) label of the connected sets of the graph with edges ``i[r] - j[r]`` (labels in
    order of each set's lowest node)."""
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    # the adjacency in compressed rows, made directly (a tenth of the cost of the checks
    # and conversions of a coo_matrix); weak components of the directed edges i -> j
    order = stable_order(i, n)
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(i, minlength=n), out=indptr[1:])
    graph = csr_matrix((np.ones(len(i)), j[order].astype(np.int32), indptr), shape=(n, n))
    _, labels = connected_components(graph, directed=True, connection="weak")
    labels = np.asarray(labels, dtype=np.int64)
    # first-appearance order, whatever order the graph library numbers the sets in (scipy
    # numbers them in that order: then the check below is all it costs)
    return first_appearance_labels(labels)


def first_appearance_labels(labels: np.ndarray) -> np.ndarray:
    """``labels`` (n,) renumbered 0, 1, ... in order of each label's first node (the order
    :func:`components_of` numbers the sets in); unchanged when they already are.

    >>> first_appearance_labels(np.array([5, 5, 2, 7, 2])).tolist()
    [0, 0, 1, 2, 1]
    """
    labels = np.asarray(labels, dtype=np.int64)
    if len(labels) == 0:
        return labels
    top = np.maximum.accumulate(labels)
    if labels[0] == 0 and not (np.diff(top) > 1).any():
        return labels
    m = int(top[-1]) + 1
    if m > 1 << 16 or labels.min() < 0:
        _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
        rank = np.empty(len(first), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(first), dtype=np.int64)
        return rank[inverse.reshape(-1)]
    # a stable sort by label (radix on 16-bit keys, linear time: np.unique's sort of 64-bit
    # keys cost several times more on a map's polytopes): each label's first node heads its run
    order = stable_order(labels, m)
    ordered = labels[order]
    head = np.ones(len(order), dtype=bool)
    head[1:] = ordered[1:] != ordered[:-1]
    first, present = order[head], ordered[head]
    rank = np.zeros(m, dtype=np.int64)
    rank[present[np.argsort(first, kind="stable")]] = np.arange(len(first), dtype=np.int64)
    return rank[labels]


def _owners(offsets: np.ndarray) -> np.ndarray:
    """Per row, the polytope ``k`` with ``offsets[k] <= row < offsets[k + 1]``: the running
    count of the polytopes' first rows when none is empty (a third cheaper than
    ``np.repeat`` over a map's rows), else by ``np.repeat``."""
    counts = np.diff(offsets)
    n, rows = len(counts), int(offsets[-1]) if len(offsets) else 0
    if n == 0 or counts.min() <= 0:
        return np.repeat(np.arange(n, dtype=np.int64), counts)
    owner = np.zeros(rows, dtype=np.int64)
    owner[offsets[1:-1]] = 1
    np.cumsum(owner, out=owner)
    return owner


class PolytopeArrays(NamedTuple):
    """The polytopes of a map stacked (:meth:`of`): their vertices and half-spaces, one row
    per edge, polytope ``k`` owning the rows ``offsets[k]:offsets[k + 1]``."""

    offsets: np.ndarray  #: (n + 1,) int
    vertices: np.ndarray  #: (E, 2)
    A: np.ndarray  #: (E, 2)
    b: np.ndarray  #: (E,)

    @classmethod
    def of(cls, polytopes) -> "PolytopeArrays":
        """The stacked arrays of a list of
        :class:`~polytope_planner.maps.polytope_map.Polytope` (every one with a vertex)."""
        verts = list(map(_VERTICES, polytopes))
        counts = np.fromiter(map(len, verts), np.int64, len(verts))
        if len(counts) and counts.min() < 1:
            k = int(np.argmin(counts))
            raise InvalidMapError("polytope %d has no vertex" % k)
        offsets = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        if not len(counts):
            return cls(offsets, np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        return cls(
            offsets,
            np.concatenate(verts).astype(float).reshape(-1, 2),
            np.concatenate(list(map(_A, polytopes))).astype(float).reshape(-1, 2),
            np.concatenate(list(map(_B, polytopes))).astype(float).reshape(-1),
        )


def _per_polytope(verts: np.ndarray, offsets: np.ndarray):
    """``(xmin, ymin, xmax, ymax, centre)`` of the polytopes ``verts[offsets[k]:offsets[k +
    1]]`` (each with a vertex)."""
    n = len(offsets) - 1
    if n == 0:
        empty = np.zeros(0)
        return empty, empty.copy(), empty.copy(), empty.copy(), np.zeros((0, 2))
    starts = offsets[:-1]
    lo = np.minimum.reduceat(verts, starts, axis=0)
    hi = np.maximum.reduceat(verts, starts, axis=0)
    centre = np.add.reduceat(verts, starts, axis=0) / np.diff(offsets)[:, None]
    return lo[:, 0].copy(), lo[:, 1].copy(), hi[:, 0].copy(), hi[:, 1].copy(), centre


def _edges(verts: np.ndarray, offsets: np.ndarray):
    """``(edge_d, edge_l2)`` of the polytopes ``verts[offsets[k]:offsets[k + 1]]``: each
    boundary edge's direction (next vertex minus this one) and squared length (1 for a
    degenerate edge)."""
    counts = np.diff(offsets)
    owner = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
    nxt = np.arange(len(owner), dtype=np.int64) + 1
    last = nxt == offsets[1:][owner]
    nxt[last] = offsets[:-1][owner[last]]
    edge_d = verts[nxt] - verts
    edge_l2 = np.einsum("ij,ij->i", edge_d, edge_d)
    edge_l2[edge_l2 <= 0.0] = 1.0
    return edge_d, edge_l2


@dataclass(frozen=True, eq=False, repr=False)
class PointLocator:
    """The point-location structures of a polytope map (:meth:`build`).

    Holds each polytope's bounding box, centre, region and portal component, the stacked
    half-spaces ``A x <= b`` of all polytopes and their boundary edges. Frozen, with
    read-only arrays, so one locator may serve several threads.
    """

    n: int  #: number of polytopes
    offsets: np.ndarray  #: (n + 1,) polytope k owns the stacked rows offsets[k]:offsets[k + 1]
    A: np.ndarray  #: (E, 2) stacked outward half-space normals, one per edge
    b: np.ndarray  #: (E,) stacked offsets: polytope k is A x <= b over its rows
    owner: np.ndarray  #: (E,) polytope of each stacked row / boundary edge
    edge_a: np.ndarray  #: (E, 2) first point of each boundary edge
    edge_d: np.ndarray  #: (E, 2) its direction (second point minus first)
    edge_l2: np.ndarray  #: (E,) its squared length (1 for a degenerate edge)
    xmin: np.ndarray  #: (n,) bounding boxes
    ymin: np.ndarray
    xmax: np.ndarray
    ymax: np.ndarray
    centre: np.ndarray  #: (n, 2) vertex means, where moved points head
    region: np.ndarray  #: (n,) region id of each polytope
    primary_region: int
    components: np.ndarray  #: (n,) portal component (:func:`portal_components`)

    @classmethod
    def build(cls, pmap: PolytopeMap, portals: Optional[PortalArrays] = None) -> "PointLocator":
        """The locator of ``pmap`` (which may be empty; it is not modified). ``portals``, the
        map's portals as arrays, saves reading them again."""
        stacked = PolytopeArrays.of(pmap.polytopes)
        per_poly = _per_polytope(stacked.vertices, stacked.offsets)
        return cls._assemble(pmap, stacked, per_poly, portals)

    def updated(self, reuse, portals: Optional[PortalArrays] = None) -> "PointLocator":
        """The locator of ``reuse.pmap`` (a :class:`~polytope_planner.maps.reuse.Reuse` of
        this locator's map): the kept polytopes' rows and boxes are copied from this locator,
        only the changed polytopes are read; regions and components are those of the new
        map (a kept polytope may be relabelled to another region; the components are
        ``reuse.components`` renumbered, when the update gave them). This locator is not
        modified."""
        new_polys = reuse.pmap.polytopes
        fresh_polys = [new_polys[k] for k in reuse.changed.tolist()]
        fresh = PolytopeArrays.of(fresh_polys)
        fresh_poly = _per_polytope(fresh.vertices, fresh.offsets)
        source = reuse.source.copy()
        source[reuse.changed] = -1 - np.arange(len(reuse.changed), dtype=np.int64)
        counts = np.empty(len(source), dtype=np.int64)
        old_rows = source >= 0
        counts[old_rows] = np.diff(self.offsets)[source[old_rows]]
        counts[~old_rows] = np.diff(fresh.offsets)[-1 - source[~old_rows]]
        rows = RowGather(source, self.offsets, fresh.offsets, counts)
        take = rows.take
        stacked = PolytopeArrays(
            rows.offsets,
            take(self.edge_a, fresh.vertices),
            take(self.A, fresh.A),
            take(self.b, fresh.b),
        )
        # a polytope's boundary edges are its own: copied with its rows
        fresh_d, fresh_l2 = _edges(fresh.vertices, fresh.offsets)
        edges = (take(self.edge_d, fresh_d), take(self.edge_l2, fresh_l2))
        old_poly = (self.xmin, self.ymin, self.xmax, self.ymax, self.centre)
        # one row per polytope: with stable indices nearly all at home, copied as one slice
        n_new = len(source)
        away = np.flatnonzero(source != np.arange(n_new, dtype=np.int64))
        from_old, from_fresh = away[source[away] >= 0], away[source[away] < 0]
        old_src, fresh_src = source[from_old], -1 - source[from_fresh]
        home = min(n_new, self.n)
        per_poly = []
        for o, f in zip(old_poly, fresh_poly):
            out = np.empty((n_new,) + o.shape[1:], dtype=o.dtype)
            out[:home] = o[:home]  # the rows not at home are overwritten below
            out[from_old] = o[old_src]
            out[from_fresh] = f[fresh_src]
            per_poly.append(out)
        per_poly = tuple(per_poly)
        # an update may relabel kept polytopes (a region split or joined): those, known to
        # the check (reuse.relabelled, new objects), and the changed ones are read from the
        # new map, the others are the old objects with their old region
        if getattr(reuse, "relabelled", None) is not None:
            region = np.empty(len(new_polys), dtype=np.int64)
            old_rows = np.flatnonzero(source >= 0)
            region[old_rows] = self.region[source[old_rows]]
            read = np.concatenate([reuse.changed, reuse.relabelled]).tolist()
            region[read] = [new_polys[k].region for k in read]
        else:
            region = np.fromiter(map(_REGION, new_polys), np.int64, len(new_polys))
        given = getattr(reuse, "components", None)
        components = None if given is None else first_appearance_labels(given)
        return self._assemble(reuse.pmap, stacked, per_poly, portals, region, edges, components)

    @classmethod
    def _assemble(
        cls,
        pmap,
        stacked: PolytopeArrays,
        per_poly,
        portals,
        region=None,
        edges=None,
        components=None,
    ) -> "PointLocator":
        n = len(stacked.offsets) - 1
        if portals is None:
            portals = PortalArrays.of(pmap.portals)
        owner = _owners(stacked.offsets)
        verts = stacked.vertices
        edge_d, edge_l2 = _edges(verts, stacked.offsets) if edges is None else edges
        xmin, ymin, xmax, ymax, centre = per_poly
        arrays = dict(
            offsets=stacked.offsets,
            A=stacked.A,
            b=stacked.b,
            owner=owner,
            edge_a=verts,
            edge_d=edge_d,
            edge_l2=edge_l2,
            xmin=xmin,
            ymin=ymin,
            xmax=xmax,
            ymax=ymax,
            centre=centre.reshape(-1, 2),
            region=np.fromiter(map(_REGION, pmap.polytopes), np.int64, n)
            if region is None
            else region,
            components=components_of(n, portals.i, portals.j) if components is None else components,
        )
        for a in arrays.values():
            a.flags.writeable = False
        return cls(n=n, primary_region=int(pmap.primary_region), **arrays)

    def containing(self, p: np.ndarray, tol: float, mask: Optional[np.ndarray] = None) -> List[int]:
        """The polytopes containing ``p`` within ``tol`` metres, deepest first.

        Ties in depth go to the lowest index. ``mask``, an (n,) bool array, restricts the
        candidates.
        """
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

    def locate(self, p: np.ndarray, tol: float = 1e-9, region: Optional[int] = None):
        """The deepest polytope containing ``p`` (within ``tol``; in region ``region`` if
        given), else None. ``p`` must be a finite (2,) array."""
        mask = None if region is None else (self.region == int(region))
        found = self.containing(p, float(tol), mask)
        return found[0] if found else None

    def halfspaces(self, k: int) -> Tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` of polytope ``k`` (read-only views)."""
        lo, hi = self.offsets[k], self.offsets[k + 1]
        return self.A[lo:hi], self.b[lo:hi]

    def nearest_boundary_point(self, p: np.ndarray, mask: np.ndarray):
        """``(k, q, dist)``: the point ``q`` of the boundaries of the polytopes in ``mask``
        nearest to ``p``, its polytope ``k`` and its distance (m)."""
        rows = np.flatnonzero(mask[self.owner])
        a = self.edge_a[rows]
        d = self.edge_d[rows]
        t = np.einsum("ij,ij->i", p - a, d) / self.edge_l2[rows]
        np.clip(t, 0.0, 1.0, out=t)
        q = a + t[:, None] * d
        dist2 = np.einsum("ij,ij->i", q - p, q - p)
        r = int(np.argmin(dist2))
        return int(self.owner[rows[r]]), q[r], float(math.sqrt(dist2[r]))

    def move_into(self, p: np.ndarray, mask: np.ndarray, margin: float):
        """``(k, used, dist)``: ``p`` moved onto the nearest polytope ``k`` of ``mask``, then
        ``margin`` metres towards that polytope's centre so that it is strictly inside (the
        step doubles until it is; a polytope thinner than that gives its centre)."""
        k, q, _ = self.nearest_boundary_point(p, mask)
        A, b = self.halfspaces(k)
        c = self.centre[k]
        depth_c = float(np.min(b - A @ c))
        step = margin
        used = q
        for _ in range(_MOVE_STEPS):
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


# ----------------------------------------------------------------------------- end points
class Endpoints(NamedTuple):
    """The located start and goal of a query."""

    start: np.ndarray  #: the start actually used
    goal: np.ndarray  #: the goal actually used
    start_polys: List[int]  #: polytopes holding the start, deepest first, one component
    goal_polys: List[int]  #: polytopes of that component holding the goal, deepest first
    start_move: Optional[PointMove]
    goal_move: Optional[PointMove]


def locate_endpoints(
    locator: PointLocator, start: np.ndarray, goal: np.ndarray, options: SequenceOptions
) -> Endpoints:
    """Locate (and move if needed) ``start`` and ``goal``, finite (2,) arrays.

    The start keeps the polytopes that hold it (within ``options.zone_tol``), else it is
    moved into the primary region. Where polytopes of several components hold the start, the
    component that also holds the goal is preferred. The goal is then located in the start's
    component, else moved into it (``options.goal_other_region="error"`` raises
    :class:`~polytope_planner.errors.GoalUnreachableError` instead for a goal in another
    component). A move longer than ``options.max_move`` raises
    :class:`~polytope_planner.errors.PointTooFarError`. The map must not be empty.
    """
    tol = options.zone_tol
    s_used, start_polys, start_move = _place_start(locator, start, options)
    comp = _start_component(locator, start_polys, goal, tol)
    start_polys = [k for k in start_polys if locator.components[k] == comp]
    g_used, goal_polys, goal_move = _place_goal(locator, goal, comp, start_polys[0], options)
    return Endpoints(s_used, g_used, start_polys, goal_polys, start_move, goal_move)


def _place_start(locator: PointLocator, start: np.ndarray, options: SequenceOptions):
    tol = options.zone_tol
    start_polys = locator.containing(start, tol)
    if start_polys:
        return start, start_polys, None
    primary = locator.region == locator.primary_region
    if not primary.any():
        primary = np.ones(locator.n, dtype=bool)
    k, used, dist = locator.move_into(start, primary, options.move_margin)
    if dist > options.max_move:
        raise PointTooFarError(
            "start (%.6g, %.6g) is %.3f m from the free space of the primary region, "
            "more than max_move = %.3f m" % (start[0], start[1], dist, options.max_move)
        )
    move = PointMove(start.copy(), used, dist, MOVE_START_OUTSIDE)
    return used, locator.containing(used, tol) or [k], move


def _start_component(locator: PointLocator, start_polys: List[int], goal, tol: float) -> int:
    """The component the search runs in: the deepest start polytope's, unless the start
    touches several components and one of them also holds the goal."""
    comps = locator.components
    comp = int(comps[start_polys[0]])
    if len(start_polys) > 1:
        start_comps = set(int(comps[k]) for k in start_polys)
        if len(start_comps) > 1:
            for k in locator.containing(goal, tol):
                if int(comps[k]) in start_comps:
                    return int(comps[k])
    return comp


def _place_goal(
    locator: PointLocator, goal: np.ndarray, comp: int, start_poly: int, options: SequenceOptions
):
    tol = options.zone_tol
    in_comp = locator.components == comp
    goal_polys = locator.containing(goal, tol, in_comp)
    if goal_polys:
        return goal, goal_polys, None
    elsewhere = locator.containing(goal, tol)
    if elsewhere and options.goal_other_region == "error":
        raise GoalUnreachableError(
            "goal (%.6g, %.6g) is in polytope %d (region %d), not connected to the start's "
            "region (polytope %d, region %d)"
            % (
                goal[0],
                goal[1],
                elsewhere[0],
                locator.region[elsewhere[0]],
                start_poly,
                locator.region[start_poly],
            )
        )
    reason = MOVE_GOAL_OTHER_REGION if elsewhere else MOVE_GOAL_OUTSIDE
    k, used, dist = locator.move_into(goal, in_comp, options.move_margin)
    if dist > options.max_move:
        raise PointTooFarError(
            "goal (%.6g, %.6g) is %.3f m from the free space of the start's region (%s), "
            "more than max_move = %.3f m" % (goal[0], goal[1], dist, reason, options.max_move)
        )
    move = PointMove(goal.copy(), used, dist, reason)
    return used, locator.containing(used, tol, in_comp) or [k], move
