"""HiGHS (through highspy): its active-set QP solver on the direct matrices of the path QP."""

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult

__all__ = ["solve", "solve_qp"]

#: HiGHS's QP solver accepts primal infeasibilities up to this tolerance: the rows are
#: tightened by that much more so that the result is still inside the margin-tightened sets
FEASIBILITY_TOL = 1e-7


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """HiGHS on ``problem``'s matrices (``tol`` is not used: HiGHS's own tolerances apply)."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq, time_limit
    )


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, time_limit, label="highs") -> SolveResult:
    """HiGHS on ``min 1/2 x^T Q x + f^T x`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``."""
    import highspy

    watch = Stopwatch()
    N = Q.shape[0]
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", max(float(time_limit), 1e-3))
    h.setOptionValue("primal_feasibility_tolerance", FEASIBILITY_TOL)
    h.setOptionValue("dual_feasibility_tolerance", 1e-9)
    b_in = np.asarray(b_in) - FEASIBILITY_TOL
    inf = highspy.kHighsInf
    h.addVars(N, np.full(N, -inf), np.full(N, inf))
    h.changeColsCost(N, np.arange(N, dtype=np.int32), np.asarray(f, dtype=float))
    A = sp.vstack([A_in, A_eq], format="csr")
    lower = np.concatenate([np.full(A_in.shape[0], -inf), b_eq])
    upper = np.concatenate([b_in, b_eq])
    if A.shape[0]:
        h.addRows(
            A.shape[0],
            lower,
            upper,
            A.nnz,
            A.indptr.astype(np.int32),
            A.indices.astype(np.int32),
            A.data.astype(float),
        )
    # HiGHS: the lower triangle, column-wise
    Ql = sp.tril(sp.csc_matrix(Q), format="csc")
    h.passHessian(
        N,
        Ql.nnz,
        highspy.HessianFormat.kTriangular,
        Ql.indptr.astype(np.int32),
        Ql.indices.astype(np.int32),
        Ql.data.astype(float),
    )
    h.run()
    ms = h.getModelStatus()
    name = h.modelStatusToString(ms)
    ok = ms == highspy.HighsModelStatus.kOptimal
    x = np.array(h.getSolution().col_value, dtype=float) if ok else None
    infeasible = ms == highspy.HighsModelStatus.kInfeasible
    info = h.getInfo()
    iters = int(getattr(info, "qp_iteration_count", 0) or 0)
    return SolveResult(
        x=x,
        ok=bool(ok),
        status=name,
        infeasible=bool(infeasible),
        iterations=iters,
        time_ms=watch.elapsed(),
        solver=label,
    )
