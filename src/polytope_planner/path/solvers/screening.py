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
from typing import Callable

import numpy as np

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = ["MAX_ROUNDS", "MIN_ROWS", "SCREEN_SLACK", "VIOLATION_TOL", "solve_screened"]

#: (m) rows within this of binding (at the start, or at a relaxation's optimum) are kept
SCREEN_SLACK = 0.01
#: a row violated by more than this (m, IPOPT's ``constr_viol_tol``) joins the working set
VIOLATION_TOL = 1e-9
#: relaxations before the full problem is solved
MAX_ROUNDS = 4
#: problems with fewer inequality rows are solved in full
MIN_ROWS = 200


def _relaxation(problem, rows: np.ndarray):
    """``problem`` with the inequality rows ``rows`` only (a shallow copy: the other arrays
    are shared, never written)."""
    relaxed = copy.copy(problem)
    relaxed.A_in = problem.A_in[rows]
    relaxed.b_in = problem.b_in[rows]
    return relaxed


def solve_screened(problem, backend: Callable, time_limit: float, tol: float) -> SolveResult:
    """``backend(problem, time_limit, tol)`` on relaxations of ``problem`` (module docstring),
    each started at :func:`~polytope_planner.path.solvers.initial_point`; the result is the
    full problem's. Its ``status`` ends with the rows kept
    and the rounds, its ``iterations`` and ``time_ms`` count every round."""
    A, b = problem.A_in, problem.b_in
    R = A.shape[0]
    if R < MIN_ROWS:
        return backend(problem, time_limit, tol)
    watch = Stopwatch()
    keep = b - A.dot(initial_point(problem)) < SCREEN_SLACK
    if problem.x_guess is not None:
        keep |= A.dot(problem.x_guess) - b > -SCREEN_SLACK
    iterations = 0
    sol = None
    for rounds in range(1, MAX_ROUNDS + 1):
        left = time_limit - 1e-3 * watch.elapsed()
        if left <= 0.0:
            break
        sol = backend(_relaxation(problem, np.flatnonzero(keep)), left, tol)
        iterations += sol.iterations
        if not sol.ok:  # infeasible relaxation: infeasible problem; else the solver failed
            break
        res = A.dot(sol.x) - b
        violated = res > VIOLATION_TOL
        if not violated.any():
            status = "%s; screened: %d of %d rows, %d rounds" % (
                sol.status,
                int(keep.sum()),
                R,
                rounds,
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
