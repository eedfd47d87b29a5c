"""What a map update keeps: the checked correspondence between an old and a new polytope map.

A map update (for instance from an incremental rebuild of a window of the grid) is any object
with three attributes:

``polytope_map``
    the new :class:`~polytope_planner.maps.polytope_map.PolytopeMap` (the old map is not
    modified);
``kept``
    an int array over the *old* polytopes: the index in the new map of each polytope that
    was kept (the same :class:`~polytope_planner.maps.polytope_map.Polytope` object), -1 for
    a polytope removed or rebuilt;
``changed``
    an int array of the *new* indices of the polytopes that are new or rebuilt;

and, optionally,

``kept_portals``
    an int array over the *old* portals: the index in the new map of each portal that was
    kept (between two kept polytopes, with the same edges and end points), -1 for one removed
    or replaced. A hint: the indexes read a new portal from its object unless it is the old
    portal's object itself (whose fields they already have), so a wrong hint costs time, not
    correctness. :func:`~polytope_planner.maps.incremental.update_polytope_map` keeps indices
    stable (a kept polytope or portal keeps its index, the new ones fill the freed slots),
    which lets the indexes copy nearly everything as array slices.
``fresh_polytopes``, ``fresh_portals``
    int arrays of the *new* indices whose list entry may be another object than the old
    list's entry at the same index (every index past the old list's end among them). With
    them, the object ids of the new lists (:func:`object_ids`, which the checks compare) are
    the old ones copied, with the ids of these entries only read: the update vouches for the
    other entries being the old objects (as
    :func:`~polytope_planner.maps.incremental.update_polytope_map`, which writes only those
    entries into a copy of the old lists, does). Without them every entry is read.
``components``
    an int array over the *new* polytopes: a label of the set of polytopes joined to each
    through portals (any labels; two polytopes share one exactly when a sequence of portals
    joins them). The update vouches for it (a local update's region labels are these sets,
    which it computed), and the indexes then take it instead of searching the new map's
    portal graph again; without it they search.

:func:`reuse_of` checks such an object against the old map and returns a :class:`Reuse`,
which the per-map indexes (:meth:`polytope_planner.planner.MapIndex.updated` and the parts
it is made of) use to copy what they know of the kept polytopes.

>>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
>>> a = Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])
>>> b = Polytope.from_vertices([[1, 0], [2, 0], [2, 1], [1, 1]])
>>> old, new = PolytopeMap([a], []), PolytopeMap([a, b], [])
>>> class Update:  # any object with these three attributes
...     polytope_map, kept, changed = new, [0], [1]
>>> reuse_of(old, Update()).source.tolist()
[0, -1]
"""

import operator
from typing import NamedTuple, Optional

import numpy as np

from ..errors import InvalidParameterError
from .polytope_map import PolytopeMap

__all__ = ["Reuse", "RowGather", "object_ids", "patched_ids", "reuse_of"]


class Reuse(NamedTuple):
    """A map update checked against its old map (:func:`reuse_of`)."""

    old: PolytopeMap  #: the map before the update
    pmap: PolytopeMap  #: the map after it
    kept: np.ndarray  #: (n_old,) int, new index of each old polytope, -1 if not kept
    changed: np.ndarray  #: (c,) int, sorted new indices of the new or rebuilt polytopes
    source: np.ndarray  #: (n_new,) int, old index of each new polytope, -1 if changed
    #: (m_old,) int, new index of each old portal, -1 if not kept; None: not given
    kept_portals: Optional[np.ndarray] = None
    #: (n_new,) int64, :func:`object_ids` of the new map's polytopes (None: not computed),
    #: which the next update of the same indexes passes back as ``old_ids``
    poly_ids: Optional[np.ndarray] = None
    #: sorted new indices of the kept polytopes that are new objects (relabelled to another
    #: region, same vertex array); None: not known
    relabelled: Optional[np.ndarray] = None
    #: the update's ``fresh_portals`` (see the module), checked; None: not given
    fresh_portals: Optional[np.ndarray] = None
    #: the update's ``components`` (see the module), checked; None: not given
    components: Optional[np.ndarray] = None


