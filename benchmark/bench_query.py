"""Query time of the default configuration, this tree against another one, in one process.

``PolytopePlanner.plan`` on the benchmark's 20 seeded pairs per map (as
:func:`bench_run.bench_map` draws them: seed 0 and the map's name), default options, CPU time
(``time.process_time``) of each query, the best of ``--reps`` repetitions. With
``--before SRC`` (the ``src`` folder of another checkout, e.g. ``git archive main src``
unpacked outside the repository) the two trees run alternately, pair by pair, so that the
load of a shared machine falls on both alike; the report then gives both, the largest
relative path length change over the pairs and the pairs whose curvature flag or method
differ. ``--stages`` adds the per-stage wall times of this tree (``PlanResult.timings_ms``
and ``BSplinePath.timings_ms``, medians over the pairs).

Usage::

    build/venv/bin/python benchmark/bench_query.py --maps tb3_world,willow_2010 \\
        --before /tmp/before/src --reps 2
"""

import argparse
import importlib
import os
import pkgutil
import sys
import time
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(os.path.dirname(HERE), "src")
#: the modules of a tree loaded up front (later imports inside functions must find them)
_PACKAGES = ("path", "path.solvers", "sequence", "maps")
_OPTIONAL = ("highs", "piqp_solver", "pyomo_model")


def _load_tree(src):
    """The ``polytope_planner`` modules of the tree ``src``, imported afresh: a dict for
    ``sys.modules``."""
    for name in [m for m in sys.modules if m.split(".")[0] == "polytope_planner"]:
        del sys.modules[name]
    sys.path.insert(0, src)
    try:
        importlib.import_module("polytope_planner.planner")
        importlib.import_module("polytope_planner.testing.oracle")
        importlib.import_module("polytope_planner.testing.shared_maps")
        for sub in _PACKAGES:
            pkg = importlib.import_module("polytope_planner." + sub)
            for info in pkgutil.iter_modules(pkg.__path__):
                if info.name not in _OPTIONAL:
                    importlib.import_module("polytope_planner.%s.%s" % (sub, info.name))
    finally:
        sys.path.remove(src)
    return {m: mod for m, mod in sys.modules.items() if m.split(".")[0] == "polytope_planner"}


def _planner(modules, name):
    """(planner, starts, goals) of map ``name`` with the tree ``modules``."""
    sys.modules.update(modules)
    P = modules["polytope_planner.planner"]
    G = modules["polytope_planner.maps.gridmap"]
    B = modules["polytope_planner.maps.builder"]
    opts = modules["polytope_planner.options"]
    S = modules["polytope_planner.testing.shared_maps"]
    R = modules["polytope_planner.testing.oracle"]
    if name in S.SHARED_MAPS:
        grid = G.load_map_yaml(os.path.join(S.MAPS_DIR, S.SHARED_MAPS[name]))
    else:  # MovingAI: 1 cell = 1 m, as in bench_common
        grid = G.load_movingai_map(os.path.join(S.MAPS_DIR, S.MOVINGAI_MAPS[name]), resolution=1.0)
    mopts = opts.MapBuildOptions(safety_offset=0.2)
    planner = P.PolytopePlanner(
        grid, P.PlannerConfig(map=mopts), pmap=B.build_polytope_map(grid, mopts)
    )
    rng = np.random.default_rng([0, zlib.crc32(name.encode())])
    starts = R.sample_points(planner.pmap, 20, rng)
    goals = R.sample_points(planner.pmap, 20, rng)
    return planner, starts, goals


def _query(tree, i):
    """One timed query of pair ``i``: (CPU ms, result)."""
    modules, planner, starts, goals = tree
    sys.modules.update(modules)
    t0 = time.process_time()
    res = planner.plan(starts[i], goals[i])
    return (time.process_time() - t0) * 1e3, res


def _stages(results):
    """Median wall ms per stage over ``results``."""
    keys = ("sequence", "corridor", "build", "solve", "certificate", "sampling")
    out = []
    for k in keys:
        v = [r.timings_ms.get(k, r.path.timings_ms.get(k, np.nan)) for r in results]
        out.append("%s %.1f" % (k, float(np.nanmedian(v))))
    return ", ".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--maps", default="tb3_world,aws_bookstore,willow_2010,movingai_room_32room_000"
    )
    ap.add_argument("--before", default=None, help="src folder of the tree to compare with")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--stages", action="store_true")
    args = ap.parse_args(argv)
    trees = [("after", SRC)] + ([("before", args.before)] if args.before else [])
    loaded = {label: _load_tree(src) for label, src in trees}
    for name in args.maps.split(","):
        built = {}
        for label, _ in trees:
            built[label] = (loaded[label],) + _planner(loaded[label], name)
            _query(built[label], 0)  # warm-up: first-call imports, the solver's start-up
        times = {label: [[] for _ in range(20)] for label in built}
        last = {}
        for _ in range(args.reps):
            for i in range(20):
                for label in built:  # alternately, pair by pair
                    ms, res = _query(built[label], i)
                    times[label][i].append(ms)
                    last[label, i] = res
        for label in built:
            best = [min(t) for t in times[label]]
            print(
                "%s %s: median %.1f ms, p90 %.1f ms"
                % (name, label, np.median(best), np.percentile(best, 90)),
                flush=True,
            )
        if args.stages:
            print(
                "  stages (after, median wall ms): %s"
                % _stages([last["after", i] for i in range(20)])
            )
        if "before" in built:
            rel = []
            for i in range(20):
                a, b = last["after", i].path, last["before", i].path
                rel.append(abs(a.length / b.length - 1.0))
                ok_a, ok_b = (getattr(p, "curvature_ok", None) for p in (a, b))
                flag = None not in (ok_a, ok_b) and ok_a != ok_b  # an old tree may not bound it
                if flag or a.method != b.method:
                    print(
                        "  pair %d: length %.4f -> %.4f m, curvature %.3g -> %.3g 1/m"
                        " (ok %s -> %s), method %s -> %s"
                        % (i, b.length, a.length, getattr(b, "max_curvature", np.nan),
                           a.max_curvature, ok_b, ok_a, b.method, a.method)
                    )  # fmt: skip
            print("  max relative length change %.2e" % max(rel), flush=True)


if __name__ == "__main__":
    main()
