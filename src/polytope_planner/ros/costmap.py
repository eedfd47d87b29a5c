"""Following move_base's costmap as costmap_2d publishes it (no rospy: unit-tested without ROS).

costmap_2d's ``Costmap2DPublisher`` sends a costmap on two topics: ``<name>`` (a full
nav_msgs/OccupancyGrid, again whenever size, origin or resolution change) and
``<name>_updates`` (map_msgs/OccupancyGridUpdate: the window ``x, y, width, height`` of
changed cells). Its cell values are costs translated by ``cost_translation_table`` (in
``costmap_2d_publisher.cpp``): 0 free -> 0, 253 inscribed -> 99, 254 lethal -> 100, 255 no
information -> -1, and 1..252 scaled onto 1..98. :data:`COST_TRANSLATION` is that table.

:class:`CostmapTracker` holds the latest costmap: :meth:`~CostmapTracker.set_full` replaces
it, :meth:`~CostmapTracker.apply_update` writes a window into it; both validate first and
keep the last good costmap on bad input (:class:`~polytope_planner.errors.InvalidMapError`).
:meth:`~CostmapTracker.take` hands the pending changes over as one :class:`CostmapSnapshot`
(all windows since the last take merged), which :meth:`CostmapSnapshot.to_gridmap` turns into
the core's grid. :func:`updated_planner` is the one place a new grid becomes a new planner.
Chained incremental updates drift slightly from a full build of the same grid (the maps'
coverage, within ``COVERAGE_SLACK``); :class:`FullRebuilds` schedules a full build of the
current grid in a background thread now and then, catches it up with the versions that came
meanwhile, and says when it may replace the current planner. :class:`RequestActivity` counts
the requests in flight, so that the map worker applies costmap updates lazily: while a request
plans, only when a request waits for them.

>>> COST_TRANSLATION[[0, 1, 252, 253, 254, 255]].tolist()
[0, 1, 98, 99, 100, -1]
>>> obstacle_value(254), obstacle_value(253)
(100, 99)
"""

import contextlib
import math
import threading
import time
from typing import Any, Callable, NamedTuple, Optional, Tuple

import numpy as np

from ..errors import InvalidMapError, InvalidParameterError
from ..maps.gridmap import GridMap, grid_from_occupancy, grid_shape
from ..planner import PlannerConfig, PolytopePlanner

__all__ = [
    "COST_INSCRIBED",
    "COST_LETHAL",
    "COST_NO_INFORMATION",
    "COST_TRANSLATION",
    "CostmapSnapshot",
    "CostmapTracker",
    "FullRebuilds",
    "RequestActivity",
    "check_cells",
    "merge_windows",
    "obstacle_value",
    "translate_costs",
    "updated_planner",
    "add_window",
]

#: costmap_2d's cost values (cost_values.h)
COST_INSCRIBED = 253
COST_LETHAL = 254
COST_NO_INFORMATION = 255


def _translation_table() -> np.ndarray:
    table = np.zeros(256, dtype=np.int8)
    i = np.arange(1, 253)
    table[1:253] = 1 + (97 * (i - 1)) // 251  # integer division, as in C++
    table[COST_INSCRIBED] = 99
    table[COST_LETHAL] = 100
    table[COST_NO_INFORMATION] = -1
    return table


#: costmap cost (0..255) -> OccupancyGrid value, exactly as costmap_2d's publisher translates
COST_TRANSLATION = _translation_table()
COST_TRANSLATION.flags.writeable = False


def translate_costs(costs) -> np.ndarray:
    """OccupancyGrid values (int8) of costmap costs (integers 0..255), as costmap_2d sends them."""
    a = np.asarray(costs)
    if a.size and (a.min() < 0 or a.max() > 255):
        raise InvalidParameterError("costs must be in 0..255, got %d..%d" % (a.min(), a.max()))
    return COST_TRANSLATION[a.astype(np.intp)]


