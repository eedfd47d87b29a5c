"""The curvature bound: the certificate's curvature and turn figures against independent
dense sampling, the linear rows' sufficient condition, planning with a bound (synthetic
corridors and the issue's aws_small_house pair), a turning radius a corridor cannot admit,
and every back-end against the Pyomo reference on curvature-constrained problems."""

import dataclasses
import functools
import json
import math

import numpy as np
import pytest
from path_cases import corner_fan_map, pyomo_rows, real_map

from polytope_planner.errors import InvalidParameterError
from polytope_planner.options import PathOptions
from polytope_planner.path import plan as pp
from polytope_planner.path import solvers
from polytope_planner.path.bezier_matrix import conversion_blocks, to_bezier
from polytope_planner.path.bspline import evaluate
from polytope_planner.path.certificate import CURVATURE_TOL, interval_curvature, max_curvature
from polytope_planner.path.curvature import (
    CURVATURE_SLACK,
    CurvatureReference,
    curvature_rows,
    reference_from_solution,
    resolve_max_curvature,
)
from polytope_planner.path.plan import plan_path
from polytope_planner.path.sampling import max_heading_change
from polytope_planner.path.solvers import solve_problem
from polytope_planner.sequence import find_sequence
from polytope_planner.testing.oracle import grid_map, guillotine_map, sample_points

#: plenty of time: the attempts do not depend on the machine's speed
SLOW = 60.0
#: every curvature attempt, whatever it costs
ALL = math.inf
#: the issue's pair on aws_small_house: a 174 degree turn within 5 cm before
ISSUE_PAIR = ((-0.425, 2.875), (-3.825, -5.125))


# ----------------------------------------------------------------------------- helpers
def dense_curvature(P, d, k=200001):
    """Max curvature of the B-spline with control points P from its own derivatives (de Boor
    evaluation, not the Bezier form) at k parameters."""
    t = np.linspace(0.0, 1.0, k)
    v1 = evaluate(P, d, t, der=1)
    v2 = evaluate(P, d, t, der=2)
    cross = np.abs(v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0])
    return float(np.max(cross / np.hypot(v1[:, 0], v1[:, 1]) ** 3))


def dense_turn(P, d, window=0.05, step=2e-4):
    """Largest heading change within ``window`` m of arc of a dense polyline of the curve:
    chord headings of points about ``step`` apart, compared pairwise by arc length."""
    t = np.linspace(0.0, 1.0, 20001)
    z = evaluate(P, d, t)
    length = float(np.hypot(*np.diff(z, axis=0).T).sum())
    t = np.linspace(0.0, 1.0, max(20001, int(length / step)))
    z = evaluate(P, d, t)
    v = np.diff(z, axis=0)
    seg = np.hypot(v[:, 0], v[:, 1])
    keep = seg > 1e-12
    psi = np.unwrap(np.arctan2(v[keep, 1], v[keep, 0]))
    s = np.concatenate([[0.0], np.cumsum(seg[keep])])[:-1]
    best, j = 0.0, 0
    for i in range(psi.size):  # psi[i] against every later chord within the window
        while j < psi.size and s[j] <= s[i] + window:
            j += 1
        part = psi[i:j]
        best = max(best, float(part.max() - part.min()))
    return best


def random_spline(rng, d, n, smooth=True):
    """Control points of a random clamped spline: a wandering curve (smooth) or noise."""
    if not smooth:
        return rng.normal(size=(n, 2))
    ang = np.cumsum(rng.uniform(-0.6, 0.6, n))
    step = rng.uniform(0.05, 0.3, n)[:, None]
    return np.cumsum(step * np.column_stack([np.cos(ang), np.sin(ang)]), axis=0)


def segments(Pb, d):
    m = (Pb.shape[0] - 1) // d
    return Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]


def u_turn_map():
    """1 m wide corridors around a wall: up column 0, across row 4, down column 2."""
    return grid_map(3, 5, blocked={(1, 0), (1, 1), (1, 2), (1, 3)})


def check_bounded(path, K):
    """A path that claims the bound: certified against it, and so by independent checks."""
    assert path.curvature_ok and path.curvature_reason is None
    assert path.curvature_limit == K
    assert path.max_curvature <= K * (1 + CURVATURE_TOL)
    cert = path.certificate
    assert "curvature" in cert.checks and cert.curvature_bound == K
    P, d = path.control_points, path.degree
    assert dense_curvature(P, d, 40001) <= K * (1 + 1e-6)
    # a curve of curvature <= K turns by at most 0.05 K within 5 cm (1e-3 rad of sampling)
    assert dense_turn(P, d) <= 0.05 * K + 1e-3


