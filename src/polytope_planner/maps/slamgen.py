"""Occupancy grids that look like the output of a laser SLAM, for tests and benchmarks.

:func:`slam_like_map` generates an office, a house or a warehouse (speckle, 1-2-cell gaps in
thin walls, chair legs, unknown patches, slightly tilted and ragged walls);
:func:`main_free_region` and :func:`free_start` find where a robot can start on any grid.
"""

import math
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..errors import InvalidMapError
from ..options import choice, number
from .gridmap import GridMap, grid_from_occupancy

__all__ = [
    "SLAM_KINDS",
    "free_start",
    "main_free_region",
    "slam_like_map",
]


# ---------------------------------------------------------------------- SLAM-like maps
#: kinds of :func:`slam_like_map` -> default size ``(width, height)`` in metres
SLAM_KINDS = {"office": (36.0, 24.0), "house": (16.0, 12.0), "warehouse": (80.0, 50.0)}

#: largest tilt of the building against the grid axes (degrees)
MAX_TILT_DEG = 3.0
#: unknown band around the building (m)
MARGIN_M = 1.0

Rect = Tuple[float, float, float, float]  # (x0, y0, x1, y1), metres, axis-aligned


def slam_like_map(
    kind: str = "office",
    seed: int = 0,
    resolution: float = 0.05,
    size_m: Optional[Tuple[float, float]] = None,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    frame_id: str = "map",
) -> GridMap:
    """A generated occupancy grid that looks like a laser SLAM map of a building.

    The building is laid out in metres, drawn mirrored at random and tilted by up to
    ``MAX_TILT_DEG`` (OpenCV polygons, no anti-aliasing) inside an unknown margin of
    ``MARGIN_M``, its obstacle edges made ragged (except at the doors), and then "mapped": the
    free cells are those 4-connected to the robot's start (shadows behind some furniture,
    closed rooms and the outside stay unknown), the occupied cells the obstacle cells next to
    them (walls 1-2 cells thick; the inside of an obstacle is unknown, a laser sees surfaces
    only). Last come speckle (isolated occupied cells, mostly near obstacles; holes in walls)
    and 1-2-cell gaps in thin walls, with laser rays leaking through into the unknown behind.

    Kinds (default size, width x height):

    - ``"office"`` (36 m x 24 m): rooms along corridors joined by cross corridors, doors of
      0.8-1.0 m (some rooms closed: unknown), desks and cabinets against the walls, office
      chairs (5 legs on a 0.45-0.5 m circle), meeting tables (4 legs) with 4-legged chairs
      (0.4-0.5 m squares), pots and bins in the corridors;
    - ``"house"`` (16 m x 12 m): 2.5-5 m rooms (binary space partition, one door of 0.8-0.9 m
      per partition wall), beds, sofas, shelves, counters, tables with chairs, round blobs,
      one staircase drawn as a hatched unknown area;
    - ``"warehouse"`` (80 m x 50 m, 1600 x 1000 cells at 0.05 m): a hall with a loading area
      (pallets, pillars), rows of single or back-to-back racks (uprights every 2.4-2.8 m,
      loaded bays) with aisles of 1.5-3 m and cross aisles, a block of offices in a corner.

    Parameters
    ----------
    kind : one of :data:`SLAM_KINDS`.
    seed : the generator is deterministic for a given seed (``numpy.random.default_rng``).
    resolution : metres per cell; the layout is in metres, walls and legs in cells (1-2).
    size_m : ``(width, height)`` of the map in metres, each >= 8 (None: the kind's default);
        the grid has ``round(height / resolution)`` rows, ``round(width / resolution)`` columns.
    origin, frame_id : pose and frame of the grid.

    Returns
    -------
    GridMap
        Row 0 at the origin (y up), :attr:`GridMap.values` -1 / 0 / 100, unknown cells
        counted as obstacles. Nearly all free cells (>= 97 % in the tests) form one
        4-connected region, the one explored from the robot's start;
        :func:`free_start` gives a point in it and :func:`main_free_region` the region
        (``main_free_region(grid, clearance)`` for the part a robot of that radius reaches).

    Examples
    --------
    >>> grid = slam_like_map("house", seed=1)
    >>> grid.shape, grid.resolution
    ((240, 320), 0.05)
    >>> bool(grid.unknown.any()), bool(grid.lethal.any())
    (True, True)
    """
    choice(kind, "map kind", tuple(SLAM_KINDS))
    res = number(resolution, "resolution", lo=0.0, lo_open=True, unit="m/cell")
    width, height = SLAM_KINDS[kind] if size_m is None else size_m
    width = number(width, "map width", lo=8.0, unit="m")
    height = number(height, "map height", lo=8.0, unit="m")
    shape = (int(round(height / res)), int(round(width / res)))
    rng = np.random.default_rng(seed)
    tilt = math.radians(rng.uniform(-MAX_TILT_DEG, MAX_TILT_DEG))
    # the largest building that fits the grid, tilted, within the margin
    c, s = math.cos(abs(tilt)), math.sin(abs(tilt))
    a, b = shape[1] * res - 2 * MARGIN_M, shape[0] * res - 2 * MARGIN_M
    plan = _Plan((a * c - b * s) / (c * c - s * s), (b * c - a * s) / (c * c - s * s), res, rng)
    {"office": _office, "house": _house, "warehouse": _warehouse}[kind](plan)
    values = _render(plan, shape, tilt)
    return grid_from_occupancy(values.ravel(), shape[1], shape[0], res, origin, frame_id)


