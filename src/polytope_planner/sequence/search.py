"""Corridor search: the polytopes, joined by portals, that the path from start to goal crosses.

``rule="shortest"``: exact any-angle search
    An A* over the polytopes in the manner of Polyanya (cf. Cui, Harabor and Grastien,
    *Compromise-free pathfinding on a navigation mesh*, IJCAI 2017). A search node is an
    interval of a portal together with a root (the start, or a corner vertex where the path
    turns); its cost ``g`` is the exact length of the path to the root and its heuristic the
    exact Euclidean bound ``min_{p in interval} |root p| + |p goal|`` (:func:`_h_value`).
    Expanding a node projects its interval through the next polytope: the parts of the far
    sub-edges visible from the root keep the root, the parts hidden behind an interval end
    point that is a corner get that corner as their root. The heuristic never overestimates
    and a node that enters a goal polytope has ``f`` equal to the length of a real path, so
    the first such node popped ends the shortest path in the union of the polytopes reachable
    through portals (root-level pruning, as in Polyanya, keeps this exact). The polytopes of
    its node chain are the corridor.

    A long search (``_BOUNDS_AFTER`` expansions, on a mesh searched that long before) then
    raises the heuristic to a lower bound through the portals: the root's distance to the
    interval plus, per portal sub-edge, a bound from one Dijkstra from the goal over the map's
    pairs of consecutive portal crossings (:meth:`_EdgeTable.lower_bounds`), where that is
    larger. In a maze the Euclidean bound is weak; this one never overestimates either (both
    are admissible, so the path found is still the shortest), and it lets the search leave
    aside the parts of the map the goal is far from by way of the portals.

``rule="midpoint"``: the portal-midpoint rule, for comparison
    The route whose polyline start -> portal midpoints -> goal is shortest: Dijkstra over
    directed portals, which finds the same route as enumerating every simple route.

Both search the :class:`~polytope_planner.sequence.mesh.NavigationMesh`. Between calls the
exact search keeps only a table per mesh (a frozen mesh, held weakly, :class:`_EdgeTable`) of
each polytope's portal sub-edges with their end points, filled as the searches reach the
polytopes, and the graph of the portal bounds, made on first use.
"""

import heapq
import math
import threading
import weakref
from itertools import chain
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..errors import NoSequenceError
from .mesh import NavigationMesh

__all__ = [
    "SearchResult",
    "inherit_tables",
    "remove_loops",
    "search_corridor",
    "search_midpoint",
    "search_shortest",
]

# relative tolerance of the search's cost comparisons (root pruning)
_REL_EPS = 1e-9
# absolute tolerance (m) of the search's orientation tests, with unit ray directions
_ORIENT_EPS = 1e-10
# lengths (m) at most this are zero
_TINY = 1e-12
# after this many expansions the exact search adds the portal graph's lower bounds to its
# heuristic (a search this long is a long route: the bounds cost one Dijkstra over the map)
_BOUNDS_AFTER = 1000
# ... from the mesh's second such search on (a mesh planned on once does without the bounds
# and does not pay for their graph, a one-off whole-array pass over the mesh's portals)
_BOUNDS_FROM = 2
# the portal graph's bounds are scaled by this, a margin for their rounding errors
_BOUND_SCALE = 1.0 - 1e-12

#: a corridor as a chain of ``(polytope, portal entered through)``; the first portal is -1
Chain = List[Tuple[int, int]]


class SearchResult(NamedTuple):
    """A corridor found by a search, or ``chain=None`` and ``cost=inf`` when none was."""

    chain: Optional[Chain]
    cost: float  #: the length of the path the search found through the chain (m)
    stats: Dict  #: ``expanded`` and ``generated`` nodes


