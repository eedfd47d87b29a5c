"""tools/dev.sh: what it decides without building anything."""

import os
import subprocess

from polytope_planner.testing.shared_maps import REPO

DEV = os.path.join(REPO, "tools", "dev.sh")


def _deps(prefix_path):
    env = dict(os.environ, CMAKE_PREFIX_PATH=prefix_path)
    out = subprocess.run([DEV, "deps"], env=env, check=True, stdout=subprocess.PIPE).stdout
    return dict(line.split(" ", 1) for line in out.decode().splitlines())


def test_deps_sees_a_navigation_stack_sourced_after_the_first_setup(tmp_path):
    """`setup` rebuilds from a fresh CMake cache when this listing changes (issue: a second
    `setup` after installing the navigation stack was a no-op and the plugin never got built)."""
    before = _deps("")
    assert set(before) >= {"nav_core", "costmap_2d", "pluginlib", "move_base", "map_server"}
    for dep in ("nav_core", "costmap_2d"):
        cmake = tmp_path / "share" / dep / "cmake"
        cmake.mkdir(parents=True)
        (cmake / ("%sConfig.cmake" % dep)).write_text("set(%s_FOUND FALSE)\n" % dep)
    after = _deps(str(tmp_path))
    assert after["nav_core"] == after["costmap_2d"] == str(tmp_path)
    assert after != before
    assert {k: v for k, v in after.items() if k not in ("nav_core", "costmap_2d")} == {
        k: v for k, v in before.items() if k not in ("nav_core", "costmap_2d")
    }
