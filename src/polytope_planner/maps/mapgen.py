"""Small occupancy grids the package builds itself (demo and tests).

:func:`demo_map` is a fixed 200 x 150 cell map at 0.05 m (10 m x 7.5 m): three rooms joined
by doors, a square pillar, a disc, an L-shaped block, a diagonal wall, a one-cell-thick wall,
and a free island (unreachable) inside a large obstacle. :func:`random_map` draws random
rectangles and discs. Maps that look like the output of a laser SLAM are in
:mod:`~polytope_planner.maps.slamgen`.
"""

from typing import Optional, Sequence, Tuple

import numpy as np

from .gridmap import GridMap

__all__ = ["demo_map", "random_map", "draw_rect", "draw_disc"]


def draw_rect(occ: np.ndarray, x0: int, y0: int, x1: int, y1: int, value: bool = True) -> None:
    """Set cells with ``x0 <= col < x1`` and ``y0 <= row < y1``."""
    h, w = occ.shape
    occ[max(0, y0) : min(h, y1), max(0, x0) : min(w, x1)] = value


def draw_disc(occ: np.ndarray, cx: float, cy: float, radius: float, value: bool = True) -> None:
    """Set cells whose centre is within ``radius`` cells of ``(cx, cy)`` (cell units)."""
    h, w = occ.shape
    yy, xx = np.mgrid[0:h, 0:w]
    occ[(xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= radius**2] = value


def demo_map(
    resolution: float = 0.05, origin: Sequence[float] = (0.0, 0.0, 0.0), frame_id: str = "map"
) -> GridMap:
    """A fixed demo map: 200 x 150 cells (10 m x 7.5 m at 0.05 m), rooms, doors, obstacles.

    Row 0 is at the origin (y up). Free space: one large connected region plus a small free
    island enclosed by an obstacle (a second region).
    """
    h, w = 150, 200
    occ = np.zeros((h, w), dtype=bool)
    t = 3  # wall thickness
    # outer walls
    draw_rect(occ, 0, 0, w, t)
    draw_rect(occ, 0, h - t, w, h)
    draw_rect(occ, 0, 0, t, h)
    draw_rect(occ, w - t, 0, w, h)
    # vertical wall at x = 100 with a door at rows 60..84
    draw_rect(occ, 100, 0, 100 + t, 60)
    draw_rect(occ, 100, 84, 100 + t, h)
    # horizontal wall of the left half at row 90 with a door at cols 40..62
    draw_rect(occ, 0, 90, 40, 90 + t)
    draw_rect(occ, 62, 90, 100, 90 + t)
    # square pillar and a disc in the right room
    draw_rect(occ, 140, 30, 152, 42)
    draw_disc(occ, 150.0, 110.0, 9.0)
    # L-shaped block in the lower-left room
    draw_rect(occ, 20, 20, 50, 28)
    draw_rect(occ, 20, 20, 28, 55)
    # a diagonal wall (staircase) in the upper-left room
    for k in range(30):
        draw_rect(occ, 60 + k, 105 + k // 2, 62 + k, 107 + k // 2)
    # a one-cell-thick wall stub in the right room
    draw_rect(occ, 170, 60, 171, 95)
    # a big block with a free island inside (an unreachable second region)
    draw_rect(occ, 115, 100, 135, 135)
    draw_rect(occ, 119, 104, 131, 131, value=False)
    unknown = np.zeros_like(occ)
    return GridMap(occ, unknown, resolution, tuple(origin), frame_id)


def random_map(
    seed: int,
    height: int = 120,
    width: int = 160,
    n_rects: int = 8,
    n_discs: int = 6,
    resolution: float = 0.05,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    border: bool = True,
    unknown_fraction: float = 0.0,
    max_size: Optional[Tuple[int, int]] = None,
    frame_id: str = "map",
) -> GridMap:
    """A random map: axis-aligned rectangles and discs (cells), optionally walled.

    ``unknown_fraction`` marks random rectangles as unknown (counted as obstacles by default).
    Deterministic for a given ``seed``.
    """
    rng = np.random.default_rng(seed)
    occ = np.zeros((height, width), dtype=bool)
    unknown = np.zeros_like(occ)
    mh, mw = max_size if max_size is not None else (max(2, height // 4), max(2, width // 4))
    for _ in range(n_rects):
        x0 = int(rng.integers(0, width))
        y0 = int(rng.integers(0, height))
        draw_rect(occ, x0, y0, x0 + int(rng.integers(1, mw + 1)), y0 + int(rng.integers(1, mh + 1)))
    for _ in range(n_discs):
        draw_disc(
            occ,
            float(rng.uniform(0, width)),
            float(rng.uniform(0, height)),
            float(rng.uniform(0.5, max(1.0, min(mh, mw) / 2.0))),
        )
    if unknown_fraction > 0:
        n = max(1, int(round(unknown_fraction * 10)))
        for _ in range(n):
            x0 = int(rng.integers(0, width))
            y0 = int(rng.integers(0, height))
            draw_rect(
                unknown,
                x0,
                y0,
                x0 + int(rng.integers(1, mw + 1)),
                y0 + int(rng.integers(1, mh + 1)),
            )
        occ |= unknown
    if border:
        draw_rect(occ, 0, 0, width, 1)
        draw_rect(occ, 0, height - 1, width, height)
        draw_rect(occ, 0, 0, 1, height)
        draw_rect(occ, width - 1, 0, width, height)
    return GridMap(occ, unknown, resolution, tuple(origin), frame_id)
