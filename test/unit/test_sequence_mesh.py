"""Tests of polytope_planner.sequence.mesh: sub-edges, twins, shared vertices and corners."""

import math

from sequence_checks import shared, tjunction_map, two_squares

from polytope_planner.sequence.mesh import NavigationMesh
from polytope_planner.testing.oracle import grid_map, make_map


def _check_twins(mesh):
    assert len(mesh.first) == mesh.n + 1 and mesh.first[0] == 0
    assert mesh.first[-1] == len(mesh.xs) == len(mesh.twins) == len(mesh.vertex_ids)
    for k in range(mesh.n):
        here = mesh.polygon(k)
        for s, (nb, tw, pi) in enumerate(zip(here.neighbours, here.twins, here.portal_ids)):
            if nb < 0:
                assert tw == -1 and pi == -1
                continue
            there = mesh.polygon(nb)
            assert there.neighbours[tw] == k and there.twins[tw] == s
            assert there.portal_ids[tw] == pi
            # the twin runs the other way: its ends are this sub-edge's ends swapped
            m, mn = len(here.xs), len(there.xs)
            ids, nids = here.vertex_ids, there.vertex_ids
            assert (ids[s], ids[(s + 1) % m]) == (nids[(tw + 1) % mn], nids[tw])
        assert mesh.exits[k] == sum(nb >= 0 for nb in here.neighbours)


def test_two_squares():
    mesh = NavigationMesh.build(two_squares())
    assert mesh.n == 2 and mesh.n_vertices == 6
    assert [len(mesh.polygon(k).xs) for k in range(2)] == [4, 4]
    assert mesh.exits == (1, 1)
    _check_twins(mesh)
    # every vertex is on the outer boundary: all are corners
    assert all(mesh.corner)
    assert mesh.portal_midpoints.tolist() == [[1.0, 0.5]]
    assert (mesh.poly_portals(0), mesh.poly_portals(1)) == (((0, 1),), ((0, 0),))


def test_tjunction_edges_are_split_at_portal_ends():
    pm = tjunction_map()
    mesh = NavigationMesh.build(pm)
    # the right edge of the tall polytope: a portal, a wall, a portal
    assert len(mesh.polygon(0).xs) == 4 + 2
    assert sorted(nb for nb in mesh.polygon(0).neighbours if nb >= 0) == [1, 2]
    assert mesh.exits[0] == 2 and mesh.exits[3] == 2
    _check_twins(mesh)


def test_interior_vertices_are_not_corners():
    pm = grid_map(3, 3)
    mesh = NavigationMesh.build(pm)
    _check_twins(mesh)
    k = 4  # the centre cell; grid_map numbers cells row by row or column by column
    centre = [(x, y) for x, y in zip(mesh.polygon(k).xs, mesh.polygon(k).ys)]
    assert all(1.0 <= x <= 2.0 and 1.0 <= y <= 2.0 for x, y in centre)
    assert not any(mesh.corner[v] for v in mesh.polygon(k).vertex_ids)
    assert sum(mesh.corner) == 12  # the boundary vertices of the 4 x 4 lattice
    assert math.isclose(len(mesh.corner), 16)