def obstacle_value(threshold: int) -> int:
    """The smallest OccupancyGrid value of a cost ``>= threshold`` (a cost 1..254).

    The translation is monotone, so a cell is an obstacle when its value is at least this.
    254 (lethal) -> 100 and 253 (inscribed) -> 99 are exact; a threshold in 1..252 shares its
    value with neighbouring costs (252 costs onto 98 values), so cells of a slightly lower
    cost with the same value count as obstacles too: conservative, never the other way.
    """
    if isinstance(threshold, bool) or not isinstance(threshold, (int, np.integer)):
        raise InvalidParameterError("obstacle_cost must be an integer, got %r" % (threshold,))
    if not 1 <= threshold <= COST_LETHAL:
        raise InvalidParameterError("obstacle_cost must be in 1..254, got %r" % (threshold,))
    return int(COST_TRANSLATION[int(threshold)])


def check_cells(width, height, max_cells) -> Tuple[int, int]:
    """``(width, height)`` as ints when the grid has at most ``max_cells`` cells (None: no
    bound), else :class:`~polytope_planner.errors.InvalidMapError` (before any allocation)."""
    return grid_shape(width, height, max_cells)


def merge_windows(a, b):
    """The bounding window ``(x0, y0, x1, y1)`` (cells, x1/y1 exclusive) of two windows; None is
    the empty window."""
    if a is None:
        return b
    if b is None:
        return a
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


#: windows closer than this (cells) are merged into one (a local update has a margin anyway)
WINDOW_GAP_CELLS = 8
#: more separate windows than this are merged into their bounding window
MAX_WINDOWS = 16


def add_window(windows, window, gap: int = WINDOW_GAP_CELLS, limit: int = MAX_WINDOWS):
    """``windows`` (a tuple of ``(x0, y0, x1, y1)``) with ``window`` added: merged with every
    window within ``gap`` cells of it (repeatedly, so the result's windows are pairwise more
    than ``gap`` apart), the merged one last; all merged into one beyond ``limit`` windows.

    >>> add_window(((0, 0, 2, 2),), (50, 50, 52, 52))
    ((0, 0, 2, 2), (50, 50, 52, 52))
    >>> add_window(((0, 0, 2, 2), (50, 50, 52, 52)), (4, 0, 6, 2))
    ((50, 50, 52, 52), (0, 0, 6, 2))
    """
    rest, cur = list(windows), tuple(window)
    merged = True
    while merged:
        merged = False
        for k, w in enumerate(rest):
            if (
                w[0] - gap <= cur[2]
                and cur[0] - gap <= w[2]
                and w[1] - gap <= cur[3]
                and cur[1] - gap <= w[3]
            ):
                cur = merge_windows(cur, rest.pop(k))
                merged = True
                break
    rest.append(cur)
    if len(rest) > limit:
        total = None
        for w in rest:
            total = merge_windows(total, w)
        rest = [total]
    return tuple(rest)


class CostmapSnapshot(NamedTuple):
    """One version of the costmap, handed from the subscriber threads to the map build.

    ``values`` is an (H, W) int8 copy (row 0 at the origin), ``origin`` ``(x, y, yaw)`` of the
    corner of cell (0, 0), ``stamp`` the stamp of the newest full grid or update in it,
    ``full`` whether a full grid arrived since the previous snapshot (then everything may
    have changed), else ``window`` bounds the cells updates changed (``(x0, y0, x1, y1)``,
    x1/y1 exclusive; None: none, only the stamp moved on), ``merged`` is how many messages
    (full grids and updates) it gathers, and ``windows`` the changed cells as separate windows
    (their union, in the order of arrival; windows near each other merged, see
    :func:`add_window`), so that changes far apart are each updated locally.
    """

    values: np.ndarray
    resolution: float
    origin: Tuple[float, float, float]
    frame_id: str
    stamp: Any
    full: bool
    window: Optional[Tuple[int, int, int, int]]
    merged: int
    windows: Tuple[Tuple[int, int, int, int], ...] = ()

    def to_gridmap(self, obstacle_cost: int = COST_LETHAL, unknown_as_obstacle: bool = True):
        """The core's GridMap: cells of cost >= ``obstacle_cost`` are obstacles, no-information
        cells (-1) unknown (obstacles with ``unknown_as_obstacle``)."""
        h, w = self.values.shape
        return grid_from_occupancy(
            self.values,
            w,
            h,
            self.resolution,
            origin=self.origin,
            frame_id=self.frame_id,
            unknown_as_obstacle=unknown_as_obstacle,
            occupied_thresh=obstacle_value(obstacle_cost),
        )


