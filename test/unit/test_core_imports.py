"""The core imports without ROS: every module but polytope_planner.ros, with rospy blocked."""

import os
import pkgutil
import subprocess
import sys

import pytest

from conftest import REPO

SRC = os.path.join(REPO, "src")

BLOCKER = r"""
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("rospy", "roslib", "genpy", "rosgraph", "tf2_ros"):
            raise ImportError("blocked by the test: %s" % name)
        return None
sys.meta_path.insert(0, Block())
import importlib
importlib.import_module(sys.argv[1])
assert "rospy" not in sys.modules
"""


def core_modules():
    import polytope_planner

    names = ["polytope_planner"]
    for info in pkgutil.iter_modules(polytope_planner.__path__):
        if info.name != "ros":
            names.append("polytope_planner." + info.name)
    return names


@pytest.mark.parametrize("module", core_modules())
def test_core_module_imports_without_rospy(module):
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.run(
        [sys.executable, "-c", BLOCKER, module], env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr


def test_ros_adapter_needs_rospy():
    """The blocker is effective: the ROS adapter does not import with rospy blocked."""
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.run(
        [sys.executable, "-c", BLOCKER, "polytope_planner.ros.conversions"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    assert "blocked by the test" in proc.stderr
