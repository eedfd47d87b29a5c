"""Points of a path along its arc length, with their tangent headings."""

import math
from typing import Tuple

import numpy as np

from .bspline import bernstein_matrix, bezier_derivative_points
from .certificate import sample_intervals

__all__ = ["sample_path"]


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
