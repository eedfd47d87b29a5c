#!/usr/bin/env python3
"""One-run benchmark of the whole pipeline against peer planners (issue 8).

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
  the seed's midpoint-route rule too;
- peers on the same pairs (:mod:`peers`): grid A* (pyastar2d) and grid Dijkstra
  (scikit-image MCP_Geometric) on the grid inflated by the same safety offset, and Drake's
  GcsTrajectoryOptimization on the same polytopes (fewer pairs, one repetition).

Writes ``RESULTS.md``, ``results.json`` and PNG figures into ``--out-dir`` (default: next to
this script). The optional peers are installed into the running venv from
``requirements-bench.txt`` when missing (``--no-install`` to skip them instead).

    build/venv/bin/python benchmark/run_benchmark.py                 # full run (long)
    build/venv/bin/python benchmark/run_benchmark.py --smoke         # CI: one small map, < 60 s
    build/venv/bin/python benchmark/run_benchmark.py --from-json benchmark/results.json

``--smoke`` exits non-zero when a plan fails, a length ratio is below 1, a path's clearance is
below the guaranteed bound, or an available peer fails.
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import zlib
from collections import OrderedDict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))
sys.path.insert(0, os.path.join(REPO, "test", "unit"))
sys.path.insert(0, HERE)

import peers  # noqa: E402
from sequence_oracle import VisibilityOracle, sample_points  # noqa: E402
from shared_maps import MAPS_DIR, MOVINGAI_MAPS, SHARED_MAPS  # noqa: E402

from polytope_planner.app.plotting import draw_map  # noqa: E402
from polytope_planner.errors import PolytopePlannerError  # noqa: E402
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map  # noqa: E402
from polytope_planner.maps.gridmap import load_map_yaml, load_movingai_map  # noqa: E402
from polytope_planner.maps.mapgen import demo_map, random_map  # noqa: E402
from polytope_planner.path.bspline import bernstein_matrix  # noqa: E402
from polytope_planner.path.plan import METHODS, PathOptions  # noqa: E402
from polytope_planner.planner import PlannerConfig, PolytopePlanner  # noqa: E402
from polytope_planner.sequence import SequenceOptions, prepare  # noqa: E402

#: name -> (kind, relative path or generator argument)
MAPS = OrderedDict(
    [(name, ("yaml", rel)) for name, rel in SHARED_MAPS.items()]
    + [(name, ("movingai", rel)) for name, rel in MOVINGAI_MAPS.items()]
    + [("demo_map", ("demo", None)), ("random_map_7", ("random", 7))]
)
#: MovingAI cells are unitless: one cell = 1 m here, so that the 1-cell doors stay open with
#: the 0.2 m offset (an offset >= half a cell closes them)
MOVINGAI_RESOLUTION = 1.0
SHORT = {
    "tb3_world": "tb3_world",
    "aws_bookstore": "bookstore",
    "aws_small_house": "small_house",
    "nav2_depot": "depot",
    "willow_2010": "willow",
    "nav2_planner_bench_100by100_20": "100by100_20",
    "movingai_room_32room_000": "32room_000",
    "demo_map": "demo_map",
    "random_map_7": "random_map(7)",
}

DEFAULT = PathOptions()
DEFAULT_KEY = "%s/%d" % (DEFAULT.method, DEFAULT.degree)
#: (method, degree): every method at the default degree, degrees 2..5 of the default method
CONFIGS = [(m, DEFAULT.degree) for m in METHODS] + [
    (DEFAULT.method, d) for d in (2, 3, 4, 5) if d != DEFAULT.degree
]
MIDPOINT_KEY = "midpoint/" + DEFAULT_KEY
PEERS = ("astar", "astar_poly", "mcp", "gcs")
#: a peer path counts as shorter than the exact reference below ``1 - SHORTER_TOL`` (GCS's
#: length is that of 4000 samples, slightly below the curve's)
SHORTER_TOL = 1e-4
#: a path "reverses" when it turns by more than this between two consecutive 5 cm samples
REVERSAL_DEG = 150.0
#: the seed's figures and the issue's aim on a 384 x 384 map (tb3_world is 384 x 384)
SEED_REF = {"map_ms": 600.0, "total_ms": 1000.0, "aim_map_ms": 30.0, "aim_total_ms": 50.0}


def load_map(name):
    kind, arg = MAPS[name]
    if kind == "demo":
        return demo_map()
    if kind == "random":
        return random_map(arg)
    path = os.path.join(MAPS_DIR, arg)
    if not os.path.exists(path):
        return None
    if kind == "movingai":
        return load_movingai_map(path, resolution=MOVINGAI_RESOLUTION)
    return load_map_yaml(path)


def med(v):
    v = [x for x in v if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def max_curvature(path, per_interval=256):
    """Max curvature (1/m) of the piecewise-Bezier form of the B-spline, from its exact first
    and second derivatives (Bernstein form) at ``per_interval`` points of every interval;
    points where the speed is below 1e-9 of the curve's max speed are skipped (a stop has no
    curvature). Returns (max, number of skipped points)."""
    d = int(path.degree)
    Pb = np.asarray(path.bezier_points, float)
    m = (len(Pb) - 1) // d
    if d < 2 or m < 1:
        return 0.0, 0
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]  # (m, d+1, 2)
    d1 = d * m * np.diff(segs, axis=1)  # w.r.t. the global parameter t in [0, 1]
    d2 = (d - 1) * m * np.diff(d1, axis=1)
    u = np.linspace(0.0, 1.0, per_interval)
    v1 = np.einsum("sr,mrc->msc", bernstein_matrix(d - 1, u), d1).reshape(-1, 2)
    v2 = np.einsum("sr,mrc->msc", bernstein_matrix(d - 2, u), d2).reshape(-1, 2)
    speed = np.hypot(v1[:, 0], v1[:, 1])
    ok = speed > 1e-9 * max(speed.max(), 1e-300)
    cross = np.abs(v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0])
    if not ok.any():
        return float("nan"), int(len(speed))
    return float(np.max(cross[ok] / speed[ok] ** 3)), int(np.sum(~ok))


def _rounded(obj, digits=6):
    """JSON-ready copy with floats rounded to ``digits`` significant digits."""
    if isinstance(obj, dict):
        return OrderedDict((k, _rounded(v, digits)) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return [_rounded(v, digits) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return float("%.*g" % (digits, v)) if math.isfinite(v) else None
    return obj


def _clearance(grid, P):
    return float(np.min(grid.clearance(peers.densify(P, grid.resolution / 4.0))))


def _decimate(P, k=400):
    P = np.asarray(P, float)
    if len(P) > k:
        P = P[np.unique(np.linspace(0, len(P) - 1, k).round().astype(int))]
    return np.round(P, 4).tolist()


# ----------------------------------------------------------------------------- one map
def bench_map(name, grid, args, available, log):
    offset = args.safety_offset
    mopts = MapBuildOptions(safety_offset=offset)
    config = PlannerConfig(map=mopts, path=PathOptions(solver=args.solver or DEFAULT.solver))
    build_ms, index_ms, pmap = [], [], None
    for _ in range(args.reps):
        t0 = time.perf_counter()
        pmap = build_polytope_map(grid, mopts)
        t1 = time.perf_counter()
        prepare(pmap)
        build_ms.append((t1 - t0) * 1e3)
        index_ms.append((time.perf_counter() - t1) * 1e3)
    planner = PolytopePlanner(grid, config, pmap=pmap)
    prim = [p for p in pmap.polytopes if p.region == pmap.primary_region]
    rec = OrderedDict(
        name=name,
        shape=list(grid.occupied.shape),
        resolution=float(grid.resolution),
        safety_offset=offset,
        n_polytopes=len(pmap.polytopes),
        n_primary=len(prim),
        n_portals=len(pmap.portals),
        n_regions=int(pmap.stats.get("n_regions", 0)),
        map_ms=build_ms,
        index_ms=index_ms,
        peer_prep_ms={},
        pairs=[],
    )
    rng = np.random.default_rng([args.seed, zlib.crc32(name.encode())])
    starts = sample_points(pmap, args.pairs, rng)
    goals = sample_points(pmap, args.pairs, rng)
    oracle = None
    if len(prim) <= args.oracle_max_polytopes:
        t0 = time.perf_counter()
        oracle = VisibilityOracle([p.vertices for p in prim])
        rec["oracle_build_s"] = time.perf_counter() - t0

    grid_peers = {}
    for pname in ("astar", "astar_poly", "mcp"):
        if pname in available:
            grid_peers[pname] = peers.GridPeer(
                grid,
                offset,
                backend="mcp" if pname == "mcp" else "astar",
                pmap=pmap if pname == "astar_poly" else None,
            )
            rec["peer_prep_ms"][pname] = grid_peers[pname].prep_ms
    gcs = None
    n_gcs = args.gcs_pairs if len(prim) <= args.gcs_full_max else args.gcs_pairs_large
    if "gcs" in available and n_gcs > 0:
        gcs = peers.GcsPeer(pmap, time_limit=args.gcs_time_limit)
        rec["peer_prep_ms"]["gcs"] = gcs.prep_ms
        rec["gcs_prune"] = len(prim) > args.gcs_full_max
    example = None
    gcs_spent = 0.0  # s

    # warm-up (first-call imports, caches)
    try:
        planner.plan(starts[0], goals[0])
    except PolytopePlannerError:
        pass
    for i, (s, g) in enumerate(zip(starts, goals)):
        pr = OrderedDict(start=s.tolist(), goal=g.tolist(), ours=OrderedDict(), peers={})
        rec["pairs"].append(pr)
        try:
            base = planner.plan(s, g)
        except PolytopePlannerError as exc:
            pr["error"] = "%s: %s" % (type(exc).__name__, exc)
            log("  pair %d: %s" % (i, pr["error"]))
            continue
        seq = base.sequence
        cand = None
        exact = float(seq.length)
        pr["exact"] = exact
        pr["q"] = int(seq.q)
        pr["moved"] = seq.start_move is not None or seq.goal_move is not None
        if oracle is not None:
            L, _ = oracle.shortest(seq.start, seq.goal)
            pr["oracle_rel_err"] = abs(exact - L) / max(L, 1e-12)
        runs = [((m, d), None) for m, d in CONFIGS] + [
            ((DEFAULT.method, DEFAULT.degree), "midpoint")
        ]
        for (method, degree), rule in runs:
            key = ("midpoint/" if rule else "") + "%s/%d" % (method, degree)
            sopts = SequenceOptions(rule=rule) if rule else None
            times = {"sequence": [], "optimisation": [], "total": []}
            try:
                for _ in range(args.reps):
                    res = planner.plan(s, g, sequence_options=sopts, method=method, degree=degree)
                    for k in times:
                        times[k].append(res.timings_ms[k])
            except PolytopePlannerError as exc:
                pr["ours"][key] = {"error": "%s: %s" % (type(exc).__name__, exc)}
                log("  pair %d %s: %s" % (i, key, pr["ours"][key]["error"]))
                continue
            path = res.path
            kappa, stops = max_curvature(path)
            entry = OrderedDict(
                seq_ms=med(times["sequence"]),
                opt_ms=med(times["optimisation"]),
                total_ms=med(times["total"]),
                ratio=float(path.length) / exact if exact > 0 else 1.0,
                min_clearance=float(path.min_clearance),
                max_curvature=kappa,
                stops=stops,
                max_turn_deg=peers.max_turn_deg(path.points),
                method=path.method,
                fallback=path.fallback_reason,
                n_ctrl=int(len(path.control_points)),
            )
            if rule:
                entry["corridor_ratio"] = float(res.sequence.length) / exact if exact > 0 else 1.0
            pr["ours"][key] = entry
            if key == DEFAULT_KEY:
                cand = {"pair": i, "q": int(seq.q), "ours": _decimate(path.points)}
        for pname, peer in grid_peers.items():
            times = []
            try:
                for _ in range(args.peer_reps):
                    out = peer.plan(seq.start, seq.goal)
                    times.append(out.time_ms)
            except Exception as exc:  # noqa: BLE001 - a peer's crash is a result, not the end
                out = peers.PeerResult(False, message="%s: %s" % (type(exc).__name__, exc))
            pr["peers"][pname] = _peer_entry(out, times, exact, grid)
        if gcs is not None and i < n_gcs and gcs_spent < args.gcs_budget:
            regions = None
            t0 = time.perf_counter()
            if rec["gcs_prune"]:
                regions = peers.corridor_regions(pmap, seq.indices, args.gcs_hops)
            prune_ms = (time.perf_counter() - t0) * 1e3
            try:
                out = gcs.plan(seq.start, seq.goal, regions=regions)
            except Exception as exc:  # noqa: BLE001
                out = peers.PeerResult(False, message="%s: %s" % (type(exc).__name__, exc))
            pr["peers"]["gcs"] = _peer_entry(out, [out.time_ms], exact, grid)
            pr["peers"]["gcs"].update({k: float(v) for k, v in out.extra.items()})
            pr["peers"]["gcs"]["prune_ms"] = prune_ms
            gcs_spent += out.time_ms / 1e3
        # the example figure: the longest corridor among the pairs where every peer ran
        if cand is not None and cand["pair"] == i:
            for pname, e in pr["peers"].items():
                if e.get("ok") and e.get("_points") is not None:
                    cand[pname] = _decimate(e["_points"])
            score = (len(cand), cand["q"])
            if example is None or score > (len(example), example["q"]):
                example = cand
        for e in pr["peers"].values():
            e.pop("_points", None)
        log(
            "  pair %d/%d q=%d exact %.2f m  ours %.1f ms%s"
            % (
                i + 1,
                args.pairs,
                seq.q,
                exact,
                pr["ours"].get(DEFAULT_KEY, {}).get("total_ms", float("nan")),
                "".join(
                    "  %s %.1f ms" % (k, v.get("time_ms", float("nan")))
                    for k, v in pr["peers"].items()
                ),
            )
        )
    rec["example"] = example
    return rec


def _peer_entry(out, times, exact, grid):
    e = OrderedDict(ok=bool(out.ok), time_ms=med(times), message=out.message)
    if out.ok:
        e.update(
            ratio=out.length / exact if exact > 0 else 1.0,
            max_turn_deg=out.max_turn_deg,
            min_clearance=_clearance(grid, out.points),
            snapped=bool(out.snapped),
        )
        e.update({k: float(v) for k, v in out.extra.items()})
        e["_points"] = out.points
    return e


# ----------------------------------------------------------------------------- summaries
def _vals(rec, fn):
    out = []
    for pr in rec["pairs"]:
        try:
            v = fn(pr)
        except (KeyError, TypeError):
            continue
        if v is not None:
            out.append(v)
    return out


def ours(rec, key, field):
    return _vals(rec, lambda pr: pr["ours"][key][field])


def peer(rec, name, field):
    return _vals(rec, lambda pr: pr["peers"][name][field] if pr["peers"][name]["ok"] else None)


def peer_count(rec, name):
    n = sum(1 for pr in rec["pairs"] if name in pr.get("peers", {}))
    ok = sum(1 for pr in rec["pairs"] if pr.get("peers", {}).get(name, {}).get("ok"))
    return n, ok


def clearance_bound(rec):
    """The polytope map's clearance guarantee with the default RDP tolerance (half a cell)."""
    return rec["safety_offset"] - (0.5 + math.sqrt(0.5) - 0.5) * rec["resolution"]


