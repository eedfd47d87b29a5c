"""A plan result as plain data: the one mapping behind ``polytope-plan --json`` and the
PlanPath service response.

:func:`plan_result_to_dict` gives a JSON-ready dict (lists, floats, ints, strings, None) of a
polytope map and, optionally, a query on it:

- the map's keys (:func:`polytope_map_to_dict`): ``polytopes`` (vertex lists), ``regions``,
  ``primary_region``, ``safety_offset``, ``map_params``, ``map_timings_ms``, ``map_stats``;
- the query's keys (:func:`query_to_dict`, every one None without a query): the
  :data:`QUERY_KEYS` (among them ``path_options``: every PathOptions field of the query, read
  from its option table), ``status``, ``message`` and ``timings_ms`` (``map`` plus the
  planner's query timings, e.g. ``sequence``, ``optimisation``, ``total``; whatever keys the
  planner reports).

The PlanPath response takes its fields from :func:`query_to_dict` by name (see
:func:`polytope_planner.ros.conversions.dict_to_plan_path_response`): a response field
``<key>`` takes the value of ``<key>``, a field ``<step>_ms`` the timing ``timings_ms[<step>]``.

>>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
>>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [4, 0], [4, 2], [0, 2]])], [])
>>> d = plan_result_to_dict(pm, map_ms=1.5)
>>> d["regions"], d["path"], d["timings_ms"]["map"]
([0], None, 1.5)
"""

import math
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .options import option_table
from .sequence.types import MOVE_GOAL_OTHER_REGION

__all__ = [
    "QUERY_KEYS",
    "QUERY_TIMINGS",
    "plan_result_to_dict",
    "polytope_map_to_dict",
    "query_to_dict",
    "timing_fields",
]


def _list(a):
    return None if a is None else np.asarray(a, dtype=float).tolist()


def _move(move):
    if move is None:
        return None
    return {
        "original": _list(move.original),
        "used": _list(move.used),
        "distance": float(move.distance),
        "reason": move.reason,
    }


def _moved(move):
    """Metres a point was moved (0.0: not moved)."""
    return 0.0 if move is None else float(move.distance)


def _optional_str(value):
    return None if value is None else str(value)


def _finite_or_none(value):
    """A float, None when it is not finite (e.g. no curvature bound)."""
    v = float(value)
    return v if math.isfinite(v) else None


def _number(value):
    """A float, its text when not finite (``"inf"``: JSON has no infinity)."""
    v = float(value)
    return v if math.isfinite(v) else str(v)


def _option_values(options):
    """``{name: value}`` of an options dataclass, from its table (non-finite floats as text)."""
    if options is None:
        return None
    out = {}
    for spec in option_table(type(options)):
        value = getattr(options, spec.name)
        if isinstance(value, float) and not math.isfinite(value):
            value = str(value)
        out[spec.name] = value
    return out


