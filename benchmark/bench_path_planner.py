#!/usr/bin/env python3
"""Benchmark of the B-spline path stage: speed and path quality.

Prints Markdown tables (save them with ``> benchmark/bench_path_planner.md``):

1. ``A(d, n)`` computed from scratch (closed form), median over repetitions.
2. Per map and query: sequence search + optimisation + certificate (``find_sequence`` plus
   ``plan_path`` with the grid) with IPOPT, for each method and degree 2..5; path length over
   the exact shortest length (``sequence.length``: the funnel path of the corridor, which the
   sequence search proves is the shortest collision-free path of the region); fall-backs.
3. The default (``bezier_guarantee``, degree 3) with every solver backend.
4. Where the time of the default goes.
5. The ``smoothing`` regulariser (``PathOptions.smoothing``, default 0.1 m): max curvature,
   reversals and length for smoothing 0 (the paper's pure ``int |z'|^2``), 0.1 and 0.2 m.

Maps: the shared maps (``../shared/maps``, or ``$POLYTOPE_PLANNER_MAPS``) plus the package's
demo map and one random map. Queries: start/goal pairs drawn uniformly (by area) in the primary
region, fixed seed. Run::

    build/venv/bin/python benchmark/bench_path_planner.py [--queries 30] [--maps a,b]
"""

import argparse
import contextlib
import os
import sys
import time
from collections import defaultdict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))

from bench_common import machine_line  # noqa: E402

from polytope_planner.maps.builder import build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml, load_movingai_map  # noqa: E402
from polytope_planner.maps.mapgen import demo_map, random_map  # noqa: E402
from polytope_planner.path import bezier_matrix as conversion  # noqa: E402
from polytope_planner.path.bspline import bernstein_matrix  # noqa: E402
from polytope_planner.path.corridor import ConvexSetCache  # noqa: E402
from polytope_planner.path.plan import STEPS, PathOptions, plan_path  # noqa: E402
from polytope_planner.sequence import find_sequence  # noqa: E402
from polytope_planner.testing.shared_maps import MAPS_DIR, MOVINGAI_MAPS, SHARED_MAPS  # noqa: E402

SHARED = SHARED_MAPS
#: MovingAI maps (only with --maps / --smoothing-maps), loaded at 1 m per cell
MOVINGAI = MOVINGAI_MAPS
METHODS = ("bezier_guarantee", "bezier_min", "bspline_guarantee")
DEGREES = (2, 3, 4, 5)
#: rows of the tables: label -> PathOptions fields (besides the degree)
CONFIGS = {
    "bezier_guarantee": dict(method="bezier_guarantee"),
    "bezier_min": dict(method="bezier_min"),
    "bspline_guarantee": dict(method="bspline_guarantee"),
    "bezier_guarantee, intervals=length": dict(method="bezier_guarantee", intervals="length"),
}
SOLVERS = ("ipopt", "ipm", "highs", "pyomo_ipopt", "pyomo_highs")
#: extra rows of the solver table: label -> (solver, PathOptions fields)
SOLVER_EXTRA = {"ipm, intervals=length": ("ipm", dict(intervals="length"))}


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level stdout (HiGHS prints a banner when its first solver is created)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(devnull)
        os.close(saved)


def load_maps(names):
    out = []
    for name in names:
        if name == "demo_map":
            grid = demo_map()
        elif name == "random_map_7":
            grid = random_map(7)
        elif name in MOVINGAI:  # at 1 m per cell, as run_benchmark.py
            path = os.path.join(MAPS_DIR, MOVINGAI[name])
            if not os.path.exists(path):
                print("<!-- %s not found at %s: skipped -->" % (name, path))
                continue
            grid = load_movingai_map(path, resolution=1.0)
        else:
            path = os.path.join(MAPS_DIR, SHARED[name])
            if not os.path.exists(path):
                print("<!-- %s not found at %s: skipped -->" % (name, path))
                continue
            grid = load_map_yaml(path)
        out.append((name, grid, build_polytope_map(grid)))
    return out


_SETS = {}


def convex_sets(pmap):
    """The map's :class:`ConvexSetCache`, one per map, as the planner holds it."""
    if id(pmap) not in _SETS:
        _SETS[id(pmap)] = (pmap, ConvexSetCache(pmap))
    return _SETS[id(pmap)][1]


