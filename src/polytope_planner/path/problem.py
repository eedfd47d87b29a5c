"""The path optimisation problem (paper (28)) as a convex QP, built with numpy / scipy.sparse.

The problem is a convex QP in the B-spline control points ``P_1..P_n``:

    min  int_0^1 |z'(t)|^2 dt = sum_c P_c^T H P_c      (H: the exact Gram matrix)
    s.t. P_1 = P_s, P_n = P_f                            (22)
         constrained points inside their convex sets      (23)-(24) or (25)

The fixed end points are eliminated, so the variables are ``x = [x_2..x_{n-1}, y_2..y_{n-1}]``
and the QP is ``min 1/2 x^T Q x + f^T x + const`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``
(:class:`PathProblem`, built by :func:`build_problem`; solved by
:func:`polytope_planner.path.solvers.solve_problem`).

Constrained points and their sets (method by method; ``q`` polytopes, ``X_k = S_{k,k+1}``,
the interval assignment of :mod:`polytope_planner.path.layout`):

- ``bezier_min``: the Bézier points of interval ``j`` in ``X_j``;
- ``bezier_guarantee``: the Bézier points of every interval in the interval's ``X_k``;
- ``bspline_guarantee``: the control points themselves, ``P_{(k-1)d+2} .. P_{kd+1}`` in
  ``T_k`` (25), the extra points of :func:`~polytope_planner.path.layout.control_layout` in
  their ``S_k``.

A Bézier point shared by two intervals of different sets ``X_k``, ``X_{k+1}`` is constrained to
their intersection ``T_k`` (8), with ``T_k``'s own half-spaces (fewer rows). A degenerate
(T-junction) ``T_k`` is the portal segment: its line becomes one equality, its ends two
inequalities. Inequalities are tightened by ``margin`` (:data:`~polytope_planner.options.
DEFAULT_MARGIN`) so that solver round-off still passes the containment certificate
(:data:`polytope_planner.path.certificate.CONTAINMENT_TOL`).

Optional additions, all keeping the problem a convex QP: start / goal headings (linear rows
on three extra *departure* control points per end, :mod:`polytope_planner.path.headings`; they
keep the guarantee methods' algebraic point feasible), the ``smoothing`` regulariser
``(l / L_0)^2 int |z''|^2`` (:func:`polytope_planner.path.bspline.smoothness_matrix`) and a
curvature bound (linear cone and bend rows on each interval's hodograph,
:mod:`polytope_planner.path.curvature`; they have no known feasible point).
"""

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import scipy.sparse as sp

from ..errors import InvalidParameterError, InvalidPointError
from ..options import DEFAULT_MARGIN, METHODS, WEIGHTINGS, choice, degree, number, point
from ..timing import Stopwatch
from .bezier_matrix import conversion_blocks, to_bezier
from .bspline import CostTerms, cost_terms, smoothness_terms, terms_matrix
from .corridor import Corridor, portal_crossings
from .curvature import CurvatureReference, CurvatureRows, curvature_rows
from .headings import (
    HeadingLeg,
    active_legs,
    drop_unplaceable_legs,
    heading_rows,
    set_departure_points,
)
from .layout import control_layout, interval_slots, layout_extra, layout_slots, num_control_points

__all__ = [
    "PathProblem",
    "ProblemSpec",
    "algebraic_control_points",
    "build_problem",
    "route_weights",
    "ROUTE_WEIGHT_FLOOR",
]

#: ``weighting: route``: an interval's share of the route counts as at least this fraction of
#: the mean share (its weight at most 1 / this). Lower floors shorten the paths a little more
#: but make more of them miss the curvature bound (20 pairs each on tb3_world,
#: aws_small_house, aws_bookstore: 0.1 shortest, 0.6 as many bounded paths as no weights)
ROUTE_WEIGHT_FLOOR = 0.6


@dataclass(frozen=True)
class ProblemSpec:
    """What :func:`build_problem` builds for a corridor.

    Attributes
    ----------
    degree : B-spline degree ``d`` (:func:`polytope_planner.options.degree`).
    method : one of :data:`~polytope_planner.options.METHODS`.
    margin : (m) the containment rows are tightened by it.
    smoothing : (m, >= 0) the objective becomes ``int |z'|^2 + (smoothing / L_0)^2
        int |z''|^2`` (``L_0``: length of the polyline start, portal crossings, goal);
        :meth:`PathProblem.cost` stays ``int |z'|^2``. 0 is the paper's objective. Not
        with heading legs (see :func:`_objective`).
    weighting : ``"uniform"`` (the paper's ``int |z'|^2``) or ``"route"`` (guarantee methods,
        ``q >= 2``): interval ``j``'s ``int |z'|^2`` weighted by :func:`route_weights`.
    extra : (guarantee methods, ``q >= 2``) extra control points per polytope
        (:func:`~polytope_planner.path.layout.control_layout`), e.g. from
        :func:`~polytope_planner.path.layout.extra_points_by_length`; None is the paper's
        ``n = d (q - 1) + 2``.
    heading_legs : ``(start, goal)`` legs of
        :func:`~polytope_planner.path.headings.plan_heading_legs` (None or a dropped leg:
        no heading at that end).
    curvature : a :class:`~polytope_planner.path.curvature.CurvatureReference` (degree
        >= 2, as many intervals as the problem has): bound the curvature by the rows of
        :func:`~polytope_planner.path.curvature.curvature_rows`; None: no bound.

    hold : ``(n, 2)`` control points (map frame) to keep where they are, NaN rows for the
        free ones (the problem's ``n``); None: only ``P_1`` and ``P_n`` are held. With held
        points the problem is a local repair of a known path (it has no known feasible
        point), its rows without a free point are left out.

    With ``q = 1`` and headings, ``extra`` may hold one count: that many more intervals in
    ``S_1`` (room for a bounded-curvature turn).
    """

    degree: int = 3
    method: str = "bezier_guarantee"
    margin: float = DEFAULT_MARGIN
    smoothing: float = 0.0
    weighting: str = "uniform"
    extra: Optional[Tuple[int, ...]] = None
    heading_legs: Tuple[Optional[HeadingLeg], Optional[HeadingLeg]] = (None, None)
    curvature: Optional[CurvatureReference] = None
    hold: Optional[np.ndarray] = None

    def __post_init__(self):
        object.__setattr__(self, "degree", degree(self.degree))
        choice(self.method, "method", METHODS)
        object.__setattr__(self, "margin", number(self.margin, "margin", lo=0.0))
        object.__setattr__(self, "smoothing", number(self.smoothing, "smoothing", lo=0.0))
        choice(self.weighting, "weighting", WEIGHTINGS)
        if self.curvature is not None:
            if not isinstance(self.curvature, CurvatureReference):
                raise InvalidParameterError("curvature must be a CurvatureReference or None")
            if self.degree < 2:
                raise InvalidParameterError("a curvature bound needs degree >= 2")
        if self.hold is not None:
            hold = np.array(self.hold, dtype=float)
            if hold.ndim != 2 or hold.shape[1] != 2:
                raise InvalidParameterError("hold must be an (n, 2) array, got %s" % (hold.shape,))
            hold.setflags(write=False)
            object.__setattr__(self, "hold", hold)
        if self.extra is not None:
            object.__setattr__(self, "extra", tuple(int(v) for v in self.extra))
        legs = tuple(self.heading_legs)
        if len(legs) != 2:
            raise InvalidParameterError("heading_legs must be a (start, goal) pair")
        object.__setattr__(self, "heading_legs", legs)