# ----------------------------------------------------------------------------- both rules
def search_corridor(
    mesh: NavigationMesh,
    start: np.ndarray,
    goal: np.ndarray,
    start_polys: Sequence[int],
    goal_polys: Sequence[int],
    rule: str,
) -> SearchResult:
    """The corridor from ``start`` (in every polytope of ``start_polys``) to ``goal`` (in
    every polytope of ``goal_polys``) by ``rule`` (``"shortest"`` or ``"midpoint"``).

    A polytope holding both points is a corridor of one polytope. The returned chain never
    repeats a polytope. Should the exact search find nothing (a numerical failure), the
    midpoint rule is used and ``stats["fallback"]`` says so. Raises
    :class:`~polytope_planner.errors.NoSequenceError` when no corridor exists (start and goal
    polytopes must be portal-connected).
    """
    goal_set = set(goal_polys)
    common = [k for k in start_polys if k in goal_set]
    if common:
        cost = math.hypot(goal[0] - start[0], goal[1] - start[1])
        return SearchResult([(common[0], -1)], cost, {"expanded": 0, "generated": 0})
    if rule == "midpoint":
        found = search_midpoint(mesh, start, goal, start_polys, goal_polys)
    else:
        found = search_shortest(mesh, start, goal, start_polys, goal_polys)
        if found.chain is None:  # pragma: no cover - numerical failure of the exact search
            mid = search_midpoint(mesh, start, goal, start_polys, goal_polys)
            stats = dict(found.stats)
            stats["fallback"] = "exact search found no route; midpoint rule used"
            stats["fallback_stats"] = mid.stats
            found = SearchResult(mid.chain, found.cost, stats)
    if found.chain is None:
        raise NoSequenceError(  # pragma: no cover - same component implies a route
            "no sequence of polytopes joins start %s and goal %s"
            % (np.asarray(start).tolist(), np.asarray(goal).tolist())
        )
    return SearchResult(remove_loops(found.chain), found.cost, found.stats)


def remove_loops(chain: Chain) -> Chain:
    """``chain`` without its cycles (a corridor never needs to enter a polytope twice)."""
    out: Chain = []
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


# ----------------------------------------------------------------------------- exact search
# A search node is a tuple
#   (g, rx, ry, rv, lx, ly, qx, qy, l_at_vertex, q_at_vertex, poly, entry, parent, portal)
# root r = (rx, ry) with vertex id rv (-1: the start) and g = |path to r|; the interval runs
# from its right end q to its left end l as seen from r, ``*_at_vertex`` when that end is a
# sub-edge end point; poly is the polytope the interval leads into, entry its sub-edge there
# (an index into the mesh's flat sub-edge order: ``first[poly]`` plus its index among poly's
# sub-edges), parent the index of the parent node (-1 - polytope for a start node), portal
# the index into pmap.portals the interval lies on.
_POLY, _PARENT, _PORTAL = 10, 12, 13

# a portal sub-edge (a row) of :class:`_EdgeTable` is a tuple
#   (ax, ay, bx, by, ex, ey, length, neighbour, live, entry, portal)
# a -> b the sub-edge (its first point is on the right seen from inside its polytope),
# (ex, ey) = b - a, live: the neighbour is no dead end (it has another exit), entry: the same
# sub-edge in the neighbour's flat index (the entry of a node on it), portal its portal
_NB, _LIVE = 7, 8


