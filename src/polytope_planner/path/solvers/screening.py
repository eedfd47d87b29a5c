"""Row screening: solve the path QP on the rows that can bind, then check every row.

A path QP has hundreds to tens of thousands of half-space rows (every Bézier point in every
half-space of its convex set) but only a handful bind at the optimum: on the path QPs of
12 plans on tb3_world (exact free space) 2-9 rows of 495-1476. An interior point's cost per
iteration grows with the rows (IPOPT with MUMPS: about 1 ms per iteration with 1 row, 5 ms
with 1286 on this package's test machine), so the back-end solves a *relaxation* that keeps a
working set of rows, and the solution is checked against all of them:

- the working set starts with the rows within :data:`SCREEN_SLACK` of binding (or violated)
  at the problem's guess (``x_guess``: control points spread along the corridor's shortest
  polyline, which the optimum follows) and at the starting point;
- a relaxation's optimum that satisfies every row (within :data:`VIOLATION_TOL`) is the
  optimum of the full problem (it is feasible there, and no feasible point does better in
  the relaxation); otherwise the violated rows and those within :data:`SCREEN_SLACK` of
  binding join the set and the relaxation is solved again from the same starting point
  (which satisfies every row when it is the known feasible point);
- a relaxation that is infeasible proves the full problem infeasible; after
  :data:`MAX_ROUNDS` relaxations the full problem is solved.

A back-end may have a *scout* (``solvers.SCOUTED``: IPOPT's is the banded interior point
:mod:`.ipm`): on a problem with a known feasible point (and at least
:data:`SCOUT_MIN_VARIABLES` variables), the scout's relaxations grow the working set first, by
the same rule, until the scout's optimum satisfies every row; the back-end then solves that
set, usually once, started at the scout's optimum and multipliers (``warm``; zero for the
rows the scout's last relaxation did not have), and its own optimum is checked against every
row as above (a scout that fails or is wrong costs time, never the answer: without an
optimum that satisfies every row there is no warm start, and a warm start that fails is
followed by the back-end's cold one). A problem with fewer than :data:`MIN_ROWS` rows is
scouted whole. The first relaxation lacks a binding row on most long corridors (19 of 20
path QPs of willow_2010, 2 rounds each), and a round of IPOPT from the feasible point costs
about 5 times one of the scout there (698 variables, 739 rows: 36 ms against 6 ms, IPOPT's
MUMPS factorisation of the whole KKT system against a banded Cholesky of the normal matrix);
from the scout's optimum IPOPT needs 1-2 iterations instead of 7-15 (:mod:`.ipopt`), none
at all in most calls when the scout solves to :data:`SCOUT_TOL_FACTOR` times the tolerance,
which saves more than the scout costs on small problems too. Over the 20 seeded queries of
``benchmark/bench_query.py`` (CPU time of the calls; tb3_world / aws_bookstore /
willow_2010): IPOPT solves 20 / 20 / 20 instead of 29 / 30 / 22 times, median 2.6 / 4.0 /
8.9 ms per solve instead of 8.3 / 10.4 / 23.6 ms, 56 / 97 / 287 ms in all instead of
219 / 409 / 1139 ms, while the scout's solves take 61 / 186 / 471 ms instead of
17 / 195 / 547 ms (``benchmark/bench_query.md``).

Problems with fewer than :data:`MIN_ROWS` rows are solved in full: a second round would cost
more than the rows saved. Measured on the path QPs of 12 plans per map (IPOPT, exact free
space, the best of two solves each, full and screened alternated in one run; medians per
solve): tb3_world 49.3 -> 12.0 ms (1-2 rounds, 41-125 of 644-1286 rows kept), aws_bookstore
54.7 -> 28.0 ms (2 rounds), willow_2010 372 -> 140 ms (2 rounds, a third to a fifth of
4226-16603 rows kept); the costs agree with the full solves to 5e-9 relative. Starting the
set from the unconstrained optimum instead of the guess kept up to half of the rows on
willow_2010 (297 ms); a slack of 3 mm or 3 cm instead of 1 cm changed the time by less than
the noise.
"""

import copy
import dataclasses
from typing import Callable, Optional

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = [
    "MAX_ROUNDS",
    "MIN_ROWS",
    "SCOUT_MIN_VARIABLES",
    "SCOUT_SHARE",
    "SCOUT_TOL_FACTOR",
    "SCREEN_SLACK",
    "VIOLATION_TOL",
    "solve_screened",
]

