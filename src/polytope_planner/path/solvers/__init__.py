"""The QP back-ends of the path problem, and the check that a back-end can run here.

Every back-end solves the :class:`~polytope_planner.path.problem.PathProblem`
``min 1/2 x^T Q x + f^T x`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq`` and returns a
:class:`SolveResult`; :func:`solve_problem` picks one by name
(:data:`~polytope_planner.options.SOLVERS`):

- ``"ipopt"`` (default, :mod:`.ipopt`): cyipopt on the direct matrices, exact constant
  Hessian and Jacobian, started at the optimum and multipliers of its scout (``"ipm"``,
  :mod:`.screening`) where there is one, else at the known feasible point;
- ``"ipm"`` (:mod:`.ipm`): this package's Mehrotra interior point with a banded Cholesky of
  the normal matrix (half-bandwidth ``2 d + 1``); no infeasibility detection (an infeasible
  ``bezier_min`` simply fails);
- ``"highs"`` (:mod:`.highs`): highspy's active-set QP solver on the direct matrices;
- ``"piqp"`` (:mod:`.piqp_solver`): PIQP's proximal interior point on the direct matrices,
  the fastest here;
- ``"pyomo_ipopt"`` / ``"pyomo_highs"`` (:mod:`.pyomo_model`): the same problem as a Pyomo
  model, handed to cyipopt through its standard representation, or to Pyomo's HiGHS
  interface.

A new back-end is a module here with a function ``solve(problem, time_limit, tol) ->
SolveResult`` (a back-end with a scout in :data:`SCOUTED` also takes ``warm``, the scout's
:class:`SolveResult` for the problem's rows), one entry in :data:`BACKENDS` and in
:data:`SOLVER_REQUIREMENTS`, and its name in :data:`polytope_planner.options.SOLVERS`.
"""

import functools
import importlib
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from ...errors import SolverUnavailableError
from ...options import SOLVERS, choice

__all__ = [
    "BACKENDS",
    "SCOUTED",
    "SCREENED",
    "SOLVER_REQUIREMENTS",
    "SolveResult",
    "initial_point",
    "require_solver",
    "resolve_solver",
    "solve_problem",
    "solver_unavailable",
]

#: solver -> (module of this package, its function ``(problem, time_limit, tol) -> SolveResult``)
BACKENDS = {
    "ipopt": ("ipopt", "solve"),
    "ipm": ("ipm", "solve"),
    "highs": ("highs", "solve"),
    "piqp": ("piqp_solver", "solve"),
    "pyomo_ipopt": ("pyomo_model", "solve_ipopt"),
    "pyomo_highs": ("pyomo_model", "solve_highs"),
}

#: what each solver needs beyond numpy and scipy: (distribution, import name, minimum version)
SOLVER_REQUIREMENTS = {
    "ipopt": (("cyipopt", "cyipopt", "1.1"),),
    "ipm": (),
    "highs": (("highspy", "highspy", "1.7"),),
    "piqp": (("piqp", "piqp", "0.6.1"),),
    "pyomo_ipopt": (("pyomo", "pyomo", "6.4"), ("cyipopt", "cyipopt", "1.1")),
    "pyomo_highs": (("pyomo", "pyomo", "6.9.2"), ("highspy", "highspy", "1.7")),
}


@dataclass(frozen=True)
class SolveResult:
    """Outcome of one solve.

    Attributes
    ----------
    x : the variables at the solution, None on failure.
    ok : the solver reached its optimality criteria.
    status : the solver's words.
    infeasible : the solver proved the problem infeasible.
    iterations : iterations used (0 when the solver does not say).
    time_ms : wall time of the solve.
    solver : the back-end that ran (``"none"`` when nothing needed solving).
    duals : ``(y_in, y_eq)``, the multipliers of the rows ``A_in x <= b_in`` (>= 0) and
        ``A_eq x = b_eq`` at ``x`` (the Lagrangian ``f(x) + y_in^T (A_in x - b_in) + y_eq^T
        (A_eq x - b_eq)``), where the back-end gives them (:mod:`.ipm`), else None: a warm
        start for IPOPT (:mod:`.screening`).
    """

    x: Optional[np.ndarray]
    ok: bool
    status: str
    infeasible: bool
    iterations: int
    time_ms: float
    solver: str
    duals: Optional[Tuple[np.ndarray, np.ndarray]] = None


def _version_tuple(text: str):
    parts = []
    for piece in text.split("."):
        digits = "".join(ch for ch in piece if ch.isdigit()) if piece[:1].isdigit() else ""
        if not digits:
            break
        parts.append(int(digits))
    return tuple(parts)