@dataclass
class PathProblem:
    """A built instance of (paper (28)): geometry, interval assignment and the QP matrices.

    The QP is ``min 1/2 x^T Q x + f^T x + const`` s.t. ``A_in x <= b_in``, ``A_eq x = b_eq``
    over the free control points ``free`` (0-based, sorted; ``P_2..P_{n-1}`` unless the spec
    holds more), ``x = [x_free, y_free]``, the others at ``held`` (``(n, 2)``, local frame;
    its free rows unused), metres **relative to** ``origin`` (the start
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
    none is known (``bezier_min``); ``x_guess`` (points spread along the polyline) is the
    solver's start then. ``heading_legs``: the imposed
    :class:`~polytope_planner.path.headings.HeadingLeg` pair (None entries: no heading; a leg
    without room among the control points is dropped, its ``length`` None).
    ``smoothing_weight`` and ``objective_terms``: the regulariser's weight and the terms of
    ``H_w + weight H2`` (:attr:`H_objective`, the objective's matrix, ``H_w`` the cost weighted
    by ``weighting``; ``H`` alone is the cost's). ``layout_extra``: the extra control points
    per polytope of the guarantee methods' layout
    (:func:`~polytope_planner.path.layout.control_layout`, the departure points included; None
    for ``bezier_min`` and ``q = 1``). ``curvature``: the curvature rows
    (:class:`~polytope_planner.path.curvature.CurvatureRows`, None without a bound), the last
    rows of ``A_in`` / ``b_in`` (not tightened; ``curvature.bound``: the bound they meet).
    ``timings_ms``: the build steps ``cost``, ``constraints``, ``start_point``
    and ``total``.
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
    H: sp.csr_matrix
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
    objective_terms: Optional[CostTerms] = None
    weighting: str = "uniform"
    curvature: Optional[CurvatureRows] = None
    free: Optional[np.ndarray] = None
    held: Optional[np.ndarray] = None
    timings_ms: Dict[str, float] = field(default_factory=dict)
    layout_extra: Optional[Tuple[int, ...]] = None

    def __post_init__(self):
        if self.free is None:
            self.free = np.arange(1, self.n - 1)
        if self.held is None:
            self.held = np.zeros((self.n, 2))
            self.held[-1] = self.goal - self.origin
            self.held[0] = self.start - self.origin

    @property
    def H_objective(self) -> sp.csr_matrix:
        """The objective's matrix (symmetric; built on each access, for the Pyomo model)."""
        if self.objective_terms is None:
            return self.H
        return terms_matrix(self.n, self.objective_terms)

    @property
    def num_variables(self) -> int:
        return 2 * int(self.free.size)

    @property
    def q(self) -> int:
        return self.corridor.q

    def local_control_points(self, x: np.ndarray) -> np.ndarray:
        """``(n, 2)`` control points relative to :attr:`origin` from the variables ``x``."""
        k = self.free.size
        P = np.array(self.held, dtype=float)
        P[self.free, 0] = x[:k]
        P[self.free, 1] = x[k:]
        return P

    def control_points(self, x: np.ndarray) -> np.ndarray:
        """``(n, 2)`` control points (map frame) from the variable vector ``x``."""
        P = self.local_control_points(x) + self.origin
        P[0], P[-1] = self.start, self.goal
        return P

    def variables(self, P: np.ndarray) -> np.ndarray:
        """The variable vector ``x`` of the ``(n, 2)`` control points ``P`` (map frame)."""
        P = np.asarray(P, dtype=float) - self.origin
        return np.concatenate([P[self.free, 0], P[self.free, 1]])

    def bezier_points(self, x: np.ndarray) -> np.ndarray:
        """Stacked Bézier points (map frame); the end points are exactly start and goal."""
        Pb = to_bezier(self.local_control_points(x), self.degree) + self.origin
        Pb[0], Pb[-1] = self.start, self.goal
        return Pb

    def cost(self, x: np.ndarray) -> float:
        """``int_0^1 |z'|^2`` at ``x`` (exact; translation invariant, so evaluated in the
        local frame)."""
        P = self.local_control_points(x)
        return float(sum(P[:, c] @ (self.H @ P[:, c]) for c in range(2)))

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
        k = self.free.size
        anchors = (self.start - self.origin, self.goal - self.origin)
        for leg, j, anchor in zip(self.heading_legs, (1, self.n - 2), anchors):
            if leg is None or leg.length is None:
                continue
            i = int(np.searchsorted(self.free, j))
            if i >= k or self.free[i] != j:  # held: it is where it was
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
    """Constrained points of ``method``: ``(support (p, d+1), weights (p, d+1), codes (p,))``,
    point ``p`` being ``sum_s weights[p, s] P[support[p, s]]`` and ``codes[p]`` its set in
    :attr:`~polytope_planner.path.corridor.Corridor.set_rows` (``X_k`` is ``k``, ``T_k``
    ``q + k``, ``S_k`` ``2 q - 1 + k``, the join ``J_k`` ``3 q - 1 + k``)."""
    q = corridor.q
    if method == "bspline_guarantee" and q > 1:
        kind, index = layout
        idx = np.arange(1, n - 1)
        support = np.repeat(idx[:, None], d + 1, axis=1)
        weights = np.zeros((n - 2, d + 1))
        weights[:, 0] = 1.0
        codes = np.where(kind[idx] == 1, q + index[idx], 2 * q - 1 + index[idx])
        return support, weights, codes.astype(np.int64)
    support, weights, j, joins, before = _bezier_points(d, n)
    if blocks is not conversion_blocks(d, n):  # other blocks than the cached points'
        weights = blocks[j, :, np.arange(j.size) - j * d]
    first = slots[j]
    prev = np.where(joins, slots[before], first)
    # a Bezier point joining an interval of X_k to one of X_{k+1} must be in
    # X_k ∩ X_{k+1} (8): the join set J_k (T_k's own, fewer half-spaces, or the overlap of the
    # two extended polytopes where both reach over the portal)
    codes = np.where(first == prev, first, 3 * q - 1 + np.minimum(first, prev))
    return support, weights, codes.astype(np.int64)


