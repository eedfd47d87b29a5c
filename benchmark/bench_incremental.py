"""Benchmark of the incremental polytope map (maps/incremental.py) against full builds.

For each shared map: ``--edits`` random 1 m x 1 m boxes (centred on a random free cell,
clipped to the map), each added (the cells become occupied) and then removed (the map as it
was), every update starting from the previous update's map (and its arrays), as a live
costmap under move_base would; each update is followed by the update of the query index
(``MapIndex.updated``, as ``PolytopePlanner.updated`` does it) and, in the same process, by a
full build of the same grid (``build_polytope_map``), so that both see the same load.
Reported: the median and 95th percentile wall and CPU time of the map updates, the index
updates and their sum per window, and of the full builds, their ratio,
the polytope count, how many polytopes an update rebuilt (old ones removed / new ones made,
medians), how many updates fell back to a full build, the median of each update step, and
the coverage of the exact eroded free space (``testing/exact_free_space.py``, lower bound) of
the last chained map and of a full build of the same (original) grid.

    build/venv/bin/python benchmark/bench_incremental.py --out benchmark/bench_incremental.md
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))
sys.path.insert(0, HERE)

from bench_common import machine_line  # noqa: E402

from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import GridMap, load_map_yaml  # noqa: E402
from polytope_planner.maps.incremental import update_polytope_map  # noqa: E402
from polytope_planner.planner import MapIndex  # noqa: E402
from polytope_planner.testing.exact_free_space import (  # noqa: E402
    coverage,
    exact_free_space,
    polytope_union,
)
from polytope_planner.testing.shared_maps import MAPS_DIR, SHARED_MAPS  # noqa: E402

MAPS = ["tb3_world", "aws_bookstore", "aws_small_house", "nav2_depot", "willow_2010"]
#: the update steps, in the order the update times them
STEPS = [
    "touched",
    "free_space",
    "merge",
    "partition",
    "seam",
    "regions",
    "output",
    "stats",
    "arrays",
]
#: target of a 1 m x 1 m change on willow_2010 (ms)
TARGET_MS = 10.0


def boxes(grid, n, rng, size_m=1.0):
    """``n`` windows (row0, col0, rows, cols) of ``size_m`` square around random free cells."""
    h, w = grid.shape
    k = max(1, int(round(size_m / grid.resolution)))
    free = np.argwhere(~(grid.occupied | grid.unknown))
    out = []
    for r, c in free[rng.choice(len(free), size=n, replace=len(free) < n)]:
        r0, c0 = max(0, min(h - k, int(r) - k // 2)), max(0, min(w - k, int(c) - k // 2))
        out.append((r0, c0, k, k))
    return out


def with_box(grid, win):
    occ = grid.occupied.copy()
    r0, c0, nr, nc = win
    occ[r0 : r0 + nr, c0 : c0 + nc] = True
    return GridMap(occ, grid.unknown, grid.resolution, grid.origin, grid.frame_id)


def pct(v, q):
    return float(np.percentile(np.asarray(v, dtype=float), q)) if len(v) else float("nan")


def run_map(name, n_edits, seed, opts, check):
    grid = load_map_yaml(os.path.join(MAPS_DIR, SHARED_MAPS[name]))
    rng = np.random.default_rng(seed)
    pm = build_polytope_map(grid, opts)  # warm-up and the starting map
    n0 = len(pm.polytopes)
    arrays = None
    index = MapIndex(pm)
    idx, idx_cpu, tot, tot_cpu = [], [], [], []
    upd, full, removed, made, fallbacks, reasons = [], [], [], [], 0, []
    upd_cpu, full_cpu, by_kind = [], [], {"add": [], "remove": []}
    steps = {k: [] for k in STEPS}
    g = grid
    for win in boxes(grid, n_edits, rng):
        for kind, new in (("add", with_box(grid, win)), ("remove", grid)):
            t, c = time.perf_counter(), time.process_time()
            up = update_polytope_map(pm, g, new, opts, window=win, arrays=arrays)
            upd.append(1e3 * (time.perf_counter() - t))
            upd_cpu.append(1e3 * (time.process_time() - c))
            by_kind[kind].append(upd[-1])
            # the index of the new map, as PolytopePlanner.updated makes it
            t, c = time.perf_counter(), time.process_time()
            index = index.updated(up) if not up.full_rebuild else MapIndex(up.polytope_map)
            idx.append(1e3 * (time.perf_counter() - t))
            idx_cpu.append(1e3 * (time.process_time() - c))
            tot.append(upd[-1] + idx[-1])
            tot_cpu.append(upd_cpu[-1] + idx_cpu[-1])
            t, c = time.perf_counter(), time.process_time()
            build_polytope_map(new, opts)
            full.append(1e3 * (time.perf_counter() - t))
            full_cpu.append(1e3 * (time.process_time() - c))
            if up.full_rebuild:
                fallbacks += 1
                reasons.append(up.reason)
            else:
                removed.append(int(np.count_nonzero(up.kept < 0)))
                made.append(up.n_rebuilt)
                for k in STEPS:
                    steps[k].append(up.timings_ms.get(k, 0.0))
            pm, g, arrays = up.polytope_map, new, up.arrays
    row = {
        "map": name,
        "cells": "%dx%d" % (grid.shape[1], grid.shape[0]),
        "res": grid.resolution,
        "polytopes": n0,
        "updates": len(upd),
        "fallbacks": fallbacks,
        "reasons": sorted(set(reasons)),
        "upd_med": pct(upd, 50),
        "upd_p95": pct(upd, 95),
        "upd_cpu": pct(upd_cpu, 50),
        "upd_cpu_p95": pct(upd_cpu, 95),
        "idx_med": pct(idx, 50),
        "idx_p95": pct(idx, 95),
        "idx_cpu": pct(idx_cpu, 50),
        "idx_cpu_p95": pct(idx_cpu, 95),
        "tot_med": pct(tot, 50),
        "tot_p95": pct(tot, 95),
        "tot_cpu": pct(tot_cpu, 50),
        "tot_cpu_p95": pct(tot_cpu, 95),
        "add_med": pct(by_kind["add"], 50),
        "remove_med": pct(by_kind["remove"], 50),
        "full_cpu": pct(full_cpu, 50),
        "full_med": pct(full, 50),
        "full_p95": pct(full, 95),
        "removed": pct(removed, 50),
        "made": pct(made, 50),
        "steps": {k: pct(v, 50) for k, v in steps.items()},
        "final_polytopes": len(pm.polytopes),
    }
    if check:
        efs = exact_free_space(grid, opts.safety_offset, opts.unknown_as_obstacle)
        row["cov_inc"] = coverage(polytope_union(pm, grid), efs)[0]
        row["cov_full"] = coverage(polytope_union(build_polytope_map(grid, opts), grid), efs)[0]
    return row


def report(rows, argv, load):
    lines = ["# Incremental polytope map benchmark", ""]
    lines.append(machine_line("bench_incremental.py", argv).rstrip())
    lines.append("")
    lines.append(
        "Load average before the run %.2f (the machine is shared: wall times are indicative; "
        "each update and the full build of the same grid are timed one after the other)." % load
    )
    lines.append("")
    lines.append(
        "Random 1 m x 1 m boxes, each added and then removed (2 updates per box), every update "
        "on the previous update's map, default options (o_p = 0.2 m, `free_space: exact`). "
        "`rebuilt` = old polytopes removed / new ones made per update (medians); `cpu ms` = "
        "process CPU time (less sensitive to the other jobs); an added box is cut out of the "
        "polytopes it touches, a removed one rebuilds the free space of its sub-grid; "
        "`fallbacks` = updates that were full builds; `cov` = lower bound of the covered share "
        "of the exact eroded free space after the last update, and of a full build of the same "
        "grid. Target on willow_2010: <= %g ms." % TARGET_MS
    )
    lines.append("")
    head = (
        "| map | cells | res m | polytopes | updates | fallbacks | rebuilt | update median ms | "
        "update p95 ms | update cpu ms | add / remove median ms | full median ms | full p95 ms | "
        "full cpu ms | speed-up (medians) | cov incremental | cov full |"
    )
    lines += [head, "|---|" + "---:|" * 16]
    for r in rows:
        lines.append(
            "| %s | %s | %g | %d | %d | %d | %.0f / %.0f | %.1f | %.1f | %.1f | %.1f / %.1f "
            "| %.0f | %.0f | %.0f | %.0fx | %s | %s |"
            % (
                r["map"],
                r["cells"],
                r["res"],
                r["polytopes"],
                r["updates"],
                r["fallbacks"],
                r["removed"],
                r["made"],
                r["upd_med"],
                r["upd_p95"],
                r["upd_cpu"],
                r["add_med"],
                r["remove_med"],
                r["full_med"],
                r["full_p95"],
                r["full_cpu"],
                r["full_med"] / r["upd_med"],
                "%.4f" % r["cov_inc"] if "cov_inc" in r else "-",
                "%.4f" % r["cov_full"] if "cov_full" in r else "-",
            )
        )
    lines += [
        "",
        "## Map and index per window (ms; wall / CPU, median and p95)",
        "",
        "`map`: `update_polytope_map`; `index`: `MapIndex.updated` on its result (a fresh "
        "`MapIndex` after a full build), as `PolytopePlanner.updated` does; `total`: their "
        "sum per update. Target on willow_2010: total <= %g ms." % TARGET_MS,
        "",
        "| map | map median | map p95 | map cpu median | map cpu p95 | index median | index p95 "
        "| index cpu median | index cpu p95 | total median | total p95 | total cpu median "
        "| total cpu p95 |",
        "|---|" + "---:|" * 12,
    ]
    for r in rows:
        lines.append(
            "| %s | " % r["map"]
            + " | ".join(
                "%.1f" % r[k]
                for k in (
                    "upd_med",
                    "upd_p95",
                    "upd_cpu",
                    "upd_cpu_p95",
                    "idx_med",
                    "idx_p95",
                    "idx_cpu",
                    "idx_cpu_p95",
                    "tot_med",
                    "tot_p95",
                    "tot_cpu",
                    "tot_cpu_p95",
                )
            )
            + " |"
        )
    lines += ["", "## Update steps (median ms of the local updates)", ""]
    lines.append("| map | " + " | ".join(STEPS) + " |")
    lines.append("|---|" + "---:|" * len(STEPS))
    for r in rows:
        lines.append(
            "| %s | " % r["map"] + " | ".join("%.1f" % r["steps"][k] for k in STEPS) + " |"
        )
    lines += [
        "",
        "`free_space`: the exact eroded free space of the sub-grid around a removed box (the "
        "change grown twice by the margin, 34 x 34 cells at 0.1 m, 52 x 52 at 0.05 m), or the "
        "added box's cells grown by o_p; `output`: the new map's lists (stable indices: the "
        "kept polytopes and portals stay at their index, the new ones fill the freed slots, "
        "so only the new items and the few moved ones are new objects); `stats`: the primary "
        "region, the stats and the new map object; `arrays`: the flat arrays of the new map "
        "for the next update (and, on a map's first update, the old map's).",
    ]
    notes = [r for r in rows if r["reasons"]]
    if notes:
        lines += ["", "Fallback reasons:", ""]
        for r in notes:
            lines.append("- %s: %s" % (r["map"], "; ".join(r["reasons"])))
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--edits", type=int, default=20, help="boxes per map (2 updates each)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maps", nargs="*", default=MAPS)
    ap.add_argument("--no-check", action="store_true", help="skip the coverage (slow)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    opts = MapBuildOptions()
    rows = []
    for name in args.maps:
        if not os.path.exists(os.path.join(MAPS_DIR, SHARED_MAPS[name])):
            print("skipping %s: not found in %s" % (name, MAPS_DIR))
            continue
        row = run_map(name, args.edits, args.seed, opts, not args.no_check)
        print(
            "%s: update %.1f / %.1f ms (median / p95), index %.1f / %.1f ms, total cpu %.1f / "
            "%.1f ms, full %.0f / %.0f ms, fallbacks %d"
            % (
                name,
                row["upd_med"],
                row["upd_p95"],
                row["idx_med"],
                row["idx_p95"],
                row["tot_cpu"],
                row["tot_cpu_p95"],
                row["full_med"],
                row["full_p95"],
                row["fallbacks"],
            )
        )
        rows.append(row)
    text = report(rows, sys.argv[1:], load)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    print(text)


if __name__ == "__main__":
    main()
