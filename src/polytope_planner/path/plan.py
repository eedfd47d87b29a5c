"""Third pipeline stage: a certified minimal-length B-spline path through a polytope sequence.

:func:`plan_path` takes the polytope map, a sequence (a
:class:`polytope_planner.sequence.PolytopeSequence` or any object with ``indices``,
``portals``, ``start``, ``goal`` and optionally ``polyline``), an optional grid for the
clearance certificate, :class:`~polytope_planner.options.PathOptions` and the map's
:class:`~polytope_planner.path.corridor.ConvexSetCache`, and returns a :class:`BSplinePath`
(paper Section V-C).

The policy (:func:`attempt_order`): the requested method with the requested headings; then,
for ``bezier_min`` (fewest control points, possibly infeasible), ``bezier_guarantee`` (paper
Prop. 1, always feasible); then, when headings were requested, the last method without them.
Every attempt but the last gets half of the remaining time. The first attempt whose solution
passes :func:`~polytope_planner.path.certificate.certify_path` gives the path; if none does
(the time limit), the path is a feasible point of the guarantee problem (``method =
"algebraic"``): the one along the corridor's shortest polyline (:func:`_route_point`), else
the algebraic feasible point (25); if both fail the certificate,
:class:`~polytope_planner.errors.CertificateError` is raised. The path's ``record``
(:class:`~polytope_planner.path.fallback.FallbackRecord`) lists the attempts and their
outcomes; ``fallback_reason`` and ``heading_reason`` are its words. With ``q = 1`` (start and
goal in one polytope) the path is the straight segment.

Curvature (``PathOptions.max_curvature``, by default ``1 / safety_offset``): the certificate
computes every path's maximum curvature (a certified upper bound). When the path found above
does not meet the bound (degree >= 2, not the algebraic point), :meth:`_Run.bound_curvature`
tries, until one meets it:

1. a *repair* (:meth:`_Run._repair`): the curvature rows of
   :mod:`polytope_planner.path.curvature`, made from the path, on the intervals above the
   bound and :data:`REPAIR_WINDOW` intervals each side, every other control point held where
   it is (a small problem); if it fails, the same in :data:`HOMOTOPY_STEPS` steps of bounds
   decreasing geometrically from the path's curvature to the bound, each step made from the
   last one's path (its turns widen gradually; a step that fails is split in two, at most
   :data:`HOMOTOPY_SPLITS` times); a repair is then moved back toward the path it repaired
   as far as the bound allows (:meth:`_Run._relax`: the rows are sufficient conditions, so a
   repair alone turns more tightly than it must);
2. the problem again with intervals graded by length
   (:func:`~polytope_planner.path.layout.extra_points_graded`: short ones toward a polytope the
   corridor crosses briefly, so that the curve can slow down into it; skipped for
   ``bezier_min``), then its repair as in 1.

After the first repair, the attempts go on only while the query has taken less than
``1 + PathOptions.curvature_budget`` times as long as it had when the bound was first checked
(default 3; they rarely succeed and each costs several first solves). The first path that
meets the bound (and, for a turning radius up to the safety offset, is at most
:data:`CURVATURE_DETOUR` longer than the corridor's shortest polyline) is returned, certified
against it; when none does, the certified path of least curvature among the first path and
those not longer, with ``curvature_ok`` False and ``curvature_reason`` saying what was tried
(a dropped bound never drops a heading or changes the method: those fall-backs come first).
No cusps: a path with a near-reversal (more than :data:`REVERSAL`, 90 degrees, of heading
change within 0.05 m: the robot must stop and turn in place) gives way to a certified
attempt without one that is at most :data:`REVERSAL_DETOUR` longer than the corridor's
shortest polyline, whatever their curvatures (:meth:`_Run._consider`), and gets the attempt
with graded intervals even when the budget is spent; a near-reversal that stays is in
``curvature_reason``, with where it is (at a heading's departure points when there).
A path without rows that meets the bound is the optimum of the bounded problem (a bound only
removes paths); a repair is a certified feasible path of it. The curvature attempts share the
time left like the attempts above. They are solved by ``PathOptions.curvature_solver``
(default ``piqp``: on the repair problems of the flagged pairs of nav2_depot and
aws_bookstore, 69 problems, PIQP and the own ``ipm`` solved the same ones, PIQP in a third of
the time, 6 / 11 ms median per solved / failed problem against 17 / 35 ms: most failures are
infeasible rows, which PIQP detects early, and the budget then leaves room for the later
attempts; IPOPT's per-iteration cost, mostly MUMPS, dominates these small problems).

Headings (``PathOptions.start_heading`` / ``goal_heading``) are linear constraints on extra
departure control points (:mod:`polytope_planner.path.headings`): the curve leaves along the
start heading and arrives along the goal heading, with a straight run of about
``heading_min_length`` and, for a heading pointing away from the route, a loop instead of a
cusp. A guarantee method keeps a known feasible point with them, so a heading is dropped only
when its polytope has no room for it, or when its problem was not solved; the certificate
checks that the end tangents match the honoured headings (1e-6 rad).

>>> from polytope_planner.maps.polytope_map import Polytope, PolytopeMap
>>> pm = PolytopeMap([Polytope.from_vertices([[0, 0], [4, 0], [4, 2], [0, 2]])], [])
>>> class Seq:  # any object with these attributes works as a sequence
...     indices, portals = (0,), ()
...     start, goal, polyline = np.array([0.5, 1.0]), np.array([3.5, 1.0]), None
>>> path = plan_path(pm, Seq(), options=PathOptions(degree=2))
>>> round(path.length, 9), path.method
(3.0, 'bezier_guarantee')
"""

