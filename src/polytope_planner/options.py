"""Options of every stage, declared once, and the validators they use.

Each option is a dataclass field made by :func:`option`: its default, its check (one of the
validators below), its unit and a one-line description. That declaration drives everything
else: the dataclass validates itself on construction (:func:`validate`), and the yaml
defaults (``config/*.yaml``), the ROS parameters, the CLI flags and the result mapping read
:func:`option_table` instead of restating names and defaults (``test_options.py`` checks
that they agree).

A new option goes in one place: a field of :class:`MapBuildOptions`,
:class:`SequenceOptions` or :class:`PathOptions`, plus the code that uses it.

>>> PathOptions(degree=4).degree
4
>>> PathOptions(degree=9)
Traceback (most recent call last):
...
polytope_planner.errors.InvalidParameterError: degree must be an integer in 1..5, got 9
"""

import math
from dataclasses import MISSING, asdict, dataclass, field, fields
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidParameterError, InvalidPointError

__all__ = [
    "DECOMPOSITIONS",
    "GOAL_OTHER_REGION",
    "INTERVALS",
    "WEIGHTINGS",
    "FREE_SPACES",
    "JOIN_STYLES",
    "MAX_DEGREE",
    "METHODS",
    "MIN_DEGREE",
    "RULES",
    "SOLVERS",
    "MapBuildOptions",
    "OptionSpec",
    "PathOptions",
    "SequenceOptions",
    "boolean",
    "choice",
    "degree",
    "from_flat_dict",
    "integer",
    "number",
    "option",
    "option_table",
    "point",
    "validate",
]

# ------------------------------------------------------------------------- valid values
#: ``MapBuildOptions.decomposition``: CDT + Hertel-Mehlhorn, or the triangles themselves
DECOMPOSITIONS = ("hm", "triangles")
#: ``MapBuildOptions.join_style`` of the offset
JOIN_STYLES = ("mitre", "round")
#: ``MapBuildOptions.free_space``: the cell-centre contours offset by o_p + half a cell, or the
#: obstacle cell squares grown by exactly o_p (:mod:`polytope_planner.maps.exact_space`)
FREE_SPACES = ("contours", "exact")
#: ``SequenceOptions.goal_other_region``
GOAL_OTHER_REGION = ("move", "error")
#: ``SequenceOptions.rule``
RULES = ("shortest", "midpoint")
#: ``PathOptions.method``
METHODS = ("bezier_guarantee", "bezier_min", "bspline_guarantee")
#: ``PathOptions.solver``
SOLVERS = ("ipopt", "ipm", "highs", "piqp", "pyomo_ipopt", "pyomo_highs")
#: ``PathOptions.intervals``
INTERVALS = ("paper", "length")
#: ``PathOptions.weighting``
WEIGHTINGS = ("route", "uniform")
#: ``PathOptions.degree`` range
MIN_DEGREE, MAX_DEGREE = 1, 5


# ------------------------------------------------------------------------- validators
def point(value, name: str = "point") -> np.ndarray:
    """A finite (2,) float array, or :class:`InvalidPointError`."""
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidPointError("%s %r is not a 2D point" % (name, value)) from exc
    if a.shape != (2,):
        raise InvalidPointError("%s %r is not a 2D point" % (name, value))
    if not np.all(np.isfinite(a)):
        raise InvalidPointError("%s %s is not finite" % (name, a.tolist()))
    return a


def choice(value, name: str, valid: Sequence[str]) -> str:
    """``value`` if it is one of ``valid``, else an error that lists them."""
    if not isinstance(value, str) or value not in valid:
        raise InvalidParameterError(
            "unknown %s %r; valid values: %s" % (name, value, ", ".join(valid))
        )
    return value


