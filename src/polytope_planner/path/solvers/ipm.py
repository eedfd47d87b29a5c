"""A Mehrotra predictor-corrector interior point for the path QP, with banded algebra.

With the variables interleaved ``x_2, y_2, x_3, y_3, ...`` the normal matrix of the path QP is
banded (half-bandwidth ``2 d + 1``: a constrained point depends on ``d + 1`` consecutive control
points), so each iteration costs one banded Cholesky factorisation and two banded solves (LAPACK
``pbtrf`` / ``pbtrs`` called directly; the products of each row's entries that the normal
matrix sums are formed once per solve, only their weights change between iterations).
There is no infeasibility certificate: an infeasible problem ends as a failure, never as a
wrong answer.
"""

import functools
from typing import Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = ["solve", "solve_qp"]

try:  # scipy's compiled CSR product, without the dispatch of ``M @ x`` (60 us a call)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - every scipy since 0.14 has it
    _csr_matvec = None


class _Product:
    """``x -> M x`` for a CSR matrix ``M`` fixed during a solve (float64 vectors)."""

    def __init__(self, M: sp.csr_matrix):
        if not (sp.isspmatrix_csr(M) and M.dtype == np.float64):
            M = sp.csr_matrix(M, dtype=float)
        self.M = M
        self.shape = M.shape
        self._args = (M.shape[0], M.shape[1], M.indptr, M.indices, M.data)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if _csr_matvec is None:  # pragma: no cover
            return self.M @ x
        y = np.zeros(self.shape[0])
        _csr_matvec(*self._args, np.ascontiguousarray(x, dtype=float), y)
        return y


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """The interior point on ``problem``'s matrices from
    :func:`~polytope_planner.path.solvers.initial_point`."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        initial_point(problem), time_limit, tol, problem.degree,
    )  # fmt: skip


class _BandedRows:
    """Rows of a sparse matrix stored as dense segments ``(R, w)`` starting at ``start[r]``,
    in a column order where every row's non-zeros are contiguous-ish (interleaved x/y)."""

    def __init__(self, M: sp.csr_matrix, N: int, order: Optional[np.ndarray] = None):
        """``M``'s rows with column ``j`` of ``M`` as column ``order[j]`` (None: as is)."""
        M = sp.csr_matrix(M)
        R = M.shape[0]
        self.R, self.N = R, N
        if R == 0:
            self.w = 1
            self.start = np.zeros(0, dtype=np.int64)
            self.seg = np.zeros((0, 1))
            self.cols = np.zeros((0, 1), dtype=np.int64)
            self._G = _Product(sp.csr_matrix((0, N)))
            self._GT = _Product(sp.csr_matrix((N, 0)))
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
        w = int(min(N, (hi - lo).max() + 1))
        start = np.minimum(lo, N - w)
        seg = np.zeros((R, w))
        seg[rows, cols - start[rows]] = M.data
        self.w, self.start, self.seg = w, start, seg
        self.cols = start[:, None] + np.arange(w)[None, :]
        # the segments as CSR matrices of G and G^T, for the products (scipy's compiled
        # loops: a quarter of the time of an einsum / bincount on these sizes)
        G = sp.csr_matrix(
            (seg.ravel(), self.cols.ravel(), np.arange(0, R * w + 1, w)), shape=(R, N)
        )
        self._G, self._GT = _Product(G), _Product(G.T.tocsr())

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


def _banded_factor(M: np.ndarray) -> np.ndarray:
    """Lower banded Cholesky factor of the banded matrix ``M`` (lower storage), LAPACK
    ``pbtrf`` called directly (``scipy.linalg.cholesky_banded`` adds argument checks that
    cost as much as the factorisation on these sizes); raises LinAlgError when ``M`` is not
    positive definite or not finite."""
    c, info = _lapack("pbtrf")(M, lower=1, overwrite_ab=0)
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
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(dv < 0, -v / dv, np.inf)  # the same quotients where dv < 0
    return float(min(1.0, ratio.min())) if ratio.size else 1.0


