"""Clearance of points against an occupancy grid's obstacle cells, computed independently of
the package's geometry (distance transform as a lower bound, brute force over the obstacle
cell squares where that bound is not conclusive). Used by the tests and the map benchmark.
"""

import math

import cv2
import numpy as np

__all__ = ["min_clearance_cells", "obstacle_mask", "sample_points", "to_cells"]


def obstacle_mask(grid, unknown_as_obstacle=True):
    if unknown_as_obstacle:
        return grid.occupied | grid.unknown
    return grid.occupied & ~grid.unknown


def to_cells(grid, xy):
    """World -> cell units, written out independently of GridMap."""
    c, s = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    p = np.asarray(xy, dtype=float).reshape(-1, 2) - np.asarray(grid.origin[:2])
    x = (c * p[:, 0] + s * p[:, 1]) / grid.resolution
    y = (-s * p[:, 0] + c * p[:, 1]) / grid.resolution
    return np.column_stack([x, y])


def sample_points(pmap, step):
    """Points on every edge (spacing <= step, vertices included) and inside every polytope."""
    out = []
    for p in pmap.polytopes:
        v = p.vertices
        w = np.roll(v, -1, axis=0)
        for a, b in zip(v, w):
            n = max(2, int(math.ceil(np.linalg.norm(b - a) / step)) + 1)
            t = np.linspace(0.0, 1.0, n)[:, None]
            out.append(a + (b - a) * t)
        c = v.mean(axis=0)
        out.append(c[None])
        out.append(0.5 * (v + c))
    return np.vstack(out) if out else np.zeros((0, 2))


def min_clearance_cells(obst, pts_cells, need):
    """Exact clearance (cells) of each point to the obstacle squares, outside = obstacle.

    Points whose distance-transform lower bound is >= ``need`` get that bound (>= need) instead
    of the exact value; all others are computed exactly by brute force.
    """
    h, w = obst.shape
    free = np.pad(~obst, 1, constant_values=False).astype(np.uint8)
    edt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(float)
    p = np.asarray(pts_cells, dtype=float)
    ci = np.floor(p).astype(np.int64)
    inside = (ci[:, 0] >= 0) & (ci[:, 0] < w) & (ci[:, 1] >= 0) & (ci[:, 1] < h)
    out = np.zeros(len(p))
    ci_c = np.clip(ci, 0, [w - 1, h - 1])
    d_centre = edt[ci_c[:, 1] + 1, ci_c[:, 0] + 1]
    off_centre = np.hypot(p[:, 0] - ci_c[:, 0] - 0.5, p[:, 1] - ci_c[:, 1] - 0.5)
    lower = d_centre - off_centre - math.sqrt(0.5)
    ok = inside & (lower >= need)
    out[ok] = lower[ok]
    todo = np.nonzero(inside & ~ok)[0]
    R = int(math.ceil(need)) + 2
    dr, dc = np.mgrid[-R : R + 1, -R : R + 1]
    dr, dc = dr.ravel(), dc.ravel()
    pad = np.pad(obst, R + 1, constant_values=True)
    for chunk in np.array_split(todo, max(1, len(todo) // 2000)):
        if len(chunk) == 0:
            continue
        q = p[chunk]
        cc = ci_c[chunk]
        rows = cc[:, 1][:, None] + dr[None, :]
        cols = cc[:, 0][:, None] + dc[None, :]
        occ = pad[rows + R + 1, cols + R + 1]
        dx = np.maximum(np.abs(q[:, 0][:, None] - (cols + 0.5)) - 0.5, 0.0)
        dy = np.maximum(np.abs(q[:, 1][:, None] - (rows + 0.5)) - 0.5, 0.0)
        d = np.where(occ, np.hypot(dx, dy), np.inf)
        out[chunk] = np.minimum(d.min(axis=1), R)
    return out