def number(
    value,
    name: str,
    lo: Optional[float] = None,
    lo_open: bool = False,
    hi: Optional[float] = None,
    hi_open: bool = False,
    allow_inf: bool = False,
    allow_none: bool = False,
    unit: str = "",
) -> Optional[float]:
    """``value`` as a float within the bounds (finite unless ``allow_inf``), else an error."""
    if value is None and allow_none:
        return None
    what = "a number"
    if lo is not None:
        what += " %s %g" % (">" if lo_open else ">=", lo)
    if hi is not None:
        what += "%s %s %g" % (" and" if lo is not None else "", "<" if hi_open else "<=", hi)
    if unit:
        what += " (%s)" % unit
    if allow_none:
        what += " or None"
    if isinstance(value, bool):
        raise InvalidParameterError("%s must be %s, got %r" % (name, what, value))
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError("%s must be %s, got %r" % (name, what, value)) from None
    ok = not math.isnan(v) and (math.isfinite(v) or allow_inf)
    if lo is not None:
        ok = ok and (v > lo if lo_open else v >= lo)
    if hi is not None:
        ok = ok and (v < hi if hi_open else v <= hi)
    if not ok:
        raise InvalidParameterError("%s must be %s, got %r" % (name, what, value))
    return v


def integer(value, name: str, lo: Optional[int] = None, hi: Optional[int] = None) -> int:
    """``value`` as an int within ``lo..hi``, else an error."""
    span = "%s..%s" % ("" if lo is None else lo, "" if hi is None else hi)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidParameterError("%s must be an integer in %s, got %r" % (name, span, value))
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise InvalidParameterError("%s must be an integer in %s, got %r" % (name, span, value))
    return v


def degree(value, name: str = "degree") -> int:
    """A B-spline degree in ``MIN_DEGREE..MAX_DEGREE``."""
    return integer(value, name, MIN_DEGREE, MAX_DEGREE)


def boolean(value, name: str) -> bool:
    """``value`` if it is a bool (ROS parameters and yaml give real bools), else an error."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise InvalidParameterError("%s must be true or false, got %r" % (name, value))


# ------------------------------------------------------------------------- declarations
class OptionSpec(NamedTuple):
    """One option as the yaml files, ROS parameters and CLI flags see it."""

    name: str
    default: Any
    unit: str
    doc: str
    choices: Tuple[str, ...]
    cli: bool


def option(
    default,
    check: Callable[[Any, str], Any],
    doc: str,
    unit: str = "",
    choices: Sequence[str] = (),
    cli: bool = True,
):
    """A dataclass field with its check (``check(value, name) -> normalised value``), unit,
    description, valid values and whether the CLI offers it as a flag."""
    meta = {"check": check, "doc": doc, "unit": unit, "choices": tuple(choices), "cli": cli}
    return field(default=default, metadata=meta)


def validate(obj) -> None:
    """Run every field's check on a frozen options dataclass, storing the normalised values."""
    for f in fields(obj):
        check = f.metadata.get("check")
        if check is not None:
            object.__setattr__(obj, f.name, check(getattr(obj, f.name), f.name))


def option_table(klass) -> List[OptionSpec]:
    """The options of an options dataclass, in declaration order."""
    out = []
    for f in fields(klass):
        if "check" not in f.metadata:
            continue
        default = f.default if f.default is not MISSING else None
        m = f.metadata
        out.append(OptionSpec(f.name, default, m["unit"], m["doc"], m["choices"], m["cli"]))
    return out


def from_flat_dict(klass, params: Mapping[str, Any]):
    """``(options, unused keys)``: the fields of ``klass`` found in ``params``."""
    names = {f.name for f in fields(klass)}
    known = {k: v for k, v in params.items() if k in names}
    return klass(**known), sorted(set(params) - names)


def _choice_of(valid):
    return lambda value, name: choice(value, name, valid)


def _num(**kw):
    return lambda value, name: number(value, name, **kw)


def _solver(value, name):
    choice(value, name, SOLVERS)
    from .path.solvers import require_solver  # the optional packages, checked lazily

    require_solver(value)
    return value


def _curvature_solver(value, name):
    if value == "auto":  # resolved where it is used (path.solvers.resolve_solver)
        return value
    return _solver(value, name)


def _robot(value, name):
    if value is None:
        return None
    try:
        return tuple(float(v) for v in point(value, name))
    except InvalidPointError as exc:
        raise InvalidParameterError("%s must be a finite (x, y), got %r" % (name, value)) from exc


