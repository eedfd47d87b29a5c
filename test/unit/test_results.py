"""results.py: the one result -> dict mapping of ``--json`` and of the PlanPath response."""

import json
import os
import re

import numpy as np
import pytest
from conftest import REPO

from polytope_planner.app.cli import DEMO_GOAL, DEMO_START
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.options import PathOptions, option_table
from polytope_planner.planner import PolytopePlanner
from polytope_planner.results import (
    QUERY_KEYS,
    QUERY_TIMINGS,
    plan_result_to_dict,
    query_to_dict,
    timing_fields,
)


@pytest.fixture(scope="module")
def planned():
    planner = PolytopePlanner(demo_map())
    result = planner.plan(DEMO_START[:2], DEMO_GOAL[:2], start_heading=DEMO_START[2])
    return planner, result


def srv_fields(part):
    """Field names of srv/PlanPath.srv's request (0) or response (1), constants left out."""
    with open(os.path.join(REPO, "srv", "PlanPath.srv")) as f:
        text = f.read().split("\n---\n")[part]
    names = []
    for line in text.splitlines():
        line = line.split("#")[0].strip()
        if line and "=" not in line:
            names.append(line.split()[1])
    return names


def test_a_result_fills_every_key(planned):
    planner, result = planned
    d = plan_result_to_dict(planner.pmap, result, planner.map_ms)
    assert set(QUERY_KEYS) <= set(d)
    assert d["sequence"] == [int(k) for k in result.sequence.indices]
    assert d["length"] == pytest.approx(result.path.length)
    assert d["start_heading_honoured"] is True and d["goal_heading_honoured"] is False
    assert d["timings_ms"]["map"] == planner.map_ms
    assert d["path_timings_ms"] == pytest.approx(result.path.timings_ms)
    # every path option, from the table: a new one appears here by itself
    assert list(d["path_options"]) == [s.name for s in option_table(PathOptions)]
    assert d["path_options"]["start_heading"] == DEMO_START[2]
    json.dumps(d, allow_nan=False)  # plain data


def test_map_only_has_the_same_keys_all_null(planned):
    planner, result = planned
    full = plan_result_to_dict(planner.pmap, result, planner.map_ms)
    empty = plan_result_to_dict(planner.pmap, None, planner.map_ms)
    assert set(empty) == set(full)
    assert all(empty[k] is None for k in QUERY_KEYS)
    # the null timings are the planner's real keys
    assert set(empty["timings_ms"]) == set(full["timings_ms"])
    assert set(QUERY_TIMINGS) == set(result.timings_ms) - {"map"}
    assert empty["timings_ms"]["map"] == planner.map_ms


def test_a_non_finite_option_is_text(planned):
    import dataclasses

    _, result = planned
    options = dataclasses.replace(result.path_options, time_limit=float("inf"))
    d = query_to_dict(dataclasses.replace(result, path_options=options))
    assert d["path_options"]["time_limit"] == "inf"
    json.dumps(d, allow_nan=False)


def test_timing_keys_follow_the_core(planned):
    _, result = planned
    d = query_to_dict(result)
    assert set(d["timings_ms"]) == {"map"} | set(result.timings_ms)
    assert timing_fields({"sequence": 1.0}) == {"sequence_ms": 1.0}


def test_every_plan_path_response_field_has_a_source(planned):
    """The PlanPath response is derived from query_to_dict: every field name is a key, a
    ``<step>_ms`` timing, or one of the two the node adds (the path message, the map stamp)."""
    planner, result = planned
    d = query_to_dict(result, planner.map_ms)
    sources = set(d) | set(timing_fields(d["timings_ms"])) | {"path", "map_stamp"}
    missing = [name for name in srv_fields(1) if name not in sources]
    assert not missing, "PlanPath response fields without a source in query_to_dict: %s" % missing


def test_every_plan_path_request_field_is_known():
    """Request fields are the poses, PathOptions overrides, the node's heading switches, the
    per-request max_move / safety_offset (SequenceOptions / MapBuildOptions fields) and the
    costmap version to plan on."""
    from polytope_planner.options import MapBuildOptions, SequenceOptions
    from polytope_planner.ros.params import PlannerNodeParams

    known = {"start", "goal", "costmap_stamp"} | {s.name for s in option_table(PathOptions)}
    known |= {s.name for s in option_table(PlannerNodeParams)}
    per_request = {"max_move", "safety_offset"}
    known |= per_request
    assert per_request <= {s.name for s in option_table(SequenceOptions)} | {
        s.name for s in option_table(MapBuildOptions)
    }
    assert set(srv_fields(0)) <= known


def test_moves_are_reported(planned):
    """start_moved / goal_moved are the sequence's PointMove distances (0.0 when not moved),
    goal_other_region its reason; a goal in an obstacle is moved and reported."""
    planner, result = planned
    d = query_to_dict(result)
    assert (d["start_moved"], d["goal_moved"], d["goal_other_region"]) == (0.0, 0.0, False)
    grid = planner.grid
    rows, cols = np.nonzero(grid.occupied)
    # an obstacle cell's centre with obstacle cells all around it (deep inside an obstacle)
    for k in range(len(rows)):
        r, c = rows[k], cols[k]
        if grid.occupied[max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4].all():
            break
    ox, oy = grid.origin[:2]
    goal = (ox + (c + 0.5) * grid.resolution, oy + (r + 0.5) * grid.resolution)
    moved = planner.plan(DEMO_START[:2], goal)
    d = query_to_dict(moved)
    assert d["goal_moved"] == pytest.approx(float(np.hypot(*(moved.goal_used - goal))))
    assert d["goal_moved"] >= planner.config.map.safety_offset
    assert d["goal_other_region"] is False and d["start_moved"] == 0.0


def test_readme_json_keys_are_real(planned):
    planner, result = planned
    d = plan_result_to_dict(planner.pmap, result, planner.map_ms)
    with open(os.path.join(REPO, "README.md")) as f:
        text = f.read()
    sentence = re.search(
        r"writes the whole\s+result as one object\s+\((.*?)keys\s+that do not", text, re.S
    )
    assert sentence, "README: the --json sentence moved"
    keys = re.findall(r"`([a-z_]+)`", sentence.group(1))
    assert keys
    for key in keys:
        assert key in d or key in d["timings_ms"], key


def test_doctests():
    import doctest

    from polytope_planner import results

    assert doctest.testmod(results).failed == 0