def speedup(peer_ms, ours_ms):
    v = peer_ms / ours_ms if ours_ms > 0 else float("nan")
    return "-" if not np.isfinite(v) else ("%.0fx" % v if v >= 10 else "%.2gx" % v)


def fmt(v, spec="%.1f"):
    return "-" if v is None or not np.isfinite(v) else spec % v


def machine_info():
    info = OrderedDict()
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info["cpu"] = cpu
    info["cores"] = os.cpu_count()
    try:
        with open("/proc/meminfo") as f:
            kb = int(f.readline().split()[1])
        info["memory_gib"] = round(kb / 2**20, 1)
    except (OSError, ValueError, IndexError):
        pass
    info["os"] = platform.platform()
    try:
        info["load_avg"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    info["python"] = platform.python_version()
    import cv2
    import scipy
    import shapely

    info["numpy"] = np.__version__
    info["scipy"] = scipy.__version__
    info["shapely"] = shapely.__version__
    info["opencv"] = cv2.__version__
    try:
        from importlib.metadata import version

        info["cyipopt"] = version("cyipopt")
    except Exception:  # noqa: BLE001
        info["cyipopt"] = "-"
    info.update(peers.peer_versions())
    try:
        rev = subprocess.run(
            ["git", "-C", REPO, "rev-parse", "--short", "HEAD"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        ).stdout.strip()
        info["git"] = rev or "?"
    except OSError:
        info["git"] = "?"
    return info


def summary_rows(results):
    """Headline numbers per map (medians over pairs of the per-pair medians)."""
    rows = []
    for rec in results["maps"]:
        n_ok = len(ours(rec, DEFAULT_KEY, "total_ms"))
        row = OrderedDict(
            map=rec["name"],
            size="%dx%d" % (rec["shape"][1], rec["shape"][0]),
            polytopes=rec["n_polytopes"],
            primary=rec["n_primary"],
            map_ms=med(rec["map_ms"]),
            index_ms=med(rec["index_ms"]),
            pairs=len(rec["pairs"]),
            ok=n_ok,
            q=med(_vals(rec, lambda pr: pr["q"])),
            seq_ms=med(ours(rec, DEFAULT_KEY, "seq_ms")),
            opt_ms=med(ours(rec, DEFAULT_KEY, "opt_ms")),
            total_ms=med(ours(rec, DEFAULT_KEY, "total_ms")),
            total_p90=float(np.percentile(ours(rec, DEFAULT_KEY, "total_ms"), 90))
            if n_ok
            else float("nan"),
            ratio=med(ours(rec, DEFAULT_KEY, "ratio")),
            ratio_max=max(ours(rec, DEFAULT_KEY, "ratio") or [float("nan")]),
        )
        for p in PEERS:
            row[p + "_ms"] = med(peer(rec, p, "time_ms"))
            row[p + "_ratio"] = med(peer(rec, p, "ratio"))
            row[p + "_n"], row[p + "_ok"] = peer_count(rec, p)
        rows.append(row)
    return rows


def headline_table(results):
    """The README table: medians per map (GCS marked * where it got the pruned graph)."""
    lines = [
        "| map | cells | polytopes | map ms | query ms (seq + opt) | length ratio |"
        " grid A* ms | A* ratio (in polytopes) | GCS ms | GCS ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for rec, r in zip(results["maps"], summary_rows(results)):
        lines.append(
            "| %s | %s | %d | %s | %s (%s + %s) | %s | %s | %s (%s) | %s%s | %s |"
            % (
                SHORT.get(r["map"], r["map"]),
                r["size"],
                r["polytopes"],
                fmt(r["map_ms"], "%.0f"),
                fmt(r["total_ms"]),
                fmt(r["seq_ms"], "%.2f"),
                fmt(r["opt_ms"]),
                fmt(r["ratio"], "%.3f"),
                fmt(r["astar_ms"]),
                fmt(r["astar_ratio"], "%.3f"),
                fmt(r["astar_poly_ratio"], "%.3f"),
                fmt(r["gcs_ms"], "%.0f"),
                "*" if rec.get("gcs_prune") and np.isfinite(r["gcs_ms"]) else "",
                fmt(r["gcs_ratio"], "%.3f"),
            )
        )
    return "\n".join(lines)


def markdown(results, figures):
    args = results["args"]
    mi = results["machine"]
    L = []
    w = L.append
    w("# Benchmark: polytope planner vs grid A*, grid Dijkstra and Drake GCS")
    w("")
    w(
        "Generated by `%s` (%s). Every figure is a median over the pairs of the per-pair"
        " median over %d repetitions, unless stated."
        % (results["command"].strip(), results["date"], args["reps"])
    )
    w("")
    w("## Machine")
    w("")
    w(
        "%s, %s cores, %s GiB, %s; Python %s, numpy %s, scipy %s, shapely %s, OpenCV %s,"
        " cyipopt %s; peers: pyastar2d %s, scikit-image %s, drake %s; git %s. The machine is"
        " shared with other jobs (load average %s at the start, %s at the end; the run took"
        " %.0f s), so times are indicative."
        % (
            mi["cpu"],
            mi["cores"],
            mi.get("memory_gib", "?"),
            mi["os"],
            mi["python"],
            mi["numpy"],
            mi["scipy"],
            mi["shapely"],
            mi["opencv"],
            mi["cyipopt"],
            mi["pyastar2d"],
            mi["scikit-image"],
            mi["drake"],
            mi["git"],
            mi.get("load_avg", "?"),
            results.get("load_avg_end", "?"),
            results.get("wall_s", float("nan")),
        )
    )
    w("")
    w("## Set-up")
    w("")
    w(
        "- Safety offset %.2f m everywhere (MovingAI map: 1 cell = %.1f m, so that its one-cell"
        " doors stay open). %d seeded pairs per map (seed %d), uniform by area in the primary"
        " region's polytopes. Our planner: `PolytopePlanner` with default options (method `%s`,"
        " degree %d, solver `%s`), every method at degree %d and degrees 2..5 of the default"
        " method; the polytope map is built once per map (its time: median of %d builds)."
        % (
            args["safety_offset"],
            MOVINGAI_RESOLUTION,
            args["pairs"],
            args["seed"],
            DEFAULT.method,
            DEFAULT.degree,
            args["solver"] or DEFAULT.solver,
            DEFAULT.degree,
            args["reps"],
        )
    )
    w(
        "- *Query* = `PolytopePlanner.plan` = sequence search + optimisation (incl. the"
        " certificate). *Length ratio* = path length / exact shortest length with the same"
        " clearance, i.e. the shortest polyline in the union of the primary region's polytopes"
        " (`PolytopeSequence.length`; checked against an independent visibility-graph oracle on"
        " maps with <= %d primary polytopes: max relative difference in the table below)."
        % args["oracle_max_polytopes"]
    )
    w(
        "- *Max curvature*: from the exact first and second derivatives of the B-spline's"
        " Bezier pieces at 256 points per interval, kappa = |x'y'' - y'x''| / |r'|^3 (points"
        " where |r'| < 1e-9 max|r'| skipped). *Max turn*: the largest heading change between"
        " consecutive path points (ours: 5 cm samples; grid peers: consecutive cells; GCS: 4000"
        " samples in time). *Min clearance*: exact distance to the obstacle cell squares"
        " (`GridMap.clearance`) along the path."
    )
    w(
        "- *Grid A\\**: `pyastar2d.astar_path` (8-connected, every move costs the entered"
        " cell's weight 1, L-inf heuristic: Chebyshev-shortest). *Grid Dijkstra*:"
        " `skimage.graph.MCP_Geometric` (8-connected, steps cost their length:"
        " octile-shortest). Both on the grid inflated by the same offset (a cell is blocked"
        " when its centre's exact clearance is below the offset); path = start, cell centres,"
        " goal (8-connected moves may cut an obstacle corner: neither peer forbids diagonal"
        " moves between two blocked cells, which shows at 1 m cells on 32room_000); inflation"
        " time reported separately (`prep`). *Grid A\\* in the polytopes*: the"
        " same A\\* with the cells whose centre is outside the primary region's polytopes"
        " blocked too, i.e. in the same free space as ours (the plain inflation keeps narrow"
        " passages that the polytope map's conservative erosion closes: *shorter than exact*"
        " counts the pairs where that made the grid path shorter than our exact reference; in"
        " the polytopes it can still happen where a diagonal move crosses a pinch between"
        " polytopes that touch without a portal, or an obstacle corner)."
        " %d repetition(s)." % args["peer_reps"]
    )
    st = peers.GCS_SETTINGS
    w(
        "- *GCS*: Drake `GcsTrajectoryOptimization` (2D), one `HPolyhedron` per polytope of"
        " the primary region, edges = our portals (both directions), Bezier order %d,"
        " `AddPathLengthCost(1)`, `AddPathContinuityConstraints(%d)`, h in [%g, %g],"
        " convex relaxation + preprocessing + rounding (max %d rounded paths), solver chosen by"
        " Drake (Clarabel; Mosek is not licensed here), Clarabel time limit %g s. Time ="
        " building the graph + `SolvePath`. One repetition, the first %d pairs of each map,"
        " stopping when a map's GCS time exceeds %g s. On maps with more than %d primary"
        " polytopes, where one full-map solve takes minutes (willow, 1457 polytopes: 208 s for"
        " one pair), GCS gets only the *relevant* polytopes: our corridor and every polytope"
        " within %d portal hops of it (marked *pruned*; its time is then a lower bound of a"
        " full-map solve, and it benefits from our sequence search), and only the first %d"
        " pairs. Path continuity of r(s) allows r'(s) = 0 at a junction, so GCS's curve may"
        " stop and turn at a polytope corner (see its max turn)."
        % (
            st["order"],
            st["continuity"],
            st["h_min"],
            st["h_max"],
            st["max_rounded_paths"],
            args["gcs_time_limit"],
            args["gcs_pairs"],
            args["gcs_budget"],
            args["gcs_full_max"],
            args["gcs_hops"],
            args["gcs_pairs_large"],
        )
    )
    w("")
    w("## Headline")
    w("")
    w(headline_table(results))
    w("")
    w(
        "Medians over the pairs. *map ms*: building the polytope map (once per map); *query*:"
        " one `plan()` call (sequence search + optimisation + certificate, method `%s`, degree"
        " %d); *ratio*: length / exact shortest length with the same clearance; grid A\\*"
        " (pyastar2d) on the grid inflated by the same offset, in brackets the same A\\*"
        " restricted to the polytopes; GCS: Drake's GcsTrajectoryOptimization on our"
        " polytopes, * = given only our corridor's neighbourhood (%d hops)."
        % (DEFAULT.method, DEFAULT.degree, args["gcs_hops"])
    )
    w("")
    rows = summary_rows(results)
    tb = [r for r in rows if r["map"] == "tb3_world"]
    if tb:
        r = tb[0]
        w(
            "Goal on a 384 x 384 map (tb3_world is 384 x 384): the seed needed %.0f ms for the"
            " polytope map and %.0f ms in total; the aim is 20x faster (%.0f ms map, %.0f ms"
            " total). Measured: map %.1f ms, map + one query %.1f ms (query median %.1f ms,"
            " p90 %.1f ms) -> %.0fx / %.0fx faster than the seed."
            % (
                SEED_REF["map_ms"],
                SEED_REF["total_ms"],
                SEED_REF["aim_map_ms"],
                SEED_REF["aim_total_ms"],
                r["map_ms"],
                r["map_ms"] + r["total_ms"],
                r["total_ms"],
                r["total_p90"],
                SEED_REF["map_ms"] / r["map_ms"],
                SEED_REF["total_ms"] / (r["map_ms"] + r["total_ms"]),
            )
        )
        w("")
    w(
        "Peer query time over our query time (default method), per map (> 1: ours is faster;"
        " neither side counts its one-off per-map preparation: our polytope map, the grid's"
        " inflation):"
    )
    w("")
    w("| map | grid A* / ours | grid Dijkstra / ours | GCS / ours |")
    w("|---|---:|---:|---:|")
    for r in rows:
        w(
            "| %s | %s | %s | %s |"
            % (
                SHORT.get(r["map"], r["map"]),
                speedup(r["astar_ms"], r["total_ms"]),
                speedup(r["mcp_ms"], r["total_ms"]),
                speedup(r["gcs_ms"], r["total_ms"]),
            )
        )
    w("")
    w("## Polytope map and sequence")
    w("")
    w(
        "| map | cells | resolution m | polytopes (primary) | portals | regions | map ms |"
        " index ms | pairs ok | q median | sequence ms | oracle max rel. diff | moved |"
    )
    w("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rec, r in zip(results["maps"], rows):
        errs = _vals(rec, lambda pr: pr.get("oracle_rel_err"))
        w(
            "| %s | %s | %.2f | %d (%d) | %d | %d | %.1f | %.1f | %d/%d | %s | %s | %s | %d |"
            % (
                SHORT.get(r["map"], r["map"]),
                r["size"],
                rec["resolution"],
                rec["n_polytopes"],
                rec["n_primary"],
                rec["n_portals"],
                rec["n_regions"],
                r["map_ms"],
                r["index_ms"],
                r["ok"],
                r["pairs"],
                fmt(r["q"], "%.0f"),
                fmt(r["seq_ms"], "%.3f"),
                ("%.1e" % max(errs)) if errs else "not run",
                sum(1 for pr in rec["pairs"] if pr.get("moved")),
            )
        )
    w("")
    w("## Our planner per method and degree")
    w("")
    w(
        "Times in ms; ratio = length / exact; clearance in m (min over pairs; *bound*: the"
        " polytope map's documented guarantee o_p - eps_rdp - 0.21 cell with the default RDP"
        " tolerance of half a cell); curvature in 1/m (median and max over pairs of the per-path"
        " max); max turn: median over pairs; reversals: pairs whose path turns by more than"
        " %.0f deg between two consecutive 5 cm samples (a cusp); fallbacks: paths not produced"
        " by the requested method (`bezier_min` retried as `bezier_guarantee`, or the algebraic"
        " point after a solver failure or time-out)." % REVERSAL_DEG
    )
    w("")
    w(
        "| map | method | degree | sequence | optimisation | total | total p90 | ratio median |"
        " ratio max | min clearance (bound) | max curvature median / max | max turn deg |"
        " reversals | fallbacks |"
    )
    w("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    keys = ["%s/%d" % c for c in CONFIGS] + [MIDPOINT_KEY]
    for rec in results["maps"]:
        for key in keys:
            tot = ours(rec, key, "total_ms")
            if not tot:
                continue
            parts = key.split("/")
            method = parts[-2] + (" (midpoint rule)" if parts[0] == "midpoint" else "")
            kap = ours(rec, key, "max_curvature")
            fb = sum(
                1
                for pr in rec["pairs"]
                if key in pr.get("ours", {})
                and (pr["ours"][key].get("error") or pr["ours"][key].get("fallback"))
            )
            w(
                "| %s | %s | %s | %.3f | %.1f | %.1f | %.1f | %.4f | %.4f | %.3f (%.3f) | %s / %s |"
                " %s | %d | %d |"
                % (
                    SHORT.get(rec["name"], rec["name"]),
                    method,
                    parts[-1],
                    med(ours(rec, key, "seq_ms")),
                    med(ours(rec, key, "opt_ms")),
                    med(tot),
                    float(np.percentile(tot, 90)),
                    med(ours(rec, key, "ratio")),
                    max(ours(rec, key, "ratio")),
                    min(ours(rec, key, "min_clearance")),
                    clearance_bound(rec),
                    fmt(med(kap), "%.3g"),
                    fmt(max(kap) if kap else float("nan"), "%.3g"),
                    fmt(med(ours(rec, key, "max_turn_deg")), "%.1f"),
                    sum(1 for v in ours(rec, key, "max_turn_deg") if v > REVERSAL_DEG),
                    fb,
                )
            )
    mids = [r for r in results["maps"] if ours(r, MIDPOINT_KEY, "corridor_ratio")]
    if mids:
        w("")
        w(
            "Midpoint rule (the seed's route choice): its corridor's shortest polyline over the"
            " exact shortest length, median / max / pairs where it is longer:"
            + "; ".join(
                " %s %.4f / %.4f / %d"
                % (
                    SHORT.get(r["name"], r["name"]),
                    med(ours(r, MIDPOINT_KEY, "corridor_ratio")),
                    max(ours(r, MIDPOINT_KEY, "corridor_ratio")),
                    sum(1 for v in ours(r, MIDPOINT_KEY, "corridor_ratio") if v > 1 + 1e-9),
                )
                for r in mids
            )
            + "."
        )
    w("")
    w("## Peers")
    w("")
    w(
        "| map | peer | prep ms | pairs ok | time median ms | p90 | ratio median | ratio max |"
        " shorter than exact | min clearance | max turn deg median / max | snapped |"
        " GCS regions |"
    )
    w("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    names = {
        "astar": "grid A* (pyastar2d)",
        "astar_poly": "grid A* in the polytopes",
        "mcp": "grid Dijkstra (skimage)",
        "gcs": "Drake GCS",
    }
    for rec in results["maps"]:
        for p in PEERS:
            n, ok = peer_count(rec, p)
            if n == 0:
                continue
            t = peer(rec, p, "time_ms")
            rat = peer(rec, p, "ratio")
            turn = peer(rec, p, "max_turn_deg")
            w(
                "| %s | %s | %s | %d/%d | %s | %s | %s | %s | %d | %s | %s / %s | %d | %s |"
                % (
                    SHORT.get(rec["name"], rec["name"]),
                    names[p] + (" (pruned)" if p == "gcs" and rec.get("gcs_prune") else ""),
                    fmt(rec["peer_prep_ms"].get(p, float("nan")), "%.0f"),
                    ok,
                    n,
                    fmt(med(t)),
                    fmt(float(np.percentile(t, 90)) if t else float("nan")),
                    fmt(med(rat), "%.4f"),
                    fmt(max(rat) if rat else float("nan"), "%.4f"),
                    sum(1 for v in rat if v < 1 - SHORTER_TOL),
                    fmt(min(peer(rec, p, "min_clearance") or [float("nan")]), "%.3f"),
                    fmt(med(turn), "%.0f"),
                    fmt(max(turn) if turn else float("nan"), "%.0f"),
                    len([v for v in peer(rec, p, "snapped") if v]),
                    fmt(med(peer(rec, p, "regions")), "%.0f") if p == "gcs" else "",
                )
            )
    fails = []
    for rec in results["maps"]:
        for i, pr in enumerate(rec["pairs"]):
            if pr.get("error"):
                fails.append("%s pair %d: %s" % (rec["name"], i, pr["error"]))
            for k, e in pr.get("ours", {}).items():
                if e.get("error"):
                    fails.append("%s pair %d %s: %s" % (rec["name"], i, k, e["error"]))
            for k, e in pr.get("peers", {}).items():
                if not e.get("ok"):
                    fails.append("%s pair %d %s: %s" % (rec["name"], i, k, e.get("message")))
    w("")
    if fails:
        w("Failures:")
        w("")
        for f in fails:
            w("- " + f)
    else:
        w("No failure: every plan of ours and every peer query returned a path.")
    if figures:
        w("")
        w("## Figures")
        w("")
        for f, caption in figures:
            w("![%s](%s)" % (caption, f))
            w("")
            w("*%s*" % caption)
            w("")
    return "\n".join(L).rstrip() + "\n"


# ----------------------------------------------------------------------------- figures
def make_figures(results, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    maps = results["maps"]
    labels = [SHORT.get(r["name"], r["name"]) for r in maps]
    x = np.arange(len(maps))

    # 1. time per stage
    fig, ax = plt.subplots(figsize=(11, 5))
    series = [
        ("polytope map (once per map)", [med(r["map_ms"]) for r in maps], "#4c72b0"),
        ("sequence", [med(ours(r, DEFAULT_KEY, "seq_ms")) for r in maps], "#55a868"),
        ("optimisation", [med(ours(r, DEFAULT_KEY, "opt_ms")) for r in maps], "#8fbc8f"),
        ("our query total", [med(ours(r, DEFAULT_KEY, "total_ms")) for r in maps], "#2d6a4f"),
        ("grid A*", [med(peer(r, "astar", "time_ms")) for r in maps], "#dd8452"),
        ("grid Dijkstra", [med(peer(r, "mcp", "time_ms")) for r in maps], "#c44e52"),
        ("Drake GCS", [med(peer(r, "gcs", "time_ms")) for r in maps], "#8172b3"),
    ]
    series = [s for s in series if np.any(np.isfinite(s[1]))]
    bw = 0.8 / len(series)
    for k, (lab, vals, col) in enumerate(series):
        ax.bar(x - 0.4 + (k + 0.5) * bw, vals, bw, label=lab, color=col)
    ax.set_yscale("log")
    ax.set_ylabel("median time per map / per query (ms, log)")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(
        "Time per stage (ours: %s, degree %d) and peers" % (DEFAULT.method, DEFAULT.degree)
    )
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "time_per_stage.png"), dpi=110)
    plt.close(fig)
    figs.append(("time_per_stage.png", "Median time per stage and per planner (log scale)."))

    # 2. length ratio distributions
    fig, ax = plt.subplots(figsize=(11, 5))
    groups = [
        ("ours (%s)" % DEFAULT.method, lambda r: ours(r, DEFAULT_KEY, "ratio"), "#2d6a4f"),
        (
            "ours (bezier_min)",
            lambda r: ours(r, "bezier_min/%d" % DEFAULT.degree, "ratio"),
            "#95d5b2",
        ),
        ("grid A*", lambda r: peer(r, "astar", "ratio"), "#dd8452"),
        ("grid A* in the polytopes", lambda r: peer(r, "astar_poly", "ratio"), "#f2b880"),
        ("grid Dijkstra", lambda r: peer(r, "mcp", "ratio"), "#c44e52"),
        ("Drake GCS", lambda r: peer(r, "gcs", "ratio"), "#8172b3"),
    ]
    groups = [g for g in groups if any(g[1](r) for r in maps)]
    bw = 0.8 / len(groups)
    for k, (lab, fn, col) in enumerate(groups):
        data = [fn(r) or [np.nan] for r in maps]
        pos = x - 0.4 + (k + 0.5) * bw
        bp = ax.boxplot(
            data,
            positions=pos,
            widths=bw * 0.9,
            patch_artist=True,
            showfliers=True,
            flierprops=dict(markersize=2),
        )
        for b in bp["boxes"]:
            b.set_facecolor(col)
        ax.plot([], [], "s", color=col, label=lab)
    ax.axhline(1.0, color="k", lw=0.6)
    allv = [v for _, fn, _ in groups for r in maps for v in fn(r)]
    lo = min(allv) if allv else 1.0
    if lo < 0.85:
        ax.set_ylim(0.85, None)
        ax.text(
            0.01,
            0.02,
            "y axis cut at 0.85 (lowest value %.2f: a grid path through a passage that the"
            " polytope map closes)" % lo,
            transform=ax.transAxes,
            fontsize=8,
        )
    ax.set_ylabel("path length / exact shortest length")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=5)
    ax.set_title("Length ratio over the exact shortest path with the same clearance")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "length_ratio.png"), dpi=110)
    plt.close(fig)
    figs.append(("length_ratio.png", "Length ratio distributions per map and planner."))

    # 3. optimisation time per method / degree
    fig, ax = plt.subplots(figsize=(11, 4.5))
    keys = ["%s/%d" % c for c in CONFIGS]
    cols = plt.cm.viridis(np.linspace(0.05, 0.95, len(keys)))
    bw = 0.8 / len(keys)
    for k, key in enumerate(keys):
        vals = [med(ours(r, key, "opt_ms")) for r in maps]
        ax.bar(x - 0.4 + (k + 0.5) * bw, vals, bw, label=key.replace("/", " d="), color=cols[k])
    ax.set_yscale("log")
    ax.set_ylabel("median optimisation time (ms, log)")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    ax.set_title("Optimisation time per method and degree")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "optimisation_methods.png"), dpi=110)
    plt.close(fig)
    figs.append(("optimisation_methods.png", "Optimisation time per method and degree."))

    # 4. one example query
    ex_rec = next((r for r in maps if r["name"] == "tb3_world" and r.get("example")), None)
    ex_rec = ex_rec or next((r for r in maps if r.get("example")), None)
    if ex_rec is not None:
        grid = load_map(ex_rec["name"])
        if grid is not None:
            ex = ex_rec["example"]
            pmap = build_polytope_map(grid, MapBuildOptions(safety_offset=ex_rec["safety_offset"]))

            h, w_ = grid.occupied.shape
            fig, ax = plt.subplots(figsize=(7, 7 * h / w_))
            draw_map(ax, grid, pmap, alpha=0.3, linewidth=0.4)
            style = {
                "ours": ("#2d6a4f", "ours (%s d=%d)" % (DEFAULT.method, DEFAULT.degree), 2.0),
                "astar": ("#dd8452", "grid A*", 1.0),
                "mcp": ("#c44e52", "grid Dijkstra", 1.0),
                "gcs": ("#8172b3", "Drake GCS", 1.2),
            }
            for k in ("astar", "mcp", "gcs", "ours"):
                if k in ex:
                    P = np.asarray(ex[k])
                    col, lab, lw = style[k]
                    ax.plot(P[:, 0], P[:, 1], color=col, lw=lw, label=lab)
            pr = ex_rec["pairs"][ex["pair"]]
            ax.plot(*pr["start"], "go", ms=6)
            ax.plot(*pr["goal"], "r*", ms=9)
            ax.set_aspect("equal")
            P = np.vstack([np.asarray(ex[k]) for k in style if k in ex])
            pad = 0.5
            ax.set_xlim(
                min(P[:, 0].min(), pr["start"][0]) - pad, max(P[:, 0].max(), pr["goal"][0]) + pad
            )
            ax.set_ylim(
                min(P[:, 1].min(), pr["start"][1]) - pad, max(P[:, 1].max(), pr["goal"][1]) + pad
            )
            ax.legend(fontsize=8, loc="best")
            ax.set_title("%s, pair %d" % (SHORT.get(ex_rec["name"], ex_rec["name"]), ex["pair"]))
            fig.tight_layout()
            fig.savefig(os.path.join(out_dir, "example_paths.png"), dpi=110)
            plt.close(fig)
            figs.append(
                (
                    "example_paths.png",
                    "One query on %s: our path and the peers' paths."
                    % SHORT.get(ex_rec["name"], ex_rec["name"]),
                )
            )
    return figs


