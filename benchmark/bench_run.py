"""Running the benchmark: our planner and the peers on the same seeded pairs of every map.

:func:`run_all` benchmarks the maps one after the other and returns the result (the structure
of ``results.json``, see :mod:`bench_common`); :func:`bench_map` does one map. Our planner is
used through its facade :class:`polytope_planner.planner.PolytopePlanner` only.
"""

import json
import math
import os
import platform
import subprocess
import time
import zlib
from collections import OrderedDict

import numpy as np
import peers
from bench_common import CONFIGS, DEFAULT, DEFAULT_KEY, MAPS, MAPS_DIR, load_map, med

from polytope_planner.errors import PolytopePlannerError
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.options import MapBuildOptions, PathOptions, SequenceOptions
from polytope_planner.path.bspline import bernstein_matrix
from polytope_planner.planner import PlannerConfig, PolytopePlanner
from polytope_planner.testing.oracle import VisibilityOracle, sample_points

__all__ = ["bench_map", "machine_info", "max_curvature", "rounded", "run_all"]

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
GRID_PEERS = ("astar", "astar_poly", "mcp")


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


def rounded(obj, digits=6):
    """JSON-ready copy with floats rounded to ``digits`` significant digits."""
    if isinstance(obj, dict):
        return OrderedDict((k, rounded(v, digits)) for k, v in obj.items())
    if isinstance(obj, (list, tuple)):
        return [rounded(v, digits) for v in obj]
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


def _error(exc):
    return "%s: %s" % (type(exc).__name__, exc)


# ----------------------------------------------------------------------------- one map
def _build(grid, args):
    """(planner, build times ms, index times ms): the polytope map built ``args.reps`` times."""
    mopts = MapBuildOptions(safety_offset=args.safety_offset)
    config = PlannerConfig(map=mopts, path=PathOptions(solver=args.solver or DEFAULT.solver))
    build_ms, index_ms, planner = [], [], None
    for _ in range(args.reps):
        t0 = time.perf_counter()
        pmap = build_polytope_map(grid, mopts)
        t1 = time.perf_counter()
        planner = PolytopePlanner(grid, config, pmap=pmap)  # builds the per-map query index
        build_ms.append((t1 - t0) * 1e3)
        index_ms.append((time.perf_counter() - t1) * 1e3)
    return planner, build_ms, index_ms


