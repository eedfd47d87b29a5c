"""config/*.yaml documents the real defaults: each file is rendered from the node's option
tables (polytope_planner.options and polytope_planner.ros.params), so every key is a
parameter the node reads, with the default the code uses."""

import os

import pytest
import yaml
from conftest import REPO

from polytope_planner.ros import params as rp

CONFIGURED = [node for node in rp.NODES if node.config]


def read(node):
    with open(os.path.join(REPO, "config", node.config)) as f:
        return f.read()


@pytest.mark.parametrize("node", CONFIGURED, ids=lambda n: n.config)
def test_config_yaml_is_rendered_from_the_tables(node):
    assert read(node) == rp.render_yaml(node), (
        "config/%s is stale: run `PYTHONPATH=src python -m polytope_planner.ros.params config`"
        % node.config
    )


@pytest.mark.parametrize("node", CONFIGURED, ids=lambda n: n.config)
def test_config_yaml_values_are_the_defaults(node):
    """What rosparam loads: the table's defaults (an unset default is a commented line)."""
    loaded = yaml.safe_load(read(node))
    table = rp.parameter_table(node)
    assert loaded == {s.name: s.default for s in table if s.default is not None}
    unset = [s.name for s in table if s.default is None]
    for name in unset:
        assert "\n# %s:" % name in read(node)


@pytest.mark.parametrize("node", CONFIGURED, ids=lambda n: n.config)
def test_launch_file_loads_the_config(node):
    launch = os.path.join(REPO, "launch", node.config.replace(".yaml", ".launch"))
    with open(launch) as f:
        assert "config/%s" % node.config in f.read()


def test_params_command_writes_the_configs(tmp_path):
    assert rp.main([str(tmp_path)]) == 0
    for node in CONFIGURED:
        assert (tmp_path / node.config).read_text() == read(node)
