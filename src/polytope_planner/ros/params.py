"""The nodes' parameters: declared once, read once from the private namespace.

A node's parameters are the fields of options dataclasses declared with
:func:`polytope_planner.options.option`: the stage options of the core
(:class:`~polytope_planner.options.MapBuildOptions`,
:class:`~polytope_planner.options.SequenceOptions`,
:class:`~polytope_planner.options.PathOptions`) and the node's own small table below
(:class:`FrameParams`, :class:`PolyMapConstructParams`, :class:`PlannerNodeParams`,
:class:`MapYamlPublisherParams`). :data:`NODES` says which tables each node reads. From that
one declaration come

- the names and defaults a node reads (:func:`parameter_table`, :func:`read_params`), and the
  start-up warning about any other key in its private namespace;
- the documented defaults ``config/*.yaml`` (:func:`render_yaml`; after changing a table run
  ``python -m polytope_planner.ros.params config`` to rewrite them);
- the Parameters section of each node class's docstring (:func:`parameter_doc`, appended by
  the :func:`documents` decorator).

``test/unit/test_options.py`` checks that the yaml files, these tables, the CLI flags and the
README agree.

rospy is imported only by the functions that talk to a ROS master, so the tables (and the
tests of them) import without ROS.

>>> [spec.name for spec in parameter_table(POLY_MAP_CONSTRUCT)][-4:]
['global_frame', 'robot_base_frame', 'tf_timeout', 'robot_pose_source']
>>> PolyMapConstructParams(robot_pose_source="gps")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
polytope_planner.errors.InvalidParameterError: unknown robot_pose_source 'gps'; valid values: ...
"""

import os
import sys
from dataclasses import dataclass
from typing import Any, Dict, List, NamedTuple, Optional, Tuple

from ..errors import InvalidParameterError, PolytopePlannerError
from ..options import (
    MapBuildOptions,
    OptionSpec,
    PathOptions,
    SequenceOptions,
    boolean,
    choice,
    from_flat_dict,
    integer,
    number,
    option,
    option_table,
    validate,
)
from ..planner import PlannerConfig

__all__ = [
    "BSPLINE_PATH_PLANNER",
    "MAP_SOURCES",
    "MAP_YAML_PUBLISHER",
    "NODES",
    "NOT_PARAMETERS",
    "POLY_MAP_CONSTRUCT",
    "ROBOT_POSE_SOURCES",
    "FrameParams",
    "MapYamlPublisherParams",
    "NodeSpec",
    "PlannerNodeParams",
    "PolyMapConstructParams",
    "documents",
    "parameter_doc",
    "parameter_table",
    "planner_config",
    "read_params",
    "render_yaml",
    "run_node",
]

#: ``PolyMapConstructParams.robot_pose_source``
ROBOT_POSE_SOURCES = ("tf", "none")
#: ``PlannerNodeParams.map_source``: the latched /map, or a costmap as costmap_2d publishes it
MAP_SOURCES = ("map", "costmap")

#: stage options a node sets itself, never from a parameter: the robot position that picks
#: the primary region (poly_map_construct: from tf, see ``robot_pose_source``) and the
#: headings of one query (from the robot's and the goal's yaw, see ``use_start_heading``)
NOT_PARAMETERS = frozenset({"robot", "start_heading", "goal_heading"})


def _text(value, name):
    if not isinstance(value, str):
        raise InvalidParameterError("%s must be a string, got %r" % (name, value))
    return value


def _name(value, name):
    if not isinstance(value, str) or not value:
        raise InvalidParameterError("%s must be a non-empty string, got %r" % (name, value))
    return value


def _topic_or_empty(value, name):
    if not isinstance(value, str):
        raise InvalidParameterError("%s must be a string, got %r" % (name, value))
    return value


def _seconds(lo_open):
    return lambda value, name: number(value, name, lo=0.0, lo_open=lo_open, unit="s")


def _obstacle_cost(value, name):
    return integer(value, name, lo=1, hi=254)


def _max_cells(value, name):
    if isinstance(value, float) and value.is_integer():  # 25e6 in a yaml is a float
        value = int(value)
    return integer(value, name, lo=1)


# ------------------------------------------------------------------------- node tables
@dataclass(frozen=True)
class FrameParams:
    """tf frames and lookups of the nodes that need the robot's pose."""

    global_frame: str = option(
        "map", _name, "frame of the published maps and plans when the grid has none", cli=False
    )
    robot_base_frame: str = option("base_link", _name, "the robot's frame in tf", cli=False)
    tf_timeout: float = option(0.2, _seconds(False), "longest wait for a tf lookup", "s", cli=False)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class PolyMapConstructParams(FrameParams):
    """poly_map_construct's own parameters (besides :class:`MapBuildOptions`)."""

    robot_pose_source: str = option(
        "tf",
        lambda value, name: choice(value, name, ROBOT_POSE_SOURCES),
        "source of the robot's position, whose region is the primary one (none: the largest)",
        choices=ROBOT_POSE_SOURCES,
        cli=False,
    )


