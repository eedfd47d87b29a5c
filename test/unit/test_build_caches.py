"""The cached layouts of the QP build and of the interior point equal their plain forms.

``problem._held_parts`` (a repair's objective from the cached interior pattern),
``problem._algebraic_slots`` (the rows of the algebraic point (25)),
``problem._guarantee_layout``, ``problem._bezier_points`` (the Bezier points' rows),
``problem._segment_lengths`` and the interior point's cached index arrays
(``ipm._band_entries``, ``ipm._segment_pairs``, ``ipm._interleaving``) are checked
against loops, dense matrices or numpy's own functions computed here.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from polytope_planner.errors import InvalidParameterError
from polytope_planner.path import problem as problem_module
from polytope_planner.path.bezier_matrix import to_bezier
from polytope_planner.path.bspline import CostTerms, cost_terms, smoothness_terms
from polytope_planner.path.layout import control_layout, layout_slots
from polytope_planner.path.solvers import ipm


def _terms(n, d, smooth, rng):
    terms = cost_terms(n, d, 0.5 + rng.random(n - d))
    if smooth:
        extra = smoothness_terms(n, d).scaled(0.37)
        terms = CostTerms(
            np.concatenate([terms.first, extra.first]),
            np.concatenate([terms.wt, extra.wt]),
            np.vstack([terms.V, extra.V]),
        )
    return terms


def _dense_objective(n, terms, held, free):
    """``(A, b, c)`` of ``sum_c x_c^T A x_c + b . x + c`` with the free points ``x`` and
    the others at ``held``: the dense matrix of the terms, summed term by term."""
    H = np.zeros((n, n))
    for first, wt, v in zip(terms.first, terms.wt, terms.V):
        idx = first + np.arange(v.size)
        H[np.ix_(idx, idx)] += wt * np.outer(v, v)
    fixed = np.setdiff1d(np.arange(n), free)
    A = H[np.ix_(free, free)]
    b = np.concatenate([2.0 * H[np.ix_(free, fixed)] @ held[fixed, c] for c in range(2)])
    c = sum(float(held[fixed, c] @ H[np.ix_(fixed, fixed)] @ held[fixed, c]) for c in range(2))
    return A, b, c


@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize("hold", [(4,), (1, 2, 7), (5, 6, 8, 9)])
def test_held_parts_equal_the_dense_objective(smooth, hold):
    """A repair's objective from the cached pattern (some interior control points held):
    the block, the linear part and the constant equal the dense forms, its CSC arrays are
    sorted, and it equals the general split of the terms entry by entry."""
    n, d = 12, 3
    rng = np.random.default_rng(len(hold) + 10 * smooth)
    terms = _terms(n, d, smooth, rng)
    free = np.setdiff1d(np.arange(1, n - 1), hold)
    held = rng.normal(size=(n, 2))
    got = problem_module._held_parts(n, d, terms, smooth, free)
    (data, indices, indptr), (mi, mc, mv), (fr, fc, fv) = got
    k = free.size
    block = sp.csc_matrix((data, indices, indptr), shape=(k, k))
    assert block.has_sorted_indices and (data != 0.0).all()
    A, b, c = _dense_objective(n, terms, held, free)
    np.testing.assert_allclose(block.toarray(), 2.0 * A, rtol=1e-12, atol=1e-12)
    lin = np.concatenate(
        [2.0 * np.bincount(mi, weights=mv * held[mc, i], minlength=k) for i in range(2)]
    )
    np.testing.assert_allclose(lin, b, rtol=1e-12, atol=1e-12)
    const = float(np.sum(fv * np.einsum("rc,rc->r", held[fr], held[fc])))
    assert const == pytest.approx(c, rel=1e-12, abs=1e-12)
    want = problem_module._objective_parts(n, terms, free)
    (wd, wi, wp) = want[0]
    assert np.array_equal(indices, wi) and np.array_equal(indptr, wp)
    np.testing.assert_allclose(data, wd, rtol=1e-13)
    for g, w in zip(got[1:], want[1:]):
        for a, bb in zip(g, w):
            np.testing.assert_allclose(a, bb, rtol=1e-13)


def test_held_parts_refuse_other_terms():
    """Terms that are not the pattern's (the smoothness terms missing or added) give None:
    the general route then."""
    n, d = 10, 3
    terms = _terms(n, d, False, np.random.default_rng(0))
    free = np.array([2, 3, 5, 6, 7])
    assert problem_module._held_parts(n, d, terms, True, free) is None


def test_algebraic_slots_equal_a_loop():
    """The rows of the algebraic point: ``P_1``, then per polytope its extra points and the
    ``d`` points of its transition, then ``P_n``; each extra point's fraction of its
    segment is ``(j + 1) / (e + 1)``; the arrays are read-only."""
    d, e = 3, (2, 0, 1, 3)
    total, at, (k, row, f) = problem_module._algebraic_slots(d, e)
    want_at, want_k, want_row, want_f = [], [], [], []
    r = 1
    for poly, extra in enumerate(e):
        for j in range(extra):
            want_k.append(poly)
            want_row.append(r)
            want_f.append((j + 1) / (extra + 1))
            r += 1
        if poly < len(e) - 1:
            want_at.extend(range(r, r + d))
            r += d
    assert total == r + 1
    assert at.tolist() == want_at and k.tolist() == want_k and row.tolist() == want_row
    np.testing.assert_array_equal(f, want_f)
    assert not any(a.flags.writeable for a in (at, k, row, f))


def test_algebraic_points_refuse_extras_of_another_length():
    """``extra`` must give one number per polytope."""

    class _Corridor:
        q = 3

    with pytest.raises(InvalidParameterError):
        problem_module.algebraic_control_points(_Corridor(), 3, (0, 0), (1, 1), extra=(1, 2))


def test_segment_lengths_are_numpy_norms():
    """The same numbers, bit for bit, as ``np.linalg.norm(np.diff(P, axis=0), axis=1)``."""
    rng = np.random.default_rng(5)
    for m in (2, 3, 17, 200):
        P = rng.normal(size=(m, 2)) * 10.0 ** rng.integers(-3, 4)
        want = np.linalg.norm(np.diff(P, axis=0), axis=1)
        assert np.array_equal(problem_module._segment_lengths(P), want)


@pytest.mark.parametrize("N, u", [(1, 0), (5, 2), (12, 3), (9, 8)])
def test_band_entries_enumerate_the_lower_band(N, u):
    """Every entry ``M[i, j]``, ``0 <= i - j <= u``, once, at its lower band storage
    position (Fortran order, ``u + 1`` rows: column ``j``, offset ``i - j``)."""
    flat, i, j = ipm._band_entries(N, u)
    want = [(c * (u + 1) + (r - c), r, c) for c in range(N) for r in range(c, min(N, c + u + 1))]
    assert sorted(zip(flat.tolist(), i.tolist(), j.tolist())) == sorted(want)
    assert not any(a.flags.writeable for a in (flat, i, j))


@pytest.mark.parametrize("w, u", [(1, 0), (4, 1), (6, 7), (8, 3)])
def test_segment_pairs_are_the_band_pairs(w, u):
    """The pairs ``a >= b`` with ``a - b <= u`` of ``w`` columns, in ``tril_indices``
    order."""
    a, b = ipm._segment_pairs(w, u)
    want = [(x, y) for x in range(w) for y in range(x + 1) if x - y <= u]
    assert list(zip(a.tolist(), b.tolist())) == want


@pytest.mark.parametrize("N", [0, 2, 8, 30])
def test_interleaving_is_a_permutation_and_its_inverse(N):
    """``x_2, y_2, x_3, y_3, ...``: interleaved position ``2 i`` is ``x_i`` (original
    ``i``), ``2 i + 1`` is ``y_i`` (original ``N / 2 + i``), and ``order`` inverts it."""
    perm, order = ipm._interleaving(N)
    k = N // 2
    assert perm.tolist() == [v for i in range(k) for v in (i, k + i)]
    assert np.array_equal(order[perm], np.arange(N))
    assert not perm.flags.writeable and not order.flags.writeable


def test_guarantee_layout_is_the_layout_and_its_slots():
    """The cached layout equals ``control_layout`` and ``layout_slots`` (read-only), and a
    wrong number of counts is still refused."""
    d, e = 3, (1, 0, 2, 0)
    (kind, index), slots = problem_module._guarantee_layout(d, 4, e)
    want_kind, want_index = control_layout(d, 4, list(e))
    assert np.array_equal(kind, want_kind) and np.array_equal(index, want_index)
    assert np.array_equal(slots, layout_slots(want_kind, want_index, d))
    assert not any(a.flags.writeable for a in (kind, index, slots))
    with pytest.raises(InvalidParameterError):
        problem_module._guarantee_layout(d, 3, e)


@pytest.mark.parametrize("d, n", [(1, 4), (3, 4), (3, 11), (5, 9)])
def test_bezier_points_are_the_conversion_rows(d, n):
    """Bezier point ``g`` of interval ``j`` (``g = j d + r``, the last point ``r = d`` of
    the last interval) is row ``r`` of block ``j`` over control points ``j .. j + d``:
    the cached points evaluate the curve's Bezier points (``to_bezier``) of random control
    points, and ``joins`` marks the first point of every interval but the first."""
    support, weights, j, joins, before = problem_module._bezier_points(d, n)
    P = np.random.default_rng(d + n).normal(size=(n, 2))
    got = np.einsum("gs,gsc->gc", weights, P[support])
    np.testing.assert_allclose(got, to_bezier(P, d), rtol=1e-12, atol=1e-12)
    g = np.arange(j.size)
    assert joins.tolist() == [bool(x % d == 0 and 0 < x < j.size - 1) for x in g]
    assert np.array_equal(before, np.maximum(j - 1, 0))