def main_free_region(grid: GridMap, clearance: float = 0.0) -> np.ndarray:
    """(H, W) bool: the largest 4-connected set of free cells whose centres are at least
    ``clearance`` metres from every obstacle cell centre (:meth:`GridMap.distance_field`);
    all False when there is none."""
    mask = grid.free
    if clearance > 0:
        mask = mask & (grid.distance_field() >= clearance)
    return _largest_component(mask)


def free_start(grid: GridMap, clearance: float = 0.0) -> Tuple[float, float]:
    """A start point ``(x, y)`` (m, map frame): the centre of the cell of largest clearance in
    ``main_free_region(grid, clearance)``; :class:`InvalidMapError` if that is empty.

    >>> free_start(slam_like_map("house", seed=1), clearance=0.3)
    (...)
    """
    region = main_free_region(grid, clearance)
    if not region.any():
        raise InvalidMapError("no free region with clearance >= %g m" % (clearance,))
    d = np.where(region, grid.distance_field(), -1.0)
    r, c = np.unravel_index(int(np.argmax(d)), d.shape)
    x, y = grid.cell_to_world([[r + 0.5, c + 0.5]])[0]
    return (float(x), float(y))


# ---------------------------------------------------------------------- the building plan
class _Plan:
    """A building layout in metres, x right, y up, axis-aligned (:func:`_render` tilts it).

    Everything starts solid; ``free`` rectangles (rooms, corridors, doorways) are carved out,
    then ``solid`` polygons (furniture, racks) and ``legs`` (``(x, y, size)``: chair and table
    legs of 1-2 cells, rack uprights of 2 x 2 cells) are drawn. ``stairs`` (``(rect, along_x)``)
    become hatched unknown areas, ``keep`` rectangles (door approaches, the start) get no
    furniture, speckle or shadow, ``used`` holds the footprints placed so far.
    """

    def __init__(self, width: float, height: float, resolution: float, rng):
        self.w, self.h, self.res, self.rng = width, height, resolution, rng
        self.wall = resolution * rng.uniform(1.5, 2.2)  # interior walls: 1-2 cells
        self.free: List[Rect] = []
        self.solid: List[Tuple[np.ndarray, bool]] = []  # (polygon, casts a shadow)
        self.legs: List[Tuple[float, float, int]] = []
        self.stairs: List[Tuple[Rect, bool]] = []
        self.keep: List[Rect] = []
        self.used: List[Rect] = []
        self.start = (0.5 * width, 0.5 * height)

    def room(self, r: Rect) -> Rect:
        """Carve the rectangle ``r`` less half a wall on each side; returns the inside."""
        t = 0.5 * self.wall
        inner = (r[0] + t, r[1] + t, r[2] - t, r[3] - t)
        self.free.append(inner)
        return inner

    def door(self, x: float, y: float, width: float, along_x: bool, reach: float = 1.0):
        """A doorway centred at ``(x, y)`` in a wall along x (``along_x``) or along y, its
        approaches (``reach`` to either side) kept clear."""
        a, b = 0.5 * width, 0.3
        u, v = (x, y) if along_x else (y, x)  # along the wall, across it
        self.free.append(_box(along_x, u - a, u + a, v - b, v + b))
        self.keep.append(_box(along_x, u - a - 0.2, u + a + 0.2, v - reach, v + reach))

    def set_start(self, x: float, y: float):
        self.start = (x, y)
        self.keep.append((x - 0.5, y - 0.5, x + 0.5, y + 0.5))

    def fits(self, r: Rect, gap: float = 0.0) -> bool:
        """``r`` keeps ``gap`` from the footprints placed and does not touch a kept area."""
        return not any(_overlap(r, o, gap) for o in self.used) and not any(
            _overlap(r, k, 0.0) for k in self.keep
        )

    def add(self, r: Rect, shadow: bool = True, footprint: Optional[Rect] = None):
        """A solid rectangle (furniture), placed with ``footprint`` (default ``r``)."""
        self.solid.append((_corners(r), shadow))
        self.used.append(footprint or r)


