"""The certificate's batched routines against the plain ones they replace: the curvature
refinement (several depths per batch, its record walked by position) against a depth-by-depth
refinement written here, bit for bit; the de Casteljau halves against a stack of the
de Casteljau columns and against evaluation; the least clearance through the one-look-up
cell bound against brute force; the union figure against every sample's distance."""

import math

import numpy as np
import pytest
from path_cases import rung_map, sequence
from test_gridmap import adversarial_points, brute_clearance_cells

from polytope_planner.maps.gridmap import GridMap
from polytope_planner.path import certificate as C
from polytope_planner.path.bezier_matrix import to_bezier
from polytope_planner.path.bspline import bernstein_matrix
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.plan import plan_path


# ----------------------------------------------------------------------------- helpers
def stacked_halves(pieces):
    """The halves of each piece by a stack of the de Casteljau columns (left, right)."""
    d = pieces.shape[1] - 1
    left, right, cur = [pieces[:, 0]], [pieces[:, -1]], pieces
    for _ in range(d):
        cur = 0.5 * (cur[:, 1:] + cur[:, :-1])
        left.append(cur[:, 0])
        right.append(cur[:, -1])
    L = np.stack(left, axis=1)
    R = np.stack(right[::-1], axis=1)
    return np.stack([L, R], axis=1).reshape(-1, d + 1, pieces.shape[2])


def depth_by_depth(segs, rtol=C.CURVATURE_RTOL, max_depth=40, limit=None):
    """The curvature refinement one depth at a time, with no record: the open pieces of a
    depth halved (:func:`stacked_halves`) and bounded together, as the module docstring
    states it."""
    m = segs.shape[0]
    at, pub = C._piece_bounds(segs, 9)
    pieces, owner = segs, np.arange(m)
    lower, upper = at.max(axis=1), np.zeros(m)
    scale = max(float(np.abs(segs - segs[:, :1]).max()), 1e-300)
    for _ in range(max_depth):
        top = float(lower.max()) if limit is None else min(float(lower.max()), limit)
        size = np.abs(pieces - pieces[:, :1]).max(axis=(1, 2))
        open_ = (pub > (1 + rtol) * top) & (pub > (1 + rtol) * lower[owner])
        open_ &= (pub > C.CURVATURE_ATOL) & (size > 1e-12 * scale)
        np.maximum.at(upper, owner[~open_], pub[~open_])
        if not open_.any() or open_.sum() > C.MAX_PIECES_PER_INTERVAL * m + 256:
            np.maximum.at(upper, owner[open_], pub[open_])
            pieces = pieces[:0]
            break
        owner = np.repeat(owner[open_], 2)
        pieces = stacked_halves(pieces[open_])
        at, pub = C._piece_bounds(pieces, 3)
        np.maximum.at(lower, owner, at.max(axis=1))
    if pieces.shape[0]:
        np.maximum.at(upper, owner, pub)
    return lower, np.maximum(upper, lower)


def random_segments(rng, d, smooth):
    """The Bézier intervals of a random clamped spline (wandering or noise; some with
    repeated control points: stops)."""
    n = int(rng.integers(d + 1, 16))
    if smooth:
        ang = np.cumsum(rng.uniform(-0.8, 0.8, n))
        P = np.cumsum(rng.uniform(0.02, 0.4, n)[:, None] * np.c_[np.cos(ang), np.sin(ang)], 0)
    else:
        P = rng.normal(size=(n, 2))
    if rng.random() < 0.3:
        k = int(rng.integers(0, n - 1))
        P[k + 1] = P[k]  # a repeated control point
    Pb = to_bezier(P, d)
    m = (Pb.shape[0] - 1) // d
    return Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]


def _rounds_by_batch() -> bool:
    """Whether this numpy's matrix products round a row differently with the rows around it
    (numpy 1.17's do, by an ulp, in the sample curvatures of :func:`_piece_bounds`; the
    refinement has always bounded pieces in batches of varying size)."""
    rng = np.random.default_rng(0)
    for d in (2, 3, 4, 5):
        p = rng.normal(size=(64, d + 1, 2))
        whole = C._piece_bounds(p, 3)
        for k in range(0, 64, 7):
            one = C._piece_bounds(np.ascontiguousarray(p[k : k + 3]), 3)
            if not all(np.array_equal(a[k : k + 3], b) for a, b in zip(whole, one)):
                return True
    return False


