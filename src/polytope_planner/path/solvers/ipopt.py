"""IPOPT (through cyipopt) on the direct matrices of the path QP.

The Hessian ``Q`` and the Jacobian ``[A_in; A_eq]`` are constant and given exactly. IPOPT runs
Mehrotra's predictor-corrector when the problem has a known feasible point (the guarantee
methods, also with heading legs; ``q = 1``), warm started there; otherwise (``bezier_min``),
which may be infeasible, it uses the default adaptive barrier because that detects
infeasibility (Mehrotra's variant iterates on until the limit). Given the optimum and
multipliers of the banded interior point (:mod:`.ipm`, the scout of :mod:`.screening`), IPOPT
starts there instead (:data:`WARM_START_OPTIONS`) and checks and polishes it in 1-2
iterations; a warm start that fails is followed by the cold one.

Cost of one call (IPOPT 3.11.9, MUMPS 5.5 sequential on reference BLAS, Debian's
coinor-libipopt-dev; no OpenMP in these libraries, and ``linear_solver`` has only MUMPS: the
HSL solvers need a libhsl that is not installed). Counted with a wrapper of ``dmumps_c``
(``LD_PRELOAD``) on a tb3_world relaxation of 100 variables and 61 rows: 7.6 ms for 8
iterations, of which MUMPS 4.1 ms in 26 calls (one analysis 0.29 ms, 8 factorisations
0.24 ms and 16 solves 0.11 ms each, for a KKT matrix of order 161: MUMPS's fixed cost per
call, e.g. ``dmumps_compute_memory_save`` with its Fortran string compares, which the MUMPS
driver runs after every call), cyipopt's ``Problem`` (IPOPT's option registry) 0.3 ms,
IPOPT's own work the rest (about a fifth of it in ``getrusage``, IPOPT's timers, which sum
over the process's threads). Per call that is about 0.8 ms before the first iteration and
0.5-1 ms per iteration (28 variables and 8 rows: 0.8 + 0.55 per iteration); on willow_2010's
large relaxations the factorisations dominate (1424 variables, 2595 rows: 13 of 6.8 ms). So
the lever is the number of iterations: warm started at the scout's optimum the same
relaxations take 1 iteration (2.6 and 26 ms instead of 7.4 and 163 ms).

Speed (measured on the path QPs of 20 plans each on tb3_world, 22 QPs of 6-66 variables and
28-629 rows, and aws_bookstore, 27 QPs of 6-470 variables and 28-3389 rows; medians per solve,
old and new alternated in one run on a shared 2-CPU machine, +-20 % noise):

- where the time goes (``perf``): about half in MUMPS (one factorisation and two solves per
  Mehrotra iteration, each MUMPS call also sizing its save/restore structure:
  ``dmumps_compute_memory_save``, the libgfortran string compares and ``memcmp`` of the
  profile), a fixed ~0.3 ms per iteration plus ~1.8 us per row; cyipopt's callbacks and
  ``Problem`` construction ~5 %;
- the warm start (:data:`IPOPT_OPTIONS`): ``mehrotra_algorithm`` switches IPOPT to an LP cold
  start (least-squares primals, ``bound_push`` 10, ``bound_frac`` 0.2,
  ``bound_mult_init_val`` 10) that discards the known interior point; IPOPT's standard
  initialisation from ``x0`` (``least_square_init_primal no``, ``bound_push`` =
  ``bound_frac`` = 1e-2, ``bound_mult_init_val`` 1) takes 7.7 instead of 10.4 iterations on
  tb3_world and 9.8 instead of 12.7 on aws_bookstore, at the same optimum;
- ``mumps_mem_percent`` 100 (IPOPT's default 1000 makes MUMPS allocate ten times its
  estimate at every factorisation): -5 % on tb3_world, -1 % on aws_bookstore;
- callbacks on arrays built once (CSR matrix-vector products, the Jacobian and Hessian
  patterns read off the CSR arrays, no ``scipy.sparse.vstack`` / ``tril``): -3 % / -1 %;
- together: tb3_world 11.7 -> 7.7 ms per solve (1.08 -> 0.98 ms per iteration), aws_bookstore
  23.1 -> 17.5 ms.

Warm start at the scout's optimum (:data:`WARM_START_OPTIONS`; the relaxations IPOPT solved
in the 20 seeded queries of ``benchmark/bench_query.py`` on tb3_world and aws_bookstore, 48
QPs, the interior point's optimum and multipliers as the start, best of 3): pushes of 1e-9
and ``mu_init`` 1e-9: median 2.8 ms, 1 iteration (at most 5); pushes of 1e-6: 2 iterations;
1e-10: as 1e-9; the monotone barrier without Mehrotra from there: 2 iterations, +25 %;
``accept_every_trial_step``: no change. The optimum equals the cold start's to 1.4e-8
relative in cost. IPOPT's optimum from its own cold solve as the start (the best case):
0-1 iterations. IPOPT's step at the scout's optimum was the scout's slack: its duality gap
(``tol`` relative) and dual residual left IPOPT's first test (``tol`` absolute on the dual
infeasibility and complementarity) failing by 1e-7 or so; with the scout solved to
``screening.SCOUT_TOL_FACTOR`` times ``tol`` and pushes of 1e-12 the first test passes in
16 of 17 / 20 of 20 / 11 of 19 warm starts (tb3_world / aws_bookstore / willow_2010, the
same 20 queries): a call is then IPOPT's fixed cost, 1.1 ms against 2.6-2.8 ms with one
step on tb3_world (with the same scout, pushes of 1e-9: 5 of 17 at 0, 1e-11: 16). The
willow_2010 warm starts that still stepped (25-60 ms each on its large relaxations) had
complementarity products of up to 4e-8 (the scout's gap is relative to an objective of -3e7
there), dual residuals of up to 4e-9, and the pushes' own products (1e-12 times rows of
50-80 m times multipliers of up to 140); with the scout's absolute test
(:func:`.ipm.scout`) and pushes of 1e-14: 18 of 20 / 20 of 20 / 20 of 20 at iteration 0,
IPOPT's 20 calls on willow_2010 165 -> 64 ms.

Tried and not kept (same runs): MUMPS ``mumps_permuting_scaling 0``, ``mumps_pivot_order`` 5
or 7 (+30-45 %), ``mumps_pivtol`` 0 (+10 %), ``mumps_pivtol`` 1e-8, ``mumps_scaling 0``,
``linear_system_scaling none``, ``nlp_scaling_method none``, ``max_soc 0``,
``accept_every_trial_step``, ``fast_step_computation``, ``max_refinement_steps 0`` (all within
the noise: each iteration already is one factorisation and two solves, no refinement, no
inertia correction); the monotone barrier without Mehrotra (0.85 instead of 1.0 ms per
iteration but 11-16 iterations); a primal-dual warm start (constraint multipliers
``mu / slack``, ``warm_start_init_point``: 7.0 iterations on tb3_world but 11.7 on
aws_bookstore); other ``bound_push`` / ``bound_frac`` / ``slack_bound_push`` /
``bound_mult_init_val`` values (within the noise or worse); the Wolfe dual as the IPOPT
problem (KKT of size ``2 N + m`` instead of ``N + 2 m``, multipliers warm started from the
primal slacks: slower per iteration, and the primal recovered from the multipliers violates
rows by up to 7e-8); presolving rows that cannot be active (outside the level set
``cost <= cost(x0)``: only 0-5 % of the rows, x0 is far from the optimum).
"""

