"""Row screening (solvers/screening.py): the relaxations give the full problem's optimum."""

import functools

import numpy as np
import pytest
from path_cases import queries, wedge_map
from test_solvers import skip_unless_available

from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.path import solvers
from polytope_planner.path.corridor import build_corridor
from polytope_planner.path.problem import ProblemSpec, build_problem
from polytope_planner.path.solvers import screening, solve_problem


@functools.lru_cache(maxsize=None)
def demo_problems():
    """Path QPs of seeded queries on the demo map (exact free space): 8 of them with at
    least ``MIN_ROWS`` rows."""
    pm = build_polytope_map(demo_map())
    out = []
    for seq in queries(pm, 40, seed=3, max_q=40):
        corridor = build_corridor(pm, seq.indices)
        problem = build_problem(corridor, seq.start, seq.goal, ProblemSpec(3), seq.polyline)
        if problem.A_in.shape[0] >= screening.MIN_ROWS:
            out.append(problem)
        if len(out) == 8:
            break
    assert len(out) == 8
    return tuple(out)


def _agree(problem, full, screened, rel):
    assert full.ok and screened.ok, (full.status, screened.status)
    assert problem.cost(screened.x) == pytest.approx(problem.cost(full.x), rel=rel)
    assert problem.max_violation(screened.x, tightened=True) <= 1e-8


@pytest.mark.parametrize("solver, rel", [("ipopt", 1e-7), ("ipm", 1e-6), ("piqp", 1e-5)])
def test_screened_solves_reach_the_full_optimum(solver, rel):
    skip_unless_available(solver)
    kept = []
    for problem in demo_problems():
        full = solve_problem(problem, solver, time_limit=10.0, screen=False)
        got = solve_problem(problem, solver, time_limit=10.0)
        _agree(problem, full, got, rel)
        assert "screened:" in got.status
        kept.append(int(got.status.split("screened: ")[1].split()[0]) / problem.A_in.shape[0])
    assert np.median(kept) < 0.5  # the point of it: most rows never reach the solver


def test_screened_ipopt_equals_the_pyomo_model():
    problem = demo_problems()[0]
    ref = solve_problem(problem, "pyomo_ipopt", time_limit=30.0)  # always the full model
    _agree(problem, ref, solve_problem(problem, "ipopt"), 1e-6)


def test_a_working_set_missing_the_binding_rows_grows_until_it_holds(monkeypatch):
    """With no slack and the guess at the start, the first relaxation lacks the binding rows:
    the violated ones join, and the last round's optimum is the full problem's."""
    monkeypatch.setattr(screening, "SCREEN_SLACK", 0.0)
    monkeypatch.setattr(screening, "MAX_ROUNDS", 20)
    rounds = []
    for problem in demo_problems()[:4]:
        problem = _copy_with(problem, x_guess=problem.x_feasible)
        full = solve_problem(problem, "ipopt", screen=False)
        got = solve_problem(problem, "ipopt", time_limit=10.0)
        _agree(problem, full, got, 1e-7)
        rounds.append(int(got.status.split(", ")[-1].split()[0]))
    assert max(rounds) >= 2


def test_after_the_last_round_the_full_problem_is_solved(monkeypatch):
    monkeypatch.setattr(screening, "SCREEN_SLACK", 0.0)
    monkeypatch.setattr(screening, "MAX_ROUNDS", 1)
    for problem in demo_problems():
        problem = _copy_with(problem, x_guess=problem.x_feasible)
        got = solve_problem(problem, "ipopt")
        if "screened:" not in got.status:  # one round was not enough
            _agree(problem, solve_problem(problem, "ipopt", screen=False), got, 1e-9)
            return
    pytest.fail("every problem settled in one round")


def test_an_infeasible_relaxation_reports_the_problem_infeasible(monkeypatch):
    monkeypatch.setattr(screening, "MIN_ROWS", 0)
    pm, seq = wedge_map()
    problem = build_problem(
        build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3, "bezier_min")
    )
    assert solve_problem(problem, "ipopt", screen=False).infeasible
    got = solve_problem(problem, "ipopt")
    assert not got.ok and got.infeasible and got.x is None


def test_small_problems_and_the_pyomo_routes_are_solved_in_full(monkeypatch):
    calls = []
    real = solvers.screening.solve_screened

    def spy(problem, *args):
        calls.append(problem.A_in.shape[0])
        return real(problem, *args)

    monkeypatch.setattr(solvers.screening, "solve_screened", spy)
    problem = demo_problems()[0]
    solve_problem(problem, "pyomo_ipopt", time_limit=30.0)
    assert calls == []
    assert "screened:" not in solve_problem(problem, "ipopt", screen=False).status
    pm, seq = wedge_map()
    small = build_problem(build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3))
    assert small.A_in.shape[0] < screening.MIN_ROWS
    assert "screened:" not in solve_problem(small, "ipopt").status


def _copy_with(problem, **fields):
    import copy

    out = copy.copy(problem)
    for key, value in fields.items():
        setattr(out, key, value)
    return out


