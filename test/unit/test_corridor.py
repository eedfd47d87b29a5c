"""Transition zones and extended polytopes (paper (6)-(8)), T-junctions, convex hulls, and
the per-map cache of the convex sets."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from path_cases import check_path, is_convex_ccw, real_map, rung_map, sequence, step_map
from shapely.geometry import Polygon

from polytope_planner.errors import InvalidParameterError
from polytope_planner.maps.polytope_map import Polytope, PolytopeMap, Portal
from polytope_planner.options import METHODS
from polytope_planner.path.corridor import ConvexSetCache, build_corridor
from polytope_planner.path.plan import PathOptions, plan_path


def poly(V):
    return Polygon(np.asarray(V))


def check_corridor(pm, cor):
    """The sets of ``cor`` (corridor module docstring): each ``X_k`` convex, holding ``S_k``,
    inside ``S_k`` and the neighbour it reaches into; each ``T_k`` the zone ``X ∩ S`` (6) of
    a polytope reaching over its portal, on the other side, or the portal segment; ``T_k`` in
    both sets of its portal (8) and in their join, the join in both; the reversed sequence
    gets the same sets, mirrored."""
    q = cor.q
    S = [pm.polytopes[i] for i in cor.polytope_ids]
    for k in range(q):
        X = cor.extended[k]
        nb = cor.neighbour(k)
        assert abs(nb - k) <= 1 and 0 <= nb < q and (nb == k) == (cor.toward[k] == 0)
        assert cor.toward[k] != 0 or X is cor.polytopes[k]  # reaches nowhere: S_k itself
        assert is_convex_ccw(X.vertices)
        union = shapely.union(poly(S[k].vertices), poly(S[nb].vertices))
        assert poly(X.vertices).difference(union).area < 1e-9  # X_k ⊂ S_k ∪ S_nb
        assert poly(S[k].vertices).difference(poly(X.vertices)).area < 1e-9  # S_k ⊂ X_k
        np.testing.assert_allclose(X.violation(X.vertices), 0.0, atol=1e-9)
    for k in range(q - 1):
        T = cor.transitions[k]
        if cor.tjunction[k]:
            assert T.segment
            np.testing.assert_allclose(np.sort(T.vertices, axis=0), np.sort(cor.portals[k], axis=0))
        else:
            near, far = (k, k + 1) if cor.backward[k] else (k + 1, k)  # T in S_near
            assert cor.neighbour(far) == near  # the polytope reaching over the portal
            assert not T.segment and poly(T.vertices).area > 1e-6  # interior
            sym = poly(T.vertices).symmetric_difference(
                poly(cor.extended[far].vertices).intersection(poly(S[near].vertices))
            )
            assert sym.area < 1e-9  # (6) T = X_far ∩ S_near
        J = cor.join(k)
        for X in (cor.extended[k], cor.extended[k + 1], J):  # (8)
            assert np.all(X.violation(T.vertices) <= 1e-9)
        for X in (cor.extended[k], cor.extended[k + 1]):
            assert np.all(X.violation(J.vertices) <= 1e-9)
    rev = build_corridor(pm, cor.polytope_ids[::-1], sets=ConvexSetCache(pm))
    for x, y in zip(cor.extended, rev.extended[::-1]):
        assert poly(x.vertices).symmetric_difference(poly(y.vertices)).area < 1e-9
    for x, y in zip(cor.transitions + cor.joins, rev.transitions[::-1] + rev.joins[::-1]):
        if x.segment or y.segment:
            assert x.segment and y.segment
            np.testing.assert_allclose(np.sort(x.vertices, axis=0), np.sort(y.vertices, axis=0))
        else:
            assert poly(x.vertices).symmetric_difference(poly(y.vertices)).area < 1e-9
    assert rev.toward == tuple(-t for t in cor.toward[::-1])


@pytest.mark.parametrize("seed", range(6))
def test_corridor_geometry_without_tjunctions(seed):
    pm, _, _ = rung_map(8, seed)
    cor = build_corridor(pm, range(8))
    assert not any(cor.toward[k] == 0 for k in range(8))
    check_corridor(pm, cor)
    # the ends are mirrors: X_1 reaches into S_2, X_q into S_{q-1}
    assert cor.toward[0] == 1 and cor.toward[-1] == -1


def test_each_polytope_reaches_toward_its_neighbour_of_longer_stretch():
    # rectangles 1, 4, 0.5, 2 m long (stretches 0.5, 4, 0.5, 1 m): S_2 reaches toward S_1
    # (a tie with S_3: the smaller id), so S_1 and S_2 both reach over portal 1 (its zone
    # in S_2, the join where their sets overlap); S_3 (a door) reaches into S_2, S_4 into S_3:
    # the last zone lies in S_3, so a goal on the last portal's line gets an interval in X_4
    # reaching back into S_3 (the paper's X_4 = S_4 hooks)
    pm = step_map([(0.0, 1.0)] * 4, [0.0, 1.0, 5.0, 5.5, 7.5])
    cor = build_corridor(pm, (0, 1, 2, 3))
    assert cor.toward == (1, -1, -1, -1)
    assert cor.backward == (False, True, True) and cor.tjunction == (False,) * 3
    check_corridor(pm, cor)
    assert poly(cor.extended[3].vertices).equals(Polygon([(5, 0), (7.5, 0), (7.5, 1), (5, 1)]))
    assert poly(cor.join(0).vertices).equals(Polygon([(0, 0), (5, 0), (5, 1), (0, 1)]))
    # 4, 1, 4 m (stretches 2, 1, 2 m): the middle one reaches toward S_1 (a tie: the smaller
    # id), so only S_3 reaches over portal 2: its zone lies in S_2
    pm = step_map([(0.0, 1.0)] * 3, [0.0, 4.0, 5.0, 9.0])
    cor = build_corridor(pm, (0, 1, 2))
    assert cor.toward == (1, -1, -1)
    check_corridor(pm, cor)


def test_tjunction_rule():
    # S_1's edge x = 2 (y 0..2) is longer than the shared segment: S_1 ∪ T_1 is not convex,
    # so S_1 cannot reach over (X_1 = S_1); S_2 reaches back, its zone lies in S_1
    pm = step_map([(0.0, 2.0), (0.5, 1.5)], [0.0, 2.0, 3.0])
    cor = build_corridor(pm, (0, 1))
    assert cor.toward == (0, -1) and cor.backward == (True,) and cor.tjunction == (False,)
    check_corridor(pm, cor)
    # S_2 reaching back: its edge lies inside S_1's, so X_2 = hull(S_2 ∪ T) is exact
    assert poly(cor.extended[1].vertices).equals(Polygon([(0, 0.5), (3, 0.5), (3, 1.5), (0, 1.5)]))
    # both ways T-junctions: the portal segment, X_k = S_k
    pm = step_map([(0.0, 2.0), (0.5, 2.5)], [0.0, 2.0, 3.0])
    cor = build_corridor(pm, (0, 1))
    assert cor.toward == (0, 0) and cor.tjunction == (True,)
    check_corridor(pm, cor)
    np.testing.assert_allclose(cor.transitions[0].vertices, [[2.0, 0.5], [2.0, 2.0]])
    assert cor.extended[0] is cor.polytopes[0] and cor.join(0) is cor.transitions[0]


def hull_contains(H, pts, tol=1e-9):
    from polytope_planner.maps.polytope_map import halfspaces_from_vertices

    A, b = halfspaces_from_vertices(H)
    return float((np.asarray(pts) @ A.T - b).max()) <= tol


def test_convex_hull_with_round_off_on_a_vertical_edge():
    """Regression (aws_bookstore): three points on x = -0.35 whose x differ by 1e-16 sort out
    of order along the line; the true end point (-0.35, -2.968) must stay a vertex."""
    from polytope_planner.path.corridor import convex_hull

    pts = [
        [0.23180194846605495, -2.3999999999999995],
        [0.7000000000000011, -1.9318019484660542],
        [-0.34999999999999964, -2.0],
        [-0.34999999999999964, -2.968198051533946],
        [-0.34999999999999976, -1.3933913364835517],
        [0.7000000000000011, -0.9318019484660542],
        [0.5568019484660542, -0.7249999999999996],
        [0.331569509214944, -0.39976756074888975],
    ]
    H = convex_hull(pts)
    assert hull_contains(H, pts) and is_convex_ccw(H)
    assert [-0.34999999999999964, -2.968198051533946] in H.tolist()
    assert len(H) == 7  # (-0.35, -2.0) is on the edge, dropped


@given(
    n=st.integers(3, 12),
    seed=st.integers(0, 2**31),
    jitter=st.sampled_from([0.0, 1e-16, 1e-13, 1e-10]),
)
def test_convex_hull_contains_its_points(n, seed, jitter):
    from polytope_planner.path.corridor import convex_hull

    rng = np.random.default_rng(seed)
    V = rng.uniform(-5, 5, size=(n, 2))
    # add points on edges and copies with round-off: the hard cases
    t = rng.uniform(0, 1, size=(n, 1))
    pts = np.vstack(
        [V, V + t * (np.roll(V, -1, axis=0) - V), V + rng.normal(scale=jitter, size=V.shape)]
    )
    pts[:, 0] = np.where(rng.uniform(size=len(pts)) < 0.3, np.round(pts[:, 0], 1), pts[:, 0])
    H = convex_hull(pts)
    if len(H) < 3:
        return
    assert is_convex_ccw(H)
    assert hull_contains(H, pts, tol=1e-8)


@pytest.mark.parametrize("name", ["aws_bookstore", "willow_2010"])
def test_corridor_invariants_on_every_portal_of_a_real_map(name):
    """S_k ⊂ X_k, T in X_1 ∩ X_2 and in the polytope on its side, the join in X_1 ∩ X_2,
    X_k convex, for every directed portal of the map."""
    _, pm = real_map(name)
    for p in pm.portals:
        for a, b in ((p.i, p.j), (p.j, p.i)):
            cor = build_corridor(pm, (a, b))
            near = 0 if cor.backward[0] else 1  # the zone's side
            T = cor.transitions[0]
            for k in (0, 1):
                X = cor.extended[k]
                assert X.violation(pm.polytopes[cor.polytope_ids[k]].vertices).max() <= 1e-9
                assert X.violation(T.vertices).max() <= 1e-9
                assert X.violation(cor.join(0).vertices).max() <= 1e-9
                assert is_convex_ccw(X.vertices)
            assert cor.polytopes[near].violation(T.vertices).max() <= 1e-9


@pytest.mark.parametrize("offset", [(0.0, 1e5), (-3e4, 7e4)])
@pytest.mark.parametrize("scale", [0.01, 1.0])
def test_small_polygons_far_from_the_origin(offset, scale):
    """Regression (pipeline fuzz test): tolerances relative to the absolute coordinates
    (1e5 m) matched other edges of centimetre-sized polygons and X_k left S_k ∪ S_{k+1}."""
    base, s, g = rung_map(6, 12)
    off = np.array(offset)
    polys = [Polytope.from_vertices(p.vertices * scale + off) for p in base.polytopes]
    portals = [
        Portal(p.i, p.j, p.a * scale + off, p.b * scale + off, p.edge_i, p.edge_j)
        for p in base.portals
    ]
    pm = PolytopeMap(polys, portals)
    cor = build_corridor(pm, range(6))
    assert cor.tjunction == (False,) * 5
    check_corridor(pm, cor)
    seq = sequence(pm, range(6), s * scale + off, g * scale + off)
    for method in METHODS:
        opts = PathOptions(degree=3, method=method, sample_spacing=0.05 * scale)
        path = plan_path(pm, seq, options=opts)
        check_path(path, seq, opts)
        assert path.method == method


def test_corridor_rejects_non_neighbours():
    pm, _, _ = rung_map(4, 0)
    with pytest.raises(InvalidParameterError, match="not neighbours"):
        build_corridor(pm, (0, 2))
    with pytest.raises(InvalidParameterError, match="out of range"):
        build_corridor(pm, (0, 9))


# ----------------------------------------------------------------------------- the cache
def cor_joins(cor):
    return sum(cor.toward[k] == 1 and cor.toward[k + 1] == -1 for k in range(cor.q - 1))


def test_the_cache_builds_each_set_once_and_never_touches_the_map():
    pm, s, g = rung_map(6, 3)
    before = dict(vars(pm))
    sets = ConvexSetCache(pm)
    a = build_corridor(pm, range(6), sets=sets)
    built = len(sets)
    # the polytopes, each polytope's reach, the joins of portals both reach over
    assert built == 6 + 6 + cor_joins(a)
    b = build_corridor(pm, range(6), sets=sets)
    assert len(sets) == built
    assert all(x is y for x, y in zip(a.transitions, b.transitions))
    assert all(x is y for x, y in zip(a.polytopes, b.polytopes))
    back = build_corridor(pm, range(5, -1, -1), sets=sets)  # the other direction: the same
    assert len(sets) == built and back.polytopes[0] is a.polytopes[-1]
    assert all(x is y for x, y in zip(a.transitions, back.transitions[::-1]))
    plan_path(pm, sequence(pm, range(6), s, g), sets=sets)
    assert vars(pm).keys() == before.keys()
    assert all(vars(pm)[k] is v for k, v in before.items())


def test_without_a_cache_the_corridor_is_the_same():
    pm, _, _ = rung_map(5, 4)
    a = build_corridor(pm, range(5), sets=ConvexSetCache(pm))
    b = build_corridor(pm, range(5))
    for x, y in zip(a.extended + a.transitions, b.extended + b.transitions):
        np.testing.assert_array_equal(x.A, y.A)
        np.testing.assert_array_equal(x.vertices, y.vertices)


def test_the_cache_is_shared_safely_by_threads():
    pm, _, _ = rung_map(12, 5)
    sets = ConvexSetCache(pm)
    ranges = [range(12), range(11, -1, -1), range(3, 9), range(8, 1, -1)] * 4
    with ThreadPoolExecutor(max_workers=8) as pool:
        cors = list(pool.map(lambda r: build_corridor(pm, r, sets=sets), ranges))
    ref = [build_corridor(pm, r) for r in ranges]
    for cor, want in zip(cors, ref):
        for x, y in zip(cor.extended + cor.transitions, want.extended + want.transitions):
            np.testing.assert_array_equal(x.vertices, y.vertices)
    assert len(sets) <= 12 + 2 * 11 + 11  # each built once: polytopes, transitions, joins


def test_a_cache_of_another_map_is_rejected():
    pm, _, _ = rung_map(3, 1)
    other, _, _ = rung_map(3, 1)
    with pytest.raises(InvalidParameterError, match="another polytope map"):
        build_corridor(pm, range(3), sets=ConvexSetCache(other))