class CostmapTracker:
    """The latest costmap received on the two topics, with the changes not yet taken.

    Thread-safe: the subscriber threads call :meth:`set_full` and :meth:`apply_update`, the
    map-build thread :meth:`take`. Bad input (:class:`~polytope_planner.errors.InvalidMapError`,
    the message says what and with what value) leaves the tracker as it was, so the last good
    costmap stays. Stamps are only compared (``rospy.Time``, or numbers in tests).

    >>> t = CostmapTracker()
    >>> t.set_full([0] * 6, 3, 2, 0.5, (0.0, 0.0, 0.0), "map", stamp=1)
    >>> t.apply_update(1, 0, 2, 1, [100, 100], stamp=2)
    >>> s = t.take()
    >>> s.values.tolist(), s.full, s.stamp, s.merged
    ([[0, 100, 100], [0, 0, 0]], True, 2, 2)
    >>> t.apply_update(0, 1, 1, 1, [-1], stamp=3)
    >>> s = t.take()
    >>> s.full, s.window, int(s.values[1, 0])
    (False, (0, 1, 1, 2), -1)
    >>> t.take() is None
    True
    """

    def __init__(self, max_cells: Optional[int] = None):
        self.max_cells = max_cells
        self._lock = threading.Lock()
        self._values = None  # (H, W) int8, written in place by updates
        self._resolution = None
        self._origin = None
        self._frame_id = ""
        self._stamp = None
        self._window = None  # changed cells since the last take
        self._windows = ()  # the same as separate windows (add_window)
        self._full = False  # a full grid since the last take
        self._merged = 0

    @property
    def has_grid(self) -> bool:
        """Has a full grid been received (updates before one are refused)?"""
        return self._values is not None

    @property
    def stamp(self):
        """Stamp of the latest accepted full grid or update (None before any)."""
        return self._stamp

    def set_full(self, data, width, height, resolution, origin, frame_id, stamp) -> None:
        """Replace the costmap by a full grid (OccupancyGrid data, row-major from the origin).

        Raises InvalidMapError for more than ``max_cells`` cells, a data length other than
        ``width * height``, a resolution that is not a finite number > 0 or a non-finite
        origin; the tracker is then unchanged.
        """
        w, h = check_cells(width, height, self.max_cells)
        res = float(resolution)
        if not (math.isfinite(res) and res > 0.0):
            raise InvalidMapError("resolution must be a finite number > 0, got %r" % (resolution,))
        org = tuple(float(v) for v in origin)
        if len(org) != 3 or not all(math.isfinite(v) for v in org):
            raise InvalidMapError("origin must be a finite (x, y, yaw), got %r" % (origin,))
        values = _int8_cells(data, w * h, "full grid").reshape(h, w)
        with self._lock:
            self._values = values
            self._resolution, self._origin, self._frame_id = res, org, frame_id
            self._stamp = stamp
            self._window, self._full, self._windows = None, True, ()
            self._merged += 1

    def apply_update(self, x, y, width, height, data, stamp) -> None:
        """Write an OccupancyGridUpdate's window ``(x, y, width, height)`` into the costmap.

        Raises InvalidMapError before any full grid, for a window outside the grid, a data
        length other than ``width * height`` or a stamp older than the costmap's; the tracker
        is then unchanged. An empty window (width or height 0) only advances the stamp.
        """
        x, y, w, h = (int(v) for v in (x, y, width, height))
        with self._lock:
            if self._values is None:
                raise InvalidMapError("costmap update before any full grid")
            rows, cols = self._values.shape
            if min(x, y, w, h) < 0 or x + w > cols or y + h > rows:
                raise InvalidMapError(
                    "update window x=%d y=%d width=%d height=%d is outside the %d x %d grid"
                    % (x, y, w, h, cols, rows)
                )
            if self._stamp is not None and stamp < self._stamp:
                raise InvalidMapError(
                    "update stamped %s is older than the costmap (%s)" % (stamp, self._stamp)
                )
            cells = _int8_cells(data, w * h, "update")
            if w and h:
                self._values[y : y + h, x : x + w] = cells.reshape(h, w)
                if not self._full:
                    self._window = merge_windows(self._window, (x, y, x + w, y + h))
                    self._windows = add_window(self._windows, (x, y, x + w, y + h))
            self._stamp = stamp
            self._merged += 1

    def take(self) -> Optional[CostmapSnapshot]:
        """The costmap as one snapshot if anything arrived since the last take, else None."""
        with self._lock:
            if not self._merged:
                return None
            snap = CostmapSnapshot(
                self._values.copy(),
                self._resolution,
                self._origin,
                self._frame_id,
                self._stamp,
                self._full,
                None if self._full else self._window,
                self._merged,
                () if self._full else self._windows,
            )
            self._window, self._full, self._merged, self._windows = None, False, 0, ()
            return snap