# ------------------------------------------------------------------------- the stages
@dataclass(frozen=True)
class MapBuildOptions:
    """Options of the polytope map (:func:`polytope_planner.maps.builder.build_polytope_map`);
    lengths in metres, areas in m^2."""

    safety_offset: float = option(
        0.2, _num(lo=0.0, unit="m"), "clearance o_p kept from every obstacle", "m"
    )
    rdp_outer: Optional[float] = option(
        None,
        _num(lo=0.0, allow_none=True, unit="m"),
        "RDP tolerance of the workspace boundary (None: half a cell)",
        "m",
    )
    rdp_inner: Optional[float] = option(
        None,
        _num(lo=0.0, allow_none=True, unit="m"),
        "RDP tolerance of the obstacle boundaries (None: half a cell)",
        "m",
    )
    min_obstacle_area: float = option(
        0.0,
        _num(lo=0.0, unit="m^2"),
        "obstacle components smaller than this are ignored (0: none; unsafe near them)",
        "m^2",
        cli=False,
    )
    min_region_area: Optional[float] = option(
        None,
        _num(lo=0.0, allow_none=True, unit="m^2"),
        "eroded free regions smaller than this are dropped (None: 4 cells)",
        "m^2",
        cli=False,
    )
    unknown_as_obstacle: bool = option(True, boolean, "unknown cells are obstacles", cli=False)
    decomposition: str = option(
        "hm",
        _choice_of(DECOMPOSITIONS),
        "convex partition: CDT + Hertel-Mehlhorn, or its triangles",
        choices=DECOMPOSITIONS,
    )
    free_space: str = option(
        "exact",
        _choice_of(FREE_SPACES),
        "free space: cell-centre contours offset by o_p + half a cell, or every obstacle cell"
        " square grown by exactly o_p (conservative)",
        choices=FREE_SPACES,
    )
    arc_tolerance: float = option(
        0.004,
        _num(lo=1e-6, unit="m"),
        "free_space exact: arcs around obstacle corners are approximated from outside, at"
        " most this far",
        "m",
        cli=False,
    )
    join_style: str = option(
        "mitre", _choice_of(JOIN_STYLES), "joins of the offset", choices=JOIN_STYLES, cli=False
    )
    quad_segs: int = option(
        4,
        lambda v, n: integer(v, n, 1),
        "segments per quarter circle of round joins",
        cli=False,
    )
    robot: Optional[Tuple[float, float]] = option(
        None, _robot, "(x, y) in the map frame: its region is the primary one", "m", cli=False
    )

    def __post_init__(self):
        validate(self)

    def resolved(self, resolution: float) -> Dict:
        """The options as a dict, with the defaults that depend on the cell size resolved."""
        d = asdict(self)
        if d["rdp_outer"] is None:
            d["rdp_outer"] = 0.5 * resolution
        if d["rdp_inner"] is None:
            d["rdp_inner"] = 0.5 * resolution
        if d["min_region_area"] is None:
            d["min_region_area"] = 4.0 * resolution * resolution
        if d["robot"] is not None:
            d["robot"] = [float(v) for v in d["robot"]]
        d["resolution"] = float(resolution)
        return d


@dataclass(frozen=True)
class SequenceOptions:
    """Options of the polytope sequence
    (:func:`polytope_planner.sequence.find_sequence`); metres."""

    max_move: float = option(
        1.0,
        _num(lo=0.0, allow_inf=True, unit="m"),
        "furthest a start or goal may be moved onto the polytope map (inf: no bound)",
        "m",
    )
    goal_other_region: str = option(
        "move",
        _choice_of(GOAL_OTHER_REGION),
        "a goal in another region: moved into the start's region, or an error",
        choices=GOAL_OTHER_REGION,
        cli=False,
    )
    rule: str = option(
        "shortest",
        _choice_of(RULES),
        "the corridor holding the shortest path, or the portal-midpoint rule",
        choices=RULES,
        cli=False,
    )
    move_margin: float = option(
        1e-6,
        _num(lo=0.0, lo_open=True, unit="m"),
        "how far inside its polytope a moved point is put",
        "m",
        cli=False,
    )
    zone_tol: float = option(
        1e-9,
        _num(lo=0.0, unit="m"),
        "a point this close to a polytope's half-spaces is inside it",
        "m",
        cli=False,
    )

    def __post_init__(self):
        validate(self)


