"""Clamped uniform B-splines and their piecewise Bézier form (paper (9)-(17)).

A clamped uniform B-spline of degree ``d`` with ``n >= d + 1`` control points ``P_1..P_n`` on
``[t_s, t_f]`` has the knot vector ``d + 1`` copies of ``t_s``, ``n - d - 1`` uniform interior
knots and ``d + 1`` copies of ``t_f`` (9)-(12); it has ``m = n - d`` intervals of length
``Delta = (t_f - t_s) / m``. Every interval is a degree-``d`` Bézier curve (13); the Bézier
points of all intervals, stacked with the shared end points once, are ``nbar = m d + 1`` points
(17) (see :mod:`polytope_planner.path.bezier_matrix` for the matrix ``A(d, n)``).

Arrays of points are ``(k, 2)`` (one row per point; the paper writes ``P`` as ``2 x n``).
Everything here is vectorised with numpy; degrees ``1..5`` are supported
(:data:`polytope_planner.options.MAX_DEGREE`; checked by
:func:`polytope_planner.options.degree`).

>>> P = np.array([[0., 0.], [1., 2.], [3., 2.], [4., 0.]])
>>> evaluate(P, 3, [0.0, 1.0]).tolist()
[[0.0, 0.0], [4.0, 0.0]]
"""

from functools import lru_cache
from typing import NamedTuple, Tuple

import numpy as np
import scipy.sparse as sp

from .. import options
from ..errors import InvalidParameterError

__all__ = [
    "validate_count",
    "clamped_uniform_knots",
    "find_spans",
    "basis_functions",
    "basis_matrix",
    "evaluate",
    "derivative_control_points",
    "bernstein_matrix",
    "bezier_evaluate",
    "bezier_derivative_points",
    "bezier_derivative_evaluate",
    "derivative_gram_matrix",
    "CostTerms",
    "cost_matrix",
    "cost_terms",
    "weighted_cost_matrix",
    "smoothness_matrix",
    "smoothness_terms",
    "terms_matrix",
    "bezier_arc_length",
]