def _int8_cells(data, n: int, what: str) -> np.ndarray:
    """``data`` (int8 array, bytes or int sequence) as a flat int8 array of ``n`` values."""
    if isinstance(data, (bytes, bytearray)):
        arr = np.frombuffer(bytes(data), dtype=np.int8)
    else:
        arr = np.asarray(data)
    if arr.size != n:
        raise InvalidMapError(
            "%s has %d values, expected width x height = %d" % (what, arr.size, n)
        )
    if arr.dtype != np.int8:
        arr = arr.astype(np.int16)
        if arr.size and (arr.min() < -128 or arr.max() > 127):
            raise InvalidMapError("%s has values outside int8" % what)
    return np.array(arr, dtype=np.int8).reshape(-1)


def updated_planner(
    planner: Optional[PolytopePlanner],
    grid: GridMap,
    config: PlannerConfig,
    window: Optional[Tuple[int, int, int, int]] = None,
    windows=(),
) -> PolytopePlanner:
    """The planner of ``grid``, the next version of ``planner``'s grid (None: the first one).

    ``window`` bounds the changed cells (``(x0, y0, x1, y1)``, x1/y1 exclusive; None: a new
    grid, or unknown changes). The single seam between a map change and the polytope map:
    with a previous planner of the same options and grid geometry and a window, the polytope
    map and its index are updated around the window only (:meth:`PolytopePlanner.updated`,
    ``maps/incremental.py``, which rebuilds the whole map itself when it must); otherwise the
    whole map is built. ``windows`` (optional, within ``window``): the changed cells as
    separate windows, updated one after the other (the intermediate grids take the new cells
    of one window at a time), so that changes far apart do not make one large window.
    """
    if (
        planner is None
        or window is None
        or planner.config != config
        or planner.grid.shape != grid.shape
        or planner.grid.resolution != grid.resolution
        or tuple(planner.grid.origin) != tuple(grid.origin)
    ):
        return PolytopePlanner(grid, config)
    windows = list(windows) or [window]
    current, map_ms, index_ms = planner, 0.0, 0.0
    for k, w in enumerate(windows):
        x0, y0, x1, y1 = (int(v) for v in w)
        if k == len(windows) - 1:
            step = grid
        else:  # the previous grid with this window's cells as they are now
            occ, unk = current.grid.occupied.copy(), current.grid.unknown.copy()
            occ[y0:y1, x0:x1] = grid.occupied[y0:y1, x0:x1]
            unk[y0:y1, x0:x1] = grid.unknown[y0:y1, x0:x1]
            step = GridMap(occ, unk, grid.resolution, grid.origin, grid.frame_id)
        current = current.updated(step, window=(y0, x0, y1 - y0, x1 - x0))
        map_ms, index_ms = map_ms + current.map_ms, index_ms + current.index_ms
    current.map_ms, current.index_ms = map_ms, index_ms  # the whole chain
    # the certificate's clearance bound of the old grid, loosened at the windows
    grid.inherit_clearance_bound(planner.grid, windows)
    return current