def search_shortest(
    mesh: NavigationMesh,
    start: np.ndarray,
    goal: np.ndarray,
    start_polys: Sequence[int],
    goal_polys: Sequence[int],
) -> SearchResult:
    """The corridor holding the shortest path (exact any-angle search, see the module).

    Each step pops the node of least ``f``; a node that leads into a goal polytope ends the
    search, a node whose root a cheaper path reached is dropped (root-level pruning), any
    other is expanded: its successor intervals (:func:`_edge_on_intervals`,
    :func:`_visible_intervals`) become child nodes. After ``_BOUNDS_AFTER`` expansions
    (see ``_BOUNDS_FROM``) the heuristic of the nodes in the heap and of new ones is raised
    to the portal bounds (:meth:`_EdgeTable.lower_bounds`) where they are larger.
    """
    goal_set = set(goal_polys)
    tx, ty = float(goal[0]), float(goal[1])
    table = _edge_table(mesh)
    nodes: list = []
    heap: list = []
    _push_start_nodes(table, start, (tx, ty), start_polys, goal_set, nodes, heap)
    best_root: Dict[int, float] = {}
    expanded = 0
    final, final_cost = -1, math.inf
    pop, push, hyp, inf = heapq.heappop, heapq.heappush, math.hypot, math.inf
    tiny, rel = _TINY, _REL_EPS
    h_value, append = _h_value, nodes.append
    slots, fill = table.slots, table.fill
    # a long search (many expansions) switches to the portal graph's bounds (see the module)
    switch, bounds = _BOUNDS_AFTER, None
    scale, dist = _BOUND_SCALE, _segment_distance
    while heap:
        # -- pop; stop at the goal; prune
        f, _, ni = pop(heap)
        node = nodes[ni]
        g, rx, ry, rv, lx, ly, qx, qy, lv, qv, P, e = node[:12]
        if P in goal_set:
            final, final_cost = ni, f
            break
        if rv >= 0 and best_root.get(rv, inf) * (1.0 + rel) + rel < g:
            continue  # a cheaper path reached this root
        expanded += 1
        if expanded == switch:
            table.long_searches += 1
            if table.long_searches >= _BOUNDS_FROM:
                bounds = table.lower_bounds(goal_set, tx, ty)
                _tighten(heap, nodes, bounds)
        # -- successor intervals: seen from the root the interval must turn counter-clockwise
        #    from its right end q to its left end l, else the root sees it edge-on
        dqx, dqy = qx - rx, qy - ry
        dlx, dly = lx - rx, ly - ry
        nq = hyp(dqx, dqy)
        nl = hyp(dlx, dly)
        slot = slots[e]
        if slot is None:
            slot = fill(P, e)
        if nq <= tiny or nl <= tiny or (dqx * dly - dqy * dlx) <= tiny * nq * nl:
            succ = _edge_on_intervals(slot, nq, nl, lv, qv, goal_set)
        else:
            rays = (dqx / nq, dqy / nq, dlx / nl, dly / nl)
            succ = _visible_intervals(slot, rx, ry, lv, qv, rays, goal_set)
        if not succ:
            continue
        # -- child nodes: snap near-end parameters, drop empty intervals, root turned nodes
        #    at the interval end they turn around, prune roots a cheaper path reached
        for kind, t0, t1, row in succ:
            ax, ay, bx, by, ex, ey, elen = row[:7]
            if t0 * elen <= tiny:
                t0 = 0.0
            if (1.0 - t1) * elen <= tiny:
                t1 = 1.0
            if (t1 - t0) * elen <= tiny:
                continue
            if kind == 0:
                ng, nrx, nry, nrv = g, rx, ry, rv
            else:
                if kind == 1:
                    ng, nrx, nry, nrv = g + nq, qx, qy, slot[1]
                else:
                    ng, nrx, nry, nrv = g + nl, lx, ly, slot[2]
                if nrv >= 0:
                    old = best_root.get(nrv)
                    if old is None or ng < old:
                        best_root[nrv] = ng
                    elif old * (1.0 + rel) + rel < ng:
                        continue
            # the child's interval on the sub-edge: right end at t0 (near a), left end at t1
            if t0 == 0.0:
                sqx, sqy = ax, ay
            else:
                sqx, sqy = ax + t0 * ex, ay + t0 * ey
            if t1 == 1.0:
                slx, sly = bx, by
            else:
                slx, sly = ax + t1 * ex, ay + t1 * ey
            append(
                (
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
                    row[7],
                    row[9],
                    ni,
                    row[10],
                )
            )
            h = h_value(nrx, nry, slx, sly, sqx, sqy, tx, ty)
            if bounds is not None:
                hb = (dist(nrx, nry, sqx, sqy, slx, sly) + bounds[row[9]]) * scale
                if hb > h:
                    h = hb
            push(heap, (ng + h, -ng, len(nodes) - 1))  # ties in f: the deeper, then older
    stats = {"expanded": expanded, "generated": len(nodes)}
    if final < 0:
        return SearchResult(None, math.inf, stats)
    return SearchResult(_chain_to(nodes, final), final_cost, stats)


def _push_start_nodes(table, start, target, start_polys, goal_set, nodes, heap) -> None:
    """One node, rooted at the start, per portal sub-edge of every start polytope
    (``table``: the mesh's :class:`_EdgeTable`)."""
    sx, sy = float(start[0]), float(start[1])
    tx, ty = target
    oeps = _ORIENT_EPS
    for sp in start_polys:
        for row in table.rows_of(sp):
            ax, ay, bx, by, ex, ey, el, nb, live, entry, pi = row
            # a dead end (one exit) is entered only if it holds the goal
            if not (live or nb in goal_set):
                continue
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
            nodes.append((0.0, sx, sy, -1, bx, by, ax, ay, True, True, nb, entry, -1 - sp, pi))
            f = _h_value(sx, sy, bx, by, ax, ay, tx, ty)
            # heap entries (f, -g, node): ties in f go to the deeper node, then the older one
            heapq.heappush(heap, (f, -0.0, len(nodes) - 1))


def _edge_on_intervals(slot, nq, nl, lv, qv, goal_set) -> list:
    """Successors when the root sees the interval edge-on: the whole of every other portal
    sub-edge of the polytope, rooted at the interval's nearer end point (if it is a corner)
    or at the root itself (when the root is that end point). ``slot`` and the successors as
    in :func:`_visible_intervals`."""
    if nl <= _TINY or (nq > _TINY and nl <= nq):
        kind, at_v, corner = 2, lv, slot[4]
        if nl <= _TINY:
            kind = 0  # the root is that end point
    else:
        kind, at_v, corner = 1, qv, slot[3]
        if nq <= _TINY:
            kind = 0
    if kind != 0 and not (at_v and corner):
        return []
    return [(kind, 0.0, 1.0, row) for row in slot[0] if row[_LIVE] or row[_NB] in goal_set]