def validate_count(n, d: int) -> int:
    """Return ``n`` as an int or raise :class:`InvalidParameterError` unless ``n >= d + 1``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or int(n) < d + 1:
        raise InvalidParameterError(
            "number of control points must be an integer >= degree + 1 = %d, got %r" % (d + 1, n)
        )
    return int(n)


def clamped_uniform_knots(n: int, d: int, t_s: float = 0.0, t_f: float = 1.0) -> np.ndarray:
    """The ``n + d + 1`` clamped uniform knots of a degree-``d`` spline with ``n`` points.

    >>> clamped_uniform_knots(5, 2).tolist()
    [0.0, 0.0, 0.0, 0.3333333333333333, 0.6666666666666666, 1.0, 1.0, 1.0]
    """
    d = options.degree(d)
    n = validate_count(n, d)
    return t_s + (t_f - t_s) * _knots(n, d)


def _knots(n: int, d: int) -> np.ndarray:
    """Clamped uniform knots on [0, 1], no validation (``d = 0`` allowed)."""
    m = n - d
    return np.clip(np.arange(n + d + 1) - d, 0, m).astype(float) / m


def find_spans(t, n: int, d: int) -> np.ndarray:
    """0-based span ``s`` (``knots[s] <= t < knots[s+1]``, ``d <= s <= n - 1``) of each ``t``.

    ``t`` is on ``[0, 1]``; the end ``t = 1`` belongs to the last span. Uniform knots make
    this a floor, no search needed.
    """
    m = n - d
    t = np.asarray(t, dtype=float)
    j = np.floor(t * m).astype(np.int64)
    return np.clip(j, 0, m - 1) + d


def basis_functions(t, n: int, d: int) -> Tuple[np.ndarray, np.ndarray]:
    """Non-zero basis values at ``t`` (on ``[0, 1]``): ``(spans (k,), N (k, d + 1))``.

    ``N[:, r]`` is the value of basis function ``spans - d + r`` (Cox-de Boor, NURBS book
    A2.2, vectorised over ``t``).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    knots = _knots(n, d)
    spans = find_spans(t, n, d)
    N = np.zeros((t.size, d + 1))
    N[:, 0] = 1.0
    if d == 0:
        return spans, N
    left = np.empty((t.size, d + 1))
    right = np.empty((t.size, d + 1))
    for j in range(1, d + 1):
        left[:, j] = t - knots[spans + 1 - j]
        right[:, j] = knots[spans + j] - t
        saved = np.zeros(t.size)
        for r in range(j):
            temp = N[:, r] / (right[:, r + 1] + left[:, j - r])
            N[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        N[:, j] = saved
    return spans, N


def basis_matrix(t, n: int, d: int) -> np.ndarray:
    """Dense ``(k, n)`` matrix of all ``n`` basis functions of degree ``d`` at ``t``."""
    spans, N = basis_functions(t, n, d)
    B = np.zeros((spans.size, n))
    cols = spans[:, None] - d + np.arange(d + 1)[None, :]
    np.put_along_axis(B, cols, N, axis=1)
    return B


def derivative_control_points(P, d: int) -> np.ndarray:
    """Control points ``Q_i = d (P_{i+1} - P_i) / (xi_{i+d+1} - xi_{i+1})`` of the derivative.

    The derivative of a clamped uniform degree-``d`` spline on ``[0, 1]`` is the clamped
    uniform degree-``d - 1`` spline with these ``n - 1`` points ([1] (18)).
    """
    P = np.asarray(P, dtype=float)
    n = P.shape[0]
    knots = _knots(n, d)
    den = knots[d + 1 : n + d] - knots[1:n]
    return d * np.diff(P, axis=0) / den[:, None]


def evaluate(control_points, d: int, t, der: int = 0) -> np.ndarray:
    """Points (or the ``der``-th derivative) of the clamped uniform B-spline at ``t``.

    ``control_points`` is ``(n, k)``; ``t`` on ``[0, 1]``; returns ``(len(t), k)``.
    """
    d = options.degree(d)
    P = np.asarray(control_points, dtype=float)
    if P.ndim == 1:
        P = P[:, None]
    validate_count(P.shape[0], d)
    if der < 0:
        raise InvalidParameterError("derivative order must be >= 0, got %r" % (der,))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if der > d:
        return np.zeros((t.size, P.shape[1]))
    deg = d
    for _ in range(der):
        P = derivative_control_points(P, deg)
        deg -= 1
    n = P.shape[0]
    spans, N = basis_functions(t, n, deg)
    idx = spans[:, None] - deg + np.arange(deg + 1)[None, :]
    return np.einsum("kr,krc->kc", N, P[idx])


@lru_cache(maxsize=64)
def _binomials(d: int) -> np.ndarray:
    from math import comb

    return np.array([comb(d, k) for k in range(d + 1)], dtype=float)


def bernstein_matrix(d: int, u) -> np.ndarray:
    """``(k, d + 1)`` Bernstein polynomials ``C(d, r) u^r (1 - u)^(d - r)`` at ``u`` in [0, 1]."""
    u = np.atleast_1d(np.asarray(u, dtype=float))
    # powers by products, not ``u ** r`` (a broadcast pow: about 10 times slower)
    up = np.empty((u.size, d + 1))
    vp = np.empty((u.size, d + 1))
    up[:, 0] = vp[:, 0] = 1.0
    v = 1.0 - u
    for r in range(1, d + 1):
        up[:, r] = up[:, r - 1] * u
        vp[:, r] = vp[:, r - 1] * v
    return _binomials(d)[None, :] * up * vp[:, ::-1]


def _as_intervals(bezier_points, d: int) -> np.ndarray:
    Pb = np.asarray(bezier_points, dtype=float)
    nbar = Pb.shape[0]
    if (nbar - 1) % d != 0 or nbar < d + 1:
        raise InvalidParameterError(
            "number of Bezier points must be m * degree + 1, got %d for degree %d" % (nbar, d)
        )
    m = (nbar - 1) // d
    idx = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]
    return Pb[idx]  # (m, d + 1, k)


