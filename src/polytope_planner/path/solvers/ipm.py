"""A Mehrotra predictor-corrector interior point for the path QP, with banded algebra.

With the variables interleaved ``x_2, y_2, x_3, y_3, ...`` the normal matrix of the path QP is
banded (half-bandwidth ``2 d + 1``: a constrained point depends on ``d + 1`` consecutive control
points), so each iteration costs one banded Cholesky factorisation and two banded solves (LAPACK
``pbtrf`` / ``pbtrs`` called directly; the products of each row's entries that the normal
matrix sums are formed once per solve, only their weights change between iterations).
There is no infeasibility certificate: an infeasible problem ends as a failure, never as a
wrong answer.

The loop builds no scipy.sparse object: the products ``G x``, ``G^T v``, ``Q x``, the
band's ``G^T W G`` and the equality rows are scipy's compiled CSR loops on raw arrays
sorted once per solve (:class:`_Product`; a scipy matrix costs 20-60 us to construct and
check, a transpose more, and the loop used to build 10-30 per iteration), the band is
assembled in Fortran order and factorised in place, the equality rows' Schur complement
comes from ``tbtrs`` (:class:`_BandedKKT`) and never from a BLAS-3 product (OpenBLAS threads
those, which costs several times their work on a loaded machine). On the scouts' path QPs
of the 20 seeded queries of ``benchmark/bench_query.py`` (the same iterations, the same
optimum; CPU time, the two trees alternated on a loaded 2-CPU machine): 0.43 -> 0.25 ms per
iteration on tb3_world, 0.53 -> 0.34 ms on aws_bookstore, 1.4 -> 1.1 ms on willow_2010,
whose largest relaxations (1948 variables, 5254 rows, 63 equality rows) spend most of an
iteration on the Schur complement (``benchmark/bench_query.md``).
"""

import functools
from typing import Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = ["solve", "solve_qp"]

try:  # scipy's compiled CSR product on raw arrays, without building a scipy.sparse object
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - every scipy since 0.14 has them
    _csr_matvec = _csr_matvecs = None


