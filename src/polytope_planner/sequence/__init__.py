"""Polytope sequence: which connected polytopes S_1..S_q to plan in.

Given a :class:`~polytope_planner.maps.polytope_map.PolytopeMap`, a start and a goal (metres,
map frame), :func:`find_sequence` returns a :class:`PolytopeSequence`: the polytope indices
S_1..S_q, the portals (shared segments) between consecutive polytopes, the points actually
used and the shortest collision-free polyline through the corridor with its length
(Nguyen et al., *Navigation with polytopes and B-spline path planner*, Section V-B).

The query runs as named steps, one module each:

``index`` (:mod:`.index`)
    The per-map :class:`SequenceIndex`, given by the caller or built for this call.
``locate`` (:mod:`.locate`)
    Point location of the start and goal (Remark 3 of the paper); a point outside every
    polytope is moved onto the map and the move reported as a :class:`PointMove`.
``search`` (:mod:`.search`)
    The corridor: by default (``rule="shortest"``) the one holding the globally shortest
    collision-free path of the region, found by an exact any-angle search over the portals
    (cf. Polyanya, Cui et al. 2017); ``rule="midpoint"`` takes the route whose polyline
    through the portal midpoints is shortest, for comparison.
``funnel`` (:mod:`.funnel`)
    The shortest polyline inside that corridor (the funnel algorithm). For the shortest
    rule its length equals the search's (the difference is ``stats["search_gap"]``).

>>> from polytope_planner.maps.polytope_map import Polytope, Portal, PolytopeMap
>>> import numpy as np
>>> sq = lambda x: Polytope.from_vertices([[x, 0], [x + 1, 0], [x + 1, 1], [x, 1]])
>>> pm = PolytopeMap([sq(0), sq(1)], [Portal(0, 1, np.array([1., 0.]), np.array([1., 1.]), 1, 3)])
>>> index = SequenceIndex(pm)
>>> seq = find_sequence(pm, (0.5, 0.5), (1.5, 0.5), index=index)
>>> seq.indices, round(seq.length, 6)
((0, 1), 1.0)
"""

from typing import Dict, Optional

from ..errors import EmptyMapError, InvalidParameterError
from ..maps.polytope_map import PolytopeMap
from ..options import SequenceOptions
from ..options import point as valid_point
from ..timing import Stopwatch
from .funnel import corridor_shortest_path, funnel, oriented_portals, polyline_length
from .index import SequenceIndex, index_for, prepare
from .locate import PointLocator, locate_endpoints
from .search import SearchResult, search_corridor
from .types import (
    MOVE_GOAL_OTHER_REGION,
    MOVE_GOAL_OUTSIDE,
    MOVE_START_OUTSIDE,
    PointMove,
    PolytopeSequence,
)

__all__ = [
    "MOVE_GOAL_OTHER_REGION",
    "MOVE_GOAL_OUTSIDE",
    "MOVE_START_OUTSIDE",
    "PointMove",
    "PolytopeSequence",
    "SequenceIndex",
    "SequenceOptions",
    "corridor_shortest_path",
    "find_sequence",
    "find_suitable_zone",
    "funnel",
    "locate_point",
    "oriented_portals",
    "prepare",
]


