"""A simulated planar lidar for the fake robot: ranges from an occupancy grid and polygons.

ROS-free; ``scripts/fake_laser_scan`` publishes it as sensor_msgs/LaserScan so that
move_base's obstacle layers can be tried without a robot or a simulator. A beam ends at the
first obstacle cell square it enters (exact grid traversal, Amanatides-Woo) or at the first
edge of a polygon it crosses, whichever is nearer; beams that hit nothing within
``range_max`` get ``inf`` (the LaserScan convention for "no return", which costmap_2d's
obstacle layer uses for clearing with ``inf_is_valid: true``).
"""

from typing import Iterable, Sequence

import numpy as np

__all__ = ["beam_angles", "grid_ranges", "polygon_ranges", "simulate_scan"]


def beam_angles(angle_min: float, angle_increment: float, n_beams: int) -> np.ndarray:
    """The beams' angles in the sensor frame, as LaserScan defines them."""
    return angle_min + angle_increment * np.arange(int(n_beams), dtype=float)


def grid_ranges(blocked, origin, resolution, x, y, directions, range_max) -> np.ndarray:
    """Distance from (x, y) along each unit direction to the first blocked cell square.

    ``blocked``: (rows, cols) bool, row 0 at ``origin`` (the grid's lower-left corner in the
    same frame as x, y), cells of ``resolution`` metres. Outside the grid counts as free. A
    start inside a blocked cell gives 0. ``inf`` where nothing is hit within ``range_max``.
    """
    blocked = np.asarray(blocked, dtype=bool)
    rows, cols = blocked.shape
    d = np.asarray(directions, dtype=float).reshape(-1, 2)
    n = len(d)
    out = np.full(n, np.inf)
    if n == 0 or rows == 0 or cols == 0:
        return out
    # in cell units
    px = (x - origin[0]) / resolution
    py = (y - origin[1]) / resolution
    reach = range_max / resolution
    dx, dy = d[:, 0], d[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        step_x = np.where(dx > 0, 1, -1).astype(np.int64)
        step_y = np.where(dy > 0, 1, -1).astype(np.int64)
        ix = np.full(n, np.floor(px), dtype=np.int64)
        iy = np.full(n, np.floor(py), dtype=np.int64)
        next_x = np.where(dx > 0, ix + 1 - px, px - ix)
        next_y = np.where(dy > 0, iy + 1 - py, py - iy)
        t_max_x = np.where(dx != 0, next_x / np.abs(dx), np.inf)
        t_max_y = np.where(dy != 0, next_y / np.abs(dy), np.inf)
        t_delta_x = np.where(dx != 0, 1.0 / np.abs(dx), np.inf)
        t_delta_y = np.where(dy != 0, 1.0 / np.abs(dy), np.inf)
    t = np.zeros(n)
    active = np.ones(n, dtype=bool)
    # at most this many cell crossings before the range runs out
    for _ in range(int(2 * np.ceil(reach)) + 2):
        if not active.any():
            break
        k = np.nonzero(active)[0]
        inside = (ix[k] >= 0) & (ix[k] < cols) & (iy[k] >= 0) & (iy[k] < rows)
        hit = np.zeros(len(k), dtype=bool)
        hit[inside] = blocked[iy[k][inside], ix[k][inside]]
        done = k[hit & (t[k] <= reach)]
        out[done] = t[done] * resolution
        active[k[hit]] = False
        k = k[~hit]
        go_x = t_max_x[k] < t_max_y[k]
        kx, ky = k[go_x], k[~go_x]
        t[kx] = t_max_x[kx]
        ix[kx] += step_x[kx]
        t_max_x[kx] += t_delta_x[kx]
        t[ky] = t_max_y[ky]
        iy[ky] += step_y[ky]
        t_max_y[ky] += t_delta_y[ky]
        active[k[t[k] > reach]] = False
    return out


def polygon_ranges(polygons: Iterable[Sequence], x, y, directions, range_max) -> np.ndarray:
    """Distance from (x, y) along each unit direction to the first polygon edge it crosses.

    ``polygons``: each an (m, 2) vertex array (closed implicitly). A start inside a polygon
    gives the distance to its boundary (a sensor inside an obstacle sees its inside).
    """
    d = np.asarray(directions, dtype=float).reshape(-1, 2)
    out = np.full(len(d), np.inf)
    for poly in polygons:
        v = np.asarray(poly, dtype=float).reshape(-1, 2)
        if len(v) < 2:
            continue
        a = v - (x, y)
        e = np.roll(v, -1, axis=0) - v
        # x,y + t d = v_i + s e_i  ->  t d - s e = a  (2x2 per beam and edge)
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
            s = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / den
        ok = (den != 0) & (t >= 0) & (s >= 0) & (s <= 1)
        t = np.where(ok, t, np.inf).min(axis=1)
        out = np.minimum(out, t)
    out[out > range_max] = np.inf
    return out


def simulate_scan(
    blocked,
    origin,
    resolution,
    pose,
    angles,
    range_max,
    range_min=0.0,
    polygons=(),
    depth=1e-3,
) -> np.ndarray:
    """Ranges of a planar lidar at ``pose`` = (x, y, yaw) (the grid's frame), beam ``angles``
    in the sensor frame. Returns (n,) float: the nearest of the grid and the polygons, ``inf``
    for no return within ``range_max``; returns nearer than ``range_min`` are ``inf`` too
    (a real sensor reports nothing there).

    Each return lies ``depth`` m beyond the surface, inside the obstacle: a point exactly on a
    cell square's far face would fall in the free cell next to it, and a costmap's obstacle
    layer would mark that cell, one cell beyond the obstacle."""
    x, y, yaw = (float(v) for v in pose)
    a = yaw + np.asarray(angles, dtype=float)
    directions = np.column_stack([np.cos(a), np.sin(a)])
    r = grid_ranges(blocked, origin, resolution, x, y, directions, range_max)
    if polygons:
        r = np.minimum(r, polygon_ranges(polygons, x, y, directions, range_max))
    r = r + depth
    r[(r < range_min) | (r > range_max)] = np.inf
    return r