# ----------------------------------------------------------------------------- figures
@pytest.mark.parametrize("d", [2, 3, 4, 5])
@pytest.mark.parametrize("smooth", [True, False])
def test_certified_curvature_against_dense_sampling(d, smooth):
    rng = np.random.default_rng(10 * d + smooth)
    for _ in range(6):
        P = random_spline(rng, d, int(rng.integers(d + 1, 14)), smooth)
        Pb = to_bezier(P, d)
        lower, upper = interval_curvature(segments(Pb, d))
        assert np.all(lower <= upper)
        kappa = max_curvature(Pb, d)
        dense = dense_curvature(P, d)
        assert dense <= kappa * (1 + 1e-9)  # a certified upper bound
        # attained (one-sided at a knot of degree 2: within the sampling; noise has spikes)
        assert lower.max() <= dense * (1 + 1e-3) or not smooth
        if smooth:  # and tight: within the stated 0.1 % of the maximum
            assert kappa <= dense * (1 + 1.5e-3)


def _call_into(out, segs, limit):
    out.append(interval_curvature(segs, limit=limit))


@pytest.mark.parametrize("d", [2, 3, 5])
def test_interval_curvature_does_not_depend_on_the_calls_before(d):
    """The refinement the thread keeps of the last intervals (the repairs ask for one path
    with several limits) changes no bound: each call equals a call on the same intervals
    after a call on other intervals (a fresh refinement), in any order of limits, and in
    another thread."""
    import threading

    rng = np.random.default_rng(d)
    other = segments(to_bezier(random_spline(rng, d, d + 4, True), d), d)

    def fresh(segs, limit):
        interval_curvature(other)  # the thread's record is now other's
        return interval_curvature(segs, limit=limit)

    for _ in range(4):
        segs = segments(to_bezier(random_spline(rng, d, int(rng.integers(d + 3, 30)), False), d), d)
        top = fresh(segs, None)[1].max()
        limits = [None, 0.5 * top, 0.5 * top * (1 + 1e-6), 0.1 * top, None, 0.9 * top]
        want = [fresh(segs, lim) for lim in limits]
        for order in (limits, limits[::-1]):
            got = {}
            for lim in order:  # the same intervals again and again: the record is reused
                got[lim] = interval_curvature(segs, limit=lim)
            for lim, (lo, hi) in zip(limits, want):
                assert np.array_equal(got[lim][0], lo) and np.array_equal(got[lim][1], hi)
        seen = []
        t = threading.Thread(target=_call_into, args=(seen, segs, limits[3]))
        t.start()
        t.join()
        assert np.array_equal(seen[0][1], want[3][1])


def test_curvature_of_special_curves():
    # a circle's arc: exactly 1 / radius
    th = np.linspace(0.0, math.pi, 4)
    arc = 2.0 * np.array([[1.0, 0.0], [1.0, 0.5523], [0.5523, 1.0], [0.0, 1.0]])
    k = max_curvature(arc, 3)
    assert 0.49 < k < 0.52 and th.size == 4
    # a stop (d coincident control points) is unbounded; a straight line is 0
    P = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 1.0]])
    assert max_curvature(to_bezier(P, 3), 3) == math.inf
    line = np.linspace([0.0, 0.0], [3.0, 1.0], 6)
    assert max_curvature(to_bezier(line, 3), 3) == pytest.approx(0.0, abs=1e-9)
    # degree 1: a corner is unbounded, collinear points are straight
    assert max_curvature(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 1) == math.inf
    assert max_curvature(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 1) == 0.0


@pytest.mark.parametrize("d", [2, 3, 4])
def test_max_heading_change_against_a_dense_polyline(d):
    rng = np.random.default_rng(7 + d)
    for _ in range(4):
        P = random_spline(rng, d, int(rng.integers(d + 2, 12)))
        Pb = to_bezier(P, d)
        got = max_heading_change(Pb, d)
        # low by at most kappa * window / 32 (its sampling), the dense one by 1e-3 rad
        k = max_curvature(Pb, d)
        assert dense_turn(P, d) - 1e-3 - k * 0.05 / 32 <= got <= dense_turn(P, d) + 1e-3
        # never more than the curvature allows over 5 cm
        assert got <= 0.05 * max_curvature(Pb, d) + 1e-6
    # a reversal within a few millimetres is a half turn
    P = np.array([[0.0, 0.0], [1.0, 0.0], [1.003, 0.001], [1.0, 0.002], [0.0, 0.002]])
    assert max_heading_change(to_bezier(P, 3), 3) > math.radians(170)


