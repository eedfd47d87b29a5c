"""make_valid_evenodd: the even-odd rule of a ring, against GEOS and against ray casting."""

import numpy as np
import pytest
import shapely

from polytope_planner.maps.ring_repair import coverage_union, make_valid_evenodd


def _areas_and_lines(geom):
    parts = shapely.get_parts(geom)
    tid = shapely.get_type_id(parts)
    area = shapely.union_all(parts[(tid == 3) | (tid == 6)])
    lines = shapely.union_all(parts[(tid == 1) | (tid == 2) | (tid == 5)])
    return area, lines


def _crossing_parity(ring, x, y):
    """Even-odd rule by ray casting, written out point by point."""
    inside = False
    n = len(ring)
    for k in range(n):
        (x0, y0), (x1, y1) = ring[k], ring[(k + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def test_ring_repair_matches_geos_linework_on_generic_rings():
    rng = np.random.default_rng(7)
    rings = [rng.random((int(rng.integers(4, 30)), 2)) * 10 for _ in range(300)]
    polys = np.array([shapely.Polygon(r) for r in rings], dtype=object)
    polys = polys[~shapely.is_valid(polys)]
    assert len(polys) > 200
    for poly, mine in zip(polys, make_valid_evenodd(polys)):
        # shapely.make_valid uses the "linework" method (the only one before shapely 2.1)
        ref_area, ref_lines = _areas_and_lines(shapely.make_valid(poly))
        area, lines = _areas_and_lines(mine)
        # GEOS < 3.12 (shapely 2.0 wheels) nodes some nearly touching edges a few 1e-6 apart
        tol = 1e-9 if shapely.geos_version >= (3, 12, 0) else 1e-5
        assert shapely.symmetric_difference(area, ref_area).area <= tol * max(ref_area.area, 1)
        assert shapely.symmetric_difference(lines, ref_lines).length <= tol
        assert shapely.is_valid(area)


def test_ring_repair_is_the_crossing_parity_and_keeps_zero_width_parts():
    # a square with a one-cell wall traced forth and back (a spike), a pinch (the ring touches
    # itself at (2, 4)), a bow tie and a part running back along itself (overlapping edges)
    rings = [
        [(0, 0), (4, 0), (4, 2), (6, 2), (4, 2), (4, 4), (0, 4)],
        [(0, 0), (4, 0), (2, 4), (1, 6), (3, 6), (2, 4), (0, 4)],
        [(0, 0), (4, 4), (4, 0), (0, 4)],
        [(0, 0), (6, 0), (6, 3), (2, 3), (2, 1), (4, 1), (4, 3), (0, 3)],
    ]
    polys = np.array([shapely.Polygon(r) for r in rings], dtype=object)
    assert not shapely.is_valid(polys).any()
    out = make_valid_evenodd(polys)
    xs, ys = np.meshgrid(np.arange(-0.63, 7, 0.5), np.arange(-0.71, 7, 0.5))
    for ring, geom in zip(rings, out):
        area, _ = _areas_and_lines(geom)
        assert shapely.is_valid(area)
        for x, y in zip(xs.ravel().tolist(), ys.ravel().tolist()):
            assert shapely.contains_xy(area, x, y) == _crossing_parity(ring, x, y), (ring, x, y)
    area, lines = _areas_and_lines(out[0])
    assert area.area == pytest.approx(16.0)
    assert lines.equals(shapely.LineString([(4, 2), (6, 2)]))  # the spike, dilated later
    area, lines = _areas_and_lines(out[1])
    assert area.area == pytest.approx(12.0 + 2.0) and lines.is_empty
    # the notch [2, 4] x [1, 3] has winding number 0 (GEOS's linework method, which dissolves
    # the doubled edge (2, 3)-(4, 3) first, keeps it); that edge has the outside on both
    # sides: a line
    area, lines = _areas_and_lines(out[3])
    assert area.area == pytest.approx(18.0 - 4.0)
    assert lines.equals(shapely.LineString([(2, 3), (4, 3)]))


def test_valid_ring_and_empty_result():
    square = shapely.Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])
    (out,) = make_valid_evenodd([square])
    area, lines = _areas_and_lines(out)
    assert area.equals(square) and lines.is_empty
    # a ring traced forth and back along one segment encloses nothing: only a line
    (out,) = make_valid_evenodd([shapely.Polygon([(0, 0), (2, 0), (1, 0)])])
    area, lines = _areas_and_lines(out)
    assert area.is_empty and lines.length == pytest.approx(2.0)


def test_coverage_union_falls_back_to_the_general_union(monkeypatch):
    """GEOS < 3.12 (shapely 2.0, Python 3.8) rejects some valid coverages: the general union
    must give the same polygons. Forced here, so every Python runs the fallback."""
    cells = [
        shapely.box(x, y, x + 1, y + 1) for x in range(4) for y in range(3) if (x, y) != (1, 1)
    ]
    faces = np.array(cells, dtype=object)
    exact = coverage_union(faces)

    def reject(_faces):
        raise shapely.errors.GEOSException("TopologyException: forced by the test")

    monkeypatch.setattr(shapely, "coverage_union_all", reject)
    general = coverage_union(faces)
    assert general.equals(exact)
    assert general.area == pytest.approx(11.0) and len(general.interiors) == 1
