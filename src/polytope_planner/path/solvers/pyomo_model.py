"""The path problem as a Pyomo model: the inspectable, extensible reference formulation.

:func:`build_pyomo_model` writes the same QP as the direct matrices of
:class:`~polytope_planner.path.problem.PathProblem` (a unit test checks that its standard
representation equals them). Two back-ends solve it: ``pyomo_ipopt`` hands its standard
representation (:func:`qp_from_pyomo`) to cyipopt (Pyomo's own cyipopt / ipopt interfaces
need PyNumero's ASL or an ``ipopt`` executable), ``pyomo_highs`` uses Pyomo's HiGHS
interface.
"""

from typing import Dict

import numpy as np
import scipy.sparse as sp

from ...timing import Stopwatch
from . import SolveResult, initial_point
from .ipopt import mehrotra_options, solve_qp

__all__ = ["build_pyomo_model", "qp_from_pyomo", "solve_highs", "solve_ipopt"]


def solve_ipopt(problem, time_limit: float, tol: float) -> SolveResult:
    """The Pyomo model's standard representation solved by cyipopt; the time includes
    building the model."""
    watch = Stopwatch()
    model = build_pyomo_model(problem)
    qp = qp_from_pyomo(model, problem)
    res = solve_qp(
        qp["Q"], qp["f"], qp["A_in"], qp["b_in"], qp["A_eq"], qp["b_eq"],
        initial_point(problem), max(1e-3, time_limit - 1e-3 * watch.elapsed()), tol,
        label="pyomo_ipopt", options=mehrotra_options(problem),
    )  # fmt: skip
    return SolveResult(
        res.x, res.ok, res.status, res.infeasible, res.iterations,
        watch.elapsed(), "pyomo_ipopt",
    )  # fmt: skip


def solve_highs(problem, time_limit: float, tol: float) -> SolveResult:
    """The Pyomo model solved by Pyomo's HiGHS interface; the time includes building the
    model (``tol`` is not used)."""
    watch = Stopwatch()
    return _solve_pyomo_highs(build_pyomo_model(problem), problem, time_limit, watch)


def build_pyomo_model(problem):
    """The problem (paper (28)) as a ``pyomo.environ.ConcreteModel`` to inspect or extend.

    Components:

    - ``origin[c]``: the start point; the coordinates below are relative to it, as in
      :class:`~polytope_planner.path.problem.PathProblem` (map coordinates are
      ``origin + P``);
    - ``P[i, c]``: the control points (``i = 0..n-1``, ``c = 0, 1``); ``P[0, :]`` and
      ``P[n-1, :]`` are fixed to the start and the goal, i.e. 0 and ``goal - origin`` (and
      the held points of a repair, all but ``problem.free``, where they are);
    - ``point[p, c]``: the constrained points (Bézier points, or B-spline points for
      ``bspline_guarantee``) as expressions of ``P``;
    - ``inside[r]``: the tightened half-space rows ``a_r . point <= b_r - margin`` (heading
      rows untightened); ``on_line[r]``: the equalities;
    - ``bend[r]``: the curvature rows ``sum_s coef_rs . P[support_rs] <= rhs_r``
      (:mod:`polytope_planner.path.curvature`; none without a curvature bound);
    - ``cost``: ``int_0^1 |z'|^2`` (the exact Gram form), plus the ``smoothing`` regulariser
      when the problem has one.

    Solve it with any Pyomo QP solver (e.g. ``SolverFactory("highs")``) or with
    :func:`~polytope_planner.path.solvers.solve_problem` (``solver="pyomo_ipopt"``).
    """
    import pyomo.environ as pyo

    n, d = problem.n, problem.degree
    m = pyo.ConcreteModel(name="bspline_path_%s_d%d_n%d" % (problem.method, d, n))
    m.I = pyo.RangeSet(0, n - 1)
    m.C = pyo.RangeSet(0, 1)
    m.origin = pyo.Param(m.C, initialize={c: float(problem.origin[c]) for c in range(2)})
    m.P = pyo.Var(m.I, m.C, initialize=0.0)
    P0 = problem.local_control_points(initial_point(problem))
    for i in range(n):
        for c in range(2):
            m.P[i, c].value = float(P0[i, c])
    free = set(int(i) for i in problem.free)
    for i in range(n):
        if i not in free:  # P_1, P_n and the held points of a repair
            for c in range(2):
                m.P[i, c].fix(float(P0[i, c]))
    m.margin = pyo.Param(initialize=problem.margin, mutable=True)
    used = np.unique(np.concatenate([problem.ineq_point, problem.eq_point]))
    m.Pts = pyo.Set(initialize=[int(p) for p in used])
    sup, wts = problem.point_support, problem.point_weights

    def point_rule(mdl, p, c):
        return sum(float(w) * mdl.P[int(i), c] for i, w in zip(sup[p], wts[p]) if w != 0.0)

    m.point = pyo.Expression(m.Pts, m.C, rule=point_rule)
    m.R_in = pyo.RangeSet(0, problem.ineq_point.size - 1)
    m.R_eq = pyo.RangeSet(0, problem.eq_point.size - 1)

    tight = problem.ineq_tight
    if tight is None:
        tight = np.ones(problem.ineq_point.size, dtype=bool)

    def in_rule(mdl, r):
        p = int(problem.ineq_point[r])
        a = problem.ineq_a[r]
        rhs = float(problem.ineq_b[r]) - (mdl.margin if tight[r] else 0.0)
        return float(a[0]) * mdl.point[p, 0] + float(a[1]) * mdl.point[p, 1] <= rhs

    def eq_rule(mdl, r):
        p = int(problem.eq_point[r])
        a = problem.eq_a[r]
        return float(a[0]) * mdl.point[p, 0] + float(a[1]) * mdl.point[p, 1] == float(
            problem.eq_b[r]
        )

    m.inside = pyo.Constraint(m.R_in, rule=in_rule)
    m.on_line = pyo.Constraint(m.R_eq, rule=eq_rule)
    bend = problem.curvature
    m.R_bend = pyo.RangeSet(0, (0 if bend is None else bend.rhs.size) - 1)

    def bend_rule(mdl, r):
        terms = [
            float(bend.coef[r, s, c]) * mdl.P[int(bend.support[r, s]), c]
            for s in range(bend.support.shape[1])
            for c in range(2)
            if bend.coef[r, s, c] != 0.0
        ]
        return sum(terms) <= float(bend.rhs[r])

    m.bend = pyo.Constraint(m.R_bend, rule=bend_rule)
    H = problem.H_objective.toarray()
    nz = np.argwhere(np.triu(H) != 0.0)
    m.cost = pyo.Objective(
        expr=sum(
            (1.0 if i == j else 2.0) * float(H[i, j]) * m.P[int(i), c] * m.P[int(j), c]
            for i, j in nz
            for c in range(2)
        ),
        sense=pyo.minimize,
    )
    return m