def every_window_turn(Pb, d, window=0.05):
    """The largest heading change over every window of the samples ``max_heading_change``
    takes (``window / 32`` apart along each interval's control polygon, at least 4): brute
    force, one window after the other."""
    from polytope_planner.path.bspline import bernstein_matrix
    from polytope_planner.path.certificate import sample_intervals

    segs = segments(Pb, d)
    pts, interval, u = sample_intervals(segs, window / 32.0, min_per_interval=4)
    hodo = d * np.diff(segs, axis=1)
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, u), hodo[interval])
    psi = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    best, j = 0.0, 0
    for i in range(psi.size):
        j = max(j, i)
        while j + 1 < psi.size and s[j + 1] <= s[i] + window:
            j += 1
        best = max(best, float(np.ptp(psi[i : j + 1])))
    return best


@pytest.mark.parametrize("d", [2, 3, 5])
def test_max_heading_change_is_the_largest_turn_over_every_window(d):
    """Only intervals near a turn are sampled (the others cannot turn more within a window):
    on long legs with a few bends, hairpins and a wandering stretch, the same maximum as
    every window of every interval's samples."""
    rng = np.random.default_rng(40 + d)
    for case in range(3):
        legs = [np.array([0.0, 0.0])]
        ang = 0.0
        for _ in range(6):
            ang += rng.choice([0.3, -1.2, 2.9, 0.05]) if case < 2 else rng.uniform(-3, 3)
            n = int(rng.integers(2, 6))
            step = rng.uniform(0.05, 0.8)
            for _ in range(n):
                legs.append(legs[-1] + step * np.array([math.cos(ang), math.sin(ang)]))
        P = np.array(legs)
        if case == 1:
            P = np.vstack([P, P[-1] + random_spline(rng, d, 8)])
        Pb = to_bezier(P, d)
        for window in (0.05, 0.3):
            want = every_window_turn(Pb, d, window)
            assert max_heading_change(Pb, d, window) == pytest.approx(want, rel=1e-12, abs=1e-12)


# ----------------------------------------------------------------------------- the rows
@pytest.mark.parametrize("d", [2, 3, 5])
def test_the_rows_imply_the_bound(d):
    """Rows made from a curve's own hodograph, at the least bound they hold for: the curve
    meets them, and its curvature (dense, from de Boor) is at most that bound (the
    sufficient condition)."""
    rng = np.random.default_rng(d)
    for _ in range(12):
        P = random_spline(rng, d, int(rng.integers(d + 1, 10)))
        n = P.shape[0]
        ref = reference_from_solution(to_bezier(P, d), d, 1.0)
        need, cones = needed_bound(P, d, ref)
        assert need > 0 and np.all(cones <= 1e-9)  # inside its own cones
        rows = curvature_rows(n, d, conversion_blocks(d, n), dataclasses.replace(ref, kappa=need))
        val = np.einsum("rsc,rsc->r", rows.coef, P[rows.support])
        assert np.all(val <= rows.rhs + 1e-9 * max(1.0, float(np.abs(rows.rhs).max())))
        assert dense_curvature(P, d, 20001) <= need * (1 - CURVATURE_SLACK) * (1 + 1e-6)


def test_rows_need_degree_two_and_matching_intervals():
    P = random_spline(np.random.default_rng(1), 3, 8)
    ref = reference_from_solution(to_bezier(P, 3), 3, 5.0)
    with pytest.raises(InvalidParameterError):
        curvature_rows(9, 3, conversion_blocks(3, 9), ref)  # 6 intervals, the reference 5
    with pytest.raises(InvalidParameterError):
        reference_from_solution(to_bezier(P, 1), 1, 5.0)
    with pytest.raises(InvalidParameterError):
        CurvatureReference(0.0, ref.direction, ref.cone, ref.speed, ref.active)


# ----------------------------------------------------------------------------- options
def test_max_curvature_option():
    assert PathOptions().max_curvature is None
    assert PathOptions(max_curvature=float("inf")).max_curvature == math.inf
    for bad in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(InvalidParameterError, match="max_curvature"):
            PathOptions(max_curvature=bad)
    assert resolve_max_curvature(None, 0.2) == pytest.approx(5.0)
    assert resolve_max_curvature(None, 0.0) == math.inf  # no offset: no bound
    assert resolve_max_curvature(1.5, 0.2) == 1.5