def object_ids(items) -> np.ndarray:
    """(n,) int64, ``id`` of each object of the list ``items``: while the list holds them,
    two entries are the same object exactly when their ids are equal, so identity over
    whole lists is an array comparison."""
    return np.fromiter(map(id, items), dtype=np.int64, count=len(items))


def patched_ids(items, old_ids: Optional[np.ndarray], fresh) -> np.ndarray:
    """:func:`object_ids` of the list ``items``, made from a list whose object ids are
    ``old_ids`` by writing new objects at the indices ``fresh`` only (the update's
    ``fresh_polytopes`` or ``fresh_portals``, see the module): ``old_ids`` copied, the ids of
    the ``fresh`` entries read. Every entry is read when ``old_ids`` or ``fresh`` is None, or
    ``fresh`` misses an index past the end of ``old_ids``."""
    n = len(items)
    if old_ids is None or fresh is None:
        return object_ids(items)
    m = min(n, len(old_ids))
    fresh = fresh[(fresh >= 0) & (fresh < n)]
    if n > m and np.count_nonzero(fresh >= m) < n - m:  # not every appended entry
        return object_ids(items)
    ids = np.empty(n, dtype=np.int64)
    ids[:m] = old_ids[:m]
    got = [items[k] for k in fresh.tolist()]
    ids[fresh] = np.fromiter(map(id, got), dtype=np.int64, count=len(got))
    return ids


def _fresh(update, name: str) -> Optional[np.ndarray]:
    """The update's ``fresh_polytopes`` or ``fresh_portals`` as an int array, or None."""
    value = getattr(update, name, None)
    if value is None:
        return None
    return _int_vector(value, name)