def bezier_evaluate(bezier_points, d: int, t) -> np.ndarray:
    """Evaluate the stacked piecewise-Bézier curve (``m d + 1`` points) at global ``t``.

    Interval ``j`` covers ``t`` in ``[j / m, (j + 1) / m]``; it is the same curve as the
    B-spline whose Bézier points these are.
    """
    d = options.degree(d)
    segs = _as_intervals(bezier_points, d)
    m = segs.shape[0]
    t = np.atleast_1d(np.asarray(t, dtype=float))
    j = np.clip(np.floor(t * m).astype(np.int64), 0, m - 1)
    u = t * m - j
    return np.einsum("kr,krc->kc", bernstein_matrix(d, u), segs[j])


def bezier_derivative_points(bezier_points, d: int) -> np.ndarray:
    """Per-interval Bézier points of the derivative w.r.t. the global ``t``: ``(m, d, k)``.

    Interval ``j`` of ``z'`` is the degree ``d - 1`` Bézier curve with points
    ``d m (Pbar_{jd+r+1} - Pbar_{jd+r})``, ``r = 0..d-1`` (constant when ``d = 1``).
    """
    segs = _as_intervals(bezier_points, d)
    return d * segs.shape[0] * np.diff(segs, axis=1)


def bezier_derivative_evaluate(bezier_points, d: int, t) -> np.ndarray:
    """First derivative ``z'(t)`` of the stacked piecewise-Bézier curve at global ``t``."""
    d = options.degree(d)
    dq = bezier_derivative_points(bezier_points, d)
    m = dq.shape[0]
    t = np.atleast_1d(np.asarray(t, dtype=float))
    j = np.clip(np.floor(t * m).astype(np.int64), 0, m - 1)
    u = t * m - j
    return np.einsum("kr,krc->kc", bernstein_matrix(d - 1, u), dq[j])


@lru_cache(maxsize=256)
def _gauss_legendre(k: int) -> Tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (x + 1.0), 0.5 * w


class CostTerms(NamedTuple):
    """A quadratic form ``sum_k wt[k] (V[k] . P[first[k] : first[k] + L])^2`` over control
    points (``V`` is ``(k, L)``): an integral of ``|z'|^2`` or ``|z''|^2`` by Gauss-Legendre,
    one term per node. Its matrix (:func:`terms_matrix`) is banded; the path QP is assembled
    from the terms directly (``problem._objective``): no dense ``n x n`` product, which cost
    70-107 ms at ``n = 789`` (a willow_2010 route through 191 polytopes)."""

    first: np.ndarray
    wt: np.ndarray
    V: np.ndarray

    def scaled(self, factor: float) -> "CostTerms":
        return CostTerms(self.first, self.wt * factor, self.V)

    def coo(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, cols, vals)`` of the matrix, duplicates not summed."""
        L = self.V.shape[1]
        idx = self.first[:, None] + np.arange(L)[None, :]
        rows = np.repeat(idx, L, axis=1).ravel()
        cols = np.tile(idx, (1, L)).ravel()
        vals = (self.wt[:, None, None] * self.V[:, :, None] * self.V[:, None, :]).ravel()
        return rows, cols, vals


def _nodes(n: int, d: int) -> Tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes ``t`` and weights (``d`` per interval, exact for the degree
    ``2 d - 2`` integrands) of the ``m = n - d`` intervals."""
    m = n - d
    x, w = _gauss_legendre(d)
    return ((np.arange(m)[:, None] + x[None, :]) / m).ravel(), np.tile(w / m, m)