import logging
from typing import Dict, Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point
from .ipm import _Product

__all__ = [
    "CURVATURE_MAX_ITER",
    "IPOPT_OPTIONS",
    "WARM_START_OPTIONS",
    "mehrotra_options",
    "solve",
    "solve_qp",
]

_INF = 2e19  # IPOPT's infinity
_STATUS_OK = (0, 1)  # Solve_Succeeded, Solved_To_Acceptable_Level
_STATUS_INFEASIBLE = (2,)  # Infeasible_Problem_Detected

#: IPOPT options of every solve (``tol`` and ``max_cpu_time`` come from the call). The QP is
#: convex with a constant Hessian and Jacobian; Mehrotra's predictor-corrector, AMD ordering
#: in MUMPS and no minimum iterative refinement suit it. ``bound_relax_factor = 0`` keeps
#: IPOPT from relaxing the (already tightened) rows. The initialisation options are IPOPT's
#: own defaults without ``mehrotra_algorithm`` (they change nothing for the adaptive barrier
#: of :func:`mehrotra_options`); the figures are in the module docstring.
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
    # warm start at x0: IPOPT's standard initialisation, which mehrotra_algorithm replaces by
    # its LP cold start (least-squares primals, bound_push 10, bound_frac 0.2,
    # bound_mult_init_val 10) that throws the known interior point away
    "least_square_init_primal": "no",
    "bound_push": 1e-2,
    "bound_frac": 1e-2,
    "bound_mult_init_val": 1.0,
    # MUMPS work space 100 % above its estimate instead of 1000 %
    "mumps_mem_percent": 100,
}


