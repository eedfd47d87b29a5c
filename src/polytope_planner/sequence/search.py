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

``rule="midpoint"``: the portal-midpoint rule, for comparison
    The route whose polyline start -> portal midpoints -> goal is shortest: Dijkstra over
    directed portals, which finds the same route as enumerating every simple route.

Both search the :class:`~polytope_planner.sequence.mesh.NavigationMesh`. Between calls the
exact search keeps only a table per mesh (a frozen mesh, held weakly) of each polytope's portal
sub-edges with their end points, filled as the searches reach the polytopes.
"""

import heapq
import math
import threading
import weakref
from itertools import chain
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..errors import NoSequenceError
from .mesh import NavigationMesh

__all__ = ["SearchResult", "remove_loops", "search_corridor", "search_midpoint", "search_shortest"]

# relative tolerance of the search's cost comparisons (root pruning)
_REL_EPS = 1e-9
# absolute tolerance (m) of the search's orientation tests, with unit ray directions
_ORIENT_EPS = 1e-10
# lengths (m) at most this are zero
_TINY = 1e-12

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
# (an index into the tuples of mesh.polys[poly]), parent the index of the parent node
# (-1 - polytope for a start node), portal the index into pmap.portals the interval lies on.
_POLY, _PARENT, _PORTAL = 10, 12, 13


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
    :func:`_visible_intervals`) become child nodes.
    """
    goal_set = set(goal_polys)
    tx, ty = float(goal[0]), float(goal[1])
    nodes: list = []
    heap: list = []
    _push_start_nodes(mesh, start, (tx, ty), start_polys, goal_set, nodes, heap)
    best_root: Dict[int, float] = {}
    expanded = 0
    final, final_cost = -1, math.inf
    pop, push, hyp, inf = heapq.heappop, heapq.heappush, math.hypot, math.inf
    tiny, rel = _TINY, _REL_EPS
    polys = mesh.polys
    table = _edge_table(mesh)
    while heap:
        # -- pop; stop at the goal; prune
        f, _, ni = pop(heap)
        node = nodes[ni]
        if node[_POLY] in goal_set:
            final, final_cost = ni, f
            break
        g, rx, ry, rv, lx, ly, qx, qy, lv, qv, P, e = node[:12]
        if rv >= 0 and best_root.get(rv, inf) * (1.0 + rel) + rel < g:
            continue  # a cheaper path reached this root
        expanded += 1
        # -- successor intervals: seen from the root the interval must turn counter-clockwise
        #    from its right end q to its left end l, else the root sees it edge-on
        dqx, dqy = qx - rx, qy - ry
        dlx, dly = lx - rx, ly - ry
        nq = hyp(dqx, dqy)
        nl = hyp(dlx, dly)
        edges = table.get(P)
        if edges is None:
            edges = _polytope_edges(mesh, table, P)
        view = polys[P]
        if nq <= tiny or nl <= tiny or (dqx * dly - dqy * dlx) <= tiny * nq * nl:
            succ = _edge_on_intervals(mesh, view, e, nq, nl, lv, qv, goal_set, edges)
        else:
            rays = (dqx / nq, dqy / nq, dlx / nl, dly / nl)
            succ = _visible_intervals(mesh, view, e, rx, ry, lv, qv, rays, goal_set, edges)
        if not succ:
            continue
        # -- child nodes: snap near-end parameters, drop empty intervals, root turned nodes
        #    at the interval end they turn around, prune roots a cheaper path reached
        vs, nbs, pis, tws = view[2], view[3], view[4], view[5]
        m = len(vs)
        for kind, j, t0, t1, ax, ay, bx, by in succ:
            ex, ey = bx - ax, by - ay
            elen = hyp(ex, ey)
            if t0 * elen <= tiny:
                t0 = 0.0
            if (1.0 - t1) * elen <= tiny:
                t1 = 1.0
            if (t1 - t0) * elen <= tiny:
                continue
            if kind == 0:
                ng, nrx, nry, nrv = g, rx, ry, rv
            elif kind == 1:
                ng, nrx, nry, nrv = g + nq, qx, qy, vs[(e + 1) % m]
            else:
                ng, nrx, nry, nrv = g + nl, lx, ly, vs[e]
            if kind != 0 and nrv >= 0:
                old = best_root.get(nrv)
                if old is not None and old * (1.0 + rel) + rel < ng:
                    continue
                if old is None or ng < old:
                    best_root[nrv] = ng
            # the child's interval on sub-edge j: right end at t0 (near a), left end at t1
            if t0 == 0.0:
                sqx, sqy = ax, ay
            else:
                sqx, sqy = ax + t0 * ex, ay + t0 * ey
            if t1 == 1.0:
                slx, sly = bx, by
            else:
                slx, sly = ax + t1 * ex, ay + t1 * ey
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
                nbs[j],
                tws[j],
                ni,
                pis[j],
            )
            nodes.append(child)
            h = _h_value(nrx, nry, slx, sly, sqx, sqy, tx, ty)
            push(heap, (ng + h, -ng, len(nodes) - 1))  # ties in f: the deeper, then older
    stats = {"expanded": expanded, "generated": len(nodes)}
    if final < 0:
        return SearchResult(None, math.inf, stats)
    return SearchResult(_chain_to(nodes, final), final_cost, stats)