def _var_index(model, problem) -> Dict[int, int]:
    k = problem.free.size
    return {id(model.P[int(i), c]): r + c * k for r, i in enumerate(problem.free) for c in (0, 1)}


def qp_from_pyomo(model, problem) -> Dict[str, object]:
    """The standard representation of ``model`` (:func:`build_pyomo_model`) as the QP matrices
    ``Q, f, const, A_in, b_in, A_eq, b_eq`` over the variables of ``problem``."""
    from pyomo.repn import generate_standard_repn

    idx = _var_index(model, problem)
    N = problem.num_variables
    repn = generate_standard_repn(model.cost.expr, compute_values=True, quadratic=True)
    qr, qc, qv = [], [], []
    for (v1, v2), coef in zip(repn.quadratic_vars, repn.quadratic_coefs):
        i, j = idx[id(v1)], idx[id(v2)]
        qr += [i, j]
        qc += [j, i]
        qv += [coef, coef]  # 1/2 x^T Q x with Q_ij + Q_ji = 2 coef
    Q = sp.csc_matrix((qv, (qr, qc)), shape=(N, N))
    f = np.zeros(N)
    for v, coef in zip(repn.linear_vars, repn.linear_coefs):
        f[idx[id(v)]] += coef
    const = float(repn.constant)

    def rows(con_block, equality):
        rr, cc, vv, rhs = [], [], [], []
        for r, con in enumerate(con_block.values()):
            rp = generate_standard_repn(con.body, compute_values=True)
            for v, coef in zip(rp.linear_vars, rp.linear_coefs):
                rr.append(r)
                cc.append(idx[id(v)])
                vv.append(coef)
            bound = pyo_value(con.upper)
            rhs.append(bound - float(rp.constant))
        M = sp.csr_matrix((vv, (rr, cc)), shape=(len(con_block), N))
        return M, np.array(rhs, dtype=float)

    from pyomo.environ import value as pyo_value

    A_in, b_in = rows(model.inside, False)
    if len(model.bend):
        A_bend, b_bend = rows(model.bend, False)
        A_in = sp.vstack([A_in, A_bend], format="csr")
        b_in = np.concatenate([b_in, b_bend])
    A_eq, b_eq = rows(model.on_line, True)
    return {"Q": Q, "f": f, "const": const, "A_in": A_in, "b_in": b_in, "A_eq": A_eq, "b_eq": b_eq}


def _solve_pyomo_highs(model, problem, time_limit: float, watch: Stopwatch) -> SolveResult:
    """Pyomo's HiGHS interface (``pyomo.contrib.solver``; the older ``appsi_highs`` handles
    linear objectives only)."""
    import pyomo.environ as pyo
    from pyomo.contrib.solver.common.factory import SolverFactory

    opt = SolverFactory("highs")
    res = opt.solve(
        model,
        time_limit=max(1e-3, float(time_limit)),
        load_solutions=False,
        raise_exception_on_nonoptimal_result=False,
        tee=False,
    )
    cond = str(res.termination_condition)
    ok = "convergencecriteriasatisfied" in cond.lower().replace("_", "")
    x = None
    if ok:
        res.solution_loader.load_vars()
        P = np.array([[pyo.value(model.P[i, c]) for c in range(2)] for i in range(problem.n)])
        x = problem.variables(P + problem.origin)
    return SolveResult(
        x=x,
        ok=ok,
        status=cond,
        infeasible="infeasible" in cond.lower(),
        iterations=0,
        time_ms=watch.elapsed(),
        solver="pyomo_highs",
    )
