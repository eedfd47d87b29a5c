"""Points of a path along its arc length, with their tangent headings, and the path's sharpest
turn (:func:`max_heading_change`)."""

import math
from typing import Tuple

import numpy as np

from .bspline import bernstein_matrix
from .certificate import sample_intervals

__all__ = ["HEADING_CHANGE_WINDOW", "max_heading_change", "sample_path"]

#: (m) arc length over which :func:`max_heading_change` measures the turn
HEADING_CHANGE_WINDOW = 0.05


def sample_path(
    bezier_points: np.ndarray, degree: int, spacing: float
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points along the curve at (nearly) equal arc-length steps, never more than ``spacing``
    metres apart (chord), with tangent headings.

    Returns ``(points (k, 2), yaw (k,), t (k,))``; the first and last points are the curve's
    end points. Headings come from the derivative; where it vanishes (coincident control
    points) the chord direction between neighbouring points is used.
    """
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    idx = np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]
    segs = Pb[idx]
    # dense arc-length table, a quarter of the spacing apart per interval (chords converge
    # to the arc length)
    dense, interval, u = sample_intervals(segs, 0.25 * spacing)
    tt = (interval + u) / m
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    L = s[-1]
    # equal arc-length steps a little below ``spacing`` (the table is not exact)
    k = max(2, int(math.ceil(L / (0.99 * spacing))) + 1)
    targets = np.linspace(0.0, L, k)
    t = np.interp(targets, s, tt)
    t[0], t[-1] = 0.0, 1.0

    def at(tv):
        j = np.clip(np.floor(tv * m).astype(np.int64), 0, m - 1)
        return np.einsum("kr,krc->kc", bernstein_matrix(d, tv * m - j), segs[j])

    pts = at(t)
    # the table is not exact where the speed varies fast: bisect any gap above ``spacing``
    for _ in range(20):
        bad = np.flatnonzero(np.linalg.norm(np.diff(pts, axis=0), axis=1) > spacing)
        if bad.size == 0:
            break
        t = np.sort(np.concatenate([t, 0.5 * (t[bad] + t[bad + 1])]))
        pts = at(t)
    pts[0], pts[-1] = Pb[0], Pb[-1]
    j = np.clip(np.floor(t * m).astype(np.int64), 0, m - 1)
    uu = t * m - j
    dq = d * m * np.diff(segs, axis=1)  # (m, d, 2): bezier_derivative_points
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, uu), dq[j])
    speed = np.linalg.norm(vel, axis=1)
    scale = max(1e-12, float(np.median(speed)) if speed.size else 1.0)
    moving = speed > 1e-9 * scale
    use = vel
    if not moving.all():  # the chord where the curve stops
        chord = np.gradient(pts, axis=0) if pts.shape[0] > 1 else vel
        use = np.where(moving[:, None], vel, chord)
    yaw = np.arctan2(use[:, 1], use[:, 0])
    return pts, yaw, t


def max_heading_change(
    bezier_points: np.ndarray, degree: int, window: float = HEADING_CHANGE_WINDOW
) -> float:
    """The largest change of the tangent heading (rad) within any ``window`` metres of arc
    length: ``max |psi(s1) - psi(s2)|`` over ``|s1 - s2| <= window``, ``psi`` continuous.

    A curve of curvature at most ``kappa`` turns by at most ``kappa * window``; a cusp (the
    curve stops and reverses) counts as pi, a corner of a degree-1 path as its angle. The
    tangent comes from the derivative at samples at most ``window / 32`` apart (the chord
    where the derivative vanishes).

    Only the intervals near a turn are sampled (:func:`_turn_bounds`): where the windows
    that start in an interval cannot turn more than a window elsewhere does, they are
    skipped (the same maximum, to the round-off of the headings' unwrapping; about a tenth
    of the intervals of the long paths on movingai_room_32room_000 are sampled).

    >>> seg = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # degree 1: a right angle
    >>> round(math.degrees(max_heading_change(seg, 1)), 6)
    90.0
    """
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    window = float(window)
    if d < 2 or m < 2:
        return _heading_range(segs, window, None)
    dq = d * np.diff(segs, axis=1)
    # a sample's speed is at most the largest hodograph point's norm: no speed above
    # 1e-12 of that is "stopped" (the chord would replace its derivative)
    fast = 1e-12 * max(float(np.hypot(dq[..., 0], dq[..., 1]).max()), 1e-300)
    bound, reach = _turn_bounds(segs, dq, window, fast)
    if not np.isfinite(bound).all() and np.isinf(bound).sum() > m // 2:
        return _heading_range(segs, window, None)
    # a lower bound first: the windows from the interval of the largest bound
    top = int(np.argmax(bound))
    cover = np.zeros(m, dtype=bool)
    cover[top : reach[top] + 1] = True
    lb = _heading_range(segs, window, fast, cover)
    if lb is None:  # a stopped sample: every sample, as it decides the chords
        return _heading_range(segs, window, None)
    # then every window that may turn more: the intervals it can reach
    hot = np.flatnonzero(bound > lb - 1e-9)
    mark = np.zeros(m + 1, dtype=np.int64)
    np.add.at(mark, hot, 1)
    np.add.at(mark, reach[hot] + 1, -1)
    cover = np.cumsum(mark[:-1]) > 0
    got = _heading_range(segs, window, fast, cover)
    if got is None:
        return _heading_range(segs, window, None)
    return max(lb, got)


def _turn_bounds(segs: np.ndarray, dq: np.ndarray, window: float, fast: float):
    """``(bound, reach)`` per interval: ``reach[j]`` the last interval a window starting in
    interval ``j`` can reach, ``bound[j]`` an upper bound of the heading change over such a
    window (inf where none is known).

    Over an interval whose hodograph points ``dq[j]`` lie in an open half-plane, more than
    ``fast`` into it, the tangent heading stays in their angular sector, whatever the
    samples; the sectors of the intervals a window reaches, and the heading jumps at their
    joins, bound its change. A window starting in ``j`` reaches interval ``k`` only if the
    chords of the intervals between are shorter than the window in all (a sample spacing
    is at least its chord)."""
    m = segs.shape[0]
    mean = dq.sum(axis=1)
    norm = np.hypot(mean[:, 0], mean[:, 1])
    t = mean / np.maximum(norm, 1e-300)[:, None]
    along = t[:, None, 0] * dq[:, :, 0] + t[:, None, 1] * dq[:, :, 1]
    across = t[:, None, 0] * dq[:, :, 1] - t[:, None, 1] * dq[:, :, 0]
    rel = np.arctan2(across, along)
    width = rel.max(axis=1) - rel.min(axis=1)
    ok = (norm > 0) & (along.min(axis=1) > fast)
    # the joins: the heading from the end of interval j to the start of j + 1
    a, b = dq[:-1, -1], dq[1:, 0]
    jump = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], (a * b).sum(axis=1)))
    width[:-1] += jump
    ok[:-1] &= (a * b).sum(axis=1) > 0
    width = np.where(ok, width + 1e-12, np.inf)
    chord = segs[:, -1] - segs[:, 0]
    C = np.cumsum(np.hypot(chord[:, 0], chord[:, 1]))
    reach = np.searchsorted(C, C + window * (1.0 + 1e-9) + 1e-12, side="right")
    reach = np.minimum(reach, m - 1)
    finite = np.concatenate([[0.0], np.cumsum(np.where(ok, width, 0.0))])
    unknown = np.concatenate([[0], np.cumsum(~ok)])
    j = np.arange(m)
    bound = finite[reach + 1] - finite[j]
    bound[unknown[reach + 1] > unknown[j]] = np.inf
    return bound, reach


def _heading_range(segs: np.ndarray, window: float, fast, cover=None):
    """The largest heading change within ``window`` over the samples of the intervals
    ``cover`` (all when None); runs of covered intervals apart are apart by more than a
    window. With ``fast`` (see :func:`max_heading_change`), None if a sample is slower
    (stopped: the chords of all samples decide); without it the chord replaces the
    derivative where the speed is at most 1e-12 of the fastest sample's."""
    d = segs.shape[1] - 1
    idx = np.arange(segs.shape[0]) if cover is None else np.flatnonzero(cover)
    part = segs[idx]
    pts, interval, u = sample_intervals(part, window / 32.0, min_per_interval=4)
    dq = d * np.diff(part, axis=1)
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, u), dq[interval])
    speed = np.hypot(vel[:, 0], vel[:, 1])
    if fast is not None:
        if pts.shape[0] > 1 and bool((speed <= fast).any()):
            return None
    elif pts.shape[0] > 1:
        chord = np.gradient(pts, axis=0)
        tiny = speed <= 1e-12 * max(float(speed.max()), 1e-300)
        vel = np.where(tiny[:, None], chord, vel)
    psi = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    step = np.hypot(*np.diff(pts, axis=0).T)
    if cover is not None:  # no window across a gap between runs
        owner = idx[interval]
        step = np.where(np.diff(owner) > 1, 2.0 * window + 1.0, step)
    s = np.concatenate([[0.0], np.cumsum(step)])
    return _window_range(psi, s, window)