#: options on top of :data:`IPOPT_OPTIONS` for a primal-dual warm start at an (almost)
#: optimal point and its multipliers (:func:`solve_qp` ``duals``): IPOPT keeps the point and
#: the multipliers but for pushes of 1e-14 off their bounds (relative to ``max(1, |b|)``:
#: 1e-12 times a row's 50-80 m in willow_2010's local frame times its multiplier of up to
#: 140 made complementarity products of 7e-9, above IPOPT's first test), and starts the
#: barrier there;
#: at the scout's optimum to ``screening.SCOUT_TOL_FACTOR`` times the tolerance IPOPT's first
#: optimality test usually passes (0 iterations), else 1-2 iterations instead of 7-15 from
#: the known feasible point (module docstring)
WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-14,
    "warm_start_slack_bound_push": 1e-14,
    "warm_start_mult_bound_push": 1e-14,
    "mu_init": 1e-14,
}


class _IpoptQP:
    """cyipopt callbacks of ``min 1/2 x^T Q x + f^T x`` s.t. ``A x`` in ``[cl, cu]``, with every
    array built once (the Jacobian and Hessian values are constant) and the products
    scipy's compiled CSR loops on the raw arrays (:class:`.ipm._Product`: no scipy.sparse
    dispatch per callback)."""

    def __init__(self, Q, f, A):
        self.f = f
        self._Q = _Product(Q.indptr, Q.indices, Q.data, Q.shape)
        self._A = _Product(A.indptr, A.indices, A.data, A.shape)
        self._jstruct = _coo_pattern(A)
        self._jval = A.data
        self._hstruct, self._hval = _lower_triangle(Q)
        self.iterations = 0

    def objective(self, x):
        return float(x.dot(0.5 * self._Q(x) + self.f))

    def gradient(self, x):
        return self._Q(x) + self.f

    def constraints(self, x):
        return self._A(x)

    def jacobianstructure(self):
        return self._jstruct

    def jacobian(self, x):
        return self._jval

    def hessianstructure(self):
        return self._hstruct

    def hessian(self, x, lagrange, obj_factor):
        return obj_factor * self._hval

    def intermediate(self, alg_mod, iter_count, *args):
        self.iterations = iter_count
        return True


def _as_csr(M, symmetric: bool = False) -> sp.csr_matrix:
    """``M`` as a CSR matrix; a ``symmetric`` CSC matrix by its own arrays (they are those
    of the CSR form of ``M^T = M``: no conversion)."""
    if sp.isspmatrix_csr(M):
        return M
    if symmetric and sp.isspmatrix_csc(M):
        return sp.csr_matrix((M.data, M.indices, M.indptr), shape=M.shape)
    return sp.csr_matrix(M)


def _stack_rows(A: sp.csr_matrix, B: sp.csr_matrix) -> sp.csr_matrix:
    """``[A; B]`` from the CSR arrays (``scipy.sparse.vstack`` goes through COO)."""
    return sp.csr_matrix(
        (
            np.concatenate([A.data, B.data]),
            np.concatenate([A.indices, B.indices]),
            np.concatenate([A.indptr, B.indptr[1:] + A.indptr[-1]]),
        ),
        shape=(A.shape[0] + B.shape[0], A.shape[1]),
    )