import math
import time
from dataclasses import dataclass, field, replace
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from ..errors import CertificateError, InvalidParameterError, InvalidPointError
from ..options import INTERVALS, METHODS, SOLVERS, PathOptions, point
from ..sequence.funnel import polyline_length
from ..timing import Stopwatch
from .bspline import bezier_arc_length, clamped_uniform_knots
from .certificate import (
    CLEARANCE_TOL,
    CURVATURE_TOL,
    Certificate,
    certify_path,
    interval_curvature,
)
from .corridor import ConvexSetCache, Corridor, build_corridor, portal_crossings
from .curvature import CurvatureReference, reference_from_solution, resolve_max_curvature
from .fallback import (
    ALGEBRAIC,
    CERTIFICATE_FAILED,
    CERTIFIED,
    CURVATURE_ROWS,
    GRADED,
    INFEASIBLE,
    LEGS_LOST,
    NO_TIME,
    SOLVER_FAILED,
    Attempt,
    FallbackRecord,
    HeadingOutcome,
)
from .headings import HeadingLeg, active_legs, plan_heading_legs, set_departure_points
from .layout import extra_points_by_length, extra_points_graded
from .problem import PathProblem, ProblemSpec, algebraic_control_points, build_problem
from .sampling import HEADING_CHANGE_WINDOW, max_heading_change, sample_path
from .solvers import resolve_solver, solve_problem

__all__ = [
    "INTERVALS",
    "METHODS",
    "SOLVERS",
    "STEPS",
    "BSplinePath",
    "PathOptions",
    "attempt_order",
    "path_poses",
    "plan_path",
]

#: keys of :attr:`BSplinePath.timings_ms` (ms): the steps of :func:`plan_path` and the total
STEPS = ("corridor", "build", "solve", "certificate", "sampling", "total")
#: a curvature repair frees the control points of the intervals above the bound and of this
#: many intervals each side of them
REPAIR_WINDOW = 10
#: a failed repair is tried again in this many steps of decreasing bounds
HOMOTOPY_STEPS = 3
#: a homotopy step that fails is split in two (geometric mean of the bounds) up to this many
#: times per repair
HOMOTOPY_SPLITS = 2
#: bisection steps of :meth:`_Run._relax` (a repair moved back toward the path it repaired)
RELAX_STEPS = 6
#: :meth:`_Run._relax` aims this fraction below the bound with the sampled curvature (room
#: for the certified bound, which may lie above the samples)
RELAX_MARGIN = 1e-2
#: :meth:`_Run._relax` leaves a repair whose curvature is within this fraction of the bound
#: (what is left to gain in length is then a few 1e-5; the bisection costs a few ms)
RELAX_SKIP = 0.05
#: a curvature attempt's path is used only if at most this much longer than the corridor's
#: shortest polyline (within 0.5 % of the exact optimum on the shared maps), when the turning
#: radius is at most the safety offset (:meth:`_Run._short`): graded intervals met the bound
#: on nav2_depot by crossing a fan of thin polytopes far from its apex, 1.16 times the
#: optimum where the path without the bound was 1.02
CURVATURE_DETOUR = 0.04
#: the intervals of an honoured heading's departure points P_2..P_4 (and the mirror)
LEG_INTERVALS = 4
#: (rad) a heading change above this within
#: :data:`~polytope_planner.path.sampling.HEADING_CHANGE_WINDOW` (0.05 m) of arc is a
#: near-reversal (a cusp: the robot must stop and turn in place there)
REVERSAL = math.radians(90.0)
#: a curvature attempt's path without a near-reversal replaces a path of least curvature
#: with one when at most this much longer than the corridor's shortest polyline (instead of
#: :data:`CURVATURE_DETOUR`): on aws_small_house a path through the apex of a fan of thin
#: polytopes stopped there (175 degrees in 0.05 m, 1.014 times the optimum), where its
#: attempt with graded intervals turned 40 degrees at 1.050 times the optimum
REVERSAL_DETOUR = 0.05


