#!/usr/bin/env python3
"""Benchmark of the curvature bound (``PathOptions.max_curvature``) against the options that
only discourage cusps (``intervals: length``, ``smoothing``).

Per shared map: the start/goal pairs of `bench_path_planner.py` (drawn uniformly by area in
the primary region, seed `1000 + map index`; pairs in a single polytope are skipped), each
planned by `PolytopePlanner` (with the grid: clearance certificate) in every configuration;
`before` is the paper's layout and objective with the default smoothing (no bound:
`max_curvature: .inf`; `intervals: paper`, `weighting: uniform`, `smoothing: 0.1`), `bound` the
default (`1 / safety_offset`, 5 1/m at the maps' 0.2 m; `intervals: length`, `weighting:
route`, `curvature_budget: 3`).
Reported per configuration:

- *turn*: the largest heading change within 0.05 m of arc (degrees; `max_heading_change`),
  median and worst over the pairs (a curvature of 5 1/m allows at most 14.3 degrees);
- *met*: the pairs whose certified maximum curvature is at most 5 1/m;
- *length*: the path length over the `before` path's length, pair by pair: median, and
  median over the pairs whose path changed (length differs by more than 1e-6);
- *ms*: median query time (sequence + path, `timings_ms["total"]`).

Run::

    build/venv/bin/python benchmark/bench_curvature.py [--pairs 30] [--maps a,b] \\
        [--heading-pairs 20] > benchmark/bench_curvature.md
"""

import argparse
import math
import os
import sys
from collections import OrderedDict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))
sys.path.insert(0, HERE)

from bench_common import machine_line  # noqa: E402
from bench_path_planner import SHARED, draw_queries  # noqa: E402

from polytope_planner.maps.gridmap import load_map_yaml  # noqa: E402
from polytope_planner.path.certificate import CURVATURE_TOL  # noqa: E402
from polytope_planner.planner import PolytopePlanner  # noqa: E402
from polytope_planner.sequence import find_sequence  # noqa: E402
from polytope_planner.testing.shared_maps import MAPS_DIR  # noqa: E402

INF = float("inf")
#: label -> PathOptions overrides
CONFIGS = OrderedDict(
    [
        ("before (no bound)", dict(max_curvature=INF, intervals="paper", weighting="uniform")),
        ("intervals: length", dict(max_curvature=INF, weighting="uniform")),
        ("length + route weights", dict(max_curvature=INF)),
        (
            "smoothing 0.3",
            dict(max_curvature=INF, intervals="paper", weighting="uniform", smoothing=0.3),
        ),
        ("length + smoothing 0.3", dict(max_curvature=INF, weighting="uniform", smoothing=0.3)),
        ("bound, paper layout", dict(intervals="paper", weighting="uniform")),
        ("bound (default)", dict()),
        ("bound, every attempt, 5 s", dict(curvature_budget=INF, time_limit=5.0)),
    ]
)
BEFORE = "before (no bound)"
#: the bound the *met* column counts (1/m): 1 / 0.2 m, the maps' safety offset
KAPPA = 5.0