def _window_range(values: np.ndarray, s: np.ndarray, window: float) -> float:
    """``max_i (max - min)`` of ``values`` over the samples with ``s`` in ``[s_i, s_i +
    window]`` (``s`` non-decreasing).

    A window's range is at least the difference of its end values and at most the total
    variation ``sum |values[k + 1] - values[k]|`` over it (equal where the values are
    monotone, as along most of a path). So the largest end difference ``lb`` is a lower bound
    of the result, and only the windows whose total variation exceeds ``lb`` (less the
    round-off of the prefix sums) can beat it: their maxima and minima are reduced exactly.
    The result is the same number as a maximum over every window (the maxima and minima of
    the same values)."""
    N = values.size
    if N < 2:
        return 0.0
    i = np.arange(N)
    j = np.searchsorted(s, s + window, side="right") - 1
    lb = float(np.abs(values[j] - values[i]).max())
    cum = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(values)))])
    # a bound of the prefix sums' round-off (each of the N terms adds at most eps * cum[-1])
    slack = 4.0 * np.finfo(float).eps * N * max(float(cum[-1]), 1e-300)
    cand = np.flatnonzero(cum[j] - cum[i] > lb - slack)
    cand = cand[j[cand] > cand]
    if cand.size == 0:
        return lb
    # reduceat over (start, end + 1) pairs: the even results are the windows' extrema
    ext = np.concatenate([values, values[-1:]])
    at = np.empty(2 * cand.size, dtype=np.int64)
    at[0::2], at[1::2] = cand, j[cand] + 1
    top = np.maximum.reduceat(ext, at)[0::2]
    bot = np.minimum.reduceat(ext, at)[0::2]
    return max(lb, float((top - bot).max()))
