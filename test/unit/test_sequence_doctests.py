"""The examples in the docstrings of polytope_planner.sequence run as written."""

import doctest
import importlib

import pytest

MODULES = ["", ".funnel", ".index", ".locate", ".mesh", ".search", ".types"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module("polytope_planner.sequence" + name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


def test_the_package_has_examples():
    for name in ("", ".funnel", ".index"):
        module = importlib.import_module("polytope_planner.sequence" + name)
        assert doctest.testmod(module).attempted > 0