@dataclass(frozen=True)
class BSplinePath:
    """A certified path.

    Attributes
    ----------
    points : (k, 2) points on the curve, ``sample_spacing`` apart along it (start and goal
        included).
    headings : (k,) tangent heading (yaw, rad) of each point, from the derivative.
    control_points : (n, 2) B-spline control points ``P_1..P_n`` (clamped uniform on [0, 1]).
    knots : (n + d + 1,) the knot vector.
    bezier_points : (nbar, 2) stacked Bézier points, ``nbar = (n - d) d + 1``.
    interval_polytopes : (n - d,) polytope index (into ``pmap.polytopes``) of the polytope
        ``S_k`` whose extended polytope ``S_{k,k+1}`` holds each interval.
    interval_slots : (n - d,) the same as positions ``k`` (0-based) in the sequence.
    degree : ``d``.
    method : the method of the certified attempt, or ``"algebraic"``.
    requested_method : ``PathOptions.method``.
    fallback_reason : why the requested method or a requested heading was not used (None
        when both were).
    cost : ``int_0^1 |z'|^2`` (m^2).
    length : arc length (m).
    min_clearance : (m) to the grid's obstacles; nan without grid.
    solver : the back-end that solved the path's problem (``"none"`` for the algebraic point
        and for a straight segment).
    solver_status : the words of the last solver run.
    timings_ms : wall time of the steps :data:`STEPS` (ms).
    certificate : the passed :class:`~polytope_planner.path.certificate.Certificate` (with
        ``heading_error`` when headings are honoured).
    start_heading_honoured, goal_heading_honoured : the requested heading is met: the curve
        leaves / arrives along it, certified to 1e-6 rad.
    start_heading_length, goal_heading_length : (m) the honoured heading's leg
        ``|P_2 - P_1|`` / ``|P_n - P_{n-1}|``, at least the ``alpha_min`` used; nan when not
        honoured.
    heading_reason : None when every requested heading is honoured with the requested
        ``heading_min_length``; else which leg was shortened or which heading dropped, and
        why.
    curvature_limit : (1/m) the curvature bound asked for (inf: none).
    max_curvature : (1/m) the path's maximum curvature, a certified upper bound (within 0.1 %
        of the maximum; inf where the path stops or, at degree 1, has a corner).
    curvature_ok : the path meets ``curvature_limit`` (certified; True without a bound).
    curvature_reason : None when ``curvature_ok``, else the bound, the path's curvature and
        what was tried.
    max_heading_change : (rad) the largest change of the tangent heading within
        :data:`~polytope_planner.path.sampling.HEADING_CHANGE_WINDOW` (0.05 m) of arc; at
        most ``0.05 * max_curvature``.
    record : the attempts and their outcomes
        (:class:`~polytope_planner.path.fallback.FallbackRecord`), from which the reasons
        above are derived.
    """

    points: np.ndarray
    headings: np.ndarray
    control_points: np.ndarray
    knots: np.ndarray
    bezier_points: np.ndarray
    interval_polytopes: np.ndarray
    interval_slots: np.ndarray
    degree: int
    method: str
    requested_method: str
    fallback_reason: Optional[str]
    cost: float
    length: float
    min_clearance: float
    solver: str
    solver_status: str
    timings_ms: Dict[str, float] = field(default_factory=dict)
    certificate: Optional[Certificate] = None
    start_heading_honoured: bool = False
    goal_heading_honoured: bool = False
    start_heading_length: float = math.nan
    goal_heading_length: float = math.nan
    heading_reason: Optional[str] = None
    curvature_limit: float = math.inf
    max_curvature: float = math.nan
    curvature_ok: bool = True
    curvature_reason: Optional[str] = None
    max_heading_change: float = math.nan
    record: Optional[FallbackRecord] = None

    @property
    def poses(self) -> np.ndarray:
        """(k, 3) ``[x, y, yaw]`` of the path points."""
        return path_poses(self)


def path_poses(path: BSplinePath) -> np.ndarray:
    """(k, 3) ``[x, y, yaw]`` per path point (for nav_msgs/Path)."""
    return np.column_stack([path.points, path.headings])


# --------------------------------------------------------------------------- the policy
Headings = Tuple[Optional[float], Optional[float]]


def attempt_order(options: PathOptions) -> List[Tuple[str, Headings]]:
    """The attempts of :func:`plan_path` in order: ``(method, (start_heading, goal_heading))``.

    >>> for attempt in attempt_order(PathOptions(method="bezier_min", start_heading=0.5)):
    ...     print(attempt)
    ('bezier_min', (0.5, None))
    ('bezier_guarantee', (0.5, None))
    ('bezier_guarantee', (None, None))
    """
    want = (options.start_heading, options.goal_heading)
    order = [(options.method, want)]
    if options.method == "bezier_min":  # may be infeasible: the guarantee method next
        order.append(("bezier_guarantee", want))
    if any(h is not None for h in want):  # headings may not fit: the same without them
        order.append((order[-1][0], (None, None)))
    return order


def plan_path(
    pmap,
    sequence,
    grid=None,
    options: Optional[PathOptions] = None,
    sets: Optional[ConvexSetCache] = None,
) -> BSplinePath:
    """Plan and certify the minimal-``int |z'|^2`` B-spline path through ``sequence``.

    Parameters
    ----------
    pmap : the :class:`~polytope_planner.maps.polytope_map.PolytopeMap`.
    sequence : the polytope sequence (see the module docstring).
    grid : a :class:`~polytope_planner.maps.gridmap.GridMap` (optional): enables the
        clearance certificate against ``pmap.safety_offset``.
    options : :class:`~polytope_planner.options.PathOptions` (its defaults when None).
    sets : the map's :class:`~polytope_planner.path.corridor.ConvexSetCache`, shared by the
        queries on it (without it the corridor's sets are built for this call).

    Raises
    ------
    InvalidParameterError, InvalidPointError
        Bad options, sequence or points.
    CertificateError
        No path, not even the algebraic point, can be certified.
    """
    watch = Stopwatch()
    options = PathOptions() if options is None else options
    if not isinstance(options, PathOptions):
        raise InvalidParameterError("options must be a PathOptions, got %r" % (options,))
    deadline = time.perf_counter() + options.time_limit
    query = _query(sequence)
    corridor = build_corridor(pmap, query.indices, query.portals, sets)
    watch.lap("corridor")
    # the certificate's clearance tolerance: on an exact map the polytopes keep o_p itself
    exact = (pmap.params or {}).get("free_space") == "exact"
    clearance_tol = CLEARANCE_TOL if exact else None  # None: one cell
    run = _Run(corridor, query, grid, options, pmap.safety_offset, clearance_tol, watch, deadline)
    order = attempt_order(options)
    found = None
    for i, (method, headings) in enumerate(order):
        last = i + 1 == len(order)
        legs = run.plan_legs(method, headings)
        if any(h is not None for h in headings) and not any(active_legs(legs)):
            if not last and order[i + 1][0] == method:
                continue  # no room for any requested heading: the next attempt is without
        found = run.attempt(method, legs, share=1.0 if last else 0.5)
        if found is not None:
            break
    if found is None:
        found = run.algebraic_point()
    else:
        found = run.bound_curvature(found)
    return run.path(found)


# --------------------------------------------------------------------------- helpers
def _graded_extra(corridor, d, query) -> List[int]:
    """The extra control points of the curvature attempt with graded intervals."""
    return extra_points_graded(
        corridor, d, query.start, query.goal, query.polyline, min_intervals=4 * d
    )


