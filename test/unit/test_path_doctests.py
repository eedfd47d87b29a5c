"""The examples in the docstrings of polytope_planner.path run as written."""

import doctest
import importlib

import pytest

MODULES = [
    "bezier_matrix",
    "bspline",
    "certificate",
    "corridor",
    "fallback",
    "headings",
    "layout",
    "plan",
    "problem",
    "sampling",
    "solvers",
    "solvers.highs",
    "solvers.ipm",
    "solvers.ipopt",
    "solvers.pyomo_model",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module("polytope_planner.path." + name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
