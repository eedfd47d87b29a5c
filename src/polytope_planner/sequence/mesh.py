"""The navigation mesh the corridor search walks: polytope edges split at portal end points.

Every edge of every polytope is cut where a portal starts or ends, so that each piece (a
*sub-edge*) is either a wall or part of exactly one portal. Pieces are listed per polytope in
counter-clockwise order; the same portal seen from the neighbour is its *twin*. Vertices are
shared between polytopes (merged on a grid of ``_SNAP`` metres), and a vertex is a *corner*,
where a shortest path may turn, unless the polytopes around it fill a whole neighbourhood
(their interior angles sum to 2 pi).

The mesh is computed with whole-array operations over all edges, portal sides and sub-edges,
from the stacked vertices of the polytopes and the portals as arrays (:class:`PortalArrays`):
first what each polytope determines alone (:func:`sub_edges`: its edges cut at its portals'
end points, its interior angles), then what links them (twins, shared vertices, corners).
Only the per-polytope tuples the search reads are Python objects. After a map update
(:meth:`NavigationMesh.updated`) the first part is copied for the kept polytopes whose
portals did not change and computed for the others only, and the per-polytope tuples of the
polytopes next to no change are the old mesh's (the new mesh's tuple of them is a copy of the
old one's references, patched where something changed).
"""

import gc
import math
import operator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property, partial
from itertools import chain
from typing import NamedTuple, Tuple

import numpy as np

from ..maps.polytope_map import PolytopeMap
from ..maps.reuse import RowGather, object_ids, patched_ids

__all__ = [
    "MeshLinks",
    "NavigationMesh",
    "PolygonView",
    "PortalArrays",
    "RowGather",
    "SubEdges",
    "stable_order",
    "sub_edges",
]

# portal end points closer than this (m) to an edge end are snapped onto it
_SNAP = 1e-7
# a vertex whose interior angles sum to less than 2 pi minus this (rad) is a corner
_FULL_TURN_EPS = 1e-6

_A, _B = operator.attrgetter("a"), operator.attrgetter("b")


def stable_order(keys: np.ndarray, n: int) -> np.ndarray:
    """``np.argsort(keys, kind="stable")`` of integer ``keys`` in ``[0, n)``: as 16-bit
    integers when they fit, which numpy sorts by radix (linear time, several times faster
    than the merge sort of 64-bit keys on a map's portals)."""
    if n <= 1 << 16:
        return np.argsort(keys.astype(np.uint16), kind="stable")
    return np.argsort(keys, kind="stable")


class PortalArrays(NamedTuple):
    """The portals of a map as arrays (:meth:`of`), one row per portal in map order."""

    i: np.ndarray  #: (P,) int, the first polytope
    j: np.ndarray  #: (P,) int, the second polytope
    edge_i: np.ndarray  #: (P,) int, the edge of ``i`` that holds the segment
    edge_j: np.ndarray  #: (P,) int, the edge of ``j``
    a: np.ndarray  #: (P, 2) first end point
    b: np.ndarray  #: (P, 2) second end point

    @classmethod
    def of(cls, portals) -> "PortalArrays":
        """The arrays of a list of :class:`~polytope_planner.maps.polytope_map.Portal`."""
        n = len(portals)
        fields = operator.attrgetter("i", "j", "edge_i", "edge_j")
        ints = np.fromiter(chain.from_iterable(map(fields, portals)), np.int64, 4 * n)
        ints = ints.reshape(n, 4)
        if n:
            a = np.concatenate(list(map(_A, portals))).astype(float).reshape(n, 2)
            b = np.concatenate(list(map(_B, portals))).astype(float).reshape(n, 2)
        else:
            a = b = np.zeros((0, 2))
        return cls(ints[:, 0], ints[:, 1], ints[:, 2], ints[:, 3], a, b)

    def updated(self, old_portals, new_portals, kept_portals=None):
        """``(arrays, source)``: the arrays of the list ``new_portals``, from these (those
        of the list ``old_portals``), and per new portal the old one it is (the same
        object), -1 for one read afresh.

        New portal ``m`` is looked for at old index ``k`` with ``kept_portals[k] == m``
        (:mod:`polytope_planner.maps.reuse`), or at ``m`` itself without ``kept_portals``;
        where the object there is the same, its row is copied (its fields are that row),
        otherwise the portal is read. So the result equals ``PortalArrays.of(new_portals)``
        whatever the hint, and a map update with stable indices reads only its new portals.
        """
        arrays, source, _ = self.updated_ids(old_portals, new_portals, kept_portals)
        return arrays, source

    def updated_ids(self, old_portals, new_portals, kept_portals=None, old_ids=None, fresh=None):
        """:meth:`updated`, and the :func:`~polytope_planner.maps.reuse.object_ids` of
        ``new_portals``: ``(arrays, source, ids)``. ``old_ids``, those of ``old_portals``
        when the caller has them (the ``ids`` of the update that made them, while the list
        holds its portals), saves reading them again; with ``fresh`` too (the update's
        ``fresh_portals``, :mod:`polytope_planner.maps.reuse`) only the new list's entries
        at those indices are read (:func:`~polytope_planner.maps.reuse.patched_ids`)."""
        m, m_old = len(new_portals), len(old_portals)
        if old_ids is None or len(old_ids) != m_old:
            old_ids = object_ids(old_portals)
        new_ids = patched_ids(new_portals, old_ids, fresh)
        # the candidates: old portal live[t] may be new portal at[t] (distinct new indices)
        if kept_portals is not None:
            live = np.flatnonzero(kept_portals >= 0)
            at = kept_portals[live]
        else:
            live = at = np.arange(min(m, m_old), dtype=np.int64)
        same = new_ids[at] == old_ids[live]
        source = np.full(m, -1, dtype=np.int64)
        source[at[same]] = live[same]
        read = np.flatnonzero(source < 0)
        fresh = PortalArrays.of([new_portals[k] for k in read.tolist()])
        # stable indices: nearly every portal is the old one at its own index, copied as
        # one slice; the few others (moved, or read afresh) are put in place after
        k = min(m, m_old)
        home = np.zeros(m, dtype=bool)
        home[:k] = source[:k] == np.arange(k, dtype=np.int64)
        moved = np.flatnonzero(~home & (source >= 0))
        src = source[moved]
        out = []
        for old, new in zip(self, fresh):
            arr = np.empty((m,) + old.shape[1:], dtype=old.dtype)
            arr[:k] = old[:k]  # the rows not at home are overwritten below
            arr[moved] = old[src]
            arr[read] = new
            out.append(arr)
        new_ids.flags.writeable = False
        return PortalArrays(*out), source, new_ids


