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
assembled in Fortran order and factorised in place. With equality rows the Newton system is
one banded matrix (:class:`_AugmentedKKT`: each row's multiplier placed after its row's last
variable, banded LU by ``gbtrf``), never a Schur complement ``E M^-1 E^T`` (its ``M^-1 E^T``
costs the variables times the rows: on willow_2010's largest relaxations, 1948 variables,
5254 rows and 63 equality rows, most of an iteration) nor a BLAS-3 product (OpenBLAS threads
those, which costs several times their work on a loaded machine). On the scouts' path QPs
of the 20 seeded queries of ``benchmark/bench_query.py`` (the same iterations, the same
optimum; CPU time, the two trees alternated on a loaded 2-CPU machine): 0.43 -> 0.25 ms per
iteration on tb3_world, 0.53 -> 0.34 ms on aws_bookstore, 1.4 -> 1.1 ms on willow_2010 with
the Schur complement by ``tbtrs`` (session 8); then with the augmented band and the
transposed products on the same arrays (:meth:`_Product.transposed`: no sort in the set-up)
706 -> 302 ms for willow_2010's 47 scout solves (1.10 -> 0.44 ms per iteration), 150 -> 112
ms for aws_bookstore's 52 (``benchmark/bench_query.md``).
"""

import functools
from typing import Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = ["REFINE_TOL", "SCOUT_ABS_FACTOR", "scout", "solve", "solve_qp"]

#: the scout's absolute tolerance (:func:`scout`) in units of its (relative) ``tol``: with
#: ``screening.SCOUT_TOL_FACTOR`` 1e-4 and IPOPT's ``tol`` 1e-9, complementarity products of
#: at most 1e-10 and a dual residual of 1e-11 relative, a tenth of IPOPT's first optimality
#: test (1e-9 absolute; the path QPs' gradients are at most 100 or so). The relative gap
#: alone left single products of 4e-8 (willow_2010: the objective without its constant is
#: -3e7 there, so the gap to 1e-13 relative is 3e-6 absolute) and dual residuals of 4e-9:
#: IPOPT then took a step, 25-60 ms on willow_2010's large relaxations
SCOUT_ABS_FACTOR = 1e3
#: a Newton direction of the augmented band whose equality rows are off by more than this
#: (m; a hundredth of the primal residual test) gets one step of iterative refinement: near
#: the end the band's weights span 1e-12 .. 1e14 and the LU's equality residual grows with
#: them (a heading case of ``test_headings.py`` stalled without it); on the 20 seeded
#: queries' scouts of tb3_world, aws_bookstore and willow_2010: 8 of about 2600 directions
REFINE_TOL = 1e-12

try:  # scipy's compiled CSR / CSC products on raw arrays, without a scipy.sparse object
    from scipy.sparse._sparsetools import csc_matvec as _csc_matvec
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - every scipy since 0.14 has them
    _csr_matvec = _csc_matvec = None


class _Product:
    """``x -> M x`` for the CSR arrays ``(indptr, indices, data)`` of an ``(R, C)`` matrix
    fixed during a solve (float64 vectors; the rows' entries in any order, duplicates
    summed); :meth:`transposed` gives ``x -> M^T x`` on the same arrays."""

    def __init__(self, indptr, indices, data, shape):
        self.shape = (int(shape[0]), int(shape[1]))
        self._csc = False  # the arrays are the CSC arrays of the (shape) operator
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

    def transposed(self) -> "_Product":
        """``x -> M^T x``: the CSR arrays of ``M`` are the CSC arrays of ``M^T``, so scipy's
        CSC loop runs on them as they are (no sort, unlike :meth:`of_entries` of the
        transposed entries)."""
        t = _Product.__new__(_Product)
        t.shape = (self.shape[1], self.shape[0])
        t._csc = not self._csc
        t._args = t.shape + self._args[2:]
        return t

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous):
            x = np.ascontiguousarray(x, dtype=np.float64)
        y = np.zeros(self.shape[0])
        loop = _csc_matvec if self._csc else _csr_matvec
        if loop is None:  # pragma: no cover
            n_row, n_col, indptr, indices, data = self._args
            major = np.repeat(np.arange(n_col if self._csc else n_row), np.diff(indptr))
            if self._csc:
                return np.bincount(indices, weights=data * x[major], minlength=n_row)
            return np.bincount(major, weights=data * x[indices], minlength=n_row)
        loop(*self._args, x, y)
        return y


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """The interior point on ``problem``'s matrices from
    :func:`~polytope_planner.path.solvers.initial_point`."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        initial_point(problem), time_limit, tol, problem.degree,
    )  # fmt: skip


