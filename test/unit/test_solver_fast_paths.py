"""The fast paths of the QP build and the interior point equal their general forms.

``problem._assemble`` (CSR arrays built with numpy), ``problem._interior_parts`` (the cached
objective pattern), the interior point's augmented banded KKT system (against numpy's
dense solve and the KKT conditions) and the scout's tighter tolerance (IPOPT confirms its optimum
without a Newton step) are checked against dense or scipy forms computed here.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from path_cases import rung_map, sequence, step_map

from polytope_planner.options import METHODS, PathOptions
from polytope_planner.path import problem as problem_module
from polytope_planner.path.bspline import CostTerms, cost_terms, smoothness_terms
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.plan import plan_path
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import ipm, ipopt, screening, solve_problem


def _dense_rows(n, support, weights, point_of_row, rows_a, rows_b, held, free):
    """The rows ``a . sum_s w_s P_s <= b`` over ``x = [x_free, y_free]`` as a dense matrix
    and right-hand side, entry by entry (the held points moved to the right)."""
    k = free.size
    where = {int(c): i for i, c in enumerate(free)}
    M = np.zeros((point_of_row.size, 2 * k))
    rhs = np.array(rows_b, dtype=float)
    for r, p in enumerate(point_of_row):
        for c, w in zip(support[p], weights[p]):
            if int(c) in where:
                M[r, where[int(c)]] += w * rows_a[r, 0]
                M[r, where[int(c)] + k] += w * rows_a[r, 1]
            else:
                rhs[r] -= w * float(rows_a[r] @ held[c])
    return M, rhs


@pytest.mark.parametrize("repeated", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_assembled_rows_equal_the_dense_rows(seed, repeated):
    """Random constrained points (some on held control points, some with zero weights or
    an axis-parallel normal; ``repeated``: a control point twice in a support): the sparse
    rows equal the dense ones, the rows without a variable are left out and flagged."""
    rng = np.random.default_rng(seed)
    n, s, P, R = 12, 4, 30, 80
    first = rng.integers(0, n - s + 1, size=P)
    support = first[:, None] + np.arange(s)[None, :]
    if repeated:
        support[::3, 2] = support[::3, 1]
    weights = rng.random((P, s))
    weights[::4, 1:] = 0.0
    weights /= weights.sum(axis=1, keepdims=True)
    support[5] = 0  # a point on P_1 alone: its rows have no variable
    weights[5] = [1.0, 0.0, 0.0, 0.0]
    point_of_row = rng.integers(0, P, size=R)
    point_of_row[:3] = 5
    rows_a = rng.normal(size=(R, 2))
    rows_a[::5, 1] = 0.0
    rows_b = rng.normal(size=R)
    held = rng.normal(size=(n, 2))
    free = np.setdiff1d(np.arange(1, n - 1), [4])  # P_5 held too
    args = (n, support, weights, point_of_row, rows_a, rows_b, held, free)
    M, rhs, has_var = problem_module._assemble(*args)
    D, want_rhs = _dense_rows(*args)
    assert np.array_equal(has_var, np.abs(D).sum(axis=1) > 0) and not has_var[:3].any()
    assert sp.isspmatrix_csr(M) and M.shape == (int(has_var.sum()), D.shape[1])
    np.testing.assert_allclose(M.toarray(), D[has_var], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(rhs, want_rhs, rtol=1e-12, atol=1e-12)
    assert (M.data != 0).all() and M.has_sorted_indices


@pytest.mark.parametrize("smooth", [False, True])
def test_cached_objective_pattern_equals_the_general_parts(smooth):
    """With interval weights (and the smoothness terms), the cached pattern gives the same
    block, H_IB and H_BB entries as the general split of the terms."""
    n, d = 11, 3
    rng = np.random.default_rng(3)
    terms = cost_terms(n, d, 0.5 + rng.random(n - d))
    if smooth:
        extra = smoothness_terms(n, d).scaled(0.37)
        terms = CostTerms(
            np.concatenate([terms.first, extra.first]),
            np.concatenate([terms.wt, extra.wt]),
            np.vstack([terms.V, extra.V]),
        )
    free = np.arange(1, n - 1)
    got = problem_module._interior_parts(n, d, terms, smooth)
    want = problem_module._objective_parts(n, terms, free)
    k = free.size
    (gd, gi, gp), (wd, wi, wp) = got[0], want[0]
    np.testing.assert_allclose(
        sp.csc_matrix((gd, gi, gp), shape=(k, k)).toarray(),
        sp.csc_matrix((wd, wi, wp), shape=(k, k)).toarray(),
        rtol=1e-13,
        atol=1e-13,
    )
    for g, w in zip(got[1:], want[1:]):
        for a, b in zip(g, w):
            np.testing.assert_allclose(a, b, rtol=1e-13)
    assert problem_module._interior_parts(n, d, terms, not smooth) is None  # other terms


def _tjunction_problem(method):
    pm = step_map([(0.0, 2.0), (0.5, 1.5), (0.0, 3.0), (1.0, 2.5)], [0.0, 2.0, 3.0, 5.0, 6.0])
    seq = sequence(pm, (0, 1, 2, 3), (0.3, 0.2), (5.7, 2.3))
    cor = build_corridor(pm, seq.indices)
    return build_problem(cor, seq.start, seq.goal, ProblemSpec(3, method))


@pytest.mark.parametrize("rows_per_block", [1, 3])
def test_augmented_band_solves_the_dense_kkt_system(rows_per_block):
    """The banded LU of the augmented system (multipliers inserted after their rows' last
    variable) solves ``[[M, E^T], [E, 0]]`` as numpy's dense solve does, also with several
    rows on the same variables (a degenerate interval: its Bezier points on one line)."""
    rng = np.random.default_rng(3 + rows_per_block)
    N, u = 60, 7
    B = rng.normal(size=(N, N)) * (np.abs(np.subtract.outer(np.arange(N), np.arange(N))) <= u)
    M = B @ B.T  # banded with half-bandwidth 2 u, positive definite
    M[np.abs(np.subtract.outer(np.arange(N), np.arange(N))) > u] = 0.0
    M += 2.0 * np.abs(M).sum(axis=1).max() * np.eye(N)
    band = np.zeros((u + 1, N))
    for r in range(u + 1):
        band[r, : N - r] = np.diag(M, -r)
    starts = np.repeat(np.arange(4, N - 8, 13), rows_per_block)
    me = starts.size
    E = np.zeros((me, N))
    for i, c in enumerate(starts):
        E[i, c : c + 8] = rng.normal(size=8)
    er, ec = np.nonzero(E)
    kkt = ipm._AugmentedKKT(N, u, ec, er, E[er, ec], me).factor(band.ravel(order="F"))
    assert kkt.k < 2 * u  # still a narrow band
    rx, ry = rng.normal(size=N), rng.normal(size=me)
    dx, dy = kkt.solve(rx, ry)
    K = np.block([[M, E.T], [E, np.zeros((me, me))]])
    want = np.linalg.solve(K, np.concatenate([rx, ry]))
    np.testing.assert_allclose(np.concatenate([dx, dy]), want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_interior_point_with_equality_rows_meets_kkt(method):
    """The interior point with equality rows (the augmented band): its optimum meets the
    KKT conditions (checked here with the problem's scipy matrices) and has IPOPT's cost."""
    problem = _tjunction_problem(method)
    assert problem.A_eq.shape[0] > 0
    fast = ipm.solve(problem, 10.0, 1e-10)
    ref = ipopt.solve(problem, 10.0, 1e-9)
    assert fast.ok and ref.ok
    assert problem.cost(fast.x) == pytest.approx(problem.cost(ref.x), rel=1e-8)
    y_in, y_eq = fast.duals
    assert (y_in >= 0.0).all()
    grad = problem.Q @ fast.x + problem.f
    residual = grad + problem.A_in.T @ y_in + problem.A_eq.T @ y_eq
    assert np.abs(residual).max() <= 1e-7 * max(1.0, np.abs(grad).max())
    assert np.abs(problem.A_eq @ fast.x - problem.b_eq).max() <= 1e-9
    assert problem.max_violation(fast.x) <= 1e-9
    gap = float(np.abs(y_in * (problem.b_in - problem.A_in @ fast.x)).sum())
    objective = 0.5 * fast.x @ (problem.Q @ fast.x) + problem.f @ fast.x
    assert gap <= 1e-9 * max(1.0, abs(objective))  # the solve's tolerance 1e-10, the rows'


def test_ipopt_confirms_the_tight_scout_optimum_without_a_step():
    """At the scout's optimum (``ipm.scout`` to ``SCOUT_TOL_FACTOR`` times the tolerance)
    every complementarity product and the dual residual are within the scout's absolute
    tolerance (computed here), IPOPT's first optimality test passes (0 iterations), at the
    cold start's optimum; the screened solve (scout, then IPOPT) reaches it too."""
    pm, s, g = rung_map(6, 11)
    problem = build_problem(build_corridor(pm, range(6)), s, g, ProblemSpec(3))
    cold = ipopt.solve(problem, 10.0, 1e-9)
    scout_tol = screening.SCOUT_TOL_FACTOR * 1e-9
    tight = ipm.scout(problem, 10.0, scout_tol)
    assert cold.ok and tight.ok
    y_in, y_eq = tight.duals
    slack = problem.b_in - problem.A_in @ tight.x
    assert np.abs(y_in * slack).max() <= ipm.SCOUT_ABS_FACTOR * scout_tol
    grad = problem.Q @ tight.x + problem.f
    residual = grad + problem.A_in.T @ y_in + problem.A_eq.T @ y_eq
    assert np.abs(residual).max() <= 1e-9  # IPOPT's dual infeasibility test
    warm = ipopt.solve(problem, 10.0, 1e-9, warm=tight)
    assert warm.ok and warm.iterations == 0
    assert problem.cost(warm.x) == pytest.approx(problem.cost(cold.x), rel=1e-9)
    assert problem.max_violation(warm.x, tightened=True) <= 1e-9
    screened = solve_problem(problem, "ipopt")
    assert screened.ok and problem.cost(screened.x) == pytest.approx(problem.cost(cold.x), rel=1e-9)


def test_relaxation_rows_equal_scipys_row_indexing():
    """The working set's rows sliced from the CSR arrays equal scipy's ``A[rows]``, also
    with empty rows and none kept."""
    rng = np.random.default_rng(7)
    A = sp.random(40, 12, density=0.2, random_state=8, format="csr")
    A = sp.vstack([A, sp.csr_matrix((3, 12))], format="csr")
    for rows in (np.flatnonzero(rng.random(43) < 0.4), np.arange(43), np.zeros(0, dtype=int)):
        got = screening._take_rows(A, rows)
        assert got.shape == (rows.size, 12)
        assert np.array_equal(got.toarray(), A.toarray()[rows])


def test_augmented_band_refines_an_ill_conditioned_end():
    """A heading case whose last interior point iterations weigh the band from 1e-12 to
    1e14 (found by ``test_headings.py``): the refined direction keeps the equality rows, so
    the interior point back-end solves the problem with the heading (without the refinement
    it stalled and the heading was dropped), as IPOPT does."""
    pm, s, g = rung_map(5, 147, turn=1.0)
    seq = sequence(pm, range(5), s, g)
    lengths = []
    for solver in ("ipm", "ipopt"):
        opts = PathOptions(
            degree=2, method="bspline_guarantee", start_heading=2.125, heading_min_length=2.0,
            solver=solver, time_limit=10.0,
        )  # fmt: skip
        path = plan_path(pm, seq, options=opts)
        assert path.method == "bspline_guarantee" and path.fallback_reason is None
        lengths.append(path.length)
    assert lengths[0] == pytest.approx(lengths[1], rel=1e-6)