class SubEdges(NamedTuple):
    """The part of the mesh that each polytope determines alone, from its vertices and the
    portal sides on its edges (:func:`sub_edges`): the sub-edges in global order (polytope,
    edge, position along the edge)."""

    first: np.ndarray  #: (n + 1,) sub-edges of polytope k are first[k]:first[k + 1]
    x: np.ndarray  #: (S,) first point of each sub-edge (m)
    y: np.ndarray
    side: np.ndarray  #: (S,) portal side (2 portal + 0 for i, + 1 for j) on it, else -1
    angle: np.ndarray  #: (S,) interior angle of the polytope at the first point (rad)


class MeshLinks(NamedTuple):
    """The shared vertex ids as arrays (read-only), which :meth:`NavigationMesh.updated`
    extends: per sub-edge its first point's id, and the ids by their grid key."""

    vertex_id: np.ndarray  #: (S,) int, ``vertex_ids``
    keys: np.ndarray  #: (K,) complex, sorted grid keys (:func:`_grid_keys`) of the vertex ids
    key_ids: np.ndarray  #: (K,) int, the vertex id of each key
    corner: np.ndarray  #: (n_vertices,) bool, ``corner``
    exits: np.ndarray  #: (n,) int, ``exits``
    portal_first: np.ndarray  #: (n + 1,) int, ``poly_portal_first``


class PolygonView(NamedTuple):
    """The sub-edges of one polytope (:meth:`NavigationMesh.polygon`), as tuples."""

    xs: Tuple[float, ...]
    ys: Tuple[float, ...]
    vertex_ids: Tuple[int, ...]
    neighbours: Tuple[int, ...]
    portal_ids: Tuple[int, ...]
    twins: Tuple[int, ...]