@lru_cache(maxsize=32)
def _bezier_points(d: int, n: int):
    """The Bezier points of the ``n`` control points of degree ``d`` (cached, read-only):
    ``(support, weights, j, joins, before)``, point ``g`` being ``sum_s weights[g, s]
    P[support[g, s]]`` (the conversion blocks' rows), in interval ``j[g]``; ``joins[g]``
    where it starts an interval after the first (it joins ``j - 1`` and ``j``),
    ``before = max(j - 1, 0)``."""
    m = n - d
    g = np.arange(m * d + 1)
    j = np.minimum(g // d, m - 1)
    k = g - j * d
    support = j[:, None] + np.arange(d + 1)[None, :]
    weights = conversion_blocks(d, n)[j, :, k]  # (nbar, d + 1)
    out = (support, weights, j, (k == 0) & (j > 0), np.maximum(j - 1, 0))
    for a in out:
        a.setflags(write=False)
    return out


def _point_rows(corridor: Corridor, codes: np.ndarray):
    """Half-space rows of every constrained point (its set ``codes[p]``, see
    :func:`_constrained_points`): (ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b). A
    degenerate (segment) set gives one equality (its line) and two end caps."""
    if not len(codes):
        e = np.zeros(0, dtype=np.int64)
        return e, np.zeros((0, 2)), np.zeros(0), e.copy(), np.zeros((0, 2)), np.zeros(0)
    return corridor.set_rows.gather(codes)


def _positions(n: int, free: np.ndarray) -> np.ndarray:
    """``(n,)`` the position of each control point among the free ones, -1 when held."""
    pos = np.full(n, -1, dtype=np.int64)
    pos[free] = np.arange(free.size)
    return pos


def _assemble(n, support, weights, point_of_row, rows_a, rows_b, held, free):
    """Linear rows ``a . point <= b`` -> sparse rows over x plus the constant part (the held
    control points ``held`` (``(n, 2)``), all but ``free``): ``(M, rhs, has_var)``, ``M``
    with the rows that have a variable only (``has_var``), its CSR arrays built with numpy
    (a row's x entries, then its y entries: sorted, no duplicates where the row's control
    points are distinct, as they are for every constrained point; else scipy sums them).
    What depends on the point alone (positions, variables, held parts, columns, the
    distinct test) is computed per constrained point and gathered to its rows (a point
    has several rows)."""
    R = point_of_row.size
    k = free.size
    if R == 0:
        return sp.csr_matrix((0, 2 * k)), np.zeros(0), np.zeros(0, dtype=bool)
    s = support.shape[1]
    pos_p = np.take(_positions(n, free), support)  # (P, s)
    var_p = (pos_p >= 0) & (weights != 0.0)
    # distinct control points in each point: increasing supports, else sorted and compared
    repeated_p = np.zeros(support.shape[0], dtype=bool)
    odd = (support[:, 1:] <= support[:, :-1]).any(axis=1).nonzero()[0]
    if odd.size:
        c = np.sort(np.where(var_p[odd], support[odd], -1), axis=1)  # -1: no variable
        repeated_p[odd] = ~np.all((np.diff(c, axis=1) != 0) | (c[:, :-1] < 0), axis=1)
    # constant part from the held points (only the rows that have one: P_1, P_n alone
    # unless a repair holds more)
    const = np.zeros(R)
    fixed = np.flatnonzero(np.take((pos_p < 0).any(axis=1), point_of_row))
    if fixed.size:
        pts = point_of_row[fixed]
        wh = np.where(pos_p[pts] < 0, weights[pts], 0.0)
        const[fixed] = np.einsum("rs,rsc,rc->r", wh, held[support[pts]], rows_a[fixed])
    # x entries, then y entries: the point's weights times a_x, then a_y
    vals = np.take(np.concatenate([weights, weights], axis=1), point_of_row, axis=0)
    vals *= np.repeat(rows_a, s, axis=1)
    cols = np.take(
        np.concatenate([pos_p, pos_p + k], axis=1).astype(np.int32), point_of_row, axis=0
    )
    keep = np.take(np.concatenate([var_p, var_p], axis=1), point_of_row, axis=0)
    keep &= vals != 0.0
    if 2 * s < 128:  # the row counts as a small integer product (a boolean sum is slower)
        counts = keep.view(np.int8) @ np.ones(2 * s, dtype=np.int8)
    else:  # pragma: no cover - degree above 62
        counts = keep.sum(axis=1)
    has_var = counts > 0
    if not np.take(repeated_p, point_of_row).any():
        indptr = np.zeros(int(np.count_nonzero(has_var)) + 1, dtype=np.int32)
        np.cumsum(counts[has_var], out=indptr[1:])
        at = np.flatnonzero(keep)  # one search for both arrays (a boolean mask searches each)
        M = sp.csr_matrix((vals.take(at), cols.take(at), indptr), shape=(indptr.size - 1, 2 * k))
    else:  # repeated control points in a row: scipy sums them
        rr = np.repeat(np.arange(R)[:, None], cols.shape[1], axis=1)[keep]
        M = sp.csr_matrix((vals[keep], (rr, cols[keep])), shape=(R, 2 * k))
        M.sum_duplicates()
        M.eliminate_zeros()
        has_var = np.diff(M.indptr) > 0
        M = M[has_var]
    return M, rows_b - const, has_var


def _append_points(arrays, rows):
    """Append the rows of :func:`~polytope_planner.path.headings.heading_rows` (map frame) to
    the constrained points."""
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


def algebraic_control_points(
    corridor: Corridor,
    d: int,
    start,
    goal,
    polyline=None,
    lam: float = 0.25,
    extra: Optional[Sequence[int]] = None,
    inside: bool = True,
) -> np.ndarray:
    """The feasible point (25): ``P_1 = P_s``, ``P_n = P_f`` and ``d`` points in each ``T_k``.

    The ``d`` points of ``T_k`` coincide at ``x_k + lam (c_k - x_k)``: ``x_k`` is where
    ``polyline`` (the shortest corridor path, when given) crosses portal ``k`` (else the portal
    midpoint), ``c_k`` the vertex mean of ``T_k``; for ``0 < lam <= 1`` the point is in the
    (relative) interior of ``T_k``. Any such choice is a valid path (proof of Prop. 1). The
    ``extra[k]`` points of ``S_k`` (:func:`control_layout`) are spread on the segment
    ``x_{k-1} -> x_k`` (inside ``S_k``), pulled by ``lam / 2`` toward its vertex mean.
    A point that round-off puts outside its set is replaced by the set's vertex mean unless
    ``inside`` is False (the route of :func:`route_weights`, which need not be feasible).
    """
    q = corridor.q
    e = (0,) * q if extra is None else tuple(int(v) for v in extra)
    if len(e) != q:
        raise InvalidParameterError("extra: %d numbers for %d polytopes" % (len(e), q))
    total, at, (k, j, f) = _algebraic_slots(d, e)
    x = portal_crossings(corridor, polyline)
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    out = np.empty((total, 2))
    out[0], out[-1] = start, goal
    if q > 1:  # the points of the T_k, all at once
        c = corridor.transition_centres
        y = x + lam * (c - x)
        if inside:  # off T_k by round-off: use c
            TA, Tb = corridor.transition_halfspaces
            viol = (y[:, None, 0] * TA[:, :, 0] + y[:, None, 1] * TA[:, :, 1] - Tb).max(axis=1)
            y = np.where((viol > 0.0)[:, None], c, y)
        out[at] = np.repeat(y, d, axis=0)
    if k.size:  # the extra points of the S_k, all at once
        ends = np.vstack([start, x, goal])
        p = ends[k] + f[:, None] * (ends[k + 1] - ends[k])
        c = corridor.polytope_centres[k]
        p = p + 0.5 * lam * (c - p)
        if inside:
            SA, Sb = corridor.polytope_halfspaces
            viol = (p[:, None, 0] * SA[k, :, 0] + p[:, None, 1] * SA[k, :, 1] - Sb[k]).max(axis=1)
            p = np.where((viol <= 0.0)[:, None], p, c)
        out[j] = p
    return out


@lru_cache(maxsize=256)
def _algebraic_slots(d: int, e: Tuple[int, ...]):
    """The rows of :func:`algebraic_control_points` for degree ``d`` and ``e[k]`` extra
    points in each ``S_k`` (cached, read-only: a query's problems and its route's
    weights share them): ``(total, at, (k, row, f))``, ``total`` the rows (``P_1``, then
    per polytope ``k`` its ``e[k]`` extra points and (``k < q``) the ``d`` points of
    ``T_k``, then ``P_n``), ``at`` the rows of the ``T_k`` points (``d`` each, in
    order), and of each extra point its polytope ``k``, its row and its fraction ``f``
    of the segment ``x_{k-1} -> x_k``."""
    q = len(e)
    ea = np.asarray(e, dtype=np.int64)
    off = 1 + np.concatenate([[0], np.cumsum(ea)[:-1]]) + d * np.arange(q)
    at = (off[:-1, None] + ea[:-1, None] + np.arange(d)[None, :]).ravel()
    k = np.repeat(np.arange(q), ea)
    j = np.arange(k.size) - np.repeat(np.cumsum(ea) - ea, ea)  # 0 .. e[k] - 1
    f = (j + 1) / (ea[k] + 1)
    out = (2 + int(ea.sum()) + d * (q - 1), at, (k, off[k] + j, f))
    for a in (at, k, j, f) + (out[2][1],):
        a.setflags(write=False)
    return out


def _polyline_guess(n: int, start, goal, polyline) -> np.ndarray:
    """``n`` points spread by arc length along ``polyline`` (start -> goal)."""
    L = np.asarray(polyline if polyline is not None else [start, goal], dtype=float)
    L = np.vstack([np.asarray(start, dtype=float), L[1:-1], np.asarray(goal, dtype=float)])
    seg = _segment_lengths(L)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(L[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, L[:, 0]), np.interp(u, s, L[:, 1])])


