"""``polytope-plan``: plan on a map_server yaml without ROS.

Without ``--start``/``--goal`` it builds and reports the polytope map only. Errors are one
line on stderr and a non-zero exit code (the error's status code).

Examples::

    polytope-plan --demo --plot demo.png
    polytope-plan ../shared/maps/tb3_world/map.yaml --start -2 -0.5 --goal 1.8 0.5 --json out.json
"""

import argparse
import json
import math
import sys
import time

import numpy as np

from .. import __version__
from ..errors import PolytopePlannerError
from ..maps.gridmap import load_map_yaml
from ..maps.polytope_map import PolytopeMap
from ..planner import PlannerConfig, PolytopePlanner

__all__ = ["main", "build_parser", "result_to_dict"]

#: start and goal of ``--demo`` (x, y, yaw in mapgen.demo_map(): bottom-left -> top-right room)
DEMO_START = (0.6, 3.6, 0.0)
DEMO_GOAL = (9.3, 6.8, 0.8)


def build_parser():
    p = argparse.ArgumentParser(
        prog="polytope-plan",
        description="Certified B-spline path planning in a polytope map of an occupancy grid.",
    )
    p.add_argument("map", nargs="?", help="map_server yaml (omit with --demo)")
    p.add_argument("--demo", action="store_true", help="use the package's generated demo map")
    p.add_argument("--start", nargs="+", type=float, metavar="X Y [YAW]", help="start, metres")
    p.add_argument("--goal", nargs="+", type=float, metavar="X Y [YAW]", help="goal, metres")
    p.add_argument("--degree", type=int, help="B-spline degree (1..5)")
    p.add_argument("--method", help="bezier_min | bezier_guarantee | bspline_guarantee")
    p.add_argument("--solver", help="optimisation backend (see PathOptions)")
    p.add_argument("--safety-offset", type=float, help="safety offset o_p, metres")
    p.add_argument("--rdp-outer", type=float, help="RDP tolerance of the outer boundary, m")
    p.add_argument("--rdp-inner", type=float, help="RDP tolerance of the obstacles, m")
    p.add_argument("--decomposition", help="convex partition algorithm")
    p.add_argument("--unknown-free", action="store_true", help="unknown cells count as free")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, sequence and path")
    p.add_argument("--hulls", action="store_true", help="with --plot: draw the Bezier hulls")
    p.add_argument("--json", metavar="FILE", help="write the full result as JSON")
    p.add_argument("--save-polytopes", metavar="FILE.npz", help="save the polytope map")
    p.add_argument("--load-polytopes", metavar="FILE.npz", help="reuse a saved polytope map")
    p.add_argument("--version", action="version", version="%(prog)s " + __version__)
    return p


def _config(args):
    m = {}
    for key in ("safety_offset", "rdp_outer", "rdp_inner", "decomposition"):
        if getattr(args, key) is not None:
            m[key] = getattr(args, key)
    if args.unknown_free:
        m["unknown_as_obstacle"] = False
    path = {}
    for key in ("degree", "method", "solver"):
        if getattr(args, key) is not None:
            path[key] = getattr(args, key)
    return PlannerConfig.from_dict(dict(m, **path))


def _pose(values, name):
    if values is None:
        return None, None
    if len(values) not in (2, 3):
        raise SystemExit("polytope-plan: error: --%s takes X Y [YAW]" % name)
    return values[:2], (values[2] if len(values) == 3 else None)


def _list(a):
    return None if a is None else np.asarray(a, dtype=float).tolist()


def result_to_dict(planner, result=None, status=0, message="ok"):
    """The JSON object of the command line (keys that do not apply are None)."""
    pmap = planner.pmap
    path = result.path if result is not None else None
    seq = result.sequence if result is not None else None
    timings = {"map": planner.map_ms, "sequence": None, "optimisation": None, "total": None}
    if result is not None:
        timings.update(result.timings_ms)
    return {
        "polytopes": [p.vertices.tolist() for p in pmap.polytopes],
        "regions": [int(p.region) for p in pmap.polytopes],
        "primary_region": int(pmap.primary_region),
        "sequence": None if seq is None else [int(k) for k in seq.indices],
        "start_used": None if seq is None else _list(seq.start),
        "goal_used": None if seq is None else _list(seq.goal),
        "start_move": None if seq is None else _move(seq.start_move),
        "goal_move": None if seq is None else _move(seq.goal_move),
        "corridor_length": None if seq is None else float(seq.length),
        "degree": None if path is None else int(path.degree),
        "method": None if path is None else path.method,
        "requested_method": None if path is None else path.requested_method,
        "fallback_reason": None if path is None else path.fallback_reason,
        "control_points": None if path is None else _list(path.control_points),
        "bezier_points": None if path is None else _list(path.bezier_points),
        "path": None if path is None else _list(path.points),
        "length": None if path is None else float(path.length),
        "cost": None if path is None else float(path.cost),
        "min_clearance": None if path is None else float(path.min_clearance),
        "solver_status": None if path is None else path.solver_status,
        "start_heading_honoured": None if path is None else bool(path.start_heading_honoured),
        "goal_heading_honoured": None if path is None else bool(path.goal_heading_honoured),
        "heading_reason": None if path is None else path.heading_reason,
        "status": int(status),
        "message": message,
        "timings_ms": timings,
        "map_params": pmap.params,
        "map_timings_ms": pmap.timings_ms,
        "map_stats": pmap.stats,
    }


