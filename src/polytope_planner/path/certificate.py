"""Certificates of planned paths: nothing uncertified is ever returned.

A path (its stacked Bézier points, degree ``d`` and the set each interval is assigned to) is
certified by these checks, all vectorised, after its end points are found equal to the start
and the goal (within 1e-9 m):

1. **containment**: the ``d + 1`` Bézier points of every interval lie in the interval's
   extended polytope ``X_k = S_{k,k+1}`` within ``tol`` (1e-9 m). By the convex hull
   property (paper (19)) the interval then lies in ``X_k``.
2. **union**: dense samples of every interval (evaluated from the Bézier form) lie in
   ``S_k ∪ S_{k+1}`` (``S_k`` and the neighbour ``X_k`` reaches into, ``S_{k-1}`` after the
   corridor's split polytope) within ``union_tol``. This follows from 1. because ``X_k`` lies
   in that union; it is checked anyway, as an independent guard on the geometry.
3. **clearance** (when a grid is given): the same samples, spaced at most half a cell apart,
   have ``grid.clearance >= safety_offset - clearance_tol``: the exact distance to the
   obstacle cell squares. On a polytope map of the exact free space (``free_space: exact``)
   the polytopes keep ``o_p`` itself and ``clearance_tol`` is :data:`CLEARANCE_TOL` (1 mm); on
   a contour map (``free_space: contours``) they keep it up to one cell of rasterisation and
   ``clearance_tol`` is one cell.
4. **headings** (when given): the curve's end tangents, along ``b_1 - b_0`` and
   ``b_nbar - b_{nbar-1}`` (the derivative at the ends), point along the honoured start /
   goal headings within ``heading_tol`` (1e-6 rad), with non-zero legs.
5. **curvature** (when a bound is claimed): the path's maximum curvature, an upper bound
   certified by :func:`interval_curvature` (always computed, reported as
   ``Certificate.max_curvature``), is at most the bound times ``1 + curvature_tol``
   (:data:`CURVATURE_TOL`, 1e-6).

:func:`interval_curvature` bounds ``kappa = |z' x z''| / |z'|^3`` of each Bézier interval
from its control points: ``z' x z''`` (degree ``2 d - 3``) and ``|z'|^2`` (degree
``2 d - 2``) are polynomials whose Bernstein coefficients are exact products of the
hodograph points, so ``kappa <= max |c| / (min s)^(3/2)`` on a piece (``c``, ``s`` their
coefficients, ``min s > 0``); pieces are halved (de Casteljau) until every upper bound is
within ``rtol`` (1e-3) of the largest curvature evaluated at a sample, or a piece stops
(zero speed: the curvature is unbounded there, reported as inf).

:func:`certify_path` raises :class:`~polytope_planner.errors.CertificateError` naming the
failed check and the amount; it returns a :class:`Certificate` with the figures otherwise.
"""

import functools
import math
import threading
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from ..errors import CertificateError
from ..timing import Stopwatch
from .bspline import bernstein_matrix
from .corridor import Corridor, padded_halfspaces

__all__ = [
    "CLEARANCE_TOL",
    "CONTAINMENT_TOL",
    "CURVATURE_TOL",
    "HEADING_TOL",
    "UNION_TOL",
    "Certificate",
    "certify_path",
    "interval_curvature",
    "max_curvature",
    "padded_halfspaces",
    "sample_intervals",
]

#: (m) check 1: a Bézier point may be this far outside its extended polytope
CONTAINMENT_TOL = 1e-9
#: (m) check 2: a curve sample may be this far outside ``S_k ∪ S_{k+1}``
UNION_TOL = 1e-7
#: (m) check 3 on a polytope map of the exact free space: a sample may be this much closer
#: than ``o_p`` to an obstacle cell square
CLEARANCE_TOL = 1e-3
#: (rad) check 4: an end tangent may be this far from its heading
HEADING_TOL = 1e-6
#: check 5: relative excess of the certified curvature over the claimed bound
CURVATURE_TOL = 1e-6
#: relative accuracy of :func:`interval_curvature`'s upper bound of the maximum
CURVATURE_RTOL = 1e-3
#: (1/m) curvature bounds below this are not refined
CURVATURE_ATOL = 1e-6
#: the refinement stops (its bounds stand) beyond this many pieces per interval
MAX_PIECES_PER_INTERVAL = 64
#: the halving of a refinement computes pieces this many depths ahead as long as their
#: number stays at most this (:meth:`_Refinement._expand`)
LOOKAHEAD_PIECES = 256


