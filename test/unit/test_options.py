"""One declaration drives everything: the option tables of options.py and ros/params.py agree
with the yaml files, the node parameter lists, the CLI flags and the README."""

import dataclasses
import os
import re
import sys

import pytest
from conftest import REPO

from polytope_planner.app import cli
from polytope_planner.errors import InvalidParameterError
from polytope_planner.options import (
    MapBuildOptions,
    PathOptions,
    SequenceOptions,
    option_table,
)
from polytope_planner.ros import params as rp

STAGES = (MapBuildOptions, SequenceOptions, PathOptions)
NODE_TABLES = (
    rp.FrameParams,
    rp.PolyMapConstructParams,
    rp.PlannerNodeParams,
    rp.MapYamlPublisherParams,
)


def names(klass):
    return [s.name for s in option_table(klass)]


def readme():
    with open(os.path.join(REPO, "README.md")) as f:
        return f.read()


def readme_section(title):
    """The text of the README section ``title`` (a heading line), up to the next heading."""
    text = readme()
    m = re.search(r"^#+ %s\n(.*?)(?=^#+ )" % re.escape(title), text, re.S | re.M)
    assert m, "README has no section %r" % title
    return m.group(1)


def ticked(text):
    return re.findall(r"`([^`]+)`", text)


# ------------------------------------------------------------------------- the tables
@pytest.mark.parametrize("klass", STAGES + NODE_TABLES, ids=lambda k: k.__name__)
def test_every_option_is_declared_completely(klass):
    specs = option_table(klass)
    assert [f.name for f in dataclasses.fields(klass)] == [s.name for s in specs]
    default = klass()  # every default passes its own check
    for s in specs:
        assert s.doc, s.name
        assert getattr(default, s.name) == s.default, s.name
        if s.choices:
            assert s.default in s.choices, s.name


def test_names_are_unique_in_the_flat_namespaces():
    """ROS parameters and CLI flags are flat: no name may be in two stages or tables."""
    for node in rp.NODES:
        table = [s.name for s in rp.parameter_table(node)]
        assert len(table) == len(set(table)), node.node
    all_stage = [n for k in STAGES for n in names(k)]
    assert len(all_stage) == len(set(all_stage))


def test_not_parameters_are_options():
    stage_names = {n for k in STAGES for n in names(k)}
    assert rp.NOT_PARAMETERS <= stage_names


# ------------------------------------------------------------------------- node parameters
def test_poly_map_construct_reads_only_map_options():
    got = [s.name for s in rp.parameter_table(rp.POLY_MAP_CONSTRUCT)]
    want = [n for n in names(MapBuildOptions) if n not in rp.NOT_PARAMETERS]
    want += names(rp.PolyMapConstructParams)
    assert got == want
    assert not set(got) & set(names(SequenceOptions) + names(PathOptions))


def test_planner_node_reads_every_stage_and_its_own():
    got = {s.name for s in rp.parameter_table(rp.BSPLINE_PATH_PLANNER)}
    want = {n for k in STAGES for n in names(k)} - rp.NOT_PARAMETERS
    assert got == want | set(names(rp.PlannerNodeParams))


def test_parameter_defaults_are_the_option_defaults():
    for node in rp.NODES:
        for _, klass in node.tables:
            default = klass()
            for s in option_table(klass):
                if s.name not in rp.NOT_PARAMETERS:
                    assert getattr(default, s.name) == s.default


class FakeRospy:
    """The part of rospy that read_params uses: a private namespace with ``given`` set."""

    def __init__(self, node, given):
        self.ns, self.given, self.warnings = "/" + node, given, []

    def get_name(self):
        return self.ns

    def get_param(self, name, default):
        return self.given.get(name.lstrip("~"), default)

    def get_param_names(self):
        return [self.ns + "/" + k for k in self.given] + ["/elsewhere/degree"]

    def logwarn(self, fmt, *args):
        self.warnings.append(fmt % args)


def test_poly_map_construct_warns_once_about_other_keys(monkeypatch):
    fake = FakeRospy("poly_map_construct", {"safety_offset": 0.3, "degree": 4, "max_move": 2})
    monkeypatch.setitem(sys.modules, "rospy", fake)
    params = rp.read_params(rp.POLY_MAP_CONSTRUCT)
    assert params[MapBuildOptions].safety_offset == 0.3
    assert params[rp.PolyMapConstructParams] == rp.PolyMapConstructParams()
    assert len(fake.warnings) == 1
    assert "'degree', 'max_move'" in fake.warnings[0]


def test_planner_node_reads_every_stage(monkeypatch):
    given = {"degree": 4, "max_move": 2.0, "tf_timeout": 0.5, "use_goal_heading": True}
    fake = FakeRospy("bspline_path_planner_node", given)
    monkeypatch.setitem(sys.modules, "rospy", fake)
    params = rp.read_params(rp.BSPLINE_PATH_PLANNER)
    config = rp.planner_config(params)
    assert config.path.degree == 4 and config.sequence.max_move == 2.0
    assert params[rp.PlannerNodeParams].tf_timeout == 0.5
    assert params[rp.PlannerNodeParams].use_goal_heading is True
    assert fake.warnings == []