@dataclass(frozen=True, eq=False, repr=False)
class NavigationMesh:
    """Sub-edges, shared vertices, corners and portal adjacency of a polytope map
    (:meth:`build`).

    The sub-edges of polytope ``k`` are ``polys[k]`` (a :class:`PolygonView`, also
    :meth:`polygon`), tuples in counter-clockwise order (sub-edge ``s`` of ``k`` runs from
    its point ``s`` to point ``s + 1``, cyclically):

    - ``xs``, ``ys``: the coordinates of the sub-edges' first points (m);
    - ``vertex_ids``: the shared vertex id of those points (``corner[id]`` tells whether a
      path may turn there; ids are consecutive in a built mesh, kept stable by
      :meth:`updated`, so an updated mesh may have ids no point uses: ``n_vertices`` counts
      the ids);
    - ``neighbours``: the polytope across the sub-edge, -1 for a wall;
    - ``portal_ids``: the index of its portal in ``pmap.portals``, -1 for a wall;
    - ``twins``: the index of the same sub-edge among the neighbour's sub-edges (0 for the
      neighbour's first one), -1 for a wall;

    and per polytope ``exits[k]``, the number of its sub-edges that lead to a neighbour.
    The same values of all polytopes one after the other are the flat tuples ``xs``, ``ys``,
    ``vertex_ids``, ``neighbours``, ``portal_ids`` and ``twins`` (polytope ``k``'s entries
    are ``first[k]:first[k + 1]``), made on first use: per-polytope tuples let an update
    replace only the changed polytopes' entries.

    For the midpoint rule: ``portal_midpoints`` (P, 2) and per polytope ``portal_lists[k]``
    (:meth:`poly_portals`), its ``(portal, neighbour)`` pairs in map order; flat, made on
    first use: ``poly_portal_ids``, ``poly_portal_nbrs`` with the offsets
    ``poly_portal_first``.

    Frozen, made of tuples and read-only arrays, so one mesh may serve several threads.
    :meth:`updated` makes the mesh of an updated map from this one.
    """

    n: int
    polys: Tuple[PolygonView, ...]  #: per polytope its sub-edges (:meth:`polygon`)
    exits: Tuple[int, ...]
    corner: Tuple[bool, ...]
    n_vertices: int
    portal_midpoints: np.ndarray
    portal_lists: Tuple[Tuple[Tuple[int, int], ...], ...]  #: per polytope :meth:`poly_portals`

    arrays: SubEdges  #: the per-polytope part as arrays (read-only), which updates copy
    portal_arrays: PortalArrays  #: the map's portals as arrays (read-only)
    links: MeshLinks  #: the shared vertex ids as arrays (read-only), which updates extend

    @classmethod
    def build(cls, pmap: PolytopeMap) -> "NavigationMesh":
        """The mesh of ``pmap`` (which may be empty; it is not modified)."""
        polys = pmap.polytopes
        counts = np.array([len(p.vertices) for p in polys], dtype=np.int64)
        verts = np.concatenate([p.vertices for p in polys]) if polys else np.zeros((0, 2))
        offsets = np.zeros(len(polys) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        verts = verts.astype(float).reshape(-1, 2)
        return cls.from_arrays(verts, offsets, PortalArrays.of(pmap.portals))

    @classmethod
    def from_locator(cls, locator, portals: PortalArrays) -> "NavigationMesh":
        """The mesh of the polytopes stacked in ``locator`` (a
        :class:`~polytope_planner.sequence.locate.PointLocator`) and of ``portals``."""
        return cls.from_arrays(locator.edge_a, locator.offsets, portals)

    @classmethod
    def from_arrays(
        cls, verts: np.ndarray, offsets: np.ndarray, portals: PortalArrays
    ) -> "NavigationMesh":
        """The mesh of the polytopes whose ccw vertices are ``verts[offsets[k]:offsets[k +
        1]]`` and of ``portals``."""
        poly, edge, _, _ = _sides(portals)
        ids = np.arange(len(poly), dtype=np.int64)
        pa, pb = np.repeat(portals.a, 2, axis=0), np.repeat(portals.b, 2, axis=0)
        return cls._assemble(sub_edges(verts, offsets, poly, edge, ids, pa, pb), portals)

    def updated(
        self, reuse, locator, portals: PortalArrays, portal_source=None
    ) -> "NavigationMesh":
        """The mesh of ``reuse.pmap`` (a :class:`~polytope_planner.maps.reuse.Reuse` of this
        mesh's map), given the new map's ``locator`` and ``portals`` (and, from
        :meth:`PortalArrays.updated`, ``portal_source``: per new portal the old one it is, or
        -1; without it the portals are matched by their polytopes, edges and end points).

        A kept polytope whose portals are the same as before (same neighbours, edges and end
        points) keeps its sub-edges, copied from this mesh; the others (the changed
        polytopes and the kept ones next to a change) are cut again. Twins, walls, exits and
        the per-polytope portal lists are then linked for the polytopes whose values may
        have changed (:func:`_suspect`; the others keep this mesh's per-polytope tuples),
        shared vertices and corners over the whole new map's arrays, as :meth:`build` does,
        so the result equals the mesh built from scratch. This mesh is not modified.
        """
        n = len(locator.offsets) - 1
        if portal_source is not None:
            dirty, side_map = _same_portals(reuse, self.portal_arrays, portals, portal_source, n)
        else:
            dirty, side_map = _portal_changes(reuse, self.portal_arrays, portals, n)
        redo = np.flatnonzero(dirty)
        # -- the polytopes to cut again, as a small stacked map of their own
        counts = np.diff(locator.offsets)[redo]
        local_off = np.zeros(len(redo) + 1, dtype=np.int64)
        np.cumsum(counts, out=local_off[1:])
        pos = np.arange(int(local_off[-1]), dtype=np.int64) - np.repeat(local_off[:-1], counts)
        verts = locator.edge_a[np.repeat(locator.offsets[redo], counts) + pos]
        local = np.full(n, -1, dtype=np.int64)
        local[redo] = np.arange(len(redo), dtype=np.int64)
        sides = _sides(portals)
        poly, edge = sides[0], sides[1]
        mine = np.flatnonzero(dirty[poly]) if len(poly) else np.zeros(0, dtype=np.int64)
        pa, pb = portals.a[mine >> 1], portals.b[mine >> 1]  # side 2 p + s is portal p's
        fresh = sub_edges(verts, local_off, local[poly[mine]], edge[mine], mine, pa, pb)
        # -- every polytope's sub-edges: copied (kept, same portals) or cut again
        old = self.arrays
        source = np.where(dirty, -1 - local, reuse.source)
        sub_counts = np.where(
            dirty,
            np.diff(fresh.first)[np.maximum(local, 0)] if len(redo) else 0,
            np.diff(old.first)[np.maximum(reuse.source, 0)] if self.n else 0,
        ).astype(np.int64)

        gather = RowGather(source, old.first, fresh.first, sub_counts)
        rows = gather.take
        # side -1 (a wall) takes the appended -1: one gather, no mask (several times cheaper
        # than a masked assignment over all sub-edges)
        old_side = np.append(side_map, -1)[old.side]
        arrays = SubEdges(
            np.cumsum(np.concatenate([[0], sub_counts])).astype(np.int64),
            rows(old.x, fresh.x),
            rows(old.y, fresh.y),
            rows(old_side, fresh.side),
            rows(old.angle, fresh.angle),
        )
        # per new sub-edge, the vertex id of the old one it was copied from (-1: cut again),
        # gathered as the rows are (runs of slices)
        old_ids = rows(self.links.vertex_id, np.full(len(fresh.x), -1, dtype=np.int64))
        suspect = None
        if portal_source is not None:
            suspect = _suspect(reuse, dirty, portals, portal_source)
        return self._assemble(arrays, portals, prev=(self, old_ids, suspect), sides=sides)

    @classmethod
    def _assemble(
        cls, arr: SubEdges, portals: PortalArrays, prev=None, sides=None
    ) -> "NavigationMesh":
        """The mesh from its per-polytope part: twins, walls, exits, shared vertices,
        corners and the midpoint rule's portal lists.

        ``prev``, ``(old mesh, old_ids, suspect)`` with per sub-edge the vertex id of the
        old one it was copied from (-1: none), keeps the old mesh's vertex ids
        (:func:`_stable_vertex_ids`: no renumbering of the whole map's vertices after a small
        change); ``suspect`` (:func:`_suspect`, or None), the polytopes whose linked values
        may have changed: the links are then computed for their sub-edges only
        (:func:`_link_suspect`), and the other polytopes keep the old mesh's per-polytope
        tuples (a copy of the list of references, patched at the suspect polytopes), as do
        the exits and corners that did not change. ``sides``: :func:`_sides` of ``portals``
        if the caller has them."""
        n = len(arr.first) - 1
        sides = _sides(portals) if sides is None else sides
        if prev is None:
            vertex_id, n_vertices = _vertex_ids(arr.x, arr.y)
            keys = np.empty(n_vertices, dtype=np.complex128)
            keys[vertex_id] = _grid_keys(arr.x, arr.y)  # rank order: sorted
            key_ids = np.arange(n_vertices, dtype=np.int64)
        else:
            vertex_id, keys, key_ids, renumbered = _stable_vertex_ids(arr, prev[0].links, prev[1])
            n_vertices = len(keys)
        # renumbered vertex ids hold in no old polytope's tuples: every polytope is made anew
        suspect = prev[2] if prev is not None and not renumbered else None
        if suspect is not None:
            neighbour, portal, twin, exits = _link_suspect(arr, sides, suspect, prev[0].links.exits)
        else:
            neighbour, portal, twin, exits = _link(arr, portals, n, sides)
        angle_sum = np.bincount(vertex_id, weights=arr.angle, minlength=n_vertices)
        corner = angle_sum < 2.0 * math.pi - _FULL_TURN_EPS
        side_poly, _, side_nbr, side_pid = sides
        if suspect is None:
            everyone = np.arange(n, dtype=np.int64)
            columns = (arr.x, arr.y, vertex_id, neighbour, portal, twin)
            with _gc_paused():
                polys = tuple(_views(arr.first, columns, everyone))
                lists = tuple(_portal_lists(side_poly, side_nbr, side_pid, everyone, n))
            exits_t = tuple(exits.tolist())
            corner_t = tuple(corner.tolist())
        else:
            old = prev[0]
            redo = np.flatnonzero(suspect)
            views = _views(arr.first, (arr.x, arr.y, vertex_id), redo, (neighbour, portal, twin))
            polys = _patched_list(old.polys, n, redo, views)
            exits_t = _patched(old.exits, old.links.exits, exits)
            corner_t = _patched(old.corner, old.links.corner, corner)
            fresh = _portal_lists(side_poly, side_nbr, side_pid, redo, n)
            lists = _patched_list(old.portal_lists, n, redo, fresh)
        counts = np.bincount(side_poly, minlength=n) if len(side_poly) else np.zeros(n, np.int64)
        pp_first = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=pp_first[1:])
        links = MeshLinks(vertex_id, keys, key_ids, corner, exits, pp_first)
        mid = 0.5 * (portals.a + portals.b)
        for a in tuple(arr) + tuple(portals) + tuple(links) + (mid,):
            a.flags.writeable = False
        return cls(
            n=n,
            polys=polys,
            exits=exits_t,
            corner=corner_t,
            n_vertices=n_vertices,
            portal_midpoints=mid,
            portal_lists=lists,
            arrays=arr,
            portal_arrays=portals,
            links=links,
        )

    # -- the flat tuples (global sub-edge order), made on first use from the per-polytope ones
    @cached_property
    def first(self) -> Tuple[int, ...]:
        """``first[k]:first[k + 1]``: the entries of polytope ``k`` in the flat tuples."""
        return tuple(self.arrays.first.tolist())

    def _flat(self, field: int) -> tuple:
        return tuple(chain.from_iterable(view[field] for view in self.polys))

    @cached_property
    def xs(self) -> Tuple[float, ...]:
        return self._flat(0)

    @cached_property
    def ys(self) -> Tuple[float, ...]:
        return self._flat(1)

    @cached_property
    def vertex_ids(self) -> Tuple[int, ...]:
        return self._flat(2)

    @cached_property
    def neighbours(self) -> Tuple[int, ...]:
        return self._flat(3)

    @cached_property
    def portal_ids(self) -> Tuple[int, ...]:
        return self._flat(4)

    @cached_property
    def twins(self) -> Tuple[int, ...]:
        return self._flat(5)

    @cached_property
    def poly_portal_first(self) -> Tuple[int, ...]:
        return tuple(self.links.portal_first.tolist())

    @cached_property
    def poly_portal_ids(self) -> Tuple[int, ...]:
        return tuple(pid for pairs in self.portal_lists for pid, _ in pairs)

    @cached_property
    def poly_portal_nbrs(self) -> Tuple[int, ...]:
        return tuple(nb for pairs in self.portal_lists for _, nb in pairs)

    def polygon(self, k: int) -> PolygonView:
        """The sub-edges of polytope ``k`` as per-polytope tuples (indices ``0..m-1``)."""
        return self.polys[k]

    def poly_portals(self, k: int) -> Tuple[Tuple[int, int], ...]:
        """The ``(portal index, neighbour)`` pairs of polytope ``k``, in map order."""
        return self.portal_lists[k]