# ----------------------------------------------------------------------------- reference
def _reference(pmap, snap=1e-7):
    """The mesh one polytope and one edge at a time, in plain Python: per polytope the lists
    (xs, ys, neighbours, portal ids, twins), the vertex key of each point, and the corner
    flag of each vertex key."""
    on_edge = [dict() for _ in pmap.polytopes]
    for pi, p in enumerate(pmap.portals):
        for k, e, nb in ((p.i, p.edge_i, p.j), (p.j, p.edge_j, p.i)):
            on_edge[k].setdefault(int(e), []).append((pi, nb, p.a, p.b))
    sub_of, polys, angle = {}, [], {}
    for k, poly in enumerate(pmap.polytopes):
        v = poly.vertices
        xs, ys, nbs, pis = [], [], [], []
        for e in range(len(v)):
            a, d = v[e], v[(e + 1) % len(v)] - v[e]
            length = math.hypot(d[0], d[1])
            l2 = length * length if length > 0 else 1.0
            tol = snap / length if length > 0 else 0.0
            spans, cuts = [], [0.0, 1.0]
            for pi, nb, pa, pb in on_edge[k].get(e, ()):
                ta, tb = float((pa - a) @ d) / l2, float((pb - a) @ d) / l2
                t0, t1 = min(max(min(ta, tb), 0.0), 1.0), min(max(max(ta, tb), 0.0), 1.0)
                spans.append((t0, t1, pi, nb))
                cuts += [t0, t1]
            ts = []
            for t in sorted(cuts):
                if not ts or t - ts[-1] > tol:
                    ts.append(t)
            ts[-1] = 1.0
            if len(ts) < 2:
                ts = [0.0, 1.0]
            for s in range(len(ts) - 1):
                xs.append(float(a[0]) if s == 0 else float(a[0] + ts[s] * d[0]))
                ys.append(float(a[1]) if s == 0 else float(a[1] + ts[s] * d[1]))
                tm = 0.5 * (ts[s] + ts[s + 1])
                hit = [(pi, nb) for t0, t1, pi, nb in spans if t0 < tm < t1]
                pi, nb = hit[0] if hit else (-1, -1)
                if pi >= 0:
                    sub_of[(k, pi)] = len(nbs)
                nbs.append(nb)
                pis.append(pi)
        keys = [(round(x / snap), round(y / snap)) for x, y in zip(xs, ys)]
        for r, key in enumerate(keys):
            px, py = xs[r - 1] - xs[r], ys[r - 1] - ys[r]
            qx, qy = xs[(r + 1) % len(xs)] - xs[r], ys[(r + 1) % len(xs)] - ys[r]
            ang = math.atan2(qx * py - qy * px, qx * px + qy * py)
            angle[key] = angle.get(key, 0.0) + (ang + 2.0 * math.pi if ang < 0.0 else ang)
        polys.append([xs, ys, nbs, pis, keys])
    out = []
    for xs, ys, nbs, pis, keys in polys:
        tws = [sub_of.get((nb, pi), -1) if nb >= 0 else -1 for nb, pi in zip(nbs, pis)]
        nbs = [nb if t >= 0 else -1 for nb, t in zip(nbs, tws)]
        pis = [pi if t >= 0 else -1 for pi, t in zip(pis, tws)]
        out.append((xs, ys, nbs, pis, tws, keys))
    corner = {key: s < 2.0 * math.pi - 1e-6 for key, s in angle.items()}
    return out, corner


def _check_against_reference(pmap, geometry=True):
    mesh = NavigationMesh.build(pmap)
    ref, corner = _reference(pmap)
    key_of = {}
    for k, (xs, ys, nbs, pis, tws, keys) in enumerate(ref):
        got = mesh.polygon(k)
        assert got.xs == tuple(xs) and got.ys == tuple(ys)
        assert got.neighbours == tuple(nbs) and got.portal_ids == tuple(pis)
        assert got.twins == tuple(tws)
        assert mesh.exits[k] == sum(t >= 0 for t in tws)
        for vid, key in zip(got.vertex_ids, keys):
            assert key_of.setdefault(vid, key) == key  # one id, one key
            assert mesh.corner[vid] == corner[key]
    assert len(set(key_of.values())) == len(key_of) == mesh.n_vertices
    if geometry:  # twins end where their sub-edges start (not below the snap distance)
        _check_twins(mesh)


def test_the_mesh_equals_a_plain_python_reference():
    for pm in (two_squares(), tjunction_map(), grid_map(4, 3, blocked=[(1, 1)])):
        _check_against_reference(pm)
    for name in ("tb3_world", "aws_bookstore"):
        _check_against_reference(shared(name)[1])


def test_portal_ends_closer_than_the_snap_distance():
    # the right edge of the left square carries portal ends 60 nm apart, twice in a row: the
    # second end is within 1e-7 m of the first, the third within 1e-7 m of the second only
    h = 0.5
    e1, e2 = h + 6e-8, h + 1.2e-7
    pm = make_map(
        [
            [[0, 0], [1, 0], [1, 1], [0, 1]],
            [[1, 0], [2, 0], [2, h], [1, h]],
            [[1, h], [2, h], [2, e1], [1, e1]],
            [[1, e1], [2, e1], [2, e2], [1, e2]],
            [[1, e2], [2, e2], [2, 1], [1, 1]],
        ]
    )
    _check_against_reference(pm, geometry=False)
    # a polytope with an edge shorter than the snap distance
    tiny = make_map(
        [[[0, 0], [1, 0], [1, 1], [1 - 5e-8, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    )
    _check_against_reference(tiny, geometry=False)
