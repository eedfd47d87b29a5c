"""Independent checks of a PolytopeMap against its grid (used by the map builder tests).

The checks use none of the builder's geometry code: clearance is recomputed from the grid
with a distance transform (cheap lower bound) and, where that bound is not conclusive, by
brute force over the obstacle cell squares around each sample point. Only :func:`check_all`
also compares the polytopes with the builder's own eroded free space (which they must tile).
"""

import math

import cv2
import numpy as np
import shapely

from polytope_planner.maps.free_space import eroded_free_space
from polytope_planner.testing.clearance import (  # noqa: F401  (re-exported for the tests)
    min_clearance_cells,
    obstacle_mask,
    sample_points,
    to_cells,
)

#: worst clearance loss (cells) the builder documents: RDP tolerance + sqrt(2)/2 - 1/2
STAIRCASE_LOSS = math.sqrt(0.5) - 0.5


def polytope_geoms(pmap):
    return np.array([shapely.Polygon(p.vertices) for p in pmap.polytopes], dtype=object)


def check_polytopes(pmap, area_min=1e-10, sin_tol=1e-12):
    """Convex, ccw, no repeated or collinear vertex, unit half-spaces consistent, area bound."""
    for k, p in enumerate(pmap.polytopes):
        v = p.vertices
        assert v.ndim == 2 and v.shape[1] == 2 and len(v) >= 3, k
        assert np.all(np.isfinite(v)), k
        e = np.roll(v, -1, axis=0) - v
        lens = np.hypot(e[:, 0], e[:, 1])
        assert lens.min() > 1e-9, (k, lens.min())
        en = np.roll(e, -1, axis=0)
        cross = (e[:, 0] * en[:, 1] - e[:, 1] * en[:, 0]) / (lens * np.roll(lens, -1))
        assert cross.min() > sin_tol, (k, cross.min())  # strictly convex, ccw
        # total turning 2*pi (simple polygon)
        ang = np.arctan2(cross, np.einsum("ij,ij->i", e, en) / (lens * np.roll(lens, -1)))
        assert abs(ang.sum() - 2 * math.pi) < 1e-6, k
        assert p.area > area_min, (k, p.area)
        assert np.allclose(np.linalg.norm(p.A, axis=1), 1.0)
        assert np.all(p.A @ v.T <= p.b[:, None] + 1e-9)
        # row k is the edge k -> k+1
        assert np.allclose(np.einsum("ij,ij->i", p.A, v), p.b, atol=1e-9)
        assert np.allclose(np.einsum("ij,ij->i", p.A, np.roll(v, -1, axis=0)), p.b, atol=1e-9)


def check_disjoint(pmap, rel_tol=1e-9):
    geoms = polytope_geoms(pmap)
    tree = shapely.STRtree(geoms)
    a, b = tree.query(geoms, predicate="intersects")
    sel = a < b
    a, b = a[sel], b[sel]
    if len(a):
        inter = shapely.area(shapely.intersection(geoms[a], geoms[b]))
        ref = np.minimum(shapely.area(geoms[a]), shapely.area(geoms[b]))
        assert np.all(inter <= rel_tol * ref + 1e-12), float((inter - rel_tol * ref).max())
    return a, b


def shared_segments(pmap, min_len=1e-7):
    """{(i, j): shared boundary length} for all pairs sharing a segment of positive length."""
    geoms = polytope_geoms(pmap)
    tree = shapely.STRtree(geoms)
    a, b = tree.query(geoms, predicate="intersects")
    sel = a < b
    a, b = a[sel], b[sel]
    out = {}
    if len(a):
        inter = shapely.intersection(shapely.boundary(geoms[a]), shapely.boundary(geoms[b]))
        lens = shapely.length(inter)
        for i, j, L in zip(a.tolist(), b.tolist(), lens.tolist()):
            if L > min_len:
                out[(i, j)] = L
    return out


