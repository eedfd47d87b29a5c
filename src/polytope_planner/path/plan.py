"""Third pipeline stage: a certified minimal-length B-spline path through a polytope sequence.

This is the seed's ``bspline_path_planner_polytope_map`` (paper Section V-C) without ROS:
:func:`plan_path` takes the polytope map, a sequence (:class:`polytope_planner.sequence.
PolytopeSequence` or any object with ``indices``, ``portals``, ``start``, ``goal`` and
optionally ``polyline``), an optional grid for the clearance certificate and
:class:`PathOptions`, and returns a :class:`BSplinePath`.

Methods (notes §4): ``bezier_guarantee`` (default, Prop. 1, always feasible), ``bezier_min``
([1], fewest control points; if it fails it is retried as ``bezier_guarantee``) and
``bspline_guarantee`` ((25) as constraints). If the solver fails or hits the time limit, the
algebraic feasible point (25) is returned (``method = "algebraic"``). ``requested_method``,
``method`` and ``fallback_reason`` say what happened. Every returned path has passed
:func:`polytope_planner.path.certificate.certify_path`; a path that fails it is replaced by the
algebraic point, and if that fails too, :class:`~polytope_planner.errors.CertificateError` is
raised. With ``q = 1`` (start and goal in one polytope) the path is the straight segment.

Headings (``PathOptions.start_heading`` / ``goal_heading``, issue 10): linear constraints on
extra departure control points (:func:`polytope_planner.path.problem.plan_heading_legs`) make
the curve leave along the start heading and arrive along the goal heading, with a straight
run of about ``heading_min_length`` and, for a heading pointing away from the route, a loop
instead of a cusp. The constrained problem of a guarantee method keeps a known feasible point,
so a heading is only dropped when its polytope has no room for it (or its solve fails): then
the path is planned without it and ``fallback_reason`` / ``heading_reason`` say why. The
certificate also checks that the end tangents match the honoured headings to 1e-6 rad.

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
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..errors import CertificateError, InvalidParameterError, InvalidPointError
from ..options import INTERVALS, PathOptions
from .bspline import (
    bernstein_matrix,
    bezier_arc_length,
    bezier_derivative_points,
    clamped_uniform_knots,
)
from .certificate import Certificate, certify_path, sample_intervals
from .corridor import Corridor, build_corridor
from .problem import (
    METHODS,
    SOLVERS,
    PathProblem,
    build_problem,
    extra_points_by_length,
    plan_heading_legs,
    solve_problem,
)

__all__ = [
    "INTERVALS",
    "PathOptions",
    "BSplinePath",
    "plan_path",
    "sample_path",
    "path_poses",
    "METHODS",
    "SOLVERS",
]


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
    degree, method, requested_method, fallback_reason (None when the requested method
    produced the path), cost (``int_0^1 |z'|^2``), length (arc length, m), min_clearance (m
    to the grid's obstacles; nan without grid), solver, solver_status, timings_ms,
    certificate (with ``heading_error`` when headings are honoured), start_heading_honoured /
    goal_heading_honoured (the requested heading is
    met: the curve leaves / arrives along it, certified to 1e-6 rad), start_heading_length /
    goal_heading_length (the honoured heading's leg ``|P_2 - P_1|`` / ``|P_n - P_{n-1}|``, m,
    at least the ``alpha_min`` used; nan when not honoured), heading_reason (None when every
    requested heading is honoured with the requested ``heading_min_length``; else which leg
    was shortened or which heading dropped, and why).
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

    @property
    def yaw(self) -> np.ndarray:
        """Alias of :attr:`headings`."""
        return self.headings

    @property
    def poses(self) -> np.ndarray:
        """(k, 3) ``[x, y, yaw]`` of the path points."""
        return path_poses(self)


def path_poses(path: BSplinePath) -> np.ndarray:
    """(k, 3) ``[x, y, yaw]`` per path point (for nav_msgs/Path)."""
    return np.column_stack([path.points, path.headings])


def sample_path(
    bezier_points: np.ndarray, degree: int, spacing: float
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points along the curve at (nearly) equal arc-length steps, never more than ``spacing``
    metres apart (chord), with tangent headings.

    Returns ``(points (k, 2), yaw (k,), t (k,))``; the first and last points are the curve's
    end points. Headings come from the derivative; where it vanishes (coincident control
    points) the chord direction between neighbouring points is used.
    """
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    idx = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]
    segs = Pb[idx]
    # dense arc-length table, a quarter of the spacing apart per interval (chords converge
    # to the arc length)
    dense, interval, u = sample_intervals(segs, 0.25 * spacing)
    tt = (interval + u) / m
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    L = s[-1]
    # equal arc-length steps a little below ``spacing`` (the table is not exact)
    k = max(2, int(math.ceil(L / (0.99 * spacing))) + 1)
    targets = np.linspace(0.0, L, k)
    t = np.interp(targets, s, tt)
    t[0], t[-1] = 0.0, 1.0

    def at(tv):
        j = np.clip(np.floor(tv * m).astype(np.int64), 0, m - 1)
        return np.einsum("kr,krc->kc", bernstein_matrix(d, tv * m - j), segs[j])

    pts = at(t)
    # the table is not exact where the speed varies fast: bisect any gap above ``spacing``
    for _ in range(20):
        bad = np.flatnonzero(np.linalg.norm(np.diff(pts, axis=0), axis=1) > spacing)
        if bad.size == 0:
            break
        t = np.sort(np.concatenate([t, 0.5 * (t[bad] + t[bad + 1])]))
        pts = at(t)
    pts[0], pts[-1] = Pb[0], Pb[-1]
    j = np.clip(np.floor(t * m).astype(np.int64), 0, m - 1)
    uu = t * m - j
    dq = bezier_derivative_points(Pb, d)  # (m, d, 2)
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, uu), dq[j])
    speed = np.linalg.norm(vel, axis=1)
    chord = np.gradient(pts, axis=0) if pts.shape[0] > 1 else vel
    scale = max(1e-12, float(np.median(speed)) if speed.size else 1.0)
    use = np.where((speed > 1e-9 * scale)[:, None], vel, chord)
    yaw = np.arctan2(use[:, 1], use[:, 0])
    return pts, yaw, t


