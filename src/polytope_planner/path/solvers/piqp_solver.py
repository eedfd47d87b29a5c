"""PIQP (proximal interior point, BSD-2-Clause) on the direct matrices of the path QP.

PIQP's sparse solver factorises its regularised KKT system with a sparse LDL^T of its own,
with little per-call set-up, which makes it the fastest back-end here on the path QPs.
Medians per solve on the path QPs of 12 plans per map (exact free space, the best of two
solves each, all in one run): tb3_world 3.1 ms on the full problems, 1.1 ms screened
(:mod:`.screening`; IPOPT screened 12-21 ms, ``ipm`` screened 4.0 ms, Clarabel 10.8 ms and
DAQP 2.7 ms on the full problems), aws_bookstore 4.5 / 2.0 ms (IPOPT screened 28-42 ms),
willow_2010 23.6 / 5.8 ms (IPOPT screened 140 ms).

Accuracy: every row holds (tightened by :data:`FEASIBILITY_TOL`); the cost is within 1e-6 of
IPOPT's on well-scaled problems and within 1.1e-5 relative where the linear term is 1e4 times
the cost (held end points far from the origin of the local frame: the same 1e-5 as ``ipm``,
the control points within 0.1 mm of IPOPT's).

Its tolerances are absolute and relative residuals; the rows are tightened by
:data:`FEASIBILITY_TOL` so that a point within them is still inside the margin-tightened sets.
PIQP has no time limit: ``max_iter`` (200) bounds a solve instead (the path QPs take 10-20
iterations). 0.6.1 is the newest release with Python 3.8 wheels.
"""

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult

__all__ = ["FEASIBILITY_TOL", "solve", "solve_qp"]

#: PIQP's absolute primal residual tolerance (m); the rows are tightened by it
FEASIBILITY_TOL = 1e-9


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """PIQP on ``problem``'s matrices; ``tol`` is its relative tolerance."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        time_limit, tol,
    )  # fmt: skip


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, time_limit, tol, label="piqp") -> SolveResult:
    """PIQP on ``min 1/2 x^T Q x + f^T x`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``."""
    import piqp

    watch = Stopwatch()
    solver = piqp.SparseSolver()
    settings = solver.settings
    settings.verbose = False
    settings.eps_abs = FEASIBILITY_TOL
    settings.eps_rel = float(tol)
    if hasattr(settings, "max_iter"):
        settings.max_iter = 200
    has_eq = A_eq.shape[0] > 0
    has_in = A_in.shape[0] > 0
    solver.setup(
        sp.csc_matrix(Q),
        np.asarray(f, dtype=float),
        sp.csc_matrix(A_eq) if has_eq else None,
        np.asarray(b_eq, dtype=float) if has_eq else None,
        sp.csc_matrix(A_in) if has_in else None,
        h_u=np.asarray(b_in, dtype=float) - FEASIBILITY_TOL if has_in else None,
    )
    status = solver.solve()
    ok = status == piqp.PIQP_SOLVED
    x = np.array(solver.result.x, dtype=float) if ok else None
    if x is not None and not np.all(np.isfinite(x)):
        x, ok = None, False
    info = solver.result.info
    return SolveResult(
        x=x,
        ok=bool(ok),
        status=str(status),
        infeasible=status == piqp.PIQP_PRIMAL_INFEASIBLE,
        iterations=int(getattr(info, "iter", 0)),
        time_ms=watch.elapsed(),
        solver=label,
    )
