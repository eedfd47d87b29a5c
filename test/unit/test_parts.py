"""maps.parts gives what shapely.get_parts / get_rings (return_index=True) give."""

import numpy as np
import shapely

from polytope_planner.maps.parts import explode, parts, rings


def _mixed():
    square = shapely.box(0, 0, 4, 4)
    holed = shapely.Polygon(
        [(0, 0), (10, 0), (10, 10), (0, 10)],
        [[(1, 1), (2, 1), (2, 2)], [(5, 5), (6, 5), (6, 6), (5, 6)]],
    )
    multi = shapely.MultiPolygon([square, shapely.box(5, 5, 6, 6)])
    coll = shapely.GeometryCollection([multi, shapely.LineString([(0, 0), (1, 1)])])
    return np.array(
        [
            square,
            holed,
            None,
            shapely.Polygon(),
            multi,
            coll,
            shapely.Point(1, 2),
            shapely.MultiPolygon(),
            holed,
        ],
        dtype=object,
    )


def _same(got, want):
    assert len(got[0]) == len(want[0])
    assert got[1].tolist() == want[1].tolist()
    assert all(shapely.equals_exact(a, b, 0.0) for a, b in zip(got[0], want[0]))


def test_parts_equal_shapely_get_parts():
    geoms = _mixed()
    _same(parts(geoms), shapely.get_parts(geoms, return_index=True))
    _same(parts(geoms[:0]), shapely.get_parts(geoms[:0], return_index=True))


def test_rings_equal_shapely_get_rings():
    geoms = _mixed()
    polys = geoms[[0, 1, 2, 3, 8]]
    _same(rings(polys), shapely.get_rings(polys, return_index=True))
    # non-polygons have no rings, as in shapely
    _same(rings(geoms), shapely.get_rings(geoms, return_index=True))


def test_explode_flattens_nested_collections():
    out, src = explode(_mixed())
    assert (shapely.get_type_id(out) < 4).all()
    assert sorted(src.tolist()) == [0, 1, 3, 4, 4, 5, 5, 5, 6, 8]
