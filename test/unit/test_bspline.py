"""Clamped uniform B-splines, their Bezier form and the cost Gram matrix (paper (9)-(17))."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from polytope_planner.errors import InvalidParameterError
from polytope_planner.path import bspline as bs
from polytope_planner.path.bezier_matrix import to_bezier

DEGREES = range(1, 6)


def scipy_spline(P, d):
    return BSpline(bs.clamped_uniform_knots(len(P), d), P, d)


@pytest.mark.parametrize("d", DEGREES)
def test_knots_are_clamped_uniform(d):
    n = d + 4
    k = bs.clamped_uniform_knots(n, d, 2.0, 5.0)
    assert k.shape == (n + d + 1,)
    assert np.all(k[: d + 1] == 2.0) and np.all(k[-d - 1 :] == 5.0)
    interior = k[d : n + 1]
    np.testing.assert_allclose(np.diff(interior), 3.0 / (n - d), rtol=1e-14)


@pytest.mark.parametrize("bad", [0, 6, 9, -1, 2.5, True, "3", None])
def test_bad_degree_is_rejected(bad):
    with pytest.raises(InvalidParameterError, match="degree"):
        bs.clamped_uniform_knots(8, bad)


def test_too_few_control_points_is_rejected():
    with pytest.raises(InvalidParameterError, match=">= degree"):
        bs.clamped_uniform_knots(3, 3)
    with pytest.raises(InvalidParameterError):
        bs.evaluate(np.zeros((3, 2)), 3, [0.5])


@pytest.mark.parametrize("d", DEGREES)
@pytest.mark.parametrize("extra", [0, 1, 2, 7, 30])
def test_evaluation_and_derivatives_match_scipy(d, extra):
    rng = np.random.default_rng(10 * d + extra)
    n = d + 1 + extra
    P = rng.normal(scale=5.0, size=(n, 2))
    t = np.concatenate([np.linspace(0.0, 1.0, 257), rng.uniform(0, 1, 100), [0.0, 1.0]])
    ref = scipy_spline(P, d)
    for der in range(0, d + 1):
        np.testing.assert_allclose(
            bs.evaluate(P, d, t, der=der), ref.derivative(der)(t) if der else ref(t), atol=1e-9
        )
    assert np.abs(bs.evaluate(P, d, t) - ref(t)).max() < 1e-12 * max(1.0, np.abs(P).max())
    np.testing.assert_array_equal(bs.evaluate(P, d, [0.0, 1.0]), P[[0, -1]])  # (12)


@pytest.mark.parametrize("d", DEGREES)
def test_basis_is_a_partition_of_unity(d):
    t = np.linspace(0, 1, 101)
    B = bs.basis_matrix(t, d + 5, d)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-14)
    assert B.min() >= 0.0


@pytest.mark.parametrize("d", DEGREES)
def test_bezier_pieces_and_derivative(d):
    rng = np.random.default_rng(d)
    P = rng.normal(size=(d + 6, 2))
    Pb = to_bezier(P, d)
    t = np.linspace(0.0, 1.0, 301)
    ref = scipy_spline(P, d)
    assert np.abs(bs.bezier_evaluate(Pb, d, t) - ref(t)).max() < 1e-12
    assert np.abs(bs.bezier_derivative_evaluate(Pb, d, t) - ref.derivative()(t)).max() < 1e-9
    B = bs.bernstein_matrix(d, t)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-14)


def quadrature_cost(P, d, points=40):
    """int_0^1 |z'|^2 by scipy and a high-order Gauss rule per interval."""
    n = len(P)
    m = n - d
    x, w = np.polynomial.legendre.leggauss(points)
    t = np.concatenate([(j + 0.5 * (x + 1)) / m for j in range(m)])
    wt = np.tile(0.5 * w / m, m)
    v = scipy_spline(P, d).derivative()(t)
    return float(wt @ (v**2).sum(axis=1))


@pytest.mark.parametrize("d", DEGREES)
@pytest.mark.parametrize("extra", [0, 3, 20])
def test_cost_matrix_is_the_exact_energy(d, extra):
    rng = np.random.default_rng(100 + 10 * d + extra)
    n = d + 1 + extra
    P = rng.normal(size=(n, 2))
    H = bs.cost_matrix(n, d)
    cost = float(np.einsum("ic,ij,jc->", P, H, P))
    assert cost == pytest.approx(quadrature_cost(P, d), rel=1e-12)
    np.testing.assert_allclose(H, H.T, atol=0)
    assert np.abs(H @ np.ones(n)).max() < 1e-9 * np.abs(H).max()  # constants cost nothing
    assert np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()
    # banded: P_i and P_j interact only when their supports overlap
    i, j = np.nonzero(H)
    assert np.abs(i - j).max() <= d