class _Product:
    """``x -> M x`` for the CSR arrays ``(indptr, indices, data)`` of an ``(R, C)`` matrix
    fixed during a solve (float64 vectors; the rows' entries in any order, duplicates
    summed)."""

    def __init__(self, indptr, indices, data, shape):
        self.shape = (int(shape[0]), int(shape[1]))
        self._args = (
            self.shape[0],
            self.shape[1],
            np.ascontiguousarray(indptr, dtype=np.intc),
            np.ascontiguousarray(indices, dtype=np.intc),
            np.ascontiguousarray(data, dtype=np.float64),
        )

    @classmethod
    def of_entries(cls, rows, cols, vals, shape):
        """The product of the matrix with the entries ``(rows, cols, vals)`` (duplicates
        summed), its CSR arrays sorted by row with numpy."""
        rows = np.asarray(rows)
        by_row = np.argsort(rows, kind="stable")
        indptr = np.zeros(int(shape[0]) + 1, dtype=np.intc)
        np.cumsum(np.bincount(rows, minlength=int(shape[0])), out=indptr[1:])
        return cls(indptr, np.asarray(cols)[by_row], np.asarray(vals)[by_row], shape)

    def matrix(self, X: np.ndarray) -> np.ndarray:
        """``M X`` for the C-contiguous ``(C, k)`` array ``X``."""
        if _csr_matvecs is None:  # pragma: no cover
            return np.column_stack([self(X[:, j]) for j in range(X.shape[1])])
        Y = np.zeros((self.shape[0], X.shape[1]))
        _csr_matvecs(*self._args[:2], X.shape[1], *self._args[2:], X.ravel(), Y.ravel())
        return Y

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.zeros(self.shape[0])
        if _csr_matvec is None:  # pragma: no cover
            indptr, indices, data = self._args[2:]
            rows = np.repeat(np.arange(self.shape[0]), np.diff(indptr))
            return np.bincount(rows, weights=data * x[indices], minlength=self.shape[0])
        _csr_matvec(*self._args, np.ascontiguousarray(x, dtype=np.float64), y)
        return y


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """The interior point on ``problem``'s matrices from
    :func:`~polytope_planner.path.solvers.initial_point`."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        initial_point(problem), time_limit, tol, problem.degree,
    )  # fmt: skip


def _entries(M):
    """``(rows, cols, vals)`` of the stored entries of the sparse (or dense) matrix ``M``,
    read off its CSR arrays without a conversion where it is CSR."""
    if not sp.isspmatrix_csr(M):
        M = sp.csr_matrix(M)
    rows = np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))
    return rows, M.indices, np.asarray(M.data, dtype=np.float64)


def _symmetric_entries(Q):
    """``(rows, cols, vals)`` of the symmetric sparse matrix ``Q``: the CSC arrays read as
    CSR arrays are those of ``Q^T = Q``, so neither format is converted."""
    if sp.isspmatrix_csr(Q) or sp.isspmatrix_csc(Q):
        rows = np.repeat(np.arange(Q.shape[0]), np.diff(Q.indptr))
        return rows, Q.indices, np.asarray(Q.data, dtype=np.float64)
    return _entries(Q)


class _BandedRows:
    """Rows of a sparse matrix stored as dense segments ``seg`` (``(R, w)``) starting at
    column ``start[r]``, in a column order where every row's non-zeros are close together
    (interleaved x/y); ``G x`` and ``G^T v`` are scipy's compiled CSR loops on arrays built
    once (no scipy.sparse object)."""

    def __init__(self, M, N: int, order: Optional[np.ndarray] = None):
        """``M``'s rows with column ``j`` of ``M`` as column ``order[j]`` (None: as is)."""
        if not sp.isspmatrix_csr(M):
            M = sp.csr_matrix(M)
        R = M.shape[0]
        self.R, self.N = R, N
        if R == 0:
            self.w = 1
            self.start = np.zeros(0, dtype=np.int64)
            self.seg = np.zeros((0, 1))
            self._G = _Product(np.zeros(1), np.zeros(0), np.zeros(0), (0, N))
            self._GT = _Product(np.zeros(N + 1), np.zeros(0), np.zeros(0), (N, 0))
            return
        counts = np.diff(M.indptr)
        rows = np.repeat(np.arange(R), counts)
        cols = M.indices if order is None else order[M.indices]
        lo = np.zeros(R, dtype=np.int64)
        hi = np.zeros(R, dtype=np.int64)
        full = counts > 0  # each row's first and last column (0 for an empty row)
        if full.any():
            at = M.indptr[:-1][full]
            lo[full] = np.minimum.reduceat(cols, at)
            hi[full] = np.maximum.reduceat(cols, at)
        vals = M.data
        w = int(min(N, (hi - lo).max() + 1))
        start = np.minimum(lo, N - w)
        seg = np.zeros((R, w))
        seg[rows, cols - start[rows]] = vals
        self.w, self.start, self.seg = w, start, seg
        flat_cols = (start[:, None] + np.arange(w)[None, :]).ravel()
        self._G = _Product(np.arange(0, R * w + 1, w), flat_cols, seg.ravel(), (R, N))
        self._GT = _Product.of_entries(flat_cols, np.repeat(np.arange(R), w), seg.ravel(), (N, R))

    def dot(self, x):  # G x
        return self._G(x)

    def tdot(self, v):  # G^T v
        return self._GT(v)