#: ``(key, value of a PlanResult)`` of every query key, in output order
_QUERY_FIELDS: Tuple[Tuple[str, Callable[[Any], Any]], ...] = (
    ("sequence", lambda r: [int(k) for k in r.sequence.indices]),
    ("start_used", lambda r: _list(r.sequence.start)),
    ("goal_used", lambda r: _list(r.sequence.goal)),
    ("start_move", lambda r: _move(r.sequence.start_move)),
    ("goal_move", lambda r: _move(r.sequence.goal_move)),
    ("start_moved", lambda r: _moved(r.sequence.start_move)),
    ("goal_moved", lambda r: _moved(r.sequence.goal_move)),
    (
        "goal_other_region",
        lambda r: (
            r.sequence.goal_move is not None
            and r.sequence.goal_move.reason == MOVE_GOAL_OTHER_REGION
        ),
    ),
    ("corridor_length", lambda r: float(r.sequence.length)),
    ("degree", lambda r: int(r.path.degree)),
    ("method", lambda r: str(r.path.method)),
    ("requested_method", lambda r: str(r.path.requested_method)),
    ("fallback_reason", lambda r: _optional_str(r.path.fallback_reason)),
    ("control_points", lambda r: _list(r.path.control_points)),
    ("bezier_points", lambda r: _list(r.path.bezier_points)),
    ("path", lambda r: _list(r.path.points)),
    ("length", lambda r: float(r.path.length)),
    ("cost", lambda r: float(r.path.cost)),
    ("min_clearance", lambda r: float(r.path.min_clearance)),
    ("solver_status", lambda r: _optional_str(r.path.solver_status)),
    ("start_heading_honoured", lambda r: bool(r.path.start_heading_honoured)),
    ("goal_heading_honoured", lambda r: bool(r.path.goal_heading_honoured)),
    ("heading_reason", lambda r: _optional_str(r.path.heading_reason)),
    ("curvature_limit", lambda r: _finite_or_none(r.path.curvature_limit)),
    ("max_curvature", lambda r: _number(r.path.max_curvature)),
    ("curvature_ok", lambda r: bool(r.path.curvature_ok)),
    ("curvature_reason", lambda r: _optional_str(r.path.curvature_reason)),
    ("max_heading_change", lambda r: _number(r.path.max_heading_change)),
    ("path_timings_ms", lambda r: {k: float(v) for k, v in r.path.timings_ms.items()}),
    ("path_options", lambda r: _option_values(r.path_options)),
)

#: the keys of a query (None when there is none)
QUERY_KEYS = tuple(key for key, _ in _QUERY_FIELDS)

#: the planner's query timings (``PlanResult.timings_ms`` besides ``map``), None without a
#: query (``test_results.py`` checks them against a real result)
QUERY_TIMINGS = ("sequence", "optimisation", "total")


def polytope_map_to_dict(pmap) -> Dict[str, Any]:
    """The map's keys of :func:`plan_result_to_dict`."""
    return {
        "polytopes": [p.vertices.tolist() for p in pmap.polytopes],
        "regions": [int(p.region) for p in pmap.polytopes],
        "primary_region": int(pmap.primary_region),
        "safety_offset": float(pmap.safety_offset),
        "map_params": pmap.params,
        "map_timings_ms": pmap.timings_ms,
        "map_stats": pmap.stats,
    }


def query_to_dict(
    result=None, map_ms: Optional[float] = None, status: int = 0, message: str = "ok"
) -> Dict[str, Any]:
    """The query's keys of :func:`plan_result_to_dict` for a PlanResult (or None: no query).

    ``map_ms``, the time the polytope map took, is ``timings_ms["map"]`` (else the result's).
    """
    out = {key: (None if result is None else get(result)) for key, get in _QUERY_FIELDS}
    if result is None:
        timings = dict.fromkeys(("map",) + QUERY_TIMINGS)
    else:
        timings = {k: float(v) for k, v in result.timings_ms.items()}
    if map_ms is not None:
        timings["map"] = float(map_ms)
    timings = dict(map=timings.pop("map", None), **timings)  # "map" first
    out.update(status=int(status), message=str(message), timings_ms=timings)
    return out


def plan_result_to_dict(
    pmap, result=None, map_ms: Optional[float] = None, status: int = 0, message: str = "ok"
) -> Dict[str, Any]:
    """The whole result as one JSON-ready object: the map's keys and the query's keys."""
    out = polytope_map_to_dict(pmap)
    out.update(query_to_dict(result, map_ms, status, message))
    return out


def timing_fields(timings: Dict[str, Optional[float]]) -> Dict[str, Optional[float]]:
    """``{"<step>_ms": ms}`` of a ``timings_ms`` dict (the PlanPath response's names).

    >>> timing_fields({"map": 2.0, "total": 5.0})
    {'map_ms': 2.0, 'total_ms': 5.0}
    """
    return {"%s_ms" % step: ms for step, ms in timings.items()}