# ----------------------------------------------------------------------------- checks
def smoke_checks(results):
    """Problems that make ``--smoke`` fail (empty list: pass)."""
    bad = []
    for rec in results["maps"]:
        tol = 0.75 * rec["resolution"]  # polytope clearance >= o_p - eps_rdp - 0.21 cell
        if not rec["pairs"]:
            bad.append("%s: no pair" % rec["name"])
        for i, pr in enumerate(rec["pairs"]):
            if pr.get("error"):
                bad.append("%s pair %d: %s" % (rec["name"], i, pr["error"]))
                continue
            for key, e in pr["ours"].items():
                if e.get("error"):
                    bad.append("%s pair %d %s: %s" % (rec["name"], i, key, e["error"]))
                    continue
                if not (np.isfinite(e["ratio"]) and e["ratio"] >= 1 - 1e-6):
                    bad.append("%s pair %d %s: length ratio %r" % (rec["name"], i, key, e["ratio"]))
                if not e["min_clearance"] >= rec["safety_offset"] - tol:
                    bad.append(
                        "%s pair %d %s: clearance %.4f < %.4f"
                        % (rec["name"], i, key, e["min_clearance"], rec["safety_offset"] - tol)
                    )
            if pr.get("oracle_rel_err", 0.0) > 1e-6:
                bad.append(
                    "%s pair %d: exact length differs from the oracle by %.2e"
                    % (rec["name"], i, pr["oracle_rel_err"])
                )
            for p, e in pr["peers"].items():
                if not e.get("ok"):
                    bad.append(
                        "%s pair %d peer %s failed: %s" % (rec["name"], i, p, e.get("message"))
                    )
                elif not e["ratio"] >= 0.95:
                    bad.append("%s pair %d peer %s: ratio %.4f" % (rec["name"], i, p, e["ratio"]))
    return bad