def find_sequence(
    pmap: PolytopeMap,
    start,
    goal,
    options: Optional[SequenceOptions] = None,
    index: Optional[SequenceIndex] = None,
) -> PolytopeSequence:
    """The sequence of connected polytopes S_1..S_q from ``start`` to ``goal``.

    Parameters
    ----------
    pmap : PolytopeMap
        The polytope map (not modified).
    start, goal : (2,) array_like
        Finite points (m, map frame).
    options : SequenceOptions, optional
        The rule and the point-location and move settings; the defaults when None.
    index : SequenceIndex, optional
        The index of ``pmap``. When None, one is built for this call, which costs a pass
        over every polytope, vertex and portal of the map, usually far more than the query
        itself: build ``SequenceIndex(pmap)`` once when planning more than once on a map.

    Returns
    -------
    PolytopeSequence
        S_1 holds the start and S_q the goal actually used; ``timings_ms`` has the steps
        ``index``, ``locate``, ``search``, ``funnel`` and ``total``.

    Raises
    ------
    InvalidPointError
        ``start`` or ``goal`` is not a finite 2D point.
    EmptyMapError
        The map has no polytope.
    PointTooFarError
        A point would move more than ``options.max_move``.
    GoalUnreachableError
        The goal is in a region not connected to the start and
        ``options.goal_other_region == "error"``.
    InvalidParameterError
        ``options`` is not a SequenceOptions, or ``index`` not an index of ``pmap``.
    """
    watch = Stopwatch()
    options = _checked_options(options)
    # copies: the result owns its points
    start = valid_point(start, "start").copy()
    goal = valid_point(goal, "goal").copy()
    if not pmap.polytopes:
        raise EmptyMapError("the polytope map has no polytope")
    index = index_for(pmap, index)
    watch.lap("index")

    ends = locate_endpoints(index.locator, start, goal, options)
    watch.lap("locate")

    found = search_corridor(
        index.mesh, ends.start, ends.goal, ends.start_polys, ends.goal_polys, options.rule
    )
    watch.lap("search")

    indices = tuple(int(k) for k, _ in found.chain)
    portal_ids = tuple(int(p) for _, p in found.chain[1:])
    sides = oriented_portals(pmap, indices, portal_ids)
    polyline = funnel(ends.start, ends.goal, sides)
    length = polyline_length(polyline)
    watch.lap("funnel")

    return PolytopeSequence(
        indices=indices,
        portals=tuple(pmap.portals[p] for p in portal_ids),
        start=ends.start,
        goal=ends.goal,
        start_move=ends.start_move,
        goal_move=ends.goal_move,
        polyline=polyline,
        length=length,
        timings_ms=watch.timings(),
        portal_indices=portal_ids,
        portal_sides=tuple(sides),
        rule=options.rule,
        stats=_search_stats(found, length, options.rule),
    )


def locate_point(
    pmap: PolytopeMap,
    point,
    tol: float = 1e-9,
    region: Optional[int] = None,
    index: Optional[SequenceIndex] = None,
) -> Optional[int]:
    """Index of the polytope that contains ``point`` (within ``tol`` metres), else None.

    A point on an edge shared by several polytopes belongs to all of them; the one it is
    deepest in is returned (ties: the lowest index). ``region`` restricts the search to the
    polytopes of that region id. ``index``, the :class:`SequenceIndex` of ``pmap``, saves
    building the point-location arrays (one pass over the map's vertices) for this call.
    Raises :class:`~polytope_planner.errors.InvalidPointError` for a non-finite or non-2D
    point. An empty map gives None. ``find_suitable_zone`` is the same function.

    >>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
    >>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])], [])
    >>> locate_point(pm, (0.5, 0.5)), locate_point(pm, (2.0, 0.5))
    (0, None)
    """
    p = valid_point(point, "point")
    if not pmap.polytopes:
        return None
    locator = PointLocator.build(pmap) if index is None else index_for(pmap, index).locator
    return locator.locate(p, tol, region)


#: the former name of :func:`locate_point` (the same function)
find_suitable_zone = locate_point


def _checked_options(options) -> SequenceOptions:
    if options is None:
        return SequenceOptions()
    if not isinstance(options, SequenceOptions):
        raise InvalidParameterError(
            "options must be a SequenceOptions, got %s" % type(options).__name__
        )
    return options


def _search_stats(found: SearchResult, length: float, rule: str) -> Dict:
    """The search's figures plus the length it found: ``midpoint_length`` (midpoint rule), or
    ``search_length`` and ``search_gap`` (funnel length minus search length)."""
    stats = dict(found.stats)
    if rule == "midpoint":
        stats["midpoint_length"] = float(found.cost)
    else:
        stats["search_length"] = float(found.cost)
        stats["search_gap"] = float(length - found.cost)
    return stats
