"""A query and its reverse give the same path length (the corridor's sets depend on the
sequence alone, :mod:`polytope_planner.path.corridor`), on generated and shared maps, and
every path repaired for the curvature bound meets it by dense sampling of its own
derivatives (independent of the certificate's Bézier bounds)."""

import math

import numpy as np
import pytest
from path_cases import shared_map_path
from test_curvature import check_bounded

from polytope_planner.maps.mapgen import demo_map, random_map
from polytope_planner.options import MapBuildOptions
from polytope_planner.planner import PlannerConfig, PolytopePlanner
from polytope_planner.testing.oracle import sample_points

#: relative length difference allowed between a query and its reverse (the issue: 0.5 %;
#: the two solve mirrored problems, to the solver's tolerance)
TOLERANCE = 1e-3
#: no time limit: the attempts (and so the paths) do not depend on the machine's speed
DETERMINISTIC = dict(time_limit=600.0, curvature_budget=math.inf)
#: the issue's pair on the demo map at the move_base default offset (0.356 m): 3.3954 m one
#: way and 3.3001 m the other on a straight 3.30 m corridor before
DEMO_PAIR = ((9.2, 0.8), (5.9, 0.8))
DEMO_OFFSET = 0.356


def planner_of(name, offset=0.2):
    if name == "demo":
        grid = demo_map()
    elif name.startswith("random_"):
        grid = random_map(int(name.split("_")[1]))
    else:
        from polytope_planner.maps.gridmap import load_map_yaml

        grid = load_map_yaml(shared_map_path(name))
    return PolytopePlanner(grid, PlannerConfig(map=MapBuildOptions(safety_offset=offset)))


def check_reversal(planner, pairs):
    """Plan every pair both ways; the lengths agree where the sequences are mirrors (most of
    them), and every path that claims the curvature bound meets it. The number of repaired
    paths checked."""
    mirrored = repaired = 0
    for s, g in pairs:
        fw = planner.plan(s, g, **DETERMINISTIC)
        bw = planner.plan(g, s, **DETERMINISTIC)
        for res in (fw, bw):
            path = res.path
            if path.record.curvature_attempts and path.curvature_ok:
                check_bounded(path, path.curvature_limit)
                repaired += 1
        if fw.sequence.indices != bw.sequence.indices[::-1]:
            continue  # another corridor (a tie of the sequence search)
        mirrored += 1
        a, b = fw.path.length, bw.path.length
        assert abs(a - b) <= TOLERANCE * min(a, b), (s, g, a, b)
        assert fw.path.curvature_ok == bw.path.curvature_ok, (s, g)
    assert mirrored >= 0.7 * len(pairs)
    return repaired


def test_the_issue_pair_on_the_demo_map():
    planner = planner_of("demo", DEMO_OFFSET)
    s, g = DEMO_PAIR
    fw = planner.plan(s, g, **DETERMINISTIC).path
    bw = planner.plan(g, s, **DETERMINISTIC).path
    for path in (fw, bw):  # the corridor is the straight 3.30 m segment
        assert path.curvature_ok and path.length <= 3.3 * 1.001
    assert abs(fw.length - bw.length) <= TOLERANCE * bw.length
    np.testing.assert_allclose(fw.points[::-1], bw.points, atol=1e-3 + fw.length * 1e-3)


@pytest.mark.parametrize(
    "name, offset, count",
    [("demo", DEMO_OFFSET, 8), ("random_1", 0.2, 6), ("random_2", 0.2, 6)],
)
def test_reversal_on_generated_maps(name, offset, count):
    planner = planner_of(name, offset)
    rng = np.random.default_rng(11)
    pairs = list(
        zip(sample_points(planner.pmap, count, rng), sample_points(planner.pmap, count, rng))
    )
    repaired = check_reversal(planner, pairs)
    if name == "demo":  # turns of the bound's radius through its doors: repairs happen
        assert repaired >= 2


@pytest.mark.parametrize("name", ["tb3_world", "aws_small_house"])
def test_reversal_on_shared_maps(name):
    planner = planner_of(name)
    rng = np.random.default_rng(5)
    pairs = list(zip(sample_points(planner.pmap, 5, rng), sample_points(planner.pmap, 5, rng)))
    check_reversal(planner, pairs)


#: a demo-map pair whose repair turns more tightly than the bound needs (2.55 1/m under 2.81)
RELAX_PAIR = ((9.388, 1.402), (6.045, 2.555))


def test_a_repair_is_moved_back_toward_the_bound(monkeypatch):
    """The relaxed repair meets the bound by dense sampling, turns closer to it and is no
    longer than the repair left as it was (``RELAX_STEPS = 0``: no bisection)."""
    import polytope_planner.path.plan as plan_module

    planner = planner_of("demo", DEMO_OFFSET)
    relaxed = planner.plan(*RELAX_PAIR, **DETERMINISTIC).path
    statuses = [a.status or "" for a in relaxed.record.curvature_attempts]
    assert any(s.startswith("moved") for s in statuses), statuses
    assert relaxed.curvature_ok
    check_bounded(relaxed, relaxed.curvature_limit)
    monkeypatch.setattr(plan_module, "RELAX_STEPS", 0)
    plain = planner.plan(*RELAX_PAIR, **DETERMINISTIC).path
    assert plain.curvature_ok
    assert not any((a.status or "").startswith("moved") for a in plain.record.curvature_attempts)
    assert relaxed.length <= plain.length + 1e-9
    assert relaxed.max_curvature >= plain.max_curvature - 1e-9