# ----------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="*", default=None, choices=list(MAPS), help="default: all")
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3, help="repetitions of our timings")
    ap.add_argument("--peer-reps", type=int, default=None, help="repetitions of grid peers")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--safety-offset", type=float, default=0.2)
    ap.add_argument("--solver", default=None, help="PathOptions.solver (default: the package's)")
    ap.add_argument("--peers", default="astar,astar_poly,mcp,gcs", help="comma list, or 'none'")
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
    args = ap.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    if args.smoke:
        args.maps = args.maps or ["demo_map"]
        args.pairs = min(args.pairs, 3)
        args.reps = 1
        args.gcs_pairs = min(args.gcs_pairs, 1)
        args.gcs_pairs_large = min(args.gcs_pairs_large, 1)
    if args.peer_reps is None:
        args.peer_reps = args.reps
    out_dir = args.out_dir or (tempfile.mkdtemp(prefix="bench_smoke_") if args.smoke else HERE)
    os.makedirs(out_dir, exist_ok=True)

    if args.from_json:
        with open(args.from_json) as f:
            results = json.load(f)
    else:
        wanted = [] if args.peers == "none" else [p for p in args.peers.split(",") if p]
        for p in wanted:
            if p not in peers.PEER_MODULES:
                ap.error("unknown peer %r; valid: %s" % (p, ", ".join(peers.PEER_MODULES)))
        status = peers.ensure_peers(wanted, install=not args.no_install, log=log)
        available = [p for p, why in status.items() if not why]
        for p, why in status.items():
            if why:
                log("peer %s skipped: %s" % (p, why))
        results = OrderedDict(
            command="build/venv/bin/python benchmark/run_benchmark.py "
            + " ".join(argv if argv is not None else sys.argv[1:]),
            date=time.strftime("%Y-%m-%d %H:%M %Z"),
            args=vars(args),
            machine=machine_info(),
            peers_skipped={p: why for p, why in status.items() if why},
            maps=[],
        )
        t_all = time.perf_counter()
        for name in args.maps or list(MAPS):
            grid = load_map(name)
            if grid is None:
                log("skip %s: not found under %s" % (name, MAPS_DIR))
                continue
            log("map %s %s" % (name, grid.occupied.shape))
            t0 = time.perf_counter()
            results["maps"].append(bench_map(name, grid, args, available, log))
            log("map %s done in %.0f s" % (name, time.perf_counter() - t0))
            with open(os.path.join(out_dir, "results.json"), "w") as f:  # progress so far
                json.dump(_rounded(results), f, separators=(",", ":"))
        results["wall_s"] = time.perf_counter() - t_all
        results["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
        with open(os.path.join(out_dir, "results.json"), "w") as f:
            json.dump(_rounded(results), f, separators=(",", ":"))
    figures = make_figures(results, out_dir) if results["maps"] else []
    text = markdown(results, figures)
    with open(os.path.join(out_dir, "RESULTS.md"), "w") as f:
        f.write(text)
    print(headline_table(results))
    log("wrote %s" % os.path.join(out_dir, "RESULTS.md"))
    if args.smoke:
        bad = smoke_checks(results)
        if not results["maps"]:
            bad.append("no map was benchmarked")
        if bad:
            log("SMOKE FAILED:\n  " + "\n  ".join(bad))
            return 1
        log("smoke OK (%d map(s), %.0f s)" % (len(results["maps"]), results.get("wall_s", 0)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