def _move(move):
    if move is None:
        return None
    return {
        "original": _list(move.original),
        "used": _list(move.used),
        "distance": float(move.distance),
        "reason": move.reason,
    }


def _summary(planner, result):
    pmap = planner.pmap
    regions = sorted(set(int(p.region) for p in pmap.polytopes))
    lines = [
        "polytope map : %d polytopes, %d portals, %d region(s), primary %d, built in %.1f ms"
        % (len(pmap), len(pmap.portals), len(regions), pmap.primary_region, planner.map_ms),
    ]
    if pmap.timings_ms:
        steps = ", ".join("%s %.1f" % (k, v) for k, v in pmap.timings_ms.items() if k != "total")
        lines.append("  steps (ms) : " + steps)
    if result is None:
        return "\n".join(lines)
    seq, path, t = result.sequence, result.path, result.timings_ms
    for name, move in (("start", seq.start_move), ("goal", seq.goal_move)):
        if move is not None:
            lines.append(
                "%-12s : moved %.3f m to (%.3f, %.3f): %s"
                % (name, move.distance, move.used[0], move.used[1], move.reason)
            )
    lines += [
        "sequence     : q = %d polytopes, corridor shortest length %.3f m"
        % (len(seq.indices), seq.length),
        "path         : %s degree %d, %d control points, length %.3f m, min clearance %.3f m"
        % (path.method, path.degree, len(path.control_points), path.length, path.min_clearance),
    ]
    wanted = [
        "%s %s" % (name, "honoured" if ok else "NOT honoured")
        for name, want, ok in (
            (
                "start heading",
                path_options_value(result, "start_heading"),
                path.start_heading_honoured,
            ),
            (
                "goal heading",
                path_options_value(result, "goal_heading"),
                path.goal_heading_honoured,
            ),
        )
        if want is not None
    ]
    if wanted:
        lines.append("  headings   : " + ", ".join(wanted))
        if path.heading_reason:
            lines.append("  heading    : " + path.heading_reason)
    if path.fallback_reason:
        lines.append(
            "  fallback   : %s (requested %s)" % (path.fallback_reason, path.requested_method)
        )
    lines.append(
        "timings (ms) : sequence %.2f, optimisation %.2f, total %.2f (+ map %.1f)"
        % (t["sequence"], t["optimisation"], t["total"], planner.map_ms)
    )
    return "\n".join(lines)


def path_options_value(result, name):
    """The requested value of a PathOptions field for ``result`` (None when not requested)."""
    return getattr(result.path_options, name, None)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except PolytopePlannerError as exc:
        sys.stderr.write("polytope-plan: %s: %s\n" % (type(exc).__name__, exc))
        return int(getattr(exc, "code", 1)) or 1


def _run(args):
    if args.demo == bool(args.map):
        raise SystemExit("polytope-plan: error: give a map yaml or --demo (not both)")
    config = _config(args)
    if args.demo:
        from ..maps.mapgen import demo_map

        grid = demo_map()
        if args.start is None and args.goal is None:
            args.start, args.goal = list(DEMO_START), list(DEMO_GOAL)
    else:
        grid = load_map_yaml(args.map, unknown_as_obstacle=config.map.unknown_as_obstacle)
    pmap = PolytopeMap.load(args.load_polytopes) if args.load_polytopes else None
    t0 = time.perf_counter()
    planner = PolytopePlanner(grid, config, pmap=pmap)
    if pmap is not None:
        planner.map_ms = (time.perf_counter() - t0) * 1e3
    if args.save_polytopes:
        planner.pmap.save(args.save_polytopes)
    start, start_yaw = _pose(args.start, "start")
    goal, goal_yaw = _pose(args.goal, "goal")
    if (start is None) != (goal is None):
        raise SystemExit("polytope-plan: error: give both --start and --goal, or neither")
    result = None
    if start is not None:
        overrides = {}
        if start_yaw is not None:
            overrides["start_heading"] = float(start_yaw)
        if goal_yaw is not None:
            overrides["goal_heading"] = float(goal_yaw)
        warm_ms = planner.warm_up()
        result = planner.plan(start, goal, **overrides)
    print(_summary(planner, result))
    if result is not None:
        print("  (solver start-up before the query: %.1f ms)" % warm_ms)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result_to_dict(planner, result), f, allow_nan=False, default=_json_default)
    if args.plot:
        from .plotting import plot_plan

        plot_plan(args.plot, grid, planner.pmap, result, hulls=args.hulls)
    return 0


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        v = o.item()
        return None if isinstance(v, float) and not math.isfinite(v) else v
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError("not JSON serialisable: %r" % (o,))


if __name__ == "__main__":
    sys.exit(main())
