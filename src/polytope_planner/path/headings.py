"""Start and goal headings as linear constraints on the first and last control points.

At the start (the goal is the mirror image: the reversed curve leaving the goal along
``v = -u_f``), with ``v = u = (cos theta, sin theta)`` and three *departure points* ``P_2``,
``P_3``, ``P_4``:

1. the **leg** ``P_2 - P_1 = alpha v``, ``alpha >= alpha_min``: the curve leaves along
   ``theta`` (its end tangent is along ``b_1 - b_0 = P_2 - P_1`` for any knots, so ``alpha``
   is the first leg of the Bézier polygon, a purely geometric length);
2. the **run** ``P_3 - P_2 = gamma v``, ``gamma >= gamma_min = alpha_min``: ``b_0``, ``b_1``,
   ``b_2 = (P_2 + P_3) / 2`` are then on the heading line, so the curvature at the start is 0
   and the curve only bends away as the cube of the distance (``d >= 3``; for ``d = 2`` the
   whole first interval is straight, for ``d = 1`` the first ``alpha + gamma``). With ``P_2``
   alone the optimum turns right after the start, its curvature ``(d - 1) / d * w / alpha^2``
   being set by how far sideways (``w``) the next Bézier point goes;
3. **no turning back** at ``P_3``: ``v . (P_4 - P_3) >= 0`` (the control polygon turns by at
   most 90 degrees there; without it the optimum of a heading that points away from the
   route is a near-cusp: the curve creeps along the heading, stops and reverses, which is a
   turn in place); and, for a heading pointing **away** from the route (more than 90 degrees
   from the shortest path's direction), a **turn** ``n . (P_4 - P_3) >= beta_min`` with ``n``
   the normal of ``v`` toward the route's side (the other side if that has no room), so the
   curve makes a loop of width about ``beta_min`` instead of a cusp (a symmetric convex
   problem would otherwise pick the symmetric, reversing path).

All rows are linear, so the problem stays a convex QP. The departure points are extra control
points of ``S_1`` (``S_q``) in the guarantee methods, and ``P_2 = P_1 + alpha_min v``,
``P_3 = P_2 + gamma_min v``, ``P_4 = P_3 + beta_min n`` keep their algebraic point (paper (25))
feasible: a kept heading never makes them infeasible.
"""

import math
from dataclasses import dataclass, replace
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InvalidParameterError
from ..options import DEFAULT_MARGIN, HEADING_MIN_LENGTH
from ..sequence.funnel import polyline_length
from .corridor import ConvexSet, Corridor, portal_crossings

__all__ = [
    "HEADING_FLOOR",
    "HEADING_ROOM_FRACTION",
    "HEADING_TURN_FRACTION",
    "HEADING_TURN_RATIO",
    "HeadingLeg",
    "active_legs",
    "departure_indices",
    "drop_unplaceable_legs",
    "heading_room",
    "heading_rows",
    "heading_set",
    "plan_heading_legs",
    "set_departure_points",
]

#: shortest heading leg (m) ever used; with less room the heading is dropped
HEADING_FLOOR = 1e-3
#: a leg shortened for lack of room takes at most this fraction of the room ahead
HEADING_ROOM_FRACTION = 0.8
#: the sideways turn of a heading pointing away from the route is requested this many times
#: the leg length (the loop is then about as wide as a U-turn of radius ``length``)
HEADING_TURN_RATIO = 2.0
#: a heading pointing away from the route needs a turn at least this fraction of the
#: requested length wide (a narrower loop is a turn in place), else it is dropped
HEADING_TURN_FRACTION = 0.25
#: ``gamma_min / alpha_min``: the run beyond ``P_2`` is as long as the leg
RUN_RATIO = 1.0
#: a heading along the route takes at most this fraction of the route's length for its leg
#: and run (``P_3``), so that the two ends' straight runs never overshoot each other
ROUTE_FRACTION = 0.4

#: heading rows: ``(support, weights, inequalities [(a, b)], equalities [(a, b)])``
HeadingRow = Tuple[List[int], List[float], list, list]