#: default ``PathOptions.heading_min_length`` (m)
HEADING_MIN_LENGTH = 0.25
#: default ``PathOptions.smoothing`` (m)
SMOOTHING = 0.1
#: default ``PathOptions.margin`` (m): half-spaces tightened by it against solver round-off
DEFAULT_MARGIN = 1e-7


@dataclass(frozen=True)
class PathOptions:
    """Options of the B-spline path (:func:`polytope_planner.path.plan.plan_path`).

    With ``start_heading`` / ``goal_heading`` the curve leaves / arrives along the given yaw
    (linear constraints on extra control points, so the problem stays a convex QP with a known
    feasible point); a heading that does not fit is dropped and the path says why.
    ``smoothing`` ``l`` adds ``(l / L_0)^2 int |z''|^2`` to the paper's ``int |z'|^2`` (``L_0``
    the corridor's shortest length); 0 gives the paper's objective. ``max_curvature`` (1/m)
    bounds the path's curvature (a car-like robot: 1 / its turning radius); None is
    ``1 / safety_offset`` of the polytope map (no bound when that is 0), inf no bound; where
    the corridor admits no such path the path says so (``curvature_ok``).
    """

    degree: int = option(3, degree, "B-spline degree d")
    method: str = option(
        "bezier_guarantee",
        _choice_of(METHODS),
        "how the control points are kept in the polytopes",
        choices=METHODS,
    )
    solver: str = option("ipopt", _solver, "QP back-end", choices=SOLVERS)
    sample_spacing: float = option(
        0.05,
        _num(lo=0.0, lo_open=True, unit="m"),
        "spacing of the returned path points along the curve",
        "m",
        cli=False,
    )
    time_limit: float = option(
        1.0,
        _num(lo=0.0, lo_open=True, allow_inf=True, unit="s"),
        "solver time limit; beyond it the algebraic feasible point is returned",
        "s",
    )
    tol: float = option(1e-9, _num(lo=0.0, lo_open=True), "solver tolerance (IPOPT tol)", cli=False)
    margin: float = option(
        DEFAULT_MARGIN,
        _num(lo=0.0, hi=1e-3, hi_open=True, unit="m"),
        "half-spaces tightened by this against solver round-off",
        "m",
        cli=False,
    )
    start_heading: Optional[float] = option(
        None,
        _num(allow_none=True, unit="rad"),
        "yaw to leave the start along (None: free)",
        "rad",
        cli=False,
    )
    goal_heading: Optional[float] = option(
        None,
        _num(allow_none=True, unit="rad"),
        "yaw to reach the goal along (None: free)",
        "rad",
        cli=False,
    )
    heading_min_length: float = option(
        HEADING_MIN_LENGTH,
        _num(lo=0.0, lo_open=True, unit="m"),
        "length of the first / last leg along a heading (about the turning radius)",
        "m",
        cli=False,
    )
    intervals: str = option(
        "length",
        _choice_of(INTERVALS),
        "Bezier intervals: a fixed number per polytope, or in proportion to length",
        choices=INTERVALS,
        cli=False,
    )
    weighting: str = option(
        "route",
        _choice_of(WEIGHTINGS),
        "int |z'|^2 per interval weighted by the inverse of its share of the route (closer to"
        " the shortest path), or uniform (the paper's objective)",
        choices=WEIGHTINGS,
        cli=False,
    )
    smoothing: float = option(
        SMOOTHING,
        _num(lo=0.0, unit="m"),
        "curvature regulariser length l (0: the paper's objective)",
        "m",
        cli=False,
    )
    max_curvature: Optional[float] = option(
        None,
        _num(lo=0.0, lo_open=True, allow_inf=True, allow_none=True, unit="1/m"),
        "curvature bound, 1 / turning radius (None: 1 / safety_offset; inf: no bound)",
        "1/m",
    )
    curvature_solver: str = option(
        "auto",
        _curvature_solver,
        "QP back-end of the curvature attempts (repairs without a known feasible point, graded"
        " intervals; auto: piqp where it is installed, else ipm)",
        choices=("auto",) + SOLVERS,
        cli=False,
    )
    curvature_budget: float = option(
        3.0,
        _num(lo=0.0, allow_inf=True),
        "curvature attempts after the first repair stop once the query has taken (1 + this)"
        " times as long as before them (inf: every attempt)",
        cli=False,
    )

    def __post_init__(self):
        validate(self)