@dataclass(frozen=True)
class PlannerNodeParams(FrameParams):
    """bspline_path_planner_node's own parameters (besides the three stage options)."""

    map_source: str = option(
        "map",
        lambda value, name: choice(value, name, MAP_SOURCES),
        "plan on the latched /map, or follow a costmap on costmap_topic and its _updates "
        "(move_base: costmap)",
        choices=MAP_SOURCES,
        cli=False,
    )
    costmap_topic: str = option(
        "costmap",
        _name,
        "map_source costmap: its full grids (nav_msgs/OccupancyGrid); the window updates "
        "(map_msgs/OccupancyGridUpdate) on this name + _updates",
        cli=False,
    )
    obstacle_cost: int = option(
        254,
        _obstacle_cost,
        "map_source costmap: cells of at least this cost (1..254) are obstacles (254: lethal "
        "only; the node keeps safety_offset itself, so the robot is not inflated twice)",
        cli=False,
    )
    costmap_timeout: float = option(
        2.0,
        _seconds(True),
        "longest wait of plan_path for the costmap version of its costmap_stamp (then status 42)",
        "s",
        cli=False,
    )
    max_cells: int = option(
        25000000,
        _max_cells,
        "grids (map or costmap) with more cells are refused (the last good map is kept)",
        cli=False,
    )
    full_rebuild_updates: int = option(
        100,
        lambda value, name: integer(value, name, lo=0),
        "map_source costmap: after this many incrementally updated map versions, build the "
        "current grid's map in full in the background and swap it in if no newer version "
        "came meanwhile (resets the drift of chained updates; 0: not by count)",
        cli=False,
    )
    full_rebuild_period: float = option(
        60.0,
        _seconds(False),
        "map_source costmap: the same this long after the last full build, if the map was "
        "updated since (0: not by time)",
        "s",
        cli=False,
    )
    use_polytope_map_topic: bool = option(
        False,
        boolean,
        "take poly_map_construct's polytope map instead of building one",
        cli=False,
    )
    polytope_map_topic: str = option(
        "poly_map_construct/polytope_map", _name, "topic of that polytope map", cli=False
    )
    polytope_map_timeout: float = option(
        3.0,
        _seconds(True),
        "without that polytope map of the current grid by then, build our own",
        "s",
        cli=False,
    )
    goal_topic: str = option(
        "/move_base_simple/goal",
        _topic_or_empty,
        "goals to plan to and publish (rviz 2D Nav Goal); empty: none (under move_base, which "
        "takes the rviz goals itself: a parameter, so a node restarted with rosrun keeps it)",
        cli=False,
    )
    replan_on_map_change: bool = option(
        False, boolean, "plan the last goal again when a new map is ready", cli=False
    )
    use_start_heading: bool = option(
        False,
        boolean,
        "goals and make_plan leave along the robot's yaw (plan_path: per request)",
        cli=False,
    )
    use_goal_heading: bool = option(
        False,
        boolean,
        "goals and make_plan arrive along the goal's yaw (plan_path: per request)",
        cli=False,
    )


@dataclass(frozen=True)
class MapYamlPublisherParams:
    """map_yaml_publisher's parameters."""

    map_file: str = option("", _text, "map_server yaml (empty: the generated demo map)", cli=False)
    frame_id: str = option("map", _name, "frame of the published grid", cli=False)
    republish_period: float = option(
        0.0,
        _seconds(False),
        "publish the map again, with a new stamp, this often (0: never)",
        "s",
        cli=False,
    )
    alternate: bool = option(
        False,
        boolean,
        "with a period: alternate the map and a variant with one more obstacle",
        cli=False,
    )
    builtin: bool = option(False, boolean, "never hand the yaml over to map_server", cli=False)

    def __post_init__(self):
        validate(self)


# ------------------------------------------------------------------------- nodes
class NodeSpec(NamedTuple):
    """The parameter tables of one node executable."""

    #: executable name (``scripts/<node>``)
    node: str
    #: ``(title, options dataclass)`` in the order of the yaml file's sections
    tables: Tuple[Tuple[str, type], ...]
    #: its documented defaults, ``config/<config>`` (None: no file)
    config: Optional[str] = None


POLY_MAP_CONSTRUCT = NodeSpec(
    "poly_map_construct",
    (("polytope map (MapBuildOptions)", MapBuildOptions), ("node", PolyMapConstructParams)),
    "poly_map_construct.yaml",
)
BSPLINE_PATH_PLANNER = NodeSpec(
    "bspline_path_planner_node",
    (
        ("polytope map, when the node builds its own (MapBuildOptions)", MapBuildOptions),
        ("polytope sequence (SequenceOptions)", SequenceOptions),
        ("B-spline path (PathOptions)", PathOptions),
        ("node", PlannerNodeParams),
    ),
    "bspline_path_planner.yaml",
)
MAP_YAML_PUBLISHER = NodeSpec("map_yaml_publisher", (("node", MapYamlPublisherParams),))
NODES = (POLY_MAP_CONSTRUCT, BSPLINE_PATH_PLANNER, MAP_YAML_PUBLISHER)