def _band_of(Q: sp.spmatrix, u: int, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Lower banded storage ``ab[i - j, j] = Q'[i, j]`` (``i >= j``) of the symmetric matrix
    ``Q'``: ``Q`` with row and column ``j`` as ``order[j]`` (None: ``Q`` itself)."""
    N = Q.shape[0]
    C = sp.coo_matrix(Q)
    row, col = (C.row, C.col) if order is None else (order[C.row], order[C.col])
    low = row >= col
    ab = np.zeros((u + 1, N))
    ab[row[low] - col[low], col[low]] = C.data[low]
    return ab


def _banded_factor(M: np.ndarray, overwrite: bool = False) -> np.ndarray:
    """Lower banded Cholesky factor of the banded matrix ``M`` (lower storage), LAPACK
    ``pbtrf`` called directly (``scipy.linalg.cholesky_banded`` adds argument checks that
    cost as much as the factorisation on these sizes); ``overwrite``: in ``M``'s memory
    when ``M`` is Fortran-contiguous. Raises LinAlgError when ``M`` is not positive
    definite or not finite."""
    c, info = _lapack("pbtrf")(M, lower=1, overwrite_ab=int(overwrite))
    if info != 0:
        raise np.linalg.LinAlgError("%d-th leading minor not positive definite" % info)
    if not np.isfinite(c).all():  # NaN passes pbtrf's pivot test
        raise np.linalg.LinAlgError("factor not finite")
    return c


def _banded_solve(L: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``M^-1 rhs`` from the factor of :func:`_banded_factor` (LAPACK ``pbtrs``)."""
    x, info = _lapack("pbtrs")(L, rhs, lower=1, overwrite_b=0)
    if info != 0:
        raise ValueError("illegal value in argument %d of pbtrs" % -info)
    return x


@functools.lru_cache(maxsize=None)
def _lapack(name: str):
    """The double-precision LAPACK routine ``d<name>``."""
    from scipy.linalg import get_lapack_funcs

    return get_lapack_funcs((name,), dtype=np.float64)[0]


def _max_step(v: np.ndarray, dv: np.ndarray) -> float:
    """Largest step in (0, 1] keeping ``v + step * dv >= 0``."""
    neg = dv < 0
    if not neg.any():
        return 1.0
    return float(min(1.0, np.min(v[neg] / -dv[neg])))


class _BandedKKT:
    """Solves ``[[M, E^T], [E, 0]]`` with ``M = L L^T`` given by its banded Cholesky factor
    ``L`` and the few equality rows ``E`` by their Schur complement ``E X``, ``X = M^-1 E^T``
    (LAPACK ``tbtrs`` twice with the dense ``E^T``: on willow_2010's largest relaxations,
    1948 variables and 63 equalities, 3.1 ms against 4.5 ms for one ``pbtrs`` with the 63
    columns, which was half of each iteration; ``pbtrs`` where scipy lacks ``tbtrs``, before
    1.7 or so). ``E X`` is the sparse rows' product: a dense ``Y^T Y`` (``Y = L^-1 E^T``)
    would be a BLAS-3 call, which OpenBLAS runs on all cores and which then costs several
    times its work on a loaded machine (willow_2010's curvature repairs: 2-3 times the CPU
    time of the whole query)."""

    def __init__(self, L: np.ndarray, E: "_Product", ET: "_Product", ET_dense: np.ndarray):
        self.L = L
        self.E, self.ET = E, ET
        self.me = ET_dense.shape[1]
        if not self.me:
            return
        tbtrs = _lapack_or_none("tbtrs")
        if tbtrs is not None:  # M^-1 = L^-T L^-1
            Y, info = tbtrs(L, ET_dense, uplo="L")
            if info == 0:
                X, info = tbtrs(L, Y, uplo="L", trans="T", overwrite_b=1)
            if info != 0:
                raise np.linalg.LinAlgError("tbtrs failed (%d)" % info)
        else:  # pragma: no cover - old scipy
            X = _banded_solve(L, ET_dense)
        self.X = np.ascontiguousarray(X)
        Sc = E.matrix(self.X)
        # (E X)^-1 = Lc^-T Lc^-1 by its Cholesky factor (LinAlgError when singular), the
        # inverse factor formed once: two products per direction instead of two solves
        Lc_inv = np.linalg.inv(np.linalg.cholesky(0.5 * (Sc + Sc.T)))
        if not np.isfinite(Lc_inv).all():
            raise np.linalg.LinAlgError("Schur complement not finite")
        self.Lc_inv = Lc_inv

    def direction(self, G, r_d, r_g, r_p, s, z, W, r_c):
        """Newton direction ``(dx, dy, [ds, dz], G dx)`` for the complementarity target
        ``r_c`` (see :func:`solve_qp`; ``ds`` and ``dz`` in one array, as the loop keeps
        ``s`` and ``z``)."""
        t = (z * r_g - r_c) / s
        v = _banded_solve(self.L, -r_d - G.tdot(t))
        if self.me:
            rhs = self.E(v) + r_p
            dy = self.Lc_inv.T.dot(self.Lc_inv.dot(rhs))
            dx = v - self.X.dot(dy)
        else:
            dy = _NO_ROWS
            dx = v
        Gdx = G.dot(dx)
        return dx, dy, np.concatenate([-r_g - Gdx, t + W * Gdx]), Gdx


@functools.lru_cache(maxsize=None)
def _lapack_or_none(name: str):
    """The double-precision LAPACK routine ``d<name>`` of scipy, None where scipy has no
    wrapper of it."""
    from scipy.linalg import lapack

    return getattr(lapack, "d" + name, None)


_NO_ROWS = np.zeros(0)


def _band_layout(G: _BandedRows, u: int):
    """``(positions, products)``: ``G^T diag(W) G`` adds ``W[r] * products[r, i]`` at the
    flat Fortran-order positions ``positions[r, i]`` of the lower band storage (``u + 1``
    rows) of the interleaved matrix, for the pairs ``a >= b`` of row ``r``'s segment."""
    aa, bb = np.tril_indices(G.w)
    inside = (aa - bb) <= u
    aa, bb = aa[inside], bb[inside]
    positions = (G.start[:, None] + bb[None, :]) * (u + 1) + (aa - bb)[None, :]
    return positions, G.seg[:, aa] * G.seg[:, bb]


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, d, label="ipm"):
    """Mehrotra predictor-corrector interior point for the path QP.

    ``min 1/2 x^T Q x + f^T x`` s.t. ``G x + s = h``, ``s >= 0``, ``E x = b_eq``. Eliminating
    ``ds`` and ``dz`` from the Newton system leaves ``(Q + G^T (Z/S) G) dx + E^T dy = rhs``,
    ``E dx = -r_p``; the matrix is banded (half-bandwidth ``2 d + 1``) when the variables are
    interleaved ``x_2, y_2, x_3, y_3, ...``, so each iteration is one banded Cholesky plus two
    solves (predictor, corrector), the few equality rows by their Schur complement. Every
    matrix of the loop is a numpy array (the band, the dense equality rows) or the raw CSR
    arrays of a product built once (:class:`_Product`). Convergence: primal residual
    <= 1e-10 m, dual residual <= 1e-9 relative, duality gap ``s^T z <= tol * |objective|``.
    There is no infeasibility certificate: an infeasible problem ends as a failure (Cholesky
    breakdown or no convergence in 100 iterations), never as a wrong answer. An optimum comes
    with its multipliers ``(z, y)`` (:attr:`~polytope_planner.path.solvers.SolveResult.duals`),
    IPOPT's warm start (:mod:`.screening`)."""
    watch = Stopwatch()
    N = Q.shape[0]
    k = N // 2
    perm = np.empty(N, dtype=np.int64)  # interleaved index -> original index
    perm[0::2] = np.arange(k)
    perm[1::2] = np.arange(k) + k
    order = np.empty(N, dtype=np.int64)  # original index -> interleaved index
    order[perm] = np.arange(N)
    fi = np.asarray(f, dtype=float)[perm]
    G = _BandedRows(A_in, N, order)  # the permuted matrices without scipy's fancy indexing
    me = A_eq.shape[0]
    er, ec, ev = _entries(A_eq)  # the equality rows, sparse and (E^T) dense
    ec = order[ec]
    E = _Product.of_entries(er, ec, ev, (me, N))
    ET = _Product.of_entries(ec, er, ev, (N, me))
    ET_dense = np.zeros((N, me), order="F")
    np.add.at(ET_dense, (ec, er), ev)
    h = np.asarray(b_in, dtype=float)
    be = np.asarray(b_eq, dtype=float)
    R = G.R
    u = max(2 * d + 1, G.w - 1)
    u = min(u, N - 1)
    qr, qc, qv = _symmetric_entries(Q)
    qr, qc = order[qr], order[qc]
    Qdot = _Product.of_entries(qr, qc, qv, (N, N))  # Q in the interleaved order
    low = qr >= qc
    Qband = np.zeros((u + 1) * N)  # lower band storage, Fortran order
    np.add.at(Qband, qc[low] * (u + 1) + (qr[low] - qc[low]), qv[low])
    # G^T (Z/S) G = sum_r W_r g_r g_r^T: the products g_ra g_rb and their band positions are
    # the same at every iteration, only the weights W change; so the band is Qband + S W
    # with S[position, r] = the products of row r: one compiled product per iteration
    positions, products = _band_layout(G, u)
    S = _Product.of_entries(
        positions.ravel(),
        np.repeat(np.arange(R), products.shape[1]),
        products.ravel(),
        ((u + 1) * N, R),
    )
    x = np.asarray(x0, dtype=float)[perm].copy()
    y = np.zeros(me)
    Gx = G.dot(x)
    sz_ = np.ones(2 * R)  # s and z in one array (one step length, one update)
    s, z = sz_[:R], sz_[R:]
    s[:] = np.maximum(h - Gx, 1e-2)  # metres; x0 strictly inside keeps r_g = 0
    Qx = Qdot(x)
    status, it = "not converged", 0
    fnorm = max(1.0, float(np.abs(fi).max()))
    r_p = _NO_ROWS
    for it in range(1, 101):  # noqa: B007 - reported below
        r_d = Qx + fi + G.tdot(z)
        if me:
            r_d += ET(y)
            r_p = E(x) - be
        r_g = Gx + s - h
        gap = float(s.dot(z))
        obj = 0.5 * float(x.dot(Qx)) + float(fi.dot(x))
        pres = float(np.abs(r_g).max()) if R else 0.0
        if me:
            pres = max(pres, float(np.abs(r_p).max()))
        dres = float(np.abs(r_d).max()) / max(fnorm, float(np.abs(Qx).max()))
        if pres <= 1e-10 and dres <= 1e-9 and gap <= tol * max(1.0, abs(obj)):
            status = "optimal"
            break
        if watch.elapsed() > 1e3 * time_limit:
            status = "time limit"
            break
        W = z / s
        M = (Qband + S(W)).reshape((u + 1, N), order="F")
        try:
            kkt = _BandedKKT(_banded_factor(M, overwrite=True), E, ET, ET_dense)
            mu = gap / max(R, 1)
            # predictor (affine scaling), then Mehrotra's corrector with the same factor
            sz = s * z
            dx, dy, dv, _ = kkt.direction(G, r_d, r_g, r_p, s, z, W, sz)
            a_aff = _max_step(sz_, dv)
            v_aff = sz_ + a_aff * dv
            mu_aff = float(v_aff[:R].dot(v_aff[R:])) / max(R, 1)
            sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
            r_c = sz + dv[:R] * dv[R:] - sigma * mu
            dx, dy, dv, Gdx = kkt.direction(G, r_d, r_g, r_p, s, z, W, r_c)
        except np.linalg.LinAlgError:
            status = "numerical failure (Cholesky)"
            break
        alpha = min(1.0, 0.995 * _max_step(sz_, dv))
        x += alpha * dx
        y += alpha * dy
        sz_ += alpha * dv
        Gx += alpha * Gdx
        Qx = Qdot(x)
        if alpha < 1e-10:
            status = "stalled"
            break
    ok = status == "optimal"
    xo = np.empty(N)
    xo[perm] = x
    return SolveResult(
        x=xo if ok else None,
        ok=ok,
        status="%s after %d iterations" % (status, it),
        infeasible=False,
        iterations=it,
        time_ms=watch.elapsed(),
        solver=label,
        duals=(z.copy(), y) if ok else None,
    )
