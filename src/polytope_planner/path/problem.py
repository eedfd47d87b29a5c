"""The path optimisation problem (28) and its solvers (notes §4, §5).

Design
------
The problem is a convex QP in the B-spline control points ``P_1..P_n``:

    min  int_0^1 |z'(t)|^2 dt = sum_c P_c^T H P_c           (H: exact Gram matrix, notes §5)
    s.t. P_1 = P_s, P_n = P_f                                 (22)
         constrained points inside their convex sets           (23)-(24) or (25)

The fixed end points are eliminated, so the variables are ``x = [x_2..x_{n-1}, y_2..y_{n-1}]``
and the QP is ``min 1/2 x^T Q x + f^T x + const`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``,
built directly with numpy / scipy.sparse (the fast path, :func:`build_problem`). IPOPT solves it
through ``cyipopt.Problem`` with the exact constant Hessian and constant Jacobian, warm started
at the algebraic feasible point (25) when the method has one (:func:`solve_problem`).

The same formulation as a Pyomo ``ConcreteModel`` (:func:`build_pyomo_model`) is the
inspectable, extensible reference; a unit test checks that its objective and constraints
(via ``pyomo.repn.generate_standard_repn``) equal the direct matrices and that HiGHS through
Pyomo reaches the same optimum. Solvers (:data:`SOLVERS`):

- ``"ipopt"`` (default): cyipopt on the direct matrices;
- ``"ipm"``: this module's Mehrotra interior point with a banded Cholesky of the normal matrix
  (the QP's structure: half-bandwidth ``2 d + 1``), several times faster than IPOPT here, no
  infeasibility detection (an infeasible ``bezier_min`` simply fails and is retried);
- ``"highs"``: highspy's active-set QP solver on the direct matrices (fast for small problems,
  but it can cycle on large degree-5 ``bezier_guarantee`` problems until the time limit);
- ``"pyomo_ipopt"``: the Pyomo model's standard representation handed to cyipopt (Pyomo's own
  cyipopt/ipopt interfaces need PyNumero's ASL or an ``ipopt`` executable, neither available);
- ``"pyomo_highs"``: the Pyomo model solved by Pyomo's ``highs`` interface.

Optional additions, both keeping the problem a convex QP: start / goal headings (linear rows
on three extra *departure* control points per end, :func:`plan_heading_legs`; they keep the
guarantee methods' algebraic point feasible) and the ``smoothing`` regulariser
``(l / L_0)^2 int |z''|^2`` (:func:`polytope_planner.path.bspline.smoothness_matrix`).

Constrained points and their sets (method by method; ``q`` polytopes, ``X_k = S_{k,k+1}``):

- ``bezier_min``: ``n = q + d``; the Bézier points of interval ``j`` in ``X_j``.
- ``bezier_guarantee`` (default): ``n = d (q - 1) + 2``; interval 1 in ``X_1``, intervals
  ``d (k - 2) + 2 .. d (k - 1) + 1`` in ``X_k`` (``k = 2..q-1``), the last in ``X_q = S_q``.
- ``bspline_guarantee``: same ``n``; ``P_{(k-1)d+2} .. P_{kd+1}`` in ``T_k`` (25).

A Bézier point shared by two intervals of different sets ``X_k``, ``X_{k+1}`` is constrained to
their intersection ``T_k`` (8), with ``T_k``'s own half-spaces (fewer rows). A degenerate
(T-junction) ``T_k`` is the portal segment: its line becomes one equality, its ends two
inequalities. Inequalities are tightened by ``margin`` (1e-7 m) so that solver round-off
still passes the 1e-9 containment certificate.
"""

import functools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Dict, Optional, Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidParameterError, InvalidPointError, SolverUnavailableError
from ..options import DEFAULT_MARGIN, HEADING_MIN_LENGTH, METHODS, SOLVERS
from .bezier_matrix import conversion_blocks, to_bezier
from .bspline import cost_matrix, smoothness_matrix, validate_degree
from .corridor import ConvexSet, Corridor, portal_crossings

__all__ = [
    "METHODS",
    "SOLVERS",
    "SOLVER_REQUIREMENTS",
    "require_solver",
    "solver_unavailable",
    "DEFAULT_MARGIN",
    "num_control_points",
    "interval_slots",
    "PathProblem",
    "SolveResult",
    "build_problem",
    "algebraic_control_points",
    "solve_problem",
    "build_pyomo_model",
    "qp_from_pyomo",
    "IPOPT_OPTIONS",
    "HEADING_MIN_LENGTH",
    "HEADING_FLOOR",
    "HEADING_ROOM_FRACTION",
    "HEADING_TURN_FRACTION",
    "HEADING_TURN_RATIO",
    "HeadingLeg",
    "heading_set",
    "heading_room",
    "plan_heading_legs",
    "control_layout",
    "layout_slots",
    "extra_points_by_length",
]

#: shortest heading leg (m) ever used; with less room the heading is dropped
HEADING_FLOOR = 1e-3
#: a leg shortened for lack of room takes at most this fraction of the room ahead
HEADING_ROOM_FRACTION = 0.8
#: the sideways turn of a heading pointing away from the route is requested this many times
#: the leg length (the loop is then about as wide as a U-turn of radius ``length``)
HEADING_TURN_RATIO = 2.0
#: a heading pointing away from the route needs a turn at least this fraction of the
#: requested length wide (a narrower loop is a turn in place), else it is dropped
HEADING_TURN_FRACTION = 0.25

#: what each solver needs beyond numpy and scipy: (distribution, import name, minimum version)
SOLVER_REQUIREMENTS = {
    "ipopt": (("cyipopt", "cyipopt", "1.1"),),
    "ipm": (),
    "highs": (("highspy", "highspy", "1.7"),),
    "pyomo_ipopt": (("pyomo", "pyomo", "6.4"), ("cyipopt", "cyipopt", "1.1")),
    "pyomo_highs": (("pyomo", "pyomo", "6.9.2"), ("highspy", "highspy", "1.7")),
}


def _version_tuple(text: str):
    parts = []
    for piece in text.split("."):
        digits = "".join(ch for ch in piece if ch.isdigit()) if piece[:1].isdigit() else ""
        if not digits:
            break
        parts.append(int(digits))
    return tuple(parts)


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
    """Raise :class:`SolverUnavailableError` unless ``solver`` is known and can run here."""
    if solver not in SOLVERS:
        raise InvalidParameterError(
            "unknown solver %r; valid solvers: %s" % (solver, ", ".join(SOLVERS))
        )
    reason = solver_unavailable(solver)
    if reason is not None:
        raise SolverUnavailableError(reason)


_INF = 2e19  # IPOPT's infinity


def _check_method(method: str) -> str:
    if method not in METHODS:
        raise InvalidParameterError(
            "unknown method %r; valid methods: %s" % (method, ", ".join(METHODS))
        )
    return method


def num_control_points(method: str, d: int, q: int) -> int:
    """``n`` of ``method`` for degree ``d`` and ``q`` polytopes (``d + 1`` when ``q = 1``).

    >>> num_control_points("bezier_guarantee", 2, 17)   # Table I: n = 34, nbar = 65
    34
    """
    _check_method(method)
    d = validate_degree(d)
    if q < 1:
        raise InvalidParameterError("sequence length q must be >= 1, got %r" % (q,))
    if q == 1:
        return d + 1
    if method == "bezier_min":
        return q + d
    return d * (q - 1) + 2