def _visible_intervals(slot, rx, ry, lv, qv, rays, goal_set) -> list:
    """Successors ``(kind, t0, t1, row)`` of a proper interval on the entry sub-edge of the
    polytope ``P`` seen from the root ``(rx, ry)``: per portal sub-edge ``a + t (b - a)`` of
    ``P``, the part ``t0 <= t <= t1`` between the root's rays through the interval's ends
    (kind 0, same root), and the parts beyond the right ray (kind 1, rooted at the right end)
    or the left ray (kind 2, rooted at the left end) when that end is a corner (``qv`` /
    ``lv``: the end is a sub-edge end point). ``rays`` are the unit directions from the root
    to the right and the left end. ``slot`` is the entry's :meth:`_EdgeTable.fill` (the
    other portal sub-edges as ``row`` tuples, see ``_NB``, the end points' vertex ids and
    whether they are corners)."""
    uqx, uqy, ulx, uly = rays
    turn_r = qv and slot[3]
    turn_l = lv and slot[4]
    oeps = _ORIENT_EPS
    succ = []
    append = succ.append
    # the other portal sub-edges of P, from the one after the entry round to the one before
    for row in slot[0]:
        if not row[8] and row[7] not in goal_set:
            continue
        ax, ay, bx, by = row[:4]
        # signed distances to the right ray (> 0: inside) and to the left ray (< 0: inside)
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
        # kind 0: the part [r0, r1] with sr >= 0 intersected with the part [l0, l1] with sl <= 0
        if sra >= 0.0 and srb >= 0.0:
            r0, r1 = 0.0, 1.0
        elif sra < 0.0 and srb < 0.0:
            r0, r1 = 2.0, -1.0
        elif sra < 0.0:
            r0, r1 = sra / (sra - srb), 1.0
        else:
            r0, r1 = 0.0, sra / (sra - srb)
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
            append((0, t0, t1, row))
        # kind 1: the part with sr < 0, hidden behind the right end
        if turn_r:
            if sra < 0.0 and srb < 0.0:
                append((1, 0.0, 1.0, row))
            elif sra < 0.0:
                append((1, 0.0, sra / (sra - srb), row))
            elif srb < 0.0:
                append((1, sra / (sra - srb), 1.0, row))
        # kind 2: the part with sl > 0, hidden behind the left end
        if turn_l:
            if sla > 0.0 and slb > 0.0:
                append((2, 0.0, 1.0, row))
            elif slb > 0.0:
                append((2, sla / (sla - slb), 1.0, row))
            elif sla > 0.0:
                append((2, 0.0, sla / (sla - slb), row))
    return succ


