"""The QP back-ends agree with each other and with the Pyomo model; optional ones fail with a
one-line error."""

import functools

import numpy as np
import pytest
from path_cases import check_path, pyomo_rows, rung_map, sequence, step_map, wedge_map

from polytope_planner.errors import SolverUnavailableError
from polytope_planner.options import METHODS
from polytope_planner.path import solvers
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.plan import PathOptions, plan_path
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import solve_problem
from polytope_planner.path.solvers.pyomo_model import build_pyomo_model


def test_ipm_backend_on_tjunctions_and_infeasible_problems():
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cor = build_corridor(pm, seq.indices)
    for method in METHODS:
        problem = build_problem(cor, seq.start, seq.goal, ProblemSpec(3, method))
        assert problem.A_eq.shape[0] > 0  # the T-junction portal lines
        ref, r = solve_problem(problem, "ipopt"), solve_problem(problem, "ipm")
        assert r.ok and problem.cost(r.x) == pytest.approx(problem.cost(ref.x), rel=1e-6)
        assert problem.max_violation(r.x) <= 1e-9
    pm, seq = wedge_map()
    problem = build_problem(
        build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3, "bezier_min")
    )
    assert not solve_problem(problem, "ipm").ok
    opts = PathOptions(method="bezier_min", solver="ipm")
    path = plan_path(pm, seq, options=opts)
    check_path(path, seq, opts)
    assert path.method == "bezier_guarantee" and path.solver == "ipm"


@functools.lru_cache(maxsize=None)
def solver_case(method, d):
    pm, s, g = rung_map(6, 11)
    return build_problem(build_corridor(pm, range(6)), s, g, ProblemSpec(d, method))


def skip_unless_available(solver):
    reason = solvers.solver_unavailable(solver)
    if reason:
        pytest.skip(reason)