# --------------------------------------------------------------------------- building
class _Shape(NamedTuple):
    """The control points of a problem: their number, the interval slots, the guarantee
    methods' layout (None otherwise) and the heading legs that fit."""

    n: int
    slots: np.ndarray
    layout: Optional[Tuple[np.ndarray, np.ndarray]]
    legs: Tuple[Optional[HeadingLeg], ...]

    @property
    def headings(self) -> bool:
        return any(active_legs(self.legs))


def build_problem(
    corridor: Corridor, start, goal, spec: Optional[ProblemSpec] = None, polyline=None
) -> PathProblem:
    """Build (28) for ``corridor`` (:func:`polytope_planner.path.corridor.build_corridor`).

    Parameters
    ----------
    corridor : the sequence's geometry.
    start, goal : ``P_s`` in ``S_1`` and ``P_f`` in ``S_q`` (map frame, m).
    spec : degree, method, margin, smoothing, extra points, heading legs, curvature rows
        and held control points (:class:`ProblemSpec`; its defaults when None).
    polyline : the corridor's shortest path (optional); it only shapes the starting points
        and the smoothing weight.

    The heading legs add their rows (:func:`~polytope_planner.path.headings.heading_rows`,
    not tightened by the margin: they are not containment rows) on the departure points
    ``P_2, P_3, P_4`` (``P_{n-1}, P_{n-2}, P_{n-3}``). The guarantee methods get the
    departure points as three more control points of ``S_1`` (``S_q``), so their algebraic
    point (25) with the departure points stays feasible: the problem is feasible whenever the
    legs are. ``bezier_min`` with headings has no known feasible point, and a leg without a
    free control point is dropped. With ``q = 1`` and headings,
    ``n = max(d + 1, 2 + 3 * headings + d)``, every Bézier point is kept in ``S_1`` and the
    feasible point is the straight segment with the departure points.

    The curvature rows (``spec.curvature``,
    :func:`~polytope_planner.path.curvature.curvature_rows`) are appended to ``A_in`` (not
    tightened). With them, or with held control points (``spec.hold``: only the other ones are
    variables, and only the rows with a variable are built), there is no known feasible point
    (``x_feasible`` None); ``x_guess`` is then the caller's to set (a known path).

    Raises
    ------
    InvalidPointError
        Start and goal coincide or lie outside their polytopes.
    InvalidParameterError
        ``extra`` without a guarantee method and ``q >= 2``, or of the wrong length; a
        ``hold`` or a curvature reference of another size.
    """
    spec = ProblemSpec() if spec is None else spec
    watch = Stopwatch()
    P_s, P_f = _end_points(corridor, start, goal)
    shape = _shape(corridor.q, spec)
    blocks = conversion_blocks(spec.degree, shape.n)
    # Local frame: everything is relative to ``origin`` (the start), so that maps far from
    # their origin do not lose the cost and the rows to cancellation.
    origin = P_s.copy()
    free, held = _held(shape.n, spec.hold, P_s, P_f, origin)
    weights = None
    if spec.weighting == "route" and corridor.q > 1 and spec.method != "bezier_min":
        weights = route_weights(corridor, P_s, P_f, shape, spec, polyline)
    objective = _objective(corridor, P_s, P_f, origin, shape.n, spec, polyline, free, held, weights)
    watch.lap("cost")
    rows = _constraints(corridor, P_s, P_f, origin, shape, blocks, spec, free, held)
    bend = None
    if spec.curvature is not None and shape.n > spec.degree + 1:
        bend = curvature_rows(shape.n, spec.degree, blocks, spec.curvature)
        rows = _add_general_rows(rows, shape.n, bend, held, free)
    watch.lap("constraints")
    x_guess, x_feasible = _starting_points(
        corridor, P_s, P_f, origin, shape, spec, polyline, feasible=spec.hold is None
    )
    G = np.array(held)
    G[1:-1, 0], G[1:-1, 1] = x_guess[: shape.n - 2], x_guess[shape.n - 2 :]
    x_guess = np.concatenate([G[free, 0], G[free, 1]])
    if bend is not None or spec.hold is not None:
        x_feasible = None  # the algebraic point (25) stops: it violates the curvature rows
    watch.lap("start_point")
    return PathProblem(
        degree=spec.degree,
        n=shape.n,
        method=spec.method,
        start=P_s,
        goal=P_f,
        origin=origin,
        corridor=corridor,
        slots=shape.slots,
        blocks=blocks,
        margin=float(spec.margin),
        x_feasible=x_feasible,
        x_guess=x_guess,
        heading_legs=shape.legs,
        curvature=bend,
        weighting=spec.weighting,
        free=free,
        held=held,
        timings_ms=watch.timings(),
        layout_extra=None if shape.layout is None else tuple(layout_extra(shape.layout)),
        **objective,
        **rows,
    )