def _is_full_build(planner: PolytopePlanner) -> bool:
    """Whether ``planner``'s map is a full build of its grid (not an incremental update)."""
    return planner.update is None or planner.update.full_rebuild


def _background(fn: Callable[[], None]) -> None:
    threading.Thread(target=fn, name="planner_full_rebuild", daemon=True).start()


#: the separate windows a catch-up of a rebuilt map updates at most (more: merged, see
#: :func:`add_window`)
CATCH_UP_WINDOWS = 64


class RequestActivity:
    """The requests in flight, for the schedule of the map worker (thread-safe).

    A request is *waiting* while it waits for a map version (its costmap stamp, its safety
    offset) and *planning* while it plans and answers. The worker leaves pending costmap
    updates for later while :meth:`defer_updates` says so: a request plans on a version it
    already has and none waits. They are then applied together (one snapshot,
    :meth:`CostmapTracker.take`) when the plan is done or the next request asks for them, so
    they do not compete with the plan for the interpreter; when no request is in flight,
    as they come. Updates are never put off longer than ``max_defer`` seconds (longer than
    most plans take; overlapping requests of several clients cannot starve the map, and on an
    overloaded machine, where a plan takes seconds, the backlog a request waits for stays
    small). ``on_change`` is called (outside
    the lock) when a request starts waiting and when one ends planning, so that the worker
    looks again.

    >>> activity = RequestActivity()
    >>> with activity.planning():
    ...     print(activity.defer_updates(), activity.idle())
    ...     with activity.waiting():
    ...         print(activity.defer_updates())
    True False
    False
    >>> activity.defer_updates(), activity.idle()
    (False, True)
    """

    def __init__(
        self,
        on_change: Optional[Callable[[], None]] = None,
        max_defer: float = 0.25,
        clock: Callable[[], float] = time.monotonic,
    ):
        self._lock = threading.Lock()
        self._planning = 0
        self._waiting = 0
        self._deferred_at = None  # when the worker first left the pending updates
        self._on_change = on_change
        self.max_defer = float(max_defer)
        self._clock = clock

    def defer_updates(self) -> bool:
        """Whether the worker should leave the pending costmap updates for later now (a
        request plans, none waits, and they have not waited ``max_defer`` seconds yet)."""
        with self._lock:
            if self._waiting > 0 or self._planning == 0:
                self._deferred_at = None
                return False
            now = self._clock()
            if self._deferred_at is None:
                self._deferred_at = now
            if now - self._deferred_at >= self.max_defer:
                self._deferred_at = None
                return False
            return True

    def idle(self) -> bool:
        """Whether no request is in flight (a background full rebuild may start)."""
        with self._lock:
            return self._waiting == 0 and self._planning == 0

    @contextlib.contextmanager
    def waiting(self):
        """A request waits for a map version in this block."""
        with self._lock:
            self._waiting += 1
        self._changed()
        try:
            yield
        finally:
            with self._lock:
                self._waiting -= 1

    @contextlib.contextmanager
    def planning(self):
        """A request plans (and answers) in this block."""
        with self._lock:
            self._planning += 1
        try:
            yield
        finally:
            with self._lock:
                self._planning -= 1
            self._changed()

    def _changed(self) -> None:
        if self._on_change is not None:
            self._on_change()


