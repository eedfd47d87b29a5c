"""Benchmark of the polytope map construction on the shared maps.

For each map (map_server maps, the MovingAI room map at 0.5 m/cell, the package's demo map):
build the polytope map ``--runs`` times at the safety offset 0.2 m (defaults otherwise) and
report the median wall time of the whole build and of each step, the number of polytopes /
portals / regions, and the coverage:

- ``cov poly``: covered area / area of the eroded free polygon (1 when the partition tiles it);
- ``cov grid``: covered area / area of the cells whose centre is at least o_p from every
  obstacle cell square (exact distance, outside of the map = obstacle): how much of the free
  space eroded *on the grid* the polytopes keep (mitre corners, RDP and the half-cell at
  diagonal contacts are the losses);
- ``pts grid``: fraction of those cell centres that lie in a polytope;
- ``min clr``: smallest clearance of the sampled polytope points (edges every 1/4 cell and
  interior points) to the obstacle cells, in cells, relative to o_p (``-0.69`` = o_p - 0.69 cell).

A second table compares the decompositions ("hm" is the default) and the join styles.

    build/venv/bin/python benchmark/bench_polytope_map.py --out benchmark/bench_polytope_map.md
"""

import argparse
import math
import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))

from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml, load_movingai_map  # noqa: E402
from polytope_planner.maps.mapgen import demo_map  # noqa: E402
from polytope_planner.testing.clearance import (  # noqa: E402
    min_clearance_cells,
    obstacle_mask,
    sample_points,
    to_cells,
)
from polytope_planner.testing.shared_maps import MAPS_DIR, MOVINGAI_MAPS, SHARED_MAPS  # noqa: E402

MAPS = (
    list(SHARED_MAPS.items())
    + [("movingai_32room_000 (0.5 m/cell)", MOVINGAI_MAPS["movingai_room_32room_000"])]
    + [("demo_map", None)]
)
#: MovingAI cells are abstract; at 0.5 m/cell the one-cell doors stay open at o_p = 0.2 m
MOVINGAI_RES = 0.5
TARGET_MS = {
    "tb3_world": 30,
    "aws_bookstore": 60,
    "willow_2010": 150,
    "nav2_planner_bench_100by100_20": 400,
}
#: the build steps, in the order the builder times them (its timings_ms keys but "total")
STEPS = [k for k in build_polytope_map(demo_map()).timings_ms if k != "total"]


def load(maps_dir, rel):
    if rel is None:
        return demo_map()
    path = os.path.join(maps_dir, rel)
    if rel.endswith(".map"):
        return load_movingai_map(path, resolution=MOVINGAI_RES)
    return load_map_yaml(path)


def grid_eroded_cells(grid, offset):
    """Centres (world) of the cells whose exact clearance is >= offset (outside = obstacle)."""
    import cv2

    obst = obstacle_mask(grid)
    free = np.pad(~obst, 1, constant_values=False).astype(np.uint8)
    edt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    need = offset / grid.resolution
    rows, cols = np.nonzero(edt >= need + 0.5)  # candidates (clearance <= edt - 0.5)
    centres = np.column_stack([cols + 0.5, rows + 0.5])
    clr = min_clearance_cells(obst, centres, need)
    return grid.cells_to_world(centres[clr >= need])


def point_coverage(pm, pts):
    import shapely

    geoms = np.array([shapely.Polygon(p.vertices) for p in pm.polytopes], dtype=object)
    hit, _ = shapely.STRtree(geoms).query(shapely.points(pts), predicate="intersects")
    return len(np.unique(hit)) / max(len(pts), 1)


