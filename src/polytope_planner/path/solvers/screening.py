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
:mod:`.ipm`): on a problem with a known feasible point and at least
:data:`SCOUT_MIN_VARIABLES` variables, the scout's relaxations grow the working set first, by
the same rule, until the scout's optimum satisfies every row; the back-end then solves that
set, usually once, and its own optimum is checked against every row as above (a scout that
fails or is wrong costs time, never the answer). The first relaxation lacks a binding row on
most long corridors (19 of 20 path QPs of willow_2010, 2 rounds each), and a round of IPOPT
costs about 5 times one of the scout there (698 variables, 739 rows: 36 ms against 6 ms,
IPOPT's MUMPS factorisation of the whole KKT system against a banded Cholesky of the normal
matrix); on small problems (tb3_world: 28-170 variables, half of them settled in one round)
IPOPT's fixed cost per call dominates and the scout's round would cost as much as it saves.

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
from typing import Callable, Optional

import numpy as np

from ...timing import Stopwatch
from . import SolveResult, initial_point

__all__ = [
    "MAX_ROUNDS",
    "MIN_ROWS",
    "SCOUT_MIN_VARIABLES",
    "SCOUT_SHARE",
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
#: problems with fewer variables are not scouted: the scout's first relaxation would cost
#: about as much as the back-end rounds it saves (module docstring)
SCOUT_MIN_VARIABLES = 200


def _relaxation(problem, rows: np.ndarray):
    """``problem`` with the inequality rows ``rows`` only (a shallow copy: the other arrays
    are shared, never written)."""
    relaxed = copy.copy(problem)
    relaxed.A_in = problem.A_in[rows]
    relaxed.b_in = problem.b_in[rows]
    return relaxed


def _scout(problem, scout: Callable, keep: np.ndarray, rounds: int, time_limit: float, tol: float):
    """``(working set, rounds run)``: ``keep`` grown by ``scout``'s relaxations as in
    :func:`solve_screened`, at most ``rounds`` of them, until one's optimum satisfies every
    row; the set reached so far when a relaxation fails or the time runs out."""
    A, b = problem.A_in, problem.b_in
    watch = Stopwatch()
    ran = 0
    for _ in range(rounds):
        left = time_limit - 1e-3 * watch.elapsed()
        if left <= 0.0:
            break
        sol = scout(_relaxation(problem, np.flatnonzero(keep)), left, tol)
        ran += 1
        if not sol.ok:
            break
        res = A.dot(sol.x) - b
        violated = res > VIOLATION_TOL
        keep = keep | violated | (res > -SCREEN_SLACK)
        if not violated.any():
            break
    return keep, ran


def solve_screened(
    problem, backend: Callable, time_limit: float, tol: float, scout: Optional[Callable] = None
) -> SolveResult:
    """``backend(problem, time_limit, tol)`` on relaxations of ``problem`` (module docstring),
    each started at :func:`~polytope_planner.path.solvers.initial_point`; the result is the
    full problem's. With a ``scout`` (a cheaper back-end, same signature) and a known
    feasible point and at least :data:`SCOUT_MIN_VARIABLES` variables, the scout's
    relaxations grow the working set first (at most
    ``MAX_ROUNDS - 1`` of them, :data:`SCOUT_SHARE` of the time), so that ``backend``
    usually solves one relaxation only. Its ``status`` ends with the rows kept and the
    rounds (the scout's in brackets), its ``iterations`` and ``time_ms`` count every round."""
    A, b = problem.A_in, problem.b_in
    R = A.shape[0]
    if R < MIN_ROWS:
        return backend(problem, time_limit, tol)
    watch = Stopwatch()
    keep = b - A.dot(initial_point(problem)) < SCREEN_SLACK
    if problem.x_guess is not None:
        keep |= A.dot(problem.x_guess) - b > -SCREEN_SLACK
    scouted = 0
    scouting = scout is not None and problem.x_feasible is not None and MAX_ROUNDS > 1
    if scouting and problem.Q.shape[0] >= SCOUT_MIN_VARIABLES:
        keep, scouted = _scout(problem, scout, keep, MAX_ROUNDS - 1, SCOUT_SHARE * time_limit, tol)
    iterations = 0
    sol = None
    for rounds in range(scouted + 1, MAX_ROUNDS + 1):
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