def _uniform(rng, lo: float, hi: float) -> float:
    """``rng.uniform(lo, hi)``, ``lo`` when the interval is empty (a small map)."""
    return float(rng.uniform(lo, max(lo, hi)))


def _box(along_x: bool, a0: float, a1: float, v0: float, v1: float) -> Rect:
    """The rectangle spanning ``a0..a1`` along the wall and ``v0..v1`` across it."""
    a0, a1, v0, v1 = min(a0, a1), max(a0, a1), min(v0, v1), max(v0, v1)
    return (a0, v0, a1, v1) if along_x else (v0, a0, v1, a1)


def _overlap(a: Rect, b: Rect, gap: float) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def _corners(r: Rect) -> np.ndarray:
    x0, y0, x1, y1 = r
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _blob(rng, x: float, y: float, radius: float, n: int = 10) -> np.ndarray:
    """A round, slightly irregular polygon (plants, armchairs, wrapped loads)."""
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False) + rng.uniform(0, 2 * math.pi)
    r = radius * rng.uniform(0.75, 1.0, n)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


def _against_wall(plan: _Plan, room: Rect, length: float, depth: float, front: float = 0.0):
    """Place a ``length`` x ``depth`` rectangle along a random wall of ``room`` (its inside)
    with ``front`` metres of clear floor before it, 0.6 m from other footprints.

    Returns ``(rect, footprint, front centre (x, y), along_x)`` or None.
    """
    rng = plan.rng
    x0, y0, x1, y1 = room
    for _ in range(25):
        side = int(rng.integers(4))  # bottom, top, left, right
        lo, hi = (x0, x1) if side < 2 else (y0, y1)
        wall, sign = ((y0, 1.0), (y1, -1.0), (x0, 1.0), (x1, -1.0))[side]
        if hi - lo < length + 0.1:
            continue
        a = rng.uniform(lo + 0.05, hi - 0.05 - length)
        v0 = wall + sign * rng.uniform(0.0, 0.06)
        v1 = v0 + sign * depth
        r = _box(side < 2, a, a + length, v0, v1)
        footprint = _box(side < 2, a, a + length, v0, v1 + sign * front)
        if plan.fits(footprint, 0.6):
            mid = (a + 0.5 * length, v1 + 0.5 * sign * front)
            return r, footprint, (mid if side < 2 else mid[::-1]), side < 2
    return None


def _chair(plan: _Plan, x: float, y: float, legs: int):
    """Chair legs around ``(x, y)``: 5 on a circle of 0.45-0.5 m (office chair) or the
    corners of a 0.4-0.5 m square."""
    rng = plan.rng
    if legs == 5:
        r = 0.5 * rng.uniform(0.45, 0.5)
        a = rng.uniform(0, 2 * math.pi) + np.arange(5) * 2 * math.pi / 5
    else:
        r = rng.uniform(0.4, 0.5) / math.sqrt(2.0)
        a = rng.uniform(-0.2, 0.2) + (np.arange(4) + 0.5) * math.pi / 2
    plan.legs.extend((x + r * math.cos(v), y + r * math.sin(v), 1) for v in a)


def _table(plan: _Plan, room: Rect) -> bool:
    """A table (4 legs) in the middle part of ``room`` with 4-legged chairs along its long
    sides; False when it does not fit."""
    rng = plan.rng
    length, depth = rng.uniform(1.2, 2.0), rng.uniform(0.8, 1.0)
    along_x = bool(rng.random() < 0.5)
    x0, y0, x1, y1 = room
    la, lv = (length, depth) if along_x else (depth, length)
    if x1 - x0 < la + 2.6 or y1 - y0 < lv + 2.6:
        return False
    cx, cy = (
        rng.uniform(x0 + 1.3 + la / 2, x1 - 1.3 - la / 2),
        rng.uniform(y0 + 1.3 + lv / 2, y1 - 1.3 - lv / 2),
    )
    footprint = (cx - la / 2 - 0.5, cy - lv / 2 - 0.5, cx + la / 2 + 0.5, cy + lv / 2 + 0.5)
    if not plan.fits(footprint, 0.6):
        return False
    plan.used.append(footprint)
    for sx in (-1, 1):
        for sy in (-1, 1):
            plan.legs.append((cx + sx * (la / 2 - 0.05), cy + sy * (lv / 2 - 0.05), 1))
    n = max(1, int(length / 0.65))
    for k in range(n):
        a = (k + 0.5) / n * length - length / 2
        for side in (-1, 1):
            v = side * (depth / 2 + 0.15)
            _chair(plan, *((cx + a, cy + v) if along_x else (cx + v, cy + a)), legs=4)
    return True


