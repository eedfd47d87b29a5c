"""config/*.yaml documents the real defaults: every key is a parameter a node reads, with the
core's default value (so the documentation cannot drift from the code)."""

import dataclasses
import os

import pytest
import yaml
from conftest import REPO

from polytope_planner.planner import PlannerConfig

NODE_KEYS = {
    "poly_map_construct.yaml": {
        "robot_pose_source": "tf",
        "global_frame": "map",
        "robot_base_frame": "base_link",
        "tf_timeout": 0.2,
    },
    "bspline_path_planner.yaml": {
        "global_frame": "map",
        "robot_base_frame": "base_link",
        "tf_timeout": 0.2,
        "use_polytope_map_topic": False,
        "polytope_map_topic": "poly_map_construct/polytope_map",
        "polytope_map_timeout": 3.0,
        "replan_on_map_change": False,
        "use_start_heading": False,
        "use_goal_heading": False,
    },
}


def core_defaults():
    cfg = PlannerConfig()
    return {
        f.name: getattr(opts, f.name)
        for opts in (cfg.map, cfg.sequence, cfg.path)
        for f in dataclasses.fields(opts)
    }


@pytest.mark.parametrize("name", sorted(NODE_KEYS))
def test_config_yaml_matches_defaults(name):
    with open(os.path.join(REPO, "config", name)) as f:
        params = yaml.safe_load(f)
    core = core_defaults()
    for key, value in params.items():
        if key in NODE_KEYS[name]:
            assert value == NODE_KEYS[name][key], key
        else:
            assert key in core, "%s: %r is not a parameter" % (name, key)
            assert value == core[key], "%s: %s = %r, the core's default is %r" % (
                name,
                key,
                value,
                core[key],
            )


def test_node_defaults_match_this_test():
    pytest.importorskip("rospy")
    pytest.importorskip("polytope_planner.msg", reason="generated messages need the devel space")
    from polytope_planner.ros import bspline_path_planner, poly_map_construct

    assert poly_map_construct.NODE_DEFAULTS == NODE_KEYS["poly_map_construct.yaml"]
    assert bspline_path_planner.NODE_DEFAULTS == NODE_KEYS["bspline_path_planner.yaml"]