class _BandedKKT:
    """Solves ``[[M, E^T], [E, 0]]`` with ``M`` given by its banded Cholesky factor ``L``
    (equalities by the Schur complement ``E M^-1 E^T``)."""

    def __init__(self, L: np.ndarray, E: sp.csr_matrix):
        self._solve = lambda rhs: _banded_solve(L, rhs)
        self.E = E
        self.me = E.shape[0]
        if self.me:
            self.X = self._solve(E.T.toarray())
            Sc = E @ self.X
            self.Sc_f = np.linalg.cholesky(0.5 * (Sc + Sc.T))

    def direction(self, G, r_d, r_g, r_p, s, z, W, r_c):
        """Newton direction ``(dx, dy, ds, dz, G dx)`` for the complementarity target
        ``r_c`` (see :func:`solve_qp`)."""
        rhs = -r_d - G.tdot((z * r_g - r_c) / s)
        if self.me:
            v = self._solve(rhs)
            t = np.linalg.solve(self.Sc_f, self.E @ v + r_p)
            dy = np.linalg.solve(self.Sc_f.T, t)
            dx = v - self.X @ dy
        else:
            dy = np.zeros(0)
            dx = self._solve(rhs)
        Gdx = G.dot(dx)
        ds = -r_g - Gdx
        dz = (z * r_g - r_c) / s + W * Gdx
        return dx, dy, ds, dz, Gdx


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, d, label="ipm"):
    """Mehrotra predictor-corrector interior point for the path QP.

    ``min 1/2 x^T Q x + f^T x`` s.t. ``G x + s = h``, ``s >= 0``, ``E x = b_eq``. Eliminating
    ``ds`` and ``dz`` from the Newton system leaves ``(Q + G^T (Z/S) G) dx + E^T dy = rhs``,
    ``E dx = -r_p``; the matrix is banded (half-bandwidth ``2 d + 1``) when the variables are
    interleaved ``x_2, y_2, x_3, y_3, ...``, so each iteration is one banded Cholesky plus two
    solves (predictor, corrector). Convergence: primal residual <= 1e-10 m, dual residual
    <= 1e-9 relative, duality gap ``s^T z <= tol * |objective|``. There is no infeasibility
    certificate: an infeasible problem ends as a failure (Cholesky breakdown or no
    convergence in 100 iterations), never as a wrong answer. An optimum comes with its
    multipliers ``(z, y)`` (:attr:`~polytope_planner.path.solvers.SolveResult.duals`), IPOPT's
    warm start (:mod:`.screening`)."""
    watch = Stopwatch()
    N = Q.shape[0]
    k = N // 2
    perm = np.empty(N, dtype=np.int64)  # interleaved index -> original index
    perm[0::2] = np.arange(k)
    perm[1::2] = np.arange(k) + k
    order = np.empty(N, dtype=np.int64)  # original index -> interleaved index
    order[perm] = np.arange(N)
    Qo = sp.csr_matrix(Q)
    fi = np.asarray(f, dtype=float)[perm]
    G = _BandedRows(A_in, N, order)  # the permuted matrices without scipy's fancy indexing
    E = sp.csr_matrix(A_eq)[:, perm] if A_eq.shape[0] else sp.csr_matrix((0, N))
    h = np.asarray(b_in, dtype=float)
    be = np.asarray(b_eq, dtype=float)
    R, me = G.R, E.shape[0]
    u = max(2 * d + 1, G.w - 1)
    u = min(u, N - 1)
    Qband = _band_of(Qo, u, order)
    # pairs (a >= b) of a row segment -> lower band entries
    aa, bb = np.tril_indices(G.w)
    band_flat = ((aa - bb)[None, :] * N + (G.start[:, None] + bb[None, :])).ravel()
    ok_band = (aa - bb) <= u
    # G^T (Z/S) G = sum_r W_r g_r g_r^T: the products g_ra g_rb and their band positions are
    # the same at every iteration, only the weights W change
    pair_products = (G.seg[:, aa] * G.seg[:, bb])[:, ok_band]
    idx = band_flat.reshape(R, -1)[:, ok_band].ravel() if R else band_flat
    # ... so the band is Qband + S W with S[idx, r] = the products of row r: one compiled
    # product per iteration, its sums in the order of a bincount over idx
    S = _Product(
        sp.csr_matrix(
            (pair_products.ravel(), (idx, np.repeat(np.arange(R), pair_products.shape[1]))),
            shape=((u + 1) * N, R),
        )
    )
    x = np.asarray(x0, dtype=float)[perm].copy()
    y = np.zeros(me)
    Gx = G.dot(x)
    s = np.maximum(h - Gx, 1e-2)  # metres; x0 strictly inside keeps r_g = 0
    z = np.ones(R)
    Qdot = _Product(Qo)
    Qx = Qdot(x[order])[perm]  # Q in the interleaved order
    status, it = "not converged", 0
    fnorm = max(1.0, float(np.abs(fi).max()))
    for it in range(1, 101):  # noqa: B007 - reported below
        r_d = Qx + fi + G.tdot(z) + (E.T @ y if me else 0.0)
        r_g = Gx + s - h
        r_p = E @ x - be if me else np.zeros(0)
        gap = float(s @ z)
        obj = 0.5 * float(x @ Qx) + float(fi @ x)
        pres = max(float(np.abs(r_g).max()) if R else 0.0, float(np.abs(r_p).max()) if me else 0.0)
        dres = float(np.abs(r_d).max()) / max(fnorm, float(np.abs(Qx).max()))
        if pres <= 1e-10 and dres <= 1e-9 and gap <= tol * max(1.0, abs(obj)):
            status = "optimal"
            break
        if watch.elapsed() > 1e3 * time_limit:
            status = "time limit"
            break
        W = z / s
        M = Qband + S(W).reshape(u + 1, N)
        try:
            kkt = _BandedKKT(_banded_factor(M), E)
        except np.linalg.LinAlgError:
            status = "numerical failure (Cholesky)"
            break
        mu = gap / max(R, 1)
        # predictor (affine scaling), then Mehrotra's corrector with the same factor
        dx, dy, ds, dz, _ = kkt.direction(G, r_d, r_g, r_p, s, z, W, s * z)
        a_aff = min(_max_step(s, ds), _max_step(z, dz))
        mu_aff = float((s + a_aff * ds) @ (z + a_aff * dz)) / max(R, 1)
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        r_c = s * z + ds * dz - sigma * mu
        dx, dy, ds, dz, Gdx = kkt.direction(G, r_d, r_g, r_p, s, z, W, r_c)
        alpha = min(1.0, 0.995 * min(_max_step(s, ds), _max_step(z, dz)))
        x += alpha * dx
        y += alpha * dy
        s += alpha * ds
        z += alpha * dz
        Gx += alpha * Gdx
        Qx = Qdot(x[order])[perm]  # Q in the interleaved order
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
        duals=(z, y) if ok else None,
    )