# ---------------------------------------------------------------------- layouts
def _office(plan: _Plan):
    """Rooms on both sides of corridors (R C R units stacked along y), cross corridors."""
    rng, w, h = plan.rng, plan.w, plan.h
    cw = rng.uniform(1.6, 2.4)
    n_cross = 1 if w < 30 else 2
    xs = [w * (k + 1) / (n_cross + 1) + rng.uniform(-2.0, 2.0) for k in range(n_cross)]
    corridors = [(x - cw / 2, 0.0, x + cw / 2, h) for x in xs]
    bands = []  # (y0, y1, y of the corridor wall)
    n_units = max(1, int(round(h / 11.0)))
    for k in range(n_units):
        yb, yt = k * h / n_units, (k + 1) * h / n_units
        cy = yb + (yt - yb) * rng.uniform(0.4, 0.6)
        corridors.append((0.0, cy - cw / 2, w, cy + cw / 2))
        bands += [(yb, cy - cw / 2, cy - cw / 2), (cy + cw / 2, yt, cy + cw / 2)]
    inners = [plan.room(r) for r in corridors]
    first = inners[n_cross]
    plan.set_start(rng.uniform(2.0, w - 2.0), 0.5 * (first[1] + first[3]))
    edges = [0.0] + [v for x in xs for v in (x - cw / 2, x + cw / 2)] + [w]
    for y0, y1, yd in bands:
        for a, b in zip(edges[::2], edges[1::2]):
            x = a
            while b - x > 0.5:
                rw = rng.uniform(3.0, 6.0)
                rw = b - x if b - x - rw < 3.0 else rw
                inner = plan.room((x, y0, x + rw, y1))
                x += rw
                dw = rng.uniform(0.8, 1.0)
                if rng.random() < 0.25 and b - x > 0.5:  # a door to the next room
                    plan.door(x, _uniform(rng, inner[1] + 0.9, inner[3] - 0.9), dw, False)
                if rng.random() < 0.12:  # closed: unknown behind its walls
                    continue
                plan.door(
                    _uniform(rng, inner[0] + 0.3 + dw / 2, inner[2] - 0.3 - dw / 2), yd, dw, True
                )
                _furnish_office(plan, inner)
    for inner in inners:  # pots and bins along the corridor walls
        for _ in range(int(max(inner[2] - inner[0], inner[3] - inner[1]) / 8)):
            got = _against_wall(plan, inner, 0.4, 0.4)
            if got and rng.random() < 0.5:
                c = np.mean(_corners(got[0]), axis=0)
                plan.solid.append((_blob(rng, c[0], c[1], 0.2), False))
                plan.used.append(got[1])
            elif got:
                plan.add(got[0], shadow=False)


def _furnish_office(plan: _Plan, room: Rect):
    """1-3 desks with an office chair each, perhaps a table with chairs and a cabinet."""
    rng = plan.rng
    for _ in range(int(rng.integers(1, 4))):  # desks with an office chair in front
        got = _against_wall(plan, room, rng.uniform(1.2, 1.6), rng.uniform(0.6, 0.8), 0.7)
        if got:
            plan.add(got[0], footprint=got[1])
            _chair(plan, got[2][0], got[2][1], legs=5)
    if rng.random() < 0.5:
        _table(plan, room)
    if rng.random() < 0.6:  # a cabinet
        got = _against_wall(plan, room, rng.uniform(0.8, 1.2), rng.uniform(0.4, 0.5))
        if got:
            plan.add(got[0])


#: house furniture against the walls: (length lo, hi, depth lo, hi) in metres
HOUSE_FURNITURE = {
    "bed": (1.4, 1.6, 1.9, 2.1),
    "sofa": (1.8, 2.2, 0.8, 0.95),
    "shelf": (0.8, 1.8, 0.35, 0.6),
    "counter": (1.8, 3.0, 0.6, 0.65),
}


