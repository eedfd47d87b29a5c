"""The certificate: a path that fails containment, clearance or the end tangents is never
returned."""

import numpy as np
import pytest
from path_cases import queries, rung_map, sequence

from polytope_planner.errors import CertificateError
from polytope_planner.path.certificate import certify_path
from polytope_planner.path.corridor import ConvexSet, Corridor, build_corridor
from polytope_planner.path.plan import plan_path


class WallGrid:
    """A grid stub whose obstacles are everywhere (clearance 0)."""

    resolution = 0.05

    def clearance(self, xy):
        return np.zeros(len(xy))


class OpenGrid(WallGrid):
    def clearance(self, xy):
        return np.full(len(xy), 5.0)


def test_clearance_failure_is_an_error_never_a_path():
    pm, s, g = rung_map(4, 5)
    seq = sequence(pm, range(4), s, g)
    with pytest.raises(CertificateError, match="algebraic feasible point failed too"):
        plan_path(pm, seq, WallGrid())
    path = plan_path(pm, seq, OpenGrid())
    assert path.min_clearance == 5.0 and "clearance" in path.certificate.checks
    assert path.certificate.required_clearance == pytest.approx(0.2 - 0.05)


def test_certificate_catches_bad_paths():
    pm, s, g = rung_map(4, 6)
    seq = sequence(pm, range(4), s, g)
    path = plan_path(pm, seq)
    cor = build_corridor(pm, seq.indices)
    slots = path.interval_slots
    cert, _ = certify_path(path.bezier_points, 3, cor, slots, s, g)
    assert cert.containment_violation <= 1e-9
    bad = path.bezier_points.copy()
    bad[5] += 50.0
    with pytest.raises(CertificateError, match="outside its extended polytope"):
        certify_path(bad, 3, cor, slots, s, g)
    with pytest.raises(CertificateError, match="end points"):
        certify_path(path.bezier_points, 3, cor, slots, s + 1e-6, g)
    # a (wrong) extended polytope larger than S_k ∪ S_{k+1}: the union check still catches it
    big = np.array([[-100.0, -100.0], [100.0, -100.0], [100.0, 100.0], [-100.0, 100.0]])
    A = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    box = ConvexSet(A=A, b=np.full(4, 100.0), vertices=big)
    forged = Corridor(
        cor.polytope_ids, cor.polytopes, (box,) * 4, cor.transitions, cor.tjunction, cor.portals
    )
    with pytest.raises(CertificateError, match="outside polytopes"):
        certify_path(bad, 3, forged, slots, s, g)


def test_clearance_tolerance_is_one_cell_on_contour_maps_and_1_mm_on_exact_maps():
    import shapely

    from polytope_planner.maps.builder import build_polytope_map
    from polytope_planner.maps.mapgen import demo_map
    from polytope_planner.options import MapBuildOptions
    from polytope_planner.path.certificate import CLEARANCE_TOL
    from polytope_planner.sequence import find_sequence
    from polytope_planner.testing.exact_free_space import obstacle_squares

    assert CLEARANCE_TOL == 1e-3
    grid = demo_map()
    s, g = (1.0, 1.0), (8.5, 6.4)
    for mode, tol in (("contours", grid.resolution), ("exact", 1e-3)):
        pm = build_polytope_map(grid, MapBuildOptions(safety_offset=0.2, free_space=mode))
        path = plan_path(pm, find_sequence(pm, s, g), grid)
        assert path.certificate.required_clearance == pytest.approx(0.2 - tol), mode
        assert path.min_clearance >= 0.2 - tol - 1e-9
    # exact map: the paths keep o_p from every obstacle square, measured with shapely on
    # their dense samples (independent of grid.clearance and of the certificate)
    squares = obstacle_squares(grid.occupied)
    for seq in queries(pm, 6, 3):
        got = plan_path(pm, seq, grid)
        cells = grid.world_to_cells(got.points)
        d = shapely.distance(squares, shapely.points(cells)) * grid.resolution
        assert d.min() >= 0.2 - 1e-6
    # a check that asks 2 mm more than the path has fails at 1 mm, passes at one cell
    cor = build_corridor(pm, find_sequence(pm, s, g).indices)
    args = (path.bezier_points, path.degree, cor, path.interval_slots, path.points[0])
    more = path.min_clearance + 2e-3
    with pytest.raises(CertificateError, match="tolerance 0.0010 m"):
        certify_path(*args, path.points[-1], grid=grid, safety_offset=more, clearance_tol=1e-3)
    certify_path(*args, path.points[-1], grid=grid, safety_offset=more)


def test_least_clearance_only_decides_and_measures_as_every_sample():
    """``sample_clearances=False`` (the grid's ``min_clearance``) gives the same minimum and the
    same pass / fail as the clearance of every sample, on the threshold and just beside it."""
    from polytope_planner.maps.builder import build_polytope_map
    from polytope_planner.maps.mapgen import demo_map
    from polytope_planner.options import MapBuildOptions

    grid = demo_map()
    pm = build_polytope_map(grid, MapBuildOptions(safety_offset=0.2, free_space="exact"))
    for seq in queries(pm, 4, 5):
        path = plan_path(pm, seq, grid)
        cor = build_corridor(pm, seq.indices)
        args = (path.bezier_points, path.degree, cor, path.interval_slots)
        args += (path.points[0], path.points[-1])
        full, clear = certify_path(*args, grid=grid)
        least, none = certify_path(*args, grid=grid, sample_clearances=False)
        assert len(clear) == full.samples and len(none) == 0
        assert least.min_clearance == full.min_clearance == clear.min()
        tol = 1e-3
        for extra in (-2e-9, -1e-9, 0.0, 1e-9, 2e-9, 1e-6):
            need = full.min_clearance + tol + extra
            outcome = []
            for per_sample in (True, False):
                try:
                    certify_path(*args, grid=grid, safety_offset=need, clearance_tol=tol,
                                 sample_clearances=per_sample)  # fmt: skip
                    outcome.append("pass")
                except CertificateError as e:
                    outcome.append(str(e))
            assert outcome[0] == outcome[1]
            assert (outcome[0] == "pass") == bool(np.all(clear >= need - tol - 1e-9))
