"""A curvature bound as linear constraints on the hodographs of the Bézier intervals.

Curvature ``kappa = |z' x z''| / |z'|^3`` does not depend on the parametrisation. On interval
``j``, a Bézier curve of degree ``d >= 2`` in its local parameter ``u`` with points
``b_0..b_d``, the hodograph ``z'(u)`` is the Bézier curve of the points
``D_l = d (b_{l+1} - b_l)`` and ``z''(u)`` that of ``E_k = d (d - 1) (b_{k+2} - 2 b_{k+1} +
b_k)``: both are convex combinations of their points, and both are linear in the control
points. Given, per interval, a unit direction ``t_j`` (normal ``n_j``), a cone half-angle
``phi_j`` and a reference speed ``w_j > 0`` (a :class:`CurvatureReference`), the rows

1. **cone** (``2 d`` rows): ``+-n_j . D_l <= tan(phi_j) t_j . D_l``, ``l = 0..d-1``: the
   tangent stays within ``phi_j`` of ``t_j``;
2. **bend** (``4 d (d - 1)`` rows): ``+-n_j . E_k +- tan(phi_j) t_j . E_k <= K (2 w_j t_j .
   D_l - w_j^2)`` for every ``k = 0..d-2``, ``l = 0..d-1`` and both signs,

imply ``kappa <= K`` on the whole interval. Proof: write ``z' = a t + b n``,
``z'' = c t + e n`` and ``v = min_l t . D_l``. By 1. ``|b| <= tan(phi) a`` and ``a >= v``, so
``|z' x z''| = |a e - b c| <= a (|e| + tan(phi) |c|)``; the left side of 2. is a norm of
``z''`` (convex), so by 2. ``|e| + tan(phi) |c| <= K (2 w v - w^2)``, and
``kappa <= (|e| + tan(phi) |c|) / a^2 <= K (2 w v - w^2) / v^2 <= K`` because the tangent
of ``v^2`` at ``w`` lies below it. The rows force ``v >= w / 2`` (their right side must be
``>= 0``) and are tight for ``v = w``; a change of speed (``c``) costs only ``tan(phi)`` of
the budget, so a narrow cone lets the curve slow down. ``K`` is the requested bound less
:data:`CURVATURE_SLACK`, so that the solver's round-off on the rows cannot put the curve
above the requested bound.

All rows are linear in the control points, so the problem stays a convex QP with linear
constraints that every back-end solves (:mod:`polytope_planner.path.problem`). They are not of
the ``a . point`` form of the containment and heading rows (each control point of a row has a
2-vector coefficient of its own): :class:`CurvatureRows` holds them as such.

The reference comes from a certified solution without the rows that bends too much
(:func:`reference_from_solution`): its hodograph on each interval gives ``t_j`` (the middle
of its directions), ``phi_j`` (their half spread plus :data:`CONE_SLACK`) and ``w_j``
(:data:`SPEED_FRACTION` of its least speed along ``t_j``, no more than the mean speed of the
interval and its neighbours); where it nearly stops or reverses (directions spread over more
than :data:`CONE_MAX`) its chord and a wide cone. Near an end without a heading, where a
solution that must slow down into a short end polytope hooks instead, the intervals from
:data:`END_RUN` before the first one above the bound on go straight to the end (along the
chord, cone :data:`CONE_SLACK`, speed :data:`END_SPEED_FRACTION` of the solution's).
:func:`~polytope_planner.path.plan.plan_path` imposes the rows around the intervals above the
bound, the other control points held, and the certificate checks the whole curve.

There is no known feasible point of the rows (the algebraic point (25) of the guarantee
methods stops at its repeated control points), so a problem with them may be infeasible: the
path without them is kept then, and the result says so.
"""

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from ..errors import InvalidParameterError
from .certificate import interval_curvature