def _house(plan: _Plan):
    """Rooms of 2.5-5 m by binary space partition, one door in every partition wall (so all
    rooms connect), furniture, a staircase."""
    rng = plan.rng
    leaves, walls = [], []  # walls: (along_x, c, lo, hi)

    def split(r):
        x0, y0, x1, y1 = r
        along_x = y1 - y0 > x1 - x0  # cut the longer side by a wall along the shorter
        lo, hi = (y0, y1) if along_x else (x0, x1)
        if hi - lo < 5.0 or (hi - lo < 7.0 and rng.random() < 0.4):
            leaves.append(r)
            return
        c = rng.uniform(lo + 2.5, hi - 2.5)
        walls.append((along_x, c) + ((x0, x1) if along_x else (y0, y1)))
        split((x0, y0, x1, c) if along_x else (x0, y0, c, y1))
        split((x0, c, x1, y1) if along_x else (c, y0, x1, y1))

    split((0.0, 0.0, plan.w, plan.h))
    inners = [plan.room(r) for r in leaves]
    for along_x, c, lo, hi in walls:  # the door avoids the walls that end on this one
        ends = [o[1] for o in walls if o[0] != along_x and lo < o[1] < hi and c in o[2:]]
        stops = [lo] + sorted(ends) + [hi]
        spans = [(a, b) for a, b in zip(stops, stops[1:]) if b - a > 1.8]
        a, b = spans[int(rng.integers(len(spans)))]
        dw = rng.uniform(0.8, 0.9)
        pos = rng.uniform(a + 0.4 + dw / 2, b - 0.4 - dw / 2)
        plan.door(*((pos, c) if along_x else (c, pos)), width=dw, along_x=along_x)
    big = max(inners, key=lambda r: (r[2] - r[0]) * (r[3] - r[1]))
    plan.set_start(*(0.5 * (big[0] + big[2]), 0.5 * (big[1] + big[3])))
    for k in rng.permutation(len(inners)):  # one staircase, in the first room it fits
        got = _against_wall(plan, inners[k], rng.uniform(2.4, 3.0), rng.uniform(0.9, 1.1), 0.5)
        if got:
            plan.stairs.append((got[0], got[3]))
            plan.used.append(got[1])
            break
    for room in inners:
        names = rng.choice(sorted(HOUSE_FURNITURE), size=int(rng.integers(1, 3)), replace=False)
        for name in names:
            l0, l1, d0, d1 = HOUSE_FURNITURE[name]
            got = _against_wall(plan, room, rng.uniform(l0, l1), rng.uniform(d0, d1))
            if got:
                plan.add(got[0])
        if rng.random() < 0.4:
            _table(plan, room)
        for _ in range(int(rng.integers(0, 3))):  # armchairs, plants
            r = rng.uniform(0.25, 0.4)
            x = rng.uniform(room[0] + r, room[2] - r)
            y = rng.uniform(room[1] + r, room[3] - r)
            if plan.fits((x - r, y - r, x + r, y + r), 0.6):
                plan.solid.append((_blob(rng, x, y, r), True))
                plan.used.append((x - r, y - r, x + r, y + r))


def _warehouse(plan: _Plan):
    """A hall: a loading area along y = 0 (pallets, pillars, offices in its corner), rows of
    racks along x with aisles of 1.5-3 m, cross aisles of 3-4 m, a 3.5 m perimeter aisle."""
    rng, w, h = plan.rng, plan.w, plan.h
    plan.free.append((0.0, 0.0, w, h))
    dock = min(rng.uniform(10.0, 14.0), 0.4 * h)
    ow, od = min(rng.uniform(8.0, 12.0), 0.3 * w), min(rng.uniform(5.0, 7.0), 0.5 * dock)
    n = int(rng.integers(2, 4))
    plan.set_start(rng.uniform(max(ow + 1.5, 0.3 * w), max(ow + 1.5, 0.7 * w)), dock / 2)
    t = 0.5 * plan.wall
    doors = []
    for k in range(n):  # offices: n rooms along x, each with a door to the hall
        a, b = ow * k / n, ow * (k + 1) / n
        doors.append(_uniform(rng, a + 1.0, b - 1.0))
        if k:
            _wall(plan, False, a, 0.0, od)
        _furnish_office(plan, (a + t, 0.0, b - t, od - t))
    _wall(plan, True, od, 0.0, ow + t, doors)
    _wall(plan, False, ow, 0.0, od, [_uniform(rng, 1.0, od - 1.0)] if rng.random() < 0.5 else [])
    plan.used.append((0.0, 0.0, ow + t, od + t))
    blocks, x = [], 3.5
    while x < w - 9.5:  # rack blocks along x between cross aisles
        end = min(x + rng.uniform(18.0, 28.0), w - 3.5)
        blocks.append((x, end))
        x = end + rng.uniform(3.0, 4.0)
    y = dock
    while True:
        d = rng.uniform(0.9, 1.1)
        double = bool(rng.random() < 0.6)
        depth = 2 * d + 0.15 if double else d
        if y + depth > h - 3.5:
            break
        for a, b in blocks:
            _rack(plan, a, b, y, d, double)
        y += depth + rng.uniform(1.5, 3.0)
    sx, sy = rng.uniform(10.0, 14.0), rng.uniform(10.0, 14.0)
    for px in np.arange(sx / 2, w, sx):  # building pillars where there is no rack
        for py in np.arange(sy / 2, h, sy):
            s = 0.5 * rng.uniform(0.4, 0.6)
            r = (px - s, py - s, px + s, py + s)
            if plan.fits(r, 1.0):
                plan.add(r, shadow=False)
    for _ in range(int(rng.uniform(10, 25) * w * dock / 960.0)):  # pallets, 1-3 in a row
        k = int(rng.integers(1, 4))
        along_x = bool(rng.random() < 0.5)
        la, lv = (1.3 * k - 0.1, 0.8) if along_x else (0.8, 1.3 * k - 0.1)
        x0, y0 = _uniform(rng, 1.0, w - 1.0 - la), _uniform(rng, 1.0, dock - 1.0 - lv)
        group = (x0, y0, x0 + la, y0 + lv)
        if not plan.fits(group, 1.0):
            continue
        plan.used.append(group)
        for j in range(k):
            a = 1.3 * j
            r = (
                (x0 + a, y0, x0 + a + 1.2, y0 + 0.8)
                if along_x
                else (x0, y0 + a, x0 + 0.8, y0 + a + 1.2)
            )
            if rng.random() < 0.2:  # a wrapped load
                c = np.mean(_corners(r), axis=0)
                plan.solid.append((_blob(rng, c[0], c[1], 0.6), True))
            else:
                plan.solid.append((_corners(r), True))


