"""Map updates made up for the tests and benchmarks of the index updates (ROS-free).

An update (see :mod:`polytope_planner.maps.reuse`) is any object with ``polytope_map``,
``kept`` and ``changed``. Two ways to make one without an incremental map builder:

- :func:`split_update`: the polytopes of a window are re-partitioned (each split along a
  diagonal, or rebuilt as a new object when it is a triangle) or removed; every other
  polytope and portal is kept as it is, the portals of the split ones go to the piece that
  holds their edge, and each diagonal becomes a new portal;
- :func:`matched_update`: two full builds (say of two grids that differ in a box) matched
  by identical vertex arrays and region: the matched polytopes of the new build are replaced
  by the old objects, and the new map is reordered (kept polytopes in their old order, then
  the others) as an incremental builder would order it.

>>> from polytope_planner.testing.oracle import grid_map
>>> pm = grid_map(3, 3)
>>> up = split_update(pm, [4])
>>> len(up.polytope_map.polytopes), int(up.kept[4]), up.changed.tolist()
(10, -1, [8, 9])
"""

from typing import Dict, Iterable, List, NamedTuple, Sequence, Tuple

import numpy as np

from ..maps.polytope_map import Polytope, PolytopeMap, Portal

__all__ = ["MadeUpdate", "in_box", "matched_update", "split_update"]


class MadeUpdate(NamedTuple):
    """A map update: the new map, the new index of each old polytope (-1: not kept) and the
    new indices of the new or rebuilt polytopes."""

    polytope_map: PolytopeMap
    kept: np.ndarray
    changed: np.ndarray


def in_box(pmap: PolytopeMap, lo: Sequence[float], hi: Sequence[float]) -> List[int]:
    """The polytopes whose bounding box meets the box ``[lo, hi]`` (m)."""
    out = []
    for k, p in enumerate(pmap.polytopes):
        a, b = p.vertices.min(axis=0), p.vertices.max(axis=0)
        if a[0] <= hi[0] and lo[0] <= b[0] and a[1] <= hi[1] and lo[1] <= b[1]:
            out.append(k)
    return out


def _portal(i: int, j: int, a, b, ei: int, ej: int) -> Portal:
    if i > j:
        i, j, ei, ej = j, i, ej, ei
    return Portal(int(i), int(j), np.asarray(a, float).copy(), np.asarray(b, float).copy(), ei, ej)


def _like(old: PolytopeMap, polytopes, portals, primary_region=None) -> PolytopeMap:
    return PolytopeMap(
        polytopes=polytopes,
        portals=portals,
        primary_region=old.primary_region if primary_region is None else primary_region,
        frame_id=old.frame_id,
        safety_offset=old.safety_offset,
        params=dict(old.params),
    )


def split_update(pmap: PolytopeMap, split: Iterable[int], remove: Iterable[int] = ()) -> MadeUpdate:
    """``pmap`` with the polytopes ``split`` re-partitioned and ``remove`` removed.

    A polytope of ``m >= 4`` vertices ``v_0..v_{m-1}`` becomes ``v_0..v_h`` and
    ``v_h..v_{m-1}, v_0`` (``h = m // 2``), joined by a portal on the diagonal; a triangle
    becomes a new Polytope object with the same vertices. The new map lists the kept
    polytopes in their old order, then the pieces. ``pmap`` is not modified.
    """
    remove_set = set(int(k) for k in remove)
    split_list = [int(k) for k in split if int(k) not in remove_set]
    split_set = set(split_list)
    n = len(pmap.polytopes)
    kept = np.full(n, -1, dtype=np.int64)
    polys: List[Polytope] = []
    for k, p in enumerate(pmap.polytopes):
        if k not in split_set and k not in remove_set:
            kept[k] = len(polys)
            polys.append(p)
    # (old polytope, old edge) -> (new polytope, new edge) for the split polytopes' edges
    edge_to: Dict[Tuple[int, int], Tuple[int, int]] = {}
    diagonals: List[Portal] = []
    changed: List[int] = []
    for k in split_list:
        p = pmap.polytopes[k]
        v = p.vertices
        m = len(v)
        if m < 4:
            changed.append(len(polys))
            for e in range(m):
                edge_to[(k, e)] = (len(polys), e)
            polys.append(Polytope.from_vertices(v.copy(), p.region))
            continue
        h = m // 2
        one, two = len(polys), len(polys) + 1
        polys.append(Polytope.from_vertices(v[: h + 1].copy(), p.region))
        polys.append(Polytope.from_vertices(np.vstack([v[h:], v[:1]]), p.region))
        changed += [one, two]
        for e in range(m):
            edge_to[(k, e)] = (one, e) if e < h else (two, e - h)
        diagonals.append(_portal(one, two, v[h], v[0], h, m - h))
    portals: List[Portal] = []
    for q in pmap.portals:
        ends = []
        for k, e in ((q.i, q.edge_i), (q.j, q.edge_j)):
            if kept[k] >= 0:
                ends.append((int(kept[k]), int(e)))
            elif (k, int(e)) in edge_to:
                ends.append(edge_to[(k, int(e))])
        if len(ends) == 2:
            (i, ei), (j, ej) = ends
            portals.append(_portal(i, j, q.a, q.b, ei, ej))
    new = _like(pmap, polys, portals + diagonals)
    return MadeUpdate(new, kept, np.array(changed, dtype=np.int64))


def matched_update(old: PolytopeMap, rebuilt: PolytopeMap) -> MadeUpdate:
    """The update from ``old`` to ``rebuilt`` (a full build of the changed grid): a polytope
    of ``rebuilt`` with the vertex array (bytes) and region of an old one is kept and
    replaced by the old object; the new map lists the kept polytopes in their old order,
    then the others in ``rebuilt``'s order, and renumbers ``rebuilt``'s portals to match.
    Neither map is modified."""
    where: Dict[Tuple[bytes, int], int] = {}
    for k, p in enumerate(old.polytopes):
        where.setdefault((p.vertices.tobytes(), int(p.region)), k)
    match = []
    for p in rebuilt.polytopes:
        match.append(where.pop((p.vertices.tobytes(), int(p.region)), -1))
    kept_new = sorted((i, j) for j, i in enumerate(match) if i >= 0)
    others = [j for j, i in enumerate(match) if i < 0]
    perm = np.empty(len(match), dtype=np.int64)
    polys: List[Polytope] = []
    kept = np.full(len(old.polytopes), -1, dtype=np.int64)
    for i, j in kept_new:
        perm[j] = kept[i] = len(polys)
        polys.append(old.polytopes[i])
    changed = []
    for j in others:
        perm[j] = len(polys)
        changed.append(len(polys))
        polys.append(rebuilt.polytopes[j])
    portals = [
        _portal(perm[q.i], perm[q.j], q.a, q.b, int(q.edge_i), int(q.edge_j))
        for q in rebuilt.portals
    ]
    new = _like(rebuilt, polys, portals, rebuilt.primary_region)
    return MadeUpdate(new, kept, np.array(changed, dtype=np.int64))