@dataclass(frozen=True)
class HeadingLeg:
    """The heading constraints of one end (see :func:`plan_heading_legs`).

    Attributes
    ----------
    end : ``"start"`` or ``"goal"``.
    heading : the requested yaw (rad).
    length : ``alpha_min`` (m) of the leg used; None when the heading is dropped.
    requested : the requested length (m).
    room : the room (m) from the end point along the leg to the boundary of the set that
        holds it.
    run : ``gamma_min`` (m), the least further straight run of ``P_3`` beyond ``P_2``.
    away : the heading points away from the route (more than 90 degrees from the direction
        of the corridor's shortest path at that end).
    side : +1 / -1, the turn side (left / right of :attr:`departure`).
    turn : ``beta_min`` (m), the sideways leg of a heading pointing away (0 otherwise).
    reason : None when the requested lengths are used, else why not (shortened or dropped).
    """

    end: str
    heading: float
    length: Optional[float]
    requested: float
    room: float
    run: float = 0.0
    away: bool = False
    side: float = 1.0
    turn: float = 0.0
    reason: Optional[str] = None

    @property
    def kept(self) -> bool:
        """The heading is imposed (not dropped)."""
        return self.length is not None

    @property
    def direction(self) -> np.ndarray:
        """``u = (cos heading, sin heading)``."""
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    @property
    def departure(self) -> np.ndarray:
        """The direction in which the curve leaves this end point: ``u`` at the start,
        ``-u`` at the goal (the reversed curve leaves the goal against the heading)."""
        return self.direction if self.end == "start" else -self.direction

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of :attr:`departure` toward :attr:`side`."""
        v = self.departure
        return self.side * np.array([-v[1], v[0]])


def active_legs(legs: Sequence[Optional[HeadingLeg]]) -> Tuple[bool, ...]:
    """Per end, whether its leg is imposed."""
    return tuple(leg is not None and leg.kept for leg in legs)


# --------------------------------------------------------------------------- room
def heading_set(corridor: Corridor, method: str, end: str) -> ConvexSet:
    """The set whose (tightened) half-spaces hold the heading points ``P_2``, ``P_3``
    (``end = "start"``) or ``P_{n-1}``, ``P_{n-2}`` (``"goal"``): the first / last interval's
    extended polytope ``X_1`` / ``X_q`` for the Bézier methods and when ``q = 1``, the
    control points' polytope ``S_1`` / ``S_q`` for ``bspline_guarantee``."""
    if end not in ("start", "goal"):
        raise InvalidParameterError("end must be 'start' or 'goal', got %r" % (end,))
    k = 0 if end == "start" else corridor.q - 1
    if method == "bspline_guarantee" and corridor.q > 1:
        return corridor.polytopes[k]
    return corridor.extended[k]


def heading_room(S: ConvexSet, point, direction, margin: float = DEFAULT_MARGIN):
    """``(lo, hi)``: the lengths ``alpha >= 0`` with ``point + alpha direction`` inside ``S``
    tightened by ``margin`` form ``[lo, hi]`` (``hi < lo`` when there are none; ``hi`` may be
    inf)."""
    p = np.asarray(point, dtype=float)
    u = np.asarray(direction, dtype=float)
    au = S.A @ u
    slack = S.b - margin - S.A @ p
    lo, hi = 0.0, math.inf
    tiny = 1e-15
    for a, r in zip(au.tolist(), slack.tolist()):
        if a > tiny:
            hi = min(hi, r / a)
        elif a < -tiny:
            lo = max(lo, r / a)
        elif r < 0.0:
            return 0.0, -1.0
    return lo, hi


def _fit(want: float, lo: float, hi: float, floor: float = HEADING_FLOOR) -> Optional[float]:
    """The leg to use: ``want``, or :data:`HEADING_ROOM_FRACTION` of the room ``hi`` when
    that is shorter; None when ``[lo, hi]`` is empty or the leg is below ``floor``."""
    if hi < lo:
        return None
    use = min(want, HEADING_ROOM_FRACTION * hi)
    if use < lo:  # lo > 0 only for an end point on a boundary (round-off)
        use = 0.5 * (lo + hi)
    return use if use >= floor else None