def _wall(plan: _Plan, along_x: bool, c: float, lo: float, hi: float, doors=()):
    """A solid interior wall at ``c`` (y if ``along_x``, else x) from ``lo`` to ``hi`` with
    doorways of 0.8-1.0 m centred at ``doors``, their approaches kept clear."""
    t = 0.5 * plan.wall
    stops = [lo]
    for d in sorted(doors):
        dw = 0.5 * plan.rng.uniform(0.8, 1.0)
        stops += [d - dw, d + dw]
        plan.keep.append(_box(along_x, d - dw - 0.2, d + dw + 0.2, c - 1.0, c + 1.0))
    stops.append(hi)
    for a, b in zip(stops[::2], stops[1::2]):
        plan.solid.append((_corners(_box(along_x, a, b, c - t, c + t)), False))


def _rack(plan: _Plan, x0: float, x1: float, y0: float, d: float, double: bool):
    """A rack from ``x0`` to ``x1``, ``d`` deep from ``y0`` (two back to back with a 0.15 m
    flue if ``double``): 2 x 2-cell uprights every 2.4-2.8 m, three bays in four loaded."""
    rng = plan.rng
    nb = max(1, int((x1 - x0) / rng.uniform(2.4, 2.8)))
    bw = (x1 - x0) / nb
    faces = [(y0, y0 + d)] + ([(y0 + d + 0.15, y0 + 2 * d + 0.15)] if double else [])
    for f0, f1 in faces:
        for k in range(nb + 1):
            plan.legs += [(x0 + k * bw, f0 + 0.05, 2), (x0 + k * bw, f1 - 0.05, 2)]
        for k in range(nb):
            if rng.random() < 0.75:
                r = (x0 + k * bw + 0.08, f0 + 0.05, x0 + (k + 1) * bw - 0.08, f1 - 0.05)
                plan.solid.append((_corners(r), False))
    plan.used.append((x0, y0, x1, faces[-1][1]))