# ----------------------------------------------------------------------------- planning
@pytest.mark.parametrize("K", [5.0, 2.0, 1.0])
def test_a_u_turn_meets_the_bound(K):
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    path = plan_path(
        pm, seq, None, PathOptions(max_curvature=K, time_limit=SLOW, curvature_budget=ALL)
    )
    check_bounded(path, K)
    without = plan_path(pm, seq, None, PathOptions(max_curvature=float("inf")))
    assert without.max_curvature > K  # the bound changed the path
    assert without.curvature_ok and without.curvature_reason is None
    assert math.isinf(without.curvature_limit)


@pytest.mark.parametrize("K", [4, 8])
def test_a_bounded_path_that_detours_through_a_fan_is_not_used(K):
    # the shortest polyline turns by 68 degrees at the apex of a fan of thin triangles; a
    # curve of radius o_p around the apex is less than 1 % longer, but the curvature attempts
    # found paths that cross the fan where it is wide: 7.5 % (K = 4) and 8 % (K = 8) longer
    pm, seq, length = corner_fan_map(K)
    opts = PathOptions(time_limit=SLOW, curvature_budget=ALL)
    path = plan_path(pm, seq, None, opts)
    assert path.curvature_limit == pytest.approx(5.0)  # 1 / o_p
    # no longer than the allowance, or than the path without the bound (its first path)
    first = plan_path(pm, seq, None, dataclasses.replace(opts, max_curvature=math.inf))
    assert path.length <= max((1.0 + pp.CURVATURE_DETOUR) * length, first.length) + 1e-9
    if path.curvature_ok:
        check_bounded(path, 5.0)
    else:  # the bounded path found is the detour: the reason says so
        assert "longer than the corridor's shortest was not used" in path.curvature_reason
    # a larger turning radius than o_p may need the detour: it is used
    wide = plan_path(pm, seq, None, dataclasses.replace(opts, max_curvature=3.0))
    assert wide.length > (1.0 + pp.CURVATURE_DETOUR) * length
    check_bounded(wide, 3.0)


def test_a_turning_radius_the_corridor_cannot_admit_is_reported():
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    # a 2 m radius in 1 m corridors
    opts = PathOptions(max_curvature=0.5, time_limit=SLOW, curvature_budget=ALL)
    path = plan_path(pm, seq, None, opts)
    assert not path.curvature_ok and path.max_curvature > 0.5
    assert "max curvature 0.5 1/m (turning radius 2 m) not met" in path.curvature_reason
    assert "curvature rows" in path.curvature_reason  # what was tried
    # still a certified path of the requested method; the method fall-back says nothing
    assert path.method == "bezier_guarantee" and path.fallback_reason is None
    assert path.certificate.containment_violation <= 1e-9
    # it does not claim the bound (a homotopy step's path claims its own, larger one)
    cert = path.certificate
    assert not cert.curvature_bound <= 0.5 and ("curvature" in cert.checks) == (
        cert.curvature_bound > 0
    )
    assert path.record.curvature_attempts and not path.record.curvature_ok
    # the path of least curvature among those tried, its figure the certificate's
    assert path.max_curvature == path.certificate.max_curvature
    tried = [a.max_curvature for a in path.record.curvature_attempts if a.outcome == "certified"]
    assert all(path.max_curvature <= k for k in tried)


def test_guillotine_corridors_meet_the_bound_when_they_say_so():
    met = 0
    for seed in range(4):
        rng = np.random.default_rng(seed)
        pm = guillotine_map(rng)
        pts = sample_points(pm, 4, rng)
        for i in range(2):
            seq = find_sequence(pm, pts[2 * i], pts[2 * i + 1])
            if seq.q < 2:
                continue
            path = plan_path(
                pm, seq, None, PathOptions(max_curvature=5.0, time_limit=SLOW, curvature_budget=ALL)
            )
            assert path.max_curvature == path.certificate.max_curvature
            if path.curvature_ok:
                check_bounded(path, 5.0)
                met += 1
            else:
                assert path.curvature_reason
    assert met >= 4


@pytest.mark.parametrize("method", ["bezier_guarantee", "bspline_guarantee", "bezier_min"])
def test_other_methods_and_headings_with_a_bound(method):
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    opts = PathOptions(
        method=method, max_curvature=2.0, start_heading=0.3, time_limit=SLOW, curvature_budget=ALL
    )
    path = plan_path(pm, seq, None, opts)
    assert path.max_curvature == path.certificate.max_curvature
    if path.curvature_ok:
        check_bounded(path, 2.0)
    else:
        assert path.curvature_reason.startswith("max curvature 2 1/m")