def _dilate(mask: np.ndarray, w: int) -> np.ndarray:
    """``mask`` grown by ``w`` entries each side."""
    out = mask.copy()
    for s in range(1, w + 1):
        out[s:] |= mask[:-s]
        out[:-s] |= mask[s:]
    return out


def _blend_into(problem: PathProblem, x: np.ndarray) -> Tuple[np.ndarray, float]:
    """Move ``x`` toward the algebraic feasible point just enough to satisfy every
    (untightened) constraint (convexity makes the segment feasible near that point).
    Returns ``(x', theta)``."""
    xf = problem.x_feasible
    if xf is None or problem.A_in.shape[0] == 0:
        return x, 0.0
    b = problem.b_in + problem.margin
    r = problem.A_in @ x
    rf = problem.A_in @ xf
    bad = r > b
    if not bad.any():
        return x, 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        need = (r[bad] - b[bad] + 1e-12) / (r[bad] - rf[bad])
    need = need[np.isfinite(need) & (need > 0)]
    theta = float(min(1.0, need.max())) if need.size else 1.0
    return x + theta * (xf - x), theta


def _route_point(problem: PathProblem, polyline) -> Optional[np.ndarray]:
    """The variables of the algebraic point (25) with ``lam = 0`` (the points of ``T_k`` where
    the corridor's shortest polyline crosses portal ``k``, the extra points on it: the route of
    :func:`~polytope_planner.path.problem.route_weights`), moved toward ``x_feasible`` just
    enough to satisfy every row (:func:`_blend_into`); None without a guarantee layout.

    It is the path when no solve succeeded (the time limit): it runs along that polyline,
    stopping at each crossing, where the algebraic point (``lam = 0.25``) zigzags toward the
    vertex means of the ``T_k`` (1.10-1.13 times the optimum on the long willow_2010 pairs
    whose solve reached the 1 s limit, 1.0006-1.0007 along the polyline).
    """
    if problem.layout_extra is None or problem.x_feasible is None:
        return None
    P = algebraic_control_points(
        problem.corridor, problem.degree, problem.start, problem.goal, polyline, lam=0.0,
        extra=problem.layout_extra, inside=False,
    )  # fmt: skip
    set_departure_points(P, problem.start, problem.goal, problem.heading_legs)
    return _blend_into(problem, problem.variables(P))[0]


class _Query(NamedTuple):
    indices: Tuple[int, ...]
    portals: Optional[tuple]
    start: np.ndarray
    goal: np.ndarray
    polyline: Optional[np.ndarray]


class _Found(NamedTuple):
    """A certified solution: its problem, variables, control and Bézier points, the extra
    control points it was built with."""

    problem: PathProblem
    x: np.ndarray
    P: np.ndarray
    Pb: np.ndarray
    certificate: Certificate
    method: str
    extra: Optional[tuple] = None

    @property
    def curvature(self) -> float:
        return self.certificate.max_curvature


def _query(sequence) -> _Query:
    """The fields of ``sequence``, checked."""
    try:
        indices = tuple(int(i) for i in sequence.indices)
        start = point(sequence.start, "start")
        goal = point(sequence.goal, "goal")
    except AttributeError as exc:
        raise InvalidParameterError(
            "sequence needs indices, portals, start and goal: %s" % exc
        ) from exc
    portals = tuple(getattr(sequence, "portals", ()) or ())
    if len(indices) == 0:
        raise InvalidParameterError("empty polytope sequence")
    if portals and len(portals) != len(indices) - 1:
        raise InvalidParameterError(
            "sequence has %d polytopes but %d portals" % (len(indices), len(portals))
        )
    if np.allclose(start, goal, rtol=0.0, atol=1e-9):
        raise InvalidPointError("start and goal coincide at %s: no path to plan" % (start,))
    return _Query(indices, portals or None, start, goal, getattr(sequence, "polyline", None))