def bench(grid, opts, runs):
    build_polytope_map(grid, opts)  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        c0 = time.process_time()
        pm = build_polytope_map(grid, opts)
        times.append((time.perf_counter() - t0) * 1e3)
        pm.timings_ms["wall"] = times[-1]
        pm.timings_ms["cpu"] = (time.process_time() - c0) * 1e3
        yield pm


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--offset", type=float, default=0.2)
    ap.add_argument(
        "--maps",
        default=MAPS_DIR,
    )
    ap.add_argument("--out", default=None)
    ap.add_argument("--no-compare", action="store_true", help="skip the decomposition table")
    args = ap.parse_args()

    lines = ["# Polytope map construction benchmark", ""]
    cmd = "build/venv/bin/python benchmark/bench_polytope_map.py --runs %d" % args.runs
    if args.out:
        cmd += " --out %s" % os.path.relpath(args.out, REPO)
    lines.append(
        "`%s`; %s, Python %s, %d CPU(s), load average before the run %.2f (the machine is "
        "shared with other jobs: times are wall times and indicative)."
        % (cmd, platform.machine(), platform.python_version(), os.cpu_count(), os.getloadavg()[0])
    )
    lines.append("")
    lines.append(
        "Safety offset o_p = %.2f m, RDP tolerances half a cell (outer and inner), mitre "
        "joins, decomposition `hm` (constrained Delaunay triangulation + Hertel-Mehlhorn, "
        "strictly convex merges, longest diagonal first). Median of %d builds after one "
        "warm-up (`median ms` wall time, `cpu ms` process CPU time, less sensitive to the other "
        "jobs); step columns are medians of the per-step wall times (ms)."
        % (args.offset, args.runs)
    )
    lines.append("")
    head = (
        "| map | cells | res m | polytopes | portals | regions | median ms | cpu ms | target | "
        "cov poly | cov grid | pts grid | min clr (cells - o_p) | " + " | ".join(STEPS) + " |"
    )
    lines.append(head)
    lines.append(
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * len(STEPS)
    )
    opts = MapBuildOptions(safety_offset=args.offset)
    grids = {}
    for name, rel in MAPS:
        try:
            grid = load(args.maps, rel)
        except Exception as exc:  # missing map: report and go on
            lines.append("| %s | missing: %s |" % (name, exc))
            continue
        grids[name] = grid
        pms = list(bench(grid, opts, args.runs))
        pm = pms[-1]
        wall = float(np.median([p.timings_ms["wall"] for p in pms]))
        steps = [float(np.median([p.timings_ms.get(s, 0.0) for p in pms])) for s in STEPS]
        centres = grid_eroded_cells(grid, args.offset)
        ero_grid = len(centres) * grid.resolution**2
        pts = sample_points(pm, 0.25 * grid.resolution)
        clr = min_clearance_cells(
            obstacle_mask(grid), to_cells(grid, pts), args.offset / grid.resolution + 1.0
        )
        st = pm.stats
        target = TARGET_MS.get(name)
        lines.append(
            "| %s | %dx%d | %.3g | %d | %d | %d | %.1f | %.1f | %s | %.6f | %.4f | %.4f | %+.3f "
            "| %s |"
            % (
                name,
                grid.width,
                grid.height,
                grid.resolution,
                st["n_polytopes"],
                st["n_portals"],
                st["n_regions"],
                wall,
                float(np.median([p.timings_ms["cpu"] for p in pms])),
                ("<= %d" % target) if target else "-",
                st["coverage_ratio"],
                st["covered_area"] / ero_grid if ero_grid > 0 else float("nan"),
                point_coverage(pm, centres),
                float(clr.min()) - args.offset / grid.resolution,
                " | ".join("%.1f" % s for s in steps),
            )
        )
        print(lines[-1], flush=True)

    if not args.no_compare:
        lines += [
            "",
            "## Decompositions and join styles",
            "",
            "Same offset; median build ms and polytope count per variant "
            "(`hm` + `mitre` is the default).",
            "",
        ]
        variants = [("hm", "mitre"), ("triangles", "mitre"), ("hm", "round")]
        lines.append("| map | " + " | ".join("%s/%s polytopes | ms" % v for v in variants) + " |")
        lines.append("|---|" + "---:|---:|" * len(variants))
        for name, grid in grids.items():
            cells = []
            for dec, join in variants:
                o = MapBuildOptions(safety_offset=args.offset, decomposition=dec, join_style=join)
                pms = list(bench(grid, o, max(3, args.runs // 2)))
                cells.append(
                    "%d | %.1f" % (len(pms[-1]), np.median([p.timings_ms["wall"] for p in pms]))
                )
            lines.append("| %s | %s |" % (name, " | ".join(cells)))
            print(lines[-1], flush=True)
    lines += [
        "",
        "Notes: `cov grid` compares an area with a number of cells times the cell area, so "
        "it can exceed 1 through the discretisation; `pts grid` (fraction of the cell centres "
        "with clearance >= o_p that lie in a polytope) is the sharper figure. Its losses are "
        "the RDP tolerance, half a cell at diagonal contacts of obstacle cells and the mitre "
        "corners. `min clr` is always >= -(rdp + 0.21) cell = -0.71 cell here (the "
        "requirement is >= -1 cell). Figures for o_p = %.2f m (%s cells at 0.05 m, %s at 0.10 m)."
        % (args.offset, _fmt(args.offset / 0.05), _fmt(args.offset / 0.1)),
    ]
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    print(text)


def _fmt(x):
    return ("%d" % x) if math.isclose(x, round(x)) else ("%.2f" % x)


if __name__ == "__main__":
    main()