def _sequence_fields(sequence):
    try:
        indices = tuple(int(i) for i in sequence.indices)
        start = np.asarray(sequence.start, dtype=float).reshape(-1)
        goal = np.asarray(sequence.goal, dtype=float).reshape(-1)
    except AttributeError as exc:
        raise InvalidParameterError(
            "sequence needs indices, portals, start and goal: %s" % exc
        ) from exc
    portals = tuple(getattr(sequence, "portals", ()) or ())
    polyline = getattr(sequence, "polyline", None)
    for name, p in (("start", start), ("goal", goal)):
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InvalidPointError(
                "%s must be a finite 2D point, got %r" % (name, getattr(sequence, name))
            )
    if len(indices) == 0:
        raise InvalidParameterError("empty polytope sequence")
    if portals and len(portals) != len(indices) - 1:
        raise InvalidParameterError(
            "sequence has %d polytopes but %d portals" % (len(indices), len(portals))
        )
    return indices, portals or None, start, goal, polyline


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


def _safety_offset(pmap) -> Optional[float]:
    params = getattr(pmap, "params", None) or {}
    v = params.get("safety_offset")
    try:
        return None if v is None else float(v)
    except (TypeError, ValueError):
        return None


def plan_path(pmap, sequence, grid=None, options: Optional[PathOptions] = None) -> BSplinePath:
    """Plan and certify the minimal-``int |z'|^2`` B-spline path through ``sequence``.

    ``grid`` (a :class:`~polytope_planner.maps.gridmap.GridMap`, optional) enables the clearance
    certificate (``o_p`` from ``pmap.params["safety_offset"]``). Raises
    :class:`InvalidParameterError` / :class:`InvalidPointError` on bad input,
    :class:`CertificateError` if no path (not even the algebraic point) can be certified.
    """
    if options is None:
        options = PathOptions()
    t_all = time.perf_counter()
    if not isinstance(options, PathOptions):
        raise InvalidParameterError("options must be a PathOptions, got %r" % (options,))
    d = options.degree
    indices, portals, start, goal, polyline = _sequence_fields(sequence)
    if np.allclose(start, goal, rtol=0.0, atol=1e-9):
        raise InvalidPointError("start and goal coincide at %s: no path to plan" % (start,))
    timings: Dict[str, float] = {}
    t0 = time.perf_counter()
    corridor = build_corridor(pmap, indices, portals)
    timings["corridor_ms"] = 1e3 * (time.perf_counter() - t0)
    o_p = _safety_offset(pmap)
    deadline = t_all + options.time_limit
    extra = None
    if options.intervals == "length" and corridor.q > 1:
        extra = extra_points_by_length(corridor, d, start, goal, polyline, min_intervals=4 * d)

    def certify(problem: PathProblem, x: np.ndarray):
        P = problem.control_points(x)
        Pb = problem.bezier_points(x)
        hs, hg = problem.honoured_headings
        cert, _ = certify_path(
            Pb, d, corridor, problem.slots, problem.start, problem.goal, grid=grid,
            safety_offset=o_p, start_heading=hs, goal_heading=hg,
        )  # fmt: skip
        return P, Pb, cert

    requested = options.method
    want = (options.start_heading, options.goal_heading)
    has_heading = any(h is not None for h in want)
    # attempts: (method, headings); bezier_min falls back to bezier_guarantee, a heading
    # request that cannot be met is dropped, and last comes the algebraic point
    attempts = [(requested, want)]
    if requested == "bezier_min":
        attempts.append(("bezier_guarantee", want))
    if has_heading:
        attempts.append((attempts[-1][0], (None, None)))
    reasons: List[str] = []
    leg_notes: Dict[str, str] = {}  # end -> why its leg was shortened / the heading dropped
    method = requested
    problem = None
    result = None
    solver_status = ""
    solver_name = options.solver
    cert_ms = 0.0
    build_ms = 0.0
    solve_ms = 0.0
    for ai, (attempt, heads) in enumerate(attempts):
        if result is not None:
            break
        t0 = time.perf_counter()
        legs = plan_heading_legs(
            corridor, attempt, start, goal, heads[0], heads[1], options.heading_min_length,
            options.margin, polyline, d,
        )  # fmt: skip
        if any(h is not None for h in heads):
            leg_notes = {leg.end: leg.reason for leg in legs if leg is not None and leg.reason}
        active = any(leg is not None and leg.length is not None for leg in legs)
        if any(h is not None for h in heads) and not active:
            # no room for any requested heading: the next attempt plans without them
            if ai + 1 < len(attempts) and attempts[ai + 1][0] == attempt:
                continue
        label = attempt + (" with headings" if active else "")
        problem = build_problem(
            corridor, start, goal, d, attempt, polyline, options.margin,
            extra=None if attempt == "bezier_min" else extra, heading_legs=legs,
            smoothing=options.smoothing,
        )  # fmt: skip
        build_ms += 1e3 * (time.perf_counter() - t0)
        lost = [
            leg.reason
            for leg, kept in zip(problem.heading_legs, legs)
            if kept is not None and kept.length is not None and leg.length is None
        ]
        if lost:  # bezier_min may have too few control points: the next attempt can
            reasons.append("%s: %s" % (attempt, "; ".join(lost)))
            continue
        left = deadline - time.perf_counter()
        if ai + 1 < len(attempts):  # keep half of the budget for the next attempt
            left *= 0.5
        if left <= 0:
            reasons.append("%s: time limit reached before solving" % label)
            solver_status = "not run (time limit)"
            continue
        t0 = time.perf_counter()
        sol = solve_problem(problem, options.solver, left, options.tol)
        solve_ms += 1e3 * (time.perf_counter() - t0)
        solver_status = sol.status
        solver_name = sol.solver
        if not sol.ok:
            reasons.append(
                "%s: %s (%s)"
                % (label, "infeasible" if sol.infeasible else "solver failed", sol.status)
            )
            continue
        x, theta = _blend_into(problem, problem.snap_headings(sol.x))
        x = problem.snap_headings(x)
        t0 = time.perf_counter()
        try:
            result = (x,) + certify(problem, x)
            method = attempt
            if theta > 0:
                solver_status += "; moved %.2g toward the feasible point" % theta
        except CertificateError as exc:
            reasons.append("%s: certificate failed (%s)" % (label, exc))
        cert_ms += 1e3 * (time.perf_counter() - t0)

    if result is None:
        # the algebraic feasible point (25) of the guarantee problem
        if problem is None or problem.x_feasible is None:
            t0 = time.perf_counter()
            problem = build_problem(
                corridor, start, goal, d, "bezier_guarantee", polyline, options.margin,
                extra=extra,
            )  # fmt: skip
            build_ms += 1e3 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        try:
            result = (problem.x_feasible,) + certify(problem, problem.x_feasible)
        except CertificateError as exc:
            raise CertificateError(
                "no certified path: %s; the algebraic feasible point failed too: %s"
                % ("; ".join(reasons), exc)
            ) from exc
        finally:
            cert_ms += 1e3 * (time.perf_counter() - t0)
        method = "algebraic"

    x, P, Pb, cert = result
    honoured = problem.honoured_headings
    leg_len = [math.nan, math.nan]
    for i, (h, v) in enumerate(((honoured[0], P[1] - P[0]), (honoured[1], P[-1] - P[-2]))):
        if h is not None:
            leg_len[i] = float(np.hypot(v[0], v[1]))
    notes = []
    for i, end in enumerate(("start", "goal")):
        if want[i] is None:
            continue
        if honoured[i] is not None:  # honoured: was its leg shortened?
            if problem.heading_legs[i].reason:
                notes.append(problem.heading_legs[i].reason)
            continue
        why = leg_notes.get(end)  # no room for it, or the constrained solve failed
        if why is None or "dropped" not in why:
            why = "%s heading %.4g rad dropped: the problem with it was not solved" % (
                end, float(want[i]),
            )  # fmt: skip
        notes.append(why)
        if why not in reasons:
            reasons.append(why)
    t0 = time.perf_counter()
    pts, yaw, _ = sample_path(Pb, d, options.sample_spacing)
    length = bezier_arc_length(Pb, d)
    timings["sampling_ms"] = 1e3 * (time.perf_counter() - t0)
    timings["build_ms"] = build_ms
    timings["solve_ms"] = solve_ms
    timings["certificate_ms"] = cert_ms
    timings["total_ms"] = 1e3 * (time.perf_counter() - t_all)
    ids = np.asarray(corridor.polytope_ids, dtype=np.int64)
    return BSplinePath(
        points=pts,
        headings=yaw,
        control_points=P,
        knots=clamped_uniform_knots(P.shape[0], d),
        bezier_points=Pb,
        interval_polytopes=ids[problem.slots],
        interval_slots=problem.slots.copy(),
        degree=d,
        method=method,
        requested_method=requested,
        fallback_reason="; ".join(reasons) if reasons else None,
        cost=problem.cost(x),
        length=length,
        min_clearance=cert.min_clearance,
        solver=solver_name if method != "algebraic" else "none",
        solver_status=solver_status,
        start_heading_honoured=honoured[0] is not None,
        goal_heading_honoured=honoured[1] is not None,
        start_heading_length=leg_len[0],
        goal_heading_length=leg_len[1],
        heading_reason="; ".join(notes) if notes else None,
        timings_ms=timings,
        certificate=cert,
    )


def corridor_of(pmap, sequence) -> Corridor:
    """The :class:`~polytope_planner.path.corridor.Corridor` (transition zones, extended
    polytopes) that :func:`plan_path` uses for ``sequence``."""
    indices, portals, _, _, _ = _sequence_fields(sequence)
    return build_corridor(pmap, indices, portals)