class FullRebuilds:
    """The periodic full rebuild of a planner made by chained incremental updates.

    Incremental updates (:func:`updated_planner`) drift slightly from a full build of the same
    grid; a full build of the current grid resets that drift. :meth:`step` is called by the
    one thread that replaces the current planner (the node's map worker), with the current
    planner, each time it runs (after a new version, or when woken): once the current map
    has taken ``every_updates`` incremental versions since the last full build, or
    ``period`` seconds have passed since then with at least one incremental version, it
    starts ``PolytopePlanner(planner.grid, planner.config)`` in the background (``spawn``;
    a daemon thread by default), which calls ``on_done`` when it is ready (the node wakes its
    worker). A later :meth:`step` hands the rebuilt planner over if the current planner is
    still the one whose grid was rebuilt (then the two maps are of the same grid). If newer
    versions overtook it and :meth:`step` was told the windows of each (``windows``), the
    rebuilt map is caught up with them in the background (:func:`updated_planner` from the
    rebuilt planner to the current grid, the windows merged), and handed over once it is of
    the current grid (a costmap changing at 10 Hz never stands still for a full build);
    otherwise (a version of unknown changes, a full grid, other options) the rebuild is
    dropped and another one, of the then current grid, starts once as many versions or
    seconds have passed again. One rebuild runs at a time; queries never wait for it (they
    go on with the current planner, which nothing modifies).

    Parameters
    ----------
    every_updates : incremental versions after which to rebuild (0: not by count).
    period : seconds after the last full build after which to rebuild a map updated since
        (0: not by time).
    clock : monotonic seconds (tests pass a fake one).
    spawn : runs a callable in the background.
    on_done : called (from the background thread) when a rebuild has finished.

    >>> from polytope_planner.maps.mapgen import demo_map
    >>> rebuilds = FullRebuilds(every_updates=1, spawn=lambda fn: fn())  # synchronous here
    >>> full = PolytopePlanner(demo_map())
    >>> rebuilds.step(full) is None  # a full build: nothing to reset
    True
    """

    def __init__(
        self,
        every_updates: int = 0,
        period: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
        spawn: Callable[[Callable[[], None]], None] = _background,
        on_done: Optional[Callable[[], None]] = None,
    ):
        if isinstance(every_updates, bool) or int(every_updates) != every_updates:
            raise InvalidParameterError(
                "every_updates must be an integer, got %r" % (every_updates,)
            )
        if int(every_updates) < 0 or not (float(period) >= 0.0):
            raise InvalidParameterError(
                "every_updates and period must be >= 0, got %r and %r" % (every_updates, period)
            )
        self.every_updates, self.period = int(every_updates), float(period)
        self._clock, self._spawn, self._on_done = clock, spawn, on_done
        self._lock = threading.Lock()
        self._current = None  # the last planner step() saw
        self._handed = None  # the last planner step() handed over (a full build, caught up)
        self._since = 0  # incremental versions since the last full build (the drift)
        self._count = 0  # versions since the schedule last started over (full build, drop)
        self._start_at = clock()  # when it last started over
        self._running = None  # the planner being rebuilt (or caught up to), while it runs
        self._result = None  # (planner rebuilt, its full build or None, error or None)
        self._behind = []  # windows of the versions after the one being rebuilt (None: unknown)
        self.started = 0  #: rebuilds started
        self.swapped = 0  #: rebuilt planners handed over
        self.caught_up = 0  #: catch-ups of a rebuilt planner with newer versions started
        self.dropped = 0  #: rebuilds overtaken by a newer version (or failed)
        self.last_error = None  #: the error of the last failed rebuild (None: none)

    @property
    def enabled(self) -> bool:
        return self.every_updates > 0 or self.period > 0.0

    @property
    def versions_since_full(self) -> int:
        """Incremental versions since the last full build (of the last planner seen)."""
        return self._since

    @property
    def running(self) -> bool:
        """Whether a rebuild is under way (or finished and not yet taken by :meth:`step`)."""
        with self._lock:
            return self._running is not None or self._result is not None

    def due(self) -> bool:
        """Whether the current planner (the last :meth:`step` saw) should be rebuilt now."""
        if not self.enabled or self._since == 0:
            return False
        if self.every_updates and self._count >= self.every_updates:
            return True
        return bool(self.period) and self._clock() - self._start_at >= self.period

    def _start_over(self, drift_reset: bool) -> None:
        if drift_reset:
            self._since = 0
        self._count, self._start_at = 0, self._clock()

    def step(
        self, planner: Optional[PolytopePlanner], windows=None, may_start: bool = True
    ) -> Optional[PolytopePlanner]:
        """``planner`` is the current one: returns the full build to replace it with when one
        is ready for its grid, else None; starts a rebuild when one is due and ``may_start``
        (the node: no request in flight).

        ``windows``: the cells that changed from the previous version to ``planner`` (``(x0,
        y0, x1, y1)`` windows, as :func:`updated_planner` takes them; None: unknown), read
        when ``planner`` is a new version; with them an overtaken rebuild is caught up
        instead of dropped. The caller makes the returned planner current and calls
        :meth:`step` with it (which counts it as a full build)."""
        if planner is None:
            return None
        if planner is not self._current:  # a new version
            self._current = planner
            handed, self._handed = self._handed is planner, None
            if handed or _is_full_build(planner):
                self._start_over(drift_reset=True)
            else:
                self._since += 1
                self._count += 1
            with self._lock:
                busy = self._running is not None or self._result is not None
            if busy and self._behind is not None and not handed:
                if windows is None or _is_full_build(planner):
                    self._behind = None  # cannot be caught up: dropped when it comes
                else:
                    self._behind.extend(tuple(int(v) for v in w) for w in windows)
        with self._lock:
            result, self._result = self._result, None
        if result is not None:
            source, rebuilt, error = result
            if error is None and source is planner:
                self.swapped += 1
                self._handed = rebuilt
                return rebuilt
            if error is None and self._behind and _compatible(rebuilt, planner):
                self._catch_up(rebuilt, planner)
                return None
            self.dropped += 1  # overtaken or failed: again after as many versions or seconds
            if error is not None:
                self.last_error = error
            self._start_over(drift_reset=False)
        if may_start and self.due() and not self.running:
            self._start(planner)
        return None

    def _run(self, planner: PolytopePlanner, build: Callable[[], PolytopePlanner]) -> None:
        with self._lock:
            self._running = planner
        self._behind = []

        def job():
            rebuilt, error = None, None
            try:
                rebuilt = build()
            except Exception as exc:  # noqa: BLE001 - reported by step(), never raised here
                error = exc
            with self._lock:
                self._running, self._result = None, (planner, rebuilt, error)
            if self._on_done is not None:
                self._on_done()

        self._spawn(job)

    def _start(self, planner: PolytopePlanner) -> None:
        self.started += 1
        self._run(planner, lambda: PolytopePlanner(planner.grid, planner.config))

    def _catch_up(self, rebuilt: PolytopePlanner, planner: PolytopePlanner) -> None:
        """Update ``rebuilt`` (a full build of an older version) to ``planner``'s grid in the
        background, through the windows of the versions since."""
        merged = ()
        for w in self._behind:
            merged = add_window(merged, w, limit=CATCH_UP_WINDOWS)
        total = None
        for w in merged:
            total = merge_windows(total, w)
        self.caught_up += 1
        self._run(
            planner, lambda: updated_planner(rebuilt, planner.grid, planner.config, total, merged)
        )


def _compatible(rebuilt: PolytopePlanner, planner: PolytopePlanner) -> bool:
    """Whether ``rebuilt`` can be updated to ``planner``'s grid (same options and geometry)."""
    a, b = rebuilt.grid, planner.grid
    return (
        rebuilt.config == planner.config
        and a.shape == b.shape
        and a.resolution == b.resolution
        and tuple(a.origin) == tuple(b.origin)
    )