def _push_start_nodes(mesh, start, target, start_polys, goal_set, nodes, heap) -> None:
    """One node, rooted at the start, per portal sub-edge of every start polytope."""
    sx, sy = float(start[0]), float(start[1])
    tx, ty = target
    oeps = _ORIENT_EPS
    exits = mesh.exits
    for sp in start_polys:
        xs, ys, _, nbs, pis, tws = mesh.polys[sp]
        end = len(xs)
        for j in range(end):
            nb = nbs[j]
            # a dead end (one exit) is entered only if it holds the goal
            if nb < 0 or not (exits[nb] > 1 or nb in goal_set):
                continue
            j1 = j + 1 if j + 1 < end else 0
            ax, ay, bx, by = xs[j], ys[j], xs[j1], ys[j1]
            ex, ey = bx - ax, by - ay
            el = math.hypot(ex, ey)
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
            nodes.append((0.0, sx, sy, -1, bx, by, ax, ay, True, True, nb, tws[j], -1 - sp, pis[j]))
            f = _h_value(sx, sy, bx, by, ax, ay, tx, ty)
            # heap entries (f, -g, node): ties in f go to the deeper node, then the older one
            heapq.heappush(heap, (f, -0.0, len(nodes) - 1))


def _edge_on_intervals(mesh, view, e, nq, nl, lv, qv, goal_set, edges) -> list:
    """Successors when the root sees the interval edge-on: the whole of every other portal
    sub-edge of the polytope (whose sub-edges are ``view``), rooted at the interval's nearer
    end point (if it is a corner) or at the root itself (when the root is that end point).
    Sub-edges and ``edges`` as in :func:`_visible_intervals`."""
    vs = view[2]
    m = len(vs)
    if nl <= _TINY or (nq > _TINY and nl <= nq):
        kind, at_v, vtx = 2, lv, vs[e]
        if nl <= _TINY:
            kind = 0  # the root is that end point
    else:
        kind, at_v, vtx = 1, qv, vs[(e + 1) % m]
        if nq <= _TINY:
            kind = 0
    if kind != 0 and not (at_v and mesh.corner[vtx]):
        return []
    succ = []
    rows, at = edges
    p = at[e]
    for j, ax, ay, bx, by, nb, live in chain(rows[p + 1 :], rows[:p]):
        if live or nb in goal_set:
            succ.append((kind, j, 0.0, 1.0, ax, ay, bx, by))
    return succ


