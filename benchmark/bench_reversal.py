"""Path length of a query against its reverse, this tree against another one, in one process.

Per map: ``--pairs`` seeded start/goal pairs (:func:`polytope_planner.testing.oracle.
sample_points` on the polytope map, seed 7 and the map's name), each planned start -> goal
and goal -> start with the default options at the safety offset ``--offset`` (``--every``:
with a 60 s time limit and every curvature attempt, so that the load of the machine does not
decide which attempts run); reported: the
relative length difference ``|L_ab - L_ba| / min(L_ab, L_ba)`` (median / worst), the pairs
above 0.5 %, and the paths above the curvature bound (both directions counted). ``demo`` is
:func:`polytope_planner.maps.mapgen.demo_map` at 0.356 m (the move_base default: inscribed
radius + 0.15 m) with the pair (9.2, 0.8) <-> (5.9, 0.8) first. With ``--before SRC`` (the
``src`` folder of another checkout) the two trees run alternately, pair by pair.

Usage::

    build/venv/bin/python benchmark/bench_reversal.py --maps demo,tb3_world --pairs 30 \\
        --before /tmp/before/src
"""

import argparse
import os
import sys
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_query import SRC, _load_tree  # noqa: E402

#: a reversed pair counts as asymmetric above this relative length difference
TOLERANCE = 0.005
#: the demo map's pair of the issue, and its safety offset (m)
DEMO_PAIR = ((9.2, 0.8), (5.9, 0.8))
DEMO_OFFSET = 0.356


def _planner(modules, name, pairs, offset):
    """(planner, starts, goals) of map ``name`` with the tree ``modules``."""
    sys.modules.update(modules)
    P = modules["polytope_planner.planner"]
    G = modules["polytope_planner.maps.gridmap"]
    opts = modules["polytope_planner.options"]
    S = modules["polytope_planner.testing.shared_maps"]
    R = modules["polytope_planner.testing.oracle"]
    if name == "demo":
        grid = modules["polytope_planner.maps.mapgen"].demo_map()
        offset = DEMO_OFFSET
    else:
        grid = G.load_map_yaml(os.path.join(S.MAPS_DIR, S.SHARED_MAPS[name]))
    planner = P.PolytopePlanner(
        grid, P.PlannerConfig(map=opts.MapBuildOptions(safety_offset=offset))
    )
    rng = np.random.default_rng([7, zlib.crc32(name.encode())])
    starts = list(R.sample_points(planner.pmap, pairs, rng))
    goals = list(R.sample_points(planner.pmap, pairs, rng))
    if name == "demo":
        starts[0], goals[0] = np.array(DEMO_PAIR[0]), np.array(DEMO_PAIR[1])
    return planner, starts, goals


def _both(tree, i, kw):
    """The paths of pair ``i`` forward and reversed (None where planning failed)."""
    modules, planner, starts, goals = tree
    sys.modules.update(modules)
    errors = modules["polytope_planner.errors"]
    out = []
    for a, b in ((starts[i], goals[i]), (goals[i], starts[i])):
        try:
            out.append(planner.plan(a, b, **kw).path)
        except errors.PolytopePlannerError:
            out.append(None)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default="demo,tb3_world,aws_bookstore,aws_small_house,willow_2010")
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--offset", type=float, default=0.2)
    ap.add_argument("--before", default=None, help="src folder of the tree to compare with")
    ap.add_argument(
        "--every",
        action="store_true",
        help="time_limit 60 s and curvature_budget inf: every attempt, whatever the load",
    )
    args = ap.parse_args(argv)
    kw = dict(time_limit=60.0, curvature_budget=float("inf")) if args.every else {}
    trees = [("after", SRC)] + ([("before", args.before)] if args.before else [])
    loaded = {label: _load_tree(src) for label, src in trees}
    print("| map | tree | pairs | rel. difference median | worst | above 0.5 % | above bound |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for name in args.maps.split(","):
        built = {
            label: (loaded[label],) + _planner(loaded[label], name, args.pairs, args.offset)
            for label, _ in trees
        }
        rel = {label: [] for label in built}
        bent = dict.fromkeys(built, 0)
        for i in range(args.pairs):
            for label in built:  # alternately, pair by pair
                fw, bw = _both(built[label], i, kw)
                if fw is None or bw is None:
                    continue
                bent[label] += (not fw.curvature_ok) + (not bw.curvature_ok)
                rel[label].append(abs(fw.length - bw.length) / min(fw.length, bw.length))
                if name == "demo" and i == 0:
                    print(
                        "  demo %s: %.4f m (%.2f 1/m) / reversed %.4f m (%.2f 1/m), bound %.2f"
                        % (label, fw.length, fw.max_curvature, bw.length, bw.max_curvature,
                           fw.curvature_limit),
                        flush=True,
                    )  # fmt: skip
        for label in built:
            r = np.array(rel[label])
            print(
                "| %s | %s | %d | %.2e | %.2e | %d | %d |"
                % (name, label, r.size, np.median(r), r.max(), int(np.sum(r > TOLERANCE)),
                   bent[label]),
                flush=True,
            )  # fmt: skip


if __name__ == "__main__":
    main()