def check_portals(pmap, edge_to_edge=True, tol=1e-7):
    shared = shared_segments(pmap, min_len=10 * tol)
    pairs = {}
    for k, pt in enumerate(pmap.portals):
        assert pt.i < pt.j
        assert (pt.i, pt.j) not in pairs, "duplicate portal"
        pairs[(pt.i, pt.j)] = k
        assert pmap.polytopes[pt.i].region == pmap.polytopes[pt.j].region
        for idx, e in ((pt.i, pt.edge_i), (pt.j, pt.edge_j)):
            v = pmap.polytopes[idx].vertices
            a, b = v[e], v[(e + 1) % len(v)]
            seg = shapely.LineString([a, b])
            assert seg.distance(shapely.Point(pt.a)) < tol
            assert seg.distance(shapely.Point(pt.b)) < tol
            if edge_to_edge:  # the portal is the full edge of both polytopes
                assert abs(np.linalg.norm(b - a) - pt.length) < tol
        assert pt.length > 0
    assert set(pairs) == set(shared), set(pairs) ^ set(shared)
    for key, L in shared.items():
        assert abs(pmap.portals[pairs[key]].length - L) < 1e-6 * max(1.0, L)


def union_find_labels(n, pairs):
    """Per item 0..n-1, a component label from union-find over the ``pairs`` (i, j)."""
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, j in pairs:
        parent[find(i)] = find(j)
    return [find(k) for k in range(n)]


def check_regions(pmap):
    """Connected components of the portal graph never span two regions."""
    labels = union_find_labels(len(pmap.polytopes), ((pt.i, pt.j) for pt in pmap.portals))
    comp_region = {}
    for k, p in enumerate(pmap.polytopes):
        r = comp_region.setdefault(labels[k], p.region)
        assert r == p.region
    return len(set(labels))


def check_clearance(pmap, grid, safety_offset, allowed_loss_cells, unknown_as_obstacle=True):
    """Every sampled point of every polytope has clearance >= o_p - allowed loss (cells)."""
    obst = obstacle_mask(grid, unknown_as_obstacle)
    pts = sample_points(pmap, step=0.25 * grid.resolution)
    need = safety_offset / grid.resolution - allowed_loss_cells
    clr = min_clearance_cells(obst, to_cells(grid, pts), max(need, 0.0))
    worst = float(clr.min()) if len(clr) else float("inf")
    assert worst >= need - 1e-9, "min clearance %.4f cells < %.4f" % (worst, need)
    return worst


def grid_eroded_coverage(pmap, grid, safety_offset, margin_cells, unknown_as_obstacle=True):
    """Fraction of the cell centres with clearance >= o_p + margin that lie in a polytope."""
    obst = obstacle_mask(grid, unknown_as_obstacle)
    free = np.pad(~obst, 1, constant_values=False).astype(np.uint8)
    edt = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    # distance from a cell centre to the obstacle squares >= centre EDT - sqrt(1/2)
    need = safety_offset / grid.resolution + margin_cells
    rows, cols = np.nonzero(edt - math.sqrt(0.5) >= need)
    if len(rows) == 0:
        return 1.0, 0
    centres = np.column_stack([cols + 0.5, rows + 0.5])
    c, s = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    R = np.array([[c, -s], [s, c]]) * grid.resolution
    world = centres @ R.T + np.asarray(grid.origin[:2])
    geoms = polytope_geoms(pmap)
    tree = shapely.STRtree(geoms)
    pts = shapely.points(world)
    hit_pt, _ = tree.query(pts, predicate="intersects")
    covered = np.zeros(len(pts), dtype=bool)
    covered[hit_pt] = True
    return float(covered.mean()), len(pts)


def allowed_loss(opts, res):
    """Clearance loss (cells) the builder allows with the options ``opts`` at ``res``."""
    if getattr(opts, "free_space", "contours") == "exact":
        return 2e-5  # GEOS round-off and the coordinate snapping only
    rdp = max(opts.resolved(res)["rdp_outer"], opts.resolved(res)["rdp_inner"]) / res
    return rdp + STAIRCASE_LOSS + 2e-4  # + collinear-vertex removal and snapping


def check_all(pmap, grid, opts):
    """Every property of a polytope map built from ``grid`` with ``opts``; returns the worst
    clearance (cells)."""
    check_polytopes(pmap)
    check_disjoint(pmap)
    check_portals(pmap, edge_to_edge=True)
    check_regions(pmap)
    worst = check_clearance(
        pmap,
        grid,
        opts.safety_offset,
        allowed_loss(opts, grid.resolution),
        opts.unknown_as_obstacle,
    )
    # the polytopes tile the eroded free space exactly
    union = shapely.union_all(polytope_geoms(pmap))
    free = shapely.union_all(eroded_free_space(grid, opts))
    assert shapely.symmetric_difference(union, free).area <= 1e-7 * max(free.area, 1e-12)
    assert pmap.stats["n_unmatched_interior_edges"] == 0
    assert pmap.safety_offset == opts.safety_offset
    return worst
