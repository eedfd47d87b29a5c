"""The per-map index of the sequence stage: an explicit object built from a polytope map.

In the manner of shapely's ``prep()``: :class:`SequenceIndex` (or :func:`prepare`) returns a
new object and never modifies the map. Whoever plans on a map many times builds the index
once and passes it to every :func:`~polytope_planner.sequence.find_sequence` call. When the
map changes in a small window, :meth:`SequenceIndex.updated` makes the index of the new map
from the old index, which stays valid for its own map.
"""

from typing import Optional

import numpy as np

from ..errors import InvalidParameterError
from ..maps.polytope_map import PolytopeMap
from ..maps.reuse import reuse_of
from .locate import PointLocator
from .mesh import NavigationMesh, PortalArrays

__all__ = ["SequenceIndex", "index_for", "prepare"]


class SequenceIndex:
    """Everything the sequence queries need from one polytope map, built once.

    Building it costs one pass over the map's polytopes and portals to stack them into
    arrays, then whole-array operations (the point-location arrays and the navigation mesh):
    several queries' worth of time; a query given the index does no per-map work. The index
    never modifies the map and does not change after construction, so several threads may
    query with one index.

    Parameters
    ----------
    pmap : PolytopeMap
        The map (may be empty). The index keeps a reference to it and serves that map
        only, as long as its ``polytopes`` and ``portals`` lists are not replaced or resized
        (:meth:`is_for`).

    Attributes
    ----------
    pmap : PolytopeMap
        The map the index was built from.
    locator : :class:`~polytope_planner.sequence.locate.PointLocator`
        Point location: bounding boxes, stacked half-spaces, boundary edges, components.
    mesh : :class:`~polytope_planner.sequence.mesh.NavigationMesh`
        The sub-edges, corners and portal adjacency the corridor search walks.
    components : (n,) int array
        Per polytope, the label of the set of polytopes joined to it through portals.

    Examples
    --------
    >>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
    >>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])], [])
    >>> index = SequenceIndex(pm)
    >>> index.is_for(pm), index.components.tolist()
    (True, [0])
    """

    __slots__ = ("_pmap", "_polytopes", "_portals", "_sizes", "_locator", "_mesh", "_ids")

    def __init__(self, pmap: PolytopeMap):
        portals = PortalArrays.of(pmap.portals)
        locator = PointLocator.build(pmap, portals)
        self._set(pmap, locator, NavigationMesh.from_locator(locator, portals))

    def _set(
        self, pmap: PolytopeMap, locator: PointLocator, mesh: NavigationMesh, ids=(None, None)
    ) -> None:
        self._pmap = pmap
        self._polytopes = pmap.polytopes
        self._portals = pmap.portals
        self._sizes = (len(pmap.polytopes), len(pmap.portals))
        self._locator = locator
        self._mesh = mesh
        # the object ids of the polytope and portal lists, when an update read them (the
        # lists hold the objects as long as the map does: the ids stay theirs)
        self._ids = ids

    @property
    def polytope_ids(self) -> Optional[np.ndarray]:
        """:func:`~polytope_planner.maps.reuse.object_ids` of the map's polytopes if this
        index was made by :meth:`updated` (which read them), else None; what
        :func:`~polytope_planner.maps.reuse.reuse_of` takes as ``old_ids``."""
        return self._ids[0]

    def updated(self, update) -> "SequenceIndex":
        """The index of ``update.polytope_map``, made from this one.

        ``update`` has the attributes ``polytope_map``, ``kept`` and ``changed`` (see
        :mod:`polytope_planner.maps.reuse`; a :class:`~polytope_planner.maps.reuse.Reuse`
        of this index's map is accepted as well). The kept polytopes' stacked rows, boxes
        and centres are copied from this index and only the changed polytopes are read;
        with ``kept_portals`` (an update with stable indices, as
        :func:`~polytope_planner.maps.incremental.update_polytope_map` makes) the portals
        that are the old objects are copied too
        (:meth:`~polytope_planner.sequence.mesh.PortalArrays.updated`), the sub-edges of
        the polytopes next to no change are sliced from this index's tuples and the shared
        vertex ids kept, their twins, exits and portal lists too (computed for the polytopes
        next to a change only); components and corners are recomputed over the new map's
        arrays. The ids of the map's lists that an update reads are kept for the next one
        (:attr:`polytope_ids`), so each update reads its new lists only. The result holds the same
        values as ``SequenceIndex(new map)`` (the vertex ids up to relabelling). This index
        is not modified and stays valid for its own map (a query in flight may go on using
        it).

        Raises :class:`~polytope_planner.errors.InvalidParameterError` for an update that
        does not fit this index's map (:func:`~polytope_planner.maps.reuse.reuse_of`).
        """
        reuse = reuse_of(self._pmap, update, self._ids[0])
        portal_ids = None
        if reuse.kept_portals is not None:
            portals, source, portal_ids = self._mesh.portal_arrays.updated_ids(
                self._pmap.portals,
                reuse.pmap.portals,
                reuse.kept_portals,
                self._ids[1],
                getattr(reuse, "fresh_portals", None),
            )
        else:
            portals, source = PortalArrays.of(reuse.pmap.portals), None
        locator = self._locator.updated(reuse, portals)
        mesh = self._mesh.updated(reuse, locator, portals, source)
        index = SequenceIndex.__new__(SequenceIndex)
        index._set(reuse.pmap, locator, mesh, (reuse.poly_ids, portal_ids))
        return index

    @property
    def pmap(self) -> PolytopeMap:
        return self._pmap

    @property
    def locator(self) -> PointLocator:
        return self._locator

    @property
    def mesh(self) -> NavigationMesh:
        return self._mesh

    @property
    def components(self) -> np.ndarray:
        return self._locator.components

    def is_for(self, pmap: PolytopeMap) -> bool:
        """Whether this index was built from ``pmap``, whose polytope and portal lists are
        still the ones (same objects, same lengths) it was built from."""
        return (
            pmap is self._pmap
            and pmap.polytopes is self._polytopes
            and pmap.portals is self._portals
            and (len(pmap.polytopes), len(pmap.portals)) == self._sizes
        )

    def __repr__(self) -> str:
        return "SequenceIndex(%d polytopes, %d portals, %d mesh vertices)" % (
            self._sizes[0],
            self._sizes[1],
            self._mesh.n_vertices,
        )


def prepare(pmap: PolytopeMap) -> SequenceIndex:
    """A new :class:`SequenceIndex` of ``pmap`` (shapely ``prep()`` style; the map is not
    modified). Equivalent to ``SequenceIndex(pmap)``."""
    return SequenceIndex(pmap)


def index_for(pmap: PolytopeMap, index: Optional[SequenceIndex]) -> SequenceIndex:
    """``index`` after checking that it serves ``pmap``; a new index when it is None.

    Raises :class:`~polytope_planner.errors.InvalidParameterError` for an object that is not
    a :class:`SequenceIndex` or an index of another map (or of this map before its polytope
    or portal list was replaced).
    """
    if index is None:
        return SequenceIndex(pmap)
    if not isinstance(index, SequenceIndex):
        raise InvalidParameterError("index must be a SequenceIndex, got %s" % type(index).__name__)
    if not index.is_for(pmap):
        raise InvalidParameterError(
            "index was built from another polytope map (or before this map's polytopes or "
            "portals were replaced); build SequenceIndex(pmap) for this map"
        )
    return index