__all__ = [
    "CONE_MAX",
    "CONE_SLACK",
    "CURVATURE_SLACK",
    "END_GAP",
    "END_RUN",
    "END_SPEED_FRACTION",
    "SPEED_FRACTION",
    "CurvatureReference",
    "CurvatureRows",
    "curvature_rows",
    "reference_from_solution",
    "resolve_max_curvature",
]

#: the rows bound the curvature by ``(1 - CURVATURE_SLACK) max_curvature``
CURVATURE_SLACK = 1e-3
#: (rad) cone half-angle beyond the spread of the reference solution's directions
CONE_SLACK = math.radians(10.0)
#: (rad) widest cone half-angle; a reference interval spreading wider is replaced
CONE_MAX = math.radians(70.0)
#: ``w_j`` is this fraction of the reference's least speed along ``t_j`` (or of the mean
#: speed of the interval and its neighbours, if less): the rows then leave the curve free to
#: slow down to half of that, and to bend at ``K (2 w / v - w^2 / v^2)`` at speed ``v``
SPEED_FRACTION = 1.0
#: ``w_j`` of a straight approach to a free end: this fraction of the reference's mean speed
END_SPEED_FRACTION = 0.15
#: the straight approach starts this many intervals before the intervals above the bound
#: nearest a free end (no more than END_GAP intervals from it, with gaps of up to END_GAP)
END_RUN = 6
END_GAP = 2


def resolve_max_curvature(max_curvature: Optional[float], safety_offset: float) -> float:
    """The curvature bound (1/m) that ``PathOptions.max_curvature`` asks for: the value, or for
    None ``1 / safety_offset`` (inf, no bound, when the map's offset is 0); inf: no bound.

    >>> resolve_max_curvature(None, 0.2), resolve_max_curvature(2.0, 0.2)
    (5.0, 2.0)
    >>> resolve_max_curvature(None, 0.0), resolve_max_curvature(float("inf"), 0.2)
    (inf, inf)
    """
    if max_curvature is None:
        o_p = float(safety_offset or 0.0)
        return 1.0 / o_p if o_p > 0 and math.isfinite(o_p) else math.inf
    k = float(max_curvature)
    if not k > 0:
        raise InvalidParameterError("max_curvature must be > 0 (1/m), got %r" % (max_curvature,))
    return k


@dataclass(frozen=True, eq=False)
class CurvatureReference:
    """What the rows of one problem are made of (see the module docstring).

    Attributes
    ----------
    kappa : the bound (1/m) the rows must meet, before :data:`CURVATURE_SLACK`.
    direction : ``(m, 2)`` unit ``t_j`` per interval.
    cone : ``(m,)`` ``tan(phi_j)``.
    speed : ``(m,)`` ``w_j`` (m per unit of the interval's parameter).
    active : ``(m,)`` the intervals that get rows.
    """

    kappa: float
    direction: np.ndarray
    cone: np.ndarray
    speed: np.ndarray
    active: np.ndarray

    def __post_init__(self):
        m = np.asarray(self.active).size
        for name in ("direction", "cone", "speed"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape[0] != m or not np.all(np.isfinite(a)):
                raise InvalidParameterError("curvature reference: bad %s" % name)
        if not (self.kappa > 0 and math.isfinite(self.kappa)):
            raise InvalidParameterError("curvature bound must be finite and > 0")
        if np.any(np.asarray(self.speed)[np.asarray(self.active, dtype=bool)] <= 0):
            raise InvalidParameterError("curvature reference: speeds must be > 0")

    @property
    def intervals(self) -> int:
        return int(np.asarray(self.active).size)

    def with_active(self, active) -> "CurvatureReference":
        """The same reference with rows on the intervals ``active``."""
        return CurvatureReference(
            self.kappa, self.direction, self.cone, self.speed, np.asarray(active, dtype=bool)
        )


def _segments(bezier_points: np.ndarray, d: int) -> np.ndarray:
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    return Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]