def scout(problem, time_limit: float, tol: float) -> SolveResult:
    """:func:`solve` as IPOPT's scout (:mod:`.screening`): to the duality gap ``tol``
    relative and, absolute, every complementarity product to ``SCOUT_ABS_FACTOR * tol`` and
    the dual residual to a tenth of that relative (:data:`SCOUT_ABS_FACTOR`), so that IPOPT
    warm started at the optimum confirms it without a step."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        initial_point(problem), time_limit, tol, problem.degree,
        abs_tol=SCOUT_ABS_FACTOR * tol,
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
        self._GT = self._G.transposed()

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
    return min(1.0, float((v[neg] / -dv[neg]).min()))


class _BandedKKT:
    """Solves ``M dx = rhs`` (no equality rows) with ``M = L L^T`` given by its banded
    Cholesky factor ``L``."""

    def __init__(self, L: np.ndarray):
        self.L = L

    def direction(self, G, r_d, r_g, r_p, s, z, W, r_c):
        """Newton direction ``(dx, dy, [ds, dz], G dx)`` for the complementarity target
        ``r_c`` (see :func:`solve_qp`; ``ds`` and ``dz`` in one array, as the loop keeps
        ``s`` and ``z``; ``dy`` empty)."""
        t = (z * r_g - r_c) / s
        dx = _banded_solve(self.L, -r_d - G.tdot(t))
        Gdx = G.dot(dx)
        return dx, _NO_ROWS, np.concatenate([-r_g - Gdx, t + W * Gdx]), Gdx


class _AugmentedKKT:
    """Solves ``[[M, E^T], [E, 0]]`` as one banded matrix: each equality row's multiplier
    placed right after the last variable of its row (interleaved order), so the augmented
    matrix keeps a narrow band (``M``'s plus the multipliers inserted within it), factorised
    by banded LU with partial pivoting (LAPACK ``gbtrf``, BLAS-2 only; the matrix is
    indefinite) instead of a Schur complement, whose ``M^-1 E^T`` grows with the rows' number
    times the variables' (willow_2010's largest relaxations: 1948 variables, 63 equality
    rows; the half-bandwidth grows by the multipliers inserted within it, 7 -> 10 or so).
    The layout (the band's positions of ``M``'s lower band storage and of ``E``'s entries)
    is built once per solve; an iteration scatters ``M``'s band into it, factorises in place
    and solves twice (``gbtrs``)."""

    def __init__(self, N: int, u: int, ec, er, ev, me: int, products=None):
        """``N`` variables, ``M``'s lower band storage with ``u`` subdiagonals, ``E``'s
        entries ``(er, ec, ev)`` (columns interleaved); ``products``: ``(Q, E, E^T)`` as
        :class:`_Product` for the refinement of :meth:`direction`."""
        self.products = products
        last = np.full(me, -1, dtype=np.int64)  # each row's last column (-1: empty row)
        if er.size:
            by_row = np.argsort(er, kind="stable")
            ers, ecs = er[by_row], ec[by_row]
            first = np.flatnonzero(np.r_[True, ers[1:] != ers[:-1]])
            last[ers[first]] = np.maximum.reduceat(ecs, first)
        keys = np.concatenate([2 * np.arange(N), 2 * last + 1])  # multiplier after its row
        seq = np.argsort(keys, kind="stable")
        at = np.empty(N + me, dtype=np.int64)
        at[seq] = np.arange(N + me)
        self.var_at, self.mul_at = at[:N], at[N:]
        self.n = N + me
        # M's lower band storage: column j, offset r holds M[j + r, j]
        src, low_i, low_j = _band_entries(N, u)
        bi, bj = self.var_at[low_i], self.var_at[low_j]
        ei, ej = self.mul_at[er], self.var_at[ec]
        k = int(max(np.abs(bi - bj).max(initial=0), np.abs(ei - ej).max(initial=0)))
        self.k = k
        self.ld = 3 * k + 1  # gbtrf's storage: A[i, j] at ab[2 k + i - j, j]

        def flat(i, j):
            return j * self.ld + 2 * k + i - j

        # both triangles in one scatter (a diagonal entry is written twice, the same value)
        self.both = np.concatenate([flat(bj, bi), flat(bi, bj)])
        self.src = np.concatenate([src, src])
        self.template = np.bincount(  # E and E^T (duplicates summed)
            np.concatenate([flat(ei, ej), flat(ej, ei)]),
            weights=np.concatenate([ev, ev]),
            minlength=self.ld * self.n,
        )
        self.lu = self.piv = None

    def factor(self, band: np.ndarray):
        """Factorise with ``M``'s lower band storage ``band`` (flat, Fortran order); raises
        LinAlgError when the matrix is singular or not finite."""
        ab = self.template.copy()
        ab[self.both] = band[self.src]
        ab = ab.reshape((self.ld, self.n), order="F")
        lu, piv, info = _lapack("gbtrf")(ab, self.k, self.k, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError("augmented matrix singular (%d)" % info)
        if not np.isfinite(lu).all():
            raise np.linalg.LinAlgError("factor not finite")
        self.lu, self.piv = lu, piv
        return self

    def solve(self, rhs_x: np.ndarray, rhs_y: np.ndarray):
        """``(dx, dy)`` with ``M dx + E^T dy = rhs_x``, ``E dx = rhs_y``."""
        b = np.empty(self.n)
        b[self.var_at] = rhs_x
        b[self.mul_at] = rhs_y
        sol, info = _lapack("gbtrs")(self.lu, self.k, self.k, b, self.piv, overwrite_b=1)
        if info != 0:
            raise ValueError("illegal value in argument %d of gbtrs" % -info)
        return sol[self.var_at], sol[self.mul_at]

    def direction(self, G, r_d, r_g, r_p, s, z, W, r_c):
        """Newton direction ``(dx, dy, [ds, dz], G dx)`` for the complementarity target
        ``r_c`` (see :func:`solve_qp`), refined once when its equality rows are off by more
        than :data:`REFINE_TOL`."""
        Qdot, E, ET = self.products
        t = (z * r_g - r_c) / s
        rx, ry = -r_d - G.tdot(t), -r_p
        dx, dy = self.solve(rx, ry)
        ey = ry - E(dx)
        if float(np.abs(ey).max()) > REFINE_TOL:  # one step of iterative refinement
            ex = rx - (Qdot(dx) + G.tdot(W * G.dot(dx)) + ET(dy))
            ddx, ddy = self.solve(ex, ey)
            dx += ddx
            dy += ddy
        Gdx = G.dot(dx)
        return dx, dy, np.concatenate([-r_g - Gdx, t + W * Gdx]), Gdx


_NO_ROWS = np.zeros(0)


@functools.lru_cache(maxsize=8)  # a problem's relaxations share N
def _band_entries(N: int, u: int):
    """``(flat, i, j)`` of the entries ``M[i, j]`` (``i >= j``) inside the lower band
    storage of an ``N x N`` matrix with ``u`` subdiagonals: ``flat`` their positions in
    it (Fortran order, ``u + 1`` rows), ``i`` and ``j`` their rows and columns (cached by
    ``(N, u)``, read-only: the scout's relaxations of a problem share them)."""
    jj, rr = np.divmod(np.arange((u + 1) * N), u + 1)
    inside = jj + rr < N
    out = (np.flatnonzero(inside), jj[inside] + rr[inside], jj[inside])
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def _segment_pairs(w: int, u: int):
    """``(a, b)``: the pairs ``a >= b`` of a row segment of ``w`` columns that the band of
    ``u`` subdiagonals holds (``a - b <= u``), in ``np.tril_indices`` order (cached,
    read-only)."""
    aa, bb = np.tril_indices(w)
    inside = (aa - bb) <= u
    out = (aa[inside], bb[inside])
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def _interleaving(N: int):
    """``(perm, order)`` of :func:`solve_qp` for ``N`` variables: interleaved index ->
    original index and its inverse (cached, read-only)."""
    k = N // 2
    perm = np.empty(N, dtype=np.int64)
    perm[0::2] = np.arange(k)
    perm[1::2] = np.arange(k) + k
    order = np.empty(N, dtype=np.int64)
    order[perm] = np.arange(N)
    perm.setflags(write=False)
    order.setflags(write=False)
    return perm, order


def _band_layout(G: _BandedRows, u: int):
    """``(positions, products)``: ``G^T diag(W) G`` adds ``W[r] * products[r, i]`` at the
    flat Fortran-order positions ``positions[r, i]`` of the lower band storage (``u + 1``
    rows) of the interleaved matrix, for the pairs ``a >= b`` of row ``r``'s segment."""
    aa, bb = _segment_pairs(G.w, u)
    positions = (G.start[:, None] + bb[None, :]) * (u + 1) + (aa - bb)[None, :]
    return positions, G.seg[:, aa] * G.seg[:, bb]


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, d, label="ipm", abs_tol=None):
    """Mehrotra predictor-corrector interior point for the path QP.

    ``min 1/2 x^T Q x + f^T x`` s.t. ``G x + s = h``, ``s >= 0``, ``E x = b_eq``. Eliminating
    ``ds`` and ``dz`` from the Newton system leaves ``(Q + G^T (Z/S) G) dx + E^T dy = rhs``,
    ``E dx = -r_p``; the matrix is banded (half-bandwidth ``2 d + 1``) when the variables are
    interleaved ``x_2, y_2, x_3, y_3, ...``, so each iteration is one banded Cholesky plus two
    solves (predictor, corrector); with equality rows one banded LU of the whole system
    (:class:`_AugmentedKKT`). Every
    matrix of the loop is a numpy array (the band) or the raw CSR
    arrays of a product built once (:class:`_Product`). Convergence: primal residual
    <= 1e-10 m, dual residual <= 1e-9 relative, duality gap ``s^T z <= tol * |objective|``.
    There is no infeasibility certificate: an infeasible problem ends as a failure (Cholesky
    breakdown or no convergence in 100 iterations), never as a wrong answer. An optimum comes
    with its multipliers ``(z, y)`` (:attr:`~polytope_planner.path.solvers.SolveResult.duals`),
    IPOPT's warm start (:mod:`.screening`); with ``abs_tol`` (:func:`scout`) also every
    complementarity product ``s_i z_i <= abs_tol`` and the dual residual ``<= abs_tol / 10``
    relative."""
    watch = Stopwatch()
    N = Q.shape[0]
    # interleaved index -> original index, and original index -> interleaved index
    perm, order = _interleaving(N)
    fi = np.asarray(f, dtype=float)[perm]
    G = _BandedRows(A_in, N, order)  # the permuted matrices without scipy's fancy indexing
    me = A_eq.shape[0]
    er, ec, ev = _entries(A_eq)  # the equality rows, sparse and (E^T) dense
    ec = order[ec]
    E = _Product.of_entries(er, ec, ev, (me, N))
    ET = E.transposed()
    h = np.asarray(b_in, dtype=float)
    be = np.asarray(b_eq, dtype=float)
    R = G.R
    u = max(2 * d + 1, G.w - 1)
    u = min(u, N - 1)
    qr, qc, qv = _symmetric_entries(Q)
    qr, qc = order[qr], order[qc]
    Qdot = _Product.of_entries(qr, qc, qv, (N, N))  # Q in the interleaved order
    low = qr >= qc
    Qband = np.bincount(  # lower band storage, Fortran order
        qc[low] * (u + 1) + (qr[low] - qc[low]), weights=qv[low], minlength=(u + 1) * N
    )
    augmented = _AugmentedKKT(N, u, ec, er, ev, me, (Qdot, E, ET)) if me else None
    # G^T (Z/S) G = sum_r W_r g_r g_r^T: the products g_ra g_rb and their band positions are
    # the same at every iteration, only the weights W change; so the band is Qband + S W
    # with S[position, r] = the products of row r: one compiled product per iteration
    positions, products = _band_layout(G, u)
    pairs = products.shape[1]  # row r's pairs are S^T's row r: its CSR arrays as they are
    S = _Product(
        np.arange(0, R * pairs + 1, pairs), positions.ravel(), products.ravel(), (R, (u + 1) * N)
    ).transposed()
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
            if abs_tol is None or (
                dres <= 0.1 * abs_tol and float((s * z).max(initial=0.0)) <= abs_tol
            ):
                status = "optimal"
                break
        if watch.elapsed() > 1e3 * time_limit:
            status = "time limit"
            break
        W = z / s
        band = Qband + S(W)
        try:
            if augmented is not None:
                kkt = augmented.factor(band)
            else:
                M = band.reshape((u + 1, N), order="F")
                kkt = _BandedKKT(_banded_factor(M, overwrite=True))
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