def _end_points(corridor: Corridor, start, goal) -> Tuple[np.ndarray, np.ndarray]:
    """``(P_s, P_f)`` as points, distinct and inside ``S_1`` / ``S_q`` (1e-8 m)."""
    P_s = point(start, "start")
    P_f = point(goal, "goal")
    if float(np.abs(P_s - P_f).max()) <= 1e-9:
        raise InvalidPointError("start and goal coincide at %s: no path to plan" % (P_s,))
    for name, p, k in (("start", P_s, 0), ("goal", P_f, -1)):
        v = float(corridor.polytopes[k].violation(p)[0])
        if v > 1e-8:
            raise InvalidPointError(
                "%s %s is %.3g m outside its polytope %d" % (name, p, v, corridor.polytope_ids[k])
            )
    return P_s, P_f


def _shape(q: int, spec: ProblemSpec) -> _Shape:
    """Number of control points, interval slots and layout of ``spec`` for ``q`` polytopes,
    the departure points of the imposed legs included."""
    d, method = spec.degree, spec.method
    active = active_legs(spec.heading_legs)
    n = num_control_points(method, d, q)
    slots = interval_slots(method, d, q)
    layout = None
    if q > 1 and method != "bezier_min":
        e = [0] * q if spec.extra is None else list(spec.extra)
        if len(e) == q:
            e[0] += 3 * int(active[0])  # the departure points P_2..P_4: extras of S_1
            e[-1] += 3 * int(active[1])
        layout, slots = _guarantee_layout(d, q, tuple(int(v) for v in e))
        n = layout[0].size
    elif spec.extra is not None and any(spec.extra):
        if not (q == 1 and len(spec.extra) == 1 and any(active)):
            raise InvalidParameterError(
                "extra control points need a guarantee method and q >= 2 (or headings and q = 1)"
            )
    if q == 1 and any(active):
        n = max(d + 1, 2 + 3 * sum(active) + d)
        if spec.extra is not None:
            n += int(spec.extra[0])
        slots = np.zeros(n - d, dtype=np.int64)
    return _Shape(n, slots, layout, drop_unplaceable_legs(spec.heading_legs, n))


@lru_cache(maxsize=256)
def _guarantee_layout(d: int, q: int, extra: Tuple[int, ...]):
    """``(control_layout(d, q, extra), layout_slots(...))`` (cached, read-only: a query's
    problems and repairs share them)."""
    layout = control_layout(d, q, extra)
    slots = layout_slots(layout[0], layout[1], d)
    for a in layout + (slots,):
        a.setflags(write=False)
    return layout, slots