@dataclass(frozen=True)
class Certificate:
    """Figures of a passed certificate (metres; ``nan`` when a check was not run).

    ``containment_violation``: largest Bézier-point violation of its assigned set;
    ``union_violation``: largest sample distance outside ``S_k ∪ S_{k+1}`` (half-space
    measure); ``endpoint_error``; ``min_clearance`` / ``required_clearance`` (grid only);
    ``samples``: number of curve samples; ``checks``: names of the checks run;
    ``heading_error``: largest end-tangent angle from the honoured headings (rad; nan without
    headings); ``max_curvature``: a certified upper bound of the curvature (1/m, within
    :data:`CURVATURE_RTOL` of the maximum; inf where the curve stops or has corners, i.e.
    degree 1 with a bend); ``curvature_bound``: the bound checked (nan when none was
    claimed).
    """

    containment_violation: float
    union_violation: float
    endpoint_error: float
    min_clearance: float
    required_clearance: float
    samples: int
    checks: Tuple[str, ...]
    time_ms: float
    heading_error: float = math.nan
    max_curvature: float = math.nan
    curvature_bound: float = math.nan


def sample_intervals(segs: np.ndarray, max_spacing: float, min_per_interval: int = 8):
    """Samples of each Bézier interval ``segs`` (``(m, d + 1, 2)``), at most ``max_spacing``
    apart along the control polygon (an upper bound of the arc length).

    Returns ``(points (k, 2), interval (k,), u (k,))``.
    """
    m, dp1, _ = segs.shape
    d = dp1 - 1
    poly_len = np.linalg.norm(np.diff(segs, axis=1), axis=2).sum(axis=1)  # (m,)
    cnt = np.maximum(min_per_interval, np.ceil(poly_len / max_spacing).astype(np.int64) + 1)
    total = int(cnt.sum())
    interval = np.repeat(np.arange(m), cnt)
    first = np.repeat(np.cumsum(cnt) - cnt, cnt)
    u = (np.arange(total) - first) / np.repeat(cnt - 1, cnt)
    Bm = bernstein_matrix(d, u)
    pts = np.einsum("kr,krc->kc", Bm, segs[interval])
    return pts, interval, u