def _rounds(status):
    """(rounds, scouting rounds) of a screened solve's status."""
    tail = status.split("screened: ")[1]
    rounds = int(tail.split(", ")[1].split()[0])
    scouted = int(tail.split("(")[1].split()[0]) if "scouting" in tail else 0
    return rounds, scouted


def test_scouted_ipopt_solves_one_relaxation_at_the_full_optimum(monkeypatch):
    """The banded interior point grows the working set; IPOPT then solves it once, and its
    optimum is the full problem's (checked against every row)."""
    monkeypatch.setattr(screening, "SCOUT_MIN_VARIABLES", 0)
    grew = 0
    for problem in demo_problems():
        full = solve_problem(problem, "ipopt", screen=False)
        got = solve_problem(problem, "ipopt", time_limit=10.0)
        _agree(problem, full, got, 1e-7)
        assert got.solver == "ipopt"
        rounds, scouted = _rounds(got.status)
        assert scouted >= 1 and rounds == scouted + 1, got.status
        grew += scouted >= 2
    assert grew >= 1  # some first relaxation lacked a binding row: the scout saved a round


def test_small_problems_are_not_scouted(monkeypatch):
    monkeypatch.setattr(screening, "SCOUT_MIN_VARIABLES", 10**9)
    got = solve_problem(demo_problems()[0], "ipopt")
    assert "scouting" not in got.status


@pytest.mark.parametrize("kind", ["fails", "lies"])
def test_a_scout_that_fails_or_lies_does_not_change_the_answer(monkeypatch, kind):
    """A failing scout leaves the working set as it was; one that returns a wrong point (the
    starting point, which satisfies every row) settles at once: either way the back-end's
    rounds grow the set until its optimum satisfies every row."""
    monkeypatch.setattr(screening, "SCOUT_MIN_VARIABLES", 0)
    monkeypatch.setattr(screening, "SCREEN_SLACK", 0.0)  # the first set misses binding rows
    monkeypatch.setattr(screening, "MAX_ROUNDS", 20)
    from polytope_planner.path.solvers import SolveResult, ipopt

    def scout(problem, time_limit, tol):
        if kind == "fails":
            return SolveResult(None, False, "failed", False, 0, 0.0, "scout")
        return SolveResult(problem.x_feasible.copy(), True, "lied", False, 0, 0.0, "scout")

    more = 0
    # a lie settles at once where the starting point meets the tightened rows (it may lie up
    # to the margin outside them, on a portal segment that no extended polytope reaches over)
    tight = [
        p
        for p in demo_problems()
        if kind == "fails" or np.all(p.A_in.dot(p.x_feasible) - p.b_in <= screening.VIOLATION_TOL)
    ]
    assert len(tight) >= 1
    for problem in tight[:4]:
        problem = _copy_with(problem, x_guess=problem.x_feasible)
        full = solve_problem(problem, "ipopt", screen=False)
        got = screening.solve_screened(problem, ipopt.solve, 10.0, 1e-9, scout)
        _agree(problem, full, got, 1e-7)
        rounds, scouted = _rounds(got.status)
        assert scouted == 1
        more += rounds >= 3  # the back-end itself had to grow the set
    assert more >= 1


def _spy_warm_starts(monkeypatch):
    """The IPOPT solves' starts: True for a primal-dual warm start, False for a cold one."""
    from polytope_planner.path.solvers import ipopt

    starts = []
    real = ipopt.solve_qp

    def spy(*args, **kwargs):
        starts.append(kwargs.get("duals") is not None)
        return real(*args, **kwargs)

    monkeypatch.setattr(ipopt, "solve_qp", spy)
    return starts


def test_ipopt_starts_at_the_scouts_optimum(monkeypatch):
    """After the scout's relaxations IPOPT solves once, warm started at the scout's optimum
    and multipliers, and reaches the full problem's optimum (the cold full solve's)."""
    fulls = [solve_problem(p, "ipopt", screen=False) for p in demo_problems()]
    starts = _spy_warm_starts(monkeypatch)
    for problem, full in zip(demo_problems(), fulls):
        got = solve_problem(problem, "ipopt", time_limit=10.0)
        _agree(problem, full, got, 1e-7)
        rounds, scouted = _rounds(got.status)
        assert scouted >= 1 and rounds == scouted + 1, got.status
    assert starts == [True] * len(fulls)


def test_small_problems_are_scouted_whole_and_warm_started(monkeypatch):
    """Below ``MIN_ROWS`` rows the scout solves the whole problem and IPOPT starts at its
    optimum: the cold solve's optimum, no screening."""
    pm, seq = wedge_map()
    small = build_problem(build_corridor(pm, seq.indices), seq.start, seq.goal, ProblemSpec(3))
    assert small.A_in.shape[0] < screening.MIN_ROWS and small.x_feasible is not None
    full = solve_problem(small, "ipopt", screen=False)
    starts = _spy_warm_starts(monkeypatch)
    got = solve_problem(small, "ipopt")
    _agree(small, full, got, 1e-7)
    assert "warm start: ipm" in got.status and "screened:" not in got.status
    assert starts == [True]
