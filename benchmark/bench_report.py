"""The text of the benchmark: RESULTS.md, the README's headline table and the smoke checks.

Everything here reads a result (the structure of ``results.json``, see :mod:`bench_common`)
and writes nothing; :func:`markdown` returns RESULTS.md, :func:`headline_table` the table the
README quotes and :func:`smoke_checks` the problems that make ``--smoke`` fail.
"""

import math
from collections import OrderedDict

import numpy as np
import peers
from bench_common import (
    CONFIGS,
    DEFAULT,
    DEFAULT_KEY,
    MIDPOINT_KEY,
    MOVINGAI_RESOLUTION,
    PEERS,
    label,
    med,
    ours,
    peer,
    peer_count,
    values,
)

__all__ = ["headline_table", "markdown", "smoke_checks", "summary_rows"]

#: a peer path counts as shorter than the exact reference below ``1 - SHORTER_TOL`` (GCS's
#: length is that of 4000 samples, slightly below the curve's)
SHORTER_TOL = 1e-4
#: a path "reverses" when it turns by more than this between two consecutive 5 cm samples
REVERSAL_DEG = 150.0
#: the paper's times on its 384 x 384 lab map (polytope map, whole query) and the aim, 20x
#: faster; tb3_world is 384 x 384
SEED_REF = {"map_ms": 600.0, "total_ms": 1000.0, "aim_map_ms": 30.0, "aim_total_ms": 50.0}


def clearance_bound(rec):
    """The polytope map's clearance guarantee with the default RDP tolerance (half a cell)."""
    return rec["safety_offset"] - (0.5 + math.sqrt(0.5) - 0.5) * rec["resolution"]


def speedup(peer_ms, ours_ms):
    v = peer_ms / ours_ms if ours_ms > 0 else float("nan")
    return "-" if not np.isfinite(v) else ("%.0fx" % v if v >= 10 else "%.2gx" % v)


def fmt(v, spec="%.1f"):
    return "-" if v is None or not np.isfinite(v) else spec % v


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
            q=med(values(rec, lambda pr: pr["q"])),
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
        row["ours_per_global_planner"] = med(values(rec, _ours_per_global_planner))
        rows.append(row)
    return rows


def _ours_per_global_planner(pr):
    """Our query time (default configuration) over global_planner's on the same pair.

    Per pair, not a ratio of the medians: both sides then see the same start and goal, whose
    distance sets much of either planner's time.
    """
    gp = pr["peers"]["global_planner"]
    return pr["ours"][DEFAULT_KEY]["total_ms"] / gp["time_ms"] if gp["ok"] else None


def headline_table(results):
    """The README table: medians per map (GCS marked * where it got the pruned graph).

    global_planner's columns (ROS navigation's C++ planner: time, length ratio, our query time
    over its, per pair) show "-" where no sourced workspace provided it.
    """
    lines = [
        "| map | cells | polytopes | map ms | query ms (seq + opt) | length ratio |"
        " grid A* ms | A* ratio (in polytopes) | GCS ms | GCS ratio |"
        " global_planner ms | global_planner ratio | ours / global_planner |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for rec, r in zip(results["maps"], summary_rows(results)):
        lines.append(
            "| %s | %s | %d | %s | %s (%s + %s) | %s | %s | %s (%s) | %s%s | %s | %s | %s | %s |"
            % (
                label(r["map"]),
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
                fmt(r["global_planner_ms"]),
                fmt(r["global_planner_ratio"], "%.3f"),
                fmt(r["ours_per_global_planner"], "%.2g"),
            )
        )
    return "\n".join(lines)


def _title(results, rows, w):
    """The title and how the numbers were made."""
    args = results["args"]
    w("# Benchmark: polytope planner vs grid A*, grid Dijkstra, Drake GCS and ROS global_planner")
    w("")
    w(
        "Generated by `%s` (%s). Every figure is a median over the pairs of the per-pair"
        " median over %d repetitions, unless stated."
        % (results["command"].strip(), results["date"], args["reps"])
    )


def _machine(results, rows, w):
    """The machine and the library versions."""
    mi = results["machine"]
    w("")
    w("## Machine")
    w("")
    w(
        "%s, %s cores, %s GiB, %s; Python %s, numpy %s, scipy %s, shapely %s, OpenCV %s,"
        " cyipopt %s; peers: pyastar2d %s, scikit-image %s, drake %s, global_planner %s;"
        " git %s. The machine is"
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
            mi.get("global_planner", "-"),
            mi["git"],
            mi.get("load_avg", "?"),
            results.get("load_avg_end", "?"),
            results.get("wall_s", float("nan")),
        )
    )