def med(v):
    v = [x for x in v if np.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def run_map(mi, name, pairs):
    grid = load_map_yaml(os.path.join(MAPS_DIR, SHARED[name]))
    planner = PolytopePlanner(grid)
    planner.warm_up()
    rows = {label: [] for label in CONFIGS}
    for s, g in draw_queries(planner.pmap, pairs, 1000 + mi):
        if find_sequence(planner.pmap, s, g, index=planner.index.sequence).q < 2:
            continue
        for label, kw in CONFIGS.items():
            r = planner.plan(s, g, **kw)
            p = r.path
            rows[label].append(
                dict(
                    turn=math.degrees(p.max_heading_change),
                    kappa=p.max_curvature,
                    met=p.max_curvature <= KAPPA * (1 + CURVATURE_TOL),
                    ok=p.curvature_ok,
                    length=p.length,
                    ms=r.timings_ms["total"],
                )
            )
    return rows


def table(results):
    print(
        "| map | configuration | pairs | turn median (deg) | turn worst (deg) | met (κ ≤ 5) "
        "| length / before | (changed) | ms median |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    totals = {label: [] for label in CONFIGS}
    for name, rows in results.items():
        base = rows[BEFORE]
        for label in CONFIGS:
            r = [dict(x, ratio=x["length"] / b["length"]) for x, b in zip(rows[label], base)]
            totals[label].extend(r)
            _row(name, label, r)
    for label in CONFIGS:
        _row("**all**", label, totals[label])


def _row(name, label, r):
    if not r:
        return
    changed = [x["ratio"] for x in r if abs(x["ratio"] - 1.0) > 1e-6]
    print(
        "| %s | %s | %d | %.1f | %.1f | %d/%d | %.4f | %s | %.1f |"
        % (
            name,
            label,
            len(r),
            med([x["turn"] for x in r]),
            max(x["turn"] for x in r),
            sum(x["met"] for x in r),
            len(r),
            med([x["ratio"] for x in r]),
            "%.4f (%d)" % (med(changed), len(changed)) if changed else "-",
            med([x["ms"] for x in r]),
        )
    )


def headings_table(names, pairs):
    """The bound with random start and goal headings (uniform, seed 5; the headings' own
    fall-backs as in bench_headings.py): pairs meeting it, with both headings honoured, and
    the median query time, against the same requests without a bound."""
    print("\n## With start and goal headings\n")
    print(
        "Uniform random start / goal headings (seed 5) on the same pairs, default options "
        "(`heading_min_length` 0.25 m): *met*: certified curvature <= 5 1/m; *both*: both "
        "headings honoured; *ms*: median query time; without and with the bound.\n"
    )
    print("| map | pairs | met without | met with | both honoured with | ms without | ms with |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for mi, name in enumerate(SHARED):
        if name not in names:
            continue
        grid = load_map_yaml(os.path.join(MAPS_DIR, SHARED[name]))
        planner = PolytopePlanner(grid)
        planner.warm_up()
        rng = np.random.default_rng(5)
        rows = []
        for s, g in draw_queries(planner.pmap, pairs, 1000 + mi):
            hs, hg = rng.uniform(-math.pi, math.pi, 2)
            if find_sequence(planner.pmap, s, g, index=planner.index.sequence).q < 2:
                continue
            out = []
            for kw in (dict(max_curvature=INF), dict()):
                r = planner.plan(s, g, start_heading=hs, goal_heading=hg, **kw)
                p = r.path
                both = p.start_heading_honoured and p.goal_heading_honoured
                met = p.max_curvature <= KAPPA * (1 + CURVATURE_TOL)
                out.append((met, both, r.timings_ms["total"]))
            rows.append(out)
        print(
            "| %s | %d | %d | %d | %d | %.1f | %.1f |"
            % (
                name,
                len(rows),
                sum(a[0] for a, _ in rows),
                sum(b[0] for _, b in rows),
                sum(b[1] for _, b in rows),
                med([a[2] for a, _ in rows]),
                med([b[2] for _, b in rows]),
            )
        )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--maps", default=",".join(SHARED))
    ap.add_argument("--heading-pairs", type=int, default=20, help="0: no headings table")
    args = ap.parse_args(argv)
    print("# bench_curvature\n")
    print(machine_line("bench_curvature.py", argv))
    print(__doc__.split("\n\n", 1)[1].split("Run::")[0].strip() + "\n")
    results = OrderedDict()
    for mi, name in enumerate(SHARED):
        if name not in args.maps.split(","):
            continue
        if not os.path.exists(os.path.join(MAPS_DIR, SHARED[name])):
            print("<!-- %s not found: skipped -->" % name)
            continue
        results[name] = run_map(mi, name, args.pairs)
    table(results)
    if args.heading_pairs:
        headings_table(list(results), args.heading_pairs)


if __name__ == "__main__":
    main()
