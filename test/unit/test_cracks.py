"""Crack rings: the exact boundaries of the obstacle cell squares."""

import doctest

import numpy as np
import pytest
import shapely

from polytope_planner.maps import cracks
from polytope_planner.maps.cracks import crack_rings, free_polygons, obstacle_polygons


def _boxes(mask):
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return shapely.Polygon()
    return shapely.union_all(shapely.box(cols, rows, cols + 1, rows + 1))


def _random_masks(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        shape = (int(rng.integers(1, 15)), int(rng.integers(1, 15)))
        yield rng.random(shape) < rng.uniform(0.05, 0.8)


@pytest.mark.parametrize("seed", range(3))
def test_polygons_are_exactly_the_cell_squares(seed):
    for occ in _random_masks(120, seed):
        h, w = occ.shape
        frame = shapely.difference(shapely.box(-1, -1, w + 1, h + 1), shapely.box(0, 0, w, h))
        obstacles = obstacle_polygons(occ, include_outside=True)
        assert shapely.is_valid(obstacles).all()
        want = shapely.union(frame, _boxes(occ))
        assert shapely.symmetric_difference(shapely.union_all(obstacles), want).area < 1e-9
        free = free_polygons(occ)
        assert shapely.is_valid(free).all()
        assert shapely.symmetric_difference(shapely.union_all(free), _boxes(~occ)).area < 1e-9
        assert shapely.area(free).sum() == pytest.approx(np.count_nonzero(~occ))


def test_rings_have_the_obstacle_on_the_left_and_only_corners():
    for occ in _random_masks(60, 7):
        h, w = occ.shape
        padded = np.ones((h + 2, w + 2), bool)
        padded[1:-1, 1:-1] = occ
        cr = crack_rings(occ)
        for ring, ccw in zip(cr.rings, cr.ccw):
            nxt = np.roll(ring, -1, axis=0)
            step = nxt - ring
            assert np.all((step[:, 0] == 0) != (step[:, 1] == 0))  # axis-aligned, no 0 step
            turn = np.sign(
                step[:, 0] * np.roll(step, -1, 0)[:, 1] - step[:, 1] * np.roll(step, -1, 0)[:, 0]
            )
            assert np.all(turn != 0)  # corners only
            # the cell just left of the middle of each edge is an obstacle, the right one free
            mid = ring + 0.5 * step
            unit = step / np.abs(step).sum(axis=1)[:, None]
            left = mid + 0.5 * np.column_stack([-unit[:, 1], unit[:, 0]])
            right = mid - 0.5 * np.column_stack([-unit[:, 1], unit[:, 0]])
            assert padded[
                np.floor(left[:, 1]).astype(int) + 1, np.floor(left[:, 0]).astype(int) + 1
            ].all()
            assert not padded[
                np.floor(right[:, 1]).astype(int) + 1, np.floor(right[:, 0]).astype(int) + 1
            ].any()
            assert (shapely.Polygon(ring).exterior.is_ccw) == bool(ccw)


def test_a_pinch_keeps_the_two_cells_apart():
    occ = np.zeros((4, 4), bool)
    occ[1, 1] = occ[2, 2] = True  # touch at the corner (2, 2)
    obstacles = obstacle_polygons(occ)
    assert len(obstacles) == 2 and shapely.area(obstacles).tolist() == [1.0, 1.0]
    cr = crack_rings(occ)
    assert sorted(len(r) for r, c in zip(cr.rings, cr.ccw) if c) == [4, 4]
    assert len(set(cr.obstacle[cr.ccw].tolist())) == 2


def test_empty_and_full_grids():
    free = free_polygons(np.zeros((3, 5), bool))
    assert len(free) == 1 and free[0].area == 15
    assert len(obstacle_polygons(np.zeros((3, 5), bool))) == 0
    assert len(free_polygons(np.ones((3, 5), bool))) == 0
    assert len(crack_rings(np.ones((3, 5), bool)).rings) == 0


def test_docstring_examples():
    result = doctest.testmod(cracks)
    assert result.failed == 0 and result.attempted > 0


@pytest.mark.parametrize("eps", [0.5, 0.75, 1.5])
def test_one_sided_simplification_only_grows_the_obstacles(eps):
    from polytope_planner.maps.cracks import simplify_rings

    for occ in _random_masks(150, 11):
        cr = crack_rings(occ)
        for r0, r1, ccw in zip(cr.rings, simplify_rings(cr.rings, eps), cr.ccw):
            if len(r1) < 3:  # a free pocket that vanished (conservative)
                assert not ccw
                continue
            p0, p1 = shapely.Polygon(r0), shapely.Polygon(r1)
            if not p0.is_valid:  # a ring through a pinch twice: it touches itself there
                continue
            assert p1.is_valid
            inner, outer = (p0, p1) if ccw else (p1, p0)  # obstacle inside ccw rings
            assert shapely.covers(shapely.buffer(outer, 1e-7), inner)
            # every original vertex within eps of the simplified ring, whose vertices are
            # original ones (GEOS 3.11.3's hausdorff_distance is wrong on rings: not used)
            far = shapely.distance(shapely.points(r0), p1.exterior).max()
            assert far <= eps + 1e-7
            orig = {tuple(p) for p in r0.tolist()}
            assert all(tuple(p) in orig for p in r1.tolist())


def test_a_45_degree_staircase_becomes_the_line_through_its_outer_corners():
    from polytope_planner.maps.cracks import simplify_rings

    occ = np.zeros((12, 12), bool)
    for k in range(10):
        occ[k, : k + 1] = True  # lower-left triangle with a staircase diagonal
    cr = crack_rings(occ)
    rings = simplify_rings(cr.rings, 0.75)
    free = [r for r, c in zip(rings, cr.ccw) if not c]
    assert len(free) == 1 and len(free[0]) < 12  # the staircase's 20 corners are gone
    # every vertex of the simplified free ring is a vertex of the original
    orig = {tuple(p) for r in cr.rings for p in r.tolist()}
    assert all(tuple(p) in orig for p in free[0].tolist())


@pytest.mark.parametrize("loss", [0.1, 0.4])
def test_the_loss_bounded_simplification_still_only_grows_the_obstacles(loss):
    from polytope_planner.maps.cracks import simplify_rings

    rng = np.random.default_rng(3)
    for occ in _random_masks(100, 13):
        cr = crack_rings(occ)
        protect = [rng.random(len(r)) < 0.1 for r in cr.rings]
        out = simplify_rings(cr.rings, 1.5, push=0.5, protect=protect, radius=4.0, loss=loss)
        for r0, r1, ccw, pr in zip(cr.rings, out, cr.ccw, protect):
            if len(r1) < 3:
                assert not ccw
                continue
            p0, p1 = shapely.Polygon(r0), shapely.Polygon(r1)
            if not p0.is_valid:
                continue
            inner, outer = (p0, p1) if ccw else (p1, p0)
            assert shapely.covers(shapely.buffer(outer, 1e-7), inner)
            if len(r0) > 4 and r1 is not r0:  # simplified: the protected vertices kept
                kept = {tuple(p) for p in r1.tolist()}
                for p in r0[pr].tolist():
                    assert tuple(p) in kept or p1.exterior.distance(shapely.Point(p)) < 1e-7


def _wall_with_a_step():
    occ = np.zeros((20, 60), bool)
    occ[12:, :] = True
    occ[11, 30:] = True  # a one-cell step: a concave corner at (30, 12)
    return occ


def test_a_wall_step_is_kept_when_the_eroded_loss_is_bounded():
    from polytope_planner.maps.cracks import simplify_rings

    occ = _wall_with_a_step()
    cr = crack_rings(occ)
    plain = simplify_rings(cr.rings, 1.5, push=0.5)
    bounded = simplify_rings(cr.rings, 1.5, push=0.5, radius=4.0, loss=0.15)
    for rings, want in [(plain, False), (bounded, True)]:
        verts = {tuple(p) for r in rings for p in r.tolist()}
        assert ((30.0, 12.0) in verts) is want  # the plain RDP cuts the step by a chord


def test_a_45_degree_staircase_is_one_line_with_the_loss_bound_too():
    from polytope_planner.maps.cracks import simplify_rings

    occ = np.zeros((24, 24), bool)
    for k in range(22):
        occ[k, : k + 1] = True
    cr = crack_rings(occ)
    rings = simplify_rings(cr.rings, 1.5, push=0.5, radius=4.0, loss=0.1)
    free = [r for r, c in zip(rings, cr.ccw) if not c]
    assert len(free) == 1 and len(free[0]) < 10  # 44 staircase corners -> a line


def test_rings_through_many_pinches_split_into_simple_rings():
    rng = np.random.default_rng(2)
    occ = rng.random((80, 80)) < 0.45  # many diagonal contacts
    cr = crack_rings(occ)
    for r in cr.rings:
        key = {tuple(p) for p in r.tolist()}
        assert len(key) == len(r)  # no vertex twice
    free = free_polygons(occ)
    assert shapely.symmetric_difference(shapely.union_all(free), _boxes(~occ)).area < 1e-9
