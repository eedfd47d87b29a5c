"""IPOPT (through cyipopt) on the direct matrices of the path QP.

The Hessian ``Q`` and the Jacobian ``[A_in; A_eq]`` are constant and given exactly. IPOPT runs
Mehrotra's predictor-corrector when the problem has a known feasible point (the guarantee
methods, also with heading legs; ``q = 1``), warm started there; otherwise (``bezier_min``),
which may be infeasible, it uses the default adaptive barrier because that detects
infeasibility (Mehrotra's variant iterates on until the limit).
"""

import logging
from typing import Dict, Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = ["CURVATURE_MAX_ITER", "IPOPT_OPTIONS", "mehrotra_options", "solve", "solve_qp"]

_INF = 2e19  # IPOPT's infinity
_STATUS_OK = (0, 1)  # Solve_Succeeded, Solved_To_Acceptable_Level
_STATUS_INFEASIBLE = (2,)  # Infeasible_Problem_Detected

#: IPOPT options of every solve (``tol`` and ``max_cpu_time`` come from the call). The QP is
#: convex with a constant Hessian and Jacobian; Mehrotra's predictor-corrector, AMD ordering
#: in MUMPS and no minimum iterative refinement suit it. ``bound_relax_factor = 0`` keeps
#: IPOPT from relaxing the (already tightened) rows.
IPOPT_OPTIONS = {
    "print_level": 0,
    "sb": "yes",
    "constr_viol_tol": 1e-9,
    "acceptable_tol": 1e-7,
    "hessian_constant": "yes",
    "jac_c_constant": "yes",
    "jac_d_constant": "yes",
    "mu_strategy": "adaptive",
    "mehrotra_algorithm": "yes",
    "mumps_pivot_order": 0,
    "min_refinement_steps": 0,
    "bound_relax_factor": 0.0,
    "max_iter": 3000,
}


class _IpoptQP:
    """cyipopt callbacks of ``min 1/2 x^T Q x + f^T x`` s.t. ``A x`` in ``[cl, cu]``."""

    def __init__(self, Q, f, A):
        self.Q = sp.csr_matrix(Q)
        self.f = f
        self.A = sp.coo_matrix(A)
        self.A_csr = sp.csr_matrix(A)
        low = sp.tril(sp.coo_matrix(Q)).tocoo()
        self._hrow, self._hcol, self._hval = low.row, low.col, low.data
        self._jstruct = (self.A.row, self.A.col)
        self.iterations = 0

    def objective(self, x):
        return 0.5 * float(x @ (self.Q @ x)) + float(self.f @ x)

    def gradient(self, x):
        return self.Q @ x + self.f

    def constraints(self, x):
        return self.A_csr @ x

    def jacobianstructure(self):
        return self._jstruct

    def jacobian(self, x):
        return self.A.data

    def hessianstructure(self):
        return self._hrow, self._hcol

    def hessian(self, x, lagrange, obj_factor):
        return obj_factor * self._hval

    def intermediate(self, alg_mod, iter_count, *args):
        self.iterations = iter_count
        return True


#: iteration limit of a problem with curvature rows (feasible ones take 10-30 iterations;
#: proving infeasibility takes longer, and the path without the rows is known then)
CURVATURE_MAX_ITER = 30


def mehrotra_options(problem) -> Optional[Dict[str, object]]:
    """Options on top of :data:`IPOPT_OPTIONS` for ``problem``: Mehrotra's variant only where
    a feasible point is known (it cannot detect infeasibility); an iteration limit of
    :data:`CURVATURE_MAX_ITER` with curvature rows."""
    opts: Dict[str, object] = {}
    if problem.x_feasible is None:
        opts["mehrotra_algorithm"] = "no"
    if getattr(problem, "curvature", None) is not None:
        opts["max_iter"] = CURVATURE_MAX_ITER
    return opts or None


def solve(problem, time_limit: float, tol: float) -> SolveResult:
    """IPOPT on ``problem``'s matrices from :func:`~polytope_planner.path.solvers.
    initial_point`."""
    return solve_qp(
        problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
        initial_point(problem), time_limit, tol, options=mehrotra_options(problem),
    )  # fmt: skip


def _import_cyipopt():
    """cyipopt, with its per-callback INFO messages off: it logs every callback through
    ``logging`` when the root logger is at INFO (as a ROS node's is), about 60 KB/s of log
    at 20 plans/s, and the records cost time."""
    logging.getLogger("cyipopt").setLevel(logging.WARNING)
    import cyipopt

    set_level = getattr(cyipopt, "set_logging_level", None)
    if set_level is not None:
        set_level(logging.WARNING)
    return cyipopt


def solve_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, label="ipopt", options=None):
    """IPOPT on ``min 1/2 x^T Q x + f^T x`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq`` from
    ``x0``; ``options`` override :data:`IPOPT_OPTIONS`; ``label`` names the result's solver."""
    cyipopt = _import_cyipopt()

    watch = Stopwatch()
    N = Q.shape[0]
    A = sp.vstack([A_in, A_eq], format="coo")
    cl = np.concatenate([np.full(A_in.shape[0], -_INF), b_eq])
    cu = np.concatenate([b_in, b_eq])
    cb = _IpoptQP(Q, f, A)
    if A.shape[0] == 0:  # unconstrained: IPOPT needs m >= 0 but be explicit
        x = np.asarray(sp.linalg.spsolve(sp.csc_matrix(Q), -f)).reshape(-1)
        return SolveResult(x, True, "unconstrained", False, 0, watch.elapsed(), label)
    nlp = cyipopt.Problem(
        n=N,
        m=A.shape[0],
        problem_obj=cb,
        lb=np.full(N, -_INF),
        ub=np.full(N, _INF),
        cl=cl,
        cu=cu,
    )
    opts = dict(IPOPT_OPTIONS)
    opts.update(options or {})
    opts["tol"] = float(tol)
    opts["max_cpu_time"] = max(float(time_limit), 1e-3)
    for key, val in opts.items():
        nlp.add_option(key, val)
    try:
        x, info = nlp.solve(np.asarray(x0, dtype=float))
    finally:
        nlp.close()
    status = int(info["status"])
    msg = info["status_msg"]
    if isinstance(msg, bytes):
        msg = msg.decode("utf-8", "replace")
    ok = status in _STATUS_OK and np.all(np.isfinite(x))
    return SolveResult(
        x=np.asarray(x, dtype=float) if ok else None,
        ok=bool(ok),
        status="%s (%d)" % (msg, status),
        infeasible=status in _STATUS_INFEASIBLE,
        iterations=cb.iterations,
        time_ms=watch.elapsed(),
        solver=label,
    )