def test_ipm_banded_factor_solves_and_refuses_indefinite_or_nan_matrices():
    """The direct LAPACK calls: the factor solves ``M x = r`` of a random positive definite
    banded matrix (checked against a dense solve); an indefinite or NaN matrix is a
    LinAlgError (the interior point's "numerical failure"), never a factor."""
    import scipy.sparse as sp

    from polytope_planner.path.solvers.ipm import _band_of, _banded_factor, _banded_solve

    rng = np.random.default_rng(5)
    N, u = 40, 3
    B = sp.diags([rng.normal(size=N - k) for k in range(u + 1)], list(range(u + 1))).toarray()
    M = B @ B.T + 0.1 * np.eye(N)  # symmetric positive definite, half-bandwidth 2 u
    M[np.abs(np.subtract.outer(np.arange(N), np.arange(N))) > u] = 0.0
    M += (np.abs(np.linalg.eigvalsh(M)).max() + 1.0) * np.eye(N)  # still banded, definite
    r = rng.normal(size=(N, 2))
    x = _banded_solve(_banded_factor(_band_of(sp.csr_matrix(M), u)), r)
    assert np.allclose(x, np.linalg.solve(M, r), rtol=1e-10, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        _banded_factor(_band_of(sp.csr_matrix(M - 2.0 * np.eye(N) * np.abs(M).sum()), u))
    bad = _band_of(sp.csr_matrix(M), u)
    bad[0, 5] = np.nan
    with pytest.raises(np.linalg.LinAlgError):
        _banded_factor(bad)


@pytest.mark.parametrize("solver", ["ipm", "highs", "piqp", "pyomo_ipopt", "pyomo_highs"])
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("d", [2, 3])
def test_solvers_agree(method, d, solver):
    skip_unless_available(solver)
    problem = solver_case(method, d)
    ref = solve_problem(problem, "ipopt")
    assert ref.ok
    c0 = problem.cost(ref.x)
    assert problem.max_violation(ref.x, tightened=True) <= 1e-8
    r = solve_problem(problem, solver, time_limit=30.0)  # the first use imports Pyomo
    assert r.ok, (solver, r.status)
    assert problem.cost(r.x) == pytest.approx(c0, rel=1e-6), solver
    assert problem.max_violation(r.x) <= 1e-9


@pytest.mark.parametrize(
    "requirement, pattern",
    [
        (("no-such-solver-dist", "no_such_solver_module", "1.0"), "which is not installed"),
        (("numpy", "numpy", "999.0"), "numpy >= 999.0; this environment has numpy"),
    ],
)
def test_a_missing_or_old_optional_solver_is_a_one_line_error(monkeypatch, requirement, pattern):
    monkeypatch.setitem(solvers.SOLVER_REQUIREMENTS, "highs", (requirement,))
    solvers.solver_unavailable.cache_clear()
    try:
        with pytest.raises(SolverUnavailableError, match=pattern) as info:
            PathOptions(solver="highs")
        assert "\n" not in str(info.value) and info.value.code == 3
        problem = solver_case("bezier_guarantee", 3)
        with pytest.raises(SolverUnavailableError, match=pattern):
            solve_problem(problem, "highs")
    finally:
        solvers.solver_unavailable.cache_clear()


@pytest.mark.parametrize("method", METHODS)
def test_pyomo_model_equals_the_direct_matrices(method):
    import pyomo.environ as pyo
    from pyomo.repn import generate_standard_repn

    problem = solver_case(method, 3)
    model = build_pyomo_model(problem)
    k = problem.n - 2
    index = {id(model.P[i, c]): (i - 1) + c * k for i in range(1, k + 1) for c in (0, 1)}
    N = 2 * k
    # objective: 1/2 x^T Q x + f^T x + const
    repn = generate_standard_repn(model.cost.expr, quadratic=True)
    Q = np.zeros((N, N))
    for (v1, v2), c in zip(repn.quadratic_vars, repn.quadratic_coefs):
        i, j = index[id(v1)], index[id(v2)]
        Q[i, j] += c
        Q[j, i] += c
    f = np.zeros(N)
    for v, c in zip(repn.linear_vars, repn.linear_coefs):
        f[index[id(v)]] += c
    np.testing.assert_allclose(Q, problem.Q.toarray(), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(f, problem.f, rtol=1e-12, atol=1e-9)
    assert float(repn.constant) == pytest.approx(problem.const, rel=1e-12)

    A_in, b_in = pyomo_rows(model.inside, index, N)
    np.testing.assert_allclose(A_in, problem.A_in.toarray(), atol=1e-12)
    np.testing.assert_allclose(b_in, problem.b_in, atol=1e-9)
    A_eq, b_eq = pyomo_rows(model.on_line, index, N)
    assert A_eq.shape == problem.A_eq.shape
    # the Pyomo model through cyipopt (and HiGHS, where installed) reaches IPOPT's optimum
    ref = solve_problem(problem, "ipopt")
    via_pyomo = solve_problem(problem, "pyomo_ipopt", time_limit=30.0)
    assert via_pyomo.ok
    assert problem.cost(via_pyomo.x) == pytest.approx(problem.cost(ref.x), rel=1e-6)
    if not solvers.solver_unavailable("highs"):
        res = pyo.SolverFactory("highs").solve(model)
        assert "optimal" in str(res.solver.termination_condition).lower()
        assert pyo.value(model.cost) == pytest.approx(problem.cost(ref.x), rel=1e-6)


def test_ipopt_callbacks_are_not_logged_at_info(caplog):
    """A ROS node's root logger is at INFO; cyipopt would log every callback there."""
    import logging

    import cyipopt

    cyipopt.set_logging_level(logging.DEBUG)  # as when cyipopt is imported under INFO
    problem = solver_case("bezier_guarantee", 3)
    with caplog.at_level(logging.DEBUG):
        assert solve_problem(problem, "ipopt").ok
    assert not [r for r in caplog.records if r.name.startswith("cyipopt")]


def test_ipopt_callback_arrays_equal_the_scipy_forms():
    """The Jacobian / Hessian patterns read off the CSR arrays are scipy's coo / tril."""
    import scipy.sparse as sp

    from polytope_planner.path.solvers import ipopt

    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    problem = build_problem(build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3))
    A = sp.vstack([problem.A_in, problem.A_eq], format="csr")
    cb = ipopt._IpoptQP(sp.csr_matrix(problem.Q), problem.f, A)
    rows, cols = cb.jacobianstructure()
    J = sp.coo_matrix((cb.jacobian(None), (rows, cols)), shape=A.shape)
    assert abs(J - A).max() == 0.0
    low = sp.coo_matrix((cb.hessian(None, None, 2.0), cb.hessianstructure()), shape=A.shape[1:] * 2)
    assert abs(low - 2.0 * sp.tril(problem.Q)).max() == 0.0
    x = np.linspace(-1.0, 1.0, problem.Q.shape[0])
    assert cb.objective(x) == pytest.approx(0.5 * x @ (problem.Q @ x) + problem.f @ x, rel=1e-12)
    np.testing.assert_allclose(cb.gradient(x), problem.Q @ x + problem.f, rtol=1e-12)
    np.testing.assert_allclose(cb.constraints(x), A @ x, rtol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_ipopt_warm_start_reaches_the_cold_start_and_pyomo_optimum(method):
    """IPOPT warm started at the known point (the default options) and with Mehrotra's LP
    cold start reach the same optimum as the Pyomo model, on rows and T-junction portals."""
    from polytope_planner.path.solvers import initial_point, ipopt

    cold = {
        "least_square_init_primal": "yes",
        "bound_push": 10.0,
        "bound_frac": 0.2,
        "bound_mult_init_val": 10.0,
        "mumps_mem_percent": 1000,
    }
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cases = [solver_case(method, 3), build_problem(
        build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3, method)
    )]  # fmt: skip
    for problem in cases:
        A_in0 = problem.A_in.copy()
        warm = solve_problem(problem, "ipopt")
        assert warm.ok and problem.max_violation(warm.x, tightened=True) <= 1e-8
        assert (problem.A_in != A_in0).nnz == 0  # the inputs are not touched
        opts = dict(ipopt.mehrotra_options(problem) or {}, **cold)
        res = ipopt.solve_qp(
            problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
            initial_point(problem), 10.0, 1e-9, options=opts,
        )  # fmt: skip
        assert res.ok
        via_pyomo = solve_problem(problem, "pyomo_ipopt", time_limit=30.0)
        assert via_pyomo.ok
        for other in (res, via_pyomo):
            assert problem.cost(warm.x) == pytest.approx(problem.cost(other.x), rel=1e-6)


def _tjunction_case(method):
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    return build_problem(
        build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3, method)
    )


