"""The examples in the docstrings of polytope_planner.maps run as written."""

import doctest
import importlib

import pytest

MODULES = [
    "adjacency",
    "builder",
    "decomposition",
    "free_space",
    "gridmap",
    "incremental",
    "map_arrays",
    "mapgen",
    "polytope_map",
    "reuse",
    "ring_repair",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module("polytope_planner.maps." + name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