class _Run:
    """One :func:`plan_path` call: the corridor, the deadline and the attempts so far."""

    def __init__(
        self, corridor: Corridor, query: _Query, grid, options, o_p, clearance_tol, watch, deadline
    ):
        self.corridor, self.query, self.grid, self.options = corridor, query, grid, options
        self.safety_offset = o_p
        self.clearance_tol: Optional[float] = clearance_tol
        self.watch = watch
        self.deadline = deadline
        self.t0 = time.perf_counter()
        self.curvature_deadline = math.inf
        self.extra = None
        if options.intervals == "length" and corridor.q > 1:
            d = options.degree
            self.extra = extra_points_by_length(
                corridor, d, query.start, query.goal, query.polyline, min_intervals=4 * d
            )
        self.attempts: List[Attempt] = []
        self.problem: Optional[PathProblem] = None  # the last one built
        self.planned = (None, None)  # legs of the last attempt with requested headings
        self.kappa = resolve_max_curvature(options.max_curvature, o_p)
        self.curvature_attempts: List[Attempt] = []
        self.curvature_used: Optional[int] = None
        self.curvature_notes: List[str] = []
        self.best: Optional[_Found] = None  # the certified path of least curvature so far
        self.route_length: Optional[float] = None  # (m) the corridor's shortest polyline
        self.turns: List[Tuple[_Found, float]] = []  # max_heading_change of the candidates

    def plan_legs(self, method: str, headings: Headings) -> Tuple[Optional[HeadingLeg], ...]:
        """The heading legs of ``method`` for ``headings``."""
        q, o = self.query, self.options
        legs = plan_heading_legs(
            self.corridor, method, q.start, q.goal, headings[0], headings[1],
            o.heading_min_length, o.margin, q.polyline,
        )  # fmt: skip
        if any(h is not None for h in headings):
            self.planned = legs
        return legs

    def _build(
        self, method: str, legs, extra=None, curvature=None, hold=None, x_guess=None, weighting=None
    ) -> PathProblem:
        o = self.options
        spec = ProblemSpec(
            degree=o.degree,
            method=method,
            margin=o.margin,
            smoothing=o.smoothing,
            weighting=o.weighting if weighting is None else weighting,
            extra=extra,
            heading_legs=legs,
            curvature=curvature,
            hold=hold,
        )
        q = self.query
        problem = build_problem(self.corridor, q.start, q.goal, spec, q.polyline)
        if x_guess is not None and problem.x_feasible is None:
            problem.x_guess = problem.variables(x_guess)  # the solver's start
        self.watch.lap("build")
        return problem

    def attempt(
        self,
        method: str,
        legs,
        share: float,
        extra="options",
        curvature: Optional[CurvatureReference] = None,
        kind: str = "",
        hold=None,
        x_guess=None,
        weighting=None,
    ) -> Optional[_Found]:
        """Build, solve and certify ``method`` with ``legs`` within ``share`` of the time
        left; the certified solution, or None (the outcome is recorded either way). ``extra``
        (default: by the options), ``curvature`` (the rows' reference: the certificate then
        checks the bound), ``kind`` and ``x_guess`` are for the curvature attempts."""
        if isinstance(extra, str):
            extra = None if method == "bezier_min" else self.extra
        extra = None if extra is None else tuple(int(e) for e in extra)
        headings = any(active_legs(legs))
        record = self._record if not kind else self._record_curvature
        problem = self._build(method, legs, extra, curvature, hold, x_guess, weighting)
        if not kind:
            self.problem = problem
        lost = tuple(
            leg
            for leg, kept in zip(problem.heading_legs, legs)
            if kept is not None and kept.kept and not leg.kept
        )
        if lost:
            return record(Attempt(method, headings, LEGS_LOST, lost=lost, curvature=kind))
        left = (self.deadline - time.perf_counter()) * share
        if left <= 0:
            return record(Attempt(method, headings, NO_TIME, curvature=kind))
        o = self.options
        solver = resolve_solver(o.curvature_solver) if kind else o.solver
        sol = solve_problem(problem, solver, left, o.tol)
        self.watch.lap("solve")
        solved = dict(solver=sol.solver, status=sol.status, curvature=kind)
        if not sol.ok:
            outcome = INFEASIBLE if sol.infeasible else SOLVER_FAILED
            return record(Attempt(method, headings, outcome, **solved))
        x, theta = _blend_into(problem, problem.snap_headings(sol.x))
        x = problem.snap_headings(x)
        claim = None if curvature is None else curvature.kappa
        try:
            found = self._certify(problem, x, method, extra, claim)
        except CertificateError as exc:
            failed = Attempt(method, headings, CERTIFICATE_FAILED, error=str(exc), **solved)
            return record(failed)
        finally:
            self.watch.lap("certificate")
        k = found.curvature
        record(Attempt(method, headings, CERTIFIED, moved=theta, max_curvature=k, **solved))
        return found

    # ----------------------------------------------------------------- curvature
    def _meets(self, found: _Found) -> bool:
        return found.curvature <= self.kappa * (1.0 + CURVATURE_TOL)

    def _short(self, found: _Found) -> bool:
        """``found`` is at most :data:`CURVATURE_DETOUR` longer than the corridor's shortest
        polyline, or the turning radius asked for is larger than the safety offset (a curvature
        attempt that detours is not used); noted when not.

        The shortest path with clearance ``o_p`` turns on arcs of radius ``o_p`` around the
        obstacles, so a bound of radius ``o_p`` or less (the default) admits a path close to
        it: a longer one is a detour of the attempt. A larger radius may need the detour.
        """
        if self._within(found, CURVATURE_DETOUR):
            return True
        if self._meets(found):
            ratio = bezier_arc_length(found.Pb, found.problem.degree) / self._route()
            note = (
                "a path within the bound %.0f %% longer than the corridor's shortest was not used"
                % (100.0 * (ratio - 1.0))
            )
            if note not in self.curvature_notes:
                self.curvature_notes.append(note)
        return False

    def _route(self) -> float:
        """(m) the length of the corridor's shortest polyline (at least 1e-12)."""
        if self.route_length is None:  # the polyline bends at portal crossings only
            q = self.query
            inner = portal_crossings(self.corridor, q.polyline)
            self.route_length = polyline_length(np.vstack([q.start, inner, q.goal]))
        return max(self.route_length, 1e-12)

    def _within(self, found: _Found, detour: float) -> bool:
        """``found`` is at most ``detour`` (a fraction) longer than the corridor's shortest
        polyline, or the turning radius asked for is larger than the safety offset."""
        if self.kappa * self.safety_offset < 1.0 - 1e-9:
            return True
        route = self._route()
        # a Bézier curve is no longer than its control polygon: most paths pass on that
        polygon = float(np.linalg.norm(np.diff(found.Pb, axis=0), axis=1).sum())
        if polygon / route <= 1.0 + detour:
            return True
        return bezier_arc_length(found.Pb, found.problem.degree) / route <= 1.0 + detour

    def _turn(self, found: _Found) -> float:
        """(rad) the largest heading change of ``found`` within
        :data:`~polytope_planner.path.sampling.HEADING_CHANGE_WINDOW` of arc; 0 when its
        curvature cannot make a near-reversal (the change is at most the window times the
        curvature)."""
        if not found.curvature * HEADING_CHANGE_WINDOW > REVERSAL:
            return 0.0
        for other, turn in self.turns:
            if other is found:
                return turn
        turn = max_heading_change(found.Pb, found.problem.degree)
        self.turns.append((found, turn))
        return turn

    def _reverses(self, found: _Found) -> bool:
        """``found`` has a near-reversal (:data:`REVERSAL`)."""
        return self._turn(found) > REVERSAL

    def _consider(self, got: _Found) -> bool:
        """``got`` (a certified curvature attempt) becomes the path of least curvature
        (``best``) if it bends less and is not a detour (:meth:`_short`), unless it has a
        near-reversal that ``best`` has not; or if it removes a near-reversal of ``best``
        and is at most :data:`REVERSAL_DETOUR` longer than the corridor's shortest polyline
        (a stop to turn in place costs a robot more than that). Returns :meth:`_short`."""
        short = self._short(got)
        best = self.best
        if best is None:
            self.best = got
        elif short and got.curvature < best.curvature:
            if not self._reverses(got) or self._reverses(best):
                self.best = got
        elif self._reverses(best) and not self._reverses(got):
            if short or self._within(got, REVERSAL_DETOUR):
                self.best = got
        return short

    def _good(self, found: _Found) -> bool:
        """A curvature attempt's ``found`` is the path: it meets the bound without a detour."""
        return self._meets(found) and self._short(found)

    def _claimed(self, found: _Found) -> _Found:
        """``found`` (which meets the bound) with the bound in its certificate."""
        cert = found.certificate
        if cert.curvature_bound == self.kappa:
            return found
        checks = cert.checks + (() if "curvature" in cert.checks else ("curvature",))
        return found._replace(certificate=replace(cert, curvature_bound=self.kappa, checks=checks))

    def bound_curvature(self, found: _Found) -> _Found:
        """``found`` if it meets the curvature bound; else the attempts for the bound (module
        docstring): the first certified path that meets it, or the certified path of least
        curvature."""
        if not math.isfinite(self.kappa):
            return found
        if self._meets(found):
            return self._claimed(found)
        d = self.options.degree
        if d < 2:
            self.curvature_notes.append("degree 1: its corners cannot be bounded")
            return found
        self.best = found
        now = time.perf_counter()
        # after the first repair the attempts (homotopy steps, graded intervals) rarely
        # succeed (3 of 80 random pairs on three maps) and each costs several first solves
        self.curvature_deadline = now + self.options.curvature_budget * (now - self.t0)
        if self._bent_at_legs(found):
            # the honoured heading legs themselves bend too much: one repair, no more (the
            # legs' rows fix the first and last control points' directions and lengths, and
            # further attempts rarely help there)
            got = self._repair_to(found, self.kappa, last=True)
            return self._use(got) if got is not None and self._good(got) else self._least()
        got = self._repair(found, last=False)
        if got is not None:
            return self._use(got)
        if not self._curvature_time() and not self._reverses(self.best):
            return self._least()  # (a near-reversal gets the graded attempt all the same)
        method, legs = found.method, found.problem.heading_legs
        q = self.corridor.q
        extra = None
        if q > 1 and method != "bezier_min":
            extra = tuple(_graded_extra(self.corridor, d, self.query))
        elif q == 1 and any(active_legs(legs)):
            extra = (2 * d,)
        if extra is None or extra == found.extra:
            return self._least()
        # graded intervals already give short ones where the curve slows down: the paper's
        # uniform weights (route weights would slow it down twice)
        got = self.attempt(method, legs, 0.5, extra=extra, kind=GRADED, weighting="uniform")
        if got is None:
            return self._least()
        short = self._consider(got)  # not short: its repair would detour as much
        if short and self._meets(got):
            return self._use(got)
        if not short or not self._curvature_time():
            return self._least()
        fixed = self._repair(got, last=True)
        return self._least() if fixed is None else self._use(fixed)

    def _curvature_time(self) -> bool:
        """Time is left for another curvature attempt (``PathOptions.curvature_budget``);
        noted when not."""
        if time.perf_counter() < self.curvature_deadline:
            return True
        note = "curvature attempts stopped: their time budget is spent"
        if note not in self.curvature_notes:
            self.curvature_notes.append(note)
        return False

    def _bent_at_legs(self, found: _Found) -> bool:
        """An interval above the bound touches the departure points of an honoured heading."""
        legs = active_legs(found.problem.heading_legs)
        if not any(legs):
            return False
        over = self._over(found, self.kappa)
        m = over.size
        near = np.zeros(m, dtype=bool)
        reach = LEG_INTERVALS
        if legs[0]:
            near[:reach] = True
        if legs[1]:
            near[max(0, m - reach) :] = True
        return bool(np.any(over & near))

    def _least(self) -> _Found:
        """The certified path of least curvature so far (no bound met); a near-reversal that
        it keeps is noted, with where it is."""
        best = self.best
        self._point_at(best)
        if self._reverses(best):
            d = best.problem.degree
            m = (best.Pb.shape[0] - 1) // d
            segs = best.Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
            j = int(np.argmax(interval_curvature(segs, max_depth=0)[0]))
            at = segs[j].mean(axis=0)
            legs = active_legs(best.problem.heading_legs)
            where = ""
            if legs[0] and j < LEG_INTERVALS:
                where = " at the start heading's departure points"
            elif legs[1] and j >= m - LEG_INTERVALS:
                where = " at the goal heading's arrival points"
            self.curvature_notes.append(
                "a near-reversal remains: the path turns %.0f degrees within %.2f m near "
                "(%.3f, %.3f)%s (a robot stops and turns in place there); no certified path "
                "without one, at most %.0f %% longer than the corridor's shortest, was found"
                % (
                    math.degrees(self._turn(best)), HEADING_CHANGE_WINDOW, at[0], at[1], where,
                    100.0 * REVERSAL_DETOUR,
                )
            )  # fmt: skip
        return best

    def _use(self, found: _Found) -> _Found:
        """``found``, which meets the bound, as the path: claimed, its attempt recorded."""
        self._point_at(found)
        return self._claimed(found)

    def _point_at(self, found: _Found) -> None:
        """``curvature_used``: the (last) curvature attempt that gave ``found``, if any."""
        self.curvature_used = None
        for i, a in enumerate(self.curvature_attempts):
            if a.outcome == CERTIFIED and a.max_curvature == found.curvature:
                self.curvature_used = i

    def _repair(self, base: _Found, last: bool) -> Optional[_Found]:
        """Curvature rows around the intervals of ``base`` above the bound, the other control
        points held where they are (:meth:`_repair_to`); if that fails, the same in
        :data:`HOMOTOPY_STEPS` steps of bounds decreasing geometrically to the bound, each
        from the last one's path (its turns widen step by step; a step that fails is split,
        :data:`HOMOTOPY_SPLITS`). The certified repair moved back toward ``base`` as far as
        the bound allows (:meth:`_relax`), or None."""
        got = self._repair_to(base, self.kappa, last and HOMOTOPY_STEPS < 2)
        if got is not None or HOMOTOPY_STEPS < 2 or not math.isfinite(base.curvature):
            return self._relax(base, got) if got is not None and self._good(got) else None
        ratio = base.curvature / self.kappa
        steps = [
            self.kappa * ratio ** ((HOMOTOPY_STEPS - i) / HOMOTOPY_STEPS)
            for i in range(1, HOMOTOPY_STEPS)
        ]
        steps.append(self.kappa)
        current, splits = base, HOMOTOPY_SPLITS
        while steps:
            if not self._curvature_time():
                return None
            final = len(steps) == 1
            got = self._repair_to(current, steps[0], last and final)
            if got is None:
                # a step too large for the rows made from the current path: halve it (in
                # the logarithm of the bound) and go on from the same path
                mid = math.sqrt(current.curvature * steps[0])
                if splits == 0 or mid >= current.curvature * (1.0 - 1e-3):
                    return None
                splits -= 1
                steps.insert(0, mid)
                continue
            current = got
            steps.pop(0)
        return self._relax(base, current) if self._good(current) else None

    def _relax(self, base: _Found, got: _Found) -> _Found:
        """``got`` (a repair of ``base`` that meets the bound) moved back toward ``base`` as
        far as the bound allows: the point ``(1 - t) got + t base`` of largest ``t`` found by
        :data:`RELAX_STEPS` bisection steps on the sampled curvature of the repair window's
        intervals (:data:`RELAX_MARGIN` below the bound), then certified; else ``got`` (also
        when ``got`` is within :data:`RELAX_SKIP` of the bound).

        The rows of a repair are sufficient conditions (a cone and a speed per interval), so
        a repair often turns more tightly than it must, at a cost in length (1.9 1/m under a
        bound of 2.81 on the demo map). Both points satisfy every row of the problem but the
        curvature rows (``base`` holds the control points ``got`` holds), so every point
        between them does (convexity), and ``int |z'|^2`` along the segment is at most the
        mix of the two."""
        problem = got.problem
        if got.curvature >= self.kappa * (1.0 - RELAX_SKIP):
            return got
        if base.P.shape != got.P.shape or not np.array_equal(base.problem.slots, problem.slots):
            return got
        d = problem.degree
        x0, x1 = got.x, problem.variables(base.P)
        Pb0, Pb1 = got.Pb, problem.bezier_points(x1)
        m = (Pb0.shape[0] - 1) // d
        win = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]
        limit = self.kappa * (1.0 - RELAX_MARGIN)
        # the repair moved only the control points of its window: the other intervals of
        # every mix are got's own, which meet the bound (the certificate below checks all)
        win = win[np.any(Pb0[win] != Pb1[win], axis=(1, 2))]
        if len(win) == 0:
            return got
        lo, hi = 0.0, 1.0
        for _ in range(RELAX_STEPS):
            t = 0.5 * (lo + hi)
            segs = ((1.0 - t) * Pb0 + t * Pb1)[win]
            # the attained (sampled) curvature, no refinement: the certificate below decides
            if float(interval_curvature(segs, max_depth=0)[0].max()) <= limit:
                lo = t
            else:
                hi = t
        if lo <= 0.0:
            return got
        x = problem.snap_headings((1.0 - lo) * x0 + lo * x1)
        try:
            found = self._certify(problem, x, got.method, got.extra, self.kappa)
        except CertificateError:
            return got
        finally:
            self.watch.lap("certificate")
        if not self._meets(found) or problem.cost(found.x) > problem.cost(got.x):
            return got
        solver = self.curvature_attempts[-1].solver if self.curvature_attempts else None
        self._record_curvature(
            Attempt(
                got.method, any(active_legs(problem.heading_legs)), CERTIFIED, solver=solver,
                status="moved %.2f of the way back toward the path without the bound" % lo,
                curvature=CURVATURE_ROWS, max_curvature=found.curvature,
            )
        )  # fmt: skip
        return found

    def _repair_to(self, base: _Found, bound: float, last: bool) -> Optional[_Found]:
        """One repair of ``base`` to ``bound`` (1/m): rows on the intervals above it and
        :data:`REPAIR_WINDOW` each side; the certified path (against ``bound``) or None."""
        d = self.options.degree
        n = base.P.shape[0]
        m = n - d
        if base.curvature <= bound * (1.0 + CURVATURE_TOL):  # a homotopy step did more
            return base
        over = self._over(base, bound)
        free_ends = tuple(leg is None or not leg.kept for leg in base.problem.heading_legs)
        grow = _dilate(over, REPAIR_WINDOW)
        free = np.zeros(n, dtype=bool)
        for s in range(d + 1):
            free[s : s + m] |= grow
        free[[0, n - 1]] = False
        if not free.any():
            return None
        touch = np.zeros(m, dtype=bool)
        for s in range(d + 1):
            touch |= free[s : s + m]
        ref = reference_from_solution(base.Pb, d, bound, touch, free_ends)
        hold = np.where(free[:, None], np.nan, base.P)
        got = self.attempt(
            base.method, base.problem.heading_legs, 1.0 if last else 0.5, extra=base.extra,
            curvature=ref, kind=CURVATURE_ROWS, hold=hold, x_guess=base.P,
            weighting=base.problem.weighting,
        )  # fmt: skip
        if got is not None:
            self._consider(got)
        return got

    def _over(self, found: _Found, bound: float) -> np.ndarray:
        """``(m,)`` the intervals of ``found`` above ``bound`` (certified bounds)."""
        d = found.problem.degree
        Pb = found.Pb
        m = (Pb.shape[0] - 1) // d
        segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
        limit = bound * (1.0 + CURVATURE_TOL)
        return interval_curvature(segs, limit=limit)[1] > limit

    def algebraic_point(self) -> _Found:
        """The feasible point of the last problem built (else of the guarantee problem without
        headings) nearest the route (:func:`_route_point`), else its algebraic feasible point
        (25); raises CertificateError if both fail."""
        problem = self.problem
        if problem is None or problem.x_feasible is None:
            problem = self._build("bezier_guarantee", (None, None))
        route = _route_point(problem, self.query.polyline)
        if route is not None:
            try:
                return self._certify(problem, route, ALGEBRAIC)
            except CertificateError:
                pass  # the algebraic point (25) itself next
            finally:
                self.watch.lap("certificate")
        try:
            return self._certify(problem, problem.x_feasible, ALGEBRAIC)
        except CertificateError as exc:
            raise CertificateError(
                "no certified path: %s; the algebraic feasible point failed too: %s"
                % ("; ".join(a.text() for a in self.attempts), exc)
            ) from exc
        finally:
            self.watch.lap("certificate")

    def _certify(
        self, problem: PathProblem, x: np.ndarray, method: str, extra=None, claim=None
    ) -> _Found:
        P = problem.control_points(x)
        Pb = problem.bezier_points(x)
        hs, hg = problem.honoured_headings
        cert, _ = certify_path(
            Pb, problem.degree, self.corridor, problem.slots, problem.start, problem.goal,
            grid=self.grid, safety_offset=self.safety_offset, start_heading=hs,
            goal_heading=hg, max_curvature=claim, clearance_tol=self.clearance_tol,
            sample_clearances=False,
        )  # fmt: skip
        if problem.degree == 1:  # the corners between the straight intervals
            from .certificate import max_curvature

            cert = replace(cert, max_curvature=max_curvature(Pb, 1))
        return _Found(problem, x, P, Pb, cert, method, extra)

    def _record(self, attempt: Attempt) -> None:
        """Append ``attempt``; None (no certified solution) for ``return self._record(...)``."""
        self.attempts.append(attempt)

    def _record_curvature(self, attempt: Attempt) -> None:
        """Append an attempt for the curvature bound; None."""
        self.curvature_attempts.append(attempt)

    def _heading_outcomes(self, problem: PathProblem) -> Tuple[HeadingOutcome, ...]:
        want = (self.options.start_heading, self.options.goal_heading)
        out = []
        for i, end in enumerate(("start", "goal")):
            if want[i] is None:
                continue
            honoured = problem.honoured_headings[i] is not None
            leg = problem.heading_legs[i] if honoured else self.planned[i]
            out.append(HeadingOutcome(end, float(want[i]), honoured, leg))
        return tuple(out)

    def path(self, found: _Found) -> BSplinePath:
        """The :class:`BSplinePath` of ``found``."""
        problem, P, Pb, d = found.problem, found.P, found.Pb, found.problem.degree
        record = FallbackRecord(
            requested_method=self.options.method,
            method=found.method,
            attempts=tuple(self.attempts),
            headings=self._heading_outcomes(problem),
            curvature_limit=self.kappa,
            curvature=found.curvature,
            curvature_attempts=tuple(self.curvature_attempts),
            curvature_used=self.curvature_used,
            curvature_notes=tuple(self.curvature_notes),
        )
        honoured = problem.honoured_headings
        leg_len = [math.nan, math.nan]
        for i, (h, v) in enumerate(((honoured[0], P[1] - P[0]), (honoured[1], P[-1] - P[-2]))):
            if h is not None:
                leg_len[i] = float(np.hypot(v[0], v[1]))
        pts, yaw, _ = sample_path(Pb, d, self.options.sample_spacing)
        length = bezier_arc_length(Pb, d)
        turn = max_heading_change(Pb, d)
        self.watch.lap("sampling")
        timings = dict.fromkeys(STEPS, 0.0)
        timings.update(self.watch.timings())
        ids = np.asarray(self.corridor.polytope_ids, dtype=np.int64)
        return BSplinePath(
            points=pts,
            headings=yaw,
            control_points=P,
            knots=clamped_uniform_knots(P.shape[0], d),
            bezier_points=Pb,
            interval_polytopes=ids[problem.slots],
            interval_slots=problem.slots.copy(),
            degree=d,
            method=found.method,
            requested_method=record.requested_method,
            fallback_reason=record.fallback_reason,
            cost=problem.cost(found.x),
            length=length,
            min_clearance=found.certificate.min_clearance,
            solver=record.solver,
            solver_status=record.solver_status,
            start_heading_honoured=honoured[0] is not None,
            goal_heading_honoured=honoured[1] is not None,
            start_heading_length=leg_len[0],
            goal_heading_length=leg_len[1],
            heading_reason=record.heading_reason,
            curvature_limit=self.kappa,
            max_curvature=found.curvature,
            curvature_ok=record.curvature_ok,
            curvature_reason=record.curvature_reason,
            max_heading_change=turn,
            timings_ms=timings,
            certificate=found.certificate,
            record=record,
        )