def _transposed_difference(first: np.ndarray, U: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``D^T u`` for each row ``u`` of ``U`` (at positions ``first .. first + L - 1``) with
    ``D`` the bidiagonal ``D[k, k] = -c_k``, ``D[k, k + 1] = c_k``: ``(k, L + 1)`` at
    ``first .. first + L``."""
    cU = c[first[:, None] + np.arange(U.shape[1])[None, :]] * U
    W = np.zeros((U.shape[0], U.shape[1] + 1))
    W[:, :-1] -= cU
    W[:, 1:] += cU
    return W


def cost_terms(n: int, d: int, weights=None) -> CostTerms:
    """The terms of ``sum_j w_j int_{interval j} |z'(t)|^2 dt`` (all ``w_j = 1`` without
    ``weights``, ``m = n - d`` positive numbers): ``z' = sum_k c_k (P_{k+1} - P_k)
    B_{k,d-1}`` (reference [1] of the paper, (35)-(37))."""
    d = options.degree(d)
    n = validate_count(n, d)
    plain = _unit_cost_terms(n, d)
    if weights is None:
        return plain
    wj = np.asarray(weights, dtype=float).reshape(-1)
    if wj.size != n - d or not np.all(np.isfinite(wj)) or np.any(wj <= 0):
        raise InvalidParameterError("interval weights: need %d positive numbers" % (n - d))
    return CostTerms(plain.first, plain.wt * np.repeat(wj, d), plain.V)


@lru_cache(maxsize=64)
def _unit_cost_terms(n: int, d: int) -> CostTerms:
    """:func:`cost_terms` without weights (cached, read-only: a query's problems share
    ``n``)."""
    t, wt = _nodes(n, d)
    spans, N = basis_functions(t, n - 1, d - 1)
    first = spans - (d - 1)
    out = CostTerms(first, wt, _transposed_difference(first, N, _difference_weights(n, d)))
    for a in out:
        a.flags.writeable = False
    return out


def smoothness_terms(n: int, d: int) -> CostTerms:
    """The terms of ``int_0^1 |z''(t)|^2 dt`` (none for ``d = 1``): ``z'' = D2 D1 P`` on the
    degree ``d - 2`` basis."""
    d = options.degree(d)
    n = validate_count(n, d)
    return _unit_smoothness_terms(n, d)


@lru_cache(maxsize=64)
def _unit_smoothness_terms(n: int, d: int) -> CostTerms:
    """:func:`smoothness_terms` (cached, read-only)."""
    out = _smoothness_terms(n, d)
    for a in out:
        a.flags.writeable = False
    return out


def _smoothness_terms(n: int, d: int) -> CostTerms:
    if d == 1:
        return CostTerms(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 2)))
    t, wt = _nodes(n, d)
    spans, N = basis_functions(t, n - 2, d - 2)
    first = spans - (d - 2)
    U = _transposed_difference(first, N, _difference_weights(n - 1, d - 1))
    return CostTerms(first, wt, _transposed_difference(first, U, _difference_weights(n, d)))


def terms_matrix(n: int, terms: CostTerms) -> sp.csr_matrix:
    """The ``n x n`` matrix of ``terms`` (symmetric, sparse)."""
    rows, cols, vals = terms.coo()
    M = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))  # sums the duplicates
    return (0.5 * (M + M.T)).tocsr()  # exactly symmetric (the sums' order may differ)


@lru_cache(maxsize=512)
def derivative_gram_matrix(n: int, d: int) -> np.ndarray:
    """Gram matrix ``G_ij = int_0^1 B_{i,d-1} B_{j,d-1} dt`` of the derivative basis.

    ``(n - 1) x (n - 1)``, exact: Gauss-Legendre with ``d`` points per interval is exact up to
    degree ``2 d - 1``, so it integrates the degree ``2 d - 2`` products exactly. Cached,
    read-only.
    """
    d = options.degree(d)
    n = validate_count(n, d)
    t, wt = _nodes(n, d)
    spans, N = basis_functions(t, n - 1, d - 1)
    G = terms_matrix(n - 1, CostTerms(spans - (d - 1), wt, N)).toarray()
    G.setflags(write=False)
    return G


def weighted_cost_matrix(n: int, d: int, weights) -> np.ndarray:
    """``H_w`` with ``sum_j w_j int_{interval j} |z'(t)|^2 dt = sum_c P_c^T H_w P_c``: the cost
    of :func:`cost_matrix` with interval ``j`` weighted by ``weights[j]`` (``m = n - d``
    positive weights; all ones give :func:`cost_matrix`)."""
    return terms_matrix(n, cost_terms(n, d, weights)).toarray()


@lru_cache(maxsize=512)
def cost_matrix(n: int, d: int) -> np.ndarray:
    """``H`` (``n x n``, symmetric PSD) with ``int_0^1 |z'(t)|^2 dt = sum_c P_c^T H P_c``
    (:func:`cost_terms`). Cached, read-only."""
    H = terms_matrix(n, cost_terms(n, d)).toarray()
    H.setflags(write=False)
    return H


def _difference_weights(n: int, d: int) -> np.ndarray:
    """``(n - 1,)`` ``c`` of the derivative control points ``c_k (P_{k+1} - P_k)`` of a
    degree-``d`` spline on ``n`` control points (no validation)."""
    knots = _knots(n, d)
    return d / (knots[d + 1 : n + d] - knots[1:n])


@lru_cache(maxsize=512)
def smoothness_matrix(n: int, d: int) -> np.ndarray:
    """``H2`` (``n x n``, symmetric PSD) with ``int_0^1 |z''(t)|^2 dt = sum_c P_c^T H2 P_c``
    (zero for ``d = 1``; :func:`smoothness_terms`). Cached, read-only."""
    H2 = terms_matrix(n, smoothness_terms(n, d)).toarray()
    H2.setflags(write=False)
    return H2


def _interval_lengths(segs: np.ndarray, d: int, pieces: int, gauss: int) -> np.ndarray:
    x0, w0 = _gauss_legendre(gauss)
    x = ((np.arange(pieces)[:, None] + x0[None, :]) / pieces).ravel()
    w = np.tile(w0 / pieces, pieces)
    dB = bernstein_matrix(d - 1, x)  # (g, d)
    dq = d * np.diff(segs, axis=1)  # derivative w.r.t. the local u, (m, d, k)
    # per coordinate, one matrix product (m, d) x (d, g): an einsum over the three axes was
    # most of the time of a path's length
    speed2 = np.zeros((segs.shape[0], x.size))
    for c in range(segs.shape[2]):
        v = dq[:, :, c].dot(dB.T)
        speed2 += v * v
    return np.sqrt(speed2).dot(w)


def bezier_arc_length(bezier_points, d: int, rtol: float = 1e-10) -> float:
    """Arc length of the piecewise-Bézier curve.

    Gauss-Legendre quadrature (16 nodes) of ``|z'|`` on 2, 4, 8, ... equal parts of each
    interval, refined where two successive results differ by more than ``rtol`` (near-cusps,
    where the speed almost vanishes, need it), up to 256 parts.
    """
    segs = _as_intervals(bezier_points, d)
    if d == 1:
        return float(np.linalg.norm(np.diff(segs, axis=1)[:, 0, :], axis=1).sum())
    pieces = 2
    cur = _interval_lengths(segs, d, pieces, 16)
    todo = np.arange(segs.shape[0])
    while todo.size and pieces < 256:
        pieces *= 2
        fine = _interval_lengths(segs[todo], d, pieces, 16)
        err = np.abs(fine - cur[todo])
        cur[todo] = fine
        todo = todo[err > rtol * np.maximum(fine, 1e-300)]
    return float(cur.sum())
