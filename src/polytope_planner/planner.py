"""Facade: occupancy grid -> polytope map -> polytope sequence -> certified B-spline path.

:class:`PolytopePlanner` holds one grid and its polytope map (immutable once built, so several
threads may plan on it) and answers :meth:`PolytopePlanner.plan` queries. Every stage lives in
its own module; this one only composes them and times them.

>>> from polytope_planner.maps.mapgen import demo_map
>>> planner = PolytopePlanner(demo_map())
>>> result = planner.plan((1.0, 1.0), (8.0, 6.0))  # doctest: +SKIP
"""

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

from .errors import InvalidPointError, PolytopePlannerError
from .maps.builder import MapBuildOptions, build_polytope_map
from .maps.gridmap import GridMap, load_map_yaml
from .maps.polytope_map import PolytopeMap
from .path.plan import BSplinePath, PathOptions, plan_path
from .sequence import PolytopeSequence, SequenceOptions, find_sequence, prepare

__all__ = ["PlannerConfig", "PlanResult", "PolytopePlanner", "as_point"]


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
        parts = {}
        for name, klass in (("map", MapBuildOptions), ("sequence", SequenceOptions)):
            names = {f.name for f in dataclasses.fields(klass)}
            parts[name] = klass(**{k: v for k, v in params.items() if k in names})
        names = {f.name for f in dataclasses.fields(PathOptions)}
        parts["path"] = PathOptions(**{k: v for k, v in params.items() if k in names})
        return cls(**parts)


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


def as_point(p, name="point") -> np.ndarray:
    """A finite (2,) float array from any 2-sequence; raises InvalidPointError otherwise."""
    try:
        a = np.asarray(p, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidPointError("%s %r is not a 2D point" % (name, p)) from exc
    if a.shape != (2,):
        raise InvalidPointError("%s %r is not a 2D point" % (name, p))
    if not np.all(np.isfinite(a)):
        raise InvalidPointError("%s %s is not finite" % (name, a.tolist()))
    return a


class PolytopePlanner:
    """Plans certified B-spline paths on one occupancy grid.

    Parameters
    ----------
    grid : the occupancy grid (kept for the clearance certificate).
    config : pipeline parameters.
    pmap : a polytope map already built for ``grid`` (e.g. loaded from a file or received from
        poly_map_construct); built here when None.
    """

    def __init__(
        self,
        grid: GridMap,
        config: Optional[PlannerConfig] = None,
        pmap: Optional[PolytopeMap] = None,
    ):
        self.grid = grid
        self.config = config or PlannerConfig()
        t0 = time.perf_counter()
        self.pmap = pmap if pmap is not None else build_polytope_map(grid, self.config.map)
        self.map_ms = (time.perf_counter() - t0) * 1e3 if pmap is None else 0.0
        t1 = time.perf_counter()
        prepare(self.pmap)  # the per-map query index, so that no query pays for it
        self.index_ms = (time.perf_counter() - t1) * 1e3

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
        t0 = time.perf_counter()
        for portal in self.pmap.portals:
            a, b = self.pmap.polytopes[portal.i], self.pmap.polytopes[portal.j]
            if a.region == b.region == self.pmap.primary_region:
                try:
                    self.plan(a.centroid, b.centroid)
                except PolytopePlannerError:
                    continue
                break
        return (time.perf_counter() - t0) * 1e3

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
        t0 = time.perf_counter()
        start = as_point(start, "start")
        goal = as_point(goal, "goal")
        options = path_options or self.config.path
        if overrides:
            options = dataclasses.replace(options, **overrides)
        seq = find_sequence(self.pmap, start, goal, sequence_options or self.config.sequence)
        t1 = time.perf_counter()
        path = plan_path(self.pmap, seq, self.grid, options)
        t2 = time.perf_counter()
        timings = {
            "map": self.map_ms,
            "sequence": (t1 - t0) * 1e3,
            "optimisation": (t2 - t1) * 1e3,
            "total": (t2 - t0) * 1e3,
        }
        return PlanResult(sequence=seq, path=path, timings_ms=timings, path_options=options)