# ----------------------------------------------------------------------------- arrays
def _sides(portals: PortalArrays):
    """``(polytope, edge, neighbour, portal)`` of each portal side, side ``2 p + 0`` being
    portal ``p`` seen from ``i`` and ``2 p + 1`` from ``j``."""
    m = len(portals.i)
    poly = _interleaved(portals.i, portals.j)
    edge = _interleaved(portals.edge_i, portals.edge_j)
    nbr = np.empty_like(poly)  # the other side's polytope: pairs swapped
    nbr[0::2], nbr[1::2] = poly[1::2], poly[0::2]
    pid = np.arange(2 * m, dtype=np.int64) >> 1
    return poly, edge, nbr, pid


def _interleaved(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u[0], v[0], u[1], v[1], ...`` (``np.stack([u, v], axis=1).reshape(-1)``)."""
    out = np.empty(2 * len(u), dtype=np.result_type(u, v))
    out[0::2], out[1::2] = u, v
    return out


def sub_edges(verts, offsets, side_poly, side_edge, side_id, pa, pb) -> SubEdges:
    """The sub-edges of the polytopes ``verts[offsets[k]:offsets[k + 1]]`` (ccw) cut by the
    portal sides ``side_id`` (ascending), side ``r`` lying on edge ``side_edge[r]`` of
    polytope ``side_poly[r]`` from ``pa[r]`` to ``pb[r]``.

    Each side cuts its edge at the parameters of its end points; cuts closer than ``_SNAP``
    along an edge merge (:func:`_cuts`); each piece takes the first side (lowest id) on its
    edge whose span holds its middle. A side on an edge the polytope does not have is
    ignored. An edge with no side, or with one side over all of it (within ``_SNAP``), is
    one piece without going through those steps (they give the same).
    """
    n = len(offsets) - 1
    counts = np.diff(offsets)
    n_edges = int(offsets[-1])
    owner = np.repeat(np.arange(n, dtype=np.int64), counts)
    nxt = np.arange(n_edges, dtype=np.int64) + 1
    last = nxt == offsets[1:][owner]
    nxt[last] = offsets[:-1][owner[last]]
    d = verts[nxt] - verts

    # -- the spans of the sides along their edges
    ok = np.flatnonzero((side_edge >= 0) & (side_edge < counts[side_poly]))
    row = offsets[side_poly[ok]] + side_edge[ok]
    a, dd = verts[row], d[row]
    ln = np.hypot(dd[:, 0], dd[:, 1])
    l2 = np.where(ln > 0, ln * ln, 1.0)
    ta = ((pa[ok, 0] - a[:, 0]) * dd[:, 0] + (pa[ok, 1] - a[:, 1]) * dd[:, 1]) / l2
    tb = ((pb[ok, 0] - a[:, 0]) * dd[:, 0] + (pb[ok, 1] - a[:, 1]) * dd[:, 1]) / l2
    t0 = np.clip(np.minimum(ta, tb), 0.0, 1.0)
    t1 = np.clip(np.maximum(ta, tb), 0.0, 1.0)

    # -- an edge without a span, or with one span over all of it (as in an edge-to-edge
    #    partition), is one sub-edge; the other edges are cut by the general rule
    sr = np.where(ln > 0, _SNAP / np.where(ln > 0, ln, 1.0), 0.0)
    whole = (np.bincount(row, minlength=n_edges)[row] == 1) & (t0 <= sr) & (t1 >= 1.0 - sr)
    whole &= sr < 0.25
    part = np.flatnonzero(~whole)
    if len(part) == 0:  # every edge is one sub-edge: the points are the vertices
        side = np.full(n_edges, -1, dtype=np.int64)
        side[row] = side_id[ok]
        first = offsets.astype(np.int64)
        x, y = verts[:, 0].copy(), verts[:, 1].copy()
        prev = np.empty(n_edges, dtype=np.int64)
        prev[nxt] = np.arange(n_edges, dtype=np.int64)
        px, py = -d[prev, 0], -d[prev, 1]
        qx, qy = d[:, 0], d[:, 1]
    else:
        first, x, y, side = _split(verts, d, owner, n, row, t0, t1, whole, side_id[ok])
        n_sub = len(x)
        sub_poly = np.repeat(np.arange(n, dtype=np.int64), np.diff(first))
        idx = np.arange(n_sub, dtype=np.int64)
        lo, hi = first[:-1][sub_poly], first[1:][sub_poly] - 1
        prev = np.where(idx == lo, hi, idx - 1)
        nx = np.where(idx == hi, lo, idx + 1)
        px, py = x[prev] - x, y[prev] - y
        qx, qy = x[nx] - x, y[nx] - y
    # -- interior angle at each first point: from (next - v) to (prev - v), ccw
    ang = np.arctan2(qx * py - qy * px, qx * px + qy * py)
    ang = np.where(ang < 0.0, ang + 2.0 * math.pi, ang)
    return SubEdges(first, x, y, side, ang)


def _split(verts, d, owner, n, row, t0, t1, whole, span_side):
    """``(first, x, y, side)`` of the sub-edges when some edges are cut: the edges with a
    ``whole`` span or none are one sub-edge, the others are cut by :func:`_cut_edges`."""
    n_edges = len(verts)
    length = np.hypot(d[:, 0], d[:, 1])
    snap = np.where(length > 0, _SNAP / np.where(length > 0, length, 1.0), 0.0)
    part = np.flatnonzero(~whole)
    cut = np.zeros(n_edges, dtype=bool)
    cut[row[part]] = True
    c_edge, c_ts, c_span = _cut_edges(np.flatnonzero(cut), row[part], t0[part], t1[part], snap)
    per_edge = np.where(cut, np.bincount(c_edge, minlength=n_edges), 1)
    edge_first = np.zeros(n_edges + 1, dtype=np.int64)
    np.cumsum(per_edge, out=edge_first[1:])
    n_sub = int(edge_first[-1])
    sub_edge = np.repeat(np.arange(n_edges, dtype=np.int64), per_edge)
    ts = np.zeros(n_sub)
    side = np.full(n_sub, -1, dtype=np.int64)
    w = np.flatnonzero(whole)
    side[edge_first[row[w]]] = span_side[w]
    dest = edge_first[c_edge] + np.arange(len(c_edge)) - np.searchsorted(c_edge, c_edge)
    ts[dest] = c_ts
    hit = c_span >= 0
    side[dest[hit]] = span_side[part[c_span[hit]]]
    sub_poly = owner[sub_edge]
    first = np.searchsorted(sub_poly, np.arange(n + 1), side="left").astype(np.int64)
    e0 = verts[sub_edge]
    ed = d[sub_edge]
    x = np.where(ts == 0.0, e0[:, 0], e0[:, 0] + ts * ed[:, 0])
    y = np.where(ts == 0.0, e0[:, 1], e0[:, 1] + ts * ed[:, 1])
    return first, x, y, side


def _link(arr: SubEdges, portals: PortalArrays, n: int, sides=None):
    """``(neighbour, portal, twin, exits)``: a portal sub-edge's twin is the last sub-edge
    of the same portal in the neighbour; one without a twin (lost while snapping) is a wall.
    ``sides``, :func:`_sides` of ``portals`` if the caller has them."""
    _, _, side_nbr, side_pid = _sides(portals) if sides is None else sides
    n_sub = len(arr.x)
    sub_poly = np.repeat(np.arange(n, dtype=np.int64), np.diff(arr.first))
    local = np.arange(n_sub, dtype=np.int64) - arr.first[:-1][sub_poly]
    last_sub = np.full(len(side_pid), -1, dtype=np.int64)
    hs = np.flatnonzero(arr.side >= 0)
    if len(hs):
        by_side = arr.side[hs]
        # each side's sub-edges are usually one run among the sub-edges with a side (one
        # edge, in order): its last is where the run ends; otherwise, sorted by side
        run_end = np.ones(len(hs), dtype=bool)
        run_end[:-1] = by_side[1:] != by_side[:-1]
        ends = hs[run_end]
        if np.count_nonzero(np.bincount(by_side[run_end]) > 1) == 0:
            sel_rows = ends
        else:
            order = np.lexsort((hs, by_side))
            grp_last = np.ones(len(order), dtype=bool)
            grp_last[:-1] = by_side[order][1:] != by_side[order][:-1]
            sel_rows = hs[order[grp_last]]
        last_sub[arr.side[sel_rows]] = local[sel_rows]
    twin = np.full(n_sub, -1, dtype=np.int64)
    twin[hs] = last_sub[arr.side[hs] ^ 1]
    linked = twin >= 0
    neighbour = np.full(n_sub, -1, dtype=np.int64)
    neighbour[linked] = side_nbr[arr.side[linked]]
    portal = np.full(n_sub, -1, dtype=np.int64)
    portal[linked] = side_pid[arr.side[linked]]
    exits = np.bincount(sub_poly[linked], minlength=n).astype(np.int64)
    return neighbour, portal, twin, exits


def _link_suspect(arr: SubEdges, sides, suspect: np.ndarray, old_exits: np.ndarray):
    """:func:`_link` where only the sub-edges of the ``suspect`` polytopes are needed: their
    ``(neighbour, portal, twin)``, each an array over those sub-edges only (the suspect
    polytopes' in order, as :func:`_views` reads them: no array over the whole map's
    sub-edges), and every polytope's exits, those of the others being ``old_exits`` (an
    unsuspected polytope kept its index, its sub-edges and its portals, :func:`_suspect`).

    A suspect polytope's twins are sub-edges of its neighbours: the sub-edges read are those
    of the suspect polytopes and of the polytopes across their portal sides."""
    side_poly, _, side_nbr, side_pid = sides
    n = len(arr.first) - 1
    exits = np.zeros(n, dtype=np.int64)
    m = min(n, len(old_exits))
    exits[:m] = old_exits[:m]  # a calm polytope kept its index (below the old count)
    exits[suspect] = 0
    touch = np.flatnonzero(suspect[side_poly])  # sides of suspect polytopes
    read = suspect.copy()
    read[side_nbr[touch]] = True
    polys = np.flatnonzero(read)
    first = arr.first
    counts = first[polys + 1] - first[polys]
    c0 = np.cumsum(counts) - counts
    local = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(c0, counts)
    rows = np.repeat(first[polys], counts) + local
    is_mine = suspect[np.repeat(polys, counts)]
    at_mine = np.cumsum(is_mine) - 1  # a suspect polytope's sub-edge: its output entry
    n_mine = int(at_mine[-1]) + 1 if len(at_mine) else 0
    neighbour = np.full(n_mine, -1, dtype=np.int64)
    portal = np.full(n_mine, -1, dtype=np.int64)
    twin = np.full(n_mine, -1, dtype=np.int64)
    side = arr.side[rows]
    hs = np.flatnonzero(side >= 0)
    if len(hs) == 0:
        return neighbour, portal, twin, exits
    # per side read, the last of its sub-edges (a side's sub-edges follow each other in
    # its polytope): keys ascending, found by a binary search
    by_side = side[hs]
    order = np.lexsort((rows[hs], by_side))
    grp_last = np.ones(len(order), dtype=bool)
    grp_last[:-1] = by_side[order][1:] != by_side[order][:-1]
    sel = hs[order[grp_last]]
    keys, last_sub = side[sel], local[sel]
    mine = hs[is_mine[hs]]  # suspect polytopes' portal sub-edges
    q = side[mine] ^ 1  # the other side of the portal
    pos = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
    ok = keys[pos] == q
    tw = last_sub[pos[ok]]
    s_ok = side[mine[ok]]
    at = at_mine[mine[ok]]
    twin[at] = tw
    neighbour[at] = side_nbr[s_ok]
    portal[at] = side_pid[s_ok]
    if len(at):
        exits += np.bincount(side_poly[s_ok], minlength=n)
    return neighbour, portal, twin, exits


def _same_portals(reuse, old: PortalArrays, new: PortalArrays, source: np.ndarray, n: int):
    """:func:`_portal_changes` when the new portals that are old ones are known (``source``,
    per new portal the old portal object it is, or -1): such a portal is unchanged when both
    its polytopes were kept at their own index; every other portal makes its kept polytopes
    dirty."""
    kept = reuse.kept
    dirty = np.zeros(n, dtype=bool)
    dirty[reuse.changed] = True
    side_map = np.full(2 * len(old.i), -1, dtype=np.int64)
    has = np.flatnonzero(source >= 0)
    k = source[has]
    home = kept == np.arange(len(kept), dtype=np.int64)  # old polytopes kept at their index
    ok = home[old.i[k]] & home[old.j[k]]
    m_ok, k_ok = has[ok], k[ok]
    side_map[2 * k_ok] = 2 * m_ok
    side_map[2 * k_ok + 1] = 2 * m_ok + 1
    matched = np.zeros(len(new.i), dtype=bool)
    matched[m_ok] = True
    un = np.flatnonzero(~matched)
    dirty[new.i[un]] = True
    dirty[new.j[un]] = True
    matched = np.zeros(len(old.i), dtype=bool)
    matched[k_ok] = True
    stale = np.flatnonzero(~matched)
    for ends in (kept[old.i[stale]], kept[old.j[stale]]):
        dirty[ends[ends >= 0]] = True
    return dirty, side_map


def _portal_changes(reuse, old: PortalArrays, new: PortalArrays, n: int):
    """``(dirty, side_map)``: the new polytopes whose sub-edges must be cut again (changed,
    or kept with a portal that is not the same as before), and the new side of each old
    portal side between two kept polytopes whose portal is unchanged (-1 otherwise)."""
    kept, source = reuse.kept, reuse.source
    dirty = np.zeros(n, dtype=bool)
    dirty[reuse.changed] = True
    side_map = np.full(2 * len(old.i), -1, dtype=np.int64)
    oi, oj = kept[old.i], kept[old.j]
    both_old = np.flatnonzero((oi >= 0) & (oj >= 0))
    lost = np.flatnonzero((oi < 0) | (oj < 0))  # portals to a removed polytope
    dirty[oi[lost][oi[lost] >= 0]] = True
    dirty[oj[lost][oj[lost] >= 0]] = True
    both_new = np.flatnonzero((source[new.i] >= 0) & (source[new.j] >= 0))
    # pair keys in the new numbering; a pair named twice is treated as changed
    ok_key = np.minimum(oi, oj)[both_old] * n + np.maximum(oi, oj)[both_old]
    nk_key = np.minimum(new.i, new.j)[both_new] * n + np.maximum(new.i, new.j)[both_new]
    order = np.argsort(ok_key, kind="stable")
    sk = ok_key[order]
    dup = np.zeros(len(sk), dtype=bool)
    dup[1:] = sk[1:] == sk[:-1]
    dup[:-1] |= dup[1:]
    pos = np.minimum(np.searchsorted(sk, nk_key), max(len(sk) - 1, 0))
    found = (sk[pos] == nk_key) & ~dup[pos] if len(sk) else np.zeros(len(nk_key), dtype=bool)
    q = both_old[order[pos]] if len(sk) else np.zeros(len(nk_key), dtype=np.int64)
    p = both_new
    # the old side seen from the new portal's i: 0 if it is the old portal's i
    flip = oi[q] != new.i[p]
    same_edges = np.where(
        flip,
        (old.edge_j[q] == new.edge_i[p]) & (old.edge_i[q] == new.edge_j[p]),
        (old.edge_i[q] == new.edge_i[p]) & (old.edge_j[q] == new.edge_j[p]),
    )
    same_ab = np.all(old.a[q] == new.a[p], axis=1) & np.all(old.b[q] == new.b[p], axis=1)
    same_ba = np.all(old.a[q] == new.b[p], axis=1) & np.all(old.b[q] == new.a[p], axis=1)
    match = found & same_edges & (same_ab | same_ba)
    side_map[2 * q[match] + flip[match]] = 2 * p[match]
    side_map[2 * q[match] + 1 - flip[match]] = 2 * p[match] + 1
    # every portal of a kept polytope must have matched, from both maps' side
    unmatched_new = np.concatenate(
        [np.flatnonzero((source[new.i] < 0) | (source[new.j] < 0)), p[~match]]
    )
    dirty[new.i[unmatched_new]] = True
    dirty[new.j[unmatched_new]] = True
    seen = np.zeros(len(old.i), dtype=bool)
    seen[q[match]] = True
    stale = both_old[~seen[both_old]]
    dirty[oi[stale]] = True
    dirty[oj[stale]] = True
    return dirty, side_map


def _cut_edges(edges, row, t0, t1, snap):
    """``(edge, t, span)`` of the sub-edges of ``edges`` (sorted, each with a span; span
    ``r`` on edge ``row[r]`` from ``t0[r]`` to ``t1[r]``), sorted by edge then ``t``: ``t``
    where each starts and ``span`` the first span holding its middle (-1: none)."""
    cut_edge, cut_t = _cuts(edges, row, t0, t1, snap)
    is_last = np.ones(len(cut_edge), dtype=bool)
    is_last[:-1] = cut_edge[1:] != cut_edge[:-1]
    sub = np.flatnonzero(~is_last)  # every cut but an edge's last starts a sub-edge
    sub_edge, ts, te = cut_edge[sub], cut_t[sub], cut_t[sub + 1]
    return sub_edge, ts, _sub_edge_spans(sub_edge, 0.5 * (ts + te), row, t0, t1)


def _cuts(edges, row, t0, t1, snap):
    """``(edge, t)`` of the kept cuts of ``edges``, sorted by edge then ``t``: per edge 0, 1
    and the spans' ends, a cut dropped when it is within ``snap[edge]`` of the last kept
    one, the last kept one moved to 1 (an edge left with one cut gets 0 and 1)."""
    ce = np.concatenate([edges, edges, row, row]).astype(np.int64)
    ct = np.concatenate([np.zeros(len(edges)), np.ones(len(edges)), t0, t1])
    order = np.lexsort((ct, ce))
    ce, ct = ce[order], ct[order]
    start = np.ones(len(ce), dtype=bool)
    start[1:] = ce[1:] != ce[:-1]
    gap = np.zeros(len(ce))
    gap[1:] = ct[1:] - ct[:-1]
    drop = ~start & (gap <= snap[ce])
    keep = ~drop
    # where two cuts in a row are dropped, "the last kept one" is not the previous cut:
    # those (rare) edges are merged one cut at a time
    runs = drop[1:] & drop[:-1]
    if runs.any():
        for e in np.unique(ce[1:][runs]).tolist():
            rows = np.flatnonzero(ce == e)
            kept_t = ct[rows[0]]
            for r in rows[1:].tolist():
                keep[r] = ct[r] - kept_t > snap[e]
                if keep[r]:
                    kept_t = ct[r]
    ce, ct = ce[keep], ct[keep]
    # an edge left with one cut (shorter than _SNAP) keeps 0 and 1
    single = np.bincount(ce)[ce] == 1 if len(ce) else np.zeros(0, dtype=bool)
    ce = np.concatenate([ce, ce[single]])
    ct = np.concatenate([ct, np.ones(int(single.sum()))])
    order = np.lexsort((ct, ce))
    ce, ct = ce[order], ct[order]
    end = np.ones(len(ce), dtype=bool)
    end[:-1] = ce[1:] != ce[:-1]
    ct[end] = 1.0
    return ce, ct


def _sub_edge_spans(sub_edge, tm, row, t0, t1) -> np.ndarray:
    """Per sub-edge (``sub_edge`` sorted), the first span (index into ``row``, the spans'
    edges) on its edge with ``t0 < tm < t1``, else -1."""
    out = np.full(len(sub_edge), -1, dtype=np.int64)
    if len(row) == 0:
        return out
    lo = np.searchsorted(sub_edge, row, side="left")
    hi = np.searchsorted(sub_edge, row, side="right")
    reps = hi - lo
    span = np.repeat(np.arange(len(row), dtype=np.int64), reps)
    s = np.repeat(lo - (np.cumsum(reps) - reps), reps) + np.arange(len(span), dtype=np.int64)
    hit = (t0[span] < tm[s]) & (tm[s] < t1[span])
    span, s = span[hit], s[hit]
    order = np.lexsort((span, s))  # per sub-edge, the lowest span first
    span, s = span[order], s[order]
    firsts = np.ones(len(s), dtype=bool)
    firsts[1:] = s[1:] != s[:-1]
    out[s[firsts]] = span[firsts]
    return out


def _grid_keys(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The ``_SNAP`` grid cell of each point as a complex number (whole numbers, exact in
    floating point), which numpy sorts and searches lexicographically (x, then y): the
    order :func:`_vertex_ids` ranks the cells in."""
    key = np.empty(len(x), dtype=np.complex128)
    key.real, key.imag = np.rint(x / _SNAP), np.rint(y / _SNAP)
    return key


