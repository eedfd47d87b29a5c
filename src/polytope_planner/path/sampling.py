"""Points of a path along its arc length, with their tangent headings, and the path's sharpest
turn (:func:`max_heading_change`)."""

import math
from typing import Tuple

import numpy as np

from .bspline import bernstein_matrix, bezier_derivative_points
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
    dq = bezier_derivative_points(Pb, d)  # (m, d, 2)
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, uu), dq[j])
    speed = np.linalg.norm(vel, axis=1)
    chord = np.gradient(pts, axis=0) if pts.shape[0] > 1 else vel
    scale = max(1e-12, float(np.median(speed)) if speed.size else 1.0)
    use = np.where((speed > 1e-9 * scale)[:, None], vel, chord)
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

    >>> seg = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # degree 1: a right angle
    >>> round(math.degrees(max_heading_change(seg, 1)), 6)
    90.0
    """
    d = int(degree)
    Pb = np.asarray(bezier_points, dtype=float)
    m = (Pb.shape[0] - 1) // d
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    pts, interval, u = sample_intervals(segs, float(window) / 32.0, min_per_interval=4)
    dq = d * np.diff(segs, axis=1)
    vel = np.einsum("kr,krc->kc", bernstein_matrix(d - 1, u), dq[interval])
    speed = np.hypot(vel[:, 0], vel[:, 1])
    if pts.shape[0] > 1:
        chord = np.gradient(pts, axis=0)
        tiny = speed <= 1e-12 * max(float(speed.max()), 1e-300)
        vel = np.where(tiny[:, None], chord, vel)
    psi = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    return _window_range(psi, s, float(window))


def _window_range(values: np.ndarray, s: np.ndarray, window: float) -> float:
    """``max_i (max - min)`` of ``values`` over the samples with ``s`` in ``[s_i, s_i +
    window]`` (sparse tables of maxima and minima; ``s`` non-decreasing)."""
    N = values.size
    if N < 2:
        return 0.0
    i = np.arange(N)
    j = np.searchsorted(s, s + window, side="right") - 1
    longest = int((j - i).max()) + 1
    hi = [values]
    lo = [values]
    k = 1
    while 2 * k <= min(N, longest):  # only the levels a window needs
        hi.append(np.maximum(hi[-1][:-k], hi[-1][k:]))
        lo.append(np.minimum(lo[-1][:-k], lo[-1][k:]))
        k *= 2
    length = j - i + 1
    lev = np.floor(np.log2(length)).astype(np.int64)
    best = 0.0
    for e in np.unique(lev).tolist():
        sel = lev == e
        a, b = i[sel], j[sel] - (1 << e) + 1
        top = np.maximum(hi[e][a], hi[e][b])
        bot = np.minimum(lo[e][a], lo[e][b])
        best = max(best, float((top - bot).max()))
    return best