def _held(n: int, hold, P_s, P_f, origin) -> Tuple[np.ndarray, np.ndarray]:
    """``(free, held)`` of :class:`PathProblem` for ``ProblemSpec.hold``."""
    held = np.zeros((n, 2))
    keep = np.zeros(n, dtype=bool)
    if hold is not None:
        if hold.shape != (n, 2):
            raise InvalidParameterError(
                "hold has %d control points, the problem %d" % (hold.shape[0], n)
            )
        keep = np.all(np.isfinite(hold), axis=1)
        held[keep] = hold[keep] - origin
    keep[[0, n - 1]] = True
    held[0], held[-1] = P_s - origin, P_f - origin
    return np.flatnonzero(~keep), held


def route_weights(corridor, P_s, P_f, shape, spec, polyline) -> np.ndarray:
    """``(m,)`` the interval weights of ``weighting: route``: ``mean(tau) / tau_j`` with
    ``tau_j`` the length of interval ``j``'s Bézier control polygon on the layout's route
    (the algebraic point (25) with ``lam = 0``: the points of ``T_k`` at the polyline's
    crossing ``x_k``, the extra points on the polyline), at least
    :data:`ROUTE_WEIGHT_FLOOR` of the mean."""
    d = spec.degree
    P0 = algebraic_control_points(
        corridor, d, P_s, P_f, polyline, lam=0.0, extra=layout_extra(shape.layout), inside=False
    )
    set_departure_points(P0, P_s, P_f, shape.legs)
    Pb = to_bezier(P0 - P_s, d)  # local frame: maps far from their origin
    m = (Pb.shape[0] - 1) // d
    seg = _segment_lengths(Pb).reshape(m, d).sum(axis=1)
    floor = ROUTE_WEIGHT_FLOOR * max(seg.mean(), 1e-12)
    tau = np.maximum(seg, floor)
    return tau.mean() / tau


@lru_cache(maxsize=32)
def _smoothed_layout(n: int, d: int) -> Tuple[np.ndarray, np.ndarray]:
    """``(first, V)`` of the cost's terms followed by the smoothness terms (of
    :func:`~polytope_planner.path.bspline.cost_terms` and
    :func:`~polytope_planner.path.bspline.smoothness_terms`): only their weights change
    between queries (cached, read-only)."""
    plain, extra = cost_terms(n, d), smoothness_terms(n, d)
    first = np.concatenate([plain.first, extra.first])
    V = np.vstack([plain.V, extra.V])
    first.setflags(write=False)
    V.setflags(write=False)
    return first, V


def _segment_lengths(P: np.ndarray) -> np.ndarray:
    """``(k - 1,)`` the lengths of the segments of the ``(k, 2)`` polyline ``P``: the
    arithmetic of ``np.linalg.norm(np.diff(P, axis=0), axis=1)`` (the same round-off)
    without its dispatch."""
    dP = P[1:] - P[:-1]
    return np.sqrt(np.add.reduce(dP * dP, axis=1))


@lru_cache(maxsize=64)
def _cost_matrix(n: int, d: int) -> sp.csr_matrix:
    """The cost's ``n x n`` matrix (of :func:`~polytope_planner.path.bspline.cost_terms`),
    cached: the repairs of a path rebuild it with the same ``n``. Shared by the problems
    of that ``(n, d)``, its arrays read-only (a scipy copy cost as much as the rest of the
    objective)."""
    rows, cols, vals = cost_terms(n, d).coo()
    H = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    for a in (H.data, H.indices, H.indptr):
        a.setflags(write=False)
    return H


def _objective_parts(n: int, terms: CostTerms, free: np.ndarray):
    """The objective's terms split by whether their row / column is free (``B`` the held
    points: ``sum_c (x_c^T H_II x_c + 2 x_c^T H_IB p_c + p_c^T H_BB p_c)``): ``((data,
    indices, indptr) of the CSC block H_II times 2, its duplicates summed and zeros
    dropped; (free row position, held column, value) of H_IB; (row, column, value) of
    H_BB)``."""
    rows, cols, vals = terms.coo()
    pos = _positions(n, free)
    ri, ci = pos[rows], pos[cols]
    k = free.size
    both = (ri >= 0) & (ci >= 0)
    B = sp.csc_matrix((2.0 * vals[both], (ri[both], ci[both])), shape=(k, k))
    B.eliminate_zeros()  # IPOPT would see explicit zeros as entries
    mixed = (ri >= 0) & (ci < 0)
    fixed = (ri < 0) & (ci < 0)
    return (
        (B.data, B.indices, B.indptr),
        (ri[mixed], cols[mixed], vals[mixed]),
        (rows[fixed], cols[fixed], vals[fixed]),
    )


