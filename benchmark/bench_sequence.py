"""Benchmark of the polytope sequence search on the shared maps.

For each map: build the polytope map (safety offset 0.2 m) and its ``SequenceIndex``, then time
``find_sequence`` (given that index) on random start/goal pairs sampled uniformly (by area) in
the primary region's polytopes (seeded), for the exact rule and the portal-midpoint rule, and
compare each corridor's shortest polyline with an independent exact shortest path (visibility
graph on the union of the primary region's polytopes, ``polytope_planner.testing.oracle``).
Prints a Markdown table; ``--out`` writes it too.

    build/venv/bin/python benchmark/bench_sequence.py --out benchmark/bench_sequence.md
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

from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml  # noqa: E402
from polytope_planner.sequence import SequenceIndex, SequenceOptions, find_sequence  # noqa: E402
from polytope_planner.testing.oracle import VisibilityOracle, sample_points  # noqa: E402
from polytope_planner.testing.shared_maps import MAPS_DIR, SHARED_MAPS  # noqa: E402

MAPS = SHARED_MAPS
TARGET_MS = {"tb3_world": 2.0, "willow_2010": 10.0, "nav2_planner_bench_100by100_20": 10.0}


def _time_queries(pmap, index, starts, goals, options):
    for s, g in list(zip(starts, goals))[:10]:  # warm-up
        find_sequence(pmap, s, g, options, index)
    out, seqs = [], []
    for s, g in zip(starts, goals):
        t0 = time.perf_counter()
        seq = find_sequence(pmap, s, g, options, index)
        out.append((time.perf_counter() - t0) * 1e3)
        seqs.append(seq)
    return np.array(out), seqs


def run(names, pairs, seed, maps_dir, oracle=True):
    rows, details = [], []
    for name in names:
        path = os.path.join(maps_dir, MAPS[name])
        if not os.path.exists(path):
            print("skip %s: %s not found" % (name, path), file=sys.stderr)
            continue
        grid = load_map_yaml(path)
        t0 = time.perf_counter()
        pmap = build_polytope_map(grid, MapBuildOptions(safety_offset=0.2))
        build_ms = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        index = SequenceIndex(pmap)
        index_ms = (time.perf_counter() - t0) * 1e3
        rng = np.random.default_rng(seed)
        starts = sample_points(pmap, pairs, rng)
        goals = sample_points(pmap, pairs, rng)
        t_exact, exact = _time_queries(pmap, index, starts, goals, SequenceOptions())
        t_mid, mid = _time_queries(pmap, index, starts, goals, SequenceOptions(rule="midpoint"))
        row = {
            "map": name,
            "polytopes": len(pmap),
            "portals": len(pmap.portals),
            "map_ms": build_ms,
            "index_ms": index_ms,
            "pairs": pairs,
            "exact_med": float(np.median(t_exact)),
            "exact_p90": float(np.percentile(t_exact, 90)),
            "exact_max": float(np.max(t_exact)),
            "mid_med": float(np.median(t_mid)),
            "q_med": float(np.median([s.q for s in exact])),
            "q_max": int(max(s.q for s in exact)),
            "expanded_med": float(np.median([s.stats["expanded"] for s in exact])),
            "mid_vs_exact_mean": float(np.mean([m.length / e.length for m, e in zip(mid, exact)])),
            "mid_vs_exact_max": float(np.max([m.length / e.length for m, e in zip(mid, exact)])),
            "mid_worse": int(sum(m.length > e.length * (1 + 1e-9) for m, e in zip(mid, exact))),
            "moved": int(sum(s.start_move is not None or s.goal_move is not None for s in exact)),
        }
        if oracle:
            t0 = time.perf_counter()
            region = [p.vertices for p in pmap.polytopes if p.region == pmap.primary_region]
            orc = VisibilityOracle(region)
            row["oracle_build_s"] = time.perf_counter() - t0
            ratios = []
            for seq in exact:
                length, _ = orc.shortest(seq.start, seq.goal)
                ratios.append(seq.length / length if length > 0 else 1.0)
                if abs(ratios[-1] - 1.0) > 1e-6:
                    details.append(
                        "%s: start %s goal %s corridor %.9f oracle %.9f (ratio %.9f)"
                        % (
                            name,
                            seq.start.tolist(),
                            seq.goal.tolist(),
                            seq.length,
                            length,
                            ratios[-1],
                        )
                    )
            ratios = np.array(ratios)
            row["ratio_min"] = float(ratios.min())
            row["ratio_max"] = float(ratios.max())
            row["not_optimal"] = int(np.sum(np.abs(ratios - 1.0) > 1e-6))
        rows.append(row)
        print("done %s" % name, file=sys.stderr)
    return rows, details


def markdown(rows, details, pairs, seed, oracle):
    lines = [
        "# Polytope sequence benchmark",
        "",
        "`build/venv/bin/python benchmark/bench_sequence.py --pairs %d --seed %d`; %s, Python %s,"
        " %d CPU(s) (shared with other jobs: figures are indicative)."
        % (pairs, seed, platform.machine(), platform.python_version(), os.cpu_count() or 0),
        "",
        "Safety offset 0.2 m. Pairs uniform (by area) in the primary region's polytopes. Times are"
        " wall times of one `find_sequence` call given the map's `SequenceIndex` (its one-off"
        " build time is `index ms`). `exact` = default rule (any-angle search + funnel);"
        " `midpoint` = the portal-midpoint rule (shortest polyline through portal midpoints, then"
        " funnel).",
        "",
        "| map | polytopes | portals | map ms | index ms | exact median ms | p90 | max |"
        " target | midpoint median ms | q median / max | expanded median |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        target = TARGET_MS.get(r["map"])
        lines.append(
            "| %s | %d | %d | %.0f | %.1f | %.3f | %.3f | %.3f | %s | %.3f | %.0f / %d | %.0f |"
            % (
                r["map"],
                r["polytopes"],
                r["portals"],
                r["map_ms"],
                r["index_ms"],
                r["exact_med"],
                r["exact_p90"],
                r["exact_max"],
                ("<= %g ms" % target) if target else "-",
                r["mid_med"],
                r["q_med"],
                r["q_max"],
                r["expanded_med"],
            )
        )
    lines += [
        "",
        "Length of the returned corridor's shortest polyline against the exact oracle"
        " (visibility graph on `shapely.union_all` of the primary region's polytopes), and the"
        " midpoint rule's corridor against the exact one:",
        "",
        "| map | pairs | ratio min | ratio max | pairs not optimal (>1e-6 rel) |"
        " oracle build s | midpoint / exact mean | max | pairs where midpoint is longer |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if oracle:
            orc = "%.9f | %.9f | %d | %.1f" % (
                r["ratio_min"],
                r["ratio_max"],
                r["not_optimal"],
                r["oracle_build_s"],
            )
        else:
            orc = "- | - | - | -"
        lines.append(
            "| %s | %d | %s | %.4f | %.4f | %d |"
            % (
                r["map"],
                r["pairs"],
                orc,
                r["mid_vs_exact_mean"],
                r["mid_vs_exact_max"],
                r["mid_worse"],
            )
        )
    if details:
        lines += ["", "Pairs where the corridor is not optimal:", ""]
        lines += ["- " + d for d in details]
    elif oracle:
        lines += ["", "The corridor was optimal (ratio 1 within 1e-6) for every pair."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maps", nargs="*", default=list(MAPS), choices=list(MAPS))
    ap.add_argument(
        "--maps-dir",
        default=MAPS_DIR,
    )
    ap.add_argument("--no-oracle", action="store_true", help="skip the (slow) exact oracle")
    ap.add_argument("--out", help="also write the Markdown table to this file")
    args = ap.parse_args(argv)
    rows, details = run(args.maps, args.pairs, args.seed, args.maps_dir, not args.no_oracle)
    text = markdown(rows, details, args.pairs, args.seed, not args.no_oracle)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
