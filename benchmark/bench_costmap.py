"""Benchmark of following a costmap (bspline_path_planner_node's ``map_source: costmap``).

For each map: its cells as costmap_2d costs (254 on the obstacles, 255 unknown, 0 free, as an
OccupancyGrid with costmap_2d's values), then the node's steps without ROS
(``polytope_planner.ros.costmap``): a full grid (``CostmapTracker.set_full`` + ``take``), one
window update (a 0.6 m box of lethal cells at a free cell near the map's centre:
``apply_update`` + ``take``), the snapshot's GridMap (``to_gridmap``) and the new planner from
the seam ``updated_planner`` (a full build today; an incremental update would replace it).
Also the size of the update against the full grid (what travels per version) and the time to
apply 20 such updates before one snapshot (they are merged into one rebuild). Median of
``--runs`` runs, wall ms. Prints a Markdown table; ``--out`` writes it too.

    build/venv/bin/python benchmark/bench_costmap.py --out benchmark/bench_costmap.md
"""

import argparse
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))
sys.path.insert(0, HERE)

from bench_common import MAPS, SHORT, load_map  # noqa: E402

from polytope_planner.planner import PlannerConfig  # noqa: E402
from polytope_planner.ros.costmap import (  # noqa: E402
    COST_LETHAL,
    COST_NO_INFORMATION,
    CostmapTracker,
    translate_costs,
    updated_planner,
)

BOX = 0.6  # m


def _ms(fn, runs):
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(out))


def bench_map(name, grid, runs):
    costs = np.zeros(grid.occupied.shape, dtype=np.uint8)
    costs[grid.occupied] = COST_LETHAL
    costs[grid.unknown] = COST_NO_INFORMATION
    values = translate_costs(costs)
    h, w = values.shape
    res, origin = grid.resolution, tuple(grid.origin)
    free = np.argwhere(~grid.occupied)
    r, c = free[np.argmin(np.hypot(free[:, 0] - h / 2, free[:, 1] - w / 2))]
    n = max(1, int(round(BOX / res)))
    r0, c0 = max(0, r - n // 2), max(0, c - n // 2)
    r1, c1 = min(h, r0 + n), min(w, c0 + n)
    box = np.full((r1 - r0) * (c1 - c0), 100, dtype=np.int8)

    tracker = CostmapTracker()
    config = PlannerConfig()

    def full():
        tracker.set_full(values.ravel(), w, h, res, origin, "map", stamp=0)
        return tracker.take()

    full_ms = _ms(full, runs)
    snap = full()
    planner = updated_planner(None, snap.to_gridmap(), config)
    stamp = [1]

    def update():
        stamp[0] += 1
        tracker.apply_update(c0, r0, c1 - c0, r1 - r0, box, stamp=stamp[0])
        return tracker.take()

    update_ms = _ms(update, runs)
    snap = update()
    grid_ms = _ms(snap.to_gridmap, runs)
    boxed = snap.to_gridmap()
    rebuild_ms = _ms(lambda: updated_planner(planner, boxed, config, snap.window), runs)

    def twenty():
        for _ in range(20):
            stamp[0] += 1
            tracker.apply_update(c0, r0, c1 - c0, r1 - r0, box, stamp=stamp[0])
        return tracker.take()

    twenty_ms = _ms(twenty, runs)
    return {
        "map": SHORT.get(name, name),
        "cells": "%dx%d" % (w, h),
        "full_kb": values.nbytes / 1024.0,
        "update_cells": box.size,
        "full_ms": full_ms,
        "update_ms": update_ms,
        "twenty_ms": twenty_ms,
        "grid_ms": grid_ms,
        "rebuild_ms": rebuild_ms,
        "polytopes": len(planner.pmap),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--maps", nargs="*", default=None, help="map names (default: all found)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    rows = []
    for name in args.maps or list(MAPS):
        grid = load_map(name)
        if grid is None or MAPS[name][0] == "random":
            continue
        rows.append(bench_map(name, grid, args.runs))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# Costmap following benchmark",
        "",
        "`build/venv/bin/python benchmark/bench_costmap.py --runs %d%s`; %s, Python %s, "
        "%d CPU(s), load average before the run %.2f (shared machine: indicative wall times)."
        % (
            args.runs,
            " --out " + os.path.relpath(args.out, REPO) if args.out else "",
            platform.machine(),
            platform.python_version(),
            os.cpu_count() or 0,
            load,
        ),
        "",
        "Each map as a costmap (254 obstacles, 255 unknown), then the node's steps without ROS: "
        "a full grid into the tracker and out as a snapshot (`full`), one OccupancyGridUpdate "
        "of a %.1f m lethal box near the centre (`update`), 20 such updates merged into one "
        "snapshot (`20 updates`), the snapshot's GridMap (`grid`) and the planner from the seam "
        "`updated_planner` (`rebuild`: a full polytope-map build today, which an incremental "
        "update would replace). `full KiB` / `update cells`: what travels for a full grid / "
        "for the update. Median of %d runs, ms." % (BOX, args.runs),
        "",
        "| map | cells | polytopes | full KiB | update cells | full ms | update ms | "
        "20 updates ms | grid ms | rebuild ms |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            "| %(map)s | %(cells)s | %(polytopes)d | %(full_kb).0f | %(update_cells)d | "
            "%(full_ms).2f | %(update_ms).3f | %(twenty_ms).2f | %(grid_ms).2f | "
            "%(rebuild_ms).1f |" % r
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
