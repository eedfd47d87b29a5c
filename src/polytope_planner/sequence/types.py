"""The results of the sequence stage: the corridor and the moves of its end points."""

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from ..maps.polytope_map import Portal

__all__ = [
    "MOVE_GOAL_OTHER_REGION",
    "MOVE_GOAL_OUTSIDE",
    "MOVE_START_OUTSIDE",
    "PointMove",
    "PolytopeSequence",
]

#: :attr:`PointMove.reason` of a start outside every polytope
MOVE_START_OUTSIDE = "start outside every polytope (in an obstacle or its safety margin)"
#: :attr:`PointMove.reason` of a goal outside every polytope
MOVE_GOAL_OUTSIDE = "goal outside every polytope (outside the map, in an obstacle or its margin)"
#: :attr:`PointMove.reason` of a goal in a region not connected to the start
MOVE_GOAL_OTHER_REGION = "goal in a region not connected to the start"


@dataclass(frozen=True)
class PointMove:
    """A start or goal that had to be moved to reach a polytope.

    Attributes
    ----------
    original : (2,) the point as given.
    used : (2,) the point actually used, strictly inside a polytope.
    distance : metres between the two.
    reason : why it was moved (one of the ``MOVE_*`` constants of this module).
    """

    original: np.ndarray
    used: np.ndarray
    distance: float
    reason: str


@dataclass(frozen=True)
class PolytopeSequence:
    """The polytopes S_1..S_q to plan in, with the corridor's shortest polyline.

    Attributes
    ----------
    indices : S_1..S_q, indices into ``pmap.polytopes``; start in S_1, goal in S_q.
    portals : the q-1 :class:`~polytope_planner.maps.polytope_map.Portal` objects between
        consecutive polytopes (``portals[k]`` joins ``indices[k]`` and ``indices[k + 1]``; use
        ``Portal.edge_of(indices[k])`` for the edge of S_k that holds it).
    start, goal : (2,) the points actually used.
    start_move, goal_move : the :class:`PointMove` of a moved point, else None.
    polyline : (k, 2) shortest polyline from start to goal inside the corridor.
    length : its length (m).
    timings_ms : wall time of each step in milliseconds: ``index`` (building the per-map
        index when none was given, else about 0), ``locate``, ``search``, ``funnel`` and
        ``total``.
    portal_indices : indices of ``portals`` into ``pmap.portals``.
    portal_sides : per portal, ``(left, right)`` end points as seen travelling from S_k
        to S_{k+1}.
    rule : the rule that chose the corridor.
    stats : search figures (``expanded`` / ``generated`` nodes; ``search_length`` and
        ``search_gap`` for the shortest rule, ``midpoint_length`` for the midpoint rule;
        ``fallback`` and ``fallback_stats`` when the exact search fell back to the midpoint
        rule).
    """

    indices: Tuple[int, ...]
    portals: Tuple[Portal, ...]
    start: np.ndarray
    goal: np.ndarray
    start_move: Optional[PointMove]
    goal_move: Optional[PointMove]
    polyline: np.ndarray
    length: float
    timings_ms: Dict[str, float] = field(default_factory=dict)
    portal_indices: Tuple[int, ...] = ()
    portal_sides: Tuple[Tuple[np.ndarray, np.ndarray], ...] = ()
    rule: str = "shortest"
    stats: Dict = field(default_factory=dict)

    @property
    def q(self) -> int:
        """Number of polytopes in the sequence."""
        return len(self.indices)