def _map_record(name, grid, pmap, offset, build_ms, index_ms):
    prim = [p for p in pmap.polytopes if p.region == pmap.primary_region]
    return OrderedDict(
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


class _Peers:
    """The peers prepared for one map (grid peers, GCS) and the GCS budget spent so far.

    ``grid_peers`` are the peers timed over ``args.peer_reps`` repetitions of every pair: the
    grid searches and ROS navigation's global_planner (a grid search too, on its costmap). A
    peer that cannot start on this map (global_planner's node) is recorded in
    ``rec["peer_errors"]`` and left out, so that the other peers still run. :meth:`close`
    stops the ROS node.
    """

    def __init__(self, grid, pmap, args, available, rec):
        self.grid_peers = {}
        for pname in GRID_PEERS:
            if pname in available:
                self.grid_peers[pname] = peers.GridPeer(
                    grid,
                    args.safety_offset,
                    backend="mcp" if pname == "mcp" else "astar",
                    pmap=pmap if pname == "astar_poly" else None,
                )
                rec["peer_prep_ms"][pname] = self.grid_peers[pname].prep_ms
        if "global_planner" in available:
            try:
                gp = peers.GlobalPlannerPeer(grid, args.safety_offset)
            except RuntimeError as exc:
                rec.setdefault("peer_errors", {})["global_planner"] = str(exc)
            else:
                self.grid_peers["global_planner"] = gp
                rec["peer_prep_ms"]["global_planner"] = gp.prep_ms
        self.gcs = None
        n_prim = rec["n_primary"]
        self.n_gcs = args.gcs_pairs if n_prim <= args.gcs_full_max else args.gcs_pairs_large
        if "gcs" in available and self.n_gcs > 0:
            self.gcs = peers.GcsPeer(pmap, time_limit=args.gcs_time_limit)
            rec["peer_prep_ms"]["gcs"] = self.gcs.prep_ms
            rec["gcs_prune"] = n_prim > args.gcs_full_max
        self.gcs_spent = 0.0  # s

    def close(self):
        """Stop global_planner's node: the next map starts its own on a fresh costmap."""
        gp = self.grid_peers.get("global_planner")
        if gp is not None:
            gp.close()


def _peer_entry(out, times, exact, grid):
    e = OrderedDict(ok=bool(out.ok), time_ms=med(times), message=out.message)
    if out.ok:
        e.update(
            length=out.length,
            ratio=out.length / exact if exact > 0 else 1.0,
            max_turn_deg=out.max_turn_deg,
            min_clearance=_clearance(grid, out.points),
            snapped=bool(out.snapped),
        )
        e.update({k: float(v) for k, v in out.extra.items()})
        e["_points"] = out.points
    return e


def _ours_entry(res, times, exact, rule):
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
    return entry


def _run_ours(planner, s, g, pr, args, log, i):
    """Our entries of pair ``i`` for every configuration; returns the default path's points."""
    exact = pr["exact"]
    runs = [((m, d), None) for m, d in CONFIGS] + [((DEFAULT.method, DEFAULT.degree), "midpoint")]
    points = None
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
            pr["ours"][key] = {"error": _error(exc)}
            log("  pair %d %s: %s" % (i, key, pr["ours"][key]["error"]))
            continue
        pr["ours"][key] = _ours_entry(res, times, exact, rule)
        if key == DEFAULT_KEY:
            points = res.path.points
    return points


def _run_grid_peers(ps, seq, pr, args, grid):
    for pname, gp in ps.grid_peers.items():
        times = []
        try:
            for _ in range(args.peer_reps):
                out = gp.plan(seq.start, seq.goal)
                times.append(out.time_ms)
        except Exception as exc:  # noqa: BLE001 - a peer's crash is a result, not the end
            out = peers.PeerResult(False, message=_error(exc))
        pr["peers"][pname] = _peer_entry(out, times, pr["exact"], grid)


def _run_gcs(ps, pmap, seq, pr, args, grid, rec, i):
    if ps.gcs is None or i >= ps.n_gcs or ps.gcs_spent >= args.gcs_budget:
        return
    regions = None
    t0 = time.perf_counter()
    if rec["gcs_prune"]:
        regions = peers.corridor_regions(pmap, seq.indices, args.gcs_hops)
    prune_ms = (time.perf_counter() - t0) * 1e3
    try:
        out = ps.gcs.plan(seq.start, seq.goal, regions=regions)
    except Exception as exc:  # noqa: BLE001
        out = peers.PeerResult(False, message=_error(exc))
    e = _peer_entry(out, [out.time_ms], pr["exact"], grid)
    e.update({k: float(v) for k, v in out.extra.items()})
    e["prune_ms"] = prune_ms
    pr["peers"]["gcs"] = e
    ps.gcs_spent += out.time_ms / 1e3


def _example_candidate(i, q, points, pr):
    """Pair ``i``'s decimated paths (ours and every successful peer's) for the example figure."""
    cand = {"pair": i, "q": q, "ours": _decimate(points)}
    for pname, e in pr["peers"].items():
        if e.get("ok") and e.get("_points") is not None:
            cand[pname] = _decimate(e["_points"])
    return cand


def _log_pair(log, i, n, seq, exact, pr):
    log(
        "  pair %d/%d q=%d exact %.2f m  ours %.1f ms%s"
        % (
            i + 1,
            n,
            seq.q,
            exact,
            pr["ours"].get(DEFAULT_KEY, {}).get("total_ms", float("nan")),
            "".join(
                "  %s %.1f ms" % (k, v.get("time_ms", float("nan"))) for k, v in pr["peers"].items()
            ),
        )
    )


def _bench_pair(i, s, g, planner, oracle, ps, rec, args, log):
    """Benchmark one pair into ``rec["pairs"]``; returns its example candidate or None."""
    pr = OrderedDict(start=s.tolist(), goal=g.tolist(), ours=OrderedDict(), peers={})
    rec["pairs"].append(pr)
    try:
        base = planner.plan(s, g)
    except PolytopePlannerError as exc:
        pr["error"] = _error(exc)
        log("  pair %d: %s" % (i, pr["error"]))
        return None
    seq = base.sequence
    exact = float(seq.length)
    pr["exact"] = exact
    pr["q"] = int(seq.q)
    pr["moved"] = seq.start_move is not None or seq.goal_move is not None
    if oracle is not None:
        L, _ = oracle.shortest(seq.start, seq.goal)
        pr["oracle_rel_err"] = abs(exact - L) / max(L, 1e-12)
    points = _run_ours(planner, s, g, pr, args, log, i)
    _run_grid_peers(ps, seq, pr, args, planner.grid)
    _run_gcs(ps, planner.pmap, seq, pr, args, planner.grid, rec, i)
    cand = None if points is None else _example_candidate(i, int(seq.q), points, pr)
    for e in pr["peers"].values():
        e.pop("_points", None)
    _log_pair(log, i, args.pairs, seq, exact, pr)
    return cand


def bench_map(name, grid, args, available, log):
    """The record of one map: polytope map, then every pair with ours and the peers."""
    planner, build_ms, index_ms = _build(grid, args)
    pmap = planner.pmap
    rec = _map_record(name, grid, pmap, args.safety_offset, build_ms, index_ms)
    rng = np.random.default_rng([args.seed, zlib.crc32(name.encode())])
    starts = sample_points(pmap, args.pairs, rng)
    goals = sample_points(pmap, args.pairs, rng)
    oracle = None
    if rec["n_primary"] <= args.oracle_max_polytopes:
        t0 = time.perf_counter()
        prim = [p for p in pmap.polytopes if p.region == pmap.primary_region]
        oracle = VisibilityOracle([p.vertices for p in prim])
        rec["oracle_build_s"] = time.perf_counter() - t0
    ps = _Peers(grid, pmap, args, available, rec)
    if rec.get("peer_errors"):
        log("  peers left out on this map: %s" % rec["peer_errors"])
    example = None
    try:  # warm-up (first-call imports, caches)
        planner.plan(starts[0], goals[0])
    except PolytopePlannerError:
        pass
    try:
        for i, (s, g) in enumerate(zip(starts, goals)):
            cand = _bench_pair(i, s, g, planner, oracle, ps, rec, args, log)
            # the example figure: the longest corridor among the pairs where every peer ran
            if cand is not None:
                score = (len(cand), cand["q"])
                if example is None or score > (len(example), example["q"]):
                    example = cand
    finally:
        ps.close()
    rec["example"] = example
    return rec


# ----------------------------------------------------------------------------- all maps
def machine_info():
    """CPU, memory, OS, load and the versions of everything the numbers depend on."""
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
    info.update(_library_versions())
    info.update(peers.peer_versions())
    info["git"] = _git_revision()
    return info


def _library_versions():
    import cv2
    import scipy
    import shapely

    out = OrderedDict(
        numpy=np.__version__,
        scipy=scipy.__version__,
        shapely=shapely.__version__,
        opencv=cv2.__version__,
    )
    try:
        from importlib.metadata import version

        out["cyipopt"] = version("cyipopt")
    except Exception:  # noqa: BLE001
        out["cyipopt"] = "-"
    return out


def _git_revision():
    try:
        rev = subprocess.run(
            ["git", "-C", REPO, "rev-parse", "--short", "HEAD"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        ).stdout.strip()
        return rev or "?"
    except OSError:
        return "?"


def _write_json(results, out_dir):
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(rounded(results), f, separators=(",", ":"))


def run_all(args, command, status, out_dir, log):
    """Benchmark ``args.maps`` (default: all) with the peers whose ``status`` is empty.

    ``status`` is :func:`peers.ensure_peers`'s answer. Writes ``results.json`` into ``out_dir``
    after every map (progress so far) and at the end; returns the result.
    """
    available = [p for p, why in status.items() if not why]
    results = OrderedDict(
        command=command,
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
        _write_json(results, out_dir)
    results["wall_s"] = time.perf_counter() - t_all
    results["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
    _write_json(results, out_dir)
    return results