#: (m) rows within this of binding (at the start, or at a relaxation's optimum) are kept
SCREEN_SLACK = 0.01
#: a row violated by more than this (m, IPOPT's ``constr_viol_tol``) joins the working set
VIOLATION_TOL = 1e-9
#: relaxations before the full problem is solved
MAX_ROUNDS = 4
#: problems with fewer inequality rows are solved in full
MIN_ROWS = 200
#: share of the time limit the scout's relaxations may take
SCOUT_SHARE = 0.25
#: the scout solves to ``tol`` times this (the duality gap relative to the objective): its
#: optimum and multipliers then meet IPOPT's own optimality test at IPOPT's first check
#: (dual infeasibility, complementarity after the warm start's pushes and the rows to
#: 1e-9, absolute), so IPOPT confirms the optimum without a Newton step in most calls
#: instead of taking 1-2; the 20 seeded queries of ``benchmark/bench_query.py`` (tb3_world /
#: aws_bookstore / willow_2010): IPOPT at iteration 0 in 16 of 17 / 20 of 20 / 11 of 19 warm
#: starts instead of 0 / 0 / 0, for 13 / 14 / 13 % more scout iterations; with the scout's
#: absolute test (``ipm.SCOUT_ABS_FACTOR``) and pushes of 1e-14 instead of 1e-12, 18 of 20
#: / 20 of 20 / 20 of 20
SCOUT_TOL_FACTOR = 1e-4
#: problems with fewer variables are not scouted (none: the scout's optimum is the back-end's
#: warm start, which saves more than the scout costs also on small problems; module docstring)
SCOUT_MIN_VARIABLES = 0


def _relaxation(problem, rows: np.ndarray):
    """``problem`` with the inequality rows ``rows`` only (a shallow copy: the other arrays
    are shared, never written)."""
    relaxed = copy.copy(problem)
    relaxed.A_in = _take_rows(problem.A_in, rows)
    relaxed.b_in = problem.b_in[rows]
    return relaxed


def _take_rows(A, rows: np.ndarray) -> sp.csr_matrix:
    """The rows ``rows`` (increasing) of the CSR matrix ``A``, sliced from its arrays
    (scipy's fancy row indexing costs several times more on these sizes)."""
    if not sp.isspmatrix_csr(A):
        return sp.csr_matrix(A)[rows]
    starts = A.indptr[:-1][rows]
    counts = A.indptr[1:][rows] - starts
    indptr = np.zeros(rows.size + 1, dtype=A.indptr.dtype)
    np.cumsum(counts, out=indptr[1:])
    at = np.repeat(starts - indptr[:-1], counts) + np.arange(indptr[-1])
    return sp.csr_matrix((A.data[at], A.indices[at], indptr), shape=(rows.size, A.shape[1]))


def _scout(problem, scout: Callable, keep: np.ndarray, rounds: int, time_limit: float, tol: float):
    """``(working set, rounds run, warm start)``: ``keep`` grown by ``scout``'s relaxations as
    in :func:`solve_screened`, at most ``rounds`` of them, until one's optimum satisfies every
    row; the set reached so far when a relaxation fails or the time runs out. The warm start
    is the last relaxation's result with its multipliers spread over all of ``problem``'s rows
    (zero on the rows it did not have) when its optimum satisfies every row, else None."""
    A, b = problem.A_in, problem.b_in
    watch = Stopwatch()
    ran = 0
    for _ in range(rounds):
        left = time_limit - 1e-3 * watch.elapsed()
        if left <= 0.0:
            break
        rows = np.flatnonzero(keep)
        sol = scout(_relaxation(problem, rows), left, SCOUT_TOL_FACTOR * tol)
        ran += 1
        if not sol.ok:
            break
        res = A.dot(sol.x) - b
        violated = res > VIOLATION_TOL
        keep = keep | violated | (res > -SCREEN_SLACK)
        if not violated.any():
            return keep, ran, _spread(sol, rows, A.shape[0])
    return keep, ran, None


def _spread(sol: SolveResult, rows: np.ndarray, R: int) -> Optional[SolveResult]:
    """``sol`` of the relaxation on ``rows`` with its inequality multipliers on all ``R`` rows
    (zero on the others); None when ``sol`` has no multipliers."""
    if sol.duals is None:
        return None
    y_in = np.zeros(R)
    y_in[rows] = sol.duals[0]
    return dataclasses.replace(sol, duals=(y_in, sol.duals[1]))