class _EdgeTable:
    """The portal sub-edges of a mesh as the exact search reads them, made per polytope on
    first use (:meth:`fill`).

    ``rows_of(k)``: polytope ``k``'s portal sub-edges as tuples (see ``_NB``) in order.
    ``slots[s]`` (``s`` a flat sub-edge, the entry of a node): ``(rows, right, left, right
    corner, left corner)``, ``rows`` the other portal sub-edges of positive length of its
    polytope from the one after ``s`` round to the one before it, then the vertex ids of
    ``s``'s ends seen from inside the polytope (the right end of an interval on ``s`` is the
    sub-edge's second point, the left end its first) and whether they are corners. Holds the
    mesh's tuples, not the mesh (the table is the value of a weak dictionary keyed by it).
    """

    def __init__(self, mesh: NavigationMesh):
        self.first = mesh.first
        self.polys = mesh.polys
        self.exits = mesh.exits
        self.corner = mesh.corner
        self.x, self.y = mesh.arrays.x, mesh.arrays.y  # the flat xs, ys as arrays
        self.slots: list = [None] * (self.first[-1] if self.first else 0)
        self.rows: list = [None] * len(self.polys)
        self._graph_arrays = None
        #: searches on the mesh that reached ``_BOUNDS_AFTER`` expansions (see ``_BOUNDS_FROM``)
        self.long_searches = 0
        #: ``(table, back)``: the table of the mesh this one's map was updated from and per
        #: polytope its index there (-1: none), whose entries :meth:`fill` carries over
        #: (:func:`inherit_tables`); None
        self.source = None
        #: polytopes whose entries were carried from ``source``, and made here
        self.carried = 0
        self.made = 0

    def rows_of(self, poly: int) -> tuple:
        """The portal sub-edges of ``poly`` (see the class)."""
        rows = self.rows[poly]
        if rows is None:
            self.fill(poly, -1)
            rows = self.rows[poly]
        return rows

    def fill(self, poly: int, entry: int):
        """Make the rows and slots of ``poly``; the slot of flat sub-edge ``entry`` (a portal
        sub-edge of ``poly``, else None). Carried from :attr:`source` when its entries are
        the same (:meth:`_carry`)."""
        source = self.source  # read once: an update may drop it meanwhile
        if source is not None and self._carry(source, poly):
            return self.slots[entry] if entry >= 0 else None
        xs, ys, vs, nbs, pis, tws = self.polys[poly]
        exits, corner, first, hyp = self.exits, self.corner, self.first, math.hypot
        end = len(xs)
        base = first[poly]
        rows = []
        ends = []
        short = False
        for j in range(end):
            nb = nbs[j]
            if nb >= 0:
                j1 = j + 1 if j + 1 < end else 0
                ax, ay, bx, by = xs[j], ys[j], xs[j1], ys[j1]
                ex, ey = bx - ax, by - ay
                el = hyp(ex, ey)
                short = short or el <= _TINY
                rows.append(
                    (ax, ay, bx, by, ex, ey, el, nb, exits[nb] > 1, first[nb] + tws[j], pis[j])
                )
                ends.append((base + j, vs[j1], vs[j]))
        rows = tuple(rows)
        slots = self.slots
        for i, (s, vr, vl) in enumerate(ends):
            after = rows[i + 1 :] + rows[:i]
            if short:  # a sub-edge of length ~0 holds no interval
                after = tuple(row for row in after if row[6] > _TINY)
            slots[s] = (after, vr, vl, corner[vr], corner[vl])
        self.rows[poly] = rows
        self.made += 1
        return slots[entry] if entry >= 0 else None

    def _carry(self, source, k: int) -> bool:
        """Take polytope ``k``'s rows and slots from ``source`` (:attr:`source`) when they are what
        :meth:`fill` would make here: the polytope there has made them, and everything they
        are made of is the same: its sub-edges (coordinates, vertex ids, neighbours,
        portals, twins: the same :class:`~polytope_planner.sequence.mesh.PolygonView`, or an
        equal one), per portal sub-edge its neighbour's flat offset and whether the
        neighbour has more than one exit, and the corner flags of the sub-edges' end points.
        The rows hold no offset of ``k`` itself: its slots are placed at this mesh's offset.
        Returns whether they were taken."""
        old, back = source
        ko = back[k] if k < len(back) else -1
        if ko < 0:
            return False
        rows = old.rows[ko]
        view = self.polys[k]
        if rows is None or (view is not old.polys[ko] and view != old.polys[ko]):
            return False
        first, o_first, exits, corner = self.first, old.first, self.exits, self.corner
        for row in rows:
            nb = row[_NB]
            if first[nb] != o_first[nb] or (exits[nb] > 1) != row[_LIVE]:
                return False
        base, size = o_first[ko], len(view[0])
        slots = old.slots[base : base + size]
        for slot in slots:
            if slot is not None and (corner[slot[1]] != slot[3] or corner[slot[2]] != slot[4]):
                return False
        base = first[k]
        self.slots[base : base + size] = slots
        self.rows[k] = rows
        self.carried += 1
        return True

    def lower_bounds(self, goal_set, tx: float, ty: float) -> list:
        """Per flat sub-edge ``s`` (a node's entry into its polytope ``P``), a bound ``B``
        with ``dist(r, I) + B <= |r x_0| + |x_0 x_1| + ... + |x_k t|`` for any root ``r``
        and interval ``I`` of ``s``, over the paths from ``r`` through a point ``x_0`` of
        ``I`` into ``P`` and on through portals to the goal ``t = (tx, ty)`` in a polytope
        of ``goal_set`` (0 at the goal polytopes' entries, whose nodes have an exact
        heuristic; inf where no such path exists; the list has an entry per flat sub-edge).

        Over a path crossing the portal sub-edges ``p_0 = s, p_1, ..., p_k`` at ``x_i``,
        with ``a_i = |x_i x_{i+1}|`` (``a_k = |x_k t|``) and ``b = |r x_0|``, the length is
        ``b/2 + (b + a_0)/2 + (a_0 + a_1)/2 + ... + (a_{k-1} + a_k)/2 + a_k/2`` and each
        pair of consecutive legs is at least the distance of the sub-edges it joins
        (``a_i + a_{i+1} >= dist(p_i, p_{i+2})``) and at least the sum of the distances of
        its legs' sub-edges: the bound is the least sum of these over the portal sequences,
        one Dijkstra (scipy) over the pairs of consecutive crossings (:meth:`_graph`); it
        does not fall to zero along a strip of polytopes whose portals share vertices, as
        one over single crossings would. With ``b >= dist(r, I)`` and
        ``a_0 >= dist(p_0, p_1)``, the first two halves give ``dist(r, I) + dist(p_0, p_1) / 2``.
        """
        n_rows, flat, ax, ay, bx, by, owner, arcs, pairs = self._graph()
        out = np.full(len(self.slots), math.inf)
        if n_rows == 0:
            return out.tolist()
        arc_e, arc_j, arc_w, arc_child = arcs
        data, indices, indptr = pairs
        n_arcs = len(arc_e)
        in_goal = np.isin(owner, np.fromiter(goal_set, dtype=np.int64))
        # the arcs whose second crossing enters a goal polytope end there:
        # (a_{k-1} + a_k) / 2 + a_k / 2 with p_{k-1} = e, p_k = j
        ends = np.flatnonzero(in_goal[arc_child])
        e, j = arc_e[ends], arc_j[ends]
        dj = _point_segment(tx, ty, ax[j], ay[j], bx[j], by[j])
        de = _point_segment(tx, ty, ax[e], ay[e], bx[e], by[e])
        w = 0.5 * np.maximum(de, arc_w[ends] + dj) + 0.5 * dj
        nnz = len(data)
        graph = csr_matrix(
            (
                np.concatenate([data, w + 1e-300]),  # explicit arcs of weight > 0
                np.concatenate([indices, ends]),
                np.append(indptr, nnz + len(ends)),
            ),
            shape=(n_arcs + 1, n_arcs + 1),
        )
        d = dijkstra(graph, directed=True, indices=n_arcs)[:n_arcs]
        # (b + a_0) / 2 >= (b + dist(p_0, p_1)) / 2; b / 2 + b / 2 is the root's distance
        per_row = np.full(n_rows, math.inf)
        np.minimum.at(per_row, arc_e, 0.5 * arc_w + d)
        per_row[in_goal] = 0.0
        out[flat] = per_row
        return out.tolist()

    def _graph(self) -> tuple:
        """The portal sub-edges and their pairs of consecutive crossings, made on first use
        with whole-array operations: ``(R, flat, ax, ay, bx, by, owner, arcs, pairs)``.

        The ``R`` rows are the portal sub-edges (flat ids ``flat``, end points ``a``, ``b``,
        polytope ``owner``). ``arcs = (e, j, w, child)``: per crossing of a polytope, from
        its entry row ``e`` to another of its rows ``j``, their distance ``w`` and the row
        ``child`` by which ``j``'s neighbour is entered. ``pairs``: the CSR arrays
        ``(data, indices, indptr)`` of ``len(e) + 1`` rows (the last one, the goal's,
        empty) of the reversed arcs ``a' -> a`` between an arc ``a`` and an arc ``a'`` that
        leaves from ``a``'s child, of weight ``max(dist(e_a, j_a'), w_a + w_a') / 2`` (plus
        1e-300, so that no weight is an implicit zero)."""
        graph = self._graph_arrays
        if graph is not None:
            return graph
        first = np.asarray(self.first, dtype=np.int64)
        n = len(first) - 1
        size = int(first[-1]) if n > 0 else 0

        def column(field, dtype):
            values = chain.from_iterable(view[field] for view in self.polys)
            return np.fromiter(values, dtype=dtype, count=size)

        nbs = column(3, np.int64)
        flat = np.flatnonzero(nbs >= 0)
        n_rows = len(flat)
        owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(first))[flat]
        nxt = flat + 1
        wrap = nxt == first[owner + 1]
        nxt[wrap] = first[owner[wrap]]
        x, y = self.x, self.y
        ax, ay, bx, by = x[flat], y[flat], x[nxt], y[nxt]
        pos = np.full(size + 1, -1, dtype=np.int64)
        pos[flat] = np.arange(n_rows, dtype=np.int64)
        # the sub-edge entered through each row (its twin in the neighbour), as a row
        child = pos[first[nbs[flat]] + column(5, np.int64)[flat]]
        # the arcs: every pair (e, j), e != j, of rows of one polytope, ordered by e
        e, j = _pairs_in_groups(np.searchsorted(owner, owner), owner, n_rows)
        keep = (e != j) & (child[j] >= 0)
        e, j = e[keep], j[keep]
        w = _segments_distance(ax[e], ay[e], bx[e], by[e], ax[j], ay[j], bx[j], by[j])
        arcs = (e, j, w, child[j])
        # the pairs: arc a, then every arc a2 leaving from a's child row
        arc_first = np.searchsorted(e, np.arange(n_rows + 1))
        starts = arc_first[child[j]]
        counts = arc_first[child[j] + 1] - starts
        a = np.repeat(np.arange(len(e), dtype=np.int64), counts)
        a2 = np.repeat(starts - (np.cumsum(counts) - counts), counts) + np.arange(
            len(a), dtype=np.int64
        )
        p0, p2 = e[a], j[a2]
        far = _segments_distance(ax[p0], ay[p0], bx[p0], by[p0], ax[p2], ay[p2], bx[p2], by[p2])
        pw = 0.5 * np.maximum(far, w[a] + w[a2])
        order = np.argsort(a2, kind="stable")
        indptr = np.zeros(len(e) + 1, dtype=np.int64)
        np.cumsum(np.bincount(a2, minlength=len(e)), out=indptr[1:])
        pairs = (pw[order] + 1e-300, a[order], indptr)
        graph = (n_rows, flat, ax, ay, bx, by, owner, arcs, pairs)
        self._graph_arrays = graph
        return graph