def _visible_intervals(mesh, view, e, rx, ry, lv, qv, rays, goal_set, edges) -> list:
    """Successors ``(kind, sub-edge, t0, t1, ax, ay, bx, by)`` of a proper interval on
    sub-edge ``e`` of the polytope ``P`` whose sub-edges are ``view``
    seen from the root ``(rx, ry)``: per portal sub-edge ``a + t (b - a)`` of ``P``, the part
    between the root's rays through the interval's ends (kind 0, same root), and the parts
    beyond the right ray (kind 1, rooted at the right end) or the left ray (kind 2, rooted at
    the left end) when that end is a corner (``qv`` / ``lv``: the end is a sub-edge end
    point). ``rays`` are the unit directions from the root to the right and the left end.
    The successors' sub-edges, like ``e``, are indices into ``view``'s tuples (with their end
    points ``a``, ``b``); ``edges`` is ``P``'s entry of :func:`_edge_table`."""
    vs = view[2]
    m = len(vs)
    uqx, uqy, ulx, uly = rays
    turn_r = qv and mesh.corner[vs[(e + 1) % m]]
    turn_l = lv and mesh.corner[vs[e]]
    oeps = _ORIENT_EPS
    succ = []
    # the other portal sub-edges of P, from the one after e round to the one before it
    rows, at = edges
    p = at[e]
    for j, ax, ay, bx, by, nb, live in chain(rows[p + 1 :], rows[:p]):
        if not live and nb not in goal_set:
            continue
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
            succ.append((0, j, t0, t1, ax, ay, bx, by))
        # kind 1: the part with sr < 0, hidden behind the right end
        if turn_r:
            if sra < 0.0 and srb < 0.0:
                succ.append((1, j, 0.0, 1.0, ax, ay, bx, by))
            elif sra < 0.0:
                succ.append((1, j, 0.0, sra / (sra - srb), ax, ay, bx, by))
            elif srb < 0.0:
                succ.append((1, j, sra / (sra - srb), 1.0, ax, ay, bx, by))
        # kind 2: the part with sl > 0, hidden behind the left end
        if turn_l:
            if sla > 0.0 and slb > 0.0:
                succ.append((2, j, 0.0, 1.0, ax, ay, bx, by))
            elif slb > 0.0:
                succ.append((2, j, sla / (sla - slb), 1.0, ax, ay, bx, by))
            elif sla > 0.0:
                succ.append((2, j, 0.0, sla / (sla - slb), ax, ay, bx, by))
    return succ


# the portal sub-edges per polytope of each mesh the search has walked (a mesh is frozen),
# filled as the searches reach its polytopes
_EDGE_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_EDGE_LOCK = threading.Lock()


def _edge_table(mesh: NavigationMesh) -> dict:
    """The dict ``polytope -> _polytope_edges`` of ``mesh`` (shared by the searches on it)."""
    table = _EDGE_TABLES.get(mesh)
    if table is None:
        with _EDGE_LOCK:
            table = _EDGE_TABLES.setdefault(mesh, {})
    return table


def _polytope_edges(mesh: NavigationMesh, table: dict, P: int) -> tuple:
    """``(rows, at)`` of polytope ``P``, stored in ``table``: ``rows`` its portal sub-edges in
    order as ``(sub-edge, ax, ay, bx, by, neighbour, live)`` (the sub-edge's index among
    ``P``'s; ``live``: the neighbour is no
    dead end, it has another exit), ``at[e]`` the position among them of ``P``'s sub-edge
    ``e`` (counted from its first)."""
    xs, ys, _, nbs, _, _ = mesh.polys[P]
    exits = mesh.exits
    end = len(xs)
    rows = []
    at = [0] * end
    for j in range(end):
        at[j] = len(rows)
        nb = nbs[j]
        if nb >= 0:
            j1 = j + 1 if j + 1 < end else 0
            rows.append((j, xs[j], ys[j], xs[j1], ys[j1], nb, exits[nb] > 1))
    out = (tuple(rows), tuple(at))
    table[P] = out
    return out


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
