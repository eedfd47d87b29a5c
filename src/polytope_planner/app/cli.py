"""``polytope-plan``: plan on a map_server yaml without ROS.

Without ``--start``/``--goal`` it builds and reports the polytope map only. Errors are one
line on stderr and a non-zero exit code (the error's status code).

Every stage option declared with ``cli=True`` in :mod:`polytope_planner.options` is a flag
(``safety_offset`` -> ``--safety-offset``; :func:`option_flags`), checked by the options
class itself; ``--unknown-free`` sets ``unknown_as_obstacle`` to false. ``--json`` writes
:func:`polytope_planner.results.plan_result_to_dict`.

Examples::

    polytope-plan --demo --plot demo.png
    polytope-plan ../shared/maps/tb3_world/map.yaml --start -2 -0.5 --goal 1.8 0.5 --json out.json
"""

import argparse
import json
import math
import sys
import typing
from dataclasses import fields

import numpy as np

from .. import __version__
from ..errors import PolytopePlannerError
from ..maps.gridmap import load_map_yaml
from ..maps.polytope_map import PolytopeMap
from ..options import MapBuildOptions, OptionSpec, PathOptions, SequenceOptions, option_table
from ..planner import PlannerConfig, PolytopePlanner
from ..results import plan_result_to_dict
from ..timing import Stopwatch

__all__ = ["main", "build_parser", "option_flags", "result_to_dict"]

#: start and goal of ``--demo`` (x, y, yaw in mapgen.demo_map(): bottom-left -> top-right room)
DEMO_START = (0.6, 3.6, 0.0)
DEMO_GOAL = (9.3, 6.8, 0.8)

#: the stages whose options with ``cli=True`` become flags
STAGES = (MapBuildOptions, SequenceOptions, PathOptions)