#: an updated mesh renumbers its vertex ids afresh once it has this many times more ids
#: than its points use (plus a slack), so that the ids of vanished vertices do not pile up
_MAX_ID_GROWTH, _ID_SLACK = 1.5, 1024


def _stable_vertex_ids(arr: SubEdges, links: MeshLinks, old_ids: np.ndarray):
    """``(vertex_id, keys, key_ids, renumbered)`` of an updated mesh's points, given
    ``old_ids`` (per sub-edge the vertex id of the old one it was copied from, -1 if cut
    again; filled in place): a point copied from the old mesh (the same coordinates) keeps
    its old id, another takes the id of its grid cell's key if the old mesh had it, else a
    new id (after the old ones).
    Points share an id exactly when they share a grid cell, as in :func:`_vertex_ids`;
    renumbered by it (``renumbered`` True) when the unused ids grow too many."""
    vertex_id = old_ids
    rest = np.flatnonzero(vertex_id < 0)
    keys, key_ids = links.keys, links.key_ids
    if len(rest):
        q = _grid_keys(arr.x[rest], arr.y[rest])
        pos = np.minimum(np.searchsorted(keys, q), max(len(keys) - 1, 0))
        found = keys[pos] == q if len(keys) else np.zeros(len(q), dtype=bool)
        vertex_id[rest[found]] = key_ids[pos[found]]
        if not found.all():
            uq, inv = np.unique(q[~found], return_inverse=True)
            new_ids = len(keys) + np.arange(len(uq), dtype=np.int64)
            vertex_id[rest[~found]] = new_ids[inv.reshape(-1)]
            at = np.searchsorted(keys, uq)
            keys, key_ids = _inserted(keys, at, uq), _inserted(key_ids, at, new_ids)
    n_used = np.count_nonzero(np.bincount(vertex_id, minlength=len(keys)))
    if len(keys) <= _MAX_ID_GROWTH * n_used + _ID_SLACK:
        return vertex_id, keys, key_ids, False
    vertex_id, n_vertices = _vertex_ids(arr.x, arr.y)
    keys = np.empty(n_vertices, dtype=np.complex128)
    keys[vertex_id] = _grid_keys(arr.x, arr.y)
    return vertex_id, keys, np.arange(n_vertices, dtype=np.int64), True