def _pairs_in_groups(lo: np.ndarray, group: np.ndarray, n: int):
    """Every ordered pair ``(i, k)`` of the ``n`` items with ``group[i] == group[k]`` (the
    groups consecutive; ``lo[i]`` the first item of ``i``'s group), ordered by ``i``."""
    k = np.searchsorted(group, group, side="right") - lo
    i = np.repeat(np.arange(n, dtype=np.int64), k)
    base = np.repeat(lo - (np.cumsum(k) - k), k)
    return i, base + np.arange(len(i), dtype=np.int64)


def _point_segment(px, py, ax, ay, bx, by):
    """Distances (arrays) of the points ``p`` to the segments ``[a, b]``."""
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = np.where(ll > 0.0, ((px - ax) * ex + (py - ay) * ey) / np.where(ll > 0.0, ll, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - ax - t * ex, py - ay - t * ey)


def _segments_distance(ax, ay, bx, by, cx, cy, dx, dy):
    """Distances (arrays) between the segments ``[a, b]`` and ``[c, d]``: 0 where they
    cross, else the least distance of an end point to the other segment."""
    d = np.minimum(
        np.minimum(_point_segment(ax, ay, cx, cy, dx, dy), _point_segment(bx, by, cx, cy, dx, dy)),
        np.minimum(_point_segment(cx, cy, ax, ay, bx, by), _point_segment(dx, dy, ax, ay, bx, by)),
    )
    o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    return np.where((o1 * o2 < 0.0) & (o3 * o4 < 0.0), 0.0, d)


def _segment_distance(px, py, ax, ay, bx, by) -> float:
    """The distance of the point ``p`` to the segment ``[a, b]``."""
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / ll if ll > 0.0 else 0.0
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    return math.hypot(px - ax - t * ex, py - ay - t * ey)


def _tighten(heap: list, nodes: list, bounds: list) -> None:
    """Raise the ``f`` of the nodes in ``heap`` to ``g`` plus their root's distance to their
    interval plus ``bounds`` at their entry (scaled by ``_BOUND_SCALE``) where that is
    larger, and restore the heap."""
    scale = _BOUND_SCALE
    for i, (f, ng, ni) in enumerate(heap):
        node = nodes[ni]
        g, rx, ry, _, lx, ly, qx, qy = node[:8]
        fb = g + (_segment_distance(rx, ry, qx, qy, lx, ly) + bounds[node[11]]) * scale
        if fb > f:
            heap[i] = (fb, ng, ni)
    heapq.heapify(heap)


# the exact search's table of each mesh it has walked (a mesh is frozen), held weakly
_EDGE_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_EDGE_LOCK = threading.Lock()


def _edge_table(mesh: NavigationMesh) -> _EdgeTable:
    """The :class:`_EdgeTable` of ``mesh`` (shared by the searches on it)."""
    table = _EDGE_TABLES.get(mesh)
    if table is None:
        with _EDGE_LOCK:
            table = _EDGE_TABLES.get(mesh)
            if table is None:
                table = _EDGE_TABLES[mesh] = _EdgeTable(mesh)
    return table


def inherit_tables(old_mesh: NavigationMesh, new_mesh: NavigationMesh, kept=None) -> bool:
    """Let the exact search on ``new_mesh``, the mesh of an update of ``old_mesh``'s map,
    carry over the per-polytope rows and slots that the searches on ``old_mesh`` have made
    (:class:`_EdgeTable`) wherever they are what ``new_mesh`` would make, instead of making
    them again: the first search on a new map version then makes only the entries of the
    polytopes near the change. Returns whether ``old_mesh`` had a table to carry from.

    ``kept`` : per polytope of ``old_mesh`` its index in ``new_mesh`` (-1: none), as the
    ``kept`` of a :class:`~polytope_planner.maps.incremental.MapUpdate`; None: the same
    index. The entries are carried on first use (:meth:`_EdgeTable._carry` checks that
    everything they are made of is the same), so that the update pays only for making the
    link. The old table is held until the new mesh goes; its own link to its predecessor
    is dropped (it then fills what it lacks itself), so that no chain of versions is held,
    except when nothing was searched on the old mesh: the new one then carries from the
    old one's predecessor directly. Neither mesh is modified.
    """
    old = _EDGE_TABLES.get(old_mesh)
    if old is None or old_mesh is new_mesh:
        return False
    table = _edge_table(new_mesh)
    n_old = len(old.rows)
    if kept is None:
        back = np.arange(len(table.rows), dtype=np.int64)
        back[back >= n_old] = -1
    else:
        kept = np.asarray(kept, dtype=np.int64)
        back = np.full(len(table.rows), -1, dtype=np.int64)
        ok = np.flatnonzero((kept >= 0) & (kept < len(table.rows)))
        back[kept[ok]] = ok
    source = old.source
    if source is not None and old.made == 0 and old.carried == 0:
        # an intermediate version nothing was searched on (several windows in one update):
        # carry from its own source, through both mappings (``_carry`` compares with the
        # source's own entries, so skipping a version is as exact)
        older, old_back = source
        old_back = np.asarray(old_back + [-1], dtype=np.int64)  # -1 stays -1
        back = old_back[back]
        old = older
    else:
        old.source = None
    table.source = (old, back.tolist())
    return True


def _chain_to(nodes: list, final: int) -> Chain:
    """The ``(polytope, portal)`` chain from a start polytope to node ``final``."""
    chain = []
    ni = final
    while ni >= 0:
        node = nodes[ni]
        chain.append((node[_POLY], node[_PORTAL]))
        ni = node[_PARENT]
    chain.append((-1 - ni, -1))
    chain.reverse()
    return chain


def _h_value(rx, ry, lx, ly, qx, qy, tx, ty) -> float:
    """``min over p in segment [l, q] of |r p| + |p t|`` (cf. Polyanya, Cui et al. 2017):
    the straight line ``r t`` if it crosses the segment, else through the nearer end point,
    reflecting ``t`` through the segment's line when ``r`` and ``t`` are on the same side."""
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
        # r and t on the interval's line: straight if [r, t] overlaps the interval
        sr = ((rx - lx) * ux + (ry - ly) * uy) / uu
        st_ = ((tx - lx) * ux + (ty - ly) * uy) / uu
        if min(sr, st_) <= 1.0 and max(sr, st_) >= 0.0:
            return math.hypot(tx - rx, ty - ry)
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


# ----------------------------------------------------------------------------- midpoint rule
def search_midpoint(
    mesh: NavigationMesh,
    start: np.ndarray,
    goal: np.ndarray,
    start_polys: Sequence[int],
    goal_polys: Sequence[int],
) -> SearchResult:
    """The corridor of the shortest polyline start -> portal midpoints -> goal (Dijkstra over
    directed portals); ``cost`` is that polyline's length."""
    mid = mesh.portal_midpoints
    lists = mesh.portal_lists
    goal_set = set(goal_polys)
    sx, sy = float(start[0]), float(start[1])
    tx, ty = float(goal[0]), float(goal[1])
    dist: Dict[Tuple[int, int], float] = {}
    prev: Dict[Tuple[int, int], Tuple] = {}
    heap: list = []
    counter = 0
    for sp in start_polys:
        for pi, nb in lists[sp]:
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
        for pj, nb in lists[P]:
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
        return SearchResult(None, math.inf, stats)
    chain = []
    st = best_state
    while len(st) == 2:
        chain.append((st[1], st[0]))
        st = prev[st]
    chain.append((-1 - st[0], -1))
    chain.reverse()
    return SearchResult(chain, best, stats)