def reference_from_solution(
    bezier_points: np.ndarray,
    d: int,
    kappa: float,
    active: Optional[np.ndarray] = None,
    free_ends: Tuple[bool, bool] = (False, False),
) -> CurvatureReference:
    """The :class:`CurvatureReference` (bound ``kappa``, rows on ``active``, all intervals by
    default) made from the stacked Bézier points of a solution (module docstring);
    ``free_ends``: (start, goal) without a heading, where the approach may go straight."""
    if d < 2:
        raise InvalidParameterError("a curvature bound needs degree >= 2, got %d" % d)
    segs = _segments(bezier_points, d)
    m = segs.shape[0]
    D = d * np.diff(segs, axis=1)  # (m, d, 2)
    mean = D.mean(axis=1)
    norm = np.hypot(mean[:, 0], mean[:, 1])
    scale = max(float(norm.max()), 1e-300)
    t0 = mean / np.maximum(norm, 1e-300)[:, None]
    rel = np.arctan2(
        t0[:, None, 0] * D[:, :, 1] - t0[:, None, 1] * D[:, :, 0],
        np.einsum("mc,mlc->ml", t0, D),
    )
    lo, hi = rel.min(axis=1), rel.max(axis=1)
    bad = (norm <= 1e-9 * scale) | (np.maximum(-lo, hi) >= CONE_MAX)
    ang = np.arctan2(t0[:, 1], t0[:, 0]) + 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    # the replacement where the solution nearly stops or reverses: the chord, a wide cone
    chord = segs[:, -1] - segs[:, 0]
    cn = np.hypot(chord[:, 0], chord[:, 1])
    ang = np.where(bad & (cn > 0), np.arctan2(chord[:, 1], chord[:, 0]), ang)
    half = np.where(bad, CONE_MAX - CONE_SLACK, half)
    t = np.column_stack([np.cos(ang), np.sin(ang)])
    tan_phi = np.tan(np.minimum(half + CONE_SLACK, CONE_MAX))
    speed = np.einsum("mc,mlc->ml", t, D).min(axis=1)
    # the mean speed of each interval with its neighbours (geometric), a cap on w_j
    ms = np.maximum(np.hypot(D[:, :, 0], D[:, :, 1]).mean(axis=1), 1e-12 * scale)
    lg = np.log(np.concatenate([ms[:1], ms, ms[-1:]]))
    around = np.exp((lg[:-2] + lg[1:-1] + lg[2:]) / 3.0)
    w = SPEED_FRACTION * np.where(bad | (speed <= 0), around, np.minimum(around, speed))
    if any(free_ends):
        over = interval_curvature(segs, limit=kappa)[1] > kappa
        _straight_ends(segs, over, free_ends, t, tan_phi, w, ms)
    active = np.ones(m, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    return CurvatureReference(float(kappa), t, tan_phi, w, active)


def _straight_ends(segs, over, free_ends, t, tan_phi, w, speed) -> None:
    """The straight approaches of :func:`reference_from_solution` (in place)."""
    m = segs.shape[0]
    for end, free in zip((0, 1), free_ends):
        if not free or not over.any():
            continue
        idx = np.flatnonzero(over)
        # the run of intervals above the bound nearest the end (gaps of up to END_GAP)
        order = idx if end == 0 else idx[::-1]
        reach = int(order[0])
        if (reach if end == 0 else m - 1 - reach) > END_GAP:
            continue
        for j in order[1:].tolist():
            if abs(j - reach) > END_GAP + 1:
                break
            reach = j
        part = (
            np.arange(0, min(m, reach + 1 + END_RUN))
            if end == 0
            else np.arange(max(0, reach - END_RUN), m)
        )
        a = segs[part[0], 0] if end == 1 else segs[0, 0]
        b = segs[-1, -1] if end == 1 else segs[part[-1], -1]
        chord = b - a
        norm = float(np.hypot(chord[0], chord[1]))
        if norm <= 0:
            continue
        t[part] = chord / norm
        tan_phi[part] = math.tan(CONE_SLACK)
        w[part] = END_SPEED_FRACTION * speed[part]


@dataclass(frozen=True, eq=False)
class CurvatureRows:
    """The rows of :func:`curvature_rows`: ``sum_s coef[r, s] . P[support[r, s]] <= rhs[r]``
    over the ``(n, 2)`` control points (the coefficients of a row sum to zero: the rows do not
    depend on the frame), ``interval[r]`` the interval of row ``r``, ``bound`` the ``K`` they
    impose (1/m)."""

    support: np.ndarray
    coef: np.ndarray
    rhs: np.ndarray
    interval: np.ndarray
    bound: float


def curvature_rows(n: int, d: int, blocks: np.ndarray, ref: CurvatureReference) -> CurvatureRows:
    """The cone and bend rows (module docstring) of the active intervals of ``ref`` for a
    degree-``d`` spline with ``n`` control points, ``blocks`` its Bézier conversion blocks
    (:func:`~polytope_planner.path.bezier_matrix.conversion_blocks`)."""
    m = n - d
    if d < 2:
        raise InvalidParameterError("a curvature bound needs degree >= 2, got %d" % d)
    if ref.intervals != m:
        raise InvalidParameterError(
            "curvature reference of %d intervals for a spline of %d" % (ref.intervals, m)
        )
    K = (1.0 - CURVATURE_SLACK) * ref.kappa
    idx = np.flatnonzero(np.asarray(ref.active, dtype=bool))
    k = idx.size
    t = np.asarray(ref.direction, dtype=float)[idx]
    tan_phi = np.asarray(ref.cone, dtype=float)[idx]
    w = np.asarray(ref.speed, dtype=float)[idx]
    nrm = np.column_stack([-t[:, 1], t[:, 0]])
    # weights of D_l and E_k on the d + 1 control points of interval j: blocks[j, s, i] is
    # the weight of P_{j+s} in its Bezier point i
    WD = d * np.diff(blocks[idx], axis=2)  # (k, d + 1, d)
    WE = (d - 1) * np.diff(WD, axis=2)  # (k, d + 1, d - 1)
    support = idx[:, None] + np.arange(d + 1)[None, :]
    sup, coef, rhs, which = [], [], [], []
    for sgn in (1.0, -1.0):  # cone: sgn n . D_l - tan(phi) t . D_l <= 0
        vec = sgn * nrm - tan_phi[:, None] * t
        c = WD[:, :, :, None] * vec[:, None, None, :]  # (k, d + 1, d, 2)
        coef.append(c.transpose(0, 2, 1, 3).reshape(-1, d + 1, 2))
        sup.append(np.repeat(support, d, axis=0))
        rhs.append(np.zeros(k * d))
        which.append(np.repeat(idx, d))
    cD = -2.0 * K * w[:, None, None, None] * WD[:, :, :, None] * t[:, None, None, :]
    for s1 in (1.0, -1.0):
        for s2 in (1.0, -1.0):
            # bend: s1 n . E_k + s2 tan(phi) t . E_k - 2 K w t . D_l <= -K w^2
            ve = s1 * nrm + s2 * tan_phi[:, None] * t
            cE = WE[:, :, :, None] * ve[:, None, None, :]  # (k, d + 1, d - 1, 2)
            c = cE[:, :, :, None, :] + cD[:, :, None, :, :]  # (k, d + 1, d - 1, d, 2)
            coef.append(c.transpose(0, 2, 3, 1, 4).reshape(-1, d + 1, 2))
            sup.append(np.repeat(support, (d - 1) * d, axis=0))
            rhs.append(np.repeat(-K * w * w, (d - 1) * d))
            which.append(np.repeat(idx, (d - 1) * d))
    return CurvatureRows(
        support=np.concatenate(sup).astype(np.int64),
        coef=np.concatenate(coef),
        rhs=np.concatenate(rhs),
        interval=np.concatenate(which).astype(np.int64),
        bound=K,
    )