#: bit for bit where the products do not depend on the batch, else to 1e-13 relative
ROUNDS_BY_BATCH = _rounds_by_batch()


def same(got, want) -> bool:
    if np.array_equal(got, want):
        return True
    return ROUNDS_BY_BATCH and np.allclose(got, want, rtol=1e-13, atol=0.0)


def fresh(segs, **kw):
    """``interval_curvature`` with no record of earlier calls."""
    C._LAST_REFINEMENT.tree = None
    return C.interval_curvature(segs, **kw)


# ----------------------------------------------------------------------------- halves
@pytest.mark.parametrize("d", [1, 2, 3, 4, 5])
def test_halves_are_the_de_casteljau_halves(d):
    rng = np.random.default_rng(d)
    pieces = rng.normal(size=(17, d + 1, 2))
    got = C._halves(pieces)
    assert np.array_equal(got, stacked_halves(pieces))  # the same averages, bit for bit
    u = np.linspace(0.0, 1.0, 11)
    B = bernstein_matrix(d, u)
    whole = np.einsum("kr,nrc->nkc", bernstein_matrix(d, 0.5 * u), pieces)
    right = np.einsum("kr,nrc->nkc", bernstein_matrix(d, 0.5 + 0.5 * u), pieces)
    assert np.allclose(np.einsum("kr,nrc->nkc", B, got[0::2]), whole, atol=1e-12)
    assert np.allclose(np.einsum("kr,nrc->nkc", B, got[1::2]), right, atol=1e-12)


# -------------------------------------------------------------------------- refinement
@pytest.mark.parametrize("d", [2, 3, 4, 5])
@pytest.mark.parametrize("smooth", [True, False])
def test_refinement_equals_the_depth_by_depth_one(d, smooth, monkeypatch):
    """Bit for bit (:func:`same`), whatever the depths batched ahead, with limits and depth
    caps, on fresh records and on one record reused by calls of several limits (any
    order)."""
    rng = np.random.default_rng(100 * d + smooth)
    for ahead in (0, 8, C.LOOKAHEAD_PIECES, 4096):
        monkeypatch.setattr(C, "LOOKAHEAD_PIECES", ahead)
        for _ in range(2):
            segs = random_segments(rng, d, smooth)
            top = float(depth_by_depth(segs)[1].max())
            calls = [{}, {"limit": 0.3 * top}, {"max_depth": 0}, {"max_depth": 3}]
            calls += [{"limit": 0.9 * top, "max_depth": 5}, {"rtol": 1e-4, "max_depth": 12}]
            calls += [{"limit": 0.0, "max_depth": 6}]
            want = [depth_by_depth(segs, **kw) for kw in calls]
            for kw, (lo, hi) in zip(calls, want):
                got = fresh(segs, **kw)
                assert same(got[0], lo) and same(got[1], hi), kw
            for order in (calls, calls[::-1]):  # the record of the same intervals reused
                for kw in order:
                    got = C.interval_curvature(segs, **kw)
                    lo, hi = want[calls.index(kw)]
                    assert same(got[0], lo) and same(got[1], hi), kw


def test_refinement_bounds_the_sampled_curvature():
    """Independently of the refinement's bookkeeping: every upper bound is at least the
    curvature of its interval at 2001 parameters, the lower bound at most it (to round-off)."""
    rng = np.random.default_rng(5)
    u = np.linspace(0.0, 1.0, 2001)
    for d in (2, 3, 5):
        for _ in range(5):
            segs = random_segments(rng, d, True)
            lo, hi = fresh(segs)
            D = d * np.diff(segs, axis=1)
            E = (d - 1) * np.diff(D, axis=1)
            v1 = np.einsum("kr,nrc->nkc", bernstein_matrix(d - 1, u), D)
            v2 = np.einsum("kr,nrc->nkc", bernstein_matrix(d - 2, u), E)
            cross = np.abs(v1[..., 0] * v2[..., 1] - v1[..., 1] * v2[..., 0])
            with np.errstate(divide="ignore", invalid="ignore"):
                kappa = np.nanmax(cross / np.hypot(v1[..., 0], v1[..., 1]) ** 3, axis=1)
            assert np.all(kappa <= hi * (1 + 1e-9)) and np.all(lo <= hi)