def _specs(klass) -> List[OptionSpec]:
    return [s for s in option_table(klass) if s.name not in NOT_PARAMETERS]


def parameter_table(node: NodeSpec) -> List[OptionSpec]:
    """Every parameter ``node`` reads (``~name``), with its default, in the yaml's order."""
    return [spec for _, klass in node.tables for spec in _specs(klass)]


def read_params(node: NodeSpec) -> Dict[type, Any]:
    """The parameters of ``node``, read once from its private namespace and validated.

    Returns ``{options class: options object}`` for each of the node's tables. Raises
    :class:`~polytope_planner.errors.InvalidParameterError` (naming the key) for a bad value.
    Warns once about any private parameter outside the tables (a typo in a yaml, or an
    option of another stage, is then visible).
    """
    import rospy

    values = {s.name: rospy.get_param("~" + s.name, s.default) for s in parameter_table(node)}
    try:
        ns = rospy.get_name() + "/"
        given = {p[len(ns) :] for p in rospy.get_param_names() if p.startswith(ns)}
    except Exception:  # noqa: BLE001 - a master without getParamNames: nothing to warn about
        given = set()
    unknown = sorted(k for k in given if "/" not in k and k not in values)
    if unknown:
        rospy.logwarn("%s: ignoring unknown parameters %s", rospy.get_name(), unknown)
    return {klass: from_flat_dict(klass, values)[0] for _, klass in node.tables}


def planner_config(params: Dict[type, Any]) -> PlannerConfig:
    """The PlannerConfig of :func:`read_params`' result (stage options left out: defaults)."""
    stages = {"map": MapBuildOptions, "sequence": SequenceOptions, "path": PathOptions}
    return PlannerConfig(**{k: params[c] for k, c in stages.items() if c in params})


def documents(node: NodeSpec):
    """Class decorator: append the Parameters section of ``node`` to the class docstring."""

    def decorate(cls):
        doc = (cls.__doc__ or "").rstrip() + "\n\n"
        cls.__doc__ = doc + "".join(
            "    " + line + "\n" for line in parameter_doc(node).splitlines()
        )
        return cls

    return decorate


def run_node(name: str, node_class, argv=None) -> int:
    """init_node, build the node object (parameters read once), spin; 1 on a bad configuration."""
    import rospy

    rospy.init_node(name, argv=argv)
    try:
        node_class()
    except PolytopePlannerError as exc:
        rospy.logfatal("%s: %s", name, exc)
        return 1
    rospy.spin()
    return 0


# ------------------------------------------------------------------------- documentation
def _comment(spec: OptionSpec) -> str:
    text = spec.doc
    if spec.choices:
        text += " (%s)" % " | ".join(spec.choices)
    if spec.unit:
        text += ", " + spec.unit
    return text


def _yaml_value(value) -> str:
    import yaml

    return yaml.safe_dump(value, default_flow_style=True).splitlines()[0]


def render_yaml(node: NodeSpec) -> str:
    """The text of ``config/<node.config>``: every parameter with its default and description.

    A parameter whose default is None (computed, e.g. one cell) is a commented-out line:
    ROS parameters have no null.
    """
    lines = [
        "# %s: its parameters with their defaults (metres, seconds)." % node.node,
        "# Generated from the option tables (polytope_planner/options.py and",
        "# polytope_planner/ros/params.py): edit those, then run",
        "#   python -m polytope_planner.ros.params config",
    ]
    for title, klass in node.tables:
        lines.append("# --- " + title)
        for spec in _specs(klass):
            if spec.default is None:
                entry = "# %s:" % spec.name
            else:
                entry = "%s: %s" % (spec.name, _yaml_value(spec.default))
            lines.append("%-27s # %s" % (entry, _comment(spec)))
    return "\n".join(lines) + "\n"


def _doc_value(spec: OptionSpec) -> str:
    if spec.default is None:
        text = "unset" + ("," if spec.unit else "")
    elif isinstance(spec.default, str):
        text = '"%s"' % spec.default
    else:
        text = _yaml_value(spec.default)
    return text + (" " + spec.unit if spec.unit else "")


def parameter_doc(node: NodeSpec, indent: str = "    ") -> str:
    """The Parameters section of a node class's docstring, from the node's tables."""
    where = "; defaults in config/%s" % node.config if node.config else ""
    lines = ["Parameters (private, read once%s)" % where]
    for title, klass in node.tables:
        lines.append(indent + title + ":")
        for spec in _specs(klass):
            text = "``~%s`` (%s) - %s" % (spec.name, _doc_value(spec), spec.doc)
            if spec.choices:
                text += ": " + " | ".join(spec.choices)
            lines.append(indent * 2 + text)
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python -m polytope_planner.ros.params DIR``: write DIR/<node>.yaml of every node."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        sys.stderr.write("usage: python -m polytope_planner.ros.params CONFIG_DIR\n")
        return 2
    for node in NODES:
        if node.config:
            path = os.path.join(argv[0], node.config)
            with open(path, "w") as f:
                f.write(render_yaml(node))
            print("wrote " + path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