def _coo_pattern(M: sp.csr_matrix):
    """(rows, columns) of the stored entries of the CSR matrix ``M``, in ``M.data`` order."""
    rows = np.repeat(np.arange(M.shape[0], dtype=np.int32), np.diff(M.indptr))
    return rows, M.indices.astype(np.int32, copy=False)


def _lower_triangle(Q: sp.csr_matrix):
    """((rows, columns), values) of the lower triangle of the symmetric CSR matrix ``Q``."""
    rows, cols = _coo_pattern(Q)
    low = cols <= rows
    return (rows[low], cols[low]), Q.data[low]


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


def solve(problem, time_limit: float, tol: float, warm: Optional[SolveResult] = None):
    """IPOPT on ``problem``'s matrices from :func:`~polytope_planner.path.solvers.
    initial_point`, or warm started at ``warm``'s point and multipliers
    (:attr:`SolveResult.duals`, for ``problem``'s rows) when it has them. A warm start that
    does not end at an optimum is followed by the cold one in the time left (its iterations
    and time count in the result)."""
    args = (problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq)
    options = mehrotra_options(problem)
    first = None
    if warm is not None and warm.x is not None and warm.duals is not None:
        first = solve_qp(*args, warm.x, time_limit, tol, options=options, duals=warm.duals)
        if first.ok:
            return first
        time_limit -= 1e-3 * first.time_ms
        if time_limit <= 0.0:
            return first
    sol = solve_qp(*args, initial_point(problem), time_limit, tol, options=options)
    if first is None:
        return sol
    return SolveResult(
        sol.x,
        sol.ok,
        "%s (after a failed warm start: %s)" % (sol.status, first.status),
        sol.infeasible,
        first.iterations + sol.iterations,
        first.time_ms + sol.time_ms,
        sol.solver,
    )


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


def solve_qp(
    Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, label="ipopt", options=None, duals=None
):
    """IPOPT on ``min 1/2 x^T Q x + f^T x`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq`` from
    ``x0``; ``options`` override :data:`IPOPT_OPTIONS`; ``label`` names the result's solver.
    ``duals``: ``(y_in, y_eq)``, multipliers of the rows at ``x0`` (as
    :attr:`SolveResult.duals`): a primal-dual warm start (:data:`WARM_START_OPTIONS`, which
    ``options`` may override)."""
    cyipopt = _import_cyipopt()

    watch = Stopwatch()
    N = Q.shape[0]
    Q = _as_csr(Q, symmetric=True)
    A = _stack_rows(_as_csr(A_in), _as_csr(A_eq)) if A_eq.shape[0] else _as_csr(A_in)
    if A.shape[0] == 0:  # unconstrained: IPOPT needs m >= 0 but be explicit
        x = np.asarray(sp.linalg.spsolve(sp.csc_matrix(Q), -f)).reshape(-1)
        return SolveResult(x, True, "unconstrained", False, 0, watch.elapsed(), label)
    cl = np.concatenate([np.full(A_in.shape[0], -_INF), b_eq])
    cu = np.concatenate([b_in, b_eq])
    cb = _IpoptQP(Q, np.asarray(f, dtype=float), A)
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
    if duals is not None:
        opts.update(WARM_START_OPTIONS)
        lagrange = np.concatenate(
            [np.asarray(duals[0], dtype=float), np.asarray(duals[1], dtype=float)]
        )
    opts.update(options or {})
    opts["tol"] = float(tol)
    opts["max_cpu_time"] = max(float(time_limit), 1e-3)
    for key, val in opts.items():
        nlp.add_option(key, val)
    try:
        if duals is None:
            x, info = nlp.solve(np.asarray(x0, dtype=float))
        else:
            # a list: cyipopt 1.2 (Noetic's pin) tests ``lagrange == []``, which an array
            # turns into numpy's elementwise comparison
            x, info = nlp.solve(np.asarray(x0, dtype=float), lagrange=lagrange.tolist())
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
