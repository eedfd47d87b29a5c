"""The envelope pairs of the neck search (maps.exact_space.envelope_pairs): the pairs an
STRtree query returns, checked against GEOS and against brute force."""

import numpy as np
import pytest
import shapely

from polytope_planner.maps.cracks import envelope_pairs


@pytest.mark.parametrize("seed", range(6))
def test_envelope_pairs_are_the_strtree_pairs(seed):
    rng = np.random.default_rng(seed)
    # lattice coordinates (boxes that touch exactly: boundaries included), segments along
    # the axes of any length, a few points, and query boxes up to ~cell wide
    a = rng.integers(-20, 60, (400, 2)).astype(float)
    step = rng.integers(0, 30, 400) * (rng.random(400) < 0.9)
    b = a.copy()
    b[np.arange(400), rng.integers(0, 2, 400)] += step * rng.choice([-1, 1], 400)
    elo, ehi = np.minimum(a, b), np.maximum(a, b)
    lo = rng.integers(-25, 65, (300, 2)) + rng.choice([0.0, 0.5, 1e-6], (300, 2))
    hi = lo + rng.integers(0, 7, (300, 2)) + rng.choice([0.0, 0.25], (300, 2))
    for cell in (2.0, 6.08, 15.0):
        pi, ej = envelope_pairs(lo, hi, elo, ehi, cell)
        got = sorted(zip(pi.tolist(), ej.tolist()))
        assert len(got) == len(set(got))  # no pair twice
        tree = shapely.STRtree(shapely.box(elo[:, 0], elo[:, 1], ehi[:, 0], ehi[:, 1]))
        qi, qj = tree.query(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        assert got == sorted(zip(qi.tolist(), qj.tolist()))
        # and by brute force
        meet = (
            (lo[:, None, 0] <= ehi[None, :, 0])
            & (elo[None, :, 0] <= hi[:, None, 0])
            & (lo[:, None, 1] <= ehi[None, :, 1])
            & (elo[None, :, 1] <= hi[:, None, 1])
        )
        assert got == sorted(zip(*[x.tolist() for x in np.nonzero(meet)]))


@pytest.mark.parametrize("seed", range(4))
def test_segments_meet_is_geos_intersects(seed):
    from polytope_planner.maps.cracks import segments_meet

    rng = np.random.default_rng(seed)
    n = 4000
    # small integer coordinates: many touching, collinear and overlapping pairs, and points
    p1, p2, q1, q2 = (rng.integers(0, 6, (n, 2)).astype(float) for _ in range(4))
    got = segments_meet(p1, p2, q1, q2)
    a = shapely.linestrings(np.stack([p1, p2], axis=1))
    b = shapely.linestrings(np.stack([q1, q2], axis=1))
    point_p = (p1 == p2).all(axis=1)
    point_q = (q1 == q2).all(axis=1)
    proper = ~point_p & ~point_q
    assert np.array_equal(got[proper], shapely.intersects(a, b)[proper])
    assert got[proper].any() and not got[proper].all()
    # a point meets a segment where it lies on it (GEOS's answer depends on its version):
    # by the distance of the point to the other segment (a point, or a proper segment)
    for pt, s1, s2, sel in ((p1, q1, q2, point_p), (q1, p1, p2, point_q & ~point_p)):
        seg = shapely.linestrings(np.stack([s1[sel], s2[sel]], axis=1))
        with np.errstate(invalid="ignore"):  # (a zero-length line: NaN with GEOS 3.11)
            d = shapely.distance(shapely.points(pt[sel]), seg)
        d = np.where(np.isnan(d), np.hypot(*(pt[sel] - s1[sel]).T), d)
        assert np.array_equal(got[sel], d <= 1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_the_lattice_crossing_test_is_geos_one(seed):
    """The simplification's crossing test: exact orientation signs on lattice rings, GEOS's
    predicate on others; the same rings shifted off the lattice by a quarter cell (exactly
    representable: every turn and distance test the same) simplify to the same rings,
    shifted (up to the rounding of the pushed chords' crossings)."""
    from polytope_planner.maps.cracks import crack_rings, simplify_rings

    rng = np.random.default_rng(seed)
    occ = rng.random((70, 90)) < 0.35
    occ[:, :3] = occ[:3, :] = True  # walls: long rings with pinches and pockets
    cr = crack_rings(occ)
    protect = [rng.random(len(r)) < 0.05 for r in cr.rings]
    kw = dict(push=0.5, protect=protect, radius=2.0, loss=0.3)
    on = simplify_rings(cr.rings, 1.5, **kw)
    off = simplify_rings([r + 0.25 for r in cr.rings], 1.5, **kw)
    assert sum(len(r) for r in on) < sum(len(r) for r in cr.rings)  # it simplified
    for a, b in zip(on, off):
        assert a.shape == b.shape
        assert np.allclose(a + 0.25, b, rtol=0.0, atol=1e-9)