@lru_cache(maxsize=64)
def _interior_pattern(n: int, d: int, smooth: bool):
    """What :func:`_objective_parts` computes for the cost's terms (of
    :func:`~polytope_planner.path.bspline.cost_terms`, any interval weights, followed by
    :func:`~polytope_planner.path.bspline.smoothness_terms` with any weight when
    ``smooth``) with ``P_2 .. P_{n-1}`` free, but the values: ``(VV, entries, (indices,
    indptr), mixed, fixed)``, ``VV`` the terms' value products (one weight per term
    multiplies them), ``entries`` where each free-free entry lands in the block's CSC data,
    ``mixed`` and ``fixed`` the H_IB / H_BB entries (index, free row position or row,
    column). Cached by ``(n, d, smooth)``: most queries' objective is this with their
    route's weights (read-only arrays)."""
    plain = cost_terms(n, d)
    if smooth:
        extra = smoothness_terms(n, d)
        plain = CostTerms(
            np.concatenate([plain.first, extra.first]),
            np.concatenate([plain.wt, extra.wt]),
            np.vstack([plain.V, extra.V]),
        )
    rows, cols, _ = plain.coo()
    free = np.arange(1, n - 1)
    pos = _positions(n, free)
    ri, ci = pos[rows], pos[cols]
    k = free.size
    both = np.flatnonzero((ri >= 0) & (ci >= 0))
    # the block's CSC pattern (the duplicates' union), and each entry's place in it
    key = ci[both] * k + ri[both]
    uniq, entries = np.unique(key, return_inverse=True)
    indices = (uniq % k).astype(np.int32)
    indptr = np.zeros(k + 1, dtype=np.int32)
    np.cumsum(np.bincount(uniq // k, minlength=k), out=indptr[1:])
    L = plain.V.shape[1]
    VV = (plain.V[:, :, None] * plain.V[:, None, :]).reshape(-1, L * L)
    mixed = np.flatnonzero((ri >= 0) & (ci < 0))
    fixed = np.flatnonzero((ri < 0) & (ci < 0))
    out = (VV, (both, entries), (indices, indptr), (mixed, ri[mixed], cols[mixed]),
           (fixed, rows[fixed], cols[fixed]))  # fmt: skip
    for group in out:
        for arr in group if isinstance(group, tuple) else (group,):
            arr.setflags(write=False)
    return out


def _interior_parts(n: int, d: int, terms: CostTerms, smooth: bool):
    """:func:`_objective_parts` of ``terms`` (the cost's, weighted per term, then the
    smoothness terms when ``smooth``) with ``P_2 .. P_{n-1}`` free, from the cached
    :func:`_interior_pattern`; None when a block entry sums to zero (it would be dropped:
    the general route then)."""
    VV, (both, entries), (indices, indptr), mixed, fixed = _interior_pattern(n, d, smooth)
    if terms.wt.shape != (VV.shape[0],):
        return None
    vals = (terms.wt[:, None] * VV).ravel()
    data = np.bincount(entries, weights=2.0 * vals[both], minlength=indices.size)
    if not np.all(data != 0.0):
        return None
    return (
        (data, indices, indptr),
        (mixed[1], mixed[2], vals[mixed[0]]),
        (fixed[1], fixed[2], vals[fixed[0]]),
    )


@lru_cache(maxsize=16)
def _pattern_entries(n: int, d: int, smooth: bool) -> Tuple[np.ndarray, np.ndarray]:
    """``(rows, cols)`` of the terms' entries of :func:`_interior_pattern` (control point
    indices, duplicates not summed; cached, read-only)."""
    plain = cost_terms(n, d)
    first = _smoothed_layout(n, d)[0] if smooth else plain.first
    L = plain.V.shape[1]
    idx = first[:, None] + np.arange(L)[None, :]
    rows = np.repeat(idx, L, axis=1).ravel()
    cols = np.tile(idx, (1, L)).ravel()
    rows.setflags(write=False)
    cols.setflags(write=False)
    return rows, cols


def _held_parts(n: int, d: int, terms: CostTerms, smooth: bool, free: np.ndarray):
    """:func:`_objective_parts` of ``terms`` (as for :func:`_interior_parts`) for any free
    control points ``free`` (a repair holds some): the block's entries are those of the
    cached interior pattern (:func:`_interior_pattern`, summed in the same order) whose
    row and column are free, renumbered (the positions keep their order, so the CSC
    arrays stay sorted), the zero sums dropped; H_IB and H_BB from the terms' entries in
    their order. None when ``terms`` are not the pattern's (the general route then)."""
    VV, (both, entries), (indices0, indptr0), _, _ = _interior_pattern(n, d, smooth)
    if terms.wt.shape != (VV.shape[0],):
        return None
    rows, cols = _pattern_entries(n, d, smooth)
    vals = (terms.wt[:, None] * VV).ravel()
    data = np.bincount(entries, weights=2.0 * vals[both], minlength=indices0.size)
    pos = _positions(n, free)
    col0 = np.repeat(np.arange(n - 2), np.diff(indptr0))  # the interior block's columns
    r_new, c_new = pos[indices0 + 1], pos[col0 + 1]
    keep = (r_new >= 0) & (c_new >= 0) & (data != 0.0)
    k = free.size
    indptr = np.zeros(k + 1, dtype=np.int32)
    np.cumsum(np.bincount(c_new[keep], minlength=k), out=indptr[1:])
    ri, ci = pos[rows], pos[cols]
    mixed = np.flatnonzero((ri >= 0) & (ci < 0))
    fixed = np.flatnonzero((ri < 0) & (ci < 0))
    return (
        (data[keep], r_new[keep].astype(np.int32), indptr),
        (ri[mixed], cols[mixed], vals[mixed]),
        (rows[fixed], cols[fixed], vals[fixed]),
    )


def _objective(
    corridor, P_s, P_f, origin, n: int, spec: ProblemSpec, polyline, free, held, weights=None
) -> Dict:
    """The objective's fields of :class:`PathProblem` (over the free control points, in the
    local frame)."""
    d = spec.degree
    plain = cost_terms(n, d)
    terms = plain if weights is None else cost_terms(n, d, weights)
    weight = 0.0
    # not with heading legs: they make the curve leave (arrive) at a set speed, and
    # int |z''|^2 then keeps that speed on a short route, running past the goal and back
    legs = any(leg is not None and leg.kept for leg in spec.heading_legs)
    if spec.smoothing > 0 and d >= 2 and not legs:
        # weight (l / L0)^2 with L0 the corridor's shortest length: the rounding radius of a
        # corner is then about proportional to ``smoothing`` whatever the path's length
        ends = np.vstack([P_s, portal_crossings(corridor, polyline), P_f])
        L0 = float(_segment_lengths(ends).sum())
        weight = (float(spec.smoothing) / max(L0, 1e-9)) ** 2
        first, V = _smoothed_layout(n, d)  # both have d + 1 entries per term
        terms = CostTerms(first, np.concatenate([terms.wt, smoothness_terms(n, d).wt * weight]), V)
    H = _cost_matrix(n, d)  # the cost's, for PathProblem.cost (shared, read-only)
    parts = None
    if free.size == n - 2:  # the usual: a cached pattern
        parts = _interior_parts(n, d, terms, weight > 0.0)
    elif free.size:  # a repair: the cached pattern's free entries
        parts = _held_parts(n, d, terms, weight > 0.0, free)
    if parts is None:
        parts = _objective_parts(n, terms, free)
    (Bdata, Bindices, Bindptr), (mi, mc, mv), (fr, fc, fv) = parts
    k = free.size
    Q = sp.csc_matrix(  # diag(block, block)
        (
            np.concatenate([Bdata, Bdata]),
            np.concatenate([Bindices, Bindices + k]),
            np.concatenate([Bindptr, Bindptr[1:] + Bindptr[-1]]),
        ),
        shape=(2 * k, 2 * k),
    )
    f = np.concatenate(
        [2.0 * np.bincount(mi, weights=mv * held[mc, c], minlength=k) for c in range(2)]
    )
    const = float(np.sum(fv * np.einsum("rc,rc->r", held[fr], held[fc])))
    return dict(H=H, objective_terms=terms, smoothing_weight=weight, Q=Q, f=f, const=const)


def _constraints(
    corridor, P_s, P_f, origin, shape: _Shape, blocks, spec: ProblemSpec, free, held
) -> Dict:
    """The constraints' fields of :class:`PathProblem`: the rows of every constrained point
    (containment, then headings) in the local frame; rows without a variable are checked
    here (only ``P_1``, ``P_n`` held) and left out."""
    d, n, q = spec.degree, shape.n, corridor.q
    if q == 1 and not shape.headings:  # the straight segment: nothing to constrain
        support = np.zeros((0, d + 1), dtype=np.int64)
        weights = np.zeros((0, d + 1))
        ineq_point = eq_point = np.zeros(0, dtype=np.int64)
        ineq_a = eq_a = np.zeros((0, 2))
        ineq_b = eq_b = np.zeros(0)
    else:
        method = "bezier_min" if q == 1 else spec.method
        support, weights, codes = _constrained_points(
            method, d, n, corridor, blocks, shape.slots, shape.layout
        )
        if spec.hold is not None:  # a repair: only the points that move
            moves = np.any((_positions(n, free)[support] >= 0) & (weights != 0.0), axis=1)
            support, weights, codes = support[moves], weights[moves], codes[moves]
        ineq_point, ineq_a, ineq_b, eq_point, eq_a, eq_b = _point_rows(corridor, codes)
    n_set_rows = ineq_point.size  # containment rows (tightened by the margin)
    if shape.headings:
        rows = heading_rows(n, P_s, P_f, shape.legs)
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
    A_in, rhs_in, var_in = _assemble(n, support, weights, ineq_point, ineq_a, ineq_b, held, free)
    A_eq, rhs_eq, var_eq = _assemble(n, support, weights, eq_point, eq_a, eq_b, held, free)
    # rows without variables (e.g. Pbar_1 = P_s) must hold as constants (the held points of
    # a repair are a certified path's)
    bad = (~var_in) & (rhs_in < -1e-8)
    bad_eq = (~var_eq) & (np.abs(rhs_eq) > 1e-8)
    if spec.hold is None and (bad.any() or bad_eq.any()):
        raise InvalidPointError("start or goal outside the set its Bezier point is assigned to")
    return dict(
        point_support=support,
        point_weights=weights,
        ineq_point=ineq_point[var_in],
        ineq_a=ineq_a[var_in],
        ineq_b=ineq_b[var_in],
        ineq_tight=tighten[var_in],
        eq_point=eq_point[var_eq],
        eq_a=eq_a[var_eq],
        eq_b=eq_b[var_eq],
        A_in=A_in,
        b_in=rhs_in[var_in] - spec.margin * tighten[var_in],
        A_eq=A_eq,
        b_eq=rhs_eq[var_eq],
    )


def _add_general_rows(rows: Dict, n: int, general: CurvatureRows, held, free) -> Dict:
    """``rows`` with the rows ``sum_s coef[r, s] . P[support[r, s]] <= rhs[r]`` of
    ``general`` (local frame, ``held`` the held control points) appended to ``A_in`` /
    ``b_in``."""
    k = free.size
    sup, coef = general.support, general.coef
    R, w = sup.shape
    pos = _positions(n, free)[sup]
    rhs = general.rhs - np.einsum("rs,rsc,rsc->r", (pos < 0).astype(float), coef, held[sup])
    var = pos >= 0
    rr = np.repeat(np.arange(R)[:, None], w, axis=1)[var]
    cx = pos[var]
    M = sp.csr_matrix(
        (
            np.concatenate([coef[:, :, 0][var], coef[:, :, 1][var]]),
            (np.concatenate([rr, rr]), np.concatenate([cx, cx + k])),
        ),
        shape=(R, 2 * k),
    )
    M.sum_duplicates()
    M.eliminate_zeros()
    out = dict(rows)
    out["A_in"] = sp.vstack([rows["A_in"], M], format="csr")
    out["b_in"] = np.concatenate([rows["b_in"], rhs])
    return out


def _starting_points(
    corridor, P_s, P_f, origin, shape: _Shape, spec: ProblemSpec, polyline, feasible=True
):
    """``(x_guess, x_feasible)``: points spread along the polyline, and the known feasible
    point (None for ``bezier_min``, and without ``feasible``)."""
    d, n, q = spec.degree, shape.n, corridor.q
    G = _polyline_guess(n, P_s, P_f, polyline)
    if q == 1 and shape.headings:  # inside S_1: pull the free points a little toward its centre
        c = corridor.polytopes[0].interior_point
        G[1:-1] += 0.125 * (c - G[1:-1])
    set_departure_points(G, P_s, P_f, shape.legs)
    G -= origin
    x_guess = np.concatenate([G[1:-1, 0], G[1:-1, 1]])
    x_feasible = None
    if q > 1 and spec.method != "bezier_min" and feasible:
        extra = layout_extra(shape.layout)
        Pf = algebraic_control_points(corridor, d, P_s, P_f, polyline, extra=extra)
        set_departure_points(Pf, P_s, P_f, shape.legs)
        Pf -= origin
        x_feasible = np.concatenate([Pf[1:-1, 0], Pf[1:-1, 1]])
    if q == 1:
        # without headings: the straight segment, evenly spaced (the optimum); with them all
        # control points are in S_1, hence all Bezier points
        x_feasible = x_guess.copy()
    return x_guess, x_feasible
