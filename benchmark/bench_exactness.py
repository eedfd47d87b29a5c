"""How close the planner's corridors and paths come to the exact optimum with clearance o_p.

For each map (the shared maps and generated SLAM-like maps, :mod:`polytope_planner.maps.
slamgen`), at the safety offset ``--offset`` (0.2 m) and the default options:

- the polytope map's coverage of the exact eroded free space and the passages it loses
  (:mod:`polytope_planner.testing.exact_free_space`: every obstacle cell square grown by a
  disc of radius o_p, bracketed by GEOS buffers);
- ``--pairs`` seeded start/goal pairs drawn uniformly in the largest component of the exact
  eroded free space (1 cm inside it), each planned with :class:`~polytope_planner.planner.
  PolytopePlanner` and measured against the exact shortest path
  (:class:`~polytope_planner.testing.exact_oracle.ExactOracle`: tangents and arcs around the
  obstacle squares, with clearance o_p + 0.5 mm so that gaps narrower than 1 mm, which a polytope
  map may close, count as closed: :data:`GAP`): the corridor (the sequence's shortest
  polyline) and the path length over the optimum, the largest heading change of the path
  over any 0.05 m of it, its smallest exact clearance, and how often the planner moved a
  start or goal (by more than 1 mm) or failed.

Ratios are over the pairs that were planned without moving an end point.

    build/venv/bin/python benchmark/bench_exactness.py --pairs 30 --out benchmark/bench_exactness.md
"""

import argparse
import math
import os
import platform
import sys
import time

import numpy as np
import shapely

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))

from polytope_planner.errors import PolytopePlannerError  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml  # noqa: E402
from polytope_planner.maps.slamgen import slam_like_map  # noqa: E402
from polytope_planner.options import MapBuildOptions  # noqa: E402
from polytope_planner.path.sampling import sample_path  # noqa: E402
from polytope_planner.planner import PlannerConfig, PolytopePlanner  # noqa: E402
from polytope_planner.testing import exact_free_space as efs_mod  # noqa: E402
from polytope_planner.testing.exact_oracle import ExactOracle  # noqa: E402
from polytope_planner.testing.shared_maps import MAPS_DIR, SHARED_MAPS  # noqa: E402

GENERATED = ["slam_office_0", "slam_house_0", "slam_warehouse_0"]
#: (m) gaps narrower than this count as closed (the issue allows losing them): the oracle's
#: paths keep ``offset + GAP / 2`` from the obstacles (their lengths change by < 1e-4 relative)
GAP = 0.001
#: the heading-change window (m) and the sampling step of the path (m)
WINDOW = 0.05
STEP = 0.0025


def load(name):
    if name.startswith("slam_"):
        _, kind, seed = name.split("_")
        return slam_like_map(kind, seed=int(seed))
    path = os.path.join(MAPS_DIR, SHARED_MAPS[name])
    return load_map_yaml(path) if os.path.exists(path) else None


def draw_pairs(grid, efs, count, seed):
    """Start/goal pairs in the largest component of the exact eroded free space, 1 cm in."""
    parts = shapely.get_parts(efs.inner)
    big = parts[int(np.argmax(shapely.area(parts)))]
    core = shapely.buffer(big, -0.01 / grid.resolution)
    shapely.prepare(core)
    x0, y0, x1, y1 = core.bounds
    rng = np.random.default_rng(seed)
    pts = []
    while len(pts) < 2 * count:
        c = rng.uniform([x0, y0], [x1, y1], (512, 2))
        pts += list(c[shapely.contains_xy(core, c[:, 0], c[:, 1])])
    world = grid.cells_to_world(np.array(pts[: 2 * count]))
    return [(world[2 * i], world[2 * i + 1]) for i in range(count)]


