#!/usr/bin/env python3
"""One-run benchmark of the whole pipeline against peer planners.

For every map (the shared maps in ``../shared/maps`` or ``$POLYTOPE_PLANNER_MAPS``, plus the
package's ``mapgen.demo_map()`` and ``mapgen.random_map(7)``) it draws seeded start/goal pairs
uniformly (by area) in the primary region's polytopes and reports medians over repetitions:

- this package (:class:`polytope_planner.planner.PolytopePlanner`): polytope-map build time and
  polytope count, sequence time, optimisation time per method (each at the default degree) and
  per degree 2..5 (default method), total query time; path length over the exact shortest path
  with the same clearance (``PolytopeSequence.length``: the sequence search returns the corridor
  of the globally shortest polyline in the union of the primary region's polytopes, checked
  here against an independent visibility-graph oracle on the maps where it is cheap); min
  clearance to the grid's obstacle cells; max curvature of the B-spline from its derivatives;
  the midpoint-route rule (``SequenceOptions(rule="midpoint")``) too;
- peers on the same pairs (:mod:`peers`): grid A* (pyastar2d) and grid Dijkstra
  (scikit-image MCP_Geometric) on the grid inflated by the same safety offset, and Drake's
  GcsTrajectoryOptimization on the same polytopes (fewer pairs, one repetition), and ROS
  navigation's C++ global_planner (its ``planner`` node's ``make_plan`` service, on a private
  ROS master) where a sourced catkin workspace provides it, else it is skipped with a note.

Writes ``RESULTS.md``, ``results.json`` and PNG figures into ``--out-dir`` (default: next to
this script). The optional peers are installed into the running venv from
``requirements-bench.txt`` when missing (``--no-install`` to skip them instead).

    build/venv/bin/python benchmark/run_benchmark.py                 # full run (long)
    build/venv/bin/python benchmark/run_benchmark.py --smoke         # CI: one small map, < 60 s
    build/venv/bin/python benchmark/run_benchmark.py --from-json benchmark/results.json

``--smoke`` exits non-zero when a plan fails, a length ratio is below 1, a path's clearance is
below the guaranteed bound, or an available peer fails.

This file is the command line only: :mod:`bench_run` runs ours and the peers (:mod:`peers`),
:mod:`bench_report` writes RESULTS.md and the checks, :mod:`bench_figures` the figures, and
:mod:`bench_common` holds the map table and the result accessors they share.
"""

import argparse
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))  # the package of this checkout, not an installed one

import bench_figures  # noqa: E402
import bench_report  # noqa: E402
import bench_run  # noqa: E402
import peers  # noqa: E402
from bench_common import MAPS  # noqa: E402


def parser():
    """The command line's options (``--smoke``: the CI run)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="*", default=None, choices=list(MAPS), help="default: all")
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3, help="repetitions of our timings")
    ap.add_argument("--peer-reps", type=int, default=None, help="repetitions of grid peers")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--safety-offset", type=float, default=0.2)
    ap.add_argument("--solver", default=None, help="PathOptions.solver (default: the package's)")
    ap.add_argument(
        "--peers",
        default=",".join(peers.PEER_NAMES),
        help="comma list, or 'none' (global_planner: where a sourced workspace has it)",
    )
    ap.add_argument("--no-install", action="store_true", help="never pip-install the peers")
    ap.add_argument("--gcs-pairs", type=int, default=10)
    ap.add_argument("--gcs-pairs-large", type=int, default=5)
    ap.add_argument(
        "--gcs-full-max",
        type=int,
        default=300,
        help="maps with more primary polytopes get --gcs-pairs-large pruned pairs",
    )
    ap.add_argument(
        "--gcs-hops", type=int, default=2, help="large maps: corridor + this many portal hops"
    )
    ap.add_argument("--gcs-budget", type=float, default=300.0, help="GCS seconds per map")
    ap.add_argument("--gcs-time-limit", type=float, default=120.0, help="seconds per solve")
    ap.add_argument("--oracle-max-polytopes", type=int, default=1000)
    ap.add_argument("--out-dir", default=None, help="default: benchmark/ (smoke: a temp dir)")
    ap.add_argument("--from-json", default=None, help="only re-render RESULTS.md and figures")
    ap.add_argument("--smoke", action="store_true", help="CI: demo map, 3 pairs, 1 repetition")
    return ap


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def _smoke_settings(args):
    """``--smoke``: the demo map (unless --maps), 3 pairs, 1 repetition, 1 GCS pair."""
    args.maps = args.maps or ["demo_map"]
    args.pairs = min(args.pairs, 3)
    args.reps = 1
    args.gcs_pairs = min(args.gcs_pairs, 1)
    args.gcs_pairs_large = min(args.gcs_pairs_large, 1)


def _run(ap, args, argv, out_dir):
    """Install/import the wanted peers, then benchmark every map."""
    wanted = [] if args.peers == "none" else [p for p in args.peers.split(",") if p]
    for p in wanted:
        if p not in peers.PEER_NAMES:
            ap.error("unknown peer %r; valid: %s" % (p, ", ".join(peers.PEER_NAMES)))
    status = peers.ensure_peers(wanted, install=not args.no_install, log=log)
    for p, why in status.items():
        if why:
            log("peer %s skipped: %s" % (p, why))
    command = "build/venv/bin/python benchmark/run_benchmark.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    return bench_run.run_all(args, command, status, out_dir, log)


def main(argv=None):
    ap = parser()
    args = ap.parse_args(argv)
    if args.smoke:
        _smoke_settings(args)
    if args.peer_reps is None:
        args.peer_reps = args.reps
    out_dir = args.out_dir or (tempfile.mkdtemp(prefix="bench_smoke_") if args.smoke else HERE)
    os.makedirs(out_dir, exist_ok=True)

    if args.from_json:
        with open(args.from_json) as f:
            results = json.load(f)
    else:
        results = _run(ap, args, argv, out_dir)
    figures = bench_figures.make_figures(results, out_dir) if results["maps"] else []
    text = bench_report.markdown(results, figures)
    with open(os.path.join(out_dir, "RESULTS.md"), "w") as f:
        f.write(text)
    print(bench_report.headline_table(results))
    log("wrote %s" % os.path.join(out_dir, "RESULTS.md"))
    if args.smoke:
        bad = bench_report.smoke_checks(results)
        if not results["maps"]:
            bad.append("no map was benchmarked")
        if bad:
            log("SMOKE FAILED:\n  " + "\n  ".join(bad))
            return 1
        log("smoke OK (%d map(s), %.0f s)" % (len(results["maps"]), results.get("wall_s", 0)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