def certify_path(
    bezier_points: np.ndarray,
    degree: int,
    corridor: Corridor,
    slots: np.ndarray,
    start,
    goal,
    grid=None,
    safety_offset: Optional[float] = None,
    tol: float = CONTAINMENT_TOL,
    union_tol: float = UNION_TOL,
    start_heading: Optional[float] = None,
    goal_heading: Optional[float] = None,
    heading_tol: float = HEADING_TOL,
    max_curvature: Optional[float] = None,
    curvature_tol: float = CURVATURE_TOL,
    clearance_tol: Optional[float] = None,
    sample_clearances: bool = True,
) -> Tuple[Certificate, np.ndarray]:
    """Certify a path or raise :class:`CertificateError`.

    Parameters
    ----------
    bezier_points : ``(m d + 1, 2)`` stacked Bézier points of the path.
    degree : ``d``.
    corridor : the sequence's geometry.
    slots : ``(m,)``: the sequence position whose extended polytope holds each interval.
    start, goal : the path's required end points.
    grid : the occupancy grid (its ``clearance`` and ``resolution``); None skips check 3.
    safety_offset : ``o_p`` (m) the clearance must reach, less ``clearance_tol``; None or
        inf: the clearance is measured only.
    clearance_tol : (m) check 3's tolerance: :data:`CLEARANCE_TOL` for a polytope map of the
        exact free space; None: one cell (a contour map).
    tol, union_tol, heading_tol : tolerances of checks 1, 2 and 4.
    start_heading, goal_heading : (rad) headings the path claims to honour; None skips them.
    max_curvature : (1/m) a curvature bound the path claims to meet (check 5); None or inf
        skips the check (the curvature is computed anyway).
    curvature_tol : relative tolerance of check 5.
    sample_clearances : False: check 3 needs only the samples' least clearance, which a grid
        with ``min_clearance`` (:meth:`~polytope_planner.maps.gridmap.GridMap.min_clearance`)
        gives at a fraction of the cost, the same value and the same decision; the
        clearances returned are then empty.

    Returns
    -------
    ``(Certificate, clearance of each sample)`` (the clearances are empty without grid or
    with ``sample_clearances=False``).
    """
    watch = Stopwatch()
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    slots = np.asarray(slots, dtype=np.int64)
    m = slots.size
    if Pb.shape != (m * d + 1, 2) or not np.all(np.isfinite(Pb)):
        raise CertificateError(
            "malformed path: %s Bezier points for %d intervals of degree %d (or non-finite)"
            % (Pb.shape, m, d)
        )
    checks = ["endpoints", "containment", "union"]
    idx = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]
    segs = Pb[idx]  # (m, d + 1, 2)
    end_err = _check_endpoints(Pb, start, goal)
    heading_err = _check_headings(Pb, start_heading, goal_heading, heading_tol)
    if not math.isnan(heading_err):
        checks.append("headings")
    cont = _check_containment(segs, corridor, slots, tol)
    kappa, bound = _check_curvature(segs, max_curvature, curvature_tol)
    if not math.isnan(bound):
        checks.append("curvature")
    res = float(getattr(grid, "resolution", 0.0) or 0.0) if grid is not None else 0.0
    spacing = 0.5 * res if res > 0 else max(1e-3, 0.01 * float(np.ptp(Pb, axis=0).max() + 1e-9))
    pts, interval, _ = sample_intervals(segs, spacing)
    union = _check_union(pts, interval, corridor, slots, union_tol)
    min_clear = required = math.nan
    clear = np.zeros(0)
    if grid is not None:
        checks.append("clearance")
        tol3 = res if clearance_tol is None else float(clearance_tol)
        clear, min_clear, required = _check_clearance(
            pts, grid, tol3, safety_offset, sample_clearances
        )
    cert = Certificate(
        containment_violation=cont,
        union_violation=union,
        endpoint_error=end_err,
        min_clearance=min_clear,
        required_clearance=required,
        samples=int(pts.shape[0]),
        checks=tuple(checks),
        time_ms=watch.elapsed(),
        heading_error=heading_err,
        max_curvature=kappa,
        curvature_bound=bound,
    )
    return cert, clear


def _check_curvature(segs: np.ndarray, bound, curvature_tol: float) -> Tuple[float, float]:
    """5. ``(certified maximum curvature, the bound checked or nan)``."""
    limit = math.nan if bound is None or not math.isfinite(float(bound)) else float(bound)
    kappa = float(interval_curvature(segs)[1].max())
    if not math.isnan(limit) and not kappa <= limit * (1.0 + curvature_tol):
        raise CertificateError(
            "curvature up to %.6g 1/m above the bound %.6g 1/m; tolerance %.1g relative"
            % (kappa, limit, curvature_tol)
        )
    return kappa, limit


# --------------------------------------------------------------------------- curvature
@functools.lru_cache(maxsize=None)
def _product_weights(p: int, r: int) -> np.ndarray:
    """``W[j, i, k]``: ``B^p_i B^r_k = W[i + k, i, k] B^(p+r)_(i+k)`` (Bernstein products)."""
    W = np.zeros((p + r + 1, p + 1, r + 1))
    for i in range(p + 1):
        for k in range(r + 1):
            W[i + k, i, k] = math.comb(p, i) * math.comb(r, k) / math.comb(p + r, i + k)
    return W


@functools.lru_cache(maxsize=None)
def _product_matrix(p: int, r: int) -> np.ndarray:
    """:func:`_product_weights` as a ``((p + 1) (r + 1), p + r + 1)`` matrix: a product of the
    two Bernstein bases, flattened ``(i, k)``, times it gives its Bernstein coefficients."""
    W = _product_weights(p, r)
    out = np.ascontiguousarray(W.reshape(W.shape[0], -1).T)
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=None)
def _samples_matrix(d: int, samples: int) -> np.ndarray:
    """``(samples, d + 1)`` Bernstein polynomials of degree ``d`` at ``samples`` parameters
    evenly spaced on [0, 1] (read-only)."""
    out = bernstein_matrix(d, np.linspace(0.0, 1.0, samples))
    out.flags.writeable = False
    return out