#: switches of the command line itself that set an option: ``flag -> (option, value, help)``
SWITCHES = {"--unknown-free": ("unknown_as_obstacle", False, "unknown cells are free")}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _value_type(annotation):
    """``int``, ``float``, ``str`` or ``bool`` of a field annotation (``Optional[X]``: X)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return (
        args[0] if typing.get_origin(annotation) is typing.Union and len(args) == 1 else annotation
    )


def _bool_arg(text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise argparse.ArgumentTypeError("expected true or false, got %r" % text)
    return text.lower() == "true"


def option_flags():
    """``[(flag, OptionSpec, argparse type)]`` of every stage option declared with ``cli=True``."""
    out = []
    for klass in STAGES:
        types = {f.name: _value_type(f.type) for f in fields(klass)}
        for spec in option_table(klass):
            if spec.cli:
                kind = types[spec.name]
                if kind not in (int, float, str, bool):
                    raise TypeError(
                        "option %s: no flag for %r (declare it cli=False)" % (spec.name, kind)
                    )
                out.append((_flag(spec.name), spec, _bool_arg if kind is bool else kind))
    return out


def _help(spec: OptionSpec) -> str:
    text = spec.doc
    if spec.choices:
        text += ": " + " | ".join(spec.choices)
    if spec.unit:
        text += " (%s)" % spec.unit
    return text if spec.default is None else text + "; default %s" % (spec.default,)


def build_parser():
    p = argparse.ArgumentParser(
        prog="polytope-plan",
        description="Certified B-spline path planning in a polytope map of an occupancy grid.",
    )
    p.add_argument("map", nargs="?", help="map_server yaml (omit with --demo)")
    p.add_argument("--demo", action="store_true", help="use the package's generated demo map")
    p.add_argument("--start", nargs="+", type=float, metavar="X Y [YAW]", help="start, metres")
    p.add_argument("--goal", nargs="+", type=float, metavar="X Y [YAW]", help="goal, metres")
    p.add_argument("--plot", metavar="FILE.png", help="draw the map, sequence and path")
    p.add_argument("--hulls", action="store_true", help="with --plot: draw the Bezier hulls")
    p.add_argument("--json", metavar="FILE", help="write the full result as JSON")
    p.add_argument("--save-polytopes", metavar="FILE.npz", help="save the polytope map")
    p.add_argument("--load-polytopes", metavar="FILE.npz", help="reuse a saved polytope map")
    p.add_argument("--version", action="version", version="%(prog)s " + __version__)
    options = p.add_argument_group("options (polytope_planner.options; unset: the default)")
    for flag, spec, kind in option_flags():
        options.add_argument(flag, type=kind, dest=spec.name, help=_help(spec))
    for flag, (name, value, text) in SWITCHES.items():
        options.add_argument(flag, action="store_true", help="%s (%s %s)" % (text, name, value))
    return p


def _config(args):
    """PlannerConfig of the option flags given (the others keep their defaults)."""
    flat = {}
    for _, spec, _ in option_flags():
        if getattr(args, spec.name) is not None:
            flat[spec.name] = getattr(args, spec.name)
    for flag, (name, value, _) in SWITCHES.items():
        if getattr(args, flag[2:].replace("-", "_")):
            flat[name] = value
    return PlannerConfig.from_dict(flat)


def _pose(values, name):
    if values is None:
        return None, None
    if len(values) not in (2, 3):
        raise SystemExit("polytope-plan: error: --%s takes X Y [YAW]" % name)
    return values[:2], (values[2] if len(values) == 3 else None)


def result_to_dict(planner, result=None, status=0, message="ok"):
    """The JSON object of ``--json``: :func:`polytope_planner.results.plan_result_to_dict`."""
    return plan_result_to_dict(planner.pmap, result, planner.map_ms, status, message)


def _steps(timings):
    return ", ".join("%s %.1f" % (k, v) for k, v in timings.items() if k != "total")


def _summary(planner, result):
    pmap = planner.pmap
    regions = sorted(set(int(p.region) for p in pmap.polytopes))
    lines = [
        "polytope map : %d polytopes, %d portals, %d region(s), primary %d, built in %.1f ms"
        % (len(pmap), len(pmap.portals), len(regions), pmap.primary_region, planner.map_ms),
    ]
    if pmap.timings_ms:
        lines.append("  steps (ms) : " + _steps(pmap.timings_ms))
    if result is None:
        return "\n".join(lines)
    seq, path = result.sequence, result.path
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
    if path.timings_ms:
        lines.append("  steps (ms) : " + _steps(path.timings_ms))
    requested = result.path_options
    wanted = [
        "%s %s" % (name, "honoured" if ok else "NOT honoured")
        for name, want, ok in (
            ("start heading", requested.start_heading, path.start_heading_honoured),
            ("goal heading", requested.goal_heading, path.goal_heading_honoured),
        )
        if want is not None
    ]
    if wanted:
        lines.append("  headings   : " + ", ".join(wanted))
        if path.heading_reason:
            lines.append("  heading    : %s" % (path.heading_reason,))
    if path.fallback_reason:
        lines.append(
            "  fallback   : %s (requested %s)" % (path.fallback_reason, path.requested_method)
        )
    if math.isfinite(path.curvature_limit):
        lines.append(
            "  curvature  : max %.3g 1/m, bound %.3g 1/m %s; sharpest turn %.1f deg in 5 cm"
            % (
                path.max_curvature,
                path.curvature_limit,
                "met" if path.curvature_ok else "NOT met",
                math.degrees(path.max_heading_change),
            )
        )
        if path.curvature_reason:
            lines.append("  curvature  : %s" % (path.curvature_reason,))
    query = ", ".join("%s %.2f" % (k, v) for k, v in result.timings_ms.items() if k != "map")
    lines.append("timings (ms) : %s (+ map %.1f)" % (query, planner.map_ms))
    return "\n".join(lines)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except PolytopePlannerError as exc:
        sys.stderr.write("polytope-plan: %s: %s\n" % (type(exc).__name__, exc))
        return int(exc.code) or 1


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
    watch = Stopwatch()
    planner = PolytopePlanner(grid, config, pmap=pmap)
    if pmap is not None:  # a loaded map: its time is the planner's set-up
        planner.map_ms = watch.elapsed()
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