def _int_vector(value, name: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidParameterError(
            "update.%s must be a 1-D integer array, got %s of shape %r"
            % (name, arr.dtype, arr.shape)
        )
    return arr.astype(np.int64)


def reuse_of(old: PolytopeMap, update, old_ids: Optional[np.ndarray] = None) -> Reuse:
    """``update`` (see the module) checked against ``old``, the map it updates.

    ``old_ids``, the :func:`object_ids` of ``old.polytopes`` if the caller has them (the
    ``poly_ids`` of the :class:`Reuse` that made ``old``, while ``old`` holds its list),
    saves reading them again; the new map's are read and returned as ``poly_ids``.

    A :class:`Reuse` of ``old`` is returned as it is. Raises
    :class:`~polytope_planner.errors.InvalidParameterError` when an attribute is missing,
    ``kept`` does not have one entry per old polytope, an index is out of range or
    repeated, the kept and changed polytopes do not make up the new map exactly once each,
    or a kept polytope is not the old polytope object (nor, relabelled to another region, made
    of its vertex array).
    """
    if isinstance(update, Reuse):
        if update.old is not old:
            raise InvalidParameterError("the update was checked against another map")
        return update
    try:
        pmap, kept, changed = update.polytope_map, update.kept, update.changed
    except AttributeError as exc:
        raise InvalidParameterError(
            "an update needs the attributes polytope_map, kept and changed: %s" % exc
        ) from None
    if not isinstance(pmap, PolytopeMap):
        raise InvalidParameterError(
            "update.polytope_map must be a PolytopeMap, got %s" % type(pmap).__name__
        )
    kept = _int_vector(kept, "kept")
    changed = np.sort(_int_vector(changed, "changed"))
    n_old, n_new = len(old.polytopes), len(pmap.polytopes)
    if len(kept) != n_old:
        raise InvalidParameterError(
            "update.kept has %d entries, the old map %d polytopes" % (len(kept), n_old)
        )
    # range checks by two reductions each (no temporary arrays unless one fails)
    if len(kept) and (kept.min() < -1 or kept.max() >= n_new):
        bad = (kept < -1) | (kept >= n_new)
        raise InvalidParameterError(
            "update.kept holds %d, not -1 or a polytope of the new map (0..%d)"
            % (kept[bad][0], n_new - 1)
        )
    if len(changed) and (changed[0] < 0 or changed[-1] >= n_new):  # sorted
        bad = (changed < 0) | (changed >= n_new)
        raise InvalidParameterError(
            "update.changed holds %d, not a polytope of the new map (0..%d)"
            % (changed[bad][0], n_new - 1)
        )
    old_idx = np.flatnonzero(kept >= 0)
    targets = np.concatenate([kept[old_idx], changed])
    hits = np.bincount(targets, minlength=n_new)
    if len(targets) != n_new or (hits != 1).any():
        k = int(np.flatnonzero(hits != 1)[0]) if (hits != 1).any() else n_new
        raise InvalidParameterError(
            "new polytope %d is named %d times by update.kept and update.changed (once "
            "each expected; %d kept + %d changed for %d polytopes)"
            % (k, hits[k] if k < n_new else 0, len(old_idx), len(changed), n_new)
        )
    new_polys, old_polys = pmap.polytopes, old.polytopes
    # identity first, on the objects' ids (both lists hold them alive: distinct ids), in
    # whole-array operations; the others one by one
    if old_ids is None or len(old_ids) != n_old:
        old_ids = object_ids(old_polys)
    poly_ids = patched_ids(new_polys, old_ids, _fresh(update, "fresh_polytopes"))
    same = poly_ids[kept[old_idx]] == old_ids[old_idx]
    others = old_idx[~same]  # kept, but new objects: relabelled, made of the old vertices
    relabelled = np.sort(kept[others])
    olds, news = others.tolist(), kept[others].tolist()
    shared = list(
        map(
            operator.is_,
            [new_polys[j].vertices for j in news],
            [old_polys[i].vertices for i in olds],
        )
    )
    if not all(shared):  # the first kept polytope neither the old object nor made of it
        i, j = olds[shared.index(False)], news[shared.index(False)]
        raise InvalidParameterError(
            "update.kept[%d] = %d, but new polytope %d is not old polytope %d (a kept "
            "polytope keeps its Polytope object, or its vertex array when only its region "
            "label changed)" % (i, j, j, i)
        )
    kept_portals = getattr(update, "kept_portals", None)
    if kept_portals is not None:
        kept_portals = _int_vector(kept_portals, "kept_portals")
        m_old, m_new = len(old.portals), len(pmap.portals)
        live = kept_portals[kept_portals >= 0]
        if (
            len(kept_portals) != m_old
            or (len(kept_portals) and kept_portals.min() < -1)
            or (len(live) and live.max() >= m_new)
            or (np.bincount(live, minlength=m_new) > 1).any()
        ):
            raise InvalidParameterError(
                "update.kept_portals must have one entry per old portal (%d), each -1 or a "
                "distinct portal of the new map (0..%d)" % (m_old, m_new - 1)
            )
        kept_portals.flags.writeable = False
    source = np.full(n_new, -1, dtype=np.int64)
    source[kept[old_idx]] = old_idx
    for a in (kept, changed, source, poly_ids, relabelled):
        a.flags.writeable = False
    fresh_portals = _fresh(update, "fresh_portals")
    components = getattr(update, "components", None)
    if components is not None:
        components = _int_vector(components, "components")
        if len(components) != n_new:
            raise InvalidParameterError(
                "update.components has %d entries, the new map %d polytopes"
                % (len(components), n_new)
            )
        components.flags.writeable = False
    return Reuse(
        old,
        pmap,
        kept,
        changed,
        source,
        kept_portals,
        poly_ids,
        relabelled,
        fresh_portals,
        components,
    )


class RowGather:
    """Where the stacked rows of each polytope of a new map come from: new polytope ``k``
    takes the rows ``old_off[s]:old_off[s + 1]`` of an old stacked array for
    ``s = source[k] >= 0``, else those of polytope ``-1 - s`` of a fresh one (row offsets
    ``fresh_off``); ``counts[k]`` is its number of rows. Built once, applied to every stacked
    array of the same polytopes (:meth:`take`).

    Polytopes that follow each other in both maps make one run of rows, copied as a slice;
    when the rows come in many short runs they are gathered by index instead.
    """

    #: at most this many runs (and at most one per this many rows) are copied as slices
    MAX_RUNS, ROWS_PER_RUN = 512, 16

    def __init__(self, source, old_off, fresh_off, counts):
        source = np.asarray(source, dtype=np.int64)
        counts = np.asarray(counts, dtype=np.int64)
        n = len(counts)
        self.offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=self.offsets[1:])
        self._parts = []  # per part: (runs or None, dest rows, source rows)
        # the old rows: the destination rows of consecutive polytopes follow each other, so a
        # run goes on while the polytopes come from the old array with contiguous rows (one
        # pass over the polytopes; with stable indices the runs are the stretches between
        # the changed polytopes)
        is_old = source >= 0
        old_off = np.asarray(old_off, dtype=np.int64)
        s0 = old_off[np.maximum(source, 0)] if len(old_off) else np.zeros(n, dtype=np.int64)
        go_on = np.zeros(n, dtype=bool)
        go_on[1:] = is_old[1:] & is_old[:-1] & (s0[1:] == s0[:-1] + counts[:-1])
        first = np.flatnonzero(is_old & ~go_on)
        last = np.flatnonzero(is_old & ~np.append(go_on[1:], False))
        n_old = int(np.count_nonzero(is_old))
        if len(first) <= min(self.MAX_RUNS, n_old // self.ROWS_PER_RUN + 1):
            runs = list(
                zip(
                    self.offsets[first].tolist(),
                    self.offsets[last + 1].tolist(),
                    s0[first].tolist(),
                )
            )
            self._parts.append((runs, None, None))
        else:
            self._parts.append((None,) + self._rows(np.flatnonzero(is_old), s0, counts))
        # the fresh rows (the few changed polytopes): in runs as well, or gathered by index
        ks = np.flatnonzero(~is_old)
        f0 = np.asarray(fresh_off, dtype=np.int64)[-1 - source[ks]]
        c, d0 = counts[ks], self.offsets[ks]
        cont = (d0[1:] == d0[:-1] + c[:-1]) & (f0[1:] == f0[:-1] + c[:-1])
        starts = np.concatenate([[0], np.flatnonzero(~cont) + 1]).astype(np.int64)
        if len(ks) and len(starts) <= min(self.MAX_RUNS, len(ks) // self.ROWS_PER_RUN + 1):
            ends = np.concatenate([starts[1:], [len(ks)]]) - 1
            d1 = d0[ends] + c[ends]
            runs = list(zip(d0[starts].tolist(), d1.tolist(), f0[starts].tolist()))
            self._parts.append((runs, None, None))
        else:
            src = np.zeros(len(source), dtype=np.int64)
            src[ks] = f0
            self._parts.append((None,) + self._rows(ks, src, counts))

    def _rows(self, ks: np.ndarray, s0: np.ndarray, counts: np.ndarray):
        """``(dest rows, source rows)`` of the polytopes ``ks`` (their first source rows
        ``s0[ks]``), row by row."""
        c = counts[ks]
        pos = np.arange(int(c.sum()), dtype=np.int64) - np.repeat(np.cumsum(c) - c, c)
        return np.repeat(self.offsets[ks], c) + pos, np.repeat(s0[ks], c) + pos

    def take(self, old: np.ndarray, fresh: np.ndarray) -> np.ndarray:
        """The new stacked array from the ``old`` and ``fresh`` ones."""
        out = np.empty((int(self.offsets[-1]),) + old.shape[1:], dtype=old.dtype)
        for (runs, dest, src), rows in zip(self._parts, (old, fresh)):
            if runs is not None:
                for d0, d1, s0 in runs:
                    out[d0:d1] = rows[s0 : s0 + d1 - d0]
            elif len(dest):
                out[dest] = rows[src]
        return out