def test_degree_one_says_why():
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    path = plan_path(pm, seq, None, PathOptions(degree=1, max_curvature=5.0))
    assert not path.curvature_ok and path.max_curvature == math.inf
    assert "degree 1" in path.curvature_reason


@pytest.mark.parametrize("intervals", ["paper", "length"])
def test_the_issue_pair_has_no_near_reversal(intervals):
    grid, pm = real_map("aws_small_house")
    seq = find_sequence(pm, *ISSUE_PAIR)
    opts = PathOptions(time_limit=SLOW, curvature_budget=ALL, intervals=intervals)
    K = resolve_max_curvature(None, pm.safety_offset)
    assert K == pytest.approx(1.0 / pm.safety_offset)
    # the issue's path (the paper's layout and sets, no bound) nearly reversed, by 174
    # degrees within 5 cm; with the corridor's sets of both directions alike it turns smoothly
    # even without the bound
    old = dataclasses.replace(opts, max_curvature=float("inf"), intervals="paper")
    before = plan_path(pm, seq, grid, old)
    assert dense_turn(before.control_points, before.degree) < math.radians(30)
    path = plan_path(pm, seq, grid, opts)
    check_bounded(path, K)
    assert path.max_heading_change <= 0.05 * K + 1e-9  # at most 14.3 degrees in 5 cm
    assert path.min_clearance >= pm.safety_offset - grid.resolution - 1e-9
    assert path.length <= 1.02 * seq.length


def test_the_curvature_budget_stops_the_attempts_after_the_first_repair():
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    every = PathOptions(max_curvature=0.5, time_limit=SLOW, curvature_budget=ALL)
    path = plan_path(pm, seq, None, every)
    assert len(path.record.curvature_attempts) > 1
    assert not any("budget" in n for n in path.record.curvature_notes)
    path = plan_path(pm, seq, None, dataclasses.replace(every, curvature_budget=0.0))
    assert len(path.record.curvature_attempts) == 1  # the first repair only
    assert not path.curvature_ok and "time budget is spent" in path.curvature_reason
    assert path.certificate.containment_violation <= 1e-9


@pytest.mark.parametrize("solver", ["ipm", "ipopt"])
def test_curvature_attempts_use_the_curvature_solver(solver):
    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    opts = PathOptions(
        max_curvature=2.0, time_limit=SLOW, curvature_budget=ALL, curvature_solver=solver
    )
    path = plan_path(pm, seq, None, opts)
    check_bounded(path, 2.0)
    assert path.record.attempts[0].solver == "ipopt"  # the path itself: ``solver``
    tried = [a for a in path.record.curvature_attempts if a.solver is not None]
    assert tried and all(a.solver == solver for a in tried)


def test_the_result_mapping_has_the_curvature_fields():
    from polytope_planner.results import query_to_dict

    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    path = plan_path(pm, seq, None, PathOptions(degree=1, max_curvature=5.0))

    class Result:  # the fields query_to_dict reads
        sequence, timings_ms, path_options = seq, {}, PathOptions(max_curvature=5.0)

    Result.path = path
    d = query_to_dict(Result)
    assert d["curvature_limit"] == 5.0 and d["curvature_ok"] is False
    assert d["max_curvature"] == "inf" and "degree 1" in d["curvature_reason"]
    assert d["max_heading_change"] == pytest.approx(path.max_heading_change)
    keys = ("curvature_limit", "max_curvature", "curvature_ok", "curvature_reason")
    json.dumps({k: d[k] for k in keys + ("max_heading_change",)}, allow_nan=False)
    unbounded = dataclasses.replace(path, curvature_limit=math.inf)
    Result.path = unbounded
    assert query_to_dict(Result)["curvature_limit"] is None


# ----------------------------------------------------------------------------- back-ends
def needed_bound(P, d, ref):
    """The least K for which the control points P meet the rows of ``ref`` (rows are
    ``g - K' (2 w tD - w^2) <= 0`` with ``K' = (1 - slack) K``, linear in K)."""
    n = P.shape[0]
    blocks = conversion_blocks(d, n)
    vals = []
    for K in (1.0, 2.0):
        r = curvature_rows(n, d, blocks, dataclasses.replace(ref, kappa=K))
        vals.append(np.einsum("rsc,rsc->r", r.coef, P[r.support]) - r.rhs)
    slope = vals[1] - vals[0]
    base = vals[0] - slope
    bend = slope != 0
    return float(np.max(-base[bend] / slope[bend])) / (1.0 - CURVATURE_SLACK), base[~bend]