def resolve_solver(solver: str) -> str:
    """The back-end that ``solver`` names: ``"auto"`` is ``"piqp"`` where PIQP is installed,
    else the own ``"ipm"`` (which needs nothing beyond numpy and scipy); any other name is
    itself.

    >>> resolve_solver("ipopt")
    'ipopt'
    >>> resolve_solver("auto") in ("piqp", "ipm")
    True
    """
    if solver != "auto":
        return solver
    return "piqp" if solver_unavailable("piqp") is None else "ipm"


@functools.lru_cache(maxsize=None)
def solver_unavailable(solver: str) -> Optional[str]:
    """Why ``solver`` cannot run here, in one line, or None when it can.

    Checks the optional packages of :data:`SOLVER_REQUIREMENTS` without importing them, so
    a missing optional solver costs nothing until it is asked for.
    """
    import importlib.util

    try:
        from importlib import metadata
    except ImportError:  # pragma: no cover - Python < 3.8
        metadata = None
    for dist, module, minimum in SOLVER_REQUIREMENTS.get(solver, ()):
        if importlib.util.find_spec(module) is None:
            return "solver %r needs the Python package %s >= %s, which is not installed" % (
                solver,
                dist,
                minimum,
            )
        version = None
        if metadata is not None:
            try:
                version = metadata.version(dist)
            except metadata.PackageNotFoundError:
                version = None
        if version is not None and _version_tuple(version) < _version_tuple(minimum):
            return "solver %r needs %s >= %s; this environment has %s %s" % (
                solver,
                dist,
                minimum,
                dist,
                version,
            )
    return None


def require_solver(solver: str) -> None:
    """Raise unless ``solver`` is known and can run here.

    Raises
    ------
    InvalidParameterError
        An unknown solver (the message lists the valid ones).
    SolverUnavailableError
        Its optional package is missing or too old.
    """
    choice(solver, "solver", SOLVERS)
    reason = solver_unavailable(solver)
    if reason is not None:
        raise SolverUnavailableError(reason)


def initial_point(problem) -> np.ndarray:
    """The solvers' starting point: the known feasible point, else the polyline guess."""
    return problem.x_feasible if problem.x_feasible is not None else problem.x_guess


#: the back-ends that solve screened relaxations (:mod:`.screening`); the Pyomo routes always
#: solve the full model, the reference the others are tested against
SCREENED = ("ipopt", "ipm", "highs", "piqp")
#: screened back-end -> (module, function) of the cheaper back-end whose relaxations find
#: its working set first (:mod:`.screening`; :func:`.ipm.scout`, the interior point to
#: IPOPT's optimality test): IPOPT pays about 3 ms per iteration on a willow_2010 path QP (MUMPS on
#: the full KKT system), the banded interior point 0.6 ms, so IPOPT solves one relaxation
#: instead of two, started at the scout's optimum and multipliers (0-2 iterations instead of
#: 7-15: mostly IPOPT's optimality test passes there without a step); its answer is still
#: checked against every row
SCOUTED = {"ipopt": ("ipm", "scout")}


def solve_problem(
    problem,
    solver: str = "ipopt",
    time_limit: float = 1.0,
    tol: float = 1e-9,
    screen: bool = True,
):
    """Solve ``problem`` with ``solver`` (one of :data:`~polytope_planner.options.SOLVERS`)
    within ``time_limit`` seconds to tolerance ``tol``; ``screen``: on the rows that can bind
    (:mod:`.screening`, the back-ends of :data:`SCREENED`), else on all rows.

    Returns a :class:`SolveResult`; never raises on solver failure (``ok`` is False then).
    A problem with nothing to constrain (``q = 1`` without headings) is its known straight
    segment, returned without a solve.

    Raises
    ------
    InvalidParameterError, SolverUnavailableError
        See :func:`require_solver`.
    """
    require_solver(solver)
    if problem.q == 1 and problem.A_in.shape[0] == 0 and problem.A_eq.shape[0] == 0:
        x0 = initial_point(problem)
        return SolveResult(x0.copy(), True, "straight segment", False, 0, 0.0, "none")
    module, function = BACKENDS[solver]
    backend = getattr(importlib.import_module("." + module, __name__), function)
    if screen and solver in SCREENED:
        from .screening import solve_screened

        scout = None
        if solver in SCOUTED:
            module, function = SCOUTED[solver]
            scout = getattr(importlib.import_module("." + module, __name__), function)
        return solve_screened(problem, backend, time_limit, tol, scout)
    return backend(problem, time_limit, tol)