def draw_queries(pmap, count, seed):
    rng = np.random.default_rng(seed)
    prim = [k for k, p in enumerate(pmap.polytopes) if p.region == pmap.primary_region]
    area = np.array([pmap.polytopes[k].area for k in prim])
    pts = []
    for _ in range(count):
        pair = []
        for k in rng.choice(prim, size=2, p=area / area.sum()):
            V = pmap.polytopes[k].vertices
            pair.append(rng.dirichlet(np.ones(len(V))) @ V)
        pts.append(pair)
    return pts


def med(v):
    return float(np.median(v)) if len(v) else float("nan")


def bench_conversion(reps):
    print("## A(d, n) from scratch (closed form, `compute_conversion_blocks`)\n")
    print("Median of %d runs, milliseconds; `dense` adds building the n x nbar matrix.\n" % reps)
    ns = (10, 60, 200, 500)
    print("| d | " + " | ".join("n=%d" % n for n in ns) + " | dense n=500 |")
    print("|---|" + "---:|" * (len(ns) + 1))
    for d in (2, 3, 4, 5):
        row = []
        for n in ns:
            ts = []
            for _ in range(reps):
                t0 = time.perf_counter()
                conversion.compute_conversion_blocks(d, n)
                ts.append(time.perf_counter() - t0)
            row.append("%.3f" % (1e3 * med(ts)))
        ts = []
        for _ in range(max(5, reps // 10)):
            t0 = time.perf_counter()
            conversion.blocks_to_dense(conversion.compute_conversion_blocks(d, 500))
            ts.append(time.perf_counter() - t0)
        print("| %d | %s | %.3f |" % (d, " | ".join(row), 1e3 * med(ts)))
    print()


def plan_all(maps, nq, solver="ipopt", configs=CONFIGS, degrees=DEGREES):
    """rows: dict per (map, config label, degree) -> list of per-query records."""
    rows = defaultdict(list)
    for mi, (name, grid, pm) in enumerate(maps):
        for s, g in draw_queries(pm, nq, 1000 + mi):
            t0 = time.perf_counter()
            seq = find_sequence(pm, s, g)
            seq_ms = 1e3 * (time.perf_counter() - t0)
            if seq.q < 2:
                continue
            for label, fields in configs.items():
                for d in degrees:
                    opts = PathOptions(degree=d, solver=solver, **fields)
                    t1 = time.perf_counter()
                    path = plan_path(pm, seq, grid, opts, sets=convex_sets(pm))
                    ms = 1e3 * (time.perf_counter() - t1)
                    rows[(name, label, d)].append(
                        dict(
                            q=seq.q,
                            seq_ms=seq_ms,
                            path_ms=ms,
                            total_ms=seq_ms + ms,
                            ratio=path.length / seq.length,
                            method=path.method,
                            clearance=path.min_clearance,
                            t=path.timings_ms,
                        )
                    )
    return rows


def table_quality(maps, rows):
    print("## Speed and path quality per map, method and degree (IPOPT)\n")
    print(
        "`time` = sequence + optimisation + certificate (ms, median over the queries with "
        "q <= 20 / over all queries); `ratio` = path length / exact shortest length; "
        "`fallback`: queries where another method produced the path.\n"
    )
    print(
        "| map | method | d | queries | q median (max) | time q<=20 | time all | ratio median |"
        " ratio worst | fallback | min clearance (m) |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, _, _ in maps:
        for label in CONFIGS:
            method = CONFIGS[label]["method"]
            for d in DEGREES:
                r = rows.get((name, label, d), [])
                if not r:
                    continue
                qs = [x["q"] for x in r]
                small = [x["total_ms"] for x in r if x["q"] <= 20]
                fb = sum(x["method"] != method for x in r)
                print(
                    "| %s | %s | %d | %d | %d (%d) | %.1f | %.1f | %.4f | %.4f | %d | %.3f |"
                    % (
                        name, label, d, len(r), med(qs), max(qs), med(small),
                        med([x["total_ms"] for x in r]), med([x["ratio"] for x in r]),
                        max(x["ratio"] for x in r), fb, min(x["clearance"] for x in r),
                    )
                )  # fmt: skip
    print()


def table_summary(rows):
    print("## Summary over all maps (IPOPT)\n")
    print(
        "| method | d | queries | time q<=20 median | time q<=20 p90 | ratio median | ratio worst |"
    )
    print("|---|---|---:|---:|---:|---:|---:|")
    for label in CONFIGS:
        for d in DEGREES:
            r = [x for (m, mm, dd), v in rows.items() if mm == label and dd == d for x in v]
            if not r:
                continue
            small = [x["total_ms"] for x in r if x["q"] <= 20]
            print(
                "| %s | %d | %d | %.1f | %.1f | %.4f | %.4f |"
                % (
                    label, d, len(r), med(small), float(np.percentile(small, 90)),
                    med([x["ratio"] for x in r]), max(x["ratio"] for x in r),
                )
            )  # fmt: skip
    print()


def table_solvers(maps, nq):
    print("## Solver backends, default method (bezier_guarantee, d = 3)\n")
    print(
        "`time` as above (median, q <= 20 / all); `cost vs ipopt` = largest relative difference "
        "of the optimal cost from IPOPT's on the same queries.\n"
    )
    print("(`intervals=length` solves a different problem, so its cost is not compared.)\n")
    print("| solver | queries | time q<=20 | time all | worst cost vs ipopt | fallbacks |")
    print("|---|---:|---:|---:|---:|---:|")
    base = None
    runs = [(sv, sv, {}) for sv in SOLVERS] + [(k, v[0], v[1]) for k, v in SOLVER_EXTRA.items()]
    name0, grid0, pm0 = maps[0]
    s0, g0 = draw_queries(pm0, 1, 0)[0]
    for label, solver, fields in runs:
        # warm-up: imports and first calls of this backend are not timed
        with quiet_stdout():
            plan_path(
                pm0, find_sequence(pm0, s0, g0), grid0, PathOptions(solver=solver, **fields),
                sets=convex_sets(pm0),
            )  # fmt: skip
        rows = defaultdict(list)
        costs = []
        for mi, (_name, grid, pm) in enumerate(maps):
            for s, g in draw_queries(pm, nq, 1000 + mi):
                t0 = time.perf_counter()
                seq = find_sequence(pm, s, g)
                if seq.q < 2:
                    continue
                opts = PathOptions(solver=solver, time_limit=5.0, **fields)
                path = plan_path(pm, seq, grid, opts, sets=convex_sets(pm))
                rows["all"].append((seq.q, 1e3 * (time.perf_counter() - t0), path.method))
                costs.append(path.cost)
        costs = np.array(costs)
        if base is None:
            base = costs
        r = rows["all"]
        worst = "%.1e" % float(np.max(np.abs(costs - base) / base)) if not fields else "n/a"
        fallbacks = sum(m != "bezier_guarantee" for _, _, m in r)
        print(
            "| %s | %d | %.1f | %.1f | %s | %d |"
            % (label, len(r), med([t for q, t, _ in r if q <= 20]), med([t for _, t, _ in r]),
               worst, fallbacks)
        )  # fmt: skip
    print()


def table_breakdown(rows):
    print("## Where the time goes (bezier_guarantee, d = 3, IPOPT, queries with q <= 20)\n")
    r = [x for (m, mm, dd), v in rows.items() if mm == "bezier_guarantee" and dd == 3 for x in v]
    r = [x for x in r if x["q"] <= 20]
    keys = [k for k in STEPS if k != "total"]
    print("| sequence | " + " | ".join(keys) + " | plan_path total |")
    print("|---:|" + "---:|" * (len(keys) + 1))
    print(
        "| %.2f | %s | %.2f |"
        % (
            med([x["seq_ms"] for x in r]),
            " | ".join("%.2f" % med([x["t"][k] for x in r]) for k in keys),
            med([x["t"]["total"] for x in r]),
        )
    )
    print()


def max_curvature(path, per_interval=256):
    """Max curvature (1/m) from the exact Bezier derivatives, points with speed below 1e-9 of
    the max skipped (as in run_benchmark.py)."""
    d = int(path.degree)
    Pb = np.asarray(path.bezier_points, float)
    m = (len(Pb) - 1) // d
    if d < 2:
        return 0.0
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    d1 = d * m * np.diff(segs, axis=1)
    d2 = (d - 1) * m * np.diff(d1, axis=1)
    u = np.linspace(0.0, 1.0, per_interval)
    v1 = np.einsum("sr,mrc->msc", bernstein_matrix(d - 1, u), d1).reshape(-1, 2)
    v2 = np.einsum("sr,mrc->msc", bernstein_matrix(d - 2, u), d2).reshape(-1, 2)
    speed = np.hypot(v1[:, 0], v1[:, 1])
    ok = speed > 1e-9 * speed.max()
    cross = np.abs(v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0])
    return float(np.max(cross[ok] / speed[ok] ** 3))


def max_turn_deg(points):
    """Largest heading change (deg) between consecutive path points."""
    v = np.diff(points, axis=0)
    v = v[np.hypot(v[:, 0], v[:, 1]) > 1e-9]
    a = np.arctan2(v[:, 1], v[:, 0])
    if len(a) < 2:
        return 0.0
    return float(np.degrees(np.max(np.abs(np.angle(np.exp(1j * np.diff(a)))))))


def table_smoothing(maps, nq, values=(0.0, 0.1, 0.2), degrees=(2, 3)):
    print("## Smoothing: the int |z''|^2 regulariser (bezier_guarantee, IPOPT)\n")
    print(
        "`smoothing = l` adds `(l / L0)^2 int |z''|^2` to `int |z'|^2` (L0: the corridor's "
        "shortest length). *kappa*: the path's max curvature (1/m), median and max over the "
        "queries, and the number of paths above 100 1/m (near-cusps); *reversals*: paths "
        "turning by more than 150 degrees between consecutive 5 cm samples; *ratio*: length / "
        "exact shortest length; *time*: `plan_path` median (ms).\n"
    )
    print(
        "| map | d | smoothing m | queries | kappa median | kappa max | kappa > 100 | reversals "
        "| ratio median | ratio max | time |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mi, (name, grid, pm) in enumerate(maps):
        seqs = [find_sequence(pm, s, g) for s, g in draw_queries(pm, nq, 1000 + mi)]
        seqs = [q for q in seqs if q.q >= 2]
        for d in degrees:
            for sm in values:
                ks, rev, ratio, ms = [], 0, [], []
                for seq in seqs:
                    t0 = time.perf_counter()
                    path = plan_path(
                        pm, seq, grid, PathOptions(degree=d, smoothing=sm), sets=convex_sets(pm)
                    )
                    ms.append(1e3 * (time.perf_counter() - t0))
                    ks.append(max_curvature(path))
                    rev += max_turn_deg(path.points) > 150.0
                    ratio.append(path.length / seq.length)
                print(
                    "| %s | %d | %.1f | %d | %.3g | %.3g | %d | %d | %.4f | %.4f | %.1f |"
                    % (
                        name, d, sm, len(ks), med(ks), max(ks), sum(k > 100 for k in ks), rev,
                        med(ratio), max(ratio), med(ms),
                    )
                )  # fmt: skip
    print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=30)
    ap.add_argument("--solver-queries", type=int, default=15)
    ap.add_argument("--maps", default=",".join(list(SHARED) + ["demo_map", "random_map_7"]))
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--smoothing-maps", default=None, help="default: --maps")
    ap.add_argument("--only-smoothing", action="store_true")
    args = ap.parse_args(argv)
    print("# bench_path_planner\n")
    print(machine_line("bench_path_planner.py", argv))
    maps = load_maps([m for m in args.maps.split(",") if m])
    if args.only_smoothing:
        table_smoothing(maps, args.queries)
        return
    bench_conversion(args.reps)
    # warm-up: library loading, first IPOPT call
    name, grid, pm = maps[0]
    s, g = draw_queries(pm, 1, 0)[0]
    plan_path(pm, find_sequence(pm, s, g), grid, sets=convex_sets(pm))
    rows = plan_all(maps, args.queries)
    table_summary(rows)
    table_breakdown(rows)
    table_solvers(maps, args.solver_queries)
    table_quality(maps, rows)
    if args.smoothing_maps:
        maps = load_maps([m for m in args.smoothing_maps.split(",") if m])
    table_smoothing(maps, args.queries)


if __name__ == "__main__":
    main()
