"""Facade: occupancy grid -> polytope map -> polytope sequence -> certified B-spline path.

:class:`PolytopePlanner` holds one grid, its polytope map and the map's :class:`MapIndex` (all
immutable once built, so several threads may plan on them) and answers
:meth:`PolytopePlanner.plan` queries. Every stage lives in its own folder; this module only
composes them and times them.

>>> from polytope_planner.maps.mapgen import demo_map
>>> planner = PolytopePlanner(demo_map())
>>> result = planner.plan((1.0, 1.0), (8.0, 6.0))  # doctest: +SKIP
"""

import dataclasses
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from .errors import InvalidParameterError, PolytopePlannerError
from .maps.builder import build_polytope_map
from .maps.gridmap import GridMap, load_map_yaml
from .maps.polytope_map import PolytopeMap
from .maps.reuse import reuse_of
from .options import MapBuildOptions, PathOptions, SequenceOptions, from_flat_dict, point
from .path.corridor import ConvexSetCache
from .path.plan import BSplinePath, plan_path
from .sequence import PolytopeSequence, SequenceIndex, find_sequence
from .sequence.search import inherit_tables
from .timing import Stopwatch

__all__ = ["MapIndex", "PlannerConfig", "PlanResult", "PolytopePlanner"]


@dataclass(frozen=True)
class PlannerConfig:
    """All parameters of the pipeline (metres), one options object per stage."""

    map: MapBuildOptions = field(default_factory=MapBuildOptions)
    sequence: SequenceOptions = field(default_factory=SequenceOptions)
    path: PathOptions = field(default_factory=PathOptions)

    @classmethod
    def from_dict(cls, params: Dict) -> "PlannerConfig":
        """Config from a flat dict (e.g. a ROS private namespace or config/*.yaml).

        Each key goes to the stage whose options have a field of that name; unknown keys are
        ignored by this function (the caller decides whether to warn).
        """
        return cls(
            map=from_flat_dict(MapBuildOptions, params)[0],
            sequence=from_flat_dict(SequenceOptions, params)[0],
            path=from_flat_dict(PathOptions, params)[0],
        )


@dataclass(frozen=True)
class PlanResult:
    """A certified path with the sequence it was planned in and the time of each stage."""

    sequence: PolytopeSequence
    path: BSplinePath
    timings_ms: Dict[str, float]
    path_options: Optional[PathOptions] = None

    @property
    def start_used(self) -> np.ndarray:
        return self.sequence.start

    @property
    def goal_used(self) -> np.ndarray:
        return self.sequence.goal


class MapIndex:
    """What the queries need from one polytope map, derived once; the map is never modified.

    Holds the sequence search's index (:class:`~polytope_planner.sequence.SequenceIndex`) and
    the corridor's convex sets (:class:`~polytope_planner.path.corridor.ConvexSetCache`). Like
    the map, it may be shared by several threads, and it does not change once built (the
    convex sets are filled on first use, under a lock). :meth:`updated` makes the index of a
    changed map from this one.
    """

    __slots__ = ("_pmap", "_sequence", "_convex_sets")

    def __init__(self, pmap: PolytopeMap):
        self._pmap = pmap
        self._sequence = SequenceIndex(pmap)
        self._convex_sets = ConvexSetCache(pmap)

    @property
    def pmap(self) -> PolytopeMap:
        return self._pmap

    @property
    def sequence(self) -> SequenceIndex:
        return self._sequence

    @property
    def convex_sets(self) -> ConvexSetCache:
        return self._convex_sets

    def updated(self, update) -> "MapIndex":
        """The index of ``update.polytope_map``, reusing what this index knows of the kept
        polytopes.

        ``update`` is any object with ``polytope_map`` (the new map), ``kept`` (per old
        polytope its new index, -1 if removed or rebuilt; a kept polytope is the same
        Polytope object) and ``changed`` (the new indices of the new or rebuilt polytopes),
        and optionally ``kept_portals`` (per old portal its new index), as
        :mod:`polytope_planner.maps.reuse` describes; an update that keeps indices stable
        (:func:`~polytope_planner.maps.incremental.update_polytope_map`) is the cheap case.
        The result answers every query as ``MapIndex(update.polytope_map)`` would (see
        :meth:`~polytope_planner.sequence.SequenceIndex.updated` and
        :meth:`~polytope_planner.path.corridor.ConvexSetCache.updated`); this index is not
        modified and stays valid for its own map, so a plan in flight may go on with it.

        Raises :class:`~polytope_planner.errors.InvalidParameterError` when ``update`` does
        not fit this index's map.
        """
        reuse = reuse_of(self._pmap, update, self._sequence.polytope_ids)
        index = MapIndex.__new__(MapIndex)
        index._pmap = reuse.pmap
        index._sequence = self._sequence.updated(reuse)
        index._convex_sets = self._convex_sets.updated(reuse)
        return index


