"""Benchmark of the per-map index: full build, first query, and update after a small change.

For each map: build the polytope map (default options), then time

- ``MapIndex(pmap)`` (the sequence index and the convex-set cache), median of ``--repeats``;
- the first query on a new index (``find_sequence`` then ``build_corridor``, which fills the
  convex-set cache) against the same query repeated on that index, over ``--pairs`` pairs;
- ``index.updated(update)`` for ``--updates`` windows of ``--window`` x ``--window`` metres
  centred on random free points: each window's polytopes re-partitioned
  (:func:`polytope_planner.testing.map_updates.split_update`, not timed), against a fresh
  ``MapIndex`` of the new map; and the first query on the new map through the updated index
  (which keeps the convex sets the old index had built for the kept polytopes; the old index
  answered the same query before the update) against one through the fresh index.

Prints a Markdown table.

    build/venv/bin/python benchmark/bench_index.py --maps willow_2010 aws_bookstore tb3_world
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

from polytope_planner.maps.builder import build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml  # noqa: E402
from polytope_planner.path.corridor import build_corridor  # noqa: E402
from polytope_planner.planner import MapIndex  # noqa: E402
from polytope_planner.sequence import find_sequence  # noqa: E402
from polytope_planner.testing.map_updates import in_box, split_update  # noqa: E402
from polytope_planner.testing.oracle import sample_points  # noqa: E402
from polytope_planner.testing.shared_maps import SHARED_MAPS, map_path  # noqa: E402


def _ms(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return (time.perf_counter() - t0) * 1e3, out


def _query(pmap, index, s, g):
    seq = find_sequence(pmap, s, g, index=index.sequence)
    build_corridor(pmap, seq.indices, seq.portals, sets=index.convex_sets)


def run(name, repeats, pairs, updates, window, seed):
    grid = load_map_yaml(map_path(name))
    pmap = build_polytope_map(grid)
    MapIndex(pmap)  # warm-up (imports, caches)
    build = [_ms(MapIndex, pmap)[0] for _ in range(repeats)]
    rng = np.random.default_rng(seed)
    first, again = [], []
    for s, g in zip(sample_points(pmap, pairs, rng), sample_points(pmap, pairs, rng)):
        index = MapIndex(pmap)
        first.append(_ms(_query, pmap, index, s, g)[0])
        again.append(_ms(_query, pmap, index, s, g)[0])
    index = MapIndex(pmap)
    upd, fresh, changed, q_upd, q_fresh = [], [], [], [], []
    centres = sample_points(pmap, updates, rng)
    starts, goals = sample_points(pmap, updates, rng), sample_points(pmap, updates, rng)
    for c, s, g in zip(centres, starts, goals):
        up = split_update(pmap, in_box(pmap, c - 0.5 * window, c + 0.5 * window))
        _query(pmap, index, s, g)  # a plan on the old map before the update
        t, new = _ms(index.updated, up)
        upd.append(t)
        t, new_fresh = _ms(MapIndex, up.polytope_map)
        fresh.append(t)
        changed.append(len(up.changed))
        q_upd.append(_ms(_query, up.polytope_map, new, s, g)[0])
        q_fresh.append(_ms(_query, up.polytope_map, new_fresh, s, g)[0])
    return {
        "map": name,
        "polytopes": len(pmap.polytopes),
        "portals": len(pmap.portals),
        "build": float(np.median(build)),
        "first": float(np.median(first)),
        "again": float(np.median(again)),
        "update": float(np.median(upd)),
        "update_p95": float(np.percentile(upd, 95)),
        "fresh": float(np.median(fresh)),
        "changed": float(np.median(changed)),
        "q_upd": float(np.median(q_upd)),
        "q_fresh": float(np.median(q_fresh)),
    }


def table(rows, window) -> str:
    head = (
        "| map | polytopes | portals | index build ms | first query ms | same query again ms "
        "| changed polytopes (median) | update ms median | p95 | full build of the new map ms "
        "| first query after the update ms: updated index | fresh index |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    fmt = "| %s | %d | %d | %.1f | %.2f | %.2f | %.0f | %.1f | %.1f | %.1f | %.2f | %.2f |\n"
    body = "".join(
        fmt
        % (
            r["map"],
            r["polytopes"],
            r["portals"],
            r["build"],
            r["first"],
            r["again"],
            r["changed"],
            r["update"],
            r["update_p95"],
            r["fresh"],
            r["q_upd"],
            r["q_fresh"],
        )
        for r in rows
    )
    note = "Updates: %g m x %g m windows re-partitioned. %s, Python %s, %d CPU(s).\n" % (
        window,
        window,
        platform.machine(),
        platform.python_version(),
        os.cpu_count() or 0,
    )
    return head + body + "\n" + note


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="*", default=["willow_2010", "aws_bookstore", "tb3_world"])
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--window", type=float, default=1.0, help="side of the changed box (m)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rows = []
    for name in args.maps:
        if name not in SHARED_MAPS or not os.path.exists(map_path(name)):
            print("skip %s: not found" % name, file=sys.stderr)
            continue
        rows.append(run(name, args.repeats, args.pairs, args.updates, args.window, args.seed))
    print(table(rows, args.window))


if __name__ == "__main__":
    main()