def _piece_bounds(pieces: np.ndarray, samples: int) -> Tuple[np.ndarray, np.ndarray]:
    """``(curvature at samples parameters evenly spaced on [0, 1], upper bound)`` of each
    Bézier piece ``(N, d + 1, 2)``, ``d >= 2``.

    Matrix products on the flattened coefficient products (an ``einsum`` per product was
    two thirds of the time on the few-piece arrays of a path's refinement levels)."""
    n, dp1 = pieces.shape[0], pieces.shape[1]
    d = dp1 - 1
    D = d * np.diff(pieces, axis=1)  # (N, d, 2)
    E = (d - 1) * np.diff(D, axis=1)  # (N, d - 1, 2)
    Dx, Dy, Ex, Ey = D[:, :, 0], D[:, :, 1], E[:, :, 0], E[:, :, 1]
    cross = Dx[:, :, None] * Ey[:, None, :] - Dy[:, :, None] * Ex[:, None, :]
    dots = Dx[:, :, None] * Dx[:, None, :] + Dy[:, :, None] * Dy[:, None, :]
    c = cross.reshape(n, -1).dot(_product_matrix(d - 1, d - 2))
    s = dots.reshape(n, -1).dot(_product_matrix(d - 1, d - 1))
    smin = s.min(axis=1)
    B1 = _samples_matrix(d - 1, samples).T  # (d, k)
    B2 = _samples_matrix(d - 2, samples).T  # (d - 1, k)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ub = np.where(smin > 0, np.abs(c).max(axis=1) / np.maximum(smin, 1e-300) ** 1.5, np.inf)
        v1x, v1y = Dx.dot(B1), Dy.dot(B1)  # (N, k)
        v2x, v2y = Ex.dot(B2), Ey.dot(B2)
        sp = np.hypot(v1x, v1y)
        cr = np.abs(v1x * v2y - v1y * v2x)
        at = np.where(sp > 0, cr / np.maximum(sp, 1e-300) ** 3, np.where(cr > 0, np.inf, 0.0))
    return at, ub


def _halves(pieces: np.ndarray) -> np.ndarray:
    """The two halves (de Casteljau at 1/2) of each piece: ``(2 N, d + 1, 2)``, left, right
    alternating (written in place of one output array: the same averages in the same
    order as a stack of the de Casteljau columns)."""
    n, dp1, dim = pieces.shape
    d = dp1 - 1
    out = np.empty((n, 2, dp1, dim))
    out[:, 0, 0] = pieces[:, 0]
    out[:, 1, d] = pieces[:, d]
    cur = pieces
    for i in range(1, dp1):
        cur = 0.5 * (cur[:, 1:] + cur[:, :-1])
        out[:, 0, i] = cur[:, 0]
        out[:, 1, d - i] = cur[:, -1]
    return out.reshape(2 * n, dp1, dim)