def interval_slots(method: str, d: int, q: int) -> np.ndarray:
    """Sequence position (0-based ``k``, set ``X_k``) each interval is assigned to."""
    n = num_control_points(method, d, q)
    m = n - d
    if q == 1:
        return np.zeros(m, dtype=np.int64)
    if method == "bezier_min":
        return np.arange(m, dtype=np.int64)
    slots = np.empty(m, dtype=np.int64)
    slots[0] = 0
    slots[1 : m - 1] = 1 + (np.arange(m - 2) // d)
    slots[m - 1] = q - 1
    return slots


def control_layout(d: int, q: int, extra: Optional[Sequence[int]] = None):
    """Labels of the control points of the guarantee methods, ``(kind (n,), index (n,))``.

    Layout (Prop. 1, generalised): ``P_1 = P_s`` (in ``S_1``), ``extra[0]`` points in
    ``S_1``, ``d`` points in ``T_1``, ``extra[1]`` points in ``S_2``, ``d`` points in
    ``T_2``, ..., ``extra[q-1]`` points in ``S_q``, ``P_n = P_f``. ``kind`` is 0 for a point of
    ``S_k`` (``index = k``) and 1 for a point of ``T_k``. With ``extra = 0`` this is the
    paper's ``n = d (q - 1) + 2``. Any ``d + 1`` consecutive points lie in one extended
    polytope (a window cannot hold points of ``S_k`` and ``S_{k+2}`` or ``T_{k+1}`` without the
    whole ``d``-point block of ``T_k``), so the algebraic point of the proof of Prop. 1 exists
    for every ``extra``.
    """
    e = [0] * q if extra is None else [int(v) for v in extra]
    if len(e) != q or min(e) < 0:
        raise InvalidParameterError("extra must be q = %d non-negative counts, got %r" % (q, extra))
    kind, index = [0], [0]
    for k in range(q):
        kind += [0] * e[k]
        index += [k] * e[k]
        if k < q - 1:
            kind += [1] * d
            index += [k] * d
    kind.append(0)
    index.append(q - 1)
    return np.array(kind, dtype=np.int64), np.array(index, dtype=np.int64)


def layout_slots(kind: np.ndarray, index: np.ndarray, d: int) -> np.ndarray:
    """Extended polytope of each interval (window of ``d + 1`` points) of a layout: the
    smallest ``k`` with every point in ``X_k`` (``S_k`` -> ``{k}``, ``T_k`` -> ``{k, k+1}``)."""
    n = kind.size
    lo = index  # smallest admissible slot of each point
    hi = np.where(kind == 0, index, index + 1)  # largest
    m = n - d
    win = np.arange(m)[:, None] + np.arange(d + 1)[None, :]
    a = lo[win].max(axis=1)
    b = hi[win].min(axis=1)
    if np.any(a > b):  # cannot happen for control_layout
        raise InvalidParameterError("control point layout with a window in no extended polytope")
    return a


def extra_points_by_length(
    corridor: Corridor, d: int, start, goal, polyline=None, min_intervals: int = 0
):
    """Extra control points per polytope so that each polytope gets a number of intervals
    roughly proportional to the length of the shortest path inside it (at least the paper's:
    1 for ``S_1`` and ``S_q``, ``d`` for the others). The length per interval is the total
    length over ``max(paper's interval count, min_intervals)``, so the count at most doubles
    (plus ``q``) when ``min_intervals`` is small."""
    q = corridor.q
    if q < 2:
        return [0] * q
    x = np.vstack([start, portal_crossings(corridor, polyline), goal])
    ell = np.linalg.norm(np.diff(x, axis=0), axis=1)  # (q,)
    base = np.full(q, d)
    base[0] = base[-1] = 1
    m_paper = int(base.sum())
    total = float(ell.sum())
    if total <= 0:
        return [0] * q
    h = total / max(m_paper, int(min_intervals))
    want = np.maximum(base, np.ceil(ell / h - 1e-9).astype(np.int64))
    return (want - base).tolist()


@dataclass
class PathProblem:
    """A built instance of (28): geometry, assignment and the QP matrices.

    The QP is ``min 1/2 x^T Q x + f^T x + const`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``
    over ``x = [x_2..x_{n-1}, y_2..y_{n-1}]``, metres **relative to** ``origin`` (the start
    point: a local frame keeps the numbers small on maps far from their origin; the
    cost is translation invariant). ``b_in`` is already tightened by ``margin``. Constraint
    rows come from *constrained points*: point ``p`` is
    ``sum_s point_weights[p, s] * P[point_support[p, s]]`` (weights sum to 1, or to 0 for the
    vectors of heading rows); inequality row ``r`` reads
    ``ineq_a[r] . point(ineq_point[r]) <= ineq_b[r] - margin * ineq_tight[r]`` with ``P`` and
    ``ineq_b`` in the local frame (likewise ``eq_*``; ``ineq_tight`` is False for the heading
    rows only, which are not containment rows). :meth:`control_points` and
    :meth:`bezier_points` return map coordinates.

    ``x_feasible`` is a known feasible point (the algebraic point (25) of the guarantee
    methods, with or without heading legs, the straight segment when ``q = 1``), None when
    none is known (``bezier_min``); ``heading_legs``: the :class:`HeadingLeg` pair
    (None entries: no heading); ``x_guess`` (points spread along the polyline, or the
    algebraic point) is the solver's start then. ``smoothing_weight`` and ``H_objective``:
    the regulariser's weight and ``H + weight H2`` (the objective's matrix; ``H`` alone is
    the cost's).
    """

    degree: int
    n: int
    method: str
    start: np.ndarray
    goal: np.ndarray
    origin: np.ndarray
    corridor: Corridor
    slots: np.ndarray
    blocks: np.ndarray
    H: np.ndarray
    Q: sp.csc_matrix
    f: np.ndarray
    const: float
    A_in: sp.csr_matrix
    b_in: np.ndarray
    A_eq: sp.csr_matrix
    b_eq: np.ndarray
    point_support: np.ndarray
    point_weights: np.ndarray
    ineq_point: np.ndarray
    ineq_a: np.ndarray
    ineq_b: np.ndarray
    eq_point: np.ndarray
    eq_a: np.ndarray
    eq_b: np.ndarray
    margin: float
    x_feasible: Optional[np.ndarray] = None
    x_guess: Optional[np.ndarray] = None
    heading_legs: tuple = (None, None)
    ineq_tight: Optional[np.ndarray] = None
    smoothing_weight: float = 0.0
    H_objective: Optional[np.ndarray] = None
    timings_ms: Dict[str, float] = field(default_factory=dict)

    @property
    def num_variables(self) -> int:
        return 2 * (self.n - 2)

    @property
    def q(self) -> int:
        return self.corridor.q

    def local_control_points(self, x: np.ndarray) -> np.ndarray:
        """``(n, 2)`` control points relative to :attr:`origin` from the variables ``x``."""
        k = self.n - 2
        P = np.empty((self.n, 2))
        P[0] = self.start - self.origin
        P[-1] = self.goal - self.origin
        P[1:-1, 0] = x[:k]
        P[1:-1, 1] = x[k:]
        return P

    def control_points(self, x: np.ndarray) -> np.ndarray:
        """``(n, 2)`` control points (map frame) from the variable vector ``x``."""
        P = self.local_control_points(x) + self.origin
        P[0], P[-1] = self.start, self.goal
        return P

    def variables(self, P: np.ndarray) -> np.ndarray:
        """The variable vector ``x`` of the ``(n, 2)`` control points ``P`` (map frame)."""
        P = np.asarray(P, dtype=float) - self.origin
        return np.concatenate([P[1:-1, 0], P[1:-1, 1]])

    def bezier_points(self, x: np.ndarray) -> np.ndarray:
        """Stacked Bézier points (map frame); the end points are exactly start and goal."""
        Pb = to_bezier(self.local_control_points(x), self.degree) + self.origin
        Pb[0], Pb[-1] = self.start, self.goal
        return Pb

    def cost(self, x: np.ndarray) -> float:
        """``int_0^1 |z'|^2`` at ``x`` (exact; translation invariant, so evaluated in the
        local frame)."""
        P = self.local_control_points(x)
        return float(np.einsum("ic,ij,jc->", P, self.H, P))

    @property
    def honoured_headings(self) -> tuple:
        """``(start, goal)`` heading (rad) imposed by this problem, None where none is."""
        return tuple(
            None if leg is None or leg.length is None else leg.heading for leg in self.heading_legs
        )

    def snap_headings(self, x: np.ndarray) -> np.ndarray:
        """``x`` with ``P_2`` / ``P_{n-1}`` moved onto their heading rays exactly (the solver
        meets the equality only to its tolerance, 1e-9 m: up to 1e-6 rad on a 1 mm leg)."""
        x = np.array(x, dtype=float)
        k = self.n - 2
        anchors = (self.start - self.origin, self.goal - self.origin)
        for leg, i, anchor in zip(self.heading_legs, (0, k - 1), anchors):
            if leg is None or leg.length is None:
                continue
            u = leg.direction
            p = np.array([x[i], x[i + k]])
            p = anchor + float(u @ (p - anchor)) * u
            x[i], x[i + k] = p
        return x

    def max_violation(self, x: np.ndarray, tightened: bool = False) -> float:
        """Largest violation (m) of the inequalities (``tightened``: of ``b_in``) and of the
        equalities, at ``x``."""
        v = 0.0
        if self.A_in.shape[0]:
            b = self.b_in if tightened else self.b_in + self.margin
            v = max(v, float(np.max(self.A_in @ x - b)))
        if self.A_eq.shape[0]:
            v = max(v, float(np.max(np.abs(self.A_eq @ x - self.b_eq))))
        return v


# --------------------------------------------------------------------------- assembly
def _constrained_points(
    method: str, d: int, n: int, corridor: Corridor, blocks, slots, layout=None
):
    """Constrained points of ``method``: ``(support (p, d+1), weights (p, d+1), sets (p,))``,
    point ``p`` being ``sum_s weights[p, s] P[support[p, s]]`` and ``sets[p]`` its
    :class:`ConvexSet`."""
    q = corridor.q
    if method == "bspline_guarantee" and q > 1:
        kind, index = layout
        idx = np.arange(1, n - 1)
        support = np.repeat(idx[:, None], d + 1, axis=1)
        weights = np.zeros((n - 2, d + 1))
        weights[:, 0] = 1.0
        sets = [
            corridor.transitions[index[i]] if kind[i] == 1 else corridor.polytopes[index[i]]
            for i in idx
        ]
        return support, weights, sets
    m = n - d
    nbar = m * d + 1
    g = np.arange(nbar)
    j = np.minimum(g // d, m - 1)
    k = g - j * d
    support = j[:, None] + np.arange(d + 1)[None, :]
    weights = blocks[j, :, k]  # (nbar, d + 1)
    first = slots[j]
    prev = np.where((k == 0) & (j > 0), slots[np.maximum(j - 1, 0)], first)
    # a Bezier point joining an interval of X_k to one of X_{k+1} must be in
    # X_k ∩ X_{k+1} = T_k (8): use T_k's own (fewer) half-spaces
    sets = [
        corridor.extended[a] if a == b else corridor.transitions[min(a, b)]
        for a, b in zip(first.tolist(), prev.tolist())
    ]
    return support, weights, sets


def _point_rows(sets: Sequence[ConvexSet]):
    """Half-space rows of every constrained point: (ineq_point, ineq_a, ineq_b, eq_point,
    eq_a, eq_b). A degenerate (segment) set gives one equality (its line) and two end caps."""
    uniq = {}
    for s in sets:
        uniq.setdefault(id(s), s)
    fam = list(uniq.values())
    pos = {id(s): i for i, s in enumerate(fam)}
    which = np.array([pos[id(s)] for s in sets], dtype=np.int64)
    ineqA, ineqb, eqA, eqb = [], [], [], []
    for s in fam:
        if s.segment:  # rows: line, -line, cap b, cap a (see corridor._segment_set)
            ineqA.append(s.A[2:])
            ineqb.append(s.b[2:])
            eqA.append(s.A[:1])
            eqb.append(s.b[:1])
        else:
            ineqA.append(s.A)
            ineqb.append(s.b)
            eqA.append(np.zeros((0, 2)))
            eqb.append(np.zeros(0))

    def gather(As, bs):
        cnt = np.array([b.size for b in bs], dtype=np.int64)
        off = np.concatenate([[0], np.cumsum(cnt)])[:-1]
        allA = np.concatenate(As, axis=0)
        allb = np.concatenate(bs, axis=0)
        c = cnt[which]
        rows = np.repeat(off[which], c) + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
        return np.repeat(np.arange(which.size), c), allA[rows], allb[rows]

    ip, ia, ib = gather(ineqA, ineqb)
    ep, ea, eb = gather(eqA, eqb)
    return ip, ia, ib, ep, ea, eb


def _assemble(n, support, weights, point_of_row, rows_a, rows_b, start, goal):
    """Linear rows ``a . point <= b`` -> sparse rows over x plus the constant part."""
    R = point_of_row.size
    k = n - 2
    if R == 0:
        return sp.csr_matrix((0, 2 * k)), np.zeros(0), np.zeros(0, dtype=bool)
    sup = support[point_of_row]  # (R, s)
    w = weights[point_of_row]  # (R, s)
    s = sup.shape[1]
    # constant part from P_1, P_n
    const = np.zeros(R)
    for fixed, P in ((0, start), (n - 1, goal)):
        wf = np.where(sup == fixed, w, 0.0).sum(axis=1)
        const += wf * (rows_a @ P)
    var = (sup > 0) & (sup < n - 1) & (w != 0.0)
    rr = np.repeat(np.arange(R)[:, None], s, axis=1)
    cx = sup - 1
    vals_x = w * rows_a[:, 0:1]
    vals_y = w * rows_a[:, 1:2]
    rows = np.concatenate([rr[var], rr[var]])
    cols = np.concatenate([cx[var], cx[var] + k])
    vals = np.concatenate([vals_x[var], vals_y[var]])
    M = sp.csr_matrix((vals, (rows, cols)), shape=(R, 2 * k))
    M.sum_duplicates()
    M.eliminate_zeros()
    has_var = np.diff(M.indptr) > 0
    return M, rows_b - const, has_var


def algebraic_control_points(
    corridor: Corridor,
    d: int,
    start,
    goal,
    polyline=None,
    lam: float = 0.25,
    extra: Optional[Sequence[int]] = None,
) -> np.ndarray:
    """The feasible point (25): ``P_1 = P_s``, ``P_n = P_f`` and ``d`` points in each ``T_k``.

    The ``d`` points of ``T_k`` coincide at ``x_k + lam (c_k - x_k)``: ``x_k`` is where
    ``polyline`` (the shortest corridor path, when given) crosses portal ``k`` (else the portal
    midpoint), ``c_k`` the vertex mean of ``T_k``; for ``0 < lam <= 1`` the point is in the
    (relative) interior of ``T_k``. Any such choice is a valid path (proof of Prop. 1). The
    ``extra[k]`` points of ``S_k`` (:func:`control_layout`) are spread on the segment
    ``x_{k-1} -> x_k`` (inside ``S_k``), pulled by ``lam / 2`` toward its vertex mean.
    """
    q = corridor.q
    e = [0] * q if extra is None else list(extra)
    x = portal_crossings(corridor, polyline)
    ends = np.vstack([np.asarray(start, dtype=float), x, np.asarray(goal, dtype=float)])
    pts = [np.asarray(start, dtype=float)]
    for k in range(q):
        if e[k]:
            S = corridor.polytopes[k]
            c = S.interior_point
            for f in np.arange(1, e[k] + 1) / (e[k] + 1):
                p = ends[k] + f * (ends[k + 1] - ends[k])
                p = p + 0.5 * lam * (c - p)
                pts.append(p if S.violation(p)[0] <= 0.0 else c)
        if k < q - 1:
            T = corridor.transitions[k]
            c = T.interior_point
            y = x[k] + lam * (c - x[k])
            if T.violation(y)[0] > 0.0:  # crossing not on T_k's boundary (round-off): use c
                y = c
            pts.extend([y] * d)
    pts.append(np.asarray(goal, dtype=float))
    return np.array(pts)


def _polyline_guess(n: int, start, goal, polyline) -> np.ndarray:
    """``n`` points spread by arc length along ``polyline`` (start -> goal)."""
    L = np.asarray(polyline if polyline is not None else [start, goal], dtype=float)
    L = np.vstack([np.asarray(start, dtype=float), L[1:-1], np.asarray(goal, dtype=float)])
    seg = np.linalg.norm(np.diff(L, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(L[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, L[:, 0]), np.interp(u, s, L[:, 1])])


@dataclass(frozen=True)
class HeadingLeg:
    """The heading constraints of one end (see :func:`plan_heading_legs`).

    ``end``: ``"start"`` or ``"goal"``; ``heading``: the requested yaw (rad); ``length``:
    ``alpha_min`` (m) of the leg used, None when the heading is dropped; ``requested``: the
    requested length; ``room``: the room (m) from the end point along the leg to the boundary
    of the set that holds it; ``run``: ``gamma_min`` (m), the least further straight run of
    ``P_3`` beyond ``P_2`` (0 for ``d != 2``); ``away``: the heading points away from the
    route (more than 90 degrees from the direction of the corridor's shortest path at that
    end); ``side``: +1 / -1, the turn side (left / right of :attr:`departure`); ``turn``:
    ``beta_min`` (m), the sideways leg of a heading pointing away (0 otherwise); ``reason``:
    None when the requested lengths are used, else why not.
    """

    end: str
    heading: float
    length: Optional[float]
    requested: float
    room: float
    run: float = 0.0
    away: bool = False
    side: float = 1.0
    turn: float = 0.0
    reason: Optional[str] = None

    @property
    def direction(self) -> np.ndarray:
        """``u = (cos heading, sin heading)``."""
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    @property
    def departure(self) -> np.ndarray:
        """The direction in which the curve leaves this end point: ``u`` at the start,
        ``-u`` at the goal (the reversed curve leaves the goal against the heading)."""
        return self.direction if self.end == "start" else -self.direction

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of :attr:`departure` toward :attr:`side`."""
        v = self.departure
        return self.side * np.array([-v[1], v[0]])


def heading_set(corridor: Corridor, method: str, end: str) -> ConvexSet:
    """The set whose (tightened) half-spaces hold the heading points ``P_2``, ``P_3``
    (``end = "start"``) or ``P_{n-1}``, ``P_{n-2}`` (``"goal"``): the first / last interval's
    extended polytope ``X_1`` / ``X_q = S_q`` for the Bézier methods and when ``q = 1``, the
    control points' polytope ``S_1`` / ``S_q`` for ``bspline_guarantee``."""
    if end not in ("start", "goal"):
        raise InvalidParameterError("end must be 'start' or 'goal', got %r" % (end,))
    k = 0 if end == "start" else corridor.q - 1
    if method == "bspline_guarantee" and corridor.q > 1:
        return corridor.polytopes[k]
    return corridor.extended[k]


def heading_room(S: ConvexSet, point, direction, margin: float = DEFAULT_MARGIN):
    """``(lo, hi)``: the lengths ``alpha >= 0`` with ``point + alpha direction`` inside ``S``
    tightened by ``margin`` form ``[lo, hi]`` (``hi < lo`` when there are none; ``hi`` may be
    inf)."""
    p = np.asarray(point, dtype=float)
    u = np.asarray(direction, dtype=float)
    au = S.A @ u
    slack = S.b - margin - S.A @ p
    lo, hi = 0.0, math.inf
    tiny = 1e-15
    for a, r in zip(au.tolist(), slack.tolist()):
        if a > tiny:
            hi = min(hi, r / a)
        elif a < -tiny:
            lo = max(lo, r / a)
        elif r < 0.0:
            return 0.0, -1.0
    return lo, hi


def _fit(want: float, lo: float, hi: float, floor: float = HEADING_FLOOR) -> Optional[float]:
    """The leg to use: ``want``, or :data:`HEADING_ROOM_FRACTION` of the room ``hi`` when
    that is shorter; None when ``[lo, hi]`` is empty or the leg is below ``floor``."""
    if hi < lo:
        return None
    use = min(want, HEADING_ROOM_FRACTION * hi)
    if use < lo:  # lo > 0 only for an end point on a boundary (round-off)
        use = 0.5 * (lo + hi)
    return use if use >= floor else None


def _route_direction(corridor: Corridor, start, goal, polyline, end: str) -> np.ndarray:
    """Unit direction of the corridor's shortest path leaving ``end`` (toward the goal at the
    start, toward the start at the goal): to the next polyline vertex, else to the first
    (last) portal crossing, else to the other end."""
    here, other = (start, goal) if end == "start" else (goal, start)
    cand = []
    if polyline is not None:
        L = np.asarray(polyline, dtype=float).reshape(-1, 2)
        cand.extend(L[1:] if end == "start" else L[:-1][::-1])
    x = portal_crossings(corridor, None)
    cand.extend(x if end == "start" else x[::-1])
    cand.append(other)
    for c in cand:
        v = np.asarray(c, dtype=float) - here
        nv = float(np.hypot(v[0], v[1]))
        if nv > 1e-9:
            return v / nv
    return np.array([1.0, 0.0])


def plan_heading_legs(
    corridor: Corridor,
    method: str,
    start,
    goal,
    start_heading: Optional[float] = None,
    goal_heading: Optional[float] = None,
    length=HEADING_MIN_LENGTH,
    margin: float = DEFAULT_MARGIN,
    polyline=None,
    degree: int = 3,
):
    """The heading constraints :func:`build_problem` imposes: ``(start_leg, goal_leg)``, each
    a :class:`HeadingLeg` or None (no heading requested).

    At the start (the goal is the mirror image: the reversed curve leaving the goal along
    ``v = -u_f``), with ``v = u = (cos theta, sin theta)`` and three *departure points*
    ``P_2``, ``P_3``, ``P_4``:

    1. the **leg** ``P_2 - P_1 = alpha v``, ``alpha >= alpha_min``: the curve leaves along
       ``theta`` (its end tangent is along ``b_1 - b_0 = P_2 - P_1`` for any knots, so
       ``alpha`` is the first leg of the Bézier polygon, a purely geometric length);
    2. the **run** ``P_3 - P_2 = gamma v``, ``gamma >= gamma_min`` (0, or ``alpha_min`` for
       ``d = 2``): ``b_0``, ``b_1``, ``b_2 = (P_2 + P_3) / 2`` are then on the heading line,
       so the curvature at the start is 0 and the curve only bends away as the cube of the
       distance (``d >= 3``; for ``d = 2`` the whole first interval is straight, for ``d = 1``
       the first ``alpha + gamma``). With ``P_2`` alone the optimum turns right after the
       start, its curvature ``(d - 1) / d * w / alpha^2`` being set by how far sideways
       (``w``) the next Bézier point goes;
    3. **no turning back** at ``P_3``: ``v . (P_4 - P_3) >= 0`` (the control polygon turns by
       at most 90 degrees there; without it the optimum of a heading that points away from
       the route is a near-cusp: the curve creeps along the heading, stops and reverses,
       which is a turn in place); and, for a heading pointing **away** from the route (more
       than 90 degrees from the shortest path's direction), a **turn**
       ``n . (P_4 - P_3) >= beta_min`` with ``n`` the normal of ``v`` toward the route's side
       (the other side if that has no room), so the curve makes a loop of width about
       ``beta_min`` instead of a cusp (a symmetric convex problem would otherwise pick the
       symmetric, reversing path).

    All rows are linear, so the problem stays a convex QP. ``alpha_min`` is ``length`` when
    ``P_3`` fits in its set (:func:`heading_set`, tightened by ``margin``) with room to spare,
    else :data:`HEADING_ROOM_FRACTION` of the room ahead (over ``1 + gamma_min / alpha_min``);
    ``beta_min`` likewise sideways from ``P_3``. The heading is dropped (``length`` None, with
    the reason) when ``alpha_min`` would be below :data:`HEADING_FLOOR`, and for a heading
    pointing away when ``alpha_min`` or ``beta_min`` would be below
    :data:`HEADING_TURN_FRACTION` of ``length`` (a narrower loop is a turn in place). The
    departure points are extra control points of ``S_1`` (``S_q``) in the guarantee methods,
    and ``P_2 = P_1 + alpha_min v``, ``P_3 = P_2 + gamma_min v``, ``P_4 = P_3 + beta_min n``
    keep their algebraic point feasible: a kept heading never makes them infeasible.
    ``length`` may be one value or a ``(start, goal)`` pair.
    """
    if np.ndim(length) == 0:
        lengths = (float(length), float(length))
    else:
        lengths = tuple(float(v) for v in length)
    run_ratio = 1.0  # gamma_min / alpha_min
    out = []
    for end, heading, point, want in (
        ("start", start_heading, start, lengths[0]),
        ("goal", goal_heading, goal, lengths[1]),
    ):
        if heading is None:
            out.append(None)
            continue
        h = float(heading)
        if not math.isfinite(h):
            raise InvalidParameterError("%s heading must be finite, got %r" % (end, heading))
        if not (want > 0 and math.isfinite(want)):
            raise InvalidParameterError("heading leg length must be > 0, got %r" % (want,))
        point = np.asarray(point, dtype=float)
        v = HeadingLeg(end, h, None, want, 0.0).departure
        r = _route_direction(corridor, start, goal, polyline, end)
        away = float(v @ r) < 0.0
        side = 1.0 if float(v[0] * r[1] - v[1] * r[0]) >= 0.0 else -1.0
        S = heading_set(corridor, method, end)
        lo, hi = heading_room(S, point, v, margin)
        room = max(0.0, hi)
        # a heading pointing away needs a loop: legs of at least turn_floor
        turn_floor = max(HEADING_FLOOR, HEADING_TURN_FRACTION * want)
        floor = turn_floor if away else HEADING_FLOOR
        scale = 1.0 + run_ratio  # P_3 is at (1 + run_ratio) alpha along the heading
        alpha = _fit(want, lo / scale, hi / scale, floor=floor)
        kind = "%s heading %.4g rad" % (end, h)
        where = "after the start" if end == "start" else "before the goal"
        if alpha is None:
            reason = "%s dropped: %.3g m of room %s along it, a leg needs %.3g m%s" % (
                kind, room, where, floor * scale / HEADING_ROOM_FRACTION,
                " (it points away from the route: the curve must loop)" if away else "",
            )  # fmt: skip
            out.append(HeadingLeg(end, h, None, want, room, 0.0, away, side, 0.0, reason))
            continue
        notes = []
        if alpha < want:
            notes.append(
                "leg %.3g m instead of %.3g m (%.3g m of room %s)" % (alpha, want, room, where)
            )
        run = run_ratio * alpha
        beta = 0.0
        if away:
            p3 = point + (alpha + run) * v
            turn_want = HEADING_TURN_RATIO * want
            for sd in (side, -side):
                nrm = sd * np.array([-v[1], v[0]])
                b = _fit(turn_want, *heading_room(S, p3, nrm, margin), floor=turn_floor)
                if b is not None:
                    side, beta = sd, b
                    break
            if beta == 0.0:
                ang = math.degrees(math.acos(max(-1.0, min(1.0, float(v @ r)))))
                reason = (
                    "%s dropped: it points %.0f degrees away from the route and the polytope "
                    "%s has no room to turn (a turn needs %.3g m sideways)"
                    % (kind, ang, where, turn_floor / HEADING_ROOM_FRACTION)
                )
                out.append(HeadingLeg(end, h, None, want, room, 0.0, away, side, 0.0, reason))
                continue
            if beta < turn_want:
                notes.append("turn %.3g m instead of %.3g m" % (beta, turn_want))
        reason = "%s: %s" % (kind, "; ".join(notes)) if notes else None
        out.append(HeadingLeg(end, h, alpha, want, room, run, away, side, beta, reason))
    return tuple(out)


def _departure_indices(n: int, legs):
    """0-based indices of the departure points ``(P_2, P_3, P_4)`` of each active leg (the
    mirror ``(P_{n-1}, P_{n-2}, P_{n-3})`` at the goal); a point shared with the other end or
    fixed is None (only ``bezier_min`` can be that short)."""
    want = [[1, 2, 3], [n - 2, n - 3, n - 4]]
    active = [leg is not None and leg.length is not None for leg in legs]
    used = set()
    out = [None, None]
    for e in (0, 1):
        if not active[e]:
            continue
        idx = []
        for i in want[e]:
            ok = 0 < i < n - 1 and i not in used and (e == 1 or not active[1] or i < n - 4)
            idx.append(i if ok and (not idx or idx[-1] is not None) else None)
        used.update(i for i in idx if i is not None)
        out[e] = idx
    return out


def _heading_rows(n, P_s, P_f, legs):
    """Rows of the heading legs (map frame), each ``(support, weights, ineq [(a, b)],
    eq [(a, b)])``: the point ``sum weights * P[support]`` satisfies ``a . point <= b``
    (``= b``). Weights summing to 1 make a point, summing to 0 a vector."""
    out = []
    for leg, idx, anchor in zip(legs, _departure_indices(n, legs), (P_s, P_f)):
        if idx is None or idx[0] is None:
            continue
        v = leg.departure
        u = leg.direction
        nrm = np.array([-u[1], u[0]])
        i2, i3, i4 = idx
        # the leg: v . (P_2 - anchor) >= alpha_min, P_2 on the heading line
        out.append(
            ([i2], [1.0], [(-v, -float(v @ anchor) - leg.length)], [(nrm, float(nrm @ anchor))])
        )
        if i3 is None:
            continue
        # the run: v . (P_3 - P_2) >= gamma_min, P_3 on the heading line
        out.append(([i3, i2], [1.0, -1.0], [(-v, -leg.run)], [(nrm, 0.0)]))
        if i4 is None:
            continue
        # no turning back at P_3: v . (P_4 - P_3) >= 0; and the turn of a heading away
        ineq = [(-v, 0.0)]
        if leg.turn > 0:
            ineq.append((-leg.normal, -leg.turn))
        out.append(([i4, i3], [1.0, -1.0], ineq, []))
    return out


def _append_points(arrays, rows):
    """Append the rows of :func:`_heading_rows` (map frame) to the constrained points."""
    support, weights, ip, ia, ib, ep, ea, eb = arrays
    d1 = weights.shape[1]
    support = support.reshape(-1, d1)
    weights = weights.reshape(-1, d1)
    ip, ia, ib = list(ip), list(ia.reshape(-1, 2)), list(ib)
    ep, ea, eb = list(ep), list(ea.reshape(-1, 2)), list(eb)
    new_sup, new_w = [], []
    for sup_i, w_i, ineq, eq in rows:
        p = support.shape[0] + len(new_sup)
        sup = np.full(d1, sup_i[0], dtype=np.int64)
        w = np.zeros(d1)
        sup[: len(sup_i)] = sup_i
        w[: len(w_i)] = w_i
        new_sup.append(sup)
        new_w.append(w)
        for a, b in ineq:
            ip.append(p)
            ia.append(np.asarray(a, dtype=float))
            ib.append(float(b))
        for a, b in eq:
            ep.append(p)
            ea.append(np.asarray(a, dtype=float))
            eb.append(float(b))
    if new_sup:
        support = np.vstack([support, np.array(new_sup)])
        weights = np.vstack([weights, np.array(new_w)])
    return (
        support,
        weights,
        np.array(ip, dtype=np.int64),
        np.array(ia, dtype=float).reshape(-1, 2),
        np.array(ib, dtype=float),
        np.array(ep, dtype=np.int64),
        np.array(ea, dtype=float).reshape(-1, 2),
        np.array(eb, dtype=float),
    )


def _set_heading_points(P, P_s, P_f, legs) -> None:
    """Put the departure points (map frame) where the legs' feasible point has them:
    ``P_2 = P_s + alpha_min v``, ``P_3 = P_2 + gamma_min v``, ``P_4 = P_3 + beta_min n`` (the
    mirror at the goal)."""
    n = P.shape[0]
    for leg, idx, anchor in zip(legs, _departure_indices(n, legs), (P_s, P_f)):
        if idx is None or idx[0] is None:
            continue
        i2, i3, i4 = idx
        P[i2] = anchor + leg.length * leg.departure
        if i3 is not None:
            P[i3] = P[i2] + leg.run * leg.departure
        if i4 is not None:
            P[i4] = P[i3] + leg.turn * leg.normal


def layout_extra(layout) -> list:
    """The ``extra`` counts per polytope of a :func:`control_layout` ``(kind, index)``."""
    kind, index = layout
    q = int(index[-1]) + 1
    return np.bincount(index[1:-1][kind[1:-1] == 0], minlength=q).tolist()


def _as_point(p, name: str) -> np.ndarray:
    a = np.asarray(p, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise InvalidPointError("%s must be a finite 2D point, got %r" % (name, p))
    return a


def build_problem(
    corridor: Corridor,
    start,
    goal,
    degree: int = 3,
    method: str = "bezier_guarantee",
    polyline=None,
    margin: float = DEFAULT_MARGIN,
    start_heading: Optional[float] = None,
    goal_heading: Optional[float] = None,
    heading_min_length=HEADING_MIN_LENGTH,
    extra: Optional[Sequence[int]] = None,
    heading_legs=None,
    smoothing: float = 0.0,
) -> PathProblem:
    """Build (28) for ``corridor`` (see :func:`polytope_planner.path.corridor.build_corridor`).

    ``polyline`` (optional, the shortest corridor path) only shapes the starting points.

    ``start_heading`` / ``goal_heading`` (rad, optional) add the linear rows of
    :func:`plan_heading_legs` (for ``heading_min_length``, a length or a ``(start, goal)``
    pair; or pass the legs as ``heading_legs``; a dropped leg adds nothing) on the departure
    points ``P_2, P_3, P_4`` (``P_{n-1}, P_{n-2}, P_{n-3}``): ``P_2 = P_s + alpha u_s``,
    ``alpha >= alpha_min``, and so on. These rows are not tightened by ``margin`` (they are
    not containment rows). The guarantee methods get the departure points as three more
    control points of ``S_1`` (``S_q``) (:func:`control_layout`), so their algebraic point
    (25) with the departure points of the legs stays feasible: the problem is feasible
    whenever the legs are. ``bezier_min`` with headings has no known feasible point. With
    ``q = 1`` and headings, ``n = max(d + 1, 2 + 3 * headings + d)``, every Bézier point is
    kept in ``S_1`` and the feasible point is the straight segment with the departure points.

    ``smoothing`` (m, >= 0): the objective becomes ``int |z'|^2 + (smoothing / L_0)^2
    int |z''|^2`` (``L_0``: length of the polyline start, portal crossings, goal), see
    :attr:`polytope_planner.path.plan.PathOptions.smoothing`; :meth:`PathProblem.cost`
    stays ``int |z'|^2``.

    ``extra`` (guarantee methods, ``q >= 2``): extra control points per polytope
    (:func:`control_layout`), e.g. from :func:`extra_points_by_length`; None is the paper's
    ``n = d (q - 1) + 2``.
    """
    t0 = time.perf_counter()
    d = validate_degree(degree)
    _check_method(method)
    P_s = _as_point(start, "start")
    P_f = _as_point(goal, "goal")
    if np.allclose(P_s, P_f, rtol=0.0, atol=1e-9):
        raise InvalidPointError("start and goal coincide at %s: no path to plan" % (P_s,))
    q = corridor.q
    for name, p, S in (
        ("start", P_s, corridor.polytopes[0]),
        ("goal", P_f, corridor.polytopes[-1]),
    ):
        v = float(S.violation(p)[0])
        if v > 1e-8:
            raise InvalidPointError(
                "%s %s is %.3g m outside its polytope %d"
                % (name, p, v, corridor.polytope_ids[0 if name == "start" else -1])
            )
    if heading_legs is None:
        heading_legs = plan_heading_legs(
            corridor, method, P_s, P_f, start_heading, goal_heading, heading_min_length, margin,
            polyline, d,
        )  # fmt: skip
    heading_legs = tuple(heading_legs)
    if len(heading_legs) != 2:
        raise InvalidParameterError("heading_legs must be a (start, goal) pair")
    active = tuple(leg is not None and leg.length is not None for leg in heading_legs)
    headings = any(active)
    n = num_control_points(method, d, q)
    slots = interval_slots(method, d, q)
    layout = None
    if q > 1 and method != "bezier_min":
        e = [0] * q if extra is None else [int(v) for v in extra]
        if len(e) == q:
            e[0] += 3 * int(active[0])  # the departure points P_2..P_4: extras of S_1
            e[-1] += 3 * int(active[1])
        layout = control_layout(d, q, e)
        n = layout[0].size
        slots = layout_slots(layout[0], layout[1], d)
    elif extra is not None and any(extra):
        raise InvalidParameterError("extra control points need a guarantee method and q >= 2")
    if q == 1 and headings:
        n = max(d + 1, 2 + 3 * sum(active) + d)
        slots = np.zeros(n - d, dtype=np.int64)
    if headings:  # bezier_min may have too few control points for a leg
        legs = list(heading_legs)
        for e, ix in enumerate(_departure_indices(n, legs)):
            if legs[e] is not None and legs[e].length is not None and ix[0] is None:
                legs[e] = replace(
                    legs[e],
                    length=None,
                    reason="%s heading %.4g rad dropped: too few control points (n = %d)"
                    % (legs[e].end, legs[e].heading, n),
                )
        heading_legs = tuple(legs)
        headings = any(leg is not None and leg.length is not None for leg in heading_legs)
    blocks = conversion_blocks(d, n)
    H = cost_matrix(n, d)
    H_obj = H
    w_smooth = 0.0
    if smoothing > 0 and d >= 2:
        # weight (l / L0)^2 with L0 the corridor's shortest length: the rounding radius of a
        # corner is then about proportional to ``smoothing`` whatever the path's length
        L0 = float(
            np.linalg.norm(
                np.diff(np.vstack([P_s, portal_crossings(corridor, polyline), P_f]), axis=0),
                axis=1,
            ).sum()
        )
        w_smooth = (float(smoothing) / max(L0, 1e-9)) ** 2
        H_obj = H + w_smooth * smoothness_matrix(n, d)
    # Local frame: everything is relative to ``origin`` (the start), so that maps far from
    # their origin do not lose the cost and the rows to cancellation.
    origin = P_s.copy()
    L_s, L_f = P_s - origin, P_f - origin
    # objective: sum_c (x_c^T H_II x_c + 2 x_c^T H_IB p_c + p_c^T H_BB p_c)
    HII = H_obj[1:-1, 1:-1]
    HIB = H_obj[1:-1][:, [0, n - 1]]
    HBB = H_obj[np.ix_([0, n - 1], [0, n - 1])]
    Pb = np.vstack([L_s, L_f])  # (2, 2): rows = fixed points
    Hs = sp.csc_matrix(2.0 * HII)
    Q = sp.block_diag([Hs, Hs], format="csc")
    Q.eliminate_zeros()  # block_diag keeps explicit zeros: IPOPT would see a dense Hessian
    f = np.concatenate([2.0 * HIB @ Pb[:, 0], 2.0 * HIB @ Pb[:, 1]])
    const = float(sum(Pb[:, c] @ HBB @ Pb[:, c] for c in range(2)))
    t1 = time.perf_counter()

    if q == 1 and not headings:  # the straight segment: nothing to constrain
        support = np.zeros((0, d + 1), dtype=np.int64)
        weights = np.zeros((0, d + 1))
        ineq_point = eq_point = np.zeros(0, dtype=np.int64)
        ineq_a = eq_a = np.zeros((0, 2))
        ineq_b = eq_b = np.zeros(0)
    else:
        support, weights, sets = _constrained_points(
            "bezier_min" if q == 1 else method, d, n, corridor, blocks, slots, layout
        )
        ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b = _point_rows(sets)
    n_set_rows = ineq_point.size  # containment rows (tightened by the margin)
    if headings:
        rows = _heading_rows(n, P_s, P_f, heading_legs)
        support, weights, ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b = _append_points(
            (support, weights, ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b), rows
        )
    # a constrained point is an affine combination of control points (weights sum to 1), a
    # heading row may constrain a difference (sum 0): in the local frame a . p <= b becomes
    # a . (p - w origin) <= b - w a . origin with w the weight sum
    wsum = weights.sum(axis=1)
    ineq_b = ineq_b - (ineq_a @ origin) * wsum[ineq_point]
    eq_b = eq_b - (eq_a @ origin) * wsum[eq_point]
    tighten = np.arange(ineq_point.size) < n_set_rows  # heading rows are not tightened
    A_in, rhs_in, var_in = _assemble(n, support, weights, ineq_point, ineq_a, ineq_b, L_s, L_f)
    A_eq, rhs_eq, var_eq = _assemble(n, support, weights, eq_point, eq_a, eq_b, L_s, L_f)
    # rows without variables (e.g. Pbar_1 = P_s) must hold as constants
    bad = (~var_in) & (rhs_in < -1e-8)
    bad_eq = (~var_eq) & (np.abs(rhs_eq) > 1e-8)
    if bad.any() or bad_eq.any():
        raise InvalidPointError("start or goal outside the set its Bezier point is assigned to")
    ineq_point, ineq_a, ineq_b = ineq_point[var_in], ineq_a[var_in], ineq_b[var_in]
    ineq_tight = tighten[var_in]
    eq_point, eq_a, eq_b = eq_point[var_eq], eq_a[var_eq], eq_b[var_eq]
    A_in, b_in = A_in[var_in], rhs_in[var_in] - margin * tighten[var_in]
    A_eq, b_eq = A_eq[var_eq], rhs_eq[var_eq]
    t2 = time.perf_counter()

    x_feasible = None
    G = _polyline_guess(n, P_s, P_f, polyline)
    if q == 1 and headings:  # inside S_1: pull the free points a little toward its centre
        c = corridor.polytopes[0].interior_point
        G[1:-1] += 0.125 * (c - G[1:-1])
    _set_heading_points(G, P_s, P_f, heading_legs)
    G -= origin
    x_guess = np.concatenate([G[1:-1, 0], G[1:-1, 1]])
    if q > 1 and method != "bezier_min":
        Pf = algebraic_control_points(corridor, d, P_s, P_f, polyline, extra=layout_extra(layout))
        _set_heading_points(Pf, P_s, P_f, heading_legs)
        Pf -= origin
        x_feasible = np.concatenate([Pf[1:-1, 0], Pf[1:-1, 1]])
    if q == 1:
        # without headings: the straight segment, evenly spaced (the optimum); with them all
        # control points are in S_1, hence all Bezier points
        x_feasible = x_guess.copy()
    t3 = time.perf_counter()
    return PathProblem(
        degree=d,
        n=n,
        method=method,
        start=P_s,
        goal=P_f,
        origin=origin,
        corridor=corridor,
        slots=slots,
        blocks=blocks,
        H=H,
        Q=Q,
        f=f,
        const=const,
        A_in=A_in.tocsr(),
        b_in=b_in,
        A_eq=A_eq.tocsr(),
        b_eq=b_eq,
        point_support=support,
        point_weights=weights,
        ineq_point=ineq_point,
        ineq_a=ineq_a,
        ineq_b=ineq_b,
        eq_point=eq_point,
        eq_a=eq_a,
        eq_b=eq_b,
        margin=float(margin),
        x_feasible=x_feasible,
        x_guess=x_guess,
        heading_legs=heading_legs,
        ineq_tight=ineq_tight,
        smoothing_weight=w_smooth,
        H_objective=H_obj,
        timings_ms={
            "cost_ms": 1e3 * (t1 - t0),
            "constraints_ms": 1e3 * (t2 - t1),
            "start_point_ms": 1e3 * (t3 - t2),
        },
    )


# --------------------------------------------------------------------------- solvers
@dataclass(frozen=True)
class SolveResult:
    """Outcome of one solve: ``x`` (None on failure), ``ok``, ``status`` (solver's words),
    ``infeasible`` (the solver proved it), ``iterations``, ``time_ms``, ``solver``."""

    x: Optional[np.ndarray]
    ok: bool
    status: str
    infeasible: bool
    iterations: int
    time_ms: float
    solver: str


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


_IPOPT_STATUS_OK = (0, 1)  # Solve_Succeeded, Solved_To_Acceptable_Level
_IPOPT_INFEASIBLE = (2,)  # Infeasible_Problem_Detected


#: IPOPT options of every solve (``tol`` and ``max_cpu_time`` come from the call). The QP is
#: convex with a constant Hessian and Jacobian; Mehrotra's predictor-corrector, AMD ordering
#: in MUMPS and no minimum iterative refinement are the fastest measured settings here.
#: ``bound_relax_factor = 0`` keeps IPOPT from relaxing the (already tightened) rows.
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


def _solve_ipopt_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, label="ipopt", options=None):
    import cyipopt

    t0 = time.perf_counter()
    N = Q.shape[0]
    A = sp.vstack([A_in, A_eq], format="coo")
    cl = np.concatenate([np.full(A_in.shape[0], -_INF), b_eq])
    cu = np.concatenate([b_in, b_eq])
    cb = _IpoptQP(Q, f, A)
    if A.shape[0] == 0:  # unconstrained: IPOPT needs m >= 0 but be explicit
        x = np.asarray(sp.linalg.spsolve(sp.csc_matrix(Q), -f)).reshape(-1)
        return SolveResult(
            x, True, "unconstrained", False, 0, 1e3 * (time.perf_counter() - t0), label
        )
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
    ok = status in _IPOPT_STATUS_OK and np.all(np.isfinite(x))
    return SolveResult(
        x=np.asarray(x, dtype=float) if ok else None,
        ok=bool(ok),
        status="%s (%d)" % (msg, status),
        infeasible=status in _IPOPT_INFEASIBLE,
        iterations=cb.iterations,
        time_ms=1e3 * (time.perf_counter() - t0),
        solver=label,
    )


def _solve_highs_qp(Q, f, A_in, b_in, A_eq, b_eq, time_limit, label="highs"):
    import highspy

    t0 = time.perf_counter()
    N = Q.shape[0]
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", max(float(time_limit), 1e-3))
    # HiGHS's QP solver accepts primal infeasibilities up to its tolerance (1e-7): tighten the
    # rows by that much more so the result is still inside the margin-tightened sets.
    feas_tol = 1e-7
    h.setOptionValue("primal_feasibility_tolerance", feas_tol)
    h.setOptionValue("dual_feasibility_tolerance", 1e-9)
    b_in = np.asarray(b_in) - feas_tol
    inf = highspy.kHighsInf
    h.addVars(N, np.full(N, -inf), np.full(N, inf))
    h.changeColsCost(N, np.arange(N, dtype=np.int32), np.asarray(f, dtype=float))
    A = sp.vstack([A_in, A_eq], format="csr")
    lower = np.concatenate([np.full(A_in.shape[0], -inf), b_eq])
    upper = np.concatenate([b_in, b_eq])
    if A.shape[0]:
        h.addRows(
            A.shape[0],
            lower,
            upper,
            A.nnz,
            A.indptr.astype(np.int32),
            A.indices.astype(np.int32),
            A.data.astype(float),
        )
    # HiGHS: the lower triangle, column-wise
    Ql = sp.tril(sp.csc_matrix(Q), format="csc")
    h.passHessian(
        N,
        Ql.nnz,
        highspy.HessianFormat.kTriangular,
        Ql.indptr.astype(np.int32),
        Ql.indices.astype(np.int32),
        Ql.data.astype(float),
    )
    h.run()
    ms = h.getModelStatus()
    name = h.modelStatusToString(ms)
    ok = ms == highspy.HighsModelStatus.kOptimal
    x = np.array(h.getSolution().col_value, dtype=float) if ok else None
    infeasible = ms == highspy.HighsModelStatus.kInfeasible
    info = h.getInfo()
    iters = int(getattr(info, "qp_iteration_count", 0) or 0)
    return SolveResult(
        x=x,
        ok=bool(ok),
        status=name,
        infeasible=bool(infeasible),
        iterations=iters,
        time_ms=1e3 * (time.perf_counter() - t0),
        solver=label,
    )


class _BandedRows:
    """Rows of a sparse matrix stored as dense segments ``(R, w)`` starting at ``start[r]``,
    in a column order where every row's non-zeros are contiguous-ish (interleaved x/y)."""

    def __init__(self, M: sp.csr_matrix, N: int):
        M = sp.csr_matrix(M)
        R = M.shape[0]
        self.R, self.N = R, N
        if R == 0:
            self.w = 1
            self.start = np.zeros(0, dtype=np.int64)
            self.seg = np.zeros((0, 1))
            self.cols = np.zeros((0, 1), dtype=np.int64)
            return
        counts = np.diff(M.indptr)
        rows = np.repeat(np.arange(R), counts)
        lo = np.full(R, N, dtype=np.int64)
        hi = np.zeros(R, dtype=np.int64)
        np.minimum.at(lo, rows, M.indices)
        np.maximum.at(hi, rows, M.indices)
        lo[counts == 0] = 0
        hi[counts == 0] = 0
        w = int(min(N, (hi - lo).max() + 1))
        start = np.minimum(lo, N - w)
        seg = np.zeros((R, w))
        seg[rows, M.indices - start[rows]] = M.data
        self.w, self.start, self.seg = w, start, seg
        self.cols = start[:, None] + np.arange(w)[None, :]

    def dot(self, x):  # G x
        return np.einsum("rw,rw->r", self.seg, x[self.cols])

    def tdot(self, v):  # G^T v
        return np.bincount(
            self.cols.ravel(), weights=(self.seg * v[:, None]).ravel(), minlength=self.N
        )


def _band_of(Q: sp.spmatrix, u: int) -> np.ndarray:
    """Lower banded storage ``ab[i - j, j] = Q[i, j]`` (``i >= j``) of a symmetric matrix."""
    N = Q.shape[0]
    C = sp.tril(sp.coo_matrix(Q))
    ab = np.zeros((u + 1, N))
    ab[C.row - C.col, C.col] = C.data
    return ab


def _max_step(v: np.ndarray, dv: np.ndarray) -> float:
    """Largest step in (0, 1] keeping ``v + step * dv >= 0``."""
    neg = dv < 0
    return float(min(1.0, (-v[neg] / dv[neg]).min())) if neg.any() else 1.0


class _BandedKKT:
    """Solves ``[[M, E^T], [E, 0]]`` with ``M`` given by its banded Cholesky factor ``L``
    (equalities by the Schur complement ``E M^-1 E^T``)."""

    def __init__(self, L: np.ndarray, E: sp.csr_matrix):
        from scipy.linalg import cho_solve_banded

        self._solve = lambda rhs: cho_solve_banded((L, True), rhs)
        self.E = E
        self.me = E.shape[0]
        if self.me:
            self.X = self._solve(E.T.toarray())
            Sc = E @ self.X
            self.Sc_f = np.linalg.cholesky(0.5 * (Sc + Sc.T))

    def direction(self, G, r_d, r_g, r_p, s, z, W, r_c):
        """Newton direction ``(dx, dy, ds, dz, G dx)`` for the complementarity target
        ``r_c`` (see :func:`_solve_ipm_qp`)."""
        rhs = -r_d - G.tdot((z * r_g - r_c) / s)
        if self.me:
            v = self._solve(rhs)
            t = np.linalg.solve(self.Sc_f, self.E @ v + r_p)
            dy = np.linalg.solve(self.Sc_f.T, t)
            dx = v - self.X @ dy
        else:
            dy = np.zeros(0)
            dx = self._solve(rhs)
        Gdx = G.dot(dx)
        ds = -r_g - Gdx
        dz = (z * r_g - r_c) / s + W * Gdx
        return dx, dy, ds, dz, Gdx


def _solve_ipm_qp(Q, f, A_in, b_in, A_eq, b_eq, x0, time_limit, tol, d, label="ipm"):
    """Mehrotra predictor-corrector interior point for the path QP.

    ``min 1/2 x^T Q x + f^T x`` s.t. ``G x + s = h``, ``s >= 0``, ``E x = b_eq``. Eliminating
    ``ds`` and ``dz`` from the Newton system leaves ``(Q + G^T (Z/S) G) dx + E^T dy = rhs``,
    ``E dx = -r_p``; the matrix is banded (half-bandwidth ``2 d + 1``) when the variables are
    interleaved ``x_2, y_2, x_3, y_3, ...``, so each iteration is one banded Cholesky plus two
    solves (predictor, corrector). Convergence: primal residual <= 1e-10 m, dual residual
    <= 1e-9 relative, duality gap ``s^T z <= tol * |objective|``. There is no infeasibility
    certificate: an infeasible problem ends as a failure (Cholesky breakdown or no
    convergence in 100 iterations), never as a wrong answer."""
    from scipy.linalg import cholesky_banded

    t0 = time.perf_counter()
    N = Q.shape[0]
    k = N // 2
    perm = np.empty(N, dtype=np.int64)  # interleaved index -> original index
    perm[0::2] = np.arange(k)
    perm[1::2] = np.arange(k) + k
    Qi = sp.csr_matrix(Q)[perm][:, perm]
    fi = np.asarray(f, dtype=float)[perm]
    G = _BandedRows(sp.csr_matrix(A_in)[:, perm], N)
    E = sp.csr_matrix(A_eq)[:, perm]
    h = np.asarray(b_in, dtype=float)
    be = np.asarray(b_eq, dtype=float)
    R, me = G.R, E.shape[0]
    u = max(2 * d + 1, G.w - 1)
    u = min(u, N - 1)
    Qband = _band_of(Qi, u)
    # pairs (a >= b) of a row segment -> lower band entries
    aa, bb = np.tril_indices(G.w)
    band_flat = ((aa - bb)[None, :] * N + (G.start[:, None] + bb[None, :])).ravel()
    ok_band = (aa - bb) <= u
    x = np.asarray(x0, dtype=float)[perm].copy()
    y = np.zeros(me)
    Gx = G.dot(x)
    s = np.maximum(h - Gx, 1e-2)  # metres; x0 strictly inside keeps r_g = 0
    z = np.ones(R)
    Qx = Qi @ x
    status, it = "not converged", 0
    fnorm = max(1.0, float(np.abs(fi).max()))
    for it in range(1, 101):  # noqa: B007 - reported below
        r_d = Qx + fi + G.tdot(z) + (E.T @ y if me else 0.0)
        r_g = Gx + s - h
        r_p = E @ x - be if me else np.zeros(0)
        gap = float(s @ z)
        obj = 0.5 * float(x @ Qx) + float(fi @ x)
        pres = max(float(np.abs(r_g).max()) if R else 0.0, float(np.abs(r_p).max()) if me else 0.0)
        dres = float(np.abs(r_d).max()) / max(fnorm, float(np.abs(Qx).max()))
        if pres <= 1e-10 and dres <= 1e-9 and gap <= tol * max(1.0, abs(obj)):
            status = "optimal"
            break
        if time.perf_counter() - t0 > time_limit:
            status = "time limit"
            break
        W = z / s
        vals = (W[:, None] * G.seg[:, aa] * G.seg[:, bb])[:, ok_band].ravel()
        idx = band_flat.reshape(R, -1)[:, ok_band].ravel() if R else band_flat
        M = Qband + np.bincount(idx, weights=vals, minlength=(u + 1) * N).reshape(u + 1, N)
        try:
            kkt = _BandedKKT(cholesky_banded(M, lower=True), E)
        except np.linalg.LinAlgError:
            status = "numerical failure (Cholesky)"
            break
        mu = gap / max(R, 1)
        # predictor (affine scaling), then Mehrotra's corrector with the same factor
        dx, dy, ds, dz, _ = kkt.direction(G, r_d, r_g, r_p, s, z, W, s * z)
        a_aff = min(_max_step(s, ds), _max_step(z, dz))
        mu_aff = float((s + a_aff * ds) @ (z + a_aff * dz)) / max(R, 1)
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        r_c = s * z + ds * dz - sigma * mu
        dx, dy, ds, dz, Gdx = kkt.direction(G, r_d, r_g, r_p, s, z, W, r_c)
        alpha = min(1.0, 0.995 * min(_max_step(s, ds), _max_step(z, dz)))
        x += alpha * dx
        y += alpha * dy
        s += alpha * ds
        z += alpha * dz
        Gx += alpha * Gdx
        Qx = Qi @ x
        if alpha < 1e-10:
            status = "stalled"
            break
    ok = status == "optimal"
    xo = np.empty(N)
    xo[perm] = x
    return SolveResult(
        x=xo if ok else None,
        ok=ok,
        status="%s after %d iterations" % (status, it),
        infeasible=False,
        iterations=it,
        time_ms=1e3 * (time.perf_counter() - t0),
        solver=label,
    )


def solve_problem(
    problem: PathProblem,
    solver: str = "ipopt",
    time_limit: float = 1.0,
    tol: float = 1e-9,
) -> SolveResult:
    """Solve ``problem`` with ``solver`` (one of :data:`SOLVERS`); never raises on solver
    failure (``ok`` is False then).

    IPOPT runs Mehrotra's predictor-corrector when the problem has a known feasible point (the
    guarantee methods, also with heading legs; ``q = 1``); otherwise (``bezier_min``), which
    may be infeasible, the default adaptive barrier is used because it detects infeasibility
    (Mehrotra's variant iterates on until the limit).
    """
    require_solver(solver)
    x0 = problem.x_feasible if problem.x_feasible is not None else problem.x_guess
    if problem.q == 1 and problem.A_in.shape[0] == 0 and problem.A_eq.shape[0] == 0:
        return SolveResult(x0.copy(), True, "straight segment", False, 0, 0.0, "none")
    # Mehrotra only where a feasible point is known; it cannot detect infeasibility
    ipopt_extra = {"mehrotra_algorithm": "no"} if problem.x_feasible is None else None
    if solver == "ipopt":
        return _solve_ipopt_qp(
            problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
            x0, time_limit, tol, options=ipopt_extra,
        )  # fmt: skip
    if solver == "ipm":
        return _solve_ipm_qp(
            problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
            x0, time_limit, tol, problem.degree,
        )  # fmt: skip
    if solver == "highs":
        return _solve_highs_qp(
            problem.Q, problem.f, problem.A_in, problem.b_in, problem.A_eq, problem.b_eq,
            time_limit,
        )  # fmt: skip
    t0 = time.perf_counter()
    model = build_pyomo_model(problem)
    if solver == "pyomo_ipopt":
        qp = qp_from_pyomo(model, problem)
        res = _solve_ipopt_qp(
            qp["Q"], qp["f"], qp["A_in"], qp["b_in"], qp["A_eq"], qp["b_eq"],
            x0, max(1e-3, time_limit - (time.perf_counter() - t0)), tol, label=solver,
            options=ipopt_extra,
        )  # fmt: skip
        return SolveResult(
            res.x, res.ok, res.status, res.infeasible, res.iterations,
            1e3 * (time.perf_counter() - t0), solver,
        )  # fmt: skip
    return _solve_pyomo_highs(model, problem, time_limit, t0)


# --------------------------------------------------------------------------- Pyomo model
def build_pyomo_model(problem: PathProblem):
    """The problem (28) as a ``pyomo.environ.ConcreteModel`` to inspect or extend.

    Components: ``origin[c]`` (the start point; coordinates below are relative to it, as in
    :class:`PathProblem`), ``P[i, c]`` control points (``i = 0..n-1``, ``c = 0, 1``;
    ``P[0, :]`` and ``P[n-1, :]`` are fixed to the start and the goal, i.e. 0 and
    ``goal - origin``; map coordinates are ``origin + P``), ``point[p, c]`` the constrained points
    (Bézier points, or B-spline points for ``bspline_guarantee``) as expressions of ``P``,
    ``inside[r]`` the tightened half-space rows ``a_r . point <= b_r - margin`` (heading rows
    untightened), ``on_line[r]`` the equalities, and ``cost`` = ``int_0^1 |z'|^2`` (the exact
    Gram form; plus the ``smoothing`` regulariser when the problem has one). Solve it with any
    Pyomo QP solver (``SolverFactory("highs")`` here) or with :func:`solve_problem`
    (``solver="pyomo_ipopt"``).
    """
    import pyomo.environ as pyo

    n, d = problem.n, problem.degree
    m = pyo.ConcreteModel(name="bspline_path_%s_d%d_n%d" % (problem.method, d, n))
    m.I = pyo.RangeSet(0, n - 1)
    m.C = pyo.RangeSet(0, 1)
    m.origin = pyo.Param(m.C, initialize={c: float(problem.origin[c]) for c in range(2)})
    m.P = pyo.Var(m.I, m.C, initialize=0.0)
    P0 = problem.local_control_points(
        problem.x_feasible if problem.x_feasible is not None else problem.x_guess
    )
    for i in range(n):
        for c in range(2):
            m.P[i, c].value = float(P0[i, c])
    for c in range(2):
        m.P[0, c].fix(float(P0[0, c]))
        m.P[n - 1, c].fix(float(P0[-1, c]))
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
    H = problem.H if problem.H_objective is None else problem.H_objective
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


def _var_index(model, problem: PathProblem) -> Dict[int, int]:
    k = problem.n - 2
    return {id(model.P[i, c]): (i - 1) + c * k for i in range(1, problem.n - 1) for c in (0, 1)}


def qp_from_pyomo(model, problem: PathProblem) -> Dict[str, object]:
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
    A_eq, b_eq = rows(model.on_line, True)
    return {"Q": Q, "f": f, "const": const, "A_in": A_in, "b_in": b_in, "A_eq": A_eq, "b_eq": b_eq}


def _solve_pyomo_highs(model, problem: PathProblem, time_limit: float, t0: float) -> SolveResult:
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
        time_ms=1e3 * (time.perf_counter() - t0),
        solver="pyomo_highs",
    )