# ----------------------------------------------------------------------------- clearance
@pytest.mark.parametrize("seed, density", [(0, 0.02), (1, 0.1), (2, 0.35)])
def test_cell_bound_is_below_the_four_centre_bound_and_the_exact_clearance(seed, density):
    rng = np.random.default_rng(seed)
    occ = rng.random((21, 27)) < density
    g = GridMap(occ, np.zeros_like(occ), 0.05, (0.3, -0.2, 0.7))
    pts = np.vstack([rng.uniform([-2, -2], [29, 23], (3000, 2)), adversarial_points(occ, rng)])
    pts = np.vstack([pts, [[np.nan, 1.0], [1.0, np.inf], [27.0, 21.0], [0.0, 0.0]]])
    exact = brute_clearance_cells(occ, pts)
    cell = g.cell_clearance_lower_bound_cells(pts)
    four = g.clearance_lower_bound_cells(pts)
    assert cell.shape == (len(pts),)
    assert np.all(cell <= four) and np.all(cell <= exact)
    inside = np.all(np.isfinite(pts), axis=1)
    inside &= (pts[:, 0] >= 0) & (pts[:, 0] < 27) & (pts[:, 1] >= 0) & (pts[:, 1] < 21)
    assert np.all(np.isfinite(cell[inside])) and np.all(np.isneginf(cell[~inside]))


@pytest.mark.parametrize("seed, density", [(3, 0.05), (4, 0.3)])
def test_least_clearance_against_brute_force_on_dense_boundaries(seed, density):
    """Dense boundaries send points past the 4 nearest centres (and the 16): the minimum and
    its first point are brute force's, also with points outside the grid or not finite."""
    rng = np.random.default_rng(seed)
    occ = rng.random((30, 40)) < density
    g = GridMap(occ, np.zeros_like(occ), 0.1, (1.0, 2.0, -0.4))
    for k in range(30):
        a, b = rng.uniform([-1, -1], [41, 31], (2, 2))
        n = int(np.hypot(*(b - a)) / 0.5) + 2
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        if k % 5 == 0:
            pts[int(rng.integers(0, n))] = np.nan
        exact = brute_clearance_cells(occ, pts)
        assert np.allclose(g.clearance_cells(pts), exact, atol=1e-12)
        m, i = g.min_clearance_cells(pts)
        want = g.clearance_cells(pts)
        assert m == want.min() and i == int(np.argmin(want))
        assert abs(m - exact.min()) <= 1e-12


# ----------------------------------------------------------------------------- union
def test_union_figure_is_the_largest_distance_of_every_sample():
    pm, s, g = rung_map(4, 6)
    seq = sequence(pm, range(4), s, g)
    path = plan_path(pm, seq)
    cor = build_corridor(pm, seq.indices)
    slots = path.interval_slots
    cert, _ = C.certify_path(path.bezier_points, 3, cor, slots, s, g)
    d = 3
    Pb = path.bezier_points
    m = (Pb.shape[0] - 1) // d
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    spacing = max(1e-3, 0.01 * float(np.ptp(Pb, axis=0).max() + 1e-9))
    pts, interval, _ = C.sample_intervals(segs, spacing)
    rows = max(P.b.size for P in cor.polytopes)

    def violation(P, p):  # the half-space measure; a padded row 0 <= 1 adds -1
        v = float(np.max(P.A @ p - P.b))
        return max(v, -1.0) if P.b.size < rows else v

    dist = []
    for p, j in zip(pts, interval):
        k = int(slots[j])
        own, other = cor.polytopes[k], cor.polytopes[cor.neighbour(k)]
        dist.append(min(violation(own, p), violation(other, p)))
    assert math.isclose(cert.union_violation, max(dist), rel_tol=0, abs_tol=1e-12)
    assert cert.union_violation <= C.UNION_TOL