def interval_curvature(
    segs: np.ndarray,
    rtol: float = CURVATURE_RTOL,
    max_depth: int = 40,
    limit: Optional[float] = None,
) -> Tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` bounds (1/m) of the maximum curvature of each Bézier interval
    ``segs`` (``(m, d + 1, 2)``): ``lower`` is attained (the largest curvature at a sample),
    ``upper`` is certified (see the module docstring); every upper bound is at most
    ``(1 + rtol)`` times the largest lower bound of all intervals, or is that interval's own
    bound within ``rtol`` (unless the refinement reaches :data:`MAX_PIECES_PER_INTERVAL`
    pieces per interval or ``max_depth`` halvings: its bounds then stand, still certified; a
    piece that is a point, where the curve stops, is inf). Degree 1 (straight pieces) gives
    0; the corners between them are not intervals (see :func:`max_curvature`). With a
    ``limit`` (1/m) every interval's upper bound is also refined until it is at most the
    limit or within ``rtol`` of its own maximum (which intervals exceed it).

    >>> import numpy as np
    >>> t = np.linspace(0, np.pi / 2, 4)  # a cubic close to a quarter circle of radius 2
    >>> seg = 2 * np.array([[[1, 0], [1, 0.5523], [0.5523, 1], [0, 1]]])
    >>> lo, hi = interval_curvature(seg)
    >>> bool(0.49 < lo[0] <= hi[0] <= lo[0] * 1.001 < 0.52)
    True
    """
    segs = np.asarray(segs, dtype=float)
    m, dp1 = segs.shape[0], segs.shape[1]
    if dp1 < 3:
        z = np.zeros(m)
        return z, z.copy()
    tree = _refinement(segs)
    level = tree.levels[0]
    pos, owner = np.arange(m), np.arange(m)
    pub = level.bound
    lower = level.attained.copy()
    upper = np.zeros(m)
    for depth in range(max_depth):
        # a piece is settled when its bound cannot raise the maximum by more than rtol, or is
        # within rtol of its own interval's maximum (or negligible, or a point: a stop)
        top = float(lower.max())
        if limit is not None:
            top = min(top, float(limit))
        open_ = (pub > (1.0 + rtol) * top) & (pub > (1.0 + rtol) * lower[owner])
        open_ &= level.live[pos]
        np.maximum.at(upper, owner[~open_], pub[~open_])
        count = int(np.count_nonzero(open_))
        if count == 0 or count > MAX_PIECES_PER_INTERVAL * m + 256:
            np.maximum.at(upper, owner[open_], pub[open_])
            pos = pos[:0]
            break
        owner = np.repeat(owner[open_], 2)
        pos = tree.children(depth, pos[open_], max_depth)
        level = tree.levels[depth + 1]
        pub = level.bound[pos]
        np.maximum.at(lower, owner, level.attained[pos])
    if pos.size:  # the depth ran out (a stop: zero speed)
        np.maximum.at(upper, owner, pub)
    return lower, np.maximum(upper, lower)


class _Level:
    """The pieces of one depth of a :class:`_Refinement`, in the order they were made:
    ``pieces`` ``(N, d + 1, 2)``, ``attained`` the largest curvature at their samples,
    ``bound`` their upper bounds, ``live`` whether a bound may be refined (above
    :data:`CURVATURE_ATOL`, and the piece not a point: a stop), ``child`` the position of
    each piece's left half in the next depth (its right half follows; -1: not halved)."""

    __slots__ = ("pieces", "attained", "bound", "live", "child")

    def __init__(self, pieces, attained, bound, live):
        self.pieces, self.attained, self.bound, self.live = pieces, attained, bound, live
        self.child = np.full(pieces.shape[0], -1, dtype=np.int64)

    def append(self, pieces, attained, bound, live) -> int:
        """Add pieces at the end; the position of the first."""
        first = self.pieces.shape[0]
        self.pieces = np.concatenate([self.pieces, pieces])
        self.attained = np.concatenate([self.attained, attained])
        self.bound = np.concatenate([self.bound, bound])
        self.live = np.concatenate([self.live, live])
        self.child = np.concatenate([self.child, np.full(pieces.shape[0], -1, dtype=np.int64)])
        return first


class _Refinement:
    """The pieces of the intervals ``segs`` that :func:`interval_curvature` has halved so far
    and their bounds, per depth (:class:`_Level`): the repairs ask for the same path's
    intervals with several limits (the certificate, then the intervals above a bound, then
    the reference of the rows), and each call refines a few pieces more than the last. A
    piece and its bounds are computed once, from its parent, as without the record; a
    refinement walks the record by the positions of the pieces (``child``), with no search.
    """

    def __init__(self, segs: np.ndarray):
        self.key = (segs.shape, segs.tobytes())
        segs = np.frombuffer(self.key[1], dtype=float).reshape(self.key[0])
        # an interval that is a point stops: pieces of a size below 1e-12 of the largest
        size = np.abs(segs - segs[:, :1]).max(axis=(1, 2))
        self.tiny = 1e-12 * max(float(size.max()), 1e-300)
        at, pub = _piece_bounds(segs, 9)
        self.levels = {0: _Level(segs, at.max(axis=1), pub, self._live(segs, pub))}

    def _live(self, pieces: np.ndarray, pub: np.ndarray) -> np.ndarray:
        """Whether the bounds ``pub`` of ``pieces`` may be refined."""
        size = np.abs(pieces - pieces[:, :1]).max(axis=(1, 2))
        return (pub > CURVATURE_ATOL) & (size > self.tiny)

    def children(self, depth: int, parents: np.ndarray, max_depth: int) -> np.ndarray:
        """The positions in depth ``depth + 1`` of the halves of the pieces at the positions
        ``parents`` of depth ``depth``, left and right alternating.

        The halves not yet recorded are computed with their descendants a few depths ahead
        (:meth:`_expand`, at most to depth ``max_depth``): the refinement of a path halves a
        handful of pieces per depth, a dozen depths deep, and one batch of several depths
        costs about what one depth did (the same pieces, from the same averages, and the
        same bounds as depth by depth; 0.6 instead of 1.0 ms per call on the certificates of
        the benchmark's paths)."""
        level = self.levels[depth]
        first = level.child[parents]
        new = first < 0
        if new.any():
            self._expand(depth, parents[new], max_depth)
            first = level.child[parents]
        out = np.empty(2 * first.size, dtype=np.int64)
        out[0::2] = first
        out[1::2] = first + 1
        return out

    def _expand(self, depth: int, parents: np.ndarray, max_depth: int) -> None:
        """Record the halves of the pieces ``parents`` of depth ``depth`` (none halved yet)
        and their descendants down to :data:`LOOKAHEAD_PIECES` pieces or to depth
        ``max_depth`` (at least one depth): the pieces by repeated halving, their bounds in
        one :func:`_piece_bounds` call (a piece's numbers do not depend on the depths
        batched with it, up to the last bit of a matrix product, which BLAS may round by the
        rows around it: as for the batches of varying size the record always merged)."""
        n = parents.size
        levels = 1
        while depth + levels < max_depth and n * 2 ** (levels + 2) - 2 * n <= LOOKAHEAD_PIECES:
            levels += 1
        chain = [_halves(self.levels[depth].pieces[parents])]
        for _ in range(levels - 1):
            chain.append(_halves(chain[-1]))
        every = np.concatenate(chain) if levels > 1 else chain[0]
        at, pub = _piece_bounds(every, 3)
        at = at.max(axis=1)
        live = self._live(every, pub)
        above, rows, start = self.levels[depth], parents, 0
        for k, pieces in enumerate(chain):
            stop = start + pieces.shape[0]
            part = (pieces, at[start:stop], pub[start:stop], live[start:stop])
            level = self.levels.get(depth + 1 + k)
            if level is None:
                level = self.levels[depth + 1 + k] = _Level(*part)
                first = 0
            else:
                first = level.append(*part)
            # the pieces of this depth are the halves of ``rows`` above, in their order
            above.child[rows] = first + 2 * np.arange(rows.size)
            above, rows, start = level, first + np.arange(pieces.shape[0]), stop


#: the refinement of the last intervals :func:`interval_curvature` was given, per thread
_LAST_REFINEMENT = threading.local()


def _refinement(segs: np.ndarray) -> _Refinement:
    """The :class:`_Refinement` of ``segs``: the last one of this thread when it was of the
    same intervals (bit for bit), else a new one (which then becomes the last)."""
    last = getattr(_LAST_REFINEMENT, "tree", None)
    if last is not None and last.key[0] == segs.shape and last.key[1] == segs.tobytes():
        return last
    tree = _Refinement(np.ascontiguousarray(segs))
    _LAST_REFINEMENT.tree = tree
    return tree


def max_curvature(bezier_points: np.ndarray, degree: int) -> float:
    """A certified upper bound (1/m) of the curvature of a stacked piecewise-Bézier curve
    (:func:`interval_curvature`); degree 1: 0 when straight, inf at a corner."""
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    if d == 1:
        v = np.diff(Pb, axis=0)
        cross = v[:-1, 0] * v[1:, 1] - v[:-1, 1] * v[1:, 0]
        dot = np.einsum("ic,ic->i", v[:-1], v[1:])
        scale = np.hypot(v[:-1, 0], v[:-1, 1]) * np.hypot(v[1:, 0], v[1:, 1])
        bent = (np.abs(cross) > 1e-12 * scale) | (dot <= 0)
        return math.inf if bent.any() else 0.0
    return float(interval_curvature(segs)[1].max())


def _check_endpoints(Pb: np.ndarray, start, goal) -> float:
    """The end points' distance (m) to the start and the goal, at most 1e-9 m."""
    end_err = max(
        float(np.linalg.norm(Pb[0] - np.asarray(start, dtype=float))),
        float(np.linalg.norm(Pb[-1] - np.asarray(goal, dtype=float))),
    )
    if end_err > 1e-9:
        raise CertificateError("path end points are %.3g m from the start/goal" % end_err)
    return end_err


def _check_headings(Pb: np.ndarray, start_heading, goal_heading, heading_tol: float) -> float:
    """4. The largest end-tangent angle (rad) from the given headings (nan without any)."""
    heading_err = math.nan
    for name, h, v in (
        ("start", start_heading, Pb[1] - Pb[0]),
        ("goal", goal_heading, Pb[-1] - Pb[-2]),
    ):
        if h is None:
            continue
        if math.isnan(heading_err):
            heading_err = 0.0
        leg = float(np.hypot(v[0], v[1]))
        err = abs(math.remainder(math.atan2(v[1], v[0]) - float(h), 2.0 * math.pi))
        if not (leg > 0.0 and err <= heading_tol):
            raise CertificateError(
                "%s tangent is %.3g rad from the %s heading %.6g rad (leg %.3g m); tolerance "
                "%.1g rad" % (name, err, name, float(h), leg, heading_tol)
            )
        heading_err = max(heading_err, err)
    return heading_err


def _check_containment(segs: np.ndarray, corridor: Corridor, slots: np.ndarray, tol) -> float:
    """1. The largest violation (m) of a Bézier point of its assigned extended polytope."""
    XA, Xb = corridor.extended_halfspaces
    viol = np.einsum("jpc,jrc->jpr", segs, XA[slots]) - Xb[slots][:, None, :]
    per_interval = viol.max(axis=(1, 2))
    cont = float(per_interval.max())
    if cont > tol:
        j = int(np.argmax(per_interval))
        raise CertificateError(
            "interval %d: Bezier point %.3g m outside its extended polytope (slot %d, "
            "polytope %d); tolerance %.1g m"
            % (j, cont, slots[j], corridor.polytope_ids[slots[j]], tol)
        )
    return cont


def _check_union(pts, interval, corridor: Corridor, slots: np.ndarray, union_tol) -> float:
    """2. The largest distance (m, half-space measure) of a sample outside ``S_k ∪ S_{k+1}``.

    The distance of a sample is ``min(v1, v2)``, its violations of the two polytopes, at most
    ``v1``: after ``v1`` of every sample, ``v2`` of the 16 samples of largest ``v1`` gives a
    first maximum, and only the samples whose ``v1`` exceeds it can raise it (the same
    maximum as over all samples)."""
    SA, Sb = corridor.polytope_halfspaces
    q = corridor.q
    k1 = slots[interval]
    # the neighbour each X_k reaches into (corridor module docstring)
    k2 = np.array([corridor.neighbour(k) for k in range(q)], dtype=np.int64)[k1]
    v1 = (np.einsum("kc,krc->kr", pts, SA[k1]) - Sb[k1]).max(axis=1)
    first = np.argpartition(-v1, min(16, v1.size) - 1)[:16]

    def within(ids):
        kk = k2[ids]
        v2 = (np.einsum("kc,krc->kr", pts[ids], SA[kk]) - Sb[kk]).max(axis=1)
        return np.minimum(v1[ids], v2)

    union = float(within(first).max())
    more = np.flatnonzero(v1 > union)
    if more.size:
        union = max(union, float(within(more).max()))
    if union > union_tol:
        vu = within(np.arange(v1.size))
        i = int(np.argmax(vu))
        raise CertificateError(
            "curve sample %s (interval %d) is %.3g m outside polytopes %d and %d"
            % (
                pts[i],
                interval[i],
                union,
                corridor.polytope_ids[k1[i]],
                corridor.polytope_ids[k2[i]],
            )
        )
    return union


def _check_clearance(pts, grid, tol: float, safety_offset, per_sample: bool = True):
    """3. ``(clearance of each sample, its minimum, the required clearance or nan)``; without
    ``per_sample`` the clearances are empty and the minimum comes from ``grid.min_clearance``
    when the grid has it (the same value)."""
    least = None if per_sample else getattr(grid, "min_clearance", None)
    if least is None:
        clear = np.asarray(grid.clearance(pts), dtype=float)
        min_clear, i = float(clear.min()), int(np.argmin(clear))
    else:
        clear = np.zeros(0)
        min_clear, i = least(pts)
        min_clear = float(min_clear)
    required = math.nan
    if safety_offset is not None and math.isfinite(float(safety_offset)):
        required = float(safety_offset) - tol
        if min_clear < required - 1e-9:
            raise CertificateError(
                "curve sample %s has clearance %.4f m < safety offset %.4f m - tolerance "
                "%.4f m" % (pts[i], min_clear, float(safety_offset), tol)
            )
    return clear, min_clear, required