def _setup(results, rows, w):
    """What was run, with which settings."""
    args = results["args"]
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
    w(
        "- *ROS global_planner*: navigation's C++ `global_planner` (`planner` node of"
        " plan_node.cpp, built from source in a scratch catkin workspace, see the README) on a"
        " private ROS master: the map as a latched OccupancyGrid on /map (unknown cells as"
        " obstacles), costmap = static layer + inflation layer with a square footprint of"
        " inscribed radius = the offset, `inflation_radius` = the offset (cells whose centre is"
        " within the offset of an obstacle cell's centre are inscribed, i.e. lethal for"
        " GlobalPlanner; every other cell costs nothing extra; measured between cell centres,"
        " so its paths may pass within the offset minus half a cell of an obstacle),"
        " GlobalPlanner's defaults"
        " (Dijkstra, gradient path, quadratic potential) but `publish_potential` off. Time ="
        " round trip of its `make_plan` service (persistent connection); length = the returned"
        " poses' polyline; *ours / global_planner* in the headline = median over the pairs of"
        " our query time over its. %d repetition(s); prep = starting the node until its"
        " costmap holds the map." % args["peer_reps"]
    )
    skipped = results.get("peers_skipped") or {}
    if skipped:
        w(
            "- Peers skipped in this run: "
            + "; ".join("%s (%s)" % (p, why) for p, why in skipped.items())
            + "."
        )


def _headline(results, rows, w):
    """The headline table, the speed goal and the speed-up per peer."""
    args = results["args"]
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
        " polytopes, * = given only our corridor's neighbourhood (%d hops); global_planner:"
        " ROS navigation's C++ planner on a costmap inflated by the same offset (its"
        " `make_plan` service), *ours / global_planner*: median over the pairs of our query"
        " time over its (< 1: ours is faster; - : not run, no sourced workspace had it)."
        % (DEFAULT.method, DEFAULT.degree, args["gcs_hops"])
    )
    w("")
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
        " inflation, global_planner's node and costmap):"
    )
    w("")
    w("| map | grid A* / ours | grid Dijkstra / ours | GCS / ours | global_planner / ours |")
    w("|---|---:|---:|---:|---:|")
    for r in rows:
        w(
            "| %s | %s | %s | %s | %s |"
            % (
                label(r["map"]),
                speedup(r["astar_ms"], r["total_ms"]),
                speedup(r["mcp_ms"], r["total_ms"]),
                speedup(r["gcs_ms"], r["total_ms"]),
                speedup(r["global_planner_ms"], r["total_ms"]),
            )
        )


def _maps(results, rows, w):
    """Polytope map and sequence per map."""
    w("")
    w("## Polytope map and sequence")
    w("")
    w(
        "| map | cells | resolution m | polytopes (primary) | portals | regions | map ms |"
        " index ms | pairs ok | q median | sequence ms | oracle max rel. diff | moved |"
    )
    w("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rec, r in zip(results["maps"], rows):
        errs = values(rec, lambda pr: pr.get("oracle_rel_err"))
        w(
            "| %s | %s | %.2f | %d (%d) | %d | %d | %.1f | %.1f | %d/%d | %s | %s | %s | %d |"
            % (
                label(r["map"]),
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


def _methods(results, rows, w):
    """Our planner per method and degree."""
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
                    label(rec["name"]),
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


def _midpoint(results, rows, w):
    """The midpoint rule's corridor against the exact one."""
    mids = [r for r in results["maps"] if ours(r, MIDPOINT_KEY, "corridor_ratio")]
    if mids:
        w("")
        w(
            "Midpoint rule (the seed's route choice): its corridor's shortest polyline over the"
            " exact shortest length, median / max / pairs where it is longer:"
            + "; ".join(
                " %s %.4f / %.4f / %d"
                % (
                    label(r["name"]),
                    med(ours(r, MIDPOINT_KEY, "corridor_ratio")),
                    max(ours(r, MIDPOINT_KEY, "corridor_ratio")),
                    sum(1 for v in ours(r, MIDPOINT_KEY, "corridor_ratio") if v > 1 + 1e-9),
                )
                for r in mids
            )
            + "."
        )


def _peers(results, rows, w):
    """Every peer per map."""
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
        "global_planner": "ROS global_planner (C++)",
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
                    label(rec["name"]),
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


def _failures(results, rows, w):
    """Every failed plan, ours or a peer's."""
    fails = []
    for rec in results["maps"]:
        for p, why in rec.get("peer_errors", {}).items():
            fails.append("%s: peer %s did not start: %s" % (rec["name"], p, why))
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


def _figures(figures, w):
    """The figures with their captions."""
    if figures:
        w("")
        w("## Figures")
        w("")
        for f, caption in figures:
            w("![%s](%s)" % (caption, f))
            w("")
            w("*%s*" % caption)
            w("")


#: the sections of RESULTS.md, in order
SECTIONS = (_title, _machine, _setup, _headline, _maps, _methods, _midpoint, _peers, _failures)


def markdown(results, figures):
    """RESULTS.md of ``results``; ``figures``: [(file name, caption), ...] to embed."""
    L = []
    w = L.append
    rows = summary_rows(results)
    for section in SECTIONS:
        section(results, rows, w)
    _figures(figures, w)
    return "\n".join(L).rstrip() + "\n"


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