def max_heading_change(points, window=WINDOW):
    """Largest change of the chord heading over any ``window`` of arc length (degrees)."""
    d = np.diff(points, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    keep = seg > 1e-12
    d, seg = d[keep], seg[keep]
    if len(d) < 2:
        return 0.0
    yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    s = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    worst = 0.0
    j = 0
    # sliding window over the (monotone) arc length: max - min of the unwrapped heading
    for i in range(len(yaw)):
        while j + 1 < len(yaw) and s[j + 1] - s[i] <= window:
            j += 1
        if j > i:
            w = yaw[i : j + 1]
            worst = max(worst, float(w.max() - w.min()))
    return math.degrees(worst)


def polyline_length(p):
    p = np.asarray(p, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def stats(v):
    v = np.asarray([x for x in v if np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return "-"
    return "%.3f / %.3f / %.3f" % (np.median(v), np.percentile(v, 95), v.max())


def bench_map(name, grid, args):
    opts = MapBuildOptions(safety_offset=args.offset, free_space=args.free_space)
    t = time.perf_counter()
    planner = PolytopePlanner(grid, PlannerConfig(map=opts))
    build_ms = (time.perf_counter() - t) * 1e3
    planner.warm_up()
    efs = efs_mod.exact_free_space(grid, args.offset)
    union = efs_mod.polytope_union(planner.pmap, grid)
    cov = efs_mod.coverage(union, efs)
    min_region = 4.0  # cells^2: the builder's default min_region_area drops smaller regions
    lost = efs_mod.passages(union, efs, 0.001 / grid.resolution, min_area=min_region)
    oracle = ExactOracle(grid, args.offset + 0.5 * GAP)
    corridor, path_r, turn, clear, query = [], [], [], [], []
    pairs = []  # (path / optimum, pair number, start, goal, corridor / optimum, curvature ok)
    moved = failed = no_optimum = bent = 0
    for i, (s, g) in enumerate(draw_pairs(grid, efs, args.pairs, args.seed)):
        opt = oracle.distance(s, g)
        if opt is None:
            no_optimum += 1
            continue
        t = time.perf_counter()
        try:
            res = planner.plan(s, g, **args.path_kw)
        except PolytopePlannerError:
            failed += 1
            continue
        query.append((time.perf_counter() - t) * 1e3)
        path = res.path
        pts = sample_path(path.bezier_points, path.degree, STEP)[0]
        turn.append(max_heading_change(pts))
        bent += not path.curvature_ok
        if args.bent and not path.curvature_ok:
            print(
                "  %s pair %d above the bound: start (%.4f, %.4f) goal (%.4f, %.4f): %s"
                % (name, i, s[0], s[1], g[0], g[1], path.curvature_reason)
            )
        clear.append(float(np.min(oracle.clearance(pts))))
        if np.linalg.norm(res.start_used - s) > 1e-3 or np.linalg.norm(res.goal_used - g) > 1e-3:
            moved += 1
            continue
        if opt > 1e-9:
            corridor.append(polyline_length(res.sequence.polyline) / opt)
            path_r.append(path.length / opt)
            pairs.append((path_r[-1], i, s, g, corridor[-1], path.curvature_ok))
    for ratio, i, s, g, c, ok in sorted(pairs, key=lambda p: p[0], reverse=True)[: args.worst]:
        print(
            "  %s pair %d: path / optimum %.4f, corridor / optimum %.4f, curvature %s, "
            "start (%.4f, %.4f) goal (%.4f, %.4f)"
            % (name, i, ratio, c, "ok" if ok else "above bound", s[0], s[1], g[0], g[1])
        )
    return {
        "name": name,
        "cells": "%dx%d" % (grid.shape[1], grid.shape[0]),
        "polytopes": len(planner.pmap.polytopes),
        "build_ms": build_ms,
        "coverage": cov,
        "lost": lost,
        "corridor": stats(corridor),
        "path": stats(path_r),
        "turn": "%.1f / %.1f" % (np.median(turn), np.max(turn)) if turn else "-",
        "clearance": min(clear) if clear else float("nan"),
        "moved": moved,
        "bent": bent,
        "failed": failed,
        "no_optimum": no_optimum,
        "query_ms": float(np.median(query)) if query else float("nan"),
        "planned": len(query),
    }


def table(rows, args):
    out = [
        "# Exactness against the exact optimum",
        "",
        "`build/venv/bin/python benchmark/bench_exactness.py --pairs %d --seed %d --offset %.2f"
        " --free-space %s%s`; %s, Python %s, %d CPU(s), load average before the run %.2f."
        % (
            args.pairs,
            args.seed,
            args.offset,
            args.free_space,
            " --path " + " ".join(args.path) if args.path else "",
            platform.machine(),
            platform.python_version(),
            os.cpu_count() or 0,
            os.getloadavg()[0],
        ),  # fmt: skip
        "",
        "Default options but ``free_space`` and ``--path``. Coverage: area of the polytopes "
        "inside the exact eroded free space over its area (low / high bound). Lost passages: "
        "components of the exact space (shrunk by 0.5 mm, at least 4 cells) that the polytopes "
        "split or miss, holes they merge away, and the largest piece cut off (m^2). Ratios "
        "median / p95 / worst over the pairs planned without moving an end; heading change: the"
        " largest over any 0.05 m of the path, median / worst (deg); clearance: the smallest "
        "exact clearance of any path (m); above bound: paths whose certified curvature exceeds "
        "max_curvature (the result says so).",
        "",
        "| map | cells | polytopes | build ms | coverage | split / holes lost / largest cut"
        " off | corridor / optimum | path / optimum | heading change in 0.05 m | min clearance |"
        " above bound | moved | failed | no optimum | query ms |",
        "|---|---|---:|---:|---|---|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lost = r["lost"]
        res2 = r["res"] ** 2
        out.append(
            "| %s | %s | %d | %.1f | %.4f - %.4f | %d of %d / %d / %.3f | %s | %s | %s | %.3f |"
            " %d | %d | %d | %d | %.1f |"
            % (
                r["name"],
                r["cells"],
                r["polytopes"],
                r["build_ms"],
                r["coverage"][0],
                r["coverage"][1],
                lost.split,
                lost.checked,
                lost.holes_lost,
                lost.largest_cut_off * res2,
                r["corridor"],
                r["path"],
                r["turn"],
                r["clearance"],
                r["bent"],
                r["moved"],
                r["failed"],
                r["no_optimum"],
                r["query_ms"],
            )  # fmt: skip
        )
    return "\n".join(out) + "\n"


def _path_option(kv):
    key, _, text = kv.partition("=")
    try:
        value = float(text)
    except ValueError:
        value = text
    return key, value


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--offset", type=float, default=0.2)
    ap.add_argument("--free-space", default="contours", choices=("contours", "exact"))
    ap.add_argument("--maps", nargs="*", default=list(SHARED_MAPS) + GENERATED)
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--worst", type=int, default=0, help="print this many pairs of largest path / optimum"
    )
    ap.add_argument(
        "--path",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="path options of every query (PathOptions fields, e.g. intervals=length)",
    )
    ap.add_argument(
        "--bent", action="store_true", help="print the pairs above the curvature bound and why"
    )
    args = ap.parse_args(argv)
    args.path_kw = dict(_path_option(kv) for kv in args.path)
    rows = []
    for name in args.maps:
        grid = load(name)
        if grid is None:
            print("%s: not on this machine, skipped" % name)
            continue
        t = time.perf_counter()
        row = bench_map(name, grid, args)
        row["res"] = grid.resolution
        rows.append(row)
        print("%s done in %.0f s" % (name, time.perf_counter() - t), flush=True)
    text = table(rows, args)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
