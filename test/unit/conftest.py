"""Shared fixtures of the core's unit tests (no roscore needed)."""

import os
import sys

import pytest
from hypothesis import HealthCheck, settings

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
try:  # the catkin devel space (sourced) also provides the generated messages
    import polytope_planner  # noqa: F401
except ImportError:  # plain checkout: the core from src/
    sys.path.insert(0, os.path.join(REPO, "src"))

# "ci" (the test command's): the same examples on every run (derandomize), so that a CI run
# is reproducible and a defect Hypothesis finds is kept as a plain regression test (e.g.
# test_builder_properties' pinch case); "long" (tools/dev.sh fuzz) searches at random
settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "long", max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# one table with the benchmarks; tests import these names from conftest
from polytope_planner.testing.shared_maps import MAPS_DIR, SHARED_MAPS, map_path  # noqa: E402

__all__ = ["MAPS_DIR", "REPO", "SHARED_MAPS", "shared_map_path"]


def shared_map_path(name):
    """Absolute yaml path of a shared map; skips the test when ../shared/maps is absent."""
    path = map_path(name)
    if not os.path.exists(path):
        pytest.skip("shared map %s not found at %s (set POLYTOPE_PLANNER_MAPS)" % (name, path))
    return path


@pytest.fixture(params=sorted(SHARED_MAPS))
def shared_map_yaml(request):
    return shared_map_path(request.param)