def _route_direction(corridor: Corridor, start, goal, polyline, end: str) -> np.ndarray:
    """Unit direction of the corridor's shortest path leaving ``end`` (toward the goal at the
    start, toward the start at the goal): to the next polyline vertex, else to the first
    (last) portal crossing, else to the other end."""
    here, other = (start, goal) if end == "start" else (goal, start)
    cand = []
    if polyline is not None:
        L = np.asarray(polyline, dtype=float).reshape(-1, 2)
        cand.extend(L[1:] if end == "start" else L[:-1][::-1])
    x = portal_crossings(corridor, None)
    cand.extend(x if end == "start" else x[::-1])
    cand.append(other)
    for c in cand:
        v = np.asarray(c, dtype=float) - here
        nv = float(np.hypot(v[0], v[1]))
        if nv > 1e-9:
            return v / nv
    return np.array([1.0, 0.0])


# --------------------------------------------------------------------------- the legs
def plan_heading_legs(
    corridor: Corridor,
    method: str,
    start,
    goal,
    start_heading: Optional[float] = None,
    goal_heading: Optional[float] = None,
    length=HEADING_MIN_LENGTH,
    margin: float = DEFAULT_MARGIN,
    polyline=None,
) -> Tuple[Optional[HeadingLeg], Optional[HeadingLeg]]:
    """The heading constraints of a problem: ``(start_leg, goal_leg)``, each a
    :class:`HeadingLeg` or None (no heading requested). Pass them to
    :func:`polytope_planner.path.problem.build_problem` (``ProblemSpec.heading_legs``).

    ``alpha_min`` is ``length`` when ``P_3`` fits in its set (:func:`heading_set`, tightened by
    ``margin``) with room to spare, else :data:`HEADING_ROOM_FRACTION` of the room ahead (over
    ``1 + gamma_min / alpha_min``); ``beta_min`` likewise sideways from ``P_3``, requested as
    :data:`HEADING_TURN_RATIO` times ``length``. The heading is dropped (``length`` None, with
    the reason) when ``alpha_min`` would be below :data:`HEADING_FLOOR`, and for a heading
    pointing away when ``alpha_min`` or ``beta_min`` would be below
    :data:`HEADING_TURN_FRACTION` of ``length`` (a narrower loop is a turn in place).
    ``polyline`` (the corridor's shortest path, optional) gives the route's direction at each
    end. ``length`` may be one value or a ``(start, goal)`` pair.

    Raises
    ------
    InvalidParameterError
        A heading that is not finite, or a length that is not positive.
    """
    if np.ndim(length) == 0:
        lengths = (float(length), float(length))
    else:
        lengths = tuple(float(v) for v in length)
    out = []
    for end, heading, point, want in (
        ("start", start_heading, start, lengths[0]),
        ("goal", goal_heading, goal, lengths[1]),
    ):
        if heading is None:
            out.append(None)
            continue
        h = float(heading)
        if not math.isfinite(h):
            raise InvalidParameterError("%s heading must be finite, got %r" % (end, heading))
        if not (want > 0 and math.isfinite(want)):
            raise InvalidParameterError("heading leg length must be > 0, got %r" % (want,))
        route = _route_direction(corridor, start, goal, polyline, end)
        S = heading_set(corridor, method, end)
        # the first (last) transition zone's control points follow the legs: P_3 should not
        # pass its far side, or the curve runs ahead and comes back
        T = None
        if corridor.q > 1:
            T = corridor.transitions[0 if end == "start" else -1]
        leg = _plan_leg(
            S, end, h, np.asarray(point, dtype=float), want, route, margin,
            ROUTE_FRACTION * _route_length(start, goal, polyline), T,
        )  # fmt: skip
        out.append(leg)
    return out[0], out[1]


def _route_length(start, goal, polyline) -> float:
    """Length of the corridor's shortest path (the segment start-goal without one)."""
    P = np.asarray(polyline, dtype=float) if polyline is not None else None
    if P is None or P.ndim != 2 or len(P) < 2:
        P = np.array([start, goal], dtype=float)
    return polyline_length(P)