@functools.lru_cache(maxsize=None)
def curvature_problems():
    """Problems with curvature rows: a repair with held control points that plan_path solved,
    and one with every control point free and rows on every interval, made from the path
    without the bound at 0.8 of the bound its own rows need (the rows bind)."""
    from polytope_planner.path.corridor import build_corridor
    from polytope_planner.path.problem import ProblemSpec, build_problem

    pm = u_turn_map()
    seq = find_sequence(pm, (0.5, 0.5), (2.5, 0.5))
    seen = []
    original = pp.solve_problem

    def record(problem, *args):
        res = original(problem, *args)
        if problem.curvature is not None and res.ok:
            seen.append(problem)
        return res

    pp.solve_problem = record
    try:
        opts = PathOptions(
            max_curvature=2.0, time_limit=SLOW, curvature_budget=ALL, weighting="uniform"
        )
        path = plan_path(pm, seq, None, opts)
    finally:
        pp.solve_problem = original
    assert seen and path.curvature_ok
    held = seen[-1]
    assert held.free.size < held.n - 2  # a repair: some control points held
    cor = build_corridor(pm, seq.indices, seq.portals)
    plain = build_problem(cor, seq.start, seq.goal, ProblemSpec(smoothing=0.1), seq.polyline)
    x0 = solve_problem(plain, "ipopt").x
    P0 = plain.control_points(x0)
    ref = reference_from_solution(to_bezier(P0, 3), 3, 1.0)
    need, cones = needed_bound(P0, 3, ref)
    assert np.all(cones <= 1e-9)  # x0 is inside its own cones
    ref = dataclasses.replace(ref, kappa=0.8 * need)
    full = build_problem(cor, seq.start, seq.goal, ProblemSpec(smoothing=0.1, curvature=ref))
    full.x_guess = full.variables(P0)
    assert full.free.size == full.n - 2
    return held, full


@pytest.mark.parametrize("which", [0, 1])
# pyomo_highs is not among them: HiGHS's QP active set through Pyomo's interface stalls on the
# repair problems' degenerate bend rows (right-hand sides of 2e-10), and how depends on 1e-16
# round-off of the planned path: a degeneracy error ("cannot find non-active constraint to
# leave basis"), an answer 3e-7 outside a row, or cycling until the time limit (60 s), each
# seen after unrelated changes. highspy on the same direct matrices ("highs") stays here, and
# pyomo_highs is checked against the reference on the path problems in test_solvers.py.
@pytest.mark.parametrize("solver", ["ipopt", "ipm", "highs", "piqp"])
def test_backends_match_the_pyomo_reference_with_curvature_rows(which, solver):
    reason = solvers.solver_unavailable(solver) or solvers.solver_unavailable("pyomo_ipopt")
    if reason:
        pytest.skip(reason)
    problem = curvature_problems()[which]
    ref = solve_problem(problem, "pyomo_ipopt", time_limit=SLOW)
    assert ref.ok, ref.status
    assert problem.max_violation(ref.x) <= 1e-8
    got = solve_problem(problem, solver, time_limit=SLOW)
    assert got.ok, (solver, got.status)
    assert problem.cost(got.x) == pytest.approx(problem.cost(ref.x), rel=1e-6), solver
    assert problem.max_violation(got.x) <= 1e-8
    assert problem.curvature is not None and problem.curvature.rhs.size > 0


@pytest.mark.parametrize("which", [0, 1])
def test_pyomo_model_equals_the_direct_matrices_with_curvature_rows(which):
    pytest.importorskip("pyomo.environ")

    from polytope_planner.path.solvers.pyomo_model import build_pyomo_model

    problem = curvature_problems()[which]
    model = build_pyomo_model(problem)
    k = problem.free.size
    index = {id(model.P[int(i), c]): r + c * k for r, i in enumerate(problem.free) for c in (0, 1)}

    A1, b1 = pyomo_rows(model.inside, index, 2 * k)
    A2, b2 = pyomo_rows(model.bend, index, 2 * k)
    assert A2.shape[0] == problem.curvature.rhs.size > 0
    np.testing.assert_allclose(np.vstack([A1, A2]), problem.A_in.toarray(), atol=1e-12)
    np.testing.assert_allclose(np.concatenate([b1, b2]), problem.b_in, atol=1e-9)