@pytest.mark.parametrize(
    "key,value", [("tf_timeout", -1.0), ("robot_pose_source", "gps"), ("decomposition", 3)]
)
def test_a_bad_parameter_names_its_key(monkeypatch, key, value):
    monkeypatch.setitem(sys.modules, "rospy", FakeRospy("poly_map_construct", {key: value}))
    with pytest.raises(InvalidParameterError, match=key):
        rp.read_params(rp.POLY_MAP_CONSTRUCT)


def test_planner_config_of_the_defaults():
    params = {klass: klass() for _, klass in rp.BSPLINE_PATH_PLANNER.tables}
    cfg = rp.planner_config(params)
    assert cfg.map == MapBuildOptions() and cfg.path == PathOptions()


def test_parameter_doc_lists_every_parameter():
    for node in rp.NODES:
        doc = rp.parameter_doc(node)
        for s in rp.parameter_table(node):
            assert "``~%s``" % s.name in doc


def test_node_classes_document_their_parameters():
    pytest.importorskip("rospy")
    pytest.importorskip("polytope_planner.msg", reason="generated messages need the devel space")
    from polytope_planner.ros import bspline_path_planner, map_yaml_publisher, poly_map_construct

    for doc, node in (
        (poly_map_construct.PolyMapConstruct.__doc__, rp.POLY_MAP_CONSTRUCT),
        (bspline_path_planner.BSplinePathPlannerNode.__doc__, rp.BSPLINE_PATH_PLANNER),
        (map_yaml_publisher.__doc__, rp.MAP_YAML_PUBLISHER),
    ):
        for word in ("topics", "Services", "Parameters"):
            assert word in doc
        for s in rp.parameter_table(node):
            assert "``~%s``" % s.name in doc, (node.node, s.name)


# ------------------------------------------------------------------------- CLI flags
def test_cli_flags_are_the_cli_options():
    parser = cli.build_parser()
    flags = {a.option_strings[0]: a.dest for a in parser._actions if a.option_strings}
    want = {
        "--" + s.name.replace("_", "-"): s.name for k in STAGES for s in option_table(k) if s.cli
    }
    for flag, dest in want.items():
        assert flags.get(flag) == dest, flag
    # every other flag is the command line's own or a switch of SWITCHES
    own = {"-h", "--demo", "--start", "--goal", "--plot", "--hulls", "--json", "--version"}
    own |= {"--save-polytopes", "--load-polytopes"} | set(cli.SWITCHES)
    assert set(flags) == set(want) | own


def _other_value(spec, kind):
    """A valid value of an option other than its default (the default where there is none)."""
    if spec.choices:
        others = [c for c in spec.choices if c != spec.default]
        return spec.default if spec.name == "solver" or not others else others[0]
    if spec.default is None:
        return kind(0.01)
    return kind(spec.default * 2 if kind is float else spec.default + 1)


@pytest.mark.parametrize(
    "flag,spec,kind", cli.option_flags(), ids=[f[0] for f in cli.option_flags()]
)
def test_each_cli_flag_sets_its_option(flag, spec, kind):
    value = _other_value(spec, kind)
    args = cli.build_parser().parse_args(["--demo", flag, str(value)])
    config = cli._config(args)
    stage = {MapBuildOptions: config.map, SequenceOptions: config.sequence}
    stage[PathOptions] = config.path
    options = [v for k, v in stage.items() if spec.name in names(k)][0]
    assert getattr(options, spec.name) == value


def test_cli_switches():
    config = cli._config(cli.build_parser().parse_args(["--demo", "--unknown-free"]))
    assert config.map.unknown_as_obstacle is False
    assert cli._config(cli.build_parser().parse_args(["--demo"])).map.unknown_as_obstacle


# ------------------------------------------------------------------------- README
def documented_parameters(section):
    """Backticked parameter names of a node section's ``Parameters`` paragraph."""
    text = readme_section(section)
    m = re.search(r"Parameters\b(.*?)(?:\n\n|\Z)", text, re.S)
    assert m, "README section %s has no Parameters paragraph" % section
    return m.group(1), set(ticked(m.group(1)))


def _documented(node):
    choices = {c for s in rp.parameter_table(node) for c in s.choices}
    text, words = documented_parameters(node.node)
    words = {w for w in words if not w.startswith("config/") and w not in choices}
    if "the map parameters above" in text:
        _, above = documented_parameters(rp.POLY_MAP_CONSTRUCT.node)
        words |= above & set(names(MapBuildOptions))
    return words


@pytest.mark.parametrize("node", rp.NODES, ids=lambda n: n.node)
def test_readme_documents_each_node_parameter(node):
    documented = _documented(node)
    table = {s.name for s in rp.parameter_table(node)}
    assert not table - documented, "README misses the parameters of %s" % node.node
    assert not documented - table, "README documents parameters %s does not read" % node.node


def test_readme_documents_each_cli_flag():
    text = readme_section("Command line")
    text = re.sub(r"pip3? install[^`\n]*", "", text)  # pip's own flags, in the install notes
    documented = set(re.findall(r"(--[a-z][a-z-]*)", text))
    flags = {flag for flag, _, _ in cli.option_flags()} | set(cli.SWITCHES)
    assert not flags - documented, "README misses the CLI flags"
    parser_flags = {s for a in cli.build_parser()._actions for s in a.option_strings}
    assert documented <= parser_flags, "README documents flags the CLI does not have"


def test_doctests():
    import doctest

    assert doctest.testmod(rp).failed == 0