@pytest.mark.parametrize("d", DEGREES)
@pytest.mark.parametrize("extra", [0, 3, 20])
def test_smoothness_matrix_is_the_exact_second_derivative_energy(d, extra):
    rng = np.random.default_rng(200 + 10 * d + extra)
    n = d + 1 + extra
    P = rng.normal(size=(n, 2))
    H2 = bs.smoothness_matrix(n, d)
    # exact quadrature of |z''|^2: Gauss-Legendre on every knot interval (z'' is a polynomial)
    m = n - d
    x, w = np.polynomial.legendre.leggauss(d + 1)
    t = ((np.arange(m)[:, None] + 0.5 * (x[None, :] + 1)) / m).ravel()
    wt = np.tile(0.5 * w / m, m)
    v = bs.evaluate(P, d, t, der=2)
    ref = float(wt @ (v**2).sum(axis=1))
    got = float(np.einsum("ic,ij,jc->", P, H2, P))
    assert got == pytest.approx(ref, rel=1e-10, abs=1e-12)
    np.testing.assert_allclose(H2, H2.T, atol=0)
    assert np.abs(H2 @ np.ones(n)).max() <= 1e-9 * max(1.0, np.abs(H2).max())  # constants
    assert np.linalg.eigvalsh(H2).min() > -1e-9 * max(1.0, np.abs(H2).max())
    i, j = np.nonzero(H2)
    if i.size:
        assert np.abs(i - j).max() <= d


def test_cost_of_a_uniform_straight_segment():
    # evenly spaced collinear control points: constant speed |P_n - P_1|, cost = length^2
    for d in DEGREES:
        P = np.linspace([1.0, 2.0], [4.0, 6.0], d + 1)
        cost = float(np.einsum("ic,ij,jc->", P, bs.cost_matrix(d + 1, d), P))
        assert cost == pytest.approx(25.0, rel=1e-12)
        assert bs.bezier_arc_length(to_bezier(P, d), d) == pytest.approx(5.0, rel=1e-12)


@given(
    d=st.integers(1, 5),
    extra=st.integers(0, 12),
    seed=st.integers(0, 2**32 - 1),
)
def test_arc_length_matches_dense_polyline(d, extra, seed):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(d + 1 + extra, 2))
    Pb = to_bezier(P, d)
    L = bs.bezier_arc_length(Pb, d)
    if d == 1:  # the control polygon itself
        assert L == pytest.approx(np.linalg.norm(np.diff(P, axis=0), axis=1).sum(), rel=1e-14)
        return
    t = np.linspace(0, 1, 20001)
    pts = scipy_spline(P, d)(t)
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert L >= chord * (1 - 1e-9)
    assert L == pytest.approx(chord, rel=2e-4)
    # no longer than its Bézier control polygon (the shortcut of plan._Run._short)
    assert L <= np.linalg.norm(np.diff(Pb, axis=0), axis=1).sum() * (1 + 1e-12)


@pytest.mark.parametrize("d", [1, 2, 3, 5])
def test_weighted_cost_is_the_weighted_sum_of_the_interval_integrals(d):
    from polytope_planner.path.bspline import weighted_cost_matrix

    rng = np.random.default_rng(d)
    n = d + 6
    m = n - d
    P = rng.normal(size=(n, 2))
    w = rng.uniform(0.2, 3.0, m)
    np.testing.assert_allclose(weighted_cost_matrix(n, d, np.ones(m)), bs.cost_matrix(n, d))
    # dense midpoint quadrature of |z'|^2 on each interval, independently of the Gram matrix
    total = 0.0
    for j in range(m):
        t = (j + (np.arange(4000) + 0.5) / 4000) / m
        dz = bs.evaluate(P, d, t, der=1)
        total += w[j] * np.mean(np.sum(dz**2, axis=1)) / m
    got = float(np.einsum("ic,ij,jc->", P, weighted_cost_matrix(n, d, w), P))
    assert got == pytest.approx(total, rel=1e-6)
    with pytest.raises(InvalidParameterError):
        weighted_cost_matrix(n, d, np.ones(m - 1))
    with pytest.raises(InvalidParameterError):
        weighted_cost_matrix(n, d, -np.ones(m))