def _plan_leg(
    S: ConvexSet,
    end: str,
    h: float,
    point: np.ndarray,
    want: float,
    route,
    margin: float,
    reach: float = math.inf,
    zone: Optional[ConvexSet] = None,
) -> HeadingLeg:
    """The :class:`HeadingLeg` of heading ``h`` at ``point`` (``end``), its points in ``S``;
    a heading along the route puts ``P_3`` at most ``reach`` (m) from ``point``, and, where
    the heading's ray crosses ``zone`` (the adjacent transition zone), no farther than
    :data:`HEADING_ROOM_FRACTION` of the way to its far side."""
    v = HeadingLeg(end, h, None, want, 0.0).departure
    if zone is not None:
        z_lo, z_hi = heading_room(zone, point, v, 0.0)
        if z_hi >= z_lo and 0.0 < z_hi < math.inf:
            reach = min(reach, HEADING_ROOM_FRACTION * z_hi)
    away = float(v @ route) < 0.0
    side = 1.0 if float(v[0] * route[1] - v[1] * route[0]) >= 0.0 else -1.0
    lo, hi = heading_room(S, point, v, margin)
    room = max(0.0, hi)
    # a heading pointing away needs a loop: legs of at least turn_floor
    turn_floor = max(HEADING_FLOOR, HEADING_TURN_FRACTION * want)
    floor = turn_floor if away else HEADING_FLOOR
    scale = 1.0 + RUN_RATIO  # P_3 is at (1 + RUN_RATIO) alpha along the heading
    alpha = _fit(want, lo / scale, hi / scale, floor=floor)
    kind = "%s heading %.4g rad" % (end, h)
    where = "after the start" if end == "start" else "before the goal"
    short = None
    if alpha is not None and not away and alpha * scale > reach:
        short = max(floor, reach / scale)
        alpha = min(alpha, short)
    if alpha is None:
        reason = "%s dropped: %.3g m of room %s along it, a leg needs %.3g m%s" % (
            kind, room, where, floor * scale / HEADING_ROOM_FRACTION,
            " (it points away from the route: the curve must loop)" if away else "",
        )  # fmt: skip
        return HeadingLeg(end, h, None, want, room, 0.0, away, side, 0.0, reason)
    notes = []
    if short is not None and alpha < want:
        notes.append(
            "leg %.3g m instead of %.3g m (%.3g m to the far side of the next transition "
            "zone or 40 %% of the route)" % (alpha, want, reach)
        )
    elif alpha < want:
        notes.append(
            "leg %.3g m instead of %.3g m (%.3g m of room %s)" % (alpha, want, room, where)
        )
    run = RUN_RATIO * alpha
    beta = 0.0
    if away:
        turn_want = HEADING_TURN_RATIO * want
        p3 = point + (alpha + run) * v
        fitted = _fit_turn(S, p3, v, side, turn_want, turn_floor, margin)
        if fitted is None:
            ang = math.degrees(math.acos(max(-1.0, min(1.0, float(v @ route)))))
            reason = (
                "%s dropped: it points %.0f degrees away from the route and the polytope "
                "%s has no room to turn (a turn needs %.3g m sideways)"
                % (kind, ang, where, turn_floor / HEADING_ROOM_FRACTION)
            )
            return HeadingLeg(end, h, None, want, room, 0.0, away, side, 0.0, reason)
        side, beta = fitted
        if beta < turn_want:
            notes.append("turn %.3g m instead of %.3g m" % (beta, turn_want))
    reason = "%s: %s" % (kind, "; ".join(notes)) if notes else None
    return HeadingLeg(end, h, alpha, want, room, run, away, side, beta, reason)


def _fit_turn(S, p3, v, side: float, want: float, floor: float, margin: float):
    """``(side, beta_min)`` of the turn from ``p3`` sideways of ``v`` (``side`` first, then the
    other side), or None when neither side has room for ``floor``."""
    for sd in (side, -side):
        nrm = sd * np.array([-v[1], v[0]])
        beta = _fit(want, *heading_room(S, p3, nrm, margin), floor=floor)
        if beta is not None:
            return sd, beta
    return None