# ---------------------------------------------------------------------- mapping the plan
def _render(plan: _Plan, shape: Tuple[int, int], tilt: float) -> np.ndarray:
    """The (H, W) int8 values (-1 unknown, 0 free, 100 occupied) of the plan, tilted by
    ``tilt`` (rad), mirrored at random, as a robot starting at ``plan.start`` maps it."""
    rng, res = plan.rng, plan.res
    flip = rng.choice([-1.0, 1.0], size=2)
    rot = np.array([[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]])
    centre_plan = 0.5 * np.array([plan.w, plan.h])
    centre_grid = 0.5 * res * np.array([shape[1], shape[0]], dtype=float)

    def cells(pts) -> np.ndarray:  # plan metres -> cell units (x_cell, y_cell)
        p = (np.asarray(pts, dtype=float).reshape(-1, 2) - centre_plan) * flip
        return (p @ rot.T + centre_grid) / res

    def fixed(pts) -> np.ndarray:  # OpenCV's pixel centres, 4 fractional bits
        return np.round((cells(pts) - 0.5) * 16).astype(np.int32)

    def fill(polys, value=1, img=None) -> np.ndarray:
        img = np.zeros(shape, np.uint8) if img is None else img
        for p in polys:  # one call each: fillPoly leaves the overlap of two contours empty
            p = p - 0.5 * res * np.sign(p - p.mean(axis=0))  # it fills the cells edges touch
            cv2.fillPoly(img, [fixed(p)], value, cv2.LINE_8, 4)
        return img

    # the building: solid, rooms carved out, furniture drawn in, ragged edges (not at the
    # doors: the builder's mitre offsets of a ragged jamb can close a door), then the legs
    keep = fill([_corners(r) for r in plan.keep]).astype(bool)
    solid = fill([_corners(r) for r in plan.free], 0, np.ones(shape, np.uint8))
    solid = fill([p for p, _ in plan.solid], 1, solid).astype(bool)
    solid, eroded = _ragged(solid, rng, ~keep)
    if plan.legs:
        legs = np.array(plan.legs, dtype=float)
        xy = np.floor(cells(legs[:, :2])).astype(np.int64)
        big = legs[:, 2] > 1  # 2 x 2 cells; the others 1 cell, 2 in two cases of five
        step = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])[rng.integers(0, 4, len(xy))]
        two = (rng.random(len(xy)) < 0.4) & ~big
        for b in [xy, xy + step * two[:, None]] + [xy[big] + o for o in ((1, 0), (0, 1), (1, 1))]:
            ok = (b[:, 0] >= 0) & (b[:, 0] < shape[1]) & (b[:, 1] >= 0) & (b[:, 1] < shape[0])
            solid[b[ok, 1], b[ok, 0]] = True
    # what the robot sees: the free cells it reaches, the obstacle surfaces next to them
    shadows = [_shadow(rng, p) for p, cast in plan.solid if cast and rng.random() < 0.5]
    stairs = fill([_corners(r) for r, _ in plan.stairs]).astype(bool)
    hidden = (fill(shadows).astype(bool) & ~keep) | stairs
    start = np.floor(cells([plan.start])[0]).astype(np.int64)
    free = _component_at(~solid & ~eroded & ~hidden, (int(start[1]), int(start[0])))
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    free |= eroded & cv2.dilate(free.astype(np.uint8), cross).astype(bool)  # notches, no leaks
    f8 = free.astype(np.uint8)
    occupied = solid & cv2.dilate(f8, np.ones((3, 3), np.uint8)).astype(bool)
    deeper = cv2.dilate(f8, np.ones((5, 5), np.uint8)).astype(bool) & _patches(rng, shape, 0.3)
    occupied |= solid & deeper
    treads = []  # stairs: the edges of the steps (zero-width polygons: lines of cells)
    for (x0, y0, x1, y1), along_x in plan.stairs:
        lo, hi = (x0, x1) if along_x else (y0, y1)
        for a in np.arange(lo + 0.1, hi, rng.uniform(0.25, 0.3)):
            treads.append(_corners((a, y0, a, y1) if along_x else (x0, a, x1, a)))
    occupied |= fill(treads).astype(bool) & stairs
    # speckle: isolated occupied cells (mostly near obstacles) and holes in the walls
    spots = free & ~keep & ~occupied
    near = spots & cv2.dilate(occupied.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    n_free = int(np.count_nonzero(free))
    for mask, count in ((near, n_free // 1500), (spots, n_free // 4500)):
        idx = np.flatnonzero(mask)
        occupied.flat[rng.choice(idx, min(count, len(idx)), replace=False)] = True
    u = np.where(keep, 0.5, rng.random(shape))
    free = (free & ~occupied) | (occupied & (u > 0.998))
    occupied &= ~free & (u >= 0.005)
    _wall_gaps(occupied, free, ~keep, rng, 1.0 / res)
    return np.where(occupied, 100, np.where(free, 0, -1)).astype(np.int8)


def _wall_gaps(occupied: np.ndarray, free: np.ndarray, where: np.ndarray, rng, cells_per_m):
    """Open gaps of 1-2 cells across walls 1-2 cells thick (in place, at cells of ``where``;
    one per 800 such wall cells, at least 2 of each thickness and direction); where a gap
    faces unknown cells, a laser ray of free cells leaks 0.3-2 m into them."""
    unknown = ~free & ~occupied
    gaps = np.zeros_like(occupied)
    rays = np.zeros(occupied.shape, np.uint8)
    for transposed in (False, True):  # walls along x, then (transposed) along y
        views = (occupied, unknown, gaps, where)
        occ, unk, gap, ok = [v.T for v in views] if transposed else views
        h, w = occ.shape
        for t in (1, 2):
            wall = ok & occ & _shift(occ, 0, -1) & _shift(occ, 0, 1)
            wall &= ~_shift(occ, -1, 0) & ~_shift(occ, t, 0)
            for k in range(1, t):
                wall &= _shift(occ, k, 0) & _shift(occ, k, -1) & _shift(occ, k, 1)
            rows, cols = np.nonzero(wall)
            pick = rng.choice(len(rows), min(len(rows), max(2, len(rows) // 800)), replace=False)
            for r, c in zip(rows[pick].tolist(), cols[pick].tolist()):
                n = 2 if c + 2 < w and occ[r : r + t, c + 2].all() and rng.random() < 0.5 else 1
                if not occ[r : r + t, c : c + n].all():  # an earlier gap opened it
                    continue
                occ[r : r + t, c : c + n] = False
                gap[r : r + t, c : c + n] = True
                for side, rr in ((-1, r - 1), (1, r + t)):
                    if 0 <= rr < h and unk[rr, c]:
                        a, length = rng.uniform(-0.4, 0.4), rng.uniform(0.3, 2.0) * cells_per_m
                        end = (rr + side * length * math.cos(a), c + length * math.sin(a))
                        p, q = ((rr, c), end) if transposed else ((c, rr), end[::-1])
                        q = (int(round(q[0])), int(round(q[1])))
                        cv2.line(rays, p, q, 1, 1, cv2.LINE_4)
    leak = (rays.astype(bool) & unknown) | gaps
    _, labels = cv2.connectedComponents(leak.astype(np.uint8), connectivity=4)
    touched = np.unique(labels[gaps])
    free |= np.isin(labels, touched[touched > 0])
    occupied &= ~free


def _shift(a: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """``out[r, c] = a[r + dr, c + dc]``, False outside ``a``."""
    h, w = a.shape
    out = np.zeros_like(a)
    out[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)] = a[
        max(0, dr) : h - max(0, -dr), max(0, dc) : w - max(0, -dc)
    ]
    return out


def _patches(rng, shape: Tuple[int, int], fraction: float, scale: int = 4) -> np.ndarray:
    """A random mask of blobs about ``scale`` cells across covering ``fraction`` of the grid."""
    h, w = shape
    coarse = rng.random((h // scale + 2, w // scale + 2))
    y, x = np.arange(h) / scale, np.arange(w) / scale  # bilinear, in numpy: the same
    r, c = y.astype(np.int64), x.astype(np.int64)  # on every version (cv2.resize is not)
    fy, fx = (y - r)[:, None], (x - c)[None, :]
    top = coarse[r][:, c] * (1 - fx) + coarse[r][:, c + 1] * fx
    bottom = coarse[r + 1][:, c] * (1 - fx) + coarse[r + 1][:, c + 1] * fx
    noise = top * (1 - fy) + bottom * fy
    return noise > np.quantile(noise, 1.0 - fraction)


def _ragged(solid: np.ndarray, rng, where: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The obstacles with ragged edges at the cells of ``where``: free cells next to them
    added in patches (15 %), obstacle cells next to free ones removed at random (2 %);
    returns the new obstacles and the removed cells."""
    k3 = np.ones((3, 3), np.uint8)
    near_solid = cv2.dilate(solid.astype(np.uint8), k3).astype(bool)
    near_free = cv2.dilate((~solid).astype(np.uint8), k3).astype(bool)
    grow = where & near_solid & ~solid & _patches(rng, solid.shape, 0.15)
    erode = where & solid & near_free & (rng.random(solid.shape) < 0.02)
    return (solid | grow) & ~erode, erode


def _shadow(rng, poly: np.ndarray) -> np.ndarray:
    """The shadow of a piece of furniture: its polygon swept 0.2-0.7 m in a random direction."""
    a, length = rng.uniform(0.0, 2 * math.pi), rng.uniform(0.2, 0.7)
    swept = np.vstack([poly, poly + length * np.array([math.cos(a), math.sin(a)])])
    return cv2.convexHull(swept.astype(np.float32)).reshape(-1, 2).astype(float)


def _largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of ``mask`` (all False if it is empty)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    if n < 2:
        return np.zeros(mask.shape, dtype=bool)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _component_at(mask: np.ndarray, rc: Tuple[int, int]) -> np.ndarray:
    """The 4-connected component of ``mask`` holding cell ``rc`` (the largest if none)."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
    r, c = rc
    label = labels[r, c] if 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] else 0
    return labels == label if label else _largest_component(mask)
