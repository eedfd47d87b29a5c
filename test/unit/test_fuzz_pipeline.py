"""Fuzzing the whole pipeline: every call returns a certified path or raises a typed error.

Random grids (blobs, corridors, single-cell gaps, all free, all occupied, one pixel wide),
random offsets, resolutions (1 mm .. 1 m) and origins (up to 1e5 m), and random starts/goals
(polytope vertices, shared edges, outside the map, NaN). Each returned path is re-checked here,
independently of the planner's own certificate: its end points, its clearance against the
grid's distance transform, and every sampled curve point inside one of the sequence's
polytopes. Any exception other than a PolytopePlannerError fails the test.

CI runs a short run (``FUZZ_EXAMPLES``, default 40 per test); ``tools/dev.sh fuzz`` runs
10,000 cases.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from polytope_planner.errors import CertificateError, PolytopePlannerError
from polytope_planner.maps.gridmap import GridMap
from polytope_planner.maps.mapgen import random_map
from polytope_planner.planner import PlannerConfig, PolytopePlanner

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "40"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    derandomize=EXAMPLES <= 100,  # the short CI run is reproducible
)


def special_grid(kind, n, rng):
    occ = np.zeros((n, n), dtype=bool)
    if kind == "all_free":
        pass
    elif kind == "all_occupied":
        occ[:] = True
    elif kind == "one_pixel_wide":
        occ[:] = True
        occ[n // 2, 1:-1] = False
    elif kind == "corridor":
        occ[:] = True
        w = max(1, int(rng.integers(1, max(2, n // 3))))
        occ[n // 2 - w // 2 : n // 2 + w - w // 2, 1:-1] = False
        occ[1:-1, n // 3 : n // 3 + w] = False
    elif kind == "single_cell_gap":
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        occ[:, n // 2] = True
        occ[int(rng.integers(1, n - 1)), n // 2] = False
    elif kind == "blobs":
        yy, xx = np.mgrid[0:n, 0:n]
        for _ in range(int(rng.integers(1, 6))):
            cx, cy, r = rng.uniform(0, n), rng.uniform(0, n), rng.uniform(0.5, n / 4)
            occ |= (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r
    return occ


@st.composite
def grids(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    resolution = draw(st.sampled_from([0.001, 0.01, 0.05, 0.1, 0.25, 1.0]))
    origin = (
        draw(st.sampled_from([0.0, -3.7, 1e5, -1e5])),
        draw(st.sampled_from([0.0, 2.2, 1e5])),
        draw(st.sampled_from([0.0, 0.3, -2.0])),
    )
    kind = draw(
        st.sampled_from(
            ["random"] * 6
            + ["blobs"] * 2
            + ["corridor", "single_cell_gap", "one_pixel_wide", "all_free", "all_occupied"]
        )
    )
    n = draw(st.integers(6, 60))
    if kind == "random":
        g = random_map(
            seed,
            height=n,
            width=draw(st.integers(3, 60)),
            n_rects=4,
            n_discs=3,
            resolution=resolution,
            origin=origin,
            border=draw(st.booleans()),
        )
        return g
    occ = special_grid(kind, n, rng)
    return GridMap(occ, np.zeros_like(occ), resolution, origin)


def point_strategy():
    """Mostly points in (or just outside) the map, then vertices and shared edges; rarely
    NaN or inf."""
    unit = st.tuples(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2)).map(lambda t: ("unit", t))
    inner = st.tuples(st.floats(0.1, 0.9), st.floats(0.1, 0.9)).map(lambda t: ("unit", t))
    return st.one_of(
        unit,
        inner,
        inner,
        st.tuples(st.integers(0, 10**6), st.integers(0, 50)).map(lambda t: ("vertex", t)),
        st.tuples(st.integers(0, 10**6), st.floats(0, 1)).map(lambda t: ("portal", t)),
        st.tuples(st.integers(0, 10**6), st.floats(0, 1)).map(lambda t: ("portal", t)),
        st.sampled_from([("nan", None), ("inf", None)] + [("unit", (0.5, 0.5))] * 8),
    )


def concrete(spec, grid, pmap):
    kind, v = spec
    h, w = grid.occupied.shape
    if kind == "unit":
        return grid.cell_to_world(np.array([[v[1] * h, v[0] * w]]))[0]
    if kind == "vertex" and len(pmap):
        p = pmap.polytopes[v[0] % len(pmap)]
        return p.vertices[v[1] % len(p.vertices)].copy()
    if kind == "portal" and pmap.portals:
        q = pmap.portals[v[0] % len(pmap.portals)]
        return q.a + v[1] * (q.b - q.a)
    if kind == "nan":
        return np.array([np.nan, 0.0])
    if kind == "inf":
        return np.array([0.0, np.inf])
    return grid.cell_to_world(np.array([[h / 2.0, w / 2.0]]))[0]


def check_path(grid, planner, result):
    path, seq = result.path, result.sequence
    o_p = planner.pmap.params["safety_offset"]
    assert np.all(np.isfinite(path.points))
    np.testing.assert_allclose(
        path.points[0], seq.start, atol=1e-9 * max(1.0, np.abs(seq.start).max())
    )
    np.testing.assert_allclose(
        path.points[-1], seq.goal, atol=1e-9 * max(1.0, np.abs(seq.goal).max())
    )
    # clearance against the grid (independent of the planner): o_p - one cell
    clearance = grid.clearance(path.points)
    assert clearance.min() >= o_p - grid.resolution * (1 + 1e-9), clearance.min()
    # every sampled curve point lies in one of the sequence's polytopes
    polys = [planner.pmap.polytopes[k] for k in seq.indices]
    scale = max(1.0, float(np.abs(path.points).max()))
    for x in path.points:
        assert any(p.contains(x, tol=1e-7 * scale) for p in polys), x


@FUZZ
@given(
    grid=grids(),
    offset=st.sampled_from([0.0, 0.5, 1.0, 2.0, 5.0]),
    start=point_strategy(),
    goal=point_strategy(),
    degree=st.integers(1, 5),
    method=st.sampled_from(["bezier_guarantee", "bezier_min", "bspline_guarantee"]),
)
def test_fuzz_pipeline(grid, offset, start, goal, degree, method):
    config = PlannerConfig.from_dict(
        {
            "safety_offset": offset * grid.resolution,
            "degree": degree,
            "method": method,
            "max_move": 1e9,
        }
    )
    try:
        planner = PolytopePlanner(grid, config)
    except PolytopePlannerError as exc:
        event("map: %s" % type(exc).__name__)  # no free space, offset too large, ...
        return
    s = concrete(start, grid, planner.pmap)
    g = concrete(goal, grid, planner.pmap)
    try:
        result = planner.plan(s, g)
    except CertificateError:
        raise  # the guarantee says a certified path always exists: this is a bug
    except PolytopePlannerError as exc:
        event("plan: %s" % type(exc).__name__)
        return
    event("path: %s" % result.path.method)
    check_path(grid, planner, result)


@FUZZ
@given(grid=grids())
def test_fuzz_polytope_map_save_load(grid, tmp_path_factory):
    try:
        planner = PolytopePlanner(grid, PlannerConfig())
    except PolytopePlannerError:
        return
    path = tmp_path_factory.mktemp("pmap") / "map.npz"
    planner.pmap.save(str(path))
    from polytope_planner.maps.polytope_map import PolytopeMap

    back = PolytopeMap.load(str(path))
    assert len(back) == len(planner.pmap)
    for a, b in zip(back.polytopes, planner.pmap.polytopes):
        np.testing.assert_array_equal(a.vertices, b.vertices)


@pytest.mark.parametrize("bad", [None, "x", (1.0,), (1.0, 2.0, 3.0), (np.nan, 1.0)])
def test_fuzz_bad_points_are_typed_errors(bad):
    from polytope_planner.maps.mapgen import demo_map

    planner = PolytopePlanner(demo_map())
    with pytest.raises(PolytopePlannerError):
        planner.plan(bad, (9.3, 6.8))
    with pytest.raises(PolytopePlannerError):
        planner.plan((0.6, 3.6), bad)