# --------------------------------------------------------------------------- rows
def departure_indices(n: int, legs) -> List[Optional[List[Optional[int]]]]:
    """0-based indices of the departure points ``(P_2, P_3, P_4)`` of each imposed leg (the
    mirror ``(P_{n-1}, P_{n-2}, P_{n-3})`` at the goal); a point shared with the other end or
    fixed is None (only ``bezier_min`` can be that short)."""
    want = [[1, 2, 3], [n - 2, n - 3, n - 4]]
    active = active_legs(legs)
    used = set()
    out: List[Optional[List[Optional[int]]]] = [None, None]
    for e in (0, 1):
        if not active[e]:
            continue
        idx: List[Optional[int]] = []
        for i in want[e]:
            ok = 0 < i < n - 1 and i not in used and (e == 1 or not active[1] or i < n - 4)
            idx.append(i if ok and (not idx or idx[-1] is not None) else None)
        used.update(i for i in idx if i is not None)
        out[e] = idx
    return out


def drop_unplaceable_legs(legs, n: int) -> Tuple[Optional[HeadingLeg], ...]:
    """``legs`` with each imposed leg that has no free ``P_2`` among ``n`` control points
    dropped (``bezier_min`` may have too few), its reason saying so."""
    out = list(legs)
    for e, ix in enumerate(departure_indices(n, out)):
        if ix is not None and ix[0] is None:
            out[e] = replace(
                out[e],
                length=None,
                reason="%s heading %.4g rad dropped: too few control points (n = %d)"
                % (out[e].end, out[e].heading, n),
            )
    return tuple(out)


def heading_rows(n: int, P_s, P_f, legs) -> List[HeadingRow]:
    """Rows of the heading legs (map frame), each ``(support, weights, ineq [(a, b)],
    eq [(a, b)])``: the point ``sum weights * P[support]`` satisfies ``a . point <= b``
    (``= b``). Weights summing to 1 make a point, summing to 0 a vector."""
    out: List[HeadingRow] = []
    for leg, idx, anchor in zip(legs, departure_indices(n, legs), (P_s, P_f)):
        if idx is None or idx[0] is None:
            continue
        v = leg.departure
        u = leg.direction
        nrm = np.array([-u[1], u[0]])
        i2, i3, i4 = idx
        # the leg: v . (P_2 - anchor) >= alpha_min, P_2 on the heading line
        out.append(
            ([i2], [1.0], [(-v, -float(v @ anchor) - leg.length)], [(nrm, float(nrm @ anchor))])
        )
        if i3 is None:
            continue
        # the run: v . (P_3 - P_2) >= gamma_min, P_3 on the heading line
        out.append(([i3, i2], [1.0, -1.0], [(-v, -leg.run)], [(nrm, 0.0)]))
        if i4 is None:
            continue
        # no turning back at P_3: v . (P_4 - P_3) >= 0; and the turn of a heading away
        ineq = [(-v, 0.0)]
        if leg.turn > 0:
            ineq.append((-leg.normal, -leg.turn))
        out.append(([i4, i3], [1.0, -1.0], ineq, []))
    return out


def set_departure_points(P: np.ndarray, P_s, P_f, legs) -> None:
    """Put the departure points of ``P`` (``(n, 2)``, map frame, in place) where the legs'
    feasible point has them: ``P_2 = P_s + alpha_min v``, ``P_3 = P_2 + gamma_min v``,
    ``P_4 = P_3 + beta_min n`` (the mirror at the goal)."""
    n = P.shape[0]
    for leg, idx, anchor in zip(legs, departure_indices(n, legs), (P_s, P_f)):
        if idx is None or idx[0] is None:
            continue
        i2, i3, i4 = idx
        P[i2] = anchor + leg.length * leg.departure
        if i3 is not None:
            P[i3] = P[i2] + leg.run * leg.departure
        if i4 is not None:
            P[i4] = P[i3] + leg.turn * leg.normal
