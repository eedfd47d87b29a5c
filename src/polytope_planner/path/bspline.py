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
from typing import Tuple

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
    "cost_matrix",
    "cost_matrix_sparse",
    "weighted_cost_matrix",
    "smoothness_matrix",
    "smoothness_matrix_sparse",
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
    u = np.atleast_1d(np.asarray(u, dtype=float))[:, None]
    r = np.arange(d + 1)[None, :]
    return _binomials(d)[None, :] * u**r * (1.0 - u) ** (d - r)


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


def _gram(n: int, d: int, interval_weights=None) -> sp.csr_matrix:
    """``sum_j w_j int_{interval j} B_{i,d-1} B_{k,d-1} dt`` (all ``w_j = 1`` without
    weights), sparse (band ``d - 1``); arguments validated."""
    m = n - d
    x, w = _gauss_legendre(d)
    t = ((np.arange(m)[:, None] + x[None, :]) / m).ravel()
    wt = np.tile(w / m, m)
    if interval_weights is not None:
        wt = wt * np.repeat(interval_weights, d)
    spans, N = basis_functions(t, n - 1, d - 1)
    return _band_sum(n - 1, spans - (d - 1), wt, N)


def _band_sum(size: int, first: np.ndarray, wt: np.ndarray, N: np.ndarray) -> sp.csr_matrix:
    """``sum_k wt_k N_k N_k^T`` (``size x size``, sparse) where ``N_k`` holds the values of
    the basis functions ``first[k] .. first[k] + p`` (``N`` is ``(k, p + 1)``)."""
    cols = first[:, None] + np.arange(N.shape[1])[None, :]
    contrib = wt[:, None, None] * N[:, :, None] * N[:, None, :]
    rows = np.broadcast_to(cols[:, :, None], contrib.shape).ravel()
    cc = np.broadcast_to(cols[:, None, :], contrib.shape).ravel()
    return sp.csr_matrix((contrib.ravel(), (rows, cc)), shape=(size, size))  # sums duplicates


@lru_cache(maxsize=512)
def derivative_gram_matrix(n: int, d: int) -> np.ndarray:
    """Gram matrix ``G_ij = int_0^1 B_{i,d-1} B_{j,d-1} dt`` of the derivative basis.

    ``(n - 1) x (n - 1)``, exact: Gauss-Legendre with ``d`` points per interval is exact up to
    degree ``2 d - 1``, so it integrates the degree ``2 d - 2`` products exactly. Cached,
    read-only.
    """
    d = options.degree(d)
    n = validate_count(n, d)
    G = _gram(n, d).toarray()
    G.setflags(write=False)
    return G


def weighted_cost_matrix(n: int, d: int, weights) -> np.ndarray:
    """``H_w`` with ``sum_j w_j int_{interval j} |z'(t)|^2 dt = sum_c P_c^T H_w P_c``: the cost
    of :func:`cost_matrix` with interval ``j`` weighted by ``weights[j]`` (``m = n - d``
    positive weights; all ones give :func:`cost_matrix`)."""
    return cost_matrix_sparse(n, d, weights).toarray()


@lru_cache(maxsize=512)
def cost_matrix(n: int, d: int) -> np.ndarray:
    """``H`` (``n x n``, symmetric PSD) with ``int_0^1 |z'(t)|^2 dt = sum_c P_c^T H P_c``.

    ``H = D^T G D`` where ``D`` maps the control points to the derivative control points
    (reference [1] of the paper, (35)-(37)). Cached, read-only.
    """
    H = cost_matrix_sparse(n, d).toarray()
    H.setflags(write=False)
    return H


def cost_matrix_sparse(n: int, d: int, weights=None) -> sp.csr_matrix:
    """:func:`cost_matrix` (``weights`` None) or :func:`weighted_cost_matrix` as a sparse
    matrix (band ``d``). The products are sparse: the dense ``D^T G D`` took 70 ms at
    ``n = 789`` (a route through 191 polytopes), this takes well under a millisecond."""
    d = options.degree(d)
    n = validate_count(n, d)
    wj = None
    if weights is not None:
        wj = np.asarray(weights, dtype=float).reshape(-1)
        if wj.size != n - d or not np.all(np.isfinite(wj)) or np.any(wj <= 0):
            raise InvalidParameterError("interval weights: need %d positive numbers" % (n - d))
    D = _difference_sparse(n, d)
    H = (D.T @ _gram(n, d, wj) @ D).tocsr()
    return (0.5 * (H + H.T)).tocsr()


def _difference_sparse(n: int, d: int) -> sp.csr_matrix:
    """``(n - 1, n)``: the derivative control points of a degree-``d`` spline (no validation),
    sparse (bidiagonal)."""
    knots = _knots(n, d)
    den = knots[d + 1 : n + d] - knots[1:n]
    r = np.arange(n - 1)
    vals = np.concatenate([-d / den, d / den])
    return sp.csr_matrix((vals, (np.concatenate([r, r]), np.concatenate([r, r + 1]))), (n - 1, n))


@lru_cache(maxsize=512)
def smoothness_matrix(n: int, d: int) -> np.ndarray:
    """``H2`` (``n x n``, symmetric PSD) with ``int_0^1 |z''(t)|^2 dt = sum_c P_c^T H2 P_c``
    (zero for ``d = 1``).

    ``H2 = D1^T D2^T G D2 D1`` with ``D1``, ``D2`` the first and second derivative maps and
    ``G`` the exact Gram matrix of the degree ``d - 2`` basis (same intervals; Gauss-Legendre
    with ``d`` points per interval). Cached, read-only.
    """
    H2 = smoothness_matrix_sparse(n, d).toarray()
    H2.setflags(write=False)
    return H2


@lru_cache(maxsize=64)
def smoothness_matrix_sparse(n: int, d: int) -> sp.csr_matrix:
    """:func:`smoothness_matrix` as a sparse matrix (band ``d``). Cached: do not modify."""
    d = options.degree(d)
    n = validate_count(n, d)
    if d == 1:
        return sp.csr_matrix((n, n))
    m = n - d
    p = d - 2
    x, w = _gauss_legendre(d)
    t = ((np.arange(m)[:, None] + x[None, :]) / m).ravel()
    wt = np.tile(w / m, m)
    spans, N = basis_functions(t, n - 2, p)
    G = _band_sum(n - 2, spans - p, wt, N)
    D = _difference_sparse(n - 1, d - 1) @ _difference_sparse(n, d)
    H2 = (D.T @ G @ D).tocsr()
    return (0.5 * (H2 + H2.T)).tocsr()


def _interval_lengths(segs: np.ndarray, d: int, pieces: int, gauss: int) -> np.ndarray:
    x0, w0 = _gauss_legendre(gauss)
    x = ((np.arange(pieces)[:, None] + x0[None, :]) / pieces).ravel()
    w = np.tile(w0 / pieces, pieces)
    dB = bernstein_matrix(d - 1, x)  # (g, d)
    dq = d * np.diff(segs, axis=1)  # derivative w.r.t. the local u, (m, d, k)
    vel = np.einsum("gr,mrc->mgc", dB, dq)
    return np.linalg.norm(vel, axis=2) @ w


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