def _inserted(arr: np.ndarray, at: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``np.insert(arr, at, values)`` for ascending ``at``: a few values into a long array
    copied as the slices between them (``np.insert`` builds and applies a mask over the
    whole output, slower for the tens of new vertices of an update)."""
    k = len(at)
    if k > _INSERT_RUNS:
        return np.insert(arr, at, values)
    out = np.empty(len(arr) + k, dtype=arr.dtype)
    out[at + np.arange(k, dtype=np.int64)] = values
    bounds = [0] + at.tolist() + [len(arr)]
    for r in range(k + 1):
        a, b = bounds[r], bounds[r + 1]
        out[a + r : b + r] = arr[a:b]
    return out


#: :func:`_inserted` copies up to this many + 1 slices, else calls ``np.insert``
_INSERT_RUNS = 256


def _suspect(reuse, dirty, portals: PortalArrays, portal_source) -> np.ndarray:
    """(n,) bool, the *suspect* polytopes of an updated mesh: those whose sub-edges'
    neighbours, portals, twins or vertex ids may differ from the old mesh's at the same
    index.

    A copied polytope's sub-edges keep those values unless it moved (its index changed), or
    one of its portals moved or leads to a polytope that was cut again or moved (twins are
    indices among the neighbour's sub-edges); its vertex ids are kept
    (:func:`_stable_vertex_ids`). Such polytopes, and those cut again (``dirty``), are
    suspect; the others kept their index (below the old count), sub-edges and portals."""
    n = len(dirty)
    moved = reuse.source != np.arange(n, dtype=np.int64)  # changed ones included (-1)
    suspect = dirty | moved
    bad = portal_source != np.arange(len(portal_source), dtype=np.int64)
    bad |= suspect[portals.i] | suspect[portals.j]
    suspect[portals.i[bad]] = True
    suspect[portals.j[bad]] = True
    return suspect


@contextmanager
def _gc_paused():
    """No automatic garbage collection inside: making the tuples of a whole map (tens of
    thousands of small tuples of numbers, which hold no cycles) otherwise triggers
    collections that traverse them again and again; the first collection after untracks
    them for good."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


_NEW_VIEW = partial(tuple.__new__, PolygonView)


def _views(first: np.ndarray, columns, polys: np.ndarray, local=()) -> list:
    """The :class:`PolygonView` of each polytope of ``polys``, whose sub-edges are the rows
    ``first[k]:first[k + 1]`` of the stacked ``columns`` (x, y, vertex id, neighbour, portal,
    twin); the last ones may be given in ``local`` instead, arrays over the sub-edges of
    ``polys`` only (theirs in order)."""
    lo = first[polys]
    counts = first[polys + 1] - lo
    c0 = np.cumsum(counts) - counts
    rows = np.repeat(lo - c0, counts) + np.arange(int(counts.sum()), dtype=np.int64)
    bounds = np.append(c0, int(counts.sum())).tolist()
    cuts = list(map(slice, bounds[:-1], bounds[1:]))
    # slices of one tuple per column are tuples already (no list slice, then tuple, each)
    per_column = [list(map(tuple(c[rows].tolist()).__getitem__, cuts)) for c in columns]
    per_column += [list(map(tuple(c.tolist()).__getitem__, cuts)) for c in local]
    # tuple.__new__ straight from C (PolygonView._make is a Python-level call per polytope)
    return list(map(_NEW_VIEW, zip(*per_column)))


def _portal_lists(side_poly, side_nbr, side_pid, polys: np.ndarray, n: int) -> list:
    """Per polytope of ``polys`` (ascending, of ``n``), its ``(portal, neighbour)`` pairs in
    map order (the sides with ``side_poly`` the polytope, in side order)."""
    mask = np.zeros(n, dtype=bool)
    mask[polys] = True
    sel = np.flatnonzero(mask[side_poly]) if len(side_poly) else np.zeros(0, dtype=np.int64)
    sel = sel[stable_order(side_poly[sel], n)]
    owner = side_poly[sel]
    lo = np.searchsorted(owner, polys, side="left").tolist()
    hi = np.searchsorted(owner, polys, side="right").tolist()
    pairs = tuple(zip(side_pid[sel].tolist(), side_nbr[sel].tolist()))
    return list(map(pairs.__getitem__, map(slice, lo, hi)))  # slices of a tuple: tuples


def _patched_list(old: tuple, n: int, at: np.ndarray, values: list) -> tuple:
    """``old`` cut or padded to ``n`` entries, with ``values`` at the indices ``at`` (which
    hold every index past ``len(old)``): one copy of the references, then the patches."""
    out = list(old[:n])
    if n > len(out):
        out.extend([None] * (n - len(out)))
    for k, v in zip(at.tolist(), values):
        out[k] = v
    return tuple(out)


def _patched(old: tuple, old_values: np.ndarray, values: np.ndarray) -> tuple:
    """``tuple(values.tolist())`` from ``old``, the tuple of ``old_values``: a copy of its
    references patched where the values differ (and cut or extended to ``len(values)``)."""
    n, m = len(values), min(len(values), len(old_values))
    diff = np.flatnonzero(old_values[:m] != values[:m])
    if len(diff) == 0:  # the old entries hold: the old tuple itself, or it extended
        return old[:m] + tuple(values[m:n].tolist()) if n != len(old) else old
    out = list(old[:m])
    for k, v in zip(diff.tolist(), values[diff].tolist()):
        out[k] = v
    out.extend(values[m:n].tolist())
    return tuple(out)


def _vertex_ids(x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, int]:
    """Shared ids of the points, merged on a grid of ``_SNAP`` metres (the rank of each
    grid cell among the occupied ones, in x then y order), and their number."""
    if len(x) == 0:
        return np.zeros(0, dtype=np.int64), 0
    kx = np.rint(x / _SNAP)
    ky = np.rint(y / _SNAP)
    x0, y0 = kx.min(), ky.min()
    wx, wy = kx.max() - x0 + 1.0, ky.max() - y0 + 1.0
    if wx * wy < 2.0**62:  # one exact integer key per cell
        key = (kx - x0).astype(np.int64) * np.int64(wy) + (ky - y0).astype(np.int64)
        cells, ids = np.unique(key, return_inverse=True)
        return ids.reshape(-1).astype(np.int64), len(cells)
    order = np.lexsort((ky, kx))
    sx, sy = kx[order], ky[order]
    new = np.ones(len(x), dtype=bool)
    new[1:] = (sx[1:] != sx[:-1]) | (sy[1:] != sy[:-1])
    ids = np.empty(len(x), dtype=np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids, int(new.sum())