class PolytopePlanner:
    """Plans certified B-spline paths on one occupancy grid.

    Parameters
    ----------
    grid : the occupancy grid (kept for the clearance certificate).
    config : pipeline parameters.
    pmap : a polytope map already built for ``grid`` (e.g. loaded from a file or received from
        poly_map_construct); built here when None.
    index : the :class:`MapIndex` of ``pmap`` (built here when None).

    Attributes
    ----------
    map_ms, index_ms : what building (or updating) the polytope map and its index took, ms.
    update : the :class:`~polytope_planner.maps.incremental.MapUpdate` that made this planner's
        map from the previous one (:meth:`updated`), None for a full build.
    """

    def __init__(
        self,
        grid: GridMap,
        config: Optional[PlannerConfig] = None,
        pmap: Optional[PolytopeMap] = None,
        index: Optional[MapIndex] = None,
    ):
        self.grid = grid
        self.config = config or PlannerConfig()
        watch = Stopwatch()
        self.pmap = pmap if pmap is not None else build_polytope_map(grid, self.config.map)
        self.map_ms = watch.lap("map") if pmap is None else 0.0
        if index is not None and index.pmap is not self.pmap:
            raise InvalidParameterError("index is not the index of pmap")
        self.index = index if index is not None else MapIndex(self.pmap)  # no query pays for it
        self.index_ms = watch.lap("index")
        self.update = None

    def updated(self, grid: GridMap, window=None) -> "PolytopePlanner":
        """The planner of ``grid``, a new version of this planner's grid (same size, origin
        and resolution) that differs from it only in ``window`` (``(row0, col0, rows, cols)``
        cells; None: wherever the obstacle masks differ).

        The polytope map is updated around the change only
        (:func:`~polytope_planner.maps.incremental.update_polytope_map`, which falls back to a
        full build when it must) and the index reuses what it knows of the kept polytopes
        (:meth:`MapIndex.updated`), as does the corridor search's table of the polytopes its
        searches have walked (:func:`~polytope_planner.sequence.search.inherit_tables`). This
        planner, its map and its index are not modified: a plan in flight on them goes on
        unaffected.
        """
        from .maps.incremental import update_polytope_map

        watch = Stopwatch()
        arrays = self.update.arrays if self.update is not None else None
        update = update_polytope_map(
            self.pmap, self.grid, grid, self.config.map, window=window, arrays=arrays
        )
        map_ms = watch.lap("map")
        index = None
        if not update.full_rebuild:
            try:
                index = self.index.updated(update)
            except InvalidParameterError:  # an update the index cannot reuse: index it afresh
                index = None
        if index is not None:  # the search's per-polytope tables of the untouched polytopes
            inherit_tables(self.index.sequence.mesh, index.sequence.mesh, update.kept)
        planner = PolytopePlanner(grid, self.config, pmap=update.polytope_map, index=index)
        planner.map_ms, planner.index_ms = map_ms, watch.lap("index") + planner.index_ms
        planner.update = update
        return planner

    @classmethod
    def from_yaml(cls, path: str, config: Optional[PlannerConfig] = None) -> "PolytopePlanner":
        config = config or PlannerConfig()
        return cls(load_map_yaml(path, unknown_as_obstacle=config.map.unknown_as_obstacle), config)

    def warm_up(self) -> float:
        """Solve one small problem so that the first real query does not pay for the solver's
        start-up (library loading, first factorisation). Returns the time it took, ms.

        Uses two neighbouring polytopes of the primary region; does nothing on a map without
        one. Never raises a PolytopePlannerError.
        """
        watch = Stopwatch()
        for portal in self.pmap.portals:
            a, b = self.pmap.polytopes[portal.i], self.pmap.polytopes[portal.j]
            if a.region == b.region == self.pmap.primary_region:
                try:
                    self.plan(a.centroid, b.centroid)
                except PolytopePlannerError:
                    continue
                break
        return watch.elapsed()

    def plan(
        self,
        start,
        goal,
        path_options: Optional[PathOptions] = None,
        sequence_options: Optional[SequenceOptions] = None,
        **overrides,
    ):
        """Plan from ``start`` to ``goal`` ((x, y) in metres, map frame).

        ``path_options`` / ``sequence_options`` replace the configured ones; keyword
        ``overrides`` replace single fields of the path options (for example ``degree=4``).
        Returns a :class:`PlanResult`; raises a
        :class:`~polytope_planner.errors.PolytopePlannerError` subclass on failure.
        """
        watch = Stopwatch()
        start = point(start, "start")
        goal = point(goal, "goal")
        options = path_options or self.config.path
        if overrides:
            options = dataclasses.replace(options, **overrides)
        seq = find_sequence(
            self.pmap,
            start,
            goal,
            sequence_options or self.config.sequence,
            index=self.index.sequence,
        )
        watch.lap("sequence")
        path = plan_path(self.pmap, seq, self.grid, options, sets=self.index.convex_sets)
        watch.lap("optimisation")
        timings = {"map": self.map_ms}
        timings.update(watch.timings())
        return PlanResult(sequence=seq, path=path, timings_ms=timings, path_options=options)
