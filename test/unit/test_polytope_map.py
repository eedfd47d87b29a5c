"""PolytopeMap: its typed fields, neighbour queries and the .npz file format."""

import json

import numpy as np
import pytest

from polytope_planner.errors import InvalidMapError, MapFileError
from polytope_planner.maps.builder import MapBuildOptions, build_polytope_map
from polytope_planner.maps.mapgen import demo_map
from polytope_planner.maps.polytope_map import FILE_VERSION, Polytope, PolytopeMap, Portal


@pytest.fixture(scope="module")
def demo_pmap():
    return build_polytope_map(demo_map(), MapBuildOptions(safety_offset=0.15))


def two_squares(**kw):
    sq = [Polytope.from_vertices([[x, 0], [x + 1, 0], [x + 1, 1], [x, 1]]) for x in (0, 1)]
    portal = Portal(0, 1, np.array([1.0, 0.0]), np.array([1.0, 1.0]), 1, 3)
    return PolytopeMap(sq, [portal], **kw)


def test_save_load_round_trip(tmp_path, demo_pmap):
    path = str(tmp_path / "pmap.npz")
    demo_pmap.save(path)
    back = PolytopeMap.load(path)
    assert len(back) == len(demo_pmap)
    for p, q in zip(demo_pmap.polytopes, back.polytopes):
        assert np.array_equal(p.vertices, q.vertices) and p.region == q.region
        assert np.allclose(p.A, q.A) and np.allclose(p.b, q.b)
    assert [(p.i, p.j, p.edge_i, p.edge_j) for p in back.portals] == [
        (p.i, p.j, p.edge_i, p.edge_j) for p in demo_pmap.portals
    ]
    assert back.safety_offset == demo_pmap.safety_offset == 0.15
    assert back.params == demo_pmap.params
    assert back.stats["n_polytopes"] == demo_pmap.stats["n_polytopes"]
    assert back.primary_region == demo_pmap.primary_region


def _rewrite_meta(path, edit):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def test_version_1_files_take_the_offset_from_params(tmp_path):
    path = str(tmp_path / "old.npz")
    two_squares(safety_offset=0.3, params={"safety_offset": 0.3}).save(path)

    def as_version_1(meta):
        assert meta["version"] == FILE_VERSION
        meta["version"] = 1
        del meta["safety_offset"]

    _rewrite_meta(path, as_version_1)
    assert PolytopeMap.load(path).safety_offset == 0.3
    _rewrite_meta(path, lambda meta: meta.update(params={}))
    assert PolytopeMap.load(path).safety_offset == 0.0


def test_malformed_offset_in_a_file(tmp_path):
    path = str(tmp_path / "bad.npz")
    two_squares().save(path)
    _rewrite_meta(path, lambda meta: meta.update(safety_offset=-1.0))
    with pytest.raises(MapFileError, match="safety_offset"):
        PolytopeMap.load(path)


def test_safety_offset_is_typed_and_validated():
    assert two_squares().safety_offset == 0.0  # a hand-made map promises no clearance
    pm = two_squares(safety_offset=np.float32(0.25))
    assert type(pm.safety_offset) is float and pm.safety_offset == 0.25
    for bad in (-0.1, float("nan"), float("inf"), "x", None):
        with pytest.raises(InvalidMapError, match="safety_offset"):
            two_squares(safety_offset=bad)


def test_neighbours_api(demo_pmap):
    pt = demo_pmap.portals[0]
    assert demo_pmap.portal_between(pt.i, pt.j) is pt
    assert (pt.j, 0) in demo_pmap.neighbours(pt.i)
    pm = two_squares()
    assert pm.neighbours(0) == [(1, 0)] and pm.neighbours(1) == [(0, 0)]
    assert pm.portal_between(1, 0) is pm.portals[0] and pm.portal_between(0, 0) is None