def _restrict(warm: Optional[SolveResult], rows: np.ndarray) -> Optional[SolveResult]:
    """The warm start of :func:`_spread` on the relaxation with ``rows``."""
    if warm is None:
        return None
    return dataclasses.replace(warm, duals=(warm.duals[0][rows], warm.duals[1]))


def solve_screened(
    problem, backend: Callable, time_limit: float, tol: float, scout: Optional[Callable] = None
) -> SolveResult:
    """``backend(problem, time_limit, tol)`` on relaxations of ``problem`` (module docstring),
    each started at :func:`~polytope_planner.path.solvers.initial_point`; the result is the
    full problem's. With a ``scout`` (a cheaper back-end, same signature) and a known
    feasible point and at least :data:`SCOUT_MIN_VARIABLES` variables, the scout's
    relaxations grow the working set first (at most ``MAX_ROUNDS - 1`` of them,
    :data:`SCOUT_SHARE` of the time), so that ``backend`` usually solves one relaxation
    only, warm started (``backend(relaxation, time_limit, tol, warm=...)``) at the scout's
    optimum and multipliers when the scout's optimum satisfies every row; a problem with
    fewer than :data:`MIN_ROWS` rows is then scouted and solved in full. Its ``status`` ends
    with the rows kept and the rounds (the scout's in brackets), its ``iterations`` and
    ``time_ms`` count every round of ``backend``."""
    A, b = problem.A_in, problem.b_in
    R = A.shape[0]
    scouting = (
        scout is not None
        and problem.x_feasible is not None
        and problem.Q.shape[0] >= SCOUT_MIN_VARIABLES
    )
    if R < MIN_ROWS:
        if not scouting:
            return backend(problem, time_limit, tol)
        watch = Stopwatch()
        first = scout(problem, SCOUT_SHARE * time_limit, SCOUT_TOL_FACTOR * tol)
        warm = first if first.ok and first.duals is not None else None
        left = max(time_limit - 1e-3 * watch.elapsed(), 0.0)
        if warm is None:
            return backend(problem, left, tol)
        sol = backend(problem, left, tol, warm=warm)
        status = "%s; warm start: %s" % (sol.status, first.solver)
        return dataclasses.replace(sol, status=status, time_ms=watch.elapsed())
    watch = Stopwatch()
    keep = b - A.dot(initial_point(problem)) < SCREEN_SLACK
    if problem.x_guess is not None:
        keep |= A.dot(problem.x_guess) - b > -SCREEN_SLACK
    scouted = 0
    warm = None
    if scouting and MAX_ROUNDS > 1:
        keep, scouted, warm = _scout(
            problem, scout, keep, MAX_ROUNDS - 1, SCOUT_SHARE * time_limit, tol
        )
    iterations = 0
    sol = None
    for rounds in range(scouted + 1, MAX_ROUNDS + 1):
        left = time_limit - 1e-3 * watch.elapsed()
        if left <= 0.0:
            break
        rows = np.flatnonzero(keep)
        if warm is None:
            sol = backend(_relaxation(problem, rows), left, tol)
        else:  # the first round after the scout's: at its optimum
            sol = backend(_relaxation(problem, rows), left, tol, warm=_restrict(warm, rows))
            warm = None
        iterations += sol.iterations
        if not sol.ok:  # infeasible relaxation: infeasible problem; else the solver failed
            break
        res = A.dot(sol.x) - b
        violated = res > VIOLATION_TOL
        if not violated.any():
            status = "%s; screened: %d of %d rows, %d rounds%s" % (
                sol.status,
                int(keep.sum()),
                R,
                rounds,
                " (%d scouting)" % scouted if scouted else "",
            )
            return SolveResult(sol.x, True, status, False, iterations, watch.elapsed(), sol.solver)
        keep |= violated | (res > -SCREEN_SLACK)
    else:  # the working set did not settle: the full problem
        left = time_limit - 1e-3 * watch.elapsed()
        if left > 0.0:
            sol = backend(problem, left, tol)
            iterations += sol.iterations
    if sol is None:
        return SolveResult(None, False, "time limit", False, iterations, watch.elapsed(), "none")
    return SolveResult(
        sol.x, sol.ok, sol.status, sol.infeasible, iterations, watch.elapsed(), sol.solver
    )