@pytest.mark.parametrize("method", METHODS)
def test_ipm_multipliers_satisfy_the_kkt_conditions(method):
    """The interior point's ``duals``: stationarity ``Q x + f + A_in^T y_in + A_eq^T y_eq =
    0``, ``y_in >= 0`` and complementary to the rows' slack, on rows and T-junction lines."""
    for problem in (solver_case(method, 3), _tjunction_case(method)):
        r = solve_problem(problem, "ipm", screen=False)
        assert r.ok and r.duals is not None
        y_in, y_eq = r.duals
        assert y_in.shape == (problem.A_in.shape[0],) and y_eq.shape == (problem.A_eq.shape[0],)
        grad = problem.Q @ r.x + problem.f
        residual = grad + problem.A_in.T @ y_in + problem.A_eq.T @ y_eq
        assert np.abs(residual).max() <= 1e-7 * max(1.0, np.abs(grad).max())
        assert y_in.min() >= 0.0
        slack = problem.b_in - problem.A_in @ r.x
        assert np.abs(y_in * slack).max() <= 1e-6 * max(1.0, abs(float(r.x @ grad)))
        assert (y_in > 1e-3 * y_in.max()).any()  # some row binds: the test is not empty


@pytest.mark.parametrize("method", METHODS)
def test_ipopt_warm_started_at_the_ipm_optimum_takes_fewer_iterations(method):
    """IPOPT from the interior point's optimum and multipliers reaches the cold start's
    optimum (and the Pyomo model's) in fewer iterations, also with equality rows; a warm
    start at a poor point with made-up multipliers still reaches it."""
    from polytope_planner.path.solvers import SolveResult, initial_point, ipopt

    for problem in (solver_case(method, 3), _tjunction_case(method)):
        cold = ipopt.solve(problem, 10.0, 1e-9)
        scout = solve_problem(problem, "ipm", screen=False)
        warm = ipopt.solve(problem, 10.0, 1e-9, warm=scout)
        assert cold.ok and warm.ok and warm.solver == "ipopt"
        assert warm.iterations < cold.iterations
        assert problem.cost(warm.x) == pytest.approx(problem.cost(cold.x), rel=1e-8)
        assert problem.max_violation(warm.x, tightened=True) <= 1e-8
        ref = solve_problem(problem, "pyomo_ipopt", time_limit=30.0)
        assert problem.cost(warm.x) == pytest.approx(problem.cost(ref.x), rel=1e-6)
        poor = SolveResult(
            initial_point(problem).copy(), True, "made up", False, 0, 0.0, "test",
            duals=(np.ones(problem.A_in.shape[0]), np.zeros(problem.A_eq.shape[0])),
        )  # fmt: skip
        got = ipopt.solve(problem, 10.0, 1e-9, warm=poor)
        assert got.ok
        assert problem.cost(got.x) == pytest.approx(problem.cost(cold.x), rel=1e-7)


def test_a_failing_ipopt_warm_start_falls_back_to_the_cold_start():
    """A warm start IPOPT cannot use (a NaN point) ends in the cold start's optimum, its
    iterations counted, the failure named in the status."""
    from polytope_planner.path.solvers import SolveResult, ipopt

    problem = solver_case("bezier_guarantee", 3)
    cold = ipopt.solve(problem, 10.0, 1e-9)
    bad = SolveResult(
        np.full(problem.Q.shape[0], np.nan), True, "bad", False, 0, 0.0, "test",
        duals=(np.ones(problem.A_in.shape[0]), np.zeros(problem.A_eq.shape[0])),
    )  # fmt: skip
    got = ipopt.solve(problem, 10.0, 1e-9, warm=bad)
    assert got.ok and "after a failed warm start" in got.status
    assert got.iterations >= cold.iterations
    assert problem.cost(got.x) == pytest.approx(problem.cost(cold.x), rel=1e-12)
